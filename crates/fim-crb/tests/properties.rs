//! Invariants of the bounds over random scenarios, against an independent dense computation:
//! every entry of the fast FIM (both triangles) equals the same entry computed from dense `Q_m`
//! and full-length steering derivatives, the dense FIM is symmetric PSD, a PEB is returned exactly
//! when the FIM is well conditioned, and then it equals `sqrt(tr F_E⁻¹)` from a dense LU inverse.

#![allow(non_snake_case)]

use faer::linalg::solvers::DenseSolveCore;
use faer::{Mat, Side, c64};
use fim_crb::{Bound, CrbError, MAX_CONDITION, expected_fim};
use hybrid_array::{AnalogConfig, Combiner, Partition};
use nf_channel::steering::{path_gain, steering_polar_derivatives, wavenumber};
use nf_channel::{Band, Polar, Scenario, Snr, Ula, UserGeometry, trial_rng};
use proptest::prop_assert;
use proptest::test_runner::{Config, RngSeed, TestCaseError, TestRunner};

fn scenario(users: Vec<Polar>, snr_db: f64) -> Scenario {
    Scenario::new(
        Ula::new(32, 5e-4).unwrap(),
        Band::new(300e9, 30e9, 4).unwrap(),
        users,
        16,
        Snr::from_db(snr_db).unwrap(),
    )
    .unwrap()
}

/// The expected-pilot FIM of docs/model.md §7 written out densely: `Q_m` as a matrix, the full
/// steering derivatives of nf-channel (KnownPilot) or the unit-amplitude phasor `exp(−jk_m d_n)`
/// with its full range column `−jk_m (∂d_n/∂d)` and `P⊥ = I − UUᴴ`, `U` the thin Householder QR
/// factor of `Ā` (Conditional). Every entry `F_ij` is its own sum: nothing is mirrored, so the
/// symmetry of the result is a property of the formula, not of the code.
///
/// Also returns, for the Conditional bound's tolerance, `S_ij = Σ_m w_m ‖Q_m D_i‖ ‖Q_m D_j‖` (the
/// size of the terms before `P⊥` cancels them) and the largest condition number `κ(Ā_m)`. Only
/// for KnownPilot and Conditional (the pilot-aware bounds have their own dense form in
/// `tests/pilot.rs`).
fn dense_fim(sc: &Scenario, q: &Combiner, bound: Bound) -> (Mat<f64>, Mat<f64>, f64) {
    let users = sc.users();
    let k = users.len();
    let n = sc.ula().elements();
    let l = sc.snapshots() as f64;
    let nv = sc.noise_variances();
    let geoms: Vec<UserGeometry> = users.iter().map(|&u| UserGeometry::new(sc.ula(), u)).collect();
    let mut F = Mat::<f64>::zeros(2 * k, 2 * k);
    let mut S = Mat::<f64>::zeros(2 * k, 2 * k);
    let mut kappa: f64 = 1.0;
    for (m, &f) in q.frequencies_hz().iter().enumerate() {
        let Q = q.to_dense(m);
        let kw = wavenumber(f);
        let mut D = Mat::<c64>::zeros(n, 2 * k);
        let mut A = Mat::<c64>::zeros(n, k);
        for (u, g) in geoms.iter().enumerate() {
            match bound {
                Bound::KnownPilot => {
                    let [_, sd, st] = steering_polar_derivatives(g, f);
                    for i in 0..n {
                        D[(i, u)] = sd[i];
                        D[(i, k + u)] = st[i];
                    }
                }
                Bound::Conditional | Bound::PilotGain | Bound::PilotClock => {
                    for i in 0..n {
                        let (s, c) = (kw * g.dist_m[i]).sin_cos();
                        let e = c64::new(c, -s);
                        A[(i, u)] = e;
                        D[(i, u)] = e * c64::new(0.0, -kw * g.ddist_drange[i]);
                        D[(i, k + u)] = e * c64::new(0.0, -kw * g.ddist_dangle_m[i]);
                    }
                }
            }
        }
        let QD = &Q * &D;
        let H = match bound {
            Bound::KnownPilot => QD.adjoint() * &QD,
            _ => {
                let QA = &Q * &A;
                let U = QA.qr().compute_thin_Q();
                let PQD = &QD - &U * (U.adjoint() * &QD);
                let lam = (QA.adjoint() * &QA).self_adjoint_eigenvalues(Side::Lower).unwrap();
                let c = (lam[k - 1] / lam[0]).sqrt();
                // NaN-propagating (a NaN tolerance fails every comparison with it).
                kappa = if c.is_nan() || kappa.is_nan() { f64::NAN } else { kappa.max(c) };
                PQD.adjoint() * &PQD
            }
        };
        let col_norm: Vec<f64> = (0..2 * k).map(|i| QD.col(i).norm_l2()).collect();
        let c = 2.0 / (q.gain() * nv[m]);
        for i in 0..2 * k {
            for j in 0..2 * k {
                let (a, b) = (i % k, j % k);
                // Expected pilot Gram L·I: users are uncorrelated.
                if a != b {
                    continue;
                }
                let amp = match bound {
                    Bound::KnownPilot => 1.0,
                    _ => path_gain(f, users[a].range_m) * path_gain(f, users[b].range_m),
                };
                F[(i, j)] += c * l * amp * H[(i, j)].re;
                S[(i, j)] += c * l * amp * col_norm[i] * col_norm[j];
            }
        }
    }
    (F, S, kappa)
}

/// `λ_max/λ_min` of `D^{-1/2} F D^{-1/2}` (`+∞` when `λ_min ≤ 0`), the quantity that
/// [`MAX_CONDITION`] bounds (docs/decisions.md 4), computed here from the dense FIM.
fn equilibrated_condition(F: &Mat<f64>) -> f64 {
    let p = F.nrows();
    let s: Vec<f64> = (0..p).map(|i| 1.0 / F[(i, i)].sqrt()).collect();
    let e = Mat::from_fn(p, p, |i, j| F[(i, j)] * s[i] * s[j]);
    let lam = e.self_adjoint_eigenvalues(Side::Lower).unwrap();
    if lam[0] > 0.0 { lam[p - 1] / lam[0] } else { f64::INFINITY }
}

/// Counts of one run of the property.
#[derive(Default)]
struct Tally {
    ok: usize,
    singular: usize,
}

/// One case: both bounds; returns how many PEBs were returned (`Ok`) and how many were
/// `SingularFim`.
///
/// Tolerances. Fast vs dense, per entry normalised by `sqrt(F_ii F_jj)`: KnownPilot 5e-12: no
/// cancellation, but the dense `Q_m`'s TTD phases `2π f_m τ` reach 2π · 3.15e11 Hz · 5 ns ≈ 1e4
/// rad and carry ≈ 1e4 ε ≈ 1.1e-12 rad of rounding each (measured up to 1.0e-12). Conditional:
/// `5e-12 + 1e-13 κ(Ā) S_ij` (`S_ij` also normalised): the dense side's full range column is ≈ `k_m ā` plus a curvature part
/// that is smaller by up to ≈ 1e5 here, and `P⊥` cancels the rest, so an entry's absolute error
/// is a few ε times the unprojected terms `S_ij`, times the sensitivity `κ(Ā)` of the span of two
/// users' steering vectors to the ≈ 1e-13 rad phase differences between the two computations
/// (the fast side uses the cancellation-free curvature column and Gram–Schmidt). Dense
/// symmetry 1e-13 (the two triangles are different sums of the same products). PSD:
/// equilibrated `λ_min ≥ −1e-12`. PEB vs `sqrt(tr F_E⁻¹)` from the dense FIM: `1e-9 + 1e-12·cond`
/// (entry errors amplified by at most the condition number).
fn check_case(sc: &Scenario, q: &Combiner, tally: &mut Tally, worst: &mut f64) -> Result<(), TestCaseError> {
    for bound in [Bound::KnownPilot, Bound::Conditional] {
        let f = expected_fim(sc, q, bound).map_err(|e| TestCaseError::fail(format!("{bound:?}: {e}")))?;
        let fast = f.polar();
        let (dense, scale, kappa) = dense_fim(sc, q, bound);
        let p = dense.nrows();
        for i in 0..p {
            for j in 0..p {
                let norm = (dense[(i, i)] * dense[(j, j)]).sqrt();
                let tol = match bound {
                    Bound::KnownPilot => 5e-12,
                    _ => 5e-12 + 1e-13 * kappa * scale[(i, j)] / norm,
                };
                let err = (fast[(i, j)] - dense[(i, j)]).abs() / norm;
                let r = err / tol;
                *worst = if r.is_nan() || worst.is_nan() { f64::NAN } else { worst.max(r) };
                prop_assert_le(err, tol, &format!("{bound:?}: fast F[{i},{j}] vs dense"))?;
                let asym = (dense[(i, j)] - dense[(j, i)]).abs() / norm;
                prop_assert_le(asym, 1e-13, &format!("{bound:?}: dense F[{i},{j}] vs F[{j},{i}]"))?;
            }
        }
        let s: Vec<f64> = (0..p).map(|i| 1.0 / dense[(i, i)].sqrt()).collect();
        let e = Mat::from_fn(p, p, |i, j| dense[(i, j)] * s[i] * s[j]);
        let lam = e.self_adjoint_eigenvalues(Side::Lower).unwrap();
        prop_assert_le(
            -lam[0],
            1e-12,
            &format!("{bound:?}: smallest equilibrated eigenvalue {:.3e}", lam[0]),
        )?;
        let cond = equilibrated_condition(&dense);
        match f.peb() {
            Ok(peb) => {
                tally.ok += 1;
                // The fast code inverted it: the dense condition number agrees it may.
                prop_assert_le(cond, 2.0 * MAX_CONDITION, &format!("{bound:?}: PEB returned"))?;
                let J = f.jacobian();
                let fe = J.transpose() * &dense * &J;
                let inv = fe.partial_piv_lu().inverse();
                let want = (0..p).map(|i| inv[(i, i)]).sum::<f64>().sqrt();
                let rel = (peb.total_m / want - 1.0).abs();
                prop_assert_le(
                    rel,
                    1e-9 + 1e-12 * cond,
                    &format!("{bound:?}: PEB {} m vs dense", peb.total_m),
                )?;
                prop_assert!(peb.per_user_m.iter().all(|v| *v > 0.0 && v.is_finite()));
                prop_assert!(peb.user_mean_m <= peb.total_m * (1.0 + 1e-12));
            }
            Err(CrbError::SingularFim { .. }) => {
                tally.singular += 1;
                // An error is a pass only where the dense FIM is (nearly) singular too.
                prop_assert!(
                    cond > 0.5 * MAX_CONDITION,
                    "{bound:?}: SingularFim at dense condition {cond:.3e}"
                );
            }
            Err(e) => return Err(TestCaseError::fail(format!("{bound:?}: unexpected error {e}"))),
        }
    }
    Ok(())
}

/// `x ≤ tol` as a proptest failure with the numbers (a NaN fails).
fn prop_assert_le(x: f64, tol: f64, what: &str) -> Result<(), TestCaseError> {
    if x <= tol { Ok(()) } else { Err(TestCaseError::fail(format!("{what}: {x:.3e} > {tol:.1e}"))) }
}

/// 256 random scenarios (fixed seed): two users in the array's near field (`d_F ≈ 0.5 m`) on
/// either side of broadside, −20…30 dB, a random analog setting per case.
///
/// Minimum `Ok` fraction: at this seed every one of the 512 bounds is returned (measured
/// 512/512); the test requires ≥ 95 % so that an implementation that errs on well-conditioned
/// FIMs (or always) fails, while a change of proptest's stream may move a few cases across
/// [`MAX_CONDITION`] without failing it.
#[test]
fn fim_matches_dense_entrywise_and_peb_is_returned_when_well_conditioned() {
    let config =
        Config { cases: 256, rng_seed: RngSeed::Fixed(2026), failure_persistence: None, ..Config::default() };
    let mut runner = TestRunner::new(config);
    let strategy = (0.3f64..3.0, -1.0f64..-0.05, 0.3f64..3.0, 0.05f64..1.0, -20f64..30.0, 0u64..10_000);
    let tally = std::cell::RefCell::new(Tally::default());
    let worst = std::cell::Cell::new(0.0f64);
    let cases = std::cell::Cell::new(0usize);
    runner
        .run(&strategy, |(d0, t0, d1, t1, snr_db, seed)| {
            cases.set(cases.get() + 1);
            let sc = scenario(vec![Polar::new(d0, t0), Polar::new(d1, t1)], snr_db);
            let p = Partition::new(32, 4, 2).unwrap();
            let a = AnalogConfig::random(p, 5e-9, &mut trial_rng(seed, 0)).unwrap();
            let q = Combiner::new(&a, sc.band());
            let mut w = worst.get();
            let r = check_case(&sc, &q, &mut tally.borrow_mut(), &mut w);
            worst.set(w);
            r
        })
        .unwrap();
    let t = tally.into_inner();
    let total = t.ok + t.singular;
    assert_eq!(total, 2 * cases.get(), "every bound of every case counted");
    assert!(cases.get() >= 256, "only {} cases", cases.get());
    let frac = t.ok as f64 / total as f64;
    eprintln!(
        "Ok fraction {frac:.4} ({} of {total} bounds; {} SingularFim); worst fast-vs-dense error {:.3} of its tolerance",
        t.ok,
        t.singular,
        worst.get()
    );
    assert!(frac >= 0.95, "only {} of {total} bounds returned a PEB ({:.1} %)", t.ok, 100.0 * frac);
}
