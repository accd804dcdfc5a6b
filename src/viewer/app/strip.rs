//! The bottom panel: φ's row, and in the mix mode the keyframe strip, which records keyframes
//! from the sliders, plays them, saves and loads them as a timeline file (the JSON of `facefuse
//! export --timeline`, [`crate::timeline`]) and exports them with progress.
//!
//! A child of [`super`], as the side panel's controls are.

use std::path::PathBuf;

use egui::{RichText, Vec2};

use super::Viewer;
use crate::expression::Expression;
use crate::timeline::{Ease, Timeline, TimelineFile};
use crate::viewer::export_job::{ExportJob, TimelineFrames};

/// The keyframes of the mix mode and the play head.
#[derive(Debug)]
pub(super) struct KeyframeStrip {
    /// The keyframes as a timeline file holds them.
    pub file: TimelineFile,
    /// The play head, seconds: where the next keyframe goes.
    pub t: f32,
    /// Whether the keyframes play (the sliders follow them).
    pub playing: bool,
    /// Ease of the segment that ends at the next keyframe.
    pub ease: Ease,
    /// The timeline file to save to or load from.
    pub path: String,
}

impl Default for KeyframeStrip {
    fn default() -> Self {
        KeyframeStrip {
            file: TimelineFile::empty(),
            t: 0.0,
            playing: false,
            ease: Ease::Linear,
            path: "timeline.json".into(),
        }
    }
}

impl Viewer {
    /// The bottom panel: φ's row, and the keyframes, which the mix mode enables (the row is
    /// there in every mode, so that the face does not move when the mode changes).
    pub(super) fn bottom(&mut self, ui: &mut egui::Ui) {
        self.phi_row(ui);
        let mixing = self.state.mix.is_some();
        ui.add_enabled_ui(mixing, |ui| self.keyframe_row(ui))
            .response
            .on_disabled_hover_text("keyframes record mixes: turn on \"mix expressions\"");
        ui.add_space(4.0);
    }

    /// φ's row: play, the slider, its value, the frame-time readout.
    fn phi_row(&mut self, ui: &mut egui::Ui) {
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
            let readout = match (self.show_timings, self.stats.busy) {
                (false, _) => String::new(),
                (true, true) => {
                    format!(
                        "{:.1} ms/frame · ui {:.1} ms",
                        self.stats.interval_ms, self.stats.ui_ms
                    )
                }
                // Between events the window waits: no frame time to show, only the last ui.
                (true, false) => format!("idle · ui {:.1} ms", self.stats.ui_ms),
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

    /// The keyframe strip: the play head, "key" (the sliders × φ as a keyframe there), the
    /// keyframes (click: back to one), play, clear, and the file's save, load and export.
    fn keyframe_row(&mut self, ui: &mut egui::Ui) {
        ui.horizontal(|ui| {
            let strip = &mut self.strip;
            ui.label("keyframes");
            ui.add(egui::DragValue::new(&mut strip.t).range(0.0..=600.0).speed(0.05).suffix(" s"))
                .on_hover_text("the play head: where the next keyframe goes");
            egui::ComboBox::from_id_salt("ease")
                .selected_text(match strip.ease {
                    Ease::Linear => "linear",
                    Ease::EaseInOut => "ease-in-out",
                })
                .width(90.0)
                .show_ui(ui, |ui| {
                    ui.selectable_value(&mut strip.ease, Ease::Linear, "linear");
                    ui.selectable_value(&mut strip.ease, Ease::EaseInOut, "ease-in-out");
                })
                .response
                .on_hover_text("how the motion reaches the next keyframe");
            if ui
                .button("key")
                .on_hover_text("the sliders × φ as a keyframe at the play head")
                .clicked()
            {
                let mix = self.state.mix.unwrap_or_default();
                let phi = self.state.phi;
                let named: Vec<(Expression, f32)> =
                    Expression::EVERY.iter().zip(mix).map(|(&e, w)| (e, w * phi)).collect();
                strip.file.insert(strip.t, &named, strip.ease);
                strip.t += 1.0;
            }
            let keys = key_sliders(&strip.file);
            for (k, (t, sliders)) in keys.iter().enumerate() {
                if ui
                    .small_button(format!("{} · {t:.1} s", k + 1))
                    .on_hover_text("show this keyframe")
                    .clicked()
                {
                    let mut mix = [0.0; Expression::EVERY.len()];
                    mix.iter_mut().zip(sliders).for_each(|(m, &w)| *m = w);
                    self.state.mix = Some(mix);
                    self.state.phi = 1.0;
                    self.state.playing = false;
                    self.strip.t = *t;
                }
            }
            let strip = &mut self.strip;
            let icon = if strip.playing { "stop" } else { "play keys" };
            if ui.add_enabled(keys.len() > 1, egui::Button::new(icon)).clicked() {
                strip.playing = !strip.playing;
                if strip.playing {
                    strip.t = 0.0;
                    self.state.playing = false;
                }
            }
            if ui.small_button("clear").clicked() {
                *strip = KeyframeStrip { path: strip.path.clone(), ..KeyframeStrip::default() };
            }
            ui.add(egui::TextEdit::singleline(&mut self.strip.path).desired_width(140.0))
                .on_hover_text("the timeline file (JSON), as facefuse export --timeline reads it");
            if ui.small_button("save").clicked() {
                self.save_keyframes();
            }
            if ui.small_button("load").clicked() {
                self.load_keyframes();
            }
            let busy = self.export.is_some();
            let ctx = ui.ctx().clone();
            if ui
                .add_enabled(
                    !busy && keys.len() > 1,
                    egui::Button::new(RichText::new("export keys")),
                )
                .on_hover_text("the keyframes' frames into the export folder (frames only)")
                .clicked()
            {
                let out = self.export_form.out();
                self.export_keyframes(&ctx, out, false);
            }
        });
    }

    /// Moves the play head by `dt` seconds and puts the sliders where the keyframes are then
    /// (φ = 1); stops at the last keyframe.
    pub(super) fn play_keyframes(&mut self, dt: f32) {
        let Ok(timeline) = Timeline::new(&self.strip.file) else {
            self.strip.playing = false;
            return;
        };
        self.strip.t = (self.strip.t + dt.min(0.1)).min(timeline.duration());
        self.state.mix = Some(sliders_at(&timeline, self.strip.t));
        self.state.phi = 1.0;
        if self.strip.t >= timeline.duration() {
            self.strip.playing = false;
        }
    }

    fn save_keyframes(&mut self) {
        let path = PathBuf::from(self.strip.path.trim());
        match crate::io::write_atomic(&path, self.strip.file.to_json().as_bytes()) {
            Ok(()) => self.notice(format!("saved the keyframes to {}", path.display())),
            Err(e) => self.error(format!("cannot save the keyframes to {}: {e}", path.display())),
        }
    }

    fn load_keyframes(&mut self) {
        let path = PathBuf::from(self.strip.path.trim());
        match TimelineFile::load(&path) {
            Ok((file, timeline)) => {
                let trained = self.session.model.expressions();
                if let Some(e) = timeline.expressions.iter().find(|e| !trained.contains(e)) {
                    self.error(format!("{}: the model has no {e} faces", path.display()));
                    return;
                }
                self.state.mix = Some(sliders_at(&timeline, 0.0));
                self.strip.file = file;
                self.strip.t = 0.0;
                self.notice(format!(
                    "loaded {} keyframes from {}",
                    self.strip.file.keyframes.len(),
                    path.display()
                ));
            }
            Err(e) => self.error(e.to_string()),
        }
    }

    /// The mix mode's keyframes, as a timeline file holds them.
    pub fn keyframes(&mut self) -> &mut TimelineFile {
        &mut self.strip.file
    }

    /// Exports the keyframes' frames, at the file's frame rate, into `out` (absent or empty, or
    /// any folder with `force`) on a background thread, as "export keys" does into the export
    /// form's folder; progress shows in the side panel, the outcome in the message line.
    pub fn export_keyframes(&mut self, ctx: &egui::Context, out: PathBuf, force: bool) {
        if self.export.is_some() {
            return;
        }
        let timeline = match Timeline::new(&self.strip.file) {
            Ok(t) => t,
            Err(e) => return self.error(format!("cannot export the keyframes: {e}")),
        };
        let (cells, plans) = self.mix_face.parts();
        if plans.is_empty() {
            return self.error("the mix's faces are still building");
        }
        let frames: Vec<Vec<f32>> = (0..timeline.num_frames())
            .map(|i| {
                let sliders = sliders_at(&timeline, timeline.time(i));
                cells.iter().map(|&c| sliders[c]).collect()
            })
            .collect();
        let name = self.targets.name(&self.state.target);
        let stem = crate::viewer::forms::timeline_stem(&name, self.state.method);
        let gpu = Some(self.render_state.context().clone());
        let timeline = TimelineFrames { plans: plans.to_vec(), frames, fps: timeline.fps };
        self.export = Some(ExportJob::start_timeline(timeline, gpu, stem, out, force, ctx.clone()));
    }
}

/// The mix mode's sliders at time `t` of `timeline`.
fn sliders_at(timeline: &Timeline, t: f32) -> [f32; Expression::EVERY.len()] {
    let mut sliders = [0.0; Expression::EVERY.len()];
    for (e, w) in timeline.expressions.iter().zip(timeline.weights_at(t)) {
        if let Some(i) = Expression::EVERY.iter().position(|x| x == e) {
            sliders[i] = w;
        }
    }
    sliders
}

/// Each keyframe's time and sliders, as the file holds them (checked or not: a first keyframe
/// with every slider at 0 is listed before any names an expression).
fn key_sliders(file: &TimelineFile) -> Vec<(f32, Vec<f32>)> {
    file.keyframes
        .iter()
        .map(|k| {
            let sliders =
                Expression::EVERY.iter().map(|e| k.mix.get(e.name()).copied().unwrap_or(0.0));
            (k.t, sliders.collect())
        })
        .collect()
}
