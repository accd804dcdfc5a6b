//! The native side of `facefuse.Synthesizer` and `facefuse.Plan`: the model, dataset and device
//! of a session, plans built by the library's planner, frames rendered by its renderers. The
//! GIL is released while landmarks are found, plans built and frames rendered.

use std::path::PathBuf;
use std::str::FromStr as _;

use facefuse::dataset::Dataset;
use facefuse::expression::Expression;
use facefuse::landmarks::Shape;
use facefuse::locate::{self, Finder};
use facefuse::model::{Model, TrainOptions};
use facefuse::plan::mouth::MouthChoice;
use facefuse::plan::planner::{PlanCaches, Planner, SampleChoice, refuse_turn};
use facefuse::plan::{Method, Mix, PlanOptions, SynthesisPlan, Target};
use facefuse::render::{Backend, GpuContext, OffscreenRenderer, RenderError, cpu};
use facefuse::timeline::{Timeline, TimelineFile};
use image::RgbaImage;
use numpy::PyReadonlyArray2;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert::{self, Photo};
use crate::error::{self, input};

/// A session: the shape model, the samples, the device, and the caches plans share.
#[pyclass(module = "facefuse._facefuse", name = "_Synthesizer", frozen)]
pub struct Synthesizer {
    model: Model,
    dataset: Dataset,
    caches: PlanCaches,
    /// The model that finds landmarks (its shape model fits the face mesh's points).
    finder_model: Model,
    backend: Backend,
    gpu: Option<GpuContext>,
}

#[pymethods]
impl Synthesizer {
    #[new]
    #[pyo3(signature = (model=None, dataset=None, backend="auto"))]
    fn new(
        py: Python<'_>,
        model: Option<PathBuf>,
        dataset: Option<PathBuf>,
        backend: &str,
    ) -> PyResult<Synthesizer> {
        let backend = Backend::ALL.into_iter().find(|b| b.name() == backend).ok_or_else(|| {
            input(format!("backend must be one of auto, gpu, cpu, not '{backend}'"))
        })?;
        if let Some(path) = &model {
            error::must_exist("model file", path)?;
        }
        if let Some(path) = &dataset {
            error::must_exist("dataset", path)?;
        }
        py.detach(|| {
            let dataset = match &dataset {
                Some(path) => Dataset::open(path).map_err(|e| error::other(&e))?,
                None => Dataset::builtin(),
            };
            let model = match &model {
                Some(path) => Model::load(path).map_err(|e| error::other(&e))?,
                None => Model::train(&dataset.training_subjects(), &TrainOptions::default())
                    .map_err(|e| error::other(&e))?,
            };
            let finder_model = locate::builtin().map_err(|e| error::other(&e))?;
            let gpu = GpuContext::for_backend(backend).map_err(|e| error::other(&e))?;
            Ok(Synthesizer {
                model,
                dataset,
                caches: PlanCaches::default(),
                finder_model,
                backend,
                gpu,
            })
        })
    }

    /// The expressions this session synthesizes.
    #[getter]
    fn expressions(&self) -> Vec<&'static str> {
        self.model.expressions().iter().map(|e| e.name()).collect()
    }

    /// Whether frames come from the GPU (else the CPU reference renderer).
    #[getter]
    fn gpu(&self) -> bool {
        self.gpu.is_some()
    }

    /// The 68 landmarks of face `face` (from 1, largest first; `None`: the largest) of `image`,
    /// 0-based pixels.
    #[pyo3(signature = (image, face=None))]
    fn landmarks<'py>(
        &self,
        py: Python<'py>,
        image: &Bound<'py, PyAny>,
        face: Option<usize>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let photo = Photo::from_python(image)?;
        let face = match face {
            Some(0) => return Err(input("face counts from 1 (the largest face)")),
            f => f.map(|k| k - 1),
        };
        let shape = py.detach(|| self.find(&photo, face))?;
        Ok(convert::points(py, &shape))
    }

    /// A plan of `image` in the expressions `parts` (name, intensity at φ = 1), ready to render.
    #[pyo3(signature = (image, parts, landmarks=None, method="fusion", mouth="auto"))]
    fn plan(
        &self,
        py: Python<'_>,
        image: &Bound<'_, PyAny>,
        parts: Vec<(String, f32)>,
        landmarks: Option<PyReadonlyArray2<'_, f64>>,
        method: &str,
        mouth: &str,
    ) -> PyResult<Plan> {
        let photo = Photo::from_python(image)?;
        let given = landmarks.map(|l| convert::landmarks(&l, &photo)).transpose()?;
        let options = self.options(method, mouth)?;
        let mut expressions = Vec::with_capacity(parts.len());
        let mut full = Vec::with_capacity(parts.len());
        for (name, w) in &parts {
            expressions.push(self.expression(name)?);
            if !(0.0..=1.0).contains(w) {
                return Err(input(format!("the intensity of {name} is {w}; it must be in [0, 1]")));
            }
            full.push(*w);
        }
        if expressions.is_empty() {
            return Err(input("no expression given"));
        }
        py.detach(|| {
            let built = self.build(&photo, given, &expressions, full, &options)?;
            Plan::new(self, built, photo.channels)
        })
    }
}

impl Synthesizer {
    /// The landmarks found in `photo`, refused where the face mesh sees the head turned further
    /// than synthesis goes.
    fn find(&self, photo: &Photo, face: Option<usize>) -> PyResult<Shape> {
        let located =
            locate::locate(&photo.image, &photo.name, &self.finder_model, face, Finder::Mesh)
                .map_err(|e| error::other(&e))?;
        if let Some(seen) = &located.mesh {
            refuse_turn(seen.pose.yaw.to_degrees(), "the face mesh's pose").map_err(|e| {
                error::raise(
                    error::Kind::Other,
                    format!("cannot synthesize the face found in {}: {e}", photo.name.display()),
                )
            })?;
        }
        Ok(located.found.shape)
    }

    fn expression(&self, name: &str) -> PyResult<Expression> {
        let e = Expression::from_str(name).map_err(|e| input(e.to_string()))?;
        let trained = self.model.expressions();
        if !trained.contains(&e) {
            let names: Vec<&str> = trained.iter().map(|e| e.name()).collect();
            return Err(input(format!(
                "{} has no {e} faces (its expressions: {})",
                self.dataset.name,
                names.join(", ")
            )));
        }
        Ok(e)
    }

    fn options(&self, method: &str, mouth: &str) -> PyResult<PlanOptions> {
        let method = Method::EVERY.into_iter().find(|m| m.name() == method).ok_or_else(|| {
            let names: Vec<&str> = Method::EVERY.iter().map(|m| m.name()).collect();
            input(format!("unknown method '{method}' (expected one of: {})", names.join(", ")))
        })?;
        let mouth = MouthChoice::ALL.into_iter().find(|m| m.name() == mouth).ok_or_else(|| {
            input(format!("mouth must be one of auto, own, sample, not '{mouth}'"))
        })?;
        let mut options = PlanOptions::new(method, Expression::Happy);
        options.mouth = mouth;
        Ok(options)
    }

    /// The plans of `expressions` for `photo` (its landmarks `given`, or found).
    fn build(
        &self,
        photo: &Photo,
        given: Option<Shape>,
        expressions: &[Expression],
        mut full: Vec<f32>,
        options: &PlanOptions,
    ) -> PyResult<Built> {
        let landmarks = match given {
            Some(shape) => shape,
            None => self.find(photo, None)?,
        };
        let target = Target { id: None, image: photo.image.clone(), landmarks };
        let planner = Planner::new(&self.model, &self.dataset, &self.caches);
        let mut plans = Vec::with_capacity(expressions.len());
        let mut infos = Vec::with_capacity(expressions.len());
        for &e in expressions {
            let options = PlanOptions { expression: e, ..options.clone() };
            let (plan, info) = planner
                .plan(&target, &options, &SampleChoice::Auto)
                .map_err(|err| error::other(&err))?;
            plans.push(plan);
            infos.push(info);
        }
        let keep = Mix::new(&plans).map_err(|e| error::other(&e))?.unfolded(&mut full);
        Ok(Built { plans, full, keep, infos, landmarks: target.landmarks })
    }
}

/// A target's plans, built.
struct Built {
    plans: Vec<SynthesisPlan>,
    /// The intensities of the parts at φ = 1, scaled back where together they would fold the
    /// mesh.
    full: Vec<f32>,
    /// The share of the mix kept (1 for one expression).
    keep: f32,
    /// What each plan was built from.
    infos: Vec<facefuse::plan::PlanInfo>,
    /// The target's landmarks, given or found.
    landmarks: Shape,
}

/// What renders a plan's frames: the GPU's offscreen renderer (uploaded once), or the CPU
/// reference (which bakes the ratio for each frame).
enum Renderer {
    Gpu(Box<OffscreenRenderer>),
    Cpu,
}

/// A target's plans in one or more expressions, built once: each frame is a render.
#[pyclass(module = "facefuse._facefuse", name = "_Plan")]
pub struct Plan {
    built: Built,
    channels: usize,
    renderer: Renderer,
}

impl Plan {
    fn new(session: &Synthesizer, built: Built, channels: usize) -> PyResult<Plan> {
        let renderer = match &session.gpu {
            None => Renderer::Cpu,
            Some(ctx) => match OffscreenRenderer::new(
                ctx,
                &Mix::new(&built.plans).map_err(|e| error::other(&e))?,
            ) {
                Ok(r) => Renderer::Gpu(Box::new(r)),
                // As the CLI does under --backend auto: a photo past the GPU's textures renders
                // on the CPU.
                Err(RenderError::TextureSize { .. }) if session.backend == Backend::Auto => {
                    Renderer::Cpu
                }
                Err(e) => return Err(error::other(&e)),
            },
        };
        Ok(Plan { built, channels, renderer })
    }

    /// The frame at `weights`, one per part, each in [0, 1].
    fn frame(&mut self, weights: &[f32]) -> PyResult<RgbaImage> {
        let plans = &self.built.plans;
        facefuse::plan::mix::check_weights(plans.len(), weights)
            .map_err(|e| input(e.to_string()))?;
        match &mut self.renderer {
            Renderer::Gpu(r) => r.render(weights),
            Renderer::Cpu => {
                let mix = Mix::new(plans).map_err(|e| error::other(&e))?;
                cpu::render(&mix, weights)
            }
        }
        .map_err(|e| error::other(&e))
    }
}

#[pymethods]
impl Plan {
    /// The frame at intensity `phi` ∈ [0, 1] (each part at `phi` times its intensity).
    #[pyo3(signature = (phi=1.0))]
    fn render<'py>(&mut self, py: Python<'py>, phi: f32) -> PyResult<Bound<'py, PyAny>> {
        if !(0.0..=1.0).contains(&phi) {
            return Err(input(format!("phi must be in [0, 1], got {phi}")));
        }
        let weights: Vec<f32> = self.built.full.iter().map(|w| w * phi).collect();
        let image = py.detach(|| self.frame(&weights))?;
        Ok(convert::to_array(py, image, self.channels))
    }

    /// The frame at `weights`, one intensity per expression of the plan, scaled back as a whole
    /// where together they would fold the mesh.
    fn render_weights<'py>(
        &mut self,
        py: Python<'py>,
        mut weights: Vec<f32>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let parts: Vec<&SynthesisPlan> = self.built.plans.iter().collect();
        facefuse::plan::mix::check_weights(parts.len(), &weights)
            .map_err(|e| input(e.to_string()))?;
        // The parts were checked to be one mix when the plan was built.
        facefuse::plan::mix::unfold(&parts, &mut weights);
        let image = py.detach(|| self.frame(&weights))?;
        Ok(convert::to_array(py, image, self.channels))
    }

    /// What each expression's plan was built from: method, expression, sample, distance.
    #[getter]
    fn info<'py>(&self, py: Python<'py>) -> PyResult<Vec<Bound<'py, PyDict>>> {
        self.built
            .infos
            .iter()
            .map(|i| {
                let d = PyDict::new(py);
                d.set_item("method", i.method.name())?;
                d.set_item("expression", i.expression.name())?;
                d.set_item("sample", i.sample.clone())?;
                d.set_item("distance", i.distance)?;
                d.set_item("warnings", i.warnings.clone())?;
                Ok(d)
            })
            .collect()
    }

    /// The share of a mix kept so that it does not fold the face's mesh at φ = 1 (1: all).
    #[getter]
    fn kept(&self) -> f32 {
        self.built.keep
    }

    /// Whether frames come from the GPU.
    #[getter]
    fn gpu(&self) -> bool {
        matches!(self.renderer, Renderer::Gpu(_))
    }

    /// The target's landmarks the plan was built on (0-based pixels).
    #[getter]
    fn landmarks<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        convert::points(py, &self.built.landmarks)
    }
}

/// A timeline as Python takes it: frames per second, its expressions, the intensities of each
/// frame.
type TimelineFrames = (f32, Vec<&'static str>, Vec<Vec<f32>>);

/// A timeline's frames from its JSON text.
#[pyfunction]
pub fn _timeline_frames(json: &str) -> PyResult<TimelineFrames> {
    let file: TimelineFile = serde_json::from_str(json)
        .map_err(|e| input(format!("timeline: {e} (line and column count from 1)")))?;
    let timeline = Timeline::new(&file).map_err(|e| input(format!("timeline: {e}")))?;
    let frames = (0..timeline.num_frames()).map(|i| timeline.frame(i)).collect();
    Ok((timeline.fps, timeline.expressions.iter().map(|e| e.name()).collect(), frames))
}
