//! `track`: the estimates per step of one realisation at −10 dB: Algorithm 1's AP steps with `Q`
//! at the true positions, and Algorithm 2's iterations (docs/model.md §6, §8, §9), and the claim C2.

use std::path::Path;

use beamfocus::{AlternatingParams, alternating_localization};
use hybrid_array::Combiner;
use nf_channel::{Polar, trial_rng};
use nfloc::NflocError;

use crate::claims::*;
use crate::experiment::{
    Experiment, Finished, Plan, Row, SchemeDef, SchemeId, Setting, Table, Unit, UnitContext, analog_for,
    per_scheme_units, plain_number, setup_at, sq_errors,
};
use crate::plot::{self, XAxis};
use crate::{ExperimentError, Figure};

scheme_ids! {
    /// The schemes of `track`, at −10 dB.
    pub enum TrackScheme {
        /// Algorithm 1 through the design at the true positions.
        Algorithm1 = "Algorithm 1 (Optimal)",
        /// Algorithm 2 from a random start.
        Algorithm2 = "Algorithm 2",
    }
}

/// The `track` figure: one unit per scheme, one realisation (trial 0).
pub struct Track;

impl Experiment for Track {
    fn figure(&self) -> Figure {
        Figure::Track
    }

    fn title(&self) -> &'static str {
        "Estimates per step (-10 dB)"
    }

    fn plan(&self, _quick: bool, _trials: Option<usize>) -> Plan {
        Plan {
            x_label: "step",
            x_axis: XAxis::Integer,
            y_label: "error [m]",
            xs: (0..=5).map(|i| i as f64).collect(),
            schemes: vec![
                SchemeDef::new(TrackScheme::Algorithm1, Setting::Optimal).at_snr(-10.0),
                SchemeDef::new(TrackScheme::Algorithm2, Setting::Alternating(None)).at_snr(-10.0),
            ],
            trials: 1,
        }
    }

    fn units(&self, plan: &Plan) -> Vec<Unit> {
        per_scheme_units(plan, 0..1)
    }

    fn run_unit(&self, cx: &UnitContext, unit: &Unit) -> Result<Vec<Row>, NflocError> {
        let def = &cx.plan.schemes[unit.scheme];
        let setup = setup_at(self, cx.base, cx.plan, unit.scheme, 0.0)?;
        let sc = &setup.scenario;
        let mut rng = trial_rng(cx.seed, 0);
        let steps: Vec<Vec<Polar>> = match def.setting {
            Setting::Alternating(_) => {
                let params = AlternatingParams { iterations: cx.plan.xs.len() - 1, ..Default::default() };
                alternating_localization(&setup, &params, &mut rng)?
                    .into_iter()
                    .map(|i| i.estimates)
                    .collect()
            }
            setting => {
                let a = analog_for(&setup, setting)?;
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
                    .take(cx.plan.xs.len())
                    .collect()
            }
        };
        Ok(steps
            .iter()
            .enumerate()
            .map(|(i, est)| {
                let mut r = Row::new(unit, i, vec![sq_errors(sc.users(), est)], [None; 3]);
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

    /// One row per step, scheme and user: `step, scheme, user, x_m, y_m, error_m`.
    fn table(&self, f: &Finished) -> Result<Table, ExperimentError> {
        let mut records = Vec::new();
        for r in &steps(f) {
            for (k, e) in estimates(r).iter().enumerate() {
                records.push(vec![
                    r.x.to_string(),
                    f.spec.schemes[r.scheme].clone(),
                    k.to_string(),
                    format!("{:e}", e[0]),
                    format!("{:e}", e[1]),
                    format!("{:e}", r.sq_err[0][k].sqrt()),
                ]);
            }
        }
        Ok(Table {
            header: vec!["step", "scheme", "user", "x_m", "y_m", "error_m"],
            records,
            summary: serde_json::Value::Null,
        })
    }

    fn plot(&self, f: &Finished, stem: &Path) -> Result<(), ExperimentError> {
        let setup = f.spec.config.setup()?;
        let truth: Vec<[f64; 2]> = setup
            .scenario
            .users()
            .iter()
            .map(|u| {
                let c = u.to_cartesian();
                [c.x_m, c.y_m]
            })
            .collect();
        plot::track(stem, self.title(), &steps(f), &f.spec.schemes, &truth)?;
        Ok(())
    }

    fn x_text(&self, x: f64) -> String {
        format!("step {}", plain_number(x))
    }

    fn claims(&self, cx: &mut Ctx) -> Vec<ClaimResult> {
        vec![claim_c2(cx)]
    }
}

/// The rows by scheme, then step.
fn steps<'a>(f: &'a Finished) -> Vec<&'a Row> {
    let mut rows: Vec<&Row> = f.rows().collect();
    rows.sort_by_key(|r| (r.scheme, r.x));
    rows
}

/// A row's estimates `[x, y]` per user, m (empty if the record holds none).
fn estimates(r: &Row) -> Vec<[f64; 2]> {
    r.extra.as_ref().and_then(|v| serde_json::from_value(v.clone()).ok()).unwrap_or_default()
}

const C2_WORDS: &str =
    "Algorithm 1 achieves a more accurate initial position estimate compared to Algorithm 2";

fn claim_c2(cx: &mut Ctx) -> ClaimResult {
    let f = Figure::Track;
    let threshold = "in the plotted realisation (−10 dB), the users' mean error at step 0: Algorithm 1 (Optimal Q) / Algorithm 2 (random start) < 1".to_string();
    let read = |p: &Path| -> Result<Vec<(f64, String, f64)>, ClaimsError> {
        let csv = read_csv(p, &["step", "scheme", "user", "error_m"])?;
        csv.records
            .iter()
            .map(|(l, r)| {
                Ok((
                    csv.required(*l, r, "step")?,
                    csv.cell(r, "scheme").to_string(),
                    csv.required(*l, r, "error_m")?,
                ))
            })
            .collect()
    };
    let t = match cx.load(f, read) {
        Loaded::Ok(t) => t,
        Loaded::Failed(why) => return unchecked("C2", f, C2_WORDS, threshold, why),
    };
    let mut err0 = |id: TrackScheme| -> Result<Estimate, String> {
        let s = id.label();
        let all: Vec<&(f64, String, f64)> = t.iter().filter(|r| r.1 == s).collect();
        if all.is_empty() {
            cx.problems.push(ClaimsError::MissingScheme { path: cx.path(f), scheme: s.into() });
            return Err(format!("no rows for \"{s}\" in track.csv"));
        }
        let v: Vec<f64> = all.iter().filter(|r| r.0 == 0.0).map(|r| r.2).collect();
        if v.is_empty() {
            return Err(format!("no step 0 for \"{s}\""));
        }
        Ok(Estimate { value: v.iter().sum::<f64>() / v.len() as f64, noise: Noise::OneRealisation })
    };
    let (a1, a2) = (err0(TrackScheme::Algorithm1), err0(TrackScheme::Algorithm2));
    let data = format!("step-0 mean error: Algorithm 1 {}, Algorithm 2 {}", pm(&a1, " m"), pm(&a2, " m"));
    ClaimResult {
        id: "C2",
        figure: f,
        words: C2_WORDS,
        threshold,
        checks: vec![check(
            "error(Algorithm 1) / error(Algorithm 2)".into(),
            "",
            Threshold::Below(1.0),
            ratio_of(&a1, &a2),
        )],
        data,
    }
}
