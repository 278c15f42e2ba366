//! Project automation. `cargo xtask verify` prints a PASS/FAIL table of the validation checks
//! (closed forms, oracles, finite differences, reference magnitudes, layering) and exits
//! non-zero on any FAIL.

mod architecture;
mod verify;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match args.first().map(String::as_str) {
        Some("verify") => verify::run(),
        Some("claims") if args.len() <= 2 => claims(args.get(1).map(String::as_str)),
        _ => {
            eprintln!("usage: cargo xtask verify | cargo xtask claims [DIR]");
            std::process::exit(2);
        }
    }
}

/// `cargo xtask claims [DIR]`: without DIR runs the quick experiments (`nfloc reproduce
/// --quick`) into `target/claims`; then prints `nfloc claims DIR`: for each claim of the paper's §V
/// (docs/claims.md) HOLDS, DOES NOT HOLD, INCONCLUSIVE or NOT CHECKABLE, its threshold and our
/// values with their Monte Carlo standard errors. A claim that does not hold is a finding, not a
/// failure: the command fails if the experiments cannot run or a CSV is missing or unreadable
/// (with the exit status of `nfloc claims`).
fn claims(dir: Option<&str>) -> anyhow::Result<()> {
    let root =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("workspace root").to_path_buf();
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let nfloc = |args: &[&std::ffi::OsStr]| {
        std::process::Command::new(&cargo)
            .current_dir(&root)
            .args(["run", "--release", "--locked", "-q", "-p", "nfloc-cli", "--"])
            .args(args)
            .status()
    };
    let out = match dir {
        Some(d) => std::path::absolute(d)?,
        None => {
            let out = root.join("target/claims");
            let status = std::process::Command::new(&cargo)
                .current_dir(&root)
                .args([
                    "run",
                    "--release",
                    "--locked",
                    "-q",
                    "-p",
                    "nfloc-cli",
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
            out
        }
    };
    let status = nfloc(&["claims".as_ref(), out.as_os_str()])?;
    if !status.success() {
        eprintln!("error: nfloc claims {} failed", out.display());
        std::process::exit(status.code().unwrap_or(1));
    }
    println!("pictures and report: {}", out.join("index.html").display());
    Ok(())
}
