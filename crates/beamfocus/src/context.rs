//! The design context: element-level channel columns at the assumed positions, the structured
//! forward map `Y_m = Q_m X_m`, every objective's value and its gradient with respect to `Y_m`,
//! and the chain rule back to the phase shifters and the delays (docs/model.md §3–4, §7–8).
//!
//! Columns of `X_m` for user `k` (unit-amplitude steering `ā = ρ b`, `ρ = exp(−j k_m d_k)`,
//! `b_n = exp(−j k_m (d_{k,n} − d_k))`, `k_m = 2π f_m / c`, `α = α_{m,k}`):
//! - `STEER`: `ā` (spans the Conditional nuisance space);
//! - `RANGE`: `∂s/∂d = α ā (−1/d − j k_m ∂d_{k,n}/∂d)` (KnownPilot, paper's `D_m`);
//! - `ANGLE`: `∂s/∂θ = α ā (−j k_m ∂d_{k,n}/∂θ)` (both bounds, paper's `B_m`);
//! - `CURV`: `α ā (−j k_m (∂d_{k,n}/∂d − 1))`, the Conditional range column: it differs from
//!   `α ∂ā/∂d` by a multiple of `ā`, which `P⊥` removes (docs/model.md §7 numerics);
//! - `ELEV` (planar arrays with `N_z ≥ 2` only): `∂s/∂φ = α ā (−j k_m ∂d_{k,n}/∂φ)` (both bounds,
//!   docs/model.md §10), with the 3-D distances, `∂d_{k,n}/∂d` and its curvature part in the
//!   other columns.
//!
//! With `c_m = 2L / (N_t N_s σ_m²)` and `z` the derivative columns (`Q_m` applied; for the
//! Conditional bound projected by `P⊥_m`), both expected FIMs are block diagonal over users:
//! `F_k = Σ_m c_m Re[z_{d,k} z_{θ,k}]ᴴ[z_{d,k} z_{θ,k}]`; on a planar array `F_k` is 3×3 over
//! `(d_k, θ_k, φ_k)` with `z_{φ,k}` added (docs/model.md §10). Per-user FIMs are stored packed,
//! `[F_dd, F_dθ, F_θθ, F_dφ, F_θφ, F_φφ]`, so that the 2-D FIM is the first three entries.
//!
//! Gradients: for a real loss `ℓ(Y)` write `dℓ = Re Σ_m tr(G_mᴴ dY_m)`. Then with
//! `y_{m,c,i} = Σ_l τ_{m,i,l} h_{m,c,i,l}`, `τ = exp(j2π f_m t_{i,l})`, `h = Σ_{n∈(i,l)} a_n x_{m,c,n}`:
//! `∂ℓ/∂ā_n = Σ_{m,c} G_{m,c,i(n)} conj(τ_{m,g(n)} x_{m,c,n})` (the manifold-opt `egrad`),
//! `∂ℓ/∂φ_n = Re(conj(egrad_n) j a_n)` and `∂ℓ/∂t_g = Re Σ_{m,c} conj(G_{m,c,i}) j2π f_m τ_{m,g} h_{m,c,g}`.

use std::f64::consts::TAU;

use faer::c64;
use fim_crb::{Bound, MAX_CONDITION};
use hybrid_array::{AnalogConfig, OrthoError, Partition, orthonormalize, project_out};
use nf_channel::steering::{common_phase, path_gain, wavenumber};
use nf_channel::{Band, PlanarGeometry, Polar, Spherical, Ula, Ura, UserGeometry};

use crate::{DesignError, Objective};

pub(crate) const STEER: usize = 0;
pub(crate) const RANGE: usize = 1;
pub(crate) const ANGLE: usize = 2;
pub(crate) const CURV: usize = 3;
pub(crate) const ELEV: usize = 4;
/// Column kinds of a linear array (`N_z = 1`); a planar one adds `ELEV`.
const KINDS: usize = 4;

/// The packed upper triangle of a per-user FIM: entry `i` is `(PAIRS[i].0, PAIRS[i].1)`, parameters
/// `0 = d`, `1 = θ`, `2 = φ`; the 2-D FIM is the first three.
const PAIRS: [(usize, usize); 6] = [(0, 0), (0, 1), (1, 1), (0, 2), (1, 2), (2, 2)];

const ZERO: c64 = c64 { re: 0.0, im: 0.0 };

/// What `DesignContext::evaluate` computes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Want {
    /// The loss alone (no least-squares coefficients).
    Value,
    /// The loss, keeping what its gradient needs (`β`, `ψ`) for [`DesignContext::gradient_of_kept`].
    ValueKeep,
    ValueAndGradient,
}

/// Everything a design needs that does not change while `A` and `T` do: the band, the partition,
/// the assumed users, the noise variances and snapshots of the bound, and the element-level
/// columns `X_m` (`4K` per subcarrier, `O(N M K)` memory).
#[derive(Debug, Clone)]
pub struct DesignContext {
    partition: Partition,
    max_delay_s: f64,
    band: Band,
    freqs: Vec<f64>,
    users: Vec<Polar>,
    /// The planar array and the users' elevations `φ_k` (`N_z ≥ 2` only; then three parameters
    /// per user, docs/model.md §10).
    planar: Option<(Ura, Vec<f64>)>,
    noise_var: Vec<f64>,
    snapshots: usize,
    /// `c_m = 2L/(N_t N_s σ_m²)`.
    weight: Vec<f64>,
    /// `x[(m·C + c)·N + n]`, `C = 4K` (linear) or `5K` (planar).
    x: Vec<c64>,
}

/// The value of an objective and its gradient with respect to every phase `φ_n` (radians) and
/// every delay `t_{i,l}` (seconds, chain-major), in the objective's own sense and units.
#[derive(Debug, Clone, PartialEq)]
pub struct ObjectiveGradient {
    /// The objective's value.
    pub value: f64,
    /// `∂value/∂φ_n`, `N` values.
    pub phases: Vec<f64>,
    /// `∂value/∂t_{i,l}`, `N_d N_t` values.
    pub delays: Vec<f64>,
}

/// A point of the design space: phase shifters `a_n` (unit modulus) and delays.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Point {
    pub ps: Vec<c64>,
    pub delays: Vec<f64>,
}

impl Point {
    pub fn from_config(a: &AnalogConfig) -> Self {
        Self { ps: a.phase_shifters().to_vec(), delays: a.delays_s().to_vec() }
    }
}

/// Why an objective is undefined at a point.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Undefined(pub String);

/// Buffers of one evaluation pipeline.
#[derive(Debug, Clone, Default)]
pub(crate) struct Workspace {
    /// `τ[m·G + g]`.
    pub tau: Vec<c64>,
    /// `h[(m·C + c)·G + g]`.
    pub h: Vec<c64>,
    /// `y[(m·C + c)·N_d + i]`.
    pub y: Vec<c64>,
    /// `g[(m·C + c)·N_d + i]`, the gradient of the loss with respect to `y`.
    pub g: Vec<c64>,
    /// Projected derivative columns `z[(m·PK + j)·N_d + i]` (`P` parameters per user; `j < K`:
    /// range, `K ≤ j < 2K`: angle, then elevation).
    z: Vec<c64>,
    /// Orthonormal basis `u[(m·K + k)·N_d + i]` (Conditional).
    u: Vec<c64>,
    /// `R` factors `r[m·K² + a·K + b]` (upper triangular, `A = U R`).
    r: Vec<c64>,
    /// Least-squares coefficients `β[(m·PK + j)·K + k] = (A⁺ y_j)_k`.
    beta: Vec<c64>,
    /// Scratch: per-element gradient weights.
    gt: Vec<c64>,
    /// `ψ_k = ∂ℓ/∂F_k` of the last evaluation that kept it (packed as the FIMs).
    psi: Vec<[f64; 6]>,
}

impl DesignContext {
    /// A context for designing `partition` with delays in `[0, max_delay_s]` at the assumed
    /// `users`, with noise variances `noise_var` (one per subcarrier, docs/model.md §5) and `snapshots`
    /// (the `L` of the expected FIMs).
    pub fn new(
        ula: &Ula,
        band: &Band,
        partition: Partition,
        max_delay_s: f64,
        users: &[Polar],
        noise_var: &[f64],
        snapshots: usize,
    ) -> Result<Self, DesignError> {
        check_common(ula.elements(), band, partition, max_delay_s, users.len(), noise_var, snapshots)?;
        for (k, u) in users.iter().enumerate() {
            u.validate(k, ula)?;
        }
        let freqs = band.frequencies_hz();
        let n = ula.elements();
        let kk = users.len();
        let cols = KINDS * kk;
        let mut x = vec![ZERO; freqs.len() * cols * n];
        for (k, &user) in users.iter().enumerate() {
            let geom = UserGeometry::new(ula, user);
            fill_columns(&mut x, cols, kk, k, &freqs, &geom, None);
        }
        Ok(Self::assemble(partition, max_delay_s, band, freqs, users.to_vec(), None, noise_var, snapshots, x))
    }

    /// A context on the planar array `ura` (docs/model.md §10) for users at `(d, θ, φ)`; the other
    /// arguments as [`Self::new`]. With `N_z ≥ 2` every objective has three parameters per user
    /// `(d_k, θ_k, φ_k)`: the `ELEV` columns `∂s/∂φ` join the range and angle ones, the per-user
    /// FIMs are 3×3, the Cartesian metric is `GᵀG = diag(1, d² cos²φ, d²)` (`G = ∂p/∂η`), so
    /// `tr F_E = Σ_k F_dd + F_θθ/(d² cos²φ) + F_φφ/d²` and `PEB² = Σ_k C_dd + d² cos²φ C_θθ +
    /// d² C_φφ`, and the paper's objective sums the three derivative columns,
    /// `Σ_m ‖Q_m (D_m + B_m + E_m)‖_F²` (docs/design.md "Planar arrays"). With `N_z = 1` the users
    /// must have `φ = 0` and this is [`Self::new`] on the row, to the last bit.
    pub fn new_planar(
        ura: &Ura,
        band: &Band,
        partition: Partition,
        max_delay_s: f64,
        users: &[Spherical],
        noise_var: &[f64],
        snapshots: usize,
    ) -> Result<Self, DesignError> {
        for (k, u) in users.iter().enumerate() {
            u.validate(k, ura)?;
        }
        if !ura.is_planar() {
            let polar: Vec<Polar> = users.iter().map(|u| u.azimuthal()).collect();
            return Self::new(&ura.row(), band, partition, max_delay_s, &polar, noise_var, snapshots);
        }
        check_common(ura.elements(), band, partition, max_delay_s, users.len(), noise_var, snapshots)?;
        let freqs = band.frequencies_hz();
        let n = ura.elements();
        let kk = users.len();
        let cols = (KINDS + 1) * kk;
        let mut x = vec![ZERO; freqs.len() * cols * n];
        let mut geom = PlanarGeometry::default();
        for (k, &user) in users.iter().enumerate() {
            geom.update(ura, user);
            fill_columns(&mut x, cols, kk, k, &freqs, geom.azimuth_view(), Some(geom.ddist_delevation_m()));
        }
        let polar = users.iter().map(|u| u.azimuthal()).collect();
        let elev = users.iter().map(|u| u.elevation_rad).collect();
        Ok(Self::assemble(
            partition,
            max_delay_s,
            band,
            freqs,
            polar,
            Some((*ura, elev)),
            noise_var,
            snapshots,
            x,
        ))
    }

    #[allow(clippy::too_many_arguments)]
    fn assemble(
        partition: Partition,
        max_delay_s: f64,
        band: &Band,
        freqs: Vec<f64>,
        users: Vec<Polar>,
        planar: Option<(Ura, Vec<f64>)>,
        noise_var: &[f64],
        snapshots: usize,
        x: Vec<c64>,
    ) -> Self {
        let gain = partition.elements_per_chain() as f64;
        let weight = noise_var.iter().map(|v| 2.0 * snapshots as f64 / (gain * v)).collect();
        Self {
            partition,
            max_delay_s,
            band: *band,
            freqs,
            users,
            planar,
            noise_var: noise_var.to_vec(),
            snapshots,
            weight,
            x,
        }
    }
}

/// The checks of [`DesignContext::new`] that do not depend on the array's shape.
fn check_common(
    elements: usize,
    band: &Band,
    partition: Partition,
    max_delay_s: f64,
    users: usize,
    noise_var: &[f64],
    snapshots: usize,
) -> Result<(), DesignError> {
    {
        if partition.elements() != elements {
            return Err(DesignError::Mismatch {
                what: "partition elements vs array elements",
                expected: elements,
                got: partition.elements(),
            });
        }
        if !(max_delay_s.is_finite() && max_delay_s >= 0.0) {
            return Err(DesignError::InvalidParameter {
                name: "t_max",
                value: max_delay_s,
                constraint: "must be finite and >= 0",
            });
        }
        if users == 0 {
            return Err(DesignError::NoUsers);
        }
        let mm = band.subcarriers();
        if noise_var.len() != mm {
            return Err(DesignError::Mismatch {
                what: "noise variances vs subcarriers",
                expected: mm,
                got: noise_var.len(),
            });
        }
        if let Some(&v) = noise_var.iter().find(|v| !(v.is_finite() && **v > 0.0)) {
            return Err(DesignError::InvalidParameter {
                name: "noise variance",
                value: v,
                constraint: "must be finite and > 0",
            });
        }
        if snapshots == 0 {
            return Err(DesignError::InvalidParameter {
                name: "snapshots",
                value: 0.0,
                constraint: "must be >= 1",
            });
        }
    }
    Ok(())
}

/// Writes user `k`'s columns (module docs) into `x` (`cols` columns per subcarrier); `elevation`
/// is `∂d_{k,n}/∂φ` for the `ELEV` column of a planar array.
fn fill_columns(
    x: &mut [c64],
    cols: usize,
    kk: usize,
    k: usize,
    freqs: &[f64],
    geom: &UserGeometry,
    elevation: Option<&[f64]>,
) {
    let n = geom.excess_m.len();
    let d = geom.user().range_m;
    for (m, &f) in freqs.iter().enumerate() {
        let (kw, alpha, rho) = (wavenumber(f), path_gain(f, d), common_phase(f, d));
        let base = m * cols;
        for i in 0..n {
            let (s, c) = (kw * geom.excess_m[i]).sin_cos();
            let a = rho * c64::new(c, -s);
            let aa = a * alpha;
            x[(base + STEER * kk + k) * n + i] = a;
            x[(base + RANGE * kk + k) * n + i] = aa * c64::new(-1.0 / d, -kw * geom.ddist_drange[i]);
            x[(base + ANGLE * kk + k) * n + i] = aa * c64::new(0.0, -kw * geom.ddist_dangle_m[i]);
            x[(base + CURV * kk + k) * n + i] = aa * c64::new(0.0, -kw * geom.ddist_drange_curvature[i]);
            if let Some(el) = elevation {
                x[(base + ELEV * kk + k) * n + i] = aa * c64::new(0.0, -kw * el[i]);
            }
        }
    }
}

impl DesignContext {
    /// The partition.
    pub fn partition(&self) -> Partition {
        self.partition
    }

    /// `t_max`, seconds.
    pub fn max_delay_s(&self) -> f64 {
        self.max_delay_s
    }

    /// The band.
    pub fn band(&self) -> &Band {
        &self.band
    }

    /// The assumed users' range and azimuth `(d_k, θ_k)` (on a planar array their elevations are
    /// [`Self::elevations_rad`]).
    pub fn users(&self) -> &[Polar] {
        &self.users
    }

    /// The planar array, when it has `N_z ≥ 2` rows (then three parameters per user).
    pub fn ura(&self) -> Option<&Ura> {
        self.planar.as_ref().map(|p| &p.0)
    }

    /// The assumed users' elevations `φ_k`, radians (planar arrays with `N_z ≥ 2` only).
    pub fn elevations_rad(&self) -> Option<&[f64]> {
        self.planar.as_ref().map(|p| p.1.as_slice())
    }

    /// The assumed users at `(d_k, θ_k, φ_k)` (`φ_k = 0` on a linear array).
    pub fn spherical_users(&self) -> Vec<Spherical> {
        let elev = self.elevations_rad();
        self.users
            .iter()
            .enumerate()
            .map(|(k, u)| Spherical::new(u.range_m, u.angle_rad, elev.map_or(0.0, |e| e[k])))
            .collect()
    }

    /// Parameters per user: 2 `(d, θ)`, or 3 `(d, θ, φ)` on a planar array (docs/model.md §10).
    pub fn params_per_user(&self) -> usize {
        if self.planar.is_some() { 3 } else { 2 }
    }

    /// The Cartesian metric `GᵀG` of user `k` on its polar parameters, `(1, d² cos²φ, d²)`
    /// (`G = ∂p/∂η` has orthogonal columns, docs/model.md §10); on a linear array `(1, d²)` and
    /// the third entry is unused.
    pub(crate) fn metric(&self, k: usize) -> [f64; 3] {
        let d2 = self.users[k].range_m.powi(2);
        match self.elevations_rad() {
            None => [1.0, d2, 0.0],
            Some(e) => {
                let c = e[k].cos();
                [1.0, d2 * (c * c), d2]
            }
        }
    }

    /// The noise variances `σ_m²`.
    pub fn noise_variances(&self) -> &[f64] {
        &self.noise_var
    }

    /// The snapshots `L` of the expected FIMs.
    pub fn snapshots(&self) -> usize {
        self.snapshots
    }

    /// `c_m = 2L/(N_t N_s σ_m²)`.
    pub(crate) fn fim_weight(&self, m: usize) -> f64 {
        self.weight[m]
    }

    pub(crate) fn subcarriers(&self) -> usize {
        self.freqs.len()
    }

    pub(crate) fn frequencies(&self) -> &[f64] {
        &self.freqs
    }

    pub(crate) fn cols(&self) -> usize {
        self.kind_count() * self.users.len()
    }

    /// Column kinds held: 4 on a linear array, 5 (with `ELEV`) on a planar one.
    fn kind_count(&self) -> usize {
        if self.planar.is_some() { KINDS + 1 } else { KINDS }
    }

    /// The kind of the `j`-th projected column block (`j / K`: 0 range, 1 angle, 2 elevation).
    fn z_kind(range: usize, block: usize) -> usize {
        match block {
            0 => range,
            1 => ANGLE,
            _ => ELEV,
        }
    }

    pub(crate) fn col(&self, kind: usize, k: usize) -> usize {
        kind * self.users.len() + k
    }

    /// `x_{m,c,·}`, length `N`.
    pub(crate) fn column(&self, m: usize, c: usize) -> &[c64] {
        let n = self.partition.elements();
        let lo = (m * self.cols() + c) * n;
        &self.x[lo..lo + n]
    }

    /// The column kinds an objective reads (with `ELEV` on a planar array).
    pub(crate) fn kinds(&self, objective: Objective) -> &'static [usize] {
        match (objective.is_conditional(), self.planar.is_some()) {
            (true, false) => &[STEER, ANGLE, CURV],
            (false, false) => &[RANGE, ANGLE],
            (true, true) => &[STEER, ANGLE, CURV, ELEV],
            (false, true) => &[RANGE, ANGLE, ELEV],
        }
    }

    /// Checks the configuration against the context and the objective's identifiability.
    pub(crate) fn check(&self, objective: Objective, a: &AnalogConfig) -> Result<(), DesignError> {
        if a.partition() != self.partition {
            return Err(DesignError::Mismatch {
                what: "analog partition elements",
                expected: self.partition.elements(),
                got: a.partition().elements(),
            });
        }
        if objective.is_robust() {
            return Err(DesignError::NeedsPrior { objective: objective.name() });
        }
        if objective.is_conditional() && self.users.len() >= self.partition.rf_chains() {
            return Err(DesignError::NotIdentifiable {
                users: self.users.len(),
                rf_chains: self.partition.rf_chains(),
            });
        }
        Ok(())
    }

    /// The objective's value at `analog` (docs/model.md §8; sense and units in [`Objective`]).
    pub fn value(&self, objective: Objective, analog: &AnalogConfig) -> Result<f64, DesignError> {
        self.check(objective, analog)?;
        let mut ws = Workspace::default();
        let p = Point::from_config(analog);
        self.set_delays(&p.delays, &mut ws);
        self.forward(objective, &p.ps, &mut ws);
        let loss = self.loss(objective, &mut ws).map_err(|Undefined(reason)| {
            DesignError::UndefinedAtStart { objective: objective.name(), reason }
        })?;
        Ok(objective.loss_of(loss))
    }

    /// The objective's value and its analytic gradient with respect to the phases and delays.
    pub fn gradient(
        &self,
        objective: Objective,
        analog: &AnalogConfig,
    ) -> Result<ObjectiveGradient, DesignError> {
        self.check(objective, analog)?;
        let mut ws = Workspace::default();
        let p = Point::from_config(analog);
        self.set_delays(&p.delays, &mut ws);
        self.forward(objective, &p.ps, &mut ws);
        let loss = self.loss_and_grad(objective, &mut ws).map_err(|Undefined(reason)| {
            DesignError::UndefinedAtStart { objective: objective.name(), reason }
        })?;
        let mut egrad = vec![ZERO; p.ps.len()];
        self.backward_ps(objective, &mut ws, &mut egrad);
        let s = if objective.maximise() { -1.0 } else { 1.0 };
        let phases =
            egrad.iter().zip(&p.ps).map(|(e, a)| s * (e.conj() * c64::new(0.0, 1.0) * a).re).collect();
        let delays = self.delay_gradient(objective, &ws).into_iter().map(|v| s * v).collect();
        Ok(ObjectiveGradient { value: objective.loss_of(loss), phases, delays })
    }

    /// `τ_{m,g} = exp(j2π f_m t_g)`.
    pub(crate) fn set_delays(&self, delays: &[f64], ws: &mut Workspace) {
        let gg = self.partition.ttds();
        ws.tau.resize(self.subcarriers() * gg, ZERO);
        for (m, &f) in self.freqs.iter().enumerate() {
            for (g, &t) in delays.iter().enumerate() {
                ws.tau[m * gg + g] = ttd_phasor(f, t);
            }
        }
    }

    /// `h` and `y` for the columns the objective reads (others are left at zero).
    pub(crate) fn forward(&self, objective: Objective, ps: &[c64], ws: &mut Workspace) {
        let (mm, cc, nd) = (self.subcarriers(), self.cols(), self.partition.rf_chains());
        let (gg, nt, ns, n) = (
            self.partition.ttds(),
            self.partition.ttds_per_chain(),
            self.partition.elements_per_ttd(),
            self.partition.elements(),
        );
        let kk = self.users.len();
        // Every column the objective reads is overwritten below; only the others are zeroed
        // (all of them when the buffers are new), so `h` and `y` hold exactly what a full
        // clear would leave, without clearing the columns about to be written (the clear was
        // a tenth of a robust design's time).
        if ws.h.len() != mm * cc * gg || ws.y.len() != mm * cc * nd {
            ws.h.clear();
            ws.h.resize(mm * cc * gg, ZERO);
            ws.y.clear();
            ws.y.resize(mm * cc * nd, ZERO);
        } else {
            let read = self.kinds(objective);
            for m in 0..mm {
                for kind in (0..self.kind_count()).filter(|k| !read.contains(k)) {
                    for k in 0..kk {
                        let c = kind * kk + k;
                        ws.h[(m * cc + c) * gg..(m * cc + c + 1) * gg].fill(ZERO);
                        ws.y[(m * cc + c) * nd..(m * cc + c + 1) * nd].fill(ZERO);
                    }
                }
            }
        }
        for m in 0..mm {
            for &kind in self.kinds(objective) {
                for k in 0..kk {
                    let c = kind * kk + k;
                    let x = &self.x[(m * cc + c) * n..(m * cc + c + 1) * n];
                    let h = &mut ws.h[(m * cc + c) * gg..(m * cc + c + 1) * gg];
                    // TTDs of `N_s` elements and chains of `N_t` TTDs walked as chunks; each sum
                    // starts at zero and adds in element order, as `Iterator::sum` does.
                    for ((hg, xs), a) in h.iter_mut().zip(x.chunks_exact(ns)).zip(ps.chunks_exact(ns)) {
                        let mut acc = ZERO;
                        for (xv, av) in xs.iter().zip(a) {
                            acc += xv * av;
                        }
                        *hg = acc;
                    }
                    let tau = &ws.tau[m * gg..(m + 1) * gg];
                    let y = &mut ws.y[(m * cc + c) * nd..(m * cc + c + 1) * nd];
                    for ((yi, ts), hs) in y.iter_mut().zip(tau.chunks_exact(nt)).zip(h.chunks_exact(nt)) {
                        let mut acc = ZERO;
                        for (t, hv) in ts.iter().zip(hs) {
                            acc += t * hv;
                        }
                        *yi = acc;
                    }
                }
            }
        }
    }

    /// The loss (minimised quantity) from `ws.y`.
    pub(crate) fn loss(&self, objective: Objective, ws: &mut Workspace) -> Result<f64, Undefined> {
        self.evaluate(objective, ws, Want::Value)
    }

    /// The loss from `ws.y` and its gradient `ws.g = ∂ℓ/∂ȳ` (the `G` of the module docs).
    pub(crate) fn loss_and_grad(&self, objective: Objective, ws: &mut Workspace) -> Result<f64, Undefined> {
        self.evaluate(objective, ws, Want::ValueAndGradient)
    }

    /// The loss from `ws.y`, as [`Self::loss_and_grad`] computes it (the same operations, so the
    /// same bits), keeping in `ws` what the gradient needs, so that [`Self::gradient_of_kept`]
    /// later completes it without repeating the forward part: a line-search trial point pays for
    /// its gradient only if it is accepted.
    pub(crate) fn loss_keep(&self, objective: Objective, ws: &mut Workspace) -> Result<f64, Undefined> {
        self.evaluate(objective, ws, Want::ValueKeep)
    }

    /// `ws.g = ∂ℓ/∂ȳ` after a successful [`Self::loss_keep`] on the same `ws` (and `y`): together
    /// bit for bit [`Self::loss_and_grad`].
    pub(crate) fn gradient_of_kept(&self, objective: Objective, ws: &mut Workspace) {
        self.gradient_of_kept_rows(objective, ws, 0..self.partition.rf_chains());
    }

    /// The loss from `ws.y` and the rows `i ∈ rows` (RF chains) of its gradient `ws.g`, bit for
    /// bit those of [`Self::loss_and_grad`] (every entry of `G` is computed from its own row of
    /// `z`, `β` and `ψ`); the other rows of `ws.g` are left as they were. The TTD step of chain `i`
    /// reads only row `i` (docs/design.md "Design speed").
    pub(crate) fn loss_and_grad_rows(
        &self,
        objective: Objective,
        ws: &mut Workspace,
        rows: std::ops::Range<usize>,
    ) -> Result<f64, Undefined> {
        let loss = self.loss_keep(objective, ws)?;
        self.gradient_of_kept_rows(objective, ws, rows);
        Ok(loss)
    }

    /// [`Self::gradient_of_kept`] on the rows `rows` only.
    fn gradient_of_kept_rows(&self, objective: Objective, ws: &mut Workspace, rows: std::ops::Range<usize>) {
        let (mm, kk, nd, cc) =
            (self.subcarriers(), self.users.len(), self.partition.rf_chains(), self.cols());
        if objective == Objective::Paper {
            let elev = self.planar.is_some();
            self.prepare_g(ws, &[RANGE, ANGLE, ELEV], &[], rows.clone());
            for m in 0..mm {
                for k in 0..kk {
                    let (cd, ct) = ((m * cc + RANGE * kk + k) * nd, (m * cc + ANGLE * kk + k) * nd);
                    let ce = (m * cc + ELEV * kk + k) * nd;
                    for i in rows.clone() {
                        let mut u = ws.y[cd + i] + ws.y[ct + i];
                        if elev {
                            u += ws.y[ce + i];
                        }
                        ws.g[cd + i] = -2.0 * u;
                        ws.g[ct + i] = -2.0 * u;
                        if elev {
                            ws.g[ce + i] = -2.0 * u;
                        }
                    }
                }
            }
            return;
        }
        let psi = std::mem::take(&mut ws.psi);
        self.gradient_from_psi_rows(objective.bound(), &psi, ws, rows);
        ws.psi = psi;
    }

    /// Sizes `ws.g` (all zero if it was not of the right size) and zeroes, in `rows`, every
    /// column whose kind is not in `assigned` (what is not overwritten below is then exactly what
    /// a full clear would leave); the kinds in `accumulated` are zeroed too (they are summed
    /// into). The clear of all of `g` was a twentieth of a robust design's instructions.
    fn prepare_g(
        &self,
        ws: &mut Workspace,
        assigned: &[usize],
        accumulated: &[usize],
        rows: std::ops::Range<usize>,
    ) {
        let (mm, cc, nd, kk) =
            (self.subcarriers(), self.cols(), self.partition.rf_chains(), self.users.len());
        if ws.g.len() != mm * cc * nd {
            ws.g.clear();
            ws.g.resize(mm * cc * nd, ZERO);
            return;
        }
        for m in 0..mm {
            for kind in (0..self.kind_count()).filter(|k| !assigned.contains(k) || accumulated.contains(k)) {
                for k in 0..kk {
                    let c = (m * cc + kind * kk + k) * nd;
                    ws.g[c + rows.start..c + rows.end].fill(ZERO);
                }
            }
        }
    }

    /// `ws.g = ∂ℓ/∂ȳ` on `rows` from packed `ψ_k` ([`Self::fim_backward`]), after the projection
    /// of the same `ws`.
    fn gradient_from_psi_rows(
        &self,
        bound: Bound,
        psi: &[[f64; 6]],
        ws: &mut Workspace,
        rows: std::ops::Range<usize>,
    ) {
        let cond = bound == Bound::Conditional;
        let range = if cond { CURV } else { RANGE };
        let accumulated: &[usize] = if cond { &[STEER] } else { &[] };
        self.prepare_g(ws, &[range, ANGLE, ELEV], accumulated, rows.clone());
        self.fim_backward(bound, psi, ws, rows);
    }

    fn evaluate(&self, objective: Objective, ws: &mut Workspace, want: Want) -> Result<f64, Undefined> {
        if want == Want::ValueAndGradient {
            let loss = self.evaluate(objective, ws, Want::ValueKeep)?;
            self.gradient_of_kept(objective, ws);
            return Ok(loss);
        }
        let (mm, cc, nd, kk) =
            (self.subcarriers(), self.cols(), self.partition.rf_chains(), self.users.len());
        if objective == Objective::Paper {
            let elev = self.planar.is_some();
            let mut v = 0.0;
            for m in 0..mm {
                for k in 0..kk {
                    let (cd, ct) = ((m * cc + RANGE * kk + k) * nd, (m * cc + ANGLE * kk + k) * nd);
                    let ce = (m * cc + ELEV * kk + k) * nd;
                    for i in 0..nd {
                        let mut u = ws.y[cd + i] + ws.y[ct + i];
                        if elev {
                            u += ws.y[ce + i];
                        }
                        v += u.norm_sqr();
                    }
                }
            }
            return Ok(-v);
        }
        let bound = objective.bound();
        // A value alone needs no least-squares coefficients (only the gradient reads them).
        let keep = want == Want::ValueKeep;
        self.project(bound, ws, keep)?;
        let fim = self.accumulate_fims(ws);
        let three = self.planar.is_some();
        // ψ_k = ∂ℓ/∂F_k (symmetric, packed as the FIMs), kept in `ws` for the gradient.
        let mut psi = std::mem::take(&mut ws.psi);
        psi.clear();
        psi.resize(kk, [0.0f64; 6]);
        let loss = match objective {
            Objective::TraceKnown | Objective::TraceConditional => {
                let mut v = 0.0;
                for (k, f) in fim.iter().enumerate() {
                    let w = self.metric(k);
                    if three {
                        v += f[0] + f[2] / w[1] + f[5] / w[2];
                        psi[k] = [-1.0, 0.0, -1.0 / w[1], 0.0, 0.0, -1.0 / w[2]];
                    } else {
                        v += f[0] + f[2] / w[1];
                        psi[k] = [-1.0, 0.0, -1.0 / w[1], 0.0, 0.0, 0.0];
                    }
                }
                -v
            }
            Objective::PebKnown | Objective::PebConditional => {
                let mut inv = vec![[0.0f64; 6]; kk];
                let mut p2 = 0.0;
                for (k, f) in fim.iter().enumerate() {
                    let c = if three { invert3(f) } else { invert2(&[f[0], f[1], f[2]]).map(pad2) };
                    inv[k] = c.ok_or_else(|| {
                        Undefined(if three {
                            format!(
                                "the FIM of user {k} is singular or ill-conditioned (F_dd = {:e}, F_θθ = {:e}, F_φφ = {:e})",
                                f[0], f[2], f[5]
                            )
                        } else {
                            format!(
                                "the FIM of user {k} is singular or ill-conditioned (F_dd = {:e}, F_dθ = {:e}, F_θθ = {:e})",
                                f[0], f[1], f[2]
                            )
                        })
                    })?;
                    let w = self.metric(k);
                    p2 += if three {
                        inv[k][0] + w[1] * inv[k][2] + w[2] * inv[k][5]
                    } else {
                        inv[k][0] + w[1] * inv[k][2]
                    };
                }
                let p = p2.sqrt();
                for (k, c) in inv.iter().enumerate() {
                    // ψ = −(1/2p) F⁻¹ W F⁻¹, W = GᵀG = diag(1, d², [d²]) (docs/model.md §10).
                    let w = self.metric(k);
                    let s = -0.5 / p;
                    psi[k] = if three {
                        let full = unpack3(c);
                        let mut out = [0.0; 6];
                        for (o, &(a, b)) in out.iter_mut().zip(&PAIRS) {
                            *o = s * (0..3).map(|i| full[a][i] * w[i] * full[i][b]).sum::<f64>();
                        }
                        out
                    } else {
                        let d2 = w[1];
                        [
                            s * (c[0] * c[0] + d2 * c[1] * c[1]),
                            s * (c[0] * c[1] + d2 * c[1] * c[2]),
                            s * (c[1] * c[1] + d2 * c[2] * c[2]),
                            0.0,
                            0.0,
                            0.0,
                        ]
                    };
                }
                p
            }
            _ => unreachable!("the paper's objective is handled above; check() refuses the robust ones"),
        };
        ws.psi = psi;
        Ok(loss)
    }

    /// The per-user FIMs of the projected columns `ws.z`, packed `[F_dd, F_dθ, F_θθ, F_dφ, F_θφ,
    /// F_φφ]` (the last three zero on a linear array).
    fn accumulate_fims(&self, ws: &Workspace) -> Vec<[f64; 6]> {
        let (mm, nd, kk, pp) =
            (self.subcarriers(), self.partition.rf_chains(), self.users.len(), self.params_per_user());
        let pairs = &PAIRS[..pp * (pp + 1) / 2];
        let mut fim = vec![[0.0f64; 6]; kk];
        if pp == 2 {
            // The linear path as it always was (two slices, three sums).
            for m in 0..mm {
                let w = self.weight[m];
                for (k, f) in fim.iter_mut().enumerate() {
                    let zd = &ws.z[(m * 2 * kk + k) * nd..(m * 2 * kk + k + 1) * nd];
                    let zt = &ws.z[(m * 2 * kk + kk + k) * nd..(m * 2 * kk + kk + k + 1) * nd];
                    f[0] += w * zd.iter().map(|z| z.norm_sqr()).sum::<f64>();
                    f[1] += w * zd.iter().zip(zt).map(|(a, b)| (a.conj() * b).re).sum::<f64>();
                    f[2] += w * zt.iter().map(|z| z.norm_sqr()).sum::<f64>();
                }
            }
            return fim;
        }
        for m in 0..mm {
            let w = self.weight[m];
            for (k, f) in fim.iter_mut().enumerate() {
                let z =
                    |a: usize| &ws.z[(m * pp * kk + a * kk + k) * nd..(m * pp * kk + a * kk + k + 1) * nd];
                for (fe, &(a, b)) in f.iter_mut().zip(pairs) {
                    *fe += if a == b {
                        w * z(a).iter().map(|z| z.norm_sqr()).sum::<f64>()
                    } else {
                        w * z(a).iter().zip(z(b)).map(|(x, y)| (x.conj() * y).re).sum::<f64>()
                    };
                }
            }
        }
        fim
    }

    /// The per-user polar FIMs `[F_dd, F_dθ, F_θθ]` of `bound` from `ws.y` (after
    /// [`Self::forward`] of the bound's PEB objective), leaving the projection in `ws` for
    /// [`Self::gradient_from_psi`]; the robust objectives combine them over samples
    /// (docs/model.md §8 ("Designs for uncertain positions")). Linear arrays only (the robust
    /// objectives are 2-D).
    ///
    /// Without `coefficients` the least-squares coefficients `β` are not formed (a value alone
    /// does not need them; the FIMs are the same bits) and no gradient may follow.
    pub(crate) fn user_fims(
        &self,
        bound: Bound,
        ws: &mut Workspace,
        coefficients: bool,
    ) -> Result<Vec<[f64; 3]>, Undefined> {
        assert!(self.planar.is_none(), "user_fims is for linear arrays");
        self.project(bound, ws, coefficients)?;
        Ok(self.accumulate_fims(ws).iter().map(|f| [f[0], f[1], f[2]]).collect())
    }

    /// The per-user polar FIMs of a planar context, packed `[F_dd, F_dθ, F_θθ, F_dφ, F_θφ, F_φφ]`
    /// (docs/model.md §10), leaving the projection in `ws` for [`Self::gradient_from_psi3`]: the
    /// 3-D counterpart of [`Self::user_fims`] for the robust objectives on planar arrays.
    pub(crate) fn user_fims3(
        &self,
        bound: Bound,
        ws: &mut Workspace,
        coefficients: bool,
    ) -> Result<Vec<[f64; 6]>, Undefined> {
        assert!(self.planar.is_some(), "user_fims3 is for planar arrays");
        self.project(bound, ws, coefficients)?;
        Ok(self.accumulate_fims(ws))
    }

    /// `ws.g = ∂ℓ/∂ȳ` from packed 3×3 `ψ_k = ∂ℓ/∂F_k` (`dℓ = Σ tr(ψ_k dF_k)`), after
    /// [`Self::user_fims3`] on the same `ws`.
    pub(crate) fn gradient_from_psi3(
        &self,
        bound: Bound,
        psi: &[[f64; 6]],
        ws: &mut Workspace,
        rows: std::ops::Range<usize>,
    ) {
        self.gradient_from_psi_rows(bound, psi, ws, rows);
    }

    /// `ws.g = ∂ℓ/∂ȳ` from `ψ_k = ∂ℓ/∂F_k` (symmetric, `[ψ00, ψ01, ψ11]`, `dℓ = Σ tr(ψ_k dF_k)`),
    /// after [`Self::user_fims`] on the same `ws`.
    pub(crate) fn gradient_from_psi(
        &self,
        bound: Bound,
        psi: &[[f64; 3]],
        ws: &mut Workspace,
        rows: std::ops::Range<usize>,
    ) {
        let psi: Vec<[f64; 6]> = psi.iter().map(|p| pad2(*p)).collect();
        self.gradient_from_psi_rows(bound, &psi, ws, rows);
    }

    /// `z` (and for the Conditional bound `U`, `R` and, with `coefficients`, `β`) from `y`; `z` is
    /// the same with or without `β` (the same operations in the same order).
    fn project(&self, bound: Bound, ws: &mut Workspace, coefficients: bool) -> Result<(), Undefined> {
        let cond = bound == Bound::Conditional;
        let (mm, cc, nd, kk) =
            (self.subcarriers(), self.cols(), self.partition.rf_chains(), self.users.len());
        let pk = self.params_per_user() * kk;
        ws.z.resize(mm * pk * nd, ZERO);
        let range = if cond { CURV } else { RANGE };
        for m in 0..mm {
            for j in 0..pk {
                let c = Self::z_kind(range, j / kk) * kk + j % kk;
                let (src, dst) = ((m * cc + c) * nd, (m * pk + j) * nd);
                ws.z[dst..dst + nd].copy_from_slice(&ws.y[src..src + nd]);
            }
        }
        if !cond {
            return Ok(());
        }
        ws.u.resize(mm * kk * nd, ZERO);
        ws.r.resize(mm * kk * kk, ZERO);
        ws.beta.resize(mm * pk * kk, ZERO);
        for m in 0..mm {
            let u = &mut ws.u[m * kk * nd..(m + 1) * kk * nd];
            let r = &mut ws.r[m * kk * kk..(m + 1) * kk * kk];
            r.fill(ZERO);
            for k in 0..kk {
                let src = (m * cc + STEER * kk + k) * nd;
                u[k * nd..(k + 1) * nd].copy_from_slice(&ws.y[src..src + nd]);
            }
            // Classical Gram–Schmidt, twice, keeping R (A = U R).
            orthonormalize(u, nd, Some(&mut *r)).map_err(|e| match e {
                OrthoError::ZeroColumn { index } => {
                    Undefined(format!("user {index} has no combined gain on subcarrier {m}"))
                }
                OrthoError::DependentColumn { .. } => {
                    Undefined(format!("users' combined steering vectors are dependent on subcarrier {m}"))
                }
            })?;
            // z ← P⊥ y (twice), β = R⁻¹ (Uᴴ y).
            for j in 0..pk {
                let z = &mut ws.z[(m * pk + j) * nd..(m * pk + j + 1) * nd];
                if !coefficients {
                    project_out(u, nd, z, None);
                    continue;
                }
                let coef = &mut ws.beta[(m * pk + j) * kk..(m * pk + j + 1) * kk];
                project_out(u, nd, z, Some(&mut *coef));
                for k in (0..kk).rev() {
                    let s: c64 = ((k + 1)..kk).map(|q| r[k * kk + q] * coef[q]).sum();
                    coef[k] = (coef[k] - s) / r[k * kk + k];
                }
            }
        }
        Ok(())
    }

    /// `G` from `ψ = ∂ℓ/∂F` (module docs): `G_z = 2 c_m Σ ψ z`; Conditional steering columns
    /// `G_{A,k} = −Σ_j G_{z_j} conj(β_{j,k})`.
    /// Only the rows `i ∈ rows` of `G` are written (each from its own row of `z` and `β`).
    fn fim_backward(&self, bound: Bound, psi: &[[f64; 6]], ws: &mut Workspace, rows: std::ops::Range<usize>) {
        let cond = bound == Bound::Conditional;
        let (mm, cc, nd, kk) =
            (self.subcarriers(), self.cols(), self.partition.rf_chains(), self.users.len());
        let pk = self.params_per_user() * kk;
        let range = if cond { CURV } else { RANGE };
        for m in 0..mm {
            let w2 = 2.0 * self.weight[m];
            for (k, p) in psi.iter().enumerate() {
                let zd = (m * pk + k) * nd;
                let zt = (m * pk + kk + k) * nd;
                let gd = (m * cc + range * kk + k) * nd;
                let gt = (m * cc + ANGLE * kk + k) * nd;
                if pk == 2 * kk {
                    for i in rows.clone() {
                        let (a, b) = (ws.z[zd + i], ws.z[zt + i]);
                        ws.g[gd + i] = w2 * (a * p[0] + b * p[1]);
                        ws.g[gt + i] = w2 * (a * p[1] + b * p[2]);
                    }
                } else {
                    // Packed ψ: [ψdd, ψdθ, ψθθ, ψdφ, ψθφ, ψφφ].
                    let ze = (m * pk + 2 * kk + k) * nd;
                    let ge = (m * cc + ELEV * kk + k) * nd;
                    for i in rows.clone() {
                        let (a, b, e) = (ws.z[zd + i], ws.z[zt + i], ws.z[ze + i]);
                        ws.g[gd + i] = w2 * (a * p[0] + b * p[1] + e * p[3]);
                        ws.g[gt + i] = w2 * (a * p[1] + b * p[2] + e * p[4]);
                        ws.g[ge + i] = w2 * (a * p[3] + b * p[4] + e * p[5]);
                    }
                }
            }
            if cond {
                for k in 0..kk {
                    let ga = (m * cc + STEER * kk + k) * nd;
                    for j in 0..pk {
                        let c = Self::z_kind(range, j / kk) * kk + j % kk;
                        let gz = (m * cc + c) * nd;
                        let b = ws.beta[(m * pk + j) * kk + k].conj();
                        for i in rows.clone() {
                            let v = ws.g[gz + i] * b;
                            ws.g[ga + i] -= v;
                        }
                    }
                }
            }
        }
    }

    /// `egrad_n = ∂ℓ/∂ā_n = Σ_{m,c} G_{m,c,i(n)} conj(τ_{m,g(n)} x_{m,c,n})`.
    pub(crate) fn backward_ps(&self, objective: Objective, ws: &mut Workspace, egrad: &mut [c64]) {
        let (mm, cc, nd, kk) =
            (self.subcarriers(), self.cols(), self.partition.rf_chains(), self.users.len());
        let (gg, nt, ns, n) = (
            self.partition.ttds(),
            self.partition.ttds_per_chain(),
            self.partition.elements_per_ttd(),
            self.partition.elements(),
        );
        egrad.fill(ZERO);
        ws.gt.resize(gg, ZERO);
        for m in 0..mm {
            for &kind in self.kinds(objective) {
                for k in 0..kk {
                    let c = kind * kk + k;
                    // Chains of `N_t` TTDs and TTDs of `N_s` elements walked as chunks (no
                    // integer division per element); the same products in the same order.
                    let g = &ws.g[(m * cc + c) * nd..(m * cc + c + 1) * nd];
                    let tau = &ws.tau[m * gg..(m + 1) * gg];
                    for ((gts, taus), gi) in ws.gt.chunks_exact_mut(nt).zip(tau.chunks_exact(nt)).zip(g) {
                        for (gt, t) in gts.iter_mut().zip(taus) {
                            *gt = gi * t.conj();
                        }
                    }
                    let x = &self.x[(m * cc + c) * n..(m * cc + c + 1) * n];
                    for ((es, xs), gt) in egrad.chunks_exact_mut(ns).zip(x.chunks_exact(ns)).zip(&ws.gt) {
                        for (e, xv) in es.iter_mut().zip(xs) {
                            *e += gt * xv.conj();
                        }
                    }
                }
            }
        }
    }

    /// `∂ℓ/∂t_g = Re Σ_{m,c} conj(G_{m,c,i}) j2π f_m τ_{m,g} h_{m,c,g}`.
    pub(crate) fn delay_gradient(&self, objective: Objective, ws: &Workspace) -> Vec<f64> {
        let (mm, cc, nd, kk) =
            (self.subcarriers(), self.cols(), self.partition.rf_chains(), self.users.len());
        let (gg, nt) = (self.partition.ttds(), self.partition.ttds_per_chain());
        let mut out = vec![0.0; gg];
        for m in 0..mm {
            let w = TAU * self.freqs[m];
            for &kind in self.kinds(objective) {
                for k in 0..kk {
                    let c = kind * kk + k;
                    let g = &ws.g[(m * cc + c) * nd..(m * cc + c + 1) * nd];
                    let tau = &ws.tau[m * gg..(m + 1) * gg];
                    let h = &ws.h[(m * cc + c) * gg..(m * cc + c + 1) * gg];
                    for (((os, taus), hs), gi) in
                        out.chunks_exact_mut(nt).zip(tau.chunks_exact(nt)).zip(h.chunks_exact(nt)).zip(g)
                    {
                        for ((o, t), hv) in os.iter_mut().zip(taus).zip(hs) {
                            let v = gi.conj() * t * hv;
                            *o -= w * v.im;
                        }
                    }
                }
            }
        }
        out
    }
}

/// `exp(j 2π f t)`, with the phase reduced exactly enough for `f t` up to ~10⁴ cycles.
pub(crate) fn ttd_phasor(f: f64, t: f64) -> c64 {
    let cycles = f * t;
    let (s, c) = (TAU * (cycles - cycles.round())).sin_cos();
    c64::new(c, s)
}

/// Inverse of a symmetric positive definite 2×2 `[f00, f01, f11]`, or `None` when a diagonal is
/// not positive or the equilibrated condition number exceeds [`MAX_CONDITION`].
pub(crate) fn invert2(f: &[f64; 3]) -> Option<[f64; 3]> {
    let (a, b, c) = (f[0], f[1], f[2]);
    if !(a > 0.0 && c > 0.0 && a.is_finite() && c.is_finite() && b.is_finite()) {
        return None;
    }
    let rho = b / (a * c).sqrt();
    let one_minus = 1.0 - rho.abs();
    if !(one_minus > 0.0) || (1.0 + rho.abs()) / one_minus > MAX_CONDITION {
        return None;
    }
    let det = a * c * (1.0 - rho * rho);
    Some([c / det, -b / det, a / det])
}

/// A 2-D packed FIM or inverse `[a00, a01, a11]` in the packed 3-D layout (zeros for `φ`).
fn pad2(f: [f64; 3]) -> [f64; 6] {
    [f[0], f[1], f[2], 0.0, 0.0, 0.0]
}

/// The full symmetric 3×3 matrix of a packed `[a00, a01, a11, a02, a12, a22]`.
pub(crate) fn unpack3(c: &[f64; 6]) -> [[f64; 3]; 3] {
    [[c[0], c[1], c[3]], [c[1], c[2], c[4]], [c[3], c[4], c[5]]]
}

/// Inverse of a symmetric positive definite 3×3 packed `[f00, f01, f11, f02, f12, f22]`, or `None`
/// when a diagonal is not positive or the condition number of the diagonally equilibrated matrix
/// `R = S F S` (`S = diag(F)^{-1/2}`, as [`invert2`]) exceeds [`MAX_CONDITION`]. `R` has a unit
/// diagonal, so its eigenvalues are `1 + μ` with `μ` the roots of `μ³ − Pμ − Q = 0`,
/// `P = r01² + r02² + r12²`, `Q = 2 r01 r02 r12` (closed form by the trigonometric method); the
/// inverse is `S adj(R) S / det R`.
pub(crate) fn invert3(f: &[f64; 6]) -> Option<[f64; 6]> {
    let (a, b, c) = (f[0], f[2], f[5]);
    if !(a > 0.0 && b > 0.0 && c > 0.0 && f.iter().all(|v| v.is_finite())) {
        return None;
    }
    let s = [1.0 / a.sqrt(), 1.0 / b.sqrt(), 1.0 / c.sqrt()];
    let (r01, r02, r12) = (f[1] * s[0] * s[1], f[3] * s[0] * s[2], f[4] * s[1] * s[2]);
    let p = r01 * r01 + r02 * r02 + r12 * r12;
    let q = 2.0 * r01 * r02 * r12;
    let (mu_max, mu_min) = if p > 0.0 {
        let m = 2.0 * (p / 3.0).sqrt();
        let arg = (1.5 * q / p * (3.0 / p).sqrt()).clamp(-1.0, 1.0);
        let t = arg.acos() / 3.0;
        let roots = [0, 1, 2].map(|j| m * (t - TAU * j as f64 / 3.0).cos());
        (
            roots.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            roots.iter().copied().fold(f64::INFINITY, f64::min),
        )
    } else {
        (0.0, 0.0)
    };
    let lo = 1.0 + mu_min;
    if !(lo > 0.0) || (1.0 + mu_max) / lo > MAX_CONDITION {
        return None;
    }
    // adj(R) of R = [[1, r01, r02], [r01, 1, r12], [r02, r12, 1]].
    let adj = [
        1.0 - r12 * r12,
        r02 * r12 - r01,
        1.0 - r02 * r02,
        r01 * r12 - r02,
        r01 * r02 - r12,
        1.0 - r01 * r01,
    ];
    let det = adj[0] + r01 * adj[1] + r02 * adj[3];
    if !(det > 0.0) {
        return None;
    }
    let mut out = [0.0; 6];
    for (o, (&(i, j), v)) in out.iter_mut().zip(PAIRS.iter().zip(adj)) {
        *o = s[i] * s[j] * v / det;
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn full(c: &[f64; 6]) -> [[f64; 3]; 3] {
        unpack3(c)
    }

    /// `F · invert3(F) = I` on badly scaled SPD matrices (diagonals from 1e-6 to 1e8, the spread
    /// of range and angle information): each entry of the product within 1e-12 of the identity's,
    /// a rounding allowance of ~1e3 ε for a condition number of ~1e2 after equilibration (the
    /// scaling is exact in the equilibrated form).
    #[test]
    fn invert3_is_the_inverse() {
        let scales = [1e-6, 3.0, 1e8];
        for (r01, r02, r12) in [(0.3, -0.2, 0.5), (0.0, 0.0, 0.0), (-0.7, 0.1, 0.2), (0.9, 0.85, 0.8)] {
            let s = scales.map(f64::sqrt);
            let f = [
                s[0] * s[0],
                r01 * s[0] * s[1],
                s[1] * s[1],
                r02 * s[0] * s[2],
                r12 * s[1] * s[2],
                s[2] * s[2],
            ];
            let c = invert3(&f).expect("well conditioned");
            let (ff, cc) = (full(&f), full(&c));
            for i in 0..3 {
                for j in 0..3 {
                    // (S R S)(S⁻¹ R⁻¹ S⁻¹) = I entry by entry scales with s_i/s_j.
                    let p: f64 = (0..3).map(|q| ff[i][q] * cc[q][j]).sum();
                    let want = if i == j { 1.0 } else { 0.0 };
                    assert!((p - want).abs() <= 1e-12 * (s[i] / s[j]).max(1.0), "({i},{j}): {p}");
                }
            }
        }
    }

    /// A block-diagonal 3×3 inverts as its 2×2 block and its scalar; a singular, a nearly singular
    /// (condition 4e12 > MAX_CONDITION), an indefinite and a non-finite matrix give `None`.
    #[test]
    fn invert3_agrees_with_invert2_and_refuses_bad_matrices() {
        let f2 = [4.0, 1.5, 2.0];
        let c2 = invert2(&f2).unwrap();
        let c3 = invert3(&[4.0, 1.5, 2.0, 0.0, 0.0, 5.0]).unwrap();
        for (a, b) in c2.iter().zip(&c3[..3]) {
            assert!((a - b).abs() <= 4.0 * f64::EPSILON * a.abs().max(1.0));
        }
        assert!(c3[3] == 0.0 && c3[4] == 0.0 && (c3[5] - 0.2).abs() <= 1e-16);
        let e = 1e-12;
        assert!(invert3(&[1.0, 1.0, 1.0, 0.0, 0.0, 1.0]).is_none());
        assert!(invert3(&[1.0, 1.0 - e / 2.0, 1.0, 0.0, 0.0, 1.0]).is_none());
        assert!(invert3(&[1.0, 0.0, 1.0, 0.0, 2.0, 1.0]).is_none());
        assert!(invert3(&[1.0, 0.0, 1.0, 0.0, f64::NAN, 1.0]).is_none());
        assert!(invert3(&[-1.0, 0.0, 1.0, 0.0, 0.0, 1.0]).is_none());
    }
}
