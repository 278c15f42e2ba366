//! The claims of the paper's §V, checked against the figures' CSV files with their Monte Carlo
//! standard errors (docs/claims.md), and the `reproduce` report pages (`claims.txt`, `README.md`,
//! `index.html`), which all carry the same text.
//!
//! **Noise rule.** Every RMSE in a tidy CSV comes with its delta-method 95 % interval
//! `rmse ± 1.96 se` (docs/figures.md; the lower end clipped at 0), so the standard error is
//! recovered as `se = (rmse_ci95_hi_m − rmse_m) / 1.96`. A claim is a conjunction of
//! [`Check`]s, each an estimate compared with a threshold: a ratio `a/b` of two RMSEs has
//! `se = (a/b)·sqrt((se_a/a)² + (se_b/b)²)` (delta method, the two taken as independent), a bound
//! has no Monte Carlo noise (`se = 0`). A check is INCONCLUSIVE when its threshold lies within
//! 2 standard errors of our value (docs/model.md §9 defines the RMSE; docs/claims.md the rule).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use thiserror::Error;

use nfloc::design::write_atomic;

use crate::engine::TIDY_COLUMNS;
use crate::experiment::SchemeId;
use crate::{ExperimentError, Figure};

/// The factor of the 95 % interval written by the figures (`rmse ± 1.96 se`, docs/figures.md).
pub const CI95_Z: f64 = 1.96;

/// A check is INCONCLUSIVE when its threshold lies within this many standard errors of the value.
pub const INCONCLUSIVE_WITHIN_SE: f64 = 2.0;

/// Why the claims of a folder could not all be checked. Each is also reported in the pages.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum ClaimsError {
    /// The folder given does not exist or is not a directory (a usage error).
    #[error("{path} is not a directory")]
    NotADirectory {
        /// The path given.
        path: PathBuf,
    },
    /// A figure's CSV file is absent: its claims are NOT CHECKABLE.
    #[error("{path} is missing, so the claims on {figure} cannot be checked")]
    MissingCsv {
        /// The file that was expected.
        path: PathBuf,
        /// The figure's name.
        figure: &'static str,
    },
    /// A figure's CSV file exists but cannot be read as that figure's table (I/O, CSV syntax,
    /// a missing column, a cell that is not a number, an interval that is not the delta-method
    /// one).
    #[error("cannot read {path}: {message}")]
    UnreadableCsv {
        /// The file.
        path: PathBuf,
        /// What is wrong (with the line number where there is one).
        message: String,
    },
    /// A CSV lacks a scheme that a claim reads (for example a renamed scheme).
    #[error("{path} has no rows for the scheme \"{scheme}\" that the claims read")]
    MissingScheme {
        /// The file.
        path: PathBuf,
        /// The scheme looked for.
        scheme: String,
    },
}

impl ClaimsError {
    /// True for an error in what the user typed (exit status 2); false for a missing or
    /// unreadable file (exit status 1).
    pub fn is_usage(&self) -> bool {
        match self {
            ClaimsError::NotADirectory { .. } => true,
            ClaimsError::MissingCsv { .. }
            | ClaimsError::UnreadableCsv { .. }
            | ClaimsError::MissingScheme { .. } => false,
        }
    }
}

/// How a claim (or one of its checks) turned out.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Verdict {
    /// Our value is on the claimed side of the threshold by more than 2 standard errors.
    Holds,
    /// Our value is on the other side of the threshold by more than 2 standard errors.
    DoesNotHold,
    /// The threshold lies within 2 standard errors of our value.
    Inconclusive,
    /// A number the check needs is absent (missing file, series, cell or point).
    NotCheckable,
}

impl Verdict {
    /// The label printed in the reports.
    pub fn label(self) -> &'static str {
        match self {
            Verdict::Holds => "HOLDS",
            Verdict::DoesNotHold => "DOES NOT HOLD",
            Verdict::Inconclusive => "INCONCLUSIVE",
            Verdict::NotCheckable => "NOT CHECKABLE",
        }
    }

    /// The verdict of a conjunction: DOES NOT HOLD if any part does not hold, else NOT CHECKABLE
    /// if any part is not checkable, else INCONCLUSIVE if any part is, else HOLDS. An empty
    /// conjunction is NOT CHECKABLE (nothing was checked), never HOLDS.
    pub fn all(parts: impl IntoIterator<Item = Verdict>) -> Verdict {
        let mut seen = [false; 4];
        for p in parts {
            seen[p as usize] = true;
        }
        let [holds, not, inconclusive, unchecked] = seen;
        if not {
            Verdict::DoesNotHold
        } else if unchecked {
            Verdict::NotCheckable
        } else if inconclusive {
            Verdict::Inconclusive
        } else if holds {
            Verdict::Holds
        } else {
            Verdict::NotCheckable
        }
    }
}

/// The Monte Carlo noise of an estimate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Noise {
    /// No Monte Carlo noise: bounds and quantities computed from bounds only.
    Exact,
    /// One standard error, in the unit of the value.
    StdErr(f64),
    /// One random realisation without any estimate of its spread (the track figure): decided by
    /// the inequality on that realisation.
    OneRealisation,
}

/// A number we measured and its noise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// The value (metres, or dimensionless for a ratio).
    pub value: f64,
    /// Its noise.
    pub noise: Noise,
}

impl Estimate {
    /// A value without Monte Carlo noise.
    pub fn exact(value: f64) -> Self {
        Estimate { value, noise: Noise::Exact }
    }

    /// A value with a standard error.
    pub fn with_se(value: f64, se: f64) -> Self {
        Estimate { value, noise: Noise::StdErr(se) }
    }

    fn se(self) -> f64 {
        match self.noise {
            Noise::StdErr(s) => s,
            Noise::Exact | Noise::OneRealisation => 0.0,
        }
    }

    /// `a / b` with the delta-method standard error
    /// `(a/b)·sqrt((se_a/a)² + (se_b/b)²)` (a and b independent; exact if both are).
    pub fn ratio(a: Estimate, b: Estimate) -> Estimate {
        let r = a.value / b.value;
        let noise = match (a.noise, b.noise) {
            (Noise::Exact, Noise::Exact) => Noise::Exact,
            (Noise::OneRealisation, _) | (_, Noise::OneRealisation) => Noise::OneRealisation,
            _ => Noise::StdErr(r.abs() * (a.se() / a.value).hypot(b.se() / b.value)),
        };
        Estimate { value: r, noise }
    }

    /// `1 − self` (same standard error).
    pub fn one_minus(self) -> Estimate {
        Estimate { value: 1.0 - self.value, ..self }
    }
}

/// What a check compares its estimate with.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Threshold {
    /// `value ≤ c`.
    AtMost(f64),
    /// `value < c`.
    Below(f64),
    /// `value ≥ c`.
    AtLeast(f64),
    /// `value > c`.
    Above(f64),
    /// `lo ≤ value ≤ hi`.
    Within(f64, f64),
}

impl Threshold {
    /// The one-sided comparisons of `v` with the threshold (an interval is two), each as
    /// `(margin, strict)`: `margin > 0` on the claimed side, `strict` if that side excludes the
    /// threshold itself.
    fn sides(self, v: f64) -> impl Iterator<Item = (f64, bool)> {
        let (first, second) = match self {
            Threshold::AtMost(c) => ((c - v, false), None),
            Threshold::Below(c) => ((c - v, true), None),
            Threshold::AtLeast(c) => ((v - c, false), None),
            Threshold::Above(c) => ((v - c, true), None),
            Threshold::Within(a, b) => ((v - a, false), Some((b - v, false))),
        };
        std::iter::once(first).chain(second)
    }
}

/// One comparison of a claim: an estimate (or why there is none) against a threshold.
#[derive(Debug, Clone, PartialEq)]
pub struct Check {
    /// What is compared (`RMSE(Random) / RMSE(Optimal) at -20 dB`).
    pub quantity: String,
    /// The unit of the value and the threshold (`" m"` or `""` for a ratio).
    pub unit: &'static str,
    /// The threshold.
    pub threshold: Threshold,
    /// Our estimate, or why it is absent.
    pub estimate: Result<Estimate, String>,
}

impl Check {
    /// HOLDS if the value is on the claimed side of the threshold by more than 2 standard errors,
    /// DOES NOT HOLD if on the other side by more than 2, INCONCLUSIVE in between; without noise
    /// (bounds, one realisation) the inequality decides. A non-finite value or standard error is
    /// NOT CHECKABLE.
    pub fn verdict(&self) -> Verdict {
        let Ok(e) = &self.estimate else { return Verdict::NotCheckable };
        let se = e.se();
        if !e.value.is_finite() || !se.is_finite() || se < 0.0 {
            return Verdict::NotCheckable;
        }
        let band = INCONCLUSIVE_WITHIN_SE * se;
        // `margin > 0`: on the claimed side; `strict`: the claimed side excludes the threshold.
        let side = |margin: f64, strict: bool| {
            if se > 0.0 {
                if margin > band {
                    Verdict::Holds
                } else if margin < -band {
                    Verdict::DoesNotHold
                } else {
                    Verdict::Inconclusive
                }
            } else if margin > 0.0 || (margin == 0.0 && !strict) {
                Verdict::Holds
            } else {
                Verdict::DoesNotHold
            }
        };
        Verdict::all(self.threshold.sides(e.value).map(|(margin, strict)| side(margin, strict)))
    }

    /// For an INCONCLUSIVE check: by what factor the trials would have to grow for the rule to
    /// decide it, were the value to stay where it is. The standard error falls as `1/√n`, so a
    /// margin `m` from the threshold is decided once `2·se/√F < |m|`: `F = (2·se/|m|)²` for the
    /// undecided side (the larger for a `Within` threshold with both undecided). `None` for any
    /// other verdict, and for a value exactly at the threshold (no number of trials decides it).
    pub fn trials_to_decide(&self) -> Option<f64> {
        if self.verdict() != Verdict::Inconclusive {
            return None;
        }
        self.decide_factor()
    }

    /// [`Check::trials_to_decide`] without the verdict test (the caller has made it).
    fn decide_factor(&self) -> Option<f64> {
        let e = self.estimate.as_ref().ok()?;
        let band = INCONCLUSIVE_WITHIN_SE * e.se();
        let mut factor: f64 = 1.0;
        for (m, _) in self.threshold.sides(e.value).filter(|(m, _)| m.abs() <= band) {
            if m == 0.0 {
                return None;
            }
            factor = factor.max((band / m).powi(2));
        }
        Some(factor)
    }

    /// `quantity = value ± se unit`, as printed; an INCONCLUSIVE check adds the trials that
    /// would decide it ([`Check::trials_to_decide`]).
    pub fn text(&self) -> String {
        match &self.estimate {
            Err(why) => format!("{}: not checkable ({why})", self.quantity),
            Ok(e) => {
                let value = match e.noise {
                    Noise::StdErr(s) => fmt_pm(e.value, s),
                    Noise::Exact | Noise::OneRealisation => fmt_sig(e.value, 3),
                };
                let tail = match e.noise {
                    Noise::OneRealisation => " (one realisation, no standard error)".to_owned(),
                    _ if self.verdict() == Verdict::Inconclusive => match self.decide_factor() {
                        Some(f) => {
                            format!(" (about {}× the trials would decide it at this value)", fmt_sig(f, 2))
                        }
                        None => " (at the threshold: no number of trials decides it)".to_owned(),
                    },
                    _ => String::new(),
                };
                format!("{} = {value}{}{tail}", self.quantity, self.unit)
            }
        }
    }
}

/// One claim, its checks and the numbers behind it.
#[derive(Debug, Clone, PartialEq)]
pub struct ClaimResult {
    /// Short identifier (`C1`, …).
    pub id: &'static str,
    /// The figure it is about.
    pub figure: Figure,
    /// The paper's words.
    pub words: &'static str,
    /// The quantity our check uses (and which bound, where one is involved) and its threshold.
    pub threshold: String,
    /// The comparisons; the claim holds if all of them do ([`Verdict::all`]).
    pub checks: Vec<Check>,
    /// The numbers the checks are computed from (may be empty).
    pub data: String,
}

impl ClaimResult {
    /// The verdict of the conjunction of the checks.
    pub fn verdict(&self) -> Verdict {
        Verdict::all(self.checks.iter().map(Check::verdict))
    }

    /// Our values, one per check, with each check's verdict; a check that does not hold (or is
    /// not decided) is marked `[does not hold]`, `[inconclusive]`, `[not checkable]` unless it is
    /// the claim's only check.
    pub fn ours_parts(&self) -> Vec<(String, Verdict)> {
        let all = self.verdict();
        self.checks
            .iter()
            .map(|c| {
                let v = c.verdict();
                if v == Verdict::Holds || (v == all && self.checks.len() == 1) {
                    (c.text(), v)
                } else {
                    (format!("{} [{}]", c.text(), v.label().to_lowercase()), v)
                }
            })
            .collect()
    }

    /// [`ClaimResult::ours_parts`] on one line, separated by `; `.
    pub fn ours(&self) -> String {
        self.ours_parts().into_iter().map(|p| p.0).collect::<Vec<_>>().join("; ")
    }
}

/// Every claim of a folder and the problems met while reading it.
#[derive(Debug, Clone, PartialEq)]
pub struct ClaimsReport {
    /// Every claim, in the order of docs/claims.md (a claim whose file is missing is there too,
    /// NOT CHECKABLE).
    pub claims: Vec<ClaimResult>,
    /// Missing or unreadable files and missing schemes; empty when every file was read.
    pub problems: Vec<ClaimsError>,
}

impl ClaimsReport {
    /// The number of claims with each verdict.
    pub fn count(&self, v: Verdict) -> usize {
        self.claims.iter().filter(|c| c.verdict() == v).count()
    }
}

/// Formats `x` with `sig` significant digits: fixed notation for `10⁻² ≤ |x| < 10⁴`, otherwise
/// scientific (`3.75e-3`). Non-finite values print as `inf`, `-inf`, `NaN`.
pub fn fmt_sig(x: f64, sig: usize) -> String {
    if !x.is_finite() {
        return format!("{x}");
    }
    if x == 0.0 {
        return "0".into();
    }
    let sig = sig.max(1);
    let a = x.abs();
    if (1e-2..1e4).contains(&a) {
        let mag = a.log10().floor() as i32;
        let decimals = (sig as i32 - 1 - mag).max(0) as usize;
        format!("{x:.decimals$}")
    } else {
        format!("{x:.p$e}", p = sig - 1)
    }
}

/// `value ± se` with 3 significant digits for the value and 2 for the standard error, both in
/// the value's notation (`0.0413 ± 0.0047`, `9.78e-3 ± 1.0e-3`).
pub fn fmt_pm(value: f64, se: f64) -> String {
    let fixed = |x: f64| x.is_finite() && (x == 0.0 || (1e-2..1e4).contains(&x.abs()));
    let v = fmt_sig(value, 3);
    let s = if fixed(value) && (1e-4..1e4).contains(&se) {
        let mag = se.log10().floor() as i32;
        format!("{se:.d$}", d = (1 - mag).max(0) as usize)
    } else if se.is_finite() && se > 0.0 {
        format!("{se:.1e}")
    } else {
        fmt_sig(se, 2)
    };
    format!("{v} ± {s}")
}

/// An x value of figure `fig` as the claims print it ([`Experiment::x_text`]).
pub(crate) fn fmt_x(fig: Figure, x: f64) -> String {
    fig.experiment().x_text(x)
}

// ---------------------------------------------------------------------------------------------
// Reading the CSV files.

/// One row of a tidy table (`x, scheme, trials, rmse_m, rmse_ci95_lo_m, rmse_ci95_hi_m,
/// peb_known_pilot_m, peb_conditional_m, peb_paper_style_m, peb_pilot_gain_m, peb_pilot_clock_m`).
#[derive(Debug, Clone)]
pub(crate) struct TidyRow {
    pub(crate) x: f64,
    pub(crate) scheme: String,
    pub(crate) rmse: Option<f64>,
    /// The standard error recovered from the interval (None: empty interval cells).
    pub(crate) se: Option<f64>,
    pub(crate) peb_known: Option<f64>,
    pub(crate) peb_cond: Option<f64>,
    pub(crate) peb_paper: Option<f64>,
    pub(crate) peb_pilot_gain: Option<f64>,
    pub(crate) peb_pilot_clock: Option<f64>,
}

pub(crate) struct Csv {
    pub(crate) path: PathBuf,
    pub(crate) headers: Vec<String>,
    pub(crate) records: Vec<(u64, csv::StringRecord)>,
}

pub(crate) fn read_csv(path: &Path, required: &[&str]) -> Result<Csv, ClaimsError> {
    let bad = |message: String| ClaimsError::UnreadableCsv { path: path.to_path_buf(), message };
    let mut r = csv::Reader::from_path(path).map_err(|e| bad(e.to_string()))?;
    let headers: Vec<String> =
        r.headers().map_err(|e| bad(e.to_string()))?.iter().map(String::from).collect();
    for c in required {
        if !headers.iter().any(|h| h == c) {
            return Err(bad(format!("no column {c}")));
        }
    }
    let mut records = Vec::new();
    for rec in r.records() {
        let rec = rec.map_err(|e| bad(e.to_string()))?;
        let line = rec.position().map_or(0, |p| p.line());
        records.push((line, rec));
    }
    Ok(Csv { path: path.to_path_buf(), headers, records })
}

impl Csv {
    fn bad(&self, line: u64, message: String) -> ClaimsError {
        ClaimsError::UnreadableCsv { path: self.path.clone(), message: format!("line {line}: {message}") }
    }

    pub(crate) fn cell<'a>(&self, rec: &'a csv::StringRecord, col: &str) -> &'a str {
        let i = self.headers.iter().position(|h| h == col).expect("required columns are checked on reading");
        rec.get(i).unwrap_or("")
    }

    /// A numeric cell: empty is `None` (not applicable or singular, docs/figures.md); anything
    /// else must parse as a finite number (the figures never write NaN or ±inf).
    pub(crate) fn number(
        &self,
        line: u64,
        rec: &csv::StringRecord,
        col: &str,
    ) -> Result<Option<f64>, ClaimsError> {
        let s = self.cell(rec, col).trim();
        if s.is_empty() {
            return Ok(None);
        }
        match s.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(Some(v)),
            _ => Err(self.bad(line, format!("{col} = \"{s}\" is not a finite number"))),
        }
    }

    pub(crate) fn required(&self, line: u64, rec: &csv::StringRecord, col: &str) -> Result<f64, ClaimsError> {
        self.number(line, rec, col)?.ok_or_else(|| self.bad(line, format!("empty {col}")))
    }
}

pub(crate) fn read_tidy(path: &Path) -> Result<Vec<TidyRow>, ClaimsError> {
    let csv = read_csv(path, &TIDY_COLUMNS)?;
    let mut rows = Vec::new();
    for (line, rec) in &csv.records {
        let line = *line;
        // RMSEs, their intervals and the bounds are lengths: a negative one is not a figure's.
        let n = |c: &str| match csv.number(line, rec, c)? {
            Some(v) if v < 0.0 => Err(csv.bad(line, format!("{c} = {v:e} m is negative"))),
            v => Ok(v),
        };
        let x = csv.required(line, rec, "x")?;
        let rmse = n("rmse_m")?;
        let (lo, hi) = (n("rmse_ci95_lo_m")?, n("rmse_ci95_hi_m")?);
        let se = match (rmse, lo, hi) {
            (Some(r), Some(lo), Some(hi)) => {
                // The writer's interval is `max(0, r − 1.96 se), r + 1.96 se`: symmetric unless
                // clipped. Anything else is not the interval the standard error is read from.
                let half = hi - r;
                let tol = 1e-9 * hi.abs().max(f64::MIN_POSITIVE);
                let symmetric = lo == 0.0 && r - lo <= half + tol || ((r - lo) - half).abs() <= tol;
                if !(half >= 0.0 && lo <= r && symmetric && half.is_finite()) {
                    return Err(csv.bad(
                        line,
                        format!(
                            "the interval [{lo:e}, {hi:e}] m is not rmse_m = {r:e} m ± 1.96 standard errors"
                        ),
                    ));
                }
                Some(half / CI95_Z)
            }
            _ => None,
        };
        rows.push(TidyRow {
            x,
            scheme: csv.cell(rec, "scheme").to_string(),
            rmse,
            se,
            peb_known: n("peb_known_pilot_m")?,
            peb_cond: n("peb_conditional_m")?,
            peb_paper: n("peb_paper_style_m")?,
            peb_pilot_gain: n("peb_pilot_gain_m")?,
            peb_pilot_clock: n("peb_pilot_clock_m")?,
        });
    }
    Ok(rows)
}

/// A figure's file: read, absent or unreadable.
pub(crate) enum Loaded<T> {
    Ok(T),
    /// Why not (already recorded as a problem).
    Failed(String),
}

/// What the claims of a folder are read with: the folder and the problems found so far (missing
/// or unreadable files, missing schemes), each reported once.
pub struct Ctx<'a> {
    pub(crate) dir: &'a Path,
    pub(crate) problems: Vec<ClaimsError>,
}

impl Ctx<'_> {
    pub(crate) fn path(&self, f: Figure) -> PathBuf {
        self.dir.join(format!("{}.csv", f.name()))
    }

    pub(crate) fn load<T>(&mut self, f: Figure, read: impl Fn(&Path) -> Result<T, ClaimsError>) -> Loaded<T> {
        let path = self.path(f);
        if !path.is_file() {
            let e = ClaimsError::MissingCsv { path, figure: f.name() };
            // Two figures' claims may read one file: report it once.
            if !self.problems.contains(&e) {
                self.problems.push(e);
            }
            return Loaded::Failed(format!("{}.csv is missing", f.name()));
        }
        match read(&path) {
            Ok(t) => Loaded::Ok(t),
            Err(e) => {
                if !self.problems.contains(&e) {
                    self.problems.push(e);
                }
                Loaded::Failed(format!("{}.csv is unreadable", f.name()))
            }
        }
    }

    /// The rows of one scheme sorted by x; an absent scheme is a problem, a repeated x is not
    /// checkable.
    pub(crate) fn series<'t>(
        &mut self,
        f: Figure,
        t: &'t [TidyRow],
        scheme: impl SchemeId,
    ) -> Result<Vec<&'t TidyRow>, String> {
        let scheme = scheme.label();
        let mut v: Vec<&TidyRow> = t.iter().filter(|r| r.scheme == scheme).collect();
        if v.is_empty() {
            let e = ClaimsError::MissingScheme { path: self.path(f), scheme: scheme.to_string() };
            if !self.problems.contains(&e) {
                self.problems.push(e);
            }
            return Err(format!("no rows for \"{scheme}\" in {}.csv", f.name()));
        }
        v.sort_by(|a, b| a.x.total_cmp(&b.x));
        if let Some(w) = v.windows(2).find(|w| w[0].x == w[1].x) {
            return Err(format!("\"{scheme}\" has two rows at x = {}", w[0].x));
        }
        Ok(v)
    }
}

/// The RMSE of a row with its standard error.
pub(crate) fn rmse_of(f: Figure, r: &TidyRow) -> Result<Estimate, String> {
    let at = fmt_x(f, r.x);
    let v = r.rmse.ok_or_else(|| format!("empty rmse_m of \"{}\" at {at}", r.scheme))?;
    let se = r.se.ok_or_else(|| format!("no confidence interval for \"{}\" at {at}", r.scheme))?;
    Ok(Estimate::with_se(v, se))
}

pub(crate) fn bound_of(f: Figure, r: &TidyRow, which: Bound) -> Result<Estimate, String> {
    let (v, col) = match which {
        Bound::KnownPilot => (r.peb_known, "peb_known_pilot_m"),
        Bound::Conditional => (r.peb_cond, "peb_conditional_m"),
        Bound::PaperStyle => (r.peb_paper, "peb_paper_style_m"),
        Bound::PilotGain => (r.peb_pilot_gain, "peb_pilot_gain_m"),
        Bound::PilotClock => (r.peb_pilot_clock, "peb_pilot_clock_m"),
    };
    v.map(Estimate::exact).ok_or_else(|| format!("empty {col} of \"{}\" at {}", r.scheme, fmt_x(f, r.x)))
}

#[derive(Clone, Copy)]
pub(crate) enum Bound {
    KnownPilot,
    Conditional,
    PaperStyle,
    PilotGain,
    PilotClock,
}

pub(crate) fn pm(e: &Result<Estimate, String>, unit: &str) -> String {
    match e {
        Ok(Estimate { value, noise: Noise::StdErr(s) }) => format!("{}{unit}", fmt_pm(*value, *s)),
        Ok(e) => format!("{}{unit}", fmt_sig(e.value, 3)),
        Err(_) => "n/a".into(),
    }
}

pub(crate) fn ratio_of(
    a: &Result<Estimate, String>,
    b: &Result<Estimate, String>,
) -> Result<Estimate, String> {
    match (a, b) {
        (Ok(a), Ok(b)) => finite_ratio(*a, *b),
        (Err(e), _) | (_, Err(e)) => Err(e.clone()),
    }
}

/// [`Estimate::ratio`], or why it cannot be checked: a ratio or a standard error that is not
/// finite (a zero denominator) is not a number a claim can be decided on.
pub(crate) fn finite_ratio(a: Estimate, b: Estimate) -> Result<Estimate, String> {
    let r = Estimate::ratio(a, b);
    if r.value.is_finite() && r.se().is_finite() {
        Ok(r)
    } else {
        Err(format!("the ratio of {} to {} is not a finite number", fmt_sig(a.value, 3), fmt_sig(b.value, 3)))
    }
}

pub(crate) fn check(
    quantity: String,
    unit: &'static str,
    threshold: Threshold,
    estimate: Result<Estimate, String>,
) -> Check {
    Check { quantity, unit, threshold, estimate }
}

// ---------------------------------------------------------------------------------------------

/// The row of each scheme at the lowest (`lowest = true`) or highest x; the schemes must agree
/// on that x.
pub(crate) fn rows_at<'t>(
    cx: &mut Ctx,
    f: Figure,
    t: &'t [TidyRow],
    schemes: &[impl SchemeId],
    lowest: bool,
) -> Result<Vec<&'t TidyRow>, String> {
    let mut out = Vec::new();
    for &s in schemes {
        let v = cx.series(f, t, s)?;
        out.push(if lowest { v[0] } else { v[v.len() - 1] });
    }
    if out.windows(2).any(|w| w[0].x != w[1].x) {
        return Err(format!(
            "the schemes' {} x differ: {}",
            if lowest { "lowest" } else { "highest" },
            out.iter().map(|r| format!("{} at {}", r.scheme, fmt_x(f, r.x))).collect::<Vec<_>>().join(", ")
        ));
    }
    Ok(out)
}

/// Checks "`target` is worse (higher RMSE) than each of `others`" at the given rows.
pub(crate) fn worst_checks(f: Figure, rows: &[&TidyRow], target: impl SchemeId) -> (Vec<Check>, String) {
    let target = target.label();
    let at = fmt_x(f, rows[0].x);
    let t = rows.iter().find(|r| r.scheme == target).expect("target is among the rows");
    let checks = rows
        .iter()
        .filter(|r| r.scheme != target)
        .map(|r| {
            check(
                format!("{target} / {} at {at}", r.scheme),
                "",
                Threshold::Above(1.0),
                ratio_of(&rmse_of(f, t), &rmse_of(f, r)),
            )
        })
        .collect();
    let data = format!(
        "RMSE at {at}: {}",
        rows.iter()
            .map(|r| format!("{} {}", r.scheme, pm(&rmse_of(f, r), " m")))
            .collect::<Vec<_>>()
            .join(", ")
    );
    (checks, data)
}

/// Checks every claim of docs/claims.md against the CSV files in `dir`. Every claim is returned:
/// one whose file is missing or unreadable is NOT CHECKABLE and the file is listed in
/// [`ClaimsReport::problems`].
///
/// # Errors
/// [`ClaimsError::NotADirectory`] if `dir` is not a directory.
pub fn check_claims(dir: &Path) -> Result<ClaimsReport, ClaimsError> {
    if !dir.is_dir() {
        return Err(ClaimsError::NotADirectory { path: dir.to_path_buf() });
    }
    let mut cx = Ctx { dir, problems: Vec::new() };
    let mut out: Vec<ClaimResult> = Figure::ALL.iter().flat_map(|f| f.experiment().claims(&mut cx)).collect();
    // docs/claims.md's order: by number (C1 … C13), whichever figure decides a claim.
    out.sort_by_key(|c| claim_number(c.id));
    Ok(ClaimsReport { claims: out, problems: cx.problems })
}

/// The number of a claim id (`C11` → 11, `C8b` → 8); ids without one sort last.
fn claim_number(id: &str) -> u32 {
    let digits: String = id.trim_start_matches('C').chars().take_while(char::is_ascii_digit).collect();
    digits.parse().unwrap_or(u32::MAX)
}

/// A claim whose every check failed for one reason.
pub(crate) fn unchecked(
    id: &'static str,
    figure: Figure,
    words: &'static str,
    threshold: String,
    why: String,
) -> ClaimResult {
    ClaimResult {
        id,
        figure,
        words,
        threshold,
        checks: vec![check("the data".into(), "", Threshold::AtLeast(0.0), Err(why))],
        data: String::new(),
    }
}

// ---------------------------------------------------------------------------------------------
// The report pages.

/// The rule stated at the top of every report.
pub const NOISE_RULE: &str = "± is one Monte Carlo standard error, read from the CSVs' 95 % intervals (ratios: delta method, independent terms); bounds carry no Monte Carlo noise. A verdict is INCONCLUSIVE when its threshold lies within 2 standard errors of our value. A claim holds only if all of its checks hold (docs/claims.md).";

fn summary(rep: &ClaimsReport) -> String {
    format!(
        "{} claims: {} hold, {} do not hold, {} inconclusive, {} not checkable",
        rep.claims.len(),
        rep.count(Verdict::Holds),
        rep.count(Verdict::DoesNotHold),
        rep.count(Verdict::Inconclusive),
        rep.count(Verdict::NotCheckable)
    )
}

/// The CSS class of a verdict in `index.html`.
fn css(v: Verdict) -> &'static str {
    match v {
        Verdict::Holds => "holds",
        Verdict::DoesNotHold => "fails",
        Verdict::Inconclusive => "inconclusive",
        Verdict::NotCheckable => "unchecked",
    }
}

/// The claims as plain text (`claims.txt`, `nfloc claims DIR`): per claim its verdict, the
/// paper's words, the threshold, our values with their standard errors (one check per line), the
/// numbers behind them; then the count of each verdict and the problems met.
pub fn claims_text(rep: &ClaimsReport) -> String {
    let mut s = format!("Claims of the paper's §V (docs/claims.md)\n{NOISE_RULE}\n\n");
    let line = |s: &mut String, label: &str, text: &str| {
        let _ = writeln!(
            s,
            "     {:<10} {text}",
            if label.is_empty() { String::new() } else { format!("{label}:") }
        );
    };
    for c in &rep.claims {
        let _ = writeln!(s, "{:<4} {:<12} {}", c.id, c.figure.name(), c.verdict().label());
        line(&mut s, "the paper", &format!("\"{}\"", c.words));
        line(&mut s, "threshold", &c.threshold);
        for (i, (part, _)) in c.ours_parts().iter().enumerate() {
            line(&mut s, if i == 0 { "ours" } else { "" }, part);
        }
        if !c.data.is_empty() {
            line(&mut s, "from", &c.data);
        }
    }
    let _ = writeln!(s, "\n{}", summary(rep));
    for p in &rep.problems {
        let _ = writeln!(s, "problem: {p}");
    }
    s
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

/// Escapes the characters Markdown would read as markup in our text.
fn md(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for ch in s.chars() {
        if matches!(ch, '*' | '_' | '`' | '[' | ']' | '<' | '>' | '|' | '\\') {
            o.push('\\');
        }
        o.push(ch);
    }
    o
}

/// The page of a run folder as `(README.md, index.html)`: every figure's picture beside the
/// paper's claims about it and our verdicts, with the same text as [`claims_text`].
pub fn report_pages(dir: &Path, rep: &ClaimsReport) -> (String, String) {
    let mut m = format!(
        "# nfloc: the paper's figures reproduced\n\nEach figure as written by `nfloc reproduce`, with the claims of the paper's §V about it and what we measured (docs/claims.md says how each claim is read).\n\n{}\n\n**{}**\n\n",
        md(NOISE_RULE),
        summary(rep)
    );
    let mut h = String::from(concat!(
        "<!doctype html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>nfloc: figures reproduced</title>\n<style>\n",
        "body{font-family:system-ui,sans-serif;max-width:1200px;margin:auto;padding:0 16px;line-height:1.4;color:#222}\n",
        "img{max-width:100%;height:auto;border:1px solid #ddd}\n",
        "table{border-collapse:collapse;table-layout:fixed;width:100%;margin:8px 0 28px}\n",
        "th,td{border:1px solid #ccc;vertical-align:top;padding:6px 8px;text-align:left;font-size:14px}\n",
        "th{background:#f3f3f3} td.id{white-space:nowrap;font-weight:bold}\n",
        "td.v{white-space:nowrap;font-weight:bold} .holds{color:#075e07;background:#e6f4e6}\n",
        ".fails{color:#9b0000;background:#fbe7e7} .inconclusive{color:#7a4d00;background:#fff3d6}\n",
        ".unchecked{color:#444;background:#e8e8e8} .rule{background:#f7f7f7;padding:8px 12px;border-left:4px solid #888}\n",
        "td div.part{margin:0 0 3px} td span.holds,td span.fails,td span.inconclusive,td span.unchecked{background:none}\n",
        "small{color:#555}\n",
        ".problem{color:#9b0000} .paper{font-style:italic}\n",
        "</style></head><body>\n<h1>nfloc: the paper's figures reproduced</h1>\n",
    ));
    let _ = writeln!(
        h,
        "<p>Each figure as written by <code>nfloc reproduce</code>, with the claims of the paper's §V about it and what we measured (docs/claims.md says how each claim is read).</p>\n<p class=\"rule\">{}</p>\n<p><b>{}</b></p>",
        esc(NOISE_RULE),
        esc(&summary(rep))
    );
    // The verdicts at a glance, each linked to its figure.
    m += "| claim | figure | verdict |\n|---|---|---|\n";
    h += "<table style=\"width:auto\">\n<tr><th>claim</th><th>figure</th><th>verdict</th></tr>\n";
    for c in &rep.claims {
        let (n, v) = (c.figure.name(), c.verdict());
        let _ = writeln!(m, "| {} | [{n}](#{n}) | {} |", c.id, v.label());
        let _ = writeln!(
            h,
            "<tr><td class=\"id\">{}</td><td><a href=\"#{n}\">{n}</a></td><td class=\"v {}\">{}</td></tr>",
            c.id,
            css(v),
            v.label()
        );
    }
    m += "\n";
    h += "</table>\n";
    if !rep.problems.is_empty() {
        m += "Problems:\n\n";
        h += "<ul>\n";
        for p in &rep.problems {
            let _ = writeln!(m, "- {}", md(&p.to_string()));
            let _ = writeln!(h, "<li class=\"problem\">{}</li>", esc(&p.to_string()));
        }
        m += "\n";
        h += "</ul>\n";
    }
    for f in Figure::ALL {
        let n = f.name();
        let here = dir.join(format!("{n}.csv")).is_file();
        let _ = write!(m, "## {n}\n\n");
        let _ = writeln!(h, "<h2 id=\"{n}\">{n}</h2>");
        if here {
            // The npz (the same table for numpy) is linked where it was written.
            let npz = dir.join(format!("{n}.npz")).is_file();
            let npz_md = if npz { format!(" ([{n}.npz]({n}.npz))") } else { String::new() };
            let npz_html = if npz { format!(" (<a href=\"{n}.npz\">{n}.npz</a>)") } else { String::new() };
            let _ = write!(
                m,
                "![{n}]({n}.png)\n\nData: [{n}.csv]({n}.csv){npz_md}, run record: [{n}.json]({n}.json)\n\n"
            );
            let _ = writeln!(
                h,
                "<img src=\"{n}.png\" alt=\"{n}\" width=\"1000\">\n<p>Data: <a href=\"{n}.csv\">{n}.csv</a>{npz_html}, run record: <a href=\"{n}.json\">{n}.json</a></p>"
            );
            if let Some(t) = run_time(dir, n) {
                let _ = write!(m, "{}\n\n", md(&t));
                let _ = writeln!(h, "<p><small>{}</small></p>", esc(&t));
            }
        } else {
            let _ = write!(m, "{n}.csv is missing.\n\n");
            let _ = writeln!(h, "<p class=\"problem\">{n}.csv is missing.</p>");
        }
        let claims: Vec<&ClaimResult> = rep.claims.iter().filter(|c| c.figure == f).collect();
        if claims.is_empty() {
            continue;
        }
        h += "<table>\n<colgroup><col style=\"width:5%\"><col style=\"width:13%\"><col style=\"width:20%\"><col style=\"width:24%\"><col style=\"width:38%\"></colgroup>\n<tr><th>claim</th><th>verdict</th><th>the paper</th><th>threshold</th><th>ours</th></tr>\n";
        for c in claims {
            let (v, label) = (c.verdict(), c.verdict().label());
            let _ = write!(
                m,
                "**{} — {label}**\n\n- the paper: \"{}\"\n- threshold: {}\n- ours:\n",
                c.id,
                md(c.words),
                md(&c.threshold)
            );
            let mut ours = String::new();
            for (part, pv) in c.ours_parts() {
                let _ = writeln!(m, "  - {}", md(&part));
                let _ = match pv {
                    Verdict::Holds => write!(ours, "<div class=\"part\">{}</div>", esc(&part)),
                    _ => write!(
                        ours,
                        "<div class=\"part\"><span class=\"{}\">{}</span></div>",
                        css(pv),
                        esc(&part)
                    ),
                };
            }
            if !c.data.is_empty() {
                let _ = writeln!(m, "- from: {}", md(&c.data));
                let _ = write!(ours, "<small>from: {}</small>", esc(&c.data));
            }
            m += "\n";
            let _ = writeln!(
                h,
                "<tr><td class=\"id\">{}</td><td class=\"v {}\">{label}</td><td class=\"paper\">\"{}\"</td><td>{}</td><td>{ours}</td></tr>",
                c.id,
                css(v),
                esc(c.words),
                esc(&c.threshold),
            );
        }
        m += "\n";
        h += "</table>\n";
    }
    h += "</body></html>\n";
    (m, h)
}

/// The run time of figure `name` from its run record `DIR/NAME.json` (`seconds` and, after
/// `nfloc reproduce` / `nfloc figure`, `schemes`): "Run time: 12.34 s elapsed; units per scheme
/// (wall times summed across threads): ps-focus 10.21 s (4 units), ...". None when the record is
/// missing or has no time (a damaged record is reported elsewhere, through the claims).
pub fn run_time(dir: &Path, name: &str) -> Option<String> {
    let text = std::fs::read_to_string(dir.join(format!("{name}.json"))).ok()?;
    let v: serde_json::Value = serde_json::from_str(&text).ok()?;
    let mut line = format!("Run time: {} s elapsed", fmt_sig(v["seconds"].as_f64()?, 4));
    let schemes: Vec<String> = v["schemes"]
        .as_array()
        .into_iter()
        .flatten()
        .filter_map(|t| {
            let units = t["units"].as_u64().filter(|&u| u > 0)?;
            let what = if units == 1 { "unit" } else { "units" };
            Some(format!(
                "{} {} s ({units} {what})",
                t["scheme"].as_str()?,
                fmt_sig(t["unit_seconds"].as_f64()?, 4)
            ))
        })
        .collect();
    if !schemes.is_empty() {
        let _ = write!(line, "; units per scheme (wall times summed across threads): {}", schemes.join(", "));
    }
    Some(line)
}

/// Writes `dir/claims.txt` ([`claims_text`]), `dir/README.md` and `dir/index.html`
/// ([`report_pages`]).
///
/// # Errors
/// [`ExperimentError`] (an `NflocError::Write`) if a file cannot be written.
pub fn write_report(dir: &Path, rep: &ClaimsReport) -> Result<(), ExperimentError> {
    let (m, h) = report_pages(dir, rep);
    write_atomic(&dir.join("claims.txt"), &claims_text(rep))?;
    write_atomic(&dir.join("README.md"), &m)?;
    write_atomic(&dir.join("index.html"), &h)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn est(v: f64, se: f64) -> Result<Estimate, String> {
        Ok(Estimate::with_se(v, se))
    }

    fn verdict(th: Threshold, e: Result<Estimate, String>) -> Verdict {
        check("q".into(), "", th, e).verdict()
    }

    #[test]
    fn two_standard_errors_decide() {
        // 1.38 vs 1.40 with se 0.05 each side: inconclusive; far away: decided.
        assert_eq!(verdict(Threshold::AtMost(1.2), est(1.0, 0.05)), Verdict::Holds);
        assert_eq!(verdict(Threshold::AtMost(1.2), est(1.11, 0.05)), Verdict::Inconclusive);
        assert_eq!(verdict(Threshold::AtMost(1.2), est(1.29, 0.05)), Verdict::Inconclusive);
        assert_eq!(verdict(Threshold::AtMost(1.2), est(1.31, 0.05)), Verdict::DoesNotHold);
        assert_eq!(verdict(Threshold::Above(1.0), est(0.9, 0.01)), Verdict::DoesNotHold);
        assert_eq!(verdict(Threshold::Within(0.8, 1.25), est(1.0, 0.05)), Verdict::Holds);
        assert_eq!(verdict(Threshold::Within(0.8, 1.25), est(1.2, 0.05)), Verdict::Inconclusive);
        assert_eq!(verdict(Threshold::Within(0.8, 1.25), est(0.6, 0.05)), Verdict::DoesNotHold);
        // Exact values: the inequality alone.
        assert_eq!(verdict(Threshold::AtMost(1.5), Ok(Estimate::exact(1.5))), Verdict::Holds);
        assert_eq!(verdict(Threshold::Below(1.5), Ok(Estimate::exact(1.5))), Verdict::DoesNotHold);
    }

    #[test]
    fn trials_to_decide_inconclusive_checks() {
        let c = |th, e| check("q".into(), "", th, e);
        // 1.04 ± 0.032 against ≤ 1.05: margin 0.01, decided at se 0.005, (0.064/0.01)² = 40.96×.
        let i17b = c(Threshold::AtMost(1.05), est(1.04, 0.032));
        assert_eq!(i17b.verdict(), Verdict::Inconclusive);
        let f = i17b.trials_to_decide().unwrap();
        assert!((f - 40.96).abs() < 1e-9, "{f}");
        // At F× the trials (se / √F) the same value is decided; just short of F it is not.
        assert_eq!(
            c(Threshold::AtMost(1.05), est(1.04, 0.032 / (1.001 * f).sqrt())).verdict(),
            Verdict::Holds
        );
        assert_eq!(
            c(Threshold::AtMost(1.05), est(1.04, 0.032 / (0.999 * f).sqrt())).verdict(),
            Verdict::Inconclusive
        );
        // The same on the other side of the threshold, and for ≥.
        let over = c(Threshold::AtMost(1.05), est(1.06, 0.032));
        assert!((over.trials_to_decide().unwrap() - 40.96).abs() < 1e-9);
        let at_least = c(Threshold::AtLeast(2.0), est(2.1, 0.1));
        assert!((at_least.trials_to_decide().unwrap() - 4.0).abs() < 1e-12);
        // Within: the undecided side; both undecided: the larger factor.
        let within = c(Threshold::Within(0.8, 1.25), est(1.2, 0.05));
        assert!((within.trials_to_decide().unwrap() - 4.0).abs() < 1e-9);
        let both = c(Threshold::Within(0.9, 1.1), est(1.05, 0.1));
        assert!((both.trials_to_decide().unwrap() - 16.0).abs() < 1e-9);
        // Decided, exact or not checkable: none; exactly at the threshold: none, and said so.
        assert_eq!(c(Threshold::AtMost(1.2), est(1.0, 0.05)).trials_to_decide(), None);
        assert_eq!(c(Threshold::AtMost(1.2), Ok(Estimate::exact(1.0))).trials_to_decide(), None);
        assert_eq!(c(Threshold::AtMost(1.2), Err("gone".into())).trials_to_decide(), None);
        let at = c(Threshold::AtMost(1.05), est(1.05, 0.01));
        assert_eq!(at.trials_to_decide(), None);
        assert!(at.text().ends_with("(at the threshold: no number of trials decides it)"), "{}", at.text());
        assert_eq!(i17b.text(), "q = 1.04 ± 0.032 (about 41× the trials would decide it at this value)");
    }

    #[test]
    fn nan_and_missing_are_not_checkable() {
        assert_eq!(verdict(Threshold::AtMost(1.2), est(f64::NAN, 0.1)), Verdict::NotCheckable);
        assert_eq!(verdict(Threshold::AtMost(1.2), est(1.0, f64::NAN)), Verdict::NotCheckable);
        assert_eq!(verdict(Threshold::AtLeast(0.0), Ok(Estimate::exact(f64::NAN))), Verdict::NotCheckable);
        assert_eq!(verdict(Threshold::AtMost(1.2), Err("gone".into())), Verdict::NotCheckable);
    }

    #[test]
    fn conjunction() {
        use Verdict::*;
        assert_eq!(Verdict::all([]), NotCheckable, "an empty conjunction must not hold");
        assert_eq!(Verdict::all([Holds, Holds]), Holds);
        assert_eq!(Verdict::all([Holds, Inconclusive]), Inconclusive);
        assert_eq!(Verdict::all([Inconclusive, NotCheckable]), NotCheckable);
        assert_eq!(Verdict::all([NotCheckable, DoesNotHold, Holds]), DoesNotHold);
    }

    #[test]
    fn ratio_standard_error_matches_finite_differences() {
        // Delta method: se(a/b)² = (∂r/∂a se_a)² + (∂r/∂b se_b)², derivatives by central
        // differences (step 1e-6 relative; truncation error O(h²) ≈ 1e-12 relative).
        let (a, sa, b, sb) = (0.3, 0.02, 0.12, 0.005);
        let r = Estimate::ratio(Estimate::with_se(a, sa), Estimate::with_se(b, sb));
        let h = 1e-6;
        let da = ((a * (1.0 + h)) / b - (a * (1.0 - h)) / b) / (2.0 * a * h);
        let db = (a / (b * (1.0 + h)) - a / (b * (1.0 - h))) / (2.0 * b * h);
        let want = (da * sa).hypot(db * sb);
        let Noise::StdErr(got) = r.noise else { panic!("the noise is not a standard error") };
        assert!((r.value - 2.5).abs() < 1e-15);
        assert!((got / want - 1.0).abs() < 1e-8, "{got} vs {want}");
        // A bound in the denominator adds no noise.
        let r = Estimate::ratio(Estimate::with_se(a, sa), Estimate::exact(b));
        let Noise::StdErr(got) = r.noise else { panic!("the noise is not a standard error") };
        assert!((got / (sa / b) - 1.0).abs() < 1e-15, "{got}");
        assert_eq!(Estimate::ratio(Estimate::exact(a), Estimate::exact(b)).noise, Noise::Exact);
    }

    #[test]
    fn significant_digits() {
        assert_eq!(fmt_sig(0.009784556585689917, 3), "9.78e-3");
        assert_eq!(fmt_sig(0.448839221445219, 3), "0.449");
        assert_eq!(fmt_sig(12.83, 3), "12.8");
        assert_eq!(fmt_sig(1.0, 3), "1.00");
        assert_eq!(fmt_sig(-0.25, 2), "-0.25");
        assert_eq!(fmt_sig(4.2e-6, 2), "4.2e-6");
        assert_eq!(fmt_sig(123456.0, 3), "1.23e5");
        assert_eq!(fmt_sig(0.0, 3), "0");
        assert_eq!(fmt_sig(f64::NAN, 3), "NaN");
        assert_eq!(fmt_pm(0.0413, 4.7e-3), "0.0413 ± 0.0047");
        assert_eq!(fmt_pm(9.78e-3, 1.0e-3), "9.78e-3 ± 1.0e-3");
        assert_eq!(fmt_pm(1.05, 0.17), "1.05 ± 0.17");
        assert_eq!(fmt_pm(740.2, 78.4), "740 ± 78");
        assert_eq!(fmt_pm(13.9, 5.2), "13.9 ± 5.2");
        assert_eq!(fmt_pm(1.0526, 0.01053), "1.05 ± 0.011");
    }

    /// The run-time line of the pages, from a run record: 4 significant digits, schemes without
    /// units left out; nothing from a missing record or one without `seconds` (a merged or
    /// older folder), and no scheme part from a record without `schemes`.
    #[test]
    fn run_time_reads_the_run_record() {
        let dir = std::env::temp_dir().join(format!("nfloc-run-time-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let record = |name: &str, v: serde_json::Value| {
            std::fs::write(dir.join(format!("{name}.json")), v.to_string()).unwrap();
        };
        record(
            "a",
            serde_json::json!({"seconds": 12.3456, "schemes": [
                {"scheme": "ps-focus", "units": 4, "unit_seconds": 20.0},
                {"scheme": "random", "units": 0, "unit_seconds": 0.0},
                {"scheme": "Fully digital", "units": 1, "unit_seconds": 0.0123}]}),
        );
        assert_eq!(
            run_time(&dir, "a").unwrap(),
            "Run time: 12.35 s elapsed; units per scheme (wall times summed across threads): ps-focus 20.00 s (4 units), Fully digital 0.01230 s (1 unit)"
        );
        record("merged", serde_json::json!({"seconds": 0.5}));
        assert_eq!(run_time(&dir, "merged").unwrap(), "Run time: 0.5000 s elapsed");
        record("old", serde_json::json!({"figure": "old"}));
        assert_eq!(run_time(&dir, "old"), None);
        assert_eq!(run_time(&dir, "missing"), None);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
