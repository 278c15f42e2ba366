//! `nfloc locate`: Monte Carlo of synthesis + Algorithm 1 per SNR, against both bounds.

use ap_mle::montecarlo::{McParams, McSummary, run};
use hybrid_array::AnalogConfig;
use nf_channel::Snr;
use serde_json::json;

use crate::{NflocError, Setup};

/// One SNR point of `nfloc locate`.
#[derive(Debug, Clone)]
pub struct LocateRow {
    /// SNR, dB.
    pub snr_db: f64,
    /// The run's statistics.
    pub summary: McSummary,
}

impl LocateRow {
    /// The JSON line of `--json`.
    pub fn to_json(&self) -> serde_json::Value {
        let s = &self.summary;
        json!({
            "snr_db": self.snr_db,
            "trials": s.trials,
            "rmse_m": s.rmse_m,
            "rmse_per_user_m": s.rmse_per_user_m,
            "peb_conditional_m": s.peb_conditional_m,
            "peb_known_pilot_m": s.peb_known_pilot_m,
            "efficiency": s.efficiency,
            "efficiency_per_user": s.efficiency_per_user,
            "bias_xy_m": s.bias_xy_m,
            "outlier_fraction": s.outlier_fraction,
            "seconds_per_trial": s.seconds_per_trial,
        })
    }
}

/// Runs the Monte Carlo at every SNR (trial streams depend only on `seed` and the trial index,
/// so every SNR sees the same pilot and noise draws up to scale).
pub fn locate_rows(
    setup: &Setup,
    analog: &AnalogConfig,
    snrs_db: &[f64],
    params: &McParams,
    mut on_row: impl FnMut(&LocateRow),
) -> Result<Vec<LocateRow>, NflocError> {
    let mut rows = Vec::new();
    for &snr_db in snrs_db {
        let sc = setup.scenario.with_snr(Snr::from_db(snr_db)?);
        let summary = run(&sc, analog, params)?;
        let row = LocateRow { snr_db, summary };
        on_row(&row);
        rows.push(row);
    }
    Ok(rows)
}

/// Header and row of the human-readable table.
pub fn locate_header() -> String {
    format!(
        "{:>8} {:>7} {:>12} {:>12} {:>12} {:>8} {:>9} {:>10}",
        "SNR[dB]", "trials", "RMSE[m]", "PEB_cond[m]", "PEB_known[m]", "eff", "outliers", "ms/trial"
    )
}

/// One aligned line.
pub fn locate_line(r: &LocateRow) -> String {
    let s = &r.summary;
    format!(
        "{:>8.2} {:>7} {:>12.3e} {:>12.3e} {:>12.3e} {:>8.3} {:>9.4} {:>10.2}",
        r.snr_db,
        s.trials,
        s.rmse_m,
        s.peb_conditional_m,
        s.peb_known_pilot_m,
        s.efficiency,
        s.outlier_fraction,
        s.seconds_per_trial * 1e3
    )
}
