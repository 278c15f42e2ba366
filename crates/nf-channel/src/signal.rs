//! Pilots, noise and snapshots of docs/model.md §5, with reproducible per-trial random streams.

#![allow(non_snake_case)]

use faer::{Mat, c64};
use rand::{Rng, RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

use crate::steering::{UserGeometry, path_gain, steering};
use crate::{ChannelError, Polar, Ula};

/// The random generator of every Monte Carlo trial: ChaCha8, value-stable across releases.
pub type TrialRng = ChaCha8Rng;

/// The generator of trial `trial` under master seed `seed`: `ChaCha8Rng::seed_from_u64(seed)`
/// on stream `trial` (2⁶⁴ independent streams, O(1) to reach). A trial's numbers depend only on
/// `(seed, trial)`, never on which thread runs it or in which order.
pub fn trial_rng(seed: u64, trial: u64) -> TrialRng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(trial);
    rng
}

/// A signal-to-noise ratio per antenna and per subcarrier (docs/model.md §5).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Snr {
    linear: f64,
}

impl Snr {
    /// From decibels: `SNR_lin = 10^(dB/10)`, for `|dB| ≤` [`Snr::MAX_ABS_DB`].
    pub fn from_db(db: f64) -> Result<Self, ChannelError> {
        if !db.is_finite() {
            return Err(ChannelError::NonFinite { name: "snr_db", value: db });
        }
        if db.abs() > Self::MAX_ABS_DB {
            return Err(ChannelError::SnrOutOfRange { db });
        }
        Self::from_linear(10f64.powf(db / 10.0))
    }

    /// The largest `|SNR|` in dB: a power ratio of `10^±30`. Beyond it the noise variances
    /// (`σ² = α²/SNR`) or the Fisher information (`∝ SNR k² N³`) leave the range of `f64` for
    /// some arrays and bands (3000 dB made Table I's FIM infinite); no receiver is near it.
    pub const MAX_ABS_DB: f64 = 300.0;

    /// From a linear ratio in `[1e-30, 1e30]` (the dB range of [`Snr::MAX_ABS_DB`]).
    pub fn from_linear(linear: f64) -> Result<Self, ChannelError> {
        if (1e-30..=1e30).contains(&linear) {
            Ok(Self { linear })
        } else {
            Err(ChannelError::InvalidSnr { value: linear })
        }
    }

    /// Linear value.
    pub fn linear(&self) -> f64 {
        self.linear
    }

    /// Value in dB.
    pub fn db(&self) -> f64 {
        10.0 * self.linear.log10()
    }
}

/// Per-subcarrier noise variances `σ_m² = (Σ_k α_{m,k}²) / SNR_lin` (docs/model.md §5).
pub fn noise_variances(freqs_hz: &[f64], users: &[Polar], snr: Snr) -> Vec<f64> {
    freqs_hz
        .iter()
        .map(|&f| users.iter().map(|u| path_gain(f, u.range_m).powi(2)).sum::<f64>() / snr.linear())
        .collect()
}

/// One circularly symmetric complex Gaussian sample `CN(0, variance)`.
pub fn complex_gaussian<R: Rng + ?Sized>(rng: &mut R, variance: f64) -> c64 {
    let s = (0.5 * variance).sqrt();
    let re: f64 = rng.sample(StandardNormal);
    let im: f64 = rng.sample(StandardNormal);
    c64::new(s * re, s * im)
}

/// Pilot symbols `c_k(l)`: `K × L`, unit modulus (docs/model.md §5). The same symbol is sent on every
/// subcarrier.
#[derive(Debug, Clone)]
pub struct Pilots {
    symbols: Mat<c64>,
}

impl Pilots {
    /// I.i.d. uniform phases across users and snapshots. Draw order: user-major, then snapshot.
    pub fn random<R: Rng + ?Sized>(users: usize, snapshots: usize, rng: &mut R) -> Self {
        let mut symbols = Mat::zeros(users, snapshots);
        for k in 0..users {
            for l in 0..snapshots {
                let phi: f64 = rng.random_range(0.0..std::f64::consts::TAU);
                symbols[(k, l)] = c64::from_polar(1.0, phi);
            }
        }
        Self { symbols }
    }

    /// Pilots from a given `K × L` matrix; every entry must be finite with unit modulus to 1e-12.
    pub fn from_symbols(symbols: Mat<c64>) -> Result<Self, ChannelError> {
        for j in 0..symbols.ncols() {
            for i in 0..symbols.nrows() {
                let a = symbols[(i, j)].norm();
                if !a.is_finite() || (a - 1.0).abs() > 1e-12 {
                    return Err(ChannelError::NonFinite { name: "pilot modulus (must be 1)", value: a });
                }
            }
        }
        Ok(Self { symbols })
    }

    /// The `K × L` symbol matrix.
    pub fn symbols(&self) -> &Mat<c64> {
        &self.symbols
    }

    /// Number of users `K`.
    pub fn users(&self) -> usize {
        self.symbols.nrows()
    }

    /// Number of snapshots `L`.
    pub fn snapshots(&self) -> usize {
        self.symbols.ncols()
    }

    /// Pilot Gram `P_{ab} = Σ_l c_a(l)* c_b(l)` (docs/model.md §7), `K × K`; `E[P] = L·I`.
    pub fn gram(&self) -> Mat<c64> {
        let C = &self.symbols;
        C.conjugate() * C.transpose()
    }
}

/// Element-domain snapshots `x_m(l) = Σ_k s_{m,k} c_k(l) + z_m(l)` (docs/model.md §5): one `N × L`
/// matrix per subcarrier, noise `z ~ CN(0, σ_m² I_N)`. Noise draw order: subcarrier, snapshot,
/// element. This is the exact, slow path (N-dimensional noise); reduced-dimension synthesis
/// belongs to the layers that know the combiner.
pub fn element_snapshots<R: Rng + ?Sized>(
    ula: &Ula,
    freqs_hz: &[f64],
    users: &[Polar],
    pilots: &Pilots,
    noise_var: &[f64],
    rng: &mut R,
) -> Vec<Mat<c64>> {
    assert_eq!(pilots.users(), users.len(), "pilots and users disagree on K");
    assert_eq!(noise_var.len(), freqs_hz.len(), "one noise variance per subcarrier");
    let geoms: Vec<UserGeometry> = users.iter().map(|&u| UserGeometry::new(ula, u)).collect();
    let n = ula.elements();
    let l_count = pilots.snapshots();
    freqs_hz
        .iter()
        .zip(noise_var)
        .map(|(&f, &var)| {
            let S = Mat::from_fn(n, users.len(), |i, k| steering(&geoms[k], f)[i]);
            let mut X = &S * pilots.symbols();
            for l in 0..l_count {
                for i in 0..n {
                    X[(i, l)] += complex_gaussian(rng, var);
                }
            }
            X
        })
        .collect()
}
