//! The CPU reference renderer: the fragment maths of docs/design.md per pixel, exactly as
//! `shaders/face.wgsl` evaluates it, so that the GPU output can be checked against it (and used
//! where no GPU adapter exists).
//!
//! [`CpuFace`] is the twin of the GPU's draw data: it bakes each part's ratio R′ into B's frame
//! once ([`super::ratio::bake`]), and a frame then reads, for an output pixel x in triangle T of
//! S (barycentrics λ):
//! - b = B at p = Σλ·p_B, bilinear in linear light with clamp to edge, as a GPU samples an
//!   `Rgba8UnormSrgb` texture;
//! - R′_e at p, the codes filtered bilinearly and decoded ([`super::ratio::sample_ratio`]);
//! - out = b · Π_e [1 + φ_e·(R′_e − 1)], encoded to sRGB (paper eq. 4; one part:
//!   b·((R′ − 1)·φ + 1)); the mouth interior by its own rule ([`crate::plan::mouth`]).
//!
//! [`render_direct`] is the same synthesis without the bake, as the paper states it: A and A′
//! read at their own barycentric points per pixel and R computed there. It is the reference the
//! bake is measured against (tests/gpu.rs), not a renderer of the product.
//!
//! Pixel centres are at integer coordinates (docs/design.md), so the sample position for pixel (i, j)
//! is (i, j) itself. Rows are rendered in parallel (rayon).

use glam::{Vec2, Vec3};
use image::RgbaImage;
use rayon::prelude::*;

use super::ratio::{RatioCode, RatioFrame, bake, ratio, sample_ratio};
use super::{RenderError, check};
use crate::landmarks::ibug68;
use crate::mesh::raster::RasterTriangle;
use crate::plan::mouth::{MouthFill, MouthInterior};
use crate::plan::{Mix, SynthesisPlan, Weights};
use crate::texture::color::Codec;
use crate::texture::mask::mask_weight;
use crate::texture::sample::sample;

/// `v.round().clamp(0.0, 255.0) as u8` (half away from zero), without the libm call of `round`:
/// the fraction `v − trunc(v)` is exact in floating point, so the comparison with 0.5 is too.
#[inline(always)]
fn round_to_u8(v: f32) -> u8 {
    let t = v as i32; // truncates (saturating); NaN gives 0, as `NaN as u8` does
    let r = t.saturating_add(i32::from(v - t as f32 >= 0.5));
    r.clamp(0, 255) as u8
}

/// A triangle prepared for scan conversion, with the vertex data its pixels read gathered (no
/// indexing per pixel).
struct Tri {
    raster: RasterTriangle,
    /// Every vertex is a fixed anchor with mask 0 and sits where it sits in B: the triangle shows
    /// B unchanged (outside the ring).
    identity: bool,
    target: [Vec2; 3],
    /// Positions in A and A′ of the plan that shades it (the direct renderer; A′ also for the
    /// mouth).
    neutral: [Vec2; 3],
    expression: [Vec2; 3],
    mask: [f32; 3],
    /// Inside the inner lips: the mouth rule instead of the ratio.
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

/// The triangles of `first` (the drawn mesh) at output positions `pos`, with B's positions and
/// the mask weights `mask`, and A/A′ positions from `shading`.
fn triangles(
    first: &SynthesisPlan,
    pos: &[Vec2],
    mask: &[f32],
    shading: &SynthesisPlan,
) -> Vec<Tri> {
    let mesh = &first.mesh;
    let in_mouth = |k: usize| first.mouth.as_ref().is_some_and(|m| m.triangles.contains(&k));
    mesh.triangles
        .iter()
        .enumerate()
        .filter_map(|(k, &t)| {
            let idx = t.map(|i| i as usize);
            let gather = |v: &[Vec2]| idx.map(|i| v.get(i).copied().unwrap_or(Vec2::ZERO));
            let raster = RasterTriangle::new(gather(pos))?;
            let still =
                |i: usize| mask.get(i) == Some(&0.0) && pos.get(i) == first.target_pos.get(i);
            Some(Tri {
                raster,
                identity: idx.iter().all(|&i| still(i)),
                target: gather(&first.target_pos),
                neutral: gather(&shading.sample_neutral_pos),
                expression: gather(&shading.sample_expression_pos),
                mask: idx.map(|i| mask.get(i).copied().unwrap_or(0.0)),
                mouth: in_mouth(k),
            })
        })
        .collect()
}

/// The frame over `target` (B): every pixel centre in columns `cols` and rows `rows` that a
/// triangle covers gets `shade(triangle, λ, b)` (linear RGB, encoded here) with B's alpha; the
/// first triangle in order wins a pixel on an edge; the rest keeps B.
fn scan(
    target: &RgbaImage,
    tris: &[Tri],
    cols: std::ops::Range<u32>,
    rows: std::ops::Range<u32>,
    shade: impl Fn(&Tri, [f32; 3], Vec3, Vec2) -> Vec3 + Sync,
) -> RgbaImage {
    let (w, _) = target.dimensions();
    let (col0, col1) = (cols.start as usize, (cols.end.min(w) as usize));
    let mut out = target.clone();
    let codec = Codec::get();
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
                let (b, alpha) = sample(&codec, target, interpolate(&tri.target, l), true);
                let rgb = shade(tri, l, b, p);
                px[0] = codec.encode(rgb.x);
                px[1] = codec.encode(rgb.y);
                px[2] = codec.encode(rgb.z);
                px[3] = round_to_u8(alpha * 255.0);
            }
        }
    });
    out
}

/// The inner lips' outline at a frame's positions (iBUG points 60–67, the edge of the mouth
/// interior's triangles), which the interior's coverage of a pixel is measured from.
struct Outline([Vec2; 8]);

impl Outline {
    /// The outline of the frame's positions `pos` (68 points or more).
    fn of(pos: &[Vec2]) -> Option<Outline> {
        pos.get(ibug68::INNER_LIPS)?.try_into().ok().map(Outline)
    }

    /// The outline's point nearest `p`: its distance, its edge (k, k + 1) and where along it,
    /// as `nearest_on_outline` in face.wgsl (the first edge wins a tie).
    fn nearest(&self, p: Vec2) -> (f32, usize, f32) {
        let mut best = (3.0e38, 0, 0.0);
        for k in 0..self.0.len() {
            let a = self.0[k];
            let ab = self.0[(k + 1) % self.0.len()] - a;
            let t = ((p - a).dot(ab) / ab.dot(ab).max(1e-12)).clamp(0.0, 1.0);
            let v = p - (a + ab * t);
            let d2 = v.dot(v);
            if d2 < best.0 {
                best = (d2, k, t);
            }
        }
        (best.0.sqrt(), best.1, best.2)
    }
}

/// `v` of the outline's edge `k` at `t` (the mesh's vertices 60 + k and the next), as the
/// shader's `mix`.
fn on_edge<T>(v: &[T], k: usize, t: f32) -> T
where
    T: Copy + std::ops::Mul<f32, Output = T> + std::ops::Add<Output = T>,
{
    let lips = ibug68::INNER_LIPS;
    let (i, j) = (lips.start + k, lips.start + (k + 1) % lips.len());
    v[i] * (1.0 - t) + v[j] * t
}

/// The interior's share of a pixel whose centre is `d` pixels inside the outline: the pixel
/// the edge crosses is half lips, half mouth at the edge (`lips_beside` in face.wgsl).
fn coverage(d: f32) -> f32 {
    (0.5 + d).min(1.0)
}

/// The lips beside a mouth pixel: B and the lips' factor at the outline's nearest point.
type LipsAt<'f> = &'f dyn Fn(usize, f32) -> (Vec3, Vec3);

/// `a·(1 − c) + b·c` per channel, as the shader's `mix`.
fn mix3(a: Vec3, b: Vec3, c: f32) -> Vec3 {
    a * (1.0 - c) + b * c
}

/// The mouth interior's rule at the pixel `p` (barycentrics `l`) of a mouth triangle, for the
/// interior `mouth` at intensity `phi`: `fs_mouth` or `fs_own_mouth` in face.wgsl. Over the
/// pixel its edge crosses it blends with the lips beside it (`lips(k, t)`, B and the factor on
/// the outline's nearest point).
#[allow(clippy::too_many_arguments)]
fn mouth_pixel(
    codec: &Codec,
    mouth: &MouthInterior,
    tri: &Tri,
    l: [f32; 3],
    b: Vec3,
    phi: f32,
    edge: Option<(f32, usize, f32)>,
    lips: LipsAt<'_>,
) -> Vec3 {
    // Pixels wholly inside (coverage 1) read nothing of the lips, as in the shader.
    let c = edge.map_or(1.0, |(d, _, _)| coverage(d));
    let (lips_b, lips_factor) = match edge {
        Some((_, k, t)) if c < 1.0 => lips(k, t),
        _ => (Vec3::ZERO, Vec3::ONE),
    };
    match &mouth.fill {
        // out = b: the lips have not parted yet.
        MouthFill::Sample { .. } if phi < mouth.opens_at => b,
        // out = g ⊙ a″, A′ unfiltered (`fs_mouth`).
        MouthFill::Sample { image, gain } => {
            let a2 = sample(codec, image, interpolate(&tri.expression, l), false);
            mix3(lips_b * lips_factor, Vec3::from_array(*gain) * a2.0, c)
        }
        // out = b·((R − 1)·φ + 1) (`fs_own_mouth`).
        MouthFill::Own { ratio } => {
            b * mix3(lips_factor, (Vec3::splat(*ratio) - 1.0) * phi + 1.0, c)
        }
    }
}

/// A mix with its ratios baked, ready for frames: the CPU twin of [`super::FaceDrawData`].
#[derive(Debug)]
pub struct CpuFace<'a> {
    mix: Mix<'a>,
    frame: RatioFrame,
    code: RatioCode,
    /// R′ of each part over `frame`, log codes.
    ratios: Vec<RgbaImage>,
    /// The largest of the parts' mask weights per vertex (which pixels take the ratio).
    mask: Vec<f32>,
}

impl<'a> CpuFace<'a> {
    /// Checks the mix as the GPU path does (the same [`RenderError`]s, but no texture size
    /// limit) and bakes every part's ratio.
    pub fn new(face: impl Into<Mix<'a>>) -> Result<CpuFace<'a>, RenderError> {
        let mix = face.into();
        check::mix(&mix, u32::MAX)?;
        let parts = mix.parts();
        let frame = RatioFrame::of(parts);
        let code = RatioCode::of(&mix.first().texture);
        let ratios = parts.par_iter().map(|p| bake(p, &frame, &code)).collect();
        let n = mix.first().mesh.mask.len();
        let mask = (0..n)
            .map(|i| {
                parts
                    .iter()
                    .map(|p| p.mesh.mask.get(i).copied().unwrap_or(0.0))
                    .fold(f32::MIN, f32::max)
            })
            .collect();
        Ok(CpuFace { mix, frame, code, ratios, mask })
    }

    /// The frame at `weights` (a φ for a plan, one intensity per part for a mix, in [0, 1]).
    pub fn render(&self, weights: impl Weights) -> RgbaImage {
        let (w, h) = self.mix.first().size();
        self.render_within(weights, 0..w, 0..h)
    }

    /// [`CpuFace::render`] of the pixels in columns `cols` and rows `rows` only; the others keep
    /// B (the target image). Inside, the bytes are those of [`CpuFace::render`]: each pixel
    /// depends on the triangles over it alone. For a measure that reads part of the frame.
    pub fn render_within(
        &self,
        weights: impl Weights,
        cols: std::ops::Range<u32>,
        rows: std::ops::Range<u32>,
    ) -> RgbaImage {
        let first = self.mix.first();
        let weights = weights.weights();
        let weights = &weights[..weights.len().min(self.ratios.len())];
        let dominant = self.mix.dominant(weights);
        let dominant_plan = &self.mix.parts()[dominant];
        let mouth_phi = weights.get(dominant).copied().unwrap_or(0.0);
        let pos = self.mix.positions(weights);
        let tris = triangles(first, &pos, &self.mask, dominant_plan);
        let codec = Codec::get();
        let feather = first.texture.feather;
        let outline = first.mouth.as_ref().and(Outline::of(&pos));
        let lips = |k: usize, t: f32| {
            let at = on_edge(&first.target_pos, k, t);
            (sample(&codec, &first.target, at, true).0, self.factor(weights, at))
        };
        scan(&first.target, &tris, cols, rows, |tri, l, b, p| {
            if let (true, Some(mouth)) = (tri.mouth, &dominant_plan.mouth) {
                let edge = outline.as_ref().map(|o| o.nearest(p));
                return mouth_pixel(&codec, mouth, tri, l, b, mouth_phi, edge, &lips);
            }
            if mask_weight(interpolate(&tri.mask, l), feather) <= 0.0 {
                return b;
            }
            b * self.factor(weights, interpolate(&tri.target, l))
        })
    }
}

impl CpuFace<'_> {
    /// fs_main's factor Π_e [1 + φ_e·(R′_e − 1)] at B's point `at`. Inlined by force: through a
    /// closure the frame's loop stopped inlining it and took 7 % longer (`facefuse bench
    /// --backend cpu`).
    #[inline(always)]
    fn factor(&self, weights: &[f32], at: Vec2) -> Vec3 {
        let p = self.frame.local(at);
        let mut f = Vec3::ONE;
        for (codes, &w) in self.ratios.iter().zip(weights) {
            let r = sample_ratio(codes, &self.code, p);
            f *= (r - Vec3::ONE) * w + Vec3::ONE;
        }
        f
    }
}

/// Renders a plan or a mix (`face`) at `weights` (a φ, or one intensity per part): a
/// [`CpuFace`] baked for this frame alone. A sequence bakes once with [`CpuFace`].
pub fn render<'a>(
    face: impl Into<Mix<'a>>,
    weights: impl Weights,
) -> Result<RgbaImage, RenderError> {
    Ok(CpuFace::new(face)?.render(weights))
}

/// The synthesis without the bake (see the module docs): per pixel, b, a and a′ at their own
/// barycentric points and R = [`ratio`] there; out = b·((R − 1)·φ + 1). The plan is checked as
/// [`CpuFace::new`] checks it.
pub fn render_direct(plan: &SynthesisPlan, phi: f32) -> Result<RgbaImage, RenderError> {
    let (w, h) = plan.size();
    render_direct_within(plan, phi, 0..w, 0..h)
}

/// [`render_direct`] of the pixels in columns `cols` and rows `rows` only; the others keep B.
/// The evaluation's renderer: a frame or the part of it that a measure reads, with no bake to
/// pay for the whole face (its figures are the paper's maths exactly; the product's baked frames
/// are within 0.1 codes of them on average, tests/mix.rs).
pub fn render_direct_within(
    plan: &SynthesisPlan,
    phi: f32,
    cols: std::ops::Range<u32>,
    rows: std::ops::Range<u32>,
) -> Result<RgbaImage, RenderError> {
    check::mix(&Mix::one(plan), u32::MAX)?;
    let pos = plan.positions(phi);
    let tris = triangles(plan, &pos, &plan.mesh.mask, plan);
    let codec = Codec::get();
    let t = &plan.texture;
    let gated = t.skin_luminance > 0.0;
    // The paper's factor (R − 1)·φ + 1 with A and A′ at `neutral` and `expression`, mask weight w.
    let factor = |neutral: Vec2, expression: Vec2, w: f32| {
        let m = mask_weight(w, t.feather);
        if m <= 0.0 {
            return None;
        }
        let a = sample(&codec, &plan.sample_neutral, neutral, gated);
        let e = sample(&codec, &plan.sample_expression, expression, gated);
        Some((ratio(a, e, m, t) - Vec3::ONE) * phi + Vec3::ONE)
    };
    let outline = plan.mouth.as_ref().and(Outline::of(&pos));
    let lips = |k: usize, t: f32| {
        let (neutral, expression) =
            (on_edge(&plan.sample_neutral_pos, k, t), on_edge(&plan.sample_expression_pos, k, t));
        let f = factor(neutral, expression, on_edge(&plan.mesh.mask, k, t)).unwrap_or(Vec3::ONE);
        (sample(&codec, &plan.target, on_edge(&plan.target_pos, k, t), true).0, f)
    };
    Ok(scan(&plan.target, &tris, cols, rows, |tri, l, b, p| {
        if let (true, Some(mouth)) = (tri.mouth, &plan.mouth) {
            let edge = outline.as_ref().map(|o| o.nearest(p));
            return mouth_pixel(&codec, mouth, tri, l, b, phi, edge, &lips);
        }
        let (neutral, expression) = (interpolate(&tri.neutral, l), interpolate(&tri.expression, l));
        factor(neutral, expression, interpolate(&tri.mask, l)).map_or(b, |f| b * f)
    }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_plan::test_plan;

    #[test]
    fn a_part_of_the_frame_has_the_bytes_of_the_whole_and_b_elsewhere() {
        let plan = test_plan(64, 48);
        let full = render(&plan, 0.7).unwrap();
        let part = CpuFace::new(&plan).unwrap().render_within(0.7, 10..40, 5..30);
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
