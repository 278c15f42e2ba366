//! Riemannian conjugate gradient (and steepest descent as its `β = 0` case), after Pymanopt
//! `optimizers/conjugate_gradient.py` and Manopt `conjugategradient.m`.

use std::time::Instant;

use super::{
    Armijo, InitialStep, IterationRecord, Observer, Solution, SolveInfo, Solver, StopReason,
    StoppingCriteria, check_start,
};
use crate::scalar::{Scalar, inner};
use crate::{Manifold, OptError, Problem, TrialCost};

/// The `β` of `η_k = −g_k + β η̃_{k−1}` (tildes: transported to the new point; `y = g_k − g̃_{k−1}`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum BetaRule {
    /// Fletcher–Reeves `⟨g_k, g_k⟩ / ⟨g_{k−1}, g_{k−1}⟩`.
    FletcherReeves,
    /// Polak–Ribière+ `max(0, ⟨g_k, y⟩ / ⟨g_{k−1}, g_{k−1}⟩)`.
    PolakRibiere,
    /// Hestenes–Stiefel+ `max(0, ⟨g_k, y⟩ / ⟨η̃, y⟩)` (Pymanopt's default).
    HestenesStiefel,
    /// Hager–Zhang `⟨y − 2η̃‖y‖²/⟨η̃,y⟩, g_k⟩ / ⟨η̃, y⟩`, bounded below by
    /// `−1/(‖η̃‖ min(0.01, ‖g_{k−1}‖))`.
    HagerZhang,
}

impl BetaRule {
    /// Short name (`"fr"`, `"pr"`, `"hs"`, `"hz"`).
    pub fn name(self) -> &'static str {
        match self {
            BetaRule::FletcherReeves => "fr",
            BetaRule::PolakRibiere => "pr",
            BetaRule::HestenesStiefel => "hs",
            BetaRule::HagerZhang => "hz",
        }
    }

    fn beta<S: Scalar>(self, g: &[S], g_old_t: &[S], g_old_sq: f64, eta_t: &[S]) -> f64 {
        let gg = inner(g, g);
        let y_dot = |v: &[S]| -> f64 { inner(v, g) - inner(v, g_old_t) };
        let b = match self {
            BetaRule::FletcherReeves => gg / g_old_sq,
            BetaRule::PolakRibiere => (gg - inner(g, g_old_t)) / g_old_sq,
            BetaRule::HestenesStiefel => {
                let den = y_dot(eta_t);
                if den == 0.0 { 0.0 } else { (gg - inner(g, g_old_t)) / den }
            }
            BetaRule::HagerZhang => {
                let ey = y_dot(eta_t);
                if ey == 0.0 {
                    return 0.0;
                }
                let gy = gg - inner(g, g_old_t);
                let yy = gg - 2.0 * inner(g, g_old_t) + inner(g_old_t, g_old_t);
                let eg = inner(eta_t, g);
                let b = (gy - 2.0 * eg * yy / ey) / ey;
                let lower = -1.0 / (inner(eta_t, eta_t).sqrt() * 0.01f64.min(g_old_sq.sqrt()));
                return b.max(lower);
            }
        };
        if b.is_finite() { b.max(0.0) } else { 0.0 }
    }
}

/// Riemannian conjugate gradient with Armijo backtracking; restarts to steepest descent when
/// the direction is not a descent direction. Default: Hestenes–Stiefel+, quadratic-model
/// initial step, [`StoppingCriteria::default`].
///
/// ```
/// use manifold_opt::{ComplexCircle, ConjugateGradient, QuadraticForm, Solver};
/// use faer::{Mat, c64};
/// // Rank one R = u uᴴ: the maximum of aᴴRa is (Σ|u_n|)² at a_n = u_n/|u_n|.
/// let u: Vec<c64> = (0..8).map(|n| c64::from_polar(1.0 + n as f64, 0.7 * n as f64)).collect();
/// let r = Mat::from_fn(8, 8, |i, j| u[i] * u[j].conj());
/// let mut p = QuadraticForm::maximize_dense(r.as_ref());
/// let x0 = vec![c64::new(1.0, 0.0); 8];
/// let sol = ConjugateGradient::default().solve(&ComplexCircle::new(8), &mut p, &x0).unwrap();
/// assert!((-sol.cost / 36f64.powi(2) - 1.0).abs() < 1e-10);
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct ConjugateGradient {
    beta: Option<BetaRule>,
    line_search: Armijo,
    stop: StoppingCriteria,
}

impl Default for ConjugateGradient {
    fn default() -> Self {
        Self {
            beta: Some(BetaRule::HestenesStiefel),
            line_search: Armijo::default(),
            stop: StoppingCriteria::default(),
        }
    }
}

impl ConjugateGradient {
    /// CG with a beta rule.
    pub fn new(beta: BetaRule) -> Self {
        Self { beta: Some(beta), ..Self::default() }
    }
    /// Pymanopt 2.2's `ConjugateGradient()` with its defaults: Hestenes–Stiefel+, [`Armijo::pymanopt`],
    /// and Pymanopt's stopping rules (`‖grad‖ ≤ 1e-6`, step `≤ 1e-10`, 1000 iterations; no
    /// scale-relative gradient rule). The same iterates as Pymanopt from the same start (up to
    /// rounding) at a fraction of its products with `R`: Pymanopt evaluates the cost again at
    /// each accepted point and the gradient separately, here one shared product does both
    /// (docs/decisions.md entry 61).
    ///
    /// On the vendored N = 256 instances it reaches Pymanopt's objective with Pymanopt's
    /// iteration count (`tests/reference_instances.rs`).
    pub fn pymanopt() -> Self {
        Self {
            beta: Some(BetaRule::HestenesStiefel),
            line_search: Armijo::pymanopt(),
            stop: StoppingCriteria::default().grad_norm_rel(0.0).expect("valid"),
        }
    }
    /// The line search.
    pub fn line_search(mut self, ls: Armijo) -> Self {
        self.line_search = ls;
        self
    }
    /// The stopping rules.
    pub fn stopping(mut self, stop: StoppingCriteria) -> Self {
        self.stop = stop;
        self
    }
}

/// Riemannian steepest descent with Armijo backtracking.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SteepestDescent {
    /// The line search.
    pub line_search: Armijo,
    /// The stopping rules.
    pub stop: StoppingCriteria,
}

impl<M: Manifold> Solver<M> for SteepestDescent {
    fn solve_observed<P: Problem<M::Scalar>>(
        &self,
        manifold: &M,
        problem: &mut P,
        x0: &[M::Scalar],
        observer: &mut dyn Observer,
    ) -> Result<Solution<M::Scalar>, OptError> {
        descend(manifold, problem, x0, observer, None, &self.line_search, &self.stop)
    }
}

impl<M: Manifold> Solver<M> for ConjugateGradient {
    fn solve_observed<P: Problem<M::Scalar>>(
        &self,
        manifold: &M,
        problem: &mut P,
        x0: &[M::Scalar],
        observer: &mut dyn Observer,
    ) -> Result<Solution<M::Scalar>, OptError> {
        descend(manifold, problem, x0, observer, self.beta, &self.line_search, &self.stop)
    }
}

fn descend<M: Manifold, P: Problem<M::Scalar>>(
    m: &M,
    p: &mut P,
    x0: &[M::Scalar],
    observer: &mut dyn Observer,
    beta_rule: Option<BetaRule>,
    ls: &Armijo,
    stop: &StoppingCriteria,
) -> Result<Solution<M::Scalar>, OptError> {
    check_start(m, x0)?;
    let t_start = Instant::now();
    let n = m.ambient_len();
    let z = M::Scalar::ZERO;
    let mut x = x0.to_vec();
    let mut eg = vec![z; n];
    let mut f = p.cost_and_egrad(&x, &mut eg);
    let mut info = SolveInfo::after_start();
    let mut g = vec![z; n];
    m.egrad_to_rgrad(&x, &eg, &mut g);
    let mut gsq = m.inner(&x, &g, &g);
    if !f.is_finite() || !gsq.is_finite() {
        return Err(OptError::NonFiniteStart);
    }
    observer.observe(&IterationRecord {
        iteration: 0,
        cost: f,
        grad_norm: gsq.sqrt(),
        step: 0.0,
        armijo_margin: 0.0,
    });
    let mut eta: Vec<M::Scalar> = g.iter().map(|&v| M::Scalar::scale(v, -1.0)).collect();
    let (mut x_new, mut eg_new, mut g_new) = (vec![z; n], vec![z; n], vec![z; n]);
    let (mut tmp, mut hv, mut ehv) = (vec![z; n], vec![z; n], vec![z; n]);
    let mut prev_step: Option<(f64, usize)> = None; // (accepted t, trials it took)
    if let Some(r) = stop.check_gradient(gsq.sqrt(), p.cost_scale(f)) {
        info.stop = r;
        info.grad_norm = gsq.sqrt();
        info.seconds = t_start.elapsed().as_secs_f64();
        return Ok(Solution { point: x, cost: f, info });
    }
    let mut retried = false;
    loop {
        let mut df = m.inner(&x, &g, &eta);
        if !(df < 0.0) {
            for (e, &gi) in eta.iter_mut().zip(&g) {
                *e = M::Scalar::scale(gi, -1.0);
            }
            df = -gsq;
            info.restarts += 1;
        }
        let eta_norm = m.inner(&x, &eta, &eta).sqrt();
        let adaptive = |prev: Option<(f64, usize)>| match prev {
            None => 1.0 / eta_norm,
            Some((t, 1)) => 2.0 * t,
            Some((t, _)) => t,
        };
        let mut t = match ls.initial {
            InitialStep::Fixed(t) => t,
            InitialStep::Adaptive => adaptive(prev_step),
            InitialStep::PymanoptAdaptive => match prev_step {
                None => 1.0 / eta_norm,
                Some((t, 2)) => t,
                Some((t, _)) => 2.0 * t,
            },
            InitialStep::Quadratic => {
                if p.ehess(&x, &eta, &mut ehv) {
                    info.hessian_evaluations += 1;
                    m.ehess_to_rhess(&x, &eg, &ehv, &eta, &mut hv);
                    let curv = m.inner(&x, &eta, &hv);
                    if curv > 0.0 && curv.is_finite() { -df / curv } else { adaptive(prev_step) }
                } else {
                    adaptive(prev_step)
                }
            }
        };
        // Armijo backtracking.
        let mut accepted = None;
        for trial in 0..ls.max_trials {
            m.retract(&x, &eta, t, &mut x_new);
            let evaluated = p.cost(&x_new, &mut eg_new);
            let f_new = evaluated.value();
            info.cost_evaluations += 1;
            let margin = f + ls.c1 * t * df - f_new;
            let last_decreases = ls.accept_decrease_at_last && trial + 1 == ls.max_trials && f_new <= f;
            if f_new.is_finite() && (margin >= 0.0 || last_decreases) {
                if let TrialCost::CostOnly(_) = evaluated {
                    // The gradient of the accepted point only (the problem reuses the work of
                    // the `cost` call just made; the trait asks for the same value).
                    let again = p.cost_and_egrad(&x_new, &mut eg_new);
                    debug_assert_eq!(again.to_bits(), f_new.to_bits(), "cost and cost_and_egrad disagree");
                }
                accepted = Some((f_new, margin, trial + 1));
                break;
            }
            t *= ls.contraction;
        }
        let Some((f_new, margin, trials)) = accepted else {
            // A failed search is retried once along −grad from the first step 1/‖grad‖, where
            // the rule asks for it (docs/decisions.md entry 61).
            if ls.retry_steepest && !retried {
                retried = true;
                prev_step = None;
                for (e, &gi) in eta.iter_mut().zip(&g) {
                    *e = M::Scalar::scale(gi, -1.0);
                }
                info.restarts += 1;
                continue;
            }
            info.stop = StopReason::LineSearchFailed;
            break;
        };
        retried = false;
        info.gradient_evaluations += 1;
        info.iterations += 1;
        prev_step = Some((t, trials));
        let step = t * eta_norm;
        m.egrad_to_rgrad(&x_new, &eg_new, &mut g_new);
        let gsq_new = m.inner(&x_new, &g_new, &g_new);
        // Direction update.
        let beta = match beta_rule {
            None => 0.0,
            Some(rule) => {
                m.transport(&x_new, &g, &mut tmp); // g̃_{k−1}
                m.transport(&x_new, &eta, &mut hv); // η̃_{k−1}
                rule.beta(&g_new, &tmp, gsq, &hv)
            }
        };
        if beta != 0.0 {
            for ((e, &gi), &hi) in eta.iter_mut().zip(&g_new).zip(&hv) {
                *e = M::Scalar::sub(M::Scalar::scale(hi, beta), gi);
            }
        } else {
            for (e, &gi) in eta.iter_mut().zip(&g_new) {
                *e = M::Scalar::scale(gi, -1.0);
            }
        }
        let df_cost = f_new - f;
        std::mem::swap(&mut x, &mut x_new);
        std::mem::swap(&mut eg, &mut eg_new);
        std::mem::swap(&mut g, &mut g_new);
        f = f_new;
        gsq = gsq_new;
        observer.observe(&IterationRecord {
            iteration: info.iterations,
            cost: f,
            grad_norm: gsq.sqrt(),
            step,
            armijo_margin: margin,
        });
        let scale = p.cost_scale(f);
        if let Some(r) = stop.check_gradient(gsq.sqrt(), scale) {
            info.stop = r;
            break;
        }
        if let Some(r) = stop.check_step(info.iterations, step, df_cost, scale, t_start.elapsed()) {
            info.stop = r;
            break;
        }
    }
    info.grad_norm = gsq.sqrt();
    info.seconds = t_start.elapsed().as_secs_f64();
    Ok(Solution { point: x, cost: f, info })
}
