//! The face pipeline: the GPU structs of face.wgsl, and [`FacePipeline`], what every face drawn
//! on one device in one colour format shares.

use std::cell::Cell;

use bytemuck::{Pod, Zeroable};

use super::{FaceDrawData, FaceTarget, RenderError};

/// Per-frame and per-plan constants of the shader.
///
/// Mirrors `FaceUniforms` in face.wgsl. 48 bytes: the four scalars fill the first 16-byte row,
/// `output_size` (8-byte aligned in WGSL) starts the second, and `feather` and a padding word
/// complete it; `mouth_gain` (a vec3, 16-byte aligned) and a padding word fill the third, so no
/// implicit padding exists on either side; a unit test checks the offsets
/// against naga's layout of the shader. (Whether the shader encodes sRGB is the pipeline
/// constant `ENCODE_SRGB`, not a uniform: see face.wgsl.)
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
pub struct FaceUniforms {
    /// Expression intensity φ in [0, 1]. First, so that [`FaceDrawData::set_phi`] writes 4 bytes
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
    /// Below this φ the sample's mouth interior shows b (`MouthInterior::opens_at`); the 16-byte
    /// row of `mouth_gain` starts after it.
    pub mouth_opens_at: f32,
    /// The mouth interior's factor per channel: the sample's mouth gain (`fs_mouth`) or R at
    /// φ = 1 of the target's own (`fs_own_mouth`); 1 where the plan has no interior rule.
    pub mouth_gain: [f32; 3],
    /// The sample's skin luminance for the skin gate (`TextureOptions::skin_luminance`); 0: none.
    pub skin_luminance: f32,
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

/// The face pipeline of one device for colour targets of one format: face.wgsl compiled into
/// `fs_main` (the pieces inside the face mask) and `fs_background` (the changing pieces outside
/// it, where out = b), the bind group layout every [`FaceDrawData`] is bound with, and the
/// sampler.
///
/// Built once per device and format ([`super::GpuContext::face_pipeline`] keeps them) and
/// shared by every face drawn there, as re_renderer's renderers are shared by their draw data:
/// compiling WGSL and two pipelines is most of what showing a new plan cost on a software
/// rasterizer, and the demo's six faces paid it six times. The wgpu handles are
/// reference-counted, so a clone is cheap and draws with the same pipelines. The shader module
/// and the pipeline layout are not kept: the pipelines hold what they need of them.
#[derive(Clone, Debug)]
pub struct FacePipeline {
    /// `fs_main`, for the pieces inside the face mask.
    face: wgpu::RenderPipeline,
    /// `fs_background`, for the changing pieces outside it.
    background: wgpu::RenderPipeline,
    /// `fs_mouth`: the sample's mouth inside the inner lips.
    mouth: wgpu::RenderPipeline,
    /// `fs_own_mouth`: the target's own mouth inside the inner lips.
    own_mouth: wgpu::RenderPipeline,
    bind_group_layout: wgpu::BindGroupLayout,
    sampler: wgpu::Sampler,
    format: wgpu::TextureFormat,
}

thread_local! {
    /// [`FacePipeline`]s built on this thread, for tests that check that faces share them
    /// ([`super::testing::face_pipelines_built`]). Per thread, so that tests running in
    /// parallel do not count each other's.
    static PIPELINES_BUILT: Cell<u64> = const { Cell::new(0) };
}

/// [`FacePipeline`]s built so far on the calling thread.
pub(super) fn pipelines_built() -> u64 {
    PIPELINES_BUILT.with(Cell::get)
}

impl FacePipeline {
    /// Compiles face.wgsl and builds both pipelines for colour targets of `format` (the shader
    /// encodes sRGB itself where `format` does not, [`shader_encodes_srgb`]).
    pub fn new(
        device: &wgpu::Device,
        format: wgpu::TextureFormat,
    ) -> Result<FacePipeline, RenderError> {
        PIPELINES_BUILT.with(|n| n.set(n.get() + 1));
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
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
        let bind_group_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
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
                texture_entry(5),
                wgpu::BindGroupLayoutEntry {
                    binding: 4,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Filtering),
                    count: None,
                },
            ],
        });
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
        let shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("face.wgsl"),
            source: wgpu::ShaderSource::Wgsl(FACE_WGSL.into()),
        });
        let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("face pipeline layout"),
            bind_group_layouts: &[Some(&bind_group_layout)],
            immediate_size: 0,
        });
        let pipeline = |fragment| render_pipeline(device, &shader, &layout, format, fragment);
        let (face, background) = (pipeline("fs_main"), pipeline("fs_background"));
        let (mouth, own_mouth) = (pipeline("fs_mouth"), pipeline("fs_own_mouth"));
        if let Some(error) = pollster::block_on(scope.pop()) {
            return Err(RenderError::Wgpu(error));
        }
        Ok(FacePipeline { face, background, mouth, own_mouth, bind_group_layout, sampler, format })
    }

    /// Records a pass that draws the changing triangles of `face` over `target`, which holds B
    /// elsewhere (the offscreen frame, the viewer's face texture): the photo around the face is
    /// not drawn again. At 1024² that is most of a frame's fragment work on a software
    /// rasterizer.
    pub fn draw_over(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        face: &FaceDrawData,
        target: &FaceTarget,
    ) {
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("face pass"),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view: target.view(),
                depth_slice: None,
                resolve_target: None,
                ops: wgpu::Operations { load: wgpu::LoadOp::Load, store: wgpu::StoreOp::Store },
            })],
            depth_stencil_attachment: None,
            timestamp_writes: None,
            occlusion_query_set: None,
            multiview_mask: None,
        });
        self.draw(&mut pass, face);
    }

    /// Records the pieces inside the mask with `fs_main`, then the changing pieces outside it
    /// with `fs_background`, into a pass whose colour target has this pipeline's format.
    fn draw(&self, pass: &mut wgpu::RenderPass<'_>, face: &FaceDrawData) {
        let (inside, mouth, outside) = face.index_ranges();
        if inside.is_empty() && mouth.is_empty() && outside.is_empty() {
            // Nothing changes the picture; the index buffer is empty, and wgpu binds no empty
            // buffer slice.
            return;
        }
        pass.set_bind_group(0, face.bind_group(), &[]);
        pass.set_vertex_buffer(0, face.vertex_buffer().slice(..));
        pass.set_index_buffer(face.index_buffer().slice(..), wgpu::IndexFormat::Uint32);
        let mouth_pipeline = if face.own_mouth() { &self.own_mouth } else { &self.mouth };
        for (pipeline, range) in
            [(&self.face, inside), (mouth_pipeline, mouth), (&self.background, outside)]
        {
            if !range.is_empty() {
                pass.set_pipeline(pipeline);
                pass.draw_indexed(range, 0, 0..1);
            }
        }
    }

    /// The layout of the bind group of every face drawn with this pipeline.
    pub(super) fn bind_group_layout(&self) -> &wgpu::BindGroupLayout {
        &self.bind_group_layout
    }

    /// The sampler of B, G_σ*A and G_σ*A' (linear, clamped to the edge).
    pub(super) fn sampler(&self) -> &wgpu::Sampler {
        &self.sampler
    }

    /// The colour target format the pipelines were built for.
    pub fn format(&self) -> wgpu::TextureFormat {
        self.format
    }

    /// Whether the shader encodes sRGB itself for this format ([`shader_encodes_srgb`]).
    pub fn encodes_srgb(&self) -> bool {
        shader_encodes_srgb(self.format)
    }
}

/// A render pipeline of face.wgsl for colour targets of `format`, with fragment entry point
/// `fragment`.
fn render_pipeline(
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

#[cfg(test)]
mod tests {
    use super::*;
    use wgpu::naga;

    #[test]
    fn uniforms_are_padded_to_16_bytes() {
        assert_eq!(size_of::<FaceUniforms>() % 16, 0);
        assert_eq!(size_of::<FaceUniforms>(), 48);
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
            ("mouth_opens_at", std::mem::offset_of!(FaceUniforms, mouth_opens_at)),
            ("mouth_gain", std::mem::offset_of!(FaceUniforms, mouth_gain)),
            ("skin_luminance", std::mem::offset_of!(FaceUniforms, skin_luminance)),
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
