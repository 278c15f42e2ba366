//! # beamfocus
//!
//! Analog coefficient design for localisation (paper §IV, docs/model.md §8): choose the phase shifters
//! `A` and the true-time delays `T_m` that make localisation of users at assumed positions best.
//!
//! - [`Objective`]: the paper's trace objective `Σ_m ‖Q_m(D_m + B_m)‖_F²` exactly as written, the
//!   traces of the Cartesian KnownPilot and Conditional FIMs, and the two PEBs themselves, each
//!   with an analytic gradient in the phases and the delays ([`DesignContext::gradient`]);
//! - [`design`]: the alternation of the PS step (Riemannian CG on the complex circle, per RF chain
//!   for the quadratic objectives) and the TTD step (coordinate-wise 1-D search that resolves the
//!   carrier period, with or without a common sub-array phase, or a joint gradient step); the
//!   objective never gets worse ([`DesignInfo::values`]);
//! - [`design_on_grid`]: designs for quantised hardware (docs/model.md §12): the continuous design
//!   rounded to the grid ([`GridMethod::RoundOnly`], the baseline) or improved on the grid by
//!   discrete coordinate ascent ([`GridMethod::CoordinateAscent`]), never worse than the baseline;
//! - [`Scheme`]: `optimal`, `ps-only`, `random`, the focus presets and `prior(σ)`, built for a
//!   [`Setup`] (scenario, partition, `t_max`);
//! - [`alternating_localization`]: Algorithm 2 (localise, redesign at the estimate, observe anew);
//! - planar arrays (docs/model.md §10): [`DesignContext::new_planar`] gives every point objective
//!   three parameters per user `(d, θ, φ)` with the Cartesian metric `diag(1, d² cos²φ, d²)`, and
//!   [`design_at_planar`] designs from the 3-D foci ([`split_focus_planar`]); the robust
//!   objectives take a 3-D prior ([`PlanarPositionPrior`], [`RobustContext::new_planar`],
//!   [`design_robust_at_planar`]); `rows = 1` is the linear context to the bit.
//!
//! ```
//! use beamfocus::{DesignOptions, Objective, Scheme, Setup, build_scheme};
//! use hybrid_array::Partition;
//! use nf_channel::Scenario;
//! let setup = Setup::new(Scenario::table_i(), Partition::new(256, 8, 16).unwrap(), 5e-9).unwrap();
//! let d = build_scheme(&Scheme::Optimal, &setup, Objective::Paper, &DesignOptions::default()).unwrap();
//! let info = d.info.unwrap();
//! assert!(info.values.windows(2).all(|w| w[1] >= w[0]));
//! ```

mod alternating;
mod context;
mod design;
mod error;
mod kernel;
mod objective;
mod robust;
mod schemes;
mod setup;

pub use alternating::{
    AlternatingIteration, AlternatingParams, AlternatingStart, DEFAULT_INFLATION, DEFAULT_MAX_PRIOR_SIGMA_M,
    alternating_localization, alternating_monte_carlo, redesign_prior, rmse_per_iteration,
};
pub use context::{DesignContext, ObjectiveGradient};
pub use design::{
    Design, DesignInfo, DesignOptions, GRID_REL_TOL, GridDesign, GridInfo, GridMethod, GridOptions,
    PositionedGridDesign, ROBUST_REL_TOL, TtdUpdate, design, design_at_on_grid, design_at_planar_on_grid,
    design_best_of, design_on_grid,
};
pub use error::DesignError;
pub use objective::{DesignBound, Objective};
pub use robust::{
    DEFAULT_PRIOR_SAMPLES, PlanarPositionPrior, PositionPrior, RobustContext, design_robust,
    design_robust_at, design_robust_at_planar, design_robust_best_start,
};
pub use schemes::{
    PRIOR_STREAM, PlanarPositionedDesign, PositionedDesign, RANDOM_ANALOG_STREAM, Scheme, SchemeDesign,
    build_scheme, default_starts, design_at, design_at_planar, perturb_positions, perturb_positions_planar,
    split_focus, split_focus_planar,
};
pub use setup::Setup;
