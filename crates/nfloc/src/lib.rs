//! # nfloc
//!
//! Near-field wideband localisation with terahertz extremely large arrays whose hybrid front end
//! uses true-time delayers and phase shifters. This facade re-exports the layers
//! ([`nf_channel`], [`hybrid_array`], [`fim_crb`], [`ap_mle`], [`manifold_opt`], [`beamfocus`]) and
//! adds what a study of a scenario needs above them: the TOML scenario configuration (defaults:
//! the paper's Table I), analog presets and files, the size limits checked before a run starts
//! ([`limits`]), and the computations behind the `nfloc crb`, `locate` and `design` commands. It
//! carries no command-line, plotting or progress-bar stack: the figures are in the
//! `nfloc-experiments` crate and the binary in `nfloc-cli` (docs/ARCHITECTURE.md). Every error is an [`NflocError`]; its
//! [`NflocError::is_usage`] separates what the user supplied (exit status 2) from what failed
//! while computing (exit status 1).
//!
//! ```
//! use nfloc::{Config, crb::{BoundSeries, crb_rows}, analog::{AnalogPreset, preset}};
//! let setup = Config::default().setup().unwrap();
//! let a = preset(&setup, AnalogPreset::Unit, 0, 1).unwrap();
//! let rows = crb_rows(&setup, &a, &[BoundSeries::KnownPilot], &[-20.0]).unwrap();
//! assert!((rows[0].peb.total_m - 0.0385).abs() < 0.001);
//! ```

pub mod analog;
mod config;
pub mod crb;
pub mod design;
mod error;
pub mod limits;
pub mod locate;

pub use ap_mle;
pub use beamfocus;
pub use config::{
    ArrayConfig, BandConfig, Config, HybridConfig, PlanarSetup, Setup, SignalConfig, UserConfig,
};
pub use error::NflocError;
pub use fim_crb;
pub use hybrid_array;
pub use manifold_opt;
pub use nf_channel;
