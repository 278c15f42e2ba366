//! The scenario configuration file (TOML) with Table I as every default (docs/model.md §9).
//!
//! Unknown keys and wrong types are parse errors that name the key; invalid values are
//! errors that name the key and the constraint.

use serde::{Deserialize, Serialize};

use hybrid_array::{Partition, Quantisation};
use nf_channel::{Band, PlanarScenario, Polar, Scenario, Snr, Spherical, Ula, Ura};

use crate::NflocError;

/// `[array]`: the uniform linear array, or with `rows ≥ 2` the uniform rectangular array in the
/// Y–Z plane (docs/model.md §1, §10).
///
/// `row_spacing_m` defaults to `spacing_m` when the key is absent (read through
/// `ArrayConfigToml`); it is always written out, so `--print-config` shows the value in force.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(from = "ArrayConfigToml")]
pub struct ArrayConfig {
    /// `N_y`, elements per row (`N` of the linear array).
    pub elements: usize,
    /// `Δ_y`, element spacing along a row, metres.
    pub spacing_m: f64,
    /// `N_z`, number of rows (default 1: the linear array; docs/model.md §10).
    pub rows: usize,
    /// `Δ_z`, row spacing, metres (default `spacing_m`).
    pub row_spacing_m: f64,
}

/// `[array]` as read: `row_spacing_m` may be absent.
#[derive(Deserialize)]
#[serde(deny_unknown_fields, default, expecting = "a table of [array] keys")]
struct ArrayConfigToml {
    elements: usize,
    spacing_m: f64,
    rows: usize,
    row_spacing_m: Option<f64>,
}

impl Default for ArrayConfigToml {
    fn default() -> Self {
        let a = ArrayConfig::default();
        Self { elements: a.elements, spacing_m: a.spacing_m, rows: a.rows, row_spacing_m: None }
    }
}

impl From<ArrayConfigToml> for ArrayConfig {
    fn from(a: ArrayConfigToml) -> Self {
        Self {
            elements: a.elements,
            spacing_m: a.spacing_m,
            rows: a.rows,
            row_spacing_m: a.row_spacing_m.unwrap_or(a.spacing_m),
        }
    }
}

/// `[band]`: the OFDM band.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default, expecting = "a table of [band] keys")]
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
#[serde(deny_unknown_fields, default, expecting = "a table of [hybrid] keys")]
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
#[serde(deny_unknown_fields, default, expecting = "a table of [signal] keys")]
pub struct SignalConfig {
    /// `L`.
    pub snapshots: usize,
    /// SNR per antenna and subcarrier, dB.
    pub snr_db: f64,
}

/// `[[users]]`: one user in polar coordinates (docs/model.md §1), with an elevation on a planar
/// array (docs/model.md §10).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, expecting = "a [[users]] table of range_m, angle_rad and elevation_rad")]
pub struct UserConfig {
    /// Range `d`, metres.
    pub range_m: f64,
    /// Angle (azimuth) `θ` from broadside towards +Y, radians.
    pub angle_rad: f64,
    /// Elevation `φ` towards +Z, radians (default 0; must be 0 when `array.rows = 1`).
    #[serde(default)]
    pub elevation_rad: f64,
}

impl UserConfig {
    /// A user in the array's plane (`φ = 0`).
    pub const fn polar(range_m: f64, angle_rad: f64) -> Self {
        Self { range_m, angle_rad, elevation_rad: 0.0 }
    }
}

/// The whole configuration; `Config::default()` is Table I.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(
    deny_unknown_fields,
    default,
    expecting = "a configuration of [array], [band], [hybrid], [signal] and [[users]] tables"
)]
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
        Self { elements: 256, spacing_m: 5e-4, rows: 1, row_spacing_m: 5e-4 }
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
                UserConfig::polar(8.0, std::f64::consts::FRAC_PI_3),
                UserConfig::polar(8.0, std::f64::consts::FRAC_PI_4),
            ],
        }
    }
}

/// A validated configuration: the physical scenario, the partition and `t_max` (the struct is
/// beamfocus's, which every design and Algorithm 2 take).
pub use beamfocus::Setup;

/// A validated planar configuration (docs/model.md §10): the scenario on the rectangular array,
/// the partition of its `N = N_y N_z` elements (over the linear index `n = q·N_y + p`) and
/// `t_max`. What `nfloc crb` computes the bounds of when `array.rows ≥ 2`.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanarSetup {
    /// Array, band, users at `(d, θ, φ)`, `L`, SNR.
    pub scenario: PlanarScenario,
    /// `N = N_d N_t N_s` over all `N_y N_z` elements.
    pub partition: Partition,
    /// `t_max`, seconds.
    pub max_delay_s: f64,
}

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

    /// Whether the configuration describes a planar array (`array.rows ≥ 2`, docs/model.md §10).
    pub fn is_planar(&self) -> bool {
        self.array.rows >= 2
    }

    /// Validates every value and builds the linear scenario (docs/model.md §1–§9). A planar
    /// configuration (`array.rows ≥ 2`) is refused with [`NflocError::PlanarUnsupported`]: the
    /// computations that take it build [`Config::planar_setup`] instead.
    pub fn setup(&self) -> Result<Setup, NflocError> {
        self.setup_for(
            "this computation (3-D so far: `nfloc crb`, `locate` and `design`, and the `planar` and `near-far` figures)",
        )
    }

    /// [`Config::setup`] with `what` (the command or computation that needs a linear array) in the
    /// message of a refused planar configuration.
    pub fn setup_for(&self, what: &'static str) -> Result<Setup, NflocError> {
        let ula = Ula::new(self.array.elements, self.array.spacing_m)?;
        self.planar_keys()?;
        if self.is_planar() {
            return Err(NflocError::PlanarUnsupported { rows: self.array.rows, what });
        }
        let band = Band::new(self.band.carrier_hz, self.band.bandwidth_hz, self.band.subcarriers)?;
        let users = self.users.iter().map(|u| Polar::new(u.range_m, u.angle_rad)).collect();
        let snr = Snr::from_db(self.signal.snr_db)?;
        let scenario = Scenario::new(ula, band, users, self.signal.snapshots, snr)?;
        let partition =
            Partition::new(self.array.elements, self.hybrid.rf_chains, self.hybrid.ttds_per_chain)?;
        self.check_max_delay()?;
        self.quantisation()?;
        Ok(Setup { scenario, partition, max_delay_s: self.hybrid.max_delay_s })
    }

    /// Validates every value and builds the scenario on the rectangular array of
    /// docs/model.md §10 (`N = elements · rows`, users at `(d, θ, φ)`); a one-row configuration
    /// gives the linear scenario in planar form (`φ = 0`).
    pub fn planar_setup(&self) -> Result<PlanarSetup, NflocError> {
        Ula::new(self.array.elements, self.array.spacing_m)?;
        let ura = self.planar_keys()?;
        let band = Band::new(self.band.carrier_hz, self.band.bandwidth_hz, self.band.subcarriers)?;
        let users =
            self.users.iter().map(|u| Spherical::new(u.range_m, u.angle_rad, u.elevation_rad)).collect();
        let snr = Snr::from_db(self.signal.snr_db)?;
        let scenario = PlanarScenario::new(ura, band, users, self.signal.snapshots, snr)?;
        let partition = Partition::new(ura.elements(), self.hybrid.rf_chains, self.hybrid.ttds_per_chain)?;
        self.check_max_delay()?;
        self.quantisation()?;
        Ok(PlanarSetup { scenario, partition, max_delay_s: self.hybrid.max_delay_s })
    }

    /// The keys of docs/model.md §10: `array.rows ≥ 1`, `array.row_spacing_m` finite and `> 0`,
    /// and every user's `elevation_rad` finite, `|φ| < π/2` and `0` when `rows = 1`; every error
    /// names its key. Returns the array.
    fn planar_keys(&self) -> Result<Ura, NflocError> {
        let a = &self.array;
        let ura = Ura::new(a.elements, a.rows, a.spacing_m, a.row_spacing_m)?;
        for (k, u) in self.users.iter().enumerate() {
            let e = u.elevation_rad;
            let problem = if !e.is_finite() {
                "must be finite".to_string()
            } else if e.abs() >= std::f64::consts::FRAC_PI_2 {
                "is out of range: need |elevation_rad| < pi/2".to_string()
            } else if e != 0.0 && a.rows == 1 {
                "needs a planar array (array.rows >= 2): with array.rows = 1 the elevation is not \
                 identifiable and must be 0"
                    .to_string()
            } else {
                continue;
            };
            return Err(NflocError::InvalidConfig(format!("users[{k}].elevation_rad = {e} rad {problem}")));
        }
        Ok(ura)
    }

    fn check_max_delay(&self) -> Result<(), NflocError> {
        if !(self.hybrid.max_delay_s.is_finite() && self.hybrid.max_delay_s >= 0.0) {
            return Err(NflocError::InvalidConfig(format!(
                "hybrid.max_delay_s must be finite and >= 0, got {}",
                self.hybrid.max_delay_s
            )));
        }
        Ok(())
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

#[cfg(test)]
mod tests {
    use super::*;

    /// The planar keys and their defaults (docs/model.md §10): absent keys give `rows = 1`,
    /// `row_spacing_m = spacing_m` and `elevation_rad = 0`; the printed configuration reads back
    /// as the same configuration.
    #[test]
    fn planar_keys_default_and_round_trip() {
        let c =
            Config::from_toml("[array]\nspacing_m = 1e-3\n[[users]]\nrange_m = 2.0\nangle_rad = 0.1\n", "t")
                .unwrap();
        assert_eq!((c.array.rows, c.array.row_spacing_m, c.users[0].elevation_rad), (1, 1e-3, 0.0));
        assert_eq!(Config::from_toml(&c.to_toml().unwrap(), "t").unwrap(), c);
        assert_eq!(Config::from_toml("", "t").unwrap(), Config::default());
        let c = Config::from_toml("[array]\nrows = 4\nrow_spacing_m = 2e-3\n", "t").unwrap();
        assert_eq!((c.array.rows, c.array.spacing_m, c.array.row_spacing_m), (4, 5e-4, 2e-3));
        assert!(c.is_planar());
        let e = Config::from_toml("[array]\nrow_spacing = 1.0\n", "t").unwrap_err();
        assert!(e.to_string().contains("row_spacing"), "{e}");
    }

    /// URA-C of docs/model.md §10 from its keys is the reference scenario; the linear setup
    /// refuses it with a usage error naming `array.rows`; one row is the linear scenario.
    #[test]
    fn planar_setup_builds_ura_c_and_setup_refuses_it() {
        use std::f64::consts::{FRAC_PI_3, FRAC_PI_4};
        let c = Config {
            array: ArrayConfig { elements: 128, spacing_m: 5e-4, rows: 8, row_spacing_m: 5e-4 },
            hybrid: HybridConfig { rf_chains: 16, ttds_per_chain: 8, ..Default::default() },
            users: vec![
                UserConfig { range_m: 4.0, angle_rad: FRAC_PI_3, elevation_rad: 0.1 },
                UserConfig { range_m: 4.0, angle_rad: FRAC_PI_4, elevation_rad: -0.1 },
            ],
            ..Default::default()
        };
        let p = c.planar_setup().unwrap();
        assert_eq!(p.scenario, PlanarScenario::ura_c());
        assert_eq!(p.partition, Partition::new(1024, 16, 8).unwrap());
        let e = c.setup().unwrap_err();
        assert!(e.is_usage() && e.to_string().starts_with("array.rows = 8: "), "{e}");
        let d = Config::default();
        assert_eq!(d.planar_setup().unwrap().scenario.linear().unwrap(), d.setup().unwrap().scenario);
    }

    /// Every bad planar value is a usage error naming its key.
    #[test]
    fn bad_planar_values_name_their_key() {
        type Edit = fn(&mut Config);
        let cases: [(&str, Edit); 7] = [
            ("array.rows", |c| c.array.rows = 0),
            ("array.row_spacing_m", |c| c.array.row_spacing_m = 0.0),
            ("array.row_spacing_m", |c| c.array.row_spacing_m = f64::NAN),
            ("users[1].elevation_rad", |c| c.users[1].elevation_rad = 0.2),
            ("users[0].elevation_rad", |c| {
                c.array.rows = 2;
                c.users[0].elevation_rad = std::f64::consts::FRAC_PI_2;
            }),
            ("users[0].elevation_rad", |c| {
                c.array.rows = 2;
                c.users[0].elevation_rad = f64::INFINITY;
            }),
            ("array.spacing_m", |c| c.array.spacing_m = -1.0),
        ];
        for (key, f) in cases {
            let mut c = Config::default();
            f(&mut c);
            for e in [c.setup().unwrap_err(), c.planar_setup().unwrap_err()] {
                assert!(e.is_usage() && e.to_string().contains(key), "{key}: {e}");
            }
        }
    }
}
