//! Overlays drawn over the face with egui's painter: the landmarks and the mesh at the current φ
//! (from the plan's positions, the same numbers the vertex shader lerps), and the ratio image R
//! as a heat map.
//!
//! The heat map is computed on the CPU once per plan, not per frame: it is a picture of the
//! plan, not part of the render path. It uses the CPU reference renderer
//! ([`crate::render::cpu`]) on a copy of the plan whose B is a flat grey of 0.2 in linear
//! light: at φ = 1, out = 0.2·R, and 0.2 × the default upper clamp 5 = 1, so every R the plan
//! can produce is recovered as out / 0.2 without clipping.

use egui::{Color32, Pos2, Rect, Shape, Stroke};
use glam::Vec2;
use image::{Rgba, RgbaImage};

use crate::plan::SynthesisPlan;
use crate::render::{RenderError, cpu};
use crate::texture::color::{decode, encode};

/// Which overlays are shown.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Overlays {
    /// The 68 landmarks at φ.
    pub landmarks: bool,
    /// The mesh's triangles at φ.
    pub mesh: bool,
    /// The ratio image R (at φ = 1) as a heat map.
    pub ratio: bool,
}

/// Linear grey of the heat-map probe (see the module docs).
const PROBE_LINEAR: f32 = 0.2;
/// |ln R| at which the heat map saturates: R = 2 (twice as bright) or ½ (a deep wrinkle).
const HEAT_SATURATION: f32 = std::f32::consts::LN_2;

/// The ratio image of `plan` at φ = 1, in output pixels, as a premultiplied-free RGBA heat map:
/// red where the expression brightens (R > 1), blue where it darkens (R < 1), transparent where
/// R = 1 (outside the face mask). Paper eq. (4): R = clamp((a' + ε)/(a + ε)), masked by m.
pub fn ratio_heat_map(plan: &SynthesisPlan) -> Result<RgbaImage, RenderError> {
    let mut probe = plan.clone();
    let byte = encode(PROBE_LINEAR);
    let grey = decode(byte);
    let (w, h) = plan.size();
    probe.target = RgbaImage::from_pixel(w, h, Rgba([byte, byte, byte, 255]));
    let out = cpu::render(&probe, 1.0)?;
    Ok(RgbaImage::from_fn(w, h, |x, y| {
        let p = out.get_pixel(x, y);
        let ln_r = (0..3).map(|k| (decode(p[k]) / grey).max(1e-4).ln()).sum::<f32>() / 3.0;
        heat_colour(ln_r)
    }))
}

/// The heat-map colour of ln R.
fn heat_colour(ln_r: f32) -> Rgba<u8> {
    let t = (ln_r / HEAT_SATURATION).clamp(-1.0, 1.0);
    // Below the 8-bit quantization of the probe (about 1 % in R) is noise, not ratio.
    let strength = ((t.abs() - 0.02) / 0.98).max(0.0);
    let alpha = (strength.sqrt() * 220.0).round() as u8;
    if t >= 0.0 { Rgba([255, 80, 40, alpha]) } else { Rgba([40, 120, 255, alpha]) }
}

/// Maps the plan's output pixels onto a screen rectangle: pixel centre (i, j) sits at the centre
/// of the (i, j)-th cell of `rect` (docs/design.md pixel convention).
#[derive(Clone, Copy, Debug)]
pub struct ScreenFromImage {
    /// The rectangle the face is drawn in, points.
    pub rect: Rect,
    /// Points per image pixel.
    pub scale: f32,
}

impl ScreenFromImage {
    /// The transform for an image of `size` drawn over `rect`.
    pub fn new(rect: Rect, size: (u32, u32)) -> ScreenFromImage {
        ScreenFromImage { rect, scale: rect.width() / size.0.max(1) as f32 }
    }

    /// A point of the image (pixels) on the screen (points).
    pub fn apply(&self, p: Vec2) -> Pos2 {
        self.rect.min + egui::vec2((p.x + 0.5) * self.scale, (p.y + 0.5) * self.scale)
    }
}

/// Paints the mesh wireframe of `plan` at φ.
pub fn paint_mesh(painter: &egui::Painter, plan: &SynthesisPlan, phi: f32, t: ScreenFromImage) {
    let pos: Vec<Pos2> = plan.positions(phi).into_iter().map(|p| t.apply(p)).collect();
    let stroke = Stroke::new(0.7, Color32::from_rgba_unmultiplied(120, 255, 170, 150));
    let mut shapes = Vec::with_capacity(plan.mesh.triangles.len());
    for tri in &plan.mesh.triangles {
        let [a, b, c] = tri.map(|i| pos.get(i as usize).copied());
        if let (Some(a), Some(b), Some(c)) = (a, b, c) {
            shapes.push(Shape::closed_line(vec![a, b, c], stroke));
        }
    }
    painter.extend(shapes);
}

/// Paints landmarks (pixels of the output) as dots.
pub fn paint_landmarks(painter: &egui::Painter, points: &[Vec2], t: ScreenFromImage) {
    let radius = (1.6 * t.scale).clamp(1.5, 3.5);
    let fill = Color32::from_rgb(255, 220, 60);
    let stroke = Stroke::new(0.8, Color32::from_black_alpha(180));
    painter.extend(points.iter().map(|&p| Shape::circle_filled(t.apply(p), radius, fill)));
    painter.extend(points.iter().map(|&p| Shape::circle_stroke(t.apply(p), radius, stroke)));
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_plan::test_plan;

    #[test]
    fn heat_map_is_clear_where_the_ratio_is_one() {
        let plan = test_plan(64, 48);
        let heat = ratio_heat_map(&plan).unwrap();
        assert_eq!(heat.dimensions(), (64, 48));
        // Border vertices have mask 0: R = 1 at the image corners.
        assert_eq!(heat.get_pixel(0, 0)[3], 0);
        // The sample expression has wrinkles and a highlight: somewhere R is far from 1.
        assert!(heat.pixels().any(|p| p[3] > 100));
    }

    #[test]
    fn heat_colours_by_sign() {
        assert_eq!(heat_colour(0.0)[3], 0);
        assert!(heat_colour(1.0)[0] > heat_colour(1.0)[2]);
        assert!(heat_colour(-1.0)[2] > heat_colour(-1.0)[0]);
    }
}
