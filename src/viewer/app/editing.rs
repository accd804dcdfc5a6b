//! The landmark editor in the window: the photo with its points at any zoom on the left, the
//! expression preview on the right, the editor's buttons in the side panel.
//!
//! Press on a point and drag it (the others follow by the shape model, see
//! [`crate::viewer::editor`]); press elsewhere and drag to move the photo; scroll to zoom about
//! the pointer. When a drag ends the edited face becomes the target ([`TargetKey::Edited`]) and
//! its plans are built on the worker threads as for any face, the old preview staying until the
//! new one is there. Ctrl+Z undoes, Ctrl+Shift+Z (or Ctrl+Y) redoes.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use egui::{Color32, Pos2, Rect, RichText, Sense, Stroke, Vec2};

use super::{Cell, Viewer, grid, size_of, texture};
use crate::landmarks::ibug68;
use crate::locate::Finder;
use crate::model::Model;
use crate::viewer::editor::{Editor, PICK_RADIUS};
use crate::viewer::gpu::{self, Slot};
use crate::viewer::keys::TargetKey;

/// The editor's share of the central area's width; the preview has the rest.
const EDITOR_SHARE: f32 = 0.62;
/// Radius of a drawn point, screen points.
const POINT_RADIUS: f32 = 3.0;
/// A point as the search or a file put it.
const POINT: Color32 = Color32::from_rgb(90, 230, 120);
/// A point placed by hand.
const PLACED: Color32 = Color32::from_rgb(255, 170, 40);
/// The lines between a feature's points.
const CONTOUR: Color32 = Color32::from_rgba_premultiplied(60, 160, 90, 150);

/// The editor and what the window keeps for it.
pub(in crate::viewer) struct EditorPanel {
    /// The points and their history.
    pub(in crate::viewer) editor: Editor,
    /// The key the points are shown under: the face opened, then its latest edit.
    key: TargetKey,
    /// The photo's texture.
    texture: Option<egui::TextureHandle>,
    /// The file the Save button writes.
    save_to: String,
    /// The editor's area last frame, screen points (the buttons fit the view to it).
    area: Option<Rect>,
    /// Whether a drag moves the photo (it began away from every point).
    panning: bool,
}

/// Where the editor saves the landmarks of the face `name` unless told otherwise: beside the
/// file they were read from, as `STEM-edited.pts` (or the first free `-2`, `-3`…), or in the
/// current folder.
fn default_save_path(name: &str, read_from: Option<&Path>) -> PathBuf {
    let file = crate::viewer::forms::file_safe(name);
    let path = match read_from {
        Some(p) => {
            let stem = p.file_stem().map_or(file, |s| s.to_string_lossy().into_owned());
            p.with_file_name(format!("{stem}-edited.pts"))
        }
        None => PathBuf::from(format!("{file}-edited.pts")),
    };
    crate::io::first_free(&path)
}

impl Viewer {
    /// Opens the landmark editor on the face shown (once the viewer has it: a face opened from
    /// files at once, a built-in one after its first plan). False while there is no face yet.
    pub fn edit_landmarks(&mut self) -> bool {
        let key = self.state.target.clone();
        // The editor shows one face: not the demo's six, nor a mix.
        self.state.demo = false;
        self.state.mix = None;
        if self.landmarks.as_ref().is_some_and(|p| p.key == key) {
            self.editing = true;
            return true;
        }
        let Some(target) = self.targets.get(&key) else { return false };
        let name = self.targets.name(&key);
        let save_to = default_save_path(&name, self.targets.landmark_file(&key));
        self.landmarks = Some(EditorPanel {
            editor: Editor::new(name, target.clone()),
            key,
            texture: None,
            save_to: save_to.display().to_string(),
            area: None,
            panning: false,
        });
        self.editing = true;
        true
    }

    /// Opens the editor as soon as the face shown is there (`view --edit-landmarks`).
    pub fn open_editor_when_ready(&mut self) {
        self.editing = true;
    }

    /// Leaves the editor (its points and history stay, for the face they were made on).
    pub fn close_landmarks(&mut self) {
        self.editing = false;
    }

    /// The landmark editor, while it is open.
    pub fn landmark_editor(&self) -> Option<&Editor> {
        self.landmarks.as_ref().filter(|_| self.editing).map(|p| &p.editor)
    }

    /// The landmark editor's rectangle on screen last frame (points), while it is open.
    pub fn landmark_area(&self) -> Option<Rect> {
        self.landmarks.as_ref().filter(|_| self.editing).and_then(|p| p.area)
    }

    /// Undoes the editor's last change (the preview follows).
    pub fn undo_landmarks(&mut self) {
        if self.landmarks.as_mut().is_some_and(|p| p.editor.undo()) {
            self.landmarks_changed();
        }
    }

    /// Redoes the change undone last.
    pub fn redo_landmarks(&mut self) {
        if self.landmarks.as_mut().is_some_and(|p| p.editor.redo()) {
            self.landmarks_changed();
        }
    }

    /// Writes the editor's points to `path` (see [`Editor::save`]); the outcome is in the
    /// message line.
    pub fn save_landmarks(&mut self, path: &Path, replace: bool) {
        let Some(panel) = &self.landmarks else { return };
        match panel.editor.save(path, replace) {
            Ok(()) => self.notice(format!("saved the landmarks to {}", path.display())),
            Err(e) => self.error(format!("cannot save the landmarks: {e}")),
        }
    }

    /// Finds the landmarks again from the editor's points ("fit again") by the session's finder
    /// (the face mesh in the crop they set, or the search from them), keeping the points placed
    /// by hand.
    pub fn fit_landmarks_again(&mut self) {
        let finder = self.session.finder;
        let searcher = match finder {
            Finder::Mesh => None,
            Finder::Asm => match self.landmark_finder() {
                Ok(m) => Some(m),
                Err(e) => return self.error(format!("cannot fit again: {e}")),
            },
        };
        let session = self.session.clone();
        let model = searcher.as_deref().unwrap_or(&session.model);
        let Some(panel) = &mut self.landmarks else { return };
        let name = PathBuf::from(&panel.editor.name);
        let from = panel.editor.points().clone();
        match crate::locate::refit(panel.editor.photo(), &name, model, &from, finder) {
            Ok(found) => {
                let changed = panel.editor.refitted(session.model.shape_model(), &found.shape);
                let text = match finder {
                    Finder::Mesh => "fitted again: the face mesh about these points".to_string(),
                    Finder::Asm => format!(
                        "fitted again: {} search steps, fit score {:.1}",
                        found.steps, found.score
                    ),
                };
                self.notice(text);
                if changed {
                    self.landmarks_changed();
                }
            }
            Err(e) => self.error(format!("cannot fit again: {e}")),
        }
    }

    /// The model whose profiles search the photo: the session's, or the session's shape model
    /// with the built-in faces' profiles (made once).
    fn landmark_finder(&mut self) -> Result<Arc<Model>, String> {
        if let Some(m) = &self.finder {
            return Ok(m.clone());
        }
        let model = &self.session.model;
        let points = model.shape_model().num_points();
        if points != ibug68::NUM_POINTS {
            return Err(format!("landmarks are found with 68-point models; this one has {points}"));
        }
        let finder = Arc::new(match model.search_model() {
            Some(_) => model.clone(),
            None => {
                let search = crate::locate::builtin_search().map_err(|e| e.to_string())?;
                model.clone().with_search(search)
            }
        });
        self.finder = Some(finder.clone());
        Ok(finder)
    }

    /// The editor's points became the preview's face.
    fn landmarks_changed(&mut self) {
        let Some(panel) = &mut self.landmarks else { return };
        let name = format!("{} (edited)", panel.editor.name);
        let key = self.targets.add_edited(name, panel.editor.edited());
        panel.key = key.clone();
        // Not `set_target`: the sample picked for the face still suits it.
        self.state.target = key;
    }

    /// Ctrl+Z and Ctrl+Shift+Z / Ctrl+Y, while the editor is open.
    pub(super) fn landmark_keys(&mut self, ctx: &egui::Context) {
        if !self.editing {
            return;
        }
        let (undo, redo) = ctx.input_mut(|i| {
            let redo = i
                .consume_key(egui::Modifiers::COMMAND | egui::Modifiers::SHIFT, egui::Key::Z)
                || i.consume_key(egui::Modifiers::COMMAND, egui::Key::Y);
            (i.consume_key(egui::Modifiers::COMMAND, egui::Key::Z), redo)
        });
        if undo {
            self.undo_landmarks();
        }
        if redo {
            self.redo_landmarks();
        }
    }

    /// In the side panel's target section: open the editor, and its buttons while open.
    pub(super) fn landmark_controls(&mut self, ui: &mut egui::Ui) {
        let mut open = self.editing;
        let have_face = self.targets.get(&self.state.target).is_some();
        ui.add_enabled_ui(have_face || open, |ui| {
            ui.checkbox(&mut open, "edit landmarks")
                .on_hover_text("drag points over the photo; the preview follows when a drag ends");
        });
        if open != self.editing {
            if open {
                self.edit_landmarks();
            } else {
                self.close_landmarks();
            }
        }
        if !self.editing {
            return;
        }
        let Some(panel) = &mut self.landmarks else { return };
        let area = panel.area.map(size_of);
        ui.horizontal(|ui| {
            if ui.button("fit face").on_hover_text("zoom to the face's points").clicked()
                && let Some(a) = area
            {
                panel.editor.fit_face(a);
            }
            if ui.button("whole photo").clicked()
                && let Some(a) = area
            {
                panel.editor.fit_photo(a);
            }
        });
        ui.checkbox(&mut panel.editor.free, "free: move one point alone")
            .on_hover_text("off: the other points follow the dragged one by the shape model");
        let placed = panel.editor.pinned().iter().filter(|&&p| p).count();
        let (can_undo, can_redo) = (panel.editor.can_undo(), panel.editor.can_redo());
        let mut action = None;
        ui.horizontal(|ui| {
            if ui.add_enabled(can_undo, egui::Button::new("undo")).clicked() {
                action = Some(Action::Undo);
            }
            if ui.add_enabled(can_redo, egui::Button::new("redo")).clicked() {
                action = Some(Action::Redo);
            }
            if ui
                .button("fit again")
                .on_hover_text("search the photo again from these points; placed points stay")
                .clicked()
            {
                action = Some(Action::FitAgain);
            }
        });
        ui.horizontal(|ui| {
            ui.label(RichText::new(format!("{placed} placed by hand")).small().weak());
            if ui.add_enabled(placed > 0, egui::Button::new("release").small()).clicked() {
                action = Some(Action::Release);
            }
        });
        let label = ui.label(RichText::new("save to").small().weak());
        ui.add(
            egui::TextEdit::singleline(&mut panel.save_to).desired_width(super::PANEL_WIDTH - 40.0),
        )
        .labelled_by(label.id);
        ui.horizontal(|ui| {
            if ui.button("Save").on_hover_text("write the points as .pts (1-based)").clicked() {
                action = Some(Action::Save(false));
            }
            if ui.button("Replace").on_hover_text("save over an existing file").clicked() {
                action = Some(Action::Save(true));
            }
        });
        let path = PathBuf::from(panel.save_to.trim());
        match action {
            Some(Action::Undo) => self.undo_landmarks(),
            Some(Action::Redo) => self.redo_landmarks(),
            Some(Action::FitAgain) => self.fit_landmarks_again(),
            Some(Action::Release)
                if self.landmarks.as_mut().is_some_and(|p| p.editor.release_pins()) =>
            {
                self.landmarks_changed();
            }
            Some(Action::Save(replace)) => self.save_landmarks(&path, replace),
            Some(Action::Release) | None => {}
        }
    }

    /// The central area in the editor: the photo with its points, and the preview beside it.
    pub(super) fn landmarks_view(&mut self, ui: &mut egui::Ui) {
        if self.landmarks.as_ref().is_none_or(|p| p.key != self.state.target)
            && !self.edit_landmarks()
        {
            // Another face was picked that is not made yet: its first plan is on the way.
            ui.centered_and_justified(|ui| ui.label("building the face…"));
            return;
        }
        let area = ui.available_rect_before_wrap();
        let split = area.min.x + area.width() * EDITOR_SHARE;
        let left = Rect::from_min_max(area.min, egui::pos2(split - 5.0, area.max.y));
        let right = Rect::from_min_max(egui::pos2(split + 5.0, area.min.y), area.max);
        self.editor_area(ui, left);
        let mut preview = ui.new_child(egui::UiBuilder::new().max_rect(right));
        let phi = self.state.phi;
        self.face_rects = match self.slots.main() {
            Some(main) => {
                let title = format!("preview · {} · {}", main.key.expression, main.key.method);
                let cell = Cell { slot: Slot::Main, title, size: main.plan.size() };
                grid(&mut preview, &[cell], 1, &|p, r, slot| gpu::paint_face(p, r, slot, phi))
            }
            None => {
                preview.centered_and_justified(|ui| ui.label("building the preview…"));
                Vec::new()
            }
        };
        ui.allocate_rect(area, Sense::hover());
    }

    /// The photo, its points and their drags in `rect`.
    fn editor_area(&mut self, ui: &mut egui::Ui, rect: Rect) {
        let pdm = self.session.model.shape_model();
        let Some(panel) = &mut self.landmarks else { return };
        if panel.area.is_none() {
            panel.editor.fit_face(size_of(rect));
        }
        panel.area = Some(rect);
        let response =
            ui.interact(rect, ui.scope_id().with("landmark editor"), Sense::click_and_drag());
        let centre = rect.center();
        let local = |p: Pos2| glam::Vec2::new(p.x - centre.x, p.y - centre.y);
        let editor = &mut panel.editor;
        if response.drag_started_by(egui::PointerButton::Primary)
            && let Some(origin) = ui.input(|i| i.pointer.press_origin())
        {
            let at = editor.view.to_photo(local(origin));
            match editor.nearest(at, PICK_RADIUS / editor.view.scale) {
                Some(i) => editor.begin_drag(pdm, i),
                None => panel.panning = true,
            }
        }
        if response.dragged() {
            if editor.dragged().is_some() {
                if let Some(p) = response.interact_pointer_pos() {
                    editor.drag_to(pdm, editor.view.to_photo(local(p)));
                }
            } else if panel.panning {
                let d = response.drag_delta();
                editor.view.pan(glam::Vec2::new(d.x, d.y));
            }
        }
        let mut changed = false;
        if response.drag_stopped() {
            panel.panning = false;
            changed = editor.end_drag();
        }
        if let Some(at) = response.hover_pos() {
            let scroll = ui.input(|i| i.smooth_scroll_delta.y);
            if scroll != 0.0 {
                editor.zoom(size_of(rect), local(at), (scroll / 200.0).exp());
            }
        }
        let texture = panel
            .texture
            .get_or_insert_with(|| texture(ui.ctx(), "landmark photo", editor.photo()));
        paint_editor(&ui.painter_at(rect), rect, editor, texture);
        if changed {
            self.landmarks_changed();
        }
    }
}

/// A button of the editor's section, done after the section is drawn.
enum Action {
    Undo,
    Redo,
    FitAgain,
    Release,
    Save(bool),
}

/// The photo at the editor's view, the contours between its points, the points.
fn paint_editor(painter: &egui::Painter, rect: Rect, editor: &Editor, photo: &egui::TextureHandle) {
    let centre = rect.center();
    let at = |v: glam::Vec2| centre + Vec2::new(v.x, v.y);
    let (w, h) = editor.photo().dimensions();
    let (lo, hi) = editor.view.photo_rect(glam::Vec2::new(w as f32, h as f32));
    let uv = Rect::from_min_max(egui::pos2(0.0, 0.0), egui::pos2(1.0, 1.0));
    painter.image(photo.id(), Rect::from_min_max(at(lo), at(hi)), uv, Color32::WHITE);
    let points = &editor.points().points;
    let screen: Vec<Pos2> = points.iter().map(|p| at(editor.view.to_screen(*p))).collect();
    if points.len() == ibug68::NUM_POINTS {
        for c in ibug68::feature_contours() {
            let mut line: Vec<Pos2> = screen[c.range.clone()].to_vec();
            if c.closed {
                line.push(screen[c.range.start]);
            }
            painter.add(egui::Shape::line(line, Stroke::new(1.0, CONTOUR)));
        }
    }
    let dragged = editor.dragged();
    for (i, (&s, &placed)) in screen.iter().zip(editor.pinned()).enumerate() {
        let fill = if placed || dragged == Some(i) { PLACED } else { POINT };
        let r = if dragged == Some(i) { POINT_RADIUS + 2.0 } else { POINT_RADIUS };
        painter.circle(s, r, fill, Stroke::new(1.0, Color32::from_black_alpha(180)));
    }
    let hint = painter.layout_no_wrap(
        format!(
            "{} · drag a point · drag the photo to move it · scroll to zoom ({:.0} %)",
            editor.name,
            100.0 * editor.view.scale
        ),
        egui::FontId::proportional(12.0),
        Color32::from_gray(235),
    );
    let at = rect.left_bottom() + Vec2::new(0.0, -hint.size().y - 8.0);
    let back = Rect::from_min_size(at, hint.size() + Vec2::new(12.0, 8.0));
    painter.rect_filled(back, 0.0, Color32::from_black_alpha(160));
    painter.galley(at + Vec2::new(6.0, 4.0), hint, Color32::from_gray(235));
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_save_path_is_beside_the_landmarks_read_and_never_taken() {
        let dir = tempfile::tempdir().unwrap();
        let read = dir.path().join("me.pts");
        assert_eq!(default_save_path("me", Some(&read)), dir.path().join("me-edited.pts"));
        std::fs::write(dir.path().join("me-edited.pts"), "taken").unwrap();
        assert_eq!(default_save_path("me", Some(&read)), dir.path().join("me-edited-2.pts"));
        assert_eq!(default_save_path("s080 (new face)", None), PathBuf::from("s080-edited.pts"));
    }
}
