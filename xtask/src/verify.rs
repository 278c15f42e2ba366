//! `cargo xtask verify`: the validation table.

use nfloc_suite::checks::all_numeric_checks;
use nfloc_suite::precise;

pub fn run() -> anyhow::Result<()> {
    let t0 = std::time::Instant::now();
    let mut checks = all_numeric_checks();
    // The double-double oracle of both bounds at Table I and the brute force beyond the series
    // switch (docs/model.md §7 numerics).
    checks.extend(precise::precise_oracle_checks());
    // The pilot-aware bounds (docs/model.md §11) against the double-double full real FIM.
    checks.extend(precise::pilot_oracle_checks());
    checks.extend(precise::brute_force_series_checks());
    // Planar arrays and 3-D users (docs/model.md §10).
    checks.extend(nfloc_suite::planar::all_planar_checks());
    checks.extend(crate::architecture::check()?);
    let width = checks.iter().map(|c| c.name.len()).max().unwrap_or(10);
    println!("{:<width$}  {:>12}  {:>10}  result  detail", "check", "measured", "tolerance");
    let mut failed = 0;
    for c in &checks {
        let ok = c.pass();
        failed += usize::from(!ok);
        println!(
            "{:<width$}  {:>12.3e}  {:>10.1e}  {}  {}",
            c.name,
            c.measured,
            c.tolerance,
            if ok { "PASS  " } else { "FAIL  " },
            c.detail
        );
    }
    println!("{} passed, {} failed ({:.1} s)", checks.len() - failed, failed, t0.elapsed().as_secs_f64());
    if failed > 0 {
        anyhow::bail!("{failed} check(s) failed");
    }
    Ok(())
}
