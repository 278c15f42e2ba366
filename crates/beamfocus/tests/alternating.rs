//! Algorithm 2: shape of the record, determinism, and that redesigning at the estimate improves
//! the bound of the setting over the random start.

use beamfocus::{AlternatingParams, AlternatingStart, alternating_monte_carlo, rmse_per_iteration};
use hybrid_array::Partition;
use nf_channel::{Scenario, Snr};

/// The [`beamfocus::Setup`] of a scenario, partition and `t_max`.
fn setup(sc: &nf_channel::Scenario, p: hybrid_array::Partition, t_max_s: f64) -> beamfocus::Setup {
    beamfocus::Setup::new(sc.clone(), p, t_max_s).expect("a valid setup")
}

#[test]
fn algorithm_2_improves_on_its_random_start_and_is_deterministic() {
    let sc = Scenario::table_i().with_snr(Snr::from_db(10.0).unwrap());
    let p = Partition::new(256, 8, 16).unwrap();
    let params = AlternatingParams { iterations: 2, ..Default::default() };
    let runs = alternating_monte_carlo(&setup(&sc, p, 5e-9), &params, 0..2, 5).unwrap();
    assert_eq!(runs.len(), 2);
    for r in &runs {
        assert_eq!(r.len(), 3);
        assert_eq!(r.iter().map(|i| i.iteration).collect::<Vec<_>>(), vec![0, 1, 2]);
        // At 10 dB the estimates are good, so the redesign is close to the optimal design, whose
        // Conditional PEB is several times below a random setting's (beamfocus closing note).
        assert!(
            r[2].peb_conditional_m < 0.7 * r[0].peb_conditional_m,
            "{} vs {}",
            r[2].peb_conditional_m,
            r[0].peb_conditional_m
        );
        assert!(r[2].errors_m.iter().zip(&r[2].estimates).all(|(e, _)| *e < 10.0 * r[2].peb_conditional_m));
        assert!(!r[0].ap.steps.is_empty());
    }
    // The same seed and trial range give the same numbers; a sub-range gives the same trials.
    let again = alternating_monte_carlo(&setup(&sc, p, 5e-9), &params, 1..2, 5).unwrap();
    assert_eq!(
        again[0].iter().map(|i| i.errors_m.clone()).collect::<Vec<_>>(),
        runs[1].iter().map(|i| i.errors_m.clone()).collect::<Vec<_>>()
    );
    assert_eq!(again[0][2].analog, runs[1][2].analog);
    let rmse = rmse_per_iteration(&runs).unwrap();
    assert_eq!(rmse.len(), 3);
    assert!(rmse.iter().all(|v| v.is_finite() && *v > 0.0));
    // A prior start designs at perturbed positions.
    let prior = AlternatingParams {
        iterations: 0,
        start: AlternatingStart::Prior { sigma_m: 0.5 },
        ..Default::default()
    };
    let r = alternating_monte_carlo(&setup(&sc, p, 5e-9), &prior, 0..1, 5).unwrap();
    assert_eq!(r[0].len(), 1);
    assert!(r[0][0].peb_conditional_m < runs[0][0].peb_conditional_m);
}

/// The paper's phase-only design (every chain on one user, `t_max = 0`) at Table I, 20 dB: the
/// other user is seen only through side lobes. Algorithm 1 must still find it (with 5 coarse
/// candidates for it, it lost that user in half of the trials): no outlier in 30 trials.
#[test]
fn algorithm_1_finds_the_side_lobe_user_of_the_phase_only_design() {
    use ap_mle::montecarlo::{McParams, run};
    let sc = nf_channel::Scenario::table_i().with_snr(nf_channel::Snr::from_db(20.0).unwrap());
    let p = hybrid_array::Partition::new(256, 8, 16).unwrap();
    let o = beamfocus::DesignOptions::default();
    let d = beamfocus::build_scheme(
        &beamfocus::Scheme::PsOnly,
        &setup(&sc, p, 5e-9),
        beamfocus::Objective::Paper,
        &o,
    )
    .unwrap();
    let s = run(&sc, &d.analog, &McParams { trials: 30, seed: 5, ..Default::default() }).unwrap();
    assert_eq!(s.outlier_fraction, 0.0, "rmse per user {:?}", s.rmse_per_user_m);
    // The test can fail: with as few candidates for the later user as for the first, it does.
    let mut few = McParams { trials: 30, seed: 5, ..Default::default() };
    few.ap.search.later_candidates = few.ap.search.candidates;
    let s = run(&sc, &d.analog, &few).unwrap();
    assert!(s.outlier_fraction > 0.2, "outliers with 5 candidates: {}", s.outlier_fraction);
}
