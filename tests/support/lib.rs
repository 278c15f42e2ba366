//! # nfloc-suite
//!
//! Shared by the workspace-level integration tests, the criterion benches and
//! `cargo xtask verify`: slow oracles ([`oracle`]), the double-double oracle of both bounds ([`precise`]) and the
//! validation checks ([`checks`]).

pub mod checks;
pub mod oracle;
pub mod planar;
pub mod precise;
pub mod precise_planar;
