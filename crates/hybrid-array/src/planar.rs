//! The combiner and presets on a planar array (docs/model.md §10).
//!
//! Nothing in the partition or the combiner changes: the partition runs over the linear element
//! index `n = q·N_y + p`, so a chain owns `N/N_d` consecutive elements in that order. The fused
//! kernel [`Combiner::combine_user`] runs on the two views of a
//! [`PlanarGeometry`]: the azimuth view gives `(q0, q1, q2)` exactly as for a linear array, the
//! elevation view gives `q3 = Q_m (b_m ∘ ∂d_{k,n}/∂φ_k)` in its angle slot. For `rows = 1` the
//! azimuth view is bit-identical to the linear geometry, and so is everything combined from it.

use faer::c64;
use nf_channel::{Band, PlanarGeometry, Spherical, Ura};

use crate::combined::RangeColumn;
use crate::{AnalogConfig, CombineScratch, CombinedSteering, Combiner, HybridError, Partition, presets};

/// Output of [`Combiner::combine_planar_user`]: per subcarrier `q0 = Q_m b_m`,
/// `q1 = Q_m (b_m ∘ w)` (range weighting of [`RangeColumn`]), `q2 = Q_m (b_m ∘ ∂d/∂θ)` and, when
/// the elevation was asked for, `q3 = Q_m (b_m ∘ ∂d/∂φ)` (metres per radian).
#[derive(Debug, Clone, Default)]
pub struct PlanarCombinedSteering {
    azimuth: CombinedSteering,
    elevation: CombinedSteering,
    has_elevation: bool,
}

impl PlanarCombinedSteering {
    /// Number of RF chains `N_d`.
    pub fn rf_chains(&self) -> usize {
        self.azimuth.rf_chains()
    }

    /// Number of subcarriers `M`.
    pub fn subcarriers(&self) -> usize {
        self.azimuth.subcarriers()
    }

    /// `q0 = Q_m b_m`.
    pub fn phasor(&self, m: usize) -> &[c64] {
        self.azimuth.phasor(m)
    }

    /// `q1 = Q_m (b_m ∘ w)`.
    pub fn range_weighted(&self, m: usize) -> &[c64] {
        self.azimuth.range_weighted(m)
    }

    /// `q2 = Q_m (b_m ∘ ∂d_{k,n}/∂θ_k)`, metres per radian.
    pub fn azimuth_weighted(&self, m: usize) -> &[c64] {
        self.azimuth.angle_weighted(m)
    }

    /// `q3 = Q_m (b_m ∘ ∂d_{k,n}/∂φ_k)`, metres per radian; `None` if it was not computed.
    pub fn elevation_weighted(&self, m: usize) -> Option<&[c64]> {
        self.has_elevation.then(|| self.elevation.angle_weighted(m))
    }

    /// The azimuth part as a linear [`CombinedSteering`] (bit-identical to the linear kernel's
    /// output when `rows = 1`).
    pub fn azimuth_part(&self) -> &CombinedSteering {
        &self.azimuth
    }
}

impl Combiner {
    /// Fills `out` for the user of the planar geometry `geom` (see [`PlanarCombinedSteering`]);
    /// `elevation` asks for `q3` too (it needs derivative columns, `range ≠ None`). Two passes of
    /// the fused kernel; O(N M) and allocation-free once the buffers have grown.
    ///
    /// # Panics
    /// As [`Combiner::combine_user`]: if `geom` has a different number of elements than the
    /// partition, or derivative columns are asked of a geometry built by `update_distances`.
    #[track_caller]
    pub fn combine_planar_user(
        &self,
        geom: &PlanarGeometry,
        range: RangeColumn,
        elevation: bool,
        out: &mut PlanarCombinedSteering,
        scratch: &mut CombineScratch,
    ) {
        self.combine_user(geom.azimuth_view(), range, &mut out.azimuth, scratch);
        out.has_elevation = elevation && range != RangeColumn::None;
        if out.has_elevation {
            self.combine_user(geom.elevation_view(), range, &mut out.elevation, scratch);
        }
    }
}

/// Phase-shifter focus on `point` at the carrier with the 3-D distance: `t = 0`,
/// `a_n = exp(+j2πf_c d_n/c)` (docs/model.md §10). With `rows = 1` and `φ = 0` it equals
/// [`presets::ps_focus`] on the row bit for bit.
pub fn ps_focus_planar(
    ura: &Ura,
    band: &Band,
    partition: Partition,
    max_delay_s: f64,
    point: Spherical,
) -> Result<AnalogConfig, HybridError> {
    let mut geom = PlanarGeometry::default();
    geom.update_distances(ura, point);
    presets::ps_focus_from_distances(geom.dist_m(), band, partition, max_delay_s)
}

/// True-time-delay focus on `point` with the 3-D distance, in the closed form of
/// [`presets::ttd_focus`] (docs/model.md §8, §10).
pub fn ttd_focus_planar(
    ura: &Ura,
    band: &Band,
    partition: Partition,
    max_delay_s: f64,
    point: Spherical,
) -> Result<AnalogConfig, HybridError> {
    let mut geom = PlanarGeometry::default();
    geom.update_distances(ura, point);
    presets::ttd_focus_from_distances(geom.dist_m(), band, partition, max_delay_s)
}
