//! The error type of the estimation layer.

use thiserror::Error;

/// Why localisation could not run.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum MleError {
    /// Identifiability needs `K ≤ N_d − 1` (docs/model.md §6).
    #[error("cannot localise {users} users with {rf_chains} RF chains: need K <= N_d - 1")]
    TooManyUsers {
        /// `K`.
        users: usize,
        /// `N_d`.
        rf_chains: usize,
    },
    /// No user to localise.
    #[error("K must be at least 1")]
    NoUsers,
    /// The search region contains no valid position (its bounds are not finite, not ordered or
    /// not in front of the array).
    #[error("the search region is empty: {0}")]
    EmptyRegion(String),
    /// The combined steering vectors of the users already found are linearly dependent on a
    /// subcarrier (two users at one position, or a combiner that cannot tell them apart), so
    /// they cannot be projected out (docs/model.md §6).
    #[error(
        "the users' combined steering vectors are linearly dependent on subcarrier {subcarrier}: they cannot be projected out (two users at one position, or an analog setting that cannot tell them apart?)"
    )]
    DependentSteering {
        /// Subcarrier index (0-based).
        subcarrier: usize,
    },
    /// The worker thread pool of the Monte Carlo could not be started.
    #[error("cannot start a pool of {threads} worker threads: {reason}")]
    ThreadPool {
        /// Threads asked for.
        threads: usize,
        /// The operating system's or rayon's message.
        reason: String,
    },
    /// A parameter outside its range.
    #[error("{name} = {value} is invalid: {constraint}")]
    InvalidParameter {
        /// Parameter name.
        name: &'static str,
        /// Value given.
        value: f64,
        /// The constraint.
        constraint: &'static str,
    },
    /// Observation and combiner disagree.
    #[error("{what}: expected {expected}, got {got}")]
    Mismatch {
        /// What disagrees.
        what: &'static str,
        /// Expected size.
        expected: usize,
        /// Size given.
        got: usize,
    },
    /// A Monte Carlo run was stopped between chunks by its caller
    /// (`montecarlo::run_interruptible`).
    #[error("interrupted after {done} of {trials} trials")]
    Interrupted {
        /// Trials finished.
        done: usize,
        /// Trials asked for.
        trials: usize,
    },
    /// An error of the channel layer.
    #[error(transparent)]
    Channel(#[from] nf_channel::ChannelError),
    /// An error of the hybrid-array layer.
    #[error(transparent)]
    Hybrid(#[from] hybrid_array::HybridError),
    /// An error of the bound layer.
    #[error(transparent)]
    Crb(#[from] fim_crb::CrbError),
}

impl MleError {
    /// True when the caller's input is at fault (a value outside its domain, `K ≥ N_d`, an empty
    /// region, inputs of different sizes), false when a computation or the system failed
    /// (dependent steering vectors, a singular FIM, a thread pool). Exhaustive, so that a new
    /// variant must be classified.
    pub fn is_input_error(&self) -> bool {
        match self {
            MleError::TooManyUsers { .. }
            | MleError::NoUsers
            | MleError::EmptyRegion(_)
            | MleError::InvalidParameter { .. }
            | MleError::Mismatch { .. } => true,
            MleError::DependentSteering { .. }
            | MleError::ThreadPool { .. }
            | MleError::Interrupted { .. } => false,
            MleError::Channel(e) => e.is_input_error(),
            MleError::Hybrid(e) => e.is_input_error(),
            MleError::Crb(e) => e.is_input_error(),
        }
    }
}
