//! # manifold-opt
//!
//! Generic Riemannian optimisation with no knowledge of radio: manifolds (complex circle,
//! real and complex spheres), problems (cost and Euclidean gradient from one shared product),
//! solvers (Riemannian conjugate gradient with several beta rules and Armijo backtracking,
//! steepest descent, the phase power iteration for quadratic forms), multi-start, and
//! quadratic-form helpers. (Filled by the manifold-opt issue; this crate currently holds no
//! items.)
