//! `nfloc reproduce` on the smallest run (`--quick --trials 2`): every figure
//! is run, writes its CSV (the header and row count of docs/figures.md, finite numbers where a
//! number must be), its JSON run record, PNG and SVG, and `index.html` / `README.md` list them all;
//! resumed, every figure reuses all its units and rewrites the same CSV bytes.

use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;

use nfloc_experiments::{Figure, read_table};

const TRIALS: usize = 2;

const TABLE: [&str; 11] = [
    "x",
    "scheme",
    "trials",
    "rmse_m",
    "rmse_ci95_lo_m",
    "rmse_ci95_hi_m",
    "peb_known_pilot_m",
    "peb_conditional_m",
    "peb_paper_style_m",
    "peb_pilot_gain_m",
    "peb_pilot_clock_m",
];

fn header(p: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(p).unwrap();
    text.lines().next().unwrap().split(',').map(str::to_string).collect()
}

/// A cell that must hold a positive finite number.
fn pos(row: &BTreeMap<String, String>, key: &str, fig: &str) -> f64 {
    let v: f64 = row[key].parse().unwrap_or_else(|_| panic!("{fig}: {key} = {:?} in {row:?}", row[key]));
    assert!(v.is_finite() && v > 0.0, "{fig}: {key} = {v} in {row:?}");
    v
}

fn check_table(fig: &str, rows: &[BTreeMap<String, String>], xs: usize, schemes: usize, trials: usize) {
    assert_eq!(rows.len(), xs * schemes, "{fig}: rows");
    for r in rows {
        assert_eq!(r["trials"], trials.to_string(), "{fig}: {r:?}");
        let (known, cond) = (pos(r, "peb_known_pilot_m", fig), pos(r, "peb_conditional_m", fig));
        // The estimator-matched bound never beats the known-pilot one (docs/model.md §7).
        assert!(known < cond, "{fig}: KnownPilot {known} >= Conditional {cond} in {r:?}");
        if trials == 0 {
            assert!(r["rmse_m"].is_empty() && r["rmse_ci95_lo_m"].is_empty(), "{fig}: {r:?}");
        } else {
            let rmse = pos(r, "rmse_m", fig);
            let lo: f64 = r["rmse_ci95_lo_m"].parse().unwrap();
            let hi = pos(r, "rmse_ci95_hi_m", fig);
            assert!(lo >= 0.0 && lo <= rmse && rmse <= hi, "{fig}: interval {lo} {rmse} {hi}");
        }
        // The paper-style CRB and the pilot bounds exist for every fixed setting, not for
        // Algorithm 2; the ladder is ordered (docs/model.md §11; 1e-12 relative: rounding of
        // the exact ties, which Table I does not have).
        if r["scheme"].starts_with("Alternating") {
            for k in ["peb_paper_style_m", "peb_pilot_gain_m", "peb_pilot_clock_m"] {
                assert!(r[k].is_empty(), "{fig}: {k} in {r:?}");
            }
        } else {
            pos(r, "peb_paper_style_m", fig);
            let (pg, pc) = (pos(r, "peb_pilot_gain_m", fig), pos(r, "peb_pilot_clock_m", fig));
            let tol = 1.0 + 1e-12;
            assert!(known <= pg * tol && pg <= pc * tol && pc <= cond * tol, "{fig}: ladder in {r:?}");
        }
    }
    let names: std::collections::BTreeSet<&str> = rows.iter().map(|r| r["scheme"].as_str()).collect();
    assert_eq!(names.len(), schemes, "{fig}: schemes {names:?}");
}

/// The per-user cells of `planar.csv` that must hold a positive number.
const USER_KEYS: [&str; 7] = [
    "rmse_m",
    "peb_known_pilot_u0_m",
    "peb_conditional_u0_m",
    "rmse_u0_m",
    "peb_known_pilot_u1_m",
    "peb_conditional_u1_m",
    "rmse_u1_m",
];

/// A bounds-only table of figures that offer KnownPilot and Conditional only: `xs × schemes`
/// rows, no trials, KnownPilot < Conditional, the other bound columns empty.
fn check_bounds_only(fig: &str, rows: &[BTreeMap<String, String>], xs: usize, schemes: usize) {
    assert_eq!(rows.len(), xs * schemes, "{fig}: rows");
    for r in rows {
        assert_eq!(r["trials"], "0", "{fig}: {r:?}");
        let (known, cond) = (pos(r, "peb_known_pilot_m", fig), pos(r, "peb_conditional_m", fig));
        assert!(known < cond, "{fig}: KnownPilot {known} >= Conditional {cond} in {r:?}");
        for k in ["rmse_m", "peb_paper_style_m", "peb_pilot_gain_m", "peb_pilot_clock_m"] {
            assert!(r[k].is_empty(), "{fig}: {k} in {r:?}");
        }
    }
    let names: std::collections::BTreeSet<&str> = rows.iter().map(|r| r["scheme"].as_str()).collect();
    assert_eq!(names.len(), schemes, "{fig}: schemes {names:?}");
}

#[test]
fn reproduce_runs_every_figure_and_lists_them() {
    let d = std::env::temp_dir().join(format!("nfloc-reproduce-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    let t0 = std::time::Instant::now();
    let trials = TRIALS.to_string();
    let reproduce = |extra: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_nfloc"))
            .args(["reproduce", "--quick", "--trials", &trials, "--threads", "2", "--json", "--out"])
            .arg(&d)
            .args(extra)
            .env_remove("NFLOC_TEST_ABORT_AFTER_UNITS")
            .output()
            .unwrap()
    };
    let out = reproduce(&[]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    eprintln!("reproduce --quick --trials {TRIALS}: {:.1} s", t0.elapsed().as_secs_f64());
    // One JSON report per figure, in the order of Figure::ALL, each complete.
    let reports: Vec<serde_json::Value> =
        String::from_utf8(out.stdout).unwrap().lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(reports.len(), Figure::ALL.len());
    for (r, f) in reports.iter().zip(Figure::ALL) {
        assert_eq!(r["figure"], f.name());
        assert_eq!(r["complete"], true, "{r}");
    }
    // Resumed, every figure finds all its units usable (the parts-file checks accept every
    // figure's records) and runs none.
    let csvs = |d: &Path| -> Vec<Vec<u8>> {
        Figure::ALL.iter().map(|f| std::fs::read(d.join(format!("{}.csv", f.name()))).unwrap()).collect()
    };
    let before = csvs(&d);
    let again = reproduce(&["--resume"]);
    assert!(again.status.success(), "{}", String::from_utf8_lossy(&again.stderr));
    let resumed: Vec<serde_json::Value> =
        String::from_utf8(again.stdout).unwrap().lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(resumed.len(), Figure::ALL.len());
    for (r, first) in resumed.iter().zip(&reports) {
        assert_eq!(r["ran_units"], 0, "{r}");
        assert_eq!(r["reused_units"], first["ran_units"], "{r}");
    }
    assert!(csvs(&d) == before, "a resumed complete run rewrote a CSV with other bytes");
    let index = std::fs::read_to_string(d.join("index.html")).expect("index.html");
    let readme = std::fs::read_to_string(d.join("README.md")).expect("README.md");
    // Each figure's run time, from its run record (nfloc_experiments::run_time).
    for (what, text) in [("index.html", &index), ("README.md", &readme)] {
        assert_eq!(text.matches("Run time: ").count(), Figure::ALL.len(), "{what}");
    }
    for f in Figure::ALL {
        let n = f.name();
        for ext in ["csv", "npz", "json", "png", "svg"] {
            let p = d.join(format!("{n}.{ext}"));
            assert!(
                std::fs::metadata(&p).map(|m| m.len() > 0).unwrap_or(false),
                "{} missing or empty",
                p.display()
            );
        }
        assert!(
            std::fs::read(d.join(format!("{n}.png"))).unwrap().starts_with(b"\x89PNG\r\n\x1a\n"),
            "{n}.png"
        );
        assert!(std::fs::read_to_string(d.join(format!("{n}.svg"))).unwrap().contains("<svg"), "{n}.svg");
        for (what, text) in [("index.html", &index), ("README.md", &readme)] {
            assert!(
                text.contains(&format!("{n}.png"))
                    && text.contains(&format!("{n}.csv"))
                    && text.contains(&format!("{n}.npz")),
                "{what} lacks {n}"
            );
        }
        let meta: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(d.join(format!("{n}.json"))).unwrap()).unwrap();
        assert_eq!(meta["figure"], n);
        assert!(meta["seconds"].as_f64().is_some_and(|s| s.is_finite() && s >= 0.0), "{n}: {meta}");
        assert!(meta["spec"]["units"].as_u64().is_some_and(|u| u > 0), "{n}: {meta}");
        let csv = d.join(format!("{n}.csv"));
        let rows = read_table(&csv).unwrap();
        match f {
            // 5 SNRs × 6 schemes (docs/figures.md).
            Figure::CrbVsSnr => {
                assert_eq!(header(&csv), TABLE);
                check_table(n, &rows, 5, 6, 0);
            }
            // The six schemes and the two pilot estimators on the Optimal setting.
            Figure::RmseVsSnr => {
                assert_eq!(header(&csv), TABLE);
                check_table(n, &rows, 5, 8, TRIALS);
            }
            // 5 SNRs × Algorithm 1, pilot-clock, pilot-gain on ps-focus.
            Figure::BoundsLadder => {
                assert_eq!(header(&csv), TABLE);
                check_table(n, &rows, 5, 3, TRIALS);
            }
            // N_t ∈ {2, 8, 32} and M ∈ {1, 4, 12} × 3 schemes.
            Figure::RmseVsNt | Figure::RmseVsM => {
                assert_eq!(header(&csv), TABLE);
                check_table(n, &rows, 3, 3, TRIALS);
                let xs: Vec<&str> = rows.iter().take(3).map(|r| r["x"].as_str()).collect();
                let want = if f == Figure::RmseVsNt { ["2", "8", "32"] } else { ["1", "4", "12"] };
                assert_eq!(xs, want, "{n}");
            }
            // Iterations 0..3 × 12 schemes (7 of the paper, 5 of issue 17).
            Figure::Convergence => {
                assert_eq!(header(&csv), TABLE);
                check_table(n, &rows, 4, 12, TRIALS);
            }
            // 50 × 50 cells of 0.4 m, x ∈ (0, 20], y ∈ [−10, 10], every PEB finite.
            Figure::Heatmap => {
                assert_eq!(header(&csv), ["x_m", "y_m", "scheme", "peb_known_pilot_m", "peb_conditional_m"]);
                assert_eq!(rows.len(), 2500);
                for (i, r) in rows.iter().enumerate() {
                    let (x, y): (f64, f64) = (r["x_m"].parse().unwrap(), r["y_m"].parse().unwrap());
                    let (xi, yi) = (i / 50, i % 50);
                    assert!((x - (0.2 + 0.4 * xi as f64)).abs() < 1e-9, "cell {i}: x {x}");
                    assert!((y - (-9.8 + 0.4 * yi as f64)).abs() < 1e-9, "cell {i}: y {y}");
                    let (k, c) = (pos(r, "peb_known_pilot_m", n), pos(r, "peb_conditional_m", n));
                    assert!(k < c, "cell {i}: {k} {c}");
                }
            }
            // Algorithm 2: steps 0..5, both users; Algorithm 1: its AP steps (at most 6).
            Figure::Track => {
                assert_eq!(header(&csv), ["step", "scheme", "user", "x_m", "y_m", "error_m"]);
                let mut per: BTreeMap<String, Vec<(usize, usize)>> = BTreeMap::new();
                for r in &rows {
                    for k in ["x_m", "y_m"] {
                        assert!(r[k].parse::<f64>().is_ok_and(f64::is_finite), "{r:?}");
                    }
                    let e: f64 = r["error_m"].parse().unwrap();
                    assert!(e.is_finite() && e >= 0.0, "{r:?}");
                    per.entry(r["scheme"].clone())
                        .or_default()
                        .push((r["step"].parse().unwrap(), r["user"].parse().unwrap()));
                }
                assert_eq!(per.len(), 2, "{per:?}");
                for (s, steps) in &per {
                    let n_steps = steps.len() / 2;
                    let want: Vec<(usize, usize)> = (0..n_steps).flat_map(|t| [(t, 0), (t, 1)]).collect();
                    assert_eq!(steps, &want, "{s}");
                    assert!((1..=6).contains(&n_steps), "{s}: {n_steps} steps");
                }
                assert_eq!(per["Algorithm 2"].len(), 12);
            }
            // Bits 1–4 and continuous × 3 schemes with trials, 4 TTD steps × 2 schemes without;
            // the tidy columns then the hardware of each row.
            Figure::Quantisation => {
                let mut want: Vec<&str> = TABLE.to_vec();
                want.extend(["sweep", "phase_bits", "ttd_step_s"]);
                assert_eq!(header(&csv), want);
                let (bits, steps): (Vec<_>, Vec<_>) =
                    rows.iter().cloned().partition(|r| r["sweep"] == "phase-bits");
                check_table(n, &bits, 5, 3, TRIALS);
                check_table(n, &steps, 4, 2, 0);
            }
            // 10 ranges × 4 arrays (planar ones among them): KnownPilot and Conditional only
            // (the paper-style and pilot bounds are not computed for planar arrays).
            Figure::NearFar => {
                assert_eq!(header(&csv), TABLE);
                check_bounds_only(n, &rows, 10, 4);
            }
            // 5 SNRs × 4 arrays, the tidy columns then per user its two bounds and RMSE.
            Figure::Planar => {
                let mut want: Vec<&str> = TABLE.to_vec();
                want.extend(nfloc_experiments::figures::planar::USER_COLUMNS);
                assert_eq!(header(&csv), want);
                assert_eq!(rows.len(), 20, "{n}");
                for r in &rows {
                    assert_eq!(r["trials"], TRIALS.to_string(), "{n}: {r:?}");
                    let (known, cond) = (pos(r, "peb_known_pilot_m", n), pos(r, "peb_conditional_m", n));
                    assert!(known < cond, "{n}: {r:?}");
                    for k in USER_KEYS {
                        pos(r, k, n);
                    }
                }
            }
        }
    }
}
