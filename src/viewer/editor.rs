//! The landmark editor's data ([`Editor`]): the points, which were placed by hand, their
//! history and where the photo sits on screen ([`View`]); plain data and maths, no egui (the
//! window's part is `app/editing.rs`).
//!
//! Dragging a point moves its neighbours with it: the shape model is fitted twice with the
//! dragged point and every point placed by hand before pinned ([`crate::search::fit`]), once
//! with the dragged point where the drag began and once where it is now, and every other point
//! moves by the difference of the two fits, faded with its distance from the dragged point
//! ([`REACH`]). A point the user placed by hand stays where it was put; a point never touched
//! keeps its own offset from the model (a careful annotation is not snapped onto the model's
//! shape by the first drag). "Free" moves the dragged point alone. Every change is one step of
//! undo; the preview takes the points when a drag ends.

use std::path::Path;

use glam::Vec2;

use crate::landmarks::{self, Shape, pts::Origin};
use crate::plan::Target;
use crate::search::fit::{self, PINNED};
use crate::shape::PointDistributionModel;
use crate::viewer::zoom::{self, View};

/// How far from a point a press still picks it, in screen points.
pub const PICK_RADIUS: f32 = 10.0;
/// The farthest zoom, as a share of the zoom that shows the whole photo.
const MIN_SCALE_OF_FIT: f32 = 0.5;
/// "Fit face" shows the points' box grown by this share of its size on every side.
const FACE_MARGIN: f32 = 0.25;
/// How far a drag carries the other points, in RMS radii of the shape: a point at distance d
/// from the dragged one moves by the model's change times exp(−(d / (REACH·r))²). The shape
/// model's modes are global — without the fade, pulling the chin down 12 pixels on a 256-pixel
/// face moved the eye corners 5 pixels (the fit spreads its residual over the face); with it
/// they stay within a pixel and the jaw beside the chin follows.
pub const REACH: f32 = 0.5;

/// The points and which of them were placed by hand, as one step of undo keeps them.
#[derive(Clone, Debug, PartialEq)]
struct Snapshot {
    points: Shape,
    pinned: Vec<bool>,
}

/// A drag under way.
#[derive(Clone, Debug)]
struct Drag {
    /// The point dragged.
    index: usize,
    /// The points when the drag began.
    start: Snapshot,
    /// The model's fit to them with the dragged point pinned where it began; `None` in free
    /// mode (or where the model cannot be fitted): the point moves alone.
    base: Option<Shape>,
    /// How much of the model's change each point takes ([`REACH`]).
    fade: Vec<f32>,
}

/// The landmark editor on one face.
#[derive(Clone, Debug)]
pub struct Editor {
    /// The face as it was opened: its photo, and the points it came with.
    face: Target,
    /// What the window calls it.
    pub name: String,
    now: Snapshot,
    undo: Vec<Snapshot>,
    redo: Vec<Snapshot>,
    drag: Option<Drag>,
    /// Move a dragged point alone, without the model.
    pub free: bool,
    /// Where the photo is on screen.
    pub view: View,
}

impl Editor {
    /// The editor on `face` (named `name`), its points as they are, none placed by hand.
    pub fn new(name: String, face: Target) -> Editor {
        let pinned = vec![false; face.landmarks.num_points()];
        let now = Snapshot { points: face.landmarks.clone(), pinned };
        Editor {
            face,
            name,
            now,
            undo: Vec::new(),
            redo: Vec::new(),
            drag: None,
            free: false,
            view: View::default(),
        }
    }

    /// The points now.
    pub fn points(&self) -> &Shape {
        &self.now.points
    }

    /// Which points were placed by hand (held where they were put by later drags and fits).
    pub fn pinned(&self) -> &[bool] {
        &self.now.pinned
    }

    /// The photo.
    pub fn photo(&self) -> &image::RgbaImage {
        &self.face.image
    }

    /// The face with the points now: what the preview is built from (a dataset subject stays
    /// itself: never its own sample).
    pub fn edited(&self) -> Target {
        let (id, image) = (self.face.id.clone(), self.face.image.clone());
        Target { id, image, landmarks: self.now.points.clone() }
    }

    /// Whether there is a step to undo, or to redo.
    pub fn can_undo(&self) -> bool {
        !self.undo.is_empty()
    }

    /// Whether an undone step can be redone.
    pub fn can_redo(&self) -> bool {
        !self.redo.is_empty()
    }

    /// The point being dragged.
    pub fn dragged(&self) -> Option<usize> {
        self.drag.as_ref().map(|d| d.index)
    }

    /// The point nearest `p` (photo pixels) within `within` pixels.
    pub fn nearest(&self, p: Vec2, within: f32) -> Option<usize> {
        let points = self.now.points.points.iter().enumerate();
        let (i, d) = points.map(|(i, q)| (i, q.distance(p))).min_by(|a, b| a.1.total_cmp(&b.1))?;
        (d <= within).then_some(i)
    }

    /// The weights of a fit: the hand-placed points and `also` pinned.
    fn weights(&self, also: usize) -> Vec<f64> {
        let pinned = self.now.pinned.iter().enumerate();
        pinned.map(|(i, &p)| if p || i == also { PINNED } else { 1.0 }).collect()
    }

    /// Starts dragging point `index`.
    pub fn begin_drag(&mut self, pdm: &PointDistributionModel, index: usize) {
        if index >= self.now.points.num_points() {
            return;
        }
        let base = (!self.free)
            .then(|| fit::fit(pdm, &self.now.points, &self.weights(index)).ok())
            .flatten()
            .map(|c| c.shape);
        let points = &self.now.points;
        let reach = (REACH * crate::search::pyramid::radius(points)).max(1.0);
        let at = points.points[index];
        let fade =
            points.points.iter().map(|p| (-(p.distance(at) / reach).powi(2)).exp()).collect();
        self.drag = Some(Drag { index, start: self.now.clone(), base, fade });
    }

    /// Moves the dragged point to `p` (photo pixels, kept inside the photo), and the others
    /// with it (see the module docs).
    pub fn drag_to(&mut self, pdm: &PointDistributionModel, p: Vec2) {
        let Some(drag) = &self.drag else { return };
        let p = self.inside(p);
        let mut moved = drag.start.points.clone();
        moved.points[drag.index] = p;
        let now = drag.base.as_ref().and_then(|base| {
            let fitted = fit::fit(pdm, &moved, &self.weights(drag.index)).ok()?;
            Some((base, fitted.shape))
        });
        if let Some((base, fitted)) = now {
            for (i, q) in moved.points.iter_mut().enumerate() {
                if i != drag.index && !drag.start.pinned[i] {
                    let change = fitted.points[i] - base.points[i];
                    *q = self.inside(*q + change * drag.fade[i]);
                }
            }
        }
        self.now.points = moved;
    }

    /// Ends the drag: the dragged point is now placed by hand. True when the points changed
    /// (one more step of undo).
    pub fn end_drag(&mut self) -> bool {
        let Some(drag) = self.drag.take() else { return false };
        if self.now.points == drag.start.points {
            return false;
        }
        self.now.pinned[drag.index] = true;
        self.undo.push(drag.start);
        self.redo.clear();
        true
    }

    /// Replaces the points by `found` (a search from the points now: "fit again"), with the
    /// hand-placed points kept where they were put and the model bent to reach them. True when
    /// the points changed.
    pub fn refitted(&mut self, pdm: &PointDistributionModel, found: &Shape) -> bool {
        if found.num_points() != self.now.points.num_points() {
            return false;
        }
        let mut points = found.clone();
        for (i, q) in points.points.iter_mut().enumerate() {
            if self.now.pinned[i] {
                *q = self.now.points.points[i];
            }
        }
        if self.now.pinned.iter().any(|&p| p) {
            let weights = self.weights(usize::MAX);
            if let Ok(c) = fit::fit(pdm, &points, &weights) {
                points = c.shape.map(|q| self.inside(q));
            }
        }
        self.change(Snapshot { points, pinned: self.now.pinned.clone() })
    }

    /// Forgets which points were placed by hand (one step of undo). True when some were.
    pub fn release_pins(&mut self) -> bool {
        let pinned = vec![false; self.now.pinned.len()];
        self.change(Snapshot { points: self.now.points.clone(), pinned })
    }

    fn change(&mut self, next: Snapshot) -> bool {
        if next == self.now {
            return false;
        }
        self.undo.push(std::mem::replace(&mut self.now, next));
        self.redo.clear();
        true
    }

    /// Goes back one step; true when there was one.
    pub fn undo(&mut self) -> bool {
        self.drag = None;
        let Some(previous) = self.undo.pop() else { return false };
        self.redo.push(std::mem::replace(&mut self.now, previous));
        true
    }

    /// Goes forward one undone step; true when there was one.
    pub fn redo(&mut self) -> bool {
        self.drag = None;
        let Some(next) = self.redo.pop() else { return false };
        self.undo.push(std::mem::replace(&mut self.now, next));
        true
    }

    /// Writes the points to `path` (.pts, 1-based; or .json), atomically; an existing file is
    /// replaced only with `replace`.
    pub fn save(&self, path: &Path, replace: bool) -> Result<(), String> {
        if path.as_os_str().is_empty() {
            return Err("give a file to save the landmarks to (.pts or .json)".into());
        }
        if !replace && path.exists() {
            return Err(format!("{} exists; Replace overwrites it", path.display()));
        }
        landmarks::write(path, &self.now.points, Origin::OneBased).map_err(|e| e.to_string())
    }

    /// `p` moved onto the photo where it is past its edge.
    fn inside(&self, p: Vec2) -> Vec2 {
        let (w, h) = self.face.image.dimensions();
        p.clamp(Vec2::ZERO, Vec2::new(w as f32 - 1.0, h as f32 - 1.0))
    }

    /// Shows the face (its points' box with a margin) as large as `area` (screen points) takes.
    pub fn fit_face(&mut self, area: Vec2) {
        if let Some(view) = View::around(area, &self.now.points, FACE_MARGIN) {
            self.view = view;
        }
    }

    /// Shows the whole photo in `area`.
    pub fn fit_photo(&mut self, area: Vec2) {
        self.view = View::whole(area, self.photo_size());
    }

    /// Zooms by `factor` about the screen point `at` (from the area's centre), within the
    /// editor's limits for a photo shown in `area`.
    pub fn zoom(&mut self, area: Vec2, at: Vec2, factor: f32) {
        let whole = View::whole(area, self.photo_size()).scale;
        let limits = (whole * MIN_SCALE_OF_FIT, zoom::MAX_SCALE.max(whole));
        self.view.zoom_about(at, factor, limits);
    }

    fn photo_size(&self) -> Vec2 {
        let (w, h) = self.face.image.dimensions();
        Vec2::new(w as f32, h as f32)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dataset::Dataset;
    use crate::model::{Model, TrainOptions};
    use std::sync::OnceLock;

    fn model() -> &'static Model {
        static MODEL: OnceLock<Model> = OnceLock::new();
        MODEL.get_or_init(|| {
            let dataset = Dataset::builtin();
            Model::train(&dataset.training_subjects(), &TrainOptions::default()).unwrap()
        })
    }

    fn editor() -> Editor {
        let person = crate::generator::subject(crate::generator::BUILTIN_SEED, 80);
        let face = Target {
            id: None,
            image: person.render(None, 256),
            landmarks: person.landmarks_at(None, 256),
        };
        Editor::new("s080".into(), face)
    }

    #[test]
    fn a_drag_moves_the_point_exactly_and_its_neighbours_part_way() {
        let pdm = model().shape_model();
        let mut e = editor();
        let before = e.points().clone();
        // The chin (point 8) down by 12 pixels.
        e.begin_drag(pdm, 8);
        let to = before.points[8] + Vec2::new(0.0, 12.0);
        e.drag_to(pdm, to);
        assert!(e.end_drag());
        let after = e.points();
        assert!((after.points[8] - to).length() < 1e-3, "{:?}", after.points[8]);
        // Its jaw neighbours follow down, less than the chin; the eye corners stay near.
        let d = |i: usize| after.points[i].y - before.points[i].y;
        assert!(d(7) > 1.0 && d(7) < 12.0 && d(9) > 1.0 && d(9) < 12.0, "{} {}", d(7), d(9));
        for i in [36, 39, 42, 45] {
            let moved = after.points[i] - before.points[i];
            assert!(moved.length() < 1.0, "point {i} moved {moved}");
        }
        assert_eq!(e.pinned().iter().filter(|&&p| p).count(), 1);
        assert!(e.pinned()[8]);
    }

    #[test]
    fn a_hand_placed_point_stays_when_another_is_dragged() {
        let pdm = model().shape_model();
        let mut e = editor();
        let start = e.points().points[57];
        e.begin_drag(pdm, 57);
        e.drag_to(pdm, start + Vec2::new(0.0, 6.0));
        e.end_drag();
        let placed = e.points().points[57];
        // The upper lip's middle up: the lower lip's middle (placed) does not move.
        e.begin_drag(pdm, 51);
        e.drag_to(pdm, e.points().points[51] - Vec2::new(0.0, 8.0));
        e.end_drag();
        assert_eq!(e.points().points[57], placed);
        assert!(e.pinned()[51] && e.pinned()[57]);
    }

    #[test]
    fn an_edited_subject_is_still_that_subject() {
        let pdm = model().shape_model();
        let mut face = editor().edited();
        face.id = Some("s003".into());
        let mut e = Editor::new("s003".into(), face);
        e.begin_drag(pdm, 8);
        e.drag_to(pdm, e.points().points[8] + Vec2::new(0.0, 3.0));
        assert!(e.end_drag());
        let edited = e.edited();
        assert_eq!(edited.id.as_deref(), Some("s003"));
        assert_eq!(&edited.landmarks, e.points());
    }

    #[test]
    fn free_moves_one_point_alone() {
        let pdm = model().shape_model();
        let mut e = editor();
        e.free = true;
        let before = e.points().clone();
        e.begin_drag(pdm, 30);
        e.drag_to(pdm, before.points[30] + Vec2::new(5.0, -3.0));
        e.end_drag();
        let moved: Vec<usize> =
            (0..68).filter(|&i| e.points().points[i] != before.points[i]).collect();
        assert_eq!(moved, [30]);
    }

    #[test]
    fn undo_and_redo_step_through_the_changes() {
        let pdm = model().shape_model();
        let mut e = editor();
        let original = e.points().clone();
        assert!(!e.can_undo() && !e.undo());
        e.begin_drag(pdm, 0);
        e.drag_to(pdm, original.points[0] + Vec2::new(-4.0, 0.0));
        e.end_drag();
        let first = e.points().clone();
        e.begin_drag(pdm, 16);
        e.drag_to(pdm, original.points[16] + Vec2::new(4.0, 0.0));
        e.end_drag();
        let second = e.points().clone();
        assert!(e.undo());
        assert_eq!(e.points(), &first);
        assert!(e.undo());
        assert_eq!(e.points(), &original);
        assert!(e.pinned().iter().all(|&p| !p));
        assert!(e.redo() && e.redo());
        assert_eq!(e.points(), &second);
        assert!(!e.redo());
        // A new change after an undo forgets what was undone.
        e.undo();
        assert!(e.release_pins());
        assert!(!e.can_redo());
        // A press without a move is no step.
        e.begin_drag(pdm, 5);
        assert!(!e.end_drag());
        assert!(!e.release_pins());
    }

    #[test]
    fn points_stay_on_the_photo() {
        let pdm = model().shape_model();
        let mut e = editor();
        e.begin_drag(pdm, 0);
        e.drag_to(pdm, Vec2::new(-50.0, 400.0));
        e.end_drag();
        assert_eq!(e.points().points[0], Vec2::new(0.0, 255.0));
        assert!(e.points().points.iter().all(|p| p.x >= 0.0 && p.y <= 255.0));
    }

    #[test]
    fn a_refit_keeps_the_hand_placed_points() {
        let pdm = model().shape_model();
        let mut e = editor();
        e.begin_drag(pdm, 48);
        e.drag_to(pdm, e.points().points[48] + Vec2::new(-5.0, 0.0));
        e.end_drag();
        let placed = e.points().points[48];
        // A search result that moved everything 3 pixels right.
        let found = e.points().map(|p| p + Vec2::new(3.0, 0.0));
        assert!(e.refitted(pdm, &found));
        assert!((e.points().points[48] - placed).length() < 1e-3);
        assert!((e.points().points[45].x - (found.points[45].x)).abs() < 3.0);
        assert!(!e.refitted(pdm, &Shape::new(vec![Vec2::ZERO; 5])));
    }

    #[test]
    fn the_file_saved_reads_back_and_nothing_is_overwritten_unasked() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("edited.pts");
        let e = editor();
        e.save(&path, false).unwrap();
        let back = landmarks::read(&path, Origin::OneBased).unwrap();
        assert!(back.rmse(e.points()).unwrap() < 1e-3);
        let again = e.save(&path, false).unwrap_err();
        assert_eq!(again, format!("{} exists; Replace overwrites it", path.display()));
        e.save(&path, true).unwrap();
        assert_eq!(
            e.save(Path::new(""), false).unwrap_err(),
            "give a file to save the landmarks to (.pts or .json)"
        );
        let bad = e.save(&dir.path().join("points.txt"), false).unwrap_err();
        assert!(bad.contains("points.txt"), "{bad}");
    }

    #[test]
    fn fit_face_shows_the_points_larger_than_the_whole_photo() {
        let mut e = editor();
        let area = Vec2::new(500.0, 500.0);
        e.fit_photo(area);
        let whole = e.view.scale;
        e.fit_face(area);
        assert!(e.view.scale > whole, "{} vs {whole}", e.view.scale);
        // Every point is on screen, inside the area.
        for p in &e.points().points {
            let s = e.view.to_screen(*p);
            assert!(s.x.abs() < 250.0 && s.y.abs() < 250.0, "{s}");
        }
        // Zooming out stops at half the whole photo's zoom.
        e.zoom(area, Vec2::ZERO, 0.01);
        assert!((e.view.scale - whole / 2.0).abs() < 1e-4);
    }
}
