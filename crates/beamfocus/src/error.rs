//! The error type of the design layer.

use fim_crb::CrbError;
use hybrid_array::HybridError;
use manifold_opt::OptError;
use nf_channel::ChannelError;
use thiserror::Error;

/// Why a design could not be made.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum DesignError {
    /// A parameter outside its domain.
    #[error("invalid {name} = {value}: {constraint}")]
    InvalidParameter {
        /// Which parameter.
        name: &'static str,
        /// Its value.
        value: f64,
        /// What it must satisfy.
        constraint: &'static str,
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
    /// A design for no users.
    #[error("a design needs at least one user")]
    NoUsers,
    /// A design was asked to run from no start point.
    #[error("a design needs at least one start point")]
    NoStarts,
    /// The Conditional objectives need `K < N_d` (docs/model.md §6–7).
    #[error("the conditional objectives need fewer users than RF chains: K = {users}, N_d = {rf_chains}")]
    NotIdentifiable {
        /// `K`.
        users: usize,
        /// `N_d`.
        rf_chains: usize,
    },
    /// The objective is undefined at the start point (a singular FIM for a PEB objective, or
    /// dependent combined steering vectors for a Conditional one).
    #[error("the objective {objective} is undefined at the start point: {reason}")]
    UndefinedAtStart {
        /// The objective's name.
        objective: &'static str,
        /// Why.
        reason: String,
    },
    /// Rounding in a re-evaluation made the objective undefined at a point that was defined
    /// (a FIM at the edge of the conditioning limit).
    #[error("the objective {objective} became undefined during the design: {reason}")]
    BecameUndefined {
        /// The objective's name.
        objective: &'static str,
        /// Why.
        reason: String,
    },
    /// No valid perturbed position was drawn for a `prior(σ)` design.
    #[error(
        "could not draw a valid prior position for user {user} with sigma = {sigma_m} m in {draws} draws"
    )]
    PriorDraw {
        /// The user (0-based).
        user: usize,
        /// `σ`, metres.
        sigma_m: f64,
        /// Draws tried.
        draws: usize,
    },
    /// A robust objective asked of a context with one assumed position per user.
    #[error("the objective {objective} is of a position prior: evaluate it with a RobustContext")]
    NeedsPrior {
        /// The objective's name.
        objective: &'static str,
    },
    /// More than a quarter of a prior's samples are not valid positions (behind the array or on
    /// an element).
    #[error(
        "only {valid} of the {samples} prior samples are valid positions (at least three quarters are needed); the prior is too wide for the array's half-plane"
    )]
    PriorSamples {
        /// Valid samples.
        valid: usize,
        /// Samples drawn.
        samples: usize,
    },
    /// A combination of options that is not implemented.
    #[error("not supported: {what}")]
    Unsupported {
        /// What.
        what: &'static str,
    },
    /// An error of the channel layer.
    #[error(transparent)]
    Channel(#[from] ChannelError),
    /// An error of the hybrid-array layer.
    #[error(transparent)]
    Hybrid(#[from] HybridError),
    /// An error of the bound layer.
    #[error(transparent)]
    Crb(#[from] CrbError),
    /// An error of the estimation layer (Algorithm 2).
    #[error(transparent)]
    Mle(#[from] ap_mle::MleError),
    /// An error of the optimiser.
    #[error(transparent)]
    Opt(#[from] OptError),
}

impl DesignError {
    /// True when the caller's input is at fault (a parameter outside its domain, sizes that
    /// disagree, no users, `K ≥ N_d` for a Conditional objective, a prior `σ` so large that no
    /// valid position is drawn), false when the computation failed (the objective undefined at
    /// the start or during the design). Exhaustive, so that a new variant must be classified.
    pub fn is_input_error(&self) -> bool {
        match self {
            DesignError::InvalidParameter { .. }
            | DesignError::Mismatch { .. }
            | DesignError::NoUsers
            | DesignError::NoStarts
            | DesignError::NotIdentifiable { .. }
            | DesignError::PriorDraw { .. }
            | DesignError::NeedsPrior { .. }
            | DesignError::PriorSamples { .. }
            | DesignError::Unsupported { .. } => true,
            DesignError::UndefinedAtStart { .. } | DesignError::BecameUndefined { .. } => false,
            DesignError::Channel(e) => e.is_input_error(),
            DesignError::Hybrid(e) => e.is_input_error(),
            DesignError::Crb(e) => e.is_input_error(),
            DesignError::Mle(e) => e.is_input_error(),
            DesignError::Opt(e) => e.is_input_error(),
        }
    }
}
