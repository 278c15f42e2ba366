//! The double-double oracle of both bounds on a planar array (docs/model.md §10), the planar
//! extension of [`crate::precise`]: element distances `sqrt(d² + ρ² − 2du)` with the exact
//! double-double square root (never the series), the closed-form derivatives in `(d, θ, φ)` with
//! the *full* range column, the dense `Q_m`, the explicit projector `P⊥ = I − A(AᴴA)⁻¹Aᴴ`, the
//! `3K × 3K` inversion (equilibrated Gauss–Jordan) and the Cartesian CRB `G C Gᵀ`, all in
//! double-double (about 31 digits). No production kernel is called: the array, band, users and
//! analog setting are read as their `f64` inputs.

#![allow(non_snake_case)]

use fim_crb::{Bound, PlanarPositionErrorBound};
use hybrid_array::AnalogConfig;
use nf_channel::{Band, Spherical, Ura};

use crate::precise::{C, CMat, Cd, Dd, dense_q, path_gain_dd, phase_shifters, real_inverse, sin_cos};

/// A planar FIM and its position error bounds in double-double.
#[derive(Clone, Debug)]
pub struct PlanarDd {
    /// `3K × 3K` polar FIM, row-major, `η = [d.., θ.., φ..]`.
    pub fim: Vec<Dd>,
    /// Total PEB `sqrt(tr G C Gᵀ)`, metres (`None` if singular).
    pub peb_total_m: Option<Dd>,
    /// Per-user PEB (3×3 blocks), metres.
    pub peb_per_user_m: Vec<Dd>,
}

impl PlanarDd {
    /// `max_ij |F_ij − F^dd_ij| / sqrt(F^dd_ii F^dd_jj)` (`+∞` for NaN or a wrong shape).
    pub fn fim_error(&self, f: &faer::Mat<f64>) -> f64 {
        let np = (self.fim.len() as f64).sqrt() as usize;
        if f.nrows() != np || f.ncols() != np {
            return f64::INFINITY;
        }
        let mut worst: f64 = 0.0;
        for i in 0..np {
            for j in 0..np {
                let e = ((Dd::from(f[(i, j)]) - self.fim[i * np + j]).abs()
                    / (self.fim[i * np + i] * self.fim[j * np + j]).sqrt())
                .to_f64();
                if !(e <= worst) {
                    worst = if e.is_nan() { f64::INFINITY } else { e };
                }
            }
        }
        worst
    }

    /// The largest relative error of the total and per-user PEBs (`+∞` if missing or NaN).
    pub fn peb_error(&self, p: &PlanarPositionErrorBound) -> f64 {
        let Some(total) = self.peb_total_m else { return f64::INFINITY };
        if p.per_user_m.len() != self.peb_per_user_m.len() {
            return f64::INFINITY;
        }
        let rel = |got: f64, want: Dd| ((Dd::from(got) - want).abs() / want).to_f64();
        let errs: Vec<f64> = std::iter::once(rel(p.total_m, total))
            .chain(p.per_user_m.iter().zip(&self.peb_per_user_m).map(|(g, w)| rel(*g, *w)))
            .collect();
        crate::checks::nan_max(errs)
    }
}

/// Distances and closed-form derivatives `∂d_n/∂d = (d − u)/d_n`, `∂d_n/∂θ = −d y cφcθ/d_n`,
/// `∂d_n/∂φ = d(y sφsθ − z cφ)/d_n` (docs/model.md §10) in double-double.
struct PlanarGeometryDd {
    dist: Vec<Dd>,
    dd: Vec<Dd>,
    dt: Vec<Dd>,
    dp: Vec<Dd>,
}

fn geometry(ura: &Ura, u: Spherical) -> PlanarGeometryDd {
    let d = Dd::from(u.range_m);
    let (st, ct) = sin_cos(Dd::from(u.azimuth_rad));
    let (sp, cp) = sin_cos(Dd::from(u.elevation_rad));
    let mut g = PlanarGeometryDd { dist: vec![], dd: vec![], dt: vec![], dp: vec![] };
    for n in 0..ura.elements() {
        let (p, q) = (n % ura.per_row(), n / ura.per_row());
        let y = Dd::from(p as f64) * Dd::from(ura.spacing_y_m());
        let z = Dd::from(q as f64) * Dd::from(ura.spacing_z_m());
        let un = y * cp * st + z * sp;
        let dn = (d.sqr() + y.sqr() + z.sqr() - Dd::from(2.0) * d * un).sqrt();
        g.dd.push((d - un) / dn);
        g.dt.push(-(d * y * cp * ct) / dn);
        g.dp.push(d * (y * sp * st - z * cp) / dn);
        g.dist.push(dn);
    }
    g
}

/// Subcarriers `f_m = f_c + (m − (M−1)/2)·B/M` in double-double.
fn frequencies(band: &Band) -> Vec<Dd> {
    let m = band.subcarriers();
    let df = Dd::from(band.bandwidth_hz()) / Dd::from(m as f64);
    (0..m).map(|i| Dd::from(band.carrier_hz()) + Dd::from(i as f64 - (m as f64 - 1.0) / 2.0) * df).collect()
}

/// The expected-pilot planar FIM of `bound` (`P = L·I`, `Π_m = L·diag(α²)`) for `users` of
/// `ura` through `analog`, at per-antenna SNR `snr_linear` with `σ_m² = Σ_k α_{m,k}²/SNR`, and its
/// PEBs, every step in double-double (module docs).
///
/// # Panics
/// If the analog setting is not for the array.
pub fn dense_planar_fim_dd(
    ura: &Ura,
    band: &Band,
    users: &[Spherical],
    snapshots: usize,
    snr_linear: f64,
    analog: &AnalogConfig,
    bound: Bound,
) -> PlanarDd {
    let part = analog.partition();
    let (n, nd) = (part.elements(), part.rf_chains());
    assert_eq!(n, ura.elements(), "analog setting for another array");
    let k = users.len();
    let np = 3 * k;
    let l = Dd::from(snapshots as f64);
    let snr = Dd::from(snr_linear);
    let gain = Dd::from(part.elements_per_chain() as f64);
    let geoms: Vec<PlanarGeometryDd> = users.iter().map(|&u| geometry(ura, u)).collect();
    let ps = phase_shifters(analog);
    let mut fim = vec![Dd::ZERO; np * np];
    // The planar oracle covers the two bounds the planar code computes (docs/model.md §10).
    let known = match bound {
        Bound::KnownPilot => true,
        Bound::Conditional => false,
        Bound::PilotGain | Bound::PilotClock => panic!("the planar oracle has no pilot-aware bound"),
    };
    for f in frequencies(band) {
        let q = dense_q(analog, &ps, f);
        let km = Dd::TWO_PI * f / Dd::from(C);
        let fc = f / Dd::from(C);
        let alpha: Vec<Dd> = users.iter().map(|u| path_gain_dd(f, Dd::from(u.range_m))).collect();
        let var = alpha.iter().fold(Dd::ZERO, |a, &b| a + b.sqr()) / snr;
        let cm = Dd::from(2.0) / (gain * var);
        let mut a_el = CMat::zeros(n, k);
        let mut g_el = CMat::zeros(n, np);
        for (u, g) in geoms.iter().enumerate() {
            let d = Dd::from(users[u].range_m);
            for i in 0..n {
                let e = Cd::cis_turns(-(fc * g.dist[i]));
                let col = |w: Dd| Cd::new(Dd::ZERO, -(km * w));
                a_el.set(i, u, e);
                let s = if known { e.scale(alpha[u]) } else { e };
                let range =
                    if known { Cd::new(-(Dd::ONE / d), Dd::ZERO) + col(g.dd[i]) } else { col(g.dd[i]) };
                g_el.set(i, u, s * range);
                g_el.set(i, k + u, s * col(g.dt[i]));
                g_el.set(i, 2 * k + u, s * col(g.dp[i]));
            }
        }
        let y = q.mul(&g_el);
        let h = if known {
            y.adjoint().mul(&y)
        } else {
            let a = q.mul(&a_el);
            let gram_inv = a.adjoint().mul(&a).inverse().expect("dependent steering vectors");
            let p_perp = CMat::identity(nd).sub(&a.mul(&gram_inv).mul(&a.adjoint()));
            y.adjoint().mul(&p_perp).mul(&y)
        };
        for i in 0..np {
            for j in 0..np {
                let (ua, ub) = (i % k, j % k);
                if ua != ub {
                    continue;
                }
                let w = if known { l } else { l * alpha[ua].sqr() };
                fim[i * np + j] = fim[i * np + j] + cm * w * h.at(i, j).re;
            }
        }
    }
    let Some(crb) = real_inverse(&fim, np) else {
        return PlanarDd { fim, peb_total_m: None, peb_per_user_m: vec![] };
    };
    // G = ∂p/∂η per user: columns d, θ, φ of p = d(cφcθ, cφsθ, sφ).
    let mut t = vec![Dd::ZERO; np * np];
    for (i, u) in users.iter().enumerate() {
        let d = Dd::from(u.range_m);
        let (st, ct) = sin_cos(Dd::from(u.azimuth_rad));
        let (sp, cp) = sin_cos(Dd::from(u.elevation_rad));
        let g = [
            [cp * ct, -(d * cp * st), -(d * sp * ct)],
            [cp * st, d * cp * ct, -(d * sp * st)],
            [sp, Dd::ZERO, d * cp],
        ];
        for a in 0..3 {
            for b in 0..3 {
                t[(a * k + i) * np + b * k + i] = g[a][b];
            }
        }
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
    let per_user = (0..k).map(|i| (ce[i] + ce[k + i] + ce[2 * k + i]).sqrt()).collect();
    let total = ce.iter().fold(Dd::ZERO, |a, &b| a + b).sqrt();
    PlanarDd { fim, peb_total_m: Some(total), peb_per_user_m: per_user }
}
