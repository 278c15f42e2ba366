//! # ap-mle
//!
//! Maximum-likelihood localisation by alternating projection (the paper's Algorithm 1,
//! docs/model.md §6) on top of the channel, combiner and bound layers:
//! - [`Observation`]: sample covariances `R_m` from combined snapshots, synthesised with noise
//!   drawn directly in `N_d` dimensions ([`synthesize`]) or exactly per element
//!   ([`synthesize_exact`]);
//! - the concentrated log-likelihood and its per-user AP form with analytic gradient
//!   ([`UserLikelihood`], [`concentrated_log_likelihood`], [`Projector`]);
//! - the coarse-to-fine search ([`search`]): Fresnel + FFT over `sin θ` per range ring, then
//!   Newton on the exact model;
//! - Algorithm 1 ([`Localizer`]) and the Monte Carlo harness ([`montecarlo`]);
//! - Algorithm 1 on planar arrays with 3-D users ([`planar`], [`planar_montecarlo`],
//!   docs/model.md §10);
//! - the estimators that use the pilots, `pilot-gain` and `pilot-clock` ([`pilot`],
//!   docs/model.md §11).

mod ap;
mod error;
pub mod likelihood;
pub mod montecarlo;
mod observe;
pub mod pilot;
pub mod planar;
pub mod planar_montecarlo;
mod region;
pub mod search;

pub use ap::{ApInfo, ApParams, ApStep, Localizer};
pub use error::MleError;
pub use likelihood::{Projector, UserLikelihood, concentrated_log_likelihood, likelihood_map};
pub use observe::{Observation, combined_channels, synthesize, synthesize_exact, synthesize_with_pilots};
pub use planar::{PlanarLocalizer, PlanarRegion, synthesize_planar};
pub use region::SearchRegion;
pub use search::SearchParams;
