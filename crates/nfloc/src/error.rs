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
    /// A result could not be formatted (CSV, JSON).
    #[error("cannot format the output: {0}")]
    Output(String),
    /// A file or directory could not be read (a runtime I/O failure, exit status 1): a figure's
    /// parts file or a shard directory given to `nfloc merge`.
    #[error("cannot read {path}: {source}")]
    Read {
        /// The path.
        path: String,
        /// The I/O error.
        source: std::io::Error,
    },
    /// A result file could not be written.
    #[error("cannot write {path}: {source}")]
    Write {
        /// The path.
        path: String,
        /// The I/O error.
        source: std::io::Error,
    },
}

impl NflocError {
    /// True for errors in what the user typed or supplied (exit status 2), false for errors
    /// found while computing (exit status 1).
    /// `K ≥ N_d` and invalid search settings are input errors too.
    pub fn is_usage(&self) -> bool {
        use ap_mle::MleError as M;
        use fim_crb::CrbError as C;
        match self {
            NflocError::Crb(C::NotIdentifiable { .. }) => true,
            NflocError::Mle(
                M::TooManyUsers { .. } | M::NoUsers | M::EmptyRegion(_) | M::InvalidParameter { .. },
            ) => true,
            NflocError::Design(
                beamfocus::DesignError::NotIdentifiable { .. }
                | beamfocus::DesignError::InvalidParameter { .. }
                | beamfocus::DesignError::Mismatch { .. },
            ) => true,
            NflocError::Crb(_)
            | NflocError::Mle(_)
            | NflocError::Design(_)
            | NflocError::Write { .. }
            | NflocError::Read { .. } => false,
            _ => true,
        }
    }
}
