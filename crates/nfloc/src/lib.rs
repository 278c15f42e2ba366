//! nfloc (placeholder)
