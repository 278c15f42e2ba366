//! Designs on the quantisation grid (docs/model.md §12): on the grid, never worse than
//! "continuous design, then round" on their own objective, at a coordinate-wise optimum of the
//! phase levels, and the identity for continuous hardware.

use beamfocus::{
    DesignContext, DesignOptions, GridMethod, GridOptions, Objective, default_starts, design_best_of,
    design_on_grid,
};
use hybrid_array::{AnalogConfig, Partition, Quantisation};
use nf_channel::signal::noise_variances;
use nf_channel::{Band, Polar, Snr, Ula};

fn small(t_max: f64) -> (Ula, DesignContext) {
    let ula = Ula::new(32, 0.5e-3).unwrap();
    let band = Band::new(300e9, 30e9, 4).unwrap();
    let users = [Polar::new(0.6, 0.3), Polar::new(0.8, -0.25)];
    let nv = noise_variances(&band.frequencies_hz(), &users, Snr::from_db(0.0).unwrap());
    let ctx =
        DesignContext::new(&ula, &band, Partition::new(32, 4, 4).unwrap(), t_max, &users, &nv, 16).unwrap();
    (ula, ctx)
}

fn loss(obj: Objective, v: f64) -> f64 {
    if obj.maximise() { -v } else { v }
}

fn continuous(ula: &Ula, ctx: &DesignContext, obj: Objective) -> beamfocus::Design {
    let opts = DesignOptions { max_alternations: 5, ..Default::default() };
    design_best_of(ctx, obj, &opts, &default_starts(ula, ctx, obj).unwrap()).unwrap()
}

/// The test of the issue: for every objective, phase bits 1–3 and delay steps 0, 1 ps, 10 ps and
/// 100 ps, the grid-aware design lies on the grid and its exact objective (recomputed here from the
/// returned setting, not taken from the record) is at least as good as the rounded design's; its
/// record is monotone. The only slack is the rounding of two independent evaluations of the same
/// setting, 1e-12 relative (the grid stage accepts a move only when it improves by more).
#[test]
fn grid_design_is_never_worse_than_rounding() {
    let (ula, ctx) = small(0.2e-9);
    for obj in Objective::ALL {
        let cont = continuous(&ula, &ctx, obj);
        for bits in [1u32, 2, 3] {
            for step in [0.0, 1e-12, 10e-12, 100e-12] {
                let q = Quantisation::new(bits, step).unwrap();
                let (opts, grid) = (DesignOptions::default(), GridOptions::default());
                let r =
                    design_on_grid(&ctx, obj, &q, GridMethod::RoundOnly, &grid, &opts, cont.clone()).unwrap();
                let g =
                    design_on_grid(&ctx, obj, &q, GridMethod::CoordinateAscent, &grid, &opts, cont.clone())
                        .unwrap();
                assert_eq!(q.check(&g.analog), Ok(()), "{obj} b {bits} step {step}");
                assert_eq!(q.check(&r.analog), Ok(()));
                assert_eq!(r.analog, q.round(&cont.analog).unwrap());
                let vr = ctx.value(obj, &r.analog).unwrap();
                let vg = ctx.value(obj, &g.analog).unwrap();
                assert!(vr.is_finite() && vg.is_finite());
                assert!(
                    loss(obj, vg) <= loss(obj, vr) + 1e-12 * vr.abs(),
                    "{obj} b {bits} step {step}: grid {vg} rounded {vr}"
                );
                assert!(
                    (vg - g.info.value()).abs() <= 1e-12 * vg.abs(),
                    "{obj}: record {} vs {vg}",
                    g.info.value()
                );
                assert!(
                    g.info.values.windows(2).all(|w| loss(obj, w[1]) <= loss(obj, w[0]) + 1e-12 * w[0].abs())
                );
                assert_eq!(g.info.rounded_value, vr);
            }
        }
    }
}

/// Coordinate-wise optimality of the phase pass, checked by brute force outside the design: at
/// the end of a 2-bit design (continuous delays) run until a sweep accepts no move, no single element moved to any other
/// level improves the objective by more than the acceptance threshold (1e-12 relative).
#[test]
fn converged_phases_are_coordinate_wise_optimal() {
    let (ula, ctx) = small(0.2e-9);
    for obj in [Objective::PebConditional, Objective::TraceKnown] {
        let q = Quantisation::new(2, 0.0).unwrap();
        let g = design_on_grid(
            &ctx,
            obj,
            &q,
            GridMethod::CoordinateAscent,
            &GridOptions { max_sweeps: 50, delay_candidates: 4, rel_tol: 0.0 },
            &DesignOptions { rel_tol: 0.0, ..Default::default() },
            continuous(&ula, &ctx, obj),
        )
        .unwrap();
        assert!(g.info.converged, "{obj}: {:?}", g.info.values);
        let base = loss(obj, ctx.value(obj, &g.analog).unwrap());
        for n in 0..32 {
            for k in 0..4 {
                let mut ph = g.analog.phases_rad().to_vec();
                ph[n] = q.phase_of_level(k);
                let a = g.analog.with_phases(ph).unwrap();
                if let Ok(v) = ctx.value(obj, &a) {
                    assert!(
                        loss(obj, v) >= base - 2e-12 * base.abs(),
                        "{obj}: element {n} level {k}: {v} beats {base}"
                    );
                }
            }
        }
    }
}

/// Continuous hardware: both methods return the continuous design itself, bit for bit.
#[test]
fn continuous_quantisation_changes_nothing() {
    let (ula, ctx) = small(0.2e-9);
    let cont = continuous(&ula, &ctx, Objective::Paper);
    for method in [GridMethod::RoundOnly, GridMethod::CoordinateAscent] {
        let g = design_on_grid(
            &ctx,
            Objective::Paper,
            &Quantisation::CONTINUOUS,
            method,
            &GridOptions::default(),
            &DesignOptions::default(),
            cont.clone(),
        )
        .unwrap();
        assert_eq!(g.analog, cont.analog);
        assert_eq!(g.info.value(), cont.info.value());
    }
}

/// Bad grid options are typed errors.
#[test]
fn zero_sweeps_is_an_error() {
    let (_, ctx) = small(0.2e-9);
    let start = AnalogConfig::unit(ctx.partition(), 0.2e-9).unwrap();
    let cont = beamfocus::design(&ctx, Objective::Paper, &DesignOptions::default(), &start).unwrap();
    let q = Quantisation::new(1, 0.0).unwrap();
    for grid in [
        GridOptions { max_sweeps: 0, delay_candidates: 1, ..Default::default() },
        GridOptions { max_sweeps: 1, delay_candidates: 0, ..Default::default() },
        GridOptions { rel_tol: -1.0, ..Default::default() },
        GridOptions { rel_tol: f64::NAN, ..Default::default() },
    ] {
        assert!(
            design_on_grid(
                &ctx,
                Objective::Paper,
                &q,
                GridMethod::CoordinateAscent,
                &grid,
                &DesignOptions::default(),
                cont.clone()
            )
            .is_err()
        );
    }
}
