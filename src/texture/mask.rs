//! The face mask m: 1 over the face and forehead, feathered to 0 towards the mesh's fixed ring,
//! from the per-vertex weight w that the mesh gives (1 on the face, 0 on the ring), so that the
//! ratio image changes the face and leaves the sample's hair, ears and background out.

/// Mask feather: outside the face's outline (jaw, forehead) the mask m falls from 1 to 0 over
/// this fraction of the way to the ring ([`mask_weight`]). A short fall keeps the ratio off the
/// sample's hair, ears and background, whose edges do not line up with the target's (a long one
/// printed the sample's hairline and ears faintly onto the target).
pub const DEFAULT_FEATHER: f32 = 0.35;

/// The face mask m from the interpolated vertex weight w (1 on the face, 0 on the ring):
/// m = clamp(1 − (1 − w) / feather, 0, 1). Mirrors `fs_main` in face.wgsl; the CPU reference
/// renderer and the appearance model's frame weigh the face with it too.
#[inline]
pub fn mask_weight(w: f32, feather: f32) -> f32 {
    (1.0 - (1.0 - w) / feather).clamp(0.0, 1.0)
}
