//! One test per class of invalid input: each is a typed error, never a panic or a NaN.

use fim_crb::{Bound, CrbError, FisherInfo, expected_fim};
use hybrid_array::{AnalogConfig, Combiner, HybridError, Partition};
use nf_channel::{Band, ChannelError, Polar, Scenario, Snr, Ula};

#[test]
fn invalid_geometry_is_an_error() {
    let sc = Scenario::table_i();
    for users in [
        vec![Polar::new(-1.0, 0.1)],
        vec![Polar::new(0.0, 0.1)],
        vec![Polar::new(5.0, std::f64::consts::FRAC_PI_2)],
        vec![Polar::new(5.0, -2.0)],
        vec![Polar::new(f64::NAN, 0.1)],
        vec![Polar::new(5.0, f64::INFINITY)],
        vec![],
    ] {
        assert!(sc.with_users(users.clone()).is_err(), "{users:?} accepted");
    }
    // On an element: element 10 is at (0, 5 mm): polar (5 mm, π/2) is behind... use a point on it
    // approached from the front along the array line is |θ| = π/2 (rejected); an element at the
    // origin is range 0 (rejected). With a custom array the check still names the element.
    let e = Polar::new(1e-300, 0.0).validate(0, sc.ula()).unwrap_err();
    assert!(matches!(e, ChannelError::UserOnElement { element: 0, .. }), "{e}");
    assert!(Ula::new(0, 1e-3).is_err());
    assert!(Ula::new(8, -1e-3).is_err());
    assert!(Ula::new(8, f64::NAN).is_err());
}

#[test]
fn invalid_band_is_an_error() {
    assert!(Band::new(300e9, 30e9, 0).is_err());
    assert!(Band::new(-1.0, 30e9, 4).is_err());
    assert!(Band::new(1e9, 3e9, 4).is_err(), "lowest subcarrier below 0 Hz");
    assert!(Band::new(300e9, f64::NAN, 4).is_err());
    assert!(Band::new(300e9, -1.0, 4).is_err());
}

#[test]
fn partition_that_does_not_divide_is_an_error() {
    assert!(matches!(Partition::new(256, 3, 16), Err(HybridError::PartitionDoesNotDivide { .. })));
    assert!(matches!(Partition::new(256, 0, 16), Err(HybridError::ZeroCount { .. })));
    assert!(matches!(Partition::new(256, 8, 0), Err(HybridError::ZeroCount { .. })));
}

#[test]
fn invalid_analog_values_are_errors() {
    let p = Partition::new(16, 2, 4).unwrap();
    assert!(matches!(
        AnalogConfig::new(p, vec![0.0; 16], vec![1e-9; 8], 5e-10),
        Err(HybridError::DelayOutOfRange { .. })
    ));
    assert!(matches!(
        AnalogConfig::new(p, vec![0.0; 16], vec![-1e-12; 8], 5e-9),
        Err(HybridError::DelayOutOfRange { .. })
    ));
    assert!(matches!(
        AnalogConfig::new(p, vec![0.0; 15], vec![0.0; 8], 5e-9),
        Err(HybridError::LengthMismatch { .. })
    ));
    let mut ph = vec![0.0; 16];
    ph[3] = f64::NAN;
    assert!(matches!(
        AnalogConfig::new(p, ph, vec![0.0; 8], 5e-9),
        Err(HybridError::NonFinitePhase { element: 3, .. })
    ));
    assert!(matches!(
        AnalogConfig::new(p, vec![0.0; 16], vec![0.0; 8], f64::NAN),
        Err(HybridError::InvalidMaxDelay { .. })
    ));
}

#[test]
fn negative_or_non_finite_snr_is_an_error() {
    assert!(matches!(Snr::from_linear(-1.0), Err(ChannelError::InvalidSnr { .. })));
    assert!(matches!(Snr::from_linear(0.0), Err(ChannelError::InvalidSnr { .. })));
    assert!(Snr::from_linear(f64::INFINITY).is_err());
    assert!(Snr::from_db(f64::NAN).is_err());
}

#[test]
fn too_many_users_for_the_conditional_bound_is_an_error() {
    let sc = Scenario::table_i()
        .with_users((0..8).map(|k| Polar::new(6.0 + k as f64, -0.7 + 0.2 * k as f64)).collect())
        .unwrap();
    let q = Combiner::new(&AnalogConfig::unit(Partition::new(256, 8, 16).unwrap(), 5e-9).unwrap(), sc.band());
    let e = expected_fim(&sc, &q, Bound::Conditional).unwrap_err();
    assert!(matches!(e, CrbError::NotIdentifiable { users: 8, rf_chains: 8 }), "{e}");
    // The KnownPilot bound is still defined.
    assert!(expected_fim(&sc, &q, Bound::KnownPilot).unwrap().peb().is_ok());
}

#[test]
fn singular_fim_is_an_error_not_nan() {
    let u = vec![Polar::new(8.0, 0.5)];
    let zero = FisherInfo::from_polar(u.clone(), faer::Mat::zeros(2, 2));
    assert!(matches!(zero.peb(), Err(CrbError::SingularFim { .. })));
    let rank1 = FisherInfo::from_polar(u.clone(), faer::Mat::from_fn(2, 2, |_, _| 1.0));
    assert!(matches!(rank1.peb(), Err(CrbError::SingularFim { .. })));
    let nan = FisherInfo::from_polar(u, faer::Mat::from_fn(2, 2, |i, j| if i == j { f64::NAN } else { 0.0 }));
    assert!(matches!(nan.peb(), Err(CrbError::SingularFim { .. })));
}

#[test]
fn two_users_at_one_position_are_an_error_for_the_conditional_bound() {
    let sc = Scenario::table_i().with_users(vec![Polar::new(8.0, 0.5), Polar::new(8.0, 0.5)]).unwrap();
    let q = Combiner::new(&AnalogConfig::unit(Partition::new(256, 8, 16).unwrap(), 5e-9).unwrap(), sc.band());
    let e = expected_fim(&sc, &q, Bound::Conditional).unwrap_err();
    assert!(matches!(e, CrbError::DependentSteering { .. }), "{e}");
}

#[test]
fn mismatched_combiner_is_an_error() {
    let sc = Scenario::table_i();
    let q = Combiner::new(&AnalogConfig::unit(Partition::new(128, 8, 16).unwrap(), 5e-9).unwrap(), sc.band());
    assert!(matches!(expected_fim(&sc, &q, Bound::KnownPilot), Err(CrbError::Mismatch { .. })));
}

#[test]
fn a_partition_whose_product_overflows_is_an_error_not_a_panic() {
    let e = Partition::new(256, usize::MAX, 2).unwrap_err();
    assert!(matches!(e, HybridError::PartitionDoesNotDivide { .. }), "{e}");
    assert!(e.is_input_error());
}

#[test]
fn zero_snapshots_is_an_invalid_parameter_of_the_bound() {
    let sc = Scenario::table_i();
    let q = Combiner::new(&AnalogConfig::unit(Partition::new(256, 8, 16).unwrap(), 5e-9).unwrap(), sc.band());
    let e = fim_crb::fisher_information(
        &sc,
        &q,
        Bound::KnownPilot,
        fim_crb::PilotModel::Expected { snapshots: 0 },
    )
    .unwrap_err();
    assert!(matches!(e, CrbError::InvalidParameter { name: "snapshots", .. }), "{e}");
    assert!(e.is_input_error());
}

/// Each variant says what failed: dependent steering vectors are a numerical failure of their
/// own (not an "empty search region"), and the layers classify input errors against failures.
#[test]
fn dependent_steering_in_the_estimator_is_its_own_runtime_failure() {
    use ap_mle::{MleError, Projector};
    let sc = Scenario::table_i();
    let q = Combiner::new(&AnalogConfig::unit(Partition::new(256, 8, 16).unwrap(), 5e-9).unwrap(), sc.band());
    let same = [Polar::new(6.0, 0.3), Polar::new(6.0, 0.3)];
    let e = Projector::complement_of(sc.ula(), &q, &same).unwrap_err();
    assert!(matches!(e, MleError::DependentSteering { subcarrier: 0 }), "{e}");
    assert!(!e.is_input_error());
    assert!(e.to_string().contains("linearly dependent"), "{e}");
    // Input errors of every layer, and failures.
    assert!(MleError::EmptyRegion("x".into()).is_input_error());
    assert!(!MleError::ThreadPool { threads: 2, reason: "x".into() }.is_input_error());
    assert!(!CrbError::DependentSteering { subcarrier: 0 }.is_input_error());
    assert!(!CrbError::SingularFim { cond: f64::INFINITY, reason: "x" }.is_input_error());
    assert!(MleError::Crb(CrbError::NotIdentifiable { users: 8, rf_chains: 8 }).is_input_error());
    assert!(!MleError::Crb(CrbError::DependentSteering { subcarrier: 1 }).is_input_error());
    assert!(ChannelError::NoUsers.is_input_error());
    assert!(
        !beamfocus::DesignError::UndefinedAtStart { objective: "x", reason: "y".into() }.is_input_error()
    );
    assert!(!beamfocus::DesignError::Opt(manifold_opt::OptError::NonFiniteStart).is_input_error());
    assert!(beamfocus::DesignError::NoUsers.is_input_error());
}
