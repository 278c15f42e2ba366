//! Criterion bench on the vendored instances (`tests/data/`, see its PROVENANCE.md), one id per instance
//! and solver, from the stored start; and, on the N = 256 instances, the time the default solver
//! takes to reach Pymanopt's recorded objective (`to-peer-objective/<instance>`, see
//! [`to_peer_objective`]); and the same for [`ConjugateGradient::pymanopt`], Pymanopt's own
//! algorithm (`to-peer-objective-pymanopt-rule/<instance>`), the comparison of issue 18.

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use manifold_opt::instance::UqpInstance;
use manifold_opt::{
    BetaRule, ComplexCircle, ConjugateGradient, IterationRecord, Observer, PhasePowerIteration, PowerThenCg,
    QuadraticForm, Solver, StoppingCriteria,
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

/// The N = 256 instances of every family, with the file holding Pymanopt's result on each.
const N256: [(&str, &str); 6] = [
    ("rank4_N256_seed0", "peer_results.json"),
    ("rank4_N256_seed1", "peer_results.json"),
    ("rank4_N256_seed2", "peer_results.json"),
    ("fullrank_N256_seed0", "peer_fullrank.json"),
    ("fullrank_N256_seed1", "peer_fullrank.json"),
    ("fullrank_N256_seed2", "peer_fullrank.json"),
];

/// The reference test's rule for "reaches Pymanopt's objective": within `1e-9` relative.
const REACH: f64 = 1e-9;

/// Where the default's iterates first reach `target`: (stage, iteration), stage 0 = power.
struct FirstReach {
    target: f64,
    stage: usize,
    seen_start: bool,
    at: Option<(usize, usize)>,
}

impl Observer for FirstReach {
    fn observe(&mut self, r: &IterationRecord) {
        if r.iteration == 0 {
            if self.seen_start {
                self.stage += 1;
            }
            self.seen_start = true;
        }
        if self.at.is_none() && -r.cost >= self.target * (1.0 - REACH) {
            self.at = Some((self.stage, r.iteration));
        }
    }
}

/// The default solver stopped at the first iterate that reaches `target`: the same iterations
/// (the solvers are deterministic) with the stage it is reached in capped at that iteration, so
/// that timing it gives the wall time to reach the objective. `None` if the default never does.
enum ToTarget {
    Power(PhasePowerIteration),
    Both(PowerThenCg),
}

fn to_peer_objective(inst: &UqpInstance, target: f64) -> Option<ToTarget> {
    let m = ComplexCircle::new(inst.dim());
    let mut p = QuadraticForm::maximize_dense(inst.r.as_ref());
    let mut obs = FirstReach { target, stage: 0, seen_start: false, at: None };
    PowerThenCg::default().solve_observed(&m, &mut p, &inst.a0, &mut obs).unwrap();
    let d = PowerThenCg::default();
    Some(match obs.at? {
        (0, it) => ToTarget::Power(d.power.max_iterations(it.max(1)).unwrap()),
        (_, it) => ToTarget::Both(PowerThenCg {
            cg: ConjugateGradient::default()
                .stopping(StoppingCriteria::default().max_iterations(it.max(1)).unwrap()),
            ..d
        }),
    })
}

/// [`ConjugateGradient::pymanopt`] capped at the first iterate that reaches `target`.
fn pymanopt_rule_to_peer_objective(inst: &UqpInstance, target: f64) -> Option<ConjugateGradient> {
    let m = ComplexCircle::new(inst.dim());
    let mut p = QuadraticForm::maximize_dense(inst.r.as_ref());
    let mut obs = FirstReach { target, stage: 0, seen_start: false, at: None };
    ConjugateGradient::pymanopt().solve_observed(&m, &mut p, &inst.a0, &mut obs).unwrap();
    let (_, it) = obs.at?;
    let stop = StoppingCriteria::default().grad_norm_rel(0.0).unwrap().max_iterations(it.max(1)).unwrap();
    Some(ConjugateGradient::pymanopt().stopping(stop))
}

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
    // Against Pymanopt: the default's full solve and its time to Pymanopt's objective.
    for (name, peer_file) in N256 {
        let inst = UqpInstance::from_file(&dir.join(format!("{name}.json"))).unwrap();
        let peer: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join(peer_file)).unwrap()).unwrap();
        let py = &peer["instances"][name]["pymanopt_cg"];
        let target = py["objective"].as_f64().unwrap();
        let m = ComplexCircle::new(inst.dim());
        let p = QuadraticForm::maximize_dense(inst.r.as_ref());
        let pc = PowerThenCg::default();
        if name.starts_with("fullrank") {
            g.bench_with_input(BenchmarkId::new("power+cg", name), &inst, |b, i| {
                b.iter(|| pc.solve(&m, &mut p.clone(), &i.a0).unwrap().cost)
            });
        }
        match pymanopt_rule_to_peer_objective(&inst, target) {
            None => eprintln!("{name}: the Pymanopt rule does not reach Pymanopt's {target:.10}"),
            Some(v) => {
                let s = v.solve(&m, &mut p.clone(), &inst.a0).unwrap();
                assert!(-s.cost >= target * (1.0 - REACH), "{name}: the capped run does not reach {target}");
                eprintln!(
                    "{name}: the Pymanopt rule reaches {target:.10} at {:.10} after {} iterations, {} \
                     products",
                    -s.cost, s.info.iterations, s.info.cost_evaluations
                );
                g.bench_with_input(
                    BenchmarkId::new("to-peer-objective-pymanopt-rule", name),
                    &inst,
                    |b, i| b.iter(|| v.solve(&m, &mut p.clone(), &i.a0).unwrap().cost),
                );
            }
        }
        let Some(capped) = to_peer_objective(&inst, target) else {
            let s = pc.solve(&m, &mut p.clone(), &inst.a0).unwrap();
            eprintln!(
                "{name}: the default ends at {:.10} below Pymanopt's {target:.10} ({} iterations, \
                 {} products): no to-peer-objective id",
                -s.cost,
                s.info.iterations,
                s.info.cost_evaluations + s.info.hessian_evaluations
            );
            continue;
        };
        let s = match &capped {
            ToTarget::Power(v) => v.solve(&m, &mut p.clone(), &inst.a0),
            ToTarget::Both(v) => v.solve(&m, &mut p.clone(), &inst.a0),
        }
        .unwrap();
        assert!(-s.cost >= target * (1.0 - REACH), "{name}: the capped run does not reach {target}");
        eprintln!(
            "{name}: reaches Pymanopt's {target:.10} at {:.10} after {} iterations, {} products \
             (Pymanopt: {} iterations, {} cost + {} gradient evaluations)",
            -s.cost,
            s.info.iterations,
            s.info.cost_evaluations + s.info.hessian_evaluations,
            py["iterations"],
            py["cost_evaluations"],
            py["gradient_evaluations"]
        );
        g.bench_with_input(BenchmarkId::new("to-peer-objective", name), &inst, |b, i| {
            b.iter(|| match &capped {
                ToTarget::Power(v) => v.solve(&m, &mut p.clone(), &i.a0).unwrap().cost,
                ToTarget::Both(v) => v.solve(&m, &mut p.clone(), &i.a0).unwrap().cost,
            })
        });
    }
    g.finish();
}

criterion_group!(uqp, bench);
criterion_main!(uqp);
