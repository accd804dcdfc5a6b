//! [`PanelTexture`]: a part of the window that egui painted, rendered once into a texture and
//! shown from it, the GPU half of the viewer's panel cache (which decides when).
//!
//! The texture is the window's size and format, and the shapes go into it where they are: the
//! same tessellation, the same shader, the same screen arithmetic and the same background give
//! the same bytes as drawing them straight into the window. It is shown with [`Blitter`],
//! nearest, one texel per pixel, scissored to the part.

use egui_wgpu::{CallbackResources, CallbackTrait, ScreenDescriptor};

use super::{Blitter, RenderError, WindowGpu};

/// egui primitives rendered into a texture of the window's size (see the module docs).
pub struct PanelTexture {
    texture: wgpu::Texture,
    /// The window's size in pixels it was rendered for.
    size: [u32; 2],
    shown: wgpu::BindGroup,
    blitter: Blitter,
}

impl PanelTexture {
    /// Renders `primitives` (tessellated at `pixels_per_point`) with egui's own renderer into a
    /// texture of `size` pixels cleared to `background`, the window's clear colour. The texture
    /// of `reuse` is drawn into again if it has that size.
    pub fn render(
        gpu: &WindowGpu,
        primitives: &[egui::ClippedPrimitive],
        (size, pixels_per_point): ([u32; 2], f32),
        background: egui::Color32,
        reuse: Option<PanelTexture>,
    ) -> Result<PanelTexture, RenderError> {
        let render_state = gpu.render_state();
        let (device, queue) = (&render_state.device, &render_state.queue);
        let format = render_state.target_format;
        let texture = match reuse {
            Some(old) if old.size == size => old.texture,
            _ => device.create_texture(&wgpu::TextureDescriptor {
                label: Some("viewer controls"),
                size: wgpu::Extent3d { width: size[0], height: size[1], depth_or_array_layers: 1 },
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format,
                usage: wgpu::TextureUsages::RENDER_ATTACHMENT
                    | wgpu::TextureUsages::TEXTURE_BINDING,
                view_formats: &[],
            }),
        };
        let view = texture.create_view(&wgpu::TextureViewDescriptor {
            label: Some("viewer controls view"),
            ..Default::default()
        });
        let screen = ScreenDescriptor { size_in_pixels: size, pixels_per_point };
        // eframe clears the window with the gamma-encoded colour as it is; so does this.
        let [r, g, b, a] = background.to_normalized_gamma_f32().map(f64::from);
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let mut encoder = device.create_command_encoder(&wgpu::CommandEncoderDescriptor {
            label: Some("viewer controls"),
        });
        let mut renderer = render_state.renderer.write();
        let mut commands =
            renderer.update_buffers(device, queue, &mut encoder, primitives, &screen);
        {
            let pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("viewer controls"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: &view,
                    depth_slice: None,
                    resolve_target: None,
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(wgpu::Color { r, g, b, a }),
                        store: wgpu::StoreOp::Store,
                    },
                })],
                depth_stencil_attachment: None,
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            renderer.render(&mut pass.forget_lifetime(), primitives, &screen);
        }
        drop(renderer);
        commands.push(encoder.finish());
        queue.submit(commands);
        if let Some(error) = pollster::block_on(scope.pop()) {
            return Err(RenderError::Wgpu(error));
        }
        let blitter = gpu.blitter().clone();
        let shown = blitter.bind_as_is(device, &view);
        Ok(PanelTexture { texture, size, shown, blitter })
    }

    /// The paint callback that shows the texture over `window` (the whole window, points: the
    /// blit's viewport, texel for pixel); egui scissors it to the clip rectangle of the shape
    /// it becomes, the part.
    pub fn paint_callback(&self, window: egui::Rect) -> egui::PaintCallback {
        let callback = BlitCallback { blitter: self.blitter.clone(), shown: self.shown.clone() };
        egui_wgpu::Callback::new_paint_callback(window, callback)
    }
}

/// Shows a cached part: the texture over the callback's rectangle (the window), scissored to
/// its clip rectangle (the part).
struct BlitCallback {
    blitter: Blitter,
    shown: wgpu::BindGroup,
}

impl CallbackTrait for BlitCallback {
    fn paint(
        &self,
        _info: egui::PaintCallbackInfo,
        pass: &mut wgpu::RenderPass<'static>,
        _resources: &CallbackResources,
    ) {
        self.blitter.draw(pass, &self.shown);
    }
}
