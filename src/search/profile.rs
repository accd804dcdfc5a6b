//! Grey-level profiles (Cootes & Taylor 1995, section 5): for each landmark, the image's
//! derivative sampled along the normal to the shape's contour through it, 2k + 1 samples one
//! pixel apart, normalized by the sum of their absolute values (so that a brighter or darker
//! photo gives the same profile). A point's model is the mean and the inverse covariance of its
//! profiles over training faces; a candidate position's cost is the Mahalanobis distance of its
//! profile from that mean.

use glam::Vec2;
use nalgebra::{DMatrix, DVector};

use super::pyramid::Grey;
use crate::landmarks::{Shape, ibug68};

/// The unit normal of each point of a 68-point shape: perpendicular to the line through its
/// neighbours on its contour (jaw, brows, nose bridge, lower nose, eyes and lips closed), or to
/// its one neighbour at a contour's end.
pub fn normals(shape: &Shape) -> Vec<Vec2> {
    let mut out = vec![Vec2::Y; shape.points.len()];
    if shape.points.len() != ibug68::NUM_POINTS {
        return out;
    }
    let mut contours: Vec<(std::ops::Range<usize>, bool)> =
        ibug68::feature_contours().into_iter().map(|c| (c.range, c.closed)).collect();
    contours.push((ibug68::NOSE_BRIDGE, false));
    contours.push((ibug68::LOWER_NOSE, false));
    for (range, closed) in contours {
        let (first, last) = (range.start, range.end - 1);
        for i in range {
            let prev = match (i == first, closed) {
                (true, true) => last,
                (true, false) => i,
                _ => i - 1,
            };
            let next = match (i == last, closed) {
                (true, true) => first,
                (true, false) => i,
                _ => i + 1,
            };
            let along = shape.points[next] - shape.points[prev];
            if along.length_squared() > f32::EPSILON {
                out[i] = along.perp().normalize();
            }
        }
    }
    out
}

/// The profile of `n` derivative samples centred on `p` along the unit normal `normal`: sample
/// i (from 0) is the grey step from position i − n/2 − ½ to i − n/2 + ½ along the normal,
/// normalized by the sum of the absolute steps (all zero on a flat patch: left as zeros).
pub fn sample(grey: &Grey, p: Vec2, normal: Vec2, n: usize) -> Vec<f32> {
    let half = (n / 2) as f32;
    let mut steps: Vec<f32> = (0..n)
        .map(|i| {
            let t = i as f32 - half;
            grey.at(p + normal * (t + 0.5)) - grey.at(p + normal * (t - 0.5))
        })
        .collect();
    let total: f32 = steps.iter().map(|s| s.abs()).sum();
    if total > 1e-6 {
        steps.iter_mut().for_each(|s| *s /= total);
    }
    steps
}

/// Ridge added to a profile covariance's diagonal before it is inverted, relative to its mean
/// diagonal: few training faces (or flat patches) leave the covariance singular.
const RIDGE: f64 = 0.05;

/// One landmark's profile model: the mean of its training profiles and the inverse of their
/// covariance.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PointProfile {
    /// The mean profile, 2k + 1 values.
    pub mean: Vec<f32>,
    /// The inverse covariance, row-major, (2k + 1)².
    pub inverse: Vec<f32>,
}

impl PointProfile {
    /// The model of `profiles` (each of the same length, at least one).
    pub fn learn(profiles: &[Vec<f32>]) -> Option<PointProfile> {
        let n = profiles.first()?.len();
        if n == 0 || profiles.iter().any(|p| p.len() != n) {
            return None;
        }
        let count = profiles.len() as f64;
        let mean = profiles.iter().fold(DVector::zeros(n), |m, p| {
            m + DVector::from_iterator(n, p.iter().map(|&v| v as f64))
        }) / count;
        let mut cov = DMatrix::zeros(n, n);
        for p in profiles {
            let d = DVector::from_iterator(n, p.iter().map(|&v| v as f64)) - &mean;
            cov += &d * d.transpose();
        }
        cov /= count;
        let ridge = RIDGE * (cov.trace() / n as f64).max(1e-6);
        for i in 0..n {
            cov[(i, i)] += ridge;
        }
        let inverse = cov.try_inverse()?;
        Some(PointProfile {
            mean: mean.iter().map(|&v| v as f32).collect(),
            inverse: inverse.transpose().iter().map(|&v| v as f32).collect(),
        })
    }

    /// The Mahalanobis distance (squared) of `profile` from the mean.
    pub fn distance(&self, profile: &[f32]) -> f32 {
        let n = self.mean.len();
        let d: Vec<f32> = profile.iter().zip(&self.mean).map(|(a, b)| a - b).collect();
        (0..n).map(|i| d[i] * (0..n).map(|j| self.inverse[i * n + j] * d[j]).sum::<f32>()).sum()
    }

    /// The offset along `normal`, within ±`reach` pixels, where the profile around the point `p`
    /// matches best, and its distance.
    pub fn best_offset(&self, grey: &Grey, p: Vec2, normal: Vec2, reach: i32) -> (i32, f32) {
        let n = self.mean.len();
        (-reach..=reach)
            .map(|o| (o, self.distance(&sample(grey, p + normal * o as f32, normal, n))))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .unwrap_or((0, f32::INFINITY))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::RgbaImage;

    /// A dark-to-bright edge at column `edge`.
    fn edge(edge: f32) -> Grey {
        let image = RgbaImage::from_fn(100, 60, |x, _| {
            let v = if (x as f32) < edge { 40 } else { 200 };
            image::Rgba([v, v, v, 255])
        });
        Grey::of(&image)
    }

    #[test]
    fn a_point_moved_off_its_edge_finds_it_again() {
        let grey = edge(50.0);
        let normal = Vec2::X;
        // Trained on points on the edge (between columns 49 and 50) at several heights.
        let profiles: Vec<Vec<f32>> = (5..55)
            .step_by(5)
            .map(|y| sample(&grey, Vec2::new(49.5, y as f32), normal, 7))
            .collect();
        let model = PointProfile::learn(&profiles).unwrap();
        for start in [43.5f32, 47.5, 49.5, 53.5] {
            let (offset, d) = model.best_offset(&grey, Vec2::new(start, 30.0), normal, 8);
            assert_eq!(start + offset as f32, 49.5, "from {start}: offset {offset} (distance {d})");
        }
        // Brighter or darker, the same profile.
        let bright =
            Grey { data: grey.data.iter().map(|v| v * 0.5 + 0.3).collect(), ..grey.clone() };
        let a = sample(&grey, Vec2::new(49.5, 20.0), normal, 7);
        let b = sample(&bright, Vec2::new(49.5, 20.0), normal, 7);
        assert!(a.iter().zip(&b).all(|(x, y)| (x - y).abs() < 1e-5), "{a:?} {b:?}");
    }

    #[test]
    fn normals_are_perpendicular_to_the_contour() {
        let mut shape = Shape::new(vec![Vec2::ZERO; ibug68::NUM_POINTS]);
        // The jaw along a horizontal line: its normals are vertical.
        for i in ibug68::JAW {
            shape.points[i] = Vec2::new(i as f32 * 10.0, 100.0);
        }
        let n = normals(&shape);
        for i in ibug68::JAW {
            assert!((n[i].abs() - Vec2::Y).length() < 1e-6, "point {i}: {}", n[i]);
        }
        assert_eq!(normals(&Shape::new(vec![Vec2::ZERO; 3])).len(), 3);
    }
}
