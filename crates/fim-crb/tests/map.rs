//! The `K = 1` PEB map (`single_user_peb_map`) against the general FIM path, point by point, for
//! both noise references: `PerPoint` (the scenario's σ_m² of a one-user scenario at that point,
//! docs/model.md §5) and `Fixed` (one σ_m² for every point, so the map includes path loss).

use fim_crb::{Bound, CrbError, NoiseReference, expected_fim, single_user_peb_map};
use hybrid_array::{AnalogConfig, Combiner, Partition};
use nf_channel::{Band, Cartesian, Polar, Scenario, Snr, Ula, trial_rng};

const SNAPSHOTS: usize = 16;

/// Both paths evaluate the same 2×2 FIM in double precision; they differ in summation order
/// and, for the Conditional bound, in how the projection is formed (closed-form Gram–Schmidt
/// against an orthonormal basis of the full FIM). Measured on this grid: at most 2.3e-15
/// (KnownPilot) and 6.7e-15 (Conditional) relative; 1e-12 leaves a margin of 150 for other
/// platforms' `sin`/`cos`, while any formula error (a factor, a subcarrier, a sign) changes the
/// PEB by far more.
const TOL: f64 = 1e-12;

fn setup() -> (Ula, Band, AnalogConfig) {
    let ula = Ula::new(64, 5e-4).unwrap();
    let band = Band::new(300e9, 30e9, 8).unwrap();
    let p = Partition::new(64, 4, 4).unwrap();
    let a = AnalogConfig::random(p, 2e-10, &mut trial_rng(11, 0)).unwrap();
    (ula, band, a)
}

/// The general path: a one-user scenario at `p` with SNR `snr`, its expected FIM and total PEB
/// (`+∞` where the position is invalid or the FIM singular, as the map promises).
fn general(ula: &Ula, band: &Band, comb: &Combiner, p: Cartesian, snr: Snr, bound: Bound) -> f64 {
    match Scenario::new(*ula, *band, vec![p.to_polar()], SNAPSHOTS, snr) {
        Ok(sc) => match expected_fim(&sc, comb, bound).and_then(|f| f.peb()) {
            Ok(peb) => {
                assert!((peb.total_m - peb.per_user_m[0]).abs() <= 1e-15 * peb.total_m);
                peb.total_m
            }
            Err(CrbError::SingularFim { .. }) => f64::INFINITY,
            Err(e) => panic!("unexpected {e}"),
        },
        Err(_) => f64::INFINITY,
    }
}

fn points() -> Vec<Cartesian> {
    let mut v: Vec<Cartesian> = (0..6)
        .flat_map(|i| (0..6).map(move |j| Cartesian::new(0.4 + 1.1 * i as f64, -3.0 + 1.2 * j as f64)))
        .collect();
    // Behind the array, on the array line, and on an element: not user positions.
    v.extend([Cartesian::new(-1.0, 0.5), Cartesian::new(0.0, 2.0), Cartesian::new(0.0, 0.5 * 5e-4)]);
    v
}

fn rel(a: f64, b: f64) -> f64 {
    if a == f64::INFINITY && b == f64::INFINITY { 0.0 } else { (a / b - 1.0).abs() }
}

#[test]
fn per_point_map_equals_the_general_path_at_every_point() {
    let (ula, band, a) = setup();
    let comb = Combiner::new(&a, &band);
    let snr = Snr::from_db(-10.0).unwrap();
    let pts = points();
    for bound in [Bound::KnownPilot, Bound::Conditional] {
        let map =
            single_user_peb_map(&ula, &comb, &pts, bound, SNAPSHOTS, &NoiseReference::PerPoint(snr)).unwrap();
        assert_eq!(map.len(), pts.len());
        let (mut finite, mut worst) = (0, 0.0f64);
        for (p, &m) in pts.iter().zip(&map) {
            assert!(!m.is_nan(), "{bound:?} at {p:?}: NaN");
            let g = general(&ula, &band, &comb, *p, snr, bound);
            assert!(rel(m, g) <= TOL, "{bound:?} at {p:?}: map {m} vs general {g}");
            worst = worst.max(rel(m, g));
            finite += usize::from(m.is_finite());
        }
        eprintln!("{bound:?}: map vs general path, largest relative difference {worst:.2e}");
        // Every grid point is a valid, identifiable position; the three others are not.
        assert_eq!(finite, 36, "{bound:?}: {map:?}");
        assert!(map[36..].iter().all(|v| *v == f64::INFINITY), "{bound:?}: {:?}", &map[36..]);
    }
}

#[test]
fn fixed_noise_equals_per_point_at_the_reference_and_scales_with_path_loss_elsewhere() {
    let (ula, band, a) = setup();
    let comb = Combiner::new(&a, &band);
    let snr = Snr::from_db(-5.0).unwrap();
    let p0 = Polar::new(3.0, 0.3);
    // σ_m² = α_m(p0)² / SNR with α_m = c / (4π f_m d) (docs/model.md §5), written out here.
    let c = 299_792_458.0;
    let alpha2 = |f: f64, d: f64| (c / (4.0 * std::f64::consts::PI * f * d)).powi(2);
    let sigma2: Vec<f64> =
        band.frequencies_hz().iter().map(|&f| alpha2(f, p0.range_m) / snr.linear()).collect();
    let fixed = NoiseReference::Fixed(sigma2);
    let mut pts = points();
    pts.push(p0.to_cartesian());
    for bound in [Bound::KnownPilot, Bound::Conditional] {
        let f = single_user_peb_map(&ula, &comb, &pts, bound, SNAPSHOTS, &fixed).unwrap();
        let pp =
            single_user_peb_map(&ula, &comb, &pts, bound, SNAPSHOTS, &NoiseReference::PerPoint(snr)).unwrap();
        // At the reference point the two references are the same noise.
        let (fr, pr) = (f[pts.len() - 1], pp[pts.len() - 1]);
        assert!(rel(fr, pr) <= 1e-13, "{bound:?} at p0: Fixed {fr} vs PerPoint {pr}");
        for (i, p) in pts.iter().enumerate() {
            let d = p.to_polar().range_m;
            // FIM ∝ α_m(p)²/σ_m² = (d0/d)² SNR for every m: the PEB grows as d/d0.
            let scaled = pp[i] * d / p0.range_m;
            assert!(rel(f[i], scaled) <= 1e-12, "{bound:?} at {p:?}: Fixed {} vs {scaled}", f[i]);
            // Independently: a one-user scenario at p whose SNR gives exactly these σ_m².
            if let Ok(s) = Snr::from_linear(snr.linear() * (p0.range_m / d).powi(2)) {
                let g = general(&ula, &band, &comb, *p, s, bound);
                assert!(rel(f[i], g) <= TOL, "{bound:?} at {p:?}: Fixed map {} vs general {g}", f[i]);
            }
        }
        // Path loss is in the map: the far corner is worse than the same point at per-point SNR.
        assert!(f[35] > pp[35] * 1.5, "{bound:?}: {} vs {}", f[35], pp[35]);
    }
}

#[test]
fn map_does_not_depend_on_threads_and_rejects_mismatched_inputs() {
    let (ula, band, a) = setup();
    let comb = Combiner::new(&a, &band);
    // Enough points to be split between threads (the map parallelises in blocks of 64).
    let pts: Vec<Cartesian> =
        (0..400).map(|i| Cartesian::new(0.5 + 0.02 * i as f64, -2.0 + 0.01 * i as f64)).collect();
    let noise = NoiseReference::PerPoint(Snr::from_db(0.0).unwrap());
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap().install(|| {
            single_user_peb_map(&ula, &comb, &pts, Bound::Conditional, SNAPSHOTS, &noise).unwrap()
        })
    };
    let one = run(1);
    assert!(one.iter().all(|v| v.is_finite()));
    assert_eq!(
        one.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
        run(2).iter().map(|v| v.to_bits()).collect::<Vec<_>>()
    );
    // A noise vector of the wrong length, and a combiner for another array.
    let short = NoiseReference::Fixed(vec![1e-12; 7]);
    let e = single_user_peb_map(&ula, &comb, &pts, Bound::KnownPilot, SNAPSHOTS, &short).unwrap_err();
    assert!(matches!(e, CrbError::Mismatch { expected: 8, got: 7, .. }), "{e}");
    let other = Ula::new(32, 5e-4).unwrap();
    let e = single_user_peb_map(&other, &comb, &pts, Bound::KnownPilot, SNAPSHOTS, &noise).unwrap_err();
    assert!(matches!(e, CrbError::Mismatch { expected: 32, got: 64, .. }), "{e}");
    // A noise variance that is not a finite positive number, on any subcarrier.
    for bad in [f64::NAN, 0.0, -1e-12, f64::INFINITY] {
        let mut v = vec![1e-12; 8];
        v[5] = bad;
        let e =
            single_user_peb_map(&ula, &comb, &pts, Bound::KnownPilot, SNAPSHOTS, &NoiseReference::Fixed(v))
                .unwrap_err();
        assert!(matches!(e, CrbError::InvalidParameter { name: "noise variance", .. }), "{bad}: {e}");
    }
}
