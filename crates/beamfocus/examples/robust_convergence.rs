//! The convergence table of Algorithm 2 with robust designs (issue 17; docs/design.md "Robust
//! objectives"): RMSE per iteration at Table I and −5 dB for the paper's Alternating, the
//! peb-conditional Alternating, the robust (robust-mean-peb-conditional) Alternating from σ = 0, 0.5,
//! 1 m and from a random start, and the fixed Optimal (paper objective), peb-conditional at the
//! true positions and Random settings. Trial `t` of every scheme draws from `trial_rng(seed, t)`.
//!
//! `cargo run --release -p beamfocus --example robust_convergence -- TRIALS FIXED_TRIALS [SCHEMES]
//! [FIRST_TRIAL] [ERRORS_CSV]` (SCHEMES: comma-separated subset of paper,peb,r0,r05,r1,rrandom,fixed;
//! default all). The Alternating schemes run trials `FIRST_TRIAL..FIRST_TRIAL + TRIALS` (default
//! first trial 0), so batches with disjoint ranges are independent and can be pooled; ERRORS_CSV,
//! if given, receives every trial's error per iteration and user (`scheme,trial,iteration,user,error_m`).

use ap_mle::montecarlo::McParams;
use beamfocus::{
    AlternatingParams, AlternatingStart, DesignOptions, Objective, Scheme, Setup, alternating_monte_carlo,
    build_scheme, rmse_per_iteration,
};
use hybrid_array::Partition;
use nf_channel::{Scenario, Snr};
use std::io::Write;

const SEED: u64 = 2026;
const ITERATIONS: usize = 5;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let trials: usize = args.next().map_or(Ok(40), |s| s.parse().map_err(|e| format!("TRIALS: {e}")))?;
    let fixed_trials: usize =
        args.next().map_or(Ok(500), |s| s.parse().map_err(|e| format!("FIXED_TRIALS: {e}")))?;
    let which: Vec<String> = args
        .next()
        .unwrap_or_else(|| "paper,peb,r0,r05,r1,rrandom,fixed".into())
        .split(',')
        .map(str::to_owned)
        .collect();
    let first: usize = args.next().map_or(Ok(0), |s| s.parse().map_err(|e| format!("FIRST_TRIAL: {e}")))?;
    let mut csv = match args.next() {
        Some(path) => {
            let mut f =
                std::io::BufWriter::new(std::fs::File::create(&path).map_err(|e| format!("{path}: {e}"))?);
            writeln!(f, "scheme,trial,iteration,user,error_m")?;
            Some(f)
        }
        None => None,
    };
    let sc = Scenario::table_i().with_snr(Snr::from_db(-5.0)?);
    let setup = Setup::new(sc.clone(), Partition::new(256, 8, 16)?, 5e-9)?;
    let robust = Objective::RobustMeanPeb(beamfocus::DesignBound::Conditional);
    let alt = |objective: Objective, start: AlternatingStart| AlternatingParams {
        iterations: ITERATIONS,
        objective,
        start,
        ..Default::default()
    };
    let schemes: Vec<(&str, &str, AlternatingParams)> = vec![
        ("paper", "paper Alternating (random start)", alt(Objective::Paper, AlternatingStart::Random)),
        (
            "peb",
            "peb-conditional Alternating (random start)",
            alt(Objective::PebConditional, AlternatingStart::Random),
        ),
        ("r0", "robust Alternating, sigma 0 m", alt(robust, AlternatingStart::Prior { sigma_m: 0.0 })),
        ("r05", "robust Alternating, sigma 0.5 m", alt(robust, AlternatingStart::Prior { sigma_m: 0.5 })),
        ("r1", "robust Alternating, sigma 1 m", alt(robust, AlternatingStart::Prior { sigma_m: 1.0 })),
        ("rrandom", "robust Alternating, random start", alt(robust, AlternatingStart::Random)),
    ];
    println!(
        "Table I, SNR {:.1} dB, seed {SEED}; Alternating: trials {first}..{}, fixed settings: {fixed_trials} trials",
        sc.snr().db(),
        first + trials
    );
    for w in &which {
        let Some((key, name, params)) = schemes.iter().find(|s| s.0 == w) else { continue };
        let t0 = std::time::Instant::now();
        let runs = alternating_monte_carlo(&setup, params, first..first + trials, SEED)?;
        let rmse = rmse_per_iteration(&runs)?;
        if let Some(f) = csv.as_mut() {
            for (t, run) in (first..).zip(&runs) {
                for row in run {
                    for (k, e) in row.errors_m.iter().enumerate() {
                        writeln!(f, "{key},{t},{},{k},{e:.9e}", row.iteration)?;
                    }
                }
            }
            f.flush()?;
        }
        let cells: Vec<String> = rmse.iter().map(|r| format!("{r:.4e}")).collect();
        println!(
            "{key:<8} {name:<44} RMSE[m] per iteration 0..{ITERATIONS}: {}  ({:.0} s)",
            cells.join(" "),
            t0.elapsed().as_secs_f64()
        );
    }
    for _ in which.iter().filter(|w| *w == "fixed") {
        let opts = DesignOptions::default();
        let fixed = [
            ("optimal", Scheme::Optimal, Objective::Paper),
            ("peb-true", Scheme::Optimal, Objective::PebConditional),
            ("random", Scheme::Random { seed: SEED }, Objective::Paper),
        ];
        for (name, scheme, obj) in fixed {
            let d = build_scheme(&scheme, &setup, obj, &opts)?;
            let mc = McParams { trials: fixed_trials, seed: SEED, ..Default::default() };
            let s = ap_mle::montecarlo::run(&sc, &d.analog, &mc)?;
            println!(
                "{name:<8} {:<44} RMSE {:.4e} m, Conditional PEB (user mean) {:.4e} m",
                format!("{} ({})", scheme.name(), obj.name()),
                s.rmse_m,
                s.peb_conditional_m
            );
        }
    }
    Ok(())
}
