//! One plan, or a mix of plans of one target, on the GPU: [`FaceDrawData`], what a
//! [`FacePipeline`] draws.

use std::ops::Range;

use glam::Vec2;
use wgpu::util::DeviceExt as _;

use super::check;
use super::pipeline::{BakeUniforms, BakeVertex, RATIO_FORMAT};
use super::ratio::{RatioCode, RatioFrame, masked_triangles};
use super::{FaceGeometry, FacePipeline, FaceUniforms, FaceVertex, RenderError};
use crate::landmarks::ibug68;
use crate::plan::Mix;
use crate::plan::mix::dominant_part;
use crate::plan::mouth::MouthFill;

/// The mouth interior's rule of one part, for the frames where that part dominates.
#[derive(Clone, Copy, Debug)]
struct PartMouth {
    /// `fs_own_mouth` rather than `fs_mouth`.
    own: bool,
    gain: [f32; 3],
    opens_at: f32,
}

/// The uploaded data of a [`Mix`] (one plan is a mix of one part): B, the ratio R′ of each part
/// baked into B's frame over the face (`Rgba8Unorm` log codes, one array layer per part, rendered
/// here by bake.wgsl from G_σ*A and G_σ*A′, which are then let go), each part's unfiltered A′ for
/// the mouth interior, the uniforms, the vertices and indices of its [`FaceGeometry`], and a bind
/// group per part that ties them to a [`FacePipeline`]'s layout. Uploaded once per plan; a
/// change of the intensities writes the uniforms only ([`FaceDrawData::set_weights`]).
///
/// Like re_renderer's draw data, it holds no pipeline: every face of a device shares the one
/// pipeline of its target format, and [`FacePipeline::draw_over`] draws it.
#[derive(Debug)]
pub struct FaceDrawData {
    /// One per part: they differ in the mouth's A′.
    bind_groups: Vec<wgpu::BindGroup>,
    uniform_buffer: wgpu::Buffer,
    vertex_buffer: wgpu::Buffer,
    /// Every part's A′ positions, part after part ([`FaceGeometry::mouth_pos`]).
    mouth_buffer: wgpu::Buffer,
    index_buffer: wgpu::Buffer,
    /// Vertices of the geometry (one part's run in `mouth_buffer`).
    num_vertices: u64,
    /// Indices drawn by `fs_main` (inside the mask), by the mouth's shader, and by
    /// `fs_background` (outside the mask).
    inside: Range<u32>,
    mouth: Range<u32>,
    outside: Range<u32>,
    mouths: Vec<PartMouth>,
    /// The part that fills the mouth now.
    dominant: usize,
    /// [`FaceGeometry::changing_bounds`].
    changing_bounds: Option<(Vec2, Vec2)>,
    /// The inner lips' vertices, whose positions each frame sets as the outline the mouth's
    /// coverage is measured from; `None` without a mouth interior.
    outline: Option<[FaceVertex; OUTLINE]>,
    uniforms: FaceUniforms,
    /// B, also what a [`super::FaceCanvas`] starts from (`COPY_SRC`).
    target_texture: wgpu::Texture,
}

impl FaceDrawData {
    /// Checks a plan or a mix (`face`: [`FaceGeometry::new`], and its images against the
    /// device's texture limit), bakes each part's ratio and uploads it for drawing with
    /// `pipeline`. Every intensity starts at 0.
    pub fn new<'a>(
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        pipeline: &FacePipeline,
        face: impl Into<Mix<'a>>,
    ) -> Result<FaceDrawData, RenderError> {
        let mix = &face.into();
        let geometry = FaceGeometry::new(mix)?;
        let first = mix.first();
        let white = image::RgbaImage::from_pixel(1, 1, image::Rgba([255; 4]));
        let fills: Vec<(&image::RgbaImage, PartMouth)> = mix
            .parts()
            .iter()
            .map(|p| {
                let opens_at = p.mouth.as_ref().map_or(0.0, |m| m.opens_at);
                match p.mouth.as_ref().map(|m| &m.fill) {
                    Some(MouthFill::Sample { image, gain }) => {
                        (image, PartMouth { own: false, gain: *gain, opens_at })
                    }
                    Some(MouthFill::Own { ratio }) => {
                        (&white, PartMouth { own: true, gain: [*ratio; 3], opens_at })
                    }
                    None => (&white, PartMouth { own: false, gain: [1.0; 3], opens_at }),
                }
            })
            .collect();
        check::images(mix, device.limits().max_texture_dimension_2d)?;

        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        pipeline.prepare_parts(device, mix.parts().len());
        let upload = |label, image, extra| upload_texture(device, queue, label, image, extra);
        // B is also the background of every face target (copied into it first).
        let target_texture = upload("face target B", &first.target, wgpu::TextureUsages::COPY_SRC);
        let frame = RatioFrame::of(mix.parts());
        let code = RatioCode::of(&first.texture);
        let ratio = bake_ratios(device, queue, pipeline, mix, &frame, &code);
        let mouths: Vec<wgpu::Texture> = fills
            .iter()
            .map(|(image, _)| {
                upload("face sample mouth A' unfiltered", image, wgpu::TextureUsages::empty())
            })
            .collect();

        let (width, height) = first.size();
        let mut uniforms = FaceUniforms {
            weights: [[0.0; 4]; 2],
            output_size: [width as f32, height as f32],
            ratio_origin: frame.origin.map(|v| v as f32),
            ratio_size: frame.size.map(|v| v as f32),
            ratio_log2_step: code.log2_step(),
            pad_parts: 0.0,
            mouth_gain: [1.0; 3],
            mouth_phi: 0.0,
            mouth_opens_at: 0.0,
            lips_set: 0.0,
            pad: [0.0; 2],
            lips: [[0.0; 4]; 4],
            lips_uv: [[0.0; 4]; 8],
        };
        let outline = inner_lips(mix, &geometry);
        set_outline_uv(&mut uniforms, outline.as_ref(), &first.target);
        let part_mouths: Vec<PartMouth> = fills.iter().map(|(_, m)| *m).collect();
        set_mouth(&mut uniforms, part_mouths[0], 0.0);
        set_outline(&mut uniforms, outline.as_ref(), &[]);
        let uniform_buffer = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("face uniforms"),
            contents: bytemuck::bytes_of(&uniforms),
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        });
        let vertex_buffer = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("face vertices"),
            contents: bytemuck::cast_slice(&geometry.vertices),
            usage: wgpu::BufferUsages::VERTEX,
        });
        let mouth_pos: Vec<[f32; 2]> = geometry.mouth_pos.concat();
        let mouth_buffer = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("face mouth A' positions"),
            contents: bytemuck::cast_slice(&mouth_pos),
            usage: wgpu::BufferUsages::VERTEX,
        });
        let index_buffer = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("face indices"),
            contents: bytemuck::cast_slice(&geometry.indices),
            usage: wgpu::BufferUsages::INDEX,
        });

        let bind_groups = mouths
            .iter()
            .map(|mouth| {
                bind_group(device, pipeline, &uniform_buffer, [&target_texture, &ratio, mouth])
            })
            .collect();
        if let Some(error) = pollster::block_on(scope.pop()) {
            return Err(RenderError::Wgpu(error));
        }

        Ok(FaceDrawData {
            bind_groups,
            uniform_buffer,
            vertex_buffer,
            mouth_buffer,
            index_buffer,
            num_vertices: geometry.vertices.len() as u64,
            inside: geometry.inside(),
            mouth: geometry.mouth(),
            outside: geometry.outside(),
            mouths: part_mouths,
            dominant: 0,
            changing_bounds: geometry.changing_bounds,
            outline,
            uniforms,
            target_texture,
        })
    }

    /// Sets the intensity of each part (missing ones 0): one write of the uniform buffer,
    /// nothing else is uploaded. The part with the largest fills the mouth interior.
    pub fn set_weights(&mut self, queue: &wgpu::Queue, weights: &[f32]) {
        let weights = &weights[..weights.len().min(self.mouths.len())];
        self.uniforms.set_weights(weights);
        self.dominant = dominant_part(weights);
        let phi = weights.get(self.dominant).copied().unwrap_or(0.0);
        set_mouth(&mut self.uniforms, self.mouths[self.dominant], phi);
        set_outline(&mut self.uniforms, self.outline.as_ref(), weights);
        queue.write_buffer(&self.uniform_buffer, 0, bytemuck::bytes_of(&self.uniforms));
    }

    /// Bounds (min, max) of every pixel that a changing triangle can cover at any intensities in
    /// [0, 1], in output pixels. `None` when no triangle changes the picture.
    pub fn changing_bounds(&self) -> Option<(Vec2, Vec2)> {
        self.changing_bounds
    }

    /// φ of the first part, as last set.
    pub fn phi(&self) -> f32 {
        self.uniforms.weights[0][0]
    }

    /// The uploaded target image B (`Rgba8UnormSrgb`, `COPY_SRC`).
    pub fn target_texture(&self) -> &wgpu::Texture {
        &self.target_texture
    }

    /// The index ranges of `fs_main`, of the mouth interior and of `fs_background`.
    pub(super) fn index_ranges(&self) -> (Range<u32>, Range<u32>, Range<u32>) {
        (self.inside.clone(), self.mouth.clone(), self.outside.clone())
    }

    /// Whether the dominant part's mouth interior is the target's own (`fs_own_mouth`).
    pub(super) fn own_mouth(&self) -> bool {
        self.mouths[self.dominant].own
    }

    /// Parts of the mix.
    pub(super) fn parts(&self) -> usize {
        self.mouths.len()
    }

    /// The bind group of the dominant part.
    pub(super) fn bind_group(&self) -> &wgpu::BindGroup {
        &self.bind_groups[self.dominant]
    }

    pub(super) fn vertex_buffer(&self) -> &wgpu::Buffer {
        &self.vertex_buffer
    }

    /// The dominant part's A′ positions.
    pub(super) fn mouth_buffer(&self) -> wgpu::BufferSlice<'_> {
        let run = self.num_vertices * 8;
        let start = run * self.dominant as u64;
        self.mouth_buffer.slice(start..start + run)
    }

    pub(super) fn index_buffer(&self) -> &wgpu::Buffer {
        &self.index_buffer
    }
}

/// Points of the inner lips' outline (iBUG 60–67).
const OUTLINE: usize = 8;

/// The inner lips' vertices of `mix`'s geometry (the mesh's vertices 60–67, its landmarks
/// first) where the first part has a mouth interior.
fn inner_lips(mix: &Mix<'_>, geometry: &FaceGeometry) -> Option<[FaceVertex; OUTLINE]> {
    mix.first().mouth.as_ref()?;
    let lips = geometry.vertices.get(ibug68::INNER_LIPS)?;
    lips.try_into().ok()
}

/// The outline's texture coordinates in B (`target`) and in the baked ratio, as the vertex
/// shader's `uv_from_pixel` gives them, and `lips_set`; nothing without an outline.
fn set_outline_uv(
    uniforms: &mut FaceUniforms,
    outline: Option<&[FaceVertex; OUTLINE]>,
    target: &image::RgbaImage,
) {
    let Some(lips) = outline else { return };
    let size = Vec2::new(target.width() as f32, target.height() as f32);
    let (origin, ratio_size) = (Vec2::from(uniforms.ratio_origin), Vec2::from(uniforms.ratio_size));
    for (uv, v) in uniforms.lips_uv.iter_mut().zip(lips) {
        let b = Vec2::from(v.pos_b);
        let (in_b, in_ratio) = ((b + 0.5) / size, (b - origin + 0.5) / ratio_size);
        *uv = [in_b.x, in_b.y, in_ratio.x, in_ratio.y];
    }
    uniforms.lips_set = 1.0;
}

/// The outline's positions at `weights`: S(0) + Σ_e φ_e·(S_e(1) − S(0)) in part order, as the
/// vertex shader and [`Mix::positions`] sum them.
fn set_outline(
    uniforms: &mut FaceUniforms,
    outline: Option<&[FaceVertex; OUTLINE]>,
    weights: &[f32],
) {
    let Some(lips) = outline else { return };
    for (k, v) in lips.iter().enumerate() {
        let p = v
            .moves
            .iter()
            .zip(weights)
            .fold(Vec2::from(v.pos0), |p, (m, &w)| p + Vec2::from(*m) * w);
        uniforms.lips[k / 2][2 * (k % 2)..2 * (k % 2) + 2].copy_from_slice(&[p.x, p.y]);
    }
}

/// The mouth uniforms of `part` at its intensity `phi`.
fn set_mouth(uniforms: &mut FaceUniforms, part: PartMouth, phi: f32) {
    uniforms.mouth_gain = part.gain;
    uniforms.mouth_opens_at = part.opens_at;
    uniforms.mouth_phi = phi;
}

/// Bakes R′ of every part of `mix` into a layer of one `Rgba8Unorm` array texture over `frame`
/// (bake.wgsl, the GPU twin of [`super::ratio::bake`]), submitted; G_σ*A and G_σ*A′ are
/// uploaded for it and let go.
fn bake_ratios(
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    pipeline: &FacePipeline,
    mix: &Mix<'_>,
    frame: &RatioFrame,
    code: &RatioCode,
) -> wgpu::Texture {
    let layers = mix.parts().len() as u32;
    let texture = device.create_texture(&wgpu::TextureDescriptor {
        label: Some("face baked ratio R'"),
        size: wgpu::Extent3d {
            width: frame.size[0],
            height: frame.size[1],
            depth_or_array_layers: layers,
        },
        mip_level_count: 1,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        format: RATIO_FORMAT,
        usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::RENDER_ATTACHMENT,
        view_formats: &[],
    });
    let mut encoder = device
        .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("ratio bake") });
    for (layer, plan) in mix.parts().iter().enumerate() {
        let upload = |label, image| {
            upload_texture(device, queue, label, image, wgpu::TextureUsages::empty())
        };
        let neutral = upload("face sample neutral A", &plan.sample_neutral);
        let expression = upload("face sample expression A'", &plan.sample_expression);
        let vertices: Vec<BakeVertex> = (0..plan.mesh.mask.len())
            .map(|i| BakeVertex {
                pos: frame.local(plan.target_pos[i]).to_array(),
                pos_a: plan.sample_neutral_pos[i].to_array(),
                pos_a2: plan.sample_expression_pos[i].to_array(),
                mask: plan.mesh.mask[i],
            })
            .collect();
        let indices: Vec<u32> = masked_triangles(plan).flatten().collect();
        let t = &plan.texture;
        let uniforms = BakeUniforms {
            epsilon: t.epsilon,
            ratio_min: t.ratio_min,
            ratio_max: t.ratio_max,
            feather: t.feather,
            skin_luminance: t.skin_luminance,
            per_ln: code.per_ln,
            size: frame.size.map(|v| v as f32),
        };
        let init = |label, contents: &[u8], usage| {
            device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some(label),
                contents,
                usage,
            })
        };
        let uniform_buffer =
            init("bake uniforms", bytemuck::bytes_of(&uniforms), wgpu::BufferUsages::UNIFORM);
        // wgpu takes no empty buffer: a part with no masked triangle draws nothing.
        let vertex_buffer =
            init("bake vertices", bytemuck::cast_slice(&vertices), wgpu::BufferUsages::VERTEX);
        let count = indices.len() as u32;
        let index_data = if indices.is_empty() { vec![0u32; 3] } else { indices };
        let index_buffer =
            init("bake indices", bytemuck::cast_slice(&index_data), wgpu::BufferUsages::INDEX);
        let view = |t: &wgpu::Texture| t.create_view(&wgpu::TextureViewDescriptor::default());
        let (neutral_view, expression_view) = (view(&neutral), view(&expression));
        let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("bake bind group"),
            layout: pipeline.bake_layout(),
            entries: &[
                wgpu::BindGroupEntry { binding: 0, resource: uniform_buffer.as_entire_binding() },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: wgpu::BindingResource::TextureView(&neutral_view),
                },
                wgpu::BindGroupEntry {
                    binding: 2,
                    resource: wgpu::BindingResource::TextureView(&expression_view),
                },
                wgpu::BindGroupEntry {
                    binding: 3,
                    resource: wgpu::BindingResource::Sampler(pipeline.sampler()),
                },
            ],
        });
        let layer_view = texture.create_view(&wgpu::TextureViewDescriptor {
            label: Some("baked ratio layer"),
            dimension: Some(wgpu::TextureViewDimension::D2),
            base_array_layer: layer as u32,
            array_layer_count: Some(1),
            ..Default::default()
        });
        pipeline.bake(&mut encoder, &layer_view, &bind_group, &vertex_buffer, &index_buffer, count);
    }
    queue.submit([encoder.finish()]);
    texture
}

/// One of the plan's images as a texture to sample, with `extra` usages.
fn upload_texture(
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    label: &'static str,
    image: &image::RgbaImage,
    extra: wgpu::TextureUsages,
) -> wgpu::Texture {
    let (width, height) = image.dimensions();
    device.create_texture_with_data(
        queue,
        &wgpu::TextureDescriptor {
            label: Some(label),
            size: wgpu::Extent3d { width, height, depth_or_array_layers: 1 },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            // sRGB: the sampler decodes to linear light before filtering (docs/design.md "Conventions"),
            // as `texture::sample::sample_linear` does.
            format: wgpu::TextureFormat::Rgba8UnormSrgb,
            usage: wgpu::TextureUsages::TEXTURE_BINDING | extra,
            view_formats: &[],
        },
        wgpu::util::TextureDataOrder::LayerMajor,
        image.as_raw(),
    )
}

/// The bind group of face.wgsl: the uniforms, B, the baked ratio (an array, one layer per part)
/// and the unfiltered A′ of the mouth (in that order in `textures`), and the pipeline's sampler.
fn bind_group(
    device: &wgpu::Device,
    pipeline: &FacePipeline,
    uniforms: &wgpu::Buffer,
    textures: [&wgpu::Texture; 3],
) -> wgpu::BindGroup {
    let [b, ratio, mouth] = textures;
    let view = |t: &wgpu::Texture, dimension| {
        t.create_view(&wgpu::TextureViewDescriptor {
            label: Some("face texture view"),
            dimension: Some(dimension),
            ..Default::default()
        })
    };
    use wgpu::TextureViewDimension::{D2, D2Array};
    let (b, ratio, mouth) = (view(b, D2), view(ratio, D2Array), view(mouth, D2));
    let texture = |binding, view| wgpu::BindGroupEntry {
        binding,
        resource: wgpu::BindingResource::TextureView(view),
    };
    device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("face bind group"),
        layout: pipeline.bind_group_layout(),
        entries: &[
            wgpu::BindGroupEntry { binding: 0, resource: uniforms.as_entire_binding() },
            texture(1, &b),
            texture(2, &ratio),
            wgpu::BindGroupEntry {
                binding: 4,
                resource: wgpu::BindingResource::Sampler(pipeline.sampler()),
            },
            texture(5, &mouth),
        ],
    })
}
