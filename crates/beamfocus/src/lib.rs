//! # beamfocus
//!
//! Analog coefficient design for localisation (paper §IV, MODEL.md §8): named objectives (the
//! paper's trace objective, the exact traces of the KnownPilot and Conditional FIMs, and the PEBs
//! themselves), the PS step on the complex circle, the TTD step by 1-D search resolving the
//! carrier period, their alternation, the schemes of the experiments, and Algorithm 2.
//! (Filled by the beamfocus issue; this crate currently holds no items.)
