//! The Monte Carlo harness: independent trials of synthesis + Algorithm 1 in parallel, each on
//! its own random stream `trial_rng(seed, trial)`, collected in trial order so that every number
//! is bit-identical whatever the thread count; RMSE, per-user RMSE, bias and outliers
//! (docs/model.md §9) against both bounds.

use std::time::Instant;

use fim_crb::{Bound, expected_fim};
use hybrid_array::{AnalogConfig, Combiner};
use nf_channel::{Polar, Scenario, trial_rng};
use rayon::prelude::*;

use crate::{ApParams, Localizer, MleError, SearchRegion, synthesize};

/// A Monte Carlo run's settings.
#[derive(Debug, Clone, PartialEq)]
pub struct McParams {
    /// Number of trials.
    pub trials: usize,
    /// Master seed: trial `t` uses `trial_rng(seed, t)`.
    pub seed: u64,
    /// Worker threads (`None`: rayon's global pool).
    pub threads: Option<usize>,
    /// Algorithm 1 settings.
    pub ap: ApParams,
    /// Search region (`None`: [`SearchRegion::default_for`]).
    pub region: Option<SearchRegion>,
    /// A trial's user error above this multiple of its Conditional PEB is an outlier.
    pub outlier_factor: f64,
}

impl Default for McParams {
    fn default() -> Self {
        Self {
            trials: 100,
            seed: 1,
            threads: None,
            ap: ApParams::default(),
            region: None,
            outlier_factor: 10.0,
        }
    }
}

/// One trial's outcome.
#[derive(Debug, Clone, PartialEq)]
pub struct TrialOutcome {
    /// Trial index.
    pub trial: usize,
    /// Estimates, matched to the true users (`estimates[k]` goes with user `k`).
    pub estimates: Vec<Polar>,
    /// Cartesian errors `p̂_k − p_k`, metres.
    pub errors_xy_m: Vec<[f64; 2]>,
    /// Wall time of the trial (synthesis + Algorithm 1), seconds. Not part of any
    /// reproducibility comparison.
    pub seconds: f64,
}

/// Summary statistics of a run (docs/model.md §9).
#[derive(Debug, Clone, PartialEq)]
pub struct McSummary {
    /// Number of trials.
    pub trials: usize,
    /// `(1/K) Σ_k sqrt(mean_t |p_k − p̂_k|²)`, metres.
    pub rmse_m: f64,
    /// `sqrt(mean_t |p_k − p̂_k|²)` per user.
    pub rmse_per_user_m: Vec<f64>,
    /// Mean Cartesian error per user, metres.
    pub bias_xy_m: Vec<[f64; 2]>,
    /// Fraction of (trial, user) pairs whose error exceeds `outlier_factor` × that user's
    /// Conditional PEB.
    pub outlier_fraction: f64,
    /// User-averaged Conditional PEB (expected form), metres.
    pub peb_conditional_m: f64,
    /// Conditional PEB per user, metres.
    pub peb_conditional_per_user_m: Vec<f64>,
    /// User-averaged KnownPilot PEB (expected form), metres.
    pub peb_known_pilot_m: f64,
    /// `rmse_m / peb_conditional_m`.
    pub efficiency: f64,
    /// Per user `RMSE_k / PEB_k` (Conditional).
    pub efficiency_per_user: Vec<f64>,
    /// Median wall time of one trial, seconds.
    pub seconds_per_trial: f64,
    /// Every trial, in order.
    pub outcomes: Vec<TrialOutcome>,
}

/// Matches estimates to users by the permutation with the smallest total squared error.
pub fn match_users(truth: &[Polar], est: &[Polar]) -> Vec<Polar> {
    let k = truth.len();
    let mut perm: Vec<usize> = (0..k).collect();
    let mut best = perm.clone();
    let mut best_cost = f64::INFINITY;
    let cost = |p: &[usize]| -> f64 {
        (0..k).map(|i| est[p[i]].to_cartesian().distance_m(truth[i].to_cartesian()).powi(2)).sum()
    };
    // Heap's algorithm over all permutations (K ≤ N_d − 1 is small).
    fn heap(n: usize, p: &mut Vec<usize>, visit: &mut dyn FnMut(&[usize])) {
        if n <= 1 {
            visit(p);
            return;
        }
        for i in 0..n - 1 {
            heap(n - 1, p, visit);
            if n.is_multiple_of(2) { p.swap(i, n - 1) } else { p.swap(0, n - 1) }
        }
        heap(n - 1, p, visit);
    }
    heap(k, &mut perm, &mut |p: &[usize]| {
        let c = cost(p);
        if c < best_cost {
            best_cost = c;
            best = p.to_vec();
        }
    });
    best.iter().map(|&j| est[j]).collect()
}

/// The validated set-up of a batch: what every trial shares.
struct Batch<'a> {
    sc: &'a Scenario,
    comb: Combiner,
    region: SearchRegion,
    params: &'a McParams,
}

impl<'a> Batch<'a> {
    /// Validates `params` for `sc` (errors here, not inside the parallel loop).
    fn new(sc: &'a Scenario, analog: &AnalogConfig, params: &'a McParams) -> Result<Self, MleError> {
        let comb = Combiner::new(analog, sc.band());
        let region = params.region.unwrap_or_else(|| SearchRegion::default_for(sc.ula(), sc.band()));
        region.validate()?;
        let k = sc.users().len();
        if params.trials == 0 {
            return Err(MleError::InvalidParameter {
                name: "trials",
                value: 0.0,
                constraint: "must be >= 1",
            });
        }
        let _ = Localizer::new(sc.ula(), &comb, params.ap.clone())?;
        if k >= comb.partition().rf_chains() {
            return Err(MleError::TooManyUsers { users: k, rf_chains: comb.partition().rf_chains() });
        }
        Ok(Self { sc, comb, region, params })
    }

    /// Trial `t` of the batch with `loc` ([`run_trial`]).
    fn trial(&self, loc: &mut Localizer, t: usize) -> Result<TrialOutcome, MleError> {
        run_trial(self.sc, &self.comb, loc, &self.region, self.params.seed, t)
    }
}

/// Runs `params.trials` trials of synthesis + Algorithm 1 for `sc` through `analog`.
pub fn run(sc: &Scenario, analog: &AnalogConfig, params: &McParams) -> Result<McSummary, MleError> {
    run_observed(sc, analog, params, &|| {})
}

/// [`run`], calling `on_job()` on the worker thread at the start of every rayon job (each job
/// builds one [`Localizer`] and runs a contiguous range of trials with it). For tests and
/// diagnostics of how a batch was split over the threads (e.g. recording
/// `rayon::current_thread_index()`); the results never depend on it.
pub fn run_observed(
    sc: &Scenario,
    analog: &AnalogConfig,
    params: &McParams,
    on_job: &(dyn Fn() + Sync),
) -> Result<McSummary, MleError> {
    run_chunks(sc, analog, params, on_job, params.trials.max(1), &mut |_| true)
}

/// [`run`] in consecutive chunks of `chunk` trials (the last may be shorter), calling
/// `keep_going(done)` on the calling thread before every chunk but the first, with `done` the
/// number of trials finished. When it returns `false` the run stops with
/// [`MleError::Interrupted`]. For callers that must react between chunks (a Python binding checks
/// for Ctrl-C there). Every trial draws only from `trial_rng(seed, t)` and is independent of the
/// trials run before it by the same [`Localizer`] (as [`run_single_trial`] states), so the
/// summary is bit for bit that of [`run`] (apart from wall times) whatever `chunk` is.
///
/// # Errors
/// As [`run`], [`MleError::InvalidParameter`] if `chunk` is 0, [`MleError::Interrupted`] as above.
pub fn run_interruptible(
    sc: &Scenario,
    analog: &AnalogConfig,
    params: &McParams,
    chunk: usize,
    keep_going: &mut dyn FnMut(usize) -> bool,
) -> Result<McSummary, MleError> {
    if chunk == 0 {
        return Err(MleError::InvalidParameter { name: "chunk", value: 0.0, constraint: "must be >= 1" });
    }
    run_chunks(sc, analog, params, &|| {}, chunk, keep_going)
}

fn run_chunks(
    sc: &Scenario,
    analog: &AnalogConfig,
    params: &McParams,
    on_job: &(dyn Fn() + Sync),
    chunk: usize,
    keep_going: &mut dyn FnMut(usize) -> bool,
) -> Result<McSummary, MleError> {
    let batch = Batch::new(sc, analog, params)?;
    let comb = &batch.comb;
    let cond = expected_fim(sc, comb, Bound::Conditional)?.peb()?;
    let known = expected_fim(sc, comb, Bound::KnownPilot)?.peb()?;
    let work = |range: std::ops::Range<usize>| -> Result<Vec<TrialOutcome>, MleError> {
        range
            .into_par_iter()
            // Fewer, larger jobs: each job builds one Localizer (FFT plan, caches).
            .with_min_len(4)
            .map_init(
                || {
                    on_job();
                    Localizer::new(sc.ula(), comb, params.ap.clone())
                },
                |loc, t| match loc {
                    Ok(loc) => batch.trial(loc, t),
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
    summarize(outcomes, &cond.per_user_m, cond.user_mean_m, known.user_mean_m, params.outlier_factor)
}

/// One Monte Carlo trial (docs/model.md §9): synthesis of the observation of `sc` through `comb`
/// on the stream `trial_rng(seed, trial)`, Algorithm 1 for `K = sc.users().len()` users in
/// `region`, and the estimates matched to the true users ([`match_users`]). The trial loop of
/// [`run`]; figures that need more than its summary call it per trial.
pub fn run_trial(
    sc: &Scenario,
    comb: &Combiner,
    loc: &mut Localizer,
    region: &SearchRegion,
    seed: u64,
    trial: usize,
) -> Result<TrialOutcome, MleError> {
    let t0 = Instant::now();
    let mut rng = trial_rng(seed, trial as u64);
    let obs = synthesize(sc, comb, &mut rng);
    let (est, _) = loc.localize(sc.ula(), comb, &obs, sc.users().len(), region)?;
    let est = match_users(sc.users(), &est);
    let errors_xy_m = est
        .iter()
        .zip(sc.users())
        .map(|(e, u)| {
            let (a, b) = (e.to_cartesian(), u.to_cartesian());
            [a.x_m - b.x_m, a.y_m - b.y_m]
        })
        .collect();
    Ok(TrialOutcome { trial, estimates: est, errors_xy_m, seconds: t0.elapsed().as_secs_f64() })
}

/// The RMSE over users of docs/model.md §9: squared position errors `|p_k − p̂_k|²` (m²) are
/// pushed one trial at a time (every trial has the same `K` users), and
/// `RMSE_k = sqrt((1/T) Σ_t |p_k − p̂_k|²)`, `RMSE = (1/K) Σ_k RMSE_k`.
///
/// The sums run in push order from zero, so the result is the same bits as any loop that adds
/// the trials in that order.
///
/// ```
/// use ap_mle::montecarlo::RmseOverUsers;
/// let mut acc = RmseOverUsers::new(2);
/// acc.push(&[1.0, 4.0]).unwrap();
/// acc.push(&[1.0, 4.0]).unwrap();
/// assert_eq!(acc.per_user_m().unwrap(), vec![1.0, 2.0]);
/// assert_eq!(acc.rmse_m().unwrap(), 1.5);
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct RmseOverUsers {
    sum_sq_m2: Vec<f64>,
    trials: usize,
}

impl RmseOverUsers {
    /// An empty accumulator for `users` users.
    pub fn new(users: usize) -> Self {
        Self { sum_sq_m2: vec![0.0; users], trials: 0 }
    }

    /// Adds one trial's squared errors (m², one per user). Errors if the number of users differs
    /// or an entry is negative or not finite (then nothing is added).
    pub fn push(&mut self, sq_errors_m2: &[f64]) -> Result<(), MleError> {
        if sq_errors_m2.len() != self.sum_sq_m2.len() {
            return Err(MleError::Mismatch {
                what: "squared errors per trial vs users",
                expected: self.sum_sq_m2.len(),
                got: sq_errors_m2.len(),
            });
        }
        if let Some(&bad) = sq_errors_m2.iter().find(|e| !(e.is_finite() && **e >= 0.0)) {
            return Err(MleError::InvalidParameter {
                name: "squared error",
                value: bad,
                constraint: "must be finite and >= 0 m²",
            });
        }
        for (s, e) in self.sum_sq_m2.iter_mut().zip(sq_errors_m2) {
            *s += e;
        }
        self.trials += 1;
        Ok(())
    }

    /// Number of trials pushed.
    pub fn trials(&self) -> usize {
        self.trials
    }

    /// `RMSE_k`, metres, per user. Errors before the first trial or with no users.
    pub fn per_user_m(&self) -> Result<Vec<f64>, MleError> {
        if self.trials == 0 {
            return Err(MleError::InvalidParameter {
                name: "trials",
                value: 0.0,
                constraint: "must be >= 1",
            });
        }
        if self.sum_sq_m2.is_empty() {
            return Err(MleError::NoUsers);
        }
        let t = self.trials as f64;
        Ok(self.sum_sq_m2.iter().map(|s| (s / t).sqrt()).collect())
    }

    /// `(1/K) Σ_k RMSE_k`, metres.
    pub fn rmse_m(&self) -> Result<f64, MleError> {
        Ok(user_mean(&self.per_user_m()?))
    }
}

/// `(1/K) Σ_k v_k` summed in user order (the user average of docs/model.md §9).
fn user_mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

/// Trial `t` of the batch `params` run alone, with a fresh [`Localizer`]: bit for bit the
/// outcome of trial `t` in [`run`] (apart from its wall time), whatever the thread count and
/// whichever trials ran before it in its job. Useful to look again at one trial (an outlier).
///
/// # Errors
/// As [`run`], and [`MleError::InvalidParameter`] if `t ≥ params.trials`.
pub fn run_single_trial(
    sc: &Scenario,
    analog: &AnalogConfig,
    params: &McParams,
    t: usize,
) -> Result<TrialOutcome, MleError> {
    let batch = Batch::new(sc, analog, params)?;
    if t >= params.trials {
        return Err(MleError::InvalidParameter {
            name: "trial",
            value: t as f64,
            constraint: "must be below the number of trials",
        });
    }
    let mut loc = Localizer::new(sc.ula(), &batch.comb, params.ap.clone())?;
    batch.trial(&mut loc, t)
}

fn summarize(
    outcomes: Vec<TrialOutcome>,
    peb_k: &[f64],
    peb_cond: f64,
    peb_known: f64,
    outlier_factor: f64,
) -> Result<McSummary, MleError> {
    let t = outcomes.len() as f64;
    let k = peb_k.len();
    let mut acc = RmseOverUsers::new(k);
    let mut bias = vec![[0.0; 2]; k];
    let mut outliers = 0usize;
    for o in &outcomes {
        let e2: Vec<f64> = o.errors_xy_m.iter().map(|e| e[0] * e[0] + e[1] * e[1]).collect();
        acc.push(&e2)?;
        for (u, e) in o.errors_xy_m.iter().enumerate() {
            bias[u][0] += e[0];
            bias[u][1] += e[1];
            if e2[u].sqrt() > outlier_factor * peb_k[u] {
                outliers += 1;
            }
        }
    }
    let rmse_per_user_m = acc.per_user_m()?;
    let rmse_m = user_mean(&rmse_per_user_m);
    let mut secs: Vec<f64> = outcomes.iter().map(|o| o.seconds).collect();
    secs.sort_by(f64::total_cmp);
    Ok(McSummary {
        trials: outcomes.len(),
        rmse_m,
        efficiency: rmse_m / peb_cond,
        efficiency_per_user: rmse_per_user_m.iter().zip(peb_k).map(|(r, p)| r / p).collect(),
        rmse_per_user_m,
        bias_xy_m: bias.iter().map(|b| [b[0] / t, b[1] / t]).collect(),
        outlier_fraction: outliers as f64 / (t * k as f64),
        peb_conditional_m: peb_cond,
        peb_conditional_per_user_m: peb_k.to_vec(),
        peb_known_pilot_m: peb_known,
        seconds_per_trial: secs[secs.len() / 2],
        outcomes,
    })
}

#[cfg(test)]
mod rmse_tests {
    use super::*;

    /// Against the closed form on hand-made errors, and bit for bit against the loop it replaced
    /// (sum in trial order, divide, square root, user mean).
    #[test]
    fn rmse_over_users_matches_closed_form_and_the_former_loop() {
        let trials: Vec<[f64; 3]> =
            (0..7).map(|t| [0.1 * t as f64, 1e-3 / (t + 1) as f64, 2.5e-2 + t as f64 * 1e-4]).collect();
        let mut acc = RmseOverUsers::new(3);
        for e in &trials {
            acc.push(&[e[0] * e[0], e[1] * e[1], e[2] * e[2]]).unwrap();
        }
        assert_eq!(acc.trials(), 7);
        let mut ms = [0.0; 3];
        for e in &trials {
            for u in 0..3 {
                ms[u] += e[u] * e[u];
            }
        }
        let former: Vec<f64> = ms.iter().map(|s| (s / 7.0).sqrt()).collect();
        let per_user = acc.per_user_m().unwrap();
        assert_eq!(per_user, former);
        assert_eq!(acc.rmse_m().unwrap(), former.iter().sum::<f64>() / 3.0);
        // User 0: errors 0, 0.1, …, 0.6 m: sqrt(Σ (0.1 t)² / 7) = 0.1·sqrt(91/7) = 0.1·sqrt(13).
        assert!((per_user[0] - 0.1 * 13f64.sqrt()).abs() <= 1e-15);
    }

    #[test]
    fn rmse_over_users_rejects_bad_input() {
        let mut acc = RmseOverUsers::new(2);
        assert!(acc.per_user_m().is_err(), "no trial yet");
        assert!(matches!(acc.push(&[1.0]), Err(MleError::Mismatch { expected: 2, got: 1, .. })));
        assert!(acc.push(&[1.0, f64::NAN]).is_err());
        assert!(acc.push(&[-1.0, 1.0]).is_err());
        assert!(acc.push(&[f64::INFINITY, 1.0]).is_err());
        assert_eq!(acc.trials(), 0, "a rejected trial adds nothing");
        acc.push(&[4.0, 9.0]).unwrap();
        assert_eq!(acc.per_user_m().unwrap(), vec![2.0, 3.0]);
        assert!(RmseOverUsers::new(0).rmse_m().is_err());
    }
}
