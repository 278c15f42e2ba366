//! The scalar fields a manifold's ambient space is built on: `f64` and `c64`.

use faer::c64;

/// A real or complex scalar; the ambient space is `S^n` with the real inner product
/// `⟨u, v⟩ = Re Σ conj(u_i) v_i`.
pub trait Scalar: Copy + Send + Sync + std::fmt::Debug + PartialEq + 'static {
    /// Zero.
    const ZERO: Self;
    /// `Re(conj(a) b)`.
    fn re_dot(a: Self, b: Self) -> f64;
    /// `|a|²`.
    fn norm_sqr(a: Self) -> f64;
    /// `a · t`.
    fn scale(a: Self, t: f64) -> Self;
    /// `a + b`.
    fn add(a: Self, b: Self) -> Self;
    /// `a − b`.
    fn sub(a: Self, b: Self) -> Self;
    /// Is the value finite?
    fn is_finite(a: Self) -> bool;
}

impl Scalar for f64 {
    const ZERO: Self = 0.0;
    fn re_dot(a: Self, b: Self) -> f64 {
        a * b
    }
    fn norm_sqr(a: Self) -> f64 {
        a * a
    }
    fn scale(a: Self, t: f64) -> Self {
        a * t
    }
    fn add(a: Self, b: Self) -> Self {
        a + b
    }
    fn sub(a: Self, b: Self) -> Self {
        a - b
    }
    fn is_finite(a: Self) -> bool {
        a.is_finite()
    }
}

impl Scalar for c64 {
    const ZERO: Self = c64::new(0.0, 0.0);
    fn re_dot(a: Self, b: Self) -> f64 {
        a.re * b.re + a.im * b.im
    }
    fn norm_sqr(a: Self) -> f64 {
        a.re * a.re + a.im * a.im
    }
    fn scale(a: Self, t: f64) -> Self {
        c64::new(a.re * t, a.im * t)
    }
    fn add(a: Self, b: Self) -> Self {
        a + b
    }
    fn sub(a: Self, b: Self) -> Self {
        a - b
    }
    fn is_finite(a: Self) -> bool {
        a.re.is_finite() && a.im.is_finite()
    }
}

/// `⟨u, v⟩ = Re Σ conj(u_i) v_i`.
pub fn inner<S: Scalar>(u: &[S], v: &[S]) -> f64 {
    u.iter().zip(v).map(|(&a, &b)| S::re_dot(a, b)).sum()
}

/// `‖u‖`.
pub fn norm<S: Scalar>(u: &[S]) -> f64 {
    u.iter().map(|&a| S::norm_sqr(a)).sum::<f64>().sqrt()
}

/// `out = a·x + b·y`.
pub fn axpby<S: Scalar>(a: f64, x: &[S], b: f64, y: &[S], out: &mut [S]) {
    for ((o, &xi), &yi) in out.iter_mut().zip(x).zip(y) {
        *o = S::add(S::scale(xi, a), S::scale(yi, b));
    }
}
