//! The Fisher information of docs/model.md §7: the KnownPilot bound (paper eqs. (29)–(32)) and
//! the Conditional (Stoica–Nehorai) bound that matches the estimator of §6.

#![allow(non_snake_case)]

use faer::{Mat, c64};
use hybrid_array::{CombineScratch, CombinedSteering, Combiner, RangeColumn, orthonormalize, project_out};
use nf_channel::steering::{common_phase, path_gain, wavenumber};
use nf_channel::{Pilots, Polar, RangeDerivative, Scenario, Ula, UserGeometry};

use crate::CrbError;
use crate::pilot::{self, PilotScratch};

/// Which bound: the named bounds of docs/model.md §7 and §11. From tightest to loosest (each
/// one's nuisances contain the previous one's, docs/model.md §11):
/// `KnownPilot ≤ PilotGain ≤ PilotClock ≤ Conditional` in PEB, for every setting.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Bound {
    /// Pilots, amplitudes and carrier phase known (the paper's CRB, eqs. (29)–(32)).
    KnownPilot,
    /// Each user's complex amplitude per subcarrier and snapshot is an unknown nuisance
    /// (deterministic Stoica–Nehorai form): the bound that Algorithm 1 is compared with.
    Conditional,
    /// Pilots and transmit times known, one unknown complex gain per user common to all
    /// subcarriers and snapshots (nuisances `Re g_k`, `Im g_k`; docs/model.md §11): carrier-phase
    /// ranging is lost, group-delay ranging over the band remains.
    PilotGain,
    /// As [`Bound::PilotGain`] plus an unknown clock offset `δ_k` per user (docs/model.md §11):
    /// range comes from the wavefront curvature only. With one subcarrier it is
    /// [`Bound::PilotGain`] (the offset is then a phase, which the gain absorbs).
    PilotClock,
}

impl Bound {
    /// Every bound, tightest first (the order of docs/model.md §11).
    pub const ALL: [Bound; 4] = [Bound::KnownPilot, Bound::PilotGain, Bound::PilotClock, Bound::Conditional];

    /// The CLI name: `known-pilot`, `pilot-gain`, `pilot-clock` or `conditional`.
    pub fn name(self) -> &'static str {
        match self {
            Bound::KnownPilot => "known-pilot",
            Bound::Conditional => "conditional",
            Bound::PilotGain => "pilot-gain",
            Bound::PilotClock => "pilot-clock",
        }
    }

    /// Whether it is one of the pilot-aware bounds of docs/model.md §11.
    pub fn uses_pilots(self) -> bool {
        matches!(self, Bound::PilotGain | Bound::PilotClock)
    }

    /// The range column of the combined-steering kernel the bound is formed with: the true one
    /// (KnownPilot, PilotGain) or only its wavefront-curvature part, whose difference lies in the
    /// span of the nuisances (Conditional, PilotClock; docs/model.md §7, §11 numerics).
    pub fn range_column(self) -> RangeColumn {
        match self {
            Bound::KnownPilot | Bound::PilotGain => RangeColumn::Full,
            Bound::Conditional | Bound::PilotClock => RangeColumn::Curvature,
        }
    }
}

nf_channel::impl_named!(Bound);

/// How the pilot sequence enters the FIM (docs/model.md §7).
#[derive(Debug, Clone, Copy)]
pub enum PilotModel<'a> {
    /// The expected pilot Gram `P = L·I` (and `Π_m = L·diag(α_{m,k}²)`), `L` snapshots.
    Expected {
        /// Number of snapshots `L`.
        snapshots: usize,
    },
    /// A realized pilot sequence: `P_{ab} = Σ_l c_a(l)* c_b(l)`, `Π_m = [α_a α_b P_{ab}]`.
    Realized(&'a Pilots),
}

/// A Fisher information matrix in polar parameters `η = [d_0..d_{K−1}, θ_0..θ_{K−1}]`
/// (units: 1/m², 1/(m·rad), 1/rad²), with the users it was computed at.
#[derive(Debug, Clone, PartialEq)]
pub struct FisherInfo {
    users: Vec<Polar>,
    polar: Mat<f64>,
}

impl FisherInfo {
    /// Wraps a `2K × 2K` polar FIM computed elsewhere (ordering as above).
    ///
    /// # Panics
    /// If the matrix is not `2K × 2K`.
    #[track_caller]
    pub fn from_polar(users: Vec<Polar>, polar: Mat<f64>) -> Self {
        let p = 2 * users.len();
        assert_eq!((polar.nrows(), polar.ncols()), (p, p), "FIM must be 2K × 2K");
        Self { users, polar }
    }

    /// The users.
    pub fn users(&self) -> &[Polar] {
        &self.users
    }

    /// The polar FIM `F`.
    pub fn polar(&self) -> &Mat<f64> {
        &self.polar
    }

    /// The Jacobian `J = ∂η/∂p` (`2K × 2K`, rows `[d.., θ..]`, columns `[x.., y..]`, docs/model.md §3).
    pub fn jacobian(&self) -> Mat<f64> {
        let k = self.users.len();
        let mut J = Mat::zeros(2 * k, 2 * k);
        for (i, u) in self.users.iter().enumerate() {
            let j = u.jacobian_polar_wrt_cartesian();
            J[(i, i)] = j[0][0];
            J[(i, k + i)] = j[0][1];
            J[(k + i, i)] = j[1][0];
            J[(k + i, k + i)] = j[1][1];
        }
        J
    }

    /// The Cartesian FIM `F_E = Jᵀ F J` in `p = [x_0..x_{K−1}, y_0..y_{K−1}]` (docs/model.md §3, §13.6).
    pub fn cartesian(&self) -> Mat<f64> {
        let J = self.jacobian();
        J.transpose() * &self.polar * &J
    }
}

/// Reusable buffers for repeated FIM evaluations (maps, design loops): after the first call
/// nothing is allocated per evaluation.
#[derive(Debug, Clone, Default)]
pub struct FimWorkspace {
    geoms: Vec<UserGeometry>,
    steer: Vec<CombinedSteering>,
    scratch: CombineScratch,
    /// `N_d × 2K` column-major derivative block of one subcarrier.
    y: Vec<c64>,
    /// `N_d × K` orthonormal basis of the effective steering vectors (Conditional).
    u: Vec<c64>,
    w: Vec<c64>,
    /// Stacked nuisance and position columns of the pilot-aware bounds.
    pilot: PilotScratch,
    /// `sqrt(c_m)` per subcarrier (pilot-aware bounds).
    weights: Vec<f64>,
}

impl FimWorkspace {
    /// An empty workspace.
    pub fn new() -> Self {
        Self::default()
    }

    /// The FIM of `bound` for `users` through `comb` with noise variances `noise_var` (one per
    /// subcarrier), written row-major into `out` (`2K × 2K`).
    ///
    /// KnownPilot: `F = (2/(N_t N_s)) Σ_m σ_m⁻² Re{(G_mᴴ Q_mᴴ Q_m G_m) ∘ P̃}`.
    /// Conditional: `F = (2/(N_t N_s)) Σ_m σ_m⁻² Re{(Ḋ_mᴴ P⊥_m Ḋ_m) ∘ Π̃_m}`, formed as
    /// `(P⊥Ḋ)ᴴ(P⊥Ḋ)` from an orthonormal basis of `Ā_m` (`hybrid_array::orth`: classical
    /// Gram–Schmidt, twice) with the curvature-only range column (docs/model.md §7, numerics).
    /// PilotGain and PilotClock: the Schur complement of the nuisances (`Re g_k`, `Im g_k` and for
    /// PilotClock the clock offset `δ_k`) in `F = (2/(N_t N_s)) Σ_m σ_m⁻² Σ_l Re{(∂μ_m(l))ᴴ ∂μ_m(l)}`,
    /// formed by projection onto an orthonormal basis of the nuisance columns stacked over the
    /// subcarriers (and the pilot factor for realised pilots), in their real embedding
    /// (docs/model.md §11; the module `pilot`). They need no `K < N_d`.
    #[allow(clippy::too_many_arguments)]
    pub fn fim_into(
        &mut self,
        ula: &Ula,
        comb: &Combiner,
        users: &[Polar],
        noise_var: &[f64],
        bound: Bound,
        pilots: PilotModel<'_>,
        out: &mut [f64],
    ) -> Result<(), CrbError> {
        let k_users = users.len();
        let part = comb.partition();
        let nd = part.rf_chains();
        let np = 2 * k_users;
        let mm = comb.subcarriers();
        if part.elements() != ula.elements() {
            return Err(CrbError::Mismatch {
                what: "combiner elements vs array elements",
                expected: ula.elements(),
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
        if out.len() != np * np {
            return Err(CrbError::Mismatch {
                what: "FIM buffer length (2K)^2",
                expected: np * np,
                got: out.len(),
            });
        }
        if let Some(&bad) = noise_var.iter().find(|v| !(v.is_finite() && **v > 0.0)) {
            return Err(CrbError::InvalidParameter {
                name: "noise variance",
                value: bad,
                constraint: "must be finite and > 0 on every subcarrier",
            });
        }
        if let PilotModel::Expected { snapshots: 0 } = pilots {
            return Err(CrbError::InvalidParameter {
                name: "snapshots",
                value: 0.0,
                constraint: "must be >= 1",
            });
        }
        if let PilotModel::Realized(p) = pilots
            && p.users() != k_users
        {
            return Err(CrbError::Mismatch {
                what: "pilot users vs users",
                expected: k_users,
                got: p.users(),
            });
        }
        if bound.uses_pilots() {
            return self.pilot_fim_into(ula, comb, users, noise_var, bound, pilots, out);
        }
        let gram = match pilots {
            PilotModel::Expected { snapshots } => Mat::from_fn(k_users, k_users, |a, b| {
                c64::new(if a == b { snapshots as f64 } else { 0.0 }, 0.0)
            }),
            PilotModel::Realized(p) => p.gram(),
        };
        if bound == Bound::Conditional && k_users >= nd {
            return Err(CrbError::NotIdentifiable { users: k_users, rf_chains: nd });
        }
        let col = bound.range_column();
        self.geoms.resize_with(k_users, Default::default);
        self.steer.resize_with(k_users, Default::default);
        for k in 0..k_users {
            self.geoms[k].update_for(ula, users[k], col.derivative().unwrap_or(RangeDerivative::Full));
            comb.combine_user(&self.geoms[k], col, &mut self.steer[k], &mut self.scratch);
        }
        self.y.resize(nd * np, c64::new(0.0, 0.0));
        self.u.resize(nd * k_users, c64::new(0.0, 0.0));
        self.w.resize(k_users * k_users, c64::new(0.0, 0.0));
        out.fill(0.0);
        let gain = comb.gain();
        for m in 0..mm {
            let f = comb.frequencies_hz()[m];
            let km = wavenumber(f);
            let cm = 2.0 / (gain * noise_var[m]);
            // Weights W_{ab} of the Hadamard factor.
            for a in 0..k_users {
                for b in 0..k_users {
                    let base = gram[(a, b)];
                    let amp = match bound {
                        Bound::Conditional => path_gain(f, users[a].range_m) * path_gain(f, users[b].range_m),
                        _ => 1.0,
                    };
                    self.w[a * k_users + b] = base * amp;
                }
            }
            for k in 0..k_users {
                let d = users[k].range_m;
                let rho = common_phase(f, d);
                let (q0, q1, q2) = (
                    self.steer[k].phasor(m),
                    self.steer[k].range_weighted(m),
                    self.steer[k].angle_weighted(m),
                );
                let mj = c64::new(0.0, -km);
                let (yd, rest) = self.y.split_at_mut(k_users * nd);
                let yd = &mut yd[k * nd..(k + 1) * nd];
                let yt = &mut rest[k * nd..(k + 1) * nd];
                match bound {
                    Bound::KnownPilot | Bound::PilotGain | Bound::PilotClock => {
                        let s = rho * path_gain(f, d);
                        for i in 0..nd {
                            yd[i] = s * (q0[i] * (-1.0 / d) + mj * q1[i]);
                            yt[i] = s * mj * q2[i];
                        }
                    }
                    Bound::Conditional => {
                        for i in 0..nd {
                            yd[i] = rho * mj * q1[i];
                            yt[i] = rho * mj * q2[i];
                        }
                        let uk = &mut self.u[k * nd..(k + 1) * nd];
                        for i in 0..nd {
                            uk[i] = rho * q0[i];
                        }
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
                    let wv = self.w[(i % k_users) * k_users + (j % k_users)];
                    let v = cm * (g * wv).re;
                    out[i * np + j] += v;
                    if j != i {
                        out[j * np + i] += v;
                    }
                }
            }
        }
        Ok(())
    }

    /// The pilot-aware bounds (docs/model.md §11; inputs validated by [`Self::fim_into`]).
    #[allow(clippy::too_many_arguments)]
    fn pilot_fim_into(
        &mut self,
        ula: &Ula,
        comb: &Combiner,
        users: &[Polar],
        noise_var: &[f64],
        bound: Bound,
        pilots: PilotModel<'_>,
        out: &mut [f64],
    ) -> Result<(), CrbError> {
        let k_users = users.len();
        let np = 2 * k_users;
        let clock = bound == Bound::PilotClock && comb.subcarriers() > 1;
        // With one subcarrier pilot-clock is pilot-gain (docs/model.md §11), range column included.
        let col = if clock { RangeColumn::Curvature } else { RangeColumn::Full };
        self.geoms.resize_with(k_users, Default::default);
        self.steer.resize_with(k_users, Default::default);
        for k in 0..k_users {
            self.geoms[k].update_for(ula, users[k], col.derivative().unwrap_or(RangeDerivative::Full));
            comb.combine_user(&self.geoms[k], col, &mut self.steer[k], &mut self.scratch);
        }
        let gain = comb.gain();
        self.weights.clear();
        self.weights.extend(noise_var.iter().map(|&v| (2.0 / (gain * v)).sqrt()));
        let freqs = comb.frequencies_hz();
        out.fill(0.0);
        match pilots {
            PilotModel::Expected { snapshots } => {
                let l = snapshots as f64;
                for k in 0..k_users {
                    let [dd, dt, tt] = pilot::expected_user_block(
                        &self.steer[k],
                        freqs,
                        users[k],
                        k,
                        &self.weights,
                        clock,
                        &mut self.pilot,
                    )?;
                    let (i, j) = (k, k_users + k);
                    out[i * np + i] = l * dd;
                    out[i * np + j] = l * dt;
                    out[j * np + i] = l * dt;
                    out[j * np + j] = l * tt;
                }
            }
            PilotModel::Realized(p) => pilot::realized_fim_into(
                &self.steer[..k_users],
                freqs,
                users,
                &self.weights,
                clock,
                p,
                &mut self.pilot,
                out,
            )?,
        }
        Ok(())
    }

    /// The FIM of `bound` for an explicit list of users and noise variances.
    pub fn fim(
        &mut self,
        ula: &Ula,
        comb: &Combiner,
        users: &[Polar],
        noise_var: &[f64],
        bound: Bound,
        pilots: PilotModel<'_>,
    ) -> Result<FisherInfo, CrbError> {
        let np = 2 * users.len();
        let mut buf = vec![0.0; np * np];
        self.fim_into(ula, comb, users, noise_var, bound, pilots, &mut buf)?;
        Ok(FisherInfo::from_polar(users.to_vec(), Mat::from_fn(np, np, |i, j| buf[i * np + j])))
    }
}

/// The FIM of `bound` for a scenario's users, its noise variances (docs/model.md §5) and `pilots`.
///
/// ```
/// use fim_crb::{Bound, PilotModel, fisher_information};
/// use hybrid_array::{AnalogConfig, Combiner, Partition};
/// use nf_channel::Scenario;
/// let sc = Scenario::table_i();
/// let q = Combiner::new(&AnalogConfig::unit(Partition::new(256, 8, 16).unwrap(), 5e-9).unwrap(), sc.band());
/// let f = fisher_information(&sc, &q, Bound::KnownPilot, PilotModel::Expected { snapshots: sc.snapshots() }).unwrap();
/// let peb = f.peb().unwrap();
/// assert!(peb.total_m > 0.0 && peb.total_m.is_finite());
/// ```
pub fn fisher_information(
    sc: &Scenario,
    comb: &Combiner,
    bound: Bound,
    pilots: PilotModel<'_>,
) -> Result<FisherInfo, CrbError> {
    if comb.subcarriers() != sc.band().subcarriers() {
        return Err(CrbError::Mismatch {
            what: "combiner subcarriers vs band subcarriers",
            expected: sc.band().subcarriers(),
            got: comb.subcarriers(),
        });
    }
    FimWorkspace::new().fim(sc.ula(), comb, sc.users(), &sc.noise_variances(), bound, pilots)
}

/// The FIM with the expected pilot Gram and the scenario's `L` (docs/model.md §7 expected form).
pub fn expected_fim(sc: &Scenario, comb: &Combiner, bound: Bound) -> Result<FisherInfo, CrbError> {
    fisher_information(sc, comb, bound, PilotModel::Expected { snapshots: sc.snapshots() })
}
