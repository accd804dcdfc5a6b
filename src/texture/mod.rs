//! Texture: sample selection (paper eq. 5).

pub mod select;
