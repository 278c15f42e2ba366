//! The complex circle `{a ∈ Cⁿ : |a_i| = 1}` (Pymanopt `manifolds/complex_circle.py`, Manopt
//! `complexcirclefactory`).

use faer::c64;
use rand::{Rng, RngExt};

use super::Manifold;

/// The product of `n` unit circles in `C`, the phase-shifter manifold (docs/model.md §8).
///
/// - tangent space at `a`: `{u : Re(conj(a_i) u_i) = 0}`;
/// - projection `P_a(v)_i = v_i − Re(conj(a_i) v_i) a_i`;
/// - retraction `R_a(tu)_i = (a_i + t u_i)/|a_i + t u_i|`;
/// - Hessian `Hess f(a)[u] = P_a(D²f[u]) − Re(conj(a) ∘ egrad) ∘ u`.
///
/// ```
/// use manifold_opt::{ComplexCircle, Manifold};
/// use faer::c64;
/// let m = ComplexCircle::new(2);
/// let a = [c64::new(1.0, 0.0), c64::new(0.0, 1.0)];
/// let mut out = [c64::new(0.0, 0.0); 2];
/// m.retract(&a, &[c64::new(0.0, 1.0), c64::new(1.0, 0.0)], 0.5, &mut out);
/// assert!(m.violation(&out) < 1e-15);
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ComplexCircle {
    n: usize,
}

impl ComplexCircle {
    /// `n` circles.
    pub fn new(n: usize) -> Self {
        Self { n }
    }

    /// A point with i.i.d. uniform phases.
    pub fn random_point<R: Rng + ?Sized>(&self, rng: &mut R) -> Vec<c64> {
        (0..self.n).map(|_| c64::from_polar(1.0, rng.random_range(0.0..std::f64::consts::TAU))).collect()
    }

    /// The point `exp(j φ_i)`.
    pub fn from_phases(phases: &[f64]) -> Vec<c64> {
        phases.iter().map(|&p| c64::from_polar(1.0, p)).collect()
    }
}

impl Manifold for ComplexCircle {
    type Scalar = c64;

    fn ambient_len(&self) -> usize {
        self.n
    }

    fn project(&self, x: &[c64], v: &[c64], out: &mut [c64]) {
        for ((o, &xi), &vi) in out.iter_mut().zip(x).zip(v) {
            let r = xi.re * vi.re + xi.im * vi.im;
            *o = vi - xi * r;
        }
    }

    fn retract(&self, x: &[c64], u: &[c64], t: f64, out: &mut [c64]) {
        for ((o, &xi), &ui) in out.iter_mut().zip(x).zip(u) {
            let z = xi + ui * t;
            let r = z.norm();
            // |x_i + t u_i| ≥ 1 for tangent u (u_i ⊥ x_i), so r > 0.
            *o = if r > 0.0 { z / r } else { xi };
        }
    }

    fn ehess_to_rhess(&self, x: &[c64], egrad: &[c64], ehess_u: &[c64], u: &[c64], out: &mut [c64]) {
        self.project(x, ehess_u, out);
        for (((o, &xi), &gi), &ui) in out.iter_mut().zip(x).zip(egrad).zip(u) {
            let w = xi.re * gi.re + xi.im * gi.im;
            *o -= ui * w;
        }
    }

    fn violation(&self, x: &[c64]) -> f64 {
        x.iter().map(|z| (z.norm() - 1.0).abs()).fold(0.0, f64::max)
    }
}
