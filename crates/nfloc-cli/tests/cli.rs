//! The `nfloc` binary end to end: outputs, exit codes, configs and analog files.

use std::process::{Command, Output};

use nfloc::Config;
use nfloc::analog::{AnalogFile, AnalogPreset, preset};

fn nfloc(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_nfloc")).args(args).output().expect("run nfloc")
}

fn tmp(name: &str, text: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("nfloc-cli-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn json_lines(out: &Output) -> Vec<serde_json::Value> {
    String::from_utf8(out.stdout.clone()).unwrap().lines().map(|l| serde_json::from_str(l).unwrap()).collect()
}

#[test]
fn crb_json_has_one_line_per_snr_and_bound() {
    let out = nfloc(&[
        "crb",
        "--snr-db",
        "-20",
        "-10",
        "0",
        "10",
        "--json",
        "--bound",
        "known-pilot,conditional,paper-style",
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let rows = json_lines(&out);
    assert_eq!(rows.len(), 12);
    let keys =
        ["snr_db", "bound", "peb_m", "peb_per_user_m", "peb_user_mean_m", "std_range_m", "std_angle_rad"];
    for r in &rows {
        for k in keys {
            assert!(r.get(k).is_some(), "missing {k} in {r}");
        }
        assert_eq!(r["peb_per_user_m"].as_array().unwrap().len(), 2);
    }
    // docs/model.md §7 reference: unit, -20 dB, KnownPilot ≈ 0.038 m, Conditional ≈ 34 m.
    let kp = rows[0]["peb_m"].as_f64().unwrap();
    let co = rows[1]["peb_m"].as_f64().unwrap();
    assert!((kp / 0.038 - 1.0).abs() < 0.1 && (co / 34.0 - 1.0).abs() < 0.1, "{kp} {co}");
    // PEB ∝ 1/sqrt(SNR): 10 dB apart is a factor sqrt(10).
    let kp10 = rows[3]["peb_m"].as_f64().unwrap();
    assert!((kp / kp10 - 10f64.sqrt()).abs() < 1e-9);
}

/// The four bounds of docs/model.md §11 as a list: one JSON line per (SNR, bound), ordered
/// known-pilot ≤ pilot-gain ≤ pilot-clock ≤ conditional at each SNR, at the §11 magnitudes
/// (ps-focus, −10 dB, total PEB, ±1 %); and the table prints the pilot rows aligned.
#[test]
fn crb_takes_the_pilot_bounds() {
    let list = "known-pilot,pilot-gain,pilot-clock,conditional";
    let out = nfloc(&["crb", "--bound", list, "--analog", "ps-focus", "--snr-db", "-10", "10", "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let rows = json_lines(&out);
    assert_eq!(rows.len(), 8);
    let names: Vec<&str> = rows[..4].iter().map(|r| r["bound"].as_str().unwrap()).collect();
    assert_eq!(names, ["known-pilot", "pilot-gain", "pilot-clock", "conditional"]);
    for snr in rows.chunks(4) {
        let p: Vec<f64> = snr.iter().map(|r| r["peb_m"].as_f64().unwrap()).collect();
        assert!(p.windows(2).all(|w| w[0] <= w[1]), "not ordered: {p:?}");
    }
    for (r, want) in rows[..4].iter().zip([1.95e-3, 1.99e-3, 1.26, 1.30]) {
        let got = r["peb_m"].as_f64().unwrap();
        assert!((got / want - 1.0).abs() <= 0.01, "{}: {got} m vs {want} m", r["bound"]);
    }
    let out = nfloc(&["crb", "--bound", list, "--analog", "ps-focus", "--snr-db", "-10", "10"]);
    let text = String::from_utf8(out.stdout).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 9, "{text}");
    assert!(lines.iter().all(|l| l.len() == lines[0].len()), "{text}");
    assert!(lines[0].contains("PEB[m]") && lines[2].contains("pilot-gain"), "{text}");
}

#[test]
fn human_table_is_aligned() {
    let out = nfloc(&["crb", "--analog", "ps-focus"]);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 3, "{text}");
    assert!(lines.iter().all(|l| l.len() == lines[0].len()), "{text}");
}

#[test]
fn print_config_round_trips_to_table_i() {
    let out = nfloc(&["crb", "--print-config"]);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert_eq!(Config::from_toml(&text, "stdout").unwrap(), Config::default());
    // A partial config keeps every other default.
    let p = tmp("partial.toml", "[signal]\nsnr_db = 3.0\n");
    let out = nfloc(&["crb", "--config", p.to_str().unwrap(), "--print-config"]);
    let c = Config::from_toml(&String::from_utf8(out.stdout).unwrap(), "x").unwrap();
    assert_eq!(c.signal.snr_db, 3.0);
    assert_eq!(c.array, Config::default().array);
}

fn assert_usage_error(out: &Output, needle: &str) {
    assert_eq!(out.status.code(), Some(2), "stderr: {}", String::from_utf8_lossy(&out.stderr));
    assert!(out.stdout.is_empty(), "partial output: {}", String::from_utf8_lossy(&out.stdout));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains(needle), "{needle:?} not in {err}");
}

#[test]
fn bad_configs_exit_2_naming_the_key() {
    let cases = [
        ("unknown.toml", "[array]\nelemnts = 3\n", "elemnts"),
        ("type.toml", "[array]\nelements = \"many\"\n", "elements"),
        ("range.toml", "[[users]]\nrange_m = -1.0\nangle_rad = 0.1\n", "user 0"),
        ("angle.toml", "[[users]]\nrange_m = 5.0\nangle_rad = 2.0\n", "angle"),
        ("divide.toml", "[hybrid]\nrf_chains = 3\n", "partition does not divide"),
        ("spacing.toml", "[array]\nspacing_m = -5e-4\n", "array.spacing_m"),
        ("snapshots.toml", "[signal]\nsnapshots = 0\n", "signal.snapshots"),
        ("delay.toml", "[hybrid]\nmax_delay_s = -1e-9\n", "hybrid.max_delay_s"),
        ("syntax.toml", "[array\n", "invalid config"),
        ("nan.toml", "[band]\ncarrier_hz = nan\n", "band.carrier_hz"),
    ];
    for (name, text, needle) in cases {
        let p = tmp(name, text);
        assert_usage_error(&nfloc(&["crb", "--config", p.to_str().unwrap()]), needle);
    }
    assert_usage_error(&nfloc(&["crb", "--config", "/nonexistent/x.toml"]), "cannot read config");
    assert_usage_error(&nfloc(&["crb", "--bound", "known-pilot,bogus"]), "bogus");
    assert_usage_error(&nfloc(&["crb", "--analog", "ps-focus", "--focus-user", "5"]), "--focus-user");
    assert_usage_error(&nfloc(&["crb", "--snr-db", "inf"]), "snr_db");
}

#[test]
fn analog_file_round_trip_and_mismatch_report() {
    let setup = Config::default().setup().unwrap();
    let a = preset(&setup, AnalogPreset::TtdFocus, 1, 1).unwrap();
    let mut f = AnalogFile::from_config(&a);
    f.metadata.insert("objective".into(), "ttd-focus".into());
    let p = tmp("analog.json", &serde_json::to_string(&f).unwrap());
    let from_file = nfloc(&["crb", "--analog-file", p.to_str().unwrap(), "--json"]);
    let from_preset = nfloc(&["crb", "--analog", "ttd-focus", "--focus-user", "1", "--json"]);
    assert!(from_file.status.success(), "{}", String::from_utf8_lossy(&from_file.stderr));
    assert_eq!(from_file.stdout, from_preset.stdout);
    // Every mismatch is reported at once.
    let mut bad = f.clone();
    bad.rf_chains = 4;
    bad.phases_rad.pop();
    bad.delays_s[0][0] = 1.0;
    let p = tmp("bad.json", &serde_json::to_string(&bad).unwrap());
    let out = nfloc(&["crb", "--analog-file", p.to_str().unwrap()]);
    assert_usage_error(&out, "rf_chains is 4");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("phases_rad length is 255") && err.contains("delays_s[0][0]"), "{err}");
}

#[test]
fn fully_digital_and_random_presets_run() {
    for a in ["fully-digital", "random", "ttd-focus", "unit", "ps-focus"] {
        let out = nfloc(&["crb", "--analog", a, "--json", "--seed", "3"]);
        assert!(out.status.success(), "{a}: {}", String::from_utf8_lossy(&out.stderr));
        for r in json_lines(&out) {
            assert!(r["peb_m"].as_f64().unwrap().is_finite());
        }
    }
    // The random preset is a function of the seed.
    let a = nfloc(&["crb", "--analog", "random", "--json", "--seed", "3"]).stdout;
    let b = nfloc(&["crb", "--analog", "random", "--json", "--seed", "3"]).stdout;
    let c = nfloc(&["crb", "--analog", "random", "--json", "--seed", "4"]).stdout;
    assert_eq!(a, b);
    assert_ne!(a, c);
}

#[test]
fn locate_json_reports_every_field_and_is_reproducible() {
    let args = ["locate", "--analog", "ps-focus", "--snr-db", "20", "--trials", "4", "--json", "--seed", "7"];
    let out = nfloc(&args);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let rows = json_lines(&out);
    assert_eq!(rows.len(), 1);
    for k in [
        "snr_db",
        "trials",
        "rmse_m",
        "rmse_per_user_m",
        "peb_conditional_m",
        "peb_known_pilot_m",
        "efficiency",
        "outlier_fraction",
        "seconds_per_trial",
    ] {
        assert!(rows[0].get(k).is_some(), "missing {k}");
    }
    let r = &rows[0];
    let eff = r["rmse_m"].as_f64().unwrap() / r["peb_conditional_m"].as_f64().unwrap();
    assert!((eff - r["efficiency"].as_f64().unwrap()).abs() < 1e-12);
    // Same seed, other thread count: the same numbers (timings aside).
    let mut args2 = args.to_vec();
    args2.extend(["--threads", "1"]);
    let again = json_lines(&nfloc(&args2));
    assert_eq!(again[0]["rmse_m"], r["rmse_m"]);
    assert_eq!(again[0]["rmse_per_user_m"], r["rmse_per_user_m"]);
}

#[test]
fn locate_rejects_bad_arguments() {
    assert_usage_error(&nfloc(&["locate", "--trials", "0"]), "--trials");
    assert_usage_error(&nfloc(&["locate", "--threads", "0"]), "--threads");
    let p = tmp("one.toml", "[[users]]\nrange_m = 5.0\nangle_rad = 0.1\n");
    let out =
        nfloc(&["locate", "--config", p.to_str().unwrap(), "--trials", "1", "--analog", "unit", "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let many: String = (0..8)
        .map(|k| format!("[[users]]\nrange_m = {}\nangle_rad = {}\n", 4.0 + k as f64, -0.7 + 0.2 * k as f64))
        .collect();
    let p = tmp("eight.toml", &many);
    let out = nfloc(&["locate", "--config", p.to_str().unwrap(), "--trials", "1"]);
    assert_usage_error(&out, "N_d");
}

#[test]
fn design_writes_an_analog_file_that_crb_reads_back() {
    let dir = std::env::temp_dir().join(format!("nfloc-cli-design-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out_file = dir.join("analog.json");
    let path = out_file.to_str().unwrap();
    let out = nfloc(&["design", "--objective", "paper", "--out", path, "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let meta = &json_lines(&out)[0];
    for k in ["objective", "scheme", "positions_used", "value", "values_per_round", "design_seconds"] {
        assert!(meta.get(k).is_some(), "missing {k}");
    }
    assert_eq!(meta["scheme"], "optimal");
    // The file holds exactly the fields plus metadata.
    let file: AnalogFile = serde_json::from_str(&std::fs::read_to_string(&out_file).unwrap()).unwrap();
    assert_eq!((file.rf_chains, file.ttds_per_chain, file.elements_per_ttd), (8, 16, 2));
    assert_eq!(file.phases_rad.len(), 256);
    assert_eq!(file.delays_s.len(), 8);
    // `crb --analog-file` reproduces the bounds recorded at design time (same SNR, same file).
    let crb = nfloc(&["crb", "--analog-file", path, "--json"]);
    assert!(crb.status.success());
    let rows = json_lines(&crb);
    let b = &meta["bounds_at_true_positions"];
    assert_eq!(rows[0]["peb_m"], b["peb_known_pilot_m"]);
    assert_eq!(rows[1]["peb_m"], b["peb_conditional_m"]);
    // A PS-only design at explicit positions: no delays.
    let out = nfloc(&["design", "--at", "4,6.9;5.6,5.6", "--t-max", "0", "--out", path]);
    assert!(out.status.success());
    let file: AnalogFile = serde_json::from_str(&std::fs::read_to_string(&out_file).unwrap()).unwrap();
    assert!(file.delays_s.iter().flatten().all(|&t| t == 0.0));
    // Bad arguments exit 2 with a message naming the option.
    assert_usage_error(&nfloc(&["design", "--objective", "best", "--out", path]), "--objective");
    assert_usage_error(&nfloc(&["design", "--at", "4,6.9", "--out", path]), "--at");
    assert_usage_error(&nfloc(&["design", "--at", "-1,0;4,4", "--out", path]), "--at");
    assert_usage_error(&nfloc(&["design", "--t-max", "1e-8", "--out", path]), "--t-max");
    assert_usage_error(&nfloc(&["design", "--perturb-sigma", "-1", "--out", path]), "sigma");
    let robust = ["design", "--objective", "robust-peb-conditional", "--out", path];
    assert_usage_error(&nfloc(&[&robust[..], &["--prior-sigma", "-1"]].concat()), "sigma");
    assert_usage_error(&nfloc(&robust), "--prior-sigma");
    assert_usage_error(
        &nfloc(&[&robust[..], &["--prior-sigma", "0.5", "--prior-samples", "2"]].concat()),
        "samples",
    );
    assert_usage_error(&nfloc(&["design", "--prior-sigma", "0.5", "--out", path]), "--perturb-sigma");
    assert_usage_error(&nfloc(&["design", "--ttd-update", "fast", "--out", path]), "--ttd-update");
    let bad_dir = dir.join("no/such/dir/a.json");
    let out = nfloc(&["design", "--out", bad_dir.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("cannot write"));
}

/// `nfloc design --perturb-sigma` (one perturbed draw, the `prior(σ)` scheme): the record's `positions_used` moves away from the true positions
/// (by a plausible multiple of σ), the same seed reproduces the design exactly, another seed moves
/// the positions elsewhere, and σ = 0 designs at the true positions as without the flag.
/// A bound that does not exist at the true positions (two users at one position: no
/// Conditional PEB) is printed `n/a`, without a unit; the one that exists keeps its metres.
#[test]
fn design_prints_a_missing_bound_as_n_a_without_a_unit() {
    let p = tmp(
        "same-users.toml",
        "[[users]]\nrange_m = 6.0\nangle_rad = 0.3\n[[users]]\nrange_m = 6.0\nangle_rad = 0.3\n",
    );
    let out_file = std::env::temp_dir().join(format!("nfloc-cli-na-{}.json", std::process::id()));
    let out = nfloc(&[
        "design",
        "--config",
        p.to_str().unwrap(),
        "--objective",
        "peb-known",
        "--at",
        "4,1;5,-1",
        "--out",
        out_file.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8(out.stdout).unwrap();
    let line = text.lines().find(|l| l.starts_with("at the true positions")).unwrap();
    assert!(line.contains("Conditional PEB n/a (total)"), "{line}");
    assert!(line.contains("KnownPilot PEB ") && line.contains(" m, Conditional"), "{line}");
}

#[test]
fn prior_sigma_moves_the_assumed_positions_reproducibly() {
    let dir = std::env::temp_dir().join(format!("nfloc-cli-prior-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let design = |name: &str, extra: &[&str]| {
        let p = dir.join(name);
        let mut a = vec!["design", "--max-rounds", "3", "--json", "--out", p.to_str().unwrap()];
        a.extend(extra);
        let out = nfloc(&a);
        assert!(out.status.success(), "{extra:?}: {}", String::from_utf8_lossy(&out.stderr));
        let meta = json_lines(&out).remove(0);
        let f: AnalogFile = serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap();
        let pos: Vec<[f64; 2]> = meta["positions_used"]
            .as_array()
            .unwrap()
            .iter()
            .map(|u| [u["x_m"].as_f64().unwrap(), u["y_m"].as_f64().unwrap()])
            .collect();
        assert_eq!(pos.len(), 2, "{meta}");
        (meta, f, pos)
    };
    let truth: Vec<[f64; 2]> = Config::default()
        .setup()
        .unwrap()
        .scenario
        .users()
        .iter()
        .map(|u| {
            let c = u.to_cartesian();
            [c.x_m, c.y_m]
        })
        .collect();
    let dist = |a: &[f64; 2], b: &[f64; 2]| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt();
    let (plain_meta, plain, plain_pos) = design("plain.json", &[]);
    assert_eq!(plain_meta["scheme"], "optimal");
    for (p, t) in plain_pos.iter().zip(&truth) {
        assert!(dist(p, t) < 1e-12, "no flag: designed at {p:?}, not at the true {t:?}");
    }
    let (meta_a, a, pos_a) = design("a.json", &["--perturb-sigma", "0.5", "--seed", "7"]);
    let (_, b, pos_b) = design("b.json", &["--perturb-sigma", "0.5", "--seed", "7"]);
    let (_, c, pos_c) = design("c.json", &["--perturb-sigma", "0.5", "--seed", "8"]);
    assert_eq!(meta_a["scheme"], "prior");
    assert_eq!(meta_a["perturb_sigma_m"], 0.5);
    // The flag moves every assumed position; a 2-D Gaussian of σ = 0.5 m moves it by more than
    // 1 mm with probability 1 − 2·10⁻⁶ and by less than 5σ with probability 1 − 4·10⁻⁶.
    for (p, t) in pos_a.iter().zip(&truth) {
        let e = dist(p, t);
        assert!(e > 1e-3 && e < 2.5, "sigma 0.5: moved by {e} m");
    }
    assert_ne!(a.phases_rad, plain.phases_rad, "the prior design equals the design at the truth");
    // Same seed: the same positions and the same bits; another seed: other positions.
    assert_eq!(pos_a, pos_b);
    assert_eq!((&a.phases_rad, &a.delays_s), (&b.phases_rad, &b.delays_s));
    for (p, q) in pos_a.iter().zip(&pos_c) {
        assert!(dist(p, q) > 1e-6, "seeds 7 and 8 drew the same position {p:?}");
    }
    assert_ne!(a.phases_rad, c.phases_rad);
    // σ = 0: the true positions (up to the polar → Cartesian → polar round trip) and the design
    // without the flag.
    let (_, z, pos_z) = design("zero.json", &["--perturb-sigma", "0", "--seed", "7"]);
    for (p, t) in pos_z.iter().zip(&truth) {
        assert!(dist(p, t) < 1e-12, "sigma 0: designed at {p:?}, not at the true {t:?}");
    }
    // |e^{jx} − e^{jy}| = 2|sin((x − y)/2)|: insensitive to a 2π wrap.
    for (n, (x, y)) in z.phases_rad.iter().zip(&plain.phases_rad).enumerate() {
        let gap = 2.0 * (0.5 * (x - y)).sin().abs();
        assert!(gap < 1e-6, "sigma 0 vs no flag: phase {n} differs by {gap} rad");
    }
}

/// `nfloc locate` prints the same bytes on 1, 2 and 3 threads (wall times blanked) over 64
/// trials: enough that rayon really splits the batch (`with_min_len(4)`: up to 16 jobs; the split
/// itself is proven in ap-mle's `tests/threads.rs`). A cheap 64-element scenario keeps it fast.
#[test]
fn locate_prints_the_same_bytes_on_1_2_and_3_threads() {
    let cfg = tmp(
        "threads.toml",
        "[array]\nelements = 64\n[band]\nsubcarriers = 4\n[hybrid]\nrf_chains = 8\nttds_per_chain = 4\n\
         [signal]\nsnapshots = 16\n[[users]]\nrange_m = 0.8\nangle_rad = 0.3\n[[users]]\nrange_m = 1.2\nangle_rad = -0.4\n",
    );
    let run = |threads: &str| {
        let out = nfloc(&[
            "locate",
            "--config",
            cfg.to_str().unwrap(),
            "--analog",
            "random",
            "--snr-db",
            "10",
            "20",
            "--trials",
            "64",
            "--json",
            "--threads",
            threads,
        ]);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        json_lines(&out)
            .into_iter()
            .map(|mut r| {
                r["seconds_per_trial"] = serde_json::Value::Null;
                r.to_string()
            })
            .collect::<Vec<_>>()
    };
    let one = run("1");
    assert_eq!(one.len(), 2);
    for row in &one {
        let v: serde_json::Value = serde_json::from_str(row).unwrap();
        assert!(v["rmse_m"].as_f64().is_some_and(f64::is_finite), "no RMSE in {row}");
        assert_eq!(v["trials"], 64);
    }
    for t in ["2", "3"] {
        assert_eq!(run(t), one, "--threads {t} differs from --threads 1");
    }
}

/// Quantised hardware (docs/model.md §12) end to end: `nfloc design` on a 2-bit, 10 ps scenario
/// writes a file on the grid that `crb --analog-file` accepts and reproduces; `--round-only` gives
/// the rounded baseline, which the grid-aware design does not do worse than; a continuous design's
/// file is refused by the quantised scenario, naming the first off-grid entry; and a continuous
/// scenario's design carries no quantisation record.
#[test]
fn quantised_design_lies_on_the_grid_and_beats_rounding() {
    let dir = std::env::temp_dir().join(format!("nfloc-cli-quant-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let q = tmp("quant.toml", "[hybrid]\nphase_bits = 2\nttd_step_s = 1e-11\n");
    let q = q.to_str().unwrap();
    let (grid, round, cont) = (dir.join("grid.json"), dir.join("round.json"), dir.join("cont.json"));
    let (grid, round, cont) = (grid.to_str().unwrap(), round.to_str().unwrap(), cont.to_str().unwrap());
    let run = |extra: &[&str], out: &str| {
        let mut a = vec!["design", "--objective", "paper", "--config", q, "--out", out, "--json"];
        a.extend_from_slice(extra);
        let o = nfloc(&a);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        json_lines(&o).remove(0)
    };
    let g = run(&[], grid);
    let r = run(&["--round-only"], round);
    assert_eq!(g["quantisation"]["method"], "grid-aware");
    assert_eq!(r["quantisation"]["method"], "round-only");
    assert_eq!(g["quantisation"]["phase_bits"], 2);
    // The same continuous design underneath, so the same baseline.
    assert_eq!(g["quantisation"]["rounded_value"], r["quantisation"]["rounded_value"]);
    assert_eq!(r["value"], r["quantisation"]["rounded_value"]);
    let (vg, vr) = (g["value"].as_f64().unwrap(), r["value"].as_f64().unwrap());
    assert!(vg >= vr && vr > 0.0, "paper objective is maximised: grid {vg}, rounded {vr}");
    for (meta, path) in [(&g, grid), (&r, round)] {
        let crb = nfloc(&["crb", "--config", q, "--analog-file", path, "--json"]);
        assert!(crb.status.success(), "{}", String::from_utf8_lossy(&crb.stderr));
        let rows = json_lines(&crb);
        assert_eq!(rows[1]["peb_m"], meta["bounds_at_true_positions"]["peb_conditional_m"]);
    }
    let c = nfloc(&["design", "--objective", "paper", "--out", cont, "--json"]);
    assert!(c.status.success());
    assert!(json_lines(&c)[0].get("quantisation").is_none());
    let off = nfloc(&["crb", "--config", q, "--analog-file", cont]);
    assert_usage_error(&off, "not on the 2-bit grid");
    // The human summary states the three values with units.
    let o = nfloc(&["design", "--objective", "paper", "--config", q, "--out", grid]);
    let text = String::from_utf8(o.stdout).unwrap();
    assert!(text.contains("on the grid (2-bit phases, delay step 1.00e-11 s): continuous"), "{text}");
}

// ---------------------------------------------------------------------------------------------
// Planar arrays (docs/model.md §10)

/// The vendored example configuration `examples/configs/NAME`.
fn example_config(name: &str) -> String {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../examples/configs")
        .join(name)
        .display()
        .to_string()
}

/// `--print-config` shows the planar keys with their defaults (rows = 1, row_spacing_m =
/// spacing_m, elevation_rad = 0), and an explicit planar file round-trips.
#[test]
fn print_config_shows_the_planar_keys_with_their_defaults() {
    let out = nfloc(&["crb", "--print-config"]);
    let text = String::from_utf8(out.stdout).unwrap();
    let lines: Vec<&str> = text.lines().map(str::trim).collect();
    assert!(lines.contains(&"rows = 1") && lines.contains(&"row_spacing_m = 0.0005"), "{text}");
    assert_eq!(lines.iter().filter(|l| **l == "elevation_rad = 0.0").count(), 2, "{text}");
    // row_spacing_m follows spacing_m when it is not given.
    let p = tmp("spacing.toml", "[array]\nspacing_m = 1e-3\n");
    let out = nfloc(&["crb", "--config", p.to_str().unwrap(), "--print-config"]);
    let c = Config::from_toml(&String::from_utf8(out.stdout).unwrap(), "x").unwrap();
    assert_eq!((c.array.spacing_m, c.array.row_spacing_m, c.array.rows), (1e-3, 1e-3, 1));
    let ura_c = example_config("ura-c.toml");
    let out = nfloc(&["crb", "--config", &ura_c, "--print-config"]);
    let c = Config::from_toml(&String::from_utf8(out.stdout).unwrap(), "x").unwrap();
    assert_eq!(c, Config::from_file(std::path::Path::new(&ura_c)).unwrap());
    assert_eq!((c.array.elements, c.array.rows, c.users[1].elevation_rad), (128, 8, -0.1));
}

/// `nfloc crb` on URA-C (the vendored example): both bounds with three parameters per user, the
/// JSON lines with `std_elevation_rad`, the numbers of the library's planar bound bit for bit,
/// and docs/model.md §10's magnitudes (ps-focus on user 0, −10 dB, total PEB: KnownPilot 0.022 m,
/// Conditional 0.84 m, given to two digits by an independent implementation: ±10 %, as the xtask
/// row "planar URA-C ps-focus" checks the library).
#[test]
fn crb_on_ura_c_has_three_parameters_per_user() {
    let ura_c = example_config("ura-c.toml");
    let out = nfloc(&["crb", "--config", &ura_c, "--analog", "ps-focus", "--snr-db", "-10", "10", "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let rows = json_lines(&out);
    assert_eq!(rows.len(), 4);
    let keys = [
        "snr_db",
        "bound",
        "peb_m",
        "peb_per_user_m",
        "peb_user_mean_m",
        "std_range_m",
        "std_angle_rad",
        "std_elevation_rad",
    ];
    for r in &rows {
        let got: Vec<&str> = r.as_object().unwrap().keys().map(String::as_str).collect();
        assert_eq!(got, keys, "{r}");
        assert_eq!(r["std_elevation_rad"].as_array().unwrap().len(), 2);
    }
    for (r, want) in rows[..2].iter().zip([0.022, 0.84]) {
        let got = r["peb_m"].as_f64().unwrap();
        assert!((got / want - 1.0).abs() <= 0.10, "{}: {got} m vs {want} m", r["bound"]);
    }
    // The library's bound on the same scenario, to the bit (JSON round-trips every f64).
    use nfloc::fim_crb::{Bound, planar_expected_fim};
    use nfloc::hybrid_array::{Combiner, Partition, planar::ps_focus_planar};
    let sc = nfloc::nf_channel::PlanarScenario::ura_c();
    let part = Partition::new(1024, 16, 8).unwrap();
    let a = ps_focus_planar(sc.ura(), sc.band(), part, 5e-9, sc.users()[0]).unwrap();
    let q = Combiner::new(&a, sc.band());
    for (r, bound) in rows[..2].iter().zip([Bound::KnownPilot, Bound::Conditional]) {
        let p = planar_expected_fim(&sc, &q, bound).unwrap().peb().unwrap();
        assert_eq!(r["peb_m"].as_f64(), Some(p.total_m));
        assert_eq!(r["std_elevation_rad"][1].as_f64(), Some(p.std_elevation_rad.as_ref().unwrap()[1]));
        assert_eq!(r["std_angle_rad"][0].as_f64(), Some(p.std_azimuth_rad[0]));
    }
    // 20 dB more SNR: every bound a factor 10 smaller.
    for (lo, hi) in rows[..2].iter().zip(&rows[2..]) {
        let ratio = lo["peb_m"].as_f64().unwrap() / hi["peb_m"].as_f64().unwrap();
        assert!((ratio - 10.0).abs() < 1e-9, "{ratio}");
    }
    // The table: aligned, with the elevation column and its unit.
    let out = nfloc(&["crb", "--config", &ura_c, "--analog", "ps-focus"]);
    let text = String::from_utf8(out.stdout).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 3, "{text}");
    assert!(lines.iter().all(|l| l.len() == lines[0].len()), "{text}");
    assert!(lines[0].contains("std_ph0[rad]") && lines[0].contains("std_ph1[rad]"), "{text}");
    // An analog file of the planar array gives the preset's numbers.
    let f = AnalogFile::from_config(&a);
    let p = tmp("ura-c-analog.json", &serde_json::to_string(&f).unwrap());
    let from_file = nfloc(&["crb", "--config", &ura_c, "--analog-file", p.to_str().unwrap(), "--json"]);
    let from_preset = nfloc(&["crb", "--config", &ura_c, "--analog", "ps-focus", "--json"]);
    assert!(from_file.status.success(), "{}", String::from_utf8_lossy(&from_file.stderr));
    assert_eq!(from_file.stdout, from_preset.stdout);
}

/// A configuration that spells out `rows = 1`, a row spacing and zero elevations gives the same
/// bytes as Table I's defaults: `crb` (text and JSON, every bound), `map` and `locate` (its JSON
/// without the timing field).
#[test]
fn explicit_one_row_config_is_byte_identical_to_the_linear_one() {
    let explicit = tmp(
        "one-row.toml",
        "[array]\nrows = 1\nrow_spacing_m = 0.003\n\
         [[users]]\nrange_m = 8.0\nangle_rad = 1.0471975511965979\nelevation_rad = 0.0\n\
         [[users]]\nrange_m = 8.0\nangle_rad = 0.7853981633974483\nelevation_rad = -0.0\n",
    );
    let e = explicit.to_str().unwrap();
    let bounds = "known-pilot,pilot-gain,pilot-clock,conditional,paper-style";
    for extra in [&["--json"][..], &[]] {
        let mut a = vec!["crb", "--bound", bounds, "--analog", "ps-focus", "--snr-db", "-10", "5"];
        a.extend(extra);
        let plain = nfloc(&a);
        a.extend(["--config", e]);
        let spelled = nfloc(&a);
        assert!(plain.status.success() && spelled.status.success());
        assert_eq!(plain.stdout, spelled.stdout);
    }
    let m = ["map", "--x-m", "2", "5", "--y-m", "1", "3", "--analog", "ttd-focus", "--json"];
    let (plain, spelled) = (nfloc(&m), nfloc(&[&m[..], &["--config", e]].concat()));
    assert!(plain.status.success());
    assert_eq!(plain.stdout, spelled.stdout);
    let l = ["locate", "--trials", "2", "--snr-db", "10", "--json", "--threads", "1"];
    let strip = |o: &Output| {
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        json_lines(o)
            .into_iter()
            .map(|mut v| {
                v.as_object_mut().unwrap().remove("seconds_per_trial").unwrap();
                v
            })
            .collect::<Vec<_>>()
    };
    assert_eq!(strip(&nfloc(&l)), strip(&nfloc(&[&l[..], &["--config", e]].concat())));
}

/// `nfloc design` on URA-C (the vendored planar example, docs/model.md §10): a Conditional-PEB
/// design with three parameters per user improves the Conditional PEB over ps-focus on user 0
/// (0.84 m at −10 dB; one round already reaches about 0.2 m, fully digital is 0.13 m), reports
/// the 3-D PEBs of the library's planar bound for its own analog file bit for bit, and the text
/// summary has the per-user line. One round keeps the debug-build test short.
#[test]
fn design_on_ura_c_improves_on_ps_focus() {
    let ura_c = example_config("ura-c.toml");
    let dir = std::env::temp_dir().join(format!("nfloc-cli-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let f = dir.join("ura-c-design.json");
    let out = nfloc(&[
        "design",
        "--config",
        &ura_c,
        "--objective",
        "peb-conditional",
        "--max-rounds",
        "1",
        "--json",
        "--out",
        f.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let m = &json_lines(&out)[0];
    assert_eq!(m["array"]["params_per_user"], 3);
    assert_eq!(m["positions_used"][1]["elevation_rad"].as_f64(), Some(-0.1));
    let b = &m["bounds_at_true_positions"];
    let designed = b["peb_conditional_m"].as_f64().unwrap();
    let focus = nfloc(&["crb", "--config", &ura_c, "--analog", "ps-focus", "--json"]);
    let focus = json_lines(&focus)[1]["peb_m"].as_f64().unwrap();
    assert!(designed < 0.5 * focus, "designed {designed} m vs ps-focus {focus} m");
    // At the true positions the objective is the Conditional PEB itself.
    assert!((m["value"].as_f64().unwrap() / designed - 1.0).abs() < 1e-12);
    // The file's own bounds through `nfloc crb --analog-file`, to the bit.
    let crb = nfloc(&["crb", "--config", &ura_c, "--analog-file", f.to_str().unwrap(), "--json"]);
    assert!(crb.status.success(), "{}", String::from_utf8_lossy(&crb.stderr));
    let rows = json_lines(&crb);
    assert_eq!(rows[1]["peb_m"].as_f64(), Some(designed));
    assert_eq!(rows[0]["peb_m"], b["peb_known_pilot_m"]);
    for k in 0..2 {
        let u = &b["per_user"][k];
        assert_eq!(rows[1]["peb_per_user_m"][k], u["peb_conditional_m"]);
        assert_eq!(rows[1]["std_elevation_rad"][k], u["std_elevation_conditional_rad"]);
        assert_eq!(rows[0]["std_elevation_rad"][k], u["std_elevation_known_pilot_rad"]);
    }
    // The text summary, at explicit X,Y,Z positions (the true ones): the per-user 3-D line.
    let at = (0..2)
        .map(|k| {
            let p = &m["positions_used"][k];
            format!("{},{},{}", p["x_m"], p["y_m"], p["z_m"])
        })
        .collect::<Vec<_>>()
        .join(";");
    let out = nfloc(&[
        "design",
        "--config",
        &ura_c,
        "--at",
        &at,
        "--objective",
        "trace-known",
        "--max-rounds",
        "1",
        "--out",
        dir.join("ura-c-at.json").to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("(at)") && text.contains("per user, Conditional 3-D PEB: user 0 "), "{text}");
}

/// A robust design on URA-C (docs/design.md "Robust objectives on planar arrays"): the expected
/// Conditional FIM's PEB over an isotropic 3-D prior of σ = 5 cm, four samples and one round (a
/// short debug-build test); the record names the scheme and the prior and the objective
/// improves. With σ = 0 the prior is the true positions and the robust value is the 3-D
/// Conditional PEB at them, which the record reports through fim-crb's planar bound (an
/// independent code path; 1e-9 relative: the Cartesian `tr (JᵀFJ)⁻¹` and the polar form round
/// differently, docs/design.md).
#[test]
fn robust_design_on_ura_c() {
    let ura_c = example_config("ura-c.toml");
    let dir = std::env::temp_dir().join(format!("nfloc-cli-robust-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let f = dir.join("ura-c-robust.json");
    let out = nfloc(&[
        "design",
        "--config",
        &ura_c,
        "--objective",
        "robust-peb-conditional",
        "--prior-sigma",
        "0.05",
        "--prior-samples",
        "4",
        "--max-rounds",
        "1",
        "--json",
        "--out",
        f.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let m = &json_lines(&out)[0];
    assert_eq!(m["scheme"], "robust");
    assert_eq!(m["objective"], "robust-peb-conditional");
    assert_eq!(m["prior_sigma_m"].as_f64(), Some(0.05));
    assert_eq!(m["prior_samples"].as_u64(), Some(4));
    assert_eq!(m["array"]["params_per_user"], 3);
    let v = m["values_per_round"].as_array().unwrap();
    let (first, last) = (v[0].as_f64().unwrap(), v[v.len() - 1].as_f64().unwrap());
    assert!(last.is_finite() && last > 0.0 && last < first, "{first} m -> {last} m");
    let point = nfloc(&[
        "design",
        "--config",
        &ura_c,
        "--objective",
        "robust-peb-conditional",
        "--prior-sigma",
        "0",
        "--max-rounds",
        "1",
        "--json",
        "--out",
        dir.join("ura-c-robust0.json").to_str().unwrap(),
    ]);
    assert!(point.status.success(), "{}", String::from_utf8_lossy(&point.stderr));
    let m = &json_lines(&point)[0];
    let value = m["value"].as_f64().unwrap();
    let at_truth = m["bounds_at_true_positions"]["peb_conditional_m"].as_f64().unwrap();
    assert!((value / at_truth - 1.0).abs() < 1e-9, "{value} m vs {at_truth} m");
}

/// `nfloc design --perturb-sigma` on URA-C: one seeded 3-D perturbation of the assumed positions
/// (the `prior(σ)` scheme), recorded in `positions_used` and reproducible for a seed.
#[test]
fn perturbed_design_on_ura_c_moves_in_3d() {
    let ura_c = example_config("ura-c.toml");
    let dir = std::env::temp_dir().join(format!("nfloc-cli-perturb3-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let run = |name: &str| {
        let out = nfloc(&[
            "design",
            "--config",
            &ura_c,
            "--perturb-sigma",
            "0.05",
            "--seed",
            "7",
            "--max-rounds",
            "1",
            "--json",
            "--out",
            dir.join(name).to_str().unwrap(),
        ]);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        json_lines(&out)[0].clone()
    };
    let (a, b) = (run("p-a.json"), run("p-b.json"));
    assert_eq!(a["scheme"], "prior");
    assert_eq!(a["perturb_sigma_m"].as_f64(), Some(0.05));
    assert_eq!(a["positions_used"], b["positions_used"]);
    // The true positions: (4 m, π/3, 0.1 rad) and (4 m, π/4, −0.1 rad).
    let truth = [(4.0f64, std::f64::consts::FRAC_PI_3, 0.1f64), (4.0, std::f64::consts::FRAC_PI_4, -0.1)];
    for (k, (d, th, ph)) in truth.iter().enumerate() {
        let p = &a["positions_used"][k];
        let t = [d * ph.cos() * th.cos(), d * ph.cos() * th.sin(), d * ph.sin()];
        for (key, want) in ["x_m", "y_m", "z_m"].iter().zip(t) {
            let e = p[*key].as_f64().unwrap() - want;
            assert!(e != 0.0 && e.abs() < 0.5, "user {k} {key}: moved by {e} m (sigma 5 cm)");
        }
    }
}

/// A planar design on 3-bit phase shifters (docs/model.md §10, §12): the `quantisation` record
/// of the linear design, the grid design never worse than the rounded one (the coordinate
/// ascent starts from it and only accepts improvements), every phase on the 3-bit grid, and the
/// reported Conditional PEB that of the file through `nfloc crb --analog-file`, to the bit.
#[test]
fn planar_design_on_quantised_phases() {
    let cfg = tmp(
        "planar-q.toml",
        "[array]\nelements = 32\nrows = 4\n[hybrid]\nrf_chains = 8\nttds_per_chain = 4\nphase_bits = 3\n\
         [[users]]\nrange_m = 0.5\nangle_rad = 0.5\nelevation_rad = 0.1\n",
    );
    let f = cfg.with_file_name("planar-q-design.json");
    let out = nfloc(&[
        "design",
        "--config",
        cfg.to_str().unwrap(),
        "--objective",
        "peb-conditional",
        "--max-rounds",
        "2",
        "--json",
        "--out",
        f.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let m = &json_lines(&out)[0];
    let q = &m["quantisation"];
    assert_eq!(q["phase_bits"], 3);
    let (grid, rounded) = (q["grid_value"].as_f64().unwrap(), q["rounded_value"].as_f64().unwrap());
    assert!(grid <= rounded, "grid {grid} m vs rounded {rounded} m");
    assert_eq!(m["value"].as_f64(), Some(grid));
    let file: AnalogFile = serde_json::from_str(&std::fs::read_to_string(&f).unwrap()).unwrap();
    let step = std::f64::consts::TAU / 8.0;
    for p in &file.phases_rad {
        let k = p / step;
        assert!((k - k.round()).abs() < 1e-9, "phase {p} rad is not on the 3-bit grid");
    }
    let crb =
        nfloc(&["crb", "--config", cfg.to_str().unwrap(), "--analog-file", f.to_str().unwrap(), "--json"]);
    assert!(crb.status.success(), "{}", String::from_utf8_lossy(&crb.stderr));
    let rows = json_lines(&crb);
    assert_eq!(rows[1]["bound"], "conditional");
    assert_eq!(rows[1]["peb_m"], m["bounds_at_true_positions"]["peb_conditional_m"]);
}

/// `nfloc locate` on the planar URA-C (docs/model.md §10): 3-D RMSE against the 3-D bounds, the
/// per-coordinate RMSEs beside the Conditional standard deviations with the elevation's, the
/// same numbers on one thread, and the text table with the linear columns.
#[test]
fn locate_on_a_planar_config_reports_3d_errors_and_the_elevation() {
    let cfg = example_config("ura-c.toml");
    let cfg = cfg.as_str();
    let args =
        ["locate", "--config", cfg, "--analog", "ps-focus", "--snr-db", "30", "--trials", "2", "--json"];
    let out = nfloc(&args);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let rows = json_lines(&out);
    assert_eq!(rows.len(), 1);
    let r = &rows[0];
    for k in [
        "rmse_m",
        "peb_conditional_m",
        "peb_known_pilot_m",
        "peb_conditional_per_user_m",
        "rmse_range_m",
        "rmse_azimuth_rad",
        "rmse_elevation_rad",
        "std_range_m",
        "std_azimuth_rad",
        "std_elevation_rad",
        "bias_xyz_m",
    ] {
        assert!(r.get(k).is_some(), "missing {k}");
    }
    assert_eq!(r["std_elevation_rad"].as_array().unwrap().len(), 2);
    assert_eq!(r["bias_xyz_m"][0].as_array().unwrap().len(), 3);
    let eff = r["rmse_m"].as_f64().unwrap() / r["peb_conditional_m"].as_f64().unwrap();
    assert!((eff - r["efficiency"].as_f64().unwrap()).abs() < 1e-12);
    // The 3-D Conditional PEB at 30 dB (`nfloc crb --config ura-c.toml --analog ps-focus
    // --snr-db 30`): 5.137e-3 m user-averaged.
    assert!((r["peb_conditional_m"].as_f64().unwrap() - 5.137e-3).abs() < 1e-6);
    let mut one = args.to_vec();
    one.extend(["--threads", "1"]);
    let again = json_lines(&nfloc(&one));
    assert_eq!(again[0]["rmse_m"], r["rmse_m"]);
    assert_eq!(again[0]["rmse_elevation_rad"], r["rmse_elevation_rad"]);
    let text = nfloc(&args[..args.len() - 1]);
    assert!(text.status.success());
    let t = String::from_utf8_lossy(&text.stdout);
    assert!(t.starts_with(" SNR[dB]  trials      RMSE[m]"), "{t}");
    assert_eq!(t.lines().count(), 2);
}

#[test]
fn map_on_a_planar_config_maps_a_plane() {
    let cfg = concat!(env!("CARGO_MANIFEST_DIR"), "/../../examples/configs/ura-c.toml");
    let xy = nfloc(&[
        "map", "--config", cfg, "--x-m", "2", "4", "--y-m", "0.5", "1", "3", "--z-m", "0.2", "--json",
    ]);
    assert!(xy.status.success(), "{}", String::from_utf8_lossy(&xy.stderr));
    let yz = nfloc(&[
        "map", "--config", cfg, "--plane", "yz", "--x-m", "4", "--y-m", "0.5", "3", "--z-m", "-0.1", "0.2",
        "--json",
    ]);
    assert!(yz.status.success(), "{}", String::from_utf8_lossy(&yz.stderr));
    let (xy, yz) = (&json_lines(&xy)[0], &json_lines(&yz)[0]);
    assert_eq!((xy["plane"].as_str(), yz["plane"].as_str()), (Some("xy"), Some("yz")));
    assert_eq!((xy["z_m"].as_f64(), yz["x_m"].as_f64()), (Some(0.2), Some(4.0)));
    // One row per v: y on the x–y plane, z on the y–z plane.
    let rows = |v: &serde_json::Value| -> Vec<Vec<f64>> {
        v["peb_m"]
            .as_array()
            .unwrap()
            .iter()
            .map(|r| r.as_array().unwrap().iter().map(|c| c.as_f64().unwrap()).collect())
            .collect()
    };
    let (a, b) = (rows(xy), rows(yz));
    assert_eq!((a.len(), a[0].len(), b.len(), b[0].len()), (3, 2, 2, 2));
    // The point (4, 0.5, 0.2) lies on both planes: the same bits.
    assert_eq!(a[0][1], b[1][0]);
    // (4, 3, 0.2) too.
    assert_eq!(a[2][1], b[1][1]);
    assert!(a.iter().flatten().chain(b.iter().flatten()).all(|p| p.is_finite() && *p > 0.0));
    // The text form: a header and one line per point, with z.
    let text = nfloc(&["map", "--config", cfg, "--x-m", "2", "4", "--y-m", "0.5", "--z-m", "0.2"]);
    let text = String::from_utf8(text.stdout).unwrap();
    assert_eq!(text.lines().count(), 3, "{text}");
    assert!(text.lines().next().unwrap().contains("z[m]"), "{text}");
}
