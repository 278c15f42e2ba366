//! The robust objectives (docs/model.md §8 ("Designs for uncertain positions")): values against independent computations,
//! analytic gradients against central differences, the design never getting worse.

use beamfocus::{
    DesignContext, DesignError, DesignOptions, Objective, PlanarPositionPrior, PositionPrior, RobustContext,
    design_robust,
};
use fim_crb::{Bound, expected_fim};
use hybrid_array::{AnalogConfig, Combiner, Partition};
use nf_channel::signal::noise_variances;
use nf_channel::{Band, Polar, Scenario, Snr, Spherical, Ula, Ura};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// N = 32, 4 chains of 4 TTDs of 2 elements, 4 subcarriers (as tests/objectives.rs).
struct Small {
    ula: Ula,
    band: Band,
    part: Partition,
    users: Vec<Polar>,
    nv: Vec<f64>,
}

const T_MAX: f64 = 5e-9;

fn small() -> Small {
    let ula = Ula::new(32, 0.5e-3).unwrap();
    let band = Band::new(300e9, 30e9, 4).unwrap();
    let users = vec![Polar::new(0.6, 0.3), Polar::new(0.8, -0.25)];
    let nv = noise_variances(&band.frequencies_hz(), &users, Snr::from_db(0.0).unwrap());
    Small { ula, band, part: Partition::new(32, 4, 4).unwrap(), users, nv }
}

fn robust(c: &Small, sigma: f64, count: usize, obj: Objective) -> RobustContext {
    let prior = PositionPrior::isotropic(c.users.clone(), sigma).unwrap();
    RobustContext::new(&c.ula, &c.band, c.part, T_MAX, &prior, count, &c.nv, 16, obj).unwrap()
}

fn random(c: &Small, seed: u64) -> AnalogConfig {
    let a = AnalogConfig::random(c.part, T_MAX, &mut ChaCha8Rng::seed_from_u64(seed)).unwrap();
    let delays: Vec<f64> = a.delays_s().iter().map(|t| 1e-10 + 0.9 * t).collect();
    a.with_delays(delays).unwrap()
}

/// Analytic gradients of all six robust objectives against central differences along random
/// directions (phases: step 1e-5 rad; delays: 1e-5 rad of the highest subcarrier's phase).
/// Tolerance as tests/objectives.rs: 2e-6 relative (the truncation error of the central
/// difference, `h²·f'''/6`, is ~1e-10 relative at these steps; the rest is rounding,
/// `1e-12·|f|/h`). A NaN fails the comparison.
#[test]
fn robust_gradients_match_central_differences() {
    let c = small();
    let f_max = c.band.frequencies_hz().into_iter().fold(0.0, f64::max);
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    for obj in Objective::ROBUST {
        let ctx = robust(&c, 0.03, 8, obj);
        for seed in 0..2 {
            let a = random(&c, seed);
            let g = ctx.gradient(&a).unwrap();
            let v0 = ctx.value(&a).unwrap();
            assert!(g.value.is_finite() && (g.value - v0).abs() <= 1e-14 * v0.abs(), "{obj}");
            let v: Vec<f64> = (0..a.phases_rad().len()).map(|_| rng.random_range(-1.0..1.0)).collect();
            let h = 1e-5;
            let shift = |s: f64| {
                let p: Vec<f64> = a.phases_rad().iter().zip(&v).map(|(p, d)| p + s * d).collect();
                ctx.value(&a.with_phases(p).unwrap()).unwrap()
            };
            let fd = (shift(h) - shift(-h)) / (2.0 * h);
            let an: f64 = g.phases.iter().zip(&v).map(|(g, d)| g * d).sum();
            let tol = 2e-6 * an.abs().max(fd.abs()) + 1e-12 * v0.abs() / h;
            assert!((fd - an).abs() <= tol, "{obj} phases: fd {fd:e} vs analytic {an:e}");
            let w: Vec<f64> = (0..a.delays_s().len()).map(|_| rng.random_range(-1.0..1.0)).collect();
            let ht = 1e-5 / (std::f64::consts::TAU * f_max);
            let shift_t = |s: f64| {
                let t: Vec<f64> = a.delays_s().iter().zip(&w).map(|(t, d)| t + s * d).collect();
                ctx.value(&a.with_delays(t).unwrap()).unwrap()
            };
            let fd = (shift_t(ht) - shift_t(-ht)) / (2.0 * ht);
            let an: f64 = g.delays.iter().zip(&w).map(|(g, d)| g * d).sum();
            let tol = 2e-6 * an.abs().max(fd.abs()) + 1e-12 * v0.abs() / ht;
            assert!((fd - an).abs() <= tol, "{obj} delays: fd {fd:e} vs analytic {an:e}");
        }
    }
}

/// Values against independent computations: the mean and the largest of the point PEB objective
/// over the sample contexts (the point objective's own polar formula), and the PEB of the
/// expected Cartesian FIM built by fim-crb's fused kernel at each sample (its `cartesian()`
/// FIM, a different code path from the design context). Tolerances: 1e-10 relative for the
/// mean and the largest (the Cartesian route `tr (JᵀFJ)⁻¹` and the point objective's polar
/// `tr F⁻¹ diag(1, d²)` round differently in 2×2 inverses of condition ~1e3–1e4 here: observed
/// 1.1e-12; any formula error, a wrong Jacobian or weight, is ≥ 1e-3), 1e-9 for the expected FIM
/// (the fused kernel and the design context agree to 1e-9, docs/design.md).
#[test]
fn robust_values_match_independent_computations() {
    let c = small();
    let a = random(&c, 4);
    for design_bound in [beamfocus::DesignBound::KnownPilot, beamfocus::DesignBound::Conditional] {
        let bound = design_bound.bound();
        let point = if bound == Bound::KnownPilot { Objective::PebKnown } else { Objective::PebConditional };
        let mean = robust(&c, 0.03, 8, Objective::RobustMeanPeb(design_bound));
        let pebs: Vec<f64> = mean.samples().iter().map(|s| s.value(point, &a).unwrap()).collect();
        assert_eq!(pebs.len(), 8);
        let want = pebs.iter().sum::<f64>() / 8.0;
        let got = mean.value(&a).unwrap();
        assert!((got - want).abs() <= 1e-10 * want, "{bound:?} mean: {got} vs {want}");
        let worst = robust(&c, 0.03, 8, Objective::RobustWorstPeb(design_bound));
        let want = pebs.iter().copied().fold(0.0, f64::max);
        assert!((worst.value(&a).unwrap() - want).abs() <= 1e-10 * want);
        // Expected FIM through fim-crb.
        let efim = robust(&c, 0.03, 8, Objective::RobustPeb(design_bound));
        let comb = Combiner::new(&a, &c.band);
        let mut e = [[[0.0f64; 2]; 2]; 2];
        for s in efim.samples() {
            let sc =
                Scenario::new(c.ula, c.band, s.users().to_vec(), 16, Snr::from_db(0.0).unwrap()).unwrap();
            // The design uses the noise of the prior's means for every sample: rescale fim-crb's
            // (which uses the sample's own users) by σ²_sample/σ²_design per subcarrier — equal
            // on every subcarrier for this band up to the path loss ratio, so check it is flat.
            let nv_s = sc.noise_variances();
            let ratio: Vec<f64> = nv_s.iter().zip(&c.nv).map(|(a, b)| a / b).collect();
            assert!(ratio.iter().all(|r| (r / ratio[0] - 1.0).abs() < 1e-12), "flat noise ratio");
            let f = expected_fim(&sc, &comb, bound).unwrap().cartesian();
            for k in 0..2 {
                for i in 0..2 {
                    for j in 0..2 {
                        e[k][i][j] += ratio[0] * f[(2 * i + k, 2 * j + k)] / 8.0; // [x.., y..] ordering
                    }
                }
            }
        }
        let p2: f64 = e
            .iter()
            .map(|m| {
                let det = m[0][0] * m[1][1] - m[0][1] * m[1][0];
                (m[0][0] + m[1][1]) / det
            })
            .sum();
        let got = efim.value(&a).unwrap();
        assert!((got - p2.sqrt()).abs() <= 1e-9 * got, "{bound:?} expected FIM: {got} vs {}", p2.sqrt());
    }
}

/// A point prior (σ = 0) is one sample, and every robust objective equals the point PEB there
/// (to 1e-10 relative: the Cartesian route `tr (JᵀFJ)⁻¹` vs the polar `tr F⁻¹ diag(1, d²)`, as
/// above).
#[test]
fn a_point_prior_gives_the_point_objective() {
    let c = small();
    let a = random(&c, 9);
    let point_ctx = DesignContext::new(&c.ula, &c.band, c.part, T_MAX, &c.users, &c.nv, 16).unwrap();
    for obj in Objective::ROBUST {
        let r = robust(&c, 0.0, 16, obj);
        assert_eq!(r.samples().len(), 1);
        let want = point_ctx.value(obj.per_sample(), &a).unwrap();
        let got = r.value(&a).unwrap();
        assert!((got - want).abs() <= 1e-10 * want, "{obj}: {got} vs {want}");
    }
}

/// A point context refuses a robust objective with a typed error; a robust design never gets
/// worse and its result's value is what it reports.
#[test]
fn robust_design_is_monotone_and_typed() {
    let c = small();
    let point_ctx = DesignContext::new(&c.ula, &c.band, c.part, T_MAX, &c.users, &c.nv, 16).unwrap();
    let obj = Objective::RobustPeb(beamfocus::DesignBound::Conditional);
    let a = random(&c, 2);
    assert!(matches!(point_ctx.value(obj, &a), Err(DesignError::NeedsPrior { .. })));
    let ctx = robust(&c, 0.03, 8, obj);
    let opts = DesignOptions { max_alternations: 4, ps_iterations: 40, ..Default::default() };
    let d = design_robust(&ctx, &opts, &a).unwrap();
    assert!(d.info.values.iter().all(|v| v.is_finite()));
    assert!(d.info.values.windows(2).all(|w| w[1] <= w[0]), "{:?}", d.info.values);
    assert!(d.info.value() < 0.9 * d.info.values[0], "the design improves a random start");
    let v = ctx.value(&d.analog).unwrap();
    assert!((v - d.info.value()).abs() <= 1e-9 * v, "{v} vs {}", d.info.value());
    let grad = DesignOptions { ttd_update: beamfocus::TtdUpdate::Gradient, ..Default::default() };
    assert!(matches!(design_robust(&ctx, &grad, &a), Err(DesignError::Unsupported { .. })));
}

/// A robust design stops on `robust_rel_tol`, not on the point designs' `rel_tol`: every round
/// but the last gains more than that fraction of the loss, the last no more; `rel_tol` does not
/// enter. A non-finite or negative `robust_rel_tol` is a typed error.
#[test]
fn robust_design_stops_on_its_own_tolerance() {
    let c = small();
    let obj = Objective::RobustMeanPeb(beamfocus::DesignBound::Conditional);
    let ctx = robust(&c, 0.03, 8, obj);
    let a = random(&c, 3);
    let tol = 1e-3;
    for rel_tol in [0.0, 0.5] {
        let opts = DesignOptions { robust_rel_tol: tol, rel_tol, ps_iterations: 40, ..Default::default() };
        let d = design_robust(&ctx, &opts, &a).unwrap();
        assert!(d.info.converged, "{:?}", d.info.values);
        let gains: Vec<f64> = d.info.values.windows(2).map(|w| (w[0] - w[1]) / w[0].abs()).collect();
        let (last, earlier) = gains.split_last().unwrap();
        assert!(*last <= tol, "last gain {last:e}");
        assert!(earlier.iter().all(|g| *g > tol), "{gains:?}");
        assert!(gains.len() >= 2, "a random start needs more than one round: {gains:?}");
    }
    for bad in [f64::NAN, -1e-3, f64::INFINITY] {
        let opts = DesignOptions { robust_rel_tol: bad, ..Default::default() };
        assert!(matches!(
            design_robust(&ctx, &opts, &a),
            Err(DesignError::InvalidParameter { name: "robust_rel_tol", .. })
        ));
    }
}

/// An 8 × 4 URA (`N = 32`, 0.5 mm; as tests/planar.rs), the partition and band of [`small`], two
/// users off the array's plane in its near field.
struct Planar {
    ura: Ura,
    band: Band,
    part: Partition,
    users: Vec<Spherical>,
    nv: Vec<f64>,
}

fn planar() -> Planar {
    let ura = Ura::new(8, 4, 0.5e-3, 0.5e-3).unwrap();
    let band = Band::new(300e9, 30e9, 4).unwrap();
    let users = vec![Spherical::new(0.05, 0.3, 0.2), Spherical::new(0.08, -0.25, -0.15)];
    let polar: Vec<Polar> = users.iter().map(|u| u.azimuthal()).collect();
    let nv = noise_variances(&band.frequencies_hz(), &polar, Snr::from_db(0.0).unwrap());
    Planar { ura, band, part: Partition::new(32, 4, 4).unwrap(), users, nv }
}

fn robust_planar(c: &Planar, sigma: f64, count: usize, obj: Objective) -> RobustContext {
    let prior = PlanarPositionPrior::isotropic(c.users.clone(), sigma).unwrap();
    RobustContext::new_planar(&c.ura, &c.band, c.part, T_MAX, &prior, count, &c.nv, 16, obj).unwrap()
}

fn random_planar(c: &Planar, seed: u64) -> AnalogConfig {
    let a = AnalogConfig::random(c.part, T_MAX, &mut ChaCha8Rng::seed_from_u64(seed)).unwrap();
    let delays: Vec<f64> = a.delays_s().iter().map(|t| 1e-10 + 0.9 * t).collect();
    a.with_delays(delays).unwrap()
}

/// On a planar array (three parameters per user, a 3-D prior with σ = 3 mm around users 5–8 cm
/// away): analytic gradients of all six robust objectives against central differences, with the
/// steps and the tolerance of [`robust_gradients_match_central_differences`] (same reasoning:
/// truncation ~1e-10 relative, rounding `1e-12·|f|/h`).
#[test]
fn planar_robust_gradients_match_central_differences() {
    let c = planar();
    let f_max = c.band.frequencies_hz().into_iter().fold(0.0, f64::max);
    let mut rng = ChaCha8Rng::seed_from_u64(23);
    for obj in Objective::ROBUST {
        let ctx = robust_planar(&c, 0.003, 8, obj);
        assert_eq!(ctx.samples().len(), 8);
        assert!(ctx.samples().iter().all(|s| s.params_per_user() == 3));
        for seed in 0..2 {
            let a = random_planar(&c, seed);
            let g = ctx.gradient(&a).unwrap();
            let v0 = ctx.value(&a).unwrap();
            assert!(g.value.is_finite() && (g.value - v0).abs() <= 1e-14 * v0.abs(), "{obj}");
            let v: Vec<f64> = (0..a.phases_rad().len()).map(|_| rng.random_range(-1.0..1.0)).collect();
            let h = 1e-5;
            let shift = |s: f64| {
                let p: Vec<f64> = a.phases_rad().iter().zip(&v).map(|(p, d)| p + s * d).collect();
                ctx.value(&a.with_phases(p).unwrap()).unwrap()
            };
            let fd = (shift(h) - shift(-h)) / (2.0 * h);
            let an: f64 = g.phases.iter().zip(&v).map(|(g, d)| g * d).sum();
            let tol = 2e-6 * an.abs().max(fd.abs()) + 1e-12 * v0.abs() / h;
            assert!((fd - an).abs() <= tol, "{obj} phases: fd {fd:e} vs analytic {an:e}");
            let w: Vec<f64> = (0..a.delays_s().len()).map(|_| rng.random_range(-1.0..1.0)).collect();
            let ht = 1e-5 / (std::f64::consts::TAU * f_max);
            let shift_t = |s: f64| {
                let t: Vec<f64> = a.delays_s().iter().zip(&w).map(|(t, d)| t + s * d).collect();
                ctx.value(&a.with_delays(t).unwrap()).unwrap()
            };
            let fd = (shift_t(ht) - shift_t(-ht)) / (2.0 * ht);
            let an: f64 = g.delays.iter().zip(&w).map(|(g, d)| g * d).sum();
            let tol = 2e-6 * an.abs().max(fd.abs()) + 1e-12 * v0.abs() / ht;
            assert!((fd - an).abs() <= tol, "{obj} delays: fd {fd:e} vs analytic {an:e}");
        }
    }
}

/// On a planar array the mean and the largest robust PEB are the mean and the largest of the
/// point PEB objective of the sample contexts (an independent route: the polar 3×3
/// `tr F⁻¹ diag(1, d² cos²φ, d²)` of the point objective vs the Cartesian `tr (JᵀFJ)⁻¹`; 1e-9
/// relative: the two round differently in 3×3 inverses of condition up to ~1e5 here, any
/// formula error — a wrong Jacobian entry or weight — is ≥ 1e-3), and a point prior (σ = 0)
/// gives the point PEB for all six (same tolerance).
#[test]
fn planar_robust_values_match_the_point_objective() {
    let c = planar();
    let a = random_planar(&c, 4);
    for design_bound in [beamfocus::DesignBound::KnownPilot, beamfocus::DesignBound::Conditional] {
        let point = Objective::RobustPeb(design_bound).per_sample();
        let mean = robust_planar(&c, 0.003, 8, Objective::RobustMeanPeb(design_bound));
        let pebs: Vec<f64> = mean.samples().iter().map(|s| s.value(point, &a).unwrap()).collect();
        let want = pebs.iter().sum::<f64>() / pebs.len() as f64;
        let got = mean.value(&a).unwrap();
        assert!((got - want).abs() <= 1e-9 * want, "{design_bound:?} mean: {got} vs {want}");
        let worst = robust_planar(&c, 0.003, 8, Objective::RobustWorstPeb(design_bound));
        let want = pebs.iter().copied().fold(0.0, f64::max);
        let got = worst.value(&a).unwrap();
        assert!((got - want).abs() <= 1e-9 * want, "{design_bound:?} worst: {got} vs {want}");
        // The prior-expected FIM's PEB is at most the mean PEB (Jensen: tr E⁻¹ is convex).
        let efim = robust_planar(&c, 0.003, 8, Objective::RobustPeb(design_bound));
        assert!(efim.value(&a).unwrap() <= mean.value(&a).unwrap() * (1.0 + 1e-12));
    }
    let point_ctx = DesignContext::new_planar(&c.ura, &c.band, c.part, T_MAX, &c.users, &c.nv, 16).unwrap();
    for obj in Objective::ROBUST {
        let r = robust_planar(&c, 0.0, 16, obj);
        assert_eq!(r.samples().len(), 1);
        let want = point_ctx.value(obj.per_sample(), &a).unwrap();
        let got = r.value(&a).unwrap();
        assert!((got - want).abs() <= 1e-9 * want, "{obj}: {got} vs {want}");
    }
}

/// `rows = 1`: the planar robust context with a 3-D prior of `φ = 0` means is the linear one
/// with the 2-D prior of the same σ, to the last bit (values and gradients `==`).
#[test]
fn planar_robust_with_one_row_is_the_linear_context_bit_for_bit() {
    let c = small();
    let row = Ura::new(32, 1, 0.5e-3, 0.5e-3).unwrap();
    let users3: Vec<Spherical> = c.users.iter().map(|&u| Spherical::from_polar(u)).collect();
    let prior3 = PlanarPositionPrior::isotropic(users3, 0.03).unwrap();
    let a = random(&c, 5);
    for obj in Objective::ROBUST {
        let lin = robust(&c, 0.03, 8, obj);
        let pl = RobustContext::new_planar(&row, &c.band, c.part, T_MAX, &prior3, 8, &c.nv, 16, obj).unwrap();
        assert_eq!(pl.value(&a).unwrap(), lin.value(&a).unwrap(), "{obj}");
        let (gp, gl) = (pl.gradient(&a).unwrap(), lin.gradient(&a).unwrap());
        assert_eq!(gp.value, gl.value);
        assert_eq!(gp.phases, gl.phases, "{obj}");
        assert_eq!(gp.delays, gl.delays, "{obj}");
    }
}

/// A robust design on a planar array never gets worse, improves a random start and reports the
/// value of its result.
#[test]
fn planar_robust_design_is_monotone() {
    let c = planar();
    let obj = Objective::RobustMeanPeb(beamfocus::DesignBound::Conditional);
    let ctx = robust_planar(&c, 0.003, 8, obj);
    let a = random_planar(&c, 2);
    let opts = DesignOptions { max_alternations: 3, ps_iterations: 30, ..Default::default() };
    let d = design_robust(&ctx, &opts, &a).unwrap();
    assert!(d.info.values.iter().all(|v| v.is_finite()));
    assert!(d.info.values.windows(2).all(|w| w[1] <= w[0]), "{:?}", d.info.values);
    assert!(d.info.value() < 0.9 * d.info.values[0], "the design improves a random start");
    let v = ctx.value(&d.analog).unwrap();
    assert!((v - d.info.value()).abs() <= 1e-9 * v, "{v} vs {}", d.info.value());
}
