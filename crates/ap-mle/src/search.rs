//! Coarse-to-fine search for one user (MODEL.md §6): a coarse stage on the Fresnel
//! approximation with FFTs over `sin θ` per range ring, then Newton refinement on the exact model.
//!
//! **Coarse stage.** With `u = sin θ` and the curvature `c = cos²θ/(2d)`, the Fresnel phasor
//! is `b_n ≈ exp(+jk r_n u) exp(−jk r_n² c)`, so for a fixed ring `c` each chain's output
//! `ā_i(u) = Σ_{n∈i} Q_m[i,n] e^{−jk r_n² c} e^{jkΔnu}` is an inverse DFT over the element index:
//! one zero-padded FFT of length `P` per chain gives it at `u_p = p λ_m / (PΔ)`. Rings are uniform
//! in `c` with spacing `Δc = ring_phase / (k_c D²)`, so a user between two rings suffers at most
//! `ring_phase/2` of quadratic phase error across the aperture (default π: ≤ π/2); `u` is sampled
//! at `≈ λ/(PΔ)`, `P ≥ 2N` (half a beamwidth or finer). The statistic `s̄ᴴR_m s̄/s̄ᴴs̄` of each
//! subcarrier is interpolated linearly onto a common `u` grid and summed.
//! The Fresnel model drops `O(r³/d²)` phase terms (≈ 0.6 rad at 2 m, 10 rad at 0.5 m for
//! Table I): it is a heuristic that only proposes candidates; the refinement uses the exact model.
//!
//! **Refinement.** Damped Newton in `(d, θ)` on the exact per-user likelihood with its analytic
//! gradient and a central-difference Hessian of the gradient, steps limited to a quarter
//! beamwidth in angle and a quarter of the range, backtracking until the likelihood increases.

use std::sync::Arc;

use faer::c64;
use hybrid_array::Combiner;
use nf_channel::steering::wavenumber;
use nf_channel::{Polar, SPEED_OF_LIGHT_M_PER_S, Ula};
use rustfft::{Fft, FftPlanner};

use crate::likelihood::{Projector, UserLikelihood, herm_form};
use crate::{MleError, Observation, SearchRegion};

/// Knobs of the coarse-to-fine search.
#[derive(Debug, Clone, PartialEq)]
pub struct SearchParams {
    /// FFT length `P` (0: the smallest power of two ≥ 2N).
    pub fft_len: usize,
    /// Quadratic phase across the aperture between adjacent rings, rad (default π).
    pub ring_phase_rad: f64,
    /// Subcarriers used by the coarse stage, evenly spaced across the band including both ends
    /// (0: all). Default 4: the coarse stage only proposes candidates; fewer subcarriers cost
    /// 10·log10(M/4) dB of coarse detection SNR.
    pub coarse_subcarriers: usize,
    /// How many separated coarse maxima are refined (the best exact value wins).
    pub candidates: usize,
    /// Newton iterations at most.
    pub max_newton: usize,
    /// Convergence: angle step below this, rad.
    pub angle_tol_rad: f64,
    /// Convergence: range step below this fraction of the range.
    pub range_tol_rel: f64,
}

impl Default for SearchParams {
    fn default() -> Self {
        Self {
            fft_len: 0,
            ring_phase_rad: std::f64::consts::PI,
            coarse_subcarriers: 4,
            candidates: 3,
            max_newton: 40,
            angle_tol_rad: 1e-10,
            range_tol_rel: 1e-9,
        }
    }
}

impl SearchParams {
    /// Checks ranges.
    pub fn validate(&self) -> Result<(), MleError> {
        let bad = |name, value: f64, constraint| Err(MleError::InvalidParameter { name, value, constraint });
        if !(self.ring_phase_rad.is_finite()
            && self.ring_phase_rad > 0.0
            && self.ring_phase_rad <= 2.0 * std::f64::consts::PI)
        {
            return bad("ring_phase_rad", self.ring_phase_rad, "must be in (0, 2pi]");
        }
        if self.candidates == 0 {
            return bad("candidates", 0.0, "must be >= 1");
        }
        if self.fft_len != 0 && !self.fft_len.is_power_of_two() {
            return bad("fft_len", self.fft_len as f64, "must be 0 or a power of two");
        }
        Ok(())
    }
}

/// The coarse-search machinery for one (array, combiner): FFT plan and tables, reused across
/// users and trials.
pub struct CoarseSearch {
    fft: Arc<dyn Fft<f64>>,
    p: usize,
    subcarriers: Vec<usize>,
    dc: f64,
    scratch: Vec<c64>,
    buf: Vec<c64>,
}

impl std::fmt::Debug for CoarseSearch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CoarseSearch").field("p", &self.p).field("subcarriers", &self.subcarriers).finish()
    }
}

impl CoarseSearch {
    /// Plans the FFT and the ring spacing for `ula`, `comb`.
    pub fn new(ula: &Ula, comb: &Combiner, params: &SearchParams) -> Result<Self, MleError> {
        params.validate()?;
        let n = ula.elements();
        let p = if params.fft_len == 0 {
            (2 * n).next_power_of_two()
        } else {
            params.fft_len.max(n.next_power_of_two())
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
        let d = ula.aperture_m().max(ula.spacing_m());
        let dc = params.ring_phase_rad / (wavenumber(fc) * d * d);
        let scratch = vec![c64::new(0.0, 0.0); fft.get_inplace_scratch_len()];
        Ok(Self { fft, p, subcarriers, dc, scratch, buf: vec![c64::new(0.0, 0.0); p] })
    }

    /// The coarse map's best separated maxima within `region`, best first.
    pub fn candidates(
        &mut self,
        ula: &Ula,
        comb: &Combiner,
        obs: &Observation,
        proj: &Projector,
        region: &SearchRegion,
        count: usize,
    ) -> Vec<Polar> {
        let (rmin, _rmax, amin, amax) = region.polar_bounds();
        let (umin, umax) = (amin.sin(), amax.sin());
        let u2min = if umin <= 0.0 && umax >= 0.0 { 0.0 } else { (umin * umin).min(umax * umax) };
        let cmax = (1.0 - u2min) / (2.0 * rmin);
        let rings = (cmax / self.dc).ceil() as usize + 1;
        let p = self.p;
        let g_count = p; // common u grid: u_g = -1 + 2g/P
        let ug = |g: usize| -1.0 + 2.0 * g as f64 / g_count as f64;
        let part = comb.partition();
        let (nd, per_chain) = (part.rf_chains(), part.elements_per_chain());
        let n = ula.elements();
        let delta = ula.spacing_m();
        let mut map = vec![0.0; rings * g_count];
        let mut chains = vec![c64::new(0.0, 0.0); nd * p];
        let mut z = vec![c64::new(0.0, 0.0); n];
        let mut step = vec![c64::new(0.0, 0.0); n];
        let mut stat = vec![0.0; p];
        let mut a = vec![c64::new(0.0, 0.0); nd];
        // Shift of chain i by its first element: e^{+j2π lo_i p / P}.
        let shift: Vec<c64> = (0..nd * p)
            .map(|ip| {
                let (i, pp) = (ip / p, ip % p);
                c64::from_polar(1.0, std::f64::consts::TAU * ((i * per_chain * pp) % p) as f64 / p as f64)
            })
            .collect();
        for &m in &self.subcarriers {
            let f = comb.frequencies_hz()[m];
            let k = wavenumber(f);
            let t = comb.ttd_phasors(m);
            let ps = comb.phase_shifters();
            // z_n = Q_m[i(n), n] at ring 0; step_n = exp(−jk r_n² Δc).
            for i in 0..n {
                let r = ula.position_m(i);
                z[i] = t[i / part.elements_per_ttd()] * ps[i];
                let (s, c) = (k * r * r * self.dc).sin_cos();
                step[i] = c64::new(c, -s);
            }
            let lam_over = SPEED_OF_LIGHT_M_PER_S / f / delta; // u period of this subcarrier
            let du = lam_over / p as f64;
            let r_m = obs.covariance(m);
            for q in 0..rings {
                for i in 0..nd {
                    self.buf.fill(c64::new(0.0, 0.0));
                    let lo = i * per_chain;
                    self.buf[..per_chain].copy_from_slice(&z[lo..lo + per_chain]);
                    self.fft.process_with_scratch(&mut self.buf, &mut self.scratch);
                    for (pp, v) in self.buf.iter().enumerate() {
                        chains[pp * nd + i] = v * shift[i * p + pp];
                    }
                }
                for pp in 0..p {
                    a.copy_from_slice(&chains[pp * nd..(pp + 1) * nd]);
                    proj.apply(m, &mut a);
                    let nrm: f64 = a.iter().map(|v| v.norm_sqr()).sum();
                    stat[pp] = if nrm > 0.0 { herm_form(r_m, &a) / nrm } else { 0.0 };
                }
                // Interpolate onto the common grid (u_p = p·du, periodic with period P·du).
                let row = &mut map[q * g_count..(q + 1) * g_count];
                for (g, cell) in row.iter_mut().enumerate() {
                    let x = (ug(g) / du).rem_euclid(p as f64);
                    let i0 = x.floor() as usize % p;
                    let w = x - x.floor();
                    *cell += (1.0 - w) * stat[i0] + w * stat[(i0 + 1) % p];
                }
                for (zi, si) in z.iter_mut().zip(&step) {
                    *zi *= si;
                }
            }
        }
        // Mask to the region and pick separated maxima.
        let to_polar = |q: usize, g: usize| -> Option<Polar> {
            let u = ug(g);
            let c = q as f64 * self.dc;
            if c <= 0.0 || u.abs() >= 1.0 {
                return None;
            }
            let p = Polar::new((1.0 - u * u) / (2.0 * c), u.asin());
            region.contains(p).then_some(p)
        };
        let mut order: Vec<(f64, usize, usize)> = (0..rings)
            .flat_map(|q| (0..g_count).map(move |g| (q, g)))
            .filter(|&(q, g)| to_polar(q, g).is_some())
            .map(|(q, g)| (map[q * g_count + g], q, g))
            .collect();
        order.sort_by(|a, b| b.0.total_cmp(&a.0));
        let mut picked: Vec<(usize, usize)> = Vec::new();
        for &(_, q, g) in &order {
            if picked.len() >= count {
                break;
            }
            let far = picked.iter().all(|&(pq, pg)| {
                let dg = (pg as isize - g as isize).unsigned_abs();
                dg.min(g_count - dg) > 3 || (pq as isize - q as isize).unsigned_abs() > 2
            });
            if far {
                picked.push((q, g));
            }
        }
        picked.into_iter().filter_map(|(q, g)| to_polar(q, g)).collect()
    }
}

/// Result of a refinement.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Refined {
    /// The estimate.
    pub position: Polar,
    /// The per-user likelihood there.
    pub value: f64,
    /// Newton iterations used.
    pub iterations: usize,
}

/// Damped Newton on the exact per-user likelihood from `start`, kept inside `region`.
#[allow(clippy::too_many_arguments)]
pub fn refine(
    ev: &mut UserLikelihood,
    ula: &Ula,
    comb: &Combiner,
    obs: &Observation,
    proj: &Projector,
    region: &SearchRegion,
    start: Polar,
    params: &SearchParams,
) -> Refined {
    let lam = SPEED_OF_LIGHT_M_PER_S / comb.frequencies_hz()[comb.subcarriers() / 2];
    let beam = lam / ula.aperture_m().max(ula.spacing_m());
    let mut x = region.clamp(start);
    let (mut f, mut g) = ev.value_grad(ula, comb, obs, x, proj);
    let mut it = 0;
    while it < params.max_newton {
        it += 1;
        let hd = 1e-4 * x.range_m;
        let ht = 1e-3 * beam;
        let gp = |ev: &mut UserLikelihood, p: Polar| ev.value_grad(ula, comb, obs, region.clamp(p), proj).1;
        let gdp = gp(ev, Polar::new(x.range_m + hd, x.angle_rad));
        let gdm = gp(ev, Polar::new(x.range_m - hd, x.angle_rad));
        let gtp = gp(ev, Polar::new(x.range_m, x.angle_rad + ht));
        let gtm = gp(ev, Polar::new(x.range_m, x.angle_rad - ht));
        let hdd = (gdp[0] - gdm[0]) / (2.0 * hd);
        let htt = (gtp[1] - gtm[1]) / (2.0 * ht);
        let hdt = 0.5 * ((gdp[1] - gdm[1]) / (2.0 * hd) + (gtp[0] - gtm[0]) / (2.0 * ht));
        let det = hdd * htt - hdt * hdt;
        // Maximisation: Newton needs H negative definite.
        let (mut sd, mut st) = if hdd < 0.0 && htt < 0.0 && det > 0.0 {
            (-(htt * g[0] - hdt * g[1]) / det, -(-hdt * g[0] + hdd * g[1]) / det)
        } else {
            // Gradient ascent scaled by the diagonal curvature magnitudes.
            (g[0] / hdd.abs().max(1e-300), g[1] / htt.abs().max(1e-300))
        };
        let (max_t, max_d) = (0.25 * beam / x.angle_rad.cos().max(0.05), 0.25 * x.range_m);
        let s = (sd.abs() / max_d).max(st.abs() / max_t).max(1.0);
        sd /= s;
        st /= s;
        let mut accepted = false;
        for _ in 0..30 {
            let cand = region.clamp(Polar::new(x.range_m + sd, x.angle_rad + st));
            let (fc, gc) = ev.value_grad(ula, comb, obs, cand, proj);
            if fc >= f {
                let moved_t = (cand.angle_rad - x.angle_rad).abs();
                let moved_d = (cand.range_m - x.range_m).abs();
                x = cand;
                f = fc;
                g = gc;
                accepted = true;
                if moved_t < params.angle_tol_rad && moved_d < params.range_tol_rel * x.range_m {
                    return Refined { position: x, value: f, iterations: it };
                }
                break;
            }
            sd *= 0.5;
            st *= 0.5;
        }
        if !accepted {
            break;
        }
    }
    Refined { position: x, value: f, iterations: it }
}
