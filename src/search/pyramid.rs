//! The image the search looks at: the photo's luma around a face, resampled so that the face has
//! one size whatever the photo's resolution, and its Gaussian pyramid (each level half the last,
//! blurred first so that a coarse level sees the face's large structure, not its aliased detail).

use glam::Vec2;
use image::RgbaImage;

use crate::landmarks::Shape;
use crate::shape::Similarity;

/// A pixel's luma in [0, 1] (BT.601 weights of the sRGB codes).
fn luma(p: &image::Rgba<u8>) -> f32 {
    (0.299 * p[0] as f32 + 0.587 * p[1] as f32 + 0.114 * p[2] as f32) / 255.0
}

/// A grey image, luma in [0, 1] (BT.601 weights of the sRGB codes: the detector's grey too).
#[derive(Clone, Debug, PartialEq)]
pub struct Grey {
    pub(crate) width: usize,
    pub(crate) height: usize,
    pub(crate) data: Vec<f32>,
}

impl Grey {
    /// The luma of `image`.
    pub fn of(image: &RgbaImage) -> Grey {
        let data = image.pixels().map(luma).collect();
        Grey { width: image.width() as usize, height: image.height() as usize, data }
    }

    /// The value at `p` (pixel centres at integers), bilinear, clamped to the edges.
    pub fn at(&self, p: Vec2) -> f32 {
        if self.width == 0 || self.height == 0 {
            return 0.0;
        }
        let x = p.x.clamp(0.0, (self.width - 1) as f32);
        let y = p.y.clamp(0.0, (self.height - 1) as f32);
        let (x0, y0) = (x.floor() as usize, y.floor() as usize);
        let (x1, y1) = ((x0 + 1).min(self.width - 1), (y0 + 1).min(self.height - 1));
        let (fx, fy) = (x - x0 as f32, y - y0 as f32);
        let v = |x: usize, y: usize| self.data[y * self.width + x];
        let top = v(x0, y0) * (1.0 - fx) + v(x1, y0) * fx;
        let bottom = v(x0, y1) * (1.0 - fx) + v(x1, y1) * fx;
        top * (1.0 - fy) + bottom * fy
    }

    /// The luma of the `size` pixels of `image` from `origin` (whole pixels), the image's edge
    /// pixels repeated where the region reaches past it.
    pub fn crop(image: &RgbaImage, origin: Vec2, size: Vec2) -> Grey {
        let (w, h) = (size.x.max(1.0) as usize, size.y.max(1.0) as usize);
        let (iw, ih) = (image.width() as i64, image.height() as i64);
        let mut data = Vec::with_capacity(w * h);
        for y in 0..h {
            let py = (origin.y as i64 + y as i64).clamp(0, (ih - 1).max(0));
            for x in 0..w {
                let px = (origin.x as i64 + x as i64).clamp(0, (iw - 1).max(0));
                data.push(match image.get_pixel_checked(px as u32, py as u32) {
                    Some(p) => luma(p),
                    None => 0.0,
                });
            }
        }
        Grey { width: w, height: h, data }
    }

    /// The next pyramid level: blurred by the binomial kernel [1 4 6 4 1]/16 along each axis
    /// (edges clamped), then every second pixel kept from the first, so that a point p here is
    /// p / 2 there.
    pub fn half(&self) -> Grey {
        const KERNEL: [f32; 5] = [1.0 / 16.0, 4.0 / 16.0, 6.0 / 16.0, 4.0 / 16.0, 1.0 / 16.0];
        let (w, h) = (self.width, self.height);
        let (hw, hh) = (w.div_ceil(2), h.div_ceil(2));
        let clamp = |i: isize, n: usize| i.clamp(0, n as isize - 1) as usize;
        // Rows first, at the kept columns only; then columns, at the kept rows.
        let mut rows = vec![0.0; hw * h];
        for y in 0..h {
            for x in 0..hw {
                rows[y * hw + x] = (0..5)
                    .map(|k| {
                        KERNEL[k] * self.data[y * w + clamp(2 * x as isize + k as isize - 2, w)]
                    })
                    .sum();
            }
        }
        let mut data = vec![0.0; hw * hh];
        for y in 0..hh {
            for x in 0..hw {
                data[y * hw + x] = (0..5)
                    .map(|k| KERNEL[k] * rows[clamp(2 * y as isize + k as isize - 2, h) * hw + x])
                    .sum();
            }
        }
        Grey { width: hw, height: hh, data }
    }
}

/// The radius the search sees a face at on its finest level: the root-mean-square distance of
/// the shape's points from their centroid, in pixels (about a third of the eye-corner distance
/// less than the face's half-width: the faces the profiles were learnt on all look this size).
pub const FACE_RADIUS: f32 = 65.0;

/// The region of a photo around a face, seen at the search's scale: level 0 maps a photo pixel p
/// to (p − origin)·scale, with the face's radius [`FACE_RADIUS`] there; level l is level 0
/// halved l times (p_l = p_0 / 2^l).
#[derive(Clone, Debug)]
pub struct Frame {
    origin: Vec2,
    scale: f32,
    /// The levels, finest first.
    pub levels: Vec<Grey>,
}

/// The root-mean-square distance of the points from their centroid.
pub fn radius(shape: &Shape) -> f32 {
    let c = shape.centroid();
    let n = shape.points.len().max(1) as f32;
    (shape.points.iter().map(|p| p.distance_squared(c)).sum::<f32>() / n).sqrt()
}

impl Frame {
    /// The frame of the face whose points are roughly `shape` in `photo`: the shape's box grown
    /// by `margin` of its larger side on each side, scaled so that the shape's radius is
    /// [`FACE_RADIUS`], with `levels` levels (at least one). Where the frame reaches past the
    /// photo, the photo's edge pixels repeat.
    pub fn around(photo: &RgbaImage, shape: &Shape, margin: f32, levels: usize) -> Frame {
        let scale = FACE_RADIUS / radius(shape).max(1e-3);
        let (lo, hi) = shape.bounds().unwrap_or((Vec2::ZERO, Vec2::ZERO));
        let grow = (hi - lo).max_element() * margin;
        let origin = (lo - Vec2::splat(grow)).floor();
        let far = (hi + Vec2::splat(grow)).ceil();
        // Only the region's luma is computed (a large photo's face is a small part of it).
        let mut source = Grey::crop(photo, origin, far - origin + Vec2::ONE);
        // Shrinking by more than 2 would alias: halve the region (blurring) until the rest of
        // the scale is at least ½, then sample bilinearly.
        let mut source_scale = 1.0;
        while scale / source_scale < 0.5 && source.width > 1 && source.height > 1 {
            source = source.half();
            source_scale *= 0.5;
        }
        let size = ((far - origin) * scale).ceil().max(Vec2::ONE);
        let (w, h) = (size.x as usize, size.y as usize);
        let mut data = Vec::with_capacity(w * h);
        for y in 0..h {
            for x in 0..w {
                let region_p = Vec2::new(x as f32, y as f32) / scale;
                data.push(source.at(region_p * source_scale));
            }
        }
        let mut finest = Grey { width: w, height: h, data };
        let mut pyramid = Vec::with_capacity(levels.max(1));
        for _ in 1..levels.max(1) {
            let next = finest.half();
            pyramid.push(std::mem::replace(&mut finest, next));
        }
        pyramid.push(finest);
        Frame { origin, scale, levels: pyramid }
    }

    /// A photo point in level `level`'s pixels.
    pub fn to_level(&self, p: Vec2, level: usize) -> Vec2 {
        (p - self.origin) * self.scale / (1u32 << level) as f32
    }

    /// A point of level `level` in the photo's pixels.
    pub fn to_photo(&self, p: Vec2, level: usize) -> Vec2 {
        p * (1u32 << level) as f32 / self.scale + self.origin
    }

    /// A pose into level 0's pixels (`level0_from_model`) as a pose into the photo's.
    pub fn photo_pose(&self, level0_from_model: &Similarity) -> Similarity {
        let s = f64::from(self.scale);
        let [x, y] = level0_from_model.translation;
        Similarity {
            scale: level0_from_model.scale / s,
            rotation: level0_from_model.rotation,
            translation: [x / s + f64::from(self.origin.x), y / s + f64::from(self.origin.y)],
        }
    }

    /// A shape in level `level`'s pixels.
    pub fn shape_to_level(&self, shape: &Shape, level: usize) -> Shape {
        Shape::new(shape.points.iter().map(|p| self.to_level(*p, level)).collect())
    }

    /// A shape of level `level` in the photo's pixels.
    pub fn shape_to_photo(&self, shape: &Shape, level: usize) -> Shape {
        Shape::new(shape.points.iter().map(|p| self.to_photo(*p, level)).collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ramp(w: u32, h: u32) -> RgbaImage {
        RgbaImage::from_fn(w, h, |x, y| {
            let v = ((x * 3 + y) % 256) as u8;
            image::Rgba([v, v, v, 255])
        })
    }

    #[test]
    fn halving_keeps_the_even_pixels_of_a_smooth_image() {
        // A linear ramp is unchanged by the symmetric blur away from the edges.
        let grey = Grey::of(&RgbaImage::from_fn(40, 30, |x, _| {
            let v = (x * 5) as u8;
            image::Rgba([v, v, v, 255])
        }));
        let half = grey.half();
        assert_eq!((half.width, half.height), (20, 15));
        for x in 2..18 {
            let expected = grey.at(Vec2::new(2.0 * x as f32, 10.0));
            let got = half.at(Vec2::new(x as f32, 5.0));
            assert!((got - expected).abs() < 1e-5, "column {x}: {got} against {expected}");
        }
        // Odd sizes round up: the last pixel is kept.
        let odd = Grey::of(&ramp(41, 31)).half();
        assert_eq!((odd.width, odd.height), (21, 16));
    }

    #[test]
    fn a_frame_maps_points_to_its_levels_and_back() {
        let photo = ramp(400, 300);
        let shape = Shape::new(vec![
            Vec2::new(150.0, 100.0),
            Vec2::new(250.0, 100.0),
            Vec2::new(200.0, 200.0),
        ]);
        let frame = Frame::around(&photo, &shape, 0.4, 3);
        assert_eq!(frame.levels.len(), 3);
        let level0 = frame.shape_to_level(&shape, 0);
        assert!((radius(&level0) - FACE_RADIUS).abs() < 1e-3, "{}", radius(&level0));
        for level in 0..3 {
            for p in &shape.points {
                let back = frame.to_photo(frame.to_level(*p, level), level);
                assert!(back.distance(*p) < 1e-3, "{p} came back as {back}");
            }
        }
        // The frame's pixels are the photo's there (the scale here is below 1, no halving).
        let p = Vec2::new(200.0, 150.0);
        let q = frame.to_level(p, 0);
        let (a, b) = (frame.levels[0].at(q), Grey::of(&photo).at(p));
        assert!((a - b).abs() < 0.02, "{a} against {b}");
        assert_eq!(frame.levels[1].width, frame.levels[0].width.div_ceil(2));
        // A pose into level 0 becomes the pose into the photo.
        let pose = Similarity { scale: 30.0, rotation: 0.2, translation: [40.0, 50.0] };
        let photo_pose = frame.photo_pose(&pose);
        let q = pose.apply_point([0.3, -0.4]);
        let expected = frame.to_photo(Vec2::new(q[0] as f32, q[1] as f32), 0);
        let [x, y] = photo_pose.apply_point([0.3, -0.4]);
        assert!(Vec2::new(x as f32, y as f32).distance(expected) < 1e-3);
        // A region past the photo's corner repeats its edge pixels.
        let corner = Grey::crop(&photo, Vec2::new(-3.0, -2.0), Vec2::new(5.0, 4.0));
        let whole = Grey::of(&photo);
        assert!((corner.at(Vec2::ZERO) - whole.at(Vec2::ZERO)).abs() < 1e-6);
        assert!((corner.at(Vec2::new(4.0, 3.0)) - whole.at(Vec2::new(1.0, 1.0))).abs() < 1e-6);
    }
}
