//! What the GPU draws of a plan, computed on the CPU before any upload: the plan's vertices,
//! checked; the triangles that change the picture, cut along the face mask's edge
//! (`split.rs`); the box they stay inside at every φ.
//!
//! Pure data from pure data, so that it is tested without an adapter and the upload
//! ([`super::FaceDrawData`]) is only buffers and textures.

use std::ops::Range;

use glam::Vec2;

use super::check;
use super::split::{MaskCut, cut_along_mask_edge};
use super::{FaceVertex, RenderError};
use crate::plan::{MAX_PARTS, Mix};

/// The vertices and index ranges of a mix (one plan, or several of one target) as the face
/// pipeline draws them.
///
/// Only the triangles that change the picture are listed. The others show B unchanged (every
/// vertex a fixed anchor outside the mask: the photo around the face), and every target the face
/// is drawn into already holds B ([`super::FaceCanvas`]), so they are never drawn.
#[derive(Clone, Debug, PartialEq)]
pub struct FaceGeometry {
    /// The mesh's vertices in mesh order, then the vertices of the cut along the mask's edge.
    pub vertices: Vec<FaceVertex>,
    /// Per part, the position in its A′ of every vertex (0 for the cut's, which no mouth
    /// triangle uses): the mouth interior's second vertex buffer.
    pub mouth_pos: Vec<Vec<[f32; 2]>>,
    /// Triangle list: the pieces inside the mask (`fs_main`), the mouth interior (`fs_mouth` or
    /// `fs_own_mouth`), then the pieces outside the mask (`fs_background`).
    pub indices: Vec<u32>,
    /// Indices of the pieces inside the mask: `indices[..num_inside]`.
    pub num_inside: u32,
    /// Indices of the mouth interior, after those: `indices[num_inside..num_inside + num_mouth]`.
    pub num_mouth: u32,
    /// Triangles of the mesh that show B unchanged and are left out.
    pub num_still: usize,
    /// Bounds (min, max) of every vertex of a changing triangle at every intensity of the mix
    /// (the corners of the box of weights in [0, 1]), output pixels; `None` when no triangle
    /// changes.
    pub changing_bounds: Option<(Vec2, Vec2)>,
}

impl FaceGeometry {
    /// The geometry of a plan or a mix (`face`): every part's per-vertex arrays checked against its mesh, the first
    /// part's triangles split into those that change the picture and those that do not, the
    /// changing ones cut where the mask m = clamp(1 − (1 − w)/feather, 0, 1) becomes 0
    /// (w = 1 − feather, w the largest of the parts' weights at the vertex).
    pub fn new<'a>(face: impl Into<Mix<'a>>) -> Result<FaceGeometry, RenderError> {
        let mix = &face.into();
        let first = mix.first();
        let parts = mix.parts();
        for plan in parts {
            check::plan(plan)?;
        }
        let mut vertices = mix_vertices(mix);
        // A triangle shows B unchanged when every vertex is outside every part's mask and at its
        // place in B at every intensity (S is affine in each φ_e).
        let unchanged = |t: &[u32; 3]| {
            t.iter().all(|&i| {
                let i = i as usize;
                first.pos0[i] == first.target_pos[i]
                    && parts.iter().all(|p| p.mesh.mask[i] == 0.0 && p.pos1[i] == p.target_pos[i])
            })
        };
        let (moving, still): (Vec<[u32; 3]>, Vec<[u32; 3]>) =
            first.mesh.triangles.iter().partition(|t| !unchanged(t));
        // The mouth interior has its own shader and no mask: it is drawn whole, not cut.
        let in_mouth = |k: usize| first.mouth.as_ref().is_some_and(|m| m.triangles.contains(&k));
        let mouth: Vec<[u32; 3]> = (0..first.mesh.triangles.len())
            .filter(|&k| in_mouth(k))
            .map(|k| first.mesh.triangles[k])
            .collect();
        let moving: Vec<[u32; 3]> = moving.into_iter().filter(|t| !mouth.contains(t)).collect();
        // S lerps from S(0) in each φ_e, so a triangle stays inside the box of its vertices at
        // the corners of the weights' box; those are S(0) plus any subset of displacements,
        // bounded per axis by S(0) plus the negative, and plus the positive, ones.
        let changing_bounds = moving
            .iter()
            .chain(&mouth)
            .flatten()
            .flat_map(|&i| {
                let v = &vertices[i as usize];
                let p0 = Vec2::from_array(v.pos0);
                let (neg, pos) = v
                    .moves
                    .iter()
                    .map(|&d| Vec2::from_array(d))
                    .fold((Vec2::ZERO, Vec2::ZERO), |(n, p), d| {
                        (n + d.min(Vec2::ZERO), p + d.max(Vec2::ZERO))
                    });
                [p0 + neg, p0 + pos]
            })
            .fold(None, |b: Option<(Vec2, Vec2)>, p| {
                Some(b.map_or((p, p), |(lo, hi)| (lo.min(p), hi.max(p))))
            });
        // m > 0 exactly where w > 1 − feather. A feather ≤ 0 has no such edge: nothing is cut,
        // `fs_main` draws every changing triangle as it would without the cut.
        let feather = first.texture.feather;
        let mut cut = if feather > 0.0 {
            cut_along_mask_edge(&vertices, &moving, 1.0 - feather)
        } else {
            MaskCut { inside: moving, ..Default::default() }
        };
        vertices.append(&mut cut.vertices);
        let mouth_pos = parts
            .iter()
            .map(|p| {
                let mut v: Vec<[f32; 2]> =
                    p.sample_expression_pos.iter().map(|q| q.to_array()).collect();
                v.resize(vertices.len(), [0.0; 2]);
                v
            })
            .collect();
        let indices: Vec<u32> =
            cut.inside.iter().chain(&mouth).chain(&cut.outside).flatten().copied().collect();
        Ok(FaceGeometry {
            vertices,
            mouth_pos,
            num_inside: 3 * cut.inside.len() as u32,
            num_mouth: 3 * mouth.len() as u32,
            indices,
            num_still: still.len(),
            changing_bounds,
        })
    }

    /// Indices drawn by `fs_main`: the pieces inside the mask.
    pub fn inside(&self) -> Range<u32> {
        0..self.num_inside
    }

    /// Indices of the mouth interior.
    pub fn mouth(&self) -> Range<u32> {
        self.num_inside..self.num_inside + self.num_mouth
    }

    /// Indices drawn by `fs_background`: the changing pieces outside the mask, where out = b.
    pub fn outside(&self) -> Range<u32> {
        self.num_inside + self.num_mouth..self.indices.len() as u32
    }
}

/// The vertices of a checked mix: S(0) and B of the first part, each part's displacement
/// S_e(1) − S(0), and the largest of the parts' mask weights.
fn mix_vertices(mix: &Mix<'_>) -> Vec<FaceVertex> {
    let first = mix.first();
    (0..first.mesh.mask.len())
        .map(|i| {
            let mut moves = [[0.0; 2]; MAX_PARTS];
            for (d, p) in moves.iter_mut().zip(mix.parts()) {
                *d = (p.pos1[i] - p.pos0[i]).to_array();
            }
            FaceVertex {
                pos0: first.pos0[i].to_array(),
                pos_b: first.target_pos[i].to_array(),
                mask: mix.parts().iter().map(|p| p.mesh.mask[i]).fold(f32::MIN, f32::max),
                moves,
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_plan::test_plan;

    /// Twice the absolute area of a triangle at φ = 0 and at φ = 1.
    fn areas2(v: &[FaceVertex], t: &[u32]) -> [f32; 2] {
        let area = |p: [[f32; 2]; 3]| {
            ((p[1][0] - p[0][0]) * (p[2][1] - p[0][1]) - (p[2][0] - p[0][0]) * (p[1][1] - p[0][1]))
                .abs()
        };
        let at = |f: fn(&FaceVertex) -> [f32; 2]| area([0, 1, 2].map(|k| f(&v[t[k] as usize])));
        [at(|v| v.pos0), at(|v| [v.pos0[0] + v.moves[0][0], v.pos0[1] + v.moves[0][1]])]
    }

    #[test]
    fn the_test_plan_is_cut_along_the_mask_edge() {
        let plan = test_plan(64, 48);
        let g = FaceGeometry::new(&plan).unwrap();
        let n = plan.mesh.mask.len();
        // The mesh's own vertices come first, as they are; the cut adds some.
        assert!(g.vertices.len() > n, "nothing was cut");
        assert_eq!(g.vertices[7].pos0, plan.pos0[7].to_array());
        assert_eq!(g.vertices[7].mask, plan.mesh.mask[7]);
        let edge = 1.0 - plan.texture.feather;
        assert!(!g.inside().is_empty() && !g.outside().is_empty());
        assert_eq!(g.inside().end, g.outside().start);
        assert_eq!(g.outside().end as usize, g.indices.len());
        let tri = |r: Range<u32>| {
            g.indices[r.start as usize..r.end as usize].chunks_exact(3).map(<[u32]>::to_vec)
        };
        for t in tri(g.inside()) {
            assert!(t.iter().all(|&i| g.vertices[i as usize].mask >= edge), "{t:?}");
            assert!(t.iter().any(|&i| g.vertices[i as usize].mask > edge), "{t:?}");
        }
        for t in tri(g.outside()) {
            assert!(t.iter().all(|&i| g.vertices[i as usize].mask <= edge), "{t:?}");
        }
        // The grid's four corner triangles have no inner vertex: fixed, outside the mask.
        assert_eq!(g.num_still, 4);
        // The pieces tile the rest of the image (the grid covers it; cells of 16×12 pixels) at
        // φ = 0 and at φ = 1.
        let total = tri(0..g.indices.len() as u32)
            .map(|t| areas2(&g.vertices, &t))
            .fold([0.0, 0.0], |a, b| [a[0] + b[0], a[1] + b[1]]);
        for area in total {
            assert!((area / 2.0 - (64.0 * 48.0 - 4.0 * 96.0)).abs() < 1e-2, "{area}");
        }
        let (lo, hi) = g.changing_bounds.unwrap();
        assert_eq!((lo, hi), (Vec2::splat(-0.5), Vec2::new(63.5, 47.5)));
    }

    #[test]
    fn triangles_that_show_b_unchanged_are_left_out() {
        let mut plan = test_plan(40, 40);
        // Nothing moves and no vertex is in the mask: every triangle shows B.
        plan.pos0 = plan.target_pos.clone();
        plan.pos1 = plan.target_pos.clone();
        plan.mesh.mask.iter_mut().for_each(|w| *w = 0.0);
        let g = FaceGeometry::new(&plan).unwrap();
        assert_eq!(g.num_still, plan.mesh.triangles.len());
        assert!(g.indices.is_empty() && g.changing_bounds.is_none());
        assert_eq!(g.vertices.len(), plan.mesh.mask.len());

        // One vertex moving at φ = 1 makes exactly the triangles around it change, and the
        // bounds are those of their vertices.
        plan.pos1[12] += Vec2::new(3.0, -2.0);
        let g = FaceGeometry::new(&plan).unwrap();
        let around = plan.mesh.triangles.iter().filter(|t| t.contains(&12)).count();
        assert_eq!(g.num_still, plan.mesh.triangles.len() - around);
        // All weights are 0: everything that changes is outside the mask, nothing is cut.
        assert_eq!((g.inside(), g.indices.len()), (0..0, 3 * around));
        let (lo, hi) = g.changing_bounds.unwrap();
        assert!(lo.cmple(plan.pos1[12]).all() && hi.cmpge(plan.pos1[12]).all());
        assert!(hi.x < 39.5 && lo.x > -0.5, "{lo} {hi}");
    }

    #[test]
    fn without_a_feather_nothing_is_cut() {
        let mut plan = test_plan(32, 32);
        plan.texture.feather = 0.0;
        let g = FaceGeometry::new(&plan).unwrap();
        assert_eq!(g.vertices.len(), plan.mesh.mask.len());
        // Every changing triangle whole, drawn by `fs_main`; the four still corners left out.
        assert_eq!(g.num_still, 4);
        assert_eq!(g.inside(), 0..3 * (plan.mesh.triangles.len() as u32 - 4));
        assert!(g.outside().is_empty());
    }

    #[test]
    fn bad_plans_are_errors() {
        let mut plan = test_plan(32, 32);
        plan.sample_neutral_pos.pop();
        let err = FaceGeometry::new(&plan).unwrap_err();
        assert_eq!(
            err.to_string(),
            "the plan's sample_neutral_pos has 24 vertices, its mesh has 25"
        );

        let mut plan = test_plan(32, 32);
        plan.mesh.triangles.push([0, 25, 1]);
        let err = FaceGeometry::new(&plan).unwrap_err().to_string();
        assert!(err.contains("triangle 32 [0, 25, 1]"), "{err}");

        let mut plan = test_plan(32, 32);
        plan.mesh.mask[3] = f32::NAN;
        let err = FaceGeometry::new(&plan).unwrap_err().to_string();
        assert_eq!(err, "the plan's mask weight of vertex 3 is NaN, not a finite number");

        let mut plan = test_plan(32, 32);
        plan.texture.feather = f32::INFINITY;
        let err = FaceGeometry::new(&plan).unwrap_err().to_string();
        assert_eq!(err, "the plan's mask feather is inf, not a finite number");
    }
}
