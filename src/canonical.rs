//! The canonical face frame: the 256 × 256 frame every face is normalized to (the paper's §3
//! normalization), shared by the generator, the dataset, the appearance model and the evaluation.
//!
//! The neutral eye centres (means of points 36–41 and 42–47) lie exactly on [`CANONICAL_LEFT_EYE`]
//! and [`CANONICAL_RIGHT_EYE`]; pixel centres follow docs/design.md (pixel `(i, j)` has centre
//! `(i, j)`). `dataset::normalize` maps a photo's face into this frame.

use glam::Vec2;

/// Side of the canonical frame in pixels.
pub const CANONICAL_SIZE: u32 = 256;
/// Image-left eye centre (mean of points 36–41) of every neutral face, canonical pixels.
pub const CANONICAL_LEFT_EYE: Vec2 = Vec2::new(96.0, 112.0);
/// Image-right eye centre (mean of points 42–47) of every neutral face, canonical pixels.
pub const CANONICAL_RIGHT_EYE: Vec2 = Vec2::new(160.0, 112.0);
