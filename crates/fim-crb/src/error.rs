//! The error type of the bound layer.

use hybrid_array::HybridError;
use nf_channel::ChannelError;
use thiserror::Error;

/// Why a bound could not be computed.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum CrbError {
    /// The Fisher information is singular or too ill-conditioned to invert in `f64`.
    #[error(
        "the Fisher information is singular or ill-conditioned (condition number {cond:e} after equilibration): {reason}"
    )]
    SingularFim {
        /// Condition number of the equilibrated FIM (`+∞` if singular).
        cond: f64,
        /// What makes it so, in words.
        reason: &'static str,
    },
    /// The Conditional bound needs `K < N_d` (docs/model.md §7): at `K = N_d` the amplitudes absorb every
    /// perturbation.
    #[error("the conditional bound needs fewer users than RF chains: K = {users}, N_d = {rf_chains}")]
    NotIdentifiable {
        /// `K`.
        users: usize,
        /// `N_d`.
        rf_chains: usize,
    },
    /// Two users' combined steering vectors are linearly dependent on a subcarrier.
    #[error("users' combined steering vectors are linearly dependent on subcarrier {subcarrier}")]
    DependentSteering {
        /// Subcarrier index.
        subcarrier: usize,
    },
    /// A nuisance parameter of a pilot-aware bound (docs/model.md §11) cannot be told apart from
    /// the others: its column, stacked over subcarriers (and the pilot factor), is zero or lies in
    /// the span of the columns before it (e.g. a user with no combined gain on any subcarrier).
    #[error("the {parameter} nuisance of user {user} is not identifiable apart from the other nuisances")]
    UnidentifiableNuisance {
        /// User index (0-based).
        user: usize,
        /// Which nuisance: `"Re g"`, `"Im g"` or `"clock offset"`.
        parameter: &'static str,
    },
    /// A parameter outside its domain (e.g. `L = 0` snapshots).
    #[error("{name} = {value} is invalid: {constraint}")]
    InvalidParameter {
        /// Parameter name.
        name: &'static str,
        /// Value given.
        value: f64,
        /// The constraint.
        constraint: &'static str,
    },
    /// A bound that is not available for this kind of array (the pilot-aware bounds of
    /// docs/model.md §11 on planar arrays with elevation, so far).
    #[error("the {bound} bound is not available {context}")]
    UnsupportedBound {
        /// The bound's name.
        bound: &'static str,
        /// Where it is not available.
        context: &'static str,
    },
    /// Inputs of different sizes.
    #[error("{what}: expected {expected}, got {got}")]
    Mismatch {
        /// What disagrees.
        what: &'static str,
        /// Expected size.
        expected: usize,
        /// Size given.
        got: usize,
    },
    /// An error of the channel layer.
    #[error(transparent)]
    Channel(#[from] ChannelError),
    /// An error of the hybrid-array layer.
    #[error(transparent)]
    Hybrid(#[from] HybridError),
}

impl CrbError {
    /// True when the caller's input is at fault (`K ≥ N_d` for the Conditional bound, a
    /// parameter outside its domain, inputs of different sizes), false when the computation
    /// failed (a singular FIM, dependent steering vectors). Exhaustive, so that a new variant
    /// must be classified.
    pub fn is_input_error(&self) -> bool {
        match self {
            CrbError::NotIdentifiable { .. }
            | CrbError::InvalidParameter { .. }
            | CrbError::UnsupportedBound { .. }
            | CrbError::Mismatch { .. } => true,
            CrbError::SingularFim { .. }
            | CrbError::DependentSteering { .. }
            | CrbError::UnidentifiableNuisance { .. } => false,
            CrbError::Channel(e) => e.is_input_error(),
            CrbError::Hybrid(e) => e.is_input_error(),
        }
    }
}
