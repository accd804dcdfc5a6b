//! The canonical frame (paper §3, docs/design.md): a similarity transform that puts the eye centres
//! (means of points 36–41 and 42–47) on fixed pixels of a 256×256 frame. Training data is
//! normalized into it when a dataset's faces are not already there.

use glam::{Affine2, Mat2, Vec2};
use image::RgbaImage;

use crate::canonical::{CANONICAL_LEFT_EYE, CANONICAL_RIGHT_EYE, CANONICAL_SIZE};
use crate::landmarks::{Shape, ibug68};

/// The similarity `canonical_from_image` that maps the eye centres of `shape` onto
/// [`CANONICAL_LEFT_EYE`] and [`CANONICAL_RIGHT_EYE`].
pub fn canonical_from_image(shape: &Shape) -> Result<Affine2, String> {
    let (l, r) = ibug68::eye_centres(shape).map_err(|e| e.to_string())?;
    let from = r - l;
    if from.length().is_nan() || from.length() <= 1e-3 {
        return Err("the eye centres coincide, so the face cannot be normalized".into());
    }
    let to = CANONICAL_RIGHT_EYE - CANONICAL_LEFT_EYE;
    // The complex ratio to / from is the rotation and scale.
    let d = from.length_squared();
    let (a, b) = ((to.x * from.x + to.y * from.y) / d, (to.y * from.x - to.x * from.y) / d);
    let linear = Mat2::from_cols(Vec2::new(a, b), Vec2::new(-b, a));
    Ok(Affine2::from_mat2_translation(linear, CANONICAL_LEFT_EYE - linear * l))
}

/// Resamples `image` into the canonical frame: output pixel q takes the bilinear sample of the
/// input at `image_from_canonical(q)` (pixel-centre convention; edges clamp).
pub fn warp_to_canonical(image: &RgbaImage, canonical_from_image: Affine2) -> RgbaImage {
    let image_from_canonical = canonical_from_image.inverse();
    let n = CANONICAL_SIZE;
    RgbaImage::from_fn(n, n, |x, y| {
        let p = image_from_canonical.transform_point2(Vec2::new(x as f32, y as f32));
        bilinear_clamped(image, p)
    })
}

/// Bilinear sample of an 8-bit image at pixel coordinates `p` (centre convention), clamping to
/// the edge. Used only for dataset normalization, where interpolating sRGB bytes is acceptable.
fn bilinear_clamped(image: &RgbaImage, p: Vec2) -> image::Rgba<u8> {
    let (w, h) = (image.width() as i64, image.height() as i64);
    let (x0, y0) = (p.x.floor(), p.y.floor());
    let (fx, fy) = (p.x - x0, p.y - y0);
    let at = |x: i64, y: i64| image.get_pixel(x.clamp(0, w - 1) as u32, y.clamp(0, h - 1) as u32).0;
    let (xi, yi) = (x0 as i64, y0 as i64);
    let (a, b, c, d) = (at(xi, yi), at(xi + 1, yi), at(xi, yi + 1), at(xi + 1, yi + 1));
    let mut out = [0u8; 4];
    for k in 0..4 {
        let top = a[k] as f32 * (1.0 - fx) + b[k] as f32 * fx;
        let bottom = c[k] as f32 * (1.0 - fx) + d[k] as f32 * fx;
        out[k] = (top * (1.0 - fy) + bottom * fy).round().clamp(0.0, 255.0) as u8;
    }
    image::Rgba(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn face_with_eyes(l: Vec2, r: Vec2) -> Shape {
        let mut pts = vec![Vec2::ZERO; 68];
        for i in ibug68::LEFT_EYE {
            pts[i] = l;
        }
        for i in ibug68::RIGHT_EYE {
            pts[i] = r;
        }
        Shape::new(pts)
    }

    #[test]
    fn puts_eye_centres_on_the_canonical_pixels() {
        let shape = face_with_eyes(Vec2::new(400.0, 300.0), Vec2::new(520.0, 360.0));
        let t = canonical_from_image(&shape).unwrap();
        let mapped = shape.map(|p| t.transform_point2(p));
        let (l, r) = ibug68::eye_centres(&mapped).unwrap();
        assert!(l.distance(CANONICAL_LEFT_EYE) < 1e-3, "{l}");
        assert!(r.distance(CANONICAL_RIGHT_EYE) < 1e-3, "{r}");
        let same = face_with_eyes(Vec2::new(5.0, 5.0), Vec2::new(5.0, 5.0));
        assert!(canonical_from_image(&same).unwrap_err().contains("coincide"));
    }

    #[test]
    fn warp_moves_a_marked_pixel_with_the_eyes() {
        // A 2x upscaled frame: the canonical left eye pixel sits at (2x+0.5) in the big image.
        let big = 2 * CANONICAL_SIZE;
        let mut img = RgbaImage::from_pixel(big, big, image::Rgba([10, 10, 10, 255]));
        let up = |p: Vec2| (p + 0.5) * 2.0 - 0.5;
        let (l, r) = (up(CANONICAL_LEFT_EYE), up(CANONICAL_RIGHT_EYE));
        for dy in -2..=2 {
            for dx in -2..=2 {
                img.put_pixel(
                    (l.x.round() as i32 + dx) as u32,
                    (l.y.round() as i32 + dy) as u32,
                    image::Rgba([250, 0, 0, 255]),
                );
            }
        }
        let t = canonical_from_image(&face_with_eyes(l, r)).unwrap();
        let out = warp_to_canonical(&img, t);
        let q = CANONICAL_LEFT_EYE;
        assert_eq!(out.get_pixel(q.x as u32, q.y as u32).0, [250, 0, 0, 255]);
        assert_eq!(out.get_pixel(0, 0).0, [10, 10, 10, 255]);
    }
}
