// The face pipeline: docs/design.md "Texture" (paper eq. 4, Liu et al. 2001) evaluated per fragment.
// `src/texture/cpu.rs` is the reference: the same expressions, in the same order.
//
// Conventions (docs/design.md): pixel (i, j) has its centre at (i, j); the texture coordinate of image
// point (x, y) is ((x + 0.5) / W, (y + 0.5) / H). All ratio arithmetic is in linear light: the
// three textures are `Rgba8UnormSrgb` (decoded before filtering) and so is the offscreen target
// (encoded on store). A non-sRGB target sets `ENCODE_SRGB` and the shader encodes itself.

// true: the colour target is not sRGB, so the shader applies the sRGB encoding itself. A pipeline
// constant rather than a uniform: a software rasterizer (llvmpipe) runs both sides of every branch
// under a lane mask, so a uniform flag would cost the encoding's pow() on every fragment even for
// sRGB targets; a constant removes the dead side at pipeline creation.
override ENCODE_SRGB: bool = false;

// Mirrors `FaceUniforms` in src/render/pipeline.rs (48 bytes, no implicit padding).
struct FaceUniforms {
    // Expression intensity in [0, 1].
    phi: f32,
    // ε of the ratio, linear light.
    epsilon: f32,
    // Ratio clamp.
    ratio_min: f32,
    ratio_max: f32,
    // Output size in pixels (the viewport the pass draws into maps onto it).
    output_size: vec2<f32>,
    // Mask feather in (0, 1].
    feather: f32,
    // Below this φ `fs_mouth` shows b: the lips have not parted yet (plan::mouth::opens_at).
    mouth_opens_at: f32,
    // The mouth interior's factor per channel: the sample's mouth gain g (`fs_mouth`), or R at
    // φ = 1 of the target's own mouth (`fs_own_mouth`).
    mouth_gain: vec3<f32>,
    // The sample's skin luminance for the skin gate; 0: no gate.
    skin_luminance: f32,
}

@group(0) @binding(0) var<uniform> u: FaceUniforms;
@group(0) @binding(1) var t_target: texture_2d<f32>;
@group(0) @binding(2) var t_neutral: texture_2d<f32>;
@group(0) @binding(3) var t_expression: texture_2d<f32>;
@group(0) @binding(4) var s_linear: sampler;
// A′ unfiltered (grey for a grey target), the same size as t_expression: the mouth interior.
@group(0) @binding(5) var t_mouth: texture_2d<f32>;

struct VertexInput {
    // S(0) and S(1), output pixels.
    @location(0) pos0: vec2<f32>,
    @location(1) pos1: vec2<f32>,
    // Positions in B, A and A', pixels of each image.
    @location(2) pos_b: vec2<f32>,
    @location(3) pos_a: vec2<f32>,
    @location(4) pos_a2: vec2<f32>,
    // Face-mask weight of the vertex.
    @location(5) mask: f32,
}

// Every clip w is 1, so perspective-correct and linear interpolation agree; `linear` spares a
// software rasterizer the per-fragment 1/w.
struct VertexOutput {
    @builtin(position) clip: vec4<f32>,
    @location(0) @interpolate(linear) uv_b: vec2<f32>,
    @location(1) @interpolate(linear) uv_a: vec2<f32>,
    @location(2) @interpolate(linear) uv_a2: vec2<f32>,
    @location(3) @interpolate(linear) mask: f32,
}

// Texture coordinate of a pixel position in a texture of the given size. Affine, so converting
// per vertex and interpolating equals interpolating pixels and converting per fragment.
fn uv_from_pixel(p: vec2<f32>, size: vec2<u32>) -> vec2<f32> {
    return (p + vec2<f32>(0.5)) / vec2<f32>(size);
}

@vertex
fn vs_main(in: VertexInput) -> VertexOutput {
    // S(φ) = S(0) + (S(1) − S(0))·φ, exactly as `SynthesisPlan::positions`.
    let p = in.pos0 + (in.pos1 - in.pos0) * u.phi;
    // ndc_from_pixel: the pixel centre (i, j) lands on the centre of viewport pixel (i, j).
    let ndc = vec2<f32>(
        (p.x + 0.5) / u.output_size.x * 2.0 - 1.0,
        1.0 - (p.y + 0.5) / u.output_size.y * 2.0,
    );
    var out: VertexOutput;
    out.clip = vec4<f32>(ndc, 0.0, 1.0);
    out.uv_b = uv_from_pixel(in.pos_b, textureDimensions(t_target));
    out.uv_a = uv_from_pixel(in.pos_a, textureDimensions(t_neutral));
    out.uv_a2 = uv_from_pixel(in.pos_a2, textureDimensions(t_expression));
    out.mask = in.mask;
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

// Where m = 0: out = b, one texture read instead of three; what `fs_main` writes there. The
// renderer draws with it the parts of triangles outside the face mask (src/render/split.rs).
@fragment
fn fs_background(in: VertexOutput) -> @location(0) vec4<f32> {
    let b4 = sample_b(in);
    return target_colour(b4.rgb, b4.a);
}

@fragment
fn fs_main(in: VertexOutput) -> @location(0) vec4<f32> {
    let b4 = sample_b(in);
    let b = b4.rgb;
    // The face mask: m = clamp(1 − (1 − w) / feather, 0, 1) (plan::mask_weight).
    let m = clamp(1.0 - (1.0 - in.mask) / u.feather, 0.0, 1.0);
    // Outside the face mask R = 1 and out = b: skip the two sample reads where the hardware
    // branches (src/texture/cpu.rs does the same). Same result as the full expression with m = 0.
    if m <= 0.0 {
        return target_colour(b, b4.a);
    }
    let a4 = textureSampleLevel(t_neutral, s_linear, in.uv_a, 0.0);
    let a24 = textureSampleLevel(t_expression, s_linear, in.uv_a2, 0.0);
    let a = a4.rgb;
    let a2 = a24.rgb;
    // The skin gate h: each sample image's factor is baked in its alpha
    // (texture::mask::bake_skin_gate); h = the smaller, or 1 without a gate.
    var h = 1.0;
    if u.skin_luminance > 0.0 {
        h = min(a4.a, a24.a);
    }

    // R = clamp((a' + ε) / (a + ε), r_min, r_max), per channel.
    let eps = vec3<f32>(u.epsilon);
    var r = clamp((a2 + eps) / (a + eps), vec3<f32>(u.ratio_min), vec3<f32>(u.ratio_max));
    // R = mix(1, R, m·h), h the skin gate (texture::mask::skin_gate).
    r = vec3<f32>(1.0) + (r - vec3<f32>(1.0)) * (m * h);
    // out = b · ((R − 1)·φ + 1).
    let rgb = b * ((r - vec3<f32>(1.0)) * u.phi + vec3<f32>(1.0));
    return target_colour(rgb, b4.a);
}

// Inside the inner lips of a target whose mouth is closed (docs/design.md "Mouth interior"): the
// sample's own mouth, A′ unfiltered at Σλ·p_A′, times the skin gain g: out = g ⊙ a″, alpha of B.
// The renderer draws with it only the plan's interior triangles (src/plan/mouth.rs).
@fragment
fn fs_mouth(in: VertexOutput) -> @location(0) vec4<f32> {
    let b4 = sample_b(in);
    if u.phi < u.mouth_opens_at {
        return target_colour(b4.rgb, b4.a);
    }
    let a2 = textureSampleLevel(t_mouth, s_linear, in.uv_a2, 0.0).rgb;
    return target_colour(u.mouth_gain * a2, b4.a);
}

// Inside the inner lips of a target whose mouth is already open (or `warp`): its own mouth,
// out = b·((R − 1)·φ + 1) with R the uniform factor (1, or less where its teeth are brighter than
// its skin), so that φ = 0 is the photo.
@fragment
fn fs_own_mouth(in: VertexOutput) -> @location(0) vec4<f32> {
    let b4 = sample_b(in);
    let rgb = b4.rgb * ((u.mouth_gain - vec3<f32>(1.0)) * u.phi + vec3<f32>(1.0));
    return target_colour(rgb, b4.a);
}
