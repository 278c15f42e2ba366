//! `nfloc crb`: the bounds of a scenario over a list of SNRs.

use fim_crb::{
    Bound, FisherInfo, MapPlane, NoiseReference, PilotModel, PlanarFisherInfo, PlanarPositionErrorBound,
    PositionErrorBound, fisher_information, planar_fisher_information, planar_single_user_peb_map,
    single_user_peb_map,
};
use hybrid_array::{AnalogConfig, Combiner};
use nf_channel::{Cartesian, Snr};
use serde_json::json;

use crate::{NflocError, PlanarSetup, Setup};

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
    /// Every series, in the order they are listed.
    pub const ALL: [BoundSeries; 5] = [
        BoundSeries::KnownPilot,
        BoundSeries::PilotGain,
        BoundSeries::PilotClock,
        BoundSeries::Conditional,
        BoundSeries::PaperStyle,
    ];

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
            .map(|t| {
                t.parse::<BoundSeries>().map_err(|e| NflocError::InvalidArgument {
                    name: "--bound",
                    message: format!("unknown bound {:?}; expected {}", e.given, e.expected_text()),
                })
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

    /// One name of [`BoundSeries::parse_list`] (the same message for an unknown name).
    pub fn from_name(s: &str) -> Result<Self, NflocError> {
        match Self::parse_list(s)?.as_slice() {
            [one] => Ok(*one),
            _ => Err(NflocError::InvalidArgument {
                name: "--bound",
                message: format!(
                    "{s:?} is not one bound; expected {}",
                    nf_channel::names::UnknownName {
                        given: s.into(),
                        expected: <Self as nf_channel::names::Named>::labels()
                    }
                    .expected_text()
                ),
            }),
        }
    }

    /// The bound and the number of snapshots `L` of this series for a scenario of `snapshots`.
    pub fn bound_and_snapshots(self, snapshots: usize) -> (Bound, usize) {
        match self {
            BoundSeries::KnownPilot => (Bound::KnownPilot, snapshots),
            BoundSeries::Conditional => (Bound::Conditional, snapshots),
            BoundSeries::PaperStyle => (Bound::KnownPilot, 1),
            BoundSeries::PilotGain => (Bound::PilotGain, snapshots),
            BoundSeries::PilotClock => (Bound::PilotClock, snapshots),
        }
    }

    /// The polar Fisher information of this series (docs/model.md §7, expected pilots) for
    /// `setup` at `snr` through `comb`.
    pub fn fisher(self, setup: &Setup, comb: &Combiner, snr: Snr) -> Result<FisherInfo, NflocError> {
        let sc = setup.scenario.with_snr(snr);
        let (bound, l) = self.bound_and_snapshots(sc.snapshots());
        Ok(fisher_information(&sc, comb, bound, PilotModel::Expected { snapshots: l })?)
    }

    /// The PEB of this series for `setup` at `snr` through `comb`.
    pub fn peb(self, setup: &Setup, comb: &Combiner, snr: Snr) -> Result<PositionErrorBound, NflocError> {
        Ok(self.fisher(setup, comb, snr)?.peb()?)
    }
}

nf_channel::impl_named!(BoundSeries);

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

/// The single-user PEB map of docs/model.md §7 (`K = 1` fast path, noise referred to each
/// point: `σ_m² = α_m(p)²/SNR`) at the points `(x_m[i], y_m[j])`, metres, row-major with one row
/// per `y`: entry `j·len(x_m) + i`. A point that is not a valid user position (behind the
/// array, on an element) or whose FIM is singular is `+∞`. `snr_db` defaults to the scenario's.
pub fn peb_map(
    setup: &Setup,
    analog: &AnalogConfig,
    x_m: &[f64],
    y_m: &[f64],
    bound: BoundSeries,
    snr_db: Option<f64>,
) -> Result<Vec<f64>, NflocError> {
    for (name, v) in [("--x-m", x_m), ("--y-m", y_m)] {
        if v.is_empty() {
            return Err(NflocError::InvalidArgument { name, message: "needs at least one value".into() });
        }
        if let Some(bad) = v.iter().find(|x| !x.is_finite()) {
            return Err(NflocError::InvalidArgument {
                name,
                message: format!("{bad} is not a finite number"),
            });
        }
    }
    let sc = &setup.scenario;
    let snr = Snr::from_db(snr_db.unwrap_or(sc.snr().db()))?;
    let comb = Combiner::new(analog, sc.band());
    let points: Vec<Cartesian> =
        y_m.iter().flat_map(|&y| x_m.iter().map(move |&x| Cartesian::new(x, y))).collect();
    let (b, l) = bound.bound_and_snapshots(sc.snapshots());
    Ok(single_user_peb_map(sc.ula(), &comb, &points, b, l, &NoiseReference::PerPoint(snr))?)
}

/// An aligned human-readable table of the rows.
pub fn crb_table(rows: &[CrbRow]) -> String {
    aligned_table(
        &[("PEB", "m"), ("std_d", "m"), ("std_th", "rad")],
        rows.iter().map(|r| {
            let p = &r.peb;
            let users = (0..p.per_user_m.len())
                .map(|i| vec![Some(p.per_user_m[i]), Some(p.std_range_m[i]), Some(p.std_angle_rad[i])])
                .collect();
            (r.snr_db, r.bound, p.total_m, p.user_mean_m, users)
        }),
    )
}

/// The table of [`crb_table`] and [`planar_crb_table`]: one line per (SNR, bound) with the total
/// and user-averaged PEB, then per user one column per `(name, unit)` of `per_user` (headed
/// `name{k}[unit]`), every number with 4 significant digits and a missing one as `n/a`. Each row
/// gives `(SNR in dB, bound, total PEB, user-mean PEB, per user its cells)`.
fn aligned_table(
    per_user: &[(&str, &str)],
    rows: impl Iterator<Item = (f64, BoundSeries, f64, f64, Vec<Vec<Option<f64>>>)>,
) -> String {
    let rows: Vec<_> = rows.collect();
    let k = rows.first().map_or(0, |r| r.4.len());
    let mut out = format!("{:>8}  {:<12} {:>12} {:>12}", "SNR[dB]", "bound", "PEB[m]", "mean PEB[m]");
    for i in 0..k {
        for (name, unit) in per_user {
            out.push_str(&format!(" {:>12}", format!("{name}{i}[{unit}]")));
        }
    }
    out.push('\n');
    for (snr_db, bound, total, mean, users) in &rows {
        out.push_str(&format!("{snr_db:>8.2}  {:<12} {total:>12.3e} {mean:>12.3e}", bound.name()));
        for cell in users.iter().flatten() {
            match cell {
                Some(v) => out.push_str(&format!(" {v:>12.3e}")),
                None => out.push_str(&format!(" {:>12}", "n/a")),
            }
        }
        out.push('\n');
    }
    out
}

// ---------------------------------------------------------------------------------------------
// Planar arrays (docs/model.md §10)

impl BoundSeries {
    /// Whether the series exists on a planar array with elevation (`rows ≥ 2`): KnownPilot,
    /// Conditional and paper-style do; the pilot bounds of docs/model.md §11 are not extended to
    /// three parameters per user yet.
    pub fn is_planar(self) -> bool {
        !matches!(self, BoundSeries::PilotGain | BoundSeries::PilotClock)
    }

    /// The polar Fisher information of this series (expected pilots) for a planar `setup` at
    /// `snr` through `comb`: `3K` parameters `[d.., θ.., φ..]` when `rows ≥ 2`
    /// (docs/model.md §7, §10).
    pub fn planar_fisher(
        self,
        setup: &PlanarSetup,
        comb: &Combiner,
        snr: Snr,
    ) -> Result<PlanarFisherInfo, NflocError> {
        let sc = setup.scenario.with_snr(snr);
        let (bound, l) = self.bound_and_snapshots(sc.snapshots());
        Ok(planar_fisher_information(&sc, comb, bound, PilotModel::Expected { snapshots: l })?)
    }
}

/// The usage error of a bound series that a planar array does not offer, naming `--bound`.
fn check_planar_bounds(setup: &PlanarSetup, bounds: &[BoundSeries]) -> Result<(), NflocError> {
    let ura = setup.scenario.ura();
    if let Some(b) = bounds.iter().find(|b| ura.is_planar() && !b.is_planar()) {
        return Err(NflocError::InvalidArgument {
            name: "--bound",
            message: format!(
                "{} is not available on planar arrays (array.rows = {} >= 2) yet; use known-pilot, \
                 conditional or paper-style",
                b.name(),
                ura.rows()
            ),
        });
    }
    Ok(())
}

/// One output row of `nfloc crb` on a planar array.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanarCrbRow {
    /// SNR, dB.
    pub snr_db: f64,
    /// Which series.
    pub bound: BoundSeries,
    /// The bound: 3-D PEBs and the polar standard deviations, with the elevation's.
    pub peb: PlanarPositionErrorBound,
}

/// Every (SNR, bound) row of a planar setup (docs/model.md §10), SNR-major, computed before
/// anything is printed. The pilot bounds are a usage error naming `--bound` when `rows ≥ 2`.
pub fn planar_crb_rows(
    setup: &PlanarSetup,
    analog: &AnalogConfig,
    bounds: &[BoundSeries],
    snrs_db: &[f64],
) -> Result<Vec<PlanarCrbRow>, NflocError> {
    check_planar_bounds(setup, bounds)?;
    let comb = Combiner::new(analog, setup.scenario.band());
    let mut rows = Vec::with_capacity(bounds.len() * snrs_db.len());
    for &snr_db in snrs_db {
        let snr = Snr::from_db(snr_db)?;
        for &bound in bounds {
            let peb = bound.planar_fisher(setup, &comb, snr)?.peb()?;
            rows.push(PlanarCrbRow { snr_db, bound, peb });
        }
    }
    Ok(rows)
}

impl PlanarCrbRow {
    /// The row as the JSON object of `--json`: the keys of [`CrbRow::to_json`] (`std_angle_rad`
    /// is the azimuth's) and `std_elevation_rad` (radians, one per user) when the array has an
    /// elevation parameter (docs/decisions.md: absent for a linear array, whose JSON is unchanged).
    pub fn to_json(&self) -> serde_json::Value {
        let p = &self.peb;
        let mut v = json!({
            "snr_db": self.snr_db,
            "bound": self.bound.name(),
            "peb_m": p.total_m,
            "peb_per_user_m": p.per_user_m,
            "peb_user_mean_m": p.user_mean_m,
            "std_range_m": p.std_range_m,
            "std_angle_rad": p.std_azimuth_rad,
        });
        if let Some(e) = &p.std_elevation_rad {
            v["std_elevation_rad"] = json!(e);
        }
        v
    }
}

/// An aligned human-readable table of planar rows: per user the 3-D PEB, the range, azimuth and
/// elevation standard deviations with their units.
pub fn planar_crb_table(rows: &[PlanarCrbRow]) -> String {
    aligned_table(
        &[("PEB", "m"), ("std_d", "m"), ("std_th", "rad"), ("std_ph", "rad")],
        rows.iter().map(|r| {
            let p = &r.peb;
            let users = (0..p.per_user_m.len())
                .map(|i| {
                    let ph = p.std_elevation_rad.as_ref().map(|e| e[i]);
                    vec![Some(p.per_user_m[i]), Some(p.std_range_m[i]), Some(p.std_azimuth_rad[i]), ph]
                })
                .collect();
            (r.snr_db, r.bound, p.total_m, p.user_mean_m, users)
        }),
    )
}

/// The plane and the two grids `(u, v)` of a planar array's map from the coordinates the CLI's
/// `nfloc map` takes (`--plane`, `--x-m`, `--y-m`, `--z-m`; the Python package takes the same):
/// `xy` (the default) maps `x` × `y` at the height `z` (one value, default 0 m); `yz` maps `y` × `z`
/// at the distance `x` (one value) in front of the array (docs/model.md §10). A list where one value
/// is expected, a missing grid or an unknown plane is a usage error naming its option.
pub fn planar_map_grid<'a>(
    plane: Option<&str>,
    x_m: &'a [f64],
    y_m: &'a [f64],
    z_m: &'a [f64],
) -> Result<(MapPlane, &'a [f64], &'a [f64]), NflocError> {
    let one = |name: &'static str, vals: &[f64], what: &str| match vals {
        [v] => Ok(*v),
        _ => Err(NflocError::InvalidArgument {
            name,
            message: format!("the {what} takes one value, got {}", vals.len()),
        }),
    };
    match plane.unwrap_or("xy") {
        "xy" => {
            let z = if z_m.is_empty() { 0.0 } else { one("--z-m", z_m, "xy plane's height")? };
            Ok((MapPlane::Xy { z_m: z }, x_m, y_m))
        }
        "yz" => {
            let x = one("--x-m", x_m, "yz plane's distance in front of the array")?;
            if z_m.is_empty() {
                return Err(NflocError::InvalidArgument {
                    name: "--z-m",
                    message: "the yz plane needs the grid's z coordinates".into(),
                });
            }
            Ok((MapPlane::Yz { x_m: x }, y_m, z_m))
        }
        other => Err(NflocError::InvalidArgument {
            name: "--plane",
            message: format!("unknown plane {other:?}; expected xy or yz"),
        }),
    }
}

/// The usage error of a planar map's options (`--plane`, `--z-m`) given for a linear array, whose
/// map is the x–y plane of its users (docs/model.md §7).
pub fn check_linear_map_args(plane: Option<&str>, z_m: &[f64]) -> Result<(), NflocError> {
    let name = if plane.is_some() {
        "--plane"
    } else if !z_m.is_empty() {
        "--z-m"
    } else {
        return Ok(());
    };
    Err(NflocError::InvalidArgument {
        name,
        message:
            "only for a planar array (array.rows >= 2); a linear array's map is the x-y plane of its users"
                .into(),
    })
}

/// The single-user PEB map of a planar array on a plane of points (docs/model.md §10; the `K = 1`
/// case of both bounds with three parameters, noise referred to each point: `σ_m² = α_m(p)²/SNR`):
/// at the points `(u[i], v[j])` of `plane` ([`MapPlane::points`]), metres, row-major with one row
/// per `v`: entry `j·len(u) + i`. A point that is not a valid user position or whose FIM is
/// singular is `+∞`. `snr_db` defaults to the scenario's. The pilot bounds are a usage error
/// naming `--bound` when `rows ≥ 2`.
pub fn planar_peb_map(
    setup: &PlanarSetup,
    analog: &AnalogConfig,
    plane: MapPlane,
    u: &[f64],
    v: &[f64],
    bound: BoundSeries,
    snr_db: Option<f64>,
) -> Result<Vec<f64>, NflocError> {
    // The option names of each coordinate: the plane's two free axes and its fixed one.
    let (fixed, names) = match plane {
        MapPlane::Xy { z_m } => (("--z-m", z_m), ["--x-m", "--y-m"]),
        MapPlane::Yz { x_m } => (("--x-m", x_m), ["--y-m", "--z-m"]),
    };
    if !fixed.1.is_finite() {
        return Err(NflocError::InvalidArgument {
            name: fixed.0,
            message: format!("{} is not a finite number", fixed.1),
        });
    }
    for (name, vals) in [(names[0], u), (names[1], v)] {
        if vals.is_empty() {
            return Err(NflocError::InvalidArgument { name, message: "needs at least one value".into() });
        }
        if let Some(bad) = vals.iter().find(|x| !x.is_finite()) {
            return Err(NflocError::InvalidArgument {
                name,
                message: format!("{bad} is not a finite number"),
            });
        }
    }
    check_planar_bounds(setup, &[bound])?;
    let sc = &setup.scenario;
    let snr = Snr::from_db(snr_db.unwrap_or(sc.snr().db()))?;
    let comb = Combiner::new(analog, sc.band());
    let (b, l) = bound.bound_and_snapshots(sc.snapshots());
    let points = plane.points(u, v);
    Ok(planar_single_user_peb_map(sc.ura(), &comb, &points, b, l, &NoiseReference::PerPoint(snr))?)
}
