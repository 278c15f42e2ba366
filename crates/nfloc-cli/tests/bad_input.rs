//! Every class of bad input the `nfloc` binary can be given, with its exit status (2: usage
//! error, 1: runtime failure; README, "Exit codes and errors") and a word its message must hold.
//! On every error stdout is empty and nothing panics. `cargo test -p nfloc-cli --test bad_input --
//! --nocapture` prints the table as markdown.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use nfloc::Config;
use nfloc::analog::{AnalogPreset, preset};

/// One class of bad input.
struct Case {
    class: &'static str,
    args: Vec<String>,
    env: Vec<(&'static str, &'static str)>,
    code: i32,
    word: &'static str,
}

/// A fresh directory for this test process.
fn scratch() -> PathBuf {
    let d = std::env::temp_dir().join(format!("nfloc-bad-input-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn write(dir: &Path, name: &str, text: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.display().to_string()
}

fn nfloc(args: &[String], env: &[(&str, &str)]) -> std::process::Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_nfloc"));
    c.args(args).env_remove("NFLOC_MAX_MEMORY_GIB").env_remove("NFLOC_MAX_WORK");
    for (k, v) in env {
        c.env(k, v);
    }
    c.output().expect("run nfloc")
}

fn args(a: &[&str]) -> Vec<String> {
    a.iter().map(|s| s.to_string()).collect()
}

/// The Table I unit analog file as JSON, to be broken one way at a time.
fn analog_json() -> serde_json::Value {
    let setup = Config::default().setup().unwrap();
    let a = preset(&setup, AnalogPreset::Unit, 0, 1).unwrap();
    serde_json::to_value(nfloc::analog::AnalogFile::from_config(&a)).unwrap()
}

#[test]
fn every_class_of_bad_input_has_its_exit_code_and_message() {
    let dir = scratch();
    let d = |name: &str| dir.join(name).display().to_string();
    let mut cases: Vec<Case> = Vec::new();
    let mut env_cases: Vec<Case> = Vec::new();
    let mut add = |class: &'static str, a: Vec<String>, code: i32, word: &'static str| {
        cases.push(Case { class, args: a, env: Vec::new(), code, word });
    };

    // --- configuration files: every key out of range, wrong type, unknown or duplicate ---
    let configs: &[(&str, &str, &str)] = &[
        ("array.elements = 0", "[array]\nelements = 0\n", "array.elements"),
        ("array.elements negative (wrong type)", "[array]\nelements = -3\n", "elements"),
        ("array.elements a string (wrong type)", "[array]\nelements = \"many\"\n", "elements"),
        ("array.spacing_m negative", "[array]\nspacing_m = -5e-4\n", "array.spacing_m"),
        ("array.spacing_m NaN", "[array]\nspacing_m = nan\n", "array.spacing_m"),
        ("band.carrier_hz = 0", "[band]\ncarrier_hz = 0.0\n", "band.carrier_hz"),
        ("band.carrier_hz NaN", "[band]\ncarrier_hz = nan\n", "band.carrier_hz"),
        ("band.bandwidth_hz negative", "[band]\nbandwidth_hz = -1.0\n", "band.bandwidth_hz must be >= 0"),
        (
            "band.bandwidth_hz wider than the carrier",
            "[band]\nbandwidth_hz = 1e12\n",
            "too large for carrier",
        ),
        ("band.subcarriers = 0", "[band]\nsubcarriers = 0\n", "band.subcarriers"),
        ("band.subcarriers a float (wrong type)", "[band]\nsubcarriers = 1.5\n", "subcarriers"),
        ("hybrid.rf_chains = 0", "[hybrid]\nrf_chains = 0\n", "hybrid.rf_chains"),
        ("hybrid.rf_chains does not divide N", "[hybrid]\nrf_chains = 3\n", "does not divide"),
        ("hybrid.ttds_per_chain = 0", "[hybrid]\nttds_per_chain = 0\n", "hybrid.ttds_per_chain"),
        ("hybrid.max_delay_s negative", "[hybrid]\nmax_delay_s = -1e-9\n", "hybrid.max_delay_s"),
        ("hybrid.max_delay_s infinite", "[hybrid]\nmax_delay_s = inf\n", "hybrid.max_delay_s"),
        ("hybrid.phase_bits negative", "[hybrid]\nphase_bits = -1\n", "hybrid.phase_bits"),
        ("hybrid.phase_bits above 16", "[hybrid]\nphase_bits = 17\n", "hybrid.phase_bits"),
        ("hybrid.phase_bits a float (wrong type)", "[hybrid]\nphase_bits = 2.5\n", "phase_bits"),
        ("hybrid.ttd_step_s negative", "[hybrid]\nttd_step_s = -1e-12\n", "hybrid.ttd_step_s"),
        ("hybrid.ttd_step_s NaN", "[hybrid]\nttd_step_s = nan\n", "hybrid.ttd_step_s"),
        ("hybrid.ttd_step_s infinite", "[hybrid]\nttd_step_s = inf\n", "hybrid.ttd_step_s"),
        (
            "hybrid.ttd_step_s above max_delay_s",
            "[hybrid]\nttd_step_s = 6e-9\n",
            "larger than hybrid.max_delay_s",
        ),
        (
            "hybrid.ttd_step_s with max_delay_s = 0",
            "[hybrid]\nmax_delay_s = 0.0\nttd_step_s = 1e-12\n",
            "hybrid.ttd_step_s",
        ),
        ("signal.snapshots = 0", "[signal]\nsnapshots = 0\n", "signal.snapshots"),
        ("signal.snr_db NaN", "[signal]\nsnr_db = nan\n", "snr_db"),
        ("signal.snr_db a string (wrong type)", "[signal]\nsnr_db = \"high\"\n", "snr_db"),
        ("users.range_m negative", "[[users]]\nrange_m = -1.0\nangle_rad = 0.1\n", "user 0"),
        ("users.angle_rad beyond pi/2", "[[users]]\nrange_m = 5.0\nangle_rad = 2.0\n", "angle"),
        ("users.range_m infinite", "[[users]]\nrange_m = inf\nangle_rad = 0.1\n", "users.range_m"),
        ("users entry missing a key", "[[users]]\nrange_m = 5.0\n", "angle_rad"),
        ("users empty", "users = []\n", "at least one user"),
        // Planar arrays (docs/model.md §10).
        ("array.rows = 0", "[array]\nrows = 0\n", "array.rows"),
        ("array.rows negative (wrong type)", "[array]\nrows = -2\n", "rows"),
        ("array.row_spacing_m = 0", "[array]\nrows = 2\nrow_spacing_m = 0.0\n", "array.row_spacing_m"),
        ("array.row_spacing_m negative", "[array]\nrow_spacing_m = -5e-4\n", "array.row_spacing_m"),
        ("array.row_spacing_m NaN", "[array]\nrows = 4\nrow_spacing_m = nan\n", "array.row_spacing_m"),
        ("array.row_spacing_m infinite", "[array]\nrows = 4\nrow_spacing_m = inf\n", "array.row_spacing_m"),
        (
            "users.elevation_rad non-zero with rows = 1",
            "[[users]]\nrange_m = 5.0\nangle_rad = 0.1\nelevation_rad = 0.1\n",
            "users[0].elevation_rad",
        ),
        (
            "users.elevation_rad = pi/2",
            "[array]\nrows = 4\n[[users]]\nrange_m = 5.0\nangle_rad = 0.1\nelevation_rad = 1.5707963267948966\n",
            "users[0].elevation_rad",
        ),
        (
            "users.elevation_rad beyond -pi/2",
            "[array]\nrows = 4\n[[users]]\nrange_m = 5.0\nangle_rad = 0.1\nelevation_rad = -2.0\n",
            "|elevation_rad| < pi/2",
        ),
        (
            "users.elevation_rad NaN",
            "[array]\nrows = 4\n[[users]]\nrange_m = 5.0\nangle_rad = 0.1\nelevation_rad = nan\n",
            "users[0].elevation_rad",
        ),
        (
            "users.elevation_rad a string (wrong type)",
            "[[users]]\nrange_m = 5.0\nangle_rad = 0.1\nelevation_rad = \"up\"\n",
            "elevation_rad",
        ),
        (
            "planar: rf_chains does not divide N_y N_z",
            "[array]\nrows = 3\n[hybrid]\nrf_chains = 5\n",
            "does not divide",
        ),
        ("unknown key in a section", "[array]\nelemnts = 3\n", "elemnts"),
        ("unknown section", "[antenna]\nelements = 3\n", "antenna"),
        ("unknown top-level key", "seed = 3\n", "seed"),
        // A value where a table belongs: what was expected, in the file's words.
        ("a section as a number", "array = 3\n", "expected a table of [array] keys"),
        ("duplicate key", "[array]\nelements = 256\nelements = 128\n", "duplicate"),
        ("duplicate section", "[array]\nelements = 256\n[array]\nspacing_m = 5e-4\n", "duplicate"),
        ("TOML syntax error", "[array\n", "invalid config"),
        (
            "K >= N_d for the conditional bound",
            "[hybrid]\nrf_chains = 2\nttds_per_chain = 16\n",
            "fewer users than RF chains",
        ),
    ];
    for (i, (class, text, word)) in configs.iter().enumerate() {
        let p = write(&dir, &format!("config{i}.toml"), text);
        add(class, args(&["crb", "--config", &p]), 2, word);
    }
    add("config file missing", args(&["crb", "--config", &d("no-such.toml")]), 2, "cannot read config");
    add("config file is a directory", args(&["crb", "--config", &d("")]), 2, "cannot read config");
    let p = write(&dir, "k-ge-nd.toml", "[hybrid]\nrf_chains = 2\nttds_per_chain = 16\n");
    add("K >= N_d for localisation", args(&["locate", "--config", &p, "--trials", "1"]), 2, "RF chains");

    // --- planar configurations where a computation is not 3-D yet (docs/model.md §10) ---
    let planar = write(
        &dir,
        "planar.toml",
        "[array]\nelements = 32\nrows = 4\n[hybrid]\nrf_chains = 8\nttds_per_chain = 4\n\
         [[users]]\nrange_m = 2.0\nangle_rad = 0.5\nelevation_rad = 0.1\n",
    );
    add(
        "locate --estimator pilot-gain on a planar array",
        args(&["locate", "--config", &planar, "--trials", "1", "--estimator", "pilot-gain"]),
        2,
        "--estimator",
    );
    let p = write(
        &dir,
        "planar-k-ge-nd.toml",
        "[array]\nelements = 32\nrows = 4\n[hybrid]\nrf_chains = 2\nttds_per_chain = 4\n",
    );
    add(
        "K >= N_d for planar localisation",
        args(&["locate", "--config", &p, "--trials", "1"]),
        2,
        "RF chains",
    );
    add(
        "design --at X,Y,Z behind a planar array",
        args(&["design", "--config", &planar, "--at", "-1.7,0.9,0.2", "--out", &d("never.json")]),
        2,
        "--at",
    );
    add(
        "design --at with too many planar positions",
        args(&["design", "--config", &planar, "--at", "1.7,0.9,0.2;1,1,0", "--out", &d("never.json")]),
        2,
        "--at",
    );
    add(
        "robust design on a planar array without --prior-sigma",
        args(&[
            "design",
            "--config",
            &planar,
            "--objective",
            "robust-peb-conditional",
            "--out",
            &d("never.json"),
        ]),
        2,
        "--prior-sigma",
    );
    add(
        "robust design on a planar array with --prior-samples 3 (a 3-D covariance needs four)",
        args(&[
            "design",
            "--config",
            &planar,
            "--objective",
            "robust-peb-conditional",
            "--prior-sigma",
            "0.1",
            "--prior-samples",
            "3",
            "--out",
            &d("never.json"),
        ]),
        2,
        "prior samples",
    );
    add(
        "design --perturb-sigma with a robust objective on a planar array",
        args(&[
            "design",
            "--config",
            &planar,
            "--objective",
            "robust-peb-conditional",
            "--prior-sigma",
            "0.1",
            "--perturb-sigma",
            "0.1",
            "--out",
            &d("never.json"),
        ]),
        2,
        "--perturb-sigma",
    );
    add(
        "design --at X,Y on a planar array",
        args(&["design", "--config", &planar, "--at", "1.7,0.9", "--out", &d("never.json")]),
        2,
        "--at",
    );
    add(
        "design --at X,Y,Z on a linear array",
        args(&["design", "--at", "4,6.9,0;5,5,0", "--out", &d("never.json")]),
        2,
        "need a planar array",
    );
    add(
        "map --plane yz with several --x-m on a planar array",
        args(&["map", "--config", &planar, "--plane", "yz", "--x-m", "1", "2", "--y-m", "0", "--z-m", "0"]),
        2,
        "--x-m",
    );
    add(
        "map --plane yz without --z-m on a planar array",
        args(&["map", "--config", &planar, "--plane", "yz", "--x-m", "1", "--y-m", "0"]),
        2,
        "--z-m",
    );
    add(
        "map --plane xy with several heights on a planar array",
        args(&["map", "--config", &planar, "--x-m", "1", "--y-m", "0", "--z-m", "0", "0.1"]),
        2,
        "--z-m",
    );
    add(
        "map with an unknown --plane",
        args(&["map", "--config", &planar, "--plane", "xz", "--x-m", "1", "--y-m", "0"]),
        2,
        "--plane",
    );
    add(
        "map --z-m NaN on a planar array",
        args(&["map", "--config", &planar, "--plane", "yz", "--x-m", "1", "--y-m", "0", "--z-m", "NaN"]),
        2,
        "--z-m",
    );
    add(
        "map --plane on a linear array",
        args(&["map", "--plane", "yz", "--x-m", "1", "--y-m", "0", "--z-m", "0"]),
        2,
        "--plane",
    );
    add("map --z-m on a linear array", args(&["map", "--x-m", "1", "--y-m", "0", "--z-m", "0"]), 2, "--z-m");
    add(
        "map --bound pilot-gain on a planar array",
        args(&["map", "--config", &planar, "--x-m", "1", "--y-m", "0", "--bound", "pilot-gain"]),
        2,
        "--bound",
    );
    add(
        "crb --bound pilot-gain on a planar array",
        args(&["crb", "--config", &planar, "--bound", "known-pilot,pilot-gain"]),
        2,
        "--bound",
    );
    add(
        "figure on a planar array",
        args(&["figure", "crb-vs-snr", "--quick", "--config", &planar, "--out", &d("planar-figs")]),
        2,
        "array.rows = 4",
    );
    let short_tmax = write(&dir, "short-tmax.toml", "[hybrid]\nmax_delay_s = 5e-11\n");
    add(
        "figure quantisation with t_max below its largest TTD step (100 ps)",
        args(&["figure", "quantisation", "--quick", "--config", &short_tmax, "--out", &d("short-tmax-figs")]),
        2,
        "hybrid.max_delay_s = 5.00e-11 s is below",
    );
    add(
        "reproduce with t_max below the quantisation figure's largest TTD step (refused before any figure)",
        args(&["reproduce", "--quick", "--config", &short_tmax, "--out", &d("short-tmax-run")]),
        2,
        "hybrid.max_delay_s = 5.00e-11 s is below",
    );
    add(
        "crb --focus-user beyond K on a planar array",
        args(&["crb", "--config", &planar, "--analog", "ps-focus", "--focus-user", "1"]),
        2,
        "--focus-user",
    );

    // A delay grid of more than 2^53 steps (its indices saturated: every rounded delay collapsed).
    let p = write(&dir, "ttd-step-tiny.toml", "[hybrid]\nttd_step_s = 1e-100\n");
    add("hybrid.ttd_step_s = 1e-100 (too fine)", args(&["crb", "--config", &p]), 2, "hybrid.ttd_step_s");
    add(
        "hybrid.ttd_step_s = 1e-100 (design)",
        args(&["design", "--config", &p, "--out", &d("tiny-step.json")]),
        2,
        "hybrid.ttd_step_s",
    );

    // `--print-config` prints only a configuration the commands accept.
    let p = write(&dir, "elements-zero.toml", "[array]\nelements = 0\n");
    add(
        "crb --print-config of elements = 0",
        args(&["crb", "--config", &p, "--print-config"]),
        2,
        "array.elements",
    );

    // --- sizes beyond the documented limits (docs/decisions.md, "Size limits") ---
    let p = write(&dir, "m-huge.toml", "[band]\nsubcarriers = 100000000\n");
    add("subcarriers = 1e8 (memory limit)", args(&["crb", "--config", &p]), 2, "NFLOC_MAX_MEMORY_GIB");
    let p = write(&dir, "n-huge.toml", "[array]\nelements = 1073741824\n");
    add("elements = 2^30 (memory limit)", args(&["crb", "--config", &p]), 2, "NFLOC_MAX_MEMORY_GIB");
    let p = write(&dir, "n-overflow.toml", "[array]\nelements = 9223372036854775807\n");
    add("elements = 2^63 - 1 (products overflow)", args(&["crb", "--config", &p]), 2, "more than 16 EiB");
    let p =
        write(&dir, "nd-overflow.toml", "[hybrid]\nrf_chains = 4611686018427387904\nttds_per_chain = 4\n");
    add("rf_chains x ttds_per_chain overflows", args(&["crb", "--config", &p]), 2, "16 EiB");
    let p = write(&dir, "n-locate.toml", "[array]\nelements = 32768\n[hybrid]\nttds_per_chain = 16\n");
    add(
        "locate on 32768 elements (coarse map memory)",
        args(&["locate", "--config", &p, "--threads", "1"]),
        2,
        "coarse search map",
    );
    add(
        "locate --threads 1e8 (per-thread memory)",
        args(&["locate", "--threads", "100000000"]),
        2,
        "per thread",
    );
    add(
        "locate --trials 1e12 (work limit)",
        args(&["locate", "--trials", "1000000000000"]),
        2,
        "NFLOC_MAX_WORK",
    );
    let many: String =
        (0..40).map(|k| format!("[[users]]\nrange_m = {}\nangle_rad = 0.1\n", 4.0 + k as f64)).collect();
    let p = write(&dir, "many-users.toml", &format!("[hybrid]\nrf_chains = 64\nttds_per_chain = 4\n{many}"));
    add(
        "locate 40 users (40! matchings, work limit)",
        args(&["locate", "--config", &p, "--trials", "1"]),
        2,
        "NFLOC_MAX_WORK",
    );
    // 16 users: 256 · 16! · 16 ≈ 8.6e16 operations of matching; with `K! K` alone (before it
    // was calibrated) this estimate was 11.6 h and the run was accepted, to take weeks.
    let many: String =
        (0..16).map(|k| format!("[[users]]\nrange_m = {}\nangle_rad = 0.1\n", 4.0 + k as f64)).collect();
    let p =
        write(&dir, "sixteen-users.toml", &format!("[hybrid]\nrf_chains = 32\nttds_per_chain = 8\n{many}"));
    add(
        "locate 16 users (16! matchings, work limit)",
        args(&["locate", "--config", &p, "--trials", "1"]),
        2,
        "NFLOC_MAX_WORK",
    );
    let many: String = (0..30000)
        .map(|k| format!("[[users]]\nrange_m = {}\nangle_rad = 0.1\n", 4.0 + k as f64 * 1e-3))
        .collect();
    let p = write(&dir, "huge-k.toml", &many);
    add(
        "crb for 30000 users (FIM memory)",
        args(&["crb", "--config", &p, "--bound", "known-pilot"]),
        2,
        "Fisher information",
    );
    env_cases.push(Case {
        class: "memory limit lowered by NFLOC_MAX_MEMORY_GIB",
        args: args(&["crb"]),
        env: vec![("NFLOC_MAX_MEMORY_GIB", "1e-6")],
        code: 2,
        word: "the limit is 1.05 KiB",
    });
    env_cases.push(Case {
        class: "work limit lowered by NFLOC_MAX_WORK",
        args: args(&["crb"]),
        env: vec![("NFLOC_MAX_WORK", "1000")],
        code: 2,
        word: "NFLOC_MAX_WORK",
    });
    env_cases.push(Case {
        class: "NFLOC_MAX_MEMORY_GIB not a number",
        args: args(&["crb"]),
        env: vec![("NFLOC_MAX_MEMORY_GIB", "lots")],
        code: 2,
        word: "NFLOC_MAX_MEMORY_GIB",
    });
    env_cases.push(Case {
        class: "NFLOC_MAX_WORK not positive",
        args: args(&["crb"]),
        env: vec![("NFLOC_MAX_WORK", "0")],
        code: 2,
        word: "NFLOC_MAX_WORK",
    });
    env_cases.push(Case {
        class: "NFLOC_SIMD not an instruction set",
        args: args(&["crb"]),
        env: vec![("NFLOC_SIMD", "sse9")],
        code: 2,
        word: "NFLOC_SIMD",
    });

    // --- analog files: missing, not JSON, wrong lengths, off the grid, out of range ---
    let base = analog_json();
    let broken = |f: &dyn Fn(&mut serde_json::Value)| {
        let mut v = base.clone();
        f(&mut v);
        v.to_string()
    };
    let analogs: Vec<(&'static str, String, &'static str)> = vec![
        ("analog file not JSON", "{ rf_chains: 8".into(), "invalid analog file"),
        (
            "analog file missing a field",
            broken(&|v| drop(v.as_object_mut().unwrap().remove("delays_s"))),
            "missing field",
        ),
        ("analog file phase of the wrong type", broken(&|v| v["phases_rad"][3] = "x".into()), "invalid type"),
        // Unknown keys are refused, as in configuration files (free text belongs in `metadata`).
        ("analog file unknown key", broken(&|v| v["phase_rad"] = 1.into()), "unknown field `phase_rad`"),
        (
            "analog file phases_rad too short",
            broken(&|v| drop(v["phases_rad"].as_array_mut().unwrap().pop())),
            "phases_rad length",
        ),
        (
            "analog file delays_s rows wrong",
            broken(&|v| drop(v["delays_s"].as_array_mut().unwrap().pop())),
            "delays_s rows",
        ),
        (
            "analog file delays_s row too long",
            broken(&|v| v["delays_s"][0].as_array_mut().unwrap().push(0.0.into())),
            "delays_s[0] has",
        ),
        (
            "analog file partition off the scenario's grid",
            broken(&|v| v["elements_per_ttd"] = 3.into()),
            "elements_per_ttd is 3",
        ),
        ("analog file rf_chains differ", broken(&|v| v["rf_chains"] = 4.into()), "rf_chains is 4"),
        ("analog file delay beyond t_max", broken(&|v| v["delays_s"][1][2] = 1e-6.into()), "outside [0"),
        ("analog file negative delay", broken(&|v| v["delays_s"][0][0] = (-1e-12).into()), "outside [0"),
        (
            "analog file huge phase (not finite)",
            broken(&|v| v["phases_rad"][0] = 12345.5.into()).replace("12345.5", "1e400"),
            "analog file",
        ),
    ];
    for (i, (class, text, word)) in analogs.into_iter().enumerate() {
        let p = write(&dir, &format!("analog{i}.json"), &text);
        add(class, args(&["crb", "--analog-file", &p]), 2, word);
    }
    // Off the grid of a quantised scenario (docs/model.md §12): the first off-grid entry is named.
    let q3 = write(&dir, "bits3.toml", "[hybrid]\nphase_bits = 3\nttd_step_s = 1e-12\n");
    let p = write(&dir, "off-grid-phase.json", &broken(&|v| v["phases_rad"][37] = 0.1.into()));
    add(
        "analog file phase off the 3-bit grid",
        args(&["crb", "--config", &q3, "--analog-file", &p]),
        2,
        "phase of element 37 (chain 1)",
    );
    let p = write(&dir, "off-grid-delay.json", &broken(&|v| v["delays_s"][1][2] = 1.5e-12.into()));
    add(
        "analog file delay off the 1 ps grid",
        args(&["crb", "--config", &q3, "--analog-file", &p]),
        2,
        "delay of chain 1, TTD 2",
    );
    add(
        "locate: analog file off the grid",
        args(&["locate", "--config", &q3, "--analog-file", &p, "--trials", "1"]),
        2,
        "not on the grid",
    );
    let p = write(&dir, "bits-bad.toml", "[hybrid]\nphase_bits = 20\n");
    add(
        "design with phase_bits above 16",
        args(&["design", "--config", &p, "--out", &d("never.json")]),
        2,
        "hybrid.phase_bits",
    );
    add("analog file missing", args(&["crb", "--analog-file", &d("no-such.json")]), 2, "invalid analog file");
    let p = write(&dir, "ok-analog.json", &base.to_string());
    add(
        "--analog with --analog-file",
        args(&["crb", "--analog", "unit", "--analog-file", &p]),
        2,
        "cannot be used with",
    );

    // --- command-line values: --snr-db, --at, --shard and the other options ---
    add("unknown subcommand", args(&["locat"]), 2, "unrecognized subcommand");
    add("unknown flag", args(&["crb", "--bogus"]), 2, "unexpected argument");
    add("--bound unknown", args(&["crb", "--bound", "known-pilot,bogus"]), 2, "bogus");
    add("--bound empty", args(&["crb", "--bound", ","]), 2, "--bound");
    add("--analog unknown", args(&["crb", "--analog", "best"]), 2, "invalid value");
    add(
        "--focus-user beyond K",
        args(&["crb", "--analog", "ps-focus", "--focus-user", "5"]),
        2,
        "--focus-user",
    );
    add("--snr-db inf", args(&["crb", "--snr-db", "inf"]), 2, "snr_db");
    add("--snr-db NaN", args(&["crb", "--snr-db", "NaN"]), 2, "snr_db");
    add("--snr-db 1e308 (linear SNR overflows)", args(&["crb", "--snr-db", "1e308"]), 2, "--snr-db");
    // Beyond ±300 dB the noise variance or the FIM leaves f64 (3000 dB gave an infinite FIM, exit 1).
    for x in ["300.5", "-300.5", "3000", "-3200"] {
        add("--snr-db beyond ±300 dB", args(&["crb", "--snr-db", x]), 2, "is outside [-300, 300] dB");
    }
    add(
        "signal.snr_db beyond ±300 dB",
        args(&["crb", "--config", &write(&dir, "snr-3000.toml", "[signal]\nsnr_db = 3000.0\n")]),
        2,
        "signal.snr_db",
    );
    add("--snr-db not a number", args(&["crb", "--snr-db", "loud"]), 2, "invalid value");
    add("--snr-db without a value", args(&["crb", "--snr-db"]), 2, "value is required");
    add("locate --trials 0", args(&["locate", "--trials", "0"]), 2, "--trials");
    add("locate --threads 0", args(&["locate", "--threads", "0"]), 2, "--threads");
    add("locate --trials negative", args(&["locate", "--trials", "-1"]), 2, "unexpected argument");
    add("map without --x-m", args(&["map", "--y-m", "0"]), 2, "--x-m");
    add("map --x-m NaN", args(&["map", "--x-m", "1", "NaN", "--y-m", "0"]), 2, "--x-m");
    add("map --y-m inf", args(&["map", "--x-m", "1", "--y-m", "inf"]), 2, "--y-m");
    add(
        "map --bound two bounds",
        args(&["map", "--x-m", "1", "--y-m", "0", "--bound", "known-pilot,conditional"]),
        2,
        "--bound",
    );
    add(
        "map --bound unknown",
        args(&["map", "--x-m", "1", "--y-m", "0", "--bound", "cramer"]),
        2,
        "possible values: known-pilot, pilot-gain",
    );
    let out = d("design.json");
    add(
        "design --objective unknown",
        args(&["design", "--objective", "best", "--out", &out]),
        2,
        "--objective",
    );
    add(
        "design --at one position for two users",
        args(&["design", "--at", "4,6.9", "--out", &out]),
        2,
        "--at",
    );
    add("design --at behind the array", args(&["design", "--at", "-1,0;4,4", "--out", &out]), 2, "--at");
    add("design --at not numbers", args(&["design", "--at", "a,b;c,d", "--out", &out]), 2, "--at");
    add("design --at not X,Y pairs", args(&["design", "--at", "4;5", "--out", &out]), 2, "--at");
    add("design --t-max beyond t_max", args(&["design", "--t-max", "1e-8", "--out", &out]), 2, "--t-max");
    add("design --t-max NaN", args(&["design", "--t-max", "NaN", "--out", &out]), 2, "--t-max");
    add(
        "design --perturb-sigma negative",
        args(&["design", "--perturb-sigma", "-1", "--out", &out]),
        2,
        "sigma",
    );
    add(
        "design --prior-sigma negative",
        args(&["design", "--objective", "robust-peb-conditional", "--prior-sigma", "-1", "--out", &out]),
        2,
        "sigma",
    );
    add(
        "design robust objective without --prior-sigma",
        args(&["design", "--objective", "robust-peb-known", "--out", &out]),
        2,
        "--prior-sigma",
    );
    add(
        "design --prior-sigma with a point objective",
        args(&["design", "--prior-sigma", "0.5", "--out", &out]),
        2,
        "--perturb-sigma",
    );
    add(
        "design --ttd-update unknown",
        args(&["design", "--ttd-update", "fast", "--out", &out]),
        2,
        "--ttd-update",
    );
    add("design --max-rounds 0", args(&["design", "--max-rounds", "0", "--out", &out]), 2, "--max-rounds");
    add("design without --out", args(&["design"]), 2, "--out");
    // An --out that is a FIFO (or a device): refused, not replaced by a regular file.
    let fifo = d("out-fifo");
    assert!(std::process::Command::new("mkfifo").arg(&fifo).status().unwrap().success());
    add("design --out a FIFO", args(&["design", "--out", &fifo]), 1, "not a regular file");
    add(
        "design --max-rounds 1e15 (work limit)",
        args(&["design", "--max-rounds", "1000000000000000", "--out", &out]),
        2,
        "NFLOC_MAX_WORK",
    );
    for (class, samples) in [
        ("design --prior-samples 2^64 − 1 (memory limit)", "18446744073709551615"),
        ("design --prior-samples 1e4 (memory limit)", "10000"),
    ] {
        add(
            class,
            args(&[
                "design",
                "--objective",
                "robust-peb-known",
                "--prior-sigma",
                "0.1",
                "--prior-samples",
                samples,
                "--out",
                &out,
            ]),
            2,
            "NFLOC_MAX_MEMORY_GIB",
        );
    }
    let fig_out = d("figs");
    for (class, shard) in [
        ("--shard 0/2", "0/2"),
        ("--shard 3/2", "3/2"),
        ("--shard 1/0", "1/0"),
        ("--shard a/b", "a/b"),
        ("--shard 1-2", "1-2"),
    ] {
        add(
            class,
            args(&["figure", "crb-vs-snr", "--quick", "--shard", shard, "--out", &fig_out]),
            2,
            "--shard",
        );
    }
    add("reproduce --shard malformed", args(&["reproduce", "--shard", "2", "--out", &fig_out]), 2, "--shard");
    add("figure unknown", args(&["figure", "fig7", "--out", &fig_out]), 2, "invalid value");
    add(
        "figure --trials 0",
        args(&["figure", "rmse-vs-snr", "--trials", "0", "--out", &fig_out]),
        2,
        "--trials",
    );
    add(
        "figure --threads 0",
        args(&["figure", "crb-vs-snr", "--threads", "0", "--out", &fig_out]),
        2,
        "--threads",
    );
    add(
        "figure --trials 1e12 (work limit)",
        args(&["figure", "rmse-vs-snr", "--trials", "1000000000000", "--out", &fig_out]),
        2,
        "NFLOC_MAX_WORK",
    );

    // --- --resume and merge misuses (empty shards write only the header: no computation) ---
    let empty_shard = |out: &str, seed: &str| {
        let a = args(&[
            "figure",
            "crb-vs-snr",
            "--quick",
            "--json",
            "--seed",
            seed,
            "--shard",
            "1000/1000",
            "--out",
            out,
        ]);
        let o = nfloc(&a, &[]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    };
    let (s1, s2) = (d("shard-seed1"), d("shard-seed2"));
    empty_shard(&s1, "1");
    empty_shard(&s2, "2");
    add(
        "--resume with another seed",
        args(&["figure", "crb-vs-snr", "--quick", "--seed", "2", "--resume", "--out", &s1]),
        2,
        "--resume",
    );
    // A header edited to claim 1e12 trials: refused by the limits before its units are listed.
    let huge = d("huge-header");
    std::fs::create_dir_all(&huge).unwrap();
    let header = std::fs::read_to_string(Path::new(&s1).join("crb-vs-snr.parts.jsonl")).unwrap();
    let header = header.lines().next().unwrap().to_string();
    let edited = header.replacen("\"figure\":\"crb-vs-snr\"", "\"figure\":\"rmse-vs-snr\"", 1).replacen(
        "\"trials\":0",
        "\"trials\":1000000000000",
        1,
    );
    assert_ne!(edited, header, "the header format changed: {header}");
    write(Path::new(&huge), "rmse-vs-snr.parts.jsonl", &format!("{edited}\n"));
    add(
        "merge a parts file whose header claims 1e12 trials",
        args(&["merge", &huge, "--out", &d("huge-out")]),
        2,
        "NFLOC_MAX_WORK",
    );
    let torn = d("torn");
    std::fs::create_dir_all(&torn).unwrap();
    write(Path::new(&torn), "crb-vs-snr.parts.jsonl", "{\"spec\": 3}\n");
    add(
        "--resume on a parts file without a header",
        args(&["figure", "crb-vs-snr", "--quick", "--resume", "--out", &torn]),
        2,
        "invalid parts file",
    );
    add("merge shards with missing units", args(&["merge", &s1, "--out", &d("merged")]), 2, "units missing");
    add(
        "merge shards of different runs",
        args(&["merge", &s1, &s2, "--out", &d("merged")]),
        2,
        "different specification",
    );
    add("merge a missing directory", args(&["merge", &d("no-such-dir"), "--out", &d("merged")]), 2, "DIRS");
    let empty = d("empty");
    std::fs::create_dir_all(&empty).unwrap();
    add(
        "merge a directory without parts files",
        args(&["merge", &empty, "--out", &d("merged")]),
        2,
        "no *.parts.jsonl",
    );
    add("merge without directories", args(&["merge", "--out", &d("merged")]), 2, "required");
    add("merge without --out", args(&["merge", &s1]), 2, "--out");

    // --- runtime failures (exit 1): numerical failures and I/O ---
    let same = "[[users]]\nrange_m = 6.0\nangle_rad = 0.3\n[[users]]\nrange_m = 6.0\nangle_rad = 0.3\n";
    let p = write(&dir, "same-position.toml", same);
    add(
        "two users at one position (conditional bound)",
        args(&["crb", "--config", &p]),
        1,
        "linearly dependent",
    );
    add(
        "two users at one position (localisation)",
        args(&["locate", "--config", &p, "--trials", "1"]),
        1,
        "linearly dependent",
    );
    add(
        "design for two users assumed at one position",
        args(&["design", "--objective", "peb-conditional", "--at", "4,4;4,4", "--out", &out]),
        1,
        "undefined",
    );
    let file = write(&dir, "a-file", "x");
    add(
        "output directory under a file",
        args(&["figure", "crb-vs-snr", "--quick", "--out", &format!("{file}/figs")]),
        1,
        "cannot write",
    );
    let unreadable = d("unreadable");
    std::fs::create_dir_all(Path::new(&unreadable).join("crb-vs-snr.parts.jsonl")).unwrap();
    add(
        "--resume on a parts file that cannot be read",
        args(&["figure", "crb-vs-snr", "--quick", "--resume", "--out", &unreadable]),
        1,
        "cannot read",
    );

    // --- run them all ---
    cases.extend(env_cases);
    assert!(cases.len() >= 40, "only {} classes", cases.len());
    let mut failures = Vec::new();
    let mut table =
        String::from("| class | exit | message word | first line of stderr |\n|---|---|---|---|\n");
    for c in &cases {
        let t0 = Instant::now();
        let out = nfloc(&c.args, &c.env);
        let elapsed = t0.elapsed();
        let err = String::from_utf8_lossy(&out.stderr);
        let mut why = Vec::new();
        if out.status.code() != Some(c.code) {
            why.push(format!("exit {:?}, expected {}", out.status.code(), c.code));
        }
        if !err.contains(c.word) {
            why.push(format!("{:?} not in stderr", c.word));
        }
        if !out.stdout.is_empty() {
            why.push(format!("stdout not empty: {}", String::from_utf8_lossy(&out.stdout)));
        }
        if err.contains("panicked") {
            why.push("panicked".into());
        }
        // Size refusals are immediate: nothing of the scenario's size is built first.
        if c.word.contains("NFLOC_MAX") && elapsed > Duration::from_secs(1) {
            why.push(format!("took {elapsed:?}"));
        }
        if !why.is_empty() {
            failures.push(format!("{}: {} (args {:?})\n  stderr: {err}", c.class, why.join("; "), c.args));
        }
        let first: String = err.lines().next().unwrap_or("").chars().take(160).collect();
        table += &format!("| {} | {} | `{}` | {} |\n", c.class, c.code, c.word, first.replace('|', "\\|"));
    }
    println!("{} classes\n\n{table}", cases.len());
    assert!(
        failures.is_empty(),
        "{} of {} classes failed:\n{}",
        failures.len(),
        cases.len(),
        failures.join("\n")
    );
    let _ = std::fs::remove_dir_all(&dir);
}
