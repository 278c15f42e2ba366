//! Search regions in polar or Cartesian coordinates.

use std::f64::consts::FRAC_PI_2;

use nf_channel::{Band, Cartesian, Polar, Ula};

use crate::MleError;

/// Where Algorithm 1 looks for users.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SearchRegion {
    /// `range ∈ [range_min_m, range_max_m]`, `angle ∈ [angle_min_rad, angle_max_rad]`.
    Polar {
        /// Smallest range, m (> 0).
        range_min_m: f64,
        /// Largest range, m.
        range_max_m: f64,
        /// Smallest angle from broadside, rad (> −π/2).
        angle_min_rad: f64,
        /// Largest angle, rad (< π/2).
        angle_max_rad: f64,
    },
    /// An axis-aligned box in front of the array (`x > 0`).
    Cartesian {
        /// Smallest x, m (> 0).
        x_min_m: f64,
        /// Largest x, m.
        x_max_m: f64,
        /// Smallest y, m.
        y_min_m: f64,
        /// Largest y, m.
        y_max_m: f64,
    },
}

/// The smallest far range of [`SearchRegion::default_for`], metres (4 × its near range of 0.5 m).
pub const MIN_DEFAULT_RANGE_MAX_M: f64 = 2.0;

impl SearchRegion {
    /// The default: the front half-plane between 0.5 m and the Fraunhofer distance
    /// `d_F = 2D²/λ_c` (docs/model.md §1), angles within 1 mrad of endfire excluded. For an array
    /// whose `d_F` is below 2 m the range interval is `[0.5 m, 2 m]` instead: a factor of 4 in
    /// range, so that the region is never degenerate (it used to collapse to `[0.5 m, 0.5 m + 1 nm]`
    /// for `d_F < 0.5 m`, pinning every range estimate at 0.5 m) and users just beyond a small
    /// array's `d_F` lie inside it (docs/decisions.md, "Default search region").
    pub fn default_for(ula: &Ula, band: &Band) -> Self {
        SearchRegion::Polar {
            range_min_m: 0.5,
            range_max_m: ula.fraunhofer_distance_m(band.carrier_hz()).max(MIN_DEFAULT_RANGE_MAX_M),
            angle_min_rad: -FRAC_PI_2 + 1e-3,
            angle_max_rad: FRAC_PI_2 - 1e-3,
        }
    }

    /// Checks that the bounds are finite, ordered, in front of the array and non-empty.
    pub fn validate(&self) -> Result<(), MleError> {
        let bad = |s: &str| Err(MleError::EmptyRegion(s.to_string()));
        match *self {
            SearchRegion::Polar { range_min_m, range_max_m, angle_min_rad, angle_max_rad } => {
                let all = [range_min_m, range_max_m, angle_min_rad, angle_max_rad];
                if all.iter().any(|v| !v.is_finite()) {
                    return bad("bounds must be finite");
                }
                if !(range_min_m > 0.0 && range_min_m < range_max_m) {
                    return bad("need 0 < range_min_m < range_max_m");
                }
                if !(angle_min_rad > -FRAC_PI_2 && angle_min_rad < angle_max_rad && angle_max_rad < FRAC_PI_2)
                {
                    return bad("need -pi/2 < angle_min_rad < angle_max_rad < pi/2");
                }
                Ok(())
            }
            SearchRegion::Cartesian { x_min_m, x_max_m, y_min_m, y_max_m } => {
                if [x_min_m, x_max_m, y_min_m, y_max_m].iter().any(|v| !v.is_finite()) {
                    return bad("bounds must be finite");
                }
                if !(x_min_m > 0.0 && x_min_m < x_max_m && y_min_m < y_max_m) {
                    return bad("need 0 < x_min_m < x_max_m and y_min_m < y_max_m");
                }
                Ok(())
            }
        }
    }

    /// Does the region contain `p`?
    pub fn contains(&self, p: Polar) -> bool {
        match *self {
            SearchRegion::Polar { range_min_m, range_max_m, angle_min_rad, angle_max_rad } => {
                (range_min_m..=range_max_m).contains(&p.range_m)
                    && (angle_min_rad..=angle_max_rad).contains(&p.angle_rad)
            }
            SearchRegion::Cartesian { x_min_m, x_max_m, y_min_m, y_max_m } => {
                let c = p.to_cartesian();
                (x_min_m..=x_max_m).contains(&c.x_m) && (y_min_m..=y_max_m).contains(&c.y_m)
            }
        }
    }

    /// The nearest point of the region (clamping in the region's own coordinates).
    pub fn clamp(&self, p: Polar) -> Polar {
        match *self {
            SearchRegion::Polar { range_min_m, range_max_m, angle_min_rad, angle_max_rad } => Polar::new(
                p.range_m.clamp(range_min_m, range_max_m),
                p.angle_rad.clamp(angle_min_rad, angle_max_rad),
            ),
            SearchRegion::Cartesian { x_min_m, x_max_m, y_min_m, y_max_m } => {
                let c = p.to_cartesian();
                Cartesian::new(c.x_m.clamp(x_min_m, x_max_m), c.y_m.clamp(y_min_m, y_max_m)).to_polar()
            }
        }
    }

    /// Polar bounding box `(range_min, range_max, angle_min, angle_max)`.
    pub fn polar_bounds(&self) -> (f64, f64, f64, f64) {
        match *self {
            SearchRegion::Polar { range_min_m, range_max_m, angle_min_rad, angle_max_rad } => {
                (range_min_m, range_max_m, angle_min_rad, angle_max_rad)
            }
            SearchRegion::Cartesian { x_min_m, x_max_m, y_min_m, y_max_m } => {
                let corners =
                    [(x_min_m, y_min_m), (x_min_m, y_max_m), (x_max_m, y_min_m), (x_max_m, y_max_m)];
                let ang: Vec<f64> = corners.iter().map(|&(x, y)| y.atan2(x)).collect();
                let rmax = corners.iter().map(|&(x, y)| x.hypot(y)).fold(0.0, f64::max);
                let rmin = if y_min_m <= 0.0 && y_max_m >= 0.0 {
                    x_min_m
                } else {
                    x_min_m.hypot(y_min_m.abs().min(y_max_m.abs()))
                };
                (
                    rmin,
                    rmax,
                    ang.iter().copied().fold(f64::INFINITY, f64::min),
                    ang.iter().copied().fold(f64::NEG_INFINITY, f64::max),
                )
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn range(r: SearchRegion) -> (f64, f64) {
        match r {
            SearchRegion::Polar { range_min_m, range_max_m, .. } => (range_min_m, range_max_m),
            SearchRegion::Cartesian { .. } => panic!("the default region is polar"),
        }
    }

    /// The default spans `[0.5 m, d_F]` where `d_F ≥ 2 m` (Table I: 32.5 m) and `[0.5 m, 2 m]`
    /// for smaller arrays (32 elements at 300 GHz: `d_F` = 0.48 m), never a single range.
    #[test]
    fn default_region_is_never_degenerate() {
        let band = Band::new(300e9, 30e9, 12).unwrap();
        let table_i = Ula::new(256, 5e-4).unwrap();
        let (lo, hi) = range(SearchRegion::default_for(&table_i, &band));
        assert_eq!((lo, hi), (0.5, table_i.fraunhofer_distance_m(300e9)));
        assert!((hi - 32.5).abs() < 0.1, "d_F = {hi} m");
        let small = Ula::new(32, 5e-4).unwrap();
        assert!(small.fraunhofer_distance_m(300e9) < 0.5);
        let r = SearchRegion::default_for(&small, &band);
        assert_eq!(range(r), (0.5, MIN_DEFAULT_RANGE_MAX_M));
        assert!(r.validate().is_ok());
    }
}
