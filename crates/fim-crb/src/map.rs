//! The single-user (`K = 1`) fast path: a PEB map over many candidate positions (the paper's
//! heatmap), allocation-free per point and parallel over points.

use faer::c64;
use hybrid_array::{CombineScratch, CombinedSteering, Combiner, RangeColumn};
use nf_channel::steering::{path_gain, wavenumber};
use nf_channel::{Cartesian, Polar, Snr, Ula, UserGeometry};
use rayon::prelude::*;

use crate::pilot::{self, PilotScratch};
use crate::{Bound, CrbError, MAX_CONDITION};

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
        self.geom.update(ula, user);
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
        self.geom.update(ula, user);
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
