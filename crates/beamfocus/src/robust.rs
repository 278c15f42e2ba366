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
//!
//! On a planar array ([`RobustContext::new_planar`], docs/model.md §10) the prior is 3-D
//! ([`PlanarPositionPrior`], isotropic in `(x, y, z)`), every sample is a planar
//! [`DesignContext`] with 3×3 polar FIMs over `(d, θ, φ)`, `J = ∂(d, θ, φ)/∂(x, y, z)` is 3×3 and
//! the same three combinations apply; with one row it is the linear context to the last bit.

use std::f64::consts::{PI, TAU};
use std::time::Instant;

use faer::c64;
use fim_crb::Bound;
use hybrid_array::planar::ttd_focus_planar;
use hybrid_array::{AnalogConfig, Partition, presets};
use manifold_opt::{
    Armijo, BetaRule, ComplexCircle, ConjugateGradient, Problem, Solver, StoppingCriteria, TrialCost,
};
use nf_channel::{Band, Cartesian, Cartesian3, PlanarScenario, Polar, Spherical, Ula, Ura};
use rayon::prelude::*;

use crate::context::{Point, Undefined, Workspace, invert2, invert3, ttd_phasor, unpack3};
use crate::design::{EnvelopeGrid, max_envelope_on};
use crate::kernel::PsKernel;
use crate::{
    Design, DesignContext, DesignError, DesignInfo, DesignOptions, Objective, ObjectiveGradient,
    PlanarPositionedDesign, PositionedDesign, Setup, TtdUpdate, split_focus, split_focus_planar,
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

/// An isotropic Gaussian prior over each user's **3-D** Cartesian position on a planar array,
/// `p_k ~ N(μ_k, σ² I₃)` in `(x, y, z)` (docs/model.md §8 ("Designs for uncertain positions"),
/// §10; docs/design.md "Robust objectives on planar arrays").
#[derive(Debug, Clone, PartialEq)]
pub struct PlanarPositionPrior {
    means: Vec<Spherical>,
    sigma_m: f64,
}

impl PlanarPositionPrior {
    /// `N(μ_k, σ² I₃)` for every user (`σ` finite and `≥ 0` m).
    pub fn isotropic(means: Vec<Spherical>, sigma_m: f64) -> Result<Self, DesignError> {
        if means.is_empty() {
            return Err(DesignError::NoUsers);
        }
        if !(sigma_m.is_finite() && sigma_m >= 0.0) {
            return Err(DesignError::InvalidParameter {
                name: "prior sigma",
                value: sigma_m,
                constraint: "must be finite and >= 0 m",
            });
        }
        Ok(Self { means, sigma_m })
    }

    /// The means `(d, θ, φ)`.
    pub fn means(&self) -> &[Spherical] {
        &self.means
    }

    /// `σ`, metres.
    pub fn sigma_m(&self) -> f64 {
        self.sigma_m
    }

    /// The 2-D prior of a one-row array (`φ = 0`): [`PositionPrior::isotropic`] of `(d, θ)`.
    fn azimuthal(&self) -> Result<PositionPrior, DesignError> {
        PositionPrior::isotropic(self.means.iter().map(|u| u.azimuthal()).collect(), self.sigma_m)
    }

    /// `count` deterministic joint samples (docs/model.md §8, docs/design.md "Robust objectives on
    /// planar arrays"). On a planar array (`rows ≥ 2`): the standard points `z_s = r_s u_s`,
    /// `r_s = F⁻¹((s + ½)/S)` with `F` the CDF of the radius of a 3-D standard normal (the
    /// chi distribution with 3 degrees of freedom), the unit directions `u_s = (√(1−w²) cos ψ,
    /// √(1−w²) sin ψ, w)`, `w = 1 − 2 frac(½ + s/g)`, `ψ = 2π frac(½ + s/g²) + k·γ/2` (`g` the
    /// plastic number, the low-discrepancy R₂ sequence; `γ` the golden angle, turned by user),
    /// whitened so that their sample mean is exactly 0 and their sample covariance exactly `I₃`,
    /// then `p_{s,k} = μ_k + σ z_s`. Joint samples with a user not in front of the array
    /// (`|θ|, |φ| < π/2`) or on an element are dropped; more than a quarter dropped is
    /// [`DesignError::PriorSamples`]. On a one-row array: the samples of the 2-D prior
    /// ([`PositionPrior::samples`], `φ = 0`). A point prior gives one sample (the means).
    pub fn samples(&self, ura: &Ura, count: usize) -> Result<(Vec<Vec<Spherical>>, Vec<f64>), DesignError> {
        for (k, u) in self.means.iter().enumerate() {
            u.validate(k, ura)?;
        }
        if !ura.is_planar() {
            let (s, w) = self.azimuthal()?.samples(&ura.row(), count)?;
            let s = s.into_iter().map(|j| j.into_iter().map(Spherical::from_polar).collect()).collect();
            return Ok((s, w));
        }
        if count < 4 {
            return Err(DesignError::InvalidParameter {
                name: "prior samples",
                value: count as f64,
                constraint: "must be >= 4 on a planar array (a 3-D sample covariance needs four points)",
            });
        }
        if self.sigma_m == 0.0 {
            return Ok((vec![self.means.clone()], vec![1.0]));
        }
        let golden = PI * (3.0 - 5f64.sqrt());
        // The plastic number, root of g³ = g + 1 (R₂ sequence).
        let g = 1.324_717_957_244_746_f64;
        let frac = |v: f64| v - v.floor();
        let per_user: Vec<Vec<[f64; 3]>> = (0..self.means.len())
            .map(|k| {
                let raw: Vec<[f64; 3]> = (0..count)
                    .map(|s| {
                        let r = chi3_quantile((s as f64 + 0.5) / count as f64);
                        let w = 1.0 - 2.0 * frac(0.5 + s as f64 / g);
                        let psi = TAU * frac(0.5 + s as f64 / (g * g)) + k as f64 * golden / 2.0;
                        let (sn, cs) = psi.sin_cos();
                        let rho = (1.0 - w * w).max(0.0).sqrt();
                        [r * rho * cs, r * rho * sn, r * w]
                    })
                    .collect();
                whiten3(&raw)
            })
            .collect();
        let mut out = Vec::with_capacity(count);
        for s in 0..count {
            let joint: Vec<Spherical> = self
                .means
                .iter()
                .zip(&per_user)
                .map(|(mu, z)| {
                    let m = mu.to_cartesian();
                    let z = z[s];
                    let sg = self.sigma_m;
                    Cartesian3::new(m.x_m + sg * z[0], m.y_m + sg * z[1], m.z_m + sg * z[2]).to_spherical()
                })
                .collect();
            if joint.iter().enumerate().all(|(k, p)| p.validate(k, ura).is_ok()) {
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

/// The CDF of the radius of a 3-D standard normal (chi, 3 degrees of freedom):
/// `F(r) = P(3/2, r²/2)`, the regularised lower incomplete gamma function by its series
/// `P(a, x) = xᵃ e⁻ˣ / Γ(a) Σ_n xⁿ / (a (a+1) ⋯ (a+n))` (positive terms, no cancellation),
/// `Γ(3/2) = √π / 2`.
fn chi3_cdf(r: f64) -> f64 {
    if r <= 0.0 {
        return 0.0;
    }
    let x = 0.5 * r * r;
    let (mut term, mut sum) = (1.0 / 1.5, 1.0 / 1.5);
    for n in 1..2000 {
        term *= x / (1.5 + n as f64);
        sum += term;
        if term < 1e-17 * sum {
            break;
        }
    }
    (x.powf(1.5) * (-x).exp() * sum / (0.5 * PI.sqrt())).min(1.0)
}

/// `F⁻¹(p)` of [`chi3_cdf`] by bisection on `[0, 12]` (`F(12) = 1 − 4e-30`), `0 < p < 1`.
fn chi3_quantile(p: f64) -> f64 {
    let (mut lo, mut hi) = (0.0f64, 12.0f64);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if chi3_cdf(mid) < p {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// 3-D points with sample mean 0 and sample covariance `I₃` (mean removal and the inverse
/// Cholesky factor of their covariance, as [`whiten`]).
fn whiten3(z: &[[f64; 3]]) -> Vec<[f64; 3]> {
    let n = z.len() as f64;
    let mean: [f64; 3] = std::array::from_fn(|a| z.iter().map(|p| p[a]).sum::<f64>() / n);
    let c: Vec<[f64; 3]> = z.iter().map(|p| std::array::from_fn(|a| p[a] - mean[a])).collect();
    let cov = |a: usize, b: usize| c.iter().map(|p| p[a] * p[b]).sum::<f64>() / n;
    let l00 = cov(0, 0).sqrt();
    let (l10, l20) = (cov(1, 0) / l00, cov(2, 0) / l00);
    let l11 = (cov(1, 1) - l10 * l10).sqrt();
    let l21 = (cov(2, 1) - l20 * l10) / l11;
    let l22 = (cov(2, 2) - l20 * l20 - l21 * l21).sqrt();
    c.iter()
        .map(|p| {
            let w0 = p[0] / l00;
            let w1 = (p[1] - l10 * w0) / l11;
            [w0, w1, (p[2] - l20 * w0 - l21 * w1) / l22]
        })
        .collect()
}

/// `Jᵀ F J` for a packed symmetric 3×3 `F = [f00, f01, f11, f02, f12, f22]` (the layout of the
/// planar FIMs, docs/model.md §10).
fn congruence3_t(f: &[f64; 6], j: &[[f64; 3]; 3]) -> [f64; 6] {
    let fm = unpack3(f);
    let m: [[f64; 3]; 3] = std::array::from_fn(|a| {
        std::array::from_fn(|b| {
            (0..3).map(|p| (0..3).map(|q| j[p][a] * fm[p][q] * j[q][b]).sum::<f64>()).sum()
        })
    });
    pack3(&m)
}

/// `J Ψ Jᵀ` for a packed symmetric 3×3 `Ψ`.
fn congruence3(psi: &[f64; 6], j: &[[f64; 3]; 3]) -> [f64; 6] {
    let pm = unpack3(psi);
    let m: [[f64; 3]; 3] = std::array::from_fn(|a| {
        std::array::from_fn(|b| {
            (0..3).map(|p| (0..3).map(|q| j[a][p] * pm[p][q] * j[b][q]).sum::<f64>()).sum()
        })
    });
    pack3(&m)
}

/// The packed upper triangle of a 3×3 (off-diagonals symmetrised).
fn pack3(m: &[[f64; 3]; 3]) -> [f64; 6] {
    [
        m[0][0],
        0.5 * (m[0][1] + m[1][0]),
        m[1][1],
        0.5 * (m[0][2] + m[2][0]),
        0.5 * (m[1][2] + m[2][1]),
        m[2][2],
    ]
}

/// The packed symmetric matrices the robust combination works on: 2×2 `[a00, a01, a11]` (linear
/// arrays) and 3×3 `[a00, a01, a11, a02, a12, a22]` (planar ones).
trait Sym: Copy + Send + Sync {
    const ZERO: Self;
    fn entries(&self) -> &[f64];
    fn entries_mut(&mut self) -> &mut [f64];
    fn inv(&self, what: impl FnOnce() -> String) -> Result<Self, Undefined>;
    fn trace(&self) -> f64;
    fn sq(&self) -> Self;
    fn map_entries(&self, f: impl Fn(f64) -> f64) -> Self;
}

impl Sym for [f64; 3] {
    const ZERO: Self = [0.0; 3];
    fn entries(&self) -> &[f64] {
        self
    }
    fn entries_mut(&mut self) -> &mut [f64] {
        self
    }
    fn inv(&self, what: impl FnOnce() -> String) -> Result<Self, Undefined> {
        inverse(self, what)
    }
    fn trace(&self) -> f64 {
        self[0] + self[2]
    }
    fn sq(&self) -> Self {
        square(self)
    }
    fn map_entries(&self, f: impl Fn(f64) -> f64) -> Self {
        self.map(f)
    }
}

impl Sym for [f64; 6] {
    const ZERO: Self = [0.0; 6];
    fn entries(&self) -> &[f64] {
        self
    }
    fn entries_mut(&mut self) -> &mut [f64] {
        self
    }
    fn inv(&self, what: impl FnOnce() -> String) -> Result<Self, Undefined> {
        invert3(self).ok_or_else(|| {
            Undefined(format!(
                "the {} is singular or ill-conditioned (E_xx = {:.3e}, E_yy = {:.3e}, E_zz = {:.3e} 1/m^2)",
                what(),
                self[0],
                self[2],
                self[5]
            ))
        })
    }
    fn trace(&self) -> f64 {
        self[0] + self[2] + self[5]
    }
    fn sq(&self) -> Self {
        let a = unpack3(self);
        let m: [[f64; 3]; 3] =
            std::array::from_fn(|r| std::array::from_fn(|c| (0..3).map(|i| a[r][i] * a[i][c]).sum()));
        pack3(&m)
    }
    fn map_entries(&self, f: impl Fn(f64) -> f64) -> Self {
        self.map(f)
    }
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
    /// `J = ∂η/∂p` per sample and user (linear arrays; empty on a planar one).
    jac: Vec<Vec<[[f64; 2]; 2]>>,
    /// `J = ∂η/∂p` (3×3, rows `d, θ, φ`, columns `x, y, z`) per sample and user on a planar array.
    jac3: Option<Vec<Vec<[[f64; 3]; 3]>>>,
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
        Ok(Self { objective, samples, weights, jac, jac3: None })
    }

    /// A robust `objective` on the planar array `ura` over `count` samples of the 3-D `prior`
    /// (docs/model.md §8, §10; docs/design.md "Robust objectives on planar arrays"): each sample is
    /// a [`DesignContext::new_planar`], its 3×3 polar FIMs map to Cartesian ones
    /// `E = Jᵀ F J` (`J = ∂(d, θ, φ)/∂(x, y, z)`) and the PEBs are `sqrt(Σ_k tr E_k⁻¹)` over
    /// `(x, y, z)`; the gradients go back through `Ψ = J Ψ^E Jᵀ`. The other arguments as
    /// [`Self::new`]. With `rows = 1` this is [`Self::new`] on the row with the 2-D prior of
    /// the same `σ`, to the last bit.
    #[allow(clippy::too_many_arguments)]
    pub fn new_planar(
        ura: &Ura,
        band: &Band,
        partition: Partition,
        max_delay_s: f64,
        prior: &PlanarPositionPrior,
        count: usize,
        noise_var: &[f64],
        snapshots: usize,
        objective: Objective,
    ) -> Result<Self, DesignError> {
        if !ura.is_planar() {
            for (k, u) in prior.means().iter().enumerate() {
                u.validate(k, ura)?;
            }
            let p2 = prior.azimuthal()?;
            return Self::new(
                &ura.row(),
                band,
                partition,
                max_delay_s,
                &p2,
                count,
                noise_var,
                snapshots,
                objective,
            );
        }
        if !objective.is_robust() {
            return Err(DesignError::Mismatch {
                what: "a robust context needs a robust objective (robust-…); point objectives",
                expected: 0,
                got: 1,
            });
        }
        let (positions, weights) = prior.samples(ura, count)?;
        let samples = positions
            .iter()
            .map(|users| {
                DesignContext::new_planar(ura, band, partition, max_delay_s, users, noise_var, snapshots)
            })
            .collect::<Result<Vec<_>, _>>()?;
        let jac3 = positions
            .iter()
            .map(|u| u.iter().map(|&p| p.jacobian_spherical_wrt_cartesian()).collect())
            .collect();
        Ok(Self { objective, samples, weights, jac: Vec::new(), jac3: Some(jac3) })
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

    /// The loss from every sample's `y`; with `grad`, also every sample's `g = ∂ℓ/∂ȳ`.
    fn eval(&self, wss: &mut [Workspace], grad: bool) -> Result<f64, Undefined> {
        let (loss, psi) = self.eval_keep(wss, grad)?;
        if let Some(psi) = psi {
            self.apply_psi(&psi, wss, 0..self.partition().rf_chains());
        }
        Ok(loss)
    }

    /// The loss and the rows `rows` of every sample's `g` (bit for bit those of
    /// `eval(wss, true)`; the other rows are left as they were): the TTD step of a chain reads
    /// only its row.
    fn eval_rows(&self, wss: &mut [Workspace], rows: std::ops::Range<usize>) -> Result<f64, Undefined> {
        let (loss, psi) = self.eval_keep(wss, true)?;
        if let Some(psi) = psi {
            self.apply_psi(&psi, wss, rows);
        }
        Ok(loss)
    }

    /// The loss from every sample's `y` and, with `want_psi`, every sample's polar
    /// `Ψ_s = ∂ℓ/∂F_s`; the projections stay in `wss`, so that [`Self::apply_psi`] completes the
    /// gradient later (together bit for bit `eval(wss, true)`).
    fn eval_keep(
        &self,
        wss: &mut [Workspace],
        want_psi: bool,
    ) -> Result<(f64, Option<SamplePsi>), Undefined> {
        let bound = self.bound();
        if let Some(jac3) = &self.jac3 {
            return self.eval_planar(jac3, wss, want_psi);
        }
        // Per sample (in parallel; collected in sample order, and the first undefined sample in
        // that order is the error reported, as a sequential loop would).
        let cart = self
            .samples
            .par_iter()
            .zip(wss.par_iter_mut())
            .enumerate()
            .map(|(s, (c, ws))| {
                let f = c
                    .user_fims(bound, ws, want_psi)
                    .map_err(|Undefined(r)| Undefined(format!("prior sample {s}: {r}")))?;
                Ok(f.iter().zip(&self.jac[s]).map(|(f, j)| congruence_t(f, j)).collect::<Vec<_>>())
            })
            .collect::<Vec<Result<Vec<[f64; 3]>, Undefined>>>()
            .into_iter()
            .collect::<Result<Vec<_>, _>>()?;
        let (loss, psi_e) = self.combine(&cart)?;
        if !want_psi {
            return Ok((loss, None));
        }
        let psi = psi_e
            .iter()
            .zip(&self.jac)
            .map(|(pe, js)| pe.iter().zip(js).map(|(p, j)| congruence(p, j)).collect())
            .collect();
        Ok((loss, Some(SamplePsi::Linear(psi))))
    }

    /// The rows `rows` of every sample's `g = ∂ℓ/∂ȳ` from its `Ψ_s` (after [`Self::eval_keep`]
    /// on the same `wss`).
    fn apply_psi(&self, psi: &SamplePsi, wss: &mut [Workspace], rows: std::ops::Range<usize>) {
        let bound = self.bound();
        match psi {
            SamplePsi::Linear(psi) => {
                self.samples.par_iter().zip(wss.par_iter_mut()).zip(psi).for_each(|((c, ws), p)| {
                    c.gradient_from_psi(bound, p, ws, rows.clone());
                });
            }
            SamplePsi::Planar(psi) => {
                self.samples.par_iter().zip(wss.par_iter_mut()).zip(psi).for_each(|((c, ws), p)| {
                    c.gradient_from_psi3(bound, p, ws, rows.clone());
                });
            }
        }
    }

    /// [`Self::eval`] on a planar array. The expected-FIM objective combines the Cartesian FIMs
    /// `E_{s,k} = Jᵀ F J` over samples (as on a linear array, 3×3). The mean and the worst case
    /// need only each sample's `tr E_{s,k}⁻¹ = tr(G F⁻¹ Gᵀ) = tr(F⁻¹ GᵀG)` (`G = J⁻¹ = ∂p/∂η`,
    /// `GᵀG = diag(1, d² cos²φ, d²)`), computed in that polar form: the diagonally scaled polar
    /// FIM is far better conditioned than the Cartesian one of a near-field user (whose rounding
    /// noise, ~cond·ε, would otherwise reach 1e-11 relative), and `Ψ = J Ψ^E Jᵀ =
    /// −(c_s / 2 PEB_s) F⁻¹ GᵀG F⁻¹` is the same matrix (docs/design.md "Robust objectives on
    /// planar arrays").
    fn eval_planar(
        &self,
        jac3: &[Vec<[[f64; 3]; 3]>],
        wss: &mut [Workspace],
        grad: bool,
    ) -> Result<(f64, Option<SamplePsi>), Undefined> {
        let bound = self.bound();
        let polar = self
            .samples
            .par_iter()
            .zip(wss.par_iter_mut())
            .enumerate()
            .map(|(s, (c, ws))| {
                c.user_fims3(bound, ws, grad)
                    .map_err(|Undefined(r)| Undefined(format!("prior sample {s}: {r}")))
            })
            .collect::<Vec<Result<Vec<[f64; 6]>, Undefined>>>()
            .into_iter()
            .collect::<Result<Vec<_>, _>>()?;
        let (loss, psi): (f64, Vec<Vec<[f64; 6]>>) = if matches!(self.objective, Objective::RobustPeb(_)) {
            let cart: Vec<Vec<[f64; 6]>> = polar
                .iter()
                .zip(jac3)
                .map(|(f, j)| f.iter().zip(j).map(|(f, j)| congruence3_t(f, j)).collect())
                .collect();
            let (loss, psi_e) = self.combine(&cart)?;
            if !grad {
                return Ok((loss, None));
            }
            let psi = psi_e
                .iter()
                .zip(jac3)
                .map(|(p, j)| p.iter().zip(j).map(|(p, j)| congruence3(p, j)).collect())
                .collect();
            (loss, psi)
        } else {
            let ns = self.samples.len();
            let mut pebs = Vec::with_capacity(ns);
            let mut cw = Vec::with_capacity(ns);
            for (s, (row, c)) in polar.iter().zip(&self.samples).enumerate() {
                let mut p2 = 0.0;
                let mut per = Vec::with_capacity(row.len());
                for (k, f) in row.iter().enumerate() {
                    let i = invert3(f).ok_or_else(|| {
                        Undefined(format!(
                            "the FIM of user {k} at prior sample {s} is singular or ill-conditioned (F_dd = {:e}, F_θθ = {:e}, F_φφ = {:e})",
                            f[0], f[2], f[5]
                        ))
                    })?;
                    let w = c.metric(k);
                    p2 += i[0] + w[1] * i[2] + w[2] * i[5];
                    per.push((i, w));
                }
                pebs.push(p2.sqrt());
                cw.push(per);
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
            if !loss.is_finite() {
                return Err(Undefined(format!("the robust objective is not finite ({loss:e} m)")));
            }
            if !grad {
                return Ok((loss, None));
            }
            let psi = cw
                .iter()
                .enumerate()
                .map(|(s, per)| {
                    let scale = -0.5 * coef[s] / pebs[s];
                    per.iter()
                        .map(|(i, w)| {
                            // −(c_s / 2 PEB_s) F⁻¹ W F⁻¹, W = diag(w).
                            let a = unpack3(i);
                            let m: [[f64; 3]; 3] = std::array::from_fn(|r| {
                                std::array::from_fn(|q| {
                                    scale * (0..3).map(|x| a[r][x] * w[x] * a[x][q]).sum::<f64>()
                                })
                            });
                            pack3(&m)
                        })
                        .collect()
                })
                .collect();
            (loss, psi)
        };
        Ok((loss, Some(SamplePsi::Planar(psi))))
    }

    /// The robust loss from the Cartesian FIMs `E_{s,k}` (2×2 or 3×3, packed) and `Ψ^E = ∂ℓ/∂E`
    /// per sample and user (module docs).
    fn combine<T: Sym>(&self, cart: &[Vec<T>]) -> Result<(f64, Vec<Vec<T>>), Undefined> {
        let kk = self.first().users().len();
        let ns = self.samples.len();
        // Ψ^E per sample and user.
        let mut psi_e = vec![vec![T::ZERO; kk]; ns];
        let loss = match self.objective {
            Objective::RobustPeb(_) => {
                let mut p2 = 0.0;
                let mut inv = Vec::with_capacity(kk);
                for k in 0..kk {
                    let mut e = T::ZERO;
                    for (s, w) in self.weights.iter().enumerate() {
                        for (q, v) in e.entries_mut().iter_mut().enumerate() {
                            *v += w * cart[s][k].entries()[q];
                        }
                    }
                    let i = e.inv(|| format!("prior-expected Cartesian FIM of user {k}"))?;
                    p2 += i.trace();
                    inv.push(i);
                }
                let p = p2.sqrt();
                for (s, w) in self.weights.iter().enumerate() {
                    for k in 0..kk {
                        let sq = inv[k].sq();
                        psi_e[s][k] = sq.map_entries(|v| -0.5 * w * v / p);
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
                        let i = e.inv(|| format!("Cartesian FIM of user {k} at prior sample {s}"))?;
                        p2 += i.trace();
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
                        let sq = invs[s][k].sq();
                        psi_e[s][k] = sq.map_entries(|v| -0.5 * coef[s] * v / pebs[s]);
                    }
                }
                loss
            }
            _ => unreachable!("RobustContext::new accepts only robust objectives"),
        };
        if !loss.is_finite() {
            return Err(Undefined(format!("the robust objective is not finite ({loss:e} m)")));
        }
        Ok((loss, psi_e))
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

/// Every sample's polar `Ψ_s = ∂ℓ/∂F_s` per user (packed as the FIMs).
enum SamplePsi {
    Linear(Vec<Vec<[f64; 3]>>),
    Planar(Vec<Vec<[f64; 6]>>),
}

/// The robust objective as a function of the phase shifters, delays fixed (for manifold-opt):
/// each sample's forward map and adjoint through its [`PsKernel`] (bit for bit those of
/// [`DesignContext::forward`] and [`DesignContext::backward_ps`]). Line-search trial points get
/// the loss alone ([`Problem::cost`]); the accepted one's gradient reuses its forward pass and
/// projections.
struct RobustProblem<'a> {
    ctx: &'a RobustContext,
    kernels: Vec<PsKernel>,
    wss: Vec<Workspace>,
    /// The point, loss and `Ψ` of the last [`Problem::cost`] call, whose forward passes and
    /// projections are in `wss` (`None` when that loss was undefined or no such call was made).
    kept: Option<(Vec<c64>, f64, SamplePsi)>,
}

impl<'a> RobustProblem<'a> {
    fn new(ctx: &'a RobustContext, wss: &[Workspace]) -> Self {
        let base = ctx.base();
        let kernels =
            ctx.samples.par_iter().zip(wss).map(|(c, ws)| PsKernel::new(c, base, &ws.tau)).collect();
        Self { ctx, kernels, wss: wss.to_vec(), kept: None }
    }

    /// `Σ_s egrad_s`, summed in sample order (as [`RobustContext::backward_ps`]).
    fn backward_ps(&mut self) -> Vec<c64> {
        let n = self.ctx.partition().elements();
        let per: Vec<Vec<c64>> = self
            .kernels
            .par_iter_mut()
            .zip(&self.wss)
            .map(|(k, ws)| {
                let mut e = vec![ZERO; n];
                k.backward(&ws.g, &mut e);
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

impl Problem<c64> for RobustProblem<'_> {
    fn cost(&mut self, x: &[c64], egrad: &mut [c64]) -> TrialCost {
        #[cfg(test)]
        if crate::design::COMBINED_TRIALS.get() {
            return TrialCost::WithGradient(self.cost_and_egrad(x, egrad));
        }
        let _ = egrad;
        self.kernels.par_iter_mut().zip(self.wss.par_iter_mut()).for_each(|(k, ws)| k.forward(x, &mut ws.y));
        match self.ctx.eval_keep(&mut self.wss, true) {
            Ok((l, Some(psi))) => {
                self.kept = Some((x.to_vec(), l, psi));
                TrialCost::CostOnly(l)
            }
            _ => {
                self.kept = None;
                TrialCost::CostOnly(f64::INFINITY)
            }
        }
    }

    fn cost_and_egrad(&mut self, x: &[c64], egrad: &mut [c64]) -> f64 {
        if let Some((p, l, psi)) = &self.kept
            && p.as_slice() == x
        {
            let l = *l;
            self.ctx.apply_psi(psi, &mut self.wss, 0..self.ctx.partition().rf_chains());
            egrad.copy_from_slice(&self.backward_ps());
            return l;
        }
        // Any other point: the whole evaluation (and `wss` no longer hold the kept one's passes).
        self.kept = None;
        self.kernels.par_iter_mut().zip(self.wss.par_iter_mut()).for_each(|(k, ws)| k.forward(x, &mut ws.y));
        match self.ctx.eval(&mut self.wss, true) {
            Ok(l) => {
                egrad.copy_from_slice(&self.backward_ps());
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
        let mut prob = RobustProblem::new(self.ctx, &self.wss);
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
        let envelope = EnvelopeGrid::new(&freqs, t_max.min(1.0 / (freqs[1] - freqs[0])));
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
            // Only row `i` of `g` is read below.
            if ctx.eval_rows(&mut self.wss, i..i + 1).is_err() {
                restore(&mut self.wss);
                if ctx.eval_rows(&mut self.wss, i..i + 1).is_err() {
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
                let (t, p) = max_envelope_on(&envelope, &freqs, &beta);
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
/// The objective never gets worse. The rounds stop on [`DesignOptions::robust_rel_tol`], not on
/// the point designs' `rel_tol`.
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
        if before - st.loss <= options.robust_rel_tol * before.abs() {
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
    let mut d = design_robust_from_best(ctx, options, &starts)?;
    d.info.seconds = t0.elapsed().as_secs_f64();
    Ok(d)
}

/// The alternation from the start of `starts` with the best robust value.
fn design_robust_from_best(
    ctx: &RobustContext,
    options: &DesignOptions,
    starts: &[AnalogConfig],
) -> Result<Design, DesignError> {
    let mut best: Option<(f64, &AnalogConfig)> = None;
    let mut last_err = None;
    for s in starts {
        match ctx.value(s) {
            Ok(v) if best.is_none_or(|b| v < b.0) => best = Some((v, s)),
            Ok(_) => {}
            Err(e @ DesignError::UndefinedAtStart { .. }) => last_err = Some(e),
            Err(e) => return Err(e),
        }
    }
    let (_, start) = best.ok_or_else(|| last_err.unwrap_or(DesignError::NoStarts))?;
    design_robust(ctx, options, start)
}

/// The robust counterpart of [`crate::design_at_planar`] (docs/design.md "Robust objectives on
/// planar arrays"): a robust `objective` over `count` samples of the 3-D `prior` on the
/// scenario's array, delays limited to `t_design ≤ max_delay_s` in the design and the setting
/// returned for `max_delay_s`. The starts are the split focus at the prior's means and, with
/// several users, a true-time-delay focus on each mean (the 3-D foci on a planar array); the
/// noise variances are those of the means. The record's positions are the means.
#[allow(clippy::too_many_arguments)]
pub fn design_robust_at_planar(
    sc: &PlanarScenario,
    partition: Partition,
    max_delay_s: f64,
    t_design: f64,
    prior: &PlanarPositionPrior,
    count: usize,
    objective: Objective,
    options: &DesignOptions,
) -> Result<PlanarPositionedDesign, DesignError> {
    let t0 = Instant::now();
    if !(t_design.is_finite() && (0.0..=max_delay_s).contains(&t_design)) {
        return Err(DesignError::InvalidParameter {
            name: "design t_max",
            value: t_design,
            constraint: "must be in [0, t_max of the scenario]",
        });
    }
    if prior.means().len() != sc.users().len() {
        return Err(DesignError::Mismatch {
            what: "prior means vs scenario users",
            expected: sc.users().len(),
            got: prior.means().len(),
        });
    }
    let (ura, band) = (sc.ura(), sc.band());
    let means = prior.means();
    let polar: Vec<Polar> = means.iter().map(|u| u.azimuthal()).collect();
    let nv = nf_channel::signal::noise_variances(&band.frequencies_hz(), &polar, sc.snr());
    let ctx = RobustContext::new_planar(
        ura,
        band,
        partition,
        t_design,
        prior,
        count,
        &nv,
        sc.snapshots(),
        objective,
    )?;
    let mut starts = Vec::new();
    if ura.is_planar() {
        starts.push(split_focus_planar(ura, band, partition, t_design, means)?);
        if means.len() > 1 {
            for &u in means {
                starts.push(ttd_focus_planar(ura, band, partition, t_design, u)?);
            }
        }
    } else {
        let row = ura.row();
        starts.push(split_focus(&row, band, partition, t_design, &polar)?);
        if polar.len() > 1 {
            for &u in &polar {
                starts.push(presets::ttd_focus(&row, band, partition, t_design, u)?);
            }
        }
    }
    let mut d = design_robust_from_best(&ctx, options, &starts)?;
    d.info.seconds = t0.elapsed().as_secs_f64();
    let analog = AnalogConfig::new(
        partition,
        d.analog.phases_rad().to_vec(),
        d.analog.delays_s().to_vec(),
        max_delay_s,
    )?;
    Ok(PlanarPositionedDesign { analog, positions: means.to_vec(), info: d.info })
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

    /// The 3-D samples have sample mean `μ_k` and covariance `σ² I₃` to rounding (1e-12 m,
    /// 1e-12 m² on means of a few metres and σ² = 0.01 m²: sums of 16–64 terms of that size), are
    /// deterministic, stay in front of the array, and a point prior is one sample.
    #[test]
    fn planar_samples_match_the_prior_moments() {
        let ura = Ura::new(16, 8, 5e-4, 5e-4).unwrap();
        let means = vec![Spherical::new(3.0, 0.4, 0.2), Spherical::new(2.0, -0.3, -0.1)];
        let sigma = 0.1;
        let prior = PlanarPositionPrior::isotropic(means.clone(), sigma).unwrap();
        for count in [4, 16, 64] {
            let (s, w) = prior.samples(&ura, count).unwrap();
            assert_eq!(s.len(), count);
            assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-15);
            for k in 0..2 {
                let pts: Vec<[f64; 3]> = s
                    .iter()
                    .map(|j| {
                        let c = j[k].to_cartesian();
                        [c.x_m, c.y_m, c.z_m]
                    })
                    .collect();
                let m = means[k].to_cartesian();
                let n = count as f64;
                let mean: [f64; 3] = std::array::from_fn(|a| pts.iter().map(|p| p[a]).sum::<f64>() / n);
                for (a, b) in mean.iter().zip([m.x_m, m.y_m, m.z_m]) {
                    assert!((a - b).abs() < 1e-12, "mean {count}: {a} vs {b}");
                }
                for a in 0..3 {
                    for b in 0..3 {
                        let c = pts.iter().map(|p| (p[a] - mean[a]) * (p[b] - mean[b])).sum::<f64>() / n;
                        let want = if a == b { sigma * sigma } else { 0.0 };
                        assert!((c - want).abs() < 1e-12, "covariance {count} ({a},{b}): {c} vs {want}");
                    }
                }
            }
        }
        assert_eq!(prior.samples(&ura, 16).unwrap(), prior.samples(&ura, 16).unwrap());
        assert!(prior.samples(&ura, 3).is_err());
        let point = PlanarPositionPrior::isotropic(means.clone(), 0.0).unwrap();
        assert_eq!(point.samples(&ura, 16).unwrap(), (vec![means.clone()], vec![1.0]));
        assert!(PlanarPositionPrior::isotropic(means.clone(), f64::NAN).is_err());
        assert!(PlanarPositionPrior::isotropic(vec![], 0.1).is_err());
        // A prior so wide that most samples fall behind the array.
        let near = PlanarPositionPrior::isotropic(vec![Spherical::new(0.05, 0.0, 0.0)], 10.0).unwrap();
        assert!(matches!(near.samples(&ura, 16), Err(DesignError::PriorSamples { .. })));
    }

    /// The chi-3 CDF: `F(0) = 0`, `F(12) = 1`, its derivative the density `√(2/π) r² e^{−r²/2}`
    /// by central differences (h = 1e-5: truncation ~h²·F'''/6 ~ 1e-11, rounding 1e-16/h ~ 1e-11;
    /// tolerance 1e-9), and the quantile its inverse (bisection to 1e-15 in r; 1e-12 in p).
    #[test]
    fn chi3_cdf_and_quantile() {
        assert_eq!(chi3_cdf(0.0), 0.0);
        assert!((chi3_cdf(12.0) - 1.0).abs() < 1e-15);
        let h = 1e-5;
        for r in [0.1, 0.5, 1.0, 1.5, 2.0, 3.0, 4.5] {
            let fd = (chi3_cdf(r + h) - chi3_cdf(r - h)) / (2.0 * h);
            let pdf = (2.0 / PI).sqrt() * r * r * (-0.5 * r * r).exp();
            assert!((fd - pdf).abs() < 1e-9, "r = {r}: {fd} vs {pdf}");
        }
        for p in [0.01, 0.3, 0.5, 0.9, 0.999] {
            assert!((chi3_cdf(chi3_quantile(p)) - p).abs() < 1e-12, "p = {p}");
        }
    }

    /// `tr(Ψ^E JᵀFJ) = tr((JΨ^EJᵀ) F)` for packed 3×3 matrices, and the packed square is `A·A`.
    #[test]
    fn congruences3_are_adjoint() {
        let j = Spherical::new(3.0, 0.4, -0.3).jacobian_spherical_wrt_cartesian();
        let f = [3.0, -0.7, 2.0, 0.4, 0.2, 1.5];
        let p = [0.3, 0.9, -1.1, 0.25, -0.6, 0.8];
        let tr = |a: &[f64; 6], b: &[f64; 6]| {
            a[0] * b[0] + a[2] * b[2] + a[5] * b[5] + 2.0 * (a[1] * b[1] + a[3] * b[3] + a[4] * b[4])
        };
        let lhs = tr(&p, &congruence3_t(&f, &j));
        let rhs = tr(&congruence3(&p, &j), &f);
        assert!((lhs - rhs).abs() < 1e-14 * lhs.abs().max(1.0));
        let sq = Sym::sq(&f);
        let i = invert3(&f).unwrap();
        // A⁻¹ A² A⁻¹ = I.
        let (a, b, c) = (unpack3(&i), unpack3(&sq), unpack3(&i));
        for r in 0..3 {
            for s in 0..3 {
                let v: f64 = (0..3).map(|x| (0..3).map(|y| a[r][x] * b[x][y] * c[y][s]).sum::<f64>()).sum();
                assert!((v - if r == s { 1.0 } else { 0.0 }).abs() < 1e-12);
            }
        }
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
