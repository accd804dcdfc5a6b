//! The folds of the cross-validation and what one fold's workers share: subjects dealt into
//! folds, the shape and appearance models trained on a fold's training subjects only, and the
//! plans built with them (and with samples of those subjects only) for its held-out subjects.

use std::collections::HashMap;
use std::sync::Arc;

use serde::Serialize;

use super::{EvalError, EvalOptions, Faces};
use crate::aam::{AppearanceModel, TrainingFace, TrainingSubject};
use crate::dataset::Dataset;
use crate::expression::Expression;
use crate::model::{Model, TrainOptions};
use crate::plan::planner::{PlanCaches, Planner, SampleChoice};
use crate::plan::{Method, PlanError, PlanInfo, PlanOptions, SynthesisPlan, Target};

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

/// The prefilter σ of the evaluation's samples is rounded to this, pixels, so that blurred
/// samples can be shared between targets of about the same face size ([`PlanCaches`]).
const SIGMA_STEP: f32 = 0.01;

/// What a fold's workers share.
pub(super) struct FoldCtx<'a> {
    /// The fold's index.
    pub(super) fold: usize,
    /// The whole dataset (held-out subjects included: they are the targets).
    pub(super) dataset: &'a Dataset,
    /// Every subject's images, by subject index.
    pub(super) faces: &'a [Faces],
    /// The shape model, trained on the fold's training subjects.
    pub(super) model: Model,
    /// The appearance model of the aam method, trained on the same subjects' images.
    aam: AppearanceModel,
    /// What the fold's plans share: its training subjects' images, loaded once for the whole
    /// evaluation, and their blurred copies. Samples are training subjects, so the caches live
    /// and die with the fold.
    caches: PlanCaches,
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
        let caches = PlanCaches::with_blur_step(SIGMA_STEP);
        for id in &fold.training {
            let Some(&i) = index.get(id) else { continue };
            caches.preload(id, None, Arc::new(faces[i].neutral.clone()));
            for (e, image) in &faces[i].peaks {
                caches.preload(id, Some(*e), Arc::new(image.clone()));
            }
        }
        Ok(FoldCtx { fold: fold.index, dataset, faces, model, aam, caches, options })
    }

    /// The plan of a method with sample `sample_id` (ignored by aam) and prefilter σ, by the
    /// planner on the fold's models, with σ rounded to [`SIGMA_STEP`] so that targets of about
    /// the same face size share one blurred sample and the result does not depend on which
    /// target asked first.
    pub(super) fn plan(
        &self,
        target: &Target,
        e: Expression,
        method: Method,
        sample_id: &str,
        sigma: f32,
    ) -> Result<(SynthesisPlan, PlanInfo), PlanError> {
        let options = PlanOptions { sigma, ..PlanOptions::new(method, e) };
        Planner::new(&self.model, self.dataset, &self.caches).with_appearance_model(&self.aam).plan(
            target,
            &options,
            &SampleChoice::Subject(sample_id.to_string()),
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
