//! Each objective's own criterion at its design and at the paper's design (Table I, −10 dB).
//!
//! `cargo run --release -p beamfocus --example own_criterion`

use beamfocus::{DesignContext, DesignOptions, Objective, Scheme, build_scheme};
use hybrid_array::Partition;
use nf_channel::{Scenario, Snr};

fn main() {
    let sc = Scenario::table_i().with_snr(Snr::from_db(-10.0).unwrap());
    let p = Partition::new(256, 8, 16).unwrap();
    let o = DesignOptions::default();
    let ctx =
        DesignContext::new(sc.ula(), sc.band(), p, 5e-9, sc.users(), &sc.noise_variances(), sc.snapshots())
            .unwrap();
    let paper = build_scheme(&Scheme::Optimal, &sc, p, 5e-9, Objective::Paper, &o).unwrap().analog;
    println!("{:<18} {:>16} {:>16} {:>8}", "objective", "own design", "paper design", "ratio");
    for obj in Objective::ALL {
        let d = build_scheme(&Scheme::Optimal, &sc, p, 5e-9, obj, &o).unwrap().analog;
        let (a, b) = (ctx.value(obj, &d).unwrap(), ctx.value(obj, &paper).unwrap());
        let ratio = if obj.maximise() { a / b } else { b / a };
        println!("{:<18} {:>16.6e} {:>16.6e} {:>8.4}", obj.name(), a, b, ratio);
    }
}
