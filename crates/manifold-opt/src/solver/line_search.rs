//! Armijo backtracking with a choice of initial step.

use crate::OptError;

/// How the first trial step of each line search is chosen.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum InitialStep {
    /// Manopt/Pymanopt-style adaptive rule: start from the previous accepted step, doubled if it
    /// was accepted at the first trial; the first search starts at `1/‖η‖`.
    Adaptive,
    /// The minimiser of the second-order model along `η`: `t₀ = −⟨g, η⟩ / ⟨η, Hess f[η]⟩`, using the
    /// problem's Hessian-vector product (one extra evaluation); falls back to `Adaptive` where the
    /// problem has none or the curvature is not positive.
    Quadratic,
    /// A fixed first trial `t₀` (in units of `η`).
    Fixed(f64),
    /// Pymanopt 2.2's `AdaptiveLineSearcher` rule: the first search starts at `1/‖η‖`, every later
    /// one at the previous accepted step, kept as it is if that search took exactly one
    /// contraction (two trials) and doubled otherwise (accepted at the first trial, or after two or
    /// more contractions). With [`Armijo::pymanopt`] the iterates are Pymanopt's
    /// (docs/decisions.md entry 61).
    PymanoptAdaptive,
}

/// Armijo backtracking: accept the first `t = t₀ ρ^i` with
/// `f(R_x(t η)) ≤ f(x) + c₁ t ⟨grad f, η⟩` (argmin `linesearch/condition/armijo.rs`).
/// Defaults: `c₁ = 1e-4`, `ρ = 0.5`, 30 trials, initial step [`InitialStep::Quadratic`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Armijo {
    pub(crate) c1: f64,
    pub(crate) contraction: f64,
    pub(crate) max_trials: usize,
    pub(crate) initial: InitialStep,
    /// Accept the last trial if it decreases the cost at all (Pymanopt's rule).
    pub(crate) accept_decrease_at_last: bool,
    /// Retry a failed search once along `−grad` with the first step `1/‖grad‖`.
    pub(crate) retry_steepest: bool,
}

impl Default for Armijo {
    fn default() -> Self {
        Self {
            c1: 1e-4,
            contraction: 0.5,
            max_trials: 30,
            initial: InitialStep::Quadratic,
            accept_decrease_at_last: false,
            retry_steepest: false,
        }
    }
}

impl Armijo {
    /// Pymanopt 2.2's `AdaptiveLineSearcher` with its defaults: sufficient decrease `c₁ = 0.5`,
    /// contraction `ρ = 0.5`, at most 10 contractions (11 trials), initial step
    /// [`InitialStep::PymanoptAdaptive`], and Pymanopt's fallback: when the last trial misses
    /// the Armijo condition but still decreases the cost, it is accepted (its
    /// [`super::IterationRecord::armijo_margin`] is then negative). Where no trial decreases the
    /// cost, Pymanopt stops (a zero step); here the search is tried once more along `−grad` from
    /// `1/‖grad‖` (a restart, as the first search), and only a second failure stops
    /// ([`super::StopReason::LineSearchFailed`], at the same point). The doubling can carry a
    /// step far too long into an iteration whose direction is much longer, and ten contractions
    /// do not recover it: Pymanopt 2.2.1 stops there at a fraction of the optimum on some
    /// rank-one instances (`tests/solvers.rs`), the retry goes on. Runs that Pymanopt does not
    /// stop that way are unchanged.
    pub fn pymanopt() -> Self {
        Self {
            c1: 0.5,
            contraction: 0.5,
            max_trials: 11,
            initial: InitialStep::PymanoptAdaptive,
            accept_decrease_at_last: true,
            retry_steepest: true,
        }
    }
    /// Sufficient-decrease constant `c₁ ∈ (0, 1)`.
    pub fn c1(mut self, c1: f64) -> Result<Self, OptError> {
        if !(c1 > 0.0 && c1 < 1.0) {
            return Err(OptError::InvalidParameter {
                name: "c1",
                value: c1,
                constraint: "must be in (0, 1)",
            });
        }
        self.c1 = c1;
        Ok(self)
    }
    /// Backtracking factor `ρ ∈ (0, 1)`.
    pub fn contraction(mut self, rho: f64) -> Result<Self, OptError> {
        if !(rho > 0.0 && rho < 1.0) {
            return Err(OptError::InvalidParameter {
                name: "contraction",
                value: rho,
                constraint: "must be in (0, 1)",
            });
        }
        self.contraction = rho;
        Ok(self)
    }
    /// Maximum trials per search (≥ 1).
    pub fn max_trials(mut self, n: usize) -> Result<Self, OptError> {
        self.max_trials = super::at_least_one("max_trials", n)?;
        Ok(self)
    }
    /// Initial-step rule; a fixed step must be finite and > 0.
    pub fn initial(mut self, rule: InitialStep) -> Result<Self, OptError> {
        if let InitialStep::Fixed(t) = rule
            && !(t.is_finite() && t > 0.0)
        {
            return Err(OptError::InvalidParameter {
                name: "initial step",
                value: t,
                constraint: "must be finite and > 0",
            });
        }
        self.initial = rule;
        Ok(self)
    }
}
