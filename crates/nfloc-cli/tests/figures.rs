//! `nfloc figure`, `merge`, `--resume`, `--repair`: interrupted runs resume to the same bytes
//! (CSV and `.npz`), damaged parts files are refused or repaired to the same bytes, shards merge
//! to the same bytes, thread counts do not matter, and every misuse is refused with the file it
//! is about.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn nfloc(args: &[&str]) -> Output {
    nfloc_env(args, &[])
}

fn nfloc_env(args: &[&str], env: &[(&str, &str)]) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_nfloc"));
    c.args(args).env_remove("NFLOC_TEST_ABORT_AFTER_UNITS");
    for (k, v) in env {
        c.env(k, v);
    }
    c.output().expect("run nfloc")
}

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("nfloc-fig-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn ok(out: &Output) {
    assert!(out.status.success(), "stderr: {}", String::from_utf8_lossy(&out.stderr));
}

/// Exit status 2 or 1 with nothing on stdout and every needle in stderr.
fn fails(out: &Output, code: i32, needles: &[&str]) {
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(code), "stderr: {err}");
    assert!(out.stdout.is_empty(), "stdout: {}", String::from_utf8_lossy(&out.stdout));
    for n in needles {
        assert!(err.contains(n), "{n:?} not in {err}");
    }
    assert!(!err.contains("panicked"), "{err}");
}

fn csv(d: &Path, fig: &str) -> Vec<u8> {
    std::fs::read(d.join(format!("{fig}.csv"))).expect("csv written")
}

fn npz(d: &Path, fig: &str) -> Vec<u8> {
    std::fs::read(d.join(format!("{fig}.npz"))).expect("npz written")
}

fn parts(d: &Path, fig: &str) -> PathBuf {
    d.join(format!("{fig}.parts.jsonl"))
}

/// The lines of a file, each with its newline (a torn last line without).
fn lines(p: &Path) -> Vec<String> {
    std::fs::read_to_string(p).unwrap().split_inclusive('\n').map(str::to_string).collect()
}

fn report(out: &Output) -> serde_json::Value {
    ok(out);
    serde_json::from_slice(&out.stdout).expect("one JSON report line")
}

/// `(ran_units, reused_units, repaired_lines)` of a JSON report.
fn counts(out: &Output) -> (u64, u64, u64) {
    let r = report(out);
    let n = |k: &str| r[k].as_u64().unwrap_or_else(|| panic!("no {k} in {r}"));
    (n("ran_units"), n("reused_units"), n("repaired_lines"))
}

/// The small figure the tests run: RMSE vs M, quick (3 × 3 points), 10 trials: 9 units.
const FIG: [&str; 5] = ["figure", "rmse-vs-m", "--quick", "--trials", "10"];
const NAME: &str = "rmse-vs-m";
const UNITS: usize = 9;

fn run(d: &Path, extra: &[&str]) -> Output {
    run_env(d, extra, &[])
}

fn run_env(d: &Path, extra: &[&str], env: &[(&str, &str)]) -> Output {
    let mut a: Vec<&str> = FIG.to_vec();
    a.extend(["--out", d.to_str().unwrap(), "--json"]);
    a.extend(extra);
    nfloc_env(&a, env)
}

/// A directory holding only the given parts-file text (no outputs).
fn with_parts(name: &str, text: &str) -> PathBuf {
    let d = dir(name);
    std::fs::create_dir_all(&d).unwrap();
    std::fs::write(parts(&d, NAME), text).unwrap();
    d
}

#[test]
fn shards_merge_to_the_unsharded_bytes_and_threads_do_not_matter() {
    let plain = dir("plain");
    ok(&run(&plain, &["--threads", "2"]));
    let one = dir("one-thread");
    ok(&run(&one, &["--threads", "1"]));
    assert_eq!(csv(&plain, NAME), csv(&one, NAME));
    assert_eq!(npz(&plain, NAME), npz(&one, NAME), "the .npz depends on the thread count");
    let shards: Vec<PathBuf> = (1..=3).map(|i| dir(&format!("shard{i}"))).collect();
    for (i, d) in shards.iter().enumerate() {
        let s = format!("{}/3", i + 1);
        let line = report(&run(d, &["--shard", &s]));
        assert_eq!(line["complete"], false);
        assert!(!d.join("rmse-vs-m.csv").exists());
        assert!(!d.join("rmse-vs-m.npz").exists());
    }
    let merged = dir("merged");
    let mut a = vec!["merge"];
    a.extend(shards.iter().map(|d| d.to_str().unwrap()));
    a.extend(["--out", merged.to_str().unwrap()]);
    ok(&nfloc(&a));
    assert_eq!(csv(&plain, NAME), csv(&merged, NAME));
    assert_eq!(npz(&plain, NAME), npz(&merged, NAME), "merged shards give other .npz bytes");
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
    fails(&out, 2, &["3 of 9 units missing"]);
}

/// Killed by the test hook after exactly `k` units (not a timer): the file holds the header and
/// `k` complete unit lines, each byte-identical to a line of an uninterrupted run. A torn line
/// (half of a real unit line) is then appended, and the resumed run with the other thread
/// count reuses exactly `k` units, runs the rest and writes the uninterrupted CSV.
#[test]
fn a_killed_run_resumes_to_the_same_bytes() {
    let reference = dir("reference");
    ok(&run(&reference, &["--threads", "1"]));
    let want = csv(&reference, NAME);
    let want_npz = npz(&reference, NAME);
    let ref_lines = lines(&parts(&reference, NAME));
    assert_eq!(ref_lines.len(), 1 + UNITS);
    for (k, killed_threads, resumed_threads) in [(1, "1", "2"), (4, "2", "1"), (8, "1", "2")] {
        let d = dir(&format!("killed{k}"));
        let kk = k.to_string();
        let out = run_env(&d, &["--threads", killed_threads], &[("NFLOC_TEST_ABORT_AFTER_UNITS", &kk)]);
        assert!(!out.status.success(), "the hook did not fire after {k} units");
        #[cfg(unix)]
        {
            use std::os::unix::process::ExitStatusExt;
            assert_eq!(out.status.signal(), Some(6), "not aborted (SIGABRT) after {k} units");
        }
        assert!(String::from_utf8_lossy(&out.stderr).contains(&format!("aborting after {k} units")));
        assert!(!d.join(format!("{NAME}.csv")).exists(), "outputs written by a killed run");
        let got = lines(&parts(&d, NAME));
        assert_eq!(got.len(), 1 + k, "kill after {k}: {} lines", got.len());
        assert_eq!(got[0], ref_lines[0], "header");
        for l in &got[1..] {
            assert!(ref_lines.contains(l), "a unit line that an uninterrupted run does not write: {l}");
        }
        // Tear: half of a unit line the killed run had not written, as a crash mid-write leaves.
        let next = ref_lines[1..].iter().find(|l| !got.contains(l)).unwrap();
        let torn = &next[..next.len() / 2];
        let mut f = std::fs::OpenOptions::new().append(true).open(parts(&d, NAME)).unwrap();
        std::io::Write::write_all(&mut f, torn.as_bytes()).unwrap();
        drop(f);
        let out = run(&d, &["--threads", resumed_threads, "--resume"]);
        assert_eq!(counts(&out), ((UNITS - k) as u64, k as u64, 0), "kill after {k}");
        assert_eq!(csv(&d, NAME), want, "kill after {k} units: CSV differs from the uninterrupted run");
        assert_eq!(npz(&d, NAME), want_npz, "kill after {k} units: .npz differs from the uninterrupted run");
        let mut fin = lines(&parts(&d, NAME));
        let mut all = ref_lines.clone();
        fin.sort();
        all.sort();
        assert_eq!(fin, all, "the resumed parts file holds other lines than an uninterrupted run");
    }
    // The hook refuses a value that is not a unit count.
    fails(
        &run_env(&dir("hook0"), &[], &[("NFLOC_TEST_ABORT_AFTER_UNITS", "0")]),
        2,
        &["NFLOC_TEST_ABORT_AFTER_UNITS"],
    );
}

#[test]
fn resume_refuses_another_specification_and_bad_arguments_exit_2() {
    let d = dir("spec");
    ok(&run(&d, &[]));
    let p = parts(&d, NAME);
    let before = std::fs::read(&p).unwrap();
    let cfg = d.join("snapshots.toml");
    std::fs::write(&cfg, "[signal]\nsnapshots = 2\n").unwrap();
    let out_dir = d.to_str().unwrap();
    let base = ["--out", out_dir, "--resume"];
    let with = |head: &[&'static str], tail: &[&str]| -> Output {
        let mut a: Vec<&str> = head.to_vec();
        a.extend(base);
        a.extend(tail);
        nfloc(&a)
    };
    let quick = ["figure", "rmse-vs-m", "--quick", "--trials", "10"];
    let cases: [(Output, &str); 4] = [
        (
            with(&["figure", "rmse-vs-m", "--quick", "--trials", "20"], &[]),
            "trial count (10 in the file, 20 now)",
        ),
        (with(&quick, &["--seed", "2"]), "seed (1 in the file, 2 now)"),
        (with(&quick, &["--config", cfg.to_str().unwrap()]), "configuration (--config)"),
        (with(&["figure", "rmse-vs-m", "--trials", "10"], &[]), "mode (--quick in the file, full now)"),
    ];
    for (out, needle) in &cases {
        fails(out, 2, &[p.to_str().unwrap(), needle, "drop --resume"]);
        assert_eq!(std::fs::read(&p).unwrap(), before, "a refused resume changed the parts file");
    }
    // Another figure's parts file under this figure's name is refused for the figure.
    let nt = parts(&d, "rmse-vs-nt");
    std::fs::copy(&p, &nt).unwrap();
    let out = with(&["figure", "rmse-vs-nt", "--quick", "--trials", "10"], &[]);
    fails(&out, 2, &[nt.to_str().unwrap(), "figure (rmse-vs-m in the file, rmse-vs-nt now)"]);
    std::fs::remove_file(&nt).unwrap();
    // Another figure resumed in the same folder starts from nothing and leaves this one alone.
    let mut a = vec!["figure", "crb-vs-snr", "--quick", "--json"];
    a.extend(base);
    assert_eq!(counts(&nfloc(&a)), (6, 0, 0));
    assert_eq!(std::fs::read(&p).unwrap(), before);
    assert_eq!(counts(&run(&d, &["--resume"])), (0, UNITS as u64, 0));
    for bad in
        [["--shard", "0/3"], ["--shard", "4/3"], ["--shard", "x"], ["--trials", "0"], ["--threads", "0"]]
    {
        let out = run(&dir("bad"), &bad);
        assert_eq!(out.status.code(), Some(2), "{bad:?}");
    }
    // --repair only means something with --resume.
    fails(&run(&dir("repair-alone"), &["--repair"]), 2, &["--resume"]);
}

/// Damaged complete lines (a JSON syntax error, a unit that does not exist, a unit with a trial
/// missing, and a unit on two lines with different numbers, one of them the last line) are
/// reported with the file and every line number, the file is left unchanged; `--repair` drops
/// them, reruns exactly their units and the CSV equals the uninterrupted run's byte for byte.
#[test]
fn damaged_lines_are_refused_then_repaired_to_the_same_bytes() {
    let reference = dir("damage-ref");
    ok(&run(&reference, &["--threads", "2"]));
    let want = csv(&reference, NAME);
    let want_npz = npz(&reference, NAME);
    let good = lines(&parts(&reference, NAME));
    assert_eq!(good.len(), 1 + UNITS);
    let mut l = good.clone();
    // Line 3: a trial dropped from the unit's rows (valid JSON, wrong shape).
    let mut v: serde_json::Value = serde_json::from_str(&l[2]).unwrap();
    v["rows"][0]["sq_err"].as_array_mut().unwrap().pop();
    l[2] = v.to_string() + "\n";
    // Line 4: cut in the middle, newline kept (not a torn tail: damage).
    l[3] = l[3][..l[3].len() / 2].to_string() + "\n";
    // Line 6: a unit index that does not exist.
    let mut v: serde_json::Value = serde_json::from_str(&l[5]).unwrap();
    v["unit"] = 99.into();
    l[5] = v.to_string() + "\n";
    // Line 11 (the last): line 5's unit again with one squared error changed.
    let mut v: serde_json::Value = serde_json::from_str(&l[4]).unwrap();
    let e = v["rows"][0]["sq_err"][0][0].as_f64().unwrap();
    v["rows"][0]["sq_err"][0][0] = (e * 2.0 + 1e-3).into();
    l.push(v.to_string() + "\n");
    let text: String = l.concat();
    let d = with_parts("damaged", &text);
    let p = parts(&d, NAME);
    let out = run(&d, &["--resume"]);
    fails(
        &out,
        2,
        &[
            p.to_str().unwrap(),
            "5 damaged lines",
            "line 3: unit",
            "wrong number of trials",
            "line 4: not a unit record",
            "line 5: unit",
            "line 6: unit 99 does not exist",
            "line 11: unit",
            "with different numbers",
            "--repair",
        ],
    );
    assert_eq!(std::fs::read_to_string(&p).unwrap(), text, "a refused resume changed the parts file");
    assert!(!d.join(format!("{NAME}.csv")).exists());
    // Repair: the four units of lines 3, 4, 5/11 and 6 run again, the other five are reused.
    let out = run(&d, &["--resume", "--repair", "--threads", "1"]);
    assert_eq!(counts(&out), (4, 5, 5));
    assert_eq!(csv(&d, NAME), want, "the repaired run's CSV differs from the uninterrupted run");
    let mut fin = lines(&p);
    let mut all = good.clone();
    fin.sort();
    all.sort();
    assert_eq!(fin, all);
    // An identical repeat of a line is harmless: nothing is damaged, nothing is rerun.
    let mut again = good.clone();
    again.push(good[5].clone());
    let d = with_parts("repeat", &again.concat());
    assert_eq!(counts(&run(&d, &["--resume"])), (0, UNITS as u64, 0));
    assert_eq!(csv(&d, NAME), want);
    assert_eq!(npz(&d, NAME), want_npz, "a repaired run gives other .npz bytes");
    // A damaged header cannot be repaired: the message says to remove the file.
    let mut bad = good.clone();
    bad[0] = "{\"spec\": 1}\n".into();
    let d = with_parts("header", &bad.concat());
    fails(&run(&d, &["--resume", "--repair"]), 2, &["line 1", "remove the file"]);
}

/// Finished units whose numbers overflow (two squared errors of 1e308 m², finite each, written
/// into a parts file by hand) make the RMSE infinite: the resumed figure fails with status 1,
/// names the column, and writes no CSV with `inf` or `NaN` in it.
#[test]
fn an_overflowing_parts_file_writes_no_infinite_rmse() {
    let reference = dir("overflow-ref");
    ok(&run(&reference, &["--threads", "2"]));
    let mut l = lines(&parts(&reference, NAME));
    let mut v: serde_json::Value = serde_json::from_str(&l[1]).unwrap();
    for t in v["rows"][0]["sq_err"].as_array_mut().unwrap().iter_mut().take(2) {
        t[0] = 1e308.into();
    }
    l[1] = v.to_string() + "\n";
    let d = with_parts("overflow", &l.concat());
    fails(&run(&d, &["--resume"]), 1, &["rmse_m of table row", "is inf", "nothing was written"]);
    assert!(!d.join(format!("{NAME}.csv")).exists());
}

#[test]
fn merge_refuses_mixed_specifications_empty_unreadable_and_damaged_folders() {
    let shard = |name: &str, s: &str, seed: &str| {
        let d = dir(name);
        let out = nfloc(&[
            "figure",
            "crb-vs-snr",
            "--quick",
            "--shard",
            s,
            "--seed",
            seed,
            "--json",
            "--out",
            d.to_str().unwrap(),
        ]);
        ok(&out);
        d
    };
    let (a, b, b2) = (shard("m-a", "1/2", "1"), shard("m-b", "2/2", "1"), shard("m-b2", "2/2", "2"));
    let out_dir = dir("m-out");
    let merge = |dirs: &[&Path]| {
        let mut args = vec!["merge".to_string()];
        args.extend(dirs.iter().map(|d| d.display().to_string()));
        args.extend(["--out".into(), out_dir.display().to_string()]);
        nfloc(&args.iter().map(String::as_str).collect::<Vec<_>>())
    };
    // Positive control: the matching shards merge.
    ok(&merge(&[&a, &b]));
    assert!(out_dir.join("crb-vs-snr.csv").exists());
    // Different specification (seed): names the folder and the field.
    let s = b2.to_str().unwrap();
    fails(&merge(&[&a, &b2]), 2, &[s, "seed (2 there, 1 in"]);
    // No parts files at all.
    let empty = dir("m-empty");
    std::fs::create_dir_all(&empty).unwrap();
    fails(&merge(&[&empty]), 2, &["no *.parts.jsonl", empty.to_str().unwrap()]);
    // A folder that does not exist, and a file given as a folder: usage errors with the path.
    let none = dir("m-none");
    fails(&merge(&[&a, &none]), 2, &[none.to_str().unwrap()]);
    let file = parts(&a, "crb-vs-snr");
    fails(&merge(&[&file]), 2, &[file.to_str().unwrap()]);
    // A parts file that cannot be read (a directory in its place; chmod does not stop root):
    // an I/O failure, exit 1, with the path.
    let unreadable = dir("m-unreadable");
    std::fs::create_dir_all(parts(&unreadable, "crb-vs-snr")).unwrap();
    let p = parts(&unreadable, "crb-vs-snr");
    fails(&merge(&[&a, &unreadable]), 1, &["cannot read", p.to_str().unwrap()]);
    // A folder without read permission: an I/O failure, exit 1, with the path. (Root reads it
    // anyway, so this part runs only where the permission holds.)
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let locked = dir("m-locked");
        std::fs::create_dir_all(&locked).unwrap();
        std::fs::set_permissions(&locked, std::fs::Permissions::from_mode(0o000)).unwrap();
        if std::fs::read_dir(&locked).is_err() {
            fails(&merge(&[&locked]), 1, &["cannot read", locked.to_str().unwrap()]);
        }
        std::fs::set_permissions(&locked, std::fs::Permissions::from_mode(0o755)).unwrap();
    }
    // A damaged line: the file and line, and how to repair that shard.
    let damaged = dir("m-damaged");
    std::fs::create_dir_all(&damaged).unwrap();
    let mut l = lines(&parts(&b, "crb-vs-snr"));
    l[2] = "{\"unit\": 3, \"rows\": [}\n".into();
    std::fs::write(parts(&damaged, "crb-vs-snr"), l.concat()).unwrap();
    let p = parts(&damaged, "crb-vs-snr");
    fails(&merge(&[&a, &damaged]), 2, &[p.to_str().unwrap(), "line 3", "--resume --repair"]);
}

/// `quantisation --quick` (issue 15): the tidy table with its hardware columns, one row per
/// scheme and point of its own sweep, finite positive PEBs (KnownPilot below Conditional), the
/// continuous points of Rounded and Grid-aware equal (both are the continuous design), panel
/// (b)'s continuous step equal to panel (a)'s 3-bit point, a PNG and SVG, and both claims
/// decided from the CSV (not NOT CHECKABLE).
#[test]
fn quantisation_quick_run() {
    use nfloc_experiments::{Verdict, check_claims, read_table};
    let d = dir("quantisation");
    let t0 = std::time::Instant::now();
    let out = nfloc(&[
        "figure",
        "quantisation",
        "--quick",
        "--trials",
        "10",
        "--json",
        "--out",
        d.to_str().unwrap(),
    ]);
    ok(&out);
    eprintln!("quantisation --quick --trials 10: {:.1} s", t0.elapsed().as_secs_f64());
    let text = std::fs::read_to_string(d.join("quantisation.csv")).unwrap();
    assert_eq!(
        text.lines().next().unwrap(),
        "x,scheme,trials,rmse_m,rmse_ci95_lo_m,rmse_ci95_hi_m,peb_known_pilot_m,peb_conditional_m,peb_paper_style_m,peb_pilot_gain_m,peb_pilot_clock_m,sweep,phase_bits,ttd_step_s"
    );
    let rows = read_table(&d.join("quantisation.csv")).unwrap();
    let num = |r: &std::collections::BTreeMap<String, String>, k: &str| -> f64 {
        r[k].parse().unwrap_or_else(|_| panic!("{k} in {r:?}"))
    };
    // Panel (a): bits 1, 2, 3, 4, continuous (0) × 3 schemes with 10 trials; panel (b): steps
    // 0, 1, 10, 100 ps × 2 schemes, bounds only.
    let bits: Vec<_> = rows.iter().filter(|r| r["sweep"] == "phase-bits").collect();
    let steps: Vec<_> = rows.iter().filter(|r| r["sweep"] == "ttd-step").collect();
    assert_eq!((bits.len(), steps.len(), rows.len()), (15, 8, 23));
    for r in &rows {
        let (known, cond) = (num(r, "peb_known_pilot_m"), num(r, "peb_conditional_m"));
        assert!(known > 0.0 && known < cond && cond.is_finite(), "{r:?}");
    }
    for r in &bits {
        assert_eq!(r["trials"], "10", "{r:?}");
        assert!(num(r, "rmse_m") > 0.0, "{r:?}");
        assert_eq!(num(r, "phase_bits"), num(r, "x"), "{r:?}");
        assert_eq!(num(r, "ttd_step_s"), 0.0, "{r:?}");
    }
    for r in &steps {
        assert!(r["trials"] == "0" && r["rmse_m"].is_empty(), "{r:?}");
        assert_eq!(r["phase_bits"], "3", "{r:?}");
        assert!((num(r, "ttd_step_s") - 1e-12 * num(r, "x")).abs() <= 1e-24, "{r:?}");
    }
    let peb = |scheme: &str, x: &str| -> String {
        rows.iter().find(|r| r["scheme"] == scheme && r["x"] == x).unwrap()["peb_conditional_m"].clone()
    };
    assert_eq!(peb("Rounded", "0"), peb("Grid-aware", "0"));
    assert_eq!(peb("Rounded (3-bit PS)", "0"), peb("Rounded", "3"));
    assert_eq!(peb("Grid-aware (3-bit PS)", "0"), peb("Grid-aware", "3"));
    assert!(std::fs::read(d.join("quantisation.png")).unwrap().starts_with(b"\x89PNG\r\n\x1a\n"));
    assert!(std::fs::read_to_string(d.join("quantisation.svg")).unwrap().contains("<svg"));
    let rep = check_claims(&d).unwrap();
    for id in ["C14a", "C14b"] {
        let c = rep.claims.iter().find(|c| c.id == id).unwrap();
        assert_ne!(c.verdict(), Verdict::NotCheckable, "{id}: {}", c.ours());
    }
}

/// `bounds-ladder --quick`: 5 SNRs × 3 estimators on ps-focus, the four bounds in ladder order
/// with the magnitudes of docs/model.md §11, its claim C15 holding, a parts line from before the
/// pilot bounds refused as damaged, and its pictures.
#[test]
fn bounds_ladder_quick_orders_the_bounds_and_decides_its_claim() {
    let d = dir("ladder");
    let ds = d.to_str().unwrap();
    let out = nfloc(&["figure", "bounds-ladder", "--quick", "--trials", "2", "--json", "--out", ds]);
    ok(&out);
    let rows = nfloc_experiments::read_table(&d.join("bounds-ladder.csv")).unwrap();
    assert_eq!(rows.len(), 15);
    let num = |r: &std::collections::BTreeMap<String, String>, k: &str| -> f64 {
        r[k].parse().unwrap_or_else(|_| panic!("{k} = {:?}", r[k]))
    };
    for r in &rows {
        let b = ["peb_known_pilot_m", "peb_pilot_gain_m", "peb_pilot_clock_m", "peb_conditional_m"]
            .map(|k| num(r, k));
        assert!(b.windows(2).all(|w| w[0] < w[1]), "ladder out of order: {r:?}");
        if r["x"] == "0" {
            // docs/model.md §11 (ps-focus on user 0, 0 dB, user-averaged; 4 digits there):
            // 3.527e-4, 3.601e-4, 0.2400, 0.2480 m. 1e-3 relative: the rounding of 4 digits.
            for (v, want) in b.iter().zip([3.527e-4, 3.601e-4, 0.2400, 0.2480]) {
                assert!((v / want - 1.0).abs() < 1e-3, "{v} vs {want} in {r:?}");
            }
        }
        assert_eq!(r["trials"], "2");
        assert!(num(r, "rmse_m") > 0.0);
    }
    // The three estimators are those of `nfloc locate` on the same trials (seed 1, trials 0 and
    // 1): one pilot-gain run reports Algorithm 1 and its pilot-clock stage on the same trials.
    // 1e-12 relative: the two RMSE accumulators add the same squares in another order.
    let loc = nfloc(&[
        "locate",
        "--analog",
        "ps-focus",
        "--snr-db",
        "0",
        "--trials",
        "2",
        "--estimator",
        "pilot-gain",
        "--json",
    ]);
    ok(&loc);
    let j: serde_json::Value = serde_json::from_slice(&loc.stdout).unwrap();
    for (scheme, want) in [
        ("Algorithm 1 (ps-focus)", &j["algorithm1_same_trials"]["rmse_m"]),
        ("pilot-clock (ps-focus)", &j["pilot_clock_stage"]["rmse_m"]),
        ("pilot-gain (ps-focus)", &j["rmse_m"]),
    ] {
        let r = rows.iter().find(|r| r["x"] == "0" && r["scheme"] == scheme).unwrap();
        let (got, want) = (num(r, "rmse_m"), want.as_f64().unwrap());
        assert!((got / want - 1.0).abs() < 1e-12, "{scheme}: figure {got} vs locate {want}");
    }
    let rep = nfloc_experiments::check_claims(&d).unwrap();
    let c15 = rep.claims.iter().find(|c| c.id == "C15").expect("C15");
    assert_eq!(c15.verdict(), nfloc_experiments::Verdict::Holds, "{}", c15.ours());
    assert!(c15.data.contains("synchronisation"), "{}", c15.data);
    for ext in ["png", "svg"] {
        assert!(std::fs::metadata(d.join(format!("bounds-ladder.{ext}"))).unwrap().len() > 1000);
    }
    // A unit line without the pilot bounds (written before they existed) is damaged, not read
    // as empty pilot cells: --resume refuses it and names the field.
    let mut l = lines(&parts(&d, "bounds-ladder"));
    l[1] = l[1].replacen(",\"peb_pilot_gain_m\":", ",\"old_field\":", 1);
    std::fs::write(parts(&d, "bounds-ladder"), l.concat()).unwrap();
    let again = nfloc(&["figure", "bounds-ladder", "--quick", "--trials", "2", "--resume", "--out", ds]);
    fails(&again, 2, &["line 2", "peb_pilot_gain_m"]);
}

/// The `nfloc crb --json` rows of a scenario file `toml` at its SNR with `--analog analog`:
/// `(bound, user-averaged PEB, per-user PEBs)`.
fn crb_rows(d: &Path, toml: &str, analog: &str) -> Vec<(String, f64, Vec<f64>)> {
    let cfg = d.join("scenario.toml");
    std::fs::write(&cfg, toml).unwrap();
    let out = nfloc(&["crb", "--config", cfg.to_str().unwrap(), "--analog", analog, "--json"]);
    ok(&out);
    String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| {
            let j: serde_json::Value = serde_json::from_str(l).unwrap();
            let per = j["peb_per_user_m"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
            (j["bound"].as_str().unwrap().to_string(), j["peb_user_mean_m"].as_f64().unwrap(), per)
        })
        .collect()
}

/// `near-far --quick`: 10 ranges × 4 arrays, bounds only; the linear ps-focus and the planar
/// fully digital rows at 10 m are what `nfloc crb` gives for the same scenario files; C16 and
/// C17 hold; the pictures exist.
#[test]
fn near_far_quick_matches_crb_and_decides_its_claims() {
    let d = dir("near-far");
    let ds = d.to_str().unwrap();
    ok(&nfloc(&["figure", "near-far", "--quick", "--out", ds]));
    let rows = nfloc_experiments::read_table(&d.join("near-far.csv")).unwrap();
    assert_eq!(rows.len(), 40);
    let xs: Vec<&str> = rows.iter().take(10).map(|r| r["x"].as_str()).collect();
    assert_eq!(xs, ["1", "1.778", "3.162", "5.623", "10", "17.78", "31.62", "32.54", "56.23", "65.07"]);
    let num = |r: &std::collections::BTreeMap<String, String>, k: &str| -> f64 { r[k].parse().unwrap() };
    for r in &rows {
        assert!(num(r, "peb_known_pilot_m") < num(r, "peb_conditional_m"), "{r:?}");
        assert!(r["rmse_m"].is_empty() && r["trials"] == "0", "{r:?}");
    }
    let users = "[[users]]\nrange_m = 10.0\nangle_rad = 1.0471975511965976\n\n[[users]]\nrange_m = 10.0\nangle_rad = 0.7853981633974483\n";
    for (scheme, array, analog) in [
        ("linear 256 × 1 (ps-focus)", "", "ps-focus"),
        ("planar 64 × 4 (fully digital)", "[array]\nelements = 64\nrows = 4\n\n", "fully-digital"),
    ] {
        let want = crb_rows(&d, &format!("{array}{users}"), analog);
        let r = rows.iter().find(|r| r["x"] == "10" && r["scheme"] == scheme).unwrap();
        for (bound, col) in [("known-pilot", "peb_known_pilot_m"), ("conditional", "peb_conditional_m")] {
            let w = want.iter().find(|w| w.0 == bound).unwrap().1;
            // 1e-12 relative: the same computation, printed through two text formats.
            assert!((num(r, col) / w - 1.0).abs() < 1e-12, "{scheme} {bound}: {} vs {w}", num(r, col));
        }
    }
    let rep = nfloc_experiments::check_claims(&d).unwrap();
    for id in ["C16", "C17"] {
        let c = rep.claims.iter().find(|c| c.id == id).unwrap();
        assert_eq!(c.verdict(), nfloc_experiments::Verdict::Holds, "{id}: {}", c.ours());
    }
    for ext in ["png", "svg"] {
        assert!(std::fs::metadata(d.join(format!("near-far.{ext}"))).unwrap().len() > 1000);
    }
}

/// `planar --quick --trials 2`: 5 SNRs × 4 arrays; per user both bounds, their mean is the
/// user-averaged column, the 64 × 4 row at −10 dB is `nfloc crb` of the same scenario (user 1 at
/// 0.2 rad), and the linear row's user 1 is that user rotated into the plane
/// (`θ' = asin(cos φ sin θ)`); the linear row's RMSEs combine to the tidy RMSE.
#[test]
fn planar_quick_has_per_user_bounds_of_crb() {
    let d = dir("planar");
    let ds = d.to_str().unwrap();
    ok(&nfloc(&["figure", "planar", "--quick", "--trials", "2", "--out", ds]));
    let rows = nfloc_experiments::read_table(&d.join("planar.csv")).unwrap();
    assert_eq!(rows.len(), 20);
    let num = |r: &std::collections::BTreeMap<String, String>, k: &str| -> f64 {
        r[k].parse().unwrap_or_else(|_| panic!("{k} = {:?}", r[k]))
    };
    for r in &rows {
        for (mean, per) in [
            ("peb_known_pilot_m", ["peb_known_pilot_u0_m", "peb_known_pilot_u1_m"]),
            ("peb_conditional_m", ["peb_conditional_u0_m", "peb_conditional_u1_m"]),
        ] {
            let m = 0.5 * (num(r, per[0]) + num(r, per[1]));
            // 1e-12 relative: (a + b)/2 against the library's own sum, rounded differently.
            assert!((m / num(r, mean) - 1.0).abs() < 1e-12, "{mean}: {r:?}");
        }
        // docs/model.md §9: RMSE = (1/K) Σ_k RMSE_k; 1e-12 relative (two summation orders).
        let m = 0.5 * (num(r, "rmse_u0_m") + num(r, "rmse_u1_m"));
        assert!((m / num(r, "rmse_m") - 1.0).abs() < 1e-12, "{r:?}");
        assert_eq!(r["trials"], "2");
    }
    let users = |th1: f64, phi1: f64| {
        format!(
            "[[users]]\nrange_m = 8.0\nangle_rad = 1.0471975511965976\n\n[[users]]\nrange_m = 8.0\nangle_rad = {th1:?}\nelevation_rad = {phi1:?}\n"
        )
    };
    let th = std::f64::consts::FRAC_PI_4;
    let rotated = (0.2f64.cos() * th.sin()).asin();
    for (scheme, toml) in [
        (
            "64 × 4",
            format!("[array]\nelements = 64\nrows = 4\n\n[signal]\nsnr_db = -10.0\n\n{}", users(th, 0.2)),
        ),
        ("256 × 1", format!("[signal]\nsnr_db = -10.0\n\n{}", users(rotated, 0.0))),
    ] {
        let want = crb_rows(&d, &toml, "ps-focus");
        let r = rows.iter().find(|r| r["x"] == "-10" && r["scheme"] == scheme).unwrap();
        for (bound, b) in [("known-pilot", "known_pilot"), ("conditional", "conditional")] {
            let w = &want.iter().find(|w| w.0 == bound).unwrap().2;
            for (k, wk) in w.iter().enumerate() {
                let got = num(r, &format!("peb_{b}_u{k}_m"));
                assert!((got / wk - 1.0).abs() < 1e-12, "{scheme} {bound} user {k}: {got} vs {wk}");
            }
        }
    }
    // The 64 × 4 RMSE at 20 dB is `nfloc locate`'s on the same scenario, seed and trials (the same
    // 3-D Algorithm 1 through two callers). 1e-6 relative: the two differ by 4e-9 relative
    // (measured; not bit-identical, unexplained), a different trial or setting by O(1).
    let cfg = d.join("scenario.toml");
    std::fs::write(&cfg, format!("[array]\nelements = 64\nrows = 4\n\n{}", users(th, 0.2))).unwrap();
    let loc = nfloc(&[
        "locate",
        "--config",
        cfg.to_str().unwrap(),
        "--analog",
        "ps-focus",
        "--snr-db",
        "20",
        "--trials",
        "2",
        "--json",
    ]);
    ok(&loc);
    let j: serde_json::Value = serde_json::from_slice(&loc.stdout).unwrap();
    let r = rows.iter().find(|r| r["x"] == "20" && r["scheme"] == "64 × 4").unwrap();
    for (col, want) in [
        ("rmse_m", j["rmse_m"].as_f64().unwrap()),
        ("rmse_u0_m", j["rmse_per_user_m"][0].as_f64().unwrap()),
        ("rmse_u1_m", j["rmse_per_user_m"][1].as_f64().unwrap()),
    ] {
        assert!((num(r, col) / want - 1.0).abs() < 1e-6, "{col}: figure {} vs locate {want}", num(r, col));
    }
    for ext in ["png", "svg"] {
        assert!(std::fs::metadata(d.join(format!("planar.{ext}"))).unwrap().len() > 1000);
    }
}
