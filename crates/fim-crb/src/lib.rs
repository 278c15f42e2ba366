//! # fim-crb
//!
//! Fisher information and position error bounds for near-field wideband localisation with a
//! hybrid array (docs/model.md §7, §11). Four bounds, always named, tightest first:
//! - [`Bound::KnownPilot`]: the paper's CRB (eqs. (29)–(32)): pilots, amplitudes and carrier
//!   phase known; it carries carrier-phase ranging information far below what Algorithm 1 reaches;
//! - [`Bound::PilotGain`]: pilots and transmit times known, one unknown complex gain per user
//!   (docs/model.md §11): group-delay ranging over the band remains;
//! - [`Bound::PilotClock`]: as PilotGain plus an unknown clock offset per user (docs/model.md §11):
//!   range from the wavefront curvature only;
//! - [`Bound::Conditional`]: the deterministic (Stoica–Nehorai) bound with an unknown complex
//!   amplitude per user, subcarrier and snapshot, the one Algorithm 1 is compared with.
//!
//! All in the expected form (`P = L·I`) or from a realized pilot sequence; the Cartesian FIM
//! `F_E = Jᵀ F J`; total, per-user and user-averaged PEB; polar standard deviations; and a
//! `K = 1` fast path for PEB maps ([`single_user_peb_map`]). Planar arrays with 3-D users
//! (docs/model.md §10): [`PlanarFimWorkspace`], [`planar_expected_fim`], [`PlanarFisherInfo`] and
//! the `K = 1` map on a plane of points, [`planar_single_user_peb_map`].
//!
//! A "paper-style CRB" (KnownPilot, `L = 1`, user-averaged; docs/model.md §7) is
//! [`Bound::KnownPilot`] with [`PilotModel::Expected`]`{ snapshots: 1 }` and
//! [`PositionErrorBound::user_mean_m`].

mod error;
mod fim;
mod map;
mod peb;
mod pilot;
mod planar;

pub use error::CrbError;
pub use fim::{Bound, FimWorkspace, FisherInfo, PilotModel, expected_fim, fisher_information};
pub use map::{MapPlane, NoiseReference, SingleUserPeb, planar_single_user_peb_map, single_user_peb_map};
pub use peb::{MAX_CONDITION, PositionErrorBound};
pub use planar::{
    PlanarFimWorkspace, PlanarFisherInfo, PlanarPositionErrorBound, planar_expected_fim,
    planar_fisher_information,
};
