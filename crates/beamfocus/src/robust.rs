//! Designs for positions that are only roughly known (docs/model.md §8 ("Designs for uncertain positions"), docs/design.md
//! "Robust objectives").
//!
//! A [`PositionPrior`] is a Gaussian over each user's **Cartesian** position, `p_k ~ N(μ_k, Σ_k)`,
//! independent across users. It is represented by a fixed, deterministic set of `S` joint samples
//! `p_s = (p_{s,1}, …, p_{s,K})` with equal weights ([`PositionPrior::samples`]): the same points
//! for every evaluation, so that every robust objective is a smooth function of the phases and
//! delays. Each sample is one [`DesignContext`] (the `K` users at the sampled positions); the
//! per-user polar FIMs `F_{s,k}` of the bound are mapped to Cartesian ones
//! `E_{s,k} = J_{s,k}ᵀ F_{s,k} J_{s,k}` (`J = ∂η/∂p` at the sample) and combined:
//!
//! - `robust-peb-*`: `sqrt(Σ_k tr Ē_k⁻¹)`, `Ē_k = Σ_s w_s E_{s,k}` (the PEB of the prior-expected
//!   FIM, Bayesian-design style);
//! - `robust-mean-peb-*`: `Σ_s w_s PEB_s`, `PEB_s = sqrt(Σ_k tr E_{s,k}⁻¹)`;
//! - `robust-worst-peb-*`: `max_s PEB_s`.
//!
//! Gradients: with `Ψ^E = ∂ℓ/∂E` per sample and user (`−(1/2p) Ē⁻¹Ē⁻¹ w_s` for the first, `−(w_s/2
//! PEB_s) E⁻¹E⁻¹` for the second, the same at the largest sample only for the third), the polar
//! `Ψ = J Ψ^E Jᵀ` goes through each sample's own chain rule ([`DesignContext`]) and the sample
//! gradients are summed in sample order.

use std::f64::consts::{PI, TAU};
use std::time::Instant;

use faer::c64;
use fim_crb::Bound;
use hybrid_array::{AnalogConfig, Partition, presets};
use manifold_opt::{Armijo, BetaRule, ComplexCircle, ConjugateGradient, Problem, Solver, StoppingCriteria};
use nf_channel::{Band, Cartesian, Polar, Ula};
use rayon::prelude::*;

use crate::context::{Point, Undefined, Workspace, invert2, ttd_phasor};
use crate::design::max_envelope;
use crate::{
    Design, DesignContext, DesignError, DesignInfo, DesignOptions, Objective, ObjectiveGradient,
    PositionedDesign, Setup, TtdUpdate, split_focus,
};

const ZERO: c64 = c64 { re: 0.0, im: 0.0 };

/// The number of prior samples per user of the robust designs unless a caller says otherwise
/// (docs/design.md "Robust objectives": the accuracy/time trade-off).
pub const DEFAULT_PRIOR_SAMPLES: usize = 16;

/// A Gaussian prior over each user's Cartesian position (docs/model.md §8 ("Designs for uncertain positions")).
#[derive(Debug, Clone, PartialEq)]
pub struct PositionPrior {
    means: Vec<Polar>,
    /// `[Σ_xx, Σ_xy, Σ_yy]`, m².
    cov: Vec<[f64; 3]>,
}

impl PositionPrior {
    /// `N(μ_k, Σ_k)` with `Σ_k = [[cov[0], cov[1]], [cov[1], cov[2]]]` in m² (x, y); each `Σ_k` must
    /// be finite and positive semi-definite.
    pub fn new(means: Vec<Polar>, cov: Vec<[f64; 3]>) -> Result<Self, DesignError> {
        if means.is_empty() {
            return Err(DesignError::NoUsers);
        }
        if cov.len() != means.len() {
            return Err(DesignError::Mismatch {
                what: "prior covariances vs prior means",
                expected: means.len(),
                got: cov.len(),
            });
        }
        for c in &cov {
            for &v in c {
                if !v.is_finite() {
                    return Err(DesignError::InvalidParameter {
                        name: "prior covariance",
                        value: v,
                        constraint: "must be finite (m^2)",
                    });
                }
            }
            let det = c[0] * c[2] - c[1] * c[1];
            if c[0] < 0.0 || c[2] < 0.0 || det < -1e-12 * (c[0] * c[2]).max(f64::MIN_POSITIVE) {
                return Err(DesignError::InvalidParameter {
                    name: "prior covariance determinant",
                    value: det,
                    constraint: "the covariance must be positive semi-definite",
                });
            }
        }
        Ok(Self { means, cov })
    }

    /// Isotropic `Σ_k = σ² I` for every user.
    pub fn isotropic(means: Vec<Polar>, sigma_m: f64) -> Result<Self, DesignError> {
        if !(sigma_m.is_finite() && sigma_m >= 0.0) {
            return Err(DesignError::InvalidParameter {
                name: "prior sigma",
                value: sigma_m,
                constraint: "must be finite and >= 0 m",
            });
        }
        let s2 = sigma_m * sigma_m;
        let cov = vec![[s2, 0.0, s2]; means.len()];
        Self::new(means, cov)
    }

    /// The means.
    pub fn means(&self) -> &[Polar] {
        &self.means
    }

    /// The covariances `[Σ_xx, Σ_xy, Σ_yy]`, m².
    pub fn covariances(&self) -> &[[f64; 3]] {
        &self.cov
    }

    /// Whether every covariance is zero (then the prior is a point and one sample is exact).
    pub fn is_point(&self) -> bool {
        self.cov.iter().all(|c| c.iter().all(|&v| v == 0.0))
    }

    /// `count` deterministic joint samples (docs/model.md §8 ("Designs for uncertain positions")): the standard points
    /// `z_s = r_s (cos φ_s, sin φ_s)`, `r_s = sqrt(−2 ln(1 − (s + ½)/S))` (the mid-quantiles of
    /// the radius of a 2-D standard normal) and `φ_s = s·γ + k·γ/2` (`γ = π(3 − √5)`, the golden
    /// angle, turned by user), whitened so that their sample mean is exactly 0 and their sample
    /// covariance exactly `I`, then `p_{s,k} = μ_k + L_k z_s` with `L_k Lₖᵀ = Σ_k`. A point prior
    /// gives one sample (the means). Joint samples with a user behind the array or on an element
    /// are dropped; more than a quarter dropped (the samples' mean would move noticeably) is
    /// [`DesignError::PriorSamples`]. Returns the samples and
    /// their (equal) weights.
    pub fn samples(&self, ula: &Ula, count: usize) -> Result<(Vec<Vec<Polar>>, Vec<f64>), DesignError> {
        if count < 3 {
            return Err(DesignError::InvalidParameter {
                name: "prior samples",
                value: count as f64,
                constraint: "must be >= 3 (a 2-D sample covariance needs three points)",
            });
        }
        for (k, u) in self.means.iter().enumerate() {
            u.validate(k, ula)?;
        }
        if self.is_point() {
            return Ok((vec![self.means.clone()], vec![1.0]));
        }
        let golden = PI * (3.0 - 5f64.sqrt());
        let per_user: Vec<Vec<[f64; 2]>> = (0..self.means.len())
            .map(|k| {
                let raw: Vec<[f64; 2]> = (0..count)
                    .map(|s| {
                        let r = (-2.0 * (1.0 - (s as f64 + 0.5) / count as f64).ln()).sqrt();
                        let (sn, cs) = (s as f64 * golden + k as f64 * golden / 2.0).sin_cos();
                        [r * cs, r * sn]
                    })
                    .collect();
                whiten(&raw)
            })
            .collect();
        let mut out = Vec::with_capacity(count);
        for s in 0..count {
            let joint: Vec<Polar> = self
                .means
                .iter()
                .zip(&self.cov)
                .zip(&per_user)
                .map(|((mu, c), z)| {
                    let l = chol2(c);
                    let m = mu.to_cartesian();
                    let z = z[s];
                    Cartesian::new(m.x_m + l[0] * z[0], m.y_m + l[1] * z[0] + l[2] * z[1]).to_polar()
                })
                .collect();
            if joint.iter().enumerate().all(|(k, p)| p.validate(k, ula).is_ok()) {
                out.push(joint);
            }
        }
        if 4 * out.len() < 3 * count {
            return Err(DesignError::PriorSamples { valid: out.len(), samples: count });
        }
        let w = vec![1.0 / out.len() as f64; out.len()];
        Ok((out, w))
    }
}

/// `[l00, l10, l11]` with `L Lᵀ = Σ` for a positive semi-definite 2×2 `[Σxx, Σxy, Σyy]`.
fn chol2(c: &[f64; 3]) -> [f64; 3] {
    let a = c[0].max(0.0).sqrt();
    let b = if a > 0.0 { c[1] / a } else { 0.0 };
    [a, b, (c[2] - b * b).max(0.0).sqrt()]
}

/// Points with sample mean 0 and sample covariance `I` (`(1/S) Σ z zᵀ`) by mean removal and the
/// inverse Cholesky factor of their covariance.
fn whiten(z: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let n = z.len() as f64;
    let mean = [z.iter().map(|p| p[0]).sum::<f64>() / n, z.iter().map(|p| p[1]).sum::<f64>() / n];
    let c: Vec<[f64; 2]> = z.iter().map(|p| [p[0] - mean[0], p[1] - mean[1]]).collect();
    let cov = [
        c.iter().map(|p| p[0] * p[0]).sum::<f64>() / n,
        c.iter().map(|p| p[0] * p[1]).sum::<f64>() / n,
        c.iter().map(|p| p[1] * p[1]).sum::<f64>() / n,
    ];
    let l = chol2(&cov);
    c.iter()
        .map(|p| {
            let u = p[0] / l[0];
            [u, (p[1] - l[1] * u) / l[2]]
        })
        .collect()
}

/// `J = ∂η/∂p` at a polar position: `[[cos θ, sin θ], [−sin θ/d, cos θ/d]]` (rows d, θ; columns
/// x, y; docs/model.md §3).
fn jacobian(p: Polar) -> [[f64; 2]; 2] {
    p.jacobian_polar_wrt_cartesian()
}

/// `Jᵀ F J` for symmetric `F = [f00, f01, f11]`.
fn congruence_t(f: &[f64; 3], j: &[[f64; 2]; 2]) -> [f64; 3] {
    let fm = [[f[0], f[1]], [f[1], f[2]]];
    let mut out = [[0.0; 2]; 2];
    for (a, row) in out.iter_mut().enumerate() {
        for (b, o) in row.iter_mut().enumerate() {
            *o = (0..2).map(|p| (0..2).map(|q| j[p][a] * fm[p][q] * j[q][b]).sum::<f64>()).sum();
        }
    }
    [out[0][0], 0.5 * (out[0][1] + out[1][0]), out[1][1]]
}

/// `J Ψ Jᵀ` for symmetric `Ψ = [ψ00, ψ01, ψ11]`.
fn congruence(psi: &[f64; 3], j: &[[f64; 2]; 2]) -> [f64; 3] {
    let pm = [[psi[0], psi[1]], [psi[1], psi[2]]];
    let mut out = [[0.0; 2]; 2];
    for (a, row) in out.iter_mut().enumerate() {
        for (b, o) in row.iter_mut().enumerate() {
            *o = (0..2).map(|p| (0..2).map(|q| j[a][p] * pm[p][q] * j[b][q]).sum::<f64>()).sum();
        }
    }
    [out[0][0], 0.5 * (out[0][1] + out[1][0]), out[1][1]]
}

/// `A²` of a symmetric 2×2.
fn square(a: &[f64; 3]) -> [f64; 3] {
    [a[0] * a[0] + a[1] * a[1], a[0] * a[1] + a[1] * a[2], a[1] * a[1] + a[2] * a[2]]
}

fn inverse(e: &[f64; 3], what: impl FnOnce() -> String) -> Result<[f64; 3], Undefined> {
    invert2(e).ok_or_else(|| {
        Undefined(format!(
            "the {} is singular or ill-conditioned (E_xx = {:.3e}, E_xy = {:.3e}, E_yy = {:.3e} 1/m^2)",
            what(),
            e[0],
            e[1],
            e[2]
        ))
    })
}

/// A robust objective over a position prior's fixed samples: one [`DesignContext`] per sample
/// (docs/model.md §8 ("Designs for uncertain positions")).
#[derive(Debug, Clone)]
pub struct RobustContext {
    objective: Objective,
    samples: Vec<DesignContext>,
    weights: Vec<f64>,
    /// `J = ∂η/∂p` per sample and user.
    jac: Vec<Vec<[[f64; 2]; 2]>>,
}

impl RobustContext {
    /// A robust `objective` (one of [`Objective::ROBUST`]) for `partition` with delays in
    /// `[0, max_delay_s]` over `count` samples of `prior`. Every sample uses the same noise
    /// variances `noise_var` (those of the prior's means: the noise does not move with the users)
    /// and `snapshots`.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        ula: &Ula,
        band: &Band,
        partition: Partition,
        max_delay_s: f64,
        prior: &PositionPrior,
        count: usize,
        noise_var: &[f64],
        snapshots: usize,
        objective: Objective,
    ) -> Result<Self, DesignError> {
        if !objective.is_robust() {
            return Err(DesignError::Mismatch {
                what: "a robust context needs a robust objective (robust-…); point objectives",
                expected: 0,
                got: 1,
            });
        }
        let (positions, weights) = prior.samples(ula, count)?;
        let samples = positions
            .iter()
            .map(|users| DesignContext::new(ula, band, partition, max_delay_s, users, noise_var, snapshots))
            .collect::<Result<Vec<_>, _>>()?;
        let jac = positions.iter().map(|u| u.iter().map(|&p| jacobian(p)).collect()).collect();
        Ok(Self { objective, samples, weights, jac })
    }

    /// The objective.
    pub fn objective(&self) -> Objective {
        self.objective
    }

    /// The sample contexts (one per valid joint sample).
    pub fn samples(&self) -> &[DesignContext] {
        &self.samples
    }

    /// The sample weights (equal, summing to 1).
    pub fn weights(&self) -> &[f64] {
        &self.weights
    }

    fn first(&self) -> &DesignContext {
        &self.samples[0]
    }

    /// The partition.
    pub fn partition(&self) -> Partition {
        self.first().partition()
    }

    /// `t_max`, seconds.
    pub fn max_delay_s(&self) -> f64 {
        self.first().max_delay_s()
    }

    fn bound(&self) -> Bound {
        self.objective.bound()
    }

    fn base(&self) -> Objective {
        self.objective.per_sample()
    }

    fn check(&self, a: &AnalogConfig) -> Result<(), DesignError> {
        self.first().check(self.base(), a)
    }

    /// The objective's value at `analog`, metres.
    pub fn value(&self, analog: &AnalogConfig) -> Result<f64, DesignError> {
        self.check(analog)?;
        let p = Point::from_config(analog);
        let mut wss = self.workspaces();
        self.load(&p, &mut wss);
        self.eval(&mut wss, false).map_err(|Undefined(reason)| DesignError::UndefinedAtStart {
            objective: self.objective.name(),
            reason,
        })
    }

    /// The value and its analytic gradient with respect to the phases and the delays.
    pub fn gradient(&self, analog: &AnalogConfig) -> Result<ObjectiveGradient, DesignError> {
        self.check(analog)?;
        let p = Point::from_config(analog);
        let mut wss = self.workspaces();
        self.load(&p, &mut wss);
        let value = self.eval(&mut wss, true).map_err(|Undefined(reason)| DesignError::UndefinedAtStart {
            objective: self.objective.name(),
            reason,
        })?;
        let egrad = self.backward_ps(&mut wss);
        let phases = egrad.iter().zip(&p.ps).map(|(e, a)| (e.conj() * c64::new(0.0, 1.0) * a).re).collect();
        let base = self.base();
        let per: Vec<Vec<f64>> =
            self.samples.par_iter().zip(&wss).map(|(c, ws)| c.delay_gradient(base, ws)).collect();
        let mut delays = vec![0.0; p.delays.len()];
        for g in &per {
            for (d, v) in delays.iter_mut().zip(g) {
                *d += v;
            }
        }
        Ok(ObjectiveGradient { value, phases, delays })
    }

    fn workspaces(&self) -> Vec<Workspace> {
        vec![Workspace::default(); self.samples.len()]
    }

    /// Delays and forward map of every sample at `p`.
    fn load(&self, p: &Point, wss: &mut [Workspace]) {
        let base = self.base();
        self.samples.par_iter().zip(wss.par_iter_mut()).for_each(|(c, ws)| {
            c.set_delays(&p.delays, ws);
            c.forward(base, &p.ps, ws);
        });
    }

    /// Forward map of every sample for new phases (delays unchanged).
    fn forward(&self, ps: &[c64], wss: &mut [Workspace]) {
        let base = self.base();
        self.samples.par_iter().zip(wss.par_iter_mut()).for_each(|(c, ws)| c.forward(base, ps, ws));
    }

    /// The loss from every sample's `y`; with `grad`, also every sample's `g = ∂ℓ/∂ȳ`.
    fn eval(&self, wss: &mut [Workspace], grad: bool) -> Result<f64, Undefined> {
        let bound = self.bound();
        // Per sample (in parallel; collected in sample order, and the first undefined sample in
        // that order is the error reported, as a sequential loop would).
        let cart = self
            .samples
            .par_iter()
            .zip(wss.par_iter_mut())
            .enumerate()
            .map(|(s, (c, ws))| {
                let f = c
                    .user_fims(bound, ws)
                    .map_err(|Undefined(r)| Undefined(format!("prior sample {s}: {r}")))?;
                Ok(f.iter().zip(&self.jac[s]).map(|(f, j)| congruence_t(f, j)).collect::<Vec<_>>())
            })
            .collect::<Vec<Result<Vec<[f64; 3]>, Undefined>>>()
            .into_iter()
            .collect::<Result<Vec<_>, _>>()?;
        let kk = self.jac[0].len();
        let ns = self.samples.len();
        // Ψ^E per sample and user.
        let mut psi_e = vec![vec![[0.0f64; 3]; kk]; ns];
        let loss = match self.objective {
            Objective::RobustPeb(_) => {
                let mut p2 = 0.0;
                let mut inv = Vec::with_capacity(kk);
                for k in 0..kk {
                    let mut e = [0.0; 3];
                    for (s, w) in self.weights.iter().enumerate() {
                        for q in 0..3 {
                            e[q] += w * cart[s][k][q];
                        }
                    }
                    let i = inverse(&e, || format!("prior-expected Cartesian FIM of user {k}"))?;
                    p2 += i[0] + i[2];
                    inv.push(i);
                }
                let p = p2.sqrt();
                for (s, w) in self.weights.iter().enumerate() {
                    for k in 0..kk {
                        let sq = square(&inv[k]);
                        psi_e[s][k] = sq.map(|v| -0.5 * w * v / p);
                    }
                }
                p
            }
            Objective::RobustMeanPeb(_) | Objective::RobustWorstPeb(_) => {
                let mut pebs = Vec::with_capacity(ns);
                let mut invs = Vec::with_capacity(ns);
                for (s, row) in cart.iter().enumerate() {
                    let mut p2 = 0.0;
                    let mut inv = Vec::with_capacity(kk);
                    for (k, e) in row.iter().enumerate() {
                        let i = inverse(e, || format!("Cartesian FIM of user {k} at prior sample {s}"))?;
                        p2 += i[0] + i[2];
                        inv.push(i);
                    }
                    pebs.push(p2.sqrt());
                    invs.push(inv);
                }
                let (loss, coef): (f64, Vec<f64>) = if matches!(self.objective, Objective::RobustMeanPeb(_)) {
                    (self.weights.iter().zip(&pebs).map(|(w, p)| w * p).sum(), self.weights.clone())
                } else {
                    let mut best = 0;
                    for (s, p) in pebs.iter().enumerate() {
                        if *p > pebs[best] {
                            best = s;
                        }
                    }
                    let mut c = vec![0.0; ns];
                    c[best] = 1.0;
                    (pebs[best], c)
                };
                for s in 0..ns {
                    for k in 0..kk {
                        let sq = square(&invs[s][k]);
                        psi_e[s][k] = sq.map(|v| -0.5 * coef[s] * v / pebs[s]);
                    }
                }
                loss
            }
            _ => unreachable!("RobustContext::new accepts only robust objectives"),
        };
        if !loss.is_finite() {
            return Err(Undefined(format!("the robust objective is not finite ({loss:e} m)")));
        }
        if grad {
            self.samples.par_iter().zip(wss.par_iter_mut()).enumerate().for_each(|(s, (c, ws))| {
                let psi: Vec<[f64; 3]> =
                    psi_e[s].iter().zip(&self.jac[s]).map(|(p, j)| congruence(p, j)).collect();
                c.gradient_from_psi(bound, &psi, ws);
            });
        }
        Ok(loss)
    }

    /// `Σ_s egrad_s` (after `eval` with `grad`).
    fn backward_ps(&self, wss: &mut [Workspace]) -> Vec<c64> {
        let base = self.base();
        let n = self.partition().elements();
        let per: Vec<Vec<c64>> = self
            .samples
            .par_iter()
            .zip(wss.par_iter_mut())
            .map(|(c, ws)| {
                let mut e = vec![ZERO; n];
                c.backward_ps(base, ws, &mut e);
                e
            })
            .collect();
        let mut out = vec![ZERO; n];
        for e in &per {
            for (o, v) in out.iter_mut().zip(e) {
                *o += v;
            }
        }
        out
    }
}

/// The robust objective as a function of the phase shifters, delays fixed (for manifold-opt).
struct RobustProblem<'a> {
    ctx: &'a RobustContext,
    wss: Vec<Workspace>,
}

impl Problem<c64> for RobustProblem<'_> {
    fn cost_and_egrad(&mut self, x: &[c64], egrad: &mut [c64]) -> f64 {
        self.ctx.forward(x, &mut self.wss);
        match self.ctx.eval(&mut self.wss, true) {
            Ok(l) => {
                egrad.copy_from_slice(&self.ctx.backward_ps(&mut self.wss));
                l
            }
            Err(_) => {
                egrad.fill(ZERO);
                f64::INFINITY
            }
        }
    }
}

/// The alternation's state for a robust objective.
struct RobustState<'a> {
    ctx: &'a RobustContext,
    point: Point,
    wss: Vec<Workspace>,
    loss: f64,
}

impl<'a> RobustState<'a> {
    fn new(ctx: &'a RobustContext, start: &AnalogConfig) -> Result<Self, DesignError> {
        let point = Point::from_config(start);
        let mut wss = ctx.workspaces();
        ctx.load(&point, &mut wss);
        let loss = ctx.eval(&mut wss, false).map_err(|Undefined(reason)| DesignError::UndefinedAtStart {
            objective: ctx.objective.name(),
            reason,
        })?;
        Ok(Self { ctx, point, wss, loss })
    }

    fn resync(&mut self) -> Result<f64, DesignError> {
        self.ctx.load(&self.point, &mut self.wss);
        self.ctx.eval(&mut self.wss, false).map_err(|Undefined(reason)| DesignError::BecameUndefined {
            objective: self.ctx.objective.name(),
            reason,
        })
    }

    fn ps_step(&mut self, options: &DesignOptions) -> Result<(), DesignError> {
        let before = self.point.ps.clone();
        let solver = ConjugateGradient::new(BetaRule::PolakRibiere).line_search(Armijo::default()).stopping(
            StoppingCriteria::default()
                .max_iterations(options.ps_iterations)
                .and_then(|s| s.grad_norm_abs(0.0))
                .and_then(|s| s.grad_norm_rel(1e-9))
                .and_then(|s| s.rel_cost_change(1e-12))?,
        );
        let mut prob = RobustProblem { ctx: self.ctx, wss: self.wss.clone() };
        let sol = solver.solve(&ComplexCircle::new(self.point.ps.len()), &mut prob, &self.point.ps)?;
        if sol.cost < self.loss {
            self.point.ps = sol.point;
        }
        match self.resync() {
            Ok(l) if l <= self.loss => self.loss = l,
            _ => {
                self.point.ps = before;
                self.loss = self.resync()?;
            }
        }
        Ok(())
    }

    /// The TTD step, one delay at a time (docs/design.md "TTD step"): `β_m` of the linearised
    /// change is the sum over samples of each sample's `Σ_c conj(G'_{m,c,i}) h_{m,c}`.
    fn ttd_step(&mut self, update: TtdUpdate) -> Result<usize, DesignError> {
        let ctx = self.ctx;
        let c0 = ctx.first();
        let part = c0.partition();
        let kk = c0.users().len();
        let cols: Vec<usize> =
            c0.kinds(ctx.base()).iter().flat_map(|&kind| (0..kk).map(move |k| c0.col(kind, k))).collect();
        let (mm, cc, nd, gg, ns) =
            (c0.subcarriers(), c0.cols(), part.rf_chains(), part.ttds(), part.elements_per_ttd());
        let freqs = c0.frequencies().to_vec();
        let t_max = ctx.max_delay_s();
        let nc = cols.len();
        let mut accepted = 0;
        for q in 0..gg {
            let i = q / part.ttds_per_chain();
            let remove = |wss: &mut [Workspace]| {
                for ws in wss.iter_mut() {
                    for m in 0..mm {
                        for &c in &cols {
                            let v = ws.tau[m * gg + q] * ws.h[(m * cc + c) * gg + q];
                            ws.y[(m * cc + c) * nd + i] -= v;
                        }
                    }
                }
            };
            let saved: Vec<Vec<c64>> = self
                .wss
                .iter()
                .map(|ws| {
                    (0..mm).flat_map(|m| cols.iter().map(move |&c| ws.y[(m * cc + c) * nd + i])).collect()
                })
                .collect();
            let restore = |wss: &mut [Workspace]| {
                for (ws, sv) in wss.iter_mut().zip(&saved) {
                    for m in 0..mm {
                        for (j, &c) in cols.iter().enumerate() {
                            ws.y[(m * cc + c) * nd + i] = sv[m * nc + j];
                        }
                    }
                }
            };
            remove(&mut self.wss);
            if ctx.eval(&mut self.wss, true).is_err() {
                restore(&mut self.wss);
                if ctx.eval(&mut self.wss, true).is_err() {
                    continue;
                }
                remove(&mut self.wss);
            }
            let beta: Vec<c64> = (0..mm)
                .map(|m| {
                    self.wss
                        .iter()
                        .map(|ws| {
                            cols.iter()
                                .map(|&c| ws.g[(m * cc + c) * nd + i].conj() * ws.h[(m * cc + c) * gg + q])
                                .sum::<c64>()
                        })
                        .sum()
                })
                .collect();
            let (t_new, psi) = if update == TtdUpdate::DelayAndPhase {
                let (t, p) = max_envelope(&freqs, &beta, t_max.min(1.0 / (freqs[1] - freqs[0])));
                (t, PI - p.arg())
            } else {
                (crate::design::min_real_part(&freqs, &beta, t_max), 0.0)
            };
            let rot = c64::from_polar(1.0, psi);
            for ws in self.wss.iter_mut() {
                for (m, &f) in freqs.iter().enumerate() {
                    let tau = ttd_phasor(f, t_new) * rot;
                    for &c in &cols {
                        let v = tau * ws.h[(m * cc + c) * gg + q];
                        ws.y[(m * cc + c) * nd + i] += v;
                    }
                }
            }
            match ctx.eval(&mut self.wss, false) {
                Ok(l) if l < self.loss => {
                    self.loss = l;
                    self.point.delays[q] = t_new;
                    for ws in self.wss.iter_mut() {
                        for (m, &f) in freqs.iter().enumerate() {
                            ws.tau[m * gg + q] = ttd_phasor(f, t_new);
                            for &c in &cols {
                                ws.h[(m * cc + c) * gg + q] *= rot;
                            }
                        }
                    }
                    for a in &mut self.point.ps[q * ns..(q + 1) * ns] {
                        *a *= rot;
                    }
                    accepted += 1;
                }
                _ => restore(&mut self.wss),
            }
        }
        if accepted > 0 {
            for a in &mut self.point.ps {
                *a /= a.norm();
            }
            self.loss = self.resync()?;
        }
        Ok(accepted)
    }

    fn to_config(&self) -> Result<AnalogConfig, DesignError> {
        let part = self.ctx.partition();
        let nt = part.ttds_per_chain();
        let mut delays = self.point.delays.clone();
        for row in delays.chunks_mut(nt) {
            let lo = row.iter().copied().fold(f64::INFINITY, f64::min);
            for t in row {
                *t = (*t - lo).max(0.0);
            }
        }
        let phases = self.point.ps.iter().map(|a| a.arg().rem_euclid(TAU)).collect();
        Ok(AnalogConfig::new(part, phases, delays, self.ctx.max_delay_s())?)
    }
}

/// Alternates PS and TTD steps on a robust objective from `start` (as [`crate::design`] does for a
/// point objective; docs/design.md "Robust objectives"): the PS step is Riemannian CG on all
/// phases, the TTD step the coordinate search with `β` summed over the samples
/// ([`TtdUpdate::DelayAndPhase`] or [`TtdUpdate::DelayOnly`]; [`TtdUpdate::Gradient`] is refused).
/// The objective never gets worse.
pub fn design_robust(
    ctx: &RobustContext,
    options: &DesignOptions,
    start: &AnalogConfig,
) -> Result<Design, DesignError> {
    if options.ttd_update == TtdUpdate::Gradient {
        return Err(DesignError::Unsupported {
            what: "the gradient TTD update with a robust objective (use delay-and-phase or delay-only)",
        });
    }
    // The options' own checks.
    options.validate()?;
    ctx.check(start)?;
    let t0 = Instant::now();
    let mut st = RobustState::new(ctx, start)?;
    let objective = ctx.objective;
    let mut info = DesignInfo {
        objective,
        values: vec![st.loss],
        converged: false,
        ttd_accepted: 0,
        ps_seconds: 0.0,
        ttd_seconds: 0.0,
        seconds: 0.0,
    };
    let delays_matter = ctx.max_delay_s() > 0.0 && ctx.first().subcarriers() > 1;
    for _ in 0..options.max_alternations {
        let before = st.loss;
        let tp = Instant::now();
        st.ps_step(options)?;
        info.ps_seconds += tp.elapsed().as_secs_f64();
        if delays_matter {
            let tt = Instant::now();
            info.ttd_accepted += st.ttd_step(options.ttd_update)?;
            info.ttd_seconds += tt.elapsed().as_secs_f64();
        }
        info.values.push(st.loss);
        if before - st.loss <= options.rel_tol * before.abs() {
            info.converged = true;
            break;
        }
    }
    let analog = st.to_config()?;
    info.seconds = t0.elapsed().as_secs_f64();
    Ok(Design { analog, info })
}

/// The starts of a robust design: `extra` (e.g. the current setting of Algorithm 2), the split
/// focus at the prior's means and a true-time-delay focus on each mean (as
/// [`crate::default_starts`] for a point PEB objective). The alternation runs from the start with
/// the best robust value only (docs/design.md "Robust objectives": the design-time budget).
pub fn design_robust_best_start(
    ctx: &RobustContext,
    ula: &Ula,
    band: &Band,
    means: &[Polar],
    options: &DesignOptions,
    extra: &[AnalogConfig],
) -> Result<Design, DesignError> {
    let t0 = Instant::now();
    let (p, t) = (ctx.partition(), ctx.max_delay_s());
    let mut starts = extra.to_vec();
    starts.push(split_focus(ula, band, p, t, means)?);
    if means.len() > 1 {
        for &u in means {
            starts.push(presets::ttd_focus(ula, band, p, t, u)?);
        }
    }
    let mut best: Option<(f64, &AnalogConfig)> = None;
    let mut last_err = None;
    for s in &starts {
        match ctx.value(s) {
            Ok(v) if best.is_none_or(|b| v < b.0) => best = Some((v, s)),
            Ok(_) => {}
            Err(e @ DesignError::UndefinedAtStart { .. }) => last_err = Some(e),
            Err(e) => return Err(e),
        }
    }
    let (_, start) = best.ok_or_else(|| last_err.unwrap_or(DesignError::NoStarts))?;
    let mut d = design_robust(ctx, options, start)?;
    d.info.seconds = t0.elapsed().as_secs_f64();
    Ok(d)
}

/// Designs a robust objective for the setup's partition over `count` samples of `prior`, with
/// delays limited to `t_design ≤ t_max` in the design and the setting returned for the setup's
/// `t_max` (the robust counterpart of [`crate::design_at`]); `extra` are additional starts.
/// The record's positions are the prior's means.
pub fn design_robust_at(
    setup: &Setup,
    t_design: f64,
    prior: &PositionPrior,
    count: usize,
    objective: Objective,
    options: &DesignOptions,
    extra: &[AnalogConfig],
) -> Result<PositionedDesign, DesignError> {
    let (sc, partition, max_delay_s) = (&setup.scenario, setup.partition, setup.max_delay_s);
    setup.check_design_delay(t_design)?;
    if prior.means().len() != sc.users().len() {
        return Err(DesignError::Mismatch {
            what: "prior means vs scenario users",
            expected: sc.users().len(),
            got: prior.means().len(),
        });
    }
    let (ula, band) = (sc.ula(), sc.band());
    let nv = nf_channel::signal::noise_variances(&band.frequencies_hz(), prior.means(), sc.snr());
    let ctx =
        RobustContext::new(ula, band, partition, t_design, prior, count, &nv, sc.snapshots(), objective)?;
    let extra: Vec<AnalogConfig> = extra
        .iter()
        .map(|a| {
            let delays: Vec<f64> = a.delays_s().iter().map(|t| t.min(t_design)).collect();
            AnalogConfig::new(partition, a.phases_rad().to_vec(), delays, t_design)
        })
        .collect::<Result<_, _>>()?;
    let d = design_robust_best_start(&ctx, ula, band, prior.means(), options, &extra)?;
    let analog = AnalogConfig::new(
        partition,
        d.analog.phases_rad().to_vec(),
        d.analog.delays_s().to_vec(),
        max_delay_s,
    )?;
    Ok(PositionedDesign { analog, positions: prior.means().to_vec(), info: d.info })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The whitened standard points have sample mean 0 and covariance `I` to rounding (1e-12),
    /// and the samples of a prior reproduce its mean and covariance in Cartesian coordinates.
    #[test]
    fn samples_match_the_prior_moments() {
        let ula = Ula::new(256, 5e-4).unwrap();
        let means = vec![Polar::new(8.0, 0.5), Polar::new(6.0, -0.3)];
        let cov = vec![[0.25, 0.1, 0.16], [1.0, 0.0, 1.0]];
        let prior = PositionPrior::new(means.clone(), cov.clone()).unwrap();
        for count in [3, 4, 16, 64] {
            let (s, w) = prior.samples(&ula, count).unwrap();
            assert_eq!(s.len(), count);
            assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-15);
            for k in 0..2 {
                let pts: Vec<Cartesian> = s.iter().map(|j| j[k].to_cartesian()).collect();
                let m = means[k].to_cartesian();
                let n = count as f64;
                let mx = pts.iter().map(|p| p.x_m).sum::<f64>() / n;
                let my = pts.iter().map(|p| p.y_m).sum::<f64>() / n;
                assert!((mx - m.x_m).abs() < 1e-12 && (my - m.y_m).abs() < 1e-12, "mean {count}");
                let cxx = pts.iter().map(|p| (p.x_m - mx).powi(2)).sum::<f64>() / n;
                let cxy = pts.iter().map(|p| (p.x_m - mx) * (p.y_m - my)).sum::<f64>() / n;
                let cyy = pts.iter().map(|p| (p.y_m - my).powi(2)).sum::<f64>() / n;
                for (a, b) in [cxx, cxy, cyy].iter().zip(&cov[k]) {
                    assert!((a - b).abs() < 1e-12, "covariance {count}: {a} vs {b}");
                }
            }
        }
    }

    /// The sample set is a pure function of the prior and the count (no hidden state).
    #[test]
    fn samples_are_deterministic_and_a_point_prior_is_one_sample() {
        let ula = Ula::new(256, 5e-4).unwrap();
        let prior = PositionPrior::isotropic(vec![Polar::new(8.0, 0.5)], 0.5).unwrap();
        assert_eq!(prior.samples(&ula, 16).unwrap(), prior.samples(&ula, 16).unwrap());
        let point = PositionPrior::isotropic(vec![Polar::new(8.0, 0.5)], 0.0).unwrap();
        let (s, w) = point.samples(&ula, 16).unwrap();
        assert_eq!((s, w), (vec![vec![Polar::new(8.0, 0.5)]], vec![1.0]));
    }

    /// Bad priors are typed errors.
    #[test]
    fn bad_priors_are_typed_errors() {
        let ula = Ula::new(256, 5e-4).unwrap();
        let u = vec![Polar::new(8.0, 0.5)];
        assert!(PositionPrior::isotropic(u.clone(), f64::NAN).is_err());
        assert!(PositionPrior::isotropic(u.clone(), -1.0).is_err());
        assert!(PositionPrior::new(u.clone(), vec![[1.0, 2.0, 1.0]]).is_err());
        assert!(PositionPrior::new(u.clone(), vec![]).is_err());
        let p = PositionPrior::isotropic(u.clone(), 0.5).unwrap();
        assert!(p.samples(&ula, 2).is_err());
        // A prior so wide that most samples fall behind the array.
        let near = PositionPrior::isotropic(vec![Polar::new(0.05, 0.0)], 10.0).unwrap();
        assert!(matches!(near.samples(&ula, 16), Err(DesignError::PriorSamples { .. })));
    }

    /// `Jᵀ(J Ψ Jᵀ)`-consistency: `tr(Ψ^E JᵀFJ) = tr((JΨ^EJᵀ) F)` for random symmetric matrices.
    #[test]
    fn congruences_are_adjoint() {
        let j = jacobian(Polar::new(7.0, 0.4));
        let f = [3.0, -0.7, 2.0];
        let p = [0.3, 0.9, -1.1];
        let tr = |a: &[f64; 3], b: &[f64; 3]| a[0] * b[0] + 2.0 * a[1] * b[1] + a[2] * b[2];
        let lhs = tr(&p, &congruence_t(&f, &j));
        let rhs = tr(&congruence(&p, &j), &f);
        assert!((lhs - rhs).abs() < 1e-14 * lhs.abs().max(1.0));
    }
}
