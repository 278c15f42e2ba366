//! The named design objectives of docs/model.md §8 and the issue "beamfocus".

/// A design objective. Every one is a function of the combined derivative matrices
/// `Y_m = Q_m X_m` at the assumed positions (docs/model.md §3–4, §7–8).
///
/// | name | criterion | sense | units |
/// |---|---|---|---|
/// | `paper` | `Σ_m tr(T_m A U_m U_mᴴ Aᴴ T_mᴴ)`, `U_m = D_m + B_m` (paper eq. (36)) | max | mixed, as the paper writes it |
/// | `trace-known` | `tr F_E` of the KnownPilot FIM | max | 1/m² |
/// | `trace-conditional` | `tr F_E` of the Conditional FIM | max | 1/m² |
/// | `peb-known` | `sqrt(tr F_E⁻¹)` of the KnownPilot FIM | min | m |
/// | `peb-conditional` | `sqrt(tr F_E⁻¹)` of the Conditional FIM | min | m |
/// | `robust-peb-known`, `robust-peb-conditional` | `sqrt(Σ_k tr (E_p[F_{E,k}(p)])⁻¹)` | min | m |
/// | `robust-mean-peb-known`, `robust-mean-peb-conditional` | `E_p[PEB(p)]` | min | m |
/// | `robust-worst-peb-known`, `robust-worst-peb-conditional` | `max_s PEB(p_s)` over the samples | min | m |
///
/// The `robust-…` objectives are of a position **prior** (docs/model.md §8 ("Designs for uncertain positions"),
/// [`crate::PositionPrior`]) and are evaluated by a [`crate::RobustContext`] over its fixed
/// sample set; a [`crate::DesignContext`] (one assumed position per user) refuses them with
/// [`crate::DesignError::NeedsPrior`].
///
/// The traces are of the **Cartesian** FIM `F_E = Jᵀ F J`: with `J J ᵀ = diag(1, 1/d_k²)` per
/// user (the rows of `∂η/∂p` are orthogonal), `tr F_E = Σ_k F_{d_k d_k} + F_{θ_k θ_k}/d_k²`, the
/// trace in range and arc length `d_k θ_k`, so both terms are in 1/m² (docs/design.md). The PEBs
/// are the total `sqrt(tr F_E⁻¹)` of docs/model.md §7 with the expected pilot Gram (`P = L·I`): the
/// design is made before any pilot is sent.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Objective {
    /// The paper's `Σ_m ‖Q_m (D_m + B_m)‖_F²`, maximised.
    Paper,
    /// Trace of the Cartesian KnownPilot FIM, maximised.
    TraceKnown,
    /// Trace of the Cartesian Conditional FIM, maximised.
    TraceConditional,
    /// KnownPilot PEB, minimised.
    PebKnown,
    /// Conditional PEB, minimised.
    PebConditional,
    /// PEB of the prior-expected Cartesian FIM (Bayesian-design style), minimised.
    RobustPeb(DesignBound),
    /// Prior expectation of the PEB, minimised.
    RobustMeanPeb(DesignBound),
    /// Largest PEB over the prior's samples, minimised (not smooth where two samples tie).
    RobustWorstPeb(DesignBound),
}

/// The bounds the design objectives are written for (docs/model.md §7): the pilot-aware bounds of
/// §11 have no design objective (docs/decisions.md entry 49).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum DesignBound {
    /// The KnownPilot bound.
    KnownPilot,
    /// The Conditional bound.
    Conditional,
}

impl DesignBound {
    /// The bound of fim-crb.
    pub fn bound(self) -> fim_crb::Bound {
        match self {
            DesignBound::KnownPilot => fim_crb::Bound::KnownPilot,
            DesignBound::Conditional => fim_crb::Bound::Conditional,
        }
    }
}

impl Objective {
    /// Every objective, in the order of the table above.
    pub const ALL: [Objective; 5] = [
        Objective::Paper,
        Objective::TraceKnown,
        Objective::TraceConditional,
        Objective::PebKnown,
        Objective::PebConditional,
    ];

    /// The objectives of a position prior (docs/model.md §8 ("Designs for uncertain positions")), KnownPilot then Conditional.
    pub const ROBUST: [Objective; 6] = [
        Objective::RobustPeb(DesignBound::KnownPilot),
        Objective::RobustPeb(DesignBound::Conditional),
        Objective::RobustMeanPeb(DesignBound::KnownPilot),
        Objective::RobustMeanPeb(DesignBound::Conditional),
        Objective::RobustWorstPeb(DesignBound::KnownPilot),
        Objective::RobustWorstPeb(DesignBound::Conditional),
    ];

    /// The CLI name (`paper`, `trace-known`, …, `robust-peb-conditional`, …).
    pub fn name(self) -> &'static str {
        use DesignBound::{Conditional, KnownPilot};
        match self {
            Objective::Paper => "paper",
            Objective::TraceKnown => "trace-known",
            Objective::TraceConditional => "trace-conditional",
            Objective::PebKnown => "peb-known",
            Objective::PebConditional => "peb-conditional",
            Objective::RobustPeb(KnownPilot) => "robust-peb-known",
            Objective::RobustPeb(Conditional) => "robust-peb-conditional",
            Objective::RobustMeanPeb(KnownPilot) => "robust-mean-peb-known",
            Objective::RobustMeanPeb(Conditional) => "robust-mean-peb-conditional",
            Objective::RobustWorstPeb(KnownPilot) => "robust-worst-peb-known",
            Objective::RobustWorstPeb(Conditional) => "robust-worst-peb-conditional",
        }
    }

    /// Every objective a user can name: the point objectives, then the robust ones.
    pub const NAMED: [Objective; 11] = [
        Objective::ALL[0],
        Objective::ALL[1],
        Objective::ALL[2],
        Objective::ALL[3],
        Objective::ALL[4],
        Objective::ROBUST[0],
        Objective::ROBUST[1],
        Objective::ROBUST[2],
        Objective::ROBUST[3],
        Objective::ROBUST[4],
        Objective::ROBUST[5],
    ];

    /// Parses a CLI name (point and robust objectives).
    pub fn from_name(name: &str) -> Option<Self> {
        <Self as nf_channel::names::Named>::from_label(name)
    }

    /// Whether it is an objective of a position prior (needs a [`crate::RobustContext`]).
    pub fn is_robust(self) -> bool {
        matches!(self, Objective::RobustPeb(_) | Objective::RobustMeanPeb(_) | Objective::RobustWorstPeb(_))
    }

    /// The point objective evaluated at each sample of a robust one (`peb-known` or
    /// `peb-conditional`); a point objective is its own.
    pub fn per_sample(self) -> Objective {
        match self {
            Objective::RobustPeb(b) | Objective::RobustMeanPeb(b) | Objective::RobustWorstPeb(b) => match b {
                DesignBound::KnownPilot => Objective::PebKnown,
                DesignBound::Conditional => Objective::PebConditional,
            },
            o => o,
        }
    }

    /// Whether the objective is maximised (the traces and the paper's) or minimised (the PEBs).
    pub fn maximise(self) -> bool {
        matches!(self, Objective::Paper | Objective::TraceKnown | Objective::TraceConditional)
    }

    /// Whether it is a quadratic form in the phase shifters for fixed delays (then the PS step is
    /// block diagonal over RF chains and the TTD step is exact, docs/model.md §8).
    pub fn is_quadratic(self) -> bool {
        matches!(self, Objective::Paper | Objective::TraceKnown)
    }

    /// Whether it is built on the Conditional FIM (needs `K < N_d`).
    pub fn is_conditional(self) -> bool {
        matches!(self.per_sample(), Objective::TraceConditional | Objective::PebConditional)
    }

    /// The bound whose FIM it is built on (docs/model.md §7): `Conditional` for the Conditional
    /// objectives, `KnownPilot` for the others (the paper's objective is a KnownPilot-style
    /// quadratic form in the range and angle columns).
    pub fn bound(self) -> fim_crb::Bound {
        if self.is_conditional() { fim_crb::Bound::Conditional } else { fim_crb::Bound::KnownPilot }
    }

    /// The unit of its value.
    pub fn unit(self) -> &'static str {
        match self {
            Objective::Paper => "paper units (1/m² + 1/rad², unscaled)",
            Objective::TraceKnown | Objective::TraceConditional => "1/m^2",
            Objective::PebKnown | Objective::PebConditional => "m",
            Objective::RobustPeb(_) | Objective::RobustMeanPeb(_) | Objective::RobustWorstPeb(_) => "m",
        }
    }

    /// The minimised loss from the natural value (`−value` for maximised objectives).
    pub(crate) fn loss_of(self, value: f64) -> f64 {
        if self.maximise() { -value } else { value }
    }
}

nf_channel::impl_named!(Objective, Objective::NAMED);
