//! A first guess of a face's 68 landmarks from its detection box: the mean shape, scaled and
//! moved the way the boxes of faces with known landmarks relate to those landmarks.
//!
//! For each training face the mean shape is fitted to its landmarks by a scale and a shift (no
//! rotation: the detector's box is upright, and so is a frontal face it finds); the scale is
//! taken per box width and the shift of the centroid from the box centre in box widths, and
//! both are averaged over the faces. The guess is what the ASM search starts from.

use glam::Vec2;

use super::FaceBox;
use crate::landmarks::Shape;

/// How the mean shape sits in a detection box.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Placement {
    /// The mean shape's scale per pixel of box width.
    pub scale: f32,
    /// The landmarks' centroid from the box centre, in box widths.
    pub offset: [f32; 2],
}

/// The centroid of `points`.
fn centroid(points: &[Vec2]) -> Vec2 {
    points.iter().copied().sum::<Vec2>() / points.len().max(1) as f32
}

impl Placement {
    /// The placement of `mean` learned from `faces` (a box and the landmarks of its face);
    /// `None` without faces or with a degenerate mean shape.
    pub fn learn(mean: &Shape, faces: &[(FaceBox, Shape)]) -> Option<Placement> {
        let m0 = centroid(&mean.points);
        let centred: Vec<Vec2> = mean.points.iter().map(|p| *p - m0).collect();
        let norm: f32 = centred.iter().map(|p| p.length_squared()).sum();
        if faces.is_empty() || norm <= f32::EPSILON {
            return None;
        }
        let (mut scale, mut offset) = (0.0f32, Vec2::ZERO);
        for (b, shape) in faces {
            let c = centroid(&shape.points);
            // The least-squares scale of the centred mean onto the centred landmarks.
            let dot: f32 = centred.iter().zip(&shape.points).map(|(m, p)| m.dot(*p - c)).sum();
            scale += dot / norm / b.width;
            offset += (c - Vec2::from(b.centre())) / b.width;
        }
        let n = faces.len() as f32;
        Some(Placement { scale: scale / n, offset: (offset / n).into() })
    }

    /// The mean shape `mean` placed in box `b`.
    pub fn place(&self, mean: &Shape, b: &FaceBox) -> Shape {
        let m0 = centroid(&mean.points);
        let centre = Vec2::from(b.centre()) + Vec2::from(self.offset) * b.width;
        let s = self.scale * b.width;
        Shape::new(mean.points.iter().map(|p| centre + (*p - m0) * s).collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_placement_learned_from_boxes_puts_the_mean_back() {
        let mean = Shape::new(vec![Vec2::new(-1.0, 0.0), Vec2::new(1.0, 0.0), Vec2::new(0.0, 2.0)]);
        // Faces: the mean at scale 30 around (100, 80), boxes 60 wide centred 6 px above.
        let face = |at: Vec2, s: f32| {
            let shape = Placement { scale: 1.0, offset: [0.0, 0.0] };
            let b = FaceBox { x: 0.0, y: 0.0, width: 1.0, height: 1.0, score: 1.0 };
            let placed = shape.place(&mean, &b);
            let m0 = centroid(&placed.points);
            let points = placed.points.iter().map(|p| at + (*p - m0) * s).collect();
            let b = FaceBox {
                x: at.x - s,
                y: at.y - 0.2 * s - s,
                width: 2.0 * s,
                height: 2.0 * s,
                score: 9.0,
            };
            (b, Shape::new(points))
        };
        let faces = [face(Vec2::new(100.0, 80.0), 30.0), face(Vec2::new(40.0, 50.0), 10.0)];
        let p = Placement::learn(&mean, &faces).unwrap();
        assert!((p.scale - 0.5).abs() < 1e-5, "{p:?}");
        assert!(p.offset[0].abs() < 1e-5 && (p.offset[1] - 0.1).abs() < 1e-5, "{p:?}");
        let back = p.place(&mean, &faces[0].0);
        for (a, b) in back.points.iter().zip(&faces[0].1.points) {
            assert!(a.distance(*b) < 1e-3, "{a} against {b}");
        }
        assert_eq!(Placement::learn(&mean, &[]), None);
    }
}
