//! Observations: combined snapshots and their sample covariances (MODEL.md §4–5).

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
        let covariances: Vec<Mat<c64>> =
            y.iter().map(|Y| Y * Y.adjoint() * faer::Scale(c64::new(1.0 / l as f64, 0.0))).collect();
        let packed = pack(&covariances);
        Self { covariances, snapshots: l, packed }
    }

    /// From covariances directly (e.g. expected ones), `L` for bookkeeping.
    pub fn from_covariances(covariances: Vec<Mat<c64>>, snapshots: usize) -> Self {
        let packed = pack(&covariances);
        Self { covariances, snapshots, packed }
    }

    /// `R_m`.
    pub fn covariance(&self, m: usize) -> &Mat<c64> {
        &self.covariances[m]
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

/// Synthesises one observation (fast path): pilots `c_k(l)` (MODEL §5), then per subcarrier and
/// snapshot the combined noise drawn directly in `N_d` dimensions, since `Q_m z_m ~
/// CN(0, σ_m² N_t N_s I)` exactly (MODEL §4–5). Draw order: pilots (user-major), then noise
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
    let h = combined_channels(sc, comb);
    let nv = sc.noise_variances();
    let nd = comb.partition().rf_chains();
    let l_count = pilots.snapshots();
    let C = pilots.symbols();
    let y: Vec<Mat<c64>> = (0..comb.subcarriers())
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
        .collect();
    Observation::from_snapshots(&y)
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

/// A Hermitian matrix as its diagonal and strict upper triangle, for `Re(aᴴRa)` in
/// `N + N(N−1)/2` complex products.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct PackedHermitian {
    n: usize,
    diag: Vec<f64>,
    upper: Vec<c64>,
}

impl PackedHermitian {
    pub(crate) fn new(r: &faer::Mat<c64>) -> Self {
        let n = r.nrows();
        let diag = (0..n).map(|i| r[(i, i)].re).collect();
        let mut upper = Vec::with_capacity(n * (n - 1) / 2);
        for i in 0..n {
            for j in i + 1..n {
                upper.push(0.5 * (r[(i, j)] + r[(j, i)].conj()));
            }
        }
        Self { n, diag, upper }
    }

    /// `Re(aᴴRa) = Σ_i R_ii|a_i|² + 2 Σ_{i<j} Re(conj(a_i) R_ij a_j)`.
    #[inline]
    pub(crate) fn form(&self, a: &[c64]) -> f64 {
        let mut acc = 0.0;
        let mut k = 0;
        for i in 0..self.n {
            acc += self.diag[i] * a[i].norm_sqr();
            let ai = a[i].conj();
            let mut s = c64::new(0.0, 0.0);
            for j in i + 1..self.n {
                s += self.upper[k] * a[j];
                k += 1;
            }
            acc += 2.0 * (ai * s).re;
        }
        acc
    }
}
