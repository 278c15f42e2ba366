//! `nfloc figure`, `nfloc merge`, `nfloc reproduce`: the paper's figures as data and pictures,
//! in runs that never lose finished work (MODEL.md §9; docs/figures.md).
//!
//! A figure is a fixed list of **units** (a scheme × an x value × a block of trials, or a column
//! of the heatmap). Each finished unit is appended as one JSON line to `DIR/NAME.parts.jsonl`
//! (written, flushed and synced before the next is reported), after a header line holding the
//! figure's full specification. `--resume` keeps every complete line of a matching file and runs
//! the rest; `--shard I/N` runs the units with `index mod N = I − 1`; `nfloc merge` unites shards.
//! The outputs are computed from the units sorted by index, so an interrupted, resumed, sharded
//! or multi-threaded run writes the same `NAME.csv` bytes as a plain one.

mod claims;
mod experiments;
mod plot;

pub use claims::{ClaimResult, check_claims, claims_text, write_report};

use std::collections::{BTreeMap, HashMap};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::Instant;

use hybrid_array::AnalogConfig;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use serde_json::{Value, json};

use crate::design::write_atomic;
use crate::{Config, NflocError};

/// The figures of the paper (MODEL §9).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, clap::ValueEnum, Serialize, Deserialize,
)]
#[serde(rename_all = "kebab-case")]
pub enum Figure {
    /// PEB map of one user over 20 m × 20 m with Q focused on a fixed point, −10 dB.
    Heatmap,
    /// Estimates per step: Algorithm 1 (Q at the true positions) and Algorithm 2, −10 dB.
    Track,
    /// RMSE per iteration of Algorithm 2 (random start, prior errors), Random and Optimal, −5 dB.
    Convergence,
    /// RMSE vs SNR of the paper's six schemes, with the bounds of each.
    RmseVsSnr,
    /// The bounds vs SNR of the paper's six schemes.
    CrbVsSnr,
    /// RMSE vs TTDs per chain at −5 dB.
    RmseVsNt,
    /// RMSE vs subcarriers at −5 and −10 dB.
    RmseVsM,
}

impl Figure {
    /// Every figure, in the order `reproduce` runs them.
    pub const ALL: [Figure; 7] = [
        Figure::CrbVsSnr,
        Figure::RmseVsSnr,
        Figure::Heatmap,
        Figure::Track,
        Figure::Convergence,
        Figure::RmseVsNt,
        Figure::RmseVsM,
    ];

    /// The file stem (`rmse-vs-snr`, …).
    pub fn name(self) -> &'static str {
        match self {
            Figure::Heatmap => "heatmap",
            Figure::Track => "track",
            Figure::Convergence => "convergence",
            Figure::RmseVsSnr => "rmse-vs-snr",
            Figure::CrbVsSnr => "crb-vs-snr",
            Figure::RmseVsNt => "rmse-vs-nt",
            Figure::RmseVsM => "rmse-vs-m",
        }
    }

    fn from_name(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|f| f.name() == s)
    }
}

/// How to run a figure.
#[derive(Debug, Clone, PartialEq)]
pub struct FigureOptions {
    /// Trials per point (default: 500, or 20 with `quick`).
    pub trials: Option<usize>,
    /// Fewer x values, trials and heatmap cells.
    pub quick: bool,
    /// Seed of every trial stream.
    pub seed: u64,
    /// Worker threads (default: all cores); results do not depend on it.
    pub threads: Option<usize>,
    /// `(I, N)`: run only units with `index mod N = I − 1`.
    pub shard: Option<(usize, usize)>,
    /// Continue from the finished units of a previous run in the same directory.
    pub resume: bool,
    /// Show a progress bar on a terminal.
    pub progress: bool,
}

impl Default for FigureOptions {
    fn default() -> Self {
        Self {
            trials: None,
            quick: false,
            seed: 1,
            threads: None,
            shard: None,
            resume: false,
            progress: true,
        }
    }
}

/// Parses `I/N` (1-based).
pub fn parse_shard(s: &str) -> Result<(usize, usize), NflocError> {
    let err = || NflocError::InvalidArgument {
        name: "--shard",
        message: format!("{s:?} is not I/N with 1 <= I <= N"),
    };
    let (i, n) = s.split_once('/').ok_or_else(err)?;
    let (i, n): (usize, usize) = (i.trim().parse().map_err(|_| err())?, n.trim().parse().map_err(|_| err())?);
    if i == 0 || n == 0 || i > n {
        return Err(err());
    }
    Ok((i, n))
}

/// One unit of work.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Unit {
    pub scheme: usize,
    /// The x index of a per-x unit (0 for units that cover every x).
    pub x: usize,
    pub trials: std::ops::Range<usize>,
}

/// One (x, scheme) result of a unit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(crate) struct Row {
    pub x: usize,
    pub scheme: usize,
    pub first_trial: usize,
    /// Squared position errors, per trial and user.
    pub sq_err: Vec<Vec<f64>>,
    pub peb_known_m: Option<f64>,
    pub peb_conditional_m: Option<f64>,
    pub peb_paper_style_m: Option<f64>,
    /// Per-trial `[KnownPilot, Conditional]` user-averaged PEBs where the setting changes with
    /// the trial (Algorithm 2); the table reports their mean over the trials (a singular trial
    /// makes the mean `+∞`, reported as empty).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub trial_pebs: Vec<[f64; 2]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub extra: Option<Value>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct UnitOut {
    unit: usize,
    rows: Vec<Row>,
}

/// Everything that determines a figure's numbers; a resumed run or a merged shard must match it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Spec {
    figure: Figure,
    quick: bool,
    trials: usize,
    seed: u64,
    config: Config,
    xs: Vec<f64>,
    schemes: Vec<String>,
    units: usize,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
struct Header {
    spec: Spec,
}

/// Designs computed once per (x, scheme) within a run (they are deterministic).
#[derive(Default)]
pub(crate) struct DesignCache(Mutex<HashMap<(usize, usize), Arc<AnalogConfig>>>);

impl DesignCache {
    pub(crate) fn get(
        &self,
        x: usize,
        scheme: usize,
        make: impl FnOnce() -> Result<AnalogConfig, NflocError>,
    ) -> Result<Arc<AnalogConfig>, NflocError> {
        // A poisoned lock only means another unit panicked; the cached designs stay valid.
        if let Some(a) = self.0.lock().unwrap_or_else(std::sync::PoisonError::into_inner).get(&(x, scheme)) {
            return Ok(a.clone());
        }
        let a = Arc::new(make()?);
        self.0.lock().unwrap_or_else(std::sync::PoisonError::into_inner).insert((x, scheme), a.clone());
        Ok(a)
    }
}

fn output_err(e: impl std::fmt::Display) -> NflocError {
    NflocError::Output(e.to_string())
}

/// One JSON line (with its newline).
fn json_line<T: Serialize>(v: &T) -> Result<String, NflocError> {
    Ok(serde_json::to_string(v).map_err(output_err)? + "\n")
}

fn parts_path(dir: &Path, fig: Figure) -> PathBuf {
    dir.join(format!("{}.parts.jsonl", fig.name()))
}

fn io_err(path: &Path) -> impl Fn(std::io::Error) -> NflocError + '_ {
    move |source| NflocError::Write { path: path.display().to_string(), source }
}

/// Reads a parts file: its spec and every complete unit line (a torn last line is dropped).
fn read_parts(path: &Path) -> Result<(Spec, BTreeMap<usize, UnitOut>), NflocError> {
    let bad = |message: String| NflocError::PartsFile { path: path.display().to_string(), message };
    let text = std::fs::read_to_string(path)
        .map_err(|source| NflocError::Read { path: path.display().to_string(), source })?;
    let mut lines = text.split_inclusive('\n');
    let header: Header = lines
        .next()
        .filter(|l| l.ends_with('\n'))
        .and_then(|l| serde_json::from_str(l).ok())
        .ok_or_else(|| bad("no valid header line".into()))?;
    let mut done = BTreeMap::new();
    for l in lines {
        if !l.ends_with('\n') {
            break; // torn by an interruption
        }
        match serde_json::from_str::<UnitOut>(l) {
            Ok(u) if u.unit < header.spec.units => {
                done.insert(u.unit, u);
            }
            _ => break,
        }
    }
    Ok((header.spec, done))
}

fn write_parts(path: &Path, spec: &Spec, done: &BTreeMap<usize, UnitOut>) -> Result<(), NflocError> {
    let mut text = json_line(&Header { spec: spec.clone() })?;
    for u in done.values() {
        text += &json_line(u)?;
    }
    write_atomic(path, &text)
}

/// What a figure run did.
#[derive(Debug, Clone)]
pub struct FigureReport {
    /// The figure.
    pub figure: Figure,
    /// Units run now.
    pub ran: usize,
    /// Units found finished (with `--resume`).
    pub reused: usize,
    /// Whether the outputs were written (not for a shard).
    pub complete: bool,
    /// The output files written.
    pub files: Vec<PathBuf>,
    /// Wall time, seconds.
    pub seconds: f64,
}

fn spec_for(fig: Figure, config: &Config, opts: &FigureOptions) -> (Spec, experiments::Plan, Vec<Unit>) {
    let plan = experiments::plan(fig, opts.quick, opts.trials);
    let units = experiments::units(fig, &plan);
    let spec = Spec {
        figure: fig,
        quick: opts.quick,
        trials: plan.trials,
        seed: opts.seed,
        config: config.clone(),
        xs: plan.xs.clone(),
        schemes: plan.schemes.iter().map(|s| s.name.clone()).collect(),
        units: units.len(),
    };
    (spec, plan, units)
}

/// Runs (or resumes, or shards) one figure into `dir`.
pub fn run_figure(
    fig: Figure,
    config: &Config,
    opts: &FigureOptions,
    dir: &Path,
) -> Result<FigureReport, NflocError> {
    let t0 = Instant::now();
    if opts.trials == Some(0) {
        return Err(NflocError::InvalidArgument { name: "--trials", message: "must be at least 1".into() });
    }
    // The limits first: the list of units alone grows with the trials.
    let plan = experiments::plan(fig, opts.quick, opts.trials);
    // The largest M of any scheme or x value (`rmse-vs-m` sets M to x).
    let x_m = if fig == Figure::RmseVsM { plan.xs.iter().copied().fold(0.0, f64::max) as usize } else { 0 };
    let work = crate::limits::Workload::Figure {
        points: plan.xs.len() * plan.schemes.len(),
        trials: plan.trials,
        max_subcarriers: plan.schemes.iter().filter_map(|s| s.subcarriers).fold(x_m, usize::max),
        threads: opts.threads,
    };
    config.check_limits(&work, &crate::limits::Limits::from_env()?)?;
    let (spec, plan, units) = spec_for(fig, config, opts);
    config.setup()?;
    std::fs::create_dir_all(dir).map_err(io_err(dir))?;
    let path = parts_path(dir, fig);
    let mut done = BTreeMap::new();
    if opts.resume && path.exists() {
        let (old, d) = read_parts(&path)?;
        if old != spec {
            return Err(NflocError::InvalidArgument {
                name: "--resume",
                message: format!(
                    "{} was written for a different configuration, trial count, seed or mode; remove it or drop --resume",
                    path.display()
                ),
            });
        }
        done = d;
    }
    // Rewrite the file with exactly the complete lines (drops a torn tail), then append.
    write_parts(&path, &spec, &done)?;
    let reused = done.len();
    let pending: Vec<usize> = (0..units.len())
        .filter(|u| !done.contains_key(u))
        .filter(|u| opts.shard.is_none_or(|(i, n)| u % n == i - 1))
        .collect();
    let file = Mutex::new(std::fs::OpenOptions::new().append(true).open(&path).map_err(io_err(&path))?);
    let bar = progress_bar(opts.progress, pending.len() as u64, fig.name());
    let cache = DesignCache::default();
    let work = || -> Result<Vec<UnitOut>, NflocError> {
        pending
            .par_iter()
            .map(|&u| {
                let rows = experiments::run_unit(fig, config, &plan, &units[u], opts.seed, &cache)?;
                let out = UnitOut { unit: u, rows };
                let line = json_line(&out)?;
                {
                    let mut f = file.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
                    f.write_all(line.as_bytes()).map_err(io_err(&path))?;
                    f.flush().map_err(io_err(&path))?;
                    f.sync_data().map_err(io_err(&path))?;
                }
                bar.inc(1);
                Ok(out)
            })
            .collect()
    };
    let new = match opts.threads {
        Some(n) => rayon::ThreadPoolBuilder::new()
            .num_threads(n.max(1))
            .build()
            .map_err(|source| NflocError::ThreadPool { threads: n.max(1), source })?
            .install(work)?,
        None => work()?,
    };
    bar.finish_and_clear();
    let ran = new.len();
    for u in new {
        done.insert(u.unit, u);
    }
    let complete = done.len() == units.len();
    let files = if complete {
        write_outputs(&spec, &plan, &done, dir, t0.elapsed().as_secs_f64())?
    } else {
        Vec::new()
    };
    Ok(FigureReport { figure: fig, ran, reused, complete, files, seconds: t0.elapsed().as_secs_f64() })
}

fn progress_bar(show: bool, len: u64, name: &str) -> indicatif::ProgressBar {
    if !show {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::new(len);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{prefix:>12} [{bar:30}] {pos}/{len} units, {elapsed} (eta {eta})",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    bar.set_prefix(name.to_string());
    bar
}

/// Combines shard directories into `out`: the same files an unsharded run writes.
pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<Vec<FigureReport>, NflocError> {
    let t0 = Instant::now();
    let mut by_fig: BTreeMap<Figure, (Spec, BTreeMap<usize, UnitOut>)> = BTreeMap::new();
    for d in dirs {
        let entries = std::fs::read_dir(d).map_err(|e| NflocError::InvalidArgument {
            name: "DIRS",
            message: format!("{}: {e}", d.display()),
        })?;
        let mut names: Vec<PathBuf> = entries.filter_map(|e| e.ok().map(|e| e.path())).collect();
        names.sort();
        for p in names {
            let Some(stem) =
                p.file_name().and_then(|n| n.to_str()).and_then(|n| n.strip_suffix(".parts.jsonl"))
            else {
                continue;
            };
            let Some(fig) = Figure::from_name(stem) else { continue };
            let (spec, units) = read_parts(&p)?;
            let entry = by_fig.entry(fig).or_insert_with(|| (spec.clone(), BTreeMap::new()));
            if entry.0 != spec {
                return Err(NflocError::PartsFile {
                    path: p.display().to_string(),
                    message: "it has a different specification from the other shards".into(),
                });
            }
            entry.1.extend(units);
        }
    }
    if by_fig.is_empty() {
        return Err(NflocError::InvalidArgument {
            name: "DIRS",
            message: "no *.parts.jsonl in the directories".into(),
        });
    }
    std::fs::create_dir_all(out).map_err(io_err(out))?;
    let mut reports = Vec::new();
    for (fig, (spec, done)) in by_fig {
        let missing: Vec<usize> = (0..spec.units).filter(|u| !done.contains_key(u)).collect();
        if !missing.is_empty() {
            return Err(NflocError::MissingUnits {
                figure: fig.name(),
                missing: missing.len(),
                units: spec.units,
                first: missing[0],
            });
        }
        let plan = experiments::plan(fig, spec.quick, Some(spec.trials).filter(|&t| t > 0));
        write_parts(&parts_path(out, fig), &spec, &done)?;
        let files = write_outputs(&spec, &plan, &done, out, t0.elapsed().as_secs_f64())?;
        reports.push(FigureReport {
            figure: fig,
            ran: 0,
            reused: done.len(),
            complete: true,
            files,
            seconds: t0.elapsed().as_secs_f64(),
        });
    }
    Ok(reports)
}

/// One row of a figure's table.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct TableRow {
    pub x: f64,
    pub scheme: String,
    pub trials: usize,
    pub rmse: Option<f64>,
    pub ci: Option<(f64, f64)>,
    pub peb_known: Option<f64>,
    pub peb_cond: Option<f64>,
    pub peb_paper: Option<f64>,
}

/// RMSE `(1/K) Σ_k sqrt(mean e_k²)` and its 95 % interval by the delta method with the sample
/// covariance of the users' squared errors (docs/figures.md).
fn rmse_ci(sq: &[Vec<f64>]) -> (Option<f64>, Option<(f64, f64)>) {
    let n = sq.len();
    if n == 0 {
        return (None, None);
    }
    let k = sq[0].len();
    let mean: Vec<f64> = (0..k).map(|u| sq.iter().map(|t| t[u]).sum::<f64>() / n as f64).collect();
    let rmse = mean.iter().map(|m| m.sqrt()).sum::<f64>() / k as f64;
    if n < 2 {
        return (Some(rmse), None);
    }
    let g: Vec<f64> =
        mean.iter().map(|m| if *m > 0.0 { 1.0 / (2.0 * k as f64 * m.sqrt()) } else { 0.0 }).collect();
    let mut var = 0.0;
    for a in 0..k {
        for b in 0..k {
            let cov = sq.iter().map(|t| (t[a] - mean[a]) * (t[b] - mean[b])).sum::<f64>() / (n - 1) as f64;
            var += g[a] * g[b] * cov;
        }
    }
    let half = 1.96 * (var / n as f64).sqrt();
    (Some(rmse), Some(((rmse - half).max(0.0), rmse + half)))
}

fn table(spec: &Spec, done: &BTreeMap<usize, UnitOut>) -> Vec<TableRow> {
    // Rows of every unit, in unit order, grouped by (x, scheme).
    let mut groups: BTreeMap<(usize, usize), Vec<&Row>> = BTreeMap::new();
    for u in done.values() {
        for r in &u.rows {
            groups.entry((r.x, r.scheme)).or_default().push(r);
        }
    }
    let mut out = Vec::new();
    for ((x, s), mut rows) in groups {
        rows.sort_by_key(|r| r.first_trial);
        let sq: Vec<Vec<f64>> = rows.iter().flat_map(|r| r.sq_err.iter().cloned()).collect();
        let (rmse, ci) = rmse_ci(&sq);
        let first = rows[0];
        let tp: Vec<[f64; 2]> = rows.iter().flat_map(|r| r.trial_pebs.iter().copied()).collect();
        let mean = |j: usize| {
            let m = tp.iter().map(|p| p[j]).sum::<f64>() / tp.len() as f64;
            Some(m).filter(|v| v.is_finite())
        };
        let (peb_known, peb_cond) =
            if tp.is_empty() { (first.peb_known_m, first.peb_conditional_m) } else { (mean(0), mean(1)) };
        out.push(TableRow {
            x: spec.xs.get(x).copied().unwrap_or(x as f64),
            scheme: spec.schemes[s].clone(),
            trials: sq.len(),
            rmse,
            ci,
            peb_known,
            peb_cond,
            peb_paper: first.peb_paper_style_m,
        });
    }
    // Tidy order: scheme-major in the spec's order, then x.
    out.sort_by(|a, b| {
        let ia = spec.schemes.iter().position(|s| *s == a.scheme);
        let ib = spec.schemes.iter().position(|s| *s == b.scheme);
        ia.cmp(&ib).then(a.x.total_cmp(&b.x))
    });
    out
}

fn opt(v: Option<f64>) -> String {
    v.map_or(String::new(), |x| format!("{x:e}"))
}

fn write_outputs(
    spec: &Spec,
    plan: &experiments::Plan,
    done: &BTreeMap<usize, UnitOut>,
    dir: &Path,
    seconds: f64,
) -> Result<Vec<PathBuf>, NflocError> {
    let fig = spec.figure;
    let name = fig.name();
    let csv_path = dir.join(format!("{name}.csv"));
    let mut w = csv::Writer::from_writer(Vec::new());
    let mut summary = Value::Null;
    match fig {
        Figure::Heatmap => {
            let side = spec.xs.len();
            let cell = 20.0 / side as f64;
            w.write_record(["x_m", "y_m", "scheme", "peb_known_pilot_m", "peb_conditional_m"])
                .map_err(output_err)?;
            let mut pts = Vec::new();
            for u in done.values() {
                for r in &u.rows {
                    pts.push((r.x, r.peb_known_m, r.peb_conditional_m));
                }
            }
            pts.sort_by_key(|p| p.0);
            for &(i, k, c) in &pts {
                let (xi, yi) = (i / side, i % side);
                w.write_record([
                    format!("{}", (xi as f64 + 0.5) * cell),
                    format!("{}", -10.0 + (yi as f64 + 0.5) * cell),
                    spec.schemes[0].clone(),
                    opt(k),
                    opt(c),
                ])
                .map_err(output_err)?;
            }
            let best = pts
                .iter()
                .filter_map(|p| p.1.map(|v| (v, p.0)))
                .fold((f64::INFINITY, 0), |a, b| if b.0 < a.0 { b } else { a });
            summary = json!({"min_peb_known_pilot_m": best.0, "at_x_m": (best.1 / side) as f64 * cell + 0.5 * cell, "at_y_m": -10.0 + ((best.1 % side) as f64 + 0.5) * cell});
            plot::heatmap(&dir.join(name), &pts, side, cell)?;
        }
        Figure::Track => {
            w.write_record(["step", "scheme", "user", "x_m", "y_m", "error_m"]).map_err(output_err)?;
            let mut rows: Vec<&Row> = done.values().flat_map(|u| u.rows.iter()).collect();
            rows.sort_by_key(|r| (r.scheme, r.x));
            for r in &rows {
                let est: Vec<[f64; 2]> =
                    r.extra.as_ref().and_then(|v| serde_json::from_value(v.clone()).ok()).unwrap_or_default();
                for (k, e) in est.iter().enumerate() {
                    w.write_record([
                        r.x.to_string(),
                        spec.schemes[r.scheme].clone(),
                        k.to_string(),
                        format!("{:e}", e[0]),
                        format!("{:e}", e[1]),
                        format!("{:e}", r.sq_err[0][k].sqrt()),
                    ])
                    .map_err(output_err)?;
                }
            }
            let setup = spec.config.setup()?;
            let truth: Vec<[f64; 2]> = setup
                .scenario
                .users()
                .iter()
                .map(|u| {
                    let c = u.to_cartesian();
                    [c.x_m, c.y_m]
                })
                .collect();
            plot::track(&dir.join(name), &rows, &spec.schemes, &truth)?;
        }
        _ => {
            let t = table(spec, done);
            w.write_record([
                "x",
                "scheme",
                "trials",
                "rmse_m",
                "rmse_ci95_lo_m",
                "rmse_ci95_hi_m",
                "peb_known_pilot_m",
                "peb_conditional_m",
                "peb_paper_style_m",
            ])
            .map_err(output_err)?;
            for r in &t {
                w.write_record([
                    format!("{}", r.x),
                    r.scheme.clone(),
                    r.trials.to_string(),
                    opt(r.rmse),
                    opt(r.ci.map(|c| c.0)),
                    opt(r.ci.map(|c| c.1)),
                    opt(r.peb_known),
                    opt(r.peb_cond),
                    opt(r.peb_paper),
                ])
                .map_err(output_err)?;
            }
            summary = json!(t.iter().map(|r| json!({"x": r.x, "scheme": r.scheme, "rmse_m": r.rmse, "peb_known_pilot_m": r.peb_known, "peb_conditional_m": r.peb_cond, "peb_paper_style_m": r.peb_paper})).collect::<Vec<_>>());
            plot::lines(&dir.join(name), fig, plan, &t)?;
        }
    }
    let csv_bytes = w.into_inner().map_err(|e| output_err(e.to_string()))?;
    write_atomic(&csv_path, std::str::from_utf8(&csv_bytes).map_err(output_err)?)?;
    let meta = json!({
        "figure": name,
        "spec": spec,
        "nfloc_version": env!("CARGO_PKG_VERSION"),
        "git_revision": git_revision(),
        "seconds": seconds,
        "summary": summary,
    });
    let json_path = dir.join(format!("{name}.json"));
    write_atomic(&json_path, &(serde_json::to_string_pretty(&meta).map_err(output_err)? + "\n"))?;
    Ok(vec![csv_path, json_path, dir.join(format!("{name}.png")), dir.join(format!("{name}.svg"))])
}

fn git_revision() -> String {
    std::process::Command::new("git")
        .args(["rev-parse", "HEAD"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .and_then(|o| String::from_utf8(o.stdout).ok())
        .map_or_else(|| "unknown".into(), |s| s.trim().to_string())
}

/// Reads a figure's table back from its CSV (for `reproduce` and the claims).
pub fn read_table(path: &Path) -> Result<Vec<BTreeMap<String, String>>, NflocError> {
    let bad = |e: csv::Error| NflocError::Table { path: path.display().to_string(), message: e.to_string() };
    let mut r = csv::Reader::from_path(path).map_err(bad)?;
    let headers = r.headers().map_err(bad)?.clone();
    r.records()
        .map(|rec| {
            let rec = rec.map_err(bad)?;
            Ok(headers.iter().zip(rec.iter()).map(|(h, v)| (h.to_string(), v.to_string())).collect())
        })
        .collect()
}

/// Runs every figure into `dir` (calling `on_done` after each), then checks the claims and writes
/// `dir/index.html` and `dir/README.md` (not for a shard).
pub fn reproduce(
    config: &Config,
    opts: &FigureOptions,
    dir: &Path,
    mut on_done: impl FnMut(&FigureReport),
) -> Result<Vec<FigureReport>, NflocError> {
    let mut reps = Vec::new();
    for f in Figure::ALL {
        let r = run_figure(f, config, opts, dir)?;
        on_done(&r);
        reps.push(r);
    }
    if reps.iter().all(|r| r.complete) {
        let claims = check_claims(dir)?;
        write_report(dir, &claims)?;
        write_atomic(&dir.join("claims.txt"), &claims_text(&claims))?;
    }
    Ok(reps)
}
