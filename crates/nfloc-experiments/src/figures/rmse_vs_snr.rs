//! `rmse-vs-snr`: the RMSE of Algorithm 1 against SNR for the paper's six schemes, with the bounds
//! of each (docs/model.md §9), the two pilot estimators on the Optimal setting and the same trials
//! (docs/model.md §11), and the claims C6–C10 (C8 also read against the pilot receiver).

use std::collections::BTreeMap;
use std::fmt::Write as _;

use nfloc::{Config, NflocError};

use crate::Figure;
use crate::claims::*;
use crate::experiment::{
    Experiment, Plan, Row, SchemeDef, SchemeId, Setting, Unit, UnitContext, fixed_setting_unit,
    monte_carlo_trials,
};
use crate::plot::{BoundKind, Panel, Series, XAxis};

scheme_ids! {
    /// The paper's six schemes of the SNR figures (Fig. 7 and 8).
    pub enum SnrScheme {
        /// The paper-objective design at the true positions.
        Optimal = "Optimal",
        /// A fixed random setting.
        Random = "Random",
        /// Phase shifters only (`t_max = 0`).
        PhaseOnly = "Phase-only",
        /// The optimal design with one subcarrier.
        SingleCarrier = "Single-carrier",
        /// The optimal design over a 300 MHz band.
        Optimal2 = "Optimal 2",
        /// Phase shifters only over a 300 MHz band.
        PhaseOnly2 = "Phase-only 2",
    }
}

impl SnrScheme {
    /// The wideband schemes and the single carrier (C10, C11).
    pub const WIDE: [SnrScheme; 4] =
        [SnrScheme::Optimal, SnrScheme::Random, SnrScheme::PhaseOnly, SnrScheme::SingleCarrier];

    /// The scheme's definition.
    pub fn def(self) -> SchemeDef {
        match self {
            SnrScheme::Optimal => SchemeDef::new(self, Setting::Optimal),
            SnrScheme::Random => SchemeDef::new(self, Setting::Random),
            SnrScheme::PhaseOnly => SchemeDef::new(self, Setting::PhaseOnly),
            SnrScheme::SingleCarrier => {
                SchemeDef { subcarriers: Some(1), ..SchemeDef::new(self, Setting::Optimal) }
            }
            SnrScheme::Optimal2 => {
                SchemeDef { bandwidth_hz: Some(300e6), ..SchemeDef::new(self, Setting::Optimal) }
            }
            SnrScheme::PhaseOnly2 => {
                SchemeDef { bandwidth_hz: Some(300e6), ..SchemeDef::new(self, Setting::PhaseOnly) }
            }
        }
    }
}

scheme_ids! {
    /// The pilot estimators of `rmse-vs-snr` (docs/model.md §11): the Optimal setting, the same
    /// trials (noise and pilots) as Algorithm 1, which gives their start.
    pub enum PilotScheme {
        /// Pilots and transmit times known, one unknown gain per user.
        PilotGain = "Optimal (pilot-gain)",
        /// Pilots known, an unknown gain and clock offset per user.
        PilotClock = "Optimal (pilot-clock)",
    }
}

impl PilotScheme {
    /// The scheme's definition.
    pub fn def(self) -> SchemeDef {
        SchemeDef::new(self, Setting::Optimal).with_pilot(self.model())
    }

    /// The estimator's model.
    pub fn model(self) -> ap_mle::pilot::PilotModel {
        match self {
            PilotScheme::PilotGain => ap_mle::pilot::PilotModel::Gain,
            PilotScheme::PilotClock => ap_mle::pilot::PilotModel::Clock,
        }
    }

    /// The estimator's own bound (docs/model.md §11: never a tighter one).
    pub fn bound(self) -> BoundKind {
        match self {
            PilotScheme::PilotGain => BoundKind::PilotGain,
            PilotScheme::PilotClock => BoundKind::PilotClock,
        }
    }
}

/// The SNRs of the SNR figures, dB: −20 … 30 in steps of 5 (quick: −20 … 20 in steps of 10).
pub fn snr_points(quick: bool) -> Vec<f64> {
    if quick {
        vec![-20.0, -10.0, 0.0, 10.0, 20.0]
    } else {
        (0..11).map(|i| -20.0 + 5.0 * i as f64).collect()
    }
}

/// An SNR as the claims print it.
pub fn snr_text(x: f64) -> String {
    format!("{} dB", crate::experiment::plain_number(x))
}

/// The `rmse-vs-snr` figure.
pub struct RmseVsSnr;

impl Experiment for RmseVsSnr {
    fn figure(&self) -> Figure {
        Figure::RmseVsSnr
    }

    fn title(&self) -> &'static str {
        "RMSE vs SNR: Algorithm 1 and the pilot estimators"
    }

    fn plan(&self, quick: bool, trials: Option<usize>) -> Plan {
        Plan {
            x_label: "SNR [dB]",
            x_axis: XAxis::Linear,
            y_label: "RMSE [m]",
            xs: snr_points(quick),
            schemes: SnrScheme::ALL
                .iter()
                .map(|s| s.def())
                .chain(PilotScheme::ALL.iter().map(|s| s.def()))
                .collect(),
            trials: monte_carlo_trials(quick, trials),
        }
    }

    fn set_x(&self, config: &mut Config, x: f64) {
        config.signal.snr_db = x;
    }

    fn run_unit(&self, cx: &UnitContext, unit: &Unit) -> Result<Vec<Row>, NflocError> {
        fixed_setting_unit(self, cx, unit)
    }

    /// The paper's six schemes' RMSE with the paper's three bounds of Optimal; then the Optimal
    /// setting's three estimators, each with its own bound.
    fn panels(&self, _plan: &Plan, t: &[crate::engine::TableRow]) -> Vec<Panel> {
        let o = SnrScheme::Optimal.label();
        let mut series: Vec<Series> = SnrScheme::ALL.iter().map(|s| Series::rmse(s.label(), t)).collect();
        for b in [BoundKind::Conditional, BoundKind::KnownPilot, BoundKind::PaperStyle] {
            series.push(Series::bound(o, b, format!("{o}: {}", b.name()), t));
        }
        let mut own = vec![
            Series::rmse(o, t),
            Series::bound(o, BoundKind::Conditional, format!("{o}: {}", BoundKind::Conditional.name()), t),
        ];
        for p in PilotScheme::ALL {
            let (name, b) = (p.label(), p.bound());
            own.push(Series::rmse(name, t));
            own.push(Series::bound(name, b, format!("{name}: {}", b.name()), t));
        }
        vec![
            Panel { caption: Some("Algorithm 1, the paper's six schemes".into()), series },
            Panel { caption: Some("Optimal setting: each estimator and its own bound".into()), series: own },
        ]
    }

    fn x_text(&self, x: f64) -> String {
        snr_text(x)
    }

    fn claims(&self, cx: &mut Ctx) -> Vec<ClaimResult> {
        let snr = cx.load(Figure::RmseVsSnr, read_tidy);
        claims_rmse_vs_snr(cx, &snr)
    }
}

const C6_WORDS: &str =
    "the random scheme exhibits the highest RMSE compared to the other schemes in low SNR scenarios";

const C7_WORDS: &str = "the PSs-only scheme would close to the optimal scheme in the narrowband case";

const C8_WORDS: &str = "in the wideband case, scenarios characterized by high SNRs, the proposed optimal localization scheme closely approaches the performance level of the CRB";

const C9_WORDS: &str = "in low SNR environments, the former demonstrates around 40% of the performance enhancement achieved by the latter";

const C10_WORDS: &str = "the single-carrier scheme ... exhibited the worst performance in high SNR scenarios";

fn claims_rmse_vs_snr(cx: &mut Ctx, snr: &Loaded<Vec<TidyRow>>) -> Vec<ClaimResult> {
    let f = Figure::RmseVsSnr;
    let t6 = "RMSE at the lowest SNR: Random / each of Optimal, Phase-only, Single-carrier, Optimal 2, Phase-only 2 > 1".to_string();
    let t7 = "RMSE(Phase-only 2) / RMSE(Optimal 2) (B = 300 MHz) in [0.8, 1.25] at every SNR (points paired by SNR)".to_string();
    let t8a = "read against the Conditional PEB of the Optimal setting (the estimator-matched bound): RMSE / PEB ≤ 1.2 at the highest SNR".to_string();
    let t8b = "read against the KnownPilot PEB (the paper's CRB, expected, L = 256) of the Optimal setting: RMSE / PEB ≤ 1.2 at the highest SNR".to_string();
    let t8c = "read against the paper-style CRB (KnownPilot, L = 1: what the paper plots) of the Optimal setting: RMSE / CRB ≤ 1.2 at the highest SNR".to_string();
    let t8d = "read against an unsynchronised pilot receiver: RMSE of the pilot-clock estimator (Optimal setting, the same trials) / its own PilotClock PEB ≤ 1.2 at the highest SNR".to_string();
    let t8e = "read against a synchronised pilot receiver: RMSE of the pilot-gain estimator (Optimal setting, the same trials) / its own PilotGain PEB ≤ 1.2 at the highest SNR".to_string();
    let t9 = "RMSE gain 1 − RMSE(Optimal) / RMSE(Phase-only) at the lowest SNR in [0.25, 0.55]".to_string();
    let t10 = "RMSE at the highest SNR: Single-carrier / each of Optimal, Random, Phase-only > 1".to_string();
    let t = match snr {
        Loaded::Ok(t) => t,
        Loaded::Failed(why) => {
            return [
                ("C6", C6_WORDS, t6),
                ("C7", C7_WORDS, t7),
                ("C8a", C8_WORDS, t8a),
                ("C8b", C8_WORDS, t8b),
                ("C8c", C8_WORDS, t8c),
                ("C8d", C8_WORDS, t8d),
                ("C8e", C8_WORDS, t8e),
                ("C9", C9_WORDS, t9),
                ("C10", C10_WORDS, t10),
            ]
            .into_iter()
            .map(|(id, w, th)| unchecked(id, f, w, th, why.clone()))
            .collect();
        }
    };
    let mut out = Vec::new();

    let (checks, data) = match rows_at(cx, f, t, SnrScheme::ALL, true) {
        Ok(rows) => worst_checks(f, &rows, SnrScheme::Random),
        Err(why) => {
            (vec![check("Random / the others".into(), "", Threshold::Above(1.0), Err(why))], String::new())
        }
    };
    out.push(ClaimResult { id: "C6", figure: f, words: C6_WORDS, threshold: t6, checks, data });

    // C7: the two narrowband series paired by x (never by position).
    let (o2, p2) = (cx.series(f, t, SnrScheme::Optimal2), cx.series(f, t, SnrScheme::PhaseOnly2));
    let checks = match (o2, p2) {
        (Ok(o2), Ok(p2)) => {
            // Every SNR of either series; one present in only one of them is not checkable.
            let key = |r: &&TidyRow| r.x.to_bits();
            let (o_by, p_by): (BTreeMap<u64, &TidyRow>, BTreeMap<u64, &TidyRow>) =
                (o2.iter().map(|r| (key(r), *r)).collect(), p2.iter().map(|r| (key(r), *r)).collect());
            let mut xs: Vec<f64> = o2.iter().chain(&p2).map(|r| r.x).collect();
            xs.sort_by(f64::total_cmp);
            xs.dedup();
            xs.iter()
                .map(|&x| {
                    let est = match (o_by.get(&x.to_bits()), p_by.get(&x.to_bits())) {
                        (Some(o), Some(p)) => ratio_of(&rmse_of(f, p), &rmse_of(f, o)),
                        (None, _) => Err("no Optimal 2 point there".to_string()),
                        (_, None) => Err("no Phase-only 2 point there".to_string()),
                    };
                    check(format!("ratio at {}", fmt_x(f, x)), "", Threshold::Within(0.8, 1.25), est)
                })
                .collect()
        }
        (Err(e), _) | (_, Err(e)) => {
            vec![check("Phase-only 2 / Optimal 2".into(), "", Threshold::Within(0.8, 1.25), Err(e))]
        }
    };
    let data = match (cx.series(f, t, SnrScheme::PhaseOnly2), cx.series(f, t, SnrScheme::Optimal2)) {
        (Ok(p2), Ok(o2)) => {
            let one = |v: &[&TidyRow]| {
                v.iter()
                    .map(|r| format!("{} {}", fmt_x(f, r.x), pm(&rmse_of(f, r), " m")))
                    .collect::<Vec<_>>()
                    .join(", ")
            };
            format!("RMSE of Phase-only 2: {}; of Optimal 2: {}", one(&p2), one(&o2))
        }
        _ => String::new(),
    };
    out.push(ClaimResult { id: "C7", figure: f, words: C7_WORDS, threshold: t7, checks, data });

    // C8: the Optimal setting at its highest SNR against each bound.
    let hi = cx.series(f, t, SnrScheme::Optimal).map(|v| v[v.len() - 1]);
    let c8 = |id, words, threshold: String, b: Bound, name: &str| {
        let (est, data) = match &hi {
            Ok(r) => {
                let (rm, pb) = (rmse_of(f, r), bound_of(f, r, b));
                (
                    ratio_of(&rm, &pb),
                    format!("at {}: RMSE {}, {name} {}", fmt_x(f, r.x), pm(&rm, " m"), pm(&pb, " m")),
                )
            }
            Err(e) => (Err(e.clone()), String::new()),
        };
        ClaimResult {
            id,
            figure: f,
            words,
            threshold,
            checks: vec![check(format!("RMSE / {name}"), "", Threshold::AtMost(1.2), est)],
            data,
        }
    };
    out.push(c8("C8a", C8_WORDS, t8a, Bound::Conditional, "Conditional PEB"));
    out.push(c8("C8b", C8_WORDS, t8b, Bound::KnownPilot, "KnownPilot PEB"));
    out.push(c8("C8c", C8_WORDS, t8c, Bound::PaperStyle, "paper-style CRB"));
    out.push(c8_pilot(cx, t, "C8d", t8d, PilotScheme::PilotClock));
    out.push(c8_pilot(cx, t, "C8e", t8e, PilotScheme::PilotGain));

    // C9: the gain of the TTDs over phase shifters only at the lowest SNR.
    let (est, data) = match rows_at(cx, f, t, &[SnrScheme::Optimal, SnrScheme::PhaseOnly], true) {
        Ok(r) => {
            let (o, p) = (rmse_of(f, r[0]), rmse_of(f, r[1]));
            (
                ratio_of(&o, &p).map(Estimate::one_minus),
                format!(
                    "RMSE at {}: Optimal {}, Phase-only {}",
                    fmt_x(f, r[0].x),
                    pm(&o, " m"),
                    pm(&p, " m")
                ),
            )
        }
        Err(e) => (Err(e), String::new()),
    };
    out.push(ClaimResult {
        id: "C9",
        figure: f,
        words: C9_WORDS,
        threshold: t9,
        checks: vec![check("gain".into(), "", Threshold::Within(0.25, 0.55), est)],
        data,
    });

    let (checks, data) = match rows_at(cx, f, t, &SnrScheme::WIDE, false) {
        Ok(rows) => worst_checks(f, &rows, SnrScheme::SingleCarrier),
        Err(why) => (
            vec![check("Single-carrier / the others".into(), "", Threshold::Above(1.0), Err(why))],
            String::new(),
        ),
    };
    out.push(ClaimResult { id: "C10", figure: f, words: C10_WORDS, threshold: t10, checks, data });
    out
}

/// C8 read against a pilot receiver (docs/claims.md): the pilot estimator `p` on the Optimal
/// setting at its highest SNR against its own bound; the data add Algorithm 1 against the same
/// bound on the same trials (how far the paper's estimator is from that receiver).
fn c8_pilot(cx: &mut Ctx, t: &[TidyRow], id: &'static str, threshold: String, p: PilotScheme) -> ClaimResult {
    let f = Figure::RmseVsSnr;
    let (b, name) = match p {
        PilotScheme::PilotGain => (Bound::PilotGain, "PilotGain PEB"),
        PilotScheme::PilotClock => (Bound::PilotClock, "PilotClock PEB"),
    };
    let quantity = format!("RMSE({}) / {name}", p.label());
    let rows = rows_at(cx, f, t, &[p], false);
    let alg1 = cx.series(f, t, SnrScheme::Optimal).map(|v| v[v.len() - 1]);
    let (est, data) = match rows {
        Ok(r) => {
            let r = r[0];
            let (rm, pb) = (rmse_of(f, r), bound_of(f, r, b));
            let mut data = format!("at {}: RMSE {}, {name} {}", fmt_x(f, r.x), pm(&rm, " m"), pm(&pb, " m"));
            if let Ok(a) = &alg1
                && a.x == r.x
            {
                let ra = rmse_of(f, a);
                let _ = write!(
                    data,
                    "; Algorithm 1 on the same trials: RMSE {} = {} × the {name}, {} × its Conditional PEB",
                    pm(&ra, " m"),
                    pm(&ratio_of(&ra, &pb), ""),
                    pm(&ratio_of(&ra, &bound_of(f, a, Bound::Conditional)), "")
                );
            }
            (ratio_of(&rm, &pb), data)
        }
        Err(e) => (Err(e), String::new()),
    };
    ClaimResult {
        id,
        figure: f,
        words: C8_WORDS,
        threshold,
        checks: vec![check(quantity, "", Threshold::AtMost(1.2), est)],
        data,
    }
}
