//! The experiments of the paper's figures (docs/model.md §9): their x values, schemes, and what one
//! unit of work computes.

use beamfocus::{
    AlternatingParams, AlternatingStart, DesignOptions, Objective, Scheme, alternating_localization,
    build_scheme,
};
use fim_crb::{Bound, NoiseReference, PilotModel, expected_fim, fisher_information, single_user_peb_map};
use hybrid_array::{AnalogConfig, Combiner};
use nf_channel::{Cartesian, Polar, Snr, trial_rng};

use super::{Figure, Row, Unit};
use crate::{Config, NflocError, Setup};

/// What a scheme of an experiment is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Kind {
    /// The paper-objective design at the true positions (`t_max` of the setup).
    Optimal,
    /// The same with `t_max = 0`.
    PhaseOnly,
    /// A fixed random setting (seed 1).
    Random,
    /// Algorithm 2 from a random start or a prior design.
    Alternating(Option<f64>),
    /// Algorithm 2 from a random start redesigning for the Conditional PEB (ours).
    AlternatingPeb,
}

/// One scheme: the paper's name, how the setup is changed, and what it is.
#[derive(Debug, Clone)]
pub(crate) struct SchemeDef {
    pub name: String,
    pub kind: Kind,
    /// Band override: `Some(1)` single carrier; narrowband is `bandwidth`.
    pub subcarriers: Option<usize>,
    pub bandwidth_hz: Option<f64>,
    pub snr_db: Option<f64>,
}

impl SchemeDef {
    fn new(name: &str, kind: Kind) -> Self {
        Self { name: name.into(), kind, subcarriers: None, bandwidth_hz: None, snr_db: None }
    }
}

/// The x values, schemes, axes and trial counts of a figure.
pub(crate) struct Plan {
    pub x_label: &'static str,
    pub x_log: bool,
    pub y_label: &'static str,
    pub xs: Vec<f64>,
    pub schemes: Vec<SchemeDef>,
    pub trials: usize,
}

/// Trials per unit of work: small enough that an interruption loses little, large enough that
/// the per-unit design is amortised.
pub(crate) const CHUNK: usize = 10;

/// Heatmap grid side (full run) and cell size: 200 × 200 cells of 0.1 m (docs/model.md §9); quick: 50 × 50.
pub(crate) fn heatmap_side(quick: bool) -> usize {
    if quick { 50 } else { 200 }
}

/// The heatmap's focal point: user 1 of Table I, (8 m, π/4).
pub(crate) const HEATMAP_FOCUS: Polar = Polar::new(8.0, std::f64::consts::FRAC_PI_4);

pub(crate) fn plan(fig: Figure, quick: bool, trials: Option<usize>) -> Plan {
    let mc = trials.unwrap_or(if quick { 20 } else { 500 });
    let snrs: Vec<f64> = if quick {
        vec![-20.0, -10.0, 0.0, 10.0, 20.0]
    } else {
        (0..11).map(|i| -20.0 + 5.0 * i as f64).collect()
    };
    let snr_schemes = || {
        let mut v = vec![
            SchemeDef::new("Optimal", Kind::Optimal),
            SchemeDef::new("Random", Kind::Random),
            SchemeDef::new("Phase-only", Kind::PhaseOnly),
            SchemeDef { subcarriers: Some(1), ..SchemeDef::new("Single-carrier", Kind::Optimal) },
            SchemeDef { bandwidth_hz: Some(300e6), ..SchemeDef::new("Optimal 2", Kind::Optimal) },
            SchemeDef { bandwidth_hz: Some(300e6), ..SchemeDef::new("Phase-only 2", Kind::PhaseOnly) },
        ];
        v.shrink_to_fit();
        v
    };
    match fig {
        Figure::CrbVsSnr => Plan {
            x_label: "SNR [dB]",
            x_log: false,
            y_label: "PEB [m]",
            xs: snrs,
            schemes: snr_schemes(),
            trials: 0,
        },
        Figure::RmseVsSnr => Plan {
            x_label: "SNR [dB]",
            x_log: false,
            y_label: "RMSE [m]",
            xs: snrs,
            schemes: snr_schemes(),
            trials: mc,
        },
        Figure::RmseVsNt => Plan {
            x_label: "TTDs per RF chain N_t",
            x_log: true,
            y_label: "RMSE [m]",
            xs: if quick { vec![2.0, 8.0, 32.0] } else { vec![1.0, 2.0, 4.0, 8.0, 16.0, 32.0] },
            schemes: vec![
                SchemeDef { snr_db: Some(-5.0), ..SchemeDef::new("Optimal", Kind::Optimal) },
                SchemeDef { snr_db: Some(-5.0), ..SchemeDef::new("Random", Kind::Random) },
                SchemeDef { snr_db: Some(-5.0), ..SchemeDef::new("Phase-only", Kind::PhaseOnly) },
            ],
            trials: mc,
        },
        Figure::RmseVsM => Plan {
            x_label: "subcarriers M",
            x_log: true,
            y_label: "RMSE [m]",
            xs: if quick { vec![1.0, 4.0, 12.0] } else { vec![1.0, 2.0, 4.0, 8.0, 12.0, 16.0, 24.0] },
            schemes: vec![
                SchemeDef { snr_db: Some(-5.0), ..SchemeDef::new("Optimal (-5 dB)", Kind::Optimal) },
                SchemeDef { snr_db: Some(-10.0), ..SchemeDef::new("Optimal (-10 dB)", Kind::Optimal) },
                SchemeDef { snr_db: Some(-5.0), ..SchemeDef::new("Phase-only (-5 dB)", Kind::PhaseOnly) },
            ],
            trials: mc,
        },
        Figure::Convergence => Plan {
            x_label: "iteration",
            x_log: false,
            y_label: "RMSE [m]",
            xs: (0..=if quick { 3 } else { 5 }).map(|i| i as f64).collect(),
            schemes: [
                ("Alternating", Kind::Alternating(None)),
                ("Alternating (sigma = 0 m)", Kind::Alternating(Some(0.0))),
                ("Alternating (sigma = 0.5 m)", Kind::Alternating(Some(0.5))),
                ("Alternating (sigma = 1 m)", Kind::Alternating(Some(1.0))),
                ("Alternating (ours: peb-conditional)", Kind::AlternatingPeb),
                ("Random", Kind::Random),
                ("Optimal", Kind::Optimal),
            ]
            .into_iter()
            .map(|(n, k)| SchemeDef { snr_db: Some(-5.0), ..SchemeDef::new(n, k) })
            .collect(),
            trials: if quick { trials.unwrap_or(10) } else { mc },
        },
        Figure::Track => Plan {
            x_label: "step",
            x_log: false,
            y_label: "error [m]",
            xs: (0..=5).map(|i| i as f64).collect(),
            schemes: vec![
                SchemeDef { snr_db: Some(-10.0), ..SchemeDef::new("Algorithm 1 (Optimal)", Kind::Optimal) },
                SchemeDef { snr_db: Some(-10.0), ..SchemeDef::new("Algorithm 2", Kind::Alternating(None)) },
            ],
            trials: 1,
        },
        Figure::Heatmap => {
            let side = heatmap_side(quick);
            Plan {
                x_label: "x [m]",
                x_log: false,
                y_label: "y [m]",
                xs: (0..side).map(|i| i as f64).collect(),
                schemes: vec![SchemeDef {
                    snr_db: Some(-10.0),
                    ..SchemeDef::new("Optimal (focal point)", Kind::Optimal)
                }],
                trials: 0,
            }
        }
    }
}

/// The units of a figure, in a fixed order.
pub(crate) fn units(fig: Figure, plan: &Plan) -> Vec<Unit> {
    let mut out = Vec::new();
    match fig {
        Figure::CrbVsSnr => {
            for s in 0..plan.schemes.len() {
                out.push(Unit { scheme: s, x: 0, trials: 0..0 });
            }
        }
        Figure::Heatmap => {
            for x in 0..plan.xs.len() {
                out.push(Unit { scheme: 0, x, trials: 0..0 });
            }
        }
        Figure::Track => {
            for s in 0..plan.schemes.len() {
                out.push(Unit { scheme: s, x: 0, trials: 0..1 });
            }
        }
        Figure::Convergence => {
            for s in 0..plan.schemes.len() {
                for lo in (0..plan.trials).step_by(CHUNK) {
                    out.push(Unit { scheme: s, x: 0, trials: lo..(lo + CHUNK).min(plan.trials) });
                }
            }
        }
        Figure::RmseVsSnr | Figure::RmseVsNt | Figure::RmseVsM => {
            for x in 0..plan.xs.len() {
                for s in 0..plan.schemes.len() {
                    for lo in (0..plan.trials).step_by(CHUNK) {
                        out.push(Unit { scheme: s, x, trials: lo..(lo + CHUNK).min(plan.trials) });
                    }
                }
            }
        }
    }
    out
}

/// The setup of scheme `s` at x value `x` of figure `fig`, from the base configuration.
pub(crate) fn setup_at(
    fig: Figure,
    base: &Config,
    plan: &Plan,
    s: usize,
    x: f64,
) -> Result<Setup, NflocError> {
    let mut c = base.clone();
    let def = &plan.schemes[s];
    if let Some(db) = def.snr_db {
        c.signal.snr_db = db;
    }
    if let Some(m) = def.subcarriers {
        c.band.subcarriers = m;
    }
    if let Some(b) = def.bandwidth_hz {
        c.band.bandwidth_hz = b;
    }
    match fig {
        Figure::CrbVsSnr | Figure::RmseVsSnr => c.signal.snr_db = x,
        Figure::RmseVsNt => c.hybrid.ttds_per_chain = x as usize,
        Figure::RmseVsM => c.band.subcarriers = x as usize,
        Figure::Heatmap => {
            c.users =
                vec![crate::UserConfig { range_m: HEATMAP_FOCUS.range_m, angle_rad: HEATMAP_FOCUS.angle_rad }]
        }
        _ => {}
    }
    c.setup()
}

/// The fixed analog setting of a non-alternating scheme.
pub(crate) fn analog_for(setup: &Setup, kind: Kind) -> Result<AnalogConfig, NflocError> {
    let o = DesignOptions::default();
    Ok(match kind {
        Kind::Optimal => build_scheme(&Scheme::Optimal, setup, Objective::Paper, &o)?.analog,
        Kind::PhaseOnly => build_scheme(&Scheme::PsOnly, setup, Objective::Paper, &o)?.analog,
        Kind::Random => build_scheme(&Scheme::Random { seed: 1 }, setup, Objective::Paper, &o)?.analog,
        Kind::Alternating(_) | Kind::AlternatingPeb => unreachable!("Algorithm 2 has no fixed setting"),
    })
}

/// User-averaged PEBs: KnownPilot, Conditional, and the paper-style CRB (KnownPilot, `L = 1`).
fn pebs(setup: &Setup, a: &AnalogConfig) -> [Option<f64>; 3] {
    let sc = &setup.scenario;
    let comb = Combiner::new(a, sc.band());
    let mean = |r: Result<fim_crb::FisherInfo, fim_crb::CrbError>| {
        r.and_then(|f| f.peb()).ok().map(|p| p.user_mean_m).filter(|v| v.is_finite())
    };
    [
        mean(expected_fim(sc, &comb, Bound::KnownPilot)),
        mean(expected_fim(sc, &comb, Bound::Conditional)),
        mean(fisher_information(sc, &comb, Bound::KnownPilot, PilotModel::Expected { snapshots: 1 })),
    ]
}

fn sq_errors(truth: &[Polar], est: &[Polar]) -> Vec<f64> {
    est.iter().zip(truth).map(|(e, u)| e.to_cartesian().distance_m(u.to_cartesian()).powi(2)).collect()
}

/// Runs one unit.
pub(crate) fn run_unit(
    fig: Figure,
    base: &Config,
    plan: &Plan,
    unit: &Unit,
    seed: u64,
    cache: &super::DesignCache,
) -> Result<Vec<Row>, NflocError> {
    let def = &plan.schemes[unit.scheme];
    let row = |x: usize, sq: Vec<Vec<f64>>, p: [Option<f64>; 3]| Row {
        x,
        scheme: unit.scheme,
        first_trial: unit.trials.start,
        sq_err: sq,
        peb_known_m: p[0],
        peb_conditional_m: p[1],
        peb_paper_style_m: p[2],
        trial_pebs: Vec::new(),
        extra: None,
    };
    match fig {
        Figure::CrbVsSnr => {
            let mut rows = Vec::new();
            for (xi, &x) in plan.xs.iter().enumerate() {
                let setup = setup_at(fig, base, plan, unit.scheme, x)?;
                let a = cache.get(xi, unit.scheme, || analog_for(&setup, def.kind))?;
                rows.push(row(xi, Vec::new(), pebs(&setup, &a)));
            }
            Ok(rows)
        }
        Figure::RmseVsSnr | Figure::RmseVsNt | Figure::RmseVsM => {
            let xi = unit.x;
            let setup = setup_at(fig, base, plan, unit.scheme, plan.xs[xi])?;
            let a = cache.get(xi, unit.scheme, || analog_for(&setup, def.kind))?;
            let sq = algorithm_1(&setup, &a, unit.trials.clone(), seed)?;
            Ok(vec![row(xi, sq, pebs(&setup, &a))])
        }
        Figure::Convergence => {
            let setup = setup_at(fig, base, plan, unit.scheme, 0.0)?;
            let iters = plan.xs.len();
            match def.kind {
                Kind::Alternating(_) | Kind::AlternatingPeb => {
                    let params = match def.kind {
                        Kind::Alternating(start) => AlternatingParams {
                            iterations: iters - 1,
                            start: start.map_or(AlternatingStart::Random, |sigma_m| {
                                AlternatingStart::Prior { sigma_m }
                            }),
                            ..Default::default()
                        },
                        _ => AlternatingParams {
                            iterations: iters - 1,
                            objective: Objective::PebConditional,
                            ..Default::default()
                        },
                    };
                    let mut per_iter: Vec<Vec<Vec<f64>>> = vec![Vec::new(); iters];
                    let mut pebs_it: Vec<Vec<[f64; 2]>> = vec![Vec::new(); iters];
                    for t in unit.trials.clone() {
                        let run = alternating_localization(&setup, &params, &mut trial_rng(seed, t as u64))?;
                        for (i, it) in run.iter().enumerate() {
                            per_iter[i].push(it.errors_m.iter().map(|e| e * e).collect());
                            pebs_it[i].push([it.peb_known_m, it.peb_conditional_m]);
                        }
                    }
                    // The setting differs per trial: keep every trial's bounds (averaged later).
                    Ok(per_iter
                        .into_iter()
                        .enumerate()
                        .map(|(i, sq)| Row { trial_pebs: pebs_it[i].clone(), ..row(i, sq, [None; 3]) })
                        .collect())
                }
                kind => {
                    // A fixed setting: Algorithm 1 once per trial, the same at every iteration.
                    let a = cache.get(0, unit.scheme, || analog_for(&setup, kind))?;
                    let sq = algorithm_1(&setup, &a, unit.trials.clone(), seed)?;
                    let p = pebs(&setup, &a);
                    Ok((0..iters).map(|i| row(i, sq.clone(), p)).collect())
                }
            }
        }
        Figure::Track => {
            let setup = setup_at(fig, base, plan, unit.scheme, 0.0)?;
            let sc = &setup.scenario;
            let mut rng = trial_rng(seed, 0);
            let steps: Vec<Vec<Polar>> = match def.kind {
                Kind::Alternating(_) => {
                    let params = AlternatingParams { iterations: plan.xs.len() - 1, ..Default::default() };
                    alternating_localization(&setup, &params, &mut rng)?
                        .into_iter()
                        .map(|i| i.estimates)
                        .collect()
                }
                kind => {
                    let a = analog_for(&setup, kind)?;
                    let comb = Combiner::new(&a, sc.band());
                    let obs = ap_mle::synthesize(sc, &comb, &mut rng);
                    let region = ap_mle::SearchRegion::default_for(sc.ula(), sc.band());
                    let mut loc = ap_mle::Localizer::new(sc.ula(), &comb, ap_mle::ApParams::default())?;
                    let (_, info) = loc.localize(sc.ula(), &comb, &obs, sc.users().len(), &region)?;
                    // Every AP step with all users placed (the initialisation's partial sets skipped).
                    info.steps
                        .iter()
                        .filter(|s| s.estimates.len() == sc.users().len())
                        .map(|s| ap_mle::montecarlo::match_users(sc.users(), &s.estimates))
                        .take(plan.xs.len())
                        .collect()
                }
            };
            Ok(steps
                .iter()
                .enumerate()
                .map(|(i, est)| {
                    let mut r = row(i, vec![sq_errors(sc.users(), est)], [None; 3]);
                    r.extra = Some(serde_json::json!(
                        est.iter()
                            .map(|p| {
                                let c = p.to_cartesian();
                                [c.x_m, c.y_m]
                            })
                            .collect::<Vec<_>>()
                    ));
                    r
                })
                .collect())
        }
        Figure::Heatmap => {
            let xi = unit.x;
            let setup = setup_at(fig, base, plan, 0, 0.0)?;
            let a = cache.get(0, 0, || analog_for(&setup, Kind::Optimal))?;
            let comb = Combiner::new(&a, setup.scenario.band());
            let side = plan.xs.len();
            let cell = 20.0 / side as f64;
            let x_m = (xi as f64 + 0.5) * cell;
            let pts: Vec<Cartesian> =
                (0..side).map(|j| Cartesian::new(x_m, -10.0 + (j as f64 + 0.5) * cell)).collect();
            let sc = &setup.scenario;
            let snr = Snr::from_db(sc.snr().db())?;
            let maps: Vec<Vec<f64>> = [Bound::KnownPilot, Bound::Conditional]
                .into_iter()
                .map(|b| {
                    single_user_peb_map(
                        sc.ula(),
                        &comb,
                        &pts,
                        b,
                        sc.snapshots(),
                        &NoiseReference::PerPoint(snr),
                    )
                })
                .collect::<Result<_, _>>()?;
            Ok((0..side)
                .map(|j| Row {
                    x: xi * side + j,
                    scheme: 0,
                    first_trial: 0,
                    sq_err: Vec::new(),
                    peb_known_m: Some(maps[0][j]).filter(|v| v.is_finite()),
                    peb_conditional_m: Some(maps[1][j]).filter(|v| v.is_finite()),
                    peb_paper_style_m: None,
                    trial_pebs: Vec::new(),
                    extra: None,
                })
                .collect())
        }
    }
}

/// Algorithm 1 through a fixed setting for the given trials: squared errors per trial and user.
fn algorithm_1(
    setup: &Setup,
    a: &AnalogConfig,
    trials: std::ops::Range<usize>,
    seed: u64,
) -> Result<Vec<Vec<f64>>, NflocError> {
    let sc = &setup.scenario;
    let comb = Combiner::new(a, sc.band());
    let region = ap_mle::SearchRegion::default_for(sc.ula(), sc.band());
    let mut loc = ap_mle::Localizer::new(sc.ula(), &comb, ap_mle::ApParams::default())?;
    trials
        .map(|t| {
            let o = ap_mle::montecarlo::run_trial(sc, &comb, &mut loc, &region, seed, t)?;
            Ok(sq_errors(sc.users(), &o.estimates))
        })
        .collect()
}
