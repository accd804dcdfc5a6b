//! The trained model: the ASM point distribution model, per-expression two-step (paper eqs. 2–3)
//! and global-linear (eq. 1) shape models, and every training subject's ASM parameters (for the
//! sample selection of eq. 5). Trained from plain data ([`TrainingSubject`]), saved as versioned
//! JSON ([`Model::save`], [`Model::load`]).
//!
//! It also maps a parameter line to landmarks in the target's image ([`shape_pair`]), with the
//! residual rule of docs/design.md "Expression shape".

use std::collections::BTreeMap;
use std::fmt;

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use crate::expression::{
    Expression, ExpressionError, ExpressionModel, GlobalLinearModel, ParamLine, TwoStepModel,
};
use crate::landmarks::{Shape, ibug68};
use crate::shape::procrustes::{
    GpaOptions, align_similarity, generalized_procrustes, normalize_onto,
};
use crate::shape::{
    Degeneracy, Fit, ModeChoice, PointDistributionModel, ShapeError, ShapeProblem, Similarity,
    check_shape, shape_to_vector, vector_to_shape,
};
mod file;
pub mod select;

pub use file::ModelFileError;
use select::{SelectError, SelectTarget, Selection, WeightedSelection};

/// The `format` field of a model file.
pub const FORMAT: &str = "facefuse-model";

/// The model file version this build writes. Version 2 added the search's profile models
/// (`search`, optional); this build also reads version 1, as a model without them.
pub const VERSION: u32 = 2;

/// The oldest model file version this build reads.
pub const OLDEST_VERSION: u32 = 1;

/// Modes listed in [`Summary::explained_variance_ratio`].
pub const SUMMARY_MODES: usize = 20;

/// One training subject: a neutral shape and any of the seven expressions, in the canonical frame
/// (docs/design.md pixel convention).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrainingSubject {
    /// Unique id (used to keep a target out of its own sample selection).
    pub id: String,
    /// Neutral landmarks.
    pub neutral: Shape,
    /// Landmarks at full intensity (φ = 1), per expression.
    pub expressions: BTreeMap<Expression, Shape>,
}

/// Options of [`Model::train`].
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TrainOptions {
    /// ASM modes to keep (default: explain 98 % of the variance).
    pub modes: ModeChoice,
}

/// Which image of a subject a shape belongs to (for error messages).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ImageKind {
    /// The neutral face.
    Neutral,
    /// An expression.
    Expression(Expression),
}

impl fmt::Display for ImageKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ImageKind::Neutral => f.write_str("neutral"),
            ImageKind::Expression(e) => write!(f, "{e}"),
        }
    }
}

/// A training subject's ASM parameters ([`Fit::params`] of each of its shapes).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SubjectParams {
    /// The subject's id.
    pub id: String,
    /// c_in: parameters of the neutral shape.
    pub neutral: Vec<f64>,
    /// c_ie: parameters of each expression shape it has.
    pub expressions: BTreeMap<Expression, Vec<f64>>,
}

/// The two shape models of one expression.
#[derive(Clone, Debug, PartialEq)]
pub struct ExpressionModels {
    /// Paper eqs. (2)–(3), the default.
    pub two_step: TwoStepModel,
    /// Paper eq. (1), the baseline.
    pub global_linear: GlobalLinearModel,
}

/// Which expression shape model drives the synthesis.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ExpressionMethod {
    /// The paper's two-step model (eqs. 2–3).
    #[default]
    TwoStep,
    /// Abboud's global linear model (eq. 1), the paper's foil.
    GlobalLinear,
}

/// How the target's own shape detail is treated (docs/design.md "Expression shape").
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ResidualRule {
    /// S(φ) = S_target + [S_model(φ) − S_model(0)]: the target keeps its exact landmarks at φ = 0,
    /// so the first frame is the input photo.
    #[default]
    Keep,
    /// S(φ) = S_model(φ), as the paper renders it: the target's shape detail outside the kept
    /// modes is dropped, even at φ = 0.
    Drop,
}

/// Landmarks at φ = 0 and φ = 1 in the target's image pixels; S(φ) is affine in φ, so a renderer
/// lerps between them.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ShapePair {
    /// S(0).
    pub s0: Shape,
    /// S(1).
    pub s1: Shape,
}

impl ShapePair {
    /// S(φ) = S(0) + φ·(S(1) − S(0)).
    pub fn at(&self, phi: f32) -> Shape {
        Shape::new(
            self.s0.points.iter().zip(&self.s1.points).map(|(a, b)| a.lerp(*b, phi)).collect(),
        )
    }
}

/// Maps a parameter line to landmarks in the target's image: S_model(φ) = pose(x̄ + P·c(φ)), then
/// the residual rule (docs/design.md): with [`ResidualRule::Keep`], S(0) is `target` bit for bit and
/// S(1) = S_target + S_model(1) − S_model(0) (computed in f64); with [`ResidualRule::Drop`],
/// S(φ) = S_model(φ).
pub fn shape_pair(
    pdm: &PointDistributionModel,
    line: &ParamLine,
    target: &Shape,
    pose: &Similarity,
    rule: ResidualRule,
) -> Result<ShapePair, ShapeError> {
    let m0 = pdm.to_image_vector(&line.at(0.0), pose)?;
    let m1 = pdm.to_image_vector(&line.at(1.0), pose)?;
    match rule {
        ResidualRule::Drop => Ok(ShapePair {
            s0: crate::shape::vector_to_shape(&m0),
            s1: crate::shape::vector_to_shape(&m1),
        }),
        ResidualRule::Keep => {
            if target.num_points() != pdm.num_points() {
                return Err(ShapeError::Invalid(ShapeProblem::PointCount {
                    got: target.num_points(),
                    expected: pdm.num_points(),
                }));
            }
            let s1 = shape_to_vector(target) + (m1 - m0);
            Ok(ShapePair { s0: target.clone(), s1: crate::shape::vector_to_shape(&s1) })
        }
    }
}

/// Errors of training and using a [`Model`].
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ModelError {
    /// The training set is empty.
    #[error("no training subjects")]
    NoSubjects,
    /// No expression has enough subjects for its model.
    #[error("no expression can be trained: {reasons}")]
    NoExpression {
        /// Each expression's shortfall.
        reasons: String,
    },
    /// A subject id is empty.
    #[error("training subject {index} has an empty id")]
    EmptyId {
        /// Position in the training set.
        index: usize,
    },
    /// Two subjects share an id.
    #[error("training subject id '{id}' appears more than once")]
    DuplicateSubject {
        /// The id.
        id: String,
    },
    /// A shape's point count differs from the first subject's neutral shape.
    #[error(
        "subject '{subject}' {image} shape has {got} points, but the first subject's neutral shape has {expected}"
    )]
    MixedPointCounts {
        /// The subject.
        subject: String,
        /// Which of its images.
        image: ImageKind,
        /// Its point count.
        got: usize,
        /// The first neutral shape's.
        expected: usize,
    },
    /// A coordinate is NaN or infinite.
    #[error("subject '{subject}' {image} shape has a non-finite coordinate at point {point}")]
    NonFinite {
        /// The subject.
        subject: String,
        /// Which of its images.
        image: ImageKind,
        /// The point.
        point: usize,
    },
    /// A shape cannot be aligned.
    #[error("subject '{subject}' {image} shape is degenerate: {reason}")]
    DegenerateShape {
        /// The subject.
        subject: String,
        /// Which of its images.
        image: ImageKind,
        /// Why.
        reason: Degeneracy,
    },
    /// No training subject had this expression.
    #[error("the model has no {expression} expression (no training subject had one)")]
    NotTrained {
        /// The expression asked for.
        expression: Expression,
    },
    /// From the shape model (fitting a target, …).
    #[error(transparent)]
    Shape(#[from] ShapeError),
    /// From an expression model (too few subjects, …).
    #[error(transparent)]
    Expression(#[from] ExpressionError),
    /// From sample selection.
    #[error(transparent)]
    Select(#[from] SelectError),
}

/// What `facefuse inspect model.json --json` prints.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Summary {
    /// [`FORMAT`].
    pub format: &'static str,
    /// [`VERSION`].
    pub version: u32,
    /// Landmarks per shape.
    pub num_points: usize,
    /// ASM modes kept.
    pub num_modes: usize,
    /// Training subjects.
    pub num_subjects: usize,
    /// λ_j / Σλ for the first [`SUMMARY_MODES`] modes of the full PCA, whatever the number kept.
    pub explained_variance_ratio: Vec<f64>,
    /// Fraction of the variance explained by the modes kept.
    pub explained_variance_kept: f64,
    /// The GPA mean shape as `[x, y]` points (centred, unit norm).
    pub mean_shape: Vec<[f64; 2]>,
    /// The expressions modelled, in canonical order, with their training subjects.
    pub expressions: Vec<ExpressionSummary>,
}

/// One expression in a [`Summary`].
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ExpressionSummary {
    /// The expression.
    pub expression: Expression,
    /// Training subjects with both a neutral and this expression's shape.
    pub num_subjects: usize,
}

/// The trained model.
#[derive(Clone, Debug, PartialEq)]
pub struct Model {
    pdm: PointDistributionModel,
    expressions: BTreeMap<Expression, ExpressionModels>,
    subjects: Vec<SubjectParams>,
    search: Option<crate::search::SearchModel>,
}

/// An expression shape moved onto its neutral face by the similarity that best aligns the
/// points an expression barely moves ([`ibug68::STABLE`]); shapes of another scheme are taken as
/// they are (same head pose as the neutral image).
fn expression_onto_neutral(
    expression: &Shape,
    neutral: &Shape,
) -> Result<DVector<f64>, ShapeError> {
    let v = shape_to_vector(expression);
    if expression.num_points() != ibug68::NUM_POINTS || neutral.num_points() != ibug68::NUM_POINTS {
        return Ok(v);
    }
    let stable = |s: &Shape| {
        DVector::from_iterator(
            2 * ibug68::STABLE.len(),
            ibug68::STABLE.iter().flat_map(|&i| [s.points[i].x as f64, s.points[i].y as f64]),
        )
    };
    let neutral_from_expression = align_similarity(&stable(expression), &stable(neutral))?;
    Ok(neutral_from_expression.apply_vector(&v))
}

impl Model {
    /// Trains the model. The ASM is built from *every* shape, neutral and expressive (as the
    /// paper's 517 images): GPA over the neutral faces, each expression shape registered onto its
    /// neutral (by [`ibug68::STABLE`] for 68-point faces; other schemes are taken as registered
    /// already) and seen through the neutral's frame; each subject's shapes are fitted to it; then, for each expression
    /// that any subject has, the two-step (eq. 3) and global-linear (eq. 1) models are learnt
    /// from the subjects that have it. An expression fewer than 3 subjects have is left out with a
    /// warning naming it; only when that leaves none is training an error, naming each.
    pub fn train(
        subjects: &[TrainingSubject],
        options: &TrainOptions,
    ) -> Result<Model, ModelError> {
        let first = subjects.first().ok_or(ModelError::NoSubjects)?;
        let expected = first.neutral.num_points();
        let mut seen = std::collections::BTreeSet::new();
        for (index, s) in subjects.iter().enumerate() {
            if s.id.is_empty() {
                return Err(ModelError::EmptyId { index });
            }
            if !seen.insert(s.id.as_str()) {
                return Err(ModelError::DuplicateSubject { id: s.id.clone() });
            }
            let images = std::iter::once((ImageKind::Neutral, &s.neutral))
                .chain(s.expressions.iter().map(|(e, sh)| (ImageKind::Expression(*e), sh)));
            for (image, shape) in images {
                check_training_shape(&s.id, image, shape, expected)?;
            }
        }
        // GPA over the neutral faces fixes each person's frame. An expression shape is first put
        // onto its neutral face by the points an expression barely moves (head motion between
        // the two images goes, the expression stays), then seen through the neutral's frame —
        // as the paper's images are normalized by the eye centres. Aligning it by its own
        // Procrustes pose instead would scale and shift away much of what it does (a dropped
        // jaw makes the shape larger and moves its centroid down), and that part could then
        // never be synthesized.
        let neutrals: Vec<DVector<f64>> =
            subjects.iter().map(|s| shape_to_vector(&s.neutral)).collect();
        let gpa = generalized_procrustes(&neutrals, &GpaOptions::default())?;
        let mut aligned = Vec::new();
        let mut frames = Vec::with_capacity(subjects.len());
        for (s, neutral) in subjects.iter().zip(&neutrals) {
            let (x, model_from_image) = normalize_onto(neutral, &gpa.mean)?;
            aligned.push(x);
            for shape in s.expressions.values() {
                let onto_neutral = expression_onto_neutral(shape, &s.neutral)?;
                aligned.push(model_from_image.apply_vector(&onto_neutral));
            }
            frames.push(model_from_image);
        }
        let pdm = PointDistributionModel::from_aligned(gpa.mean, &aligned, options.modes)?;
        let mut fitted = Vec::with_capacity(subjects.len());
        for (s, model_from_image) in subjects.iter().zip(&frames) {
            let neutral = pdm.fit(&s.neutral)?;
            let mut expressions = BTreeMap::new();
            for (e, shape) in &s.expressions {
                let onto_neutral = expression_onto_neutral(shape, &s.neutral)?;
                let params = pdm
                    .fit_with_pose(&vector_to_shape(&onto_neutral), &model_from_image.inverse())?;
                expressions.insert(*e, params);
            }
            fitted.push(SubjectParams { id: s.id.clone(), neutral: neutral.params, expressions });
        }
        // Every expression the data holds, contempt included (a CK+ import has it); one held by
        // too few subjects for its model is left out with a warning, and training fails only
        // when no expression can be trained.
        let mut expressions = BTreeMap::new();
        let mut left_out = Vec::new();
        for e in Expression::EVERY {
            let pairs: Vec<(&[f64], &[f64])> = fitted
                .iter()
                .filter_map(|s| s.expressions.get(&e).map(|c| (s.neutral.as_slice(), c.as_slice())))
                .collect();
            if pairs.is_empty() {
                log::info!("no training subject has {e}; the model will not synthesize it");
                continue;
            }
            let two_step = match TwoStepModel::fit(e, &pairs) {
                Err(too_few @ ExpressionError::TooFewSubjects { .. }) => {
                    log::warn!("left out of the model: {too_few}");
                    left_out.push(too_few.to_string());
                    continue;
                }
                fitted => fitted?,
            };
            let models =
                ExpressionModels { two_step, global_linear: GlobalLinearModel::fit(e, &pairs)? };
            expressions.insert(e, models);
        }
        if expressions.is_empty() && !left_out.is_empty() {
            return Err(ModelError::NoExpression { reasons: left_out.join("; ") });
        }
        log::info!(
            "trained on {} subjects ({} shapes): {} points, {} modes ({:.1} % of the variance)",
            subjects.len(),
            aligned.len(),
            pdm.num_points(),
            pdm.num_modes(),
            100.0 * pdm.explained_variance_ratio(pdm.num_modes())
        );
        Ok(Model { pdm, expressions, subjects: fitted, search: None })
    }

    /// The ASM point distribution model.
    pub fn shape_model(&self) -> &PointDistributionModel {
        &self.pdm
    }

    /// The profile models for finding landmarks in a photo (`None`: trained without images, or
    /// read from a version 1 file).
    pub fn search_model(&self) -> Option<&crate::search::SearchModel> {
        self.search.as_ref()
    }

    /// The model with `search` as its profile models for finding landmarks.
    pub fn with_search(self, search: crate::search::SearchModel) -> Model {
        Model { search: Some(search), ..self }
    }

    /// Every training subject's parameters, in training order.
    pub fn subjects(&self) -> &[SubjectParams] {
        &self.subjects
    }

    /// The training subject with this id and its index.
    pub fn subject(&self, id: &str) -> Option<(usize, &SubjectParams)> {
        self.subjects.iter().enumerate().find(|(_, s)| s.id == id)
    }

    /// The expressions modelled, in canonical order.
    pub fn expressions(&self) -> Vec<Expression> {
        self.expressions.keys().copied().collect()
    }

    /// The two models of an expression.
    pub fn expression_models(
        &self,
        expression: Expression,
    ) -> Result<&ExpressionModels, ModelError> {
        self.expressions.get(&expression).ok_or(ModelError::NotTrained { expression })
    }

    /// Fits a target's neutral landmarks to the ASM ([`PointDistributionModel::fit`]).
    pub fn fit(&self, shape: &Shape) -> Result<Fit, ModelError> {
        Ok(self.pdm.fit(shape)?)
    }

    /// The parameter line c(φ) of a target with neutral parameters `c_in` (eq. 2 or eq. 1).
    pub fn line(
        &self,
        expression: Expression,
        method: ExpressionMethod,
        c_in: &[f64],
    ) -> Result<ParamLine, ModelError> {
        let models = self.expression_models(expression)?;
        Ok(match method {
            ExpressionMethod::TwoStep => models.two_step.line(c_in)?,
            ExpressionMethod::GlobalLinear => models.global_linear.line(c_in)?,
        })
    }

    /// S(0) and S(1) for a target's neutral landmarks (its own image pixels): fit, line, then
    /// [`shape_pair`] with the residual rule.
    pub fn shape_pair(
        &self,
        target: &Shape,
        expression: Expression,
        method: ExpressionMethod,
        rule: ResidualRule,
    ) -> Result<ShapePair, ModelError> {
        let fit = self.fit(target)?;
        let line = self.line(expression, method, &fit.params)?;
        Ok(shape_pair(&self.pdm, &line, target, &fit.pose, rule)?)
    }

    /// The expression a face's pair of shapes shows (its neutral and its expression landmarks:
    /// an explicit sample pair): the model's expression whose mean parameter displacement
    /// (eq. 1's ᾱ_e1) points most nearly the way the pair's displacement does, with the cosine
    /// of the angle between them. `None` when the two shapes fit to the same parameters.
    pub fn recognize(
        &self,
        neutral: &Shape,
        expression: &Shape,
    ) -> Result<Option<(Expression, f64)>, ModelError> {
        let (n, e) = (self.fit(neutral)?.params, self.fit(expression)?.params);
        let delta: Vec<f64> = e.iter().zip(&n).map(|(a, b)| a - b).collect();
        let norm = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
        let length = norm(&delta);
        // Also NaN: parameters of a shape that did not fit.
        if length.is_nan() || length <= 1e-9 {
            return Ok(None);
        }
        let cosine = |d: &[f64]| {
            let dot: f64 = d.iter().zip(&delta).map(|(a, b)| a * b).sum();
            dot / (norm(d) * length).max(f64::MIN_POSITIVE)
        };
        Ok(self
            .expressions
            .iter()
            .map(|(x, m)| (*x, cosine(m.global_linear.displacement())))
            .max_by(|a, b| a.1.total_cmp(&b.1)))
    }

    /// Paper eq. (5): the training sample nearest to the target in neutral ASM parameters.
    pub fn select_sample(
        &self,
        expression: Expression,
        target: &SelectTarget<'_>,
    ) -> Result<Selection, ModelError> {
        Ok(select::nearest(&self.subjects, expression, target)?)
    }

    /// Paper eq. (5) distance d = ‖c_target − c_i‖ of training subject `id` to a target of
    /// neutral parameters `params`; `None` when `id` is not a training subject.
    pub fn sample_distance(&self, params: &[f64], id: &str) -> Option<f64> {
        self.subject(id).map(|(_, s)| select::distance(params, &s.neutral))
    }

    /// The `k` nearest samples with blending weights ([`select::k_nearest`]).
    pub fn select_samples(
        &self,
        expression: Expression,
        target: &SelectTarget<'_>,
        k: usize,
    ) -> Result<Vec<WeightedSelection>, ModelError> {
        Ok(select::k_nearest(&self.subjects, expression, target, k)?)
    }

    /// The summary printed by `facefuse inspect`.
    pub fn summary(&self) -> Summary {
        Summary {
            format: FORMAT,
            version: VERSION,
            num_points: self.pdm.num_points(),
            num_modes: self.pdm.num_modes(),
            num_subjects: self.subjects.len(),
            explained_variance_ratio: self.pdm.mode_variance_ratios(SUMMARY_MODES),
            explained_variance_kept: self.pdm.explained_variance_ratio(self.pdm.num_modes()),
            mean_shape: self.pdm.mean_points(),
            expressions: self
                .expressions
                .iter()
                .map(|(e, m)| ExpressionSummary {
                    expression: *e,
                    num_subjects: m.two_step.num_subjects(),
                })
                .collect(),
        }
    }
}

fn check_training_shape(
    subject: &str,
    image: ImageKind,
    shape: &Shape,
    expected: usize,
) -> Result<(), ModelError> {
    let subject = subject.to_string();
    match check_shape(shape, Some(expected)) {
        Ok(()) => Ok(()),
        Err(ShapeProblem::PointCount { got, expected }) => {
            Err(ModelError::MixedPointCounts { subject, image, got, expected })
        }
        Err(ShapeProblem::NonFinite { point }) => {
            Err(ModelError::NonFinite { subject, image, point })
        }
        Err(ShapeProblem::Degenerate(reason)) => {
            Err(ModelError::DegenerateShape { subject, image, reason })
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::shape::procrustes::tests::{Lcg, random_similarity};
    use glam::Vec2;

    const NUM_POINTS: usize = 8;

    /// A base face-like octagon.
    const BASE: [[f64; 2]; NUM_POINTS] = [
        [0.0, 0.0],
        [3.0, -1.0],
        [6.0, 0.0],
        [7.0, 3.0],
        [6.0, 6.0],
        [3.0, 7.5],
        [0.0, 6.0],
        [-1.0, 3.0],
    ];

    /// Subjects with person-specific shape (3 random directions) and, per expression, a
    /// displacement that depends on the face (so the two-step model has something to learn), each
    /// shape in its own random pose.
    fn training_set(
        num_subjects: usize,
        expressions: &[Expression],
        seed: u64,
    ) -> Vec<TrainingSubject> {
        let mut rng = Lcg(seed);
        let dirs: Vec<[[f64; 2]; NUM_POINTS]> = (0..5)
            .map(|_| std::array::from_fn(|_| [rng.range(-1.0, 1.0), rng.range(-1.0, 1.0)]))
            .collect();
        let to_shape = |pts: &[[f64; 2]; NUM_POINTS], rng: &mut Lcg| {
            let pose = Similarity { scale: rng.range(10.0, 30.0), ..random_similarity(rng) };
            Shape::new(
                pts.iter()
                    .map(|&p| {
                        let [x, y] = pose.apply_point(p);
                        Vec2::new(x as f32, y as f32)
                    })
                    .collect(),
            )
        };
        (0..num_subjects)
            .map(|i| {
                let a: [f64; 3] = std::array::from_fn(|_| rng.range(-0.5, 0.5));
                let face: [[f64; 2]; NUM_POINTS] = std::array::from_fn(|j| {
                    let mut p = BASE[j];
                    for (d, ak) in dirs.iter().zip(a) {
                        p[0] += ak * d[j][0];
                        p[1] += ak * d[j][1];
                    }
                    p
                });
                let neutral = to_shape(&face, &mut rng);
                let expressions = expressions
                    .iter()
                    .enumerate()
                    .map(|(n, &e)| {
                        let d = &dirs[3 + n % 2];
                        let amount = 0.6 + a[0] + a[1] * a[1];
                        let pts = std::array::from_fn(|j| {
                            [face[j][0] + amount * d[j][0], face[j][1] + amount * d[j][1]]
                        });
                        (e, to_shape(&pts, &mut rng))
                    })
                    .collect();
                TrainingSubject { id: format!("s{i:02}"), neutral, expressions }
            })
            .collect()
    }

    fn model() -> Model {
        let set = training_set(10, &[Expression::Happy, Expression::Surprise], 42);
        Model::train(&set, &TrainOptions::default()).unwrap()
    }

    #[test]
    fn trains_all_parts_with_consistent_sizes() {
        let m = model();
        let t = m.shape_model().num_modes();
        assert!((1..=2 * NUM_POINTS).contains(&t));
        assert_eq!(m.expressions(), [Expression::Happy, Expression::Surprise]);
        assert_eq!(m.subjects().len(), 10);
        assert!(m.subjects().iter().all(|s| s.neutral.len() == t && s.expressions.len() == 2));
        let summary = m.summary();
        assert_eq!(summary.num_points, NUM_POINTS);
        assert_eq!(summary.explained_variance_ratio.len(), 2 * NUM_POINTS);
        let mean_norm: f64 = summary.mean_shape.iter().map(|[x, y]| x * x + y * y).sum();
        assert!((mean_norm - 1.0).abs() < 1e-12);
        assert_eq!(summary.expressions[1].num_subjects, 10);
        let json = serde_json::to_value(&summary).unwrap();
        assert_eq!(json["expressions"][0]["expression"], "happy");
        assert_eq!(json["num_modes"], t);
    }

    #[test]
    fn training_is_invariant_to_the_pose_of_every_subject() {
        /// Landmarks are f32 pixels of about 100 px (relative rounding ~1e-7), amplified by the
        /// small spread of the parameters (~1e-2) and by Procrustes; 1e-5 is ample.
        const POSE_NOISE: f64 = 1e-5;
        let set = training_set(10, &[Expression::Happy], 42);
        let mut rng = Lcg(2024);
        let mut moved = set.clone();
        // One pose per subject: its images are registered to each other (as eye-normalized
        // images are); a 68-point face would also be re-registered by its stable points.
        for s in &mut moved {
            let pose = random_similarity(&mut rng);
            s.neutral = pose.apply_shape(&s.neutral);
            for shape in s.expressions.values_mut() {
                *shape = pose.apply_shape(shape);
            }
        }
        let options = TrainOptions { modes: ModeChoice::Count(4) };
        let (a, b) =
            (Model::train(&set, &options).unwrap(), Model::train(&moved, &options).unwrap());
        for (la, lb) in a.shape_model().eigenvalues().iter().zip(b.shape_model().eigenvalues()) {
            assert!((la - lb).abs() < POSE_NOISE * a.shape_model().eigenvalues()[0], "{la} {lb}");
        }
        for k in 0..4 {
            // Each mode's sign is a convention; take it from the data.
            let dot: f64 = a
                .subjects()
                .iter()
                .zip(b.subjects())
                .map(|(p, q)| p.neutral[k] * q.neutral[k])
                .sum();
            let sign = dot.signum();
            for (p, q) in a.subjects().iter().zip(b.subjects()) {
                assert!((p.neutral[k] - sign * q.neutral[k]).abs() < POSE_NOISE, "mode {k}");
                let (pe, qe) =
                    (&p.expressions[&Expression::Happy], &q.expressions[&Expression::Happy]);
                assert!((pe[k] - sign * qe[k]).abs() < POSE_NOISE, "mode {k}");
            }
        }
    }

    #[test]
    fn residual_rule_keeps_the_target_at_phi_zero() {
        let m = model();
        // A new face from outside the training set.
        let target = training_set(1, &[], 777).remove(0).neutral;
        let pair = m
            .shape_pair(&target, Expression::Happy, ExpressionMethod::TwoStep, ResidualRule::Keep)
            .unwrap();
        assert_eq!(pair.s0, target, "S(0) must be the target's landmarks bit for bit");
        let moved = pair.s0.rmse(&pair.s1).unwrap();
        assert!(moved > 0.5, "the expression moves the landmarks ({moved} px)");
        // S(1) − S(0) is the model's displacement, S_model(1) − S_model(0).
        let fit = m.fit(&target).unwrap();
        let line = m.line(Expression::Happy, ExpressionMethod::TwoStep, &fit.params).unwrap();
        let pdm = m.shape_model();
        let m0 = pdm.to_image(&line.at(0.0), &fit.pose).unwrap();
        let m1 = pdm.to_image(&line.at(1.0), &fit.pose).unwrap();
        /// f32 landmark storage of pixel coordinates of about 100 px.
        const PIXEL: f32 = 1e-4;
        for j in 0..NUM_POINTS {
            let want = target.points[j] + (m1.points[j] - m0.points[j]);
            assert!((pair.s1.points[j] - want).length() < PIXEL, "point {j}");
        }
        // Drop renders the model itself: S(0) is the model's reconstruction of the target.
        let dropped = m
            .shape_pair(&target, Expression::Happy, ExpressionMethod::TwoStep, ResidualRule::Drop)
            .unwrap();
        assert_eq!(dropped.s0, m0);
        assert_eq!(dropped.s1, m1);
        // The baseline moves it differently.
        let global = m
            .shape_pair(
                &target,
                Expression::Happy,
                ExpressionMethod::GlobalLinear,
                ResidualRule::Keep,
            )
            .unwrap();
        assert_eq!(global.s0, target);
        assert!(global.s1.rmse(&pair.s1).unwrap() > 1e-3);
        let half = pair.at(0.5);
        assert!((half.points[3] - (pair.s0.points[3] + pair.s1.points[3]) * 0.5).length() < PIXEL);
    }

    #[test]
    fn selection_through_the_model_excludes_the_target() {
        let m = model();
        let (_, me) = m.subject("s03").unwrap();
        let target = SelectTarget { id: Some("s03"), params: &me.neutral };
        let got = m.select_sample(Expression::Happy, &target).unwrap();
        assert_ne!(got.id, "s03");
        let best = m
            .subjects()
            .iter()
            .filter(|s| s.id != "s03")
            .map(|s| s.neutral.iter().zip(&me.neutral).map(|(a, b)| (a - b).powi(2)).sum::<f64>())
            .fold(f64::INFINITY, f64::min)
            .sqrt();
        assert_eq!(got.distance, best);
        assert_eq!(
            m.select_sample(Expression::Fear, &target).unwrap_err().to_string(),
            "no training subject other than the target 's03' has both neutral and fear shapes"
        );
        assert_eq!(
            m.line(Expression::Fear, ExpressionMethod::TwoStep, &me.neutral)
                .unwrap_err()
                .to_string(),
            "the model has no fear expression (no training subject had one)"
        );
    }

    #[test]
    fn training_errors_name_the_culprit() {
        let base = training_set(4, &[Expression::Happy], 5);
        let train =
            |set: &[TrainingSubject]| Model::train(set, &TrainOptions::default()).unwrap_err();

        // An expression too few subjects have is left out; the others are trained.
        let mut set = base.clone();
        let n = set[2].neutral.clone();
        set[2].expressions.insert(Expression::Anger, n);
        let n = set[3].neutral.clone();
        set[3].expressions.insert(Expression::Anger, n);
        let model = Model::train(&set, &TrainOptions::default()).unwrap();
        assert_eq!(model.expressions(), [Expression::Happy]);
        // Only when no expression can be trained is it an error, naming each.
        let few = training_set(2, &[Expression::Happy, Expression::Fear], 5);
        assert_eq!(
            train(&few).to_string(),
            "no expression can be trained: fear: 2 training subjects have both neutral and fear \
             shapes; at least 3 are needed; happy: 2 training subjects have both neutral and happy \
             shapes; at least 3 are needed"
        );

        let mut set = base.clone();
        set[1].expressions.get_mut(&Expression::Happy).unwrap().points.pop();
        assert_eq!(
            train(&set).to_string(),
            "subject 's01' happy shape has 7 points, but the first subject's neutral shape has 8"
        );

        let mut set = base.clone();
        set[2].neutral.points[5].y = f32::NAN;
        assert_eq!(
            train(&set).to_string(),
            "subject 's02' neutral shape has a non-finite coordinate at point 5"
        );

        let mut set = base.clone();
        let p = set[3].neutral.points[0];
        set[3].expressions.get_mut(&Expression::Happy).unwrap().points.fill(p);
        assert_eq!(
            train(&set).to_string(),
            "subject 's03' happy shape is degenerate: all its points coincide"
        );

        let mut set = base.clone();
        for (j, q) in set[0].neutral.points.iter_mut().enumerate() {
            *q = Vec2::new(j as f32, 2.0 * j as f32 + 1.0);
        }
        let err = train(&set);
        assert!(matches!(
            &err,
            ModelError::DegenerateShape {
                subject,
                image: ImageKind::Neutral,
                reason: Degeneracy::Collinear { .. }
            } if subject == "s00"
        ));

        let mut set = base.clone();
        set[3].id = "s01".into();
        assert_eq!(train(&set).to_string(), "training subject id 's01' appears more than once");
        assert_eq!(train(&[]), ModelError::NoSubjects);
    }

    #[test]
    fn save_load_round_trips_bit_exactly() {
        let m = model();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("model.json");
        m.save(&path).unwrap();
        let back = Model::load(&path).unwrap();
        assert_eq!(back, m);
        // Same bits: re-encoding gives the same text (shortest round-trip output is injective).
        let text = std::fs::read_to_string(&path).unwrap();
        assert_eq!(back.to_json_string().unwrap(), text);
        for (a, b) in m.shape_model().modes().iter().zip(back.shape_model().modes().iter()) {
            assert_eq!(a.to_bits(), b.to_bits());
        }
        // Overwriting is atomic and leaves no temporary file behind.
        back.save(&path).unwrap();
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let mode = std::fs::metadata(&path).unwrap().permissions().mode();
            // rw-r--r--, what a plain `File::create` gives under the usual umask 022.
            assert_eq!(mode & 0o777, 0o644);
        }
    }

    #[test]
    fn f64_survives_json_bit_for_bit() {
        // 9.008966719419209e-5 is one of the values serde_json 1.0.157's default (fast, inexact)
        // parser reads one ULP off; the `float_roundtrip` feature makes it exact. A scratch run
        // found 347 252 of 2 000 000 random f64 off by default, none with the feature.
        let mut rng = Lcg(1234);
        let mut values = vec![9.008966719419209e-5, 3.6587992443022757e-4, -0.0, 1e-300, f64::MAX];
        values.extend(
            (0..20_000).map(|_| rng.range(-1.0, 1.0) * 10f64.powi((rng.next() * 20.0) as i32 - 10)),
        );
        let text = serde_json::to_string(&values).unwrap();
        let back: Vec<f64> = serde_json::from_str(&text).unwrap();
        for (a, b) in values.iter().zip(&back) {
            assert_eq!(a.to_bits(), b.to_bits(), "{a:e} came back as {b:e}");
        }
    }

    #[test]
    fn bad_files_are_refused_with_a_clear_message() {
        let text = model().to_json_string().unwrap();
        let load = |t: &str| Model::from_json_str(t).unwrap_err().to_string();
        let edit = |f: &dyn Fn(&mut serde_json::Value)| {
            let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
            f(&mut v);
            load(&v.to_string())
        };

        assert_eq!(
            edit(&|v| v["version"] = 3.into()),
            "model file version 3 is not supported; this build reads versions 1 to 2"
        );
        // A version 1 file (no profiles) reads as a model without them.
        let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
        v["version"] = 1.into();
        let old = Model::from_json_str(&v.to_string()).unwrap();
        assert_eq!(old.search_model(), None);
        assert_eq!(old.shape_model(), model().shape_model());
        assert_eq!(
            edit(&|v| v["format"] = "something-else".into()),
            "not a facefuse model file: format is \"something-else\", expected \"facefuse-model\""
        );
        assert!(load(&text[..text.len() / 2]).starts_with("model file is truncated"));
        assert!(load("").starts_with("model file is truncated"));
        let corrupt = text.replacen("\"mean\": [", "\"mean\": [#", 1);
        assert!(
            load(&corrupt).starts_with("model file is not valid JSON at line"),
            "{}",
            load(&corrupt)
        );
        assert!(
            edit(&|v| v.as_object_mut().unwrap().remove("subjects").map(drop).unwrap_or(()))
                .starts_with("model file has an unexpected structure: missing field `subjects`")
        );
        assert_eq!(
            edit(&|v| {
                v["subjects"][1]["neutral"].as_array_mut().unwrap().pop();
            }),
            format!(
                "model file is inconsistent: subjects[1].neutral ('s01') has {} values, expected {}",
                model().shape_model().num_modes() - 1,
                model().shape_model().num_modes()
            )
        );
        assert_eq!(
            edit(&|v| {
                v["shape_model"]["modes"][0].as_array_mut().unwrap().pop();
            }),
            "model file is inconsistent: shape_model.modes[0] has 15 values, expected 16"
        );
        assert_eq!(
            edit(&|v| {
                v["shape_model"]["eigenvalues"].as_array_mut().unwrap().push(0.0.into());
            }),
            "model file is inconsistent: shape_model.eigenvalues has 17 values, expected 16"
        );
        assert_eq!(
            edit(&|v| v["num_points"] = 9.into()),
            "model file is inconsistent: shape_model.mean has 16 values, expected 18"
        );
        assert_eq!(
            edit(&|v| v["num_points"] = u64::MAX.into()),
            "model file is inconsistent: num_points 18446744073709551615 is absurd"
        );
        assert!(
            edit(&|v| v["expressions"]["happy"]["num_subjects"] = 4.into())
                .contains("expressions.happy.num_subjects is 4, but 10 subjects")
        );
        assert!(
            edit(&|v| v["shape_model"]["modes"][0][0] = 5.0.into()).contains("not orthonormal")
        );
        let missing = std::path::Path::new("/nonexistent/facefuse/model.json");
        assert!(
            Model::load(missing)
                .unwrap_err()
                .to_string()
                .starts_with("cannot read model file /nonexistent/facefuse/model.json:")
        );
    }
}
