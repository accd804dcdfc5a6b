//! The ASM point distribution model (Cootes & Taylor 1995; docs/design.md "Shape model"): a mean shape x̄
//! and modes P such that a shape is x = x̄ + P·b, b = Pᵀ(x − x̄). The paper's ASM parameters c are
//! b. Shapes are interleaved f64 vectors (see [`crate::shape`]).
//!
//! **PCA convention.** The mean is the GPA mean (centred, unit norm), and the modes are the
//! eigenvectors of the second moment C = (1/n)·Σ (x_i − x̄)(x_i − x̄)ᵀ of the aligned shapes
//! about *that* mean (not about their arithmetic mean, which is slightly shorter than 1). So
//! b = Pᵀ(x − x̄) with every mode kept reconstructs every aligned training shape exactly. The divisor is n: the
//! deviations are from a mean fixed by GPA, not from the sample mean, so no Bessel correction
//! applies (ratios of eigenvalues are unaffected either way).

use nalgebra::{DMatrix, DVector, SymmetricEigen};

use super::procrustes::{self, GpaOptions, Similarity};
use super::{ShapeError, check_shape, check_vector, shape_to_vector, vector_to_shape};
use crate::landmarks::Shape;

/// How many modes a model keeps.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ModeChoice {
    /// The fewest modes whose eigenvalues explain at least this fraction of the total variance,
    /// in (0, 1].
    Variance(f64),
    /// Exactly this many modes (at most 2 × points).
    Count(usize),
}

impl Default for ModeChoice {
    /// `Variance(0.98)`, docs/design.md's default (the paper kept 42 modes for 87 points).
    fn default() -> Self {
        ModeChoice::Variance(0.98)
    }
}

/// A shape fitted to the model.
#[derive(Clone, Debug, PartialEq)]
pub struct Fit {
    /// ASM parameters c = Pᵀ(x − x̄) of the similarity-aligned shape x.
    pub params: Vec<f64>,
    /// `image_from_model`: maps model space (x̄ + P·c) to the image's pixels. It is the inverse of
    /// the GPA normalization (centre, unit norm, rotate onto x̄), so a training shape fits exactly
    /// as it was aligned in training.
    pub pose: Similarity,
}

/// The ASM point distribution model.
#[derive(Clone, Debug, PartialEq)]
pub struct PointDistributionModel {
    mean: DVector<f64>,
    modes: DMatrix<f64>,
    eigenvalues: Vec<f64>,
}

impl PointDistributionModel {
    /// Builds the model from shapes in image pixels: GPA (docs/design.md conventions), then PCA.
    pub fn build(shapes: &[Shape], choice: ModeChoice) -> Result<Self, ShapeError> {
        let num_points = shapes.first().ok_or(ShapeError::NoShapes)?.num_points();
        for (index, s) in shapes.iter().enumerate() {
            check_shape(s, Some(num_points))
                .map_err(|problem| ShapeError::InvalidShape { index, problem })?;
        }
        let vectors: Vec<_> = shapes.iter().map(shape_to_vector).collect();
        Self::build_from_vectors(&vectors, choice)
    }

    /// As [`build`](Self::build), from interleaved f64 vectors.
    pub fn build_from_vectors(
        shapes: &[DVector<f64>],
        choice: ModeChoice,
    ) -> Result<Self, ShapeError> {
        let gpa = procrustes::generalized_procrustes(shapes, &GpaOptions::default())?;
        Self::from_aligned(gpa.mean, &gpa.aligned, choice)
    }

    /// PCA of shapes already aligned by GPA onto `mean` (see the module docs for the convention).
    /// Eigenvectors get a deterministic sign: the component of largest magnitude is positive.
    pub fn from_aligned(
        mean: DVector<f64>,
        aligned: &[DVector<f64>],
        choice: ModeChoice,
    ) -> Result<Self, ShapeError> {
        let dim = mean.len();
        if aligned.is_empty() {
            return Err(ShapeError::NoShapes);
        }
        let mut data = DMatrix::zeros(dim, aligned.len());
        for (i, x) in aligned.iter().enumerate() {
            if x.len() != dim {
                return Err(ShapeError::SizeMismatch {
                    what: format!("aligned shape {i}"),
                    got: x.len(),
                    expected: dim,
                });
            }
            data.set_column(i, &(x - &mean));
        }
        let covariance = &data * data.transpose() / aligned.len() as f64;
        // `SymmetricEigen::new` unwraps; `try_new` with no iteration cap reports failure instead.
        let eig = SymmetricEigen::try_new(covariance, f64::EPSILON, 0)
            .ok_or(ShapeError::NoConvergence("covariance eigen-decomposition"))?;
        let mut order: Vec<usize> = (0..dim).collect();
        order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
        // Round-off leaves null directions at about ±1e-17; variance is never negative.
        let eigenvalues: Vec<f64> = order.iter().map(|&j| eig.eigenvalues[j].max(0.0)).collect();
        let count = choose_count(&eigenvalues, choice, dim)?;
        let mut modes = DMatrix::zeros(dim, count);
        for (k, &j) in order.iter().take(count).enumerate() {
            let mut column = eig.eigenvectors.column(j).into_owned();
            if column[column.iamax()] < 0.0 {
                column = -column;
            }
            modes.set_column(k, &column);
        }
        log::debug!(
            "point distribution model: {} points, {count} modes explain {:.4} of the variance",
            dim / 2,
            cumulative_ratio(&eigenvalues, count)
        );
        Ok(Self { mean, modes, eigenvalues })
    }

    /// Reassembles a model from its parts (as stored in a model file), checking sizes and
    /// invariants: `mean` of 2N ≥ 6 finite values, centred with unit norm; `modes` 2N × t with
    /// orthonormal columns; 2N finite, non-negative, descending `eigenvalues`.
    pub fn from_parts(
        mean: DVector<f64>,
        modes: DMatrix<f64>,
        eigenvalues: Vec<f64>,
    ) -> Result<Self, ShapeError> {
        /// Saved models hold f64 computed to ~1e-15; anything beyond 1e-9 is damage, not round-off.
        const INVARIANT_TOLERANCE: f64 = 1e-9;
        let dim = mean.len();
        if !dim.is_multiple_of(2) || dim < 2 * super::MIN_POINTS {
            return Err(ShapeError::InvalidModel(format!(
                "mean has {dim} values, expected an even number of at least {}",
                2 * super::MIN_POINTS
            )));
        }
        if modes.nrows() != dim {
            return Err(ShapeError::SizeMismatch {
                what: "each mode".into(),
                got: modes.nrows(),
                expected: dim,
            });
        }
        if modes.ncols() > dim {
            return Err(ShapeError::TooManyModes {
                asked: modes.ncols(),
                available: dim,
                num_points: dim / 2,
            });
        }
        if eigenvalues.len() != dim {
            return Err(ShapeError::SizeMismatch {
                what: "eigenvalues".into(),
                got: eigenvalues.len(),
                expected: dim,
            });
        }
        if mean.iter().chain(modes.iter()).chain(&eigenvalues).any(|v| !v.is_finite()) {
            return Err(ShapeError::InvalidModel("a value is not finite".into()));
        }
        if eigenvalues.iter().any(|&l| l < 0.0) || eigenvalues.windows(2).any(|w| w[0] < w[1]) {
            return Err(ShapeError::InvalidModel(
                "eigenvalues must be non-negative and in descending order".into(),
            ));
        }
        let [cx, cy] = procrustes::centroid(&mean);
        if (mean.norm() - 1.0).abs() > INVARIANT_TOLERANCE
            || cx.abs().max(cy.abs()) > INVARIANT_TOLERANCE
        {
            return Err(ShapeError::InvalidModel(format!(
                "the mean shape must be centred with unit norm (norm {}, centroid ({cx:e}, {cy:e}))",
                mean.norm()
            )));
        }
        let gram = modes.transpose() * &modes;
        let off = (gram - DMatrix::identity(modes.ncols(), modes.ncols())).amax();
        if off > INVARIANT_TOLERANCE {
            return Err(ShapeError::InvalidModel(format!(
                "modes are not orthonormal (|PᵀP − I| = {off:e})"
            )));
        }
        Ok(Self { mean, modes, eigenvalues })
    }

    /// Points per shape, N.
    pub fn num_points(&self) -> usize {
        self.mean.len() / 2
    }

    /// Modes kept, t.
    pub fn num_modes(&self) -> usize {
        self.modes.ncols()
    }

    /// The mean shape x̄ (2N, centred, unit norm).
    pub fn mean(&self) -> &DVector<f64> {
        &self.mean
    }

    /// The mean shape as `[x, y]` points.
    pub fn mean_points(&self) -> Vec<[f64; 2]> {
        self.mean.as_slice().chunks_exact(2).map(|p| [p[0], p[1]]).collect()
    }

    /// The kept modes P (2N × t, orthonormal columns, by decreasing variance).
    pub fn modes(&self) -> &DMatrix<f64> {
        &self.modes
    }

    /// All 2N eigenvalues of the full PCA, descending (variance along each mode).
    pub fn eigenvalues(&self) -> &[f64] {
        &self.eigenvalues
    }

    /// Fraction of the total variance explained by the first `k` modes of the full PCA
    /// (Σ_{j<k} λ_j / Σ λ_j; `k` is clamped to 2N). 0 when the training shapes do not vary.
    pub fn explained_variance_ratio(&self, k: usize) -> f64 {
        cumulative_ratio(&self.eigenvalues, k)
    }

    /// λ_j / Σ λ for each of the first `count` modes of the full PCA (fewer if 2N < `count`).
    pub fn mode_variance_ratios(&self, count: usize) -> Vec<f64> {
        let total: f64 = self.eigenvalues.iter().sum();
        self.eigenvalues
            .iter()
            .take(count)
            .map(|l| if total > 0.0 { l / total } else { 0.0 })
            .collect()
    }

    /// Fits a shape in image pixels: normalizes it as GPA does (centre, unit norm, rotate onto x̄)
    /// and projects, c = Pᵀ(x − x̄). See [`Fit::pose`].
    pub fn fit(&self, shape: &Shape) -> Result<Fit, ShapeError> {
        if let Some(point) = shape.first_non_finite() {
            return Err(ShapeError::Invalid(super::ShapeProblem::NonFinite { point }));
        }
        self.fit_vector(&shape_to_vector(shape))
    }

    /// As [`fit`](Self::fit), for an interleaved f64 vector.
    pub fn fit_vector(&self, shape: &DVector<f64>) -> Result<Fit, ShapeError> {
        check_vector(shape, Some(self.num_points())).map_err(ShapeError::Invalid)?;
        let (aligned, model_from_image) = procrustes::normalize_onto(shape, &self.mean)?;
        let params = self.modes.tr_mul(&(aligned - &self.mean));
        Ok(Fit { params: params.iter().copied().collect(), pose: model_from_image.inverse() })
    }

    /// Parameters c = Pᵀ(pose⁻¹(shape) − x̄) of a shape seen through a given pose
    /// (`image_from_model`) instead of its own: how the model describes an expression shape in
    /// the frame of the same person's neutral face.
    pub fn fit_with_pose(&self, shape: &Shape, pose: &Similarity) -> Result<Vec<f64>, ShapeError> {
        let v = shape_to_vector(shape);
        check_vector(&v, Some(self.num_points())).map_err(ShapeError::Invalid)?;
        let model = pose.inverse().apply_vector(&v);
        let params = self.modes.tr_mul(&(model - &self.mean));
        Ok(params.iter().copied().collect())
    }

    /// The model-space shape x̄ + P·c.
    pub fn reconstruct(&self, params: &[f64]) -> Result<DVector<f64>, ShapeError> {
        if params.len() != self.num_modes() {
            return Err(ShapeError::ParamCount { got: params.len(), expected: self.num_modes() });
        }
        if let Some(index) = params.iter().position(|p| !p.is_finite()) {
            return Err(ShapeError::NonFiniteParam { index });
        }
        Ok(&self.mean + &self.modes * DVector::from_column_slice(params))
    }

    /// `pose(x̄ + P·c)` in f64 image pixels (interleaved).
    pub fn to_image_vector(
        &self,
        params: &[f64],
        pose: &Similarity,
    ) -> Result<DVector<f64>, ShapeError> {
        Ok(pose.apply_vector(&self.reconstruct(params)?))
    }

    /// `pose(x̄ + P·c)` as a [`Shape`] in image pixels.
    pub fn to_image(&self, params: &[f64], pose: &Similarity) -> Result<Shape, ShapeError> {
        Ok(vector_to_shape(&self.to_image_vector(params, pose)?))
    }
}

fn cumulative_ratio(eigenvalues: &[f64], k: usize) -> f64 {
    let total: f64 = eigenvalues.iter().sum();
    if total > 0.0 { eigenvalues.iter().take(k).sum::<f64>() / total } else { 0.0 }
}

fn choose_count(eigenvalues: &[f64], choice: ModeChoice, dim: usize) -> Result<usize, ShapeError> {
    match choice {
        ModeChoice::Count(k) if k > dim => {
            Err(ShapeError::TooManyModes { asked: k, available: dim, num_points: dim / 2 })
        }
        ModeChoice::Count(k) => Ok(k),
        ModeChoice::Variance(f) if !(f > 0.0 && f <= 1.0) => {
            Err(ShapeError::VarianceOutOfRange { fraction: f })
        }
        ModeChoice::Variance(f) => {
            let total: f64 = eigenvalues.iter().sum();
            if total <= 0.0 {
                return Ok(0);
            }
            let mut sum = 0.0;
            for (k, l) in eigenvalues.iter().enumerate() {
                sum += l;
                if sum / total >= f {
                    return Ok(k + 1);
                }
            }
            Ok(eigenvalues.len())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::shape::procrustes::tests::{Lcg, random_similarity};

    /// 12 shapes of 6 points: a base hexagon-ish face plus 3 random deformation directions with
    /// decreasing amplitude, so the spectrum is clearly ordered.
    fn training_vectors(seed: u64) -> Vec<DVector<f64>> {
        let mut rng = Lcg(seed);
        let base = [0.0, 0.0, 4.0, 0.5, 6.0, 3.0, 4.0, 6.0, 0.5, 5.5, -1.5, 3.0];
        let dirs: Vec<Vec<f64>> =
            (0..3).map(|_| (0..12).map(|_| rng.range(-1.0, 1.0)).collect()).collect();
        (0..12)
            .map(|_| {
                let mut v = DVector::from_column_slice(&base);
                for (d, amp) in dirs.iter().zip([0.8, 0.4, 0.2]) {
                    let a = rng.range(-amp, amp);
                    for (x, dx) in v.iter_mut().zip(d) {
                        *x += a * dx;
                    }
                }
                v
            })
            .collect()
    }

    #[test]
    fn model_is_invariant_to_a_similarity_of_each_input() {
        /// f64 throughout; GPA converges to 1e-10, so agreement is to a few 1e-10.
        const INVARIANCE: f64 = 1e-8;
        let shapes = training_vectors(3);
        let mut rng = Lcg(99);
        let poses: Vec<_> = shapes.iter().map(|_| random_similarity(&mut rng)).collect();
        let moved: Vec<_> = shapes.iter().zip(&poses).map(|(s, p)| p.apply_vector(s)).collect();
        let a = PointDistributionModel::build_from_vectors(&shapes, ModeChoice::Count(4)).unwrap();
        let b = PointDistributionModel::build_from_vectors(&moved, ModeChoice::Count(4)).unwrap();
        // The frame is the first shape's, so b's mean is a's turned by the first shape's rotation.
        let turn = Similarity { scale: 1.0, rotation: poses[0].rotation, translation: [0.0; 2] };
        assert!((turn.apply_vector(a.mean()) - b.mean()).norm() < INVARIANCE);
        for (la, lb) in a.eigenvalues().iter().zip(b.eigenvalues()) {
            assert!((la - lb).abs() < INVARIANCE, "{la} vs {lb}");
        }
        for (sa, sb) in shapes.iter().zip(&moved) {
            let (fa, fb) = (a.fit_vector(sa).unwrap(), b.fit_vector(sb).unwrap());
            for (k, (pa, pb)) in fa.params.iter().zip(&fb.params).enumerate() {
                // Up to the sign of each mode, fixed per model.
                let sign = (a
                    .modes()
                    .column(k)
                    .dot(&turn.inverse().apply_vector(&b.modes().column(k).into_owned())))
                .signum();
                assert!((pa - sign * pb).abs() < INVARIANCE, "mode {k}: {pa} vs {pb}");
            }
        }
    }

    #[test]
    fn reconstruction_error_falls_with_modes_and_is_exact_with_all() {
        /// Orthogonal projection in f64 of unit-norm shapes.
        const EXACT: f64 = 1e-9;
        let shapes = training_vectors(5);
        let gpa = procrustes::generalized_procrustes(&shapes, &GpaOptions::default()).unwrap();
        let dim = shapes[0].len();
        let mut previous = f64::INFINITY;
        for k in 0..=dim {
            let m = PointDistributionModel::from_aligned(
                gpa.mean.clone(),
                &gpa.aligned,
                ModeChoice::Count(k),
            )
            .unwrap();
            let error: f64 = gpa
                .aligned
                .iter()
                .map(|x| {
                    let c = m.modes().tr_mul(&(x - m.mean()));
                    (m.reconstruct(c.as_slice()).unwrap() - x).norm_squared()
                })
                .sum();
            assert!(error <= previous + 1e-15, "k={k}: {error} > {previous}");
            previous = error;
            if k == dim {
                assert!(error.sqrt() < EXACT, "{error}");
            }
        }
        // Fitting the image shapes gives the same: all modes reproduce the input pixels.
        let m =
            PointDistributionModel::build_from_vectors(&shapes, ModeChoice::Count(dim)).unwrap();
        for s in &shapes {
            let fit = m.fit_vector(s).unwrap();
            let back = m.to_image_vector(&fit.params, &fit.pose).unwrap();
            assert!((back - s).amax() < EXACT * 10.0);
        }
    }

    #[test]
    fn variance_choice_picks_the_fewest_modes() {
        let shapes = training_vectors(8);
        let m = PointDistributionModel::build_from_vectors(&shapes, ModeChoice::default()).unwrap();
        let t = m.num_modes();
        assert!(t >= 1);
        assert!(m.explained_variance_ratio(t) >= 0.98);
        assert!(m.explained_variance_ratio(t - 1) < 0.98);
        assert_eq!(m.eigenvalues().len(), 12);
        assert!((m.explained_variance_ratio(12) - 1.0).abs() < 1e-12);
        let ratios = m.mode_variance_ratios(20);
        assert_eq!(ratios.len(), 12);
        assert!((ratios.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        assert_eq!(
            PointDistributionModel::build_from_vectors(&shapes, ModeChoice::Variance(1.5))
                .unwrap_err()
                .to_string(),
            "explained-variance fraction 1.5 is outside (0, 1]"
        );
        assert_eq!(
            PointDistributionModel::build_from_vectors(&shapes, ModeChoice::Count(13))
                .unwrap_err()
                .to_string(),
            "13 modes requested, but shapes of 6 points have only 12"
        );
    }

    #[test]
    fn fit_rejects_bad_input() {
        let m =
            PointDistributionModel::build_from_vectors(&training_vectors(1), ModeChoice::Count(3))
                .unwrap();
        let short = DVector::from_column_slice(&[0.0, 0.0, 1.0, 0.0, 0.0, 1.0]);
        assert_eq!(
            m.fit_vector(&short).unwrap_err().to_string(),
            "the shape has 3 points, expected 6"
        );
        assert_eq!(
            m.reconstruct(&[0.0; 2]).unwrap_err().to_string(),
            "2 shape parameters given, but the model has 3 modes"
        );
        assert_eq!(
            m.reconstruct(&[0.0, f64::NAN, 0.0]).unwrap_err().to_string(),
            "shape parameter 1 is not finite"
        );
    }

    #[test]
    fn from_parts_checks_invariants() {
        let m =
            PointDistributionModel::build_from_vectors(&training_vectors(2), ModeChoice::Count(3))
                .unwrap();
        let ok = PointDistributionModel::from_parts(
            m.mean().clone(),
            m.modes().clone(),
            m.eigenvalues().to_vec(),
        );
        assert_eq!(ok.as_ref(), Ok(&m));
        let err = PointDistributionModel::from_parts(
            m.mean().clone(),
            m.modes().clone(),
            m.eigenvalues()[1..].to_vec(),
        )
        .unwrap_err();
        assert_eq!(
            err.to_string(),
            "inconsistent shape model: eigenvalues has 11 values, expected 12"
        );
        let err = PointDistributionModel::from_parts(
            m.mean() * 2.0,
            m.modes().clone(),
            m.eigenvalues().to_vec(),
        )
        .unwrap_err();
        assert!(err.to_string().contains("centred with unit norm"), "{err}");
    }

    #[test]
    fn hand_checkable_case_matches_an_independent_numpy_computation() {
        // Expected numbers from a one-off numpy 2.4.6 script, an independent implementation of
        // the same conventions with closed-form 2-D rotations instead of SVD and `eigh` instead
        // of nalgebra (it converged in 6 rounds):
        //   unit = lambda s: (c := s - s.mean(0)) / np.linalg.norm(c)
        //   def rot_onto(s, t):
        //       th = np.arctan2(np.sum(s[:,0]*t[:,1] - s[:,1]*t[:,0]), np.sum(s*t))
        //       return s @ np.array([[cos(th), -sin(th)], [sin(th), cos(th)]]).T
        //   U = [unit(s) for s in X]; x0 = mean = U[0]
        //   loop: m = mean(rot_onto(u, mean) for u in U); m = rot_onto(unit(m), x0);
        //         stop when |m - mean| < 1e-10; mean = m
        //   D = columns (rot_onto(u, mean) - mean).reshape(-1)  (interleaved x, y)
        //   w = eigh(D @ D.T / n) descending; ratios = w / w.sum()
        /// The brief's agreement target; the computations agree to about 1e-15.
        const AGREEMENT: f64 = 1e-6;
        let shapes: Vec<DVector<f64>> = [
            [0.0, 0.0, 4.0, 0.0, 4.0, 3.0, 0.0, 3.0],
            [1.0, 1.0, 5.0, 2.0, 4.0, 5.0, 0.0, 4.0],
            [10.0, 10.0, 14.0, 9.0, 15.0, 13.0, 10.0, 14.0],
            [2.0, 8.0, 7.0, 8.0, 6.0, 11.0, 1.0, 10.0],
        ]
        .iter()
        .map(|s| DVector::from_column_slice(s))
        .collect();
        let expected_mean = [
            -0.3720583087306192,
            -0.26423190641071226,
            0.41282167712057716,
            -0.32020479463274787,
            0.39625600998666727,
            0.2896322683402794,
            -0.43701937837662524,
            0.2948044327031808,
        ];
        let expected_eigenvalues = [
            0.009563300395589818,
            0.0017208175573207346,
            0.0001244887026068171,
            3.2227607341327425e-05,
        ];
        let expected_ratios =
            [0.8358918743046503, 0.15041014647919196, 0.010881086094477813, 0.0028168931216799903];
        let m = PointDistributionModel::build_from_vectors(&shapes, ModeChoice::default()).unwrap();
        for (got, want) in m.mean().iter().zip(expected_mean) {
            assert!((got - want).abs() < AGREEMENT, "{got} vs {want}");
        }
        for (got, want) in m.eigenvalues().iter().zip(expected_eigenvalues) {
            assert!((got - want).abs() < AGREEMENT * want, "{got} vs {want}");
        }
        assert!(m.eigenvalues()[4..].iter().all(|&l| l < 1e-15));
        for (got, want) in m.mode_variance_ratios(4).iter().zip(expected_ratios) {
            assert!((got - want).abs() < AGREEMENT, "{got} vs {want}");
        }
        // Cumulative 0.8358918743046503, 0.9863020207838422, 0.99718310687832: 98 % needs 2 modes.
        assert!((m.explained_variance_ratio(2) - 0.9863020207838422).abs() < AGREEMENT);
        assert_eq!(m.num_modes(), 2);
    }
}
