//! Golden outputs: small runs of the CLI compared with files stored in `tests/data/golden/`
//! (PROVENANCE.md there: the commands and the commit that made them). A refactoring that is meant
//! to change no number must leave them byte-identical; a change that is meant to change numbers
//! regenerates them with the commands of PROVENANCE.md and says why in its commit.

use std::path::{Path, PathBuf};
use std::process::Command;

fn golden(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/golden").join(name)
}

fn out_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("nfloc-golden-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn nfloc(args: &[&str]) {
    let out = Command::new(env!("CARGO_BIN_EXE_nfloc")).args(args).output().expect("run nfloc");
    assert!(out.status.success(), "nfloc {args:?} failed: {}", String::from_utf8_lossy(&out.stderr));
}

fn read(p: &Path) -> Vec<u8> {
    std::fs::read(p).unwrap_or_else(|e| panic!("cannot read {}: {e}", p.display()))
}

/// The first differing line, for the failure message.
fn first_difference(got: &[u8], want: &[u8]) -> String {
    let (g, w) = (String::from_utf8_lossy(got), String::from_utf8_lossy(want));
    for (i, (a, b)) in g.lines().zip(w.lines()).enumerate() {
        if a != b {
            return format!("line {}:\n  got  {a}\n  want {b}", i + 1);
        }
    }
    format!("{} lines vs {} lines", g.lines().count(), w.lines().count())
}

fn assert_csv_golden(args: &[&str], stem: &str) {
    let d = out_dir(stem);
    let mut a = args.to_vec();
    a.extend(["--out", d.to_str().unwrap()]);
    nfloc(&a);
    let got = read(&d.join(format!("{stem}.csv")));
    let want = read(&golden(&format!("{stem}.csv")));
    assert!(got == want, "{stem}.csv differs from its golden file: {}", first_difference(&got, &want));
    let _ = std::fs::remove_dir_all(&d);
}

/// CRB vs SNR, quick: the paper-objective and phase-only designs (beamfocus), the random
/// setting, and every bound (fim-crb, both Fisher informations, expected and paper-style).
#[test]
fn crb_vs_snr_quick_is_byte_identical_to_golden() {
    assert_csv_golden(&["figure", "crb-vs-snr", "--quick"], "crb-vs-snr");
}

/// RMSE vs M, quick, 2 trials per point: synthesis, Algorithm 1 (coarse search, projections,
/// Newton), matching and the RMSE over users.
#[test]
fn rmse_vs_m_two_trials_is_byte_identical_to_golden() {
    assert_csv_golden(&["figure", "rmse-vs-m", "--quick", "--trials", "2"], "rmse-vs-m");
}

/// A Conditional-PEB design (two rounds): the Conditional objective's basis, projection and
/// gradient, the PS and TTD steps. Compared as JSON values (so every `f64` exactly) without the
/// two fields that change from run to run or release to release (`design_seconds`,
/// `nfloc_version`).
#[test]
fn conditional_design_is_identical_to_golden() {
    let d = out_dir("design");
    std::fs::create_dir_all(&d).unwrap();
    let f = d.join("design.json");
    nfloc(&["design", "--objective", "peb-conditional", "--max-rounds", "2", "--out", f.to_str().unwrap()]);
    let parse = |p: &Path| -> serde_json::Value {
        let mut v: serde_json::Value = serde_json::from_slice(&read(p)).expect("an analog file is JSON");
        let meta = v["metadata"].as_object_mut().expect("the analog file has metadata");
        for volatile in ["design_seconds", "nfloc_version"] {
            assert!(meta.remove(volatile).is_some(), "metadata field {volatile} missing");
        }
        v
    };
    let (got, want) = (parse(&f), parse(&golden("design-peb-conditional.json")));
    // Table I: N = 256 phases, N_d = 8 rows of N_t = 16 delays (a golden file of the wrong shape
    // fails here).
    assert_eq!(want["phases_rad"].as_array().map(Vec::len), Some(256));
    assert_eq!(want["delays_s"].as_array().map(Vec::len), Some(8));
    assert_eq!(want["delays_s"][0].as_array().map(Vec::len), Some(16));
    assert!(got == want, "the design differs from its golden file:\n got  {got}\n want {want}");
    let _ = std::fs::remove_dir_all(&d);
}
