//! Generalized Procrustes analysis.
