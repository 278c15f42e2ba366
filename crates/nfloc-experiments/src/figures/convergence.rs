//! `convergence`: the RMSE per iteration of Algorithm 2 (random start, prior designs, and ours with
//! the Conditional PEB objective) beside the fixed Random and Optimal settings, −5 dB
//! (docs/model.md §8, §9), and the claims C3–C5.

use beamfocus::{AlternatingParams, AlternatingStart, DesignBound, Objective, alternating_localization};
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
        /// Algorithm 2 with robust redesigns (`robust-mean-peb-conditional`, ours, issue 17) from
        /// the robust design for `N(p, 0)`, i.e. at the true positions.
        Robust0 = "Alternating robust (sigma = 0 m)",
        /// The same from the robust design for `N(p̂, (0.5 m)² I)` around a draw 0.5 m off.
        Robust05 = "Alternating robust (sigma = 0.5 m)",
        /// The same from the robust design for `N(p̂, (1 m)² I)` around a draw 1 m off.
        Robust1 = "Alternating robust (sigma = 1 m)",
        /// The same from a random start.
        RobustRandom = "Alternating robust (random start)",
        /// The `peb-conditional` design at the true positions: the robust objective designed at
        /// the true positions (a point prior), the robust series' reference.
        OptimalPebConditional = "Optimal (peb-conditional)",
    }
}

/// Prior samples per user of the robust designs: the design-time budget's 16
/// (`beamfocus::DEFAULT_PRIOR_SAMPLES`), 4 with `--quick` (docs/decisions.md: `--quick` is a smoke
/// run for CI and must stay cheap; docs/design.md "Robust objectives" has the trade-off).
pub fn prior_samples(quick: bool) -> usize {
    if quick { QUICK_PRIOR_SAMPLES } else { beamfocus::DEFAULT_PRIOR_SAMPLES }
}

/// Prior samples per user of the robust designs of a `--quick` run.
pub const QUICK_PRIOR_SAMPLES: usize = 4;

impl ConvergenceScheme {
    /// The robust Alternating series (ours), in table order.
    pub const ROBUST: [ConvergenceScheme; 4] = [
        ConvergenceScheme::Robust0,
        ConvergenceScheme::Robust05,
        ConvergenceScheme::Robust1,
        ConvergenceScheme::RobustRandom,
    ];

    /// The scheme's setting (`samples`: prior samples per user of the robust designs).
    pub fn setting(self, samples: usize) -> Setting {
        let robust = |sigma_m| Setting::AlternatingRobust { sigma_m, samples };
        match self {
            ConvergenceScheme::Alternating => Setting::Alternating(None),
            ConvergenceScheme::Prior0 => Setting::Alternating(Some(0.0)),
            ConvergenceScheme::Prior05 => Setting::Alternating(Some(0.5)),
            ConvergenceScheme::Prior1 => Setting::Alternating(Some(1.0)),
            ConvergenceScheme::OursPebConditional => Setting::AlternatingPeb,
            ConvergenceScheme::Random => Setting::Random,
            ConvergenceScheme::Optimal => Setting::Optimal,
            ConvergenceScheme::Robust0 => robust(Some(0.0)),
            ConvergenceScheme::Robust05 => robust(Some(0.5)),
            ConvergenceScheme::Robust1 => robust(Some(1.0)),
            ConvergenceScheme::RobustRandom => robust(None),
            ConvergenceScheme::OptimalPebConditional => Setting::OptimalPebConditional,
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
                .map(|&s| SchemeDef::new(s, s.setting(prior_samples(quick))).at_snr(-5.0))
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
            Setting::AlternatingRobust { sigma_m, samples } => AlternatingParams {
                iterations: iters - 1,
                objective: Objective::RobustMeanPeb(DesignBound::Conditional),
                start: sigma_m
                    .map_or(AlternatingStart::Random, |sigma_m| AlternatingStart::Prior { sigma_m }),
                prior_samples: samples,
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

    /// The paper's Algorithm 2 series (with Optimal and Random for reference), the robust series
    /// (ours, with the peb-conditional Alternating and both designs at the true positions), the
    /// paper's fixed settings with their bounds, and the robust series' reference
    /// (`Optimal (peb-conditional)`) with its bounds.
    fn panels(&self, plan: &Plan, t: &[TableRow]) -> Vec<Panel> {
        use ConvergenceScheme as C;
        let names: Vec<&str> = plan.schemes.iter().map(|s| s.name).collect();
        // Only the schemes of the plan (a table written before a scheme existed lacks it).
        let pick = |ids: &[C]| -> Vec<Series> {
            ids.iter().filter(|c| names.contains(&c.label())).map(|c| Series::rmse(c.label(), t)).collect()
        };
        let paper = pick(&[
            C::Alternating,
            C::Prior0,
            C::Prior05,
            C::Prior1,
            C::OursPebConditional,
            C::Optimal,
            C::Random,
        ]);
        let robust = pick(&[
            C::Robust0,
            C::Robust05,
            C::Robust1,
            C::RobustRandom,
            C::OursPebConditional,
            C::OptimalPebConditional,
            C::Optimal,
            C::Random,
        ]);
        let with_bounds = |ids: &[C]| -> Vec<Series> {
            let mut out = Vec::new();
            for c in ids.iter().filter(|c| names.contains(&c.label())) {
                let s = c.label();
                out.push(Series::rmse(s, t));
                for b in [BoundKind::Conditional, BoundKind::KnownPilot] {
                    out.push(Series::bound(s, b, format!("{s}: {}", b.name()), t));
                }
            }
            out
        };
        // Four panels, so that the legend has the full height beside them (12 schemes).
        vec![
            Panel { caption: Some("Algorithm 2 (Optimal, Random for reference)".into()), series: paper },
            Panel { caption: Some("Robust Algorithm 2 (ours)".into()), series: robust },
            Panel {
                caption: Some("Fixed settings and their bounds".into()),
                series: with_bounds(&[C::Random, C::Optimal]),
            },
            Panel {
                caption: Some("The robust series' reference and its bounds".into()),
                series: with_bounds(&[C::OptimalPebConditional]),
            },
        ]
    }

    fn x_text(&self, x: f64) -> String {
        format!("iteration {}", plain_number(x))
    }

    fn claims(&self, cx: &mut Ctx) -> Vec<ClaimResult> {
        let mut out = claims_convergence(cx);
        out.extend(claims_ours(cx));
        out.extend(claims_issue_17(cx));
        out
    }
}

const C3_WORDS: &str = "the RMSE of the proposed alternate scheme gradually converges from the level of the random scheme towards close to that of the optimal scheme";

const C4_WORDS: &str = "Once the initial error is small enough, e.g., 0.5 m, it can achieve the almost same performance as the optimal scheme";

const C5_WORDS: &str = "the localization accuracy has been improved from decimeter level to centimeter level";

/// C3, C4 and C5 read on one pair of Algorithm 2 series: `start` (C3, C5: from the random start)
/// and `s05` (C4: from a prior error of σ = 0.5 m), against the paper's Random and Optimal.
struct C3To5 {
    /// The ids of the three claims.
    ids: [&'static str; 3],
    /// Their thresholds, in words.
    thresholds: [String; 3],
    /// The series of C3 and C5.
    start: ConvergenceScheme,
    /// Its name in the checks: `NAME (iteration 0)`, or `NAME, iteration 0)` inside its own
    /// closing parenthesis.
    start_in_check: &'static str,
    /// The series of C4.
    s05: ConvergenceScheme,
    /// Its name in the check, before `(sigma = 0.5 m, …)`.
    s05_in_check: &'static str,
    /// A further reference printed in the data line (ours: Optimal (peb-conditional)).
    reference: Option<ConvergenceScheme>,
}

fn claims_c3_to_c5(cx: &mut Ctx, c: C3To5) -> Vec<ClaimResult> {
    use ConvergenceScheme as C;
    let f = Figure::Convergence;
    let [t3, t4, t5] = c.thresholds;
    let t = match cx.load(f, read_tidy) {
        Loaded::Ok(t) => t,
        Loaded::Failed(why) => {
            return vec![
                unchecked(c.ids[0], f, C3_WORDS, t3, why.clone()),
                unchecked(c.ids[1], f, C4_WORDS, t4, why.clone()),
                unchecked(c.ids[2], f, C5_WORDS, t5, why),
            ];
        }
    };
    let alt = cx.series(f, &t, c.start);
    let rnd = cx.series(f, &t, C::Random);
    let opt = cx.series(f, &t, C::Optimal);
    let s05 = cx.series(f, &t, c.s05);
    let reference = c.reference.map(|r| (r, cx.series(f, &t, r)));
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
    let reference = reference
        .map(|(id, series)| format!("; {} {}", id.label(), pm(&first(&series), " m")))
        .unwrap_or_default();
    let data = format!(
        "RMSE: {} {} (iteration 0) -> {} ({last_x}); Random {}; Optimal {}{reference}; {} {} ({last_x})",
        c.start.label(),
        pm(&a0, " m"),
        pm(&an, " m"),
        pm(&r, " m"),
        pm(&o, " m"),
        c.s05.label(),
        pm(&s, " m")
    );
    let (start, s05) = (c.start_in_check, c.s05_in_check);
    let inside = |name: &str, what: &str| -> String {
        match name.strip_suffix(')') {
            Some(open) => format!("{open}, {what})"),
            None => format!("{name} ({what})"),
        }
    };
    vec![
        ClaimResult {
            id: c.ids[0],
            figure: f,
            words: C3_WORDS,
            threshold: t3,
            checks: vec![
                check(
                    format!("{} / Random", inside(start, "iteration 0")),
                    "",
                    Threshold::Within(0.5, 2.0),
                    ratio_of(&a0, &r),
                ),
                check(
                    format!("{} / Optimal", inside(start, &last_x)),
                    "",
                    Threshold::AtMost(1.5),
                    ratio_of(&an, &o),
                ),
            ],
            data: data.clone(),
        },
        ClaimResult {
            id: c.ids[1],
            figure: f,
            words: C4_WORDS,
            threshold: t4,
            checks: vec![check(
                format!("{} / Optimal", inside(s05, &format!("sigma = 0.5 m, {last_x}"))),
                "",
                Threshold::AtMost(1.2),
                ratio_of(&s, &o),
            )],
            data: data.clone(),
        },
        ClaimResult {
            id: c.ids[2],
            figure: f,
            words: C5_WORDS,
            threshold: t5,
            checks: vec![
                check(format!("RMSE({start}, iteration 0)"), " m", Threshold::AtLeast(0.1), a0),
                check(format!("RMSE({start}, {last_x})"), " m", Threshold::Below(0.1), an),
            ],
            data,
        },
    ]
}

/// The paper's C3, C4 and C5 on the paper's Alternating series.
fn claims_convergence(cx: &mut Ctx) -> Vec<ClaimResult> {
    let t3 = "RMSE (docs/model.md §9) at −5 dB: Alternating at iteration 0 / Random in [0.5, 2], and Alternating at the last iteration / Optimal ≤ 1.5".to_string();
    let t4 = "RMSE at −5 dB: Alternating (sigma = 0.5 m) at the last iteration / Optimal ≤ 1.2".to_string();
    let t5 = "RMSE of Alternating at −5 dB: iteration 0 ≥ 0.1 m and the last iteration < 0.1 m".to_string();
    claims_c3_to_c5(
        cx,
        C3To5 {
            ids: ["C3", "C4", "C5"],
            thresholds: [t3, t4, t5],
            start: ConvergenceScheme::Alternating,
            start_in_check: "Alternating",
            s05: ConvergenceScheme::Prior05,
            s05_in_check: "Alternating",
            reference: None,
        },
    )
}

/// The row of a series at iteration `it`.
fn at_iteration(f: Figure, s: &Result<Vec<&TidyRow>, String>, it: usize) -> Result<Estimate, String> {
    let s = s.as_ref().map_err(Clone::clone)?;
    let row = s.iter().find(|r| r.x == it as f64).ok_or_else(|| {
        format!("\"{}\" has no iteration {it} (its last is {})", s[0].scheme, fmt_x(f, s[s.len() - 1].x))
    })?;
    rmse_of(f, row)
}

/// C3, C4 and C5 read again with the robust Alternating (ours) in place of the paper's: the
/// paper's thresholds, the robust random start for C3 and C5, the robust σ = 0.5 m start for C4
/// (docs/claims.md, "C3, C4, C5 read again (ours)").
fn claims_ours(cx: &mut Ctx) -> Vec<ClaimResult> {
    let t3 = "as C3, with Alternating robust (random start): its iteration 0 / Random in [0.5, 2], its last iteration / Optimal ≤ 1.5".to_string();
    let t4 = "as C4, with Alternating robust (sigma = 0.5 m): its last iteration / Optimal ≤ 1.2".to_string();
    let t5 =
        "as C5, with Alternating robust (random start): iteration 0 ≥ 0.1 m and the last iteration < 0.1 m"
            .to_string();
    claims_c3_to_c5(
        cx,
        C3To5 {
            ids: ["C3o", "C4o", "C5o"],
            thresholds: [t3, t4, t5],
            start: ConvergenceScheme::RobustRandom,
            start_in_check: "Alternating robust (random start)",
            s05: ConvergenceScheme::Robust05,
            s05_in_check: "Alternating robust",
            reference: Some(ConvergenceScheme::OptimalPebConditional),
        },
    )
}

const I17A_WORDS: &str = "(issue 17, not the paper) With the robust objective, the start sigma in {0.5, 1} m and a random start all reach, by iteration 4, an RMSE <= 1.2x that of the same objective designed at the true positions";

const I17B_WORDS: &str =
    "(issue 17, not the paper) They stay there: no iteration after that is more than 5 % worse";

/// The iteration by which issue 17's robust starts must have converged.
const I17_ITERATION: usize = 4;

/// Issue 17's targets for the robust Alternating (docs/claims.md, "Issue 17: robust Algorithm 2"):
/// I17a, each of the σ = 0.5 m, σ = 1 m and random starts at iteration 4 / Optimal
/// (peb-conditional) ≤ 1.2; I17b, each later iteration / iteration 4 ≤ 1.05.
fn claims_issue_17(cx: &mut Ctx) -> Vec<ClaimResult> {
    use ConvergenceScheme as C;
    let f = Figure::Convergence;
    let it = I17_ITERATION;
    let ta = format!(
        "RMSE at −5 dB: each of Alternating robust (sigma = 0.5 m / 1 m / random start) at iteration {it} / Optimal (peb-conditional) ≤ 1.2"
    );
    let tb = format!(
        "RMSE at −5 dB: each of the same three at every iteration after {it} / itself at iteration {it} ≤ 1.05"
    );
    let t = match cx.load(f, read_tidy) {
        Loaded::Ok(t) => t,
        Loaded::Failed(why) => {
            return vec![
                unchecked("I17a", f, I17A_WORDS, ta, why.clone()),
                unchecked("I17b", f, I17B_WORDS, tb, why),
            ];
        }
    };
    let reference = cx.series(f, &t, C::OptimalPebConditional);
    let op = reference.as_ref().map_err(Clone::clone).and_then(|s| rmse_of(f, s[0]));
    let mut checks_a = Vec::new();
    let mut checks_b = Vec::new();
    let mut data = vec![format!("Optimal (peb-conditional) {}", pm(&op, " m"))];
    for c in [C::Robust05, C::Robust1, C::RobustRandom] {
        let s = cx.series(f, &t, c);
        let v = at_iteration(f, &s, it);
        checks_a.push(check(
            format!("{} (iteration {it}) / Optimal (peb-conditional)", c.label()),
            "",
            Threshold::AtMost(1.2),
            ratio_of(&v, &op),
        ));
        let later: Vec<usize> = match &s {
            Ok(rows) => rows.iter().map(|r| r.x).filter(|&x| x > it as f64).map(|x| x as usize).collect(),
            Err(_) => Vec::new(),
        };
        if later.is_empty() {
            let why = match (&s, &v) {
                (Err(e), _) | (_, Err(e)) => e.clone(),
                _ => format!("\"{}\" has no iteration after {it}", c.label()),
            };
            checks_b.push(check(
                format!("{} (after iteration {it}) / iteration {it}", c.label()),
                "",
                Threshold::AtMost(1.05),
                Err(why),
            ));
        }
        for j in later {
            checks_b.push(check(
                format!("{} (iteration {j}) / iteration {it}", c.label()),
                "",
                Threshold::AtMost(1.05),
                ratio_of(&at_iteration(f, &s, j), &v),
            ));
        }
        let cells = match &s {
            Ok(rows) => rows.iter().map(|r| pm(&rmse_of(f, r), "")).collect::<Vec<_>>().join(", "),
            Err(_) => "n/a".into(),
        };
        data.push(format!("{} per iteration: {cells} m", c.label()));
    }
    let data = format!("RMSE: {}", data.join("; "));
    vec![
        ClaimResult {
            id: "I17a",
            figure: f,
            words: I17A_WORDS,
            threshold: ta,
            checks: checks_a,
            data: data.clone(),
        },
        ClaimResult { id: "I17b", figure: f, words: I17B_WORDS, threshold: tb, checks: checks_b, data },
    ]
}
