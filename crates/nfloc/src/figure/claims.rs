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

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use thiserror::Error;

use super::{Figure, TIDY_COLUMNS};
use crate::NflocError;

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
        let v = e.value;
        match self.threshold {
            Threshold::AtMost(c) => side(c - v, false),
            Threshold::Below(c) => side(c - v, true),
            Threshold::AtLeast(c) => side(v - c, false),
            Threshold::Above(c) => side(v - c, true),
            Threshold::Within(a, b) => Verdict::all([side(v - a, false), side(b - v, false)]),
        }
    }

    /// `quantity = value ± se unit`, as printed.
    pub fn text(&self) -> String {
        match &self.estimate {
            Err(why) => format!("{}: not checkable ({why})", self.quantity),
            Ok(e) => {
                let value = match e.noise {
                    Noise::StdErr(s) => fmt_pm(e.value, s),
                    Noise::Exact | Noise::OneRealisation => fmt_sig(e.value, 3),
                };
                let tail = match e.noise {
                    Noise::OneRealisation => " (one realisation, no standard error)",
                    _ => "",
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

fn fmt_x(fig: Figure, x: f64) -> String {
    let v = if x.fract() == 0.0 && x.abs() < 1e15 { format!("{x:.0}") } else { fmt_sig(x, 4) };
    match fig {
        Figure::RmseVsSnr | Figure::CrbVsSnr => format!("{v} dB"),
        Figure::Convergence => format!("iteration {v}"),
        Figure::RmseVsNt => format!("N_t = {v}"),
        Figure::RmseVsM => format!("M = {v}"),
        Figure::Track => format!("step {v}"),
        Figure::Heatmap => v,
    }
}

// ---------------------------------------------------------------------------------------------
// Reading the CSV files.

/// One row of a tidy table (`x, scheme, trials, rmse_m, rmse_ci95_lo_m, rmse_ci95_hi_m,
/// peb_known_pilot_m, peb_conditional_m, peb_paper_style_m`).
#[derive(Debug, Clone)]
struct TidyRow {
    x: f64,
    scheme: String,
    rmse: Option<f64>,
    /// The standard error recovered from the interval (None: empty interval cells).
    se: Option<f64>,
    peb_known: Option<f64>,
    peb_cond: Option<f64>,
    peb_paper: Option<f64>,
}

struct Csv {
    path: PathBuf,
    headers: Vec<String>,
    records: Vec<(u64, csv::StringRecord)>,
}

fn read_csv(path: &Path, required: &[&str]) -> Result<Csv, ClaimsError> {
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

    fn cell<'a>(&self, rec: &'a csv::StringRecord, col: &str) -> &'a str {
        let i = self.headers.iter().position(|h| h == col).expect("required columns are checked on reading");
        rec.get(i).unwrap_or("")
    }

    /// A numeric cell: empty is `None` (not applicable or singular, docs/figures.md); anything
    /// else must parse as a number that is not NaN.
    fn number(&self, line: u64, rec: &csv::StringRecord, col: &str) -> Result<Option<f64>, ClaimsError> {
        let s = self.cell(rec, col).trim();
        if s.is_empty() {
            return Ok(None);
        }
        match s.parse::<f64>() {
            Ok(v) if !v.is_nan() => Ok(Some(v)),
            _ => Err(self.bad(line, format!("{col} = \"{s}\" is not a number"))),
        }
    }

    fn required(&self, line: u64, rec: &csv::StringRecord, col: &str) -> Result<f64, ClaimsError> {
        self.number(line, rec, col)?.ok_or_else(|| self.bad(line, format!("empty {col}")))
    }
}

fn read_tidy(path: &Path) -> Result<Vec<TidyRow>, ClaimsError> {
    let csv = read_csv(path, &TIDY_COLUMNS)?;
    let mut rows = Vec::new();
    for (line, rec) in &csv.records {
        let line = *line;
        let n = |c| csv.number(line, rec, c);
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
        });
    }
    Ok(rows)
}

/// A figure's file: read, absent or unreadable.
enum Loaded<T> {
    Ok(T),
    /// Why not (already recorded as a problem).
    Failed(String),
}

struct Ctx<'a> {
    dir: &'a Path,
    problems: Vec<ClaimsError>,
}

impl Ctx<'_> {
    fn path(&self, f: Figure) -> PathBuf {
        self.dir.join(format!("{}.csv", f.name()))
    }

    fn load<T>(&mut self, f: Figure, read: impl Fn(&Path) -> Result<T, ClaimsError>) -> Loaded<T> {
        let path = self.path(f);
        if !path.is_file() {
            self.problems.push(ClaimsError::MissingCsv { path, figure: f.name() });
            return Loaded::Failed(format!("{}.csv is missing", f.name()));
        }
        match read(&path) {
            Ok(t) => Loaded::Ok(t),
            Err(e) => {
                self.problems.push(e);
                Loaded::Failed(format!("{}.csv is unreadable", f.name()))
            }
        }
    }

    /// The rows of one scheme sorted by x; an absent scheme is a problem, a repeated x is not
    /// checkable.
    fn series<'t>(&mut self, f: Figure, t: &'t [TidyRow], scheme: &str) -> Result<Vec<&'t TidyRow>, String> {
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
fn rmse_of(f: Figure, r: &TidyRow) -> Result<Estimate, String> {
    let at = fmt_x(f, r.x);
    let v = r.rmse.ok_or_else(|| format!("empty rmse_m of \"{}\" at {at}", r.scheme))?;
    let se = r.se.ok_or_else(|| format!("no confidence interval for \"{}\" at {at}", r.scheme))?;
    Ok(Estimate::with_se(v, se))
}

fn bound_of(f: Figure, r: &TidyRow, which: Bound) -> Result<Estimate, String> {
    let (v, col) = match which {
        Bound::KnownPilot => (r.peb_known, "peb_known_pilot_m"),
        Bound::Conditional => (r.peb_cond, "peb_conditional_m"),
        Bound::PaperStyle => (r.peb_paper, "peb_paper_style_m"),
    };
    v.map(Estimate::exact).ok_or_else(|| format!("empty {col} of \"{}\" at {}", r.scheme, fmt_x(f, r.x)))
}

#[derive(Clone, Copy)]
enum Bound {
    KnownPilot,
    Conditional,
    PaperStyle,
}

fn pm(e: &Result<Estimate, String>, unit: &str) -> String {
    match e {
        Ok(Estimate { value, noise: Noise::StdErr(s) }) => format!("{}{unit}", fmt_pm(*value, *s)),
        Ok(e) => format!("{}{unit}", fmt_sig(e.value, 3)),
        Err(_) => "n/a".into(),
    }
}

fn ratio_of(a: &Result<Estimate, String>, b: &Result<Estimate, String>) -> Result<Estimate, String> {
    match (a, b) {
        (Ok(a), Ok(b)) => Ok(Estimate::ratio(*a, *b)),
        (Err(e), _) | (_, Err(e)) => Err(e.clone()),
    }
}

fn check(
    quantity: String,
    unit: &'static str,
    threshold: Threshold,
    estimate: Result<Estimate, String>,
) -> Check {
    Check { quantity, unit, threshold, estimate }
}

// ---------------------------------------------------------------------------------------------
// The claims.

const C1_WORDS: &str = "the CRB for localization estimation is significantly reduced only when the user's true position is near the focal point of Q";
const C2_WORDS: &str =
    "Algorithm 1 achieves a more accurate initial position estimate compared to Algorithm 2";
const C3_WORDS: &str = "the RMSE of the proposed alternate scheme gradually converges from the level of the random scheme towards close to that of the optimal scheme";
const C4_WORDS: &str = "Once the initial error is small enough, e.g., 0.5 m, it can achieve the almost same performance as the optimal scheme";
const C5_WORDS: &str = "the localization accuracy has been improved from decimeter level to centimeter level";
const C6_WORDS: &str =
    "the random scheme exhibits the highest RMSE compared to the other schemes in low SNR scenarios";
const C7_WORDS: &str = "the PSs-only scheme would close to the optimal scheme in the narrowband case";
const C8_WORDS: &str = "in the wideband case, scenarios characterized by high SNRs, the proposed optimal localization scheme closely approaches the performance level of the CRB";
const C9_WORDS: &str = "in low SNR environments, the former demonstrates around 40% of the performance enhancement achieved by the latter";
const C10_WORDS: &str = "the single-carrier scheme ... exhibited the worst performance in high SNR scenarios";
const C11_WORDS: &str = "The comparison of these CRB values mirrors the trends observed in the RMSE performance of their corresponding schemes";
const C12_WORDS: &str = "The proposed optimal scheme demonstrates improved performance with increasing N_t ... the performance of the random scheme and the phase-only scheme remains unaffected";
const C13_WORDS: &str = "the performance of all schemes improves as the number of sub-carriers increases";

/// The schemes of the RMSE-vs-SNR figure that C6 compares.
const SNR_SCHEMES: [&str; 6] =
    ["Optimal", "Random", "Phase-only", "Single-carrier", "Optimal 2", "Phase-only 2"];
/// The wideband schemes and the single carrier (C10, C11).
const WIDE_SCHEMES: [&str; 4] = ["Optimal", "Random", "Phase-only", "Single-carrier"];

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
    let mut out = Vec::new();
    out.push(claim_c1(&mut cx));
    out.push(claim_c2(&mut cx));
    out.extend(claims_convergence(&mut cx));
    let snr = cx.load(Figure::RmseVsSnr, read_tidy);
    out.extend(claims_rmse_vs_snr(&mut cx, &snr));
    out.push(claim_c11(&mut cx, &snr));
    out.push(claim_c12(&mut cx));
    out.push(claim_c13(&mut cx));
    Ok(ClaimsReport { claims: out, problems: cx.problems })
}

/// A claim whose every check failed for one reason.
fn unchecked(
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

fn claim_c1(cx: &mut Ctx) -> ClaimResult {
    let f = Figure::Heatmap;
    let threshold = "KnownPilot PEB map (the paper's CRB, expected, L = 256) at the points 6–10 m from the array: the smallest PEB there ≤ 1.5 m from the focal point, and the median there / the smallest ≥ 3 (bounds: no Monte Carlo noise)".to_string();
    let read = |p: &Path| -> Result<Vec<(f64, f64, Option<f64>)>, ClaimsError> {
        let csv = read_csv(p, &["x_m", "y_m", "peb_known_pilot_m"])?;
        csv.records
            .iter()
            .map(|(l, r)| {
                Ok((
                    csv.required(*l, r, "x_m")?,
                    csv.required(*l, r, "y_m")?,
                    csv.number(*l, r, "peb_known_pilot_m")?,
                ))
            })
            .collect()
    };
    let t = match cx.load(f, read) {
        Loaded::Ok(t) => t,
        Loaded::Failed(why) => return unchecked("C1", f, C1_WORDS, threshold, why),
    };
    // Within the annulus 6–10 m around the focal range (closer points are better localised by
    // wavefront curvature alone, whatever Q does). Singular cells (empty) are left out.
    let pts: Vec<(f64, f64, f64)> = t
        .iter()
        .filter_map(|&(x, y, p)| Some((x, y, p?)))
        .filter(|p| (6.0..=10.0).contains(&p.0.hypot(p.1)))
        .collect();
    let focus = super::experiments::HEATMAP_FOCUS.to_cartesian();
    let (dist, spread, data) = if pts.is_empty() {
        let why = "no cell 6–10 m from the array has a KnownPilot PEB".to_string();
        (Err(why.clone()), Err(why), String::new())
    } else {
        let best = pts.iter().copied().fold((0.0, 0.0, f64::INFINITY), |a, b| if b.2 < a.2 { b } else { a });
        let mut sorted: Vec<f64> = pts.iter().map(|p| p.2).collect();
        sorted.sort_by(f64::total_cmp);
        let median = sorted[sorted.len() / 2];
        let d = (best.0 - focus.x_m).hypot(best.1 - focus.y_m);
        (
            Ok(Estimate::exact(d)),
            Ok(Estimate::exact(median / best.2)),
            format!(
                "smallest PEB {} m at ({}, {}) m; median {} m over {} cells; focal point ({}, {}) m",
                fmt_sig(best.2, 3),
                fmt_sig(best.0, 3),
                fmt_sig(best.1, 3),
                fmt_sig(median, 3),
                pts.len(),
                fmt_sig(focus.x_m, 3),
                fmt_sig(focus.y_m, 3)
            ),
        )
    };
    ClaimResult {
        id: "C1",
        figure: f,
        words: C1_WORDS,
        threshold,
        checks: vec![
            check(
                "distance of the smallest PEB from the focal point".into(),
                " m",
                Threshold::AtMost(1.5),
                dist,
            ),
            check("median PEB / smallest PEB".into(), "", Threshold::AtLeast(3.0), spread),
        ],
        data,
    }
}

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
    let mut err0 = |s: &str| -> Result<Estimate, String> {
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
    let (a1, a2) = (err0("Algorithm 1 (Optimal)"), err0("Algorithm 2"));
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

fn claims_convergence(cx: &mut Ctx) -> Vec<ClaimResult> {
    let f = Figure::Convergence;
    let t3 = "RMSE (docs/model.md §9) at −5 dB: Alternating at iteration 0 / Random in [0.5, 2], and Alternating at the last iteration / Optimal ≤ 1.5".to_string();
    let t4 = "RMSE at −5 dB: Alternating (sigma = 0.5 m) at the last iteration / Optimal ≤ 1.2".to_string();
    let t5 = "RMSE of Alternating at −5 dB: iteration 0 ≥ 0.1 m and the last iteration < 0.1 m".to_string();
    let t = match cx.load(f, read_tidy) {
        Loaded::Ok(t) => t,
        Loaded::Failed(why) => {
            return vec![
                unchecked("C3", f, C3_WORDS, t3, why.clone()),
                unchecked("C4", f, C4_WORDS, t4, why.clone()),
                unchecked("C5", f, C5_WORDS, t5, why),
            ];
        }
    };
    let alt = cx.series(f, &t, "Alternating");
    let rnd = cx.series(f, &t, "Random");
    let opt = cx.series(f, &t, "Optimal");
    let s05 = cx.series(f, &t, "Alternating (sigma = 0.5 m)");
    // Random and Optimal do not iterate: their value at iteration 0 is the reference.
    let first = |s: &Result<Vec<&TidyRow>, String>| -> Result<Estimate, String> {
        let s = s.as_ref().map_err(Clone::clone)?;
        rmse_of(f, s[0])
    };
    let last = |s: &Result<Vec<&TidyRow>, String>| -> Result<Estimate, String> {
        let s = s.as_ref().map_err(Clone::clone)?;
        if s.len() < 2 {
            return Err(format!("\"{}\" has fewer than 2 iterations", s[0].scheme));
        }
        rmse_of(f, s[s.len() - 1])
    };
    let last_x =
        alt.as_ref().ok().map(|s| fmt_x(f, s[s.len() - 1].x)).unwrap_or_else(|| "the last iteration".into());
    let (a0, an, r, o, s) = (first(&alt), last(&alt), first(&rnd), first(&opt), last(&s05));
    let data = format!(
        "RMSE: Alternating {} (iteration 0) -> {} ({last_x}); Random {}; Optimal {}; Alternating (sigma = 0.5 m) {} ({last_x})",
        pm(&a0, " m"),
        pm(&an, " m"),
        pm(&r, " m"),
        pm(&o, " m"),
        pm(&s, " m")
    );
    vec![
        ClaimResult {
            id: "C3",
            figure: f,
            words: C3_WORDS,
            threshold: t3,
            checks: vec![
                check(
                    "Alternating (iteration 0) / Random".into(),
                    "",
                    Threshold::Within(0.5, 2.0),
                    ratio_of(&a0, &r),
                ),
                check(
                    format!("Alternating ({last_x}) / Optimal"),
                    "",
                    Threshold::AtMost(1.5),
                    ratio_of(&an, &o),
                ),
            ],
            data: data.clone(),
        },
        ClaimResult {
            id: "C4",
            figure: f,
            words: C4_WORDS,
            threshold: t4,
            checks: vec![check(
                format!("Alternating (sigma = 0.5 m, {last_x}) / Optimal"),
                "",
                Threshold::AtMost(1.2),
                ratio_of(&s, &o),
            )],
            data: data.clone(),
        },
        ClaimResult {
            id: "C5",
            figure: f,
            words: C5_WORDS,
            threshold: t5,
            checks: vec![
                check("RMSE(Alternating, iteration 0)".into(), " m", Threshold::AtLeast(0.1), a0),
                check(format!("RMSE(Alternating, {last_x})"), " m", Threshold::Below(0.1), an),
            ],
            data,
        },
    ]
}

/// The row of each scheme at the lowest (`lowest = true`) or highest x; the schemes must agree
/// on that x.
fn rows_at<'t>(
    cx: &mut Ctx,
    f: Figure,
    t: &'t [TidyRow],
    schemes: &[&str],
    lowest: bool,
) -> Result<Vec<&'t TidyRow>, String> {
    let mut out = Vec::new();
    for s in schemes {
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
fn worst_checks(f: Figure, rows: &[&TidyRow], target: &str) -> (Vec<Check>, String) {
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

fn claims_rmse_vs_snr(cx: &mut Ctx, snr: &Loaded<Vec<TidyRow>>) -> Vec<ClaimResult> {
    let f = Figure::RmseVsSnr;
    let t6 = "RMSE at the lowest SNR: Random / each of Optimal, Phase-only, Single-carrier, Optimal 2, Phase-only 2 > 1".to_string();
    let t7 = "RMSE(Phase-only 2) / RMSE(Optimal 2) (B = 300 MHz) in [0.8, 1.25] at every SNR (points paired by SNR)".to_string();
    let t8a = "read against the Conditional PEB of the Optimal setting (the estimator-matched bound): RMSE / PEB ≤ 1.2 at the highest SNR".to_string();
    let t8b = "read against the KnownPilot PEB (the paper's CRB, expected, L = 256) of the Optimal setting: RMSE / PEB ≤ 1.2 at the highest SNR".to_string();
    let t8c = "read against the paper-style CRB (KnownPilot, L = 1: what the paper plots) of the Optimal setting: RMSE / CRB ≤ 1.2 at the highest SNR".to_string();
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
                ("C9", C9_WORDS, t9),
                ("C10", C10_WORDS, t10),
            ]
            .into_iter()
            .map(|(id, w, th)| unchecked(id, f, w, th, why.clone()))
            .collect();
        }
    };
    let mut out = Vec::new();

    let (checks, data) = match rows_at(cx, f, t, &SNR_SCHEMES, true) {
        Ok(rows) => worst_checks(f, &rows, "Random"),
        Err(why) => {
            (vec![check("Random / the others".into(), "", Threshold::Above(1.0), Err(why))], String::new())
        }
    };
    out.push(ClaimResult { id: "C6", figure: f, words: C6_WORDS, threshold: t6, checks, data });

    // C7: the two narrowband series paired by x (never by position).
    let (o2, p2) = (cx.series(f, t, "Optimal 2"), cx.series(f, t, "Phase-only 2"));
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
    let data = match (cx.series(f, t, "Phase-only 2"), cx.series(f, t, "Optimal 2")) {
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
    let hi = cx.series(f, t, "Optimal").map(|v| v[v.len() - 1]);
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

    // C9: the gain of the TTDs over phase shifters only at the lowest SNR.
    let (est, data) = match rows_at(cx, f, t, &["Optimal", "Phase-only"], true) {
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

    let (checks, data) = match rows_at(cx, f, t, &WIDE_SCHEMES, false) {
        Ok(rows) => worst_checks(f, &rows, "Single-carrier"),
        Err(why) => (
            vec![check("Single-carrier / the others".into(), "", Threshold::Above(1.0), Err(why))],
            String::new(),
        ),
    };
    out.push(ClaimResult { id: "C10", figure: f, words: C10_WORDS, threshold: t10, checks, data });
    out
}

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
    let rows = rows_at(cx, Figure::RmseVsSnr, t, &WIDE_SCHEMES, false);
    let bounds = rows_at(cx, f, c, &WIDE_SCHEMES, false);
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
        v.iter().map(|(i, _)| WIDE_SCHEMES[*i]).collect::<Vec<_>>().join(" < ")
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
                        format!("{} / {}", WIDE_SCHEMES[j], WIDE_SCHEMES[i]),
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
    let (o, p) = (two(cx.series(f, &t, "Optimal")), two(cx.series(f, &t, "Phase-only")));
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
                        Ok(Estimate::ratio(hi.1, lo.1)),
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
        data: format!("RMSE: {}; {}", series_text(&o, "Optimal"), series_text(&p, "Phase-only")),
    }
}

fn claim_c13(cx: &mut Ctx) -> ClaimResult {
    let f = Figure::RmseVsM;
    let threshold = "for each of Optimal (−5 dB), Optimal (−10 dB), Phase-only (−5 dB): RMSE at the largest M / at the smallest M (M = 1) < 1".to_string();
    let t = match cx.load(f, read_tidy) {
        Loaded::Ok(t) => t,
        Loaded::Failed(why) => return unchecked("C13", f, C13_WORDS, threshold, why),
    };
    let mut checks = Vec::new();
    let mut data = Vec::new();
    for s in ["Optimal (-5 dB)", "Optimal (-10 dB)", "Phase-only (-5 dB)"] {
        let c = match cx.series(f, &t, s) {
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
            let _ = write!(
                m,
                "![{n}]({n}.png)\n\nData: [{n}.csv]({n}.csv), run record: [{n}.json]({n}.json)\n\n"
            );
            let _ = writeln!(
                h,
                "<img src=\"{n}.png\" alt=\"{n}\" width=\"1000\">\n<p>Data: <a href=\"{n}.csv\">{n}.csv</a>, run record: <a href=\"{n}.json\">{n}.json</a></p>"
            );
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

/// Writes `dir/claims.txt` ([`claims_text`]), `dir/README.md` and `dir/index.html`
/// ([`report_pages`]).
///
/// # Errors
/// [`NflocError::Write`] if a file cannot be written.
pub fn write_report(dir: &Path, rep: &ClaimsReport) -> Result<(), NflocError> {
    let (m, h) = report_pages(dir, rep);
    crate::design::write_atomic(&dir.join("claims.txt"), &claims_text(rep))?;
    crate::design::write_atomic(&dir.join("README.md"), &m)?;
    crate::design::write_atomic(&dir.join("index.html"), &h)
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
}
