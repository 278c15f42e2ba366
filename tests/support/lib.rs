//! Shared oracles for the integration tests and benches.
