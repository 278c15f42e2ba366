//! Algorithm 1 of the paper: maximum-likelihood localisation by alternating projection
//! (docs/model.md §6). Users are added one at a time (global coarse-to-fine search with the users
//! found so far projected out), then AP sweeps refine each user with the others projected out
//! until no estimate moves by more than `tol_m` or `max_sweeps` sweeps have run.

use std::time::Instant;

use hybrid_array::Combiner;
use nf_channel::{Polar, Ula};

use crate::likelihood::{Projector, UserLikelihood, concentrated_log_likelihood};
use crate::search::{CoarseSearch, Refined, SearchParams, refine};
use crate::{MleError, Observation, SearchRegion};
use rayon::prelude::*;

/// Newton steps given to each coarse candidate before the best one is refined to convergence.
pub const SCREEN_NEWTON: usize = 3;

/// Knobs of Algorithm 1.
#[derive(Debug, Clone, PartialEq)]
pub struct ApParams {
    /// `K_t`: AP sweeps at most after the initialisation.
    pub max_sweeps: usize,
    /// Stop when no estimate moves by more than this, metres.
    pub tol_m: f64,
    /// The single-user search.
    pub search: SearchParams,
}

impl Default for ApParams {
    fn default() -> Self {
        Self { max_sweeps: 10, tol_m: 1e-6, search: SearchParams::default() }
    }
}

/// One step of Algorithm 1: after user `user` was (re-)estimated in sweep `sweep`
/// (0 = initialisation), the estimates of the users found so far and `J(η)` there.
#[derive(Debug, Clone, PartialEq)]
pub struct ApStep {
    /// Sweep (0 = initialisation).
    pub sweep: usize,
    /// The user just updated.
    pub user: usize,
    /// Current estimates of the users found so far.
    pub estimates: Vec<Polar>,
    /// Concentrated log-likelihood of those estimates.
    pub log_likelihood: f64,
}

/// What Algorithm 1 returns besides the estimates.
#[derive(Debug, Clone, PartialEq)]
pub struct ApInfo {
    /// Every step, in order (the track figure needs them).
    pub steps: Vec<ApStep>,
    /// Sweeps run after the initialisation.
    pub sweeps: usize,
    /// True if the last sweep moved no estimate by more than `tol_m`.
    pub converged: bool,
    /// Final `J(η)`.
    pub log_likelihood: f64,
    /// Wall time, seconds.
    pub seconds: f64,
}

/// A reusable localiser for one array and combiner (keeps the FFT plan and buffers).
#[derive(Debug)]
pub struct Localizer {
    coarse: CoarseSearch,
    ev: UserLikelihood,
    params: ApParams,
}

impl Localizer {
    /// A localiser for `ula` and `comb`.
    pub fn new(ula: &Ula, comb: &Combiner, params: ApParams) -> Result<Self, MleError> {
        if !(params.tol_m.is_finite() && params.tol_m > 0.0) {
            return Err(MleError::InvalidParameter {
                name: "tol_m",
                value: params.tol_m,
                constraint: "must be > 0",
            });
        }
        Ok(Self { coarse: CoarseSearch::new(ula, comb, &params.search)?, ev: UserLikelihood::new(), params })
    }

    fn search_one(
        &mut self,
        ula: &Ula,
        comb: &Combiner,
        obs: &Observation,
        proj: &Projector,
        region: &SearchRegion,
    ) -> Polar {
        let count = self.params.search.candidates_for(comb, proj.rank());
        let cands = self.coarse.candidates(ula, comb, obs, proj, region, count);
        // Screen every candidate with a few Newton steps, then refine the best to convergence.
        // The screenings are independent (each starts from its candidate with its own evaluator),
        // so they run in parallel; collected in candidate order and compared in that order, the
        // winner is the one of a sequential loop, bit for bit, whatever the thread count.
        let screen = SearchParams { max_newton: SCREEN_NEWTON, ..self.params.search.clone() };
        let screened: Vec<Refined> = cands
            .par_iter()
            .map_init(UserLikelihood::new, |ev, &c| refine(ev, ula, comb, obs, proj, region, c, &screen))
            .collect();
        let mut best: Option<(f64, Polar)> = None;
        for r in screened {
            if best.is_none_or(|(v, _)| r.value > v) {
                best = Some((r.value, r.position));
            }
        }
        match best {
            Some((_, p)) => {
                refine(&mut self.ev, ula, comb, obs, proj, region, p, &self.params.search).position
            }
            None => region.clamp(Polar::new(1.0, 0.0)),
        }
    }

    /// Localises `k_users` users from `obs` within `region` (Algorithm 1).
    pub fn localize(
        &mut self,
        ula: &Ula,
        comb: &Combiner,
        obs: &Observation,
        k_users: usize,
        region: &SearchRegion,
    ) -> Result<(Vec<Polar>, ApInfo), MleError> {
        let t0 = Instant::now();
        let nd = comb.partition().rf_chains();
        if k_users == 0 {
            return Err(MleError::NoUsers);
        }
        if k_users >= nd {
            return Err(MleError::TooManyUsers { users: k_users, rf_chains: nd });
        }
        if obs.subcarriers() != comb.subcarriers() || obs.rf_chains() != nd {
            return Err(MleError::Mismatch {
                what: "observation vs combiner (subcarriers x chains)",
                expected: comb.subcarriers() * nd,
                got: obs.subcarriers() * obs.rf_chains(),
            });
        }
        region.validate()?;
        let mut est: Vec<Polar> = Vec::with_capacity(k_users);
        let mut steps = Vec::new();
        for k in 0..k_users {
            let proj = Projector::complement_of(ula, comb, &est)?;
            let p = self.search_one(ula, comb, obs, &proj, region);
            est.push(p);
            steps.push(ApStep {
                sweep: 0,
                user: k,
                estimates: est.clone(),
                log_likelihood: concentrated_log_likelihood(ula, comb, obs, &est)?,
            });
        }
        let mut converged = k_users == 1;
        let mut sweeps = 0;
        if k_users > 1 {
            while sweeps < self.params.max_sweeps {
                sweeps += 1;
                let mut moved: f64 = 0.0;
                for k in 0..k_users {
                    let others: Vec<Polar> =
                        est.iter().enumerate().filter(|(j, _)| *j != k).map(|(_, p)| *p).collect();
                    let proj = Projector::complement_of(ula, comb, &others)?;
                    let r = refine(&mut self.ev, ula, comb, obs, &proj, region, est[k], &self.params.search);
                    moved = moved.max(r.position.to_cartesian().distance_m(est[k].to_cartesian()));
                    est[k] = r.position;
                    steps.push(ApStep {
                        sweep: sweeps,
                        user: k,
                        estimates: est.clone(),
                        log_likelihood: concentrated_log_likelihood(ula, comb, obs, &est)?,
                    });
                }
                if moved <= self.params.tol_m {
                    converged = true;
                    break;
                }
            }
        }
        let log_likelihood = steps.last().map_or(0.0, |s| s.log_likelihood);
        Ok((est, ApInfo { steps, sweeps, converged, log_likelihood, seconds: t0.elapsed().as_secs_f64() }))
    }
}
