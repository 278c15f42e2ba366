//! Criterion benches of ap-mle at Table I:
//! - `trial/ps-focus_k2`: one Monte Carlo trial (synthesis + Algorithm 1, K = 2, default region);
//! - `trial/pilot-clock_k2`, `trial/pilot-gain_k2`: the same trial with the pilot estimators after
//!   Algorithm 1 (synthesis keeping the pilots + Algorithm 1 + the pilot stage, docs/model.md §11);
//! - `trial/fully-digital_k2`: the same with the fully digital array (`N_d = N = 256`, `Q_m = I`);
//! - `trial_part/{synthesize,localize}_{ps-focus,fully-digital}`: the two halves of those trials
//!   (synthesis alone; Algorithm 1 alone on the observation of trial 1);
//! - `planar/ps-focus_k2/ura_c`: one planar Monte Carlo trial at URA-C (docs/model.md §10:
//!   128 × 8, 16 chains of 8 TTDs, ps-focus on user 0, 30 dB): 3-D synthesis + the planar
//!   Algorithm 1 (`ap_mle::planar`), K = 2, default region;
//! - `loglik_grid/200x200`: the single-user likelihood on the numpy peer's 200 × 200 grid
//!   (`d ∈ [6, 10] m`, `θ ∈ [π/6, π/2.5]`, ps-focus on user 0, R from one synthesis at −10 dB).

use ap_mle::pilot::{PilotLocalizer, PilotModel, PilotParams, synthesize_trial};
use ap_mle::{ApParams, Localizer, SearchRegion, likelihood_map, synthesize};
use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use hybrid_array::{AnalogConfig, Combiner, Partition, presets};
use nf_channel::{Polar, Scenario, trial_rng};

fn benches(c: &mut Criterion) {
    let sc = Scenario::table_i();
    let part = Partition::new(256, 8, 16).unwrap();
    let a = presets::ps_focus(sc.ula(), sc.band(), part, 5e-9, sc.users()[0]).unwrap();
    let q = Combiner::new(&a, sc.band());
    let region = SearchRegion::default_for(sc.ula(), sc.band());
    let mut g = c.benchmark_group("trial");
    g.sample_size(20);
    let mut loc = Localizer::new(sc.ula(), &q, ApParams::default()).unwrap();
    let mut t = 0u64;
    g.bench_function(BenchmarkId::new("ps-focus_k2", "table_i"), |b| {
        b.iter(|| {
            t += 1;
            let obs = synthesize(&sc, &q, &mut trial_rng(1, t));
            loc.localize(sc.ula(), &q, &obs, 2, &region).unwrap().0
        })
    });
    let mut ploc = PilotLocalizer::new(&q, PilotParams::default()).unwrap();
    for model in [PilotModel::Clock, PilotModel::Gain] {
        let mut t = 0u64;
        g.bench_function(BenchmarkId::new(format!("{}_k2", model.name()), "table_i"), |b| {
            b.iter(|| {
                t += 1;
                let tr = synthesize_trial(&sc, &q, &mut trial_rng(1, t)).unwrap();
                let (start, _) = loc.localize(sc.ula(), &q, &tr.observation, 2, &region).unwrap();
                ploc.localize(sc.ula(), &q, &tr.data, &start, &region, model).unwrap()
            })
        });
    }
    let digital = Combiner::new(&AnalogConfig::fully_digital(256).unwrap(), sc.band());
    let mut loc_d = Localizer::new(sc.ula(), &digital, ApParams::default()).unwrap();
    let mut t = 0u64;
    g.bench_function(BenchmarkId::new("fully-digital_k2", "table_i"), |b| {
        b.iter(|| {
            t += 1;
            let obs = synthesize(&sc, &digital, &mut trial_rng(1, t));
            loc_d.localize(sc.ula(), &digital, &obs, 2, &region).unwrap().0
        })
    });
    g.finish();

    // The two halves of a trial, for the profile of docs/decisions.md: synthesis alone, and
    // Algorithm 1 alone on one fixed observation.
    let mut g = c.benchmark_group("trial_part");
    g.sample_size(10);
    for (name, comb) in [("ps-focus", &q), ("fully-digital", &digital)] {
        let mut t = 0u64;
        g.bench_function(BenchmarkId::new(format!("synthesize_{name}"), "table_i"), |b| {
            b.iter(|| {
                t += 1;
                synthesize(&sc, comb, &mut trial_rng(1, t))
            })
        });
        let obs = synthesize(&sc, comb, &mut trial_rng(1, 1));
        let mut l = Localizer::new(sc.ula(), comb, ApParams::default()).unwrap();
        g.bench_function(BenchmarkId::new(format!("localize_{name}"), "table_i"), |b| {
            b.iter(|| l.localize(sc.ula(), comb, &obs, 2, &region).unwrap().0)
        });
    }
    g.finish();

    planar(c);

    let obs = synthesize(&sc, &q, &mut trial_rng(1, 0));
    let pts: Vec<Polar> = (0..200)
        .flat_map(|i| {
            let d = 6.0 + 4.0 * i as f64 / 199.0;
            (0..200).map(move |j| {
                let th = std::f64::consts::PI / 6.0
                    + (std::f64::consts::PI / 2.5 - std::f64::consts::PI / 6.0) * j as f64 / 199.0;
                Polar::new(d, th)
            })
        })
        .collect();
    let mut g = c.benchmark_group("loglik_grid");
    g.sample_size(10);
    g.bench_with_input(BenchmarkId::new("exact", "200x200"), &pts, |b, p| {
        b.iter(|| likelihood_map(sc.ula(), &q, &obs, p))
    });
    g.finish();
}

fn planar(c: &mut Criterion) {
    use ap_mle::planar::{PlanarLocalizer, PlanarRegion, synthesize_planar};
    let sc = nf_channel::PlanarScenario::ura_c().with_snr(nf_channel::Snr::from_db(30.0).unwrap());
    let part = Partition::new(1024, 16, 8).unwrap();
    let a = hybrid_array::planar::ps_focus_planar(sc.ura(), sc.band(), part, 5e-9, sc.users()[0]).unwrap();
    let q = Combiner::new(&a, sc.band());
    let region = PlanarRegion::default_for(sc.ura(), sc.band());
    let mut loc = PlanarLocalizer::new(sc.ura(), &q, ApParams::default()).unwrap();
    let mut g = c.benchmark_group("planar");
    g.sample_size(10);
    let mut t = 0u64;
    g.bench_function(BenchmarkId::new("ps-focus_k2", "ura_c"), |b| {
        b.iter(|| {
            t += 1;
            let obs = synthesize_planar(&sc, &q, &mut trial_rng(1, t));
            loc.localize(sc.ura(), &q, &obs, 2, &region).unwrap().0
        })
    });
    g.finish();
}

criterion_group!(estimation, benches);
criterion_main!(estimation);
