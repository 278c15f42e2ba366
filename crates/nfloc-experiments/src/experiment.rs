//! The [`Experiment`] trait, which every figure implements, and the pieces the figures share:
//! schemes, plans, units of work, rows, and Algorithm 1 through a fixed setting
//! (docs/model.md §9; docs/figures.md, "How to add a figure").

use std::collections::{BTreeMap, HashMap};
use std::ops::Range;
use std::path::Path;
use std::sync::{Arc, Mutex};

use beamfocus::{DesignOptions, Objective, Scheme, build_scheme};
use fim_crb::{Bound, PilotModel, expected_fim, fisher_information};
use hybrid_array::{AnalogConfig, Combiner};
use nf_channel::Polar;
use nfloc::{Config, NflocError, Setup};
use serde::{Deserialize, Serialize};
use serde_json::Value;

use crate::claims::{ClaimResult, Ctx};
use crate::engine::{Spec, TableRow, UnitOut, tidy_table};
use crate::plot::{self, Panel, XAxis};
use crate::{ExperimentError, Figure};

/// What the setting of a scheme is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Setting {
    /// The paper-objective design at the true positions (`t_max` of the setup).
    Optimal,
    /// The same with `t_max = 0`.
    PhaseOnly,
    /// A fixed random setting (seed 1).
    Random,
    /// Algorithm 2 from a random start (`None`) or a prior design of error σ (metres).
    Alternating(Option<f64>),
    /// Algorithm 2 from a random start redesigning for the Conditional PEB (ours).
    AlternatingPeb,
    /// Algorithm 2 with robust redesigns for `robust-mean-peb-conditional` (ours, issue 17;
    /// docs/model.md §8 "Algorithm 2 with uncertainty"): from a random start (`sigma_m: None`) or
    /// from the robust design for `N(p̂, σ² I)` around a draw of error σ (metres), with
    /// `samples` prior samples per user.
    AlternatingRobust {
        /// The start's σ, metres (`None`: a random start).
        sigma_m: Option<f64>,
        /// Prior samples per user of every robust design.
        samples: usize,
    },
    /// The `peb-conditional` design at the true positions: the robust objective's point-prior
    /// case (one sample), the reference of the robust Alternating.
    OptimalPebConditional,
    /// The phase-conjugate focus on user 0 at `f_c` (`t = 0`, `a_n = exp(+j2πf_c d_{0,n}/c)`;
    /// the `ps-focus` preset, docs/model.md §7, §11).
    PsFocus,
}

impl Setting {
    /// Whether the setting is one fixed analog configuration (not Algorithm 2).
    pub fn is_fixed(self) -> bool {
        matches!(
            self,
            Setting::Optimal
                | Setting::PhaseOnly
                | Setting::Random
                | Setting::OptimalPebConditional
                | Setting::PsFocus
        )
    }
}

/// The estimator a scheme runs on its trials (every estimator sees the same trial streams).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Estimator {
    /// Algorithm 1 (symbols unknown; docs/model.md §6), matched to the users.
    Algorithm1,
    /// A pilot estimator (docs/model.md §11), started from Algorithm 1 on the same trial; its
    /// estimates are labelled by pilot (no matching).
    Pilot(ap_mle::pilot::PilotModel),
}

/// A scheme's typed id: a figure module's enum of its schemes. Its [`label`](SchemeId::label)
/// is the `scheme` column of the tidy table, and the claims refer to schemes through it, so a
/// misspelt scheme is a compile error.
pub trait SchemeId: Copy {
    /// The scheme's name in tables, legends and claims.
    fn label(self) -> &'static str;
}

/// One scheme: its name, its setting and how it changes the base configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct SchemeDef {
    /// The `scheme` column of the tidy table (a [`SchemeId::label`]).
    pub name: &'static str,
    /// The analog setting.
    pub setting: Setting,
    /// Subcarrier override (`Some(1)`: single carrier).
    pub subcarriers: Option<usize>,
    /// Bandwidth override, Hz (the narrowband schemes).
    pub bandwidth_hz: Option<f64>,
    /// SNR override, dB.
    pub snr_db: Option<f64>,
    /// The estimator (Algorithm 1 unless a pilot estimator is named).
    pub estimator: Estimator,
}

impl SchemeDef {
    /// A scheme of `setting` with no overrides, estimated by Algorithm 1.
    pub fn new(id: impl SchemeId, setting: Setting) -> Self {
        Self {
            name: id.label(),
            setting,
            subcarriers: None,
            bandwidth_hz: None,
            snr_db: None,
            estimator: Estimator::Algorithm1,
        }
    }

    /// The same estimated by the pilot estimator of `model`.
    pub fn with_pilot(self, model: ap_mle::pilot::PilotModel) -> Self {
        Self { estimator: Estimator::Pilot(model), ..self }
    }

    /// The same at a fixed SNR.
    pub fn at_snr(self, db: f64) -> Self {
        Self { snr_db: Some(db), ..self }
    }
}

/// The x values, schemes, axes and trial counts of a figure.
#[derive(Debug, Clone)]
pub struct Plan {
    /// The x axis label.
    pub x_label: &'static str,
    /// How the x axis is drawn.
    pub x_axis: XAxis,
    /// The y axis label.
    pub y_label: &'static str,
    /// The x values (indices of grid columns for the heatmap).
    pub xs: Vec<f64>,
    /// The schemes, in table order.
    pub schemes: Vec<SchemeDef>,
    /// Monte Carlo trials per point (0: bounds only).
    pub trials: usize,
}

/// Trials per unit of work: small enough that an interruption loses little, large enough that
/// the per-unit design is amortised.
pub const CHUNK: usize = 10;

/// One unit of work.
#[derive(Debug, Clone, PartialEq)]
pub struct Unit {
    /// The scheme index.
    pub scheme: usize,
    /// The x index of a per-x unit (0 for units that cover every x).
    pub x: usize,
    /// The trials it runs.
    pub trials: Range<usize>,
}

/// One (x, scheme) result of a unit, as stored in the parts file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Row {
    /// The x index (a grid cell index for the heatmap).
    pub x: usize,
    /// The scheme index.
    pub scheme: usize,
    /// The first trial of the unit.
    pub first_trial: usize,
    /// Squared position errors, per trial and user, m².
    pub sq_err: Vec<Vec<f64>>,
    /// User-averaged KnownPilot PEB, m.
    pub peb_known_m: Option<f64>,
    /// User-averaged Conditional PEB, m.
    pub peb_conditional_m: Option<f64>,
    /// User-averaged paper-style PEB (KnownPilot, `L = 1`), m.
    pub peb_paper_style_m: Option<f64>,
    /// User-averaged PilotGain PEB (docs/model.md §11), m. Required in a parts file (a line
    /// without it was written before the pilot bounds existed and is damaged: its unit runs again
    /// with `--resume --repair`), so a resumed run never mixes rows with and without it.
    #[serde(deserialize_with = "required_option")]
    pub peb_pilot_gain_m: Option<f64>,
    /// User-averaged PilotClock PEB (docs/model.md §11), m. Required in a parts file, as above.
    #[serde(deserialize_with = "required_option")]
    pub peb_pilot_clock_m: Option<f64>,
    /// Per-trial `[KnownPilot, Conditional]` user-averaged PEBs where the setting changes with
    /// the trial (Algorithm 2); the table reports their mean over the trials (a singular trial
    /// makes the mean `+∞`, reported as empty).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub trial_pebs: Vec<[f64; 2]>,
    /// Figure-specific data (the track's estimates).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub extra: Option<Value>,
}

/// An `Option<f64>` field that must be present (as a number or `null`): serde's derive would
/// read a missing `Option` field as `None`.
fn required_option<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Option<f64>, D::Error> {
    Option::<f64>::deserialize(d)
}

impl Row {
    /// A row of `unit` at x index `x` with squared errors `sq` and the PEBs `p` (a [`Pebs`], or
    /// `[KnownPilot, Conditional, paper-style]` with the pilot bounds absent).
    pub fn new(unit: &Unit, x: usize, sq: Vec<Vec<f64>>, p: impl Into<Pebs>) -> Self {
        let p = p.into();
        Row {
            x,
            scheme: unit.scheme,
            first_trial: unit.trials.start,
            sq_err: sq,
            peb_known_m: p.known_pilot_m,
            peb_conditional_m: p.conditional_m,
            peb_paper_style_m: p.paper_style_m,
            peb_pilot_gain_m: p.pilot_gain_m,
            peb_pilot_clock_m: p.pilot_clock_m,
            trial_pebs: Vec::new(),
            extra: None,
        }
    }
}

/// The user-averaged PEBs `(1/K) Σ_k PEB_k` of one setting (docs/model.md §7, §9, §11), metres;
/// `None` where not applicable or singular.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pebs {
    /// KnownPilot (expected, the scenario's `L`).
    pub known_pilot_m: Option<f64>,
    /// PilotGain (expected).
    pub pilot_gain_m: Option<f64>,
    /// PilotClock (expected).
    pub pilot_clock_m: Option<f64>,
    /// Conditional (expected).
    pub conditional_m: Option<f64>,
    /// The paper-style CRB (KnownPilot, `L = 1`).
    pub paper_style_m: Option<f64>,
}

impl From<[Option<f64>; 3]> for Pebs {
    /// `[KnownPilot, Conditional, paper-style]`, without the pilot bounds.
    fn from(p: [Option<f64>; 3]) -> Self {
        Pebs { known_pilot_m: p[0], conditional_m: p[1], paper_style_m: p[2], ..Pebs::default() }
    }
}

/// Designs computed once per (x, scheme) within a run (they are deterministic).
#[derive(Default)]
pub struct DesignCache(Mutex<HashMap<(usize, usize), Arc<AnalogConfig>>>);

impl DesignCache {
    /// The design of (x, scheme), made by `make` the first time.
    pub fn get(
        &self,
        x: usize,
        scheme: usize,
        make: impl FnOnce() -> Result<AnalogConfig, NflocError>,
    ) -> Result<Arc<AnalogConfig>, NflocError> {
        // A poisoned lock only means another unit panicked; the cached designs stay valid.
        if let Some(a) = self.0.lock().unwrap_or_else(std::sync::PoisonError::into_inner).get(&(x, scheme)) {
            return Ok(a.clone());
        }
        let a = Arc::new(make()?);
        self.0.lock().unwrap_or_else(std::sync::PoisonError::into_inner).insert((x, scheme), a.clone());
        Ok(a)
    }
}

/// What a unit runs with.
pub struct UnitContext<'a> {
    /// The base configuration (the run's `--config`).
    pub base: &'a Config,
    /// The figure's plan.
    pub plan: &'a Plan,
    /// The seed of every trial stream.
    pub seed: u64,
    /// The run's design cache.
    pub cache: &'a DesignCache,
}

/// A finished figure: what its tables and pictures are made from.
pub struct Finished<'a> {
    /// The specification (from the command line or the parts file).
    pub spec: &'a Spec,
    /// The plan.
    pub plan: &'a Plan,
    /// Every unit's output, by unit index.
    pub done: &'a BTreeMap<usize, UnitOut>,
}

impl Finished<'_> {
    /// Every row of every unit, in unit order.
    pub fn rows(&self) -> impl Iterator<Item = &Row> {
        self.done.values().flat_map(|u| u.rows.iter())
    }
}

/// A figure's table: the CSV's header and records, and the summary stored in `NAME.json`.
#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    /// Column names.
    pub header: Vec<&'static str>,
    /// Records, as the CSV writes them.
    pub records: Vec<Vec<String>>,
    /// The `summary` of `NAME.json`.
    pub summary: Value,
}

/// One figure: its plan, its units of work, what a unit computes, its table, its picture and
/// the paper's claims it checks. Every method but [`plan`](Experiment::plan),
/// [`run_unit`](Experiment::run_unit) and [`title`](Experiment::title) has the default of a line
/// figure (RMSE and bounds against x, one unit per point and block of [`CHUNK`] trials).
pub trait Experiment: Sync {
    /// The figure's id.
    fn figure(&self) -> Figure;

    /// The picture's title.
    fn title(&self) -> &'static str;

    /// The x values, schemes and trials (`trials`: `--trials`, else 500 or 20 with `quick`).
    fn plan(&self, quick: bool, trials: Option<usize>) -> Plan;

    /// The units, in a fixed order (their index is their place in the parts file).
    fn units(&self, plan: &Plan) -> Vec<Unit> {
        per_point_units(plan)
    }

    /// Sets x value `x` on the configuration of a unit (after the scheme's overrides).
    fn set_x(&self, _config: &mut Config, _x: f64) {}

    /// How many x indices the rows of a figure with `xs` x values may carry (the heatmap's rows
    /// are grid cells: `xs²`).
    fn row_x_count(&self, xs: usize) -> usize {
        xs
    }

    /// The largest number of subcarriers a unit uses through the x axis (for the size limits).
    fn max_subcarriers_on_x(&self, _plan: &Plan) -> usize {
        0
    }

    /// What this figure needs of the base configuration beyond [`Config::setup`], checked by
    /// the engine before any unit runs (default: nothing). An `Err` is a usage error naming the
    /// key to change.
    fn check_config(&self, _config: &Config) -> Result<(), NflocError> {
        Ok(())
    }

    /// Runs one unit.
    fn run_unit(&self, cx: &UnitContext, unit: &Unit) -> Result<Vec<Row>, NflocError>;

    /// The table of the finished figure (default: the tidy table of docs/figures.md).
    fn table(&self, f: &Finished) -> Result<Table, ExperimentError> {
        Ok(tidy_table(f))
    }

    /// Draws `STEM.png` and `STEM.svg` (default: the line figure of [`panels`](Experiment::panels)).
    fn plot(&self, f: &Finished, stem: &Path) -> Result<(), ExperimentError> {
        let t = crate::engine::table_rows(f.spec, f.done);
        let panels = self.panels(f.plan, &t);
        plot::lines(stem, self.title(), f.plan, panels, self.panels_share_y())?;
        Ok(())
    }

    /// The panels of the line figure (default: each scheme's RMSE with its Conditional and
    /// KnownPilot PEBs, in one panel).
    fn panels(&self, plan: &Plan, t: &[TableRow]) -> Vec<Panel> {
        plot::standard_panels(plan, t)
    }

    /// Whether the panels share one y axis (panels of one quantity).
    fn panels_share_y(&self) -> bool {
        false
    }

    /// An x value as the claims print it (`10 dB`, `M = 4`).
    fn x_text(&self, x: f64) -> String {
        plain_number(x)
    }

    /// The paper's claims this figure's data decide (docs/claims.md), read from the CSV files in
    /// the claims context's folder.
    fn claims(&self, _cx: &mut Ctx) -> Vec<ClaimResult> {
        Vec::new()
    }
}

/// An integer as an integer, anything else with 4 significant digits.
pub fn plain_number(x: f64) -> String {
    if x.fract() == 0.0 && x.abs() < 1e15 { format!("{x:.0}") } else { crate::claims::fmt_sig(x, 4) }
}

/// The units of a line figure: every x, every scheme, blocks of [`CHUNK`] trials.
pub fn per_point_units(plan: &Plan) -> Vec<Unit> {
    let mut out = Vec::new();
    for x in 0..plan.xs.len() {
        for s in 0..plan.schemes.len() {
            for lo in (0..plan.trials).step_by(CHUNK) {
                out.push(Unit { scheme: s, x, trials: lo..(lo + CHUNK).min(plan.trials) });
            }
        }
    }
    out
}

/// One unit per scheme, covering every x and the trials `trials`.
pub fn per_scheme_units(plan: &Plan, trials: Range<usize>) -> Vec<Unit> {
    (0..plan.schemes.len()).map(|s| Unit { scheme: s, x: 0, trials: trials.clone() }).collect()
}

/// The trials per point of a Monte Carlo figure: `--trials`, else 500, or 20 with `quick`.
pub fn monte_carlo_trials(quick: bool, trials: Option<usize>) -> usize {
    trials.unwrap_or(if quick { 20 } else { 500 })
}

/// The setup of scheme `s` at x value `x`: the base configuration with the scheme's overrides,
/// then the experiment's [`Experiment::set_x`].
pub fn setup_at(
    e: &dyn Experiment,
    base: &Config,
    plan: &Plan,
    s: usize,
    x: f64,
) -> Result<Setup, NflocError> {
    let mut c = base.clone();
    let def = &plan.schemes[s];
    if let Some(db) = def.snr_db {
        c.signal.snr_db = db;
    }
    if let Some(m) = def.subcarriers {
        c.band.subcarriers = m;
    }
    if let Some(b) = def.bandwidth_hz {
        c.band.bandwidth_hz = b;
    }
    e.set_x(&mut c, x);
    c.setup()
}

/// The analog configuration of a fixed setting.
///
/// # Errors
/// [`NflocError::InvalidArgument`] for an Algorithm 2 setting (it has no fixed configuration),
/// and the design's errors.
pub fn analog_for(setup: &Setup, setting: Setting) -> Result<AnalogConfig, NflocError> {
    let o = DesignOptions::default();
    let scheme = match setting {
        Setting::Optimal => Scheme::Optimal,
        Setting::PhaseOnly => Scheme::PsOnly,
        Setting::Random => Scheme::Random { seed: 1 },
        Setting::OptimalPebConditional => {
            return Ok(build_scheme(&Scheme::Optimal, setup, Objective::PebConditional, &o)?.analog);
        }
        Setting::PsFocus => return nfloc::analog::preset(setup, nfloc::analog::AnalogPreset::PsFocus, 0, 1),
        Setting::Alternating(_) | Setting::AlternatingPeb | Setting::AlternatingRobust { .. } => {
            return Err(NflocError::InvalidArgument {
                name: "scheme",
                message: "Algorithm 2 has no fixed analog setting".into(),
            });
        }
    };
    Ok(build_scheme(&scheme, setup, Objective::Paper, &o)?.analog)
}

/// User-averaged PEBs of a fixed setting: the four named bounds in the expected form with the
/// scenario's `L` (KnownPilot, PilotGain, PilotClock, Conditional; docs/model.md §7, §11) and the
/// paper-style CRB (KnownPilot, `L = 1`); `None` where the FIM is singular.
pub fn pebs(setup: &Setup, a: &AnalogConfig) -> Pebs {
    let sc = &setup.scenario;
    let comb = Combiner::new(a, sc.band());
    let mean = |r: Result<fim_crb::FisherInfo, fim_crb::CrbError>| {
        r.and_then(|f| f.peb()).ok().map(|p| p.user_mean_m).filter(|v| v.is_finite())
    };
    Pebs {
        known_pilot_m: mean(expected_fim(sc, &comb, Bound::KnownPilot)),
        pilot_gain_m: mean(expected_fim(sc, &comb, Bound::PilotGain)),
        pilot_clock_m: mean(expected_fim(sc, &comb, Bound::PilotClock)),
        conditional_m: mean(expected_fim(sc, &comb, Bound::Conditional)),
        paper_style_m: mean(fisher_information(
            sc,
            &comb,
            Bound::KnownPilot,
            PilotModel::Expected { snapshots: 1 },
        )),
    }
}

/// Squared Cartesian errors of matched estimates, per user, m².
pub fn sq_errors(truth: &[Polar], est: &[Polar]) -> Vec<f64> {
    est.iter().zip(truth).map(|(e, u)| e.to_cartesian().distance_m(u.to_cartesian()).powi(2)).collect()
}

/// Algorithm 1 through a fixed setting for the given trials: squared errors per trial and user.
pub fn algorithm_1(
    setup: &Setup,
    a: &AnalogConfig,
    trials: Range<usize>,
    seed: u64,
) -> Result<Vec<Vec<f64>>, NflocError> {
    let sc = &setup.scenario;
    let comb = Combiner::new(a, sc.band());
    let region = ap_mle::SearchRegion::default_for(sc.ula(), sc.band());
    let mut loc = ap_mle::Localizer::new(sc.ula(), &comb, ap_mle::ApParams::default())?;
    trials
        .map(|t| {
            let o = ap_mle::montecarlo::run_trial(sc, &comb, &mut loc, &region, seed, t)?;
            Ok(sq_errors(sc.users(), &o.estimates))
        })
        .collect()
}

/// A pilot estimator through a fixed setting for the given trials (docs/model.md §11): the trial
/// of [`algorithm_1`] (same stream, same observation), Algorithm 1 for the start, then the pilot
/// estimator; squared errors per trial and user (user `k` is the user of pilot `k`).
pub fn pilot_estimator(
    setup: &Setup,
    a: &AnalogConfig,
    trials: Range<usize>,
    seed: u64,
    model: ap_mle::pilot::PilotModel,
) -> Result<Vec<Vec<f64>>, NflocError> {
    let sc = &setup.scenario;
    let comb = Combiner::new(a, sc.band());
    let region = ap_mle::SearchRegion::default_for(sc.ula(), sc.band());
    let mut loc = ap_mle::Localizer::new(sc.ula(), &comb, ap_mle::ApParams::default())?;
    let mut ploc = ap_mle::pilot::PilotLocalizer::new(&comb, ap_mle::pilot::PilotParams::default())?;
    trials
        .map(|t| {
            let o = ap_mle::pilot::run_pilot_trial(sc, &comb, &mut loc, &mut ploc, &region, seed, t, model)?;
            Ok(o.outcome.errors_xy_m.iter().map(|e| e[0] * e[0] + e[1] * e[1]).collect())
        })
        .collect()
}

/// The unit of a line figure through a fixed setting: the scheme's estimator (Algorithm 1 or a
/// pilot estimator) at one (x, scheme) and the bounds of the setting.
pub fn fixed_setting_unit(e: &dyn Experiment, cx: &UnitContext, unit: &Unit) -> Result<Vec<Row>, NflocError> {
    let xi = unit.x;
    let def = &cx.plan.schemes[unit.scheme];
    let setup = setup_at(e, cx.base, cx.plan, unit.scheme, cx.plan.xs[xi])?;
    let a = cx.cache.get(xi, unit.scheme, || analog_for(&setup, def.setting))?;
    let sq = match def.estimator {
        Estimator::Algorithm1 => algorithm_1(&setup, &a, unit.trials.clone(), cx.seed)?,
        Estimator::Pilot(model) => pilot_estimator(&setup, &a, unit.trials.clone(), cx.seed, model)?,
    };
    Ok(vec![Row::new(unit, xi, sq, pebs(&setup, &a))])
}
