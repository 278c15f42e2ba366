//! Pictures of the figures (PNG and SVG from the same drawing code).
//!
//! Conventions (docs/decisions.md, "Pictures"):
//! - every legend is drawn outside the data area (beside the panels, or in an empty cell of the
//!   panel grid), so it can never cover a curve;
//! - one colour (Okabe–Ito, colour-blind safe) and one marker per scheme, fixed by the scheme's
//!   name, so a scheme looks the same in every figure;
//! - solid lines with filled markers are RMSEs of an estimator; bounds are drawn with hollow
//!   markers and one dash pattern per bound (Conditional: dashes, KnownPilot: dots,
//!   paper-style: dash-dot, PilotGain: dash-dot-dot, PilotClock: long dashes), each named in the
//!   legend;
//! - RMSE and PEB axes are logarithmic with ticks at the decades (labelled 10⁻³, …) and minor
//!   ticks at 2…9 × each decade; integer axes (iteration) have ticks only at integers; `N_t` and
//!   `M` are on a logarithmic axis with ticks at the values used;
//! - every polyline is clipped to the plotting area in axis coordinates (logarithmic axes are
//!   clipped in log₁₀ units, where the drawn segments are straight) and drawn segment by segment,
//!   so no line or line join can leave the axes;
//! - a figure with more than [`MAX_SERIES_PER_PANEL`] series is split into panels
//!   (crb-vs-snr: one panel per bound; convergence: Algorithm 2 and the fixed settings).

use std::path::Path;
use std::sync::Once;

use plotters::coord::Shift;
use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint};
use plotters::prelude::*;
use plotters::style::colors::colormaps::ViridisRGB;

use nfloc::NflocError;

use crate::engine::TableRow;
use crate::experiment::{Plan, Row};

/// The most decades labelled on a log axis; a wider axis labels every other decade.
const MAX_DECADE_LABELS: usize = 10;

/// The most series one panel holds; a figure with more is split into panels.
pub(crate) const MAX_SERIES_PER_PANEL: usize = 9;

/// The Okabe–Ito palette without its yellow (too light on white): blue, vermillion, bluish green,
/// reddish purple, sky blue, orange, black; then a dark olive (the yellow darkened until it reads
/// on white) for figures with eight schemes.
const PALETTE: [RGBColor; 8] = [
    RGBColor(0, 114, 178),
    RGBColor(213, 94, 0),
    RGBColor(0, 158, 115),
    RGBColor(204, 121, 167),
    RGBColor(86, 180, 233),
    RGBColor(230, 159, 0),
    RGBColor(0, 0, 0),
    RGBColor(140, 125, 0),
];

/// The marker of each palette slot (so schemes differ in grayscale too).
const MARKERS: [Marker; 8] = [
    Marker::Circle,
    Marker::Square,
    Marker::TriangleUp,
    Marker::Diamond,
    Marker::TriangleDown,
    Marker::Cross,
    Marker::Plus,
    Marker::Pentagon,
];

/// Palette slots: each colour with its own marker (slots `0..8`), then each colour again with
/// the marker three places on (slots `8..16`), so a figure of up to 16 schemes has a distinct
/// (colour, marker) pair per scheme and the second cycle differs from the first in grayscale too.
const SLOTS: usize = 2 * PALETTE.len();

/// The colour of a palette slot.
fn colour(slot: usize) -> RGBColor {
    PALETTE[slot % PALETTE.len()]
}

/// The marker of a palette slot.
fn marker(slot: usize) -> Marker {
    let slot = slot % SLOTS;
    MARKERS[(slot + 3 * (slot / PALETTE.len())) % MARKERS.len()]
}

/// Fixed palette slots by scheme name: the same scheme has the same colour and marker in every
/// figure. Schemes that never share a figure may share a slot. The robust Alternating series of
/// `convergence` take the colour of the paper's series with the same start, in the second cycle.
const FIXED_SLOTS: [(&str, usize); 27] = [
    ("Optimal", 0),
    ("Random", 1),
    ("Phase-only", 2),
    ("Single-carrier", 3),
    ("Optimal 2", 4),
    ("Phase-only 2", 5),
    ("Optimal (-5 dB)", 0),
    ("Optimal (-10 dB)", 4),
    ("Phase-only (-5 dB)", 2),
    ("Alternating", 3),
    ("Alternating (sigma = 0 m)", 4),
    ("Alternating (sigma = 0.5 m)", 5),
    ("Alternating (sigma = 1 m)", 6),
    ("Alternating (ours: peb-conditional)", 2),
    ("Alternating robust (sigma = 0 m)", 12),
    ("Alternating robust (sigma = 0.5 m)", 13),
    ("Alternating robust (sigma = 1 m)", 14),
    ("Alternating robust (random start)", 11),
    ("Optimal (peb-conditional)", 10),
    ("Algorithm 1 (Optimal)", 0),
    ("Algorithm 2", 3),
    ("true positions", 6),
    ("Optimal (pilot-gain)", 6),
    ("Optimal (pilot-clock)", 7),
    ("Algorithm 1 (ps-focus)", 0),
    ("pilot-gain (ps-focus)", 6),
    ("pilot-clock (ps-focus)", 7),
];

/// Palette slots for the schemes of one figure: a scheme's fixed slot if no earlier scheme of
/// the figure holds it, else the slot of its base name (the text before ` (`) if free, else the
/// first free slot; distinct for up to `SLOTS` schemes, cycling beyond.
pub(crate) fn palette_slots(names: &[&str]) -> Vec<usize> {
    let fixed = |n: &str| FIXED_SLOTS.iter().find(|(k, _)| *k == n).map(|&(_, s)| s);
    let mut slot: Vec<Option<usize>> = vec![None; names.len()];
    let mut used = [false; SLOTS];
    for (i, n) in names.iter().enumerate() {
        if let Some(s) = fixed(n).filter(|&s| !used[s]) {
            slot[i] = Some(s);
            used[s] = true;
        }
    }
    for (i, n) in names.iter().enumerate() {
        if slot[i].is_some() {
            continue;
        }
        let base = n.split(" (").next().and_then(fixed).filter(|&s| !used[s]);
        let s = base.or_else(|| (0..SLOTS).find(|&s| !used[s])).unwrap_or(i % SLOTS);
        slot[i] = Some(s);
        used[s] = true;
    }
    slot.into_iter().map(|s| s.unwrap_or(0)).collect()
}

/// A marker shape.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
enum Marker {
    Circle,
    Square,
    TriangleUp,
    Diamond,
    TriangleDown,
    Cross,
    Plus,
    Pentagon,
}

/// The bounds of the tables: the four named bounds (docs/model.md §7, §11) and the paper-style
/// CRB (KnownPilot with `L = 1`, docs/model.md §7).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BoundKind {
    /// The KnownPilot PEB.
    KnownPilot,
    /// The PilotGain PEB.
    PilotGain,
    /// The PilotClock PEB.
    PilotClock,
    /// The Conditional PEB.
    Conditional,
    /// The paper-style PEB (KnownPilot, `L = 1`).
    PaperStyle,
}

impl BoundKind {
    /// Every bound, in legend order: the ladder tightest first, then the paper-style CRB.
    pub const ALL: [BoundKind; 5] = [
        BoundKind::KnownPilot,
        BoundKind::PilotGain,
        BoundKind::PilotClock,
        BoundKind::Conditional,
        BoundKind::PaperStyle,
    ];

    /// The legend name.
    pub fn name(self) -> &'static str {
        match self {
            BoundKind::Conditional => "Conditional PEB",
            BoundKind::KnownPilot => "KnownPilot PEB",
            BoundKind::PaperStyle => "paper-style PEB",
            BoundKind::PilotGain => "PilotGain PEB",
            BoundKind::PilotClock => "PilotClock PEB",
        }
    }

    pub(crate) fn value(self, r: &TableRow) -> Option<f64> {
        match self {
            BoundKind::Conditional => r.peb_cond,
            BoundKind::KnownPilot => r.peb_known,
            BoundKind::PaperStyle => r.peb_paper,
            BoundKind::PilotGain => r.peb_pilot_gain,
            BoundKind::PilotClock => r.peb_pilot_clock,
        }
    }

    /// On/off lengths in pixels along the line (stroke width 2): dashes, dots, dash-dot,
    /// dash-dot-dot, long dashes.
    fn pattern(self) -> &'static [f64] {
        match self {
            BoundKind::Conditional => &[10.0, 5.0],
            BoundKind::KnownPilot => &[2.5, 4.0],
            BoundKind::PaperStyle => &[12.0, 4.0, 2.5, 4.0],
            BoundKind::PilotGain => &[12.0, 4.0, 2.5, 4.0, 2.5, 4.0],
            BoundKind::PilotClock => &[22.0, 6.0],
        }
    }
}

/// What a series shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// An estimator's RMSE (or an estimate track): solid, filled markers.
    Rmse,
    /// A bound: its dash pattern, hollow markers.
    Bound(BoundKind),
}

impl Kind {
    fn pattern(self) -> &'static [f64] {
        match self {
            Kind::Rmse => &[],
            Kind::Bound(b) => b.pattern(),
        }
    }
}

/// A series: legend text, the scheme it belongs to (its colour), what it is, points in data
/// units.
#[derive(Debug, Clone)]
pub struct Series {
    /// Legend text.
    pub name: String,
    /// The scheme (its colour and marker).
    pub scheme: String,
    /// RMSE or bound.
    pub kind: Kind,
    /// Points in data units.
    pub pts: Vec<(f64, f64)>,
}

/// A panel: an optional caption and its series.
#[derive(Debug, Clone)]
pub struct Panel {
    /// The caption above the panel.
    pub caption: Option<String>,
    /// The series drawn in it.
    pub series: Vec<Series>,
}

impl Series {
    /// The points of `scheme` in the table `t` read by `f` (positive finite values only).
    fn points(scheme: &str, t: &[TableRow], f: &dyn Fn(&TableRow) -> Option<f64>) -> Vec<(f64, f64)> {
        t.iter()
            .filter(|r| r.scheme == scheme)
            .filter_map(|r| f(r).filter(|v| v.is_finite() && *v > 0.0).map(|v| (r.x, v)))
            .filter(|p| p.0.is_finite())
            .collect()
    }

    /// The RMSE of `scheme` (legend: the scheme's name).
    pub fn rmse(scheme: &str, t: &[TableRow]) -> Series {
        Series {
            name: scheme.to_string(),
            scheme: scheme.to_string(),
            kind: Kind::Rmse,
            pts: Series::points(scheme, t, &|r| r.rmse),
        }
    }

    /// The bound `b` of `scheme`, with legend text `name`.
    pub fn bound(scheme: &str, b: BoundKind, name: String, t: &[TableRow]) -> Series {
        Series {
            name,
            scheme: scheme.to_string(),
            kind: Kind::Bound(b),
            pts: Series::points(scheme, t, &|r| b.value(r)),
        }
    }
}

/// The panel of a line figure: each scheme's RMSE with its Conditional and KnownPilot PEBs.
pub fn standard_panels(plan: &Plan, t: &[TableRow]) -> Vec<Panel> {
    let mut series = Vec::new();
    for s in plan.schemes.iter().map(|s| s.name) {
        series.push(Series::rmse(s, t));
        for b in [BoundKind::Conditional, BoundKind::KnownPilot] {
            series.push(Series::bound(s, b, format!("{s}: {}", b.name()), t));
        }
    }
    vec![Panel { caption: None, series }]
}

// ---------------------------------------------------------------------------------------------
// Pure helpers: ticks, ranges, clipping, dashes.

/// Superscript digits of an integer (`-3` → `⁻³`).
fn superscript(n: i32) -> String {
    const DIGITS: [char; 10] = ['⁰', '¹', '²', '³', '⁴', '⁵', '⁶', '⁷', '⁸', '⁹'];
    let mut s = String::new();
    if n < 0 {
        s.push('⁻');
    }
    for c in n.unsigned_abs().to_string().chars() {
        s.push(DIGITS[c.to_digit(10).unwrap_or(0) as usize]);
    }
    s
}

/// The label of the decade `10^k`.
pub(crate) fn decade_label(k: i32) -> String {
    format!("10{}", superscript(k))
}

/// A logarithmic range in log₁₀ units that encloses `[min, max]` (both > 0) by whole decades,
/// with at least a 5 %-of-a-decade margin so no point sits on the frame.
pub(crate) fn decade_range(min: f64, max: f64) -> (f64, f64) {
    let lo = (min.log10() - 0.05).floor();
    let hi = (max.log10() + 0.05).ceil();
    (lo, hi.max(lo + 1.0))
}

/// Major ticks at the decades in `[lo, hi]` (log₁₀ units) and minor ticks at `m·10^k`, `m = 2…9`.
pub(crate) fn decade_ticks(lo: f64, hi: f64) -> (Vec<f64>, Vec<f64>) {
    let eps = 1e-9;
    let (k0, k1) = ((lo - eps).ceil() as i32, (hi + eps).floor() as i32);
    let major: Vec<f64> = (k0..=k1).map(f64::from).collect();
    let mut minor = Vec::new();
    for k in (k0 - 1)..=k1 {
        for m in 2..=9 {
            let v = f64::from(k) + f64::from(m).log10();
            if v > lo && v < hi {
                minor.push(v);
            }
        }
    }
    (major, minor)
}

/// The 1-2-5 step that puts about `target` ticks on `[lo, hi]`; at least 1 if `integer`.
pub(crate) fn nice_step(lo: f64, hi: f64, target: usize, integer: bool) -> f64 {
    let raw = (hi - lo).abs() / target.max(1) as f64;
    if !(raw.is_finite() && raw > 0.0) {
        return 1.0;
    }
    let p = 10f64.powf(raw.log10().floor());
    let m = raw / p;
    // The 1-2-5 value nearest to `m` on a log scale (geometric midpoints 1.5, 3.5, 7.5 rounded).
    let step = p * if m < 1.5 {
        1.0
    } else if m < 3.5 {
        2.0
    } else if m < 7.5 {
        5.0
    } else {
        10.0
    };
    if integer { step.max(1.0).round() } else { step }
}

/// Ticks at the multiples of `step` in `[lo, hi]`.
pub(crate) fn ticks(lo: f64, hi: f64, step: f64) -> Vec<f64> {
    let eps = 1e-9 * step;
    let (i0, i1) = (((lo - eps) / step).ceil() as i64, ((hi + eps) / step).floor() as i64);
    (i0..=i1).map(|i| i as f64 * step).collect()
}

/// Decimals that show every multiple of a 1-2-5 `step` exactly (0 for steps of 1 or more).
fn decimals(step: f64) -> usize {
    (-step.log10().floor()).max(0.0) as usize
}

/// A tick value to 3 significant digits without a trailing `.0` (`32`, `0.5`, `1.25e4`).
fn value_label(v: f64) -> String {
    if v != 0.0 && (v.abs() >= 1e4 || v.abs() < 1e-3) {
        return format!("{v:.2e}");
    }
    let d = (2 - v.abs().log10().floor() as i64).clamp(0, 6) as usize;
    let s = format!("{v:.d$}");
    if s.contains('.') { s.trim_end_matches('0').trim_end_matches('.').to_string() } else { s }
}

/// How the labels of an axis read.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Labels {
    /// Linear values with this many decimals.
    Decimals(usize),
    /// log₁₀ units labelled `10^k`.
    Decades,
    /// log₁₀ units labelled with the value.
    Values,
    /// Named positions (a categorical axis, e.g. "cont." beside the bit counts); any other
    /// position by its value.
    Named(&'static [(f64, &'static str)]),
}

/// One axis in axis units (log₁₀ of the value if `log`): range, major and minor ticks, labels.
#[derive(Debug, Clone)]
pub(crate) struct Axis {
    pub lo: f64,
    pub hi: f64,
    pub log: bool,
    pub major: Vec<f64>,
    pub minor: Vec<f64>,
    labels: Labels,
}

impl Axis {
    /// Axis units of a value (`None` if not finite or, on a log axis, not positive).
    pub(crate) fn to_axis(&self, v: f64) -> Option<f64> {
        let t = if self.log { if v > 0.0 { v.log10() } else { f64::NAN } } else { v };
        Some(t).filter(|t| t.is_finite())
    }

    fn label(&self, t: f64) -> String {
        match self.labels {
            Labels::Decimals(d) => format!("{:.d$}", t + 0.0),
            Labels::Decades => {
                let k = t.floor();
                let m = 10f64.powf(t - k).round();
                if m > 1.0 && m < 10.0 {
                    format!("{m}×{}", decade_label(k as i32))
                } else {
                    decade_label(t.round() as i32)
                }
            }
            Labels::Values => value_label(10f64.powf(t)),
            Labels::Named(names) => names
                .iter()
                .find(|(p, _)| (p - t).abs() < 1e-9)
                .map_or_else(|| value_label(t), |(_, n)| (*n).to_string()),
        }
    }

    /// A linear axis over data `[min, max]` with a 3 % margin and 1-2-5 ticks (integers only if
    /// `integer`).
    pub(crate) fn linear(min: f64, max: f64, integer: bool) -> Axis {
        let (min, max) = if max > min { (min, max) } else { (min - 1.0, min + 1.0) };
        let pad = 0.03 * (max - min);
        Axis::span(min - pad, max + pad, integer)
    }

    /// A linear axis over exactly `[lo, hi]` with 1-2-5 ticks (integers only if `integer`).
    pub(crate) fn span(lo: f64, hi: f64, integer: bool) -> Axis {
        let step = nice_step(lo, hi, 8, integer);
        Axis {
            lo,
            hi,
            log: false,
            major: ticks(lo, hi, step),
            minor: Vec::new(),
            labels: Labels::Decimals(if integer { 0 } else { decimals(step) }),
        }
    }

    /// A log₁₀ axis over data `[min, max]` (both > 0) by whole decades, ticks at the decades
    /// (every other decade labelled, the rest minor, beyond [`MAX_DECADE_LABELS`]).
    pub(crate) fn decades(min: f64, max: f64) -> Axis {
        let (lo, hi) = decade_range(min, max);
        let (mut major, mut minor) = decade_ticks(lo, hi);
        if major.len() > MAX_DECADE_LABELS {
            minor.extend(major.iter().skip(1).step_by(2).copied());
            major = major.iter().step_by(2).copied().collect();
        } else if hi - lo <= 1.0 + 1e-9 {
            // A single decade: label 2 and 5 times it too (2×10⁻¹, 5×10⁻¹).
            let k = lo.round();
            for m in [2f64, 5.0] {
                let t = k + m.log10();
                major.push(t);
                minor.retain(|v| (v - t).abs() > 1e-9);
            }
            major.sort_by(f64::total_cmp);
        }
        Axis { lo, hi, log: true, major, minor, labels: Labels::Decades }
    }

    /// A log₁₀ axis over the whole decades that enclose `[min, max]` (both > 0), without a
    /// margin (a point on a decade may sit on the frame), ticked as [`Axis::decades`].
    pub(crate) fn whole_decades(min: f64, max: f64) -> Axis {
        let (min, max) =
            if min > 0.0 && min.is_finite() && max.is_finite() { (min, max) } else { (1.0, 10.0) };
        // 1e-9 decades of slack: an x of exactly 10^k is on the decade, not one decade further.
        let lo = (min.log10() + 1e-9).floor();
        let hi = (max.log10() - 1e-9).ceil().max(lo + 1.0);
        let (major, minor) = decade_ticks(lo, hi);
        Axis { lo, hi, log: true, major, minor, labels: Labels::Decades }
    }

    /// A log₁₀ axis with ticks exactly at `values` (all > 0), 5 % of the span as margin.
    pub(crate) fn log_at(values: &[f64]) -> Axis {
        let mut t: Vec<f64> =
            values.iter().filter(|v| **v > 0.0 && v.is_finite()).map(|v| v.log10()).collect();
        t.sort_by(f64::total_cmp);
        t.dedup();
        let (min, max) = (t.first().copied().unwrap_or(0.0), t.last().copied().unwrap_or(1.0));
        let (min, max) = if max > min { (min, max) } else { (min - 0.5, min + 0.5) };
        let pad = 0.05 * (max - min);
        Axis { lo: min - pad, hi: max + pad, log: true, major: t, minor: Vec::new(), labels: Labels::Values }
    }

    fn coord(&self) -> Ticked {
        Ticked { lo: self.lo, hi: self.hi, major: self.major.clone(), minor: self.minor.clone() }
    }
}

/// An `f64` coordinate with the ticks of an [`Axis`]: major ticks (labelled, bold mesh lines)
/// and minor ticks (light mesh lines). (plotters' `WithKeyPoints` over `f64` has no label
/// formatter, so the mesh could not be drawn with it.)
struct Ticked {
    lo: f64,
    hi: f64,
    major: Vec<f64>,
    minor: Vec<f64>,
}

impl Ranged for Ticked {
    type ValueType = f64;
    type FormatOption = DefaultFormatting;

    fn range(&self) -> std::ops::Range<f64> {
        self.lo..self.hi
    }

    /// The affine map of plotters' `f64` ranges.
    fn map(&self, v: &f64, limit: (i32, i32)) -> i32 {
        let f = (v - self.lo) / (self.hi - self.lo);
        limit.0 + (f64::from(limit.1 - limit.0) * f + 1e-3).floor() as i32
    }

    fn key_points<H: KeyPointHint>(&self, hint: H) -> Vec<f64> {
        if hint.weight().allow_light_points() { self.minor.clone() } else { self.major.clone() }
    }
}

/// Clips a polyline (axis units) to the rectangle `[x0, x1] × [y0, y1]` (Liang–Barsky per
/// segment). Returns the visible pieces, each a polyline of at least two points; a non-finite
/// point breaks the line.
pub(crate) fn clip_polyline(pts: &[(f64, f64)], x: (f64, f64), y: (f64, f64)) -> Vec<Vec<(f64, f64)>> {
    let mut out: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut cur: Vec<(f64, f64)> = Vec::new();
    let fin = |p: &(f64, f64)| p.0.is_finite() && p.1.is_finite();
    let flush = |cur: &mut Vec<(f64, f64)>, out: &mut Vec<Vec<(f64, f64)>>| {
        if cur.len() >= 2 {
            out.push(std::mem::take(cur));
        } else {
            cur.clear();
        }
    };
    for w in pts.windows(2) {
        let (a, b) = (w[0], w[1]);
        if !(fin(&a) && fin(&b)) {
            flush(&mut cur, &mut out);
            continue;
        }
        match clip_segment(a, b, x, y) {
            Some((p, q)) => {
                let joined = cur.last().is_some_and(|l| *l == p) && p == a;
                if !joined {
                    flush(&mut cur, &mut out);
                    cur.push(p);
                }
                cur.push(q);
                if q != b {
                    flush(&mut cur, &mut out);
                }
            }
            None => flush(&mut cur, &mut out),
        }
    }
    flush(&mut cur, &mut out);
    out
}

/// Liang–Barsky: the part of segment `a b` inside the rectangle, or `None`. Endpoints inside
/// are returned unchanged; computed ones are clamped onto the boundary.
fn clip_segment(
    a: (f64, f64),
    b: (f64, f64),
    x: (f64, f64),
    y: (f64, f64),
) -> Option<((f64, f64), (f64, f64))> {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (p, q) in [(-dx, a.0 - x.0), (dx, x.1 - a.0), (-dy, a.1 - y.0), (dy, y.1 - a.1)] {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else {
            let r = q / p;
            if p < 0.0 {
                t0 = t0.max(r);
            } else {
                t1 = t1.min(r);
            }
        }
    }
    if t0 > t1 {
        return None;
    }
    let at = |t: f64, e: (f64, f64)| {
        if t == 0.0 {
            a
        } else if t == 1.0 {
            e
        } else {
            ((a.0 + t * dx).clamp(x.0, x.1), (a.1 + t * dy).clamp(y.0, y.1))
        }
    };
    Some((at(t0, b), at(t1, b)))
}

/// Splits a polyline into the "on" segments of a dash pattern measured in pixels along the line
/// (`px` maps a point to pixels; the pattern continues across vertices). An empty pattern gives
/// every segment (solid). Dash ends are interpolated in the input's units, which is exact when
/// `px` is affine.
pub(crate) fn dash_polyline(
    pts: &[(f64, f64)],
    px: impl Fn((f64, f64)) -> (f64, f64),
    pattern: &[f64],
) -> Vec<[(f64, f64); 2]> {
    let mut out = Vec::new();
    if pattern.is_empty() || pattern.iter().sum::<f64>() <= 0.0 {
        for w in pts.windows(2) {
            if w[0] != w[1] {
                out.push([w[0], w[1]]);
            }
        }
        return out;
    }
    let (mut idx, mut left) = (0usize, pattern[0]);
    for w in pts.windows(2) {
        let (a, b) = (w[0], w[1]);
        let (pa, pb) = (px(a), px(b));
        let len = (pb.0 - pa.0).hypot(pb.1 - pa.1);
        if !(len.is_finite() && len > 0.0) {
            continue;
        }
        let lerp = |s: f64| (a.0 + s * (b.0 - a.0), a.1 + s * (b.1 - a.1));
        let mut s = 0.0;
        while s < len {
            let e = (s + left).min(len);
            if idx % 2 == 0 && e > s {
                out.push([lerp(s / len), lerp(e / len)]);
            }
            left -= e - s;
            s = e;
            if left <= 1e-12 {
                idx = (idx + 1) % pattern.len();
                left = pattern[idx];
            }
        }
    }
    out
}

// ---------------------------------------------------------------------------------------------
// Drawing.

fn fonts() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // DejaVu Sans is embedded (no system font needed); registering twice cannot happen.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, dejavu::sans::regular());
    });
}

fn err(path: &Path, e: impl std::fmt::Display) -> NflocError {
    NflocError::Write { path: path.display().to_string(), source: std::io::Error::other(e.to_string()) }
}

/// Draws with `$draw(area)` into `stem.png` and `stem.svg` of `$size` pixels (the same drawing
/// code on both backends).
macro_rules! both {
    ($stem:expr, $size:expr, $draw:expr) => {{
        fonts();
        let stem: &Path = $stem;
        let size: (u32, u32) = $size;
        let png = stem.with_extension("png");
        let svg = stem.with_extension("svg");
        {
            let area = BitMapBackend::new(&png, size).into_drawing_area();
            area.fill(&WHITE).map_err(|e| err(&png, e))?;
            $draw(&area).map_err(|e| err(&png, e))?;
            area.present().map_err(|e| err(&png, e))?;
        }
        {
            let area = SVGBackend::new(&svg, size).into_drawing_area();
            area.fill(&WHITE).map_err(|e| err(&svg, e))?;
            $draw(&area).map_err(|e| err(&svg, e))?;
            area.present().map_err(|e| err(&svg, e))?;
        }
        Ok(())
    }};
}

fn e(x: &dyn std::fmt::Display) -> String {
    x.to_string()
}

const FONT: &str = "sans-serif";
const LABEL_PX: u32 = 18;
const LEGEND_PX: u32 = 15;
const LEGEND_ROW: i32 = 24;
const LEGEND_SAMPLE: i32 = 46;

/// Draws a marker of radius `r` pixels at `at`.
fn draw_marker<DB: DrawingBackend, CT: CoordTranslate>(
    area: &DrawingArea<DB, CT>,
    at: CT::From,
    m: Marker,
    colour: RGBColor,
    filled: bool,
    r: i32,
) -> Result<(), String>
where
    CT::From: Clone + 'static,
{
    let line = ShapeStyle { color: colour.to_rgba(), filled: false, stroke_width: 2 };
    let fill = ShapeStyle { color: colour.to_rgba(), filled: true, stroke_width: 1 };
    let poly: Option<Vec<(i32, i32)>> = match m {
        Marker::Square => Some(vec![(-r, -r), (r, -r), (r, r), (-r, r)]),
        Marker::TriangleUp => Some(vec![(0, -r - 1), (r + 1, r), (-r - 1, r)]),
        Marker::TriangleDown => Some(vec![(0, r + 1), (r + 1, -r), (-r - 1, -r)]),
        Marker::Diamond => Some(vec![(0, -r - 1), (r + 1, 0), (0, r + 1), (-r - 1, 0)]),
        Marker::Pentagon => Some(
            (0..5)
                .map(|i| {
                    let a = std::f64::consts::TAU * f64::from(i) / 5.0;
                    let r = f64::from(r) + 1.0;
                    ((r * a.sin()).round() as i32, (-r * a.cos()).round() as i32)
                })
                .collect(),
        ),
        _ => None,
    };
    match (m, poly) {
        (_, Some(p)) if filled => {
            area.draw(&(EmptyElement::at(at) + Polygon::new(p, fill))).map_err(|x| e(&x))
        }
        (_, Some(mut p)) => {
            p.push(p[0]);
            area.draw(&(EmptyElement::at(at) + PathElement::new(p, line))).map_err(|x| e(&x))
        }
        (Marker::Circle, None) => area
            .draw(&(EmptyElement::at(at) + Circle::new((0, 0), r, if filled { fill } else { line })))
            .map_err(|x| e(&x)),
        (Marker::Cross, None) => {
            area.draw(&(EmptyElement::at(at) + Cross::new((0, 0), r + 1, line))).map_err(|x| e(&x))
        }
        _ => area
            .draw(
                &(EmptyElement::at(at)
                    + PathElement::new(vec![(-r - 1, 0), (r + 1, 0)], line)
                    + PathElement::new(vec![(0, -r - 1), (0, r + 1)], line)),
            )
            .map_err(|x| e(&x)),
    }
}

/// One legend line: text and what its sample shows.
struct LegendItem {
    text: String,
    colour: RGBColor,
    /// Dash pattern of the sample line (`None`: no line; empty: solid).
    line: Option<&'static [f64]>,
    marker: Option<(Marker, bool)>,
}

impl LegendItem {
    fn header(text: &str) -> Self {
        Self { text: text.into(), colour: BLACK, line: None, marker: None }
    }
}

fn text_width(text: &str, px: u32) -> u32 {
    (FONT, px).into_font().box_size(text).map(|b| b.0).unwrap_or(text.chars().count() as u32 * px * 6 / 10)
}

/// The width a legend needs.
fn legend_width(items: &[LegendItem]) -> u32 {
    let w = items.iter().map(|i| text_width(&i.text, LEGEND_PX)).max().unwrap_or(0);
    w + LEGEND_SAMPLE as u32 + 40
}

/// Draws a legend into `area` (which holds no data), top-aligned at `top` pixels.
fn draw_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    items: &[LegendItem],
    top: i32,
) -> Result<(), String> {
    let font = (FONT, LEGEND_PX).into_font().color(&BLACK);
    let x0 = 12;
    for (i, it) in items.iter().enumerate() {
        let y = top + i as i32 * LEGEND_ROW;
        let has_sample = it.line.is_some() || it.marker.is_some();
        let tx = if has_sample { x0 + LEGEND_SAMPLE + 10 } else { x0 };
        if let Some(pat) = it.line {
            let style = ShapeStyle { color: it.colour.to_rgba(), filled: false, stroke_width: 2 };
            let seg =
                dash_polyline(&[(x0 as f64, y as f64), ((x0 + LEGEND_SAMPLE) as f64, y as f64)], |p| p, pat);
            for s in seg {
                let a = (s[0].0.round() as i32, y);
                let b = (s[1].0.round() as i32, y);
                area.draw(&PathElement::new(vec![a, b], style)).map_err(|x| e(&x))?;
            }
        }
        if let Some((m, filled)) = it.marker {
            draw_marker(area, (x0 + LEGEND_SAMPLE / 2, y), m, it.colour, filled, 4)?;
        }
        area.draw(&Text::new(it.text.clone(), (tx, y - (LEGEND_PX as i32) / 2 - 1), font.clone()))
            .map_err(|x| e(&x))?;
    }
    Ok(())
}

/// The legend of line figures: one line per distinct series label, in drawing order.
fn legend_items(panels: &[Panel], slot: &dyn Fn(&str) -> usize, factorised: bool) -> Vec<LegendItem> {
    let mut items = Vec::new();
    if factorised {
        // Every series is a (scheme, bound) pair: schemes by colour and marker, bounds by dash.
        items.push(LegendItem::header("Schemes (colour, marker):"));
        let mut seen: Vec<String> = Vec::new();
        for s in panels.iter().flat_map(|p| &p.series) {
            if !seen.contains(&s.scheme) {
                seen.push(s.scheme.clone());
                let k = slot(&s.scheme);
                items.push(LegendItem {
                    text: s.scheme.clone(),
                    colour: colour(k),
                    line: None,
                    marker: Some((marker(k), false)),
                });
            }
        }
        items.push(LegendItem::header(""));
        items.push(LegendItem::header("Bounds (line style):"));
        for b in BoundKind::ALL {
            if panels.iter().flat_map(|p| &p.series).any(|s| s.kind == Kind::Bound(b)) {
                items.push(LegendItem {
                    text: b.name().into(),
                    colour: RGBColor(60, 60, 60),
                    line: Some(b.pattern()),
                    marker: None,
                });
            }
        }
        return items;
    }
    let mut seen: Vec<String> = Vec::new();
    for s in panels.iter().flat_map(|p| &p.series) {
        if seen.contains(&s.name) {
            continue;
        }
        seen.push(s.name.clone());
        let k = slot(&s.scheme);
        items.push(LegendItem {
            text: s.name.clone(),
            colour: colour(k),
            line: Some(s.kind.pattern()),
            marker: Some((marker(k), s.kind == Kind::Rmse)),
        });
    }
    // The key to the marker styles names only the kinds that are drawn (a bounds-only figure
    // such as `near-far` has no RMSE).
    let drawn = |rmse: bool| panels.iter().flat_map(|p| &p.series).any(|s| (s.kind == Kind::Rmse) == rmse);
    items.push(LegendItem::header(""));
    if drawn(true) {
        items.push(LegendItem::header("solid, filled: RMSE"));
    }
    if drawn(false) {
        items.push(LegendItem::header("hollow markers: bounds"));
    }
    items
}

/// The plotting-area pixel map of axis units (affine), for dash lengths.
fn pixel_map(
    range: (std::ops::Range<i32>, std::ops::Range<i32>),
    x: &Axis,
    y: &Axis,
) -> impl Fn((f64, f64)) -> (f64, f64) {
    let (xr, yr) = range;
    let (xl, xh, yl, yh) = (x.lo, x.hi, y.lo, y.hi);
    move |p: (f64, f64)| {
        (
            f64::from(xr.start) + (p.0 - xl) / (xh - xl) * f64::from(xr.end - xr.start),
            f64::from(yr.end) - (p.1 - yl) / (yh - yl) * f64::from(yr.end - yr.start),
        )
    }
}

/// A labelled gap between two values at one x (the bounds ladder): a bracket from `lo` to `hi`
/// at `x` and a label of one or more lines at `label_at` (data units; its top-left corner, or
/// its top-right corner if `right_aligned`), on a white box so that it reads over grid lines.
#[derive(Debug, Clone, PartialEq)]
pub struct Gap {
    /// Where the bracket stands, data units.
    pub x: f64,
    /// The smaller value, data units.
    pub lo: f64,
    /// The larger value, data units.
    pub hi: f64,
    /// The label's lines.
    pub label: Vec<String>,
    /// The label's anchor, data units.
    pub label_at: (f64, f64),
    /// Whether the anchor is the label's top-right corner (else its top-left).
    pub right_aligned: bool,
}

/// Draws the gaps of a panel: brackets clipped to the plotting area, labels inside it.
fn draw_gaps<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    px: &dyn Fn((f64, f64)) -> (f64, f64),
    x: &Axis,
    y: &Axis,
    gaps: &[Gap],
) -> Result<(), String> {
    let ink = ShapeStyle { color: RGBColor(40, 40, 40).to_rgba(), filled: false, stroke_width: 2 };
    let font = (FONT, LEGEND_PX).into_font().color(&RGBColor(20, 20, 20));
    let ax = |p: (f64, f64)| Some((x.to_axis(p.0)?, y.to_axis(p.1)?));
    // `px` gives absolute backend pixels; the area draws relative to its own corner.
    let base = area.get_base_pixel();
    let px = |p: (f64, f64)| {
        let q = px(p);
        (q.0 - f64::from(base.0), q.1 - f64::from(base.1))
    };
    for g in gaps {
        if let (Some(a), Some(b)) = (ax((g.x, g.lo)), ax((g.x, g.hi))) {
            for piece in clip_polyline(&[a, b], (x.lo, x.hi), (y.lo, y.hi)) {
                let (p, q) = (px(piece[0]), px(piece[piece.len() - 1]));
                let (p, q) =
                    ((p.0.round() as i32, p.1.round() as i32), (q.0.round() as i32, q.1.round() as i32));
                area.draw(&PathElement::new(vec![p, q], ink)).map_err(|x| e(&x))?;
                for end in [p, q] {
                    area.draw(&PathElement::new(vec![(end.0 - 6, end.1), (end.0 + 6, end.1)], ink))
                        .map_err(|x| e(&x))?;
                }
            }
        }
        let Some(at) = ax(g.label_at).filter(|p| inside(*p, x, y)) else { continue };
        let (ax0, ay0) = px(at);
        let w = g.label.iter().map(|l| text_width(l, LEGEND_PX)).max().unwrap_or(0) as i32 + 12;
        let h = g.label.len() as i32 * (LEGEND_PX as i32 + 5) + 8;
        let left = if g.right_aligned { ax0.round() as i32 - w } else { ax0.round() as i32 + 10 };
        let top = ay0.round() as i32;
        let bg = ShapeStyle { color: WHITE.mix(0.9), filled: true, stroke_width: 0 };
        area.draw(&Rectangle::new([(left, top), (left + w, top + h)], bg)).map_err(|x| e(&x))?;
        for (i, l) in g.label.iter().enumerate() {
            let ty = top + 4 + i as i32 * (LEGEND_PX as i32 + 5);
            area.draw(&Text::new(l.clone(), (left + 6, ty), font.clone())).map_err(|x| e(&x))?;
        }
    }
    Ok(())
}

/// Draws one panel: the mesh with `x`, `y`, then every series clipped to the plotting area, then
/// the gaps.
#[allow(clippy::too_many_arguments)]
fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    caption: Option<&str>,
    x: &Axis,
    y: &Axis,
    x_desc: &str,
    y_desc: &str,
    series: &[Series],
    slot: &dyn Fn(&str) -> usize,
    gaps: &[Gap],
) -> Result<(), String> {
    let mut b = ChartBuilder::on(area);
    if let Some(c) = caption {
        b.caption(c, (FONT, 20));
    }
    let mut chart = b
        .margin(14)
        .x_label_area_size(52)
        .y_label_area_size(78)
        .build_cartesian_2d(x.coord(), y.coord())
        .map_err(|x| e(&x))?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .label_style((FONT, LABEL_PX))
        .axis_desc_style((FONT, 20))
        .x_label_formatter(&|v| x.label(*v))
        .y_label_formatter(&|v| y.label(*v))
        .light_line_style(RGBColor(235, 235, 235))
        .bold_line_style(RGBColor(200, 200, 200))
        .draw()
        .map_err(|x| e(&x))?;
    let px = pixel_map(chart.plotting_area().get_pixel_range(), x, y);
    for s in series {
        let k = slot(&s.scheme);
        let style = ShapeStyle { color: colour(k).to_rgba(), filled: false, stroke_width: 2 };
        let axis_pts: Vec<(f64, f64)> = s
            .pts
            .iter()
            .map(|&(a, b)| (x.to_axis(a).unwrap_or(f64::NAN), y.to_axis(b).unwrap_or(f64::NAN)))
            .collect();
        for piece in clip_polyline(&axis_pts, (x.lo, x.hi), (y.lo, y.hi)) {
            let segs = dash_polyline(&piece, &px, s.kind.pattern());
            chart
                .draw_series(segs.into_iter().map(|g| PathElement::new(vec![g[0], g[1]], style)))
                .map_err(|x| e(&x))?;
        }
        let filled = s.kind == Kind::Rmse;
        let r = if filled { 4 } else { 3 };
        for &p in axis_pts.iter().filter(|p| inside(**p, x, y)) {
            draw_marker(chart.plotting_area(), p, marker(k), colour(k), filled, r)?;
        }
    }
    if !gaps.is_empty() {
        // The gaps in pixels of the whole panel area: the plotting area's range is in those.
        draw_gaps(area, &px, x, y, gaps)?;
    }
    Ok(())
}

fn inside(p: (f64, f64), x: &Axis, y: &Axis) -> bool {
    p.0 >= x.lo && p.0 <= x.hi && p.1 >= y.lo && p.1 <= y.hi
}

/// How a line figure's x axis is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum XAxis {
    /// Linear, ticks at round values.
    Linear,
    /// Linear, ticks only at integers (iterations, steps).
    Integer,
    /// Logarithmic, ticks at the plan's x values that the data use (`N_t`, `M`).
    LogAtValues,
    /// Logarithmic over the whole decades that enclose the data, ticks at the decades and minor
    /// ticks at 2…9 × each decade (range in `near-far`).
    LogDecades,
}

/// The x axis of a line figure over the data `xs`.
fn x_axis(plan: &Plan, xs: &[f64]) -> Axis {
    let (min, max) = xs.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |a, &v| (a.0.min(v), a.1.max(v)));
    match plan.x_axis {
        XAxis::LogAtValues => {
            let used: Vec<f64> = plan.xs.iter().copied().filter(|v| xs.contains(v)).collect();
            Axis::log_at(if used.is_empty() { xs } else { &used })
        }
        XAxis::LogDecades => Axis::whole_decades(min, max),
        XAxis::Integer => Axis::linear(min, max, true),
        XAxis::Linear => Axis::linear(min, max, false),
    }
}

/// The y axis (decades) over the positive finite values of `series`.
fn y_axis<'a>(series: impl Iterator<Item = &'a Series>) -> Axis {
    let (min, max) = series
        .flat_map(|s| s.pts.iter().map(|p| p.1))
        .filter(|v| v.is_finite() && *v > 0.0)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |a, v| (a.0.min(v), a.1.max(v)));
    if min.is_finite() { Axis::decades(min, max) } else { Axis::decades(1.0, 10.0) }
}

const TITLE_H: u32 = 48;

/// Canvas size and grid of a line figure with `n` panels and a legend `lw` pixels wide.
fn layout(n: usize, lw: u32) -> ((u32, u32), (usize, usize), bool) {
    match n {
        0 | 1 => ((820 + lw, 700 + TITLE_H), (1, 1), false),
        2 => ((2 * 560 + lw, 640 + TITLE_H), (1, 2), false),
        3 => ((2 * 620, 2 * 440 + TITLE_H), (2, 2), true),
        _ => {
            let cols = n.div_ceil(2);
            ((cols as u32 * 520 + lw, 2 * 440 + TITLE_H), (2, cols), false)
        }
    }
}

#[allow(clippy::too_many_arguments)]
fn draw_lines<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    shared_y: bool,
    plan: &Plan,
    panels: &[Panel],
    legend: &[LegendItem],
    lw: u32,
    slot: &dyn Fn(&str) -> usize,
    gaps: &[Gap],
) -> Result<(), String> {
    let (size, (rows, cols), legend_in_cell) = layout(panels.len(), lw);
    let body = root.titled(title, (FONT, 26)).map_err(|x| e(&x))?;
    let (grid, side) = if legend_in_cell {
        (body.clone(), None)
    } else {
        let (g, s) = body.split_horizontally(size.0 - lw);
        (g, Some(s))
    };
    let cells = grid.split_evenly((rows, cols));
    let xs: Vec<f64> =
        panels.iter().flat_map(|p| &p.series).flat_map(|s| s.pts.iter().map(|p| p.0)).collect();
    let x = x_axis(plan, &xs);
    // Panels of one quantity (crb-vs-snr) share the y axis so they can be compared.
    let shared = shared_y.then(|| y_axis(panels.iter().flat_map(|p| &p.series)));
    for (i, (p, cell)) in panels.iter().zip(&cells).enumerate() {
        let y = shared.clone().unwrap_or_else(|| y_axis(p.series.iter()));
        let g = if i == 0 { gaps } else { &[] };
        draw_panel(cell, p.caption.as_deref(), &x, &y, plan.x_label, plan.y_label, &p.series, slot, g)?;
    }
    match side {
        Some(s) => draw_legend(&s, legend, 40)?,
        None => {
            if let Some(c) = cells.get(panels.len()) {
                draw_legend(c, legend, 40)?;
            }
        }
    }
    Ok(())
}

/// Line figures (RMSE and bounds): `STEM.png` and `STEM.svg` of `panels` (series without points
/// and panels without series are left out). With `shared_y` the panels show one quantity: they
/// share the y axis and the legend names each scheme once (the bounds are told apart by the
/// panels' captions).
pub fn lines(
    stem: &Path,
    title: &str,
    plan: &Plan,
    panels: Vec<Panel>,
    shared_y: bool,
) -> Result<(), NflocError> {
    lines_with_gaps(stem, title, plan, panels, shared_y, &[])
}

/// [`lines`] with labelled gaps drawn in the first panel (the bounds ladder).
pub fn lines_with_gaps(
    stem: &Path,
    title: &str,
    plan: &Plan,
    mut panels: Vec<Panel>,
    shared_y: bool,
    gaps: &[Gap],
) -> Result<(), NflocError> {
    fonts();
    for p in &mut panels {
        p.series.retain(|s| !s.pts.is_empty());
    }
    panels.retain(|p| !p.series.is_empty());
    if panels.is_empty() {
        return Err(err(stem, "nothing to plot"));
    }
    let names: Vec<&str> = plan.schemes.iter().map(|s| s.name).collect();
    let slots = palette_slots(&names);
    let slot = |s: &str| names.iter().position(|n| *n == s).map_or(0, |i| slots[i]);
    assert!(
        panels.iter().all(|p| p.series.len() <= MAX_SERIES_PER_PANEL),
        "at most MAX_SERIES_PER_PANEL series per panel"
    );
    let legend = legend_items(&panels, &slot, shared_y);
    let lw = legend_width(&legend);
    let (size, _, _) = layout(panels.len(), lw);
    both!(stem, size, |a| draw_lines(a, title, shared_y, plan, &panels, &legend, lw, &slot, gaps))
}

/// A panel of [`lines_own_x`] with its own categorical x axis.
#[derive(Debug, Clone)]
pub struct OwnXPanel {
    /// The panel (its series' x in plot positions).
    pub panel: Panel,
    /// The x axis label.
    pub x_label: &'static str,
    /// The y axis label.
    pub y_label: &'static str,
    /// The named positions of the axis; those the data use are ticked.
    pub x_ticks: &'static [(f64, &'static str)],
}

impl Axis {
    /// A linear categorical axis ticked at the `names` positions that `used` holds (all of
    /// them if none), half a unit of margin on each side.
    pub(crate) fn named(names: &'static [(f64, &'static str)], used: &[f64]) -> Axis {
        let mut major: Vec<f64> =
            names.iter().map(|n| n.0).filter(|p| used.iter().any(|u| (u - p).abs() < 1e-9)).collect();
        if major.is_empty() {
            major = names.iter().map(|n| n.0).collect();
        }
        major.sort_by(f64::total_cmp);
        let (lo, hi) = (major.first().copied().unwrap_or(0.0), major.last().copied().unwrap_or(1.0));
        Axis {
            lo: lo - 0.5,
            hi: hi + 0.5,
            log: false,
            major,
            minor: Vec::new(),
            labels: Labels::Named(names),
        }
    }
}

/// Line figures whose panels have different x quantities (quantisation: bits and TTD step):
/// `STEM.png` and `STEM.svg`, each panel on its own categorical x axis and its own decade y
/// axis, one legend beside them (the conventions of [`lines`]).
pub fn lines_own_x(
    stem: &Path,
    title: &str,
    plan: &Plan,
    mut panels: Vec<OwnXPanel>,
) -> Result<(), NflocError> {
    fonts();
    for p in &mut panels {
        p.panel.series.retain(|s| !s.pts.is_empty());
    }
    panels.retain(|p| !p.panel.series.is_empty());
    if panels.is_empty() {
        return Err(err(stem, "nothing to plot"));
    }
    let names: Vec<&str> = plan.schemes.iter().map(|s| s.name).collect();
    let slots = palette_slots(&names);
    let slot = |s: &str| names.iter().position(|n| *n == s).map_or(0, |i| slots[i]);
    let plain: Vec<Panel> = panels.iter().map(|p| p.panel.clone()).collect();
    let legend = legend_items(&plain, &slot, false);
    let lw = legend_width(&legend);
    let n = panels.len();
    let size = (n as u32 * 560 + lw, 640 + TITLE_H);
    both!(stem, size, |a| draw_own_x(a, title, &panels, &legend, lw, &slot))
}

fn draw_own_x<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    panels: &[OwnXPanel],
    legend: &[LegendItem],
    lw: u32,
    slot: &dyn Fn(&str) -> usize,
) -> Result<(), String> {
    let body = root.titled(title, (FONT, 26)).map_err(|x| e(&x))?;
    let width = body.dim_in_pixel().0;
    let (grid, side) = body.split_horizontally(width - lw);
    let cells = grid.split_evenly((1, panels.len()));
    for (p, cell) in panels.iter().zip(&cells) {
        let used: Vec<f64> = p.panel.series.iter().flat_map(|s| s.pts.iter().map(|q| q.0)).collect();
        let x = Axis::named(p.x_ticks, &used);
        let y = y_axis(p.panel.series.iter());
        draw_panel(
            cell,
            p.panel.caption.as_deref(),
            &x,
            &y,
            p.x_label,
            p.y_label,
            &p.panel.series,
            slot,
            &[],
        )?;
    }
    draw_legend(&side, legend, 40)
}

// ---------------------------------------------------------------------------------------------
// Heatmap.

const HEAT_SIZE: (u32, u32) = (1100, 760);

fn draw_heat<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    title: &str,
    pts: &[(usize, Option<f64>, Option<f64>)],
    side: usize,
    cell: f64,
) -> Result<(), String> {
    let (main, bar) = area.split_horizontally(HEAT_SIZE.0 - 150);
    let vals: Vec<f64> =
        pts.iter().filter_map(|p| p.1).filter(|v| v.is_finite() && *v > 0.0).map(f64::log10).collect();
    let (lo, hi) = (
        vals.iter().copied().fold(f64::INFINITY, f64::min),
        vals.iter().copied().fold(f64::NEG_INFINITY, f64::max),
    );
    let (lo, hi) = if lo.is_finite() { (lo, hi.max(lo + 1e-12)) } else { (0.0, 1.0) };
    let colour = |v: Option<f64>| match v.filter(|v| v.is_finite() && *v > 0.0) {
        Some(v) => ViridisRGB::get_color_normalized(v.log10(), lo, hi),
        None => RGBColor(200, 200, 200),
    };
    let mut c = ChartBuilder::on(&main)
        .caption(title, (FONT, 22))
        .margin(16)
        .x_label_area_size(50)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..20.0, -10.0..10.0)
        .map_err(|x| e(&x))?;
    c.configure_mesh()
        .x_desc("x [m]")
        .y_desc("y [m]")
        .label_style((FONT, LABEL_PX))
        .axis_desc_style((FONT, 20))
        .x_label_formatter(&|v| format!("{:.0}", v + 0.0))
        .y_label_formatter(&|v| format!("{:.0}", v + 0.0))
        .disable_mesh()
        .draw()
        .map_err(|x| e(&x))?;
    c.draw_series(pts.iter().filter(|p| p.0 < side * side).map(|&(i, k, _)| {
        let (xi, yi) = (i / side, i % side);
        let (x, y) = (xi as f64 * cell, -10.0 + yi as f64 * cell);
        Rectangle::new([(x, y), (x + cell, y + cell)], colour(k).filled())
    }))
    .map_err(|x| e(&x))?;
    let f = crate::figures::heatmap::HEATMAP_FOCUS.to_cartesian();
    c.draw_series(std::iter::once(Cross::new(
        (f.x_m, f.y_m),
        8,
        ShapeStyle { color: RED.to_rgba(), filled: false, stroke_width: 3 },
    )))
    .map_err(|x| e(&x))?;
    // Colour bar: PEB on a log axis, ticks at the decades.
    let (major, minor) = decade_ticks(lo, hi);
    let axis = Axis { lo, hi, log: true, major, minor, labels: Labels::Decades };
    let mut b = ChartBuilder::on(&bar)
        .margin_top(60)
        .margin_bottom(66)
        .y_label_area_size(70)
        .caption("PEB [m]", (FONT, 16))
        .build_cartesian_2d(0.0..1.0, axis.coord())
        .map_err(|x| e(&x))?;
    b.configure_mesh()
        .disable_x_axis()
        .disable_mesh()
        .label_style((FONT, 15))
        .y_label_formatter(&|v| axis.label(*v))
        .draw()
        .map_err(|x| e(&x))?;
    let steps = 100;
    b.draw_series((0..steps).map(|j| {
        let v0 = lo + (hi - lo) * j as f64 / steps as f64;
        let v1 = lo + (hi - lo) * (j + 1) as f64 / steps as f64;
        Rectangle::new([(0.0, v0), (1.0, v1)], ViridisRGB::get_color_normalized(v0, lo, hi).filled())
    }))
    .map_err(|x| e(&x))?;
    // Minor ticks as short marks on the bar's edge.
    let tick = ShapeStyle { color: BLACK.to_rgba(), filled: false, stroke_width: 1 };
    b.draw_series(axis.minor.iter().map(|&v| PathElement::new(vec![(0.0, v), (0.15, v)], tick)))
        .map_err(|x| e(&x))?;
    Ok(())
}

/// The heatmap.
pub(crate) fn heatmap(
    stem: &Path,
    title: &str,
    pts: &[(usize, Option<f64>, Option<f64>)],
    side: usize,
    cell: f64,
) -> Result<(), NflocError> {
    both!(stem, HEAT_SIZE, |a| draw_heat(a, title, pts, side, cell))
}

// ---------------------------------------------------------------------------------------------
// Track.

/// The estimate paths of the track figure: per scheme and user, the estimates of the steps in
/// order.
fn track_paths(rows: &[&Row], schemes: &[String], users: usize) -> Vec<Series> {
    let mut out = Vec::new();
    for (s, name) in schemes.iter().enumerate() {
        let mut mine: Vec<&&Row> = rows.iter().filter(|r| r.scheme == s).collect();
        mine.sort_by_key(|r| r.x);
        let est: Vec<Vec<[f64; 2]>> = mine
            .iter()
            .filter_map(|r| r.extra.as_ref().and_then(|v| serde_json::from_value(v.clone()).ok()))
            .collect();
        for k in 0..users {
            let pts: Vec<(f64, f64)> = est
                .iter()
                .filter_map(|st| st.get(k))
                .map(|p| (p[0], p[1]))
                .filter(|p| p.0.is_finite() && p.1.is_finite())
                .collect();
            if !pts.is_empty() {
                out.push(Series { name: name.clone(), scheme: name.clone(), kind: Kind::Rmse, pts });
            }
        }
    }
    out
}

const TRACK_PANEL: (u32, u32) = (780, 700);

fn draw_track<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    paths: &[Series],
    truth: &[[f64; 2]],
    legend: &[LegendItem],
    slot: &dyn Fn(&str) -> usize,
) -> Result<(), String> {
    let body = root.titled(title, (FONT, 26)).map_err(|x| e(&x))?;
    let (main, side) = body.split_horizontally(TRACK_PANEL.0);
    let mut all: Vec<(f64, f64)> = truth.iter().map(|p| (p[0], p[1])).collect();
    all.extend(paths.iter().flat_map(|s| s.pts.iter().copied()));
    let (x0, x1, y0, y1) =
        all.iter().fold((f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY), |a, p| {
            (a.0.min(p.0), a.1.max(p.0), a.2.min(p.1), a.3.max(p.1))
        });
    // Equal metres per pixel on both axes: widen the narrower range about its centre. The
    // plotting area is the panel less the margins and the label areas of `draw_panel`.
    let (w, h) = main.dim_in_pixel();
    let (pw, ph) =
        (f64::from(w.saturating_sub(2 * 14 + 78).max(1)), f64::from(h.saturating_sub(2 * 14 + 52).max(1)));
    let (sx, sy) = ((x1 - x0).max(0.5) * 1.08, (y1 - y0).max(0.5) * 1.08);
    let scale = (sx / pw).max(sy / ph);
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    let (hx, hy) = (scale * pw / 2.0, scale * ph / 2.0);
    let x = Axis::span(cx - hx, cx + hx, false);
    let y = Axis::span(cy - hy, cy + hy, false);
    draw_panel(&main, None, &x, &y, "x [m]", "y [m]", paths, slot, &[])?;
    // The true positions and the step-0 rings, drawn again on the same coordinates.
    let mut chart = ChartBuilder::on(&main)
        .margin(14)
        .x_label_area_size(52)
        .y_label_area_size(78)
        .build_cartesian_2d(x.coord(), y.coord())
        .map_err(|x| e(&x))?;
    let black = ShapeStyle { color: BLACK.to_rgba(), filled: false, stroke_width: 3 };
    chart
        .draw_series(
            truth
                .iter()
                .map(|p| (p[0], p[1]))
                .filter(|p| inside(*p, &x, &y))
                .map(|p| Cross::new(p, 9, black)),
        )
        .map_err(|x| e(&x))?;
    let ring = ShapeStyle { color: BLACK.to_rgba(), filled: false, stroke_width: 1 };
    chart
        .draw_series(
            paths
                .iter()
                .filter_map(|s| s.pts.first().copied())
                .filter(|p| inside(*p, &x, &y))
                .map(|p| Circle::new(p, 8, ring)),
        )
        .map_err(|x| e(&x))?;
    draw_legend(&side, legend, 40)?;
    Ok(())
}

/// The track figure (estimates in the plane).
pub(crate) fn track(
    stem: &Path,
    title: &str,
    rows: &[&Row],
    schemes: &[String],
    truth: &[[f64; 2]],
) -> Result<(), NflocError> {
    fonts();
    let mut paths = track_paths(rows, schemes, truth.len());
    // The first scheme (Algorithm 1, few distinct points) is drawn last, on top.
    paths.reverse();
    let names: Vec<&str> = schemes.iter().map(String::as_str).collect();
    let slots = palette_slots(&names);
    let slot = |s: &str| names.iter().position(|n| *n == s).map_or(0, |i| slots[i]);
    let mut legend = vec![LegendItem {
        text: "true positions".into(),
        colour: BLACK,
        line: None,
        marker: Some((Marker::Cross, false)),
    }];
    for (i, n) in names.iter().enumerate() {
        legend.push(LegendItem {
            text: format!("{n}: estimates"),
            colour: colour(slots[i]),
            line: Some(&[]),
            marker: Some((marker(slots[i]), true)),
        });
    }
    legend.push(LegendItem::header(""));
    legend.push(LegendItem::header("ringed: step 0 (start)"));
    legend.push(LegendItem::header("lines join the steps in order"));
    let lw = legend_width(&legend);
    let size = (TRACK_PANEL.0 + lw, TRACK_PANEL.1);
    both!(stem, size, |a| draw_track(a, title, &paths, truth, &legend, &slot))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Figure;

    fn inside_rect(p: (f64, f64), x: (f64, f64), y: (f64, f64)) -> bool {
        p.0 >= x.0 && p.0 <= x.1 && p.1 >= y.0 && p.1 <= y.1
    }

    #[test]
    fn the_marker_key_names_only_the_kinds_drawn() {
        let series = |kind: Kind| Series {
            name: format!("{kind:?}"),
            scheme: "a".into(),
            kind,
            pts: vec![(1.0, 1.0)],
        };
        let key = |kinds: &[Kind]| -> Vec<String> {
            let panel = Panel { caption: None, series: kinds.iter().map(|&k| series(k)).collect() };
            legend_items(&[panel], &|_| 0, false)
                .into_iter()
                .filter(|i| i.line.is_none())
                .map(|i| i.text)
                .collect()
        };
        let (rmse, bound) = ("solid, filled: RMSE".to_string(), "hollow markers: bounds".to_string());
        // A bounds-only figure (near-far) has no RMSE line in its key, an RMSE-only one no bounds line.
        assert_eq!(key(&[Kind::Bound(BoundKind::Conditional)]), vec![String::new(), bound.clone()]);
        assert_eq!(key(&[Kind::Rmse]), vec![String::new(), rmse.clone()]);
        assert_eq!(key(&[Kind::Rmse, Kind::Bound(BoundKind::KnownPilot)]), vec![String::new(), rmse, bound]);
    }

    #[test]
    fn clipping_keeps_every_drawn_point_inside() {
        let (x, y) = ((0.0, 10.0), (-1.0, 1.0));
        // Leaves through the top, comes back, runs off far to the right, a NaN breaks the line.
        let pts = [(1.0, 0.0), (3.0, 5.0), (5.0, 0.0), (1e6, 0.5), (f64::NAN, 0.0), (2.0, 0.5), (4.0, -0.5)];
        let pieces = clip_polyline(&pts, x, y);
        assert!(!pieces.is_empty());
        for piece in &pieces {
            assert!(piece.len() >= 2);
            for &p in piece {
                assert!(inside_rect(p, x, y), "{p:?} outside");
            }
        }
        // The first piece leaves at y = 1 where the segment (1,0)-(3,5) crosses it: x = 1.4.
        assert!((pieces[0][1].0 - 1.4).abs() < 1e-12 && pieces[0][1].1 == 1.0);
        // Re-entry on (3,5)-(5,0) at x = 4.6, then to x = 10 on the way to 1e6.
        assert!((pieces[1][0].0 - 4.6).abs() < 1e-12);
        assert_eq!(pieces[1].last().map(|p| p.0), Some(10.0));
        // After the NaN the last segment is inside and kept whole.
        assert_eq!(pieces.last().cloned(), Some(vec![(2.0, 0.5), (4.0, -0.5)]));
        assert_eq!(pieces.len(), 3);
    }

    #[test]
    fn clipping_drops_segments_wholly_outside_and_keeps_inner_lines_whole() {
        let (x, y) = ((0.0, 1.0), (0.0, 1.0));
        assert!(clip_polyline(&[(2.0, 2.0), (3.0, 5.0), (-1.0, 3.0)], x, y).is_empty());
        let inner = [(0.1, 0.1), (0.5, 0.9), (0.9, 0.2)];
        assert_eq!(clip_polyline(&inner, x, y), vec![inner.to_vec()]);
        // A segment crossing the whole box diagonally is cut at both corners.
        let d = clip_polyline(&[(-1.0, -1.0), (2.0, 2.0)], x, y);
        assert_eq!(d, vec![vec![(0.0, 0.0), (1.0, 1.0)]]);
        // Random polylines: every output point inside, and each piece lies on an input segment.
        let mut s = 12345u64;
        let mut rnd = || {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64 * 4.0 - 1.5
        };
        for _ in 0..200 {
            let pts: Vec<(f64, f64)> = (0..6).map(|_| (rnd(), rnd())).collect();
            for piece in clip_polyline(&pts, x, y) {
                for p in piece {
                    assert!(inside_rect(p, x, y), "{p:?}");
                }
            }
        }
    }

    #[test]
    fn dashes_follow_the_pattern_in_pixels() {
        // A 100 px line in data units 0..1 (px = 100 x): pattern 10 on, 5 off.
        let segs = dash_polyline(&[(0.0, 0.0), (1.0, 0.0)], |p| (100.0 * p.0, 0.0), &[10.0, 5.0]);
        assert_eq!(segs.len(), 7); // starts at 0, 15, …, 90
        for (i, s) in segs.iter().enumerate() {
            assert!((s[0].0 - 0.15 * i as f64).abs() < 1e-12);
            assert!((s[1].0 - (0.15 * i as f64 + 0.1).min(1.0)).abs() < 1e-12);
        }
        // The pattern continues across a vertex: 8 px + 8 px with 10 on, 5 off.
        let segs = dash_polyline(&[(0.0, 0.0), (8.0, 0.0), (16.0, 0.0)], |p| p, &[10.0, 5.0]);
        let on: f64 = segs.iter().map(|s| s[1].0 - s[0].0).sum();
        assert!((on - 11.0).abs() < 1e-12, "{segs:?}"); // 0..8, 8..10, 15..16
        // Solid: every non-degenerate segment once.
        assert_eq!(dash_polyline(&[(0.0, 0.0), (0.0, 0.0), (1.0, 1.0)], |p| p, &[]).len(), 1);
        // The five bound patterns differ.
        let p: Vec<&[f64]> = BoundKind::ALL.iter().map(|b| b.pattern()).collect();
        for (i, a) in p.iter().enumerate() {
            assert!(!a.is_empty() && p[i + 1..].iter().all(|b| a != b), "{p:?}");
        }
    }

    #[test]
    fn log_axes_tick_at_decades() {
        // 3.2e-5 … 4.1: from 1e-5 to 1e1.
        let a = Axis::decades(3.2e-5, 4.1);
        assert_eq!((a.lo, a.hi), (-5.0, 1.0));
        assert_eq!(a.major, vec![-5.0, -4.0, -3.0, -2.0, -1.0, 0.0, 1.0]);
        assert_eq!(a.minor.len(), 6 * 8);
        assert!(a.minor.iter().all(|m| *m > a.lo && *m < a.hi && (m - m.round()).abs() > 0.04));
        assert_eq!(a.label(-4.0), "10⁻⁴");
        assert_eq!(a.label(1.0), "10¹");
        assert_eq!(decade_label(0), "10⁰");
        assert_eq!(decade_label(-12), "10⁻¹²");
        // One decade: 2× and 5× labelled too.
        let a = Axis::decades(0.13, 0.8);
        let labels: Vec<String> = a.major.iter().map(|t| a.label(*t)).collect();
        assert_eq!(labels, ["10⁻¹", "2×10⁻¹", "5×10⁻¹", "10⁰"]);
        assert_eq!(a.minor.len(), 6);
        // A point on a decade is not on the frame; a narrow range still has two decades.
        assert_eq!(decade_range(1e-3, 1e-3), (-4.0, -2.0));
        assert_eq!(decade_range(0.2, 0.8), (-1.0, 0.0));
        assert_eq!(decade_range(0.2, 0.9), (-1.0, 1.0)); // 0.9 is within 5 % of a decade of 1
        // Fractional ranges (the heatmap's colour bar): only the decades inside.
        let (m, _) = decade_ticks(-4.6, -1.2);
        assert_eq!(m, vec![-4.0, -3.0, -2.0]);
        // Fourteen decades: every other one labelled, the rest become minor ticks.
        let a = Axis::decades(2e-12, 3e1);
        assert_eq!(a.major, (-6..=1).map(|k| f64::from(2 * k)).collect::<Vec<_>>());
        assert!(a.minor.contains(&-11.0) && a.minor.contains(&1.0));
    }

    #[test]
    fn integer_axes_tick_only_at_integers() {
        for (lo, hi) in [(0.0, 3.0), (0.0, 5.0), (0.0, 1.0), (0.0, 40.0), (-2.0, 2.0)] {
            let a = Axis::linear(lo, hi, true);
            assert!(a.major.len() >= 2, "{lo}..{hi}: {:?}", a.major);
            for t in &a.major {
                assert_eq!(t.fract(), 0.0, "{lo}..{hi}: {:?}", a.major);
                assert!(*t >= a.lo && *t <= a.hi);
            }
            assert!(a.major.iter().all(|t| !a.label(*t).contains('.')));
        }
        // The convergence axis (iterations 0..3): exactly 0, 1, 2, 3.
        assert_eq!(Axis::linear(0.0, 3.0, true).major, vec![0.0, 1.0, 2.0, 3.0]);
        // SNR axis: 5 dB steps.
        assert_eq!(
            Axis::linear(-20.0, 20.0, false).major,
            (-4..=4).map(|i| 5.0 * i as f64).collect::<Vec<_>>()
        );
        assert_eq!(Axis::linear(-20.0, 20.0, false).label(-0.0), "0");
        // Log axes of N_t and M: ticks at the values used and labelled with them.
        let a = Axis::log_at(&[2.0, 8.0, 32.0]);
        let labels: Vec<String> = a.major.iter().map(|t| a.label(*t)).collect();
        assert_eq!(labels, ["2", "8", "32"]);
        assert!(a.lo < 2f64.log10() && a.hi > 32f64.log10());
        let a = Axis::log_at(&[1.0, 2.0, 4.0, 8.0, 12.0, 16.0, 24.0]);
        let labels: Vec<String> = a.major.iter().map(|t| a.label(*t)).collect();
        assert_eq!(labels, ["1", "2", "4", "8", "12", "16", "24"]);
        // Decimal steps show their digits.
        assert_eq!(Axis::linear(3.0, 4.4, false).label(3.5), "3.5");
        assert_eq!(decimals(0.05), 2);
        assert_eq!(decimals(0.2), 1);
        assert_eq!(decimals(5.0), 0);
    }

    #[test]
    fn palette_is_fixed_per_scheme_and_distinct_per_figure() {
        let mut by_name: std::collections::HashMap<String, usize> = Default::default();
        for fig in Figure::ALL {
            let p = fig.experiment().plan(false, None);
            let names: Vec<&str> = p.schemes.iter().map(|s| s.name).collect();
            let slots = palette_slots(&names);
            let mut sorted = slots.clone();
            sorted.sort_unstable();
            sorted.dedup();
            assert_eq!(sorted.len(), names.len(), "{fig:?}: {slots:?}");
            for (n, s) in names.iter().zip(&slots) {
                let prev = by_name.entry(n.to_string()).or_insert(*s);
                assert_eq!(prev, s, "{n} has two colours");
            }
        }
        // The same scheme has the same colour in rmse-vs-snr and crb-vs-snr, and Optimal is blue
        // wherever it appears.
        assert_eq!(by_name["Optimal"], 0);
        assert_eq!(by_name["Phase-only 2"], 5);
        // Unknown names get distinct free slots, cycling only beyond the slots.
        let s = palette_slots(&["a", "b", "Optimal", "Optimal (x)", "c", "d", "e", "f"]);
        assert_eq!(&s[..7], &[1, 2, 0, 3, 4, 5, 6]);
        assert_eq!(s[7], 7);
        let many: Vec<String> = (0..SLOTS + 1).map(|i| format!("s{i}")).collect();
        let many: Vec<&str> = many.iter().map(String::as_str).collect();
        assert_eq!(palette_slots(&many)[SLOTS], SLOTS % SLOTS);
        // Every slot is a distinct (colour, marker) pair.
        let pairs: std::collections::HashSet<(u8, u8, u8, Marker)> =
            (0..SLOTS).map(|k| (colour(k).0, colour(k).1, colour(k).2, marker(k))).collect();
        assert_eq!(pairs.len(), SLOTS);
    }

    fn rows(schemes: &[&str], xs: &[f64]) -> Vec<TableRow> {
        let mut t = Vec::new();
        for s in schemes {
            for &x in xs {
                t.push(TableRow {
                    x,
                    scheme: s.to_string(),
                    trials: 10,
                    rmse: Some(1.0),
                    ci: None,
                    peb_known: Some(1e-3),
                    peb_cond: Some(0.5),
                    peb_paper: Some(2e-3),
                    peb_pilot_gain: Some(1.1e-3),
                    peb_pilot_clock: Some(0.45),
                });
            }
        }
        t
    }

    #[test]
    fn figures_with_many_series_are_split_into_panels() {
        for fig in [
            Figure::CrbVsSnr,
            Figure::RmseVsSnr,
            Figure::Convergence,
            Figure::RmseVsNt,
            Figure::RmseVsM,
            Figure::BoundsLadder,
        ] {
            let p = fig.experiment().plan(true, None);
            let names: Vec<&str> = p.schemes.iter().map(|s| s.name).collect();
            let panels = fig.experiment().panels(&p, &rows(&names, &p.xs));
            for q in &panels {
                assert!(q.series.len() <= MAX_SERIES_PER_PANEL, "{fig:?}: {}", q.series.len());
            }
        }
        let p = Figure::CrbVsSnr.experiment().plan(true, None);
        let names: Vec<&str> = p.schemes.iter().map(|s| s.name).collect();
        let panels = Figure::CrbVsSnr.experiment().panels(&p, &rows(&names, &p.xs));
        assert_eq!(panels.len(), BoundKind::ALL.len());
        for (q, b) in panels.iter().zip(BoundKind::ALL) {
            assert_eq!(q.series.len(), 6);
            assert!(q.series.iter().all(|s| s.kind == Kind::Bound(b)));
        }
        // rmse-vs-snr: three bounds of Optimal, each its own pattern, in Optimal's colour.
        let p = Figure::RmseVsSnr.experiment().plan(true, None);
        let names: Vec<&str> = p.schemes.iter().map(|s| s.name).collect();
        let panels = Figure::RmseVsSnr.experiment().panels(&p, &rows(&names, &p.xs));
        let bounds: Vec<&Series> = panels[0].series.iter().filter(|s| s.kind != Kind::Rmse).collect();
        assert_eq!(bounds.len(), 3);
        assert!(bounds.iter().all(|s| s.scheme == "Optimal"));
        let legend = legend_items(&panels, &|_| 0, false);
        let texts: Vec<&str> = legend.iter().map(|i| i.text.as_str()).collect();
        for b in [BoundKind::Conditional, BoundKind::KnownPilot, BoundKind::PaperStyle] {
            assert!(texts.contains(&format!("Optimal: {}", b.name()).as_str()));
        }
        // Its second panel: each of the Optimal setting's three estimators with its own bound.
        let own: Vec<(&str, Kind)> = panels[1].series.iter().map(|s| (s.scheme.as_str(), s.kind)).collect();
        assert_eq!(
            own,
            [
                ("Optimal", Kind::Rmse),
                ("Optimal", Kind::Bound(BoundKind::Conditional)),
                ("Optimal (pilot-gain)", Kind::Rmse),
                ("Optimal (pilot-gain)", Kind::Bound(BoundKind::PilotGain)),
                ("Optimal (pilot-clock)", Kind::Rmse),
                ("Optimal (pilot-clock)", Kind::Bound(BoundKind::PilotClock)),
            ]
        );
    }

    #[test]
    fn pictures_render_to_png_and_svg() {
        let dir = std::env::temp_dir().join(format!("nfloc-plot-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        for fig in [Figure::CrbVsSnr, Figure::Convergence, Figure::RmseVsNt, Figure::RmseVsSnr] {
            let p = fig.experiment().plan(true, None);
            let names: Vec<&str> = p.schemes.iter().map(|s| s.name).collect();
            let mut t = rows(&names, &p.xs);
            t[0].rmse = Some(f64::NAN); // must be skipped, not drawn
            let e = fig.experiment();
            lines(&dir.join(fig.name()), e.title(), &p, e.panels(&p, &t), e.panels_share_y()).unwrap();
            for ext in ["png", "svg"] {
                let f = dir.join(fig.name()).with_extension(ext);
                assert!(std::fs::metadata(&f).unwrap().len() > 1000, "{}", f.display());
            }
        }
        std::fs::remove_dir_all(&dir).ok();
    }
}
