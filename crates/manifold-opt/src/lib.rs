//! manifold-opt (placeholder)
