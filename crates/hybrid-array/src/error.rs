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
    /// `hybrid.phase_bits` is negative or above 16 (docs/model.md §12).
    #[error("hybrid.phase_bits must be in 0..=16 (0: continuous), got {value}")]
    InvalidPhaseBits {
        /// The value given.
        value: i64,
    },
    /// `hybrid.ttd_step_s` is negative or not finite (docs/model.md §12).
    #[error("hybrid.ttd_step_s must be finite and >= 0 s (0: continuous), got {value:.3e} s")]
    InvalidTtdStep {
        /// The value given.
        value: f64,
    },
    /// `hybrid.ttd_step_s` exceeds `hybrid.max_delay_s`.
    #[error("hybrid.ttd_step_s = {step_s:.3e} s is larger than hybrid.max_delay_s = {max_delay_s:.3e} s")]
    TtdStepAboveMaxDelay {
        /// `Δt`.
        step_s: f64,
        /// `t_max`.
        max_delay_s: f64,
    },
    /// `hybrid.max_delay_s / hybrid.ttd_step_s` exceeds [`crate::quant::MAX_DELAY_LEVELS`]: the
    /// delay indices would no longer be exact integers in `f64` (docs/model.md §12).
    #[error(
        "hybrid.ttd_step_s = {step_s:.3e} s is too fine for hybrid.max_delay_s = {max_delay_s:.3e} s: {levels:.3e} delay steps, at most 2^53 (use 0 for continuous delays)"
    )]
    TtdStepTooFine {
        /// `Δt`.
        step_s: f64,
        /// `t_max`.
        max_delay_s: f64,
        /// `t_max / Δt`.
        levels: f64,
    },
    /// A phase is not on the `b`-bit grid (docs/model.md §12).
    #[error(
        "phase of element {element} (chain {chain}) is {phase_rad:.3e} rad: not on the {bits}-bit grid (multiples of 2π/2^{bits} within 1e-12 relative)"
    )]
    PhaseOffGrid {
        /// Element index `n`.
        element: usize,
        /// Its RF chain.
        chain: usize,
        /// The phase given.
        phase_rad: f64,
        /// `b`.
        bits: u32,
    },
    /// A delay is not on the delay grid (docs/model.md §12).
    #[error(
        "delay of chain {chain}, TTD {ttd} is {delay_s:.3e} s: not on the grid of step {step_s:.3e} s (multiples of the step within 1e-12 relative, up to max_delay_s)"
    )]
    DelayOffGrid {
        /// RF chain index.
        chain: usize,
        /// TTD index within the chain.
        ttd: usize,
        /// The delay given.
        delay_s: f64,
        /// `Δt`.
        step_s: f64,
    },
    /// A grid operation on a quantisation whose phases or delays are continuous.
    #[error(
        "a configuration from grid indices needs quantised phases and delays (phase_bits > 0, ttd_step_s > 0)"
    )]
    NotQuantised,
    /// A grid index beyond the grid.
    #[error("{what} {index} is {value}, beyond the grid's largest index {max}")]
    IndexBeyondGrid {
        /// What the index is of.
        what: &'static str,
        /// Which element or TTD.
        index: usize,
        /// The index given.
        value: u64,
        /// The largest index of the grid.
        max: u64,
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
            | HybridError::LengthMismatch { .. }
            | HybridError::InvalidPhaseBits { .. }
            | HybridError::InvalidTtdStep { .. }
            | HybridError::TtdStepAboveMaxDelay { .. }
            | HybridError::TtdStepTooFine { .. }
            | HybridError::PhaseOffGrid { .. }
            | HybridError::DelayOffGrid { .. }
            | HybridError::NotQuantised
            | HybridError::IndexBeyondGrid { .. } => true,
            HybridError::Channel(e) => e.is_input_error(),
        }
    }
}
