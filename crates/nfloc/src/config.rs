//! The scenario configuration file (TOML) with Table I as every default (docs/model.md §9).
//!
//! Unknown keys and wrong types are parse errors that name the key; invalid values are
//! errors that name the key and the constraint.

use serde::{Deserialize, Serialize};

use hybrid_array::{Partition, Quantisation};
use nf_channel::{Band, Polar, Scenario, Snr, Ula};

use crate::NflocError;

/// `[array]`: the uniform linear array.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ArrayConfig {
    /// `N`, number of elements.
    pub elements: usize,
    /// `Δ`, element spacing, metres.
    pub spacing_m: f64,
}

/// `[band]`: the OFDM band.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BandConfig {
    /// `f_c`, Hz.
    pub carrier_hz: f64,
    /// `B`, Hz.
    pub bandwidth_hz: f64,
    /// `M`.
    pub subcarriers: usize,
}

/// `[hybrid]`: the TTD + PS partition.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HybridConfig {
    /// `N_d`.
    pub rf_chains: usize,
    /// `N_t`.
    pub ttds_per_chain: usize,
    /// `t_max`, seconds.
    pub max_delay_s: f64,
    /// Phase-shifter resolution `b` in bits, `0..=16` (`0`: continuous; docs/model.md §12).
    pub phase_bits: i64,
    /// TTD resolution `Δt`, seconds, in `[0, max_delay_s]` (`0`: continuous; docs/model.md §12).
    pub ttd_step_s: f64,
}

/// `[signal]`: snapshots and SNR.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SignalConfig {
    /// `L`.
    pub snapshots: usize,
    /// SNR per antenna and subcarrier, dB.
    pub snr_db: f64,
}

/// `[[users]]`: one user in polar coordinates (docs/model.md §1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UserConfig {
    /// Range `d`, metres.
    pub range_m: f64,
    /// Angle `θ` from broadside, radians.
    pub angle_rad: f64,
}

/// The whole configuration; `Config::default()` is Table I.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Config {
    /// `[array]`.
    pub array: ArrayConfig,
    /// `[band]`.
    pub band: BandConfig,
    /// `[hybrid]`.
    pub hybrid: HybridConfig,
    /// `[signal]`.
    pub signal: SignalConfig,
    /// `[[users]]`.
    pub users: Vec<UserConfig>,
}

impl Default for ArrayConfig {
    fn default() -> Self {
        Self { elements: 256, spacing_m: 5e-4 }
    }
}
impl Default for BandConfig {
    fn default() -> Self {
        Self { carrier_hz: 300e9, bandwidth_hz: 30e9, subcarriers: 12 }
    }
}
impl Default for HybridConfig {
    fn default() -> Self {
        Self { rf_chains: 8, ttds_per_chain: 16, max_delay_s: 5e-9, phase_bits: 0, ttd_step_s: 0.0 }
    }
}
impl Default for SignalConfig {
    fn default() -> Self {
        Self { snapshots: 256, snr_db: -10.0 }
    }
}
impl Default for Config {
    fn default() -> Self {
        Self {
            array: ArrayConfig::default(),
            band: BandConfig::default(),
            hybrid: HybridConfig::default(),
            signal: SignalConfig::default(),
            users: vec![
                UserConfig { range_m: 8.0, angle_rad: std::f64::consts::FRAC_PI_3 },
                UserConfig { range_m: 8.0, angle_rad: std::f64::consts::FRAC_PI_4 },
            ],
        }
    }
}

/// A validated configuration: the physical scenario, the partition and `t_max` (the struct is
/// beamfocus's, which every design and Algorithm 2 take).
pub use beamfocus::Setup;

impl Config {
    /// Parses TOML text (`path` is only used in messages).
    pub fn from_toml(text: &str, path: &str) -> Result<Self, NflocError> {
        toml::from_str(text)
            .map_err(|e| NflocError::ParseConfig { path: path.to_string(), message: e.to_string() })
    }

    /// Reads and parses a TOML file.
    pub fn from_file(path: &std::path::Path) -> Result<Self, NflocError> {
        let p = path.display().to_string();
        let text = std::fs::read_to_string(path)
            .map_err(|source| NflocError::ReadConfig { path: p.clone(), source })?;
        Self::from_toml(&text, &p)
    }

    /// The full configuration as TOML.
    pub fn to_toml(&self) -> Result<String, NflocError> {
        toml::to_string_pretty(self).map_err(|e| NflocError::Output(e.to_string()))
    }

    /// Validates every value and builds the scenario.
    pub fn setup(&self) -> Result<Setup, NflocError> {
        let ula = Ula::new(self.array.elements, self.array.spacing_m)?;
        let band = Band::new(self.band.carrier_hz, self.band.bandwidth_hz, self.band.subcarriers)?;
        let users = self.users.iter().map(|u| Polar::new(u.range_m, u.angle_rad)).collect();
        let snr = Snr::from_db(self.signal.snr_db)?;
        let scenario = Scenario::new(ula, band, users, self.signal.snapshots, snr)?;
        let partition =
            Partition::new(self.array.elements, self.hybrid.rf_chains, self.hybrid.ttds_per_chain)?;
        if !(self.hybrid.max_delay_s.is_finite() && self.hybrid.max_delay_s >= 0.0) {
            return Err(NflocError::InvalidConfig(format!(
                "hybrid.max_delay_s must be finite and >= 0, got {}",
                self.hybrid.max_delay_s
            )));
        }
        self.quantisation()?;
        Ok(Setup { scenario, partition, max_delay_s: self.hybrid.max_delay_s })
    }

    /// The validated quantisation of `[hybrid]` (docs/model.md §12): `phase_bits` in `0..=16`,
    /// `ttd_step_s` finite, `>= 0` and at most `max_delay_s`; usage errors name the key.
    pub fn quantisation(&self) -> Result<Quantisation, NflocError> {
        let h = &self.hybrid;
        let bits = u32::try_from(h.phase_bits)
            .map_err(|_| hybrid_array::HybridError::InvalidPhaseBits { value: h.phase_bits })?;
        let q = Quantisation::new(bits, h.ttd_step_s).map_err(|e| match e {
            hybrid_array::HybridError::InvalidPhaseBits { .. } => {
                hybrid_array::HybridError::InvalidPhaseBits { value: h.phase_bits }
            }
            e => e,
        })?;
        if h.max_delay_s.is_finite() {
            q.validate_for(h.max_delay_s)?;
        }
        Ok(q)
    }
}
