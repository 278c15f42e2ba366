//! Geometry of docs/model.md §1: the uniform linear array on the Y axis, user positions in polar
//! and Cartesian coordinates, and the exact element distances.

use crate::ChannelError;

/// Speed of light in vacuum, m/s (docs/model.md §1).
pub const SPEED_OF_LIGHT_M_PER_S: f64 = 299_792_458.0;

/// A uniform linear array on the Y axis: element `n` at `(0, r_n)`, `r_n = n·Δ` (docs/model.md §1,
/// §13.2). Element 0 is the reference point, at the origin.
///
/// ```
/// use nf_channel::Ula;
/// let ula = Ula::new(256, 5e-4).unwrap();
/// assert!((ula.aperture_m() - 0.1275).abs() < 1e-12);
/// // d_F = 2 D² / λ_c ≈ 32.5 m at 300 GHz (Table I).
/// assert!((ula.fraunhofer_distance_m(300e9) - 32.5).abs() < 0.05);
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ula {
    elements: usize,
    spacing_m: f64,
}

impl Ula {
    /// An array of `elements ≥ 1` elements spaced `spacing_m > 0` metres apart.
    pub fn new(elements: usize, spacing_m: f64) -> Result<Self, ChannelError> {
        if elements < 1 {
            return Err(ChannelError::CountTooSmall { name: "array.elements", min: 1, value: elements });
        }
        positive_finite("array.spacing_m", spacing_m)?;
        Ok(Self { elements, spacing_m })
    }

    /// Number of elements `N`.
    pub fn elements(&self) -> usize {
        self.elements
    }

    /// Element spacing `Δ` in metres.
    pub fn spacing_m(&self) -> f64 {
        self.spacing_m
    }

    /// Y coordinate `r_n = n·Δ` of element `n`, metres.
    pub fn position_m(&self, n: usize) -> f64 {
        n as f64 * self.spacing_m
    }

    /// All element coordinates `r_n`, metres.
    pub fn positions_m(&self) -> Vec<f64> {
        (0..self.elements).map(|n| self.position_m(n)).collect()
    }

    /// Aperture `D = (N − 1)·Δ`, metres.
    pub fn aperture_m(&self) -> f64 {
        (self.elements - 1) as f64 * self.spacing_m
    }

    /// Fraunhofer distance `d_F = 2 D² / λ_c`, `λ_c = c / f_c`, metres (docs/model.md §1).
    pub fn fraunhofer_distance_m(&self, carrier_hz: f64) -> f64 {
        let d = self.aperture_m();
        2.0 * d * d * carrier_hz / SPEED_OF_LIGHT_M_PER_S
    }
}

/// A user position in polar coordinates about element 0: range `d` (m) and angle `θ` (rad)
/// measured from the +X axis, the array broadside (docs/model.md §1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Polar {
    /// Range `d_k` to element 0, metres.
    pub range_m: f64,
    /// Angle `θ_k` from broadside (+X axis), radians; positive towards +Y.
    pub angle_rad: f64,
}

/// A position in Cartesian coordinates, metres (array on the Y axis, broadside along +X).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cartesian {
    /// X coordinate (distance in front of the array), metres.
    pub x_m: f64,
    /// Y coordinate (along the array), metres.
    pub y_m: f64,
}

impl Polar {
    /// A polar position (not validated; see [`Polar::validate`]).
    pub const fn new(range_m: f64, angle_rad: f64) -> Self {
        Self { range_m, angle_rad }
    }

    /// `p = (d cos θ, d sin θ)` (docs/model.md §1).
    pub fn to_cartesian(self) -> Cartesian {
        let (s, c) = self.angle_rad.sin_cos();
        Cartesian { x_m: self.range_m * c, y_m: self.range_m * s }
    }

    /// Jacobian `∂p/∂η` of `p = (x, y)` with respect to `η = (d, θ)`:
    /// `[[cos θ, −d sin θ], [sin θ, d cos θ]]` (rows x, y; columns d, θ). Its inverse is the
    /// `J = ∂η/∂p` of docs/model.md §3.
    pub fn jacobian_cartesian_wrt_polar(self) -> [[f64; 2]; 2] {
        let (s, c) = self.angle_rad.sin_cos();
        let d = self.range_m;
        [[c, -d * s], [s, d * c]]
    }

    /// Jacobian `J = ∂η/∂p` (rows d, θ; columns x, y):
    /// `[[cos θ, sin θ], [−sin θ / d, cos θ / d]]` (docs/model.md §3).
    pub fn jacobian_polar_wrt_cartesian(self) -> [[f64; 2]; 2] {
        let (s, c) = self.angle_rad.sin_cos();
        let d = self.range_m;
        [[c, s], [-s / d, c / d]]
    }

    /// Checks that user `user` is a valid position in front of `ula`: finite, `d > 0`,
    /// `|θ| < π/2`, and farther than `1e-9·max(d, D)` metres from every element.
    pub fn validate(self, user: usize, ula: &Ula) -> Result<(), ChannelError> {
        finite("users.range_m", self.range_m)?;
        finite("users.angle_rad", self.angle_rad)?;
        if !(self.range_m > 0.0 && self.angle_rad.abs() < std::f64::consts::FRAC_PI_2) {
            return Err(ChannelError::UserNotInFront {
                user,
                range_m: self.range_m,
                angle_rad: self.angle_rad,
            });
        }
        let tol = 1e-9 * self.range_m.max(ula.aperture_m());
        let (element, distance_m) = (0..ula.elements())
            .map(|n| (n, element_distance_m(self, ula.position_m(n))))
            .fold((0, f64::INFINITY), |best, cur| if cur.1 < best.1 { cur } else { best });
        if distance_m <= tol {
            return Err(ChannelError::UserOnElement { user, element, distance_m });
        }
        Ok(())
    }
}

impl Cartesian {
    /// A Cartesian position.
    pub const fn new(x_m: f64, y_m: f64) -> Self {
        Self { x_m, y_m }
    }

    /// `d = |p|`, `θ = atan2(y, x)` (docs/model.md §1).
    pub fn to_polar(self) -> Polar {
        Polar { range_m: self.x_m.hypot(self.y_m), angle_rad: self.y_m.atan2(self.x_m) }
    }

    /// Euclidean distance to `other`, metres.
    pub fn distance_m(self, other: Cartesian) -> f64 {
        (self.x_m - other.x_m).hypot(self.y_m - other.y_m)
    }
}

/// Exact element distance `d_{k,n} = sqrt(d² + r_n² − 2 d r_n sin θ)` (docs/model.md §1), metres.
pub fn element_distance_m(user: Polar, r_n: f64) -> f64 {
    let d = user.range_m;
    let s = user.angle_rad.sin();
    // (d - r s)² + (r c)² is the same quantity without cancellation for r ≈ d.
    let c = user.angle_rad.cos();
    (d - r_n * s).hypot(r_n * c)
}

/// `d_{k,n} − d_k` computed without cancellation as `(r_n² − 2 d r_n sin θ)/(d_{k,n} + d)`
/// (docs/model.md §7, numerics), metres. `dist_m` is `d_{k,n}`.
pub fn element_distance_excess_m(user: Polar, r_n: f64, dist_m: f64) -> f64 {
    let d = user.range_m;
    r_n * (r_n - 2.0 * d * user.angle_rad.sin()) / (dist_m + d)
}

pub(crate) fn finite(name: &'static str, value: f64) -> Result<f64, ChannelError> {
    if value.is_finite() { Ok(value) } else { Err(ChannelError::NonFinite { name, value }) }
}

pub(crate) fn positive_finite(name: &'static str, value: f64) -> Result<f64, ChannelError> {
    finite(name, value)?;
    if value > 0.0 { Ok(value) } else { Err(ChannelError::NotPositive { name, value }) }
}
