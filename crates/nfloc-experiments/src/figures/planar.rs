//! `planar`: a linear array and planar arrays of the same element count (256 × 1, 64 × 4, 32 × 8,
//! 16 × 16; docs/model.md §10) at Table I's band, partition (`N_d`, `N_t` over the linear index
//! `n = q·N_y + p`), `L` and spacing, with the configuration's users at elevation `φ = 0` (user 0)
//! and `φ = 0.2 rad` (user 1). Per user, against SNR: the KnownPilot and Conditional PEBs of the
//! phase-conjugate focus on user 0 (`ps-focus`, 3-D distance), and the RMSE of Algorithm 1 (3-D
//! on the planar arrays; docs/model.md §6, §10).
//!
//! Choices (docs/decisions.md, "The planar figure"): against SNR, not elevation, because the
//! elevations are fixed by issue 14 (0 and 0.2 rad) and SNR is where an estimator's threshold
//! shows; ps-focus because it is defined on every array (no 3-D design exists yet) and is the
//! setting of docs/model.md §10's magnitudes. A linear array cannot represent a user at `φ ≠ 0`:
//! its element distances `sqrt(d² + y² − 2dy cos φ sin θ)` are those of the in-plane user at the
//! same range and azimuth `θ' = asin(cos φ sin θ)`, so its data are exactly that user's and its
//! position is known only up to a rotation about the array axis. The linear row shows user 1
//! rotated into the plane `(d, θ', 0)`: its bound is the linear array's bound with the elevation
//! given (a rotation about the Y axis is an isometry, so the error of the rotated estimate is the
//! 3-D error of an estimator told φ).

use nfloc::{Config, NflocError};
use serde_json::json;

use std::ops::Range;

use ap_mle::planar_montecarlo::{PlanarTrialLocalizer, run_planar_trial};
use hybrid_array::{AnalogConfig, Combiner};
use nfloc::PlanarSetup;
use nfloc::analog::{AnalogPreset, planar_preset};

use super::near_far::{bounds_of, on_array};
use super::rmse_vs_snr::{snr_points, snr_text};
use crate::engine::{TIDY_COLUMNS, opt, tidy_table};
use crate::experiment::{
    Experiment, Finished, Plan, Row, SchemeDef, SchemeId, Setting, Table, Unit, UnitContext,
    monte_carlo_trials,
};
use crate::plot::{self, BoundKind, Kind, Panel, Series, XAxis};
use crate::{ExperimentError, Figure};

scheme_ids! {
    /// The four arrays of `planar`, 256 elements each, ps-focus on user 0.
    pub enum PlanarScheme {
        /// Table I's linear array (user 1 rotated into the plane).
        Linear = "256 × 1",
        /// 64 elements per row, 4 rows.
        Rows4 = "64 × 4",
        /// 32 elements per row, 8 rows.
        Rows8 = "32 × 8",
        /// 16 × 16.
        Rows16 = "16 × 16",
    }
}

impl PlanarScheme {
    /// The number of rows `N_z`.
    pub fn rows(self) -> usize {
        match self {
            PlanarScheme::Linear => 1,
            PlanarScheme::Rows4 => 4,
            PlanarScheme::Rows8 => 8,
            PlanarScheme::Rows16 => 16,
        }
    }
}

/// The elevation of user 1 (and of every odd-numbered user), radians; the others are at 0.
pub const ELEVATION_RAD: f64 = 0.2;

/// The per-user columns of `planar.csv`, after the tidy ones: per user `k` (the figure's two
/// users) its KnownPilot and Conditional PEBs and its RMSE (empty without trials), metres.
pub const USER_COLUMNS: [&str; 6] = [
    "peb_known_pilot_u0_m",
    "peb_conditional_u0_m",
    "rmse_u0_m",
    "peb_known_pilot_u1_m",
    "peb_conditional_u1_m",
    "rmse_u1_m",
];

/// Trials per point of `--quick` (without `--trials`).
pub const QUICK_TRIALS: usize = 4;

/// The number of users the figure is drawn for: user 0 at `φ = 0`, user 1 at [`ELEVATION_RAD`].
pub const USERS: usize = 2;

/// The configuration of scheme `id` at SNR `snr_db`: the base on the scheme's array, user 1 at
/// [`ELEVATION_RAD`], and on the linear array user 1 rotated into the plane
/// (`θ' = asin(cos φ sin θ)`, `φ = 0`; the same distance to every element).
///
/// # Errors
/// [`NflocError::InvalidConfig`] unless the base has exactly [`USERS`] users, and those of
/// [`on_array`].
pub fn config_for(base: &Config, id: PlanarScheme, snr_db: f64) -> Result<Config, NflocError> {
    if base.users.len() != USERS {
        return Err(NflocError::InvalidConfig(format!(
            "the planar figure needs exactly {USERS} [[users]] (user 0 at elevation 0, user 1 at {ELEVATION_RAD} rad), got {}",
            base.users.len()
        )));
    }
    let mut c = on_array(base, id.rows())?;
    c.signal.snr_db = snr_db;
    for (k, u) in c.users.iter_mut().enumerate() {
        let phi = if k % 2 == 1 { ELEVATION_RAD } else { 0.0 };
        if id.rows() == 1 {
            u.angle_rad = (phi.cos() * u.angle_rad.sin()).asin();
            u.elevation_rad = 0.0;
        } else {
            u.elevation_rad = phi;
        }
    }
    Ok(c)
}

/// Algorithm 1 (docs/model.md §6; 3-D on a planar array, the linear code on one row) through
/// the fixed setting `a` for the given trials, each on its stream `trial_rng(seed, t)`, the
/// estimates matched to the users: squared 3-D errors per trial and user, m².
pub fn planar_algorithm_1(
    setup: &PlanarSetup,
    a: &AnalogConfig,
    trials: Range<usize>,
    seed: u64,
) -> Result<Vec<Vec<f64>>, NflocError> {
    if trials.is_empty() {
        return Ok(Vec::new());
    }
    let sc = &setup.scenario;
    let comb = Combiner::new(a, sc.band());
    let region = ap_mle::PlanarRegion::default_for(sc.ura(), sc.band());
    let mut loc = PlanarTrialLocalizer::new(sc, &comb, ap_mle::ApParams::default())?;
    trials
        .map(|t| {
            let o = run_planar_trial(sc, &comb, &mut loc, &region, seed, t)?;
            Ok(o.errors_xyz_m.iter().map(|e| e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).collect())
        })
        .collect()
}

/// One (x, scheme) of the per-user table.
#[derive(Debug, Clone, PartialEq)]
pub struct PerUser {
    /// SNR, dB.
    pub x: f64,
    /// The scheme.
    pub scheme: String,
    /// Per user `[KnownPilot, Conditional]` PEB, m.
    pub pebs: Vec<[Option<f64>; 2]>,
    /// Per user the RMSE `sqrt(mean_t |p_k − p̂_k|²)`, m (`None` without trials).
    pub rmse: Vec<Option<f64>>,
}

/// The per-user table of a finished run, scheme-major then by x (the order of the tidy table).
pub fn per_user(f: &Finished) -> Vec<PerUser> {
    let k = f.spec.config.users.len();
    let mut out: Vec<PerUser> = Vec::new();
    for (s, name) in f.spec.schemes.iter().enumerate() {
        for (xi, &x) in f.spec.xs.iter().enumerate() {
            let rows: Vec<&Row> = f.rows().filter(|r| r.scheme == s && r.x == xi).collect();
            if rows.is_empty() {
                continue;
            }
            let pebs = rows
                .iter()
                .find_map(|r| {
                    r.extra.as_ref().and_then(|e| serde_json::from_value(e["peb_per_user_m"].clone()).ok())
                })
                .unwrap_or_else(|| vec![[None, None]; k]);
            let sq: Vec<&Vec<f64>> = rows.iter().flat_map(|r| r.sq_err.iter()).collect();
            let rmse = (0..k)
                .map(|u| {
                    (!sq.is_empty()).then(|| (sq.iter().map(|t| t[u]).sum::<f64>() / sq.len() as f64).sqrt())
                })
                .collect();
            out.push(PerUser { x, scheme: name.clone(), pebs, rmse });
        }
    }
    out
}

/// The `planar` figure.
pub struct Planar;

impl Experiment for Planar {
    fn figure(&self) -> Figure {
        Figure::Planar
    }

    fn title(&self) -> &'static str {
        "Linear vs planar arrays of 256 elements: per-user PEB and RMSE (Table I band and partition, ps-focus on user 0)"
    }

    fn plan(&self, quick: bool, trials: Option<usize>) -> Plan {
        Plan {
            x_label: "SNR [dB]",
            x_axis: XAxis::Linear,
            y_label: "PEB of the user [m]",
            xs: snr_points(quick),
            schemes: PlanarScheme::ALL.iter().map(|&s| SchemeDef::new(s, Setting::PsFocus)).collect(),
            // Quick: 4 trials (one unit per point), so `reproduce --quick` stays about a minute on
            // two cores (a 3-D trial costs ~0.1 s of CPU there).
            trials: trials.unwrap_or(if quick { QUICK_TRIALS } else { monte_carlo_trials(false, None) }),
        }
    }

    fn set_x(&self, config: &mut Config, x: f64) {
        config.signal.snr_db = x;
    }

    fn run_unit(&self, cx: &UnitContext, unit: &Unit) -> Result<Vec<Row>, NflocError> {
        let id = PlanarScheme::ALL[unit.scheme];
        let xi = unit.x;
        let setup = config_for(cx.base, id, cx.plan.xs[xi])?.planar_setup()?;
        let a = cx.cache.get(xi, unit.scheme, || planar_preset(&setup, AnalogPreset::PsFocus, 0, 1))?;
        let (mean, users) = bounds_of(&setup, &a)?;
        let sq = planar_algorithm_1(&setup, &a, unit.trials.clone(), cx.seed)?;
        let mut row = Row::new(unit, xi, sq, mean);
        row.extra = Some(json!({ "peb_per_user_m": users }));
        Ok(vec![row])
    }

    /// The tidy table (user-averaged, docs/figures.md) with per user its two PEBs and its RMSE.
    fn table(&self, f: &Finished) -> Result<Table, ExperimentError> {
        let mut t = tidy_table(f);
        let per = per_user(f);
        if per.len() != t.records.len() || per.iter().any(|p| p.pebs.len() != USERS || p.rmse.len() != USERS)
        {
            return Err(
                NflocError::Output("planar: the per-user table does not match the tidy one".into()).into()
            );
        }
        for (rec, p) in t.records.iter_mut().zip(&per) {
            for (b, r) in p.pebs.iter().zip(&p.rmse) {
                rec.extend([opt(b[0]), opt(b[1]), opt(*r)]);
            }
        }
        t.header = TIDY_COLUMNS.iter().copied().chain(USER_COLUMNS).collect();
        t.summary = json!({ "elevation_rad": [0.0, ELEVATION_RAD], "rows": t.summary });
        Ok(t)
    }

    /// Per user one panel of the Conditional PEBs (and RMSEs) and one of the KnownPilot PEBs,
    /// every array in each.
    fn plot(&self, f: &Finished, stem: &std::path::Path) -> Result<(), ExperimentError> {
        let per = per_user(f);
        let k = f.spec.config.users.len().min(USERS);
        let mut panels = Vec::new();
        for (b, bi) in [(BoundKind::Conditional, 1), (BoundKind::KnownPilot, 0)] {
            for u in 0..k {
                let phi = if u % 2 == 1 { ELEVATION_RAD } else { 0.0 };
                let mut series = Vec::new();
                for s in PlanarScheme::ALL {
                    let mine = || per.iter().filter(|p| p.scheme == s.label());
                    let pts = |g: &dyn Fn(&PerUser) -> Option<f64>| {
                        mine()
                            .filter_map(|p| g(p).filter(|v| v.is_finite() && *v > 0.0).map(|v| (p.x, v)))
                            .collect()
                    };
                    series.push(Series {
                        name: format!("{}: {}", s.label(), b.name()),
                        scheme: s.label().into(),
                        kind: Kind::Bound(b),
                        pts: pts(&|p| p.pebs[u][bi]),
                    });
                    if b == BoundKind::Conditional {
                        series.push(Series {
                            name: format!("{}: RMSE (Algorithm 1)", s.label()),
                            scheme: s.label().into(),
                            kind: Kind::Rmse,
                            pts: pts(&|p| p.rmse[u]),
                        });
                    }
                }
                let what = if b == BoundKind::Conditional { "Conditional" } else { "KnownPilot" };
                panels.push(Panel { caption: Some(format!("user {u} (φ = {phi} rad): {what}")), series });
            }
        }
        plot::lines(stem, self.title(), f.plan, panels, false)?;
        Ok(())
    }

    fn x_text(&self, x: f64) -> String {
        snr_text(x)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nf_channel::Spherical;
    use nf_channel::planar::planar_element_distance_m;

    /// The linear row's user 1 rotated into the plane has the distance of the true 3-D user to
    /// every element of the row (the linear model sees exactly that user), to rounding.
    #[test]
    fn the_rotated_user_has_the_true_distances() {
        let base = Config::default();
        let lin = config_for(&base, PlanarScheme::Linear, -10.0).unwrap();
        let u = &base.users[1];
        let (truth, rot) = (
            Spherical::new(u.range_m, u.angle_rad, ELEVATION_RAD),
            Spherical::new(lin.users[1].range_m, lin.users[1].angle_rad, lin.users[1].elevation_rad),
        );
        assert_eq!(rot.elevation_rad, 0.0);
        assert!((rot.azimuth_rad - u.angle_rad).abs() > 1e-3, "the rotation must change θ");
        for n in [0, 1, 100, 255] {
            let y = n as f64 * base.array.spacing_m;
            let (a, b) = (planar_element_distance_m(truth, y, 0.0), planar_element_distance_m(rot, y, 0.0));
            // 1e-14 relative: cos φ sin θ and sin θ' = cos φ sin θ round differently.
            assert!((a / b - 1.0).abs() < 1e-14, "element {n}: {a} vs {b}");
        }
        // The planar arrays keep the users as they are, user 1 at 0.2 rad; user 0 is untouched.
        let p = config_for(&base, PlanarScheme::Rows8, -10.0).unwrap();
        assert_eq!((p.array.elements, p.array.rows, p.array.row_spacing_m), (32, 8, base.array.spacing_m));
        assert_eq!((p.users[1].angle_rad, p.users[1].elevation_rad), (u.angle_rad, ELEVATION_RAD));
        assert_eq!(p.users[0], lin.users[0]);
    }

    /// Three users, or an element count that the rows do not divide, are configuration errors.
    #[test]
    fn bad_bases_are_errors() {
        let mut c = Config::default();
        c.users.push(c.users[0].clone());
        assert!(matches!(config_for(&c, PlanarScheme::Rows4, 0.0), Err(NflocError::InvalidConfig(_))));
        let mut c = Config::default();
        c.array.elements = 250;
        let e = config_for(&c, PlanarScheme::Rows16, 0.0).unwrap_err().to_string();
        assert!(e.contains("array.elements"), "{e}");
    }
}
