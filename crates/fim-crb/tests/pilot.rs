//! The pilot-aware bounds of docs/model.md §11 (`pilot-gain`, `pilot-clock`) against an
//! independent dense computation (every nuisance an explicit parameter of the full real FIM, dense
//! `Q_m`, the full range column, the Schur complement by an LU solve), their ordering between the
//! KnownPilot and Conditional bounds for random settings (proptest), the exact ties of
//! docs/model.md §11, the `K = 1` map path and the typed errors.
//!
//! The extended-precision check at Table I is in `tests/support/precise.rs` (`cargo xtask verify`).

#![allow(non_snake_case)]

use faer::prelude::Solve;
use faer::{Mat, c64};
use fim_crb::{
    Bound, CrbError, FimWorkspace, FisherInfo, NoiseReference, PilotModel, SingleUserPeb, expected_fim,
    fisher_information,
};
use hybrid_array::{AnalogConfig, Combiner, Partition};
use nf_channel::steering::{steering, steering_polar_derivatives};
use nf_channel::{Band, Pilots, Polar, Scenario, Snr, Ula, UserGeometry, trial_rng};
use proptest::test_runner::{Config, RngSeed, TestCaseError, TestRunner};

/// Two users in the near field of a 32-element array (`d_F ≈ 0.5 m`), 4 subcarriers, `L = 16`.
fn scenario(users: Vec<Polar>, snr_db: f64, subcarriers: usize) -> Scenario {
    Scenario::new(
        Ula::new(32, 5e-4).unwrap(),
        Band::new(300e9, if subcarriers == 1 { 0.0 } else { 30e9 }, subcarriers).unwrap(),
        users,
        16,
        Snr::from_db(snr_db).unwrap(),
    )
    .unwrap()
}

fn near_field() -> Scenario {
    scenario(vec![Polar::new(0.6, 0.4), Polar::new(0.9, -0.3)], 0.0, 4)
}

fn random_analog(seed: u64) -> AnalogConfig {
    AnalogConfig::random(Partition::new(32, 4, 2).unwrap(), 5e-9, &mut trial_rng(seed, 0)).unwrap()
}

/// The full real FIM over `[d_0.., θ_0.., (Re g_k, Im g_k[, δ_k]) for each k]` from dense `Q_m`, the
/// closed-form steering derivatives of nf-channel (full range column, amplitude term included) and
/// `∂μ/∂δ_k = −j2πf_m Q_m s_{m,k}` in seconds, weighted by the pilot Gram `P` (`L·I` when `None`);
/// then the position block's Schur complement by an LU solve of the equilibrated nuisance block.
///
/// With a clock offset the full range column is cancelled by the nuisances down to its curvature
/// part, ≈ 1e-8 of its information here, which `f64` cannot keep to 1e-9 (measured 1.1e-7 against
/// the production); the range column is then `∂s/∂d + s/d + j k_m s = −j k_m s ∘ (∂d_n/∂d − 1)`,
/// which differs from the full one by `−Re g/d − c·δ`-directions and so gives the same Schur
/// complement (the double-double oracle of `cargo xtask verify` keeps the full column).
fn dense_pilot_fim(sc: &Scenario, q: &Combiner, clock: bool, pilots: Option<&Pilots>) -> Mat<f64> {
    let users = sc.users();
    let k = users.len();
    let nn = if clock { 3 } else { 2 };
    let np = 2 * k;
    let t = np + nn * k;
    let gram = match pilots {
        Some(p) => p.gram(),
        None => Mat::from_fn(k, k, |a, b| c64::new(if a == b { sc.snapshots() as f64 } else { 0.0 }, 0.0)),
    };
    let owner = |i: usize| if i < np { i % k } else { (i - np) / nn };
    let nv = sc.noise_variances();
    let mut F = Mat::<f64>::zeros(t, t);
    for (m, &f) in q.frequencies_hz().iter().enumerate() {
        let Q = q.to_dense(m);
        let n = sc.ula().elements();
        let mut D = Mat::<c64>::zeros(n, t);
        for (u, &p) in users.iter().enumerate() {
            let g = UserGeometry::new(sc.ula(), p);
            let s = steering(&g, f);
            let [_, sd, st] = steering_polar_derivatives(&g, f);
            let w = 2.0 * std::f64::consts::PI * f;
            let kw = nf_channel::steering::wavenumber(f);
            for i in 0..n {
                D[(i, u)] = if clock { s[i] * c64::new(0.0, -kw * (g.ddist_drange[i] - 1.0)) } else { sd[i] };
                D[(i, k + u)] = st[i];
                D[(i, np + nn * u)] = s[i];
                D[(i, np + nn * u + 1)] = c64::new(0.0, 1.0) * s[i];
                if clock {
                    D[(i, np + nn * u + 2)] = c64::new(0.0, -w) * s[i];
                }
            }
        }
        let H = &Q * &D;
        let c = 2.0 / (q.gain() * nv[m]);
        for i in 0..t {
            for j in 0..t {
                let h: c64 = (0..H.nrows()).map(|r| H[(r, i)].conj() * H[(r, j)]).sum();
                F[(i, j)] += c * (h * gram[(owner(i), owner(j))]).re;
            }
        }
    }
    schur(&F, np)
}

/// `F_pp − F_pν F_νν⁻¹ F_νp` with the nuisance block equilibrated before the LU solve.
fn schur(F: &Mat<f64>, np: usize) -> Mat<f64> {
    let t = F.nrows();
    let nb = t - np;
    let s: Vec<f64> = (0..nb).map(|a| 1.0 / F[(np + a, np + a)].sqrt()).collect();
    let B = Mat::from_fn(nb, nb, |a, b| F[(np + a, np + b)] * s[a] * s[b]);
    let C = Mat::from_fn(nb, np, |a, j| F[(np + a, j)] * s[a]);
    let X = B.partial_piv_lu().solve(&C);
    Mat::from_fn(np, np, |i, j| F[(i, j)] - (0..nb).map(|a| C[(a, i)] * X[(a, j)]).sum::<f64>())
}

/// `max_ij |A_ij − B_ij| / sqrt(B_ii B_jj)` (NaN gives `+∞`).
fn entry_error(a: &Mat<f64>, b: &Mat<f64>) -> f64 {
    let mut worst: f64 = 0.0;
    for i in 0..b.nrows() {
        for j in 0..b.ncols() {
            let e = (a[(i, j)] - b[(i, j)]).abs() / (b[(i, i)] * b[(j, j)]).sqrt();
            worst = if e.is_nan() { f64::INFINITY } else { worst.max(e) };
        }
    }
    worst
}

/// Fast = dense, expected and realised pilots, both bounds, three analog settings. Tolerance
/// 1e-9 per equilibrated entry: the dense side cancels the full range column against the
/// nuisances in `f64` (in this strongly near-field case the curvature information is ≈ 1e-5 of
/// the full one, so ≈ 5 of 16 digits go; the TTD phases carry ≈ 1e-12 rad each), while a wrong
/// nuisance set, a missing amplitude or a conjugated Gram changes entries by 1e-3 or more.
#[test]
fn fast_pilot_fims_match_the_dense_full_fim() {
    let sc = near_field();
    let pilots = Pilots::random(2, sc.snapshots(), &mut trial_rng(31, 0));
    let mut ws = FimWorkspace::new();
    let mut worst: f64 = 0.0;
    for seed in [1, 2, 3] {
        let q = Combiner::new(&random_analog(seed), sc.band());
        for (bound, clock) in [(Bound::PilotGain, false), (Bound::PilotClock, true)] {
            for (pm, pil) in [
                (PilotModel::Expected { snapshots: 16 }, None),
                (PilotModel::Realized(&pilots), Some(&pilots)),
            ] {
                let fast = ws.fim(sc.ula(), &q, sc.users(), &sc.noise_variances(), bound, pm).unwrap();
                let dense = dense_pilot_fim(&sc, &q, clock, pil);
                let e = entry_error(fast.polar(), &dense);
                assert!(e <= 1e-9, "seed {seed}, {bound:?}, {pm:?}: fast vs dense {e:.3e}");
                worst = worst.max(e);
            }
        }
    }
    eprintln!("worst fast-vs-dense pilot FIM error {worst:.3e}");
}

/// The comparison can fail: dropping the clock offset, conjugating the realised Gram, or leaving
/// out the nuisances is caught by the 1e-9 of [`fast_pilot_fims_match_the_dense_full_fim`].
#[test]
fn dense_comparison_can_fail() {
    let sc = near_field();
    let q = Combiner::new(&random_analog(1), sc.band());
    let pilots = Pilots::random(2, sc.snapshots(), &mut trial_rng(31, 0));
    let nv = sc.noise_variances();
    let mut ws = FimWorkspace::new();
    let clock =
        ws.fim(sc.ula(), &q, sc.users(), &nv, Bound::PilotClock, PilotModel::Realized(&pilots)).unwrap();
    let gain = dense_pilot_fim(&sc, &q, false, Some(&pilots));
    assert!(entry_error(clock.polar(), &gain) > 1e-3, "pilot-clock is not pilot-gain");
    let known =
        ws.fim(sc.ula(), &q, sc.users(), &nv, Bound::KnownPilot, PilotModel::Realized(&pilots)).unwrap();
    assert!(entry_error(known.polar(), &gain) > 1e-3, "pilot-gain is not known-pilot");
    let conj = Pilots::from_symbols(Mat::from_fn(2, sc.snapshots(), |a, l| pilots.symbols()[(a, l)].conj()))
        .unwrap();
    let g_conj =
        ws.fim(sc.ula(), &q, sc.users(), &nv, Bound::PilotGain, PilotModel::Realized(&conj)).unwrap();
    let g_true =
        ws.fim(sc.ula(), &q, sc.users(), &nv, Bound::PilotGain, PilotModel::Realized(&pilots)).unwrap();
    assert!(entry_error(g_true.polar(), &gain) <= 1e-9);
    assert!(entry_error(g_conj.polar(), &gain) > 1e-9, "a conjugated Gram must be caught");
}

fn peb_list(f: Result<FisherInfo, CrbError>) -> Result<Vec<f64>, CrbError> {
    let p = f?.peb()?;
    Ok(std::iter::once(p.total_m).chain(p.per_user_m).collect())
}

/// Counts of the ordering property.
#[derive(Default)]
struct Tally {
    ok: usize,
    singular: usize,
    worst: f64,
}

/// One case: PEB(known-pilot) ≤ PEB(pilot-gain) ≤ PEB(pilot-clock) ≤ PEB(conditional), total and
/// per user, with the same pilots (expected, or one realised draw) for all four. Tolerance
/// `1e-10` relative: docs/model.md §11 names exact ties (pilot-clock = conditional for `K = 1` fully
/// digital), and each bound is accurate to ~1e-12 here.
fn ordering_case(
    sc: &Scenario,
    q: &Combiner,
    pm: PilotModel<'_>,
    tally: &mut Tally,
) -> Result<(), TestCaseError> {
    let mut ws = FimWorkspace::new();
    let mut pebs = Vec::new();
    for b in Bound::ALL {
        match peb_list(ws.fim(sc.ula(), q, sc.users(), &sc.noise_variances(), b, pm)) {
            Ok(v) => pebs.push(v),
            Err(CrbError::SingularFim { .. }) if b == Bound::Conditional => {
                tally.singular += 1;
                return Ok(());
            }
            Err(e) => return Err(TestCaseError::fail(format!("{b:?}: {e}"))),
        }
    }
    tally.ok += 1;
    for w in 0..3 {
        for (i, (lo, hi)) in pebs[w].iter().zip(&pebs[w + 1]).enumerate() {
            let excess = lo / hi - 1.0;
            tally.worst = if excess.is_nan() { f64::NAN } else { tally.worst.max(excess) };
            if !(excess <= 1e-10) {
                return Err(TestCaseError::fail(format!(
                    "{:?} PEB {lo:.6e} m > {:?} PEB {hi:.6e} m (entry {i}, {pm:?})",
                    Bound::ALL[w],
                    Bound::ALL[w + 1]
                )));
            }
        }
    }
    Ok(())
}

/// 256 random settings (fixed seed): two near-field users, −20…30 dB, a random analog setting,
/// expected pilots and one random realised draw per case. Conditional may be `SingularFim` where
/// its FIM is ill-conditioned (then the case is skipped); at this seed measured 512/512 `Ok`; the
/// test requires ≥ 95 %.
#[test]
fn bounds_are_ordered_for_random_settings() {
    let config =
        Config { cases: 256, rng_seed: RngSeed::Fixed(1611), failure_persistence: None, ..Config::default() };
    let mut runner = TestRunner::new(config);
    let strategy = (0.3f64..3.0, -1.0f64..-0.05, 0.3f64..3.0, 0.05f64..1.0, -20f64..30.0, 0u64..10_000);
    let tally = std::cell::RefCell::new(Tally::default());
    runner
        .run(&strategy, |(d0, t0, d1, t1, snr_db, seed)| {
            let sc = scenario(vec![Polar::new(d0, t0), Polar::new(d1, t1)], snr_db, 4);
            let q = Combiner::new(&random_analog(seed), sc.band());
            let pilots = Pilots::random(2, sc.snapshots(), &mut trial_rng(seed, 1));
            let mut t = tally.borrow_mut();
            ordering_case(&sc, &q, PilotModel::Expected { snapshots: sc.snapshots() }, &mut t)?;
            ordering_case(&sc, &q, PilotModel::Realized(&pilots), &mut t)
        })
        .unwrap();
    let t = tally.into_inner();
    let total = t.ok + t.singular;
    eprintln!("ordering: {} of {total} cases Ok, worst excess {:.3e}", t.ok, t.worst);
    assert!(total >= 512, "only {total} cases");
    assert!(t.ok as f64 >= 0.95 * total as f64, "only {} of {total} cases computed", t.ok);
}

/// The exact ties of docs/model.md §11: pilot-clock = pilot-gain with `M = 1` (by definition, bit
/// for bit); pilot-clock = conditional for `K = 1` fully digital and for `K = 1` with `M = 1`
/// (to 1e-10: the two are computed by different projections); and with `M > 1` pilot-clock is
/// strictly looser than pilot-gain (the test could not pass by returning pilot-gain).
#[test]
fn exact_ties() {
    let one = scenario(vec![Polar::new(0.6, 0.4), Polar::new(0.9, -0.3)], 0.0, 1);
    let q1 = Combiner::new(&random_analog(5), one.band());
    let pilots = Pilots::random(2, 16, &mut trial_rng(6, 0));
    for pm in [PilotModel::Expected { snapshots: 16 }, PilotModel::Realized(&pilots)] {
        let g = fisher_information(&one, &q1, Bound::PilotGain, pm).unwrap();
        let c = fisher_information(&one, &q1, Bound::PilotClock, pm).unwrap();
        assert_eq!(g.polar(), c.polar(), "M = 1: pilot-clock must be pilot-gain exactly");
    }
    let rel = |a: f64, b: f64| (a / b - 1.0).abs();
    let peb = |sc: &Scenario, q: &Combiner, b: Bound| expected_fim(sc, q, b).unwrap().peb().unwrap().total_m;
    // K = 1, fully digital, M = 4.
    let sc = scenario(vec![Polar::new(0.7, 0.2)], 5.0, 4);
    let fd = Combiner::new(&AnalogConfig::fully_digital(32).unwrap(), sc.band());
    let e = rel(peb(&sc, &fd, Bound::PilotClock), peb(&sc, &fd, Bound::Conditional));
    assert!(e <= 1e-10, "K = 1 fully digital: pilot-clock vs conditional {e:.3e}");
    // K = 1, M = 1, hybrid.
    let sc1 = scenario(vec![Polar::new(0.7, 0.2)], 5.0, 1);
    let q = Combiner::new(&random_analog(9), sc1.band());
    let e = rel(peb(&sc1, &q, Bound::PilotClock), peb(&sc1, &q, Bound::Conditional));
    assert!(e <= 1e-10, "K = 1, M = 1: pilot-clock vs conditional {e:.3e}");
    // Not a tie: M = 4 hybrid, K = 2.
    let sc = near_field();
    let q = Combiner::new(&random_analog(1), sc.band());
    let gap = peb(&sc, &q, Bound::PilotClock) / peb(&sc, &q, Bound::PilotGain);
    assert!(gap > 1.5, "pilot-clock / pilot-gain = {gap:.3}");
}

/// The `K = 1` map path (`SingleUserPeb`) equals the general path for both pilot bounds, with a
/// per-point and a fixed noise reference (1e-12: the same kernel, the same arithmetic but for the
/// noise variances, which the two paths form differently).
#[test]
fn single_user_path_matches_general_path() {
    let sc = scenario(vec![Polar::new(0.8, 0.3)], 3.0, 4);
    let q = Combiner::new(&random_analog(4), sc.band());
    let mut ev = SingleUserPeb::new();
    for b in [Bound::PilotGain, Bound::PilotClock] {
        let general = expected_fim(&sc, &q, b).unwrap().peb().unwrap().total_m;
        let quick = ev.peb(sc.ula(), &q, sc.users()[0], b, 16, &NoiseReference::PerPoint(sc.snr())).unwrap();
        let fixed =
            ev.peb(sc.ula(), &q, sc.users()[0], b, 16, &NoiseReference::Fixed(sc.noise_variances())).unwrap();
        for v in [quick, fixed] {
            assert!((v / general - 1.0).abs() <= 1e-12, "{b:?}: map {v:e} vs general {general:e}");
        }
    }
}

/// Bad input is a typed error, never a panic or a NaN: pilots for another number of users, zero
/// snapshots, a non-positive noise variance, and two users at one position with identical pilots
/// (their gains cannot be told apart).
#[test]
fn typed_errors() {
    let sc = near_field();
    let q = Combiner::new(&random_analog(1), sc.band());
    let nv = sc.noise_variances();
    let mut ws = FimWorkspace::new();
    let three = Pilots::random(3, 16, &mut trial_rng(1, 0));
    for b in [Bound::PilotGain, Bound::PilotClock] {
        let e = ws.fim(sc.ula(), &q, sc.users(), &nv, b, PilotModel::Realized(&three)).unwrap_err();
        assert!(matches!(e, CrbError::Mismatch { .. }), "{e}");
        let e = ws.fim(sc.ula(), &q, sc.users(), &nv, b, PilotModel::Expected { snapshots: 0 }).unwrap_err();
        assert!(matches!(e, CrbError::InvalidParameter { name: "snapshots", .. }), "{e}");
        let mut bad = nv.clone();
        bad[2] = -1.0;
        let e = ws.fim(sc.ula(), &q, sc.users(), &bad, b, PilotModel::Expected { snapshots: 4 }).unwrap_err();
        assert!(matches!(e, CrbError::InvalidParameter { name: "noise variance", .. }), "{e}");
        bad[2] = f64::NAN;
        assert!(ws.fim(sc.ula(), &q, sc.users(), &bad, b, PilotModel::Expected { snapshots: 4 }).is_err());
        let u = sc.users()[0];
        let same = Pilots::from_symbols(Mat::from_fn(2, 16, |_, l| pilots_row(l))).unwrap();
        let e = ws.fim(sc.ula(), &q, &[u, u], &nv, b, PilotModel::Realized(&same)).unwrap_err();
        assert!(matches!(e, CrbError::UnidentifiableNuisance { user: 1, parameter: "Re g" }), "{e}");
        assert!(!e.is_input_error());
    }
}

fn pilots_row(l: usize) -> c64 {
    let (s, c) = (0.7 * l as f64).sin_cos();
    c64::new(c, s)
}
