//! `heatmap`: the PEB map of one user over a 20 m × 20 m grid in front of the array, with `Q`
//! designed for a fixed focal point, −10 dB (docs/model.md §9), and the claim C1.

use std::path::Path;

use fim_crb::{Bound, NoiseReference, single_user_peb_map};
use hybrid_array::Combiner;
use nf_channel::{Cartesian, Polar, Snr};
use nfloc::{Config, NflocError, UserConfig};
use serde_json::json;

use crate::claims::*;
use crate::engine::opt;
use crate::experiment::{
    Experiment, Finished, Plan, Row, SchemeDef, Setting, Table, Unit, UnitContext, analog_for, setup_at,
};
use crate::plot::{self, XAxis};
use crate::{ExperimentError, Figure};

scheme_ids! {
    /// The one scheme of the heatmap.
    pub enum HeatmapScheme {
        /// The paper-objective design for the focal point.
        FocalPoint = "Optimal (focal point)",
    }
}

/// The focal point: user 1 of Table I, (8 m, π/4).
pub const HEATMAP_FOCUS: Polar = Polar::new(8.0, std::f64::consts::FRAC_PI_4);

/// The grid of the map: `side × side` square cells over `x ∈ [0, 20]` m, `y ∈ [−10, 10]` m
/// (docs/model.md §9: 200 × 200 cells of 0.1 m; quick: 50 × 50).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeatmapGrid {
    /// Cells per side.
    pub side: usize,
}

impl HeatmapGrid {
    /// The grid's extent along each axis, m.
    pub const EXTENT_M: f64 = 20.0;

    /// The grid of a full run (200 × 200) or a quick one (50 × 50).
    pub fn new(quick: bool) -> Self {
        Self { side: if quick { 50 } else { 200 } }
    }

    /// The cell size, m.
    pub fn cell_m(self) -> f64 {
        Self::EXTENT_M / self.side as f64
    }

    /// The centre of column `i` along x, m.
    pub fn x_m(self, i: usize) -> f64 {
        (i as f64 + 0.5) * self.cell_m()
    }

    /// The centre of row `j` along y, m.
    pub fn y_m(self, j: usize) -> f64 {
        -Self::EXTENT_M / 2.0 + (j as f64 + 0.5) * self.cell_m()
    }
}

/// The `heatmap` figure: one unit per grid column.
pub struct Heatmap;

impl Experiment for Heatmap {
    fn figure(&self) -> Figure {
        Figure::Heatmap
    }

    fn title(&self) -> &'static str {
        "KnownPilot PEB of one user, Q focused on (8 m, π/4), -10 dB"
    }

    /// The x values are the grid's column indices.
    fn plan(&self, quick: bool, _trials: Option<usize>) -> Plan {
        let side = HeatmapGrid::new(quick).side;
        Plan {
            x_label: "x [m]",
            x_axis: XAxis::Linear,
            y_label: "y [m]",
            xs: (0..side).map(|i| i as f64).collect(),
            schemes: vec![SchemeDef::new(HeatmapScheme::FocalPoint, Setting::Optimal).at_snr(-10.0)],
            trials: 0,
        }
    }

    fn units(&self, plan: &Plan) -> Vec<Unit> {
        (0..plan.xs.len()).map(|x| Unit { scheme: 0, x, trials: 0..0 }).collect()
    }

    /// The one user sits at the focal point (the design's position).
    fn set_x(&self, config: &mut Config, _x: f64) {
        config.users = vec![UserConfig::polar(HEATMAP_FOCUS.range_m, HEATMAP_FOCUS.angle_rad)];
    }

    fn row_x_count(&self, xs: usize) -> usize {
        xs * xs
    }

    fn run_unit(&self, cx: &UnitContext, unit: &Unit) -> Result<Vec<Row>, NflocError> {
        let xi = unit.x;
        let setup = setup_at(self, cx.base, cx.plan, 0, 0.0)?;
        let a = cx.cache.get(0, 0, || analog_for(&setup, Setting::Optimal))?;
        let comb = Combiner::new(&a, setup.scenario.band());
        let grid = HeatmapGrid { side: cx.plan.xs.len() };
        let x_m = grid.x_m(xi);
        let pts: Vec<Cartesian> = (0..grid.side).map(|j| Cartesian::new(x_m, grid.y_m(j))).collect();
        let sc = &setup.scenario;
        let snr = Snr::from_db(sc.snr().db())?;
        let maps: Vec<Vec<f64>> = [Bound::KnownPilot, Bound::Conditional]
            .into_iter()
            .map(|b| {
                single_user_peb_map(sc.ula(), &comb, &pts, b, sc.snapshots(), &NoiseReference::PerPoint(snr))
            })
            .collect::<Result<_, _>>()?;
        Ok((0..grid.side)
            .map(|j| Row {
                x: xi * grid.side + j,
                peb_known_m: Some(maps[0][j]).filter(|v| v.is_finite()),
                peb_conditional_m: Some(maps[1][j]).filter(|v| v.is_finite()),
                ..Row::new(unit, 0, Vec::new(), [None; 3])
            })
            .collect())
    }

    /// One row per cell: `x_m, y_m, scheme, peb_known_pilot_m, peb_conditional_m`.
    fn table(&self, f: &Finished) -> Result<Table, ExperimentError> {
        let grid = HeatmapGrid { side: f.spec.xs.len() };
        let pts = cells(f);
        let records = pts
            .iter()
            .map(|&(i, k, c)| {
                vec![
                    format!("{}", grid.x_m(i / grid.side)),
                    format!("{}", grid.y_m(i % grid.side)),
                    f.spec.schemes[0].clone(),
                    opt(k),
                    opt(c),
                ]
            })
            .collect();
        let best = pts
            .iter()
            .filter_map(|p| p.1.map(|v| (v, p.0)))
            .fold((f64::INFINITY, 0), |a, b| if b.0 < a.0 { b } else { a });
        let summary = json!({
            "min_peb_known_pilot_m": best.0,
            "at_x_m": grid.x_m(best.1 / grid.side),
            "at_y_m": grid.y_m(best.1 % grid.side),
        });
        Ok(Table {
            header: vec!["x_m", "y_m", "scheme", "peb_known_pilot_m", "peb_conditional_m"],
            records,
            summary,
        })
    }

    fn plot(&self, f: &Finished, stem: &Path) -> Result<(), ExperimentError> {
        let grid = HeatmapGrid { side: f.spec.xs.len() };
        plot::heatmap(stem, self.title(), &cells(f), grid.side, grid.cell_m())?;
        Ok(())
    }

    fn claims(&self, cx: &mut Ctx) -> Vec<ClaimResult> {
        vec![claim_c1(cx)]
    }
}

/// Every cell's `(index, KnownPilot PEB, Conditional PEB)`, by cell index.
fn cells(f: &Finished) -> Vec<(usize, Option<f64>, Option<f64>)> {
    let mut pts: Vec<_> = f.rows().map(|r| (r.x, r.peb_known_m, r.peb_conditional_m)).collect();
    pts.sort_by_key(|p| p.0);
    pts
}

const C1_WORDS: &str = "the CRB for localization estimation is significantly reduced only when the user's true position is near the focal point of Q";

fn claim_c1(cx: &mut Ctx) -> ClaimResult {
    let f = Figure::Heatmap;
    let threshold = "KnownPilot PEB map (the paper's CRB, expected, L = 256) at the points 6–10 m from the array: the smallest PEB there ≤ 1.5 m from the focal point, and the median there / the smallest ≥ 3 (bounds: no Monte Carlo noise)".to_string();
    let read = |p: &Path| -> Result<Vec<(f64, f64, Option<f64>)>, ClaimsError> {
        let csv = read_csv(p, &["x_m", "y_m", "peb_known_pilot_m"])?;
        csv.records
            .iter()
            .map(|(l, r)| {
                Ok((
                    csv.required(*l, r, "x_m")?,
                    csv.required(*l, r, "y_m")?,
                    csv.number(*l, r, "peb_known_pilot_m")?,
                ))
            })
            .collect()
    };
    let t = match cx.load(f, read) {
        Loaded::Ok(t) => t,
        Loaded::Failed(why) => return unchecked("C1", f, C1_WORDS, threshold, why),
    };
    // Within the annulus 6–10 m around the focal range (closer points are better localised by
    // wavefront curvature alone, whatever Q does). Singular cells (empty) are left out.
    let pts: Vec<(f64, f64, f64)> = t
        .iter()
        .filter_map(|&(x, y, p)| Some((x, y, p?)))
        .filter(|p| (6.0..=10.0).contains(&p.0.hypot(p.1)))
        .collect();
    let focus = HEATMAP_FOCUS.to_cartesian();
    let (dist, spread, data) = if pts.is_empty() {
        let why = "no cell 6–10 m from the array has a KnownPilot PEB".to_string();
        (Err(why.clone()), Err(why), String::new())
    } else {
        let best = pts.iter().copied().fold((0.0, 0.0, f64::INFINITY), |a, b| if b.2 < a.2 { b } else { a });
        let mut sorted: Vec<f64> = pts.iter().map(|p| p.2).collect();
        sorted.sort_by(f64::total_cmp);
        let median = sorted[sorted.len() / 2];
        let d = (best.0 - focus.x_m).hypot(best.1 - focus.y_m);
        (
            Ok(Estimate::exact(d)),
            Ok(Estimate::exact(median / best.2)),
            format!(
                "smallest PEB {} m at ({}, {}) m; median {} m over {} cells; focal point ({}, {}) m",
                fmt_sig(best.2, 3),
                fmt_sig(best.0, 3),
                fmt_sig(best.1, 3),
                fmt_sig(median, 3),
                pts.len(),
                fmt_sig(focus.x_m, 3),
                fmt_sig(focus.y_m, 3)
            ),
        )
    };
    ClaimResult {
        id: "C1",
        figure: f,
        words: C1_WORDS,
        threshold,
        checks: vec![
            check(
                "distance of the smallest PEB from the focal point".into(),
                " m",
                Threshold::AtMost(1.5),
                dist,
            ),
            check("median PEB / smallest PEB".into(), "", Threshold::AtLeast(3.0), spread),
        ],
        data,
    }
}
