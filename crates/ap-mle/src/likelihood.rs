//! The concentrated log-likelihood of docs/model.md §6 and its per-user alternating-projection form,
//! with the analytic gradient, evaluated through the fused combined-steering kernel.
//!
//! `J(η) = Σ_m tr(P[S_m(η)] R_m)`. For user `k` with the others fixed,
//! `J = J(η_{−k}) + Σ_m s̄ᴴ R_m s̄ / s̄ᴴ s̄`, `s̄ = P⊥_{m,−k} Q_m s_{m,k}` (paper eq. (19)). The
//! common phase and amplitude of `s_{m,k}` drop out, so the kernel's phasor
//! `b_n = exp(−jk_m(d_{k,n} − d_k))` is used, with `∂b/∂d = −jk_m (∂d_{k,n}/∂d − 1) b` and
//! `∂b/∂θ = −jk_m (∂d_{k,n}/∂θ) b`.

use std::cell::RefCell;

use faer::{Mat, c64};
use hybrid_array::{CombineScratch, CombinedSteering, Combiner, RangeColumn, orthonormalize, project_out};
use nf_channel::steering::wavenumber;
use nf_channel::{Polar, RangeDerivative, Ula, UserGeometry};

use crate::{MleError, Observation};

/// Largest `N_d` for which `R x` is a plain loop (see [`matvec`]).
pub(crate) const SMALL_MATVEC: usize = 16;

/// `y ← R x`: a plain loop for small `N_d` (a GEMV call costs more than the product there),
/// faer's GEMV beyond (sequential: trials are the parallel unit).
fn matvec(r: &Mat<c64>, x: &[c64], y: &mut [c64]) {
    let n = x.len();
    if n <= SMALL_MATVEC {
        y.fill(c64::new(0.0, 0.0));
        for (j, &xj) in x.iter().enumerate() {
            let col = r.col(j);
            for (i, yi) in y.iter_mut().enumerate() {
                *yi += col[i] * xj;
            }
        }
        return;
    }
    faer::linalg::matmul::matmul(
        faer::ColMut::from_slice_mut(y).as_mat_mut(),
        faer::Accum::Replace,
        r.as_ref(),
        faer::ColRef::from_slice(x).as_mat(),
        c64::new(1.0, 0.0),
        faer::Par::Seq,
    );
}

#[inline]
fn dot(x: &[c64], y: &[c64]) -> c64 {
    x.iter().zip(y).map(|(a, b)| a.conj() * b).sum()
}

/// Orthonormal bases, per subcarrier, of some users' combined steering vectors: the projector
/// `P⊥_{m,−k}` of the AP step.
#[derive(Debug, Clone, Default)]
pub struct Projector {
    rf_chains: usize,
    rank: usize,
    /// `[m][r][i]`.
    basis: Vec<c64>,
}

impl Projector {
    /// The identity (`P⊥ = I`, no other user).
    pub fn identity(rf_chains: usize) -> Self {
        Self { rf_chains, rank: 0, basis: Vec::new() }
    }

    /// The orthogonal complement of the users' combined steering vectors, per subcarrier.
    /// Errors if they are linearly dependent on some subcarrier.
    pub fn complement_of(ula: &Ula, comb: &Combiner, users: &[Polar]) -> Result<Self, MleError> {
        let nd = comb.partition().rf_chains();
        let mm = comb.subcarriers();
        let r = users.len();
        if r >= nd {
            return Err(MleError::TooManyUsers { users: r + 1, rf_chains: nd });
        }
        let mut basis = vec![c64::new(0.0, 0.0); mm * r * nd];
        let mut steer = CombinedSteering::default();
        let mut scratch = CombineScratch::default();
        for (j, &u) in users.iter().enumerate() {
            comb.combine_user(&UserGeometry::new(ula, u), RangeColumn::None, &mut steer, &mut scratch);
            for m in 0..mm {
                let lo = (m * r + j) * nd;
                basis[lo..lo + nd].copy_from_slice(steer.phasor(m));
            }
        }
        for m in 0..mm {
            orthonormalize(&mut basis[m * r * nd..(m + 1) * r * nd], nd, None)
                .map_err(|_| MleError::DependentSteering { subcarrier: m })?;
        }
        Ok(Self { rf_chains: nd, rank: r, basis })
    }

    /// From bases already orthonormalised per subcarrier, laid out `[m][r][i]` (the planar
    /// projector of [`crate::planar`] builds them from 3-D users).
    pub(crate) fn from_basis(rf_chains: usize, rank: usize, basis: Vec<c64>) -> Self {
        Self { rf_chains, rank, basis }
    }

    /// Number of users projected out.
    pub fn rank(&self) -> usize {
        self.rank
    }

    /// Basis vector `j` of subcarrier `m`.
    pub fn basis_vector(&self, m: usize, j: usize) -> &[c64] {
        let lo = (m * self.rank + j) * self.rf_chains;
        &self.basis[lo..lo + self.rf_chains]
    }

    /// `x ← P⊥_m x` with a single Gram–Schmidt pass (enough for heuristics; exact evaluations use
    /// [`Projector::apply`]).
    #[inline]
    pub fn apply_once(&self, m: usize, x: &mut [c64]) {
        let nd = self.rf_chains;
        for j in 0..self.rank {
            let lo = (m * self.rank + j) * nd;
            let u = &self.basis[lo..lo + nd];
            let p = dot(u, x);
            for (xv, uv) in x.iter_mut().zip(u) {
                *xv -= p * uv;
            }
        }
    }

    /// `x ← P⊥_m x` (twice, for orthogonality to working precision).
    pub fn apply(&self, m: usize, x: &mut [c64]) {
        if self.rank == 0 {
            return;
        }
        let nd = self.rf_chains;
        project_out(&self.basis[m * self.rank * nd..(m + 1) * self.rank * nd], nd, x, None);
    }
}

/// Reusable evaluator of the per-user likelihood `Σ_m s̄ᴴ R_m s̄ / s̄ᴴ s̄` and its gradient.
#[derive(Debug, Clone, Default)]
pub struct UserLikelihood {
    geom: UserGeometry,
    steer: CombinedSteering,
    scratch: CombineScratch,
    a: Vec<c64>,
    ad: Vec<c64>,
    at: Vec<c64>,
    ra: Vec<c64>,
    /// Batches of [`UserLikelihood::value_grad_many`]: `[m][point][i]` of `s̄`, `∂s̄/∂d`, `∂s̄/∂θ`
    /// and `R_m s̄`.
    many_a: Vec<c64>,
    many_ad: Vec<c64>,
    many_at: Vec<c64>,
    many_ra: Vec<c64>,
    /// [`UserLikelihood::value_grad_hess`]: per element `[∂²e/∂d², ∂²e/∂d∂θ, ∂²e/∂θ²]` of the
    /// excess distance `e_n = d_n − d`, the block `[s̄, ∂_d s̄, ∂_θ s̄]` of one subcarrier and its
    /// product with `R_m`.
    second: Vec<[f64; 3]>,
    block: Vec<c64>,
    rblock: Vec<c64>,
}

impl UserLikelihood {
    /// An evaluator with empty buffers.
    pub fn new() -> Self {
        Self::default()
    }

    /// `Σ_m s̄ᴴ R_m s̄ / s̄ᴴ s̄` at `user` with the other users projected out by `proj`.
    pub fn value(
        &mut self,
        ula: &Ula,
        comb: &Combiner,
        obs: &Observation,
        user: Polar,
        proj: &Projector,
    ) -> f64 {
        self.geom.update_distances(ula, user);
        comb.combine_user(&self.geom, RangeColumn::None, &mut self.steer, &mut self.scratch);
        let (mm, nd) = (comb.subcarriers(), comb.partition().rf_chains());
        if proj.rank() > 0 {
            self.a.clear();
            for m in 0..mm {
                self.a.extend_from_slice(self.steer.phasor(m));
                proj.apply(m, &mut self.a[m * nd..]);
            }
        }
        let a = |m: usize| -> &[c64] {
            if proj.rank() == 0 { self.steer.phasor(m) } else { &self.a[m * nd..(m + 1) * nd] }
        };
        if !obs.packed_all().is_empty() {
            return crate::observe::rayleigh_sum(obs.packed_all(), a);
        }
        let mut total = 0.0;
        for m in 0..mm {
            let a = a(m);
            let n: f64 = a.iter().map(|z| z.norm_sqr()).sum();
            if n > 0.0 {
                self.ra.resize(nd, c64::new(0.0, 0.0));
                matvec(obs.covariance(m), a, &mut self.ra);
                total += dot(a, &self.ra).re / n;
            }
        }
        total
    }

    /// The value and its gradient `[∂/∂d, ∂/∂θ]` (per metre, per radian):
    /// `∂f_m = (2Re(∂s̄ᴴ R s̄) − f_m · 2Re(∂s̄ᴴ s̄)) / s̄ᴴ s̄`.
    pub fn value_grad(
        &mut self,
        ula: &Ula,
        comb: &Combiner,
        obs: &Observation,
        user: Polar,
        proj: &Projector,
    ) -> (f64, [f64; 2]) {
        self.geom.update_for(ula, user, RangeDerivative::Curvature);
        comb.combine_user(&self.geom, RangeColumn::Curvature, &mut self.steer, &mut self.scratch);
        let (mut total, mut gd, mut gt) = (0.0, 0.0, 0.0);
        for (m, &f) in comb.frequencies_hz().iter().enumerate() {
            let k = c64::new(0.0, -wavenumber(f));
            self.a.clear();
            self.a.extend_from_slice(self.steer.phasor(m));
            self.ad.clear();
            self.ad.extend(self.steer.range_weighted(m).iter().map(|z| z * k));
            self.at.clear();
            self.at.extend(self.steer.angle_weighted(m).iter().map(|z| z * k));
            proj.apply(m, &mut self.a);
            proj.apply(m, &mut self.ad);
            proj.apply(m, &mut self.at);
            let n: f64 = self.a.iter().map(|z| z.norm_sqr()).sum();
            if !(n > 0.0) {
                continue;
            }
            self.ra.resize(self.a.len(), c64::new(0.0, 0.0));
            matvec(obs.covariance(m), &self.a, &mut self.ra);
            let fm = dot(&self.a, &self.ra).re / n;
            total += fm;
            // ∂f = 2Re(∂s̄ᴴ R s̄)/n − f·2Re(∂s̄ᴴ s̄)/n, with R s̄ shared.
            let (ra, a) = (&self.ra, &self.a);
            let d1 = |x: &[c64]| 2.0 * (dot(x, ra).re - fm * dot(x, a).re) / n;
            gd += d1(&self.ad);
            gt += d1(&self.at);
        }
        (total, [gd, gt])
    }
}

thread_local! {
    /// The second evaluator of [`UserLikelihood::value_grad_many`] on each thread (its buffers
    /// kept between calls).
    static SECOND_EVALUATOR: RefCell<UserLikelihood> = RefCell::new(UserLikelihood::new());
}

impl UserLikelihood {
    /// [`UserLikelihood::value_grad`] at each of `users` (the same projector), into `out`.
    ///
    /// For `N_d ≤` [`SMALL_MATVEC`] [`UserLikelihood::value_grad`] per point, the first half of
    /// the points with this evaluator and the second with this thread's second one, the two
    /// halves joined on rayon (a value and gradient depend on the point alone, not on an
    /// evaluator's buffers, so these are a sequential loop's bits whatever the thread count, and
    /// a sequential refinement's probes use both cores; docs/decisions.md entry 82).
    ///
    /// Beyond, the products `R_m s̄` of all points are one matrix product `R_m [s̄_1 … s̄_P]` per
    /// subcarrier, which reads `R_m` once instead of `P` times (docs/decisions.md entry 63); the
    /// formulas are those of [`UserLikelihood::value_grad`] (docs/model.md §6), so the results
    /// equal its own up to the rounding of the product (tested to 1e-12 relative).
    pub(crate) fn value_grad_many(
        &mut self,
        ula: &Ula,
        comb: &Combiner,
        obs: &Observation,
        users: &[Polar],
        proj: &Projector,
        out: &mut Vec<(f64, [f64; 2])>,
    ) {
        out.clear();
        let (mm, nd, np) = (comb.subcarriers(), comb.partition().rf_chains(), users.len());
        if np < 2 {
            out.extend(users.iter().map(|&u| self.value_grad(ula, comb, obs, u, proj)));
            return;
        }
        if nd <= SMALL_MATVEC {
            out.resize(np, (0.0, [0.0; 2]));
            let (first, second) = out.split_at_mut(np / 2);
            let (us1, us2) = users.split_at(np / 2);
            let fill = |ev: &mut UserLikelihood, us: &[Polar], out: &mut [(f64, [f64; 2])]| {
                for (o, &u) in out.iter_mut().zip(us) {
                    *o = ev.value_grad(ula, comb, obs, u, proj);
                }
            };
            rayon::join(
                || fill(self, us1, first),
                || {
                    SECOND_EVALUATOR.with(|cell| match cell.try_borrow_mut() {
                        Ok(mut ev) => fill(&mut ev, us2, second),
                        // Taken by an enclosing call on this thread: a fresh one, the same values.
                        Err(_) => fill(&mut UserLikelihood::new(), us2, second),
                    })
                },
            );
            return;
        }
        // Every entry is written below (copies, weighted copies, the product with Replace).
        for v in [&mut self.many_a, &mut self.many_ad, &mut self.many_at, &mut self.many_ra] {
            v.resize(mm * np * nd, c64::new(0.0, 0.0));
        }
        let ks: Vec<c64> = comb.frequencies_hz().iter().map(|&f| c64::new(0.0, -wavenumber(f))).collect();
        for (p, &user) in users.iter().enumerate() {
            self.geom.update_for(ula, user, RangeDerivative::Curvature);
            comb.combine_user(&self.geom, RangeColumn::Curvature, &mut self.steer, &mut self.scratch);
            for (m, &k) in ks.iter().enumerate() {
                let lo = (m * np + p) * nd;
                let a = &mut self.many_a[lo..lo + nd];
                a.copy_from_slice(self.steer.phasor(m));
                proj.apply(m, a);
                let ad = &mut self.many_ad[lo..lo + nd];
                for (x, z) in ad.iter_mut().zip(self.steer.range_weighted(m)) {
                    *x = z * k;
                }
                proj.apply(m, ad);
                let at = &mut self.many_at[lo..lo + nd];
                for (x, z) in at.iter_mut().zip(self.steer.angle_weighted(m)) {
                    *x = z * k;
                }
                proj.apply(m, at);
            }
        }
        out.resize(np, (0.0, [0.0, 0.0]));
        for m in 0..mm {
            let block = m * np * nd..(m + 1) * np * nd;
            faer::linalg::matmul::matmul(
                faer::MatMut::from_column_major_slice_mut(&mut self.many_ra[block.clone()], nd, np),
                faer::Accum::Replace,
                obs.covariance(m).as_ref(),
                faer::MatRef::from_column_major_slice(&self.many_a[block], nd, np),
                c64::new(1.0, 0.0),
                faer::Par::Seq,
            );
            for (p, o) in out.iter_mut().enumerate() {
                let lo = (m * np + p) * nd;
                let a = &self.many_a[lo..lo + nd];
                let n: f64 = a.iter().map(|z| z.norm_sqr()).sum();
                if !(n > 0.0) {
                    continue;
                }
                let ra = &self.many_ra[lo..lo + nd];
                let fm = dot(a, ra).re / n;
                o.0 += fm;
                let d1 = |x: &[c64]| 2.0 * (dot(x, ra).re - fm * dot(x, a).re) / n;
                o.1[0] += d1(&self.many_ad[lo..lo + nd]);
                o.1[1] += d1(&self.many_at[lo..lo + nd]);
            }
        }
    }
}

/// Whether [`UserLikelihood::value_grad_hess`] applies to `comb`: `N_d >` [`SMALL_MATVEC`] (the
/// dense path) and one element per chain, so that `Q_m` is diagonal and the second derivatives
/// of `Q_m b` are element-wise weights of `Q_m b` itself (docs/decisions.md entry 68).
pub(crate) fn has_analytic_hessian(comb: &Combiner) -> bool {
    let part = comb.partition();
    part.rf_chains() > SMALL_MATVEC && part.elements_per_chain() == 1
}

impl UserLikelihood {
    /// The value `f = Σ_m f_m`, `f_m = q_m / n_m`, `q_m = s̄ᴴ R_m s̄`, `n_m = s̄ᴴ s̄`, its gradient
    /// `[∂f/∂d, ∂f/∂θ]` and its exact Hessian in `(d, θ)` (docs/model.md §6), from one product
    /// `R_m [s̄, ∂_d s̄, ∂_θ s̄]` per subcarrier:
    ///
    /// `f_i = (q_i − f n_i)/n`, `f_ij = (q_ij − f_i n_j − f_j n_i − f n_ij)/n` per subcarrier, with
    /// `q_i = 2Re(∂_i s̄ᴴ R s̄)`, `n_i = 2Re(∂_i s̄ᴴ s̄)`,
    /// `q_ij = 2Re(∂_ij s̄ᴴ R s̄ + ∂_i s̄ᴴ R ∂_j s̄)`, `n_ij = 2Re(∂_ij s̄ᴴ s̄ + ∂_i s̄ᴴ ∂_j s̄)`.
    ///
    /// `s̄ = P⊥ Q_m b`, `b_n = exp(−jk_m e_n)`, `e_n = d_n − d` (the common phase and amplitude
    /// drop out of `f`), so `∂_i b = −jk e_i b` and `∂_ij b = (−jk e_ij − k² e_i e_j) b` with
    /// `e_d = ∂d_n/∂d − 1`, `e_θ = ∂d_n/∂θ`, `e_dd = (1 − (∂d_n/∂d)²)/d_n`,
    /// `e_dθ = −r_n² cos θ (r_n − d sin θ)/d_n³`, `e_θθ = (r_n d sin θ − e_θ²)/d_n`. With
    /// `Q_m` diagonal (see [`has_analytic_hessian`]) `∂_ij (Q_m b) = (−jk e_ij − k² e_i e_j) ∘ Q_m b`,
    /// and `∂_ij s̄ᴴ R s̄ = (∂_ij Q_m b)ᴴ P⊥ R s̄`, `∂_ij s̄ᴴ s̄ = (∂_ij Q_m b)ᴴ s̄`.
    ///
    /// # Panics
    /// If [`has_analytic_hessian`] is false for `comb`.
    #[track_caller]
    pub(crate) fn value_grad_hess(
        &mut self,
        ula: &Ula,
        comb: &Combiner,
        obs: &Observation,
        user: Polar,
        proj: &Projector,
    ) -> (f64, [f64; 2], [[f64; 2]; 2]) {
        assert!(has_analytic_hessian(comb), "the analytic Hessian needs a diagonal Q_m with N_d > 16");
        self.geom.update_for(ula, user, RangeDerivative::Curvature);
        comb.combine_user(&self.geom, RangeColumn::Curvature, &mut self.steer, &mut self.scratch);
        let nd = comb.partition().rf_chains();
        let (d, (sn, cs)) = (user.range_m, user.angle_rad.sin_cos());
        self.second.clear();
        self.second.extend((0..nd).map(|n| {
            let (r, dn) = (ula.position_m(n), self.geom.dist_m[n]);
            let (ed, et) = (self.geom.ddist_drange_curvature[n], self.geom.ddist_dangle_m[n]);
            [-ed * (2.0 + ed) / dn, -r * r * cs * (r - d * sn) / (dn * dn * dn), (r * d * sn - et * et) / dn]
        }));
        self.block.resize(3 * nd, c64::new(0.0, 0.0));
        self.rblock.resize(3 * nd, c64::new(0.0, 0.0));
        self.ra.resize(nd, c64::new(0.0, 0.0));
        let (mut f, mut g, mut h) = (0.0, [0.0; 2], [[0.0; 2]; 2]);
        for (m, &freq) in comb.frequencies_hz().iter().enumerate() {
            let k = wavenumber(freq);
            let kc = c64::new(0.0, -k);
            let (a, rest) = self.block.split_at_mut(nd);
            let (ad, at) = rest.split_at_mut(nd);
            a.copy_from_slice(self.steer.phasor(m));
            for (x, z) in ad.iter_mut().zip(self.steer.range_weighted(m)) {
                *x = z * kc;
            }
            for (x, z) in at.iter_mut().zip(self.steer.angle_weighted(m)) {
                *x = z * kc;
            }
            proj.apply(m, a);
            proj.apply(m, ad);
            proj.apply(m, at);
            let n: f64 = a.iter().map(|z| z.norm_sqr()).sum();
            if !(n > 0.0) {
                continue;
            }
            faer::linalg::matmul::matmul(
                faer::MatMut::from_column_major_slice_mut(&mut self.rblock, nd, 3),
                faer::Accum::Replace,
                obs.covariance(m).as_ref(),
                faer::MatRef::from_column_major_slice(&self.block, nd, 3),
                c64::new(1.0, 0.0),
                faer::Par::Seq,
            );
            let (blk, rblk) = (&self.block, &self.rblock);
            let col = |j: usize| &blk[j * nd..(j + 1) * nd];
            let rcol = |j: usize| &rblk[j * nd..(j + 1) * nd];
            let fm = dot(col(0), rcol(0)).re / n;
            let qi = [2.0 * dot(col(1), rcol(0)).re, 2.0 * dot(col(2), rcol(0)).re];
            let ni = [2.0 * dot(col(1), col(0)).re, 2.0 * dot(col(2), col(0)).re];
            let fi = [(qi[0] - fm * ni[0]) / n, (qi[1] - fm * ni[1]) / n];
            // P⊥ R s̄ for the second-derivative terms (P⊥ s̄ = s̄ already).
            self.ra.copy_from_slice(rcol(0));
            proj.apply(m, &mut self.ra);
            // Σ_n conj(ψ_n q0_n) x_n for the three weights ψ = −jk e_ij − k² e_i e_j.
            let q0 = self.steer.phasor(m);
            let (mut sr, mut sa) = ([c64::new(0.0, 0.0); 3], [c64::new(0.0, 0.0); 3]);
            let k2 = k * k;
            for n_el in 0..nd {
                let (g1, g2) = (self.geom.ddist_drange_curvature[n_el], self.geom.ddist_dangle_m[n_el]);
                let e2 = self.second[n_el];
                let psi = [
                    c64::new(-k2 * g1 * g1, -k * e2[0]),
                    c64::new(-k2 * g1 * g2, -k * e2[1]),
                    c64::new(-k2 * g2 * g2, -k * e2[2]),
                ];
                let (u, x, y) = (q0[n_el], self.ra[n_el], col(0)[n_el]);
                for ((p, r), s) in psi.iter().zip(&mut sr).zip(&mut sa) {
                    let w = (p * u).conj();
                    *r += w * x;
                    *s += w * y;
                }
            }
            // (i, j) = (d, d), (d, θ), (θ, θ): second-derivative index 0, 1, 2.
            for (t, (i, j)) in [(0usize, 0usize), (0, 1), (1, 1)].into_iter().enumerate() {
                let qij = 2.0 * (sr[t].re + dot(col(1 + i), rcol(1 + j)).re);
                let nij = 2.0 * (sa[t].re + dot(col(1 + i), col(1 + j)).re);
                let fij = (qij - fi[i] * ni[j] - fi[j] * ni[i] - fm * nij) / n;
                h[i][j] += fij;
            }
            f += fm;
            g[0] += fi[0];
            g[1] += fi[1];
        }
        h[1][0] = h[0][1];
        (f, g, h)
    }
}

/// `J(η) = Σ_m tr(P[S_m(η)] R_m)` for all users at once (docs/model.md §6).
pub fn concentrated_log_likelihood(
    ula: &Ula,
    comb: &Combiner,
    obs: &Observation,
    users: &[Polar],
) -> Result<f64, MleError> {
    // tr(P[S] R) = Σ_j u_jᴴ R u_j over an orthonormal basis of span(S): the basis of all users
    // is built incrementally by the projector itself.
    let nd = comb.partition().rf_chains();
    if users.len() > nd {
        return Err(MleError::TooManyUsers { users: users.len(), rf_chains: nd });
    }
    let mut total = 0.0;
    let mut ev = UserLikelihood::new();
    for k in 0..users.len() {
        let proj = Projector::complement_of(ula, comb, &users[..k])?;
        total += ev.value(ula, comb, obs, users[k], &proj);
    }
    Ok(total)
}

/// The single-user concentrated log-likelihood `Σ_m āᴴR_mā/āᴴā` (no other user) at each of
/// `points`, parallel over points with rayon (order-preserving, so independent of the thread
/// count). The surface the paper's likelihood figures and the numpy peer's `loglik_grid` show.
pub fn likelihood_map(ula: &Ula, comb: &Combiner, obs: &Observation, points: &[Polar]) -> Vec<f64> {
    use rayon::prelude::*;
    let proj = Projector::identity(comb.partition().rf_chains());
    points
        .par_iter()
        .with_min_len(64)
        .map_init(UserLikelihood::new, |ev, &p| ev.value(ula, comb, obs, p, &proj))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use hybrid_array::{AnalogConfig, Partition};
    use nf_channel::{Band, Scenario, Snr, trial_rng};

    fn scene(elements: usize, analog: &AnalogConfig) -> (Scenario, Combiner) {
        let sc = Scenario::new(
            Ula::new(elements, 5e-4).unwrap(),
            Band::new(300e9, 30e9, 4).unwrap(),
            vec![Polar::new(1.2, 0.35), Polar::new(1.6, -0.3)],
            32,
            Snr::from_db(0.0).unwrap(),
        )
        .unwrap();
        let comb = Combiner::new(analog, sc.band());
        (sc, comb)
    }

    /// [`UserLikelihood::value_grad_hess`] on a fully digital array (`N_d = 64`), with and without
    /// a user projected out, near the users and away from them:
    /// - value and gradient equal [`UserLikelihood::value_grad`]'s to 1e-12 (relative, and of
    ///   `|∇|` per entry): the same formulas, a 3-column product instead of a GEMV;
    /// - the Hessian equals central differences of the analytic gradient, steps `h_d = 1e-5 d`,
    ///   `h_θ = 1e-4 λ/D`, and half those, Richardson-extrapolated, to
    ///   `1e-6 max(√|H_ii H_jj|, |H_ij|)` per entry `(i, j)` (a scale independent of units). The
    ///   extrapolated truncation error is `O(h⁴)` relative to the scale on which `f` varies (from
    ///   a fraction of a beamwidth near the projected-out user's null to `d` in range), < 1e-8; the
    ///   rounding ≈ 1e-16 |∇| / h ≈ 1e-11 of the scale. Plain differences at `h` missed by
    ///   2.3e-6 relative next to the null (the tolerance is not met by truncation alone).
    #[test]
    fn analytic_hessian_matches_central_differences() {
        let digital = AnalogConfig::fully_digital(64).unwrap();
        let (sc, comb) = scene(64, &digital);
        assert!(has_analytic_hessian(&comb));
        let obs = crate::synthesize(&sc, &comb, &mut trial_rng(2, 0));
        let nd = comb.partition().rf_chains();
        let beam = nf_channel::SPEED_OF_LIGHT_M_PER_S / comb.frequencies_hz()[2] / sc.ula().aperture_m();
        // Near user 0, away from both, and near (not at: there s̄ = 0) the user projected out.
        let pts = [
            Polar::new(1.19, 0.351),
            Polar::new(1.21, 0.349),
            Polar::new(0.9, -0.1),
            Polar::new(1.62, -0.302),
        ];
        for proj in
            [Projector::identity(nd), Projector::complement_of(sc.ula(), &comb, &sc.users()[1..]).unwrap()]
        {
            for &p in &pts {
                let mut ev = UserLikelihood::new();
                let (f, g, h) = ev.value_grad_hess(sc.ula(), &comb, &obs, p, &proj);
                let (f1, g1) = UserLikelihood::new().value_grad(sc.ula(), &comb, &obs, p, &proj);
                assert!((f - f1).abs() <= 1e-12 * f1.abs(), "value {f} vs {f1}");
                let scale = g1[0].hypot(g1[1]);
                for i in 0..2 {
                    assert!((g[i] - g1[i]).abs() <= 1e-12 * scale, "gradient {g:?} vs {g1:?}");
                }
                let mut grad =
                    |d: f64, t: f64| ev.value_grad(sc.ula(), &comb, &obs, Polar::new(d, t), &proj).1;
                // Row i of the difference Hessian: the gradient differenced along coordinate i.
                let mut diff = |hd: f64, ht: f64| {
                    let (gdp, gdm) = (grad(p.range_m + hd, p.angle_rad), grad(p.range_m - hd, p.angle_rad));
                    let (gtp, gtm) = (grad(p.range_m, p.angle_rad + ht), grad(p.range_m, p.angle_rad - ht));
                    [
                        [(gdp[0] - gdm[0]) / (2.0 * hd), (gdp[1] - gdm[1]) / (2.0 * hd)],
                        [(gtp[0] - gtm[0]) / (2.0 * ht), (gtp[1] - gtm[1]) / (2.0 * ht)],
                    ]
                };
                let (hd, ht) = (1e-5 * p.range_m, 1e-4 * beam);
                let (coarse, fine) = (diff(hd, ht), diff(0.5 * hd, 0.5 * ht));
                for i in 0..2 {
                    for j in 0..2 {
                        // Richardson: (4 D(h/2) − D(h))/3 cancels the O(h²) term.
                        let fd = (4.0 * fine[i][j] - coarse[i][j]) / 3.0;
                        // An indefinite H (near the projected-out user) can have |H_ij| > √|H_ii H_jj|.
                        let tol = 1e-6 * (h[i][i] * h[j][j]).abs().sqrt().max(h[i][j].abs());
                        assert!(
                            (h[i][j] - fd).abs() <= tol,
                            "{p:?}, rank {}: H[{i}][{j}] = {:e} vs differences {:e} (tol {tol:e})",
                            proj.rank(),
                            h[i][j],
                            fd
                        );
                    }
                }
            }
        }
    }

    /// The batched evaluation against one [`UserLikelihood::value_grad`] per point, with and
    /// without a user projected out: the same bits for small `N_d` (the same loop), and for
    /// `N_d = 64` (one matrix product per subcarrier instead of GEMVs) equal to 1e-12 relative
    /// (value) and 1e-12 of the gradient's scale `|∇|` at that point (each entry; rounding of
    /// sums of 64·4 products of O(1) terms is ~1e-14 relative; the gradient entries can be near 0).
    #[test]
    fn batched_evaluations_equal_single_ones() {
        let digital = AnalogConfig::fully_digital(64).unwrap();
        let hybrid =
            AnalogConfig::random(Partition::new(64, 8, 4).unwrap(), 5e-9, &mut trial_rng(3, 0)).unwrap();
        let pts =
            [Polar::new(1.19, 0.351), Polar::new(1.21, 0.349), Polar::new(0.9, -0.1), Polar::new(1.6, -0.3)];
        for (analog, exact) in [(&hybrid, true), (&digital, false)] {
            let (sc, comb) = scene(64, analog);
            let obs = crate::synthesize(&sc, &comb, &mut trial_rng(2, 0));
            let nd = comb.partition().rf_chains();
            for proj in [
                Projector::identity(nd),
                Projector::complement_of(sc.ula(), &comb, &sc.users()[1..]).unwrap(),
            ] {
                let (mut ev, mut many) = (UserLikelihood::new(), Vec::new());
                // Twice on one thread and on two (the small-N_d halves on rayon, warm evaluators).
                let mut runs = Vec::new();
                for threads in [1, 1, 2, 2] {
                    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
                    pool.install(|| ev.value_grad_many(sc.ula(), &comb, &obs, &pts, &proj, &mut many));
                    runs.push(
                        many.iter().map(|(f, g)| (f.to_bits(), g.map(f64::to_bits))).collect::<Vec<_>>(),
                    );
                }
                assert!(runs.iter().all(|r| *r == runs[0]), "N_d = {nd}: the thread count changed bits");
                assert_eq!(many.len(), pts.len());
                for (&p, &(f, g)) in pts.iter().zip(&many) {
                    let (f1, g1) = UserLikelihood::new().value_grad(sc.ula(), &comb, &obs, p, &proj);
                    if exact {
                        assert_eq!(
                            (f.to_bits(), g.map(f64::to_bits)),
                            (f1.to_bits(), g1.map(f64::to_bits)),
                            "N_d = {nd}"
                        );
                    } else {
                        let scale = g1[0].hypot(g1[1]);
                        assert!((f - f1).abs() <= 1e-12 * f1.abs(), "value {f} vs {f1}");
                        for i in 0..2 {
                            assert!((g[i] - g1[i]).abs() <= 1e-12 * scale, "gradient {g:?} vs {g1:?}");
                        }
                    }
                }
            }
        }
    }
}
