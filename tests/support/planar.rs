//! The validation checks of planar arrays (docs/model.md §10) for `cargo xtask verify` and
//! `tests/planar.rs`: derivatives by central differences, the 3-D curvature-only range term
//! against double-double, the double-double oracle of both bounds on an 8 × 4 array, digital ⪰
//! hybrid, `rows = 1` against the linear code to the bit, the far-field angle bounds against the
//! textbook URA formula, the Cartesian FIM against finite differences and the reference
//! magnitudes of URA-A and URA-C.

#![allow(non_snake_case)]

use faer::{Col, Mat, Side, c64};
use fim_crb::{Bound, PlanarFimWorkspace, PlanarFisherInfo, expected_fim, planar_expected_fim};
use hybrid_array::{AnalogConfig, Combiner, Partition, planar, presets};
use nf_channel::planar::{
    planar_steering, planar_steering_cartesian_derivatives, planar_steering_spherical_derivatives,
};
use nf_channel::{
    Band, Cartesian3, PlanarGeometry, PlanarScenario, Scenario, Snr, Spherical, Ura, trial_rng,
};

use crate::checks::{Check, nan_max, nan_min};
use crate::precise::{Dd, check, sin_cos};
use crate::precise_planar::dense_planar_fim_dd;

fn rel_col(a: &Col<c64>, b: &Col<c64>) -> f64 {
    (a - b).norm_l2() / b.norm_l2()
}

/// The small planar case of the oracle: 8 × 4 elements at 5 mm (`D` = 38 mm, `d_F` = 2.9 m at
/// 300 GHz), `M = 4` over 30 GHz, `L = 4`, 0 dB, users (1.0 m, 0.3, 0.1) and (1.5 m, −0.2,
/// −0.15), partition `N_d = 4` (a chain is one row), `N_t = 2`.
pub fn small_planar_scenario() -> (PlanarScenario, Partition) {
    let sc = PlanarScenario::new(
        Ura::new(8, 4, 5e-3, 5e-3).unwrap(),
        Band::new(300e9, 30e9, 4).unwrap(),
        vec![Spherical::new(1.0, 0.3, 0.1), Spherical::new(1.5, -0.2, -0.15)],
        4,
        Snr::from_db(0.0).unwrap(),
    )
    .unwrap();
    (sc, Partition::new(32, 4, 2).unwrap())
}

/// The partition of URA-A and URA-C (docs/model.md §10): `N_d = 16`, `N_t = 8`.
pub fn reference_partition() -> Partition {
    Partition::new(1024, 16, 8).unwrap()
}

/// Central differences of the planar steering vector in `d, θ, φ, x, y, z` against the exact
/// derivatives (URA-C users, top subcarrier), and of the element distances in `d, θ, φ`.
/// Steps `h = 1e-7 m`, `h_θ = h_φ = 1e-8 rad`: truncation `(k h)²/6 ≈ 7e-8` relative, rounding
/// `ε k d /(k h) ≈ 1e-8`, so 1e-6 has margin while a wrong factor of `1 + 1e-5` or a sign fails.
/// The curvature-only term `∂d_n/∂d − 1` against double-double, relative per element.
pub fn planar_derivative_checks() -> Vec<Check> {
    let sc = PlanarScenario::ura_c();
    let ura = sc.ura();
    let f = sc.band().frequency_hz(sc.band().subcarriers() - 1);
    let (h, ha) = (1e-7, 1e-8);
    let mut out = Vec::new();
    for (k, &u) in sc.users().iter().enumerate() {
        let g = PlanarGeometry::new(ura, u);
        let at = |p: Spherical| planar_steering(&PlanarGeometry::new(ura, p), f);
        let cd =
            |a: Col<c64>, b: Col<c64>, step: f64| (a - b) * faer::Scale(c64::new(1.0 / (2.0 * step), 0.0));
        let [_, sd, st, sp] = planar_steering_spherical_derivatives(&g, f);
        let (d, t, e) = (u.range_m, u.azimuth_rad, u.elevation_rad);
        let fd_d = cd(at(Spherical::new(d + h, t, e)), at(Spherical::new(d - h, t, e)), h);
        let fd_t = cd(at(Spherical::new(d, t + ha, e)), at(Spherical::new(d, t - ha, e)), ha);
        let fd_p = cd(at(Spherical::new(d, t, e + ha)), at(Spherical::new(d, t, e - ha)), ha);
        let name = |w: &str| format!("planar ds/d{w} user {k} (URA-C)");
        out.push(Check::new(&name("d"), rel_col(&fd_d, &sd), 1e-6, "central difference, h = 1e-7 m"));
        out.push(Check::new(&name("theta"), rel_col(&fd_t, &st), 1e-6, "central difference, h = 1e-8 rad"));
        out.push(Check::new(&name("phi"), rel_col(&fd_p, &sp), 1e-6, "central difference, h = 1e-8 rad"));
        let [_, sx, sy, sz] = planar_steering_cartesian_derivatives(&g, f);
        let c = u.to_cartesian();
        let atc = |p: Cartesian3| at(p.to_spherical());
        let (x, y, z) = (c.x_m, c.y_m, c.z_m);
        let fd_x = cd(atc(Cartesian3::new(x + h, y, z)), atc(Cartesian3::new(x - h, y, z)), h);
        let fd_y = cd(atc(Cartesian3::new(x, y + h, z)), atc(Cartesian3::new(x, y - h, z)), h);
        let fd_z = cd(atc(Cartesian3::new(x, y, z + h)), atc(Cartesian3::new(x, y, z - h)), h);
        out.push(Check::new(&name("x"), rel_col(&fd_x, &sx), 1e-6, "central difference"));
        out.push(Check::new(&name("y"), rel_col(&fd_y, &sy), 1e-6, "central difference"));
        out.push(Check::new(&name("z"), rel_col(&fd_z, &sz), 1e-6, "central difference"));
        // Element-distance derivatives (dimensionless / metres per radian): max abs error.
        let dist = |p: Spherical| PlanarGeometry::new(ura, p).dist_m().to_vec();
        let fd_dist = |a: Vec<f64>, b: Vec<f64>, s: f64, w: &[f64]| {
            nan_max(a.iter().zip(&b).zip(w).map(|((p, m), w)| ((p - m) / (2.0 * s) - w).abs()))
        };
        let e_dd = fd_dist(
            dist(Spherical::new(d + h, t, e)),
            dist(Spherical::new(d - h, t, e)),
            h,
            g.ddist_drange(),
        );
        let e_dt = fd_dist(
            dist(Spherical::new(d, t + ha, e)),
            dist(Spherical::new(d, t - ha, e)),
            ha,
            g.ddist_dazimuth_m(),
        );
        let e_dp = fd_dist(
            dist(Spherical::new(d, t, e + ha)),
            dist(Spherical::new(d, t, e - ha)),
            ha,
            g.ddist_delevation_m(),
        );
        out.push(Check::new(&format!("planar d d_n/dd user {k}"), e_dd, 1e-6, "max abs, dimensionless"));
        out.push(Check::new(&format!("planar d d_n/dtheta user {k}"), e_dt, 1e-7, "max abs, m/rad"));
        out.push(Check::new(&format!("planar d d_n/dphi user {k}"), e_dp, 1e-7, "max abs, m/rad"));
        // The 3-D curvature-only term against (d − u)/d_n − 1 in double-double.
        let (st, _) = sin_cos(Dd::from(t));
        let (spd, cpd) = sin_cos(Dd::from(e));
        let dd = Dd::from(d);
        let mut errs = Vec::new();
        let mut naive = Vec::new();
        for n in 0..ura.elements() {
            let (yn, zn) = ura.position_m(n);
            let (yd, zd) = (Dd::from(yn), Dd::from(zn));
            let un = yd * cpd * st + zd * spd;
            let dn = (dd.sqr() + yd.sqr() + zd.sqr() - Dd::from(2.0) * dd * un).sqrt();
            let want = (dd - un) / dn - Dd::ONE;
            let got = g.ddist_drange_curvature()[n];
            if want.hi() == 0.0 {
                errs.push(if got == 0.0 { 0.0 } else { f64::INFINITY });
                continue;
            }
            errs.push(((Dd::from(got) - want).abs() / want.abs()).to_f64());
            naive.push(((Dd::from(g.ddist_drange()[n] - 1.0) - want).abs() / want.abs()).to_f64());
        }
        out.push(Check::new(
            &format!("planar curvature term vs dd, user {k}"),
            nan_max(errs),
            1e-13,
            format!("max relative per element; naive dd_n/dd - 1 loses: {:.1e}", nan_max(naive)),
        ));
    }
    out
}

/// Tolerance of the planar double-double oracle: the brief's 1e-10 relative (docs/model.md §7
/// states 1e-9 for the linear case; the 8 × 4 case keeps more digits).
pub const PLANAR_ORACLE_TOLERANCE: f64 = 1e-10;

/// The analog settings of the 8 × 4 oracle: unit, random (phases and delays), ps-focus on
/// user 0, ttd-focus on user 1, and fully digital.
pub fn small_planar_settings(sc: &PlanarScenario, part: Partition) -> Vec<(&'static str, AnalogConfig)> {
    let u = sc.users();
    vec![
        ("unit", AnalogConfig::unit(part, 5e-9).unwrap()),
        ("random", AnalogConfig::random(part, 5e-11, &mut trial_rng(41, 0)).unwrap()),
        ("ps-focus user 0", planar::ps_focus_planar(sc.ura(), sc.band(), part, 5e-9, u[0]).unwrap()),
        ("ttd-focus user 1", planar::ttd_focus_planar(sc.ura(), sc.band(), part, 5e-11, u[1]).unwrap()),
        ("fully digital", AnalogConfig::fully_digital(32).unwrap()),
    ]
}

/// The production planar FIMs and PEBs (both bounds, expected pilots) on the 8 × 4 array against
/// the double-double dense oracle ([`dense_planar_fim_dd`]), for each of
/// [`small_planar_settings`]: FIM error `max |ΔF_ij|/sqrt(F_ii F_jj)`, PEB relative error (total
/// and per user).
pub fn planar_oracle_checks() -> Vec<Check> {
    let (sc, part) = small_planar_scenario();
    let mut out = Vec::new();
    for (name, a) in small_planar_settings(&sc, part) {
        let q = Combiner::new(&a, sc.band());
        for bound in [Bound::KnownPilot, Bound::Conditional] {
            let oracle = dense_planar_fim_dd(
                sc.ura(),
                sc.band(),
                sc.users(),
                sc.snapshots(),
                sc.snr().linear(),
                &a,
                bound,
            );
            let (fim_err, peb_err, peb_m) = match planar_expected_fim(&sc, &q, bound) {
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
                format!("planar dd oracle, 8x4, {name}: {} FIM", bound.name()),
                fim_err,
                PLANAR_ORACLE_TOLERANCE,
                "max |dF_ij|/sqrt(F_ii F_jj), 3K = 6 parameters".into(),
            ));
            out.push(check(
                format!("planar dd oracle, 8x4, {name}: {} PEB", bound.name()),
                peb_err,
                PLANAR_ORACLE_TOLERANCE,
                format!("total and per-user, relative; total {peb_m:.3e} m at 0 dB"),
            ));
        }
    }
    out
}

fn eig_extremes(a: &Mat<f64>) -> (f64, f64) {
    let e = a.self_adjoint_eigenvalues(Side::Lower).unwrap();
    (e[0], *e.last().unwrap())
}

/// Fully digital FIM ⪰ hybrid FIM at the same σ on URA-C (both bounds; unit, ps-focus, ttd-focus
/// and three random settings): `λ_min(F_dig − F_hyb) ≥ −1e-10 λ_max(F_dig)` after equilibrating
/// by the digital diagonal.
pub fn planar_digital_dominance_checks() -> Vec<Check> {
    let sc = PlanarScenario::ura_c();
    let part = reference_partition();
    let dig = Combiner::new(&AnalogConfig::fully_digital(1024).unwrap(), sc.band());
    let u = sc.users();
    let mut settings = vec![
        AnalogConfig::unit(part, 5e-9).unwrap(),
        planar::ps_focus_planar(sc.ura(), sc.band(), part, 5e-9, u[0]).unwrap(),
        planar::ttd_focus_planar(sc.ura(), sc.band(), part, 5e-9, u[1]).unwrap(),
    ];
    for s in 0..3 {
        settings.push(AnalogConfig::random(part, 5e-9, &mut trial_rng(200 + s, 0)).unwrap());
    }
    let mut out = Vec::new();
    for bound in [Bound::KnownPilot, Bound::Conditional] {
        let Fd = match planar_expected_fim(&sc, &dig, bound) {
            Ok(f) => f.polar().clone(),
            Err(_) => {
                return vec![Check::new("planar digital >= hybrid", f64::NAN, 1e-10, "digital FIM failed")];
            }
        };
        let p = Fd.nrows();
        let s: Vec<f64> = (0..p).map(|i| 1.0 / Fd[(i, i)].sqrt()).collect();
        let mut ratios = Vec::new();
        for a in &settings {
            let Ok(fh) = planar_expected_fim(&sc, &Combiner::new(a, sc.band()), bound) else {
                ratios.push(f64::NAN);
                continue;
            };
            let Fh = fh.polar();
            let D = Mat::from_fn(p, p, |i, j| (Fd[(i, j)] - Fh[(i, j)]) * s[i] * s[j]);
            let E = Mat::from_fn(p, p, |i, j| Fd[(i, j)] * s[i] * s[j]);
            ratios.push(eig_extremes(&D).0 / eig_extremes(&E).1);
        }
        out.push(Check::new(
            &format!("planar digital >= hybrid (URA-C, {})", bound.name()),
            -nan_min(ratios),
            1e-10,
            format!("-min eig(F_dig - F_hyb)/max eig(F_dig), {} settings, 6 x 6", settings.len()),
        ));
    }
    out
}

fn same_bits(a: &Mat<f64>, b: &Mat<f64>) -> bool {
    a.nrows() == b.nrows()
        && a.ncols() == b.ncols()
        && (0..a.nrows()).all(|i| (0..a.ncols()).all(|j| a[(i, j)].to_bits() == b[(i, j)].to_bits()))
}

fn same_bits_vec(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
}

/// `rows = 1` against the linear code at Table I (unit, ps-focus, ttd-focus, random; both
/// bounds): the planar API gives the linear FIM and PEB bit for bit (measured: the number of
/// settings × bounds whose bits differ, or whose planar preset differs from the linear one), and
/// the 3-D computation itself, run on the one-row array with the elevation dropped, agrees with
/// the linear FIM to `1e-13` of `sqrt(F_ii F_jj)` (measured value printed).
pub fn planar_rows_one_checks() -> Vec<Check> {
    let sc = Scenario::table_i();
    let ps = PlanarScenario::from_linear(&sc);
    let part = Partition::new(256, 8, 16).unwrap();
    let (ula, ura) = (sc.ula(), ps.ura());
    let u = sc.users();
    let settings = vec![
        AnalogConfig::unit(part, 5e-9).unwrap(),
        presets::ps_focus(ula, sc.band(), part, 5e-9, u[0]).unwrap(),
        presets::ttd_focus(ula, sc.band(), part, 5e-9, u[1]).unwrap(),
        AnalogConfig::random(part, 5e-9, &mut trial_rng(300, 0)).unwrap(),
    ];
    let mut differing = 0usize;
    let mut general_err: Vec<f64> = Vec::new();
    let planar_presets = [
        planar::ps_focus_planar(ura, ps.band(), part, 5e-9, ps.users()[0]).unwrap(),
        planar::ttd_focus_planar(ura, ps.band(), part, 5e-9, ps.users()[1]).unwrap(),
    ];
    for (p, l) in planar_presets.iter().zip(&settings[1..3]) {
        if !(same_bits_vec(p.phases_rad(), l.phases_rad()) && same_bits_vec(p.delays_s(), l.delays_s())) {
            differing += 1;
        }
    }
    let mut ws = PlanarFimWorkspace::new();
    for a in &settings {
        let q = Combiner::new(a, sc.band());
        for bound in [Bound::KnownPilot, Bound::Conditional] {
            let lin = expected_fim(&sc, &q, bound).unwrap();
            let pl = match planar_expected_fim(&ps, &q, bound) {
                Ok(f) => f,
                Err(_) => {
                    differing += 1;
                    continue;
                }
            };
            let (lp, pp) = (lin.peb().unwrap(), pl.peb().unwrap());
            let peb_same = same_bits_vec(&[lp.total_m, lp.user_mean_m], &[pp.total_m, pp.user_mean_m])
                && same_bits_vec(&lp.per_user_m, &pp.per_user_m)
                && same_bits_vec(&lp.std_range_m, &pp.std_range_m)
                && same_bits_vec(&lp.std_angle_rad, &pp.std_azimuth_rad);
            if !(same_bits(lin.polar(), pl.polar()) && peb_same) {
                differing += 1;
            }
            let general = ws.fim_general(
                ura,
                &q,
                ps.users(),
                &ps.noise_variances(),
                bound,
                fim_crb::PilotModel::Expected { snapshots: sc.snapshots() },
                2,
            );
            general_err.push(match general {
                Ok(g) => equilibrated_difference(g.polar(), lin.polar()),
                Err(_) => f64::INFINITY,
            });
        }
    }
    vec![
        Check::new(
            "planar rows = 1 == linear code, bits (FIM, PEB, presets)",
            differing as f64,
            0.0,
            format!("Table I, {} settings x 2 bounds + 2 presets; count of differing", settings.len()),
        ),
        Check::new(
            "planar 3-D path on rows = 1 vs linear FIM",
            nan_max(general_err),
            1e-13,
            "max |dF_ij|/sqrt(F_ii F_jj), elevation dropped",
        ),
    ]
}

fn equilibrated_difference(a: &Mat<f64>, b: &Mat<f64>) -> f64 {
    if a.nrows() != b.nrows() {
        return f64::INFINITY;
    }
    let n = a.nrows();
    nan_max((0..n * n).map(|ij| {
        let (i, j) = (ij / n, ij % n);
        (a[(i, j)] - b[(i, j)]).abs() / (b[(i, i)] * b[(j, j)]).sqrt()
    }))
}

/// The far-field, narrowband, fully digital, single-user azimuth and elevation bounds against the
/// textbook known-signal URA formulas (docs/textbook-angle-bound.md, planar section):
/// `CRB(φ) = 6 / (SNR L k² cos²φ Δ_z² N_y N_z (N_z² − 1))`,
/// `CRB(θ) = 6 (1 + tan²φ sin²θ Δ_y²(N_y² − 1)/(Δ_z²(N_z² − 1))) / (SNR L k² cos²φ cos²θ Δ_y² N_z N_y (N_y² − 1))`,
/// and against the exact far-field FIM (range kept, `k²/(k² + 1/d²)`), at `d = 2000 d_F`
/// (16 × 8 at 0.5 mm, `θ = 0.4`, `φ = 0.2`, `M = 1`, `L = 32`, 5 dB): near-field terms are of
/// order `D/d`, tolerance 1e-4.
pub fn planar_textbook_angle_checks() -> Vec<Check> {
    let (ny, nz, dy, dz) = (16usize, 8usize, 5e-4, 4e-4);
    let ura = Ura::new(ny, nz, dy, dz).unwrap();
    let band = Band::new(300e9, 1e3, 1).unwrap();
    let d = 2000.0 * ura.fraunhofer_distance_m(300e9);
    let (theta, phi) = (0.4f64, 0.2f64);
    let (l, snr_db) = (32usize, 5.0);
    let sc =
        PlanarScenario::new(ura, band, vec![Spherical::new(d, theta, phi)], l, Snr::from_db(snr_db).unwrap())
            .unwrap();
    let q = Combiner::new(&AnalogConfig::fully_digital(ny * nz).unwrap(), &band);
    let Ok(peb) = planar_expected_fim(&sc, &q, Bound::KnownPilot).and_then(|f| f.peb()) else {
        return vec![Check::new("planar angle CRB vs textbook", f64::NAN, 1e-4, "bound failed")];
    };
    let got_t = peb.std_azimuth_rad[0].powi(2);
    let got_p = peb.std_elevation_rad.as_ref().map(|v| v[0].powi(2)).unwrap_or(f64::NAN);
    let k = nf_channel::steering::wavenumber(300e9);
    let snr = 10f64.powf(snr_db / 10.0);
    let (ct, st, cp, sp) = (theta.cos(), theta.sin(), phi.cos(), phi.sin());
    let (nyf, nzf, lf) = (ny as f64, nz as f64, l as f64);
    let crb_p = 6.0 / (snr * lf * k * k * cp * cp * dz * dz * nyf * nzf * (nzf * nzf - 1.0));
    let coupling =
        1.0 + (sp / cp).powi(2) * st * st * dy * dy * (nyf * nyf - 1.0) / (dz * dz * (nzf * nzf - 1.0));
    let crb_t =
        6.0 * coupling / (snr * lf * k * k * cp * cp * ct * ct * dy * dy * nzf * nyf * (nyf * nyf - 1.0));
    // Exact far-field FIM with the range: gradients (−1/d − jk, j g_θ, j g_φ), g_θ = k y cφcθ,
    // g_φ = k (z cφ − y sφ sθ); F = 2 SNR L Re(conj(a_i) a_j) summed over elements.
    let mut F = Mat::<f64>::zeros(3, 3);
    for n in 0..ny * nz {
        let (y, z) = ura.position_m(n);
        let a = [
            c64::new(-1.0 / d, -k),
            c64::new(0.0, k * y * cp * ct),
            c64::new(0.0, k * (z * cp - y * sp * st)),
        ];
        for i in 0..3 {
            for j in 0..3 {
                F[(i, j)] += 2.0 * snr * lf * (a[i].conj() * a[j]).re;
            }
        }
    }
    let C = PlanarFisherInfo::from_polar(vec![Spherical::new(d, theta, phi)], 3, F).crb_polar();
    let (ff_t, ff_p) = C.map(|c| (c[(1, 1)], c[(2, 2)])).unwrap_or((f64::NAN, f64::NAN));
    vec![
        Check::new(
            "planar azimuth CRB vs far-field closed form",
            (got_t / ff_t - 1.0).abs(),
            1e-4,
            "d = 2000 d_F, 16x8, M = 1, FD",
        ),
        Check::new("planar elevation CRB vs far-field closed form", (got_p / ff_p - 1.0).abs(), 1e-4, ""),
        Check::new(
            "planar azimuth CRB vs textbook URA formula",
            (got_t / crb_t - 1.0).abs(),
            1e-4,
            format!("6(1 + tan^2 phi sin^2 theta ...)/(...); {crb_t:.3e} rad^2"),
        ),
        Check::new(
            "planar elevation CRB vs textbook URA formula",
            (got_p / crb_p - 1.0).abs(),
            1e-4,
            format!("6/(SNR L k^2 cos^2 phi dz^2 Ny Nz(Nz^2-1)); {crb_p:.3e} rad^2"),
        ),
    ]
}

/// `F_E = Jᵀ F J` against a FIM formed directly from central-difference Cartesian derivatives
/// (KnownPilot, 8 × 4, random analog, `h = 1e-7 m`), and `G C_η Gᵀ` against the inverse of
/// `F_E` (both relative in the Frobenius norm).
pub fn planar_cartesian_checks() -> Vec<Check> {
    let (sc, part) = small_planar_scenario();
    let a = AnalogConfig::random(part, 5e-11, &mut trial_rng(43, 0)).unwrap();
    let q = Combiner::new(&a, sc.band());
    let f = planar_expected_fim(&sc, &q, Bound::KnownPilot).unwrap();
    let fe = f.cartesian();
    let nv = sc.noise_variances();
    let k = sc.users().len();
    let h = 1e-7;
    let mut F = Mat::<f64>::zeros(3 * k, 3 * k);
    for (m, &fr) in q.frequencies_hz().iter().enumerate() {
        let at = |p: Cartesian3| {
            q.apply(m, planar_steering(&PlanarGeometry::new(sc.ura(), p.to_spherical()), fr).as_ref())
        };
        let mut cols = vec![Col::<c64>::zeros(part.rf_chains()); 3 * k];
        for (u, pu) in sc.users().iter().enumerate() {
            let c = pu.to_cartesian();
            let s = faer::Scale(c64::new(1.0 / (2.0 * h), 0.0));
            let (x, y, z) = (c.x_m, c.y_m, c.z_m);
            cols[u] = (at(Cartesian3::new(x + h, y, z)) - at(Cartesian3::new(x - h, y, z))) * s;
            cols[k + u] = (at(Cartesian3::new(x, y + h, z)) - at(Cartesian3::new(x, y - h, z))) * s;
            cols[2 * k + u] = (at(Cartesian3::new(x, y, z + h)) - at(Cartesian3::new(x, y, z - h))) * s;
        }
        let w = 2.0 * sc.snapshots() as f64 / (q.gain() * nv[m]);
        for i in 0..3 * k {
            for j in 0..3 * k {
                if i % k == j % k {
                    F[(i, j)] += w * (cols[i].adjoint() * &cols[j]).re;
                }
            }
        }
    }
    let fd_err = (&fe - &F).norm_l2() / F.norm_l2();
    let gcg = f.crb_cartesian().unwrap();
    let direct = fe.self_adjoint_eigen(Side::Lower).map(|e| {
        let (u, s) = (e.U(), e.S());
        Mat::from_fn(3 * k, 3 * k, |i, j| (0..3 * k).map(|r| u[(i, r)] * u[(j, r)] / s[r]).sum::<f64>())
    });
    let inv_err = direct.map(|d| (&gcg - &d).norm_l2() / gcg.norm_l2()).unwrap_or(f64::NAN);
    vec![
        Check::new(
            "planar Cartesian F_E = J^T F J vs finite differences",
            fd_err,
            1e-6,
            "x, y, z, h = 1e-7 m",
        ),
        Check::new(
            "planar G C G^T vs inverse of F_E",
            inv_err,
            1e-8,
            "KnownPilot 8x4; direct inversion loses digits",
        ),
    ]
}

/// docs/model.md §10 reference magnitudes (total PEB at −10 dB, KnownPilot / Conditional) of
/// URA-A and URA-C for unit, ps-focus on user 0 and fully digital, within ±10 % (they are given
/// to two significant digits by an independent implementation).
pub fn planar_reference_magnitude_checks() -> Vec<Check> {
    let cases = [
        ("URA-A", PlanarScenario::ura_a(), [(0.023, 18.0), (0.0053, 4.0), (2.9e-4, 0.054)]),
        ("URA-C", PlanarScenario::ura_c(), [(0.12, 7.3), (0.022, 0.84), (1.4e-3, 0.13)]),
    ];
    let part = reference_partition();
    let mut out = Vec::new();
    for (name, sc, refs) in cases {
        let settings = [
            ("unit", AnalogConfig::unit(part, 5e-9).unwrap()),
            ("ps-focus", planar::ps_focus_planar(sc.ura(), sc.band(), part, 5e-9, sc.users()[0]).unwrap()),
            ("fully digital", AnalogConfig::fully_digital(1024).unwrap()),
        ];
        for ((sname, a), (kp, cond)) in settings.iter().zip(refs) {
            let q = Combiner::new(a, sc.band());
            for (bound, want) in [(Bound::KnownPilot, kp), (Bound::Conditional, cond)] {
                let got = planar_expected_fim(&sc, &q, bound).and_then(|f| f.peb()).map(|p| p.total_m);
                let got = got.unwrap_or(f64::NAN);
                out.push(Check::new(
                    &format!("planar {name} {sname} {} PEB", bound.name()),
                    (got / want - 1.0).abs(),
                    0.10,
                    format!("{got:.3e} m vs {want:.2e} m, -10 dB, total"),
                ));
            }
        }
    }
    out
}

/// Every planar check of the table.
pub fn all_planar_checks() -> Vec<Check> {
    let mut v = planar_derivative_checks();
    v.extend(planar_oracle_checks());
    v.extend(planar_digital_dominance_checks());
    v.extend(planar_rows_one_checks());
    v.extend(planar_textbook_angle_checks());
    v.extend(planar_cartesian_checks());
    v.extend(planar_reference_magnitude_checks());
    v
}
