//! The `nfloc` command-line interface.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

use beamfocus::{Objective, TtdUpdate};
use clap::builder::{PossibleValuesParser, TypedValueParser};
use clap::{Args, Parser, Subcommand};
use nf_channel::names::Named;
use nfloc::analog::{AnalogFile, AnalogPreset, planar_preset_on_grid, preset_on_grid};
use nfloc::crb::{BoundSeries, crb_rows, crb_table, planar_crb_rows, planar_crb_table};
use nfloc::limits::{Limits, Workload};
use nfloc::{Config, NflocError};
use nfloc_experiments::{ExperimentError, Figure, FigureOptions, FigureReport, fmt_sig};

/// The command-line parser of an option enum: its possible values (shown by `--help` and listed
/// in the error for an unknown one) come from the enum's own list of names
/// (`nf_channel::names`, docs/decisions.md "Option names").
fn named<T: Named + Clone + Send + Sync>() -> impl TypedValueParser<Value = T> {
    PossibleValuesParser::new(T::labels()).try_map(|s| T::parse_label(&s))
}

#[derive(Parser)]
#[command(
    name = "nfloc",
    version,
    about = "Near-field wideband localisation with TTD + phase-shifter extremely large arrays"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Position error bounds (KnownPilot, PilotGain, PilotClock, Conditional, paper-style) of a
    /// scenario.
    Crb(CrbArgs),
    /// Monte Carlo of maximum-likelihood localisation (Algorithm 1) against both bounds.
    Locate(LocateArgs),
    /// A single-user PEB map over a grid of positions (the heatmap's bound, noise referred to
    /// each point).
    Map(MapArgs),
    /// Design the analog coefficients (phase shifters and delays) for localisation; writes an
    /// analog file for `--analog-file`.
    Design(DesignArgs),
    /// One figure of the paper as data (CSV, JSON) and pictures (PNG, SVG).
    Figure(FigureArgs),
    /// Every figure, with DIR/index.html and DIR/README.md beside the paper's claims.
    Reproduce(ReproduceArgs),
    /// Combine the outputs of `--shard` runs into the files of an unsharded run.
    Merge(MergeArgs),
    /// The verdicts on the paper's claims from the CSV files of a run folder (docs/claims.md).
    /// Exit status 1 if a CSV is missing or unreadable (a claim that does not hold is a finding,
    /// not a failure), 2 if DIR is not a directory.
    Claims(ClaimsArgs),
}

#[derive(Args)]
struct ClaimsArgs {
    /// A folder written by `nfloc reproduce` (or `nfloc figure`, `nfloc merge`).
    dir: PathBuf,
}

#[derive(Args)]
struct RunArgs {
    /// Trials per point (default 500; 20 with --quick).
    #[arg(long)]
    trials: Option<usize>,
    /// Fewer points, trials and heatmap cells (minutes instead of tens of minutes).
    #[arg(long)]
    quick: bool,
    /// TOML scenario file; every missing field defaults to the paper's Table I.
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Output directory.
    #[arg(long, default_value = "figures")]
    out: PathBuf,
    /// Worker threads (default: all cores). Results do not depend on it.
    #[arg(long)]
    threads: Option<usize>,
    /// Seed of every trial stream.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Continue an interrupted run from the finished units in --out.
    #[arg(long)]
    resume: bool,
    /// With --resume: drop the damaged lines of the parts file (reported by --resume alone)
    /// and run their units again.
    #[arg(long, requires = "resume")]
    repair: bool,
    /// Run the deterministic part I of N (1-based), for job arrays; combine with `nfloc merge`.
    #[arg(long, value_name = "I/N")]
    shard: Option<String>,
    /// No progress bar; one JSON line per figure on stdout.
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
struct FigureArgs {
    /// Which figure.
    #[arg(value_parser = named::<Figure>())]
    name: Figure,
    #[command(flatten)]
    run: RunArgs,
}

#[derive(Args)]
struct ReproduceArgs {
    #[command(flatten)]
    run: RunArgs,
}

#[derive(Args)]
struct MergeArgs {
    /// Shard output directories.
    #[arg(required = true)]
    dirs: Vec<PathBuf>,
    /// Where to write the merged files.
    #[arg(long)]
    out: PathBuf,
}

#[derive(Args)]
struct DesignArgs {
    /// TOML scenario file; every missing field defaults to the paper's Table I.
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// The design objective (the robust-… ones design for a prior of --prior-sigma).
    #[arg(long, default_value = "paper", value_parser = named::<Objective>())]
    objective: Objective,
    /// Where the users are assumed to be: `true` (the scenario's positions) or `X,Y;X,Y` (metres;
    /// `X,Y,Z;X,Y,Z` for a planar array, `array.rows >= 2`).
    #[arg(long, default_value = "true", allow_hyphen_values = true)]
    at: String,
    /// Delay limit of the design, seconds (default: the configured t_max; 0 designs phase
    /// shifters only).
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    t_max: Option<f64>,
    /// Standard deviation of the Gaussian prior around the assumed positions (metres, isotropic
    /// in x and y) of a robust-… objective, which designs for the whole prior.
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    prior_sigma: Option<f64>,
    /// Samples per user of the prior of a robust-… objective.
    #[arg(long, value_name = "N", default_value_t = beamfocus::DEFAULT_PRIOR_SAMPLES)]
    prior_samples: usize,
    /// Perturb the assumed positions by one draw of Gaussian errors of this standard deviation
    /// (metres, seeded by --seed) and design for that point: the `prior(σ)` scheme.
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    perturb_sigma: Option<f64>,
    /// Seed of the prior perturbation.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// TTD step: delay-and-phase (default), delay-only (the paper's plain search) or gradient.
    #[arg(long, default_value = "delay-and-phase", value_parser = named::<TtdUpdate>())]
    ttd_update: TtdUpdate,
    /// Largest number of PS + TTD rounds.
    #[arg(long, default_value_t = 30)]
    max_rounds: usize,
    /// With quantised hardware (`[hybrid] phase_bits`, `ttd_step_s`): only round the continuous
    /// design to the grid (the baseline) instead of improving it on the grid.
    #[arg(long)]
    round_only: bool,
    /// The analog file to write.
    #[arg(long, value_name = "FILE")]
    out: PathBuf,
    /// Print the design's metadata as one JSON line instead of a summary.
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
struct LocateArgs {
    #[command(flatten)]
    scenario: ScenarioArgs,
    /// Monte Carlo trials per SNR.
    #[arg(long, default_value_t = 100)]
    trials: usize,
    /// Worker threads (default: all cores). Results do not depend on it.
    #[arg(long)]
    threads: Option<usize>,
    /// The estimator: `ap` (Algorithm 1), `pilot-gain` or `pilot-clock` (pilots known,
    /// docs/model.md §11), each compared with its own bound. The trials are the same for all.
    #[arg(long, default_value = "ap", value_parser = named::<nfloc::locate::LocateEstimator>())]
    estimator: nfloc::locate::LocateEstimator,
    /// One JSON object per line for each SNR.
    #[arg(long)]
    json: bool,
}

/// Options shared by the commands that need a scenario and an analog setting.
#[derive(Args)]
struct ScenarioArgs {
    /// TOML scenario file; every missing field defaults to the paper's Table I.
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Analog preset.
    #[arg(long, default_value = "unit", conflicts_with = "analog_file", value_parser = named::<AnalogPreset>())]
    analog: AnalogPreset,
    /// Analog settings from a JSON file (as written by `nfloc design`).
    #[arg(long, value_name = "FILE")]
    analog_file: Option<PathBuf>,
    /// The user the focus presets aim at (0-based).
    #[arg(long, default_value_t = 0)]
    focus_user: usize,
    /// Seed of the random preset (and of any randomness of the command).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// SNRs in dB (overrides signal.snr_db of the config).
    #[arg(long, num_args = 1.., allow_negative_numbers = true, value_name = "X")]
    snr_db: Vec<f64>,
}

#[derive(Args)]
struct CrbArgs {
    #[command(flatten)]
    scenario: ScenarioArgs,
    /// Comma-separated bounds.
    #[arg(long, default_value = "known-pilot,conditional", value_delimiter = ',', value_parser = named::<BoundSeries>())]
    bound: Vec<BoundSeries>,
    /// One JSON object per line for each (SNR, bound).
    #[arg(long)]
    json: bool,
    /// Print the full configuration (defaults merged with --config) as TOML and exit.
    #[arg(long)]
    print_config: bool,
}

#[derive(Args)]
struct MapArgs {
    #[command(flatten)]
    scenario: ScenarioArgs,
    /// One bound.
    #[arg(long, default_value = "known-pilot", value_parser = named::<BoundSeries>())]
    bound: BoundSeries,
    /// The grid's x coordinates, metres (distance from the array's line); on a planar array's
    /// `--plane yz`, the plane's one distance.
    #[arg(long, num_args = 1.., allow_negative_numbers = true, value_name = "X", required = true)]
    x_m: Vec<f64>,
    /// The grid's y coordinates, metres (along the array).
    #[arg(long, num_args = 1.., allow_negative_numbers = true, value_name = "Y", required = true)]
    y_m: Vec<f64>,
    /// Planar arrays (`array.rows >= 2`) only: the grid's z coordinates with `--plane yz`, or the
    /// one height of `--plane xy` (default 0 m), metres.
    #[arg(long, num_args = 1.., allow_negative_numbers = true, value_name = "Z")]
    z_m: Vec<f64>,
    /// Planar arrays only: `xy` (default; x × y at the height --z-m) or `yz` (y × z at the
    /// distance --x-m in front of the array).
    #[arg(long, value_name = "PLANE")]
    plane: Option<String>,
    /// One JSON object per SNR: `x_m`, `y_m`, `peb_m` (one row per y; null where no bound exists);
    /// on a planar array also `plane` and `z_m`, rows per v of the plane (y for xy, z for yz).
    #[arg(long)]
    json: bool,
}

fn load_config(path: &Option<PathBuf>) -> Result<Config, NflocError> {
    match path {
        Some(p) => Config::from_file(p),
        None => Ok(Config::default()),
    }
}

fn run_crb(args: &CrbArgs) -> Result<String, NflocError> {
    let s = &args.scenario;
    let config = load_config(&s.config)?;
    if args.print_config {
        // Only a configuration the commands accept is printed (the same checks as a run's).
        config.check_limits(&Workload::Bounds { rows: 1 }, &Limits::from_env()?)?;
        if config.is_planar() {
            config.planar_setup()?;
        } else {
            config.setup()?;
        }
        config.quantisation()?;
        return config.to_toml();
    }
    let bounds = &args.bound;
    let snrs = if s.snr_db.is_empty() { vec![config.signal.snr_db] } else { s.snr_db.clone() };
    config.check_limits(&Workload::Bounds { rows: bounds.len() * snrs.len() }, &Limits::from_env()?)?;
    if config.is_planar() {
        return run_crb_planar(args, &config, &snrs);
    }
    let setup = config.setup()?;
    let quant = config.quantisation()?;
    let analog = match &s.analog_file {
        Some(path) => AnalogFile::load_on_grid(path, &setup, &quant)?,
        None => preset_on_grid(&setup, s.analog, s.focus_user, s.seed, &quant)?,
    };
    let rows = crb_rows(&setup, &analog, bounds, &snrs)?;
    Ok(if args.json {
        rows.iter().map(|r| r.to_json().to_string() + "\n").collect()
    } else {
        crb_table(&rows)
    })
}

/// `nfloc crb` on a planar configuration (`array.rows >= 2`, docs/model.md §10): the bounds with
/// three parameters per user; the JSON lines gain `std_elevation_rad`.
fn run_crb_planar(args: &CrbArgs, config: &Config, snrs: &[f64]) -> Result<String, NflocError> {
    let s = &args.scenario;
    let setup = config.planar_setup()?;
    let quant = config.quantisation()?;
    let analog = match &s.analog_file {
        Some(path) => AnalogFile::load_planar_on_grid(path, &setup, &quant)?,
        None => planar_preset_on_grid(&setup, s.analog, s.focus_user, s.seed, &quant)?,
    };
    let rows = planar_crb_rows(&setup, &analog, &args.bound, snrs)?;
    Ok(if args.json {
        rows.iter().map(|r| r.to_json().to_string() + "\n").collect()
    } else {
        planar_crb_table(&rows)
    })
}

fn run_map(args: &MapArgs) -> Result<String, NflocError> {
    let s = &args.scenario;
    let config = load_config(&s.config)?;
    let bound = args.bound;
    let snrs = if s.snr_db.is_empty() { vec![config.signal.snr_db] } else { s.snr_db.clone() };
    if config.is_planar() {
        return run_map_planar(args, &config, &snrs);
    }
    nfloc::crb::check_linear_map_args(args.plane.as_deref(), &args.z_m)?;
    let points = args.x_m.len().saturating_mul(args.y_m.len()).saturating_mul(snrs.len());
    config.check_limits(&Workload::Map { points }, &Limits::from_env()?)?;
    let setup = config.setup()?;
    let quant = config.quantisation()?;
    let analog = match &s.analog_file {
        Some(path) => AnalogFile::load_on_grid(path, &setup, &quant)?,
        None => preset_on_grid(&setup, s.analog, s.focus_user, s.seed, &quant)?,
    };
    let mut out = String::new();
    for &snr_db in &snrs {
        let map = nfloc::crb::peb_map(&setup, &analog, &args.x_m, &args.y_m, bound, Some(snr_db))?;
        if args.json {
            let rows: Vec<&[f64]> = map.chunks(args.x_m.len()).collect();
            let line = serde_json::json!({
                "snr_db": snr_db,
                "bound": bound.name(),
                "x_m": args.x_m,
                "y_m": args.y_m,
                "peb_m": rows,
            });
            out += &(line.to_string() + "\n");
        } else {
            out += &format!("{:>8} {:>12} {:>12} {:>12}\n", "SNR[dB]", "x[m]", "y[m]", "PEB[m]");
            for (j, &y) in args.y_m.iter().enumerate() {
                for (i, &x) in args.x_m.iter().enumerate() {
                    let v = map[j * args.x_m.len() + i];
                    let v = if v.is_finite() { format!("{v:.3e}") } else { "none".into() };
                    out += &format!("{snr_db:>8.2} {x:>12.3e} {y:>12.3e} {v:>12}\n");
                }
            }
        }
    }
    Ok(out)
}

/// `nfloc map` on a planar configuration (`array.rows >= 2`, docs/model.md §10): the single-user
/// 3-D PEB on the x–y plane at a height or the y–z plane at a distance.
fn run_map_planar(args: &MapArgs, config: &Config, snrs: &[f64]) -> Result<String, NflocError> {
    let s = &args.scenario;
    let (plane, u, v) = nfloc::crb::planar_map_grid(args.plane.as_deref(), &args.x_m, &args.y_m, &args.z_m)?;
    let points = u.len().saturating_mul(v.len()).saturating_mul(snrs.len());
    config.check_limits(&Workload::Map { points }, &Limits::from_env()?)?;
    let setup = config.planar_setup()?;
    let quant = config.quantisation()?;
    let analog = match &s.analog_file {
        Some(path) => AnalogFile::load_planar_on_grid(path, &setup, &quant)?,
        None => planar_preset_on_grid(&setup, s.analog, s.focus_user, s.seed, &quant)?,
    };
    let points = plane.points(u, v);
    let mut out = String::new();
    for &snr_db in snrs {
        let map = nfloc::crb::planar_peb_map(&setup, &analog, plane, u, v, args.bound, Some(snr_db))?;
        if args.json {
            let rows: Vec<&[f64]> = map.chunks(u.len()).collect();
            let mut line = serde_json::json!({ "snr_db": snr_db, "bound": args.bound.name() });
            match plane {
                nfloc::fim_crb::MapPlane::Xy { z_m } => {
                    line["plane"] = "xy".into();
                    line["x_m"] = u.into();
                    line["y_m"] = v.into();
                    line["z_m"] = z_m.into();
                }
                nfloc::fim_crb::MapPlane::Yz { x_m } => {
                    line["plane"] = "yz".into();
                    line["x_m"] = x_m.into();
                    line["y_m"] = u.into();
                    line["z_m"] = v.into();
                }
            }
            line["peb_m"] = serde_json::json!(rows);
            out += &(line.to_string() + "\n");
        } else {
            out +=
                &format!("{:>8} {:>12} {:>12} {:>12} {:>12}\n", "SNR[dB]", "x[m]", "y[m]", "z[m]", "PEB[m]");
            for (p, &val) in points.iter().zip(&map) {
                let val = if val.is_finite() { format!("{val:.3e}") } else { "none".into() };
                out +=
                    &format!("{snr_db:>8.2} {:>12.3e} {:>12.3e} {:>12.3e} {val:>12}\n", p.x_m, p.y_m, p.z_m);
            }
        }
    }
    Ok(out)
}

fn run_locate(args: &LocateArgs) -> Result<String, NflocError> {
    let s = &args.scenario;
    let config = load_config(&s.config)?;
    nfloc::locate::check_run_args(args.trials, args.threads)?;
    let snrs = if s.snr_db.is_empty() { vec![config.signal.snr_db] } else { s.snr_db.clone() };
    let work = Workload::Locate { snrs: snrs.len(), trials: args.trials, threads: args.threads };
    config.check_limits(&work, &Limits::from_env()?)?;
    if config.is_planar() {
        return run_locate_planar(args, &config, &snrs);
    }
    let setup = config.setup()?;
    let quant = config.quantisation()?;
    let analog = match &s.analog_file {
        Some(path) => AnalogFile::load_on_grid(path, &setup, &quant)?,
        None => preset_on_grid(&setup, s.analog, s.focus_user, s.seed, &quant)?,
    };
    for &x in &snrs {
        nf_channel::Snr::from_db(x)?;
    }
    nfloc::locate::check_users(&setup, &analog)?;
    let params = ap_mle::montecarlo::McParams {
        trials: args.trials,
        seed: s.seed,
        threads: args.threads,
        ..Default::default()
    };
    // Rows are printed as soon as each SNR finishes; the header with the first row, so that
    // nothing is printed when the first SNR fails.
    use std::io::Write;
    let json = args.json;
    let mut header = !json;
    if let Some(model) = args.estimator.pilot_model() {
        nfloc::locate::pilot_locate_rows(&setup, &analog, &snrs, &params, model, |row| {
            if std::mem::take(&mut header) {
                println!("{}", nfloc::locate::pilot_locate_header());
            }
            let line = if json { row.to_json().to_string() } else { nfloc::locate::pilot_locate_line(row) };
            println!("{line}");
            let _ = std::io::stdout().flush();
        })?;
        return Ok(String::new());
    }
    nfloc::locate::locate_rows(&setup, &analog, &snrs, &params, |row| {
        if std::mem::take(&mut header) {
            println!("{}", nfloc::locate::locate_header());
        }
        let line = if json { row.to_json().to_string() } else { nfloc::locate::locate_line(row) };
        println!("{line}");
        let _ = std::io::stdout().flush();
    })?;
    Ok(String::new())
}

/// `nfloc locate` on a planar configuration (`array.rows >= 2`, docs/model.md §10): Algorithm 1
/// with three parameters per user against the 3-D bounds; the JSON lines gain the per-coordinate
/// RMSEs and `std_elevation_rad`. The pilot estimators are not extended to 3-D (usage error).
fn run_locate_planar(args: &LocateArgs, config: &Config, snrs: &[f64]) -> Result<String, NflocError> {
    let s = &args.scenario;
    if args.estimator.pilot_model().is_some() {
        return Err(NflocError::InvalidArgument {
            name: "--estimator",
            message: format!(
                "{} is not available on planar arrays (array.rows = {} >= 2) yet; use ap",
                args.estimator.name(),
                config.array.rows
            ),
        });
    }
    let setup = config.planar_setup()?;
    let quant = config.quantisation()?;
    let analog = match &s.analog_file {
        Some(path) => AnalogFile::load_planar_on_grid(path, &setup, &quant)?,
        None => planar_preset_on_grid(&setup, s.analog, s.focus_user, s.seed, &quant)?,
    };
    for &x in snrs {
        nf_channel::Snr::from_db(x)?;
    }
    nfloc::locate::check_planar_users(&setup, &analog)?;
    let params = ap_mle::montecarlo::McParams {
        trials: args.trials,
        seed: s.seed,
        threads: args.threads,
        ..Default::default()
    };
    use std::io::Write;
    let json = args.json;
    let mut header = !json;
    nfloc::locate::planar_locate_rows(&setup, &analog, snrs, &params, |row| {
        if std::mem::take(&mut header) {
            println!("{}", nfloc::locate::locate_header());
        }
        let line = if json { row.to_json().to_string() } else { nfloc::locate::planar_locate_line(row) };
        println!("{line}");
        let _ = std::io::stdout().flush();
    })?;
    Ok(String::new())
}

fn run_design(args: &DesignArgs) -> Result<String, NflocError> {
    use nfloc::design::{DesignPositions, DesignRequest, design, design_planar, write_atomic};
    let config = load_config(&args.config)?;
    let work = Workload::design(args.objective, args.max_rounds, args.prior_samples);
    config.check_limits(&work, &Limits::from_env()?)?;
    // `--at` first: its form (X,Y or X,Y,Z) follows the array's.
    let at = DesignPositions::parse_for(&args.at, config.is_planar())?;
    // A planar array (`array.rows ≥ 2`) designs with three parameters per user (docs/model.md §10).
    enum Shape {
        Linear(Box<nfloc::Setup>),
        Planar(Box<nfloc::PlanarSetup>),
    }
    let shape = if config.is_planar() {
        Shape::Planar(Box::new(config.planar_setup()?))
    } else {
        Shape::Linear(Box::new(config.setup()?))
    };
    let objective = args.objective;
    nfloc::design::check_max_rounds(args.max_rounds)?;
    let req = DesignRequest {
        objective,
        at,
        t_max_s: args.t_max,
        prior_sigma_m: args.prior_sigma,
        prior_samples: args.prior_samples,
        perturb_sigma_m: args.perturb_sigma,
        seed: args.seed,
        options: beamfocus::DesignOptions {
            ttd_update: args.ttd_update,
            max_alternations: args.max_rounds,
            ..Default::default()
        },
        quantisation: config.quantisation()?,
        method: if args.round_only {
            beamfocus::GridMethod::RoundOnly
        } else {
            beamfocus::GridMethod::CoordinateAscent
        },
    };
    let file = match &shape {
        Shape::Linear(setup) => design(setup, &req)?.1,
        Shape::Planar(setup) => design_planar(setup, &req)?.1,
    };
    let text = serde_json::to_string_pretty(&file).map_err(|e| NflocError::Output(e.to_string()))? + "\n";
    write_atomic(&args.out, &text)?;
    let m = &file.metadata;
    Ok(if args.json {
        serde_json::Value::Object(m.clone()).to_string() + "\n"
    } else {
        let b = &m["bounds_at_true_positions"];
        let sig =
            |v: &serde_json::Value| v.as_f64().map_or_else(|| "n/a".to_string(), nfloc::limits::format_sig);
        // A length with its unit, or `n/a` (a bound that does not exist) without one.
        let metres = |v: &serde_json::Value| {
            v.as_f64().map_or_else(|| "n/a".to_string(), |x| format!("{} m", nfloc::limits::format_sig(x)))
        };
        let objective = m["objective"].as_str().unwrap_or("");
        // PEB objectives are in metres, the Cartesian FIM traces in 1/m²; the paper's objective
        // adds 1/m to 1/rad (docs/model.md §13.8) and has no unit.
        let unit = if objective.starts_with("peb") || objective.starts_with("robust") {
            " m"
        } else if objective.starts_with("trace") {
            " m⁻²"
        } else {
            ""
        };
        format!(
            "wrote {}\nobjective {objective} ({}): {}{unit} after {} rounds ({}), {:.3} s\n\
             at the true positions, SNR {} dB: KnownPilot PEB {}, Conditional PEB {} (total)\n",
            args.out.display(),
            m["scheme"].as_str().unwrap_or(""),
            sig(&m["value"]),
            m["rounds"],
            if m["converged"] == serde_json::Value::Bool(true) { "converged" } else { "round limit" },
            m["design_seconds"].as_f64().unwrap_or(f64::NAN),
            m["snr_db"],
            metres(&b["peb_known_pilot_m"]),
            metres(&b["peb_conditional_m"]),
        ) + &planar_summary(b)
            + &grid_summary(m, unit)
    })
}

/// The per-user line of `nfloc design` on a planar array (nothing for a linear one): each user's
/// 3-D Conditional PEB and elevation standard deviation at the true positions.
fn planar_summary(b: &serde_json::Value) -> String {
    let Some(users) = b.get("per_user").and_then(|u| u.as_array()) else { return String::new() };
    let sig = |v: &serde_json::Value| v.as_f64().map_or_else(|| "n/a".to_string(), nfloc::limits::format_sig);
    let parts: Vec<String> = users
        .iter()
        .enumerate()
        .map(|(k, u)| {
            format!(
                "user {k} {} m (std elevation {} rad)",
                sig(&u["peb_conditional_m"]),
                sig(&u["std_elevation_conditional_rad"])
            )
        })
        .collect();
    format!("per user, Conditional 3-D PEB: {}\n", parts.join(", "))
}

/// The line of `nfloc design` on quantised hardware (nothing for continuous hardware).
fn grid_summary(m: &serde_json::Map<String, serde_json::Value>, unit: &str) -> String {
    let Some(q) = m.get("quantisation") else { return String::new() };
    let sig = |v: &serde_json::Value| v.as_f64().map_or_else(|| "n/a".to_string(), nfloc::limits::format_sig);
    let bits = match q["phase_bits"].as_u64() {
        Some(0) | None => "continuous phases".to_string(),
        Some(b) => format!("{b}-bit phases"),
    };
    let step = match q["ttd_step_s"].as_f64() {
        Some(s) if s > 0.0 => format!("delay step {} s", nfloc::limits::format_sig(s)),
        _ => "continuous delays".to_string(),
    };
    format!(
        "on the grid ({bits}, {step}): continuous {}{unit}, rounded {}{unit}, {} {}{unit} ({} sweeps, {:.3} s)\n",
        sig(&q["continuous_value"]),
        sig(&q["rounded_value"]),
        q["method"].as_str().unwrap_or(""),
        sig(&q["grid_value"]),
        q["sweeps"],
        q["grid_seconds"].as_f64().unwrap_or(f64::NAN),
    )
}

fn figure_options(r: &RunArgs) -> Result<FigureOptions, NflocError> {
    if r.threads == Some(0) {
        return Err(NflocError::InvalidArgument { name: "--threads", message: "must be at least 1".into() });
    }
    Ok(FigureOptions {
        trials: r.trials,
        quick: r.quick,
        seed: r.seed,
        threads: r.threads,
        shard: r.shard.as_deref().map(nfloc_experiments::parse_shard).transpose()?,
        resume: r.resume,
        repair: r.repair,
        progress: !r.json,
    })
}

/// ", 2 damaged lines dropped" after a `--repair`, else nothing.
fn repaired(rep: &FigureReport) -> String {
    match rep.repaired_lines {
        0 => String::new(),
        1 => ", 1 damaged line dropped".into(),
        n => format!(", {n} damaged lines dropped"),
    }
}

fn report_line(rep: &FigureReport, json: bool) -> String {
    if json {
        serde_json::json!({
            "figure": rep.figure.name(),
            "ran_units": rep.ran,
            "reused_units": rep.reused,
            "repaired_lines": rep.repaired_lines,
            "complete": rep.complete,
            "files": rep.files.iter().map(|f| f.display().to_string()).collect::<Vec<_>>(),
            "seconds": rep.seconds,
            "unit_seconds": unit_seconds(rep),
            "schemes": rep.schemes,
        })
        .to_string()
            + "\n"
    } else if rep.complete {
        format!(
            "{}: {} units run, {} reused{}, {} s -> {}\n{}",
            rep.figure.name(),
            rep.ran,
            rep.reused,
            repaired(rep),
            fmt_sig(rep.seconds, 4),
            rep.files.iter().map(|f| f.display().to_string()).collect::<Vec<_>>().join(", "),
            scheme_lines(rep)
        )
    } else {
        format!(
            "{}: shard done ({} units run, {} reused{}, {} s); combine the shards with `nfloc merge`\n{}",
            rep.figure.name(),
            rep.ran,
            rep.reused,
            repaired(rep),
            fmt_sig(rep.seconds, 4),
            scheme_lines(rep)
        )
    }
}

/// The units' wall times of a figure, summed over its schemes, seconds.
fn unit_seconds(rep: &FigureReport) -> f64 {
    rep.schemes.iter().map(|t| t.unit_seconds).sum()
}

/// One line per scheme that ran units: their count and their wall times summed, seconds (4
/// significant digits). Units run in parallel: the sum is thread-seconds, not elapsed time.
fn scheme_lines(rep: &FigureReport) -> String {
    let width = rep.schemes.iter().map(|t| t.scheme.chars().count()).max().unwrap_or(0);
    rep.schemes
        .iter()
        .filter(|t| t.units > 0)
        .map(|t| {
            format!("  {:<width$}  {:>4} units  {:>9} s\n", t.scheme, t.units, fmt_sig(t.unit_seconds, 4))
        })
        .collect()
}

/// The closing table of `reproduce`: per figure its elapsed time and its units' times summed
/// (across threads), seconds, and the totals.
fn time_table(reps: &[FigureReport]) -> String {
    let width = reps.iter().map(|r| r.figure.name().len()).max().unwrap_or(0).max(5);
    let mut out = format!(
        "time per figure (s; units: wall times of the units summed across threads):\n  {:<width$}  {:>9}  {:>9}\n",
        "figure", "elapsed", "units"
    );
    for r in reps {
        let _ = writeln!(
            out,
            "  {:<width$}  {:>9}  {:>9}",
            r.figure.name(),
            fmt_sig(r.seconds, 4),
            fmt_sig(unit_seconds(r), 4)
        );
    }
    let (wall, units) = (reps.iter().map(|r| r.seconds).sum(), reps.iter().map(unit_seconds).sum());
    let _ = writeln!(out, "  {:<width$}  {:>9}  {:>9}", "total", fmt_sig(wall, 4), fmt_sig(units, 4));
    out
}

fn run_figure(args: &FigureArgs) -> Result<String, ExperimentError> {
    let config = load_config(&args.run.config)?;
    let opts = figure_options(&args.run)?;
    let rep = nfloc_experiments::run_figure(args.name, &config, &opts, &args.run.out)?;
    Ok(report_line(&rep, args.run.json))
}

fn run_reproduce(args: &ReproduceArgs) -> Result<String, ExperimentError> {
    let config = load_config(&args.run.config)?;
    let opts = figure_options(&args.run)?;
    let mut out = String::new();
    let reps = nfloc_experiments::reproduce(&config, &opts, &args.run.out, |rep| {
        print!("{}", report_line(rep, args.run.json));
        use std::io::Write;
        let _ = std::io::stdout().flush();
    })?;
    if !args.run.json {
        out += &time_table(&reps);
    }
    if reps.iter().all(|r| r.complete) && !args.run.json {
        let d = args.run.out.display();
        out += &format!("wrote {d}/claims.txt, {d}/index.html and {d}/README.md\n");
    }
    Ok(out)
}

fn run_merge(args: &MergeArgs) -> Result<String, ExperimentError> {
    let reps = nfloc_experiments::merge(&args.dirs, &args.out)?;
    Ok(reps.iter().map(|r| report_line(r, false)).collect())
}

fn run_claims(args: &ClaimsArgs) -> ExitCode {
    match nfloc_experiments::check_claims(&args.dir) {
        Ok(rep) => {
            print!("{}", nfloc_experiments::claims_text(&rep));
            for p in &rep.problems {
                eprintln!("error: {p}");
            }
            if rep.problems.is_empty() { ExitCode::SUCCESS } else { ExitCode::from(1) }
        }
        Err(e) => {
            let e = ExperimentError::from(e);
            eprintln!("error: {e}");
            ExitCode::from(e.exit_code())
        }
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    // A misspelt NFLOC_SIMD would otherwise leave the native kernels in force unnoticed.
    if let Err(e) = nfloc::limits::check_simd_env() {
        eprintln!("error: {e}");
        return ExitCode::from(e.exit_code());
    }
    let result = match &cli.command {
        Command::Crb(args) => run_crb(args).map_err(ExperimentError::from),
        Command::Locate(args) => run_locate(args).map_err(ExperimentError::from),
        Command::Map(args) => run_map(args).map_err(ExperimentError::from),
        Command::Design(args) => run_design(args).map_err(ExperimentError::from),
        Command::Figure(args) => run_figure(args),
        Command::Reproduce(args) => run_reproduce(args),
        Command::Merge(args) => run_merge(args),
        Command::Claims(args) => return run_claims(args),
    };
    match result {
        Ok(out) => {
            print!("{out}");
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(e.exit_code())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn report(figure: Figure, seconds: f64, schemes: &[(&str, usize, f64)]) -> FigureReport {
        FigureReport {
            figure,
            ran: schemes.iter().map(|s| s.1).sum(),
            reused: 0,
            repaired_lines: 0,
            complete: true,
            interrupted: false,
            files: Vec::new(),
            seconds,
            schemes: schemes
                .iter()
                .map(|&(scheme, units, unit_seconds)| nfloc_experiments::SchemeTime {
                    scheme: scheme.into(),
                    units,
                    unit_seconds,
                })
                .collect(),
        }
    }

    /// The scheme lines (schemes without units left out) and the closing table: 4 significant
    /// digits, the figures' unit times are their schemes' sums, the totals the columns' sums.
    #[test]
    fn the_text_report_gives_times_per_scheme_and_per_figure() {
        let a = report(
            Figure::RmseVsM,
            1.5,
            &[("ps-focus", 3, 1.25), ("random", 0, 0.0), ("Fully digital", 3, 1.5)],
        );
        let b = report(Figure::CrbVsSnr, 0.02, &[("ps-focus", 1, 0.01)]);
        assert_eq!(
            scheme_lines(&a),
            "  ps-focus          3 units      1.250 s\n  Fully digital     3 units      1.500 s\n"
        );
        assert_eq!(
            time_table(&[a, b]),
            "time per figure (s; units: wall times of the units summed across threads):\n  figure        elapsed      units\n  rmse-vs-m       1.500      2.750\n  crb-vs-snr    0.02000    0.01000\n  total           1.520      2.760\n"
        );
    }
}
