//! Both bounds on a planar array with 3-D users (docs/model.md §10): KnownPilot and Conditional
//! with three parameters per user `η = [d_0..d_{K−1}, θ_0..θ_{K−1}, φ_0..φ_{K−1}]` when
//! `rows ≥ 2`, the Cartesian FIM `F_E = Jᵀ F J` and the Cartesian CRB `G C_η Gᵀ`
//! (`G = ∂p/∂η`, `C_η` the inverse of the equilibrated polar FIM), per-user 3-D PEBs.
//!
//! With `rows = 1` the elevation is not a parameter (users must have `φ = 0`) and every number
//! is the linear bound's, bit for bit: the FIM is computed by [`FimWorkspace::fim_into`] on the
//! row and its PEB by [`FisherInfo::peb`] (docs/model.md §10; docs/decisions.md entry 46).
//!
//! The Conditional numerics of docs/model.md §7 carry over: `(P⊥Ḋ)ᴴ(P⊥Ḋ)` from an orthonormal
//! basis of `Ā_m` (`hybrid_array::orth`), with the 3-D curvature-only range column
//! `∂d_{k,n}/∂d − 1 = −(ρ_n² + u_n δ_n)/(d_{k,n}(d_{k,n} + d))`.

#![allow(non_snake_case)]

use faer::{Mat, c64};
use hybrid_array::{
    CombineScratch, Combiner, PlanarCombinedSteering, RangeColumn, orthonormalize, project_out,
};
use nf_channel::steering::{common_phase, path_gain, wavenumber};
use nf_channel::{ChannelError, PlanarGeometry, PlanarScenario, Polar, Spherical, Ura};

use crate::peb::equilibrated_inverse;
use crate::{Bound, CrbError, FimWorkspace, FisherInfo, PilotModel, PositionErrorBound};

/// A Fisher information matrix of a planar array in polar parameters: `P = 3` per user
/// `[d.., θ.., φ..]` when `rows ≥ 2`, `P = 2` `[d.., θ..]` when `rows = 1` (units 1/m², 1/(m·rad),
/// 1/rad²), with the users it was computed at.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanarFisherInfo {
    users: Vec<Spherical>,
    per_user: usize,
    polar: Mat<f64>,
}

/// Position error bounds of a planar array, metres, and polar standard deviations.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanarPositionErrorBound {
    /// `sqrt(tr C_E)` over all users, `C_E = G C_η Gᵀ`.
    pub total_m: f64,
    /// Per user `sqrt` of the trace of its `3×3` (`2×2` when `rows = 1`) block of `C_E`.
    pub per_user_m: Vec<f64>,
    /// `(1/K) Σ_k PEB_k`: the bound on the RMSE of docs/model.md §9.
    pub user_mean_m: f64,
    /// `sqrt([C_η]_{d_k d_k})`, metres.
    pub std_range_m: Vec<f64>,
    /// `sqrt([C_η]_{θ_k θ_k})`, radians.
    pub std_azimuth_rad: Vec<f64>,
    /// `sqrt([C_η]_{φ_k φ_k})`, radians; `None` when `rows = 1` (no elevation parameter).
    pub std_elevation_rad: Option<Vec<f64>>,
}

impl From<PositionErrorBound> for PlanarPositionErrorBound {
    fn from(p: PositionErrorBound) -> Self {
        Self {
            total_m: p.total_m,
            per_user_m: p.per_user_m,
            user_mean_m: p.user_mean_m,
            std_range_m: p.std_range_m,
            std_azimuth_rad: p.std_angle_rad,
            std_elevation_rad: None,
        }
    }
}

impl PlanarFisherInfo {
    /// Wraps a `PK × PK` polar FIM computed elsewhere (`P = per_user`, ordering as above).
    ///
    /// # Panics
    /// If `per_user` is not 2 or 3 or the matrix is not `PK × PK`.
    #[track_caller]
    pub fn from_polar(users: Vec<Spherical>, per_user: usize, polar: Mat<f64>) -> Self {
        assert!(per_user == 2 || per_user == 3, "2 or 3 parameters per user");
        let p = per_user * users.len();
        assert_eq!((polar.nrows(), polar.ncols()), (p, p), "FIM must be PK × PK");
        Self { users, per_user, polar }
    }

    /// The linear FIM as a planar one (`P = 2`, `φ = 0`).
    pub fn from_linear(f: &FisherInfo) -> Self {
        let users = f.users().iter().map(|&u| Spherical::from_polar(u)).collect();
        Self { users, per_user: 2, polar: f.polar().clone() }
    }

    /// The users.
    pub fn users(&self) -> &[Spherical] {
        &self.users
    }

    /// Parameters per user (3, or 2 on a one-row array).
    pub fn params_per_user(&self) -> usize {
        self.per_user
    }

    /// The polar FIM `F`.
    pub fn polar(&self) -> &Mat<f64> {
        &self.polar
    }

    /// The linear [`FisherInfo`] when `P = 2`.
    pub fn as_linear(&self) -> Option<FisherInfo> {
        (self.per_user == 2).then(|| {
            FisherInfo::from_polar(self.users.iter().map(|u| u.azimuthal()).collect(), self.polar.clone())
        })
    }

    /// Block-diagonal-by-user Jacobian from per-user `P × P` blocks (`[a][b]` → row `a·K + k`,
    /// column `b·K + k`).
    fn per_user_blocks(&self, block: impl Fn(Spherical) -> [[f64; 3]; 3]) -> Mat<f64> {
        let (k, p) = (self.users.len(), self.per_user);
        let mut M = Mat::zeros(p * k, p * k);
        for (i, &u) in self.users.iter().enumerate() {
            let b = block(u);
            for a in 0..p {
                for c in 0..p {
                    M[(a * k + i, c * k + i)] = b[a][c];
                }
            }
        }
        M
    }

    /// `J = ∂η/∂p` (rows `[d.., θ.., φ..]`, columns `[x.., y.., z..]`; the 2-D one when `P = 2`),
    /// docs/model.md §10.
    pub fn jacobian(&self) -> Mat<f64> {
        if self.per_user == 2 {
            return self.per_user_blocks(|u| lift(u.azimuthal().jacobian_polar_wrt_cartesian()));
        }
        self.per_user_blocks(|u| u.jacobian_spherical_wrt_cartesian())
    }

    /// `G = ∂p/∂η` (rows `[x.., y.., z..]`, columns `[d.., θ.., φ..]`), the inverse of
    /// [`PlanarFisherInfo::jacobian`].
    pub fn jacobian_inverse(&self) -> Mat<f64> {
        if self.per_user == 2 {
            return self.per_user_blocks(|u| lift(u.azimuthal().jacobian_cartesian_wrt_polar()));
        }
        self.per_user_blocks(|u| u.jacobian_cartesian_wrt_spherical())
    }

    /// The Cartesian FIM `F_E = Jᵀ F J` (docs/model.md §10). For bounds use
    /// [`PlanarFisherInfo::crb_cartesian`]: inverting `F_E` directly loses digits.
    pub fn cartesian(&self) -> Mat<f64> {
        let J = self.jacobian();
        J.transpose() * &self.polar * &J
    }

    /// `C_η = F⁻¹` by the equilibrated symmetric eigendecomposition of [`FisherInfo::crb_polar`]
    /// (same errors).
    pub fn crb_polar(&self) -> Result<Mat<f64>, CrbError> {
        equilibrated_inverse(&self.polar)
    }

    /// The Cartesian CRB `C_E = G C_η Gᵀ` (docs/model.md §10 numerics), `[x.., y.., z..]`.
    pub fn crb_cartesian(&self) -> Result<Mat<f64>, CrbError> {
        if let Some(lin) = self.as_linear() {
            return lin.crb_cartesian();
        }
        let C = self.crb_polar()?;
        let G = self.jacobian_inverse();
        Ok(&G * &C * G.transpose())
    }

    /// Total, per-user and user-averaged PEB with polar standard deviations (docs/model.md §10);
    /// with `P = 2` exactly [`FisherInfo::peb`].
    pub fn peb(&self) -> Result<PlanarPositionErrorBound, CrbError> {
        if let Some(lin) = self.as_linear() {
            return lin.peb().map(Into::into);
        }
        let Cp = self.crb_polar()?;
        let G = self.jacobian_inverse();
        let Ce = &G * &Cp * G.transpose();
        let k = self.users.len();
        let per_user_m: Vec<f64> =
            (0..k).map(|i| (Ce[(i, i)] + Ce[(k + i, k + i)] + Ce[(2 * k + i, 2 * k + i)]).sqrt()).collect();
        let total_m = (0..3 * k).map(|i| Ce[(i, i)]).sum::<f64>().sqrt();
        let sd = |o: usize| (0..k).map(|i| Cp[(o + i, o + i)].sqrt()).collect::<Vec<f64>>();
        Ok(PlanarPositionErrorBound {
            total_m,
            user_mean_m: per_user_m.iter().sum::<f64>() / k as f64,
            per_user_m,
            std_range_m: sd(0),
            std_azimuth_rad: sd(k),
            std_elevation_rad: Some(sd(2 * k)),
        })
    }
}

/// A `2×2` block in the top-left corner of a `3×3` one.
fn lift(b: [[f64; 2]; 2]) -> [[f64; 3]; 3] {
    [[b[0][0], b[0][1], 0.0], [b[1][0], b[1][1], 0.0], [0.0; 3]]
}

/// Reusable buffers for repeated planar FIM evaluations.
#[derive(Debug, Clone, Default)]
pub struct PlanarFimWorkspace {
    linear: FimWorkspace,
    geoms: Vec<PlanarGeometry>,
    steer: Vec<PlanarCombinedSteering>,
    scratch: CombineScratch,
    y: Vec<c64>,
    u: Vec<c64>,
    w: Vec<c64>,
}

impl PlanarFimWorkspace {
    /// An empty workspace.
    pub fn new() -> Self {
        Self::default()
    }

    /// The FIM of `bound` for `users` of `ura` through `comb` with noise variances `noise_var`
    /// (one per subcarrier), docs/model.md §7 and §10:
    /// KnownPilot `F = (2/(N_t N_s)) Σ_m σ_m⁻² Re{(G_mᴴ Q_mᴴ Q_m G_m) ∘ P̃}`, Conditional
    /// `F = (2/(N_t N_s)) Σ_m σ_m⁻² Re{(Ḋ_mᴴ P⊥_m Ḋ_m) ∘ Π̃_m}` with the columns of each user's
    /// `d`, `θ` and (when `rows ≥ 2`) `φ`.
    ///
    /// With `rows = 1` every user must have `φ = 0`
    /// ([`ChannelError::ElevationWithoutRows`] otherwise) and the result is
    /// [`FimWorkspace::fim`] on the row, bit for bit.
    pub fn fim(
        &mut self,
        ura: &Ura,
        comb: &Combiner,
        users: &[Spherical],
        noise_var: &[f64],
        bound: Bound,
        pilots: PilotModel<'_>,
    ) -> Result<PlanarFisherInfo, CrbError> {
        if !ura.is_planar() {
            if let Some((user, u)) = users.iter().enumerate().find(|(_, u)| u.elevation_rad != 0.0) {
                return Err(
                    ChannelError::ElevationWithoutRows { user, elevation_rad: u.elevation_rad }.into()
                );
            }
            let polar: Vec<Polar> = users.iter().map(|u| u.azimuthal()).collect();
            let f = self.linear.fim(&ura.row(), comb, &polar, noise_var, bound, pilots)?;
            return Ok(PlanarFisherInfo::from_linear(&f));
        }
        self.fim_general(ura, comb, users, noise_var, bound, pilots, 3)
    }

    /// The 3-D computation with `per_user` parameters per user (3, or 2 to drop the elevation):
    /// what [`PlanarFimWorkspace::fim`] runs for `rows ≥ 2`. Public so that tests can run it on a
    /// one-row array against the linear code (with `per_user = 2`).
    #[doc(hidden)]
    #[allow(clippy::too_many_arguments)]
    pub fn fim_general(
        &mut self,
        ura: &Ura,
        comb: &Combiner,
        users: &[Spherical],
        noise_var: &[f64],
        bound: Bound,
        pilots: PilotModel<'_>,
        per_user: usize,
    ) -> Result<PlanarFisherInfo, CrbError> {
        if !(per_user == 2 || per_user == 3) {
            return Err(CrbError::InvalidParameter {
                name: "parameters per user",
                value: per_user as f64,
                constraint: "must be 2 or 3",
            });
        }
        let k_users = users.len();
        let part = comb.partition();
        let nd = part.rf_chains();
        let np = per_user * k_users;
        let mm = comb.subcarriers();
        if k_users == 0 {
            return Err(ChannelError::NoUsers.into());
        }
        if part.elements() != ura.elements() {
            return Err(CrbError::Mismatch {
                what: "combiner elements vs array elements",
                expected: ura.elements(),
                got: part.elements(),
            });
        }
        if noise_var.len() != mm {
            return Err(CrbError::Mismatch {
                what: "noise variances vs subcarriers",
                expected: mm,
                got: noise_var.len(),
            });
        }
        let gram = pilot_gram(pilots, k_users)?;
        if bound == Bound::Conditional && k_users >= nd {
            return Err(CrbError::NotIdentifiable { users: k_users, rf_chains: nd });
        }
        let col = match bound {
            Bound::KnownPilot => RangeColumn::Full,
            Bound::Conditional => RangeColumn::Curvature,
            Bound::PilotGain | Bound::PilotClock => {
                return Err(CrbError::UnsupportedBound {
                    bound: bound.name(),
                    context: "on planar arrays with elevation yet (docs/model.md §10, §11)",
                });
            }
        };
        // Past the check above the bound is KnownPilot or Conditional.
        let known = bound == Bound::KnownPilot;
        let elevation = per_user == 3;
        self.geoms.resize_with(k_users, Default::default);
        self.steer.resize_with(k_users, Default::default);
        for k in 0..k_users {
            self.geoms[k].update(ura, users[k]);
            comb.combine_planar_user(&self.geoms[k], col, elevation, &mut self.steer[k], &mut self.scratch);
        }
        self.y.resize(nd * np, c64::new(0.0, 0.0));
        self.u.resize(nd * k_users, c64::new(0.0, 0.0));
        self.w.resize(k_users * k_users, c64::new(0.0, 0.0));
        let mut out = vec![0.0; np * np];
        let gain = comb.gain();
        for m in 0..mm {
            let f = comb.frequencies_hz()[m];
            let km = wavenumber(f);
            let cm = 2.0 / (gain * noise_var[m]);
            for a in 0..k_users {
                for b in 0..k_users {
                    let amp = if known {
                        1.0
                    } else {
                        path_gain(f, users[a].range_m) * path_gain(f, users[b].range_m)
                    };
                    self.w[a * k_users + b] = gram[(a, b)] * amp;
                }
            }
            let mj = c64::new(0.0, -km);
            for k in 0..k_users {
                let d = users[k].range_m;
                let rho = common_phase(f, d);
                let st = &self.steer[k];
                let (q0, q1, q2) = (st.phasor(m), st.range_weighted(m), st.azimuth_weighted(m));
                let q3 = st.elevation_weighted(m);
                // Columns: d_k at k, θ_k at K + k, φ_k at 2K + k.
                let scale = if known { rho * path_gain(f, d) } else { rho };
                for i in 0..nd {
                    let yd =
                        if known { scale * (q0[i] * (-1.0 / d) + mj * q1[i]) } else { scale * mj * q1[i] };
                    self.y[k * nd + i] = yd;
                    self.y[(k_users + k) * nd + i] = scale * mj * q2[i];
                    if let Some(q3) = q3 {
                        self.y[(2 * k_users + k) * nd + i] = scale * mj * q3[i];
                    }
                }
                if bound == Bound::Conditional {
                    for i in 0..nd {
                        self.u[k * nd + i] = rho * q0[i];
                    }
                }
            }
            if bound == Bound::Conditional {
                orthonormalize(&mut self.u[..k_users * nd], nd, None)
                    .map_err(|_| CrbError::DependentSteering { subcarrier: m })?;
                for j in 0..np {
                    project_out(&self.u[..k_users * nd], nd, &mut self.y[j * nd..(j + 1) * nd], None);
                }
            }
            for i in 0..np {
                for j in i..np {
                    let yi = &self.y[i * nd..(i + 1) * nd];
                    let yj = &self.y[j * nd..(j + 1) * nd];
                    let g: c64 = yi.iter().zip(yj).map(|(a, b)| a.conj() * b).sum();
                    let v = cm * (g * self.w[(i % k_users) * k_users + (j % k_users)]).re;
                    out[i * np + j] += v;
                    if j != i {
                        out[j * np + i] += v;
                    }
                }
            }
        }
        Ok(PlanarFisherInfo::from_polar(
            users.to_vec(),
            per_user,
            Mat::from_fn(np, np, |i, j| out[i * np + j]),
        ))
    }
}

/// The pilot Gram `P` of docs/model.md §7 (`L·I` in the expected form).
fn pilot_gram(pilots: PilotModel<'_>, k_users: usize) -> Result<Mat<c64>, CrbError> {
    match pilots {
        PilotModel::Expected { snapshots } => {
            if snapshots == 0 {
                return Err(CrbError::InvalidParameter {
                    name: "snapshots",
                    value: 0.0,
                    constraint: "must be >= 1",
                });
            }
            Ok(Mat::from_fn(k_users, k_users, |a, b| {
                c64::new(if a == b { snapshots as f64 } else { 0.0 }, 0.0)
            }))
        }
        PilotModel::Realized(p) => {
            if p.users() != k_users {
                return Err(CrbError::Mismatch {
                    what: "pilot users vs users",
                    expected: k_users,
                    got: p.users(),
                });
            }
            Ok(p.gram())
        }
    }
}

/// The FIM of `bound` for a planar scenario's users, its noise variances (docs/model.md §5) and
/// `pilots` (docs/model.md §10).
///
/// ```
/// use fim_crb::{Bound, planar_expected_fim};
/// use hybrid_array::{AnalogConfig, Combiner, Partition};
/// use nf_channel::PlanarScenario;
/// let sc = PlanarScenario::ura_c();
/// let q = Combiner::new(&AnalogConfig::unit(Partition::new(1024, 16, 8).unwrap(), 5e-9).unwrap(), sc.band());
/// let f = planar_expected_fim(&sc, &q, Bound::KnownPilot).unwrap();
/// assert_eq!(f.polar().nrows(), 6); // 3 parameters per user
/// let peb = f.peb().unwrap();
/// assert!(peb.total_m > 0.0 && peb.std_elevation_rad.is_some());
/// ```
pub fn planar_fisher_information(
    sc: &PlanarScenario,
    comb: &Combiner,
    bound: Bound,
    pilots: PilotModel<'_>,
) -> Result<PlanarFisherInfo, CrbError> {
    if comb.subcarriers() != sc.band().subcarriers() {
        return Err(CrbError::Mismatch {
            what: "combiner subcarriers vs band subcarriers",
            expected: sc.band().subcarriers(),
            got: comb.subcarriers(),
        });
    }
    PlanarFimWorkspace::new().fim(sc.ura(), comb, sc.users(), &sc.noise_variances(), bound, pilots)
}

/// The planar FIM with the expected pilot Gram and the scenario's `L`.
pub fn planar_expected_fim(
    sc: &PlanarScenario,
    comb: &Combiner,
    bound: Bound,
) -> Result<PlanarFisherInfo, CrbError> {
    planar_fisher_information(sc, comb, bound, PilotModel::Expected { snapshots: sc.snapshots() })
}
