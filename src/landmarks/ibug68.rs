//! The iBUG 68-point scheme (docs/design.md): jaw 0–16, brows 17–21 and 22–26, nose bridge 27–30,
//! lower nose 31–35, eyes 36–41 and 42–47, outer lips 48–59, inner lips 60–67. Index 36 is on the
//! image-left side.

use std::ops::Range;

use glam::Vec2;

use super::Shape;

/// Number of points in the scheme.
pub const NUM_POINTS: usize = 68;

/// Jaw line, image-left ear to image-right ear (open contour).
pub const JAW: Range<usize> = 0..17;
/// Image-left eyebrow (open contour).
pub const LEFT_BROW: Range<usize> = 17..22;
/// Image-right eyebrow (open contour).
pub const RIGHT_BROW: Range<usize> = 22..27;
/// Nose bridge, top to tip (open contour).
pub const NOSE_BRIDGE: Range<usize> = 27..31;
/// Lower nose, image-left ala to image-right ala (open contour).
pub const LOWER_NOSE: Range<usize> = 31..36;
/// Image-left eye (closed contour).
pub const LEFT_EYE: Range<usize> = 36..42;
/// Image-right eye (closed contour).
pub const RIGHT_EYE: Range<usize> = 42..48;
/// Outer lip contour (closed).
pub const OUTER_LIPS: Range<usize> = 48..60;
/// Inner lip contour (closed).
pub const INNER_LIPS: Range<usize> = 60..68;

/// Points an expression barely moves: the nose bridge and the four eye corners. Aligning two
/// images of one face by them removes head motion and keeps the expression.
pub const STABLE: [usize; 8] = [27, 28, 29, 30, 36, 39, 42, 45];

/// A named feature contour of the scheme.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Contour {
    /// Name used in messages.
    pub name: &'static str,
    /// Point indices.
    pub range: Range<usize>,
    /// Whether the last point connects back to the first.
    pub closed: bool,
}

/// The feature contours used as mesh constraints (jaw, brows, eyes, lips), in a fixed order.
pub fn feature_contours() -> [Contour; 7] {
    [
        Contour { name: "jaw", range: JAW, closed: false },
        Contour { name: "left brow", range: LEFT_BROW, closed: false },
        Contour { name: "right brow", range: RIGHT_BROW, closed: false },
        Contour { name: "left eye", range: LEFT_EYE, closed: true },
        Contour { name: "right eye", range: RIGHT_EYE, closed: true },
        Contour { name: "outer lips", range: OUTER_LIPS, closed: true },
        Contour { name: "inner lips", range: INNER_LIPS, closed: true },
    ]
}

/// Error for features that need the 68-point scheme.
#[derive(Debug, Clone, thiserror::Error, PartialEq, Eq)]
#[error("{feature} needs the iBUG 68-point scheme, but the shape has {got} points")]
pub struct NotIbug68 {
    /// What needed the scheme.
    pub feature: &'static str,
    /// Points the shape has.
    pub got: usize,
}

/// Checks that `shape` has 68 points, naming `feature` in the error.
pub fn require(shape: &Shape, feature: &'static str) -> Result<(), NotIbug68> {
    if shape.num_points() == NUM_POINTS {
        Ok(())
    } else {
        Err(NotIbug68 { feature, got: shape.num_points() })
    }
}

fn mean(shape: &Shape, range: Range<usize>) -> Vec2 {
    let n = range.len() as f32;
    shape.points[range].iter().copied().sum::<Vec2>() / n
}

/// Eye centres `(image-left, image-right)`: the means of points 36–41 and 42–47.
pub fn eye_centres(shape: &Shape) -> Result<(Vec2, Vec2), NotIbug68> {
    require(shape, "locating the eye centres")?;
    Ok((mean(shape, LEFT_EYE), mean(shape, RIGHT_EYE)))
}

/// Inter-ocular distance: the distance between the eye centres.
pub fn inter_ocular(shape: &Shape) -> Result<f32, NotIbug68> {
    let (l, r) = eye_centres(shape)?;
    Ok(l.distance(r))
}

/// The normalized mean error of `found` against `truth` (300-W's NME): the mean distance
/// between corresponding points over the 68, divided by the distance between the outer eye
/// corners of `truth` (points 36 and 45, 0-based).
pub fn nme(found: &Shape, truth: &Shape) -> Result<f32, NotIbug68> {
    require(found, "measuring landmark error")?;
    require(truth, "measuring landmark error")?;
    let corners = truth.points[LEFT_EYE.start].distance(truth.points[RIGHT_EYE.end - 3]);
    let total: f32 = found.points.iter().zip(&truth.points).map(|(a, b)| a.distance(*b)).sum();
    Ok(total / NUM_POINTS as f32 / corners.max(f32::EPSILON))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nme_is_the_mean_error_over_the_outer_corner_distance() {
        let mut truth = Shape::new(vec![Vec2::ZERO; NUM_POINTS]);
        truth.points[36] = Vec2::new(0.0, 0.0);
        truth.points[45] = Vec2::new(10.0, 0.0);
        let moved = Shape::new(truth.points.iter().map(|p| *p + Vec2::new(0.0, 0.5)).collect());
        assert!((nme(&moved, &truth).unwrap() - 0.05).abs() < 1e-6);
        assert!(nme(&Shape::new(vec![Vec2::ZERO; 5]), &truth).is_err());
    }

    #[test]
    fn regions_partition_the_scheme() {
        let ranges = [
            JAW,
            LEFT_BROW,
            RIGHT_BROW,
            NOSE_BRIDGE,
            LOWER_NOSE,
            LEFT_EYE,
            RIGHT_EYE,
            OUTER_LIPS,
            INNER_LIPS,
        ];
        let mut next = 0;
        for r in ranges {
            assert_eq!(r.start, next);
            next = r.end;
        }
        assert_eq!(next, NUM_POINTS);
    }

    #[test]
    fn eye_centres_are_means() {
        let mut pts = vec![Vec2::ZERO; 68];
        for i in LEFT_EYE {
            pts[i] = Vec2::new(10.0 + i as f32, 20.0);
        }
        for i in RIGHT_EYE {
            pts[i] = Vec2::new(50.0, 30.0);
        }
        let (l, r) = eye_centres(&Shape::new(pts)).unwrap();
        assert_eq!(l, Vec2::new(10.0 + 38.5, 20.0));
        assert_eq!(r, Vec2::new(50.0, 30.0));
        let short = Shape::new(vec![Vec2::ZERO; 5]);
        assert_eq!(
            eye_centres(&short).unwrap_err().to_string(),
            "locating the eye centres needs the iBUG 68-point scheme, but the shape has 5 points"
        );
    }
}
