//! One plan on the GPU: [`FaceDrawData`], what a [`FacePipeline`] draws.

use std::ops::Range;

use glam::Vec2;
use wgpu::util::DeviceExt as _;

use super::{FaceGeometry, FacePipeline, FaceUniforms, RenderError};
use crate::plan::SynthesisPlan;
use crate::plan::mouth::MouthFill;

/// The uploaded data of one [`SynthesisPlan`]: the three textures (B, G_σ*A, G_σ*A'), the
/// uniforms, the vertices and indices of its [`FaceGeometry`], and the bind group that ties
/// them to a [`FacePipeline`]'s layout. Uploaded once per plan; a change of φ writes one
/// uniform ([`FaceDrawData::set_phi`]).
///
/// Like re_renderer's draw data, it holds no pipeline: every face of a device shares the one
/// pipeline of its target format, and [`FacePipeline::draw_over`] draws it.
#[derive(Debug)]
pub struct FaceDrawData {
    bind_group: wgpu::BindGroup,
    uniform_buffer: wgpu::Buffer,
    vertex_buffer: wgpu::Buffer,
    index_buffer: wgpu::Buffer,
    /// Indices drawn by `fs_main` (inside the mask), by the mouth's shader, and by
    /// `fs_background` (outside the mask).
    inside: Range<u32>,
    mouth: Range<u32>,
    outside: Range<u32>,
    /// The mouth interior is the target's own (`fs_own_mouth`), not the sample's (`fs_mouth`).
    own_mouth: bool,
    /// [`FaceGeometry::changing_bounds`].
    changing_bounds: Option<(Vec2, Vec2)>,
    uniforms: FaceUniforms,
    /// B, also what a [`super::FaceTarget`] starts from (`COPY_SRC`).
    target_texture: wgpu::Texture,
}

impl FaceDrawData {
    /// Checks the plan ([`FaceGeometry::new`], and its images against the device's texture
    /// limit) and uploads it for drawing with `pipeline`. φ starts at 0.
    pub fn new(
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        pipeline: &FacePipeline,
        plan: &SynthesisPlan,
    ) -> Result<FaceDrawData, RenderError> {
        let geometry = FaceGeometry::new(plan)?;
        let max = device.limits().max_texture_dimension_2d;
        let white = image::RgbaImage::from_pixel(1, 1, image::Rgba([255; 4]));
        let (mouth_image, mouth_gain, own_mouth) = match plan.mouth.as_ref().map(|m| &m.fill) {
            Some(MouthFill::Sample { image, gain }) => (image, *gain, false),
            Some(MouthFill::Own { ratio }) => (&white, [*ratio; 3], true),
            None => (&white, [1.0; 3], false),
        };
        for (what, image) in [
            ("target", &plan.target),
            ("sample neutral", &plan.sample_neutral),
            ("sample expression", &plan.sample_expression),
            ("sample mouth", mouth_image),
        ] {
            let (width, height) = image.dimensions();
            if width == 0 || height == 0 || width > max || height > max {
                return Err(RenderError::TextureSize { what, width, height, max });
            }
        }

        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let upload = |label, image, extra| upload_texture(device, queue, label, image, extra);
        // B is also the background of every face target (copied into it first).
        let target_texture = upload("face target B", &plan.target, wgpu::TextureUsages::COPY_SRC);
        let neutral =
            upload("face sample neutral A", &plan.sample_neutral, wgpu::TextureUsages::empty());
        let expression = upload(
            "face sample expression A'",
            &plan.sample_expression,
            wgpu::TextureUsages::empty(),
        );
        let mouth =
            upload("face sample mouth A' unfiltered", mouth_image, wgpu::TextureUsages::empty());

        let (width, height) = plan.size();
        let t = &plan.texture;
        let uniforms = FaceUniforms {
            phi: 0.0,
            epsilon: t.epsilon,
            ratio_min: t.ratio_min,
            ratio_max: t.ratio_max,
            output_size: [width as f32, height as f32],
            feather: t.feather,
            mouth_opens_at: plan.mouth.as_ref().map_or(0.0, |m| m.opens_at),
            mouth_gain,
            skin_luminance: t.skin_luminance,
        };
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
        let index_buffer = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("face indices"),
            contents: bytemuck::cast_slice(&geometry.indices),
            usage: wgpu::BufferUsages::INDEX,
        });

        let textures = [&target_texture, &neutral, &expression, &mouth];
        let bind_group = bind_group(device, pipeline, &uniform_buffer, textures);
        if let Some(error) = pollster::block_on(scope.pop()) {
            return Err(RenderError::Wgpu(error));
        }

        Ok(FaceDrawData {
            bind_group,
            uniform_buffer,
            vertex_buffer,
            index_buffer,
            inside: geometry.inside(),
            mouth: geometry.mouth(),
            own_mouth,
            outside: geometry.outside(),
            changing_bounds: geometry.changing_bounds,
            uniforms,
            target_texture,
        })
    }

    /// Sets φ: one 4-byte write of the uniform buffer, nothing else is uploaded.
    pub fn set_phi(&mut self, queue: &wgpu::Queue, phi: f32) {
        self.uniforms.phi = phi;
        queue.write_buffer(&self.uniform_buffer, 0, bytemuck::bytes_of(&phi));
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

    /// The uploaded target image B (`Rgba8UnormSrgb`, `COPY_SRC`).
    pub fn target_texture(&self) -> &wgpu::Texture {
        &self.target_texture
    }

    /// The index ranges of `fs_main`, of the mouth interior and of `fs_background`.
    pub(super) fn index_ranges(&self) -> (Range<u32>, Range<u32>, Range<u32>) {
        (self.inside.clone(), self.mouth.clone(), self.outside.clone())
    }

    /// Whether the mouth interior is the target's own (`fs_own_mouth`), not the sample's.
    pub(super) fn own_mouth(&self) -> bool {
        self.own_mouth
    }

    pub(super) fn bind_group(&self) -> &wgpu::BindGroup {
        &self.bind_group
    }

    pub(super) fn vertex_buffer(&self) -> &wgpu::Buffer {
        &self.vertex_buffer
    }

    pub(super) fn index_buffer(&self) -> &wgpu::Buffer {
        &self.index_buffer
    }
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
            // sRGB: the sampler decodes to linear light before filtering (docs/design.md "Colour"),
            // as `texture::sample::sample_linear` does.
            format: wgpu::TextureFormat::Rgba8UnormSrgb,
            usage: wgpu::TextureUsages::TEXTURE_BINDING | extra,
            view_formats: &[],
        },
        wgpu::util::TextureDataOrder::LayerMajor,
        image.as_raw(),
    )
}

/// The bind group of face.wgsl: the uniforms, B, G_σ*A, G_σ*A' and the unfiltered A′ of the
/// mouth (in that order in `textures`), and the pipeline's sampler.
fn bind_group(
    device: &wgpu::Device,
    pipeline: &FacePipeline,
    uniforms: &wgpu::Buffer,
    textures: [&wgpu::Texture; 4],
) -> wgpu::BindGroup {
    let [b, a, a2, mouth] = textures.map(|t| {
        t.create_view(&wgpu::TextureViewDescriptor {
            label: Some("face texture view"),
            ..Default::default()
        })
    });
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
            texture(2, &a),
            texture(3, &a2),
            texture(5, &mouth),
            wgpu::BindGroupEntry {
                binding: 4,
                resource: wgpu::BindingResource::Sampler(pipeline.sampler()),
            },
        ],
    })
}
