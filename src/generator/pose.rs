//! The generator's camera: a [`Pose`] turns the head about the vertical (yaw, on a cylinder, a
//! 2-D approximation) and then places the canonical frame on a canvas by an in-plane similarity;
//! [`raw_pose`] and [`raw_pose_turned`] draw the poses of "raw" datasets.

use std::f32::consts::FRAC_PI_2;

use glam::Vec2;

use super::FRAME_CENTRE;
use crate::canonical::CANONICAL_SIZE;
use crate::landmarks::turn;

/// A camera pose for "raw" images: a turn of the head about the vertical (yaw, a 2-D
/// approximation, see [`Pose::yaw`]), then the in-plane similarity canvas = R(rotation) · scale ·
/// (p − frame centre) + canvas centre + offset, with p in canonical pixels, the frame centre
/// (127.5, 127.5) and the canvas centre ((w − 1)/2, (h − 1)/2).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    /// Rotation in radians (positive turns +x towards +y, clockwise on screen).
    pub rotation: f32,
    /// Scale from canonical to canvas pixels.
    pub scale: f32,
    /// Offset of the frame centre from the canvas centre, canvas pixels.
    pub offset: Vec2,
    /// Canvas size `(width, height)`.
    pub canvas: (u32, u32),
    /// Yaw in radians, positive when the nose turns towards +x (image right; the face's own left
    /// side turns away). The head is a vertical cylinder of [`HEAD_RADIUS`] canonical pixels
    /// about the midline, the model [`turn::HeadTurn`] reads back: a point at azimuth β
    /// (x = R sin β) moves to R sin(β + yaw). Landmarks turned out of sight lie on the visible
    /// outline, as a detector places them; the image beyond the cylinder (background, hair at
    /// the sides) shifts with the outline.
    pub yaw: f32,
}

/// The radius of the generator's head cylinder for [`Pose::yaw`], canonical pixels:
/// [`turn::HEAD_RADIUS`] times half the mean face width (145 px between points 0 and 16).
pub const HEAD_RADIUS: f32 = turn::HEAD_RADIUS * 72.5;

/// The head cylinder's axis, the faces' midline.
const HEAD_AXIS_X: f32 = 128.0;

impl Default for Pose {
    /// The identity on a 256 × 256 canvas.
    fn default() -> Self {
        Self {
            rotation: 0.0,
            scale: 1.0,
            offset: Vec2::ZERO,
            canvas: (CANONICAL_SIZE, CANONICAL_SIZE),
            yaw: 0.0,
        }
    }
}

impl Pose {
    fn canvas_centre(&self) -> Vec2 {
        Vec2::new(self.canvas.0 as f32 - 1.0, self.canvas.1 as f32 - 1.0) * 0.5
    }

    /// Maps a canonical point (a landmark) to canvas pixels; a point the yaw turns out of
    /// sight lands on the head's visible outline.
    pub fn canvas_from_canonical(&self, p: Vec2) -> Vec2 {
        let turned = Vec2::new(self.turn(p.x), p.y);
        Vec2::from_angle(self.rotation).rotate((turned - FRAME_CENTRE) * self.scale)
            + self.canvas_centre()
            + self.offset
    }

    /// Maps a canvas pixel back to the canonical frame (the scale must be non-zero): the face
    /// point seen there.
    pub fn canonical_from_canvas(&self, c: Vec2) -> Vec2 {
        let s = if self.scale.abs() > 1e-9 { self.scale } else { 1e-9 };
        let q = Vec2::from_angle(-self.rotation).rotate(c - self.canvas_centre() - self.offset) / s
            + FRAME_CENTRE;
        Vec2::new(self.unturn(q.x), q.y)
    }

    /// The yaw's forward map of a canonical column (see [`turned_column`]).
    fn turn(&self, x: f32) -> f32 {
        self.on_cylinder(x, turned_column)
    }

    /// The inverse of [`Pose::turn`] on what is seen (see [`seen_column`]).
    fn unturn(&self, x: f32) -> f32 {
        self.on_cylinder(x, seen_column)
    }

    /// Applies a map of cylinder columns (in radii from the axis, for a positive yaw) to a
    /// canonical column, mirrored for a negative yaw.
    fn on_cylinder(&self, x: f32, map: fn(f32, f32) -> f32) -> f32 {
        if self.yaw == 0.0 || !self.yaw.is_finite() {
            return x;
        }
        let (s, yaw) = (self.yaw.signum(), self.yaw.abs().min(1.5));
        HEAD_AXIS_X + s * HEAD_RADIUS * map(s * (x - HEAD_AXIS_X) / HEAD_RADIUS, yaw)
    }
}

/// Where face column `u` (radii from the axis) is seen after a yaw of `yaw` > 0 radians (the
/// nose towards +u). On the cylinder, u = sin β goes to sin(β + yaw), a point turned out of sight
/// onto the outline (+1). Beyond the far outline the background stays where it was; beyond the
/// near one it continues the cylinder round past −90° (the side of the head comes into view),
/// then follows shifted by the yaw.
fn turned_column(u: f32, yaw: f32) -> f32 {
    if u > 1.0 {
        u
    } else if u >= -1.0 {
        (u.asin() + yaw).min(FRAC_PI_2).sin()
    } else if -u - 1.0 <= yaw {
        (-FRAC_PI_2 + yaw + u + 1.0).sin()
    } else {
        u + yaw
    }
}

/// The inverse of [`turned_column`] on what is seen: the face column shown at column `v`. At the
/// far outline it jumps from cos(yaw) to 1 (the hidden strip of the face is occluded).
fn seen_column(v: f32, yaw: f32) -> f32 {
    if v > 1.0 {
        v
    } else if v >= -1.0 {
        let beta = v.asin() - yaw;
        if beta >= -FRAC_PI_2 { beta.sin() } else { beta + FRAC_PI_2 - 1.0 }
    } else {
        v - yaw
    }
}

/// The pose of subject `index` in the raw variant of a synthetic dataset
/// (`Dataset::synthetic_posed`, `facefuse synth --raw`), drawn from a generator seeded by
/// the seed and the index alone (so any subject alone is cheap).
pub fn raw_pose(seed: u64, index: usize) -> Pose {
    use rand::{Rng as _, SeedableRng as _};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(
        seed ^ (0x05EE_D0F0_005E_u64 + index as u64).rotate_left(17),
    );
    Pose {
        rotation: rng.random_range(-0.2..=0.2),
        scale: rng.random_range(1.1..=1.5),
        offset: Vec2::new(rng.random_range(-20.0..=20.0), rng.random_range(-20.0..=20.0)),
        canvas: (480, 440),
        yaw: 0.0,
    }
}

/// [`raw_pose`] turned by a yaw drawn uniformly in ±`max_yaw` radians, from a stream of its own
/// (so that `max_yaw = 0` is [`raw_pose`] exactly).
pub fn raw_pose_turned(seed: u64, index: usize, max_yaw: f32) -> Pose {
    use rand::{Rng as _, SeedableRng as _};
    let pose = raw_pose(seed, index);
    if max_yaw.is_nan() || max_yaw <= 0.0 {
        return pose;
    }
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(
        seed ^ (0x0079_A3D0_0000_u64 + index as u64).rotate_left(23),
    );
    Pose { yaw: rng.random_range(-max_yaw..=max_yaw), ..pose }
}
