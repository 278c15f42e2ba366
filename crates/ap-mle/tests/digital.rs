//! The large-`N_d` path of Algorithm 1 (a fully digital array, `N_d > 16`): Hermitian sample
//! covariances (docs/decisions.md entry 63) and the refinement's exact analytic Hessian (entry
//! 68; it replaced the batched difference probes of entry 63) against the estimates the
//! estimator gave before either.

use ap_mle::{ApParams, Localizer, SearchRegion, synthesize};
use hybrid_array::{AnalogConfig, Combiner};
use nf_channel::{Band, Polar, Scenario, Snr, Ula, trial_rng};

/// A fully digital array of 64 elements (`N_d = 64`, beyond the small-`N_d` loops), 4 subcarriers
/// of Table I's band, 32 snapshots, two users at 10 dB.
fn digital() -> (Scenario, Combiner) {
    let sc = Scenario::new(
        Ula::new(64, 5e-4).unwrap(),
        Band::new(300e9, 30e9, 4).unwrap(),
        vec![Polar::new(1.2, 0.35), Polar::new(1.6, -0.3)],
        32,
        Snr::from_db(10.0).unwrap(),
    )
    .unwrap();
    let comb = Combiner::new(&AnalogConfig::fully_digital(64).unwrap(), sc.band());
    (sc, comb)
}

/// Estimates `(d, θ)` of trials 0..6 of [`digital`] (seed 5), printed by this test at commit
/// 268ba19 (GEMV per probe, `R = Y Yᴴ/L` by the plain product), as `f64` bit patterns.
const BEFORE: [[(u64, u64); 2]; 6] = [
    [(0x3ff2f6eee545810e, 0x3fd667aea0dd8c66), (0x3ffaf0da32d493d8, 0xbfd33921ee21b710)],
    [(0x3ff371d7e5db2521, 0x3fd6640b6e24e6b7), (0x3ffae48ad2a61b21, 0xbfd33a58aefddf3a)],
    [(0x3ff320ab73a65991, 0x3fd667ee8beb7963), (0x3ff968c8f053ff0e, 0xbfd330bbc41016b7)],
    [(0x3ff38777faf4fb9c, 0x3fd662db6c9b313c), (0x3ffa1d37c7afa6fe, 0xbfd3359509ab0939)],
    [(0x3ff30306bf488780, 0x3fd66994997025aa), (0x3ffa36335bd9b9b7, 0xbfd336451012c811)],
    [(0x3ff36723ace5f849, 0x3fd66506b6b2b95c), (0x3ff9f676bdd9a900, 0xbfd3356905c3ed15)],
];

/// The estimates equal those of the code before the changes to within the refinement's own
/// tolerances: the objective is the same up to rounding (~1e-15 relative) and Newton converges to
/// the same maximum whatever Hessian it steps with, so the converged points can differ only by
/// the slack that the stopping rule leaves each run: it stops when a step (taken or not) is below
/// `angle_tol_rad = 1e-9` rad and `range_tol_rel = 1e-8` of the range, so two runs differ by less
/// than twice that, 2e-9 rad and 2e-8 relative (the bound was ten tolerances, 1e-8 rad and 1e-7,
/// before the analytic Hessian). Measured: 2.34e-9 relative and 3.14e-11 rad with the analytic
/// Hessian (1.83e-8 and 1.95e-10 with the difference probes). A different winning candidate (a
/// different local maximum) would be off by centimetres.
#[test]
fn digital_estimates_equal_those_before_the_batched_path() {
    let (sc, comb) = digital();
    let region = SearchRegion::default_for(sc.ula(), sc.band());
    let mut loc = Localizer::new(sc.ula(), &comb, ApParams::default()).unwrap();
    let est: Vec<Vec<Polar>> = (0..BEFORE.len())
        .map(|t| {
            let obs = synthesize(&sc, &comb, &mut trial_rng(5, t as u64));
            loc.localize(sc.ula(), &comb, &obs, 2, &region).unwrap().0
        })
        .collect();
    for e in &est {
        let bits: Vec<String> =
            e.iter().map(|p| format!("({:#x}, {:#x})", p.range_m.to_bits(), p.angle_rad.to_bits())).collect();
        eprintln!("[{}],", bits.join(", "));
    }
    let mut worst: (f64, f64) = (0.0, 0.0);
    for (t, (e, before)) in est.iter().zip(&BEFORE).enumerate() {
        for (p, &(d, th)) in e.iter().zip(before) {
            let (d0, th0) = (f64::from_bits(d), f64::from_bits(th));
            let (dd, dt) = ((p.range_m - d0).abs() / d0, (p.angle_rad - th0).abs());
            worst = (worst.0.max(dd), worst.1.max(dt));
            assert!(dd <= 2e-8 && dt <= 2e-9, "trial {t}: {p:?} vs before ({d0}, {th0})");
        }
    }
    eprintln!("largest change: range {:.3e} relative, angle {:.3e} rad", worst.0, worst.1);
}
