//! Texture: sample selection (paper eq. 5).

pub mod color;
pub mod cpu;
pub mod prefilter;
pub mod select;
