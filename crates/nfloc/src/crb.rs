//! `nfloc crb`: the bounds of a scenario over a list of SNRs.

use fim_crb::{Bound, PilotModel, PositionErrorBound, fisher_information};
use hybrid_array::{AnalogConfig, Combiner};
use nf_channel::Snr;
use serde_json::json;

use crate::{NflocError, Setup};

/// The bound series of docs/model.md §7 and §11 that the CLI offers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum BoundSeries {
    /// KnownPilot, expected form, the scenario's `L`.
    KnownPilot,
    /// Conditional, expected form, the scenario's `L`.
    Conditional,
    /// "paper-style CRB": KnownPilot with `L = 1` (what the paper plots; compare its
    /// `peb_user_mean_m`).
    PaperStyle,
    /// PilotGain (docs/model.md §11): pilots and transmit times known, one unknown complex gain
    /// per user; expected form, the scenario's `L`.
    PilotGain,
    /// PilotClock (docs/model.md §11): as PilotGain plus an unknown clock offset per user;
    /// expected form, the scenario's `L`.
    PilotClock,
}

impl BoundSeries {
    /// CLI name.
    pub fn name(self) -> &'static str {
        match self {
            BoundSeries::KnownPilot => "known-pilot",
            BoundSeries::Conditional => "conditional",
            BoundSeries::PaperStyle => "paper-style",
            BoundSeries::PilotGain => "pilot-gain",
            BoundSeries::PilotClock => "pilot-clock",
        }
    }

    /// Parses a comma-separated list of `known-pilot`, `pilot-gain`, `pilot-clock`,
    /// `conditional`, `paper-style` (e.g. `known-pilot,pilot-gain,pilot-clock,conditional`).
    pub fn parse_list(s: &str) -> Result<Vec<Self>, NflocError> {
        s.split(',')
            .map(str::trim)
            .filter(|t| !t.is_empty())
            .map(|t| match t {
                "known-pilot" => Ok(BoundSeries::KnownPilot),
                "conditional" => Ok(BoundSeries::Conditional),
                "paper-style" => Ok(BoundSeries::PaperStyle),
                "pilot-gain" => Ok(BoundSeries::PilotGain),
                "pilot-clock" => Ok(BoundSeries::PilotClock),
                other => Err(NflocError::InvalidArgument {
                    name: "--bound",
                    message: format!(
                        "unknown bound {other:?}; expected known-pilot, pilot-gain, pilot-clock, conditional or paper-style"
                    ),
                }),
            })
            .collect::<Result<Vec<_>, _>>()
            .and_then(|v| {
                if v.is_empty() {
                    Err(NflocError::InvalidArgument { name: "--bound", message: "empty list".into() })
                } else {
                    Ok(v)
                }
            })
    }

    /// The PEB of this series for `setup` at `snr` through `comb`.
    pub fn peb(self, setup: &Setup, comb: &Combiner, snr: Snr) -> Result<PositionErrorBound, NflocError> {
        let sc = setup.scenario.with_snr(snr);
        let (bound, l) = match self {
            BoundSeries::KnownPilot => (Bound::KnownPilot, sc.snapshots()),
            BoundSeries::Conditional => (Bound::Conditional, sc.snapshots()),
            BoundSeries::PaperStyle => (Bound::KnownPilot, 1),
            BoundSeries::PilotGain => (Bound::PilotGain, sc.snapshots()),
            BoundSeries::PilotClock => (Bound::PilotClock, sc.snapshots()),
        };
        Ok(fisher_information(&sc, comb, bound, PilotModel::Expected { snapshots: l })?.peb()?)
    }
}

/// One output row of `nfloc crb`.
#[derive(Debug, Clone, PartialEq)]
pub struct CrbRow {
    /// SNR, dB.
    pub snr_db: f64,
    /// Which series.
    pub bound: BoundSeries,
    /// The bound.
    pub peb: PositionErrorBound,
}

/// Every (SNR, bound) row, SNR-major, computed before anything is printed.
pub fn crb_rows(
    setup: &Setup,
    analog: &AnalogConfig,
    bounds: &[BoundSeries],
    snrs_db: &[f64],
) -> Result<Vec<CrbRow>, NflocError> {
    let comb = Combiner::new(analog, setup.scenario.band());
    let mut rows = Vec::with_capacity(bounds.len() * snrs_db.len());
    for &snr_db in snrs_db {
        let snr = Snr::from_db(snr_db)?;
        for &bound in bounds {
            rows.push(CrbRow { snr_db, bound, peb: bound.peb(setup, &comb, snr)? });
        }
    }
    Ok(rows)
}

impl CrbRow {
    /// The row as the JSON object of the CLI's `--json` output.
    pub fn to_json(&self) -> serde_json::Value {
        json!({
            "snr_db": self.snr_db,
            "bound": self.bound.name(),
            "peb_m": self.peb.total_m,
            "peb_per_user_m": self.peb.per_user_m,
            "peb_user_mean_m": self.peb.user_mean_m,
            "std_range_m": self.peb.std_range_m,
            "std_angle_rad": self.peb.std_angle_rad,
        })
    }
}

/// An aligned human-readable table of the rows.
pub fn crb_table(rows: &[CrbRow]) -> String {
    let k = rows.first().map_or(0, |r| r.peb.per_user_m.len());
    let mut head = format!("{:>8}  {:<12} {:>12} {:>12}", "SNR[dB]", "bound", "PEB[m]", "mean PEB[m]");
    for i in 0..k {
        head.push_str(&format!(
            " {:>12} {:>12} {:>12}",
            format!("PEB{i}[m]"),
            format!("std_d{i}[m]"),
            format!("std_th{i}[rad]")
        ));
    }
    let mut out = head + "\n";
    for r in rows {
        out.push_str(&format!(
            "{:>8.2}  {:<12} {:>12.3e} {:>12.3e}",
            r.snr_db,
            r.bound.name(),
            r.peb.total_m,
            r.peb.user_mean_m
        ));
        for i in 0..k {
            out.push_str(&format!(
                " {:>12.3e} {:>12.3e} {:>12.3e}",
                r.peb.per_user_m[i], r.peb.std_range_m[i], r.peb.std_angle_rad[i]
            ));
        }
        out.push('\n');
    }
    out
}
