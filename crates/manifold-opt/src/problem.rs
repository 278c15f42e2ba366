//! Problems: a cost and its Euclidean gradient, computed together from one shared product.

use crate::Scalar;

/// A smooth cost on a manifold's ambient space, to be **minimised**.
///
/// `cost_and_egrad` returns `f(x)` and writes the Euclidean gradient (`Df(x)[u] = ⟨egrad, u⟩`):
/// cost and gradient usually share their expensive product (for `aᴴRa`, `Ra`), so solvers always
/// ask for both and count one evaluation.
pub trait Problem<S: Scalar>: Send {
    /// `f(x)`, and `egrad ← ∇f(x)`.
    fn cost_and_egrad(&mut self, x: &[S], egrad: &mut [S]) -> f64;

    /// `out ← D²f(x)[u]`, the Euclidean Hessian-vector product, if the problem has one
    /// (returns `false` otherwise). Solvers use it only for an optional initial step size.
    fn ehess(&mut self, _x: &[S], _u: &[S], _out: &mut [S]) -> bool {
        false
    }

    /// A typical magnitude of the cost, for scale-aware stopping (default `|f|` at the point).
    fn cost_scale(&self, cost: f64) -> f64 {
        cost.abs()
    }
}
