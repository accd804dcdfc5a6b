//! A part of the window that egui draws once into a texture and then shows from it, for as long
//! as it does not change: how the side panel of controls stops costing a frame.
//!
//! egui repaints the whole window every frame. On a software rasterizer, its shader over the
//! controls' few thousand small triangles (text, mostly) was about 6 ms of the viewer's frame,
//! and the controls do not change while φ plays or is dragged. [`PanelCache::show`] lets egui
//! lay out, hit-test and paint the part as always, then looks at the shapes it painted:
//!
//! - the same as the ones the texture holds: they are replaced by one paint callback that shows
//!   the texture ([`PanelTexture`], one texel per pixel, scissored to the part);
//! - the same as last frame's: they are rendered into the texture with egui's own renderer, and
//!   shown from it;
//! - changing: they are left to egui.
//!
//! The texture is the window's size and format, and the shapes go into it where they are, so
//! it holds the bytes that drawing them straight into the window gives (`render::panel`).
//!
//! Why a frame late: a glyph that first appears in a frame reaches egui's font texture on the
//! GPU only after that frame's UI code has run; by the next frame it is there.
//!
//! The part must be drawn over the window's clear colour alone (nothing of the window under
//! it), since the texture is shown opaque.

use egui::epaint::{ClippedShape, Shape};
use egui::layers::ShapeIdx;

use crate::render::{PanelTexture, RenderError, WindowGpu};

/// How often the cache was used, for tests and the frame-time readout.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct CacheStats {
    /// Frames in which the part was shown from the texture.
    pub shown: u64,
    /// Times the part was rendered into the texture.
    pub rendered: u64,
}

/// One cached part of the window (see the module docs).
pub struct PanelCache {
    enabled: bool,
    /// The part's shapes last frame.
    seen: Vec<ClippedShape>,
    /// What the texture holds.
    held: Option<Held>,
    /// Use counts.
    pub stats: CacheStats,
}

/// The texture and the shapes rendered into it.
struct Held {
    shapes: Vec<ClippedShape>,
    /// The window's size in pixels, and pixels per point, it was rendered for.
    screen: ([u32; 2], f32),
    /// Where the shapes paint, whole pixels: left, top, width, height.
    region: [u32; 4],
    texture: PanelTexture,
}

impl Default for PanelCache {
    fn default() -> Self {
        PanelCache::new(true)
    }
}

impl PanelCache {
    /// A cache; `enabled: false` leaves every frame to egui (for comparisons).
    pub fn new(enabled: bool) -> PanelCache {
        PanelCache { enabled, seen: Vec::new(), held: None, stats: CacheStats::default() }
    }

    /// Runs `add` (which paints the part into `ui`'s layer), then shows the part from the texture
    /// where it can. `background` is the window's clear colour, which the part is drawn over.
    pub fn show<R>(
        &mut self,
        ui: &mut egui::Ui,
        gpu: &WindowGpu,
        background: egui::Color32,
        add: impl FnOnce(&mut egui::Ui) -> R,
    ) -> R {
        let ctx = ui.ctx().clone();
        let layer = ui.layer_id();
        let start = ctx.graphics_mut(|g| g.entry(layer).next_idx()).0;
        let result = add(ui);
        if !self.enabled {
            return result;
        }
        let ppp = ctx.pixels_per_point();
        let window = ctx.viewport_rect();
        let size = (window.size() * ppp).round();
        let screen = ([size.x as u32, size.y as u32], ppp);

        // The steady case, every frame while φ moves: compared in place, nothing copied.
        let held = self.held.as_ref().is_some_and(|h| {
            h.screen == screen
                && ctx.graphics(|g| {
                    g.get(layer).is_some_and(|l| l.all_entries().skip(start).eq(h.shapes.iter()))
                })
        });
        if !held {
            let shapes: Vec<ClippedShape> = ctx.graphics(|g| {
                g.get(layer)
                    .map_or_else(Vec::new, |l| l.all_entries().skip(start).cloned().collect())
            });
            let Some(region) = region_in_pixels(&shapes, ppp, window) else { return result };
            let steady = shapes == self.seen && !shapes.iter().any(|s| has_callback(&s.shape));
            self.seen = shapes;
            if !steady {
                return result;
            }
            match self.render(gpu, &ctx, screen, region, background) {
                Ok(h) => {
                    self.held = Some(h);
                    self.stats.rendered += 1;
                }
                Err(e) => {
                    // egui draws the part itself from now on; the window stays right.
                    log::warn!("the controls are drawn uncached: {e}");
                    self.enabled = false;
                    self.held = None;
                    return result;
                }
            }
        }
        let Some(held) = &self.held else { return result };
        // The blit's viewport is the whole window (texel for pixel); its scissor, the part.
        let [x, y, w, h] = held.region.map(|v| v as f32 / ppp);
        let clip = egui::Rect::from_min_size(egui::pos2(x, y), egui::vec2(w, h));
        let callback = held.texture.paint_callback(window);
        ctx.graphics_mut(|g| {
            let list = g.entry(layer);
            for i in start..list.next_idx().0 {
                list.reset_shape(ShapeIdx(i));
            }
            list.add(clip, callback.into());
        });
        self.stats.shown += 1;
        result
    }

    /// Renders the shapes last seen into a texture of the window's size (the one held, if it
    /// has that size), cleared to `background`.
    fn render(
        &mut self,
        gpu: &WindowGpu,
        ctx: &egui::Context,
        (size, ppp): ([u32; 2], f32),
        region: [u32; 4],
        background: egui::Color32,
    ) -> Result<Held, RenderError> {
        let primitives = ctx.tessellate(self.seen.clone(), ppp);
        let reuse = self.held.take().map(|h| h.texture);
        let texture = PanelTexture::render(gpu, &primitives, (size, ppp), background, reuse)?;
        Ok(Held { shapes: self.seen.clone(), screen: (size, ppp), region, texture })
    }
}

/// The whole-pixel rectangle (left, top, width, height) that `shapes` can paint, within the
/// window; `None` if they paint nothing.
fn region_in_pixels(shapes: &[ClippedShape], ppp: f32, window: egui::Rect) -> Option<[u32; 4]> {
    let covered = shapes
        .iter()
        .map(|s| s.clip_rect.intersect(s.shape.visual_bounding_rect()))
        .filter(|r| r.is_positive())
        .fold(egui::Rect::NOTHING, |a, b| a.union(b))
        .intersect(window);
    if !covered.is_positive() {
        return None;
    }
    let (x0, y0) = ((covered.min.x * ppp).floor(), (covered.min.y * ppp).floor());
    let (x1, y1) = ((covered.max.x * ppp).ceil(), (covered.max.y * ppp).ceil());
    Some([x0 as u32, y0 as u32, (x1 - x0) as u32, (y1 - y0) as u32])
}

/// Whether a shape holds a paint callback (which a texture cannot stand in for).
fn has_callback(shape: &Shape) -> bool {
    match shape {
        Shape::Callback(_) => true,
        Shape::Vec(shapes) => shapes.iter().any(has_callback),
        _ => false,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shape(clip: egui::Rect, rect: egui::Rect) -> ClippedShape {
        ClippedShape {
            clip_rect: clip,
            shape: Shape::rect_filled(rect, 0.0, egui::Color32::RED),
            transform_after_tessellation: egui::emath::TSTransform::IDENTITY,
        }
    }

    #[test]
    fn the_region_covers_what_the_shapes_paint_in_whole_pixels() {
        let window = egui::Rect::from_min_size(egui::Pos2::ZERO, egui::vec2(100.0, 80.0));
        let r = |x0: f32, y0: f32, x1: f32, y1: f32| {
            egui::Rect::from_min_max(egui::pos2(x0, y0), egui::pos2(x1, y1))
        };
        // Clipped to its clip rectangle, unioned, rounded outwards, kept in the window.
        let shapes = [
            shape(r(0.0, 0.0, 50.0, 80.0), r(10.2, 5.5, 60.0, 20.0)),
            shape(r(0.0, 0.0, 100.0, 80.0), r(2.0, 30.0, 12.0, 200.0)),
        ];
        assert_eq!(region_in_pixels(&shapes, 1.0, window), Some([2, 5, 48, 75]));
        assert_eq!(region_in_pixels(&shapes, 2.0, window), Some([4, 11, 96, 149]));
        // Nothing painted, or all of it clipped away: no region.
        assert_eq!(region_in_pixels(&[], 1.0, window), None);
        let clipped = [shape(r(0.0, 0.0, 5.0, 5.0), r(10.0, 10.0, 20.0, 20.0))];
        assert_eq!(region_in_pixels(&clipped, 1.0, window), None);
    }

    #[test]
    fn paint_callbacks_are_found_inside_shape_lists() {
        let plain = Shape::rect_filled(egui::Rect::ZERO, 0.0, egui::Color32::RED);
        let callback = Shape::Callback(egui::PaintCallback {
            rect: egui::Rect::ZERO,
            callback: std::sync::Arc::new(()),
        });
        assert!(!has_callback(&plain));
        assert!(has_callback(&callback));
        assert!(has_callback(&Shape::Vec(vec![plain.clone(), Shape::Vec(vec![callback])])));
        assert!(!has_callback(&Shape::Vec(vec![plain])));
    }
}
