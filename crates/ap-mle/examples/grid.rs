//! Times the single-user likelihood on the numpy peer's 200 × 200 grid (Table I, ps-focus on
//! user 0, R from one synthesis at −10 dB): `cargo run --release -p ap-mle --example grid`.

use ap_mle::{likelihood_map, synthesize};
use hybrid_array::{Combiner, Partition, presets};
use nf_channel::{Polar, Scenario, trial_rng};

fn main() {
    let sc = Scenario::table_i();
    let part = Partition::new(256, 8, 16).unwrap();
    let a = presets::ps_focus(sc.ula(), sc.band(), part, 5e-9, sc.users()[0]).unwrap();
    let q = Combiner::new(&a, sc.band());
    let obs = synthesize(&sc, &q, &mut trial_rng(1, 0));
    let (lo, hi) = (std::f64::consts::PI / 6.0, std::f64::consts::PI / 2.5);
    let pts: Vec<Polar> = (0..200)
        .flat_map(|i| {
            (0..200).map(move |j| Polar::new(6.0 + 4.0 * i as f64 / 199.0, lo + (hi - lo) * j as f64 / 199.0))
        })
        .collect();
    let mut times = Vec::new();
    let mut best = (f64::NEG_INFINITY, 0);
    for _ in 0..5 {
        let t = std::time::Instant::now();
        let v = likelihood_map(sc.ula(), &q, &obs, &pts);
        times.push(t.elapsed().as_secs_f64());
        best = v.iter().enumerate().fold(best, |b, (i, &x)| if x > b.0 { (x, i) } else { b });
    }
    times.sort_by(f64::total_cmp);
    println!(
        "{{\"loglik_grid_s\": {}, \"argmax\": [{}, {}]}}",
        times[2], pts[best.1].range_m, pts[best.1].angle_rad
    );
}
