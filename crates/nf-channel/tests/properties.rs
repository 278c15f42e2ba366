//! Invariants of the channel layer.

use nf_channel::signal::{complex_gaussian, noise_variances};
use nf_channel::steering::{path_gain, steering};
use nf_channel::{
    Band, Cartesian, Pilots, Polar, Scenario, Snr, Ula, UserGeometry, element_distance_m, trial_rng,
};
use proptest::prelude::*;

proptest! {
    #![proptest_config(ProptestConfig { rng_seed: proptest::test_runner::RngSeed::Fixed(2026), ..ProptestConfig::default() })]
    #[test]
    fn polar_cartesian_round_trip(d in 0.01f64..100.0, th in -1.55f64..1.55) {
        let p = Polar::new(d, th);
        let q = p.to_cartesian().to_polar();
        prop_assert!((q.range_m - d).abs() <= 1e-14 * d);
        prop_assert!((q.angle_rad - th).abs() <= 1e-14);
    }

    #[test]
    fn jacobians_are_inverse(d in 0.1f64..50.0, th in -1.5f64..1.5) {
        let p = Polar::new(d, th);
        let a = p.jacobian_cartesian_wrt_polar();
        let b = p.jacobian_polar_wrt_cartesian();
        for i in 0..2 {
            for j in 0..2 {
                let v: f64 = (0..2).map(|k| a[i][k] * b[k][j]).sum();
                let want = if i == j { 1.0 } else { 0.0 };
                prop_assert!((v - want).abs() < 1e-12);
            }
        }
    }

    /// The cancellation-free excess equals the direct difference where the latter is accurate,
    /// and the element distance matches the Cartesian distance.
    #[test]
    fn excess_distance_matches_direct(d in 0.5f64..30.0, th in -1.4f64..1.4, n in 0usize..256) {
        let ula = Ula::new(256, 5e-4).unwrap();
        let u = Polar::new(d, th);
        let g = UserGeometry::new(&ula, u);
        let direct = g.dist_m[n] - d;
        prop_assert!((g.excess_m[n] - direct).abs() <= 1e-14 * d);
        let c = u.to_cartesian();
        let el = Cartesian::new(0.0, ula.position_m(n));
        prop_assert!((element_distance_m(u, ula.position_m(n)) - c.distance_m(el)).abs() <= 1e-14 * d);
    }

    #[test]
    fn steering_modulus_is_path_gain(d in 0.5f64..30.0, th in -1.4f64..1.4, f in 100e9f64..400e9) {
        let ula = Ula::new(64, 5e-4).unwrap();
        let s = steering(&UserGeometry::new(&ula, Polar::new(d, th)), f);
        let a = path_gain(f, d);
        for z in s.iter() {
            prop_assert!((z.norm() / a - 1.0).abs() < 1e-14);
        }
    }
}

#[test]
fn subcarriers_are_bin_centres() {
    let b = Band::new(300e9, 30e9, 12).unwrap();
    let f = b.frequencies_hz();
    assert_eq!(f.len(), 12);
    assert!((f.iter().sum::<f64>() / 12.0 - 300e9).abs() < 1e-3);
    for w in f.windows(2) {
        assert!((w[1] - w[0] - 2.5e9).abs() < 1e-3);
    }
    assert_eq!(Band::new(300e9, 30e9, 1).unwrap().frequencies_hz(), vec![300e9]);
}

#[test]
fn noise_variance_is_gain_over_snr() {
    let sc = Scenario::table_i();
    let nv = noise_variances(&sc.frequencies_hz(), sc.users(), Snr::from_db(-10.0).unwrap());
    for (m, v) in nv.iter().enumerate() {
        let f = sc.band().frequency_hz(m);
        let want = 2.0 * path_gain(f, 8.0).powi(2) * 10.0;
        assert!((v / want - 1.0).abs() < 1e-14);
    }
}

#[test]
fn trial_streams_are_reproducible_and_distinct() {
    use rand::RngExt;
    let mut r1 = trial_rng(42, 7);
    let mut r2 = trial_rng(42, 7);
    let mut r3 = trial_rng(42, 8);
    let x1: [f64; 4] = std::array::from_fn(|_| r1.random());
    let x2: [f64; 4] = std::array::from_fn(|_| r2.random());
    let x3: [f64; 4] = std::array::from_fn(|_| r3.random());
    assert_eq!(x1, x2);
    assert_ne!(x1, x3);
}

#[test]
fn pilots_are_unit_modulus_and_gram_is_about_l_identity() {
    let p = Pilots::random(3, 4096, &mut trial_rng(1, 0));
    assert!(p.symbols().col_iter().all(|c| c.iter().all(|z| (z.norm() - 1.0).abs() < 1e-14)));
    let g = p.gram();
    for a in 0..3 {
        assert!((g[(a, a)].re - 4096.0).abs() < 1e-9);
        for b in 0..3 {
            if a != b {
                // |P_ab| ~ sqrt(L) = 64; 5 sigma = 320.
                assert!(g[(a, b)].norm() < 320.0);
            }
        }
    }
}

#[test]
fn complex_gaussian_has_the_requested_variance() {
    let mut rng = trial_rng(3, 0);
    let n = 200_000;
    let (mut m, mut v, mut r) = (faer::c64::new(0.0, 0.0), 0.0, 0.0);
    for _ in 0..n {
        let z = complex_gaussian(&mut rng, 2.0);
        m += z;
        v += z.norm_sqr();
        r += z.re * z.re;
    }
    let nf = n as f64;
    // Standard errors: mean ~ sqrt(2/n) = 3e-3, variance ~ 2 sqrt(1/n)·... ≈ 4.5e-3.
    assert!(m.norm() / nf < 0.02);
    assert!((v / nf - 2.0).abs() < 0.03);
    assert!((r / nf - 1.0).abs() < 0.02, "circular: half the variance in the real part");
}

/// The SNR's range (docs/model.md §5): ±300 dB and the linear `[1e-30, 1e30]` pass, anything
/// beyond is a typed input error (3000 dB made Table I's Fisher information infinite).
#[test]
fn snr_within_300_db_only() {
    use nf_channel::{ChannelError, Snr};
    for db in [-300.0, -10.0, 0.0, 299.99, 300.0] {
        let s = Snr::from_db(db).unwrap();
        assert!((s.db() - db).abs() <= 1e-9 * db.abs().max(1.0), "{db}");
    }
    for db in [300.001, -300.001, 3000.0, -3200.0, 1e308] {
        let e = Snr::from_db(db).unwrap_err();
        assert!(matches!(e, ChannelError::SnrOutOfRange { .. }) && e.is_input_error(), "{db}: {e}");
        assert!(e.to_string().contains(&format!("SNR = {db} dB")), "{e}");
    }
    assert!(Snr::from_linear(1e30).is_ok() && Snr::from_linear(1e-30).is_ok());
    for lin in [1.0001e30, 0.9999e-30, 0.0, -1.0, f64::INFINITY, f64::NAN] {
        assert!(matches!(Snr::from_linear(lin), Err(ChannelError::InvalidSnr { .. })), "{lin}");
    }
}
