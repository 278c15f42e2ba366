//! Alternating design of the phase shifters and the delays (paper §IV-B, MODEL.md §8).
//!
//! - **PS step** (delays fixed). Quadratic objectives (`paper`, `trace-known`): the form in `a` is
//!   block diagonal over RF chains, `ℓ = −Σ_i a_iᴴ R_i a_i` with `R_i = Σ_j w_j u_j u_jᴴ`
//!   (paper eq. max_pro2.2); each `R_i` (`N_t N_s` square) is maximised on the complex circle by
//!   Riemannian CG (Polak–Ribière+, Armijo; paper eqs. b_update…deta_b) from several starts
//!   (the current phases, all ones, a carrier focus on each user) and the best is kept. Other
//!   objectives: the same CG on the full objective over all `N` phases, from the current point.
//! - **TTD step** (phases fixed), one delay at a time. With the sub-array's contribution `h` taken
//!   out of `Y` (giving `Y'` and the loss gradient `G'` there), placing it back with delay `t` and a
//!   common phase `ψ` changes the loss by `Re(e^{jψ} P(t)) + const` to first order, with
//!   `P(t) = Σ_m β_m e^{j2π f_m t}`, `β_m = Σ_c conj(G'_{m,c,i}) h_{m,c}` — exactly, for the
//!   quadratic objectives. [`TtdUpdate::DelayAndPhase`] (default) minimises over `ψ` in closed
//!   form, leaving `max_t |P(t)|`: a smooth envelope, periodic in `1/Δf`, that a grid of `8M`
//!   points per period followed by golden-section refinement resolves (the carrier oscillation,
//!   period `1/f_c`, is absorbed by `ψ`). [`TtdUpdate::DelayOnly`] is the paper's plain
//!   coordinate search (`ψ = 0`): a grid of 10 points per period of the highest subcarrier over
//!   `[0, t_max]`, then golden-section refinement. [`TtdUpdate::Gradient`] is a projected
//!   gradient descent on all delays jointly. Every candidate is evaluated exactly and kept only
//!   if the loss decreases, so no step ever makes the objective worse.
//! - Alternate until the relative improvement of one PS + TTD round is below a tolerance.

use std::f64::consts::{PI, TAU};
use std::time::Instant;

use faer::{Mat, c64};
use hybrid_array::AnalogConfig;
use manifold_opt::{
    Armijo, BetaRule, ComplexCircle, ConjugateGradient, Problem, QuadraticForm, Solver, StoppingCriteria,
};

use crate::context::{ANGLE, Point, RANGE, STEER, Undefined, Workspace, ttd_phasor};
use crate::{DesignContext, DesignError, Objective};

const ZERO: c64 = c64 { re: 0.0, im: 0.0 };

/// How the TTD step updates the delays.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum TtdUpdate {
    /// Each delay with a common phase of its sub-array: `max_t |P(t)|` (MODEL §8: monotone,
    /// converges in a few alternations). The default.
    DelayAndPhase,
    /// The paper's coordinate-wise 1-D search on each delay alone, resolving the carrier period.
    DelayOnly,
    /// Projected gradient descent on all delays jointly (Armijo backtracking).
    Gradient,
}

impl TtdUpdate {
    /// The CLI name.
    pub fn name(self) -> &'static str {
        match self {
            TtdUpdate::DelayAndPhase => "delay-and-phase",
            TtdUpdate::DelayOnly => "delay-only",
            TtdUpdate::Gradient => "gradient",
        }
    }
}

/// Options of the alternation.
#[derive(Debug, Clone, PartialEq)]
pub struct DesignOptions {
    /// Largest number of PS + TTD rounds (≥ 1).
    pub max_alternations: usize,
    /// Stop when one round improves the loss by less than this fraction of its magnitude.
    pub rel_tol: f64,
    /// The TTD step.
    pub ttd_update: TtdUpdate,
    /// CG iterations per PS solve.
    pub ps_iterations: usize,
    /// Multi-start the per-chain PS solves of the quadratic objectives (MODEL §8).
    pub multi_start: bool,
}

impl Default for DesignOptions {
    fn default() -> Self {
        Self {
            max_alternations: 30,
            rel_tol: 1e-6,
            ttd_update: TtdUpdate::DelayAndPhase,
            ps_iterations: 300,
            multi_start: true,
        }
    }
}

impl DesignOptions {
    fn validate(&self) -> Result<(), DesignError> {
        if self.max_alternations == 0 {
            return Err(DesignError::InvalidParameter {
                name: "max_alternations",
                value: 0.0,
                constraint: "must be >= 1",
            });
        }
        if !(self.rel_tol.is_finite() && self.rel_tol >= 0.0) {
            return Err(DesignError::InvalidParameter {
                name: "rel_tol",
                value: self.rel_tol,
                constraint: "must be finite and >= 0",
            });
        }
        if self.ps_iterations == 0 {
            return Err(DesignError::InvalidParameter {
                name: "ps_iterations",
                value: 0.0,
                constraint: "must be >= 1",
            });
        }
        Ok(())
    }
}

/// What a design did.
#[derive(Debug, Clone, PartialEq)]
pub struct DesignInfo {
    /// The objective.
    pub objective: Objective,
    /// Its value at the start and after every round (in its own sense: never worse than the
    /// previous entry).
    pub values: Vec<f64>,
    /// Whether the relative-improvement test stopped it (otherwise the round limit did).
    pub converged: bool,
    /// Delay updates accepted over all TTD steps.
    pub ttd_accepted: usize,
    /// Seconds in PS steps.
    pub ps_seconds: f64,
    /// Seconds in TTD steps.
    pub ttd_seconds: f64,
    /// Total wall time, seconds.
    pub seconds: f64,
}

impl DesignInfo {
    /// The final value.
    ///
    /// # Panics
    /// If `values` is empty (never for a record returned by [`design`], which holds at least the
    /// start value).
    pub fn value(&self) -> f64 {
        *self.values.last().expect("at least the start value")
    }
}

/// A designed analog setting and how it was found.
#[derive(Debug, Clone, PartialEq)]
pub struct Design {
    /// The analog setting, delays canonical (each chain's smallest delay at 0, which changes no
    /// objective: MODEL §8).
    pub analog: AnalogConfig,
    /// The record of the alternation.
    pub info: DesignInfo,
}

/// Alternates PS and TTD steps from `start` (MODEL §8).
///
/// ```
/// use beamfocus::{DesignContext, DesignOptions, Objective, design};
/// use hybrid_array::{AnalogConfig, Partition};
/// use nf_channel::Scenario;
/// let sc = Scenario::table_i();
/// let p = Partition::new(256, 8, 16).unwrap();
/// let ctx = DesignContext::new(sc.ula(), sc.band(), p, 5e-9, sc.users(), &sc.noise_variances(), 256).unwrap();
/// let start = AnalogConfig::unit(p, 5e-9).unwrap();
/// let d = design(&ctx, Objective::Paper, &DesignOptions::default(), &start).unwrap();
/// assert!(d.info.value() >= d.info.values[0]);
/// ```
pub fn design(
    ctx: &DesignContext,
    objective: Objective,
    options: &DesignOptions,
    start: &AnalogConfig,
) -> Result<Design, DesignError> {
    options.validate()?;
    ctx.check(objective, start)?;
    let t0 = Instant::now();
    let mut st = State::new(ctx, objective, start)?;
    let mut info = DesignInfo {
        objective,
        values: vec![objective.loss_of(st.loss)],
        converged: false,
        ttd_accepted: 0,
        ps_seconds: 0.0,
        ttd_seconds: 0.0,
        seconds: 0.0,
    };
    let delays_matter = ctx.max_delay_s() > 0.0 && ctx.subcarriers() > 1;
    for _ in 0..options.max_alternations {
        let before = st.loss;
        let tp = Instant::now();
        st.ps_step(options)?;
        info.ps_seconds += tp.elapsed().as_secs_f64();
        if delays_matter {
            let tt = Instant::now();
            info.ttd_accepted += match options.ttd_update {
                TtdUpdate::DelayAndPhase => st.ttd_coordinate(true)?,
                TtdUpdate::DelayOnly => st.ttd_coordinate(false)?,
                TtdUpdate::Gradient => st.ttd_gradient()?,
            };
            info.ttd_seconds += tt.elapsed().as_secs_f64();
        }
        info.values.push(objective.loss_of(st.loss));
        if before - st.loss <= options.rel_tol * before.abs() {
            info.converged = true;
            break;
        }
    }
    let analog = st.to_config(start)?;
    info.seconds = t0.elapsed().as_secs_f64();
    Ok(Design { analog, info })
}

/// Runs [`design`] from every start whose objective is defined and keeps the best result.
pub fn design_best_of(
    ctx: &DesignContext,
    objective: Objective,
    options: &DesignOptions,
    starts: &[AnalogConfig],
) -> Result<Design, DesignError> {
    let t0 = Instant::now();
    let mut best: Option<Design> = None;
    let mut last_err = None;
    for s in starts {
        match design(ctx, objective, options, s) {
            Ok(d) => {
                let better = best
                    .as_ref()
                    .is_none_or(|b| objective.loss_of(d.info.value()) < objective.loss_of(b.info.value()));
                if better {
                    best = Some(d);
                }
            }
            Err(e @ DesignError::UndefinedAtStart { .. }) => last_err = Some(e),
            Err(e) => return Err(e),
        }
    }
    let mut best = best.ok_or_else(|| last_err.unwrap_or(DesignError::NoStarts))?;
    best.info.seconds = t0.elapsed().as_secs_f64();
    Ok(best)
}

/// The alternation's state: the point, its pipeline buffers and its loss.
struct State<'a> {
    ctx: &'a DesignContext,
    objective: Objective,
    point: Point,
    ws: Workspace,
    loss: f64,
}

impl<'a> State<'a> {
    fn new(ctx: &'a DesignContext, objective: Objective, start: &AnalogConfig) -> Result<Self, DesignError> {
        let point = Point::from_config(start);
        let mut ws = Workspace::default();
        ctx.set_delays(&point.delays, &mut ws);
        ctx.forward(objective, &point.ps, &mut ws);
        let loss = ctx.loss(objective, &mut ws, false).map_err(|Undefined(reason)| {
            DesignError::UndefinedAtStart { objective: objective.name(), reason }
        })?;
        Ok(Self { ctx, objective, point, ws, loss })
    }

    fn refresh(&mut self) -> Result<f64, Undefined> {
        self.ctx.forward(self.objective, &self.point.ps, &mut self.ws);
        self.ctx.loss(self.objective, &mut self.ws, false)
    }

    /// [`Self::refresh`] at a point that was defined before the last rounding step; a point that
    /// rounding made undefined is a typed error, not a panic.
    fn resync(&mut self) -> Result<f64, DesignError> {
        let objective = self.objective.name();
        self.refresh().map_err(|Undefined(reason)| DesignError::BecameUndefined { objective, reason })
    }

    fn cg(&self, iterations: usize) -> ConjugateGradient {
        ConjugateGradient::new(BetaRule::PolakRibiere).line_search(Armijo::default()).stopping(
            StoppingCriteria::default()
                .max_iterations(iterations)
                .and_then(|s| s.grad_norm_abs(0.0))
                .and_then(|s| s.grad_norm_rel(1e-9))
                .and_then(|s| s.rel_cost_change(1e-12))
                .expect("valid stopping criteria"),
        )
    }

    fn ps_step(&mut self, options: &DesignOptions) -> Result<(), DesignError> {
        let before = self.point.ps.clone();
        if self.objective.is_quadratic() {
            self.ps_quadratic(options)?;
        } else {
            let mut prob = FullProblem {
                ctx: self.ctx,
                objective: self.objective,
                ws: self.ws.clone(),
                egrad_ps: vec![ZERO; self.point.ps.len()],
            };
            let sol = self.cg(options.ps_iterations).solve(
                &ComplexCircle::new(self.point.ps.len()),
                &mut prob,
                &self.point.ps,
            )?;
            if sol.cost < self.loss {
                self.point.ps = sol.point;
            }
        }
        match self.refresh() {
            Ok(l) if l <= self.loss => self.loss = l,
            _ => {
                // Rounding in the final re-evaluation must never make a step worse.
                self.point.ps = before;
                self.resync()?;
            }
        }
        Ok(())
    }

    /// The quadratic terms `(m, columns, weight)` with `ℓ = −Σ w |Σ_c y_{m,c}|²`.
    fn quadratic_terms(&self) -> Vec<(usize, [Option<usize>; 2], f64)> {
        let ctx = self.ctx;
        let mut t = Vec::new();
        for m in 0..ctx.subcarriers() {
            for (k, u) in ctx.users().iter().enumerate() {
                let (r, a) = (ctx.col(RANGE, k), ctx.col(ANGLE, k));
                match self.objective {
                    Objective::Paper => t.push((m, [Some(r), Some(a)], 1.0)),
                    Objective::TraceKnown => {
                        let w = ctx.fim_weight(m);
                        t.push((m, [Some(r), None], w));
                        t.push((m, [Some(a), None], w / u.range_m.powi(2)));
                    }
                    _ => unreachable!("not a quadratic objective"),
                }
            }
        }
        t
    }

    fn ps_quadratic(&mut self, options: &DesignOptions) -> Result<(), DesignError> {
        let ctx = self.ctx;
        let part = ctx.partition();
        let (e, ns, gg) = (part.elements_per_chain(), part.elements_per_ttd(), part.ttds());
        let terms = self.quadratic_terms();
        let mc = ctx.subcarriers() / 2;
        let solver = self.cg(options.ps_iterations);
        let manifold = ComplexCircle::new(e);
        for i in 0..part.rf_chains() {
            let lo = i * e;
            // R_i = Σ_j w_j u_j u_jᴴ, u_p = conj(τ_{m,g(n)} Σ_c x_{m,c,n}), n = lo + p.
            let u = Mat::from_fn(e, terms.len(), |p, j| {
                let (m, cols, _) = terms[j];
                let n = lo + p;
                let x: c64 = cols.iter().flatten().map(|&c| ctx.column(m, c)[n]).sum();
                (self.ws.tau[m * gg + n / ns] * x).conj()
            });
            let mut uw = u.clone();
            for (j, t) in terms.iter().enumerate() {
                for p in 0..e {
                    uw[(p, j)] *= t.2;
                }
            }
            let r = &uw * u.adjoint();
            let mut q = QuadraticForm::maximize_dense(r.as_ref());
            let current = self.point.ps[lo..lo + e].to_vec();
            let mut starts = vec![current.clone()];
            if options.multi_start {
                starts.push(vec![c64::new(1.0, 0.0); e]);
                for k in 0..ctx.users().len() {
                    let x = ctx.column(mc, ctx.col(STEER, k));
                    starts.push(
                        (0..e)
                            .map(|p| {
                                let n = lo + p;
                                let v = self.ws.tau[mc * gg + n / ns] * x[n];
                                c64::from_polar(1.0, -v.arg())
                            })
                            .collect(),
                    );
                }
            }
            let mut best = (q.value(&current), current);
            for s in &starts {
                let sol = solver.solve(&manifold, &mut q, s)?;
                let v = q.value(&sol.point);
                if v > best.0 {
                    best = (v, sol.point);
                }
            }
            self.point.ps[lo..lo + e].copy_from_slice(&best.1);
        }
        Ok(())
    }

    /// Coordinate-wise TTD step over every delay; returns the number of accepted updates.
    fn ttd_coordinate(&mut self, with_phase: bool) -> Result<usize, DesignError> {
        let ctx = self.ctx;
        let cols: Vec<usize> = DesignContext::kinds(self.objective)
            .iter()
            .flat_map(|&kind| (0..ctx.users().len()).map(move |k| ctx.col(kind, k)))
            .collect();
        let accepted = (0..ctx.partition().ttds()).filter(|&q| self.ttd_update(q, with_phase, &cols)).count();
        // Re-synchronise Y with the updated h and τ (removes the rounding of the in-place updates).
        if accepted > 0 {
            renormalise(&mut self.point.ps);
            self.loss = self.resync()?;
        }
        Ok(accepted)
    }

    /// Updates delay `q` (and with `with_phase` the common phase of its sub-array); returns
    /// whether the update was accepted (the exact loss decreased).
    fn ttd_update(&mut self, q: usize, with_phase: bool, cols: &[usize]) -> bool {
        let ctx = self.ctx;
        let part = ctx.partition();
        let (mm, cc, nd, gg, ns) =
            (ctx.subcarriers(), ctx.cols(), part.rf_chains(), part.ttds(), part.elements_per_ttd());
        let i = q / part.ttds_per_chain();
        let freqs = ctx.frequencies();
        let nc = cols.len();
        // Y' = Y − τ h (saving Y's chain-i entries).
        let mut saved = vec![ZERO; mm * nc];
        for m in 0..mm {
            for (j, &c) in cols.iter().enumerate() {
                let yi = (m * cc + c) * nd + i;
                saved[m * nc + j] = self.ws.y[yi];
                self.ws.y[yi] -= self.ws.tau[m * gg + q] * self.ws.h[(m * cc + c) * gg + q];
            }
        }
        let restore = |ws: &mut Workspace| {
            for m in 0..mm {
                for (j, &c) in cols.iter().enumerate() {
                    ws.y[(m * cc + c) * nd + i] = saved[m * nc + j];
                }
            }
        };
        if ctx.loss(self.objective, &mut self.ws, true).is_err() {
            // Without the sub-array the objective is undefined: linearise at Y instead.
            restore(&mut self.ws);
            if ctx.loss(self.objective, &mut self.ws, true).is_err() {
                return false;
            }
            for m in 0..mm {
                for &c in cols {
                    self.ws.y[(m * cc + c) * nd + i] -=
                        self.ws.tau[m * gg + q] * self.ws.h[(m * cc + c) * gg + q];
                }
            }
        }
        let beta: Vec<c64> = (0..mm)
            .map(|m| {
                cols.iter()
                    .map(|&c| self.ws.g[(m * cc + c) * nd + i].conj() * self.ws.h[(m * cc + c) * gg + q])
                    .sum()
            })
            .collect();
        let t_max = ctx.max_delay_s();
        let (t_new, psi) = if with_phase {
            let (t, p) = max_envelope(freqs, &beta, t_max.min(1.0 / (freqs[1] - freqs[0])));
            (t, PI - p.arg())
        } else {
            (min_real_part(freqs, &beta, t_max), 0.0)
        };
        let rot = c64::from_polar(1.0, psi);
        for m in 0..mm {
            let tau = ttd_phasor(freqs[m], t_new) * rot;
            for &c in cols {
                self.ws.y[(m * cc + c) * nd + i] += tau * self.ws.h[(m * cc + c) * gg + q];
            }
        }
        match ctx.loss(self.objective, &mut self.ws, false) {
            Ok(l) if l < self.loss => {
                self.loss = l;
                self.point.delays[q] = t_new;
                for m in 0..mm {
                    self.ws.tau[m * gg + q] = ttd_phasor(freqs[m], t_new);
                    for &c in cols {
                        self.ws.h[(m * cc + c) * gg + q] *= rot;
                    }
                }
                for a in &mut self.point.ps[q * ns..(q + 1) * ns] {
                    *a *= rot;
                }
                true
            }
            _ => {
                restore(&mut self.ws);
                false
            }
        }
    }

    /// Projected gradient descent on all delays jointly; returns the accepted steps.
    fn ttd_gradient(&mut self) -> Result<usize, DesignError> {
        let ctx = self.ctx;
        let t_max = ctx.max_delay_s();
        let f_max = ctx.frequencies().iter().copied().fold(0.0, f64::max);
        let mut accepted = 0;
        for _ in 0..20 {
            ctx.set_delays(&self.point.delays, &mut self.ws);
            ctx.forward(self.objective, &self.point.ps, &mut self.ws);
            if ctx.loss(self.objective, &mut self.ws, true).is_err() {
                break;
            }
            let grad = ctx.delay_gradient(self.objective, &self.ws);
            let gmax = grad.iter().fold(0.0f64, |a, g| a.max(g.abs()));
            if !(gmax > 0.0) {
                break;
            }
            // First trial: the largest delay moves by an eighth of a carrier period.
            let slope: f64 = grad.iter().map(|g| g * g).sum();
            let mut s = 1.0 / (8.0 * f_max * gmax);
            let mut done = false;
            for _ in 0..30 {
                let trial: Vec<f64> =
                    self.point.delays.iter().zip(&grad).map(|(t, g)| (t - s * g).clamp(0.0, t_max)).collect();
                ctx.set_delays(&trial, &mut self.ws);
                ctx.forward(self.objective, &self.point.ps, &mut self.ws);
                if let Ok(l) = ctx.loss(self.objective, &mut self.ws, false)
                    && l <= self.loss - 1e-4 * s * slope
                    && l < self.loss
                {
                    self.loss = l;
                    self.point.delays = trial;
                    accepted += 1;
                    done = true;
                    break;
                }
                s *= 0.5;
            }
            if !done {
                break;
            }
        }
        ctx.set_delays(&self.point.delays, &mut self.ws);
        self.loss = self.resync()?;
        Ok(accepted)
    }

    fn to_config(&self, template: &AnalogConfig) -> Result<AnalogConfig, DesignError> {
        let part = self.ctx.partition();
        let nt = part.ttds_per_chain();
        let mut delays = self.point.delays.clone();
        for row in delays.chunks_mut(nt) {
            let lo = row.iter().copied().fold(f64::INFINITY, f64::min);
            for t in row {
                *t = (*t - lo).max(0.0);
            }
        }
        let phases = self.point.ps.iter().map(|a| a.arg().rem_euclid(TAU)).collect();
        Ok(AnalogConfig::new(part, phases, delays, template.max_delay_s().max(self.ctx.max_delay_s()))?)
    }
}

fn renormalise(ps: &mut [c64]) {
    for a in ps {
        *a /= a.norm();
    }
}

/// The full objective as a function of the phase shifters, delays fixed (for manifold-opt).
struct FullProblem<'a> {
    ctx: &'a DesignContext,
    objective: Objective,
    ws: Workspace,
    egrad_ps: Vec<c64>,
}

impl Problem<c64> for FullProblem<'_> {
    fn cost_and_egrad(&mut self, x: &[c64], egrad: &mut [c64]) -> f64 {
        self.ctx.forward(self.objective, x, &mut self.ws);
        match self.ctx.loss(self.objective, &mut self.ws, true) {
            Ok(l) => {
                self.ctx.backward_ps(self.objective, &mut self.ws, &mut self.egrad_ps);
                egrad.copy_from_slice(&self.egrad_ps);
                l
            }
            Err(_) => {
                egrad.fill(ZERO);
                f64::INFINITY
            }
        }
    }
}

/// `Σ_m β_m z^m` by Horner's rule.
fn horner(beta: &[c64], z: c64) -> c64 {
    beta.iter().rev().fold(ZERO, |acc, b| acc * z + b)
}

/// `P(t) = Σ_m β_m e^{j2π f_m t} = e^{j2π f_0 t} Σ_m β_m z^m`, `z = e^{j2π Δf t}` (the `f_m` are
/// equally spaced, MODEL §2): two exponentials and `M` products instead of `M` exponentials.
fn trig_sum(freqs: &[f64], beta: &[c64], t: f64) -> c64 {
    let mm = freqs.len();
    if mm == 1 {
        return beta[0] * ttd_phasor(freqs[0], t);
    }
    let df = (freqs[mm - 1] - freqs[0]) / (mm - 1) as f64;
    ttd_phasor(freqs[0], t) * horner(beta, ttd_phasor(df, t))
}

/// `|P(t)|²` (the common carrier factor has unit modulus).
fn envelope2(freqs: &[f64], beta: &[c64], t: f64) -> f64 {
    let mm = freqs.len();
    let df = (freqs[mm - 1] - freqs[0]) / (mm - 1) as f64;
    horner(beta, ttd_phasor(df, t)).norm_sqr()
}

/// Golden-section search for the maximum of `f` on `[lo, hi]` (60 iterations: the bracket shrinks
/// by `0.618⁶⁰ ≈ 3·10⁻¹³`).
fn golden_max(lo: f64, hi: f64, f: impl Fn(f64) -> f64) -> (f64, f64) {
    let r = 0.5 * (5f64.sqrt() - 1.0);
    let (mut a, mut b) = (lo, hi);
    let mut x1 = b - r * (b - a);
    let mut x2 = a + r * (b - a);
    let (mut f1, mut f2) = (f(x1), f(x2));
    for _ in 0..60 {
        if f1 >= f2 {
            b = x2;
            x2 = x1;
            f2 = f1;
            x1 = b - r * (b - a);
            f1 = f(x1);
        } else {
            a = x1;
            x1 = x2;
            f1 = f2;
            x2 = a + r * (b - a);
            f2 = f(x2);
        }
    }
    if f1 >= f2 { (x1, f1) } else { (x2, f2) }
}

/// `argmax_{t ∈ [0, t_hi]} |P(t)|` and `P` there. The envelope is a trigonometric polynomial of
/// degree `M − 1` in `Δf·t`: a grid of 8 points per period of its highest harmonic, then
/// golden-section refinement of every grid local maximum (two peaks of nearly equal height can
/// swap order on the grid).
pub(crate) fn max_envelope(freqs: &[f64], beta: &[c64], t_hi: f64) -> (f64, c64) {
    let mm = freqs.len();
    let span = freqs[mm - 1] - freqs[0];
    if !(t_hi > 0.0 && span > 0.0) {
        return (0.0, trig_sum(freqs, beta, 0.0));
    }
    let q = ((8.0 * span * t_hi).ceil() as usize).max(8);
    let step = t_hi / q as f64;
    let v: Vec<f64> = (0..=q).map(|j| envelope2(freqs, beta, j as f64 * step)).collect();
    let (mut best_t, mut best_v) = (0.0, f64::NEG_INFINITY);
    for j in 0..=q {
        let left = j == 0 || v[j - 1] <= v[j];
        let right = j == q || v[j + 1] <= v[j];
        if !(left && right) {
            continue;
        }
        let t0 = j as f64 * step;
        let (lo, hi) = ((t0 - step).max(0.0), (t0 + step).min(t_hi));
        let (t, val) = golden_max(lo, hi, |t| envelope2(freqs, beta, t));
        let (t, val) = if val >= v[j] { (t, val) } else { (t0, v[j]) };
        if val > best_v {
            (best_t, best_v) = (t, val);
        }
    }
    (best_t, trig_sum(freqs, beta, best_t))
}

/// `argmin_{t ∈ [0, t_max]} Re P(t)`: a grid of 10 points per period of the highest subcarrier
/// (phasor recurrence, re-seeded every 64 points), then golden-section refinement of every grid
/// local minimum within `1 − cos(π/10) ≈ 4.9 %` of `Σ|β_m|` of the best grid value (a grid of
/// that density cannot miss a peak by more).
pub(crate) fn min_real_part(freqs: &[f64], beta: &[c64], t_max: f64) -> f64 {
    let f_max = freqs.iter().copied().fold(0.0, f64::max);
    if !(t_max > 0.0) {
        return 0.0;
    }
    let q = ((10.0 * f_max * t_max).ceil() as usize).max(8);
    let step = t_max / q as f64;
    let w: Vec<c64> = freqs.iter().map(|&f| ttd_phasor(f, step)).collect();
    let mut z: Vec<c64> = beta.to_vec();
    let mut v = Vec::with_capacity(q + 1);
    for j in 0..=q {
        if j % 64 == 0 && j > 0 {
            let t = j as f64 * step;
            for ((zv, &f), b) in z.iter_mut().zip(freqs).zip(beta) {
                *zv = b * ttd_phasor(f, t);
            }
        }
        v.push(z.iter().map(|c| c.re).sum::<f64>());
        for (zv, wv) in z.iter_mut().zip(&w) {
            *zv *= wv;
        }
    }
    let grid_best = v.iter().copied().fold(f64::INFINITY, f64::min);
    let slack = (1.0 - (std::f64::consts::PI / 10.0).cos()) * beta.iter().map(|b| b.norm()).sum::<f64>();
    let (mut best_t, mut best_v) = (0.0, f64::INFINITY);
    for j in 0..=q {
        let left = j == 0 || v[j - 1] >= v[j];
        let right = j == q || v[j + 1] >= v[j];
        if !(left && right && v[j] <= grid_best + slack) {
            continue;
        }
        let t0 = j as f64 * step;
        let (lo, hi) = ((t0 - step).max(0.0), (t0 + step).min(t_max));
        let (t, neg) = golden_max(lo, hi, |t| -trig_sum(freqs, beta, t).re);
        let (t, val) = if -neg <= v[j] { (t, -neg) } else { (t0, v[j]) };
        if val < best_v {
            (best_t, best_v) = (t, val);
        }
    }
    best_t
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The envelope search against a dense brute force: 200 random trigonometric sums with
    /// `M = 12`, Table I frequencies; the brute force samples 40 000 points over one `1/Δf`.
    /// Tolerance: the brute-force grid itself is within `(π·40 000⁻¹·M)²/2 ≈ 4·10⁻⁷` of the
    /// true maximum (relative, second order), so the search must reach at least `1 − 10⁻⁶` of it.
    #[test]
    fn envelope_search_matches_dense_brute_force() {
        use rand::{RngExt, SeedableRng};
        let freqs: Vec<f64> = (0..12).map(|m| 300e9 + (m as f64 - 5.5) * 2.5e9).collect();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        for _ in 0..200 {
            let beta: Vec<c64> =
                (0..12).map(|_| c64::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0))).collect();
            let period = 1.0 / 2.5e9;
            let (t, p) = max_envelope(&freqs, &beta, period);
            let brute = (0..=40_000)
                .map(|j| trig_sum(&freqs, &beta, j as f64 * period / 40_000.0).norm())
                .fold(0.0, f64::max);
            assert!(p.norm() >= brute * (1.0 - 1e-6), "{} < {brute}", p.norm());
            assert!((0.0..=period).contains(&t));
        }
    }

    /// The plain delay search against a dense brute force over `[0, 0.2 ns]` (60 points per
    /// carrier period: the brute force is within `(2π/60)²/2 ≈ 0.55 %` of a peak's height, so
    /// the search must reach the brute-force minimum of `Re P` to within 1 % of `Σ|β|`).
    #[test]
    fn delay_only_search_matches_dense_brute_force() {
        use rand::{RngExt, SeedableRng};
        let freqs: Vec<f64> = (0..4).map(|m| 300e9 + (m as f64 - 1.5) * 7.5e9).collect();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(8);
        for _ in 0..50 {
            let beta: Vec<c64> =
                (0..4).map(|_| c64::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0))).collect();
            let t_max = 0.2e-9;
            let t = min_real_part(&freqs, &beta, t_max);
            let brute = (0..=(60.0 * 311e9 * t_max) as usize)
                .map(|j| trig_sum(&freqs, &beta, j as f64 / (60.0 * 311e9)).re)
                .fold(f64::INFINITY, f64::min);
            let scale: f64 = beta.iter().map(|b| b.norm()).sum();
            assert!(trig_sum(&freqs, &beta, t).re <= brute + 0.01 * scale);
            assert!((0.0..=t_max).contains(&t));
        }
    }
    fn small_ctx(t_max: f64) -> DesignContext {
        let ula = nf_channel::Ula::new(32, 0.5e-3).unwrap();
        let band = nf_channel::Band::new(300e9, 30e9, 4).unwrap();
        let users = [nf_channel::Polar::new(0.6, 0.3), nf_channel::Polar::new(0.8, -0.25)];
        let nv = nf_channel::signal::noise_variances(
            &band.frequencies_hz(),
            &users,
            nf_channel::Snr::from_db(0.0).unwrap(),
        );
        let p = hybrid_array::Partition::new(32, 4, 4).unwrap();
        DesignContext::new(&ula, &band, p, t_max, &users, &nv, 16).unwrap()
    }

    fn loss_with(ctx: &DesignContext, obj: Objective, base: &Point, q: usize, t: f64, psi: f64) -> f64 {
        let ns = ctx.partition().elements_per_ttd();
        let mut p = base.clone();
        p.delays[q] = t;
        for a in &mut p.ps[q * ns..(q + 1) * ns] {
            *a *= c64::from_polar(1.0, psi);
        }
        let mut ws = Workspace::default();
        ctx.set_delays(&p.delays, &mut ws);
        ctx.forward(obj, &p.ps, &mut ws);
        ctx.loss(obj, &mut ws, false).unwrap()
    }

    /// One delay-and-phase update against a dense brute force over `(t, ψ)` for the quadratic
    /// objectives (where the update is exact): `t` on 1000 points over one `1/Δf` and `ψ` on 120,
    /// then a local grid 100× finer around the best. The update must be at least as good as the
    /// brute force up to `1e-9` of the loss's magnitude (an exact optimum cannot be beaten by a grid).
    #[test]
    fn delay_and_phase_update_matches_dense_brute_force() {
        use rand::SeedableRng;
        let ctx = small_ctx(5e-9);
        let spacing = ctx.frequencies()[1] - ctx.frequencies()[0];
        for (seed, obj) in [(1u64, Objective::Paper), (2, Objective::TraceKnown)] {
            let a = AnalogConfig::random(
                ctx.partition(),
                5e-9,
                &mut rand_chacha::ChaCha8Rng::seed_from_u64(seed),
            )
            .unwrap();
            for q in [0usize, 15] {
                let mut st = State::new(&ctx, obj, &a).unwrap();
                let base = st.point.clone();
                let cols: Vec<usize> = DesignContext::kinds(obj)
                    .iter()
                    .flat_map(|&kind| (0..2).map(move |k| kind * 2 + k))
                    .collect();
                st.ttd_update(q, true, &cols);
                let ours = loss_with(&ctx, obj, &st.point, q, st.point.delays[q], 0.0);
                assert!((ours - st.loss).abs() <= 1e-12 * ours.abs());
                let period = 1.0 / spacing;
                let (mut bt, mut bp, mut bl) = (0.0, 0.0, f64::INFINITY);
                for j in 0..1000 {
                    let t = j as f64 * period / 1000.0;
                    for k in 0..120 {
                        let psi = k as f64 * TAU / 120.0;
                        let l = loss_with(&ctx, obj, &base, q, t, psi);
                        if l < bl {
                            (bt, bp, bl) = (t, psi, l);
                        }
                    }
                }
                for j in -50..=50 {
                    let t = (bt + j as f64 * period / 50_000.0).max(0.0);
                    for k in -50..=50 {
                        let psi = bp + k as f64 * TAU / 6_000.0;
                        bl = bl.min(loss_with(&ctx, obj, &base, q, t, psi));
                    }
                }
                assert!(ours <= bl + 1e-9 * bl.abs(), "{obj} q {q}: ours {ours} brute {bl}");
            }
        }
    }

    /// The paper's delay-only update against a brute force over `[0, t_max]` at 100 points per
    /// period of the highest subcarrier (`t_max = 0.2 ns`): at least as good up to 1e-9 relative
    /// (the brute force is within `(2π/100)²/2 ≈ 2e-3` of a peak's height).
    #[test]
    fn delay_only_update_matches_dense_brute_force() {
        use rand::SeedableRng;
        let t_max = 0.2e-9;
        let ctx = small_ctx(t_max);
        let f_max = ctx.frequencies()[3];
        let a = AnalogConfig::random(ctx.partition(), t_max, &mut rand_chacha::ChaCha8Rng::seed_from_u64(3))
            .unwrap();
        for q in [1usize, 8] {
            let mut st = State::new(&ctx, Objective::Paper, &a).unwrap();
            let base = st.point.clone();
            let cols: Vec<usize> =
                [RANGE, ANGLE].iter().flat_map(|&kind| (0..2).map(move |k| kind * 2 + k)).collect();
            st.ttd_update(q, false, &cols);
            let ours = st.loss;
            let n = (100.0 * f_max * t_max) as usize;
            let brute = (0..=n)
                .map(|j| loss_with(&ctx, Objective::Paper, &base, q, j as f64 * t_max / n as f64, 0.0))
                .fold(f64::INFINITY, f64::min);
            let start = loss_with(&ctx, Objective::Paper, &base, q, base.delays[q], 0.0);
            assert!(ours <= start);
            assert!(ours <= brute + 1e-9 * brute.abs(), "q {q}: ours {ours} brute {brute}");
        }
    }
}
