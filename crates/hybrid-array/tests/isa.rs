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

/// The kernel's arithmetic spelled out element by element in element order, with no SIMD,
/// fusion or lane reordering: per element the exact seed `w_n (cos φ − j sin φ)`, `φ = k_m e_n`,
/// with `w_n = Q_m[i(n), n]` (re-seeded every [`RESYNC_EVERY`] subcarriers), the recurrence
/// `v ← v μ_n` (`μ_n = exp(−jΔk e_n) · exp(+j2πΔf t_{g(n)})`, real part `fma(−Im v, Im μ, Re v Re μ)`,
/// imaginary part `fma(Re v, Im μ, Im v Re μ)`), and each chain sum over the chain's elements in
/// element order (weighted terms a product, then an add). Outputs as in [`outputs`].
fn reference(a: &AnalogConfig, band: &Band, geom: &UserGeometry, range: RangeColumn) -> Vec<u64> {
    use nf_channel::SPEED_OF_LIGHT_M_PER_S as C;
    use nf_channel::phasor::sin_cos_simd;
    use std::f64::consts::TAU;
    let p = a.partition();
    let (n, nd, per_chain, ns) = (p.elements(), p.rf_chains(), p.elements_per_chain(), p.elements_per_ttd());
    let e = &geom.excess_m;
    let (w1, w2): (&[f64], &[f64]) = match range {
        RangeColumn::Full => (&geom.ddist_drange, &geom.ddist_dangle_m),
        RangeColumn::Curvature => (&geom.ddist_drange_curvature, &geom.ddist_dangle_m),
        RangeColumn::None => (&[], &[]),
    };
    let rotate = |k: f64, e: f64, w: c64| {
        let (s, c) = sin_cos_simd(pulp::Scalar::new(), k * e);
        c64::new(w.re * c + w.im * s, w.im * c - w.re * s)
    };
    let freqs = band.frequencies_hz();
    let dk = TAU * band.spacing_hz() / C;
    let mu: Vec<c64> = (0..n)
        .map(|i| rotate(dk, e[i], c64::from_polar(1.0, TAU * band.spacing_hz() * a.delays_s()[i / ns])))
        .collect();
    let mut v = vec![c64::new(0.0, 0.0); n];
    let mut bits = Vec::new();
    for (m, &f) in freqs.iter().enumerate() {
        for i in 0..n {
            v[i] = if m % RESYNC_EVERY == 0 {
                let w = a.phase_shifters()[i] * c64::from_polar(1.0, TAU * f * a.delays_s()[i / ns]);
                rotate(TAU * f / C, e[i], w)
            } else {
                let (x, y, b) = (v[i].re, v[i].im, mu[i]);
                c64::new((-y).mul_add(b.im, x * b.re), x.mul_add(b.im, y * b.re))
            };
        }
        for col in 0..3 {
            for chain in 0..nd {
                let (mut re, mut im) = (0.0f64, 0.0f64);
                if col == 0 || range != RangeColumn::None {
                    for j in chain * per_chain..(chain + 1) * per_chain {
                        let w = [1.0, *w1.get(j).unwrap_or(&0.0), *w2.get(j).unwrap_or(&0.0)][col];
                        (re, im) = if col == 0 {
                            (re + v[j].re, im + v[j].im)
                        } else {
                            (re + v[j].re * w, im + v[j].im * w)
                        };
                    }
                }
                bits.extend([re.to_bits(), im.to_bits()]);
            }
        }
    }
    bits
}

/// [`Combiner::combine_user`] is the element-order reference loop of [`reference`] bit for bit,
/// on every instruction set, for the partitions of the test above (blocks of 1, 2 and 4 vectors,
/// scalar tails), subcarrier counts across the re-seed period and every range column; a call
/// with derivatives between two steering-only calls leaves no stale derivative column.
#[test]
fn combined_steering_is_the_element_order_reference_loop() {
    let mut compared = 0usize;
    for (i, &(n, nd, nt)) in
        [(5, 1, 1), (15, 3, 5), (64, 8, 8), (27, 9, 3), (256, 8, 16), (33, 33, 1)].iter().enumerate()
    {
        let p = Partition::new(n, nd, nt).unwrap();
        let a = AnalogConfig::random(p, 5e-9, &mut trial_rng(78, i as u64)).unwrap();
        let ula = Ula::new(n, 5e-4).unwrap();
        for &mm in &[1, 12, 17, 35] {
            let band = Band::new(300e9, 30e9, mm).unwrap();
            let comb = Combiner::new(&a, &band);
            let (mut out, mut scratch) = (CombinedSteering::default(), CombineScratch::default());
            for &user in &[Polar::new(0.7, -0.4), Polar::new(6.0, 0.3)] {
                let geom = UserGeometry::new(&ula, user);
                for range in [RangeColumn::None, RangeColumn::Full, RangeColumn::None, RangeColumn::Curvature]
                {
                    let want = reference(&a, &band, &geom, range);
                    for isa in std::iter::once(Isa::Scalar).chain(Isa::vector_choices()) {
                        let got = with_isa(isa, || {
                            comb.combine_user(&geom, range, &mut out, &mut scratch);
                            outputs(&out)
                        })
                        .expect("available");
                        let first = got.iter().zip(&want).position(|(a, b)| a != b);
                        assert!(
                            got.len() == want.len() && first.is_none(),
                            "N = {n}, N_d = {nd}, M = {mm}, {range:?}, {}: differs at output {first:?}",
                            isa.name()
                        );
                        compared += 1;
                    }
                }
            }
        }
    }
    assert!(compared >= 6 * 4 * 2 * 4);
}

/// `Combiner::combine_weighted` (the weighted chain sums of the planar Hessian, up to fifteen
/// planes in passes of four and six) gives the bits of pulp's scalar fallback on every
/// instruction set, for chain counts with and without vector tails, plane counts that fill and
/// do not fill a pass, and subcarrier counts across the re-seed period; its column 0 is
/// `combine_user`'s `q0` there too.
#[test]
fn weighted_sums_are_bit_identical_across_instruction_sets() {
    use hybrid_array::{WeightedScratch, WeightedSteering};
    let isas = Isa::vector_choices();
    let mut compared = 0usize;
    for (i, &(n, nd, nt)) in [(15, 3, 5), (64, 16, 4), (27, 9, 3), (33, 33, 1), (64, 8, 8)].iter().enumerate()
    {
        let p = Partition::new(n, nd, nt).unwrap();
        let mut rng = trial_rng(79, i as u64);
        let a = AnalogConfig::random(p, 5e-9, &mut rng).unwrap();
        let ula = Ula::new(n, 5e-4).unwrap();
        let geom = UserGeometry::new(&ula, Polar::new(0.7, -0.4));
        let planes: Vec<Vec<f64>> =
            (0..15).map(|c| (0..n).map(|e| ((c * 31 + e * 7) % 13) as f64 / 6.5 - 1.0).collect()).collect();
        for &mm in &[1, 12, 17] {
            let band = Band::new(300e9, 30e9, mm).unwrap();
            let comb = Combiner::new(&a, &band);
            for count in [0, 3, 4, 10, 15] {
                let refs: Vec<&[f64]> = planes[..count].iter().map(Vec::as_slice).collect();
                let run = |isa| {
                    with_isa(isa, || {
                        let (mut out, mut scratch) =
                            (WeightedSteering::default(), WeightedScratch::default());
                        comb.combine_weighted(&geom.excess_m, &refs, &mut out, &mut scratch);
                        let mut bits = Vec::new();
                        for m in 0..mm {
                            for col in 0..out.columns() {
                                bits.extend(
                                    out.column(m, col).iter().flat_map(|z| [z.re.to_bits(), z.im.to_bits()]),
                                );
                            }
                        }
                        bits
                    })
                    .expect("available")
                };
                let scalar = run(Isa::Scalar);
                assert_eq!(scalar.len(), 2 * nd * mm * (1 + count));
                assert!(scalar.iter().all(|b| f64::from_bits(*b).is_finite()));
                let (mut steer, mut cs) = (CombinedSteering::default(), CombineScratch::default());
                comb.combine_user(&geom, RangeColumn::None, &mut steer, &mut cs);
                for m in 0..mm {
                    let lo = m * (1 + count) * 2 * nd;
                    let q0: Vec<u64> =
                        steer.phasor(m).iter().flat_map(|z| [z.re.to_bits(), z.im.to_bits()]).collect();
                    assert_eq!(scalar[lo..lo + 2 * nd], q0[..], "N_d = {nd}, M = {mm}, m = {m}: column 0");
                }
                for &isa in &isas {
                    let got = run(isa);
                    let first = got.iter().zip(&scalar).position(|(a, b)| a != b);
                    assert!(
                        first.is_none(),
                        "N = {n}, N_d = {nd}, M = {mm}, {count} planes: {} differs from scalar at output {first:?}",
                        isa.name()
                    );
                    compared += 1;
                }
            }
        }
    }
    assert!(compared >= 5 * 3 * 5 * isas.len());
}
