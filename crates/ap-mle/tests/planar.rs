//! The planar Algorithm 1 (docs/model.md §6, §10): the analytic gradient against central
//! differences, `rows = 1` against the linear code to the bit, thread-count independence, and
//! the efficiency against the Conditional PEB on a small planar array.

use ap_mle::montecarlo::{McParams, run};
use ap_mle::planar::{PlanarLikelihood, planar_projector, synthesize_planar};
use ap_mle::planar_montecarlo::{PlanarMcParams, run_planar};
use hybrid_array::planar::ps_focus_planar;
use hybrid_array::{AnalogConfig, Combiner, Partition, presets};
use nf_channel::{Band, PlanarScenario, Polar, Scenario, Snr, Spherical, Ura, trial_rng};

/// A 16 × 4 URA at 0.5 mm with 8 chains of 2 TTDs (a chain is half a row), 4 subcarriers.
fn small(users: Vec<Spherical>, snr_db: f64) -> (PlanarScenario, Partition) {
    let ura = Ura::new(16, 4, 5e-4, 5e-4).unwrap();
    let band = Band::new(300e9, 30e9, 4).unwrap();
    let sc = PlanarScenario::new(ura, band, users, 64, Snr::from_db(snr_db).unwrap()).unwrap();
    (sc, Partition::new(64, 8, 2).unwrap())
}

/// `∂f/∂d, ∂f/∂θ, ∂f/∂φ` of the per-user likelihood (another user projected out) against central
/// differences of its value. Steps `h = 1e-6 d` and `1e-6` rad: the truncation error
/// `h² f'''/6` is ~1e-12 of the gradient and the rounding `ε f/h` ~1e-10 of it (f and its
/// derivatives are of the same order per unit step here), so 1e-6 relative per component (the
/// points are off every peak, no component is near zero) is a bound that a wrong sign, factor
/// or missing column fails by orders of magnitude.
#[test]
fn planar_gradient_matches_central_differences() {
    let users = vec![Spherical::new(0.6, 0.4, 0.15), Spherical::new(0.8, -0.3, -0.2)];
    let (sc, part) = small(users.clone(), 10.0);
    let analog = ps_focus_planar(sc.ura(), sc.band(), part, 5e-9, users[0]).unwrap();
    let q = Combiner::new(&analog, sc.band());
    let obs = synthesize_planar(&sc, &q, &mut trial_rng(3, 0));
    let proj = planar_projector(sc.ura(), &q, &users[1..]).unwrap();
    let mut ev = PlanarLikelihood::new();
    for at in [Spherical::new(0.61, 0.41, 0.14), Spherical::new(0.9, 0.2, -0.3)] {
        let (f, g) = ev.value_grad(sc.ura(), &q, &obs, at, &proj);
        assert!((f - ev.value(sc.ura(), &q, &obs, at, &proj)).abs() <= 1e-12 * f.abs());
        let h = [1e-6 * at.range_m, 1e-6, 1e-6];
        let shift = |i: usize, s: f64| {
            let mut x = [at.range_m, at.azimuth_rad, at.elevation_rad];
            x[i] += s * h[i];
            Spherical::new(x[0], x[1], x[2])
        };
        for i in 0..3 {
            let fd = (ev.value(sc.ura(), &q, &obs, shift(i, 1.0), &proj)
                - ev.value(sc.ura(), &q, &obs, shift(i, -1.0), &proj))
                / (2.0 * h[i]);
            assert!(
                (fd - g[i]).abs() <= 1e-6 * g[i].abs(),
                "component {i} at {at:?}: analytic {} vs FD {fd}",
                g[i]
            );
        }
    }
}

/// With `rows = 1` the planar Monte Carlo is the linear one, to the bit (estimates, errors, RMSE,
/// bounds), whatever the 3-D machinery.
#[test]
fn rows_one_is_the_linear_code_to_the_bit() {
    let sc = Scenario::new(
        nf_channel::Ula::new(64, 5e-4).unwrap(),
        Band::new(300e9, 30e9, 4).unwrap(),
        vec![Polar::new(1.5, 0.5), Polar::new(2.0, -0.4)],
        32,
        Snr::from_db(10.0).unwrap(),
    )
    .unwrap();
    let part = Partition::new(64, 8, 2).unwrap();
    let analog = presets::ps_focus(sc.ula(), sc.band(), part, 5e-9, sc.users()[0]).unwrap();
    let lin = McParams { trials: 3, seed: 7, threads: Some(1), ..Default::default() };
    let a = run(&sc, &analog, &lin).unwrap();
    let b =
        run_planar(&PlanarScenario::from_linear(&sc), &analog, &PlanarMcParams::from_linear(&lin)).unwrap();
    assert_eq!(a.rmse_m.to_bits(), b.rmse_m.to_bits());
    assert_eq!(a.rmse_per_user_m, b.rmse_per_user_m);
    assert_eq!(a.peb_conditional_m.to_bits(), b.peb_conditional_m.to_bits());
    assert_eq!(a.peb_known_pilot_m.to_bits(), b.peb_known_pilot_m.to_bits());
    assert_eq!(a.efficiency_per_user, b.efficiency_per_user);
    assert_eq!(b.conditional.std_elevation_rad, None);
    for (x, y) in a.outcomes.iter().zip(&b.outcomes) {
        assert_eq!(x.estimates, y.estimates.iter().map(|s| s.azimuthal()).collect::<Vec<_>>());
        assert!(y.estimates.iter().all(|s| s.elevation_rad == 0.0));
        for (e, f) in x.errors_xy_m.iter().zip(&y.errors_xyz_m) {
            assert_eq!([e[0], e[1], 0.0], *f);
        }
    }
}

/// Same seed, same numbers on 1 and 2 threads (the trials are collected in order).
#[test]
fn planar_monte_carlo_does_not_depend_on_the_thread_count() {
    let (sc, part) = small(vec![Spherical::new(0.7, 0.3, 0.1)], 20.0);
    let analog = AnalogConfig::unit(part, 5e-9).unwrap();
    let p = |threads| PlanarMcParams { trials: 5, seed: 11, threads: Some(threads), ..Default::default() };
    let (a, b) = (run_planar(&sc, &analog, &p(1)).unwrap(), run_planar(&sc, &analog, &p(2)).unwrap());
    assert_eq!(a.rmse_m.to_bits(), b.rmse_m.to_bits());
    for (x, y) in a.outcomes.iter().zip(&b.outcomes) {
        assert_eq!((x.trial, &x.estimates, &x.errors_xyz_m), (y.trial, &y.estimates, &y.errors_xyz_m));
    }
}

/// One planar Algorithm 1 run with `K = 2` (the first user's ranked search, the later user's
/// screenings, the AP sweeps) gives the same bits in a 1-thread and in a
/// 2-thread pool: its coarse subcarriers, exact re-ranking and screenings run on rayon inside the
/// trial and are collected in order (docs/decisions.md, "Planar Algorithm 1, faster still").
#[test]
fn planar_localize_does_not_depend_on_the_thread_count() {
    use ap_mle::planar::{PlanarLocalizer, PlanarRegion};
    let (sc, part) = small(vec![Spherical::new(0.6, 0.4, 0.15), Spherical::new(0.8, -0.3, -0.2)], 20.0);
    let q = Combiner::new(&AnalogConfig::unit(part, 5e-9).unwrap(), sc.band());
    let region = PlanarRegion::default_for(sc.ura(), sc.band());
    let run = |threads: usize, t: u64| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| {
            let obs = synthesize_planar(&sc, &q, &mut trial_rng(4, t));
            let mut loc = PlanarLocalizer::new(sc.ura(), &q, ap_mle::ApParams::default()).unwrap();
            let (est, info) = loc.localize(sc.ura(), &q, &obs, 2, &region).unwrap();
            let bits: Vec<[u64; 3]> = est
                .iter()
                .map(|p| [p.range_m.to_bits(), p.azimuth_rad.to_bits(), p.elevation_rad.to_bits()])
                .collect();
            (bits, info.log_likelihood.to_bits(), info.steps.len())
        })
    };
    for t in 0..3 {
        assert_eq!(run(1, t), run(2, t), "trial {t}");
    }
}

/// The efficiency `RMSE / PEB_cond` of the planar Algorithm 1 for one user at 40 dB (PEB 5.5 mm;
/// at 20 dB, 5.5 cm, the estimator is below its threshold, efficiency 7), 40 trials,
/// through a unit combiner: the ML estimator is efficient at high SNR, so the ratio is 1 up to
/// the sampling error of a 40-trial RMSE of a 3-D error (relative standard deviation
/// `≈ 1/sqrt(2·3·40) ≈ 6.5 %`): 1.10 + 2σ = 1.23 fails for any real loss of efficiency (a
/// refinement stopping a tenth of a beamwidth early, a wrong lobe in one trial in 40).
#[test]
fn planar_algorithm1_is_efficient_on_a_small_array() {
    let (sc, part) = small(vec![Spherical::new(0.7, 0.3, 0.1)], 40.0);
    let analog = AnalogConfig::unit(part, 5e-9).unwrap();
    let p = PlanarMcParams { trials: 40, seed: 5, ..Default::default() };
    let s = run_planar(&sc, &analog, &p).unwrap();
    assert!(s.conditional.std_elevation_rad.is_some());
    assert!(
        s.efficiency <= 1.23 && s.efficiency >= 0.77,
        "efficiency {:.3} (RMSE {:.3e} m, PEB {:.3e} m)",
        s.efficiency,
        s.rmse_m,
        s.peb_conditional_m
    );
    assert_eq!(s.outlier_fraction, 0.0);
}

/// The `planar` figure's 64 × 4 array (docs/model.md §10): Table I's band, `L`, spacing and
/// partition (8 chains of 16 TTDs, a chain is half a row), users at 8 m (π/3, φ = 0) and
/// (π/4, φ = 0.2 rad), ps-focus on user 0.
fn figure_64x4(snr_db: f64, subcarriers: usize) -> (PlanarScenario, AnalogConfig, Combiner) {
    use std::f64::consts::{FRAC_PI_3, FRAC_PI_4};
    let ura = Ura::new(64, 4, 5e-4, 5e-4).unwrap();
    let band = Band::new(300e9, 30e9, subcarriers).unwrap();
    let users = vec![Spherical::new(8.0, FRAC_PI_3, 0.0), Spherical::new(8.0, FRAC_PI_4, 0.2)];
    let sc = PlanarScenario::new(ura, band, users, 256, Snr::from_db(snr_db).unwrap()).unwrap();
    let part = Partition::new(256, 8, 16).unwrap();
    let a = ps_focus_planar(sc.ura(), sc.band(), part, 5e-9, sc.users()[0]).unwrap();
    let q = Combiner::new(&a, sc.band());
    (sc, a, q)
}

/// Diagnostic (issue 14 item 1, run by hand with `--ignored --nocapture`): the likelihood of
/// user 0 along range at its true angles (user 1 projected out at its truth), the default
/// region, and where Algorithm 1 puts the users.
#[test]
#[ignore]
fn diagnose_the_planar_figure_64x4() {
    use ap_mle::planar::{PlanarLocalizer, PlanarRegion};
    let (sc, _, q) = figure_64x4(20.0, 12);
    let obs = synthesize_planar(&sc, &q, &mut trial_rng(1, 0));
    let region = PlanarRegion::default_for(sc.ura(), sc.band());
    println!("d_F = {:.3} m, region {region:?}", sc.ura().fraunhofer_distance_m(300e9));
    let proj = planar_projector(sc.ura(), &q, &sc.users()[1..]).unwrap();
    let mut ev = PlanarLikelihood::new();
    let u = sc.users()[0];
    for d in [0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 7.5, 8.0, 8.5, 9.0, 10.0, 12.0, 16.0, 30.0, 100.0]
    {
        let f = ev.value(sc.ura(), &q, &obs, Spherical::new(d, u.azimuth_rad, u.elevation_rad), &proj);
        println!("user 0 at d = {d:6.2} m: f = {f:.6e}");
    }
    let mut loc = PlanarLocalizer::new(sc.ura(), &q, ap_mle::ApParams::default()).unwrap();
    let (est, info) = loc.localize(sc.ura(), &q, &obs, 2, &region).unwrap();
    println!("estimates {est:?}, J = {:.6e}, {:.2} s", info.log_likelihood, info.seconds);
    let old = PlanarRegion { range_max_m: 2.0, ..region };
    let (est, info) = loc.localize(sc.ura(), &q, &obs, 2, &old).unwrap();
    println!(
        "old region (to 2 m): estimates {est:?}, J = {:.6e}, {:.2} s",
        info.log_likelihood, info.seconds
    );
}

/// The `planar` figure's 64 × 4 row at 20 dB (issue 14 item 1): Table I's users at 8 m are
/// four times beyond the array's `d_F` = 2.0 m, yet their Conditional PEBs are 0.28 m and
/// 0.5 m; the default region used to end at `d_F`, and every range estimate sat on its edge
/// (RMSE ≈ 6 m, 20 times the bound). 6 trials: an efficient estimator's per-user RMSE/PEB has a
/// sampling spread of about `1/sqrt(2·3·6) ≈ 17 %`, so 2 (1 + 6σ) fails only a real
/// failure, and the edge fails it tenfold.
#[test]
fn planar_users_beyond_the_fraunhofer_distance_are_found() {
    let (sc, analog, _) = figure_64x4(20.0, 12);
    let p = PlanarMcParams { trials: 6, seed: 3, ..Default::default() };
    let s = run_planar(&sc, &analog, &p).unwrap();
    assert!(p.region_for(&sc).contains(sc.users()[1]));
    for (k, e) in s.efficiency_per_user.iter().enumerate() {
        assert!(
            *e <= 2.0,
            "user {k}: RMSE {:.3} m vs Conditional PEB {:.3} m",
            s.rmse_per_user_m[k],
            s.conditional.per_user_m[k]
        );
    }
}

/// The analytic Hessian of the per-user likelihood (another user projected out) against central
/// differences of the analytic gradient, and its value and gradient against `value_grad`.
/// Steps `h = 1e-5 d` and `1e-5` rad: truncation `h² ∂³f/6` ~1e-10 of a row and rounding
/// `ε ∂f/h` ~1e-11 of it, so 1e-6 of the largest entry of each row bounds the error with room
/// while a wrong term (the `∂²b` part, a sign, a swapped pair) fails by orders of magnitude.
/// Value and gradient are the same formulas as `value_grad`'s: 1e-10.
#[test]
fn planar_hessian_matches_central_differences_of_the_gradient() {
    let users = vec![Spherical::new(0.6, 0.4, 0.15), Spherical::new(0.8, -0.3, -0.2)];
    let (sc, part) = small(users.clone(), 10.0);
    let analog = ps_focus_planar(sc.ura(), sc.band(), part, 5e-9, users[0]).unwrap();
    let q = Combiner::new(&analog, sc.band());
    let obs = synthesize_planar(&sc, &q, &mut trial_rng(3, 0));
    let proj = planar_projector(sc.ura(), &q, &users[1..]).unwrap();
    let mut ev = PlanarLikelihood::new();
    for at in
        [Spherical::new(0.61, 0.41, 0.14), Spherical::new(0.9, 0.2, -0.3), Spherical::new(3.0, -0.7, 0.5)]
    {
        let (f, g, h) = ev.value_grad_hess(sc.ura(), &q, &obs, at, &proj);
        let (f0, g0) = ev.value_grad(sc.ura(), &q, &obs, at, &proj);
        assert!((f - f0).abs() <= 1e-10 * f0.abs(), "value {f} vs {f0}");
        let gmax = g0.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        for i in 0..3 {
            assert!((g[i] - g0[i]).abs() <= 1e-10 * gmax, "gradient {i}: {} vs {}", g[i], g0[i]);
        }
        let hs = [1e-5 * at.range_m, 1e-5, 1e-5];
        let shift = |j: usize, s: f64| {
            let mut x = [at.range_m, at.azimuth_rad, at.elevation_rad];
            x[j] += s * hs[j];
            Spherical::new(x[0], x[1], x[2])
        };
        for j in 0..3 {
            let (gp, gm) = (
                ev.value_grad(sc.ura(), &q, &obs, shift(j, 1.0), &proj).1,
                ev.value_grad(sc.ura(), &q, &obs, shift(j, -1.0), &proj).1,
            );
            for i in 0..3 {
                let fd = (gp[i] - gm[i]) / (2.0 * hs[j]);
                let scale = h[i].iter().fold(0.0f64, |a, v| a.max(v.abs()));
                assert!(
                    (fd - h[i][j]).abs() <= 1e-6 * scale,
                    "H[{i}][{j}] at {at:?}: analytic {} vs FD {fd}",
                    h[i][j]
                );
                assert_eq!(h[i][j], h[j][i]);
            }
        }
    }
}

/// Diagnostic (run by hand with `--ignored --nocapture`): URA-A with ps-focus at 25 dB, two
/// trials, the default region and the old one (ending at `d_F` = 2.1 m).
#[test]
#[ignore]
fn diagnose_ura_a() {
    use ap_mle::planar::{PlanarLocalizer, PlanarRegion};
    let sc = PlanarScenario::ura_a().with_snr(Snr::from_db(25.0).unwrap());
    let part = Partition::new(1024, 16, 8).unwrap();
    let a = ps_focus_planar(sc.ura(), sc.band(), part, 5e-9, sc.users()[0]).unwrap();
    let q = Combiner::new(&a, sc.band());
    let region = PlanarRegion::default_for(sc.ura(), sc.band());
    let old = PlanarRegion { range_max_m: sc.ura().fraunhofer_distance_m(300e9), ..region };
    let mut loc = PlanarLocalizer::new(sc.ura(), &q, ap_mle::ApParams::default()).unwrap();
    for t in 0..2 {
        let obs = synthesize_planar(&sc, &q, &mut trial_rng(1, t));
        for r in [region, old] {
            let (est, info) = loc.localize(sc.ura(), &q, &obs, 2, &r).unwrap();
            let truth =
                ap_mle::planar::planar_concentrated_log_likelihood(sc.ura(), &q, &obs, sc.users()).unwrap();
            println!(
                "trial {t}, range_max {:.2} m: {est:?}, J = {:.8e} (truth {:.8e})",
                r.range_max_m, info.log_likelihood, truth
            );
        }
    }
}
