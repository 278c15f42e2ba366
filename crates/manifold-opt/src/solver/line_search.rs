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
}

impl Default for Armijo {
    fn default() -> Self {
        Self { c1: 1e-4, contraction: 0.5, max_trials: 30, initial: InitialStep::Quadratic }
    }
}

impl Armijo {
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
