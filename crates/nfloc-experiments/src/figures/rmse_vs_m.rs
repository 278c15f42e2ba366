//! `rmse-vs-m`: the RMSE of Algorithm 1 against the number of subcarriers at −5 and −10 dB
//! (docs/model.md §9), and the claim C13.

use nfloc::{Config, NflocError};

use crate::Figure;
use crate::claims::*;
use crate::experiment::{
    Experiment, Plan, Row, SchemeDef, SchemeId, Setting, Unit, UnitContext, fixed_setting_unit,
    monte_carlo_trials, plain_number,
};
use crate::plot::XAxis;

scheme_ids! {
    /// The schemes of `rmse-vs-m`.
    pub enum MScheme {
        /// The optimal design at −5 dB.
        Optimal5 = "Optimal (-5 dB)",
        /// The optimal design at −10 dB.
        Optimal10 = "Optimal (-10 dB)",
        /// Phase shifters only at −5 dB.
        PhaseOnly5 = "Phase-only (-5 dB)",
    }
}

/// The `rmse-vs-m` figure.
pub struct RmseVsM;

impl Experiment for RmseVsM {
    fn figure(&self) -> Figure {
        Figure::RmseVsM
    }

    fn title(&self) -> &'static str {
        "RMSE vs number of subcarriers"
    }

    fn plan(&self, quick: bool, trials: Option<usize>) -> Plan {
        Plan {
            x_label: "subcarriers M",
            x_axis: XAxis::LogAtValues,
            y_label: "RMSE [m]",
            xs: if quick { vec![1.0, 4.0, 12.0] } else { vec![1.0, 2.0, 4.0, 8.0, 12.0, 16.0, 24.0] },
            schemes: vec![
                SchemeDef::new(MScheme::Optimal5, Setting::Optimal).at_snr(-5.0),
                SchemeDef::new(MScheme::Optimal10, Setting::Optimal).at_snr(-10.0),
                SchemeDef::new(MScheme::PhaseOnly5, Setting::PhaseOnly).at_snr(-5.0),
            ],
            trials: monte_carlo_trials(quick, trials),
        }
    }

    fn set_x(&self, config: &mut Config, x: f64) {
        config.band.subcarriers = x as usize;
    }

    fn max_subcarriers_on_x(&self, plan: &Plan) -> usize {
        plan.xs.iter().copied().fold(0.0, f64::max) as usize
    }

    fn run_unit(&self, cx: &UnitContext, unit: &Unit) -> Result<Vec<Row>, NflocError> {
        fixed_setting_unit(self, cx, unit)
    }

    fn x_text(&self, x: f64) -> String {
        format!("M = {}", plain_number(x))
    }

    fn claims(&self, cx: &mut Ctx) -> Vec<ClaimResult> {
        vec![claim_c13(cx)]
    }
}

const C13_WORDS: &str = "the performance of all schemes improves as the number of sub-carriers increases";

fn claim_c13(cx: &mut Ctx) -> ClaimResult {
    let f = Figure::RmseVsM;
    let threshold = "for each of Optimal (−5 dB), Optimal (−10 dB), Phase-only (−5 dB): RMSE at the largest M / at the smallest M (M = 1) < 1".to_string();
    let t = match cx.load(f, read_tidy) {
        Loaded::Ok(t) => t,
        Loaded::Failed(why) => return unchecked("C13", f, C13_WORDS, threshold, why),
    };
    let mut checks = Vec::new();
    let mut data = Vec::new();
    for &id in MScheme::ALL {
        let s = id.label();
        let c = match cx.series(f, &t, id) {
            Ok(v) if v.len() >= 2 => {
                let (a, b) = (v[0], v[v.len() - 1]);
                let (ra, rb) = (rmse_of(f, a), rmse_of(f, b));
                data.push(format!(
                    "{s} {} ({}) -> {} ({})",
                    pm(&ra, " m"),
                    fmt_x(f, a.x),
                    pm(&rb, " m"),
                    fmt_x(f, b.x)
                ));
                check(
                    format!("{s} at {} / at {}", fmt_x(f, b.x), fmt_x(f, a.x)),
                    "",
                    Threshold::Below(1.0),
                    ratio_of(&rb, &ra),
                )
            }
            Ok(_) => {
                check(s.to_string(), "", Threshold::Below(1.0), Err(format!("\"{s}\" has fewer than 2 M")))
            }
            Err(e) => check(s.to_string(), "", Threshold::Below(1.0), Err(e)),
        };
        checks.push(c);
    }
    ClaimResult {
        id: "C13",
        figure: f,
        words: C13_WORDS,
        threshold,
        checks,
        data: format!("RMSE: {}", data.join("; ")),
    }
}
