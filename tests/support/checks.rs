//! The validation checks of `cargo xtask verify`, each a function returning a [`Check`]; the
//! integration tests assert the same functions, so the table and the test suite never drift.

#![allow(non_snake_case)]

use faer::{Mat, Side, c64};
use fim_crb::{Bound, FimWorkspace, PilotModel, expected_fim, fisher_information};
use hybrid_array::{AnalogConfig, Combiner, Partition, presets};
use nf_channel::steering::{steering, steering_cartesian_derivatives, steering_polar_derivatives};
use nf_channel::{Band, Cartesian, Pilots, Polar, Scenario, Snr, Ula, UserGeometry, trial_rng};

use crate::oracle;

/// One line of the verification table.
#[derive(Debug, Clone)]
pub struct Check {
    /// Short name.
    pub name: String,
    /// The measured figure (an error, a ratio, …).
    pub measured: f64,
    /// The bound it must satisfy (`measured <= tolerance`).
    pub tolerance: f64,
    /// Extra words.
    pub detail: String,
}

impl Check {
    pub(crate) fn new(name: &str, measured: f64, tolerance: f64, detail: impl Into<String>) -> Self {
        Self { name: name.into(), measured, tolerance, detail: detail.into() }
    }

    /// `measured ≤ tolerance` (NaN fails).
    pub fn pass(&self) -> bool {
        self.measured <= self.tolerance
    }
}

/// The largest of `values`, NaN-propagating: NaN if any value is NaN, and NaN if there is none
/// (a check that measured nothing must fail too). `f64::max(x, NaN)` returns `x`, so a plain
/// `fold(0.0, f64::max)` silently drops a NaN and a broken computation passes its check; every
/// fold of this module goes through here or [`nan_min`].
/// Tested in `tests/verify_checks.rs` (`folds_propagate_nan`).
pub fn nan_max(values: impl IntoIterator<Item = f64>) -> f64 {
    let mut it = values.into_iter();
    let Some(mut worst) = it.next() else { return f64::NAN };
    for v in it {
        if v.is_nan() || worst.is_nan() {
            return f64::NAN;
        }
        worst = worst.max(v);
    }
    worst
}

/// The smallest of `values`, NaN-propagating as [`nan_max`] (NaN if any value is NaN or there is
/// none).
pub fn nan_min(values: impl IntoIterator<Item = f64>) -> f64 {
    -nan_max(values.into_iter().map(|v| -v))
}

fn rel_col(a: &faer::Col<c64>, b: &faer::Col<c64>) -> f64 {
    (a - b).norm_l2() / b.norm_l2()
}

fn rel_mat(a: &Mat<f64>, b: &Mat<f64>) -> f64 {
    (a - b).norm_l2() / b.norm_l2()
}

/// A small strongly near-field scenario (N = 16, Δ = 5 mm, D = 7.5 cm, d_F ≈ 11 m) where naive
/// and brute-force oracles keep enough digits.
pub fn small_scenario() -> (Scenario, Partition) {
    let sc = Scenario::new(
        Ula::new(16, 5e-3).unwrap(),
        Band::new(300e9, 30e9, 3).unwrap(),
        vec![Polar::new(1.0, 0.3), Polar::new(1.5, -0.2)],
        4,
        Snr::from_db(0.0).unwrap(),
    )
    .unwrap();
    (sc, Partition::new(16, 4, 2).unwrap())
}

/// Central differences of the steering vector in d, θ, x, y against the analytic derivatives
/// (docs/model.md §3). Steps: `h_d = h_x = h_y = 1e-7 m`, `h_θ = 1e-8 rad`. At `k = 6.6e3 rad/m` the
/// truncation error is `(k h)²/6 ≈ 7e-8` relative and rounding is `ε·k d/(k h) ≈ 2e-8`, so
/// 1e-6 has margin while a wrong factor of 1 + 1e-5 (or a sign) fails.
pub fn derivative_checks() -> Vec<Check> {
    let sc = Scenario::table_i();
    let ula = sc.ula();
    let f = sc.band().frequency_hz(sc.band().subcarriers() - 1);
    let mut out = Vec::new();
    let (h, ht) = (1e-7, 1e-8);
    for (k, &u) in sc.users().iter().enumerate() {
        let g = UserGeometry::new(ula, u);
        let [_, sd, st] = steering_polar_derivatives(&g, f);
        let at = |p: Polar| steering(&UserGeometry::new(ula, p), f);
        let fd_d = (at(Polar::new(u.range_m + h, u.angle_rad)) - at(Polar::new(u.range_m - h, u.angle_rad)))
            * faer::Scale(c64::new(1.0 / (2.0 * h), 0.0));
        let fd_t = (at(Polar::new(u.range_m, u.angle_rad + ht))
            - at(Polar::new(u.range_m, u.angle_rad - ht)))
            * faer::Scale(c64::new(1.0 / (2.0 * ht), 0.0));
        out.push(Check::new(&format!("ds/dd user {k}"), rel_col(&fd_d, &sd), 1e-6, "central difference"));
        out.push(Check::new(&format!("ds/dtheta user {k}"), rel_col(&fd_t, &st), 1e-6, "central difference"));
        let [_, sx, sy] = steering_cartesian_derivatives(&g, f);
        let c = u.to_cartesian();
        let atc = |p: Cartesian| steering(&UserGeometry::new(ula, p.to_polar()), f);
        let fd_x = (atc(Cartesian::new(c.x_m + h, c.y_m)) - atc(Cartesian::new(c.x_m - h, c.y_m)))
            * faer::Scale(c64::new(1.0 / (2.0 * h), 0.0));
        let fd_y = (atc(Cartesian::new(c.x_m, c.y_m + h)) - atc(Cartesian::new(c.x_m, c.y_m - h)))
            * faer::Scale(c64::new(1.0 / (2.0 * h), 0.0));
        out.push(Check::new(&format!("ds/dx user {k}"), rel_col(&fd_x, &sx), 1e-6, "central difference"));
        out.push(Check::new(&format!("ds/dy user {k}"), rel_col(&fd_y, &sy), 1e-6, "central difference"));
        // Element-distance derivatives and the curvature identity.
        let gp = UserGeometry::new(ula, Polar::new(u.range_m + h, u.angle_rad));
        let gm = UserGeometry::new(ula, Polar::new(u.range_m - h, u.angle_rad));
        let err_dd = (0..ula.elements())
            .map(|n| ((gp.dist_m[n] - gm.dist_m[n]) / (2.0 * h) - g.ddist_drange[n]).abs());
        let err_dd = nan_max(err_dd);
        out.push(Check::new(&format!("d d_n/dd user {k}"), err_dd, 1e-6, "max abs, dimensionless"));
        let err_curv = nan_max(
            (0..ula.elements()).map(|n| (g.ddist_drange_curvature[n] - (g.ddist_drange[n] - 1.0)).abs()),
        );
        out.push(Check::new(&format!("curvature = d d_n/dd - 1, user {k}"), err_curv, 1e-14, "max abs"));
    }
    out
}

/// `Q_m Q_mᴴ = N_t N_s I`, structured apply = dense, adjoint = dense adjoint, on random
/// configurations of several partitions (max abs error relative to `N_t N_s`).
pub fn combiner_checks() -> Vec<Check> {
    let band = Band::new(300e9, 30e9, 12).unwrap();
    let mut err_qqh = Vec::new();
    let mut err_apply = Vec::new();
    for (seed, (n, nd, nt)) in
        [(256, 8, 16), (64, 4, 4), (48, 3, 2), (16, 16, 1), (32, 1, 32)].into_iter().enumerate()
    {
        let p = Partition::new(n, nd, nt).unwrap();
        let mut rng = trial_rng(seed as u64, 0);
        let a = AnalogConfig::random(p, 5e-9, &mut rng).unwrap();
        let q = Combiner::new(&a, &band);
        for m in [0, 5, 11] {
            let Q = q.to_dense(m);
            let qqh = &Q * Q.adjoint();
            let g = p.elements_per_chain() as f64;
            for i in 0..nd {
                for j in 0..nd {
                    let want = if i == j { g } else { 0.0 };
                    err_qqh.push((qqh[(i, j)] - c64::new(want, 0.0)).norm() / g);
                }
            }
            let x = faer::Col::<c64>::from_fn(n, |i| c64::new((i as f64).sin(), (1.3 * i as f64).cos()));
            let y = faer::Col::<c64>::from_fn(nd, |i| c64::new((0.7 * i as f64).cos(), 0.2 * i as f64));
            err_apply.push(rel_col(&q.apply(m, x.as_ref()), &(&Q * &x)));
            err_apply.push(rel_col(&q.apply_adjoint(m, y.as_ref()), &(Q.adjoint() * &y)));
        }
    }
    vec![
        Check::new("Q Q^H = NtNs I (random configs)", nan_max(err_qqh), 1e-13, "max abs / NtNs"),
        Check::new("structured Q x, Q^H y = dense", nan_max(err_apply), 1e-13, "relative"),
    ]
}

fn smallest_eig(a: &Mat<f64>) -> f64 {
    a.self_adjoint_eigenvalues(Side::Lower).unwrap()[0]
}

fn largest_eig(a: &Mat<f64>) -> f64 {
    *a.self_adjoint_eigenvalues(Side::Lower).unwrap().last().unwrap()
}

/// Fully digital FIM ⪰ hybrid FIM at the same σ (all four bounds, several analog settings):
/// `λ_min(F_dig − F_hyb) ≥ −1e-10 λ_max(F_dig)`.
pub fn digital_dominance_checks() -> Vec<Check> {
    let sc = Scenario::table_i();
    let part = Partition::new(256, 8, 16).unwrap();
    let dig = Combiner::new(&AnalogConfig::fully_digital(256).unwrap(), sc.band());
    let mut settings = vec![
        ("unit", AnalogConfig::unit(part, 5e-9).unwrap()),
        ("ps-focus", presets::ps_focus(sc.ula(), sc.band(), part, 5e-9, sc.users()[0]).unwrap()),
        ("ttd-focus", presets::ttd_focus(sc.ula(), sc.band(), part, 5e-9, sc.users()[1]).unwrap()),
    ];
    for s in 0..3 {
        settings.push(("random", AnalogConfig::random(part, 5e-9, &mut trial_rng(100 + s, 0)).unwrap()));
    }
    let mut out = Vec::new();
    for bound in Bound::ALL {
        let Fd = expected_fim(&sc, &dig, bound).unwrap().polar().clone();
        // Equilibrate by the digital diagonal so that range and angle rows weigh alike.
        let s: Vec<f64> = (0..4).map(|i| 1.0 / Fd[(i, i)].sqrt()).collect();
        let mut ratios = Vec::new();
        for (_, a) in &settings {
            let Fh = expected_fim(&sc, &Combiner::new(a, sc.band()), bound).unwrap().polar().clone();
            let D = Mat::from_fn(4, 4, |i, j| (Fd[(i, j)] - Fh[(i, j)]) * s[i] * s[j]);
            let E = Mat::from_fn(4, 4, |i, j| Fd[(i, j)] * s[i] * s[j]);
            ratios.push(smallest_eig(&D) / largest_eig(&E));
        }
        let worst = nan_min(ratios);
        out.push(Check::new(
            &format!("digital >= hybrid ({})", bound.name()),
            -worst,
            1e-10,
            format!("-min eig(F_dig - F_hyb)/max eig(F_dig), {} settings", settings.len()),
        ));
    }
    out
}

/// PEB ∝ 1/sqrt(SNR) and ∝ 1/sqrt(L) (all four bounds of docs/model.md §7 and §11, ps-focus at
/// Table I), relative deviation of the scaled ratio. Every expected FIM is exactly proportional
/// to `SNR_lin` and to `L`, so only rounding separates the ratios from `10^{17/20}` and 2: 1e-10.
pub fn scaling_checks() -> Vec<Check> {
    let sc = Scenario::table_i();
    let part = Partition::new(256, 8, 16).unwrap();
    let a = presets::ps_focus(sc.ula(), sc.band(), part, 5e-9, sc.users()[0]).unwrap();
    let q = Combiner::new(&a, sc.band());
    let mut out = Vec::new();
    for bound in Bound::ALL {
        let p = |s: &Scenario| expected_fim(s, &q, bound).unwrap().peb().unwrap().total_m;
        let base = p(&sc);
        let snr = p(&sc.with_snr(Snr::from_db(7.0).unwrap()));
        let l = p(&sc.with_snapshots(64).unwrap());
        let e_snr = (snr / base * 10f64.powf(17.0 / 20.0) - 1.0).abs();
        let e_l = (l / base * (64.0f64 / 256.0).sqrt() - 1.0).abs();
        out.push(Check::new(
            &format!("PEB ~ 1/sqrt(SNR) ({})", bound.name()),
            e_snr,
            1e-10,
            "-10 dB vs +7 dB",
        ));
        out.push(Check::new(&format!("PEB ~ 1/sqrt(L) ({})", bound.name()), e_l, 1e-10, "L = 256 vs 64"));
    }
    out
}

/// The far-field, narrowband, fully digital, single-user angle bound against the textbook
/// known-signal ULA formula (docs/textbook-angle-bound.md):
/// `CRB(θ) = 6 / (SNR · L · k² cos²θ · Δ² · N (N² − 1))` with the exact correction
/// `k²/(k² + 1/d²)` for the unknown range, at `d = 2000 d_F` where near-field terms are
/// ~`D/d` ≈ 2e-6.
pub fn textbook_angle_check() -> Vec<Check> {
    let ula = Ula::new(64, 5e-4).unwrap();
    let band = Band::new(300e9, 1e3, 1).unwrap();
    let d = 2000.0 * ula.fraunhofer_distance_m(300e9);
    let theta = 0.4;
    let (l, snr_db) = (32usize, 5.0);
    let sc = Scenario::new(ula, band, vec![Polar::new(d, theta)], l, Snr::from_db(snr_db).unwrap()).unwrap();
    let q = Combiner::new(&AnalogConfig::fully_digital(64).unwrap(), &band);
    let peb = expected_fim(&sc, &q, Bound::KnownPilot).unwrap().peb().unwrap();
    let k = nf_channel::steering::wavenumber(300e9);
    let n = 64.0;
    let snr = 10f64.powf(snr_db / 10.0);
    let delta = 5e-4;
    // Schur complement of the range: Σ r² − (Σ r)² k²/(N(k² + 1/d²)).
    let rs: Vec<f64> = (0..64).map(|i| i as f64 * delta).collect();
    let s1: f64 = rs.iter().sum();
    let s2: f64 = rs.iter().map(|r| r * r).sum();
    let exact_ff = 1.0
        / (2.0
            * snr
            * l as f64
            * k
            * k
            * theta.cos().powi(2)
            * (s2 - s1 * s1 / n * k * k / (k * k + 1.0 / (d * d))));
    let textbook = 6.0 / (snr * l as f64 * k * k * theta.cos().powi(2) * delta * delta * n * (n * n - 1.0));
    let got = peb.std_angle_rad[0].powi(2);
    vec![
        Check::new(
            "angle CRB vs far-field closed form",
            (got / exact_ff - 1.0).abs(),
            1e-4,
            "d = 2000 d_F, M = 1, FD",
        ),
        Check::new(
            "angle CRB vs textbook 6/(SNR L k^2 cos^2 D^2 N(N^2-1))",
            (got / textbook - 1.0).abs(),
            1e-4,
            "",
        ),
    ]
}

/// Fast FIMs against the dense oracles (small case and Table I), KnownPilot and Conditional,
/// expected and realized pilots, and the conditional FIM against the brute-force nuisance FIM.
pub fn oracle_checks() -> Vec<Check> {
    let mut out = Vec::new();
    let (sc, part) = small_scenario();
    let a = AnalogConfig::random(part, 5e-9, &mut trial_rng(7, 0)).unwrap();
    let q = Combiner::new(&a, sc.band());
    let nv = sc.noise_variances();
    let pilots = Pilots::random(2, sc.snapshots(), &mut trial_rng(8, 0));
    let mut ws = FimWorkspace::new();
    for (name, pm, pil) in [
        ("expected", PilotModel::Expected { snapshots: 4 }, None),
        ("realized", PilotModel::Realized(&pilots), Some(&pilots)),
    ] {
        let fast = ws.fim(sc.ula(), &q, sc.users(), &nv, Bound::KnownPilot, pm).unwrap();
        let slow = oracle::dense_known_pilot_fim(sc.ula(), &q, sc.users(), &nv, 4, pil);
        out.push(Check::new(
            &format!("KnownPilot fast = dense ({name})"),
            rel_mat(fast.polar(), slow.polar()),
            1e-12,
            "small case",
        ));
        let fast = ws.fim(sc.ula(), &q, sc.users(), &nv, Bound::Conditional, pm).unwrap();
        let slow = oracle::dense_conditional_fim(sc.ula(), &q, sc.users(), &nv, 4, pil);
        out.push(Check::new(
            &format!("Conditional fast = dense naive ({name})"),
            rel_mat(fast.polar(), slow.polar()),
            1e-9,
            "small case",
        ));
    }
    let fast =
        ws.fim(sc.ula(), &q, sc.users(), &nv, Bound::Conditional, PilotModel::Realized(&pilots)).unwrap();
    let brute = oracle::brute_force_conditional_fim(sc.ula(), &q, sc.users(), &nv, &pilots, 1e-7, 1e-7);
    out.push(Check::new(
        "Conditional = brute-force nuisance FIM (Schur)",
        rel_mat(fast.polar(), brute.polar()),
        1e-6,
        "central differences, explicit amplitudes",
    ));
    // Table I, KnownPilot (no cancellation there): fast = dense.
    let t = Scenario::table_i();
    let p = Partition::new(256, 8, 16).unwrap();
    let qa = Combiner::new(&AnalogConfig::random(p, 5e-9, &mut trial_rng(9, 0)).unwrap(), t.band());
    let fast = expected_fim(&t, &qa, Bound::KnownPilot).unwrap();
    let slow = oracle::dense_known_pilot_fim(t.ula(), &qa, t.users(), &t.noise_variances(), 256, None);
    out.push(Check::new("KnownPilot fast = dense (Table I)", rel_mat(fast.polar(), slow.polar()), 1e-12, ""));
    out
}

/// `F_E = Jᵀ F J` against a FIM formed directly from central-difference Cartesian derivatives.
pub fn cartesian_check() -> Vec<Check> {
    let (sc, part) = small_scenario();
    let a = AnalogConfig::random(part, 5e-9, &mut trial_rng(11, 0)).unwrap();
    let q = Combiner::new(&a, sc.band());
    let fe = expected_fim(&sc, &q, Bound::KnownPilot).unwrap().cartesian();
    let nv = sc.noise_variances();
    let k = sc.users().len();
    let h = 1e-7;
    let mut F = Mat::<f64>::zeros(2 * k, 2 * k);
    for (m, &f) in q.frequencies_hz().iter().enumerate() {
        let at = |p: Cartesian| q.apply(m, steering(&UserGeometry::new(sc.ula(), p.to_polar()), f).as_ref());
        let mut cols = vec![faer::Col::<c64>::zeros(part.rf_chains()); 2 * k];
        for (u, pu) in sc.users().iter().enumerate() {
            let c = pu.to_cartesian();
            let sc_ = faer::Scale(c64::new(1.0 / (2.0 * h), 0.0));
            cols[u] = (at(Cartesian::new(c.x_m + h, c.y_m)) - at(Cartesian::new(c.x_m - h, c.y_m))) * sc_;
            cols[k + u] = (at(Cartesian::new(c.x_m, c.y_m + h)) - at(Cartesian::new(c.x_m, c.y_m - h))) * sc_;
        }
        let w = 2.0 * sc.snapshots() as f64 / (q.gain() * nv[m]);
        for i in 0..2 * k {
            for j in 0..2 * k {
                if i % k == j % k {
                    F[(i, j)] += w * (cols[i].adjoint() * &cols[j]).re;
                }
            }
        }
    }
    vec![Check::new(
        "Cartesian F_E = J^T F J vs finite differences in x, y",
        rel_mat(&fe, &F),
        1e-6,
        "h = 1e-7 m",
    )]
}

/// docs/model.md §7 reference magnitudes (total PEB, Table I, K = 2) within ±10 %, and the paper-style
/// reading of the paper's remarks (random analog, −20 dB: ≈ 0.06 m with M = 12, ≈ 0.25 m with
/// M = 1, user-averaged, L = 1) within ±30 % (they are read off a figure).
pub fn reference_magnitude_checks() -> Vec<Check> {
    let base = Scenario::table_i();
    let part = Partition::new(256, 8, 16).unwrap();
    let unit = AnalogConfig::unit(part, 5e-9).unwrap();
    let focus = presets::ps_focus(base.ula(), base.band(), part, 5e-9, base.users()[0]).unwrap();
    let m20 = base.with_snr(Snr::from_db(-20.0).unwrap());
    let p10 = base.with_snr(Snr::from_db(10.0).unwrap());
    let total = |sc: &Scenario, a: &AnalogConfig, b: Bound| {
        expected_fim(sc, &Combiner::new(a, sc.band()), b).unwrap().peb().unwrap().total_m
    };
    let mut out: Vec<Check> = [
        ("unit, KnownPilot, -20 dB", total(&m20, &unit, Bound::KnownPilot), 0.038),
        ("unit, Conditional, -20 dB", total(&m20, &unit, Bound::Conditional), 34.0),
        ("ps-focus, KnownPilot, -20 dB", total(&m20, &focus, Bound::KnownPilot), 0.0062),
        ("ps-focus, Conditional, -20 dB", total(&m20, &focus, Bound::Conditional), 4.1),
        ("ps-focus, Conditional, +10 dB", total(&p10, &focus, Bound::Conditional), 0.13),
    ]
    .into_iter()
    .map(|(n, got, want)| {
        Check::new(
            &format!("docs/model.md ref: {n}"),
            (got / want - 1.0).abs(),
            0.10,
            format!("{got:.4} m vs {want} m"),
        )
    })
    .collect();
    // Paper-style: average over 20 random analog draws.
    for (m, want) in [(12usize, 0.06), (1, 0.25)] {
        let sc = m20.with_band(Band::new(300e9, if m == 1 { 0.0 } else { 30e9 }, m).unwrap());
        let mean = (0..20)
            .map(|s| {
                let a = AnalogConfig::random(part, 5e-9, &mut trial_rng(500 + s, 0)).unwrap();
                fisher_information(
                    &sc,
                    &Combiner::new(&a, sc.band()),
                    Bound::KnownPilot,
                    PilotModel::Expected { snapshots: 1 },
                )
                .unwrap()
                .peb()
                .unwrap()
                .user_mean_m
            })
            .sum::<f64>()
            / 20.0;
        out.push(Check::new(
            &format!("paper-style CRB, random, -20 dB, M = {m}"),
            (mean / want - 1.0).abs(),
            0.30,
            format!("{mean:.4} m vs paper's ≈ {want} m"),
        ));
    }
    out
}

/// The ordering of docs/model.md §11 at Table I, −10 dB: PEB(known-pilot) ≤ PEB(pilot-gain) ≤
/// PEB(pilot-clock) ≤ PEB(conditional), total and per user, over 16 analog settings (unit,
/// ps-focus on each user, ttd-focus on user 1, fully digital, 11 random draws), each with
/// expected pilots and with one realised draw of `L = 256` random pilots (the same for all four
/// bounds). Measured: the largest `PEB_tighter / PEB_looser − 1` over every pair, setting and
/// entry; it must be ≤ 1e-10 (ties are exact up to rounding, docs/model.md §11). Also returned:
/// the smallest gap pilot-clock / pilot-gain (≫ 1 at `M = 12`: the check is not met by equality).
pub fn ordering_checks() -> Vec<Check> {
    let sc = Scenario::table_i();
    let part = Partition::new(256, 8, 16).unwrap();
    let mut settings = vec![
        AnalogConfig::unit(part, 5e-9).unwrap(),
        presets::ps_focus(sc.ula(), sc.band(), part, 5e-9, sc.users()[0]).unwrap(),
        presets::ps_focus(sc.ula(), sc.band(), part, 5e-9, sc.users()[1]).unwrap(),
        presets::ttd_focus(sc.ula(), sc.band(), part, 5e-9, sc.users()[1]).unwrap(),
        AnalogConfig::fully_digital(256).unwrap(),
    ];
    for s in 0..11 {
        settings.push(AnalogConfig::random(part, 5e-9, &mut trial_rng(700 + s, 0)).unwrap());
    }
    let pilots = Pilots::random(2, 256, &mut trial_rng(701, 1));
    let mut excess = Vec::new();
    let mut gap = Vec::new();
    let mut cases = 0usize;
    let mut ws = FimWorkspace::new();
    let nv = sc.noise_variances();
    for a in &settings {
        let q = Combiner::new(a, sc.band());
        for pm in [PilotModel::Expected { snapshots: 256 }, PilotModel::Realized(&pilots)] {
            let pebs: Vec<Vec<f64>> = Bound::ALL
                .iter()
                .map(|&b| match ws.fim(sc.ula(), &q, sc.users(), &nv, b, pm).and_then(|f| f.peb()) {
                    Ok(p) => std::iter::once(p.total_m).chain(p.per_user_m).collect(),
                    Err(_) => vec![f64::NAN; 3],
                })
                .collect();
            cases += 1;
            for w in 0..3 {
                excess.extend(pebs[w].iter().zip(&pebs[w + 1]).map(|(lo, hi)| lo / hi - 1.0));
            }
            gap.push(pebs[2][0] / pebs[1][0]);
        }
    }
    vec![
        Check::new(
            "order known <= pilot-gain <= pilot-clock <= conditional",
            nan_max(excess),
            1e-10,
            format!(
                "max PEB_tighter/PEB_looser - 1, {cases} cases (16 settings x expected/realised), total and per user"
            ),
        ),
        Check::new(
            "pilot-clock / pilot-gain > 10 at M = 12 (not a tie)",
            -nan_min(gap),
            -10.0,
            "minus the smallest ratio of total PEBs over the same cases",
        ),
    ]
}

/// The magnitudes of docs/model.md §11 (Table I, −10 dB, total PEB, expected pilots) from an
/// independent implementation, given to 3 significant digits: ±1 % (half a unit of the third
/// digit is ≤ 0.26 %; pilot-gain and known-pilot differ by 2 %, so ±10 % would not tell them apart).
pub fn pilot_magnitude_checks() -> Vec<Check> {
    let sc = Scenario::table_i();
    let part = Partition::new(256, 8, 16).unwrap();
    let focus = presets::ps_focus(sc.ula(), sc.band(), part, 5e-9, sc.users()[0]).unwrap();
    let digital = AnalogConfig::fully_digital(256).unwrap();
    let refs = [
        ("ps-focus", &focus, [1.95e-3, 1.99e-3, 1.26, 1.30]),
        ("fully digital", &digital, [2.97e-4, 2.98e-4, 0.259, 0.259]),
    ];
    let mut out = Vec::new();
    for (name, a, want) in refs {
        let q = Combiner::new(a, sc.band());
        for (b, w) in Bound::ALL.into_iter().zip(want) {
            let got = expected_fim(&sc, &q, b).and_then(|f| f.peb()).map_or(f64::NAN, |p| p.total_m);
            out.push(Check::new(
                &format!("docs/model.md §11 ref: {name}, {}, -10 dB", b.name()),
                (got / w - 1.0).abs(),
                0.01,
                format!("{got:.4e} m vs {w:e} m"),
            ));
        }
    }
    out
}

/// The cross-user blocks of the KnownPilot FIM with a realized pilot sequence (Table I) against
/// the dense oracle; with the expected pilot Gram `L·I` each user's bound equals its single-user
/// bound at the same σ² (docs/model.md §7); the K = 1 fast path equals the general path.
///
/// The cross-user block with *expected* pilots is zero by construction (its pilot weight is
/// exactly 0), so measuring it would test nothing; with realized pilots it is not zero (the
/// detail prints its size), and both the fast FIM and the dense oracle compute it, each from its
/// own formula. Error per entry is normalised by `sqrt(F_ii F_jj)`; 1e-12 as for the other
/// KnownPilot fast = dense checks (no cancellation in this bound).
pub fn structure_checks() -> Vec<Check> {
    let sc = Scenario::table_i();
    let part = Partition::new(256, 8, 16).unwrap();
    let a = presets::ps_focus(sc.ula(), sc.band(), part, 5e-9, sc.users()[1]).unwrap();
    let q = Combiner::new(&a, sc.band());
    let nv = sc.noise_variances();
    let mut ws = FimWorkspace::new();
    let f = ws
        .fim(sc.ula(), &q, sc.users(), &nv, Bound::KnownPilot, PilotModel::Expected { snapshots: 256 })
        .unwrap();
    let pilots = Pilots::random(2, 256, &mut trial_rng(12, 0));
    let fr = ws.fim(sc.ula(), &q, sc.users(), &nv, Bound::KnownPilot, PilotModel::Realized(&pilots)).unwrap();
    let dense = oracle::dense_known_pilot_fim(sc.ula(), &q, sc.users(), &nv, 256, Some(&pilots));
    let (Ff, Fd) = (fr.polar(), dense.polar());
    // Cross-user entries of η = [d_0, d_1, θ_0, θ_1]: both (i, j) and (j, i).
    let cross = [(0, 1), (0, 3), (2, 1), (2, 3), (1, 0), (3, 0), (1, 2), (3, 2)];
    let norm = |i: usize, j: usize| (Fd[(i, i)] * Fd[(j, j)]).sqrt();
    let off_err = nan_max(cross.iter().map(|&(i, j)| (Ff[(i, j)] - Fd[(i, j)]).abs() / norm(i, j)));
    let off_size = nan_max(cross.iter().map(|&(i, j)| Fd[(i, j)].abs() / norm(i, j)));
    let p2 = f.peb().unwrap();
    let mut err_single = Vec::new();
    for k in 0..2 {
        let fk = ws
            .fim(
                sc.ula(),
                &q,
                &sc.users()[k..=k],
                &nv,
                Bound::KnownPilot,
                PilotModel::Expected { snapshots: 256 },
            )
            .unwrap();
        err_single.push((fk.peb().unwrap().total_m / p2.per_user_m[k] - 1.0).abs());
    }
    let mut err_fast = Vec::new();
    let mut ev = fim_crb::SingleUserPeb::new();
    for bound in [Bound::KnownPilot, Bound::Conditional] {
        for &u in sc.users() {
            let one = sc.with_users(vec![u]).unwrap();
            let general = expected_fim(&one, &q, bound).unwrap().peb().unwrap().total_m;
            let quick =
                ev.peb(sc.ula(), &q, u, bound, 256, &fim_crb::NoiseReference::PerPoint(sc.snr())).unwrap();
            err_fast.push((quick / general - 1.0).abs());
        }
    }
    vec![
        Check::new(
            "KnownPilot cross-user block, realized pilots = dense",
            off_err,
            1e-12,
            format!("Table I, L = 256; cross entries up to {off_size:.3e} of sqrt(F_ii F_jj)"),
        ),
        Check::new("per-user PEB = single-user PEB (same sigma)", nan_max(err_single), 1e-10, ""),
        Check::new("K = 1 fast path = general path", nan_max(err_fast), 1e-10, "both bounds, per-point SNR"),
    ]
}

/// `ttd-focus` beats `ps-focus` in coherent array gain at both band edges (Table I), and its
/// gain is ≥ 0.99 of the ideal at every subcarrier.
pub fn ttd_focus_checks() -> Vec<Check> {
    let sc = Scenario::table_i();
    let part = Partition::new(256, 8, 16).unwrap();
    let u = sc.users()[0];
    let gain = |a: &AnalogConfig, m: usize| {
        let q = Combiner::new(a, sc.band());
        let g = UserGeometry::new(sc.ula(), u);
        let s = steering(&g, q.frequencies_hz()[m]);
        let s = &s * faer::Scale(c64::new(1.0 / s[0].norm(), 0.0));
        let y = q.apply(m, s.as_ref());
        // Normalised coherent gain: Σ_i |y_i| / N (1 when every element adds in phase).
        y.iter().map(|z| z.norm()).sum::<f64>() / 256.0
    };
    let ps = presets::ps_focus(sc.ula(), sc.band(), part, 5e-9, u).unwrap();
    let ttd = presets::ttd_focus(sc.ula(), sc.band(), part, 5e-9, u).unwrap();
    let edges = [0, 11];
    let margin = nan_max(edges.iter().map(|&m| gain(&ps, m) - gain(&ttd, m)));
    let worst_ttd = nan_min((0..12).map(|m| gain(&ttd, m)));
    vec![
        Check::new(
            "ttd-focus gain > ps-focus gain at band edges",
            margin,
            -0.05,
            format!(
                "ps {:.3}/{:.3}, ttd {:.4}/{:.4}",
                gain(&ps, 0),
                gain(&ps, 11),
                gain(&ttd, 0),
                gain(&ttd, 11)
            ),
        ),
        Check::new(
            "ttd-focus coherent gain >= 0.99 at every subcarrier",
            1.0 - worst_ttd,
            0.01,
            format!("min {worst_ttd:.5}"),
        ),
    ]
}

/// Every check of the table except the architecture one (which needs cargo).
pub fn all_numeric_checks() -> Vec<Check> {
    let mut v = derivative_checks();
    v.extend(combiner_checks());
    v.extend(digital_dominance_checks());
    v.extend(scaling_checks());
    v.extend(ordering_checks());
    v.extend(pilot_magnitude_checks());
    v.extend(textbook_angle_check());
    v.extend(oracle_checks());
    v.extend(cartesian_check());
    v.extend(reference_magnitude_checks());
    v.extend(structure_checks());
    v.extend(ttd_focus_checks());
    v
}
