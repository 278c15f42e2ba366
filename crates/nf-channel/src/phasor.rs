//! Batched `sin`/`cos` for phasors `exp(−jφ)`: a branch-free kernel that the compiler vectorises,
//! accurate to a few ulp for the arguments of this model (`|φ| ≤ 10⁶` rad).
//!
//! Reduction `φ = q·π/2 + r`, `|r| ≤ π/4`, with `π/2` split in three parts (Cody–Waite; the
//! product `q·(π/2)_hi` is exact for `|q| < 2²¹`), then the fdlibm minimax polynomials
//! `__kernel_sin`/`__kernel_cos` on `r`, and the quadrant selected exactly from the integer
//! bits of `q`. [`sin_cos_simd`] is the same for pulp kernels, with fused multiply-adds.
//!
//! [`phasors_neg`] is dispatched through [`crate::simd::arch`]: the widest instruction set of the
//! CPU unless `NFLOC_SIMD` forces one (`scalar`, `avx2`, `avx512`; see [`crate::simd`]); every
//! choice gives the same bits (tested in `tests/isa.rs`).

const FRAC_2_PI: f64 = std::f64::consts::FRAC_2_PI;
// fdlibm's constants, bit-exact: π/2 = P1 + P2 + P3 (33 + 33 + 53 bits), and the minimax
// coefficients of __kernel_sin (S1..S6) and __kernel_cos (C1..C6) on [−π/4, π/4].
const P1: f64 = f64::from_bits(0x3FF9_21FB_5440_0000);
const P2: f64 = f64::from_bits(0x3DD0_B461_1A60_0000);
const P3: f64 = f64::from_bits(0x3BA3_198A_2E03_7073);

const S1: f64 = f64::from_bits(0xBFC5_5555_5555_5549);
const S2: f64 = f64::from_bits(0x3F81_1111_1110_F8A6);
const S3: f64 = f64::from_bits(0xBF2A_01A0_19C1_61D5);
const S4: f64 = f64::from_bits(0x3EC7_1DE3_57B1_FE7D);
const S5: f64 = f64::from_bits(0xBE5A_E5E6_8A2B_9CEB);
const S6: f64 = f64::from_bits(0x3DE5_D93A_5ACF_D57C);

const C1: f64 = f64::from_bits(0x3FA5_5555_5555_554C);
const C2: f64 = f64::from_bits(0xBF56_C16C_16C1_5177);
const C3: f64 = f64::from_bits(0x3EFA_01A0_19CB_1590);
const C4: f64 = f64::from_bits(0xBE92_7E4F_809C_52AD);
const C5: f64 = f64::from_bits(0x3E21_EE9E_BDB4_B1C4);
const C6: f64 = f64::from_bits(0xBDA8_FAE9_BE88_38D4);

/// `1.5·2⁵²`: adding and subtracting it rounds an `f64` below `2⁵¹` to the nearest integer
/// with plain additions (no `round` call, so loops vectorise on baseline x86-64).
const MAGIC: f64 = 6_755_399_441_055_744.0;

/// `(sin φ, cos φ)` by the reduction and polynomials of the module docs. The quadrant is
/// selected exactly, without branches, from the integer bits of `q` (selects that vectorise).
#[inline(always)]
pub fn sin_cos(phi: f64) -> (f64, f64) {
    // `shifted = q + MAGIC` holds the integer q in its low mantissa bits (two's complement
    // modulo 2⁵¹, so `q mod 4` is in the two lowest bits for negative q too).
    let shifted = phi * FRAC_2_PI + MAGIC;
    let q = shifted - MAGIC;
    let r = ((phi - q * P1) - q * P2) - q * P3;
    let z = r * r;
    let sp = r + r * z * (S1 + z * (S2 + z * (S3 + z * (S4 + z * (S5 + z * S6)))));
    let cp = 1.0 - 0.5 * z + z * z * (C1 + z * (C2 + z * (C3 + z * (C4 + z * (C5 + z * C6)))));
    // q mod 4 = 1 or 3: swap; sin negative for q mod 4 ∈ {2, 3}, cos for {1, 2} (bit 1 of q + 1).
    let bits = shifted.to_bits();
    let (s, c) = if bits & 1 != 0 { (cp, sp) } else { (sp, cp) };
    (if bits & 2 != 0 { -s } else { s }, if bits.wrapping_add(1) & 2 != 0 { -c } else { c })
}

/// [`sin_cos`] of every lane of `phi`, for kernels written with pulp's [`pulp::Simd`]: the same
/// reduction, polynomials and quadrant selection, with the Horner steps and the Cody–Waite
/// subtractions as fused multiply-adds (≈ 1.3× fewer operations). It agrees with [`sin_cos`] to
/// within 2⁻⁵² and is bit-identical on every instruction set, because pulp's scalar fallback
/// fuses `mul_add` exactly as FMA hardware does (slowly, through `f64::mul_add`).
///
/// Written without closures: a closure would be compiled without the caller's target features
/// and called out of line.
#[inline(always)]
pub fn sin_cos_simd<S: pulp::Simd>(simd: S, phi: S::f64s) -> (S::f64s, S::f64s) {
    macro_rules! k {
        ($x:expr) => {
            simd.splat_f64s($x)
        };
    }
    // `shifted = q + MAGIC` holds the integer q in its low mantissa bits.
    let shifted = simd.add_f64s(simd.mul_f64s(phi, k!(FRAC_2_PI)), k!(MAGIC));
    let q = simd.sub_f64s(shifted, k!(MAGIC));
    let r = simd.negate_mul_add_f64s(q, k!(P1), phi);
    let r = simd.negate_mul_add_f64s(q, k!(P2), r);
    let r = simd.negate_mul_add_f64s(q, k!(P3), r);
    let z = simd.mul_f64s(r, r);
    // S1 + z(S2 + z(S3 + z(S4 + z(S5 + z S6)))), as in the scalar function.
    let ps = simd.mul_add_f64s(z, k!(S6), k!(S5));
    let ps = horner_tail::<S>(simd, z, ps, [S4, S3, S2, S1]);
    let pc = simd.mul_add_f64s(z, k!(C6), k!(C5));
    let pc = horner_tail::<S>(simd, z, pc, [C4, C3, C2, C1]);
    let sp = simd.mul_add_f64s(simd.mul_f64s(r, z), ps, r);
    let cp = simd.mul_add_f64s(simd.mul_f64s(z, z), pc, simd.negate_mul_add_f64s(k!(0.5), z, k!(1.0)));
    let bits = simd.transmute_u64s_f64s(shifted);
    let one = simd.splat_u64s(1);
    let two = simd.splat_u64s(2);
    // q mod 4 = 1 or 3: swap; sin negative for q mod 4 ∈ {2, 3}, cos for {1, 2} (bit 1 of q + 1).
    let swap = simd.equal_u64s(simd.and_u64s(bits, one), one);
    let (s, c) = (simd.select_f64s(swap, cp, sp), simd.select_f64s(swap, sp, cp));
    let neg_s = simd.equal_u64s(simd.and_u64s(bits, two), two);
    let neg_c = simd.equal_u64s(simd.and_u64s(simd.add_u64s(bits, one), two), two);
    (simd.select_f64s(neg_s, simd.neg_f64s(s), s), simd.select_f64s(neg_c, simd.neg_f64s(c), c))
}

/// `p ← c + z p` for each `c` in turn (fused Horner steps).
#[inline(always)]
fn horner_tail<S: pulp::Simd>(simd: S, z: S::f64s, mut p: S::f64s, coeffs: [f64; 4]) -> S::f64s {
    for c in coeffs {
        p = simd.mul_add_f64s(z, p, simd.splat_f64s(c));
    }
    p
}

/// For each `φ_n`: `re_n = cos φ_n`, `im_n = −sin φ_n`, i.e. the phasor `exp(−jφ_n)`.
///
/// # Panics
/// If the slices differ in length.
#[track_caller]
pub fn phasors_neg(phi: &[f64], re: &mut [f64], im: &mut [f64]) {
    assert!(phi.len() == re.len() && phi.len() == im.len(), "equal lengths");
    // Compiled for the instruction set of `simd::arch()` (the widest found at run time unless
    // NFLOC_SIMD forces one), so the branch-free kernel vectorises; plain IEEE operations
    // without contraction, so every width gives the same bits.
    crate::simd::arch().dispatch(
        #[inline(always)]
        || {
            for ((p, r), i) in phi.iter().zip(re.iter_mut()).zip(im.iter_mut()) {
                let (s, c) = sin_cos(*p);
                *r = c;
                *i = -s;
            }
        },
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Against libm over the model's range: absolute error ≤ 4 ulp of 1 plus the reduction
    /// error `|φ|·2⁻¹⁰⁵`-ish (the three-part π/2), i.e. ≤ 1e-15 up to 10⁴ rad.
    #[test]
    fn matches_libm() {
        let mut worst: f64 = 0.0;
        let mut x = -1.0e4;
        while x < 1.0e4 {
            let (s, c) = sin_cos(x);
            let (s0, c0) = x.sin_cos();
            worst = worst.max((s - s0).abs()).max((c - c0).abs());
            x += 0.1234567;
        }
        assert!(worst < 1e-15, "{worst}");
        for &x in &[0.0, 1e-300, std::f64::consts::FRAC_PI_4, std::f64::consts::PI, 5.0e4 + 0.3, -123456.789]
        {
            let (s, c) = sin_cos(x);
            let (s0, c0) = f64::sin_cos(x);
            assert!((s - s0).abs() < 1e-14 && (c - c0).abs() < 1e-14, "{x}");
        }
    }

    /// Every lane of [`sin_cos_simd`] computed by `simd`, for `xs` (a whole number of vectors).
    fn simd_values<S: pulp::Simd>(simd: S, xs: &[f64]) -> Vec<(f64, f64)> {
        struct Op<'a>(&'a [f64]);
        impl pulp::WithSimd for Op<'_> {
            type Output = Vec<(f64, f64)>;
            #[inline(always)]
            fn with_simd<S: pulp::Simd>(self, simd: S) -> Self::Output {
                let (mut so, mut co) = (vec![0.0; self.0.len()], vec![0.0; self.0.len()]);
                let (x, _) = S::as_simd_f64s(self.0);
                let (sv, _) = S::as_mut_simd_f64s(&mut so);
                let (cv, _) = S::as_mut_simd_f64s(&mut co);
                for ((x, s), c) in x.iter().zip(sv.iter_mut()).zip(cv.iter_mut()) {
                    (*s, *c) = sin_cos_simd(simd, *x);
                }
                so.into_iter().zip(co).collect()
            }
        }
        simd.vectorize(Op(xs))
    }

    /// The SIMD version: bit-identical on the instruction set found at run time and on pulp's
    /// scalar fallback, and within 2⁻⁵² (two roundings of a fused step) of the scalar one,
    /// including quadrant boundaries, negative arguments and signed zeros; as accurate as the
    /// scalar one against libm.
    #[test]
    fn simd_matches_scalar() {
        let mut xs: Vec<f64> = (-4000..4000).map(|i| i as f64 * std::f64::consts::FRAC_PI_8).collect();
        xs.extend((0..20_000).map(|i| -2.5e4 + 2.5 * i as f64 + 0.123));
        xs.extend([0.0, -0.0, 1e-300, -1e-300, 3.0e5, -3.0e5, 1.0, -1.0]);
        xs.truncate(xs.len() / 8 * 8);
        struct Native<'a>(&'a [f64]);
        impl pulp::WithSimd for Native<'_> {
            type Output = Vec<(f64, f64)>;
            #[inline(always)]
            fn with_simd<S: pulp::Simd>(self, simd: S) -> Self::Output {
                simd_values(simd, self.0)
            }
        }
        // Every instruction set this CPU has (the process-wide choice may be forced to scalar).
        let scalar = simd_values(pulp::Scalar::new(), &xs);
        let bits = |(s, c): (f64, f64)| (s.to_bits(), c.to_bits());
        let mut native = scalar.clone();
        for isa in crate::simd::Isa::ALL {
            let Some(arch) = isa.arch() else { continue };
            let out = arch.dispatch(Native(&xs));
            let same = out.iter().zip(&scalar).filter(|&(a, b)| bits(*a) == bits(*b)).count();
            assert_eq!(same, xs.len(), "{} and scalar disagree", isa.name());
            if isa == crate::simd::Isa::Native {
                native = out;
            }
        }
        let mut worst: f64 = 0.0;
        for (&x, &(s, c)) in xs.iter().zip(&native) {
            let (s0, c0) = sin_cos(x);
            worst = worst.max((s - s0).abs()).max((c - c0).abs());
            let (s1, c1) = x.sin_cos();
            assert!((s - s1).abs() < 1e-14 && (c - c1).abs() < 1e-14, "{x}");
            assert!(s.is_sign_negative() == s0.is_sign_negative() || s == 0.0, "{x}");
        }
        assert!(worst <= f64::EPSILON, "{worst}");
    }
}
