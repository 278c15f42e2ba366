//! ap-mle against finite differences, identities, the exact synthesis path, thread counts and
//! the Conditional bound.

#![allow(non_snake_case)]

use ap_mle::montecarlo::{McParams, match_users, run};
use ap_mle::{
    ApParams, Localizer, MleError, Projector, SearchRegion, UserLikelihood, concentrated_log_likelihood,
    synthesize, synthesize_exact,
};
use faer::{Mat, c64};
use hybrid_array::{AnalogConfig, Combiner, Partition, presets};
use nf_channel::steering::steering;
use nf_channel::{Band, Polar, Scenario, Snr, Ula, UserGeometry, trial_rng};

fn small() -> (Scenario, Combiner) {
    let sc = Scenario::new(
        Ula::new(32, 5e-4).unwrap(),
        Band::new(300e9, 30e9, 3).unwrap(),
        vec![Polar::new(0.6, 0.3), Polar::new(0.9, -0.4)],
        16,
        Snr::from_db(10.0).unwrap(),
    )
    .unwrap();
    let a = AnalogConfig::random(Partition::new(32, 4, 4).unwrap(), 5e-9, &mut trial_rng(3, 0)).unwrap();
    let q = Combiner::new(&a, sc.band());
    (sc, q)
}

/// The analytic gradient of the per-user likelihood against central differences, with and
/// without another user projected out. Steps: 1e-7 m and 1e-8 rad (the likelihood varies on
/// scales of ~1 cm and ~1 mrad here, so truncation is ~1e-8 relative).
#[test]
fn gradient_matches_central_differences() {
    let (sc, q) = small();
    let obs = synthesize(&sc, &q, &mut trial_rng(1, 0));
    let mut ev = UserLikelihood::new();
    for proj in [Projector::identity(4), Projector::complement_of(sc.ula(), &q, &sc.users()[1..]).unwrap()] {
        for p in [Polar::new(0.62, 0.31), Polar::new(0.5, 0.1)] {
            let (_, g) = ev.value_grad(sc.ula(), &q, &obs, p, &proj);
            let (hd, ht) = (1e-7, 1e-8);
            let f = |ev: &mut UserLikelihood, x: Polar| ev.value(sc.ula(), &q, &obs, x, &proj);
            let fd = (f(&mut ev, Polar::new(p.range_m + hd, p.angle_rad))
                - f(&mut ev, Polar::new(p.range_m - hd, p.angle_rad)))
                / (2.0 * hd);
            let ft = (f(&mut ev, Polar::new(p.range_m, p.angle_rad + ht))
                - f(&mut ev, Polar::new(p.range_m, p.angle_rad - ht)))
                / (2.0 * ht);
            assert!((fd - g[0]).abs() <= 1e-5 * g[0].abs().max(1e-3 * g[1].abs()), "d: {fd} vs {}", g[0]);
            assert!((ft - g[1]).abs() <= 1e-5 * g[1].abs(), "theta: {ft} vs {}", g[1]);
        }
    }
}

/// `J(η) = Σ_m tr(S_m(S_mᴴS_m)⁻¹S_mᴴR_m)` written out densely (docs/model.md §6):
/// `S_m = Q_m [s_{m,0} … s_{m,K−1}]` from the dense `Q_m` and nf-channel's full steering vectors
/// (amplitude and common phase included; they cancel in the projector), the trace as
/// `tr((SᴴS)⁻¹ SᴴRS)` by an LU solve. Nothing is shared with the fast path (fused kernel,
/// Gram–Schmidt projector, packed quadratic forms).
fn dense_likelihood(sc: &Scenario, q: &Combiner, obs: &ap_mle::Observation, users: &[Polar]) -> f64 {
    use faer::prelude::Solve;
    let mut total = 0.0;
    for (m, &f) in q.frequencies_hz().iter().enumerate() {
        let Q = q.to_dense(m);
        let mut s = Mat::<c64>::zeros(sc.ula().elements(), users.len());
        for (k, &u) in users.iter().enumerate() {
            let v = steering(&UserGeometry::new(sc.ula(), u), f);
            for n in 0..v.nrows() {
                s[(n, k)] = v[n];
            }
        }
        let S = &Q * &s;
        let X = (S.adjoint() * &S).partial_piv_lu().solve(S.adjoint() * obs.covariance(m) * &S);
        total += (0..users.len()).map(|k| X[(k, k)].re).sum::<f64>();
    }
    total
}

/// Positions as `(d m, θ rad)` for messages.
fn fmt_users(users: &[Polar]) -> String {
    let v: Vec<String> =
        users.iter().map(|u| format!("({:.4} m, {:.4} rad)", u.range_m, u.angle_rad)).collect();
    v.join(", ")
}

/// The expected (noise-averaged) covariances `R_m = Σ_k Q_m s_k s_kᴴ Q_mᴴ + σ_m² N_t N_s I` from
/// dense `Q_m` and explicit steering: an observation without sampling noise.
fn clean_observation(sc: &Scenario, q: &Combiner) -> ap_mle::Observation {
    let nv = sc.noise_variances();
    let covs = q
        .frequencies_hz()
        .iter()
        .enumerate()
        .map(|(m, &f)| {
            let Q = q.to_dense(m);
            let mut r =
                Mat::<c64>::identity(Q.nrows(), Q.nrows()) * faer::Scale(c64::new(nv[m] * q.gain(), 0.0));
            for &u in sc.users() {
                let h = &Q * steering(&UserGeometry::new(sc.ula(), u), f);
                r += &h * h.adjoint();
            }
            r
        })
        .collect();
    ap_mle::Observation::from_covariances(covs, sc.snapshots())
}

/// The concentrated likelihood (all users at once, and the per-user AP form with the others
/// projected out) against the dense trace formula, at the truth and at displaced points, for a
/// noisy observation. Tolerance 1e-10 relative: the two paths compute the same phases with
/// different rounding (the dense `Q_m` carries ≈ 1e-12 rad from its TTD phases of up to 1e4 rad,
/// the kernel ≈ 1e-13 rad) and project with different algorithms (Gram–Schmidt vs normal
/// equations with cond(SᴴS) ≲ 10 here); a wrong projection or normalisation is an O(1) error.
/// Also symmetric in the user order (a different basis order in the fast path).
#[test]
fn likelihood_matches_the_dense_trace_formula() {
    let (sc, q) = small();
    let obs = synthesize(&sc, &q, &mut trial_rng(2, 0));
    let u = sc.users();
    let sets: Vec<Vec<Polar>> = vec![
        u.to_vec(),
        vec![u[1], u[0]],
        vec![u[0]],
        vec![u[1]],
        vec![Polar::new(0.61, 0.31), u[1]],
        vec![u[0], Polar::new(0.85, -0.38)],
        vec![Polar::new(0.5, 0.1), Polar::new(1.2, -0.6), Polar::new(0.8, 0.5)],
    ];
    for users in &sets {
        let fast = concentrated_log_likelihood(sc.ula(), &q, &obs, users).unwrap();
        let dense = dense_likelihood(&sc, &q, &obs, users);
        assert!(
            (fast - dense).abs() <= 1e-10 * dense.abs(),
            "{}: J = {fast:.12e} (fast) vs {dense:.12e} (dense)",
            fmt_users(users)
        );
    }
    // The per-user form: J(η) − J(η_{−1}) against the dense difference.
    let proj = Projector::complement_of(sc.ula(), &q, &u[..1]).unwrap();
    for p in [u[1], Polar::new(0.85, -0.38)] {
        let fast = UserLikelihood::new().value(sc.ula(), &q, &obs, p, &proj);
        let dense = dense_likelihood(&sc, &q, &obs, &[u[0], p]) - dense_likelihood(&sc, &q, &obs, &u[..1]);
        assert!(
            (fast - dense).abs() <= 1e-10 * dense.abs(),
            "{}: {fast:.12e} vs {dense:.12e}",
            fmt_users(&[p])
        );
    }
}

/// For an observation without sampling noise the likelihood is largest at the truth: `J` there
/// exceeds `J` with either user displaced by half a range resolution (±5 mm; c/B = 1 cm) or a
/// sixth of a beamwidth (±0.01 rad; λ/D ≈ 0.06 rad), by more than 1e-8 of `J` (100 times the
/// fast-vs-dense agreement asserted on every value here and in
/// `likelihood_matches_the_dense_trace_formula`, so the ordering is not rounding). The smallest
/// drop, user 1 moved 5 mm in range, is 6e-7 of `J` (the noise floor `K σ² N_t N_s` per
/// subcarrier is most of `J`).
#[test]
fn likelihood_is_largest_at_the_truth_for_a_clean_observation() {
    let (sc, q) = small();
    let obs = clean_observation(&sc, &q);
    let truth = sc.users().to_vec();
    let j0 = concentrated_log_likelihood(sc.ula(), &q, &obs, &truth).unwrap();
    let d0 = dense_likelihood(&sc, &q, &obs, &truth);
    assert!((j0 - d0).abs() <= 1e-10 * d0, "J(truth) {j0:e} vs dense {d0:e}");
    for k in 0..2 {
        for (dd, dt) in [(5e-3, 0.0), (-5e-3, 0.0), (0.0, 0.01), (0.0, -0.01)] {
            let mut p = truth.clone();
            p[k] = Polar::new(p[k].range_m + dd, p[k].angle_rad + dt);
            let j = concentrated_log_likelihood(sc.ula(), &q, &obs, &p).unwrap();
            let d = dense_likelihood(&sc, &q, &obs, &p);
            assert!(
                (j - d).abs() <= 1e-10 * d,
                "user {k} displaced by ({dd} m, {dt} rad): {j:e} vs dense {d:e}"
            );
            assert!(
                j0 - j > 1e-8 * j0,
                "user {k} displaced by ({dd} m, {dt} rad): J(truth) - J = {:.3e}, J(truth) = {j0:.6e}",
                j0 - j
            );
        }
    }
}

/// Fast synthesis (noise drawn in N_d dimensions) and the exact one (N-dimensional noise through
/// Q) agree in distribution: the mean of R_m over T trials matches `Σ h hᴴ + σ² N_t N_s I` within
/// 5 standard errors for both paths, entrywise, and the entry variances agree to 25 %.
#[test]
fn fast_and_exact_synthesis_agree_in_distribution() {
    let (sc, q) = small();
    let h = ap_mle::combined_channels(&sc, &q);
    let nv = sc.noise_variances();
    let t = 400;
    let nd = 4;
    for m in [0usize, 2] {
        let expected = Mat::from_fn(nd, nd, |i, j| {
            let s: c64 = h[m].iter().map(|hk| hk[i] * hk[j].conj()).sum();
            s + if i == j { c64::new(nv[m] * q.gain(), 0.0) } else { c64::new(0.0, 0.0) }
        });
        let mut stats = Vec::new();
        for exact in [false, true] {
            let mut mean = Mat::<c64>::zeros(nd, nd);
            let mut sq = Mat::<f64>::zeros(nd, nd);
            for tr in 0..t {
                let mut rng = trial_rng(77, tr as u64);
                let obs =
                    if exact { synthesize_exact(&sc, &q, &mut rng) } else { synthesize(&sc, &q, &mut rng) };
                let r = obs.covariance(m);
                for i in 0..nd {
                    for j in 0..nd {
                        mean[(i, j)] += r[(i, j)] / t as f64;
                        sq[(i, j)] += (r[(i, j)] - expected[(i, j)]).norm_sqr() / t as f64;
                    }
                }
            }
            for i in 0..nd {
                for j in 0..nd {
                    let se = (sq[(i, j)] / t as f64).sqrt();
                    assert!(
                        (mean[(i, j)] - expected[(i, j)]).norm() <= 5.0 * se + 1e-12,
                        "exact={exact} m={m} ({i},{j})"
                    );
                }
            }
            stats.push(sq);
        }
        for i in 0..nd {
            for j in 0..nd {
                let (a, b) = (stats[0][(i, j)], stats[1][(i, j)]);
                assert!((a / b - 1.0).abs() < 0.25, "variance ({i},{j}): {a} vs {b}");
            }
        }
    }
}

/// The standard deviation of `efficiency = (1/K) Σ_k RMSE_k / PEB` estimated from the trials
/// themselves (delta method: `RMSE_k = sqrt(MSE_k)`, `cov(RMSE_a, RMSE_b) ≈ cov(e²_a, e²_b) /
/// (4 T RMSE_a RMSE_b)` with the sample covariance of the per-trial squared errors).
fn efficiency_sigma(s: &ap_mle::montecarlo::McSummary) -> f64 {
    let k = s.rmse_per_user_m.len();
    let t = s.outcomes.len() as f64;
    let e2: Vec<Vec<f64>> = (0..k)
        .map(|u| {
            s.outcomes.iter().map(|o| o.errors_xy_m[u][0].powi(2) + o.errors_xy_m[u][1].powi(2)).collect()
        })
        .collect();
    let mean: Vec<f64> = e2.iter().map(|v| v.iter().sum::<f64>() / t).collect();
    let mut var = 0.0;
    for a in 0..k {
        for b in 0..k {
            let cov = (0..s.outcomes.len()).map(|i| (e2[a][i] - mean[a]) * (e2[b][i] - mean[b])).sum::<f64>()
                / (t - 1.0);
            var += cov / (4.0 * t * mean[a].sqrt() * mean[b].sqrt());
        }
    }
    var.sqrt() / (k as f64 * s.peb_conditional_m)
}

/// At Table I with `ps-focus`, 25 dB, the user-averaged Conditional PEB is 1.39 cm (< 2 cm):
/// the RMSE must be within [0.85, 1.15] of it, with no outlier, and ±15 % must be at least 3σ
/// of the efficiency as measured from the trials (`efficiency_sigma`). The chains focus on user
/// 0, so user 1 (side lobes) has 4× the PEB (22.5 mm vs 5.41 mm) and dominates the user average:
/// σ is not the 4.5 % of two equal users at 150 trials but up to user 1's own
/// 1/sqrt(2·150) = 5.8 % (±15 % = 2.6σ). Measured on this seed with 220 trials: efficiency
/// 1.030 ± 0.0404 (it would be ≈ ± 0.049 at 150 trials: ±15 % ≈ 3.1σ, too close), so with 220
/// the band is 3.7σ, and an estimator 30 % above the bound still fails it.
#[test]
fn rmse_reaches_the_conditional_bound_at_high_snr() {
    let sc = Scenario::table_i().with_snr(Snr::from_db(25.0).unwrap());
    let p = Partition::new(256, 8, 16).unwrap();
    let a = presets::ps_focus(sc.ula(), sc.band(), p, 5e-9, sc.users()[0]).unwrap();
    let s = run(&sc, &a, &McParams { trials: 220, seed: 2026, ..Default::default() }).unwrap();
    assert!(s.peb_conditional_m < 0.02);
    let sigma = efficiency_sigma(&s);
    eprintln!(
        "efficiency {:.4} +- {sigma:.4} (per user {:.4} / {:.4}, PEB {:.4e} / {:.4e} m)",
        s.efficiency,
        s.efficiency_per_user[0],
        s.efficiency_per_user[1],
        s.peb_conditional_per_user_m[0],
        s.peb_conditional_per_user_m[1]
    );
    assert!(3.0 * sigma <= 0.15, "the ±15 % band is only {:.2} sigma (sigma = {sigma:.4})", 0.15 / sigma);
    assert!(
        (0.85..=1.15).contains(&s.efficiency),
        "efficiency {} (rmse {} peb {})",
        s.efficiency,
        s.rmse_m,
        s.peb_conditional_m
    );
    assert_eq!(s.outlier_fraction, 0.0);
    assert!(s.peb_known_pilot_m < s.peb_conditional_m);
}

/// Narrowband (B = 300 MHz, range resolution c/B ≈ 1 m), chains focused on user 0: user 1 is
/// seen only through the side lobes and its likelihood has long ridges in range, so its true
/// peak ranks 21st–30th among the coarse map's maxima. With 5 candidates the search lost it in
/// half of the trials (J(truth) > J(estimate) every time: a search failure, not an ML one); the
/// narrowband candidate count must find it. An outlier is a (trial, user) pair (decision 18):
/// at 20 dB at most 6 of the 60 × 2 = 120 pairs (5 %); measured 0.25 % of the 800 pairs of 400
/// trials, i.e. ≈ 0.3 expected here, so 7 or more would be a ~1e-7 event (Poisson), while the
/// 5-candidate search (≈ 50 % of the trials, one pair each: ≈ 25 % of pairs) fails it.
#[test]
fn narrowband_search_finds_the_side_lobe_user() {
    let base = Scenario::table_i();
    let band = Band::new(300e9, 300e6, 12).unwrap();
    let sc =
        Scenario::new(*base.ula(), band, base.users().to_vec(), 256, Snr::from_db(20.0).unwrap()).unwrap();
    let p = Partition::new(256, 8, 16).unwrap();
    let a = presets::ps_focus(sc.ula(), sc.band(), p, 5e-9, sc.users()[0]).unwrap();
    let s = run(&sc, &a, &McParams { trials: 60, seed: 7, ..Default::default() }).unwrap();
    let pairs = s.trials * sc.users().len();
    assert_eq!(pairs, 120);
    assert!(
        s.outlier_fraction <= 6.0 / 120.0,
        "outliers: {:.1} of {pairs} (trial, user) pairs ({:.2} %)",
        s.outlier_fraction * pairs as f64,
        100.0 * s.outlier_fraction
    );
}

#[test]
fn invalid_requests_are_errors() {
    let (sc, q) = small();
    let obs = synthesize(&sc, &q, &mut trial_rng(1, 0));
    let mut loc = Localizer::new(sc.ula(), &q, ApParams::default()).unwrap();
    let region = SearchRegion::default_for(sc.ula(), sc.band());
    assert!(matches!(
        loc.localize(sc.ula(), &q, &obs, 4, &region),
        Err(MleError::TooManyUsers { users: 4, rf_chains: 4 })
    ));
    assert!(matches!(loc.localize(sc.ula(), &q, &obs, 0, &region), Err(MleError::NoUsers)));
    let empty =
        SearchRegion::Polar { range_min_m: 2.0, range_max_m: 1.0, angle_min_rad: 0.0, angle_max_rad: 0.5 };
    assert!(matches!(loc.localize(sc.ula(), &q, &obs, 1, &empty), Err(MleError::EmptyRegion(_))));
    let behind = SearchRegion::Cartesian { x_min_m: -1.0, x_max_m: 2.0, y_min_m: -1.0, y_max_m: 1.0 };
    assert!(matches!(loc.localize(sc.ula(), &q, &obs, 1, &behind), Err(MleError::EmptyRegion(_))));
    assert!(Localizer::new(sc.ula(), &q, ApParams { tol_m: -1.0, ..Default::default() }).is_err());
}

/// A near-field case (N = 64, D = 3.2 cm, d_F ≈ 2 m, users at 0.5 and 0.8 m) in a Cartesian box:
/// each user's error is within 5 of its Conditional PEB (a 5σ event for a Gaussian error), and
/// every step is recorded with a likelihood that never decreases along the sweeps.
#[test]
fn localises_in_a_cartesian_box_and_records_every_step() {
    let sc = Scenario::new(
        Ula::new(64, 5e-4).unwrap(),
        Band::new(300e9, 30e9, 4).unwrap(),
        vec![Polar::new(0.5, 0.3), Polar::new(0.8, -0.4)],
        32,
        Snr::from_db(20.0).unwrap(),
    )
    .unwrap();
    let a = AnalogConfig::random(Partition::new(64, 4, 4).unwrap(), 5e-9, &mut trial_rng(3, 0)).unwrap();
    let q = Combiner::new(&a, sc.band());
    let peb = fim_crb::expected_fim(&sc, &q, fim_crb::Bound::Conditional).unwrap().peb().unwrap();
    let obs = synthesize(&sc, &q, &mut trial_rng(5, 0));
    let region = SearchRegion::Cartesian { x_min_m: 0.2, x_max_m: 1.5, y_min_m: -1.0, y_max_m: 1.0 };
    let mut loc = Localizer::new(sc.ula(), &q, ApParams::default()).unwrap();
    let (est, info) = loc.localize(sc.ula(), &q, &obs, 2, &region).unwrap();
    let est = match_users(sc.users(), &est);
    for ((e, u), b) in est.iter().zip(sc.users()).zip(&peb.per_user_m) {
        let err = e.to_cartesian().distance_m(u.to_cartesian());
        assert!(err < 5.0 * b, "{e:?} vs {u:?}: error {err} m, PEB {b} m");
    }
    assert!(
        info.steps.len() >= 2 && info.steps[0].estimates.len() == 1 && info.steps[1].estimates.len() == 2
    );
    for w in info.steps[1..].windows(2) {
        assert!(w[1].log_likelihood >= w[0].log_likelihood * (1.0 - 1e-12));
    }
}

#[test]
fn matching_picks_the_cheaper_assignment() {
    let truth = [Polar::new(8.0, 1.0), Polar::new(8.0, 0.7)];
    let est = [Polar::new(8.01, 0.7), Polar::new(7.99, 1.0)];
    let m = match_users(&truth, &est);
    assert_eq!(m, vec![est[1], est[0]]);
}
