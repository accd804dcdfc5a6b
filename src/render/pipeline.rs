//! The face pipeline: the GPU structs of face.wgsl, and [`FacePipeline`], what every face drawn
//! on one device in one colour format shares.

use std::sync::{Arc, Mutex};

use bytemuck::{Pod, Zeroable};

use super::{FaceCanvas, FaceDrawData, RenderError};
use crate::plan::MAX_PARTS;

/// Per-frame and per-plan constants of face.wgsl.
///
/// Mirrors `FaceUniforms` in face.wgsl, 288 bytes: the weights fill two 16-byte rows, the three
/// vec2s and two scalars the next two, `mouth_gain` (a vec3, 16-byte aligned) and `mouth_phi`
/// the fifth, `mouth_opens_at`, `lips_set` and padding the sixth, then the inner lips' outline
/// (four rows) and its texture coordinates (eight), so no implicit padding exists on either
/// side; a unit test checks the offsets against naga's layout of the shader. (Whether the shader
/// encodes sRGB, and how many parts `fs_main` multiplies, are the pipeline constants
/// `ENCODE_SRGB` and `PARTS`, not uniforms: see face.wgsl.)
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
pub struct FaceUniforms {
    /// φ_e of each part of the mix in [0, 1], four to a row; 0 past the parts.
    pub weights: [[f32; 4]; 2],
    /// Output size (W, H) in pixels: the frame of `pos0`.
    pub output_size: [f32; 2],
    /// B's pixel of the baked ratio's texel (0, 0) ([`super::ratio::RatioFrame`]).
    pub ratio_origin: [f32; 2],
    /// The baked ratio's size in texels.
    pub ratio_size: [f32; 2],
    /// R′ = exp2((code − 128)·step) ([`super::ratio::RatioCode::log2_step`]).
    pub ratio_log2_step: f32,
    /// Padding to the 16-byte row (the number of parts is the pipeline constant `PARTS`).
    pub pad_parts: f32,
    /// The mouth interior's factor per channel: the dominant part's mouth gain (`fs_mouth`) or R
    /// at φ = 1 of the target's own (`fs_own_mouth`); 1 where the plan has no interior rule.
    pub mouth_gain: [f32; 3],
    /// The dominant part's φ, the mouth interior's intensity.
    pub mouth_phi: f32,
    /// Below this `mouth_phi` the sample's mouth interior shows b (`MouthInterior::opens_at`).
    pub mouth_opens_at: f32,
    /// 1 where `lips` and `lips_uv` are set (a face with a mouth interior), else 0.
    pub lips_set: f32,
    /// Padding to the 16-byte row.
    pub pad: [f32; 2],
    /// The inner lips' outline (the mesh's vertices 60–67) at this frame's intensities, output
    /// pixels, two points to a row.
    pub lips: [[f32; 4]; 4],
    /// Each outline point's texture coordinates in B and in the baked ratio.
    pub lips_uv: [[f32; 4]; 8],
}

impl FaceUniforms {
    /// The weights as the shader's rows: `weights[e]` in row e / 4, lane e % 4; 0 elsewhere.
    pub fn set_weights(&mut self, weights: &[f32]) {
        self.weights = [[0.0; 4]; 2];
        for (e, &w) in weights.iter().take(MAX_PARTS).enumerate() {
            self.weights[e / 4][e % 4] = w;
        }
    }
}

/// One mesh vertex. Mirrors `VertexInput` in face.wgsl (locations 0–9; 10 is [`MouthVertex`]).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
pub struct FaceVertex {
    /// S(0), output pixels.
    pub pos0: [f32; 2],
    /// Position in B, pixels.
    pub pos_b: [f32; 2],
    /// Face-mask weight: the largest of the parts' (it decides the mask's cut only; each
    /// part's own is baked into its ratio).
    pub mask: f32,
    /// S_e(1) − S(0) of each part, output pixels; 0 past the parts.
    pub moves: [[f32; 2]; MAX_PARTS],
}

impl FaceVertex {
    const ATTRIBUTES: [wgpu::VertexAttribute; 10] = wgpu::vertex_attr_array![
        0 => Float32x2, 1 => Float32x2, 2 => Float32, 3 => Float32x2, 4 => Float32x2,
        5 => Float32x2, 6 => Float32x2, 7 => Float32x2, 8 => Float32x2, 9 => Float32x2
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

/// The second vertex buffer of face.wgsl: a vertex's position in the dominant part's A′,
/// pixels (location 10), which the mouth interior reads.
#[derive(Clone, Copy, Debug)]
pub struct MouthVertex;

impl MouthVertex {
    const ATTRIBUTES: [wgpu::VertexAttribute; 1] = wgpu::vertex_attr_array![10 => Float32x2];

    /// The layout of the second vertex buffer.
    pub fn layout() -> wgpu::VertexBufferLayout<'static> {
        wgpu::VertexBufferLayout {
            array_stride: 8,
            step_mode: wgpu::VertexStepMode::Vertex,
            attributes: &Self::ATTRIBUTES,
        }
    }
}

/// Constants of bake.wgsl for one part. Mirrors `BakeUniforms` there (32 bytes).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
pub struct BakeUniforms {
    /// ε of the ratio, linear light.
    pub epsilon: f32,
    /// Lower ratio clamp.
    pub ratio_min: f32,
    /// Upper ratio clamp.
    pub ratio_max: f32,
    /// Mask feather in (0, 1].
    pub feather: f32,
    /// The sample's skin luminance for the skin gate; 0: none.
    pub skin_luminance: f32,
    /// Codes per unit of ln R′ ([`super::ratio::RatioCode::per_ln`]).
    pub per_ln: f32,
    /// The baked frame's size in texels.
    pub size: [f32; 2],
}

/// One vertex of the bake. Mirrors `VertexInput` in bake.wgsl.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
pub struct BakeVertex {
    /// Position in the baked frame (B's pixels minus its origin).
    pub pos: [f32; 2],
    /// Position in G_σ*A, pixels.
    pub pos_a: [f32; 2],
    /// Position in G_σ*A′, pixels.
    pub pos_a2: [f32; 2],
    /// Face-mask weight.
    pub mask: f32,
}

impl BakeVertex {
    const ATTRIBUTES: [wgpu::VertexAttribute; 4] =
        wgpu::vertex_attr_array![0 => Float32x2, 1 => Float32x2, 2 => Float32x2, 3 => Float32];

    fn layout() -> wgpu::VertexBufferLayout<'static> {
        wgpu::VertexBufferLayout {
            array_stride: size_of::<BakeVertex>() as wgpu::BufferAddress,
            step_mode: wgpu::VertexStepMode::Vertex,
            attributes: &Self::ATTRIBUTES,
        }
    }
}

/// The format of the baked ratio: 8-bit log codes ([`super::ratio`]).
pub const RATIO_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;

/// The WGSL source of the bake.
pub const BAKE_WGSL: &str = include_str!("../../shaders/bake.wgsl");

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
/// compiling WGSL and its pipelines is most of what showing a new plan cost on a software
/// rasterizer, and the demo's six faces paid it six times. The wgpu handles are
/// reference-counted, so a clone is cheap and draws with the same pipelines (and shares the
/// mixes' `fs_main`s built later). The shader module and the pipeline layout are kept for those.
#[derive(Clone, Debug)]
pub struct FacePipeline {
    /// `fs_main`, for the pieces inside the face mask, for a mix of k parts at k − 1 (the
    /// pipeline constant `PARTS`): one part's is built with the others, a mix's when a face of
    /// that many parts is uploaded ([`FacePipeline::prepare_parts`]).
    mixes: Arc<Mutex<Vec<Option<wgpu::RenderPipeline>>>>,
    /// face.wgsl and the layout, for the mixes' pipelines.
    shader: wgpu::ShaderModule,
    layout: wgpu::PipelineLayout,
    /// `fs_background`, for the changing pieces outside it.
    background: wgpu::RenderPipeline,
    /// `fs_mouth`: the sample's mouth inside the inner lips.
    mouth: wgpu::RenderPipeline,
    /// `fs_own_mouth`: the target's own mouth inside the inner lips.
    own_mouth: wgpu::RenderPipeline,
    bind_group_layout: wgpu::BindGroupLayout,
    /// bake.wgsl: a part's R′ into a layer of the baked ratio ([`RATIO_FORMAT`]).
    bake: wgpu::RenderPipeline,
    bake_layout: wgpu::BindGroupLayout,
    sampler: wgpu::Sampler,
    format: wgpu::TextureFormat,
}

impl FacePipeline {
    /// Compiles face.wgsl and builds both pipelines for colour targets of `format` (the shader
    /// encodes sRGB itself where `format` does not, [`shader_encodes_srgb`]). Only a device's
    /// cache builds one ([`super::GpuContext::face_pipeline`]), so faces share it.
    pub(super) fn new(
        device: &wgpu::Device,
        format: wgpu::TextureFormat,
    ) -> Result<FacePipeline, RenderError> {
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let texture_entry = |binding, view_dimension| wgpu::BindGroupLayoutEntry {
            binding,
            // The vertex stage reads the sizes (textureDimensions) for the uv conversion.
            visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
            ty: wgpu::BindingType::Texture {
                sample_type: wgpu::TextureSampleType::Float { filterable: true },
                view_dimension,
                multisampled: false,
            },
            count: None,
        };
        let uniform_entry = |size: usize| wgpu::BindGroupLayoutEntry {
            binding: 0,
            visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Uniform,
                has_dynamic_offset: false,
                min_binding_size: wgpu::BufferSize::new(size as u64),
            },
            count: None,
        };
        let sampler_entry = |binding| wgpu::BindGroupLayoutEntry {
            binding,
            visibility: wgpu::ShaderStages::FRAGMENT,
            ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Filtering),
            count: None,
        };
        use wgpu::TextureViewDimension::{D2, D2Array};
        let bind_group_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("face bind group layout"),
            entries: &[
                uniform_entry(size_of::<FaceUniforms>()),
                texture_entry(1, D2),
                texture_entry(2, D2Array),
                sampler_entry(4),
                texture_entry(5, D2),
            ],
        });
        let bake_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("bake bind group layout"),
            entries: &[
                uniform_entry(size_of::<BakeUniforms>()),
                texture_entry(1, D2),
                texture_entry(2, D2),
                sampler_entry(3),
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
        let pipeline = |fragment| render_pipeline(device, &shader, &layout, format, fragment, 1);
        let (face, background) = (pipeline("fs_main"), pipeline("fs_background"));
        let (mouth, own_mouth) = (pipeline("fs_mouth"), pipeline("fs_own_mouth"));
        let bake = bake_pipeline(device, &bake_layout);
        if let Some(error) = pollster::block_on(scope.pop()) {
            return Err(RenderError::Wgpu(error));
        }
        let mut mixes = vec![None; MAX_PARTS];
        mixes[0] = Some(face);
        Ok(FacePipeline {
            mixes: Arc::new(Mutex::new(mixes)),
            shader,
            layout,
            background,
            mouth,
            own_mouth,
            bind_group_layout,
            bake,
            bake_layout,
            sampler,
            format,
        })
    }

    /// Records a pass that draws the changing triangles of `face` over `canvas`, which holds B
    /// elsewhere (the offscreen frame, the viewer's face texture): the photo around the face is
    /// not drawn again. At 1024² that is most of a frame's fragment work on a software
    /// rasterizer.
    pub fn draw_over(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        face: &FaceDrawData,
        canvas: &FaceCanvas,
    ) {
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("face pass"),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view: canvas.view(),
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

    /// Builds `fs_main` for mixes of `parts` parts, if it is not built yet (a one-part face's
    /// always is).
    pub(super) fn prepare_parts(&self, device: &wgpu::Device, parts: usize) {
        let k = parts.clamp(1, MAX_PARTS);
        let mut mixes = self.mixes.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        if mixes[k - 1].is_none() {
            let pipeline =
                render_pipeline(device, &self.shader, &self.layout, self.format, "fs_main", k);
            mixes[k - 1] = Some(pipeline);
        }
    }

    /// `fs_main` for mixes of `parts` parts (built by [`FacePipeline::prepare_parts`]).
    fn face(&self, parts: usize) -> Option<wgpu::RenderPipeline> {
        let mixes = self.mixes.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        mixes.get(parts.clamp(1, MAX_PARTS) - 1).cloned().flatten()
    }

    /// Records the pieces inside the mask with `fs_main`, the mouth interior with the dominant
    /// part's rule, then the changing pieces outside it with `fs_background`, into a pass whose
    /// colour target has this pipeline's format.
    fn draw(&self, pass: &mut wgpu::RenderPass<'_>, face: &FaceDrawData) {
        let (inside, mouth, outside) = face.index_ranges();
        let Some(main) = self.face(face.parts()) else { return };
        if inside.is_empty() && mouth.is_empty() && outside.is_empty() {
            // Nothing changes the picture; the index buffer is empty, and wgpu binds no empty
            // buffer slice.
            return;
        }
        pass.set_bind_group(0, face.bind_group(), &[]);
        pass.set_vertex_buffer(0, face.vertex_buffer().slice(..));
        pass.set_vertex_buffer(1, face.mouth_buffer());
        pass.set_index_buffer(face.index_buffer().slice(..), wgpu::IndexFormat::Uint32);
        let mouth_pipeline = if face.own_mouth() { &self.own_mouth } else { &self.mouth };
        for (pipeline, range) in
            [(&main, inside), (mouth_pipeline, mouth), (&self.background, outside)]
        {
            if !range.is_empty() {
                pass.set_pipeline(pipeline);
                pass.draw_indexed(range, 0, 0..1);
            }
        }
    }

    /// Records the bake of one part into `layer` (a single layer view of the baked ratio):
    /// cleared to R′ = 1, then the part's masked triangles drawn with bake.wgsl.
    pub(super) fn bake(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        layer: &wgpu::TextureView,
        bind_group: &wgpu::BindGroup,
        vertices: &wgpu::Buffer,
        indices: &wgpu::Buffer,
        count: u32,
    ) {
        let one = f64::from(super::ratio::RATIO_ONE) / 255.0;
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("ratio bake pass"),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view: layer,
                depth_slice: None,
                resolve_target: None,
                ops: wgpu::Operations {
                    load: wgpu::LoadOp::Clear(wgpu::Color { r: one, g: one, b: one, a: 1.0 }),
                    store: wgpu::StoreOp::Store,
                },
            })],
            depth_stencil_attachment: None,
            timestamp_writes: None,
            occlusion_query_set: None,
            multiview_mask: None,
        });
        if count == 0 {
            return;
        }
        pass.set_pipeline(&self.bake);
        pass.set_bind_group(0, bind_group, &[]);
        pass.set_vertex_buffer(0, vertices.slice(..));
        pass.set_index_buffer(indices.slice(..), wgpu::IndexFormat::Uint32);
        pass.draw_indexed(0..count, 0, 0..1);
    }

    /// The layout of the bake's bind group.
    pub(super) fn bake_layout(&self) -> &wgpu::BindGroupLayout {
        &self.bake_layout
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
/// `fragment`, for mixes of `parts` parts.
fn render_pipeline(
    device: &wgpu::Device,
    shader: &wgpu::ShaderModule,
    layout: &wgpu::PipelineLayout,
    format: wgpu::TextureFormat,
    fragment: &'static str,
    parts: usize,
) -> wgpu::RenderPipeline {
    let encode = [
        ("ENCODE_SRGB", if shader_encodes_srgb(format) { 1.0 } else { 0.0 }),
        ("PARTS", parts as f64),
    ];
    device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some(fragment),
        layout: Some(layout),
        vertex: wgpu::VertexState {
            module: shader,
            entry_point: Some("vs_main"),
            compilation_options: Default::default(),
            buffers: &[Some(FaceVertex::layout()), Some(MouthVertex::layout())],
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

/// bake.wgsl's pipeline: a part's R′ into a [`RATIO_FORMAT`] layer.
fn bake_pipeline(device: &wgpu::Device, layout: &wgpu::BindGroupLayout) -> wgpu::RenderPipeline {
    let shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some("bake.wgsl"),
        source: wgpu::ShaderSource::Wgsl(BAKE_WGSL.into()),
    });
    let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: Some("bake pipeline layout"),
        bind_group_layouts: &[Some(layout)],
        immediate_size: 0,
    });
    device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some("fs_bake"),
        layout: Some(&layout),
        vertex: wgpu::VertexState {
            module: &shader,
            entry_point: Some("vs_bake"),
            compilation_options: Default::default(),
            buffers: &[Some(BakeVertex::layout())],
        },
        primitive: wgpu::PrimitiveState {
            topology: wgpu::PrimitiveTopology::TriangleList,
            cull_mode: None,
            ..Default::default()
        },
        depth_stencil: None,
        multisample: wgpu::MultisampleState::default(),
        fragment: Some(wgpu::FragmentState {
            module: &shader,
            entry_point: Some("fs_bake"),
            compilation_options: Default::default(),
            targets: &[Some(wgpu::ColorTargetState {
                format: RATIO_FORMAT,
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
        assert_eq!(size_of::<FaceUniforms>(), 288);
        assert_eq!(size_of::<BakeUniforms>(), 32);
        assert_eq!(std::mem::offset_of!(FaceUniforms, weights), 0);
    }

    /// Offsets of the members of struct `name` in `source`, as naga lays it out, and its size.
    fn wgsl_layout(source: &str, name: &str) -> (Vec<(String, u32)>, u32) {
        let module = naga::front::wgsl::parse_str(source).expect("the shader parses");
        let (_, ty) = module
            .types
            .iter()
            .find(|(_, t)| t.name.as_deref() == Some(name))
            .expect("the struct is in the shader");
        let naga::TypeInner::Struct { members, span } = &ty.inner else {
            panic!("{name} is not a struct")
        };
        let offsets =
            members.iter().map(|m| (m.name.clone().unwrap_or_default(), m.offset)).collect();
        (offsets, *span)
    }

    fn named(offsets: &[(&str, usize)]) -> Vec<(String, u32)> {
        offsets.iter().map(|&(n, o)| (n.to_string(), o as u32)).collect()
    }

    /// The Rust structs and the WGSL structs agree member by member, as naga lays them out.
    #[test]
    fn uniforms_mirror_the_wgsl_layout() {
        use std::mem::offset_of;
        let (offsets, span) = wgsl_layout(FACE_WGSL, "FaceUniforms");
        assert_eq!(span as usize, size_of::<FaceUniforms>());
        let expected = named(&[
            ("weights", offset_of!(FaceUniforms, weights)),
            ("output_size", offset_of!(FaceUniforms, output_size)),
            ("ratio_origin", offset_of!(FaceUniforms, ratio_origin)),
            ("ratio_size", offset_of!(FaceUniforms, ratio_size)),
            ("ratio_log2_step", offset_of!(FaceUniforms, ratio_log2_step)),
            ("pad_parts", offset_of!(FaceUniforms, pad_parts)),
            ("mouth_gain", offset_of!(FaceUniforms, mouth_gain)),
            ("mouth_phi", offset_of!(FaceUniforms, mouth_phi)),
            ("mouth_opens_at", offset_of!(FaceUniforms, mouth_opens_at)),
            ("lips_set", offset_of!(FaceUniforms, lips_set)),
            ("pad1", offset_of!(FaceUniforms, pad)),
            ("pad2", offset_of!(FaceUniforms, pad) + 4),
            ("lips", offset_of!(FaceUniforms, lips)),
            ("lips_uv", offset_of!(FaceUniforms, lips_uv)),
        ]);
        assert_eq!(offsets, expected);

        let (offsets, span) = wgsl_layout(BAKE_WGSL, "BakeUniforms");
        assert_eq!(span as usize, size_of::<BakeUniforms>());
        let expected = named(&[
            ("epsilon", offset_of!(BakeUniforms, epsilon)),
            ("ratio_min", offset_of!(BakeUniforms, ratio_min)),
            ("ratio_max", offset_of!(BakeUniforms, ratio_max)),
            ("feather", offset_of!(BakeUniforms, feather)),
            ("skin_luminance", offset_of!(BakeUniforms, skin_luminance)),
            ("per_ln", offset_of!(BakeUniforms, per_ln)),
            ("size", offset_of!(BakeUniforms, size)),
        ]);
        assert_eq!(offsets, expected);
    }

    #[test]
    fn vertex_layouts_match_the_structs() {
        assert_eq!(size_of::<FaceVertex>(), 76);
        let attrs = FaceVertex::ATTRIBUTES;
        assert_eq!(attrs[2].offset as usize, std::mem::offset_of!(FaceVertex, mask));
        assert_eq!(attrs[3].offset as usize, std::mem::offset_of!(FaceVertex, moves));
        assert_eq!(attrs[9].offset as usize, std::mem::offset_of!(FaceVertex, moves) + 48);
        let attrs = BakeVertex::ATTRIBUTES;
        assert_eq!(attrs[3].offset as usize, std::mem::offset_of!(BakeVertex, mask));
    }

    #[test]
    fn window_formats_get_the_encoding_in_the_shader() {
        assert!(shader_encodes_srgb(wgpu::TextureFormat::Bgra8Unorm));
        assert!(!shader_encodes_srgb(wgpu::TextureFormat::Bgra8UnormSrgb));
        assert!(!shader_encodes_srgb(wgpu::TextureFormat::Rgba8UnormSrgb));
        assert!(!shader_encodes_srgb(wgpu::TextureFormat::Rgba16Float));
    }
}
