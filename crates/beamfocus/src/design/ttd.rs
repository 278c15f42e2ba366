//! The TTD step of the alternation (docs/model.md §8): one delay at a time with a common
//! sub-array phase ([`TtdUpdate::DelayAndPhase`]), the paper's plain delay search
//! ([`TtdUpdate::DelayOnly`]), or projected gradient descent on all delays
//! ([`TtdUpdate::Gradient`]). Every candidate is evaluated exactly and kept only if it lowers
//! the loss.

use std::f64::consts::PI;

use faer::c64;

use super::search::{EnvelopeGrid, max_envelope_on, min_real_part};
use super::{State, TtdUpdate, ZERO, renormalise};
use crate::DesignError;
use crate::context::ttd_phasor;

impl State<'_> {
    /// Coordinate-wise TTD step over every delay ([`TtdUpdate::DelayAndPhase`] or
    /// [`TtdUpdate::DelayOnly`]); returns the number of accepted updates.
    pub(super) fn ttd_coordinate(&mut self, update: TtdUpdate) -> Result<usize, DesignError> {
        let ctx = self.ctx;
        let cols: Vec<usize> = ctx
            .kinds(self.objective)
            .iter()
            .flat_map(|&kind| (0..ctx.users().len()).map(move |k| ctx.col(kind, k)))
            .collect();
        let accepted = (0..ctx.partition().ttds()).filter(|&q| self.ttd_update(q, update, &cols)).count();
        // Re-synchronise Y with the updated h and τ (removes the rounding of the in-place updates).
        if accepted > 0 {
            renormalise(&mut self.point.ps);
            self.loss = self.resync()?;
        }
        Ok(accepted)
    }

    /// Updates delay `q` (and with [`TtdUpdate::DelayAndPhase`] the common phase of its
    /// sub-array; any other value is the plain delay search); returns whether the update was
    /// accepted (the exact loss decreased).
    pub(super) fn ttd_update(&mut self, q: usize, update: TtdUpdate, cols: &[usize]) -> bool {
        let ctx = self.ctx;
        let part = ctx.partition();
        let (mm, cc, nd, gg, ns) =
            (ctx.subcarriers(), ctx.cols(), part.rf_chains(), part.ttds(), part.elements_per_ttd());
        let i = q / part.ttds_per_chain();
        let freqs = ctx.frequencies();
        let Some((saved, beta)) = self.remove_ttd(q, cols) else { return false };
        let t_max = ctx.max_delay_s();
        let (t_new, psi) = if update == TtdUpdate::DelayAndPhase {
            let t_hi = t_max.min(1.0 / (freqs[1] - freqs[0]));
            let grid = self.envelope.get_or_init(|| EnvelopeGrid::new(freqs, t_hi));
            let (t, p) = max_envelope_on(grid, freqs, &beta);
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
        match ctx.loss(self.objective, &mut self.ws) {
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
                self.restore_chain(q, cols, &saved);
                false
            }
        }
    }

    /// Removes TTD `q`'s contribution from `Y` (`Y' = Y − τ_q h_q` on its chain `i`, for the
    /// columns `cols`) and returns chain `i`'s saved entries of `Y` (`m`-major, `cols.len()` per
    /// subcarrier) with the first-order model `β_m = Σ_c g_{m,c,i}* h_{m,c,q}` of the TTD step
    /// (docs/design.md, "TTD step"), the gradient `g` taken at `Y'`. Where the objective is
    /// undefined at `Y'` (the users are seen only through this sub-array) it is linearised at `Y`
    /// instead, `Y'` kept. `None` (with `Y` restored) if it is undefined at `Y` too.
    pub(super) fn remove_ttd(&mut self, q: usize, cols: &[usize]) -> Option<(Vec<c64>, Vec<c64>)> {
        let ctx = self.ctx;
        let part = ctx.partition();
        let (mm, cc, nd, gg) = (ctx.subcarriers(), ctx.cols(), part.rf_chains(), part.ttds());
        let i = q / part.ttds_per_chain();
        let nc = cols.len();
        let mut saved = vec![ZERO; mm * nc];
        for m in 0..mm {
            for (j, &c) in cols.iter().enumerate() {
                let yi = (m * cc + c) * nd + i;
                saved[m * nc + j] = self.ws.y[yi];
                self.ws.y[yi] -= self.ws.tau[m * gg + q] * self.ws.h[(m * cc + c) * gg + q];
            }
        }
        // Only row `i` of `g` is read below.
        if ctx.loss_and_grad_rows(self.objective, &mut self.ws, i..i + 1).is_err() {
            // Without the sub-array the objective is undefined: linearise at Y instead.
            self.restore_chain(q, cols, &saved);
            ctx.loss_and_grad_rows(self.objective, &mut self.ws, i..i + 1).ok()?;
            for m in 0..mm {
                for &c in cols {
                    self.ws.y[(m * cc + c) * nd + i] -=
                        self.ws.tau[m * gg + q] * self.ws.h[(m * cc + c) * gg + q];
                }
            }
        }
        let beta = (0..mm)
            .map(|m| {
                cols.iter()
                    .map(|&c| self.ws.g[(m * cc + c) * nd + i].conj() * self.ws.h[(m * cc + c) * gg + q])
                    .sum()
            })
            .collect();
        Some((saved, beta))
    }

    /// Puts back chain `i = q / N_t`'s entries of `Y` saved by [`State::remove_ttd`].
    pub(super) fn restore_chain(&mut self, q: usize, cols: &[usize], saved: &[c64]) {
        let (ctx, part) = (self.ctx, self.ctx.partition());
        let (mm, cc, nd) = (ctx.subcarriers(), ctx.cols(), part.rf_chains());
        let i = q / part.ttds_per_chain();
        let nc = cols.len();
        for m in 0..mm {
            for (j, &c) in cols.iter().enumerate() {
                self.ws.y[(m * cc + c) * nd + i] = saved[m * nc + j];
            }
        }
    }

    /// Projected gradient descent on all delays jointly; returns the accepted steps.
    pub(super) fn ttd_gradient(&mut self) -> Result<usize, DesignError> {
        let ctx = self.ctx;
        let t_max = ctx.max_delay_s();
        let f_max = ctx.frequencies().iter().copied().fold(0.0, f64::max);
        let mut accepted = 0;
        for _ in 0..20 {
            ctx.set_delays(&self.point.delays, &mut self.ws);
            ctx.forward(self.objective, &self.point.ps, &mut self.ws);
            if ctx.loss_and_grad(self.objective, &mut self.ws).is_err() {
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
                if let Ok(l) = ctx.loss(self.objective, &mut self.ws)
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
}
