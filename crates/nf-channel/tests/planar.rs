//! The planar geometry of docs/model.md §10: `rows = 1` is the linear array to the bit (both
//! branches of the distance kernel), distances against the direct 3-D Euclidean formula,
//! polar ⇄ Cartesian, the Jacobians, and typed errors for bad input.

use nf_channel::planar::{planar_element_distance_excess_m, planar_element_distance_m};
use nf_channel::{
    Band, Cartesian3, ChannelError, PlanarGeometry, PlanarScenario, Polar, Snr, Spherical, Ula, Ura,
    UserGeometry,
};

/// Ranges on both sides of the series switch of the linear kernel (4.14 m for 256 × 0.5 mm).
const RANGES: [f64; 9] = [0.3, 1.0, 3.9, 4.13, 4.15, 6.0, 8.0, 40.0, 300.0];

fn same_bits(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
}

#[test]
fn one_row_is_the_linear_array_to_the_bit() {
    let ula = Ula::new(256, 5e-4).unwrap();
    let ura = Ura::from_ula(&ula);
    assert_eq!(ura.aperture_m().to_bits(), ula.aperture_m().to_bits());
    let mut checked = 0;
    for &d in &RANGES {
        for j in -15..=15 {
            let theta = 1.5 * j as f64 / 15.0;
            let lin = UserGeometry::new(&ula, Polar::new(d, theta));
            let pl = PlanarGeometry::new(&ura, Spherical::new(d, theta, 0.0));
            let v = pl.azimuth_view();
            assert!(same_bits(&v.dist_m, &lin.dist_m), "d_n at ({d}, {theta})");
            assert!(same_bits(&v.excess_m, &lin.excess_m), "excess at ({d}, {theta})");
            assert!(same_bits(&v.ddist_drange, &lin.ddist_drange), "dd_n/dd at ({d}, {theta})");
            assert!(
                same_bits(&v.ddist_drange_curvature, &lin.ddist_drange_curvature),
                "curvature at ({d}, {theta})"
            );
            assert!(same_bits(&v.ddist_dangle_m, &lin.ddist_dangle_m), "dd_n/dtheta at ({d}, {theta})");
            checked += 1;
        }
    }
    assert_eq!(checked, RANGES.len() * 31);
}

#[test]
fn first_row_of_a_planar_array_at_zero_elevation_is_the_linear_row() {
    // 64 × 4: its row-0 elements at φ = 0 see the 64-element ULA; the branch switch uses the
    // diagonal aperture, so compare only where both take the square-root branch (d < 1 m) or
    // both the series (d > 1.1 m: D = 31.6 mm, switch at 1.05 m; the row alone switches at 1.04 m).
    let ura = Ura::new(64, 4, 5e-4, 5e-4).unwrap();
    let ula = Ura::new(64, 1, 5e-4, 5e-4).unwrap().row();
    for &d in &[0.2, 0.5, 0.9, 1.2, 3.0, 20.0] {
        for &theta in &[-1.2, -0.3, 0.0, 0.7, 1.4] {
            let lin = UserGeometry::new(&ula, Polar::new(d, theta));
            let pl = PlanarGeometry::new(&ura, Spherical::new(d, theta, 0.0));
            let row = 0..64;
            assert!(same_bits(&pl.dist_m()[row.clone()], &lin.dist_m), "({d}, {theta})");
            assert!(same_bits(&pl.excess_m()[row.clone()], &lin.excess_m));
            assert!(same_bits(&pl.ddist_drange_curvature()[row.clone()], &lin.ddist_drange_curvature));
            assert!(same_bits(&pl.ddist_dazimuth_m()[row], &lin.ddist_dangle_m));
        }
    }
}

#[test]
fn planar_distances_match_the_direct_euclidean_formula() {
    // |p − e_n| by three coordinate differences (no cancellation-free rewrite) against the
    // kernel, both branches (switch at 4.3 m for 128 × 8 at 0.5 mm): |Δd| ≤ 4 ulp(d) and the
    // excess against d_n − d recomputed from the closed form of the excess, ≤ 4 ulp + 1e-19 m.
    let ura = Ura::new(128, 8, 5e-4, 7e-4).unwrap();
    for &d in &[0.05, 0.4, 2.0, 4.0, 4.5, 8.0, 100.0] {
        for &(theta, phi) in &[(0.0, 0.0), (1.0, 0.1), (-0.7, -0.4), (0.3, 1.2), (1.5, -1.5)] {
            let user = Spherical::new(d, theta, phi);
            let p = user.to_cartesian();
            let g = PlanarGeometry::new(&ura, user);
            for n in 0..ura.elements() {
                let (y, z) = ura.position_m(n);
                let direct = Cartesian3::new(0.0, y, z).distance_m(p);
                assert!(
                    (g.dist_m()[n] - direct).abs() <= 4.0 * f64::EPSILON * d,
                    "d_n ({d},{theta},{phi}) {n}"
                );
                let dn = planar_element_distance_m(user, y, z);
                assert!((g.dist_m()[n] - dn).abs() <= 2.0 * f64::EPSILON * dn);
                let e = planar_element_distance_excess_m(user, y, z, dn);
                let tol = 4.0 * f64::EPSILON * e.abs() + 1e-19;
                assert!((g.excess_m()[n] - e).abs() <= tol, "excess ({d},{theta},{phi}) {n}");
            }
        }
    }
}

#[test]
fn spherical_cartesian_round_trip_and_jacobians() {
    for &(d, theta, phi) in &[(1.0, 0.3, 0.1), (4.0, -1.2, -0.9), (0.01, 1.5, 1.4), (30.0, 0.0, 0.0)] {
        let u = Spherical::new(d, theta, phi);
        let back = u.to_cartesian().to_spherical();
        assert!((back.range_m - d).abs() <= 4.0 * f64::EPSILON * d);
        assert!((back.azimuth_rad - theta).abs() <= 1e-15 && (back.elevation_rad - phi).abs() <= 1e-15);
        let (g, j) = (u.jacobian_cartesian_wrt_spherical(), u.jacobian_spherical_wrt_cartesian());
        for a in 0..3 {
            for b in 0..3 {
                let jg: f64 = (0..3).map(|c| j[a][c] * g[c][b]).sum();
                let want = if a == b { 1.0 } else { 0.0 };
                assert!((jg - want).abs() < 1e-13, "J·G at ({d},{theta},{phi})[{a}][{b}] = {jg}");
            }
        }
        // G by central differences of p(η), h = 1e-6 (relative to d for the range).
        let h = [1e-6 * d, 1e-6, 1e-6];
        for c in 0..3 {
            let mut up = [d, theta, phi];
            let mut dn = up;
            up[c] += h[c];
            dn[c] -= h[c];
            let (pu, pd) = (
                Spherical::new(up[0], up[1], up[2]).to_cartesian(),
                Spherical::new(dn[0], dn[1], dn[2]).to_cartesian(),
            );
            let fd = [pu.x_m - pd.x_m, pu.y_m - pd.y_m, pu.z_m - pd.z_m].map(|v| v / (2.0 * h[c]));
            for (r, v) in fd.iter().enumerate() {
                assert!((v - g[r][c]).abs() <= 1e-8 * d.max(1.0), "G[{r}][{c}] at ({d},{theta},{phi})");
            }
        }
    }
}

#[test]
fn bad_planar_input_is_a_typed_error() {
    assert!(matches!(
        Ura::new(16, 0, 5e-4, 5e-4),
        Err(ChannelError::CountTooSmall { name: "array.rows", .. })
    ));
    assert!(matches!(
        Ura::new(0, 4, 5e-4, 5e-4),
        Err(ChannelError::CountTooSmall { name: "array.elements", .. })
    ));
    assert!(matches!(
        Ura::new(16, 4, 5e-4, 0.0),
        Err(ChannelError::NotPositive { name: "array.row_spacing_m", .. })
    ));
    assert!(matches!(
        Ura::new(16, 4, 5e-4, f64::NAN),
        Err(ChannelError::NonFinite { name: "array.row_spacing_m", .. })
    ));
    assert!(matches!(Ura::new(usize::MAX, 2, 5e-4, 5e-4), Err(ChannelError::ArrayTooLarge { .. })));
    let planar = Ura::new(16, 4, 5e-4, 5e-4).unwrap();
    let line = Ura::new(16, 1, 5e-4, 5e-4).unwrap();
    let bad = |u: Spherical, a: &Ura| u.validate(3, a).unwrap_err();
    assert!(matches!(
        bad(Spherical::new(1.0, 0.2, 0.1), &line),
        ChannelError::ElevationWithoutRows { user: 3, .. }
    ));
    assert!(matches!(
        bad(Spherical::new(1.0, 0.2, std::f64::consts::FRAC_PI_2), &planar),
        ChannelError::ElevationOutOfRange { .. }
    ));
    assert!(matches!(bad(Spherical::new(1.0, 0.2, -2.0), &planar), ChannelError::ElevationOutOfRange { .. }));
    assert!(matches!(
        bad(Spherical::new(1.0, 0.2, f64::NAN), &planar),
        ChannelError::NonFinite { name: "users.elevation_rad", .. }
    ));
    assert!(matches!(bad(Spherical::new(-1.0, 0.2, 0.0), &planar), ChannelError::UserNotInFront { .. }));
    assert!(matches!(bad(Spherical::new(1.0, 1.6, 0.0), &planar), ChannelError::UserNotInFront { .. }));
    // On element (p, q) = (3, 2): y = 1.5 mm, z = 1 mm.
    let on = Cartesian3::new(1e-13, 1.5e-3, 1e-3).to_spherical();
    assert!(matches!(bad(on, &planar), ChannelError::UserOnElement { element: 35, .. }));
    assert!(Spherical::new(1.0, 0.2, 0.0).validate(0, &line).is_ok());
    let band = Band::new(300e9, 30e9, 12).unwrap();
    let snr = Snr::from_db(0.0).unwrap();
    assert!(matches!(PlanarScenario::new(planar, band, vec![], 4, snr), Err(ChannelError::NoUsers)));
    assert!(matches!(
        PlanarScenario::new(planar, band, vec![Spherical::new(1.0, 0.2, 0.1)], 0, snr),
        Err(ChannelError::CountTooSmall { name: "signal.snapshots", .. })
    ));
    assert!(matches!(
        PlanarScenario::new(line, band, vec![Spherical::new(1.0, 0.2, 0.1)], 4, snr),
        Err(ChannelError::ElevationWithoutRows { user: 0, .. })
    ));
}

#[test]
fn reference_scenarios_and_the_linear_form() {
    let a = PlanarScenario::ura_a();
    assert_eq!((a.ura().per_row(), a.ura().rows(), a.ura().elements()), (64, 16, 1024));
    assert!((a.ura().fraunhofer_distance_m(300e9) - 2.1).abs() < 0.05);
    assert!(a.linear().is_none());
    let c = PlanarScenario::ura_c();
    assert!((c.ura().fraunhofer_distance_m(300e9) - 8.1).abs() < 0.05);
    let t = nf_channel::Scenario::table_i();
    let back = PlanarScenario::from_linear(&t).linear().unwrap();
    assert_eq!(back, t);
    assert_eq!(PlanarScenario::from_linear(&t).noise_variances(), t.noise_variances());
}
