//! The changing triangles cut along the edge of the face mask, so that the fragments outside the
//! mask are drawn by `fs_background` (out = b, one texture read) and only those inside by
//! `fs_main` (b and the baked ratio of each part).
//!
//! The mask is m = clamp(1 − (1 − w)/feather, 0, 1) of the interpolated vertex weight w, so
//! m > 0 exactly where w > e = 1 − feather. w is affine over a triangle, so {w = e} is a straight
//! line across it, and cutting there (marching triangles) splits a triangle into a piece inside
//! and one or two outside, or the reverse.
//!
//! Why not a branch on m in the shader: a software rasterizer (llvmpipe, lavapipe) evaluates both
//! sides of every branch under a lane mask, so `fs_main`'s early exit for m = 0 saves it nothing,
//! and on face plans a third of the pixels that change lie outside the mask (the band between the
//! face's outline and the fixed ring). Why not a depth or stencil test per fragment: on llvmpipe
//! the test costs about what it saves (measured: docs/decisions.md "The GPU frame on lavapipe").
//!
//! A new vertex interpolates every attribute of its edge's endpoints (the position at φ = 0 and
//! each part's displacement, the position in B, the mask weight) with one parameter, so it sits on that edge at every φ
//! and the pieces tile their triangle exactly, with the same affine attributes. Each cut edge gets
//! one vertex, computed from its endpoints in index order and shared by both triangles beside
//! it, so the cut mesh has no T-junctions and the rasterizer's fill rule still gives each pixel
//! to exactly one piece.

use std::collections::HashMap;

use super::FaceVertex;

/// Triangles of a mesh cut along the edge of the face mask.
#[derive(Debug, Default)]
pub struct MaskCut {
    /// The new vertices (one per cut edge), numbered after the mesh's own.
    pub vertices: Vec<FaceVertex>,
    /// Pieces where w > e (m > 0).
    pub inside: Vec<[u32; 3]>,
    /// Pieces where w ≤ e (m = 0).
    pub outside: Vec<[u32; 3]>,
}

/// Cuts `triangles` (indices into `vertices`) along w = `edge`, w being [`FaceVertex::mask`].
/// Pieces that a vertex lying exactly on the edge reduces to a line are dropped.
pub fn cut_along_mask_edge(vertices: &[FaceVertex], triangles: &[[u32; 3]], edge: f32) -> MaskCut {
    let mut cut = MaskCut::default();
    let mut crossings: HashMap<(u32, u32), u32> = HashMap::new();
    let inside = |i: u32| vertices[i as usize].mask > edge;
    let num_vertices = vertices.len() as u32;
    // The point of edge (i, j), i inside and j outside, where w = e.
    let mut crossing = |cut: &mut MaskCut, i: u32, j: u32| -> u32 {
        if vertices[j as usize].mask == edge {
            return j;
        }
        let key = (i.min(j), i.max(j));
        *crossings.entry(key).or_insert_with(|| {
            let (lo, hi) = (&vertices[key.0 as usize], &vertices[key.1 as usize]);
            let t = (edge - lo.mask) / (hi.mask - lo.mask);
            cut.vertices.push(FaceVertex { mask: edge, ..lerp(lo, hi, t) });
            num_vertices + cut.vertices.len() as u32 - 1
        })
    };
    let push = |list: &mut Vec<[u32; 3]>, t: [u32; 3]| {
        if t[0] != t[1] && t[1] != t[2] && t[2] != t[0] {
            list.push(t);
        }
    };
    for &tri in triangles {
        let flags = tri.map(inside);
        match flags.iter().filter(|&&f| f).count() {
            3 => cut.inside.push(tri),
            0 => cut.outside.push(tri),
            1 => {
                // a inside; b, c outside, in the triangle's cyclic order.
                let k = flags.iter().position(|&f| f).unwrap_or(0);
                let [a, b, c] = [tri[k], tri[(k + 1) % 3], tri[(k + 2) % 3]];
                let (p, q) = (crossing(&mut cut, a, b), crossing(&mut cut, a, c));
                push(&mut cut.inside, [a, p, q]);
                push(&mut cut.outside, [p, b, c]);
                push(&mut cut.outside, [p, c, q]);
            }
            _ => {
                // c outside; a, b inside, in the triangle's cyclic order.
                let k = flags.iter().position(|&f| !f).unwrap_or(0);
                let [c, a, b] = [tri[k], tri[(k + 1) % 3], tri[(k + 2) % 3]];
                let (p, q) = (crossing(&mut cut, a, c), crossing(&mut cut, b, c));
                push(&mut cut.outside, [c, p, q]);
                push(&mut cut.inside, [p, a, b]);
                push(&mut cut.inside, [p, b, q]);
            }
        }
    }
    cut
}

/// a + (b − a)·t, attribute by attribute.
fn lerp(a: &FaceVertex, b: &FaceVertex, t: f32) -> FaceVertex {
    let l2 = |p: [f32; 2], q: [f32; 2]| [p[0] + (q[0] - p[0]) * t, p[1] + (q[1] - p[1]) * t];
    FaceVertex {
        pos0: l2(a.pos0, b.pos0),
        pos_b: l2(a.pos_b, b.pos_b),
        mask: a.mask + (b.mask - a.mask) * t,
        moves: std::array::from_fn(|k| l2(a.moves[k], b.moves[k])),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn vertex(x: f32, y: f32, mask: f32) -> FaceVertex {
        let mut moves = [[0.0; 2]; crate::plan::MAX_PARTS];
        moves[0] = [1.0, -2.0];
        moves[1] = [0.5 * x, 0.5 * y];
        FaceVertex { pos0: [x, y], pos_b: [x, y], mask, moves }
    }

    /// Twice the signed area at φ = 0.
    fn area2(v: &[FaceVertex], t: [u32; 3]) -> f32 {
        let p = t.map(|i| v[i as usize].pos0);
        (p[1][0] - p[0][0]) * (p[2][1] - p[0][1]) - (p[2][0] - p[0][0]) * (p[1][1] - p[0][1])
    }

    #[test]
    fn pieces_tile_each_triangle_on_the_right_side_of_the_edge() {
        // A square of two triangles: weight 1 on the left, 0 on the right; e = 0.65.
        let mut v = vec![vertex(0.0, 0.0, 1.0), vertex(10.0, 0.0, 0.0), vertex(10.0, 10.0, 0.0)];
        v.push(vertex(0.0, 10.0, 1.0));
        let tris = [[0, 1, 2], [0, 2, 3]];
        let cut = cut_along_mask_edge(&v, &tris, 0.65);
        // Edges 0–1, 0–2 and 3–2 cross; 0–2 is shared and cut once.
        assert_eq!(cut.vertices.len(), 3);
        let all: Vec<FaceVertex> = v.iter().chain(&cut.vertices).copied().collect();
        for nv in &cut.vertices {
            assert_eq!(nv.mask, 0.65);
            // On its edge at 0.35 of the way from weight 1 to weight 0, every attribute alike.
            assert!((nv.pos0[0] - 3.5).abs() < 1e-5, "{nv:?}");
            assert!((nv.moves[0][0] - 1.0).abs() < 1e-5);
            assert!((nv.moves[1][0] - 0.5 * nv.pos0[0]).abs() < 1e-5);
        }
        let area = |list: &[[u32; 3]]| list.iter().map(|&t| area2(&all, t).abs()).sum::<f32>();
        assert!((area(&cut.inside) - 2.0 * 35.0).abs() < 1e-3, "{}", area(&cut.inside));
        assert!((area(&cut.outside) - 2.0 * 65.0).abs() < 1e-3, "{}", area(&cut.outside));
        for &t in &cut.inside {
            assert!(t.iter().all(|&i| all[i as usize].mask >= 0.65), "{t:?}");
        }
        for &t in &cut.outside {
            assert!(t.iter().all(|&i| all[i as usize].mask <= 0.65), "{t:?}");
        }
    }

    #[test]
    fn triangles_on_one_side_or_touching_the_edge_stay_whole() {
        let v = [
            vertex(0.0, 0.0, 1.0),
            vertex(10.0, 0.0, 0.9),
            vertex(0.0, 10.0, 0.65),
            vertex(10.0, 10.0, 0.1),
        ];
        let cut = cut_along_mask_edge(&v, &[[0, 1, 2], [1, 3, 2]], 0.65);
        // [0, 1, 2] touches the edge at vertex 2 only: inside, whole (its vertices rotated).
        // [1, 3, 2]: cut on 1–3 only, the piece outside ending at vertex 2.
        assert_eq!(cut.vertices.len(), 1);
        assert_eq!(cut.inside, vec![[2, 0, 1], [1, 4, 2]]);
        assert_eq!(cut.outside, vec![[4, 3, 2]]);
    }
}
