//! The desktop viewer and the expression slider demo: the only module that uses egui/eframe.
//!
//! `facefuse view` opens a window on the built-in synthetic faces (or a dataset, a model file,
//! a face from files): the face large in the middle, drawn by the export's own wgpu pipeline
//! into a texture that egui shows ([`gpu`]), controls grouped in a side panel (shown from a
//! texture while it does not change, [`panel_cache`]), the φ slider with play/pause below.
//! Dragging φ writes one uniform; a plan is rebuilt only when the target, expression, method or
//! sample changes ([`app`]), on a worker thread while the window goes on ([`plans`]).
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
pub mod export_job;
pub mod gpu;
pub mod overlay;
pub mod panel_cache;
pub mod plans;

use std::path::PathBuf;

pub use app::{
    AutoExit, FrameStats, Message, Outcome, PlanKey, SampleChoice, TargetKey, ViewState, Viewer,
};
pub use overlay::Overlays;

use crate::dataset::{Dataset, DatasetError};
use crate::expression::Expression;
use crate::model::{Model, ModelError, ModelFileError, TrainOptions};
use crate::plan::Method;

/// `facefuse view`: the viewer.
#[derive(Clone, Debug, clap::Args)]
pub struct ViewArgs {
    /// Dataset folder (or its manifest.json). Default: the built-in synthetic faces.
    #[arg(long, value_name = "DIR")]
    pub dataset: Option<PathBuf>,
    /// A trained model file (default: train on the dataset at start, which takes milliseconds).
    #[arg(long, value_name = "FILE")]
    pub model: Option<PathBuf>,
    /// Open this face image (PNG or JPEG) as the target, with --target-landmarks.
    #[arg(long, value_name = "IMG", requires = "target_landmarks")]
    pub target: Option<PathBuf>,
    /// The target's 68 landmarks (.pts, 1-based, or .json).
    #[arg(long, value_name = "PTS", requires = "target")]
    pub target_landmarks: Option<PathBuf>,
    /// Side in pixels of the built-in new face (s080), the default target.
    #[arg(long, value_name = "PX", default_value_t = crate::synth::CANONICAL_SIZE, value_parser = clap::value_parser!(u32).range(64..=2048))]
    pub face_size: u32,
    /// The expression shown first.
    #[arg(long, default_value = "happy")]
    pub expression: Expression,
    /// The method shown first.
    #[arg(long, value_enum, default_value = "fusion")]
    pub method: Method,
    /// Show a second method beside the first (paper figs. 3 and 4).
    #[arg(long, value_enum, value_name = "METHOD")]
    pub compare: Option<Method>,
    /// Start with φ playing (ping-pong).
    #[arg(long)]
    pub play: bool,
    /// Start at this φ in [0, 1].
    #[arg(long, default_value_t = 1.0, value_name = "X")]
    pub phi: f32,
    /// Show the landmarks, the mesh and the ratio image over the face.
    #[arg(long)]
    pub overlays: bool,
    /// Close the window N frames after its plans are built (tests, measurements); prints the
    /// frame times.
    #[arg(long, value_name = "N")]
    pub exit_after_frames: Option<u64>,
    /// The window's size in points, WIDTHxHEIGHT.
    #[arg(long, value_name = "WxH", default_value = "1280x800", value_parser = parse_window_size)]
    pub window_size: (u32, u32),
    /// With --exit-after-frames: save the window as PNG at that frame, then close.
    #[arg(long, value_name = "FILE", requires = "exit_after_frames")]
    pub screenshot: Option<PathBuf>,
}

/// The smallest window the controls fit in, points.
pub const MIN_WINDOW: (u32, u32) = (720, 480);

/// Parses `--window-size` (`1280x800`).
fn parse_window_size(text: &str) -> Result<(u32, u32), String> {
    let bad = || format!("'{text}' is not a window size like 1280x800");
    let (w, h) = text.split_once(['x', 'X', '×']).ok_or_else(bad)?;
    let (w, h): (u32, u32) =
        (w.trim().parse().map_err(|_| bad())?, h.trim().parse().map_err(|_| bad())?);
    if w < MIN_WINDOW.0 || h < MIN_WINDOW.1 || w > 16_384 || h > 16_384 {
        return Err(format!(
            "window size {w}x{h} is outside {}x{} … 16384x16384",
            MIN_WINDOW.0, MIN_WINDOW.1
        ));
    }
    Ok((w, h))
}

impl ViewArgs {
    /// The options of a bare `facefuse view` (what `facefuse` with no subcommand opens).
    pub fn defaults() -> Result<ViewArgs, clap::Error> {
        use clap::{Args as _, FromArgMatches as _};
        let matches =
            ViewArgs::augment_args(clap::Command::new("view")).try_get_matches_from(["view"])?;
        ViewArgs::from_arg_matches(&matches)
    }
}

/// `facefuse demo`: one face in all six expressions at once, one slider.
#[derive(Clone, Debug, clap::Args)]
pub struct DemoArgs {
    /// The viewer's options.
    #[command(flatten)]
    pub view: ViewArgs,
}

/// The viewer's data: the dataset samples come from and the model trained on it.
#[derive(Debug)]
pub struct Session {
    /// Where samples come from.
    pub dataset: Dataset,
    /// The shape model.
    pub model: Model,
    /// Side of the built-in new face, pixels.
    pub new_face_size: u32,
}

impl Session {
    /// The built-in dataset and a model trained on it.
    pub fn builtin() -> Result<Session, ViewerError> {
        let dataset = Dataset::builtin();
        let model = Model::train(&dataset.training_subjects(), &TrainOptions::default())?;
        Ok(Session { dataset, model, new_face_size: crate::synth::CANONICAL_SIZE })
    }

    /// The data `args` name.
    pub fn from_args(args: &ViewArgs) -> Result<Session, ViewerError> {
        let dataset = match &args.dataset {
            Some(dir) => Dataset::open(dir)?,
            None => Dataset::builtin(),
        };
        let model = match &args.model {
            Some(path) => Model::load(path)?,
            None => Model::train(&dataset.training_subjects(), &TrainOptions::default())?,
        };
        Ok(Session { dataset, model, new_face_size: args.face_size })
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

/// Opens the viewer (or the demo) and blocks until its window closes.
pub fn run(args: &ViewArgs, mode: Mode) -> Result<RunReport, ViewerError> {
    if !has_display() {
        return Err(ViewerError::NoDisplay);
    }
    let session = Session::from_args(args)?;
    let target = match (&args.target, &args.target_landmarks) {
        (Some(i), Some(l)) => {
            let name = i.file_stem().map_or("face".into(), |s| s.to_string_lossy().into_owned());
            Some((name, app::read_face(i, l).map_err(ViewerError::Target)?))
        }
        _ => None,
    };
    let state = ViewState {
        expression: args.expression,
        method: args.method,
        compare: args.compare,
        playing: args.play,
        phi: args.phi.clamp(0.0, 1.0),
        overlays: Overlays { landmarks: args.overlays, mesh: args.overlays, ratio: args.overlays },
        demo: mode == Mode::Demo,
        ..ViewState::default()
    };
    let auto_exit =
        AutoExit { after_frames: args.exit_after_frames, screenshot: args.screenshot.clone() };
    let measuring = auto_exit.after_frames.is_some();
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
            if let Some((name, t)) = target {
                viewer.add_target(name, t);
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bare_view_defaults_to_the_built_in_face() {
        let args = ViewArgs::defaults().unwrap();
        assert_eq!(args.expression, Expression::Happy);
        assert_eq!(args.method, Method::Fusion);
        assert_eq!(args.face_size, crate::synth::CANONICAL_SIZE);
        assert!(args.target.is_none() && args.exit_after_frames.is_none());
        assert_eq!(args.window_size, (1280, 800));
    }

    #[test]
    fn window_sizes_parse_and_bad_ones_say_why() {
        assert_eq!(parse_window_size("960x640"), Ok((960, 640)));
        assert_eq!(parse_window_size("1920×1080"), Ok((1920, 1080)));
        assert_eq!(
            parse_window_size("big"),
            Err("'big' is not a window size like 1280x800".into())
        );
        assert_eq!(
            parse_window_size("300x200"),
            Err("window size 300x200 is outside 720x480 … 16384x16384".into())
        );
    }
}
