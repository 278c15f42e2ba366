//! What a design is made for: the scenario, the hybrid partition and the delay limit.

use hybrid_array::Partition;
use nf_channel::Scenario;

use crate::DesignError;

/// The physical scenario (array, band, users, snapshots, SNR; docs/model.md §1–§3), the hybrid
/// partition `N = N_d N_t N_s` and the delay limit `t_max` (docs/model.md §4), as one value: what
/// the schemes, the positioned designs and Algorithm 2 are run for.
///
/// [`Setup::new`] checks that the partition fits the array and that `t_max` is finite and
/// non-negative; the fields are public so that an experiment can vary one of them.
#[derive(Debug, Clone, PartialEq)]
pub struct Setup {
    /// Array, band, users, snapshots, SNR.
    pub scenario: Scenario,
    /// The hybrid partition.
    pub partition: Partition,
    /// `t_max`, seconds.
    pub max_delay_s: f64,
}

impl Setup {
    /// A setup; errors if the partition has not the array's `N` elements or `t_max` is negative
    /// or not finite.
    pub fn new(scenario: Scenario, partition: Partition, max_delay_s: f64) -> Result<Self, DesignError> {
        if partition.elements() != scenario.ula().elements() {
            return Err(DesignError::Mismatch {
                what: "partition elements vs array elements",
                expected: scenario.ula().elements(),
                got: partition.elements(),
            });
        }
        if !(max_delay_s.is_finite() && max_delay_s >= 0.0) {
            return Err(DesignError::InvalidParameter {
                name: "t_max",
                value: max_delay_s,
                constraint: "must be finite and >= 0 s",
            });
        }
        Ok(Self { scenario, partition, max_delay_s })
    }
}
