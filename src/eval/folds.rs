//! The folds of the cross-validation and what one fold's workers share: subjects dealt into
//! folds, the shape and appearance models trained on a fold's training subjects only, and the
//! plans built with them (and with samples of those subjects only) for its held-out subjects.

use std::collections::HashMap;
use std::sync::{Arc, Mutex};

use image::RgbaImage;
use serde::Serialize;

use super::{EvalError, EvalOptions, Faces};
use crate::aam::{AppearanceModel, TrainingFace, TrainingSubject};
use crate::dataset::Dataset;
use crate::expression::Expression;
use crate::landmarks::ibug68;
use crate::model::{Model, TrainOptions};
use crate::plan::{self, Method, PlanError, PlanInfo, PlanOptions, Sample, SynthesisPlan, Target};
use crate::texture::prefilter::gaussian_blur;

/// One fold: who is held out and who trains.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Fold {
    /// Fold index.
    pub index: usize,
    /// Held-out subject ids.
    pub held_out: Vec<String>,
    /// Training subject ids.
    pub training: Vec<String>,
}

/// Deals subjects into `k` folds, subject i into fold i mod k.
pub fn make_folds(ids: &[String], k: usize) -> Result<Vec<Fold>, EvalError> {
    if k < 2 || k > ids.len() {
        return Err(EvalError::Folds { folds: k, subjects: ids.len() });
    }
    Ok((0..k)
        .map(|f| Fold {
            index: f,
            held_out: ids
                .iter()
                .enumerate()
                .filter(|(i, _)| i % k == f)
                .map(|(_, s)| s.clone())
                .collect(),
            training: ids
                .iter()
                .enumerate()
                .filter(|(i, _)| i % k != f)
                .map(|(_, s)| s.clone())
                .collect(),
        })
        .collect())
}

/// The prefilter σ of the evaluation's samples is rounded to this, pixels ([`FoldCtx::plan`]),
/// so that blurred samples can be shared between targets of about the same face size.
const SIGMA_STEP: f32 = 0.01;
/// Prefiltered sample images by (subject index, expression or neutral, σ in [`SIGMA_STEP`]s).
type BlurCache = Mutex<HashMap<(usize, Option<Expression>, u32), Arc<RgbaImage>>>;

/// What a fold's workers share.
pub(super) struct FoldCtx<'a> {
    /// The fold's index.
    pub(super) fold: usize,
    /// The whole dataset (held-out subjects included: they are the targets).
    pub(super) dataset: &'a Dataset,
    /// Every subject's images, by subject index.
    pub(super) faces: &'a [Faces],
    /// Subject index by id.
    index: &'a HashMap<String, usize>,
    /// The shape model, trained on the fold's training subjects.
    pub(super) model: Model,
    /// The appearance model of the aam method, trained on the same subjects' images.
    aam: AppearanceModel,
    /// The fold's blurred samples. Samples are training subjects, so the cache lives and dies
    /// with its fold.
    blurred: BlurCache,
    /// What to evaluate.
    pub(super) options: &'a EvalOptions,
}

impl<'a> FoldCtx<'a> {
    /// Trains the fold's shape model on its training subjects and its appearance model on their
    /// images.
    pub(super) fn train(
        fold: &Fold,
        dataset: &'a Dataset,
        faces: &'a [Faces],
        index: &'a HashMap<String, usize>,
        options: &'a EvalOptions,
    ) -> Result<FoldCtx<'a>, EvalError> {
        let training: Vec<_> = dataset
            .training_subjects()
            .into_iter()
            .filter(|s| fold.training.contains(&s.id))
            .collect();
        let model = Model::train(&training, &TrainOptions::default())
            .map_err(|source| EvalError::Model { fold: fold.index, source })?;
        let aam_subjects = aam_training(fold, dataset, faces, index);
        let aam = AppearanceModel::train(&model, &aam_subjects, &options.aam)
            .map_err(|source| EvalError::Aam { fold: fold.index, source })?;
        Ok(FoldCtx {
            fold: fold.index,
            dataset,
            faces,
            index,
            model,
            aam,
            blurred: Mutex::new(HashMap::new()),
            options,
        })
    }

    /// The plan of a method with sample `sample_id` (ignored by aam) and prefilter σ.
    ///
    /// The sample's neutral and `e` images are prefiltered here, not by the plan (which gets
    /// σ = 0), by σ scaled by the sample-to-target face size, as plan::build does, and rounded to
    /// [`SIGMA_STEP`] pixels. The rounding lets targets of about the same face size share one
    /// blurred copy, and keeps the result independent of which target asked first.
    pub(super) fn plan(
        &self,
        target: &Target,
        e: Expression,
        method: Method,
        sample_id: &str,
        sigma: f32,
    ) -> Result<(SynthesisPlan, PlanInfo), PlanError> {
        let options = PlanOptions::new(method, e);
        if method == Method::Aam {
            return crate::aam::build_plan(&self.model, &self.aam, target, &options);
        }
        let missing = |problem: &str| PlanError::Sample {
            id: sample_id.to_string(),
            problem: problem.into(),
        };
        let &i = self.index.get(sample_id).ok_or_else(|| missing("not in the dataset"))?;
        let s = &self.dataset.subjects[i];
        let scale = ibug68::inter_ocular(&s.neutral.landmarks).unwrap_or(1.0)
            / ibug68::inter_ocular(&target.landmarks).unwrap_or(1.0).max(1e-3);
        let face =
            s.expressions.get(&e).ok_or_else(|| missing("has no image of the expression"))?;
        let steps = (sigma * scale / SIGMA_STEP).round() as u32;
        let sigma = steps as f32 * SIGMA_STEP;
        let key = |x: Option<Expression>| (i, x, steps);
        let blurred = |x: Option<Expression>, img: &RgbaImage| -> Arc<RgbaImage> {
            if let Ok(cache) = self.blurred.lock()
                && let Some(b) = cache.get(&key(x))
            {
                return b.clone();
            }
            let b = Arc::new(gaussian_blur(img, sigma));
            if let Ok(mut cache) = self.blurred.lock() {
                cache.insert(key(x), b.clone());
            }
            b
        };
        let peak =
            self.faces[i].peaks.get(&e).ok_or_else(|| missing("has no image of the expression"))?;
        let sample = Sample {
            id: sample_id.to_string(),
            neutral: (*blurred(None, &self.faces[i].neutral)).clone(),
            neutral_landmarks: s.neutral.landmarks.clone(),
            expression: (*blurred(Some(e), peak)).clone(),
            expression_landmarks: face.landmarks.clone(),
        };
        plan::build_with_sample(
            Some(&self.model),
            target,
            &sample,
            &PlanOptions { sigma: 0.0, ..options },
        )
    }
}

/// The appearance model's training set: a fold's training subjects with their loaded images.
fn aam_training<'a>(
    fold: &'a Fold,
    dataset: &'a Dataset,
    faces: &'a [Faces],
    index: &HashMap<String, usize>,
) -> Vec<TrainingSubject<'a>> {
    fold.training
        .iter()
        .filter_map(|id| {
            let i = *index.get(id)?;
            let s = &dataset.subjects[i];
            Some(TrainingSubject {
                id,
                neutral: TrainingFace { image: &faces[i].neutral, landmarks: &s.neutral.landmarks },
                expressions: s
                    .expressions
                    .iter()
                    .filter_map(|(e, f)| {
                        Some((
                            *e,
                            TrainingFace { image: faces[i].peaks.get(e)?, landmarks: &f.landmarks },
                        ))
                    })
                    .collect(),
            })
        })
        .collect()
}
