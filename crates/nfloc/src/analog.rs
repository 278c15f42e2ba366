//! Analog settings for the CLI: named presets and the analog JSON file.

use serde::{Deserialize, Serialize};

use hybrid_array::{AnalogConfig, Partition, Quantisation, planar, presets};
use nf_channel::trial_rng;

use crate::{NflocError, PlanarSetup, Setup};

/// The random stream reserved for drawing a `random` analog preset from a seed, so that it never
/// coincides with a Monte Carlo trial's stream (trials use streams `0, 1, 2, …`); the same stream
/// as the `random` scheme of beamfocus.
pub const ANALOG_STREAM: u64 = beamfocus::RANDOM_ANALOG_STREAM;

/// Named analog presets (`--analog`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AnalogPreset {
    /// `a = 1`, `t = 0`.
    Unit,
    /// Uniform random phases and delays from `--seed`.
    Random,
    /// `Q_m = I` (`N_d = N`).
    FullyDigital,
    /// `t = 0`, `a_n = exp(+j2π f_c d_{k,n}/c)` on the focus user.
    PsFocus,
    /// True-time-delay focus on the focus user (hybrid_array::presets::ttd_focus).
    TtdFocus,
}

impl AnalogPreset {
    /// Every preset, in the order they are listed.
    pub const ALL: [AnalogPreset; 5] = [
        AnalogPreset::Unit,
        AnalogPreset::Random,
        AnalogPreset::FullyDigital,
        AnalogPreset::PsFocus,
        AnalogPreset::TtdFocus,
    ];

    /// The CLI name (`--analog`).
    pub fn name(self) -> &'static str {
        match self {
            AnalogPreset::Unit => "unit",
            AnalogPreset::Random => "random",
            AnalogPreset::FullyDigital => "fully-digital",
            AnalogPreset::PsFocus => "ps-focus",
            AnalogPreset::TtdFocus => "ttd-focus",
        }
    }

    /// The preset of a CLI name, or a usage error naming `--analog` with the list of names.
    pub fn from_name(s: &str) -> Result<Self, NflocError> {
        s.parse().map_err(|e: nf_channel::names::UnknownName| NflocError::InvalidArgument {
            name: "--analog",
            message: format!("unknown preset {:?}; expected {}", e.given, e.expected_text()),
        })
    }
}

nf_channel::impl_named!(AnalogPreset);

/// Builds a preset for a validated setup; `focus_user` is 0-based.
pub fn preset(
    setup: &Setup,
    which: AnalogPreset,
    focus_user: usize,
    seed: u64,
) -> Result<AnalogConfig, NflocError> {
    let sc = &setup.scenario;
    let focus = || focus_of(sc.users(), focus_user);
    let (p, t) = (setup.partition, setup.max_delay_s);
    Ok(match which {
        AnalogPreset::Unit => AnalogConfig::unit(p, t)?,
        AnalogPreset::Random => AnalogConfig::random(p, t, &mut trial_rng(seed, ANALOG_STREAM))?,
        AnalogPreset::FullyDigital => AnalogConfig::fully_digital(sc.ula().elements())?,
        AnalogPreset::PsFocus => presets::ps_focus(sc.ula(), sc.band(), p, t, focus()?)?,
        AnalogPreset::TtdFocus => presets::ttd_focus(sc.ula(), sc.band(), p, t, focus()?)?,
    })
}

/// The user `focus_user` (0-based) of `users`, or a usage error naming `--focus-user`.
fn focus_of<T: Copy>(users: &[T], focus_user: usize) -> Result<T, NflocError> {
    users.get(focus_user).copied().ok_or_else(|| NflocError::InvalidArgument {
        name: "--focus-user",
        message: format!(
            "user {focus_user} does not exist (the scenario has {} users, 0-based)",
            users.len()
        ),
    })
}

/// [`preset`] for a planar setup (docs/model.md §10): the focus presets use the 3-D distance
/// (`a_n = exp(+j2πf_c d_{k,n}/c)` for `ps-focus`); `unit`, `random` and `fully-digital` depend
/// only on the partition of the `N_y N_z` elements.
pub fn planar_preset(
    setup: &PlanarSetup,
    which: AnalogPreset,
    focus_user: usize,
    seed: u64,
) -> Result<AnalogConfig, NflocError> {
    let sc = &setup.scenario;
    let (p, t) = (setup.partition, setup.max_delay_s);
    let focus = || focus_of(sc.users(), focus_user);
    Ok(match which {
        AnalogPreset::Unit => AnalogConfig::unit(p, t)?,
        AnalogPreset::Random => AnalogConfig::random(p, t, &mut trial_rng(seed, ANALOG_STREAM))?,
        AnalogPreset::FullyDigital => AnalogConfig::fully_digital(sc.ura().elements())?,
        AnalogPreset::PsFocus => planar::ps_focus_planar(sc.ura(), sc.band(), p, t, focus()?)?,
        AnalogPreset::TtdFocus => planar::ttd_focus_planar(sc.ura(), sc.band(), p, t, focus()?)?,
    })
}

/// [`planar_preset`] on the grid of `quant` (docs/model.md §12).
pub fn planar_preset_on_grid(
    setup: &PlanarSetup,
    which: AnalogPreset,
    focus_user: usize,
    seed: u64,
    quant: &Quantisation,
) -> Result<AnalogConfig, NflocError> {
    Ok(quant.round(&planar_preset(setup, which, focus_user, seed)?)?)
}

/// [`preset`] on the grid of `quant` (docs/model.md §12): every phase and delay rounded to its
/// nearest grid value (the preset itself for continuous hardware).
pub fn preset_on_grid(
    setup: &Setup,
    which: AnalogPreset,
    focus_user: usize,
    seed: u64,
    quant: &Quantisation,
) -> Result<AnalogConfig, NflocError> {
    Ok(quant.round(&preset(setup, which, focus_user, seed)?)?)
}

/// The analog file (JSON): the partition, `N` phases and `N_d` rows of `N_t` delays, plus free
/// metadata. Any other key is refused (a misspelt key would otherwise be dropped in silence).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(
    deny_unknown_fields,
    expecting = "an analog file: an object of rf_chains, ttds_per_chain, elements_per_ttd, phases_rad, delays_s and metadata"
)]
pub struct AnalogFile {
    /// `N_d`.
    pub rf_chains: usize,
    /// `N_t`.
    pub ttds_per_chain: usize,
    /// `N_s`.
    pub elements_per_ttd: usize,
    /// `φ_n`, radians, `N` values.
    pub phases_rad: Vec<f64>,
    /// `t_{i,l}`, seconds: `N_d` rows of `N_t`.
    pub delays_s: Vec<Vec<f64>>,
    /// Anything else (objective, design time, positions used, …).
    #[serde(default, skip_serializing_if = "serde_json::Map::is_empty")]
    pub metadata: serde_json::Map<String, serde_json::Value>,
}

impl AnalogFile {
    /// The file form of an analog configuration.
    pub fn from_config(a: &AnalogConfig) -> Self {
        let p = a.partition();
        Self {
            rf_chains: p.rf_chains(),
            ttds_per_chain: p.ttds_per_chain(),
            elements_per_ttd: p.elements_per_ttd(),
            phases_rad: a.phases_rad().to_vec(),
            delays_s: a.delays_s().chunks(p.ttds_per_chain()).map(<[f64]>::to_vec).collect(),
            metadata: serde_json::Map::new(),
        }
    }

    /// Reads and validates a file against `setup`, reporting every mismatch at once.
    pub fn load(path: &std::path::Path, setup: &Setup) -> Result<AnalogConfig, NflocError> {
        Self::load_for(path, setup.scenario.ula().elements(), setup.partition, setup.max_delay_s)
    }

    /// Reads and validates a file for an array of `n` elements with `partition` and `t_max`.
    fn load_for(
        path: &std::path::Path,
        n: usize,
        partition: Partition,
        max_delay_s: f64,
    ) -> Result<AnalogConfig, NflocError> {
        let name = path.display().to_string();
        let err = |message: String| NflocError::AnalogFile { path: name.clone(), message };
        let text = std::fs::read_to_string(path).map_err(|e| err(e.to_string()))?;
        let f: AnalogFile = serde_json::from_str(&text).map_err(|e| err(e.to_string()))?;
        f.to_config_for(n, partition, max_delay_s).map_err(err)
    }

    /// [`AnalogFile::load`], then the check that every phase and delay lies on the grid of
    /// `quant` (docs/model.md §12); an off-grid file is a usage error naming its first off-grid
    /// entry.
    pub fn load_on_grid(
        path: &std::path::Path,
        setup: &Setup,
        quant: &Quantisation,
    ) -> Result<AnalogConfig, NflocError> {
        let a = Self::load(path, setup)?;
        Self::check_grid(path, a, quant)
    }

    /// [`AnalogFile::load_on_grid`] for a planar setup (`N_y N_z` phases, docs/model.md §10).
    pub fn load_planar_on_grid(
        path: &std::path::Path,
        setup: &PlanarSetup,
        quant: &Quantisation,
    ) -> Result<AnalogConfig, NflocError> {
        let a = Self::load_for(path, setup.scenario.ura().elements(), setup.partition, setup.max_delay_s)?;
        Self::check_grid(path, a, quant)
    }

    fn check_grid(
        path: &std::path::Path,
        a: AnalogConfig,
        quant: &Quantisation,
    ) -> Result<AnalogConfig, NflocError> {
        quant.check(&a).map_err(|e| NflocError::AnalogFile {
            path: path.display().to_string(),
            message: format!(
                "{e} (the scenario's [hybrid] phase_bits = {}, ttd_step_s = {:e} s)",
                quant.phase_bits(),
                quant.ttd_step_s()
            ),
        })?;
        Ok(a)
    }

    /// Validates against `setup` (every mismatch, one per line) and builds the configuration.
    /// A fully digital file (`N_d = N`, `N_t = N_s = 1`) is accepted for any hybrid setup.
    pub fn to_config(&self, setup: &Setup) -> Result<AnalogConfig, String> {
        self.to_config_for(setup.scenario.ula().elements(), setup.partition, setup.max_delay_s)
    }

    /// [`AnalogFile::to_config`] for a planar `setup`: `N_y N_z` phases (docs/model.md §10).
    pub fn to_planar_config(&self, setup: &PlanarSetup) -> Result<AnalogConfig, String> {
        self.to_config_for(setup.scenario.ura().elements(), setup.partition, setup.max_delay_s)
    }

    /// [`AnalogFile::to_config`] for an array of `n` elements with `partition` and `t_max`.
    fn to_config_for(
        &self,
        n: usize,
        partition: Partition,
        max_delay_s: f64,
    ) -> Result<AnalogConfig, String> {
        let digital = self.rf_chains == n && self.ttds_per_chain == 1 && self.elements_per_ttd == 1;
        let want = if digital { Partition::fully_digital(n).map_err(|e| e.to_string())? } else { partition };
        let mut problems = Vec::new();
        let mut check = |what: &str, got: usize, expected: usize| {
            if got != expected {
                problems.push(format!("{what} is {got}, the scenario has {expected}"));
            }
        };
        check("rf_chains", self.rf_chains, want.rf_chains());
        check("ttds_per_chain", self.ttds_per_chain, want.ttds_per_chain());
        check("elements_per_ttd", self.elements_per_ttd, want.elements_per_ttd());
        check("phases_rad length", self.phases_rad.len(), n);
        check("delays_s rows", self.delays_s.len(), want.rf_chains());
        for (i, row) in self.delays_s.iter().enumerate() {
            if row.len() != want.ttds_per_chain() {
                problems.push(format!(
                    "delays_s[{i}] has {} values, expected {}",
                    row.len(),
                    want.ttds_per_chain()
                ));
            }
        }
        let t_max = if digital { 0.0 } else { max_delay_s };
        for (i, row) in self.delays_s.iter().enumerate() {
            for (l, &t) in row.iter().enumerate() {
                if !(t.is_finite() && (0.0..=t_max).contains(&t)) {
                    problems.push(format!("delays_s[{i}][{l}] = {t} is outside [0, {t_max}] s"));
                }
            }
        }
        for (n, &p) in self.phases_rad.iter().enumerate() {
            if !p.is_finite() {
                problems.push(format!("phases_rad[{n}] = {p} is not finite"));
            }
        }
        if !problems.is_empty() {
            return Err(problems.join("\n"));
        }
        AnalogConfig::new(want, self.phases_rad.clone(), self.delays_s.concat(), t_max)
            .map_err(|e| e.to_string())
    }
}
