//! The claims on synthetic run folders: claims that hold, that do not hold, that are within the
//! Monte Carlo noise of their thresholds, missing series, missing and unparsable CSV files; the
//! report pages; `nfloc claims DIR` and its exit codes.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use nfloc_experiments::{
    ClaimResult, ClaimsError, ClaimsReport, Verdict, check_claims, claims_text, report_pages,
};

const HEADER: &str = "x,scheme,trials,rmse_m,rmse_ci95_lo_m,rmse_ci95_hi_m,peb_known_pilot_m,peb_conditional_m,peb_paper_style_m,peb_pilot_gain_m,peb_pilot_clock_m\n";

/// One tidy row: x, scheme, RMSE and its standard error, the PEBs (known, conditional, paper),
/// the pilot PEBs (pilot-gain, pilot-clock).
#[derive(Clone)]
struct Row {
    x: f64,
    scheme: String,
    rmse: Option<f64>,
    se: f64,
    pebs: [Option<f64>; 3],
    pilot: [Option<f64>; 2],
}

fn r(x: f64, scheme: &str, rmse: f64) -> Row {
    // 1 % standard errors: small against every margin of the passing folder below.
    Row { x, scheme: scheme.into(), rmse: Some(rmse), se: 0.01 * rmse, pebs: [None; 3], pilot: [None; 2] }
}

/// Sets the RMSE of the first line starting with `prefix` to `rmse ± se` (with its interval).
fn set_rmse(text: &str, prefix: &str, rmse: f64, se: f64) -> String {
    let t = set_field(text, prefix, 3, &format!("{rmse:e}"));
    let t = set_field(&t, prefix, 4, &format!("{:e}", (rmse - 1.96 * se).max(0.0)));
    set_field(&t, prefix, 5, &format!("{:e}", rmse + 1.96 * se))
}

/// Replaces field `i` of the first line starting with `prefix`.
fn set_field(text: &str, prefix: &str, i: usize, value: &str) -> String {
    let mut done = false;
    let lines: Vec<String> = text
        .lines()
        .map(|l| {
            if !done && l.starts_with(prefix) {
                done = true;
                let mut f: Vec<&str> = l.split(',').collect();
                f[i] = value;
                f.join(",")
            } else {
                l.to_string()
            }
        })
        .collect();
    assert!(done, "no line starts with {prefix}");
    lines.join("\n") + "\n"
}

fn tidy(rows: &[Row]) -> String {
    let f = |v: Option<f64>| v.map_or(String::new(), |v| format!("{v:e}"));
    let mut s = HEADER.to_string();
    for row in rows {
        let (lo, hi) = match row.rmse {
            Some(m) => (Some((m - 1.96 * row.se).max(0.0)), Some(m + 1.96 * row.se)),
            None => (None, None),
        };
        s += &format!(
            "{},{},20,{},{},{},{},{},{},{},{}\n",
            row.x,
            row.scheme,
            f(row.rmse),
            f(lo),
            f(hi),
            f(row.pebs[0]),
            f(row.pebs[1]),
            f(row.pebs[2]),
            f(row.pilot[0]),
            f(row.pilot[1])
        );
    }
    s
}

/// A folder in which every claim holds by a wide margin.
fn passing_files() -> Vec<(&'static str, String)> {
    // Heatmap: the focal point (8 m, π/4) = (5.657, 5.657) m has the smallest PEB of the 6–10 m
    // annulus, 100x below the median.
    let heat = "x_m,y_m,scheme,peb_known_pilot_m,peb_conditional_m\n\
                5.65,5.65,Optimal (focal point),1e-4,1e-2\n\
                9,0,Optimal (focal point),1e-2,1\n\
                0.5,-8,Optimal (focal point),2e-2,1\n\
                7,3,Optimal (focal point),,\n\
                1,1,Optimal (focal point),1e-6,1e-4\n"
        .to_string();
    let track = "step,scheme,user,x_m,y_m,error_m\n\
                 0,Algorithm 1 (Optimal),0,1,1,1e-1\n0,Algorithm 1 (Optimal),1,1,1,2e-1\n\
                 1,Algorithm 1 (Optimal),0,1,1,1e-1\n1,Algorithm 1 (Optimal),1,1,1,2e-1\n\
                 0,Algorithm 2,0,1,1,1e0\n0,Algorithm 2,1,1,1,1.5e0\n\
                 1,Algorithm 2,0,1,1,1e-1\n1,Algorithm 2,1,1,1,1e-1\n"
        .to_string();
    let mut conv = Vec::new();
    for (i, (a, s)) in [(1.0, 0.5), (0.5, 0.2), (0.3, 0.1), (0.05, 0.05)].iter().enumerate() {
        let x = i as f64;
        conv.push(r(x, "Alternating", *a));
        conv.push(r(x, "Alternating (sigma = 0.5 m)", *s));
        conv.push(r(x, "Random", 1.1));
        conv.push(r(x, "Optimal", 0.045));
    }
    // The robust series (ours, issue 17) over iterations 0..5, and their reference.
    let robust: [(&str, [f64; 6]); 4] = [
        ("Alternating robust (sigma = 0 m)", [0.04, 0.04, 0.041, 0.04, 0.04, 0.04]),
        ("Alternating robust (sigma = 0.5 m)", [0.3, 0.1, 0.05, 0.045, 0.042, 0.042]),
        ("Alternating robust (sigma = 1 m)", [0.6, 0.2, 0.08, 0.05, 0.042, 0.042]),
        ("Alternating robust (random start)", [1.0, 0.3, 0.1, 0.05, 0.042, 0.042]),
    ];
    for (s, v) in robust {
        for (i, v) in v.into_iter().enumerate() {
            conv.push(r(i as f64, s, v));
        }
    }
    conv.push(r(0.0, "Optimal (peb-conditional)", 0.04));
    let mut snr = Vec::new();
    let mut crb = Vec::new();
    // (scheme, RMSE at -20, 0, 20 dB, Conditional PEB at 20 dB)
    let table: [(&str, [f64; 3], f64); 6] = [
        ("Optimal", [3.0, 0.5, 0.01], 0.0095),
        ("Random", [10.0, 2.0, 0.03], 0.028),
        ("Phase-only", [5.0, 1.0, 0.02], 0.019),
        ("Single-carrier", [6.0, 3.0, 0.05], 0.045),
        ("Optimal 2", [5.0, 1.0, 0.1], 0.09),
        ("Phase-only 2", [5.2, 0.95, 0.1], 0.09),
    ];
    for (s, v, cond) in table {
        for (i, x) in [-20.0, 0.0, 20.0].into_iter().enumerate() {
            let pebs = [Some(0.99 * cond), Some(cond), Some(0.98 * cond)];
            let pilot = [Some(0.992 * cond), Some(0.995 * cond)];
            snr.push(Row { pebs, pilot, ..r(x, s, v[i]) });
            crb.push(Row { x, scheme: s.into(), rmse: None, se: 0.0, pebs, pilot });
            if s == "Optimal" {
                // The pilot estimators on the Optimal setting at their own bounds (C8d, C8e).
                let pilot_rows =
                    [("Optimal (pilot-gain)", 0.992 * cond), ("Optimal (pilot-clock)", 0.995 * cond)];
                for (p, own) in pilot_rows {
                    snr.push(Row { pebs, pilot, ..r(x, p, if i == 2 { 1.02 * own } else { v[i] }) });
                }
            }
        }
    }
    // The bounds ladder (C15): KnownPilot 1e-4, PilotGain 1.02e-4, PilotClock 6.8e-2,
    // Conditional 7e-2 m at every SNR: synchronisation is ln(666.7) / ln(700) = 99.3 % of the
    // ladder.
    let mut ladder = Vec::new();
    for x in [-20.0, 0.0, 20.0] {
        for s in ["Algorithm 1 (ps-focus)", "pilot-clock (ps-focus)", "pilot-gain (ps-focus)"] {
            let pebs = [Some(1e-4), Some(7e-2), Some(1.6e-3)];
            ladder.push(Row { pebs, pilot: [Some(1.02e-4), Some(6.8e-2)], ..r(x, s, 0.1) });
        }
    }
    let mut nt = Vec::new();
    for (x, o, p) in [(2.0, 1.0, 0.8), (8.0, 0.5, 0.82), (32.0, 0.2, 0.79)] {
        nt.push(r(x, "Optimal", o));
        nt.push(r(x, "Random", 1.5));
        nt.push(r(x, "Phase-only", p));
    }
    let mut m = Vec::new();
    for (x, k) in [(1.0, 1.0), (4.0, 0.5), (12.0, 0.3)] {
        m.push(r(x, "Optimal (-5 dB)", k));
        m.push(r(x, "Optimal (-10 dB)", 2.0 * k));
        m.push(r(x, "Phase-only (-5 dB)", 1.5 * k));
    }
    // Quantisation: Conditional PEBs (no trials); continuous 0.25 m. Rounded loses 50, 12, 3,
    // 1 % at 1–4 bits (b10 = 3), Grid-aware 8, 4, 1, 0.4 % (b10 = 1); TTD steps at 3 bits.
    let mut quant = Vec::new();
    let bound = |x: f64, s: &str, p: f64| Row {
        x,
        scheme: s.into(),
        rmse: None,
        se: 0.0,
        pebs: [Some(0.5 * p), Some(p), Some(0.6 * p)],
        pilot: [None; 2],
    };
    for (b, rl, gl) in
        [(1.0, 0.5, 0.08), (2.0, 0.12, 0.04), (3.0, 0.03, 0.01), (4.0, 0.01, 0.004), (0.0, 0.0, 0.0)]
    {
        quant.push(bound(b, "Rounded", 0.25 * (1.0 + rl)));
        quant.push(bound(b, "Grid-aware", 0.25 * (1.0 + gl)));
        quant.push(bound(b, "PS-only (grid-aware)", 0.3 * (1.0 + gl)));
    }
    for (x, rl, gl) in [(0.0, 0.03, 0.01), (1.0, 0.2, 0.01), (10.0, 2.0, 0.05), (100.0, 2.5, 0.2)] {
        quant.push(bound(x, "Rounded (3-bit PS)", 0.25 * (1.0 + rl)));
        quant.push(bound(x, "Grid-aware (3-bit PS)", 0.25 * (1.0 + gl)));
    }
    // near-far: Conditional PEBs ∝ d² (ps-focus linear, fully digital), ∝ d³ (planar ps-focus).
    let mut near = Vec::new();
    for x in [1.0, 1.99, 4.0, 10.0, 32.53, 65.07] {
        for (s, c, p) in [
            ("linear 256 × 1 (ps-focus)", 1e-2, 2),
            ("planar 64 × 4 (ps-focus)", 40.0, 3),
            ("linear 256 × 1 (fully digital)", 2e-3, 2),
            ("planar 64 × 4 (fully digital)", 4e-2, 2),
        ] {
            near.push(bound(x, s, c * f64::powi(x, p)));
        }
    }
    vec![
        ("near-far", tidy(&near)),
        ("heatmap", heat),
        ("track", track),
        ("convergence", tidy(&conv)),
        ("rmse-vs-snr", tidy(&snr)),
        ("crb-vs-snr", tidy(&crb)),
        ("rmse-vs-nt", tidy(&nt)),
        ("rmse-vs-m", tidy(&m)),
        ("quantisation", tidy(&quant)),
        ("bounds-ladder", tidy(&ladder)),
    ]
}

fn folder(name: &str, files: &[(&str, String)]) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("nfloc-claims-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    for (n, text) in files {
        std::fs::write(dir.join(format!("{n}.csv")), text).unwrap();
    }
    dir
}

/// The passing folder with one file replaced (`None`: removed).
fn with(name: &str, file: &str, text: Option<String>) -> PathBuf {
    let files: Vec<(&str, String)> = passing_files()
        .into_iter()
        .filter_map(|(n, t)| if n == file { text.clone().map(|t| (n, t)) } else { Some((n, t)) })
        .collect();
    folder(name, &files)
}

/// The passing folder with `edit` applied to one file's text.
fn edited(name: &str, file: &str, edit: impl Fn(&str) -> String) -> PathBuf {
    let t = passing_files().into_iter().find(|(n, _)| *n == file).unwrap().1;
    let new = edit(&t);
    assert_ne!(new, t, "the edit must change {file}.csv");
    with(name, file, Some(new))
}

fn check(dir: &Path) -> ClaimsReport {
    check_claims(dir).unwrap()
}

fn claim<'a>(rep: &'a ClaimsReport, id: &str) -> &'a ClaimResult {
    rep.claims.iter().find(|c| c.id == id).unwrap_or_else(|| panic!("no claim {id}"))
}

fn assert_verdict(rep: &ClaimsReport, id: &str, want: Verdict) {
    let c = claim(rep, id);
    assert_eq!(
        c.verdict(),
        want,
        "{id}: expected {}, got {}; ours: {}",
        want.label(),
        c.verdict().label(),
        c.ours()
    );
}

const IDS: [&str; 27] = [
    "C1", "C2", "C3", "C3o", "C4", "C4o", "C5", "C5o", "C6", "C7", "C8a", "C8b", "C8c", "C8d", "C8e", "C9",
    "C10", "C11", "C12", "C13", "C14a", "C14b", "C15", "C16", "C17", "I17a", "I17b",
];

#[test]
fn every_claim_holds_on_the_passing_folder() {
    let rep = check(&folder("pass", &passing_files()));
    assert!(rep.problems.is_empty(), "{:?}", rep.problems);
    let ids: Vec<&str> = rep.claims.iter().map(|c| c.id).collect();
    assert_eq!(ids, IDS);
    for id in IDS {
        assert_verdict(&rep, id, Verdict::Holds);
    }
    // The recovered standard error: RMSE 0.01 m at 20 dB with se 1e-4 m, Conditional PEB
    // 9.5e-3 m → ratio 1.0526 ± 0.0105 (a bound adds no noise).
    let c8a = claim(&rep, "C8a");
    assert!(c8a.ours().contains("RMSE / Conditional PEB = 1.05 ± 0.011"), "{}", c8a.ours());
}

#[test]
fn claims_that_do_not_hold() {
    // Random is the best scheme at -20 dB instead of the worst.
    let dir = edited("c6", "rmse-vs-snr", |t| set_rmse(t, "-20,Random,", 1.0, 0.01));
    let rep = check(&dir);
    assert_verdict(&rep, "C6", Verdict::DoesNotHold);
    assert_verdict(&rep, "C10", Verdict::Holds);
    assert!(rep.problems.is_empty());
    // Optimal does not improve with N_t.
    let dir = edited("c12", "rmse-vs-nt", |t| set_rmse(t, "32,Optimal,", 2.0, 0.02));
    assert_verdict(&check(&dir), "C12", Verdict::DoesNotHold);
}

#[test]
fn near_far_claims_read_the_slopes() {
    // The planar fully digital bound at 65.07 m ×4: its slope beyond 2 d_F is 2.50, C16 fails;
    // C17 (the ps-focus series) is untouched.
    let dir =
        edited("c16", "near-far", |t| set_field(t, "65.07,planar 64 × 4 (fully digital),", 7, "6.775e2"));
    let rep = check(&dir);
    assert_verdict(&rep, "C16", Verdict::DoesNotHold);
    assert_verdict(&rep, "C17", Verdict::Holds);
    assert!(claim(&rep, "C16").ours().contains("beyond 2 d_F = 2.50"), "{}", claim(&rep, "C16").ours());
    // Without the planar ps-focus series C17 is not checkable and the scheme is a problem.
    let dir = edited("c17", "near-far", |t| t.replace(",planar 64 × 4 (ps-focus),", ",planar,"));
    let rep = check(&dir);
    assert_verdict(&rep, "C17", Verdict::NotCheckable);
    assert!(!rep.problems.is_empty());
}

#[test]
fn c8c_reads_the_paper_style_crb() {
    // The paper-style CRB 100x below the RMSE: C8c does not hold while C8b (KnownPilot) does.
    let dir = edited("c8c", "rmse-vs-snr", |t| set_field(t, "20,Optimal,", 8, "1e-4"));
    let rep = check(&dir);
    assert_verdict(&rep, "C8b", Verdict::Holds);
    assert_verdict(&rep, "C8c", Verdict::DoesNotHold);
}

#[test]
fn within_two_standard_errors_is_inconclusive() {
    // C10 as in the full run (1.38e-2 vs 1.40e-2 m): Single-carrier 2.98e-2 ± 1e-3 m vs Random
    // 3.00e-2 ± 3e-4 m at the highest SNR. Random is larger, but by 0.2 standard errors of the
    // ratio: not decided (the old check said DOES NOT HOLD).
    let dir = edited("c10", "rmse-vs-snr", |t| set_rmse(t, "20,Single-carrier,", 2.98e-2, 1e-3));
    let rep = check(&dir);
    assert!(rep.problems.is_empty(), "{:?}", rep.problems);
    assert_verdict(&rep, "C10", Verdict::Inconclusive);
    let ours = claim(&rep, "C10").ours();
    // (2·0.0348 / (1 − 0.9933))² = 108.9: about 109× the trials would decide it.
    assert!(
        ours.contains(
            "Single-carrier / Random at 20 dB = 0.993 ± 0.035 (about 109× the trials would decide it at this value) [inconclusive]"
        ),
        "{ours}"
    );
}

#[test]
fn c7_pairs_the_two_series_by_snr() {
    // Phase-only 2 written in reverse order and without its 0 dB point: the two remaining SNRs
    // pair with Optimal 2's at the same SNR (ratios 1.04 and 1.0), 0 dB is not checkable.
    let dir = edited("c7", "rmse-vs-snr", |t| {
        let mut keep: Vec<&str> = t.lines().filter(|l| !l.starts_with("0,Phase-only 2,")).collect();
        let (mut p2, rest): (Vec<&str>, Vec<&str>) =
            keep.drain(..).partition(|l| l.contains(",Phase-only 2,"));
        p2.reverse();
        rest.into_iter().chain(p2).collect::<Vec<_>>().join("\n") + "\n"
    });
    let rep = check(&dir);
    let c7 = claim(&rep, "C7");
    let v: Vec<Verdict> = c7.checks.iter().map(|c| c.verdict()).collect();
    assert_eq!(v, [Verdict::Holds, Verdict::NotCheckable, Verdict::Holds], "{}", c7.ours());
    assert_verdict(&rep, "C7", Verdict::NotCheckable);
    assert!(c7.ours().starts_with("ratio at -20 dB = 1.04 ± 0.015"), "{}", c7.ours());
}

#[test]
fn a_missing_series_is_not_checkable_and_a_problem() {
    // The issue's C12 bug: no Phase-only rows gave a spread of 0/∞ = 0, which passed.
    let dir = edited("c12-empty", "rmse-vs-nt", |t| t.replace(",Phase-only,", ",Phase only,"));
    let rep = check(&dir);
    assert_verdict(&rep, "C12", Verdict::NotCheckable);
    assert!(
        rep.problems
            .iter()
            .any(|p| matches!(p, ClaimsError::MissingScheme { scheme, .. } if scheme == "Phase-only")),
        "the missing scheme must be a problem, got {:?}",
        rep.problems
    );
    // One Phase-only point has no spread to check.
    let dir = edited("c12-one", "rmse-vs-nt", |t| {
        t.lines()
            .filter(|l| !l.contains(",Phase-only,") || l.starts_with("8,"))
            .collect::<Vec<_>>()
            .join("\n")
            + "\n"
    });
    let rep = check(&dir);
    assert_verdict(&rep, "C12", Verdict::NotCheckable);
    assert!(rep.problems.is_empty());
    // A renamed scheme of the convergence figure.
    let dir = edited("c3", "convergence", |t| t.replace(",Random,", ",random,"));
    let rep = check(&dir);
    assert_verdict(&rep, "C3", Verdict::NotCheckable);
    assert_verdict(&rep, "C4", Verdict::Holds);
    assert_verdict(&rep, "C3o", Verdict::NotCheckable);
    assert_verdict(&rep, "I17a", Verdict::Holds);
    // The robust reference renamed: I17a is not checkable and the scheme is a problem.
    let dir = edited("i17", "convergence", |t| t.replace(",Optimal (peb-conditional),", ",Optimal (peb),"));
    let rep = check(&dir);
    assert_verdict(&rep, "I17a", Verdict::NotCheckable);
    assert_verdict(&rep, "I17b", Verdict::Holds);
    assert!(rep.problems.iter().any(
        |p| matches!(p, ClaimsError::MissingScheme { scheme, .. } if scheme == "Optimal (peb-conditional)")
    ));
}

#[test]
fn issue_17_claims_read_iteration_4_and_every_later_one() {
    // The robust random start 1.3x its reference at iteration 4: I17a does not hold.
    let dir =
        edited("i17a", "convergence", |t| set_rmse(t, "4,Alternating robust (random start),", 0.052, 5e-4));
    let rep = check(&dir);
    assert_verdict(&rep, "I17a", Verdict::DoesNotHold);
    // 10 % worse at iteration 5 than at 4: I17b does not hold; within 2 standard errors of 5 %:
    // inconclusive.
    let dir =
        edited("i17b", "convergence", |t| set_rmse(t, "5,Alternating robust (sigma = 1 m),", 0.0462, 4e-4));
    assert_verdict(&check(&dir), "I17b", Verdict::DoesNotHold);
    let dir = edited("i17b-noise", "convergence", |t| {
        set_rmse(t, "5,Alternating robust (sigma = 1 m),", 0.0441, 2e-3)
    });
    assert_verdict(&check(&dir), "I17b", Verdict::Inconclusive);
    // A run that stops at iteration 3 (the quick run): neither is checkable, and no problem.
    let dir = edited("i17-short", "convergence", |t| {
        t.lines().filter(|l| !(l.starts_with("4,") || l.starts_with("5,"))).collect::<Vec<_>>().join("\n")
            + "\n"
    });
    let rep = check(&dir);
    assert!(rep.problems.is_empty(), "{:?}", rep.problems);
    assert_verdict(&rep, "I17a", Verdict::NotCheckable);
    assert_verdict(&rep, "I17b", Verdict::NotCheckable);
    assert!(claim(&rep, "I17a").ours().contains("has no iteration 4"), "{}", claim(&rep, "I17a").ours());
}

#[test]
fn unparsable_csv_is_a_problem_not_a_silent_drop() {
    // A cell that is not a number.
    let dir = edited("bad-cell", "rmse-vs-m", |t| set_field(t, "1,Optimal (-5 dB),", 3, "one"));
    let rep = check(&dir);
    assert_verdict(&rep, "C13", Verdict::NotCheckable);
    match rep.problems.as_slice() {
        [ClaimsError::UnreadableCsv { path, message }] => {
            assert!(path.ends_with("rmse-vs-m.csv") && message.contains("rmse_m = \"one\""), "{message}");
        }
        p => panic!("the unparsable cell must be one UnreadableCsv problem, got {p:?}"),
    }
    // A row with a missing field, a missing column, NaN, an interval that is not ± 1.96 se.
    type Edit = fn(&str) -> String;
    // Also ±inf and negative lengths, which no figure writes.
    let bad: [(&str, Edit); 7] = [
        ("short", |t| t.replacen("\n4,", "\n4,Optimal\n4,", 1)),
        ("column", |t| t.replacen("rmse_ci95_hi_m", "rmse_ci_hi", 1)),
        ("nan", |t| set_field(t, "1,Optimal (-5 dB),", 3, "NaN")),
        ("interval", |t| set_field(t, "1,Optimal (-5 dB),", 4, "0.9")),
        ("inf", |t| set_field(t, "1,Optimal (-5 dB),", 5, "inf")),
        ("minus-inf", |t| set_field(t, "1,Optimal (-5 dB),", 3, "-inf")),
        ("negative", |t| {
            set_rmse(&set_field(t, "1,Optimal (-5 dB),", 4, "-3e-3"), "1,Optimal (-5 dB),", -1e-3, 1e-3)
        }),
    ];
    for (name, edit) in bad {
        let rep = check(&edited(name, "rmse-vs-m", edit));
        assert_verdict(&rep, "C13", Verdict::NotCheckable);
        assert!(
            matches!(rep.problems.as_slice(), [ClaimsError::UnreadableCsv { .. }]),
            "{name}: {:?}",
            rep.problems
        );
    }
}

/// A ratio whose denominator is 0 (Random's RMSE of 0 m in `convergence.csv`) is not checkable,
/// with the reason, and its text carries no `inf` or `NaN`.
#[test]
fn a_ratio_over_zero_is_not_checkable() {
    let dir = edited("ratio-zero", "convergence", |t| {
        t.lines()
            .map(|l| {
                let f: Vec<&str> = l.split(',').collect();
                if f.get(1) == Some(&"Random") {
                    let mut g: Vec<String> = f.iter().map(|s| s.to_string()).collect();
                    (3..6).for_each(|i| g[i] = "0e0".into());
                    g.join(",")
                } else {
                    l.to_string()
                }
            })
            .collect::<Vec<_>>()
            .join("\n")
            + "\n"
    });
    let rep = check(&dir);
    assert!(rep.problems.is_empty(), "{:?}", rep.problems);
    let c3 = claim(&rep, "C3");
    assert_eq!(c3.verdict(), Verdict::NotCheckable, "{}", c3.ours());
    assert!(c3.ours().contains("is not a finite number"), "{}", c3.ours());
    for c in &rep.claims {
        for word in ["inf", "NaN"] {
            assert!(!c.ours().contains(word), "{}: {}", c.id, c.ours());
        }
    }
}

#[test]
fn a_missing_csv_is_not_checkable_and_a_problem() {
    let rep = check(&with("no-heatmap", "heatmap", None));
    assert_verdict(&rep, "C1", Verdict::NotCheckable);
    assert_verdict(&rep, "C2", Verdict::Holds);
    assert!(matches!(rep.problems.as_slice(), [ClaimsError::MissingCsv { figure: "heatmap", .. }]));
    let rep = check(&with("no-snr", "rmse-vs-snr", None));
    for id in ["C6", "C7", "C8a", "C8b", "C8c", "C9", "C10", "C11"] {
        assert_verdict(&rep, id, Verdict::NotCheckable);
    }
    assert!(matches!(check_claims(Path::new("/nonexistent/nfloc")), Err(ClaimsError::NotADirectory { .. })));
}

/// `&amp;` etc. back to text (the reverse of the page's escaping).
fn unescape_html(s: &str) -> String {
    s.replace("&lt;", "<").replace("&gt;", ">").replace("&quot;", "\"").replace("&amp;", "&")
}

#[test]
fn the_three_reports_carry_the_same_text_and_no_debug_output() {
    let dir = with("pages", "heatmap", None);
    let rep = check(&dir);
    let text = claims_text(&rep);
    let (md, html) = report_pages(&dir, &rep);
    let (md_plain, html_plain) = (md.replace('\\', ""), unescape_html(&html));
    for c in &rep.claims {
        let parts = c.ours_parts().into_iter().map(|p| p.0);
        for s in
            [c.verdict().label().to_string(), c.threshold.clone(), c.data.clone()].into_iter().chain(parts)
        {
            assert!(text.contains(&s), "claims.txt lacks {s}");
            assert!(md_plain.contains(&s), "README.md lacks {s}");
            assert!(html_plain.contains(&s), "index.html lacks {s}");
        }
    }
    for page in [&text, &md, &html] {
        for debug in ["Some(", "None", "[\"", "Ok(", "Err(", "NaN"] {
            assert!(!page.contains(debug), "debug text {debug:?} in a report");
        }
        assert!(page.contains("heatmap.csv is missing"), "the missing file is not reported");
        assert!(page.contains("26 hold, 0 do not hold, 0 inconclusive, 1 not checkable"), "{page}");
    }
}

fn nfloc(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_nfloc")).args(args).output().expect("run nfloc")
}

#[test]
fn cli_exit_codes() {
    // 0 whatever the verdicts (C6 does not hold here).
    let dir = edited("cli-ok", "rmse-vs-snr", |t| set_rmse(t, "-20,Random,", 1.0, 0.01));
    let out = nfloc(&["claims", dir.to_str().unwrap()]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(stdout.contains("C6   rmse-vs-snr  DOES NOT HOLD"), "{stdout}");
    // 1: a missing or unreadable CSV; the claims are printed all the same.
    let dir = with("cli-missing", "track", None);
    let out = nfloc(&["claims", dir.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("track.csv is missing"));
    assert!(String::from_utf8_lossy(&out.stdout).contains("C2   track        NOT CHECKABLE"));
    let dir = with("cli-bad", "convergence", Some("x,scheme\n\"unterminated\n".into()));
    assert_eq!(nfloc(&["claims", dir.to_str().unwrap()]).status.code(), Some(1));
    // 2: not a directory, or no DIR at all.
    assert_eq!(nfloc(&["claims", "/nonexistent/nfloc"]).status.code(), Some(2));
    assert_eq!(nfloc(&["claims"]).status.code(), Some(2));
}

/// C14a and C14b on edited quantisation tables: the bits needed for a loss below 10 % are read
/// from the CSV (b10 = 3 for Rounded, 1 for Grid-aware in the passing folder); a grid-aware
/// design worse than rounding at one point breaks C14b; rounding that loses 10 % or more at
/// every swept b (counted as one more than the most swept) fails C14a, and so does a
/// grid-aware design that needs more bits than rounding.
#[test]
fn c14_reads_the_bits_from_the_quantisation_table() {
    let rep = check(&folder("c14", &passing_files()));
    let a = claim(&rep, "C14a");
    assert!(a.data.contains("b10: Rounded 3, Grid-aware 1"), "{}", a.data);
    // Grid-aware 3-bit at 10 ps set to 1 m, worse than rounding's 0.75 m.
    let dir = edited("c14b", "quantisation", |t| set_field(t, "10,Grid-aware (3-bit PS),", 7, "1e0"));
    let rep = check(&dir);
    assert_verdict(&rep, "C14b", Verdict::DoesNotHold);
    assert_verdict(&rep, "C14a", Verdict::Holds);
    // Rounded at 4 bits 20 % worse than continuous: no swept b below 10 %, counted as 5 > 4.
    let dir = edited("c14a-none", "quantisation", |t| set_field(t, "4,Rounded,", 7, "3e-1"));
    let rep = check(&dir);
    assert_verdict(&rep, "C14a", Verdict::DoesNotHold);
    let ours = claim(&rep, "C14a").ours();
    assert!(ours.contains("b10(Rounded) (none of the swept b up to 4: counted as 5) = 5.00 bits"), "{ours}");
    // Grid-aware at 2 and 3 bits 20 % worse than continuous: b10(Grid-aware) = 4 > 3 fails.
    let dir = edited("c14a-g", "quantisation", |t| {
        let t = set_field(t, "2,Grid-aware,", 7, "3e-1");
        set_field(&t, "3,Grid-aware,", 7, "3e-1")
    });
    let rep = check(&dir);
    assert_verdict(&rep, "C14a", Verdict::DoesNotHold);
    assert!(claim(&rep, "C14a").data.contains("Grid-aware 4"), "{}", claim(&rep, "C14a").data);
}
