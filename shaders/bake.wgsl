// The ratio baked into the target's frame (docs/design.md "Rendering"): R′ = 1 + m·h·(R − 1) at
// each texel centre of B over the face, stored as an 8-bit log code. `src/render/ratio.rs` is the
// reference (`bake`, `RatioCode`): the same expressions, in the same order.
//
// Drawn once per part of a plan, with the vertices at their positions in B (minus the baked
// frame's origin) and their positions in G_σ*A and G_σ*A′: the barycentric correspondence that
// face.wgsl used to evaluate per frame, evaluated once.

// Mirrors `BakeUniforms` in src/render/pipeline.rs (32 bytes).
struct BakeUniforms {
    // ε of the ratio, linear light.
    epsilon: f32,
    // Ratio clamp.
    ratio_min: f32,
    ratio_max: f32,
    // Mask feather in (0, 1].
    feather: f32,
    // The sample's skin luminance for the skin gate; 0: no gate.
    skin_luminance: f32,
    // Codes per unit of ln R′ (RatioCode::per_ln).
    per_ln: f32,
    // The baked frame's size in texels.
    size: vec2<f32>,
}

@group(0) @binding(0) var<uniform> u: BakeUniforms;
@group(0) @binding(1) var t_neutral: texture_2d<f32>;
@group(0) @binding(2) var t_expression: texture_2d<f32>;
@group(0) @binding(3) var s_linear: sampler;

struct VertexInput {
    // Position in the baked frame: B's pixels minus its origin.
    @location(0) pos: vec2<f32>,
    // Positions in A and A′, pixels of each image.
    @location(1) pos_a: vec2<f32>,
    @location(2) pos_a2: vec2<f32>,
    // Face-mask weight of the vertex.
    @location(3) mask: f32,
}

struct VertexOutput {
    @builtin(position) clip: vec4<f32>,
    @location(0) @interpolate(linear) uv_a: vec2<f32>,
    @location(1) @interpolate(linear) uv_a2: vec2<f32>,
    @location(2) @interpolate(linear) mask: f32,
}

fn uv_from_pixel(p: vec2<f32>, size: vec2<u32>) -> vec2<f32> {
    return (p + vec2<f32>(0.5)) / vec2<f32>(size);
}

@vertex
fn vs_bake(in: VertexInput) -> VertexOutput {
    let ndc = vec2<f32>(
        (in.pos.x + 0.5) / u.size.x * 2.0 - 1.0,
        1.0 - (in.pos.y + 0.5) / u.size.y * 2.0,
    );
    var out: VertexOutput;
    out.clip = vec4<f32>(ndc, 0.0, 1.0);
    out.uv_a = uv_from_pixel(in.pos_a, textureDimensions(t_neutral));
    out.uv_a2 = uv_from_pixel(in.pos_a2, textureDimensions(t_expression));
    out.mask = in.mask;
    return out;
}

@fragment
fn fs_bake(in: VertexOutput) -> @location(0) vec4<f32> {
    let a4 = textureSampleLevel(t_neutral, s_linear, in.uv_a, 0.0);
    let a24 = textureSampleLevel(t_expression, s_linear, in.uv_a2, 0.0);
    // The face mask: m = clamp(1 − (1 − w) / feather, 0, 1) (texture::mask::mask_weight).
    let m = clamp(1.0 - (1.0 - in.mask) / u.feather, 0.0, 1.0);
    // The skin gate h: each sample image's factor is baked in its alpha
    // (texture::mask::bake_skin_gate); h = the smaller, or 1 without a gate.
    var h = 1.0;
    if u.skin_luminance > 0.0 {
        h = min(a4.a, a24.a);
    }
    // R = clamp((a' + ε) / (a + ε), r_min, r_max), per channel; R′ = mix(1, R, m·h).
    let eps = vec3<f32>(u.epsilon);
    let r = clamp((a24.rgb + eps) / (a4.rgb + eps), vec3<f32>(u.ratio_min), vec3<f32>(u.ratio_max));
    let r2 = vec3<f32>(1.0) + (r - vec3<f32>(1.0)) * (m * h);
    // The code 128 + 127·ln R′ / L, rounded by the store into `Rgba8Unorm`.
    let code = clamp(vec3<f32>(128.0) + log(r2) * u.per_ln, vec3<f32>(1.0), vec3<f32>(255.0));
    return vec4<f32>(code / 255.0, 1.0);
}
