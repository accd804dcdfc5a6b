//! The face pipeline: GPU structs, uploads of one [`SynthesisPlan`], and drawing into any render
//! pass ([`FaceRenderer`]).

use bytemuck::{Pod, Zeroable};
use glam::Vec2;
use wgpu::util::DeviceExt as _;

use super::RenderError;
use super::split::{MaskCut, cut_along_mask_edge};
use crate::plan::SynthesisPlan;

/// Per-frame and per-plan constants of the shader.
///
/// Mirrors `FaceUniforms` in face.wgsl. 32 bytes: the four scalars fill the first 16-byte row,
/// `output_size` (8-byte aligned in WGSL) starts the second, and `feather` and a padding word
/// complete it, so no implicit padding exists on either side; a unit test checks the offsets
/// against naga's layout of the shader. (Whether the shader encodes sRGB is the pipeline
/// constant `ENCODE_SRGB`, not a uniform: see face.wgsl.)
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
pub struct FaceUniforms {
    /// Expression intensity φ in [0, 1]. First, so that [`FaceRenderer::set_phi`] writes 4 bytes
    /// at offset 0.
    pub phi: f32,
    /// ε of the ratio, linear light.
    pub epsilon: f32,
    /// Lower ratio clamp.
    pub ratio_min: f32,
    /// Upper ratio clamp.
    pub ratio_max: f32,
    /// Output size (W, H) in pixels: the frame of `pos0`/`pos1`.
    pub output_size: [f32; 2],
    /// Mask feather in (0, 1].
    pub feather: f32,
    /// Padding to 32 bytes.
    pub pad: u32,
}

/// One mesh vertex. Mirrors `VertexInput` in face.wgsl (locations 0–5).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
pub struct FaceVertex {
    /// S(0), output pixels.
    pub pos0: [f32; 2],
    /// S(1), output pixels.
    pub pos1: [f32; 2],
    /// Position in B, pixels.
    pub pos_b: [f32; 2],
    /// Position in G_σ*A, pixels.
    pub pos_a: [f32; 2],
    /// Position in G_σ*A', pixels.
    pub pos_a2: [f32; 2],
    /// Face-mask weight.
    pub mask: f32,
}

impl FaceVertex {
    const ATTRIBUTES: [wgpu::VertexAttribute; 6] = wgpu::vertex_attr_array![
        0 => Float32x2, 1 => Float32x2, 2 => Float32x2, 3 => Float32x2, 4 => Float32x2, 5 => Float32
    ];

    /// The vertex buffer layout of the pipeline.
    pub fn layout() -> wgpu::VertexBufferLayout<'static> {
        wgpu::VertexBufferLayout {
            array_stride: size_of::<FaceVertex>() as wgpu::BufferAddress,
            step_mode: wgpu::VertexStepMode::Vertex,
            attributes: &Self::ATTRIBUTES,
        }
    }
}

/// The WGSL source of the pipeline.
pub const FACE_WGSL: &str = include_str!("../../shaders/face.wgsl");

/// Whether the shader must apply the sRGB encoding for a colour target of this format: yes for
/// 8/10/16-bit *unorm* formats without the `Srgb` suffix (a window's `Bgra8Unorm` holds sRGB-encoded
/// values that the compositor shows as they are, and egui draws into it so), no for sRGB formats
/// (the hardware encodes on store) and float formats (linear by convention).
pub fn shader_encodes_srgb(format: wgpu::TextureFormat) -> bool {
    use wgpu::TextureFormat as F;
    matches!(format, F::Rgba8Unorm | F::Bgra8Unorm | F::Rgb10a2Unorm | F::Rgba16Unorm)
}

/// The vertices of a plan, checked for consistent lengths and indices.
pub fn plan_vertices(plan: &SynthesisPlan) -> Result<Vec<FaceVertex>, RenderError> {
    let n = plan.mesh.mask.len();
    let lengths = [
        ("pos0", plan.pos0.len()),
        ("pos1", plan.pos1.len()),
        ("target_pos", plan.target_pos.len()),
        ("sample_neutral_pos", plan.sample_neutral_pos.len()),
        ("sample_expression_pos", plan.sample_expression_pos.len()),
    ];
    if let Some(&(what, got)) = lengths.iter().find(|(_, len)| *len != n) {
        return Err(RenderError::PlanMismatch { what, got, expected: n });
    }
    if let Some((t, tri)) =
        plan.mesh.triangles.iter().enumerate().find(|(_, tri)| tri.iter().any(|&i| i as usize >= n))
    {
        return Err(RenderError::BadTriangle { triangle: t, indices: *tri, num_vertices: n });
    }
    // The mask decides which fragment shader draws a pixel (`split.rs`).
    if let Some((vertex, &value)) = plan.mesh.mask.iter().enumerate().find(|(_, w)| !w.is_finite())
    {
        return Err(RenderError::NotFinite {
            what: format!("mask weight of vertex {vertex}"),
            value,
        });
    }
    if !plan.texture.feather.is_finite() {
        let value = plan.texture.feather;
        return Err(RenderError::NotFinite { what: "mask feather".into(), value });
    }
    Ok((0..n)
        .map(|i| FaceVertex {
            pos0: plan.pos0[i].to_array(),
            pos1: plan.pos1[i].to_array(),
            pos_b: plan.target_pos[i].to_array(),
            pos_a: plan.sample_neutral_pos[i].to_array(),
            pos_a2: plan.sample_expression_pos[i].to_array(),
            mask: plan.mesh.mask[i],
        })
        .collect())
}

/// The pipeline and the uploaded data of one plan: draws the face into a render pass whose
/// viewport is the output image (the whole target offscreen, the callback rectangle in egui).
///
/// Shaped for egui-wgpu's `CallbackTrait`: create it once with the window's target format and keep
/// it in the callback resources; `prepare` maps to [`FaceRenderer::prepare`] (one uniform write when
/// φ changed) and `paint` to [`FaceRenderer::paint`]. With a non-sRGB window format
/// (`Bgra8Unorm`) the shader encodes sRGB itself (see [`shader_encodes_srgb`]), so the picture is
/// the same as offscreen.
///
/// The pass draws only the triangles; pixels that no triangle covers keep what the target held
/// (offscreen that is B, copied in first). Plans from [`crate::mesh::FaceMesh::build`] cover the
/// whole image through their border anchors.
///
/// The triangles that change the picture are cut along the edge of the face mask (`split.rs`):
/// the pieces inside it are drawn by `fs_main`, those outside, where out = b, by the cheaper
/// `fs_background`, as are the triangles that show B unchanged.
#[derive(Debug)]
pub struct FaceRenderer {
    /// `fs_main`, for the pieces inside the face mask.
    face_pipeline: wgpu::RenderPipeline,
    /// `fs_background`, for everything else.
    background_pipeline: wgpu::RenderPipeline,
    bind_group: wgpu::BindGroup,
    uniform_buffer: wgpu::Buffer,
    vertex_buffer: wgpu::Buffer,
    index_buffer: wgpu::Buffer,
    /// Indices: the pieces inside the mask `..num_inside`, the changing pieces outside it
    /// `..num_changing`, then the triangles that show B unchanged `..num_indices`.
    num_inside: u32,
    num_changing: u32,
    num_indices: u32,
    /// Bounds (min, max) of every vertex of a changing triangle at φ = 0 and at φ = 1, output
    /// pixels; `None` when no triangle changes.
    changing_bounds: Option<(Vec2, Vec2)>,
    uniforms: FaceUniforms,
    target_texture: wgpu::Texture,
    format: wgpu::TextureFormat,
}

/// A render pipeline of face.wgsl for colour targets of `format`, with fragment entry point
/// `fragment`.
fn face_pipeline(
    device: &wgpu::Device,
    shader: &wgpu::ShaderModule,
    layout: &wgpu::PipelineLayout,
    format: wgpu::TextureFormat,
    fragment: &'static str,
) -> wgpu::RenderPipeline {
    let encode = [("ENCODE_SRGB", if shader_encodes_srgb(format) { 1.0 } else { 0.0 })];
    device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some(fragment),
        layout: Some(layout),
        vertex: wgpu::VertexState {
            module: shader,
            entry_point: Some("vs_main"),
            compilation_options: Default::default(),
            buffers: &[Some(FaceVertex::layout())],
        },
        primitive: wgpu::PrimitiveState {
            topology: wgpu::PrimitiveTopology::TriangleList,
            // Triangles of either winding are drawn, as the CPU reference draws them; folds
            // are the mesh's to detect (`FaceMesh::check`), not the rasterizer's to hide.
            cull_mode: None,
            ..Default::default()
        },
        depth_stencil: None,
        multisample: wgpu::MultisampleState::default(),
        fragment: Some(wgpu::FragmentState {
            module: shader,
            entry_point: Some(fragment),
            compilation_options: wgpu::PipelineCompilationOptions {
                constants: &encode,
                ..Default::default()
            },
            targets: &[Some(wgpu::ColorTargetState {
                format,
                blend: None,
                write_mask: wgpu::ColorWrites::ALL,
            })],
        }),
        multiview_mask: None,
        cache: None,
    })
}

impl FaceRenderer {
    /// Uploads the plan's three textures, vertices (with those of the cut along the mask's edge)
    /// and indices once, and builds the two pipelines for colour targets of `format`. φ starts
    /// at 0.
    pub fn new(
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        plan: &SynthesisPlan,
        format: wgpu::TextureFormat,
    ) -> Result<FaceRenderer, RenderError> {
        let mut vertices = plan_vertices(plan)?;
        let max = device.limits().max_texture_dimension_2d;
        for (what, image) in [
            ("target", &plan.target),
            ("sample neutral", &plan.sample_neutral),
            ("sample expression", &plan.sample_expression),
        ] {
            let (width, height) = image.dimensions();
            if width == 0 || height == 0 || width > max || height > max {
                return Err(RenderError::TextureSize { what, width, height, max });
            }
        }

        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let upload = |label: &'static str, image: &image::RgbaImage, extra: wgpu::TextureUsages| {
            let (width, height) = image.dimensions();
            device.create_texture_with_data(
                queue,
                &wgpu::TextureDescriptor {
                    label: Some(label),
                    size: wgpu::Extent3d { width, height, depth_or_array_layers: 1 },
                    mip_level_count: 1,
                    sample_count: 1,
                    dimension: wgpu::TextureDimension::D2,
                    // sRGB: the sampler decodes to linear light before filtering (docs/design.md
                    // "Colour"), as `texture::sample::sample_linear` does.
                    format: wgpu::TextureFormat::Rgba8UnormSrgb,
                    usage: wgpu::TextureUsages::TEXTURE_BINDING | extra,
                    view_formats: &[],
                },
                wgpu::util::TextureDataOrder::LayerMajor,
                image.as_raw(),
            )
        };
        // B is also the background of offscreen frames (copied into the target first).
        let target_texture = upload("face target B", &plan.target, wgpu::TextureUsages::COPY_SRC);
        let neutral =
            upload("face sample neutral A", &plan.sample_neutral, wgpu::TextureUsages::empty());
        let expression = upload(
            "face sample expression A'",
            &plan.sample_expression,
            wgpu::TextureUsages::empty(),
        );
        let view = |t: &wgpu::Texture| t.create_view(&wgpu::TextureViewDescriptor::default());
        let sampler = device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("face linear clamp sampler"),
            address_mode_u: wgpu::AddressMode::ClampToEdge,
            address_mode_v: wgpu::AddressMode::ClampToEdge,
            address_mode_w: wgpu::AddressMode::ClampToEdge,
            mag_filter: wgpu::FilterMode::Linear,
            min_filter: wgpu::FilterMode::Linear,
            mipmap_filter: wgpu::MipmapFilterMode::Nearest,
            ..Default::default()
        });

        let (width, height) = plan.size();
        let t = &plan.texture;
        let uniforms = FaceUniforms {
            phi: 0.0,
            epsilon: t.epsilon,
            ratio_min: t.ratio_min,
            ratio_max: t.ratio_max,
            output_size: [width as f32, height as f32],
            feather: t.feather,
            pad: 0,
        };
        let uniform_buffer = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("face uniforms"),
            contents: bytemuck::bytes_of(&uniforms),
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        });
        // Triangles that change the picture first, then those that show B unchanged (every
        // vertex a fixed anchor outside the mask: the photo around the face), so that a pass
        // over a copy of B can draw only the first part ([`FaceRenderer::paint_over_target`]).
        let unchanged = |t: &[u32; 3]| {
            t.iter().all(|&i| {
                let i = i as usize;
                plan.mesh.mask[i] == 0.0
                    && plan.pos0[i] == plan.target_pos[i]
                    && plan.pos1[i] == plan.target_pos[i]
            })
        };
        let (moving, still): (Vec<[u32; 3]>, Vec<[u32; 3]>) =
            plan.mesh.triangles.iter().partition(|t| !unchanged(t));
        // S(φ) lerps S(0)→S(1), so a triangle stays inside the box of its vertices at φ = 0, 1.
        let changing_bounds = moving
            .iter()
            .flatten()
            .flat_map(|&i| [plan.pos0[i as usize], plan.pos1[i as usize]])
            .fold(None, |b: Option<(Vec2, Vec2)>, p| {
                Some(b.map_or((p, p), |(lo, hi)| (lo.min(p), hi.max(p))))
            });
        // m > 0 exactly where w > 1 − feather. A feather ≤ 0 has no such edge: nothing is cut,
        // `fs_main` draws every changing triangle as it would without the cut.
        let mut cut = if t.feather > 0.0 {
            cut_along_mask_edge(&vertices, &moving, 1.0 - t.feather)
        } else {
            MaskCut { inside: moving, ..Default::default() }
        };
        let num_inside = 3 * cut.inside.len() as u32;
        let num_changing = num_inside + 3 * cut.outside.len() as u32;
        vertices.append(&mut cut.vertices);
        let indices: Vec<u32> =
            cut.inside.iter().chain(&cut.outside).chain(&still).flatten().copied().collect();
        let vertex_buffer = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("face vertices"),
            contents: bytemuck::cast_slice(&vertices),
            usage: wgpu::BufferUsages::VERTEX,
        });
        let index_buffer = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("face indices"),
            contents: bytemuck::cast_slice(&indices),
            usage: wgpu::BufferUsages::INDEX,
        });

        let texture_entry = |binding| wgpu::BindGroupLayoutEntry {
            binding,
            // The vertex stage reads the sizes (textureDimensions) for the uv conversion.
            visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
            ty: wgpu::BindingType::Texture {
                sample_type: wgpu::TextureSampleType::Float { filterable: true },
                view_dimension: wgpu::TextureViewDimension::D2,
                multisampled: false,
            },
            count: None,
        };
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("face bind group layout"),
            entries: &[
                wgpu::BindGroupLayoutEntry {
                    binding: 0,
                    visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
                    ty: wgpu::BindingType::Buffer {
                        ty: wgpu::BufferBindingType::Uniform,
                        has_dynamic_offset: false,
                        min_binding_size: wgpu::BufferSize::new(size_of::<FaceUniforms>() as u64),
                    },
                    count: None,
                },
                texture_entry(1),
                texture_entry(2),
                texture_entry(3),
                wgpu::BindGroupLayoutEntry {
                    binding: 4,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Filtering),
                    count: None,
                },
            ],
        });
        let (target_view, neutral_view, expression_view) =
            (view(&target_texture), view(&neutral), view(&expression));
        let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("face bind group"),
            layout: &layout,
            entries: &[
                wgpu::BindGroupEntry { binding: 0, resource: uniform_buffer.as_entire_binding() },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: wgpu::BindingResource::TextureView(&target_view),
                },
                wgpu::BindGroupEntry {
                    binding: 2,
                    resource: wgpu::BindingResource::TextureView(&neutral_view),
                },
                wgpu::BindGroupEntry {
                    binding: 3,
                    resource: wgpu::BindingResource::TextureView(&expression_view),
                },
                wgpu::BindGroupEntry {
                    binding: 4,
                    resource: wgpu::BindingResource::Sampler(&sampler),
                },
            ],
        });

        let shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("face.wgsl"),
            source: wgpu::ShaderSource::Wgsl(FACE_WGSL.into()),
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("face pipeline layout"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let pipeline =
            |fragment| face_pipeline(device, &shader, &pipeline_layout, format, fragment);
        let (face_pipeline, background_pipeline) = (pipeline("fs_main"), pipeline("fs_background"));
        if let Some(error) = pollster::block_on(scope.pop()) {
            return Err(RenderError::Wgpu(error));
        }

        Ok(FaceRenderer {
            face_pipeline,
            background_pipeline,
            bind_group,
            uniform_buffer,
            vertex_buffer,
            index_buffer,
            num_inside,
            num_changing,
            num_indices: indices.len() as u32,
            changing_bounds,
            uniforms,
            target_texture,
            format,
        })
    }

    /// Sets φ: one 4-byte write of the uniform buffer, nothing else is uploaded.
    pub fn set_phi(&mut self, queue: &wgpu::Queue, phi: f32) {
        self.uniforms.phi = phi;
        queue.write_buffer(&self.uniform_buffer, 0, bytemuck::bytes_of(&phi));
    }

    /// The egui `CallbackTrait::prepare` step: [`FaceRenderer::set_phi`] if φ changed.
    pub fn prepare(&mut self, queue: &wgpu::Queue, phi: f32) {
        if phi.to_bits() != self.uniforms.phi.to_bits() {
            self.set_phi(queue, phi);
        }
    }

    /// Records the draw into `pass` (whose colour target has this renderer's format): every
    /// triangle.
    pub fn paint(&self, pass: &mut wgpu::RenderPass<'_>) {
        self.draw(pass, self.num_indices);
    }

    /// Records only the triangles whose pixels differ from B, for a target that already holds B
    /// (the offscreen frame): the photo around the face is not drawn again. At 1024² that is
    /// most of the frame's fragment work on a software rasterizer.
    pub fn paint_over_target(&self, pass: &mut wgpu::RenderPass<'_>) {
        self.draw(pass, self.num_changing);
    }

    /// Records a pass that draws the changing triangles ([`FaceRenderer::paint_over_target`])
    /// over `view`, a target of this renderer's format that holds B: the offscreen frame, the
    /// viewer's face texture.
    pub fn draw_over(&self, encoder: &mut wgpu::CommandEncoder, view: &wgpu::TextureView) {
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("face pass"),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view,
                depth_slice: None,
                resolve_target: None,
                ops: wgpu::Operations { load: wgpu::LoadOp::Load, store: wgpu::StoreOp::Store },
            })],
            depth_stencil_attachment: None,
            timestamp_writes: None,
            occlusion_query_set: None,
            multiview_mask: None,
        });
        self.paint_over_target(&mut pass);
    }

    /// The pieces inside the mask with `fs_main`, then indices `num_inside..end` with
    /// `fs_background`.
    fn draw(&self, pass: &mut wgpu::RenderPass<'_>, end: u32) {
        pass.set_bind_group(0, &self.bind_group, &[]);
        pass.set_vertex_buffer(0, self.vertex_buffer.slice(..));
        pass.set_index_buffer(self.index_buffer.slice(..), wgpu::IndexFormat::Uint32);
        for (pipeline, range) in [
            (&self.face_pipeline, 0..self.num_inside),
            (&self.background_pipeline, self.num_inside..end),
        ] {
            if !range.is_empty() {
                pass.set_pipeline(pipeline);
                pass.draw_indexed(range, 0, 0..1);
            }
        }
    }

    /// Bounds (min, max) of every pixel that a changing triangle can cover at any φ ∈ [0, 1], in
    /// output pixels (the box of their vertices at φ = 0 and φ = 1). `None` when no triangle
    /// changes the picture.
    pub fn changing_bounds(&self) -> Option<(Vec2, Vec2)> {
        self.changing_bounds
    }

    /// φ as last set.
    pub fn phi(&self) -> f32 {
        self.uniforms.phi
    }

    /// The uniforms as last written.
    pub fn uniforms(&self) -> &FaceUniforms {
        &self.uniforms
    }

    /// The colour target format the pipeline was built for.
    pub fn format(&self) -> wgpu::TextureFormat {
        self.format
    }

    /// Whether the shader encodes sRGB itself for this format ([`shader_encodes_srgb`]).
    pub fn encodes_srgb(&self) -> bool {
        shader_encodes_srgb(self.format)
    }

    /// The uploaded target image B (`Rgba8UnormSrgb`, `COPY_SRC`).
    pub fn target_texture(&self) -> &wgpu::Texture {
        &self.target_texture
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use wgpu::naga;

    #[test]
    fn uniforms_are_padded_to_16_bytes() {
        assert_eq!(size_of::<FaceUniforms>() % 16, 0);
        assert_eq!(size_of::<FaceUniforms>(), 32);
        assert_eq!(std::mem::offset_of!(FaceUniforms, phi), 0);
    }

    /// The Rust struct and the WGSL struct agree member by member, as naga lays the latter out.
    #[test]
    fn uniforms_mirror_the_wgsl_layout() {
        let module = naga::front::wgsl::parse_str(FACE_WGSL).expect("face.wgsl parses");
        let (_, ty) = module
            .types
            .iter()
            .find(|(_, t)| t.name.as_deref() == Some("FaceUniforms"))
            .expect("FaceUniforms in face.wgsl");
        let naga::TypeInner::Struct { members, span } = &ty.inner else {
            panic!("FaceUniforms is not a struct")
        };
        assert_eq!(*span as usize, size_of::<FaceUniforms>());
        let offsets: Vec<(String, u32)> =
            members.iter().map(|m| (m.name.clone().unwrap_or_default(), m.offset)).collect();
        let expected = [
            ("phi", std::mem::offset_of!(FaceUniforms, phi)),
            ("epsilon", std::mem::offset_of!(FaceUniforms, epsilon)),
            ("ratio_min", std::mem::offset_of!(FaceUniforms, ratio_min)),
            ("ratio_max", std::mem::offset_of!(FaceUniforms, ratio_max)),
            ("output_size", std::mem::offset_of!(FaceUniforms, output_size)),
            ("feather", std::mem::offset_of!(FaceUniforms, feather)),
            ("pad", std::mem::offset_of!(FaceUniforms, pad)),
        ];
        let expected: Vec<(String, u32)> =
            expected.iter().map(|&(n, o)| (n.to_string(), o as u32)).collect();
        assert_eq!(offsets, expected);
    }

    #[test]
    fn vertex_layout_matches_the_struct() {
        assert_eq!(size_of::<FaceVertex>(), 44);
        let attrs = FaceVertex::ATTRIBUTES;
        assert_eq!(attrs[4].offset as usize, std::mem::offset_of!(FaceVertex, pos_a2));
        assert_eq!(attrs[5].offset as usize, std::mem::offset_of!(FaceVertex, mask));
    }

    #[test]
    fn window_formats_get_the_encoding_in_the_shader() {
        assert!(shader_encodes_srgb(wgpu::TextureFormat::Bgra8Unorm));
        assert!(!shader_encodes_srgb(wgpu::TextureFormat::Bgra8UnormSrgb));
        assert!(!shader_encodes_srgb(wgpu::TextureFormat::Rgba8UnormSrgb));
        assert!(!shader_encodes_srgb(wgpu::TextureFormat::Rgba16Float));
    }
}
