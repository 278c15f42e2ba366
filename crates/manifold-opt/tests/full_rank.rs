//! The default solver ([`PowerThenCg`]) on the full-rank instances `tests/data/fullrank_N256_seed*.json`
//! (`R = X Xᴴ / N`, `X` complex Gaussian `N × 2N`; see `tests/data/PROVENANCE.md`) against
//! Pymanopt's recorded results in `tests/data/peer_fullrank.json`. The problem (docs/model.md §8)
//! is not convex: from the same start two solvers can end at different local maxima, so the test
//! records, per instance, whether the default reaches Pymanopt's objective, and checks the rest
//! on every instance. Missing data fails the test.

use manifold_opt::instance::UqpInstance;
use manifold_opt::{
    ComplexCircle, Manifold, PhasePowerIteration, PowerThenCg, Problem, QuadraticForm, Solver,
};

/// Relative shortfall allowed against Pymanopt's objective: the reference test's `1e-9`, far
/// above the rounding of `aᴴRa` (`N²·ε·|R|` ≈ `1e-11` relative here) and far below the gaps
/// between local maxima (`> 1e-4` relative on these instances).
const REACH: f64 = 1e-9;

/// The instances that the default reaches (seed 0 ends at another local maximum, 0.19 % below
/// Pymanopt's: the test asserts that too, so that a change of basin is noticed).
const REACHES: [(&str, bool); 3] =
    [("fullrank_N256_seed0", false), ("fullrank_N256_seed1", true), ("fullrank_N256_seed2", true)];

#[test]
fn default_on_full_rank_instances() {
    let d = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data");
    let text = std::fs::read_to_string(d.join("peer_fullrank.json"))
        .unwrap_or_else(|e| panic!("the reference data {} is missing: {e}", d.display()));
    let peer: serde_json::Value = serde_json::from_str(&text).unwrap();
    let instances = peer["instances"].as_object().unwrap();
    assert_eq!(instances.len(), REACHES.len());
    for (name, reaches) in REACHES {
        let rec = &instances[name];
        let inst = UqpInstance::from_file(&d.join(format!("{name}.json"))).unwrap();
        let n = inst.dim();
        assert_eq!(n, 256);
        let py = rec["pymanopt_cg"]["objective"].as_f64().unwrap();
        let py_evals = rec["pymanopt_cg"]["cost_evaluations"].as_u64().unwrap() as usize;
        let py_grads = rec["pymanopt_cg"]["gradient_evaluations"].as_u64().unwrap() as usize;
        let bound = rec["trivial_upper_bound_N_lambda_max"].as_f64().unwrap();
        let f0 = rec["f_at_a0"].as_f64().unwrap();
        let m = ComplexCircle::new(n);
        let mut p = QuadraticForm::maximize_dense(inst.r.as_ref());
        let s = PowerThenCg::default().solve(&m, &mut p, &inst.a0).unwrap();
        let f = -s.cost;
        // The returned cost is the objective at the returned point, which is unimodular.
        assert!(m.violation(&s.point) <= 1e-12, "{name}: off the circle");
        let mut eg = vec![faer::c64::new(0.0, 0.0); n];
        let f_again = -p.cost_and_egrad(&s.point, &mut eg);
        assert!((f_again - f).abs() <= 1e-12 * f.abs(), "{name}: cost {f} but f(point) = {f_again}");
        // An ascent from a0, below the bound N·λ_max(R) that every unimodular point obeys.
        assert!(f > f0 && f <= bound, "{name}: {f} outside ({f0}, {bound}]");
        // A stationary point: the gradient stopping rule (or the step rule at a point as flat).
        assert!(s.info.grad_norm <= 1e-6 * f, "{name}: grad norm {} at {f}", s.info.grad_norm);
        let reached = f >= py * (1.0 - REACH);
        assert_eq!(reached, reaches, "{name}: {f:.10} vs Pymanopt's {py:.10}");
        if !reaches {
            assert!(f >= py * (1.0 - 3e-3), "{name}: {f} far below Pymanopt's {py}");
        }
        // Fewer products with R, counting every one (cost, gradient and Hessian-vector alike),
        // than Pymanopt's cost evaluations alone (its gradients are separate products).
        let products = s.info.cost_evaluations + s.info.hessian_evaluations;
        assert!(
            products < py_evals,
            "{name}: {products} products vs Pymanopt's {py_evals} cost + {py_grads} gradient evaluations"
        );
        eprintln!(
            "{name}: {f:.6} ({} iterations, {products} products) vs Pymanopt {py:.6} ({} iterations, {py_evals} + {py_grads})",
            s.info.iterations, rec["pymanopt_cg"]["iterations"]
        );
    }
}

/// The rate rule: out-of-range rates are typed errors; on a full-rank instance it ends the power
/// stage after a few tens of iterations where the gain rule alone would run to the cap of 500.
#[test]
fn power_rate_rule() {
    for bad in [0.0, -0.5, 1.5, f64::NAN, f64::INFINITY] {
        assert!(PhasePowerIteration::default().max_rate(bad).is_err(), "max_rate({bad}) accepted");
    }
    assert!(PhasePowerIteration::default().max_rate(1.0).is_ok());
    let d = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data");
    let inst = UqpInstance::from_file(&d.join("fullrank_N256_seed1.json")).unwrap();
    let m = ComplexCircle::new(inst.dim());
    let gain_only = PhasePowerIteration::default().rel_tol(1e-8).unwrap().max_iterations(500).unwrap();
    let with_rate = gain_only.max_rate(0.95).unwrap();
    let run = |v: &PhasePowerIteration| {
        v.solve(&m, &mut QuadraticForm::maximize_dense(inst.r.as_ref()), &inst.a0).unwrap()
    };
    let (a, b) = (run(&gain_only), run(&with_rate));
    assert_eq!(a.info.iterations, 500, "the gain rule alone should crawl to the cap");
    assert!(b.info.iterations >= 3 && b.info.iterations < 100, "{} iterations", b.info.iterations);
    // Both are ascents from a0, and the longer run is at least as high (the iteration is monotone).
    let f0 = QuadraticForm::maximize_dense(inst.r.as_ref()).value(&inst.a0);
    assert!(-b.cost > f0 && -a.cost >= -b.cost, "f(a0) = {f0}, {} and {}", -b.cost, -a.cost);
}
