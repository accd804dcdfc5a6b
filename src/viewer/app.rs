//! The viewer's egui UI: [`Viewer`].
//!
//! All state a user can change lives in [`ViewState`] (public, so tests set it directly). Each
//! frame [`Viewer::ui`] first reconciles the plans with the state — a plan is rebuilt only when
//! its target, expression, method or sample changed ([`PlanKey`]), on a worker thread, the old
//! face staying on screen until the new one is there — then draws. φ is not part of
//! any key: moving it changes the face's uniform and redraws its changing triangles, nothing else.
//!
//! What to build, show and keep is decided by [`PlanSlots`], which holds no GPU or egui
//! objects; this module does what it decides: it starts builds ([`Builder`]), uploads plans
//! ([`gpu::upload`]) and draws.

mod controls;
mod editing;
mod face_zoom;
mod strip;

use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::Instant;

use egui::{Color32, RichText, Vec2};

use super::Session;
use super::cycle::PlanCycle;
use super::export_job::ExportJob;
use super::forms::{self, Dropped, ExportForm, OpenForm};
use super::frames::{AutoExit, Countdown, FrameStats, Outcome, SCREENSHOT_PATIENCE};
use super::gpu::{self, Slot};
use super::keys::{PlanKey, TargetKey};
use super::mix::{MixFace, NUM_SLIDERS};
use super::overlay::{self, ScreenFromImage};
use super::panel_cache::{CacheStats, PanelCache};
use super::plans::Builder;
use super::slots::{Built, Next, PlanSlots};
use super::state::{Message, Playback, ViewState};
use super::targets::Targets;
use crate::expression::Expression;
use crate::io;
use crate::plan::{PlanInfo, SynthesisPlan, Target};
use crate::render::WindowGpu;

/// Side panel width, points.
const PANEL_WIDTH: f32 = 290.0;
/// Sample thumbnail side, points.
const THUMBNAIL: f32 = 96.0;

/// The main face's egui textures: its sample's thumbnail, and the ratio heat map once that
/// overlay is on. Made for the plan on screen, and again when another takes its place.
#[derive(Default)]
struct MainTextures {
    /// The plan they show.
    plan: Option<Arc<SynthesisPlan>>,
    thumbnail: Option<egui::TextureHandle>,
    heat: Option<egui::TextureHandle>,
}

impl MainTextures {
    /// Makes the textures follow `main`, the main face's plan.
    fn follow(&mut self, ctx: &egui::Context, main: Option<&Built>) {
        let same = match (&self.plan, main) {
            (Some(p), Some(b)) => Arc::ptr_eq(p, &b.plan),
            (None, None) => true,
            _ => false,
        };
        if same {
            return;
        }
        *self = MainTextures::default();
        if let Some(b) = main {
            self.plan = Some(b.plan.clone());
            self.thumbnail =
                b.info.sample.is_some().then(|| texture(ctx, "sample", &b.plan.sample_expression));
        }
    }
}

/// The viewer app: state, plans, and the UI.
pub struct Viewer {
    render_state: WindowGpu,
    session: Arc<Session>,
    /// What the user chose.
    pub state: ViewState,
    /// The faces made or opened so far.
    targets: Targets,
    /// Plans under way, and faces being read, on worker threads.
    builder: Builder,
    /// Faces to open (image, landmarks), asked for since the last frame.
    to_open: Vec<(PathBuf, PathBuf)>,
    /// The plans shown, wanted, failed and built lately.
    slots: PlanSlots,
    /// The mix mode's face.
    mix_face: MixFace,
    /// The mix mode's keyframes.
    strip: strip::KeyframeStrip,
    textures: MainTextures,
    /// The photo shown while no face is built, for the target it is of.
    photo: Option<(TargetKey, egui::TextureHandle)>,
    /// The landmark editor, once opened.
    landmarks: Option<editing::EditorPanel>,
    /// Whether the editor is shown.
    editing: bool,
    /// The model that finds landmarks ("fit again"), once needed.
    finder: Option<Arc<crate::model::Model>>,
    /// The main face's zoom; `None`: the whole face.
    face_zoom: Option<face_zoom::FaceZoom>,
    message: Option<Message>,
    open_form: OpenForm,
    export_form: ExportForm,
    export: Option<ExportJob>,
    playback: Playback,
    /// Frame times.
    pub stats: FrameStats,
    countdown: Countdown,
    cycle: Option<PlanCycle>,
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
        let session = Arc::new(session);
        Viewer {
            render_state,
            builder: Builder::new(session.clone()),
            session,
            state,
            targets: Targets::default(),
            to_open: Vec::new(),
            slots: PlanSlots::default(),
            mix_face: MixFace::default(),
            strip: strip::KeyframeStrip::default(),
            textures: MainTextures::default(),
            photo: None,
            landmarks: None,
            editing: false,
            finder: None,
            face_zoom: None,
            message: None,
            open_form: OpenForm::default(),
            export_form: ExportForm::default(),
            export: None,
            playback: Playback::default(),
            stats: FrameStats::default(),
            countdown: Countdown::default(),
            cycle: None,
            show_timings: true,
            face_rects: Vec::new(),
            controls_cache: PanelCache::default(),
            outcome: Arc::default(),
        }
    }

    /// Makes the viewer close itself (and screenshot) as `auto_exit` says; returns where the
    /// outcome will be.
    pub fn set_auto_exit(&mut self, auto_exit: AutoExit) -> Arc<Mutex<Outcome>> {
        self.countdown = Countdown::new(auto_exit);
        self.outcome.clone()
    }

    /// Switches plans on a clock from now on (`view --cycle-plans`).
    pub fn set_cycle(&mut self, cycle: PlanCycle) {
        self.cycle = Some(cycle);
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
    pub fn controls_cache_stats(&self) -> CacheStats {
        self.controls_cache.stats
    }

    /// The rectangles (points) the faces were drawn in last frame: the main face first, then the
    /// comparison; in the demo, the six cells in [`crate::expression::Expression::ALL`] order.
    pub fn face_rects(&self) -> &[egui::Rect] {
        &self.face_rects
    }

    /// The message line, if any (errors from bad files, plan failures, export results).
    pub fn message(&self) -> Option<&Message> {
        self.message.as_ref()
    }

    /// The main plan and what it was built from, once built.
    pub fn main_plan(&self) -> Option<(&SynthesisPlan, &PlanInfo)> {
        self.slots.main().map(|b| (b.plan.as_ref(), &b.info))
    }

    /// The comparison plan, when comparing.
    pub fn compare_plan(&self) -> Option<(&SynthesisPlan, &PlanInfo)> {
        self.slots.compare().map(|b| (b.plan.as_ref(), &b.info))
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

    /// Adds a face (its landmarks read from `landmarks`, where known: the editor saves beside
    /// it) and makes it the target.
    pub fn add_target(&mut self, name: String, target: Target, landmarks: Option<PathBuf>) {
        let key = self.targets.add_file(name, target, landmarks);
        self.state.set_target(key);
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

    /// Starts reading the faces asked for; makes those read the target, or says why not.
    fn open_faces(&mut self, ctx: &egui::Context) {
        for (image, landmarks) in std::mem::take(&mut self.to_open) {
            self.builder.open(ctx, image, landmarks);
        }
        for opened in self.builder.opened() {
            match opened.result {
                Ok(target) => {
                    self.add_target(opened.name.clone(), target, Some(opened.landmarks));
                    self.notice(format!("opened {}", opened.name));
                }
                Err(e) => self.error(e),
            }
        }
    }

    /// Puts the plans done in the slots that still want them.
    fn collect(&mut self) {
        for done in self.builder.finished() {
            if let Some((name, target)) = done.target {
                self.targets.keep(done.key.target.clone(), name, target);
            }
            if !self.slots.wants(done.slot, &done.key) {
                continue;
            }
            match done.result {
                Ok((plan, info)) => {
                    let built = Built {
                        key: done.key,
                        plan: Arc::new(plan),
                        info,
                        build_ms: done.build_ms,
                    };
                    self.show(done.slot, built);
                }
                Err(e) => self.plan_failed(done.slot, &done.key, &e),
            }
        }
    }

    /// Uploads a plan and puts it in its slot; on failure keeps the old face and says why.
    fn show(&mut self, slot: Slot, built: Built) {
        if let Err(e) = gpu::upload(&self.render_state, slot, &built.plan) {
            self.plan_failed(slot, &built.key, &e.to_string());
            return;
        }
        let key = &built.key;
        for w in &built.info.warnings {
            log::warn!("{} {} {}: {w}", self.targets.name(&key.target), key.expression, key.method);
        }
        if slot == Slot::Main
            && let Some(w) = built.info.warnings.first()
        {
            self.notice(format!("note: {w}"));
        }
        self.slots.show(slot, built);
    }

    fn plan_failed(&mut self, slot: Slot, key: &PlanKey, e: &str) {
        let text = match slot {
            Slot::Main => format!(
                "cannot synthesize {} {} with {}: {e}",
                self.targets.name(&key.target),
                key.expression,
                key.method
            ),
            Slot::Compare => format!("cannot compare with {}: {e}", key.method),
            Slot::Demo(_) => format!("demo, {}: {e}", key.expression),
        };
        self.error(text);
        if self.slots.fail(slot, key, &mut self.state) {
            gpu::release(&self.render_state, slot);
        }
    }

    /// Asks for the plans the state needs, and frees the slots it no longer shows.
    fn sync(&mut self, ctx: &egui::Context) {
        self.open_faces(ctx);
        self.collect();
        self.advance(ctx, Slot::Main, Some(self.state.plan_key()));
        let trained = self.session.model.expressions();
        for (slot, key) in self.slots.followers(&self.state, &trained) {
            self.advance(ctx, slot, key);
        }
        if self.state.mix.is_some() {
            if let Err(e) = self.mix_face.follow(&self.render_state, self.slots.demo()) {
                self.error(format!("cannot mix the expressions: {e}"));
            }
        } else {
            self.mix_face.release(&self.render_state);
        }
        self.textures.follow(ctx, self.slots.main());
    }

    /// Does what `slot` needs to show `key`, or frees it (`None`).
    fn advance(&mut self, ctx: &egui::Context, slot: Slot, key: Option<PlanKey>) {
        let Some(key) = key else {
            self.builder.forget(slot);
            if self.slots.clear(slot) {
                gpu::release(&self.render_state, slot);
            }
            return;
        };
        match self.slots.next(slot, &key, self.builder.pending(slot)) {
            Next::Nothing => {}
            Next::Cancel => self.builder.forget(slot),
            Next::Recent(built) => {
                self.builder.forget(slot);
                self.show(slot, built);
            }
            Next::Build(key) => {
                let target = self.targets.get(&key.target).cloned();
                self.builder.request(ctx, slot, key, target);
            }
        }
    }

    /// Draws the whole window into `ui` (eframe's root `Ui`, or a test harness's).
    pub fn ui(&mut self, ui: &mut egui::Ui) {
        let start = Instant::now();
        let ctx = ui.ctx().clone();
        // Measured frames are those of a window with its faces, not of one waiting for them.
        let measuring = self.countdown.is_running();
        let asked = ctx.requested_repaint_last_pass();
        self.stats.frame(start, measuring && self.builder.is_idle(), asked);
        if measuring {
            ctx.request_repaint();
        }
        self.handle_input(&ctx);
        if let Some(cycle) = &mut self.cycle {
            if let Some((method, e)) = cycle.due(start, &self.session.model.expressions()) {
                self.state.method = method;
                self.state.set_expression(e);
            }
            ctx.request_repaint_after(cycle.wait(start));
        }
        self.sync(&ctx);
        self.poll_export();
        if self.state.playing {
            let dt = ctx.input(|i| i.stable_dt);
            self.state.phi = self.playback.advance(self.state.phi, dt);
            ctx.request_repaint();
        }
        if self.strip.playing {
            self.play_keyframes(ctx.input(|i| i.stable_dt));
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
            .show(ui, |ui| self.bottom(ui));
        egui::CentralPanel::default()
            .frame(egui::Frame::central_panel(&style).fill(egui::Color32::TRANSPARENT))
            .show(ui, |ui| self.faces(ui));

        self.auto_exit(&ctx);
        self.stats.ui_took(start.elapsed().as_secs_f64() * 1e3);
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
        self.landmark_keys(ctx);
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
                self.state.set_expression(e);
            }
        }
        if ctx.input(|i| i.key_pressed(egui::Key::Space)) {
            self.state.playing = !self.state.playing;
        }
    }

    /// Files dropped on the window: an image and a landmark file, together or one after the
    /// other.
    fn dropped(&mut self, paths: Vec<PathBuf>) {
        match self.open_form.dropped(paths) {
            Dropped::Open { image, landmarks } => self.open_target(&image, &landmarks),
            Dropped::NeedLandmarks(i) => {
                self.notice(format!("{}: now drop its landmarks (.pts or .json)", i.display()));
            }
            Dropped::NeedImage(l) => {
                self.notice(format!("{}: now drop the face image", l.display()));
            }
            Dropped::Nothing => {}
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
        let out = self.export_form.out();
        self.export_to(ctx, out, self.export_form.num_frames, force);
    }

    /// Starts exporting the main face's sequence (`num_frames` frames, a sheet and a GIF) into
    /// `out` on a background thread, as the Export button does; progress shows in the panel
    /// and the outcome in the message line.
    pub fn export_to(&mut self, ctx: &egui::Context, out: PathBuf, num_frames: usize, force: bool) {
        if self.export.is_some() {
            return;
        }
        let Some(main) = self.slots.main() else { return };
        let stem = forms::export_stem(&self.targets.name(&main.key.target), &main.key);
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
        let written = self.outcome.lock().map(|o| o.screenshot_done).unwrap_or(true);
        let tick = self.countdown.tick(self.builder.is_idle(), written);
        if let Some(path) = tick.screenshot {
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
        if tick.close {
            if let Ok(mut o) = self.outcome.lock() {
                if tick.screenshot_missing {
                    o.errors
                        .push(format!("no screenshot arrived within {SCREENSHOT_PATIENCE} frames"));
                }
                o.stats = self.stats.clone();
                o.controls = self.controls_cache.stats;
            }
            ctx.send_viewport_cmd(egui::ViewportCommand::Close);
        }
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
                self.targets.name(&next.target),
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
        if self.editing {
            self.landmarks_view(ui);
            return;
        }
        let phi = self.state.phi;
        if let Some(sliders) = self.state.mix {
            self.mix_view(ui, &sliders);
            return;
        }
        if self.state.demo {
            let cells: Vec<Cell> = self
                .slots
                .demo()
                .map(|(i, b)| Cell {
                    slot: Slot::Demo(i),
                    title: b.key.expression.name().to_string(),
                    size: b.plan.size(),
                })
                .collect();
            self.face_rects = grid(ui, &cells, 3, &|p, r, slot| gpu::paint_face(p, r, slot, phi));
            return;
        }
        let Some(main) = self.slots.main() else {
            self.face_rects.clear();
            self.photo_alone(ui);
            return;
        };
        let title = format!(
            "{} · {} · {}",
            self.targets.name(&main.key.target),
            main.key.expression,
            main.key.method
        );
        let mut cells = vec![Cell { slot: Slot::Main, title, size: main.plan.size() }];
        if let Some(c) = self.slots.compare() {
            cells.push(Cell {
                slot: Slot::Compare,
                title: format!("{} · {}", c.key.expression, c.key.method),
                size: c.plan.size(),
            });
        }
        let size = main.plan.size();
        let paint = |p: &egui::Painter, r, slot| self.paint_zoomable(p, r, size, slot, phi);
        self.face_rects = grid(ui, &cells, cells.len(), &paint);
        if let Some(&rect) = self.face_rects.first() {
            self.zoom_input(ui, rect, size);
            self.paint_overlays(ui, rect);
        }
    }

    /// The mix mode's face at the sliders times φ, or the photo while its plans build.
    fn mix_view(&mut self, ui: &mut egui::Ui, sliders: &[f32; NUM_SLIDERS]) {
        let Some(size) = self.mix_face.size() else {
            self.face_rects.clear();
            self.photo_alone(ui);
            return;
        };
        let (weights, keep) = self.mix_face.weights(sliders, self.state.phi);
        let named: Vec<String> = Expression::EVERY
            .iter()
            .zip(sliders)
            .filter(|(_, w)| **w > 0.0)
            .map(|(e, w)| format!("{e} {w:.2}"))
            .collect();
        let mut title = format!(
            "{} · {} · {}",
            self.targets.name(&self.state.target),
            if named.is_empty() { "mix: all at 0".to_string() } else { named.join(" + ") },
            self.state.method
        );
        if keep < 1.0 {
            title += &format!(" (kept {:.0} %: the mix folds the face)", 100.0 * keep);
        }
        let cell = Cell { slot: Slot::Main, title, size };
        self.face_rects =
            grid(ui, &[cell], 1, &|painter, rect, _| gpu::paint_mix(painter, rect, &weights));
    }

    /// No face built yet, or the first one failed: the photo itself (φ = 0) when the viewer has
    /// it, under the line above that says what is being built or what went wrong.
    fn photo_alone(&mut self, ui: &mut egui::Ui) {
        let key = self.state.target.clone();
        let Some(target) = self.targets.get(&key) else {
            ui.centered_and_justified(|ui| ui.label("building the first plan…"));
            return;
        };
        if self.photo.as_ref().is_none_or(|(k, _)| *k != key) {
            let texture = texture(ui.ctx(), "photo", &target.image);
            self.photo = Some((key.clone(), texture));
        }
        let Some((_, texture)) = &self.photo else { return };
        let area = ui.available_rect_before_wrap();
        let (w, h) = target.image.dimensions();
        let scale = (area.width() / w as f32).min(area.height() / h as f32).max(0.01);
        let rect =
            egui::Rect::from_center_size(area.center(), egui::vec2(w as f32, h as f32) * scale);
        let uv = egui::Rect::from_min_max(egui::pos2(0.0, 0.0), egui::pos2(1.0, 1.0));
        ui.painter().image(texture.id(), rect, uv, Color32::WHITE);
        ui.painter().text(
            egui::pos2(rect.center().x, rect.min.y - 4.0),
            egui::Align2::CENTER_BOTTOM,
            format!("{} · the photo (φ = 0)", self.targets.name(&key)),
            egui::FontId::proportional(14.0),
            ui.visuals().text_color(),
        );
        ui.allocate_rect(area, egui::Sense::hover());
    }

    fn paint_overlays(&mut self, ui: &mut egui::Ui, cell: egui::Rect) {
        let phi = self.state.phi;
        let overlays = self.state.overlays;
        let ctx = ui.ctx().clone();
        let Some(main) = self.slots.main() else { return };
        let rect = self.zoomed(cell, main.plan.size());
        let t = ScreenFromImage::new(rect, main.plan.size());
        let painter = ui.painter_at(cell);
        if overlays.ratio {
            let heat = self.textures.heat.get_or_insert_with(|| {
                // A plan on screen was drawn, so it passed the same checks; clear if not.
                let map = overlay::ratio_heat_map(&main.plan)
                    .unwrap_or_else(|_| image::RgbaImage::new(1, 1));
                texture(&ctx, "ratio", &map)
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
/// Lays `cells` out in `columns`, each face drawn by `paint` (painter, rectangle, slot), under its
/// title; the rectangles drawn.
fn grid(
    ui: &mut egui::Ui,
    cells: &[Cell],
    columns: usize,
    paint: &dyn Fn(&egui::Painter, egui::Rect, Slot),
) -> Vec<egui::Rect> {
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
        paint(ui.painter(), face, *slot);
        rects.push(face);
    }
    ui.allocate_rect(area, egui::Sense::hover());
    rects
}

/// The size of `rect` as the zoom's vectors ([`crate::viewer::zoom::View`]) take it.
fn size_of(rect: egui::Rect) -> glam::Vec2 {
    glam::Vec2::new(rect.width(), rect.height())
}

/// An egui texture of `image`, shrunk to the GPU's largest texture side where it is larger (a
/// photo of 16384 pixels a side is a valid target; shown as an image it needs no more pixels
/// than the window has).
fn texture(ctx: &egui::Context, name: &str, image: &image::RgbaImage) -> egui::TextureHandle {
    let max = ctx.input(|i| i.max_texture_side).max(1) as u32;
    let (w, h) = image.dimensions();
    let fit = (max as f32 / w.max(h).max(1) as f32).min(1.0);
    let side = |n: u32| ((n as f32 * fit).floor() as u32).clamp(1, max);
    let image = crate::export::shrink(image, side(w), side(h));
    let size = [image.width() as usize, image.height() as usize];
    let colour = egui::ColorImage::from_rgba_unmultiplied(size, image.as_raw());
    ctx.load_texture(name, colour, egui::TextureOptions::LINEAR)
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
