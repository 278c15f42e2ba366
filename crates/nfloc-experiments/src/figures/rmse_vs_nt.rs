//! `rmse-vs-nt`: the RMSE of Algorithm 1 against the TTDs per RF chain at −5 dB
//! (docs/model.md §9), and the claim C12.

use nfloc::{Config, NflocError};

use crate::Figure;
use crate::claims::*;
use crate::experiment::{
    Experiment, Plan, Row, SchemeDef, SchemeId, Setting, Unit, UnitContext, fixed_setting_unit,
    monte_carlo_trials, plain_number,
};
use crate::plot::XAxis;

scheme_ids! {
    /// The schemes of `rmse-vs-nt`, all at −5 dB.
    pub enum NtScheme {
        /// The paper-objective design at the true positions.
        Optimal = "Optimal",
        /// A fixed random setting.
        Random = "Random",
        /// Phase shifters only.
        PhaseOnly = "Phase-only",
    }
}

/// The `rmse-vs-nt` figure.
pub struct RmseVsNt;

impl Experiment for RmseVsNt {
    fn figure(&self) -> Figure {
        Figure::RmseVsNt
    }

    fn title(&self) -> &'static str {
        "RMSE vs TTDs per RF chain (-5 dB)"
    }

    fn plan(&self, quick: bool, trials: Option<usize>) -> Plan {
        let setting = |s: NtScheme| match s {
            NtScheme::Optimal => Setting::Optimal,
            NtScheme::Random => Setting::Random,
            NtScheme::PhaseOnly => Setting::PhaseOnly,
        };
        Plan {
            x_label: "TTDs per RF chain N_t",
            x_axis: XAxis::LogAtValues,
            y_label: "RMSE [m]",
            xs: if quick { vec![2.0, 8.0, 32.0] } else { vec![1.0, 2.0, 4.0, 8.0, 16.0, 32.0] },
            schemes: NtScheme::ALL.iter().map(|&s| SchemeDef::new(s, setting(s)).at_snr(-5.0)).collect(),
            trials: monte_carlo_trials(quick, trials),
        }
    }

    fn set_x(&self, config: &mut Config, x: f64) {
        config.hybrid.ttds_per_chain = x as usize;
    }

    fn run_unit(&self, cx: &UnitContext, unit: &Unit) -> Result<Vec<Row>, NflocError> {
        fixed_setting_unit(self, cx, unit)
    }

    fn x_text(&self, x: f64) -> String {
        format!("N_t = {}", plain_number(x))
    }

    fn claims(&self, cx: &mut Ctx) -> Vec<ClaimResult> {
        vec![claim_c12(cx)]
    }
}

const C12_WORDS: &str = "The proposed optimal scheme demonstrates improved performance with increasing N_t ... the performance of the random scheme and the phase-only scheme remains unaffected";

fn claim_c12(cx: &mut Ctx) -> ClaimResult {
    let f = Figure::RmseVsNt;
    let threshold = "RMSE at −5 dB: Optimal at the largest N_t / at the smallest < 1; Phase-only's largest / smallest RMSE across N_t ≤ 1.3".to_string();
    let t = match cx.load(f, read_tidy) {
        Loaded::Ok(t) => t,
        Loaded::Failed(why) => return unchecked("C12", f, C12_WORDS, threshold, why),
    };
    fn two(s: Result<Vec<&TidyRow>, String>) -> Result<Vec<&TidyRow>, String> {
        s.and_then(
            |v| if v.len() < 2 { Err(format!("\"{}\" has fewer than 2 N_t", v[0].scheme)) } else { Ok(v) },
        )
    }
    let (o, p) = (two(cx.series(f, &t, NtScheme::Optimal)), two(cx.series(f, &t, NtScheme::PhaseOnly)));
    let (opt_est, opt_q) = match &o {
        Ok(o) => {
            let (a, b) = (o[0], o[o.len() - 1]);
            (
                ratio_of(&rmse_of(f, b), &rmse_of(f, a)),
                format!("Optimal at {} / at {}", fmt_x(f, b.x), fmt_x(f, a.x)),
            )
        }
        Err(e) => (Err(e.clone()), "Optimal at the largest / at the smallest N_t".into()),
    };
    let (ps_est, ps_q) = match &p {
        Ok(p) => {
            let est: Result<Vec<(f64, Estimate)>, String> =
                p.iter().map(|r| rmse_of(f, r).map(|e| (r.x, e))).collect();
            match est {
                Ok(v) => {
                    // The largest (the last of equals) over the smallest (the first of equals):
                    // two distinct points even when the series is flat.
                    let hi = v.iter().copied().fold(v[0], |a, b| if b.1.value >= a.1.value { b } else { a });
                    let lo = v.iter().copied().fold(v[0], |a, b| if b.1.value < a.1.value { b } else { a });
                    (
                        finite_ratio(hi.1, lo.1),
                        format!("Phase-only at {} / at {}", fmt_x(f, hi.0), fmt_x(f, lo.0)),
                    )
                }
                Err(e) => (Err(e), "Phase-only largest / smallest".into()),
            }
        }
        Err(e) => (Err(e.clone()), "Phase-only largest / smallest".into()),
    };
    let series_text = |s: &Result<Vec<&TidyRow>, String>, name: &str| match s {
        Ok(v) => format!(
            "{name} {}",
            v.iter()
                .map(|r| format!("{} {}", fmt_x(f, r.x), pm(&rmse_of(f, r), " m")))
                .collect::<Vec<_>>()
                .join(", ")
        ),
        Err(_) => format!("{name} n/a"),
    };
    ClaimResult {
        id: "C12",
        figure: f,
        words: C12_WORDS,
        threshold,
        checks: vec![
            check(opt_q, "", Threshold::Below(1.0), opt_est),
            check(ps_q, "", Threshold::AtMost(1.3), ps_est),
        ],
        data: format!(
            "RMSE: {}; {}",
            series_text(&o, NtScheme::Optimal.label()),
            series_text(&p, NtScheme::PhaseOnly.label())
        ),
    }
}
