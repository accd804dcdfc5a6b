//! Statistical shape: generalized Procrustes analysis ([`procrustes`]) and the ASM point
//! distribution model ([`asm`]), after Cootes & Taylor (1995) and docs/design.md "Shape model".
//!
//! **Model-space convention.** Inside this module a shape of N points is a 2N vector of f64,
//! interleaved `[x0, y0, x1, y1, …]` ([`shape_to_vector`], [`vector_to_shape`]). [`Shape`] (f32
//! pixels) is converted at the edges only, so all the statistics run in f64.

pub mod asm;
pub mod procrustes;

pub use asm::{Fit, ModeChoice, PointDistributionModel};
pub use procrustes::{Gpa, GpaOptions, Similarity, align_similarity, generalized_procrustes};

use glam::Vec2;
use nalgebra::DVector;

use crate::landmarks::Shape;

/// Smallest point count a shape may have: fewer points are always collinear.
pub const MIN_POINTS: usize = 3;

/// A shape is *collinear* when the thickness ratio σ_min/σ_max of its centred point cloud is
/// below this. f32 rounding of truly collinear pixel coordinates gives ratios near 1e-7; a face,
/// about as wide as it is high, is above 0.1. 1e-4 leaves three orders of magnitude each way.
pub const COLLINEAR_RATIO: f64 = 1e-4;

/// Points *coincide* when the spread of the centred cloud is below this fraction of the largest
/// coordinate magnitude (f64 rounding of a centroid leaves about 1e-16 relative).
pub const COINCIDENT_RATIO: f64 = 1e-12;

/// Converts a [`Shape`] to the interleaved model-space vector `[x0, y0, x1, y1, …]` in f64.
pub fn shape_to_vector(shape: &Shape) -> DVector<f64> {
    DVector::from_iterator(
        2 * shape.num_points(),
        shape.points.iter().flat_map(|p| [f64::from(p.x), f64::from(p.y)]),
    )
}

/// Converts an interleaved vector `[x0, y0, x1, y1, …]` back to a [`Shape`] (rounded to f32). A
/// trailing odd coordinate is ignored.
pub fn vector_to_shape(v: &DVector<f64>) -> Shape {
    Shape::new(v.as_slice().chunks_exact(2).map(|p| Vec2::new(p[0] as f32, p[1] as f32)).collect())
}

/// Why a shape cannot be aligned: it carries no orientation or no size.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
pub enum Degeneracy {
    /// Fewer than [`MIN_POINTS`] points.
    #[error("it has {got} points, at least {MIN_POINTS} are needed")]
    TooFewPoints {
        /// Points in the shape.
        got: usize,
    },
    /// All points are (numerically) the same point.
    #[error("all its points coincide")]
    Coincident,
    /// All points lie on one line.
    #[error("all its points are collinear (thickness ratio {ratio:.1e} < {COLLINEAR_RATIO:.0e})")]
    Collinear {
        /// σ_min/σ_max of the centred point cloud.
        ratio: f64,
    },
}

/// What is wrong with one shape.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
pub enum ShapeProblem {
    /// The point count differs from the others'.
    #[error("has {got} points, expected {expected}")]
    PointCount {
        /// Points in this shape.
        got: usize,
        /// Points in the model or the first shape.
        expected: usize,
    },
    /// A coordinate is NaN or infinite.
    #[error("has a non-finite coordinate at point {point}")]
    NonFinite {
        /// Index of the first bad point.
        point: usize,
    },
    /// The shape cannot be aligned.
    #[error("is degenerate: {0}")]
    Degenerate(Degeneracy),
}

/// Errors of the shape domain (Procrustes analysis and the point distribution model).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ShapeError {
    /// No shapes were given to align or to build a model from.
    #[error("no shapes given")]
    NoShapes,
    /// One shape of a set is unusable.
    #[error("shape {index} {problem}")]
    InvalidShape {
        /// Index of the shape in the input.
        index: usize,
        /// What is wrong with it.
        problem: ShapeProblem,
    },
    /// A single input shape (a fit, an alignment) is unusable.
    #[error("the shape {0}")]
    Invalid(ShapeProblem),
    /// The Procrustes mean shrank to zero (shapes cancelling out; not seen with real faces).
    #[error("the Procrustes mean collapsed to zero in round {round}")]
    DegenerateMean {
        /// The GPA round in which it happened.
        round: usize,
    },
    /// `ModeChoice::Variance` outside (0, 1].
    #[error("explained-variance fraction {fraction} is outside (0, 1]")]
    VarianceOutOfRange {
        /// The fraction asked for.
        fraction: f64,
    },
    /// `ModeChoice::Count` larger than the dimension of the shape space.
    #[error("{asked} modes requested, but shapes of {num_points} points have only {available}")]
    TooManyModes {
        /// Modes asked for.
        asked: usize,
        /// 2 × points.
        available: usize,
        /// Points per shape.
        num_points: usize,
    },
    /// A parameter vector of the wrong length.
    #[error("{got} shape parameters given, but the model has {expected} modes")]
    ParamCount {
        /// Length given.
        got: usize,
        /// Modes in the model.
        expected: usize,
    },
    /// A parameter is NaN or infinite.
    #[error("shape parameter {index} is not finite")]
    NonFiniteParam {
        /// Index of the first bad parameter.
        index: usize,
    },
    /// The parts of a model do not fit together (loading a model).
    #[error("inconsistent shape model: {what} has {got} values, expected {expected}")]
    SizeMismatch {
        /// The part, e.g. `mode 3`.
        what: String,
        /// Its length.
        got: usize,
        /// The length it must have.
        expected: usize,
    },
    /// A model part violates an invariant (loading a model).
    #[error("invalid shape model: {0}")]
    InvalidModel(String),
    /// A nalgebra decomposition did not converge.
    #[error("the {0} did not converge")]
    NoConvergence(&'static str),
}

/// Checks one model-space vector: point count (when `expected` is given), finiteness, and
/// degeneracy ([`Degeneracy`]).
pub fn check_vector(v: &DVector<f64>, expected: Option<usize>) -> Result<(), ShapeProblem> {
    let num_points = v.len() / 2;
    if let Some(expected) = expected
        && (num_points != expected || !v.len().is_multiple_of(2))
    {
        return Err(ShapeProblem::PointCount { got: num_points, expected });
    }
    if let Some(i) = v.iter().position(|c| !c.is_finite()) {
        return Err(ShapeProblem::NonFinite { point: i / 2 });
    }
    degeneracy(v).map_or(Ok(()), |d| Err(ShapeProblem::Degenerate(d)))
}

/// Checks one [`Shape`]; see [`check_vector`].
pub fn check_shape(shape: &Shape, expected: Option<usize>) -> Result<(), ShapeProblem> {
    if let Some(point) = shape.first_non_finite() {
        return Err(ShapeProblem::NonFinite { point });
    }
    check_vector(&shape_to_vector(shape), expected)
}

/// The degeneracy of a finite shape, if any.
fn degeneracy(v: &DVector<f64>) -> Option<Degeneracy> {
    let n = v.len() / 2;
    if n < MIN_POINTS {
        return Some(Degeneracy::TooFewPoints { got: n });
    }
    let [cx, cy] = procrustes::centroid(v);
    // Scatter matrix [[sxx, sxy], [sxy, syy]] of the centred points; its eigenvalues are the
    // squared singular values of the N × 2 point matrix.
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for p in v.as_slice().chunks_exact(2) {
        let (x, y) = (p[0] - cx, p[1] - cy);
        sxx += x * x;
        sxy += x * y;
        syy += y * y;
    }
    let half_trace = 0.5 * (sxx + syy);
    let root = (0.25 * (sxx - syy).powi(2) + sxy * sxy).sqrt();
    let (l1, l2) = (half_trace + root, (half_trace - root).max(0.0));
    let magnitude = v.amax();
    if l1 <= 0.0 || l1.sqrt() <= COINCIDENT_RATIO * magnitude {
        return Some(Degeneracy::Coincident);
    }
    let ratio = (l2 / l1).sqrt();
    (ratio < COLLINEAR_RATIO).then_some(Degeneracy::Collinear { ratio })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shape(points: &[[f32; 2]]) -> Shape {
        Shape::new(points.iter().map(|&[x, y]| Vec2::new(x, y)).collect())
    }

    #[test]
    fn vector_conversion_round_trips_and_interleaves() {
        let s = shape(&[[1.0, 2.0], [3.5, -4.0]]);
        let v = shape_to_vector(&s);
        assert_eq!(v.as_slice(), &[1.0, 2.0, 3.5, -4.0]);
        assert_eq!(vector_to_shape(&v), s);
    }

    #[test]
    fn degenerate_shapes_are_named() {
        let same = shape(&[[0.1, 0.2], [0.1, 0.2], [0.1, 0.2], [0.1, 0.2]]);
        assert_eq!(check_shape(&same, None), Err(ShapeProblem::Degenerate(Degeneracy::Coincident)));
        let line = shape(&[[0.0, 0.0], [1.0, 2.0], [2.0, 4.0], [3.0, 6.0]]);
        let err = check_shape(&line, None).unwrap_err();
        assert!(matches!(err, ShapeProblem::Degenerate(Degeneracy::Collinear { .. })), "{err}");
        assert!(err.to_string().starts_with("is degenerate: all its points are collinear"));
        let two = shape(&[[0.0, 0.0], [1.0, 2.0]]);
        assert_eq!(
            check_shape(&two, None).unwrap_err().to_string(),
            "is degenerate: it has 2 points, at least 3 are needed"
        );
        let tri = shape(&[[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]);
        assert_eq!(check_shape(&tri, Some(3)), Ok(()));
        assert_eq!(check_shape(&tri, Some(4)).unwrap_err().to_string(), "has 3 points, expected 4");
        let nan = shape(&[[0.0, 0.0], [1.0, f32::NAN], [0.0, 1.0]]);
        assert_eq!(
            check_shape(&nan, None).unwrap_err().to_string(),
            "has a non-finite coordinate at point 1"
        );
    }
}
