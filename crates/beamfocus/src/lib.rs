//! beamfocus (placeholder)
