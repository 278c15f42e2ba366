//! The accuracy/time trade-off of the number of prior samples of a robust design (docs/design.md
//! "Robust objectives"): a robust objective at Table I for a prior of σ around the true
//! positions, designed with S samples per user, each design scored by the same objective over a
//! 128-sample reference set and by the Conditional PEB at the true positions. Times are wall
//! and process CPU seconds (Linux `/proc/self/stat`; on a loaded machine the CPU time is the
//! cost of the design).
//!
//! `cargo run --release -p beamfocus --example robust_samples -- [SIGMA_M] [THREADS] [OBJECTIVE] [COUNTS]`

use beamfocus::{DesignOptions, Objective, PositionPrior, RobustContext, Setup, design_robust_at};
use fim_crb::{Bound, expected_fim};
use hybrid_array::{Combiner, Partition};
use nf_channel::Scenario;

/// User + system CPU seconds of this process (Linux; 0 elsewhere).
fn cpu_seconds() -> f64 {
    let Ok(stat) = std::fs::read_to_string("/proc/self/stat") else { return 0.0 };
    let after = stat.rsplit(')').next().unwrap_or("");
    let f: Vec<&str> = after.split_whitespace().collect();
    let ticks: f64 = f.get(11).and_then(|u| u.parse().ok()).unwrap_or(0.0)
        + f.get(12).and_then(|s| s.parse::<f64>().ok()).unwrap_or(0.0);
    ticks / 100.0
}

fn main() {
    let mut args = std::env::args().skip(1);
    let sigma: f64 = args.next().map_or(0.5, |s| s.parse().expect("SIGMA_M is a number"));
    let threads: usize = args.next().map_or(1, |s| s.parse().expect("THREADS is a number"));
    let obj = args.next().map_or(Objective::RobustMeanPeb(beamfocus::DesignBound::Conditional), |s| {
        Objective::from_name(&s).expect("OBJECTIVE")
    });
    let counts: Vec<usize> = args
        .next()
        .map_or_else(|| vec![4, 8, 16, 32], |s| s.split(',').map(|c| c.parse().expect("COUNTS")).collect());
    rayon::ThreadPoolBuilder::new().num_threads(threads).build_global().expect("thread pool");
    let sc = Scenario::table_i();
    let p = Partition::new(256, 8, 16).unwrap();
    let setup = Setup::new(sc.clone(), p, 5e-9).unwrap();
    let prior = PositionPrior::isotropic(sc.users().to_vec(), sigma).unwrap();
    let nv = nf_channel::signal::noise_variances(&sc.band().frequencies_hz(), sc.users(), sc.snr());
    let reference =
        RobustContext::new(sc.ula(), sc.band(), p, 5e-9, &prior, 128, &nv, sc.snapshots(), obj).unwrap();
    println!("{obj}, prior sigma {sigma:.3} m, Table I (SNR {:.1} dB), {threads} thread(s)", sc.snr().db());
    println!(
        "{:>8} {:>12} {:>14} {:>16} {:>7} {:>8} {:>8}",
        "samples", "value[m]", "ref value[m]", "true-pos PEB[m]", "rounds", "wall[s]", "cpu[s]"
    );
    for count in counts {
        let c0 = cpu_seconds();
        let d = design_robust_at(&setup, 5e-9, &prior, count, obj, &DesignOptions::default(), &[]).unwrap();
        let cpu = cpu_seconds() - c0;
        let r = reference.value(&d.analog).unwrap();
        let comb = Combiner::new(&d.analog, sc.band());
        let peb = expected_fim(&sc, &comb, Bound::Conditional).and_then(|f| f.peb()).unwrap().total_m;
        println!(
            "{:>8} {:>12.4e} {:>14.4e} {:>16.4e} {:>7} {:>8.3} {:>8.3}",
            count,
            d.info.value(),
            r,
            peb,
            d.info.values.len() - 1,
            d.info.seconds,
            cpu
        );
    }
}
