//! Position error bounds from a Fisher information matrix (docs/model.md §7): total and per-user PEB,
//! polar standard deviations; singular or ill-conditioned FIMs give a typed error, never NaN.

#![allow(non_snake_case)]

use faer::{Mat, Side};

use crate::{CrbError, FisherInfo};

/// Largest condition number (after diagonal equilibration) that is inverted: beyond it fewer
/// than ~3 significant digits of the bound would survive in `f64` (`1/ε ≈ 4.5·10¹⁵`).
pub const MAX_CONDITION: f64 = 1e12;

/// Position error bounds of all users, metres, and polar standard deviations.
#[derive(Debug, Clone, PartialEq)]
pub struct PositionErrorBound {
    /// `sqrt(tr F_E⁻¹)` over all users: bounds `sqrt(Σ_k E|p_k − p̂_k|²)`.
    pub total_m: f64,
    /// Per user `sqrt` of the trace of its `2×2` block of `F_E⁻¹`.
    pub per_user_m: Vec<f64>,
    /// `(1/K) Σ_k PEB_k`: the bound on the RMSE of docs/model.md §9.
    pub user_mean_m: f64,
    /// `sqrt([F⁻¹]_{d_k d_k})`, metres.
    pub std_range_m: Vec<f64>,
    /// `sqrt([F⁻¹]_{θ_k θ_k})`, radians.
    pub std_angle_rad: Vec<f64>,
}

impl FisherInfo {
    /// `F⁻¹` (polar CRB), by a symmetric eigendecomposition of the equilibrated FIM
    /// `D^{-1/2} F D^{-1/2}`, `D = diag(F)`.
    ///
    /// Errors with [`CrbError::SingularFim`] if a diagonal entry is not positive, an eigenvalue
    /// is not positive, or the condition number exceeds [`MAX_CONDITION`].
    pub fn crb_polar(&self) -> Result<Mat<f64>, CrbError> {
        equilibrated_inverse(self.polar())
    }

    /// `F_E⁻¹ = T F⁻¹ Tᵀ`, `T = ∂p/∂η = J⁻¹` (Cartesian CRB, `[x.., y..]` ordering).
    pub fn crb_cartesian(&self) -> Result<Mat<f64>, CrbError> {
        let C = self.crb_polar()?;
        let k = self.users().len();
        let mut T = Mat::zeros(2 * k, 2 * k);
        for (i, u) in self.users().iter().enumerate() {
            let t = u.jacobian_cartesian_wrt_polar();
            T[(i, i)] = t[0][0];
            T[(i, k + i)] = t[0][1];
            T[(k + i, i)] = t[1][0];
            T[(k + i, k + i)] = t[1][1];
        }
        Ok(&T * &C * T.transpose())
    }

    /// Total and per-user PEB with polar standard deviations (docs/model.md §7).
    pub fn peb(&self) -> Result<PositionErrorBound, CrbError> {
        let Cp = self.crb_polar()?;
        let Ce = self.crb_cartesian()?;
        let k = self.users().len();
        let per_user_m: Vec<f64> = (0..k).map(|i| (Ce[(i, i)] + Ce[(k + i, k + i)]).sqrt()).collect();
        let total_m = (0..2 * k).map(|i| Ce[(i, i)]).sum::<f64>().sqrt();
        Ok(PositionErrorBound {
            total_m,
            user_mean_m: per_user_m.iter().sum::<f64>() / k as f64,
            per_user_m,
            std_range_m: (0..k).map(|i| Cp[(i, i)].sqrt()).collect(),
            std_angle_rad: (0..k).map(|i| Cp[(k + i, k + i)].sqrt()).collect(),
        })
    }
}

/// `F⁻¹` of a symmetric FIM by a symmetric eigendecomposition of the equilibrated FIM
/// `D^{-1/2} F D^{-1/2}`, `D = diag(F)` (the inversion of [`FisherInfo::crb_polar`], shared with
/// the planar bound of docs/model.md §10); the errors of [`FisherInfo::crb_polar`].
pub(crate) fn equilibrated_inverse(F: &Mat<f64>) -> Result<Mat<f64>, CrbError> {
    let p = F.nrows();
    if (0..p).any(|i| (0..p).any(|j| !F[(i, j)].is_finite())) {
        return Err(CrbError::SingularFim { cond: f64::INFINITY, reason: "the FIM has non-finite entries" });
    }
    let dg: Vec<f64> = (0..p).map(|i| F[(i, i)]).collect();
    if dg.iter().any(|&v| v <= 0.0) {
        return Err(CrbError::SingularFim {
            cond: f64::INFINITY,
            reason: "a parameter carries no information (zero diagonal entry)",
        });
    }
    let s: Vec<f64> = dg.iter().map(|v| 1.0 / v.sqrt()).collect();
    let E = Mat::from_fn(p, p, |i, j| 0.5 * (F[(i, j)] + F[(j, i)]) * s[i] * s[j]);
    let evd = E.self_adjoint_eigen(Side::Lower).map_err(|_| CrbError::SingularFim {
        cond: f64::INFINITY,
        reason: "the eigendecomposition did not converge",
    })?;
    let lam: Vec<f64> = (0..p).map(|i| evd.S()[i]).collect();
    let (lo, hi) = (lam[0], lam[p - 1]);
    if lo <= 0.0 {
        return Err(CrbError::SingularFim {
            cond: f64::INFINITY,
            reason: "the FIM is not positive definite",
        });
    }
    let cond = hi / lo;
    if cond > MAX_CONDITION {
        return Err(CrbError::SingularFim { cond, reason: "parameters are nearly unidentifiable" });
    }
    let U = evd.U();
    Ok(Mat::from_fn(p, p, |i, j| s[i] * s[j] * (0..p).map(|q| U[(i, q)] * U[(j, q)] / lam[q]).sum::<f64>()))
}
