//! `nfloc design`: analog coefficients designed for localisation (docs/model.md §8), written as an
//! analog file with the design's record in its metadata.

use std::path::Path;

use beamfocus::{
    DesignOptions, GridInfo, GridMethod, GridOptions, Objective, PlanarPositionPrior, PlanarPositionedDesign,
    PositionPrior, PositionedDesign, TtdUpdate, design_at, design_at_on_grid, design_at_planar,
    design_at_planar_on_grid, design_robust_at, design_robust_at_planar, perturb_positions,
    perturb_positions_planar,
};
use fim_crb::{Bound, expected_fim, planar_expected_fim};
use hybrid_array::{Combiner, Quantisation};
use nf_channel::{Cartesian, Cartesian3, Polar, Spherical, trial_rng};
use serde_json::{Value, json};

use crate::analog::AnalogFile;
use crate::{NflocError, PlanarSetup, Setup};

/// Where the design assumes the users are.
#[derive(Debug, Clone, PartialEq)]
pub enum DesignPositions {
    /// At the scenario's (true) positions.
    True,
    /// At explicit Cartesian positions, one per user.
    At(Vec<Cartesian>),
    /// At explicit 3-D Cartesian positions, one per user (planar scenarios, docs/model.md §10).
    At3(Vec<Cartesian3>),
}

impl DesignPositions {
    /// Parses `true` or `X,Y;X,Y;…` (metres).
    pub fn parse(s: &str) -> Result<Self, NflocError> {
        Self::parse_for(s, false)
    }

    /// Parses `true`, `X,Y;X,Y;…` (metres) for a linear scenario or `X,Y,Z;X,Y,Z;…` for a planar
    /// one (`planar`: `array.rows ≥ 2`, docs/model.md §10); a triple for a linear scenario or a
    /// pair for a planar one is a usage error naming `--at`.
    pub fn parse_for(s: &str, planar: bool) -> Result<Self, NflocError> {
        let err = |message: String| NflocError::InvalidArgument { name: "--at", message };
        if s.trim() == "true" {
            return Ok(Self::True);
        }
        let (want, word, form) = if planar { (3, "three", "X,Y,Z") } else { (2, "two", "X,Y") };
        let points = s
            .split(';')
            .map(|p| {
                let parts: Vec<&str> = p.split(',').map(str::trim).collect();
                let other = if planar { 2 } else { 3 };
                if parts.len() == other {
                    return Err(err(if planar {
                        format!("{p:?} is X,Y, but the scenario's array is planar (array.rows >= 2): give X,Y,Z")
                    } else {
                        format!("{p:?} is X,Y,Z, but X,Y,Z positions need a planar array (array.rows >= 2): give X,Y")
                    }));
                }
                if parts.len() != want {
                    return Err(err(format!("{p:?} is not of the form {form}")));
                }
                parts
                    .iter()
                    .map(|t| t.parse::<f64>().ok().filter(|v| v.is_finite()))
                    .collect::<Option<Vec<f64>>>()
                    .ok_or_else(|| err(format!("{p:?} is not {word} finite numbers {form}")))
            })
            .collect::<Result<Vec<_>, _>>()?;
        Ok(if planar {
            Self::At3(points.iter().map(|c| Cartesian3::new(c[0], c[1], c[2])).collect())
        } else {
            Self::At(points.iter().map(|c| Cartesian::new(c[0], c[1])).collect())
        })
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
    /// The hardware's quantisation (docs/model.md §12; continuous: the plain design).
    pub quantisation: Quantisation,
    /// With quantised hardware: round the continuous design, or improve it on the grid.
    pub method: GridMethod,
}

/// The `--at` positions of a design: one per user, converted by `convert` and each checked by
/// `validate` (the user index and the position); every refusal is a usage error naming `--at`.
fn assumed_positions<C, P, E: std::fmt::Display>(
    given: &[C],
    users: usize,
    convert: impl Fn(&C) -> P,
    validate: impl Fn(usize, &P) -> Result<(), E>,
) -> Result<Vec<P>, NflocError> {
    let at_err = |message: String| NflocError::InvalidArgument { name: "--at", message };
    if given.len() != users {
        return Err(at_err(format!("{} positions given, the scenario has {users} users", given.len())));
    }
    let out: Vec<P> = given.iter().map(convert).collect();
    for (k, u) in out.iter().enumerate() {
        validate(k, u).map_err(|e| at_err(e.to_string()))?;
    }
    Ok(out)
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
            assumed_positions(p, users.len(), |c| c.to_polar(), |k, u| u.validate(k, sc.ula()))?
        }
        DesignPositions::At3(_) => {
            return Err(NflocError::InvalidArgument {
                name: "--at",
                message: "X,Y,Z positions need a planar array (array.rows >= 2): give X,Y".into(),
            });
        }
    };
    let robust = req.objective.is_robust();
    check_prior_args(req)?;
    if let Some(sigma) = req.perturb_sigma_m {
        at = perturb_positions(sc.ula(), &at, sigma, &mut trial_rng(req.seed, beamfocus::PRIOR_STREAM))?;
    }
    let t_design = design_t_max(req, setup.max_delay_s)?;
    let q = &req.quantisation;
    let robust_sigma = req.prior_sigma_m.filter(|_| robust);
    let (d, grid) = if let Some(sigma) = robust_sigma {
        if !q.is_continuous() {
            return Err(NflocError::InvalidArgument {
                name: "--objective",
                message: format!(
                    "the robust objective {} designs for continuous hardware; on quantised hardware (phase_bits, ttd_step_s) use a point objective",
                    req.objective
                ),
            });
        }
        let prior = PositionPrior::isotropic(at, sigma)
            .map_err(|e| NflocError::InvalidArgument { name: "--prior-sigma", message: e.to_string() })?;
        (
            design_robust_at(setup, t_design, &prior, req.prior_samples, req.objective, &req.options, &[])?,
            None,
        )
    } else if q.is_continuous() {
        (design_at(setup, t_design, at, req.objective, &req.options)?, None)
    } else {
        let g = design_at_on_grid(
            setup,
            t_design,
            at,
            req.objective,
            &req.options,
            q,
            req.method,
            &GridOptions::default(),
        )?;
        let gd = g.design;
        let d = PositionedDesign { analog: gd.analog, positions: g.positions, info: gd.continuous.info };
        (d, Some(gd.info))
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
        (None, DesignPositions::At(_) | DesignPositions::At3(_), _) => "at",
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
    if let Value::Object(mut m) = meta {
        if let Some(g) = grid {
            // On the grid, `value` and `design_seconds` are the final design's; the continuous
            // stage keeps its record in `values_per_round`.
            m.insert("value".into(), json!(g.value()));
            m.insert("design_seconds".into(), json!(info.seconds + g.seconds));
            m.insert("quantisation".into(), grid_metadata(q, &g));
        }
        file.metadata = m;
    }
    Ok((d, file))
}

/// The `quantisation` record of a design on the grid.
fn grid_metadata(q: &Quantisation, g: &GridInfo) -> Value {
    json!({
        "phase_bits": q.phase_bits(),
        "ttd_step_s": q.ttd_step_s(),
        "method": g.method.name(),
        "continuous_value": g.continuous_value,
        "rounded_value": g.rounded_value,
        "grid_value": g.value(),
        "values_per_sweep": g.values,
        "sweeps": g.values.len() - 1,
        "phase_moves": g.phase_moves,
        "delay_moves": g.delay_moves,
        "converged": g.converged,
        "fell_back_to_rounded": g.fell_back,
        "grid_seconds": g.seconds,
    })
}

/// Designs for the planar `setup` (docs/model.md §8, §10; `array.rows ≥ 2`: three parameters per
/// user) at the true positions or at `--at X,Y,Z;…`, with a point objective on continuous or
/// quantised hardware; returns the design and the analog file. The metadata has the keys of
/// [`design`] (positions with `elevation_rad` and `z_m`, the `quantisation` record on quantised
/// hardware) and, at the true positions, both bounds' total and user-mean PEBs and per user the
/// 3-D PEB and the standard deviations of range, azimuth and elevation
/// (`bounds_at_true_positions.per_user`). A robust objective designs for the isotropic 3-D prior
/// of `--prior-sigma` in `(x, y, z)` ([`PlanarPositionPrior`], docs/design.md "Robust objectives
/// on planar arrays"; continuous hardware only); `--perturb-sigma` perturbs the assumed
/// positions once in `(x, y, z)` ([`perturb_positions_planar`], the `prior(σ)` scheme).
pub fn design_planar(
    setup: &PlanarSetup,
    req: &DesignRequest,
) -> Result<(PlanarPositionedDesign, AnalogFile), NflocError> {
    let sc = &setup.scenario;
    let users = sc.users();
    let mut at: Vec<Spherical> = match &req.at {
        DesignPositions::True => users.to_vec(),
        DesignPositions::At3(p) => {
            assumed_positions(p, users.len(), |c| c.to_spherical(), |k, u| u.validate(k, sc.ura()))?
        }
        DesignPositions::At(_) => {
            return Err(NflocError::InvalidArgument {
                name: "--at",
                message: "the scenario's array is planar (array.rows >= 2): give X,Y,Z positions".into(),
            });
        }
    };
    let robust = req.objective.is_robust();
    check_prior_args(req)?;
    if let Some(sigma) = req.perturb_sigma_m {
        at = perturb_positions_planar(
            sc.ura(),
            &at,
            sigma,
            &mut trial_rng(req.seed, beamfocus::PRIOR_STREAM),
        )?;
    }
    let t_design = design_t_max(req, setup.max_delay_s)?;
    let q = &req.quantisation;
    let robust_sigma = req.prior_sigma_m.filter(|_| robust);
    let (d, grid) = if let Some(sigma) = robust_sigma {
        if !q.is_continuous() {
            return Err(NflocError::InvalidArgument {
                name: "--objective",
                message: format!(
                    "the robust objective {} designs for continuous hardware; on quantised hardware (phase_bits, ttd_step_s) use a point objective",
                    req.objective
                ),
            });
        }
        let prior = PlanarPositionPrior::isotropic(at, sigma)
            .map_err(|e| NflocError::InvalidArgument { name: "--prior-sigma", message: e.to_string() })?;
        (
            design_robust_at_planar(
                sc,
                setup.partition,
                setup.max_delay_s,
                t_design,
                &prior,
                req.prior_samples,
                req.objective,
                &req.options,
            )?,
            None,
        )
    } else if q.is_continuous() {
        (
            design_at_planar(
                sc,
                setup.partition,
                setup.max_delay_s,
                t_design,
                at,
                req.objective,
                &req.options,
            )?,
            None,
        )
    } else {
        let g = design_at_planar_on_grid(
            sc,
            setup.partition,
            setup.max_delay_s,
            t_design,
            &at,
            req.objective,
            &req.options,
            q,
            req.method,
            &GridOptions::default(),
        )?;
        let d = PlanarPositionedDesign { analog: g.analog, positions: at, info: g.continuous.info };
        (d, Some(g.info))
    };
    let info = &d.info;
    let comb = Combiner::new(&d.analog, sc.band());
    let mut pebs = serde_json::Map::new();
    let mut per_user = vec![serde_json::Map::new(); users.len()];
    for (name, bound) in [("known_pilot", Bound::KnownPilot), ("conditional", Bound::Conditional)] {
        match planar_expected_fim(sc, &comb, bound).and_then(|f| f.peb()) {
            Ok(p) => {
                pebs.insert(format!("peb_{name}_m"), json!(p.total_m));
                pebs.insert(format!("peb_{name}_user_mean_m"), json!(p.user_mean_m));
                for (k, u) in per_user.iter_mut().enumerate() {
                    u.insert(format!("peb_{name}_m"), json!(p.per_user_m[k]));
                    u.insert(format!("std_range_{name}_m"), json!(p.std_range_m[k]));
                    u.insert(format!("std_azimuth_{name}_rad"), json!(p.std_azimuth_rad[k]));
                    let el = p.std_elevation_rad.as_ref().map(|e| e[k]);
                    u.insert(format!("std_elevation_{name}_rad"), json!(el));
                }
            }
            Err(e) => {
                pebs.insert(format!("peb_{name}_m"), Value::Null);
                pebs.insert(format!("peb_{name}_user_mean_m"), json!(e.to_string()));
            }
        }
    }
    pebs.insert("per_user".into(), Value::Array(per_user.into_iter().map(Value::Object).collect()));
    let scheme = match (&req.at, t_design == 0.0) {
        _ if robust => "robust",
        _ if req.perturb_sigma_m.is_some() => "prior",
        (DesignPositions::At(_) | DesignPositions::At3(_), _) => "at",
        (DesignPositions::True, true) => "ps-only",
        (DesignPositions::True, false) => "optimal",
    };
    let ura = sc.ura();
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
        "array": {"elements": ura.per_row(), "rows": ura.rows(), "params_per_user": ura.params_per_user()},
        "positions_used": d.positions.iter().map(|p| {
            let c = p.to_cartesian();
            json!({"range_m": p.range_m, "angle_rad": p.azimuth_rad, "elevation_rad": p.elevation_rad,
                   "x_m": c.x_m, "y_m": c.y_m, "z_m": c.z_m})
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
    if let Value::Object(mut m) = meta {
        if let Some(g) = grid {
            // As for a linear array: `value` and `design_seconds` are the final design's.
            m.insert("value".into(), json!(g.value()));
            m.insert("design_seconds".into(), json!(info.seconds + g.seconds));
            m.insert("quantisation".into(), grid_metadata(q, &g));
        }
        file.metadata = m;
    }
    Ok((d, file))
}

/// Parses an objective name (`--objective`).
pub fn parse_objective(s: &str) -> Result<Objective, NflocError> {
    s.parse().map_err(|e: nf_channel::names::UnknownName| NflocError::InvalidArgument {
        name: "--objective",
        message: e.to_string(),
    })
}

/// Checks `--max-rounds`: at least one round.
pub fn check_max_rounds(rounds: usize) -> Result<(), NflocError> {
    if rounds == 0 {
        return Err(NflocError::InvalidArgument {
            name: "--max-rounds",
            message: "must be at least 1".into(),
        });
    }
    Ok(())
}

/// Parses a TTD update name.
pub fn parse_ttd_update(s: &str) -> Result<TtdUpdate, NflocError> {
    s.parse().map_err(|e: nf_channel::names::UnknownName| NflocError::InvalidArgument {
        name: "--ttd-update",
        message: e.to_string(),
    })
}

/// Writes `text` to `path` atomically ([`write_atomic_bytes`]).
pub fn write_atomic(path: &Path, text: &str) -> Result<(), NflocError> {
    write_atomic_bytes(path, text.as_bytes())
}

/// Writes `bytes` to `path` atomically: a temporary file in the same directory, then a rename
/// over `path`, so that a reader sees the old file or the whole new one. The temporary file is
/// removed if anything fails. A symbolic link at `path` is followed (its target is replaced, the
/// link kept); a `path` that exists and is not a regular file (a device, a FIFO, a directory) is
/// refused, since the rename would replace it by a file. New files get the mode `0666` less the
/// umask, as `std::fs::write` gives them.
pub fn write_atomic_bytes(path: &Path, bytes: &[u8]) -> Result<(), NflocError> {
    use std::io::Write;
    let err = |source| NflocError::Write { path: path.display().to_string(), source };
    let target = follow_links(path).map_err(err)?;
    if let Ok(m) = std::fs::metadata(&target)
        && !m.is_file()
    {
        return Err(err(std::io::Error::other(
            "it exists and is not a regular file (a device, a FIFO or a directory); nothing was written",
        )));
    }
    let dir = target.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let name = target.file_name().map(|n| format!(".{}.", n.to_string_lossy())).unwrap_or_default();
    let mut b = tempfile::Builder::new();
    b.prefix(&name).suffix(".tmp");
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        b.permissions(std::fs::Permissions::from_mode(0o666));
    }
    let mut tmp = b.tempfile_in(dir).map_err(err)?;
    tmp.write_all(bytes).and_then(|()| tmp.flush()).map_err(err)?;
    tmp.persist(&target).map_err(|e| err(e.error))?;
    Ok(())
}

/// `path` with every symbolic link of its last component followed (relative targets are taken
/// from the link's directory); at most 40 links, as the kernel allows.
fn follow_links(path: &Path) -> std::io::Result<std::path::PathBuf> {
    let mut p = path.to_path_buf();
    for _ in 0..40 {
        match std::fs::symlink_metadata(&p) {
            Ok(m) if m.file_type().is_symlink() => {
                let t = std::fs::read_link(&p)?;
                p = if t.is_absolute() { t } else { p.parent().unwrap_or(Path::new("")).join(t) };
            }
            _ => return Ok(p),
        }
    }
    Err(std::io::Error::other("too many levels of symbolic links"))
}

/// The prior arguments of a design request, linear or planar: a robust objective needs
/// `--prior-sigma` and refuses `--perturb-sigma`; a point objective refuses `--prior-sigma`
/// (docs/design.md). Each refusal is a usage error naming its key.
fn check_prior_args(req: &DesignRequest) -> Result<(), NflocError> {
    match (req.objective.is_robust(), req.prior_sigma_m, req.perturb_sigma_m) {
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
    Ok(())
}

/// The delay range the design uses: `--t-max`, or the configured `t_max`; outside
/// `[0, t_max]` (or non-finite) it is a usage error naming `--t-max`.
fn design_t_max(req: &DesignRequest, max_delay_s: f64) -> Result<f64, NflocError> {
    let t_design = req.t_max_s.unwrap_or(max_delay_s);
    if !(t_design.is_finite() && (0.0..=max_delay_s).contains(&t_design)) {
        return Err(NflocError::InvalidArgument {
            name: "--t-max",
            message: format!("{t_design:e} s is outside [0, {max_delay_s:e}] s (the configured t_max)"),
        });
    }
    Ok(t_design)
}
