//! Invariants of the bounds: FIM symmetric PSD, PEB positive and finite for valid scenarios.

use faer::Side;
use fim_crb::{Bound, expected_fim};
use hybrid_array::{AnalogConfig, Combiner, Partition};
use nf_channel::{Band, Polar, Scenario, Snr, Ula, trial_rng};
use proptest::prelude::*;

fn scenario(users: Vec<Polar>, snr_db: f64) -> Scenario {
    Scenario::new(
        Ula::new(32, 5e-4).unwrap(),
        Band::new(300e9, 30e9, 4).unwrap(),
        users,
        16,
        Snr::from_db(snr_db).unwrap(),
    )
    .unwrap()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, rng_seed: proptest::test_runner::RngSeed::Fixed(2026), ..ProptestConfig::default() })]
    #[test]
    fn fim_is_symmetric_psd_and_peb_is_finite(
        d0 in 0.3f64..3.0, t0 in -1.0f64..-0.05, d1 in 0.3f64..3.0, t1 in 0.05f64..1.0,
        snr_db in -20f64..30.0, seed in 0u64..10_000,
    ) {
        let sc = scenario(vec![Polar::new(d0, t0), Polar::new(d1, t1)], snr_db);
        let p = Partition::new(32, 4, 2).unwrap();
        let a = AnalogConfig::random(p, 5e-9, &mut trial_rng(seed, 0)).unwrap();
        let q = Combiner::new(&a, sc.band());
        for bound in [Bound::KnownPilot, Bound::Conditional] {
            let f = expected_fim(&sc, &q, bound).unwrap();
            let m = f.polar();
            let scale = (0..4).map(|i| m[(i, i)]).fold(0.0, f64::max);
            for i in 0..4 {
                for j in 0..4 {
                    prop_assert!((m[(i, j)] - m[(j, i)]).abs() <= 1e-12 * scale);
                }
            }
            // PSD after equilibration.
            let s: Vec<f64> = (0..4).map(|i| 1.0 / m[(i, i)].sqrt()).collect();
            let e = faer::Mat::from_fn(4, 4, |i, j| m[(i, j)] * s[i] * s[j]);
            let lam = e.self_adjoint_eigenvalues(Side::Lower).unwrap();
            prop_assert!(lam[0] >= -1e-12, "{bound:?}: {lam:?}");
            match f.peb() {
                Ok(p) => {
                    prop_assert!(p.total_m > 0.0 && p.total_m.is_finite());
                    prop_assert!(p.per_user_m.iter().all(|v| *v > 0.0 && v.is_finite()));
                    prop_assert!(p.user_mean_m <= p.total_m * (1.0 + 1e-12));
                }
                // An ill-conditioned FIM must say so, never NaN.
                Err(e) => {
                    let singular = matches!(e, fim_crb::CrbError::SingularFim { .. });
                    prop_assert!(singular, "unexpected error {}", e);
                }
            }
        }
    }
}
