//! The 68 iBUG points from the mesh's 468: each is one mesh vertex at the same place on the
//! face (the list [`IBUG_FROM_MESH`], read off MediaPipe's mesh topology: the eye corners and
//! lids, the brows' upper edge, the nose's bridge and base, the lips' outer and inner edges, and
//! the face's outline for the jaw), except on the jaw of a turned face.
//!
//! The jaw: iBUG's contour is the face's *visible* outline, while the mesh's oval is a fixed
//! ring of vertices on the head, which on a face turned away passes behind the cheek. So each
//! jaw point is moved out to the outline that the projected mesh shows: among the mesh's
//! vertices near the line through the oval point along its outward normal, the one farthest
//! out. On the near side and on a frontal face that is the oval vertex itself, or next to it.

use glam::{Vec2, Vec3};

use crate::landmarks::Shape;

/// The mesh vertex of each iBUG point, in iBUG's order: the jaw from the face's right (the
/// image's left) to its left (0–16), the brows (17–26), the nose (27–35), the eyes (36–47),
/// the outer lips (48–59) and the inner lips (60–67).
pub const IBUG_FROM_MESH: [usize; 68] = [
    162, 234, 93, 58, 172, 136, 149, 148, 152, 377, 378, 365, 397, 288, 323, 454, 389, // jaw
    71, 63, 105, 66, 107, 336, 296, 334, 293, 301, // brows
    168, 197, 5, 4, 75, 97, 2, 326, 305, // nose
    33, 160, 158, 133, 153, 144, 362, 385, 387, 263, 373, 380, // eyes
    61, 39, 37, 0, 267, 269, 291, 405, 314, 17, 84, 181, // outer lips
    78, 82, 13, 312, 308, 317, 14, 87, // inner lips
];

/// The jaw's points in iBUG's numbering.
const JAW: std::ops::Range<usize> = 0..17;
/// How far from the normal's line a vertex may lie to stand for the outline there, in face
/// widths (the jaw's ends apart): the mesh's vertices are about 4 % of it apart on the cheek.
const BAND: f32 = 0.035;

/// The 68 points of a mesh (in the photo's pixels), the jaw on the visible outline.
pub fn ibug68(mesh: &[Vec3]) -> Shape {
    let flat: Vec<Vec2> = mesh.iter().map(|p| p.truncate()).collect();
    let mut points: Vec<Vec2> = IBUG_FROM_MESH.iter().map(|&i| flat[i]).collect();
    let width = (points[JAW.end - 1] - points[JAW.start]).length().max(1.0);
    let oval: Vec<Vec2> = points[JAW].to_vec();
    for k in JAW {
        // The outward normal from the oval's neighbours (the ends from their one neighbour).
        let (before, after) = (oval[k.saturating_sub(1)], oval[(k + 1).min(JAW.end - 1)]);
        let along = (after - before).normalize_or_zero();
        // Along the contour from the face's right to its left, y down: outward is `perp`.
        let outward = along.perp();
        let here = oval[k];
        let outline = flat
            .iter()
            .filter(|p| ((**p - here).perp_dot(outward)).abs() < BAND * width)
            .map(|p| (*p - here).dot(outward))
            .fold(0.0, f32::max);
        points[k] = here + outward * outline;
    }
    Shape::new(points)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_ibug_point_has_its_own_mesh_vertex() {
        let mut seen = IBUG_FROM_MESH.to_vec();
        seen.sort_unstable();
        seen.dedup();
        assert_eq!(seen.len(), 68);
        assert!(seen.iter().all(|&i| i < crate::facemesh::net::MESH_POINTS));
    }

    #[test]
    fn a_jaw_point_moves_out_to_a_vertex_beyond_it_and_no_further() {
        // A mesh of 468 vertices at the origin but for the oval, a circle of radius 100, and
        // one vertex 10 pixels outside the circle beyond jaw point 4.
        let mut mesh = vec![Vec3::ZERO; 468];
        for (k, &i) in IBUG_FROM_MESH[..17].iter().enumerate() {
            let a = std::f32::consts::PI * (1.0 - k as f32 / 16.0);
            mesh[i] = Vec3::new(100.0 * a.cos(), 100.0 * a.sin(), 0.0);
        }
        let four = mesh[IBUG_FROM_MESH[4]].truncate();
        mesh[1] = (four * 1.1).extend(0.0);
        let shape = ibug68(&mesh);
        assert!((shape.points[4] - four * 1.1).length() < 0.5, "{}", shape.points[4]);
        for k in [0, 3, 5, 8, 16] {
            let oval = mesh[IBUG_FROM_MESH[k]].truncate();
            assert!((shape.points[k] - oval).length() < 1e-3, "point {k} moved");
        }
    }
}
