//! The claims of the paper's §V, checked against the figures' CSV files (docs/claims.md), and the
//! `reproduce` report pages.

use std::collections::BTreeMap;
use std::path::Path;

use super::{Figure, read_table};
use crate::NflocError;

/// One claim, its verdict and the numbers behind it.
#[derive(Debug, Clone, PartialEq)]
pub struct ClaimResult {
    /// Short identifier (`C1`, …).
    pub id: &'static str,
    /// The figure it is about.
    pub figure: Figure,
    /// The paper's words.
    pub words: &'static str,
    /// Which quantity our check uses (and which bound, where one is involved).
    pub reading: &'static str,
    /// `Some(true)` HOLDS, `Some(false)` DOES NOT HOLD, `None` not checkable from these files.
    pub holds: Option<bool>,
    /// Our numbers.
    pub numbers: String,
}

type Table = Vec<BTreeMap<String, String>>;

fn num(r: &BTreeMap<String, String>, k: &str) -> Option<f64> {
    r.get(k).and_then(|v| v.parse().ok())
}

fn series(t: &Table, scheme: &str, col: &str) -> Vec<(f64, f64)> {
    t.iter()
        .filter(|r| r.get("scheme").map(String::as_str) == Some(scheme))
        .filter_map(|r| Some((num(r, "x")?, num(r, col)?)))
        .collect()
}

/// Picks one point of a series.
type Pick = fn(&[(f64, f64)]) -> Option<(f64, f64)>;

fn at(t: &Table, scheme: &str, col: &str, pick: Pick) -> Option<f64> {
    pick(&series(t, scheme, col)).map(|p| p.1)
}

/// The scheme with the largest value (`("", 0)` if none has one).
fn worst_of<'a>(v: &[(&'a str, Option<f64>)]) -> (&'a str, f64) {
    v.iter().filter_map(|(s, x)| x.map(|x| (*s, x))).fold(("", 0.0), |a, b| if b.1 > a.1 { b } else { a })
}

fn first(v: &[(f64, f64)]) -> Option<(f64, f64)> {
    v.first().copied()
}

fn last(v: &[(f64, f64)]) -> Option<(f64, f64)> {
    v.last().copied()
}

/// Checks every claim whose figure is in `dir`.
pub fn check_claims(dir: &Path) -> Result<Vec<ClaimResult>, NflocError> {
    let load = |f: Figure| -> Option<Table> {
        let p = dir.join(format!("{}.csv", f.name()));
        p.exists().then(|| read_table(&p).ok()).flatten()
    };
    let mut out = Vec::new();
    let mut push = |id, figure, words, reading, holds: Option<bool>, numbers: String| {
        out.push(ClaimResult { id, figure, words, reading, holds, numbers });
    };
    if let Some(t) = load(Figure::Heatmap) {
        // Within the annulus 6–10 m around the focal range (closer points are better localised
        // by wavefront curvature alone, whatever Q does).
        let pts: Vec<(f64, f64, f64)> = t
            .iter()
            .filter_map(|r| Some((num(r, "x_m")?, num(r, "y_m")?, num(r, "peb_known_pilot_m")?)))
            .filter(|p| (6.0..=10.0).contains(&(p.0 * p.0 + p.1 * p.1).sqrt()))
            .collect();
        let f = super::experiments::HEATMAP_FOCUS.to_cartesian();
        let best = pts.iter().copied().fold((0.0, 0.0, f64::INFINITY), |a, b| if b.2 < a.2 { b } else { a });
        let mut sorted: Vec<f64> = pts.iter().map(|p| p.2).collect();
        sorted.sort_by(f64::total_cmp);
        let median = sorted.get(sorted.len() / 2).copied().unwrap_or(f64::NAN);
        let dist = ((best.0 - f.x_m).powi(2) + (best.1 - f.y_m).powi(2)).sqrt();
        push(
            "C1",
            Figure::Heatmap,
            "the CRB for localization estimation is significantly reduced only when the user's true position is near the focal point of Q",
            "KnownPilot PEB map, points at 6–10 m range; holds if the smallest PEB there is within 1.5 m of the focal point and at least 3x below their median",
            Some(dist <= 1.5 && best.2 * 3.0 <= median),
            format!(
                "min PEB {:.3e} m at ({:.2}, {:.2}) m, {:.2} m from the focal point; median {:.3e} m",
                best.2, best.0, best.1, dist, median
            ),
        );
    }
    if let Some(t) = load(Figure::Track) {
        let err0 = |s: &str| {
            let v: Vec<f64> = t
                .iter()
                .filter(|r| {
                    r.get("scheme").map(String::as_str) == Some(s)
                        && r.get("step").map(String::as_str) == Some("0")
                })
                .filter_map(|r| num(r, "error_m"))
                .collect();
            (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
        };
        let (a1, a2) = (err0("Algorithm 1 (Optimal)"), err0("Algorithm 2"));
        push(
            "C2",
            Figure::Track,
            "Algorithm 1 achieves a more accurate initial position estimate compared to Algorithm 2",
            "mean error over users at step 0 of one realisation (−10 dB)",
            a1.zip(a2).map(|(a, b)| a < b),
            format!("Algorithm 1: {:?} m, Algorithm 2: {:?} m", a1, a2),
        );
    }
    if let Some(t) = load(Figure::Convergence) {
        let alt = series(&t, "Alternating", "rmse_m");
        let rnd = at(&t, "Random", "rmse_m", first);
        let opt = at(&t, "Optimal", "rmse_m", first);
        let s05 = at(&t, "Alternating (sigma = 0.5 m)", "rmse_m", last);
        let (a0, an) = (first(&alt).map(|p| p.1), last(&alt).map(|p| p.1));
        push(
            "C3",
            Figure::Convergence,
            "the RMSE of the proposed alternate scheme gradually converges from the level of the random scheme towards close to that of the optimal scheme",
            "RMSE (MODEL §9); holds if iteration 0 is within a factor 2 of Random and the last iteration within 1.5x of Optimal",
            a0.zip(an)
                .zip(rnd.zip(opt))
                .map(|((a0, an), (r, o))| a0 <= 2.0 * r && a0 >= 0.5 * r && an <= 1.5 * o),
            format!("Alternating {a0:?} -> {an:?} m; Random {rnd:?} m; Optimal {opt:?} m"),
        );
        push(
            "C4",
            Figure::Convergence,
            "Once the initial error is small enough, e.g., 0.5 m, it can achieve the almost same performance as the optimal scheme",
            "RMSE of Alternating (sigma = 0.5 m) at the last iteration within 1.2x of Optimal",
            s05.zip(opt).map(|(s, o)| s <= 1.2 * o),
            format!("sigma 0.5 m: {s05:?} m; Optimal {opt:?} m"),
        );
        push(
            "C5",
            Figure::Convergence,
            "the localization accuracy has been improved from decimeter level to centimeter level",
            "RMSE of Alternating: iteration 0 at least 0.1 m, last iteration below 0.1 m",
            a0.zip(an).map(|(a, b)| a >= 0.1 && b < 0.1),
            format!("{a0:?} -> {an:?} m"),
        );
    }
    if let Some(t) = load(Figure::RmseVsSnr) {
        let schemes = ["Optimal", "Random", "Phase-only", "Single-carrier", "Optimal 2", "Phase-only 2"];
        let low: Vec<(&str, Option<f64>)> =
            schemes.iter().map(|s| (*s, at(&t, s, "rmse_m", first))).collect();
        let worst = worst_of(&low);
        push(
            "C6",
            Figure::RmseVsSnr,
            "the random scheme exhibits the highest RMSE compared to the other schemes in low SNR scenarios",
            "RMSE at the lowest SNR",
            Some(worst.0 == "Random"),
            format!(
                "at the lowest SNR: {}",
                low.iter()
                    .map(|(s, v)| format!("{s} {v:.3e}", v = v.unwrap_or(f64::NAN)))
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        );
        let o2 = series(&t, "Optimal 2", "rmse_m");
        let p2 = series(&t, "Phase-only 2", "rmse_m");
        let ratios: Vec<f64> = o2.iter().zip(&p2).map(|(o, p)| p.1 / o.1).collect();
        push(
            "C7",
            Figure::RmseVsSnr,
            "the PSs-only scheme would close to the optimal scheme in the narrowband case",
            "RMSE ratio Phase-only 2 / Optimal 2 (B = 300 MHz) within [0.8, 1.25] at every SNR",
            (!ratios.is_empty()).then(|| ratios.iter().all(|r| (0.8..=1.25).contains(r))),
            format!("ratios {:?}", ratios.iter().map(|r| format!("{r:.2}")).collect::<Vec<_>>()),
        );
        let (o_hi, c_hi, k_hi, ps_hi) = (
            at(&t, "Optimal", "rmse_m", last),
            at(&t, "Optimal", "peb_conditional_m", last),
            at(&t, "Optimal", "peb_known_pilot_m", last),
            at(&t, "Optimal", "peb_paper_style_m", last),
        );
        push(
            "C8a",
            Figure::RmseVsSnr,
            "in the wideband case, scenarios characterized by high SNRs, the proposed optimal localization scheme closely approaches the performance level of the CRB",
            "against the Conditional PEB of the Optimal setting (the estimator-matched bound): RMSE / PEB <= 1.2 at the highest SNR",
            o_hi.zip(c_hi).map(|(r, c)| r / c <= 1.2),
            format!("RMSE {o_hi:?} m, Conditional PEB {c_hi:?} m"),
        );
        push(
            "C8b",
            Figure::RmseVsSnr,
            "(same sentence, read against the paper's own CRB)",
            "against the KnownPilot PEB (expected, L = 256) and the paper-style CRB (KnownPilot, L = 1): RMSE / bound <= 1.2 at the highest SNR",
            o_hi.zip(k_hi).map(|(r, k)| r / k <= 1.2),
            format!("RMSE {o_hi:?} m, KnownPilot {k_hi:?} m, paper-style {ps_hi:?} m"),
        );
        let (o_lo, p_lo) = (at(&t, "Optimal", "rmse_m", first), at(&t, "Phase-only", "rmse_m", first));
        push(
            "C9",
            Figure::RmseVsSnr,
            "in low SNR environments, the former demonstrates around 40% of the performance enhancement achieved by the latter",
            "RMSE gain 1 − Optimal/Phase-only at the lowest SNR; holds if in [0.25, 0.55]",
            o_lo.zip(p_lo).map(|(o, p)| (0.25..=0.55).contains(&(1.0 - o / p))),
            format!("gain {:?}", o_lo.zip(p_lo).map(|(o, p)| 1.0 - o / p)),
        );
        let hi: Vec<(&str, Option<f64>)> = ["Optimal", "Random", "Phase-only", "Single-carrier"]
            .iter()
            .map(|s| (*s, at(&t, s, "rmse_m", last)))
            .collect();
        let worst_hi = worst_of(&hi);
        push(
            "C10",
            Figure::RmseVsSnr,
            "the single-carrier scheme ... exhibited the worst performance in high SNR scenarios",
            "RMSE at the highest SNR among the wideband-band schemes and the single carrier",
            Some(worst_hi.0 == "Single-carrier"),
            hi.iter()
                .map(|(s, v)| format!("{s} {v:.3e}", v = v.unwrap_or(f64::NAN)))
                .collect::<Vec<_>>()
                .join(", "),
        );
    }
    if let (Some(t), Some(c)) = (load(Figure::RmseVsSnr), load(Figure::CrbVsSnr)) {
        let schemes = ["Optimal", "Random", "Phase-only", "Single-carrier"];
        let order = |tab: &Table, col: &str| {
            let mut v: Vec<(&str, f64)> =
                schemes.iter().filter_map(|s| at(tab, s, col, last).map(|x| (*s, x))).collect();
            v.sort_by(|a, b| a.1.total_cmp(&b.1));
            v.into_iter().map(|p| p.0).collect::<Vec<_>>()
        };
        let (r, b) = (order(&t, "rmse_m"), order(&c, "peb_conditional_m"));
        let k = order(&c, "peb_paper_style_m");
        push(
            "C11",
            Figure::CrbVsSnr,
            "The comparison of these CRB values mirrors the trends observed in the RMSE performance of their corresponding schemes",
            "ordering of Optimal, Random, Phase-only, Single-carrier at the highest SNR: by RMSE vs by Conditional PEB (the paper-style CRB ordering is reported too)",
            Some(r == b),
            format!("RMSE {r:?}; Conditional {b:?}; paper-style {k:?}"),
        );
    }
    if let Some(t) = load(Figure::RmseVsNt) {
        let o = series(&t, "Optimal", "rmse_m");
        let p = series(&t, "Phase-only", "rmse_m");
        let spread = |v: &[(f64, f64)]| {
            let (lo, hi) = v.iter().fold((f64::INFINITY, 0.0f64), |a, b| (a.0.min(b.1), a.1.max(b.1)));
            hi / lo
        };
        push(
            "C12",
            Figure::RmseVsNt,
            "The proposed optimal scheme demonstrates improved performance with increasing N_t ... the performance of the random scheme and the phase-only scheme remains unaffected",
            "RMSE of Optimal at the largest N_t below that at the smallest; Phase-only RMSE within a factor 1.3 across N_t",
            first(&o).zip(last(&o)).map(|(a, b)| b.1 < a.1 && spread(&p) <= 1.3),
            format!("Optimal {:?}; Phase-only spread {:.2}", o, spread(&p)),
        );
    }
    if let Some(t) = load(Figure::RmseVsM) {
        let names = ["Optimal (-5 dB)", "Optimal (-10 dB)", "Phase-only (-5 dB)"];
        let ok: Vec<Option<bool>> = names
            .iter()
            .map(|s| {
                let v = series(&t, s, "rmse_m");
                first(&v).zip(last(&v)).map(|(a, b)| b.1 < a.1)
            })
            .collect();
        push(
            "C13",
            Figure::RmseVsM,
            "the performance of all schemes improves as the number of sub-carriers increases",
            "RMSE at the largest M below that at M = 1, for every scheme",
            ok.iter().copied().collect::<Option<Vec<bool>>>().map(|v| v.iter().all(|b| *b)),
            format!("{names:?}: {ok:?}"),
        );
    }
    Ok(out)
}

fn verdict(h: Option<bool>) -> &'static str {
    match h {
        Some(true) => "HOLDS",
        Some(false) => "DOES NOT HOLD",
        None => "NOT CHECKED",
    }
}

/// The claims as a plain-text table.
pub fn claims_text(claims: &[ClaimResult]) -> String {
    let mut s = String::new();
    for c in claims {
        s += &format!(
            "{:<4} {:<14} {:<13} {}\n     {}\n     ours: {}\n",
            c.id,
            c.figure.name(),
            verdict(c.holds),
            c.words,
            c.reading,
            c.numbers
        );
    }
    s
}

/// Writes `dir/index.html` and `dir/README.md`: every picture beside the paper's claims about it
/// and our verdicts.
pub fn write_report(dir: &Path, claims: &[ClaimResult]) -> Result<(), NflocError> {
    let mut md = String::from(
        "# nfloc: the paper's figures reproduced\n\nEach figure as written by `nfloc reproduce`, with the claims of the paper's §V about it and what we measured (docs/claims.md says how each claim is read).\n\n",
    );
    let mut html = String::from(
        "<!doctype html>\n<html><head><meta charset=\"utf-8\"><title>nfloc: figures reproduced</title>\n<style>body{font-family:sans-serif;max-width:1150px;margin:auto} td{vertical-align:top;padding:4px} .h{color:#060} .n{color:#a00}</style></head><body>\n<h1>nfloc: the paper's figures reproduced</h1>\n",
    );
    for f in Figure::ALL {
        if !dir.join(format!("{}.csv", f.name())).exists() {
            continue;
        }
        let n = f.name();
        md += &format!(
            "## {n}\n\n![{n}]({n}.png)\n\nData: [{n}.csv]({n}.csv), run record: [{n}.json]({n}.json)\n\n"
        );
        html += &format!(
            "<h2>{n}</h2>\n<img src=\"{n}.png\" width=\"1000\"><p>Data: <a href=\"{n}.csv\">{n}.csv</a>, record: <a href=\"{n}.json\">{n}.json</a></p>\n<table>\n"
        );
        for c in claims.iter().filter(|c| c.figure == f) {
            md += &format!(
                "- **{} {}** — the paper: \"{}\". Check: {}. Ours: {}.\n",
                c.id,
                verdict(c.holds),
                c.words,
                c.reading,
                c.numbers
            );
            let cls = if c.holds == Some(true) { "h" } else { "n" };
            html += &format!(
                "<tr><td><b class=\"{cls}\">{} {}</b></td><td>\"{}\"<br><i>{}</i><br>ours: {}</td></tr>\n",
                c.id,
                verdict(c.holds),
                esc(c.words),
                esc(c.reading),
                esc(&c.numbers)
            );
        }
        md += "\n";
        html += "</table>\n";
    }
    html += "</body></html>\n";
    crate::design::write_atomic(&dir.join("README.md"), &md)?;
    crate::design::write_atomic(&dir.join("index.html"), &html)
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}
