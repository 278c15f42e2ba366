//! The `nfloc` command-line interface.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args, Parser, Subcommand};
use nfloc::analog::{AnalogFile, AnalogPreset, preset};
use nfloc::crb::{BoundSeries, crb_rows, crb_table};
use nfloc::limits::{Limits, Workload};
use nfloc::{Config, NflocError};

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
    /// Position error bounds (KnownPilot, Conditional, paper-style) of a scenario.
    Crb(CrbArgs),
    /// Monte Carlo of maximum-likelihood localisation (Algorithm 1) against both bounds.
    Locate(LocateArgs),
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
    #[arg(value_enum)]
    name: nfloc::figure::Figure,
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
    /// The design objective: paper, trace-known, trace-conditional, peb-known, peb-conditional,
    /// or one of a position prior (with --prior-sigma): robust-peb-known, robust-peb-conditional,
    /// robust-mean-peb-known, robust-mean-peb-conditional, robust-worst-peb-known,
    /// robust-worst-peb-conditional.
    #[arg(long, default_value = "paper")]
    objective: String,
    /// Where the users are assumed to be: `true` (the scenario's positions) or `X,Y;X,Y` (metres).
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
    #[arg(long, default_value = "delay-and-phase")]
    ttd_update: String,
    /// Largest number of PS + TTD rounds.
    #[arg(long, default_value_t = 30)]
    max_rounds: usize,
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
    #[arg(long, value_enum, default_value = "unit", conflicts_with = "analog_file")]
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
    /// Comma-separated bounds: known-pilot, conditional, paper-style.
    #[arg(long, default_value = "known-pilot,conditional")]
    bound: String,
    /// One JSON object per line for each (SNR, bound).
    #[arg(long)]
    json: bool,
    /// Print the full configuration (defaults merged with --config) as TOML and exit.
    #[arg(long)]
    print_config: bool,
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
        return config.to_toml();
    }
    let bounds = BoundSeries::parse_list(&args.bound)?;
    let snrs = if s.snr_db.is_empty() { vec![config.signal.snr_db] } else { s.snr_db.clone() };
    config.check_limits(&Workload::Bounds { rows: bounds.len() * snrs.len() }, &Limits::from_env()?)?;
    let setup = config.setup()?;
    let analog = match &s.analog_file {
        Some(path) => AnalogFile::load(path, &setup)?,
        None => preset(&setup, s.analog, s.focus_user, s.seed)?,
    };
    let rows = crb_rows(&setup, &analog, &bounds, &snrs)?;
    Ok(if args.json {
        rows.iter().map(|r| r.to_json().to_string() + "\n").collect()
    } else {
        crb_table(&rows)
    })
}

fn run_locate(args: &LocateArgs) -> Result<String, NflocError> {
    let s = &args.scenario;
    let config = load_config(&s.config)?;
    if args.trials == 0 {
        return Err(NflocError::InvalidArgument { name: "--trials", message: "must be at least 1".into() });
    }
    if args.threads == Some(0) {
        return Err(NflocError::InvalidArgument { name: "--threads", message: "must be at least 1".into() });
    }
    let snrs = if s.snr_db.is_empty() { vec![config.signal.snr_db] } else { s.snr_db.clone() };
    let work = Workload::Locate { snrs: snrs.len(), trials: args.trials, threads: args.threads };
    config.check_limits(&work, &Limits::from_env()?)?;
    let setup = config.setup()?;
    let analog = match &s.analog_file {
        Some(path) => AnalogFile::load(path, &setup)?,
        None => preset(&setup, s.analog, s.focus_user, s.seed)?,
    };
    for &x in &snrs {
        nf_channel::Snr::from_db(x)?;
    }
    let (k, nd) = (setup.scenario.users().len(), analog.partition().rf_chains());
    if k >= nd {
        return Err(ap_mle::MleError::TooManyUsers { users: k, rf_chains: nd }.into());
    }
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

fn run_design(args: &DesignArgs) -> Result<String, NflocError> {
    use nfloc::design::{DesignPositions, DesignRequest, design, parse_ttd_update, write_atomic};
    let config = load_config(&args.config)?;
    config.check_limits(&Workload::Design { rounds: args.max_rounds }, &Limits::from_env()?)?;
    let setup = config.setup()?;
    let objective =
        beamfocus::Objective::from_name(&args.objective).ok_or_else(|| NflocError::InvalidArgument {
            name: "--objective",
            message: format!(
                "unknown {:?}; expected one of {}",
                args.objective,
                beamfocus::Objective::ALL
                    .into_iter()
                    .chain(beamfocus::Objective::ROBUST)
                    .map(|o| o.name())
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        })?;
    if args.max_rounds == 0 {
        return Err(NflocError::InvalidArgument {
            name: "--max-rounds",
            message: "must be at least 1".into(),
        });
    }
    let req = DesignRequest {
        objective,
        at: DesignPositions::parse(&args.at)?,
        t_max_s: args.t_max,
        prior_sigma_m: args.prior_sigma,
        prior_samples: args.prior_samples,
        perturb_sigma_m: args.perturb_sigma,
        seed: args.seed,
        options: beamfocus::DesignOptions {
            ttd_update: parse_ttd_update(&args.ttd_update)?,
            max_alternations: args.max_rounds,
            ..Default::default()
        },
    };
    let (_, file) = design(&setup, &req)?;
    let text = serde_json::to_string_pretty(&file).map_err(|e| NflocError::Output(e.to_string()))? + "\n";
    write_atomic(&args.out, &text)?;
    let m = &file.metadata;
    Ok(if args.json {
        serde_json::Value::Object(m.clone()).to_string() + "\n"
    } else {
        let b = &m["bounds_at_true_positions"];
        let sig =
            |v: &serde_json::Value| v.as_f64().map_or_else(|| "n/a".to_string(), nfloc::limits::format_sig);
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
             at the true positions, SNR {} dB: KnownPilot PEB {} m, Conditional PEB {} m (total)\n",
            args.out.display(),
            m["scheme"].as_str().unwrap_or(""),
            sig(&m["value"]),
            m["rounds"],
            if m["converged"] == serde_json::Value::Bool(true) { "converged" } else { "round limit" },
            m["design_seconds"].as_f64().unwrap_or(f64::NAN),
            m["snr_db"],
            sig(&b["peb_known_pilot_m"]),
            sig(&b["peb_conditional_m"]),
        )
    })
}

fn figure_options(r: &RunArgs) -> Result<nfloc::figure::FigureOptions, NflocError> {
    if r.threads == Some(0) {
        return Err(NflocError::InvalidArgument { name: "--threads", message: "must be at least 1".into() });
    }
    Ok(nfloc::figure::FigureOptions {
        trials: r.trials,
        quick: r.quick,
        seed: r.seed,
        threads: r.threads,
        shard: r.shard.as_deref().map(nfloc::figure::parse_shard).transpose()?,
        resume: r.resume,
        repair: r.repair,
        progress: !r.json,
    })
}

/// ", 2 damaged lines dropped" after a `--repair`, else nothing.
fn repaired(rep: &nfloc::figure::FigureReport) -> String {
    match rep.repaired_lines {
        0 => String::new(),
        1 => ", 1 damaged line dropped".into(),
        n => format!(", {n} damaged lines dropped"),
    }
}

fn report_line(rep: &nfloc::figure::FigureReport, json: bool) -> String {
    if json {
        serde_json::json!({
            "figure": rep.figure.name(),
            "ran_units": rep.ran,
            "reused_units": rep.reused,
            "repaired_lines": rep.repaired_lines,
            "complete": rep.complete,
            "files": rep.files.iter().map(|f| f.display().to_string()).collect::<Vec<_>>(),
            "seconds": rep.seconds,
        })
        .to_string()
            + "\n"
    } else if rep.complete {
        format!(
            "{}: {} units run, {} reused{}, {:.1} s -> {}\n",
            rep.figure.name(),
            rep.ran,
            rep.reused,
            repaired(rep),
            rep.seconds,
            rep.files.iter().map(|f| f.display().to_string()).collect::<Vec<_>>().join(", ")
        )
    } else {
        format!(
            "{}: shard done ({} units run, {} reused{}, {:.1} s); combine the shards with `nfloc merge`\n",
            rep.figure.name(),
            rep.ran,
            rep.reused,
            repaired(rep),
            rep.seconds
        )
    }
}

fn run_figure(args: &FigureArgs) -> Result<String, NflocError> {
    let config = load_config(&args.run.config)?;
    let opts = figure_options(&args.run)?;
    let rep = nfloc::figure::run_figure(args.name, &config, &opts, &args.run.out)?;
    Ok(report_line(&rep, args.run.json))
}

fn run_reproduce(args: &ReproduceArgs) -> Result<String, NflocError> {
    let config = load_config(&args.run.config)?;
    let opts = figure_options(&args.run)?;
    let mut out = String::new();
    let reps = nfloc::figure::reproduce(&config, &opts, &args.run.out, |rep| {
        print!("{}", report_line(rep, args.run.json));
        use std::io::Write;
        let _ = std::io::stdout().flush();
    })?;
    if reps.iter().all(|r| r.complete) && !args.run.json {
        let d = args.run.out.display();
        out += &format!("wrote {d}/claims.txt, {d}/index.html and {d}/README.md\n");
    }
    Ok(out)
}

fn run_merge(args: &MergeArgs) -> Result<String, NflocError> {
    let reps = nfloc::figure::merge(&args.dirs, &args.out)?;
    Ok(reps.iter().map(|r| report_line(r, false)).collect())
}

fn run_claims(args: &ClaimsArgs) -> ExitCode {
    match nfloc::figure::check_claims(&args.dir) {
        Ok(rep) => {
            print!("{}", nfloc::figure::claims_text(&rep));
            for p in &rep.problems {
                eprintln!("error: {p}");
            }
            if rep.problems.is_empty() { ExitCode::SUCCESS } else { ExitCode::from(1) }
        }
        Err(e) => {
            let e = NflocError::from(e);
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
        Command::Crb(args) => run_crb(args),
        Command::Locate(args) => run_locate(args),
        Command::Design(args) => run_design(args),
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
