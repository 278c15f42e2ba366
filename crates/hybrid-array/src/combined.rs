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

/// Reusable buffers for [`Combiner::combine_user`].
#[derive(Debug, Clone, Default)]
pub struct CombineScratch {
    u: Vec<c64>,
    w: Vec<c64>,
    groups: Vec<c64>,
}

impl Combiner {
    /// Fills `out` with `(q0, q1, q2)` of every subcarrier for the user of `geom` (see the module
    /// docs). O(N M) and allocation-free once `out` and `scratch` have grown.
    ///
    /// # Panics
    /// If `geom` has a different number of elements than the partition.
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
        assert_eq!(geom.elements(), n, "geometry and partition disagree on N");
        let (nd, nt, ns, ng) = (p.rf_chains(), p.ttds_per_chain(), p.elements_per_ttd(), p.ttds());
        let mm = self.subcarriers();
        out.reset(nd, mm);
        let ps = self.phase_shifters();
        let e = &geom.excess_m;
        let k0 = std::f64::consts::TAU / SPEED_OF_LIGHT_M_PER_S;
        let dk = k0 * self.spacing_hz();
        scratch.u.resize(n, c64::new(0.0, 0.0));
        scratch.w.resize(n, c64::new(0.0, 0.0));
        scratch.groups.resize(3 * ng, c64::new(0.0, 0.0));
        let (u, w) = (&mut scratch.u, &mut scratch.w);
        let seed = |u: &mut [c64], f: f64| {
            for ((un, &en), a) in u.iter_mut().zip(e).zip(ps) {
                let (s, c) = (k0 * f * en).sin_cos();
                *un = a * c64::new(c, -s);
            }
        };
        seed(u, self.first_freq_hz());
        if mm > 1 {
            for (wn, &en) in w.iter_mut().zip(e) {
                let (s, c) = (dk * en).sin_cos();
                *wn = c64::new(c, -s);
            }
        }
        let wr: &[f64] = match range {
            RangeColumn::Full => &geom.ddist_drange,
            RangeColumn::Curvature => &geom.ddist_drange_curvature,
            RangeColumn::None => &[],
        };
        let wt = &geom.ddist_dangle_m;
        let derivs = range != RangeColumn::None;
        let (g0, rest) = scratch.groups.split_at_mut(ng);
        let (g1, g2) = rest.split_at_mut(ng);
        for m in 0..mm {
            if m > 0 {
                if m % RESYNC_EVERY == 0 {
                    seed(u, self.frequencies_hz()[m]);
                } else {
                    for (un, wn) in u.iter_mut().zip(w.iter()) {
                        *un *= wn;
                    }
                }
            }
            if derivs {
                for g in 0..ng {
                    let lo = g * ns;
                    let (mut s0, mut s1, mut s2) =
                        (c64::new(0.0, 0.0), c64::new(0.0, 0.0), c64::new(0.0, 0.0));
                    for j in lo..lo + ns {
                        let un = u[j];
                        s0 += un;
                        s1 += un * wr[j];
                        s2 += un * wt[j];
                    }
                    g0[g] = s0;
                    g1[g] = s1;
                    g2[g] = s2;
                }
            } else {
                for (g, gs) in g0.iter_mut().enumerate() {
                    *gs = u[g * ns..(g + 1) * ns].iter().sum();
                }
            }
            let t = self.ttd_phasors(m);
            let base = 3 * m * nd;
            for i in 0..nd {
                let r = i * nt..(i + 1) * nt;
                let dot =
                    |gs: &[c64]| t[r.clone()].iter().zip(&gs[r.clone()]).map(|(a, b)| a * b).sum::<c64>();
                out.data[base + i] = dot(g0);
                if derivs {
                    out.data[base + nd + i] = dot(g1);
                    out.data[base + 2 * nd + i] = dot(g2);
                }
            }
        }
    }
}
