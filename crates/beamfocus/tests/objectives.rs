//! Objective values against independent implementations, analytic gradients against finite
//! differences.

#![allow(non_snake_case)]

use beamfocus::{DesignContext, DesignError, Objective};
use faer::{Mat, c64};
use fim_crb::{Bound, FimWorkspace, PilotModel};
use hybrid_array::{AnalogConfig, Combiner, Partition};
use nf_channel::signal::noise_variances;
use nf_channel::steering::steering_polar_derivatives;
use nf_channel::{Band, Polar, Snr, Ula, UserGeometry};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

struct Case {
    ula: Ula,
    band: Band,
    part: Partition,
    t_max: f64,
    users: Vec<Polar>,
    nv: Vec<f64>,
    snapshots: usize,
}

impl Case {
    /// N = 32, 4 chains of 4 TTDs of 2 elements, 4 subcarriers, users close enough for the
    /// small aperture to be in the near field.
    fn small() -> Self {
        let ula = Ula::new(32, 0.5e-3).unwrap();
        let band = Band::new(300e9, 30e9, 4).unwrap();
        let users = vec![Polar::new(0.6, 0.3), Polar::new(0.8, -0.25)];
        let nv = noise_variances(&band.frequencies_hz(), &users, Snr::from_db(0.0).unwrap());
        Self { ula, band, part: Partition::new(32, 4, 4).unwrap(), t_max: 5e-9, users, nv, snapshots: 16 }
    }

    fn table_i() -> Self {
        let sc = nf_channel::Scenario::table_i();
        Self {
            ula: *sc.ula(),
            band: *sc.band(),
            part: Partition::new(256, 8, 16).unwrap(),
            t_max: 5e-9,
            users: sc.users().to_vec(),
            nv: sc.noise_variances(),
            snapshots: sc.snapshots(),
        }
    }

    fn ctx(&self) -> DesignContext {
        DesignContext::new(
            &self.ula,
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

/// The reference value from fim-crb (the fused-kernel FIM, an independent implementation).
fn reference(case: &Case, objective: Objective, a: &AnalogConfig) -> f64 {
    let bound = if objective.is_conditional() { Bound::Conditional } else { Bound::KnownPilot };
    let comb = Combiner::new(a, &case.band);
    let f = FimWorkspace::new()
        .fim(
            &case.ula,
            &comb,
            &case.users,
            &case.nv,
            bound,
            PilotModel::Expected { snapshots: case.snapshots },
        )
        .unwrap();
    match objective {
        Objective::TraceKnown | Objective::TraceConditional => {
            let fe = f.cartesian();
            (0..fe.nrows()).map(|i| fe[(i, i)]).sum()
        }
        Objective::PebKnown | Objective::PebConditional => f.peb().unwrap().total_m,
        _ => unreachable!("the paper's objective has its own oracle; the robust ones are in tests/robust.rs"),
    }
}

/// The paper objective from dense `Q_m` and the steering derivatives of nf-channel.
fn paper_dense(case: &Case, a: &AnalogConfig) -> f64 {
    let comb = Combiner::new(a, &case.band);
    let mut v = 0.0;
    for (m, f) in case.band.frequencies_hz().into_iter().enumerate() {
        let Q = comb.to_dense(m);
        for &u in &case.users {
            let [_, d, t] = steering_polar_derivatives(&UserGeometry::new(&case.ula, u), f);
            let y = &Q * (d + t);
            v += (0..y.nrows()).map(|i| y[i].norm_sqr()).sum::<f64>();
        }
    }
    v
}

/// Both the design context and fim-crb are f64 evaluations of the same expected FIM through
/// different code (per-element columns and sums here, the fused phasor recurrence there); docs/model.md §7
/// expects the Conditional FIM to 1e-9 relative, so the objectives must agree to that.
#[test]
fn objectives_match_independent_fim() {
    for case in [Case::small(), Case::table_i()] {
        let ctx = case.ctx();
        for seed in 0..3 {
            let a = case.random(seed);
            for obj in [
                Objective::TraceKnown,
                Objective::TraceConditional,
                Objective::PebKnown,
                Objective::PebConditional,
            ] {
                let (ours, refv) = (ctx.value(obj, &a).unwrap(), reference(&case, obj, &a));
                assert!(((ours - refv) / refv).abs() < 1e-9, "{obj}: {ours} vs {refv}");
            }
            let (ours, dense) = (ctx.value(Objective::Paper, &a).unwrap(), paper_dense(&case, &a));
            // Same sums in a different order: 1e-12 relative.
            assert!(((ours - dense) / dense).abs() < 1e-12, "paper: {ours} vs {dense}");
        }
    }
}

/// Central differences along random directions in the phases and in the delays.
///
/// Steps: `h = 1e-5` rad for the phases; `h = 1e-5 / (2π f_max)` s for the delays (the same phase
/// change at the highest subcarrier). Truncation error `h² f'''/6 ~ 1e-11` relative; rounding
/// `ε |f| / h ~ 1e-11 |f|/|f'|`; the delay phases `2π f t` (`~10⁴` rad) carry `~10⁻¹²` rad of
/// rounding, `~10⁻⁷` of the step. Tolerance: `2e-6` of the derivative's magnitude plus a
/// rounding allowance of `1e-12 |f| / h` (each evaluation good to 1e-12 relative).
#[test]
fn gradients_match_finite_differences() {
    let case = Case::small();
    let ctx = case.ctx();
    let freqs = case.band.frequencies_hz();
    // Checked first: the max fold below would drop a NaN.
    assert!(freqs.iter().all(|f| f.is_finite() && *f > 0.0), "subcarrier frequencies");
    let f_max = freqs.into_iter().fold(0.0, f64::max);
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    for seed in 0..3 {
        // Delays well inside [0, t_max] so that both sides of the difference are feasible.
        let base = case.random(seed);
        let delays: Vec<f64> = base.delays_s().iter().map(|t| 1e-10 + 0.9 * t).collect();
        let a = base.with_delays(delays).unwrap();
        for obj in Objective::ALL {
            let g = ctx.gradient(obj, &a).unwrap();
            assert!((g.value - ctx.value(obj, &a).unwrap()).abs() <= 1e-14 * g.value.abs());
            // Phases.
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
            // Delays.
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
        }
    }
}

/// The per-element gradient in isolation: each phase of one chain by central differences.
#[test]
fn phase_gradient_is_exact_per_element() {
    let case = Case::small();
    let ctx = case.ctx();
    let a = case.random(5);
    for obj in [Objective::Paper, Objective::PebConditional] {
        let g = ctx.gradient(obj, &a).unwrap();
        for n in [0, 7, 13, 31] {
            let h = 1e-5;
            let at = |s: f64| {
                let mut p = a.phases_rad().to_vec();
                p[n] += s;
                ctx.value(obj, &a.with_phases(p).unwrap()).unwrap()
            };
            let fd = (at(h) - at(-h)) / (2.0 * h);
            assert!(
                (fd - g.phases[n]).abs() <= 2e-6 * fd.abs().max(g.phases[n].abs()) + 1e-9 * g.value.abs()
            );
        }
    }
}

#[test]
fn invalid_inputs_are_typed_errors() {
    let case = Case::small();
    let three = vec![Polar::new(0.6, 0.3), Polar::new(0.8, -0.25), Polar::new(1.0, 0.0)];
    let four = [three.clone(), vec![Polar::new(1.2, 0.1)]].concat();
    let nv = noise_variances(&case.band.frequencies_hz(), &four, Snr::from_db(0.0).unwrap());
    let ctx = DesignContext::new(&case.ula, &case.band, case.part, 5e-9, &four, &nv, 4).unwrap();
    let a = case.random(0);
    assert!(matches!(
        ctx.value(Objective::PebConditional, &a),
        Err(DesignError::NotIdentifiable { users: 4, rf_chains: 4 })
    ));
    assert!(ctx.value(Objective::PebKnown, &a).is_ok());
    let bad = |r: Result<DesignContext, DesignError>| assert!(r.is_err());
    bad(DesignContext::new(&case.ula, &case.band, case.part, -1e-9, &case.users, &case.nv, 4));
    bad(DesignContext::new(&case.ula, &case.band, case.part, f64::NAN, &case.users, &case.nv, 4));
    bad(DesignContext::new(&case.ula, &case.band, case.part, 5e-9, &case.users, &case.nv[..2], 4));
    bad(DesignContext::new(&case.ula, &case.band, case.part, 5e-9, &case.users, &[0.0; 4], 4));
    bad(DesignContext::new(&case.ula, &case.band, case.part, 5e-9, &case.users, &case.nv, 0));
    bad(DesignContext::new(&case.ula, &case.band, case.part, 5e-9, &[], &case.nv, 4));
    bad(DesignContext::new(&case.ula, &case.band, case.part, 5e-9, &[Polar::new(-1.0, 0.0)], &case.nv, 4));
    bad(DesignContext::new(
        &case.ula,
        &case.band,
        Partition::new(64, 4, 4).unwrap(),
        5e-9,
        &case.users,
        &case.nv,
        4,
    ));
    let other = AnalogConfig::unit(Partition::new(32, 2, 4).unwrap(), 5e-9).unwrap();
    assert!(matches!(case.ctx().value(Objective::Paper, &other), Err(DesignError::Mismatch { .. })));
    let _ = Mat::<c64>::zeros(1, 1);
}
