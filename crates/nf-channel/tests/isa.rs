//! Bit-identity across instruction sets (docs/decisions.md entries 25–26) of the pulp kernels
//! of the channel layer: every kernel run through each instruction set this CPU has
//! (`nf_channel::simd::with_isa`) must give exactly the bits of pulp's scalar fallback, on
//! lengths that are and are not multiples of the vector widths (1, 4, 8 lanes).

use nf_channel::phasor::phasors_neg;
use nf_channel::simd::{Isa, with_isa};
use nf_channel::{Polar, Ula, UserGeometry};

/// Lengths around the vector widths 4 and 8 and their blocks (2, 4 vectors), plus Table I's 256.
const LENGTHS: [usize; 14] = [1, 2, 3, 4, 5, 7, 8, 9, 15, 16, 17, 33, 63, 256];

/// The vector instruction sets this CPU has, to compare against `Isa::Scalar` (at least
/// `Native`, which is the scalar fallback itself on a CPU without AVX2).
fn vector_isas() -> Vec<Isa> {
    let isas = Isa::vector_choices();
    let names: Vec<&str> = isas.iter().map(|i| i.resolved_name().unwrap_or("?")).collect();
    eprintln!("compared with scalar: {names:?}");
    isas
}

/// `f` on `isa`.
fn on<R>(isa: Isa, f: impl FnOnce() -> R) -> R {
    with_isa(isa, f).expect("available")
}

/// Bits of a slice, so that a NaN or a signed zero compares exactly.
fn bits(x: &[f64]) -> Vec<u64> {
    x.iter().map(|v| v.to_bits()).collect()
}

#[test]
fn phasors_are_bit_identical_across_instruction_sets() {
    for &n in &LENGTHS {
        // Phases over the model's range (carrier phase up to ~5·10⁴ rad), quadrant boundaries,
        // signed zeros.
        let mut phi: Vec<f64> = (0..n).map(|i| (i as f64 * 7.77 - 3.0e4) * 1.618_033_988_7 + 0.25).collect();
        if n >= 4 {
            phi[..4].copy_from_slice(&[0.0, -0.0, std::f64::consts::FRAC_PI_2, -std::f64::consts::PI]);
        }
        let run = |isa| {
            on(isa, || {
                let (mut re, mut im) = (vec![f64::NAN; n], vec![f64::NAN; n]);
                phasors_neg(&phi, &mut re, &mut im);
                (bits(&re), bits(&im))
            })
        };
        let scalar = run(Isa::Scalar);
        assert!(scalar.0.iter().all(|b| f64::from_bits(*b).is_finite()), "n = {n}: output not written");
        for isa in vector_isas() {
            assert_eq!(run(isa), scalar, "phasors_neg, n = {n}: {} differs from scalar", isa.name());
        }
    }
}

/// `update_distances` on both branches of the distance kernel (binomial series where every
/// `|u| ≤ 1/16`, i.e. `A(A + 2d) ≤ d²/16`, and the square-root closed form elsewhere), and
/// `update` (the derivative kernel) on the same geometries.
#[test]
fn distances_and_derivatives_are_bit_identical_across_instruction_sets() {
    let (mut series, mut closed) = (0, 0);
    for &n in &LENGTHS {
        let ula = Ula::new(n, 5e-4).unwrap();
        let a = ula.aperture_m();
        // The switch is at d = A(16 + √272); ranges on both sides of it and near the array.
        let switch = a * (16.0 + 272f64.sqrt());
        let mut ranges = vec![0.05, 0.5, 2.0, 7.5, 40.0];
        if a > 0.0 {
            ranges.extend([switch * (1.0 - 1e-9), switch * (1.0 + 1e-9), 0.5 * switch, 3.0 * switch]);
        }
        for &d in &ranges {
            for &th in &[-1.2, -0.3, 0.0, 0.41, 1.0] {
                let user = Polar::new(d, th);
                if a * (a + 2.0 * d) <= d * d / 16.0 {
                    series += 1
                } else {
                    closed += 1
                }
                let run = |isa| {
                    on(isa, || {
                        let mut g = UserGeometry::default();
                        g.update_distances(&ula, user);
                        let dist = (bits(&g.dist_m), bits(&g.excess_m));
                        g.update(&ula, user);
                        let all = [
                            &g.dist_m,
                            &g.excess_m,
                            &g.ddist_drange,
                            &g.ddist_drange_curvature,
                            &g.ddist_dangle_m,
                        ]
                        .map(|v| bits(v));
                        (dist, all)
                    })
                };
                let scalar = run(Isa::Scalar);
                assert!(scalar.1.iter().flatten().all(|b| f64::from_bits(*b).is_finite()), "n = {n}");
                for isa in vector_isas() {
                    assert_eq!(run(isa), scalar, "n = {n}, d = {d} m, θ = {th} rad: {} differs", isa.name());
                }
            }
        }
    }
    // Both branches of the distance kernel were exercised, many times.
    assert!(series >= 50 && closed >= 50, "series {series}, closed form {closed}");
}
