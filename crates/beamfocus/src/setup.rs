//! What a design is made for: the scenario, the hybrid partition and the delay limit.

use hybrid_array::Partition;
use nf_channel::signal::noise_variances;
use nf_channel::{Polar, Scenario};

use crate::{DesignContext, DesignError};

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

    /// Checks a design's delay limit: `t_design` in `[0, t_max]`.
    pub fn check_design_delay(&self, t_design: f64) -> Result<(), DesignError> {
        if !(t_design.is_finite() && (0.0..=self.max_delay_s).contains(&t_design)) {
            return Err(DesignError::InvalidParameter {
                name: "design t_max",
                value: t_design,
                constraint: "must be in [0, t_max of the scenario]",
            });
        }
        Ok(())
    }

    /// The design context at the assumed positions `at` with delay limit `t_design` (checked by
    /// [`Setup::check_design_delay`]); the noise variances are those of the scenario's SNR at
    /// `at` (docs/model.md §5, §8).
    pub fn design_context(&self, t_design: f64, at: &[Polar]) -> Result<DesignContext, DesignError> {
        self.check_design_delay(t_design)?;
        let sc = &self.scenario;
        let (ula, band) = (sc.ula(), sc.band());
        let nv = noise_variances(&band.frequencies_hz(), at, sc.snr());
        DesignContext::new(ula, band, self.partition, t_design, at, &nv, sc.snapshots())
    }
}
