//! The forward map `Y_m = Q_m X_m` and its adjoint to the phase shifters with the delays fixed
//! (the PS step's cost evaluations, docs/model.md §8, docs/design.md "Design speed"), in layouts
//! that the compiler vectorises.
//!
//! [`DesignContext::forward`] and [`DesignContext::backward_ps`] walk interleaved complex
//! columns in chunks of `N_s = 2` elements, which compiles to scalar code (about 20 instructions
//! per complex multiply-add). [`PsKernel`] copies the columns an objective reads once per PS step
//! into split real / imaginary arrays ordered `(s, g)` (element `n = g·N_s + s` of TTD `g` at
//! `s·G + g`), so that every inner loop runs over the `G` TTDs with unit stride. Every output is
//! the **same sequence of floating-point operations** as in the two reference functions (the
//! products of `num_complex`'s `a·b = (a.re b.re − a.im b.im, a.re b.im + a.im b.re)`, sums in
//! the same order from zero; negation and the commutativity of `+` and `×` are exact), so the
//! values are bit for bit those of the reference (tested in `tests` below with `==`).

use faer::c64;

use crate::{DesignContext, Objective};

/// The PS step's forward map and adjoint for one context, one objective and fixed delays.
///
/// Internal TTD order `r = l·N_d + i` for TTD `g = i·N_t + l` (`l`-th TTD of chain `i`), so
/// that the chain sums `y_i = Σ_l p_{i,l}` run over `l` with the `N_d` chains in a vector;
/// element `s` of TTD `r` is at `s·G + r`.
#[derive(Debug, Clone)]
pub(crate) struct PsKernel {
    /// Column index `m·C + c` of lane `j` (subcarrier-major, then the objective's kinds in
    /// order, then users: the order of the reference loops).
    cols: Vec<usize>,
    /// Subcarrier of lane `j`.
    lane_m: Vec<usize>,
    n: usize,
    gg: usize,
    ns: usize,
    nt: usize,
    nd: usize,
    /// `Re x` and `−Im x` of lane `j` at `j·N + s·G + r`.
    xr: Vec<f64>,
    xn: Vec<f64>,
    /// `Re τ_{m,g}` and `Im τ_{m,g}` at `m·G + r`.
    tr: Vec<f64>,
    ti: Vec<f64>,
    // Scratch.
    ar: Vec<f64>,
    ai: Vec<f64>,
    hr: Vec<f64>,
    hi: Vec<f64>,
    er: Vec<f64>,
    ei: Vec<f64>,
    sr: Vec<f64>,
    si: Vec<f64>,
}

impl PsKernel {
    /// The kernel of `ctx` for `objective` at the delays whose phasors are `tau` (`τ[m·G + g]`,
    /// as [`DesignContext::set_delays`] leaves them).
    pub(crate) fn new(ctx: &DesignContext, objective: Objective, tau: &[c64]) -> Self {
        let part = ctx.partition();
        let (mm, cc, nd, kk) = (ctx.subcarriers(), ctx.cols(), part.rf_chains(), ctx.users().len());
        let (gg, nt, ns, n) = (part.ttds(), part.ttds_per_chain(), part.elements_per_ttd(), part.elements());
        let kinds = ctx.kinds(objective);
        let mut cols = Vec::with_capacity(mm * kinds.len() * kk);
        let mut lane_m = Vec::with_capacity(cols.capacity());
        for m in 0..mm {
            for &kind in kinds {
                for k in 0..kk {
                    cols.push(m * cc + kind * kk + k);
                    lane_m.push(m);
                }
            }
        }
        let lanes = cols.len();
        // TTD g = i·N_t + l sits at r = l·N_d + i.
        let slot = |g: usize| (g % nt) * nd + g / nt;
        let (mut xr, mut xn) = (vec![0.0; lanes * n], vec![0.0; lanes * n]);
        for (j, &c) in cols.iter().enumerate() {
            let m = lane_m[j];
            let x = ctx.column(m, c - m * cc);
            for g in 0..gg {
                for s in 0..ns {
                    let v = x[g * ns + s];
                    xr[j * n + s * gg + slot(g)] = v.re;
                    xn[j * n + s * gg + slot(g)] = -v.im;
                }
            }
        }
        let (mut tr, mut ti) = (vec![0.0; mm * gg], vec![0.0; mm * gg]);
        for m in 0..mm {
            for g in 0..gg {
                tr[m * gg + slot(g)] = tau[m * gg + g].re;
                ti[m * gg + slot(g)] = tau[m * gg + g].im;
            }
        }
        Self {
            cols,
            lane_m,
            n,
            gg,
            ns,
            nt,
            nd,
            xr,
            xn,
            tr,
            ti,
            ar: vec![0.0; n],
            ai: vec![0.0; n],
            hr: vec![0.0; gg],
            hi: vec![0.0; gg],
            er: vec![0.0; n],
            ei: vec![0.0; n],
            sr: vec![0.0; nd],
            si: vec![0.0; nd],
        }
    }

    /// `y[(m·C + c)·N_d + i]` of every column the objective reads, as [`DesignContext::forward`]
    /// writes it (bit for bit); `h` is not formed and the other columns of `y` are not touched.
    /// Compiled for the instruction set of `nf_channel::simd::arch()` (plain loops that the
    /// compiler vectorises; no fused multiply-add is formed, so every instruction set gives the
    /// same bits).
    pub(crate) fn forward(&mut self, ps: &[c64], y: &mut [c64]) {
        nf_channel::simd::arch().dispatch(Forward { k: self, ps, y });
    }

    /// `egrad_n = Σ_{m,c} G_{m,c,i(n)} conj(τ_{m,g(n)} x_{m,c,n})` from `g[(m·C + c)·N_d + i]`, as
    /// [`DesignContext::backward_ps`] computes it (bit for bit; compiled as [`Self::forward`]).
    pub(crate) fn backward(&mut self, g: &[c64], egrad: &mut [c64]) {
        nf_channel::simd::arch().dispatch(Backward { k: self, g, egrad });
    }

    #[inline(always)]
    fn forward_body(&mut self, ps: &[c64], y: &mut [c64]) {
        let (n, gg, ns, nt, nd) = (self.n, self.gg, self.ns, self.nt, self.nd);
        for g in 0..gg {
            let r = (g % nt) * nd + g / nt;
            for s in 0..ns {
                let a = ps[g * ns + s];
                self.ar[s * gg + r] = a.re;
                self.ai[s * gg + r] = a.im;
            }
        }
        let (sr, si) = (&mut self.sr[..nd], &mut self.si[..nd]);
        for (j, &c) in self.cols.iter().enumerate() {
            let (hr, hi) = (&mut self.hr[..gg], &mut self.hi[..gg]);
            hr.fill(0.0);
            hi.fill(0.0);
            // h_g = Σ_s x_{g,s} a_{g,s}, from zero in element order.
            for s in 0..ns {
                let lo = j * n + s * gg;
                let (xr, xn) = (&self.xr[lo..lo + gg], &self.xn[lo..lo + gg]);
                let (ar, ai) = (&self.ar[s * gg..(s + 1) * gg], &self.ai[s * gg..(s + 1) * gg]);
                for r in 0..gg {
                    let xi = -xn[r];
                    let pr = xr[r] * ar[r] - xi * ai[r];
                    let pi = xr[r] * ai[r] + xi * ar[r];
                    hr[r] += pr;
                    hi[r] += pi;
                }
            }
            // p_g = τ_g h_g (in place), then y_i = Σ_l p_{i,l} from zero, in l order.
            let m = self.lane_m[j];
            let (tr, ti) = (&self.tr[m * gg..(m + 1) * gg], &self.ti[m * gg..(m + 1) * gg]);
            for r in 0..gg {
                let (a, b) = (hr[r], hi[r]);
                hr[r] = tr[r] * a - ti[r] * b;
                hi[r] = tr[r] * b + ti[r] * a;
            }
            sr.fill(0.0);
            si.fill(0.0);
            for l in 0..nt {
                add_assign(sr, &hr[l * nd..(l + 1) * nd]);
                add_assign(si, &hi[l * nd..(l + 1) * nd]);
            }
            for (i, o) in y[c * nd..(c + 1) * nd].iter_mut().enumerate() {
                *o = c64::new(sr[i], si[i]);
            }
        }
    }

    #[inline(always)]
    fn backward_body(&mut self, g: &[c64], egrad: &mut [c64]) {
        let (n, gg, ns, nt, nd) = (self.n, self.gg, self.ns, self.nt, self.nd);
        let (er, ei) = (&mut self.er[..n], &mut self.ei[..n]);
        er.fill(0.0);
        ei.fill(0.0);
        let (gr, gi) = (&mut self.hr[..gg], &mut self.hi[..gg]);
        let (sr, si) = (&mut self.sr[..nd], &mut self.si[..nd]);
        for (j, &c) in self.cols.iter().enumerate() {
            let m = self.lane_m[j];
            for (i, gv) in g[c * nd..(c + 1) * nd].iter().enumerate() {
                sr[i] = gv.re;
                si[i] = gv.im;
            }
            let (tr, ti) = (&self.tr[m * gg..(m + 1) * gg], &self.ti[m * gg..(m + 1) * gg]);
            // gt_g = G_{i(g)} conj(τ_g).
            for l in 0..nt {
                let r = l * nd..(l + 1) * nd;
                times_conj(&mut gr[r.clone()], &mut gi[r.clone()], sr, si, &tr[r.clone()], &ti[r]);
            }
            // e_n += gt_{g(n)} conj(x_n).
            for s in 0..ns {
                let lo = j * n + s * gg;
                let (xr, xn) = (&self.xr[lo..lo + gg], &self.xn[lo..lo + gg]);
                let (es_r, es_i) = (&mut er[s * gg..(s + 1) * gg], &mut ei[s * gg..(s + 1) * gg]);
                for r in 0..gg {
                    let pr = gr[r] * xr[r] - gi[r] * xn[r];
                    let pi = gr[r] * xn[r] + gi[r] * xr[r];
                    es_r[r] += pr;
                    es_i[r] += pi;
                }
            }
        }
        for q in 0..gg {
            let r = (q % nt) * nd + q / nt;
            for s in 0..ns {
                egrad[q * ns + s] = c64::new(er[s * gg + r], ei[s * gg + r]);
            }
        }
    }
}

/// `acc += v` entry by entry (a function of its own so that the compiler knows the slices do not
/// overlap and vectorises the short loop).
#[inline(always)]
fn add_assign(acc: &mut [f64], v: &[f64]) {
    for (a, b) in acc.iter_mut().zip(v) {
        *a += b;
    }
}

/// `(gr, gi) = (sr, si) · conj(tr, ti)` entry by entry, as `num_complex` multiplies `s · conj(t)`.
#[inline(always)]
fn times_conj(gr: &mut [f64], gi: &mut [f64], sr: &[f64], si: &[f64], tr: &[f64], ti: &[f64]) {
    for (((((a, b), &s_re), &s_im), &t_re), &t_im) in
        gr.iter_mut().zip(gi.iter_mut()).zip(sr).zip(si).zip(tr).zip(ti)
    {
        let d = -t_im;
        *a = s_re * t_re - s_im * d;
        *b = s_re * d + s_im * t_re;
    }
}

/// [`PsKernel::forward`] as a pulp operation (compiled with the run-time-selected target
/// features; a closure would be called through a shim that is not).
struct Forward<'a> {
    k: &'a mut PsKernel,
    ps: &'a [c64],
    y: &'a mut [c64],
}

impl pulp::WithSimd for Forward<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        self.k.forward_body(self.ps, self.y);
    }
}

/// [`PsKernel::backward`] as a pulp operation.
struct Backward<'a> {
    k: &'a mut PsKernel,
    g: &'a [c64],
    egrad: &'a mut [c64],
}

impl pulp::WithSimd for Backward<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        self.k.backward_body(self.g, self.egrad);
    }
}

#[cfg(test)]
mod tests {
    use rand::{RngExt, SeedableRng};

    use super::*;
    use crate::context::Workspace;

    /// The kernel's `y` and `egrad` equal the reference functions' bit for bit (`==` on every
    /// value) for every objective, on a linear and a planar context, at random phases and
    /// delays.
    #[test]
    fn kernel_is_bit_identical_to_the_reference() {
        let band = nf_channel::Band::new(300e9, 30e9, 4).unwrap();
        let ula = nf_channel::Ula::new(32, 0.5e-3).unwrap();
        let users = [nf_channel::Polar::new(0.6, 0.3), nf_channel::Polar::new(0.8, -0.25)];
        let nv = nf_channel::signal::noise_variances(
            &band.frequencies_hz(),
            &users,
            nf_channel::Snr::from_db(0.0).unwrap(),
        );
        let p = hybrid_array::Partition::new(32, 4, 4).unwrap();
        let lin = DesignContext::new(&ula, &band, p, 5e-9, &users, &nv, 16).unwrap();
        let ura = nf_channel::Ura::new(8, 4, 0.5e-3, 0.5e-3).unwrap();
        let sph = [nf_channel::Spherical::new(0.6, 0.3, 0.2), nf_channel::Spherical::new(0.8, -0.25, -0.15)];
        let planar = DesignContext::new_planar(&ura, &band, p, 5e-9, &sph, &nv, 16).unwrap();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        for ctx in [&lin, &planar] {
            for obj in Objective::ALL {
                let ps: Vec<c64> =
                    (0..32).map(|_| c64::from_polar(1.0, rng.random_range(0.0..6.3))).collect();
                let delays: Vec<f64> = (0..16).map(|_| rng.random_range(0.0..5e-9)).collect();
                let mut ws = Workspace::default();
                ctx.set_delays(&delays, &mut ws);
                ctx.forward(obj, &ps, &mut ws);
                let mut k = PsKernel::new(ctx, obj, &ws.tau);
                let mut y = vec![c64::new(f64::NAN, 0.0); ws.y.len()];
                k.forward(&ps, &mut y);
                for &c in &k.cols {
                    assert!(y[c * 4..(c + 1) * 4] == ws.y[c * 4..(c + 1) * 4], "{obj}: y column {c}");
                }
                ws.g = (0..ws.y.len())
                    .map(|_| c64::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0)))
                    .collect();
                let mut want = vec![c64::new(0.0, 0.0); 32];
                ctx.backward_ps(obj, &mut ws, &mut want);
                let mut got = vec![c64::new(f64::NAN, 0.0); 32];
                k.backward(&ws.g, &mut got);
                assert!(got == want, "{obj}: egrad");
            }
        }
    }
}
