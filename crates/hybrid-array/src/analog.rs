//! Analog settings: unit-modulus phase shifters and bounded true-time delays (docs/model.md §4).

use faer::c64;
use rand::{Rng, RngExt};

use crate::{HybridError, Partition};

/// Phase shifters `a_n = exp(j φ_n)` and delays `t_{i,l} ∈ [0, t_max]` for a partition.
///
/// It cannot hold an invalid value: phases are finite (so `|a_n| = 1` by construction), delays are
/// finite and within `[0, t_max]`, lengths match the partition.
///
/// ```
/// use hybrid_array::{AnalogConfig, Partition};
/// let p = Partition::new(256, 8, 16).unwrap();
/// let a = AnalogConfig::unit(p, 5e-9).unwrap();
/// assert!(a.phase_shifters().iter().all(|z| (z.norm() - 1.0).abs() < 1e-15));
/// assert!(AnalogConfig::new(p, vec![0.0; 256], vec![6e-9; 128], 5e-9).is_err());
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct AnalogConfig {
    partition: Partition,
    phases_rad: Vec<f64>,
    delays_s: Vec<f64>,
    max_delay_s: f64,
    ps: Vec<c64>,
}

impl AnalogConfig {
    /// A validated configuration: `phases_rad` has `N` finite values; `delays_s` has `N_d N_t`
    /// values, chain-major (`delays_s[i·N_t + l] = t_{i,l}`), each finite and in `[0, max_delay_s]`.
    pub fn new(
        partition: Partition,
        phases_rad: Vec<f64>,
        delays_s: Vec<f64>,
        max_delay_s: f64,
    ) -> Result<Self, HybridError> {
        if !(max_delay_s.is_finite() && max_delay_s >= 0.0) {
            return Err(HybridError::InvalidMaxDelay { value: max_delay_s });
        }
        if phases_rad.len() != partition.elements() {
            return Err(HybridError::LengthMismatch {
                what: "phases_rad",
                expected: partition.elements(),
                got: phases_rad.len(),
            });
        }
        if delays_s.len() != partition.ttds() {
            return Err(HybridError::LengthMismatch {
                what: "delays_s",
                expected: partition.ttds(),
                got: delays_s.len(),
            });
        }
        if let Some((element, &value)) = phases_rad.iter().enumerate().find(|(_, p)| !p.is_finite()) {
            return Err(HybridError::NonFinitePhase { element, value });
        }
        for (g, &t) in delays_s.iter().enumerate() {
            if !(t.is_finite() && (0.0..=max_delay_s).contains(&t)) {
                return Err(HybridError::DelayOutOfRange {
                    chain: g / partition.ttds_per_chain(),
                    ttd: g % partition.ttds_per_chain(),
                    delay_s: t,
                    max_delay_s,
                });
            }
        }
        let ps = phases_rad.iter().map(|&p| c64::from_polar(1.0, p)).collect();
        Ok(Self { partition, phases_rad, delays_s, max_delay_s, ps })
    }

    /// All `a_n = 1`, all `t = 0`.
    pub fn unit(partition: Partition, max_delay_s: f64) -> Result<Self, HybridError> {
        Self::new(partition, vec![0.0; partition.elements()], vec![0.0; partition.ttds()], max_delay_s)
    }

    /// I.i.d. uniform phases in `[0, 2π)` then i.i.d. uniform delays in `[0, t_max]`.
    pub fn random<R: Rng + ?Sized>(
        partition: Partition,
        max_delay_s: f64,
        rng: &mut R,
    ) -> Result<Self, HybridError> {
        let phases =
            (0..partition.elements()).map(|_| rng.random_range(0.0..std::f64::consts::TAU)).collect();
        let delays = (0..partition.ttds())
            .map(|_| if max_delay_s > 0.0 { rng.random_range(0.0..=max_delay_s) } else { 0.0 })
            .collect();
        Self::new(partition, phases, delays, max_delay_s)
    }

    /// The fully digital array: `N_d = N`, `Q_m = I` (docs/model.md §4).
    pub fn fully_digital(elements: usize) -> Result<Self, HybridError> {
        Self::unit(Partition::fully_digital(elements)?, 0.0)
    }

    /// The partition.
    pub fn partition(&self) -> Partition {
        self.partition
    }

    /// Phases `φ_n`, radians.
    pub fn phases_rad(&self) -> &[f64] {
        &self.phases_rad
    }

    /// Delays, chain-major: `delays_s()[i·N_t + l] = t_{i,l}`, seconds.
    pub fn delays_s(&self) -> &[f64] {
        &self.delays_s
    }

    /// `t_{i,l}`, seconds.
    pub fn delay_s(&self, chain: usize, ttd: usize) -> f64 {
        self.delays_s[chain * self.partition.ttds_per_chain() + ttd]
    }

    /// `t_max`, seconds.
    pub fn max_delay_s(&self) -> f64 {
        self.max_delay_s
    }

    /// Phase shifters `a_n = exp(j φ_n)`, unit modulus.
    pub fn phase_shifters(&self) -> &[c64] {
        &self.ps
    }

    /// The same delays with new phases (validated).
    pub fn with_phases(&self, phases_rad: Vec<f64>) -> Result<Self, HybridError> {
        Self::new(self.partition, phases_rad, self.delays_s.clone(), self.max_delay_s)
    }

    /// The same phases with new delays (validated).
    pub fn with_delays(&self, delays_s: Vec<f64>) -> Result<Self, HybridError> {
        Self::new(self.partition, self.phases_rad.clone(), delays_s, self.max_delay_s)
    }
}
