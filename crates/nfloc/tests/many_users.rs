//! More users (issue 14, item 7): the bounds at Table I with K = 4 and K = 7 = N_d − 1 users, the
//! most Algorithm 1 and the Conditional bound allow (docs/model.md §6, §7), and the limit K = N_d.
//!
//! Users at 8 m (Table I's range) from the vendored example configurations; the hybrid presets of
//! the CLI. The checks are closed forms or independent computations: the expected KnownPilot
//! FIM is block diagonal across users, so each user's KnownPilot PEB is its single-user bound at
//! the same noise (the `K = 1` fast path, a different kernel); a user among others has at least
//! the single-user Conditional PEB (more nuisance columns and cross terms only remove
//! information); the fully digital FIM dominates every hybrid one at the same noise.

use faer::{Mat, Side};
use fim_crb::{Bound, NoiseReference, SingleUserPeb};
use hybrid_array::{AnalogConfig, Combiner};
use nfloc::analog::{AnalogPreset, preset};
use nfloc::crb::BoundSeries;
use nfloc::{Config, UserConfig};

/// Table I with `k` users at 8 m: the vendored `examples/configs/table-i-k{k}.toml` (users at
/// π/3, π/4, π/6, π/12, 0, −π/12, −π/6, the first `k`), or for `k = 8` that of 7 plus −π/4.
fn table_i_with(k: usize) -> Config {
    let file = |k: usize| {
        let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join(format!("../../examples/configs/table-i-k{k}.toml"));
        Config::from_file(&p).unwrap()
    };
    if k == 8 {
        let mut c = file(7);
        c.users.push(UserConfig::polar(8.0, -std::f64::consts::FRAC_PI_4));
        return c;
    }
    let c = file(k);
    assert_eq!(c.users.len(), k);
    c
}

/// `λ_min` of `D^{-1/2}(F_dig − F_hyb)D^{-1/2}` relative to `λ_max` of `D^{-1/2} F_dig D^{-1/2}`,
/// `D = diag(F_dig)`.
fn dominance_margin(dig: &Mat<f64>, hyb: &Mat<f64>) -> f64 {
    let n = dig.nrows();
    let s: Vec<f64> = (0..n).map(|i| 1.0 / dig[(i, i)].sqrt()).collect();
    let diff = Mat::from_fn(n, n, |i, j| (dig[(i, j)] - hyb[(i, j)]) * s[i] * s[j]);
    let eq = Mat::from_fn(n, n, |i, j| dig[(i, j)] * s[i] * s[j]);
    let lo = diff.self_adjoint_eigenvalues(Side::Lower).unwrap()[0];
    let hi = *eq.self_adjoint_eigenvalues(Side::Lower).unwrap().last().unwrap();
    lo / hi
}

fn check_bounds(k: usize) {
    let config = table_i_with(k);
    let setup = config.setup().unwrap();
    let sc = &setup.scenario;
    let snr = sc.snr();
    let noise = sc.noise_variances();
    let digital = Combiner::new(&AnalogConfig::fully_digital(256).unwrap(), sc.band());
    let mut single = SingleUserPeb::new();
    for which in [AnalogPreset::Unit, AnalogPreset::Random, AnalogPreset::PsFocus, AnalogPreset::TtdFocus] {
        let comb = Combiner::new(&preset(&setup, which, 0, 1).unwrap(), sc.band());
        let kp = BoundSeries::KnownPilot.peb(&setup, &comb, snr).unwrap();
        let cond = BoundSeries::Conditional.peb(&setup, &comb, snr).unwrap();
        for (i, &u) in sc.users().iter().enumerate() {
            let (a, b) = (kp.per_user_m[i], cond.per_user_m[i]);
            assert!(
                a.is_finite() && a > 0.0 && b.is_finite() && b > 0.0,
                "K={k} {which:?} user {i}: {a} {b}"
            );
            // Conditional ⪰ KnownPilot in the bound (more nuisances), and by a wide margin: the
            // Conditional range information is the curvature remainder (docs/model.md §7).
            assert!(b > 10.0 * a, "K={k} {which:?} user {i}: conditional {b} m vs known-pilot {a} m");
            // Block diagonal KnownPilot: the single-user bound at the same σ² (a different kernel;
            // 1e-9 relative covers the two summation orders and inversions).
            let s = single
                .peb(
                    sc.ula(),
                    &comb,
                    u,
                    Bound::KnownPilot,
                    sc.snapshots(),
                    &NoiseReference::Fixed(noise.clone()),
                )
                .unwrap();
            assert!((a / s - 1.0).abs() < 1e-9, "K={k} {which:?} user {i}: {a} vs single-user {s}");
            // A user among others knows no more than alone (1e-9: the same rounding margin).
            let s = single
                .peb(
                    sc.ula(),
                    &comb,
                    u,
                    Bound::Conditional,
                    sc.snapshots(),
                    &NoiseReference::Fixed(noise.clone()),
                )
                .unwrap();
            assert!(b >= s * (1.0 - 1e-9), "K={k} {which:?} user {i}: {b} m below the single-user {s} m");
        }
        // Fully digital ⪰ hybrid at the same σ (both bounds). The equilibrated FIMs are accurate
        // to ~1e-9 relative (docs/model.md §7 numerics), so a margin below −1e-8 would be a real
        // violation, not rounding.
        for bound in [BoundSeries::KnownPilot, BoundSeries::Conditional] {
            let fd = bound.fisher(&setup, &digital, snr).unwrap();
            let fh = bound.fisher(&setup, &comb, snr).unwrap();
            let m = dominance_margin(fd.polar(), fh.polar());
            assert!(m >= -1e-8, "K={k} {which:?} {bound:?}: λ_min {m:e}");
            let (pd, ph) = (fd.peb().unwrap(), fh.peb().unwrap());
            assert!(pd.total_m <= ph.total_m, "K={k} {which:?} {bound:?}");
        }
    }
}

#[test]
fn four_users_at_table_i_have_sane_ordered_bounds() {
    check_bounds(4);
}

#[test]
fn seven_users_the_most_table_i_identifies_have_sane_ordered_bounds() {
    check_bounds(7);
}

/// K = N_d = 8: the Conditional bound is a typed usage error (the amplitudes absorb every
/// perturbation, `F ≡ 0`), Algorithm 1 refuses before any trial; KnownPilot still exists.
#[test]
fn eight_users_are_one_too_many_for_eight_chains() {
    let setup = table_i_with(8).setup().unwrap();
    let a = preset(&setup, AnalogPreset::Unit, 0, 1).unwrap();
    let comb = Combiner::new(&a, setup.scenario.band());
    let snr = setup.scenario.snr();
    let e = BoundSeries::Conditional.peb(&setup, &comb, snr).unwrap_err();
    assert!(e.is_usage() && e.to_string().contains("fewer users than RF chains"), "{e}");
    let e = nfloc::locate::check_users(&setup, &a).unwrap_err();
    assert!(e.is_usage(), "{e}");
    assert!(BoundSeries::KnownPilot.peb(&setup, &comb, snr).unwrap().total_m.is_finite());
    // Seven is accepted.
    let setup = table_i_with(7).setup().unwrap();
    nfloc::locate::check_users(&setup, &preset(&setup, AnalogPreset::Unit, 0, 1).unwrap()).unwrap();
}

/// Algorithm 1 with K = 4 users at 30 dB (issue 14, item 7): over 50 trials (seed 1) the RMSE is
/// within 15 % of the user-averaged Conditional PEB with the TTD focus on user 0, and no trial is
/// an outlier. The same run with 100 trials through the release CLI gave 1.005 (docs/decisions.md,
/// "More users"). Trials are drawn from `trial_rng(seed, t)`, so the test is deterministic; 50
/// trials keep it to seconds in a debug build (the sampling spread of a 4-user RMSE over 50
/// trials is about ±5 %, well inside the 15 % margin of the issue).
#[test]
fn algorithm_1_is_efficient_with_four_users_at_30_db() {
    let setup = table_i_with(4).setup().unwrap();
    let a = preset(&setup, AnalogPreset::TtdFocus, 0, 1).unwrap();
    let params = ap_mle::montecarlo::McParams { trials: 50, seed: 1, threads: Some(1), ..Default::default() };
    let rows = nfloc::locate::locate_rows(&setup, &a, &[30.0], &params, |_| {}).unwrap();
    let s = &rows[0].summary;
    assert_eq!(s.outlier_fraction, 0.0, "{s:?}");
    assert!(s.efficiency <= 1.15, "efficiency {} (per user {:?})", s.efficiency, s.efficiency_per_user);
    assert!(s.efficiency_per_user.iter().all(|&e| e <= 1.3), "{:?}", s.efficiency_per_user);
}
