//! # manifold-opt
//!
//! Riemannian optimisation on runtime-sized real and complex manifolds, with no knowledge of
//! radio. The parts are kept apart as in Pymanopt/Manopt/argmin:
//! - [`Manifold`]: metric, projection, retraction, transport, Hessian conversion
//!   ([`ComplexCircle`], [`Sphere`] over `f64` or `c64`);
//! - [`Problem`]: a cost and its Euclidean gradient from one shared product (and optionally the
//!   cost alone for line-search trial points, [`TrialCost`]);
//! - solvers ([`Solver`]): [`ConjugateGradient`] with the [`BetaRule`]s Fletcher–Reeves,
//!   Polak–Ribière+, Hestenes–Stiefel+ and Hager–Zhang, [`Armijo`] backtracking with an
//!   [`InitialStep`] rule, [`SteepestDescent`], and for quadratic forms on the complex circle the
//!   [`PhasePowerIteration`] and [`PowerThenCg`];
//! - [`StoppingCriteria`] (absolute and scale-relative gradient norm, cost change, step size,
//!   iterations, time), [`SolveInfo`] and an [`Observer`] hook; [`MultiStart`].
//!
//! Everything minimises; [`QuadraticForm::maximize_dense`] flips the sign of `aᴴRa`.

mod error;
pub mod instance;
mod manifold;
mod problem;
mod quadratic;
mod scalar;
pub mod solver;

pub use error::OptError;
pub use manifold::{ComplexCircle, Manifold, Sphere};
pub use problem::{Problem, TrialCost};
pub use quadratic::{PhasePowerIteration, PowerThenCg, QuadraticForm};
pub use scalar::{Scalar, axpby, inner, norm};
pub use solver::{
    Armijo, BetaRule, ConjugateGradient, InitialStep, IterationRecord, MultiStart, MultiStartResult,
    NoObserver, Observer, Solution, SolveInfo, Solver, SteepestDescent, StopReason, StoppingCriteria, Trace,
};
