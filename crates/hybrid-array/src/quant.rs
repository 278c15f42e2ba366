//! Quantised hardware (docs/model.md §12): `b`-bit phase shifters and true-time delayers with a
//! delay step, the grids they allow, rounding onto the grids and the check that an analog setting
//! lies on them.
//!
//! - Phases: `φ_n ∈ {2πk/2^b : k = 0..2^b−1}`; `b = 0` is continuous.
//! - Delays: `t_{i,l} ∈ {0, Δt, 2Δt, …} ∩ [0, t_max]`; `Δt = 0` is continuous.
//!
//! A value is on the grid when it is within [`GRID_TOLERANCE`] (relative) of a grid point: a phase
//! `φ` when `|φ − 2πk/2^b| ≤ 10⁻¹²·max(|φ|, 2π)` for some integer `k` (any multiple of `2π` is
//! the same phase), a delay `t` when `|t − jΔt| ≤ 10⁻¹²·max(t, Δt)` for some integer
//! `0 ≤ j ≤ ⌊t_max/Δt⌋` (docs/decisions.md, "Quantisation grids").

use std::f64::consts::TAU;

use crate::{AnalogConfig, HybridError, Partition};

/// The largest number of phase bits (`2^16` levels; beyond that a phase shifter is continuous for
/// every purpose of this model).
pub const MAX_PHASE_BITS: u32 = 16;

/// Relative distance within which a value counts as on the grid (docs/model.md §12).
pub const GRID_TOLERANCE: f64 = 1e-12;

/// The most delay steps `t_max/Δt` a grid may have: `2^53`, so that every index `j ≤ t_max/Δt`
/// and every product `jΔt/Δt` is an exact integer in `f64`.
pub const MAX_DELAY_LEVELS: f64 = 9_007_199_254_740_992.0;

/// A quantisation of the analog hardware: phase bits `b ∈ 0..=16` (`0`: continuous) and the
/// delay step `Δt ≥ 0` in seconds (`0`: continuous), docs/model.md §12.
///
/// ```
/// use hybrid_array::{AnalogConfig, Partition, Quantisation};
/// let q = Quantisation::new(2, 1e-12).unwrap();
/// assert_eq!(q.phase_levels(), Some(4));
/// assert!((q.round_phase(1.0) - std::f64::consts::FRAC_PI_2).abs() < 1e-15);
/// assert_eq!(q.round_delay(2.6e-12, 5e-9), 3e-12);
/// let p = Partition::new(16, 2, 4).unwrap();
/// let a = AnalogConfig::new(p, vec![1.0; 16], vec![2.6e-12; 8], 5e-9).unwrap();
/// assert!(q.check(&a).is_err());
/// assert!(q.check(&q.round(&a).unwrap()).is_ok());
/// assert!(Quantisation::new(17, 0.0).is_err());
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Quantisation {
    phase_bits: u32,
    ttd_step_s: f64,
}

impl Quantisation {
    /// Continuous phases and delays (`b = 0`, `Δt = 0`).
    pub const CONTINUOUS: Quantisation = Quantisation { phase_bits: 0, ttd_step_s: 0.0 };

    /// A quantisation with `phase_bits ≤ 16` and a finite `ttd_step_s ≥ 0`.
    pub fn new(phase_bits: u32, ttd_step_s: f64) -> Result<Self, HybridError> {
        if phase_bits > MAX_PHASE_BITS {
            return Err(HybridError::InvalidPhaseBits { value: i64::from(phase_bits) });
        }
        if !(ttd_step_s.is_finite() && ttd_step_s >= 0.0) {
            return Err(HybridError::InvalidTtdStep { value: ttd_step_s });
        }
        Ok(Self { phase_bits, ttd_step_s })
    }

    /// Checks that the delay step fits the delay limit: `Δt ≤ t_max` (a step beyond `t_max`
    /// would leave `0` as the only delay, which is what `t_max = 0` says), and
    /// `t_max/Δt ≤` [`MAX_DELAY_LEVELS`] (beyond, the indices `jΔt` are not exact integers in
    /// `f64`, and beyond `2^64` they saturate: every rounded delay would collapse).
    pub fn validate_for(&self, max_delay_s: f64) -> Result<(), HybridError> {
        if self.ttd_step_s > max_delay_s {
            return Err(HybridError::TtdStepAboveMaxDelay { step_s: self.ttd_step_s, max_delay_s });
        }
        let levels = max_delay_s / self.ttd_step_s;
        if self.ttd_step_s > 0.0 && !(levels <= MAX_DELAY_LEVELS) {
            return Err(HybridError::TtdStepTooFine { step_s: self.ttd_step_s, max_delay_s, levels });
        }
        Ok(())
    }

    /// Phase bits `b` (`0`: continuous).
    pub fn phase_bits(&self) -> u32 {
        self.phase_bits
    }

    /// Delay step `Δt`, seconds (`0`: continuous).
    pub fn ttd_step_s(&self) -> f64 {
        self.ttd_step_s
    }

    /// Whether both phases and delays are continuous (then every operation here is the identity).
    pub fn is_continuous(&self) -> bool {
        self.phase_bits == 0 && self.ttd_step_s == 0.0
    }

    /// `2^b`, or `None` for continuous phases.
    pub fn phase_levels(&self) -> Option<usize> {
        (self.phase_bits > 0).then(|| 1usize << self.phase_bits)
    }

    /// `Δt`, or `None` for continuous delays.
    pub fn delay_step(&self) -> Option<f64> {
        (self.ttd_step_s > 0.0).then_some(self.ttd_step_s)
    }

    /// The phase of level `k`, `2πk/2^b` (radians, in `[0, 2π)` for `k < 2^b`); `0` for
    /// continuous phases.
    pub fn phase_of_level(&self, k: usize) -> f64 {
        match self.phase_levels() {
            Some(levels) => TAU * (k % levels) as f64 / levels as f64,
            None => 0.0,
        }
    }

    /// The level `k ∈ 0..2^b` nearest to `phi` (ties to the larger `k`), or `None` for continuous
    /// phases or a non-finite `phi`.
    pub fn phase_level(&self, phi: f64) -> Option<usize> {
        let levels = self.phase_levels()?;
        if !phi.is_finite() {
            return None;
        }
        let x = (phi.rem_euclid(TAU) / TAU * levels as f64).round() as usize;
        Some(x % levels)
    }

    /// `phi` rounded to the nearest grid phase in `[0, 2π)`; `phi` itself for continuous phases.
    pub fn round_phase(&self, phi: f64) -> f64 {
        match self.phase_level(phi) {
            Some(k) => self.phase_of_level(k),
            None => phi,
        }
    }

    /// The largest delay index `⌊t_max/Δt⌋` (within [`GRID_TOLERANCE`]), or `None` for continuous
    /// delays.
    pub fn max_delay_index(&self, max_delay_s: f64) -> Option<u64> {
        let step = self.delay_step()?;
        let j = (max_delay_s / step * (1.0 + GRID_TOLERANCE)).floor();
        Some(if j.is_finite() && j >= 0.0 { j as u64 } else { 0 })
    }

    /// The delay of index `j`, `min(jΔt, t_max)` (the minimum only removes the rounding of a
    /// product within [`GRID_TOLERANCE`] of `t_max`); `0` for continuous delays.
    pub fn delay_of_index(&self, j: u64, max_delay_s: f64) -> f64 {
        match self.delay_step() {
            Some(step) => (j as f64 * step).min(max_delay_s),
            None => 0.0,
        }
    }

    /// The index of the grid delay in `[0, t_max]` nearest to `t`, or `None` for continuous delays.
    pub fn delay_index(&self, t: f64, max_delay_s: f64) -> Option<u64> {
        let step = self.delay_step()?;
        let top = self.max_delay_index(max_delay_s)?;
        let j = (t / step).round();
        Some(if j.is_finite() && j > 0.0 { (j as u64).min(top) } else { 0 })
    }

    /// `t` rounded to the nearest grid delay in `[0, t_max]`; `t` itself for continuous delays.
    pub fn round_delay(&self, t: f64, max_delay_s: f64) -> f64 {
        match self.delay_index(t, max_delay_s) {
            Some(j) => self.delay_of_index(j, max_delay_s),
            None => t,
        }
    }

    /// "Round to the grid": every phase and every delay to its nearest grid value (the baseline of
    /// docs/model.md §12). A clone for a continuous quantisation.
    pub fn round(&self, a: &AnalogConfig) -> Result<AnalogConfig, HybridError> {
        if self.is_continuous() {
            return Ok(a.clone());
        }
        let t_max = a.max_delay_s();
        let phases = a.phases_rad().iter().map(|&p| self.round_phase(p)).collect();
        let delays = a.delays_s().iter().map(|&t| self.round_delay(t, t_max)).collect();
        AnalogConfig::new(a.partition(), phases, delays, t_max)
    }

    /// A configuration on the grid by construction from level indices: `phase_levels[n] = k_n`
    /// (`φ_n = 2πk_n/2^b`) and `delay_indices[g] = j_g` (`t_g = j_g Δt`). Needs quantised phases
    /// and delays; indices beyond the grid are errors.
    pub fn on_grid(
        &self,
        partition: Partition,
        phase_levels: &[usize],
        delay_indices: &[u64],
        max_delay_s: f64,
    ) -> Result<AnalogConfig, HybridError> {
        let (Some(levels), Some(top)) = (self.phase_levels(), self.max_delay_index(max_delay_s)) else {
            return Err(HybridError::NotQuantised);
        };
        if let Some((n, &k)) = phase_levels.iter().enumerate().find(|(_, k)| **k >= levels) {
            return Err(HybridError::IndexBeyondGrid {
                what: "phase level of element",
                index: n,
                value: k as u64,
                max: levels as u64 - 1,
            });
        }
        if let Some((g, &j)) = delay_indices.iter().enumerate().find(|(_, j)| **j > top) {
            return Err(HybridError::IndexBeyondGrid {
                what: "delay index of TTD",
                index: g,
                value: j,
                max: top,
            });
        }
        let phases = phase_levels.iter().map(|&k| self.phase_of_level(k)).collect();
        let delays = delay_indices.iter().map(|&j| self.delay_of_index(j, max_delay_s)).collect();
        AnalogConfig::new(partition, phases, delays, max_delay_s)
    }

    /// Whether `phi` lies on the phase grid (always for continuous phases).
    pub fn phase_on_grid(&self, phi: f64) -> bool {
        let Some(levels) = self.phase_levels() else { return phi.is_finite() };
        if !phi.is_finite() {
            return false;
        }
        let step = TAU / levels as f64;
        let k = (phi / step).round();
        (phi - k * step).abs() <= GRID_TOLERANCE * phi.abs().max(TAU)
    }

    /// Whether `t` lies on the delay grid within `[0, t_max]` (always, for a finite `t`, with
    /// continuous delays).
    pub fn delay_on_grid(&self, t: f64, max_delay_s: f64) -> bool {
        let Some(step) = self.delay_step() else { return t.is_finite() };
        if !(t.is_finite() && t >= 0.0) {
            return false;
        }
        let j = (t / step).round();
        let top = self.max_delay_index(max_delay_s).unwrap_or(0) as f64;
        j <= top && (t - j * step).abs() <= GRID_TOLERANCE * t.max(step)
    }

    /// Checks that every phase and delay of `a` lies on the grid; the error names the first
    /// off-grid entry (phases first, by element; then delays, chain-major).
    pub fn check(&self, a: &AnalogConfig) -> Result<(), HybridError> {
        let p = a.partition();
        if let Some((n, &phi)) = a.phases_rad().iter().enumerate().find(|(_, v)| !self.phase_on_grid(**v)) {
            return Err(HybridError::PhaseOffGrid {
                element: n,
                chain: p.chain_of(n),
                phase_rad: phi,
                bits: self.phase_bits,
            });
        }
        let t_max = a.max_delay_s();
        if let Some((g, &t)) = a.delays_s().iter().enumerate().find(|(_, t)| !self.delay_on_grid(**t, t_max))
        {
            return Err(HybridError::DelayOffGrid {
                chain: g / p.ttds_per_chain(),
                ttd: g % p.ttds_per_chain(),
                delay_s: t,
                step_s: self.ttd_step_s,
            });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rounding_lands_on_the_nearest_level_and_on_the_grid() {
        for bits in 1..=MAX_PHASE_BITS {
            let q = Quantisation::new(bits, 0.0).unwrap();
            let levels = 1usize << bits;
            let step = TAU / levels as f64;
            for j in -50..50 {
                let phi = j as f64 * 0.377 + 1e-3;
                let r = q.round_phase(phi);
                assert!((0.0..TAU).contains(&r));
                // The rounded phase is within half a step of phi (mod 2π) and no other level is closer.
                let d = (phi - r).rem_euclid(TAU);
                let d = d.min(TAU - d);
                assert!(d <= 0.5 * step * (1.0 + 1e-12), "bits {bits} phi {phi}: {d}");
                assert!(q.phase_on_grid(r));
            }
            // Half a step off the grid is off the grid; 1e-13 relative is on it.
            assert!(!q.phase_on_grid(0.5 * step));
            assert!(q.phase_on_grid(3.0 * step * (1.0 + 1e-13)));
            assert!(q.phase_on_grid(3.0 * step + 4.0 * TAU));
        }
    }

    #[test]
    fn delays_round_within_the_limit() {
        let q = Quantisation::new(0, 1e-12).unwrap();
        assert_eq!(q.max_delay_index(5e-9), Some(5000));
        assert_eq!(q.round_delay(7e-9, 5e-9), 5e-9);
        assert_eq!(q.round_delay(-1.0, 5e-9), 0.0);
        assert_eq!(q.round_delay(1.49e-12, 5e-9), 1e-12);
        let q = Quantisation::new(0, 3e-12).unwrap();
        // 5 ns is not a multiple of 3 ps: the largest level is 1666 · 3 ps = 4.998 ns.
        assert_eq!(q.max_delay_index(5e-9), Some(1666));
        assert!((q.round_delay(5e-9, 5e-9) - 4.998e-9).abs() < 1e-21);
        assert!(!q.delay_on_grid(5e-9, 5e-9));
        assert!(q.delay_on_grid(4.998e-9, 5e-9));
        assert!(!q.delay_on_grid(1.5e-12, 5e-9));
        assert!(!q.delay_on_grid(f64::NAN, 5e-9));
    }

    #[test]
    fn check_names_the_first_off_grid_entry() {
        let p = Partition::new(16, 2, 4).unwrap();
        let q = Quantisation::new(3, 10e-12).unwrap();
        let mut phases: Vec<f64> = (0..16).map(|k| q.phase_of_level(k)).collect();
        let mut delays: Vec<f64> = (0..8).map(|j| j as f64 * 10e-12).collect();
        let a = AnalogConfig::new(p, phases.clone(), delays.clone(), 5e-9).unwrap();
        assert_eq!(q.check(&a), Ok(()));
        phases[11] += 0.1;
        delays[5] += 1e-12;
        let a = AnalogConfig::new(p, phases.clone(), delays.clone(), 5e-9).unwrap();
        match q.check(&a) {
            Err(HybridError::PhaseOffGrid { element: 11, chain: 1, .. }) => {}
            other => panic!("expected the phase of element 11, got {other:?}"),
        }
        phases[11] -= 0.1;
        let a = AnalogConfig::new(p, phases, delays, 5e-9).unwrap();
        match q.check(&a) {
            Err(e @ HybridError::DelayOffGrid { chain: 1, ttd: 1, .. }) => {
                assert!(e.to_string().contains("chain 1, TTD 1"), "{e}");
                assert!(e.is_input_error());
            }
            other => panic!("expected the delay of chain 1, TTD 1, got {other:?}"),
        }
    }

    #[test]
    fn on_grid_builds_exact_levels_and_refuses_indices_beyond() {
        let p = Partition::new(16, 2, 4).unwrap();
        let q = Quantisation::new(2, 1e-9).unwrap();
        let a = q.on_grid(p, &[3; 16], &[5; 8], 5e-9).unwrap();
        assert!(a.phases_rad().iter().all(|&x| x == 1.5 * std::f64::consts::PI));
        assert!(a.delays_s().iter().all(|&t| t == 5e-9));
        assert_eq!(q.check(&a), Ok(()));
        assert!(q.on_grid(p, &[4; 16], &[0; 8], 5e-9).is_err());
        assert!(q.on_grid(p, &[0; 16], &[6; 8], 5e-9).is_err());
        assert!(Quantisation::new(2, 0.0).unwrap().on_grid(p, &[0; 16], &[0; 8], 5e-9).is_err());
    }

    #[test]
    fn continuous_is_the_identity_and_bad_specs_are_errors() {
        let p = Partition::new(16, 2, 4).unwrap();
        let a = AnalogConfig::new(p, vec![0.123; 16], vec![1.234e-12; 8], 5e-9).unwrap();
        let q = Quantisation::CONTINUOUS;
        assert_eq!(q.round(&a).unwrap(), a);
        assert_eq!(q.check(&a), Ok(()));
        assert!(matches!(Quantisation::new(17, 0.0), Err(HybridError::InvalidPhaseBits { value: 17 })));
        assert!(Quantisation::new(0, -1e-12).is_err());
        assert!(Quantisation::new(0, f64::NAN).is_err());
        assert!(Quantisation::new(0, f64::INFINITY).is_err());
        assert!(Quantisation::new(0, 6e-9).unwrap().validate_for(5e-9).is_err());
        assert!(Quantisation::new(0, 5e-9).unwrap().validate_for(5e-9).is_ok());
        // At most 2^53 delay steps: exactly 2^53 passes, the next power of two and the step of
        // 1e-100 s (whose indices saturated at 2^64, collapsing every rounded delay) do not.
        let t = 5e-9;
        assert!(Quantisation::new(0, t / MAX_DELAY_LEVELS).unwrap().validate_for(t).is_ok());
        for step in [t / (2.0 * MAX_DELAY_LEVELS), 1e-100] {
            match Quantisation::new(0, step).unwrap().validate_for(t) {
                Err(HybridError::TtdStepTooFine { levels, .. }) => assert!(levels > MAX_DELAY_LEVELS),
                other => panic!("step {step:e}: {other:?}"),
            }
        }
        // Continuous delays (step 0) have no grid to overflow.
        assert!(Quantisation::new(0, 0.0).unwrap().validate_for(t).is_ok());
    }
}
