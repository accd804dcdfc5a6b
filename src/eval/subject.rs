//! One held-out subject measured, expression by expression: the samples chosen for it, the shape
//! error of the two expression models, every method's output against the ground truth (texture
//! and identity), and the ablations at φ = 1. The frames the figures show and the changes the
//! diversity measure compares are collected on the way.

use image::RgbaImage;
use rayon::prelude::*;

use super::diversity::DiversityFrame;
use super::figures::{self, FrameKey, Shown};
use super::folds::FoldCtx;
use super::truth::{SubjectTruth, Truth};
use super::{EvalError, METHODS, PHIS, SampleRecord, ShapeRecord, TextureRecord, marks, metrics};
use crate::dataset::Subject;
use crate::expression::Expression;
use crate::landmarks::ibug68;
use crate::model::select::{SelectTarget, Selection, WeightedSelection};
use crate::model::{ExpressionMethod, ResidualRule};
use crate::plan::{self, Method, PlanInfo, SynthesisPlan, Target};
use crate::texture::color::{decode, encode};

/// What one held-out subject gave.
#[derive(Default)]
pub(super) struct SubjectResult {
    /// The subject's index.
    pub(super) subject: usize,
    /// Texture and identity, ablations included.
    pub(super) texture: Vec<TextureRecord>,
    /// Shape.
    pub(super) shape: Vec<ShapeRecord>,
    /// The samples chosen, per expression.
    pub(super) samples: Vec<SampleRecord>,
    /// What could not be measured (repeated per expression; the caller keeps one of each).
    pub(super) notes: Vec<String>,
    /// The diversity measure's changes at φ = 1, per (expression, method or `truth`).
    pub(super) deltas: Vec<((Expression, String), Vec<f32>)>,
    /// The frames the figures show.
    pub(super) kept: Vec<(FrameKey, RgbaImage)>,
}

/// Measures held-out subject `si` of the fold in every expression of the fold's model;
/// `tick` is called as each expression finishes (once for a model without expressions).
pub(super) fn evaluate_subject(
    ctx: &FoldCtx<'_>,
    si: usize,
    frame: &DiversityFrame,
    tick: &(dyn Fn() + Sync),
) -> Result<SubjectResult, EvalError> {
    let held = Held::new(ctx, si, frame)?;
    let mut truth = SubjectTruth::new(held.subject, &ctx.faces[si]);
    let mut r = SubjectResult { subject: si, ..SubjectResult::default() };
    if held.shown.neutral() {
        r.kept.push((figures::neutral_key(si), held.target.image.clone()));
    }
    let expressions = ctx.model.expressions();
    for &e in &expressions {
        held.expression(e, &mut truth, &mut r)?;
        tick();
    }
    if expressions.is_empty() {
        tick();
    }
    Ok(r)
}

/// A held-out subject and what all its expressions share.
struct Held<'a> {
    ctx: &'a FoldCtx<'a>,
    /// The subject's index.
    si: usize,
    subject: &'a Subject,
    /// Its neutral photo as the target of every plan.
    target: Target,
    /// The image side, pixels (the generator's size of its marks and landmarks).
    size: u32,
    /// The target's inter-ocular distance, pixels (the unit of the relative shape error).
    iod: f64,
    /// The target's neutral ASM parameters (eq. (5)'s c_target).
    params: Vec<f64>,
    /// The mean shape's parameters, all zero: eri's fixed sample is the one nearest to them.
    zeros: Vec<f64>,
    /// What the figures show of it.
    shown: Shown,
    /// Whether it is one of the diversity measure's targets.
    diversity: bool,
    /// Its neutral ln-luminance in the diversity frame, where it is one of the targets.
    neutral_log: Option<Vec<f32>>,
    frame: &'a DiversityFrame,
}

/// The samples of one expression.
struct Picks {
    /// Eq. (5)'s nearest (fusion, linear).
    nearest: Selection,
    /// The fixed sample of eri.
    eri: Selection,
    /// The k nearest of the largest k of the blending ablation, weighted.
    knn: Vec<WeightedSelection>,
}

/// Fusion at φ = 1: the reference of the ablations.
struct Peak {
    plan: SynthesisPlan,
    out: RgbaImage,
    record: TextureRecord,
}

impl<'a> Held<'a> {
    fn new(ctx: &'a FoldCtx<'a>, si: usize, frame: &'a DiversityFrame) -> Result<Self, EvalError> {
        let subject = &ctx.dataset.subjects[si];
        let faces = &ctx.faces[si];
        let target = Target {
            id: Some(subject.id.clone()),
            image: faces.neutral.clone(),
            landmarks: subject.neutral.landmarks.clone(),
        };
        let iod = ibug68::inter_ocular(&target.landmarks).unwrap_or(1.0) as f64;
        let fit = ctx
            .model
            .fit(&target.landmarks)
            .map_err(|source| EvalError::Model { fold: ctx.fold, source })?;
        let diversity = si < ctx.options.diversity_targets;
        let neutral_log =
            if diversity { frame.log_luminance(&faces.neutral, &target.landmarks) } else { None };
        Ok(Held {
            ctx,
            si,
            subject,
            target,
            size: faces.neutral.width(),
            iod,
            params: fit.params,
            zeros: vec![0.0; ctx.model.shape_model().num_modes()],
            shown: Shown::of(si),
            diversity,
            neutral_log,
            frame,
        })
    }

    /// Whether the frames (outputs and truth) of expression `e` at φ are made whole: shown in a
    /// figure or warped for the diversity measure. The others are made only where the measures
    /// read them.
    fn whole_frame(&self, e: Expression, phi: f32) -> bool {
        self.ctx.options.whole_frames || self.shown.frame(e, phi) || (self.diversity && phi >= 1.0)
    }

    /// Everything measured of expression `e`.
    fn expression(
        &self,
        e: Expression,
        truth: &mut SubjectTruth<'_>,
        r: &mut SubjectResult,
    ) -> Result<(), EvalError> {
        let picks = self.picks(e, r)?;
        self.shape(e, truth, r)?;
        let truths = truth.at_phis(e, &|phi| self.whole_frame(e, phi), &mut r.notes)?;
        if self.subject.synthetic.is_none() {
            r.notes.push("identity (marks) is measured on synthetic subjects only: these have no known marks".into());
        }
        let mut peak = None;
        for method in METHODS {
            let sample = if method == Method::Eri { &picks.eri } else { &picks.nearest };
            if let Some(p) = self.method(e, method, &sample.id, &truths, r)? {
                peak = Some(p);
            }
        }
        self.keep_truths(e, &truths, r);
        if let (Some(truth), Some(peak)) = (truths.iter().find(|t| t.phi >= 1.0), &peak) {
            self.blend_ablation(e, &picks, truth, peak, r)?;
            self.sigma_ablation(e, &picks, truth, peak, r)?;
        }
        Ok(())
    }

    /// The samples of `e`, recorded in `r`.
    fn picks(&self, e: Expression, r: &mut SubjectResult) -> Result<Picks, EvalError> {
        let model = &self.ctx.model;
        let model_err = |source| EvalError::Model { fold: self.ctx.fold, source };
        let select = SelectTarget { id: Some(&self.subject.id), params: &self.params };
        let nearest = model.select_sample(e, &select).map_err(model_err)?;
        let eri = model
            .select_sample(e, &SelectTarget { id: Some(&self.subject.id), params: &self.zeros })
            .map_err(model_err)?;
        let kmax = self.ctx.options.ks.iter().copied().max().unwrap_or(1).max(1);
        let knn = model.select_samples(e, &select, kmax).map_err(model_err)?;
        r.samples.push(SampleRecord {
            subject: self.subject.id.clone(),
            fold: self.ctx.fold,
            expression: e,
            fusion: nearest.id.clone(),
            eri: eri.id.clone(),
            nearest: knn.iter().map(|s| s.selection.id.clone()).collect(),
        });
        Ok(Picks { nearest, eri, knn })
    }

    /// Landmark RMSE of S(φ) against the true landmarks, two-step (eq. 3) and global linear
    /// (eq. 1).
    fn shape(
        &self,
        e: Expression,
        truth: &SubjectTruth<'_>,
        r: &mut SubjectResult,
    ) -> Result<(), EvalError> {
        for model in [ExpressionMethod::TwoStep, ExpressionMethod::GlobalLinear] {
            let pair = self
                .ctx
                .model
                .shape_pair(&self.target.landmarks, e, model, ResidualRule::Keep)
                .map_err(|source| EvalError::Model { fold: self.ctx.fold, source })?;
            for &phi in &PHIS {
                let Some(truth) = truth.landmarks(e, phi, self.size) else {
                    r.notes.push(format!("no ground-truth landmarks at φ = {phi} for some subjects: shape not measured there"));
                    continue;
                };
                if let Some(rmse) = metrics::landmark_rmse(&pair.at(phi), &truth) {
                    r.shape.push(ShapeRecord {
                        subject: self.subject.id.clone(),
                        fold: self.ctx.fold,
                        expression: e,
                        phi,
                        model,
                        rmse_px: rmse,
                        rmse_iod_percent: 100.0 * rmse / self.iod,
                    });
                }
            }
        }
        Ok(())
    }

    /// The plan of a method for this target, as [`FoldCtx::plan`] builds it.
    fn plan(
        &self,
        e: Expression,
        method: Method,
        sample: &str,
        sigma: f32,
    ) -> Result<(SynthesisPlan, PlanInfo), EvalError> {
        self.ctx.plan(&self.target, e, method, sample, sigma).map_err(|source| EvalError::Plan {
            subject: self.subject.id.clone(),
            expression: e,
            method,
            source,
        })
    }

    /// `method` with `sample` in `e`, at every φ with a truth (and at φ = 0 where a figure
    /// shows it), measured; returns fusion's peak.
    fn method(
        &self,
        e: Expression,
        method: Method,
        sample: &str,
        truths: &[Truth],
        r: &mut SubjectResult,
    ) -> Result<Option<Peak>, EvalError> {
        let (plan, info) = self.plan(e, method, sample, plan::DEFAULT_SIGMA)?;
        let mut phis: Vec<f32> = truths.iter().map(|t| t.phi).collect();
        if self.shown.sequence_start(e) {
            phis.insert(0, 0.0);
        }
        // Frames that no figure shows and no diversity measure warps are rendered only where the
        // measures read them.
        let outs: Vec<RgbaImage> = phis
            .par_iter()
            .map(|&phi| match truths.iter().find(|t| t.phi == phi) {
                Some(t) if !self.whole_frame(e, phi) => {
                    t.render_measured(&plan, phi, &plan, self.size)
                }
                _ => crate::render::cpu::render_direct(&plan, phi),
            })
            .collect::<Result<_, _>>()
            .map_err(|source| self.render_error(source))?;
        let mut peak = None;
        for (&phi, out) in phis.iter().zip(&outs) {
            if self.shown.frame(e, phi) {
                r.kept.push((figures::key(self.si, method.name(), e, phi), out.clone()));
            }
            let Some(truth) = truths.iter().find(|t| t.phi == phi) else { continue };
            let record = self.record(method.name(), e, phi, out, &plan, truth);
            if phi >= 1.0 {
                if let Some(n0) = &self.neutral_log
                    && let Some(d) = self.frame.change(n0, out, &info.shapes.at(info.extent))
                {
                    r.deltas.push(((e, method.name().to_string()), d));
                }
                if method == Method::Fusion {
                    peak =
                        Some(Peak { plan: plan.clone(), out: out.clone(), record: record.clone() });
                }
            }
            r.texture.push(record);
        }
        Ok(peak)
    }

    /// The truths the figures show, and their changes for the diversity measure.
    fn keep_truths(&self, e: Expression, truths: &[Truth], r: &mut SubjectResult) {
        for t in truths {
            if self.shown.frame(e, t.phi) {
                r.kept.push((figures::key(self.si, "truth", e, t.phi), t.image.clone()));
            }
            if t.phi >= 1.0
                && let Some(n0) = &self.neutral_log
                && let Some(d) = self.frame.change(n0, &t.image, &t.landmarks)
            {
                r.deltas.push(((e, "truth".into()), d));
            }
        }
    }

    /// The texture and identity of `out` (by `plan`, whose warp carries the marks) against
    /// `truth`.
    fn record(
        &self,
        name: &str,
        e: Expression,
        phi: f32,
        out: &RgbaImage,
        plan: &SynthesisPlan,
        truth: &Truth,
    ) -> TextureRecord {
        let (mc, mt, n) =
            marks::identity(truth.marks.as_ref(), self.size, phi, out, &truth.image, plan);
        let mouth = (phi >= 1.0).then(|| metrics::mouth_region(&truth.landmarks, out.dimensions()));
        let (mouth_psnr, mouth_delta_e) = match mouth.flatten() {
            Some(region) => (
                Some(metrics::psnr(out, &truth.image, Some(&region))),
                crate::texture::color::mean_delta_e(out, &truth.image, Some(&region)),
            ),
            None => (None, None),
        };
        TextureRecord {
            subject: self.subject.id.clone(),
            fold: self.ctx.fold,
            expression: e,
            phi,
            method: name.to_string(),
            psnr: metrics::psnr(out, &truth.image, Some(&truth.region)),
            ssim: truth.ssim.score(out),
            mark_contrast: mc,
            mark_contrast_truth: mt,
            num_marks: n,
            mouth_psnr,
            mouth_delta_e,
        }
    }

    /// The k nearest samples blended at φ = 1, for every k of the options: the plan has one
    /// sample, so k plans are rendered and their outputs averaged in the log domain ([`log_blend`]),
    /// weighted by [`crate::model::Model::select_samples`].
    fn blend_ablation(
        &self,
        e: Expression,
        picks: &Picks,
        truth: &Truth,
        peak: &Peak,
        r: &mut SubjectResult,
    ) -> Result<(), EvalError> {
        // Each of the k nearest is rendered once; every k blends a prefix of them.
        let mut outs: Vec<(RgbaImage, f64)> = Vec::new();
        for (n, p) in picks.knn.iter().enumerate() {
            if n == 0 {
                outs.push((peak.out.clone(), p.weight));
                continue;
            }
            let (plan, _) = self.plan(e, Method::Fusion, &p.selection.id, plan::DEFAULT_SIGMA)?;
            // Measured through the fusion plan's warp (`record` below).
            outs.push((self.ablation_frame(&plan, &peak.plan, truth)?, p.weight));
        }
        for &k in &self.ctx.options.ks {
            let name = format!("fusion-k{k}");
            if k <= 1 {
                // The paper's setting: fusion itself, measured already.
                r.texture.push(TextureRecord { method: name, ..peak.record.clone() });
                continue;
            }
            // Weights renormalized over the first k (k_nearest normalizes over all kmax).
            let blended = log_blend(&outs[..k.min(outs.len())]);
            r.texture.push(self.record(&name, e, 1.0, &blended, &peak.plan, truth));
        }
        Ok(())
    }

    /// Fusion at φ = 1 with every prefilter σ of the options.
    fn sigma_ablation(
        &self,
        e: Expression,
        picks: &Picks,
        truth: &Truth,
        peak: &Peak,
        r: &mut SubjectResult,
    ) -> Result<(), EvalError> {
        for &sigma in &self.ctx.options.sigmas {
            let name = format!("fusion-sigma{sigma}");
            if (sigma - plan::DEFAULT_SIGMA).abs() < 1e-6 {
                r.texture.push(TextureRecord { method: name, ..peak.record.clone() });
                continue;
            }
            let (plan, _) = self.plan(e, Method::Fusion, &picks.nearest.id, sigma)?;
            let out = self.ablation_frame(&plan, &plan, truth)?;
            r.texture.push(self.record(&name, e, 1.0, &out, &plan, truth));
        }
        Ok(())
    }

    /// An ablation's frame at φ = 1: whole, or only where the measures read it through `through`
    /// (the plan whose warp `record` measures with).
    fn ablation_frame(
        &self,
        plan: &SynthesisPlan,
        through: &SynthesisPlan,
        truth: &Truth,
    ) -> Result<RgbaImage, EvalError> {
        if self.ctx.options.whole_frames {
            crate::render::cpu::render_direct(plan, 1.0)
        } else {
            truth.render_measured(plan, 1.0, through, self.size)
        }
        .map_err(|source| self.render_error(source))
    }

    /// A plan of this subject that the renderer refused.
    fn render_error(&self, source: crate::render::RenderError) -> EvalError {
        EvalError::Render { subject: self.subject.id.clone(), source }
    }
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

#[cfg(test)]
mod tests {
    use super::*;

    /// The blend is exp of f32 logarithms, rounded to 8 bits: it may land on either side of a
    /// code boundary.
    const BLEND_CODES: i32 = 1;

    #[test]
    fn the_log_blend_is_the_weighted_geometric_mean_in_linear_light() {
        let grey = |c: u8| RgbaImage::from_pixel(2, 2, image::Rgba([c, c, c, 255]));
        // One image, whatever its weight, is itself.
        assert_eq!(log_blend(&[(grey(77), 0.3)]), grey(77));
        // Weights 3 : 1 give a^¾·b^¼ of the linear values: code 62 (their arithmetic mean would
        // be code 111).
        let out = log_blend(&[(grey(40), 3.0), (grey(200), 1.0)]);
        let expected = encode(decode(40).powf(0.75) * decode(200).powf(0.25));
        for px in out.pixels() {
            assert!((px[0] as i32 - expected as i32).abs() <= BLEND_CODES, "{px:?} vs {expected}");
            assert_eq!((px[0], px[1], px[2], px[3]), (px[0], px[0], px[0], 255));
        }
    }
}
