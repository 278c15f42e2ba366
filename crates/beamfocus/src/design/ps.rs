//! The PS step of the alternation (docs/model.md §8): per-chain Riemannian CG on the quadratic
//! objectives' block-diagonal forms from several starts, full CG on the others.

use faer::{Mat, c64};
use manifold_opt::{ComplexCircle, Problem, QuadraticForm, Solver, TrialCost};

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
                kept: None,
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
/// [`DesignContext::forward`] and [`DesignContext::backward_ps`]). Line-search trial points get
/// the loss alone ([`Problem::cost`]); the accepted one's gradient reuses its forward pass.
struct FullProblem<'a> {
    ctx: &'a DesignContext,
    objective: Objective,
    kernel: PsKernel,
    ws: Workspace,
    /// The point and loss of the last [`Problem::cost`] call, whose forward pass and `ψ` are in
    /// `ws` (`None` when that loss was undefined or no such call was made).
    kept: Option<(Vec<c64>, f64)>,
}

impl Problem<c64> for FullProblem<'_> {
    fn cost(&mut self, x: &[c64], egrad: &mut [c64]) -> TrialCost {
        #[cfg(test)]
        if super::COMBINED_TRIALS.get() {
            return TrialCost::WithGradient(self.cost_and_egrad(x, egrad));
        }
        let _ = egrad;
        self.kernel.forward(x, &mut self.ws.y);
        match self.ctx.loss_keep(self.objective, &mut self.ws) {
            Ok(l) => {
                match &mut self.kept {
                    Some((p, v)) => {
                        p.copy_from_slice(x);
                        *v = l;
                    }
                    None => self.kept = Some((x.to_vec(), l)),
                }
                TrialCost::CostOnly(l)
            }
            Err(_) => {
                self.kept = None;
                TrialCost::CostOnly(f64::INFINITY)
            }
        }
    }

    fn cost_and_egrad(&mut self, x: &[c64], egrad: &mut [c64]) -> f64 {
        if let Some((p, l)) = &self.kept
            && p.as_slice() == x
        {
            let l = *l;
            self.ctx.gradient_of_kept(self.objective, &mut self.ws);
            self.kernel.backward(&self.ws.g, egrad);
            return l;
        }
        // Any other point: the whole evaluation (and `ws` no longer holds the kept one's pass).
        self.kept = None;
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

#[cfg(test)]
mod tests {
    //! Cost-only line-search trials ([`manifold_opt::TrialCost::CostOnly`]) against trials that
    //! pay for their gradient: the same designs, bit for bit (`==`), for every objective on a
    //! linear and a planar array, point and robust.

    use hybrid_array::{AnalogConfig, Partition};
    use nf_channel::{Band, Polar, Snr, Spherical, Ula, Ura};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    use crate::design::COMBINED_TRIALS;
    use crate::{
        Design, DesignContext, DesignOptions, Objective, PlanarPositionPrior, PositionPrior, RobustContext,
        design, design_robust,
    };

    /// The design with cost-only trials and with combined ones.
    fn both(run: impl Fn() -> Design) -> (Design, Design) {
        COMBINED_TRIALS.set(false);
        let fast = run();
        COMBINED_TRIALS.set(true);
        let reference = run();
        COMBINED_TRIALS.set(false);
        (fast, reference)
    }

    fn assert_same(what: &str, (a, b): (Design, Design)) {
        assert!(a.analog.phases_rad() == b.analog.phases_rad(), "{what}: phases differ");
        assert!(a.analog.delays_s() == b.analog.delays_s(), "{what}: delays differ");
        assert!(a.info.values == b.info.values, "{what}: values differ");
        assert_eq!(a.info.ttd_accepted, b.info.ttd_accepted, "{what}");
    }

    fn start(p: Partition, t_max: f64, seed: u64) -> AnalogConfig {
        AnalogConfig::random(p, t_max, &mut ChaCha8Rng::seed_from_u64(seed)).unwrap()
    }

    #[test]
    fn cost_only_trials_give_the_same_designs_on_a_linear_array() {
        let ula = Ula::new(32, 0.5e-3).unwrap();
        let band = Band::new(300e9, 30e9, 4).unwrap();
        let users = [Polar::new(0.6, 0.3), Polar::new(0.8, -0.25)];
        let nv =
            nf_channel::signal::noise_variances(&band.frequencies_hz(), &users, Snr::from_db(0.0).unwrap());
        let p = Partition::new(32, 4, 4).unwrap();
        let ctx = DesignContext::new(&ula, &band, p, 5e-9, &users, &nv, 16).unwrap();
        let o = DesignOptions::default();
        let a0 = start(p, 5e-9, 3);
        for obj in Objective::ALL {
            assert_same(obj.name(), both(|| design(&ctx, obj, &o, &a0).unwrap()));
        }
        let prior = PositionPrior::isotropic(users.to_vec(), 0.05).unwrap();
        for obj in Objective::ROBUST {
            let r = RobustContext::new(&ula, &band, p, 5e-9, &prior, 4, &nv, 16, obj).unwrap();
            assert_same(obj.name(), both(|| design_robust(&r, &o, &a0).unwrap()));
        }
    }

    #[test]
    fn cost_only_trials_give_the_same_designs_on_a_planar_array() {
        let ura = Ura::new(8, 4, 0.5e-3, 0.5e-3).unwrap();
        let band = Band::new(300e9, 30e9, 4).unwrap();
        let users = vec![Spherical::new(0.05, 0.3, 0.2), Spherical::new(0.08, -0.25, -0.15)];
        let polar: Vec<Polar> = users.iter().map(|u| u.azimuthal()).collect();
        let nv =
            nf_channel::signal::noise_variances(&band.frequencies_hz(), &polar, Snr::from_db(0.0).unwrap());
        let p = Partition::new(32, 4, 4).unwrap();
        let ctx = DesignContext::new_planar(&ura, &band, p, 5e-9, &users, &nv, 16).unwrap();
        let o = DesignOptions::default();
        let a0 = start(p, 5e-9, 4);
        for obj in Objective::ALL {
            assert_same(obj.name(), both(|| design(&ctx, obj, &o, &a0).unwrap()));
        }
        let prior = PlanarPositionPrior::isotropic(users.clone(), 0.005).unwrap();
        for obj in Objective::ROBUST {
            let r = RobustContext::new_planar(&ura, &band, p, 5e-9, &prior, 4, &nv, 16, obj).unwrap();
            assert_same(obj.name(), both(|| design_robust(&r, &o, &a0).unwrap()));
        }
    }
}
