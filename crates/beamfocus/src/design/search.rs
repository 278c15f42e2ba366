//! The 1-D searches of the TTD step (docs/model.md §8): the envelope `max_t |P(t)|` and the
//! plain `min_t Re P(t)`, each a grid followed by golden-section refinement.

use faer::c64;

use super::ZERO;
use crate::context::ttd_phasor;

/// `Σ_m β_m z^m` by Horner's rule.
pub(super) fn horner(beta: &[c64], z: c64) -> c64 {
    beta.iter().rev().fold(ZERO, |acc, b| acc * z + b)
}

/// `P(t) = Σ_m β_m e^{j2π f_m t} = e^{j2π f_0 t} Σ_m β_m z^m`, `z = e^{j2π Δf t}` (the `f_m` are
/// equally spaced, docs/model.md §2): two exponentials and `M` products instead of `M` exponentials.
pub(super) fn trig_sum(freqs: &[f64], beta: &[c64], t: f64) -> c64 {
    let mm = freqs.len();
    if mm == 1 {
        return beta[0] * ttd_phasor(freqs[0], t);
    }
    let df = (freqs[mm - 1] - freqs[0]) / (mm - 1) as f64;
    ttd_phasor(freqs[0], t) * horner(beta, ttd_phasor(df, t))
}

/// `|P(t)|²` (the common carrier factor has unit modulus).
pub(super) fn envelope2(freqs: &[f64], beta: &[c64], t: f64) -> f64 {
    let mm = freqs.len();
    let df = (freqs[mm - 1] - freqs[0]) / (mm - 1) as f64;
    horner(beta, ttd_phasor(df, t)).norm_sqr()
}

/// Golden-section search for the maximum of `f` on `[lo, hi]` (60 iterations: the bracket shrinks
/// by `0.618⁶⁰ ≈ 3·10⁻¹³`).
pub(super) fn golden_max(lo: f64, hi: f64, f: impl Fn(f64) -> f64) -> (f64, f64) {
    let r = 0.5 * (5f64.sqrt() - 1.0);
    let (mut a, mut b) = (lo, hi);
    let mut x1 = b - r * (b - a);
    let mut x2 = a + r * (b - a);
    let (mut f1, mut f2) = (f(x1), f(x2));
    for _ in 0..60 {
        if f1 >= f2 {
            b = x2;
            x2 = x1;
            f2 = f1;
            x1 = b - r * (b - a);
            f1 = f(x1);
        } else {
            a = x1;
            x1 = x2;
            f1 = f2;
            x2 = a + r * (b - a);
            f2 = f(x2);
        }
    }
    if f1 >= f2 { (x1, f1) } else { (x2, f2) }
}

/// The grid of [`max_envelope`] for one band and one `t_hi`, with the phasors
/// `e^{j2π Δf t_j}` of its points computed once: every TTD update of a step searches the same
/// grid (docs/design.md "Design speed"; the values are those [`envelope2`] computes, bit for bit).
#[derive(Debug, Clone)]
pub(crate) struct EnvelopeGrid {
    t_hi: f64,
    step: f64,
    /// `e^{j2π Δf j·step}`, `j = 0..=q`; empty when the search is trivial (`t_hi = 0` or one
    /// subcarrier).
    z: Vec<c64>,
}

impl EnvelopeGrid {
    pub(crate) fn new(freqs: &[f64], t_hi: f64) -> Self {
        let mm = freqs.len();
        let span = freqs[mm - 1] - freqs[0];
        if !(t_hi > 0.0 && span > 0.0) {
            return Self { t_hi, step: 0.0, z: Vec::new() };
        }
        let q = ((8.0 * span * t_hi).ceil() as usize).max(8);
        let step = t_hi / q as f64;
        let df = span / (mm - 1) as f64;
        let z = (0..=q).map(|j| ttd_phasor(df, j as f64 * step)).collect();
        Self { t_hi, step, z }
    }
}

/// `argmax_{t ∈ [0, t_hi]} |P(t)|` and `P` there. The envelope is a trigonometric polynomial of
/// degree `M − 1` in `Δf·t`: a grid of 8 points per period of its highest harmonic, then
/// golden-section refinement of every grid local maximum (two peaks of nearly equal height can
/// swap order on the grid).
#[cfg(test)]
pub(crate) fn max_envelope(freqs: &[f64], beta: &[c64], t_hi: f64) -> (f64, c64) {
    max_envelope_on(&EnvelopeGrid::new(freqs, t_hi), freqs, beta)
}

/// [`max_envelope`] on a precomputed grid. A grid local maximum that provably cannot win is not
/// refined, which changes no result: its refinement stays within `[t₀ − step, t₀ + step]`,
/// where `|P(t)| ≤ |P(t₀)| + step·2πΔf Σ_m |m − c| |β_m|` (`c = (M − 1)/2`; `|P|` does not
/// change when the common factor `e^{j2π c Δf t}` is taken out, and that bounds the derivative
/// of the rest), so when that bound (with a 1e-9 relative margin for rounding) is below the
/// refined value of the highest grid maximum, the candidate's refined value is smaller than the
/// winner's and the first-best choice in grid order is the same.
pub(crate) fn max_envelope_on(grid: &EnvelopeGrid, freqs: &[f64], beta: &[c64]) -> (f64, c64) {
    if grid.z.is_empty() {
        return (0.0, trig_sum(freqs, beta, 0.0));
    }
    let (t_hi, step) = (grid.t_hi, grid.step);
    let q = grid.z.len() - 1;
    let v: Vec<f64> = grid.z.iter().map(|&z| horner(beta, z).norm_sqr()).collect();
    let peaks: Vec<usize> =
        (0..=q).filter(|&j| (j == 0 || v[j - 1] <= v[j]) && (j == q || v[j + 1] <= v[j])).collect();
    let refine = |j: usize| {
        let t0 = j as f64 * step;
        let (lo, hi) = ((t0 - step).max(0.0), (t0 + step).min(t_hi));
        let (t, val) = golden_max(lo, hi, |t| envelope2(freqs, beta, t));
        if val >= v[j] { (t, val) } else { (t0, v[j]) }
    };
    let mm = freqs.len();
    let df = (freqs[mm - 1] - freqs[0]) / (mm - 1) as f64;
    let c = 0.5 * (mm - 1) as f64;
    let slope: f64 = beta.iter().enumerate().map(|(m, b)| (m as f64 - c).abs() * b.norm()).sum();
    let reach = step * std::f64::consts::TAU * df * slope;
    // The highest grid maximum (the first of equal ones) is refined first.
    let top = peaks.iter().copied().fold(None, |b: Option<usize>, j| match b {
        Some(b) if v[b] >= v[j] => Some(b),
        _ => Some(j),
    });
    let top_ref = top.map(refine);
    let floor = top_ref.map_or(f64::NEG_INFINITY, |r| r.1);
    let (mut best_t, mut best_v) = (0.0, f64::NEG_INFINITY);
    for &j in &peaks {
        let (t, val) = if Some(j) == top {
            top_ref.expect("refined")
        } else {
            let bound = (v[j].sqrt() + reach).powi(2) * (1.0 + 1e-9);
            if bound < floor {
                continue;
            }
            refine(j)
        };
        if val > best_v {
            (best_t, best_v) = (t, val);
        }
    }
    (best_t, trig_sum(freqs, beta, best_t))
}

/// `argmin_{t ∈ [0, t_max]} Re P(t)`: a grid of 10 points per period of the highest subcarrier
/// (phasor recurrence, re-seeded every 64 points), then golden-section refinement of every grid
/// local minimum within `1 − cos(π/10) ≈ 4.9 %` of `Σ|β_m|` of the best grid value (a grid of
/// that density cannot miss a peak by more).
pub(crate) fn min_real_part(freqs: &[f64], beta: &[c64], t_max: f64) -> f64 {
    let f_max = freqs.iter().copied().fold(0.0, f64::max);
    if !(t_max > 0.0) {
        return 0.0;
    }
    let q = ((10.0 * f_max * t_max).ceil() as usize).max(8);
    let step = t_max / q as f64;
    let w: Vec<c64> = freqs.iter().map(|&f| ttd_phasor(f, step)).collect();
    let mut z: Vec<c64> = beta.to_vec();
    let mut v = Vec::with_capacity(q + 1);
    for j in 0..=q {
        if j % 64 == 0 && j > 0 {
            let t = j as f64 * step;
            for ((zv, &f), b) in z.iter_mut().zip(freqs).zip(beta) {
                *zv = b * ttd_phasor(f, t);
            }
        }
        v.push(z.iter().map(|c| c.re).sum::<f64>());
        for (zv, wv) in z.iter_mut().zip(&w) {
            *zv *= wv;
        }
    }
    let grid_best = v.iter().copied().fold(f64::INFINITY, f64::min);
    let slack = (1.0 - (std::f64::consts::PI / 10.0).cos()) * beta.iter().map(|b| b.norm()).sum::<f64>();
    let (mut best_t, mut best_v) = (0.0, f64::INFINITY);
    for j in 0..=q {
        let left = j == 0 || v[j - 1] >= v[j];
        let right = j == q || v[j + 1] >= v[j];
        if !(left && right && v[j] <= grid_best + slack) {
            continue;
        }
        let t0 = j as f64 * step;
        let (lo, hi) = ((t0 - step).max(0.0), (t0 + step).min(t_max));
        let (t, neg) = golden_max(lo, hi, |t| -trig_sum(freqs, beta, t).re);
        let (t, val) = if -neg <= v[j] { (t, -neg) } else { (t0, v[j]) };
        if val < best_v {
            (best_t, best_v) = (t, val);
        }
    }
    best_t
}

#[cfg(test)]
mod tests {
    use rand::{RngExt, SeedableRng};

    use super::*;

    /// The search as it was before the grid cache and the pruning: every grid local maximum
    /// refined, in grid order.
    fn unpruned(freqs: &[f64], beta: &[c64], t_hi: f64) -> (f64, c64) {
        let mm = freqs.len();
        let span = freqs[mm - 1] - freqs[0];
        let q = ((8.0 * span * t_hi).ceil() as usize).max(8);
        let step = t_hi / q as f64;
        let v: Vec<f64> = (0..=q).map(|j| envelope2(freqs, beta, j as f64 * step)).collect();
        let (mut best_t, mut best_v) = (0.0, f64::NEG_INFINITY);
        for j in 0..=q {
            let left = j == 0 || v[j - 1] <= v[j];
            let right = j == q || v[j + 1] <= v[j];
            if !(left && right) {
                continue;
            }
            let t0 = j as f64 * step;
            let (lo, hi) = ((t0 - step).max(0.0), (t0 + step).min(t_hi));
            let (t, val) = golden_max(lo, hi, |t| envelope2(freqs, beta, t));
            let (t, val) = if val >= v[j] { (t, val) } else { (t0, v[j]) };
            if val > best_v {
                (best_t, best_v) = (t, val);
            }
        }
        (best_t, trig_sum(freqs, beta, best_t))
    }

    /// The cached, pruned search returns exactly (`==`) what refining every grid maximum
    /// returns, on 2000 random sums (Table I frequencies, `M = 12`, and `M = 4`; i.i.d. and
    /// one-dominant coefficients, whose envelopes have one high peak and many low ones, where the
    /// pruning acts), over one `1/Δf` and a shorter `t_max`.
    #[test]
    fn pruned_search_is_exactly_the_full_search() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(21);
        for mm in [12usize, 4] {
            let df = 30e9 / mm as f64;
            let freqs: Vec<f64> =
                (0..mm).map(|m| 300e9 + (m as f64 - (mm as f64 - 1.0) / 2.0) * df).collect();
            for t_hi in [1.0 / df, 0.13e-9] {
                let grid = EnvelopeGrid::new(&freqs, t_hi);
                for trial in 0..500 {
                    let beta: Vec<c64> = (0..mm)
                        .map(|m| {
                            let s = if trial % 2 == 1 && m == trial % mm { 10.0 } else { 1.0 };
                            c64::new(s * rng.random_range(-1.0..1.0), s * rng.random_range(-1.0..1.0))
                        })
                        .collect();
                    let want = unpruned(&freqs, &beta, t_hi);
                    assert!(
                        max_envelope_on(&grid, &freqs, &beta) == want,
                        "M {mm} t_hi {t_hi} trial {trial}"
                    );
                    assert!(max_envelope(&freqs, &beta, t_hi) == want);
                }
            }
        }
    }
}
