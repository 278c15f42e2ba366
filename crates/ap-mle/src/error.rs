//! The error type of the estimation layer.

use thiserror::Error;

/// Why localisation could not run.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum MleError {
    /// Identifiability needs `K ≤ N_d − 1` (MODEL §6).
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
    /// The search region contains no valid position.
    #[error("the search region is empty: {0}")]
    EmptyRegion(String),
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
