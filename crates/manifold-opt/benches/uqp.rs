//! Criterion bench on the vendored instances (`tests/data/`, see its PROVENANCE.md), one id per instance
//! and solver, from the stored start.

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use manifold_opt::instance::UqpInstance;
use manifold_opt::{
    BetaRule, ComplexCircle, ConjugateGradient, PhasePowerIteration, PowerThenCg, QuadraticForm, Solver,
};

const NAMES: [&str; 7] = [
    "rank4_N32_seed0",
    "rank4_N32_seed1",
    "rank4_N32_seed2",
    "physics_N32",
    "rank4_N256_seed0",
    "rank4_N256_seed1",
    "rank4_N256_seed2",
];

fn bench(c: &mut Criterion) {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data");
    let mut g = c.benchmark_group("uqp");
    g.sample_size(20);
    for name in NAMES {
        let inst = UqpInstance::from_file(&dir.join(format!("{name}.json"))).unwrap();
        let m = ComplexCircle::new(inst.dim());
        let p = QuadraticForm::maximize_dense(inst.r.as_ref());
        let hs = ConjugateGradient::new(BetaRule::HestenesStiefel);
        let pr = ConjugateGradient::new(BetaRule::PolakRibiere);
        let pw = PhasePowerIteration::default();
        let pc = PowerThenCg::default();
        g.bench_with_input(BenchmarkId::new("cg-hs", name), &inst, |b, i| {
            b.iter(|| hs.solve(&m, &mut p.clone(), &i.a0).unwrap().cost)
        });
        g.bench_with_input(BenchmarkId::new("cg-pr", name), &inst, |b, i| {
            b.iter(|| pr.solve(&m, &mut p.clone(), &i.a0).unwrap().cost)
        });
        g.bench_with_input(BenchmarkId::new("power", name), &inst, |b, i| {
            b.iter(|| pw.solve(&m, &mut p.clone(), &i.a0).unwrap().cost)
        });
        g.bench_with_input(BenchmarkId::new("power+cg", name), &inst, |b, i| {
            b.iter(|| pc.solve(&m, &mut p.clone(), &i.a0).unwrap().cost)
        });
    }
    g.finish();
}

criterion_group!(uqp, bench);
criterion_main!(uqp);
