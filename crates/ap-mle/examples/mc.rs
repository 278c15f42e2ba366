//! Quick Monte Carlo of Algorithm 1 at Table I:
//! `cargo run --release -p ap-mle --example mc -- [ps-focus|unit|fully-digital|random] SNR_DB TRIALS [COARSE_SUBCARRIERS [FFT_LEN [CANDIDATES]]]`.

use ap_mle::montecarlo::{McParams, run};
use hybrid_array::{AnalogConfig, Partition, presets};
use nf_channel::{Scenario, Snr, trial_rng};

fn main() {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let preset = a.first().map(String::as_str).unwrap_or("ps-focus");
    let snr: f64 = a.get(1).and_then(|s| s.parse().ok()).unwrap_or(20.0);
    let trials: usize = a.get(2).and_then(|s| s.parse().ok()).unwrap_or(50);
    let sc = Scenario::table_i().with_snr(Snr::from_db(snr).unwrap());
    let p = Partition::new(256, 8, 16).unwrap();
    let analog = match preset {
        "unit" => AnalogConfig::unit(p, 5e-9).unwrap(),
        "fully-digital" => AnalogConfig::fully_digital(256).unwrap(),
        "random" => AnalogConfig::random(p, 5e-9, &mut trial_rng(1, 1 << 63)).unwrap(),
        _ => presets::ps_focus(sc.ula(), sc.band(), p, 5e-9, sc.users()[0]).unwrap(),
    };
    let t = std::time::Instant::now();
    // Optional 4th argument: subcarriers used by the coarse stage (default: SearchParams's).
    let mut params = McParams { trials, ..Default::default() };
    if let Some(c) = a.get(3).and_then(|s| s.parse().ok()) {
        params.ap.search.coarse_subcarriers = c;
    }
    // Optional 5th argument: FFT length of the coarse stage (0: 2N rounded up to a power of two).
    if let Some(p) = a.get(4).and_then(|s| s.parse().ok()) {
        params.ap.search.fft_len = p;
    }
    // Optional 6th argument: coarse candidates screened per user.
    if let Some(c) = a.get(5).and_then(|s| s.parse().ok()) {
        params.ap.search.candidates = c;
    }
    let s = run(&sc, &analog, &params).unwrap();
    println!(
        "{preset} {snr} dB: rmse {:.4e} peb_cond {:.4e} eff {:.3} per-user {:?} outliers {:.3} median trial {:.2} ms, wall {:.2} s",
        s.rmse_m,
        s.peb_conditional_m,
        s.efficiency,
        s.efficiency_per_user,
        s.outlier_fraction,
        s.seconds_per_trial * 1e3,
        t.elapsed().as_secs_f64()
    );
}
