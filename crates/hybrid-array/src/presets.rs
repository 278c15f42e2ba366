//! Named analog presets: unit, random, fully digital, phase-shifter focus and true-time-delay
//! focus (docs/model.md §4, §8), and the focus presets on a quantisation grid
//! (docs/model.md §12).

use std::f64::consts::TAU;

use nf_channel::{Band, Polar, SPEED_OF_LIGHT_M_PER_S, Ula, UserGeometry};

use crate::{AnalogConfig, HybridError, Partition, Quantisation};

/// Phase-shifter focus on `point` at the carrier: `t = 0`, `a_n = exp(+j 2π f_c d_n / c)`
/// (docs/model.md §7 reference magnitudes; issue "ps-focus"). Coherent at `f_c` only: it splits the beam at
/// the band edges.
pub fn ps_focus(
    ula: &Ula,
    band: &Band,
    partition: Partition,
    max_delay_s: f64,
    point: Polar,
) -> Result<AnalogConfig, HybridError> {
    let geom = UserGeometry::new(ula, point);
    ps_focus_from_distances(&geom.dist_m, band, partition, max_delay_s)
}

/// The body of [`ps_focus`] from the element distances `d_n` of the focal point (shared with the
/// planar preset, docs/model.md §10).
pub(crate) fn ps_focus_from_distances(
    dist_m: &[f64],
    band: &Band,
    partition: Partition,
    max_delay_s: f64,
) -> Result<AnalogConfig, HybridError> {
    let k = TAU * band.carrier_hz() / SPEED_OF_LIGHT_M_PER_S;
    let phases = dist_m.iter().map(|&d| (k * d).rem_euclid(TAU)).collect();
    AnalogConfig::new(partition, phases, vec![0.0; partition.ttds()], max_delay_s)
}

/// True-time-delay focus on `point` (docs/model.md §8, sign check), in closed form.
///
/// With `τ_n = d_n / c`, `n0(i,l)` the first element of TTD `(i,l)` and `τ_i = min_l τ_{n0(i,l)}`:
/// - delays `t_{i,l} = min(τ_{n0(i,l)} − τ_i, t_max)`;
/// - phases `φ_n = 2π f_c (τ_n − τ_i − t_{i(n),l(n)})`.
///
/// Then `Q_m[i,n] s_{m,n} ∝ exp(−j2π f_m τ_i) · exp(−j2π (f_m − f_c)(τ_n − τ_{n0}))` when no delay
/// is clipped: every element of a chain adds in phase up to the residual across one TTD's
/// `N_s` elements, at every subcarrier. When `t_max` clips a delay the phases still make the
/// response exact at `f_c`, so `t_max = 0` gives back [`ps_focus`] up to a phase per chain.
pub fn ttd_focus(
    ula: &Ula,
    band: &Band,
    partition: Partition,
    max_delay_s: f64,
    point: Polar,
) -> Result<AnalogConfig, HybridError> {
    let geom = UserGeometry::new(ula, point);
    ttd_focus_from_distances(&geom.dist_m, band, partition, max_delay_s)
}

/// The body of [`ttd_focus`] from the element distances `d_n` of the focal point (shared with
/// the planar preset, docs/model.md §10).
pub(crate) fn ttd_focus_from_distances(
    dist_m: &[f64],
    band: &Band,
    partition: Partition,
    max_delay_s: f64,
) -> Result<AnalogConfig, HybridError> {
    if dist_m.len() != partition.elements() {
        return Err(HybridError::LengthMismatch {
            what: "phases_rad",
            expected: partition.elements(),
            got: dist_m.len(),
        });
    }
    let tau: Vec<f64> = dist_m.iter().map(|d| d / SPEED_OF_LIGHT_M_PER_S).collect();
    let (nt, ns) = (partition.ttds_per_chain(), partition.elements_per_ttd());
    let mut delays = vec![0.0; partition.ttds()];
    let mut chain_ref = vec![0.0; partition.rf_chains()];
    for (i, r) in chain_ref.iter_mut().enumerate() {
        *r = (0..nt).map(|l| tau[(i * nt + l) * ns]).fold(f64::INFINITY, f64::min);
        for l in 0..nt {
            let g = i * nt + l;
            delays[g] = (tau[g * ns] - *r).clamp(0.0, max_delay_s.max(0.0));
        }
    }
    let fc = band.carrier_hz();
    let phases = (0..partition.elements())
        .map(|n| {
            let g = n / ns;
            (TAU * fc * (tau[n] - chain_ref[g / nt] - delays[g])).rem_euclid(TAU)
        })
        .collect();
    AnalogConfig::new(partition, phases, delays, max_delay_s)
}

/// [`ps_focus`] on the grid of `quant` (docs/model.md §12): each phase rounded to its nearest
/// `b`-bit level (the delays are 0, always on the grid).
pub fn ps_focus_on_grid(
    ula: &Ula,
    band: &Band,
    partition: Partition,
    max_delay_s: f64,
    point: Polar,
    quant: &Quantisation,
) -> Result<AnalogConfig, HybridError> {
    quant.round(&ps_focus(ula, band, partition, max_delay_s, point)?)
}

/// [`ttd_focus`] on the grid of `quant` (docs/model.md §12): each delay rounded to its nearest
/// multiple of `Δt` in `[0, t_max]`, each phase to its nearest `b`-bit level.
pub fn ttd_focus_on_grid(
    ula: &Ula,
    band: &Band,
    partition: Partition,
    max_delay_s: f64,
    point: Polar,
    quant: &Quantisation,
) -> Result<AnalogConfig, HybridError> {
    quant.round(&ttd_focus(ula, band, partition, max_delay_s, point)?)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nf_channel::Scenario;

    #[test]
    fn quantised_presets_lie_on_the_grid_and_continuous_ones_are_unchanged() {
        let sc = Scenario::table_i();
        let p = Partition::new(256, 8, 16).unwrap();
        let u = sc.users()[1];
        let q = Quantisation::new(3, 10e-12).unwrap();
        let a = ttd_focus_on_grid(sc.ula(), sc.band(), p, 5e-9, u, &q).unwrap();
        assert_eq!(q.check(&a), Ok(()));
        assert!(q.check(&ttd_focus(sc.ula(), sc.band(), p, 5e-9, u).unwrap()).is_err());
        assert!(a.delays_s().iter().any(|&t| t > 0.0));
        let b = ps_focus_on_grid(sc.ula(), sc.band(), p, 5e-9, u, &q).unwrap();
        assert_eq!(q.check(&b), Ok(()));
        let c = Quantisation::CONTINUOUS;
        assert_eq!(
            ttd_focus_on_grid(sc.ula(), sc.band(), p, 5e-9, u, &c).unwrap(),
            ttd_focus(sc.ula(), sc.band(), p, 5e-9, u).unwrap()
        );
    }
}
