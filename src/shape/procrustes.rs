//! Generalized Procrustes analysis (GPA) and similarity alignment, with the conventions of
//! docs/design.md "Shape model" (those of menpo and asmlib-opencv): every aligned shape is centred and has
//! unit Frobenius norm; rotations come from the orthogonal Procrustes problem solved by SVD, with
//! reflections refused. Shapes are interleaved f64 vectors (see [`crate::shape`]).

use nalgebra::{DVector, Matrix2, SVD};
use serde::{Deserialize, Serialize};

use super::{ShapeError, ShapeProblem, check_vector};
use crate::landmarks::Shape;

/// A 2-D similarity transform p ↦ s·R(θ)·p + t; as a face pose it is `image_from_model`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Similarity {
    /// Uniform scale s (> 0 for a proper pose).
    pub scale: f64,
    /// Rotation θ in radians, counter-clockwise in a y-up frame (clockwise on screen, where y is
    /// the row and grows downwards).
    pub rotation: f64,
    /// Translation t, applied after scale and rotation.
    pub translation: [f64; 2],
}

impl Default for Similarity {
    fn default() -> Self {
        Self::IDENTITY
    }
}

impl Similarity {
    /// The identity transform.
    pub const IDENTITY: Similarity =
        Similarity { scale: 1.0, rotation: 0.0, translation: [0.0; 2] };

    /// From a scale, a rotation matrix (assumed proper and orthonormal) and a translation.
    pub fn from_parts(scale: f64, rotation: &Matrix2<f64>, translation: [f64; 2]) -> Self {
        Self { scale, rotation: rotation[(1, 0)].atan2(rotation[(0, 0)]), translation }
    }

    /// The linear part s·R(θ).
    pub fn linear(&self) -> Matrix2<f64> {
        let (sin, cos) = self.rotation.sin_cos();
        Matrix2::new(cos, -sin, sin, cos) * self.scale
    }

    /// Applies the transform to one point.
    pub fn apply_point(&self, p: [f64; 2]) -> [f64; 2] {
        let m = self.linear();
        [
            m[(0, 0)] * p[0] + m[(0, 1)] * p[1] + self.translation[0],
            m[(1, 0)] * p[0] + m[(1, 1)] * p[1] + self.translation[1],
        ]
    }

    /// Applies the transform to every point of an interleaved vector.
    pub fn apply_vector(&self, v: &DVector<f64>) -> DVector<f64> {
        let m = self.linear();
        let t = self.translation;
        let mut out = v.clone();
        for p in out.as_mut_slice().chunks_exact_mut(2) {
            let (x, y) = (p[0], p[1]);
            p[0] = m[(0, 0)] * x + m[(0, 1)] * y + t[0];
            p[1] = m[(1, 0)] * x + m[(1, 1)] * y + t[1];
        }
        out
    }

    /// Applies the transform to a [`Shape`] (computed in f64, rounded to f32).
    pub fn apply_shape(&self, shape: &Shape) -> Shape {
        super::vector_to_shape(&self.apply_vector(&super::shape_to_vector(shape)))
    }

    /// The inverse transform (`model_from_image` for a pose `image_from_model`).
    pub fn inverse(&self) -> Similarity {
        let scale = 1.0 / self.scale;
        let rotation = -self.rotation;
        let back = Similarity { scale, rotation, translation: [0.0; 2] };
        let [x, y] = back.apply_point(self.translation);
        Similarity { scale, rotation, translation: [-x, -y] }
    }

    /// `self ∘ first`: applies `first`, then `self` (`c_from_a = c_from_b.after(&b_from_a)`).
    pub fn after(&self, first: &Similarity) -> Similarity {
        let t = self.apply_point(first.translation);
        Similarity {
            scale: self.scale * first.scale,
            rotation: self.rotation + first.rotation,
            translation: t,
        }
    }
}

/// Centroid of an interleaved shape vector.
pub fn centroid(v: &DVector<f64>) -> [f64; 2] {
    let n = (v.len() / 2).max(1) as f64;
    let (sx, sy) =
        v.as_slice().chunks_exact(2).fold((0.0, 0.0), |(sx, sy), p| (sx + p[0], sy + p[1]));
    [sx / n, sy / n]
}

/// The shape translated so that its centroid is the origin.
pub fn centred(v: &DVector<f64>) -> DVector<f64> {
    let [cx, cy] = centroid(v);
    let mut out = v.clone();
    for p in out.as_mut_slice().chunks_exact_mut(2) {
        p[0] -= cx;
        p[1] -= cy;
    }
    out
}

/// Applies a 2 × 2 matrix to every point of an interleaved vector.
pub fn transform_points(m: &Matrix2<f64>, v: &DVector<f64>) -> DVector<f64> {
    let mut out = v.clone();
    for p in out.as_mut_slice().chunks_exact_mut(2) {
        let (x, y) = (p[0], p[1]);
        p[0] = m[(0, 0)] * x + m[(0, 1)] * y;
        p[1] = m[(1, 0)] * x + m[(1, 1)] * y;
    }
    out
}

/// Orthogonal Procrustes: the proper rotation R minimizing ‖R·X − Y‖ over the points of two
/// centred shapes of equal length. With M = Σ y xᵀ = U Σ Vᵀ (SVD), R = U·diag(1, d)·Vᵀ where
/// d = sign det(U Vᵀ): a reflection is refused by flipping the direction of the smallest singular
/// value, which is the least-squares optimum among rotations.
pub fn optimal_rotation(
    source: &DVector<f64>,
    target: &DVector<f64>,
) -> Result<Matrix2<f64>, ShapeError> {
    let mut m = Matrix2::zeros();
    for (x, y) in source.as_slice().chunks_exact(2).zip(target.as_slice().chunks_exact(2)) {
        m[(0, 0)] += y[0] * x[0];
        m[(0, 1)] += y[0] * x[1];
        m[(1, 0)] += y[1] * x[0];
        m[(1, 1)] += y[1] * x[1];
    }
    // `SVD::new` panics on NaN; `try_new` (sorted, eps = machine epsilon, no iteration cap)
    // returns None instead.
    let svd = SVD::try_new(m, true, true, f64::EPSILON, 0)
        .ok_or(ShapeError::NoConvergence("2 × 2 Procrustes SVD"))?;
    let (Some(u), Some(v_t)): (Option<Matrix2<f64>>, Option<Matrix2<f64>>) = (svd.u, svd.v_t)
    else {
        return Err(ShapeError::NoConvergence("2 × 2 Procrustes SVD"));
    };
    let d = (u * v_t).determinant().signum();
    // Singular values are sorted descending, so column 1 of U is the smallest direction.
    Ok(u * Matrix2::new(1.0, 0.0, 0.0, d) * v_t)
}

/// Centres `shape`, scales it to unit Frobenius norm and rotates it onto `reference` (centred).
/// Returns the aligned shape and `reference_from_shape`. The shape must be finite and
/// non-degenerate (see [`check_vector`]).
pub fn normalize_onto(
    shape: &DVector<f64>,
    reference: &DVector<f64>,
) -> Result<(DVector<f64>, Similarity), ShapeError> {
    let c = centroid(shape);
    let unit = unit_centred(shape)?;
    let r = optimal_rotation(&unit.0, reference)?;
    let aligned = transform_points(&r, &unit.0);
    let scale = 1.0 / unit.1;
    let rotate = Similarity::from_parts(scale, &r, [0.0; 2]);
    let [x, y] = rotate.apply_point(c);
    Ok((aligned, Similarity { translation: [-x, -y], ..rotate }))
}

/// Centred, unit-norm copy and the norm it had.
fn unit_centred(shape: &DVector<f64>) -> Result<(DVector<f64>, f64), ShapeError> {
    let c = centred(shape);
    let norm = c.norm();
    if !(norm > 0.0 && norm.is_finite()) {
        return Err(ShapeError::Invalid(ShapeProblem::Degenerate(super::Degeneracy::Coincident)));
    }
    Ok((c / norm, norm))
}

/// Least-squares similarity `target_from_source`: minimizes Σ‖s·R·p + t − q‖² over the point
/// pairs (p of `source`, q of `target`), rotation proper (no reflection).
pub fn align_similarity(
    source: &DVector<f64>,
    target: &DVector<f64>,
) -> Result<Similarity, ShapeError> {
    check_vector(source, None).map_err(ShapeError::Invalid)?;
    check_vector(target, Some(source.len() / 2)).map_err(ShapeError::Invalid)?;
    let (cs, ct) = (centroid(source), centroid(target));
    let (xs, yt) = (centred(source), centred(target));
    let r = optimal_rotation(&xs, &yt)?;
    // With R fixed, the optimal scale is ⟨R·X, Y⟩ / ‖X‖².
    let scale = transform_points(&r, &xs).dot(&yt) / xs.norm_squared();
    let linear = Similarity::from_parts(scale, &r, [0.0; 2]);
    let [x, y] = linear.apply_point(cs);
    Ok(Similarity { translation: [ct[0] - x, ct[1] - y], ..linear })
}

/// Options of [`generalized_procrustes`]; the defaults are docs/design.md's.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GpaOptions {
    /// Stop when the mean moves less than this (Euclidean norm of the change of a unit-norm
    /// 2N vector, so absolute and relative agree). Default 1e-10.
    pub tolerance: f64,
    /// Stop after this many rounds even if not converged (logged). Default 100.
    pub max_rounds: usize,
}

impl Default for GpaOptions {
    fn default() -> Self {
        Self { tolerance: 1e-10, max_rounds: 100 }
    }
}

/// The result of [`generalized_procrustes`].
#[derive(Clone, Debug, PartialEq)]
pub struct Gpa {
    /// The mean shape: centred, unit norm, in the orientation of the first input shape.
    pub mean: DVector<f64>,
    /// Every input shape centred, at unit norm, rotated onto the final `mean`.
    pub aligned: Vec<DVector<f64>>,
    /// Rounds run.
    pub rounds: usize,
    /// Whether the mean moved less than the tolerance in the last round.
    pub converged: bool,
}

/// Generalized Procrustes analysis (Cootes & Taylor 1995; docs/design.md "Shape model"). The first estimate
/// of the mean is the first shape, centred and at unit norm; each round rotates every centred,
/// unit-norm shape onto the current mean, averages, re-centres, rescales to unit norm and rotates
/// the new mean onto the first estimate (which fixes the frame); it stops when the mean moves less
/// than `options.tolerance`. A final pass aligns every shape onto the final mean.
pub fn generalized_procrustes(
    shapes: &[DVector<f64>],
    options: &GpaOptions,
) -> Result<Gpa, ShapeError> {
    let first = shapes.first().ok_or(ShapeError::NoShapes)?;
    let num_points = first.len() / 2;
    let mut unit = Vec::with_capacity(shapes.len());
    for (index, s) in shapes.iter().enumerate() {
        check_vector(s, Some(num_points))
            .map_err(|problem| ShapeError::InvalidShape { index, problem })?;
        unit.push(unit_centred(s)?.0);
    }
    let first_estimate = unit[0].clone();
    let mut mean = first_estimate.clone();
    let mut rounds = 0;
    let mut converged = false;
    while rounds < options.max_rounds {
        rounds += 1;
        let mut sum = DVector::zeros(first.len());
        for s in &unit {
            sum += transform_points(&optimal_rotation(s, &mean)?, s);
        }
        let centred_sum = centred(&sum);
        let norm = centred_sum.norm();
        if !(norm > 0.0 && norm.is_finite()) {
            return Err(ShapeError::DegenerateMean { round: rounds });
        }
        let new_mean = centred_sum / norm;
        let new_mean = transform_points(&optimal_rotation(&new_mean, &first_estimate)?, &new_mean);
        let moved = (&new_mean - &mean).norm();
        mean = new_mean;
        if moved < options.tolerance {
            converged = true;
            break;
        }
    }
    if !converged {
        log::warn!(
            "Procrustes analysis did not converge to {:e} in {} rounds",
            options.tolerance,
            options.max_rounds
        );
    }
    let aligned = unit
        .iter()
        .map(|s| Ok(transform_points(&optimal_rotation(s, &mean)?, s)))
        .collect::<Result<Vec<_>, ShapeError>>()?;
    log::debug!("GPA of {} shapes converged={converged} in {rounds} rounds", shapes.len());
    Ok(Gpa { mean, aligned, rounds, converged })
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::shape::Degeneracy;

    /// Rounding-level agreement of f64 computations on unit-norm shapes.
    const TIGHT: f64 = 1e-12;

    /// Deterministic uniform numbers in [0, 1) (xorshift64*), so tests need no RNG crate setup.
    pub(crate) struct Lcg(pub u64);
    impl Lcg {
        pub(crate) fn next(&mut self) -> f64 {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
        }
        pub(crate) fn range(&mut self, lo: f64, hi: f64) -> f64 {
            lo + (hi - lo) * self.next()
        }
    }

    pub(crate) fn random_similarity(rng: &mut Lcg) -> Similarity {
        Similarity {
            scale: rng.range(0.2, 5.0),
            rotation: rng.range(-3.1, 3.1),
            translation: [rng.range(-300.0, 300.0), rng.range(-300.0, 300.0)],
        }
    }

    fn v(points: &[f64]) -> DVector<f64> {
        DVector::from_column_slice(points)
    }

    #[test]
    fn similarity_inverse_and_composition() {
        let mut rng = Lcg(7);
        let a = random_similarity(&mut rng);
        let b = random_similarity(&mut rng);
        let p = [3.0, -2.0];
        let q = a.inverse().apply_point(a.apply_point(p));
        assert!((q[0] - p[0]).abs() < 1e-12 && (q[1] - p[1]).abs() < 1e-12, "{q:?}");
        let ab = a.after(&b).apply_point(p);
        let ab2 = a.apply_point(b.apply_point(p));
        assert!((ab[0] - ab2[0]).abs() < 1e-9 && (ab[1] - ab2[1]).abs() < 1e-9);
    }

    #[test]
    fn align_similarity_recovers_a_known_transform() {
        let source = v(&[0.0, 0.0, 4.0, 0.0, 4.0, 3.0, 1.0, 5.0]);
        let truth = Similarity { scale: 2.5, rotation: 0.7, translation: [10.0, -4.0] };
        let target = truth.apply_vector(&source);
        let found = align_similarity(&source, &target).unwrap();
        assert!((found.scale - 2.5).abs() < TIGHT);
        assert!((found.rotation - 0.7).abs() < TIGHT);
        assert!((found.translation[0] - 10.0).abs() < 1e-10);
        assert!((found.translation[1] + 4.0).abs() < 1e-10);
    }

    #[test]
    fn reflections_are_refused() {
        // The mirror image of a scalene triangle: the best *rotation* is not a reflection.
        let source = centred(&v(&[0.0, 0.0, 4.0, 0.0, 0.0, 1.0]));
        let mirrored = centred(&v(&[0.0, 0.0, -4.0, 0.0, 0.0, 1.0]));
        let r = optimal_rotation(&source, &mirrored).unwrap();
        assert!((r.determinant() - 1.0).abs() < TIGHT, "{r}");
        assert!((r.transpose() * r - Matrix2::identity()).norm() < TIGHT);
    }

    #[test]
    fn gpa_aligns_similar_copies_exactly() {
        let base = v(&[0.0, 0.0, 4.0, 0.0, 4.0, 3.0, 1.0, 5.0]);
        let mut rng = Lcg(11);
        let shapes: Vec<_> =
            (0..5).map(|_| random_similarity(&mut rng).apply_vector(&base)).collect();
        let gpa = generalized_procrustes(&shapes, &GpaOptions::default()).unwrap();
        assert!(gpa.converged);
        assert!((gpa.mean.norm() - 1.0).abs() < TIGHT);
        for a in &gpa.aligned {
            assert!((a - &gpa.mean).norm() < 1e-10, "{}", (a - &gpa.mean).norm());
        }
        // The frame is the first shape's: the mean equals it, centred and unit norm.
        let first = centred(&shapes[0]);
        assert!((&gpa.mean - &first / first.norm()).norm() < 1e-10);
    }

    #[test]
    fn gpa_names_the_bad_shape() {
        let good = v(&[0.0, 0.0, 4.0, 0.0, 4.0, 3.0]);
        let line = v(&[0.0, 0.0, 1.0, 1.0, 2.0, 2.0]);
        let err =
            generalized_procrustes(&[good.clone(), line], &GpaOptions::default()).unwrap_err();
        assert!(matches!(
            err,
            ShapeError::InvalidShape {
                index: 1,
                problem: ShapeProblem::Degenerate(Degeneracy::Collinear { .. })
            }
        ));
        let short = v(&[0.0, 0.0, 4.0, 0.0, 4.0, 3.0, 1.0, 1.0]);
        let err = generalized_procrustes(&[good, short], &GpaOptions::default()).unwrap_err();
        assert_eq!(err.to_string(), "shape 1 has 4 points, expected 3");
        assert_eq!(
            generalized_procrustes(&[], &GpaOptions::default()).unwrap_err(),
            ShapeError::NoShapes
        );
    }
}
