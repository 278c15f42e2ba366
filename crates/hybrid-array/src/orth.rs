//! Orthonormal bases of short complex columns (length `N_d`, the combined domain) by classical
//! Gram–Schmidt applied twice, and the orthogonal projection `P⊥ = I − U Uᴴ` onto their
//! complement: the one kernel behind the Conditional FIM (fim-crb, docs/model.md §7), the
//! alternating-projection step (ap-mle, docs/model.md §6) and the Conditional design objectives
//! (beamfocus, docs/model.md §8).
//!
//! Columns are stored column-major in one flat slice: column `j` of an `n × k` block is
//! `cols[j·n..(j+1)·n]`. The arithmetic order is fixed (inner products summed in element order,
//! two full passes over the previous columns, then a division by the residual norm), so every
//! caller gets the same bits.
//!
//! ```
//! use hybrid_array::orth::{orthonormalize, project_out};
//! use num_complex::Complex64 as c64;
//! let mut u = vec![c64::new(1.0, 0.0), c64::new(1.0, 0.0), c64::new(0.0, 0.0), c64::new(1.0, 0.0)];
//! orthonormalize(&mut u, 2, None).unwrap();
//! let mut x = vec![c64::new(0.0, 3.0), c64::new(2.0, 0.0)];
//! project_out(&u, 2, &mut x, None); // span(u) = C² here
//! assert!(x.iter().all(|z| z.norm() < 1e-15));
//! ```

use num_complex::Complex64 as c64;

/// A column whose residual after projecting out the previous ones is at most this fraction of
/// its own norm is dependent ([`OrthoError::DependentColumn`]). docs/decisions.md explains the
/// value: about 4500 machine epsilons (`2⁻⁵²`), well above the rounding residual of an exactly
/// dependent column (`≈ √N_d · 2⁻⁵²`) and far below any geometry the bounds or estimators use.
pub const DEPENDENCE_THRESHOLD: f64 = 1e-12;

/// Why a set of columns has no orthonormal basis.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum OrthoError {
    /// Column `index` has zero or non-finite norm.
    #[error("column {index} has zero or non-finite norm")]
    ZeroColumn {
        /// Index of the column (0-based).
        index: usize,
    },
    /// Column `index` lies in the span of the previous columns: its residual norm is `ratio`
    /// times its norm, `ratio ≤` [`DEPENDENCE_THRESHOLD`] (or not a number).
    #[error("column {index} depends on the previous ones (residual ratio {ratio:.3e})")]
    DependentColumn {
        /// Index of the column (0-based).
        index: usize,
        /// Residual norm over the column's norm.
        ratio: f64,
    },
}

#[inline]
fn dot(x: &[c64], y: &[c64]) -> c64 {
    x.iter().zip(y).map(|(a, b)| a.conj() * b).sum()
}

#[inline]
fn norm(x: &[c64]) -> f64 {
    x.iter().map(|z| z.norm_sqr()).sum::<f64>().sqrt()
}

/// Replaces the `k = cols.len() / n` columns (length `n`, column-major) of `cols` by an
/// orthonormal basis of their span, in place, by classical Gram–Schmidt applied twice
/// ("twice is enough": orthogonal to working precision whenever no column is dependent).
///
/// With `r = Some(R)` (`k × k`, row-major, `R[i·k + j]`), also returns the upper-triangular
/// factor of `A = U R`: `R_ij = u_iᴴ a_j` summed over both passes, `R_jj` the residual norm.
///
/// Errors on the first column that has zero or non-finite norm, or whose residual ratio is at
/// most [`DEPENDENCE_THRESHOLD`]; the columns are then partly overwritten.
///
/// # Panics
/// If `n == 0`, `cols.len()` is not a multiple of `n`, or `r` is shorter than `k²`
/// (programming errors of the caller, never data).
pub fn orthonormalize(cols: &mut [c64], n: usize, mut r: Option<&mut [c64]>) -> Result<(), OrthoError> {
    assert!(
        n > 0 && cols.len().is_multiple_of(n),
        "orthonormalize: {} values are not columns of length {n}",
        cols.len()
    );
    let k = cols.len() / n;
    if let Some(r) = r.as_deref_mut() {
        assert!(r.len() >= k * k, "orthonormalize: R needs {k}² entries");
        r[..k * k].fill(c64::new(0.0, 0.0));
    }
    for j in 0..k {
        let (done, rest) = cols.split_at_mut(j * n);
        let v = &mut rest[..n];
        let norm0 = norm(v);
        if !(norm0 > 0.0 && norm0.is_finite()) {
            return Err(OrthoError::ZeroColumn { index: j });
        }
        for _ in 0..2 {
            for i in 0..j {
                let ui = &done[i * n..(i + 1) * n];
                let p = dot(ui, v);
                if let Some(r) = r.as_deref_mut() {
                    r[i * k + j] += p;
                }
                for (vv, uv) in v.iter_mut().zip(ui) {
                    *vv -= p * uv;
                }
            }
        }
        let nrm = norm(v);
        if !(nrm > DEPENDENCE_THRESHOLD * norm0) {
            return Err(OrthoError::DependentColumn { index: j, ratio: nrm / norm0 });
        }
        if let Some(r) = r.as_deref_mut() {
            r[j * k + j] = c64::new(nrm, 0.0);
        }
        for vv in v.iter_mut() {
            *vv /= nrm;
        }
    }
    Ok(())
}

/// `x ← P⊥ x = (I − U Uᴴ) x` for the orthonormal columns `basis` (length `n`, column-major, as
/// left by [`orthonormalize`]), applied twice for orthogonality to working precision.
///
/// With `coef = Some(c)` (length ≥ the number of columns), also returns `c = Uᴴ x` (summed over
/// both passes), overwriting `c`.
///
/// # Panics
/// If `n == 0`, `basis.len()` is not a multiple of `n`, `x.len() != n`, or `coef` is too short.
pub fn project_out(basis: &[c64], n: usize, x: &mut [c64], mut coef: Option<&mut [c64]>) {
    assert!(n > 0 && basis.len().is_multiple_of(n) && x.len() == n, "project_out: shapes");
    let k = basis.len() / n;
    if let Some(c) = coef.as_deref_mut() {
        assert!(c.len() >= k, "project_out: coef needs {k} entries");
        c[..k].fill(c64::new(0.0, 0.0));
    }
    for _ in 0..2 {
        for i in 0..k {
            let ui = &basis[i * n..(i + 1) * n];
            let p = dot(ui, x);
            if let Some(c) = coef.as_deref_mut() {
                c[i] += p;
            }
            for (xv, uv) in x.iter_mut().zip(ui) {
                *xv -= p * uv;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use faer::Mat;
    use faer::linalg::solvers::DenseSolveCore;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn random_cols(n: usize, k: usize, seed: u64) -> Vec<c64> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..n * k).map(|_| c64::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0))).collect()
    }

    fn mat(cols: &[c64], n: usize) -> Mat<c64> {
        Mat::from_fn(n, cols.len() / n, |i, j| cols[j * n + i])
    }

    #[test]
    fn basis_is_orthonormal_to_1e_15_and_r_reproduces_a() {
        for (n, k, seed) in [(8, 1, 1), (8, 3, 2), (8, 7, 3), (16, 8, 4), (4, 4, 5)] {
            let a = random_cols(n, k, seed);
            let mut u = a.clone();
            let mut r = vec![c64::new(9.0, 9.0); k * k];
            orthonormalize(&mut u, n, Some(&mut r)).unwrap();
            let um = mat(&u, n);
            let g = um.adjoint() * &um;
            for i in 0..k {
                for j in 0..k {
                    let want = if i == j { 1.0 } else { 0.0 };
                    let e = (g[(i, j)] - c64::new(want, 0.0)).norm();
                    assert!(e <= 1e-15, "n={n} k={k}: |UᴴU − I|_{i}{j} = {e:e}");
                }
            }
            // A = U R with R upper triangular, real positive diagonal.
            let rm = Mat::from_fn(k, k, |i, j| r[i * k + j]);
            let ur = &um * &rm;
            let am = mat(&a, n);
            for i in 0..n {
                for j in 0..k {
                    assert!((ur[(i, j)] - am[(i, j)]).norm() <= 1e-14, "A ≠ UR at ({i},{j})");
                }
            }
            for i in 0..k {
                assert!(r[i * k + i].re > 0.0 && r[i * k + i].im == 0.0);
                for j in 0..i {
                    assert_eq!(r[i * k + j], c64::new(0.0, 0.0));
                }
            }
        }
    }

    #[test]
    fn projection_matches_dense_complement() {
        let (n, k) = (8, 3);
        let a = random_cols(n, k, 7);
        let am = mat(&a, n);
        // Dense P⊥ = I − A (AᴴA)⁻¹ Aᴴ through faer's LU.
        let gram = am.adjoint() * &am;
        let inv = gram.partial_piv_lu().inverse();
        let p = Mat::<c64>::identity(n, n) - &am * inv * am.adjoint();
        let mut u = a.clone();
        orthonormalize(&mut u, n, None).unwrap();
        for seed in 10..14 {
            let x0 = random_cols(n, 1, seed);
            let mut x = x0.clone();
            let mut c = vec![c64::new(0.0, 0.0); k];
            project_out(&u, n, &mut x, Some(&mut c));
            let want = &p * mat(&x0, n);
            for i in 0..n {
                let e = (x[i] - want[(i, 0)]).norm();
                assert!(e <= 1e-14, "P⊥x differs from the dense form by {e:e} at {i}");
            }
            // x0 = U c + P⊥ x0.
            for i in 0..n {
                let recon: c64 = (0..k).map(|j| u[j * n + i] * c[j]).sum::<c64>() + x[i];
                assert!((recon - x0[i]).norm() <= 1e-14);
            }
        }
    }

    #[test]
    fn dependent_and_zero_columns_are_typed_errors() {
        let n = 8;
        let mut a = random_cols(n, 3, 21);
        // Column 2 = 2·col0 − i·col1 (+ a perturbation of 1e-14 relative: still dependent).
        for i in 0..n {
            a[2 * n + i] = a[i] * 2.0 - c64::new(0.0, 1.0) * a[n + i] + c64::new(1e-14, 0.0);
        }
        match orthonormalize(&mut a.clone(), n, None) {
            Err(OrthoError::DependentColumn { index: 2, ratio }) => assert!(ratio <= DEPENDENCE_THRESHOLD),
            other => panic!("expected a dependent column 2, got {other:?}"),
        }
        // A perturbation of 1e-6 relative is independent.
        for i in 0..n {
            a[2 * n + i] += c64::new(0.0, 1e-6 * (i as f64 + 1.0));
        }
        orthonormalize(&mut a.clone(), n, None).unwrap();
        let mut z = random_cols(n, 2, 22);
        z[n..].fill(c64::new(0.0, 0.0));
        assert_eq!(orthonormalize(&mut z, n, None), Err(OrthoError::ZeroColumn { index: 1 }));
        let mut nan = random_cols(n, 2, 23);
        nan[3] = c64::new(f64::NAN, 0.0);
        assert_eq!(orthonormalize(&mut nan, n, None), Err(OrthoError::ZeroColumn { index: 0 }));
    }
}
