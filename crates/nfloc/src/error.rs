//! The error type of the facade crate and the CLI.

use thiserror::Error;

/// Everything that can go wrong in the facade: configuration, I/O, and the layers below.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum NflocError {
    /// A configuration file could not be read.
    #[error("cannot read config file {path}: {source}")]
    ReadConfig {
        /// The path given.
        path: String,
        /// The I/O error.
        source: std::io::Error,
    },
    /// A configuration file is not valid TOML of the schema (unknown key, wrong type, …).
    #[error("invalid config {path}: {message}")]
    ParseConfig {
        /// The path given.
        path: String,
        /// The parser's message (names the key).
        message: String,
    },
    /// A value is of the right type but violates a constraint.
    #[error("invalid configuration: {0}")]
    InvalidConfig(String),
    /// A planar configuration (`array.rows ≥ 2`, docs/model.md §10) given to a computation that
    /// is linear-array only so far (Algorithm 1, maps, figures).
    #[error(
        "array.rows = {rows}: {what} does not support planar arrays (array.rows >= 2) yet; use array.rows = 1"
    )]
    PlanarUnsupported {
        /// The configured `array.rows`.
        rows: usize,
        /// What refused it, and what is missing.
        what: &'static str,
    },
    /// An analog file could not be read or parsed.
    #[error("invalid analog file {path}: {message}")]
    AnalogFile {
        /// The path given.
        path: String,
        /// What is wrong (every mismatch, one per line).
        message: String,
    },
    /// An invalid command-line value.
    #[error("invalid argument {name}: {message}")]
    InvalidArgument {
        /// The option.
        name: &'static str,
        /// What is wrong.
        message: String,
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
    /// An error of the estimation layer.
    #[error(transparent)]
    Mle(#[from] ap_mle::MleError),
    /// An error of the design layer.
    #[error(transparent)]
    Design(#[from] beamfocus::DesignError),
    /// A result could not be formatted (CSV, JSON): a failure of the program, not of the input.
    #[error("cannot format the output: {0}")]
    Output(String),
    /// A result file could not be written.
    #[error("cannot write {path}: {source}")]
    Write {
        /// The path.
        path: String,
        /// The I/O error.
        source: std::io::Error,
    },
    /// A file the program wrote earlier (a parts file of `--resume`) exists but cannot be read.
    #[error("cannot read {path}: {source}")]
    Read {
        /// The path.
        path: String,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The worker thread pool could not be started.
    #[error("cannot start a pool of {threads} worker threads: {source}")]
    ThreadPool {
        /// Threads asked for.
        threads: usize,
        /// rayon's error.
        source: rayon::ThreadPoolBuildError,
    },
    /// An environment variable that sets a limit is not a valid value.
    #[error("invalid environment variable {name} = {value:?}: {constraint}")]
    InvalidEnv {
        /// The variable.
        name: &'static str,
        /// Its value.
        value: String,
        /// What it must be.
        constraint: &'static str,
    },
    /// The run would need more memory than the limit (docs/decisions.md, "Size limits").
    #[error(
        "this scenario needs {}; the limit is {}; set {} to raise it (largest part: {what})",
        crate::limits::format_estimate(*.needed_bytes),
        crate::limits::format_bytes(*.limit_bytes),
        crate::limits::MEMORY_LIMIT_VAR
    )]
    MemoryLimit {
        /// The estimate, bytes (`u64::MAX` if it overflows 64 bits).
        needed_bytes: u64,
        /// The limit, bytes.
        limit_bytes: u64,
        /// The largest part of the estimate, in words.
        what: String,
    },
    /// The run would need more work than the limit (docs/decisions.md, "Size limits").
    #[error(
        "this run needs about {} operations ({}); the limit is {} operations; set {} to raise it",
        crate::limits::format_sig(*.needed_ops),
        crate::limits::format_duration(*.needed_ops / crate::limits::OPS_PER_SECOND),
        crate::limits::format_sig(*.limit_ops),
        crate::limits::WORK_LIMIT_VAR
    )]
    WorkLimit {
        /// The estimate, operations.
        needed_ops: f64,
        /// The limit, operations.
        limit_ops: f64,
    },
}

impl NflocError {
    /// True for errors in what the user typed or supplied: a flag, a configuration key, the
    /// content of a file, a size beyond a limit (exit status 2); false for failures found while
    /// computing or doing I/O: a numerical failure, a thread pool, a file that cannot be written
    /// (exit status 1). The match is exhaustive and each layer classifies its own variants
    /// (`is_input_error`), so a new variant must be classified where it is defined.
    pub fn is_usage(&self) -> bool {
        match self {
            NflocError::ReadConfig { .. }
            | NflocError::ParseConfig { .. }
            | NflocError::InvalidConfig(_)
            | NflocError::PlanarUnsupported { .. }
            | NflocError::AnalogFile { .. }
            | NflocError::InvalidArgument { .. }
            | NflocError::InvalidEnv { .. }
            | NflocError::MemoryLimit { .. }
            | NflocError::WorkLimit { .. } => true,
            NflocError::Output(_)
            | NflocError::Write { .. }
            | NflocError::Read { .. }
            | NflocError::ThreadPool { .. } => false,
            NflocError::Channel(e) => e.is_input_error(),
            NflocError::Hybrid(e) => e.is_input_error(),
            NflocError::Crb(e) => e.is_input_error(),
            NflocError::Mle(e) => e.is_input_error(),
            NflocError::Design(e) => e.is_input_error(),
        }
    }

    /// The process exit status for this error: 2 for a usage error, 1 for a runtime failure
    /// (README, "Exit codes and errors").
    pub fn exit_code(&self) -> u8 {
        if self.is_usage() { 2 } else { 1 }
    }
}
