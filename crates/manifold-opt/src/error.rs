//! The error type of manifold-opt.

use thiserror::Error;

/// Invalid solver parameters or inputs.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum OptError {
    /// A parameter outside its range.
    #[error("{name} = {value} is invalid: {constraint}")]
    InvalidParameter {
        /// Parameter name.
        name: &'static str,
        /// Value given.
        value: f64,
        /// The constraint, in words.
        constraint: &'static str,
    },
    /// The start point has the wrong length or is not on the manifold.
    #[error("start point is invalid: {0}")]
    InvalidStart(String),
    /// The cost or gradient is not finite at the start point.
    #[error("cost or gradient is not finite at the start point")]
    NonFiniteStart,
    /// A multi-start run was given no starts.
    #[error("multi-start needs at least one start point")]
    NoStarts,
}

impl OptError {
    /// True when the caller's input is at fault (a parameter, a start point, no starts), false
    /// when the problem itself failed (a non-finite cost or gradient). Exhaustive, so that a new
    /// variant must be classified.
    pub fn is_input_error(&self) -> bool {
        match self {
            OptError::InvalidParameter { .. } | OptError::InvalidStart(_) | OptError::NoStarts => true,
            OptError::NonFiniteStart => false,
        }
    }
}
