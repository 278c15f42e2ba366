//! Batched `sin`/`cos` for phasors `exp(−jφ)`: a branch-free kernel that the compiler vectorises,
//! accurate to a few ulp for the arguments of this model (`|φ| ≤ 10⁶` rad).
//!
//! Reduction `φ = q·π/2 + r`, `|r| ≤ π/4`, with `π/2` split in three parts (Cody–Waite; the
//! product `q·(π/2)_hi` is exact for `|q| < 2²¹`), then the fdlibm minimax polynomials
//! `__kernel_sin`/`__kernel_cos` on `r`, and the quadrant selected arithmetically.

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

#[inline(always)]
fn rint(x: f64) -> f64 {
    (x + MAGIC) - MAGIC
}

/// `(sin φ, cos φ)` by the reduction and polynomials of the module docs. The quadrant is
/// selected with exact small-integer arithmetic instead of branches.
#[inline(always)]
pub fn sin_cos(phi: f64) -> (f64, f64) {
    let q = rint(phi * FRAC_2_PI);
    let r = ((phi - q * P1) - q * P2) - q * P3;
    let z = r * r;
    let sp = r + r * z * (S1 + z * (S2 + z * (S3 + z * (S4 + z * (S5 + z * S6)))));
    let cp = 1.0 - 0.5 * z + z * z * (C1 + z * (C2 + z * (C3 + z * (C4 + z * (C5 + z * C6)))));
    // a = q mod 4 ∈ {0,1,2,3}; h = a div 2; o = a mod 2 (all exact).
    let a = q - 4.0 * rint(q * 0.25 - 0.375);
    let h = rint(a * 0.5 - 0.25);
    let o = a - 2.0 * h;
    let sgn = 1.0 - 2.0 * h;
    (sgn * (sp + o * (cp - sp)), sgn * (cp - o * (sp + cp)))
}

/// For each `φ_n`: `re_n = cos φ_n`, `im_n = −sin φ_n`, i.e. the phasor `exp(−jφ_n)`.
///
/// # Panics
/// If the slices differ in length.
#[track_caller]
pub fn phasors_neg(phi: &[f64], re: &mut [f64], im: &mut [f64]) {
    assert!(phi.len() == re.len() && phi.len() == im.len(), "equal lengths");
    // Compiled for the best instruction set found at run time (pulp), so the branch-free
    // kernel runs 4-wide with FMA where the CPU has AVX2.
    pulp::Arch::new().dispatch(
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
}
