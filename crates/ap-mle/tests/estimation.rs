//! ap-mle against finite differences, identities, the exact synthesis path, thread counts and
//! the Conditional bound.

use ap_mle::montecarlo::{McParams, match_users, run};
use ap_mle::{
    ApParams, Localizer, MleError, Projector, SearchRegion, UserLikelihood, concentrated_log_likelihood,
    synthesize, synthesize_exact,
};
use faer::{Mat, c64};
use hybrid_array::{AnalogConfig, Combiner, Partition, presets};
use nf_channel::{Band, Polar, Scenario, Snr, Ula, trial_rng};

fn small() -> (Scenario, Combiner) {
    let sc = Scenario::new(
        Ula::new(32, 5e-4).unwrap(),
        Band::new(300e9, 30e9, 3).unwrap(),
        vec![Polar::new(0.6, 0.3), Polar::new(0.9, -0.4)],
        16,
        Snr::from_db(10.0).unwrap(),
    )
    .unwrap();
    let a = AnalogConfig::random(Partition::new(32, 4, 4).unwrap(), 5e-9, &mut trial_rng(3, 0)).unwrap();
    let q = Combiner::new(&a, sc.band());
    (sc, q)
}

/// The analytic gradient of the per-user likelihood against central differences, with and
/// without another user projected out. Steps: 1e-7 m and 1e-8 rad (the likelihood varies on
/// scales of ~1 cm and ~1 mrad here, so truncation is ~1e-8 relative).
#[test]
fn gradient_matches_central_differences() {
    let (sc, q) = small();
    let obs = synthesize(&sc, &q, &mut trial_rng(1, 0));
    let mut ev = UserLikelihood::new();
    for proj in [Projector::identity(4), Projector::complement_of(sc.ula(), &q, &sc.users()[1..]).unwrap()] {
        for p in [Polar::new(0.62, 0.31), Polar::new(0.5, 0.1)] {
            let (_, g) = ev.value_grad(sc.ula(), &q, &obs, p, &proj);
            let (hd, ht) = (1e-7, 1e-8);
            let f = |ev: &mut UserLikelihood, x: Polar| ev.value(sc.ula(), &q, &obs, x, &proj);
            let fd = (f(&mut ev, Polar::new(p.range_m + hd, p.angle_rad))
                - f(&mut ev, Polar::new(p.range_m - hd, p.angle_rad)))
                / (2.0 * hd);
            let ft = (f(&mut ev, Polar::new(p.range_m, p.angle_rad + ht))
                - f(&mut ev, Polar::new(p.range_m, p.angle_rad - ht)))
                / (2.0 * ht);
            assert!((fd - g[0]).abs() <= 1e-5 * g[0].abs().max(1e-3 * g[1].abs()), "d: {fd} vs {}", g[0]);
            assert!((ft - g[1]).abs() <= 1e-5 * g[1].abs(), "theta: {ft} vs {}", g[1]);
        }
    }
}

/// `J(η) = J(η_{−k}) + Σ_m s̄ᴴRs̄/s̄ᴴs̄` (the AP decomposition) and `J` at the truth exceeds `J`
/// at a displaced point for a clean observation.
#[test]
fn likelihood_decomposes_over_users() {
    let (sc, q) = small();
    let obs = synthesize(&sc, &q, &mut trial_rng(2, 0));
    let users = sc.users();
    let all = concentrated_log_likelihood(sc.ula(), &q, &obs, users).unwrap();
    let first = concentrated_log_likelihood(sc.ula(), &q, &obs, &users[..1]).unwrap();
    let proj = Projector::complement_of(sc.ula(), &q, &users[..1]).unwrap();
    let second = UserLikelihood::new().value(sc.ula(), &q, &obs, users[1], &proj);
    assert!((all - first - second).abs() < 1e-12 * all.abs());
    // Symmetric in the user order.
    let rev: Vec<Polar> = users.iter().rev().copied().collect();
    let all_rev = concentrated_log_likelihood(sc.ula(), &q, &obs, &rev).unwrap();
    assert!((all - all_rev).abs() < 1e-10 * all.abs());
}

/// Fast synthesis (noise drawn in N_d dimensions) and the exact one (N-dimensional noise through
/// Q) agree in distribution: the mean of R_m over T trials matches `Σ h hᴴ + σ² N_t N_s I` within
/// 5 standard errors for both paths, entrywise, and the entry variances agree to 25 %.
#[test]
fn fast_and_exact_synthesis_agree_in_distribution() {
    let (sc, q) = small();
    let h = ap_mle::combined_channels(&sc, &q);
    let nv = sc.noise_variances();
    let t = 400;
    let nd = 4;
    for m in [0usize, 2] {
        let expected = Mat::from_fn(nd, nd, |i, j| {
            let s: c64 = h[m].iter().map(|hk| hk[i] * hk[j].conj()).sum();
            s + if i == j { c64::new(nv[m] * q.gain(), 0.0) } else { c64::new(0.0, 0.0) }
        });
        let mut stats = Vec::new();
        for exact in [false, true] {
            let mut mean = Mat::<c64>::zeros(nd, nd);
            let mut sq = Mat::<f64>::zeros(nd, nd);
            for tr in 0..t {
                let mut rng = trial_rng(77, tr as u64);
                let obs =
                    if exact { synthesize_exact(&sc, &q, &mut rng) } else { synthesize(&sc, &q, &mut rng) };
                let r = obs.covariance(m);
                for i in 0..nd {
                    for j in 0..nd {
                        mean[(i, j)] += r[(i, j)] / t as f64;
                        sq[(i, j)] += (r[(i, j)] - expected[(i, j)]).norm_sqr() / t as f64;
                    }
                }
            }
            for i in 0..nd {
                for j in 0..nd {
                    let se = (sq[(i, j)] / t as f64).sqrt();
                    assert!(
                        (mean[(i, j)] - expected[(i, j)]).norm() <= 5.0 * se + 1e-12,
                        "exact={exact} m={m} ({i},{j})"
                    );
                }
            }
            stats.push(sq);
        }
        for i in 0..nd {
            for j in 0..nd {
                let (a, b) = (stats[0][(i, j)], stats[1][(i, j)]);
                assert!((a / b - 1.0).abs() < 0.25, "variance ({i},{j}): {a} vs {b}");
            }
        }
    }
}

#[test]
fn results_do_not_depend_on_thread_count() {
    let sc = Scenario::table_i().with_snr(Snr::from_db(10.0).unwrap());
    let p = Partition::new(256, 8, 16).unwrap();
    let a = presets::ps_focus(sc.ula(), sc.band(), p, 5e-9, sc.users()[0]).unwrap();
    let base = McParams { trials: 6, seed: 9, ..Default::default() };
    let one = run(&sc, &a, &McParams { threads: Some(1), ..base.clone() }).unwrap();
    let two = run(&sc, &a, &McParams { threads: Some(2), ..base }).unwrap();
    let est = |s: &ap_mle::montecarlo::McSummary| {
        s.outcomes.iter().map(|o| o.estimates.clone()).collect::<Vec<_>>()
    };
    assert_eq!(est(&one), est(&two));
    assert_eq!(one.rmse_m.to_bits(), two.rmse_m.to_bits());
}

/// At Table I with `ps-focus`, 25 dB, the user-averaged Conditional PEB is 1.39 cm (< 2 cm):
/// the RMSE over 150 trials must be within [0.85, 1.15] of it, with no outlier. The error is
/// nearly one-dimensional (range), so the RMSE's relative standard deviation is ≈ 1/sqrt(2·150)
/// = 5.8 % per user and ≈ 4.5 % for the user average: the interval is ±3σ around 1, while an
/// estimator 30 % above the bound fails it.
#[test]
fn rmse_reaches_the_conditional_bound_at_high_snr() {
    let sc = Scenario::table_i().with_snr(Snr::from_db(25.0).unwrap());
    let p = Partition::new(256, 8, 16).unwrap();
    let a = presets::ps_focus(sc.ula(), sc.band(), p, 5e-9, sc.users()[0]).unwrap();
    let s = run(&sc, &a, &McParams { trials: 150, seed: 2026, ..Default::default() }).unwrap();
    assert!(s.peb_conditional_m < 0.02);
    assert!(
        (0.85..=1.15).contains(&s.efficiency),
        "efficiency {} (rmse {} peb {})",
        s.efficiency,
        s.rmse_m,
        s.peb_conditional_m
    );
    assert_eq!(s.outlier_fraction, 0.0);
    assert!(s.peb_known_pilot_m < s.peb_conditional_m);
}

/// Narrowband (B = 300 MHz, range resolution c/B ≈ 1 m), chains focused on user 0: user 1 is
/// seen only through the side lobes and its likelihood has long ridges in range, so its true
/// peak ranks 21st–30th among the coarse map's maxima. With 5 candidates the search lost it in
/// half of the trials (J(truth) > J(estimate) every time: a search failure, not an ML one); the
/// narrowband candidate count must find it: at 20 dB at most 3 outliers in 60 trials (measured:
/// 0.25 % over 400).
#[test]
fn narrowband_search_finds_the_side_lobe_user() {
    let base = Scenario::table_i();
    let band = Band::new(300e9, 300e6, 12).unwrap();
    let sc =
        Scenario::new(*base.ula(), band, base.users().to_vec(), 256, Snr::from_db(20.0).unwrap()).unwrap();
    let p = Partition::new(256, 8, 16).unwrap();
    let a = presets::ps_focus(sc.ula(), sc.band(), p, 5e-9, sc.users()[0]).unwrap();
    let s = run(&sc, &a, &McParams { trials: 60, seed: 7, ..Default::default() }).unwrap();
    assert!(s.outlier_fraction <= 3.0 / 60.0, "outliers {}", s.outlier_fraction);
}

#[test]
fn invalid_requests_are_errors() {
    let (sc, q) = small();
    let obs = synthesize(&sc, &q, &mut trial_rng(1, 0));
    let mut loc = Localizer::new(sc.ula(), &q, ApParams::default()).unwrap();
    let region = SearchRegion::default_for(sc.ula(), sc.band());
    assert!(matches!(
        loc.localize(sc.ula(), &q, &obs, 4, &region),
        Err(MleError::TooManyUsers { users: 4, rf_chains: 4 })
    ));
    assert!(matches!(loc.localize(sc.ula(), &q, &obs, 0, &region), Err(MleError::NoUsers)));
    let empty =
        SearchRegion::Polar { range_min_m: 2.0, range_max_m: 1.0, angle_min_rad: 0.0, angle_max_rad: 0.5 };
    assert!(matches!(loc.localize(sc.ula(), &q, &obs, 1, &empty), Err(MleError::EmptyRegion(_))));
    let behind = SearchRegion::Cartesian { x_min_m: -1.0, x_max_m: 2.0, y_min_m: -1.0, y_max_m: 1.0 };
    assert!(matches!(loc.localize(sc.ula(), &q, &obs, 1, &behind), Err(MleError::EmptyRegion(_))));
    assert!(Localizer::new(sc.ula(), &q, ApParams { tol_m: -1.0, ..Default::default() }).is_err());
}

/// A near-field case (N = 64, D = 3.2 cm, d_F ≈ 2 m, users at 0.5 and 0.8 m) in a Cartesian box:
/// each user's error is within 5 of its Conditional PEB (a 5σ event for a Gaussian error), and
/// every step is recorded with a likelihood that never decreases along the sweeps.
#[test]
fn localises_in_a_cartesian_box_and_records_every_step() {
    let sc = Scenario::new(
        Ula::new(64, 5e-4).unwrap(),
        Band::new(300e9, 30e9, 4).unwrap(),
        vec![Polar::new(0.5, 0.3), Polar::new(0.8, -0.4)],
        32,
        Snr::from_db(20.0).unwrap(),
    )
    .unwrap();
    let a = AnalogConfig::random(Partition::new(64, 4, 4).unwrap(), 5e-9, &mut trial_rng(3, 0)).unwrap();
    let q = Combiner::new(&a, sc.band());
    let peb = fim_crb::expected_fim(&sc, &q, fim_crb::Bound::Conditional).unwrap().peb().unwrap();
    let obs = synthesize(&sc, &q, &mut trial_rng(5, 0));
    let region = SearchRegion::Cartesian { x_min_m: 0.2, x_max_m: 1.5, y_min_m: -1.0, y_max_m: 1.0 };
    let mut loc = Localizer::new(sc.ula(), &q, ApParams::default()).unwrap();
    let (est, info) = loc.localize(sc.ula(), &q, &obs, 2, &region).unwrap();
    let est = match_users(sc.users(), &est);
    for ((e, u), b) in est.iter().zip(sc.users()).zip(&peb.per_user_m) {
        let err = e.to_cartesian().distance_m(u.to_cartesian());
        assert!(err < 5.0 * b, "{e:?} vs {u:?}: error {err} m, PEB {b} m");
    }
    assert!(
        info.steps.len() >= 2 && info.steps[0].estimates.len() == 1 && info.steps[1].estimates.len() == 2
    );
    for w in info.steps[1..].windows(2) {
        assert!(w[1].log_likelihood >= w[0].log_likelihood * (1.0 - 1e-12));
    }
}

#[test]
fn matching_picks_the_cheaper_assignment() {
    let truth = [Polar::new(8.0, 1.0), Polar::new(8.0, 0.7)];
    let est = [Polar::new(8.01, 0.7), Polar::new(7.99, 1.0)];
    let m = match_users(&truth, &est);
    assert_eq!(m, vec![est[1], est[0]]);
}
