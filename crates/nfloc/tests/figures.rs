//! `nfloc figure`, `merge`, `reproduce`: interrupted runs resume to the same bytes, shards merge
//! to the same bytes, thread counts do not matter.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

fn nfloc(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_nfloc")).args(args).output().expect("run nfloc")
}

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("nfloc-fig-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn ok(out: &Output) {
    assert!(out.status.success(), "stderr: {}", String::from_utf8_lossy(&out.stderr));
}

fn csv(d: &Path, fig: &str) -> Vec<u8> {
    std::fs::read(d.join(format!("{fig}.csv"))).expect("csv written")
}

/// The small figure the tests run: RMSE vs M, quick (3 × 3 points), 10 trials: 9 units.
const FIG: [&str; 5] = ["figure", "rmse-vs-m", "--quick", "--trials", "10"];

fn run(d: &Path, extra: &[&str]) -> Output {
    let mut a: Vec<&str> = FIG.to_vec();
    a.extend(["--out", d.to_str().unwrap(), "--json"]);
    a.extend(extra);
    nfloc(&a)
}

#[test]
fn shards_merge_to_the_unsharded_bytes_and_threads_do_not_matter() {
    let plain = dir("plain");
    ok(&run(&plain, &["--threads", "2"]));
    let one = dir("one-thread");
    ok(&run(&one, &["--threads", "1"]));
    assert_eq!(csv(&plain, "rmse-vs-m"), csv(&one, "rmse-vs-m"));
    let shards: Vec<PathBuf> = (1..=3).map(|i| dir(&format!("shard{i}"))).collect();
    for (i, d) in shards.iter().enumerate() {
        let s = format!("{}/3", i + 1);
        let out = run(d, &["--shard", &s]);
        ok(&out);
        let line: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(line["complete"], false);
        assert!(!d.join("rmse-vs-m.csv").exists());
    }
    let merged = dir("merged");
    let mut a = vec!["merge"];
    a.extend(shards.iter().map(|d| d.to_str().unwrap()));
    a.extend(["--out", merged.to_str().unwrap()]);
    ok(&nfloc(&a));
    assert_eq!(csv(&plain, "rmse-vs-m"), csv(&merged, "rmse-vs-m"));
    for ext in ["png", "svg", "json"] {
        assert!(merged.join(format!("rmse-vs-m.{ext}")).exists());
    }
    // Two shards only: merge reports the missing units.
    let out = nfloc(&[
        "merge",
        shards[0].to_str().unwrap(),
        shards[1].to_str().unwrap(),
        "--out",
        merged.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("missing"));
}

#[test]
fn a_killed_run_resumes_to_the_same_bytes() {
    let reference = dir("reference");
    ok(&run(&reference, &["--threads", "1"]));
    let want = csv(&reference, "rmse-vs-m");
    // Kill -9 after a pseudo-random number of finished units (1..=7 of 9), then resume.
    let seed = std::process::id() as usize;
    for (round, kill_after) in [1 + seed % 7, 1 + (seed / 7) % 7].into_iter().enumerate() {
        let d = dir(&format!("killed{round}"));
        let mut a: Vec<&str> = FIG.to_vec();
        a.extend(["--out", d.to_str().unwrap(), "--json", "--threads", "1"]);
        let mut child = Command::new(env!("CARGO_BIN_EXE_nfloc"))
            .args(&a)
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap();
        let parts = d.join("rmse-vs-m.parts.jsonl");
        let t0 = Instant::now();
        loop {
            let lines = std::fs::read_to_string(&parts).map(|t| t.lines().count()).unwrap_or(0);
            if lines > kill_after || t0.elapsed() > Duration::from_secs(300) {
                break;
            }
            if child.try_wait().unwrap().is_some() {
                break;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        let _ = child.kill(); // SIGKILL
        let _ = child.wait();
        // Tear the last line as a crash in the middle of a write would.
        let text = std::fs::read_to_string(&parts).unwrap();
        std::fs::write(&parts, format!("{text}{{\"unit\": 3, \"rows\": [")).unwrap();
        assert!(!d.join("rmse-vs-m.csv").exists() || text.lines().count() == 10);
        let out = run(&d, &["--threads", "2", "--resume"]);
        ok(&out);
        let line: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        // Killed mid-run: some units were reused, some had to be run again.
        assert!(line["reused_units"].as_u64().unwrap() >= 1, "{line}");
        assert!(line["ran_units"].as_u64().unwrap() >= 1, "{line}");
        assert_eq!(csv(&d, "rmse-vs-m"), want, "kill after {kill_after} units");
    }
}

#[test]
fn resume_refuses_a_different_specification_and_bad_arguments_exit_2() {
    let d = dir("spec");
    ok(&run(&d, &[]));
    let mut a: Vec<&str> = vec!["figure", "rmse-vs-m", "--quick", "--trials", "20"];
    a.extend(["--out", d.to_str().unwrap(), "--resume"]);
    let out = nfloc(&a);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("different configuration"));
    for bad in
        [["--shard", "0/3"], ["--shard", "4/3"], ["--shard", "x"], ["--trials", "0"], ["--threads", "0"]]
    {
        let out = run(&dir("bad"), &bad);
        assert_eq!(out.status.code(), Some(2), "{bad:?}");
    }
}
