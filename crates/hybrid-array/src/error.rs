//! The error type of the hybrid-array layer.

use nf_channel::ChannelError;
use thiserror::Error;

/// Invalid hybrid-array descriptions: partitions, phases, delays, lengths.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum HybridError {
    /// A count of the partition is zero.
    #[error("{name} must be at least 1, got 0")]
    ZeroCount {
        /// Which count.
        name: &'static str,
    },
    /// `N_d · N_t` does not divide `N` (docs/model.md §4).
    #[error(
        "the partition does not divide the array: N = {elements} is not a multiple of rf_chains × ttds_per_chain = {rf_chains} × {ttds_per_chain}"
    )]
    PartitionDoesNotDivide {
        /// Number of elements `N`.
        elements: usize,
        /// `N_d`.
        rf_chains: usize,
        /// `N_t`.
        ttds_per_chain: usize,
    },
    /// A delay is outside `[0, t_max]` or not finite.
    #[error("delay of chain {chain}, TTD {ttd} is {delay_s} s: must be finite and in [0, {max_delay_s}] s")]
    DelayOutOfRange {
        /// RF chain index.
        chain: usize,
        /// TTD index within the chain.
        ttd: usize,
        /// The delay given.
        delay_s: f64,
        /// `t_max`.
        max_delay_s: f64,
    },
    /// `t_max` is negative or not finite.
    #[error("max_delay_s must be finite and >= 0, got {value}")]
    InvalidMaxDelay {
        /// The value given.
        value: f64,
    },
    /// A phase is not finite.
    #[error("phase of element {element} is not finite ({value})")]
    NonFinitePhase {
        /// Element index.
        element: usize,
        /// The value given.
        value: f64,
    },
    /// An array has the wrong length.
    #[error("{what}: expected {expected} values, got {got}")]
    LengthMismatch {
        /// What was being described.
        what: &'static str,
        /// Expected length.
        expected: usize,
        /// Length given.
        got: usize,
    },
    /// An error of the channel layer.
    #[error(transparent)]
    Channel(#[from] ChannelError),
}

impl HybridError {
    /// True when the caller's input is at fault (every variant of this layer describes an
    /// invalid partition, phase, delay or length). Exhaustive, so that a new variant must be
    /// classified.
    pub fn is_input_error(&self) -> bool {
        match self {
            HybridError::ZeroCount { .. }
            | HybridError::PartitionDoesNotDivide { .. }
            | HybridError::DelayOutOfRange { .. }
            | HybridError::InvalidMaxDelay { .. }
            | HybridError::NonFinitePhase { .. }
            | HybridError::LengthMismatch { .. } => true,
            HybridError::Channel(e) => e.is_input_error(),
        }
    }
}
