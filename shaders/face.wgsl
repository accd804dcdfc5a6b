// The face pipeline: docs/design.md "Texture" (paper eq. 4, Liu et al. 2001) evaluated per fragment
// from the ratio baked into B's frame (bake.wgsl), for one expression or a mix of several.
// `src/render/cpu.rs` is the reference: the same expressions, in the same order.
//
// Conventions (docs/design.md): pixel (i, j) has its centre at (i, j); the texture coordinate of image
// point (x, y) is ((x + 0.5) / W, (y + 0.5) / H). All ratio arithmetic is in linear light: B and
// the mouth's A′ are `Rgba8UnormSrgb` (decoded before filtering) and so is the offscreen target
// (encoded on store); the baked ratio is a log code (`Rgba8Unorm`). A non-sRGB target sets
// `ENCODE_SRGB` and the shader encodes itself.

// true: the colour target is not sRGB, so the shader applies the sRGB encoding itself. A pipeline
// constant rather than a uniform: a software rasterizer (llvmpipe) runs both sides of every branch
// under a lane mask, so a uniform flag would cost the encoding's pow() on every fragment even for
// sRGB targets; a constant removes the dead side at pipeline creation.
override ENCODE_SRGB: bool = false;

// Parts of the mix that `fs_main` multiplies, 1 to 7 (plan::mix::MAX_PARTS): a pipeline constant
// like ENCODE_SRGB, so that each part's read is straight-line code. A loop over a uniform count
// cost llvmpipe a quarter of a one-part frame (measured; docs/decisions.md "The baked ratio").
override PARTS: u32 = 1u;

// Mirrors `FaceUniforms` in src/render/pipeline.rs (288 bytes, no implicit padding).
struct FaceUniforms {
    // φ_e of each part of the mix, four to a row; 0 past the mix's parts (the pipeline constant `PARTS`).
    weights: array<vec4<f32>, 2>,
    // Output size in pixels (the viewport the pass draws into maps onto it).
    output_size: vec2<f32>,
    // B's pixel of the baked ratio's texel (0, 0), and the baked ratio's size in texels.
    ratio_origin: vec2<f32>,
    ratio_size: vec2<f32>,
    // R′ = exp2((code − 128)·ratio_log2_step), code in [0, 255] (render::ratio::RatioCode).
    ratio_log2_step: f32,
    // Padding to the 16-byte row (the number of parts is the pipeline constant `PARTS`).
    pad_parts: f32,
    // The mouth interior's factor per channel: the dominant part's mouth gain g (`fs_mouth`),
    // or R at φ = 1 of the target's own mouth (`fs_own_mouth`).
    mouth_gain: vec3<f32>,
    // The dominant part's φ: the mouth interior's intensity.
    mouth_phi: f32,
    // Below this `mouth_phi` `fs_mouth` shows b: the lips have not parted yet
    // (plan::mouth::opens_at).
    mouth_opens_at: f32,
    // 1 where the inner lips' outline below is set (a 68-point face with a mouth interior), else 0.
    lips_set: f32,
    pad1: f32,
    pad2: f32,
    // The inner lips' outline at this frame's intensities (iBUG points 60–67 = the mesh's
    // vertices 60–67), output pixels, two points to a row.
    lips: array<vec4<f32>, 4>,
    // Each outline point's texture coordinates in B (xy) and in the baked ratio (zw), as the
    // vertex shader gives them: the lips' colour beside the interior is read on the outline.
    lips_uv: array<vec4<f32>, 8>,
}

@group(0) @binding(0) var<uniform> u: FaceUniforms;
@group(0) @binding(1) var t_target: texture_2d<f32>;
// R′ of each part in B's frame over the face, 8-bit log codes (`Rgba8Unorm`, baked by
// bake.wgsl): one layer per part.
@group(0) @binding(2) var t_ratio: texture_2d_array<f32>;
@group(0) @binding(4) var s_linear: sampler;
// The dominant part's A′ unfiltered (grey for a grey target): the mouth interior.
@group(0) @binding(5) var t_mouth: texture_2d<f32>;

struct VertexInput {
    // S(0), output pixels.
    @location(0) pos0: vec2<f32>,
    // Position in B, pixels.
    @location(1) pos_b: vec2<f32>,
    // Face-mask weight of the vertex (the largest of the parts'); decides the cut only.
    @location(2) mask: f32,
    // S_e(1) − S(0) of each part, output pixels.
    @location(3) move0: vec2<f32>,
    @location(4) move1: vec2<f32>,
    @location(5) move2: vec2<f32>,
    @location(6) move3: vec2<f32>,
    @location(7) move4: vec2<f32>,
    @location(8) move5: vec2<f32>,
    @location(9) move6: vec2<f32>,
    // Position in the dominant part's A′, pixels (a second buffer, switched with the part).
    @location(10) pos_a2: vec2<f32>,
}

// Every clip w is 1, so perspective-correct and linear interpolation agree; `linear` spares a
// software rasterizer the per-fragment 1/w.
struct VertexOutput {
    @builtin(position) clip: vec4<f32>,
    @location(0) @interpolate(linear) uv_b: vec2<f32>,
    @location(1) @interpolate(linear) uv_r: vec2<f32>,
    @location(2) @interpolate(linear) uv_a2: vec2<f32>,
    // The output position, pixels (pixel (i, j)'s centre at (i, j)): the mouth's coverage.
    @location(3) @interpolate(linear) pos: vec2<f32>,
}

// Texture coordinate of a pixel position in a texture of the given size. Affine, so converting
// per vertex and interpolating equals interpolating pixels and converting per fragment.
fn uv_from_pixel(p: vec2<f32>, size: vec2<f32>) -> vec2<f32> {
    return (p + vec2<f32>(0.5)) / size;
}

fn weight(e: u32) -> f32 {
    return u.weights[e / 4u][e % 4u];
}

@vertex
fn vs_main(in: VertexInput) -> VertexOutput {
    // S = S(0) + Σ_e φ_e·(S_e(1) − S(0)), summed in part order as `Mix::positions`; one part:
    // S(φ) = S(0) + (S(1) − S(0))·φ, as `SynthesisPlan::positions`.
    var p = in.pos0 + in.move0 * weight(0u);
    p = p + in.move1 * weight(1u);
    p = p + in.move2 * weight(2u);
    p = p + in.move3 * weight(3u);
    p = p + in.move4 * weight(4u);
    p = p + in.move5 * weight(5u);
    p = p + in.move6 * weight(6u);
    // ndc_from_pixel: the pixel centre (i, j) lands on the centre of viewport pixel (i, j).
    let ndc = vec2<f32>(
        (p.x + 0.5) / u.output_size.x * 2.0 - 1.0,
        1.0 - (p.y + 0.5) / u.output_size.y * 2.0,
    );
    var out: VertexOutput;
    out.clip = vec4<f32>(ndc, 0.0, 1.0);
    out.uv_b = uv_from_pixel(in.pos_b, vec2<f32>(textureDimensions(t_target)));
    out.uv_r = uv_from_pixel(in.pos_b - u.ratio_origin, u.ratio_size);
    out.uv_a2 = uv_from_pixel(in.pos_a2, vec2<f32>(textureDimensions(t_mouth)));
    out.pos = p;
    return out;
}

// Linear light to the sRGB encoding (IEC 61966-2-1), for non-sRGB targets only.
fn srgb_from_linear(c: vec3<f32>) -> vec3<f32> {
    let v = clamp(c, vec3<f32>(0.0), vec3<f32>(1.0));
    let low = v * 12.92;
    let high = 1.055 * pow(v, vec3<f32>(1.0 / 2.4)) - 0.055;
    return select(high, low, v <= vec3<f32>(0.0031308));
}

// The colour written for linear `rgb` and alpha `a`: encoded by the shader for non-sRGB targets.
fn target_colour(rgb: vec3<f32>, a: f32) -> vec4<f32> {
    if ENCODE_SRGB {
        return vec4<f32>(srgb_from_linear(rgb), a);
    }
    return vec4<f32>(rgb, a);
}

// b = B at Σλ·p_B. No mip levels: sample level 0 explicitly (also legal in non-uniform control
// flow).
fn sample_b(in: VertexOutput) -> vec4<f32> {
    return textureSampleLevel(t_target, s_linear, in.uv_b, 0.0);
}

// Where m = 0: out = b, one texture read instead of one more per part; what `fs_main` writes
// there. The
// renderer draws with it the parts of triangles outside the face mask (src/render/split.rs).
@fragment
fn fs_background(in: VertexOutput) -> @location(0) vec4<f32> {
    let b4 = sample_b(in);
    return target_colour(b4.rgb, b4.a);
}

// out = b · Π_e [1 + φ_e·(R′_e − 1)] (docs/design.md "Mixed expressions"); one part:
// b·((R′ − 1)·φ + 1), paper eq. 4 with R′ = 1 + m·h·(R − 1) baked (render::ratio).
@fragment
fn fs_main(in: VertexOutput) -> @location(0) vec4<f32> {
    let b4 = sample_b(in);
    var f = part_factor(in, 0u);
    if PARTS > 1u { f = f * part_factor(in, 1u); }
    if PARTS > 2u { f = f * part_factor(in, 2u); }
    if PARTS > 3u { f = f * part_factor(in, 3u); }
    if PARTS > 4u { f = f * part_factor(in, 4u); }
    if PARTS > 5u { f = f * part_factor(in, 5u); }
    if PARTS > 6u { f = f * part_factor(in, 6u); }
    return target_colour(b4.rgb * f, b4.a);
}

// 1 + φ_e·(R′_e − 1), R′_e decoded from its baked code (render::ratio::RatioCode::decode).
fn part_factor(in: VertexOutput, e: u32) -> vec3<f32> {
    return part_factor_at(in.uv_r, e);
}

fn part_factor_at(uv_r: vec2<f32>, e: u32) -> vec3<f32> {
    let code = textureSampleLevel(t_ratio, s_linear, uv_r, e, 0.0).rgb * 255.0;
    let r = exp2((code - vec3<f32>(128.0)) * u.ratio_log2_step);
    return (r - vec3<f32>(1.0)) * weight(e) + vec3<f32>(1.0);
}

// Outline point k of the inner lips.
fn lip_point(k: u32) -> vec2<f32> {
    let row = u.lips[k / 2u];
    return select(row.xy, row.zw, k % 2u == 1u);
}

// The point of the inner lips' outline nearest a pixel: its distance, its edge (k, k + 1) and
// where along it (t), as `cpu::Outline::nearest`.
struct OnOutline {
    d: f32,
    k: u32,
    t: f32,
}

fn nearest_on_outline(p: vec2<f32>) -> OnOutline {
    var best = OnOutline(3.0e38, 0u, 0.0);
    for (var k = 0u; k < 8u; k = k + 1u) {
        let a = lip_point(k);
        let ab = lip_point((k + 1u) % 8u) - a;
        let t = clamp(dot(p - a, ab) / max(dot(ab, ab), 1e-12), 0.0, 1.0);
        let v = p - (a + ab * t);
        let d2 = dot(v, v);
        if d2 < best.d {
            best = OnOutline(d2, k, t);
        }
    }
    best.d = sqrt(best.d);
    return best;
}

// The lips beside the interior at the outline's nearest point: B there and every part's factor
// (the mix's factor: `fs_main` at that point), and the interior's coverage of the pixel,
// min(1, ½ + d) for a pixel centre d pixels inside the outline (docs/design.md "The mouth's
// edge"). Where no outline is set, or the pixel is wholly inside, the coverage is 1 and nothing
// of the lips is read.
struct LipsBeside {
    b: vec3<f32>,
    factor: vec3<f32>,
    coverage: f32,
}

fn lips_beside(in: VertexOutput) -> LipsBeside {
    if u.lips_set == 0.0 {
        return LipsBeside(vec3<f32>(0.0), vec3<f32>(1.0), 1.0);
    }
    let q = nearest_on_outline(in.pos);
    let coverage = min(0.5 + q.d, 1.0);
    if coverage >= 1.0 {
        return LipsBeside(vec3<f32>(0.0), vec3<f32>(1.0), 1.0);
    }
    let k1 = (q.k + 1u) % 8u;
    let uv = mix(u.lips_uv[q.k], u.lips_uv[k1], q.t);
    let b = textureSampleLevel(t_target, s_linear, uv.xy, 0.0).rgb;
    var f = vec3<f32>(1.0);
    for (var e = 0u; e < 7u; e = e + 1u) {
        f = f * part_factor_at(uv.zw, e);
    }
    return LipsBeside(b, f, coverage);
}

// Inside the inner lips of a target whose mouth is closed (docs/design.md "Mouth interior"): the
// sample's own mouth, A′ unfiltered at Σλ·p_A′, times the skin gain g: out = g ⊙ a″, alpha of B,
// blended over the pixel its edge crosses with the lips beside it (`lips_beside`). The renderer
// draws with it only the plan's interior triangles (src/plan/mouth.rs).
@fragment
fn fs_mouth(in: VertexOutput) -> @location(0) vec4<f32> {
    let b4 = sample_b(in);
    if u.mouth_phi < u.mouth_opens_at {
        return target_colour(b4.rgb, b4.a);
    }
    let a2 = textureSampleLevel(t_mouth, s_linear, in.uv_a2, 0.0).rgb;
    let lips = lips_beside(in);
    return target_colour(mix(lips.b * lips.factor, u.mouth_gain * a2, lips.coverage), b4.a);
}

// Inside the inner lips of a target whose mouth is already open (or `warp`): its own mouth,
// out = b·((R − 1)·φ + 1) with R the uniform factor (1, or less where its teeth are brighter than
// its skin), so that φ = 0 is the photo; at its edge the factor blends with the lips' beside it.
@fragment
fn fs_own_mouth(in: VertexOutput) -> @location(0) vec4<f32> {
    let b4 = sample_b(in);
    let own = (u.mouth_gain - vec3<f32>(1.0)) * u.mouth_phi + vec3<f32>(1.0);
    let lips = lips_beside(in);
    return target_colour(b4.rgb * mix(lips.factor, own, lips.coverage), b4.a);
}
