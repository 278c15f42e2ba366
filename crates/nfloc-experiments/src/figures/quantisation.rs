//! `quantisation`: designs for quantised hardware (docs/model.md §12; issue 15). Panel (a): the
//! user-averaged Conditional PEB and the RMSE of Algorithm 1 against the phase-shifter bits
//! `b = 1 … 6` and continuous, for the continuous design rounded to the grid, the grid-aware
//! design and the PS-only baseline; panel (b): the Conditional PEB against the TTD step
//! (continuous, 1, 10, 100 ps) with 3-bit phase shifters, rounded vs grid-aware. The claims
//! C14a (bits beyond which the loss is below 10 %) and C14b (grid-aware never worse than
//! rounding).
//!
//! Setting (docs/decisions.md, "The quantisation figure"): Table I at 10 dB, every design for the
//! objective `peb-conditional` at the true positions with the default options. *Rounded*: the
//! continuous design, then every phase and delay rounded to its nearest grid value
//! ([`GridMethod::RoundOnly`]); *grid-aware*: the rounded design improved by the discrete
//! coordinate ascent of [`beamfocus::design_on_grid`] ([`GridMethod::CoordinateAscent`]);
//! *PS-only*: the same objective on phase-shifter-only hardware (`t_max = 0`, docs/model.md §4),
//! designed continuous and then grid-aware on the same `b`-bit grid (the best this design
//! method gets from hardware without TTDs). Continuous hardware (`phase_bits = 0`,
//! `ttd_step_s = 0`) is written `x = 0` in the CSV, as in the configuration, and drawn at the
//! right end of the bits axis (left end of the step axis) labelled "cont.".

use std::sync::Arc;

use beamfocus::{
    Design, DesignInfo, DesignOptions, GridMethod, GridOptions, Objective, default_starts, design_best_of,
    design_on_grid,
};
use hybrid_array::{AnalogConfig, Quantisation as Grid};
use nfloc::{Config, NflocError, Setup};
use serde_json::json;

use crate::claims::*;
use crate::engine::{TIDY_COLUMNS, TableRow, table_rows, tidy_table};
use crate::experiment::{
    CHUNK, Experiment, Finished, Plan, Row, SchemeDef, SchemeId, Setting, Table, Unit, UnitContext,
    algorithm_1, monte_carlo_trials, pebs, plain_number,
};
use crate::plot::{self, BoundKind, Panel, Series, XAxis};
use crate::{ExperimentError, Figure};

scheme_ids! {
    /// The schemes of `quantisation`: three against the phase bits (continuous delays), two
    /// against the TTD step (3-bit phases).
    pub enum QuantScheme {
        /// The continuous design rounded to the grid (the baseline of docs/model.md §12).
        Rounded = "Rounded",
        /// The rounded design improved by discrete coordinate ascent on the grid.
        GridAware = "Grid-aware",
        /// Phase shifters only (`t_max = 0`), grid-aware on the same phase grid.
        PsOnly = "PS-only (grid-aware)",
        /// Rounded, 3-bit phases, against the TTD step.
        RoundedStep = "Rounded (3-bit PS)",
        /// Grid-aware, 3-bit phases, against the TTD step.
        GridAwareStep = "Grid-aware (3-bit PS)",
    }
}

/// The design objective of every scheme.
pub const OBJECTIVE: Objective = Objective::PebConditional;

/// The SNR of the figure, dB: high enough that Algorithm 1 is near its Conditional PEB
/// (docs/model.md §9), so that its RMSE shows the loss the bound predicts.
pub const SNR_DB: f64 = 10.0;

/// The phase bits of the TTD-step panel.
pub const STEP_PANEL_BITS: u32 = 3;

/// The TTD steps of panel (b), picoseconds (0: continuous).
const STEPS_PS: [f64; 4] = [0.0, 1.0, 10.0, 100.0];

/// The phase bits of panel (a) (0: continuous, last).
fn bits(quick: bool) -> Vec<f64> {
    if quick { vec![1.0, 2.0, 3.0, 4.0, 0.0] } else { vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 0.0] }
}

/// The key of the continuous designs in the run's design cache (no x index reaches it).
const CONTINUOUS_KEY: usize = usize::MAX;

/// Which sweep a scheme belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Sweep {
    /// Phase bits, continuous delays.
    Bits,
    /// TTD step, [`STEP_PANEL_BITS`]-bit phases.
    Step,
}

impl Sweep {
    fn name(self) -> &'static str {
        match self {
            Sweep::Bits => "phase-bits",
            Sweep::Step => "ttd-step",
        }
    }
}

impl QuantScheme {
    fn sweep(self) -> Sweep {
        match self {
            QuantScheme::Rounded | QuantScheme::GridAware | QuantScheme::PsOnly => Sweep::Bits,
            QuantScheme::RoundedStep | QuantScheme::GridAwareStep => Sweep::Step,
        }
    }

    fn method(self) -> GridMethod {
        match self {
            QuantScheme::Rounded | QuantScheme::RoundedStep => GridMethod::RoundOnly,
            QuantScheme::GridAware | QuantScheme::PsOnly | QuantScheme::GridAwareStep => {
                GridMethod::CoordinateAscent
            }
        }
    }

    /// Hybrid hardware (`t_max` of the configuration) or PS-only (`t_max = 0`).
    fn ps_only(self) -> bool {
        self == QuantScheme::PsOnly
    }

    /// `(phase_bits, ttd_step_s)` at the swept value `x` (bits, or a step in ps).
    fn hardware(self, x: f64) -> (u32, f64) {
        match self.sweep() {
            Sweep::Bits => (x as u32, 0.0),
            Sweep::Step => (STEP_PANEL_BITS, x * 1e-12),
        }
    }
}

/// The x indices of a sweep: panel (a)'s bits come first in the plan's `xs`, then panel (b)'s
/// steps.
fn x_range(plan: &Plan, sweep: Sweep) -> std::ops::Range<usize> {
    let nb = plan.xs.len() - STEPS_PS.len();
    match sweep {
        Sweep::Bits => 0..nb,
        Sweep::Step => nb..plan.xs.len(),
    }
}

/// The design-cache key of scheme `s` (`id`) at x index `xi`: its own, except that panel (b)'s
/// continuous step is panel (a)'s design at [`STEP_PANEL_BITS`] bits (the same hardware and
/// method), computed once.
fn cache_key(plan: &Plan, id: QuantScheme, xi: usize, s: usize) -> (usize, usize) {
    let twin = match id {
        QuantScheme::RoundedStep => QuantScheme::Rounded,
        QuantScheme::GridAwareStep => QuantScheme::GridAware,
        _ => return (xi, s),
    };
    let at_bits = x_range(plan, Sweep::Bits).find(|&i| plan.xs[i] == f64::from(STEP_PANEL_BITS));
    match (plan.xs[xi] == 0.0, at_bits) {
        (true, Some(i)) => (i, QuantScheme::ALL.iter().position(|&q| q == twin).unwrap_or(s)),
        _ => (xi, s),
    }
}

/// The `quantisation` figure.
pub struct Quantisation;

impl Experiment for Quantisation {
    fn figure(&self) -> Figure {
        Figure::Quantisation
    }

    fn title(&self) -> &'static str {
        "Quantised hardware: peb-conditional designs on the grid (Table I, 10 dB)"
    }

    /// `xs`: the phase bits of panel (a) (0 = continuous), then the TTD steps of panel (b) in ps
    /// (0 = continuous).
    fn plan(&self, quick: bool, trials: Option<usize>) -> Plan {
        let mut xs = bits(quick);
        xs.extend(STEPS_PS);
        Plan {
            x_label: "phase-shifter bits b",
            x_axis: XAxis::Integer,
            y_label: "RMSE, Conditional PEB [m]",
            xs,
            schemes: QuantScheme::ALL
                .iter()
                .map(|&s| {
                    SchemeDef::new(s, if s.ps_only() { Setting::PhaseOnly } else { Setting::Optimal })
                        .at_snr(SNR_DB)
                })
                .collect(),
            trials: monte_carlo_trials(quick, trials),
        }
    }

    /// Panel (a): one unit per (b, scheme, block of [`CHUNK`] trials); panel (b): one unit per
    /// scheme covering every step, bounds only.
    fn units(&self, plan: &Plan) -> Vec<Unit> {
        let mut out = Vec::new();
        for (s, id) in QuantScheme::ALL.iter().enumerate() {
            if id.sweep() == Sweep::Step {
                out.push(Unit { scheme: s, x: x_range(plan, Sweep::Step).start, trials: 0..0 });
            }
        }
        for x in x_range(plan, Sweep::Bits) {
            for (s, id) in QuantScheme::ALL.iter().enumerate() {
                if id.sweep() == Sweep::Bits {
                    for lo in (0..plan.trials).step_by(CHUNK) {
                        out.push(Unit { scheme: s, x, trials: lo..(lo + CHUNK).min(plan.trials) });
                    }
                }
            }
        }
        out
    }

    /// The TTD steps swept are the figure's, not the configuration's `ttd_step_s`: a base whose
    /// `t_max` is below the largest of them is refused naming the key that has to change.
    fn check_config(&self, config: &Config) -> Result<(), NflocError> {
        let largest_s = STEPS_PS[STEPS_PS.len() - 1] * 1e-12;
        if config.hybrid.max_delay_s < largest_s {
            return Err(NflocError::InvalidConfig(format!(
                "hybrid.max_delay_s = {} s is below the quantisation figure's largest TTD step \
                 ({} ps): the figure needs hybrid.max_delay_s ≥ {} s",
                nfloc::limits::format_sig(config.hybrid.max_delay_s),
                STEPS_PS[STEPS_PS.len() - 1],
                nfloc::limits::format_sig(largest_s)
            )));
        }
        Ok(())
    }

    fn run_unit(&self, cx: &UnitContext, unit: &Unit) -> Result<Vec<Row>, NflocError> {
        let id = QuantScheme::ALL[unit.scheme];
        let setup = setup_for(cx.base)?;
        let xs: Vec<usize> = match id.sweep() {
            Sweep::Bits => vec![unit.x],
            Sweep::Step => x_range(cx.plan, Sweep::Step).collect(),
        };
        let cont =
            cx.cache.get(CONTINUOUS_KEY, usize::from(id.ps_only()), || continuous(&setup, id.ps_only()))?;
        let mut rows = Vec::new();
        for xi in xs {
            let (b, step) = id.hardware(cx.plan.xs[xi]);
            let (kx, ks) = cache_key(cx.plan, id, xi, unit.scheme);
            let a = cx.cache.get(kx, ks, || on_grid(&setup, &cont, id, b, step))?;
            let sq = algorithm_1(&setup, &a, unit.trials.clone(), cx.seed)?;
            rows.push(Row::new(unit, xi, sq, pebs(&setup, &a)));
        }
        Ok(rows)
    }

    /// The tidy table of docs/figures.md with three more columns that say what each row's hardware
    /// is: `sweep` (`phase-bits`: x is the phase bits; `ttd-step`: x is the TTD step in ps),
    /// `phase_bits` and `ttd_step_s` (the `[hybrid]` keys; 0 = continuous, docs/model.md §12).
    fn table(&self, f: &Finished) -> Result<Table, ExperimentError> {
        let mut t = tidy_table(f);
        let rows = table_rows(f.spec, f.done);
        for (rec, r) in t.records.iter_mut().zip(&rows) {
            let id = scheme_of(&r.scheme)
                .ok_or_else(|| NflocError::Output(format!("unknown scheme {}", r.scheme)))?;
            let (b, step) = id.hardware(r.x);
            rec.extend([id.sweep().name().to_string(), b.to_string(), format!("{step:e}")]);
        }
        t.header = TIDY_COLUMNS.iter().copied().chain(QUANT_COLUMNS).collect();
        t.summary = json!({
            "objective": OBJECTIVE.name(),
            "snr_db": SNR_DB,
            "step_panel_phase_bits": STEP_PANEL_BITS,
            "rows": t.summary,
        });
        Ok(t)
    }

    /// Panel (a) on a bits axis and panel (b) on a step axis, each with its own x axis.
    fn plot(&self, f: &Finished, stem: &std::path::Path) -> Result<(), ExperimentError> {
        let t = table_rows(f.spec, f.done);
        let (a, b) = self.panel_pair(&t);
        plot::lines_own_x(stem, self.title(), f.plan, vec![a, b])?;
        Ok(())
    }

    fn x_text(&self, x: f64) -> String {
        if x == 0.0 { "continuous".into() } else { plain_number(x) }
    }

    fn claims(&self, cx: &mut Ctx) -> Vec<ClaimResult> {
        claims_quantisation(cx)
    }
}

/// The extra columns of `quantisation.csv`.
pub const QUANT_COLUMNS: [&str; 3] = ["sweep", "phase_bits", "ttd_step_s"];

fn scheme_of(name: &str) -> Option<QuantScheme> {
    QuantScheme::ALL.iter().copied().find(|s| s.label() == name)
}

/// Plot position of continuous phases on the bits axis (one past 6 bits).
const CONT_BITS_AT: f64 = 7.0;

/// Bits-axis labels: 1 … 6 and "cont.".
const BITS_LABELS: [(f64, &str); 7] =
    [(1.0, "1"), (2.0, "2"), (3.0, "3"), (4.0, "4"), (5.0, "5"), (6.0, "6"), (CONT_BITS_AT, "cont.")];

/// Step-axis labels at `1 + log₁₀(step / 1 ps)`, continuous one decade below 1 ps.
const STEP_LABELS: [(f64, &str); 4] = [(0.0, "cont."), (1.0, "1"), (2.0, "10"), (3.0, "100")];

impl Quantisation {
    /// The two panels with their x axes: (a) RMSE and Conditional PEB against the bits, (b) the
    /// Conditional PEB against the TTD step.
    fn panel_pair(&self, t: &[TableRow]) -> (plot::OwnXPanel, plot::OwnXPanel) {
        let at_bits = |x: f64| if x == 0.0 { CONT_BITS_AT } else { x };
        let at_step = |x: f64| if x == 0.0 { 0.0 } else { 1.0 + x.log10() };
        let moved = |mut s: Series, f: &dyn Fn(f64) -> f64| {
            for p in &mut s.pts {
                p.0 = f(p.0);
            }
            s.pts.sort_by(|a, b| a.0.total_cmp(&b.0));
            s
        };
        let mut a = Vec::new();
        let mut b = Vec::new();
        for &id in QuantScheme::ALL {
            let s = id.label();
            let bound = Series::bound(s, BoundKind::Conditional, format!("{s}: Conditional PEB"), t);
            match id.sweep() {
                Sweep::Bits => {
                    a.push(moved(Series::rmse(s, t), &at_bits));
                    a.push(moved(bound, &at_bits));
                }
                Sweep::Step => b.push(moved(bound, &at_step)),
            }
        }
        (
            plot::OwnXPanel {
                panel: Panel { caption: Some("(a) vs phase bits (continuous delays)".into()), series: a },
                x_label: "phase-shifter bits b",
                y_label: "RMSE, Conditional PEB [m]",
                x_ticks: &BITS_LABELS,
            },
            plot::OwnXPanel {
                panel: Panel {
                    caption: Some(format!("(b) vs TTD step ({STEP_PANEL_BITS}-bit phases)")),
                    series: b,
                },
                x_label: "TTD step [ps]",
                y_label: "Conditional PEB [m]",
                x_ticks: &STEP_LABELS,
            },
        )
    }
}

/// The setup of every scheme: the base configuration at [`SNR_DB`] (its own `phase_bits` and
/// `ttd_step_s` are validated and then replaced by the figure's).
fn setup_for(base: &Config) -> Result<Setup, NflocError> {
    let mut c = base.clone();
    c.signal.snr_db = SNR_DB;
    c.setup()
}

/// The continuous `peb-conditional` design at the true positions (the default starts), for the
/// setup's `t_max` or (`ps_only`) for `t_max = 0`.
fn continuous(setup: &Setup, ps_only: bool) -> Result<AnalogConfig, NflocError> {
    let sc = &setup.scenario;
    let t = if ps_only { 0.0 } else { setup.max_delay_s };
    let ctx = setup.design_context(t, sc.users())?;
    let starts = default_starts(sc.ula(), &ctx, OBJECTIVE)?;
    Ok(design_best_of(&ctx, OBJECTIVE, &DesignOptions::default(), &starts)?.analog)
}

/// The design of `id` on the grid of `b` bits and step `step` s from the continuous design `cont`
/// (returned unchanged on continuous hardware).
fn on_grid(
    setup: &Setup,
    cont: &Arc<AnalogConfig>,
    id: QuantScheme,
    b: u32,
    step: f64,
) -> Result<AnalogConfig, NflocError> {
    let q = Grid::new(b, step)?;
    q.validate_for(setup.max_delay_s)?;
    if q.is_continuous() {
        return Ok((**cont).clone());
    }
    let sc = &setup.scenario;
    let t = if id.ps_only() { 0.0 } else { setup.max_delay_s };
    let ctx = setup.design_context(t, sc.users())?;
    // The cached continuous design with the record `design_on_grid` reads (its value).
    let value = ctx.value(OBJECTIVE, cont)?;
    let continuous = Design {
        analog: (**cont).clone(),
        info: DesignInfo {
            objective: OBJECTIVE,
            values: vec![value],
            converged: true,
            ttd_accepted: 0,
            ps_seconds: 0.0,
            ttd_seconds: 0.0,
            seconds: 0.0,
        },
    };
    let g = design_on_grid(
        &ctx,
        OBJECTIVE,
        &q,
        id.method(),
        &GridOptions::default(),
        &DesignOptions::default(),
        continuous,
    )?;
    // On the grid by construction; checked all the same (a violation is a failure, not data).
    q.check(&g.analog)?;
    Ok(g.analog)
}

// ---------------------------------------------------------------------------------------------
// Claims.

const C14A_WORDS: &str = "the number of bits beyond which the loss is below 10 % (issue 15: what rounding costs in localisation accuracy)";

const C14B_WORDS: &str = "every design must beat \"continuous design, then round to the grid\" ... on the Conditional PEB (issue 15)";

/// The loss threshold of C14a.
const LOSS: f64 = 0.10;

/// The largest `b` of C14a's first check: the "Terahertz phase shifters have 1–4 bits".
const HARDWARE_BITS: f64 = 4.0;

/// One scheme's `(bits, user-averaged Conditional PEB)` of the bits sweep (quantised, by bits)
/// and its continuous PEB.
type BitsSeries = (Vec<(f64, f64)>, f64);

fn bits_series(cx: &mut Ctx, t: &[TidyRow], id: QuantScheme) -> Result<BitsSeries, String> {
    let f = Figure::Quantisation;
    let rows = cx.series(f, t, id)?;
    let mut quantised = Vec::new();
    let mut cont = None;
    for r in rows {
        let p = bound_of(f, r, Bound::Conditional)?.value;
        if r.x == 0.0 { cont = Some(p) } else { quantised.push((r.x, p)) }
    }
    let cont = cont.ok_or_else(|| format!("\"{}\" has no continuous row (x = 0)", id.label()))?;
    if quantised.is_empty() {
        return Err(format!("\"{}\" has no quantised row", id.label()));
    }
    Ok((quantised, cont))
}

/// The fewest swept bits from which on every swept `b` loses less than [`LOSS`]: `Ok(None)` if
/// even the largest does not.
fn bits_for_loss(s: &BitsSeries) -> Option<f64> {
    let (q, cont) = s;
    let mut need = None;
    for &(b, p) in q.iter().rev() {
        if p / cont - 1.0 < LOSS {
            need = Some(b);
        } else {
            break;
        }
    }
    need
}

fn loss_text(s: &BitsSeries) -> String {
    s.0.iter()
        .map(|&(b, p)| {
            format!(
                "{} bit{} {:.1} %",
                plain_number(b),
                if b == 1.0 { "" } else { "s" },
                100.0 * (p / s.1 - 1.0)
            )
        })
        .collect::<Vec<_>>()
        .join(", ")
}

fn claims_quantisation(cx: &mut Ctx) -> Vec<ClaimResult> {
    let f = Figure::Quantisation;
    let ta = format!(
        "loss = user-averaged Conditional PEB / that of the continuous design − 1 (no noise); b10 = the fewest phase bits from which on every swept b loses < 10 % (continuous delays); b10(Rounded) ≤ {} and b10(Grid-aware) ≤ b10(Rounded)",
        plain_number(HARDWARE_BITS)
    );
    let tb = "user-averaged Conditional PEB (no noise): Grid-aware / Rounded ≤ 1 at every phase-bit count (continuous delays) and at every TTD step (3-bit phases)".to_string();
    let t = match cx.load(f, read_tidy) {
        Loaded::Ok(t) => t,
        Loaded::Failed(why) => {
            return vec![
                unchecked("C14a", f, C14A_WORDS, ta, why.clone()),
                unchecked("C14b", f, C14B_WORDS, tb, why),
            ];
        }
    };
    let r = bits_series(cx, &t, QuantScheme::Rounded);
    let g = bits_series(cx, &t, QuantScheme::GridAware);
    // b10, or (none of the swept b reaches a loss below 10 %) one more than the most swept,
    // said so in the check's name.
    let need = |s: &Result<BitsSeries, String>, name: &str| -> (String, Result<Estimate, String>) {
        match s {
            Err(e) => (format!("b10({name})"), Err(e.clone())),
            Ok(s) => {
                let top = s.0.iter().map(|p| p.0).fold(0.0, f64::max);
                match bits_for_loss(s) {
                    Some(b) => (format!("b10({name})"), Ok(Estimate::exact(b))),
                    None => (
                        format!(
                            "b10({name}) (none of the swept b up to {}: counted as {})",
                            plain_number(top),
                            plain_number(top + 1.0)
                        ),
                        Ok(Estimate::exact(top + 1.0)),
                    ),
                }
            }
        }
    };
    let ((qr, nr), (qg, ng)) = (need(&r, "Rounded"), need(&g, "Grid-aware"));
    let data = match (&r, &g, &nr, &ng) {
        (Ok(r), Ok(g), Ok(a), Ok(b)) => format!(
            "continuous design {} m; loss of Rounded: {}; of Grid-aware: {}; b10: Rounded {}, Grid-aware {}",
            fmt_sig(r.1, 4),
            loss_text(r),
            loss_text(g),
            plain_number(a.value),
            plain_number(b.value),
        ),
        _ => String::new(),
    };
    let c14a = ClaimResult {
        id: "C14a",
        figure: f,
        words: C14A_WORDS,
        threshold: ta,
        checks: vec![
            check(qr, " bits", Threshold::AtMost(HARDWARE_BITS), nr.clone()),
            check(
                qg,
                " bits",
                Threshold::AtMost(nr.as_ref().map_or(0.0, |e| e.value)),
                // Without b10(Rounded) there is nothing to compare with.
                nr.as_ref().map_err(|e| format!("no b10(Rounded): {e}")).and(ng),
            ),
        ],
        data,
    };
    // C14b: point by point, paired by x.
    let mut checks = Vec::new();
    let mut parts = Vec::new();
    for (rid, gid, what) in [
        (QuantScheme::Rounded, QuantScheme::GridAware, "b"),
        (QuantScheme::RoundedStep, QuantScheme::GridAwareStep, "TTD step [ps]"),
    ] {
        let (rs, gs) = (cx.series(f, &t, rid), cx.series(f, &t, gid));
        match (rs, gs) {
            (Ok(rs), Ok(gs)) => {
                for r in rs.iter().filter(|r| r.x != 0.0) {
                    let at = format!("{what} = {}", plain_number(r.x));
                    let e = match gs.iter().find(|g| g.x == r.x) {
                        Some(g) => {
                            ratio_of(&bound_of(f, g, Bound::Conditional), &bound_of(f, r, Bound::Conditional))
                        }
                        None => Err(format!("\"{}\" has no row at {at}", gid.label())),
                    };
                    if let Ok(v) = &e {
                        parts.push(format!("{at}: {}", fmt_sig(v.value, 4)));
                    }
                    checks.push(check(
                        format!("{} / {} at {at}", gid.label(), rid.label()),
                        "",
                        Threshold::AtMost(1.0),
                        e,
                    ));
                }
            }
            (Err(e), _) | (_, Err(e)) => {
                checks.push(check(
                    format!("{} / {}", gid.label(), rid.label()),
                    "",
                    Threshold::AtMost(1.0),
                    Err(e),
                ));
            }
        }
    }
    let c14b = ClaimResult {
        id: "C14b",
        figure: f,
        words: C14B_WORDS,
        threshold: tb,
        checks,
        data: format!("Conditional PEB ratios grid-aware / rounded: {}", parts.join("; ")),
    };
    vec![c14a, c14b]
}
