//! Algorithm 1 on a planar array with 3-D users (docs/model.md §6, §10): the same alternating
//! projection over users as [`crate::Localizer`], with three parameters `(d, θ, φ)` per user.
//!
//! - **Synthesis** ([`synthesize_planar`]): the draws of [`crate::synthesize`] (pilots, then the
//!   noise in `N_d` dimensions) with the 3-D channel of docs/model.md §10.
//! - **Likelihood** ([`PlanarLikelihood`]): the per-user form `Σ_m s̄ᴴR_ms̄/s̄ᴴs̄` of docs/model.md
//!   §6 with `b_n = exp(−jk_m(d_{k,n} − d_k))` on the exact 3-D distance and its analytic gradient
//!   in `(d, θ, φ)`: `∂b/∂d = −jk(∂d_{k,n}/∂d − 1)b`, `∂b/∂θ = −jk(∂d_{k,n}/∂θ)b`,
//!   `∂b/∂φ = −jk(∂d_{k,n}/∂φ)b`.
//! - **Coarse stage** ([`PlanarCoarseSearch`]): range rings × a 2-D direction grid over
//!   `(u_y, u_z) = (cos φ sin θ, sin φ)`. On ring `c` the Fresnel phase of element `(y, z)` is
//!   `k(y u_y + z u_z) − k(y² + z²)c` with `c = (1 − u_y²)/(2d)` on rings `c_q = (q + ½)Δc`
//!   (exact for the row term; the
//!   column term and the cross term `yz u_y u_z/d` are dropped, at most `k z_max²/(2d_min)` and
//!   `k y_max z_max/(2d_min)` rad, docs/decisions.md). Each chain is split into row segments;
//!   one zero-padded FFT over the column index per segment gives it on `u_y = pλ_m/(P Δ_y)`, and the
//!   row phase `exp(jk z_q u_z)` is applied exactly on the common `u_z` grid. The exact
//!   statistic (`N_d ≤ 16`) is a form in the segments whose row phases enter through the row
//!   difference only: per `u_y` sample the segment pairs are summed once into `N_z` harmonics,
//!   and each `u_z` sample costs `N_z` terms, not an `N_d × N_d` form. The statistic is
//!   interpolated linearly in `u_y` onto a common grid and summed over the coarse subcarriers.
//!   No dense `N × N` matrix is ever formed.
//! - **Refinement** ([`refine_planar`]): damped Newton in `(1/d, θ, φ)` on the exact model with
//!   the analytic gradient and the exact analytic Hessian ([`PlanarLikelihood::value_grad_hess`]).
//! - **Algorithm 1** ([`PlanarLocalizer`]).
//!
//! With `rows = 1` use the linear [`crate::Localizer`]: the Monte Carlo of
//! [`crate::planar_montecarlo`] routes such scenarios there, so their numbers are the linear
//! code's to the bit.

use std::f64::consts::FRAC_PI_2;
use std::sync::Arc;
use std::time::Instant;

use faer::{Mat, c64};
use hybrid_array::{
    CombineScratch, Combiner, PlanarCombinedSteering, RangeColumn, WeightedScratch, WeightedSteering,
    orthonormalize,
};
use nf_channel::signal::complex_gaussian;
use nf_channel::steering::{common_phase, path_gain, wavenumber};
use nf_channel::{Band, Pilots, PlanarGeometry, PlanarScenario, SPEED_OF_LIGHT_M_PER_S, Spherical, Ura};
use rand::Rng;
use rayon::prelude::*;
use rustfft::{Fft, FftPlanner};

use crate::ap::SCREEN_NEWTON;
use crate::likelihood::Projector;
use crate::observe::PACKED_MAX_CHAINS;
use crate::search::{EXACT_FORM_MAX_CHAINS, Subspace};
use crate::{ApParams, MleError, Observation, SearchParams};

// ---------------------------------------------------------------------------------------------
// Region

/// The smallest far range of [`PlanarRegion::default_for`], metres: 40 times its near range
/// (0.5 m), 2.5 times the range of Table I's users (8 m), a room at sub-THz.
pub const PLANAR_MIN_RANGE_MAX_M: f64 = 20.0;

/// Where the planar Algorithm 1 looks for users: a box in `(d, θ, φ)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanarRegion {
    /// Smallest range, m (> 0).
    pub range_min_m: f64,
    /// Largest range, m.
    pub range_max_m: f64,
    /// Smallest azimuth, rad (> −π/2).
    pub azimuth_min_rad: f64,
    /// Largest azimuth, rad (< π/2).
    pub azimuth_max_rad: f64,
    /// Smallest elevation, rad (> −π/2).
    pub elevation_min_rad: f64,
    /// Largest elevation, rad (< π/2).
    pub elevation_max_rad: f64,
}

impl PlanarRegion {
    /// The default: ranges `[0.5 m, max(d_F, PLANAR_MIN_RANGE_MAX_M)]` on a planar array
    /// (`d_F = 2D²/λ_c` with the diagonal aperture, docs/model.md §10), azimuth and elevation
    /// within 1 mrad of ±π/2.
    ///
    /// Not the linear default's `max(d_F, 2 m)`: a planar array of a linear array's element
    /// count has a far smaller `d_F` (2.0 m for 64 × 4 at Table I, against 32.5 m for 256 × 1)
    /// while its range information does not end there (the Conditional PEB of Table I's user 0
    /// at 8 m is 0.28 m at 20 dB on 64 × 4); a region ending at `d_F` put every such user
    /// outside it and every range estimate on its edge (docs/decisions.md, "Planar default
    /// region").
    ///
    /// With `rows = 1` it is the linear default's box, to the bit.
    pub fn default_for(ura: &Ura, band: &Band) -> Self {
        let edge = FRAC_PI_2 - 1e-3;
        let far =
            if ura.is_planar() { PLANAR_MIN_RANGE_MAX_M } else { crate::region::MIN_DEFAULT_RANGE_MAX_M };
        Self {
            range_min_m: 0.5,
            range_max_m: ura.fraunhofer_distance_m(band.carrier_hz()).max(far),
            azimuth_min_rad: -edge,
            azimuth_max_rad: edge,
            elevation_min_rad: -edge,
            elevation_max_rad: edge,
        }
    }

    /// Checks that the bounds are finite, ordered and inside `d > 0`, `|θ|, |φ| < π/2`.
    pub fn validate(&self) -> Result<(), MleError> {
        let bad = |s: &str| Err(MleError::EmptyRegion(s.to_string()));
        let all = [
            self.range_min_m,
            self.range_max_m,
            self.azimuth_min_rad,
            self.azimuth_max_rad,
            self.elevation_min_rad,
            self.elevation_max_rad,
        ];
        if all.iter().any(|v| !v.is_finite()) {
            return bad("bounds must be finite");
        }
        if !(self.range_min_m > 0.0 && self.range_min_m < self.range_max_m) {
            return bad("need 0 < range_min_m < range_max_m");
        }
        let angles = |lo: f64, hi: f64| lo > -FRAC_PI_2 && lo < hi && hi < FRAC_PI_2;
        if !angles(self.azimuth_min_rad, self.azimuth_max_rad) {
            return bad("need -pi/2 < azimuth_min_rad < azimuth_max_rad < pi/2");
        }
        if !angles(self.elevation_min_rad, self.elevation_max_rad) {
            return bad("need -pi/2 < elevation_min_rad < elevation_max_rad < pi/2");
        }
        Ok(())
    }

    /// Does the region contain `p`?
    pub fn contains(&self, p: Spherical) -> bool {
        (self.range_min_m..=self.range_max_m).contains(&p.range_m)
            && (self.azimuth_min_rad..=self.azimuth_max_rad).contains(&p.azimuth_rad)
            && (self.elevation_min_rad..=self.elevation_max_rad).contains(&p.elevation_rad)
    }

    /// The nearest point of the region (clamping each coordinate).
    pub fn clamp(&self, p: Spherical) -> Spherical {
        Spherical::new(
            p.range_m.clamp(self.range_min_m, self.range_max_m),
            p.azimuth_rad.clamp(self.azimuth_min_rad, self.azimuth_max_rad),
            p.elevation_rad.clamp(self.elevation_min_rad, self.elevation_max_rad),
        )
    }
}

// ---------------------------------------------------------------------------------------------
// Synthesis

/// Combined channel vectors `h_{m,k} = α ρ Q_m b_{m,k}` of the 3-D users (docs/model.md §3, §10),
/// `[m][k]`, each of length `N_d`.
pub fn planar_combined_channels(sc: &PlanarScenario, comb: &Combiner) -> Vec<Vec<Vec<c64>>> {
    let mut geom = PlanarGeometry::default();
    let mut steer = PlanarCombinedSteering::default();
    let mut scratch = CombineScratch::default();
    let freqs = comb.frequencies_hz();
    let mut h = vec![Vec::with_capacity(sc.users().len()); freqs.len()];
    for &u in sc.users() {
        geom.update_distances(sc.ura(), u);
        comb.combine_planar_user(&geom, RangeColumn::None, false, &mut steer, &mut scratch);
        for (m, &f) in freqs.iter().enumerate() {
            let s = common_phase(f, u.range_m) * path_gain(f, u.range_m);
            h[m].push(steer.phasor(m).iter().map(|z| z * s).collect());
        }
    }
    h
}

/// One planar observation (docs/model.md §4–5, §10), drawn as [`crate::synthesize`] draws a
/// linear one: pilots `c_k(l)` (user-major), then the combined noise `CN(0, σ_m² N_t N_s I)` in
/// `N_d` dimensions (subcarrier, snapshot, chain). With `N_d >` [`PACKED_MAX_CHAINS`] the
/// snapshot blocks are kept ([`Observation::from_snapshots_keeping`]) and the planar likelihood
/// evaluates `aᴴR_ma = ‖Y_mᴴa‖²/L` from them (docs/decisions.md, "Planar fully digital: the
/// snapshot form"); the covariances are the same bits either way.
pub fn synthesize_planar<R: Rng + ?Sized>(sc: &PlanarScenario, comb: &Combiner, rng: &mut R) -> Observation {
    let y = synthesize_planar_snapshots(sc, comb, rng);
    if comb.partition().rf_chains() > PACKED_MAX_CHAINS {
        Observation::from_snapshots_keeping(&y)
    } else {
        Observation::from_snapshots(&y)
    }
}

/// The snapshot blocks `Y_m` (`N_d × L`) of [`synthesize_planar`], same draws.
pub fn synthesize_planar_snapshots<R: Rng + ?Sized>(
    sc: &PlanarScenario,
    comb: &Combiner,
    rng: &mut R,
) -> Vec<Mat<c64>> {
    let pilots = Pilots::random(sc.users().len(), sc.snapshots(), rng);
    let h = planar_combined_channels(sc, comb);
    let nv = sc.noise_variances();
    let nd = comb.partition().rf_chains();
    let c = pilots.symbols();
    (0..comb.subcarriers())
        .map(|m| {
            let var = nv[m] * comb.gain();
            let hm = Mat::from_fn(nd, h[m].len(), |i, k| h[m][k][i]);
            let mut y = &hm * c;
            for l in 0..pilots.snapshots() {
                for i in 0..nd {
                    y[(i, l)] += complex_gaussian(rng, var);
                }
            }
            y
        })
        .collect()
}

// ---------------------------------------------------------------------------------------------
// Likelihood

#[inline]
fn dot(x: &[c64], y: &[c64]) -> c64 {
    x.iter().zip(y).map(|(a, b)| a.conj() * b).sum()
}

/// `y ← R x` (faer's GEMV, sequential: trials are the parallel unit).
fn matvec(r: &Mat<c64>, x: &[c64], y: &mut [c64]) {
    faer::linalg::matmul::matmul(
        faer::ColMut::from_slice_mut(y).as_mat_mut(),
        faer::Accum::Replace,
        r.as_ref(),
        faer::ColRef::from_slice(x).as_mat(),
        c64::new(1.0, 0.0),
        faer::Par::Seq,
    );
}

/// The projector `P⊥_{m,−k}` orthogonal to the combined steering vectors of the 3-D `users`,
/// per subcarrier (docs/model.md §6). Errors if they are linearly dependent on a subcarrier.
pub fn planar_projector(ura: &Ura, comb: &Combiner, users: &[Spherical]) -> Result<Projector, MleError> {
    let nd = comb.partition().rf_chains();
    let mm = comb.subcarriers();
    let r = users.len();
    if r >= nd {
        return Err(MleError::TooManyUsers { users: r + 1, rf_chains: nd });
    }
    let mut basis = vec![c64::new(0.0, 0.0); mm * r * nd];
    let mut geom = PlanarGeometry::default();
    let mut steer = PlanarCombinedSteering::default();
    let mut scratch = CombineScratch::default();
    for (j, &u) in users.iter().enumerate() {
        geom.update_distances(ura, u);
        comb.combine_planar_user(&geom, RangeColumn::None, false, &mut steer, &mut scratch);
        for m in 0..mm {
            let lo = (m * r + j) * nd;
            basis[lo..lo + nd].copy_from_slice(steer.phasor(m));
        }
    }
    for m in 0..mm {
        orthonormalize(&mut basis[m * r * nd..(m + 1) * r * nd], nd, None)
            .map_err(|_| MleError::DependentSteering { subcarrier: m })?;
    }
    Ok(Projector::from_basis(nd, r, basis))
}

/// Reusable evaluator of the planar per-user likelihood `Σ_m s̄ᴴR_ms̄/s̄ᴴs̄`,
/// `s̄ = P⊥_{m,−k} Q_m b_{m,k}` (docs/model.md §6, §10), and its gradient in `(d, θ, φ)`.
#[derive(Debug, Clone, Default)]
pub struct PlanarLikelihood {
    geom: PlanarGeometry,
    steer: PlanarCombinedSteering,
    scratch: CombineScratch,
    a: Vec<c64>,
    ad: Vec<c64>,
    at: Vec<c64>,
    ap: Vec<c64>,
    ra: Vec<c64>,
    /// The [`HESSIAN_PLANES`] element weight planes of `value_grad_hess`, `δ_n = d_{k,n} − d`,
    /// `x = (d, θ, φ)`: `∂_iδ_n` (3), `∂_iδ_n ∂_jδ_n` (6) and `∂_i∂_jδ_n` (6), the pairs in the
    /// order of [`PAIRS`]; each plane `N` long, element order.
    planes: Vec<f64>,
    /// `Q_m b_m` and `Q_m (b_m ∘ w)` for each of those planes.
    weighted: WeightedSteering,
    wscratch: WeightedScratch,
    /// The six second-derivative columns `P⊥Q_m ∂²b/∂x_i∂x_j` and `R_m` times the three first.
    a2: Vec<Vec<c64>>,
    r1: Vec<Vec<c64>>,
    /// The snapshot form's ten columns and `Y_mᴴ` times them.
    xs: Vec<c64>,
    ws: Vec<c64>,
}

/// Points per product in [`PlanarLikelihood::values`] (at URA-C fully digital a block of
/// steering vectors is `12 × 32 × 1024` complex numbers, 6 MB).
pub const VALUES_BLOCK: usize = 32;

/// The upper-triangle index pairs of a symmetric `3 × 3` matrix, in the order of
/// [`PlanarLikelihood`]'s second-derivative columns.
const PAIRS: [(usize, usize); 6] = [(0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)];

/// The weight planes of [`PlanarLikelihood::value_grad_hess`]: three first derivatives of the
/// excess, their six products and its six second derivatives.
const HESSIAN_PLANES: usize = 15;

impl PlanarLikelihood {
    /// An evaluator with empty buffers.
    pub fn new() -> Self {
        Self::default()
    }

    /// `Σ_m s̄ᴴ R_m s̄ / s̄ᴴ s̄` at `user` with the other users projected out by `proj`.
    pub fn value(
        &mut self,
        ura: &Ura,
        comb: &Combiner,
        obs: &Observation,
        user: Spherical,
        proj: &Projector,
    ) -> f64 {
        self.geom.update_distances(ura, user);
        comb.combine_planar_user(&self.geom, RangeColumn::None, false, &mut self.steer, &mut self.scratch);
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
        let blocks = obs.snapshot_adjoints();
        for m in 0..mm {
            let a = a(m);
            let n: f64 = a.iter().map(|z| z.norm_sqr()).sum();
            if n > 0.0 {
                if let Some(yh) = blocks.get(m) {
                    // The snapshot form aᴴR_ma = ‖Y_mᴴa‖²/L (docs/decisions.md, "Planar fully
                    // digital: the snapshot form").
                    self.ra.resize(yh.nrows(), c64::new(0.0, 0.0));
                    matvec(yh, a, &mut self.ra);
                    let q: f64 = self.ra.iter().map(|z| z.norm_sqr()).sum();
                    total += q / yh.nrows() as f64 / n;
                } else {
                    self.ra.resize(nd, c64::new(0.0, 0.0));
                    matvec(obs.covariance(m), a, &mut self.ra);
                    total += dot(a, &self.ra).re / n;
                }
            }
        }
        total
    }

    /// [`PlanarLikelihood::value`] at each of `users`. With kept snapshot blocks the forms of up
    /// to [`VALUES_BLOCK`] points per subcarrier come from one product `Y_mᴴ[a_1, …]` (a GEMM
    /// instead of a GEMV per point: `Y_m` is read once per block, not once per point); the
    /// values are the same sums as [`PlanarLikelihood::value`]'s, up to the rounding of the
    /// product. Otherwise one [`PlanarLikelihood::value`] per point.
    pub fn values(
        &mut self,
        ura: &Ura,
        comb: &Combiner,
        obs: &Observation,
        users: &[Spherical],
        proj: &Projector,
    ) -> Vec<f64> {
        let blocks = obs.snapshot_adjoints();
        if blocks.is_empty() || !obs.packed_all().is_empty() {
            return users.iter().map(|&u| self.value(ura, comb, obs, u, proj)).collect();
        }
        let (mm, nd) = (comb.subcarriers(), comb.partition().rf_chains());
        let l = obs.snapshots();
        let mut out = Vec::with_capacity(users.len());
        for chunk in users.chunks(VALUES_BLOCK) {
            let c = chunk.len();
            // [m][point][chain], and the norms |a|² [m][point].
            self.xs.clear();
            self.xs.resize(mm * c * nd, c64::new(0.0, 0.0));
            let mut norms = vec![0.0; mm * c];
            for (j, &u) in chunk.iter().enumerate() {
                self.geom.update_distances(ura, u);
                comb.combine_planar_user(
                    &self.geom,
                    RangeColumn::None,
                    false,
                    &mut self.steer,
                    &mut self.scratch,
                );
                for m in 0..mm {
                    let lo = (m * c + j) * nd;
                    let a = &mut self.xs[lo..lo + nd];
                    a.copy_from_slice(self.steer.phasor(m));
                    proj.apply(m, a);
                    norms[m * c + j] = a.iter().map(|z| z.norm_sqr()).sum();
                }
            }
            let mut total = vec![0.0; c];
            self.ws.resize(l * c, c64::new(0.0, 0.0));
            for (m, yh) in blocks.iter().enumerate() {
                faer::linalg::matmul::matmul(
                    faer::MatMut::from_column_major_slice_mut(&mut self.ws[..l * c], l, c),
                    faer::Accum::Replace,
                    yh.as_ref(),
                    faer::MatRef::from_column_major_slice(&self.xs[m * c * nd..(m + 1) * c * nd], nd, c),
                    c64::new(1.0, 0.0),
                    faer::Par::Seq,
                );
                for j in 0..c {
                    let n = norms[m * c + j];
                    if n > 0.0 {
                        let q: f64 = self.ws[j * l..(j + 1) * l].iter().map(|z| z.norm_sqr()).sum();
                        total[j] += q / l as f64 / n;
                    }
                }
            }
            out.extend(total);
        }
        out
    }

    /// The value and its gradient `[∂/∂d, ∂/∂θ, ∂/∂φ]` (per metre, per radian):
    /// `∂f_m = (2Re(∂s̄ᴴ R s̄) − f_m · 2Re(∂s̄ᴴ s̄)) / s̄ᴴ s̄` (docs/model.md §6, §10).
    pub fn value_grad(
        &mut self,
        ura: &Ura,
        comb: &Combiner,
        obs: &Observation,
        user: Spherical,
        proj: &Projector,
    ) -> (f64, [f64; 3]) {
        self.geom.update(ura, user);
        comb.combine_planar_user(
            &self.geom,
            RangeColumn::Curvature,
            true,
            &mut self.steer,
            &mut self.scratch,
        );
        let (mut total, mut g) = (0.0, [0.0; 3]);
        for (m, &f) in comb.frequencies_hz().iter().enumerate() {
            let k = c64::new(0.0, -wavenumber(f));
            let fill = |v: &mut Vec<c64>, src: &[c64], scale: c64| {
                v.clear();
                v.extend(src.iter().map(|z| z * scale));
                proj.apply(m, v);
            };
            fill(&mut self.a, self.steer.phasor(m), c64::new(1.0, 0.0));
            fill(&mut self.ad, self.steer.range_weighted(m), k);
            fill(&mut self.at, self.steer.azimuth_weighted(m), k);
            fill(&mut self.ap, self.steer.elevation_weighted(m).expect("asked for"), k);
            let n: f64 = self.a.iter().map(|z| z.norm_sqr()).sum();
            if !(n > 0.0) {
                continue;
            }
            self.ra.resize(self.a.len(), c64::new(0.0, 0.0));
            matvec(obs.covariance(m), &self.a, &mut self.ra);
            let fm = dot(&self.a, &self.ra).re / n;
            total += fm;
            let (ra, a) = (&self.ra, &self.a);
            let d1 = |x: &[c64]| 2.0 * (dot(x, ra).re - fm * dot(x, a).re) / n;
            g[0] += d1(&self.ad);
            g[1] += d1(&self.at);
            g[2] += d1(&self.ap);
        }
        (total, g)
    }
}

impl PlanarLikelihood {
    /// The value, its gradient and its exact Hessian in `x = (d, θ, φ)` (per metre, per radian):
    /// with `a = P⊥Q_m b`, `a_i = P⊥Q_m ∂_i b`, `a_ij = P⊥Q_m ∂_i∂_j b`, `q = aᴴR_ma`, `n = aᴴa`,
    /// `f_m = q/n`,
    /// `∂_i∂_j f_m = (∂_i∂_j q − ∂_j f_m ∂_i n − f_m ∂_i∂_j n − ∂_i f_m ∂_j n)/n`,
    /// `∂_i∂_j q = 2Re(a_ijᴴR_ma + a_iᴴR_ma_j)`, `∂_i∂_j n = 2Re(a_ijᴴa + a_iᴴa_j)`
    /// (docs/model.md §6, §10). The steering `b_n = exp(−jk_mδ_n)`, `δ_n = d_{k,n} − d`, has
    /// `∂_i∂_j b_n = (−jk_m ∂_i∂_jδ_n − k_m² ∂_iδ_n ∂_jδ_n) b_n`, and the second derivatives of
    /// the distance follow from `d_{k,n}² = d² + ρ_n² − 2d u_n`,
    /// `u_n = y_n cos φ sin θ + z_n sin φ`: `∂_i∂_j d_{k,n} = (h_ij − ∂_i d_{k,n} ∂_j d_{k,n})/d_{k,n}`
    /// with `h = ½∂²(d_{k,n}²)`: `h_dd = 1`, `h_dθ = −∂_θu`, `h_dφ = −∂_φu`, `h_θθ = −d ∂²_θu`,
    /// `h_θφ = −d ∂_θ∂_φu`, `h_φφ = d u` (and `∂²_dδ = −c(2 + c)/d_{k,n}` with the curvature
    /// term `c = ∂d_{k,n}/∂d − 1`, free of cancellation). Value and gradient are those of
    /// [`PlanarLikelihood::value_grad`].
    pub fn value_grad_hess(
        &mut self,
        ura: &Ura,
        comb: &Combiner,
        obs: &Observation,
        user: Spherical,
        proj: &Projector,
    ) -> (f64, [f64; 3], [[f64; 3]; 3]) {
        self.geom.update(ura, user);
        let n_el = ura.elements();
        let (d, (st, ct), (sp, cp)) =
            (user.range_m, user.azimuth_rad.sin_cos(), user.elevation_rad.sin_cos());
        self.planes.resize(HESSIAN_PLANES * n_el, 0.0);
        {
            let (dist, curv) = (self.geom.dist_m(), self.geom.ddist_drange_curvature());
            let (dth, dph) = (self.geom.ddist_dazimuth_m(), self.geom.ddist_delevation_m());
            // Blocks of elements into a small buffer, then each plane's run at once: the planes
            // lie N·8 bytes apart, and fifteen stores per element at that stride would contend
            // for one set of the L1 cache.
            const BLOCK: usize = 64;
            let mut buf = [[0.0; BLOCK]; HESSIAN_PLANES];
            for lo in (0..n_el).step_by(BLOCK) {
                let hi = (lo + BLOCK).min(n_el);
                for n in lo..hi {
                    let (y, z) = ura.position_m(n);
                    let (inv, c) = (1.0 / dist[n], curv[n]);
                    let (g_d, g_t, g_p) = (1.0 + c, dth[n], dph[n]);
                    let u = y * cp * st + z * sp;
                    let (u_t, u_p) = (y * cp * ct, -y * sp * st + z * cp);
                    let (u_tt, u_tp) = (-y * cp * st, -y * sp * ct);
                    let w = [
                        c,
                        g_t,
                        g_p,
                        c * c,
                        c * g_t,
                        c * g_p,
                        g_t * g_t,
                        g_t * g_p,
                        g_p * g_p,
                        -c * (2.0 + c) * inv,
                        (-u_t - g_d * g_t) * inv,
                        (-u_p - g_d * g_p) * inv,
                        (-d * u_tt - g_t * g_t) * inv,
                        (-d * u_tp - g_t * g_p) * inv,
                        (d * u - g_p * g_p) * inv,
                    ];
                    for (row, w) in buf.iter_mut().zip(w) {
                        row[n - lo] = w;
                    }
                }
                for (plane, row) in self.planes.chunks_exact_mut(n_el).zip(&buf) {
                    plane[lo..hi].copy_from_slice(&row[..hi - lo]);
                }
            }
        }
        // Q_m b_m and Q_m(b_m ∘ w) for the fifteen planes in one kernel (hybrid_array's
        // weighted chain sums, the phasor recurrence of the combined steering).
        {
            let planes: [&[f64]; HESSIAN_PLANES] =
                std::array::from_fn(|k| &self.planes[k * n_el..(k + 1) * n_el]);
            comb.combine_weighted(self.geom.excess_m(), &planes, &mut self.weighted, &mut self.wscratch);
        }
        let nd = comb.partition().rf_chains();
        self.a2.resize(6, Vec::new());
        self.r1.resize(3, Vec::new());
        let freqs = comb.frequencies_hz();
        let (mut total, mut g, mut h) = (0.0, [0.0; 3], [[0.0; 3]; 3]);
        for (m, &f) in freqs.iter().enumerate() {
            let kw = wavenumber(f);
            let k = c64::new(0.0, -kw);
            // ∂_i∂_j b = (−k² ∂_iδ ∂_jδ − jk ∂_i∂_jδ) b: the two real-weighted sums combined.
            let col = |c: usize| self.weighted.column(m, c);
            for (c, a2) in self.a2.iter_mut().enumerate() {
                a2.clear();
                a2.extend(
                    col(4 + c)
                        .iter()
                        .zip(col(10 + c))
                        .map(|(s11, s2)| s11 * (-kw * kw) + c64::new(kw * s2.im, -kw * s2.re)),
                );
            }
            let fill = |v: &mut Vec<c64>, src: &[c64], scale: c64| {
                v.clear();
                v.extend(src.iter().map(|z| z * scale));
                proj.apply(m, v);
            };
            fill(&mut self.a, col(0), c64::new(1.0, 0.0));
            fill(&mut self.ad, col(1), k);
            fill(&mut self.at, col(2), k);
            fill(&mut self.ap, col(3), k);
            for v in self.a2.iter_mut() {
                proj.apply(m, v);
            }
            let n: f64 = self.a.iter().map(|z| z.norm_sqr()).sum();
            if !(n > 0.0) {
                continue;
            }
            let firsts = [&self.ad, &self.at, &self.ap];
            // The forms `aᴴRa`, `a_iᴴRa`, `a_ijᴴRa` and `a_iᴴRa_j` (real parts).
            let (qa, q1, q2, q11): (f64, [f64; 3], [f64; 6], [[f64; 3]; 3]);
            if let Some(yh) = obs.snapshot_adjoints().get(m) {
                // The snapshot form xᴴR_mx' = (Y_mᴴx)ᴴ(Y_mᴴx')/L: one product
                // W = Y_mᴴ[a, a_d, a_θ, a_φ] and one R_ma = Y_m(Y_mᴴa)/L for the six a_ijᴴR_ma
                // (docs/decisions.md, "Planar fully digital: the snapshot form").
                let cols = [&self.a, &self.ad, &self.at, &self.ap];
                self.xs.clear();
                for v in cols {
                    self.xs.extend_from_slice(v);
                }
                let l = yh.nrows();
                self.ws.resize(l * 4, c64::new(0.0, 0.0));
                faer::linalg::matmul::matmul(
                    faer::MatMut::from_column_major_slice_mut(&mut self.ws, l, 4),
                    faer::Accum::Replace,
                    yh.as_ref(),
                    faer::MatRef::from_column_major_slice(&self.xs, nd, 4),
                    c64::new(1.0, 0.0),
                    faer::Par::Seq,
                );
                let inv_l = 1.0 / l as f64;
                self.ra.resize(nd, c64::new(0.0, 0.0));
                faer::linalg::matmul::matmul(
                    faer::ColMut::from_slice_mut(&mut self.ra).as_mat_mut(),
                    faer::Accum::Replace,
                    yh.adjoint(),
                    faer::ColRef::from_slice(&self.ws[..l]).as_mat(),
                    c64::new(inv_l, 0.0),
                    faer::Par::Seq,
                );
                let w = &self.ws;
                let g = |i: usize, j: usize| dot(&w[i * l..(i + 1) * l], &w[j * l..(j + 1) * l]).re * inv_l;
                qa = g(0, 0);
                q1 = std::array::from_fn(|i| g(1 + i, 0));
                q2 = std::array::from_fn(|c| dot(&self.a2[c], &self.ra).re);
                q11 = std::array::from_fn(|i| std::array::from_fn(|j| g(1 + i, 1 + j)));
            } else {
                let r = obs.covariance(m);
                self.ra.resize(nd, c64::new(0.0, 0.0));
                matvec(r, &self.a, &mut self.ra);
                for (ri, x) in self.r1.iter_mut().zip(firsts) {
                    ri.resize(nd, c64::new(0.0, 0.0));
                    matvec(r, x, ri);
                }
                qa = dot(&self.a, &self.ra).re;
                q1 = std::array::from_fn(|i| dot(firsts[i], &self.ra).re);
                q2 = std::array::from_fn(|c| dot(&self.a2[c], &self.ra).re);
                q11 = std::array::from_fn(|i| std::array::from_fn(|j| dot(firsts[i], &self.r1[j]).re));
            }
            let fm = qa / n;
            total += fm;
            let qi: [f64; 3] = std::array::from_fn(|i| 2.0 * q1[i]);
            let ni: [f64; 3] = std::array::from_fn(|i| 2.0 * dot(firsts[i], &self.a).re);
            let fi: [f64; 3] = std::array::from_fn(|i| (qi[i] - fm * ni[i]) / n);
            for (col, &(i, j)) in PAIRS.iter().enumerate() {
                let qij = 2.0 * (q2[col] + q11[i][j]);
                let nij = 2.0 * (dot(&self.a2[col], &self.a).re + dot(firsts[i], firsts[j]).re);
                let v = (qij - fi[j] * ni[i] - fm * nij - fi[i] * ni[j]) / n;
                h[i][j] += v;
                if i != j {
                    h[j][i] += v;
                }
            }
            for i in 0..3 {
                g[i] += fi[i];
            }
        }
        (total, g, h)
    }
}

/// `J(η) = Σ_m tr(P[S_m(η)] R_m)` for 3-D users on a planar array (docs/model.md §6, §10).
pub fn planar_concentrated_log_likelihood(
    ura: &Ura,
    comb: &Combiner,
    obs: &Observation,
    users: &[Spherical],
) -> Result<f64, MleError> {
    let nd = comb.partition().rf_chains();
    if users.len() > nd {
        return Err(MleError::TooManyUsers { users: users.len(), rf_chains: nd });
    }
    let mut total = 0.0;
    let mut ev = PlanarLikelihood::new();
    for k in 0..users.len() {
        let proj = planar_projector(ura, comb, &users[..k])?;
        total += ev.value(ura, comb, obs, users[k], &proj);
    }
    Ok(total)
}

// ---------------------------------------------------------------------------------------------
// Coarse stage

/// A run of consecutive elements of one chain within one row.
#[derive(Debug, Clone, Copy)]
struct Segment {
    chain: usize,
    row: usize,
    /// Column `p` of the first element.
    col0: usize,
    /// Linear index of the first element.
    n0: usize,
    len: usize,
}

/// The coarse-search machinery for one (planar array, combiner): FFT plan, ring spacing and the
/// chains' row segments, reused across users and trials.
pub struct PlanarCoarseSearch {
    fft: Arc<dyn Fft<f64>>,
    p: usize,
    gz: usize,
    subcarriers: Vec<usize>,
    dc: f64,
    segments: Vec<Segment>,
    /// Which `[ring][u_y][u_z]` cells of the last search lie in its region, `valid_region`.
    valid: Vec<bool>,
    valid_region: Option<PlanarRegion>,
    /// The segments' FFT shifts `e^{j2π col0·p/P}`, `[segment][u_y sample]`.
    shift: Vec<c64>,
}

/// The rings of one search and the segments' FFT shifts (see [`PlanarCoarseSearch`]).
struct RingGrid<'a> {
    rings: usize,
    dc: f64,
    shift: &'a [c64],
}

impl std::fmt::Debug for PlanarCoarseSearch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PlanarCoarseSearch")
            .field("p", &self.p)
            .field("gz", &self.gz)
            .field("subcarriers", &self.subcarriers)
            .finish()
    }
}

impl PlanarCoarseSearch {
    /// Plans the search for `ura`, `comb`: `P ≥ N_y` samples of `u_y` (as the linear stage:
    /// spacing at most one null-to-peak beamwidth `λ/(N_yΔ_y)`), `G_z = 4N_zΔ_z/λ_c` (even, ≥ 4)
    /// samples of `u_z` over `[−1, 1)` (spacing half a null-to-peak beamwidth `λ/(N_zΔ_z)`), rings
    /// `Δc = ring_phase/(k_c D²)` with the diagonal aperture (docs/decisions.md).
    pub fn new(ura: &Ura, comb: &Combiner, params: &SearchParams) -> Result<Self, MleError> {
        params.validate()?;
        if comb.partition().elements() != ura.elements() {
            return Err(MleError::Mismatch {
                what: "combiner elements vs planar array elements",
                expected: ura.elements(),
                got: comb.partition().elements(),
            });
        }
        let ny = ura.per_row();
        let p = if params.fft_len == 0 {
            UY_OVERSAMPLING * ny.next_power_of_two()
        } else {
            params.fft_len.max(ny.next_power_of_two())
        };
        let fft = FftPlanner::new().plan_fft_inverse(p);
        let mm = comb.subcarriers();
        let want = if params.coarse_subcarriers == 0 { mm } else { params.coarse_subcarriers.min(mm) };
        let subcarriers: Vec<usize> = if want <= 1 {
            vec![mm / 2]
        } else {
            let mut v: Vec<usize> = (0..want).map(|i| (i * (mm - 1) + (want - 1) / 2) / (want - 1)).collect();
            v.dedup();
            v
        };
        let fc = comb.frequencies_hz()[mm / 2];
        let lam_c = SPEED_OF_LIGHT_M_PER_S / fc;
        let gz = ((4.0 * ura.rows() as f64 * ura.spacing_z_m() / lam_c).ceil() as usize).max(4);
        let gz = gz + gz % 2;
        let d = ura.aperture_m().max(ura.spacing_y_m());
        let dc = params.ring_phase_rad / (wavenumber(fc) * d * d);
        let part = comb.partition();
        let per_chain = part.elements_per_chain();
        let mut segments = Vec::new();
        for chain in 0..part.rf_chains() {
            let (mut n, end) = (chain * per_chain, (chain + 1) * per_chain);
            while n < end {
                let (row, col0) = (n / ny, n % ny);
                let len = (ny - col0).min(end - n);
                segments.push(Segment { chain, row, col0, n0: n, len });
                n += len;
            }
        }
        let shift = segments
            .iter()
            .flat_map(|s| {
                (0..p).map(move |pp| {
                    c64::from_polar(1.0, std::f64::consts::TAU * ((s.col0 * pp) % p) as f64 / p as f64)
                })
            })
            .collect();
        Ok(Self { fft, p, gz, subcarriers, dc, segments, valid: Vec::new(), valid_region: None, shift })
    }

    /// Number of `u_z` samples of the common grid.
    pub fn elevation_samples(&self) -> usize {
        self.gz
    }

    /// The coarse map's `count` largest local maxima within `region`, best first.
    #[allow(clippy::too_many_arguments)]
    pub fn candidates(
        &mut self,
        ura: &Ura,
        comb: &Combiner,
        obs: &Observation,
        proj: &Projector,
        region: &PlanarRegion,
        count: usize,
    ) -> Vec<Spherical> {
        let (p, gz) = (self.p, self.gz);
        let ug = |g: usize| -1.0 + 2.0 * g as f64 / p as f64;
        let uz = |g: usize| -1.0 + 2.0 * g as f64 / gz as f64;
        // Rings: c = (1 − u_y²)/(2d) up to its largest value in the region.
        let smin = if region.azimuth_min_rad <= 0.0 && region.azimuth_max_rad >= 0.0 {
            0.0
        } else {
            region.azimuth_min_rad.sin().abs().min(region.azimuth_max_rad.sin().abs())
        };
        let cmin_phi = region.elevation_min_rad.cos().min(region.elevation_max_rad.cos());
        let cmax = (1.0 - (smin * cmin_phi).powi(2)) / (2.0 * region.range_min_m);
        // Rings at c_q = (q + 1/2)Δc: every c in [0, c_max] (the far field c = 0 included) is
        // within Δc/2 of one; Δc at most c_max (a small array's Δc exceeds it, and its one ring
        // would fall outside the region).
        let dc = self.dc.min(cmax);
        let rings = (cmax / dc - 0.5).max(0.0).ceil() as usize + 1;
        let to_sph = |q: usize, gy: usize, gzi: usize| -> Option<Spherical> {
            let (uy, uzv, c) = (ug(gy), uz(gzi), (q as f64 + 0.5) * dc);
            if c <= 0.0 || uy * uy + uzv * uzv >= 1.0 {
                return None;
            }
            let cphi = (1.0 - uzv * uzv).sqrt();
            let s = Spherical::new((1.0 - uy * uy) / (2.0 * c), (uy / cphi).asin(), uzv.asin());
            region.contains(s).then_some(s)
        };
        let cells = p * gz;
        // Which cells map into the region: the same for every search of a `localize` call.
        if self.valid_region != Some(*region) || self.valid.len() != rings * cells {
            self.valid =
                (0..rings * cells).map(|i| to_sph(i / cells, (i % cells) / gz, i % gz).is_some()).collect();
            self.valid_region = Some(*region);
        }
        // The coarse subcarriers' maps are independent: computed on rayon and added in subcarrier
        // order, they are the sequential sum bit for bit, whatever the thread count.
        let grid = RingGrid { rings, dc, shift: &self.shift };
        let maps: Vec<Vec<f64>> = self
            .subcarriers
            .par_iter()
            .map(|&m| self.subcarrier_map(ura, comb, obs, proj, m, &grid))
            .collect();
        let mut map = vec![0.0; rings * cells];
        for part in &maps {
            for (a, b) in map.iter_mut().zip(part) {
                *a += b;
            }
        }
        // Local maxima over the 26 neighbours (u_y wraps around, u_z and the rings do not), ring
        // by ring in parallel; the sort below orders them by value, then cell (a total order),
        // so the result does not depend on the thread count.
        let valid = &self.valid;
        let map = &map;
        let mut peaks: Vec<(f64, usize)> = (0..rings)
            .into_par_iter()
            .flat_map_iter(|q| {
                let mut ring = Vec::new();
                for g in 0..p {
                    for gzi in 0..gz {
                        let idx = q * cells + g * gz + gzi;
                        if !valid[idx] {
                            continue;
                        }
                        let v = map[idx];
                        let mut is_peak = true;
                        'nb: for nq in q.saturating_sub(1)..(q + 2).min(rings) {
                            for dg in [p - 1, 0, 1] {
                                let ng = (g + dg) % p;
                                for nz in gzi.saturating_sub(1)..(gzi + 2).min(gz) {
                                    let j = nq * cells + ng * gz + nz;
                                    if j != idx && valid[j] && map[j] > v {
                                        is_peak = false;
                                        break 'nb;
                                    }
                                }
                            }
                        }
                        if is_peak {
                            ring.push((v, idx));
                        }
                    }
                }
                ring
            })
            .collect();
        peaks.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
        peaks
            .into_iter()
            .take(count)
            .filter_map(|(_, i)| to_sph(i / cells, (i % cells) / gz, i % gz))
            .collect()
    }

    /// One coarse subcarrier's share of the map, `[ring][u_y][u_z]` of the common grid
    /// (docs/model.md §10): per ring the segment FFTs, the statistic at every `(u_y, u_z)`
    /// sample of the subcarrier's own `u_y` grid, interpolated linearly onto the common one.
    #[allow(clippy::too_many_arguments)]
    fn subcarrier_map(
        &self,
        ura: &Ura,
        comb: &Combiner,
        obs: &Observation,
        proj: &Projector,
        m: usize,
        &RingGrid { rings, dc, shift }: &RingGrid<'_>,
    ) -> Vec<f64> {
        let (p, gz) = (self.p, self.gz);
        let cells = p * gz;
        let ug = |g: usize| -1.0 + 2.0 * g as f64 / p as f64;
        let uz = |g: usize| -1.0 + 2.0 * g as f64 / gz as f64;
        let mut buf = vec![c64::new(0.0, 0.0); p];
        let mut scratch = vec![c64::new(0.0, 0.0); self.fft.get_inplace_scratch_len()];
        let part = comb.partition();
        let nd = part.rf_chains();
        let n = ura.elements();
        let (ny, dy, dz) = (ura.per_row(), ura.spacing_y_m(), ura.spacing_z_m());
        let nseg = self.segments.len();
        let mut map = vec![0.0; rings * cells];
        let mut z = vec![c64::new(0.0, 0.0); n];
        let mut ring = vec![c64::new(0.0, 0.0); n];
        let mut step = vec![c64::new(0.0, 0.0); n];
        let mut seg_fft = vec![c64::new(0.0, 0.0); nseg * p];
        let mut rowphase = vec![c64::new(0.0, 0.0); ura.rows() * gz];
        let mut stat = vec![0.0; cells];
        let mut interp = vec![(0usize, 0.0f64); p];
        let mut terms = PairTerms::default();
        let exact = nd <= EXACT_FORM_MAX_CHAINS;
        let planes = if exact { nseg * p } else { 0 };
        let (mut seg_re, mut seg_im) = (vec![0.0; planes], vec![0.0; planes]);
        let mut harmonics = vec![0.0; if exact { ura.rows() * 6 * RING_BLOCK } else { 0 }];
        let mut column = vec![0.0; 3 * RING_BLOCK];
        let f = comb.frequencies_hz()[m];
        let k = wavenumber(f);
        let t = comb.ttd_phasors(m);
        let ps = comb.phase_shifters();
        for i in 0..n {
            let (y, zz) = ((i % ny) as f64 * dy, (i / ny) as f64 * dz);
            let (s, c) = (k * (y * y + zz * zz) * dc).sin_cos();
            step[i] = c64::new(c, -s);
            let (s0, c0) = (0.5 * k * (y * y + zz * zz) * dc).sin_cos();
            ring[i] = c64::new(c0, -s0);
            z[i] = t[i / part.elements_per_ttd()] * ps[i] * ring[i];
        }
        for q in 0..ura.rows() {
            for g in 0..gz {
                rowphase[q * gz + g] = c64::from_polar(1.0, k * q as f64 * dz * uz(g));
            }
        }
        let du = SPEED_OF_LIGHT_M_PER_S / f / dy / p as f64;
        for (g, it) in interp.iter_mut().enumerate() {
            let x = (ug(g) / du).rem_euclid(p as f64);
            *it = (x.floor() as usize % p, x - x.floor());
        }
        let r_m = obs.covariance(m);
        if exact {
            pair_terms(&self.segments, r_m, proj, m, &mut terms);
        }
        let sub = (!exact).then(|| Subspace::new(r_m, proj, m, comb));
        for q in 0..rings {
            if exact {
                self.segment_ffts(&z, shift, (&mut buf, &mut scratch), |i, v| {
                    (seg_re[i], seg_im[i]) = (v.re, v.im);
                });
                nf_channel::simd::arch().dispatch(RingForms {
                    terms: &terms,
                    seg_re: &seg_re,
                    seg_im: &seg_im,
                    p,
                    rowphase: &rowphase,
                    gz,
                    harmonics: &mut harmonics,
                    column: &mut column,
                    stat: &mut stat,
                });
            } else if let Some(sub) = &sub {
                self.subspace_stat(
                    sub,
                    ura,
                    (&z, &ring),
                    &rowphase,
                    shift,
                    (&mut buf, &mut scratch),
                    &mut seg_fft,
                    &mut stat,
                );
            }
            for (g, &(i0, w)) in interp.iter().enumerate() {
                let i1 = (i0 + 1) % p;
                for gzi in 0..gz {
                    map[q * cells + g * gz + gzi] +=
                        (1.0 - w) * stat[i0 * gz + gzi] + w * stat[i1 * gz + gzi];
                }
            }
            for ((zi, ri), si) in z.iter_mut().zip(ring.iter_mut()).zip(&step) {
                *zi *= si;
                *ri *= si;
            }
        }
        map
    }

    /// Per segment `s` and `u_y` sample `p`: `F_s(u_p) = Σ_t z_{n0+t} e^{j2π(col0+t)p/P}`, one
    /// zero-padded FFT of the segment's weights times its shift, handed to `put(s·P + p, F)`.
    fn segment_ffts(
        &self,
        z: &[c64],
        shift: &[c64],
        (buf, scratch): (&mut [c64], &mut [c64]),
        mut put: impl FnMut(usize, c64),
    ) {
        let p = self.p;
        for (si, s) in self.segments.iter().enumerate() {
            buf.fill(c64::new(0.0, 0.0));
            buf[..s.len].copy_from_slice(&z[s.n0..s.n0 + s.len]);
            self.fft.process_with_scratch(buf, scratch);
            for pp in 0..p {
                put(si * p + pp, buf[pp] * shift[si * p + pp]);
            }
        }
    }

    /// The signal-subspace statistic for many chains (`N_d >` [`EXACT_FORM_MAX_CHAINS`]):
    /// `floor + Σ_j (λ_j − floor)|v_jᴴā|² / (|ā|² − Σ_b |u_bᴴā|²)`, each inner product an FFT
    /// per row of the element-domain weights `conj(Qᴴv)` times the ring phase.
    #[allow(clippy::too_many_arguments)]
    fn subspace_stat(
        &self,
        sub: &Subspace,
        ura: &Ura,
        (z, ring): (&[c64], &[c64]),
        rowphase: &[c64],
        shift: &[c64],
        (buf, scratch): (&mut [c64], &mut [c64]),
        seg_fft: &mut [c64],
        stat: &mut [f64],
    ) {
        let (p, gz, ny, rows) = (self.p, self.gz, ura.per_row(), ura.rows());
        let cells = p * gz;
        // |ā|²: Σ|Q_in|² when every chain has one element, else from the segment FFTs.
        let mut norm2 = vec![0.0; cells];
        if self.segments.iter().all(|s| s.len == 1) && self.segments.len() == z.len() {
            let total: f64 = z.iter().map(|v| v.norm_sqr()).sum();
            norm2.fill(total);
        } else {
            self.segment_ffts(z, shift, (&mut *buf, &mut *scratch), |i, v| seg_fft[i] = v);
            let nd = self.segments.last().map_or(0, |s| s.chain + 1);
            let mut acc = vec![c64::new(0.0, 0.0); nd];
            for pp in 0..p {
                for g in 0..gz {
                    acc.fill(c64::new(0.0, 0.0));
                    for (si, s) in self.segments.iter().enumerate() {
                        acc[s.chain] += seg_fft[si * p + pp] * rowphase[s.row * gz + g];
                    }
                    norm2[pp * gz + g] = acc.iter().map(|v| v.norm_sqr()).sum();
                }
            }
        }
        let mut num = vec![0.0; cells];
        let mut rowfft = vec![c64::new(0.0, 0.0); rows * p];
        for (w, lam) in sub.weights.iter().zip(&sub.lambdas) {
            for q in 0..rows {
                buf.fill(c64::new(0.0, 0.0));
                for col in 0..ny {
                    let nn = q * ny + col;
                    buf[col] = w[nn].conj() * ring[nn];
                }
                self.fft.process_with_scratch(buf, scratch);
                rowfft[q * p..(q + 1) * p].copy_from_slice(buf);
            }
            for pp in 0..p {
                for g in 0..gz {
                    let v: c64 = (0..rows).map(|q| rowfft[q * p + pp] * rowphase[q * gz + g]).sum();
                    let c2 = v.norm_sqr();
                    match lam {
                        Some(l) => num[pp * gz + g] += (l - sub.floor) * c2,
                        None => norm2[pp * gz + g] -= c2,
                    }
                }
            }
        }
        for i in 0..cells {
            stat[i] = if norm2[i] > 0.0 { sub.floor + num[i] / norm2[i] } else { 0.0 };
        }
    }
}

/// One segment pair `(s, t)` of the exact coarse forms, with the row of `t` at or after the row
/// of `s` (`delta`: the row difference; a same-row pair with `t < s` is folded into `(t, s)`):
/// the weights `R'_{ij}` and `N'_{ij}` of their chains `i`, `j`, each times 2 when folded.
#[derive(Debug, Clone, Copy)]
struct PairTerm {
    s: usize,
    t: usize,
    delta: usize,
    r: c64,
    n: c64,
}

/// The pair terms of one subcarrier (see [`pair_terms`]).
#[derive(Debug, Default)]
struct PairTerms {
    /// Every pair, with `R'` and, when `projected`, `N'`.
    pairs: Vec<PairTerm>,
    /// The pairs within one chain, with the unprojected norm's weight (1, or 2 when folded).
    chain: Vec<PairTerm>,
    /// Whether a user is projected out (`N' ≠ I`).
    projected: bool,
}

/// The pair terms of subcarrier `m`: `R' = P⊥R_mP⊥` and `N' = P⊥` (dense `N_d × N_d`, with
/// `P⊥ = I − UUᴴ` from the projector's orthonormal basis; `R' = R_m`, `N' = I` with no user
/// projected out).
fn pair_terms(segments: &[Segment], r_m: &Mat<c64>, proj: &Projector, m: usize, out: &mut PairTerms) {
    let nd = r_m.nrows();
    let mut perp = Mat::<c64>::identity(nd, nd);
    for b in 0..proj.rank() {
        let u = proj.basis_vector(m, b);
        for j in 0..nd {
            for i in 0..nd {
                perp[(i, j)] -= u[i] * u[j].conj();
            }
        }
    }
    out.projected = proj.rank() > 0;
    let rp = if out.projected { &perp * r_m * &perp } else { r_m.clone() };
    out.pairs.clear();
    out.chain.clear();
    for (si, s) in segments.iter().enumerate() {
        for (ti, t) in segments.iter().enumerate() {
            if t.row < s.row || (t.row == s.row && ti < si) {
                continue;
            }
            let fold = if t.row == s.row && ti > si { 2.0 } else { 1.0 };
            let (i, j, delta) = (s.chain, t.chain, t.row - s.row);
            out.pairs.push(PairTerm { s: si, t: ti, delta, r: rp[(i, j)] * fold, n: perp[(i, j)] * fold });
            if i == j {
                let one = c64::new(fold, 0.0);
                out.chain.push(PairTerm { s: si, t: ti, delta, r: one, n: one });
            }
        }
    }
}

/// The exact coarse statistic `āᴴR'ā / āᴴN'ā` of one ring at every `(u_y, u_z)` sample,
/// `ā_i = Σ_{s ∈ i} F_s(u_y) e^{jk z_s u_z}` (docs/model.md §10; `seg_re`, `seg_im` are
/// `[segment][u_y sample]`, `stat` is `[u_y sample][u_z sample]`). The row phase of a segment
/// pair depends on its row difference `Δ` only, so per `u_y` sample the pair products are summed
/// once into harmonics `c_Δ = Σ_{Δ(s,t) = Δ} conj(F_s)F_t w_st`, and each `u_z` sample costs
/// `N_z` terms: `āᴴWā = Re c_0 + 2 Re Σ_{Δ ≥ 1} c_Δ e^{jkΔ Δ_z u_z}` (instead of an `N_d × N_d`
/// form per cell). A cell whose projected norm is below `1e-12` of its unprojected one lies in
/// the span of the users projected out, up to rounding: its statistic is 0. Compiled for the
/// instruction set of `nf_channel::simd::arch()`; every lane sums in the scalar order, so the
/// bits do not depend on it.
struct RingForms<'a> {
    terms: &'a PairTerms,
    seg_re: &'a [f64],
    seg_im: &'a [f64],
    /// `u_y` samples per segment row of `seg_re`, `seg_im`.
    p: usize,
    rowphase: &'a [c64],
    gz: usize,
    /// `[Δ][q re, q im, n re, n im, n₀ re, n₀ im][u_y sample of a block]` (`N_z × 6 ×`
    /// [`RING_BLOCK`]).
    harmonics: &'a mut [f64],
    /// One `u_z` sample's `q`, `n` and `n₀` over a block (`3 ×` [`RING_BLOCK`]).
    column: &'a mut [f64],
    stat: &'a mut [f64],
}

/// The `u_y` samples [`RingForms`] treats at once: its harmonics of a block
/// (`N_z × 6 × RING_BLOCK` numbers, 24 KiB at `N_z = 8`) stay in the first-level cache while
/// every pair term streams over them.
const RING_BLOCK: usize = 64;

/// `harmonics[Δ][k, k + 1][·] += conj(F_s)F_t·w` over the `u_y` samples `lo..lo + len` (row
/// length `p` in `seg_re`, `seg_im`; `RING_BLOCK` in `harmonics`), inlined into [`RingForms`] so
/// that it is compiled for its instruction set.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn accumulate(
    harmonics: &mut [f64],
    (seg_re, seg_im): (&[f64], &[f64]),
    (p, lo, len): (usize, usize, usize),
    t: &PairTerm,
    k: usize,
    w: c64,
) {
    let (s0, t0) = (t.s * p + lo, t.t * p + lo);
    let (ar, ai) = (&seg_re[s0..s0 + len], &seg_im[s0..s0 + len]);
    let (br, bi) = (&seg_re[t0..t0 + len], &seg_im[t0..t0 + len]);
    let h0 = (t.delta * 6 + k) * RING_BLOCK;
    let (hr, hi) = harmonics[h0..h0 + 2 * RING_BLOCK].split_at_mut(RING_BLOCK);
    for (((((hr, hi), &ar), &ai), &br), &bi) in hr.iter_mut().zip(hi).zip(ar).zip(ai).zip(br).zip(bi) {
        let (xr, xi) = (ar * br + ai * bi, ar * bi - ai * br);
        *hr += xr * w.re - xi * w.im;
        *hi += xr * w.im + xi * w.re;
    }
}

/// [`accumulate`] into the form's (`k = 0`, weight `t.r`) and the projected norm's (`k = 2`,
/// weight `t.n`) harmonics in one pass: `conj(F_s)F_t` is formed once for both, with the
/// operations of two separate passes, so the bits are theirs.
#[inline(always)]
fn accumulate_both(
    harmonics: &mut [f64],
    (seg_re, seg_im): (&[f64], &[f64]),
    (p, lo, len): (usize, usize, usize),
    t: &PairTerm,
) {
    let (s0, t0) = (t.s * p + lo, t.t * p + lo);
    let (ar, ai) = (&seg_re[s0..s0 + len], &seg_im[s0..s0 + len]);
    let (br, bi) = (&seg_re[t0..t0 + len], &seg_im[t0..t0 + len]);
    let h0 = t.delta * 6 * RING_BLOCK;
    let (q, n) = harmonics[h0..h0 + 4 * RING_BLOCK].split_at_mut(2 * RING_BLOCK);
    let ((qr, qi), (nr, ni)) = (q.split_at_mut(RING_BLOCK), n.split_at_mut(RING_BLOCK));
    let (wq, wn) = (t.r, t.n);
    let sums = qr.iter_mut().zip(qi).zip(nr.iter_mut().zip(ni));
    for ((((qr, qi), (nr, ni)), (&ar, &ai)), (&br, &bi)) in sums.zip(ar.iter().zip(ai)).zip(br.iter().zip(bi))
    {
        let (xr, xi) = (ar * br + ai * bi, ar * bi - ai * br);
        *qr += xr * wq.re - xi * wq.im;
        *qi += xr * wq.im + xi * wq.re;
        *nr += xr * wn.re - xi * wn.im;
        *ni += xr * wn.im + xi * wn.re;
    }
}

impl pulp::WithSimd for RingForms<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        let RingForms { terms, seg_re, seg_im, p, rowphase, gz, harmonics, column, stat } = self;
        let rows = harmonics.len() / (6 * RING_BLOCK);
        let at = |d: usize, k: usize| (d * 6 + k) * RING_BLOCK;
        let (qc, rest) = column.split_at_mut(RING_BLOCK);
        let (nc, n0c) = rest.split_at_mut(RING_BLOCK);
        for lo in (0..p).step_by(RING_BLOCK) {
            let len = RING_BLOCK.min(p - lo);
            harmonics.fill(0.0);
            for t in &terms.pairs {
                if terms.projected {
                    accumulate_both(harmonics, (seg_re, seg_im), (p, lo, len), t);
                } else {
                    accumulate(harmonics, (seg_re, seg_im), (p, lo, len), t, 0, t.r);
                }
            }
            for t in &terms.chain {
                accumulate(harmonics, (seg_re, seg_im), (p, lo, len), t, 4, t.r);
            }
            for g in 0..gz {
                // Unprojected, the norm is the unprojected norm: `nc` is not needed.
                let cols = [(&mut *qc, 0), (&mut *n0c, 4), (&mut *nc, 2)];
                for (col, k) in cols.into_iter().take(if terms.projected { 3 } else { 2 }) {
                    col.copy_from_slice(&harmonics[at(0, k)..at(0, k) + RING_BLOCK]);
                    for d in 1..rows {
                        let e = rowphase[d * gz + g];
                        let hr = &harmonics[at(d, k)..at(d, k) + RING_BLOCK];
                        let hi = &harmonics[at(d, k + 1)..at(d, k + 1) + RING_BLOCK];
                        for ((o, &hr), &hi) in col.iter_mut().zip(hr).zip(hi) {
                            *o += 2.0 * (hr * e.re - hi * e.im);
                        }
                    }
                }
                let n = if terms.projected { &*nc } else { &*n0c };
                let cells = qc.iter().zip(n).zip(n0c.iter()).take(len).enumerate();
                for (j, ((&q, &n), &n0)) in cells {
                    stat[(lo + j) * gz + g] = if n > 1e-12 * n0 { q / n } else { 0.0 };
                }
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Refinement

/// Result of a planar refinement.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanarRefined {
    /// The estimate.
    pub position: Spherical,
    /// The per-user likelihood there.
    pub value: f64,
    /// Newton iterations used.
    pub iterations: usize,
}

/// Solves `H s = −g` for a negative definite `3 × 3` `H` (Cholesky of `−H`); `None` otherwise.
fn newton_step(h: [[f64; 3]; 3], g: [f64; 3]) -> Option<[f64; 3]> {
    // −H = L Lᵀ.
    let a = |i: usize, j: usize| -h[i][j];
    let mut l = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..=i {
            let s: f64 = (0..j).map(|k| l[i][k] * l[j][k]).sum();
            if i == j {
                let d = a(i, i) - s;
                if !(d > 0.0) {
                    return None;
                }
                l[i][i] = d.sqrt();
            } else {
                l[i][j] = (a(i, j) - s) / l[j][j];
            }
        }
    }
    // (−H) s = g.
    let mut y = [0.0; 3];
    for i in 0..3 {
        y[i] = (g[i] - (0..i).map(|k| l[i][k] * y[k]).sum::<f64>()) / l[i][i];
    }
    let mut s = [0.0; 3];
    for i in (0..3).rev() {
        s[i] = (y[i] - (i + 1..3).map(|k| l[k][i] * s[k]).sum::<f64>()) / l[i][i];
    }
    s.iter().all(|v| v.is_finite()).then_some(s)
}

/// Damped Newton on the exact planar per-user likelihood from `start`, kept inside `region`, in
/// `x = (w, θ, φ)` with `w = 1/d` (as [`crate::search::refine`]: the likelihood is nearly
/// quadratic in `1/d`). Gradient and Hessian analytic ([`PlanarLikelihood::value_grad_hess`],
/// `∂f/∂w = −d² ∂f/∂d`, `∂²f/∂w² = d⁴∂²f/∂d² + 2d³∂f/∂d`); trial points are judged by the
/// value alone; steps limited to a quarter beamwidth in each angle (`λ/(D_y cos θ cos φ)`
/// and `λ/(D_z cos φ)`) and half of `w`, halved until the likelihood does not decrease;
/// gradient ascent scaled by the diagonal curvature where the Hessian is not negative definite.
#[allow(clippy::too_many_arguments)]
pub fn refine_planar(
    ev: &mut PlanarLikelihood,
    ura: &Ura,
    comb: &Combiner,
    obs: &Observation,
    proj: &Projector,
    region: &PlanarRegion,
    start: Spherical,
    params: &SearchParams,
) -> PlanarRefined {
    refine_planar_from(ev, ura, comb, obs, proj, region, (start, None), params)
}

/// The beamwidths `(λ/D_y, λ/D_z)` (radians) of `ura` at the band's centre subcarrier, with
/// `D_y`, `D_z` the aperture along a row and a column (one spacing for a single row or column).
fn beamwidths(ura: &Ura, comb: &Combiner) -> (f64, f64) {
    let lam = SPEED_OF_LIGHT_M_PER_S / comb.frequencies_hz()[comb.subcarriers() / 2];
    let dy = ((ura.per_row() - 1) as f64 * ura.spacing_y_m()).max(ura.spacing_y_m());
    let dz = ((ura.rows() - 1) as f64 * ura.spacing_z_m()).max(ura.spacing_z_m());
    (lam / dy, lam / dz)
}

/// The largest step of the planar refinement at `s`, in `x = (1/d, θ, φ)`: half of `1/d` and a
/// quarter beamwidth in each angle (`λ/(D_y cos θ cos φ)`, `λ/(D_z cos φ)`, the cosines floored at
/// 0.05), docs/model.md §10.
fn max_step((beam_t, beam_p): (f64, f64), s: Spherical) -> [f64; 3] {
    let cphi = s.elevation_rad.cos().max(0.05);
    [0.5 * (1.0 / s.range_m), 0.25 * beam_t / (s.azimuth_rad.cos() * cphi).max(0.05), 0.25 * beam_p / cphi]
}

/// Whether `b` lies within one largest refinement step ([`max_step`] at `a`) of `a` in each of
/// `1/d`, `θ` and `φ`: the same maximum of the likelihood as far as the search is concerned.
fn within_one_step(beams: (f64, f64), a: Spherical, b: Spherical) -> bool {
    let m = max_step(beams, a);
    (1.0 / b.range_m - 1.0 / a.range_m).abs() <= m[0]
        && (b.azimuth_rad - a.azimuth_rad).abs() <= m[1]
        && (b.elevation_rad - a.elevation_rad).abs() <= m[2]
}

/// [`refine_planar`] from `start.0`, whose likelihood `start.1` the caller may know already
/// (used when `start.0` lies in the region; else evaluated).
#[allow(clippy::too_many_arguments)]
fn refine_planar_from(
    ev: &mut PlanarLikelihood,
    ura: &Ura,
    comb: &Combiner,
    obs: &Observation,
    proj: &Projector,
    region: &PlanarRegion,
    (start, known): (Spherical, Option<f64>),
    params: &SearchParams,
) -> PlanarRefined {
    let beams = beamwidths(ura, comb);
    // Value, gradient and Hessian in x = (w, θ, φ), w = 1/d: ∂/∂w = −d²∂/∂d,
    // ∂²/∂w² = d⁴∂²/∂d² + 2d³∂/∂d, ∂²/∂w∂θ = −d²∂²/∂d∂θ.
    let hess_x = |ev: &mut PlanarLikelihood, s: Spherical| -> ([f64; 3], [[f64; 3]; 3]) {
        let (_, g, h) = ev.value_grad_hess(ura, comb, obs, s, proj);
        let d = s.range_m;
        let sc = [-d * d, 1.0, 1.0];
        let mut hx = [[0.0; 3]; 3];
        for i in 0..3 {
            for j in 0..3 {
                hx[i][j] = sc[i] * sc[j] * h[i][j];
            }
        }
        hx[0][0] += 2.0 * d * d * d * g[0];
        ([sc[0] * g[0], g[1], g[2]], hx)
    };
    let at = |x: [f64; 3]| region.clamp(Spherical::new(1.0 / x[0], x[1], x[2]));
    let mut s = region.clamp(start);
    let mut f = match known {
        Some(v) if s == start => v,
        _ => ev.value(ura, comb, obs, s, proj),
    };
    let mut it = 0;
    while it < params.max_newton {
        it += 1;
        let x = [1.0 / s.range_m, s.azimuth_rad, s.elevation_rad];
        let (g, h) = hess_x(ev, s);
        let mut st = newton_step(h, g).unwrap_or_else(|| [0, 1, 2].map(|i| g[i] / h[i][i].abs().max(1e-300)));
        let max = max_step(beams, s);
        let scale = (0..3).map(|i| st[i].abs() / max[i]).fold(1.0, f64::max);
        st = st.map(|v| v / scale);
        let mut accepted = false;
        for _ in 0..30 {
            if (st[0] / x[0]).abs() < params.range_tol_rel
                && st[1].abs() < params.angle_tol_rad
                && st[2].abs() < params.angle_tol_rad
            {
                return PlanarRefined { position: s, value: f, iterations: it };
            }
            let cand = at([x[0] + st[0], x[1] + st[1], x[2] + st[2]]);
            let fc = ev.value(ura, comb, obs, cand, proj);
            if fc >= f {
                let moved = [
                    (cand.range_m - s.range_m).abs() / s.range_m,
                    (cand.azimuth_rad - s.azimuth_rad).abs(),
                    (cand.elevation_rad - s.elevation_rad).abs(),
                ];
                s = cand;
                f = fc;
                accepted = true;
                if moved[0] < params.range_tol_rel
                    && moved[1] < params.angle_tol_rad
                    && moved[2] < params.angle_tol_rad
                {
                    return PlanarRefined { position: s, value: f, iterations: it };
                }
                break;
            }
            st = st.map(|v| 0.5 * v);
        }
        if !accepted {
            break;
        }
    }
    PlanarRefined { position: s, value: f, iterations: it }
}

// ---------------------------------------------------------------------------------------------
// Algorithm 1

/// How many of the coarse map's largest local maxima the planar Algorithm 1 evaluates on the
/// exact likelihood before it screens the best [`SearchParams::candidates_for`] of them with
/// Newton steps. The Fresnel map of a planar array near its smallest ranges (0.5 m, 0.1 d_F at
/// URA-C) is far from the exact one: with ps-focus at URA-C and 30 dB, the first coarse peak
/// near a user ranked 89th, behind a plateau of peaks at 0.5 m whose exact likelihood is half of
/// the user's. One exact evaluation costs about one Newton gradient.
pub const RERANKED_PEAKS: usize = 128;

/// The planar coarse stage samples `u_y` with an FFT of `UY_OVERSAMPLING` times the smallest
/// power of two `≥ N_y` (spacing a quarter of the null-to-peak beamwidth `λ/(N_yΔ_y)`, at most
/// ≈ 0.2 dB of main-lobe loss): the coarse points are ranked by their exact likelihood
/// ([`RERANKED_PEAKS`]), and with the linear stage's spacing of one beamwidth a user's lobe lost
/// up to 4 dB there and fell behind spurious near-range peaks.
pub const UY_OVERSAMPLING: usize = 4;

/// At most how many distinct first-user positions the planar Algorithm 1 starts from when
/// `K ≥ 2`: the best maximum and those nearly tied with it ([`START_TIE`]). With
/// the phase-only focus of URA-C a chain is half a row (32 mm), and the chain-domain steering
/// vectors of directions `λ/32 mm ≈ 0.031` apart in `u_y` are nearly parallel: the first user's
/// single-user likelihood is nearly tied between such lobes (at 30 dB the wrong lobe was 1e-4
/// higher in relative terms), and only the joint `J(η)` of all users tells them apart.
pub const FIRST_USER_STARTS: usize = 3;

/// The relative gap below which a further first-user maximum is nearly tied with the best and
/// becomes a start of its own ([`FIRST_USER_STARTS`]): `(f_best − f)/f_best ≤ START_TIE` for the
/// single-user likelihood `f`. The wrong lobe of docs/decisions.md entry 67 was ahead by 1e-4; at
/// URA-C the second maximum trails by 1.6e-3 to 1.8e-3 at 0–25 dB, a lobe whose joint `J(η)`
/// never won (docs/decisions.md, "Planar Algorithm 1: further starts on a tie").
pub const START_TIE: f64 = 1e-3;

/// The first-user starts among `ranked` (likelihood and position, best first): the best, and
/// each further one within [`START_TIE`] of it in relative terms.
fn tied_starts(ranked: Vec<(f64, Spherical)>) -> Vec<Spherical> {
    let best = ranked.first().map_or(0.0, |r| r.0);
    ranked.into_iter().filter(|r| best - r.0 <= START_TIE * best.abs()).map(|r| r.1).collect()
}

/// Estimates, steps, sweeps and convergence of one run of Algorithm 1.
type ApRun = (Vec<Spherical>, Vec<PlanarApStep>, usize, bool);

/// One step of the planar Algorithm 1 (as [`crate::ApStep`], with 3-D estimates).
#[derive(Debug, Clone, PartialEq)]
pub struct PlanarApStep {
    /// Sweep (0 = initialisation).
    pub sweep: usize,
    /// The user just updated.
    pub user: usize,
    /// Current estimates of the users found so far.
    pub estimates: Vec<Spherical>,
    /// Concentrated log-likelihood of those estimates.
    pub log_likelihood: f64,
}

/// What the planar Algorithm 1 returns besides the estimates (as [`crate::ApInfo`]).
#[derive(Debug, Clone, PartialEq)]
pub struct PlanarApInfo {
    /// Every step, in order.
    pub steps: Vec<PlanarApStep>,
    /// Sweeps run after the initialisation.
    pub sweeps: usize,
    /// True if the last sweep moved no estimate by more than `tol_m`.
    pub converged: bool,
    /// Final `J(η)`.
    pub log_likelihood: f64,
    /// Wall time, seconds.
    pub seconds: f64,
}

/// A reusable localiser for one planar array (`rows ≥ 2`) and combiner: Algorithm 1 of
/// docs/model.md §6 with three parameters per user (docs/model.md §10).
#[derive(Debug)]
pub struct PlanarLocalizer {
    coarse: PlanarCoarseSearch,
    ev: PlanarLikelihood,
    params: ApParams,
}

impl PlanarLocalizer {
    /// A localiser for `ura` and `comb` with the knobs of the linear one.
    pub fn new(ura: &Ura, comb: &Combiner, params: ApParams) -> Result<Self, MleError> {
        if !(params.tol_m.is_finite() && params.tol_m > 0.0) {
            return Err(MleError::InvalidParameter {
                name: "tol_m",
                value: params.tol_m,
                constraint: "must be > 0",
            });
        }
        Ok(Self {
            coarse: PlanarCoarseSearch::new(ura, comb, &params.search)?,
            ev: PlanarLikelihood::new(),
            params,
        })
    }

    fn search_one(
        &mut self,
        ura: &Ura,
        comb: &Combiner,
        obs: &Observation,
        proj: &Projector,
        region: &PlanarRegion,
    ) -> Spherical {
        self.search_ranked(ura, comb, obs, proj, region, 1)
            .first()
            .map(|&(_, s)| s)
            .unwrap_or_else(|| region.clamp(Spherical::new(1.0, 0.0, 0.0)))
    }

    /// The coarse-to-fine search for one user: up to `keep` distinct local maxima (more than
    /// 1 mm apart), each refined to convergence, with their likelihoods, best first.
    fn search_ranked(
        &mut self,
        ura: &Ura,
        comb: &Combiner,
        obs: &Observation,
        proj: &Projector,
        region: &PlanarRegion,
        keep: usize,
    ) -> Vec<(f64, Spherical)> {
        let count = self.params.search.candidates_for(comb, proj.rank());
        // Re-rank the coarse peaks by the exact likelihood (one evaluation each) and keep the
        // best `count` for the Newton screening (docs/decisions.md, "Planar Algorithm 1").
        let peaks = self.coarse.candidates(ura, comb, obs, proj, region, count.max(RERANKED_PEAKS));
        // The exact values and the screenings are independent per point (each with its own
        // evaluator; the values in blocks of `VALUES_BLOCK`, the blocks `values` itself uses), so
        // they run in parallel and, collected in order, are the sequential loop's bit for bit
        // whatever the thread count.
        let values: Vec<f64> = peaks
            .par_chunks(VALUES_BLOCK)
            .map_init(PlanarLikelihood::new, |ev, chunk| ev.values(ura, comb, obs, chunk, proj))
            .flatten_iter()
            .collect();
        let mut cands: Vec<(f64, Spherical)> = values.into_iter().zip(peaks).collect();
        cands.sort_by(|a, b| b.0.total_cmp(&a.0));
        let screen = SearchParams { max_newton: SCREEN_NEWTON, ..self.params.search.clone() };
        cands.truncate(count);
        let mut screened: Vec<(f64, Spherical)> = cands
            .into_par_iter()
            .map_init(PlanarLikelihood::new, |ev, (v, c)| {
                // The start's likelihood is the re-ranking's (the same evaluation).
                let r = refine_planar_from(ev, ura, comb, obs, proj, region, (c, Some(v)), &screen);
                (r.value, r.position)
            })
            .collect();
        screened.sort_by(|a, b| b.0.total_cmp(&a.0));
        let mut out: Vec<(f64, Spherical)> = Vec::new();
        for (v, c) in screened {
            if out.len() == keep {
                break;
            }
            let r = refine_planar_from(
                &mut self.ev,
                ura,
                comb,
                obs,
                proj,
                region,
                (c, Some(v)),
                &self.params.search,
            );
            let far = |o: &(f64, Spherical)| o.1.to_cartesian().distance_m(r.position.to_cartesian()) > 1e-3;
            if out.iter().all(far) {
                out.push((r.value, r.position));
            }
        }
        out.sort_by(|a, b| b.0.total_cmp(&a.0));
        out
    }

    /// The initialisation of Algorithm 1 with the first user at `start` (found by the search
    /// when `None`): the users one at a time, each by the search with the earlier ones
    /// projected out.
    fn initialise(
        &mut self,
        ura: &Ura,
        comb: &Combiner,
        obs: &Observation,
        k_users: usize,
        region: &PlanarRegion,
        start: Option<Spherical>,
    ) -> Result<(Vec<Spherical>, Vec<PlanarApStep>), MleError> {
        let mut est: Vec<Spherical> = Vec::with_capacity(k_users);
        let mut steps = Vec::new();
        for k in 0..k_users {
            let s = match (k, start) {
                (0, Some(s)) => s,
                _ => {
                    let proj = planar_projector(ura, comb, &est)?;
                    self.search_one(ura, comb, obs, &proj, region)
                }
            };
            est.push(s);
            steps.push(PlanarApStep {
                sweep: 0,
                user: k,
                estimates: est.clone(),
                log_likelihood: planar_concentrated_log_likelihood(ura, comb, obs, &est)?,
            });
        }
        Ok((est, steps))
    }

    /// The sweeps of Algorithm 1 from the initial estimates `est`, appending to `steps`.
    fn sweep(
        &mut self,
        ura: &Ura,
        comb: &Combiner,
        obs: &Observation,
        region: &PlanarRegion,
        (mut est, mut steps): (Vec<Spherical>, Vec<PlanarApStep>),
    ) -> Result<ApRun, MleError> {
        let k_users = est.len();
        // The positions at which the initialisation's searches projected the users out.
        let init = est.clone();
        let beams = beamwidths(ura, comb);
        let mut converged = k_users == 1;
        let mut sweeps = 0;
        if k_users > 1 {
            while sweeps < self.params.max_sweeps {
                sweeps += 1;
                let mut moved: f64 = 0.0;
                for k in 0..k_users {
                    let others: Vec<Spherical> =
                        est.iter().enumerate().filter(|(j, _)| *j != k).map(|(_, p)| *p).collect();
                    let proj = planar_projector(ura, comb, &others)?;
                    let mut r = refine_planar(
                        &mut self.ev,
                        ura,
                        comb,
                        obs,
                        &proj,
                        region,
                        est[k],
                        &self.params.search,
                    );
                    // The first sweep maximises over user k globally (docs/decisions.md,
                    // "Planar Algorithm 1, faster still"): the search of the initialisation, now
                    // with every other user projected out, against the local refinement. It finds
                    // users beyond d_F that an initialisation can miss (entry 79 there). The last
                    // user's initialisation searched with all others projected out already; its
                    // search is repeated when one of them has since left the step's reach.
                    let repeat = k + 1 < k_users || (0..k).any(|j| !within_one_step(beams, init[j], est[j]));
                    if sweeps == 1 && repeat {
                        let g = self.search_one(ura, comb, obs, &proj, region);
                        let v = self.ev.value(ura, comb, obs, g, &proj);
                        if v > r.value {
                            r = PlanarRefined { position: g, value: v, iterations: 0 };
                        }
                    }
                    moved = moved.max(r.position.to_cartesian().distance_m(est[k].to_cartesian()));
                    est[k] = r.position;
                    steps.push(PlanarApStep {
                        sweep: sweeps,
                        user: k,
                        estimates: est.clone(),
                        log_likelihood: planar_concentrated_log_likelihood(ura, comb, obs, &est)?,
                    });
                }
                if moved <= self.params.tol_m {
                    converged = true;
                    break;
                }
            }
        }
        Ok((est, steps, sweeps, converged))
    }

    /// Localises `k_users` users from `obs` within `region` (Algorithm 1, docs/model.md §6).
    pub fn localize(
        &mut self,
        ura: &Ura,
        comb: &Combiner,
        obs: &Observation,
        k_users: usize,
        region: &PlanarRegion,
    ) -> Result<(Vec<Spherical>, PlanarApInfo), MleError> {
        let t0 = Instant::now();
        let nd = comb.partition().rf_chains();
        if k_users == 0 {
            return Err(MleError::NoUsers);
        }
        if k_users >= nd {
            return Err(MleError::TooManyUsers { users: k_users, rf_chains: nd });
        }
        if obs.subcarriers() != comb.subcarriers() || obs.rf_chains() != nd {
            return Err(MleError::Mismatch {
                what: "observation vs combiner (subcarriers x chains)",
                expected: comb.subcarriers() * nd,
                got: obs.subcarriers() * obs.rf_chains(),
            });
        }
        region.validate()?;
        // Several starts for the first user when K ≥ 2 and its best maxima are nearly tied
        // (docs/decisions.md, "Planar Algorithm 1" and "Planar Algorithm 1: further starts on a
        // tie"): the initialisation from each, the largest J(η) wins.
        let starts: Vec<Spherical> = if k_users > 1 {
            let identity = Projector::identity(nd);
            tied_starts(self.search_ranked(ura, comb, obs, &identity, region, FIRST_USER_STARTS))
        } else {
            Vec::new()
        };
        // Each start is initialised; the sweeps run from the initialisation with the largest
        // J(η) only (docs/decisions.md, "Planar Algorithm 1, faster").
        type Init = (Vec<Spherical>, Vec<PlanarApStep>);
        let mut best: Option<Init> = None;
        for start in starts.into_iter().map(Some).chain(std::iter::once(None)) {
            if start.is_none() && best.is_some() {
                break;
            }
            let init = self.initialise(ura, comb, obs, k_users, region, start)?;
            let j = |r: &Init| r.1.last().map_or(f64::NEG_INFINITY, |s| s.log_likelihood);
            if best.as_ref().is_none_or(|b| j(&init) > j(b)) {
                best = Some(init);
            }
        }
        let (est, steps, sweeps, converged) =
            self.sweep(ura, comb, obs, region, best.expect("at least one initialisation"))?;
        let log_likelihood = steps.last().map_or(0.0, |s| s.log_likelihood);
        Ok((
            est,
            PlanarApInfo { steps, sweeps, converged, log_likelihood, seconds: t0.elapsed().as_secs_f64() },
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `within_one_step` holds inside the refinement's largest step in each coordinate and fails
    /// just beyond it in any one of them.
    #[test]
    fn one_step_reach_is_the_refinement_step() {
        let beams = (0.0157, 0.125);
        let a = Spherical::new(4.0, std::f64::consts::FRAC_PI_3, 0.1);
        let m = max_step(beams, a);
        let moved = |f: [f64; 3]| {
            Spherical::new(1.0 / (1.0 / a.range_m + f[0]), a.azimuth_rad + f[1], a.elevation_rad + f[2])
        };
        assert!(within_one_step(beams, a, a));
        assert!(within_one_step(beams, a, moved([0.9 * m[0], -0.9 * m[1], 0.9 * m[2]])));
        for i in 0..3 {
            let mut f = [0.0; 3];
            f[i] = 1.1 * m[i];
            assert!(!within_one_step(beams, a, moved(f)), "coordinate {i}");
        }
        // A 34 mm move in range at 4 m (URA-C's first sweep) is within reach.
        assert!(within_one_step(beams, a, Spherical::new(4.034, a.azimuth_rad, a.elevation_rad)));
    }

    /// A further first-user maximum is a start exactly when it trails the best by at most
    /// `START_TIE` relative: entry 67's wrong lobe (ahead by 1e-4) keeps the right one as a
    /// start, URA-C's structural lobe (behind by 1.7e-3) is not one.
    #[test]
    fn only_nearly_tied_maxima_are_further_starts() {
        let p = |d: f64| Spherical::new(d, 0.1, 0.0);
        let ranked = vec![(1.0, p(1.0)), (1.0 - 1e-4, p(2.0)), (1.0 - 1.7e-3, p(3.0))];
        assert_eq!(tied_starts(ranked), vec![p(1.0), p(2.0)]);
        let edge = vec![
            (2.0, p(1.0)),
            (2.0 * (1.0 - 0.99 * START_TIE), p(2.0)),
            (2.0 * (1.0 - 1.01 * START_TIE), p(3.0)),
        ];
        assert_eq!(tied_starts(edge), vec![p(1.0), p(2.0)]);
        assert_eq!(tied_starts(vec![(0.5, p(1.0))]), vec![p(1.0)]);
        assert!(tied_starts(Vec::new()).is_empty());
    }
    use hybrid_array::{AnalogConfig, Partition};
    use nf_channel::trial_rng;

    /// The harmonic sums of [`RingForms`] equal the direct statistic `|P⊥ā|⁻²(P⊥ā)ᴴR(P⊥ā)`
    /// with `ā_i = Σ_{s∈i} F_s ρ_{row s}` assembled per cell and projected by
    /// [`Projector::apply`], for chains of half a row (two segments per row) and of two rows
    /// (a chain spans rows), with and without a user projected out, over 72 `u_y` samples (a
    /// full [`RING_BLOCK`] and a partial one). Tolerance 1e-10 relative on
    /// the cells whose projected norm is at least 1e-3 of the unprojected one: the two
    /// evaluations differ by the rounding of `N_seg²` products (≈ 1e-15 each) amplified by at
    /// most 1e3 through the cancellation of the projection.
    #[test]
    fn ring_forms_equal_the_direct_projected_form() {
        let ura = Ura::new(16, 4, 5e-4, 5e-4).unwrap();
        let band = Band::new(300e9, 30e9, 4).unwrap();
        let users = vec![Spherical::new(0.6, 0.4, 0.15)];
        let mut rng = trial_rng(3, 0);
        for (nd, nt) in [(8usize, 2usize), (2, 4)] {
            let part = Partition::new(64, nd, nt).unwrap();
            let q = Combiner::new(&AnalogConfig::unit(part, 5e-9).unwrap(), &band);
            let cs = PlanarCoarseSearch::new(&ura, &q, &SearchParams::default()).unwrap();
            let (p, gz, rows, nseg) = (72usize, 5usize, ura.rows(), cs.segments.len());
            let seg_fft: Vec<c64> = (0..nseg * p).map(|_| complex_gaussian(&mut rng, 1.0)).collect();
            let theta: Vec<f64> = (0..gz).map(|_| 3.0 * complex_gaussian(&mut rng, 1.0).re).collect();
            let mut rowphase = vec![c64::new(0.0, 0.0); rows * gz];
            for r in 0..rows {
                for g in 0..gz {
                    rowphase[r * gz + g] = c64::from_polar(1.0, theta[g] * r as f64);
                }
            }
            let x = Mat::<c64>::from_fn(nd, 3 * nd, |_, _| complex_gaussian(&mut rng, 1.0));
            let r_m = &x * x.adjoint();
            for proj in [Projector::identity(nd), planar_projector(&ura, &q, &users).unwrap()] {
                let mut terms = PairTerms::default();
                pair_terms(&cs.segments, &r_m, &proj, 1, &mut terms);
                let seg_re: Vec<f64> = seg_fft.iter().map(|v| v.re).collect();
                let seg_im: Vec<f64> = seg_fft.iter().map(|v| v.im).collect();
                let mut stat = vec![f64::NAN; p * gz];
                let (mut harmonics, mut column) =
                    (vec![0.0; rows * 6 * RING_BLOCK], vec![0.0; 3 * RING_BLOCK]);
                nf_channel::simd::arch().dispatch(RingForms {
                    terms: &terms,
                    seg_re: &seg_re,
                    seg_im: &seg_im,
                    p,
                    rowphase: &rowphase,
                    gz,
                    harmonics: &mut harmonics,
                    column: &mut column,
                    stat: &mut stat,
                });
                let mut checked = 0;
                for pp in 0..p {
                    for g in 0..gz {
                        let mut a = vec![c64::new(0.0, 0.0); nd];
                        for (si, s) in cs.segments.iter().enumerate() {
                            a[s.chain] += seg_fft[si * p + pp] * rowphase[s.row * gz + g];
                        }
                        let n0: f64 = a.iter().map(|v| v.norm_sqr()).sum();
                        proj.apply(1, &mut a);
                        let n: f64 = a.iter().map(|v| v.norm_sqr()).sum();
                        let mut ra = vec![c64::new(0.0, 0.0); nd];
                        matvec(&r_m, &a, &mut ra);
                        let direct = dot(&a, &ra).re / n;
                        if n >= 1e-3 * n0 {
                            let got = stat[pp * gz + g];
                            assert!(
                                (got - direct).abs() <= 1e-10 * direct,
                                "nd {nd} rank {}: {got} vs {direct}",
                                proj.rank()
                            );
                            checked += 1;
                        }
                    }
                }
                assert!(checked >= p * gz * 9 / 10, "{checked} of {} cells checked", p * gz);
            }
        }
    }
}
