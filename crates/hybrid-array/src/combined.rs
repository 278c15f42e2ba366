//! Combined steering: `Q_m` applied to a user's steering phasor and its derivative weightings
//! for every subcarrier in one fused O(N M) pass (docs/model.md §3–4).
//!
//! For user `k` let `b_{m,n} = exp(−j 2π f_m (d_{k,n} − d_k)/c)` (the steering phasor without its
//! common phase `ρ_{m,k} = exp(−j2π f_m d_k/c)` and gain `α_{m,k}`). The kernel returns, per `m`,
//! `q0 = Q_m b_m`, `q1 = Q_m (b_m ∘ w)` with `w_n = ∂d_{k,n}/∂d_k` (or its curvature part
//! `∂d_{k,n}/∂d_k − 1`) and `q2 = Q_m (b_m ∘ ∂d_{k,n}/∂θ_k)`, from which
//! `Q_m s = αρ q0`, `Q_m ∂s/∂d = αρ(−q0/d − j k_m q1)`, `Q_m ∂s/∂θ = αρ(−j k_m q2)`, `k_m = 2πf_m/c`.
//!
//! Subcarrier phasors use the recurrence `b_{m+1,n} = b_{m,n} · exp(−j2π (B/M)(d_{k,n} − d_k)/c)`,
//! exact because the `f_m` are equally spaced; it is re-seeded from an exact exponential every
//! [`RESYNC_EVERY`] subcarriers so that rounding cannot accumulate.
//!
//! The kernel is dispatched through `nf_channel::simd::arch()`: the widest instruction set of the
//! CPU unless `NFLOC_SIMD` forces one (`scalar`, `avx2`, `avx512`); every choice gives the same
//! bits (docs/decisions.md entries 25 and 38; tested in `tests/isa.rs`).

use faer::c64;
use nf_channel::{RangeDerivative, SPEED_OF_LIGHT_M_PER_S, UserGeometry};

use crate::Combiner;

/// Subcarriers between exact re-seeds of the phasor recurrence (error ≤ ~16 ulp in between).
pub const RESYNC_EVERY: usize = 16;

/// Which range weighting the kernel forms.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RangeColumn {
    /// `w_n = ∂d_{k,n}/∂d_k`: the true range derivative.
    Full,
    /// `w_n = ∂d_{k,n}/∂d_k − 1`: only the wavefront-curvature part. It differs from the true
    /// column by a multiple of the steering vector, which a projection orthogonal to the
    /// steering vector removes (docs/model.md §7, numerics).
    Curvature,
    /// Skip the derivative columns (`q1 = q2 = 0`): steering only.
    None,
}

impl RangeColumn {
    /// The range derivative a [`UserGeometry`] needs for this column (`None`: distances only,
    /// `UserGeometry::update_distances`).
    pub fn derivative(self) -> Option<RangeDerivative> {
        match self {
            RangeColumn::Full => Some(RangeDerivative::Full),
            RangeColumn::Curvature => Some(RangeDerivative::Curvature),
            RangeColumn::None => None,
        }
    }
}

/// Output of [`Combiner::combine_user`]: `M` blocks of three `N_d`-vectors `(q0, q1, q2)`.
#[derive(Debug, Clone, Default)]
pub struct CombinedSteering {
    rf_chains: usize,
    subcarriers: usize,
    data: Vec<c64>,
    /// The derivative columns of `data` are known to be zero (a steering-only call wrote them
    /// and no call since wrote derivatives): the next steering-only call need not zero them.
    derivatives_zero: bool,
}

impl CombinedSteering {
    /// Sizes the blocks for `rf_chains × subcarriers`. Only the derivative columns are zeroed,
    /// and only when the kernel will not write them (`derivs = false`) and they are not known to
    /// be zero already (same shape, last call steering-only): the kernel overwrites every other
    /// entry.
    fn reset(&mut self, rf_chains: usize, subcarriers: usize, derivs: bool) {
        let len = 3 * rf_chains * subcarriers;
        let same = (self.rf_chains, self.subcarriers, self.data.len()) == (rf_chains, subcarriers, len);
        self.rf_chains = rf_chains;
        self.subcarriers = subcarriers;
        self.data.resize(len, c64::new(0.0, 0.0));
        if !derivs && (!same || !self.derivatives_zero) {
            for block in self.data.chunks_exact_mut(3 * rf_chains) {
                block[rf_chains..].fill(c64::new(0.0, 0.0));
            }
        }
        self.derivatives_zero = !derivs;
    }

    /// Number of RF chains `N_d`.
    pub fn rf_chains(&self) -> usize {
        self.rf_chains
    }

    /// Number of subcarriers `M`.
    pub fn subcarriers(&self) -> usize {
        self.subcarriers
    }

    fn col(&self, m: usize, j: usize) -> &[c64] {
        let nd = self.rf_chains;
        let lo = (3 * m + j) * nd;
        &self.data[lo..lo + nd]
    }

    /// `q0 = Q_m b_m`.
    pub fn phasor(&self, m: usize) -> &[c64] {
        self.col(m, 0)
    }

    /// `q1 = Q_m (b_m ∘ w)` (range weighting chosen by [`RangeColumn`]).
    pub fn range_weighted(&self, m: usize) -> &[c64] {
        self.col(m, 1)
    }

    /// `q2 = Q_m (b_m ∘ ∂d_{k,n}/∂θ_k)`, metres per radian.
    pub fn angle_weighted(&self, m: usize) -> &[c64] {
        self.col(m, 2)
    }
}

/// Reusable buffers for [`Combiner::combine_user`]: per element in the combiner's lane order
/// (structure of arrays, so that the loops over elements vectorise), and per chain.
#[derive(Debug, Clone, Default)]
pub struct CombineScratch {
    vr: Vec<f64>,
    vi: Vec<f64>,
    mr: Vec<f64>,
    mi: Vec<f64>,
    excess: Vec<f64>,
    w1: Vec<f64>,
    w2: Vec<f64>,
    sums: Vec<f64>,
}

/// The planes of [`chain_sums`]: lane-ordered `v` (re, im), the step multiplier `μ` (re, im)
/// and the derivative weights `w1`, `w2` (empty without derivative columns).
struct Planes<'a> {
    vr: &'a mut [f64],
    vi: &'a mut [f64],
    mr: &'a [f64],
    mi: &'a [f64],
    w1: &'a [f64],
    w2: &'a [f64],
}

/// One block of `V` SIMD vectors (lanes `c..c + V·L`) of the chain sums of `MS` consecutive
/// subcarriers in one pass over the rows. For subcarrier `s` of the pass, each row first steps
/// `v ← v ∘ μ` (all but the first subcarrier of the pass, and the first too when `step0`), then
/// adds `v` to column 0 and, when `C = 3`, `v ∘ w1` and `v ∘ w2` to columns 1 and 2:
/// `s_{s,col,i} = Σ_j x[j N_d + i]`, written to `sr`/`si` at `(s·C + col)·N_d + i`.
///
/// Every accumulator adds the rows in row order, lane by lane, with the same operations as a
/// pass per column and subcarrier (the step is one fused multiply-add after a product, the
/// weighted terms a product then an add), so neither the fusion nor the vector width changes a
/// bit; the `2·C·MS·V` independent accumulators only hide the latency of the additions. A row's
/// `v`, `μ` and weights are loaded once into registers and `v` is stored once after its last
/// step (the operations are those of stepping in memory, so the bits are too).
#[inline(always)]
fn block_sums<S: pulp::Simd, const V: usize, const C: usize, const MS: usize>(
    simd: S,
    pl: &mut Planes<'_>,
    step0: bool,
    c: usize,
    nd: usize,
    sr: &mut [f64],
    si: &mut [f64],
) {
    let w = V * S::F64_LANES;
    let zero = simd.splat_f64s(0.0);
    let (mut ar, mut ai) = ([[[zero; V]; C]; MS], [[[zero; V]; C]; MS]);
    let steps = MS > 1 || step0;
    // Without derivative columns the weight planes are empty: any plane of length N stands in
    // for them (never read), so that the rows below zip over every plane.
    let (w1, w2) = if C == 3 { (pl.w1, pl.w2) } else { (pl.mr, pl.mr) };
    let rows = pl
        .vr
        .chunks_exact_mut(nd)
        .zip(pl.vi.chunks_exact_mut(nd))
        .zip(pl.mr.chunks_exact(nd).zip(pl.mi.chunks_exact(nd)))
        .zip(w1.chunks_exact(nd).zip(w2.chunks_exact(nd)));
    for (((vr, vi), (mr, mi)), (w1, w2)) in rows {
        let (vr, vi) = (&mut vr[c..c + w], &mut vi[c..c + w]);
        let (mut x, mut y) = (load::<S, V>(vr), load::<S, V>(vi));
        let (a, b) = if steps { (load::<S, V>(&mr[c..c + w]), load::<S, V>(&mi[c..c + w])) } else { (x, y) };
        let (u1, u2) =
            if C == 3 { (load::<S, V>(&w1[c..c + w]), load::<S, V>(&w2[c..c + w])) } else { (x, y) };
        for s in 0..MS {
            for k in 0..V {
                if s > 0 || step0 {
                    let (p, q) = (x[k], y[k]);
                    x[k] = simd.negate_mul_add_f64s(q, b[k], simd.mul_f64s(p, a[k]));
                    y[k] = simd.mul_add_f64s(p, b[k], simd.mul_f64s(q, a[k]));
                }
                ar[s][0][k] = simd.add_f64s(ar[s][0][k], x[k]);
                ai[s][0][k] = simd.add_f64s(ai[s][0][k], y[k]);
                if C == 3 {
                    ar[s][1][k] = simd.add_f64s(ar[s][1][k], simd.mul_f64s(x[k], u1[k]));
                    ai[s][1][k] = simd.add_f64s(ai[s][1][k], simd.mul_f64s(y[k], u1[k]));
                    ar[s][C - 1][k] = simd.add_f64s(ar[s][C - 1][k], simd.mul_f64s(x[k], u2[k]));
                    ai[s][C - 1][k] = simd.add_f64s(ai[s][C - 1][k], simd.mul_f64s(y[k], u2[k]));
                }
            }
        }
        if steps {
            S::as_mut_simd_f64s(vr).0.copy_from_slice(&x);
            S::as_mut_simd_f64s(vi).0.copy_from_slice(&y);
        }
    }
    for s in 0..MS {
        for col in 0..C {
            let o = (s * C + col) * nd + c;
            S::as_mut_simd_f64s(&mut sr[o..o + w]).0.copy_from_slice(&ar[s][col]);
            S::as_mut_simd_f64s(&mut si[o..o + w]).0.copy_from_slice(&ai[s][col]);
        }
    }
}

/// The `V` SIMD vectors of `x` (whose length is `V` vectors).
#[inline(always)]
fn load<S: pulp::Simd, const V: usize>(x: &[f64]) -> [S::f64s; V] {
    let v = S::as_simd_f64s(x).0;
    let mut out = [v[0]; V];
    out.copy_from_slice(&v[..V]);
    out
}

/// The chain sums of `MS` consecutive subcarriers with `C` columns (see [`block_sums`]) of
/// lane-ordered planes: in blocks of four, two or one SIMD vectors (as many as keep the `2·C·MS·V`
/// accumulators within 24 registers), then lanes, so that wide arrays and narrow ones both
/// vectorise.
#[inline(always)]
fn chain_sums<S: pulp::Simd, const C: usize, const MS: usize>(
    simd: S,
    pl: &mut Planes<'_>,
    step0: bool,
    nd: usize,
    sr: &mut [f64],
    si: &mut [f64],
) {
    let l = S::F64_LANES;
    let mut c = 0;
    // 2·C·MS·V accumulators: V = 4 for one column of one subcarrier, 2 for three columns or two
    // subcarriers, 1 for three columns of two subcarriers.
    if C * MS == 1 {
        while c + 4 * l <= nd {
            block_sums::<S, 4, C, MS>(simd, pl, step0, c, nd, sr, si);
            c += 4 * l;
        }
    }
    if C * MS <= 3 {
        while c + 2 * l <= nd {
            block_sums::<S, 2, C, MS>(simd, pl, step0, c, nd, sr, si);
            c += 2 * l;
        }
    }
    while c + l <= nd {
        block_sums::<S, 1, C, MS>(simd, pl, step0, c, nd, sr, si);
        c += l;
    }
    // The last lanes run the same code at width one (pulp's scalar fallback fuses `mul_add`
    // exactly as the hardware does, so every lane gets the same arithmetic).
    for c in c..nd {
        block_sums::<pulp::Scalar, 1, C, MS>(pulp::Scalar::new(), pl, step0, c, nd, sr, si);
    }
}

/// `v ← w ∘ exp(−j k e)` lane by lane (complex, split planes): the exact seed of the phasor
/// recurrence (`w = Q_m[i(n), n]`, `k = k_m`) and its multiplier (`w` = the TTD step, `k = Δk`).
#[inline(always)]
fn rotate<S: pulp::Simd>(simd: S, k: f64, e: &[f64], w: [&[f64]; 2], v: [&mut [f64]; 2]) {
    use nf_channel::phasor::sin_cos_simd;
    let ([wr, wi], [vr, vi]) = (w, v);
    let (eh, et) = S::as_simd_f64s(e);
    let ((wrh, wrt), (wih, wit)) = (S::as_simd_f64s(wr), S::as_simd_f64s(wi));
    let ((vrh, vrt), (vih, vit)) = (S::as_mut_simd_f64s(vr), S::as_mut_simd_f64s(vi));
    let kv = simd.splat_f64s(k);
    for ((((e, a), b), r), i) in eh.iter().zip(wrh).zip(wih).zip(vrh).zip(vih) {
        let (s, c) = sin_cos_simd(simd, simd.mul_f64s(kv, *e));
        *r = simd.add_f64s(simd.mul_f64s(*a, c), simd.mul_f64s(*b, s));
        *i = simd.sub_f64s(simd.mul_f64s(*b, c), simd.mul_f64s(*a, s));
    }
    if !et.is_empty() {
        // The tail runs the same code at width one (see `chain_sums`).
        rotate(pulp::Scalar::new(), k, et, [wrt, wit], [vrt, vit]);
    }
}

/// `dst ← src` in the combiner's lane order (lane `j N_d + i` holds element `i N_t N_s + j`): a
/// transpose of the `N_d × N_t N_s` chain-major array `src`.
pub(crate) fn to_lane_order(comb: &Combiner, src: &[f64], dst: &mut [f64]) {
    let (nd, per_chain) = (comb.partition().rf_chains(), comb.partition().elements_per_chain());
    for (i, chain) in src.chunks_exact(per_chain).enumerate() {
        for (x, &v) in dst[i..].iter_mut().step_by(nd).zip(chain) {
            *x = v;
        }
    }
}

/// The exact seed of the phasor recurrence at subcarrier `m`, in lane order:
/// `v ← Q_m[i(n), n] exp(−jk_m e_n)`, `k_m = 2πf_m/c`, `e` the lane-ordered excesses.
#[inline(always)]
pub(crate) fn seed<S: pulp::Simd>(simd: S, comb: &Combiner, m: usize, e: &[f64], v: [&mut [f64]; 2]) {
    let k = std::f64::consts::TAU * comb.frequencies_hz()[m] / SPEED_OF_LIGHT_M_PER_S;
    let (qr, qi) = comb.element_weights(m);
    rotate(simd, k, e, [&qr, &qi], v);
}

/// The recurrence's per-lane multiplier `μ = exp(−jΔk e_n) · exp(+j2πΔf t_{g(n)})` from one
/// subcarrier to the next (`Δk = 2πΔf/c`).
#[inline(always)]
pub(crate) fn multiplier<S: pulp::Simd>(simd: S, comb: &Combiner, e: &[f64], mu: [&mut [f64]; 2]) {
    let dk = std::f64::consts::TAU * comb.spacing_hz() / SPEED_OF_LIGHT_M_PER_S;
    let (tr, ti) = comb.ttd_steps();
    rotate(simd, dk, e, [tr, ti], mu);
}

impl Combiner {
    /// Fills `out` with `(q0, q1, q2)` of every subcarrier for the user of `geom` (see the module
    /// docs). O(N M) and allocation-free once `out` and `scratch` have grown.
    ///
    /// Implementation: `v_n(m) = Q_m[i(n), n] b_{m,n}` obeys one recurrence over `m` with the
    /// per-element multiplier `exp(−j2π(B/M)(d_{k,n} − d_k)/c) · exp(+j2π(B/M) t_{i(n),l(n)})`
    /// (both factors are geometric in `m`), so each subcarrier costs one complex multiply per
    /// element. The elements are held in the combiner's lane order (element `j` of chain `i` at
    /// `j N_d + i`), so the `N_d` chain outputs are sums of `N_t N_s` contiguous rows: vertical
    /// SIMD additions, fused with the step, with no horizontal reductions. One pass over the
    /// elements forms all three columns of two subcarriers (the recurrence advanced twice), so
    /// that 12 independent sums per SIMD vector hide the latency of the additions; each sum still
    /// adds its rows in row order, so the bits are those of one pass per column and subcarrier.
    ///
    /// # Panics
    /// If `geom` has a different number of elements than the partition, or derivative columns
    /// are asked of a geometry built by `update_distances` (or by `update_for` without this
    /// range column).
    #[track_caller]
    pub fn combine_user(
        &self,
        geom: &UserGeometry,
        range: RangeColumn,
        out: &mut CombinedSteering,
        scratch: &mut CombineScratch,
    ) {
        let p = self.partition();
        let n = p.elements();
        assert_eq!(geom.excess_m.len(), n, "geometry and partition disagree on N");
        let nd = p.rf_chains();
        let mm = self.subcarriers();
        let e = &geom.excess_m;
        let derivs = range != RangeColumn::None;
        out.reset(nd, mm, derivs);
        assert!(
            range.derivative().is_none_or(|r| geom.has_range_derivative(r)),
            "derivative columns need UserGeometry::update (or update_for with this range column)"
        );
        let wrng: &[f64] = match range {
            RangeColumn::Full => &geom.ddist_drange,
            RangeColumn::Curvature => &geom.ddist_drange_curvature,
            RangeColumn::None => &[],
        };
        let wt: &[f64] = if derivs { &geom.ddist_dangle_m } else { &[] };
        let CombineScratch { vr, vi, mr, mi, excess, w1, w2, sums } = scratch;
        for v in [&mut *vr, &mut *vi, &mut *mr, &mut *mi, &mut *excess] {
            v.resize(n, 0.0);
        }
        for v in [&mut *w1, &mut *w2] {
            v.resize(if derivs { n } else { 0 }, 0.0);
        }
        // Sums of up to two subcarriers of three columns, re then im.
        sums.resize(2 * 6 * nd, 0.0);
        // The whole kernel is compiled for the instruction set of `simd::arch()` (the best found
        // at run time unless NFLOC_SIMD forces one); every helper is inlined into it. Fused multiply-adds are
        // written out (`mul_add_f64s`) and pulp's scalar fallback computes them exactly fused
        // too, so the result is the same on every instruction set, bit for bit.
        nf_channel::simd::arch()
            .dispatch(Kernel { comb: self, e, wrng, wt, derivs, scratch: std::mem::take(scratch), out })
            .restore(scratch);
    }
}

/// The body of [`Combiner::combine_user`], as a pulp operation so that it is compiled with the
/// run-time-selected target features (a closure would be called through a shim that is not).
struct Kernel<'a> {
    comb: &'a Combiner,
    e: &'a [f64],
    wrng: &'a [f64],
    wt: &'a [f64],
    derivs: bool,
    scratch: CombineScratch,
    out: &'a mut CombinedSteering,
}

/// The scratch buffers handed back after the kernel.
struct Returned(CombineScratch);

impl Returned {
    fn restore(self, scratch: &mut CombineScratch) {
        *scratch = self.0;
    }
}

impl pulp::WithSimd for Kernel<'_> {
    type Output = Returned;

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, simd: S) -> Returned {
        let Kernel { comb, e, wrng, wt, derivs, mut scratch, out } = self;
        let CombineScratch { vr, vi, mr, mi, excess, w1, w2, sums } = &mut scratch;
        let nd = comb.partition().rf_chains();
        to_lane_order(comb, e, excess);
        if derivs {
            to_lane_order(comb, wrng, w1);
            to_lane_order(comb, wt, w2);
        }
        let mm = comb.subcarriers();
        seed(simd, comb, 0, excess, [vr, vi]);
        if mm > 1 {
            multiplier(simd, comb, excess, [mr, mi]);
        }
        let half = sums.len() / 2;
        let (sr, si) = sums.split_at_mut(half);
        // Subcarriers in pairs (one pass over the rows advances the recurrence twice); a pair
        // never spans a re-seed, which only a pair's first subcarrier can need.
        let mut m = 0;
        while m < mm {
            let step0 = m > 0 && m % RESYNC_EVERY != 0;
            if m > 0 && !step0 {
                seed(simd, comb, m, excess, [vr, vi]);
            }
            let ms = if m + 1 < mm && (m + 1) % RESYNC_EVERY != 0 { 2 } else { 1 };
            let mut pl = Planes { vr, vi, mr, mi, w1, w2 };
            match (derivs, ms) {
                (true, 2) => chain_sums::<S, 3, 2>(simd, &mut pl, step0, nd, sr, si),
                (true, _) => chain_sums::<S, 3, 1>(simd, &mut pl, step0, nd, sr, si),
                (false, 2) => chain_sums::<S, 1, 2>(simd, &mut pl, step0, nd, sr, si),
                (false, _) => chain_sums::<S, 1, 1>(simd, &mut pl, step0, nd, sr, si),
            }
            let cols = if derivs { 3 } else { 1 };
            for s in 0..ms {
                let base = 3 * (m + s) * nd;
                for col in 0..cols {
                    let o = &mut out.data[base + col * nd..base + (col + 1) * nd];
                    let lo = (s * cols + col) * nd;
                    for ((o, &r), &i) in o.iter_mut().zip(&sr[lo..lo + nd]).zip(&si[lo..lo + nd]) {
                        *o = c64::new(r, i);
                    }
                }
            }
            m += ms;
        }
        Returned(scratch)
    }
}
