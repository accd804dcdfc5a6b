//! Landmark shapes: the [`Shape`] type, the iBUG-68 scheme ([`ibug68`]), and the file formats
//! ([`pts`] for iBUG/300-W `.pts`, [`json`] for facefuse's JSON form).
//!
//! Coordinates follow DESIGN.md: x = column, y = row, origin at the centre of the top-left pixel.

pub mod ibug68;
pub mod json;
pub mod pts;

use glam::Vec2;
use serde::{Deserialize, Serialize};

/// A set of landmark points in image pixels (DESIGN.md pixel convention).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default)]
#[serde(transparent)]
pub struct Shape {
    /// The points, in the order of the landmark scheme.
    pub points: Vec<Vec2>,
}

impl Shape {
    /// Wraps a point list.
    pub fn new(points: Vec<Vec2>) -> Self {
        Self { points }
    }

    /// Number of points.
    pub fn num_points(&self) -> usize {
        self.points.len()
    }

    /// Mean of the points (the origin for an empty shape).
    pub fn centroid(&self) -> Vec2 {
        if self.points.is_empty() {
            return Vec2::ZERO;
        }
        self.points.iter().copied().sum::<Vec2>() / self.points.len() as f32
    }

    /// Axis-aligned bounding box as `(min, max)`; `None` for an empty shape.
    pub fn bounds(&self) -> Option<(Vec2, Vec2)> {
        let first = *self.points.first()?;
        Some(self.points.iter().fold((first, first), |(lo, hi), &p| (lo.min(p), hi.max(p))))
    }

    /// Index of the first point that is not finite, if any.
    pub fn first_non_finite(&self) -> Option<usize> {
        self.points.iter().position(|p| !p.is_finite())
    }

    /// The shape with `f` applied to every point.
    pub fn map(&self, f: impl Fn(Vec2) -> Vec2) -> Shape {
        Shape { points: self.points.iter().map(|&p| f(p)).collect() }
    }

    /// Root-mean-square distance between corresponding points; `None` if the counts differ.
    pub fn rmse(&self, other: &Shape) -> Option<f32> {
        if self.num_points() != other.num_points() || self.points.is_empty() {
            return None;
        }
        let sum: f32 = self.points.iter().zip(&other.points).map(|(a, b)| a.distance_squared(*b)).sum();
        Some((sum / self.num_points() as f32).sqrt())
    }
}
