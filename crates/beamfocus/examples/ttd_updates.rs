//! Which TTD update wins: the optimal design at Table I for every objective with each TTD update,
//! from the same starts; final value, rounds, whether it converged, and time.
//!
//! `cargo run --release -p beamfocus --example ttd_updates`

use beamfocus::{DesignContext, DesignOptions, Objective, TtdUpdate, default_starts, design_best_of};
use hybrid_array::Partition;
use nf_channel::{Scenario, Snr};

fn main() {
    let sc = Scenario::table_i().with_snr(Snr::from_db(-10.0).unwrap());
    let p = Partition::new(256, 8, 16).unwrap();
    let ctx =
        DesignContext::new(sc.ula(), sc.band(), p, 5e-9, sc.users(), &sc.noise_variances(), sc.snapshots())
            .unwrap();
    println!(
        "{:<18} {:<16} {:>14} {:>7} {:>9} {:>8} {:>8}",
        "objective", "ttd update", "value", "rounds", "converged", "ttd s", "total s"
    );
    for obj in Objective::ALL {
        let starts = default_starts(sc.ula(), &ctx, obj).unwrap();
        for ttd in [TtdUpdate::DelayAndPhase, TtdUpdate::DelayOnly, TtdUpdate::Gradient] {
            let o = DesignOptions { ttd_update: ttd, ..Default::default() };
            let d = design_best_of(&ctx, obj, &o, &starts).unwrap();
            println!(
                "{:<18} {:<16} {:>14.8e} {:>7} {:>9} {:>8.3} {:>8.3}",
                obj.name(),
                ttd.name(),
                d.info.value(),
                d.info.values.len() - 1,
                d.info.converged,
                d.info.ttd_seconds,
                d.info.seconds
            );
        }
    }
}
