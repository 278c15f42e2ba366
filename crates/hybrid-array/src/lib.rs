//! # hybrid-array
//!
//! The TTD + phase-shifter hybrid array of docs/model.md §4: the partition `N = N_d N_t N_s`, analog
//! settings that cannot hold an invalid value, the structured combiner `Q_m = T_m A` applied in
//! O(N) per subcarrier (never densely on a hot path), the fused combined-steering kernel that
//! the bound and estimation layers share, the named presets, and quantised hardware
//! ([`Quantisation`]: `b`-bit phase shifters and a delay step, docs/model.md §12).
//!
//! Special cases: PS-only is `t_max = 0`; fully digital is [`AnalogConfig::fully_digital`]
//! (`Q_m = I`); single carrier is a band with `M = 1`.
//!
//! ```
//! use hybrid_array::{AnalogConfig, Combiner, Partition};
//! use nf_channel::Scenario;
//! let sc = Scenario::table_i();
//! let p = Partition::new(256, 8, 16).unwrap();
//! let q = Combiner::new(&AnalogConfig::unit(p, 5e-9).unwrap(), sc.band());
//! let dense = q.to_dense(0); // tests only
//! let qqh = &dense * dense.adjoint();
//! assert!((qqh[(0, 0)].re - 32.0).abs() < 1e-12 && qqh[(0, 1)].norm() < 1e-12);
//! ```

mod analog;
mod combined;
mod combiner;
mod error;
pub mod orth;
mod partition;
pub mod planar;
pub mod presets;
pub mod quant;
mod weighted;

pub use analog::AnalogConfig;
pub use combined::{CombineScratch, CombinedSteering, RESYNC_EVERY, RangeColumn};
pub use combiner::Combiner;
pub use error::HybridError;
pub use orth::{OrthoError, orthonormalize, project_out};
pub use partition::Partition;
pub use planar::PlanarCombinedSteering;
pub use quant::{GRID_TOLERANCE, MAX_PHASE_BITS, Quantisation};
pub use weighted::{WeightedScratch, WeightedSteering};
