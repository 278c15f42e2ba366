//! # nf-channel
//!
//! The near-field wideband OFDM channel of an `N`-element uniform linear array and `K`
//! single-antenna users (docs/model.md §1–3, §5): geometry, subcarriers, steering vectors with
//! their exact derivatives in polar and Cartesian coordinates, pilots, noise, snapshots and a
//! reproducible random-stream scheme for Monte Carlo trials.
//!
//! Everything is `f64`/`c64`: carrier phases reach 5·10⁴ rad at 300 GHz and 8 m.
//!
//! ```
//! use nf_channel::{Scenario, UserGeometry, steering};
//! let sc = Scenario::table_i();
//! let g = UserGeometry::new(sc.ula(), sc.users()[0]);
//! let s = steering::steering(&g, sc.band().carrier_hz());
//! assert_eq!(s.nrows(), 256);
//! ```

mod band;
mod error;
mod geometry;
pub mod names;
pub mod phasor;
pub mod planar;
mod scenario;
pub mod signal;
pub mod simd;
pub mod steering;

pub use band::Band;
pub use error::ChannelError;
pub use geometry::{
    Cartesian, Polar, SPEED_OF_LIGHT_M_PER_S, Ula, element_distance_excess_m, element_distance_m,
};
pub use planar::{Cartesian3, PlanarGeometry, PlanarScenario, Spherical, Ura};
pub use scenario::Scenario;
pub use signal::{Pilots, Snr, TrialRng, trial_rng};
pub use steering::{RangeDerivative, UserGeometry};
