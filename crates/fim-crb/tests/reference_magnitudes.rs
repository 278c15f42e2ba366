//! MODEL.md §7 reference magnitudes (Table I, K = 2, expected forms, total PEB) from an
//! independent implementation. They are orders of magnitude: we hold them to ±10 %.

use fim_crb::{Bound, expected_fim};
use hybrid_array::{AnalogConfig, Combiner, Partition, presets};
use nf_channel::{Scenario, Snr};

fn total_peb(sc: &Scenario, a: &AnalogConfig, bound: Bound) -> f64 {
    let q = Combiner::new(a, sc.band());
    expected_fim(sc, &q, bound).unwrap().peb().unwrap().total_m
}

#[test]
fn table_i_reference_magnitudes() {
    let base = Scenario::table_i();
    let part = Partition::new(256, 8, 16).unwrap();
    let unit = AnalogConfig::unit(part, 5e-9).unwrap();
    let focus = presets::ps_focus(base.ula(), base.band(), part, 5e-9, base.users()[0]).unwrap();
    let m20 = base.with_snr(Snr::from_db(-20.0).unwrap());
    let p10 = base.with_snr(Snr::from_db(10.0).unwrap());
    let cases = [
        ("unit known -20", total_peb(&m20, &unit, Bound::KnownPilot), 0.038),
        ("unit cond -20", total_peb(&m20, &unit, Bound::Conditional), 34.0),
        ("focus known -20", total_peb(&m20, &focus, Bound::KnownPilot), 0.0062),
        ("focus cond -20", total_peb(&m20, &focus, Bound::Conditional), 4.1),
        ("focus cond +10", total_peb(&p10, &focus, Bound::Conditional), 0.13),
    ];
    for (name, got, want) in cases {
        eprintln!("{name}: {got:.6} (reference {want})");
        assert!((got / want - 1.0).abs() < 0.10, "{name}: {got} vs {want}");
    }
}
