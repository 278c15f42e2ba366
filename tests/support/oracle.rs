//! Slow, obviously correct versions of the fast kernels: dense `Q_m`, full-length steering
//! vectors, direct sums, explicit nuisance parameters. Tests and benches compare against them.

#![allow(non_snake_case)]

use faer::{Mat, c64};
use fim_crb::{Bound, FisherInfo};
use hybrid_array::Combiner;
use nf_channel::steering::{path_gain, steering_polar_derivatives, wavenumber};
use nf_channel::{Pilots, Polar, Ula, UserGeometry};

/// Pilot weights `W_{ab}`: `L·I` for `None`, the realized Gram otherwise.
fn pilot_weights(k: usize, snapshots: usize, pilots: Option<&Pilots>) -> Mat<c64> {
    match pilots {
        Some(p) => p.gram(),
        None => Mat::from_fn(k, k, |a, b| c64::new(if a == b { snapshots as f64 } else { 0.0 }, 0.0)),
    }
}

/// Dense KnownPilot FIM: `F = (2/(N_t N_s)) Σ_m σ_m⁻² Re{(G_mᴴ Q_mᴴ Q_m G_m) ∘ P̃}` with the
/// dense `Q_m` and full steering derivatives of nf-channel.
pub fn dense_known_pilot_fim(
    ula: &Ula,
    comb: &Combiner,
    users: &[Polar],
    noise_var: &[f64],
    snapshots: usize,
    pilots: Option<&Pilots>,
) -> FisherInfo {
    let k = users.len();
    let W = pilot_weights(k, snapshots, pilots);
    let geoms: Vec<UserGeometry> = users.iter().map(|&u| UserGeometry::new(ula, u)).collect();
    let mut F = Mat::<f64>::zeros(2 * k, 2 * k);
    for (m, &f) in comb.frequencies_hz().iter().enumerate() {
        let Q = comb.to_dense(m);
        let mut G = Mat::<c64>::zeros(ula.elements(), 2 * k);
        for (u, g) in geoms.iter().enumerate() {
            let [_, sd, st] = steering_polar_derivatives(g, f);
            for n in 0..ula.elements() {
                G[(n, u)] = sd[n];
                G[(n, k + u)] = st[n];
            }
        }
        let QG = &Q * &G;
        let H = QG.adjoint() * &QG;
        let c = 2.0 / (comb.gain() * noise_var[m]);
        for i in 0..2 * k {
            for j in 0..2 * k {
                F[(i, j)] += c * (H[(i, j)] * W[(i % k, j % k)]).re;
            }
        }
    }
    FisherInfo::from_polar(users.to_vec(), F)
}

/// Dense Conditional FIM, naive: `P⊥ = I − Ā(ĀᴴĀ)⁻¹Āᴴ` with the full range column
/// (loses digits at Table I; exact enough for small, strongly near-field cases).
pub fn dense_conditional_fim(
    ula: &Ula,
    comb: &Combiner,
    users: &[Polar],
    noise_var: &[f64],
    snapshots: usize,
    pilots: Option<&Pilots>,
) -> FisherInfo {
    use faer::linalg::solvers::DenseSolveCore;
    let k = users.len();
    let W = pilot_weights(k, snapshots, pilots);
    let geoms: Vec<UserGeometry> = users.iter().map(|&u| UserGeometry::new(ula, u)).collect();
    let mut F = Mat::<f64>::zeros(2 * k, 2 * k);
    for (m, &f) in comb.frequencies_hz().iter().enumerate() {
        let Q = comb.to_dense(m);
        let kw = wavenumber(f);
        let n = ula.elements();
        let mut A = Mat::<c64>::zeros(n, k);
        let mut D = Mat::<c64>::zeros(n, 2 * k);
        for (u, g) in geoms.iter().enumerate() {
            for i in 0..n {
                let (s, c) = (kw * g.dist_m[i]).sin_cos();
                let e = c64::new(c, -s);
                A[(i, u)] = e;
                D[(i, u)] = e * c64::new(0.0, -kw * g.ddist_drange[i]);
                D[(i, k + u)] = e * c64::new(0.0, -kw * g.ddist_dangle_m[i]);
            }
        }
        let QA = &Q * &A;
        let QD = &Q * &D;
        let gram = QA.adjoint() * &QA;
        let inv = gram.partial_piv_lu().inverse();
        let P = &QA * &inv * QA.adjoint();
        let Pp = Mat::<c64>::identity(Q.nrows(), Q.nrows()) - P;
        let H = QD.adjoint() * &Pp * &QD;
        let c = 2.0 / (comb.gain() * noise_var[m]);
        for i in 0..2 * k {
            for j in 0..2 * k {
                let (a, b) = (i % k, j % k);
                let amp = path_gain(f, users[a].range_m) * path_gain(f, users[b].range_m);
                F[(i, j)] += c * (H[(i, j)] * W[(a, b)] * amp).re;
            }
        }
    }
    FisherInfo::from_polar(users.to_vec(), F)
}

/// Unit-amplitude effective steering `ā_{m,k} = Q_m exp(−j v_{m,k})` at a polar position.
fn effective_steering(ula: &Ula, comb: &Combiner, m: usize, user: Polar) -> Vec<c64> {
    let g = UserGeometry::new(ula, user);
    let kw = wavenumber(comb.frequencies_hz()[m]);
    let x: Vec<c64> = g
        .dist_m
        .iter()
        .map(|&d| {
            let (s, c) = (kw * d).sin_cos();
            c64::new(c, -s)
        })
        .collect();
    let mut y = vec![c64::new(0.0, 0.0); comb.partition().rf_chains()];
    comb.apply_into(m, &x, &mut y);
    y
}

/// Brute-force Conditional FIM with the nuisance amplitudes carried explicitly: the real
/// parameter vector is `[η (2K); Re β, Im β for every (m, l, k)]` with the mean
/// `μ_m(l) = Σ_k β_{m,k}(l) ā_{m,k}(η)` and `β = α c`; derivatives in η by central differences
/// (steps `h_d` metres, `h_θ` radians); the FIM of η is the Schur complement of the nuisance
/// block, one `(m, l)` block at a time.
pub fn brute_force_conditional_fim(
    ula: &Ula,
    comb: &Combiner,
    users: &[Polar],
    noise_var: &[f64],
    pilots: &Pilots,
    h_d: f64,
    h_theta: f64,
) -> FisherInfo {
    use faer::linalg::solvers::DenseSolveCore;
    let k = users.len();
    let nd = comb.partition().rf_chains();
    let np = 2 * k;
    let mut F = Mat::<f64>::zeros(np, np);
    for (m, &f) in comb.frequencies_hz().iter().enumerate() {
        // dā/dη_j for every user parameter, by central differences.
        let mut dA = vec![vec![c64::new(0.0, 0.0); nd]; np];
        let mut A = vec![vec![c64::new(0.0, 0.0); nd]; k];
        for u in 0..k {
            A[u] = effective_steering(ula, comb, m, users[u]);
            for (j, (dd, dt)) in [(h_d, 0.0), (0.0, h_theta)].into_iter().enumerate() {
                let p = Polar::new(users[u].range_m + dd, users[u].angle_rad + dt);
                let q = Polar::new(users[u].range_m - dd, users[u].angle_rad - dt);
                let (ap, aq) = (effective_steering(ula, comb, m, p), effective_steering(ula, comb, m, q));
                let h = if j == 0 { h_d } else { h_theta };
                dA[j * k + u] = ap.iter().zip(&aq).map(|(a, b)| (a - b) / (2.0 * h)).collect();
            }
        }
        let w = 2.0 / (comb.gain() * noise_var[m]);
        for l in 0..pilots.snapshots() {
            let beta: Vec<c64> =
                (0..k).map(|u| pilots.symbols()[(u, l)] * path_gain(f, users[u].range_m)).collect();
            // Real parameter derivative vectors (complex N_d-vectors): η columns then Re/Im β.
            let mut cols: Vec<Vec<c64>> = Vec::with_capacity(np + 2 * k);
            for (j, dcol) in dA.iter().enumerate() {
                let u = j % k;
                cols.push(dcol.iter().map(|z| z * beta[u]).collect());
            }
            for a in &A {
                cols.push(a.clone());
                cols.push(a.iter().map(|z| z * c64::new(0.0, 1.0)).collect());
            }
            let t = cols.len();
            let full = Mat::from_fn(t, t, |i, j| {
                w * cols[i].iter().zip(&cols[j]).map(|(a, b)| a.conj() * b).sum::<c64>().re
            });
            let Fee = full.submatrix(0, 0, np, np);
            let Feb = full.submatrix(0, np, np, t - np);
            let Fbb = full.submatrix(np, np, t - np, t - np).to_owned();
            let schur = Fee.to_owned() - Feb * Fbb.partial_piv_lu().inverse() * Feb.transpose();
            F += schur;
        }
    }
    FisherInfo::from_polar(users.to_vec(), F)
}

/// The straightforward single-user PEB map: dense `Q_m` (built once, as a numpy user would),
/// full steering vectors allocated per point, `2×2` FIM, inverse, `J⁻¹`. The speed baseline of
/// the `K = 1` fast path, and its oracle.
///
/// # Panics
/// For the pilot-aware bounds (`tests/pilot.rs` of fim-crb has their dense form).
#[allow(clippy::too_many_arguments)]
pub fn naive_single_user_peb(
    ula: &Ula,
    dense_q: &[Mat<c64>],
    freqs_hz: &[f64],
    gain: f64,
    user: Polar,
    bound: Bound,
    snapshots: usize,
    snr_linear: f64,
) -> f64 {
    let geom = UserGeometry::new(ula, user);
    let mut F = [[0.0; 2]; 2];
    for (m, &f) in freqs_hz.iter().enumerate() {
        let alpha = path_gain(f, user.range_m);
        let var = alpha * alpha / snr_linear;
        let c = 2.0 * snapshots as f64 / (gain * var);
        let Q = &dense_q[m];
        let cols: Vec<faer::Col<c64>> = match bound {
            Bound::KnownPilot => {
                let [_, sd, st] = steering_polar_derivatives(&geom, f);
                vec![Q * &sd, Q * &st]
            }
            Bound::Conditional => {
                let [s, sd, st] = steering_polar_derivatives(&geom, f);
                let (qs, qd, qt) = (Q * &s, Q * &sd, Q * &st);
                let n2 = qs.squared_norm_l2();
                let proj = |v: &faer::Col<c64>| {
                    let coef = (qs.adjoint() * v) / c64::new(n2, 0.0);
                    v - &qs * faer::Scale(coef)
                };
                vec![proj(&qd), proj(&qt)]
            }
            other => panic!("naive_single_user_peb covers known-pilot and conditional, not {}", other.name()),
        };
        for i in 0..2 {
            for j in 0..2 {
                F[i][j] += c * (cols[i].adjoint() * &cols[j]).re;
            }
        }
    }
    let fim = FisherInfo::from_polar(vec![user], Mat::from_fn(2, 2, |i, j| F[i][j]));
    fim.peb().map(|p| p.total_m).unwrap_or(f64::INFINITY)
}
