//! The OFDM subcarrier grid of docs/model.md §2.

use crate::ChannelError;
use crate::geometry::positive_finite;

/// `M` subcarriers over bandwidth `B` around carrier `f_c`, with bin centres
/// `f_m = f_c + (m − (M−1)/2)·B/M`, `m = 0..M−1` (docs/model.md §2). `M = 1` gives `f_c`.
///
/// ```
/// use nf_channel::Band;
/// let band = Band::new(300e9, 30e9, 12).unwrap();
/// let f = band.frequencies_hz();
/// assert!((f[0] - 286.25e9).abs() < 1.0 && (f[11] - 313.75e9).abs() < 1.0);
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Band {
    carrier_hz: f64,
    bandwidth_hz: f64,
    subcarriers: usize,
}

impl Band {
    /// A band; `carrier_hz > 0`, `bandwidth_hz ≥ 0` with every subcarrier above 0 Hz,
    /// `subcarriers ≥ 1`.
    pub fn new(carrier_hz: f64, bandwidth_hz: f64, subcarriers: usize) -> Result<Self, ChannelError> {
        positive_finite("band.carrier_hz", carrier_hz)?;
        crate::geometry::finite("band.bandwidth_hz", bandwidth_hz)?;
        if bandwidth_hz < 0.0 {
            return Err(ChannelError::Negative { name: "band.bandwidth_hz", value: bandwidth_hz });
        }
        if subcarriers < 1 {
            return Err(ChannelError::CountTooSmall { name: "band.subcarriers", min: 1, value: subcarriers });
        }
        let band = Self { carrier_hz, bandwidth_hz, subcarriers };
        if band.frequency_hz(0) <= 0.0 {
            return Err(ChannelError::BandTooWide { carrier_hz, bandwidth_hz });
        }
        Ok(band)
    }

    /// Carrier `f_c`, Hz.
    pub fn carrier_hz(&self) -> f64 {
        self.carrier_hz
    }

    /// Bandwidth `B`, Hz.
    pub fn bandwidth_hz(&self) -> f64 {
        self.bandwidth_hz
    }

    /// Number of subcarriers `M`.
    pub fn subcarriers(&self) -> usize {
        self.subcarriers
    }

    /// Subcarrier spacing `B / M`, Hz.
    pub fn spacing_hz(&self) -> f64 {
        self.bandwidth_hz / self.subcarriers as f64
    }

    /// `f_m = f_c + (m − (M−1)/2)·B/M`, Hz.
    pub fn frequency_hz(&self, m: usize) -> f64 {
        self.carrier_hz + (m as f64 - (self.subcarriers as f64 - 1.0) / 2.0) * self.spacing_hz()
    }

    /// All `f_m`, Hz, ascending.
    pub fn frequencies_hz(&self) -> Vec<f64> {
        (0..self.subcarriers).map(|m| self.frequency_hz(m)).collect()
    }

    /// Carrier wavelength `λ_c = c / f_c`, metres.
    pub fn carrier_wavelength_m(&self) -> f64 {
        crate::SPEED_OF_LIGHT_M_PER_S / self.carrier_hz
    }
}
