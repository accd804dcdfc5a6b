//! JSON landmarks.
