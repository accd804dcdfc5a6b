//! Error measures: landmark RMSE, PSNR and SSIM in a region, and the contrast of skin marks.

use glam::Vec2;
use image::RgbaImage;

use crate::generator::Mark;
use crate::landmarks::Shape;
use crate::texture::color::decode;

/// Landmark RMSE in pixels: √(mean over points of the squared distance); `None` when the point
/// counts differ. A shift of every point by d gives ‖d‖.
pub fn landmark_rmse(a: &Shape, b: &Shape) -> Option<f64> {
    if a.num_points() != b.num_points() || a.points.is_empty() {
        return None;
    }
    let sum: f64 = a.points.iter().zip(&b.points).map(|(p, q)| p.distance_squared(*q) as f64).sum();
    Some((sum / a.num_points() as f64).sqrt())
}

/// An open mouth has at least this many pixels inside the inner lips to be measured: fewer is
/// a lip line, where a mouth figure would average noise.
pub const MIN_MOUTH_PIXELS: usize = 20;

/// The pixels of a `size` image inside the inner lips (60–67) of `landmarks`, as a region for
/// [`psnr`]; `None` where the mouth is closed (fewer than [`MIN_MOUTH_PIXELS`]) or the shape has
/// no 68-point lips.
pub fn mouth_region(landmarks: &Shape, (w, h): (u32, u32)) -> Option<Vec<bool>> {
    let lips = landmarks.points.get(crate::landmarks::ibug68::INNER_LIPS)?;
    let lo = lips.iter().fold(Vec2::splat(f32::MAX), |a, &p| a.min(p));
    let hi = lips.iter().fold(Vec2::splat(f32::MIN), |a, &p| a.max(p));
    let mut region = vec![false; (w * h) as usize];
    let mut count = 0;
    let (y0, y1) =
        (lo.y.ceil().max(0.0) as u32, (hi.y.floor().max(0.0) as u32).min(h.saturating_sub(1)));
    let (x0, x1) =
        (lo.x.ceil().max(0.0) as u32, (hi.x.floor().max(0.0) as u32).min(w.saturating_sub(1)));
    for y in y0..=y1 {
        for x in x0..=x1 {
            let p = Vec2::new(x as f32, y as f32);
            // Even-odd rule over the polygon's edges.
            let mut inside = false;
            for k in 0..lips.len() {
                let (a, b) = (lips[k], lips[(k + 1) % lips.len()]);
                if (a.y > p.y) != (b.y > p.y) && p.x < a.x + (p.y - a.y) / (b.y - a.y) * (b.x - a.x)
                {
                    inside = !inside;
                }
            }
            if inside {
                region[(y * w + x) as usize] = true;
                count += 1;
            }
        }
    }
    (count >= MIN_MOUTH_PIXELS).then_some(region)
}

/// PSNR in dB of `a` against `b` over the pixels where `region` is true (all if `None`), on the
/// 8-bit sRGB codes of R, G and B (peak 255), as image codecs report it. Identical images give
/// `f64::INFINITY` (written as `null` in report.json); an empty region gives NaN.
pub fn psnr(a: &RgbaImage, b: &RgbaImage, region: Option<&[bool]>) -> f64 {
    let mut sum = 0.0f64;
    let mut n = 0usize;
    let mut add = |p: &[u8], q: &[u8]| {
        for k in 0..3 {
            let d = p[k] as f64 - q[k] as f64;
            sum += d * d;
        }
        n += 3;
    };
    let pixels = a.as_raw().chunks_exact(4).zip(b.as_raw().chunks_exact(4));
    match region {
        None => pixels.for_each(|(p, q)| add(p, q)),
        // Pixels past the end of `region` are outside it.
        Some(region) => {
            for ((p, q), _) in pixels.zip(region).filter(|(_, inside)| **inside) {
                add(p, q);
            }
        }
    }
    if n == 0 {
        return f64::NAN;
    }
    let mse = sum / n as f64;
    if mse == 0.0 { f64::INFINITY } else { 10.0 * (255.0f64 * 255.0 / mse).log10() }
}

/// Luma of the 8-bit codes, Rec. 601 (0.299 R + 0.587 G + 0.114 B), as Wang et al. apply SSIM to,
/// of the `cw`×`ch` box at (`x0`, `y0`).
fn luma(image: &RgbaImage, x0: u32, y0: u32, cw: u32, ch: u32) -> Vec<f32> {
    let mut out = Vec::with_capacity(cw as usize * ch as usize);
    let stride = 4 * image.width() as usize;
    for row in image.as_raw().chunks_exact(stride).skip(y0 as usize).take(ch as usize) {
        let box_row = row.chunks_exact(4).skip(x0 as usize).take(cw as usize);
        out.extend(
            box_row.map(|p| 0.299 * p[0] as f32 + 0.587 * p[1] as f32 + 0.114 * p[2] as f32),
        );
    }
    out
}

/// SSIM window: Wang et al. 2004, an 11×11 Gaussian of σ = 1.5.
const SSIM_RADIUS: i64 = 5;
/// Its σ.
const SSIM_SIGMA: f32 = 1.5;

/// Separable Gaussian blur of a w×h plane, edges clamped. Every output is the sum of its taps in
/// kernel order, from 0 (the interior is accumulated tap by tap over a whole row, which
/// vectorizes, and adds in the same order as the clamped edges).
fn blur(src: &[f32], w: usize, h: usize, kernel: &[f32]) -> Vec<f32> {
    let r = kernel.len() / 2;
    let mut tmp = vec![0.0; w * h];
    for (row, out) in src.chunks_exact(w).zip(tmp.chunks_exact_mut(w)) {
        let interior = w.saturating_sub(2 * r);
        if interior > 0 {
            let dst = &mut out[r..r + interior];
            for (k, kw) in kernel.iter().enumerate() {
                for (d, v) in dst.iter_mut().zip(&row[k..k + interior]) {
                    *d += kw * v;
                }
            }
        }
        // Clamped taps near the row's ends.
        for x in (0..w).filter(|&x| x < r || x + r >= w) {
            out[x] = kernel
                .iter()
                .enumerate()
                .map(|(k, kw)| kw * row[(x + k).saturating_sub(r).min(w - 1)])
                .sum();
        }
    }
    // Vertical, row by row (contiguous, vectorizable) instead of walking columns.
    let mut out = vec![0.0; w * h];
    for (y, dst) in out.chunks_exact_mut(w).enumerate() {
        for (k, kw) in kernel.iter().enumerate() {
            let yy = (y + k).saturating_sub(r).min(h - 1);
            for (d, v) in dst.iter_mut().zip(&tmp[yy * w..(yy + 1) * w]) {
                *d += kw * v;
            }
        }
    }
    out
}

/// Mean SSIM (Wang, Bovik, Sheikh, Simoncelli 2004) of `a` against `b` on luma, with an 11×11
/// Gaussian window (σ = 1.5), K1 = 0.01, K2 = 0.03, L = 255, averaged over the pixels where
/// `region` is true (all if `None`). Identical images give exactly 1; an empty region gives NaN.
/// Only the region's bounding box, grown by the window's radius, is filtered: the window never
/// reaches further, so the value is that of the whole image. [`SsimReference`] scores many images
/// against one `b`.
pub fn ssim(a: &RgbaImage, b: &RgbaImage, region: Option<&[bool]>) -> f64 {
    SsimReference::new(b, region).score(a)
}

/// The pixels that [`ssim`] reads for a `region` of a w×h image: its bounding box grown by the
/// window's radius, clamped to the image, as x, y, width, height; `None` for an empty region.
pub fn ssim_box(region: &[bool], w: u32, h: u32) -> Option<(u32, u32, u32, u32)> {
    let (mut x0, mut y0, mut x1, mut y1) = (u32::MAX, u32::MAX, 0, 0);
    for (i, _) in region.iter().take((w * h) as usize).enumerate().filter(|(_, r)| **r) {
        let (x, y) = ((i % w as usize) as u32, (i / w as usize) as u32);
        (x0, y0, x1, y1) = (x0.min(x), y0.min(y), x1.max(x), y1.max(y));
    }
    if x0 > x1 || y0 > y1 {
        return None;
    }
    let r = SSIM_RADIUS as u32;
    let (x0, y0) = (x0.saturating_sub(r), y0.saturating_sub(r));
    let (x1, y1) = ((x1 + r).min(w - 1), (y1 + r).min(h - 1));
    Some((x0, y0, x1 - x0 + 1, y1 - y0 + 1))
}

/// The reference side of [`ssim`], computed once: the box that the region and the window reach,
/// the reference's luma there, and its local mean and mean square. Scoring an image then blurs
/// three planes (its mean, mean square and the cross term) instead of five; the value is the
/// same, bit for bit.
#[derive(Clone, Debug)]
pub struct SsimReference {
    /// Size of the whole reference image.
    size: (u32, u32),
    /// The box: origin and size, pixels (0 × 0 when nothing can be measured).
    x0: u32,
    y0: u32,
    cw: u32,
    ch: u32,
    /// The region within the box, row-major (`None`: every pixel).
    region: Option<Vec<bool>>,
    kernel: Vec<f32>,
    y: Vec<f32>,
    mean: Vec<f32>,
    mean_square: Vec<f32>,
}

impl SsimReference {
    /// The reference `b` and the region of [`ssim`].
    pub fn new(b: &RgbaImage, region: Option<&[bool]>) -> SsimReference {
        let (w, h) = b.dimensions();
        let kernel: Vec<f32> = (-SSIM_RADIUS..=SSIM_RADIUS)
            .map(|i| (-((i * i) as f32) / (2.0 * SSIM_SIGMA * SSIM_SIGMA)).exp())
            .collect();
        let total: f32 = kernel.iter().sum();
        let kernel: Vec<f32> = kernel.iter().map(|k| k / total).collect();
        let mut r = SsimReference {
            size: (w, h),
            x0: 0,
            y0: 0,
            cw: 0,
            ch: 0,
            region: None,
            kernel,
            y: Vec::new(),
            mean: Vec::new(),
            mean_square: Vec::new(),
        };
        if w == 0 || h == 0 {
            return r;
        }
        let (x0, y0, cw, ch) = match region {
            None => (0, 0, w, h),
            Some(region) => {
                let Some((x0, y0, cw, ch)) = ssim_box(region, w, h) else { return r };
                r.region = Some(
                    (0..ch)
                        .flat_map(|y| (0..cw).map(move |x| (x, y)))
                        .map(|(x, y)| region.get(((y + y0) * w + x + x0) as usize) == Some(&true))
                        .collect(),
                );
                (x0, y0, cw, ch)
            }
        };
        (r.x0, r.y0, r.cw, r.ch) = (x0, y0, cw, ch);
        r.y = luma(b, x0, y0, cw, ch);
        let yy: Vec<f32> = r.y.iter().map(|v| v * v).collect();
        let (bw, bh) = (cw as usize, ch as usize);
        r.mean = blur(&r.y, bw, bh, &r.kernel);
        r.mean_square = blur(&yy, bw, bh, &r.kernel);
        r
    }

    /// The box that [`SsimReference::score`] reads: x, y, width, height (0 × 0 for an empty
    /// region).
    pub fn bounds(&self) -> (u32, u32, u32, u32) {
        (self.x0, self.y0, self.cw, self.ch)
    }

    /// SSIM of `a` against the reference (NaN when the sizes differ or the region is empty).
    pub fn score(&self, a: &RgbaImage) -> f64 {
        if a.dimensions() != self.size || self.cw == 0 || self.ch == 0 {
            return f64::NAN;
        }
        let (w, h) = (self.cw as usize, self.ch as usize);
        let x = luma(a, self.x0, self.y0, self.cw, self.ch);
        let y = &self.y;
        let xx: Vec<f32> = x.iter().map(|v| v * v).collect();
        let xy: Vec<f32> = x.iter().zip(y).map(|(p, q)| p * q).collect();
        let (mx, my) = (blur(&x, w, h, &self.kernel), &self.mean);
        let (sxx, syy, sxy) =
            (blur(&xx, w, h, &self.kernel), &self.mean_square, blur(&xy, w, h, &self.kernel));
        let c1 = (0.01f64 * 255.0).powi(2);
        let c2 = (0.03f64 * 255.0).powi(2);
        let identical = x == *y;
        let mut sum = 0.0;
        let mut n = 0usize;
        for i in 0..w * h {
            if self.region.as_ref().is_some_and(|r| !r.get(i).copied().unwrap_or(false)) {
                continue;
            }
            if identical {
                sum += 1.0;
                n += 1;
                continue;
            }
            let (mx, my) = (mx[i] as f64, my[i] as f64);
            let vx = (sxx[i] as f64 - mx * mx).max(0.0);
            let vy = (syy[i] as f64 - my * my).max(0.0);
            let cxy = sxy[i] as f64 - mx * my;
            sum += ((2.0 * mx * my + c1) * (2.0 * cxy + c2))
                / ((mx * mx + my * my + c1) * (vx + vy + c2));
            n += 1;
        }
        if n == 0 { f64::NAN } else { sum / n as f64 }
    }
}

/// Linear-light luminance (Rec. 709 weights) of a pixel.
fn luminance(image: &RgbaImage, x: u32, y: u32) -> f32 {
    let p = image.get_pixel(x, y);
    crate::texture::color::luminance([0, 1, 2].map(|k| decode(p[k])))
}

/// Contrast of a skin mark in an image: 1 − L_disk / L_ring, L the mean linear luminance of the
/// pixels within the mark's radius (at least the nearest pixel) and of the ring of skin from
/// r + 2 to r + 4 pixels around it. A dark mole on light skin gives about 0.3–0.6; no mark, 0.
/// `centre` and `radius` are in the image's pixels. `None` when either set is empty.
pub fn mark_contrast(image: &RgbaImage, centre: Vec2, radius: f32) -> Option<f64> {
    let (w, h) = (image.width() as i64, image.height() as i64);
    let r_in = radius.max(0.5);
    let (r0, r1) = (radius + 2.0, radius + 4.0);
    let (mut disk, mut nd, mut ring, mut nr) = (0.0f64, 0usize, 0.0f64, 0usize);
    let reach = r1.ceil() as i64 + 1;
    let (cx, cy) = (centre.x.round() as i64, centre.y.round() as i64);
    for y in (cy - reach).max(0)..=(cy + reach).min(h - 1) {
        for x in (cx - reach).max(0)..=(cx + reach).min(w - 1) {
            let d = Vec2::new(x as f32, y as f32).distance(centre);
            let l = luminance(image, x as u32, y as u32) as f64;
            if d <= r_in {
                disk += l;
                nd += 1;
            } else if d >= r0 && d <= r1 {
                ring += l;
                nr += 1;
            }
        }
    }
    if nd == 0 {
        // A sub-pixel mark between pixel centres: use the nearest pixel.
        if cx >= 0 && cy >= 0 && cx < w && cy < h {
            disk = luminance(image, cx as u32, cy as u32) as f64;
            nd = 1;
        }
    }
    if nd == 0 || nr == 0 {
        return None;
    }
    let ring = ring / nr as f64;
    Some(if ring > 0.0 { 1.0 - (disk / nd as f64) / ring } else { 0.0 })
}

/// A mark of the generator (canonical 256-frame pixels) in a `size`² image.
pub fn mark_in_image(mark: &Mark, size: u32) -> (Vec2, f32) {
    let k = size as f32 / crate::canonical::CANONICAL_SIZE as f32;
    ((mark.centre + 0.5) * k - 0.5, mark.radius * k)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn noise(w: u32, h: u32, seed: u32) -> RgbaImage {
        RgbaImage::from_fn(w, h, |x, y| {
            let v =
                (x.wrapping_mul(73) ^ y.wrapping_mul(151) ^ seed).wrapping_mul(2_654_435_761) >> 24;
            image::Rgba([v as u8, (v as u8).wrapping_add(40), 200, 255])
        })
    }

    #[test]
    fn an_image_against_itself_is_perfect() {
        let a = noise(40, 30, 1);
        assert_eq!(psnr(&a, &a, None), f64::INFINITY);
        assert_eq!(ssim(&a, &a, None), 1.0);
    }

    #[test]
    fn psnr_of_a_known_error() {
        let a = RgbaImage::from_pixel(8, 8, image::Rgba([100, 100, 100, 255]));
        let b = RgbaImage::from_pixel(8, 8, image::Rgba([110, 100, 100, 255]));
        // MSE = 100 / 3 over the three channels.
        let expected = 10.0 * (255.0f64 * 255.0 * 3.0 / 100.0).log10();
        assert!((psnr(&a, &b, None) - expected).abs() < 1e-9);
    }

    #[test]
    fn ssim_drops_for_a_different_image_and_respects_the_region() {
        let (a, b) = (noise(40, 30, 1), noise(40, 30, 2));
        let s = ssim(&a, &b, None);
        assert!(s < 0.5, "unrelated noise should have low SSIM, got {s}");
        let empty = vec![false; 40 * 30];
        assert!(ssim(&a, &b, Some(&empty)).is_nan());
    }

    #[test]
    fn a_known_shift_gives_its_rmse() {
        let a = Shape::new((0..68).map(|i| Vec2::new(i as f32, 2.0 * i as f32)).collect());
        let b = a.map(|p| p + Vec2::new(3.0, 4.0));
        assert!((landmark_rmse(&a, &b).unwrap() - 5.0).abs() < 1e-5);
    }

    #[test]
    fn a_dark_disk_has_contrast_and_plain_skin_has_none() {
        let mut img = RgbaImage::from_pixel(32, 32, image::Rgba([200, 160, 140, 255]));
        assert!(mark_contrast(&img, Vec2::new(16.0, 16.0), 2.0).unwrap().abs() < 1e-9);
        for y in 14..=18 {
            for x in 14..=18 {
                img.put_pixel(x, y, image::Rgba([90, 60, 50, 255]));
            }
        }
        assert!(mark_contrast(&img, Vec2::new(16.0, 16.0), 2.0).unwrap() > 0.5);
    }
}
