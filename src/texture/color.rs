//! sRGB ↔ linear light with the exact transfer functions (IEC 61966-2-1), as a GPU applies them
//! to `Rgba8UnormSrgb` textures and targets. All ratio arithmetic happens in linear light
//! (DESIGN.md "Colour").

use std::sync::LazyLock;

/// sRGB-encoded value in [0, 1] to linear light.
pub fn srgb_to_linear(v: f32) -> f32 {
    if v <= 0.04045 { v / 12.92 } else { ((v + 0.055) / 1.055).powf(2.4) }
}

/// Linear light in [0, 1] to the sRGB-encoded value.
pub fn linear_to_srgb(v: f32) -> f32 {
    if v <= 0.0031308 { v * 12.92 } else { 1.055 * v.powf(1.0 / 2.4) - 0.055 }
}

/// Linear value of each 8-bit sRGB code.
static DECODE: LazyLock<[f32; 256]> =
    LazyLock::new(|| std::array::from_fn(|i| srgb_to_linear(i as f32 / 255.0)));

/// `THRESHOLDS[k]`: the linear value above which a colour encodes to code k + 1 or more (the
/// linear image of the rounding boundary (k + 0.5) / 255).
static THRESHOLDS: LazyLock<[f32; 255]> =
    LazyLock::new(|| std::array::from_fn(|k| srgb_to_linear((k as f32 + 0.5) / 255.0)));

/// Coarse table for [`encode`]: the code of `i / (ENCODE_STEPS − 1)`, a start for the exact search.
const ENCODE_STEPS: usize = 4096;
static ENCODE_START: LazyLock<Vec<u8>> = LazyLock::new(|| {
    (0..ENCODE_STEPS).map(|i| encode_search(i as f32 / (ENCODE_STEPS - 1) as f32, 0)).collect()
});

fn encode_search(v: f32, start: u8) -> u8 {
    let t = &*THRESHOLDS;
    let mut k = start as usize;
    while k > 0 && v < t[k - 1] {
        k -= 1;
    }
    while k < 255 && v >= t[k] {
        k += 1;
    }
    k as u8
}

/// Decodes an 8-bit sRGB code to linear light.
#[inline]
pub fn decode(code: u8) -> f32 {
    DECODE[code as usize]
}

/// Encodes linear light (clamped to [0, 1]) to the nearest 8-bit sRGB code, exactly as
/// `round(255 · linear_to_srgb(v))`, but with a table and one or two comparisons.
#[inline]
pub fn encode(v: f32) -> u8 {
    let v = if v.is_nan() { 0.0 } else { v.clamp(0.0, 1.0) };
    let start = ENCODE_START[(v * (ENCODE_STEPS - 1) as f32) as usize];
    encode_search(v, start)
}

/// Whether every pixel of `image` is grey (R = G = B): a grayscale photo, whatever its file's
/// colour type.
pub fn is_grayscale(image: &image::RgbaImage) -> bool {
    image.pixels().all(|p| p[0] == p[1] && p[1] == p[2])
}

/// `image` in grey: the luminance of each pixel (Rec. 709 weights, in linear light), alpha kept.
/// A sample's ratio image is taken in grey for a grey target, so that the same ratio multiplies
/// the three equal channels and the synthesized face stays grey.
pub fn to_grayscale(image: &image::RgbaImage) -> image::RgbaImage {
    let mut out = image.clone();
    for p in out.pixels_mut() {
        let y = 0.2126 * decode(p[0]) + 0.7152 * decode(p[1]) + 0.0722 * decode(p[2]);
        let code = encode(y);
        p.0 = [code, code, code, p[3]];
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn encode_matches_the_transfer_function_and_inverts_decode() {
        for code in 0..=255u8 {
            assert_eq!(encode(decode(code)), code);
        }
        for i in 0..=100_000 {
            let v = i as f32 / 100_000.0;
            let exact = (linear_to_srgb(v) * 255.0).round() as u8;
            let got = encode(v);
            // At an exact boundary f32 rounding may fall either way: allow one code there only.
            if got != exact {
                let k = got.min(exact) as usize;
                assert!((v - THRESHOLDS[k]).abs() < 1e-6, "v = {v}: {got} vs {exact}");
            }
        }
        assert_eq!(encode(-1.0), 0);
        assert_eq!(encode(7.0), 255);
        assert_eq!(encode(f32::NAN), 0);
        assert!((decode(128) - 0.215_860_5).abs() < 1e-6);
    }

    #[test]
    fn grey_is_luminance_in_linear_light() {
        let img = image::RgbaImage::from_fn(3, 1, |x, _| match x {
            0 => image::Rgba([255, 0, 0, 255]),
            1 => image::Rgba([0, 255, 0, 7]),
            _ => image::Rgba([90, 90, 90, 255]),
        });
        assert!(!is_grayscale(&img));
        let grey = to_grayscale(&img);
        assert!(is_grayscale(&grey));
        // Pure red: 0.2126 linear is sRGB code 127; pure green: 0.7152 is 220. Grey stays.
        assert_eq!(grey.get_pixel(0, 0).0, [127, 127, 127, 255]);
        assert_eq!(grey.get_pixel(1, 0).0, [220, 220, 220, 7]);
        assert_eq!(grey.get_pixel(2, 0).0, [90, 90, 90, 255]);
    }
}
