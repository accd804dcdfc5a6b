//! `facefuse eval`: cross-validation over subjects of the methods of [`crate::plan`] against the
//! generator's ground truth.
//!
//! Subjects are dealt into K folds (subject i → fold i mod K). For each fold the shape model and
//! the appearance model ([`crate::aam`]) are trained on the other folds only, and every
//! held-out subject is synthesized, in every expression, at φ ∈ [`PHIS`], by every method; a
//! held-out subject is therefore never in training and never a sample (the report lists the
//! folds and every chosen sample, and the tests check both).
//!
//! - **Shape**: landmark RMSE of S(φ) against the true landmarks (pixels and % of the
//!   inter-ocular distance), two-step (eq. 3) vs global linear (eq. 1).
//! - **Texture**: PSNR and SSIM ([`metrics`]) in the face region (the true expression geometry's
//!   face mask at full weight), per method.
//! - **Identity**: the contrast of each of the subject's marks (moles, freckles) against the skin
//!   around it, in the output (at the mark's neutral position carried by the plan's own warp, so
//!   that a shape error does not count as a lost mark) and in the ground truth (at its true
//!   position); retention = Σ output contrast / Σ true contrast.
//! - **Batch diversity** (paper fig. 4): for the first few subjects, the log-luminance change
//!   ln(out) − ln(neutral) at φ = 1 in a common shape-free frame (the mean neutral shape of the
//!   dataset, a coordinate system for the measure only); the mean pairwise RMS difference between
//!   targets, per method and for the ground truth.
//! - **Ablations** at φ = 1: the k nearest samples blended (the plan has one sample, so the
//!   blend is at the image level: k plans rendered and their outputs averaged in the log domain,
//!   weighted by [`crate::model::Model::select_samples`]), and the prefilter σ.
//!
//! Frames are rendered by the CPU renderer's direct synthesis
//! ([`crate::render::cpu::render_direct`]: A and A′ read per pixel, as the paper states eq. 4),
//! which the product's baked ratio stays within a tenth of a code of on average (tests/mix.rs),
//! as the GPU stays within a tenth of a code of the CPU (tests/gpu.rs; the same measures to a few
//! hundredths of a dB, tests/eval.rs). Direct, because a measure reads a part of most frames and
//! the bake would cost the whole face for each: the
//! numbers do not depend on a GPU or its driver, nor on the number of threads (the work is parallel
//! over subjects on the rayon pool). A frame that no figure shows and the diversity measure does
//! not warp is rendered, and a generated truth generated, only where the measures read it: the
//! SSIM box of the face region and the surroundings of the marks ([`EvalOptions::whole_frames`]
//! turns that off; the measures are the same, bit for bit). The samples' prefilter σ is rounded
//! to 0.01 px so that targets of about the same face size share one blurred copy.
//! Ground truth comes from the dataset's images where it has them (φ = 1, and the intermediate
//! intensities a dataset stores) and from the generator for synthetic subjects; a measure with no
//! ground truth is skipped with a note in the report, and an error is returned when nothing at
//! all can be measured.
//!
//! This module holds the options, the errors, the records and the orchestration ([`evaluate`]);
//! each part of the work is a submodule of its own: `folds` (dealing subjects, training a fold's
//! models, building its plans), `subject` (measuring one held-out subject), `truth` (its ground
//! truth and the pixels the measures read), `marks` (identity), `diversity` (batch diversity),
//! `figures` (which frames the pictures show, and their grids), [`metrics`] (the image
//! measures) and `report` (aggregation and the report folder).

mod diversity;
mod figures;
mod folds;
mod marks;
pub mod metrics;
mod report;
mod subject;
mod truth;

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};

use image::RgbaImage;
use rayon::prelude::*;
use serde::Serialize;

use crate::aam::{AamError, AamOptions};
use crate::dataset::{Dataset, DatasetError};
use crate::expression::Expression;
use crate::model::{ExpressionMethod, ModelError};
use crate::plan::{self, Method, PlanError};
use crate::sheet::GridLabels;

pub use folds::{Fold, make_folds};
pub use report::{Aggregate, Diversity, RawRecords, Report, ShapeAggregate, write_report};

/// The intensities evaluated (the paper's figure 5 without φ = 0, where every method but `aam`
/// returns the input photo).
pub const PHIS: [f32; 5] = [0.2, 0.4, 0.6, 0.8, 1.0];
/// Default number of folds.
pub const DEFAULT_FOLDS: usize = 5;
/// The methods evaluated, in report order.
pub const METHODS: [Method; 5] =
    [Method::Fusion, Method::Eri, Method::Aam, Method::Linear, Method::Warp];
/// A mark counts for identity when its true contrast is at least this (fainter freckles are
/// below the noise of the measure: skin texture gives contrasts of about ±0.01).
pub const MIN_MARK_CONTRAST: f64 = 0.03;
/// The face weight at which a pixel counts as face for the measures.
const FULL_WEIGHT: f32 = 0.999;

/// What to evaluate beyond the folds.
#[derive(Clone, Debug, PartialEq)]
pub struct EvalOptions {
    /// Number of folds.
    pub folds: usize,
    /// k of the sample-blending ablation (1 is the paper's nearest sample).
    pub ks: Vec<usize>,
    /// σ of the prefilter ablation, target pixels.
    pub sigmas: Vec<f32>,
    /// Number of subjects (the first ones) in the batch-diversity measure.
    pub diversity_targets: usize,
    /// Appearance model options.
    pub aam: AamOptions,
    /// Render and generate every frame whole. By default a frame that no figure shows is made
    /// only where the measures read it (the face region's SSIM box and the marks' surroundings),
    /// which gives the same measures in less time; this is the check of that.
    pub whole_frames: bool,
}

impl Default for EvalOptions {
    fn default() -> Self {
        EvalOptions {
            folds: DEFAULT_FOLDS,
            ks: vec![1, 3, 5],
            sigmas: vec![0.0, plan::DEFAULT_SIGMA, 3.0, 6.0],
            diversity_targets: 8,
            aam: AamOptions::default(),
            whole_frames: false,
        }
    }
}

/// An evaluation that cannot run.
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    /// Fewer than 2 folds, or more folds than subjects.
    #[error("cannot make {folds} folds of {subjects} subjects (need 2 ≤ folds ≤ subjects)")]
    Folds {
        /// Folds asked for.
        folds: usize,
        /// Subjects available.
        subjects: usize,
    },
    /// No subject has any ground truth to measure against.
    #[error(
        "nothing can be measured on {dataset}: no subject has an expression image or generator ground truth"
    )]
    NothingToMeasure {
        /// The dataset.
        dataset: String,
    },
    /// Training a fold's shape model failed.
    #[error("fold {fold}: {source}")]
    Model {
        /// The fold.
        fold: usize,
        /// The problem.
        source: ModelError,
    },
    /// Training a fold's appearance model failed.
    #[error("fold {fold}: {source}")]
    Aam {
        /// The fold.
        fold: usize,
        /// The problem.
        source: AamError,
    },
    /// A plan could not be built.
    #[error("{subject} {expression} {method}: {source}")]
    Plan {
        /// The target.
        subject: String,
        /// The expression.
        expression: Expression,
        /// The method.
        method: Method,
        /// The problem.
        source: PlanError,
    },
    /// The measure frame or a face mesh cannot be built.
    #[error("subject {subject}: {problem}")]
    Subject {
        /// The subject.
        subject: String,
        /// What is wrong.
        problem: String,
    },
    /// A plan that the renderer refuses (a defect of the plan builder: the planner's plans are
    /// always drawable).
    #[error("subject {subject}: {source}")]
    Render {
        /// The subject.
        subject: String,
        /// The problem.
        source: crate::render::RenderError,
    },
    /// An image could not be loaded.
    #[error(transparent)]
    Image(#[from] crate::io::ImageError),
    /// The dataset could not be loaded.
    #[error(transparent)]
    Dataset(#[from] DatasetError),
    /// The report folder cannot be written.
    #[error(transparent)]
    Output(#[from] crate::io::OutputError),
    /// A report file cannot be written.
    #[error("cannot write {path}: {source}")]
    Write {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// report.json cannot be serialized.
    #[error(transparent)]
    Json(#[from] serde_json::Error),
}

/// One texture measurement: a target, expression, φ and method.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TextureRecord {
    /// Target id.
    pub subject: String,
    /// Its fold.
    pub fold: usize,
    /// Expression.
    pub expression: Expression,
    /// Intensity.
    pub phi: f32,
    /// Method name (or an ablation's name, such as `fusion-k3`, `fusion-sigma3`).
    pub method: String,
    /// PSNR, dB, in the face region (`null`: identical, infinite).
    #[serde(serialize_with = "report::finite_or_null")]
    pub psnr: f64,
    /// SSIM in the face region.
    pub ssim: f64,
    /// Mean contrast of the visible marks in the output (`null`: no mark or no ground truth).
    pub mark_contrast: Option<f64>,
    /// Mean contrast of the same marks in the ground truth.
    pub mark_contrast_truth: Option<f64>,
    /// Number of visible marks.
    pub num_marks: usize,
    /// PSNR inside the ground truth's inner lips, dB, at φ = 1 where its mouth is open
    /// ([`metrics::mouth_region`]; `null` elsewhere).
    pub mouth_psnr: Option<f64>,
    /// Mean CIE76 colour difference ΔE*ab there.
    pub mouth_delta_e: Option<f64>,
}

/// One shape measurement.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ShapeRecord {
    /// Target id.
    pub subject: String,
    /// Its fold.
    pub fold: usize,
    /// Expression.
    pub expression: Expression,
    /// Intensity.
    pub phi: f32,
    /// `two-step` or `global-linear`.
    pub model: ExpressionMethod,
    /// Landmark RMSE, pixels.
    pub rmse_px: f64,
    /// The same in % of the target's inter-ocular distance.
    pub rmse_iod_percent: f64,
}

/// The samples chosen for a target (the held-out subject never appears here).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SampleRecord {
    /// Target id.
    pub subject: String,
    /// Its fold.
    pub fold: usize,
    /// Expression.
    pub expression: Expression,
    /// Eq. (5) nearest sample (fusion, linear).
    pub fusion: String,
    /// The fixed sample of eri.
    pub eri: String,
    /// The k nearest of the largest k ablation.
    pub nearest: Vec<String>,
}

/// Pictures kept for the figures.
#[derive(Clone, Debug, Default)]
pub struct Figures {
    /// Figure-3 style: rows = ground truth then each method, columns = neutral then the six
    /// expressions at φ = 1, for the first subject.
    pub fig3: Vec<Vec<RgbaImage>>,
    /// Figure-4 style: rows = the first four subjects, columns = neutral, ground truth, then each
    /// method, happy at φ = 1.
    pub fig4: Vec<Vec<RgbaImage>>,
    /// Figure-5 style sequences for the first subject: (expression, rows = ground truth then
    /// each method, columns φ = 0, 0.2, … 1).
    pub fig5: Vec<(Expression, Vec<Vec<RgbaImage>>)>,
    /// What the rows and columns of `fig3` are, drawn beside them.
    pub fig3_labels: GridLabels,
    /// The same for `fig4`.
    pub fig4_labels: GridLabels,
    /// The same for each of `fig5`.
    pub fig5_labels: Vec<GridLabels>,
}

/// Everything measured, before aggregation.
#[derive(Clone, Debug, Default)]
pub struct Measurements {
    /// Texture and identity.
    pub texture: Vec<TextureRecord>,
    /// Shape.
    pub shape: Vec<ShapeRecord>,
    /// Samples chosen.
    pub samples: Vec<SampleRecord>,
    /// Batch diversity: (expression, method or "truth") → mean pairwise RMS, targets.
    pub diversity: Vec<(Expression, String, f64, usize)>,
    /// What could not be measured, and why.
    pub notes: Vec<String>,
}

/// The images of one subject, loaded once.
struct Faces {
    neutral: RgbaImage,
    peaks: BTreeMap<Expression, RgbaImage>,
}

impl Faces {
    /// The neutral and peak-expression images of every subject of `dataset`, in its order.
    fn load_all(dataset: &Dataset) -> Result<Vec<Faces>, EvalError> {
        dataset
            .subjects
            .par_iter()
            .map(|s| -> Result<Faces, EvalError> {
                Ok(Faces {
                    neutral: s.neutral.load_image()?,
                    peaks: s
                        .expressions
                        .iter()
                        .map(|(e, f)| Ok((*e, f.load_image()?)))
                        .collect::<Result<_, EvalError>>()?,
                })
            })
            .collect()
    }
}

/// Runs the evaluation; `progress(done, total)` is called as (subject, expression) pairs finish.
///
/// Folds run one after the other (each holds its models and its blurred samples), and the
/// held-out subjects of a fold in parallel; their results are gathered in fold and subject
/// order, so that nothing depends on the number of threads.
pub fn evaluate(
    dataset: &Dataset,
    options: &EvalOptions,
    progress: &(dyn Fn(u64, u64) + Sync),
) -> Result<(Measurements, Figures, Vec<Fold>), EvalError> {
    let ids: Vec<String> = dataset.subjects.iter().map(|s| s.id.clone()).collect();
    let folds = make_folds(&ids, options.folds)?;
    let any_truth =
        dataset.subjects.iter().any(|s| s.synthetic.is_some() || !s.expressions.is_empty());
    if !any_truth {
        return Err(EvalError::NothingToMeasure { dataset: dataset.name.clone() });
    }
    let index: HashMap<String, usize> =
        ids.iter().cloned().enumerate().map(|(i, s)| (s, i)).collect();
    let faces = Faces::load_all(dataset)?;
    let frame = diversity::DiversityFrame::new(dataset)?;
    let total = (dataset.subjects.iter().map(|s| s.expressions.len().max(1)).sum::<usize>()) as u64;
    let done = AtomicU64::new(0);
    let tick = || progress(done.fetch_add(1, Ordering::Relaxed) + 1, total);
    let mut all = Measurements::default();
    let mut deltas = diversity::Deltas::new();
    let mut kept = figures::Kept::new();
    let mut notes = BTreeSet::new();
    for fold in &folds {
        let ctx = folds::FoldCtx::train(fold, dataset, &faces, &index, options)?;
        let results: Vec<subject::SubjectResult> = fold
            .held_out
            .par_iter()
            .map(|id| subject::evaluate_subject(&ctx, index[id], &frame, &tick))
            .collect::<Result<_, _>>()?;
        for r in results {
            all.texture.extend(r.texture);
            all.shape.extend(r.shape);
            all.samples.extend(r.samples);
            notes.extend(r.notes);
            for (key, d) in r.deltas {
                deltas.entry(key).or_default().push((r.subject, d));
            }
            kept.extend(r.kept);
        }
    }
    all.diversity = frame.mean_pairwise(&deltas);
    all.notes = notes.into_iter().collect();
    Ok((all, figures::assemble(&kept, dataset), folds))
}

/// Evaluates `dataset` and writes the report (report.md, report.json, the figures) into `dir`;
/// `progress(done, total)` is called as (subject, expression) pairs finish. Returns the summary
/// for the terminal and the run time in seconds.
pub fn write(
    dataset: &Dataset,
    options: &EvalOptions,
    dir: &std::path::Path,
    progress: &(dyn Fn(u64, u64) + Sync),
) -> Result<(String, f64), EvalError> {
    let start = std::time::Instant::now();
    let (measurements, figures, folds) = evaluate(dataset, options, progress)?;
    let seconds = start.elapsed().as_secs_f64();
    let report = Report::new(dataset, options, folds, measurements, seconds);
    write_report(&report, &figures, dir)?;
    Ok((report.summary(), seconds))
}
