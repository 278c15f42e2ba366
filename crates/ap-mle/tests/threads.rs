//! The Monte Carlo harness gives the same bits whatever the thread count, and each trial of a
//! batch is the trial run alone (docs/decisions.md entry 18).
//!
//! 64 trials of a cheap scenario are run on pools of 1, 2 and 3 threads. `run_observed` reports
//! every rayon job (one `Localizer` and a contiguous range of trials each) with the worker that
//! ran it, so the test checks that the 2- and 3-thread batches really were split over more than
//! one worker: the comparison cannot silently be a run against itself. Every field of every
//! trial and of the summary is compared with `to_bits` (only wall times are left out).

use std::collections::BTreeSet;
use std::sync::Mutex;

use ap_mle::montecarlo::{McParams, McSummary, TrialOutcome, run_observed, run_single_trial};
use hybrid_array::{AnalogConfig, Partition};
use nf_channel::{Band, Polar, Scenario, Snr, Ula, trial_rng};

/// Two users, 64 elements (default search region 0.5–1.99 m: the Fraunhofer distance; with 32
/// elements it would be empty but for 1 nm and every range estimate would sit on its bound),
/// 8 random chains, 3 subcarriers, 16 snapshots, 20 dB: a few ms per trial.
fn cheap() -> (Scenario, AnalogConfig) {
    let sc = Scenario::new(
        Ula::new(64, 5e-4).unwrap(),
        Band::new(300e9, 30e9, 3).unwrap(),
        vec![Polar::new(0.8, 0.25), Polar::new(1.3, -0.35)],
        16,
        Snr::from_db(20.0).unwrap(),
    )
    .unwrap();
    let a = AnalogConfig::random(Partition::new(64, 8, 4).unwrap(), 5e-9, &mut trial_rng(3, 0)).unwrap();
    (sc, a)
}

const TRIALS: usize = 64;

/// Every field of a trial as bits, except its wall time.
fn trial_bits(o: &TrialOutcome) -> (usize, Vec<u64>) {
    let mut v = Vec::new();
    for p in &o.estimates {
        v.extend([p.range_m.to_bits(), p.angle_rad.to_bits()]);
    }
    for e in &o.errors_xy_m {
        v.extend([e[0].to_bits(), e[1].to_bits()]);
    }
    (o.trial, v)
}

/// Every field of a summary as bits, except `seconds_per_trial` (and the trials' wall times).
fn summary_bits(s: &McSummary) -> Vec<u64> {
    let mut v = vec![s.trials as u64];
    let scalars = [s.rmse_m, s.outlier_fraction, s.peb_conditional_m, s.peb_known_pilot_m, s.efficiency];
    v.extend(scalars.iter().map(|x| x.to_bits()));
    for list in [&s.rmse_per_user_m, &s.peb_conditional_per_user_m, &s.efficiency_per_user] {
        v.push(list.len() as u64);
        v.extend(list.iter().map(|x| x.to_bits()));
    }
    v.extend(s.bias_xy_m.iter().flat_map(|b| [b[0].to_bits(), b[1].to_bits()]));
    v
}

/// A run on `threads` threads, with the number of rayon jobs and the distinct workers that ran
/// them.
fn observed(sc: &Scenario, a: &AnalogConfig, threads: usize) -> (McSummary, usize, BTreeSet<Option<usize>>) {
    let params = McParams { trials: TRIALS, seed: 9, threads: Some(threads), ..Default::default() };
    let jobs = Mutex::new(Vec::new());
    let on_job = || jobs.lock().unwrap().push(rayon::current_thread_index());
    let s = run_observed(sc, a, &params, &on_job).unwrap();
    let jobs = jobs.into_inner().unwrap();
    let workers = jobs.iter().copied().collect();
    (s, jobs.len(), workers)
}

#[test]
fn results_do_not_depend_on_thread_count_and_each_trial_is_the_trial_alone() {
    let (sc, a) = cheap();
    let (one, jobs1, workers1) = observed(&sc, &a, 1);
    assert_eq!(one.outcomes.len(), TRIALS);
    // The observation itself works: one worker, inside the pool.
    assert_eq!(workers1, BTreeSet::from([Some(0)]), "1 thread");
    assert!(jobs1 >= 1);
    // The trials differ from each other (the comparison below is not between constants).
    let distinct: BTreeSet<_> = one.outcomes.iter().map(|o| trial_bits(o).1).collect();
    assert!(distinct.len() > TRIALS / 2, "only {} distinct trials", distinct.len());
    for o in &one.outcomes {
        assert!(o.estimates.iter().all(|p| p.range_m.is_finite() && p.angle_rad.is_finite()));
    }
    // The estimator works here (most users within 10 cm), so ranges and angles both vary.
    let close = one.outcomes.iter().flat_map(|o| &o.errors_xy_m).filter(|e| e[0].hypot(e[1]) < 0.1).count();
    assert!(close > TRIALS, "only {close} of {} users within 10 cm", 2 * TRIALS);
    let ranges: BTreeSet<u64> = one.outcomes.iter().map(|o| o.estimates[0].range_m.to_bits()).collect();
    assert!(ranges.len() > TRIALS / 2, "only {} distinct ranges", ranges.len());
    let reference: Vec<_> = one.outcomes.iter().map(trial_bits).collect();
    assert_eq!(reference.iter().map(|t| t.0).collect::<Vec<_>>(), (0..TRIALS).collect::<Vec<_>>());
    for threads in [2, 3] {
        let (s, jobs, workers) = observed(&sc, &a, threads);
        eprintln!("{threads} threads: {jobs} jobs on workers {workers:?}");
        assert!(jobs >= 2 && workers.len() >= 2, "{threads} threads: {jobs} jobs on workers {workers:?}");
        assert!(workers.iter().all(|w| w.is_some_and(|w| w < threads)), "{workers:?}");
        let got: Vec<_> = s.outcomes.iter().map(trial_bits).collect();
        for (g, r) in got.iter().zip(&reference) {
            assert_eq!(g, r, "trial {} differs between 1 and {threads} threads", r.0);
        }
        assert_eq!(got.len(), reference.len());
        assert_eq!(summary_bits(&s), summary_bits(&one), "summary, 1 vs {threads} threads");
    }
    // Each trial of the batch is the trial run alone (fresh localiser, no state from earlier
    // trials of its job).
    let params = McParams { trials: TRIALS, seed: 9, ..Default::default() };
    for (t, r) in reference.iter().enumerate() {
        let alone = run_single_trial(&sc, &a, &params, t).unwrap();
        assert_eq!(&trial_bits(&alone), r, "trial {t} alone differs from the batch");
    }
    // And a trial outside the batch is an error, not a panic.
    assert!(run_single_trial(&sc, &a, &params, TRIALS).is_err());
}

/// `run_interruptible` gives the bits of one `run_observed` batch whatever the chunk size, calls
/// its hook exactly between chunks with the trials done so far, and stops with a typed error
/// (not a partial summary) when the hook says so.
#[test]
fn chunked_runs_equal_the_batch_and_stop_when_asked() {
    use ap_mle::MleError;
    use ap_mle::montecarlo::run_interruptible;
    let (sc, a) = cheap();
    let (batch, _, _) = observed(&sc, &a, 2);
    let reference: Vec<_> = batch.outcomes.iter().map(trial_bits).collect();
    let params = McParams { trials: TRIALS, seed: 9, threads: Some(2), ..Default::default() };
    for chunk in [1, 7, TRIALS, 1000] {
        let mut calls = Vec::new();
        let s = run_interruptible(&sc, &a, &params, chunk, &mut |done| {
            calls.push(done);
            true
        })
        .unwrap();
        let want: Vec<usize> = (1..TRIALS.div_ceil(chunk)).map(|i| i * chunk).collect();
        assert_eq!(calls, want, "hook calls with chunk {chunk}");
        let got: Vec<_> = s.outcomes.iter().map(trial_bits).collect();
        assert_eq!(got, reference, "trials with chunk {chunk}");
        assert_eq!(summary_bits(&s), summary_bits(&batch), "summary with chunk {chunk}");
    }
    let mut calls = 0;
    let err = run_interruptible(&sc, &a, &params, 8, &mut |done| {
        calls += 1;
        done < 24
    })
    .unwrap_err();
    assert_eq!(err, MleError::Interrupted { done: 24, trials: TRIALS });
    assert_eq!(calls, 3);
    assert!(!err.is_input_error());
    assert!(matches!(
        run_interruptible(&sc, &a, &params, 0, &mut |_| true),
        Err(MleError::InvalidParameter { name: "chunk", .. })
    ));
}
