//! `nfloc figure`, `nfloc merge`, `nfloc reproduce`: the paper's figures as data and pictures,
//! in runs that never lose finished work (docs/model.md §9; docs/figures.md).
//!
//! A figure is a fixed list of **units** (a scheme × an x value × a block of trials, or a column
//! of the heatmap). Each finished unit is appended as one JSON line to `DIR/NAME.parts.jsonl`
//! (written, flushed and synced before the next is reported), after a header line holding the
//! figure's full specification. `--resume` keeps every complete line of a matching file and runs
//! the rest; `--shard I/N` runs the units with `index mod N = I − 1`; `nfloc merge` unites shards.
//! The outputs are computed from the units sorted by index, so an interrupted, resumed, sharded
//! or multi-threaded run writes the same `NAME.csv` bytes as a plain one.
//!
//! A torn last line (an interrupted write) is dropped silently; a damaged complete line is
//! reported with its line number and `--resume` refuses unless `--repair` is given, which drops
//! the damaged lines and runs their units again (docs/figures.md).

use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use nfloc::design::write_atomic;
use nfloc::{Config, NflocError};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use serde_json::json;

use crate::claims::{CI95_Z, check_claims, write_report};
use crate::experiment::{DesignCache, Finished, Plan, Row, Table, Unit, UnitContext};
use crate::{ExperimentError, Figure};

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
    /// With `resume`: drop the damaged lines of the parts file and run their units again
    /// (without it a damaged line is an error). Ignored without `resume`.
    pub repair: bool,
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
            repair: false,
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

/// One finished unit, as one line of the parts file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct UnitOut {
    /// The unit's index.
    pub unit: usize,
    /// Its rows.
    pub rows: Vec<Row>,
}

/// Everything that determines a figure's numbers; a resumed run or a merged shard must match it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Spec {
    /// The figure.
    pub figure: Figure,
    /// `--quick`.
    pub quick: bool,
    /// Trials per point (0: bounds only).
    pub trials: usize,
    /// The seed of every trial stream.
    pub seed: u64,
    /// The base configuration.
    pub config: Config,
    /// The x values.
    pub xs: Vec<f64>,
    /// The scheme names, in table order.
    pub schemes: Vec<String>,
    /// The number of units.
    pub units: usize,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
struct Header {
    spec: Spec,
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

/// The columns of a figure's tidy table (`NAME.csv`, docs/figures.md), written by the figures
/// and read by the claims. The pilot bounds (docs/model.md §11) came last, after the columns of
/// the paper's bounds, so that every earlier column kept its place (docs/decisions.md 60).
pub const TIDY_COLUMNS: [&str; 11] = [
    "x",
    "scheme",
    "trials",
    "rmse_m",
    "rmse_ci95_lo_m",
    "rmse_ci95_hi_m",
    "peb_known_pilot_m",
    "peb_conditional_m",
    "peb_paper_style_m",
    "peb_pilot_gain_m",
    "peb_pilot_clock_m",
];

fn io_err(path: &Path) -> impl Fn(std::io::Error) -> NflocError + '_ {
    move |source| NflocError::Write { path: path.display().to_string(), source }
}

/// The environment variable of the test hook that simulates a kill: with
/// `NFLOC_TEST_ABORT_AFTER_UNITS=n` a figure run aborts the process (no cleanup, like
/// `kill -9`) right after its n-th unit has been written and synced (docs/figures.md). Test-only.
pub const TEST_ABORT_ENV: &str = "NFLOC_TEST_ABORT_AFTER_UNITS";

fn test_abort_after() -> Result<Option<usize>, NflocError> {
    let Some(v) = std::env::var_os(TEST_ABORT_ENV) else { return Ok(None) };
    match v.to_str().and_then(|s| s.trim().parse::<usize>().ok()).filter(|&n| n >= 1) {
        Some(n) => Ok(Some(n)),
        None => Err(NflocError::InvalidEnv {
            name: TEST_ABORT_ENV,
            value: v.to_string_lossy().into_owned(),
            constraint: "must be a unit count >= 1 (this variable is a test hook; unset it)",
        }),
    }
}

/// The size limits of a figure run (docs/decisions.md, "Size limits"), checked before its list
/// of units is built (that list alone grows with the trials): from the command line in
/// [`run_figure`], from a parts file's header in `read_parts`.
fn check_figure_limits(
    fig: Figure,
    config: &Config,
    plan: &Plan,
    threads: Option<usize>,
) -> Result<(), NflocError> {
    // The largest M of any scheme or x value (`rmse-vs-m` sets M to x).
    let x_m = fig.experiment().max_subcarriers_on_x(plan);
    let work = nfloc::limits::Workload::Figure {
        points: plan.xs.len() * plan.schemes.len(),
        trials: plan.trials,
        max_subcarriers: plan.schemes.iter().filter_map(|s| s.subcarriers).fold(x_m, usize::max),
        threads,
    };
    config.check_limits(&work, &nfloc::limits::Limits::from_env()?).map(|_| ())
}

/// A complete line of a parts file that cannot be used.
#[derive(Debug, Clone, PartialEq)]
struct Damaged {
    /// 1-based line number (the header is line 1).
    line: usize,
    /// What is wrong with it.
    why: String,
}

/// What a parts file holds.
#[derive(Debug)]
struct Parts {
    spec: Spec,
    /// The usable unit lines, by unit index.
    done: BTreeMap<usize, UnitOut>,
    /// The damaged complete lines, in file order (their units are not in `done`).
    damaged: Vec<Damaged>,
}

/// Why a unit record does not fit its specification, if it does not: the unit index, the rows'
/// scheme, first trial, x indices and trial counts, the users per trial, the numbers.
fn unit_problem(u: &UnitOut, spec: &Spec, units: &[Unit]) -> Option<String> {
    let Some(unit) = units.get(u.unit) else {
        return Some(format!("unit {} does not exist (the figure has {})", u.unit, units.len()));
    };
    let side = spec.xs.len();
    let x_count = spec.figure.experiment().row_x_count(side);
    let users = spec.config.users.len();
    if u.rows.is_empty() || u.rows.len() > side.max(1) {
        return Some(format!("unit {} has {} rows", u.unit, u.rows.len()));
    }
    for r in &u.rows {
        if r.scheme != unit.scheme || r.first_trial != unit.trials.start || r.x >= x_count {
            return Some(format!("unit {} has a row of another unit", u.unit));
        }
        if r.sq_err.len() != unit.trials.len() || r.sq_err.iter().any(|t| t.len() != users) {
            return Some(format!("unit {} has the wrong number of trials or users", u.unit));
        }
        let pebs = [
            r.peb_known_m,
            r.peb_conditional_m,
            r.peb_paper_style_m,
            r.peb_pilot_gain_m,
            r.peb_pilot_clock_m,
        ];
        let finite = r.sq_err.iter().flatten().all(|v| v.is_finite() && *v >= 0.0)
            && pebs.iter().flatten().all(|v| v.is_finite() && *v > 0.0);
        if !finite {
            return Some(format!("unit {} has a negative or non-finite number", u.unit));
        }
    }
    None
}

/// Reads a parts file: its spec, every usable unit line and the damaged ones. A torn last line
/// (no newline: an interrupted write) is dropped silently. A complete line is damaged if it is
/// not UTF-8, not a unit record, does not fit the specification ([`unit_problem`]), or holds a
/// unit that another line holds with different numbers (both lines are damaged then; an
/// identical repeat is harmless and kept once).
fn read_parts(path: &Path) -> Result<Parts, ExperimentError> {
    let bytes = std::fs::read(path)
        .map_err(|source| NflocError::Read { path: path.display().to_string(), source })?;
    let bad_header = || ExperimentError::PartsFile {
        path: path.display().to_string(),
        message: "line 1 is not the header of a parts file of this nfloc version; remove the file".into(),
    };
    let mut lines = bytes.split_inclusive(|&b| b == b'\n');
    let header: Header = lines
        .next()
        .filter(|l| l.ends_with(b"\n"))
        .and_then(|l| serde_json::from_slice(l).ok())
        .ok_or_else(bad_header)?;
    let spec = header.spec;
    let plan = spec.figure.experiment().plan(spec.quick, Some(spec.trials).filter(|&t| t > 0));
    // A header is input too: its trial count must pass the limits before its units are listed.
    check_figure_limits(spec.figure, &spec.config, &plan, None)?;
    let units = spec.figure.experiment().units(&plan);
    if units.len() != spec.units {
        return Err(bad_header());
    }
    let mut done: BTreeMap<usize, UnitOut> = BTreeMap::new();
    let mut first_line: BTreeMap<usize, usize> = BTreeMap::new();
    let mut conflicted: BTreeMap<usize, usize> = BTreeMap::new();
    let mut damaged = Vec::new();
    for (i, l) in lines.enumerate() {
        let line = i + 2;
        if !l.ends_with(b"\n") {
            break; // torn by an interruption: the last piece, dropped
        }
        let parsed = std::str::from_utf8(l)
            .map_err(|_| "not UTF-8 text".to_string())
            .and_then(|t| serde_json::from_str::<UnitOut>(t).map_err(|e| record_error(&e)))
            .and_then(|u| match unit_problem(&u, &spec, &units) {
                Some(p) => Err(p),
                None => Ok(u),
            });
        let u = match parsed {
            Ok(u) => u,
            Err(why) => {
                damaged.push(Damaged { line, why });
                continue;
            }
        };
        if let Some(&first) = conflicted.get(&u.unit) {
            damaged.push(Damaged { line, why: format!("unit {} is also on line {first}", u.unit) });
            continue;
        }
        match done.get(&u.unit) {
            None => {
                first_line.insert(u.unit, line);
                done.insert(u.unit, u);
            }
            Some(old) if *old == u => {} // an identical repeat
            Some(_) => {
                let first = first_line.get(&u.unit).copied().unwrap_or(line);
                damaged.push(Damaged {
                    line: first,
                    why: format!("unit {} is also on line {line} with different numbers", u.unit),
                });
                damaged.push(Damaged {
                    line,
                    why: format!("unit {} is also on line {first} with different numbers", u.unit),
                });
                conflicted.insert(u.unit, first);
                done.remove(&u.unit);
            }
        }
    }
    damaged.sort_by_key(|d| d.line);
    Ok(Parts { spec, done, damaged })
}

/// Why a line is not a unit record, with the column in the line (serde's "line 1" dropped).
fn record_error(e: &serde_json::Error) -> String {
    use serde_json::error::Category;
    let what = match e.classify() {
        Category::Eof => return "not a unit record (cut short)".into(),
        Category::Syntax => "invalid JSON".to_string(),
        Category::Data | Category::Io => {
            let m = e.to_string();
            m.split(" at line ").next().unwrap_or(&m).to_string()
        }
    };
    format!("not a unit record ({what} at column {})", e.column())
}

/// The message for damaged lines: the file, the first few line numbers and what is wrong.
fn damage_message(path: &Path, damaged: &[Damaged]) -> String {
    const SHOWN: usize = 5;
    let mut list: Vec<String> =
        damaged.iter().take(SHOWN).map(|d| format!("line {}: {}", d.line, d.why)).collect();
    if damaged.len() > SHOWN {
        list.push(format!("and {} more", damaged.len() - SHOWN));
    }
    format!(
        "{}: {} damaged line{} ({})",
        path.display(),
        damaged.len(),
        if damaged.len() == 1 { "" } else { "s" },
        list.join("; ")
    )
}

/// The fields in which two specifications differ, for the refusal messages: `a` described as
/// `a_is` ("in the file"), `b` as `b_is` ("now").
fn spec_difference(a: &Spec, b: &Spec, a_is: &str, b_is: &str) -> String {
    let mut d = Vec::new();
    let mut differs = |what: &str, x: String, y: String| d.push(format!("{what} ({x} {a_is}, {y} {b_is})"));
    if a.figure != b.figure {
        differs("figure", a.figure.name().into(), b.figure.name().into());
    }
    let mode = |q: bool| if q { "--quick".to_string() } else { "full".to_string() };
    if a.quick != b.quick {
        differs("mode", mode(a.quick), mode(b.quick));
    }
    if a.trials != b.trials {
        differs("trial count", a.trials.to_string(), b.trials.to_string());
    }
    if a.seed != b.seed {
        differs("seed", a.seed.to_string(), b.seed.to_string());
    }
    if a.config != b.config {
        d.push("configuration (--config)".into());
    }
    if d.is_empty() {
        d.push("x values, schemes or units (another nfloc version)".into());
    }
    d.join(", ")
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
    /// Damaged lines of the parts file dropped by `--repair` (their units were run again).
    pub repaired_lines: usize,
    /// Whether the outputs were written (not for a shard, nor for a stopped run).
    pub complete: bool,
    /// Whether the run was stopped by [`run_figure_until`]'s flag before its units were done
    /// (the finished ones are in the parts file: `resume` continues from them).
    pub interrupted: bool,
    /// The output files written.
    pub files: Vec<PathBuf>,
    /// Wall time, seconds.
    pub seconds: f64,
    /// The time of the units run now, per scheme in table order (reused units count nothing;
    /// empty after [`merge`], which runs none).
    pub schemes: Vec<SchemeTime>,
}

/// The compute time one figure spent on one scheme: the wall time of each of the scheme's units
/// that ran, summed. Units run in parallel, so this is thread-seconds (about the CPU time across
/// threads): with 2 threads busy the schemes' sum is about twice the figure's elapsed seconds.
/// Wall times differ from run to run; they are reported (text, `--json`, `NAME.json`,
/// `index.html`) and never enter the CSV or the npz.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SchemeTime {
    /// The scheme's name, as in the table.
    pub scheme: String,
    /// Its units that ran.
    pub units: usize,
    /// Their wall times summed, seconds.
    pub unit_seconds: f64,
}

/// Sums the wall times of the units that ran, per scheme (`timed`: unit, seconds).
fn scheme_times(spec: &Spec, units: &[Unit], timed: &[(usize, f64)]) -> Vec<SchemeTime> {
    let mut out: Vec<SchemeTime> = spec
        .schemes
        .iter()
        .map(|name| SchemeTime { scheme: name.clone(), units: 0, unit_seconds: 0.0 })
        .collect();
    for &(u, secs) in timed {
        let t = &mut out[units[u].scheme];
        t.units += 1;
        t.unit_seconds += secs;
    }
    out
}

fn spec_for(fig: Figure, config: &Config, opts: &FigureOptions) -> (Spec, Plan, Vec<Unit>) {
    let plan = fig.experiment().plan(opts.quick, opts.trials);
    let units = fig.experiment().units(&plan);
    let spec = Spec {
        figure: fig,
        quick: opts.quick,
        trials: plan.trials,
        seed: opts.seed,
        config: config.clone(),
        xs: plan.xs.clone(),
        schemes: plan.schemes.iter().map(|s| s.name.to_string()).collect(),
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
) -> Result<FigureReport, ExperimentError> {
    run_figure_until(fig, config, opts, dir, &AtomicBool::new(false))
}

/// [`run_figure`] that stops early when `stop` becomes true (set from another thread, e.g. on
/// Ctrl-C): no unit starts after that, the units already running finish and are written to the
/// parts file as usual, and the report says `interrupted` (no outputs are written). A run with
/// `resume` then continues from the finished units, so a stop loses no finished work and the
/// final files are those of an uninterrupted run.
pub fn run_figure_until(
    fig: Figure,
    config: &Config,
    opts: &FigureOptions,
    dir: &Path,
    stop: &AtomicBool,
) -> Result<FigureReport, ExperimentError> {
    let t0 = Instant::now();
    if opts.trials == Some(0) {
        return Err(
            NflocError::InvalidArgument { name: "--trials", message: "must be at least 1".into() }.into()
        );
    }
    let experiment = fig.experiment();
    // The limits first: the list of units alone grows with the trials.
    check_figure_limits(fig, config, &experiment.plan(opts.quick, opts.trials), opts.threads)?;
    let abort_after = test_abort_after()?;
    let (spec, plan, units) = spec_for(fig, config, opts);
    config.setup()?;
    // What the figure itself needs of the base, before any unit runs (a usage error).
    experiment.check_config(config)?;
    std::fs::create_dir_all(dir).map_err(io_err(dir))?;
    let path = parts_path(dir, fig);
    let mut done = BTreeMap::new();
    let mut repaired_lines = 0;
    if opts.resume && path.exists() {
        let parts = read_parts(&path)?;
        if parts.spec != spec {
            return Err(NflocError::InvalidArgument {
                name: "--resume",
                message: format!(
                    "{} was written with a different {}; remove it or drop --resume",
                    path.display(),
                    spec_difference(&parts.spec, &spec, "in the file", "now")
                ),
            }
            .into());
        }
        if !parts.damaged.is_empty() && !opts.repair {
            return Err(NflocError::InvalidArgument {
                name: "--resume",
                message: format!(
                    "{}; add --repair to drop the damaged lines and run their units again (the file is unchanged)",
                    damage_message(&path, &parts.damaged)
                ),
            }
            .into());
        }
        repaired_lines = parts.damaged.len();
        done = parts.done;
    }
    // Rewrite the file with exactly the usable lines (drops a torn tail and, with --repair, the
    // damaged lines), then append.
    write_parts(&path, &spec, &done)?;
    let reused = done.len();
    let pending: Vec<usize> = (0..units.len())
        .filter(|u| !done.contains_key(u))
        .filter(|u| opts.shard.is_none_or(|(i, n)| u % n == i - 1))
        .collect();
    // The file and the number of units this process has written to it.
    let file =
        Mutex::new((std::fs::OpenOptions::new().append(true).open(&path).map_err(io_err(&path))?, 0usize));
    let bar = progress_bar(opts.progress, pending.len() as u64, fig.name());
    let cache = DesignCache::default();
    let cx = UnitContext { base: config, plan: &plan, seed: opts.seed, cache: &cache };
    let work = || -> Result<Vec<Option<(UnitOut, f64)>>, NflocError> {
        pending
            .par_iter()
            .map(|&u| {
                if stop.load(Ordering::Relaxed) {
                    return Ok(None);
                }
                let started = Instant::now();
                let rows = experiment.run_unit(&cx, &units[u])?;
                let secs = started.elapsed().as_secs_f64();
                let out = UnitOut { unit: u, rows };
                let line = json_line(&out)?;
                {
                    let mut guard = file.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
                    let (f, written) = &mut *guard;
                    f.write_all(line.as_bytes()).map_err(io_err(&path))?;
                    f.flush().map_err(io_err(&path))?;
                    f.sync_data().map_err(io_err(&path))?;
                    *written += 1;
                    if abort_after == Some(*written) {
                        // The test hook: die here, holding the lock, as `kill -9` would.
                        eprintln!("{TEST_ABORT_ENV}: aborting after {written} units");
                        std::process::abort();
                    }
                }
                bar.inc(1);
                Ok(Some((out, secs)))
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
    let interrupted = new.iter().any(Option::is_none);
    let new: Vec<(UnitOut, f64)> = new.into_iter().flatten().collect();
    let ran = new.len();
    let timed: Vec<(usize, f64)> = new.iter().map(|(u, secs)| (u.unit, *secs)).collect();
    let schemes = scheme_times(&spec, &units, &timed);
    for (u, _) in new {
        done.insert(u.unit, u);
    }
    let complete = !interrupted && done.len() == units.len();
    let files = if complete {
        write_outputs(&spec, &plan, &done, dir, t0.elapsed().as_secs_f64(), Some(&schemes))?
    } else {
        Vec::new()
    };
    Ok(FigureReport {
        figure: fig,
        ran,
        reused,
        repaired_lines,
        complete,
        interrupted,
        files,
        seconds: t0.elapsed().as_secs_f64(),
        schemes,
    })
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
///
/// Errors: a directory that does not exist or is not a directory, parts files of one figure
/// with different specifications, damaged lines, units that differ between shards, no parts
/// file at all, or missing units are usage errors naming the directory or file; a directory
/// or parts file that cannot be read is an I/O error ([`NflocError::Read`]).
pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<Vec<FigureReport>, ExperimentError> {
    let t0 = Instant::now();
    // Per figure: the spec, the file it came from, and each unit with the file it came from.
    type Found = (Spec, PathBuf, BTreeMap<usize, (UnitOut, PathBuf)>);
    let mut by_fig: BTreeMap<Figure, Found> = BTreeMap::new();
    let usage =
        |message: String| ExperimentError::from(NflocError::InvalidArgument { name: "DIRS", message });
    for d in dirs {
        let entries = std::fs::read_dir(d).map_err(|source| match source.kind() {
            std::io::ErrorKind::NotFound | std::io::ErrorKind::NotADirectory => {
                usage(format!("{}: {source}", d.display()))
            }
            _ => NflocError::Read { path: d.display().to_string(), source }.into(),
        })?;
        let mut names = Vec::new();
        for e in entries {
            names
                .push(e.map_err(|source| NflocError::Read { path: d.display().to_string(), source })?.path());
        }
        names.sort();
        for p in names {
            let Some(stem) =
                p.file_name().and_then(|n| n.to_str()).and_then(|n| n.strip_suffix(".parts.jsonl"))
            else {
                continue;
            };
            let Ok(fig) = stem.parse::<Figure>() else { continue };
            let parts = read_parts(&p)?;
            if parts.spec.figure != fig {
                return Err(usage(format!(
                    "{} holds the units of {}, not {}",
                    p.display(),
                    parts.spec.figure.name(),
                    fig.name()
                )));
            }
            if !parts.damaged.is_empty() {
                return Err(usage(format!(
                    "{}; run that shard again with --resume --repair in {}",
                    damage_message(&p, &parts.damaged),
                    d.display()
                )));
            }
            let entry = by_fig.entry(fig).or_insert_with(|| (parts.spec.clone(), p.clone(), BTreeMap::new()));
            if entry.0 != parts.spec {
                return Err(ExperimentError::PartsFile {
                    path: p.display().to_string(),
                    message: format!(
                        "it has a different specification from the other shards: {} from {}",
                        spec_difference(&parts.spec, &entry.0, "there", &format!("in {}", entry.1.display())),
                        entry.1.display()
                    ),
                });
            }
            for (i, u) in parts.done {
                match entry.2.get(&i) {
                    Some((old, from)) if *old != u => {
                        return Err(usage(format!(
                            "unit {i} of {} differs between {} and {}",
                            fig.name(),
                            from.display(),
                            p.display()
                        )));
                    }
                    Some(_) => {}
                    None => {
                        entry.2.insert(i, (u, p.clone()));
                    }
                }
            }
        }
    }
    if by_fig.is_empty() {
        let list: Vec<String> = dirs.iter().map(|d| d.display().to_string()).collect();
        return Err(usage(format!("no *.parts.jsonl in {}", list.join(", "))));
    }
    std::fs::create_dir_all(out).map_err(io_err(out))?;
    let mut reports = Vec::new();
    for (fig, (spec, _, found)) in by_fig {
        let done: BTreeMap<usize, UnitOut> = found.into_iter().map(|(i, (u, _))| (i, u)).collect();
        let missing: Vec<usize> = (0..spec.units).filter(|u| !done.contains_key(u)).collect();
        if !missing.is_empty() {
            return Err(ExperimentError::MissingUnits {
                figure: fig.name(),
                missing: missing.len(),
                units: spec.units,
                first: missing[0],
            });
        }
        let plan = fig.experiment().plan(spec.quick, Some(spec.trials).filter(|&t| t > 0));
        write_parts(&parts_path(out, fig), &spec, &done)?;
        let files = write_outputs(&spec, &plan, &done, out, t0.elapsed().as_secs_f64(), None)?;
        reports.push(FigureReport {
            figure: fig,
            ran: 0,
            reused: done.len(),
            repaired_lines: 0,
            complete: true,
            interrupted: false,
            files,
            seconds: t0.elapsed().as_secs_f64(),
            schemes: Vec::new(),
        });
    }
    Ok(reports)
}

/// One row of a figure's table.
#[derive(Debug, Clone, PartialEq)]
pub struct TableRow {
    /// The x value.
    pub x: f64,
    /// The scheme's name.
    pub scheme: String,
    /// Trials behind the RMSE.
    pub trials: usize,
    /// RMSE over users (docs/model.md §9), m.
    pub rmse: Option<f64>,
    /// Its 95 % interval, m.
    pub ci: Option<(f64, f64)>,
    /// User-averaged KnownPilot PEB, m.
    pub peb_known: Option<f64>,
    /// User-averaged Conditional PEB, m.
    pub peb_cond: Option<f64>,
    /// User-averaged paper-style PEB, m.
    pub peb_paper: Option<f64>,
    /// User-averaged PilotGain PEB, m.
    pub peb_pilot_gain: Option<f64>,
    /// User-averaged PilotClock PEB, m.
    pub peb_pilot_clock: Option<f64>,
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
    let half = CI95_Z * (var / n as f64).sqrt();
    (Some(rmse), Some(((rmse - half).max(0.0), rmse + half)))
}

/// The rows of the tidy table: every (x, scheme) with its RMSE and bounds, scheme-major in the
/// spec's order, then by x.
pub fn table_rows(spec: &Spec, done: &BTreeMap<usize, UnitOut>) -> Vec<TableRow> {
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
            peb_pilot_gain: first.peb_pilot_gain_m,
            peb_pilot_clock: first.peb_pilot_clock_m,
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

/// A number as the CSVs write it (`{:e}`), or an empty cell.
pub fn opt(v: Option<f64>) -> String {
    v.map_or(String::new(), |x| format!("{x:e}"))
}

/// The tidy table of a line figure ([`TIDY_COLUMNS`]; docs/figures.md) and its summary.
pub fn tidy_table(f: &Finished) -> Table {
    let t = table_rows(f.spec, f.done);
    let records = t
        .iter()
        .map(|r| {
            vec![
                format!("{}", r.x),
                r.scheme.clone(),
                r.trials.to_string(),
                opt(r.rmse),
                opt(r.ci.map(|c| c.0)),
                opt(r.ci.map(|c| c.1)),
                opt(r.peb_known),
                opt(r.peb_cond),
                opt(r.peb_paper),
                opt(r.peb_pilot_gain),
                opt(r.peb_pilot_clock),
            ]
        })
        .collect();
    let summary = json!(t.iter().map(|r| json!({"x": r.x, "scheme": r.scheme, "rmse_m": r.rmse, "peb_known_pilot_m": r.peb_known, "peb_conditional_m": r.peb_cond, "peb_paper_style_m": r.peb_paper, "peb_pilot_gain_m": r.peb_pilot_gain, "peb_pilot_clock_m": r.peb_pilot_clock})).collect::<Vec<_>>());
    Table { header: TIDY_COLUMNS.to_vec(), records, summary }
}

/// Writes a finished figure's `NAME.csv`, `NAME.npz`, `NAME.json`, `NAME.png` and `NAME.svg`.
fn write_outputs(
    spec: &Spec,
    plan: &Plan,
    done: &BTreeMap<usize, UnitOut>,
    dir: &Path,
    seconds: f64,
    schemes: Option<&[SchemeTime]>,
) -> Result<Vec<PathBuf>, ExperimentError> {
    let experiment = spec.figure.experiment();
    let name = spec.figure.name();
    let finished = Finished { spec, plan, done };
    let table = experiment.table(&finished)?;
    // Every number a figure writes is finite; one that is not can only come from finished units
    // whose numbers overflow (a parts file edited by hand), and is refused before anything is
    // written.
    for (i, r) in table.records.iter().enumerate() {
        for (col, cell) in table.header.iter().zip(r) {
            if cell.parse::<f64>().is_ok_and(|v| !v.is_finite()) {
                return Err(ExperimentError::from(output_err(format!(
                    "{name}: {col} of table row {} is {cell}: the finished units' numbers overflow (a parts file edited by hand?); nothing was written",
                    i + 1
                ))));
            }
        }
    }
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(&table.header).map_err(output_err)?;
    for r in &table.records {
        w.write_record(r).map_err(output_err)?;
    }
    experiment.plot(&finished, &dir.join(name))?;
    let csv_bytes = w.into_inner().map_err(|e| output_err(e.to_string()))?;
    let csv_path = dir.join(format!("{name}.csv"));
    write_atomic(&csv_path, std::str::from_utf8(&csv_bytes).map_err(output_err)?)?;
    let npz_path = dir.join(format!("{name}.npz"));
    crate::npz::write_npz(&npz_path, &table.header, &table.records)?;
    let mut meta = json!({
        "figure": name,
        "spec": spec,
        "nfloc_version": env!("CARGO_PKG_VERSION"),
        "git_revision": git_revision(),
        "seconds": seconds,
        "summary": table.summary,
    });
    if let Some(schemes) = schemes {
        // Not after `merge`: it ran no unit (the shards' own records hold their times).
        meta["schemes"] = json!(schemes);
    }
    let json_path = dir.join(format!("{name}.json"));
    write_atomic(&json_path, &(serde_json::to_string_pretty(&meta).map_err(output_err)? + "\n"))?;
    Ok(vec![csv_path, npz_path, json_path, dir.join(format!("{name}.png")), dir.join(format!("{name}.svg"))])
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
pub fn read_table(path: &Path) -> Result<Vec<BTreeMap<String, String>>, ExperimentError> {
    let bad =
        |e: csv::Error| ExperimentError::Table { path: path.display().to_string(), message: e.to_string() };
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
/// `dir/claims.txt`, `dir/index.html` and `dir/README.md` (not for a shard).
pub fn reproduce(
    config: &Config,
    opts: &FigureOptions,
    dir: &Path,
    mut on_done: impl FnMut(&FigureReport),
) -> Result<Vec<FigureReport>, ExperimentError> {
    // Every figure's own needs of the base first: a usage error before hours of other figures.
    for f in Figure::ALL {
        f.experiment().check_config(config)?;
    }
    let mut reps = Vec::new();
    for f in Figure::ALL {
        let r = run_figure(f, config, opts, dir)?;
        on_done(&r);
        reps.push(r);
    }
    if reps.iter().all(|r| r.complete) {
        // The pages show every claim (NOT CHECKABLE where a file is bad); then a bad file fails.
        let claims = check_claims(dir)?;
        write_report(dir, &claims)?;
        if let Some(p) = claims.problems.into_iter().next() {
            return Err(p.into());
        }
    }
    Ok(reps)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A stop flag that is set before the run starts no unit: the report says interrupted, the
    /// parts file holds its header only, and no output is written.
    #[test]
    fn a_stopped_run_starts_no_unit_and_writes_no_outputs() {
        let dir = std::env::temp_dir().join(format!("nfloc-engine-stop-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let opts = FigureOptions { quick: true, progress: false, threads: Some(1), ..Default::default() };
        let fig = Figure::CrbVsSnr;
        let rep = run_figure_until(fig, &Config::default(), &opts, &dir, &AtomicBool::new(true)).unwrap();
        assert!(rep.interrupted && !rep.complete, "{rep:?}");
        assert_eq!((rep.ran, rep.reused), (0, 0));
        assert!(rep.files.is_empty());
        let parts = std::fs::read_to_string(parts_path(&dir, fig)).unwrap();
        assert_eq!(parts.lines().count(), 1, "the header only");
        for ext in ["csv", "npz", "json", "png"] {
            assert!(!dir.join(format!("{}.{ext}", fig.name())).exists(), "{ext} written");
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}
