//! sRGB ↔ linear light with the exact transfer functions (IEC 61966-2-1), as a GPU applies them
//! to `Rgba8UnormSrgb` textures and targets. All ratio arithmetic happens in linear light
//! (docs/design.md "Conventions").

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

/// `k / 255` for each byte k: an alpha byte as a fraction (a table look-up instead of a division).
static ALPHA: LazyLock<[f32; 256]> = LazyLock::new(|| std::array::from_fn(|i| i as f32 / 255.0));

/// `THRESHOLDS[k]`: the linear value above which a colour encodes to code k + 1 or more (the
/// linear image of the rounding boundary (k + 0.5) / 255).
static THRESHOLDS: LazyLock<[f32; 255]> =
    LazyLock::new(|| std::array::from_fn(|k| srgb_to_linear((k as f32 + 0.5) / 255.0)));

/// [`THRESHOLDS`] between −∞ and +∞: code k encodes the linear values in
/// `[BOUNDS[k], BOUNDS[k + 1])`, so that a search needs no index test at either end.
static BOUNDS: LazyLock<[f32; 257]> = LazyLock::new(|| {
    std::array::from_fn(|k| match k {
        0 => f32::NEG_INFINITY,
        256 => f32::INFINITY,
        _ => THRESHOLDS[k - 1],
    })
});

/// Coarse table for [`encode`]: `ENCODE_START[i]` is the code of `i / ENCODE_STEPS`, a start for
/// the exact search. The steepest part of the sRGB curve moves about 0.8 codes per step of this
/// grid, so the start is at most one code off (test `the_coarse_start_is_at_most_one_code_off`):
/// the code of v in cell i lies between `ENCODE_START[i]` and `ENCODE_START[i + 1]`, and
/// [`grid_cell`] gives i or i + 1.
const ENCODE_STEPS: usize = 4096;
static ENCODE_START: LazyLock<[u8; ENCODE_STEPS + 1]> =
    LazyLock::new(|| std::array::from_fn(|i| encode_search(i as f32 / ENCODE_STEPS as f32, 0)));

/// The grid cell of [`ENCODE_START`] holding `v` in [0, 1], from the bits of 1 + v: its 12 leading
/// mantissa bits are ⌊4096·v⌋ (up to the rounding of the sum, which the search absorbs), and 1 + 1
/// gives 4096. A float-to-integer conversion costs several instructions more on x86-64.
#[inline(always)]
fn grid_cell(v: f32) -> usize {
    const ONE_CELL: u32 = 1.0f32.to_bits() >> 11;
    (((1.0 + v).to_bits() >> 11) - ONE_CELL) as usize
}

/// The code k with `BOUNDS[k] ≤ v < BOUNDS[k + 1]`, searched from `start` (any code); `v` is not
/// NaN.
fn encode_search(v: f32, start: u8) -> u8 {
    let bounds = &*BOUNDS;
    let mut k = start as usize;
    while v < bounds[k] {
        k -= 1;
    }
    while v >= bounds[k + 1] {
        k += 1;
    }
    k as u8
}

/// [`encode_search`] from a start at most one code off (what [`ENCODE_START`] gives): one step
/// down or up, without a branch.
#[inline(always)]
fn search_near(bounds: &[f32; 257], v: f32, start: u8) -> u8 {
    let mut k = start as usize;
    k -= usize::from(v < bounds[k]);
    k += usize::from(v >= bounds[k + 1]);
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
    Codec::get().encode(v)
}

/// The tables of [`decode`] and [`encode`], borrowed once for an inner loop: each call of the
/// free functions checks that its lazily built table exists (an atomic load), which a renderer's
/// per-texel loop should not pay 40 times a pixel. Same values as the free functions.
#[derive(Clone, Copy, Debug)]
pub struct Codec {
    decode: &'static [f32; 256],
    alpha: &'static [f32; 256],
    bounds: &'static [f32; 257],
    start: &'static [u8; ENCODE_STEPS + 1],
}

impl Codec {
    /// The tables (built on first use).
    #[inline]
    pub fn get() -> Codec {
        Codec { decode: &DECODE, alpha: &ALPHA, bounds: &BOUNDS, start: &ENCODE_START }
    }

    /// [`decode`].
    #[inline(always)]
    pub fn decode(&self, code: u8) -> f32 {
        self.decode[code as usize]
    }

    /// An alpha byte as a fraction, `code as f32 / 255.0`.
    #[inline(always)]
    pub fn alpha(&self, code: u8) -> f32 {
        self.alpha[code as usize]
    }

    /// [`encode`].
    #[inline(always)]
    pub fn encode(&self, v: f32) -> u8 {
        // Not `clamp`, which keeps a NaN: `f32::max` ignores a NaN operand, so NaN encodes to 0.
        #[allow(clippy::manual_clamp)]
        let v = v.max(0.0).min(1.0);
        search_near(self.bounds, v, self.start.get(grid_cell(v)).copied().unwrap_or(0))
    }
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
        let y = luminance([0, 1, 2].map(|k| decode(p[k])));
        let code = encode(y);
        p.0 = [code, code, code, p[3]];
    }
    out
}

/// Linear sRGB (Rec. 709 primaries) to CIE XYZ under D65; its middle row, Y, is the luminance.
const XYZ_FROM_LINEAR: [[f64; 3]; 3] =
    [[0.4124, 0.3576, 0.1805], [0.2126, 0.7152, 0.0722], [0.0193, 0.1192, 0.9505]];
/// The D65 white point in XYZ (Y = 1), CIELab's reference white.
const D65_WHITE: [f64; 3] = [0.95047, 1.0, 1.08883];

/// The luminance weights of linear Rec. 709 / sRGB primaries: the Y row of the XYZ matrix that
/// [`lab`] uses. Every luminance in facefuse is this one ([`luminance`]).
pub const LUMINANCE: [f32; 3] =
    [XYZ_FROM_LINEAR[1][0] as f32, XYZ_FROM_LINEAR[1][1] as f32, XYZ_FROM_LINEAR[1][2] as f32];

/// Y of linear RGB: 0.2126 r + 0.7152 g + 0.0722 b, summed in that order (as `Vec3::dot` with
/// [`LUMINANCE`] sums it, bit for bit).
#[inline]
pub fn luminance(rgb: [f32; 3]) -> f32 {
    LUMINANCE[0] * rgb[0] + LUMINANCE[1] * rgb[1] + LUMINANCE[2] * rgb[2]
}

/// CIELab (D65 white) of an sRGB byte triple, in f64.
pub fn lab(p: [u8; 3]) -> [f64; 3] {
    let rgb = p.map(|c| f64::from(decode(c)));
    let [x, y, z] = [0, 1, 2].map(|i| {
        let m = XYZ_FROM_LINEAR[i];
        (m[0] * rgb[0] + m[1] * rgb[1] + m[2] * rgb[2]) / D65_WHITE[i]
    });
    let f = |t: f64| if t > 0.008856 { t.cbrt() } else { 7.787 * t + 16.0 / 116.0 };
    [116.0 * f(y) - 16.0, 500.0 * (f(x) - f(y)), 200.0 * (f(y) - f(z))]
}

/// The mean CIE76 colour difference ΔE*ab (D65) of two images of one size over the pixels where
/// `region` is true (all if `None`; alpha ignored): about 2.3 is a just-noticeable difference,
/// teal teeth against white ones are tens. `None` when the sizes differ or no pixel counts.
pub fn mean_delta_e(
    a: &image::RgbaImage,
    b: &image::RgbaImage,
    region: Option<&[bool]>,
) -> Option<f64> {
    if a.dimensions() != b.dimensions() {
        return None;
    }
    let (mut sum, mut n) = (0.0, 0usize);
    let pixels = a.as_raw().chunks_exact(4).zip(b.as_raw().chunks_exact(4)).enumerate();
    for (_, (p, q)) in pixels.filter(|(i, _)| region.is_none_or(|r| r.get(*i) == Some(&true))) {
        let (u, v) = (lab([p[0], p[1], p[2]]), lab([q[0], q[1], q[2]]));
        sum += ((u[0] - v[0]).powi(2) + (u[1] - v[1]).powi(2) + (u[2] - v[2]).powi(2)).sqrt();
        n += 1;
    }
    (n > 0).then(|| sum / n as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_luminance_weights_are_rec_709s_in_f32() {
        assert_eq!(LUMINANCE, [0.2126f32, 0.7152, 0.0722]);
        // White is L* 100 and neutral, but for the four-digit matrix's rounding.
        let [l, a, b] = lab([255; 3]);
        assert!((l - 100.0).abs() < 1e-3 && a.abs() < 0.02 && b.abs() < 0.02, "{l} {a} {b}");
    }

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

    #[test]
    fn the_coarse_start_is_at_most_one_code_off() {
        for i in 0..ENCODE_STEPS {
            let (lo, hi) = (ENCODE_START[i], ENCODE_START[i + 1]);
            assert!(hi >= lo && hi - lo <= 1, "grid step {i}: codes {lo} → {hi}");
        }
        assert_eq!(grid_cell(0.0), 0);
        assert_eq!(grid_cell(0.5), ENCODE_STEPS / 2);
        assert_eq!(grid_cell(1.0), ENCODE_STEPS);
    }

    #[test]
    fn encode_is_exact_on_both_sides_of_every_threshold() {
        for (k, &t) in THRESHOLDS.iter().enumerate() {
            let below = f32::from_bits(t.to_bits() - 1);
            assert_eq!(encode(t), k as u8 + 1, "at threshold {k}");
            assert_eq!(encode(below), k as u8, "just below threshold {k}");
        }
    }
}
