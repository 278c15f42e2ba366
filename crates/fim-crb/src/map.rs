//! The single-user (`K = 1`) fast path: a PEB map over many candidate positions (the paper's
//! heatmap), allocation-free per point and parallel over points; and its planar form on a plane
//! of 3-D points (docs/model.md §10).

use faer::c64;
use hybrid_array::{CombineScratch, CombinedSteering, Combiner, RangeColumn};
use nf_channel::steering::{path_gain, wavenumber};
use nf_channel::{Cartesian, Cartesian3, Polar, RangeDerivative, Snr, Ula, Ura, UserGeometry};
use rayon::prelude::*;

use crate::pilot::{self, PilotScratch};
use crate::{Bound, CrbError, MAX_CONDITION, PilotModel, PlanarFimWorkspace};

/// Which noise level a map uses at each point.
#[derive(Debug, Clone, PartialEq)]
pub enum NoiseReference {
    /// `σ_m² = α_m(p)² / SNR` at each point `p` (docs/model.md §5 with K = 1): the SNR per antenna is the
    /// same everywhere, so the map shows geometry and analog design, not path loss.
    PerPoint(Snr),
    /// Fixed `σ_m²` (one per subcarrier) for every point: the map then includes path loss.
    Fixed(Vec<f64>),
}

/// Single-user PEB evaluator: reusable buffers, `2×2` closed forms.
#[derive(Debug, Clone, Default)]
pub struct SingleUserPeb {
    geom: UserGeometry,
    steer: CombinedSteering,
    scratch: CombineScratch,
    pilot: PilotScratch,
    weights: Vec<f64>,
}

impl SingleUserPeb {
    /// An evaluator with empty buffers (they grow on first use).
    pub fn new() -> Self {
        Self::default()
    }

    /// The `2×2` polar FIM `[[F_dd, F_dθ], [F_dθ, F_θθ]]` of one user (expected pilots, `L`
    /// snapshots): the `K = 1` case of [`crate::FimWorkspace::fim_into`]. For the pilot-aware
    /// bounds (docs/model.md §11) a nuisance that cannot be told apart from the others (a user
    /// with no combined gain) gives the zero FIM, which [`Self::peb`] reports as singular.
    ///
    /// # Panics
    /// If `comb` and `ula` disagree on `N` or the noise reference has the wrong length.
    #[track_caller]
    pub fn fim(
        &mut self,
        ula: &Ula,
        comb: &Combiner,
        user: Polar,
        bound: Bound,
        snapshots: usize,
        noise: &NoiseReference,
    ) -> [f64; 3] {
        let nd = comb.partition().rf_chains();
        if bound.uses_pilots() {
            return self.pilot_fim(ula, comb, user, bound, snapshots, noise);
        }
        let col = bound.range_column();
        self.geom.update_for(ula, user, col.derivative().unwrap_or(RangeDerivative::Full));
        comb.combine_user(&self.geom, col, &mut self.steer, &mut self.scratch);
        let d = user.range_m;
        let (mut fdd, mut fdt, mut ftt) = (0.0, 0.0, 0.0);
        for (m, &f) in comb.frequencies_hz().iter().enumerate() {
            let alpha2 = path_gain(f, d).powi(2);
            let var = match noise {
                NoiseReference::PerPoint(snr) => alpha2 / snr.linear(),
                NoiseReference::Fixed(v) => v[m],
            };
            let km = wavenumber(f);
            // Both bounds carry α² (KnownPilot in the columns, Conditional in Π = L α²).
            let cm = 2.0 * snapshots as f64 * alpha2 / (comb.gain() * var);
            let (q0, q1, q2) =
                (self.steer.phasor(m), self.steer.range_weighted(m), self.steer.angle_weighted(m));
            let (mut gdd, mut gtt, mut gdt) = (0.0, 0.0, c64::new(0.0, 0.0));
            match bound {
                Bound::KnownPilot | Bound::PilotGain | Bound::PilotClock => {
                    // y_d = −q0/d − j k q1, y_θ = −j k q2 (common factor αρ taken out).
                    for i in 0..nd {
                        let yd = q0[i] * (-1.0 / d) + c64::new(0.0, -km) * q1[i];
                        let yt = c64::new(0.0, -km) * q2[i];
                        gdd += yd.norm_sqr();
                        gtt += yt.norm_sqr();
                        gdt += yd.conj() * yt;
                    }
                }
                Bound::Conditional => {
                    // P⊥ of q0, applied twice to k·q1, k·q2 (the −j factor cancels in the Gram).
                    let n0: f64 = q0[..nd].iter().map(|z| z.norm_sqr()).sum();
                    if n0 <= 0.0 {
                        continue;
                    }
                    let inv = 1.0 / n0.sqrt();
                    let mut p1 = c64::new(0.0, 0.0);
                    let mut p2 = c64::new(0.0, 0.0);
                    for i in 0..nd {
                        let u = q0[i] * inv;
                        p1 += u.conj() * q1[i];
                        p2 += u.conj() * q2[i];
                    }
                    let (mut r1, mut r2) = (c64::new(0.0, 0.0), c64::new(0.0, 0.0));
                    for i in 0..nd {
                        let u = q0[i] * inv;
                        let z1 = q1[i] - p1 * u;
                        let z2 = q2[i] - p2 * u;
                        r1 += u.conj() * z1;
                        r2 += u.conj() * z2;
                    }
                    for i in 0..nd {
                        let u = q0[i] * inv;
                        let z1 = (q1[i] - p1 * u - r1 * u) * km;
                        let z2 = (q2[i] - p2 * u - r2 * u) * km;
                        gdd += z1.norm_sqr();
                        gtt += z2.norm_sqr();
                        gdt += z1.conj() * z2;
                    }
                }
            }
            fdd += cm * gdd;
            ftt += cm * gtt;
            fdt += cm * gdt.re;
        }
        [fdd, fdt, ftt]
    }

    /// [`Self::fim`] for PilotGain and PilotClock: the general expected-pilot kernel of one user.
    fn pilot_fim(
        &mut self,
        ula: &Ula,
        comb: &Combiner,
        user: Polar,
        bound: Bound,
        snapshots: usize,
        noise: &NoiseReference,
    ) -> [f64; 3] {
        let clock = bound == Bound::PilotClock && comb.subcarriers() > 1;
        let col = if clock { RangeColumn::Curvature } else { RangeColumn::Full };
        self.geom.update_for(ula, user, col.derivative().unwrap_or(RangeDerivative::Full));
        comb.combine_user(&self.geom, col, &mut self.steer, &mut self.scratch);
        let gain = comb.gain();
        self.weights.clear();
        for (m, &f) in comb.frequencies_hz().iter().enumerate() {
            let var = match noise {
                NoiseReference::PerPoint(snr) => path_gain(f, user.range_m).powi(2) / snr.linear(),
                NoiseReference::Fixed(v) => v[m],
            };
            self.weights.push((2.0 / (gain * var)).sqrt());
        }
        let freqs = comb.frequencies_hz();
        match pilot::expected_user_block(&self.steer, freqs, user, 0, &self.weights, clock, &mut self.pilot) {
            Ok(b) => b.map(|v| v * snapshots as f64),
            Err(_) => [0.0; 3],
        }
    }

    /// The PEB of one user, metres: `sqrt(tr(T F⁻¹ Tᵀ))`, `T = ∂p/∂η`, with the `2×2` inverse in
    /// closed form. Errors if the FIM is singular or its equilibrated condition number exceeds
    /// [`MAX_CONDITION`].
    pub fn peb(
        &mut self,
        ula: &Ula,
        comb: &Combiner,
        user: Polar,
        bound: Bound,
        snapshots: usize,
        noise: &NoiseReference,
    ) -> Result<f64, CrbError> {
        let [a, b, c] = self.fim(ula, comb, user, bound, snapshots, noise);
        if !(a > 0.0 && c > 0.0 && a.is_finite() && c.is_finite() && b.is_finite()) {
            return Err(CrbError::SingularFim {
                cond: f64::INFINITY,
                reason: "a parameter carries no information",
            });
        }
        // Equilibrated 2×2: [[1, r], [r, 1]], r = b / sqrt(ac); cond = (1+|r|)/(1−|r|).
        let r = b / (a * c).sqrt();
        let one_minus = 1.0 - r * r;
        let cond = (1.0 + r.abs()) / (1.0 - r.abs());
        if one_minus.is_nan() || one_minus <= 0.0 || cond > MAX_CONDITION {
            return Err(CrbError::SingularFim { cond, reason: "range and angle are nearly unidentifiable" });
        }
        // F⁻¹ = [[1/(a(1−r²)), −r/(sqrt(ac)(1−r²))], [·, 1/(c(1−r²))]].
        let (idd, itt, idt) =
            (1.0 / (a * one_minus), 1.0 / (c * one_minus), -r / ((a * c).sqrt() * one_minus));
        let t = user.jacobian_cartesian_wrt_polar();
        // tr(T C Tᵀ) = Σ_rows t C tᵀ.
        let quad = |x: f64, y: f64| x * x * idd + 2.0 * x * y * idt + y * y * itt;
        Ok((quad(t[0][0], t[0][1]) + quad(t[1][0], t[1][1])).sqrt())
    }
}

/// Exactly `user.validate(0, ula).is_ok()`, in O(1) for every point whose distance to the
/// array's axis exceeds twice the on-element tolerance.
///
/// `Polar::validate` refuses a point within `tol = 1e-9·max(d, D)` of an element, which takes one
/// distance per element. Every element lies on the `y` axis, so each distance is at least the
/// point's distance to the axis, `|x| = d cos θ`. The computed distances
/// (`hypot(d − r_n sin θ, r_n cos θ)`) and `d cos θ` are within about `1e-15·max(d, D)` of their
/// exact values, six orders of magnitude below `tol`, so when `d cos θ ≥ 2·tol` every computed
/// distance exceeds `tol` and only validate's finiteness and in-front checks remain, which are
/// repeated here. Closer points take `validate` itself.
fn is_valid_user(user: Polar, ula: &Ula) -> bool {
    let (d, th) = (user.range_m, user.angle_rad);
    let in_front = d.is_finite() && th.is_finite() && d > 0.0 && th.abs() < std::f64::consts::FRAC_PI_2;
    if in_front && d * th.cos() >= 2e-9 * d.max(ula.aperture_m()) {
        return true;
    }
    user.validate(0, ula).is_ok()
}

/// PEB of a single user at each of `points` (metres), parallel over points with rayon; the
/// result is independent of the thread count. A point that is not a valid user position
/// (behind the array, on an element) or whose FIM is singular gives `+∞`.
pub fn single_user_peb_map(
    ula: &Ula,
    comb: &Combiner,
    points: &[Cartesian],
    bound: Bound,
    snapshots: usize,
    noise: &NoiseReference,
) -> Result<Vec<f64>, CrbError> {
    if comb.partition().elements() != ula.elements() {
        return Err(CrbError::Mismatch {
            what: "combiner elements vs array elements",
            expected: ula.elements(),
            got: comb.partition().elements(),
        });
    }
    if let NoiseReference::Fixed(v) = noise
        && v.len() != comb.subcarriers()
    {
        return Err(CrbError::Mismatch {
            what: "noise variances vs subcarriers",
            expected: comb.subcarriers(),
            got: v.len(),
        });
    }
    if let NoiseReference::Fixed(v) = noise
        && let Some(&bad) = v.iter().find(|s| !(s.is_finite() && **s > 0.0))
    {
        return Err(CrbError::InvalidParameter {
            name: "noise variance",
            value: bad,
            constraint: "must be finite and > 0 on every subcarrier",
        });
    }
    Ok(points
        .par_iter()
        .with_min_len(64)
        .map_init(SingleUserPeb::new, |ev, p| {
            let user = p.to_polar();
            if !is_valid_user(user, ula) {
                return f64::INFINITY;
            }
            ev.peb(ula, comb, user, bound, snapshots, noise).unwrap_or(f64::INFINITY)
        })
        .collect())
}

/// A plane of 3-D points for [`planar_single_user_peb_map`] (docs/model.md §10): the array is in
/// the Y–Z plane, broadside along +X.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MapPlane {
    /// The horizontal plane `z = z_m`: points `(u, v, z_m)`, `u` along X, `v` along Y.
    Xy {
        /// Height of the plane, metres.
        z_m: f64,
    },
    /// The plane `x = x_m` parallel to the array: points `(x_m, u, v)`, `u` along Y, `v` along Z.
    Yz {
        /// Distance of the plane in front of the array, metres.
        x_m: f64,
    },
}

impl MapPlane {
    /// The points `(u_i, v_j)` of the plane, row-major with one row per `v`: entry
    /// `j·len(u) + i`.
    pub fn points(self, u: &[f64], v: &[f64]) -> Vec<Cartesian3> {
        v.iter()
            .flat_map(|&b| {
                u.iter().map(move |&a| match self {
                    MapPlane::Xy { z_m } => Cartesian3::new(a, b, z_m),
                    MapPlane::Yz { x_m } => Cartesian3::new(x_m, a, b),
                })
            })
            .collect()
    }
}

/// The single-user PEB (metres) of a planar array at each of `points` (docs/model.md §10): the
/// `K = 1` case of [`PlanarFimWorkspace::fim`] with three parameters `(d, θ, φ)` and the 3-D
/// PEB `sqrt(tr(G C_η Gᵀ))`, for [`Bound::KnownPilot`] or [`Bound::Conditional`] with the
/// expected pilots of `L = snapshots`. Parallel over points with rayon; the result does not
/// depend on the thread count. A point that is not a valid user position (behind the array, on an
/// element) or whose FIM is singular gives `+∞`.
///
/// With `rows = 1` the map is [`single_user_peb_map`] on the row at the points' `(x, y)`, bit
/// for bit, and a point off the array's plane (`z ≠ 0`, where the elevation is not
/// identifiable) gives `+∞`.
///
/// # Errors
/// [`CrbError::UnsupportedBound`] for the pilot bounds on a planar array, and the mismatches of
/// [`single_user_peb_map`].
pub fn planar_single_user_peb_map(
    ura: &Ura,
    comb: &Combiner,
    points: &[Cartesian3],
    bound: Bound,
    snapshots: usize,
    noise: &NoiseReference,
) -> Result<Vec<f64>, CrbError> {
    if !ura.is_planar() {
        let flat: Vec<Cartesian> = points.iter().map(|p| Cartesian::new(p.x_m, p.y_m)).collect();
        let mut map = single_user_peb_map(&ura.row(), comb, &flat, bound, snapshots, noise)?;
        for (v, p) in map.iter_mut().zip(points) {
            if p.z_m != 0.0 {
                *v = f64::INFINITY;
            }
        }
        return Ok(map);
    }
    // The checks of the linear map (combiner size, noise lengths and values), before any point.
    if comb.partition().elements() != ura.elements() {
        return Err(CrbError::Mismatch {
            what: "combiner elements vs array elements",
            expected: ura.elements(),
            got: comb.partition().elements(),
        });
    }
    if let NoiseReference::Fixed(v) = noise {
        if v.len() != comb.subcarriers() {
            return Err(CrbError::Mismatch {
                what: "noise variances vs subcarriers",
                expected: comb.subcarriers(),
                got: v.len(),
            });
        }
        if let Some(&bad) = v.iter().find(|s| !(s.is_finite() && **s > 0.0)) {
            return Err(CrbError::InvalidParameter {
                name: "noise variance",
                value: bad,
                constraint: "must be finite and > 0 on every subcarrier",
            });
        }
    }
    if bound.uses_pilots() {
        return Err(CrbError::UnsupportedBound {
            bound: bound.name(),
            context: "on planar arrays with elevation yet (docs/model.md §10, §11)",
        });
    }
    if snapshots == 0 {
        return Err(CrbError::InvalidParameter { name: "snapshots", value: 0.0, constraint: "must be >= 1" });
    }
    Ok(points
        .par_iter()
        .with_min_len(16)
        .map_init(PlanarFimWorkspace::new, |ws, p| {
            let user = p.to_spherical();
            if user.validate(0, ura).is_err() {
                return f64::INFINITY;
            }
            let var = match noise {
                NoiseReference::PerPoint(snr) => {
                    nf_channel::signal::noise_variances(comb.frequencies_hz(), &[user.azimuthal()], *snr)
                }
                NoiseReference::Fixed(v) => v.clone(),
            };
            ws.fim(ura, comb, &[user], &var, bound, PilotModel::Expected { snapshots })
                .and_then(|f| f.peb())
                .ok()
                .map(|b| b.per_user_m[0])
                .filter(|v| v.is_finite())
                .unwrap_or(f64::INFINITY)
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The O(1) validity check decides as `Polar::validate` does: on 20000 random points in and
    /// around the front half-plane (some behind it), on points at a few tolerances from the axis and on elements,
    /// and on non-finite input. Both outcomes occur (the test would catch a check that always
    /// says yes or no).
    #[test]
    fn fast_validity_check_agrees_with_validate() {
        let ula = Ula::new(256, 5e-4).unwrap();
        let d_ap = ula.aperture_m();
        // A low-discrepancy (additive golden-ratio) sequence over x in [-0.01, 20), y in [-10, 10).
        let frac = |t: f64| t - t.floor();
        let mut pts: Vec<Polar> = (0..20000)
            .map(|i| {
                let (u, v) =
                    (frac(0.5 + i as f64 * 0.618_033_988_75), frac(0.5 + i as f64 * 0.754_877_666_25));
                Cartesian::new(-0.01 + 20.01 * u, -10.0 + 20.0 * v).to_polar()
            })
            .collect();
        for n in [0usize, 1, 100, 255] {
            let r = ula.position_m(n);
            for x in [0.0, 1e-12, 1e-10, 1.2e-10, 1.3e-10, 2e-10, 2.6e-10, 3e-10, 1e-9, -1e-10] {
                pts.push(Cartesian::new(x, r).to_polar());
                pts.push(Cartesian::new(x * d_ap / 0.1275, r + 1e-11).to_polar());
            }
        }
        pts.extend([
            Polar::new(f64::NAN, 0.1),
            Polar::new(1.0, f64::INFINITY),
            Polar::new(-1.0, 0.1),
            Polar::new(0.0, 0.1),
            Polar::new(1.0, std::f64::consts::FRAC_PI_2),
        ]);
        let (mut ok, mut bad) = (0, 0);
        for p in pts {
            let want = p.validate(0, &ula).is_ok();
            assert_eq!(is_valid_user(p, &ula), want, "{p:?}");
            if want { ok += 1 } else { bad += 1 }
        }
        assert!(ok > 10000 && bad > 20, "ok {ok}, refused {bad}");
    }
}

#[cfg(test)]
mod planar_tests {
    use super::*;
    use crate::planar_fisher_information;
    use hybrid_array::{AnalogConfig, Partition, planar::ps_focus_planar};
    use nf_channel::{Band, PlanarScenario, Spherical};

    /// A 16 × 4 URA at 0.5 mm, Table I's band with M = 4, N_d = 4 chains of 2 TTDs (one row per
    /// chain), focused on (0.6 m, 0.5 rad, 0.1 rad): small enough for a debug test.
    fn small() -> (Ura, Band, Combiner) {
        let ura = Ura::new(16, 4, 5e-4, 5e-4).unwrap();
        let band = Band::new(300e9, 30e9, 4).unwrap();
        let part = Partition::new(64, 4, 2).unwrap();
        let a = ps_focus_planar(&ura, &band, part, 5e-9, Spherical::new(0.6, 0.5, 0.1)).unwrap();
        (ura, band, Combiner::new(&a, &band))
    }

    /// Every finite map value is the per-point bound: the user-averaged PEB of a one-user planar
    /// scenario at that point (noise referred to the point, `σ_m² = α_m² / SNR`), on both planes
    /// and both bounds. The same kernel runs on the same inputs, so the values agree to the
    /// rounding of the noise variances (1e-13 relative allows a few ulps through the 3×3
    /// equilibrated inverse; a wrong parameter order, plane or noise reference is off by O(1)).
    #[test]
    fn planar_map_is_the_per_point_bound() {
        let (ura, band, comb) = small();
        let snr = Snr::from_db(0.0).unwrap();
        let l = 16;
        let u = [0.3, 0.7, 1.1];
        let v = [-0.2, 0.05, 0.3];
        for plane in [MapPlane::Xy { z_m: 0.04 }, MapPlane::Yz { x_m: 0.5 }] {
            let pts = plane.points(&u, &v);
            assert_eq!(pts.len(), 9);
            // Row-major, one row per v: (u[2], v[1]) is entry 1·len(u) + 2.
            match plane {
                MapPlane::Xy { z_m } => assert_eq!(pts[3 + 2], Cartesian3::new(1.1, 0.05, z_m)),
                MapPlane::Yz { x_m } => assert_eq!(pts[3 + 2], Cartesian3::new(x_m, 1.1, 0.05)),
            }
            for bound in [Bound::KnownPilot, Bound::Conditional] {
                let map =
                    planar_single_user_peb_map(&ura, &comb, &pts, bound, l, &NoiseReference::PerPoint(snr))
                        .unwrap();
                for (p, &got) in pts.iter().zip(&map) {
                    let sc = PlanarScenario::new(ura, band, vec![p.to_spherical()], l, snr).unwrap();
                    let want =
                        planar_fisher_information(&sc, &comb, bound, PilotModel::Expected { snapshots: l })
                            .unwrap()
                            .peb()
                            .unwrap()
                            .per_user_m[0];
                    assert!(want.is_finite() && want > 0.0, "{p:?}: {want}");
                    assert!((got / want - 1.0).abs() <= 1e-13, "{plane:?} {bound:?} {p:?}: {got} vs {want}");
                }
            }
        }
    }

    /// Invalid points are `+∞`, never NaN or an error; pilot bounds on a planar array are a typed
    /// error; the result does not depend on the thread count; a fixed noise level of the wrong
    /// length is a mismatch.
    #[test]
    fn planar_map_edge_cases() {
        let (ura, _, comb) = small();
        let noise = NoiseReference::PerPoint(Snr::from_db(0.0).unwrap());
        let pts = vec![
            Cartesian3::new(-0.5, 0.1, 0.0),    // behind the array
            Cartesian3::new(0.0, 2.5e-3, 5e-4), // on element (p = 5, q = 1)
            Cartesian3::new(f64::NAN, 0.1, 0.0),
            Cartesian3::new(0.5, 0.1, 0.02),
        ];
        let map = planar_single_user_peb_map(&ura, &comb, &pts, Bound::Conditional, 16, &noise).unwrap();
        assert_eq!(&map[..3], &[f64::INFINITY; 3]);
        assert!(map[3].is_finite() && map[3] > 0.0);
        let e = planar_single_user_peb_map(&ura, &comb, &pts, Bound::PilotGain, 16, &noise).unwrap_err();
        assert!(matches!(e, CrbError::UnsupportedBound { .. }), "{e}");
        let e = planar_single_user_peb_map(
            &ura,
            &comb,
            &pts,
            Bound::KnownPilot,
            16,
            &NoiseReference::Fixed(vec![1.0]),
        )
        .unwrap_err();
        assert!(matches!(e, CrbError::Mismatch { .. }), "{e}");
        let many = MapPlane::Yz { x_m: 0.4 }
            .points(&[-0.1, 0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6], &[-0.2, 0.0, 0.2, 0.4]);
        let par = planar_single_user_peb_map(&ura, &comb, &many, Bound::KnownPilot, 16, &noise).unwrap();
        let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
        let one = pool
            .install(|| planar_single_user_peb_map(&ura, &comb, &many, Bound::KnownPilot, 16, &noise))
            .unwrap();
        assert_eq!(
            par.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
            one.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
        );
    }

    /// With `rows = 1` the planar map is the linear map bit for bit at `z = 0`, and `+∞` off the
    /// array's plane.
    #[test]
    fn one_row_planar_map_is_the_linear_map() {
        let ura = Ura::new(32, 1, 5e-4, 5e-4).unwrap();
        let band = Band::new(300e9, 30e9, 4).unwrap();
        let a = AnalogConfig::unit(Partition::new(32, 4, 2).unwrap(), 5e-9).unwrap();
        let comb = Combiner::new(&a, &band);
        let noise = NoiseReference::PerPoint(Snr::from_db(0.0).unwrap());
        let pts = MapPlane::Xy { z_m: 0.0 }.points(&[0.2, 0.5, 0.9], &[-0.3, 0.1]);
        let flat: Vec<Cartesian> = pts.iter().map(|p| Cartesian::new(p.x_m, p.y_m)).collect();
        for bound in [Bound::KnownPilot, Bound::PilotClock, Bound::Conditional] {
            let got = planar_single_user_peb_map(&ura, &comb, &pts, bound, 8, &noise).unwrap();
            let want = single_user_peb_map(&ura.row(), &comb, &flat, bound, 8, &noise).unwrap();
            assert_eq!(
                got.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                want.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
            );
            assert!(want.iter().all(|v| v.is_finite()));
        }
        let off = MapPlane::Xy { z_m: 0.01 }.points(&[0.5], &[0.1]);
        let got = planar_single_user_peb_map(&ura, &comb, &off, Bound::KnownPilot, 8, &noise).unwrap();
        assert_eq!(got, vec![f64::INFINITY]);
    }
}
