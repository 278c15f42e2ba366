//! The planar checks of `cargo xtask verify` (docs/model.md §10), asserted one group at a time.

use nfloc_suite::checks::Check;
use nfloc_suite::planar;

fn assert_all(group: &str, v: Vec<Check>) {
    assert!(!v.is_empty(), "{group}: no checks ran");
    let failed: Vec<String> = v
        .iter()
        .filter(|c| !c.pass())
        .map(|c| {
            format!("{}: measured {:e} > tolerance {:e} ({})", c.name, c.measured, c.tolerance, c.detail)
        })
        .collect();
    assert!(failed.is_empty(), "{group}:\n{}", failed.join("\n"));
}

#[test]
fn planar_derivatives_match_central_differences() {
    assert_all("planar derivatives", planar::planar_derivative_checks());
}

#[test]
fn planar_fims_match_the_double_double_oracle() {
    assert_all("planar oracle", planar::planar_oracle_checks());
}

#[test]
fn planar_fully_digital_dominates_hybrid() {
    assert_all("planar digital dominance", planar::planar_digital_dominance_checks());
}

#[test]
fn one_row_is_the_linear_code_to_the_bit() {
    assert_all("planar rows = 1", planar::planar_rows_one_checks());
}

#[test]
fn planar_far_field_angle_bounds_match_the_textbook() {
    assert_all("planar textbook", planar::planar_textbook_angle_checks());
}

#[test]
fn planar_cartesian_fim_and_crb() {
    assert_all("planar cartesian", planar::planar_cartesian_checks());
}

#[test]
fn planar_reference_magnitudes_of_model_md() {
    assert_all("planar reference magnitudes", planar::planar_reference_magnitude_checks());
}

#[test]
fn planar_fim_errors_are_typed() {
    use fim_crb::{Bound, CrbError, PilotModel, PlanarFimWorkspace};
    use hybrid_array::{AnalogConfig, Combiner};
    use nf_channel::{ChannelError, Spherical, Ura};
    let (sc, part) = planar::small_planar_scenario();
    let q = Combiner::new(&AnalogConfig::unit(part, 5e-9).unwrap(), sc.band());
    let nv = sc.noise_variances();
    let mut ws = PlanarFimWorkspace::new();
    let ex = PilotModel::Expected { snapshots: 4 };
    // Elevation on a one-row array.
    let line = Ura::new(32, 1, 5e-3, 5e-3).unwrap();
    let e = ws.fim(&line, &q, &[Spherical::new(1.0, 0.2, 0.1)], &nv, Bound::KnownPilot, ex).unwrap_err();
    assert!(matches!(e, CrbError::Channel(ChannelError::ElevationWithoutRows { user: 0, .. })), "{e}");
    // K ≥ N_d for the Conditional bound (N_d = 4).
    let users: Vec<Spherical> = (0..4).map(|i| Spherical::new(1.0 + 0.1 * i as f64, 0.1, 0.05)).collect();
    let e = ws.fim(sc.ura(), &q, &users, &nv, Bound::Conditional, ex).unwrap_err();
    assert!(matches!(e, CrbError::NotIdentifiable { users: 4, rf_chains: 4 }), "{e}");
    // Sizes.
    let e = ws.fim(sc.ura(), &q, sc.users(), &nv[..2], Bound::KnownPilot, ex).unwrap_err();
    assert!(matches!(e, CrbError::Mismatch { .. }), "{e}");
    let other = Ura::new(4, 4, 5e-3, 5e-3).unwrap();
    let e = ws.fim(&other, &q, sc.users(), &nv, Bound::KnownPilot, ex).unwrap_err();
    assert!(matches!(e, CrbError::Mismatch { .. }), "{e}");
    let e = ws.fim(sc.ura(), &q, sc.users(), &nv, Bound::KnownPilot, PilotModel::Expected { snapshots: 0 });
    assert!(matches!(e, Err(CrbError::InvalidParameter { .. })));
    let e = ws.fim(sc.ura(), &q, &[], &nv, Bound::KnownPilot, ex).unwrap_err();
    assert!(matches!(e, CrbError::Channel(ChannelError::NoUsers)), "{e}");
    // Two users at the same position: dependent steering (Conditional) or a singular FIM, never NaN.
    let same = [sc.users()[0], sc.users()[0]];
    match ws.fim(sc.ura(), &q, &same, &nv, Bound::Conditional, ex) {
        Err(CrbError::DependentSteering { .. }) => {}
        Ok(f) => assert!(matches!(f.peb(), Err(CrbError::SingularFim { .. }))),
        Err(e) => panic!("unexpected {e}"),
    }
    // (KnownPilot with expected pilots decouples the users, so the same position twice is a
    // valid, block-diagonal FIM; not an error.)
    let f = ws.fim(sc.ura(), &q, &same, &nv, Bound::KnownPilot, ex).unwrap();
    let p = f.peb().unwrap();
    assert!((p.per_user_m[0] - p.per_user_m[1]).abs() <= 1e-12 * p.per_user_m[0]);
}

#[test]
fn planar_realized_orthogonal_pilots_equal_the_expected_form() {
    // ±1 Hadamard pilots over L = 2 have the Gram 2·I exactly, so both bounds with these realized
    // pilots equal the expected form with L = 2 (up to the rounding of the Gram's complex
    // products: 1e-14 of sqrt(F_ii F_jj)).
    use fim_crb::{Bound, PilotModel, PlanarFimWorkspace};
    use hybrid_array::{AnalogConfig, Combiner};
    let (sc, part) = planar::small_planar_scenario();
    let q = Combiner::new(
        &AnalogConfig::random(part, 5e-11, &mut nf_channel::trial_rng(44, 0)).unwrap(),
        sc.band(),
    );
    let nv = sc.noise_variances();
    let pilots = nfloc_suite::precise::hadamard_pilots();
    let mut ws = PlanarFimWorkspace::new();
    for bound in [Bound::KnownPilot, Bound::Conditional] {
        let r = ws.fim(sc.ura(), &q, sc.users(), &nv, bound, PilotModel::Realized(&pilots)).unwrap();
        let e = ws.fim(sc.ura(), &q, sc.users(), &nv, bound, PilotModel::Expected { snapshots: 2 }).unwrap();
        let (a, b) = (r.polar(), e.polar());
        let n = a.nrows();
        assert_eq!(n, 6);
        for i in 0..n {
            for j in 0..n {
                let err = (a[(i, j)] - b[(i, j)]).abs() / (b[(i, i)] * b[(j, j)]).sqrt();
                assert!(err <= 1e-14, "{} F[{i}][{j}]: {err:e}", bound.name());
            }
        }
    }
}
