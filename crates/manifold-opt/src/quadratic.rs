//! Quadratic forms `f(a) = Re(aᴴ R a)` on the complex circle: the problem (dense `R` or
//! `R = Σ_j w_j · v_j v_jᴴ` given by a few vectors), the phase power iteration and the
//! power-then-CG solver, the phase-shifter sub-problem of docs/model.md §8.

use std::time::Instant;

use faer::linalg::matmul::matmul;
use faer::{Accum, ColMut, ColRef, MatRef, Par, c64};

use crate::solver::{
    IterationRecord, Observer, Solution, SolveInfo, Solver, StopReason, at_least_one, check_start, nonneg,
};
use crate::{ComplexCircle, ConjugateGradient, Manifold, OptError, Problem};

#[derive(Debug, Clone)]
enum Operator<'a> {
    Dense(MatRef<'a, c64>),
    LowRank { v: MatRef<'a, c64>, weights: Vec<f64>, tmp: Vec<c64> },
}

/// `f(a) = s · Re(aᴴ R a)` with `s = −1` (maximise `aᴴRa`) or `s = +1` (minimise), `R` Hermitian.
/// Euclidean gradient `2 s R a`, Hessian `u ↦ 2 s R u`; cost and gradient share the product `Ra`.
#[derive(Debug, Clone)]
pub struct QuadraticForm<'a> {
    op: Operator<'a>,
    sign: f64,
    ra: Vec<c64>,
}

impl<'a> QuadraticForm<'a> {
    fn new(op: Operator<'a>, sign: f64, n: usize) -> Self {
        Self { op, sign, ra: vec![c64::new(0.0, 0.0); n] }
    }

    /// Maximise `aᴴRa` for a dense Hermitian `R` (only `R` is read; it is not checked).
    ///
    /// # Panics
    /// If `R` is not square.
    #[track_caller]
    pub fn maximize_dense(r: MatRef<'a, c64>) -> Self {
        assert_eq!(r.nrows(), r.ncols(), "R must be square");
        Self::new(Operator::Dense(r), -1.0, r.nrows())
    }

    /// Minimise `aᴴRa` for a dense Hermitian `R`.
    #[track_caller]
    pub fn minimize_dense(r: MatRef<'a, c64>) -> Self {
        assert_eq!(r.nrows(), r.ncols(), "R must be square");
        Self::new(Operator::Dense(r), 1.0, r.nrows())
    }

    /// Maximise `aᴴRa` with `R = Σ_j weights_j v_j v_jᴴ` (`v` is `N × J`); `Ra` costs `O(NJ)`.
    ///
    /// # Panics
    /// If `weights.len() ≠ J`.
    #[track_caller]
    pub fn maximize_low_rank(v: MatRef<'a, c64>, weights: Vec<f64>) -> Self {
        assert_eq!(weights.len(), v.ncols(), "one weight per vector");
        let j = v.ncols();
        Self::new(Operator::LowRank { v, weights, tmp: vec![c64::new(0.0, 0.0); j] }, -1.0, v.nrows())
    }

    /// Minimise `aᴴRa` with `R = Σ_j weights_j v_j v_jᴴ`.
    #[track_caller]
    pub fn minimize_low_rank(v: MatRef<'a, c64>, weights: Vec<f64>) -> Self {
        let mut q = Self::maximize_low_rank(v, weights);
        q.sign = 1.0;
        q
    }

    /// Dimension `N`.
    pub fn dim(&self) -> usize {
        self.ra.len()
    }

    /// `out ← R x`.
    pub fn apply(&mut self, x: &[c64], out: &mut [c64]) {
        match &mut self.op {
            Operator::Dense(r) => matmul(
                ColMut::from_slice_mut(out).as_mat_mut(),
                Accum::Replace,
                *r,
                ColRef::from_slice(x).as_mat(),
                c64::new(1.0, 0.0),
                Par::Seq,
            ),
            Operator::LowRank { v, weights, tmp } => {
                // tmp = w ∘ (Vᴴ x); out = V tmp.
                matmul(
                    ColMut::from_slice_mut(tmp).as_mat_mut(),
                    Accum::Replace,
                    v.adjoint(),
                    ColRef::from_slice(x).as_mat(),
                    c64::new(1.0, 0.0),
                    Par::Seq,
                );
                for (t, w) in tmp.iter_mut().zip(weights.iter()) {
                    *t *= *w;
                }
                matmul(
                    ColMut::from_slice_mut(out).as_mat_mut(),
                    Accum::Replace,
                    *v,
                    ColRef::from_slice(tmp).as_mat(),
                    c64::new(1.0, 0.0),
                    Par::Seq,
                );
            }
        }
    }

    /// `aᴴRa` (real part), the objective before the sign.
    pub fn value(&mut self, a: &[c64]) -> f64 {
        let mut ra = std::mem::take(&mut self.ra);
        self.apply(a, &mut ra);
        let v = a.iter().zip(&ra).map(|(x, y)| (x.conj() * y).re).sum();
        self.ra = ra;
        v
    }
}

impl Problem<c64> for QuadraticForm<'_> {
    fn cost_and_egrad(&mut self, x: &[c64], egrad: &mut [c64]) -> f64 {
        self.apply(x, egrad);
        let q: f64 = x.iter().zip(egrad.iter()).map(|(a, b)| a.re * b.re + a.im * b.im).sum();
        let s2 = 2.0 * self.sign;
        for e in egrad.iter_mut() {
            *e *= s2;
        }
        self.sign * q
    }

    fn ehess(&mut self, _x: &[c64], u: &[c64], out: &mut [c64]) -> bool {
        self.apply(u, out);
        let s2 = 2.0 * self.sign;
        for e in out.iter_mut() {
            *e *= s2;
        }
        true
    }
}

/// The fixed-point phase power iteration `a ← exp(j·arg((R + μI) a))` for **maximising**
/// `aᴴRa`, written for any problem through its gradient: `a ← −egrad/|egrad|` elementwise
/// (`egrad = −2Ra` for [`QuadraticForm::maximize_dense`]). Monotone when `R + μI ⪰ 0`; it stops when
/// the relative improvement of an iteration is below `rel_tol`, or when a step would not
/// improve (then the previous point is kept). Optionally it also stops when its observed linear
/// rate, the ratio of successive gains, is slower than [`PhasePowerIteration::max_rate`] (off by
/// default; the warm-start rule of [`PowerThenCg`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PhasePowerIteration {
    max_iterations: usize,
    rel_tol: f64,
    shift: f64,
    max_rate: f64,
}

impl Default for PhasePowerIteration {
    fn default() -> Self {
        Self { max_iterations: 10_000, rel_tol: 1e-14, shift: 0.0, max_rate: f64::INFINITY }
    }
}

impl PhasePowerIteration {
    /// Iteration cap (≥ 1).
    pub fn max_iterations(mut self, n: usize) -> Result<Self, OptError> {
        self.max_iterations = at_least_one("max_iterations", n)?;
        Ok(self)
    }
    /// Relative-improvement tolerance (≥ 0).
    pub fn rel_tol(mut self, v: f64) -> Result<Self, OptError> {
        self.rel_tol = nonneg("rel_tol", v)?;
        Ok(self)
    }
    /// Stop once, in two successive iterations, the gain is at least `rate` times (and at most
    /// once) the gain of the iteration before, i.e. once the iteration's linear convergence is
    /// slower than `rate` per step (so it stops after 3 iterations at the earliest; a gain
    /// larger than the one before resets the count). `rate` must be in `(0, 1]`; by default the
    /// rule is off.
    pub fn max_rate(mut self, rate: f64) -> Result<Self, OptError> {
        if !(rate > 0.0 && rate <= 1.0) {
            return Err(OptError::InvalidParameter {
                name: "max_rate",
                value: rate,
                constraint: "must be in (0, 1]",
            });
        }
        self.max_rate = rate;
        Ok(self)
    }
    /// Diagonal shift `μ ≥ 0` that makes `R + μI ⪰ 0` (it leaves the optimiser unchanged since
    /// `aᴴ(R + μI)a = aᴴRa + μN` on the circle).
    pub fn shift(mut self, mu: f64) -> Result<Self, OptError> {
        self.shift = nonneg("shift", mu)?;
        Ok(self)
    }
}

impl Solver<ComplexCircle> for PhasePowerIteration {
    fn solve_observed<P: Problem<c64>>(
        &self,
        m: &ComplexCircle,
        p: &mut P,
        x0: &[c64],
        observer: &mut dyn Observer,
    ) -> Result<Solution<c64>, OptError> {
        check_start(m, x0)?;
        let t0 = Instant::now();
        let n = m.ambient_len();
        let mut x = x0.to_vec();
        let mut eg = vec![c64::new(0.0, 0.0); n];
        let mut f = p.cost_and_egrad(&x, &mut eg);
        if !f.is_finite() {
            return Err(OptError::NonFiniteStart);
        }
        let mut info = SolveInfo::after_start();
        let mut g = vec![c64::new(0.0, 0.0); n];
        let grad_norm = |x: &[c64], eg: &[c64], g: &mut [c64]| {
            m.egrad_to_rgrad(x, eg, g);
            m.inner(x, g, g).sqrt()
        };
        observer.observe(&IterationRecord {
            iteration: 0,
            cost: f,
            grad_norm: grad_norm(&x, &eg, &mut g),
            step: 0.0,
            armijo_margin: 0.0,
        });
        let (mut x_new, mut eg_new) = (vec![c64::new(0.0, 0.0); n], vec![c64::new(0.0, 0.0); n]);
        let (mut prev_gain, mut slow) = (f64::INFINITY, 0usize);
        while info.iterations < self.max_iterations {
            for ((xn, &e), &xi) in x_new.iter_mut().zip(&eg).zip(&x) {
                // −egrad/2 = (R a) for maximisation; add the shift μ a.
                let z = -e * 0.5 + xi * self.shift;
                let r = z.norm();
                *xn = if r > 0.0 { z / r } else { xi };
            }
            let f_new = p.cost_and_egrad(&x_new, &mut eg_new);
            info.cost_evaluations += 1;
            if !(f_new <= f) {
                info.stop = StopReason::CostChange;
                break;
            }
            info.iterations += 1;
            info.gradient_evaluations += 1;
            let step: f64 = x.iter().zip(&x_new).map(|(a, b)| (a - b).norm_sqr()).sum::<f64>().sqrt();
            let gain = f - f_new;
            std::mem::swap(&mut x, &mut x_new);
            std::mem::swap(&mut eg, &mut eg_new);
            f = f_new;
            observer.observe(&IterationRecord {
                iteration: info.iterations,
                cost: f,
                grad_norm: grad_norm(&x, &eg, &mut g),
                step,
                armijo_margin: gain,
            });
            // Observed linear rate; a gain larger than the one before (ratio > 1, common in the
            // first iterations) says nothing about the asymptotic rate and resets the count.
            let ratio = gain / prev_gain;
            slow = if (self.max_rate..=1.0).contains(&ratio) { slow + 1 } else { 0 };
            if gain <= self.rel_tol * p.cost_scale(f) || slow >= 2 {
                info.stop = StopReason::CostChange;
                break;
            }
            prev_gain = gain;
        }
        info.grad_norm = grad_norm(&x, &eg, &mut g);
        info.seconds = t0.elapsed().as_secs_f64();
        Ok(Solution { point: x, cost: f, info })
    }
}

/// Phase power iterations as a warm start, then conjugate gradient: the power method makes fast
/// progress at one product per iteration and CG converges superlinearly near the optimum. The
/// default switches when one power iteration gains less than `1e-8` of the cost's scale, or when
/// two successive gain ratios lie in `[0.95, 1]` (the power method has become a slow linear
/// iteration, as on full-rank `R` where its rate is set by the spectrum and it would crawl), or
/// after 500 iterations. On the low-rank and physics reference instances the relative-gain rule
/// fires first and minimises the total number of products with `R` (measured over switch points
/// 1e-2…1e-12); on the full-rank ones the rate rule fires after a few tens of iterations and
/// halves the products (docs/decisions.md entry 39). Counts add up over both stages.
#[derive(Debug, Clone, PartialEq)]
pub struct PowerThenCg {
    /// Power stage (its `rel_tol` is the switch criterion).
    pub power: PhasePowerIteration,
    /// CG stage.
    pub cg: ConjugateGradient,
}

impl Default for PowerThenCg {
    fn default() -> Self {
        Self {
            power: PhasePowerIteration::default()
                .rel_tol(1e-8)
                .expect("valid")
                .max_iterations(500)
                .expect("valid")
                .max_rate(0.95)
                .expect("valid"),
            cg: ConjugateGradient::default(),
        }
    }
}

impl Solver<ComplexCircle> for PowerThenCg {
    fn solve_observed<P: Problem<c64>>(
        &self,
        m: &ComplexCircle,
        p: &mut P,
        x0: &[c64],
        observer: &mut dyn Observer,
    ) -> Result<Solution<c64>, OptError> {
        let t0 = Instant::now();
        let a = self.power.solve_observed(m, p, x0, observer)?;
        let mut b = self.cg.solve_observed(m, p, &a.point, observer)?;
        b.info.iterations += a.info.iterations;
        b.info.cost_evaluations += a.info.cost_evaluations;
        b.info.gradient_evaluations += a.info.gradient_evaluations;
        b.info.hessian_evaluations += a.info.hessian_evaluations;
        b.info.seconds = t0.elapsed().as_secs_f64();
        Ok(b)
    }
}
