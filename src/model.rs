//! The trained model file.
