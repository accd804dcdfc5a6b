//! The desktop viewer and the expression slider demo: the only module that uses egui/eframe.
//!
//! `facefuse view` opens a window on the built-in synthetic faces (or a dataset, a model file,
//! a face from files): the face large in the middle, drawn by the export's own wgpu pipeline
//! into a texture that egui shows ([`gpu`]), controls grouped in a side panel (shown from a
//! texture while it does not change, [`panel_cache`]), the φ slider with play/pause below.
//! Dragging φ (or a mix's slider) writes the uniforms only; a plan is rebuilt only when the target, expression, method or
//! sample changes ([`slots`]), on a worker thread while the window goes on ([`plans`]).
//! `facefuse demo` shows one face in all six expressions, driven by one slider.
//!
//! Keys: 1–6 pick the expression (anger, disgust, fear, happy, sadness, surprise; 7 contempt where
//! the dataset has it), space plays.
//! Bad files show a message in the window and leave the current face in place.
//!
//! For tests and measurements, `--exit-after-frames N` closes the window N frames after its plans
//! are built (with vsync off, so the frame-time report is the cost of a frame) and
//! `--screenshot FILE` saves the window as a PNG first.

pub mod app;
pub mod cycle;
pub mod editor;
pub mod export_job;
pub mod forms;
pub mod frames;
pub mod gpu;
pub mod keys;
pub mod mix;
pub mod overlay;
pub mod panel_cache;
pub mod plans;
pub mod slots;
pub mod state;
pub mod targets;
pub mod zoom;

use std::path::PathBuf;

pub use app::Viewer;
pub use frames::{AutoExit, FrameStats, Outcome};
pub use keys::{PlanKey, SampleKey, TargetKey};
pub use overlay::Overlays;
pub use state::{Message, ViewState};

use crate::dataset::{Dataset, DatasetError};
use crate::expression::Expression;
use crate::locate::Finder;
use crate::model::{Model, ModelError, ModelFileError, TrainOptions};
use crate::plan::Method;
use crate::plan::planner::{PlanCaches, Planner};

/// What the viewer opens with (`facefuse view`'s options, with their defaults).
#[derive(Clone, Debug, PartialEq)]
pub struct ViewOptions {
    /// Dataset folder (or its manifest.json); `None`: the built-in synthetic faces.
    pub dataset: Option<PathBuf>,
    /// A trained model file; `None`: train on the dataset at start.
    pub model: Option<PathBuf>,
    /// A face to open as the target.
    pub target: Option<FaceSource>,
    /// Side in pixels of the built-in new face, the default target.
    pub face_size: u32,
    /// The expression shown first.
    pub expression: Expression,
    /// The method shown first.
    pub method: Method,
    /// A second method shown beside the first.
    pub compare: Option<Method>,
    /// Start in the mix mode with these intensities (expressions the model has).
    pub mix: Option<Vec<(Expression, f32)>>,
    /// Start with φ playing (ping-pong).
    pub play: bool,
    /// Start at this φ in [0, 1].
    pub phi: f32,
    /// Show the landmarks, the mesh and the ratio image over the face.
    pub overlays: bool,
    /// Open in the landmark editor, once the face is there.
    pub edit_landmarks: bool,
    /// How the editor's "fit again" finds the landmarks.
    pub finder: Finder,
    /// Close the window this many frames after its plans are built (tests, measurements).
    pub exit_after_frames: Option<u64>,
    /// The window's size in points.
    pub window_size: (u32, u32),
    /// With `exit_after_frames`: save the window as PNG at that frame, then close.
    pub screenshot: Option<PathBuf>,
    /// Switch to the next expression (and method) every this many seconds (soak runs).
    pub cycle_plans: Option<f32>,
}

/// Where the viewer's first face comes from.
#[derive(Clone, Debug, PartialEq)]
pub enum FaceSource {
    /// An image and its 68-landmark file.
    Files(PathBuf, PathBuf),
    /// An image and the landmarks found in it, kept in memory: nothing is written beside the
    /// photo unless the landmark editor saves (its default name is beside the photo,
    /// `STEM-edited.pts`).
    Found(PathBuf, crate::landmarks::Shape),
}

impl Default for ViewOptions {
    /// A bare `facefuse view`: the built-in new face, happy, fusion, at φ = 1.
    fn default() -> Self {
        ViewOptions {
            dataset: None,
            model: None,
            target: None,
            face_size: crate::canonical::CANONICAL_SIZE,
            expression: Expression::Happy,
            method: Method::Fusion,
            compare: None,
            mix: None,
            play: false,
            phi: 1.0,
            overlays: false,
            edit_landmarks: false,
            finder: Finder::default(),
            exit_after_frames: None,
            window_size: DEFAULT_WINDOW,
            screenshot: None,
            cycle_plans: None,
        }
    }
}

/// The smallest window the controls fit in, points.
pub const MIN_WINDOW: (u32, u32) = (720, 480);
/// The window's size unless asked otherwise, points.
pub const DEFAULT_WINDOW: (u32, u32) = (1280, 800);
/// Sides of the built-in new face the viewer takes, pixels.
pub const FACE_SIZES: std::ops::RangeInclusive<u32> = 64..=2048;

/// The viewer's data: the dataset samples come from and the model trained on it.
#[derive(Debug)]
pub struct Session {
    /// Where samples come from.
    pub dataset: Dataset,
    /// The shape model.
    pub model: Model,
    /// Side of the built-in new face, pixels.
    pub new_face_size: u32,
    /// How the landmark editor's "fit again" finds the landmarks.
    pub finder: Finder,
    /// What the plans of this session share (appearance models).
    caches: PlanCaches,
}

impl Session {
    /// A session on `dataset` and the `model` trained on it.
    pub fn new(dataset: Dataset, model: Model, new_face_size: u32) -> Session {
        let finder = Finder::default();
        Session { dataset, model, new_face_size, finder, caches: PlanCaches::default() }
    }

    /// The planner of this session's plans.
    pub fn planner(&self) -> Planner<'_> {
        Planner::new(&self.model, &self.dataset, &self.caches)
    }

    /// The built-in dataset and a model trained on it.
    pub fn builtin() -> Result<Session, ViewerError> {
        let dataset = Dataset::builtin();
        let model = Model::train(&dataset.training_subjects(), &TrainOptions::default())?;
        Ok(Session::new(dataset, model, crate::canonical::CANONICAL_SIZE))
    }

    /// The data `args` name.
    pub fn from_options(args: &ViewOptions) -> Result<Session, ViewerError> {
        let dataset = match &args.dataset {
            Some(dir) => Dataset::open(dir)?,
            None => Dataset::builtin(),
        };
        let model = match &args.model {
            Some(path) => Model::load(path)?,
            None => Model::train(&dataset.training_subjects(), &TrainOptions::default())?,
        };
        Ok(Session { finder: args.finder, ..Session::new(dataset, model, args.face_size) })
    }
}

/// What can stop the viewer.
#[derive(Debug, thiserror::Error)]
pub enum ViewerError {
    /// The dataset could not be read.
    #[error(transparent)]
    Dataset(#[from] DatasetError),
    /// Training the model failed.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// The model file could not be read.
    #[error(transparent)]
    ModelFile(#[from] ModelFileError),
    /// The face given on the command line could not be opened.
    #[error("{0}")]
    Target(String),
    /// No display to open a window on.
    #[error("{}", headless_hint())]
    NoDisplay,
    /// The window could not open or run. (eframe's error holds winit and wgpu errors that are
    /// not all `Send + Sync`, so it is kept as text.)
    #[error("the viewer window failed: {0}")]
    Window(String),
    /// The run ended with errors (a screenshot that could not be written).
    #[error("{0}")]
    Run(String),
    /// `--mix` names an expression the model has no faces of.
    #[error(
        "--mix names {0}, which the model has no faces of (contempt needs a dataset with it, such as a CK+ import)"
    )]
    MixExpression(Expression),
}

/// Whether a display is there to open a window on (eframe here is built for X11: `DISPLAY`).
pub fn has_display() -> bool {
    if cfg!(any(target_os = "windows", target_os = "macos")) {
        return true;
    }
    std::env::var_os("DISPLAY").is_some_and(|d| !d.is_empty())
}

/// What to say where no window can open.
pub fn headless_hint() -> String {
    "no display to open the viewer on (DISPLAY is not set). To export headless, run e.g.\n  \
     facefuse export --out frames/            (the paper's figure 5: happy and surprise)\n  \
     facefuse export --expression all --frames 12 --out frames/\n\
     See `facefuse export --help`; `facefuse view` opens the viewer where a display exists."
        .to_string()
}

/// Which window to open.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// The viewer.
    View,
    /// The six-expression demo.
    Demo,
}

/// What a finished run measured.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RunReport {
    /// With `--exit-after-frames`: mean and 95th-percentile frame interval (ms) and the number of
    /// frames with the plans built, leaving out the first ten.
    pub frame_time: Option<(f64, f64, usize)>,
    /// How often the side panel was shown from its cache, and rendered into it.
    pub controls: panel_cache::CacheStats,
}

/// The mix mode's sliders for `mix`; an expression the model (`trained`) has no faces of is
/// refused.
fn sliders_of(
    mix: &[(Expression, f32)],
    trained: &[Expression],
) -> Result<[f32; mix::NUM_SLIDERS], ViewerError> {
    let mut sliders = [0.0; mix::NUM_SLIDERS];
    for &(e, w) in mix {
        let slider = Expression::EVERY.iter().position(|&x| x == e);
        match slider.filter(|_| trained.contains(&e)) {
            Some(i) => sliders[i] = w,
            None => return Err(ViewerError::MixExpression(e)),
        }
    }
    Ok(sliders)
}

/// Opens the viewer (or the demo) and blocks until its window closes.
pub fn run(args: &ViewOptions, mode: Mode) -> Result<RunReport, ViewerError> {
    if !has_display() {
        return Err(ViewerError::NoDisplay);
    }
    let session = Session::from_options(args)?;
    let stem =
        |i: &PathBuf| i.file_stem().map_or("face".into(), |s| s.to_string_lossy().into_owned());
    let target = match &args.target {
        Some(FaceSource::Files(i, l)) => {
            Some((stem(i), targets::read_face(i, l).map_err(ViewerError::Target)?, l.clone()))
        }
        Some(FaceSource::Found(i, shape)) => {
            let image = crate::io::read_image(i).map_err(|e| ViewerError::Target(e.to_string()))?;
            let target = crate::plan::Target { id: None, image, landmarks: shape.clone() };
            // The file the editor's Save names by default: beside the photo, never written
            // unasked.
            Some((stem(i), target, i.with_extension("pts")))
        }
        None => None,
    };
    let state = ViewState {
        expression: args.expression,
        method: args.method,
        compare: args.compare,
        playing: args.play,
        phi: args.phi.clamp(0.0, 1.0),
        overlays: Overlays { landmarks: args.overlays, mesh: args.overlays, ratio: args.overlays },
        demo: mode == Mode::Demo,
        mix: args
            .mix
            .as_deref()
            .map(|m| sliders_of(m, &session.model.expressions()))
            .transpose()?,
        ..ViewState::default()
    };
    let auto_exit =
        AutoExit { after_frames: args.exit_after_frames, screenshot: args.screenshot.clone() };
    let measuring = auto_exit.after_frames.is_some();
    let cycle = args.cycle_plans;
    let edit = args.edit_landmarks;
    let outcome = std::sync::Arc::new(std::sync::Mutex::new(None));
    let slot = outcome.clone();
    let mut options = eframe::NativeOptions {
        viewport: egui::ViewportBuilder::default()
            .with_title(if mode == Mode::Demo { "facefuse demo" } else { "facefuse" })
            .with_inner_size([args.window_size.0 as f32, args.window_size.1 as f32])
            .with_min_inner_size([MIN_WINDOW.0 as f32, MIN_WINDOW.1 as f32])
            .with_drag_and_drop(true),
        // No dithering: the window shows the face's bytes as the export writes them (egui
        // dithers whatever it draws, images included), and on a software rasterizer the noise
        // costs about a tenth of a frame.
        dithering: false,
        ..Default::default()
    };
    if measuring {
        // Frames as fast as they come, so the intervals are the cost of a frame, not vsync's.
        crate::render::present_without_vsync(&mut options);
    }
    let title = if mode == Mode::Demo { "facefuse demo" } else { "facefuse" };
    eframe::run_native(
        title,
        options,
        Box::new(move |cc| {
            let render_state = crate::render::WindowGpu::from_creation_context(cc)
                .ok_or("eframe started without a wgpu renderer")?;
            let mut viewer = Viewer::new(render_state, session, state);
            if let Some((name, t, landmarks)) = target {
                viewer.add_target(name, t, Some(landmarks));
            }
            if edit {
                viewer.open_editor_when_ready();
            }
            if let Some(secs) = cycle {
                viewer.set_cycle(cycle::PlanCycle::new(std::time::Duration::from_secs_f32(secs)));
            }
            if let Ok(mut s) = slot.lock() {
                *s = Some(viewer.set_auto_exit(auto_exit));
            }
            Ok(Box::new(viewer))
        }),
    )
    .map_err(|e| ViewerError::Window(e.to_string()))?;
    let mut report = RunReport::default();
    let outcome = outcome.lock().ok().and_then(|mut o| o.take());
    if let Some(outcome) = outcome
        && let Ok(o) = outcome.lock()
    {
        report.frame_time = o.stats.summary(10);
        report.controls = o.controls;
        if !o.errors.is_empty() {
            return Err(ViewerError::Run(o.errors.join("; ")));
        }
    }
    Ok(report)
}
