//! Criterion benches of beamfocus at Table I (K = 2, users (8 m, π/3), (8 m, π/4)):
//! - `design/optimal_paper`: one `optimal` design with the paper's objective (the bar:
//!   under 200 ms), default options (delay-and-phase TTD step);
//! - `design/optimal_paper_delay_only`: the same with the paper's plain delay search, the baseline
//!   of the ratio;
//! - `design/optimal_peb-conditional`: the direct Conditional-PEB design (three starts);
//! - `design/grid-aware_peb-conditional_3bit`: the same design on 3-bit phase shifters with
//!   continuous delays, continuous solve then the discrete coordinate ascent of
//!   `beamfocus::design_on_grid` (docs/model.md §12; the quantisation issue's bar: at most 2 s);
//! - `objective/peb-conditional_gradient`: one evaluation of that objective and its gradient;
//! - `design/robust_mean-peb-conditional_16`: one robust design for a prior of σ = 0.5 m around
//!   the true positions, 16 samples per user (issue 17's bar: ≤ 1 s);
//! - `objective/robust_mean-peb-conditional_16_gradient`: one evaluation of it and its gradient.

use beamfocus::{
    DesignContext, DesignOptions, GridMethod, GridOptions, Objective, Scheme, TtdUpdate, build_scheme,
    design_at_on_grid,
};
use criterion::{Criterion, criterion_group, criterion_main};
use hybrid_array::{Partition, Quantisation};
use nf_channel::Scenario;

/// The [`beamfocus::Setup`] of a scenario, partition and `t_max`.
fn setup(sc: &nf_channel::Scenario, p: hybrid_array::Partition, t_max_s: f64) -> beamfocus::Setup {
    beamfocus::Setup::new(sc.clone(), p, t_max_s).expect("a valid setup")
}

fn benches(c: &mut Criterion) {
    let sc = Scenario::table_i();
    let p = Partition::new(256, 8, 16).unwrap();
    let mut g = c.benchmark_group("design");
    g.sample_size(10);
    let o = DesignOptions::default();
    g.bench_function("optimal_paper", |b| {
        b.iter(|| build_scheme(&Scheme::Optimal, &setup(&sc, p, 5e-9), Objective::Paper, &o).unwrap())
    });
    let plain = DesignOptions { ttd_update: TtdUpdate::DelayOnly, ..Default::default() };
    g.bench_function("optimal_paper_delay_only", |b| {
        b.iter(|| build_scheme(&Scheme::Optimal, &setup(&sc, p, 5e-9), Objective::Paper, &plain).unwrap())
    });
    g.bench_function("optimal_peb-conditional", |b| {
        b.iter(|| {
            build_scheme(&Scheme::Optimal, &setup(&sc, p, 5e-9), Objective::PebConditional, &o).unwrap()
        })
    });
    let q3 = Quantisation::new(3, 0.0).unwrap();
    g.bench_function("grid-aware_peb-conditional_3bit", |b| {
        b.iter(|| {
            design_at_on_grid(
                &setup(&sc, p, 5e-9),
                5e-9,
                sc.users().to_vec(),
                Objective::PebConditional,
                &o,
                &q3,
                GridMethod::CoordinateAscent,
                &GridOptions::default(),
            )
            .unwrap()
        })
    });
    let robust = Objective::RobustMeanPeb(beamfocus::DesignBound::Conditional);
    let prior = beamfocus::PositionPrior::isotropic(sc.users().to_vec(), 0.5).unwrap();
    g.bench_function("robust_mean-peb-conditional_16", |b| {
        b.iter(|| {
            beamfocus::design_robust_at(&setup(&sc, p, 5e-9), 5e-9, &prior, 16, robust, &o, &[]).unwrap()
        })
    });
    g.finish();
    let ctx =
        DesignContext::new(sc.ula(), sc.band(), p, 5e-9, sc.users(), &sc.noise_variances(), sc.snapshots())
            .unwrap();
    let a = build_scheme(&Scheme::Optimal, &setup(&sc, p, 5e-9), Objective::Paper, &o).unwrap().analog;
    c.bench_function("objective/peb-conditional_gradient", |b| {
        b.iter(|| ctx.gradient(Objective::PebConditional, &a).unwrap())
    });
    let rctx = beamfocus::RobustContext::new(
        sc.ula(),
        sc.band(),
        p,
        5e-9,
        &prior,
        16,
        &sc.noise_variances(),
        sc.snapshots(),
        robust,
    )
    .unwrap();
    c.bench_function("objective/robust_mean-peb-conditional_16_gradient", |b| {
        b.iter(|| rctx.gradient(&a).unwrap())
    });
}

criterion_group!(design_benches, benches);
criterion_main!(design_benches);
