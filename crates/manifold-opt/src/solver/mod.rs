//! Solvers, their stopping rules, the information they return and the observer hook.

mod cg;
mod line_search;
mod multistart;

pub use cg::{BetaRule, ConjugateGradient, SteepestDescent};
pub use line_search::{Armijo, InitialStep};
pub use multistart::{MultiStart, MultiStartResult};

use std::time::Duration;

use crate::{Manifold, OptError, Problem};

/// Why a solver stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum StopReason {
    /// `‖grad‖ ≤ grad_norm_abs`.
    GradientNorm,
    /// `‖grad‖ ≤ grad_norm_rel · scale(f)`.
    RelativeGradientNorm,
    /// `|f_k − f_{k−1}| ≤ rel_cost_change · scale(f)`.
    CostChange,
    /// The accepted step `‖t η‖` fell below `min_step`.
    StepSize,
    /// `max_iterations` reached.
    MaxIterations,
    /// The time budget ran out.
    TimeBudget,
    /// The line search found no decrease (at machine precision: the point is kept).
    LineSearchFailed,
}

impl StopReason {
    /// A short name for reports (`"gradient-norm"`, …).
    pub fn name(self) -> &'static str {
        match self {
            StopReason::GradientNorm => "gradient-norm",
            StopReason::RelativeGradientNorm => "relative-gradient-norm",
            StopReason::CostChange => "cost-change",
            StopReason::StepSize => "step-size",
            StopReason::MaxIterations => "max-iterations",
            StopReason::TimeBudget => "time-budget",
            StopReason::LineSearchFailed => "line-search-failed",
        }
    }
}

/// Stopping rules, checked after every iteration (any one stops). Defaults:
/// `max_iterations = 1000`, `grad_norm_abs = 1e-6` (Pymanopt's), `grad_norm_rel = 1e-10`
/// (relative to the cost's scale, so that a cost of 10¹¹ stops as well as one of 10),
/// `rel_cost_change = 0` (off), `min_step = 1e-10`, no time budget.
#[derive(Debug, Clone, PartialEq)]
pub struct StoppingCriteria {
    max_iterations: usize,
    grad_norm_abs: f64,
    grad_norm_rel: f64,
    rel_cost_change: f64,
    min_step: f64,
    max_time: Option<Duration>,
}

impl Default for StoppingCriteria {
    fn default() -> Self {
        Self {
            max_iterations: 1000,
            grad_norm_abs: 1e-6,
            grad_norm_rel: 1e-10,
            rel_cost_change: 0.0,
            min_step: 1e-10,
            max_time: None,
        }
    }
}

pub(crate) fn at_least_one(name: &'static str, n: usize) -> Result<usize, OptError> {
    if n == 0 {
        Err(OptError::InvalidParameter { name, value: 0.0, constraint: "must be >= 1" })
    } else {
        Ok(n)
    }
}

pub(crate) fn nonneg(name: &'static str, v: f64) -> Result<f64, OptError> {
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err(OptError::InvalidParameter { name, value: v, constraint: "must be finite and >= 0" })
    }
}

impl StoppingCriteria {
    /// Iteration cap (≥ 1).
    pub fn max_iterations(mut self, n: usize) -> Result<Self, OptError> {
        self.max_iterations = at_least_one("max_iterations", n)?;
        Ok(self)
    }
    /// Absolute gradient-norm tolerance (≥ 0).
    pub fn grad_norm_abs(mut self, v: f64) -> Result<Self, OptError> {
        self.grad_norm_abs = nonneg("grad_norm_abs", v)?;
        Ok(self)
    }
    /// Gradient-norm tolerance relative to [`Problem::cost_scale`] (≥ 0).
    pub fn grad_norm_rel(mut self, v: f64) -> Result<Self, OptError> {
        self.grad_norm_rel = nonneg("grad_norm_rel", v)?;
        Ok(self)
    }
    /// Relative cost-change tolerance (≥ 0; 0 disables).
    pub fn rel_cost_change(mut self, v: f64) -> Result<Self, OptError> {
        self.rel_cost_change = nonneg("rel_cost_change", v)?;
        Ok(self)
    }
    /// Minimum accepted step length (≥ 0).
    pub fn min_step(mut self, v: f64) -> Result<Self, OptError> {
        self.min_step = nonneg("min_step", v)?;
        Ok(self)
    }
    /// Wall-time budget.
    pub fn max_time(mut self, d: Duration) -> Self {
        self.max_time = Some(d);
        self
    }
    /// The iteration cap.
    pub fn iterations_cap(&self) -> usize {
        self.max_iterations
    }

    pub(crate) fn check_gradient(&self, grad_norm: f64, scale: f64) -> Option<StopReason> {
        if grad_norm <= self.grad_norm_abs {
            Some(StopReason::GradientNorm)
        } else if grad_norm <= self.grad_norm_rel * scale {
            Some(StopReason::RelativeGradientNorm)
        } else {
            None
        }
    }

    pub(crate) fn check_step(
        &self,
        iteration: usize,
        step: f64,
        df: f64,
        scale: f64,
        elapsed: Duration,
    ) -> Option<StopReason> {
        if step <= self.min_step {
            Some(StopReason::StepSize)
        } else if self.rel_cost_change > 0.0 && df.abs() <= self.rel_cost_change * scale {
            Some(StopReason::CostChange)
        } else if iteration >= self.max_iterations {
            Some(StopReason::MaxIterations)
        } else if self.max_time.is_some_and(|t| elapsed >= t) {
            Some(StopReason::TimeBudget)
        } else {
            None
        }
    }
}

/// What a solver returns besides its answer.
#[derive(Debug, Clone, PartialEq)]
pub struct SolveInfo {
    /// Iterations performed.
    pub iterations: usize,
    /// Cost evaluations: the start and every line-search trial point ([`Problem::cost`]; with
    /// the default, each is one shared product of [`Problem::cost_and_egrad`]).
    pub cost_evaluations: usize,
    /// Gradients used (those at accepted points, and the start). For a problem whose
    /// [`Problem::cost`] is cost-only, each accepted point's gradient is one more call of
    /// [`Problem::cost_and_egrad`], counted here and not in `cost_evaluations`.
    pub gradient_evaluations: usize,
    /// Calls of [`Problem::ehess`].
    pub hessian_evaluations: usize,
    /// Restarts to steepest descent (direction not a descent direction).
    pub restarts: usize,
    /// Final Riemannian gradient norm.
    pub grad_norm: f64,
    /// Why it stopped.
    pub stop: StopReason,
    /// Wall time, seconds.
    pub seconds: f64,
}

impl SolveInfo {
    /// The counts after evaluating the start point once (cost and gradient).
    pub(crate) fn after_start() -> Self {
        Self {
            iterations: 0,
            cost_evaluations: 1,
            gradient_evaluations: 1,
            hessian_evaluations: 0,
            restarts: 0,
            grad_norm: 0.0,
            stop: StopReason::MaxIterations,
            seconds: 0.0,
        }
    }
}

/// A solver's answer.
#[derive(Debug, Clone, PartialEq)]
pub struct Solution<S> {
    /// The final point.
    pub point: Vec<S>,
    /// The cost there (the minimised quantity).
    pub cost: f64,
    /// Counts and stop reason.
    pub info: SolveInfo,
}

/// One iteration, as shown to an [`Observer`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IterationRecord {
    /// Iteration number (0 = the start point).
    pub iteration: usize,
    /// Cost.
    pub cost: f64,
    /// Riemannian gradient norm.
    pub grad_norm: f64,
    /// Accepted step length `‖t η‖` (0 at the start).
    pub step: f64,
    /// Armijo sufficient-decrease margin `f(x) + c₁ t ⟨g, η⟩ − f(x⁺)` (≥ 0 when accepted, except
    /// at the last trial of [`Armijo::pymanopt`], which accepts any decrease).
    pub armijo_margin: f64,
}

/// Per-iteration hook: the solver calls it without knowing who listens (argmin's observers).
pub trait Observer {
    /// Called after the start and after every iteration.
    fn observe(&mut self, record: &IterationRecord);
}

/// An observer that ignores everything.
#[derive(Debug, Default, Clone, Copy)]
pub struct NoObserver;

impl Observer for NoObserver {
    fn observe(&mut self, _: &IterationRecord) {}
}

/// An observer that keeps every record.
#[derive(Debug, Default, Clone)]
pub struct Trace(pub Vec<IterationRecord>);

impl Observer for Trace {
    fn observe(&mut self, r: &IterationRecord) {
        self.0.push(*r);
    }
}

/// A solver minimises a [`Problem`] on a [`Manifold`] from a start point.
pub trait Solver<M: Manifold> {
    /// Minimises `problem` from `x0`, reporting to `observer`.
    fn solve_observed<P: Problem<M::Scalar>>(
        &self,
        manifold: &M,
        problem: &mut P,
        x0: &[M::Scalar],
        observer: &mut dyn Observer,
    ) -> Result<Solution<M::Scalar>, OptError>;

    /// Minimises without an observer.
    fn solve<P: Problem<M::Scalar>>(
        &self,
        manifold: &M,
        problem: &mut P,
        x0: &[M::Scalar],
    ) -> Result<Solution<M::Scalar>, OptError> {
        self.solve_observed(manifold, problem, x0, &mut NoObserver)
    }
}

pub(crate) fn check_start<M: Manifold>(m: &M, x0: &[M::Scalar]) -> Result<(), OptError> {
    if x0.len() != m.ambient_len() {
        return Err(OptError::InvalidStart(format!(
            "length {} but the manifold needs {}",
            x0.len(),
            m.ambient_len()
        )));
    }
    let v = m.violation(x0);
    if !(v <= 1e-8) {
        return Err(OptError::InvalidStart(format!("not on the manifold (violation {v:e})")));
    }
    Ok(())
}
