//! Localisation with the pilots known (docs/model.md §11): the coherent pilot maximum
//! likelihood of the `pilot-gain` model (one unknown complex gain per user, transmit time known)
//! and of the `pilot-clock` model (gain and clock offset per user unknown).
//!
//! **Model.** The combined mean of user `k` on subcarrier `m`, snapshot `l`, is
//! `g_k h̃_{m,k} c_k(l)` with `h̃_{m,k} = α_{m,k} e^{−j2π(f_m − f_c) ε_k} Q_m b_{m,k}`, where `b` is
//! the steering phasor without its common phase (hybrid-array's `q0`) and `ε_k` the user's group
//! delay. The carrier part `e^{−j2π f_c ε_k}` is common to all `m` and `l`, so the free gain absorbs
//! it exactly. `pilot-clock` leaves `ε_k = d_k/c + δ_k` free; `pilot-gain` ties `ε_k = d_k/c`.
//!
//! **Likelihood.** With `w_m` the inverse combined noise variance, the despread statistics
//! `Z_m = Σ_l y_m(l) c(l)ᴴ` and the pilot Gram `P_ab = Σ_l c_a(l)* c_b(l)`, the log-likelihood up
//! to a constant is `ℓ = Σ_m w_m [2Re Σ_k g_k* h̃_kᴴ Z_m[:,k] − Σ_ab g_a* g_b h̃_aᴴ h̃_b P_ab]`.
//! All gains are concentrated out jointly: `J = bᴴ A⁻¹ b`, `b_a = Σ_m w_m h̃_{m,a}ᴴ Z_m[:,a]`,
//! `A_ab = P_ab Σ_m w_m h̃_{m,a}ᴴ h̃_{m,b}`. By the envelope theorem the gradient in user `k`'s
//! parameters is `2 Σ_m w_m Re(ĝ_k* ∂h̃_{m,k}ᴴ r_{m,k})`, `r_{m,k} = Z_m[:,k] − Σ_b ĝ_b h̃_{m,b} P_kb`.
//!
//! **Search.** Algorithm 1's estimates (labelled by pilot) start the search. `pilot-clock`: the
//! delay of each user by an FFT over the subcarriers (the likelihood is periodic in `ε` with period
//! `1/Δf`, which is harmless since `δ` is a nuisance), then alternating Gauss–Newton sweeps on the
//! exact model in `(d, θ, ε)`. `pilot-gain`: the range comb of period `c/Δf` is searched tooth by
//! tooth around the `pilot-clock` estimate (over `±window_sigmas` observed-information standard
//! deviations of the curvature-only range), each tooth screened by a few Gauss–Newton steps, the
//! best refined, then alternating sweeps in `(d, θ)`.

#![allow(non_snake_case)]

use std::f64::consts::TAU;
use std::sync::Arc;
use std::time::Instant;

use faer::linalg::solvers::Solve;
use faer::{Mat, Side, c64};
use hybrid_array::{CombineScratch, CombinedSteering, Combiner, RangeColumn};
use nf_channel::steering::{path_gain, wavenumber};
use nf_channel::{Pilots, Polar, SPEED_OF_LIGHT_M_PER_S, Scenario, Ula, UserGeometry};
use rand::Rng;
use rustfft::{Fft, FftPlanner};

use crate::observe::combined_snapshots;
use crate::{MleError, Observation, SearchRegion};

const C: f64 = SPEED_OF_LIGHT_M_PER_S;

/// The sufficient statistics of one observation for a receiver that knows the pilots
/// (docs/model.md §11): the despread statistics `Z_m = Σ_l y_m(l) c(l)ᴴ` (`N_d × K` per
/// subcarrier), the pilot Gram `P_ab = Σ_l c_a(l)* c_b(l)` made exactly Hermitian, and the weights
/// `w_m = 1/σ'_m²` (inverse combined noise variances, known to the receiver).
#[derive(Debug, Clone, PartialEq)]
pub struct PilotData {
    rf_chains: usize,
    users: usize,
    /// `[m][k][i]`.
    despread: Vec<c64>,
    gram: Mat<c64>,
    weights: Vec<f64>,
}

impl PilotData {
    /// From the combined snapshots `Y_m` (`N_d × L`), the pilots and the combined noise variances
    /// `σ'_m² = N_t N_s σ_m²` (one per subcarrier).
    ///
    /// # Errors
    /// [`MleError::Mismatch`] if the shapes disagree, [`MleError::InvalidParameter`] for a noise
    /// variance that is not finite and positive.
    pub fn from_snapshots(
        y: &[Mat<c64>],
        pilots: &Pilots,
        combined_noise_variances: &[f64],
    ) -> Result<Self, MleError> {
        if y.len() != combined_noise_variances.len() || y.is_empty() {
            return Err(MleError::Mismatch {
                what: "snapshot blocks vs noise variances (subcarriers)",
                expected: combined_noise_variances.len(),
                got: y.len(),
            });
        }
        let (nd, l) = (y[0].nrows(), pilots.snapshots());
        if let Some(bad) = y.iter().find(|b| b.nrows() != nd || b.ncols() != l) {
            return Err(MleError::Mismatch {
                what: "snapshot block shape vs pilots (chains x snapshots)",
                expected: nd * l,
                got: bad.nrows() * bad.ncols(),
            });
        }
        if let Some(&v) = combined_noise_variances.iter().find(|v| !(v.is_finite() && **v > 0.0)) {
            return Err(MleError::InvalidParameter {
                name: "combined noise variance",
                value: v,
                constraint: "must be finite and > 0",
            });
        }
        let k = pilots.users();
        let ch = pilots.symbols().adjoint();
        let mut despread = Vec::with_capacity(y.len() * k * nd);
        for b in y {
            let z = b * ch;
            for u in 0..k {
                despread.extend((0..nd).map(|i| z[(i, u)]));
            }
        }
        let g = pilots.gram();
        let gram = Mat::from_fn(k, k, |a, b| {
            if a == b { c64::new(g[(a, a)].re, 0.0) } else { 0.5 * (g[(a, b)] + g[(b, a)].conj()) }
        });
        Ok(Self {
            rf_chains: nd,
            users: k,
            despread,
            gram,
            weights: combined_noise_variances.iter().map(|v| 1.0 / v).collect(),
        })
    }

    /// `Z_m[:, k]`.
    pub fn despread_column(&self, m: usize, k: usize) -> &[c64] {
        let lo = (m * self.users + k) * self.rf_chains;
        &self.despread[lo..lo + self.rf_chains]
    }

    /// The pilot Gram `P` (`K × K`, exactly Hermitian).
    pub fn gram(&self) -> &Mat<c64> {
        &self.gram
    }

    /// `w_m = 1/σ'_m²`, per subcarrier.
    pub fn weights(&self) -> &[f64] {
        &self.weights
    }

    /// Number of users (pilots) `K`.
    pub fn users(&self) -> usize {
        self.users
    }

    /// Number of subcarriers `M`.
    pub fn subcarriers(&self) -> usize {
        self.weights.len()
    }

    /// `N_d`.
    pub fn rf_chains(&self) -> usize {
        self.rf_chains
    }
}

/// One synthesised trial that both Algorithm 1 and the pilot estimators can use: the sample
/// covariances, the pilot symbols and the despread statistics of the same snapshots.
#[derive(Debug, Clone)]
pub struct PilotTrial {
    /// What Algorithm 1 sees: bit for bit [`crate::synthesize`]'s result for the same stream.
    pub observation: Observation,
    /// The pilot symbols `c_k(l)`.
    pub pilots: Pilots,
    /// What the pilot estimators see.
    pub data: PilotData,
}

/// [`crate::synthesize`] keeping the pilots: the same draws in the same order (pilots, then
/// noise; docs/model.md §5), so `observation` equals `synthesize`'s bit for bit, plus the despread
/// statistics of the same snapshots.
pub fn synthesize_trial<R: Rng + ?Sized>(
    sc: &Scenario,
    comb: &Combiner,
    rng: &mut R,
) -> Result<PilotTrial, MleError> {
    let pilots = Pilots::random(sc.users().len(), sc.snapshots(), rng);
    let y = combined_snapshots(sc, comb, &pilots, rng);
    let observation = Observation::from_snapshots(&y);
    let nv: Vec<f64> = sc.noise_variances().iter().map(|v| v * comb.gain()).collect();
    let data = PilotData::from_snapshots(&y, &pilots, &nv)?;
    Ok(PilotTrial { observation, pilots, data })
}

/// Which nuisances the pilot estimator has (docs/model.md §11).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PilotModel {
    /// `pilot-gain`: one complex gain per user; the transmit time is known (`ε_k = d_k/c`).
    Gain,
    /// `pilot-clock`: a complex gain and a clock offset `δ_k` per user.
    Clock,
}

impl PilotModel {
    /// The CLI name (`pilot-gain`, `pilot-clock`).
    pub fn name(self) -> &'static str {
        match self {
            PilotModel::Gain => "pilot-gain",
            PilotModel::Clock => "pilot-clock",
        }
    }
}

/// Knobs of the pilot estimators.
#[derive(Debug, Clone, PartialEq)]
pub struct PilotParams {
    /// Alternating sweeps over the users at most.
    pub max_sweeps: usize,
    /// Stop sweeping when no estimate moves by more than this, metres.
    pub tol_m: f64,
    /// Gauss–Newton iterations per refinement at most.
    pub max_newton: usize,
    /// Gauss–Newton iterations given to each comb tooth before the best is refined.
    pub screen_newton: usize,
    /// Half-width of the comb search of `pilot-gain`, in observed-information standard deviations
    /// of the curvature-only (`pilot-clock`) range.
    pub window_sigmas: f64,
    /// Teeth searched on each side of the central one at most.
    pub max_teeth: usize,
}

impl Default for PilotParams {
    fn default() -> Self {
        Self {
            max_sweeps: 10,
            tol_m: 1e-6,
            max_newton: 30,
            screen_newton: 3,
            window_sigmas: 5.0,
            max_teeth: 64,
        }
    }
}

/// One user's parameters in the pilot model: position and group delay `ε = d/c + δ`, seconds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PilotUser {
    /// Position.
    pub position: Polar,
    /// Group delay `ε_k`, seconds (for `pilot-gain`, `d_k/c`).
    pub delay_s: f64,
}

impl PilotUser {
    /// The clock offset `δ = ε − d/c`, seconds.
    pub fn clock_offset_s(&self) -> f64 {
        self.delay_s - self.position.range_m / C
    }
}

/// What a pilot estimator returns.
#[derive(Debug, Clone, PartialEq)]
pub struct PilotEstimate {
    /// The model.
    pub model: PilotModel,
    /// Per pilot (user `k` sent pilot `k`): position and group delay.
    pub users: Vec<PilotUser>,
    /// The concentrated log-likelihood `J` at the estimate.
    pub log_likelihood: f64,
    /// Alternating sweeps run after the initialisation.
    pub sweeps: usize,
    /// True if the last sweep moved no estimate by more than `tol_m`.
    pub converged: bool,
    /// Comb teeth screened per user (`pilot-gain`; 0 for `pilot-clock`).
    pub teeth: Vec<usize>,
    /// Observed-information standard deviation of the curvature-only range per user, metres
    /// (from the `pilot-clock` stage; sets the comb window of `pilot-gain`); `None` where the
    /// information matrix is not positive definite (then `max_teeth` teeth are searched).
    pub curvature_range_std_m: Vec<Option<f64>>,
    /// For `pilot-gain`: the `pilot-clock` stage it started from (bit for bit the `pilot-clock`
    /// estimate of the same data and start) and the seconds spent up to its end.
    pub clock_stage: Option<(Vec<PilotUser>, f64)>,
    /// Wall time, seconds.
    pub seconds: f64,
}

/// A user's columns `h̃_m` and derivatives, `[m][i]` each.
#[derive(Debug, Clone, Default)]
struct Columns {
    h: Vec<c64>,
    dd: Vec<c64>,
    dt: Vec<c64>,
    de: Vec<c64>,
}

/// The value, gradient and Gauss–Newton information of one user's step.
struct Local {
    value: f64,
    grad: [f64; 3],
    info: [[f64; 3]; 3],
    params: usize,
}

/// A reusable pilot localiser for one array and combiner.
pub struct PilotLocalizer {
    params: PilotParams,
    offsets_hz: Vec<f64>,
    spacing_hz: f64,
    geom: UserGeometry,
    steer: CombinedSteering,
    scratch: CombineScratch,
    cur: Columns,
    others: Vec<Vec<c64>>,
    fft: Option<Arc<dyn Fft<f64>>>,
    fft_buf: Vec<c64>,
}

impl std::fmt::Debug for PilotLocalizer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PilotLocalizer").field("params", &self.params).finish_non_exhaustive()
    }
}

fn dot(x: &[c64], y: &[c64]) -> c64 {
    x.iter().zip(y).map(|(a, b)| a.conj() * b).sum()
}

impl PilotLocalizer {
    /// A localiser for `comb` (its subcarriers set the delay grid and the comb period `c/Δf`).
    ///
    /// # Errors
    /// [`MleError::InvalidParameter`] for a tolerance or window that is not finite and positive,
    /// or no Gauss–Newton iteration.
    pub fn new(comb: &Combiner, params: PilotParams) -> Result<Self, MleError> {
        let bad = |name, value, constraint| Err(MleError::InvalidParameter { name, value, constraint });
        if !(params.tol_m.is_finite() && params.tol_m > 0.0) {
            return bad("tol_m", params.tol_m, "must be > 0");
        }
        if !(params.window_sigmas.is_finite() && params.window_sigmas > 0.0) {
            return bad("window_sigmas", params.window_sigmas, "must be > 0");
        }
        if params.max_newton == 0 {
            return bad("max_newton", 0.0, "must be >= 1");
        }
        let f = comb.frequencies_hz();
        let mm = f.len();
        let centre = 0.5 * (f[0] + f[mm - 1]);
        let spacing_hz = if mm > 1 { (f[mm - 1] - f[0]) / (mm - 1) as f64 } else { 0.0 };
        let (fft, fft_buf) = if mm > 1 {
            let g = (8 * mm).max(64).next_power_of_two();
            (Some(FftPlanner::new().plan_fft_inverse(g)), vec![c64::new(0.0, 0.0); g])
        } else {
            (None, Vec::new())
        };
        Ok(Self {
            params,
            offsets_hz: f.iter().map(|x| x - centre).collect(),
            spacing_hz,
            geom: UserGeometry::default(),
            steer: CombinedSteering::default(),
            scratch: CombineScratch::default(),
            cur: Columns::default(),
            others: Vec::new(),
            fft,
            fft_buf,
        })
    }

    /// The range period of the `pilot-gain` likelihood, `c/Δf`, metres (`∞` for one subcarrier).
    pub fn comb_period_m(&self) -> f64 {
        if self.spacing_hz > 0.0 { C / self.spacing_hz } else { f64::INFINITY }
    }

    /// Fills `out` with `h̃_m` (and, with `derivs`, `∂h̃/∂d` without its `−h̃/d` part, `∂h̃/∂θ`,
    /// `∂h̃/∂ε`) for `user`. The `−h̃/d` part of the range derivative (from `α ∝ 1/d`) is a
    /// multiple of `h̃_k` over all `m`, orthogonal to the residual at the concentrated gains and
    /// removed by the gain's Schur complement, so leaving it out changes neither the gradient nor
    /// the Gauss–Newton information (docs/model.md §11).
    fn columns(&mut self, ula: &Ula, comb: &Combiner, user: PilotUser, tied: bool, derivs: bool) -> Columns {
        let mut out = std::mem::take(&mut self.cur);
        let d = user.position.range_m;
        if derivs {
            self.geom.update(ula, user.position);
        } else {
            self.geom.update_distances(ula, user.position);
        }
        let range = if derivs { RangeColumn::Curvature } else { RangeColumn::None };
        comb.combine_user(&self.geom, range, &mut self.steer, &mut self.scratch);
        let eps = if tied { d / C } else { user.delay_s };
        for v in [&mut out.h, &mut out.dd, &mut out.dt, &mut out.de] {
            v.clear();
        }
        for (m, &f) in comb.frequencies_hz().iter().enumerate() {
            let off = self.offsets_hz[m];
            let c0 = c64::from_polar(path_gain(f, d), -TAU * off * eps);
            let start = out.h.len();
            out.h.extend(self.steer.phasor(m).iter().map(|q| c0 * q));
            if derivs {
                let jk = c64::new(0.0, -wavenumber(f)) * c0;
                let je = c64::new(0.0, -TAU * off);
                let tie = if tied { je / C } else { c64::new(0.0, 0.0) };
                let h = &out.h[start..];
                out.dd.extend(self.steer.range_weighted(m).iter().zip(h).map(|(q, h)| jk * q + tie * h));
                out.dt.extend(self.steer.angle_weighted(m).iter().map(|q| jk * q));
                out.de.extend(h.iter().map(|h| je * h));
            }
        }
        out
    }

    /// The concentrated gains `ĝ = A⁻¹b` and `J = Re(bᴴĝ)` for the columns `h(j)` of every user;
    /// `None` if `A` is not positive definite (dependent users).
    fn gains<'a>(data: &PilotData, h: &dyn Fn(usize) -> &'a [c64]) -> Option<(Vec<c64>, f64)> {
        let (k, nd, mm) = (data.users(), data.rf_chains(), data.subcarriers());
        let w = data.weights();
        let mut a = Mat::<c64>::zeros(k, k);
        let mut b = Mat::<c64>::zeros(k, 1);
        for m in 0..mm {
            for i in 0..k {
                let hi = &h(i)[m * nd..(m + 1) * nd];
                b[(i, 0)] += w[m] * dot(hi, data.despread_column(m, i));
                for j in i..k {
                    let v = w[m] * dot(hi, &h(j)[m * nd..(m + 1) * nd]);
                    a[(i, j)] += v;
                }
            }
        }
        let p = data.gram();
        for i in 0..k {
            a[(i, i)] = c64::new(a[(i, i)].re * p[(i, i)].re, 0.0);
            for j in i + 1..k {
                let v = a[(i, j)] * p[(i, j)];
                a[(i, j)] = v;
                a[(j, i)] = v.conj();
            }
        }
        let g = a.llt(Side::Lower).ok()?.solve(&b);
        let gv: Vec<c64> = (0..k).map(|i| g[(i, 0)]).collect();
        let j: f64 = (0..k).map(|i| (b[(i, 0)].conj() * gv[i]).re).sum();
        (j.is_finite() && gv.iter().all(|z| z.re.is_finite() && z.im.is_finite())).then_some((gv, j))
    }

    /// Stores `h̃` of every user but `k` (fixed during `k`'s step).
    fn prepare_others(&mut self, ula: &Ula, comb: &Combiner, users: &[PilotUser], tied: &[bool], k: usize) {
        self.others.resize(users.len(), Vec::new());
        for j in 0..users.len() {
            if j != k {
                let cols = self.columns(ula, comb, users[j], tied[j], false);
                self.others[j].clone_from(&cols.h);
                self.cur = cols;
            }
        }
    }

    /// `J` with user `k` at `user` (the others as prepared).
    fn value(
        &mut self,
        ula: &Ula,
        comb: &Combiner,
        data: &PilotData,
        k: usize,
        user: PilotUser,
        tied: bool,
    ) -> f64 {
        let cols = self.columns(ula, comb, user, tied, false);
        let r = Self::gains(data, &|j| if j == k { &cols.h } else { &self.others[j] })
            .map_or(f64::NEG_INFINITY, |x| x.1);
        self.cur = cols;
        r
    }

    /// `J`, its gradient in `(d, θ[, ε])` and the Gauss–Newton information (the Fisher information
    /// of user `k`'s parameters with its gain concentrated, at the current gains).
    fn local(
        &mut self,
        ula: &Ula,
        comb: &Combiner,
        data: &PilotData,
        k: usize,
        user: PilotUser,
        tied: bool,
    ) -> Option<Local> {
        let cols = self.columns(ula, comb, user, tied, true);
        let (nd, mm) = (data.rf_chains(), data.subcarriers());
        let hs = |j: usize| -> &[c64] { if j == k { &cols.h } else { &self.others[j] } };
        let res = Self::gains(data, &hs);
        let out = res.map(|(g, value)| {
            let params = if tied || mm == 1 { 2 } else { 3 };
            let ders: [&[c64]; 3] = [&cols.dd, &cols.dt, &cols.de];
            let p = data.gram();
            let w = data.weights();
            let mut grad = [0.0; 3];
            let mut raw = [[c64::new(0.0, 0.0); 3]; 3];
            let mut cu = [c64::new(0.0, 0.0); 3];
            let mut nu = 0.0;
            let mut r = vec![c64::new(0.0, 0.0); nd];
            for m in 0..mm {
                let s = m * nd..(m + 1) * nd;
                r.copy_from_slice(data.despread_column(m, k));
                for (b, gb) in g.iter().enumerate() {
                    let coef = gb * p[(k, b)];
                    for (ri, hi) in r.iter_mut().zip(&hs(b)[s.clone()]) {
                        *ri -= coef * hi;
                    }
                }
                let u = &cols.h[s.clone()];
                nu += w[m] * u.iter().map(|z| z.norm_sqr()).sum::<f64>();
                for i in 0..params {
                    let di = &ders[i][s.clone()];
                    grad[i] += 2.0 * w[m] * (g[k].conj() * dot(di, &r)).re;
                    cu[i] += w[m] * dot(di, u);
                    for j in i..params {
                        raw[i][j] += w[m] * dot(di, &ders[j][s.clone()]);
                    }
                }
            }
            let scale = 2.0 * p[(k, k)].re * g[k].norm_sqr();
            let mut info = [[0.0; 3]; 3];
            for i in 0..params {
                for j in i..params {
                    let v = scale * (raw[i][j].re - (cu[i] * cu[j].conj()).re / nu);
                    info[i][j] = v;
                    info[j][i] = v;
                }
            }
            Local { value, grad, info, params }
        });
        self.cur = cols;
        out
    }

    /// Solves `F Δ = g` for the first `n` parameters, Jacobi-scaled; `None` if `F` is not
    /// positive definite.
    fn solve(info: &[[f64; 3]; 3], grad: &[f64; 3], n: usize) -> Option<[f64; 3]> {
        let s: Vec<f64> = (0..n).map(|i| info[i][i].sqrt()).collect();
        if s.iter().any(|v| !(v.is_finite() && *v > 0.0)) {
            return None;
        }
        let f = Mat::from_fn(n, n, |i, j| info[i][j] / (s[i] * s[j]));
        let rhs = Mat::from_fn(n, 1, |i, _| grad[i] / s[i]);
        let x = f.llt(Side::Lower).ok()?.solve(&rhs);
        let mut out = [0.0; 3];
        for i in 0..n {
            out[i] = x[(i, 0)] / s[i];
        }
        out.iter().all(|v| v.is_finite()).then_some(out)
    }

    /// Gauss–Newton ascent with backtracking on the exact `J` for user `k` from `start`; returns
    /// the point, its `J` and its information matrix (`None` if it could not be formed).
    #[allow(clippy::too_many_arguments)]
    fn newton(
        &mut self,
        ula: &Ula,
        comb: &Combiner,
        data: &PilotData,
        region: &SearchRegion,
        k: usize,
        start: PilotUser,
        tied: bool,
        iterations: usize,
    ) -> (PilotUser, f64, Option<Local>) {
        let mut x = PilotUser { position: region.clamp(start.position), ..start };
        let mut last = None;
        for _ in 0..iterations {
            let Some(loc) = self.local(ula, comb, data, k, x, tied) else { break };
            let Some(step) = Self::solve(&loc.info, &loc.grad, loc.params) else {
                last = Some(loc);
                break;
            };
            let decrement: f64 = (0..loc.params).map(|i| step[i] * loc.grad[i]).sum();
            let value = loc.value;
            last = Some(loc);
            if !(decrement > 1e-10) {
                break;
            }
            let mut t = 1.0;
            let mut moved = false;
            for _ in 0..30 {
                let p = region
                    .clamp(Polar::new(x.position.range_m + t * step[0], x.position.angle_rad + t * step[1]));
                let y = PilotUser { position: p, delay_s: x.delay_s + t * step[2] };
                if self.value(ula, comb, data, k, y, tied) > value {
                    x = y;
                    moved = true;
                    break;
                }
                t *= 0.5;
            }
            if !moved {
                break;
            }
        }
        let final_local = self.local(ula, comb, data, k, x, tied).or(last);
        let v = final_local.as_ref().map_or(f64::NEG_INFINITY, |l| l.value);
        if tied {
            x.delay_s = x.position.range_m / C;
        }
        (x, v, final_local)
    }

    /// The single-user delay profile of pilot `k` at `pos`: the best `ε` on the FFT grid (the
    /// representative nearest `d/c`) and the value `|Σ_m e^{j2π(f_m−f_c)ε} u_m|² / (P_kk Σ_m w_m|h̃_m|²)`,
    /// `u_m = w_m h̃_m(ε=0)ᴴ Z_m[:,k]`.
    fn delay_profile(
        &mut self,
        ula: &Ula,
        comb: &Combiner,
        data: &PilotData,
        k: usize,
        pos: Polar,
    ) -> (f64, f64) {
        let zero = PilotUser { position: pos, delay_s: 0.0 };
        let cols = self.columns(ula, comb, zero, false, false);
        let (nd, mm) = (data.rf_chains(), data.subcarriers());
        let w = data.weights();
        let norm: f64 = (0..mm)
            .map(|m| w[m] * cols.h[m * nd..(m + 1) * nd].iter().map(|z| z.norm_sqr()).sum::<f64>())
            .sum::<f64>()
            * data.gram()[(k, k)].re;
        let u: Vec<c64> =
            (0..mm).map(|m| w[m] * dot(&cols.h[m * nd..(m + 1) * nd], data.despread_column(m, k))).collect();
        self.cur = cols;
        let Some(fft) = self.fft.clone() else {
            let s: c64 = u.iter().sum();
            return (pos.range_m / C, s.norm_sqr() / norm);
        };
        let g = self.fft_buf.len();
        self.fft_buf.fill(c64::new(0.0, 0.0));
        self.fft_buf[..mm].copy_from_slice(&u);
        fft.process(&mut self.fft_buf);
        let (mut best, mut bv) = (0, f64::NEG_INFINITY);
        for (j, z) in self.fft_buf.iter().enumerate() {
            if z.norm_sqr() > bv {
                bv = z.norm_sqr();
                best = j;
            }
        }
        let period = 1.0 / self.spacing_hz;
        let eps0 = best as f64 / g as f64 * period;
        let n = ((pos.range_m / C - eps0) / period).round();
        (eps0 + n * period, bv / norm)
    }

    /// Localises the users of `data` (user `k` sent pilot `k`) under `model`, starting from
    /// Algorithm 1's estimates `start` (any order; they are assigned to the pilots greedily by the
    /// delay-profile value) within `region`.
    ///
    /// # Errors
    /// [`MleError::Mismatch`] if `start` and the pilots disagree in number or the data does not fit
    /// the combiner, [`MleError::EmptyRegion`] for an invalid region, [`MleError::DependentSteering`]
    /// if the gains cannot be concentrated at the start.
    pub fn localize(
        &mut self,
        ula: &Ula,
        comb: &Combiner,
        data: &PilotData,
        start: &[Polar],
        region: &SearchRegion,
        model: PilotModel,
    ) -> Result<PilotEstimate, MleError> {
        let t0 = Instant::now();
        region.validate()?;
        let k_users = data.users();
        if start.len() != k_users || k_users == 0 {
            return Err(MleError::Mismatch {
                what: "start positions vs pilots",
                expected: k_users,
                got: start.len(),
            });
        }
        if data.subcarriers() != comb.subcarriers() || data.rf_chains() != comb.partition().rf_chains() {
            return Err(MleError::Mismatch {
                what: "pilot data vs combiner (subcarriers x chains)",
                expected: comb.subcarriers() * comb.partition().rf_chains(),
                got: data.subcarriers() * data.rf_chains(),
            });
        }
        // Assign the start positions to the pilots (greedy on the delay-profile value).
        let mut scores = Vec::with_capacity(k_users * k_users);
        for (j, &p) in start.iter().enumerate() {
            for k in 0..k_users {
                let (eps, v) = self.delay_profile(ula, comb, data, k, region.clamp(p));
                scores.push((v, j, k, eps));
            }
        }
        scores.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
        let mut users = vec![None; k_users];
        let mut used = vec![false; k_users];
        for &(_, j, k, eps) in &scores {
            if users[k].is_none() && !used[j] {
                users[k] = Some(PilotUser { position: region.clamp(start[j]), delay_s: eps });
                used[j] = true;
            }
        }
        let mut users: Vec<PilotUser> =
            users.into_iter().map(|u| u.expect("every pilot gets a start")).collect();
        // pilot-clock: alternating Gauss–Newton sweeps in (d, θ, ε).
        let mut tied = vec![false; k_users];
        let (mut sweeps, mut converged, mut value) =
            self.sweeps(ula, comb, data, region, &mut users, &tied)?;
        let mut std_d = vec![None; k_users];
        for k in 0..k_users {
            self.prepare_others(ula, comb, &users, &tied, k);
            if let Some(loc) = self.local(ula, comb, data, k, users[k], false) {
                std_d[k] = Self::range_std(&loc);
            }
        }
        let mut teeth = vec![0; k_users];
        let mut clock_stage = None;
        if model == PilotModel::Gain {
            clock_stage = Some((users.clone(), t0.elapsed().as_secs_f64()));
            let period = self.comb_period_m();
            for k in 0..k_users {
                self.prepare_others(ula, comb, &users, &tied, k);
                let u = users[k];
                let mut cands = vec![u.position];
                if period.is_finite() {
                    let half = match std_d[k] {
                        Some(s) => ((self.params.window_sigmas * s / period).ceil().min(1e9) as usize)
                            .clamp(1, self.params.max_teeth),
                        None => self.params.max_teeth,
                    };
                    let n0 = ((u.position.range_m / C - u.delay_s) * self.spacing_hz).round();
                    cands = (-(half as i64)..=half as i64)
                        .map(|n| C * (u.delay_s + (n0 + n as f64) / self.spacing_hz))
                        .filter(|d| *d > 0.0 && region.contains(Polar::new(*d, u.position.angle_rad)))
                        .map(|d| Polar::new(d, u.position.angle_rad))
                        .collect();
                    if cands.is_empty() {
                        cands.push(u.position);
                    }
                }
                teeth[k] = cands.len();
                let mut best: Option<(f64, PilotUser)> = None;
                for p in cands {
                    let s = PilotUser { position: p, delay_s: p.range_m / C };
                    let (x, v, _) =
                        self.newton(ula, comb, data, region, k, s, true, self.params.screen_newton);
                    if best.is_none_or(|(bv, _)| v > bv) {
                        best = Some((v, x));
                    }
                }
                let (_, x) = best.expect("at least one tooth");
                let (x, _, _) = self.newton(ula, comb, data, region, k, x, true, self.params.max_newton);
                users[k] = x;
                tied[k] = true;
            }
            (sweeps, converged, value) = self.sweeps(ula, comb, data, region, &mut users, &tied)?;
        }
        if !value.is_finite() {
            return Err(MleError::DependentSteering { subcarrier: 0 });
        }
        Ok(PilotEstimate {
            model,
            users,
            log_likelihood: value,
            sweeps,
            converged,
            teeth,
            curvature_range_std_m: std_d,
            clock_stage,
            seconds: t0.elapsed().as_secs_f64(),
        })
    }

    /// `sqrt((F⁻¹)_dd)` of a `pilot-clock` step: the curvature-only range standard deviation.
    fn range_std(loc: &Local) -> Option<f64> {
        let n = loc.params;
        let f = Mat::from_fn(n, n, |i, j| loc.info[i][j]);
        let s: Vec<f64> = (0..n).map(|i| f[(i, i)].sqrt()).collect();
        let fs = Mat::from_fn(n, n, |i, j| f[(i, j)] / (s[i] * s[j]));
        let e0 = Mat::from_fn(n, 1, |i, _| if i == 0 { 1.0 } else { 0.0 });
        match fs.llt(Side::Lower) {
            Ok(l) => {
                let x = l.solve(&e0);
                let v = x[(0, 0)] / (s[0] * s[0]);
                (v.is_finite() && v > 0.0).then(|| v.sqrt())
            }
            Err(_) => None,
        }
    }

    /// Alternating sweeps: each user refined with the others fixed, until no estimate moves by
    /// more than `tol_m` (the first sweep always runs).
    fn sweeps(
        &mut self,
        ula: &Ula,
        comb: &Combiner,
        data: &PilotData,
        region: &SearchRegion,
        users: &mut [PilotUser],
        tied: &[bool],
    ) -> Result<(usize, bool, f64), MleError> {
        let mut value = f64::NEG_INFINITY;
        for sweep in 1..=self.params.max_sweeps.max(1) {
            let mut moved: f64 = 0.0;
            for k in 0..users.len() {
                self.prepare_others(ula, comb, users, tied, k);
                let (x, v, _) =
                    self.newton(ula, comb, data, region, k, users[k], tied[k], self.params.max_newton);
                moved = moved.max(x.position.to_cartesian().distance_m(users[k].position.to_cartesian()));
                users[k] = x;
                value = v;
            }
            if users.len() == 1 || moved <= self.params.tol_m {
                return Ok((sweep, true, value));
            }
        }
        Ok((self.params.max_sweeps.max(1), false, value))
    }

    /// `J` at `users` (user `k` sent pilot `k`; `tied[k]`: `ε_k = d_k/c`), for tests and
    /// diagnostics.
    pub fn log_likelihood(
        &mut self,
        ula: &Ula,
        comb: &Combiner,
        data: &PilotData,
        users: &[PilotUser],
        tied: &[bool],
    ) -> f64 {
        self.prepare_others(ula, comb, users, tied, 0);
        self.value(ula, comb, data, 0, users[0], tied[0])
    }

    /// `J` and its gradient in user `k`'s `(d, θ, ε)` (the `ε` entry is 0 when tied), for tests.
    pub fn log_likelihood_gradient(
        &mut self,
        ula: &Ula,
        comb: &Combiner,
        data: &PilotData,
        users: &[PilotUser],
        tied: &[bool],
        k: usize,
    ) -> Option<(f64, [f64; 3])> {
        self.prepare_others(ula, comb, users, tied, k);
        self.local(ula, comb, data, k, users[k], tied[k]).map(|l| {
            let mut g = l.grad;
            if tied[k] {
                g[2] = 0.0;
            }
            (l.value, g)
        })
    }
}

/// One Monte Carlo trial of a pilot estimator (docs/model.md §9, §11): the trial of
/// [`crate::montecarlo::run_trial`] (same stream `trial_rng(seed, trial)`, same observation),
/// Algorithm 1 for the start, then the pilot estimator. The estimates are labelled by pilot, so
/// `estimates[k]` is compared with user `k` without any matching. `seconds` covers synthesis,
/// Algorithm 1 and the pilot stage.
#[allow(clippy::too_many_arguments)] // run_trial's arguments plus the pilot localiser and model
pub fn run_pilot_trial(
    sc: &Scenario,
    comb: &Combiner,
    loc: &mut crate::Localizer,
    ploc: &mut PilotLocalizer,
    region: &SearchRegion,
    seed: u64,
    trial: usize,
    model: PilotModel,
) -> Result<PilotTrialOutcome, MleError> {
    let t0 = Instant::now();
    let mut rng = nf_channel::trial_rng(seed, trial as u64);
    let tr = synthesize_trial(sc, comb, &mut rng)?;
    let (start, _) = loc.localize(sc.ula(), comb, &tr.observation, sc.users().len(), region)?;
    let ap_seconds = t0.elapsed().as_secs_f64();
    let est = ploc.localize(sc.ula(), comb, &tr.data, &start, region, model)?;
    let estimates: Vec<Polar> = est.users.iter().map(|u| u.position).collect();
    let errors = |e: &[Polar]| -> Vec<[f64; 2]> {
        e.iter()
            .zip(sc.users())
            .map(|(e, u)| {
                let (a, b) = (e.to_cartesian(), u.to_cartesian());
                [a.x_m - b.x_m, a.y_m - b.y_m]
            })
            .collect()
    };
    let errors_xy_m = errors(&estimates);
    let outcome = crate::montecarlo::TrialOutcome {
        trial,
        estimates,
        errors_xy_m,
        seconds: t0.elapsed().as_secs_f64(),
    };
    let start_errors_xy_m = errors(&crate::montecarlo::match_users(sc.users(), &start));
    let clock_stage = est.clock_stage.as_ref().map(|(u, secs)| {
        let p: Vec<Polar> = u.iter().map(|x| x.position).collect();
        (
            errors(&p),
            p.iter().zip(sc.users()).map(|(a, b)| a.range_m - b.range_m).collect(),
            ap_seconds + secs,
        )
    });
    Ok(PilotTrialOutcome { outcome, estimate: est, start_errors_xy_m, ap_seconds, clock_stage })
}

/// What [`run_pilot_trial`] returns.
#[derive(Debug, Clone, PartialEq)]
pub struct PilotTrialOutcome {
    /// The pilot estimator's outcome (estimates by pilot, errors, seconds of the whole trial).
    pub outcome: crate::montecarlo::TrialOutcome,
    /// The pilot estimate itself.
    pub estimate: PilotEstimate,
    /// Algorithm 1's errors on the same trial (matched to the users), metres.
    pub start_errors_xy_m: Vec<[f64; 2]>,
    /// Seconds of synthesis + Algorithm 1.
    pub ap_seconds: f64,
    /// For `pilot-gain`: its `pilot-clock` stage's Cartesian errors, range errors (metres) and the
    /// seconds up to its end (from the start of the trial).
    pub clock_stage: Option<(Vec<[f64; 2]>, Vec<f64>, f64)>,
}

/// Summary of a Monte Carlo run of a pilot estimator (the bounds are the caller's: each
/// estimator is compared with its own bound, docs/model.md §11).
#[derive(Debug, Clone, PartialEq)]
pub struct PilotSummary {
    /// The estimator.
    pub model: PilotModel,
    /// Number of trials.
    pub trials: usize,
    /// `(1/K) Σ_k RMSE_k`, metres.
    pub rmse_m: f64,
    /// `RMSE_k`, metres.
    pub rmse_per_user_m: Vec<f64>,
    /// Mean Cartesian error per user, metres.
    pub bias_xy_m: Vec<[f64; 2]>,
    /// The comb period `c/Δf`, metres.
    pub comb_period_m: f64,
    /// Fraction of (trial, user) pairs whose range error exceeds half a comb period: the trials
    /// that miss by whole periods.
    pub period_miss_fraction: f64,
    /// RMSE over users of the trials that miss no period (`None` if every trial misses), metres.
    pub rmse_without_misses_m: Option<f64>,
    /// Median wall time of one trial (synthesis + Algorithm 1 + the pilot stage), seconds.
    pub seconds_per_trial: f64,
    /// Algorithm 1 on the same trials (its RMSE over users, matched), metres.
    pub start_rmse_m: f64,
    /// Algorithm 1's `RMSE_k`, metres.
    pub start_rmse_per_user_m: Vec<f64>,
    /// Median seconds of synthesis + Algorithm 1.
    pub start_seconds_per_trial: f64,
    /// For `pilot-gain`: its `pilot-clock` stage (bit for bit the `pilot-clock` estimator on the
    /// same trials): RMSE over users, `RMSE_k`, the empirical range standard deviation per user
    /// (metres) and the median seconds of a `pilot-clock` trial.
    pub clock_stage: Option<ClockStageSummary>,
    /// Every trial, in order.
    pub outcomes: Vec<crate::montecarlo::TrialOutcome>,
}

/// The `pilot-clock` stage of a `pilot-gain` run (see [`PilotSummary::clock_stage`]).
#[derive(Debug, Clone, PartialEq)]
pub struct ClockStageSummary {
    /// RMSE over users, metres.
    pub rmse_m: f64,
    /// `RMSE_k`, metres.
    pub rmse_per_user_m: Vec<f64>,
    /// Sample standard deviation of the range error per user, metres.
    pub range_std_m: Vec<f64>,
    /// Median seconds of synthesis + Algorithm 1 + the `pilot-clock` stage.
    pub seconds_per_trial: f64,
}

/// Runs `params.trials` trials of a pilot estimator on the same streams as
/// [`crate::montecarlo::run`], in parallel, collected in trial order (so the result does not
/// depend on the thread count).
///
/// # Errors
/// As [`crate::montecarlo::run`], and those of [`PilotLocalizer::new`].
pub fn run_pilot(
    sc: &Scenario,
    analog: &hybrid_array::AnalogConfig,
    params: &crate::montecarlo::McParams,
    pilot: &PilotParams,
    model: PilotModel,
) -> Result<PilotSummary, MleError> {
    use rayon::prelude::*;
    let comb = Combiner::new(analog, sc.band());
    let region = params.region.unwrap_or_else(|| SearchRegion::default_for(sc.ula(), sc.band()));
    region.validate()?;
    if params.trials == 0 {
        return Err(MleError::InvalidParameter { name: "trials", value: 0.0, constraint: "must be >= 1" });
    }
    let k = sc.users().len();
    if k >= comb.partition().rf_chains() {
        return Err(MleError::TooManyUsers { users: k, rf_chains: comb.partition().rf_chains() });
    }
    let _ = crate::Localizer::new(sc.ula(), &comb, params.ap.clone())?;
    let period = PilotLocalizer::new(&comb, pilot.clone())?.comb_period_m();
    let work = || -> Result<Vec<PilotTrialOutcome>, MleError> {
        (0..params.trials)
            .into_par_iter()
            .with_min_len(4)
            .map_init(
                || {
                    let a = crate::Localizer::new(sc.ula(), &comb, params.ap.clone());
                    let b = PilotLocalizer::new(&comb, pilot.clone());
                    a.and_then(|a| b.map(|b| (a, b)))
                },
                |locs, t| match locs {
                    Ok((a, b)) => run_pilot_trial(sc, &comb, a, b, &region, params.seed, t, model),
                    Err(e) => Err(e.clone()),
                },
            )
            .collect()
    };
    let records = match params.threads {
        Some(n) => rayon::ThreadPoolBuilder::new()
            .num_threads(n.max(1))
            .build()
            .map_err(|e| MleError::ThreadPool { threads: n.max(1), reason: e.to_string() })?
            .install(work)?,
        None => work()?,
    };
    let sq = |e: &[[f64; 2]]| -> Vec<f64> { e.iter().map(|e| e[0] * e[0] + e[1] * e[1]).collect() };
    let median = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let mut start = crate::montecarlo::RmseOverUsers::new(k);
    for r in &records {
        start.push(&sq(&r.start_errors_xy_m))?;
    }
    let clock_stage = if records.iter().all(|r| r.clock_stage.is_some()) {
        let mut acc = crate::montecarlo::RmseOverUsers::new(k);
        let mut range: Vec<Vec<f64>> = vec![Vec::new(); k];
        let mut secs = Vec::new();
        for (e, d, s) in records.iter().filter_map(|r| r.clock_stage.as_ref()) {
            acc.push(&sq(e))?;
            for (v, x) in range.iter_mut().zip(d) {
                v.push(*x);
            }
            secs.push(*s);
        }
        let range_std_m = range
            .iter()
            .map(|v| {
                let n = v.len() as f64;
                let mean = v.iter().sum::<f64>() / n;
                (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0).max(1.0)).sqrt()
            })
            .collect();
        Some(ClockStageSummary {
            rmse_m: acc.rmse_m()?,
            rmse_per_user_m: acc.per_user_m()?,
            range_std_m,
            seconds_per_trial: median(secs),
        })
    } else {
        None
    };
    let start_seconds_per_trial = median(records.iter().map(|r| r.ap_seconds).collect());
    let outcomes: Vec<crate::montecarlo::TrialOutcome> = records.into_iter().map(|r| r.outcome).collect();
    let t = outcomes.len() as f64;
    let mut acc = crate::montecarlo::RmseOverUsers::new(k);
    let mut clean = crate::montecarlo::RmseOverUsers::new(k);
    let mut bias = vec![[0.0; 2]; k];
    let mut misses = 0usize;
    for o in &outcomes {
        let e2: Vec<f64> = o.errors_xy_m.iter().map(|e| e[0] * e[0] + e[1] * e[1]).collect();
        acc.push(&e2)?;
        let mut missed = false;
        for (u, e) in o.errors_xy_m.iter().enumerate() {
            bias[u][0] += e[0];
            bias[u][1] += e[1];
            if (o.estimates[u].range_m - sc.users()[u].range_m).abs() > 0.5 * period {
                misses += 1;
                missed = true;
            }
        }
        if !missed {
            clean.push(&e2)?;
        }
    }
    let rmse_per_user_m = acc.per_user_m()?;
    let mut secs: Vec<f64> = outcomes.iter().map(|o| o.seconds).collect();
    secs.sort_by(f64::total_cmp);
    Ok(PilotSummary {
        model,
        trials: outcomes.len(),
        rmse_m: rmse_per_user_m.iter().sum::<f64>() / k as f64,
        rmse_per_user_m,
        bias_xy_m: bias.iter().map(|b| [b[0] / t, b[1] / t]).collect(),
        comb_period_m: period,
        period_miss_fraction: misses as f64 / (t * k as f64),
        rmse_without_misses_m: clean.rmse_m().ok(),
        seconds_per_trial: secs[secs.len() / 2],
        start_rmse_m: start.rmse_m()?,
        start_rmse_per_user_m: start.per_user_m()?,
        start_seconds_per_trial,
        clock_stage,
        outcomes,
    })
}
