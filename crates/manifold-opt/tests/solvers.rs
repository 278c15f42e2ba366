//! manifold-opt against closed forms, finite differences, Taylor slopes and invariants.

use faer::{Mat, Side, c64};
use manifold_opt::{
    Armijo, BetaRule, ComplexCircle, ConjugateGradient, InitialStep, Manifold, MultiStart, OptError,
    PhasePowerIteration, PowerThenCg, Problem, QuadraticForm, Solver, Sphere, SteepestDescent,
    StoppingCriteria, Trace,
};
use proptest::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

fn gauss(r: &mut ChaCha8Rng) -> c64 {
    let a: f64 = StandardNormal.sample(r);
    let b: f64 = StandardNormal.sample(r);
    c64::new(a, b)
}

/// R = U Uᴴ, U N × k complex Gaussian (the rank4 family).
fn low_rank_psd(n: usize, k: usize, seed: u64) -> Mat<c64> {
    let mut r = rng(seed);
    let u = Mat::from_fn(n, k, |_, _| gauss(&mut r));
    &u * u.adjoint()
}

fn tangent(m: &ComplexCircle, x: &[c64], seed: u64) -> Vec<c64> {
    let mut r = rng(seed);
    let v: Vec<c64> = (0..x.len()).map(|_| gauss(&mut r)).collect();
    let mut u = vec![c64::new(0.0, 0.0); x.len()];
    m.project(x, &v, &mut u);
    u
}

fn cost(p: &mut QuadraticForm<'_>, x: &[c64]) -> f64 {
    let mut g = vec![c64::new(0.0, 0.0); x.len()];
    p.cost_and_egrad(x, &mut g)
}

#[test]
fn riemannian_gradient_matches_central_differences() {
    let r = low_rank_psd(16, 4, 1);
    let m = ComplexCircle::new(16);
    let mut p = QuadraticForm::maximize_dense(r.as_ref());
    for s in 0..5 {
        let x = m.random_point(&mut rng(10 + s));
        let u = tangent(&m, &x, 20 + s);
        let mut eg = vec![c64::new(0.0, 0.0); 16];
        p.cost_and_egrad(&x, &mut eg);
        let mut g = vec![c64::new(0.0, 0.0); 16];
        m.egrad_to_rgrad(&x, &eg, &mut g);
        let analytic = m.inner(&x, &g, &u);
        // h = 1e-5: truncation O(h²·f''') ≈ 1e-10 relative; rounding ε·f/h ≈ 1e-11 relative.
        let h = 1e-5;
        let (mut xp, mut xm) = (x.clone(), x.clone());
        m.retract(&x, &u, h, &mut xp);
        m.retract(&x, &u, -h, &mut xm);
        let fd = (cost(&mut p, &xp) - cost(&mut p, &xm)) / (2.0 * h);
        assert!((fd - analytic).abs() <= 1e-7 * analytic.abs().max(1.0), "{fd} vs {analytic}");
    }
}

/// Manopt's `checkgradient`: `E(t) = |f(R(x, tu)) − f(x) − t⟨g, u⟩|` has slope 2 on a log-log
/// plot, and 3 once the Hessian term is added (`checkhessian`), over at least two decades.
#[test]
fn taylor_slopes_are_two_and_three() {
    let r = low_rank_psd(24, 4, 2);
    let m = ComplexCircle::new(24);
    let mut p = QuadraticForm::maximize_dense(r.as_ref());
    let x = m.random_point(&mut rng(3));
    let u = tangent(&m, &x, 4);
    let mut eg = vec![c64::new(0.0, 0.0); 24];
    let f0 = p.cost_and_egrad(&x, &mut eg);
    let mut g = vec![c64::new(0.0, 0.0); 24];
    m.egrad_to_rgrad(&x, &eg, &mut g);
    let gu = m.inner(&x, &g, &u);
    let mut ehu = vec![c64::new(0.0, 0.0); 24];
    assert!(p.ehess(&x, &u, &mut ehu));
    let mut hu = vec![c64::new(0.0, 0.0); 24];
    m.ehess_to_rhess(&x, &eg, &ehu, &u, &mut hu);
    let uhu = m.inner(&x, &u, &hu);
    let ts = [1e-2, 1e-3, 1e-4];
    let mut e1 = Vec::new();
    let mut e2 = Vec::new();
    for &t in &ts {
        let mut xt = x.clone();
        m.retract(&x, &u, t, &mut xt);
        let ft = cost(&mut p, &xt);
        e1.push((ft - f0 - t * gu).abs());
        // The retraction (x + tu)/|x + tu| is second order, so the model is exact to O(t³).
        e2.push((ft - f0 - t * gu - 0.5 * t * t * uhu).abs());
    }
    for w in 0..2 {
        let s1 = (e1[w] / e1[w + 1]).log10();
        let s2 = (e2[w] / e2[w + 1]).log10();
        assert!((s1 - 2.0).abs() < 0.05, "gradient slope {s1}");
        assert!((s2 - 3.0).abs() < 0.1, "hessian slope {s2}");
    }
}

/// Records every point the solver evaluates, with the cost it was told.
#[derive(Clone)]
struct Watch<'a> {
    inner: QuadraticForm<'a>,
    points: Vec<(Vec<c64>, f64)>,
}

impl<'a> Watch<'a> {
    fn new(inner: QuadraticForm<'a>) -> Self {
        Self { inner, points: Vec::new() }
    }
}

impl Problem<c64> for Watch<'_> {
    fn cost_and_egrad(&mut self, x: &[c64], egrad: &mut [c64]) -> f64 {
        let f = self.inner.cost_and_egrad(x, egrad);
        self.points.push((x.to_vec(), f));
        f
    }
    fn ehess(&mut self, x: &[c64], u: &[c64], out: &mut [c64]) -> bool {
        self.inner.ehess(x, u, out)
    }
}

#[test]
fn every_iterate_is_unimodular_and_armijo_holds_every_step() {
    let r = low_rank_psd(64, 4, 5);
    let m = ComplexCircle::new(64);
    for beta in
        [BetaRule::FletcherReeves, BetaRule::PolakRibiere, BetaRule::HestenesStiefel, BetaRule::HagerZhang]
    {
        for init in [InitialStep::Quadratic, InitialStep::Adaptive, InitialStep::Fixed(0.01)] {
            let cg = ConjugateGradient::new(beta).line_search(Armijo::default().initial(init).unwrap());
            let mut p = Watch::new(QuadraticForm::maximize_dense(r.as_ref()));
            let mut tr = Trace::default();
            let x0 = m.random_point(&mut rng(6));
            let sol = cg.solve_observed(&m, &mut p, &x0, &mut tr).unwrap();
            // Every evaluated point, every element (asserted one by one: a NaN fails).
            for (i, (x, _)) in p.points.iter().enumerate() {
                for (n, z) in x.iter().enumerate() {
                    let v = (z.norm() - 1.0).abs();
                    assert!(
                        v <= 1e-14,
                        "{beta:?}/{init:?}: |a| violation {v:e} at evaluation {i}, element {n}"
                    );
                }
            }
            // The costs the trace reports are costs the problem returned, and they decrease
            // (the sufficient-decrease test itself is recomputed independently in
            // `armijo_condition_recomputed_from_the_accepted_points`).
            for w in tr.0.windows(2) {
                assert!(w[1].cost <= w[0].cost, "{beta:?}/{init:?}: cost increased at {}", w[1].iteration);
                assert!(p.points.iter().any(|(_, f)| f.to_bits() == w[1].cost.to_bits()));
            }
            assert_eq!(tr.0.len(), sol.info.iterations + 1);
        }
    }
}

/// The Armijo condition `f(x⁺) ≤ f(x) + c₁ t ⟨grad f(x), η⟩` recomputed by the test, not read off
/// the solver's own margin (which it records only for steps it accepted, so `margin ≥ 0` would be
/// a tautology). Steepest descent (`η = −grad f`) on `f(a) = −aᴴRa` over the complex circle: for
/// every iteration the test finds the accepted points among the evaluated ones, computes
/// `f` and the Riemannian gradient `g = P_x(−2Rx)`, `P_x(v)_n = v_n − Re(x̄_n v_n) x_n`, with its
/// own dense products, recovers `t = step/‖g‖` from the trace, checks that the new point is the
/// retraction `(x − t g)/|x − t g|` elementwise (1e-12: rounding of `N = 48` terms in `Rx`), and
/// asserts `f(x⁺) ≤ f(x) − c₁ t ‖g‖²` with an allowance of `1e-12 |f(x)|` for the rounding of
/// `f` (the products are summed in a different order than the solver's). `c₁ = 0.5` (instead of
/// 1e-4) makes the condition bite: a line search that checked only for simple decrease
/// (`margin = f − f_new`) accepts steps that this assertion rejects.
#[test]
fn armijo_condition_recomputed_from_the_accepted_points() {
    let n = 48;
    let r = low_rank_psd(n, 3, 21);
    let m = ComplexCircle::new(n);
    let c1 = 0.5;
    let cost_of = |x: &[c64]| -> f64 {
        let xv = Mat::from_fn(n, 1, |i, _| x[i]);
        -(xv.adjoint() * &r * &xv)[(0, 0)].re
    };
    // The Riemannian gradient and the norm of the Euclidean one.
    let rgrad_of = |x: &[c64]| -> (Vec<c64>, f64) {
        let xv = Mat::from_fn(n, 1, |i, _| x[i]);
        let e = &r * &xv * faer::Scale(c64::new(-2.0, 0.0));
        ((0..n).map(|i| e[(i, 0)] - x[i] * (x[i].conj() * e[(i, 0)]).re).collect(), e.norm_l2())
    };
    let mut checked = 0;
    for init in
        [InitialStep::Quadratic, InitialStep::Adaptive, InitialStep::Fixed(0.05), InitialStep::Fixed(2.0)]
    {
        let ls = Armijo::default().c1(c1).unwrap().initial(init).unwrap();
        let sd = SteepestDescent {
            line_search: ls,
            stop: StoppingCriteria::default().max_iterations(60).unwrap(),
        };
        let mut p = Watch::new(QuadraticForm::maximize_dense(r.as_ref()));
        let mut tr = Trace::default();
        let x0 = m.random_point(&mut rng(22));
        sd.solve_observed(&m, &mut p, &x0, &mut tr).unwrap();
        assert!(tr.0.len() >= 5, "{init:?}: only {} records", tr.0.len());
        // The accepted point of record k is the first evaluation after record k − 1's with the
        // recorded cost.
        let mut at = 0;
        let mut accepted = vec![p.points[0].0.clone()];
        for rec in &tr.0[1..] {
            let i = (at + 1..p.points.len())
                .find(|&i| p.points[i].1.to_bits() == rec.cost.to_bits())
                .unwrap_or_else(|| {
                    panic!("{init:?}: no evaluation with the cost of iteration {}", rec.iteration)
                });
            accepted.push(p.points[i].0.clone());
            at = i;
        }
        for (k, w) in accepted.windows(2).enumerate() {
            let (x, xn) = (&w[0], &w[1]);
            let rec = &tr.0[k + 1];
            // Once the cost changes by less than 1e-10 relative, several evaluations share the
            // cost bits and the accepted point cannot be told apart: stop there.
            if tr.0[k].cost - rec.cost <= 1e-10 * rec.cost.abs() {
                break;
            }
            let (g, enorm) = rgrad_of(x);
            let gnorm = g.iter().map(|z| z.norm_sqr()).sum::<f64>().sqrt();
            let t = rec.step / gnorm;
            // Both sides' g carry rounding ≈ 1e-15 ‖egrad‖ (48-term sums), which the step
            // multiplies by t; near convergence (‖g‖ ≪ ‖egrad‖) that dominates.
            let tol = 1e-12 + 1e-13 * t * enorm;
            for i in 0..n {
                let z = x[i] - g[i] * t;
                let want = z / z.norm();
                let err = (xn[i] - want).norm();
                assert!(
                    err <= tol,
                    "{init:?}, iteration {}: x+ is not R(x, -t g) at {i} ({err:.3e} > {tol:.3e})",
                    rec.iteration
                );
            }
            let (f, fn_) = (cost_of(x), cost_of(xn));
            let margin = f - c1 * t * gnorm * gnorm - fn_;
            assert!(
                margin >= -1e-12 * f.abs(),
                "{init:?}, iteration {}: Armijo violated, f(x+) - f(x) = {:.6e}, c1 t <g, eta> = {:.6e}",
                rec.iteration,
                fn_ - f,
                -c1 * t * gnorm * gnorm
            );
            // The recorded margin is this margin (up to the same rounding).
            assert!(
                (rec.armijo_margin - margin).abs() <= 1e-12 * f.abs(),
                "{init:?}, iteration {}: recorded margin {:.4e} vs {margin:.4e}",
                rec.iteration,
                rec.armijo_margin
            );
            checked += 1;
        }
    }
    assert!(checked >= 40, "only {checked} steps checked");
}

/// Rank one `R = u uᴴ`: the maximum is `(Σ|u_n|)²` at `a_n = u_n/|u_n|` (up to a common phase).
/// The point is checked where it is determined: an element with a small `|u_n|` moves the cost by
/// only `∝ |u_n|`, so its phase error is weighted by `|u_n| / Σ|u|`.
fn check_rank_one(seed: u64, n: usize) -> Result<(), String> {
    let mut r = rng(seed);
    let u: Vec<c64> = (0..n).map(|_| gauss(&mut r)).collect();
    let rm = Mat::from_fn(n, n, |i, j| u[i] * u[j].conj());
    let sum_abs: f64 = u.iter().map(|z| z.norm()).sum();
    let best = sum_abs * sum_abs;
    let m = ComplexCircle::new(n);
    let x0 = m.random_point(&mut rng(seed + 1));
    for sol in [
        ConjugateGradient::default().solve(&m, &mut QuadraticForm::maximize_dense(rm.as_ref()), &x0).unwrap(),
        ConjugateGradient::pymanopt()
            .solve(&m, &mut QuadraticForm::maximize_dense(rm.as_ref()), &x0)
            .unwrap(),
        PowerThenCg::default().solve(&m, &mut QuadraticForm::maximize_dense(rm.as_ref()), &x0).unwrap(),
        PhasePowerIteration::default()
            .solve(&m, &mut QuadraticForm::maximize_dense(rm.as_ref()), &x0)
            .unwrap(),
    ] {
        if (-sol.cost / best - 1.0).abs() >= 1e-10 {
            return Err(format!("objective {} vs {}", -sol.cost, best));
        }
        // Common phase from the best-determined element.
        let k = (0..n).max_by(|&i, &j| u[i].norm().total_cmp(&u[j].norm())).unwrap();
        let c = sol.point[k] / (u[k] / u[k].norm());
        for (a, z) in sol.point.iter().zip(&u) {
            let err = (a - c * z / z.norm()).norm() * z.norm() / sum_abs;
            if err >= 1e-5 {
                return Err(format!("point error {err}"));
            }
        }
    }
    Ok(())
}

/// The case proptest found with a random seed (n = 2, one tiny |u_n|), kept as a regression.
#[test]
fn rank_one_regression_tiny_element() {
    check_rank_one(57150, 2).unwrap();
}

// 256 cases (fixed seed); every case must pass: `check_rank_one` returns an error only when a
// solver misses the closed form, and a solver error panics (`unwrap`), so the Ok fraction is 1.
proptest! {
    #![proptest_config(ProptestConfig { cases: 256, rng_seed: proptest::test_runner::RngSeed::Fixed(2026), ..ProptestConfig::default() })]
    #[test]
    fn rank_one_closed_form(seed in 0u64..100_000, n in 2usize..40) {
        let r = check_rank_one(seed, n);
        prop_assert!(r.is_ok(), "{:?}", r);
    }
}

/// The sphere needs no solver change: `min xᴴAx` on the unit sphere is `λ_min(A)`.
#[test]
fn sphere_gives_the_smallest_eigenvalue() {
    let a = low_rank_psd(20, 20, 7);
    let lam = a.self_adjoint_eigenvalues(Side::Lower).unwrap()[0];
    let m = Sphere::<c64>::new(20);
    let mut x0: Vec<c64> = (0..20).map(|i| c64::new(1.0, i as f64 * 0.1)).collect();
    let nrm = manifold_opt::norm(&x0);
    x0.iter_mut().for_each(|z| *z /= nrm);
    let cg = ConjugateGradient::default().stopping(StoppingCriteria::default().max_iterations(5000).unwrap());
    let sol = cg.solve(&m, &mut QuadraticForm::minimize_dense(a.as_ref()), &x0).unwrap();
    assert!((sol.cost - lam).abs() < 1e-8 * lam.abs().max(1.0), "{} vs {lam}", sol.cost);
    // Real sphere through a real problem.
    struct RealQuad(Mat<f64>);
    impl Problem<f64> for RealQuad {
        fn cost_and_egrad(&mut self, x: &[f64], g: &mut [f64]) -> f64 {
            let n = x.len();
            for i in 0..n {
                g[i] = 2.0 * (0..n).map(|j| self.0[(i, j)] * x[j]).sum::<f64>();
            }
            0.5 * x.iter().zip(g.iter()).map(|(a, b)| a * b).sum::<f64>()
        }
    }
    let b = Mat::from_fn(12, 12, |i, j| if i == j { 1.0 + i as f64 } else { 0.1 / (1.0 + (i + j) as f64) });
    let lam = b.self_adjoint_eigenvalues(Side::Lower).unwrap()[0];
    let x0 = vec![1.0 / 12f64.sqrt(); 12];
    let sol = SteepestDescent::default().solve(&Sphere::<f64>::new(12), &mut RealQuad(b), &x0).unwrap();
    assert!((sol.cost - lam).abs() < 1e-8, "{} vs {lam}", sol.cost);
}

#[test]
fn low_rank_equals_dense() {
    let mut r = rng(9);
    let v = Mat::from_fn(30, 3, |_, _| gauss(&mut r));
    let w = vec![0.5, 2.0, 1.5];
    let dense = Mat::from_fn(30, 30, |i, j| (0..3).map(|k| v[(i, k)] * v[(j, k)].conj() * w[k]).sum::<c64>());
    let m = ComplexCircle::new(30);
    let x = m.random_point(&mut rng(10));
    let mut a = QuadraticForm::maximize_dense(dense.as_ref());
    let mut b = QuadraticForm::maximize_low_rank(v.as_ref(), w);
    let (mut ga, mut gb) = (vec![c64::new(0.0, 0.0); 30], vec![c64::new(0.0, 0.0); 30]);
    let (fa, fb) = (a.cost_and_egrad(&x, &mut ga), b.cost_and_egrad(&x, &mut gb));
    assert!((fa - fb).abs() < 1e-12 * fa.abs());
    assert!(ga.iter().zip(&gb).all(|(p, q)| (p - q).norm() < 1e-11 * (1.0 + p.norm())));
}

#[test]
fn multistart_keeps_the_best_and_is_deterministic() {
    let r = low_rank_psd(32, 4, 11);
    let m = ComplexCircle::new(32);
    let p = QuadraticForm::maximize_dense(r.as_ref());
    let ms = MultiStart::random_phases(32, 8, 42).unwrap();
    let a = ms.run(&m, &p, &PowerThenCg::default()).unwrap();
    let b = ms.run(&m, &p, &PowerThenCg::default()).unwrap();
    assert_eq!(a.costs, b.costs);
    assert!(a.costs.iter().all(|&c| a.best.cost <= c));
    assert_eq!(a.best.cost, a.costs[a.best_index]);
}

#[test]
fn invalid_parameters_and_starts_are_errors() {
    assert!(Armijo::default().c1(1.5).is_err());
    assert!(Armijo::default().contraction(0.0).is_err());
    assert!(Armijo::default().initial(InitialStep::Fixed(-1.0)).is_err());
    assert!(StoppingCriteria::default().grad_norm_rel(f64::NAN).is_err());
    assert!(StoppingCriteria::default().max_iterations(0).is_err());
    assert!(PhasePowerIteration::default().shift(-1.0).is_err());
    assert!(matches!(MultiStart::<c64>::new(vec![]), Err(OptError::NoStarts)));
    let r = low_rank_psd(4, 2, 1);
    let m = ComplexCircle::new(4);
    let bad = vec![c64::new(2.0, 0.0); 4];
    assert!(matches!(
        ConjugateGradient::default().solve(&m, &mut QuadraticForm::maximize_dense(r.as_ref()), &bad),
        Err(OptError::InvalidStart(_))
    ));
    let short = vec![c64::new(1.0, 0.0); 3];
    assert!(
        ConjugateGradient::default()
            .solve(&m, &mut QuadraticForm::maximize_dense(r.as_ref()), &short)
            .is_err()
    );
}
/// A rank-one case where Pymanopt 2.2.1's `ConjugateGradient()` stalls (run outside the
/// repository on this `R` and start, numpy 2.4.6): its costs are −0.3114119174764838,
/// −9.369279256915094, −78.35918254328047, then the line search fails (the doubled step, 8.7
/// long, meets a direction 5× longer, and ten halvings do not bring the step back) and it stops
/// at 78.36 of the optimum 480.64. [`ConjugateGradient::pymanopt`] takes the same first steps
/// (so its rule is Pymanopt's; `1e-12` relative allows the rounding of `aᴴRa` by another BLAS),
/// then retries along −grad once and reaches the closed form `(Σ|u_n|)²`.
#[test]
fn pymanopt_rule_takes_pymanopts_steps_and_survives_its_stall() {
    let (seed, n) = (68992u64, 18usize);
    let mut r = rng(seed);
    let u: Vec<c64> = (0..n).map(|_| gauss(&mut r)).collect();
    let rm = Mat::from_fn(n, n, |i, j| u[i] * u[j].conj());
    let m = ComplexCircle::new(n);
    let x0 = m.random_point(&mut rng(seed + 1));
    let mut tr = manifold_opt::Trace::default();
    let s = ConjugateGradient::pymanopt()
        .solve_observed(&m, &mut QuadraticForm::maximize_dense(rm.as_ref()), &x0, &mut tr)
        .unwrap();
    for (rec, py) in tr.0.iter().zip([-0.3114119174764838, -9.369279256915094, -78.35918254328047]) {
        assert!(
            (rec.cost / py - 1.0).abs() <= 1e-12,
            "iteration {}: {} vs Pymanopt's {py}",
            rec.iteration,
            rec.cost
        );
    }
    assert!(s.info.restarts >= 1, "{:?}", s.info);
    let best = u.iter().map(|z| z.norm()).sum::<f64>().powi(2);
    assert!((-s.cost / best - 1.0).abs() <= 1e-10, "{} vs the closed form {best}", -s.cost);
}

/// A quadratic form whose trial points are cost-only: it records every call, and the gradient
/// call must come right after the cost call at the same point (or be the start).
struct CostOnlyQuadratic<'a> {
    inner: QuadraticForm<'a>,
    /// `(was a cost-only call, point)` of every call.
    calls: Vec<(bool, Vec<c64>)>,
}

impl Problem<c64> for CostOnlyQuadratic<'_> {
    fn cost_and_egrad(&mut self, x: &[c64], egrad: &mut [c64]) -> f64 {
        self.calls.push((false, x.to_vec()));
        self.inner.cost_and_egrad(x, egrad)
    }

    fn cost(&mut self, x: &[c64], _egrad: &mut [c64]) -> manifold_opt::TrialCost {
        self.calls.push((true, x.to_vec()));
        let mut scratch = vec![c64::new(0.0, 0.0); x.len()];
        manifold_opt::TrialCost::CostOnly(self.inner.cost_and_egrad(x, &mut scratch))
    }

    fn ehess(&mut self, x: &[c64], u: &[c64], out: &mut [c64]) -> bool {
        self.inner.ehess(x, u, out)
    }
}

#[test]
fn cost_only_trials_give_the_same_iterates_and_gradients_only_where_accepted() {
    let r = low_rank_psd(24, 4, 31);
    let m = ComplexCircle::new(24);
    let x0 = m.random_point(&mut rng(32));
    for solver in [ConjugateGradient::default(), ConjugateGradient::pymanopt()] {
        let mut plain = QuadraticForm::maximize_dense(r.as_ref());
        let (mut t_plain, mut t_split) = (Trace::default(), Trace::default());
        let a = solver.solve_observed(&m, &mut plain, &x0, &mut t_plain).unwrap();
        let mut split =
            CostOnlyQuadratic { inner: QuadraticForm::maximize_dense(r.as_ref()), calls: Vec::new() };
        let b = solver.solve_observed(&m, &mut split, &x0, &mut t_split).unwrap();
        // The same operations on every accepted point: equal to the last bit.
        assert!(a.point == b.point && a.cost == b.cost && t_plain.0 == t_split.0);
        assert_eq!(a.info.iterations, b.info.iterations);
        assert_eq!(a.info.cost_evaluations, b.info.cost_evaluations);
        assert!(a.info.iterations > 5, "a run long enough to have rejected trials");
        let trials = split.calls.iter().filter(|c| c.0).count();
        let grads = split.calls.len() - trials;
        // One cost call per trial (the start is a gradient call); one gradient per accepted point.
        assert_eq!(trials + 1, b.info.cost_evaluations);
        assert_eq!(grads, b.info.gradient_evaluations);
        assert_eq!(grads, b.info.iterations + 1);
        assert!(trials > b.info.iterations, "some trials were rejected, so gradients were saved");
        assert!(!split.calls[0].0);
        for w in split.calls.windows(2) {
            if !w[1].0 {
                assert!(w[0].0 && w[0].1 == w[1].1, "a gradient only at the trial just accepted");
            }
        }
    }
}
