//! `near-far`: the user-averaged Conditional PEB (and the KnownPilot PEB) against the users'
//! range, from 1 m to twice the Fraunhofer distance of Table I's array, for Table I's linear
//! array (256 × 1) and a planar array of the same element count (64 × 4), each with its
//! Fraunhofer distance `d_F = 2D²/λ_c` marked (docs/model.md §1, §10). This is the near/far-field
//! transition: inside `d_F` the wavefront curvature across the aperture carries range
//! information that survives the unknown amplitudes; beyond it the curvature term falls like
//! `1/d²` and the Conditional range bound grows like `d²` (claim C16).
//!
//! Setting (docs/decisions.md, "The near-far figure"): Table I's band, partition, `L` and SNR,
//! both users of the configuration moved to range `d` (their azimuths kept, elevation 0), the
//! phase-conjugate focus on user 0 at the carrier (`ps-focus`, re-focused at every range). The
//! SNR is per antenna and relative to the users' own amplitudes (docs/model.md §5), so the path
//! loss does not enter: the curves show geometry alone. Bounds only: no Monte Carlo.

use fim_crb::{Bound as FimBound, planar_expected_fim};
use hybrid_array::{AnalogConfig, Combiner};
use nf_channel::Ura;
use nfloc::analog::{AnalogPreset, planar_preset};
use nfloc::{Config, NflocError, PlanarSetup};

use crate::claims::*;
use crate::engine::{TableRow, table_rows};
use crate::experiment::{
    Experiment, Finished, Pebs, Plan, Row, SchemeDef, SchemeId, Setting, Unit, UnitContext, per_scheme_units,
};
use crate::plot::{self, BoundKind, Gap, Panel, Series, XAxis};
use crate::{ExperimentError, Figure};

scheme_ids! {
    /// The two arrays of `near-far`, each with Table I's hybrid partition and the ps-focus setting
    /// on user 0, and fully digital (the geometry alone).
    pub enum NearFarScheme {
        /// Table I's linear array, 256 × 1, ps-focus on user 0.
        Linear = "linear 256 × 1 (ps-focus)",
        /// The planar array of the same element count, 64 × 4, ps-focus on user 0.
        Planar = "planar 64 × 4 (ps-focus)",
        /// 256 × 1, fully digital.
        LinearDigital = "linear 256 × 1 (fully digital)",
        /// 64 × 4, fully digital.
        PlanarDigital = "planar 64 × 4 (fully digital)",
    }
}

impl NearFarScheme {
    /// The number of rows `N_z` of the scheme's array (`N / N_z` elements per row).
    pub fn rows(self) -> usize {
        match self {
            NearFarScheme::Linear | NearFarScheme::LinearDigital => 1,
            NearFarScheme::Planar | NearFarScheme::PlanarDigital => 4,
        }
    }

    /// The analog preset: ps-focus on user 0 or fully digital.
    pub fn preset(self) -> AnalogPreset {
        match self {
            NearFarScheme::Linear | NearFarScheme::Planar => AnalogPreset::PsFocus,
            NearFarScheme::LinearDigital | NearFarScheme::PlanarDigital => AnalogPreset::FullyDigital,
        }
    }
}

/// The largest range of the figure, metres: twice the Fraunhofer distance of Table I's linear
/// array (`2 · 32.535 m`, docs/model.md §9), written with 4 significant digits.
pub fn max_range_m() -> f64 {
    round_sig(2.0 * fraunhofer_m(&Config::default(), 1).unwrap_or(32.535), 4)
}

/// `x` rounded to `sig` significant digits (the ranges of the CSV read as written).
fn round_sig(x: f64, sig: i32) -> f64 {
    let p = 10f64.powi(sig - 1 - x.abs().log10().floor() as i32);
    (x * p).round() / p
}

/// The ranges, metres: `10^(i/n)` from 1 m (n = 4 per decade quick, 16 full) below
/// [`max_range_m`], Table I's `d_F`, and `max_range_m` itself, each to 4 significant digits.
fn ranges(quick: bool) -> Vec<f64> {
    let per_decade = if quick { 4.0 } else { 16.0 };
    let top = max_range_m();
    let mut xs: Vec<f64> = (0..)
        .map(|i| round_sig(10f64.powf(f64::from(i) / per_decade), 4))
        .take_while(|&x| x < top * 0.999)
        .collect();
    xs.push(round_sig(fraunhofer_m(&Config::default(), 1).unwrap_or(32.535), 4));
    xs.push(top);
    xs.sort_by(f64::total_cmp);
    xs.dedup();
    xs
}

/// The base configuration on the array of `rows` rows (docs/model.md §10): the base's element
/// count `N` (elements per row × rows) as `N / rows` elements per row, the base's element spacing
/// in both directions, the base's partition over the linear index `n = q·N_y + p`.
///
/// # Errors
/// [`NflocError::InvalidConfig`] naming `array.elements` if `N` is not a multiple of `rows`.
pub fn on_array(base: &Config, rows: usize) -> Result<Config, NflocError> {
    let n = base.array.elements * base.array.rows;
    if rows == 0 || !n.is_multiple_of(rows) {
        return Err(NflocError::InvalidConfig(format!(
            "array.elements = {} × array.rows = {} = {n} elements cannot be laid out in {rows} rows",
            base.array.elements, base.array.rows
        )));
    }
    let mut c = base.clone();
    c.array.elements = n / rows;
    c.array.rows = rows;
    c.array.row_spacing_m = base.array.spacing_m;
    Ok(c)
}

/// The Fraunhofer distance `2D²/λ_c` of the base's element count laid out in `rows` rows, metres
/// (docs/model.md §1, §10: `D` the diagonal of the aperture).
pub fn fraunhofer_m(base: &Config, rows: usize) -> Result<f64, NflocError> {
    let c = on_array(base, rows)?;
    let ura = Ura::new(c.array.elements, c.array.rows, c.array.spacing_m, c.array.row_spacing_m)?;
    Ok(ura.fraunhofer_distance_m(c.band.carrier_hz))
}

/// One user's `[KnownPilot, Conditional]` PEBs, metres (`None`: singular).
pub type UserPebs = [Option<f64>; 2];

/// The user-averaged KnownPilot and Conditional PEBs (expected, the scenario's `L`;
/// docs/model.md §7, §10) of a planar setup through the analog preset `which` (focus presets on
/// user 0), and the per-user ones (`[KnownPilot, Conditional]` per user); `None` where the FIM is
/// singular.
pub fn preset_bounds(setup: &PlanarSetup, which: AnalogPreset) -> Result<(Pebs, Vec<UserPebs>), NflocError> {
    bounds_of(setup, &planar_preset(setup, which, 0, 1)?)
}

/// [`preset_bounds`] through the analog configuration `a`.
pub fn bounds_of(setup: &PlanarSetup, a: &AnalogConfig) -> Result<(Pebs, Vec<UserPebs>), NflocError> {
    let sc = &setup.scenario;
    let comb = Combiner::new(a, sc.band());
    let peb = |b| planar_expected_fim(sc, &comb, b).and_then(|f| f.peb()).ok();
    let (kp, c) = (peb(FimBound::KnownPilot), peb(FimBound::Conditional));
    let mean = |p: &Option<fim_crb::PlanarPositionErrorBound>| {
        p.as_ref().map(|p| p.user_mean_m).filter(|v| v.is_finite() && *v > 0.0)
    };
    let per = |p: &Option<fim_crb::PlanarPositionErrorBound>, k: usize| {
        p.as_ref().and_then(|p| p.per_user_m.get(k).copied()).filter(|v| v.is_finite() && *v > 0.0)
    };
    let users = (0..sc.users().len()).map(|k| [per(&kp, k), per(&c, k)]).collect();
    Ok((Pebs { known_pilot_m: mean(&kp), conditional_m: mean(&c), ..Pebs::default() }, users))
}

/// The `near-far` figure.
pub struct NearFar;

impl Experiment for NearFar {
    fn figure(&self) -> Figure {
        Figure::NearFar
    }

    fn title(&self) -> &'static str {
        "Near/far-field transition: PEB vs range (Table I band, ps-focus on user 0)"
    }

    fn plan(&self, quick: bool, _trials: Option<usize>) -> Plan {
        Plan {
            x_label: "range d of both users [m]",
            x_axis: XAxis::LogDecades,
            y_label: "PEB (user-averaged) [m]",
            xs: ranges(quick),
            schemes: NearFarScheme::ALL.iter().map(|&s| SchemeDef::new(s, Setting::PsFocus)).collect(),
            trials: 0,
        }
    }

    /// One unit per array, every range.
    fn units(&self, plan: &Plan) -> Vec<Unit> {
        per_scheme_units(plan, 0..0)
    }

    fn set_x(&self, config: &mut Config, x: f64) {
        for u in &mut config.users {
            u.range_m = x;
            u.elevation_rad = 0.0;
        }
    }

    fn run_unit(&self, cx: &UnitContext, unit: &Unit) -> Result<Vec<Row>, NflocError> {
        let id = NearFarScheme::ALL[unit.scheme];
        let mut rows = Vec::new();
        for (xi, &x) in cx.plan.xs.iter().enumerate() {
            let mut c = on_array(cx.base, id.rows())?;
            self.set_x(&mut c, x);
            let (p, _) = preset_bounds(&c.planar_setup()?, id.preset())?;
            rows.push(Row::new(unit, xi, Vec::new(), p));
        }
        Ok(rows)
    }

    /// One panel: each array's Conditional and KnownPilot PEBs.
    fn panels(&self, _plan: &Plan, t: &[TableRow]) -> Vec<Panel> {
        let mut series = Vec::new();
        for s in NearFarScheme::ALL {
            for b in [BoundKind::Conditional, BoundKind::KnownPilot] {
                series.push(Series::bound(s.label(), b, format!("{}: {}", s.label(), b.name()), t));
            }
        }
        vec![Panel { caption: None, series }]
    }

    /// The panel with each array's Fraunhofer distance marked by a vertical line and labelled.
    fn plot(&self, f: &Finished, stem: &std::path::Path) -> Result<(), ExperimentError> {
        let t = table_rows(f.spec, f.done);
        let panels = self.panels(f.plan, &t);
        let ys: Vec<f64> = panels
            .iter()
            .flat_map(|p| &p.series)
            .flat_map(|s| s.pts.iter().map(|q| q.1))
            .filter(|v| v.is_finite() && *v > 0.0)
            .collect();
        let (lo, hi) = ys.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |a, &v| (a.0.min(v), a.1.max(v)));
        let mut gaps = Vec::new();
        if lo.is_finite() {
            let (a, b) = plot::decade_range(lo, hi);
            let (bottom, top) = (10f64.powf(a), 10f64.powf(b));
            // The planar array's label at the top, the linear array's at the bottom (where no
            // curve runs: the Conditional PEBs rise to the top right, the KnownPilot ones stay
            // low), each to the right of its line.
            for (s, at) in [
                (NearFarScheme::Planar, 10f64.powf(b - 0.02 * (b - a))),
                (NearFarScheme::Linear, 10f64.powf(a + 0.12 * (b - a))),
            ] {
                let Ok(df) = fraunhofer_m(&f.spec.config, s.rows()) else { continue };
                let name = s.label().split(" (").next().unwrap_or("");
                gaps.push(Gap {
                    x: df,
                    lo: bottom,
                    hi: top,
                    label: vec![format!("d_F = {} m", fmt_sig(df, 3)), name.to_string()],
                    label_at: (df, at),
                    right_aligned: false,
                });
            }
        }
        plot::lines_with_gaps(stem, self.title(), f.plan, panels, false, &gaps)?;
        Ok(())
    }

    fn x_text(&self, x: f64) -> String {
        format!("{} m", fmt_sig(x, 4))
    }

    fn claims(&self, cx: &mut Ctx) -> Vec<ClaimResult> {
        let t = cx.load(Figure::NearFar, read_tidy);
        claims_near_far(cx, &t)
    }
}

const C16_WORDS: &str = "(issue 14, not the paper) the Conditional PEB grows like d² beyond the Fraunhofer distance, and already inside it: d_F marks no change of slope";

const C17_WORDS: &str = "(issue 14, ours) with Table I's partition over the linear index, ps-focus on the planar 64 × 4 array loses range information faster than d² beyond its d_F";

/// A measured slope: its value and the ranges it spans, metres.
type Slope = (f64, f64, f64);

/// The log-log slope `ln(P(b)/P(a)) / ln(b/a)` of a scheme's user-averaged Conditional PEB
/// between its row at the smallest x ≥ `from` and its row at the largest x ≤ `to` (either within
/// 1e-3 relative: the CSV's ranges have 4 significant digits, `d_F` is computed).
fn slope(cx: &mut Ctx, t: &[TidyRow], id: NearFarScheme, from: f64, to: f64) -> Result<Slope, String> {
    let f = Figure::NearFar;
    let rows = cx.series(f, t, id)?;
    let near = |x: f64, y: f64| (x - y).abs() <= 1e-3 * y;
    let a = rows.iter().find(|r| r.x >= from || near(r.x, from));
    let b = rows.iter().rev().find(|r| r.x <= to || near(r.x, to));
    let (a, b) = match (a, b) {
        (Some(a), Some(b)) if b.x > a.x => (a, b),
        _ => {
            return Err(format!(
                "\"{}\" has fewer than two rows from {} m to {} m",
                id.label(),
                fmt_sig(from, 4),
                fmt_sig(to, 4)
            ));
        }
    };
    let (pa, pb) = (bound_of(f, a, Bound::Conditional)?.value, bound_of(f, b, Bound::Conditional)?.value);
    Ok(((pb / pa).ln() / (b.x / a.x).ln(), a.x, b.x))
}

fn slope_text(name: &str, s: &Result<Slope, String>) -> String {
    match s {
        Ok((v, a, b)) => format!("{name} {} ({} m to {} m)", fmt_sig(*v, 4), fmt_sig(*a, 4), fmt_sig(*b, 4)),
        Err(e) => format!("{name}: {e}"),
    }
}

/// C16 and C17 (bounds only: exact). C16: the log-log slope of the user-averaged Conditional PEB
/// is 2 within ±0.1 beyond `d_F` (linear, ps-focus and fully digital: `d_F` to `2 d_F`; planar
/// fully digital: `2 d_F` to the largest range) and inside it (linear, both settings: 1 m to
/// `d_F`). The tolerance: the curvature-only range information falls like `d⁻⁴` while
/// `d ≫ D` (Fresnel), with corrections of relative order `D/d` ≤ 0.13 at 1 m for the linear
/// array. C17: ps-focus on the planar array, `2 d_F` to the largest range: slope within
/// [2.8, 3.2] (measured 3.03).
fn claims_near_far(cx: &mut Ctx, t: &Loaded<Vec<TidyRow>>) -> Vec<ClaimResult> {
    use NearFarScheme::*;
    let f = Figure::NearFar;
    let base = Config::default();
    let t16 = "log-log slope of the user-averaged Conditional PEB (no noise) within [1.9, 2.1]: beyond d_F (linear 256 × 1, ps-focus and fully digital: d_F to 2 d_F; planar 64 × 4 fully digital: 2 d_F to the largest range) and inside d_F (linear, both settings: 1 m to d_F)".to_string();
    let t17 = "log-log slope of the user-averaged Conditional PEB of planar 64 × 4 (ps-focus) from 2 d_F to the largest range within [2.8, 3.2] (no noise)".to_string();
    let (t, dfp, dfl) = match (t, fraunhofer_m(&base, 4), fraunhofer_m(&base, 1)) {
        (Loaded::Ok(t), Ok(p), Ok(l)) => (t, p, l),
        (Loaded::Failed(w), ..) => {
            return vec![
                unchecked("C16", f, C16_WORDS, t16, w.clone()),
                unchecked("C17", f, C17_WORDS, t17, w.clone()),
            ];
        }
        (_, Err(e), _) | (.., Err(e)) => {
            return vec![
                unchecked("C16", f, C16_WORDS, t16, e.to_string()),
                unchecked("C17", f, C17_WORDS, t17, e.to_string()),
            ];
        }
    };
    let top = f64::INFINITY;
    let cases: [(NearFarScheme, &str, f64, f64); 5] = [
        (Linear, "from d_F to 2 d_F", dfl, 2.0 * dfl),
        (LinearDigital, "from d_F to 2 d_F", dfl, 2.0 * dfl),
        (PlanarDigital, "beyond 2 d_F", 2.0 * dfp, top),
        (Linear, "from 1 m to d_F", 1.0, dfl),
        (LinearDigital, "from 1 m to d_F", 1.0, dfl),
    ];
    let mut checks = Vec::new();
    let mut parts = Vec::new();
    for (id, what, a, b) in cases {
        let s = slope(cx, t, id, a, b);
        parts.push(slope_text(&format!("{} {what}", id.label()), &s));
        checks.push(check(
            format!("slope of {} {what}", id.label()),
            "",
            Threshold::Within(1.9, 2.1),
            s.map(|v| Estimate::exact(v.0)),
        ));
    }
    let p = slope(cx, t, Planar, 2.0 * dfp, top);
    let c16 = ClaimResult {
        id: "C16",
        figure: f,
        words: C16_WORDS,
        threshold: t16,
        checks,
        data: format!(
            "d_F: linear {} m, planar {} m; slopes: {}",
            fmt_sig(dfl, 4),
            fmt_sig(dfp, 4),
            parts.join("; ")
        ),
    };
    let c17 = ClaimResult {
        id: "C17",
        figure: f,
        words: C17_WORDS,
        threshold: t17,
        data: slope_text(&format!("{} beyond 2 d_F", Planar.label()), &p),
        checks: vec![check(
            format!("slope of {} beyond 2 d_F", Planar.label()),
            "",
            Threshold::Within(2.8, 3.2),
            p.map(|v| Estimate::exact(v.0)),
        )],
    };
    vec![c16, c17]
}
