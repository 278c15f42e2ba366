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

/// `f64::max(x, NaN) = x`: a plain max fold would drop a NaN and the check would pass. The folds
/// of the checks propagate it, and the resulting check fails.
#[test]
fn folds_propagate_nan() {
    use nfloc_suite::checks::{nan_max, nan_min};
    assert_eq!(nan_max([1e-9, 3e-9, 2e-9]), 3e-9);
    assert_eq!(nan_min([1e-9, 3e-9, 2e-9]), 1e-9);
    assert_eq!([1e-9, f64::NAN].into_iter().fold(0.0, f64::max), 1e-9, "the bug being guarded against");
    for pos in 0..3 {
        let mut v = [1e-9, 2e-9, 3e-9];
        v[pos] = f64::NAN;
        assert!(nan_max(v).is_nan(), "NaN at {pos} dropped by nan_max");
        assert!(nan_min(v).is_nan(), "NaN at {pos} dropped by nan_min");
        let c = Check { name: "x".into(), measured: nan_max(v), tolerance: 1e-6, detail: String::new() };
        assert!(!c.pass(), "a NaN among the errors must fail the check");
    }
    assert!(nan_max(std::iter::empty()).is_nan(), "nothing measured must fail");
    assert!(nan_max([f64::INFINITY, 1.0]) == f64::INFINITY);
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
