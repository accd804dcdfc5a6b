//! The CPU reference renderer: the fragment maths of docs/design.md per pixel, exactly as
//! `shaders/face.wgsl` evaluates it, so that the GPU output can be checked against it (and used
//! where no GPU adapter exists).
//!
//! For an output pixel x in triangle T of S(φ), with barycentrics λ:
//! - b = B at Σλ·p_B, a = G_σ*A at Σλ·p_A, a' = G_σ*A' at Σλ·p_A' — bilinear samples at texel
//!   centres in linear light with clamp to edge, as a GPU samples an `Rgba8UnormSrgb` texture;
//! - R = clamp((a' + ε) / (a + ε), r_min, r_max) per channel;
//! - R = mix(1, R, m), m = clamp(1 − (1 − w) / feather, 0, 1), w the interpolated vertex mask
//!   weight ([`crate::texture::mask::mask_weight`]);
//! - out = b · ((R − 1)·φ + 1), encoded to sRGB (paper eq. 4).
//!
//! Pixel centres are at integer coordinates (docs/design.md), so the sample position for pixel (i, j)
//! is (i, j) itself. Rows are rendered in parallel (rayon).

use glam::{Vec2, Vec3};
use image::RgbaImage;
use rayon::prelude::*;

use crate::mesh::raster::RasterTriangle;
use crate::plan::mouth::MouthFill;
use crate::plan::{SynthesisPlan, TextureOptions};
use crate::texture::color::Codec;
use crate::texture::sample::sample;

/// `v.round().clamp(0.0, 255.0) as u8` (half away from zero), without the libm call of `round`:
/// the fraction `v − trunc(v)` is exact in floating point, so the comparison with 0.5 is too.
#[inline(always)]
fn round_to_u8(v: f32) -> u8 {
    let t = v as i32; // truncates (saturating); NaN gives 0, as `NaN as u8` does
    let r = t.saturating_add(i32::from(v - t as f32 >= 0.5));
    r.clamp(0, 255) as u8
}

/// The ratio modulation for one fragment: returns linear RGB of the output given the linear
/// samples b, a, a' (with the skin gate's factors in their alpha), the mask weight w and φ. The
/// same expression, in the same order, as `fs_main` in face.wgsl.
#[inline]
pub fn modulate(
    b: Vec3,
    a: (Vec3, f32),
    a2: (Vec3, f32),
    w: f32,
    phi: f32,
    plan: &SynthesisPlan,
) -> Vec3 {
    let t = &plan.texture;
    modulate_masked(b, a, a2, crate::texture::mask::mask_weight(w, t.feather), phi, t)
}

/// [`modulate`] with the mask m = `mask_weight(w, feather)` already computed.
#[inline(always)]
fn modulate_masked(
    b: Vec3,
    (a, gate_a): (Vec3, f32),
    (a2, gate_a2): (Vec3, f32),
    m: f32,
    phi: f32,
    t: &TextureOptions,
) -> Vec3 {
    // The skin gate h = min of the two images' baked factors (texture::mask::bake_skin_gate).
    let gate = if t.skin_luminance > 0.0 { gate_a.min(gate_a2) } else { 1.0 };
    let eps = Vec3::splat(t.epsilon);
    let r = ((a2 + eps) / (a + eps)).clamp(Vec3::splat(t.ratio_min), Vec3::splat(t.ratio_max));
    let r = Vec3::ONE + (r - Vec3::ONE) * (m * gate);
    b * ((r - Vec3::ONE) * phi + Vec3::ONE)
}

/// A triangle prepared for scan conversion, with its vertices' positions in B, A and A' and
/// their mask weights gathered (no indexing per pixel).
struct Tri {
    raster: RasterTriangle,
    /// Every vertex is a fixed anchor with mask 0 and sits where it sits in B: the triangle shows
    /// B unchanged (outside the ring).
    identity: bool,
    target: [Vec2; 3],
    neutral: [Vec2; 3],
    expression: [Vec2; 3],
    mask: [f32; 3],
    /// Inside the inner lips: the plan's mouth rule instead of the ratio.
    mouth: bool,
}

/// Σ λᵢ·pᵢ, in the order the GPU's interpolation is mirrored by (λ0 p0 + λ1 p1) + λ2 p2.
#[inline(always)]
fn interpolate<T>(p: &[T; 3], l: [f32; 3]) -> T
where
    T: Copy + std::ops::Mul<f32, Output = T> + std::ops::Add<Output = T>,
{
    p[0] * l[0] + p[1] * l[1] + p[2] * l[2]
}

/// Renders `plan` at intensity `phi` in [0, 1].
pub fn render(plan: &SynthesisPlan, phi: f32) -> RgbaImage {
    let (w, h) = plan.size();
    render_within(plan, phi, 0..w, 0..h)
}

/// [`render`] of the pixels in columns `cols` and rows `rows` only; the others keep B (the
/// target image). Inside, the bytes are those of [`render`]: each pixel depends on the
/// triangles over it alone. For a measure that reads part of the frame.
pub fn render_within(
    plan: &SynthesisPlan,
    phi: f32,
    cols: std::ops::Range<u32>,
    rows: std::ops::Range<u32>,
) -> RgbaImage {
    let (w, _) = plan.size();
    let (col0, col1) = (cols.start as usize, (cols.end.min(w) as usize));
    let pos = plan.positions(phi);
    let mesh = &plan.mesh;
    let mouth = plan.mouth.as_ref();
    let in_mouth = |k: usize| mouth.is_some_and(|m| m.triangles.contains(&k));
    let tris: Vec<Tri> = mesh
        .triangles
        .iter()
        .enumerate()
        .filter_map(|(k, &t)| {
            let idx = t.map(|i| i as usize);
            let gather = |v: &[Vec2]| idx.map(|i| v.get(i).copied().unwrap_or(Vec2::ZERO));
            let raster = RasterTriangle::new(gather(&pos))?;
            let identity = idx.iter().all(|&i| mesh.mask[i] == 0.0 && pos[i] == plan.target_pos[i]);
            Some(Tri {
                raster,
                identity,
                target: gather(&plan.target_pos),
                neutral: gather(&plan.sample_neutral_pos),
                expression: gather(&plan.sample_expression_pos),
                mask: idx.map(|i| mesh.mask[i]),
                mouth: in_mouth(k),
            })
        })
        .collect();

    let mut out = plan.target.clone();
    let codec = Codec::get();
    let texture = &plan.texture;
    out.par_chunks_mut(w as usize * 4).enumerate().for_each(|(y, row)| {
        if !rows.contains(&(y as u32)) || col0 >= col1 {
            return;
        }
        let yf = y as f32;
        let mut covered = vec![false; w as usize];
        for tri in tris.iter().filter(|t| t.raster.spans_row(y as i64)) {
            let Some((x0, x1)) = tri.raster.span(yf, w) else { continue };
            let (x0, x1) = (x0.max(col0), x1.min(col1 - 1));
            for (x, (px, covered)) in
                row.chunks_exact_mut(4).zip(covered.iter_mut()).enumerate().take(x1 + 1).skip(x0)
            {
                if *covered {
                    continue;
                }
                let p = Vec2::new(x as f32, yf);
                let Some(l) = tri.raster.barycentric(p) else { continue };
                *covered = true;
                if tri.identity {
                    continue; // `out` already holds B's pixel.
                }
                let m =
                    crate::texture::mask::mask_weight(interpolate(&tri.mask, l), texture.feather);
                let (b, alpha) = sample(&codec, &plan.target, interpolate(&tri.target, l), true);
                let rgb = if let (true, Some(mouth)) = (tri.mouth, mouth) {
                    match &mouth.fill {
                        // out = g ⊙ a″, A′ unfiltered (`fs_mouth` in face.wgsl).
                        MouthFill::Sample { .. } if phi < mouth.opens_at => b,
                        MouthFill::Sample { image, gain } => {
                            let a2 = sample(&codec, image, interpolate(&tri.expression, l), false);
                            Vec3::from_array(*gain) * a2.0
                        }
                        // out = b·((R − 1)·φ + 1) (`fs_own_mouth`).
                        MouthFill::Own { ratio } => b * ((Vec3::splat(*ratio) - 1.0) * phi + 1.0),
                    }
                } else if m <= 0.0 {
                    b
                } else {
                    let gated = texture.skin_luminance > 0.0;
                    let a =
                        sample(&codec, &plan.sample_neutral, interpolate(&tri.neutral, l), gated);
                    let e = sample(
                        &codec,
                        &plan.sample_expression,
                        interpolate(&tri.expression, l),
                        gated,
                    );
                    modulate_masked(b, a, e, m, phi, texture)
                };
                px[0] = codec.encode(rgb.x);
                px[1] = codec.encode(rgb.y);
                px[2] = codec.encode(rgb.z);
                px[3] = round_to_u8(alpha * 255.0);
            }
        }
    });
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::testing::test_plan;

    #[test]
    fn a_part_of_the_frame_has_the_bytes_of_the_whole_and_b_elsewhere() {
        let plan = test_plan(64, 48);
        let full = render(&plan, 0.7);
        let part = render_within(&plan, 0.7, 10..40, 5..30);
        for (x, y, p) in part.enumerate_pixels() {
            let want = if (10..40).contains(&x) && (5..30).contains(&y) {
                full.get_pixel(x, y)
            } else {
                plan.target.get_pixel(x, y)
            };
            assert_eq!(p, want, "({x}, {y})");
        }
        // The part differs from B somewhere, or the test would prove nothing.
        assert_ne!(part, plan.target);
    }

    #[test]
    fn rounding_to_a_byte_matches_round_and_clamp() {
        for v in [-3.0, -0.5, 0.0, 0.49999997, 0.5, 1.5, 2.5, 254.5, 254.49998, 300.0, f32::NAN] {
            let want = v.round().clamp(0.0, 255.0) as u8;
            assert_eq!(round_to_u8(v), want, "{v}");
        }
        for i in 0..=255 * 64 {
            let v = i as f32 / 64.0;
            assert_eq!(round_to_u8(v), v.round() as u8, "{v}");
        }
        assert_eq!(round_to_u8(f32::INFINITY), 255);
    }
}
