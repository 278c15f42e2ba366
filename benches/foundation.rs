//! Criterion benches of the foundation layers at Table I:
//! - `fim_peb/{known-pilot,conditional}`: FIM + PEB for K = 2;
//! - `peb_map/fast_200x200`: the K = 1 PEB map of the paper's heatmap grid (parallel);
//! - `peb_map/{fast,naive}_20x20`: fast path vs the straightforward version (dense Q_m,
//!   allocation per point) on the same 400 points, for the ratio;
//! - `combiner/apply_L256_M12`: Q_m applied to 256 snapshots on 12 subcarriers.

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use faer::{Mat, c64};
use fim_crb::{Bound, NoiseReference, expected_fim, single_user_peb_map};
use hybrid_array::{Combiner, Partition, presets};
use nf_channel::{Cartesian, Polar, Scenario};
use nfloc_suite::oracle::naive_single_user_peb;

fn grid(n: usize, step: f64) -> Vec<Cartesian> {
    // Cell centres x = 0.05.., y = -9.95.. (as the numpy peer), subsampled by `step` cells.
    let mut v = Vec::with_capacity(n * n);
    for i in 0..n {
        for j in 0..n {
            v.push(Cartesian::new(0.05 + step * 0.1 * i as f64, -9.95 + step * 0.1 * j as f64));
        }
    }
    v
}

fn benches(c: &mut Criterion) {
    let sc = Scenario::table_i();
    let part = Partition::new(256, 8, 16).unwrap();
    let focus = presets::ps_focus(sc.ula(), sc.band(), part, 5e-9, sc.users()[0]).unwrap();
    let q = Combiner::new(&focus, sc.band());

    let mut g = c.benchmark_group("fim_peb");
    for bound in [Bound::KnownPilot, Bound::Conditional] {
        g.bench_with_input(BenchmarkId::new("table_i_k2", bound.name()), &bound, |b, &bound| {
            b.iter(|| expected_fim(&sc, &q, bound).unwrap().peb().unwrap().total_m)
        });
    }
    g.finish();

    // The heatmap analog setting of the numpy peer: ps-focus on (8 m, π/4).
    let heat =
        presets::ps_focus(sc.ula(), sc.band(), part, 5e-9, Polar::new(8.0, std::f64::consts::FRAC_PI_4))
            .unwrap();
    let qh = Combiner::new(&heat, sc.band());
    let noise = NoiseReference::PerPoint(sc.snr());
    let mut g = c.benchmark_group("peb_map");
    g.sample_size(10);
    let full = grid(200, 1.0);
    g.bench_with_input(BenchmarkId::new("fast", "200x200"), &full, |b, pts| {
        b.iter(|| single_user_peb_map(sc.ula(), &qh, pts, Bound::KnownPilot, 256, &noise).unwrap())
    });
    let sub = grid(20, 10.0);
    g.bench_with_input(BenchmarkId::new("fast", "20x20"), &sub, |b, pts| {
        b.iter(|| single_user_peb_map(sc.ula(), &qh, pts, Bound::KnownPilot, 256, &noise).unwrap())
    });
    let dense: Vec<Mat<c64>> = (0..12).map(|m| qh.to_dense(m)).collect();
    let freqs = sc.frequencies_hz();
    g.bench_with_input(BenchmarkId::new("naive", "20x20"), &sub, |b, pts| {
        b.iter(|| {
            pts.iter()
                .map(|p| {
                    naive_single_user_peb(
                        sc.ula(),
                        &dense,
                        &freqs,
                        qh.gain(),
                        p.to_polar(),
                        Bound::KnownPilot,
                        256,
                        0.1,
                    )
                })
                .collect::<Vec<f64>>()
        })
    });
    g.finish();

    let mut g = c.benchmark_group("combiner");
    let x: Vec<Mat<c64>> = (0..12)
        .map(|m| Mat::from_fn(256, 256, |i, l| c64::new(((i * l + m) as f64).sin(), (i as f64).cos())))
        .collect();
    let mut y = Mat::<c64>::zeros(8, 256);
    g.bench_function("apply_L256_M12", |b| {
        b.iter(|| {
            for (m, xm) in x.iter().enumerate() {
                q.apply_block_into(m, xm.as_ref(), y.as_mut());
            }
            y[(0, 0)]
        })
    });
    let d: Vec<Mat<c64>> = (0..12).map(|m| q.to_dense(m)).collect();
    g.bench_function("dense_matmul_L256_M12", |b| {
        b.iter(|| {
            let mut s = c64::new(0.0, 0.0);
            for (m, xm) in x.iter().enumerate() {
                s += (&d[m] * xm)[(0, 0)];
            }
            s
        })
    });
    g.finish();
}

criterion_group!(foundation, benches);
criterion_main!(foundation);
