//! The measurements of issue 16 part 2 (docs/model.md §11): per SNR, the same trials through
//! Algorithm 1, `pilot-clock` and `pilot-gain` (the latter's `pilot-clock` stage is the
//! `pilot-clock` estimate), at Table I with ps-focus on user 0 or fully digital.
//!
//! `cargo run --release -p ap-mle --example pilot_targets -- ps-focus 500 -10 0 10 20 30`
//! prints one JSON line per SNR: RMSE (user-averaged and per user, metres) of each estimator, the
//! empirical range standard deviation of `pilot-clock` per user, the fraction of (trial, user)
//! pairs where `pilot-gain` misses by whole comb periods, its RMSE without them, the four bounds
//! (user-averaged and per-user PEB, polar standard deviations) and the median trial times (ms).

use ap_mle::montecarlo::{RmseOverUsers, match_users};
use ap_mle::pilot::{PilotLocalizer, PilotModel, PilotParams, synthesize_trial};
use ap_mle::{ApParams, Localizer, SearchRegion};
use fim_crb::{Bound, expected_fim};
use hybrid_array::{AnalogConfig, Combiner, Partition, presets};
use nf_channel::{Polar, Scenario, Snr, trial_rng};
use rayon::prelude::*;
use std::time::Instant;

struct Row {
    ap: Vec<f64>,
    clock: Vec<f64>,
    gain: Vec<f64>,
    clock_range: Vec<f64>,
    gain_range: Vec<f64>,
    t_ap: f64,
    t_clock: f64,
    t_gain: f64,
}

fn sq(e: Polar, u: Polar) -> f64 {
    e.to_cartesian().distance_m(u.to_cartesian()).powi(2)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let setting = args.get(1).map_or("ps-focus", |s| s.as_str()).to_string();
    let trials: usize = args.get(2).map_or(50, |s| s.parse().expect("trials"));
    let snrs: Vec<f64> = args[3.min(args.len())..].iter().map(|s| s.parse().expect("snr dB")).collect();
    let base = Scenario::table_i();
    let analog = match setting.as_str() {
        "ps-focus" => presets::ps_focus(
            base.ula(),
            base.band(),
            Partition::new(256, 8, 16).unwrap(),
            5e-9,
            base.users()[0],
        )
        .unwrap(),
        "digital" => AnalogConfig::fully_digital(256).unwrap(),
        other => panic!("unknown setting {other}"),
    };
    for snr in snrs {
        let sc = base.with_snr(Snr::from_db(snr).unwrap());
        let q = Combiner::new(&analog, sc.band());
        let region = SearchRegion::default_for(sc.ula(), sc.band());
        let period = PilotLocalizer::new(&q, PilotParams::default()).unwrap().comb_period_m();
        let rows: Vec<Row> = (0..trials)
            .into_par_iter()
            .with_min_len(4)
            .map_init(
                || {
                    (
                        Localizer::new(sc.ula(), &q, ApParams::default()).unwrap(),
                        PilotLocalizer::new(&q, PilotParams::default()).unwrap(),
                    )
                },
                |(ap, pl), t| {
                    let t0 = Instant::now();
                    let tr = synthesize_trial(&sc, &q, &mut trial_rng(1, t as u64)).unwrap();
                    let (start, _) = ap.localize(sc.ula(), &q, &tr.observation, 2, &region).unwrap();
                    let t_ap = t0.elapsed().as_secs_f64();
                    let est = pl.localize(sc.ula(), &q, &tr.data, &start, &region, PilotModel::Gain).unwrap();
                    let t_gain = t0.elapsed().as_secs_f64();
                    let (clock, t_clock) = est.clock_stage.clone().unwrap();
                    let m = match_users(sc.users(), &start);
                    let u = sc.users();
                    Row {
                        ap: (0..2).map(|k| sq(m[k], u[k])).collect(),
                        clock: (0..2).map(|k| sq(clock[k].position, u[k])).collect(),
                        gain: (0..2).map(|k| sq(est.users[k].position, u[k])).collect(),
                        clock_range: (0..2).map(|k| clock[k].position.range_m - u[k].range_m).collect(),
                        gain_range: (0..2).map(|k| est.users[k].position.range_m - u[k].range_m).collect(),
                        t_ap,
                        t_clock: t_ap + t_clock,
                        t_gain,
                    }
                },
            )
            .collect();
        let rmse = |f: &dyn Fn(&Row) -> &Vec<f64>| {
            let mut acc = RmseOverUsers::new(2);
            for r in &rows {
                acc.push(f(r)).unwrap();
            }
            (acc.rmse_m().unwrap(), acc.per_user_m().unwrap())
        };
        let (ap, ap_k) = rmse(&|r| &r.ap);
        let (clock, clock_k) = rmse(&|r| &r.clock);
        let (gain, gain_k) = rmse(&|r| &r.gain);
        let mut clean = RmseOverUsers::new(2);
        let mut misses = 0;
        for r in &rows {
            let miss = r.gain_range.iter().filter(|e| e.abs() > 0.5 * period).count();
            misses += miss;
            if miss == 0 {
                clean.push(&r.gain).unwrap();
            }
        }
        let std_k: Vec<f64> = (0..2)
            .map(|k| {
                let v: Vec<f64> = rows.iter().map(|r| r.clock_range[k]).collect();
                let mean = v.iter().sum::<f64>() / v.len() as f64;
                (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (v.len() - 1).max(1) as f64).sqrt()
            })
            .collect();
        let mut bounds = serde_json::Map::new();
        for b in Bound::ALL {
            let p = expected_fim(&sc, &q, b).unwrap().peb().unwrap();
            bounds.insert(
                b.name().into(),
                serde_json::json!({"mean_m": p.user_mean_m, "per_user_m": p.per_user_m}),
            );
        }
        println!(
            "{}",
            serde_json::json!({
                "setting": setting, "snr_db": snr, "trials": trials,
                "rmse_ap_m": ap, "rmse_ap_per_user_m": ap_k,
                "rmse_clock_m": clock, "rmse_clock_per_user_m": clock_k,
                "rmse_gain_m": gain, "rmse_gain_per_user_m": gain_k,
                "clock_range_std_per_user_m": std_k,
                "gain_period_miss_fraction": misses as f64 / (2 * trials) as f64,
                "rmse_gain_without_misses_m": clean.rmse_m().ok(),
                "ratio_ap_over_gain": ap / gain,
                "bounds": bounds,
                "ms_ap": 1e3 * median(rows.iter().map(|r| r.t_ap).collect()),
                "ms_clock": 1e3 * median(rows.iter().map(|r| r.t_clock).collect()),
                "ms_gain": 1e3 * median(rows.iter().map(|r| r.t_gain).collect()),
            })
        );
    }
}
