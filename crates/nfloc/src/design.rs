//! `nfloc design`: analog coefficients designed for localisation (docs/model.md §8), written as an
//! analog file with the design's record in its metadata.

use std::path::Path;

use beamfocus::{
    DesignOptions, Objective, PositionPrior, PositionedDesign, TtdUpdate, design_at, design_robust_at,
    perturb_positions,
};
use fim_crb::{Bound, expected_fim};
use hybrid_array::Combiner;
use nf_channel::{Cartesian, Polar, trial_rng};
use serde_json::{Value, json};

use crate::analog::AnalogFile;
use crate::{NflocError, Setup};

/// Where the design assumes the users are.
#[derive(Debug, Clone, PartialEq)]
pub enum DesignPositions {
    /// At the scenario's (true) positions.
    True,
    /// At explicit Cartesian positions, one per user.
    At(Vec<Cartesian>),
}

impl DesignPositions {
    /// Parses `true` or `X,Y;X,Y;…` (metres).
    pub fn parse(s: &str) -> Result<Self, NflocError> {
        let err = |message: String| NflocError::InvalidArgument { name: "--at", message };
        if s.trim() == "true" {
            return Ok(Self::True);
        }
        s.split(';')
            .map(|p| {
                let xy: Vec<&str> = p.split(',').map(str::trim).collect();
                match xy.as_slice() {
                    [x, y] => match (x.parse::<f64>(), y.parse::<f64>()) {
                        (Ok(x), Ok(y)) if x.is_finite() && y.is_finite() => Ok(Cartesian::new(x, y)),
                        _ => Err(err(format!("{p:?} is not two finite numbers X,Y"))),
                    },
                    _ => Err(err(format!("{p:?} is not of the form X,Y"))),
                }
            })
            .collect::<Result<Vec<_>, _>>()
            .map(Self::At)
    }
}

/// What to design.
#[derive(Debug, Clone, PartialEq)]
pub struct DesignRequest {
    /// The objective.
    pub objective: Objective,
    /// The assumed positions.
    pub at: DesignPositions,
    /// Delay limit of the design, seconds (`None`: the scenario's `t_max`; `0`: PS only).
    pub t_max_s: Option<f64>,
    /// `σ` of the isotropic Gaussian prior around the assumed positions of a robust objective,
    /// metres (docs/model.md §8 ("Designs for uncertain positions")); required by the robust objectives, refused by the others.
    pub prior_sigma_m: Option<f64>,
    /// Samples per user of the robust objective's prior.
    pub prior_samples: usize,
    /// `σ` of a `prior(σ)` design, metres: one seeded perturbation of the assumed positions, then
    /// a design for that point (point objectives only).
    pub perturb_sigma_m: Option<f64>,
    /// Seed of the perturbation.
    pub seed: u64,
    /// The alternation's options.
    pub options: DesignOptions,
}

/// Designs for `setup`; returns the design and the analog file with its metadata: objective,
/// scheme, positions used, the value per round, design time, and both PEBs (total and
/// user-mean) at the **true** positions and the configured SNR.
pub fn design(setup: &Setup, req: &DesignRequest) -> Result<(PositionedDesign, AnalogFile), NflocError> {
    let sc = &setup.scenario;
    let users = sc.users();
    let mut at: Vec<Polar> = match &req.at {
        DesignPositions::True => users.to_vec(),
        DesignPositions::At(p) => {
            if p.len() != users.len() {
                return Err(NflocError::InvalidArgument {
                    name: "--at",
                    message: format!("{} positions given, the scenario has {} users", p.len(), users.len()),
                });
            }
            let polar: Vec<Polar> = p.iter().map(|c| c.to_polar()).collect();
            for (k, u) in polar.iter().enumerate() {
                u.validate(k, sc.ula())
                    .map_err(|e| NflocError::InvalidArgument { name: "--at", message: e.to_string() })?;
            }
            polar
        }
    };
    let robust = req.objective.is_robust();
    match (robust, req.prior_sigma_m, req.perturb_sigma_m) {
        (true, None, _) => {
            return Err(NflocError::InvalidArgument {
                name: "--prior-sigma",
                message: format!(
                    "the objective {} designs for a prior: give its --prior-sigma S (metres)",
                    req.objective
                ),
            });
        }
        (true, _, Some(_)) => {
            return Err(NflocError::InvalidArgument {
                name: "--perturb-sigma",
                message: format!(
                    "the objective {} designs for a prior around the assumed positions; --perturb-sigma (one perturbed draw) is for the point objectives",
                    req.objective
                ),
            });
        }
        (false, Some(_), _) => {
            return Err(NflocError::InvalidArgument {
                name: "--prior-sigma",
                message: format!(
                    "the objective {} designs for one position; use a robust-… objective to design for a prior, or --perturb-sigma S for one perturbed draw (the prior(σ) scheme)",
                    req.objective
                ),
            });
        }
        _ => {}
    }
    if let Some(sigma) = req.perturb_sigma_m {
        at = perturb_positions(sc.ula(), &at, sigma, &mut trial_rng(req.seed, beamfocus::PRIOR_STREAM))?;
    }
    let t_design = req.t_max_s.unwrap_or(setup.max_delay_s);
    if !(t_design.is_finite() && (0.0..=setup.max_delay_s).contains(&t_design)) {
        return Err(NflocError::InvalidArgument {
            name: "--t-max",
            message: format!(
                "{t_design:e} s is outside [0, {:e}] s (the configured t_max)",
                setup.max_delay_s
            ),
        });
    }
    let d = match req.prior_sigma_m {
        Some(sigma) if robust => {
            let prior = PositionPrior::isotropic(at, sigma)
                .map_err(|e| NflocError::InvalidArgument { name: "--prior-sigma", message: e.to_string() })?;
            design_robust_at(setup, t_design, &prior, req.prior_samples, req.objective, &req.options, &[])?
        }
        _ => design_at(setup, t_design, at, req.objective, &req.options)?,
    };
    let info = &d.info;
    let comb = Combiner::new(&d.analog, sc.band());
    let mut pebs = serde_json::Map::new();
    for (name, bound) in [("known_pilot", Bound::KnownPilot), ("conditional", Bound::Conditional)] {
        let (total, mean) = match expected_fim(sc, &comb, bound).and_then(|f| f.peb()) {
            Ok(p) => (json!(p.total_m), json!(p.user_mean_m)),
            Err(e) => (Value::Null, json!(e.to_string())),
        };
        pebs.insert(format!("peb_{name}_m"), total);
        pebs.insert(format!("peb_{name}_user_mean_m"), mean);
    }
    let scheme = match (req.perturb_sigma_m, &req.at, t_design == 0.0) {
        _ if robust => "robust",
        (Some(_), _, _) => "prior",
        (None, DesignPositions::At(_), _) => "at",
        (None, DesignPositions::True, true) => "ps-only",
        (None, DesignPositions::True, false) => "optimal",
    };
    let mut file = AnalogFile::from_config(&d.analog);
    let meta = json!({
        "objective": req.objective.name(),
        "objective_unit": req.objective.unit(),
        "scheme": scheme,
        "prior_sigma_m": req.prior_sigma_m,
        "prior_samples": if robust { json!(req.prior_samples) } else { Value::Null },
        "perturb_sigma_m": req.perturb_sigma_m,
        "seed": req.seed,
        "ttd_update": req.options.ttd_update.name(),
        "design_t_max_s": t_design,
        "positions_used": d.positions.iter().map(|p| {
            let c = p.to_cartesian();
            json!({"range_m": p.range_m, "angle_rad": p.angle_rad, "x_m": c.x_m, "y_m": c.y_m})
        }).collect::<Vec<_>>(),
        "value": info.value(),
        "values_per_round": info.values,
        "rounds": info.values.len() - 1,
        "converged": info.converged,
        "design_seconds": info.seconds,
        "snr_db": sc.snr().db(),
        "bounds_at_true_positions": pebs,
        "nfloc_version": env!("CARGO_PKG_VERSION"),
    });
    if let Value::Object(m) = meta {
        file.metadata = m;
    }
    Ok((d, file))
}

/// Parses a TTD update name.
pub fn parse_ttd_update(s: &str) -> Result<TtdUpdate, NflocError> {
    [TtdUpdate::DelayAndPhase, TtdUpdate::DelayOnly, TtdUpdate::Gradient]
        .into_iter()
        .find(|t| t.name() == s)
        .ok_or_else(|| NflocError::InvalidArgument {
            name: "--ttd-update",
            message: format!("unknown {s:?}; expected delay-and-phase, delay-only or gradient"),
        })
}

/// Writes `text` to `path` atomically (a temporary file in the same directory, then a rename).
pub fn write_atomic(path: &Path, text: &str) -> Result<(), NflocError> {
    let err = |source| NflocError::Write { path: path.display().to_string(), source };
    let dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let tmp = dir.join(format!(".{name}.tmp{}", std::process::id()));
    std::fs::write(&tmp, text).map_err(err)?;
    std::fs::rename(&tmp, path).map_err(err)
}
