//! The analog schemes the experiments name (docs/model.md §9): `optimal`, `ps-only`, `random`, the
//! focus presets, `prior(σ)`, and a design at explicit positions.

use hybrid_array::planar::ttd_focus_planar;
use hybrid_array::{AnalogConfig, Partition, presets};
use nf_channel::signal::noise_variances;
use nf_channel::{Band, Cartesian, Cartesian3, PlanarScenario, Polar, Spherical, Ula, Ura, trial_rng};
use rand::{Rng, RngExt};
use rand_distr::StandardNormal;

use crate::{DesignContext, DesignError, DesignInfo, DesignOptions, Objective, Setup, design_best_of};

/// The random stream that draws a `random` analog setting from a seed; it never coincides with a
/// Monte Carlo trial's stream (trials use `0, 1, 2, …`).
pub const RANDOM_ANALOG_STREAM: u64 = 1 << 63;

/// The random stream that draws the prior position errors of a `prior(σ)` design.
pub const PRIOR_STREAM: u64 = (1 << 63) + 1;

/// Draws before a `prior(σ)` design gives up on finding valid perturbed positions.
const PRIOR_DRAWS: usize = 1000;

/// An analog scheme.
#[derive(Debug, Clone, PartialEq)]
pub enum Scheme {
    /// Designed at the true positions (the paper's "Optimal").
    Optimal,
    /// The same design with `t_max = 0` (the paper's "Phase-only").
    PsOnly,
    /// Uniform random phases and delays (the paper's "Random"), drawn from `seed`.
    Random {
        /// Seed (stream [`RANDOM_ANALOG_STREAM`]).
        seed: u64,
    },
    /// Phase-shifter focus on one user at the carrier (`t = 0`).
    PsFocus {
        /// The user (0-based).
        user: usize,
    },
    /// True-time-delay focus on one user.
    TtdFocus {
        /// The user (0-based).
        user: usize,
    },
    /// Designed at positions perturbed by i.i.d. Gaussian errors of `sigma_m` metres in x and y.
    Prior {
        /// `σ`, metres (≥ 0).
        sigma_m: f64,
        /// Seed (stream [`PRIOR_STREAM`]).
        seed: u64,
    },
    /// Designed at explicit positions.
    At {
        /// The assumed positions (one per scenario user).
        users: Vec<Polar>,
    },
}

impl Scheme {
    /// A short name (`optimal`, `ps-only`, `random`, `ps-focus`, `ttd-focus`, `prior`, `at`).
    pub fn name(&self) -> &'static str {
        match self {
            Scheme::Optimal => "optimal",
            Scheme::PsOnly => "ps-only",
            Scheme::Random { .. } => "random",
            Scheme::PsFocus { .. } => "ps-focus",
            Scheme::TtdFocus { .. } => "ttd-focus",
            Scheme::Prior { .. } => "prior",
            Scheme::At { .. } => "at",
        }
    }
}

/// A scheme's analog setting, the positions it was made for, and the design record when it was
/// designed.
#[derive(Debug, Clone, PartialEq)]
pub struct SchemeDesign {
    /// The analog setting (for the scenario's partition and `t_max`).
    pub analog: AnalogConfig,
    /// The positions it was designed or focused at (empty for `random`).
    pub positions: Vec<Polar>,
    /// The design record (designed schemes only).
    pub info: Option<DesignInfo>,
}

/// Every chain focused by true-time delays on one user, chain `i` on user `i mod K`.
pub fn split_focus(
    ula: &Ula,
    band: &Band,
    partition: Partition,
    max_delay_s: f64,
    users: &[Polar],
) -> Result<AnalogConfig, DesignError> {
    let foci = users
        .iter()
        .map(|&u| presets::ttd_focus(ula, band, partition, max_delay_s, u))
        .collect::<Result<Vec<_>, _>>()?;
    split_of(&foci, partition, max_delay_s)
}

/// [`split_focus`] on a planar array, with the 3-D distances of each user (docs/model.md §10).
pub fn split_focus_planar(
    ura: &Ura,
    band: &Band,
    partition: Partition,
    max_delay_s: f64,
    users: &[Spherical],
) -> Result<AnalogConfig, DesignError> {
    let foci = users
        .iter()
        .map(|&u| ttd_focus_planar(ura, band, partition, max_delay_s, u))
        .collect::<Result<Vec<_>, _>>()?;
    split_of(&foci, partition, max_delay_s)
}

/// Chain `i` of focus `i mod K`.
fn split_of(
    foci: &[AnalogConfig],
    partition: Partition,
    max_delay_s: f64,
) -> Result<AnalogConfig, DesignError> {
    let (e, nt) = (partition.elements_per_chain(), partition.ttds_per_chain());
    let mut phases = vec![0.0; partition.elements()];
    let mut delays = vec![0.0; partition.ttds()];
    for i in 0..partition.rf_chains() {
        let f = &foci[i % foci.len()];
        phases[i * e..(i + 1) * e].copy_from_slice(&f.phases_rad()[i * e..(i + 1) * e]);
        delays[i * nt..(i + 1) * nt].copy_from_slice(&f.delays_s()[i * nt..(i + 1) * nt]);
    }
    Ok(AnalogConfig::new(partition, phases, delays, max_delay_s)?)
}

/// The starts of an alternation: the split focus, and for the objectives that are not quadratic
/// (whose PS step has no per-chain multi-start) also a true-time-delay focus on each user
/// (docs/model.md §8: the PEB objectives get stuck from random starts and do well from focused ones).
/// On a planar context ([`DesignContext::ura`]) the foci use the 3-D distances and `ula` is not
/// read.
pub fn default_starts(
    ula: &Ula,
    ctx: &DesignContext,
    objective: Objective,
) -> Result<Vec<AnalogConfig>, DesignError> {
    let (p, t, users) = (ctx.partition(), ctx.max_delay_s(), ctx.users());
    if let Some(ura) = ctx.ura() {
        let users = ctx.spherical_users();
        let mut starts = vec![split_focus_planar(ura, ctx.band(), p, t, &users)?];
        if !objective.is_quadratic() && users.len() > 1 {
            for &u in &users {
                starts.push(ttd_focus_planar(ura, ctx.band(), p, t, u)?);
            }
        }
        return Ok(starts);
    }
    let mut starts = vec![split_focus(ula, ctx.band(), p, t, users)?];
    if !objective.is_quadratic() && users.len() > 1 {
        for &u in users {
            starts.push(presets::ttd_focus(ula, ctx.band(), p, t, u)?);
        }
    }
    Ok(starts)
}

/// Perturbs each user by i.i.d. `N(0, σ²)` errors in x and y, redrawing a user whose perturbed
/// position is not valid (behind the array or on an element).
pub fn perturb_positions<R: Rng + ?Sized>(
    ula: &Ula,
    users: &[Polar],
    sigma_m: f64,
    rng: &mut R,
) -> Result<Vec<Polar>, DesignError> {
    if !(sigma_m.is_finite() && sigma_m >= 0.0) {
        return Err(DesignError::InvalidParameter {
            name: "sigma_m",
            value: sigma_m,
            constraint: "must be finite and >= 0",
        });
    }
    users
        .iter()
        .enumerate()
        .map(|(k, u)| {
            let c = u.to_cartesian();
            for _ in 0..PRIOR_DRAWS {
                let dx: f64 = rng.sample(StandardNormal);
                let dy: f64 = rng.sample(StandardNormal);
                let p = Cartesian::new(c.x_m + sigma_m * dx, c.y_m + sigma_m * dy).to_polar();
                if p.validate(k, ula).is_ok() {
                    return Ok(p);
                }
            }
            Err(DesignError::PriorDraw { user: k, sigma_m, draws: PRIOR_DRAWS })
        })
        .collect()
}

/// Perturbs each user on a planar array by i.i.d. `N(0, σ²)` errors in x, y and z (drawn in that
/// order from `rng`), redrawing a user whose perturbed position is not valid (not in front of
/// the array, `|θ|, |φ| < π/2`, or on an element); the 3-D `prior(σ)` draw. With one row it is
/// [`perturb_positions`] on the row (draws in x and y only, `φ = 0`), to the last bit.
pub fn perturb_positions_planar<R: Rng + ?Sized>(
    ura: &Ura,
    users: &[Spherical],
    sigma_m: f64,
    rng: &mut R,
) -> Result<Vec<Spherical>, DesignError> {
    if !ura.is_planar() {
        for (k, u) in users.iter().enumerate() {
            u.validate(k, ura)?;
        }
        let polar: Vec<Polar> = users.iter().map(|u| u.azimuthal()).collect();
        let p = perturb_positions(&ura.row(), &polar, sigma_m, rng)?;
        return Ok(p.into_iter().map(Spherical::from_polar).collect());
    }
    if !(sigma_m.is_finite() && sigma_m >= 0.0) {
        return Err(DesignError::InvalidParameter {
            name: "sigma_m",
            value: sigma_m,
            constraint: "must be finite and >= 0",
        });
    }
    users
        .iter()
        .enumerate()
        .map(|(k, u)| {
            let c = u.to_cartesian();
            for _ in 0..PRIOR_DRAWS {
                let dx: f64 = rng.sample(StandardNormal);
                let dy: f64 = rng.sample(StandardNormal);
                let dz: f64 = rng.sample(StandardNormal);
                let p = Cartesian3::new(c.x_m + sigma_m * dx, c.y_m + sigma_m * dy, c.z_m + sigma_m * dz)
                    .to_spherical();
                if p.validate(k, ura).is_ok() {
                    return Ok(p);
                }
            }
            Err(DesignError::PriorDraw { user: k, sigma_m, draws: PRIOR_DRAWS })
        })
        .collect()
}

/// Builds a scheme for a [`Setup`] (scenario, partition, `t_max`); the designed schemes use
/// `objective` and `options`, with the noise variances of the scenario's SNR at the assumed
/// positions (the design itself does not depend on the SNR: every expected FIM scales with it;
/// docs/model.md §8).
pub fn build_scheme(
    scheme: &Scheme,
    setup: &Setup,
    objective: Objective,
    options: &DesignOptions,
) -> Result<SchemeDesign, DesignError> {
    let (sc, partition, max_delay_s) = (&setup.scenario, setup.partition, setup.max_delay_s);
    let (ula, band) = (sc.ula(), sc.band());
    let user = |k: usize| {
        sc.users().get(k).copied().ok_or(DesignError::Mismatch {
            what: "focus user index (0-based) below the number of users",
            expected: sc.users().len(),
            got: k,
        })
    };
    let designed = |at: Vec<Polar>, t_design: f64| {
        design_at(setup, t_design, at, objective, options).map(|d| SchemeDesign {
            analog: d.analog,
            positions: d.positions,
            info: Some(d.info),
        })
    };
    match scheme {
        Scheme::Optimal => designed(sc.users().to_vec(), max_delay_s),
        Scheme::PsOnly => designed(sc.users().to_vec(), 0.0),
        Scheme::At { users } => {
            if users.len() != sc.users().len() {
                return Err(DesignError::Mismatch {
                    what: "design positions vs scenario users",
                    expected: sc.users().len(),
                    got: users.len(),
                });
            }
            designed(users.clone(), max_delay_s)
        }
        Scheme::Prior { sigma_m, seed } => {
            let at = perturb_positions(ula, sc.users(), *sigma_m, &mut trial_rng(*seed, PRIOR_STREAM))?;
            designed(at, max_delay_s)
        }
        Scheme::Random { seed } => Ok(SchemeDesign {
            analog: AnalogConfig::random(
                partition,
                max_delay_s,
                &mut trial_rng(*seed, RANDOM_ANALOG_STREAM),
            )?,
            positions: Vec::new(),
            info: None,
        }),
        Scheme::PsFocus { user: k } => Ok(SchemeDesign {
            analog: presets::ps_focus(ula, band, partition, max_delay_s, user(*k)?)?,
            positions: vec![user(*k)?],
            info: None,
        }),
        Scheme::TtdFocus { user: k } => Ok(SchemeDesign {
            analog: presets::ttd_focus(ula, band, partition, max_delay_s, user(*k)?)?,
            positions: vec![user(*k)?],
            info: None,
        }),
    }
}

/// A design made at assumed positions.
#[derive(Debug, Clone, PartialEq)]
pub struct PositionedDesign {
    /// The analog setting (for the scenario's partition and `t_max`).
    pub analog: AnalogConfig,
    /// The positions it was designed at.
    pub positions: Vec<Polar>,
    /// The design record.
    pub info: DesignInfo,
}

/// Designs for the setup's partition at assumed positions `at`, with delays limited to
/// `t_design ≤ t_max` in the design (`0`: phase shifters only) and the setting returned for the
/// setup's `t_max`; starts from [`default_starts`] and keeps the best (docs/model.md §8).
pub fn design_at(
    setup: &Setup,
    t_design: f64,
    at: Vec<Polar>,
    objective: Objective,
    options: &DesignOptions,
) -> Result<PositionedDesign, DesignError> {
    let (sc, partition, max_delay_s) = (&setup.scenario, setup.partition, setup.max_delay_s);
    let ctx = setup.design_context(t_design, &at)?;
    let starts = default_starts(sc.ula(), &ctx, objective)?;
    let d = design_best_of(&ctx, objective, options, &starts)?;
    let analog = AnalogConfig::new(
        partition,
        d.analog.phases_rad().to_vec(),
        d.analog.delays_s().to_vec(),
        max_delay_s,
    )?;
    Ok(PositionedDesign { analog, positions: at, info: d.info })
}

/// A design on a planar array at explicit 3-D positions (docs/model.md §8, §10).
#[derive(Debug, Clone, PartialEq)]
pub struct PlanarPositionedDesign {
    /// The analog setting (for the scenario's partition and `t_max`).
    pub analog: AnalogConfig,
    /// The positions `(d, θ, φ)` it was designed at.
    pub positions: Vec<Spherical>,
    /// The design record.
    pub info: DesignInfo,
}

/// [`design_at`] on the planar scenario `sc` (docs/model.md §10): the context of
/// [`DesignContext::new_planar`] at `at` (three parameters per user when `N_z ≥ 2`), with the noise
/// variances of the scenario's SNR at `at`, from the starts of [`default_starts`] (foci with the
/// 3-D distances), keeping the best; `t_design ≤ max_delay_s` limits the delays in the design.
pub fn design_at_planar(
    sc: &PlanarScenario,
    partition: Partition,
    max_delay_s: f64,
    t_design: f64,
    at: Vec<Spherical>,
    objective: Objective,
    options: &DesignOptions,
) -> Result<PlanarPositionedDesign, DesignError> {
    let ctx = planar_context(sc, partition, max_delay_s, t_design, &at)?;
    let starts = default_starts(&sc.ura().row(), &ctx, objective)?;
    let d = design_best_of(&ctx, objective, options, &starts)?;
    let analog = AnalogConfig::new(
        partition,
        d.analog.phases_rad().to_vec(),
        d.analog.delays_s().to_vec(),
        max_delay_s,
    )?;
    Ok(PlanarPositionedDesign { analog, positions: at, info: d.info })
}

/// The planar design context at `at` with delays in `[0, t_design]` (`t_design ≤ max_delay_s`),
/// the noise variances of the scenario's SNR at `at` (docs/model.md §5, §10).
pub(crate) fn planar_context(
    sc: &PlanarScenario,
    partition: Partition,
    max_delay_s: f64,
    t_design: f64,
    at: &[Spherical],
) -> Result<DesignContext, DesignError> {
    if !(t_design.is_finite() && (0.0..=max_delay_s).contains(&t_design)) {
        return Err(DesignError::InvalidParameter {
            name: "design t_max",
            value: t_design,
            constraint: "must be in [0, t_max of the scenario]",
        });
    }
    let band = sc.band();
    let polar: Vec<Polar> = at.iter().map(|u| u.azimuthal()).collect();
    let nv = noise_variances(&band.frequencies_hz(), &polar, sc.snr());
    DesignContext::new_planar(sc.ura(), band, partition, t_design, at, &nv, sc.snapshots())
}
