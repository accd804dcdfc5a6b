//! The viewer's state and its egui UI: [`Viewer`].
//!
//! All state a user can change lives in [`ViewState`] (public, so tests set it directly). Each
//! frame [`Viewer::ui`] first reconciles the plans with the state — a plan is rebuilt only when
//! its target, expression, method or sample changed ([`PlanKey`]), on a worker thread, the old
//! face staying on screen until the new one is there — then draws. φ is not part of
//! any key: moving it changes the face's uniform and redraws its changing triangles, nothing else.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::Instant;

use egui::{Color32, RichText, Vec2};

use super::Session;
use super::export_job::ExportJob;
use super::gpu::{self, Slot};
use super::overlay::{self, Overlays, ScreenFromImage};
use super::panel_cache::PanelCache;
use super::plans::Builder;
use crate::expression::Expression;
use crate::io;
use crate::landmarks::pts::Origin;
use crate::plan::{Method, PlanInfo, SynthesisPlan, Target};
use crate::render::WindowGpu;

/// The face a plan is built for.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub enum TargetKey {
    /// The built-in face outside the training set (`facefuse export`'s default).
    NewFace,
    /// A dataset subject (never its own sample).
    Subject(String),
    /// The n-th face opened from files.
    File(usize),
}

/// Where the ratio image comes from.
#[derive(Clone, Debug, Default, PartialEq, Eq, Hash)]
pub enum SampleChoice {
    /// The method's own choice: the shape-nearest subject (paper eq. 5), or eri's fixed one.
    #[default]
    Auto,
    /// This dataset subject's neutral and expression images.
    Subject(String),
}

/// Everything the user can change.
#[derive(Clone, Debug, PartialEq)]
pub struct ViewState {
    /// The face.
    pub target: TargetKey,
    /// The expression.
    pub expression: Expression,
    /// The synthesis method.
    pub method: Method,
    /// The sample.
    pub sample: SampleChoice,
    /// Expression intensity φ in [0, 1].
    pub phi: f32,
    /// Whether φ plays (ping-pong).
    pub playing: bool,
    /// Overlays over the main face.
    pub overlays: Overlays,
    /// A second method drawn beside the first at the same φ (paper figs. 3 and 4).
    pub compare: Option<Method>,
    /// The expression slider demo: the face in all six expressions, one slider.
    pub demo: bool,
}

impl Default for ViewState {
    fn default() -> Self {
        ViewState {
            target: TargetKey::NewFace,
            expression: Expression::Happy,
            method: Method::Fusion,
            sample: SampleChoice::Auto,
            phi: 1.0,
            playing: false,
            overlays: Overlays::default(),
            compare: None,
            demo: false,
        }
    }
}

/// What a plan is built from; a plan is rebuilt exactly when its key changes.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct PlanKey {
    /// The face.
    pub target: TargetKey,
    /// The expression.
    pub expression: Expression,
    /// The method.
    pub method: Method,
    /// The sample.
    pub sample: SampleChoice,
}

/// A plan uploaded to a slot, with what the UI shows about it.
pub struct Built {
    /// What it was built from.
    pub key: PlanKey,
    /// The plan.
    pub plan: Arc<SynthesisPlan>,
    /// Its sample, distance and warnings.
    pub info: PlanInfo,
    /// How long building and uploading took, milliseconds.
    pub build_ms: f64,
    thumbnail: Option<egui::TextureHandle>,
    heat: Option<egui::TextureHandle>,
}

/// A plan built lately, kept for going back to it.
struct Recent {
    key: PlanKey,
    plan: Arc<SynthesisPlan>,
    info: PlanInfo,
    build_ms: f64,
}

/// How many bytes of images the recent plans may hold (a 256² plan holds 0.75 MiB, a 512² one
/// 3 MiB, one on a 1920×1080 photo about 24 MiB).
const RECENT_BYTES: usize = 256 << 20;

/// A line shown at the top of the window.
#[derive(Clone, Debug, PartialEq)]
pub struct Message {
    /// The text.
    pub text: String,
    /// An error (red) or a notice.
    pub error: bool,
}

/// Frame-time statistics (the time between two `ui` calls, and the time spent in one).
#[derive(Clone, Debug, Default)]
pub struct FrameStats {
    last: Option<Instant>,
    /// Smoothed frame interval, milliseconds.
    pub interval_ms: f64,
    /// Smoothed time in [`Viewer::ui`], milliseconds.
    pub ui_ms: f64,
    /// Every frame interval since start, milliseconds (for `--exit-after-frames` reports).
    pub intervals: Vec<f64>,
}

impl FrameStats {
    /// Mean and 95th percentile of the recorded intervals, skipping the first `skip` (start-up).
    pub fn summary(&self, skip: usize) -> Option<(f64, f64, usize)> {
        let mut v: Vec<f64> = self.intervals.iter().skip(skip).copied().collect();
        if v.is_empty() {
            return None;
        }
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        v.sort_by(f64::total_cmp);
        let p95 = v[((v.len() as f64 * 0.95) as usize).min(v.len() - 1)];
        Some((mean, p95, v.len()))
    }
}

/// Seconds for φ to travel 0 → 1 while playing.
const PLAY_SECONDS: f32 = 1.2;
/// Side panel width, points.
const PANEL_WIDTH: f32 = 290.0;
/// Sample thumbnail side, points.
const THUMBNAIL: f32 = 96.0;
/// Frames to wait for a requested screenshot before giving up.
const SCREENSHOT_PATIENCE: u64 = 600;

/// Run-to-exit options for tests: exit after a number of frames, optionally saving a
/// screenshot of the window first.
#[derive(Clone, Debug, Default)]
pub struct AutoExit {
    /// Close the window this many frames after the plans are built.
    pub after_frames: Option<u64>,
    /// Save the window here (PNG) at that frame, then close.
    pub screenshot: Option<PathBuf>,
}

/// What an auto-exiting run ended with, read by [`super::run`] after the window closes.
#[derive(Debug, Default)]
pub struct Outcome {
    /// Errors that make the run fail (a screenshot that could not be written).
    pub errors: Vec<String>,
    /// Set once the screenshot is written.
    pub screenshot_done: bool,
    /// Frame statistics at exit.
    pub stats: FrameStats,
    /// How the side panel was drawn.
    pub controls: super::panel_cache::CacheStats,
}

/// The viewer app: state, plans, and the UI.
pub struct Viewer {
    render_state: WindowGpu,
    session: Arc<Session>,
    /// What the user chose.
    pub state: ViewState,
    targets: HashMap<TargetKey, (String, Target)>,
    files: Vec<String>,
    /// Plans under way, and faces being read, on worker threads.
    builder: Builder,
    /// Faces to open (image, landmarks), asked for since the last frame.
    to_open: Vec<(PathBuf, PathBuf)>,
    main: Option<Built>,
    compare: Option<Built>,
    demo: Vec<Option<Built>>,
    /// Plans built lately, the most recent last: going back to one is instant.
    recent: Vec<Recent>,
    /// The key that last failed in each slot: not asked for again until the state moves on.
    failed: HashMap<Slot, PlanKey>,
    message: Option<Message>,
    image_path: String,
    landmarks_path: String,
    pending_drop: Option<PathBuf>,
    export_dir: String,
    export_frames: usize,
    export: Option<ExportJob>,
    play_direction: f32,
    /// Frame times.
    pub stats: FrameStats,
    auto_exit: AutoExit,
    frames: u64,
    show_timings: bool,
    face_rects: Vec<egui::Rect>,
    /// The side panel, shown from a texture while it does not change.
    controls_cache: PanelCache,
    outcome: Arc<Mutex<Outcome>>,
}

impl Viewer {
    /// A viewer on `session`'s data, drawing with `render_state`'s device (eframe's, or a test
    /// harness's). The first plan is started on the first frame.
    pub fn new(render_state: WindowGpu, session: Session, state: ViewState) -> Viewer {
        let outcome = Arc::new(Mutex::new(Outcome::default()));
        let session = Arc::new(session);
        Viewer {
            render_state,
            builder: Builder::new(session.clone()),
            to_open: Vec::new(),
            session,
            state,
            targets: HashMap::new(),
            files: Vec::new(),
            main: None,
            compare: None,
            demo: (0..Expression::ALL.len()).map(|_| None).collect(),
            recent: Vec::new(),
            failed: HashMap::new(),
            message: None,
            image_path: String::new(),
            landmarks_path: String::new(),
            pending_drop: None,
            export_dir: std::env::temp_dir().join("facefuse-export").display().to_string(),
            export_frames: 6,
            export: None,
            play_direction: 1.0,
            stats: FrameStats::default(),
            auto_exit: AutoExit::default(),
            frames: 0,
            show_timings: true,
            face_rects: Vec::new(),
            controls_cache: PanelCache::default(),
            outcome,
        }
    }

    /// Makes the viewer close itself (and screenshot) as `auto_exit` says; returns where the
    /// outcome will be.
    pub fn set_auto_exit(&mut self, auto_exit: AutoExit) -> Arc<Mutex<Outcome>> {
        self.auto_exit = auto_exit;
        self.outcome.clone()
    }

    /// Shows or hides the frame-time and plan-time readouts (hidden for snapshot tests: they
    /// change from run to run).
    pub fn show_timings(&mut self, show: bool) {
        self.show_timings = show;
    }

    /// Draws the side panel through its cache (the default) or straight (for comparisons).
    pub fn cache_controls(&mut self, cache: bool) {
        self.controls_cache = PanelCache::new(cache);
    }

    /// How often the side panel was shown from its cache, and rendered into it.
    pub fn controls_cache_stats(&self) -> super::panel_cache::CacheStats {
        self.controls_cache.stats
    }

    /// The rectangles (points) the faces were drawn in last frame: the main face first, then the
    /// comparison; in the demo, the six cells in [`Expression::ALL`] order.
    pub fn face_rects(&self) -> &[egui::Rect] {
        &self.face_rects
    }

    /// The message line, if any (errors from bad files, plan failures, export results).
    pub fn message(&self) -> Option<&Message> {
        self.message.as_ref()
    }

    /// The main plan and what it was built from, once built.
    pub fn main_plan(&self) -> Option<(&SynthesisPlan, &PlanInfo)> {
        self.main.as_ref().map(|b| (b.plan.as_ref(), &b.info))
    }

    /// The comparison plan, when comparing.
    pub fn compare_plan(&self) -> Option<(&SynthesisPlan, &PlanInfo)> {
        self.compare.as_ref().map(|b| (b.plan.as_ref(), &b.info))
    }

    /// Whether a plan is being built or a face read (on worker threads; the window shows the old
    /// face meanwhile), or a face is waiting to be read.
    pub fn is_building(&self) -> bool {
        !self.builder.is_idle() || !self.to_open.is_empty()
    }

    /// The export in progress or finished, if any.
    pub fn export_job(&self) -> Option<&ExportJob> {
        self.export.as_ref()
    }

    /// Adds a face and makes it the target.
    pub fn add_target(&mut self, name: String, target: Target) {
        let n = self.files.len();
        self.files.push(name.clone());
        self.targets.insert(TargetKey::File(n), (name, target));
        self.state.target = TargetKey::File(n);
        self.state.sample = SampleChoice::Auto;
    }

    /// Opens a face from an image and its landmark file (.pts 1-based, or .json) and makes it
    /// the target once read (on a worker thread, from the next frame). A file that cannot be
    /// read, or landmarks that do not fit the image, leave the current face in place and show
    /// the problem.
    pub fn open_target(&mut self, image: &Path, landmarks_path: &Path) {
        self.to_open.push((image.to_path_buf(), landmarks_path.to_path_buf()));
    }

    fn error(&mut self, text: impl Into<String>) {
        let text = text.into();
        log::warn!("{text}");
        self.message = Some(Message { text, error: true });
    }

    fn notice(&mut self, text: impl Into<String>) {
        self.message = Some(Message { text: text.into(), error: false });
    }

    fn main_key(&self) -> PlanKey {
        PlanKey {
            target: self.state.target.clone(),
            expression: self.state.expression,
            method: self.state.method,
            sample: self.state.sample.clone(),
        }
    }

    fn target_name(&self, key: &TargetKey) -> String {
        match (self.targets.get(key), key) {
            (Some((name, _)), _) => name.clone(),
            (None, TargetKey::NewFace) => "new face".into(),
            (None, TargetKey::Subject(id)) => id.clone(),
            (None, TargetKey::File(n)) => format!("file {n}"),
        }
    }

    /// Starts the plan of `key` for `slot` unless the slot shows it, waits for it, or it failed.
    fn want(&mut self, ctx: &egui::Context, slot: Slot, key: PlanKey) {
        let shown = match slot {
            Slot::Main => self.main.as_ref(),
            Slot::Compare => self.compare.as_ref(),
            Slot::Demo(i) => self.demo.get(i).and_then(Option::as_ref),
        };
        if shown.map(|b| &b.key) == Some(&key)
            || self.builder.pending(slot) == Some(&key)
            || self.failed.get(&slot) == Some(&key)
        {
            return;
        }
        if let Some(i) = self.recent.iter().position(|r| r.key == key) {
            // Built lately: shown at once (installing puts it back as the most recent).
            let r = self.recent.remove(i);
            self.builder.forget(slot);
            self.install(ctx, slot, key, Ok((r.plan, r.info)), r.build_ms);
            return;
        }
        let target = self.targets.get(&key.target).map(|(_, t)| t.clone());
        self.builder.request(ctx, slot, key, target);
    }

    /// Starts reading the faces asked for; makes those read the target, or says why not.
    fn open_faces(&mut self, ctx: &egui::Context) {
        for (image, landmarks) in std::mem::take(&mut self.to_open) {
            self.builder.open(ctx, image, landmarks);
        }
        for opened in self.builder.opened() {
            match opened.result {
                Ok(target) => {
                    self.add_target(opened.name.clone(), target);
                    self.notice(format!("opened {}", opened.name));
                }
                Err(e) => self.error(e),
            }
        }
    }

    /// Puts the plans done in their slots.
    fn collect(&mut self, ctx: &egui::Context) {
        for done in self.builder.finished() {
            if let Some((name, target)) = done.target {
                self.targets.entry(done.key.target.clone()).or_insert((name, target));
            }
            let result = done.result.map(|(plan, info)| (Arc::new(plan), info));
            self.install(ctx, done.slot, done.key, result, done.build_ms);
        }
    }

    /// Uploads a plan and puts it in its slot, and among the recent ones; on failure keeps the
    /// old face and says why.
    fn install(
        &mut self,
        ctx: &egui::Context,
        slot: Slot,
        key: PlanKey,
        result: Result<(Arc<SynthesisPlan>, PlanInfo), String>,
        build_ms: f64,
    ) {
        let built = result.and_then(|(plan, info)| {
            gpu::upload(&self.render_state, slot, &plan).map_err(|e| e.to_string())?;
            let thumbnail = (slot == Slot::Main && info.sample.is_some())
                .then(|| texture(ctx, "sample", &plan.sample_expression));
            for w in &info.warnings {
                let name = self.target_name(&key.target);
                log::warn!("{name} {} {}: {w}", key.expression, key.method);
            }
            Ok(Built { key: key.clone(), plan, info, build_ms, thumbnail, heat: None })
        });
        let built = match built {
            Ok(built) => built,
            Err(e) => {
                self.failed.insert(slot, key.clone());
                self.plan_failed(slot, &key, &e);
                return;
            }
        };
        self.failed.remove(&slot);
        self.remember(&built);
        match slot {
            Slot::Main => {
                if let Some(w) = built.info.warnings.first() {
                    self.notice(format!("note: {w}"));
                }
                self.main = Some(built);
            }
            Slot::Compare => self.compare = Some(built),
            Slot::Demo(i) => self.demo[i] = Some(built),
        }
    }

    /// Keeps `built` as the most recent plan, forgetting the oldest beyond [`RECENT_BYTES`].
    fn remember(&mut self, built: &Built) {
        self.recent.retain(|r| r.key != built.key);
        self.recent.push(Recent {
            key: built.key.clone(),
            plan: built.plan.clone(),
            info: built.info.clone(),
            build_ms: built.build_ms,
        });
        let bytes = |r: &Recent| {
            let p = &r.plan;
            [&p.target, &p.sample_neutral, &p.sample_expression]
                .map(|i| i.as_raw().len())
                .iter()
                .sum::<usize>()
        };
        while self.recent.len() > 1 && self.recent.iter().map(bytes).sum::<usize>() > RECENT_BYTES {
            self.recent.remove(0);
        }
    }

    fn plan_failed(&mut self, slot: Slot, key: &PlanKey, e: &str) {
        match slot {
            Slot::Main => {
                let name = self.target_name(&key.target);
                self.error(format!(
                    "cannot synthesize {name} {} with {}: {e}",
                    key.expression, key.method
                ));
                // Back to what is on screen.
                if let Some(b) = &self.main {
                    self.state.target = b.key.target.clone();
                    self.state.expression = b.key.expression;
                    self.state.method = b.key.method;
                    self.state.sample = b.key.sample.clone();
                }
            }
            Slot::Compare => {
                self.error(format!("cannot compare with {}: {e}", key.method));
                self.state.compare = None;
            }
            Slot::Demo(i) => {
                self.error(format!("demo, {}: {e}", key.expression));
                if self.demo[i].take().is_some() {
                    gpu::release(&self.render_state, slot);
                }
            }
        }
    }

    /// Asks for the plans the state needs, and frees the slots it no longer shows.
    fn sync(&mut self, ctx: &egui::Context) {
        self.open_faces(ctx);
        self.collect(ctx);
        self.want(ctx, Slot::Main, self.main_key());
        // The comparison and the demo follow the face on screen, so that a face that cannot be
        // built is reported once, by the main view, and they never run ahead of it.
        let Some(main_key) = self.main.as_ref().map(|b| b.key.clone()) else { return };

        match (self.state.compare, self.state.demo) {
            (Some(method), false) => {
                let key = PlanKey { method, sample: SampleChoice::Auto, ..main_key.clone() };
                self.want(ctx, Slot::Compare, key);
            }
            _ => {
                self.builder.forget(Slot::Compare);
                if self.compare.take().is_some() {
                    gpu::release(&self.render_state, Slot::Compare);
                }
            }
        }

        for (i, &expression) in Expression::ALL.iter().enumerate() {
            if self.state.demo {
                let key = PlanKey { expression, sample: SampleChoice::Auto, ..main_key.clone() };
                self.want(ctx, Slot::Demo(i), key);
            } else {
                self.builder.forget(Slot::Demo(i));
                if self.demo[i].take().is_some() {
                    gpu::release(&self.render_state, Slot::Demo(i));
                }
            }
        }
    }

    /// Draws the whole window into `ui` (eframe's root `Ui`, or a test harness's).
    pub fn ui(&mut self, ui: &mut egui::Ui) {
        let start = Instant::now();
        let ctx = ui.ctx().clone();
        self.frame_time(&ctx);
        self.handle_input(&ctx);
        self.sync(&ctx);
        self.poll_export();
        if self.state.playing {
            let dt = ctx.input(|i| i.stable_dt).min(0.1);
            let mut phi = self.state.phi + self.play_direction * dt / PLAY_SECONDS;
            if phi >= 1.0 {
                phi = 1.0;
                self.play_direction = -1.0;
            } else if phi <= 0.0 {
                phi = 0.0;
                self.play_direction = 1.0;
            }
            self.state.phi = phi;
            ctx.request_repaint();
        }

        // The panels are not filled: the window's clear colour is their background
        // ([`eframe::App::clear_color`]). On a software rasterizer every filled pixel costs, and
        // the fills were more than half of each frame's fragments. The side panel is shown from
        // a texture while it does not change (it does not while φ plays or is dragged).
        let style = ui.style().clone();
        let render_state = self.render_state.clone();
        let mut cache = std::mem::take(&mut self.controls_cache);
        cache.show(ui, &render_state, style.visuals.panel_fill, |ui| {
            egui::Panel::left("controls")
                .resizable(false)
                .exact_size(PANEL_WIDTH)
                .frame(egui::Frame::side_top_panel(&style).fill(egui::Color32::TRANSPARENT))
                .show(ui, |ui| {
                    egui::ScrollArea::vertical().show(ui, |ui| self.controls(ui));
                });
        });
        self.controls_cache = cache;
        egui::Panel::bottom("timeline")
            .frame(egui::Frame::side_top_panel(&style).fill(egui::Color32::TRANSPARENT))
            .show(ui, |ui| self.timeline(ui));
        egui::CentralPanel::default()
            .frame(egui::Frame::central_panel(&style).fill(egui::Color32::TRANSPARENT))
            .show(ui, |ui| self.faces(ui));

        self.auto_exit(&ctx);
        let ui_ms = start.elapsed().as_secs_f64() * 1e3;
        self.stats.ui_ms = smooth(self.stats.ui_ms, ui_ms);
    }

    fn frame_time(&mut self, ctx: &egui::Context) {
        let now = Instant::now();
        if let Some(last) = self.stats.last {
            let ms = (now - last).as_secs_f64() * 1e3;
            self.stats.interval_ms = smooth(self.stats.interval_ms, ms);
            // Measured frames are those of a window with its faces, not of one waiting for them.
            if self.auto_exit.after_frames.is_some() && self.builder.is_idle() {
                self.stats.intervals.push(ms);
            }
        }
        self.stats.last = Some(now);
        if self.auto_exit.after_frames.is_some() {
            ctx.request_repaint();
        }
    }

    fn handle_input(&mut self, ctx: &egui::Context) {
        let dropped: Vec<PathBuf> =
            ctx.input(|i| i.raw.dropped_files.iter().map(|f| f.path().to_path_buf()).collect());
        if !dropped.is_empty() {
            self.dropped(dropped);
        }
        if ctx.egui_wants_keyboard_input() {
            return;
        }
        let keys = [
            egui::Key::Num1,
            egui::Key::Num2,
            egui::Key::Num3,
            egui::Key::Num4,
            egui::Key::Num5,
            egui::Key::Num6,
            egui::Key::Num7,
        ];
        for (key, e) in keys.into_iter().zip(self.session.model.expressions()) {
            if ctx.input(|i| i.key_pressed(key)) {
                self.set_expression(e);
            }
        }
        if ctx.input(|i| i.key_pressed(egui::Key::Space)) {
            self.state.playing = !self.state.playing;
        }
    }

    fn set_expression(&mut self, e: Expression) {
        if self.state.expression != e {
            self.state.expression = e;
            // A picked sample may lack this expression; the nearest one never does.
            self.state.sample = SampleChoice::Auto;
        }
    }

    /// Files dropped on the window: an image and a landmark file, together or one after the
    /// other.
    fn dropped(&mut self, paths: Vec<PathBuf>) {
        let mut image = None;
        let mut marks = None;
        for p in paths.into_iter().chain(self.pending_drop.take()) {
            if is_landmark_file(&p) {
                marks.get_or_insert(p);
            } else {
                image.get_or_insert(p);
            }
        }
        match (image, marks) {
            (Some(i), Some(l)) => {
                self.image_path = i.display().to_string();
                self.landmarks_path = l.display().to_string();
                self.open_target(&i, &l);
            }
            (Some(i), None) => {
                self.image_path = i.display().to_string();
                self.notice(format!("{}: now drop its landmarks (.pts or .json)", i.display()));
                self.pending_drop = Some(i);
            }
            (None, Some(l)) => {
                self.landmarks_path = l.display().to_string();
                self.notice(format!("{}: now drop the face image", l.display()));
                self.pending_drop = Some(l);
            }
            (None, None) => {}
        }
    }

    fn poll_export(&mut self) {
        let Some(result) = self.export.as_ref().and_then(ExportJob::result) else { return };
        match result {
            Ok(dir) => self.notice(format!("exported to {}", dir.display())),
            Err(e) => self.error(format!("export failed: {e}")),
        }
        self.export = None;
    }

    fn start_export(&mut self, ctx: &egui::Context, force: bool) {
        let out = PathBuf::from(self.export_dir.trim());
        self.export_to(ctx, out, self.export_frames.max(2), force);
    }

    /// Starts exporting the main face's sequence (`num_frames` frames, a sheet and a GIF) into
    /// `out` on a background thread, as the Export button does; progress shows in the panel
    /// and the outcome in the message line.
    pub fn export_to(&mut self, ctx: &egui::Context, out: PathBuf, num_frames: usize, force: bool) {
        if self.export.is_some() {
            return;
        }
        let Some(main) = &self.main else { return };
        let k = &main.key;
        let stem =
            format!("{}_{}_{}", file_safe(&self.target_name(&k.target)), k.expression, k.method);
        let gpu = Some(self.render_state.context().clone());
        self.export = Some(ExportJob::start(
            main.plan.clone(),
            gpu,
            stem,
            num_frames.max(2),
            out,
            force,
            ctx.clone(),
        ));
    }

    fn auto_exit(&mut self, ctx: &egui::Context) {
        let Some(n) = self.auto_exit.after_frames else { return };
        // Frames are counted once the plans are built (on worker threads, while frames go on).
        if !self.builder.is_idle() {
            return;
        }
        self.frames += 1;
        let shot = self.auto_exit.screenshot.clone();
        if self.frames == n.max(1)
            && let Some(path) = shot.clone()
        {
            let outcome = self.outcome.clone();
            ctx.send_viewport_cmd(egui::ViewportCommand::Screenshot(
                egui::ScreenshotCallback::new(move |image| {
                    let saved = save_screenshot(&image, &path);
                    if let Ok(mut o) = outcome.lock() {
                        if let Err(e) = saved {
                            o.errors.push(e);
                        }
                        o.screenshot_done = true;
                    }
                }),
            ));
        }
        let done = self.outcome.lock().map(|o| o.screenshot_done).unwrap_or(true);
        let waited = self.frames >= n.max(1) + SCREENSHOT_PATIENCE;
        if self.frames >= n.max(1) && (shot.is_none() || done || waited) {
            if let Ok(mut o) = self.outcome.lock() {
                if shot.is_some() && !done {
                    o.errors
                        .push(format!("no screenshot arrived within {SCREENSHOT_PATIENCE} frames"));
                }
                o.stats = self.stats.clone();
                o.controls = self.controls_cache.stats;
            }
            ctx.send_viewport_cmd(egui::ViewportCommand::Close);
        }
    }

    fn controls(&mut self, ui: &mut egui::Ui) {
        ui.add_space(4.0);
        ui.heading(RichText::new("facefuse").strong());
        ui.label(RichText::new("expression synthesis from one neutral face").small().weak());
        ui.add_space(6.0);

        section(ui, "Target", |ui| self.target_controls(ui));
        section(ui, "Expression", |ui| {
            egui::Grid::new("expressions").num_columns(3).spacing([4.0, 4.0]).show(ui, |ui| {
                // The six, and contempt where the dataset has it (a CK+ import).
                for (i, e) in self.session.model.expressions().into_iter().enumerate() {
                    let label = format!("{} {}", i + 1, e.name());
                    let button = egui::Button::selectable(self.state.expression == e, label)
                        .min_size(Vec2::new(84.0, 24.0));
                    if ui.add(button).on_hover_text(format!("key {}", i + 1)).clicked() {
                        self.set_expression(e);
                    }
                    if i % 3 == 2 {
                        ui.end_row();
                    }
                }
            });
        });
        section(ui, "Method", |ui| {
            ui.horizontal_wrapped(|ui| {
                for m in Method::EVERY {
                    ui.selectable_value(&mut self.state.method, m, m.name())
                        .on_hover_text(method_help(m));
                }
            });
            ui.label(RichText::new(method_help(self.state.method)).small().weak());
        });
        section(ui, "Sample", |ui| self.sample_controls(ui));
        section(ui, "View", |ui| {
            ui.horizontal(|ui| {
                ui.checkbox(&mut self.state.overlays.landmarks, "landmarks");
                ui.checkbox(&mut self.state.overlays.mesh, "mesh");
                ui.checkbox(&mut self.state.overlays.ratio, "ratio R");
            });
            ui.horizontal(|ui| {
                let mut on = self.state.compare.is_some();
                ui.add_enabled_ui(!self.state.demo, |ui| {
                    if ui.checkbox(&mut on, "compare with").changed() {
                        self.state.compare = on.then_some(default_compare(self.state.method));
                    }
                    let mut m = self.state.compare.unwrap_or(default_compare(self.state.method));
                    egui::ComboBox::from_id_salt("compare method")
                        .selected_text(m.name())
                        .width(80.0)
                        .show_ui(ui, |ui| {
                            for other in Method::EVERY {
                                ui.selectable_value(&mut m, other, other.name());
                            }
                        })
                        .response
                        .on_hover_text("the method shown beside the first, at the same φ");
                    if on {
                        self.state.compare = Some(m);
                    }
                });
            });
            ui.checkbox(&mut self.state.demo, "all six expressions (demo)");
        });
        section(ui, "Export", |ui| self.export_controls(ui));
    }

    fn target_controls(&mut self, ui: &mut egui::Ui) {
        let current = self.target_name(&self.state.target);
        let mut choice = self.state.target.clone();
        egui::ComboBox::from_id_salt("target")
            .selected_text(current)
            .width(PANEL_WIDTH - 40.0)
            .height(320.0)
            .show_ui(ui, |ui| {
                ui.selectable_value(&mut choice, TargetKey::NewFace, "s080 (new face)");
                for (n, name) in self.files.iter().enumerate() {
                    ui.selectable_value(&mut choice, TargetKey::File(n), name.as_str());
                }
                for s in &self.session.dataset.subjects {
                    ui.selectable_value(
                        &mut choice,
                        TargetKey::Subject(s.id.clone()),
                        s.id.as_str(),
                    );
                }
            })
            .response
            .on_hover_text("target face: the new built-in face, an opened one, or a subject");
        if choice != self.state.target {
            self.state.target = choice;
            self.state.sample = SampleChoice::Auto;
        }
        ui.add_space(2.0);
        ui.label(RichText::new("or open a face (or drop both files here):").small().weak());
        let w = PANEL_WIDTH - 40.0;
        ui.add(
            egui::TextEdit::singleline(&mut self.image_path)
                .hint_text("image .png/.jpg")
                .desired_width(w),
        );
        ui.add(
            egui::TextEdit::singleline(&mut self.landmarks_path)
                .hint_text("landmarks .pts/.json")
                .desired_width(w),
        );
        if ui.button("Open").clicked() {
            let (i, l) =
                (PathBuf::from(self.image_path.trim()), PathBuf::from(self.landmarks_path.trim()));
            self.open_target(&i, &l);
        }
    }

    fn sample_controls(&mut self, ui: &mut egui::Ui) {
        if let Some(main) = &self.main {
            ui.horizontal(|ui| {
                if let Some(t) = &main.thumbnail {
                    ui.add(
                        egui::Image::new(t)
                            .fit_to_exact_size(Vec2::splat(THUMBNAIL))
                            .corner_radius(4.0),
                    );
                }
                ui.vertical(|ui| {
                    match &main.info.sample {
                        Some(id) => ui.label(RichText::new(id).strong()),
                        None => ui.label("none (warp: R = 1)"),
                    };
                    if let Some(d) = main.info.distance {
                        ui.label(format!("d = {d:.4}"))
                            .on_hover_text("paper eq. (5): ‖c_target − c_i‖");
                    } else if main.key.method == Method::Eri {
                        ui.label("fixed sample (eri)");
                    }
                    if self.show_timings {
                        let text = format!("plan {:.0} ms", main.build_ms);
                        ui.label(RichText::new(text).small().weak());
                    }
                });
            });
        }
        let e = self.state.expression;
        let label = match &self.state.sample {
            SampleChoice::Auto => "auto (nearest)".to_string(),
            SampleChoice::Subject(id) => id.clone(),
        };
        let mut choice = self.state.sample.clone();
        let target_id = match &self.state.target {
            TargetKey::Subject(id) => Some(id.clone()),
            _ => None,
        };
        egui::ComboBox::from_id_salt("sample")
            .selected_text(label)
            .width(PANEL_WIDTH - 40.0)
            .height(320.0)
            .show_ui(ui, |ui| {
                ui.selectable_value(&mut choice, SampleChoice::Auto, "auto (nearest)");
                for s in &self.session.dataset.subjects {
                    if s.expressions.contains_key(&e) && Some(&s.id) != target_id.as_ref() {
                        ui.selectable_value(
                            &mut choice,
                            SampleChoice::Subject(s.id.clone()),
                            s.id.as_str(),
                        );
                    }
                }
            })
            .response
            .on_hover_text("sample: the nearest by shape (paper eq. 5), or any subject");
        self.state.sample = choice;
    }

    fn export_controls(&mut self, ui: &mut egui::Ui) {
        ui.add(
            egui::TextEdit::singleline(&mut self.export_dir)
                .hint_text("output folder")
                .desired_width(PANEL_WIDTH - 40.0),
        );
        ui.horizontal(|ui| {
            ui.add(egui::DragValue::new(&mut self.export_frames).range(2..=240).suffix(" frames"));
            let busy = self.export.is_some();
            let ctx = ui.ctx().clone();
            if ui
                .add_enabled(!busy, egui::Button::new("Export"))
                .on_hover_text("frames, sheet and GIF; the folder must be absent or empty")
                .clicked()
            {
                self.start_export(&ctx, false);
            }
            if ui
                .add_enabled(!busy, egui::Button::new("Replace"))
                .on_hover_text("export, replacing the folder")
                .clicked()
            {
                self.start_export(&ctx, true);
            }
        });
        if let Some(job) = &self.export {
            ui.add(egui::ProgressBar::new(job.progress()).show_percentage());
        }
    }

    fn timeline(&mut self, ui: &mut egui::Ui) {
        ui.add_space(4.0);
        ui.horizontal(|ui| {
            let icon = if self.state.playing { "Pause" } else { "Play" };
            if ui
                .add(
                    egui::Button::new(RichText::new(icon).strong()).min_size(Vec2::new(60.0, 26.0)),
                )
                .on_hover_text("play / pause (space)")
                .clicked()
            {
                self.state.playing = !self.state.playing;
            }
            ui.label("φ");
            let readout = if self.show_timings {
                format!("{:.1} ms/frame · ui {:.1} ms", self.stats.interval_ms, self.stats.ui_ms)
            } else {
                String::new()
            };
            let readout_width = 230.0;
            ui.spacing_mut().slider_width = (ui.available_width() - readout_width - 70.0).max(80.0);
            let slider = ui
                .add(egui::Slider::new(&mut self.state.phi, 0.0..=1.0).show_value(false))
                .on_hover_text("expression intensity φ");
            let value = ui
                .add(
                    egui::DragValue::new(&mut self.state.phi)
                        .range(0.0..=1.0)
                        .speed(0.005)
                        .fixed_decimals(2),
                )
                .on_hover_text("φ");
            if slider.dragged() || value.dragged() {
                self.state.playing = false;
            }
            ui.with_layout(egui::Layout::right_to_left(egui::Align::Center), |ui| {
                ui.label(RichText::new(readout).monospace().weak());
            });
        });
        ui.add_space(4.0);
    }

    fn faces(&mut self, ui: &mut egui::Ui) {
        // A fixed row, message or not, so that a message never moves the face.
        let row = ui.allocate_ui_with_layout(
            Vec2::new(ui.available_width(), 22.0),
            egui::Layout::left_to_right(egui::Align::Center),
            |ui| ui.set_min_size(Vec2::new(ui.available_width(), 22.0)),
        );
        let row = row.response.rect;
        // A child that allocates nothing in `ui`: the row above is already reserved.
        let layout = egui::Layout::left_to_right(egui::Align::Center);
        let mut line = ui.new_child(egui::UiBuilder::new().max_rect(row).layout(layout));
        let building = match self.builder.pending(Slot::Main) {
            Some(next) => Some(format!(
                "building {} · {} · {}…",
                self.target_name(&next.target),
                next.expression,
                next.method
            )),
            None if self.builder.reading() > 0 => Some("reading the face…".to_string()),
            None => match self.builder.waiting() {
                0 => None,
                1 => Some("building 1 more face…".to_string()),
                n => Some(format!("building {n} more faces…")),
            },
        };
        if let Some(text) = building {
            line.label(RichText::new(text).weak());
        }
        if let Some(m) = self.message.clone() {
            let colour = if m.error {
                Color32::from_rgb(255, 110, 100)
            } else {
                line.visuals().weak_text_color()
            };
            if line.small_button("×").on_hover_text("dismiss").clicked() {
                self.message = None;
            }
            line.add(egui::Label::new(RichText::new(&m.text).color(colour)).truncate());
        }
        let phi = self.state.phi;
        if self.state.demo {
            let cells: Vec<Cell> = self
                .demo
                .iter()
                .enumerate()
                .filter_map(|(i, b)| {
                    b.as_ref().map(|b| Cell {
                        slot: Slot::Demo(i),
                        title: b.key.expression.name().to_string(),
                        size: b.plan.size(),
                    })
                })
                .collect();
            self.face_rects = grid(ui, &cells, 3, phi);
            return;
        }
        let Some(main) = &self.main else {
            self.face_rects.clear();
            ui.centered_and_justified(|ui| ui.label("building the first plan…"));
            return;
        };
        let title = format!(
            "{} · {} · {}",
            self.target_name(&main.key.target),
            main.key.expression,
            main.key.method
        );
        let mut cells = vec![Cell { slot: Slot::Main, title, size: main.plan.size() }];
        if let Some(c) = &self.compare {
            cells.push(Cell {
                slot: Slot::Compare,
                title: format!("{} · {}", c.key.expression, c.key.method),
                size: c.plan.size(),
            });
        }
        self.face_rects = grid(ui, &cells, cells.len(), phi);
        if let Some(&rect) = self.face_rects.first() {
            self.paint_overlays(ui, rect);
        }
    }

    fn paint_overlays(&mut self, ui: &mut egui::Ui, rect: egui::Rect) {
        let phi = self.state.phi;
        let overlays = self.state.overlays;
        let ctx = ui.ctx().clone();
        let Some(main) = &mut self.main else { return };
        let t = ScreenFromImage::new(rect, main.plan.size());
        let painter = ui.painter_at(rect);
        if overlays.ratio {
            let heat = main.heat.get_or_insert_with(|| {
                texture(&ctx, "ratio", &overlay::ratio_heat_map(&main.plan))
            });
            painter.image(
                heat.id(),
                rect,
                egui::Rect::from_min_max(egui::pos2(0.0, 0.0), egui::pos2(1.0, 1.0)),
                Color32::WHITE,
            );
        }
        if overlays.mesh {
            overlay::paint_mesh(&painter, &main.plan, phi, t);
        }
        if overlays.landmarks {
            overlay::paint_landmarks(&painter, &main.info.shapes.at(phi).points, t);
        }
    }
}

impl eframe::App for Viewer {
    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        Viewer::ui(self, ui);
    }

    /// The panels' background (they are drawn unfilled, see [`Viewer::ui`]).
    fn clear_color(&self, visuals: &egui::Visuals) -> [f32; 4] {
        visuals.panel_fill.to_normalized_gamma_f32()
    }
}

/// One face of the window's grid.
struct Cell {
    slot: Slot,
    title: String,
    /// The target's size, pixels.
    size: (u32, u32),
}

/// Lays out faces in a grid of `columns`, each scaled to fit its cell with its aspect kept, a
/// title above; paints each face and returns the face rectangles.
fn grid(ui: &mut egui::Ui, cells: &[Cell], columns: usize, phi: f32) -> Vec<egui::Rect> {
    let columns = columns.clamp(1, cells.len().max(1));
    let rows = cells.len().div_ceil(columns).max(1);
    let area = ui.available_rect_before_wrap();
    let gap = 10.0;
    let title_h = 20.0;
    let cell_w = (area.width() - gap * (columns as f32 - 1.0)) / columns as f32;
    let cell_h = (area.height() - gap * (rows as f32 - 1.0)) / rows as f32;
    let mut rects = Vec::with_capacity(cells.len());
    for (i, Cell { slot, title, size: (w, h) }) in cells.iter().enumerate() {
        let (c, r) = (i % columns, i / columns);
        let min = area.min + egui::vec2(c as f32 * (cell_w + gap), r as f32 * (cell_h + gap));
        let avail = egui::vec2(cell_w, (cell_h - title_h).max(1.0));
        let scale = (avail.x / *w as f32).min(avail.y / *h as f32).max(0.01);
        let size = egui::vec2(*w as f32 * scale, *h as f32 * scale);
        let face_min =
            min + egui::vec2((cell_w - size.x) / 2.0, title_h + (avail.y - size.y) / 2.0);
        // Whole points: the callback's viewport then covers whole pixels at 1 point per pixel.
        let face = egui::Rect::from_min_size(face_min.round(), size.round());
        ui.painter().text(
            egui::pos2(face.center().x, face.min.y - 4.0),
            egui::Align2::CENTER_BOTTOM,
            title,
            egui::FontId::proportional(14.0),
            ui.visuals().text_color(),
        );
        gpu::paint_face(ui.painter(), face, *slot, phi);
        rects.push(face);
    }
    ui.allocate_rect(area, egui::Sense::hover());
    rects
}

fn section(ui: &mut egui::Ui, title: &str, add: impl FnOnce(&mut egui::Ui)) {
    egui::Frame::group(ui.style()).inner_margin(8.0).show(ui, |ui| {
        ui.set_width(PANEL_WIDTH - 30.0);
        ui.label(RichText::new(title).strong());
        ui.add_space(2.0);
        add(ui);
    });
    ui.add_space(4.0);
}

fn smooth(old: f64, new: f64) -> f64 {
    if old == 0.0 { new } else { old * 0.9 + new * 0.1 }
}

fn default_compare(m: Method) -> Method {
    if m == Method::Eri { Method::Fusion } else { Method::Eri }
}

fn method_help(m: Method) -> &'static str {
    match m {
        Method::Fusion => {
            "the paper: per-face shape (eqs. 2–3) + ratio image of the shape-nearest sample"
        }
        Method::Eri => "Liu 2001: one fixed sample for every face, its displacement as geometry",
        Method::Linear => "global linear shape (eq. 1) with the fusion texture",
        Method::Warp => "fusion shape, no ratio image (R = 1): geometry alone",
        Method::Aam => {
            "Abboud 2004: appearance model texture (loses personal detail by design); trains on first use"
        }
    }
}

fn is_landmark_file(p: &Path) -> bool {
    p.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("pts") || e.eq_ignore_ascii_case("json"))
}

fn file_safe(name: &str) -> String {
    let stem = name.split_whitespace().next().unwrap_or("face");
    stem.chars()
        .map(|c| if c.is_ascii_alphanumeric() || c == '-' || c == '_' { c } else { '_' })
        .collect()
}

fn texture(ctx: &egui::Context, name: &str, image: &image::RgbaImage) -> egui::TextureHandle {
    let size = [image.width() as usize, image.height() as usize];
    let colour = egui::ColorImage::from_rgba_unmultiplied(size, image.as_raw());
    ctx.load_texture(name, colour, egui::TextureOptions::LINEAR)
}

/// Reads a face the way `facefuse export --target` does: the image, its 68 landmarks (1-based
/// .pts or JSON), all inside the image.
pub(crate) fn read_face(image: &Path, landmarks_path: &Path) -> Result<Target, String> {
    if image.as_os_str().is_empty() || landmarks_path.as_os_str().is_empty() {
        return Err("give both an image and its landmark file".into());
    }
    let (img, shape) =
        io::read_face(image, landmarks_path, Origin::OneBased).map_err(|e| e.to_string())?;
    Ok(Target { id: None, image: img, landmarks: shape })
}

fn save_screenshot(image: &egui::ColorImage, path: &Path) -> Result<(), String> {
    let [w, h] = image.size;
    let mut bytes = Vec::with_capacity(w * h * 4);
    for p in &image.pixels {
        bytes.extend_from_slice(&p.to_srgba_unmultiplied());
    }
    let img = image::RgbaImage::from_raw(w as u32, h as u32, bytes)
        .ok_or_else(|| "the screenshot has a bad size".to_string())?;
    io::write_png(path, &img).map_err(|e| format!("writing screenshot {}: {e}", path.display()))
}
