//! An extended-precision oracle for both bounds (docs/model.md §7) at Table I.
//!
//! Every quantity is carried in double-double arithmetic (about 31 significant digits): the
//! subcarrier frequencies, the element distances (exact square root, never the series of
//! docs/decisions.md entry 26), the phases (reduced in turns, `f d / c` minus its nearest integer, so
//! the argument reduction of `sin`/`cos` is itself double-double), the dense `Q_m`, the derivative
//! columns from the closed forms of docs/model.md §3 (the *full* range column), the explicit
//! projector `P⊥ = I − A(AᴴA)⁻¹Aᴴ`, the sums, the `2K × 2K` inversion and the PEB. Nothing here
//! calls a production kernel: the scenario and the analog setting are read only as their `f64`
//! inputs (`N`, `Δ`, `f_c`, `B`, `M`, users, `L`, SNR, `φ_n`, `t_{i,l}`).
//!
//! Arithmetic: the [`qd`] crate (already in the tree through faer) supplies the double-double
//! `+ − × ÷ √` (Dekker/Knuth two-sum, fma two-product); its `+` operator is the fast "sloppy"
//! addition, so [`Dd`] maps `+` and `−` to its accurate (IEEE-style) addition, which keeps the
//! relative error bound under cancellation. `qd` has no trigonometry: [`sin_cos_turns`] reduces
//! the argument to an eighth of a turn and sums the Taylor series (16 terms, remainder < 2e-39).
//!
//! A brute force with explicit nuisance amplitudes ([`brute_force_conditional_dd`]) checks the
//! Conditional bound by another road: central differences of the effective steering instead of
//! closed-form derivatives, and the Schur complement of the amplitudes instead of the projector.

#![allow(non_snake_case)]

use std::ops::{Add, Div, Mul, Neg, Sub};

use faer::Mat;
use fim_crb::{Bound, PilotModel, PositionErrorBound, fisher_information};
use hybrid_array::{AnalogConfig, Combiner, Partition, presets};
use nf_channel::{Pilots, Polar, Scenario, trial_rng};
use qd::Quad;

use crate::checks::Check;

/// A double-double number (`hi + lo`, `|lo| ≤ ulp(hi)/2`): about 31 significant digits.
/// `+` and `−` are the accurate double-double additions (never `qd`'s sloppy one).
#[derive(Clone, Copy, Debug, PartialEq, PartialOrd)]
pub struct Dd(pub Quad);

impl Dd {
    /// 0.
    pub const ZERO: Dd = Dd(Quad(0.0, 0.0));
    /// 1.
    pub const ONE: Dd = Dd(Quad(1.0, 0.0));
    /// `2π` (exact doubling of `qd`'s double-double π, error ≈ 2.4e-32).
    pub const TWO_PI: Dd = Dd(Quad(2.0 * Quad::PI.0, 2.0 * Quad::PI.1));

    /// The exact double-double value of an `f64`.
    pub const fn from_f64(x: f64) -> Dd {
        Dd(Quad(x, 0.0))
    }

    /// `hi + lo` rounded to the nearest `f64`.
    pub fn to_f64(self) -> f64 {
        self.0.0 + self.0.1
    }

    /// The leading `f64` component.
    pub fn hi(self) -> f64 {
        self.0.0
    }

    /// `|x|`.
    pub fn abs(self) -> Dd {
        if self.0.0 < 0.0 { -self } else { self }
    }

    /// `√x` (double-double Newton step of `qd`); NaN for `x < 0`.
    pub fn sqrt(self) -> Dd {
        if self.0.0 < 0.0 { Dd(Quad::NAN) } else { Dd(self.0.sqrt()) }
    }

    /// `x²`.
    pub fn sqr(self) -> Dd {
        self * self
    }
}

impl From<f64> for Dd {
    fn from(x: f64) -> Dd {
        Dd::from_f64(x)
    }
}

impl Add for Dd {
    type Output = Dd;
    fn add(self, rhs: Dd) -> Dd {
        Dd(self.0.add_accurate(rhs.0))
    }
}

impl Sub for Dd {
    type Output = Dd;
    fn sub(self, rhs: Dd) -> Dd {
        Dd(self.0.sub_accurate(rhs.0))
    }
}

impl Mul for Dd {
    type Output = Dd;
    fn mul(self, rhs: Dd) -> Dd {
        Dd(self.0 * rhs.0)
    }
}

impl Div for Dd {
    type Output = Dd;
    fn div(self, rhs: Dd) -> Dd {
        Dd(self.0 / rhs.0)
    }
}

impl Neg for Dd {
    type Output = Dd;
    fn neg(self) -> Dd {
        Dd(-self.0)
    }
}

/// `(sin x, cos x)` for `|x| ≤ π/4` by the Taylor series through `x³¹/31!` and `x³⁰/30!`: the
/// first omitted term is at most `(π/4)³²/32! < 2e-39`.
fn sin_cos_small(x: Dd) -> (Dd, Dd) {
    let x2 = x.sqr();
    let (mut s, mut ts) = (x, x);
    let (mut c, mut tc) = (Dd::ONE, Dd::ONE);
    for k in 1..=15 {
        let k2 = 2.0 * k as f64;
        ts = -(ts * x2) / Dd::from(k2 * (k2 + 1.0));
        tc = -(tc * x2) / Dd::from((k2 - 1.0) * k2);
        s = s + ts;
        c = c + tc;
    }
    (s, c)
}

/// `(sin 2πt, cos 2πt)` for an angle of `t` turns. The reduction is exact in double-double:
/// `t` minus its nearest integer, then minus the nearest quarter turn (both exact subtractions),
/// leaving `|s| ≤ 1/8` turn for [`sin_cos_small`].
pub fn sin_cos_turns(t: Dd) -> (Dd, Dd) {
    let r = t - Dd::from(t.hi().round());
    let q = (4.0 * r.hi()).round();
    let s = r - Dd::from(q / 4.0);
    let (sn, cs) = sin_cos_small(s * Dd::TWO_PI);
    match (q as i64).rem_euclid(4) {
        0 => (sn, cs),
        1 => (cs, -sn),
        2 => (-sn, -cs),
        _ => (-cs, sn),
    }
}

/// `(sin x, cos x)` for `x` in radians: `x / 2π` turns.
pub fn sin_cos(x: Dd) -> (Dd, Dd) {
    sin_cos_turns(x / Dd::TWO_PI)
}

/// A complex double-double number.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cd {
    /// Real part.
    pub re: Dd,
    /// Imaginary part.
    pub im: Dd,
}

impl Cd {
    /// 0.
    pub const ZERO: Cd = Cd { re: Dd::ZERO, im: Dd::ZERO };
    /// 1.
    pub const ONE: Cd = Cd { re: Dd::ONE, im: Dd::ZERO };

    /// `re + j·im`.
    pub fn new(re: Dd, im: Dd) -> Cd {
        Cd { re, im }
    }

    /// `exp(j 2π t)` for `t` turns.
    pub fn cis_turns(t: Dd) -> Cd {
        let (s, c) = sin_cos_turns(t);
        Cd { re: c, im: s }
    }

    /// Complex conjugate.
    pub fn conj(self) -> Cd {
        Cd { re: self.re, im: -self.im }
    }

    /// Multiplication by a real number.
    pub fn scale(self, a: Dd) -> Cd {
        Cd { re: self.re * a, im: self.im * a }
    }

    /// `|z|²`.
    pub fn norm_sqr(self) -> Dd {
        self.re.sqr() + self.im.sqr()
    }
}

impl Add for Cd {
    type Output = Cd;
    fn add(self, b: Cd) -> Cd {
        Cd { re: self.re + b.re, im: self.im + b.im }
    }
}

impl Sub for Cd {
    type Output = Cd;
    fn sub(self, b: Cd) -> Cd {
        Cd { re: self.re - b.re, im: self.im - b.im }
    }
}

impl Mul for Cd {
    type Output = Cd;
    fn mul(self, b: Cd) -> Cd {
        Cd { re: self.re * b.re - self.im * b.im, im: self.re * b.im + self.im * b.re }
    }
}

impl Div for Cd {
    type Output = Cd;
    fn div(self, b: Cd) -> Cd {
        let n = b.norm_sqr();
        let p = self * b.conj();
        Cd { re: p.re / n, im: p.im / n }
    }
}

/// A dense complex double-double matrix, row-major.
#[derive(Clone, Debug)]
pub(crate) struct CMat {
    pub(crate) rows: usize,
    pub(crate) cols: usize,
    pub(crate) v: Vec<Cd>,
}

impl CMat {
    pub(crate) fn zeros(rows: usize, cols: usize) -> Self {
        Self { rows, cols, v: vec![Cd::ZERO; rows * cols] }
    }
    pub(crate) fn at(&self, i: usize, j: usize) -> Cd {
        self.v[i * self.cols + j]
    }
    pub(crate) fn set(&mut self, i: usize, j: usize, z: Cd) {
        self.v[i * self.cols + j] = z;
    }
    pub(crate) fn identity(n: usize) -> Self {
        let mut m = Self::zeros(n, n);
        for i in 0..n {
            m.set(i, i, Cd::ONE);
        }
        m
    }
    /// `self · b`, explicit sums in index order.
    pub(crate) fn mul(&self, b: &CMat) -> CMat {
        assert_eq!(self.cols, b.rows);
        let mut out = CMat::zeros(self.rows, b.cols);
        for i in 0..self.rows {
            for j in 0..b.cols {
                let mut s = Cd::ZERO;
                for k in 0..self.cols {
                    s = s + self.at(i, k) * b.at(k, j);
                }
                out.set(i, j, s);
            }
        }
        out
    }
    pub(crate) fn adjoint(&self) -> CMat {
        let mut out = CMat::zeros(self.cols, self.rows);
        for i in 0..self.rows {
            for j in 0..self.cols {
                out.set(j, i, self.at(i, j).conj());
            }
        }
        out
    }
    pub(crate) fn sub(&self, b: &CMat) -> CMat {
        CMat { rows: self.rows, cols: self.cols, v: self.v.iter().zip(&b.v).map(|(x, y)| *x - *y).collect() }
    }
    /// Inverse by Gauss–Jordan elimination with partial pivoting; `None` if singular.
    pub(crate) fn inverse(&self) -> Option<CMat> {
        let n = self.rows;
        let mut a = self.clone();
        let mut inv = CMat::identity(n);
        for col in 0..n {
            let p = (col..n).max_by(|&x, &y| {
                a.at(x, col)
                    .norm_sqr()
                    .partial_cmp(&a.at(y, col).norm_sqr())
                    .unwrap_or(std::cmp::Ordering::Equal)
            })?;
            if !(a.at(p, col).norm_sqr().hi() > 0.0) {
                return None;
            }
            for j in 0..n {
                a.v.swap(col * n + j, p * n + j);
                inv.v.swap(col * n + j, p * n + j);
            }
            let piv = a.at(col, col);
            for j in 0..n {
                a.set(col, j, a.at(col, j) / piv);
                inv.set(col, j, inv.at(col, j) / piv);
            }
            for i in 0..n {
                if i != col {
                    let f = a.at(i, col);
                    for j in 0..n {
                        a.set(i, j, a.at(i, j) - f * a.at(col, j));
                        inv.set(i, j, inv.at(i, j) - f * inv.at(col, j));
                    }
                }
            }
        }
        Some(inv)
    }
}

/// Inverse of a real symmetric positive definite matrix (row-major `n × n`) by Gauss–Jordan with
/// partial pivoting in double-double; `None` if a pivot is not positive-finite.
pub(crate) fn real_inverse(a: &[Dd], n: usize) -> Option<Vec<Dd>> {
    let mut c = CMat { rows: n, cols: n, v: a.iter().map(|&x| Cd::new(x, Dd::ZERO)).collect() };
    // Equilibrate first (the polar FIM mixes 1/m² and 1/rad²): D^{-1/2} F D^{-1/2}.
    let s: Vec<Dd> = (0..n).map(|i| Dd::ONE / a[i * n + i].sqrt()).collect();
    if s.iter().any(|x| !x.hi().is_finite() || !(x.hi() > 0.0)) {
        return None;
    }
    for i in 0..n {
        for j in 0..n {
            c.set(i, j, c.at(i, j).scale(s[i] * s[j]));
        }
    }
    let inv = c.inverse()?;
    Some((0..n * n).map(|ij| inv.v[ij].re * s[ij / n] * s[ij % n]).collect())
}

/// Speed of light, m/s (exact).
pub(crate) const C: f64 = 299_792_458.0;

/// The element distances and their closed-form derivatives (docs/model.md §1, §3) in
/// double-double, with the exact square root.
struct GeometryDd {
    dist: Vec<Dd>,
    ddist_dd: Vec<Dd>,
    ddist_dtheta: Vec<Dd>,
}

fn geometry_dd(elements: usize, spacing_m: f64, d: Dd, theta: Dd) -> GeometryDd {
    let (st, ct) = sin_cos(theta);
    let mut g = GeometryDd { dist: vec![], ddist_dd: vec![], ddist_dtheta: vec![] };
    for n in 0..elements {
        let r = Dd::from(n as f64) * Dd::from(spacing_m);
        let dn = (d.sqr() + r.sqr() - Dd::from(2.0) * d * r * st).sqrt();
        g.ddist_dd.push((d - r * st) / dn);
        g.ddist_dtheta.push(-(d * r * ct) / dn);
        g.dist.push(dn);
    }
    g
}

/// The subcarrier frequencies `f_m = f_c + (m − (M−1)/2)·B/M` (docs/model.md §2) in double-double.
fn frequencies_dd(sc: &Scenario) -> Vec<Dd> {
    let b = sc.band();
    let m = b.subcarriers();
    let df = Dd::from(b.bandwidth_hz()) / Dd::from(m as f64);
    (0..m).map(|i| Dd::from(b.carrier_hz()) + Dd::from(i as f64 - (m as f64 - 1.0) / 2.0) * df).collect()
}

/// The dense `Q_m` (docs/model.md §4): `Q_m[i, n] = exp(+j2πf_m t_{i,l(n)})·exp(jφ_n)` if `i = i(n)`.
pub(crate) fn dense_q(analog: &AnalogConfig, ps: &[Cd], f: Dd) -> CMat {
    let p: Partition = analog.partition();
    let mut q = CMat::zeros(p.rf_chains(), p.elements());
    for i in 0..p.rf_chains() {
        for n in 0..p.elements() {
            if p.chain_of(n) == i {
                let t = Cd::cis_turns(f * Dd::from(analog.delay_s(i, p.ttd_of(n))));
                q.set(i, n, t * ps[n]);
            }
        }
    }
    q
}

/// The phase shifters `exp(jφ_n)` in double-double.
pub(crate) fn phase_shifters(analog: &AnalogConfig) -> Vec<Cd> {
    analog.phases_rad().iter().map(|&phi| Cd::cis_turns(Dd::from(phi) / Dd::TWO_PI)).collect()
}

/// `exp(−j 2π f d_n / c)` for every element: the phase is reduced in turns `f d_n / c`.
fn unit_steering(g: &GeometryDd, f: Dd) -> Vec<Cd> {
    let fc = f / Dd::from(C);
    g.dist.iter().map(|&dn| Cd::cis_turns(-(fc * dn))).collect()
}

/// Path gain `α = c / (4π f d)` (docs/model.md §3).
pub(crate) fn path_gain_dd(f: Dd, d: Dd) -> Dd {
    Dd::from(C) / (Dd::from(2.0) * Dd::TWO_PI * f * d)
}

/// A FIM and its position error bounds in double-double.
#[derive(Clone, Debug)]
pub struct DdBounds {
    /// `2K × 2K` polar FIM, row-major, `η = [d_0..d_{K−1}, θ_0..θ_{K−1}]`.
    pub fim: Vec<Dd>,
    /// Total PEB `sqrt(tr F_E⁻¹)`, metres (`None` if the FIM is singular).
    pub peb_total_m: Option<Dd>,
    /// Per-user PEB, metres.
    pub peb_per_user_m: Vec<Dd>,
}

impl DdBounds {
    fn new(users: &[Polar], fim: Vec<Dd>) -> Self {
        let k = users.len();
        let np = 2 * k;
        let Some(crb) = real_inverse(&fim, np) else {
            return Self { fim, peb_total_m: None, peb_per_user_m: vec![] };
        };
        // T = ∂p/∂η: x = d cos θ, y = d sin θ; C_E = T C Tᵀ.
        let mut t = vec![Dd::ZERO; np * np];
        for (i, u) in users.iter().enumerate() {
            let d = Dd::from(u.range_m);
            let (s, c) = sin_cos(Dd::from(u.angle_rad));
            t[i * np + i] = c;
            t[i * np + k + i] = -(d * s);
            t[(k + i) * np + i] = s;
            t[(k + i) * np + k + i] = d * c;
        }
        let diag = |r: usize| {
            let mut acc = Dd::ZERO;
            for a in 0..np {
                for b in 0..np {
                    acc = acc + t[r * np + a] * crb[a * np + b] * t[r * np + b];
                }
            }
            acc
        };
        let ce: Vec<Dd> = (0..np).map(diag).collect();
        let per_user: Vec<Dd> = (0..k).map(|i| (ce[i] + ce[k + i]).sqrt()).collect();
        let total = ce.iter().fold(Dd::ZERO, |a, &b| a + b).sqrt();
        Self { fim, peb_total_m: Some(total), peb_per_user_m: per_user }
    }

    /// `max_ij |F_ij − F^dd_ij| / sqrt(F^dd_ii F^dd_jj)`: the error of `f` in the equilibrated FIM
    /// (NaN or a wrong shape gives `+∞`).
    pub fn fim_error(&self, f: &Mat<f64>) -> f64 {
        let np = (self.fim.len() as f64).sqrt() as usize;
        if f.nrows() != np || f.ncols() != np {
            return f64::INFINITY;
        }
        let mut worst: f64 = 0.0;
        for i in 0..np {
            for j in 0..np {
                let e = (Dd::from(f[(i, j)]) - self.fim[i * np + j]).abs()
                    / (self.fim[i * np + i] * self.fim[j * np + j]).sqrt();
                let e = e.to_f64();
                if !(e <= worst) {
                    worst = if e.is_nan() { f64::INFINITY } else { e };
                }
            }
        }
        worst
    }

    /// The largest relative error of the total and per-user PEBs of `p` (`+∞` if either side
    /// is missing or NaN).
    pub fn peb_error(&self, p: &PositionErrorBound) -> f64 {
        let Some(total) = self.peb_total_m else { return f64::INFINITY };
        if p.per_user_m.len() != self.peb_per_user_m.len() {
            return f64::INFINITY;
        }
        let rel = |got: f64, want: Dd| ((Dd::from(got) - want).abs() / want).to_f64();
        let errs: Vec<f64> = std::iter::once(rel(p.total_m, total))
            .chain(p.per_user_m.iter().zip(&self.peb_per_user_m).map(|(g, w)| rel(*g, *w)))
            .collect();
        // f64::max would drop a NaN.
        if errs.iter().any(|e| e.is_nan()) { f64::INFINITY } else { errs.into_iter().fold(0.0, f64::max) }
    }
}

/// The expected-pilot FIM of `bound` (docs/model.md §7) for the scenario's users through `analog`,
/// every step in double-double (see the module documentation):
/// - KnownPilot: `F = (2/(N_t N_s)) Σ_m σ_m⁻² Re{(G_mᴴ Q_mᴴ Q_m G_m) ∘ P̃}`, `P = L·I`;
/// - Conditional: `F = (2/(N_t N_s)) Σ_m σ_m⁻² Re{(Ḋ_mᴴ Q_mᴴ P⊥_m Q_m Ḋ_m) ∘ Π̃_m}`,
///   `Π_m = L·diag(α_{m,k}²)`, with the full range column `−j k_m ∂d_{k,n}/∂d_k ·ā`.
///
/// # Panics
/// If the analog setting is not for the scenario's array.
pub fn dense_fim_dd(sc: &Scenario, analog: &AnalogConfig, bound: Bound) -> DdBounds {
    dense_fim_dd_with(sc, analog, bound, RangeColumnDd::Full)
}

/// The range column of the Conditional oracle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RangeColumnDd {
    /// `−j k_m ∂d_{k,n}/∂d_k · ā` (what [`dense_fim_dd`] uses: the cancellation is left to the
    /// explicit projector and double-double).
    Full,
    /// `−j k_m (∂d_{k,n}/∂d_k − 1) · ā`, the curvature-only column (docs/model.md §7 numerics): it
    /// differs from the full one by a multiple of `ā`, which `P⊥` removes, so both give the same
    /// FIM; their agreement measures the digits the oracle keeps through the cancellation.
    Curvature,
}

/// [`dense_fim_dd`] with a choice of the Conditional range column (ignored for KnownPilot). The
/// pilot-aware bounds go to [`dense_pilot_fim_dd`] with expected pilots (the full column always).
///
/// # Panics
/// If the analog setting is not for the scenario's array.
pub fn dense_fim_dd_with(
    sc: &Scenario,
    analog: &AnalogConfig,
    bound: Bound,
    column: RangeColumnDd,
) -> DdBounds {
    if bound.uses_pilots() {
        return dense_pilot_fim_dd(sc, analog, bound, None);
    }
    let part = analog.partition();
    let (n, nd) = (part.elements(), part.rf_chains());
    assert_eq!(n, sc.ula().elements(), "analog setting for another array");
    let users = sc.users();
    let k = users.len();
    let np = 2 * k;
    let l = Dd::from(sc.snapshots() as f64);
    let snr = Dd::from(sc.snr().linear());
    let gain = Dd::from(part.elements_per_chain() as f64);
    let geoms: Vec<GeometryDd> = users
        .iter()
        .map(|u| geometry_dd(n, sc.ula().spacing_m(), Dd::from(u.range_m), Dd::from(u.angle_rad)))
        .collect();
    let ps = phase_shifters(analog);
    let mut fim = vec![Dd::ZERO; np * np];
    for f in frequencies_dd(sc) {
        let q = dense_q(analog, &ps, f);
        let km = Dd::TWO_PI * f / Dd::from(C);
        let alpha: Vec<Dd> = users.iter().map(|u| path_gain_dd(f, Dd::from(u.range_m))).collect();
        let var = alpha.iter().fold(Dd::ZERO, |a, &b| a + b.sqr()) / snr;
        let cm = Dd::from(2.0) / (gain * var);
        // Element-domain columns: steering (K) and derivatives (2K).
        let mut a_el = CMat::zeros(n, k);
        let mut g_el = CMat::zeros(n, np);
        for (u, g) in geoms.iter().enumerate() {
            let e = unit_steering(g, f);
            let d = Dd::from(users[u].range_m);
            for i in 0..n {
                let mjk_dd = Cd::new(Dd::ZERO, -(km * g.ddist_dd[i]));
                let mjk_dt = Cd::new(Dd::ZERO, -(km * g.ddist_dtheta[i]));
                a_el.set(i, u, e[i]);
                match bound {
                    Bound::KnownPilot | Bound::PilotGain | Bound::PilotClock => {
                        let s = e[i].scale(alpha[u]);
                        g_el.set(i, u, s * (Cd::new(-(Dd::ONE / d), Dd::ZERO) + mjk_dd));
                        g_el.set(i, k + u, s * mjk_dt);
                    }
                    Bound::Conditional => {
                        let mjk_dd = match column {
                            RangeColumnDd::Full => mjk_dd,
                            RangeColumnDd::Curvature => Cd::new(Dd::ZERO, -(km * (g.ddist_dd[i] - Dd::ONE))),
                        };
                        g_el.set(i, u, e[i] * mjk_dd);
                        g_el.set(i, k + u, e[i] * mjk_dt);
                    }
                }
            }
        }
        let y = q.mul(&g_el);
        let h = match bound {
            Bound::KnownPilot | Bound::PilotGain | Bound::PilotClock => y.adjoint().mul(&y),
            Bound::Conditional => {
                let a = q.mul(&a_el);
                let gram_inv = a.adjoint().mul(&a).inverse().expect("dependent steering vectors");
                let p_perp = CMat::identity(nd).sub(&a.mul(&gram_inv).mul(&a.adjoint()));
                y.adjoint().mul(&p_perp).mul(&y)
            }
        };
        for i in 0..np {
            for j in 0..np {
                let (ua, ub) = (i % k, j % k);
                if ua != ub {
                    continue; // expected pilots: P = L·I, Π = L·diag(α²)
                }
                let w = match bound {
                    Bound::Conditional => l * alpha[ua].sqr(),
                    _ => l,
                };
                fim[i * np + j] = fim[i * np + j] + cm * w * h.at(i, j).re;
            }
        }
    }
    DdBounds::new(users, fim)
}

/// The pilot-aware FIM of docs/model.md §11 in double-double, dense: the *full* real FIM over
/// `[d_0..d_{K−1}, θ_0..θ_{K−1}]` and every user's nuisances `Re g_k, Im g_k` (and `δ_k` in
/// seconds for [`Bound::PilotClock`]), `F_ij = (2/(N_t N_s)) Σ_m σ_m⁻² Re{(h_{m,i}ᴴ h_{m,j}) P_{k(i)k(j)}}`
/// with `h = Q_m ∂s/∂ϑ` from the dense `Q_m` and the closed-form derivatives of docs/model.md §3 (the
/// *full* range column, amplitude term included), `∂s/∂δ_k = −j2πf_m s`, and the pilot Gram
/// `P_{ab} = Σ_l c_a(l)* c_b(l)` summed in double-double from the `f64` symbols (`L·I` for `None`);
/// then the Schur complement `F_pp − F_pν F_νν⁻¹ F_νp` of the nuisance block by a double-double
/// Gauss–Jordan inverse. With `M = 1` pilot-clock drops `δ` (docs/model.md §11). Nothing here
/// shares code with the production kernel (no curvature column, no Gram–Schmidt, no stacking).
///
/// # Panics
/// If `bound` is not a pilot-aware bound, or the analog setting or pilots do not fit the scenario.
pub fn dense_pilot_fim_dd(
    sc: &Scenario,
    analog: &AnalogConfig,
    bound: Bound,
    pilots: Option<&Pilots>,
) -> DdBounds {
    assert!(bound.uses_pilots(), "dense_pilot_fim_dd is for pilot-gain and pilot-clock");
    let part = analog.partition();
    let n = part.elements();
    assert_eq!(n, sc.ula().elements(), "analog setting for another array");
    let users = sc.users();
    let k = users.len();
    let freqs = frequencies_dd(sc);
    let nn = if bound == Bound::PilotClock && freqs.len() > 1 { 3 } else { 2 };
    let np = 2 * k;
    let t = np + nn * k;
    let owner = |i: usize| if i < np { i % k } else { (i - np) / nn };
    let gram: Vec<Cd> =
        match pilots {
            None => (0..k * k)
                .map(|ab| {
                    if ab / k == ab % k {
                        Cd::new(Dd::from(sc.snapshots() as f64), Dd::ZERO)
                    } else {
                        Cd::ZERO
                    }
                })
                .collect(),
            Some(p) => {
                assert_eq!(p.users(), k, "pilots for another number of users");
                let c = p.symbols();
                let cd = |z: faer::c64| Cd::new(Dd::from(z.re), Dd::from(z.im));
                (0..k * k)
                    .map(|ab| {
                        (0..p.snapshots())
                            .fold(Cd::ZERO, |acc, l| acc + cd(c[(ab / k, l)]).conj() * cd(c[(ab % k, l)]))
                    })
                    .collect()
            }
        };
    let snr = Dd::from(sc.snr().linear());
    let gain = Dd::from(part.elements_per_chain() as f64);
    let geoms: Vec<GeometryDd> = users
        .iter()
        .map(|u| geometry_dd(n, sc.ula().spacing_m(), Dd::from(u.range_m), Dd::from(u.angle_rad)))
        .collect();
    let ps = phase_shifters(analog);
    let mut full = vec![Dd::ZERO; t * t];
    for f in freqs {
        let q = dense_q(analog, &ps, f);
        let km = Dd::TWO_PI * f / Dd::from(C);
        let w = Dd::TWO_PI * f;
        let alpha: Vec<Dd> = users.iter().map(|u| path_gain_dd(f, Dd::from(u.range_m))).collect();
        let var = alpha.iter().fold(Dd::ZERO, |a, &b| a + b.sqr()) / snr;
        let cm = Dd::from(2.0) / (gain * var);
        let mut el = CMat::zeros(n, t);
        for (u, g) in geoms.iter().enumerate() {
            let e = unit_steering(g, f);
            let d = Dd::from(users[u].range_m);
            for i in 0..n {
                let s = e[i].scale(alpha[u]);
                el.set(i, u, s * Cd::new(-(Dd::ONE / d), -(km * g.ddist_dd[i])));
                el.set(i, k + u, s * Cd::new(Dd::ZERO, -(km * g.ddist_dtheta[i])));
                el.set(i, np + nn * u, s);
                el.set(i, np + nn * u + 1, s * Cd::new(Dd::ZERO, Dd::ONE));
                if nn == 3 {
                    el.set(i, np + nn * u + 2, s * Cd::new(Dd::ZERO, -w));
                }
            }
        }
        let h = q.mul(&el);
        let hh = h.adjoint().mul(&h);
        for i in 0..t {
            for j in 0..t {
                let z = hh.at(i, j) * gram[owner(i) * k + owner(j)];
                full[i * t + j] = full[i * t + j] + cm * z.re;
            }
        }
    }
    let nb = t - np;
    let fbb: Vec<Dd> = (0..nb * nb).map(|ab| full[(np + ab / nb) * t + np + ab % nb]).collect();
    let Some(fbb_inv) = real_inverse(&fbb, nb) else {
        return DdBounds { fim: vec![Dd::ZERO; np * np], peb_total_m: None, peb_per_user_m: vec![] };
    };
    let mut fim = vec![Dd::ZERO; np * np];
    for i in 0..np {
        for j in 0..np {
            let mut s = full[i * t + j];
            for a in 0..nb {
                let mut x = Dd::ZERO;
                for b in 0..nb {
                    x = x + fbb_inv[a * nb + b] * full[(np + b) * t + j];
                }
                s = s - full[i * t + np + a] * x;
            }
            fim[i * np + j] = s;
        }
    }
    DdBounds::new(users, fim)
}

/// The pilot-aware bounds (expected pilots, and one realised draw of `L = 256` random pilots) at
/// Table I against [`dense_pilot_fim_dd`], for each of [`table_i_settings`]: FIM and PEB to
/// [`ORACLE_TOLERANCE`] (docs/model.md §11 numerics).
pub fn pilot_oracle_checks() -> Vec<Check> {
    let sc = Scenario::table_i();
    let pilots = Pilots::random(2, sc.snapshots(), &mut trial_rng(23, 0));
    let mut out = Vec::new();
    for (name, a) in table_i_settings(&sc) {
        let q = Combiner::new(&a, sc.band());
        for bound in [Bound::PilotGain, Bound::PilotClock] {
            for (pname, pm, pil) in [
                ("expected", PilotModel::Expected { snapshots: sc.snapshots() }, None),
                ("realised", PilotModel::Realized(&pilots), Some(&pilots)),
            ] {
                let oracle = dense_pilot_fim_dd(&sc, &a, bound, pil);
                let (fim_err, peb_err, peb_m) = match fisher_information(&sc, &q, bound, pm) {
                    Ok(f) => {
                        let pe = f
                            .peb()
                            .map(|p| (oracle.peb_error(&p), p.total_m))
                            .unwrap_or((f64::INFINITY, f64::NAN));
                        (oracle.fim_error(f.polar()), pe.0, pe.1)
                    }
                    Err(_) => (f64::INFINITY, f64::INFINITY, f64::NAN),
                };
                out.push(check(
                    format!("dd oracle, Table I, {name}: {} FIM ({pname})", bound.name()),
                    fim_err,
                    ORACLE_TOLERANCE,
                    "full FIM with nuisances, Schur in dd; max |dF_ij|/sqrt(F_ii F_jj)".into(),
                ));
                out.push(check(
                    format!("dd oracle, Table I, {name}: {} PEB ({pname})", bound.name()),
                    peb_err,
                    ORACLE_TOLERANCE,
                    format!("total and per-user, relative; total {peb_m:.3e} m at -10 dB"),
                ));
            }
        }
    }
    out
}

/// Brute-force Conditional FIM in double-double with the nuisance amplitudes carried explicitly
/// (realized pilots `c_k(l)`): real parameters `[η (2K); Re β, Im β for every (m, l, k)]`, mean
/// `μ_m(l) = Σ_k β_{m,k}(l) Q_m ā_{m,k}(η)`, `β = α c`; derivatives in `η` by central differences
/// (steps `h_d` metres, `h_θ` radians) of the double-double effective steering; the FIM of `η` is
/// the Schur complement of the nuisance block, one `(m, l)` block at a time.
///
/// # Panics
/// If the analog setting or the pilots do not fit the scenario.
pub fn brute_force_conditional_dd(
    sc: &Scenario,
    analog: &AnalogConfig,
    pilots: &Pilots,
    h_d: f64,
    h_theta: f64,
) -> DdBounds {
    let part = analog.partition();
    let n = part.elements();
    assert_eq!(n, sc.ula().elements(), "analog setting for another array");
    let users = sc.users();
    let k = users.len();
    assert_eq!(pilots.users(), k, "pilots for another number of users");
    let np = 2 * k;
    let snr = Dd::from(sc.snr().linear());
    let gain = Dd::from(part.elements_per_chain() as f64);
    let ps = phase_shifters(analog);
    let spacing = sc.ula().spacing_m();
    let mut fim = vec![Dd::ZERO; np * np];
    for f in frequencies_dd(sc) {
        let q = dense_q(analog, &ps, f);
        let steer = |d: Dd, th: Dd| -> Vec<Cd> {
            let e = unit_steering(&geometry_dd(n, spacing, d, th), f);
            let x = CMat { rows: n, cols: 1, v: e };
            q.mul(&x).v
        };
        let alpha: Vec<Dd> = users.iter().map(|u| path_gain_dd(f, Dd::from(u.range_m))).collect();
        let var = alpha.iter().fold(Dd::ZERO, |a, &b| a + b.sqr()) / snr;
        let w = Dd::from(2.0) / (gain * var);
        let mut a_cols = Vec::with_capacity(k);
        let mut d_cols = vec![Vec::new(); np];
        for (u, p) in users.iter().enumerate() {
            let (d, th) = (Dd::from(p.range_m), Dd::from(p.angle_rad));
            a_cols.push(steer(d, th));
            let (hd, ht) = (Dd::from(h_d), Dd::from(h_theta));
            let diff = |plus: Vec<Cd>, minus: Vec<Cd>, h: Dd| -> Vec<Cd> {
                let inv = Dd::ONE / (Dd::from(2.0) * h);
                plus.iter().zip(&minus).map(|(a, b)| (*a - *b).scale(inv)).collect()
            };
            d_cols[u] = diff(steer(d + hd, th), steer(d - hd, th), hd);
            d_cols[k + u] = diff(steer(d, th + ht), steer(d, th - ht), ht);
        }
        for l in 0..pilots.snapshots() {
            let beta: Vec<Cd> = (0..k)
                .map(|u| {
                    let c = pilots.symbols()[(u, l)];
                    Cd::new(Dd::from(c.re), Dd::from(c.im)).scale(alpha[u])
                })
                .collect();
            let mut cols: Vec<Vec<Cd>> = Vec::with_capacity(np + 2 * k);
            for (j, dc) in d_cols.iter().enumerate() {
                cols.push(dc.iter().map(|z| *z * beta[j % k]).collect());
            }
            for a in &a_cols {
                cols.push(a.clone());
                cols.push(a.iter().map(|z| *z * Cd::new(Dd::ZERO, Dd::ONE)).collect());
            }
            let t = cols.len();
            let inner =
                |x: &[Cd], y: &[Cd]| x.iter().zip(y).fold(Dd::ZERO, |s, (a, b)| s + (a.conj() * *b).re);
            let full: Vec<Dd> = (0..t * t).map(|ij| w * inner(&cols[ij / t], &cols[ij % t])).collect();
            let nb = t - np;
            let fbb: Vec<Dd> = (0..nb * nb).map(|ij| full[(np + ij / nb) * t + np + ij % nb]).collect();
            let fbb_inv = real_inverse(&fbb, nb).expect("amplitude block singular");
            for i in 0..np {
                for j in 0..np {
                    let mut s = full[i * t + j];
                    for a in 0..nb {
                        for b in 0..nb {
                            s = s - full[i * t + np + a] * fbb_inv[a * nb + b] * full[j * t + np + b];
                        }
                    }
                    fim[i * np + j] = fim[i * np + j] + s;
                }
            }
        }
    }
    DdBounds::new(users, fim)
}

/// Worst error of the double-double trigonometry and square root against identities and
/// 60-digit references (mpmath): `sin² + cos² = 1`, `sin(π/6) = cos(π/3) = 1/2`,
/// `sin(π/4) = √2/2`, large arguments (5.03e4 rad, 8005.12 turns, each with a non-zero low part),
/// `sin(a + b) = sin a cos b + cos a sin b` with `a` large, `√2² = 2`.
///
/// Each error is divided by `max(1, |x|)` for an argument of `|x|` radians: a double-double
/// argument is itself known only to `2⁻¹⁰⁶|x|` (and `x/2π` rounds to that), so at 5e4 rad
/// the absolute error of `sin x` is ~1e-28 however the reduction is done. The phases of the oracle
/// are formed in turns (`f d / c`, ~8e3 turns) and reduced exactly, which is the same bound.
pub fn arithmetic_error() -> f64 {
    let mut worst: f64 = 0.0;
    let mut note = |e: Dd, x: Dd| {
        let e = (e.abs() / Dd::from(x.abs().hi().max(1.0))).to_f64();
        worst = if e.is_nan() { f64::INFINITY } else { worst.max(e) };
    };
    for i in 0..200 {
        // Arguments from 1e-3 rad to 7e2 rad, with low parts.
        let h = 1e-3 * 1.07f64.powi(i);
        let x = Dd(Quad(h, h * 1e-17 * (i as f64).sin()));
        let (s, c) = sin_cos(x);
        note(s.sqr() + c.sqr() - Dd::ONE, Dd::ONE);
        let (s, c) = sin_cos(x * Dd::from(77.0));
        note(s.sqr() + c.sqr() - Dd::ONE, Dd::ONE);
    }
    let half = Dd::from(0.5);
    let one = Dd::ONE;
    note(sin_cos_turns(Dd::ONE / Dd::from(12.0)).0 - half, one);
    note(sin_cos_turns(Dd::ONE / Dd::from(6.0)).1 - half, one);
    note(sin_cos(Dd::TWO_PI / Dd::from(12.0)).0 - half, one);
    let r2 = Dd::from(2.0).sqrt();
    note(sin_cos_turns(Dd::from(0.125)).0 - r2 / Dd::from(2.0), one);
    note(r2 * r2 - Dd::from(2.0), one);
    // sin/cos of x = 50300.28052684036 + 3e-13 rad (2π·300 GHz·8 m/c), mpmath at 60 digits.
    let x = Dd(Quad(50300.28052684036, 3e-13));
    let (s, c) = sin_cos(x);
    note(s - Dd(Quad(-0.23823703434852514, 6.6196093203596985e-18)), x);
    note(c - Dd(Quad(-0.9712070404732555, 3.065445304816199e-18)), x);
    // 8005.123456789012 + 2.5e-13 turns: exact reduction, so no argument scaling.
    let (s, c) = sin_cos_turns(Dd(Quad(8005.123456789012, 2.5e-13)));
    note(s - Dd(Quad(0.7002173427842736, -2.8733834428581646e-17)), one);
    note(c - Dd(Quad(0.7139297394450879, 4.4925506790491715e-17)), one);
    // Angle addition across the reduction: a large, b small.
    let (a, b) = (x, Dd::from(0.3));
    let (sa, ca) = sin_cos(a);
    let (sb, cb) = sin_cos(b);
    note(sin_cos(a + b).0 - (sa * cb + ca * sb), x);
    worst
}

/// The analog settings of the oracle rows at Table I: all-unit, a phase-conjugate focus on user 0
/// (`t = 0`), and a true-time-delay focus on user 1 (non-zero delays, so the TTD phases
/// `exp(+j2πf_m t)` are exercised).
pub fn table_i_settings(sc: &Scenario) -> Vec<(&'static str, AnalogConfig)> {
    let part = Partition::new(256, 8, 16).expect("Table I partition");
    vec![
        ("unit", AnalogConfig::unit(part, 5e-9).expect("unit")),
        (
            "ps-focus user 0",
            presets::ps_focus(sc.ula(), sc.band(), part, 5e-9, sc.users()[0]).expect("focus"),
        ),
        (
            "ttd-focus user 1",
            presets::ttd_focus(sc.ula(), sc.band(), part, 5e-9, sc.users()[1]).expect("focus"),
        ),
    ]
}

pub(crate) fn check(name: String, measured: f64, tolerance: f64, detail: String) -> Check {
    Check { name, measured, tolerance, detail }
}

/// Relative tolerance of the production bounds against the double-double oracle (docs/model.md §7,
/// numerics): the production Conditional FIM cancels ~1e-10 of the known-amplitude range
/// information, and its stated accuracy is 1e-9 relative.
pub const ORACLE_TOLERANCE: f64 = 1e-9;

/// The production FIMs and PEBs (`fim-crb`, expected pilots, Table I) of both bounds against the
/// double-double dense oracle, for each of [`table_i_settings`]; plus the oracle's own arithmetic.
pub fn precise_oracle_checks() -> Vec<Check> {
    let sc = Scenario::table_i();
    let mut out = vec![check(
        "dd arithmetic: sin^2+cos^2, sin(pi/6), 5e4-rad reduction".into(),
        arithmetic_error(),
        1e-30,
        "max error vs identities, 60-digit references; / max(1, |x| rad)".into(),
    )];
    for (name, a) in table_i_settings(&sc) {
        let q = Combiner::new(&a, sc.band());
        for bound in [Bound::KnownPilot, Bound::Conditional] {
            let oracle = dense_fim_dd(&sc, &a, bound);
            let (fim_err, peb_err, peb_m) = match fim_crb::expected_fim(&sc, &q, bound) {
                Ok(f) => {
                    let pe = f
                        .peb()
                        .map(|p| (oracle.peb_error(&p), p.total_m))
                        .unwrap_or((f64::INFINITY, f64::NAN));
                    (oracle.fim_error(f.polar()), pe.0, pe.1)
                }
                Err(_) => (f64::INFINITY, f64::INFINITY, f64::NAN),
            };
            out.push(check(
                format!("dd oracle, Table I, {name}: {} FIM", bound.name()),
                fim_err,
                ORACLE_TOLERANCE,
                "max |dF_ij|/sqrt(F_ii F_jj)".into(),
            ));
            out.push(check(
                format!("dd oracle, Table I, {name}: {} PEB", bound.name()),
                peb_err,
                ORACLE_TOLERANCE,
                format!("total and per-user, relative; total {peb_m:.3e} m at -10 dB"),
            ));
        }
        out.push(check(
            format!("dd oracle, Table I, {name}: single-user likelihood"),
            likelihood_oracle_error(&a),
            LIKELIHOOD_TOLERANCE,
            "max relative error over 27 points, R of one -10 dB synthesis".into(),
        ));
    }
    out
}

/// Relative tolerance of the production likelihood against [`likelihood_dd`]: each subcarrier's
/// ratio `āᴴRā/āᴴā` is a sum of `N_d² = 64` products of `O(1)` terms (`ā` from a 256-element
/// sum with phases accurate to ~1e-13 rad, docs/decisions.md entries 1–2), so the value is good to
/// ~1e-13 relative; 1e-11 leaves two orders of margin and still fails on any formula error.
pub const LIKELIHOOD_TOLERANCE: f64 = 1e-11;

/// Orthogonal `±1` pilots for `K = 2` users over `L = 2` snapshots: `Σ_l c cᴴ = 2·I` exactly.
pub fn hadamard_pilots() -> Pilots {
    let s = Mat::from_fn(2, 2, |u, l| faer::c64::new(if u == 1 && l == 1 { -1.0 } else { 1.0 }, 0.0));
    Pilots::from_symbols(s).expect("unit-modulus symbols")
}

/// Central-difference steps of the brute force: `h_d = 1e-10 m`, `h_θ = 1e-11 rad`.
pub const BRUTE_STEPS: (f64, f64) = (1e-10, 1e-11);

/// Tolerance of the brute force: the central-difference truncation error of the part of a
/// derivative orthogonal to `ā` is `(k h)²/2 ≈ 2e-13` relative (`k ≤ 6.6e3 rad/m`,
/// `h_d = 1e-10 m`; `k r cos θ h_θ ≤ 8.5e-9 rad` for the angle), the double-double rounding of the
/// differences `ε_dd · 5e4 rad / (k h) ≈ 1e-21`, and the production's own accuracy 1e-9
/// (docs/model.md §7): 1e-9.
pub const BRUTE_TOLERANCE: f64 = 1e-9;

/// The production Conditional FIM with realized pilots at Table I, users at 8 m — beyond the series
/// switch of the element distances (32.5 apertures, 4.14 m; docs/decisions.md entry 26) — against the
/// double-double brute force with explicit amplitudes ([`brute_force_conditional_dd`]), ps-focus on
/// user 0, for two pilot sets over `L = 2`: the `±1` Hadamard pilots (Gram exactly `2I`, the
/// expected form) and random unit-modulus complex pilots (a full Gram: the cross-user entries and
/// the transpose in `Π̃_{ij} = (Π_mᵀ)_{k(i)k(j)}` of docs/model.md §7 are exercised).
pub fn brute_force_series_checks() -> Vec<Check> {
    let sc = Scenario::table_i();
    let settings = table_i_settings(&sc);
    let (name, a) = &settings[1];
    let q = Combiner::new(a, sc.band());
    let r_switch = sc.ula().aperture_m() * (16.0 + 272f64.sqrt());
    let mut out = Vec::new();
    for (pname, pilots) in
        [("+-1 pilots", hadamard_pilots()), ("random pilots", Pilots::random(2, 2, &mut trial_rng(19, 0)))]
    {
        let brute = brute_force_conditional_dd(&sc, a, &pilots, BRUTE_STEPS.0, BRUTE_STEPS.1);
        let (fim_err, peb_err) =
            match fisher_information(&sc, &q, Bound::Conditional, PilotModel::Realized(&pilots)) {
                Ok(f) => (
                    brute.fim_error(f.polar()),
                    f.peb().map(|p| brute.peb_error(&p)).unwrap_or(f64::INFINITY),
                ),
                Err(_) => (f64::INFINITY, f64::INFINITY),
            };
        out.push(check(
            format!("dd brute force, 8 m (series > {r_switch:.3} m), {name}, {pname}: conditional FIM"),
            fim_err,
            BRUTE_TOLERANCE,
            "explicit amplitudes (Schur), central differences, L = 2".into(),
        ));
        out.push(check(
            format!("dd brute force, 8 m (series > {r_switch:.3} m), {name}, {pname}: conditional PEB"),
            peb_err,
            BRUTE_TOLERANCE,
            "total and per-user, relative".into(),
        ));
    }
    out
}

/// The single-user concentrated likelihood `Σ_m Re(āᴴR_mā)/āᴴā`, `ā = Q_m b_m`,
/// `b_{m,n} = exp(−j2πf_m d_n/c)` (docs/model.md §6; the common phase and gain cancel in the ratio)
/// in double-double at each of `points`, from the `f64` inputs only (dense `Q_m`, exact square
/// roots, phases reduced in turns) and the `f64` covariances `R_m`, read exactly. The oracle of
/// the likelihood rows of [`likelihood_oracle_error`].
pub fn likelihood_dd(
    sc: &Scenario,
    analog: &AnalogConfig,
    covariances: &[Mat<faer::c64>],
    points: &[Polar],
) -> Vec<Dd> {
    let freqs = frequencies_dd(sc);
    let ps = phase_shifters(analog);
    let qs: Vec<CMat> = freqs.iter().map(|&f| dense_q(analog, &ps, f)).collect();
    let nd = analog.partition().rf_chains();
    let rs: Vec<CMat> = covariances
        .iter()
        .map(|r| {
            let mut m = CMat::zeros(nd, nd);
            for i in 0..nd {
                for j in 0..nd {
                    m.set(i, j, Cd::new(Dd::from(r[(i, j)].re), Dd::from(r[(i, j)].im)));
                }
            }
            m
        })
        .collect();
    points
        .iter()
        .map(|p| {
            let g = geometry_dd(
                sc.ula().elements(),
                sc.ula().spacing_m(),
                Dd::from(p.range_m),
                Dd::from(p.angle_rad),
            );
            let mut total = Dd::ZERO;
            for ((&f, q), r) in freqs.iter().zip(&qs).zip(&rs) {
                let b = unit_steering(&g, f);
                let a: Vec<Cd> =
                    (0..nd).map(|i| (0..b.len()).fold(Cd::ZERO, |s, n| s + q.at(i, n) * b[n])).collect();
                let mut num = Dd::ZERO;
                let mut den = Dd::ZERO;
                for i in 0..nd {
                    let ra = (0..nd).fold(Cd::ZERO, |s, j| s + r.at(i, j) * a[j]);
                    num = num + (a[i].conj() * ra).re;
                    den = den + a[i].norm_sqr();
                }
                total = total + num / den;
            }
            total
        })
        .collect()
}

/// Max relative error of `ap_mle::likelihood_map` (the production single-user likelihood) against
/// [`likelihood_dd`] at Table I with `analog`, on `R_m` of trial 0 of seed 1 at −10 dB, over a
/// 5 × 5 grid of the numpy peer's region (`d ∈ [6, 10] m`, `θ ∈ [π/6, π/2.5]`) and the two users.
pub fn likelihood_oracle_error(analog: &AnalogConfig) -> f64 {
    let sc = Scenario::table_i();
    let q = Combiner::new(analog, sc.band());
    let obs = ap_mle::synthesize(&sc, &q, &mut trial_rng(1, 0));
    let mut pts: Vec<Polar> = (0..25)
        .map(|i| {
            let (a, b) = ((i / 5) as f64 / 4.0, (i % 5) as f64 / 4.0);
            let th0 = std::f64::consts::PI / 6.0;
            Polar::new(6.0 + 4.0 * a, th0 + (std::f64::consts::PI / 2.5 - th0) * b)
        })
        .collect();
    pts.extend(sc.users().iter().copied());
    let got = ap_mle::likelihood_map(sc.ula(), &q, &obs, &pts);
    let want = likelihood_dd(&sc, analog, obs.covariances(), &pts);
    got.iter()
        .zip(&want)
        .map(|(&g, &w)| {
            let e = ((Dd::from(g) - w).abs() / w.abs()).to_f64();
            if e.is_nan() { f64::INFINITY } else { e }
        })
        .fold(0.0, f64::max)
}
