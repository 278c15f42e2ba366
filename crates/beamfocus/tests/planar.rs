//! beamfocus on a planar array (docs/model.md §8, §10): every point objective with three
//! parameters per user against the independent planar FIM of fim-crb (and a dense paper
//! objective), analytic gradients against central differences, `rows = 1` equal to the linear
//! context bit for bit, and a design that never gets worse.

#![allow(non_snake_case)]

use beamfocus::{DesignContext, DesignOptions, Objective, default_starts, design_best_of};
use fim_crb::{Bound, PilotModel, PlanarFimWorkspace};
use hybrid_array::{AnalogConfig, Combiner, Partition};
use nf_channel::planar::planar_steering_spherical_derivatives;
use nf_channel::signal::noise_variances;
use nf_channel::{Band, PlanarGeometry, Polar, Snr, Spherical, Ula, Ura};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// An 8 × 4 URA (`N = 32`, 0.5 mm), 4 chains of 4 TTDs of 2 elements, 4 subcarriers, two users
/// off the array's plane and in its near field.
struct Case {
    ura: Ura,
    band: Band,
    part: Partition,
    t_max: f64,
    users: Vec<Spherical>,
    nv: Vec<f64>,
    snapshots: usize,
}

impl Case {
    fn small() -> Self {
        let ura = Ura::new(8, 4, 0.5e-3, 0.5e-3).unwrap();
        let band = Band::new(300e9, 30e9, 4).unwrap();
        let users = vec![Spherical::new(0.05, 0.3, 0.2), Spherical::new(0.08, -0.25, -0.15)];
        let polar: Vec<Polar> = users.iter().map(|u| u.azimuthal()).collect();
        let nv = noise_variances(&band.frequencies_hz(), &polar, Snr::from_db(0.0).unwrap());
        Self { ura, band, part: Partition::new(32, 4, 4).unwrap(), t_max: 5e-9, users, nv, snapshots: 16 }
    }

    fn ctx(&self) -> DesignContext {
        DesignContext::new_planar(
            &self.ura,
            &self.band,
            self.part,
            self.t_max,
            &self.users,
            &self.nv,
            self.snapshots,
        )
        .unwrap()
    }

    fn random(&self, seed: u64) -> AnalogConfig {
        AnalogConfig::random(self.part, self.t_max, &mut ChaCha8Rng::seed_from_u64(seed)).unwrap()
    }
}

/// The reference from fim-crb's planar FIM (the fused-kernel FIM with 3 parameters per user and
/// the `G C_η Gᵀ` Cartesian CRB, an independent implementation).
fn reference(case: &Case, objective: Objective, a: &AnalogConfig) -> f64 {
    let bound = if objective.is_conditional() { Bound::Conditional } else { Bound::KnownPilot };
    let comb = Combiner::new(a, &case.band);
    let f = PlanarFimWorkspace::new()
        .fim(
            &case.ura,
            &comb,
            &case.users,
            &case.nv,
            bound,
            PilotModel::Expected { snapshots: case.snapshots },
        )
        .unwrap();
    assert_eq!(f.params_per_user(), 3);
    match objective {
        Objective::TraceKnown | Objective::TraceConditional => {
            let fe = f.cartesian();
            (0..fe.nrows()).map(|i| fe[(i, i)]).sum()
        }
        Objective::PebKnown | Objective::PebConditional => f.peb().unwrap().total_m,
        _ => unreachable!(),
    }
}

/// The paper objective in 3-D, `Σ_m ‖Q_m (D_m + B_m + E_m)‖_F²`, from dense `Q_m` and the
/// spherical steering derivatives of nf-channel.
fn paper_dense(case: &Case, a: &AnalogConfig) -> f64 {
    let comb = Combiner::new(a, &case.band);
    let mut v = 0.0;
    for (m, f) in case.band.frequencies_hz().into_iter().enumerate() {
        let Q = comb.to_dense(m);
        for &u in &case.users {
            let [_, d, t, p] = planar_steering_spherical_derivatives(&PlanarGeometry::new(&case.ura, u), f);
            let y = &Q * (d + t + p);
            v += (0..y.nrows()).map(|i| y[i].norm_sqr()).sum::<f64>();
        }
    }
    v
}

/// Both sides are f64 evaluations of the same expected FIM through different code; the traces
/// and the KnownPilot PEB agree to rounding (1e-9 relative, as the linear test). The planar
/// Conditional PEB of fim-crb inverts the equilibrated 6×6 polar FIM, ours each user's 3×3 block
/// (the expected FIM is block diagonal over users) with the Conditional FIM itself computed to
/// ~1e-9 relative (docs/model.md §7, §10): 1e-8 relative.
#[test]
fn planar_objectives_match_independent_fim() {
    let case = Case::small();
    let ctx = case.ctx();
    assert_eq!(ctx.params_per_user(), 3);
    for seed in 0..3 {
        let a = case.random(seed);
        for obj in [
            Objective::TraceKnown,
            Objective::TraceConditional,
            Objective::PebKnown,
            Objective::PebConditional,
        ] {
            let (ours, refv) = (ctx.value(obj, &a).unwrap(), reference(&case, obj, &a));
            let tol = if obj == Objective::PebConditional { 1e-8 } else { 1e-9 };
            assert!(((ours - refv) / refv).abs() < tol, "{obj}: {ours} vs {refv}");
        }
        let (ours, dense) = (ctx.value(Objective::Paper, &a).unwrap(), paper_dense(&case, &a));
        // Same sums in a different order: 1e-12 relative.
        assert!(((ours - dense) / dense).abs() < 1e-12, "paper: {ours} vs {dense}");
    }
}

/// Central differences along random directions in the phases and the delays, with the steps and
/// tolerances of tests/objectives.rs (2e-6 of the derivative plus a rounding allowance of
/// `1e-12 |f| / h`: truncation `h² f'''/6 ~ 1e-11` relative at `h = 1e-5` rad). Prints the largest
/// relative error of each objective.
#[test]
fn planar_gradients_match_central_differences() {
    let case = Case::small();
    let ctx = case.ctx();
    let f_max = case.band.frequencies_hz().into_iter().fold(0.0, f64::max);
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    for obj in Objective::ALL {
        let mut worst = 0.0f64;
        for seed in 0..3 {
            let base = case.random(seed);
            let delays: Vec<f64> = base.delays_s().iter().map(|t| 1e-10 + 0.9 * t).collect();
            let a = base.with_delays(delays).unwrap();
            let g = ctx.gradient(obj, &a).unwrap();
            assert!((g.value - ctx.value(obj, &a).unwrap()).abs() <= 1e-14 * g.value.abs());
            let v: Vec<f64> = (0..a.phases_rad().len()).map(|_| rng.random_range(-1.0..1.0)).collect();
            let h = 1e-5;
            let shift = |s: f64| {
                let p: Vec<f64> = a.phases_rad().iter().zip(&v).map(|(p, d)| p + s * d).collect();
                ctx.value(obj, &a.with_phases(p).unwrap()).unwrap()
            };
            let fd = (shift(h) - shift(-h)) / (2.0 * h);
            let an: f64 = g.phases.iter().zip(&v).map(|(g, d)| g * d).sum();
            let tol = 2e-6 * an.abs().max(fd.abs()) + 1e-12 * g.value.abs() / h;
            assert!((fd - an).abs() <= tol, "{obj} phases: fd {fd:e} vs analytic {an:e}");
            worst = worst.max((fd - an).abs() / an.abs().max(fd.abs()));
            let w: Vec<f64> = (0..a.delays_s().len()).map(|_| rng.random_range(-1.0..1.0)).collect();
            let ht = 1e-5 / (std::f64::consts::TAU * f_max);
            let shift_t = |s: f64| {
                let t: Vec<f64> = a.delays_s().iter().zip(&w).map(|(t, d)| t + s * d).collect();
                ctx.value(obj, &a.with_delays(t).unwrap()).unwrap()
            };
            let fd = (shift_t(ht) - shift_t(-ht)) / (2.0 * ht);
            let an: f64 = g.delays.iter().zip(&w).map(|(g, d)| g * d).sum();
            let tol = 2e-6 * an.abs().max(fd.abs()) + 1e-12 * g.value.abs() / ht;
            assert!((fd - an).abs() <= tol, "{obj} delays: fd {fd:e} vs analytic {an:e}");
            worst = worst.max((fd - an).abs() / an.abs().max(fd.abs()));
        }
        println!("{obj}: largest relative central-difference error {worst:.2e}");
    }
}

/// The elevation is what a planar objective adds: the same users and array without the `φ`
/// parameter (the PEB of `(d, θ)` alone) is smaller, and the gradient is not the 2-D one.
#[test]
fn planar_peb_counts_the_elevation() {
    let case = Case::small();
    let ctx = case.ctx();
    let a = case.random(1);
    let comb = Combiner::new(&a, &case.band);
    let two = PlanarFimWorkspace::new()
        .fim_general(
            &case.ura,
            &comb,
            &case.users,
            &case.nv,
            Bound::KnownPilot,
            PilotModel::Expected { snapshots: case.snapshots },
            2,
        )
        .unwrap();
    let p3 = ctx.value(Objective::PebKnown, &a).unwrap();
    let p2 = two.peb().unwrap().total_m;
    assert!(p3 > p2, "3-D PEB {p3} vs (d, θ) only {p2}");
}

/// With `rows = 1` a planar context is the linear one, to the last bit: every objective's value
/// and gradient (docs/model.md §10).
#[test]
fn one_row_is_the_linear_context_bit_for_bit() {
    let ula = Ula::new(32, 0.5e-3).unwrap();
    let band = Band::new(300e9, 30e9, 4).unwrap();
    let polar = vec![Polar::new(0.6, 0.3), Polar::new(0.8, -0.25)];
    let sph: Vec<Spherical> = polar.iter().map(|&p| Spherical::from_polar(p)).collect();
    let nv = noise_variances(&band.frequencies_hz(), &polar, Snr::from_db(0.0).unwrap());
    let part = Partition::new(32, 4, 4).unwrap();
    let lin = DesignContext::new(&ula, &band, part, 5e-9, &polar, &nv, 16).unwrap();
    let one = DesignContext::new_planar(&Ura::from_ula(&ula), &band, part, 5e-9, &sph, &nv, 16).unwrap();
    assert_eq!(one.params_per_user(), 2);
    assert!(one.ura().is_none());
    let a = AnalogConfig::random(part, 5e-9, &mut ChaCha8Rng::seed_from_u64(3)).unwrap();
    for obj in Objective::ALL {
        assert_eq!(lin.gradient(obj, &a).unwrap(), one.gradient(obj, &a).unwrap(), "{obj}");
    }
    // Non-zero elevation with one row is an error, not a silent 2-D design.
    let tilted = [Spherical::new(0.6, 0.3, 0.1)];
    assert!(DesignContext::new_planar(&Ura::from_ula(&ula), &band, part, 5e-9, &tilted, &nv, 16).is_err());
}

/// A planar Conditional-PEB design from the 3-D foci never gets worse and improves on them.
#[test]
fn planar_design_improves_and_never_gets_worse() {
    let case = Case::small();
    let ctx = case.ctx();
    let obj = Objective::PebConditional;
    let starts = default_starts(&case.ura.row(), &ctx, obj).unwrap();
    assert_eq!(starts.len(), 3);
    let best_start = starts.iter().map(|s| ctx.value(obj, s).unwrap()).fold(f64::INFINITY, f64::min);
    let opts = DesignOptions { max_alternations: 4, ..Default::default() };
    let d = design_best_of(&ctx, obj, &opts, &starts).unwrap();
    assert!(d.info.values.windows(2).all(|w| w[1] <= w[0]), "{:?}", d.info.values);
    let v = ctx.value(obj, &d.analog).unwrap();
    assert!(v < best_start, "designed {v} m vs best start {best_start} m");
}

/// The 3-D `prior(σ)` draw: reproducible for a seed, every position valid, the errors in x, y
/// and z all nonzero, and with one row exactly the linear draw (`==`).
#[test]
fn planar_perturbation_is_3d_reproducible_and_linear_on_one_row() {
    use beamfocus::{perturb_positions, perturb_positions_planar};
    let c = Case::small();
    let draw = |seed| {
        perturb_positions_planar(&c.ura, &c.users, 0.005, &mut ChaCha8Rng::seed_from_u64(seed)).unwrap()
    };
    let (a, b) = (draw(3), draw(3));
    assert_eq!(a, b);
    assert_ne!(a, draw(4));
    for (k, (p, u)) in a.iter().zip(&c.users).enumerate() {
        p.validate(k, &c.ura).unwrap();
        let (p, u) = (p.to_cartesian(), u.to_cartesian());
        for e in [p.x_m - u.x_m, p.y_m - u.y_m, p.z_m - u.z_m] {
            assert!(e != 0.0 && e.abs() < 0.05, "error {e} m for sigma 5 mm");
        }
    }
    assert!(perturb_positions_planar(&c.ura, &c.users, f64::NAN, &mut ChaCha8Rng::seed_from_u64(1)).is_err());
    let row = Ura::new(32, 1, 0.5e-3, 0.5e-3).unwrap();
    let polar = vec![Polar::new(0.6, 0.3), Polar::new(0.8, -0.25)];
    let sph: Vec<Spherical> = polar.iter().map(|&p| Spherical::from_polar(p)).collect();
    let lin = perturb_positions(&row.row(), &polar, 0.03, &mut ChaCha8Rng::seed_from_u64(9)).unwrap();
    let pl = perturb_positions_planar(&row, &sph, 0.03, &mut ChaCha8Rng::seed_from_u64(9)).unwrap();
    assert_eq!(pl, lin.into_iter().map(Spherical::from_polar).collect::<Vec<_>>());
}
