//! Observations: combined snapshots and their sample covariances (docs/model.md §4–5).

#![allow(non_snake_case)]

use faer::{Mat, c64};
use hybrid_array::{CombineScratch, CombinedSteering, Combiner, RangeColumn};
use nf_channel::signal::{complex_gaussian, element_snapshots};
use nf_channel::steering::{common_phase, path_gain};
use nf_channel::{Pilots, Scenario, UserGeometry};
use rand::Rng;

/// Sample covariances `R_m = (1/L) Σ_l y_m(l) y_m(l)ᴴ` (`N_d × N_d`), one per subcarrier.
#[derive(Debug, Clone, PartialEq)]
pub struct Observation {
    covariances: Vec<Mat<c64>>,
    snapshots: usize,
    /// Packed forms of the `R_m` for `N_d ≤` [`PACKED_MAX_CHAINS`] (else empty).
    packed: Vec<PackedHermitian>,
    /// The adjoints `Y_mᴴ` (`L × N_d`, column-major) of the snapshot blocks when kept
    /// ([`Observation::from_snapshots_keeping`]), else empty. Only the planar estimator reads them (docs/decisions.md, "Planar fully
    /// digital: the snapshot form").
    blocks: Vec<Mat<c64>>,
}

/// Largest `N_d` for which the quadratic forms `aᴴR_ma` use the packed upper triangle
/// (`N_d(N_d+1)/2` products instead of `N_d²`); beyond it a GEMV is faster.
pub const PACKED_MAX_CHAINS: usize = 16;

fn pack(covariances: &[Mat<c64>]) -> Vec<PackedHermitian> {
    if covariances.first().is_some_and(|r| r.nrows() <= PACKED_MAX_CHAINS) {
        covariances.iter().map(PackedHermitian::new).collect()
    } else {
        Vec::new()
    }
}

/// `R = (1/L) Y Yᴴ` of one `N_d × L` block. For `N_d ≤` [`PACKED_MAX_CHAINS`] the plain product
/// (its bits are those every golden output was made with); beyond, only the lower triangle is
/// multiplied and mirrored (half the work of the `N_d² L` product, and `R` exactly Hermitian),
/// equal to the plain product up to rounding (docs/decisions.md entry 63).
fn sample_covariance(y: &Mat<c64>) -> Mat<c64> {
    let (nd, l) = (y.nrows(), y.ncols());
    let scale = c64::new(1.0 / l as f64, 0.0);
    if nd <= PACKED_MAX_CHAINS {
        return y * y.adjoint() * faer::Scale(scale);
    }
    use faer::linalg::matmul::triangular::{BlockStructure, matmul};
    let mut r = Mat::<c64>::zeros(nd, nd);
    matmul(
        r.as_mut(),
        BlockStructure::TriangularLower,
        faer::Accum::Replace,
        y.as_ref(),
        BlockStructure::Rectangular,
        y.adjoint(),
        BlockStructure::Rectangular,
        scale,
        faer::get_global_parallelism(),
    );
    for j in 0..nd {
        for i in 0..j {
            r[(i, j)] = r[(j, i)].conj();
        }
        r[(j, j)] = c64::new(r[(j, j)].re, 0.0);
    }
    r
}

impl Observation {
    /// From combined snapshots `Y_m` (`N_d × L` each).
    ///
    /// # Panics
    /// If the blocks have different shapes or no snapshot.
    #[track_caller]
    pub fn from_snapshots(y: &[Mat<c64>]) -> Self {
        let l = y.first().map_or(0, |m| m.ncols());
        assert!(l > 0, "at least one snapshot");
        assert!(y.iter().all(|m| m.ncols() == l && m.nrows() == y[0].nrows()), "equal shapes");
        let covariances: Vec<Mat<c64>> = y.iter().map(sample_covariance).collect();
        let packed = pack(&covariances);
        Self { covariances, snapshots: l, packed, blocks: Vec::new() }
    }

    /// [`Observation::from_snapshots`], keeping the adjoints `Y_mᴴ` of the blocks as well: the
    /// covariances are the same bits, and `aᴴR_ma = ‖Y_mᴴa‖²/L` can be evaluated in `N_d L`
    /// products instead of `N_d²` (docs/model.md §5).
    ///
    /// # Panics
    /// As [`Observation::from_snapshots`].
    #[track_caller]
    pub fn from_snapshots_keeping(y: &[Mat<c64>]) -> Self {
        let mut obs = Self::from_snapshots(y);
        obs.blocks = y.iter().map(|b| b.adjoint().to_owned()).collect();
        obs
    }

    /// The adjoint snapshot blocks `Y_mᴴ` (`L × N_d`), if kept (empty otherwise).
    pub fn snapshot_adjoints(&self) -> &[Mat<c64>] {
        &self.blocks
    }

    /// From covariances directly (e.g. expected ones), `L` for bookkeeping.
    pub fn from_covariances(covariances: Vec<Mat<c64>>, snapshots: usize) -> Self {
        let packed = pack(&covariances);
        Self { covariances, snapshots, packed, blocks: Vec::new() }
    }

    /// `R_m`.
    pub fn covariance(&self, m: usize) -> &Mat<c64> {
        &self.covariances[m]
    }

    /// The packed forms of all `R_m` (for small `N_d`; empty otherwise).
    pub(crate) fn packed_all(&self) -> &[PackedHermitian] {
        &self.packed
    }

    /// The packed form of `R_m` (for small `N_d`).
    pub(crate) fn packed(&self, m: usize) -> Option<&PackedHermitian> {
        self.packed.get(m)
    }

    /// All `R_m`.
    pub fn covariances(&self) -> &[Mat<c64>] {
        &self.covariances
    }

    /// Number of subcarriers.
    pub fn subcarriers(&self) -> usize {
        self.covariances.len()
    }

    /// `N_d`.
    pub fn rf_chains(&self) -> usize {
        self.covariances.first().map_or(0, |m| m.nrows())
    }

    /// `L`.
    pub fn snapshots(&self) -> usize {
        self.snapshots
    }
}

/// Combined channel vectors `h_{m,k} = Q_m s_{m,k} = α ρ Q_m b` for every subcarrier and user
/// (`[m][k]`, each of length `N_d`), through the fused kernel.
pub fn combined_channels(sc: &Scenario, comb: &Combiner) -> Vec<Vec<Vec<c64>>> {
    let mut steer = CombinedSteering::default();
    let mut scratch = CombineScratch::default();
    let freqs = comb.frequencies_hz();
    let mut h = vec![Vec::with_capacity(sc.users().len()); freqs.len()];
    for &u in sc.users() {
        comb.combine_user(&UserGeometry::new(sc.ula(), u), RangeColumn::None, &mut steer, &mut scratch);
        for (m, &f) in freqs.iter().enumerate() {
            let s = common_phase(f, u.range_m) * path_gain(f, u.range_m);
            h[m].push(steer.phasor(m).iter().map(|z| z * s).collect());
        }
    }
    h
}

/// Synthesises one observation (fast path): pilots `c_k(l)` (docs/model.md §5), then per subcarrier and
/// snapshot the combined noise drawn directly in `N_d` dimensions, since `Q_m z_m ~
/// CN(0, σ_m² N_t N_s I)` exactly (docs/model.md §4–5). Draw order: pilots (user-major), then noise
/// (subcarrier, snapshot, chain). Cost O(N M K + M L N_d K).
pub fn synthesize<R: Rng + ?Sized>(sc: &Scenario, comb: &Combiner, rng: &mut R) -> Observation {
    let pilots = Pilots::random(sc.users().len(), sc.snapshots(), rng);
    synthesize_with_pilots(sc, comb, &pilots, rng)
}

/// [`synthesize`] with given pilots.
pub fn synthesize_with_pilots<R: Rng + ?Sized>(
    sc: &Scenario,
    comb: &Combiner,
    pilots: &Pilots,
    rng: &mut R,
) -> Observation {
    Observation::from_snapshots(&combined_snapshots(sc, comb, pilots, rng))
}

/// The combined snapshots `Y_m` (`N_d × L`) behind [`synthesize_with_pilots`]: the one noise draw
/// that [`synthesize`] and `crate::pilot::synthesize_trial` share (docs/model.md §5).
pub(crate) fn combined_snapshots<R: Rng + ?Sized>(
    sc: &Scenario,
    comb: &Combiner,
    pilots: &Pilots,
    rng: &mut R,
) -> Vec<Mat<c64>> {
    let h = combined_channels(sc, comb);
    let nv = sc.noise_variances();
    let nd = comb.partition().rf_chains();
    let l_count = pilots.snapshots();
    let C = pilots.symbols();
    (0..comb.subcarriers())
        .map(|m| {
            let var = nv[m] * comb.gain();
            let H = Mat::from_fn(nd, h[m].len(), |i, k| h[m][k][i]);
            let mut Y = &H * C;
            for l in 0..l_count {
                for i in 0..nd {
                    Y[(i, l)] += complex_gaussian(rng, var);
                }
            }
            Y
        })
        .collect()
}

/// The exact, slow path: element-domain snapshots with `N`-dimensional noise
/// (`nf_channel::signal::element_snapshots`), combined by `Q_m`. For tests of the fast path.
pub fn synthesize_exact<R: Rng + ?Sized>(sc: &Scenario, comb: &Combiner, rng: &mut R) -> Observation {
    let pilots = Pilots::random(sc.users().len(), sc.snapshots(), rng);
    let x =
        element_snapshots(sc.ula(), &sc.frequencies_hz(), sc.users(), &pilots, &sc.noise_variances(), rng);
    let y: Vec<Mat<c64>> = x.iter().enumerate().map(|(m, X)| comb.apply_block(m, X.as_ref())).collect();
    Observation::from_snapshots(&y)
}

/// A small Hermitian matrix (`n ≤` [`PACKED_MAX_CHAINS`]) as column-major real and imaginary
/// planes, for `Re(aᴴRa)` by `n` vectorised column updates of `y = R a` and one dot product.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct PackedHermitian {
    n: usize,
    /// `re[j n + i] = Re R_ij`, `im[j n + i] = Im R_ij` of the Hermitian part `(R + Rᴴ)/2`.
    re: Vec<f64>,
    im: Vec<f64>,
}

impl PackedHermitian {
    pub(crate) fn new(r: &faer::Mat<c64>) -> Self {
        let n = r.nrows();
        let h: Vec<c64> = (0..n * n).map(|t| 0.5 * (r[(t % n, t / n)] + r[(t / n, t % n)].conj())).collect();
        Self { n, re: h.iter().map(|z| z.re).collect(), im: h.iter().map(|z| z.im).collect() }
    }

    /// `(Re(aᴴRa), aᴴa)` with `y = R a = Σ_j R[:, j] a_j`, with `simd` when `n` is one, two or four SIMD vectors (`y` then lives
    /// in registers), else a plain loop. Every `y_i` is accumulated over `j` in the same order
    /// either way and the final sums are a fixed pairwise tree, so the result does not depend
    /// on the instruction set.
    ///
    /// # Panics
    /// If `a.len() ≠ n`.
    #[inline(always)]
    pub(crate) fn form_and_norm<S: pulp::Simd>(&self, simd: S, a: &[c64]) -> (f64, f64) {
        assert_eq!(a.len(), self.n, "vector length must match the matrix");
        let l = S::F64_LANES;
        match self.n.is_multiple_of(l).then_some(self.n / l) {
            Some(1) => self.form_simd::<S, 1>(simd, a),
            Some(2) => self.form_simd::<S, 2>(simd, a),
            Some(4) => self.form_simd::<S, 4>(simd, a),
            _ => self.form_simd::<pulp::Scalar, 0>(pulp::Scalar::new(), a),
        }
    }

    /// [`Self::form_and_norm`] with `NV` vectors per column (`NV = 0`: `n` scalars).
    #[inline(always)]
    fn form_simd<S: pulp::Simd, const NV: usize>(&self, simd: S, a: &[c64]) -> (f64, f64) {
        const MAX: usize = PACKED_MAX_CHAINS;
        let n = self.n;
        let (mut yr, mut yi) = ([0.0; MAX], [0.0; MAX]);
        if NV > 0 {
            let zero = simd.splat_f64s(0.0);
            let (mut vr, mut vi) = ([zero; NV], [zero; NV]);
            for ((cr, ci), x) in self.re.chunks_exact(n).zip(self.im.chunks_exact(n)).zip(a) {
                let (xr, xi) = (simd.splat_f64s(x.re), simd.splat_f64s(x.im));
                let (cr, ci) = (S::as_simd_f64s(cr).0, S::as_simd_f64s(ci).0);
                for k in 0..NV {
                    let (r, i) = (cr[k], ci[k]);
                    vr[k] = simd.add_f64s(vr[k], simd.sub_f64s(simd.mul_f64s(r, xr), simd.mul_f64s(i, xi)));
                    vi[k] = simd.add_f64s(vi[k], simd.add_f64s(simd.mul_f64s(r, xi), simd.mul_f64s(i, xr)));
                }
            }
            S::as_mut_simd_f64s(&mut yr[..n]).0.copy_from_slice(&vr);
            S::as_mut_simd_f64s(&mut yi[..n]).0.copy_from_slice(&vi);
        } else {
            for ((cr, ci), x) in self.re.chunks_exact(n).zip(self.im.chunks_exact(n)).zip(a) {
                for (((yr, yi), &r), &i) in yr.iter_mut().zip(yi.iter_mut()).zip(cr).zip(ci) {
                    *yr += r * x.re - i * x.im;
                    *yi += r * x.im + i * x.re;
                }
            }
        }
        let (mut q, mut m) = ([0.0; MAX], [0.0; MAX]);
        for (i, x) in a.iter().enumerate() {
            q[i] = x.re * yr[i] + x.im * yi[i];
            m[i] = x.re * x.re + x.im * x.im;
        }
        (tree_sum(q), tree_sum(m))
    }
}

/// `Σ x` by pairwise halving (a fixed order; the zero padding adds nothing).
#[inline(always)]
fn tree_sum(mut x: [f64; PACKED_MAX_CHAINS]) -> f64 {
    let mut w = PACKED_MAX_CHAINS / 2;
    while w > 0 {
        for i in 0..w {
            x[i] += x[i + w];
        }
        w /= 2;
    }
    x[0]
}

/// `Σ_m Re(a_mᴴ R_m a_m) / a_mᴴ a_m` over the subcarriers of `forms` (terms with `a_m = 0`
/// omitted), `a_m = vectors(m)`: the per-user likelihood of docs/model.md §6. One dispatch for all
/// subcarriers, compiled for the instruction set of `nf_channel::simd::arch()` (the widest found
/// at run time unless `NFLOC_SIMD` forces one; every choice gives the same bits, tested in
/// `tests/isa.rs`).
pub(crate) fn rayleigh_sum<'a>(forms: &[PackedHermitian], vectors: impl Fn(usize) -> &'a [c64]) -> f64 {
    struct Op<'f, F> {
        forms: &'f [PackedHermitian],
        vectors: F,
    }
    impl<'a, F: Fn(usize) -> &'a [c64]> pulp::WithSimd for Op<'_, F> {
        type Output = f64;
        #[inline(always)]
        fn with_simd<S: pulp::Simd>(self, simd: S) -> f64 {
            let mut total = 0.0;
            for (m, r) in self.forms.iter().enumerate() {
                let (q, n) = r.form_and_norm(simd, (self.vectors)(m));
                if n > 0.0 {
                    total += q / n;
                }
            }
            total
        }
    }
    nf_channel::simd::arch().dispatch(Op { forms, vectors })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The Hermitian product for large `N_d` against the plain one: equal to 1e-13 of `‖R‖_F`
    /// (each entry is a sum of `L = 40` products of O(1) terms, rounding ~1e-15 relative), exactly
    /// Hermitian, and the plain product itself for `N_d ≤ 16`.
    #[test]
    fn sample_covariance_is_the_plain_product() {
        for nd in [8usize, 16, 17, 64] {
            let v = |i: usize| c64::new((0.37 * i as f64).sin(), (1.13 * i as f64 + 0.5).cos());
            let y = Mat::<c64>::from_fn(nd, 40, |i, j| v(i * 41 + j));
            let plain = &y * y.adjoint() * faer::Scale(c64::new(1.0 / 40.0, 0.0));
            let r = sample_covariance(&y);
            if nd <= PACKED_MAX_CHAINS {
                assert_eq!(r, plain, "N_d = {nd}");
                continue;
            }
            assert!((&r - &plain).norm_l2() <= 1e-13 * plain.norm_l2(), "N_d = {nd}");
            for i in 0..nd {
                for j in 0..nd {
                    assert_eq!(r[(i, j)], r[(j, i)].conj(), "N_d = {nd}: not Hermitian at ({i}, {j})");
                }
            }
        }
    }
}
