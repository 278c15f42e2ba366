//! The dependency edges declared in docs/ARCHITECTURE.md against `cargo metadata`.
//!
//! The document holds a block between `<!-- edges -->` and `<!-- /edges -->` with one line per
//! crate: `` `crate` -> `dep`, `dep` `` (or `-> (none)`). Every internal edge (normal, dev and build
//! dependencies between workspace crates) must be declared, and every declared edge must exist.

use std::collections::BTreeSet;
use std::process::Command;

use anyhow::{Context, bail};
use nfloc_suite::checks::Check;

/// The workspace's crates from the lowest layer up (docs/ARCHITECTURE.md).
const LAYERS: [&str; 10] = [
    "nf-channel",
    "hybrid-array",
    "fim-crb",
    "ap-mle",
    "manifold-opt",
    "beamfocus",
    "nfloc",
    "nfloc-experiments",
    "nfloc-cli",
    "nfloc-py",
];

/// The crates that use the experiment engine: the CLI (`nfloc figure`, `merge`, `reproduce`) and
/// the Python bindings (`nfloc.figure`), nothing else (docs/ARCHITECTURE.md).
const ENGINE_USERS: [&str; 2] = ["nfloc-cli", "nfloc-py"];

/// What the facade must not pull into its users: the command-line, plotting, progress-bar and
/// CSV stacks (they belong to `nfloc-experiments` and `nfloc-cli`).
const NOT_IN_FACADE: [&str; 5] = ["clap", "plotters", "indicatif", "csv", "dejavu"];

/// The facade's normal (not dev) dependencies, from `cargo metadata`.
fn facade_dependencies() -> anyhow::Result<Vec<String>> {
    let v = metadata()?;
    let pkg = v["packages"]
        .as_array()
        .context("packages")?
        .iter()
        .find(|p| p["name"] == "nfloc")
        .context("no package nfloc")?;
    Ok(pkg["dependencies"]
        .as_array()
        .context("dependencies")?
        .iter()
        .filter(|d| d["kind"].is_null())
        .filter_map(|d| d["name"].as_str().map(String::from))
        .collect())
}

fn metadata() -> anyhow::Result<serde_json::Value> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let out =
        Command::new(cargo).args(["metadata", "--format-version", "1", "--no-deps", "--offline"]).output()?;
    if !out.status.success() {
        bail!("cargo metadata failed: {}", String::from_utf8_lossy(&out.stderr));
    }
    Ok(serde_json::from_slice(&out.stdout)?)
}

fn declared(doc: &str) -> anyhow::Result<BTreeSet<(String, String)>> {
    let start = doc.find("<!-- edges -->").context("no <!-- edges --> block in docs/ARCHITECTURE.md")?;
    let end = doc.find("<!-- /edges -->").context("no <!-- /edges --> in docs/ARCHITECTURE.md")?;
    let mut set = BTreeSet::new();
    for line in doc[start..end].lines().skip(1) {
        let line = line.trim().trim_start_matches('-').trim();
        if line.is_empty() || line.starts_with("```") {
            continue;
        }
        let Some((from, to)) = line.split_once("->") else { bail!("cannot parse edge line {line:?}") };
        let from = from.trim().trim_matches('`').to_string();
        for dep in to.split(',') {
            let dep = dep.trim().trim_matches('`');
            if !dep.is_empty() && dep != "(none)" {
                set.insert((from.clone(), dep.to_string()));
            }
        }
    }
    Ok(set)
}

fn actual() -> anyhow::Result<BTreeSet<(String, String)>> {
    let v = metadata()?;
    let mut set = BTreeSet::new();
    for pkg in v["packages"].as_array().context("packages")? {
        let name = pkg["name"].as_str().unwrap_or_default();
        if !LAYERS.contains(&name) {
            continue;
        }
        for dep in pkg["dependencies"].as_array().context("dependencies")? {
            let d = dep["name"].as_str().unwrap_or_default();
            if LAYERS.contains(&d) {
                set.insert((name.to_string(), d.to_string()));
            }
        }
    }
    Ok(set)
}

pub fn check() -> anyhow::Result<Vec<Check>> {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let doc =
        std::fs::read_to_string(root.join("docs/ARCHITECTURE.md")).context("read docs/ARCHITECTURE.md")?;
    let want = declared(&doc)?;
    let got = actual()?;
    let undeclared: Vec<_> = got.difference(&want).map(|(a, b)| format!("{a}->{b}")).collect();
    let missing: Vec<_> = want.difference(&got).map(|(a, b)| format!("{a}->{b}")).collect();
    // Strictly upward: no crate may depend on a crate later in LAYERS order, except that
    // manifold-opt is independent (it must name no layer at all).
    let rank = |n: &str| LAYERS.iter().position(|l| *l == n).unwrap_or(usize::MAX);
    let downward: Vec<_> = got
        .iter()
        .filter(|(a, b)| rank(b) >= rank(a) || (a == "manifold-opt"))
        .map(|(a, b)| format!("{a}->{b}"))
        .collect();
    // The experiment engine's users are exactly the CLI and the Python bindings (`nfloc.figure`):
    // any other user is a violation, and so is either of them not using it (a stale row).
    let engine_users: BTreeSet<&str> =
        got.iter().filter(|(_, b)| b == "nfloc-experiments").map(|(a, _)| a.as_str()).collect();
    let engine_wrong: Vec<&str> =
        engine_users.symmetric_difference(&ENGINE_USERS.into_iter().collect()).copied().collect();
    let facade = facade_dependencies()?;
    let heavy: Vec<&str> = NOT_IN_FACADE.iter().copied().filter(|h| facade.iter().any(|d| d == h)).collect();
    Ok(vec![
        Check {
            name: "ARCHITECTURE.md edges = cargo metadata".into(),
            measured: (undeclared.len() + missing.len()) as f64,
            tolerance: 0.0,
            detail: format!("{} edges; undeclared {:?}, missing {:?}", got.len(), undeclared, missing),
        },
        Check {
            name: "dependencies point strictly upward".into(),
            measured: downward.len() as f64,
            tolerance: 0.0,
            detail: format!("violations {downward:?}"),
        },
        Check {
            name: "nfloc-experiments is used by nfloc-cli and nfloc-py only".into(),
            measured: engine_wrong.len() as f64,
            tolerance: 0.0,
            detail: format!("users {engine_users:?}; unexpected or missing {engine_wrong:?}"),
        },
        Check {
            name: "the nfloc facade has no CLI/plotting stack".into(),
            measured: heavy.len() as f64,
            tolerance: 0.0,
            detail: format!("of {NOT_IN_FACADE:?} the facade depends on {heavy:?}"),
        },
    ])
}

#[cfg(test)]
mod tests {
    /// The architecture rows hold on this workspace (`cargo metadata` against the document),
    /// the engine's users among them: exactly `nfloc-cli` and `nfloc-py`.
    #[test]
    fn the_architecture_rows_hold() {
        let checks = super::check().expect("cargo metadata and docs/ARCHITECTURE.md");
        assert_eq!(checks.len(), 4);
        for c in &checks {
            assert!(c.pass(), "{}: {} ({})", c.name, c.measured, c.detail);
        }
        let engine = checks.iter().find(|c| c.name.contains("nfloc-experiments")).expect("the engine row");
        assert!(engine.detail.contains(r#"users {"nfloc-cli", "nfloc-py"}"#), "{}", engine.detail);
    }
}
