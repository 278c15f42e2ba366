//! # ap-mle
//!
//! Maximum-likelihood localisation by alternating projection (the paper's Algorithm 1,
//! MODEL.md §6): sample covariances from combined snapshots, the concentrated log-likelihood
//! `J(η) = Σ_m tr(P[S_m(η)] R_m)` through the structured combiner, a coarse-to-fine search in
//! `(1/d, sin θ)` with local refinement, the AP sweeps, and a Monte Carlo harness with per-trial
//! random streams. (Filled by the ap-mle issue; this crate currently holds no items.)
