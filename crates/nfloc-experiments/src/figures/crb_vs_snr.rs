//! `crb-vs-snr`: the bounds of the paper's six schemes against SNR (docs/model.md §7, §9, §11:
//! KnownPilot, PilotGain, PilotClock, Conditional and the paper-style CRB), and the claim C11
//! (read with `rmse-vs-snr`).

use nfloc::{Config, NflocError};

use super::rmse_vs_snr::{SnrScheme, snr_points, snr_text};
use crate::Figure;
use crate::claims::*;
use crate::engine::TableRow;
use crate::experiment::{
    Experiment, Plan, Row, SchemeId, Unit, UnitContext, analog_for, pebs, per_scheme_units, setup_at,
};
use crate::plot::{BoundKind, Panel, Series, XAxis};

/// The `crb-vs-snr` figure: one unit per scheme, every SNR, no Monte Carlo.
pub struct CrbVsSnr;

impl Experiment for CrbVsSnr {
    fn figure(&self) -> Figure {
        Figure::CrbVsSnr
    }

    fn title(&self) -> &'static str {
        "Position error bounds vs SNR (user-averaged)"
    }

    fn plan(&self, quick: bool, _trials: Option<usize>) -> Plan {
        Plan {
            x_label: "SNR [dB]",
            x_axis: XAxis::Linear,
            y_label: "PEB [m]",
            xs: snr_points(quick),
            schemes: SnrScheme::ALL.iter().map(|s| s.def()).collect(),
            trials: 0,
        }
    }

    fn units(&self, plan: &Plan) -> Vec<Unit> {
        per_scheme_units(plan, 0..0)
    }

    fn set_x(&self, config: &mut Config, x: f64) {
        config.signal.snr_db = x;
    }

    fn run_unit(&self, cx: &UnitContext, unit: &Unit) -> Result<Vec<Row>, NflocError> {
        let def = &cx.plan.schemes[unit.scheme];
        let mut rows = Vec::new();
        for (xi, &x) in cx.plan.xs.iter().enumerate() {
            let setup = setup_at(self, cx.base, cx.plan, unit.scheme, x)?;
            let a = cx.cache.get(xi, unit.scheme, || analog_for(&setup, def.setting))?;
            rows.push(Row::new(unit, xi, Vec::new(), pebs(&setup, &a)));
        }
        Ok(rows)
    }

    /// One panel per bound (the ladder of docs/model.md §11 tightest first, then the paper-style
    /// CRB), every scheme in each.
    fn panels(&self, plan: &Plan, t: &[TableRow]) -> Vec<Panel> {
        BoundKind::ALL
            .iter()
            .map(|&b| Panel {
                caption: Some(match b {
                    BoundKind::Conditional => "Conditional PEB".to_string(),
                    BoundKind::KnownPilot => "KnownPilot PEB".to_string(),
                    BoundKind::PaperStyle => "paper-style PEB (KnownPilot, L = 1)".to_string(),
                    BoundKind::PilotGain => "PilotGain PEB (pilots, clocks known)".to_string(),
                    BoundKind::PilotClock => "PilotClock PEB (pilots known)".to_string(),
                }),
                series: plan
                    .schemes
                    .iter()
                    .map(|s| Series::bound(s.name, b, s.name.to_string(), t))
                    .collect(),
            })
            .collect()
    }

    fn panels_share_y(&self) -> bool {
        true
    }

    fn x_text(&self, x: f64) -> String {
        snr_text(x)
    }

    fn claims(&self, cx: &mut Ctx) -> Vec<ClaimResult> {
        let snr = cx.load(Figure::RmseVsSnr, read_tidy);
        vec![claim_c11(cx, &snr)]
    }
}

const C11_WORDS: &str = "The comparison of these CRB values mirrors the trends observed in the RMSE performance of their corresponding schemes";

fn claim_c11(cx: &mut Ctx, snr: &Loaded<Vec<TidyRow>>) -> ClaimResult {
    let f = Figure::CrbVsSnr;
    let threshold = "at the highest SNR, Optimal, Random, Phase-only, Single-carrier in the order of their Conditional PEB (crb-vs-snr.csv): for each pair, RMSE(larger bound) / RMSE(smaller bound) > 1 (rmse-vs-snr.csv); the paper-style CRB order is reported too".to_string();
    let crb = cx.load(f, read_tidy);
    let (t, c) = match (snr, &crb) {
        (Loaded::Ok(t), Loaded::Ok(c)) => (t, c),
        (Loaded::Failed(w), _) | (_, Loaded::Failed(w)) => {
            return unchecked("C11", f, C11_WORDS, threshold, w.clone());
        }
    };
    let rows = rows_at(cx, Figure::RmseVsSnr, t, &SnrScheme::WIDE, false);
    let bounds = rows_at(cx, f, c, &SnrScheme::WIDE, false);
    let (rows, bounds) = match (rows, bounds) {
        (Ok(r), Ok(b)) if r[0].x == b[0].x => (r, b),
        (Ok(r), Ok(b)) => {
            let why = format!(
                "the highest SNRs differ: {} (RMSE) vs {} (bounds)",
                fmt_x(f, r[0].x),
                fmt_x(f, b[0].x)
            );
            return unchecked("C11", f, C11_WORDS, threshold, why);
        }
        (Err(e), _) | (_, Err(e)) => return unchecked("C11", f, C11_WORDS, threshold, e),
    };
    let at = fmt_x(f, rows[0].x);
    let order = |vals: &[(usize, f64)]| {
        let mut v = vals.to_vec();
        v.sort_by(|a, b| a.1.total_cmp(&b.1));
        v.iter().map(|(i, _)| SnrScheme::WIDE[*i].label()).collect::<Vec<_>>().join(" < ")
    };
    let cond: Result<Vec<(usize, f64)>, String> = bounds
        .iter()
        .enumerate()
        .map(|(i, r)| bound_of(f, r, Bound::Conditional).map(|e| (i, e.value)))
        .collect();
    let paper: Vec<(usize, f64)> =
        bounds.iter().enumerate().filter_map(|(i, r)| r.peb_paper.map(|v| (i, v))).collect();
    let rm: Vec<(usize, f64)> = rows.iter().enumerate().filter_map(|(i, r)| r.rmse.map(|v| (i, v))).collect();
    let checks = match &cond {
        Err(e) => vec![check("the Conditional PEB order".into(), "", Threshold::Above(1.0), Err(e.clone()))],
        Ok(cond) => {
            let mut by_bound = cond.clone();
            by_bound.sort_by(|a, b| a.1.total_cmp(&b.1));
            let mut checks = Vec::new();
            for (n, &(i, _)) in by_bound.iter().enumerate() {
                for &(j, _) in &by_bound[n + 1..] {
                    checks.push(check(
                        format!("{} / {}", SnrScheme::WIDE[j].label(), SnrScheme::WIDE[i].label()),
                        "",
                        Threshold::Above(1.0),
                        ratio_of(&rmse_of(Figure::RmseVsSnr, rows[j]), &rmse_of(Figure::RmseVsSnr, rows[i])),
                    ));
                }
            }
            checks
        }
    };
    let data = format!(
        "at {at}: RMSE order {}; Conditional PEB order {}; paper-style order {}",
        order(&rm),
        cond.as_ref().map(|c| order(c)).unwrap_or_else(|_| "n/a".into()),
        order(&paper)
    );
    ClaimResult { id: "C11", figure: f, words: C11_WORDS, threshold, checks, data }
}
