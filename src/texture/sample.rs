//! Bilinear samples of sRGB images in linear light, as a GPU samples an `Rgba8UnormSrgb` texture
//! with linear filtering and clamp to edge: texel centres at integer pixel coordinates (the
//! pixel convention of the design document), each texel decoded before it is weighted. The CPU
//! reference renderer (`render::cpu`) and the appearance model's warps read images through here.

use glam::{Vec2, Vec3, Vec4};
use image::RgbaImage;

use super::color::Codec;

/// Bilinear sample of an sRGB image at pixel coordinates `p`, in linear light (alpha linear in
/// the byte), clamping to the edge.
#[inline]
pub fn sample_linear(image: &RgbaImage, p: Vec2) -> [f32; 4] {
    let (rgb, alpha) = sample(&Codec::get(), image, p, true);
    [rgb.x, rgb.y, rgb.z, alpha]
}

/// [`sample_linear`] without alpha: the colour of A and A', which is all the ratio reads.
#[inline]
pub fn sample_rgb(image: &RgbaImage, p: Vec2) -> Vec3 {
    sample(&Codec::get(), image, p, false).0
}

/// Floor of a finite float as an integer, without a libm call (the baseline x86-64 target has no
/// rounding instruction, and this sits in the inner loop).
#[inline]
fn floor_i32(v: f32) -> i32 {
    let t = v as i32;
    t.saturating_sub((v < t as f32) as i32) // saturating: far outside points stay far outside
}

/// The four bytes of the texel at byte offset `i` (the offsets are clamped into the image).
#[inline(always)]
fn texel(raw: &[u8], i: usize) -> [u8; 4] {
    match raw.get(i..i + 4) {
        Some(&[r, g, b, a]) => [r, g, b, a],
        _ => [0; 4],
    }
}

/// Bilinear sample of `image` at `p` with the tables of `codec` (borrowed once by the caller, as
/// the renderer's inner loop does): linear RGB, and alpha linear in the byte when `with_alpha`.
#[inline(always)]
pub fn sample(codec: &Codec, image: &RgbaImage, p: Vec2, with_alpha: bool) -> (Vec3, f32) {
    let (w, h) = (image.width() as i32, image.height() as i32);
    if w == 0 || h == 0 {
        return (Vec3::ZERO, 0.0); // nothing to read (the renderers refuse such images first)
    }
    let (xi, yi) = (floor_i32(p.x), floor_i32(p.y));
    let (fx, fy) = (p.x - xi as f32, p.y - yi as f32);
    let raw = image.as_raw();
    let stride = w as usize * 4;
    let (x0, x1) =
        (xi.clamp(0, w - 1) as usize * 4, xi.saturating_add(1).clamp(0, w - 1) as usize * 4);
    let (r0, r1) = (
        yi.clamp(0, h - 1) as usize * stride,
        yi.saturating_add(1).clamp(0, h - 1) as usize * stride,
    );
    // Each texel read once, as four bytes; the table borrowed once (`Codec`).
    let (a, b, c, d) =
        (texel(raw, r0 + x0), texel(raw, r0 + x1), texel(raw, r1 + x0), texel(raw, r1 + x1));
    // Four lanes at once, each the scalar lerp of its channel (the same operations, so the same
    // bits as a channel-by-channel lerp); the alpha lane only where it is wanted.
    let linear = |t: [u8; 4]| {
        let alpha = if with_alpha { codec.alpha(t[3]) } else { 0.0 };
        Vec4::new(codec.decode(t[0]), codec.decode(t[1]), codec.decode(t[2]), alpha)
    };
    let (a, b, c, d) = (linear(a), linear(b), linear(c), linear(d));
    let (fx, fy) = (Vec4::splat(fx), Vec4::splat(fy));
    let top = a + (b - a) * fx;
    let bottom = c + (d - c) * fx;
    let v = top + (bottom - top) * fy;
    let (rgb, alpha) = (v.truncate(), if with_alpha { v.w } else { 1.0 });
    (rgb, alpha)
}
