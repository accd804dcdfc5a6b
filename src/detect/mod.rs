//! Faces in a photo: SeetaFace's frontal face detector (Wu et al. 2016, a funnel-structured
//! cascade) through `rustface` (BSD-2-Clause). Its model, `seeta_fd_frontal_v1.0.bin`, ships
//! inside the published crate under the same licence (`SEETAFACE_LICENSE` beside it) and is
//! embedded in the binary: nothing is downloaded, nothing is installed.
//!
//! - The detector works on grey: a photo is converted by its luma (BT.601), so grey photos and
//!   colour photos go through the same path.
//! - Large photos are scaled down first so that the long side is at most [`DETECT_SIDE`]: the
//!   cascade's cost grows with the pixels, and a face that fills less than 1/25 of a 1024-pixel
//!   side (40 pixels) is too small to fit landmarks to anyway ([`MIN_FACE`]).
//! - Faces come largest first; the box is in the photo's own pixels.
//! - [`place`]: the first guess of the landmarks in a box, learned from faces with landmarks.

pub mod place;

use image::RgbaImage;

/// The model: SeetaFace's frontal detector (1.2 MB).
static MODEL: &[u8] = include_bytes!("seeta_fd_frontal_v1.0.bin");
/// The longest side the detector sees, pixels.
pub const DETECT_SIDE: u32 = 1024;
/// The smallest face searched for, pixels of the detector's image (its window is at least 20).
pub const MIN_FACE: u32 = 40;
/// The cascade's score a window must pass (rustface's example uses 2.0; higher is stricter).
const SCORE: f64 = 2.0;

/// A face found: its box in the photo's pixels, and the detector's score.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct FaceBox {
    /// Left edge.
    pub x: f32,
    /// Top edge.
    pub y: f32,
    /// Width.
    pub width: f32,
    /// Height.
    pub height: f32,
    /// The cascade's score (larger is surer).
    pub score: f64,
}

impl FaceBox {
    /// The box's centre.
    pub fn centre(&self) -> [f32; 2] {
        [self.x + self.width / 2.0, self.y + self.height / 2.0]
    }
}

/// The faces in `image`, largest first (none: an empty list).
pub fn detect(image: &RgbaImage) -> Vec<FaceBox> {
    let (w, h) = image.dimensions();
    if w == 0 || h == 0 {
        return Vec::new();
    }
    let scale = (DETECT_SIDE as f32 / w.max(h) as f32).min(1.0);
    let grey = image::imageops::grayscale(image);
    let grey = if scale < 1.0 {
        let fit = |v: u32| ((v as f32 * scale).round() as u32).max(1);
        image::imageops::thumbnail(&grey, fit(w), fit(h))
    } else {
        grey
    };
    let (gw, gh) = grey.dimensions();
    if gw < MIN_FACE || gh < MIN_FACE {
        return Vec::new();
    }
    let Ok(model) = rustface::read_model(std::io::Cursor::new(MODEL)) else {
        // The embedded model is a constant of the build; a test reads it.
        return Vec::new();
    };
    let mut detector = rustface::create_detector_with_model(model);
    detector.set_min_face_size(MIN_FACE);
    detector.set_score_thresh(SCORE);
    detector.set_pyramid_scale_factor(0.8);
    detector.set_slide_window_step(4, 4);
    let found = detector.detect(&rustface::ImageData::new(grey.as_raw(), gw, gh));
    let (sx, sy) = (w as f32 / gw as f32, h as f32 / gh as f32);
    let mut faces: Vec<FaceBox> = found
        .iter()
        .map(|f| {
            let b = f.bbox();
            FaceBox {
                x: b.x() as f32 * sx,
                y: b.y() as f32 * sy,
                width: b.width() as f32 * sx,
                height: b.height() as f32 * sy,
                score: f.score(),
            }
        })
        .collect();
    faces.sort_by(|a, b| (b.width * b.height).total_cmp(&(a.width * a.height)));
    faces
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_embedded_model_reads() {
        assert!(rustface::read_model(std::io::Cursor::new(MODEL)).is_ok());
    }

    #[test]
    fn a_blank_image_has_no_face() {
        assert!(
            detect(&RgbaImage::from_pixel(300, 200, image::Rgba([128, 128, 128, 255]))).is_empty()
        );
        assert!(detect(&RgbaImage::new(10, 10)).is_empty());
        assert!(detect(&RgbaImage::new(0, 0)).is_empty());
    }
}
