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
//! Frames are rendered by the CPU reference renderer ([`crate::render::cpu`]), the golden
//! reference of the GPU one (which differs from it by about a tenth of an 8-bit code on average,
//! tests/gpu.rs, and gives the same measures to a few hundredths of a dB, tests/eval.rs): the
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

pub mod metrics;
mod report;

use std::collections::{BTreeMap, HashMap};
use std::path::PathBuf;
use std::sync::{Arc, Mutex};

use glam::Vec2;
use image::RgbaImage;
use rayon::prelude::*;
use serde::Serialize;

use crate::aam::{AamError, AamOptions, AppearanceModel, ShapeFreeFrame};
use crate::dataset::{Dataset, DatasetError, Face, ImageSource, Subject};
use crate::expression::Expression;
use crate::landmarks::{Shape, ibug68};
use crate::mesh::FaceMesh;
use crate::model::select::SelectTarget;
use crate::model::{ExpressionMethod, Model, ModelError, ResidualRule, TrainOptions};
use crate::plan::{self, Method, PlanError, PlanInfo, PlanOptions, Sample, SynthesisPlan, Target};
use crate::sheet::GridLabels;
use crate::synth::Mark;
use crate::texture::color::{decode, encode};
use crate::texture::prefilter::gaussian_blur;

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
/// Offset of the log luminance of the diversity measure, linear light (keeps dark pupils from
/// dominating).
const LOG_OFFSET: f32 = 0.01;
/// Side of the diversity measure's shape-free frame.
const DIVERSITY_FRAME: u32 = 64;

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

/// The images of one subject, loaded (or rendered) once.
struct Faces {
    neutral: RgbaImage,
    peaks: BTreeMap<Expression, RgbaImage>,
}

/// The prefilter σ of the evaluation's samples is rounded to this, pixels ([`FoldCtx::sample`]),
/// so that blurred samples can be shared between targets of about the same face size.
const SIGMA_STEP: f32 = 0.01;
/// Prefiltered sample images by (subject index, expression or neutral, σ in [`SIGMA_STEP`]s).
type BlurCache = Mutex<HashMap<(usize, Option<Expression>, u32), Arc<RgbaImage>>>;
/// ln-luminance changes per (expression, method): (subject index, texels).
type Deltas = BTreeMap<(Expression, String), Vec<(usize, Vec<f32>)>>;

/// What a fold's workers share.
struct FoldCtx<'a> {
    fold: usize,
    dataset: &'a Dataset,
    faces: &'a [Faces],
    index: &'a HashMap<String, usize>,
    model: Model,
    aam: AppearanceModel,
    blurred: &'a BlurCache,
    options: &'a EvalOptions,
}

/// Runs the evaluation; `progress(done, total)` is called as (subject, expression) pairs finish.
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
    let faces: Vec<Faces> = dataset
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
        .collect::<Result<_, _>>()?;
    let diversity_frame = diversity_frame(dataset)?;
    let blurred = Mutex::new(HashMap::new());
    let total = (dataset.subjects.iter().map(|s| s.expressions.len().max(1)).sum::<usize>()) as u64;
    let done = std::sync::atomic::AtomicU64::new(0);
    let mut all = Measurements::default();
    let mut figures = Figures::default();
    let mut deltas: Deltas = BTreeMap::new();
    let mut kept: BTreeMap<(usize, String, Expression, u32), RgbaImage> = BTreeMap::new();
    let mut notes = std::collections::BTreeSet::new();
    for fold in &folds {
        let training: Vec<_> = dataset
            .training_subjects()
            .into_iter()
            .filter(|s| fold.training.contains(&s.id))
            .collect();
        let model = Model::train(&training, &TrainOptions::default())
            .map_err(|source| EvalError::Model { fold: fold.index, source })?;
        let aam_subjects: Vec<crate::aam::TrainingSubject<'_>> = fold
            .training
            .iter()
            .filter_map(|id| {
                let i = *index.get(id)?;
                let s = &dataset.subjects[i];
                Some(crate::aam::TrainingSubject {
                    id,
                    neutral: crate::aam::TrainingFace {
                        image: &faces[i].neutral,
                        landmarks: &s.neutral.landmarks,
                    },
                    expressions: s
                        .expressions
                        .iter()
                        .filter_map(|(e, f)| {
                            Some((
                                *e,
                                crate::aam::TrainingFace {
                                    image: faces[i].peaks.get(e)?,
                                    landmarks: &f.landmarks,
                                },
                            ))
                        })
                        .collect(),
                })
            })
            .collect();
        let aam = AppearanceModel::train(&model, &aam_subjects, &options.aam)
            .map_err(|source| EvalError::Aam { fold: fold.index, source })?;
        let ctx = FoldCtx {
            fold: fold.index,
            dataset,
            faces: &faces,
            index: &index,
            model,
            aam,
            blurred: &blurred,
            options,
        };
        let results: Vec<SubjectResult> = fold
            .held_out
            .par_iter()
            .map(|id| {
                evaluate_subject(&ctx, index[id], &diversity_frame, &|| {
                    let d = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
                    progress(d, total);
                })
            })
            .collect::<Result<_, _>>()?;
        for r in results {
            all.texture.extend(r.texture);
            all.shape.extend(r.shape);
            all.samples.extend(r.samples);
            notes.extend(r.notes);
            for ((e, m), d) in r.deltas {
                deltas.entry((e, m)).or_default().push((r.subject, d));
            }
            kept.extend(r.kept);
        }
        // Samples are training subjects: drop their blurred copies before the next fold's set.
        if let Ok(mut b) = blurred.lock() {
            b.clear();
        }
    }
    let weights = diversity_frame.weights();
    for ((e, m), list) in &deltas {
        let mut sum = 0.0;
        let mut pairs = 0usize;
        for a in 0..list.len() {
            for b in a + 1..list.len() {
                let (mut s, mut n) = (0.0f64, 0usize);
                for ((x, y), w) in list[a].1.iter().zip(&list[b].1).zip(weights) {
                    if *w >= FULL_WEIGHT {
                        s += ((x - y) as f64).powi(2);
                        n += 1;
                    }
                }
                if n > 0 {
                    sum += (s / n as f64).sqrt();
                    pairs += 1;
                }
            }
        }
        if pairs > 0 {
            all.diversity.push((*e, m.clone(), sum / pairs as f64, list.len()));
        }
    }
    all.notes = notes.into_iter().collect();
    figures_from(&kept, dataset, &mut figures);
    Ok((all, figures, folds))
}

/// The face weight at which a pixel counts as face for the measures.
const FULL_WEIGHT: f32 = 0.999;

/// A common shape-free frame for the diversity measure: the mean neutral landmarks.
fn diversity_frame(dataset: &Dataset) -> Result<ShapeFreeFrame, EvalError> {
    let n = dataset.num_points();
    let mut mean = vec![Vec2::ZERO; n];
    for s in &dataset.subjects {
        for (m, p) in mean.iter_mut().zip(&s.neutral.landmarks.points) {
            *m += *p / dataset.num_subjects() as f32;
        }
    }
    ShapeFreeFrame::new(&Shape::new(mean), DIVERSITY_FRAME)
        .map_err(|e| EvalError::Subject { subject: "(mean shape)".into(), problem: e.to_string() })
}

/// Ground truth at one φ.
struct Truth {
    phi: f32,
    image: RgbaImage,
    landmarks: Shape,
    /// The face region of the true geometry ([`face_region`]).
    region: Vec<bool>,
    /// The subject's marks: neutral, and at (e, φ).
    marks: Option<(Vec<Mark>, Vec<Mark>)>,
    /// The image's side of SSIM in the region, shared by every method's output.
    ssim: metrics::SsimReference,
    /// The box that SSIM reads ([`metrics::ssim_box`]).
    ssim_box: Clip,
}

struct SubjectResult {
    subject: usize,
    texture: Vec<TextureRecord>,
    shape: Vec<ShapeRecord>,
    samples: Vec<SampleRecord>,
    notes: Vec<String>,
    deltas: Vec<((Expression, String), Vec<f32>)>,
    kept: Vec<((usize, String, Expression, u32), RgbaImage)>,
}

/// Where a ground-truth image comes from.
enum TruthImage<'a> {
    /// Loaded already (a peak expression of the dataset).
    Loaded(&'a RgbaImage),
    /// A file of the dataset (an intermediate intensity).
    File(&'a Face),
    /// The generator, at (e, φ), `size` pixels.
    Generator { person: &'a crate::synth::Subject, at: (Expression, f32), size: u32 },
}

impl TruthImage<'_> {
    /// The image; the generator renders only `within` where it is given (the rest of the image
    /// transparent black).
    fn image(&self, within: Option<Clip>) -> Result<RgbaImage, EvalError> {
        Ok(match self {
            TruthImage::Loaded(img) => (*img).clone(),
            TruthImage::File(face) => face.load_image()?,
            TruthImage::Generator { person, at, size } => match within {
                Some(c) => person.render_within(Some(*at), *size, c.x0..c.x1, c.y0..c.y1),
                None => person.render(Some(*at), *size),
            },
        })
    }
}

/// Ground truth of a subject at (e, φ): its landmarks, and where its image comes from.
fn ground_truth<'a>(
    subject: &'a Subject,
    faces: &'a Faces,
    e: Expression,
    phi: f32,
) -> Option<(TruthImage<'a>, Shape)> {
    if phi >= 1.0
        && let (Some(img), Some(face)) = (faces.peaks.get(&e), subject.expressions.get(&e))
    {
        return Some((TruthImage::Loaded(img), face.landmarks.clone()));
    }
    if let Some(list) = subject.intensities.get(&e)
        && let Some((_, face)) = list.iter().find(|(p, _)| (p - phi).abs() < 1e-3)
    {
        return Some((TruthImage::File(face), face.landmarks.clone()));
    }
    if let Some(person) = &subject.synthetic {
        let size = match &subject.neutral.image {
            ImageSource::Synthetic { size, .. } => *size,
            ImageSource::File { .. } => faces.neutral.width(),
        };
        let landmarks = person.landmarks_at(Some((e, phi)), size);
        return Some((TruthImage::Generator { person, at: (e, phi), size }, landmarks));
    }
    None
}

/// A box of pixels: columns `x0..x1`, rows `y0..y1`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Clip {
    x0: u32,
    y0: u32,
    x1: u32,
    y1: u32,
}

impl Clip {
    /// The pixels within `reach` of `centre`'s nearest pixel, in a w×h image.
    fn around(centre: Vec2, reach: f32, w: u32, h: u32) -> Clip {
        let r = reach.ceil() as i64;
        let (cx, cy) = (centre.x.round() as i64, centre.y.round() as i64);
        let clamp = |v: i64, max: u32| v.clamp(0, max as i64) as u32;
        Clip {
            x0: clamp(cx - r, w),
            y0: clamp(cy - r, h),
            x1: clamp(cx + r + 1, w),
            y1: clamp(cy + r + 1, h),
        }
    }

    /// The smallest box holding both.
    fn union(self, o: Clip) -> Clip {
        if self.x0 >= self.x1 || self.y0 >= self.y1 {
            return o;
        }
        if o.x0 >= o.x1 || o.y0 >= o.y1 {
            return self;
        }
        Clip {
            x0: self.x0.min(o.x0),
            y0: self.y0.min(o.y0),
            x1: self.x1.max(o.x1),
            y1: self.y1.max(o.y1),
        }
    }
}

/// How far around a mark [`metrics::mark_contrast`] reads, pixels (its ring's outer radius
/// r + 4, one more for the rounding of the centre, and a pixel of margin).
fn mark_reach(radius: f32) -> f32 {
    radius + 4.0 + 2.0
}

/// The pixels the texture measures read in an output or its truth: the SSIM box of the face
/// region (which holds the region, all that PSNR reads) and the surroundings of every mark — at
/// its true position in the truth (`plan` `None`), carried by `plan` to φ in an output.
fn measured_pixels(
    ssim_box: Clip,
    marks: Option<&(Vec<Mark>, Vec<Mark>)>,
    plan: Option<&SynthesisPlan>,
    phi: f32,
    size: u32,
    (w, h): (u32, u32),
) -> Clip {
    let mut clip = ssim_box;
    if let Some((neutral, moved)) = marks {
        for (m0, m1) in neutral.iter().zip(moved) {
            let (centre, radius) = match plan {
                None => metrics::mark_in_image(m1, size),
                Some(plan) => {
                    let (c0, r0) = metrics::mark_in_image(m0, size);
                    let Some(at) = carry(plan, c0, phi) else { continue };
                    (at, r0)
                }
            };
            clip = clip.union(Clip::around(centre, mark_reach(radius), w, h));
        }
    }
    clip
}

/// The face region of a subject's true geometry `truth`: its neutral `mesh` (of `neutral`, in a
/// w×h image) moved.
fn face_region(mesh: &FaceMesh, neutral: &Shape, truth: &Shape, w: u32, h: u32) -> Vec<bool> {
    let moved: Vec<Vec2> = mesh.vertices[..mesh.num_landmarks]
        .iter()
        .zip(truth.points.iter().zip(&neutral.points))
        .map(|(&v, (&p, &t))| v + (p - t))
        .collect();
    let pos = mesh.with_landmarks(&moved);
    let mut region = vec![false; (w * h) as usize];
    crate::mesh::raster::rasterize(&mesh.triangles, &pos, w, h, |i, t, l| {
        let [a, b, c] = mesh.triangles[t].map(|v| mesh.mask[v as usize]);
        region[i] =
            plan::mask_weight(a * l[0] + b * l[1] + c * l[2], plan::DEFAULT_FEATHER) >= FULL_WEIGHT;
    });
    region
}

/// Where the plan's warp takes a point of the target's neutral image at intensity φ.
fn carry(plan: &SynthesisPlan, p: Vec2, phi: f32) -> Option<Vec2> {
    let pos = plan.positions(phi);
    for tri in &plan.mesh.triangles {
        let [a, b, c] = tri.map(|i| plan.target_pos[i as usize]);
        let area2 = (b - a).perp_dot(c - a);
        if area2.abs() < 1e-9 {
            continue;
        }
        let l1 = (p - a).perp_dot(c - a) / area2;
        let l2 = (b - a).perp_dot(p - a) / area2;
        let l0 = 1.0 - l1 - l2;
        if l0 >= -1e-5 && l1 >= -1e-5 && l2 >= -1e-5 {
            let [a, b, c] = tri.map(|i| pos[i as usize]);
            return Some(a * l0 + b * l1 + c * l2);
        }
    }
    None
}

/// Mean mark contrast in `out` (marks carried by `plan`) and in `truth` (true positions), over
/// the marks visible in the truth.
fn identity(
    marks: Option<&(Vec<Mark>, Vec<Mark>)>,
    size: u32,
    phi: f32,
    out: &RgbaImage,
    truth: &RgbaImage,
    plan: &SynthesisPlan,
) -> (Option<f64>, Option<f64>, usize) {
    let Some((neutral, moved)) = marks else { return (None, None, 0) };
    let (mut so, mut st, mut n) = (0.0, 0.0, 0usize);
    for (m0, m1) in neutral.iter().zip(moved) {
        let (c1, r1) = metrics::mark_in_image(m1, size);
        let Some(ct) = metrics::mark_contrast(truth, c1, r1) else { continue };
        if ct < MIN_MARK_CONTRAST {
            continue;
        }
        let (c0, r0) = metrics::mark_in_image(m0, size);
        let Some(at) = carry(plan, c0, phi) else { continue };
        let Some(co) = metrics::mark_contrast(out, at, r0) else { continue };
        so += co;
        st += ct;
        n += 1;
    }
    if n == 0 { (None, None, 0) } else { (Some(so / n as f64), Some(st / n as f64), n) }
}

/// ln(L + offset) of an image warped into the diversity frame.
fn log_luminance(frame: &ShapeFreeFrame, image: &RgbaImage, landmarks: &Shape) -> Option<Vec<f32>> {
    let t = frame.warp_from(image, landmarks).ok()?;
    Some(
        t.chunks_exact(3)
            .map(|c| (0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2] + LOG_OFFSET).ln())
            .collect(),
    )
}

impl FoldCtx<'_> {
    /// A training subject's neutral and `e` images prefiltered by σ rounded to [`SIGMA_STEP`]
    /// pixels, as a plan sample. The rounding lets targets of about the same face size share one
    /// blurred copy, and keeps the result independent of which target asked first.
    fn sample(&self, id: &str, e: Expression, sigma: f32) -> Result<Sample, PlanError> {
        let missing =
            |problem: &str| PlanError::Sample { id: id.to_string(), problem: problem.into() };
        let &i = self.index.get(id).ok_or_else(|| missing("not in the dataset"))?;
        let s = &self.dataset.subjects[i];
        let face =
            s.expressions.get(&e).ok_or_else(|| missing("has no image of the expression"))?;
        let steps = (sigma / SIGMA_STEP).round() as u32;
        let sigma = steps as f32 * SIGMA_STEP;
        let key = |x: Option<Expression>| (i, x, steps);
        let get = |x: Option<Expression>, img: &RgbaImage| -> Arc<RgbaImage> {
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
        Ok(Sample {
            id: id.to_string(),
            neutral: (*get(None, &self.faces[i].neutral)).clone(),
            neutral_landmarks: s.neutral.landmarks.clone(),
            expression: (*get(Some(e), peak)).clone(),
            expression_landmarks: face.landmarks.clone(),
        })
    }

    /// The plan of a method with sample `sample_id` (ignored by aam) and prefilter σ.
    fn plan(
        &self,
        target: &Target,
        e: Expression,
        method: Method,
        sample_id: &str,
        sigma: f32,
    ) -> Result<(SynthesisPlan, PlanInfo), PlanError> {
        let options = PlanOptions::new(method, e);
        if method == Method::Aam {
            let caches = crate::planner::PlanCaches::default();
            return crate::planner::Planner::new(&self.model, self.dataset, &caches)
                .with_appearance_model(&self.aam)
                .plan(target, &options, &crate::planner::SampleChoice::Auto);
        }
        // σ is scaled by the sample-to-target face size, as plan::build does; the blur happens
        // here (cached per sample) and the plan gets σ = 0.
        let scale = self
            .index
            .get(sample_id)
            .and_then(|&i| ibug68::inter_ocular(&self.dataset.subjects[i].neutral.landmarks).ok())
            .unwrap_or(1.0)
            / ibug68::inter_ocular(&target.landmarks).unwrap_or(1.0).max(1e-3);
        let sample = self.sample(sample_id, e, sigma * scale)?;
        plan::build_with_sample(
            Some(&self.model),
            target,
            &sample,
            &PlanOptions { sigma: 0.0, ..options },
        )
    }
}

fn evaluate_subject(
    ctx: &FoldCtx<'_>,
    si: usize,
    diversity_frame: &ShapeFreeFrame,
    tick: &(dyn Fn() + Sync),
) -> Result<SubjectResult, EvalError> {
    let subject = &ctx.dataset.subjects[si];
    let faces = &ctx.faces[si];
    let (w, h) = faces.neutral.dimensions();
    let mut r = SubjectResult {
        subject: si,
        texture: Vec::new(),
        shape: Vec::new(),
        samples: Vec::new(),
        notes: Vec::new(),
        deltas: Vec::new(),
        kept: Vec::new(),
    };
    let target = Target {
        id: Some(subject.id.clone()),
        image: faces.neutral.clone(),
        landmarks: subject.neutral.landmarks.clone(),
    };
    let iod = ibug68::inter_ocular(&target.landmarks).unwrap_or(1.0) as f64;
    // The mesh of the face region, built once (the region of every truth moves it).
    let mut neutral_mesh: Option<FaceMesh> = None;
    let fit = ctx
        .model
        .fit(&target.landmarks)
        .map_err(|source| EvalError::Model { fold: ctx.fold, source })?;
    let diversity = si < ctx.options.diversity_targets;
    let neutral_log = if diversity {
        log_luminance(diversity_frame, &faces.neutral, &target.landmarks)
    } else {
        None
    };
    let keep_all = si == 0;
    let keep_happy = si < 4;
    // Whether the frames (outputs and truth) of this subject at φ, in the expression at hand, are
    // wanted whole: shown in a figure (`keep_all`, `keep_happy`) or warped for the diversity
    // measure; the others are made only where the measures read them ([`measured_pixels`]).
    let whole_frame_in = |e: Expression, phi: f32| {
        ctx.options.whole_frames
            || keep_all
            || (keep_happy && e == Expression::Happy && phi >= 1.0)
            || (diversity && phi >= 1.0)
    };
    if keep_all || keep_happy {
        r.kept.push(((si, "neutral".into(), Expression::Happy, 0), faces.neutral.clone()));
    }
    let zeros = vec![0.0; ctx.model.shape_model().num_modes()];
    let size = w;
    let plan_err = |method: Method, e: Expression| {
        let subject = subject.id.clone();
        move |source| EvalError::Plan { subject: subject.clone(), expression: e, method, source }
    };
    for e in ctx.model.expressions() {
        let select = SelectTarget { id: Some(&subject.id), params: &fit.params };
        let nearest = ctx
            .model
            .select_sample(e, &select)
            .map_err(|source| EvalError::Model { fold: ctx.fold, source })?;
        let eri = ctx
            .model
            .select_sample(e, &SelectTarget { id: Some(&subject.id), params: &zeros })
            .map_err(|source| EvalError::Model { fold: ctx.fold, source })?;
        let kmax = ctx.options.ks.iter().copied().max().unwrap_or(1).max(1);
        let knn = ctx
            .model
            .select_samples(e, &select, kmax)
            .map_err(|source| EvalError::Model { fold: ctx.fold, source })?;
        r.samples.push(SampleRecord {
            subject: subject.id.clone(),
            fold: ctx.fold,
            expression: e,
            fusion: nearest.id.clone(),
            eri: eri.id.clone(),
            nearest: knn.iter().map(|s| s.selection.id.clone()).collect(),
        });
        // Shape.
        for model in [ExpressionMethod::TwoStep, ExpressionMethod::GlobalLinear] {
            let pair = ctx
                .model
                .shape_pair(&target.landmarks, e, model, ResidualRule::Keep)
                .map_err(|source| EvalError::Model { fold: ctx.fold, source })?;
            for &phi in &PHIS {
                let truth = match &subject.synthetic {
                    Some(p) => Some(p.landmarks_at(Some((e, phi)), size)),
                    None => ground_truth(subject, faces, e, phi).map(|t| t.1),
                };
                let Some(truth) = truth else {
                    r.notes.push(format!("no ground-truth landmarks at φ = {phi} for some subjects: shape not measured there"));
                    continue;
                };
                if let Some(rmse) = metrics::landmark_rmse(&pair.at(phi), &truth) {
                    r.shape.push(ShapeRecord {
                        subject: subject.id.clone(),
                        fold: ctx.fold,
                        expression: e,
                        phi,
                        model,
                        rmse_px: rmse,
                        rmse_iod_percent: 100.0 * rmse / iod,
                    });
                }
            }
        }
        let whole_frame = |phi: f32| whole_frame_in(e, phi);
        // Ground truth per φ. A generated truth that no figure shows is rendered only where
        // the measures read it.
        let mut truths = Vec::new();
        for &phi in &PHIS {
            let Some((source, landmarks)) = ground_truth(subject, faces, e, phi) else {
                r.notes.push(format!(
                    "no ground-truth image at φ = {phi} for some subjects (not synthetic, not in the dataset): texture not measured there"
                ));
                continue;
            };
            if neutral_mesh.is_none() {
                let mesh = FaceMesh::build(&target.landmarks, w, h).map_err(|e| {
                    EvalError::Subject { subject: subject.id.clone(), problem: e.to_string() }
                })?;
                neutral_mesh = Some(mesh);
            }
            let Some(mesh) = &neutral_mesh else { continue };
            let region = face_region(mesh, &target.landmarks, &landmarks, w, h);
            let marks =
                subject.synthetic.as_ref().map(|p| (p.marks(None), p.marks(Some((e, phi)))));
            let ssim_box = match metrics::ssim_box(&region, w, h) {
                Some((x0, y0, cw, ch)) => Clip { x0, y0, x1: x0 + cw, y1: y0 + ch },
                None => Clip { x0: 0, y0: 0, x1: 0, y1: 0 },
            };
            let within = (!whole_frame(phi))
                .then(|| measured_pixels(ssim_box, marks.as_ref(), None, phi, size, (w, h)));
            let image = source.image(within)?;
            let ssim = metrics::SsimReference::new(&image, Some(&region));
            truths.push(Truth { phi, image, landmarks, region, marks, ssim, ssim_box });
        }
        if subject.synthetic.is_none() {
            r.notes.push("identity (marks) is measured on synthetic subjects only: these have no known marks".into());
        }
        let measure =
            |name: &str, phi: f32, out: &RgbaImage, plan: &SynthesisPlan, truth: &Truth| {
                let (mc, mt, n) =
                    identity(truth.marks.as_ref(), size, phi, out, &truth.image, plan);
                TextureRecord {
                    subject: subject.id.clone(),
                    fold: ctx.fold,
                    expression: e,
                    phi,
                    method: name.to_string(),
                    psnr: metrics::psnr(out, &truth.image, Some(&truth.region)),
                    ssim: truth.ssim.score(out),
                    mark_contrast: mc,
                    mark_contrast_truth: mt,
                    num_marks: n,
                }
            };
        let mut peak_fusion: Option<(SynthesisPlan, RgbaImage, TextureRecord)> = None;
        for method in METHODS {
            let sample = if method == Method::Eri { &eri.id } else { &nearest.id };
            let (plan, info) = ctx
                .plan(&target, e, method, sample, plan::DEFAULT_SIGMA)
                .map_err(plan_err(method, e))?;
            let mut phis: Vec<f32> = truths.iter().map(|t| t.phi).collect();
            if keep_all && (e == Expression::Happy || e == Expression::Surprise) {
                phis.insert(0, 0.0);
            }
            // Frames that no figure shows and no diversity measure warps are rendered only where
            // the measures read them.
            let outs: Vec<RgbaImage> = phis
                .par_iter()
                .map(|&phi| match truths.iter().find(|t| t.phi == phi) {
                    Some(t) if !whole_frame(phi) => render_measured(&plan, phi, t, &plan, size),
                    _ => crate::render::cpu::render(&plan, phi),
                })
                .collect();
            for (phi, out) in phis.iter().zip(&outs) {
                let key = (si, method.name().to_string(), e, (phi * 100.0).round() as u32);
                if keep_all || (keep_happy && e == Expression::Happy && *phi >= 1.0) {
                    r.kept.push((key, out.clone()));
                }
                let Some(truth) = truths.iter().find(|t| t.phi == *phi) else { continue };
                let record = measure(method.name(), *phi, out, &plan, truth);
                if *phi >= 1.0 {
                    if diversity
                        && let Some(n0) = &neutral_log
                        && let Some(d) =
                            log_luminance(diversity_frame, out, &info.shapes.at(info.extent))
                    {
                        r.deltas.push((
                            (e, method.name().to_string()),
                            n0.iter().zip(&d).map(|(a, b)| b - a).collect(),
                        ));
                    }
                    if method == Method::Fusion {
                        peak_fusion = Some((plan.clone(), out.clone(), record.clone()));
                    }
                }
                r.texture.push(record);
            }
        }
        // Truth images for figures and diversity.
        for t in &truths {
            if keep_all || (keep_happy && e == Expression::Happy && t.phi >= 1.0) {
                let key = (si, "truth".into(), e, (t.phi * 100.0).round() as u32);
                r.kept.push((key, t.image.clone()));
            }
            if t.phi >= 1.0
                && let Some(n0) = &neutral_log
                && let Some(d) = log_luminance(diversity_frame, &t.image, &t.landmarks)
            {
                r.deltas
                    .push(((e, "truth".into()), n0.iter().zip(&d).map(|(a, b)| b - a).collect()));
            }
        }
        // Ablations at φ = 1.
        if let (Some(truth), Some((fusion_plan, fusion_out, fusion_record))) =
            (truths.iter().find(|t| t.phi >= 1.0), &peak_fusion)
        {
            // Each of the k nearest is rendered once; every k blends a prefix of them.
            let mut outs: Vec<(RgbaImage, f64)> = Vec::new();
            for (n, p) in knn.iter().enumerate() {
                if n == 0 {
                    outs.push((fusion_out.clone(), p.weight));
                    continue;
                }
                let (plan, _) = ctx
                    .plan(&target, e, Method::Fusion, &p.selection.id, plan::DEFAULT_SIGMA)
                    .map_err(plan_err(Method::Fusion, e))?;
                // Measured through the fusion plan's warp (`measure` below).
                let out = if ctx.options.whole_frames {
                    crate::render::cpu::render(&plan, 1.0)
                } else {
                    render_measured(&plan, 1.0, truth, fusion_plan, size)
                };
                outs.push((out, p.weight));
            }
            for &k in &ctx.options.ks {
                let name = format!("fusion-k{k}");
                if k <= 1 {
                    // The paper's setting: fusion itself, measured above.
                    r.texture.push(TextureRecord { method: name, ..fusion_record.clone() });
                    continue;
                }
                // Weights renormalized over the first k (k_nearest normalizes over all kmax).
                let blended = log_blend(&outs[..k.min(outs.len())]);
                r.texture.push(measure(&name, 1.0, &blended, fusion_plan, truth));
            }
            for &sigma in &ctx.options.sigmas {
                let name = format!("fusion-sigma{sigma}");
                if (sigma - plan::DEFAULT_SIGMA).abs() < 1e-6 {
                    r.texture.push(TextureRecord { method: name, ..fusion_record.clone() });
                    continue;
                }
                let (plan, _) = ctx
                    .plan(&target, e, Method::Fusion, &nearest.id, sigma)
                    .map_err(plan_err(Method::Fusion, e))?;
                let out = if ctx.options.whole_frames {
                    crate::render::cpu::render(&plan, 1.0)
                } else {
                    render_measured(&plan, 1.0, truth, &plan, size)
                };
                r.texture.push(measure(&name, 1.0, &out, &plan, truth));
            }
        }
        tick();
    }
    if ctx.model.expressions().is_empty() {
        tick();
    }
    Ok(r)
}

/// `plan` at φ rendered where the measures of `truth` read it, with the marks carried by
/// `measured_by` (the plan whose warp [`identity`] follows); the rest of the frame is B.
fn render_measured(
    plan: &SynthesisPlan,
    phi: f32,
    truth: &Truth,
    measured_by: &SynthesisPlan,
    size: u32,
) -> RgbaImage {
    let c = measured_pixels(
        truth.ssim_box,
        truth.marks.as_ref(),
        Some(measured_by),
        phi,
        size,
        plan.size(),
    );
    crate::render::cpu::render_within(plan, phi, c.x0..c.x1, c.y0..c.y1)
}

/// Weighted geometric mean of images in linear light: exp(Σ wᵢ ln(outᵢ)), the log-domain blend
/// of ratios (every output is B·Rᵢ, so this is B·Π Rᵢ^wᵢ).
fn log_blend(images: &[(RgbaImage, f64)]) -> RgbaImage {
    let Some((first, _)) = images.first() else { return RgbaImage::new(0, 0) };
    let total: f64 = images.iter().map(|i| i.1).sum::<f64>().max(1e-12);
    // ln of the linear value of each code: 256 logarithms instead of one per pixel and image.
    let ln: [f32; 256] = std::array::from_fn(|c| decode(c as u8).max(1e-4).ln());
    let mut out = first.clone();
    for (i, px) in out.pixels_mut().enumerate() {
        for k in 0..3 {
            let mut acc = 0.0f32;
            for (img, wt) in images {
                acc += (*wt / total) as f32 * ln[img.as_raw()[4 * i + k] as usize];
            }
            px[k] = encode(acc.exp());
        }
    }
    out
}

fn figures_from(
    kept: &BTreeMap<(usize, String, Expression, u32), RgbaImage>,
    dataset: &Dataset,
    figures: &mut Figures,
) {
    let rows: Vec<String> = std::iter::once("truth".to_string())
        .chain(METHODS.iter().map(|m| m.name().to_string()))
        .collect();
    let row_label = |m: &str| if m == "truth" { "ground truth".to_string() } else { m.to_string() };
    let row_labels: Vec<String> = rows.iter().map(|m| row_label(m)).collect();
    let get =
        |s: usize, m: &str, e: Expression, p: u32| kept.get(&(s, m.to_string(), e, p)).cloned();
    let neutral = |s: usize| get(s, "neutral", Expression::Happy, 0);
    let id = |s: usize| dataset.subjects.get(s).map_or(String::new(), |s| s.id.clone());
    let phi_label = |p: f32| format!("φ = {p}");
    if let Some(n0) = neutral(0) {
        figures.fig3 = rows
            .iter()
            .map(|m| {
                std::iter::once(n0.clone())
                    .chain(Expression::ALL.iter().filter_map(|&e| get(0, m, e, 100)))
                    .collect()
            })
            .collect();
        figures.fig3_labels = GridLabels {
            corner: format!("{}, {}", id(0), phi_label(1.0)),
            rows: row_labels.clone(),
            columns: std::iter::once("neutral".to_string())
                .chain(
                    Expression::ALL
                        .iter()
                        .filter(|&&e| get(0, "truth", e, 100).is_some())
                        .map(|e| e.name().to_string()),
                )
                .collect(),
        };
        for e in [Expression::Happy, Expression::Surprise] {
            let seq: Vec<Vec<RgbaImage>> = rows
                .iter()
                .map(|m| {
                    std::iter::once(if m == "truth" { Some(n0.clone()) } else { get(0, m, e, 0) })
                        .chain(PHIS.iter().map(|&p| get(0, m, e, (p * 100.0).round() as u32)))
                        .flatten()
                        .collect()
                })
                .collect();
            figures.fig5.push((e, seq));
            figures.fig5_labels.push(GridLabels {
                corner: format!("{}, {}", id(0), e.name()),
                rows: row_labels.clone(),
                columns: std::iter::once(phi_label(0.0))
                    .chain(
                        PHIS.iter()
                            .filter(|&&p| get(0, "truth", e, (p * 100.0).round() as u32).is_some())
                            .map(|&p| phi_label(p)),
                    )
                    .collect(),
            });
        }
    }
    let subjects: Vec<usize> =
        (0..dataset.num_subjects().min(4)).filter(|&s| neutral(s).is_some()).collect();
    figures.fig4 = subjects
        .iter()
        .filter_map(|&s| {
            let mut row = vec![neutral(s)?];
            row.extend(rows.iter().filter_map(|m| get(s, m, Expression::Happy, 100)));
            Some(row)
        })
        .collect();
    figures.fig4_labels = GridLabels {
        corner: format!("{}, {}", Expression::Happy.name(), phi_label(1.0)),
        rows: subjects.iter().map(|&s| id(s)).collect(),
        columns: std::iter::once("neutral".to_string())
            .chain(
                rows.iter()
                    .filter(|m| get(0, m, Expression::Happy, 100).is_some())
                    .map(|m| row_label(m)),
            )
            .collect(),
    };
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
