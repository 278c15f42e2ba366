//! ap-mle (placeholder)
