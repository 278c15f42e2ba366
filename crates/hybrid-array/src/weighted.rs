//! Weighted chain sums: `Q_m b_m` and `Q_m (b_m ∘ w_c)` for any number `C` of real element weight
//! planes `w_c`, every subcarrier, in one O(N M (1 + C)) kernel (docs/model.md §3–4, §10).
//!
//! `b_{m,n} = exp(−j 2π f_m (d_{k,n} − d_k)/c)` is the steering phasor of
//! [`Combiner::combine_user`](crate::Combiner::combine_user), formed by the same recurrence over
//! `m` with the same exact re-seeds ([`RESYNC_EVERY`]) in the same lane order. The weighted sums
//! are what a derivative needs beyond the first: the exact Hessian of the planar likelihood takes
//! fifteen planes (three first derivatives of `δ_n = d_{k,n} − d_k`, six products of them and six
//! second derivatives), which the three-column kernel would form in five passes of its own
//! recurrence and a chain-major scalar loop in many more operations.
//!
//! Column 0 is `Q_m b_m` with the bits of `combine_user`'s `q0` (the same recurrence and the same
//! additions in the same order). The weighted columns accumulate with fused multiply-adds, so
//! they need not equal `combine_user`'s `q1`, `q2` (a product, then an add) to the bit. Every
//! instruction set gives the same bits (pulp's scalar fallback fuses `mul_add` as the hardware
//! does; tested in `tests/isa.rs`).

use faer::c64;

use crate::Combiner;
use crate::combined::{RESYNC_EVERY, multiplier, seed, to_lane_order};

/// Weighted columns per pass over the rows besides the step: 2 accumulators each, within the 16
/// vector registers of AVX2 together with the phasor, the multiplier and a weight.
const FIRST_PASS: usize = 4;
/// Weighted columns per later pass (the phasor is already stepped).
const LATER_PASS: usize = 6;

/// Output of [`Combiner::combine_weighted`]: per subcarrier `1 + C` chain vectors of length
/// `N_d`, `Q_m b_m` first, then `Q_m (b_m ∘ w_c)` in the order of the weight planes.
#[derive(Debug, Clone, Default)]
pub struct WeightedSteering {
    rf_chains: usize,
    subcarriers: usize,
    columns: usize,
    data: Vec<c64>,
}

impl WeightedSteering {
    /// Number of RF chains `N_d`.
    pub fn rf_chains(&self) -> usize {
        self.rf_chains
    }

    /// Number of subcarriers `M`.
    pub fn subcarriers(&self) -> usize {
        self.subcarriers
    }

    /// Columns per subcarrier, `1 + C`.
    pub fn columns(&self) -> usize {
        self.columns
    }

    /// Column `col` of subcarrier `m`: `Q_m b_m` for `col = 0`, else `Q_m (b_m ∘ w_{col−1})`.
    ///
    /// # Panics
    /// If `m ≥ M` or `col ≥ 1 + C`.
    #[track_caller]
    pub fn column(&self, m: usize, col: usize) -> &[c64] {
        assert!(m < self.subcarriers && col < self.columns, "column ({m}, {col}) out of range");
        let lo = (m * self.columns + col) * self.rf_chains;
        &self.data[lo..lo + self.rf_chains]
    }
}

/// Reusable buffers for [`Combiner::combine_weighted`], in the combiner's lane order.
#[derive(Debug, Clone, Default)]
pub struct WeightedScratch {
    vr: Vec<f64>,
    vi: Vec<f64>,
    mr: Vec<f64>,
    mi: Vec<f64>,
    excess: Vec<f64>,
    planes: Vec<f64>,
    sr: Vec<f64>,
    si: Vec<f64>,
}

impl Combiner {
    /// Fills `out` with `Q_m b_m` and `Q_m (b_m ∘ w_c)` of every subcarrier for the element
    /// excesses `excess_m` (`d_{k,n} − d_k`, metres) and the real element weights `weights`
    /// (each of length `N`, element order). O(N M (1 + C)) and allocation-free once `out` and
    /// `scratch` have grown.
    ///
    /// # Panics
    /// If `excess_m` or a weight plane does not have `N` entries.
    #[track_caller]
    pub fn combine_weighted(
        &self,
        excess_m: &[f64],
        weights: &[&[f64]],
        out: &mut WeightedSteering,
        scratch: &mut WeightedScratch,
    ) {
        let p = self.partition();
        let (n, nd) = (p.elements(), p.rf_chains());
        assert_eq!(excess_m.len(), n, "excesses and partition disagree on N");
        assert!(weights.iter().all(|w| w.len() == n), "every weight plane needs N entries");
        let (mm, cols) = (self.subcarriers(), 1 + weights.len());
        out.rf_chains = nd;
        out.subcarriers = mm;
        out.columns = cols;
        out.data.resize(mm * cols * nd, c64::new(0.0, 0.0));
        let WeightedScratch { vr, vi, mr, mi, excess, planes, sr, si } = scratch;
        for v in [&mut *vr, &mut *vi, &mut *mr, &mut *mi, &mut *excess] {
            v.resize(n, 0.0);
        }
        planes.resize(weights.len() * n, 0.0);
        sr.resize(cols * nd, 0.0);
        si.resize(cols * nd, 0.0);
        to_lane_order(self, excess_m, excess);
        for (src, dst) in weights.iter().zip(planes.chunks_exact_mut(n)) {
            to_lane_order(self, src, dst);
        }
        nf_channel::simd::arch().dispatch(WeightedKernel { comb: self, scratch, out });
    }
}

/// The body of [`Combiner::combine_weighted`], as a pulp operation so that it is compiled with
/// the run-time-selected target features.
struct WeightedKernel<'a> {
    comb: &'a Combiner,
    scratch: &'a mut WeightedScratch,
    out: &'a mut WeightedSteering,
}

impl pulp::WithSimd for WeightedKernel<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, simd: S) {
        let WeightedKernel { comb, scratch, out } = self;
        let WeightedScratch { vr, vi, mr, mi, excess, planes, sr, si } = scratch;
        let (n, nd, mm, cols) = (excess.len(), out.rf_chains, out.subcarriers, out.columns);
        seed(simd, comb, 0, excess, [vr, vi]);
        if mm > 1 {
            multiplier(simd, comb, excess, [mr, mi]);
        }
        let count = cols - 1;
        for m in 0..mm {
            let step = m > 0 && m % RESYNC_EVERY != 0;
            if m > 0 && !step {
                seed(simd, comb, m, excess, [vr, vi]);
            }
            let first = count.min(FIRST_PASS);
            let mut rows = Rows { vr, vi, mr, mi, nd, sr, si };
            pass::<S, 1>(simd, &mut rows, step, (planes, n), 0..first);
            let mut c = first;
            while c < count {
                let w = (count - c).min(LATER_PASS);
                pass::<S, 0>(simd, &mut rows, false, (planes, n), c..c + w);
                c += w;
            }
            let block = &mut out.data[m * cols * nd..(m + 1) * cols * nd];
            for ((o, &r), &i) in block.iter_mut().zip(&sr[..]).zip(&si[..]) {
                *o = c64::new(r, i);
            }
        }
    }
}

/// The lane-ordered planes of one subcarrier: the phasor `v` (re, im), the step multiplier `μ`,
/// and the sums `(sr, si)` at `col · N_d + i`.
struct Rows<'a> {
    vr: &'a mut [f64],
    vi: &'a mut [f64],
    mr: &'a [f64],
    mi: &'a [f64],
    nd: usize,
    sr: &'a mut [f64],
    si: &'a mut [f64],
}

/// One pass over the rows for the weight planes `range` (at most [`LATER_PASS`]) of the
/// lane-ordered planes `(planes, N)`, plane `c` written to column `1 + c` (and, when `U = 1`, the
/// unweighted sum to column 0); `step` advances the phasor `v ← v ∘ μ` first.
#[inline(always)]
fn pass<S: pulp::Simd, const U: usize>(
    simd: S,
    rows: &mut Rows<'_>,
    step: bool,
    (planes, n): (&[f64], usize),
    range: std::ops::Range<usize>,
) {
    let plane = |c: usize| &planes[c * n..(c + 1) * n];
    let (c0, col0) = (range.start, 1 + range.start);
    macro_rules! with_width {
        ($($k:literal),*) => {
            match range.len() {
                $($k => lanes::<S, U, $k>(simd, rows, step, std::array::from_fn(|k| plane(c0 + k)), col0),)*
                other => unreachable!("{other} weight planes in one pass"),
            }
        };
    }
    with_width!(0, 1, 2, 3, 4, 5, 6)
}

/// [`pass`] with `W` planes: blocks of one SIMD vector of lanes, then the last lanes at width one
/// (the same arithmetic, see `combine_user`).
#[inline(always)]
fn lanes<S: pulp::Simd, const U: usize, const W: usize>(
    simd: S,
    rows: &mut Rows<'_>,
    step: bool,
    w: [&[f64]; W],
    col0: usize,
) {
    let l = S::F64_LANES;
    let mut c = 0;
    while c + l <= rows.nd {
        block::<S, U, W>(simd, rows, step, w, c, col0);
        c += l;
    }
    for c in c..rows.nd {
        block::<pulp::Scalar, U, W>(pulp::Scalar::new(), rows, step, w, c, col0);
    }
}

/// The sums of lanes `c .. c + L` over every row: each row's `v` (stepped and stored back when
/// `step`) is added to column 0 when `U = 1`, and `v ∘ w_k` fused into column `col0 + k`. The rows
/// are added in row order, lane by lane. `U + W ≤ 1 + LATER_PASS`.
#[inline(always)]
fn block<S: pulp::Simd, const U: usize, const W: usize>(
    simd: S,
    rows: &mut Rows<'_>,
    step: bool,
    w: [&[f64]; W],
    c: usize,
    col0: usize,
) {
    let l = S::F64_LANES;
    let nd = rows.nd;
    let one = |x: &[f64]| S::as_simd_f64s(x).0[0];
    let zero = simd.splat_f64s(0.0);
    let (mut ar, mut ai) = ([zero; 1 + LATER_PASS], [zero; 1 + LATER_PASS]);
    for o in (c..rows.vr.len()).step_by(nd) {
        let (mut x, mut y) = (one(&rows.vr[o..o + l]), one(&rows.vi[o..o + l]));
        if step {
            let (a, b) = (one(&rows.mr[o..o + l]), one(&rows.mi[o..o + l]));
            let (p, q) = (x, y);
            x = simd.negate_mul_add_f64s(q, b, simd.mul_f64s(p, a));
            y = simd.mul_add_f64s(p, b, simd.mul_f64s(q, a));
            S::as_mut_simd_f64s(&mut rows.vr[o..o + l]).0[0] = x;
            S::as_mut_simd_f64s(&mut rows.vi[o..o + l]).0[0] = y;
        }
        if U == 1 {
            ar[0] = simd.add_f64s(ar[0], x);
            ai[0] = simd.add_f64s(ai[0], y);
        }
        for k in 0..W {
            let u = one(&w[k][o..o + l]);
            ar[U + k] = simd.mul_add_f64s(x, u, ar[U + k]);
            ai[U + k] = simd.mul_add_f64s(y, u, ai[U + k]);
        }
    }
    // The unweighted sum to column 0, plane `k` to column `col0 + k`.
    for k in 0..U + W {
        let o = if k < U { c } else { (col0 + k - U) * nd + c };
        S::as_mut_simd_f64s(&mut rows.sr[o..o + l]).0[0] = ar[k];
        S::as_mut_simd_f64s(&mut rows.si[o..o + l]).0[0] = ai[k];
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{AnalogConfig, CombineScratch, CombinedSteering, Partition, RangeColumn};
    use nf_channel::SPEED_OF_LIGHT_M_PER_S;
    use nf_channel::{Band, Polar, Ula, UserGeometry, trial_rng};
    use rand::RngExt;

    /// Every column against the direct sum `Σ_{n ∈ i} Q_m[i,n] exp(−jk_m e_n) w_n` with an exact
    /// exponential per term, on partitions with and without vector tails and subcarrier counts
    /// across the recurrence's re-seed. The TTD phases `2πf_m t` reach `2π · 315 GHz · 5 ns ≈
    /// 1e4` rad, whose rounding (ulp ≈ 2e-12 rad) differs between the combiner's phasors, which
    /// the direct sum uses, and the recurrence's steps; the recurrence drifts by ~16 ulp between
    /// re-seeds and a chain sum of `≤ 16` terms rounds by ~16 ulp of `Σ|w_n|`. So
    /// `1e-11 Σ_{n∈i} |w_n|` bounds the error with room, while a wrong plane, order or weight is
    /// off by `O(Σ|w_n|)`. Column 0 is `combine_user`'s `q0` bit for bit.
    #[test]
    fn weighted_sums_equal_the_direct_sums_and_column_0_is_the_steering() {
        for (i, &(n, nd, nt)) in [(35, 5, 7), (64, 16, 4), (48, 3, 2), (16, 16, 1)].iter().enumerate() {
            let p = Partition::new(n, nd, nt).unwrap();
            let mut rng = trial_rng(31, i as u64);
            let analog = AnalogConfig::random(p, 5e-9, &mut rng).unwrap();
            let ula = Ula::new(n, 5e-4).unwrap();
            let geom = UserGeometry::new(&ula, Polar::new(0.9, 0.3));
            let planes: Vec<Vec<f64>> =
                (0..8).map(|_| (0..n).map(|_| rng.random_range(-2.0..2.0)).collect()).collect();
            let refs: Vec<&[f64]> = planes.iter().map(Vec::as_slice).collect();
            for mm in [1, 5, 17] {
                let band = Band::new(300e9, 30e9, mm).unwrap();
                let comb = Combiner::new(&analog, &band);
                let (mut out, mut scratch) = (WeightedSteering::default(), WeightedScratch::default());
                comb.combine_weighted(&geom.excess_m, &refs, &mut out, &mut scratch);
                assert_eq!((out.rf_chains(), out.subcarriers(), out.columns()), (nd, mm, 9));
                let (mut steer, mut cs) = (CombinedSteering::default(), CombineScratch::default());
                comb.combine_user(&geom, RangeColumn::None, &mut steer, &mut cs);
                let per_chain = p.elements_per_chain();
                for m in 0..mm {
                    let bits =
                        |v: &[c64]| v.iter().map(|z| (z.re.to_bits(), z.im.to_bits())).collect::<Vec<_>>();
                    assert_eq!(
                        bits(out.column(m, 0)),
                        bits(steer.phasor(m)),
                        "N_d = {nd}, M = {mm}, m = {m}"
                    );
                    let km = std::f64::consts::TAU * comb.frequencies_hz()[m] / SPEED_OF_LIGHT_M_PER_S;
                    let t = comb.ttd_phasors(m);
                    for col in 0..9 {
                        for chain in 0..nd {
                            let (mut direct, mut scale) = (c64::new(0.0, 0.0), 0.0);
                            for e in chain * per_chain..(chain + 1) * per_chain {
                                let w = if col == 0 { 1.0 } else { planes[col - 1][e] };
                                let (s, c) = (km * geom.excess_m[e]).sin_cos();
                                let q = comb.phase_shifters()[e] * t[e / p.elements_per_ttd()];
                                direct += q * c64::new(c, -s) * w;
                                scale += w.abs();
                            }
                            let got = out.column(m, col)[chain];
                            assert!(
                                (got - direct).norm() <= 1e-11 * scale,
                                "N = {n}, N_d = {nd}, M = {mm}, m = {m}, column {col}, chain {chain}: {got} vs {direct}"
                            );
                        }
                    }
                }
            }
        }
    }
}
