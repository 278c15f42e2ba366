//! Problems: a cost and its Euclidean gradient, computed together from one shared product, and
//! optionally the cost alone for line-search trial points.

use crate::Scalar;

/// What [`Problem::cost`] computed at a trial point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TrialCost {
    /// `f(x)`, and the `egrad` buffer holds `∇f(x)` (the default: one [`Problem::cost_and_egrad`]).
    WithGradient(f64),
    /// `f(x)` alone: a solver that accepts the point asks [`Problem::cost_and_egrad`] at the same
    /// point for the gradient, and the problem may reuse the work of this call there.
    CostOnly(f64),
}

impl TrialCost {
    /// `f(x)`.
    pub fn value(self) -> f64 {
        match self {
            TrialCost::WithGradient(f) | TrialCost::CostOnly(f) => f,
        }
    }
}

/// A smooth cost on a manifold's ambient space, to be **minimised**.
///
/// `cost_and_egrad` returns `f(x)` and writes the Euclidean gradient (`Df(x)[u] = ⟨egrad, u⟩`):
/// cost and gradient usually share their expensive product (for `aᴴRa`, `Ra`), so solvers ask for
/// both at the start and at every accepted point, and count one evaluation. Line searches evaluate
/// their trial points with [`Problem::cost`], which by default is the same call.
pub trait Problem<S: Scalar>: Send {
    /// `f(x)`, and `egrad ← ∇f(x)`.
    fn cost_and_egrad(&mut self, x: &[S], egrad: &mut [S]) -> f64;

    /// `f(x)` at a line-search trial point. The default calls [`Problem::cost_and_egrad`] (into
    /// `egrad`) and returns [`TrialCost::WithGradient`]. A problem whose gradient costs a pass of
    /// its own (an adjoint) returns [`TrialCost::CostOnly`] and leaves `egrad` alone; the solver
    /// then calls `cost_and_egrad(x, egrad)` if and only if it accepts `x` (right after this call,
    /// at the same `x`), and that call must return the same `f(x)` bit for bit, so that the
    /// iterates do not depend on which of the two a problem implements.
    fn cost(&mut self, x: &[S], egrad: &mut [S]) -> TrialCost {
        TrialCost::WithGradient(self.cost_and_egrad(x, egrad))
    }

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
