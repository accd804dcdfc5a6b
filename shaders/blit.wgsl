// The viewer's face display (and its cached controls): a texture stretched over the viewport
// (egui-wgpu sets the viewport to the paint callback's rectangle), read through the bound sampler
// (bilinear for a face, nearest for the controls), written as it is. No blending and no
// branches: on a software rasterizer every fragment pays for both sides of a branch, and the
// face is most of the window's pixels.

@group(0) @binding(0) var t_face: texture_2d<f32>;
@group(0) @binding(1) var s_face: sampler;

struct VertexOutput {
    @builtin(position) position: vec4<f32>,
    @location(0) uv: vec2<f32>,
}

// Two triangles covering clip space, from the vertex index alone (no vertex buffer).
@vertex
fn vs_main(@builtin(vertex_index) i: u32) -> VertexOutput {
    var corners = array<vec2<f32>, 6>(
        vec2<f32>(0.0, 0.0), vec2<f32>(1.0, 0.0), vec2<f32>(0.0, 1.0),
        vec2<f32>(0.0, 1.0), vec2<f32>(1.0, 0.0), vec2<f32>(1.0, 1.0),
    );
    let uv = corners[i];
    var out: VertexOutput;
    out.position = vec4<f32>(uv.x * 2.0 - 1.0, 1.0 - uv.y * 2.0, 0.0, 1.0);
    out.uv = uv;
    return out;
}

@fragment
fn fs_main(in: VertexOutput) -> @location(0) vec4<f32> {
    return textureSampleLevel(t_face, s_face, in.uv, 0.0);
}
