//! The error type of the channel layer.

use thiserror::Error;

/// Everything a user can get wrong when describing a near-field scenario.
///
/// Each variant names the offending quantity and the constraint it violates, so that a CLI can
/// print it as is.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum ChannelError {
    /// A parameter that must be a finite number is NaN or infinite.
    #[error("{name} must be finite, got {value}")]
    NonFinite {
        /// Name of the parameter.
        name: &'static str,
        /// The value given.
        value: f64,
    },
    /// A parameter that must be strictly positive is not.
    #[error("{name} must be > 0, got {value}")]
    NotPositive {
        /// Name of the parameter.
        name: &'static str,
        /// The value given.
        value: f64,
    },
    /// A parameter that must be zero or positive is negative.
    #[error("{name} must be >= 0, got {value}")]
    Negative {
        /// Name of the parameter.
        name: &'static str,
        /// The value given.
        value: f64,
    },
    /// A count that must be at least `min` is smaller.
    #[error("{name} must be at least {min}, got {value}")]
    CountTooSmall {
        /// Name of the count.
        name: &'static str,
        /// The minimum accepted.
        min: usize,
        /// The value given.
        value: usize,
    },
    /// A user is not in front of the array (`d > 0`, `|θ| < π/2`, docs/model.md §1).
    #[error(
        "user {user}: position (range {range_m} m, angle {angle_rad} rad) is not in front of the array: need range > 0 and |angle| < pi/2"
    )]
    UserNotInFront {
        /// 0-based user index.
        user: usize,
        /// Range in metres.
        range_m: f64,
        /// Angle from broadside in radians.
        angle_rad: f64,
    },
    /// A user sits on (or numerically on) an array element.
    #[error("user {user} is within {distance_m} m of element {element}: a user may not sit on an element")]
    UserOnElement {
        /// 0-based user index.
        user: usize,
        /// 0-based element index.
        element: usize,
        /// Distance to that element in metres.
        distance_m: f64,
    },
    /// The lowest subcarrier would be at or below 0 Hz.
    #[error(
        "bandwidth {bandwidth_hz} Hz is too large for carrier {carrier_hz} Hz: the lowest subcarrier must be above 0 Hz"
    )]
    BandTooWide {
        /// Carrier frequency in hertz.
        carrier_hz: f64,
        /// Bandwidth in hertz.
        bandwidth_hz: f64,
    },
    /// A linear SNR must lie in `[1e-30, 1e30]`.
    #[error("linear SNR must be in [1e-30, 1e30] (±300 dB), got {value:.3e}")]
    InvalidSnr {
        /// The value given.
        value: f64,
    },
    /// An SNR in dB beyond `±Snr::MAX_ABS_DB`.
    #[error(
        "SNR = {db} dB (signal.snr_db or --snr-db) is outside [-300, 300] dB: beyond a power ratio of 1e±30 the noise variances or the Fisher information leave the range of f64"
    )]
    SnrOutOfRange {
        /// The value given, dB.
        db: f64,
    },
    /// A scenario with no users.
    #[error("a scenario needs at least one user")]
    NoUsers,
    /// `N_y · N_z` does not fit in `usize`.
    #[error("an array of {per_row} elements per row and {rows} rows is too large")]
    ArrayTooLarge {
        /// Elements per row `N_y`.
        per_row: usize,
        /// Rows `N_z`.
        rows: usize,
    },
    /// An elevation outside `(−π/2, π/2)` (docs/model.md §10).
    #[error("user {user}: elevation {elevation_rad} rad is out of range: need |elevation| < pi/2")]
    ElevationOutOfRange {
        /// 0-based user index.
        user: usize,
        /// Elevation in radians.
        elevation_rad: f64,
    },
    /// A non-zero elevation on a one-row array, where it is not identifiable (docs/model.md §10).
    #[error(
        "user {user}: elevation {elevation_rad} rad needs a planar array (rows >= 2); with rows = 1 the elevation must be 0"
    )]
    ElevationWithoutRows {
        /// 0-based user index.
        user: usize,
        /// Elevation in radians.
        elevation_rad: f64,
    },
}

impl ChannelError {
    /// True when the caller's input is at fault. Every variant of this layer describes a value
    /// outside its domain, so this is always true; the match is exhaustive so that a variant
    /// describing a computational failure must be classified when it is added.
    pub fn is_input_error(&self) -> bool {
        match self {
            ChannelError::NonFinite { .. }
            | ChannelError::NotPositive { .. }
            | ChannelError::Negative { .. }
            | ChannelError::CountTooSmall { .. }
            | ChannelError::UserNotInFront { .. }
            | ChannelError::UserOnElement { .. }
            | ChannelError::BandTooWide { .. }
            | ChannelError::InvalidSnr { .. }
            | ChannelError::SnrOutOfRange { .. }
            | ChannelError::NoUsers
            | ChannelError::ArrayTooLarge { .. }
            | ChannelError::ElevationOutOfRange { .. }
            | ChannelError::ElevationWithoutRows { .. } => true,
        }
    }
}
