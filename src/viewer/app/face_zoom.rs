//! Zooming the main face (and the comparison beside it, at the same zoom): scroll over it to
//! zoom about the pointer, drag it to move it, *fit face* and *whole photo* in the View section.
//! A 1920×1080 photo's face is a small part of the window otherwise.
//!
//! The face is drawn stretched over its zoomed rectangle and cut to its cell
//! ([`gpu::paint_face_zoomed`]), the overlays with it; nothing is rendered again: the zoom is
//! the blit's, the face's texture stays at the photo's resolution.

use egui::{Rect, Sense, Vec2};

use super::{Viewer, size_of};
use crate::render::MAX_ZOOMED_SIDE;
use crate::viewer::gpu::{self, Slot};
use crate::viewer::zoom::{self, View};

/// "Fit face" shows the target's landmarks' box grown by this share of its size on every side.
const FACE_MARGIN: f32 = 0.3;

/// The main face's zoom, for faces of one size.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct FaceZoom {
    /// The face's size in pixels.
    size: (u32, u32),
    /// Where it is in its cell (screen points from the cell's centre).
    view: View,
}

/// The zoom limits for a face of `size` fitted into `cell`: the fitted scale (the whole photo),
/// and the closer of 16 points per pixel and [`MAX_ZOOMED_SIDE`] pixels a side.
fn limits(cell: Rect, size: (u32, u32), pixels_per_point: f32) -> (f32, f32) {
    let fitted = cell.width() / size.0.max(1) as f32;
    let longest = size.0.max(size.1).max(1) as f32;
    let closest = zoom::MAX_SCALE.min(MAX_ZOOMED_SIDE / pixels_per_point / longest);
    (fitted, closest.max(fitted))
}

/// The rectangle a face takes at `view` in `cell`.
fn face_rect(cell: Rect, size: (u32, u32), view: &View) -> Rect {
    let (lo, hi) = view.photo_rect(glam::Vec2::new(size.0 as f32, size.1 as f32));
    let c = cell.center();
    Rect::from_min_max(c + Vec2::new(lo.x, lo.y), c + Vec2::new(hi.x, hi.y))
}

impl Viewer {
    /// Zooms the main face onto its landmarks (the View section's *fit face*), once it is built
    /// and drawn.
    pub fn zoom_to_face(&mut self, pixels_per_point: f32) {
        let (Some(main), Some(&cell)) = (self.slots.main(), self.face_rects.first()) else {
            return;
        };
        let size = main.plan.size();
        let face = main.info.shapes.at(self.state.phi);
        let Some(mut view) = View::around(size_of(cell), &face, FACE_MARGIN) else { return };
        let (fitted, closest) = limits(cell, size, pixels_per_point);
        view.scale = view.scale.clamp(fitted, closest);
        self.face_zoom = Some(FaceZoom { size, view });
    }

    /// Shows the whole face again (*whole photo*).
    pub fn zoom_whole(&mut self) {
        self.face_zoom = None;
    }

    /// The main face's zoom, screen points per pixel; `None` while the whole face is shown.
    pub fn face_scale(&self) -> Option<f32> {
        self.face_zoom.map(|z| z.view.scale)
    }

    /// Where a face of `size` drawn in `cell` lies: zoomed, or the cell itself.
    pub(super) fn zoomed(&self, cell: Rect, size: (u32, u32)) -> Rect {
        match &self.face_zoom {
            Some(z) if z.size == size => face_rect(cell, size, &z.view),
            _ => cell,
        }
    }

    /// Paints the main or comparison face at `phi` in `cell`, zoomed as the main face is.
    pub(super) fn paint_zoomable(
        &self,
        painter: &egui::Painter,
        cell: Rect,
        size: (u32, u32),
        slot: Slot,
        phi: f32,
    ) {
        let face = self.zoomed(cell, size);
        if face == cell {
            gpu::paint_face(painter, cell, slot, phi);
        } else {
            gpu::paint_face_zoomed(painter, cell, face, slot, phi);
        }
    }

    /// Scroll and drag over the main face (in `cell`, of `size` pixels).
    pub(super) fn zoom_input(&mut self, ui: &egui::Ui, cell: Rect, size: (u32, u32)) {
        let response = ui.interact(cell, ui.scope_id().with("face zoom"), Sense::drag());
        let ppp = ui.ctx().pixels_per_point();
        let (fitted, closest) = limits(cell, size, ppp);
        let mut view = match self.face_zoom {
            Some(z) if z.size == size => z.view,
            _ => View::whole(size_of(cell), glam::Vec2::new(size.0 as f32, size.1 as f32)),
        };
        let mut changed = false;
        if let Some(at) = response.hover_pos() {
            let scroll = ui.input(|i| i.smooth_scroll_delta.y);
            if scroll != 0.0 {
                let at = glam::Vec2::new(at.x - cell.center().x, at.y - cell.center().y);
                view.zoom_about(at, (scroll / 200.0).exp(), (fitted, closest));
                changed = true;
            }
        }
        if response.dragged() && self.face_zoom.is_some() {
            let d = response.drag_delta();
            view.pan(glam::Vec2::new(d.x, d.y));
            changed = true;
        }
        if changed {
            // Back at the whole photo's zoom: the face is fitted again, centred.
            self.face_zoom = (view.scale > fitted * 1.001).then_some(FaceZoom { size, view });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_zoomed_face_keeps_its_aspect_and_the_limits_cap_its_side() {
        let cell = Rect::from_min_size(egui::pos2(100.0, 50.0), Vec2::new(480.0, 270.0));
        let size = (1920, 1080);
        let (fitted, closest) = limits(cell, size, 1.0);
        assert!((fitted - 0.25).abs() < 1e-6);
        // 4096 pixels over the photo's 1920: a zoom of 2.13 at most.
        assert!((closest - 4096.0 / 1920.0).abs() < 1e-5, "{closest}");
        let whole = View::whole(size_of(cell), glam::Vec2::new(1920.0, 1080.0));
        let r = face_rect(cell, size, &whole);
        assert!((r.min - cell.min).length() < 1e-3 && (r.max - cell.max).length() < 1e-3);
        let mut view = whole;
        view.zoom_about(glam::Vec2::ZERO, 4.0, (fitted, closest));
        let r = face_rect(cell, size, &view);
        assert!((r.width() - 1920.0).abs() < 1e-3 && (r.height() - 1080.0).abs() < 1e-3);
        assert!((r.center() - cell.center()).length() < 1e-3);
    }
}
