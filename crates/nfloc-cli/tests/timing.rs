//! The run times of `nfloc figure` / `reproduce`: per scheme the units run and their wall times
//! summed, in the text report, the `--json` report and the run record `NAME.json`; the times
//! never reach the CSV or the `.npz` (same bytes with 1 and 2 threads); a resumed run ran no unit
//! and says so.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const FIG: &str = "rmse-vs-m";

fn nfloc(args: &[&str]) -> Output {
    let out = Command::new(env!("CARGO_BIN_EXE_nfloc"))
        .args(args)
        .env_remove("NFLOC_TEST_ABORT_AFTER_UNITS")
        .output()
        .expect("run nfloc");
    assert!(out.status.success(), "stderr: {}", String::from_utf8_lossy(&out.stderr));
    out
}

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("nfloc-timing-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn figure(d: &Path, threads: &str, extra: &[&str]) -> Output {
    let mut args = vec!["figure", FIG, "--quick", "--trials", "2", "--threads", threads, "--out"];
    args.push(d.to_str().unwrap());
    args.extend_from_slice(extra);
    nfloc(&args)
}

/// A finite, non-negative number of seconds.
fn secs(v: &serde_json::Value, what: &str) -> f64 {
    let s = v.as_f64().unwrap_or_else(|| panic!("{what}: {v}"));
    assert!(s.is_finite() && s >= 0.0, "{what}: {s}");
    s
}

#[test]
fn the_json_report_and_the_run_record_give_each_schemes_units_and_time() {
    let d = dir("json");
    let out = figure(&d, "2", &["--json"]);
    let r: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON report");
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join(format!("{FIG}.json"))).unwrap()).unwrap();
    let schemes = r["schemes"].as_array().expect("schemes");
    // One entry per scheme of the table, in its order.
    let names: Vec<&str> = schemes.iter().map(|t| t["scheme"].as_str().unwrap()).collect();
    let spec: Vec<&str> =
        meta["spec"]["schemes"].as_array().unwrap().iter().map(|s| s.as_str().unwrap()).collect();
    assert_eq!(names, spec);
    // Every unit ran now and belongs to one scheme.
    let units: u64 = schemes.iter().map(|t| t["units"].as_u64().unwrap()).sum();
    assert_eq!(units, r["ran_units"].as_u64().unwrap());
    assert_eq!(units, meta["spec"]["units"].as_u64().unwrap());
    assert!(schemes.iter().all(|t| t["units"].as_u64().unwrap() > 0), "{r}");
    // The figure's unit time is the schemes' sum (the same additions: exact), and the run
    // record carries the same times as the report.
    let sum: f64 = schemes.iter().map(|t| secs(&t["unit_seconds"], "unit_seconds")).sum();
    assert_eq!(secs(&r["unit_seconds"], "unit_seconds"), sum);
    assert!(sum > 0.0, "{r}");
    secs(&r["seconds"], "seconds");
    assert_eq!(meta["schemes"], r["schemes"]);
}

#[test]
fn the_times_stay_out_of_the_csv_and_the_npz() {
    let (one, two) = (dir("t1"), dir("t2"));
    figure(&one, "1", &["--json"]);
    figure(&two, "2", &["--json"]);
    for ext in ["csv", "npz"] {
        let read = |d: &Path| std::fs::read(d.join(format!("{FIG}.{ext}"))).unwrap();
        assert!(read(&one) == read(&two), "{FIG}.{ext} differs between 1 and 2 threads");
    }
    let csv = std::fs::read_to_string(one.join(format!("{FIG}.csv"))).unwrap();
    assert!(!csv.contains("second"), "a time column in the CSV: {}", csv.lines().next().unwrap());
}

#[test]
fn the_text_report_lists_the_schemes_and_a_resumed_run_ran_none() {
    let d = dir("text");
    let out = figure(&d, "2", &[]);
    let text = String::from_utf8(out.stdout).unwrap();
    let mut lines = text.lines();
    let head = lines.next().unwrap();
    assert!(
        head.starts_with(&format!("{FIG}: 9 units run, 0 reused, ")) && head.contains(" s -> "),
        "{text}"
    );
    // Quick rmse-vs-m: 3 schemes × 3 units (docs/figures.md): "  NAME  3 units  T s".
    let rest: Vec<&str> = lines.collect();
    assert_eq!(rest.len(), 3, "{text}");
    for l in rest {
        let w: Vec<&str> = l.split_whitespace().collect();
        let n = w.len();
        assert!(n >= 5 && w[n - 4] == "3" && w[n - 3] == "units" && w[n - 1] == "s", "{l:?} in {text}");
        let t: f64 = w[n - 2].parse().unwrap_or_else(|_| panic!("{l:?}"));
        assert!(t.is_finite() && t > 0.0, "{l:?}");
    }
    // Resumed: nothing ran, so no scheme line, and the record says zero units per scheme.
    let again = figure(&d, "2", &["--resume"]);
    let text = String::from_utf8(again.stdout).unwrap();
    assert_eq!(text.lines().count(), 1, "{text}");
    assert!(text.starts_with(&format!("{FIG}: 0 units run, 9 reused, ")), "{text}");
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join(format!("{FIG}.json"))).unwrap()).unwrap();
    let schemes = meta["schemes"].as_array().unwrap();
    assert_eq!(schemes.len(), 3);
    assert!(schemes.iter().all(|t| t["units"] == 0 && t["unit_seconds"] == 0.0), "{meta}");
}
