//! `nfloc locate`: Monte Carlo of synthesis + Algorithm 1 per SNR, against both bounds.

use ap_mle::montecarlo::{McParams, McSummary, run, run_interruptible};
use ap_mle::{ApInfo, ApParams, Localizer, MleError, Observation, SearchRegion, synthesize};
use hybrid_array::{AnalogConfig, Combiner};
use nf_channel::{Polar, Snr, trial_rng};
use serde_json::json;

use crate::limits::format_sig_n;
use crate::{NflocError, Setup};

/// One SNR point of `nfloc locate`.
#[derive(Debug, Clone)]
pub struct LocateRow {
    /// SNR, dB.
    pub snr_db: f64,
    /// The run's statistics.
    pub summary: McSummary,
}

impl LocateRow {
    /// The JSON line of `--json`.
    pub fn to_json(&self) -> serde_json::Value {
        let s = &self.summary;
        json!({
            "snr_db": self.snr_db,
            "trials": s.trials,
            "rmse_m": s.rmse_m,
            "rmse_per_user_m": s.rmse_per_user_m,
            "peb_conditional_m": s.peb_conditional_m,
            "peb_known_pilot_m": s.peb_known_pilot_m,
            "efficiency": s.efficiency,
            "efficiency_per_user": s.efficiency_per_user,
            "bias_xy_m": s.bias_xy_m,
            "outlier_fraction": s.outlier_fraction,
            "seconds_per_trial": s.seconds_per_trial,
        })
    }
}

/// Runs the Monte Carlo at every SNR (trial streams depend only on `seed` and the trial index,
/// so every SNR sees the same pilot and noise draws up to scale).
pub fn locate_rows(
    setup: &Setup,
    analog: &AnalogConfig,
    snrs_db: &[f64],
    params: &McParams,
    mut on_row: impl FnMut(&LocateRow),
) -> Result<Vec<LocateRow>, NflocError> {
    let mut rows = Vec::new();
    for &snr_db in snrs_db {
        let sc = setup.scenario.with_snr(Snr::from_db(snr_db)?);
        let summary = run(&sc, analog, params)?;
        let row = LocateRow { snr_db, summary };
        on_row(&row);
        rows.push(row);
    }
    Ok(rows)
}

/// Checks the arguments of `nfloc locate` that no configuration holds: at least one trial and,
/// when given, at least one thread.
pub fn check_run_args(trials: usize, threads: Option<usize>) -> Result<(), NflocError> {
    if trials == 0 {
        return Err(NflocError::InvalidArgument { name: "--trials", message: "must be at least 1".into() });
    }
    if threads == Some(0) {
        return Err(NflocError::InvalidArgument { name: "--threads", message: "must be at least 1".into() });
    }
    Ok(())
}

/// Algorithm 1 needs `K ≤ N_d − 1` (docs/model.md §6): checked before any trial runs.
pub fn check_users(setup: &Setup, analog: &AnalogConfig) -> Result<(), NflocError> {
    let (k, nd) = (setup.scenario.users().len(), analog.partition().rf_chains());
    if k >= nd {
        return Err(MleError::TooManyUsers { users: k, rf_chains: nd }.into());
    }
    Ok(())
}

/// One SNR point of [`locate_rows`], run in chunks of `chunk` trials with `keep_going(done)`
/// called between chunks on the calling thread ([`ap_mle::montecarlo::run_interruptible`]); the
/// numbers are those of [`locate_rows`] bit for bit. A `false` from `keep_going` ends the run
/// with `MleError::Interrupted`.
pub fn locate_row_interruptible(
    setup: &Setup,
    analog: &AnalogConfig,
    snr_db: f64,
    params: &McParams,
    chunk: usize,
    keep_going: &mut dyn FnMut(usize) -> bool,
) -> Result<LocateRow, NflocError> {
    let sc = setup.scenario.with_snr(Snr::from_db(snr_db)?);
    let summary = run_interruptible(&sc, analog, params, chunk, keep_going)?;
    Ok(LocateRow { snr_db, summary })
}

/// The observation of trial `trial` of a `locate` run with `seed` at `snr_db` (docs/model.md
/// §4–5): drawn from `trial_rng(seed, trial)` exactly as the Monte Carlo draws it, so that
/// [`estimate`] on it gives that trial's estimates.
pub fn synthesize_trial(
    setup: &Setup,
    analog: &AnalogConfig,
    snr_db: f64,
    seed: u64,
    trial: u64,
) -> Result<Observation, NflocError> {
    let sc = setup.scenario.with_snr(Snr::from_db(snr_db)?);
    let comb = Combiner::new(analog, sc.band());
    Ok(synthesize(&sc, &comb, &mut trial_rng(seed, trial)))
}

/// Algorithm 1 (docs/model.md §6) for the scenario's `K` users on an observation, with the
/// Monte Carlo's settings (default parameters, a fresh [`Localizer`], the default search region):
/// the estimates in the order Algorithm 1 found them, and its record. The observation must have
/// the combiner's `M` subcarriers of `N_d × N_d` finite covariances.
pub fn estimate(
    setup: &Setup,
    analog: &AnalogConfig,
    obs: &Observation,
) -> Result<(Vec<Polar>, ApInfo), NflocError> {
    let sc = &setup.scenario;
    let comb = Combiner::new(analog, sc.band());
    check_observation(&comb, obs)?;
    check_users(setup, analog)?;
    let region = SearchRegion::default_for(sc.ula(), sc.band());
    let mut loc = Localizer::new(sc.ula(), &comb, ApParams::default())?;
    Ok(loc.localize(sc.ula(), &comb, obs, sc.users().len(), &region)?)
}

/// Header and row of the human-readable table.
pub fn locate_header() -> String {
    format!(
        "{:>8} {:>7} {:>12} {:>12} {:>12} {:>8} {:>9} {:>10}",
        "SNR[dB]", "trials", "RMSE[m]", "PEB_cond[m]", "PEB_known[m]", "eff", "outliers", "ms/trial"
    )
}

/// One aligned line.
pub fn locate_line(r: &LocateRow) -> String {
    let s = &r.summary;
    format!(
        "{:>8.2} {:>7} {:>12.3e} {:>12.3e} {:>12.3e} {:>8} {:>9.4} {:>10}",
        r.snr_db,
        s.trials,
        s.rmse_m,
        s.peb_conditional_m,
        s.peb_known_pilot_m,
        format_sig_n(s.efficiency, 4),
        s.outlier_fraction,
        format_sig_n(s.seconds_per_trial * 1e3, 4)
    )
}

/// The estimator of `nfloc locate --estimator` (docs/model.md §6, §11).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LocateEstimator {
    /// Algorithm 1 (symbols unknown), compared with the Conditional bound.
    Ap,
    /// Pilots known, one unknown complex gain per user, transmit time known.
    PilotGain,
    /// Pilots known, an unknown gain and clock offset per user.
    PilotClock,
}

impl LocateEstimator {
    /// Every estimator, the default first.
    pub const ALL: [LocateEstimator; 3] =
        [LocateEstimator::Ap, LocateEstimator::PilotGain, LocateEstimator::PilotClock];

    /// The CLI name (`--estimator`).
    pub fn name(self) -> &'static str {
        match self {
            LocateEstimator::Ap => "ap",
            LocateEstimator::PilotGain => "pilot-gain",
            LocateEstimator::PilotClock => "pilot-clock",
        }
    }

    /// The pilot model, `None` for Algorithm 1.
    pub fn pilot_model(self) -> Option<ap_mle::pilot::PilotModel> {
        match self {
            LocateEstimator::Ap => None,
            LocateEstimator::PilotGain => Some(ap_mle::pilot::PilotModel::Gain),
            LocateEstimator::PilotClock => Some(ap_mle::pilot::PilotModel::Clock),
        }
    }
}

nf_channel::impl_named!(LocateEstimator);

/// A named bound's user-averaged and per-user PEB (expected form), metres.
#[derive(Debug, Clone, PartialEq)]
pub struct NamedPeb {
    /// The bound.
    pub bound: fim_crb::Bound,
    /// `(1/K) Σ_k PEB_k`, metres.
    pub user_mean_m: f64,
    /// `PEB_k`, metres.
    pub per_user_m: Vec<f64>,
}

/// The bound each pilot estimator is compared with (docs/model.md §11: never a tighter one).
pub fn own_bound(model: ap_mle::pilot::PilotModel) -> fim_crb::Bound {
    match model {
        ap_mle::pilot::PilotModel::Gain => fim_crb::Bound::PilotGain,
        ap_mle::pilot::PilotModel::Clock => fim_crb::Bound::PilotClock,
    }
}

/// Every named bound, tightest first (docs/model.md §11 ordering).
pub const LADDER: [fim_crb::Bound; 4] = fim_crb::Bound::ALL;

/// One SNR point of `nfloc locate --estimator pilot-gain|pilot-clock`.
#[derive(Debug, Clone)]
pub struct PilotLocateRow {
    /// SNR, dB.
    pub snr_db: f64,
    /// The run's statistics.
    pub summary: ap_mle::pilot::PilotSummary,
    /// Every bound of [`LADDER`], in that order.
    pub bounds: Vec<NamedPeb>,
}

impl PilotLocateRow {
    /// The estimator's own bound.
    pub fn own(&self) -> &NamedPeb {
        let b = own_bound(self.summary.model);
        self.bounds.iter().find(|n| n.bound == b).expect("the ladder holds every bound")
    }

    /// The user-averaged PEB of `bound`, metres.
    pub fn peb(&self, bound: fim_crb::Bound) -> f64 {
        self.bounds.iter().find(|n| n.bound == bound).expect("the ladder holds every bound").user_mean_m
    }

    /// RMSE / the estimator's own user-averaged PEB.
    pub fn efficiency(&self) -> f64 {
        self.summary.rmse_m / self.own().user_mean_m
    }

    /// The JSON line of `--json`: the efficiency against the estimator's own bound, and every
    /// bound beside it with the RMSE's ratio to it.
    pub fn to_json(&self) -> serde_json::Value {
        let s = &self.summary;
        let own = self.own();
        let pebs: serde_json::Map<String, serde_json::Value> =
            self.bounds.iter().map(|b| (b.bound.name().to_string(), json!(b.user_mean_m))).collect();
        let ratios: serde_json::Map<String, serde_json::Value> = self
            .bounds
            .iter()
            .map(|b| (b.bound.name().to_string(), json!(s.rmse_m / b.user_mean_m)))
            .collect();
        json!({
            "snr_db": self.snr_db,
            "estimator": s.model.name(),
            "trials": s.trials,
            "rmse_m": s.rmse_m,
            "rmse_per_user_m": s.rmse_per_user_m,
            "bound": own.bound.name(),
            "peb_own_m": own.user_mean_m,
            "peb_own_per_user_m": own.per_user_m,
            "efficiency": self.efficiency(),
            "efficiency_per_user": s.rmse_per_user_m.iter().zip(&own.per_user_m).map(|(r, p)| r / p).collect::<Vec<f64>>(),
            "peb_m": pebs,
            "rmse_over_peb": ratios,
            "bias_xy_m": s.bias_xy_m,
            "comb_period_m": s.comb_period_m,
            "period_miss_fraction": s.period_miss_fraction,
            "rmse_without_misses_m": s.rmse_without_misses_m,
            "seconds_per_trial": s.seconds_per_trial,
            "algorithm1_same_trials": {
                "rmse_m": s.start_rmse_m,
                "rmse_per_user_m": s.start_rmse_per_user_m,
                "bound": fim_crb::Bound::Conditional.name(),
                "efficiency": s.start_rmse_m / self.peb(fim_crb::Bound::Conditional),
                "seconds_per_trial": s.start_seconds_per_trial,
            },
            "pilot_clock_stage": s.clock_stage.as_ref().map(|c| json!({
                "rmse_m": c.rmse_m,
                "rmse_per_user_m": c.rmse_per_user_m,
                "range_std_per_user_m": c.range_std_m,
                "bound": fim_crb::Bound::PilotClock.name(),
                "efficiency": c.rmse_m / self.peb(fim_crb::Bound::PilotClock),
                "seconds_per_trial": c.seconds_per_trial,
            })),
        })
    }
}

/// Runs a pilot estimator's Monte Carlo at every SNR (the same trial streams as Algorithm 1's
/// [`locate_rows`]).
pub fn pilot_locate_rows(
    setup: &Setup,
    analog: &AnalogConfig,
    snrs_db: &[f64],
    params: &McParams,
    model: ap_mle::pilot::PilotModel,
    mut on_row: impl FnMut(&PilotLocateRow),
) -> Result<Vec<PilotLocateRow>, NflocError> {
    let mut rows = Vec::new();
    let pilot = ap_mle::pilot::PilotParams::default();
    for &snr_db in snrs_db {
        let sc = setup.scenario.with_snr(Snr::from_db(snr_db)?);
        let comb = hybrid_array::Combiner::new(analog, sc.band());
        let mut bounds = Vec::with_capacity(LADDER.len());
        for bound in LADDER {
            let peb = fim_crb::expected_fim(&sc, &comb, bound)?.peb()?;
            bounds.push(NamedPeb { bound, user_mean_m: peb.user_mean_m, per_user_m: peb.per_user_m });
        }
        let summary = ap_mle::pilot::run_pilot(&sc, analog, params, &pilot, model)?;
        let row = PilotLocateRow { snr_db, summary, bounds };
        on_row(&row);
        rows.push(row);
    }
    Ok(rows)
}

/// Header of the pilot estimators' table.
pub fn pilot_locate_header() -> String {
    format!(
        "{:>8} {:>7} {:>12} {:>12} {:>8}{} {:>9} {:>10}",
        "SNR[dB]",
        "trials",
        "RMSE[m]",
        "PEB_own[m]",
        "eff",
        LADDER.iter().map(|b| format!(" {:>15}", format!("{}[m]", b.name()))).collect::<String>(),
        "miss",
        "ms/trial"
    )
}

/// One aligned line of the pilot estimators' table (`miss`: fraction of (trial, user) pairs off
/// by whole comb periods).
pub fn pilot_locate_line(r: &PilotLocateRow) -> String {
    let s = &r.summary;
    let mut line = format!(
        "{:>8.2} {:>7} {:>12.3e} {:>12.3e} {:>8}",
        r.snr_db,
        s.trials,
        s.rmse_m,
        r.own().user_mean_m,
        format_sig_n(r.efficiency(), 4)
    );
    for b in &r.bounds {
        line.push_str(&format!(" {:>15.3e}", b.user_mean_m));
    }
    line.push_str(&format!(
        " {:>9.4} {:>10}",
        s.period_miss_fraction,
        format_sig_n(s.seconds_per_trial * 1e3, 4)
    ));
    line
}

// ---------------------------------------------------------------------------------------------
// Planar arrays (docs/model.md §10)

/// The checks of an observation given from outside ([`estimate`], [`planar_estimate`]): the
/// combiner's `M` subcarriers of `N_d × N_d` covariances, every entry finite.
fn check_observation(comb: &Combiner, obs: &Observation) -> Result<(), NflocError> {
    let nd = comb.partition().rf_chains();
    if obs.subcarriers() != comb.subcarriers()
        || obs.covariances().iter().any(|r| r.nrows() != nd || r.ncols() != nd)
    {
        return Err(MleError::Mismatch {
            what: "covariances (subcarriers x chains) vs the scenario and analog setting",
            expected: comb.subcarriers() * nd,
            got: obs.subcarriers() * obs.rf_chains(),
        }
        .into());
    }
    let finite = obs.covariances().iter().all(|r| {
        (0..r.nrows()).all(|i| (0..r.ncols()).all(|j| r[(i, j)].re.is_finite() && r[(i, j)].im.is_finite()))
    });
    if !finite {
        return Err(NflocError::InvalidArgument {
            name: "covariances",
            message: "every entry must be finite".into(),
        });
    }
    Ok(())
}

/// One SNR point of `nfloc locate` on a planar array: the 3-D Monte Carlo statistics of
/// Algorithm 1 with three parameters per user, against both bounds.
#[derive(Debug, Clone)]
pub struct PlanarLocateRow {
    /// SNR, dB.
    pub snr_db: f64,
    /// The run's statistics.
    pub summary: ap_mle::planar_montecarlo::PlanarMcSummary,
}

impl PlanarLocateRow {
    /// The JSON line of `--json`: the keys of [`LocateRow::to_json`] (`bias_xy_m` becomes
    /// `bias_xyz_m`, the RMSE and PEBs are 3-D) and the per-coordinate RMSEs beside the
    /// Conditional bound's polar standard deviations, with the elevation's.
    pub fn to_json(&self) -> serde_json::Value {
        let s = &self.summary;
        json!({
            "snr_db": self.snr_db,
            "trials": s.trials,
            "rmse_m": s.rmse_m,
            "rmse_per_user_m": s.rmse_per_user_m,
            "peb_conditional_m": s.peb_conditional_m,
            "peb_known_pilot_m": s.peb_known_pilot_m,
            "peb_conditional_per_user_m": s.conditional.per_user_m,
            "peb_known_pilot_per_user_m": s.known_pilot.per_user_m,
            "efficiency": s.efficiency,
            "efficiency_per_user": s.efficiency_per_user,
            "rmse_range_m": s.rmse_range_m,
            "rmse_azimuth_rad": s.rmse_azimuth_rad,
            "rmse_elevation_rad": s.rmse_elevation_rad,
            "std_range_m": s.conditional.std_range_m,
            "std_azimuth_rad": s.conditional.std_azimuth_rad,
            "std_elevation_rad": s.conditional.std_elevation_rad,
            "bias_xyz_m": s.bias_xyz_m,
            "outlier_fraction": s.outlier_fraction,
            "seconds_per_trial": s.seconds_per_trial,
        })
    }
}

/// [`locate_line`] for a planar row (same columns; RMSE and PEBs 3-D).
pub fn planar_locate_line(r: &PlanarLocateRow) -> String {
    let s = &r.summary;
    format!(
        "{:>8.2} {:>7} {:>12.3e} {:>12.3e} {:>12.3e} {:>8} {:>9.4} {:>10}",
        r.snr_db,
        s.trials,
        s.rmse_m,
        s.peb_conditional_m,
        s.peb_known_pilot_m,
        format_sig_n(s.efficiency, 4),
        s.outlier_fraction,
        format_sig_n(s.seconds_per_trial * 1e3, 4)
    )
}

/// One SNR point of [`planar_locate_rows`], run in chunks of `chunk` trials with
/// `keep_going(done)` called between chunks on the calling thread
/// ([`ap_mle::planar_montecarlo::run_planar_interruptible`]), as [`locate_row_interruptible`];
/// the numbers are those of [`planar_locate_rows`] bit for bit. A `false` from `keep_going`
/// ends the run with `MleError::Interrupted`.
pub fn planar_locate_row_interruptible(
    setup: &crate::PlanarSetup,
    analog: &AnalogConfig,
    snr_db: f64,
    params: &McParams,
    chunk: usize,
    keep_going: &mut dyn FnMut(usize) -> bool,
) -> Result<PlanarLocateRow, NflocError> {
    let p = ap_mle::planar_montecarlo::PlanarMcParams::from_linear(params);
    let sc = setup.scenario.with_snr(Snr::from_db(snr_db)?);
    let summary = ap_mle::planar_montecarlo::run_planar_interruptible(&sc, analog, &p, chunk, keep_going)?;
    Ok(PlanarLocateRow { snr_db, summary })
}

/// [`check_users`] for a planar setup: `K ≤ N_d − 1` (docs/model.md §6).
pub fn check_planar_users(setup: &crate::PlanarSetup, analog: &AnalogConfig) -> Result<(), NflocError> {
    let (k, nd) = (setup.scenario.users().len(), analog.partition().rf_chains());
    if k >= nd {
        return Err(MleError::TooManyUsers { users: k, rf_chains: nd }.into());
    }
    Ok(())
}

/// [`locate_rows`] on a planar setup (docs/model.md §10): the Monte Carlo of
/// `ap_mle::planar_montecarlo::run_planar` at every SNR with `params`' trials, seed, threads,
/// Algorithm 1 settings and outlier factor (the default 3-D region). A one-row setup runs the
/// linear code, to the bit.
pub fn planar_locate_rows(
    setup: &crate::PlanarSetup,
    analog: &AnalogConfig,
    snrs_db: &[f64],
    params: &McParams,
    mut on_row: impl FnMut(&PlanarLocateRow),
) -> Result<Vec<PlanarLocateRow>, NflocError> {
    let mut rows = Vec::new();
    for &snr_db in snrs_db {
        // One chunk of every trial: `run_planar`, to the bit.
        let row = planar_locate_row_interruptible(
            setup,
            analog,
            snr_db,
            params,
            params.trials.max(1),
            &mut |_| true,
        )?;
        on_row(&row);
        rows.push(row);
    }
    Ok(rows)
}

/// [`synthesize_trial`] on a planar setup with `rows ≥ 2` (docs/model.md §10): the observation of
/// trial `trial` of a planar `locate` run with `seed` at `snr_db`, drawn from
/// `trial_rng(seed, trial)` exactly as the planar Monte Carlo draws it, so that
/// [`planar_estimate`] on it gives that trial's estimates. A one-row setup is linear: use
/// [`synthesize_trial`] on [`crate::Config::setup`].
pub fn planar_synthesize_trial(
    setup: &crate::PlanarSetup,
    analog: &AnalogConfig,
    snr_db: f64,
    seed: u64,
    trial: u64,
) -> Result<Observation, NflocError> {
    check_rows(setup)?;
    let sc = setup.scenario.with_snr(Snr::from_db(snr_db)?);
    let comb = Combiner::new(analog, sc.band());
    Ok(ap_mle::synthesize_planar(&sc, &comb, &mut trial_rng(seed, trial)))
}

/// [`estimate`] on a planar setup with `rows ≥ 2`: the planar Algorithm 1 (docs/model.md §6, §10)
/// with the Monte Carlo's settings (default parameters, a fresh [`ap_mle::PlanarLocalizer`], the
/// default 3-D region), the estimates in the order it found them and its record.
pub fn planar_estimate(
    setup: &crate::PlanarSetup,
    analog: &AnalogConfig,
    obs: &Observation,
) -> Result<(Vec<nf_channel::Spherical>, ap_mle::planar::PlanarApInfo), NflocError> {
    check_rows(setup)?;
    let sc = &setup.scenario;
    let comb = Combiner::new(analog, sc.band());
    check_observation(&comb, obs)?;
    check_planar_users(setup, analog)?;
    let region = ap_mle::PlanarRegion::default_for(sc.ura(), sc.band());
    let mut loc = ap_mle::PlanarLocalizer::new(sc.ura(), &comb, ApParams::default())?;
    Ok(loc.localize(sc.ura(), &comb, obs, sc.users().len(), &region)?)
}

/// The planar observation functions need `rows ≥ 2`; a one-row setup runs the linear code.
fn check_rows(setup: &crate::PlanarSetup) -> Result<(), NflocError> {
    let rows = setup.scenario.ura().rows();
    if rows < 2 {
        return Err(NflocError::InvalidArgument {
            name: "array.rows",
            message: format!("is {rows}: the planar observation needs rows >= 2 (a one-row array is linear)"),
        });
    }
    Ok(())
}
