//! `bounds-ladder`: the four named bounds (docs/model.md §11: KnownPilot ≤ PilotGain ≤ PilotClock ≤
//! Conditional) and the three estimators that belong to them (Algorithm 1, the pilot-clock and the
//! pilot-gain maximum likelihood) against SNR for one setting: Table I with the phase-conjugate
//! focus on user 0 (`ps-focus`), the setting of docs/model.md §11's magnitudes. Each gap of the
//! ladder is labelled with its physical cause and its factor; the claim C15 says that at Table I
//! almost the whole gap between the paper's bound and the Conditional bound is synchronisation.
//!
//! Every bound scales as `1/sqrt(SNR_lin)` (docs/model.md §7), so each gap is one factor at every
//! SNR: the figure reads the factors at the highest SNR of the table.

use nfloc::{Config, NflocError};

use super::rmse_vs_snr::{snr_points, snr_text};
use crate::claims::*;
use crate::engine::TableRow;
use crate::experiment::{
    Experiment, Finished, Plan, Row, SchemeDef, SchemeId, Setting, Unit, UnitContext, fixed_setting_unit,
    monte_carlo_trials,
};
use crate::plot::{self, BoundKind, Gap, Panel, Series, XAxis};
use crate::{ExperimentError, Figure};

scheme_ids! {
    /// The three estimators of the ladder, on the `ps-focus` setting and the same trials.
    pub enum LadderScheme {
        /// Algorithm 1 (symbols unknown), against the Conditional bound.
        Algorithm1 = "Algorithm 1 (ps-focus)",
        /// Pilots known, gain and clock offset unknown, against the PilotClock bound.
        PilotClock = "pilot-clock (ps-focus)",
        /// Pilots and transmit times known, gain unknown, against the PilotGain bound.
        PilotGain = "pilot-gain (ps-focus)",
    }
}

impl LadderScheme {
    /// The scheme's definition.
    pub fn def(self) -> SchemeDef {
        let d = SchemeDef::new(self, Setting::PsFocus);
        match self {
            LadderScheme::Algorithm1 => d,
            LadderScheme::PilotClock => d.with_pilot(ap_mle::pilot::PilotModel::Clock),
            LadderScheme::PilotGain => d.with_pilot(ap_mle::pilot::PilotModel::Gain),
        }
    }

    /// The estimator's own bound.
    pub fn bound(self) -> BoundKind {
        match self {
            LadderScheme::Algorithm1 => BoundKind::Conditional,
            LadderScheme::PilotClock => BoundKind::PilotClock,
            LadderScheme::PilotGain => BoundKind::PilotGain,
        }
    }
}

/// One gap of the ladder: the looser and the tighter bound and what the tighter one knows more.
pub struct Rung {
    /// The tighter bound.
    pub lower: BoundKind,
    /// The looser bound.
    pub upper: BoundKind,
    /// The physical cause of the gap: what the receiver of `lower` knows that `upper`'s does not
    /// (the gain's phase: carrier-phase ranging; the clock: group-delay ranging over the band; the
    /// symbols beyond the pilots' amplitude model).
    pub cause: &'static str,
}

/// The three gaps, tightest first (docs/model.md §11): the gain (carrier phase), the clock
/// (synchronisation: group-delay ranging over the band), the symbols.
pub const RUNGS: [Rung; 3] = [
    Rung {
        lower: BoundKind::KnownPilot,
        upper: BoundKind::PilotGain,
        cause: "carrier-phase ranging (the gain's phase; λ = 1 mm)",
    },
    Rung {
        lower: BoundKind::PilotGain,
        upper: BoundKind::PilotClock,
        cause: "synchronisation: group-delay ranging over the band",
    },
    Rung { lower: BoundKind::PilotClock, upper: BoundKind::Conditional, cause: "symbol knowledge" },
];

/// The `bounds-ladder` figure.
pub struct BoundsLadder;

impl Experiment for BoundsLadder {
    fn figure(&self) -> Figure {
        Figure::BoundsLadder
    }

    fn title(&self) -> &'static str {
        "The bounds ladder and the estimators that reach each bound (Table I, ps-focus on user 0)"
    }

    fn plan(&self, quick: bool, trials: Option<usize>) -> Plan {
        Plan {
            x_label: "SNR [dB]",
            x_axis: XAxis::Linear,
            y_label: "RMSE, PEB (user-averaged) [m]",
            xs: snr_points(quick),
            schemes: LadderScheme::ALL.iter().map(|s| s.def()).collect(),
            trials: monte_carlo_trials(quick, trials),
        }
    }

    fn set_x(&self, config: &mut Config, x: f64) {
        config.signal.snr_db = x;
    }

    fn run_unit(&self, cx: &UnitContext, unit: &Unit) -> Result<Vec<Row>, NflocError> {
        fixed_setting_unit(self, cx, unit)
    }

    /// The four bounds (each in the colour of the estimator it belongs to; KnownPilot with
    /// pilot-gain's, whose receiver it extends by the carrier phase) and the three RMSEs.
    fn panels(&self, _plan: &Plan, t: &[TableRow]) -> Vec<Panel> {
        let pg = LadderScheme::PilotGain.label();
        let mut series =
            vec![Series::bound(pg, BoundKind::KnownPilot, BoundKind::KnownPilot.name().into(), t)];
        for s in [LadderScheme::PilotGain, LadderScheme::PilotClock, LadderScheme::Algorithm1] {
            series.push(Series::bound(s.label(), s.bound(), s.bound().name().into(), t));
        }
        for s in [LadderScheme::Algorithm1, LadderScheme::PilotClock, LadderScheme::PilotGain] {
            series.push(Series::rmse(s.label(), t));
        }
        vec![Panel { caption: None, series }]
    }

    fn plot(&self, f: &Finished, stem: &std::path::Path) -> Result<(), ExperimentError> {
        let t = crate::engine::table_rows(f.spec, f.done);
        let panels = self.panels(f.plan, &t);
        let gaps = gaps(&t);
        plot::lines_with_gaps(stem, self.title(), f.plan, panels, false, &gaps)?;
        Ok(())
    }

    fn x_text(&self, x: f64) -> String {
        snr_text(x)
    }

    fn claims(&self, cx: &mut Ctx) -> Vec<ClaimResult> {
        let t = cx.load(Figure::BoundsLadder, read_tidy);
        vec![claim_c14(cx, &t)]
    }
}

/// The gap labels of the picture: each rung's factor (at the highest SNR; the same at every SNR)
/// and cause, placed where no curve runs: carrier phase under the KnownPilot line at the lowest
/// SNRs, synchronisation as a bracket between PilotGain and PilotClock 5 dB above the lowest SNR
/// (the empty middle of the ladder; its values scaled by `10^(−ΔSNR/20)`, exact for expected
/// bounds), symbol knowledge above the Conditional line at the highest SNRs, where every
/// estimator has reached its bound.
fn gaps(t: &[TableRow]) -> Vec<Gap> {
    let s = LadderScheme::Algorithm1.label();
    let mine = || t.iter().filter(|r| r.scheme == s);
    let (Some(lo), Some(hi)) =
        (mine().min_by(|a, b| a.x.total_cmp(&b.x)), mine().max_by(|a, b| a.x.total_cmp(&b.x)))
    else {
        return Vec::new();
    };
    let mut out = Vec::new();
    for (i, r) in RUNGS.iter().enumerate() {
        let (Some(a), Some(b)) = (r.lower.value(hi), r.upper.value(hi)) else { continue };
        let head = format!("{} → {}: × {}", short(r.lower), short(r.upper), fmt_sig(b / a, 4));
        let label = vec![head, r.cause.to_string()];
        let (Some(a0), Some(b0)) = (r.lower.value(lo), r.upper.value(lo)) else { continue };
        out.push(match i {
            // Under the KnownPilot line: it falls one decade per 20 dB, the label is ~15 dB wide.
            0 => Gap { x: lo.x, lo: a0, hi: b0, label, label_at: (lo.x, a0 / 12.0), right_aligned: false },
            1 => {
                let x = lo.x + 5.0;
                let k = 10f64.powf(-5.0 / 20.0);
                let (a, b) = (a0 * k, b0 * k);
                Gap { x, lo: a, hi: b, label, label_at: (x, (a * b).sqrt() / 1.5), right_aligned: false }
            }
            // Above the Conditional line, right-aligned: the label's bottom stays above the line
            // across its ~15 dB.
            _ => Gap { x: hi.x, lo: a, hi: b, label, label_at: (hi.x, b * 20.0), right_aligned: true },
        });
    }
    out
}

/// A bound's short name in the gap labels.
fn short(b: BoundKind) -> &'static str {
    match b {
        BoundKind::KnownPilot => "KnownPilot",
        BoundKind::PilotGain => "PilotGain",
        BoundKind::PilotClock => "PilotClock",
        BoundKind::Conditional => "Conditional",
        BoundKind::PaperStyle => "paper-style",
    }
}

const C15_WORDS: &str = "almost the whole gap between the paper's bound (KnownPilot) and the bound Algorithm 1 can reach (Conditional) is synchronisation (issue 16, docs/model.md §11)";

/// C15: the share of the synchronisation rung (PilotGain → PilotClock) in the whole ladder
/// (KnownPilot → Conditional), in log units, at the highest SNR: ≥ 90 %. Bounds only: exact.
fn claim_c14(cx: &mut Ctx, t: &Loaded<Vec<TidyRow>>) -> ClaimResult {
    let f = Figure::BoundsLadder;
    let threshold = "at the highest SNR (the factors are the same at every SNR), ln(PilotClock / PilotGain) / ln(Conditional / KnownPilot) ≥ 0.9 (user-averaged PEBs of the ps-focus setting)".to_string();
    let t = match t {
        Loaded::Ok(t) => t,
        Loaded::Failed(w) => return unchecked("C15", f, C15_WORDS, threshold, w.clone()),
    };
    let row = match rows_at(cx, f, t, &[LadderScheme::Algorithm1], false) {
        Ok(r) => r[0],
        Err(e) => return unchecked("C15", f, C15_WORDS, threshold, e),
    };
    let b = |w: Bound| bound_of(f, row, w);
    let (est, data) = match (
        b(Bound::KnownPilot),
        b(Bound::PilotGain),
        b(Bound::PilotClock),
        b(Bound::Conditional),
    ) {
        (Ok(kp), Ok(pg), Ok(pc), Ok(c)) => {
            let (kp, pg, pc, c) = (kp.value, pg.value, pc.value, c.value);
            let share = (pc / pg).ln() / (c / kp).ln();
            let data = format!(
                "at {}: KnownPilot {} m, PilotGain {} m (× {}: carrier phase), PilotClock {} m (× {}: synchronisation), Conditional {} m (× {}: symbol knowledge); whole ladder × {}",
                fmt_x(f, row.x),
                fmt_sig(kp, 4),
                fmt_sig(pg, 4),
                fmt_sig(pg / kp, 4),
                fmt_sig(pc, 4),
                fmt_sig(pc / pg, 4),
                fmt_sig(c, 4),
                fmt_sig(c / pc, 4),
                fmt_sig(c / kp, 4)
            );
            (Ok(Estimate::exact(share)), data)
        }
        (Err(e), ..) | (_, Err(e), ..) | (_, _, Err(e), _) | (.., Err(e)) => (Err(e), String::new()),
    };
    ClaimResult {
        id: "C15",
        figure: f,
        words: C15_WORDS,
        threshold,
        checks: vec![check("synchronisation's share of the ladder".into(), "", Threshold::AtLeast(0.9), est)],
        data,
    }
}
