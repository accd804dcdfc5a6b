//! The ratio baked into the target's frame (docs/design.md "Rendering"), pure CPU: where it
//! lives ([`RatioFrame`]), how it is stored ([`RatioCode`]), and the CPU bake that the reference
//! renderer reads and the GPU's bake (`shaders/bake.wgsl`) mirrors.
//!
//! A and A′ are only ever read at the same barycentric point as B, so R′ = 1 + m·h·(R − 1) is a
//! function of the point of B alone. It is computed once per plan, at the texel centres of B over
//! the face, and a frame then reads b and R′ at one coordinate: out = b·[1 + φ(R′ − 1)], two
//! reads instead of three and no ratio maths per pixel; a mix of k expressions reads k + 1.
//!
//! **Format: 8 bits, log-encoded** (`Rgba8Unorm`), code c = 128 + round(127·ln R′ / L) with
//! L = max(ln r_max, −ln r_min) (ln 5 for the default clamp [0.2, 5]), so R′ = 1 is code 128
//! exactly and R′ = exp(L·(c − 128)/127). A code step is 1.3 % of R′, which moves an output
//! pixel by at most half a code; the frame filters the codes bilinearly, i.e. interpolates ln R′.
//! `Rgba8Unorm` is the cheapest texture llvmpipe filters (docs/performance.md "The GPU frame on lavapipe" measures the formats); a
//! 16-bit float texture would keep 0.05 % steps and cost more per read than the sRGB texture
//! it replaces.

use glam::{Vec2, Vec3};
use image::{Rgba, RgbaImage};
use rayon::prelude::*;

use crate::mesh::raster::RasterTriangle;
use crate::plan::{SynthesisPlan, TextureOptions};
use crate::texture::color::Codec;
use crate::texture::mask::mask_weight;
use crate::texture::sample::sample;

/// The code of R′ = 1.
pub const RATIO_ONE: u8 = 128;
/// Codes on each side of [`RATIO_ONE`].
const CODE_STEPS: f32 = 127.0;

/// The 8-bit log code of R′ for one plan's clamp.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RatioCode {
    /// Codes per unit of ln R′: 127 / L.
    pub per_ln: f32,
    /// log2(e)·L/127: what a frame multiplies `code − 128` by before `exp2`.
    log2_step: f32,
}

impl RatioCode {
    /// The code for the clamp of `texture`: L = max(ln r_max, −ln r_min), at least 1e-3 (a
    /// clamp that allows no change keeps a usable scale).
    pub fn of(texture: &TextureOptions) -> RatioCode {
        let span = texture.ratio_max.ln().max(-texture.ratio_min.ln());
        let span = if span.is_finite() { span.max(1e-3) } else { 1e-3 };
        RatioCode {
            per_ln: CODE_STEPS / span,
            log2_step: std::f32::consts::LOG2_E * span / CODE_STEPS,
        }
    }

    /// The code of R′ (finite, positive): 128 + round(127·ln R′ / L), within [1, 255].
    #[inline]
    pub fn encode(&self, r: f32) -> u8 {
        let c = f32::from(RATIO_ONE) + r.ln() * self.per_ln;
        c.round().clamp(1.0, 255.0) as u8
    }

    /// The factor by which a frame multiplies `code − 128` before `exp2`: log2(e)·L/127. The
    /// uniform `ratio_log2_step` of face.wgsl.
    pub fn log2_step(&self) -> f32 {
        self.log2_step
    }

    /// R′ of a (filtered) code in [0, 255]: exp2((c − 128)·log2 step), as face.wgsl decodes.
    #[inline(always)]
    pub fn decode(&self, code: Vec3) -> Vec3 {
        let e = (code - Vec3::splat(f32::from(RATIO_ONE))) * self.log2_step;
        Vec3::new(e.x.exp2(), e.y.exp2(), e.z.exp2())
    }
}

/// R′ = 1 + m·h·(R − 1), R = clamp((a′ + ε)/(a + ε), r_min, r_max) per channel, h the skin
/// gate (the smaller of the two images' baked factors, [`crate::texture::mask::bake_skin_gate`];
/// 1 without a gate): the ratio of paper eq. 4 with the face mask m (Liu et al. 2001).
#[inline(always)]
pub fn ratio(
    (a, gate_a): (Vec3, f32),
    (a2, gate_a2): (Vec3, f32),
    m: f32,
    t: &TextureOptions,
) -> Vec3 {
    let gate = if t.skin_luminance > 0.0 { gate_a.min(gate_a2) } else { 1.0 };
    let eps = Vec3::splat(t.epsilon);
    let r = ((a2 + eps) / (a + eps)).clamp(Vec3::splat(t.ratio_min), Vec3::splat(t.ratio_max));
    Vec3::ONE + (r - Vec3::ONE) * (m * gate)
}

/// The texels of B that hold R′: column `origin[0] + i`, row `origin[1] + j` of B is texel
/// (i, j). The box of every triangle where the mask can be above 0 (a vertex weight over
/// 1 − feather), in any part of a mix, with a texel of margin, clipped to B; R′ = 1 outside it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RatioFrame {
    /// B's pixel of texel (0, 0).
    pub origin: [u32; 2],
    /// Texels, at least 1×1.
    pub size: [u32; 2],
}

impl RatioFrame {
    /// The frame of the parts of one mix (one target: the same B and vertex positions in it).
    pub fn of(parts: &[&SynthesisPlan]) -> RatioFrame {
        let Some(first) = parts.first() else {
            return RatioFrame { origin: [0, 0], size: [1, 1] };
        };
        let (width, height) = first.size();
        let (mut lo, mut hi) = (Vec2::splat(f32::MAX), Vec2::splat(f32::MIN));
        for plan in parts {
            for t in masked_triangles(plan) {
                for &i in &t {
                    let p = plan.target_pos.get(i as usize).copied().unwrap_or(Vec2::ZERO);
                    (lo, hi) = (lo.min(p), hi.max(p));
                }
            }
        }
        if !(lo.is_finite() && hi.is_finite()) || lo.x > hi.x {
            return RatioFrame { origin: [0, 0], size: [1, 1] };
        }
        let span = |lo: f32, hi: f32, size: u32| {
            let last = i64::from(size.max(1)) - 1;
            // Saturating: a position far outside the image (a hand-built plan) saturates the
            // cast, and the margin must not overflow it.
            let first = (lo.floor() as i64).saturating_sub(1).clamp(0, last);
            let end = (hi.ceil() as i64).saturating_add(1).clamp(first, last);
            (first as u32, (end - first + 1) as u32)
        };
        let ((x, w), (y, h)) = (span(lo.x, hi.x, width), span(lo.y, hi.y, height));
        RatioFrame { origin: [x, y], size: [w, h] }
    }

    /// The position in the frame's texels of a point of B, pixels.
    #[inline(always)]
    pub fn local(&self, p: Vec2) -> Vec2 {
        p - Vec2::new(self.origin[0] as f32, self.origin[1] as f32)
    }
}

/// The triangles of `plan` where the mask m can exceed 0: a vertex weight over 1 − feather.
pub fn masked_triangles(plan: &SynthesisPlan) -> impl Iterator<Item = [u32; 3]> + '_ {
    let edge = 1.0 - plan.texture.feather;
    plan.mesh.triangles.iter().copied().filter(move |t| {
        t.iter().any(|&i| plan.mesh.mask.get(i as usize).is_some_and(|&w| w > edge))
    })
}

/// R′ of `plan` baked over `frame` in `code` (a mix's parts share its first part's): the code of
/// each texel centre inside a masked triangle of
/// B's mesh ([`masked_triangles`]), [`RATIO_ONE`] elsewhere; alpha 255. The CPU reference of
/// `fs_bake` in bake.wgsl: the same samples (G_σ*A and G_σ*A′ bilinear in linear light at
/// Σλ·p_A, Σλ·p_A′), the same ratio, the first triangle in order wins a texel on an edge.
pub fn bake(plan: &SynthesisPlan, frame: &RatioFrame, code: &RatioCode) -> RgbaImage {
    let [w, h] = frame.size;
    let gather =
        |v: &[Vec2], t: [u32; 3]| t.map(|i| v.get(i as usize).copied().unwrap_or_default());
    let tris: Vec<_> = masked_triangles(plan)
        .filter_map(|t| {
            let local = gather(&plan.target_pos, t).map(|p| frame.local(p));
            let raster = RasterTriangle::new(local)?;
            let mask = t.map(|i| plan.mesh.mask.get(i as usize).copied().unwrap_or(0.0));
            Some((
                raster,
                gather(&plan.sample_neutral_pos, t),
                gather(&plan.sample_expression_pos, t),
                mask,
            ))
        })
        .collect();
    let one = Rgba([RATIO_ONE, RATIO_ONE, RATIO_ONE, 255]);
    let mut out = RgbaImage::from_pixel(w, h, one);
    let codec = Codec::get();
    let t = &plan.texture;
    let gated = t.skin_luminance > 0.0;
    let lerp = |p: &[Vec2; 3], l: [f32; 3]| p[0] * l[0] + p[1] * l[1] + p[2] * l[2];
    out.par_chunks_mut(w as usize * 4).enumerate().for_each(|(y, row)| {
        let mut covered = vec![false; w as usize];
        for (raster, neutral, expression, mask) in tris.iter().filter(|t| t.0.spans_row(y as i64)) {
            let Some((x0, x1)) = raster.span(y as f32, w) else { continue };
            for (x, (px, covered)) in
                row.chunks_exact_mut(4).zip(covered.iter_mut()).enumerate().take(x1 + 1).skip(x0)
            {
                if *covered {
                    continue;
                }
                let Some(l) = raster.barycentric(Vec2::new(x as f32, y as f32)) else { continue };
                *covered = true;
                let m = mask_weight(mask[0] * l[0] + mask[1] * l[1] + mask[2] * l[2], t.feather);
                let a = sample(&codec, &plan.sample_neutral, lerp(neutral, l), gated);
                let a2 = sample(&codec, &plan.sample_expression, lerp(expression, l), gated);
                let r = ratio(a, a2, m, t);
                px[0] = code.encode(r.x);
                px[1] = code.encode(r.y);
                px[2] = code.encode(r.z);
            }
        }
    });
    out
}

/// R′ at `p` (texels of the baked image `codes`): the codes filtered bilinearly with clamp to
/// the edge, as a GPU filters an `Rgba8Unorm` texture, then decoded.
#[inline(always)]
pub fn sample_ratio(codes: &RgbaImage, code: &RatioCode, p: Vec2) -> Vec3 {
    let (w, h) = (codes.width() as i32, codes.height() as i32);
    let (fx0, fy0) = (p.x.floor(), p.y.floor());
    let (xi, yi) = (fx0 as i32, fy0 as i32);
    let (fx, fy) = (p.x - fx0, p.y - fy0);
    let at = |x: i32, y: i32| {
        let (x, y) = (x.clamp(0, w - 1) as u32, y.clamp(0, h - 1) as u32);
        let t = codes.get_pixel(x, y);
        Vec3::new(f32::from(t[0]), f32::from(t[1]), f32::from(t[2]))
    };
    let (x1, y1) = (xi.saturating_add(1), yi.saturating_add(1)); // far points saturate
    let (a, b, c, d) = (at(xi, yi), at(x1, yi), at(xi, y1), at(x1, y1));
    let top = a + (b - a) * fx;
    let bottom = c + (d - c) * fx;
    code.decode(top + (bottom - top) * fy)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_plan::test_plan;

    #[test]
    fn the_code_keeps_one_exact_and_every_ratio_within_half_a_step() {
        let code = RatioCode::of(&TextureOptions::default());
        assert_eq!(code.encode(1.0), RATIO_ONE);
        assert_eq!(code.decode(Vec3::splat(128.0)), Vec3::ONE);
        assert_eq!((code.encode(0.2), code.encode(5.0)), (1, 255));
        let half_step = (5.0f32.ln() / 127.0 / 2.0).exp() - 1.0;
        for k in 0..=200 {
            let r = 0.2 * 25.0f32.powf(k as f32 / 200.0);
            let back = code.decode(Vec3::splat(f32::from(code.encode(r)))).x;
            assert!((back / r - 1.0).abs() <= half_step * 1.0001, "{r} → {back}");
        }
        // A clamp that allows no change still encodes 1.
        let flat = TextureOptions { ratio_min: 1.0, ratio_max: 1.0, ..Default::default() };
        assert_eq!(RatioCode::of(&flat).encode(1.0), RATIO_ONE);
    }

    #[test]
    fn the_bake_is_the_ratio_at_each_texel_of_b() {
        let plan = test_plan(64, 48);
        let frame = RatioFrame::of(&[&plan]);
        let code = RatioCode::of(&plan.texture);
        let baked = bake(&plan, &frame, &code);
        assert_eq!(baked.dimensions(), (frame.size[0], frame.size[1]));
        // The grid's texel (30, 20) against the ratio computed directly at that point of B.
        let p = Vec2::new(30.0, 20.0);
        let tri = plan
            .mesh
            .triangles
            .iter()
            .find_map(|t| {
                let v = t.map(|i| plan.target_pos[i as usize]);
                RasterTriangle::new(v)?.barycentric(p).map(|l| (*t, l))
            })
            .unwrap();
        let (t, l) = tri;
        let at = |v: &[Vec2]| (0..3).map(|k| v[t[k] as usize] * l[k]).sum::<Vec2>();
        let w = (0..3).map(|k| plan.mesh.mask[t[k] as usize] * l[k]).sum::<f32>();
        let codec = Codec::get();
        let a = sample(&codec, &plan.sample_neutral, at(&plan.sample_neutral_pos), false);
        let a2 = sample(&codec, &plan.sample_expression, at(&plan.sample_expression_pos), false);
        let want = ratio(a, a2, mask_weight(w, plan.texture.feather), &plan.texture);
        let local = frame.local(p);
        let got = baked.get_pixel(local.x as u32, local.y as u32);
        for k in 0..3 {
            assert_eq!(got[k], code.encode(want[k]), "channel {k}: {want}");
        }
        // The ratio differs from 1 somewhere, or the test would prove nothing.
        assert!(baked.pixels().any(|p| p[0] != RATIO_ONE));
    }
}
