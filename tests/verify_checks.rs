//! The validation checks of `cargo xtask verify`, asserted one group at a time so that a
//! failure names its group (the same functions print the xtask table).

use nfloc_suite::checks::{self, Check};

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
fn derivatives_match_central_differences() {
    assert_all("derivatives", checks::derivative_checks());
}

#[test]
fn combiner_identities_and_structured_products() {
    assert_all("combiner", checks::combiner_checks());
}

#[test]
fn fully_digital_dominates_hybrid() {
    assert_all("digital dominance", checks::digital_dominance_checks());
}

#[test]
fn peb_scales_with_snr_and_snapshots() {
    assert_all("scaling", checks::scaling_checks());
}

#[test]
fn far_field_angle_bound_matches_textbook() {
    assert_all("textbook", checks::textbook_angle_check());
}

#[test]
fn fast_fims_match_dense_and_brute_force_oracles() {
    assert_all("oracles", checks::oracle_checks());
}

#[test]
fn cartesian_fim_matches_finite_differences() {
    assert_all("cartesian", checks::cartesian_check());
}

#[test]
fn reference_magnitudes_of_model_md() {
    assert_all("reference magnitudes", checks::reference_magnitude_checks());
}

#[test]
fn fim_structure_and_single_user_fast_path() {
    assert_all("structure", checks::structure_checks());
}

#[test]
fn ttd_focus_beats_ps_focus_at_band_edges() {
    assert_all("ttd focus", checks::ttd_focus_checks());
}

/// A check that cannot fail is worthless: perturb an input and watch the same comparison fail.
#[test]
fn checks_can_fail() {
    let c = Check { name: "x".into(), measured: f64::NAN, tolerance: 1.0, detail: String::new() };
    assert!(!c.pass(), "NaN must fail");
    // A wrong derivative (scaled by 1 + 1e-5) is caught by the 1e-6 tolerance of derivative_checks.
    use nf_channel::steering::{steering, steering_polar_derivatives};
    use nf_channel::{Polar, Scenario, UserGeometry};
    let sc = Scenario::table_i();
    let u = sc.users()[0];
    let f = 300e9;
    let [_, sd, _] = steering_polar_derivatives(&UserGeometry::new(sc.ula(), u), f);
    let h = 1e-7;
    let at = |p: Polar| steering(&UserGeometry::new(sc.ula(), p), f);
    let fd = (at(Polar::new(u.range_m + h, u.angle_rad)) - at(Polar::new(u.range_m - h, u.angle_rad)))
        * faer::Scale(faer::c64::new(1.0 / (2.0 * h), 0.0));
    let wrong = &sd * faer::Scale(faer::c64::new(1.0 + 1e-5, 0.0));
    assert!((&fd - &wrong).norm_l2() / wrong.norm_l2() > 1e-6);
}

#[test]
fn double_double_oracle_matches_both_bounds_at_table_i() {
    assert_all("dd oracle", nfloc_suite::precise::precise_oracle_checks());
}

#[test]
fn conditional_matches_dd_brute_force_beyond_series_switch() {
    assert_all("brute force beyond the series switch", nfloc_suite::precise::brute_force_series_checks());
}

/// The double-double comparison can fail: the naive f64 dense Conditional FIM (`Ḋᴴ P⊥ Ḋ` with the
/// full range column, tests/support/oracle.rs) loses digits at Table I and is caught; so are a
/// production FIM perturbed by 3e-9 relative in one range entry, and a NaN.
#[test]
fn dd_oracle_can_fail() {
    use fim_crb::{Bound, expected_fim};
    use hybrid_array::Combiner;
    use nf_channel::Scenario;
    use nfloc_suite::precise::{ORACLE_TOLERANCE, dense_fim_dd, table_i_settings};
    let sc = Scenario::table_i();
    let settings = table_i_settings(&sc);
    let (_, a) = &settings[1];
    let q = Combiner::new(a, sc.band());
    let oracle = dense_fim_dd(&sc, a, Bound::Conditional);
    let naive = nfloc_suite::oracle::dense_conditional_fim(
        sc.ula(),
        &q,
        sc.users(),
        &sc.noise_variances(),
        sc.snapshots(),
        None,
    );
    let e_naive = oracle.fim_error(naive.polar());
    assert!(e_naive > ORACLE_TOLERANCE, "naive f64 Conditional FIM should lose digits: {e_naive:e}");
    let prod = expected_fim(&sc, &q, Bound::Conditional).unwrap();
    let mut bad = prod.polar().clone();
    bad[(0, 0)] *= 1.0 + 3e-9;
    assert!(oracle.fim_error(&bad) > ORACLE_TOLERANCE);
    bad[(0, 0)] = f64::NAN;
    assert_eq!(oracle.fim_error(&bad), f64::INFINITY);
    let mut p = prod.peb().unwrap();
    p.per_user_m[1] *= 1.0 + 3e-9;
    assert!(oracle.peb_error(&p) > ORACLE_TOLERANCE);
    p.total_m = f64::NAN;
    assert_eq!(oracle.peb_error(&p), f64::INFINITY);
}
