//! The instruction set of every pulp kernel of the workspace, chosen once per process.
//!
//! Every SIMD kernel (the phasor `sin_cos`, the element distances and their derivatives, the
//! combined-steering kernel of `hybrid-array`, the quadratic forms of `ap-mle`) is dispatched
//! through [`arch`] instead of `pulp::Arch::new()`. By default that is the widest instruction set
//! the CPU has (AVX-512, else AVX2 + FMA, else pulp's scalar fallback). The kernels are written
//! so that every lane does the same IEEE arithmetic whatever the width (fused multiply-adds
//! written out, fixed summation orders; docs/decisions.md entries 25, 26 and 38), so the choice never
//! changes a bit of any result; this module exists to *test* that claim.
//!
//! **`NFLOC_SIMD`** (read once, at the first dispatch of the process) forces the choice:
//!
//! | value | kernels run on |
//! |---|---|
//! | unset, empty or `native` | the widest instruction set found at run time |
//! | `scalar` | pulp's scalar fallback (`pulp::Scalar`, one lane, `f64::mul_add`) |
//! | `avx2` | x86-64 AVX2 + FMA (pulp `V3`, 4 lanes), if the CPU has it |
//! | `avx512` | x86-64 AVX-512 (pulp `V4`, 8 lanes), if the CPU has it |
//!
//! An unknown value, or an instruction set this CPU lacks, is reported by [`env_isa`] as a
//! [`SimdError`]; the kernels then keep the native choice (a library cannot refuse to compute),
//! so a program that honours the variable should call [`env_isa`] first and stop on an error.
//! `.ci/scalar-check` runs the same estimation workload under each value and requires
//! byte-identical output.
//!
//! [`with_isa`] overrides the choice on the calling thread only, for tests that compare a
//! kernel's native and scalar results in one process.

use std::cell::Cell;
use std::sync::OnceLock;

use thiserror::Error;

/// The environment variable read by [`arch`] (see the module docs).
pub const ENV_VAR: &str = "NFLOC_SIMD";

/// An instruction-set choice for the pulp kernels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Isa {
    /// The widest instruction set found at run time (pulp's own detection).
    Native,
    /// pulp's scalar fallback: one lane, fused multiply-adds by `f64::mul_add`.
    Scalar,
    /// x86-64 AVX2 + FMA (pulp `V3`, 4 `f64` lanes).
    Avx2,
    /// x86-64 AVX-512 F/BW/CD/DQ/VL (pulp `V4`, 8 `f64` lanes).
    Avx512,
}

impl Isa {
    /// Every choice, in the order of the table in the module docs.
    pub const ALL: [Isa; 4] = [Isa::Native, Isa::Scalar, Isa::Avx2, Isa::Avx512];

    /// The value of [`ENV_VAR`] that selects this choice.
    pub fn name(self) -> &'static str {
        match self {
            Isa::Native => "native",
            Isa::Scalar => "scalar",
            Isa::Avx2 => "avx2",
            Isa::Avx512 => "avx512",
        }
    }

    /// Parses a value of [`ENV_VAR`] (`""` is [`Isa::Native`]).
    ///
    /// # Errors
    /// [`SimdError::UnknownValue`] for anything but the four names.
    pub fn parse(value: &str) -> Result<Self, SimdError> {
        match value.trim() {
            "" | "native" => Ok(Isa::Native),
            "scalar" => Ok(Isa::Scalar),
            "avx2" => Ok(Isa::Avx2),
            "avx512" => Ok(Isa::Avx512),
            other => Err(SimdError::UnknownValue(other.to_string())),
        }
    }

    /// The pulp dispatcher of this choice, `None` if the CPU lacks the instruction set.
    pub fn arch(self) -> Option<pulp::Arch> {
        match self {
            Isa::Native => Some(pulp::Arch::new()),
            Isa::Scalar => Some(pulp::Arch::Scalar),
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 => pulp::x86::V3::try_new().map(pulp::Arch::V3),
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => pulp::x86::V4::try_new().map(pulp::Arch::V4),
            #[cfg(not(target_arch = "x86_64"))]
            Isa::Avx2 | Isa::Avx512 => None,
        }
    }

    /// Whether this CPU can run the choice.
    pub fn is_available(self) -> bool {
        self.arch().is_some()
    }

    /// The choices this CPU can run other than [`Isa::Scalar`], one per distinct instruction
    /// set, `Native` first: on an AVX-512 CPU `[Native, Avx2]`, on an AVX2 one `[Native]`
    /// (`Native` is the scalar fallback itself on a CPU without AVX2). For tests that compare
    /// every width with the scalar fallback.
    pub fn vector_choices() -> Vec<Isa> {
        let mut out: Vec<Isa> = Vec::new();
        for isa in [Isa::Native, Isa::Avx2, Isa::Avx512] {
            let name = isa.resolved_name();
            if name.is_some() && out.iter().all(|i| i.resolved_name() != name) {
                out.push(isa);
            }
        }
        out
    }

    /// The concrete instruction set this choice runs on here: `"avx512"`, `"avx2"` or
    /// `"scalar"` (`Native` resolved; `None` if unavailable).
    pub fn resolved_name(self) -> Option<&'static str> {
        self.arch().map(arch_name)
    }
}

/// A bad [`ENV_VAR`] setting.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
#[non_exhaustive]
pub enum SimdError {
    /// The value is none of `native`, `scalar`, `avx2`, `avx512`.
    #[error("NFLOC_SIMD={0:?} is not one of native, scalar, avx2, avx512")]
    UnknownValue(String),
    /// The value names an instruction set this CPU does not have.
    #[error("NFLOC_SIMD={0}: this CPU does not have that instruction set")]
    Unavailable(&'static str),
    /// The value is not valid Unicode.
    #[error("NFLOC_SIMD is not valid Unicode")]
    NotUnicode,
}

/// The process-wide choice from [`ENV_VAR`], and the dispatcher it gives.
static FROM_ENV: OnceLock<(Result<Isa, SimdError>, pulp::Arch)> = OnceLock::new();

thread_local! {
    /// The override of [`with_isa`] on this thread.
    static OVERRIDE: Cell<Option<pulp::Arch>> = const { Cell::new(None) };
}

fn from_env() -> &'static (Result<Isa, SimdError>, pulp::Arch) {
    FROM_ENV.get_or_init(|| {
        let isa = match std::env::var(ENV_VAR) {
            Ok(v) => Isa::parse(&v),
            Err(std::env::VarError::NotPresent) => Ok(Isa::Native),
            Err(std::env::VarError::NotUnicode(_)) => Err(SimdError::NotUnicode),
        };
        let isa =
            isa.and_then(|i| if i.is_available() { Ok(i) } else { Err(SimdError::Unavailable(i.name())) });
        let arch = isa.as_ref().ok().and_then(|i| i.arch()).unwrap_or_default();
        (isa, arch)
    })
}

/// The choice [`ENV_VAR`] makes for this process (read once).
///
/// # Errors
/// The variable's value is unknown, not Unicode, or names an instruction set this CPU lacks
/// (the kernels then run on [`Isa::Native`]).
pub fn env_isa() -> Result<Isa, SimdError> {
    from_env().0.clone()
}

/// The dispatcher every pulp kernel uses: the [`with_isa`] override of this thread if any,
/// else the process-wide choice of [`ENV_VAR`].
#[inline]
pub fn arch() -> pulp::Arch {
    OVERRIDE.with(Cell::get).unwrap_or_else(|| from_env().1)
}

/// The instruction set [`arch`] dispatches to on this thread: `"avx512"`, `"avx2"` or `"scalar"`.
pub fn active() -> &'static str {
    arch_name(arch())
}

fn arch_name(arch: pulp::Arch) -> &'static str {
    match arch {
        #[cfg(target_arch = "x86_64")]
        pulp::Arch::V4(_) => "avx512",
        #[cfg(target_arch = "x86_64")]
        pulp::Arch::V3(_) => "avx2",
        pulp::Arch::Scalar => "scalar",
        #[allow(unreachable_patterns)]
        _ => "other",
    }
}

/// Runs `f` with every pulp dispatch **on the calling thread** forced to `isa` (work that `f`
/// hands to other threads, e.g. rayon, keeps the process-wide choice). The previous choice is
/// restored afterwards, also if `f` panics.
///
/// # Errors
/// [`SimdError::Unavailable`] if this CPU lacks `isa` (`f` is not run).
pub fn with_isa<R>(isa: Isa, f: impl FnOnce() -> R) -> Result<R, SimdError> {
    struct Restore(Option<pulp::Arch>);
    impl Drop for Restore {
        fn drop(&mut self) {
            OVERRIDE.with(|o| o.set(self.0));
        }
    }
    let arch = isa.arch().ok_or(SimdError::Unavailable(isa.name()))?;
    let _restore = Restore(OVERRIDE.with(|o| o.replace(Some(arch))));
    Ok(f())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_the_documented_values_only() {
        for isa in Isa::ALL {
            assert_eq!(Isa::parse(isa.name()), Ok(isa));
        }
        assert_eq!(Isa::parse(""), Ok(Isa::Native));
        assert_eq!(Isa::parse(" scalar\n"), Ok(Isa::Scalar));
        assert_eq!(Isa::parse("Scalar"), Err(SimdError::UnknownValue("Scalar".into())));
        assert!(Isa::parse("sse2").is_err());
    }

    #[test]
    fn override_is_scoped_and_restored() {
        let before = active();
        let inner = with_isa(Isa::Scalar, || {
            let nested = with_isa(Isa::Native, active).unwrap();
            (active(), nested)
        })
        .unwrap();
        assert_eq!(inner, ("scalar", Isa::Native.resolved_name().unwrap()));
        assert_eq!(active(), before);
        let caught = std::panic::catch_unwind(|| with_isa(Isa::Scalar, || panic!("inside")));
        assert!(caught.is_err());
        assert_eq!(active(), before);
    }
}
