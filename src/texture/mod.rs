//! Texture: the image side of the ratio maths: sRGB/linear conversion, the Gaussian prefilter,
//! bilinear sampling in linear light, and the face mask.

pub mod color;
pub mod mask;
pub mod prefilter;
pub mod sample;
