//! Planar arrays and 3-D user positions (docs/model.md §10): the uniform rectangular array (URA)
//! in the Y–Z plane, users at `(d, θ, φ)`, exact element distances by the cancellation-free
//! excess, their exact derivatives in `(d, θ, φ)`, the 3-D curvature-only range term, the
//! steering vectors and their derivatives in `(d, θ, φ)` and `(x, y, z)`, and a validated
//! planar scenario.
//!
//! The linear array is the `rows = 1` case: with `z_n = 0` and `φ = 0` every array computed here
//! is bit-identical to the one [`UserGeometry`] computes for the same [`Ula`] (the expressions
//! are the 2-D ones with the `z` and `φ` terms added so that they vanish exactly; tested on both
//! branches of the distance kernel, docs/decisions.md entry 46).

#![allow(non_snake_case)]

use faer::{Col, c64};

use crate::geometry::{finite, positive_finite};
use crate::signal::{Snr, noise_variances};
use crate::steering::{steering, steering_polar_derivatives, wavenumber};
use crate::{Band, ChannelError, Polar, Scenario, Ula, UserGeometry};

/// A uniform rectangular array in the Y–Z plane (docs/model.md §10): `N_y` elements per row
/// along Y spaced `Δ_y`, `N_z` rows along Z spaced `Δ_z`; element `(p, q)` at `(0, pΔ_y, qΔ_z)`
/// has the linear index `n = q·N_y + p` (Y fastest). Element 0 is the reference point, at the
/// origin. `N_z = 1` is the [`Ula`] of docs/model.md §1.
///
/// ```
/// use nf_channel::Ura;
/// let ura = Ura::new(128, 8, 5e-4, 5e-4).unwrap(); // URA-C
/// assert_eq!(ura.elements(), 1024);
/// assert_eq!(ura.position_m(130), (2.0 * 5e-4, 5e-4)); // p = 2, q = 1
/// // Diagonal aperture, d_F = 2 D² / λ_c ≈ 8.1 m at 300 GHz.
/// assert!((ura.fraunhofer_distance_m(300e9) - 8.1).abs() < 0.05);
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ura {
    per_row: usize,
    rows: usize,
    spacing_y_m: f64,
    spacing_z_m: f64,
}

impl Ura {
    /// `per_row ≥ 1` elements per row spaced `spacing_y_m > 0` metres, `rows ≥ 1` rows spaced
    /// `spacing_z_m > 0` metres, with `N = per_row · rows` representable.
    pub fn new(
        per_row: usize,
        rows: usize,
        spacing_y_m: f64,
        spacing_z_m: f64,
    ) -> Result<Self, ChannelError> {
        if per_row < 1 {
            return Err(ChannelError::CountTooSmall { name: "array.elements", min: 1, value: per_row });
        }
        if rows < 1 {
            return Err(ChannelError::CountTooSmall { name: "array.rows", min: 1, value: rows });
        }
        positive_finite("array.spacing_m", spacing_y_m)?;
        positive_finite("array.row_spacing_m", spacing_z_m)?;
        if per_row.checked_mul(rows).is_none() {
            return Err(ChannelError::ArrayTooLarge { per_row, rows });
        }
        Ok(Self { per_row, rows, spacing_y_m, spacing_z_m })
    }

    /// The one-row array of `ula` (`Δ_z = Δ_y`, which no number depends on).
    pub fn from_ula(ula: &Ula) -> Self {
        Self { per_row: ula.elements(), rows: 1, spacing_y_m: ula.spacing_m(), spacing_z_m: ula.spacing_m() }
    }

    /// The linear array of the first row (`N_y` elements, `Δ_y`): the whole array when
    /// `rows = 1`.
    pub fn row(&self) -> Ula {
        Ula::new(self.per_row, self.spacing_y_m).expect("validated at construction")
    }

    /// Number of elements `N = N_y N_z`.
    pub fn elements(&self) -> usize {
        self.per_row * self.rows
    }

    /// Elements per row `N_y`.
    pub fn per_row(&self) -> usize {
        self.per_row
    }

    /// Number of rows `N_z`.
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Spacing along Y, `Δ_y`, metres.
    pub fn spacing_y_m(&self) -> f64 {
        self.spacing_y_m
    }

    /// Spacing along Z, `Δ_z`, metres.
    pub fn spacing_z_m(&self) -> f64 {
        self.spacing_z_m
    }

    /// Whether the elevation is a parameter (`N_z ≥ 2`, docs/model.md §10).
    pub fn is_planar(&self) -> bool {
        self.rows >= 2
    }

    /// Parameters per user: 3 when `N_z ≥ 2`, 2 when `N_z = 1` (docs/model.md §10).
    pub fn params_per_user(&self) -> usize {
        if self.is_planar() { 3 } else { 2 }
    }

    /// `(y_n, z_n) = (pΔ_y, qΔ_z)` of element `n = q·N_y + p`, metres.
    pub fn position_m(&self, n: usize) -> (f64, f64) {
        let (p, q) = (n % self.per_row, n / self.per_row);
        (p as f64 * self.spacing_y_m, q as f64 * self.spacing_z_m)
    }

    /// The diagonal aperture `D = sqrt(((N_y − 1)Δ_y)² + ((N_z − 1)Δ_z)²)`, metres; exactly
    /// [`Ula::aperture_m`] of the row when `rows = 1`.
    pub fn aperture_m(&self) -> f64 {
        let ay = (self.per_row - 1) as f64 * self.spacing_y_m;
        if self.rows == 1 {
            return ay;
        }
        ay.hypot((self.rows - 1) as f64 * self.spacing_z_m)
    }

    /// Fraunhofer distance `d_F = 2 D² / λ_c` with the diagonal aperture, metres.
    pub fn fraunhofer_distance_m(&self, carrier_hz: f64) -> f64 {
        let d = self.aperture_m();
        2.0 * d * d * carrier_hz / crate::SPEED_OF_LIGHT_M_PER_S
    }
}

/// A 3-D user position about element 0 (docs/model.md §10): range `d`, azimuth `θ` from +X
/// towards +Y (as in docs/model.md §1) and elevation `φ` towards +Z,
/// `p = d (cos φ cos θ, cos φ sin θ, sin φ)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Spherical {
    /// Range `d_k` to element 0, metres.
    pub range_m: f64,
    /// Azimuth `θ_k` from broadside (+X) towards +Y, radians.
    pub azimuth_rad: f64,
    /// Elevation `φ_k` towards +Z, radians.
    pub elevation_rad: f64,
}

/// A 3-D position in Cartesian coordinates, metres (array in the Y–Z plane, broadside along +X).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cartesian3 {
    /// X (distance in front of the array), metres.
    pub x_m: f64,
    /// Y (along the rows), metres.
    pub y_m: f64,
    /// Z (across the rows), metres.
    pub z_m: f64,
}

impl Spherical {
    /// A position (not validated; see [`Spherical::validate`]).
    pub const fn new(range_m: f64, azimuth_rad: f64, elevation_rad: f64) -> Self {
        Self { range_m, azimuth_rad, elevation_rad }
    }

    /// The in-plane position `(d, θ)` with `φ = 0` dropped: the [`Polar`] of the linear model.
    pub fn azimuthal(self) -> Polar {
        Polar::new(self.range_m, self.azimuth_rad)
    }

    /// `(d, θ, 0)`.
    pub fn from_polar(p: Polar) -> Self {
        Self::new(p.range_m, p.angle_rad, 0.0)
    }

    /// `p = d (cos φ cos θ, cos φ sin θ, sin φ)` (docs/model.md §10).
    pub fn to_cartesian(self) -> Cartesian3 {
        let (st, ct) = self.azimuth_rad.sin_cos();
        let (sp, cp) = self.elevation_rad.sin_cos();
        let d = self.range_m;
        Cartesian3 { x_m: d * cp * ct, y_m: d * cp * st, z_m: d * sp }
    }

    /// `G = ∂p/∂η` (rows x, y, z; columns d, θ, φ):
    /// `[[cφcθ, −d cφsθ, −d sφcθ], [cφsθ, d cφcθ, −d sφsθ], [sφ, 0, d cφ]]`.
    pub fn jacobian_cartesian_wrt_spherical(self) -> [[f64; 3]; 3] {
        let (st, ct) = self.azimuth_rad.sin_cos();
        let (sp, cp) = self.elevation_rad.sin_cos();
        let d = self.range_m;
        [[cp * ct, -d * cp * st, -d * sp * ct], [cp * st, d * cp * ct, -d * sp * st], [sp, 0.0, d * cp]]
    }

    /// `J = ∂η/∂p` (rows d, θ, φ; columns x, y, z), docs/model.md §10: `∂d/∂p = p/d`,
    /// `∂θ/∂p = (−y, x, 0)/(x² + y²)`, `∂φ/∂p = (−xz, −yz, x² + y²)/(d² sqrt(x² + y²))`, here in
    /// the angles: `[[cφcθ, cφsθ, sφ], [−sθ/(d cφ), cθ/(d cφ), 0], [−sφcθ/d, −sφsθ/d, cφ/d]]`.
    pub fn jacobian_spherical_wrt_cartesian(self) -> [[f64; 3]; 3] {
        let (st, ct) = self.azimuth_rad.sin_cos();
        let (sp, cp) = self.elevation_rad.sin_cos();
        let d = self.range_m;
        [[cp * ct, cp * st, sp], [-st / (d * cp), ct / (d * cp), 0.0], [-sp * ct / d, -sp * st / d, cp / d]]
    }

    /// Checks that user `user` is a valid position for `ura`: finite, `d > 0`, `|θ| < π/2`,
    /// `|φ| < π/2`, `φ = 0` when `rows = 1`, and farther than `1e-9·max(d, D)` metres from every
    /// element (docs/model.md §10).
    pub fn validate(self, user: usize, ura: &Ura) -> Result<(), ChannelError> {
        finite("users.range_m", self.range_m)?;
        finite("users.angle_rad", self.azimuth_rad)?;
        finite("users.elevation_rad", self.elevation_rad)?;
        let half = std::f64::consts::FRAC_PI_2;
        if !(self.range_m > 0.0 && self.azimuth_rad.abs() < half) {
            return Err(ChannelError::UserNotInFront {
                user,
                range_m: self.range_m,
                angle_rad: self.azimuth_rad,
            });
        }
        if self.elevation_rad.abs() >= half {
            return Err(ChannelError::ElevationOutOfRange { user, elevation_rad: self.elevation_rad });
        }
        if !ura.is_planar() && self.elevation_rad != 0.0 {
            return Err(ChannelError::ElevationWithoutRows { user, elevation_rad: self.elevation_rad });
        }
        let tol = 1e-9 * self.range_m.max(ura.aperture_m());
        let (element, distance_m) = (0..ura.elements())
            .map(|n| {
                let (y, z) = ura.position_m(n);
                (n, planar_element_distance_m(self, y, z))
            })
            .fold((0, f64::INFINITY), |best, cur| if cur.1 < best.1 { cur } else { best });
        if distance_m <= tol {
            return Err(ChannelError::UserOnElement { user, element, distance_m });
        }
        Ok(())
    }
}

impl Cartesian3 {
    /// A position.
    pub const fn new(x_m: f64, y_m: f64, z_m: f64) -> Self {
        Self { x_m, y_m, z_m }
    }

    /// `d = |p|`, `θ = atan2(y, x)`, `φ = atan2(z, sqrt(x² + y²))` (docs/model.md §10).
    pub fn to_spherical(self) -> Spherical {
        let rho = self.x_m.hypot(self.y_m);
        Spherical {
            range_m: rho.hypot(self.z_m),
            azimuth_rad: self.y_m.atan2(self.x_m),
            elevation_rad: self.z_m.atan2(rho),
        }
    }

    /// Euclidean distance to `other`, metres.
    pub fn distance_m(self, other: Cartesian3) -> f64 {
        (self.x_m - other.x_m).hypot(self.y_m - other.y_m).hypot(self.z_m - other.z_m)
    }
}

/// The direction cosines used by every planar kernel: `(cos φ sin θ, cos φ cos θ, sin φ, cos φ,
/// sin θ)`. With `φ = 0` the first two are exactly `sin θ` and `cos θ`.
#[inline(always)]
fn directions(user: Spherical) -> (f64, f64, f64, f64, f64) {
    let (st, ct) = user.azimuth_rad.sin_cos();
    let (sp, cp) = user.elevation_rad.sin_cos();
    (cp * st, cp * ct, sp, cp, st)
}

/// `ρ² − 2d u_n` evaluated as `y(y − 2d cφsθ) + z(z − 2d sφ)`, the `z` term only off row 0
/// (docs/decisions.md entry 46): on row 0 it is the 2-D `r(r − 2d sin θ)` to the bit.
#[inline(always)]
fn excess_numerator(d: f64, y: f64, z: f64, row0: bool, cs: f64, sp: f64) -> f64 {
    let a = y * (y - 2.0 * d * cs);
    if row0 { a } else { a + z * (z - 2.0 * d * sp) }
}

/// The exact element distance `d_{k,n} = sqrt(d² + y_n² + z_n² − 2d u_n)` (docs/model.md §10),
/// metres, formed without cancellation as `sqrt((d − u)² + |e_n × p̂|²)`; with `z = φ = 0` it is
/// the 2-D `sqrt((d − r sin θ)² + (r cos θ)²)` to the bit.
pub fn planar_element_distance_m(user: Spherical, y: f64, z: f64) -> f64 {
    let (cs, cc, sp, _, _) = directions(user);
    let d = user.range_m;
    let a = d - (y * cs + z * sp);
    let (t1, t2, b) = (y * sp - z * cs, z * cc, y * cc);
    (a * a + (b * b + (t1 * t1 + t2 * t2))).sqrt()
}

/// `d_{k,n} − d_k = (y_n² + z_n² − 2d u_n)/(d_{k,n} + d)` without cancellation
/// (docs/model.md §10 numerics), metres; `dist_m` is `d_{k,n}`.
pub fn planar_element_distance_excess_m(user: Spherical, y: f64, z: f64, dist_m: f64) -> f64 {
    let (cs, _, sp, _, _) = directions(user);
    let d = user.range_m;
    excess_numerator(d, y, z, z == 0.0, cs, sp) / (dist_m + d)
}

/// The distance loop of [`PlanarGeometry`] (`d_{k,n}` and `d_{k,n} − d`, row by row) as a pulp
/// operation, compiled for the run-time-selected instruction set: the series branch's fused
/// multiply-adds are instructions there, not calls to the library `fma`, with the same bits
/// (both round once).
struct PlanarDistances<'a> {
    d: f64,
    cs: f64,
    cc: f64,
    sp: f64,
    per_row: usize,
    spacing: (f64, f64),
    series: bool,
    dist: &'a mut [f64],
    excess: &'a mut [f64],
}

impl pulp::WithSimd for PlanarDistances<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        let PlanarDistances { d, cs, cc, sp, per_row, spacing: (dy, dz), series, dist, excess } = self;
        let inv_d = 1.0 / d;
        let rows = dist.chunks_mut(per_row).zip(excess.chunks_mut(per_row));
        for (q, (dist, excess)) in rows.enumerate() {
            let z = q as f64 * dz;
            for (p, (dn, en)) in dist.iter_mut().zip(excess.iter_mut()).enumerate() {
                let y = p as f64 * dy;
                let x = excess_numerator(d, y, z, q == 0, cs, sp);
                if series {
                    let u = x * inv_d * inv_d;
                    let mut g: f64 = crate::steering::SQRT1P_SERIES[12];
                    for &ck in crate::steering::SQRT1P_SERIES[..12].iter().rev() {
                        g = g.mul_add(u, ck);
                    }
                    let e = x * inv_d * g;
                    (*dn, *en) = (d + e, e);
                } else {
                    let un = if q == 0 { y * cs } else { y * cs + z * sp };
                    let (am, b, t1, t2) = (d - un, y * cc, y * sp - z * cs, z * cc);
                    let v = (am * am + (b * b + (t1 * t1 + t2 * t2))).sqrt();
                    (*dn, *en) = (v, x / (v + d));
                }
            }
        }
    }
}

/// Per-element geometry of one user seen from a [`Ura`] (docs/model.md §10), held as two
/// [`UserGeometry`] views that share the distances: [`PlanarGeometry::azimuth_view`] carries
/// `∂d_{k,n}/∂d`, its curvature part and `∂d_{k,n}/∂θ`; [`PlanarGeometry::elevation_view`]
/// carries `∂d_{k,n}/∂φ` in its angle slot. The views let every kernel written for the linear
/// array (steering vectors, the fused combined-steering kernel) run on the planar one.
#[derive(Debug, Clone, Default)]
pub struct PlanarGeometry {
    user: Option<Spherical>,
    azimuth: UserGeometry,
    elevation: UserGeometry,
}

impl PlanarGeometry {
    /// Geometry of `user` seen from `ura`, with derivatives.
    pub fn new(ura: &Ura, user: Spherical) -> Self {
        let mut g = Self::default();
        g.update(ura, user);
        g
    }

    /// Recomputes distances, excesses and every derivative for `user`, reusing the buffers.
    pub fn update(&mut self, ura: &Ura, user: Spherical) {
        self.compute(ura, user, true);
    }

    /// Recomputes only the distances and excesses; the derivative arrays are marked stale.
    pub fn update_distances(&mut self, ura: &Ura, user: Spherical) {
        self.compute(ura, user, false);
    }

    fn compute(&mut self, ura: &Ura, user: Spherical, derivatives: bool) {
        let n = ura.elements();
        let a = &mut self.azimuth;
        a.resize_buffers(n, derivatives);
        let (cs, cc, sp, cp, st) = directions(user);
        let d = user.range_m;
        let (ny, dy, dz) = (ura.per_row(), ura.spacing_y_m(), ura.spacing_z_m());
        let aperture = ura.aperture_m();
        // The series branch of the linear kernel (docs/decisions.md entry 26), with the diagonal
        // aperture bounding |ρ² − 2du| ≤ D(D + 2d); the same switch, so rows = 1 takes the same
        // branch as the linear kernel.
        let series = aperture * (aperture + 2.0 * d) <= d * d / 16.0 && i32::try_from(n).is_ok();
        crate::simd::arch().dispatch(PlanarDistances {
            d,
            cs,
            cc,
            sp,
            per_row: ny,
            spacing: (dy, dz),
            series,
            dist: &mut a.dist_m,
            excess: &mut a.excess_m,
        });
        let el = &mut self.elevation;
        el.resize_buffers(n, derivatives);
        if derivatives {
            let elev = &mut el.ddist_dangle_m;
            for i in 0..n {
                let (p, q) = (i % ny, i / ny);
                let (y, z) = (p as f64 * dy, q as f64 * dz);
                let (dn, e) = (a.dist_m[i], a.excess_m[i]);
                let un = if q == 0 { y * cs } else { y * cs + z * sp };
                a.ddist_drange[i] = (d - un) / dn;
                a.ddist_drange_curvature[i] = if q == 0 {
                    -y * (y + cs * e) / (dn * (dn + d))
                } else {
                    -(y * (y + cs * e) + z * (z + sp * e)) / (dn * (dn + d))
                };
                a.ddist_dangle_m[i] = -d * y * cc / dn;
                elev[i] = d * (y * (sp * st) - z * cp) / dn;
            }
            el.ddist_drange.copy_from_slice(&a.ddist_drange);
            el.ddist_drange_curvature.copy_from_slice(&a.ddist_drange_curvature);
        }
        el.dist_m.copy_from_slice(&a.dist_m);
        el.excess_m.copy_from_slice(&a.excess_m);
        let polar = user.azimuthal();
        a.set_user(polar, derivatives);
        el.set_user(polar, derivatives);
        self.user = Some(user);
    }

    /// The user this geometry describes.
    ///
    /// # Panics
    /// If the geometry was default-constructed and never updated.
    #[track_caller]
    pub fn user(&self) -> Spherical {
        self.user.expect("PlanarGeometry used before update()")
    }

    /// Number of elements.
    pub fn elements(&self) -> usize {
        self.azimuth.elements()
    }

    /// Whether the derivative arrays describe the current user.
    pub fn has_derivatives(&self) -> bool {
        self.azimuth.has_derivatives()
    }

    /// `d_{k,n}`, metres.
    pub fn dist_m(&self) -> &[f64] {
        &self.azimuth.dist_m
    }

    /// `d_{k,n} − d_k` (cancellation-free), metres.
    pub fn excess_m(&self) -> &[f64] {
        &self.azimuth.excess_m
    }

    /// `∂d_{k,n}/∂d_k = (d − u_n)/d_{k,n}`.
    pub fn ddist_drange(&self) -> &[f64] {
        &self.azimuth.ddist_drange
    }

    /// `∂d_{k,n}/∂d_k − 1 = −(ρ_n² + u_n δ_n)/(d_{k,n}(d_{k,n} + d))`, the 3-D curvature-only
    /// range term (docs/model.md §10 numerics), evaluated as
    /// `−(y(y + cφsθ δ) + z(z + sφ δ))/(d_{k,n}(d_{k,n} + d))`.
    pub fn ddist_drange_curvature(&self) -> &[f64] {
        &self.azimuth.ddist_drange_curvature
    }

    /// `∂d_{k,n}/∂θ_k = −d y_n cos φ cos θ / d_{k,n}`, metres per radian.
    pub fn ddist_dazimuth_m(&self) -> &[f64] {
        &self.azimuth.ddist_dangle_m
    }

    /// `∂d_{k,n}/∂φ_k = d (y_n sin φ sin θ − z_n cos φ)/d_{k,n}`, metres per radian.
    pub fn ddist_delevation_m(&self) -> &[f64] {
        &self.elevation.ddist_dangle_m
    }

    /// The view with `∂d/∂d`, its curvature part and `∂d/∂θ`; its user is `(d, θ)`. For
    /// `rows = 1` it equals `UserGeometry::new(&ura.row(), (d, θ))` bit for bit.
    pub fn azimuth_view(&self) -> &UserGeometry {
        &self.azimuth
    }

    /// The view with `∂d/∂φ` in the angle slot (`ddist_dangle_m`) and the same distances and
    /// range derivatives.
    pub fn elevation_view(&self) -> &UserGeometry {
        &self.elevation
    }
}

/// Steering vector `s_{m,k}` of a planar geometry (docs/model.md §3, §10), length `N`.
pub fn planar_steering(geom: &PlanarGeometry, freq_hz: f64) -> Col<c64> {
    steering(geom.azimuth_view(), freq_hz)
}

/// Steering vector and its exact derivatives `(s, ∂s/∂d, ∂s/∂θ, ∂s/∂φ)` (docs/model.md §3, §10):
/// `∂s/∂φ = s·(−j(2πf/c) ∂d_{k,n}/∂φ)`.
pub fn planar_steering_spherical_derivatives(geom: &PlanarGeometry, freq_hz: f64) -> [Col<c64>; 4] {
    let [s, sd, st] = steering_polar_derivatives(geom.azimuth_view(), freq_hz);
    let kw = wavenumber(freq_hz);
    let el = geom.ddist_delevation_m();
    let sp = Col::from_fn(s.nrows(), |n| s[n] * c64::new(0.0, -kw * el[n]));
    [s, sd, st, sp]
}

/// Steering vector and its Cartesian derivatives `(s, ∂s/∂x, ∂s/∂y, ∂s/∂z)` by the chain rule
/// `∂/∂p_j = Σ_i J_{ij} ∂/∂η_i`, `J = ∂η/∂p` (docs/model.md §10).
pub fn planar_steering_cartesian_derivatives(geom: &PlanarGeometry, freq_hz: f64) -> [Col<c64>; 4] {
    let [s, sd, st, sp] = planar_steering_spherical_derivatives(geom, freq_hz);
    let J = geom.user().jacobian_spherical_wrt_cartesian();
    let col = |j: usize| Col::from_fn(s.nrows(), |n| sd[n] * J[0][j] + st[n] * J[1][j] + sp[n] * J[2][j]);
    let (dx, dy, dz) = (col(0), col(1), col(2));
    [s, dx, dy, dz]
}

/// A validated planar scenario (docs/model.md §10): the array, the band, the users at
/// `(d, θ, φ)`, the number of snapshots `L` and the SNR. With `rows = 1` it is a [`Scenario`]
/// ([`PlanarScenario::linear`]).
#[derive(Debug, Clone, PartialEq)]
pub struct PlanarScenario {
    ura: Ura,
    band: Band,
    users: Vec<Spherical>,
    snapshots: usize,
    snr: Snr,
}

impl PlanarScenario {
    /// A validated scenario: at least one user, every user valid for `ura`
    /// ([`Spherical::validate`]), `snapshots ≥ 1`.
    pub fn new(
        ura: Ura,
        band: Band,
        users: Vec<Spherical>,
        snapshots: usize,
        snr: Snr,
    ) -> Result<Self, ChannelError> {
        if users.is_empty() {
            return Err(ChannelError::NoUsers);
        }
        for (k, u) in users.iter().enumerate() {
            u.validate(k, &ura)?;
        }
        if snapshots < 1 {
            return Err(ChannelError::CountTooSmall { name: "signal.snapshots", min: 1, value: snapshots });
        }
        Ok(Self { ura, band, users, snapshots, snr })
    }

    /// The planar form of a linear scenario (`rows = 1`, `φ = 0`).
    pub fn from_linear(sc: &Scenario) -> Self {
        Self {
            ura: Ura::from_ula(sc.ula()),
            band: *sc.band(),
            users: sc.users().iter().map(|&p| Spherical::from_polar(p)).collect(),
            snapshots: sc.snapshots(),
            snr: sc.snr(),
        }
    }

    /// The linear scenario when `rows = 1` (every user has `φ = 0` by validation), else `None`.
    pub fn linear(&self) -> Option<Scenario> {
        if self.ura.is_planar() {
            return None;
        }
        let users = self.users.iter().map(|u| u.azimuthal()).collect();
        Some(Scenario::new(self.ura.row(), self.band, users, self.snapshots, self.snr).expect("validated"))
    }

    /// URA-A of docs/model.md §10: 64 × 16 at 0.5 mm (`d_F` = 2.1 m), Table I's band, `L` = 256,
    /// −10 dB, users (1.2 m, π/3, 0.1) and (1.6 m, π/4, −0.15). Its partition is `N_d = 16`,
    /// `N_t = 8` (a chain is one row).
    pub fn ura_a() -> Self {
        use std::f64::consts::{FRAC_PI_3, FRAC_PI_4};
        Self::reference(
            64,
            16,
            vec![Spherical::new(1.2, FRAC_PI_3, 0.1), Spherical::new(1.6, FRAC_PI_4, -0.15)],
        )
    }

    /// URA-C of docs/model.md §10: 128 × 8 at 0.5 mm (`d_F` = 8.1 m), Table I's band, `L` = 256,
    /// −10 dB, users (4 m, π/3, 0.1) and (4 m, π/4, −0.1). Its partition is `N_d = 16`,
    /// `N_t = 8` (a chain is half a row).
    pub fn ura_c() -> Self {
        use std::f64::consts::{FRAC_PI_3, FRAC_PI_4};
        Self::reference(
            128,
            8,
            vec![Spherical::new(4.0, FRAC_PI_3, 0.1), Spherical::new(4.0, FRAC_PI_4, -0.1)],
        )
    }

    fn reference(per_row: usize, rows: usize, users: Vec<Spherical>) -> Self {
        let ura = Ura::new(per_row, rows, 5e-4, 5e-4).expect("reference array");
        let band = Band::new(300e9, 30e9, 12).expect("Table I band");
        Self::new(ura, band, users, 256, Snr::from_db(-10.0).expect("finite")).expect("reference scenario")
    }

    /// The array.
    pub fn ura(&self) -> &Ura {
        &self.ura
    }

    /// The band.
    pub fn band(&self) -> &Band {
        &self.band
    }

    /// The users' true positions.
    pub fn users(&self) -> &[Spherical] {
        &self.users
    }

    /// Number of snapshots `L`.
    pub fn snapshots(&self) -> usize {
        self.snapshots
    }

    /// SNR per antenna and per subcarrier.
    pub fn snr(&self) -> Snr {
        self.snr
    }

    /// Noise variances `σ_m² = Σ_k α_{m,k}² / SNR` (docs/model.md §5; `α` depends on the range
    /// only).
    pub fn noise_variances(&self) -> Vec<f64> {
        let polar: Vec<Polar> = self.users.iter().map(|u| u.azimuthal()).collect();
        noise_variances(&self.band.frequencies_hz(), &polar, self.snr)
    }

    /// The same scenario at another SNR.
    pub fn with_snr(&self, snr: Snr) -> Self {
        Self { snr, ..self.clone() }
    }

    /// The same scenario with other users (validated).
    pub fn with_users(&self, users: Vec<Spherical>) -> Result<Self, ChannelError> {
        Self::new(self.ura, self.band, users, self.snapshots, self.snr)
    }

    /// The same scenario with another band.
    pub fn with_band(&self, band: Band) -> Self {
        Self { band, ..self.clone() }
    }
}
