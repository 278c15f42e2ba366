//! The errors of the experiment engine.

use thiserror::Error;

use crate::claims::ClaimsError;

/// Why a figure run, a merge or a claims check failed. [`ExperimentError::is_usage`] separates
/// what the user supplied (exit status 2) from what failed while computing (exit status 1), as
/// [`nfloc::NflocError`] does.
#[derive(Debug, Error)]
pub enum ExperimentError {
    /// An error of the library layers (configuration, arguments, numerics, I/O).
    #[error(transparent)]
    Nfloc(#[from] nfloc::NflocError),
    /// The claims of a folder cannot be checked.
    #[error(transparent)]
    Claims(#[from] ClaimsError),
    /// A parts file (`NAME.parts.jsonl`, read by `--resume` and `nfloc merge`) is not one the
    /// program wrote.
    #[error("invalid parts file {path}: {message}")]
    PartsFile {
        /// The file.
        path: String,
        /// What is wrong.
        message: String,
    },
    /// `nfloc merge` was given shards that do not hold every unit of a figure.
    #[error(
        "cannot merge {figure}: {missing} of {units} units missing (first: {first}); run the missing shards"
    )]
    MissingUnits {
        /// The figure.
        figure: &'static str,
        /// Units missing.
        missing: usize,
        /// Units of the figure.
        units: usize,
        /// The first missing unit.
        first: usize,
    },
    /// A figure's table (`NAME.csv`) cannot be read or parsed.
    #[error("invalid figure table {path}: {message}")]
    Table {
        /// The file.
        path: String,
        /// What is wrong.
        message: String,
    },
}

impl ExperimentError {
    /// Whether the error is the user's input (exit status 2) rather than a failure (1).
    pub fn is_usage(&self) -> bool {
        match self {
            ExperimentError::Nfloc(e) => e.is_usage(),
            ExperimentError::Claims(e) => e.is_usage(),
            ExperimentError::PartsFile { .. }
            | ExperimentError::MissingUnits { .. }
            | ExperimentError::Table { .. } => true,
        }
    }

    /// The process exit status: 2 for a usage error, 1 otherwise.
    pub fn exit_code(&self) -> u8 {
        if self.is_usage() { 2 } else { 1 }
    }
}
