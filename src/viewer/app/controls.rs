//! The side panel of controls: the face, the expression, the method, the sample, the view and
//! the export, each in a section of its own.
//!
//! A child of [`super`] so that it reaches the viewer's fields as the rest of the UI does,
//! without making them public.

use egui::{RichText, Vec2};

use super::{PANEL_WIDTH, THUMBNAIL, Viewer};
use crate::expression::Expression;
use crate::plan::Method;
use crate::viewer::keys::{SampleKey, TargetKey};
use crate::viewer::mix::NUM_SLIDERS;

impl Viewer {
    /// Draws the side panel's sections into `ui` (the panel's scroll area).
    pub(super) fn controls(&mut self, ui: &mut egui::Ui) {
        ui.add_space(4.0);
        ui.heading(RichText::new("facefuse").strong());
        ui.label(RichText::new("expression synthesis from one neutral face").small().weak());
        ui.add_space(6.0);

        section(ui, "Target", |ui| self.target_controls(ui));
        section(ui, "Expression", |ui| {
            let mut mixing = self.state.mix.is_some();
            if ui
                .checkbox(&mut mixing, "mix expressions")
                .on_hover_text("several expressions at once, a slider each (φ scales the mix)")
                .changed()
            {
                self.state.mix = mixing.then(|| mix_from(self.state.expression));
                if mixing {
                    self.state.demo = false;
                    self.state.compare = None;
                }
            }
            if let Some(sliders) = &mut self.state.mix {
                mix_sliders(ui, sliders, &self.session.model.expressions());
                return;
            }
            egui::Grid::new("expressions").num_columns(3).spacing([4.0, 4.0]).show(ui, |ui| {
                // The six, and contempt where the dataset has it (a CK+ import).
                for (i, e) in self.session.model.expressions().into_iter().enumerate() {
                    let label = format!("{} {}", i + 1, e.name());
                    let button = egui::Button::selectable(self.state.expression == e, label)
                        .min_size(Vec2::new(84.0, 24.0));
                    if ui.add(button).on_hover_text(format!("key {}", i + 1)).clicked() {
                        self.state.set_expression(e);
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
                ui.add_enabled_ui(!self.state.demo && self.state.mix.is_none(), |ui| {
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
            if ui.checkbox(&mut self.state.demo, "all six expressions (demo)").changed() {
                self.state.mix = None;
            }
            // The main face zooms (and the comparison with it); the demo and the mix do not.
            let zoomable = !self.state.demo && self.state.mix.is_none();
            ui.add_enabled_ui(zoomable, |ui| {
                ui.horizontal(|ui| {
                    let ppp = ui.ctx().pixels_per_point();
                    if ui
                        .button("fit face")
                        .on_hover_text("zoom onto the face (or scroll over it)")
                        .clicked()
                    {
                        self.zoom_to_face(ppp);
                    }
                    if ui
                        .add_enabled(self.face_zoom.is_some(), egui::Button::new("whole photo"))
                        .clicked()
                    {
                        self.zoom_whole();
                    }
                })
            });
        });
        section(ui, "Export", |ui| self.export_controls(ui));
    }

    fn target_controls(&mut self, ui: &mut egui::Ui) {
        let current = self.targets.name(&self.state.target);
        let mut choice = self.state.target.clone();
        egui::ComboBox::from_id_salt("target")
            .selected_text(current)
            .width(PANEL_WIDTH - 40.0)
            .height(320.0)
            .show_ui(ui, |ui| {
                ui.selectable_value(&mut choice, TargetKey::NewFace, "s080 (new face)");
                for (key, name) in self.targets.files() {
                    ui.selectable_value(&mut choice, key, name);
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
        self.state.set_target(choice);
        self.landmark_controls(ui);
        if self.editing {
            return;
        }
        ui.add_space(2.0);
        ui.label(RichText::new("or open a face (or drop both files here):").small().weak());
        let w = PANEL_WIDTH - 40.0;
        ui.add(
            egui::TextEdit::singleline(&mut self.open_form.image)
                .hint_text("image .png/.jpg")
                .desired_width(w),
        );
        ui.add(
            egui::TextEdit::singleline(&mut self.open_form.landmarks)
                .hint_text("landmarks .pts/.json")
                .desired_width(w),
        );
        if ui.button("Open").clicked() {
            let (i, l) = self.open_form.paths();
            self.open_target(&i, &l);
        }
    }

    fn sample_controls(&mut self, ui: &mut egui::Ui) {
        if let Some(main) = self.slots.main() {
            ui.horizontal(|ui| {
                if let Some(t) = &self.textures.thumbnail {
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
            SampleKey::Auto => "auto (nearest)".to_string(),
            SampleKey::Subject(id) => id.clone(),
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
                ui.selectable_value(&mut choice, SampleKey::Auto, "auto (nearest)");
                for s in &self.session.dataset.subjects {
                    if s.expressions.contains_key(&e) && Some(&s.id) != target_id.as_ref() {
                        ui.selectable_value(
                            &mut choice,
                            SampleKey::Subject(s.id.clone()),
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
            egui::TextEdit::singleline(&mut self.export_form.dir)
                .hint_text("output folder")
                .desired_width(PANEL_WIDTH - 40.0),
        );
        ui.horizontal(|ui| {
            ui.add(
                egui::DragValue::new(&mut self.export_form.num_frames)
                    .range(2..=240)
                    .suffix(" frames"),
            );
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

/// The mix a switch to the mix mode starts from: the expression shown, at full intensity.
fn mix_from(expression: Expression) -> [f32; NUM_SLIDERS] {
    let mut sliders = [0.0; NUM_SLIDERS];
    if let Some(i) = Expression::EVERY.iter().position(|&e| e == expression) {
        sliders[i] = 1.0;
    }
    sliders
}

/// A slider per expression of the model (`trained`), and a button that sets them all to 0.
fn mix_sliders(ui: &mut egui::Ui, sliders: &mut [f32; NUM_SLIDERS], trained: &[Expression]) {
    egui::Grid::new("mix").num_columns(2).spacing([6.0, 4.0]).show(ui, |ui| {
        let shown = Expression::EVERY.iter().zip(sliders.iter_mut());
        for (e, w) in shown.filter(|(e, _)| trained.contains(e)) {
            ui.label(e.name());
            ui.add(egui::Slider::new(w, 0.0..=1.0).fixed_decimals(2))
                .on_hover_text(format!("intensity of {e} in the mix"));
            ui.end_row();
        }
    });
    if ui.small_button("all to 0").clicked() {
        *sliders = [0.0; NUM_SLIDERS];
    }
}
