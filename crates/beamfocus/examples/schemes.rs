//! Both PEBs (total, at −10 and +10 dB) of every scheme and objective at Table I, with design
//! times: the table of the beamfocus closing note.
//!
//! `cargo run --release -p beamfocus --example schemes [random_draws]`

use beamfocus::{DesignOptions, Objective, Scheme, build_scheme};
use fim_crb::{Bound, expected_fim};
use hybrid_array::{AnalogConfig, Combiner, Partition};
use nf_channel::{Scenario, Snr};

/// The [`beamfocus::Setup`] of a scenario, partition and `t_max`.
fn setup(sc: &nf_channel::Scenario, p: hybrid_array::Partition, t_max_s: f64) -> beamfocus::Setup {
    beamfocus::Setup::new(sc.clone(), p, t_max_s).expect("a valid setup")
}

fn pebs(sc: &Scenario, a: &AnalogConfig) -> [f64; 4] {
    let comb = Combiner::new(a, sc.band());
    let mut out = [f64::INFINITY; 4];
    for (j, db) in [-10.0, 10.0].into_iter().enumerate() {
        let s = sc.with_snr(Snr::from_db(db).unwrap());
        for (b, bound) in [Bound::KnownPilot, Bound::Conditional].into_iter().enumerate() {
            if let Ok(p) = expected_fim(&s, &comb, bound).and_then(|f| f.peb()) {
                out[2 * j + b] = p.total_m;
            }
        }
    }
    out
}

fn main() {
    let draws: usize = std::env::args().nth(1).map_or(100, |s| s.parse().expect("draws"));
    let sc = Scenario::table_i().with_snr(Snr::from_db(-10.0).unwrap());
    let p = Partition::new(256, 8, 16).unwrap();
    let t_max = 5e-9;
    println!(
        "{:<26} {:>11} {:>11} {:>11} {:>11} {:>9} {:>6}",
        "scheme", "KP -10 dB", "Cond -10", "KP +10 dB", "Cond +10", "design s", "rounds"
    );
    let show = |name: &str, v: [f64; 4], secs: f64, rounds: usize| {
        println!(
            "{name:<26} {:>11.4e} {:>11.4e} {:>11.4e} {:>11.4e} {:>9.3} {:>6}",
            v[0], v[1], v[2], v[3], secs, rounds
        );
    };
    let opts = DesignOptions::default();
    for obj in Objective::ALL {
        for scheme in [
            Scheme::Optimal,
            Scheme::PsOnly,
            Scheme::Prior { sigma_m: 0.5, seed: 1 },
            Scheme::Prior { sigma_m: 1.0, seed: 1 },
        ] {
            let d = build_scheme(&scheme, &setup(&sc, p, t_max), obj, &opts).unwrap();
            let info = d.info.unwrap();
            let label = match scheme {
                Scheme::Prior { sigma_m, .. } => format!("prior({sigma_m}) {}", obj.name()),
                _ => format!("{} {}", scheme.name(), obj.name()),
            };
            show(&label, pebs(&sc, &d.analog), info.seconds, info.values.len() - 1);
        }
    }
    for scheme in [Scheme::PsFocus { user: 0 }, Scheme::TtdFocus { user: 0 }] {
        let d = build_scheme(&scheme, &setup(&sc, p, t_max), Objective::Paper, &opts).unwrap();
        show(scheme.name(), pebs(&sc, &d.analog), 0.0, 0);
    }
    let mut mean = [0.0; 4];
    for seed in 0..draws as u64 {
        let d =
            build_scheme(&Scheme::Random { seed }, &setup(&sc, p, t_max), Objective::Paper, &opts).unwrap();
        let v = pebs(&sc, &d.analog);
        for j in 0..4 {
            mean[j] += v[j] / draws as f64;
        }
    }
    show(&format!("random (mean of {draws})"), mean, 0.0, 0);
}
