//! The planar estimator on a fully digital array (docs/model.md §5, §6, §10): the snapshot form
//! `aᴴR_ma = ‖Y_mᴴa‖²/L` of the kept blocks against the covariance form, in the likelihood, its
//! batched values, its gradient and Hessian, and in the estimates of Algorithm 1
//! (docs/decisions.md, "Planar fully digital: the snapshot form").

use ap_mle::planar::{
    PlanarLikelihood, PlanarLocalizer, PlanarRegion, planar_projector, synthesize_planar,
    synthesize_planar_snapshots,
};
use ap_mle::planar_montecarlo::match_users_planar;
use ap_mle::{ApParams, Observation, Projector};
use hybrid_array::{AnalogConfig, Combiner};
use nf_channel::{Band, PlanarScenario, Snr, Spherical, Ura, trial_rng};

/// A fully digital 16 × 4 URA at 0.5 mm (64 chains), 4 subcarriers, `L = 16` snapshots: as at
/// URA-C (1024 chains, `L = 256`), `R_m` has rank `L < N_d`.
fn scenario(snr_db: f64) -> (PlanarScenario, Combiner) {
    let ura = Ura::new(16, 4, 5e-4, 5e-4).unwrap();
    let band = Band::new(300e9, 30e9, 4).unwrap();
    let users = vec![Spherical::new(0.6, 0.4, 0.15), Spherical::new(0.8, -0.3, -0.2)];
    let sc = PlanarScenario::new(ura, band, users, 16, Snr::from_db(snr_db).unwrap()).unwrap();
    let q = Combiner::new(&AnalogConfig::fully_digital(64).unwrap(), sc.band());
    (sc, q)
}

/// The largest `|x_i − y_i|` relative to `max |y_i|`.
fn rel(x: &[f64], y: &[f64]) -> f64 {
    let scale = y.iter().fold(0.0f64, |s, v| s.max(v.abs()));
    x.iter().zip(y).fold(0.0f64, |s, (a, b)| s.max((a - b).abs())) / scale
}

/// `synthesize_planar` keeps the blocks for `N_d > 16` and its covariances are those of
/// `Observation::from_snapshots` to the bit.
#[test]
fn kept_blocks_leave_the_covariances_unchanged() {
    let (sc, q) = scenario(20.0);
    let y = synthesize_planar_snapshots(&sc, &q, &mut trial_rng(5, 0));
    let obs = synthesize_planar(&sc, &q, &mut trial_rng(5, 0));
    assert_eq!(obs.snapshot_adjoints().len(), 4);
    assert_eq!(obs.covariances(), Observation::from_snapshots(&y).covariances());
    for (z, y) in obs.snapshot_adjoints().iter().zip(&y) {
        assert_eq!((z.nrows(), z.ncols()), (16, 64));
        for i in 0..64 {
            for l in 0..16 {
                assert_eq!(z[(l, i)], y[(i, l)].conj());
            }
        }
    }
}

/// The snapshot form against the covariance form, with and without a user projected out. Both
/// are the same sums of `N_d L` or `N_d²` products in another order: rounding of a few ulps of
/// the largest term, ~1e-15 relative for the value. The gradient and Hessian are differences of
/// such forms (`(q_i − f n_i)/n` and its derivative), which cancel to about 1e-3 of their terms
/// near a peak, so 1e-10 relative to the largest entry bounds them with a margin of ~100, while
/// a wrong factor `L`, a missing conjugate or a swapped column fails by orders of magnitude.
#[test]
fn snapshot_form_equals_the_covariance_form() {
    let (sc, q) = scenario(20.0);
    let y = synthesize_planar_snapshots(&sc, &q, &mut trial_rng(5, 0));
    let (with, without) = (Observation::from_snapshots_keeping(&y), Observation::from_snapshots(&y));
    let mut ev = PlanarLikelihood::new();
    let points =
        [Spherical::new(0.61, 0.41, 0.14), Spherical::new(0.9, 0.2, -0.3), Spherical::new(0.7, -0.25, -0.1)];
    for proj in [Projector::identity(64), planar_projector(sc.ura(), &q, &sc.users()[1..]).unwrap()] {
        let direct: Vec<f64> = points.iter().map(|&p| ev.value(sc.ura(), &q, &without, p, &proj)).collect();
        let single: Vec<f64> = points.iter().map(|&p| ev.value(sc.ura(), &q, &with, p, &proj)).collect();
        let batch = ev.values(sc.ura(), &q, &with, &points, &proj);
        assert!(rel(&single, &direct) <= 1e-13, "value: {:e}", rel(&single, &direct));
        assert!(rel(&batch, &direct) <= 1e-13, "values: {:e}", rel(&batch, &direct));
        assert_eq!(ev.values(sc.ura(), &q, &without, &points, &proj), direct);
        for &p in &points {
            let (f0, g0, h0) = ev.value_grad_hess(sc.ura(), &q, &without, p, &proj);
            let (f1, g1, h1) = ev.value_grad_hess(sc.ura(), &q, &with, p, &proj);
            assert!(rel(&[f1], &[f0]) <= 1e-13, "f: {:e}", rel(&[f1], &[f0]));
            assert!(rel(&g1, &g0) <= 1e-10, "g: {:e}", rel(&g1, &g0));
            let (h0, h1): (Vec<f64>, Vec<f64>) = (h0.concat(), h1.concat());
            assert!(rel(&h1, &h0) <= 1e-10, "H: {:e}", rel(&h1, &h0));
            // And not trivially: the value is far from zero and the Hessian non-zero.
            assert!(f0 > 0.0 && h0.iter().any(|v| v.abs() > 0.0));
        }
    }
}

/// Algorithm 1 from the snapshot form against the covariance form on seeded trials: the same
/// objective up to rounding, so the converged estimates have the same `J(η)` (to 1e-13
/// relative) and differ within the stopping slack or within what rounding leaves undetermined,
/// whichever is larger. The stopping slack is twice the stopping tolerances (2e-8 relative in
/// range, 2e-9 rad), as for the linear fully digital refinement (docs/decisions.md entry 68).
/// The rounding limit matters in range here: this 8 mm × 2 mm aperture at 0.6 m has a per-user
/// curvature `|∂²f/∂d²|` of a few hundredths of `f` per m², so rounding of `f` at `ε = 1e-15`
/// relative (a few ulps of its sums) leaves the maximiser undetermined over
/// `√(2εf/|∂²f/∂d²|)`, 2.4e-7 to 3.8e-7 m at these estimates (4e-7 to 5e-7 relative, 20 times
/// the slack): two Newton paths of equal merit may stop anywhere in it (measured: 8.7e-8 m).
/// The bound per coordinate is the slack plus 4 such widths, each from the analytic Hessian at
/// the estimate.
#[test]
fn snapshot_form_moves_estimates_within_the_stopping_slack() {
    let (sc, q) = scenario(25.0);
    let region = PlanarRegion::default_for(sc.ura(), sc.band());
    let mut loc = PlanarLocalizer::new(sc.ura(), &q, ApParams::default()).unwrap();
    let mut ev = PlanarLikelihood::new();
    let mut worst: f64 = 0.0;
    for t in 0..3 {
        let y = synthesize_planar_snapshots(&sc, &q, &mut trial_rng(11, t));
        let cov = Observation::from_snapshots(&y);
        let (a, ia) = loc.localize(sc.ura(), &q, &cov, 2, &region).unwrap();
        let (b, ib) =
            loc.localize(sc.ura(), &q, &Observation::from_snapshots_keeping(&y), 2, &region).unwrap();
        let dj = (ia.log_likelihood - ib.log_likelihood).abs() / ia.log_likelihood.abs();
        assert!(dj <= 1e-13, "trial {t}: J differs by {dj:e} relative");
        for k in 0..2 {
            let others: Vec<Spherical> =
                a.iter().enumerate().filter(|(j, _)| *j != k).map(|(_, p)| *p).collect();
            let proj = planar_projector(sc.ura(), &q, &others).unwrap();
            let (f, _, h) = ev.value_grad_hess(sc.ura(), &q, &cov, a[k], &proj);
            let width = |i: usize| (2.0 * 1e-15 * f / h[i][i].abs()).sqrt();
            let (ea, eb) = (a[k], b[k]);
            let moved = [
                (ea.range_m - eb.range_m).abs() / (2e-8 * ea.range_m + 4.0 * width(0)),
                (ea.azimuth_rad - eb.azimuth_rad).abs() / (2e-9 + 4.0 * width(1)),
                (ea.elevation_rad - eb.elevation_rad).abs() / (2e-9 + 4.0 * width(2)),
            ];
            println!("trial {t}, user {k}: moved {moved:.3?} of the bound (range width {:.2e} m)", width(0));
            worst = moved.iter().fold(worst, |w, &v| w.max(v));
        }
        // The estimates are the users (not two equal wrong points): within 0.1 m, a gross-error
        // check (the range spread of this 8 mm × 2 mm aperture at 0.6 m is centimetres).
        for (e, u) in match_users_planar(sc.users(), &a).iter().zip(sc.users()) {
            assert!(e.to_cartesian().distance_m(u.to_cartesian()) < 0.1, "trial {t}: {e:?} vs {u:?}");
        }
    }
    assert!(worst <= 1.0, "an estimate moved {worst:.3} of its bound");
}
