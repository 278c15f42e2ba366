//! Bit-identity across instruction sets (docs/decisions.md entry 25) of the fused
//! combined-steering kernel `Combiner::combine_user`: run through each instruction set this CPU
//! has (`nf_channel::simd::with_isa`), it must give exactly the bits of pulp's scalar fallback.
//! Partitions cover chain counts `N_d` that are and are not multiples of the vector widths (4
//! and 8 lanes, blocks of 1, 2 and 4 vectors, scalar tails) and element counts with tails in the
//! phasor rotation; subcarrier counts cover the recurrence and its exact re-seeds.

use faer::c64;
use hybrid_array::{
    AnalogConfig, CombineScratch, CombinedSteering, Combiner, Partition, RESYNC_EVERY, RangeColumn,
};
use nf_channel::simd::{Isa, with_isa};
use nf_channel::{Band, Polar, Ula, UserGeometry, trial_rng};

/// Every output of the kernel as bits: per subcarrier `q0, q1, q2`, re and im.
fn outputs(out: &CombinedSteering) -> Vec<u64> {
    let mut v = Vec::new();
    for m in 0..out.subcarriers() {
        for col in [out.phasor(m), out.range_weighted(m), out.angle_weighted(m)] {
            v.extend(col.iter().flat_map(|z: &c64| [z.re.to_bits(), z.im.to_bits()]));
        }
    }
    v
}

#[test]
fn combined_steering_is_bit_identical_across_instruction_sets() {
    let isas = Isa::vector_choices();
    let names: Vec<&str> = isas.iter().map(|i| i.resolved_name().unwrap_or("?")).collect();
    eprintln!("compared with scalar: {names:?}");
    // (N, N_d, N_t): N_d = 1..64 around the widths; N with and without tails of 4 and 8.
    let partitions = [
        (5, 1, 1),
        (6, 2, 3),
        (15, 3, 5),
        (16, 4, 2),
        (35, 5, 7),
        (56, 7, 1),
        (64, 8, 8),
        (27, 9, 3),
        (48, 12, 4),
        (64, 16, 4),
        (34, 17, 2),
        (256, 8, 16),
        (256, 16, 16),
        (33, 33, 1),
        (64, 64, 1),
    ];
    assert_eq!(RESYNC_EVERY, 16, "the subcarrier counts below are chosen around the re-seed period");
    let mut compared = 0usize;
    for (i, &(n, nd, nt)) in partitions.iter().enumerate() {
        let p = Partition::new(n, nd, nt).unwrap();
        let a = AnalogConfig::random(p, 5e-9, &mut trial_rng(77, i as u64)).unwrap();
        let ula = Ula::new(n, 5e-4).unwrap();
        for &mm in &[1, 2, 5, 17, 35] {
            let band = Band::new(300e9, 30e9, mm).unwrap();
            let comb = Combiner::new(&a, &band);
            for &user in &[Polar::new(0.7, -0.4), Polar::new(6.0, 0.3)] {
                let geom = UserGeometry::new(&ula, user);
                for range in [RangeColumn::Full, RangeColumn::Curvature, RangeColumn::None] {
                    let run = |isa| {
                        with_isa(isa, || {
                            let (mut out, mut scratch) =
                                (CombinedSteering::default(), CombineScratch::default());
                            comb.combine_user(&geom, range, &mut out, &mut scratch);
                            outputs(&out)
                        })
                        .expect("available")
                    };
                    let scalar = run(Isa::Scalar);
                    assert_eq!(scalar.len(), 6 * nd * mm);
                    let finite = scalar.iter().all(|b| f64::from_bits(*b).is_finite());
                    assert!(finite, "N = {n}, N_d = {nd}, M = {mm}: non-finite output");
                    for &isa in &isas {
                        let got = run(isa);
                        let first = got.iter().zip(&scalar).position(|(a, b)| a != b);
                        assert!(
                            first.is_none(),
                            "N = {n}, N_d = {nd}, N_t = {nt}, M = {mm}, {range:?}: {} differs from scalar at output {}",
                            isa.name(),
                            first.unwrap_or(0)
                        );
                        compared += 1;
                    }
                }
            }
        }
    }
    assert!(compared >= partitions.len() * 5 * 2 * 3);
}
