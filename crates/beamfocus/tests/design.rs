//! The alternation: monotone for every objective and TTD update, deterministic, and the bars of
//! the beamfocus issue at Table I.

use beamfocus::{
    DesignContext, DesignError, DesignOptions, Objective, Scheme, TtdUpdate, build_scheme, default_starts,
    design,
};
use fim_crb::{Bound, expected_fim};
use hybrid_array::{AnalogConfig, Combiner, Partition};
use nf_channel::signal::noise_variances;
use nf_channel::{Band, Polar, Scenario, Snr, Ula};
use rand::SeedableRng;

/// The [`beamfocus::Setup`] of a scenario, partition and `t_max`.
fn setup(sc: &nf_channel::Scenario, p: hybrid_array::Partition, t_max_s: f64) -> beamfocus::Setup {
    beamfocus::Setup::new(sc.clone(), p, t_max_s).expect("a valid setup")
}

fn small() -> (Ula, DesignContext) {
    let ula = Ula::new(32, 0.5e-3).unwrap();
    let band = Band::new(300e9, 30e9, 4).unwrap();
    let users = [Polar::new(0.6, 0.3), Polar::new(0.8, -0.25)];
    let nv = noise_variances(&band.frequencies_hz(), &users, Snr::from_db(0.0).unwrap());
    let ctx =
        DesignContext::new(&ula, &band, Partition::new(32, 4, 4).unwrap(), 5e-9, &users, &nv, 16).unwrap();
    (ula, ctx)
}

fn loss(obj: Objective, v: f64) -> f64 {
    if obj.maximise() { -v } else { v }
}

#[test]
fn the_objective_never_gets_worse() {
    let (_, ctx) = small();
    for seed in 0..2u64 {
        let start =
            AnalogConfig::random(ctx.partition(), 5e-9, &mut rand_chacha::ChaCha8Rng::seed_from_u64(seed))
                .unwrap();
        for obj in Objective::ALL {
            for ttd in [TtdUpdate::DelayAndPhase, TtdUpdate::DelayOnly, TtdUpdate::Gradient] {
                let opts = DesignOptions { ttd_update: ttd, max_alternations: 6, ..Default::default() };
                let d = design(&ctx, obj, &opts, &start).unwrap();
                let v = &d.info.values;
                assert!(v.windows(2).all(|w| loss(obj, w[1]) <= loss(obj, w[0])), "{obj} {ttd:?}: {v:?}");
                assert!(loss(obj, v[v.len() - 1]) < loss(obj, v[0]), "{obj} {ttd:?} made no progress");
                // The returned (canonical) setting has the recorded value.
                let again = ctx.value(obj, &d.analog).unwrap();
                assert!(
                    ((again - d.info.value()) / again).abs() < 1e-9,
                    "{obj}: {again} vs {}",
                    d.info.value()
                );
                // Canonical delays: each chain's smallest delay is 0 (asserted without a min fold,
                // which would drop a NaN: every delay must be ≥ 0, and one of them 0).
                for row in d.analog.delays_s().chunks(4) {
                    assert!(
                        row.iter().all(|&t| t >= 0.0) && row.contains(&0.0),
                        "{obj}: chain delays [{}] ns",
                        row.iter().map(|t| format!("{:.4}", t * 1e9)).collect::<Vec<_>>().join(", ")
                    );
                }
            }
        }
    }
}

#[test]
fn designs_are_deterministic() {
    let sc = Scenario::table_i();
    let p = Partition::new(256, 8, 16).unwrap();
    let o = DesignOptions::default();
    for scheme in [Scheme::Prior { sigma_m: 0.5, seed: 3 }, Scheme::Random { seed: 3 }] {
        let a = build_scheme(&scheme, &setup(&sc, p, 5e-9), Objective::Paper, &o).unwrap();
        let b = build_scheme(&scheme, &setup(&sc, p, 5e-9), Objective::Paper, &o).unwrap();
        assert_eq!(a.analog, b.analog);
        assert_eq!(a.positions, b.positions);
    }
    let a =
        build_scheme(&Scheme::Prior { sigma_m: 0.5, seed: 3 }, &setup(&sc, p, 5e-9), Objective::Paper, &o)
            .unwrap();
    let c =
        build_scheme(&Scheme::Prior { sigma_m: 0.5, seed: 4 }, &setup(&sc, p, 5e-9), Objective::Paper, &o)
            .unwrap();
    assert_ne!(a.positions, c.positions);
    // σ = 0 designs at the true positions.
    let z =
        build_scheme(&Scheme::Prior { sigma_m: 0.0, seed: 9 }, &setup(&sc, p, 5e-9), Objective::Paper, &o)
            .unwrap();
    let opt = build_scheme(&Scheme::Optimal, &setup(&sc, p, 5e-9), Objective::Paper, &o).unwrap();
    assert_eq!(z.analog, opt.analog);
    // PS-only has no delays.
    let ps = build_scheme(&Scheme::PsOnly, &setup(&sc, p, 5e-9), Objective::Paper, &o).unwrap();
    assert!(ps.analog.delays_s().iter().all(|&t| t == 0.0));
    assert_eq!(ps.analog.max_delay_s(), 5e-9);
}

/// `design_best_of` runs its starts in parallel (docs/decisions.md entry 83) and must choose what
/// the sequential loop chooses, the first best start in order, bit for bit on any thread count.
/// The starts are the default ones, three random ones and a copy of the second (a tie, which the
/// first of the two must win; both give the same design, so the check is on the others).
#[test]
fn best_of_parallel_starts_is_the_sequential_choice_on_any_thread_count() {
    let (ula, ctx) = small();
    let o = DesignOptions { max_alternations: 4, ..Default::default() };
    for obj in [Objective::PebConditional, Objective::Paper] {
        let mut starts = default_starts(&ula, &ctx, obj).unwrap();
        for seed in 0..3u64 {
            starts.push(
                AnalogConfig::random(
                    ctx.partition(),
                    5e-9,
                    &mut rand_chacha::ChaCha8Rng::seed_from_u64(seed),
                )
                .unwrap(),
            );
        }
        starts.push(starts[1].clone());
        // The loop the parallel version replaces: every start in order, the first strictly best kept.
        let mut want: Option<beamfocus::Design> = None;
        for s in &starts {
            let d = design(&ctx, obj, &o, s).unwrap();
            if want.as_ref().is_none_or(|w| loss(obj, d.info.value()) < loss(obj, w.info.value())) {
                want = Some(d);
            }
        }
        let want = want.unwrap();
        // The best is not the first start, so that choosing the wrong one shows.
        let first = design(&ctx, obj, &o, &starts[0]).unwrap();
        assert!(first.analog != want.analog, "{obj}: the first start is already the best");
        for threads in [1, 2, 3] {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            let got = pool.install(|| beamfocus::design_best_of(&ctx, obj, &o, &starts)).unwrap();
            assert!(got.analog == want.analog, "{obj}, {threads} threads: another setting");
            assert!(got.info.values == want.info.values, "{obj}, {threads} threads: other values");
            assert_eq!(got.info.ttd_accepted, want.info.ttd_accepted, "{obj}, {threads} threads");
        }
    }
}

#[test]
fn scheme_errors_are_typed() {
    let sc = Scenario::table_i();
    let p = Partition::new(256, 8, 16).unwrap();
    let o = DesignOptions::default();
    let e =
        build_scheme(&Scheme::Prior { sigma_m: -1.0, seed: 1 }, &setup(&sc, p, 5e-9), Objective::Paper, &o);
    assert!(matches!(e, Err(DesignError::InvalidParameter { name: "sigma_m", .. })));
    let e = build_scheme(&Scheme::TtdFocus { user: 2 }, &setup(&sc, p, 5e-9), Objective::Paper, &o);
    assert!(matches!(e, Err(DesignError::Mismatch { .. })));
    let e = build_scheme(
        &Scheme::At { users: vec![Polar::new(5.0, 0.1)] },
        &setup(&sc, p, 5e-9),
        Objective::Paper,
        &o,
    );
    assert!(matches!(e, Err(DesignError::Mismatch { .. })));
    let bad = DesignOptions { max_alternations: 0, ..Default::default() };
    assert!(build_scheme(&Scheme::Optimal, &setup(&sc, p, 5e-9), Objective::Paper, &bad).is_err());
    let bad = DesignOptions { rel_tol: f64::NAN, ..Default::default() };
    assert!(build_scheme(&Scheme::Optimal, &setup(&sc, p, 5e-9), Objective::Paper, &bad).is_err());
    // K = N_d with a Conditional objective.
    let sc2 = sc.with_users((0..8).map(|k| Polar::new(6.0 + k as f64, 0.1 * k as f64)).collect()).unwrap();
    let e = build_scheme(&Scheme::Optimal, &setup(&sc2, p, 5e-9), Objective::PebConditional, &o);
    assert!(matches!(e, Err(DesignError::NotIdentifiable { users: 8, rf_chains: 8 })));
}

fn peb(sc: &Scenario, a: &AnalogConfig, bound: Bound) -> f64 {
    expected_fim(sc, &Combiner::new(a, sc.band()), bound).unwrap().peb().unwrap().total_m
}

/// The bars of the issue at Table I, −10 dB: the paper design beats PS-only and the mean of 100
/// random settings on the KnownPilot PEB; each new objective beats the paper design on its own
/// criterion; `peb-conditional` lowers the Conditional PEB of the paper design.
#[test]
fn table_i_bars() {
    let sc = Scenario::table_i().with_snr(Snr::from_db(-10.0).unwrap());
    let p = Partition::new(256, 8, 16).unwrap();
    let o = DesignOptions::default();
    let paper = build_scheme(&Scheme::Optimal, &setup(&sc, p, 5e-9), Objective::Paper, &o).unwrap();
    let ps_only = build_scheme(&Scheme::PsOnly, &setup(&sc, p, 5e-9), Objective::Paper, &o).unwrap();
    let kp = peb(&sc, &paper.analog, Bound::KnownPilot);
    assert!(kp < peb(&sc, &ps_only.analog, Bound::KnownPilot));
    let random_mean = (0..100u64)
        .map(|seed| {
            let r =
                build_scheme(&Scheme::Random { seed }, &setup(&sc, p, 5e-9), Objective::Paper, &o).unwrap();
            peb(&sc, &r.analog, Bound::KnownPilot)
        })
        .sum::<f64>()
        / 100.0;
    assert!(kp < random_mean, "{kp} vs random {random_mean}");
    let nv = sc.noise_variances();
    let ctx = DesignContext::new(sc.ula(), sc.band(), p, 5e-9, sc.users(), &nv, sc.snapshots()).unwrap();
    for obj in
        [Objective::TraceKnown, Objective::TraceConditional, Objective::PebKnown, Objective::PebConditional]
    {
        let d = build_scheme(&Scheme::Optimal, &setup(&sc, p, 5e-9), obj, &o).unwrap();
        let (ours, theirs) = (ctx.value(obj, &d.analog).unwrap(), ctx.value(obj, &paper.analog).unwrap());
        assert!(loss(obj, ours) < loss(obj, theirs), "{obj}: {ours} vs paper design {theirs}");
    }
    let pc = build_scheme(&Scheme::Optimal, &setup(&sc, p, 5e-9), Objective::PebConditional, &o).unwrap();
    let ratio = peb(&sc, &paper.analog, Bound::Conditional) / peb(&sc, &pc.analog, Bound::Conditional);
    assert!(ratio > 1.2, "peb-conditional gains only {ratio}");
    assert!(!default_starts(sc.ula(), &ctx, Objective::PebConditional).unwrap().is_empty());
}
