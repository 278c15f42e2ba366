//! Designs for quantised hardware at Table I (docs/model.md §12): the objective and the total
//! Conditional PEB (−10 dB, expected pilots) of "continuous design, then round" against the
//! grid-aware design, for every phase-bit count and delay step of the table, plus the
//! phase-only (`t_max = 0`) designs per bit count; with the grid stage's time.
//!
//! `cargo run --release -p beamfocus --example quantised [objective ...]` (default:
//! `peb-conditional paper`).

use beamfocus::{
    DesignContext, DesignOptions, GridMethod, GridOptions, Objective, default_starts, design_best_of,
    design_on_grid,
};
use hybrid_array::{Partition, Quantisation};
use nf_channel::Scenario;

/// Four significant digits in scientific notation.
fn sig(x: f64) -> String {
    format!("{x:.3e}")
}

fn context(sc: &Scenario, p: Partition, t_max: f64) -> DesignContext {
    DesignContext::new(sc.ula(), sc.band(), p, t_max, sc.users(), &sc.noise_variances(), sc.snapshots())
        .expect("Table I context")
}

fn main() {
    let names: Vec<String> = std::env::args().skip(1).collect();
    let objectives: Vec<Objective> = if names.is_empty() {
        vec![Objective::PebConditional, Objective::Paper]
    } else {
        names.iter().map(|n| Objective::from_name(n).expect("an objective name")).collect()
    };
    let sc = Scenario::table_i();
    let p = Partition::new(256, 8, 16).unwrap();
    let opts = DesignOptions::default();
    let grid = GridOptions::default();
    for obj in objectives {
        for (label, t_max, steps) in
            [("hybrid, t_max 5 ns", 5e-9, vec![0.0, 1e-12, 10e-12, 100e-12]), ("PS-only", 0.0, vec![0.0])]
        {
            let ctx = context(&sc, p, t_max);
            let t0 = std::time::Instant::now();
            let starts = default_starts(sc.ula(), &ctx, obj).unwrap();
            let cont = design_best_of(&ctx, obj, &opts, &starts).unwrap();
            let cont_s = t0.elapsed().as_secs_f64();
            let cont_peb = ctx.value(Objective::PebConditional, &cont.analog).unwrap();
            println!(
                "\n{obj} ({label}), objective in {}: continuous {} (Conditional PEB {} m), {:.3} s",
                obj.unit(),
                sig(cont.info.value()),
                sig(cont_peb),
                cont_s
            );
            println!(
                "{:>5} {:>10} {:>12} {:>12} {:>12} {:>12} {:>9} {:>7} {:>7} {:>8}",
                "bits",
                "step[ps]",
                "obj round",
                "obj grid",
                "PEB round[m]",
                "PEB grid[m]",
                "PEB gain",
                "sweeps",
                "grid s",
                "total s"
            );
            for bits in [1u32, 2, 3, 4, 5, 6] {
                for &step in &steps {
                    if bits > 4 && step > 0.0 {
                        continue;
                    }
                    let q = Quantisation::new(bits, step).unwrap();
                    let r = design_on_grid(&ctx, obj, &q, GridMethod::RoundOnly, &grid, &opts, cont.clone())
                        .unwrap();
                    let g = design_on_grid(
                        &ctx,
                        obj,
                        &q,
                        GridMethod::CoordinateAscent,
                        &grid,
                        &opts,
                        cont.clone(),
                    )
                    .unwrap();
                    assert_eq!(q.check(&g.analog), Ok(()));
                    let pr = ctx.value(Objective::PebConditional, &r.analog).unwrap_or(f64::INFINITY);
                    let pg = ctx.value(Objective::PebConditional, &g.analog).unwrap_or(f64::INFINITY);
                    println!(
                        "{:>5} {:>10} {:>12} {:>12} {:>12} {:>12} {:>8.1}% {:>7} {:>7.3} {:>8.3}",
                        bits,
                        if step == 0.0 { "cont".to_string() } else { format!("{}", step * 1e12) },
                        sig(r.info.value()),
                        sig(g.info.value()),
                        sig(pr),
                        sig(pg),
                        100.0 * (pr - pg) / pr,
                        g.info.values.len() - 1,
                        g.info.seconds,
                        cont_s + g.info.seconds,
                    );
                }
            }
        }
    }
}
