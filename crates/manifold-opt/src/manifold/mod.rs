//! Manifolds: points, tangent vectors, metric, projection, retraction, transport.

mod complex_circle;
mod sphere;

pub use complex_circle::ComplexCircle;
pub use sphere::Sphere;

use crate::Scalar;

/// A Riemannian submanifold of `S^n` with the metric inherited from the real inner product
/// `⟨u, v⟩ = Re Σ conj(u_i) v_i` (Pymanopt/Manopt's `inner`, `proj`, `retr`, `transp`,
/// `ehess2rhess`).
///
/// The Euclidean gradient convention: `egrad` is the vector with `Df(x)[u] = ⟨egrad, u⟩` for real
/// `f`; for `f(a) = aᴴRa` it is `2Ra`.
pub trait Manifold: Send + Sync {
    /// The scalar field of the ambient space.
    type Scalar: Scalar;

    /// Length `n` of a point's ambient vector.
    fn ambient_len(&self) -> usize;

    /// Riemannian metric `⟨u, v⟩_x` (here the ambient one, independent of `x`).
    fn inner(&self, _x: &[Self::Scalar], u: &[Self::Scalar], v: &[Self::Scalar]) -> f64 {
        crate::scalar::inner(u, v)
    }

    /// Orthogonal projection of an ambient vector `v` onto the tangent space at `x`.
    fn project(&self, x: &[Self::Scalar], v: &[Self::Scalar], out: &mut [Self::Scalar]);

    /// Retraction `R_x(t u)`.
    fn retract(&self, x: &[Self::Scalar], u: &[Self::Scalar], t: f64, out: &mut [Self::Scalar]);

    /// Vector transport of `u` (tangent somewhere) to the tangent space at `x_new`, by projection.
    fn transport(&self, x_new: &[Self::Scalar], u: &[Self::Scalar], out: &mut [Self::Scalar]) {
        self.project(x_new, u, out);
    }

    /// Riemannian gradient from the Euclidean one (projection for submanifolds).
    fn egrad_to_rgrad(&self, x: &[Self::Scalar], egrad: &[Self::Scalar], out: &mut [Self::Scalar]) {
        self.project(x, egrad, out);
    }

    /// Riemannian Hessian-vector product from the Euclidean gradient and Euclidean
    /// Hessian-vector product `ehess_u = D²f(x)[u]` (projection plus the Weingarten term).
    fn ehess_to_rhess(
        &self,
        x: &[Self::Scalar],
        egrad: &[Self::Scalar],
        ehess_u: &[Self::Scalar],
        u: &[Self::Scalar],
        out: &mut [Self::Scalar],
    );

    /// Distance of `x` from the manifold (max constraint violation), for tests and guards.
    fn violation(&self, x: &[Self::Scalar]) -> f64;
}
