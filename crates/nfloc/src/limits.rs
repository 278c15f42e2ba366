//! Size limits: the memory and the work of a run, estimated from the configuration before
//! anything is allocated, and refused beyond a limit with the estimate in the message
//! (docs/decisions.md, "Size limits").
//!
//! The estimates are orders of magnitude, not promises: they count the bytes of the largest
//! arrays and the operations of the dominant loops of each command, calibrated at Table I. Every
//! product of sizes is computed with saturating `u64` arithmetic (memory) or in `f64` (work), so
//! that no configuration overflows; a saturated estimate is refused whatever the limit.
//!
//! ```
//! use nfloc::{Config, limits::{Limits, Workload}};
//! let mut c = Config::default();
//! assert!(c.check_limits(&Workload::Bounds { rows: 2 }, &Limits::default()).is_ok());
//! c.band.subcarriers = 100_000_000;
//! let e = c.check_limits(&Workload::Bounds { rows: 2 }, &Limits::default()).unwrap_err();
//! assert!(e.to_string().contains("NFLOC_MAX_MEMORY_GIB"));
//! ```

use crate::{Config, NflocError};

/// The environment variable that sets the memory limit, in GiB (default
/// [`DEFAULT_MAX_MEMORY_GIB`]).
pub const MEMORY_LIMIT_VAR: &str = "NFLOC_MAX_MEMORY_GIB";
/// The environment variable that sets the work limit, in operations (default
/// [`DEFAULT_MAX_WORK_OPS`]).
pub const WORK_LIMIT_VAR: &str = "NFLOC_MAX_WORK";
/// Default memory limit, GiB.
pub const DEFAULT_MAX_MEMORY_GIB: f64 = 8.0;
/// Default work limit, operations: about 35 hours of one core at [`OPS_PER_SECOND`], about 300
/// times the estimate of the full `reproduce` run's largest figure (`rmse-vs-snr`, 3.5e12).
pub const DEFAULT_MAX_WORK_OPS: f64 = 1e15;
/// Operations per second of one core used to turn a work estimate into a duration in messages
/// (calibrated: `nfloc locate` at Table I is estimated at 1.0e8 operations per trial and ran
/// 12.6 ms per trial).
pub const OPS_PER_SECOND: f64 = 8e9;

const GIB: f64 = 1024.0 * 1024.0 * 1024.0;

/// The limits a run must stay within.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// Memory, bytes.
    pub max_memory_bytes: u64,
    /// Work, operations.
    pub max_work_ops: f64,
}

impl Default for Limits {
    /// [`DEFAULT_MAX_MEMORY_GIB`] and [`DEFAULT_MAX_WORK_OPS`].
    fn default() -> Self {
        Self { max_memory_bytes: (DEFAULT_MAX_MEMORY_GIB * GIB) as u64, max_work_ops: DEFAULT_MAX_WORK_OPS }
    }
}

impl Limits {
    /// The defaults, overridden by [`MEMORY_LIMIT_VAR`] (GiB) and [`WORK_LIMIT_VAR`]
    /// (operations) when they are set; each must be a finite number > 0.
    pub fn from_env() -> Result<Self, NflocError> {
        let mut l = Self::default();
        if let Some(gib) = env_positive(MEMORY_LIMIT_VAR)? {
            l.max_memory_bytes = (gib * GIB).min(u64::MAX as f64) as u64;
        }
        if let Some(ops) = env_positive(WORK_LIMIT_VAR)? {
            l.max_work_ops = ops;
        }
        Ok(l)
    }
}

/// Checks `NFLOC_SIMD` ([`nf_channel::simd::ENV_VAR`]): a value that is not an instruction set
/// of this CPU is a usage error ([`NflocError::InvalidEnv`]), not a silent fall-back to the
/// native kernels.
pub fn check_simd_env() -> Result<(), NflocError> {
    use nf_channel::simd::{ENV_VAR, SimdError};
    match nf_channel::simd::env_isa() {
        Ok(_) => Ok(()),
        Err(e) => Err(NflocError::InvalidEnv {
            name: ENV_VAR,
            value: match &e {
                SimdError::UnknownValue(v) => v.clone(),
                SimdError::Unavailable(isa) => (*isa).to_string(),
                SimdError::NotUnicode => {
                    std::env::var_os(ENV_VAR).unwrap_or_default().to_string_lossy().into()
                }
                _ => e.to_string(),
            },
            constraint: match e {
                SimdError::Unavailable(_) => {
                    "must be an instruction set this CPU has (native, scalar, avx2, avx512)"
                }
                _ => "must be one of native, scalar, avx2, avx512",
            },
        }),
    }
}

fn env_positive(name: &'static str) -> Result<Option<f64>, NflocError> {
    let Some(value) = std::env::var_os(name) else { return Ok(None) };
    let value = value.to_string_lossy().into_owned();
    match value.trim().parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(Some(v)),
        _ => Err(NflocError::InvalidEnv { name, value, constraint: "must be a finite number > 0" }),
    }
}

/// What a command will do with a configuration.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Workload {
    /// `nfloc crb`: `rows` (SNR, bound) pairs.
    Bounds {
        /// Number of bounds computed.
        rows: usize,
    },
    /// `nfloc locate`: Monte Carlo of Algorithm 1.
    Locate {
        /// SNR points.
        snrs: usize,
        /// Trials per SNR.
        trials: usize,
        /// Worker threads (`None`: the available parallelism).
        threads: Option<usize>,
    },
    /// `nfloc design`: one analog design.
    Design {
        /// Largest number of PS + TTD rounds.
        rounds: usize,
        /// Prior samples per user of a robust objective (docs/model.md §8): each holds its own
        /// design columns and costs its own evaluations. `1` for a point objective.
        prior_samples: usize,
    },
    /// `nfloc map`: a single-user PEB map of `points` cells.
    Map {
        /// Cells of the map.
        points: usize,
    },
    /// One figure: `points` (x value, scheme) pairs of `trials` trials each, at up to
    /// `max_subcarriers` subcarriers, with one design and one bound per point and a PEB map.
    Figure {
        /// (x value, scheme) pairs.
        points: usize,
        /// Trials per point (0 for a figure of bounds only).
        trials: usize,
        /// The largest `M` any scheme of the figure uses (at least the configuration's).
        max_subcarriers: usize,
        /// Worker threads (`None`: the available parallelism).
        threads: Option<usize>,
    },
}

impl Workload {
    /// The [`Workload::Design`] of a design for `objective` of at most `rounds` rounds: a robust
    /// objective counts its `prior_samples`, a point objective one (its samples are not used).
    pub fn design(objective: beamfocus::Objective, rounds: usize, prior_samples: usize) -> Self {
        Workload::Design { rounds, prior_samples: if objective.is_robust() { prior_samples } else { 1 } }
    }
}

/// An estimate of a run's memory and work.
#[derive(Debug, Clone, PartialEq)]
pub struct Estimate {
    /// Peak memory, bytes (`u64::MAX` when the estimate overflows 64 bits).
    pub memory_bytes: u64,
    /// The largest term of the memory estimate, in words.
    pub largest_part: String,
    /// Work, operations.
    pub work_ops: f64,
}

/// Sizes of a configuration, as read (not yet validated).
struct Sizes {
    n: u64,
    m: u64,
    nd: u64,
    nt: u64,
    k: u64,
    l: u64,
    /// Rings of the coarse search over the default region (docs/model.md §6):
    /// `⌈k_c D² / π⌉ + 1`.
    rings: u64,
    /// FFT length of the coarse search: the smallest power of two `≥ N`.
    p: u64,
}

impl Sizes {
    fn of(c: &Config, m: usize) -> Self {
        // A planar array (docs/model.md §10) has N = N_y N_z elements and the diagonal aperture.
        let per_row = c.array.elements as u64;
        let rows = c.array.rows.max(1) as u64;
        let n = per_row.saturating_mul(rows);
        let row_aperture = per_row.saturating_sub(1) as f64 * c.array.spacing_m;
        let aperture = if rows == 1 {
            row_aperture
        } else {
            row_aperture.hypot((rows - 1) as f64 * c.array.row_spacing_m)
        };
        let d = if aperture > 0.0 { aperture } else { c.array.spacing_m };
        let k_c = std::f64::consts::TAU * c.band.carrier_hz / nf_channel::SPEED_OF_LIGHT_M_PER_S;
        // `as` saturates (and maps NaN to 0): an invalid value is rejected later by `setup`.
        let rings = (k_c * d * d / std::f64::consts::PI).ceil().max(0.0) as u64;
        Self {
            n,
            m: m as u64,
            nd: c.hybrid.rf_chains as u64,
            nt: c.hybrid.ttds_per_chain as u64,
            k: c.users.len() as u64,
            l: c.signal.snapshots as u64,
            rings: rings.saturating_add(1),
            p: n.checked_next_power_of_two().unwrap_or(u64::MAX),
        }
    }
}

/// Saturating product.
fn mul(xs: &[u64]) -> u64 {
    xs.iter().fold(1u64, |a, &b| a.saturating_mul(b))
}

/// Memory terms, bytes, of the parts every command holds: the analog setting and combiner
/// (`64 N + 16 N_d N_t`), and per user the element geometry and kernel scratch (`48 N`) and
/// the combined steering vectors with two derivative columns and the Conditional basis
/// (`64 N_d M`).
fn base_terms(s: &Sizes) -> Vec<(&'static str, u64)> {
    vec![
        ("the analog setting and the combiner, 64·N + 16·N_d·N_t bytes", {
            mul(&[64, s.n]).saturating_add(mul(&[16, s.nd, s.nt]))
        }),
        ("the users' element geometry, 48·K·N bytes", mul(&[48, s.k, s.n])),
        (
            "the users' combined steering vectors and derivatives, 64·K·N_d·M bytes",
            mul(&[64, s.k, s.nd, s.m]),
        ),
        ("the Fisher information and its factorisations, 128·K² bytes", mul(&[128, s.k, s.k])),
    ]
}

/// Memory terms of one Monte Carlo worker: covariances (`32 N_d² M`, dense and packed), the
/// snapshots (`16 N_d L M`), the coarse map with its mask (`9 R P`), the chains' FFT outputs
/// and shifts (`32 N_d P`) and the element buffers (`48 N + 32 P`).
fn locate_terms(s: &Sizes, threads: u64) -> Vec<(&'static str, u64)> {
    vec![
        ("the sample covariances, 32·N_d²·M bytes per thread", mul(&[32, s.nd, s.nd, s.m, threads])),
        ("the snapshots, 16·N_d·L·M bytes per thread", mul(&[16, s.nd, s.l, s.m, threads])),
        ("the coarse search map, 9·R·P bytes per thread", mul(&[9, s.rings, s.p, threads])),
        ("the coarse search's chain spectra, 32·N_d·P bytes per thread", mul(&[32, s.nd, s.p, threads])),
        (
            "the coarse search's element buffers, 48·N + 32·P bytes per thread",
            mul(&[48, s.n, threads]).saturating_add(mul(&[32, s.p, threads])),
        ),
    ]
}

/// Memory terms of a design: the element-level columns (`64 K M N`: 4K per subcarrier) and the
/// per-group sums (`64 K M N_d N_t`).
fn design_terms(s: &Sizes) -> Vec<(&'static str, u64)> {
    vec![
        ("the design's element-level columns, 64·K·M·N bytes", mul(&[64, s.k, s.m, s.n])),
        ("the design's per-TTD sums, 64·K·M·N_d·N_t bytes", mul(&[64, s.k, s.m, s.nd, s.nt])),
    ]
}

/// Memory of a robust design over `samples` joint prior samples: per sample the design's columns
/// and per-TTD sums of [`design_terms`] and as much again for the buffers of its gradient
/// (`2·(64 K M N + 64 K M N_d N_t)` bytes; measured at Table I: 1.11 MB per sample at 500, 1000
/// and 2000 samples, the formula 1.18 MB).
fn robust_design_term(s: &Sizes, samples: u64) -> (&'static str, u64) {
    let per_sample = design_terms(s).iter().fold(0u64, |a, t| a.saturating_add(t.1));
    (
        "the robust design's columns for every prior sample, 2·(64·K·M·N + 64·K·M·N_d·N_t) bytes per sample",
        mul(&[2, per_sample, samples]),
    )
}

/// Operations of one bound: `64 K M N` (the fused kernel over every element and subcarrier)
/// and `80 K³` (the eigendecomposition of the `2K × 2K` FIM).
fn bound_ops(s: &Sizes) -> f64 {
    let k = s.k as f64;
    64.0 * k * (s.m as f64) * (s.n as f64) + 80.0 * k * k * k
}

/// `256 · K! · K`: the matching of estimates to users tries every permutation (docs/decisions.md
/// 18). The factor is measured: `nfloc locate --trials 1` with 10 and 11 users (32 chains) took
/// the time of 290 and 260 operations per permutation and user beyond the other terms.
fn matching_ops(k: u64) -> f64 {
    (1..=k).fold(256.0 * k as f64, |a, i| a * i as f64)
}

/// Operations of one Monte Carlo trial: per user the coarse stage (`4` subcarriers × `R` rings ×
/// `N_d` FFTs of length `P`, `5 P log₂P` each) and the refinement (about 200 likelihood and
/// gradient evaluations of `64 M N`), plus synthesis and covariances (`8 M N_d L (K + N_d)`) and
/// the matching of estimates to users (`256 · K! · K`).
fn trial_ops(s: &Sizes) -> f64 {
    let (n, m, nd, k, l) = (s.n as f64, s.m as f64, s.nd as f64, s.k as f64, s.l as f64);
    let (r, p) = (s.rings as f64, s.p as f64);
    let coarse = 4.0 * r * nd * 5.0 * p * p.log2().max(1.0);
    let refine = 200.0 * 64.0 * m * n;
    k * (coarse + refine) + 8.0 * m * nd * l * (k + nd) + matching_ops(s.k)
}

/// Operations of one design of at most `rounds` rounds: about 200 objective and gradient
/// evaluations of `48 K M N` per round.
fn design_ops(s: &Sizes, rounds: usize) -> f64 {
    (rounds.max(1) as f64) * 200.0 * 48.0 * (s.k as f64) * (s.m as f64) * (s.n as f64)
}

fn threads_or_available(t: Option<usize>) -> u64 {
    t.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get)).max(1)
        as u64
}

impl Config {
    /// The memory and work `workload` needs with this configuration (module docs; the formulas
    /// are in docs/decisions.md, "Size limits"). Cheap: it allocates nothing of the scenario's
    /// size, so call it before [`Config::setup`].
    pub fn estimate(&self, workload: &Workload) -> Estimate {
        let mut terms;
        let work;
        match *workload {
            Workload::Bounds { rows } => {
                let s = Sizes::of(self, self.band.subcarriers);
                terms = base_terms(&s);
                work = rows as f64 * bound_ops(&s);
            }
            Workload::Locate { snrs, trials, threads } => {
                let s = Sizes::of(self, self.band.subcarriers);
                terms = base_terms(&s);
                terms.extend(locate_terms(&s, threads_or_available(threads)));
                work = snrs as f64 * (trials as f64 * trial_ops(&s) + 2.0 * bound_ops(&s));
            }
            Workload::Design { rounds, prior_samples } => {
                let s = Sizes::of(self, self.band.subcarriers);
                terms = base_terms(&s);
                let samples = prior_samples.max(1) as u64;
                if samples == 1 {
                    terms.extend(design_terms(&s));
                } else {
                    terms.push(robust_design_term(&s, samples));
                }
                work = samples as f64 * design_ops(&s, rounds) + 2.0 * bound_ops(&s);
            }
            Workload::Map { points } => {
                let s = Sizes::of(self, self.band.subcarriers);
                terms = base_terms(&s);
                // The points (x, y) and the map, f64 each.
                terms.push((
                    "the map's points and values, 24 bytes per cell",
                    (points as u64).saturating_mul(24),
                ));
                work = points as f64 * bound_ops(&Sizes { k: 1, ..s });
            }
            Workload::Figure { points, trials, max_subcarriers, threads } => {
                let s = Sizes::of(self, self.band.subcarriers.max(max_subcarriers));
                terms = base_terms(&s);
                let t = threads_or_available(threads);
                // Designs and trials run in parallel units: both may be live at once.
                terms.extend(design_terms(&s).into_iter().map(|(w, b)| (w, b.saturating_mul(t))));
                terms.extend(locate_terms(&s, t));
                // The PEB map: 200 × 200 cells of one bound each.
                let map = 40_000.0 * bound_ops(&Sizes { k: 1, ..s });
                work = points as f64
                    * (trials as f64 * trial_ops(&s) + design_ops(&s, 30) + 3.0 * bound_ops(&s))
                    + map;
            }
        }
        let memory_bytes = terms.iter().fold(0u64, |a, (_, b)| a.saturating_add(*b));
        let largest_part =
            terms.iter().max_by_key(|(_, b)| *b).map_or_else(String::new, |(w, _)| (*w).to_string());
        Estimate { memory_bytes, largest_part, work_ops: work }
    }

    /// Refuses `workload` if its estimate exceeds `limits` (or overflows 64 bits), with the
    /// estimate in the error; returns the estimate otherwise.
    pub fn check_limits(&self, workload: &Workload, limits: &Limits) -> Result<Estimate, NflocError> {
        let e = self.estimate(workload);
        if e.memory_bytes > limits.max_memory_bytes || e.memory_bytes == u64::MAX {
            return Err(NflocError::MemoryLimit {
                needed_bytes: e.memory_bytes,
                limit_bytes: limits.max_memory_bytes,
                what: e.largest_part,
            });
        }
        if !(e.work_ops <= limits.max_work_ops) {
            return Err(NflocError::WorkLimit { needed_ops: e.work_ops, limit_ops: limits.max_work_ops });
        }
        Ok(e)
    }
}

/// `bytes` in binary units with 3 significant digits (`34.0 GiB`); `u64::MAX` is "more than
/// 16 EiB".
pub fn format_bytes(bytes: u64) -> String {
    if bytes == u64::MAX {
        return "more than 16 EiB".into();
    }
    const UNITS: [&str; 7] = ["B", "KiB", "MiB", "GiB", "TiB", "PiB", "EiB"];
    let mut v = bytes as f64;
    let mut u = 0;
    while v >= 1024.0 && u < UNITS.len() - 1 {
        v /= 1024.0;
        u += 1;
    }
    if u == 0 { format!("{bytes} B") } else { format!("{} {}", format_sig(v), UNITS[u]) }
}

/// An estimate of `bytes`: `about 34.0 GiB`, or `more than 16 EiB` when it saturated.
pub fn format_estimate(bytes: u64) -> String {
    if bytes == u64::MAX { format_bytes(bytes) } else { format!("about {}", format_bytes(bytes)) }
}

/// A positive number with 3 significant digits: `34.0`, `8.00`, `512`, `3.20e16`.
pub fn format_sig(v: f64) -> String {
    format_sig_n(v, 3)
}

/// A number with `digits` (≥ 1) significant digits: fixed-point for magnitudes in
/// `[1e-3, 1e5)` (`1.013`, `27.43`, `5558` with 4 digits), scientific beyond (`7.929e10`).
pub fn format_sig_n(v: f64, digits: usize) -> String {
    let digits = digits.max(1);
    if !v.is_finite() {
        return format!("{v}");
    }
    let a = v.abs();
    if a == 0.0 {
        "0".to_string()
    } else if !(1e-3..1e5).contains(&a) {
        let mantissa = digits - 1;
        format!("{v:.mantissa$e}")
    } else {
        // As many decimals as the magnitude leaves.
        let decimals = (digits as i32 - 1 - a.log10().floor() as i32).max(0) as usize;
        format!("{v:.decimals$}")
    }
}

/// A duration in seconds as `about 3.20 h` (3 significant digits, s, min, h or days).
pub fn format_duration(seconds: f64) -> String {
    let (v, unit) = if seconds < 60.0 {
        (seconds, "s")
    } else if seconds < 3600.0 {
        (seconds / 60.0, "min")
    } else if seconds < 86_400.0 {
        (seconds / 3600.0, "h")
    } else {
        (seconds / 86_400.0, "days")
    };
    format!("about {} {unit} of one core", format_sig(v))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_i_is_small_and_the_formulas_add_up() {
        let c = Config::default();
        let e = c.estimate(&Workload::Bounds { rows: 1 });
        // 64·256 + 16·8·16 + 2·48·256 + 2·64·8·12 + 128·2² bytes.
        assert_eq!(e.memory_bytes, 64 * 256 + 16 * 8 * 16 + 2 * 48 * 256 + 2 * 64 * 8 * 12 + 128 * 4);
        assert_eq!(e.work_ops, 64.0 * 2.0 * 12.0 * 256.0 + 80.0 * 8.0);
        assert_eq!(matching_ops(4), 256.0 * 96.0);
        // The coarse search at Table I: k_c D²/π = 6287.6 · 0.1275²/π = 32.5 -> 34 rings of 256.
        let s = Sizes::of(&c, 12);
        assert_eq!((s.rings, s.p), (34, 256));
        // One trial: 1.0e8 operations (the calibration of OPS_PER_SECOND).
        let t = trial_ops(&s);
        assert!((0.9e8..1.2e8).contains(&t), "{t:e}");
    }

    #[test]
    fn huge_sizes_saturate_instead_of_overflowing() {
        let mut c = Config::default();
        c.array.elements = usize::MAX;
        c.band.subcarriers = usize::MAX;
        let e = c.estimate(&Workload::Locate { snrs: 1, trials: 1, threads: Some(2) });
        assert_eq!(e.memory_bytes, u64::MAX);
        let big = Limits { max_memory_bytes: u64::MAX, max_work_ops: f64::MAX };
        let err = c.check_limits(&Workload::Bounds { rows: 1 }, &big).unwrap_err();
        assert!(err.to_string().starts_with("this scenario needs more than 16 EiB;"), "{err}");
    }

    /// A robust design's samples multiply its design memory and work; a point objective's
    /// estimate is the design's; a sample count beyond memory saturates and is refused (the
    /// count that made `nfloc design` abort on a capacity overflow before it was counted).
    #[test]
    fn robust_designs_count_their_prior_samples() {
        let c = Config::default();
        let point = c.estimate(&Workload::Design { rounds: 30, prior_samples: 1 });
        let s = Sizes::of(&c, 12);
        let design_bytes: u64 = design_terms(&s).iter().map(|t| t.1).sum();
        let base_bytes: u64 = base_terms(&s).iter().map(|t| t.1).sum();
        assert_eq!(point.memory_bytes, base_bytes + design_bytes);
        // 64·2·12·256 + 64·2·12·16·8 = 589 824 bytes of design columns per sample at Table I.
        assert_eq!(design_bytes, 589_824);
        let robust = c.estimate(&Workload::Design { rounds: 30, prior_samples: 1000 });
        assert_eq!(robust.memory_bytes, base_bytes + 2 * 1000 * design_bytes);
        assert!(robust.largest_part.contains("prior sample"), "{}", robust.largest_part);
        let (pw, rw) = (point.work_ops - 2.0 * bound_ops(&s), robust.work_ops - 2.0 * bound_ops(&s));
        assert!((rw / pw - 1000.0).abs() < 1e-9, "{rw:e} / {pw:e}");
        // 10 000 samples: 11.8 GB, above the default 8 GiB; usize::MAX saturates.
        let err = c.check_limits(&Workload::Design { rounds: 30, prior_samples: 10_000 }, &Limits::default());
        assert!(err.unwrap_err().to_string().contains("NFLOC_MAX_MEMORY_GIB"));
        let huge = c.estimate(&Workload::Design { rounds: 30, prior_samples: usize::MAX });
        assert_eq!(huge.memory_bytes, u64::MAX);
    }

    #[test]
    fn the_message_carries_the_estimate_and_the_variable() {
        let mut c = Config::default();
        c.array.elements = 1 << 30;
        let err = c.check_limits(&Workload::Bounds { rows: 2 }, &Limits::default()).unwrap_err();
        // 64·2³⁰ + 16·8·16 + 2·48·2³⁰ + 2·64·8·12 + 128·2² bytes = 160 GiB (+ 15 KiB).
        assert_eq!(
            err.to_string(),
            "this scenario needs about 160 GiB; the limit is 8.00 GiB; set NFLOC_MAX_MEMORY_GIB to \
             raise it (largest part: the users' element geometry, 48·K·N bytes)"
        );
        let mut c = Config::default();
        c.band.subcarriers = 1000;
        let err = c
            .check_limits(
                &Workload::Locate { snrs: 1, trials: 1_000_000_000, threads: Some(1) },
                &Limits::default(),
            )
            .unwrap_err();
        assert!(err.to_string().contains("NFLOC_MAX_WORK"), "{err}");
    }

    #[test]
    fn formatting_has_three_significant_digits() {
        assert_eq!(format_bytes(512), "512 B");
        assert_eq!(format_bytes(8 << 30), "8.00 GiB");
        assert_eq!(format_bytes(34 << 30), "34.0 GiB");
        assert_eq!(format_sig(3.2e16), "3.20e16");
        assert_eq!(format_sig(0.004), "0.00400");
        assert_eq!(format_sig(0.0123), "0.0123");
        assert_eq!(format_sig(512.0), "512");
        assert_eq!(format_sig(12345.0), "12345");
        assert_eq!(format_sig(0.0), "0");
        assert_eq!(format_duration(7200.0), "about 2.00 h of one core");
    }

    #[test]
    fn four_significant_digits_for_the_locate_table() {
        // The efficiency and ms/trial columns of `nfloc locate`.
        assert_eq!(format_sig_n(1.0134, 4), "1.013");
        assert_eq!(format_sig_n(27.426, 4), "27.43");
        assert_eq!(format_sig_n(5558.3, 4), "5558");
        assert_eq!(format_sig_n(0.52301, 4), "0.5230");
        assert_eq!(format_sig_n(79288029842.052, 4), "7.929e10");
        assert_eq!(format_sig_n(0.0, 4), "0");
        assert_eq!(format_sig_n(f64::INFINITY, 4), "inf");
        assert_eq!(format_sig_n(3.2e16, 3), format_sig(3.2e16));
    }
}
