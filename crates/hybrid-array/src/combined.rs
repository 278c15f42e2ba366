//! Combined steering: `Q_m` applied to a user's steering phasor and its derivative weightings
//! for every subcarrier in one fused O(N M) pass (MODEL.md §3–4).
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

use faer::c64;
use nf_channel::{SPEED_OF_LIGHT_M_PER_S, UserGeometry};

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
    /// steering vector removes (MODEL §7, numerics).
    Curvature,
    /// Skip the derivative columns (`q1 = q2 = 0`): steering only.
    None,
}

/// Output of [`Combiner::combine_user`]: `M` blocks of three `N_d`-vectors `(q0, q1, q2)`.
#[derive(Debug, Clone, Default)]
pub struct CombinedSteering {
    rf_chains: usize,
    subcarriers: usize,
    data: Vec<c64>,
}

impl CombinedSteering {
    fn reset(&mut self, rf_chains: usize, subcarriers: usize) {
        self.rf_chains = rf_chains;
        self.subcarriers = subcarriers;
        self.data.clear();
        self.data.resize(3 * rf_chains * subcarriers, c64::new(0.0, 0.0));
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

/// Reusable buffers for [`Combiner::combine_user`] (structure of arrays, so that the loops over
/// elements vectorise).
#[derive(Debug, Clone, Default)]
pub struct CombineScratch {
    vr: Vec<f64>,
    vi: Vec<f64>,
    mr: Vec<f64>,
    mi: Vec<f64>,
    phase: Vec<f64>,
}

/// `Σ x` with four independent accumulators (so that the loop vectorises; the order of the
/// additions is fixed, so the result is deterministic).
#[inline(always)]
fn sum_lanes(x: &[f64]) -> f64 {
    let mut acc = [0.0; 4];
    let (chunks, tail) = x.as_chunks::<4>();
    for c in chunks {
        for k in 0..4 {
            acc[k] += c[k];
        }
    }
    let tail: f64 = tail.iter().sum();
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

/// `Σ x_n w_n`, four accumulators.
#[inline(always)]
fn dot_lanes(x: &[f64], w: &[f64]) -> f64 {
    let mut acc = [0.0; 4];
    let (cx, tx) = x.as_chunks::<4>();
    let (cw, tw) = w.as_chunks::<4>();
    for (a, b) in cx.iter().zip(cw) {
        for k in 0..4 {
            acc[k] += a[k] * b[k];
        }
    }
    let tail: f64 = tx.iter().zip(tw).map(|(a, b)| a * b).sum();
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

/// `v ← v ∘ μ` (complex, split planes).
#[inline(always)]
fn step_phasors(vr: &mut [f64], vi: &mut [f64], mr: &[f64], mi: &[f64]) {
    for (((r, i), &a), &b) in vr.iter_mut().zip(vi.iter_mut()).zip(mr.iter()).zip(mi.iter()) {
        let (x, y) = (*r, *i);
        *r = x * a - y * b;
        *i = x * b + y * a;
    }
}

impl Combiner {
    /// `v_n ← Q_m[i(n), n] · exp(−j k_m e_n)` exactly, for subcarrier `m`.
    #[inline(always)]
    fn seed(&self, m: usize, excess: &[f64], phase: &mut [f64], vr: &mut [f64], vi: &mut [f64]) {
        let k = std::f64::consts::TAU * self.frequencies_hz()[m] / SPEED_OF_LIGHT_M_PER_S;
        for (p, &e) in phase.iter_mut().zip(excess) {
            *p = k * e;
        }
        let (qr, qi) = self.element_weights(m);
        for ((((p, r), i), &a), &b) in
            phase.iter().zip(vr.iter_mut()).zip(vi.iter_mut()).zip(&qr[..]).zip(&qi[..])
        {
            let (s, c) = nf_channel::phasor::sin_cos(*p);
            *r = a * c + b * s;
            *i = b * c - a * s;
        }
    }

    /// Fills `out` with `(q0, q1, q2)` of every subcarrier for the user of `geom` (see the module
    /// docs). O(N M) and allocation-free once `out` and `scratch` have grown.
    ///
    /// Implementation: `v_n(m) = Q_m[i(n), n] b_{m,n}` obeys one recurrence over `m` with the
    /// per-element multiplier `exp(−j2π(B/M)(d_{k,n} − d_k)/c) · exp(+j2π(B/M) t_{i(n),l(n)})`
    /// (both factors are geometric in `m`), so each subcarrier costs one complex multiply per
    /// element and the chain outputs are plain sums over contiguous element ranges.
    ///
    /// # Panics
    /// If `geom` has a different number of elements than the partition, or derivative columns
    /// are asked of a geometry built by `update_distances`.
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
        out.reset(nd, mm);
        let e = &geom.excess_m;
        let derivs = range != RangeColumn::None;
        assert!(!derivs || geom.has_derivatives(), "derivative columns need UserGeometry::update");
        let wrng: &[f64] = match range {
            RangeColumn::Full => &geom.ddist_drange,
            RangeColumn::Curvature => &geom.ddist_drange_curvature,
            RangeColumn::None => &[],
        };
        let wt: &[f64] = if derivs { &geom.ddist_dangle_m } else { &[] };
        let CombineScratch { vr, vi, mr, mi, phase } = scratch;
        for v in [&mut *vr, &mut *vi, &mut *mr, &mut *mi, &mut *phase] {
            v.resize(n, 0.0);
        }
        // The whole kernel is compiled for the best instruction set found at run time (pulp:
        // AVX2 + FMA where present); every helper is inlined into it. No FMA contraction
        // happens implicitly, so the result is the same on every instruction set.
        pulp::Arch::new()
            .dispatch(Kernel {
                comb: self,
                e,
                wrng,
                wt,
                derivs,
                scratch: CombineScratch {
                    vr: std::mem::take(vr),
                    vi: std::mem::take(vi),
                    mr: std::mem::take(mr),
                    mi: std::mem::take(mi),
                    phase: std::mem::take(phase),
                },
                out,
            })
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
    fn with_simd<S: pulp::Simd>(self, _simd: S) -> Returned {
        let Kernel { comb, e, wrng, wt, derivs, mut scratch, out } = self;
        let CombineScratch { vr, vi, mr, mi, phase } = &mut scratch;
        let p = comb.partition();
        let (nd, per_chain) = (p.rf_chains(), p.elements_per_chain());
        let mm = comb.subcarriers();
        comb.seed(0, e, phase, vr, vi);
        if mm > 1 {
            // Multiplier: exp(−jΔk e_n) · exp(+j2πΔf t_{g(n)}).
            let dk = std::f64::consts::TAU * comb.spacing_hz() / SPEED_OF_LIGHT_M_PER_S;
            for ((p, &en), (r, i)) in phase.iter_mut().zip(e).zip(mr.iter_mut().zip(mi.iter_mut())) {
                *p = dk * en;
                let (s, c) = nf_channel::phasor::sin_cos(*p);
                (*r, *i) = (c, -s);
            }
            for ((r, i), t) in mr.iter_mut().zip(mi.iter_mut()).zip(comb.ttd_steps()) {
                let (a, b) = (*r, *i);
                *r = a * t.re - b * t.im;
                *i = a * t.im + b * t.re;
            }
        }
        for m in 0..mm {
            if m > 0 {
                if m % RESYNC_EVERY == 0 {
                    comb.seed(m, e, phase, vr, vi);
                } else {
                    step_phasors(vr, vi, mr, mi);
                }
            }
            let base = 3 * m * nd;
            for i in 0..nd {
                let lo = i * per_chain;
                let (cr, ci) = (&vr[lo..lo + per_chain], &vi[lo..lo + per_chain]);
                out.data[base + i] = c64::new(sum_lanes(cr), sum_lanes(ci));
                if derivs {
                    let (w1, w2) = (&wrng[lo..lo + per_chain], &wt[lo..lo + per_chain]);
                    out.data[base + nd + i] = c64::new(dot_lanes(cr, w1), dot_lanes(ci, w1));
                    out.data[base + 2 * nd + i] = c64::new(dot_lanes(cr, w2), dot_lanes(ci, w2));
                }
            }
        }
        Returned(scratch)
    }
}
