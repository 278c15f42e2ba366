//! Designs on the quantisation grid (docs/model.md §12; docs/design.md, "Designs on the grid").
//!
//! The baseline is "design continuous, then round" ([`Quantisation::round`]). The grid-aware
//! design starts from that rounded setting and runs discrete coordinate ascent, accepting a move
//! only when the exact objective improves, so it can never end worse than the baseline:
//!
//! - **phase pass** (`b > 0`): for each element `n`, every one of the other `2^b − 1` levels is
//!   evaluated exactly (a level change moves `y_{m,c,i(n)}` by `τ_{m,g(n)} (a' − a) x_{m,c,n}`, then
//!   the loss is recomputed from `Y`) and the best is kept if it improves. With continuous phases
//!   (`b = 0`) the pass is the continuous PS step of the alternation instead;
//! - **delay pass**: for each TTD `q`, with its sub-array's contribution `h` taken out of `Y`, the
//!   loss of putting it back with delay `t` and common sub-array phase `ψ` is, to first order (and
//!   exactly for the quadratic objectives), `Re(e^{jψ} P(t)) + const` with
//!   `P(t) = Σ_m β_m e^{j2π f_m t}` (docs/model.md §8). `ψ` is restricted to the phase grid
//!   (`2πr/2^b`, which keeps every phase of the sub-array on the grid; any `ψ` when `b = 0`), and
//!   `t` runs over every grid delay `jΔt ≤ t_max` (`Δt > 0`); for continuous delays (or a grid
//!   finer than 10 points per period of the highest subcarrier) the envelope `|P(t)|` is scanned
//!   at 8 points per period of its highest harmonic, and the phase-grid mismatch resolved by 33
//!   points and golden section within one period of the highest subcarrier of each envelope peak
//!   (then rounded to the grid, if any). The
//!   [`GridOptions::delay_candidates`] best local minima of this model are evaluated exactly and the
//!   best is kept if it improves.
//!
//! Sweeps (phase pass, then delay pass) repeat until one accepts no move or improves the loss by
//! no more than [`GridOptions::rel_tol`] of its magnitude, or [`GridOptions::max_sweeps`] is
//! reached; the final setting is re-evaluated from scratch and, should
//! rounding in that evaluation ever make it worse than the baseline, the baseline is returned
//! ([`GridInfo::fell_back`]).

use std::f64::consts::{PI, TAU};
use std::time::Instant;

use faer::c64;
use hybrid_array::{AnalogConfig, Partition, Quantisation};
use nf_channel::{PlanarScenario, Polar, Spherical};

use super::search::{envelope2, golden_max, trig_sum};
use super::{Design, DesignOptions, State, ZERO, renormalise};
use crate::context::ttd_phasor;
use crate::{DesignContext, DesignError, Objective, Setup, default_starts, design_best_of};

/// How a design for quantised hardware is made (docs/model.md §12).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum GridMethod {
    /// Continuous design, then every phase and delay rounded to its nearest grid value (the
    /// baseline).
    RoundOnly,
    /// The rounded design improved by discrete coordinate ascent on the grid (the module docs).
    CoordinateAscent,
}

impl GridMethod {
    /// A short name: `round-only` or `grid-aware`.
    pub fn name(self) -> &'static str {
        match self {
            GridMethod::RoundOnly => "round-only",
            GridMethod::CoordinateAscent => "grid-aware",
        }
    }
}

/// Options of the coordinate ascent on the grid.
#[derive(Debug, Clone, PartialEq)]
pub struct GridOptions {
    /// Largest number of sweeps (phase pass + delay pass), ≥ 1.
    pub max_sweeps: usize,
    /// Delay candidates per TTD evaluated exactly (the best local minima of the first-order
    /// model), ≥ 1.
    pub delay_candidates: usize,
    /// Stop when one sweep improves the loss by no more than this fraction of its magnitude
    /// (finite, ≥ 0; 0 runs until a sweep accepts no move or `max_sweeps`).
    pub rel_tol: f64,
}

/// The default [`GridOptions::rel_tol`]: at Table I the sweeps after the first few creep (delay
/// moves of ~10⁻⁵ relative gain each sweep, docs/decisions.md "Faster designs on the grid"); the
/// loss they still gain is below 0.05 % of the loss.
pub const GRID_REL_TOL: f64 = 1e-4;

impl Default for GridOptions {
    fn default() -> Self {
        Self { max_sweeps: 20, delay_candidates: 4, rel_tol: GRID_REL_TOL }
    }
}

/// What a design on the grid did.
#[derive(Debug, Clone, PartialEq)]
pub struct GridInfo {
    /// The method.
    pub method: GridMethod,
    /// The objective's value of the continuous design (before rounding).
    pub continuous_value: f64,
    /// The objective's value of the rounded continuous design (the baseline).
    pub rounded_value: f64,
    /// The value after rounding and after every sweep (never worse than the previous entry);
    /// for [`GridMethod::RoundOnly`] the rounded value alone.
    pub values: Vec<f64>,
    /// Phase-level moves accepted (or continuous PS steps that improved, when `b = 0`).
    pub phase_moves: usize,
    /// Delay moves accepted.
    pub delay_moves: usize,
    /// Whether a sweep accepted no move or improved by no more than `rel_tol` (otherwise the sweep
    /// limit stopped it).
    pub converged: bool,
    /// Whether the final exact re-evaluation was worse than the baseline, so the baseline was
    /// returned instead.
    pub fell_back: bool,
    /// Seconds of the grid stage alone.
    pub seconds: f64,
}

impl GridInfo {
    /// The final value (the objective's, in its own sense and units).
    ///
    /// # Panics
    /// Never for a record returned by [`design_on_grid`] (it holds at least the rounded value).
    pub fn value(&self) -> f64 {
        *self.values.last().expect("at least the rounded value")
    }
}

/// A design on the grid: the setting, the rounded baseline and the continuous design it came from.
#[derive(Debug, Clone, PartialEq)]
pub struct GridDesign {
    /// The setting on the grid (delays canonical: each chain's smallest delay at 0).
    pub analog: AnalogConfig,
    /// The continuous design rounded to the grid (the baseline).
    pub rounded: AnalogConfig,
    /// The continuous design.
    pub continuous: Design,
    /// The record of the grid stage.
    pub info: GridInfo,
}

/// A design on the grid at assumed positions, with the setting returned for the setup's `t_max`.
#[derive(Debug, Clone, PartialEq)]
pub struct PositionedGridDesign {
    /// The design (its `analog` and `rounded` for the setup's `t_max`).
    pub design: GridDesign,
    /// The positions it was designed at.
    pub positions: Vec<Polar>,
}

fn loss_value(ctx: &DesignContext, objective: Objective, a: &AnalogConfig) -> Result<f64, DesignError> {
    ctx.value(objective, a)
}

/// Designs on the grid of `quant` from the continuous design `continuous` (module docs). With a
/// continuous `quant` both methods return the continuous design unchanged.
pub fn design_on_grid(
    ctx: &DesignContext,
    objective: Objective,
    quant: &Quantisation,
    method: GridMethod,
    grid: &GridOptions,
    options: &DesignOptions,
    continuous: Design,
) -> Result<GridDesign, DesignError> {
    if grid.max_sweeps == 0 || grid.delay_candidates == 0 {
        return Err(DesignError::InvalidParameter {
            name: if grid.max_sweeps == 0 { "max_sweeps" } else { "delay_candidates" },
            value: 0.0,
            constraint: "must be >= 1",
        });
    }
    super::check_rel_tol("grid rel_tol", grid.rel_tol)?;
    options.validate()?;
    let t0 = Instant::now();
    let continuous_value = continuous.info.value();
    let rounded = quant.round(&continuous.analog)?;
    let rounded_value =
        if quant.is_continuous() { continuous_value } else { loss_value(ctx, objective, &rounded)? };
    let mut info = GridInfo {
        method,
        continuous_value,
        rounded_value,
        values: vec![rounded_value],
        phase_moves: 0,
        delay_moves: 0,
        converged: true,
        fell_back: false,
        seconds: 0.0,
    };
    if method == GridMethod::RoundOnly || quant.is_continuous() {
        info.seconds = t0.elapsed().as_secs_f64();
        return Ok(GridDesign { analog: rounded.clone(), rounded, continuous, info });
    }
    ctx.check(objective, &rounded)?;
    let mut st = State::new(ctx, objective, &rounded)?;
    let mut levels: Vec<usize> =
        rounded.phases_rad().iter().map(|&p| quant.phase_level(p).unwrap_or(0)).collect();
    let t_max = ctx.max_delay_s();
    let mut delay_idx: Vec<u64> =
        rounded.delays_s().iter().map(|&t| quant.delay_index(t, t_max).unwrap_or(0)).collect();
    // Exactly the grid's phasors (no drift from repeated rotations).
    if quant.phase_levels().is_some() {
        for (a, &k) in st.point.ps.iter_mut().zip(&levels) {
            *a = c64::from_polar(1.0, quant.phase_of_level(k));
        }
    }
    let delays_matter = t_max > 0.0 && ctx.subcarriers() > 1;
    let cols: Vec<usize> = ctx
        .kinds(objective)
        .iter()
        .flat_map(|&kind| (0..ctx.users().len()).map(move |k| ctx.col(kind, k)))
        .collect();
    info.converged = false;
    for _ in 0..grid.max_sweeps {
        let mut moves = 0;
        if quant.phase_levels().is_some() {
            let m = st.phase_pass(quant, &mut levels, &cols);
            info.phase_moves += m;
            moves += m;
        } else {
            let before = st.loss;
            st.ps_step(options)?;
            if st.loss < before - 1e-12 * before.abs() {
                info.phase_moves += 1;
                moves += 1;
            }
        }
        if delays_matter {
            let m = st.delay_pass(quant, &mut levels, &mut delay_idx, &cols, grid.delay_candidates);
            info.delay_moves += m;
            moves += m;
        }
        if quant.phase_levels().is_none() {
            renormalise(&mut st.point.ps);
        }
        let before = objective.loss_of(*info.values.last().expect("non-empty"));
        st.loss = st.resync()?;
        info.values.push(objective.loss_of(st.loss));
        if moves == 0 || before - st.loss <= grid.rel_tol * before.abs() {
            info.converged = true;
            break;
        }
    }
    let analog = st.to_grid_config(quant, &levels, &delay_idx)?;
    let final_value = loss_value(ctx, objective, &analog)?;
    let better_or_equal = objective.loss_of(final_value) <= objective.loss_of(rounded_value);
    let analog = if better_or_equal {
        *info.values.last_mut().expect("non-empty") = final_value;
        analog
    } else {
        info.fell_back = true;
        info.values.push(rounded_value);
        rounded.clone()
    };
    info.seconds = t0.elapsed().as_secs_f64();
    Ok(GridDesign { analog, rounded, continuous, info })
}

/// [`crate::design_at`] on the grid of `quant`: the continuous design from
/// [`default_starts`], then [`design_on_grid`]; `analog` and `rounded` are returned for the
/// setup's `t_max` (the grid delays all lie in `[0, t_design]`).
#[allow(clippy::too_many_arguments)]
pub fn design_at_on_grid(
    setup: &Setup,
    t_design: f64,
    at: Vec<Polar>,
    objective: Objective,
    options: &DesignOptions,
    quant: &Quantisation,
    method: GridMethod,
    grid: &GridOptions,
) -> Result<PositionedGridDesign, DesignError> {
    let (sc, partition, max_delay_s) = (&setup.scenario, setup.partition, setup.max_delay_s);
    let ctx = setup.design_context(t_design, &at)?;
    let starts = default_starts(sc.ula(), &ctx, objective)?;
    let continuous = design_best_of(&ctx, objective, options, &starts)?;
    let mut d = design_on_grid(&ctx, objective, quant, method, grid, options, continuous)?;
    let widen = |a: &AnalogConfig| {
        AnalogConfig::new(partition, a.phases_rad().to_vec(), a.delays_s().to_vec(), max_delay_s)
    };
    d.analog = widen(&d.analog)?;
    d.rounded = widen(&d.rounded)?;
    d.continuous.analog = widen(&d.continuous.analog)?;
    Ok(PositionedGridDesign { design: d, positions: at })
}

/// [`design_at_on_grid`] on a planar scenario (docs/model.md §10, §12): the continuous design of
/// [`crate::design_at_planar`]'s context and starts, then [`design_on_grid`]; `analog` and
/// `rounded` are returned for `max_delay_s`.
#[allow(clippy::too_many_arguments)]
pub fn design_at_planar_on_grid(
    sc: &PlanarScenario,
    partition: Partition,
    max_delay_s: f64,
    t_design: f64,
    at: &[Spherical],
    objective: Objective,
    options: &DesignOptions,
    quant: &Quantisation,
    method: GridMethod,
    grid: &GridOptions,
) -> Result<GridDesign, DesignError> {
    let ctx = crate::schemes::planar_context(sc, partition, max_delay_s, t_design, at)?;
    let starts = default_starts(&sc.ura().row(), &ctx, objective)?;
    let continuous = design_best_of(&ctx, objective, options, &starts)?;
    let mut d = design_on_grid(&ctx, objective, quant, method, grid, options, continuous)?;
    let widen = |a: &AnalogConfig| {
        AnalogConfig::new(partition, a.phases_rad().to_vec(), a.delays_s().to_vec(), max_delay_s)
    };
    d.analog = widen(&d.analog)?;
    d.rounded = widen(&d.rounded)?;
    d.continuous.analog = widen(&d.continuous.analog)?;
    Ok(d)
}

/// Index of the phase level nearest to `psi` for `levels` levels.
fn nearest_level(psi: f64, levels: usize) -> usize {
    ((psi.rem_euclid(TAU) / TAU * levels as f64).round() as usize) % levels
}

impl State<'_> {
    /// Strict improvement beyond the rounding of an in-place update.
    fn improves(&self, l: f64) -> bool {
        l < self.loss - 1e-12 * self.loss.abs()
    }

    /// One pass over every element's phase level; returns the accepted moves.
    fn phase_pass(&mut self, quant: &Quantisation, levels: &mut [usize], cols: &[usize]) -> usize {
        let ctx = self.ctx;
        let part = ctx.partition();
        let (mm, cc, nd, gg, ns, e) = (
            ctx.subcarriers(),
            ctx.cols(),
            part.rf_chains(),
            part.ttds(),
            part.elements_per_ttd(),
            part.elements_per_chain(),
        );
        let nl = quant.phase_levels().expect("quantised phases");
        let phasor: Vec<c64> = (0..nl).map(|k| c64::from_polar(1.0, quant.phase_of_level(k))).collect();
        let nc = cols.len();
        let mut saved = vec![ZERO; mm * nc];
        let mut v = vec![ZERO; mm * nc];
        let mut accepted = 0;
        for n in 0..part.elements() {
            let (g, i) = (n / ns, n / e);
            for m in 0..mm {
                for (j, &c) in cols.iter().enumerate() {
                    saved[m * nc + j] = self.ws.y[(m * cc + c) * nd + i];
                    v[m * nc + j] = self.ws.tau[m * gg + g] * ctx.column(m, c)[n];
                }
            }
            let cur = levels[n];
            let mut best: Option<(f64, usize)> = None;
            for k in (0..nl).filter(|&k| k != cur) {
                let d = phasor[k] - phasor[cur];
                for m in 0..mm {
                    for (j, &c) in cols.iter().enumerate() {
                        self.ws.y[(m * cc + c) * nd + i] = saved[m * nc + j] + v[m * nc + j] * d;
                    }
                }
                if let Ok(l) = ctx.loss(self.objective, &mut self.ws)
                    && self.improves(l)
                    && best.is_none_or(|(b, _)| l < b)
                {
                    best = Some((l, k));
                }
            }
            match best {
                Some((l, k)) => {
                    let d = phasor[k] - phasor[cur];
                    for m in 0..mm {
                        for (j, &c) in cols.iter().enumerate() {
                            self.ws.y[(m * cc + c) * nd + i] = saved[m * nc + j] + v[m * nc + j] * d;
                            self.ws.h[(m * cc + c) * gg + g] += d * ctx.column(m, c)[n];
                        }
                    }
                    self.point.ps[n] = phasor[k];
                    levels[n] = k;
                    self.loss = l;
                    accepted += 1;
                }
                None => {
                    for m in 0..mm {
                        for (j, &c) in cols.iter().enumerate() {
                            self.ws.y[(m * cc + c) * nd + i] = saved[m * nc + j];
                        }
                    }
                }
            }
        }
        accepted
    }

    /// One pass over every TTD's delay (with a common sub-array phase on the phase grid);
    /// returns the accepted moves.
    fn delay_pass(
        &mut self,
        quant: &Quantisation,
        levels: &mut [usize],
        delay_idx: &mut [u64],
        cols: &[usize],
        candidates: usize,
    ) -> usize {
        (0..self.ctx.partition().ttds())
            .filter(|&q| self.delay_update(q, quant, levels, delay_idx, cols, candidates))
            .count()
    }

    fn delay_update(
        &mut self,
        q: usize,
        quant: &Quantisation,
        levels: &mut [usize],
        delay_idx: &mut [u64],
        cols: &[usize],
        candidates: usize,
    ) -> bool {
        let ctx = self.ctx;
        let part = ctx.partition();
        let (mm, cc, nd, gg, ns) =
            (ctx.subcarriers(), ctx.cols(), part.rf_chains(), part.ttds(), part.elements_per_ttd());
        let i = q / part.ttds_per_chain();
        let freqs = ctx.frequencies();
        let t_max = ctx.max_delay_s();
        let nc = cols.len();
        let Some((saved, beta)) = self.remove_ttd(q, cols) else { return false };
        let nl = quant.phase_levels();
        // The grid's rotations `e^{j2πr/l}`, formed once (the same expression as per call).
        let rots: Vec<c64> = nl.map_or_else(Vec::new, |l| {
            (0..l).map(|r| c64::from_polar(1.0, TAU * r as f64 / l as f64)).collect()
        });
        // The best common phase for P: ψ = π − arg P, on the grid the nearest level.
        let best_rot = |p: c64| -> (f64, f64, usize) {
            match nl {
                Some(l) => {
                    let r = nearest_level(PI - p.arg(), l);
                    ((rots[r] * p).re, TAU * r as f64 / l as f64, r)
                }
                None => (-p.norm(), PI - p.arg(), 0),
            }
        };
        // Its value alone (continuous phases need no angle).
        let best_value = |p: c64| -> f64 {
            match nl {
                Some(l) => (rots[nearest_level(PI - p.arg(), l)] * p).re,
                None => -p.norm(),
            }
        };
        let model = |t: f64| best_value(trig_sum(freqs, &beta, t));
        // Candidate delays: the best local minima of the model over the scan. A grid finer than
        // the continuous scan is scanned as continuous and the refined delays rounded to it.
        let f_max = freqs.iter().copied().fold(0.0, f64::max);
        let fine_top = ((10.0 * f_max * t_max).ceil() as u64).max(8);
        let grid_top = quant.max_delay_index(t_max);
        let cand: Vec<(f64, Option<u64>)> = match (quant.delay_step(), grid_top) {
            (Some(step), Some(top)) if top <= fine_top => {
                let vals = scan(freqs, &beta, step, top, &best_value);
                best_local_minima(&vals, candidates)
                    .into_iter()
                    .map(|j| (quant.delay_of_index(j as u64, t_max), Some(j as u64)))
                    .collect()
            }
            _ => {
                // The model is −|P(t)| cos δ(t), δ ≤ π/2^b the distance of arg P to the phase
                // grid: the envelope |P| (harmonics up to the band's span) is scanned at 8 points
                // per period of its highest harmonic and refined, then δ (period 1/f_c) is
                // resolved within one period of the highest subcarrier of each envelope peak.
                let span = freqs[mm - 1] - freqs[0];
                let top = ((8.0 * span * t_max).ceil() as u64).max(8);
                let step = t_max / top as f64;
                let env: Vec<f64> = (0..=top).map(|j| -envelope2(freqs, &beta, j as f64 * step)).collect();
                best_local_minima(&env, candidates)
                    .into_iter()
                    .map(|j| {
                        let t0 = j as f64 * step;
                        let (lo, hi) = ((t0 - step).max(0.0), (t0 + step).min(t_max));
                        let (te, _) = golden_max(lo, hi, |t| envelope2(freqs, &beta, t));
                        let (lo, hi) = ((te - 1.0 / f_max).max(0.0), (te + 1.0 / f_max).min(t_max));
                        let fine = (hi - lo) / 32.0;
                        let (mut tb, mut vb) = (te, model(te));
                        for k in 0..=32 {
                            let t = lo + k as f64 * fine;
                            let v = model(t);
                            if v < vb {
                                (tb, vb) = (t, v);
                            }
                        }
                        let (t, neg) =
                            golden_max((tb - fine).max(0.0), (tb + fine).min(t_max), |t| -model(t));
                        let t = if -neg <= vb { t } else { tb };
                        match quant.delay_index(t, t_max) {
                            Some(j) => (quant.delay_of_index(j, t_max), Some(j)),
                            None => (t, None),
                        }
                    })
                    .collect()
            }
        };
        let mut best: Option<(f64, f64, usize, f64, Option<u64>)> = None;
        for &(t, j) in &cand {
            let (_, psi, r) = best_rot(trig_sum(freqs, &beta, t));
            let rot = c64::from_polar(1.0, psi);
            for m in 0..mm {
                let tau = ttd_phasor(freqs[m], t) * rot;
                for (jj, &c) in cols.iter().enumerate() {
                    let yi = (m * cc + c) * nd + i;
                    self.ws.y[yi] = saved[m * nc + jj]
                        - self.ws.tau[m * gg + q] * self.ws.h[(m * cc + c) * gg + q]
                        + tau * self.ws.h[(m * cc + c) * gg + q];
                }
            }
            if let Ok(l) = ctx.loss(self.objective, &mut self.ws)
                && self.improves(l)
                && best.is_none_or(|b| l < b.0)
            {
                best = Some((l, t, r, psi, j));
            }
        }
        match best {
            Some((l, t, r, psi, j)) => {
                let rot = c64::from_polar(1.0, psi);
                for m in 0..mm {
                    let old_tau = self.ws.tau[m * gg + q];
                    let tau = ttd_phasor(freqs[m], t);
                    for (jj, &c) in cols.iter().enumerate() {
                        let hq = self.ws.h[(m * cc + c) * gg + q];
                        let yi = (m * cc + c) * nd + i;
                        self.ws.y[yi] = saved[m * nc + jj] - old_tau * hq + tau * rot * hq;
                        self.ws.h[(m * cc + c) * gg + q] = hq * rot;
                    }
                    self.ws.tau[m * gg + q] = tau;
                }
                self.point.delays[q] = t;
                if let Some(j) = j {
                    delay_idx[q] = j;
                }
                match nl {
                    Some(l) => {
                        for n in q * ns..(q + 1) * ns {
                            levels[n] = (levels[n] + r) % l;
                            self.point.ps[n] = c64::from_polar(1.0, quant.phase_of_level(levels[n]));
                        }
                    }
                    None => {
                        for a in &mut self.point.ps[q * ns..(q + 1) * ns] {
                            *a *= rot;
                        }
                    }
                }
                self.loss = l;
                true
            }
            None => {
                self.restore_chain(q, cols, &saved);
                false
            }
        }
    }

    /// The final setting: phases from their levels (`b > 0`), delays from their indices
    /// (`Δt > 0`), each chain's smallest delay moved to 0 (docs/model.md §8).
    fn to_grid_config(
        &self,
        quant: &Quantisation,
        levels: &[usize],
        delay_idx: &[u64],
    ) -> Result<AnalogConfig, DesignError> {
        let part = self.ctx.partition();
        let nt = part.ttds_per_chain();
        let t_max = self.ctx.max_delay_s();
        let phases: Vec<f64> = match quant.phase_levels() {
            Some(_) => levels.iter().map(|&k| quant.phase_of_level(k)).collect(),
            None => self.point.ps.iter().map(|a| a.arg().rem_euclid(TAU)).collect(),
        };
        let delays: Vec<f64> = match quant.delay_step() {
            Some(_) => delay_idx
                .chunks(nt)
                .flat_map(|row| {
                    let lo = row.iter().copied().min().unwrap_or(0);
                    row.iter().map(move |&j| quant.delay_of_index(j - lo, t_max))
                })
                .collect(),
            None => self
                .point
                .delays
                .chunks(nt)
                .flat_map(|row| {
                    let lo = row.iter().copied().fold(f64::INFINITY, f64::min);
                    row.iter().map(move |&t| (t - lo).max(0.0))
                })
                .collect(),
        };
        Ok(AnalogConfig::new(part, phases, delays, t_max)?)
    }
}

/// The model `min_ψ Re(e^{jψ} P(jΔ))` for `j = 0..=top` by the phasor recurrence (re-seeded every
/// 64 points).
fn scan(freqs: &[f64], beta: &[c64], step: f64, top: u64, best_value: &impl Fn(c64) -> f64) -> Vec<f64> {
    let w: Vec<c64> = freqs.iter().map(|&f| ttd_phasor(f, step)).collect();
    let mut z: Vec<c64> = beta.to_vec();
    let mut v = Vec::with_capacity(top as usize + 1);
    for j in 0..=top {
        if j % 64 == 0 && j > 0 {
            let t = j as f64 * step;
            for ((zv, &f), b) in z.iter_mut().zip(freqs).zip(beta) {
                *zv = b * ttd_phasor(f, t);
            }
        }
        v.push(best_value(z.iter().sum()));
        for (zv, wv) in z.iter_mut().zip(&w) {
            *zv *= wv;
        }
    }
    v
}

/// Indices of the `k` smallest local minima of `v` (ends included), best first.
fn best_local_minima(v: &[f64], k: usize) -> Vec<usize> {
    let mut mins: Vec<usize> = (0..v.len())
        .filter(|&j| (j == 0 || v[j - 1] >= v[j]) && (j + 1 == v.len() || v[j + 1] >= v[j]))
        .collect();
    mins.sort_by(|&a, &b| v[a].total_cmp(&v[b]).then(a.cmp(&b)));
    mins.truncate(k);
    mins
}
