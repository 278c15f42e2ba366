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

    /// The CLI name (`paper`, `trace-known`, …).
    pub fn name(self) -> &'static str {
        match self {
            Objective::Paper => "paper",
            Objective::TraceKnown => "trace-known",
            Objective::TraceConditional => "trace-conditional",
            Objective::PebKnown => "peb-known",
            Objective::PebConditional => "peb-conditional",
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
        matches!(self, Objective::TraceConditional | Objective::PebConditional)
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
        }
    }

    /// The minimised loss from the natural value (`−value` for maximised objectives).
    pub(crate) fn loss_of(self, value: f64) -> f64 {
        if self.maximise() { -value } else { value }
    }
}

nf_channel::impl_named!(Objective);
