//! The unit sphere `{x ∈ Sⁿ : ‖x‖ = 1}`, real (`S = f64`) or complex (`S = c64`).

use std::marker::PhantomData;

use super::Manifold;
use crate::Scalar;
use crate::scalar::{inner, norm};

/// The unit sphere of `Sⁿ` (real or complex), with projection `v − ⟨x, v⟩x`, retraction by
/// normalisation and Hessian `P_x(D²f[u]) − ⟨x, egrad⟩ u`. Proves that a second manifold needs no
/// solver change.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Sphere<S> {
    n: usize,
    _s: PhantomData<S>,
}

impl<S: Scalar> Sphere<S> {
    /// The sphere in `Sⁿ`.
    pub fn new(n: usize) -> Self {
        Self { n, _s: PhantomData }
    }
}

impl<S: Scalar> Manifold for Sphere<S> {
    type Scalar = S;

    fn ambient_len(&self) -> usize {
        self.n
    }

    fn project(&self, x: &[S], v: &[S], out: &mut [S]) {
        // For complex spheres the real inner product leaves the i·x direction in the tangent
        // space, as it should (the sphere of Cⁿ ≅ R²ⁿ).
        let r = inner(x, v);
        for ((o, &xi), &vi) in out.iter_mut().zip(x).zip(v) {
            *o = S::sub(vi, S::scale(xi, r));
        }
    }

    fn retract(&self, x: &[S], u: &[S], t: f64, out: &mut [S]) {
        for ((o, &xi), &ui) in out.iter_mut().zip(x).zip(u) {
            *o = S::add(xi, S::scale(ui, t));
        }
        let r = norm(out);
        for o in out.iter_mut() {
            *o = S::scale(*o, 1.0 / r);
        }
    }

    fn ehess_to_rhess(&self, x: &[S], egrad: &[S], ehess_u: &[S], u: &[S], out: &mut [S]) {
        self.project(x, ehess_u, out);
        let w = inner(x, egrad);
        for (o, &ui) in out.iter_mut().zip(u) {
            *o = S::sub(*o, S::scale(ui, w));
        }
    }

    fn violation(&self, x: &[S]) -> f64 {
        (norm(x) - 1.0).abs()
    }
}
