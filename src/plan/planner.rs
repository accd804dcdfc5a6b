//! The planner: from a target face and a method to a [`SynthesisPlan`], the one place where a
//! method is turned into its shape model, its sample and its textures. `export`, `eval` and the
//! viewer all plan through it.
//!
//! - **Which sample** gives the ratio image: eq. (5)'s nearest training subject (fusion, linear),
//!   the fixed sample of the ERI baseline, a subject the user names, or a pair of images the user
//!   gives ([`SampleChoice`]).
//! - **Which shape**: the model's two-step or global linear line, or the sample's own
//!   displacement (ERI, and any method given a sample without a model), in
//!   [`crate::plan::build_with_sample`].
//! - **The AAM baseline** draws between the appearance model's reconstructions
//!   ([`crate::aam::reconstructions`]); its model is trained once per left-out subject and shared
//!   by every plan that needs it ([`PlanCaches`]), or given ready (an evaluation fold's).
//! - **Caches** ([`PlanCaches`]): appearance models, and, for an evaluation, prefiltered sample
//!   images (σ rounded to a step so that targets of about the same face size share them).

use std::collections::HashMap;
use std::sync::{Arc, Mutex, OnceLock};

use image::RgbaImage;

use crate::aam::{self, AamError, AppearanceModel};
use crate::dataset::Dataset;
use crate::expression::Expression;
use crate::landmarks::{ibug68, turn};
use crate::model::Model;
use crate::model::select::SelectTarget;
use crate::plan::{
    Method, PlanError, PlanInfo, PlanOptions, Sample, SynthesisPlan, Target, TextureOptions,
    build_with_sample,
};
use crate::texture::prefilter::gaussian_blur;

/// Where the ratio image of a plan comes from.
#[derive(Clone, Debug, Default)]
pub enum SampleChoice {
    /// What the method does by itself: eq. (5)'s nearest subject (fusion, linear), the fixed
    /// sample (eri), none (warp, aam).
    #[default]
    Auto,
    /// A training subject of the dataset, by id (ignored by `warp` and `aam`).
    Subject(String),
    /// A sample pair given as images (the user's files; ignored by `warp` and `aam`). Its shape
    /// comes from the sample's own displacement for `eri`, from the model otherwise.
    Given(Arc<Sample>),
}

/// An appearance model trained when first asked for, shared by whoever asks meanwhile.
type AamCell = Arc<OnceLock<Result<Arc<AppearanceModel>, AamError>>>;
/// A sample image by (subject, expression or neutral).
type ImageKey = (String, Option<Expression>);

/// What plans of one model and dataset share: appearance models by the subject they leave out,
/// and (when [`PlanCaches::with_blur_step`] asked for it) prefiltered sample images. Safe to
/// share between threads; every entry is computed once.
#[derive(Debug, Default)]
pub struct PlanCaches {
    aams: Mutex<HashMap<Option<String>, AamCell>>,
    /// σ step of the blurred-sample cache, pixels; `None`: no cache, σ exact.
    blur_step: Option<f32>,
    /// Prefiltered sample images by (subject, expression, σ in steps).
    blurred: Mutex<HashMap<(ImageKey, u32), Arc<RgbaImage>>>,
    /// Sample images loaded ahead ([`PlanCaches::preload`]), used instead of the dataset's.
    loaded: Mutex<HashMap<ImageKey, Arc<RgbaImage>>>,
}

impl PlanCaches {
    /// Caches that also keep prefiltered sample images, with the prefilter σ rounded to `step`
    /// pixels (the evaluation: many targets of about the same size share a sample's blur). Plans
    /// then differ from uncached ones by that rounding.
    pub fn with_blur_step(step: f32) -> PlanCaches {
        PlanCaches { blur_step: Some(step), ..PlanCaches::default() }
    }

    /// Hands the planner an image it would otherwise load (or render) from the dataset.
    pub fn preload(&self, id: &str, expression: Option<Expression>, image: Arc<RgbaImage>) {
        if let Ok(mut loaded) = self.loaded.lock() {
            loaded.insert((id.to_string(), expression), image);
        }
    }

    /// The number of appearance models trained or being trained.
    pub fn num_appearance_models(&self) -> usize {
        self.aams.lock().map_or(0, |m| m.len())
    }
}

/// Builds plans on one model and dataset.
#[derive(Clone, Copy, Debug)]
pub struct Planner<'a> {
    model: &'a Model,
    dataset: &'a Dataset,
    caches: &'a PlanCaches,
    /// The `aam` method's model when given ready (an evaluation fold's).
    appearance: Option<&'a AppearanceModel>,
}

impl<'a> Planner<'a> {
    /// A planner choosing samples from `dataset`, whose subjects `model` was trained on.
    pub fn new(model: &'a Model, dataset: &'a Dataset, caches: &'a PlanCaches) -> Planner<'a> {
        Planner { model, dataset, caches, appearance: None }
    }

    /// The `aam` method uses `appearance` instead of training one per left-out target.
    pub fn with_appearance_model(self, appearance: &'a AppearanceModel) -> Planner<'a> {
        Planner { appearance: Some(appearance), ..self }
    }

    /// The shape model.
    pub fn model(&self) -> &'a Model {
        self.model
    }

    /// The plan of `options.method` for `target`, with the ratio image `sample` names. A face
    /// turned further than [`TURN_LIMIT`] is refused first, from its landmarks alone
    /// ([`PlanError::TurnedTooFar`]); a turned face whose mesh still folds against a sample is
    /// reported by its turn ([`PlanError::Turned`]).
    pub fn plan(
        &self,
        target: &Target,
        options: &PlanOptions,
        sample: &SampleChoice,
    ) -> Result<(SynthesisPlan, PlanInfo), PlanError> {
        refuse_turned(target)?;
        self.plan_any(target, options, sample).map_err(|e| explain_turn(e, target))
    }

    fn plan_any(
        &self,
        target: &Target,
        options: &PlanOptions,
        sample: &SampleChoice,
    ) -> Result<(SynthesisPlan, PlanInfo), PlanError> {
        match (options.method, sample) {
            (Method::Aam, _) => self.aam_plan(target, options),
            (Method::Warp, _) => {
                let (plan, mut info) =
                    build_with_sample(Some(self.model), target, &Sample::none(), options)?;
                info.sample = None;
                Ok((plan, info))
            }
            (_, SampleChoice::Given(sample)) => {
                let model = (options.method != Method::Eri).then_some(self.model);
                build_with_sample(model, target, sample, options)
            }
            (_, SampleChoice::Subject(id)) => {
                let model = (options.method != Method::Eri).then_some(self.model);
                let distance = self.sample_distance(target, id);
                self.plan_with_subject(model, target, id, options, distance)
            }
            (_, SampleChoice::Auto) => {
                let (id, distance) = self.choose_sample(target, options)?;
                self.plan_with_subject(Some(self.model), target, &id, options, distance)
            }
        }
    }

    /// Paper eq. (5) distance d_i = ‖c_target − c_i‖ of training subject `id` to `target`.
    pub fn sample_distance(&self, target: &Target, id: &str) -> Option<f64> {
        let fit = self.model.fit(&target.landmarks).ok()?;
        self.model.sample_distance(&fit.params, id)
    }

    /// The appearance model that leaves `leave_out` out (the target, when it is a training
    /// subject), trained on first use and kept.
    pub fn appearance_model(
        &self,
        leave_out: Option<&str>,
    ) -> Result<Arc<AppearanceModel>, PlanError> {
        let cell = {
            let mut map = self.caches.aams.lock().map_err(|_| PlanError::Sample {
                id: "aam".into(),
                problem: "the appearance models are unavailable (a build panicked)".into(),
            })?;
            map.entry(leave_out.map(str::to_string)).or_default().clone()
        };
        let model = cell.get_or_init(|| {
            let start = std::time::Instant::now();
            let aam = aam::train_from_dataset(self.model, self.dataset, leave_out)?;
            log::info!("trained the appearance model in {:.1} s", start.elapsed().as_secs_f64());
            Ok(Arc::new(aam))
        });
        Ok(model.clone()?)
    }

    /// The sample of the method: eq. (5)'s nearest subject, or the fixed one of `eri`, with its
    /// distance when chosen by shape.
    fn choose_sample(
        &self,
        target: &Target,
        options: &PlanOptions,
    ) -> Result<(String, Option<f64>), PlanError> {
        let (e, id) = (options.expression, target.id.as_deref());
        if options.method == Method::Eri {
            // The fixed sample: the one asked for, or the training subject (other than the
            // target) whose neutral parameters are nearest the mean shape (all zeros).
            if let Some(asked) = &options.eri_sample {
                return Ok((asked.clone(), None));
            }
            let zeros = vec![0.0; self.model.shape_model().num_modes()];
            let chosen = self.model.select_sample(e, &SelectTarget { id, params: &zeros })?;
            return Ok((chosen.id, None));
        }
        let fit = self.model.fit(&target.landmarks)?;
        let chosen = self.model.select_sample(e, &SelectTarget { id, params: &fit.params })?;
        Ok((chosen.id, Some(chosen.distance)))
    }

    fn plan_with_subject(
        &self,
        model: Option<&Model>,
        target: &Target,
        id: &str,
        options: &PlanOptions,
        distance: Option<f64>,
    ) -> Result<(SynthesisPlan, PlanInfo), PlanError> {
        let (sample, options) = self.subject_sample(target, id, options)?;
        let (plan, mut info) = build_with_sample(model, target, &sample, &options)?;
        info.sample = Some(id.to_string());
        info.distance = distance;
        Ok((plan, info))
    }

    /// Training subject `id`'s neutral and expression images as a sample, and the options to
    /// build with: as they are, or (with a blur cache) prefiltered here, σ rounded to the
    /// cache's step and scaled by the sample-to-target face size as `build_with_sample` scales
    /// it, and σ = 0 for the build.
    fn subject_sample(
        &self,
        target: &Target,
        id: &str,
        options: &PlanOptions,
    ) -> Result<(Sample, PlanOptions), PlanError> {
        let e = options.expression;
        let missing = |problem: String| PlanError::Sample { id: id.to_string(), problem };
        let subject = self
            .dataset
            .subject(id)
            .ok_or_else(|| missing(format!("no such subject in {}", self.dataset.name)))?;
        let face =
            subject.expressions.get(&e).ok_or_else(|| missing(format!("has no {e} image")))?;
        let (neutral, expression, options) = match self.caches.blur_step {
            None => (self.image(id, None)?, self.image(id, Some(e))?, options.clone()),
            Some(step) => {
                let scale = ibug68::inter_ocular(&subject.neutral.landmarks).unwrap_or(1.0)
                    / ibug68::inter_ocular(&target.landmarks).unwrap_or(1.0).max(1e-3);
                let steps = (options.sigma * scale / step).round() as u32;
                let sigma = steps as f32 * step;
                let blurred = |x| self.blurred(id, x, steps, sigma);
                (blurred(None)?, blurred(Some(e))?, PlanOptions { sigma: 0.0, ..options.clone() })
            }
        };
        let sample = Sample {
            id: id.to_string(),
            neutral: Arc::unwrap_or_clone(neutral),
            neutral_landmarks: subject.neutral.landmarks.clone(),
            expression: Arc::unwrap_or_clone(expression),
            expression_landmarks: face.landmarks.clone(),
        };
        Ok((sample, options))
    }

    /// A subject's neutral (`None`) or expression image: preloaded, or loaded from the dataset.
    fn image(&self, id: &str, e: Option<Expression>) -> Result<Arc<RgbaImage>, PlanError> {
        let key = (id.to_string(), e);
        if let Some(image) = self.caches.loaded.lock().ok().and_then(|l| l.get(&key).cloned()) {
            return Ok(image);
        }
        let missing = |problem: String| PlanError::Sample { id: id.to_string(), problem };
        let subject = self.dataset.subject(id).ok_or_else(|| missing("no such subject".into()))?;
        let face = match e {
            None => &subject.neutral,
            Some(e) => {
                subject.expressions.get(&e).ok_or_else(|| missing(format!("has no {e} image")))?
            }
        };
        Ok(Arc::new(face.load_image()?))
    }

    /// [`Planner::image`] prefiltered by σ = `steps` · step, from the cache or made and kept.
    fn blurred(
        &self,
        id: &str,
        e: Option<Expression>,
        steps: u32,
        sigma: f32,
    ) -> Result<Arc<RgbaImage>, PlanError> {
        let key = ((id.to_string(), e), steps);
        if let Some(b) = self.caches.blurred.lock().ok().and_then(|c| c.get(&key).cloned()) {
            return Ok(b);
        }
        let source = self.image(id, e)?;
        let b = Arc::new(gaussian_blur(&source, sigma));
        if let Ok(mut cache) = self.caches.blurred.lock() {
            cache.insert(key, b.clone());
        }
        Ok(b)
    }

    /// The `aam` plan (see [`crate::aam`]): drawn between the appearance model's reconstructions,
    /// with the global linear shape and the AAM's own ratio constants.
    fn aam_plan(
        &self,
        target: &Target,
        options: &PlanOptions,
    ) -> Result<(SynthesisPlan, PlanInfo), PlanError> {
        let trained;
        let appearance = match self.appearance {
            Some(given) => given,
            None => {
                trained = self.appearance_model(target.id.as_deref())?;
                &*trained
            }
        };
        let (b0, b1) =
            aam::reconstructions(appearance, &target.image, &target.landmarks, options.expression)?;
        let pasted = Target {
            id: target.id.clone(),
            image: b0.clone(),
            landmarks: target.landmarks.clone(),
        };
        let sample = Sample {
            id: "aam".into(),
            neutral: b0,
            neutral_landmarks: target.landmarks.clone(),
            expression: b1,
            expression_landmarks: target.landmarks.clone(),
        };
        let texture = TextureOptions {
            epsilon: aam::AAM_EPSILON,
            ratio_min: aam::AAM_RATIO_CLAMP.0,
            ratio_max: aam::AAM_RATIO_CLAMP.1,
            ..options.texture
        };
        let linear = PlanOptions {
            method: Method::Linear,
            sigma: 0.0,
            texture,
            skin_gate: false,
            ..options.clone()
        };
        let (mut plan, mut info) = build_with_sample(Some(self.model), &pasted, &sample, &linear)?;
        plan.texture = texture;
        // The reconstructions' ratio is an exact texture change, inside the mouth too.
        plan.mouth = None;
        info.method = Method::Aam;
        info.sample = None;
        Ok((plan, info))
    }
}

/// Turns below this, degrees, are not named in a failure: a mesh that folds on a nearly
/// frontal face is a problem of its landmarks, which the mesh's own message names.
const NAMED_TURN: f32 = 20.0;
/// The turn up to which faces synthesize, degrees, as [`turn::yaw_degrees`] reads it; a face
/// turned further is refused before any plan work. The built-in faces turned on the head
/// cylinder (tests/photos.rs) build every method and expression up to 50°.
pub const TURN_LIMIT: f32 = 50.0;

/// Refuses a face turned further than [`TURN_LIMIT`], from its landmarks alone.
fn refuse_turned(target: &Target) -> Result<(), PlanError> {
    match turn::yaw_degrees(&target.landmarks) {
        Ok(yaw) => refuse_turn(yaw, "its landmarks"),
        Err(_) => Ok(()),
    }
}

/// Refuses a face turned `yaw` degrees ([`turn::HeadTurn`]'s sign) further than [`TURN_LIMIT`];
/// `by` names what the turn was read from ("its landmarks", "the face mesh's pose").
pub fn refuse_turn(yaw: f32, by: &'static str) -> Result<(), PlanError> {
    if yaw.abs() <= TURN_LIMIT {
        return Ok(());
    }
    Err(PlanError::TurnedTooFar { degrees: yaw.abs(), side: turn_side(yaw), limit: TURN_LIMIT, by })
}

/// The side of the image a face turned by `yaw` degrees faces.
fn turn_side(yaw: f32) -> &'static str {
    if yaw > 0.0 { "image's right" } else { "image's left" }
}

/// A mesh that folds on a face turned more than [`NAMED_TURN`] is the turn's doing: say so in
/// degrees.
fn explain_turn(e: PlanError, target: &Target) -> PlanError {
    let PlanError::Mesh { what, .. } = &e else { return e };
    let what = match what.strip_prefix("sample '").and_then(|w| w.split('\'').next()) {
        Some(sample) => format!("the frontal sample '{sample}'"),
        None => "its own shape".to_string(),
    };
    match turn::yaw_degrees(&target.landmarks) {
        Ok(yaw) if yaw.abs() > NAMED_TURN => {
            PlanError::Turned { degrees: yaw.abs(), side: turn_side(yaw), what, limit: TURN_LIMIT }
        }
        _ => e,
    }
}

/// The plan of `options.method` for `target` with the sample the method chooses by itself,
/// on fresh caches: what one plan alone needs (tests, the benchmark). The `aam` method trains
/// its appearance model here, every call.
pub fn build(
    model: &Model,
    dataset: &Dataset,
    target: &Target,
    options: &PlanOptions,
) -> Result<(SynthesisPlan, PlanInfo), PlanError> {
    Planner::new(model, dataset, &PlanCaches::default()).plan(target, options, &SampleChoice::Auto)
}
