//! `convergence`: the RMSE per iteration of Algorithm 2 (random start, prior designs, and ours with
//! the Conditional PEB objective) beside the fixed Random and Optimal settings, −5 dB
//! (docs/model.md §8, §9), and the claims C3–C5.

use beamfocus::{AlternatingParams, AlternatingStart, Objective, alternating_localization};
use nf_channel::trial_rng;
use nfloc::NflocError;

use crate::Figure;
use crate::claims::*;
use crate::engine::TableRow;
use crate::experiment::{
    CHUNK, Experiment, Plan, Row, SchemeDef, SchemeId, Setting, Unit, UnitContext, algorithm_1, analog_for,
    monte_carlo_trials, pebs, plain_number, setup_at,
};
use crate::plot::{BoundKind, Panel, Series, XAxis};

scheme_ids! {
    /// The schemes of `convergence`, all at −5 dB.
    pub enum ConvergenceScheme {
        /// Algorithm 2 from a random start (the paper's).
        Alternating = "Alternating",
        /// Algorithm 2 from the design at the true positions.
        Prior0 = "Alternating (sigma = 0 m)",
        /// Algorithm 2 from a design at positions 0.5 m off.
        Prior05 = "Alternating (sigma = 0.5 m)",
        /// Algorithm 2 from a design at positions 1 m off.
        Prior1 = "Alternating (sigma = 1 m)",
        /// Algorithm 2 from a random start redesigning for the Conditional PEB (ours).
        OursPebConditional = "Alternating (ours: peb-conditional)",
        /// The fixed random setting.
        Random = "Random",
        /// The design at the true positions.
        Optimal = "Optimal",
    }
}

impl ConvergenceScheme {
    /// The scheme's setting.
    pub fn setting(self) -> Setting {
        match self {
            ConvergenceScheme::Alternating => Setting::Alternating(None),
            ConvergenceScheme::Prior0 => Setting::Alternating(Some(0.0)),
            ConvergenceScheme::Prior05 => Setting::Alternating(Some(0.5)),
            ConvergenceScheme::Prior1 => Setting::Alternating(Some(1.0)),
            ConvergenceScheme::OursPebConditional => Setting::AlternatingPeb,
            ConvergenceScheme::Random => Setting::Random,
            ConvergenceScheme::Optimal => Setting::Optimal,
        }
    }
}

/// The `convergence` figure: one unit per scheme and block of trials, every iteration.
pub struct Convergence;

impl Experiment for Convergence {
    fn figure(&self) -> Figure {
        Figure::Convergence
    }

    fn title(&self) -> &'static str {
        "RMSE per iteration of Algorithm 2 (-5 dB)"
    }

    fn plan(&self, quick: bool, trials: Option<usize>) -> Plan {
        Plan {
            x_label: "iteration",
            x_axis: XAxis::Integer,
            y_label: "RMSE [m]",
            xs: (0..=if quick { 3 } else { 5 }).map(|i| i as f64).collect(),
            schemes: ConvergenceScheme::ALL
                .iter()
                .map(|&s| SchemeDef::new(s, s.setting()).at_snr(-5.0))
                .collect(),
            trials: if quick { trials.unwrap_or(10) } else { monte_carlo_trials(quick, trials) },
        }
    }

    fn units(&self, plan: &Plan) -> Vec<Unit> {
        let mut out = Vec::new();
        for s in 0..plan.schemes.len() {
            for lo in (0..plan.trials).step_by(CHUNK) {
                out.push(Unit { scheme: s, x: 0, trials: lo..(lo + CHUNK).min(plan.trials) });
            }
        }
        out
    }

    fn run_unit(&self, cx: &UnitContext, unit: &Unit) -> Result<Vec<Row>, NflocError> {
        let def = &cx.plan.schemes[unit.scheme];
        let setup = setup_at(self, cx.base, cx.plan, unit.scheme, 0.0)?;
        let iters = cx.plan.xs.len();
        let params = match def.setting {
            Setting::Alternating(start) => AlternatingParams {
                iterations: iters - 1,
                start: start.map_or(AlternatingStart::Random, |sigma_m| AlternatingStart::Prior { sigma_m }),
                ..Default::default()
            },
            Setting::AlternatingPeb => AlternatingParams {
                iterations: iters - 1,
                objective: Objective::PebConditional,
                ..Default::default()
            },
            fixed => {
                // A fixed setting: Algorithm 1 once per trial, the same at every iteration.
                let a = cx.cache.get(0, unit.scheme, || analog_for(&setup, fixed))?;
                let sq = algorithm_1(&setup, &a, unit.trials.clone(), cx.seed)?;
                let p = pebs(&setup, &a);
                return Ok((0..iters).map(|i| Row::new(unit, i, sq.clone(), p)).collect());
            }
        };
        let mut per_iter: Vec<Vec<Vec<f64>>> = vec![Vec::new(); iters];
        let mut pebs_it: Vec<Vec<[f64; 2]>> = vec![Vec::new(); iters];
        for t in unit.trials.clone() {
            let run = alternating_localization(&setup, &params, &mut trial_rng(cx.seed, t as u64))?;
            for (i, it) in run.iter().enumerate() {
                per_iter[i].push(it.errors_m.iter().map(|e| e * e).collect());
                pebs_it[i].push([it.peb_known_m, it.peb_conditional_m]);
            }
        }
        // The setting differs per trial: keep every trial's bounds (averaged by the table).
        Ok(per_iter
            .into_iter()
            .enumerate()
            .map(|(i, sq)| Row { trial_pebs: pebs_it[i].clone(), ..Row::new(unit, i, sq, [None; 3]) })
            .collect())
    }

    /// Algorithm 2's series (with Optimal and Random for reference), and the fixed settings with
    /// their bounds.
    fn panels(&self, plan: &Plan, t: &[TableRow]) -> Vec<Panel> {
        let fixed = |s: &str| ConvergenceScheme::ALL.iter().any(|c| c.label() == s && c.setting().is_fixed());
        let names: Vec<&str> = plan.schemes.iter().map(|s| s.name).collect();
        let mut alt: Vec<Series> = names.iter().filter(|s| !fixed(s)).map(|s| Series::rmse(s, t)).collect();
        let mut refs = Vec::new();
        for s in names.iter().filter(|s| fixed(s)) {
            alt.push(Series::rmse(s, t));
            refs.push(Series::rmse(s, t));
            for b in [BoundKind::Conditional, BoundKind::KnownPilot] {
                refs.push(Series::bound(s, b, format!("{s}: {}", b.name()), t));
            }
        }
        vec![
            Panel { caption: Some("Algorithm 2 (Optimal, Random for reference)".into()), series: alt },
            Panel { caption: Some("Fixed settings and their bounds".into()), series: refs },
        ]
    }

    fn x_text(&self, x: f64) -> String {
        format!("iteration {}", plain_number(x))
    }

    fn claims(&self, cx: &mut Ctx) -> Vec<ClaimResult> {
        claims_convergence(cx)
    }
}

const C3_WORDS: &str = "the RMSE of the proposed alternate scheme gradually converges from the level of the random scheme towards close to that of the optimal scheme";

const C4_WORDS: &str = "Once the initial error is small enough, e.g., 0.5 m, it can achieve the almost same performance as the optimal scheme";

const C5_WORDS: &str = "the localization accuracy has been improved from decimeter level to centimeter level";

fn claims_convergence(cx: &mut Ctx) -> Vec<ClaimResult> {
    let f = Figure::Convergence;
    let t3 = "RMSE (docs/model.md §9) at −5 dB: Alternating at iteration 0 / Random in [0.5, 2], and Alternating at the last iteration / Optimal ≤ 1.5".to_string();
    let t4 = "RMSE at −5 dB: Alternating (sigma = 0.5 m) at the last iteration / Optimal ≤ 1.2".to_string();
    let t5 = "RMSE of Alternating at −5 dB: iteration 0 ≥ 0.1 m and the last iteration < 0.1 m".to_string();
    let t = match cx.load(f, read_tidy) {
        Loaded::Ok(t) => t,
        Loaded::Failed(why) => {
            return vec![
                unchecked("C3", f, C3_WORDS, t3, why.clone()),
                unchecked("C4", f, C4_WORDS, t4, why.clone()),
                unchecked("C5", f, C5_WORDS, t5, why),
            ];
        }
    };
    let alt = cx.series(f, &t, ConvergenceScheme::Alternating);
    let rnd = cx.series(f, &t, ConvergenceScheme::Random);
    let opt = cx.series(f, &t, ConvergenceScheme::Optimal);
    let s05 = cx.series(f, &t, ConvergenceScheme::Prior05);
    // Random and Optimal do not iterate: their value at iteration 0 is the reference.
    let first = |s: &Result<Vec<&TidyRow>, String>| -> Result<Estimate, String> {
        let s = s.as_ref().map_err(Clone::clone)?;
        rmse_of(f, s[0])
    };
    let last = |s: &Result<Vec<&TidyRow>, String>| -> Result<Estimate, String> {
        let s = s.as_ref().map_err(Clone::clone)?;
        if s.len() < 2 {
            return Err(format!("\"{}\" has fewer than 2 iterations", s[0].scheme));
        }
        rmse_of(f, s[s.len() - 1])
    };
    let last_x =
        alt.as_ref().ok().map(|s| fmt_x(f, s[s.len() - 1].x)).unwrap_or_else(|| "the last iteration".into());
    let (a0, an, r, o, s) = (first(&alt), last(&alt), first(&rnd), first(&opt), last(&s05));
    let data = format!(
        "RMSE: Alternating {} (iteration 0) -> {} ({last_x}); Random {}; Optimal {}; Alternating (sigma = 0.5 m) {} ({last_x})",
        pm(&a0, " m"),
        pm(&an, " m"),
        pm(&r, " m"),
        pm(&o, " m"),
        pm(&s, " m")
    );
    vec![
        ClaimResult {
            id: "C3",
            figure: f,
            words: C3_WORDS,
            threshold: t3,
            checks: vec![
                check(
                    "Alternating (iteration 0) / Random".into(),
                    "",
                    Threshold::Within(0.5, 2.0),
                    ratio_of(&a0, &r),
                ),
                check(
                    format!("Alternating ({last_x}) / Optimal"),
                    "",
                    Threshold::AtMost(1.5),
                    ratio_of(&an, &o),
                ),
            ],
            data: data.clone(),
        },
        ClaimResult {
            id: "C4",
            figure: f,
            words: C4_WORDS,
            threshold: t4,
            checks: vec![check(
                format!("Alternating (sigma = 0.5 m, {last_x}) / Optimal"),
                "",
                Threshold::AtMost(1.2),
                ratio_of(&s, &o),
            )],
            data: data.clone(),
        },
        ClaimResult {
            id: "C5",
            figure: f,
            words: C5_WORDS,
            threshold: t5,
            checks: vec![
                check("RMSE(Alternating, iteration 0)".into(), " m", Threshold::AtLeast(0.1), a0),
                check(format!("RMSE(Alternating, {last_x})"), " m", Threshold::Below(0.1), an),
            ],
            data,
        },
    ]
}
