//! The PS step of the alternation (docs/model.md §8): per-chain Riemannian CG on the quadratic
//! objectives' block-diagonal forms from several starts, full CG on the others.

use faer::{Mat, c64};
use manifold_opt::{ComplexCircle, Problem, QuadraticForm, Solver};

use super::{DesignOptions, State, ZERO};
use crate::context::{ANGLE, ELEV, RANGE, STEER, Workspace};
use crate::kernel::PsKernel;
use crate::{DesignContext, DesignError, Objective};

impl State<'_> {
    pub(super) fn ps_step(&mut self, options: &DesignOptions) -> Result<(), DesignError> {
        let before = self.point.ps.clone();
        if self.objective.is_quadratic() {
            self.ps_quadratic(options)?;
        } else {
            let mut prob = FullProblem {
                ctx: self.ctx,
                objective: self.objective,
                kernel: PsKernel::new(self.ctx, self.objective, &self.ws.tau),
                ws: self.ws.clone(),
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
    pub(super) fn quadratic_terms(&self) -> Vec<(usize, [Option<usize>; 3], f64)> {
        let ctx = self.ctx;
        // On a planar array the elevation column joins (docs/model.md §10).
        let planar = ctx.ura().is_some();
        let mut t = Vec::new();
        for m in 0..ctx.subcarriers() {
            for k in 0..ctx.users().len() {
                let (r, a) = (ctx.col(RANGE, k), ctx.col(ANGLE, k));
                let e = planar.then(|| ctx.col(ELEV, k));
                match self.objective {
                    Objective::Paper => t.push((m, [Some(r), Some(a), e], 1.0)),
                    Objective::TraceKnown => {
                        let w = ctx.fim_weight(m);
                        let metric = ctx.metric(k);
                        t.push((m, [Some(r), None, None], w));
                        t.push((m, [Some(a), None, None], w / metric[1]));
                        if let Some(e) = e {
                            t.push((m, [Some(e), None, None], w / metric[2]));
                        }
                    }
                    _ => unreachable!("not a quadratic objective"),
                }
            }
        }
        t
    }

    pub(super) fn ps_quadratic(&mut self, options: &DesignOptions) -> Result<(), DesignError> {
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
}

/// The full objective as a function of the phase shifters, delays fixed (for manifold-opt): the
/// forward map and its adjoint through [`PsKernel`] (bit for bit those of
/// [`DesignContext::forward`] and [`DesignContext::backward_ps`]).
struct FullProblem<'a> {
    ctx: &'a DesignContext,
    objective: Objective,
    kernel: PsKernel,
    ws: Workspace,
}

impl Problem<c64> for FullProblem<'_> {
    fn cost_and_egrad(&mut self, x: &[c64], egrad: &mut [c64]) -> f64 {
        self.kernel.forward(x, &mut self.ws.y);
        match self.ctx.loss_and_grad(self.objective, &mut self.ws) {
            Ok(l) => {
                self.kernel.backward(&self.ws.g, egrad);
                l
            }
            Err(_) => {
                egrad.fill(ZERO);
                f64::INFINITY
            }
        }
    }
}
