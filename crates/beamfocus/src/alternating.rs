//! Alternating localisation and beamfocusing (the paper's Algorithm 2, docs/model.md §6, §8–9).
//!
//! Start from a random analog setting (or a `prior(σ)` design), observe and estimate with
//! Algorithm 1, redesign the phase shifters and delays at the estimate, observe anew through the
//! new setting, and repeat `K_t` times. Each iteration records the setting used, the estimates
//! (matched to the users), their errors and both bounds of that setting at the true positions.

use ap_mle::montecarlo::{RmseOverUsers, match_users};
use ap_mle::{ApInfo, ApParams, Localizer, SearchRegion, synthesize};
use fim_crb::{Bound, expected_fim};
use hybrid_array::{AnalogConfig, Combiner};
use nf_channel::{Polar, Scenario, trial_rng};
use rand::Rng;
use rayon::prelude::*;

use crate::{DesignContext, PositionPrior, Setup, default_starts, design_robust_at};
use crate::{DesignError, DesignOptions, Objective, design_at, design_best_of, perturb_positions};

/// How Algorithm 2 chooses its first analog setting.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AlternatingStart {
    /// Uniform random phases and delays (the paper's "Alternating").
    Random,
    /// Designed at the true positions perturbed by Gaussian errors of `sigma_m` metres (the
    /// paper's curves with a prior position error).
    Prior {
        /// `σ`, metres.
        sigma_m: f64,
    },
}

/// Parameters of Algorithm 2.
#[derive(Debug, Clone)]
pub struct AlternatingParams {
    /// `K_t`: redesigns after the first estimate (≥ 0; 0 is Algorithm 1 with the start setting).
    pub iterations: usize,
    /// The design objective (the paper's by default).
    pub objective: Objective,
    /// Options of each redesign.
    pub design: DesignOptions,
    /// The first setting.
    pub start: AlternatingStart,
    /// Algorithm 1.
    pub ap: ApParams,
    /// Search region (default: the front half-plane up to the Fraunhofer distance).
    pub region: Option<SearchRegion>,
    /// Samples per user of the prior of a robust objective (unused by the point objectives).
    pub prior_samples: usize,
    /// `κ`: a robust redesign assumes `p_k ~ N(p̂_k, κ² CRB_k)`, the Conditional CRB of the
    /// current setting at the estimate (docs/model.md §8 ("Designs for uncertain positions"); docs/decisions.md). Unused by the
    /// point objectives.
    pub inflation: f64,
    /// The largest prior standard deviation of a robust redesign along any direction, metres.
    pub max_prior_sigma_m: f64,
}

/// The default `κ` of a robust Algorithm 2 (docs/decisions.md).
pub const DEFAULT_INFLATION: f64 = 2.0;

/// The default cap on a robust redesign's prior standard deviation, metres (docs/decisions.md).
pub const DEFAULT_MAX_PRIOR_SIGMA_M: f64 = 1.0;

impl Default for AlternatingParams {
    fn default() -> Self {
        Self {
            iterations: 5,
            objective: Objective::Paper,
            design: DesignOptions::default(),
            start: AlternatingStart::Random,
            ap: ApParams::default(),
            region: None,
            prior_samples: crate::DEFAULT_PRIOR_SAMPLES,
            inflation: DEFAULT_INFLATION,
            max_prior_sigma_m: DEFAULT_MAX_PRIOR_SIGMA_M,
        }
    }
}

/// One iteration of Algorithm 2.
#[derive(Debug, Clone)]
pub struct AlternatingIteration {
    /// 0 for the start setting, then `1..=K_t`.
    pub iteration: usize,
    /// The analog setting the observation went through.
    pub analog: AnalogConfig,
    /// Estimates, matched to the users (docs/model.md §9).
    pub estimates: Vec<Polar>,
    /// `|p_k − p̂_k|`, metres.
    pub errors_m: Vec<f64>,
    /// User-averaged KnownPilot PEB of `analog` at the true positions (expected form), metres.
    pub peb_known_m: f64,
    /// User-averaged Conditional PEB of `analog` at the true positions, metres (`+∞` if singular).
    pub peb_conditional_m: f64,
    /// Algorithm 1's record (every step, for the track figure).
    pub ap: ApInfo,
}

fn user_mean_peb(sc: &Scenario, comb: &Combiner, bound: Bound) -> f64 {
    expected_fim(sc, comb, bound).and_then(|f| f.peb()).map_or(f64::INFINITY, |p| p.user_mean_m)
}

/// Runs Algorithm 2 for one realisation, drawing everything (start setting, prior errors,
/// pilots and noise of every observation) from `rng`.
pub fn alternating_localization<R: Rng + ?Sized>(
    setup: &Setup,
    params: &AlternatingParams,
    rng: &mut R,
) -> Result<Vec<AlternatingIteration>, DesignError> {
    let (sc, partition, max_delay_s) = (&setup.scenario, setup.partition, setup.max_delay_s);
    let region = params.region.unwrap_or_else(|| SearchRegion::default_for(sc.ula(), sc.band()));
    let k = sc.users().len();
    let mut analog = match params.start {
        AlternatingStart::Random => AnalogConfig::random(partition, max_delay_s, rng)?,
        AlternatingStart::Prior { sigma_m } => {
            let at = perturb_positions(sc.ula(), sc.users(), sigma_m, rng)?;
            if params.objective.is_robust() {
                // The first design knows the start's σ (docs/model.md §8 ("Designs for uncertain positions")).
                let prior = PositionPrior::isotropic(at, sigma_m)?;
                let o = (params.objective, &params.design);
                design_robust_at(setup, max_delay_s, &prior, params.prior_samples, o.0, o.1, &[])?.analog
            } else {
                design_at(setup, max_delay_s, at, params.objective, &params.design)?.analog
            }
        }
    };
    let mut out = Vec::with_capacity(params.iterations + 1);
    for it in 0..=params.iterations {
        let comb = Combiner::new(&analog, sc.band());
        let obs = synthesize(sc, &comb, rng);
        let mut loc = Localizer::new(sc.ula(), &comb, params.ap.clone())?;
        let (est, ap) = loc.localize(sc.ula(), &comb, &obs, k, &region)?;
        let est = match_users(sc.users(), &est);
        let errors_m =
            est.iter().zip(sc.users()).map(|(e, u)| e.to_cartesian().distance_m(u.to_cartesian())).collect();
        out.push(AlternatingIteration {
            iteration: it,
            analog: analog.clone(),
            estimates: est.clone(),
            errors_m,
            peb_known_m: user_mean_peb(sc, &comb, Bound::KnownPilot),
            peb_conditional_m: user_mean_peb(sc, &comb, Bound::Conditional),
            ap,
        });
        if it == params.iterations {
            break;
        }
        analog = if params.objective.is_robust() {
            redesign_robust(setup, &est, &analog, params)?
        } else {
            redesign(setup, &est, &analog, params)?
        };
    }
    Ok(out)
}

/// The redesign at the estimate: the best of a warm start from the current setting (the paper's
/// "update A, then T") and the default starts; the current setting is kept when the objective is
/// undefined at the estimate (e.g. two estimates on top of each other).
fn redesign(
    setup: &Setup,
    est: &[Polar],
    current: &AnalogConfig,
    params: &AlternatingParams,
) -> Result<AnalogConfig, DesignError> {
    let (sc, partition, max_delay_s) = (&setup.scenario, setup.partition, setup.max_delay_s);
    let nv = nf_channel::signal::noise_variances(&sc.band().frequencies_hz(), est, sc.snr());
    let ctx = match DesignContext::new(sc.ula(), sc.band(), partition, max_delay_s, est, &nv, sc.snapshots())
    {
        Ok(c) => c,
        Err(DesignError::Channel(_)) => return Ok(current.clone()),
        Err(e) => return Err(e),
    };
    let mut starts = vec![current.clone()];
    starts.extend(default_starts(sc.ula(), &ctx, params.objective)?);
    match design_best_of(&ctx, params.objective, &params.design, &starts) {
        Ok(d) => Ok(AnalogConfig::new(
            partition,
            d.analog.phases_rad().to_vec(),
            d.analog.delays_s().to_vec(),
            max_delay_s,
        )?),
        Err(DesignError::UndefinedAtStart { .. }) => Ok(current.clone()),
        Err(e) => Err(e),
    }
}

/// The prior of a robust redesign: `N(p̂_k, κ² CRB_k)` with `CRB_k` the user's 2×2 Cartesian
/// block of the Conditional CRB of `current` at the estimates (expected pilots, the noise of the
/// estimates), each eigenvalue capped at `max_prior_sigma_m²`; `max_prior_sigma_m² I` where the
/// bound does not exist (docs/model.md §8 ("Designs for uncertain positions")).
pub fn redesign_prior(
    sc: &Scenario,
    est: &[Polar],
    current: &AnalogConfig,
    inflation: f64,
    max_prior_sigma_m: f64,
) -> Result<PositionPrior, DesignError> {
    if !(inflation.is_finite() && inflation > 0.0) {
        return Err(DesignError::InvalidParameter {
            name: "inflation",
            value: inflation,
            constraint: "must be finite and > 0",
        });
    }
    if !(max_prior_sigma_m.is_finite() && max_prior_sigma_m > 0.0) {
        return Err(DesignError::InvalidParameter {
            name: "max_prior_sigma_m",
            value: max_prior_sigma_m,
            constraint: "must be finite and > 0 m",
        });
    }
    let cap = max_prior_sigma_m * max_prior_sigma_m;
    let crb = sc
        .with_users(est.to_vec())
        .ok()
        .and_then(|s| expected_fim(&s, &Combiner::new(current, sc.band()), Bound::Conditional).ok())
        .and_then(|f| f.crb_cartesian().ok());
    let cov = (0..est.len())
        .map(|k| {
            let Some(c) = &crb else { return [cap, 0.0, cap] };
            // fim-crb orders the Cartesian CRB `[x_1..x_K, y_1..y_K]`.
            let kk = est.len();
            let (a, b, d) = (c[(k, k)], c[(k, kk + k)], c[(kk + k, kk + k)]);
            clamp_covariance([a, b, d].map(|v| v * inflation * inflation), cap)
        })
        .collect();
    PositionPrior::new(est.to_vec(), cov)
}

/// A symmetric 2×2 `[a, b, d]` with its eigenvalues clamped to `[0, cap]` (`cap I` when it is not
/// finite).
fn clamp_covariance(c: [f64; 3], cap: f64) -> [f64; 3] {
    let [a, b, d] = c;
    if !(a.is_finite() && b.is_finite() && d.is_finite()) {
        return [cap, 0.0, cap];
    }
    let (m, r) = (0.5 * (a + d), (0.25 * (a - d) * (a - d) + b * b).sqrt());
    let (l1, l2) = ((m + r).clamp(0.0, cap), (m - r).clamp(0.0, cap));
    // Eigenvector of l1: (cos φ, sin φ), φ = atan2(2b, a − d)/2.
    let phi = 0.5 * (2.0 * b).atan2(a - d);
    let (s, co) = phi.sin_cos();
    [l1 * co * co + l2 * s * s, (l1 - l2) * co * s, l1 * s * s + l2 * co * co]
}

/// The robust redesign: the prior of [`redesign_prior`], the current setting as an extra start;
/// the current setting is kept when the design cannot be made at the estimate (a prior too wide
/// for the half-plane, an objective undefined at every start).
fn redesign_robust(
    setup: &Setup,
    est: &[Polar],
    current: &AnalogConfig,
    params: &AlternatingParams,
) -> Result<AnalogConfig, DesignError> {
    let sc = &setup.scenario;
    let prior = redesign_prior(sc, est, current, params.inflation, params.max_prior_sigma_m)?;
    let o = (params.objective, &params.design);
    match design_robust_at(
        setup,
        setup.max_delay_s,
        &prior,
        params.prior_samples,
        o.0,
        o.1,
        std::slice::from_ref(current),
    ) {
        Ok(d) => Ok(d.analog),
        Err(
            DesignError::Channel(_) | DesignError::PriorSamples { .. } | DesignError::UndefinedAtStart { .. },
        ) => Ok(current.clone()),
        Err(e) => Err(e),
    }
}

/// Algorithm 2 over `trials` realisations in parallel; trial `t` draws only from
/// `trial_rng(seed, t)` and trials are collected in order, so the result does not depend on the
/// thread count.
pub fn alternating_monte_carlo(
    setup: &Setup,
    params: &AlternatingParams,
    trials: std::ops::Range<usize>,
    seed: u64,
) -> Result<Vec<Vec<AlternatingIteration>>, DesignError> {
    trials
        .into_par_iter()
        .map(|t| alternating_localization(setup, params, &mut trial_rng(seed, t as u64)))
        .collect()
}

/// RMSE per iteration over realisations (docs/model.md §9: `(1/K) Σ_k sqrt(mean_trials |p_k − p̂_k|²)`,
/// by [`RmseOverUsers`]). Errors if the runs differ in their numbers of iterations or users.
pub fn rmse_per_iteration(runs: &[Vec<AlternatingIteration>]) -> Result<Vec<f64>, DesignError> {
    let Some(first) = runs.first() else { return Ok(Vec::new()) };
    (0..first.len())
        .map(|it| {
            let mut acc = RmseOverUsers::new(first[it].errors_m.len());
            for r in runs {
                let row = r.get(it).ok_or(DesignError::Mismatch {
                    what: "iterations of a run",
                    expected: first.len(),
                    got: r.len(),
                })?;
                let sq: Vec<f64> = row.errors_m.iter().map(|e| e.powi(2)).collect();
                acc.push(&sq)?;
            }
            Ok(acc.rmse_m()?)
        })
        .collect()
}
