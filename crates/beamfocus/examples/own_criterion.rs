//! Each objective's own criterion at its design and at the paper's design (Table I, −10 dB).
//!
//! `cargo run --release -p beamfocus --example own_criterion`

use beamfocus::{DesignContext, DesignOptions, Objective, Scheme, build_scheme};
use hybrid_array::Partition;
use nf_channel::{Scenario, Snr};

/// The [`beamfocus::Setup`] of a scenario, partition and `t_max`.
fn setup(sc: &nf_channel::Scenario, p: hybrid_array::Partition, t_max_s: f64) -> beamfocus::Setup {
    beamfocus::Setup::new(sc.clone(), p, t_max_s).expect("a valid setup")
}

fn main() {
    let sc = Scenario::table_i().with_snr(Snr::from_db(-10.0).unwrap());
    let p = Partition::new(256, 8, 16).unwrap();
    let o = DesignOptions::default();
    let ctx =
        DesignContext::new(sc.ula(), sc.band(), p, 5e-9, sc.users(), &sc.noise_variances(), sc.snapshots())
            .unwrap();
    let paper = build_scheme(&Scheme::Optimal, &setup(&sc, p, 5e-9), Objective::Paper, &o).unwrap().analog;
    println!("{:<18} {:>16} {:>16} {:>8}", "objective", "own design", "paper design", "ratio");
    for obj in Objective::ALL {
        let d = build_scheme(&Scheme::Optimal, &setup(&sc, p, 5e-9), obj, &o).unwrap().analog;
        let (a, b) = (ctx.value(obj, &d).unwrap(), ctx.value(obj, &paper).unwrap());
        let ratio = if obj.maximise() { a / b } else { b / a };
        println!("{:<18} {:>16.6e} {:>16.6e} {:>8.4}", obj.name(), a, b, ratio);
    }
}
