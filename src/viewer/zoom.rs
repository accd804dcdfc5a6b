//! Where a photo is on screen when it is shown zoomed ([`View`]): the landmark editor's photo,
//! and the main face of the viewer. Plain maths, no egui.

use glam::Vec2;

/// The closest zoom, screen points per photo pixel.
pub const MAX_SCALE: f32 = 16.0;

/// Where the photo is on screen: its zoom, and the photo point at the middle of the area.
///
/// Photo coordinates here are pixel edges (pixel i covers [i, i + 1)); a landmark, given at its
/// pixel's centre, is at edge coordinate p + ½ (docs/design.md pixel convention). Screen
/// coordinates are points from the area's centre.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct View {
    /// Screen points per photo pixel.
    pub scale: f32,
    /// The photo point (pixel edges) shown at the area's centre.
    pub centre: Vec2,
}

impl Default for View {
    fn default() -> Self {
        View { scale: 1.0, centre: Vec2::ZERO }
    }
}

impl View {
    /// The view that shows the box `lo`–`hi` (pixel edges) whole and centred in `area`.
    pub fn fitting(area: Vec2, lo: Vec2, hi: Vec2) -> View {
        let size = (hi - lo).max(Vec2::ONE);
        let scale = (area.x / size.x).min(area.y / size.y).clamp(1e-3, MAX_SCALE);
        View { scale, centre: (lo + hi) / 2.0 }
    }

    /// The view that shows a whole photo of `size` pixels in `area`.
    pub fn whole(area: Vec2, size: Vec2) -> View {
        View::fitting(area, Vec2::ZERO, size)
    }

    /// The view that shows the box of `shape`'s points (pixel centres) grown by `margin` of its
    /// size on every side; `None` for a shape without points.
    pub fn around(area: Vec2, shape: &crate::landmarks::Shape, margin: f32) -> Option<View> {
        let (lo, hi) = shape.bounds()?;
        let grow = (hi - lo) * margin;
        // The box of the points' pixels runs from lo to hi + 1 in pixel edges.
        Some(View::fitting(area, lo - grow, hi + Vec2::ONE + grow))
    }

    /// A landmark (pixel-centre coordinates) on the screen.
    pub fn to_screen(&self, p: Vec2) -> Vec2 {
        (p + Vec2::splat(0.5) - self.centre) * self.scale
    }

    /// The landmark position under the screen point `s`.
    pub fn to_photo(&self, s: Vec2) -> Vec2 {
        s / self.scale + self.centre - Vec2::splat(0.5)
    }

    /// The photo's rectangle on the screen, for a photo of `size` pixels: its corners.
    pub fn photo_rect(&self, size: Vec2) -> (Vec2, Vec2) {
        ((-self.centre) * self.scale, (size - self.centre) * self.scale)
    }

    /// Zooms by `factor` keeping the photo point under `at` where it is; the zoom stays within
    /// `limits` (screen points per pixel).
    pub fn zoom_about(&mut self, at: Vec2, factor: f32, limits: (f32, f32)) {
        let under = self.to_photo(at);
        self.scale = (self.scale * factor).clamp(limits.0, limits.1);
        self.centre += under - self.to_photo(at);
    }

    /// Moves the photo with the pointer by `delta` screen points.
    pub fn pan(&mut self, delta: Vec2) {
        self.centre -= delta / self.scale;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_view_maps_points_both_ways_and_zooms_about_the_pointer() {
        let mut v = View::fitting(Vec2::new(400.0, 300.0), Vec2::ZERO, Vec2::new(200.0, 100.0));
        assert!((v.scale - 2.0).abs() < 1e-6);
        // Pixel (0, 0)'s centre is half a pixel in from the photo's corner.
        let (lo, hi) = v.photo_rect(Vec2::new(200.0, 100.0));
        assert_eq!((lo, hi), (Vec2::new(-200.0, -100.0), Vec2::new(200.0, 100.0)));
        assert_eq!(v.to_screen(Vec2::ZERO), Vec2::new(-199.0, -99.0));
        let p = Vec2::new(37.0, 81.5);
        assert!((v.to_photo(v.to_screen(p)) - p).length() < 1e-4);
        let at = Vec2::new(50.0, -20.0);
        let under = v.to_photo(at);
        v.zoom_about(at, 3.0, (0.5, 16.0));
        assert!((v.scale - 6.0).abs() < 1e-5);
        assert!((v.to_photo(at) - under).length() < 1e-3);
        v.zoom_about(at, 100.0, (0.5, 16.0));
        assert!((v.scale - 16.0).abs() < 1e-6);
        v.pan(Vec2::new(16.0, 0.0));
        let shape =
            crate::landmarks::Shape::new(vec![Vec2::new(10.0, 20.0), Vec2::new(29.0, 59.0)]);
        let around = View::around(Vec2::new(100.0, 100.0), &shape, 0.25).unwrap();
        // The points' pixels span 20 × 40 edges; grown by a quarter of the points' own box
        // (19 × 39) each side, 29.5 × 59.5 around the same centre.
        assert_eq!(around, View { scale: 100.0 / 59.5, centre: Vec2::new(20.0, 40.0) });
        assert_eq!(View::around(Vec2::ONE, &crate::landmarks::Shape::new(vec![]), 0.25), None);
        assert!((v.to_photo(at) - under + Vec2::new(1.0, 0.0)).length() < 1e-3);
    }
}
