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
    /// The Conditional bound needs `K < N_d` (MODEL §7): at `K = N_d` the amplitudes absorb every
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
