//! Project automation. `cargo xtask verify` prints a PASS/FAIL table of the validation checks
//! (closed forms, oracles, finite differences, reference magnitudes, layering) and exits
//! non-zero on any FAIL.

mod architecture;
mod verify;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match args.first().map(String::as_str) {
        Some("verify") => verify::run(),
        Some("claims") => claims(),
        _ => {
            eprintln!("usage: cargo xtask verify | cargo xtask claims");
            std::process::exit(2);
        }
    }
}

/// `cargo xtask claims`: runs the quick experiments (`nfloc reproduce --quick`) into
/// `target/claims` and prints, for each claim of the paper's §V (docs/claims.md), HOLDS or DOES
/// NOT HOLD with our numbers. A claim that does not hold is a finding, not a failure: the command
/// fails only if the experiments cannot run.
fn claims() -> anyhow::Result<()> {
    let root =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("workspace root").to_path_buf();
    let out = root.join("target/claims");
    let status = std::process::Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()))
        .current_dir(&root)
        .args([
            "run",
            "--release",
            "--locked",
            "-q",
            "-p",
            "nfloc",
            "--",
            "reproduce",
            "--quick",
            "--json",
            "--out",
        ])
        .arg(&out)
        .stdout(std::process::Stdio::null())
        .status()?;
    anyhow::ensure!(status.success(), "nfloc reproduce --quick failed");
    let text = std::fs::read_to_string(out.join("claims.txt"))?;
    print!("{text}");
    let holds = text.lines().filter(|l| l.contains(" HOLDS ")).count();
    let not = text.lines().filter(|l| l.contains("DOES NOT HOLD")).count();
    println!("\n{holds} hold, {not} do not hold (pictures and report: {})", out.join("index.html").display());
    Ok(())
}
