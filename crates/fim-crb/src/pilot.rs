//! The pilot-aware bounds of docs/model.md §11: `pilot-gain` (pilots and transmit times known, one
//! unknown complex gain `g_k` per user) and `pilot-clock` (also an unknown clock offset `δ_k`).
//!
//! **Model.** The noiseless combined mean is `μ_m(l) = Q_m Σ_k g_k e^{−j2πf_mδ_k} s_{m,k} c_k(l)`
//! at `g_k = 1`, `δ_k = 0`. Every derivative has the form `∂μ_m(l)/∂ϑ_i = h_{m,i} c_{k(i)}(l)` with
//! `h_{m,i} ∈ C^{N_d}` (with `s = s_{m,k}` and `k_m = 2πf_m/c`):
//!
//! | parameter | `h_{m,i}` |
//! |---|---|
//! | `d_k` | `Q_m ∂s/∂d_k` |
//! | `θ_k` | `Q_m ∂s/∂θ_k` |
//! | `Re g_k` | `Q_m s` |
//! | `Im g_k` | `j Q_m s` |
//! | `c·δ_k` (metres) | `−j k_m Q_m s` |
//!
//! so the real FIM `F = (2/(N_t N_s)) Σ_m σ_m⁻² Σ_l Re{(∂μ)ᴴ ∂μ}` is `Re{Σ_m c_m (h_iᴴ h_j) P_{k(i)k(j)}}`,
//! `c_m = 2/(N_t N_s σ_m²)`, with the pilot Gram `P_{ab} = Σ_l c_a(l)* c_b(l)`. The clock offset is
//! carried as `c·δ_k` (metres): the same span, better scaled.
//!
//! **Stacking.** Write `P = Wᴴ W` with a factor `W` (`R × K`). Then `F_ij = Re⟨x_i, x_j⟩` for the
//! stacked vectors `x_i[(m, r)] = sqrt(c_m) W_{r,k(i)} h_{m,i}` (length `M·R·N_d`). Expected
//! pilots: `P = L·I`, the users decouple exactly, and each user is stacked over `m` alone (`W = 1`,
//! times `L`). Realised pilots: `W` is the triangular factor of the `L × K` pilot matrix
//! `X_{l,a} = c_a(l)` from `hybrid_array::orth` (`X = U W`, `K` rows), or `X` itself (`L` rows)
//! when the pilots of a user lie in the span of the others' (e.g. `L < K`). Either way the Gram
//! that enters is exactly Hermitian, `WᴴW` formed inside the inner products (docs/model.md §11).
//!
//! **Schur complement by projection.** The parameters are real, so the position bound is
//! `F_pp − F_pν F_νν⁻¹ F_νp = Re{(Π⊥ x_p)ᴴ (Π⊥ x_p)}` with `Π⊥` the *real* orthogonal projection off
//! the real span of the nuisance vectors. The real span of `{x, jx, −j k x}` is not a complex
//! subspace, so the vectors are taken in their real embedding `[Re z_0, Im z_0, Re z_1, …]`
//! (stored as `c64` with zero imaginary parts, on which complex Gram–Schmidt is exactly real
//! Gram–Schmidt) and orthonormalised by the one kernel `hybrid_array::orth` (docs/model.md §7,
//! docs/decisions.md).
//!
//! **Range column.** The Schur complement does not change when a multiple of a nuisance column is
//! added to a position column, so nuisance directions are dropped from the range column before the
//! projection (the cancellation docs/model.md §7 describes for the Conditional bound):
//! `∂s/∂d = −s/d − j k_m s − j k_m s ∘ (∂d_{k,n}/∂d − 1)`. The first term lies along `Re g`, the
//! second along `c·δ`. `pilot-gain` uses `−j k_m s ∘ ∂d_{k,n}/∂d` (group delay and curvature),
//! `pilot-clock` the curvature part `−j k_m s ∘ (∂d_{k,n}/∂d − 1)` only.
//!
//! **`M = 1`.** The `c·δ` column is then `−k_c` times the `Im g` column: `pilot-clock` is defined as
//! `pilot-gain` (δ dropped; docs/model.md §11), bit for bit.

use faer::c64;
use hybrid_array::{CombinedSteering, OrthoError, orthonormalize, project_out};
use nf_channel::steering::{common_phase, path_gain, wavenumber};
use nf_channel::{Pilots, Polar};

use crate::CrbError;

const ZERO: c64 = c64::new(0.0, 0.0);

/// The nuisances of one user in the order they are orthonormalised.
const NUISANCE_NAMES: [&str; 3] = ["Re g", "Im g", "clock offset"];

/// Reusable buffers: the stacked real-embedded nuisance and position columns and the pilot factor.
#[derive(Debug, Clone, Default)]
pub(crate) struct PilotScratch {
    nuis: Vec<c64>,
    pos: Vec<c64>,
    factor: Vec<c64>,
}

/// How many nuisances a user has: 3 with a clock offset, 2 without.
fn per_user(clock: bool) -> usize {
    if clock { 3 } else { 2 }
}

/// Writes the real embedding of `z` at complex position `at` of a stacked column.
#[inline]
fn put(col: &mut [c64], at: usize, z: c64) {
    col[2 * at] = c64::new(z.re, 0.0);
    col[2 * at + 1] = c64::new(z.im, 0.0);
}

/// Where one user's columns of one block go.
struct Slots {
    /// Complex offset of the block inside each stacked column (`block · N_d`).
    offset: usize,
    /// Real length of a stacked column (in `c64` slots).
    len: usize,
    /// Column indices of `d_k` and `θ_k` in the position buffer.
    range: usize,
    angle: usize,
    /// Column index of `Re g_k` in the nuisance buffer (`Im g_k`, `c·δ_k` follow).
    nuisance: usize,
}

/// The columns of one user on one block (subcarrier `m`, pilot-factor row `r`), all multiplied by
/// `z = sqrt(c_m) α_{m,k} ρ_{m,k} W_{r,k}` (the common phase `ρ` matters only across users).
#[allow(clippy::too_many_arguments)]
fn write_block(
    steer: &CombinedSteering,
    m: usize,
    km: f64,
    z: c64,
    clock: bool,
    at: &Slots,
    pos: &mut [c64],
    nuis: &mut [c64],
) {
    let (q0, q1, q2) = (steer.phasor(m), steer.range_weighted(m), steer.angle_weighted(m));
    // z·(−j k_m) and z·j.
    let zk = c64::new(z.im * km, -z.re * km);
    let zj = c64::new(-z.im, z.re);
    let len = at.len;
    for i in 0..q0.len() {
        let e = at.offset + i;
        put(&mut pos[at.range * len..(at.range + 1) * len], e, zk * q1[i]);
        put(&mut pos[at.angle * len..(at.angle + 1) * len], e, zk * q2[i]);
        put(&mut nuis[at.nuisance * len..(at.nuisance + 1) * len], e, z * q0[i]);
        put(&mut nuis[(at.nuisance + 1) * len..(at.nuisance + 2) * len], e, zj * q0[i]);
        if clock {
            put(&mut nuis[(at.nuisance + 2) * len..(at.nuisance + 3) * len], e, zk * q0[i]);
        }
    }
}

/// Orthonormalises the nuisance columns (the one Gram–Schmidt kernel) and projects every position
/// column off their span. `owner(j)` names nuisance column `j` for the error.
fn project_positions(
    nuis: &mut [c64],
    pos: &mut [c64],
    len: usize,
    owner: impl Fn(usize) -> (usize, &'static str),
) -> Result<(), CrbError> {
    orthonormalize(nuis, len, None).map_err(|e| {
        let j = match e {
            OrthoError::ZeroColumn { index } | OrthoError::DependentColumn { index, .. } => index,
        };
        let (user, parameter) = owner(j);
        CrbError::UnidentifiableNuisance { user, parameter }
    })?;
    for col in pos.chunks_exact_mut(len) {
        project_out(nuis, len, col, None);
    }
    Ok(())
}

/// `⟨x_i, x_j⟩` of two real-embedded columns (imaginary parts are zero).
fn real_dot(x: &[c64], y: &[c64]) -> f64 {
    x.iter().zip(y).map(|(a, b)| a.re * b.re).sum()
}

/// The `2 × 2` block `[F_dd, F_dθ, F_θθ]` of one user with expected pilots, *per snapshot*
/// (multiply by `L`): the pilot-gain or pilot-clock Schur complement of the user's own nuisances,
/// from its combined steering `steer` (range column `Full` for pilot-gain, `Curvature` for
/// pilot-clock) and `weights[m] = sqrt(c_m)`.
pub(crate) fn expected_user_block(
    steer: &CombinedSteering,
    freqs_hz: &[f64],
    user: Polar,
    user_index: usize,
    weights: &[f64],
    clock: bool,
    scratch: &mut PilotScratch,
) -> Result<[f64; 3], CrbError> {
    let nd = steer.rf_chains();
    let mm = freqs_hz.len();
    let clock = clock && mm > 1;
    let nn = per_user(clock);
    let len = 2 * mm * nd;
    scratch.nuis.clear();
    scratch.nuis.resize(nn * len, ZERO);
    scratch.pos.clear();
    scratch.pos.resize(2 * len, ZERO);
    for (m, &f) in freqs_hz.iter().enumerate() {
        let z = c64::new(weights[m] * path_gain(f, user.range_m), 0.0);
        let at = Slots { offset: m * nd, len, range: 0, angle: 1, nuisance: 0 };
        write_block(steer, m, wavenumber(f), z, clock, &at, &mut scratch.pos, &mut scratch.nuis);
    }
    project_positions(&mut scratch.nuis, &mut scratch.pos, len, |j| (user_index, NUISANCE_NAMES[j]))?;
    let (xd, xt) = scratch.pos.split_at(len);
    Ok([real_dot(xd, xd), real_dot(xd, xt), real_dot(xt, xt)])
}

/// The pilot factor `W` (`rows × K`, row-major in `scratch.factor`) with `Wᴴ W = P`: the triangular
/// factor of `X = [c_a(l)]` (`L × K`) by `hybrid_array::orth`, or `X` itself if the pilots are
/// linearly dependent over the `L` snapshots. Returns `rows`.
fn pilot_factor(pilots: &Pilots, scratch: &mut PilotScratch) -> usize {
    let (k, l) = (pilots.users(), pilots.snapshots());
    let c = pilots.symbols();
    let mut x: Vec<c64> = (0..k).flat_map(|a| (0..l).map(move |t| c[(a, t)])).collect();
    let mut r = vec![ZERO; k * k];
    scratch.factor.clear();
    if orthonormalize(&mut x, l, Some(&mut r)).is_ok() {
        scratch.factor.extend_from_slice(&r);
        k
    } else {
        scratch.factor.extend((0..l).flat_map(|t| (0..k).map(move |a| c[(a, t)])));
        l
    }
}

/// The `2K × 2K` polar FIM (row-major into `out`) of pilot-gain (`clock = false`) or pilot-clock
/// with a realised pilot sequence: every user's nuisances stacked over `(m, r)` and projected out
/// together (the users couple through the off-diagonal pilot Gram).
#[allow(clippy::too_many_arguments)]
pub(crate) fn realized_fim_into(
    steer: &[CombinedSteering],
    freqs_hz: &[f64],
    users: &[Polar],
    weights: &[f64],
    clock: bool,
    pilots: &Pilots,
    scratch: &mut PilotScratch,
    out: &mut [f64],
) -> Result<(), CrbError> {
    let kk = users.len();
    let nd = steer.first().map_or(0, CombinedSteering::rf_chains);
    let mm = freqs_hz.len();
    let clock = clock && mm > 1;
    let nn = per_user(clock);
    let rows = pilot_factor(pilots, scratch);
    let len = 2 * mm * rows * nd;
    let factor = std::mem::take(&mut scratch.factor);
    scratch.nuis.clear();
    scratch.nuis.resize(nn * kk * len, ZERO);
    scratch.pos.clear();
    scratch.pos.resize(2 * kk * len, ZERO);
    for (m, &f) in freqs_hz.iter().enumerate() {
        let km = wavenumber(f);
        for (k, u) in users.iter().enumerate() {
            let zm = common_phase(f, u.range_m) * (weights[m] * path_gain(f, u.range_m));
            for r in 0..rows {
                let at =
                    Slots { offset: (m * rows + r) * nd, len, range: k, angle: kk + k, nuisance: nn * k };
                let z = zm * factor[r * kk + k];
                write_block(&steer[k], m, km, z, clock, &at, &mut scratch.pos, &mut scratch.nuis);
            }
        }
    }
    scratch.factor = factor;
    project_positions(&mut scratch.nuis, &mut scratch.pos, len, |j| (j / nn, NUISANCE_NAMES[j % nn]))?;
    let np = 2 * kk;
    for i in 0..np {
        for j in i..np {
            let v = real_dot(&scratch.pos[i * len..(i + 1) * len], &scratch.pos[j * len..(j + 1) * len]);
            out[i * np + j] = v;
            out[j * np + i] = v;
        }
    }
    Ok(())
}
