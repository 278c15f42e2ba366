//! The physical scenario: array, band, users and signal settings, with Table I as default.

use crate::signal::{Snr, noise_variances};
use crate::{Band, ChannelError, Polar, Ula};

/// A near-field localisation scenario (docs/model.md §1, §2, §5): the array, the band, the users, the
/// number of snapshots `L` and the SNR. The hybrid partition belongs to `hybrid-array`.
///
/// Its default is the paper's Table I (docs/model.md §9):
/// ```
/// use nf_channel::Scenario;
/// let s = Scenario::default();
/// assert_eq!((s.ula().elements(), s.band().subcarriers(), s.snapshots()), (256, 12, 256));
/// assert_eq!(s.users().len(), 2);
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    ula: Ula,
    band: Band,
    users: Vec<Polar>,
    snapshots: usize,
    snr: Snr,
}

impl Scenario {
    /// A validated scenario: at least one user, every user valid for `ula`
    /// ([`Polar::validate`]), `snapshots ≥ 1`.
    pub fn new(
        ula: Ula,
        band: Band,
        users: Vec<Polar>,
        snapshots: usize,
        snr: Snr,
    ) -> Result<Self, ChannelError> {
        if users.is_empty() {
            return Err(ChannelError::NoUsers);
        }
        for (k, u) in users.iter().enumerate() {
            u.validate(k, &ula)?;
        }
        if snapshots < 1 {
            return Err(ChannelError::CountTooSmall { name: "signal.snapshots", min: 1, value: snapshots });
        }
        Ok(Self { ula, band, users, snapshots, snr })
    }

    /// Table I: `f_c = 300 GHz, B = 30 GHz, M = 12, L = 256, N = 256, Δ = 0.5 mm`, SNR −10 dB,
    /// users at (8 m, π/3) and (8 m, π/4).
    pub fn table_i() -> Self {
        Self {
            ula: Ula::new(256, 5e-4).expect("Table I array is valid"),
            band: Band::new(300e9, 30e9, 12).expect("Table I band is valid"),
            users: vec![
                Polar::new(8.0, std::f64::consts::FRAC_PI_3),
                Polar::new(8.0, std::f64::consts::FRAC_PI_4),
            ],
            snapshots: 256,
            snr: Snr::from_db(-10.0).expect("finite"),
        }
    }

    /// The array.
    pub fn ula(&self) -> &Ula {
        &self.ula
    }

    /// The band.
    pub fn band(&self) -> &Band {
        &self.band
    }

    /// The users' true positions.
    pub fn users(&self) -> &[Polar] {
        &self.users
    }

    /// Number of snapshots `L`.
    pub fn snapshots(&self) -> usize {
        self.snapshots
    }

    /// SNR per antenna and per subcarrier.
    pub fn snr(&self) -> Snr {
        self.snr
    }

    /// Subcarrier frequencies `f_m`, Hz.
    pub fn frequencies_hz(&self) -> Vec<f64> {
        self.band.frequencies_hz()
    }

    /// Noise variances `σ_m²` (docs/model.md §5).
    pub fn noise_variances(&self) -> Vec<f64> {
        noise_variances(&self.frequencies_hz(), &self.users, self.snr)
    }

    /// The same scenario at another SNR.
    pub fn with_snr(&self, snr: Snr) -> Self {
        Self { snr, ..self.clone() }
    }

    /// The same scenario with `snapshots ≥ 1` snapshots.
    pub fn with_snapshots(&self, snapshots: usize) -> Result<Self, ChannelError> {
        Self::new(self.ula, self.band, self.users.clone(), snapshots, self.snr)
    }

    /// The same scenario with other users (validated).
    pub fn with_users(&self, users: Vec<Polar>) -> Result<Self, ChannelError> {
        Self::new(self.ula, self.band, users, self.snapshots, self.snr)
    }

    /// The same scenario with another band.
    pub fn with_band(&self, band: Band) -> Self {
        Self { band, ..self.clone() }
    }
}

impl Default for Scenario {
    fn default() -> Self {
        Self::table_i()
    }
}
