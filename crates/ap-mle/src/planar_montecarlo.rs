//! The Monte Carlo harness on planar arrays (docs/model.md §9, §10): independent trials of
//! [`synthesize_planar`] + the planar Algorithm 1 ([`PlanarLocalizer`]), each on its own stream
//! `trial_rng(seed, trial)`, collected in trial order so that every number is bit-identical
//! whatever the thread count; 3-D RMSE, per-user RMSE, bias and outliers against both bounds
//! with three parameters per user.
//!
//! A one-row array (`rows = 1`) goes through the linear harness ([`crate::montecarlo`]) and the
//! linear Algorithm 1: its estimates, errors and statistics are the linear code's to the bit
//! (the `z` error is `0`), and its bounds those of `fim_crb::planar_expected_fim`, which are
//! the linear bounds to the bit.

use std::time::Instant;

use fim_crb::{Bound, PlanarPositionErrorBound, planar_expected_fim};
use hybrid_array::{AnalogConfig, Combiner};
use nf_channel::{PlanarScenario, Scenario, Spherical, trial_rng};
use rayon::prelude::*;

use crate::montecarlo::{McParams, McSummary, RmseOverUsers, TrialOutcome};
use crate::planar::{PlanarLocalizer, PlanarRegion, synthesize_planar};
use crate::{ApParams, Localizer, MleError, SearchRegion};

/// A planar Monte Carlo run's settings (as [`McParams`], with a 3-D search region).
#[derive(Debug, Clone, PartialEq)]
pub struct PlanarMcParams {
    /// Number of trials.
    pub trials: usize,
    /// Master seed: trial `t` uses `trial_rng(seed, t)`.
    pub seed: u64,
    /// Worker threads (`None`: rayon's global pool).
    pub threads: Option<usize>,
    /// Algorithm 1 settings.
    pub ap: ApParams,
    /// Search region (`None`: [`PlanarRegion::default_for`]).
    pub region: Option<PlanarRegion>,
    /// A trial's user error above this multiple of its Conditional PEB is an outlier.
    pub outlier_factor: f64,
}

impl Default for PlanarMcParams {
    fn default() -> Self {
        Self::from_linear(&McParams::default())
    }
}

impl PlanarMcParams {
    /// The settings of a linear run (its polar region, if any, is not carried over: `region` is
    /// `None`).
    pub fn from_linear(p: &McParams) -> Self {
        Self {
            trials: p.trials,
            seed: p.seed,
            threads: p.threads,
            ap: p.ap.clone(),
            region: None,
            outlier_factor: p.outlier_factor,
        }
    }

    /// The region used for `sc`.
    pub fn region_for(&self, sc: &PlanarScenario) -> PlanarRegion {
        self.region.unwrap_or_else(|| PlanarRegion::default_for(sc.ura(), sc.band()))
    }

    fn linear(&self, region: &PlanarRegion) -> McParams {
        McParams {
            trials: self.trials,
            seed: self.seed,
            threads: self.threads,
            ap: self.ap.clone(),
            region: Some(polar_region(region)),
            outlier_factor: self.outlier_factor,
        }
    }
}

/// The `(d, θ)` part of a planar region.
fn polar_region(r: &PlanarRegion) -> SearchRegion {
    SearchRegion::Polar {
        range_min_m: r.range_min_m,
        range_max_m: r.range_max_m,
        angle_min_rad: r.azimuth_min_rad,
        angle_max_rad: r.azimuth_max_rad,
    }
}

/// One planar trial's outcome.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanarTrialOutcome {
    /// Trial index.
    pub trial: usize,
    /// Estimates, matched to the true users (`estimates[k]` goes with user `k`).
    pub estimates: Vec<Spherical>,
    /// Cartesian errors `p̂_k − p_k` (x, y, z), metres.
    pub errors_xyz_m: Vec<[f64; 3]>,
    /// Wall time of the trial (synthesis + Algorithm 1), seconds. Not part of any
    /// reproducibility comparison.
    pub seconds: f64,
}

impl PlanarTrialOutcome {
    fn from_linear(o: TrialOutcome) -> Self {
        Self {
            trial: o.trial,
            estimates: o.estimates.iter().map(|&p| Spherical::from_polar(p)).collect(),
            errors_xyz_m: o.errors_xy_m.iter().map(|e| [e[0], e[1], 0.0]).collect(),
            seconds: o.seconds,
        }
    }
}

/// Summary statistics of a planar run (docs/model.md §9, §10).
#[derive(Debug, Clone, PartialEq)]
pub struct PlanarMcSummary {
    /// Number of trials.
    pub trials: usize,
    /// `(1/K) Σ_k sqrt(mean_t |p_k − p̂_k|²)` with the 3-D error, metres.
    pub rmse_m: f64,
    /// `sqrt(mean_t |p_k − p̂_k|²)` per user, metres.
    pub rmse_per_user_m: Vec<f64>,
    /// Root mean square of `d̂_k − d_k` per user, metres.
    pub rmse_range_m: Vec<f64>,
    /// Root mean square of `θ̂_k − θ_k` per user, radians.
    pub rmse_azimuth_rad: Vec<f64>,
    /// Root mean square of `φ̂_k − φ_k` per user, radians.
    pub rmse_elevation_rad: Vec<f64>,
    /// Mean Cartesian error per user (x, y, z), metres.
    pub bias_xyz_m: Vec<[f64; 3]>,
    /// Fraction of (trial, user) pairs whose error exceeds `outlier_factor` × that user's
    /// Conditional PEB.
    pub outlier_fraction: f64,
    /// User-averaged Conditional PEB (expected form), metres.
    pub peb_conditional_m: f64,
    /// User-averaged KnownPilot PEB (expected form), metres.
    pub peb_known_pilot_m: f64,
    /// The Conditional bound in full (per-user 3-D PEBs, `std_range_m`, `std_azimuth_rad`,
    /// `std_elevation_rad`; the last is `None` when `rows = 1`).
    pub conditional: PlanarPositionErrorBound,
    /// The KnownPilot bound in full.
    pub known_pilot: PlanarPositionErrorBound,
    /// `rmse_m / peb_conditional_m`.
    pub efficiency: f64,
    /// Per user `RMSE_k / PEB_k` (Conditional).
    pub efficiency_per_user: Vec<f64>,
    /// Median wall time of one trial, seconds.
    pub seconds_per_trial: f64,
    /// Every trial, in order.
    pub outcomes: Vec<PlanarTrialOutcome>,
}

/// Matches 3-D estimates to users by the permutation with the smallest total squared error.
pub fn match_users_planar(truth: &[Spherical], est: &[Spherical]) -> Vec<Spherical> {
    fn go(
        i: usize,
        used: &mut Vec<bool>,
        cur: &mut Vec<usize>,
        cost: f64,
        d2: &dyn Fn(usize, usize) -> f64,
        best: &mut (f64, Vec<usize>),
    ) {
        let k = used.len();
        if i == k {
            if cost < best.0 {
                *best = (cost, cur.clone());
            }
            return;
        }
        for j in 0..k {
            if !used[j] {
                used[j] = true;
                cur.push(j);
                go(i + 1, used, cur, cost + d2(i, j), d2, best);
                cur.pop();
                used[j] = false;
            }
        }
    }
    let d2 = |i: usize, j: usize| est[j].to_cartesian().distance_m(truth[i].to_cartesian()).powi(2);
    let mut best = (f64::INFINITY, (0..truth.len()).collect::<Vec<usize>>());
    go(0, &mut vec![false; truth.len()], &mut Vec::new(), 0.0, &d2, &mut best);
    best.1.iter().map(|&j| est[j]).collect()
}

/// The localiser of one worker: the linear Algorithm 1 on a one-row array, the planar one
/// otherwise.
#[derive(Debug)]
pub struct PlanarTrialLocalizer {
    inner: Inner,
}

#[derive(Debug)]
enum Inner {
    Linear(Box<Localizer>),
    Planar(Box<PlanarLocalizer>),
}

impl PlanarTrialLocalizer {
    /// A localiser for `sc`'s array and `comb`.
    pub fn new(sc: &PlanarScenario, comb: &Combiner, ap: ApParams) -> Result<Self, MleError> {
        let inner = if sc.ura().is_planar() {
            Inner::Planar(Box::new(PlanarLocalizer::new(sc.ura(), comb, ap)?))
        } else {
            Inner::Linear(Box::new(Localizer::new(&sc.ura().row(), comb, ap)?))
        };
        Ok(Self { inner })
    }
}

/// One planar Monte Carlo trial (docs/model.md §9, §10): [`synthesize_planar`] of `sc` through
/// `comb` on the stream `trial_rng(seed, trial)`, Algorithm 1 for `K` users in `region`, the
/// estimates matched to the true users. With `rows = 1` it is [`crate::montecarlo::run_trial`]
/// on the linear scenario (the region's `(d, θ)` part), to the bit.
pub fn run_planar_trial(
    sc: &PlanarScenario,
    comb: &Combiner,
    loc: &mut PlanarTrialLocalizer,
    region: &PlanarRegion,
    seed: u64,
    trial: usize,
) -> Result<PlanarTrialOutcome, MleError> {
    match &mut loc.inner {
        Inner::Linear(l) => {
            let lin = linear_scenario(sc)?;
            let o = crate::montecarlo::run_trial(&lin, comb, l, &polar_region(region), seed, trial)?;
            Ok(PlanarTrialOutcome::from_linear(o))
        }
        Inner::Planar(l) => {
            let t0 = Instant::now();
            let mut rng = trial_rng(seed, trial as u64);
            let obs = synthesize_planar(sc, comb, &mut rng);
            let (est, _) = l.localize(sc.ura(), comb, &obs, sc.users().len(), region)?;
            let est = match_users_planar(sc.users(), &est);
            let errors_xyz_m = est
                .iter()
                .zip(sc.users())
                .map(|(e, u)| {
                    let (a, b) = (e.to_cartesian(), u.to_cartesian());
                    [a.x_m - b.x_m, a.y_m - b.y_m, a.z_m - b.z_m]
                })
                .collect();
            Ok(PlanarTrialOutcome {
                trial,
                estimates: est,
                errors_xyz_m,
                seconds: t0.elapsed().as_secs_f64(),
            })
        }
    }
}

fn linear_scenario(sc: &PlanarScenario) -> Result<Scenario, MleError> {
    sc.linear().ok_or(MleError::Mismatch {
        what: "rows of a linear scenario",
        expected: 1,
        got: sc.ura().rows(),
    })
}

/// Runs `params.trials` trials of synthesis + Algorithm 1 for `sc` through `analog`.
pub fn run_planar(
    sc: &PlanarScenario,
    analog: &AnalogConfig,
    params: &PlanarMcParams,
) -> Result<PlanarMcSummary, MleError> {
    run_planar_interruptible(sc, analog, params, params.trials.max(1), &mut |_| true)
}

/// [`run_planar`] in chunks of `chunk` trials, calling `keep_going(done)` before every chunk but
/// the first (as [`crate::montecarlo::run_interruptible`]); the numbers do not depend on
/// `chunk`. `false` stops the run with [`MleError::Interrupted`].
pub fn run_planar_interruptible(
    sc: &PlanarScenario,
    analog: &AnalogConfig,
    params: &PlanarMcParams,
    chunk: usize,
    keep_going: &mut dyn FnMut(usize) -> bool,
) -> Result<PlanarMcSummary, MleError> {
    if chunk == 0 {
        return Err(MleError::InvalidParameter { name: "chunk", value: 0.0, constraint: "must be >= 1" });
    }
    let comb = Combiner::new(analog, sc.band());
    let region = params.region_for(sc);
    region.validate()?;
    let cond = planar_expected_fim(sc, &comb, Bound::Conditional)?.peb()?;
    let known = planar_expected_fim(sc, &comb, Bound::KnownPilot)?.peb()?;
    if !sc.ura().is_planar() {
        let lin = linear_scenario(sc)?;
        let s =
            crate::montecarlo::run_interruptible(&lin, analog, &params.linear(&region), chunk, keep_going)?;
        return Ok(from_linear_summary(s, sc, cond, known));
    }
    if params.trials == 0 {
        return Err(MleError::InvalidParameter { name: "trials", value: 0.0, constraint: "must be >= 1" });
    }
    let k = sc.users().len();
    if k >= comb.partition().rf_chains() {
        return Err(MleError::TooManyUsers { users: k, rf_chains: comb.partition().rf_chains() });
    }
    let _ = PlanarLocalizer::new(sc.ura(), &comb, params.ap.clone())?;
    let work = |range: std::ops::Range<usize>| -> Result<Vec<PlanarTrialOutcome>, MleError> {
        range
            .into_par_iter()
            .with_min_len(4)
            .map_init(
                || PlanarTrialLocalizer::new(sc, &comb, params.ap.clone()),
                |loc, t| match loc {
                    Ok(loc) => run_planar_trial(sc, &comb, loc, &region, params.seed, t),
                    Err(e) => Err(e.clone()),
                },
            )
            .collect()
    };
    let pool = match params.threads {
        Some(n) => Some(
            rayon::ThreadPoolBuilder::new()
                .num_threads(n.max(1))
                .build()
                .map_err(|e| MleError::ThreadPool { threads: n.max(1), reason: e.to_string() })?,
        ),
        None => None,
    };
    let mut outcomes = Vec::with_capacity(params.trials);
    while outcomes.len() < params.trials {
        let start = outcomes.len();
        if start > 0 && !keep_going(start) {
            return Err(MleError::Interrupted { done: start, trials: params.trials });
        }
        let range = start..(start + chunk).min(params.trials);
        let part = match &pool {
            Some(p) => p.install(|| work(range))?,
            None => work(range)?,
        };
        outcomes.extend(part);
    }
    summarize(outcomes, sc, cond, known, params.outlier_factor)
}

/// Trial `t` of the batch `params` alone, with a fresh localiser: bit for bit that trial of
/// [`run_planar`] (apart from its wall time).
pub fn run_planar_single_trial(
    sc: &PlanarScenario,
    analog: &AnalogConfig,
    params: &PlanarMcParams,
    t: usize,
) -> Result<PlanarTrialOutcome, MleError> {
    if t >= params.trials {
        return Err(MleError::InvalidParameter {
            name: "trial",
            value: t as f64,
            constraint: "must be below the number of trials",
        });
    }
    let comb = Combiner::new(analog, sc.band());
    let region = params.region_for(sc);
    region.validate()?;
    let mut loc = PlanarTrialLocalizer::new(sc, &comb, params.ap.clone())?;
    run_planar_trial(sc, &comb, &mut loc, &region, params.seed, t)
}

fn coordinate_rmse(outcomes: &[PlanarTrialOutcome], sc: &PlanarScenario) -> [Vec<f64>; 3] {
    let k = sc.users().len();
    let t = outcomes.len() as f64;
    let mut s = [vec![0.0; k], vec![0.0; k], vec![0.0; k]];
    for o in outcomes {
        for (u, (e, tr)) in o.estimates.iter().zip(sc.users()).enumerate() {
            s[0][u] += (e.range_m - tr.range_m).powi(2);
            s[1][u] += (e.azimuth_rad - tr.azimuth_rad).powi(2);
            s[2][u] += (e.elevation_rad - tr.elevation_rad).powi(2);
        }
    }
    s.map(|v| v.iter().map(|x| (x / t).sqrt()).collect())
}

fn from_linear_summary(
    s: McSummary,
    sc: &PlanarScenario,
    cond: PlanarPositionErrorBound,
    known: PlanarPositionErrorBound,
) -> PlanarMcSummary {
    let outcomes: Vec<PlanarTrialOutcome> =
        s.outcomes.into_iter().map(PlanarTrialOutcome::from_linear).collect();
    let [rmse_range_m, rmse_azimuth_rad, rmse_elevation_rad] = coordinate_rmse(&outcomes, sc);
    PlanarMcSummary {
        trials: s.trials,
        rmse_m: s.rmse_m,
        rmse_per_user_m: s.rmse_per_user_m,
        rmse_range_m,
        rmse_azimuth_rad,
        rmse_elevation_rad,
        bias_xyz_m: s.bias_xy_m.iter().map(|b| [b[0], b[1], 0.0]).collect(),
        outlier_fraction: s.outlier_fraction,
        peb_conditional_m: s.peb_conditional_m,
        peb_known_pilot_m: s.peb_known_pilot_m,
        conditional: cond,
        known_pilot: known,
        efficiency: s.efficiency,
        efficiency_per_user: s.efficiency_per_user,
        seconds_per_trial: s.seconds_per_trial,
        outcomes,
    }
}

fn summarize(
    outcomes: Vec<PlanarTrialOutcome>,
    sc: &PlanarScenario,
    cond: PlanarPositionErrorBound,
    known: PlanarPositionErrorBound,
    outlier_factor: f64,
) -> Result<PlanarMcSummary, MleError> {
    let t = outcomes.len() as f64;
    let peb_k = &cond.per_user_m;
    let k = peb_k.len();
    let mut acc = RmseOverUsers::new(k);
    let mut bias = vec![[0.0; 3]; k];
    let mut outliers = 0usize;
    for o in &outcomes {
        let e2: Vec<f64> = o.errors_xyz_m.iter().map(|e| e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).collect();
        acc.push(&e2)?;
        for (u, e) in o.errors_xyz_m.iter().enumerate() {
            for c in 0..3 {
                bias[u][c] += e[c];
            }
            if e2[u].sqrt() > outlier_factor * peb_k[u] {
                outliers += 1;
            }
        }
    }
    let rmse_per_user_m = acc.per_user_m()?;
    let rmse_m = acc.rmse_m()?;
    let [rmse_range_m, rmse_azimuth_rad, rmse_elevation_rad] = coordinate_rmse(&outcomes, sc);
    let mut secs: Vec<f64> = outcomes.iter().map(|o| o.seconds).collect();
    secs.sort_by(f64::total_cmp);
    Ok(PlanarMcSummary {
        trials: outcomes.len(),
        rmse_m,
        efficiency: rmse_m / cond.user_mean_m,
        efficiency_per_user: rmse_per_user_m.iter().zip(peb_k).map(|(r, p)| r / p).collect(),
        rmse_per_user_m,
        rmse_range_m,
        rmse_azimuth_rad,
        rmse_elevation_rad,
        bias_xyz_m: bias.iter().map(|b| b.map(|v| v / t)).collect(),
        outlier_fraction: outliers as f64 / (t * k as f64),
        peb_conditional_m: cond.user_mean_m,
        peb_known_pilot_m: known.user_mean_m,
        conditional: cond,
        known_pilot: known,
        seconds_per_trial: secs[secs.len() / 2],
        outcomes,
    })
}
