//! The pilot estimators (docs/model.md §11) against a direct evaluation of the
//! likelihood, central differences, the trial synthesis of Algorithm 1 and the truth.

#![allow(non_snake_case)]

use ap_mle::pilot::{PilotData, PilotLocalizer, PilotModel, PilotParams, PilotUser, synthesize_trial};
use ap_mle::{ApParams, Localizer, SearchRegion, synthesize};
use faer::{Mat, c64};
use hybrid_array::{AnalogConfig, Combiner, Partition};
use nf_channel::signal::element_snapshots;
use nf_channel::steering::steering;
use nf_channel::{
    Band, Pilots, Polar, SPEED_OF_LIGHT_M_PER_S as C, Scenario, Snr, Ula, UserGeometry, trial_rng,
};

fn small() -> (Scenario, Combiner) {
    let sc = Scenario::new(
        Ula::new(32, 5e-4).unwrap(),
        Band::new(300e9, 30e9, 4).unwrap(),
        vec![Polar::new(0.6, 0.3), Polar::new(0.9, -0.4)],
        8,
        Snr::from_db(10.0).unwrap(),
    )
    .unwrap();
    let a = AnalogConfig::random(Partition::new(32, 4, 4).unwrap(), 5e-9, &mut trial_rng(3, 0)).unwrap();
    let q = Combiner::new(&a, sc.band());
    (sc, q)
}

/// Element-domain snapshots combined by the dense `Q_m`, with the pilots and the data.
fn exact_trial(sc: &Scenario, q: &Combiner, seed: u64) -> (Vec<Mat<c64>>, Pilots, PilotData) {
    let mut rng = trial_rng(seed, 0);
    let pilots = Pilots::random(sc.users().len(), sc.snapshots(), &mut rng);
    let x = element_snapshots(
        sc.ula(),
        &sc.frequencies_hz(),
        sc.users(),
        &pilots,
        &sc.noise_variances(),
        &mut rng,
    );
    let y: Vec<Mat<c64>> = x.iter().enumerate().map(|(m, X)| q.to_dense(m) * X).collect();
    let nv: Vec<f64> = sc.noise_variances().iter().map(|v| v * q.gain()).collect();
    let data = PilotData::from_snapshots(&y, &pilots, &nv).unwrap();
    (y, pilots, data)
}

/// `max_g Σ_m w_m Σ_l (|y|² − |y − μ(g)|²)` by least squares on the columns stacked over
/// `(m, l, i)`, the model columns built from the element-domain steering vectors and the dense
/// `Q_m`: `h̃ = Q_m s · e^{+j2πf_m d/c} e^{−j2π(f_m − f_c)ε}`.
fn direct_likelihood(
    sc: &Scenario,
    q: &Combiner,
    y: &[Mat<c64>],
    pilots: &Pilots,
    users: &[PilotUser],
    tied: &[bool],
) -> f64 {
    let f = sc.frequencies_hz();
    let fc = 0.5 * (f[0] + f[f.len() - 1]);
    let nd = q.partition().rf_chains();
    let (k, l) = (users.len(), sc.snapshots());
    let rows = f.len() * l * nd;
    let mut G = Mat::<c64>::zeros(rows, k);
    let mut Y = Mat::<c64>::zeros(rows, 1);
    let nv = sc.noise_variances();
    for (m, &fm) in f.iter().enumerate() {
        let sw = (1.0 / (nv[m] * q.gain())).sqrt();
        let Q = q.to_dense(m);
        for (u, pu) in users.iter().enumerate() {
            let d = pu.position.range_m;
            let eps = if tied[u] { d / C } else { pu.delay_s };
            let s = steering(&UserGeometry::new(sc.ula(), pu.position), fm);
            let ph = c64::from_polar(1.0, std::f64::consts::TAU * (fm * d / C - (fm - fc) * eps));
            let h = &Q * &s;
            for li in 0..l {
                for i in 0..nd {
                    G[((m * l + li) * nd + i, u)] = sw * ph * h[i] * pilots.symbols()[(u, li)];
                }
            }
        }
        for li in 0..l {
            for i in 0..nd {
                Y[((m * l + li) * nd + i, 0)] = sw * y[m][(i, li)];
            }
        }
    }
    // The explained energy yᴴ G (GᴴG)⁻¹ Gᴴ y.
    use faer::linalg::solvers::Solve;
    let gy = G.adjoint() * &Y;
    let gg = G.adjoint() * &G;
    let g = gg.llt(faer::Side::Lower).unwrap().solve(&gy);
    (gy.adjoint() * g)[(0, 0)].re
}

fn probe_users(sc: &Scenario) -> Vec<PilotUser> {
    let u = sc.users();
    vec![
        PilotUser {
            position: Polar::new(u[0].range_m + 3e-3, u[0].angle_rad - 2e-3),
            delay_s: u[0].range_m / C + 4e-12,
        },
        PilotUser {
            position: Polar::new(u[1].range_m - 5e-3, u[1].angle_rad + 1e-3),
            delay_s: u[1].range_m / C - 7e-12,
        },
    ]
}

/// The concentrated likelihood `bᴴA⁻¹b` from the despread statistics equals the explained
/// energy of the direct weighted least-squares fit over every snapshot (relative 1e-10: both are
/// sums of a few thousand terms of one sign, so agreement to ~1e-13 is expected; the slack is for
/// the normal equations of the direct fit).
#[test]
fn likelihood_matches_direct_evaluation() {
    let (sc, q) = small();
    let (y, pilots, data) = exact_trial(&sc, &q, 5);
    let mut loc = PilotLocalizer::new(&q, PilotParams::default()).unwrap();
    for tied in [[false, false], [true, true], [true, false]] {
        for users in [
            probe_users(&sc),
            sc.users().iter().map(|&p| PilotUser { position: p, delay_s: p.range_m / C }).collect(),
        ] {
            let j = loc.log_likelihood(sc.ula(), &q, &data, &users, &tied);
            let direct = direct_likelihood(&sc, &q, &y, &pilots, &users, &tied);
            assert!(j.is_finite() && direct > 0.0, "{j} {direct}");
            assert!((j - direct).abs() <= 1e-10 * direct, "tied {tied:?}: {j} vs {direct}");
        }
    }
}

/// The analytic gradient (envelope theorem) against central differences of `J` in `(d, θ, ε)`.
/// Steps 1e-7 m, 1e-9 rad, 1e-16 s: `J` varies on scales of ~1 mm (group delay over 30 GHz is
/// 1 cm wide), ~1 mrad and ~3 ps here, so the truncation error is ~1e-8 relative; rounding of `J`
/// (~1e-13 of a few 1e3) over the steps is smaller. Tolerance 1e-5 of the largest component.
#[test]
fn gradient_matches_central_differences() {
    let (sc, q) = small();
    let (_, _, data) = exact_trial(&sc, &q, 6);
    let mut loc = PilotLocalizer::new(&q, PilotParams::default()).unwrap();
    for tied in [[false, false], [true, true]] {
        for k in 0..2 {
            let users = probe_users(&sc);
            let (_, g) = loc.log_likelihood_gradient(sc.ula(), &q, &data, &users, &tied, k).unwrap();
            let steps = [1e-7, 1e-9, 1e-16];
            let mut fd = [0.0; 3];
            for (i, h) in steps.iter().enumerate() {
                if i == 2 && tied[k] {
                    continue;
                }
                let shifted = |s: f64| {
                    let mut u = users.clone();
                    match i {
                        0 => u[k].position.range_m += s,
                        1 => u[k].position.angle_rad += s,
                        _ => u[k].delay_s += s,
                    }
                    u
                };
                let jp = loc.log_likelihood(sc.ula(), &q, &data, &shifted(*h), &tied);
                let jm = loc.log_likelihood(sc.ula(), &q, &data, &shifted(-*h), &tied);
                fd[i] = (jp - jm) / (2.0 * h);
            }
            for i in 0..3 {
                let scale = g[i].abs().max(fd[i].abs()).max(1e-300);
                assert!(
                    (g[i] - fd[i]).abs() <= 1e-5 * scale,
                    "tied {tied:?} user {k} param {i}: analytic {} vs fd {}",
                    g[i],
                    fd[i]
                );
                assert!(g[i].is_finite() && (tied[k] && i == 2 || g[i] != 0.0));
            }
        }
    }
}

/// `synthesize_trial` draws exactly what `synthesize` draws: the observation is bit for bit the
/// same, so Algorithm 1's estimates do not change.
#[test]
fn trial_synthesis_keeps_algorithm_1_bit_for_bit() {
    let (sc, q) = small();
    for t in 0..3 {
        let a = synthesize(&sc, &q, &mut trial_rng(11, t));
        let b = synthesize_trial(&sc, &q, &mut trial_rng(11, t)).unwrap();
        assert_eq!(a, b.observation);
        assert_eq!(b.data.users(), 2);
        let p = b.data.gram();
        assert_eq!(p[(0, 1)], p[(1, 0)].conj(), "exactly Hermitian Gram");
        assert_eq!(p[(0, 0)].im, 0.0);
    }
}

/// At Table I, fully digital, 20 dB: both estimators reach a likelihood at least that of the
/// truth (the ML property that the search must deliver), pilot-gain picks the right comb tooth,
/// and the estimates are labelled by pilot.
#[test]
fn table_i_trial_reaches_the_maximum() {
    let sc = Scenario::table_i().with_snr(Snr::from_db(20.0).unwrap());
    let q = Combiner::new(&AnalogConfig::fully_digital(256).unwrap(), sc.band());
    let region = SearchRegion::default_for(sc.ula(), sc.band());
    let mut ap = Localizer::new(sc.ula(), &q, ApParams::default()).unwrap();
    let mut loc = PilotLocalizer::new(&q, PilotParams::default()).unwrap();
    assert!((loc.comb_period_m() - C / 2.5e9).abs() < 1e-12);
    for t in 0..2 {
        let tr = synthesize_trial(&sc, &q, &mut trial_rng(1, t)).unwrap();
        let (start, _) = ap.localize(sc.ula(), &q, &tr.observation, 2, &region).unwrap();
        let mut clock = None;
        for model in [PilotModel::Clock, PilotModel::Gain] {
            let est = loc.localize(sc.ula(), &q, &tr.data, &start, &region, model).unwrap();
            match model {
                PilotModel::Clock => clock = Some(est.users.clone()),
                PilotModel::Gain => assert_eq!(est.clock_stage.as_ref().map(|c| &c.0), clock.as_ref()),
            }
            let tied = vec![model == PilotModel::Gain; 2];
            let truth: Vec<PilotUser> =
                sc.users().iter().map(|&p| PilotUser { position: p, delay_s: p.range_m / C }).collect();
            let jt = loc.log_likelihood(sc.ula(), &q, &tr.data, &truth, &tied);
            let je = loc.log_likelihood(sc.ula(), &q, &tr.data, &est.users, &tied);
            assert!((je - est.log_likelihood).abs() <= 1e-9 * je.abs());
            assert!(je >= jt - 1e-9 * jt.abs(), "{model:?} trial {t}: J(est) {je} < J(truth) {jt}");
            for (u, p) in est.users.iter().zip(sc.users()) {
                let err = u.position.to_cartesian().distance_m(p.to_cartesian());
                assert!(err < 0.06, "{model:?} trial {t}: error {err} m");
            }
            if model == PilotModel::Gain {
                assert!(est.teeth.iter().all(|&n| n >= 3), "{:?}", est.teeth);
            }
        }
    }
}

/// Bad input: a start list of the wrong length, data of another combiner, bad parameters.
#[test]
fn bad_input_is_a_typed_error() {
    let (sc, q) = small();
    let (_, _, data) = exact_trial(&sc, &q, 7);
    let region = SearchRegion::default_for(sc.ula(), sc.band());
    let mut loc = PilotLocalizer::new(&q, PilotParams::default()).unwrap();
    assert!(loc.localize(sc.ula(), &q, &data, &sc.users()[..1], &region, PilotModel::Clock).is_err());
    let other = Combiner::new(&AnalogConfig::fully_digital(32).unwrap(), sc.band());
    assert!(loc.localize(sc.ula(), &other, &data, sc.users(), &region, PilotModel::Gain).is_err());
    for p in [
        PilotParams { tol_m: f64::NAN, ..Default::default() },
        PilotParams { window_sigmas: 0.0, ..Default::default() },
        PilotParams { max_newton: 0, ..Default::default() },
    ] {
        assert!(PilotLocalizer::new(&q, p).is_err());
    }
    let pilots = Pilots::random(2, 8, &mut trial_rng(1, 1));
    let y = vec![Mat::<c64>::zeros(4, 8); 4];
    assert!(PilotData::from_snapshots(&y, &pilots, &[1.0, 1.0, f64::NAN, 1.0]).is_err());
    assert!(PilotData::from_snapshots(&y, &pilots, &[1.0; 3]).is_err());
    assert!(
        PilotData::from_snapshots(&y[..2], &Pilots::random(2, 7, &mut trial_rng(1, 2)), &[1.0; 2]).is_err()
    );
}
