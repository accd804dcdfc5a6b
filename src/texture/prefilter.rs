//! The Gaussian prefilter G_σ of the sample images A and A' (docs/design.md), in linear light.
//!
//! Liu et al. smooth the ratio's inputs so that small misalignments and sensor noise do not turn
//! into speckle in R. The filter runs on the CPU once per plan; both renderers then sample the same
//! prefiltered 8-bit textures, so they agree exactly on their inputs.

use image::RgbaImage;
use rayon::prelude::*;

use super::color::{decode, encode};

/// Blurs an sRGB image by a Gaussian of standard deviation `sigma` pixels, in linear light
/// (separable, kernel truncated at 3σ, edges clamped). `sigma` ≤ 0.05 returns a copy.
pub fn gaussian_blur(image: &RgbaImage, sigma: f32) -> RgbaImage {
    if sigma.is_nan() || sigma <= 0.05 || image.width() == 0 || image.height() == 0 {
        return image.clone();
    }
    let radius = (3.0 * sigma).ceil() as i64;
    let weights: Vec<f32> =
        (-radius..=radius).map(|i| (-(i * i) as f32 / (2.0 * sigma * sigma)).exp()).collect();
    let total: f32 = weights.iter().sum();
    let weights: Vec<f32> = weights.iter().map(|w| w / total).collect();
    let (w, h) = (image.width() as usize, image.height() as usize);
    let linear: Vec<[f32; 4]> = image
        .pixels()
        .map(|p| [decode(p[0]), decode(p[1]), decode(p[2]), p[3] as f32 / 255.0])
        .collect();
    let pass = |src: &[[f32; 4]], horizontal: bool| -> Vec<[f32; 4]> {
        let mut dst = vec![[0.0f32; 4]; w * h];
        dst.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
            for (x, out) in row.iter_mut().enumerate() {
                let mut acc = [0.0f32; 4];
                for (k, &wk) in weights.iter().enumerate() {
                    let d = k as i64 - radius;
                    let (sx, sy) = if horizontal {
                        ((x as i64 + d).clamp(0, w as i64 - 1) as usize, y)
                    } else {
                        (x, (y as i64 + d).clamp(0, h as i64 - 1) as usize)
                    };
                    let s = src[sy * w + sx];
                    for c in 0..4 {
                        acc[c] += wk * s[c];
                    }
                }
                *out = acc;
            }
        });
        dst
    };
    let blurred = pass(&pass(&linear, true), false);
    let mut out = RgbaImage::new(image.width(), image.height());
    for (p, v) in out.pixels_mut().zip(blurred) {
        *p = image::Rgba([
            encode(v[0]),
            encode(v[1]),
            encode(v[2]),
            (v[3] * 255.0).round().clamp(0.0, 255.0) as u8,
        ]);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blur_keeps_flat_images_and_spreads_a_dot_in_linear_light() {
        let flat = RgbaImage::from_pixel(9, 7, image::Rgba([90, 140, 200, 255]));
        assert_eq!(gaussian_blur(&flat, 2.0), flat);
        let mut dot = RgbaImage::from_pixel(21, 21, image::Rgba([0, 0, 0, 255]));
        dot.put_pixel(10, 10, image::Rgba([255, 255, 255, 255]));
        let out = gaussian_blur(&dot, 1.0);
        // Centre weight of a normalized 2-D Gaussian with σ = 1 truncated at 3σ: ≈ 0.1621 linear.
        let centre = decode(out.get_pixel(10, 10)[0]);
        assert!((centre - 0.1621).abs() < 0.004, "{centre}");
        assert_eq!(out.get_pixel(10, 10)[0], out.get_pixel(10, 10)[1]);
        assert!(out.get_pixel(11, 10)[0] < out.get_pixel(10, 10)[0]);
        assert_eq!(out.get_pixel(0, 0)[0], 0);
        assert_eq!(gaussian_blur(&dot, 0.0), dot);
    }
}
