//! Alternating design of the phase shifters and the delays (paper §IV-B, docs/model.md §8).
//!
//! - **PS step** (delays fixed). Quadratic objectives (`paper`, `trace-known`): the form in `a` is
//!   block diagonal over RF chains, `ℓ = −Σ_i a_iᴴ R_i a_i` with `R_i = Σ_j w_j u_j u_jᴴ`
//!   (paper eq. (38)); each `R_i` (`N_t N_s` square) is maximised on the complex circle by
//!   Riemannian CG (Polak–Ribière+, Armijo; paper eqs. (39)–(42)) from several starts
//!   (the current phases, all ones, a carrier focus on each user) and the best is kept. Other
//!   objectives: the same CG on the full objective over all `N` phases, from the current point.
//! - **TTD step** (phases fixed), one delay at a time. With the sub-array's contribution `h` taken
//!   out of `Y` (giving `Y'` and the loss gradient `G'` there), placing it back with delay `t` and a
//!   common phase `ψ` changes the loss by `Re(e^{jψ} P(t)) + const` to first order, with
//!   `P(t) = Σ_m β_m e^{j2π f_m t}`, `β_m = Σ_c conj(G'_{m,c,i}) h_{m,c}` — exactly, for the
//!   quadratic objectives. [`TtdUpdate::DelayAndPhase`] (default) minimises over `ψ` in closed
//!   form, leaving `max_t |P(t)|`: a smooth envelope, periodic in `1/Δf`, that a grid of `8M`
//!   points per period followed by golden-section refinement resolves (the carrier oscillation,
//!   period `1/f_c`, is absorbed by `ψ`). [`TtdUpdate::DelayOnly`] is the paper's plain
//!   coordinate search (`ψ = 0`): a grid of 10 points per period of the highest subcarrier over
//!   `[0, t_max]`, then golden-section refinement. [`TtdUpdate::Gradient`] is a projected
//!   gradient descent on all delays jointly. Every candidate is evaluated exactly and kept only
//!   if the loss decreases, so no step ever makes the objective worse.
//! - Alternate until the relative improvement of one PS + TTD round is below a tolerance.

use std::f64::consts::TAU;
use std::time::Instant;

use faer::c64;
use hybrid_array::AnalogConfig;
use manifold_opt::{Armijo, BetaRule, ConjugateGradient, StoppingCriteria};
use rayon::prelude::*;

use crate::context::{Point, Undefined, Workspace};
use crate::{DesignContext, DesignError, Objective};

mod grid;
mod ps;
mod search;
mod ttd;

pub use grid::{
    GRID_REL_TOL, GridDesign, GridInfo, GridMethod, GridOptions, PositionedGridDesign, design_at_on_grid,
    design_at_planar_on_grid, design_on_grid,
};
pub(crate) use search::{EnvelopeGrid, max_envelope_on, min_real_part};

const ZERO: c64 = c64 { re: 0.0, im: 0.0 };

/// How the TTD step updates the delays.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum TtdUpdate {
    /// Each delay with a common phase of its sub-array: `max_t |P(t)|` (docs/model.md §8: monotone,
    /// converges in a few alternations). The default.
    DelayAndPhase,
    /// The paper's coordinate-wise 1-D search on each delay alone, resolving the carrier period.
    DelayOnly,
    /// Projected gradient descent on all delays jointly (Armijo backtracking).
    Gradient,
}

impl TtdUpdate {
    /// Every update, the default first.
    pub const ALL: [TtdUpdate; 3] = [TtdUpdate::DelayAndPhase, TtdUpdate::DelayOnly, TtdUpdate::Gradient];

    /// The CLI name.
    pub fn name(self) -> &'static str {
        match self {
            TtdUpdate::DelayAndPhase => "delay-and-phase",
            TtdUpdate::DelayOnly => "delay-only",
            TtdUpdate::Gradient => "gradient",
        }
    }
}

nf_channel::impl_named!(TtdUpdate);

/// The default [`DesignOptions::robust_rel_tol`]: a robust objective is a mean over a fixed
/// sample set of the prior (docs/design.md "Robust objectives"), itself an estimate of the
/// expectation with its own sampling error (Table I: 16 and 32 samples differ by 0.3 %). At
/// Table I the rounds after the fifth each gain less than 10⁻⁴ of the loss, 0.025 % in all;
/// stopping there halves the design's instructions (docs/decisions.md entry 77).
pub const ROBUST_REL_TOL: f64 = 1e-4;

/// Options of the alternation.
#[derive(Debug, Clone, PartialEq)]
pub struct DesignOptions {
    /// Largest number of PS + TTD rounds (≥ 1).
    pub max_alternations: usize,
    /// Stop when one round improves the loss by less than this fraction of its magnitude.
    pub rel_tol: f64,
    /// The same test for the robust objectives ([`crate::design_robust`]); finite, ≥ 0.
    /// Default [`ROBUST_REL_TOL`].
    pub robust_rel_tol: f64,
    /// The TTD step.
    pub ttd_update: TtdUpdate,
    /// CG iterations per PS solve.
    pub ps_iterations: usize,
    /// Multi-start the per-chain PS solves of the quadratic objectives (docs/model.md §8).
    pub multi_start: bool,
}

impl Default for DesignOptions {
    fn default() -> Self {
        Self {
            max_alternations: 30,
            rel_tol: 1e-6,
            robust_rel_tol: ROBUST_REL_TOL,
            ttd_update: TtdUpdate::DelayAndPhase,
            ps_iterations: 300,
            multi_start: true,
        }
    }
}

/// A stopping tolerance (a fraction of the loss) must be finite and ≥ 0.
pub(crate) fn check_rel_tol(name: &'static str, value: f64) -> Result<(), DesignError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(DesignError::InvalidParameter { name, value, constraint: "must be finite and >= 0" })
    }
}

impl DesignOptions {
    pub(crate) fn validate(&self) -> Result<(), DesignError> {
        if self.max_alternations == 0 {
            return Err(DesignError::InvalidParameter {
                name: "max_alternations",
                value: 0.0,
                constraint: "must be >= 1",
            });
        }
        check_rel_tol("rel_tol", self.rel_tol)?;
        check_rel_tol("robust_rel_tol", self.robust_rel_tol)?;
        if self.ps_iterations == 0 {
            return Err(DesignError::InvalidParameter {
                name: "ps_iterations",
                value: 0.0,
                constraint: "must be >= 1",
            });
        }
        Ok(())
    }
}

/// What a design did.
#[derive(Debug, Clone, PartialEq)]
pub struct DesignInfo {
    /// The objective.
    pub objective: Objective,
    /// Its value at the start and after every round (in its own sense: never worse than the
    /// previous entry).
    pub values: Vec<f64>,
    /// Whether the relative-improvement test stopped it (otherwise the round limit did).
    pub converged: bool,
    /// Delay updates accepted over all TTD steps.
    pub ttd_accepted: usize,
    /// Seconds in PS steps.
    pub ps_seconds: f64,
    /// Seconds in TTD steps.
    pub ttd_seconds: f64,
    /// Total wall time, seconds.
    pub seconds: f64,
}

impl DesignInfo {
    /// The final value.
    ///
    /// # Panics
    /// If `values` is empty (never for a record returned by [`design`], which holds at least the
    /// start value).
    pub fn value(&self) -> f64 {
        *self.values.last().expect("at least the start value")
    }
}

/// A designed analog setting and how it was found.
#[derive(Debug, Clone, PartialEq)]
pub struct Design {
    /// The analog setting, delays canonical (each chain's smallest delay at 0, which changes no
    /// objective: docs/model.md §8).
    pub analog: AnalogConfig,
    /// The record of the alternation.
    pub info: DesignInfo,
}

/// Alternates PS and TTD steps from `start` (docs/model.md §8).
///
/// ```
/// use beamfocus::{DesignContext, DesignOptions, Objective, design};
/// use hybrid_array::{AnalogConfig, Partition};
/// use nf_channel::Scenario;
/// let sc = Scenario::table_i();
/// let p = Partition::new(256, 8, 16).unwrap();
/// let ctx = DesignContext::new(sc.ula(), sc.band(), p, 5e-9, sc.users(), &sc.noise_variances(), 256).unwrap();
/// let start = AnalogConfig::unit(p, 5e-9).unwrap();
/// let d = design(&ctx, Objective::Paper, &DesignOptions::default(), &start).unwrap();
/// assert!(d.info.value() >= d.info.values[0]);
/// ```
pub fn design(
    ctx: &DesignContext,
    objective: Objective,
    options: &DesignOptions,
    start: &AnalogConfig,
) -> Result<Design, DesignError> {
    options.validate()?;
    ctx.check(objective, start)?;
    let t0 = Instant::now();
    let mut st = State::new(ctx, objective, start)?;
    let mut info = DesignInfo {
        objective,
        values: vec![objective.loss_of(st.loss)],
        converged: false,
        ttd_accepted: 0,
        ps_seconds: 0.0,
        ttd_seconds: 0.0,
        seconds: 0.0,
    };
    let delays_matter = ctx.max_delay_s() > 0.0 && ctx.subcarriers() > 1;
    for _ in 0..options.max_alternations {
        let before = st.loss;
        let tp = Instant::now();
        st.ps_step(options)?;
        info.ps_seconds += tp.elapsed().as_secs_f64();
        if delays_matter {
            let tt = Instant::now();
            info.ttd_accepted += match options.ttd_update {
                TtdUpdate::Gradient => st.ttd_gradient()?,
                coordinate => st.ttd_coordinate(coordinate)?,
            };
            info.ttd_seconds += tt.elapsed().as_secs_f64();
        }
        info.values.push(objective.loss_of(st.loss));
        if before - st.loss <= options.rel_tol * before.abs() {
            info.converged = true;
            break;
        }
    }
    let analog = st.to_config(start)?;
    info.seconds = t0.elapsed().as_secs_f64();
    Ok(Design { analog, info })
}

/// Runs [`design`] from every start whose objective is defined and keeps the best result (the
/// first of equal ones, in the order of `starts`).
///
/// The starts run in parallel on rayon (docs/decisions.md entry 83). Each design depends only on
/// its start, and the best is chosen in the order of `starts` after all have finished, so the
/// result is the sequential loop's, bit for bit, whatever the thread count. An error other than
/// an undefined start is returned as the loop would have met it: the first in that order.
pub fn design_best_of(
    ctx: &DesignContext,
    objective: Objective,
    options: &DesignOptions,
    starts: &[AnalogConfig],
) -> Result<Design, DesignError> {
    let t0 = Instant::now();
    let runs: Vec<Result<Design, DesignError>> =
        starts.par_iter().map(|s| design(ctx, objective, options, s)).collect();
    let mut best: Option<Design> = None;
    let mut last_err = None;
    for run in runs {
        match run {
            Ok(d) => {
                let better = best
                    .as_ref()
                    .is_none_or(|b| objective.loss_of(d.info.value()) < objective.loss_of(b.info.value()));
                if better {
                    best = Some(d);
                }
            }
            Err(e @ DesignError::UndefinedAtStart { .. }) => last_err = Some(e),
            Err(e) => return Err(e),
        }
    }
    let mut best = best.ok_or_else(|| last_err.unwrap_or(DesignError::NoStarts))?;
    best.info.seconds = t0.elapsed().as_secs_f64();
    Ok(best)
}

#[cfg(test)]
thread_local! {
    /// Tests only: line-search trial points evaluated with their gradient (the full
    /// `cost_and_egrad`, as before the cost-only trials), so that a test can check that both give
    /// the same designs bit for bit (`design::ps::tests`).
    pub(crate) static COMBINED_TRIALS: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// The alternation's state: the point, its pipeline buffers and its loss.
struct State<'a> {
    ctx: &'a DesignContext,
    objective: Objective,
    point: Point,
    ws: Workspace,
    loss: f64,
    /// The TTD step's envelope grid (the same for every delay update of a design).
    envelope: std::cell::OnceCell<search::EnvelopeGrid>,
}

impl<'a> State<'a> {
    fn new(ctx: &'a DesignContext, objective: Objective, start: &AnalogConfig) -> Result<Self, DesignError> {
        let point = Point::from_config(start);
        let mut ws = Workspace::default();
        ctx.set_delays(&point.delays, &mut ws);
        ctx.forward(objective, &point.ps, &mut ws);
        let loss = ctx.loss(objective, &mut ws).map_err(|Undefined(reason)| {
            DesignError::UndefinedAtStart { objective: objective.name(), reason }
        })?;
        Ok(Self { ctx, objective, point, ws, loss, envelope: std::cell::OnceCell::new() })
    }

    fn refresh(&mut self) -> Result<f64, Undefined> {
        self.ctx.forward(self.objective, &self.point.ps, &mut self.ws);
        self.ctx.loss(self.objective, &mut self.ws)
    }

    /// [`Self::refresh`] at a point that was defined before the last rounding step; a point that
    /// rounding made undefined is a typed error, not a panic.
    fn resync(&mut self) -> Result<f64, DesignError> {
        let objective = self.objective.name();
        self.refresh().map_err(|Undefined(reason)| DesignError::BecameUndefined { objective, reason })
    }

    fn cg(&self, iterations: usize) -> ConjugateGradient {
        ConjugateGradient::new(BetaRule::PolakRibiere).line_search(Armijo::default()).stopping(
            StoppingCriteria::default()
                .max_iterations(iterations)
                .and_then(|s| s.grad_norm_abs(0.0))
                .and_then(|s| s.grad_norm_rel(1e-9))
                .and_then(|s| s.rel_cost_change(1e-12))
                .expect("valid stopping criteria"),
        )
    }

    fn to_config(&self, template: &AnalogConfig) -> Result<AnalogConfig, DesignError> {
        let part = self.ctx.partition();
        let nt = part.ttds_per_chain();
        let mut delays = self.point.delays.clone();
        for row in delays.chunks_mut(nt) {
            let lo = row.iter().copied().fold(f64::INFINITY, f64::min);
            for t in row {
                *t = (*t - lo).max(0.0);
            }
        }
        let phases = self.point.ps.iter().map(|a| a.arg().rem_euclid(TAU)).collect();
        Ok(AnalogConfig::new(part, phases, delays, template.max_delay_s().max(self.ctx.max_delay_s()))?)
    }
}

fn renormalise(ps: &mut [c64]) {
    for a in ps {
        *a /= a.norm();
    }
}

#[cfg(test)]
mod tests {
    use super::search::{max_envelope, min_real_part, trig_sum};
    use super::*;
    use crate::context::{ANGLE, Point, RANGE};

    /// The envelope search against a dense brute force: 200 random trigonometric sums with
    /// `M = 12`, Table I frequencies; the brute force samples 40 000 points over one `1/Δf`.
    /// Tolerance: the brute-force grid itself is within `(π·40 000⁻¹·M)²/2 ≈ 4·10⁻⁷` of the
    /// true maximum (relative, second order), so the search must reach at least `1 − 10⁻⁶` of it.
    #[test]
    fn envelope_search_matches_dense_brute_force() {
        use rand::{RngExt, SeedableRng};
        let freqs: Vec<f64> = (0..12).map(|m| 300e9 + (m as f64 - 5.5) * 2.5e9).collect();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        for _ in 0..200 {
            let beta: Vec<c64> =
                (0..12).map(|_| c64::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0))).collect();
            let period = 1.0 / 2.5e9;
            let (t, p) = max_envelope(&freqs, &beta, period);
            let brute = (0..=40_000)
                .map(|j| trig_sum(&freqs, &beta, j as f64 * period / 40_000.0).norm())
                .fold(0.0, f64::max);
            assert!(p.norm() >= brute * (1.0 - 1e-6), "{} < {brute}", p.norm());
            assert!((0.0..=period).contains(&t));
        }
    }

    /// The plain delay search against a dense brute force over `[0, 0.2 ns]` (60 points per
    /// carrier period: the brute force is within `(2π/60)²/2 ≈ 0.55 %` of a peak's height, so
    /// the search must reach the brute-force minimum of `Re P` to within 1 % of `Σ|β|`).
    #[test]
    fn delay_only_search_matches_dense_brute_force() {
        use rand::{RngExt, SeedableRng};
        let freqs: Vec<f64> = (0..4).map(|m| 300e9 + (m as f64 - 1.5) * 7.5e9).collect();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(8);
        for _ in 0..50 {
            let beta: Vec<c64> =
                (0..4).map(|_| c64::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0))).collect();
            let t_max = 0.2e-9;
            let t = min_real_part(&freqs, &beta, t_max);
            let brute = (0..=(60.0 * 311e9 * t_max) as usize)
                .map(|j| trig_sum(&freqs, &beta, j as f64 / (60.0 * 311e9)).re)
                .fold(f64::INFINITY, f64::min);
            let scale: f64 = beta.iter().map(|b| b.norm()).sum();
            assert!(trig_sum(&freqs, &beta, t).re <= brute + 0.01 * scale);
            assert!((0.0..=t_max).contains(&t));
        }
    }
    fn small_ctx(t_max: f64) -> DesignContext {
        let ula = nf_channel::Ula::new(32, 0.5e-3).unwrap();
        let band = nf_channel::Band::new(300e9, 30e9, 4).unwrap();
        let users = [nf_channel::Polar::new(0.6, 0.3), nf_channel::Polar::new(0.8, -0.25)];
        let nv = nf_channel::signal::noise_variances(
            &band.frequencies_hz(),
            &users,
            nf_channel::Snr::from_db(0.0).unwrap(),
        );
        let p = hybrid_array::Partition::new(32, 4, 4).unwrap();
        DesignContext::new(&ula, &band, p, t_max, &users, &nv, 16).unwrap()
    }

    fn loss_with(ctx: &DesignContext, obj: Objective, base: &Point, q: usize, t: f64, psi: f64) -> f64 {
        let ns = ctx.partition().elements_per_ttd();
        let mut p = base.clone();
        p.delays[q] = t;
        for a in &mut p.ps[q * ns..(q + 1) * ns] {
            *a *= c64::from_polar(1.0, psi);
        }
        let mut ws = Workspace::default();
        ctx.set_delays(&p.delays, &mut ws);
        ctx.forward(obj, &p.ps, &mut ws);
        ctx.loss(obj, &mut ws).unwrap()
    }

    /// One delay-and-phase update against a dense brute force over `(t, ψ)` for the quadratic
    /// objectives (where the update is exact): `t` on 1000 points over one `1/Δf` and `ψ` on 120,
    /// then a local grid 100× finer around the best. The update must be at least as good as the
    /// brute force up to `1e-9` of the loss's magnitude (an exact optimum cannot be beaten by a grid).
    #[test]
    fn delay_and_phase_update_matches_dense_brute_force() {
        use rand::SeedableRng;
        let ctx = small_ctx(5e-9);
        let spacing = ctx.frequencies()[1] - ctx.frequencies()[0];
        for (seed, obj) in [(1u64, Objective::Paper), (2, Objective::TraceKnown)] {
            let a = AnalogConfig::random(
                ctx.partition(),
                5e-9,
                &mut rand_chacha::ChaCha8Rng::seed_from_u64(seed),
            )
            .unwrap();
            for q in [0usize, 15] {
                let mut st = State::new(&ctx, obj, &a).unwrap();
                let base = st.point.clone();
                let cols: Vec<usize> =
                    ctx.kinds(obj).iter().flat_map(|&kind| (0..2).map(move |k| kind * 2 + k)).collect();
                st.ttd_update(q, TtdUpdate::DelayAndPhase, &cols);
                let ours = loss_with(&ctx, obj, &st.point, q, st.point.delays[q], 0.0);
                assert!((ours - st.loss).abs() <= 1e-12 * ours.abs());
                let period = 1.0 / spacing;
                let (mut bt, mut bp, mut bl) = (0.0, 0.0, f64::INFINITY);
                for j in 0..1000 {
                    let t = j as f64 * period / 1000.0;
                    for k in 0..120 {
                        let psi = k as f64 * TAU / 120.0;
                        let l = loss_with(&ctx, obj, &base, q, t, psi);
                        if l < bl {
                            (bt, bp, bl) = (t, psi, l);
                        }
                    }
                }
                for j in -50..=50 {
                    let t = (bt + j as f64 * period / 50_000.0).max(0.0);
                    for k in -50..=50 {
                        let psi = bp + k as f64 * TAU / 6_000.0;
                        bl = bl.min(loss_with(&ctx, obj, &base, q, t, psi));
                    }
                }
                assert!(ours <= bl + 1e-9 * bl.abs(), "{obj} q {q}: ours {ours} brute {bl}");
            }
        }
    }

    /// The paper's delay-only update against a brute force over `[0, t_max]` at 100 points per
    /// period of the highest subcarrier (`t_max = 0.2 ns`): at least as good up to 1e-9 relative
    /// (the brute force is within `(2π/100)²/2 ≈ 2e-3` of a peak's height).
    #[test]
    fn delay_only_update_matches_dense_brute_force() {
        use rand::SeedableRng;
        let t_max = 0.2e-9;
        let ctx = small_ctx(t_max);
        let f_max = ctx.frequencies()[3];
        let a = AnalogConfig::random(ctx.partition(), t_max, &mut rand_chacha::ChaCha8Rng::seed_from_u64(3))
            .unwrap();
        for q in [1usize, 8] {
            let mut st = State::new(&ctx, Objective::Paper, &a).unwrap();
            let base = st.point.clone();
            let cols: Vec<usize> =
                [RANGE, ANGLE].iter().flat_map(|&kind| (0..2).map(move |k| kind * 2 + k)).collect();
            st.ttd_update(q, TtdUpdate::DelayOnly, &cols);
            let ours = st.loss;
            let n = (100.0 * f_max * t_max) as usize;
            let brute = (0..=n)
                .map(|j| loss_with(&ctx, Objective::Paper, &base, q, j as f64 * t_max / n as f64, 0.0))
                .fold(f64::INFINITY, f64::min);
            let start = loss_with(&ctx, Objective::Paper, &base, q, base.delays[q], 0.0);
            assert!(ours <= start);
            assert!(ours <= brute + 1e-9 * brute.abs(), "q {q}: ours {ours} brute {brute}");
        }
    }
}
