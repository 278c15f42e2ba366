//! Steering vectors of docs/model.md §3 and their exact derivatives.
//!
//! `s_{m,k,n} = α_{m,k} exp(−j v_{m,k,n})`, `v_{m,k,n} = 2π f_m d_{k,n} / c`,
//! `α_{m,k} = c / (4π f_m d_k)`. For accuracy the phase is split as
//! `exp(−j2π f_m d_k / c) · exp(−j2π f_m (d_{k,n} − d_k) / c)`: the first factor is common to
//! the whole array, the second is computed from the cancellation-free excess distance.
//!
//! The distance and derivative loops of [`UserGeometry`] are pulp operations dispatched through
//! [`crate::simd::arch`] (the widest instruction set unless `NFLOC_SIMD` forces one; see
//! [`crate::simd`]); plain IEEE operations and explicit `mul_add`, so every choice gives the same
//! bits on both branches of the distance kernel (tested in `tests/isa.rs`).

#![allow(non_snake_case)]

use std::f64::consts::PI;

use faer::{Col, c64};

use crate::{Cartesian, Polar, SPEED_OF_LIGHT_M_PER_S, Ula};

/// Which range derivative [`UserGeometry::update_for`] computes (besides `∂d_{k,n}/∂θ_k`,
/// always): `∂d_{k,n}/∂d_k = (d_k − r_n sin θ_k)/d_{k,n}` or its curvature part
/// (docs/model.md §3, §7 numerics). A kernel that reads only one need not pay the other's division.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RangeDerivative {
    /// `∂d_{k,n}/∂d_k` only ([`UserGeometry::ddist_drange`]).
    Full,
    /// Its curvature part `∂d_{k,n}/∂d_k − 1` only ([`UserGeometry::ddist_drange_curvature`]).
    Curvature,
    /// Both.
    Both,
}

impl RangeDerivative {
    /// Whether derivatives computed as `self` include those `want` asks for.
    pub fn includes(self, want: RangeDerivative) -> bool {
        self == RangeDerivative::Both || self == want
    }
}

/// Per-element geometry of one user, precomputed once and reused for every subcarrier.
///
/// All slices have length `N`. Buffers are reused by [`UserGeometry::update`], so a map over many
/// candidate positions allocates nothing per point.
#[derive(Debug, Clone, Default)]
pub struct UserGeometry {
    user: Option<Polar>,
    /// Which derivative arrays describe `user` (`None`: only the distances).
    derivatives: Option<RangeDerivative>,
    /// `d_{k,n}`, metres.
    pub dist_m: Vec<f64>,
    /// `d_{k,n} − d_k` (cancellation-free, docs/model.md §7), metres.
    pub excess_m: Vec<f64>,
    /// `∂d_{k,n}/∂d_k = (d_k − r_n sin θ_k)/d_{k,n}` (dimensionless).
    pub ddist_drange: Vec<f64>,
    /// `∂d_{k,n}/∂d_k − 1`, the wavefront-curvature part, computed without cancellation as
    /// `−r_n (r_n + sin θ_k (d_{k,n} − d_k)) / (d_{k,n} (d_{k,n} + d_k))`.
    pub ddist_drange_curvature: Vec<f64>,
    /// `∂d_{k,n}/∂θ_k = −d_k r_n cos θ_k / d_{k,n}`, metres per radian.
    pub ddist_dangle_m: Vec<f64>,
}

impl UserGeometry {
    /// Geometry of `user` seen from `ula`.
    pub fn new(ula: &Ula, user: Polar) -> Self {
        let mut g = Self::default();
        g.update(ula, user);
        g
    }

    /// Recomputes the geometry for `user`, reusing the buffers: distances, excesses and every
    /// derivative array.
    pub fn update(&mut self, ula: &Ula, user: Polar) {
        self.update_for(ula, user, RangeDerivative::Both);
    }

    /// [`UserGeometry::update`] with only the range derivative `range` (and the angle
    /// derivative): the other range array is left stale. Each array computed holds the same
    /// bits as after [`UserGeometry::update`].
    pub fn update_for(&mut self, ula: &Ula, user: Polar, range: RangeDerivative) {
        let n = ula.elements();
        for v in [
            &mut self.dist_m,
            &mut self.excess_m,
            &mut self.ddist_drange,
            &mut self.ddist_drange_curvature,
            &mut self.ddist_dangle_m,
        ] {
            v.resize(n, 0.0);
        }
        self.update_distances(ula, user);
        let (s, c) = user.angle_rad.sin_cos();
        crate::simd::arch().dispatch(Derivatives {
            d: user.range_m,
            s,
            c,
            spacing: ula.spacing_m(),
            dist: &self.dist_m,
            excess: &self.excess_m,
            drange: (range != RangeDerivative::Curvature).then_some(&mut self.ddist_drange[..]),
            curvature: (range != RangeDerivative::Full).then_some(&mut self.ddist_drange_curvature[..]),
            dangle: &mut self.ddist_dangle_m,
        });
        self.user = Some(user);
        self.derivatives = Some(range);
    }

    /// Recomputes only `dist_m` and `excess_m` (what a steering vector needs); the derivative
    /// arrays are marked stale until the next [`UserGeometry::update`].
    pub fn update_distances(&mut self, ula: &Ula, user: Polar) {
        let n = ula.elements();
        self.dist_m.resize(n, 0.0);
        self.excess_m.resize(n, 0.0);
        let (s, c) = user.angle_rad.sin_cos();
        crate::simd::arch().dispatch(Distances {
            d: user.range_m,
            s,
            c,
            spacing: ula.spacing_m(),
            dist: &mut self.dist_m,
            excess: &mut self.excess_m,
        });
        self.user = Some(user);
        self.derivatives = None;
    }

    /// Sizes every buffer to `n` elements (for the planar kernel of `crate::planar`).
    pub(crate) fn resize_buffers(&mut self, n: usize, _derivatives: bool) {
        for v in [
            &mut self.dist_m,
            &mut self.excess_m,
            &mut self.ddist_drange,
            &mut self.ddist_drange_curvature,
            &mut self.ddist_dangle_m,
        ] {
            v.resize(n, 0.0);
        }
    }

    /// Records the user the buffers now describe (for the planar kernel of `crate::planar`).
    pub(crate) fn set_user(&mut self, user: Polar, derivatives: bool) {
        self.user = Some(user);
        self.derivatives = derivatives.then_some(RangeDerivative::Both);
    }

    /// Whether the derivative arrays (at least one range array and the angle array) describe
    /// the current user.
    pub fn has_derivatives(&self) -> bool {
        self.derivatives.is_some()
    }

    /// Whether the range derivative `range` (and the angle derivative) describe the current user.
    pub fn has_range_derivative(&self, range: RangeDerivative) -> bool {
        self.derivatives.is_some_and(|d| d.includes(range))
    }

    /// The user this geometry describes.
    ///
    /// # Panics
    /// If the geometry was default-constructed and never updated.
    #[track_caller]
    pub fn user(&self) -> Polar {
        self.user.expect("UserGeometry used before update()")
    }

    /// Number of elements.
    pub fn elements(&self) -> usize {
        self.dist_m.len()
    }
}

/// Path gain `α_{m,k} = c / (4π f_m d_k)` (docs/model.md §3), one for the whole array.
pub fn path_gain(freq_hz: f64, range_m: f64) -> f64 {
    SPEED_OF_LIGHT_M_PER_S / (4.0 * PI * freq_hz * range_m)
}

/// Wavenumber `2π f / c`, rad/m.
pub fn wavenumber(freq_hz: f64) -> f64 {
    2.0 * PI * freq_hz / SPEED_OF_LIGHT_M_PER_S
}

/// The common phase factor `exp(−j 2π f_m d_k / c)` of a user's steering vector.
pub fn common_phase(freq_hz: f64, range_m: f64) -> c64 {
    let (s, c) = (wavenumber(freq_hz) * range_m).sin_cos();
    c64::new(c, -s)
}

/// Steering vector `s_{m,k}` (docs/model.md §3), length `N`.
pub fn steering(geom: &UserGeometry, freq_hz: f64) -> Col<c64> {
    let u = geom.user();
    let scale = common_phase(freq_hz, u.range_m) * path_gain(freq_hz, u.range_m);
    let kw = wavenumber(freq_hz);
    Col::from_fn(geom.elements(), |n| {
        let (s, c) = (kw * geom.excess_m[n]).sin_cos();
        scale * c64::new(c, -s)
    })
}

/// Steering vector and its exact polar derivatives `(s, ∂s/∂d, ∂s/∂θ)` (docs/model.md §3):
/// `∂s/∂d = s·(−1/d − j(2πf/c) ∂d_{k,n}/∂d)`, `∂s/∂θ = s·(−j(2πf/c) ∂d_{k,n}/∂θ)`.
pub fn steering_polar_derivatives(geom: &UserGeometry, freq_hz: f64) -> [Col<c64>; 3] {
    let s = steering(geom, freq_hz);
    let d = geom.user().range_m;
    let kw = wavenumber(freq_hz);
    let ds_dd = Col::from_fn(s.nrows(), |n| s[n] * c64::new(-1.0 / d, -kw * geom.ddist_drange[n]));
    let ds_dt = Col::from_fn(s.nrows(), |n| s[n] * c64::new(0.0, -kw * geom.ddist_dangle_m[n]));
    [s, ds_dd, ds_dt]
}

/// Steering vector and its Cartesian derivatives `(s, ∂s/∂x, ∂s/∂y)` by the chain rule
/// `∂/∂x = cos θ ∂/∂d − (sin θ/d) ∂/∂θ`, `∂/∂y = sin θ ∂/∂d + (cos θ/d) ∂/∂θ` (docs/model.md §3).
pub fn steering_cartesian_derivatives(geom: &UserGeometry, freq_hz: f64) -> [Col<c64>; 3] {
    let [s, sd, st] = steering_polar_derivatives(geom, freq_hz);
    let J = geom.user().jacobian_polar_wrt_cartesian();
    let dx = Col::from_fn(s.nrows(), |n| sd[n] * J[0][0] + st[n] * J[1][0]);
    let dy = Col::from_fn(s.nrows(), |n| sd[n] * J[0][1] + st[n] * J[1][1]);
    [s, dx, dy]
}

/// Steering vector of a Cartesian position (convenience for finite-difference checks).
pub fn steering_at(ula: &Ula, p: Cartesian, freq_hz: f64) -> Col<c64> {
    steering(&UserGeometry::new(ula, p.to_polar()), freq_hz)
}

/// The loop of [`UserGeometry::update_distances`] as a pulp operation, compiled for the
/// run-time-selected instruction set (vector `sqrt` and division).
struct Distances<'a> {
    d: f64,
    s: f64,
    c: f64,
    spacing: f64,
    dist: &'a mut [f64],
    excess: &'a mut [f64],
}

impl pulp::WithSimd for Distances<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        let Distances { d, s, c, spacing, dist, excess } = self;
        // e_n = d_n − d = d(√(1+u) − 1), u = r(r − 2d sinθ)/d². Where every |u| ≤ 1/16 (d at
        // least ≈ 4× the aperture) the binomial series of (√(1+u) − 1)/u, truncated after
        // u¹² (remainder < 3·10⁻¹⁸ relative), replaces the square root and the division: 13
        // fused multiply-adds instead of ~17 cycles of dependent sqrt + div per vector.
        let aperture = dist.len().saturating_sub(1) as f64 * spacing;
        // (The index goes through i32, whose conversion to f64 vectorises; usize's does not.)
        if aperture * (aperture + 2.0 * d) <= d * d / 16.0 && i32::try_from(dist.len()).is_ok() {
            let inv_d = 1.0 / d;
            for (i, (dn, en)) in dist.iter_mut().zip(excess.iter_mut()).enumerate() {
                let r = f64::from(i as i32) * spacing; // = n·Δ exactly, as Ula::position_m
                let x = r * (r - 2.0 * d * s);
                let u = x * inv_d * inv_d;
                let mut g: f64 = SQRT1P_SERIES[12];
                for &ck in SQRT1P_SERIES[..12].iter().rev() {
                    g = g.mul_add(u, ck);
                }
                let e = x * inv_d * g;
                (*dn, *en) = (d + e, e);
            }
            return;
        }
        for (i, (dn, en)) in dist.iter_mut().zip(excess.iter_mut()).enumerate() {
            // r_n = n·Δ exactly as Ula::position_m computes it.
            let r = i as f64 * spacing;
            // Plain sqrt: lengths here are metres, far from overflow, and hypot's scaling costs 4×.
            let (a, b) = (d - r * s, r * c);
            let v = (a * a + b * b).sqrt();
            *dn = v;
            *en = r * (r - 2.0 * d * s) / (v + d);
        }
    }
}

/// The derivative loop of [`UserGeometry::update`] (from the distances and excesses), as a pulp
/// operation so that it vectorises for the instruction set found at run time.
struct Derivatives<'a> {
    d: f64,
    s: f64,
    c: f64,
    spacing: f64,
    dist: &'a [f64],
    excess: &'a [f64],
    /// `None`: not computed (see [`RangeDerivative`]).
    drange: Option<&'a mut [f64]>,
    curvature: Option<&'a mut [f64]>,
    dangle: &'a mut [f64],
}

impl pulp::WithSimd for Derivatives<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        let Derivatives { d, s, c, spacing, dist, excess, drange, curvature, dangle } = self;
        // One loop per choice of range arrays (each output the same expression in every loop,
        // so the same bits whichever arrays are asked for).
        let de = dist.iter().zip(excess);
        match (drange, curvature) {
            (Some(drange), Some(curvature)) => {
                let outs = drange.iter_mut().zip(curvature.iter_mut()).zip(dangle.iter_mut());
                for (i, (((dr, cu), da), (&dn, &e))) in outs.zip(de).enumerate() {
                    let r = i as f64 * spacing; // r_n = n·Δ exactly, as Ula::position_m
                    *dr = (d - r * s) / dn;
                    *cu = -r * (r + s * e) / (dn * (dn + d));
                    *da = -d * r * c / dn;
                }
            }
            (Some(drange), None) => {
                for (i, ((dr, da), (&dn, _))) in drange.iter_mut().zip(dangle.iter_mut()).zip(de).enumerate()
                {
                    let r = i as f64 * spacing;
                    *dr = (d - r * s) / dn;
                    *da = -d * r * c / dn;
                }
            }
            (None, Some(curvature)) => {
                let outs = curvature.iter_mut().zip(dangle.iter_mut());
                for (i, ((cu, da), (&dn, &e))) in outs.zip(de).enumerate() {
                    let r = i as f64 * spacing;
                    *cu = -r * (r + s * e) / (dn * (dn + d));
                    *da = -d * r * c / dn;
                }
            }
            (None, None) => {
                for (i, (da, &dn)) in dangle.iter_mut().zip(dist).enumerate() {
                    let r = i as f64 * spacing;
                    *da = -d * r * c / dn;
                }
            }
        }
    }
}

/// `(√(1+u) − 1)/u = Σ_k binom(1/2, k+1) uᵏ`, `k = 0..=12` (exact binary fractions).
pub(crate) const SQRT1P_SERIES: [f64; 13] = [
    1.0 / 2.0,
    -1.0 / 8.0,
    1.0 / 16.0,
    -5.0 / 128.0,
    7.0 / 256.0,
    -21.0 / 1024.0,
    33.0 / 2048.0,
    -429.0 / 32768.0,
    715.0 / 65536.0,
    -2431.0 / 262144.0,
    4199.0 / 524288.0,
    -29393.0 / 4194304.0,
    52003.0 / 8388608.0,
];

#[cfg(test)]
mod tests {
    use super::*;

    /// [`UserGeometry::update_for`] computes each array it is asked for with the bits of
    /// [`UserGeometry::update`], on both branches of the distance kernel and with lengths that are
    /// and are not multiples of the vector widths, and records which range array it computed.
    #[test]
    fn update_for_matches_update_bit_for_bit() {
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<u64>>();
        for n in [5usize, 64, 256] {
            let ula = Ula::new(n, 5e-4).unwrap();
            for user in [Polar::new(0.6, -0.4), Polar::new(8.0, 0.7)] {
                let all = UserGeometry::new(&ula, user);
                assert!(all.has_range_derivative(RangeDerivative::Full));
                assert!(all.has_range_derivative(RangeDerivative::Curvature));
                for range in [RangeDerivative::Full, RangeDerivative::Curvature, RangeDerivative::Both] {
                    let mut g = UserGeometry::default();
                    g.update_for(&ula, user, range);
                    assert_eq!(bits(&g.dist_m), bits(&all.dist_m));
                    assert_eq!(bits(&g.excess_m), bits(&all.excess_m));
                    assert_eq!(bits(&g.ddist_dangle_m), bits(&all.ddist_dangle_m));
                    if range.includes(RangeDerivative::Full) {
                        assert_eq!(bits(&g.ddist_drange), bits(&all.ddist_drange));
                    }
                    if range.includes(RangeDerivative::Curvature) {
                        assert_eq!(bits(&g.ddist_drange_curvature), bits(&all.ddist_drange_curvature));
                    }
                    for want in [RangeDerivative::Full, RangeDerivative::Curvature] {
                        assert_eq!(g.has_range_derivative(want), range.includes(want), "{range:?}");
                    }
                    g.update_distances(&ula, user);
                    assert!(!g.has_derivatives() && !g.has_range_derivative(RangeDerivative::Full));
                }
            }
        }
    }

    /// `update_distances` (series branch where `u ≤ 1/16`, square root elsewhere) against the
    /// cancellation-free closed forms of `geometry` (hypot, then `(r² − 2dr sin θ)/(d_n + d)`),
    /// both sides of the switch, over ranges and angles: `|Δe| ≤ 4 ulp(|e|) + 2⁻⁵²·10⁻³ m` and
    /// `|Δd| ≤ 2 ulp(d)`.
    #[test]
    fn distances_match_closed_form_on_both_branches() {
        use crate::geometry::{element_distance_excess_m, element_distance_m};
        let ula = Ula::new(256, 5e-4).unwrap();
        let aperture = ula.aperture_m();
        // The series branch starts where A(A + 2d) = d²/16: d = A(16 + √272) ≈ 4.14 m here.
        let switch = aperture * (16.0 + 272f64.sqrt());
        let mut fast = UserGeometry::default();
        for &d in &[0.5, 1.0, 3.9, switch - 1e-9, switch + 1e-9, 4.2, 6.0, 8.0, 12.5, 40.0, 300.0] {
            for j in 0..=32 {
                let user = Polar::new(d, std::f64::consts::PI * j as f64 / 32.0);
                fast.update_distances(&ula, user);
                for n in 0..256 {
                    let r = ula.position_m(n);
                    let d0 = element_distance_m(user, r);
                    let e0 = element_distance_excess_m(user, r, d0);
                    let e = fast.excess_m[n];
                    let tol = 4.0 * f64::EPSILON * e0.abs() + f64::EPSILON * 1e-3;
                    // Asserted per element (no max fold, which would drop a NaN).
                    assert!((e - e0).abs() <= tol, "excess at {user:?}, {n}: {e:e} vs {e0:e} m");
                    let dn = fast.dist_m[n];
                    assert!((dn - d0).abs() <= 2.0 * f64::EPSILON * d0, "d_n at {user:?}, {n}");
                }
            }
        }
    }
}
