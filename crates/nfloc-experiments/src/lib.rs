//! # nfloc-experiments
//!
//! The experiment engine of nfloc: the paper's figures (docs/model.md §9; docs/figures.md) as
//! runs that never lose finished work, with their tables, pictures and the paper's claims.
//!
//! The engine is generic ([`engine`]): a figure is a fixed list of units of work; each finished
//! unit is appended to an append-only parts file; `--resume`, `--shard I/N` and [`merge`] work on
//! those files; a thread pool runs the units and the outputs are computed from the units sorted
//! by index, so threads, shards and interruptions never change a byte of a CSV. Each figure is
//! one module of [`figures`] implementing [`Experiment`]; the [`registry!`] below lists them, one
//! line each (docs/figures.md, "How to add a figure").
//!
//! ```no_run
//! use nfloc_experiments::{Figure, FigureOptions, run_figure};
//! let opts = FigureOptions { quick: true, progress: false, ..Default::default() };
//! let rep = run_figure(Figure::CrbVsSnr, &nfloc::Config::default(), &opts, "out".as_ref()).unwrap();
//! assert!(rep.complete);
//! ```

pub mod claims;
pub mod engine;
mod error;
pub mod experiment;
pub mod figures;
pub mod npz;
pub mod plot;

pub use claims::{
    CI95_Z, Check, ClaimResult, ClaimsError, ClaimsReport, Estimate, Noise, Threshold, Verdict, check_claims,
    claims_text, fmt_pm, fmt_sig, report_pages, run_time, write_report,
};
pub use engine::{
    FigureOptions, FigureReport, SchemeTime, TEST_ABORT_ENV, TIDY_COLUMNS, merge, parse_shard, read_table,
    reproduce, run_figure, run_figure_until,
};
pub use error::ExperimentError;
pub use experiment::{Experiment, SchemeId};

/// Declares the registry: the [`Figure`] enum (its variants, names and order) and the
/// experiment behind each figure. One line per figure: `Variant => module::Type, "name",`
/// with the figure's doc comment above it. The order is the order of `nfloc reproduce`.
macro_rules! registry {
    ($($(#[$doc:meta])* $variant:ident => $module:ident :: $ty:ident, $name:literal,)*) => {
        /// The figures (docs/model.md §9, docs/figures.md), in the order `reproduce` runs them.
        #[derive(
            Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize,
        )]
        pub enum Figure {
            $($(#[$doc])* #[serde(rename = $name)] $variant,)*
        }

        impl Figure {
            /// Every figure, in the order `reproduce` runs them.
            pub const ALL: [Figure; [$($name),*].len()] = [$(Figure::$variant),*];

            /// The file stem and command-line name (`rmse-vs-snr`, …).
            pub fn name(self) -> &'static str {
                match self {
                    $(Figure::$variant => $name,)*
                }
            }

            /// The experiment behind the figure.
            pub fn experiment(self) -> &'static dyn Experiment {
                match self {
                    $(Figure::$variant => &figures::$module::$ty,)*
                }
            }
        }

        nf_channel::impl_named!(Figure);
    };
}

registry! {
    /// The bounds vs SNR of the paper's six schemes.
    CrbVsSnr => crb_vs_snr::CrbVsSnr, "crb-vs-snr",
    /// RMSE vs SNR of the paper's six schemes, with the bounds of each.
    RmseVsSnr => rmse_vs_snr::RmseVsSnr, "rmse-vs-snr",
    /// PEB map of one user over 20 m × 20 m with Q focused on a fixed point, −10 dB.
    Heatmap => heatmap::Heatmap, "heatmap",
    /// Estimates per step: Algorithm 1 (Q at the true positions) and Algorithm 2, −10 dB.
    Track => track::Track, "track",
    /// RMSE per iteration of Algorithm 2 (random start, prior errors), Random and Optimal, −5 dB.
    Convergence => convergence::Convergence, "convergence",
    /// RMSE vs TTDs per chain at −5 dB.
    RmseVsNt => rmse_vs_nt::RmseVsNt, "rmse-vs-nt",
    /// RMSE vs subcarriers at −5 and −10 dB.
    RmseVsM => rmse_vs_m::RmseVsM, "rmse-vs-m",
    /// Designs for quantised hardware: PEB and RMSE vs phase bits, PEB vs TTD step, 10 dB.
    Quantisation => quantisation::Quantisation, "quantisation",
    /// The four bounds (KnownPilot ≤ PilotGain ≤ PilotClock ≤ Conditional) and their three
    /// estimators vs SNR, ps-focus on user 0, each gap labelled with its cause.
    BoundsLadder => bounds_ladder::BoundsLadder, "bounds-ladder",
    /// The Conditional and KnownPilot PEBs vs range from 1 m to 2·d_F, linear 256 × 1 and
    /// planar 64 × 4, each array's Fraunhofer distance marked (the near/far-field transition).
    NearFar => near_far::NearFar, "near-far",
    /// Linear 256 × 1 vs planar 64 × 4, 32 × 8, 16 × 16: per-user PEBs vs SNR, users at
    /// elevation 0 and 0.2 rad, ps-focus on user 0.
    Planar => planar::Planar, "planar",
}
