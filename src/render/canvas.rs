//! [`FaceCanvas`]: the texture a face is drawn into, offscreen and in the viewer alike.

use super::{FaceDrawData, FacePipeline};

/// What a [`FaceCanvas`] is for, besides being drawn into.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CanvasUse {
    /// Frames are copied out of it to the CPU (the offscreen renderer, the export).
    ReadBack,
    /// It is sampled by the viewer's blit ([`super::Blitter::bind`]), which reads a plain canvas
    /// through an sRGB view when the window's format is sRGB: that view format is allowed.
    Shown,
}

/// A texture of the plan's size and the pipeline's format that holds B, and its view: the face
/// is drawn over it ([`FacePipeline::draw_over`]), only where it changes the picture.
///
/// B goes in once, when the canvas is made: the triangles that show B unchanged are never
/// drawn, and the others tile the same region (bounded by fixed anchors) at every φ, so each
/// frame repaints exactly what it changes.
#[derive(Debug)]
pub struct FaceCanvas {
    texture: wgpu::Texture,
    view: wgpu::TextureView,
}

impl FaceCanvas {
    /// A canvas for `face` drawn with `pipeline` (its format), B copied in and submitted.
    pub fn new(
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        pipeline: &FacePipeline,
        face: &FaceDrawData,
        usage: CanvasUse,
    ) -> FaceCanvas {
        let format = pipeline.format();
        let size = face.target_texture().size();
        let srgb = [format.add_srgb_suffix()];
        let (label, extra, view_formats): (_, _, &[wgpu::TextureFormat]) = match usage {
            CanvasUse::ReadBack => ("face canvas (read back)", wgpu::TextureUsages::COPY_SRC, &[]),
            CanvasUse::Shown if srgb[0] != format => {
                ("face canvas (shown)", wgpu::TextureUsages::TEXTURE_BINDING, &srgb)
            }
            CanvasUse::Shown => ("face canvas (shown)", wgpu::TextureUsages::TEXTURE_BINDING, &[]),
        };
        let texture = device.create_texture(&wgpu::TextureDescriptor {
            label: Some(label),
            size,
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_DST | extra,
            view_formats,
        });
        let mut encoder = device.create_command_encoder(&wgpu::CommandEncoderDescriptor {
            label: Some("B into the face canvas"),
        });
        // Copy-compatible with an `Rgba8Unorm` target too (formats that differ only in the sRGB
        // suffix): the bytes, which are sRGB-coded either way, are copied as they are.
        encoder.copy_texture_to_texture(
            face.target_texture().as_image_copy(),
            texture.as_image_copy(),
            size,
        );
        queue.submit([encoder.finish()]);
        let view = texture.create_view(&wgpu::TextureViewDescriptor {
            label: Some("face canvas view"),
            ..Default::default()
        });
        FaceCanvas { texture, view }
    }

    /// The texture.
    pub fn texture(&self) -> &wgpu::Texture {
        &self.texture
    }

    /// Its view in its own format, which the face pass draws into.
    pub fn view(&self) -> &wgpu::TextureView {
        &self.view
    }
}
