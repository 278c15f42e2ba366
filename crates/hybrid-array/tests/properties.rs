//! Invariants of the hybrid array: unit modulus, projector identity, structured = dense, the
//! fused kernel = explicit products (including the phasor recurrence re-seed).

use faer::{Col, Mat, c64};
use hybrid_array::{
    AnalogConfig, CombineScratch, CombinedSteering, Combiner, Partition, RESYNC_EVERY, RangeColumn,
};
use nf_channel::steering::wavenumber;
use nf_channel::{Band, Polar, Ula, UserGeometry, trial_rng};
use proptest::prelude::*;

fn partition() -> impl Strategy<Value = Partition> {
    prop_oneof![Just((32, 4, 4)), Just((32, 2, 8)), Just((24, 3, 2)), Just((16, 16, 1)), Just((16, 1, 1))]
        .prop_map(|(n, nd, nt)| Partition::new(n, nd, nt).unwrap())
}

proptest! {
    // 256 cases each, stated (not left to `PROPTEST_CASES`); no case may fail or err (`unwrap`).
    #![proptest_config(ProptestConfig { cases: 256, rng_seed: proptest::test_runner::RngSeed::Fixed(2026), ..ProptestConfig::default() })]
    #[test]
    fn phase_shifters_have_unit_modulus(phases in prop::collection::vec(-1e4f64..1e4, 32)) {
        let p = Partition::new(32, 4, 4).unwrap();
        let a = AnalogConfig::new(p, phases, vec![0.0; 16], 0.0).unwrap();
        for z in a.phase_shifters() {
            prop_assert!((z.norm() - 1.0).abs() < 1e-14);
        }
    }

    /// `Q_mᴴ Q_m / (N_t N_s)` is an orthogonal projector; `Q_m Q_mᴴ = N_t N_s I`.
    #[test]
    fn projector_identity(p in partition(), seed in 0u64..1000, m in 0usize..5) {
        let band = Band::new(300e9, 30e9, 5).unwrap();
        let a = AnalogConfig::random(p, 5e-9, &mut trial_rng(seed, 0)).unwrap();
        let q = Combiner::new(&a, &band);
        let d = q.to_dense(m);
        let g = q.gain();
        let pr = d.adjoint() * &d * faer::Scale(c64::new(1.0 / g, 0.0));
        let pp = &pr * &pr;
        prop_assert!((&pp - &pr).norm_l2() < 1e-12 * pr.norm_l2());
        prop_assert!((pr.adjoint().to_owned() - &pr).norm_l2() < 1e-13 * pr.norm_l2());
        let qqh = &d * d.adjoint();
        let eye = Mat::<c64>::identity(p.rf_chains(), p.rf_chains()) * faer::Scale(c64::new(g, 0.0));
        prop_assert!((&qqh - &eye).norm_l2() < 1e-12 * g);
    }

    /// `⟨Q x, y⟩ = ⟨x, Qᴴ y⟩` for the structured products.
    #[test]
    fn adjoint_identity(p in partition(), seed in 0u64..1000) {
        let band = Band::new(300e9, 30e9, 3).unwrap();
        let a = AnalogConfig::random(p, 5e-9, &mut trial_rng(seed, 1)).unwrap();
        let q = Combiner::new(&a, &band);
        let x = Col::<c64>::from_fn(p.elements(), |i| c64::new((i as f64 * 0.3).cos(), (seed as f64 + i as f64).sin()));
        let y = Col::<c64>::from_fn(p.rf_chains(), |i| c64::new(1.0 + i as f64, -0.5));
        let lhs = y.adjoint() * q.apply(2, x.as_ref());
        let rhs = q.apply_adjoint(2, y.as_ref()).adjoint() * &x;
        prop_assert!((lhs - rhs).norm() < 1e-12 * (1.0 + lhs.norm()));
    }
}

/// The fused kernel equals `Q_m` applied to explicit phasor vectors, for `M` beyond the
/// re-seed period.
#[test]
fn fused_kernel_equals_explicit_products() {
    let ula = Ula::new(64, 5e-4).unwrap();
    let p = Partition::new(64, 4, 4).unwrap();
    let m_count = 2 * RESYNC_EVERY + 3;
    let band = Band::new(300e9, 30e9, m_count).unwrap();
    let a = AnalogConfig::random(p, 5e-9, &mut trial_rng(5, 0)).unwrap();
    let q = Combiner::new(&a, &band);
    let user = Polar::new(3.0, 0.6);
    let g = UserGeometry::new(&ula, user);
    for col in [RangeColumn::Full, RangeColumn::Curvature] {
        let mut out = CombinedSteering::default();
        q.combine_user(&g, col, &mut out, &mut CombineScratch::default());
        let w = match col {
            RangeColumn::Full => &g.ddist_drange,
            _ => &g.ddist_drange_curvature,
        };
        for m in 0..m_count {
            let k = wavenumber(band.frequency_hz(m));
            let b = Col::<c64>::from_fn(64, |n| {
                let (s, c) = (k * g.excess_m[n]).sin_cos();
                c64::new(c, -s)
            });
            let bw = Col::<c64>::from_fn(64, |n| b[n] * w[n]);
            let bt = Col::<c64>::from_fn(64, |n| b[n] * g.ddist_dangle_m[n]);
            for (what, got, want) in [
                ("phasor", out.phasor(m), q.apply(m, b.as_ref())),
                ("range", out.range_weighted(m), q.apply(m, bw.as_ref())),
                ("angle", out.angle_weighted(m), q.apply(m, bt.as_ref())),
            ] {
                let num: f64 =
                    got.iter().zip(want.iter()).map(|(a, b)| (a - b).norm_sqr()).sum::<f64>().sqrt();
                let err = num / want.norm_l2();
                // Tolerance: the oracle's own TTD phases 2π f_m t reach 2π · 3.1e11 Hz · 5 ns ≈ 1e4
                // rad, so each carries ≈ 1e4 · ε ≈ 1.1e-12 rad of rounding; the kernel reaches the
                // same phasors through a recurrence with a different rounding. 5e-12 is that floor
                // with margin; a wrong phase step (e.g. a sign or one subcarrier off) gives errors
                // of order 1. Asserted per subcarrier (a max fold would drop a NaN).
                assert!(err < 5e-12, "{col:?}, {what}, subcarrier {m}: relative error {err:e}");
            }
        }
    }
}

#[test]
fn block_apply_equals_column_apply() {
    let p = Partition::new(32, 4, 2).unwrap();
    let band = Band::new(300e9, 30e9, 2).unwrap();
    let q = Combiner::new(&AnalogConfig::random(p, 5e-9, &mut trial_rng(2, 0)).unwrap(), &band);
    let x = Mat::<c64>::from_fn(32, 5, |i, j| c64::new(i as f64 - j as f64, (i * j) as f64 * 0.1));
    let y = q.apply_block(1, x.as_ref());
    let dense = q.to_dense(1) * &x;
    assert!((&y - &dense).norm_l2() < 1e-12 * dense.norm_l2());
}

#[test]
fn ttd_focus_with_no_delay_range_is_ps_focus_up_to_a_chain_phase() {
    let ula = Ula::new(64, 5e-4).unwrap();
    let band = Band::new(300e9, 30e9, 4).unwrap();
    let p = Partition::new(64, 4, 4).unwrap();
    let u = Polar::new(4.0, 0.3);
    let ttd = hybrid_array::presets::ttd_focus(&ula, &band, p, 0.0, u).unwrap();
    let ps = hybrid_array::presets::ps_focus(&ula, &band, p, 0.0, u).unwrap();
    assert!(ttd.delays_s().iter().all(|&t| t == 0.0));
    for i in 0..4 {
        let r = (ttd.phase_shifters()[16 * i] / ps.phase_shifters()[16 * i]).arg();
        for n in 16 * i..16 * (i + 1) {
            let d = (ttd.phase_shifters()[n] / ps.phase_shifters()[n]).arg() - r;
            assert!(d.sin().abs() < 1e-9 && d.cos() > 0.0);
        }
    }
}
