//! The accuracy/time trade-off of the number of prior samples of a robust design (docs/design.md
//! "Robust objectives"): `robust-peb-conditional` at Table I for a prior of σ around the true
//! positions, designed with S samples per user, each design scored by the same objective over a
//! 256-sample reference set and by the Conditional PEB at the true positions.
//!
//! `cargo run --release -p beamfocus --example robust_samples -- [SIGMA_M] [THREADS]`

use beamfocus::{DesignOptions, Objective, PositionPrior, RobustContext, Setup, design_robust_at};
use fim_crb::{Bound, expected_fim};
use hybrid_array::{Combiner, Partition};
use nf_channel::Scenario;

fn main() {
    let mut args = std::env::args().skip(1);
    let sigma: f64 = args.next().map_or(0.5, |s| s.parse().expect("SIGMA_M is a number"));
    let threads: usize = args.next().map_or(1, |s| s.parse().expect("THREADS is a number"));
    rayon::ThreadPoolBuilder::new().num_threads(threads).build_global().expect("thread pool");
    let sc = Scenario::table_i();
    let p = Partition::new(256, 8, 16).unwrap();
    let setup = Setup::new(sc.clone(), p, 5e-9).unwrap();
    let obj = Objective::RobustPeb(Bound::Conditional);
    let prior = PositionPrior::isotropic(sc.users().to_vec(), sigma).unwrap();
    let nv = nf_channel::signal::noise_variances(&sc.band().frequencies_hz(), sc.users(), sc.snr());
    let reference =
        RobustContext::new(sc.ula(), sc.band(), p, 5e-9, &prior, 256, &nv, sc.snapshots(), obj).unwrap();
    println!(
        "robust-peb-conditional, prior sigma {sigma:.3} m, Table I (SNR {:.1} dB), {threads} thread(s)",
        sc.snr().db()
    );
    println!(
        "{:>8} {:>14} {:>16} {:>18} {:>7} {:>9}",
        "samples", "value[m]", "ref value[m]", "true-pos PEB[m]", "rounds", "time[s]"
    );
    for count in [4, 8, 16, 32, 64] {
        let d = design_robust_at(&setup, 5e-9, &prior, count, obj, &DesignOptions::default(), &[]).unwrap();
        let r = reference.value(&d.analog).unwrap();
        let comb = Combiner::new(&d.analog, sc.band());
        let peb = expected_fim(&sc, &comb, Bound::Conditional).and_then(|f| f.peb()).unwrap().total_m;
        println!(
            "{:>8} {:>14.4e} {:>16.4e} {:>18.4e} {:>7} {:>9.3}",
            count,
            d.info.value(),
            r,
            peb,
            d.info.values.len() - 1,
            d.info.seconds
        );
    }
}
