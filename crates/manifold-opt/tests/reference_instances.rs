//! Every solver on every instance of `tests/data/` (vendored; see `tests/data/PROVENANCE.md`)
//! against Pymanopt's recorded results. The data is part of the crate: a missing file fails the test.

use manifold_opt::instance::UqpInstance;
use manifold_opt::{
    Armijo, BetaRule, ComplexCircle, ConjugateGradient, InitialStep, PhasePowerIteration, PowerThenCg,
    QuadraticForm, Solution, Solver, SteepestDescent, StoppingCriteria,
};

/// The vendored instances. Every file the test names must be there: a missing folder or file is a
/// failure, never a skip.
fn dir() -> std::path::PathBuf {
    let d = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data");
    assert!(d.join("peer_results.json").is_file(), "the reference data {} is missing", d.display());
    d
}

fn solve<V: Solver<ComplexCircle>>(v: &V, inst: &UqpInstance) -> Solution<faer::c64> {
    v.solve(&ComplexCircle::new(inst.dim()), &mut QuadraticForm::maximize_dense(inst.r.as_ref()), &inst.a0)
        .unwrap()
}

#[test]
fn every_solver_reaches_pymanopt_on_every_instance() {
    let d = dir();
    let peer: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("peer_results.json")).unwrap()).unwrap();
    let instances = peer["instances"].as_object().unwrap();
    assert_eq!(instances.len(), 7);
    for (name, rec) in instances {
        let inst = UqpInstance::from_file(&d.join(format!("{name}.json"))).unwrap();
        let py = rec["pymanopt_cg"]["objective"].as_f64().unwrap();
        let py_evals = rec["pymanopt_cg"]["cost_evaluations"].as_u64().unwrap() as usize;
        let sdr = rec["sdr_certified_upper_bound"].as_f64().unwrap();
        let power_peer = rec["phase_power_iteration"]["objective"].as_f64().unwrap();
        let mut report = Vec::new();
        for beta in [
            BetaRule::FletcherReeves,
            BetaRule::PolakRibiere,
            BetaRule::HestenesStiefel,
            BetaRule::HagerZhang,
        ] {
            for init in [InitialStep::Quadratic, InitialStep::Adaptive] {
                let cg = ConjugateGradient::new(beta)
                    .line_search(Armijo::default().initial(init).unwrap())
                    .stopping(StoppingCriteria::default().max_iterations(5000).unwrap());
                let s = solve(&cg, &inst);
                let f = -s.cost;
                report.push(format!(
                    "{name} cg-{}/{init:?}: {f} ({} evals)",
                    beta.name(),
                    s.info.cost_evaluations
                ));
                assert!(
                    f >= py * (1.0 - 1e-9),
                    "{name} cg-{}/{init:?}: {f} below Pymanopt {py}",
                    beta.name()
                );
                assert!(f <= sdr * (1.0 + 1e-12), "{name}: {f} above the certified bound {sdr}");
            }
        }
        let sd = SteepestDescent {
            stop: StoppingCriteria::default().max_iterations(20_000).unwrap(),
            ..Default::default()
        };
        let f = -solve(&sd, &inst).cost;
        assert!(f >= py * (1.0 - 1e-8), "{name} sd: {f} vs {py}");
        let f = -solve(&PhasePowerIteration::default(), &inst).cost;
        assert!(
            f >= power_peer * (1.0 - 1e-9),
            "{name} power: {f} vs the peer's power iteration {power_peer}"
        );
        // The shipped default reaches Pymanopt's objective in fewer evaluations, counting every
        // product with R (cost, gradient and Hessian-vector alike).
        let s = solve(&PowerThenCg::default(), &inst);
        let products = s.info.cost_evaluations + s.info.hessian_evaluations;
        assert!(-s.cost >= py * (1.0 - 1e-9), "{name} default: {} vs {py}", -s.cost);
        assert!(
            products < py_evals,
            "{name} default: {products} products vs Pymanopt's {py_evals} cost evaluations"
        );
        eprintln!("{}", report.join("\n"));
    }
}

/// [`ConjugateGradient::pymanopt`] is Pymanopt's algorithm: from the stored start it ends at
/// Pymanopt's recorded objective on every vendored instance (both families, N = 32 and 256), the
/// same local maximum (this problem has many: other rules end elsewhere on the full-rank
/// instances, `tests/full_rank.rs`). It takes fewer steps than Pymanopt reports iterations
/// (Pymanopt reports one more than the steps it takes: it counts the check that stops it), and
/// fewer products with `R` than Pymanopt's cost evaluations. The counts are not equal: in the
/// last iterations the cost changes by a few ulps, where the rounding of `aᴴRa` (numpy's BLAS
/// vs faer) decides the Armijo tests, and this solver stops there (step or line-search rule) up
/// to 25 steps before Pymanopt, with the objective already equal to `1e-13` relative. The
/// tolerance is the reference test's `1e-9` relative, both ways (see `tests/full_rank.rs`); the
/// other maxima are `> 1e-4` away.
#[test]
fn pymanopt_replica_matches_the_recorded_runs() {
    let d = dir();
    let mut checked = 0;
    for file in ["peer_results.json", "peer_fullrank.json"] {
        let peer: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(d.join(file)).unwrap()).unwrap();
        for (name, rec) in peer["instances"].as_object().unwrap() {
            let inst = UqpInstance::from_file(&d.join(format!("{name}.json"))).unwrap();
            let py = &rec["pymanopt_cg"];
            let obj = py["objective"].as_f64().unwrap();
            let iters = py["iterations"].as_u64().unwrap() as usize;
            let evals = py["cost_evaluations"].as_u64().unwrap() as usize;
            let s = solve(&ConjugateGradient::pymanopt(), &inst);
            let f = -s.cost;
            assert!((f / obj - 1.0).abs() <= 1e-9, "{name}: {f} vs Pymanopt's {obj}");
            assert!(s.info.iterations < iters, "{name}: {} steps vs Pymanopt's {iters}", s.info.iterations);
            assert_eq!(s.info.hessian_evaluations, 0, "{name}: the rule needs no Hessian");
            // One product per trial, against Pymanopt's cost evaluations alone (its gradients
            // are further products).
            assert!(
                s.info.cost_evaluations < evals,
                "{name}: {} products vs {evals}",
                s.info.cost_evaluations
            );
            checked += 1;
        }
    }
    assert_eq!(checked, 10);
}
