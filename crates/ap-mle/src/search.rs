//! Coarse-to-fine search for one user (docs/model.md §6): a coarse stage on the Fresnel
//! approximation with FFTs over `sin θ` per range ring, then Newton refinement on the exact model.
//!
//! **Coarse stage.** With `u = sin θ` and the curvature `c = cos²θ/(2d)`, the Fresnel phasor
//! is `b_n ≈ exp(+jk r_n u) exp(−jk r_n² c)`, so for a fixed ring `c` each chain's output
//! `ā_i(u) = Σ_{n∈i} Q_m[i,n] e^{−jk r_n² c} e^{jkΔnu}` is an inverse DFT over the element index:
//! one zero-padded FFT of length `P` per chain gives it at `u_p = p λ_m / (PΔ)`. Rings are uniform
//! in `c` with spacing `Δc = ring_phase / (k_c D²)`, so a user between two rings suffers at most
//! `ring_phase/2` of quadratic phase error across the aperture (default π: ≤ π/2); `u` is sampled
//! at `λ_m/(PΔ)`, `P ≥ N` (at most one null-to-peak beamwidth `λ/D`, so the main lobe, `2λ/D`
//! wide, always holds two samples; its peak is attenuated by at most ≈ 4 dB). The statistic `s̄ᴴR_m s̄/s̄ᴴs̄` of each
//! subcarrier is interpolated linearly onto a common `u` grid and summed.
//! The Fresnel model drops `O(r³/d²)` phase terms (≈ 0.6 rad at 2 m, 10 rad at 0.5 m for
//! Table I): it is a heuristic that only proposes candidates; the refinement uses the exact model.
//!
//! **Refinement.** Damped Newton in `(d, θ)` on the exact per-user likelihood with its analytic
//! gradient and a central-difference Hessian of the gradient (for a fully digital array the exact
//! analytic Hessian, docs/decisions.md entry 68), steps limited to a quarter beamwidth in angle
//! and a quarter of the range, backtracking until the likelihood increases.

use std::sync::Arc;

use faer::c64;
use hybrid_array::Combiner;
use nf_channel::steering::wavenumber;
use nf_channel::{Polar, SPEED_OF_LIGHT_M_PER_S, Ula};
use rayon::prelude::*;
use rustfft::{Fft, FftPlanner};

use crate::likelihood::{Projector, UserLikelihood};
use crate::observe::PackedHermitian;
use crate::{MleError, Observation, SearchRegion};

/// Knobs of the coarse-to-fine search.
#[derive(Debug, Clone, PartialEq)]
pub struct SearchParams {
    /// FFT length `P` (0: the smallest power of two ≥ N).
    pub fft_len: usize,
    /// Quadratic phase across the aperture between adjacent rings, rad (default π).
    pub ring_phase_rad: f64,
    /// Subcarriers used by the coarse stage, evenly spaced across the band including both ends
    /// (0: all). Default 4: the coarse stage only proposes candidates; fewer subcarriers cost
    /// 10·log10(M/4) dB of coarse detection SNR.
    pub coarse_subcarriers: usize,
    /// How many of the largest local maxima of the coarse map are screened on the exact model
    /// for the first user (the best wins; default 5). The first user found is the strongest.
    pub candidates: usize,
    /// The same for each later user, searched with the users found so far projected out
    /// (default 16). Such a user is often seen only through the side lobes of chains focused on
    /// another one, and its true peak ranks lower on the coarse map: at Table I with the
    /// paper's phase-only design (all chains on user 1), 5 candidates lost user 0 in 50 % of the
    /// trials at 20 dB (J(truth) > J(estimate) in every checked trial) and 16 in none of 40.
    pub later_candidates: usize,
    /// The same for later users when the band does not resolve range: resolution
    /// `c/(f_max − f_min)` coarser than [`SearchParams::narrowband_resolution_m`] (a single
    /// carrier included). Range then comes from the wavefront curvature alone and the
    /// likelihood has long ridges in range: with B = 300 MHz and chains focused on the other
    /// user the true peak ranked 21st–30th (default 64).
    pub narrowband_candidates: usize,
    /// Range resolution beyond which a band counts as narrowband, metres (default 0.1).
    pub narrowband_resolution_m: f64,
    /// Newton iterations at most.
    pub max_newton: usize,
    /// Convergence: angle step below this, rad (default 1e-9, ~1e-4 of the smallest angle
    /// standard deviation of interest).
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
            candidates: 5,
            later_candidates: 16,
            narrowband_candidates: 64,
            narrowband_resolution_m: 0.1,
            max_newton: 40,
            angle_tol_rad: 1e-9,
            range_tol_rel: 1e-8,
        }
    }
}

impl SearchParams {
    /// How many candidates are screened for a user with `found` users already found, for
    /// `comb`'s band: [`SearchParams::candidates`], [`SearchParams::later_candidates`] or
    /// [`SearchParams::narrowband_candidates`].
    pub fn candidates_for(&self, comb: &Combiner, found: usize) -> usize {
        let f = comb.frequencies_hz();
        let span = f.last().copied().unwrap_or(0.0) - f.first().copied().unwrap_or(0.0);
        match found {
            0 => self.candidates,
            _ if SPEED_OF_LIGHT_M_PER_S > self.narrowband_resolution_m * span => self.narrowband_candidates,
            _ => self.later_candidates,
        }
    }

    /// Checks ranges.
    pub fn validate(&self) -> Result<(), MleError> {
        let bad = |name, value: f64, constraint| Err(MleError::InvalidParameter { name, value, constraint });
        if !(self.ring_phase_rad.is_finite()
            && self.ring_phase_rad > 0.0
            && self.ring_phase_rad <= 2.0 * std::f64::consts::PI)
        {
            return bad("ring_phase_rad", self.ring_phase_rad, "must be in (0, 2pi]");
        }
        if self.candidates.min(self.later_candidates).min(self.narrowband_candidates) == 0 {
            let v = self.candidates.min(self.later_candidates).min(self.narrowband_candidates) as f64;
            return bad("candidates", v, "must be >= 1 (every count)");
        }
        if !(self.narrowband_resolution_m > 0.0) {
            return bad("narrowband_resolution_m", self.narrowband_resolution_m, "must be > 0");
        }
        if self.fft_len != 0 && !self.fft_len.is_power_of_two() {
            return bad("fft_len", self.fft_len as f64, "must be 0 or a power of two");
        }
        Ok(())
    }
}

/// Largest `N_d` for which the coarse stage evaluates the exact quadratic form per grid point;
/// beyond it, the signal-subspace form (few FFTs over the whole array) is used.
pub const EXACT_FORM_MAX_CHAINS: usize = 16;

enum Mode {
    Exact(PackedHermitian),
    Subspace(Subspace),
}

/// `buf ← FFT(x zero-padded to the FFT length)`.
fn padded_fft(fft: &dyn Fft<f64>, buf: &mut [c64], scratch: &mut [c64], x: &[c64]) {
    buf.fill(c64::new(0.0, 0.0));
    buf[..x.len()].copy_from_slice(x);
    fft.process_with_scratch(buf, scratch);
}

/// Signal-subspace form of `P⊥RP⊥` for large `N_d`: a few dominant eigenpairs (subspace
/// iteration from the largest columns, Rayleigh–Ritz), a white floor for the rest, and the
/// element-domain weights `Qᴴv` of each eigenvector and of each projected-out basis vector.
pub(crate) struct Subspace {
    /// Element-domain weights `(Qᴴ v)` (length N): eigenvectors first, then the basis.
    pub(crate) weights: Vec<Vec<c64>>,
    /// `Some(λ)` for an eigenvector, `None` for a projected-out basis vector.
    pub(crate) lambdas: Vec<Option<f64>>,
    /// Mean of the remaining eigenvalues.
    pub(crate) floor: f64,
}

impl Subspace {
    const RANK: usize = 3;
    const ITERATIONS: usize = 8;

    pub(crate) fn new(r: &faer::Mat<c64>, proj: &Projector, m: usize, comb: &Combiner) -> Self {
        use faer::Mat;
        let nd = r.nrows();
        // R̃ = P⊥ R P⊥, column by column.
        let mut rt = Mat::<c64>::zeros(nd, nd);
        let mut col = vec![c64::new(0.0, 0.0); nd];
        for j in 0..nd {
            for i in 0..nd {
                col[i] = r[(i, j)];
            }
            proj.apply(m, &mut col);
            for i in 0..nd {
                rt[(i, j)] = col[i];
            }
        }
        for i in 0..nd {
            for j in 0..nd {
                col[j] = rt[(i, j)].conj();
            }
            proj.apply(m, &mut col);
            for j in 0..nd {
                rt[(i, j)] = col[j].conj();
            }
        }
        let kr = Self::RANK.min(nd.saturating_sub(proj.rank() + 1)).max(1);
        // Start: the kr columns of largest norm.
        let mut idx: Vec<usize> = (0..nd).collect();
        idx.sort_by(|&a, &b| rt.col(b).squared_norm_l2().total_cmp(&rt.col(a).squared_norm_l2()));
        let mut x = Mat::from_fn(nd, kr, |i, j| rt[(i, idx[j])]);
        let orth = |x: &mut Mat<c64>| {
            for j in 0..x.ncols() {
                for _ in 0..2 {
                    for i in 0..j {
                        let p: c64 = (0..x.nrows()).map(|t| x[(t, i)].conj() * x[(t, j)]).sum();
                        for t in 0..x.nrows() {
                            let v = x[(t, i)];
                            x[(t, j)] -= p * v;
                        }
                    }
                }
                let nrm = x.col(j).norm_l2();
                for t in 0..x.nrows() {
                    x[(t, j)] = if nrm > 0.0 { x[(t, j)] / nrm } else { c64::new(0.0, 0.0) };
                }
            }
        };
        orth(&mut x);
        for _ in 0..Self::ITERATIONS {
            x = &rt * &x;
            orth(&mut x);
        }
        let b = x.adjoint() * &rt * &x;
        let (mut weights, mut lambdas) = (Vec::new(), Vec::new());
        let mut sum_top = 0.0;
        if let Ok(evd) = b.self_adjoint_eigen(faer::Side::Lower) {
            let e = &x * evd.U();
            for j in 0..kr {
                let lam = evd.S()[j].re;
                sum_top += lam;
                let v: Vec<c64> = (0..nd).map(|i| e[(i, j)]).collect();
                let mut w = vec![c64::new(0.0, 0.0); comb.partition().elements()];
                comb.apply_adjoint_into(m, &v, &mut w);
                weights.push(w);
                lambdas.push(Some(lam));
            }
        }
        let trace: f64 = (0..nd).map(|i| rt[(i, i)].re).sum();
        let rest = nd.saturating_sub(proj.rank() + kr).max(1);
        let floor = ((trace - sum_top) / rest as f64).max(0.0);
        for j in 0..proj.rank() {
            let v = proj.basis_vector(m, j).to_vec();
            let mut w = vec![c64::new(0.0, 0.0); comb.partition().elements()];
            comb.apply_adjoint_into(m, &v, &mut w);
            weights.push(w);
            lambdas.push(None);
        }
        Self { weights, lambdas, floor }
    }
}

/// The coarse-search machinery for one (array, combiner): FFT plan and tables, reused across
/// users and trials.
pub struct CoarseSearch {
    valid: Option<((SearchRegion, usize, usize), Vec<bool>)>,
    /// The chain shifts `e^{+j2π lo_i p / P}`, keyed by `(N_d, N_t N_s)`.
    shift: Option<((usize, usize), Vec<c64>)>,
    fft: Arc<dyn Fft<f64>>,
    p: usize,
    subcarriers: Vec<usize>,
    dc: f64,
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
            n.next_power_of_two()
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
        Ok(Self { valid: None, shift: None, fft, p, subcarriers, dc })
    }

    /// The coarse map's `count` largest local maxima within `region`, best first.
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
        // Shift of chain i by its first element: e^{+j2π lo_i p / P}. It depends only on the
        // partition and P: computed once and kept across calls.
        let shift_key = (nd, per_chain);
        let shift = match self.shift.take() {
            Some((k, s)) if k == shift_key => s,
            _ => (0..nd * p)
                .map(|ip| {
                    let (i, pp) = (ip / p, ip % p);
                    c64::from_polar(1.0, std::f64::consts::TAU * ((i * per_chain * pp) % p) as f64 / p as f64)
                })
                .collect(),
        };
        // Cells of the common grid inside the region (independent of the subcarrier).
        let to_polar = |q: usize, g: usize| -> Option<Polar> {
            let u = ug(g);
            let c = q as f64 * self.dc;
            if c <= 0.0 || u.abs() >= 1.0 {
                return None;
            }
            let p = Polar::new((1.0 - u * u) / (2.0 * c), u.asin());
            region.contains(p).then_some(p)
        };
        // The mask depends only on the region and the grid: cache it across calls.
        let key = (*region, rings, g_count);
        let valid: Vec<bool> = match self.valid.take() {
            Some((k, mask)) if k == key => mask,
            _ => (0..rings * g_count).map(|qg| to_polar(qg / g_count, qg % g_count).is_some()).collect(),
        };
        // The subcarriers' contributions are independent (each runs its own ring recurrence): they
        // are computed in parallel, each into its own map, and added to `map` in subcarrier order,
        // the order of a sequential loop, so the sum has the same bits whatever the thread count.
        // (A cell outside the region may hold a different stale statistic: such cells are never
        // read.)
        let (fft, dc) = (&*self.fft, self.dc);
        let contribution = |m: usize| -> Vec<f64> {
            let mut map = vec![0.0; rings * g_count];
            let mut chains = vec![c64::new(0.0, 0.0); nd * p];
            let mut z = vec![c64::new(0.0, 0.0); n];
            let mut step = vec![c64::new(0.0, 0.0); n];
            let mut stat = vec![0.0; p];
            let mut a = vec![c64::new(0.0, 0.0); nd];
            let mut buf = vec![c64::new(0.0, 0.0); p];
            let mut scratch = vec![c64::new(0.0, 0.0); fft.get_inplace_scratch_len()];
            let mut interp = vec![(0usize, 0.0f64); g_count];
            let mut need = vec![false; p];
            let f = comb.frequencies_hz()[m];
            let k = wavenumber(f);
            let t = comb.ttd_phasors(m);
            let ps = comb.phase_shifters();
            // z_n = Q_m[i(n), n] at ring 0; step_n = exp(−jk r_n² Δc).
            for i in 0..n {
                let r = ula.position_m(i);
                z[i] = t[i / part.elements_per_ttd()] * ps[i];
                let (s, c) = (k * r * r * dc).sin_cos();
                step[i] = c64::new(c, -s);
            }
            let lam_over = SPEED_OF_LIGHT_M_PER_S / f / delta; // u period of this subcarrier
            let du = lam_over / p as f64;
            // Linear interpolation from this subcarrier's grid u_p = p·du (periodic) to the common one.
            for (g, it) in interp.iter_mut().enumerate() {
                let x = (ug(g) / du).rem_euclid(p as f64);
                *it = (x.floor() as usize % p, x - x.floor());
            }
            let r_m = obs.covariance(m);
            let mode = if nd <= EXACT_FORM_MAX_CHAINS {
                Mode::Exact(obs.packed(m).cloned().unwrap_or_else(|| PackedHermitian::new(r_m)))
            } else {
                Mode::Subspace(Subspace::new(r_m, proj, m, comb))
            };
            for q in 0..rings {
                need.fill(false);
                for (g, &(i0, _)) in interp.iter().enumerate() {
                    if valid[q * g_count + g] {
                        need[i0] = true;
                        need[(i0 + 1) % p] = true;
                    }
                }
                match &mode {
                    Mode::Exact(rp) => {
                        for i in 0..nd {
                            let lo = i * per_chain;
                            padded_fft(fft, &mut buf, &mut scratch, &z[lo..lo + per_chain]);
                            // Only the samples the statistics read (`CoarseForms` skips the others).
                            let samples = buf.iter().zip(&shift[i * p..(i + 1) * p]).zip(&need);
                            for (pp, ((v, sh), &needed)) in samples.enumerate() {
                                if needed {
                                    chains[pp * nd + i] = v * sh;
                                }
                            }
                        }
                        nf_channel::simd::arch().dispatch(CoarseForms {
                            rp,
                            chains: &chains,
                            need: &need,
                            proj,
                            m,
                            a: &mut a,
                            stat: &mut stat,
                        });
                    }
                    Mode::Subspace(sub) => {
                        // |ā|²: N for one element per chain, else per-chain FFTs.
                        let mut norm2 = vec![if per_chain == 1 { nd as f64 } else { 0.0 }; p];
                        if per_chain > 1 {
                            for i in 0..nd {
                                let lo = i * per_chain;
                                padded_fft(fft, &mut buf, &mut scratch, &z[lo..lo + per_chain]);
                                for (pp, v) in buf.iter().enumerate() {
                                    norm2[pp] += v.norm_sqr();
                                }
                            }
                        }
                        // Inner products with the projected-out basis and the signal eigenvectors:
                        // vᴴā = Σ_n conj((Qᴴv)_n) b_n, one FFT over the whole array each.
                        let mut num = vec![0.0; p];
                        for (w, lam) in sub.weights.iter().zip(&sub.lambdas) {
                            buf.fill(c64::new(0.0, 0.0));
                            for i in 0..n {
                                buf[i] =
                                    w[i].conj() * z[i] * ps[i].conj() * t[i / part.elements_per_ttd()].conj();
                            }
                            fft.process_with_scratch(&mut buf, &mut scratch);
                            for (pp, v) in buf.iter().enumerate() {
                                let c2 = v.norm_sqr();
                                match lam {
                                    Some(l) => num[pp] += (l - sub.floor) * c2,
                                    None => norm2[pp] -= c2,
                                }
                            }
                        }
                        for pp in 0..p {
                            stat[pp] = if norm2[pp] > 0.0 { sub.floor + num[pp] / norm2[pp] } else { 0.0 };
                        }
                    }
                }
                // Interpolate onto the common grid (u_p = p·du, periodic with period P·du).
                let row = &mut map[q * g_count..(q + 1) * g_count];
                for (cell, &(i0, w)) in row.iter_mut().zip(&interp) {
                    *cell += (1.0 - w) * stat[i0] + w * stat[(i0 + 1) % p];
                }
                for (zi, si) in z.iter_mut().zip(&step) {
                    *zi *= si;
                }
            }
            map
        };
        let parts: Vec<Vec<f64>> = self.subcarriers.par_iter().map(|&m| contribution(m)).collect();
        for part in parts {
            for (cell, c) in map.iter_mut().zip(part) {
                *cell += c;
            }
        }
        // Local maxima of the map (valid cells not below any valid one of their 8 neighbours;
        // u wraps around), largest first.
        let at = |q: usize, g: usize| map[q * g_count + g];
        let mut peaks: Vec<(f64, usize, usize)> = Vec::new();
        for q in 0..rings {
            for g in 0..g_count {
                if !valid[q * g_count + g] {
                    continue;
                }
                let v = at(q, g);
                let is_peak = (q.saturating_sub(1)..(q + 2).min(rings)).all(|nq| {
                    [g_count - 1, 0, 1].iter().all(|&dg| {
                        let ng = (g + dg) % g_count;
                        (nq, ng) == (q, g) || !valid[nq * g_count + ng] || at(nq, ng) <= v
                    })
                });
                if is_peak {
                    peaks.push((v, q, g));
                }
            }
        }
        peaks.sort_by(|a, b| b.0.total_cmp(&a.0).then((a.1, a.2).cmp(&(b.1, b.2))));
        let picked: Vec<(usize, usize)> = peaks.into_iter().take(count).map(|(_, q, g)| (q, g)).collect();
        let out = picked.into_iter().filter_map(|(q, g)| to_polar(q, g)).collect();
        self.valid = Some((key, valid));
        self.shift = Some((shift_key, shift));
        out
    }
}

/// The exact coarse statistic `āᴴRā/āᴴā` at every needed `u` sample, `ā` the chain outputs of
/// the sample with one projection pass (enough for a coarse statistic), compiled for the
/// instruction set of `nf_channel::simd::arch()` (the widest found at run time unless
/// `NFLOC_SIMD` forces one; every choice gives the same bits, tested in `tests/isa.rs`).
struct CoarseForms<'a> {
    rp: &'a PackedHermitian,
    chains: &'a [c64],
    need: &'a [bool],
    proj: &'a Projector,
    m: usize,
    a: &'a mut [c64],
    stat: &'a mut [f64],
}

impl pulp::WithSimd for CoarseForms<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, simd: S) {
        let CoarseForms { rp, chains, need, proj, m, a, stat } = self;
        for ((st, &needed), ch) in stat.iter_mut().zip(need).zip(chains.chunks_exact(a.len())) {
            if needed {
                a.copy_from_slice(ch);
                proj.apply_once(m, a);
                let (q, n) = rp.form_and_norm(simd, a);
                *st = if n > 0.0 { q / n } else { 0.0 };
            }
        }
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

/// Damped Newton on the exact per-user likelihood from `start`, kept inside `region`, in the
/// coordinates `(w, θ)` with `w = 1/d`: range rings are about uniform in `1/d` (docs/model.md §6), so the
/// likelihood is far closer to quadratic in `w` than in `d` and Newton takes few steps from a
/// coarse ring. The Hessian is a central difference of the analytic gradient
/// (`∂f/∂w = −d² ∂f/∂d`) at every iterate (for a diagonal `Q_m` with `N_d > 16`, the fully
/// digital array, the exact Hessian instead: docs/decisions.md entry 68); a step is limited to a
/// quarter beamwidth in angle and a factor 2 in range, and halved until the likelihood does not
/// decrease.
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
    if crate::likelihood::has_analytic_hessian(comb) {
        return refine_analytic(ev, ula, comb, obs, proj, region, start, params);
    }
    let lam = SPEED_OF_LIGHT_M_PER_S / comb.frequencies_hz()[comb.subcarriers() / 2];
    let beam = lam / ula.aperture_m().max(ula.spacing_m());
    let mut x = region.clamp(start);
    let grad_wt = |ev: &mut UserLikelihood, p: Polar| -> (f64, [f64; 2]) {
        let (f, g) = ev.value_grad(ula, comb, obs, p, proj);
        (f, [-p.range_m * p.range_m * g[0], g[1]])
    };
    let (mut f, mut g) = grad_wt(ev, x);
    let mut batch = Vec::with_capacity(4);
    let mut it = 0;
    while it < params.max_newton {
        it += 1;
        let w = 1.0 / x.range_m;
        let hw = 1e-4 * w;
        let ht = 1e-3 * beam;
        let at = |w: f64, t: f64| region.clamp(Polar::new(1.0 / w, t));
        // The four probes in one batch (one product per subcarrier for large N_d, two pairs on
        // rayon for small N_d).
        let probes = [
            at(w + hw, x.angle_rad),
            at(w - hw, x.angle_rad),
            at(w, x.angle_rad + ht),
            at(w, x.angle_rad - ht),
        ];
        ev.value_grad_many(ula, comb, obs, &probes, proj, &mut batch);
        let g_wt = |i: usize| [-probes[i].range_m * probes[i].range_m * batch[i].1[0], batch[i].1[1]];
        let (gwp, gwm, gtp, gtm) = (g_wt(0), g_wt(1), g_wt(2), g_wt(3));
        let hww = (gwp[0] - gwm[0]) / (2.0 * hw);
        let htt = (gtp[1] - gtm[1]) / (2.0 * ht);
        let hwt = 0.5 * ((gwp[1] - gwm[1]) / (2.0 * hw) + (gtp[0] - gtm[0]) / (2.0 * ht));
        let det = hww * htt - hwt * hwt;
        // Maximisation: Newton needs H negative definite.
        let (mut sw, mut st) = if hww < 0.0 && htt < 0.0 && det > 0.0 {
            (-(htt * g[0] - hwt * g[1]) / det, -(-hwt * g[0] + hww * g[1]) / det)
        } else {
            // Gradient ascent scaled by the diagonal curvature magnitudes.
            (g[0] / hww.abs().max(1e-300), g[1] / htt.abs().max(1e-300))
        };
        let (max_t, max_w) = (0.25 * beam / x.angle_rad.cos().max(0.05), 0.5 * w);
        let s = (sw.abs() / max_w).max(st.abs() / max_t).max(1.0);
        sw /= s;
        st /= s;
        let mut accepted = false;
        for _ in 0..30 {
            if (sw / w).abs() < params.range_tol_rel && st.abs() < params.angle_tol_rad {
                // Below the tolerances: converged (backtracking further would compare rounding).
                return Refined { position: x, value: f, iterations: it };
            }
            let cand = at(w + sw, x.angle_rad + st);
            let (fc, gc) = grad_wt(ev, cand);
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
            sw *= 0.5;
            st *= 0.5;
        }
        if !accepted {
            break;
        }
    }
    Refined { position: x, value: f, iterations: it }
}

/// [`refine`] for the fully digital (dense, diagonal `Q_m`) path: the same damped Newton
/// iteration, step limits and stopping rule, with the exact Hessian of
/// [`UserLikelihood::value_grad_hess`] instead of central differences, so that each iterate costs
/// one product `R_m [s̄, ∂_d s̄, ∂_θ s̄]` per subcarrier (docs/decisions.md entry 68). In
/// `w = 1/d`: `∂f/∂w = −d² f_d`, `∂²f/∂w² = 2d³ f_d + d⁴ f_dd`, `∂²f/∂w∂θ = −d² f_dθ`.
#[allow(clippy::too_many_arguments)]
fn refine_analytic(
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
    // (f, ∇f, H) in (w, θ).
    let eval = |ev: &mut UserLikelihood, p: Polar| -> (f64, [f64; 2], [f64; 3]) {
        let (f, g, h) = ev.value_grad_hess(ula, comb, obs, p, proj);
        let d = p.range_m;
        let d2 = d * d;
        (f, [-d2 * g[0], g[1]], [2.0 * d2 * d * g[0] + d2 * d2 * h[0][0], -d2 * h[0][1], h[1][1]])
    };
    let (mut f, mut g, mut h) = eval(ev, x);
    let mut it = 0;
    while it < params.max_newton {
        it += 1;
        let w = 1.0 / x.range_m;
        let at = |w: f64, t: f64| region.clamp(Polar::new(1.0 / w, t));
        let [hww, hwt, htt] = h;
        let det = hww * htt - hwt * hwt;
        // Maximisation: Newton needs H negative definite.
        let (mut sw, mut st) = if hww < 0.0 && htt < 0.0 && det > 0.0 {
            (-(htt * g[0] - hwt * g[1]) / det, -(-hwt * g[0] + hww * g[1]) / det)
        } else {
            // Gradient ascent scaled by the diagonal curvature magnitudes.
            (g[0] / hww.abs().max(1e-300), g[1] / htt.abs().max(1e-300))
        };
        let (max_t, max_w) = (0.25 * beam / x.angle_rad.cos().max(0.05), 0.5 * w);
        let s = (sw.abs() / max_w).max(st.abs() / max_t).max(1.0);
        sw /= s;
        st /= s;
        let mut accepted = false;
        for _ in 0..30 {
            if (sw / w).abs() < params.range_tol_rel && st.abs() < params.angle_tol_rad {
                // Below the tolerances: converged (backtracking further would compare rounding).
                return Refined { position: x, value: f, iterations: it };
            }
            let cand = at(w + sw, x.angle_rad + st);
            let (fc, gc, hc) = eval(ev, cand);
            if fc >= f {
                let moved_t = (cand.angle_rad - x.angle_rad).abs();
                let moved_d = (cand.range_m - x.range_m).abs();
                x = cand;
                f = fc;
                g = gc;
                h = hc;
                accepted = true;
                if moved_t < params.angle_tol_rad && moved_d < params.range_tol_rel * x.range_m {
                    return Refined { position: x, value: f, iterations: it };
                }
                break;
            }
            sw *= 0.5;
            st *= 0.5;
        }
        if !accepted {
            break;
        }
    }
    Refined { position: x, value: f, iterations: it }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nf_channel::simd::{Isa, with_isa};

    /// The coarse candidates (subcarriers on rayon, summed in subcarrier order) are the same
    /// bits on one thread and on four, for the first user and with one user projected out; the
    /// lists are non-empty (so the comparison compares something).
    #[test]
    fn coarse_candidates_do_not_depend_on_the_thread_count() {
        use hybrid_array::{AnalogConfig, Partition};
        use nf_channel::{Band, Scenario, Snr, trial_rng};
        let sc = Scenario::new(
            Ula::new(64, 5e-4).unwrap(),
            Band::new(300e9, 30e9, 6).unwrap(),
            vec![Polar::new(1.2, 0.35), Polar::new(1.6, -0.3)],
            32,
            Snr::from_db(0.0).unwrap(),
        )
        .unwrap();
        let a = AnalogConfig::random(Partition::new(64, 8, 4).unwrap(), 5e-9, &mut trial_rng(3, 0)).unwrap();
        let comb = Combiner::new(&a, sc.band());
        let obs = crate::synthesize(&sc, &comb, &mut trial_rng(2, 0));
        let region = SearchRegion::default_for(sc.ula(), sc.band());
        let params = SearchParams { coarse_subcarriers: 0, ..SearchParams::default() };
        for proj in
            [Projector::identity(8), Projector::complement_of(sc.ula(), &comb, &sc.users()[..1]).unwrap()]
        {
            let run = |threads: usize| {
                let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
                pool.install(|| {
                    let mut cs = CoarseSearch::new(sc.ula(), &comb, &params).unwrap();
                    let c = cs.candidates(sc.ula(), &comb, &obs, &proj, &region, 16);
                    c.iter().map(|p| (p.range_m.to_bits(), p.angle_rad.to_bits())).collect::<Vec<_>>()
                })
            };
            let one = run(1);
            assert!(!one.is_empty());
            assert_eq!(run(4), one, "rank {}", proj.rank());
        }
    }

    /// The coarse statistics themselves (not only the candidates they rank): [`CoarseForms`]
    /// dispatched on every width this CPU has gives exactly the bits of pulp's scalar fallback,
    /// for chain counts of one, two and four vectors of 4 and 8 lanes and the scalar loop.
    #[test]
    fn coarse_statistics_are_bit_identical_across_instruction_sets() {
        for nd in [2usize, 3, 4, 5, 8, 12, 16] {
            // A Hermitian R (Gram of a fixed pseudo-random matrix) and chain outputs for 37 u samples.
            let v = |i: usize| c64::new((0.37 * i as f64).sin(), (1.13 * i as f64 + 0.5).cos());
            let x = faer::Mat::<c64>::from_fn(nd, nd + 3, |i, j| v(i * 31 + j));
            let r = &x * x.adjoint();
            let rp = PackedHermitian::new(&r);
            let samples = 37;
            let chains: Vec<c64> = (0..samples * nd).map(|i| v(7 * i + 3)).collect();
            let need: Vec<bool> = (0..samples).map(|i| i % 5 != 3).collect();
            let proj = Projector::identity(nd);
            let run = |isa: Isa| {
                with_isa(isa, || {
                    let (mut a, mut stat) = (vec![c64::new(0.0, 0.0); nd], vec![-1.0; samples]);
                    let op = CoarseForms {
                        rp: &rp,
                        chains: &chains,
                        need: &need,
                        proj: &proj,
                        m: 0,
                        a: &mut a,
                        stat: &mut stat,
                    };
                    nf_channel::simd::arch().dispatch(op);
                    stat.iter().map(|s| s.to_bits()).collect::<Vec<u64>>()
                })
                .expect("available")
            };
            let scalar = run(Isa::Scalar);
            assert!(scalar.iter().zip(&need).all(|(s, &n)| !n || f64::from_bits(*s) > 0.0), "N_d = {nd}");
            for isa in Isa::vector_choices() {
                assert_eq!(run(isa), scalar, "N_d = {nd}: {} differs from scalar", isa.name());
            }
        }
    }
}
