//! The CPU reference renderer: the fragment maths of DESIGN.md per pixel, exactly as
//! `shaders/face.wgsl` evaluates it, so that the GPU output can be checked against it (and used
//! where no GPU adapter exists).
//!
//! For an output pixel x in triangle T of S(φ), with barycentrics λ:
//! - b = B at Σλ·p_B, a = G_σ*A at Σλ·p_A, a' = G_σ*A' at Σλ·p_A' — bilinear samples at texel
//!   centres in linear light with clamp to edge, as a GPU samples an `Rgba8UnormSrgb` texture;
//! - R = clamp((a' + ε) / (a + ε), r_min, r_max) per channel;
//! - R = mix(1, R, m), m = clamp(1 − (1 − w) / feather, 0, 1), w the interpolated vertex mask
//!   weight ([`crate::plan::mask_weight`]);
//! - out = b · ((R − 1)·φ + 1), encoded to sRGB (paper eq. 4).
//!
//! Pixel centres are at integer coordinates (DESIGN.md), so the sample position for pixel (i, j)
//! is (i, j) itself. Rows are rendered in parallel (rayon).

use glam::{Vec2, Vec3};
use image::RgbaImage;
use rayon::prelude::*;

use super::color::{decode, encode};
use crate::plan::SynthesisPlan;

/// Bilinear sample of an sRGB image at pixel coordinates `p`, in linear light (alpha linear in
/// the byte), clamping to the edge.
#[inline]
pub fn sample_linear(image: &RgbaImage, p: Vec2) -> [f32; 4] {
    let (rgb, alpha) = sample(image, p, true);
    [rgb.x, rgb.y, rgb.z, alpha]
}

/// [`sample_linear`] without alpha: the colour of A and A', which is all the ratio reads.
#[inline]
pub fn sample_rgb(image: &RgbaImage, p: Vec2) -> Vec3 {
    sample(image, p, false).0
}

/// Floor of a finite float as an integer, without a libm call (the baseline x86-64 target has no
/// rounding instruction, and this sits in the inner loop).
#[inline]
fn floor_i32(v: f32) -> i32 {
    let t = v as i32;
    t - ((v < t as f32) as i32)
}

#[inline]
fn sample(image: &RgbaImage, p: Vec2, with_alpha: bool) -> (Vec3, f32) {
    let (w, h) = (image.width() as i32, image.height() as i32);
    let (xi, yi) = (floor_i32(p.x), floor_i32(p.y));
    let (fx, fy) = (p.x - xi as f32, p.y - yi as f32);
    let raw = image.as_raw();
    let stride = w as usize * 4;
    let (x0, x1) = (xi.clamp(0, w - 1) as usize * 4, (xi + 1).clamp(0, w - 1) as usize * 4);
    let (r0, r1) =
        (yi.clamp(0, h - 1) as usize * stride, (yi + 1).clamp(0, h - 1) as usize * stride);
    let (a, b, c, d) = (r0 + x0, r0 + x1, r1 + x0, r1 + x1);
    let lerp2 = |ta: f32, tb: f32, tc: f32, td: f32| {
        let top = ta + (tb - ta) * fx;
        let bottom = tc + (td - tc) * fx;
        top + (bottom - top) * fy
    };
    let channel = |k: usize| {
        lerp2(decode(raw[a + k]), decode(raw[b + k]), decode(raw[c + k]), decode(raw[d + k]))
    };
    let rgb = Vec3::new(channel(0), channel(1), channel(2));
    let alpha = if with_alpha {
        let n = |i: usize| raw[i + 3] as f32 / 255.0;
        lerp2(n(a), n(b), n(c), n(d))
    } else {
        1.0
    };
    (rgb, alpha)
}

/// The ratio modulation for one fragment: returns linear RGB of the output given the linear
/// samples b, a, a', the mask weight w and φ. The same expression, in the same order, as
/// `fs_main` in face.wgsl.
#[inline]
pub fn modulate(b: Vec3, a: Vec3, a2: Vec3, w: f32, phi: f32, plan: &SynthesisPlan) -> Vec3 {
    let t = &plan.texture;
    let eps = Vec3::splat(t.epsilon);
    let r = ((a2 + eps) / (a + eps)).clamp(Vec3::splat(t.ratio_min), Vec3::splat(t.ratio_max));
    let m = crate::plan::mask_weight(w, t.feather);
    let r = Vec3::ONE + (r - Vec3::ONE) * m;
    b * ((r - Vec3::ONE) * phi + Vec3::ONE)
}

/// A triangle prepared for scan conversion.
struct Tri {
    v: [Vec2; 3],
    idx: [usize; 3],
    inv_area2: f32,
    y_min: i64,
    y_max: i64,
    /// Every vertex is a fixed anchor with mask 0 and sits where it sits in B: the triangle shows
    /// B unchanged (outside the ring).
    identity: bool,
}

/// Renders `plan` at intensity `phi` in [0, 1].
pub fn render(plan: &SynthesisPlan, phi: f32) -> RgbaImage {
    let (w, _) = plan.size();
    let pos = plan.positions(phi);
    let mesh = &plan.mesh;
    let tris: Vec<Tri> = mesh
        .triangles
        .iter()
        .filter_map(|&t| {
            let idx = t.map(|i| i as usize);
            let v = idx.map(|i| pos[i]);
            let area2 = (v[1] - v[0]).perp_dot(v[2] - v[0]);
            if area2.is_nan() || area2.abs() <= 1e-12 {
                return None;
            }
            let ys = v.map(|p| p.y);
            let identity = idx.iter().all(|&i| mesh.mask[i] == 0.0 && pos[i] == plan.target_pos[i]);
            Some(Tri {
                v,
                idx,
                inv_area2: 1.0 / area2,
                y_min: ys.iter().copied().fold(f32::MAX, f32::min).ceil() as i64,
                y_max: ys.iter().copied().fold(f32::MIN, f32::max).floor() as i64,
                identity,
            })
        })
        .collect();

    let mut out = plan.target.clone();
    let target = &plan.target;
    out.par_chunks_mut(w as usize * 4).enumerate().for_each(|(y, row)| {
        let yf = y as f32;
        let mut covered = vec![false; w as usize];
        for tri in tris.iter().filter(|t| t.y_min <= y as i64 && y as i64 <= t.y_max) {
            let Some((x0, x1)) = span(tri, yf, w) else { continue };
            for x in x0..=x1 {
                if covered[x] {
                    continue;
                }
                let p = Vec2::new(x as f32, yf);
                let Some(l) = barycentric(tri, p) else { continue };
                covered[x] = true;
                if tri.identity {
                    continue; // `out` already holds B's pixel.
                }
                let at =
                    |v: &[Vec2]| v[tri.idx[0]] * l[0] + v[tri.idx[1]] * l[1] + v[tri.idx[2]] * l[2];
                let weight = mesh.mask[tri.idx[0]] * l[0]
                    + mesh.mask[tri.idx[1]] * l[1]
                    + mesh.mask[tri.idx[2]] * l[2];
                let b4 = sample_linear(target, at(&plan.target_pos));
                let b = Vec3::new(b4[0], b4[1], b4[2]);
                let rgb = if crate::plan::mask_weight(weight, plan.texture.feather) <= 0.0 {
                    b
                } else {
                    let a = sample_rgb(&plan.sample_neutral, at(&plan.sample_neutral_pos));
                    let e = sample_rgb(&plan.sample_expression, at(&plan.sample_expression_pos));
                    modulate(b, a, e, weight, phi, plan)
                };
                let px = &mut row[x * 4..x * 4 + 4];
                px[0] = encode(rgb.x);
                px[1] = encode(rgb.y);
                px[2] = encode(rgb.z);
                px[3] = (b4[3] * 255.0).round().clamp(0.0, 255.0) as u8;
            }
        }
    });
    out
}

/// Barycentric coordinates of `p`, if it lies inside the triangle (with a small tolerance, so that
/// pixel centres exactly on a shared edge are claimed by one of the two triangles).
#[inline]
fn barycentric(tri: &Tri, p: Vec2) -> Option<[f32; 3]> {
    const TOLERANCE: f32 = -1e-5;
    let [a, b, c] = tri.v;
    let l1 = (p - a).perp_dot(c - a) * tri.inv_area2;
    let l2 = (b - a).perp_dot(p - a) * tri.inv_area2;
    let l0 = 1.0 - l1 - l2;
    (l0 >= TOLERANCE && l1 >= TOLERANCE && l2 >= TOLERANCE).then_some([l0, l1, l2])
}

/// The pixel range of row `y` that the triangle may cover (a conservative span from its edges).
fn span(tri: &Tri, y: f32, width: u32) -> Option<(usize, usize)> {
    let (mut lo, mut hi) = (f32::MAX, f32::MIN);
    for k in 0..3 {
        let (p, q) = (tri.v[k], tri.v[(k + 1) % 3]);
        if (p.y <= y && y <= q.y) || (q.y <= y && y <= p.y) {
            let x = if (q.y - p.y).abs() < 1e-12 {
                lo = lo.min(p.x.min(q.x));
                hi = hi.max(p.x.max(q.x));
                continue;
            } else {
                p.x + (y - p.y) * (q.x - p.x) / (q.y - p.y)
            };
            lo = lo.min(x);
            hi = hi.max(x);
        }
    }
    if lo > hi {
        return None;
    }
    let x0 = (lo - 0.001).ceil().max(0.0);
    let x1 = (hi + 0.001).floor().min(width as f32 - 1.0);
    (x0 <= x1).then_some((x0 as usize, x1 as usize))
}
