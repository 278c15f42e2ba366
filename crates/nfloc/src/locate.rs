//! `nfloc locate`: Monte Carlo of synthesis + Algorithm 1 per SNR, against both bounds.

use ap_mle::montecarlo::{McParams, McSummary, run, run_interruptible};
use ap_mle::{ApInfo, ApParams, Localizer, MleError, Observation, SearchRegion, synthesize};
use hybrid_array::{AnalogConfig, Combiner};
use nf_channel::{Polar, Snr, trial_rng};
use serde_json::json;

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
        "{:>8.2} {:>7} {:>12.3e} {:>12.3e} {:>12.3e} {:>8.3} {:>9.4} {:>10.2}",
        r.snr_db,
        s.trials,
        s.rmse_m,
        s.peb_conditional_m,
        s.peb_known_pilot_m,
        s.efficiency,
        s.outlier_fraction,
        s.seconds_per_trial * 1e3
    )
}
