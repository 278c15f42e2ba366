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
fn bounds_are_ordered_known_gain_clock_conditional() {
    assert_all("ordering", checks::ordering_checks());
}

#[test]
fn pilot_bound_magnitudes_of_model_md() {
    assert_all("pilot magnitudes", checks::pilot_magnitude_checks());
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

#[test]
fn double_double_oracle_matches_both_bounds_at_table_i() {
    // The ttd-focus setting has non-zero delays, so the TTD phases exp(+j2πf_m t) are exercised.
    let sc = nf_channel::Scenario::table_i();
    let settings = nfloc_suite::precise::table_i_settings(&sc);
    let busy = settings[2].1.delays_s().iter().filter(|&&t| t > 1e-12).count();
    assert!(busy >= 64, "ttd-focus should delay most of its 128 TTDs, delays {busy}");
    assert_all("dd oracle", nfloc_suite::precise::precise_oracle_checks());
}

#[test]
fn pilot_bounds_match_dd_full_fim_at_table_i() {
    assert_all("pilot dd oracle", nfloc_suite::precise::pilot_oracle_checks());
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

/// The double-double oracle keeps its digits through the cancellation of docs/model.md §7: the full
/// range column (cancelled by the explicit projector, ~1e-10 of the known-amplitude information
/// survives) and the curvature-only column give the same Conditional FIM in double-double to
/// ε_dd ≈ 1e-32 over a 1e-10 remainder ≈ 1e-22 (measured 4.5e-23; tolerance 1e-20), where the
/// naive f64 form keeps ~6 digits (tests/support/oracle.rs: 4.4e-7).
#[test]
fn dd_oracle_keeps_its_digits_through_the_cancellation() {
    use fim_crb::Bound;
    use nf_channel::Scenario;
    use nfloc_suite::precise::{RangeColumnDd, dense_fim_dd_with, table_i_settings};
    let sc = Scenario::table_i();
    for (name, a) in table_i_settings(&sc).iter().skip(1) {
        let full = dense_fim_dd_with(&sc, a, Bound::Conditional, RangeColumnDd::Full);
        let curv = dense_fim_dd_with(&sc, a, Bound::Conditional, RangeColumnDd::Curvature);
        let np = 4;
        let mut worst: f64 = 0.0;
        for i in 0..np {
            for j in 0..np {
                let e = ((full.fim[i * np + j] - curv.fim[i * np + j]).abs()
                    / (curv.fim[i * np + i] * curv.fim[j * np + j]).sqrt())
                .to_f64();
                assert!(e.is_finite(), "{name}: non-finite difference");
                worst = worst.max(e);
            }
        }
        assert!(worst <= 1e-20, "{name}: full vs curvature column in double-double differ by {worst:e}");
        let (pf, pc) = (full.peb_total_m.unwrap(), curv.peb_total_m.unwrap());
        let e_peb = ((pf - pc).abs() / pc).to_f64();
        assert!(e_peb <= 1e-20, "{name}: PEB differs by {e_peb:e}");
    }
}
