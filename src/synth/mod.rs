//! The synthetic face generator.
