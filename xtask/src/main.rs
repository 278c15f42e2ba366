//! Project automation. `cargo xtask verify` prints a PASS/FAIL table of the validation checks
//! (closed forms, oracles, finite differences, reference magnitudes, layering) and exits
//! non-zero on any FAIL.

mod architecture;
mod verify;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match args.first().map(String::as_str) {
        Some("verify") => verify::run(),
        _ => {
            eprintln!("usage: cargo xtask verify");
            std::process::exit(2);
        }
    }
}
