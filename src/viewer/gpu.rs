//! The face drawn by the export's own wgpu pipeline inside egui: each face is rendered into a
//! texture of the target's size, and an egui-wgpu paint callback shows that texture over the
//! face's rectangle.
//!
//! Why not draw the mesh straight into egui's pass: egui repaints the whole window every frame,
//! so the face shader would run over every displayed pixel of the face every frame, φ moved or
//! not. Rendered offscreen the way the export renders (B copied in once, then only the
//! triangles that change drawn over it, [`FaceRenderer::paint_over_target`]), a φ change costs
//! one uniform write and the face region's triangles at the target's resolution, recorded in
//! the callback's `prepare`; a frame where φ did not move costs nothing but the blit.
//!
//! Why not show the texture as an egui image: on a software rasterizer every fragment pays for
//! both sides of every branch, and egui's fragment shader branches (texture filtering modes,
//! dithering) and blends; the face is most of the window's pixels. [`Blitter`] reads one
//! texel per fragment and writes it.
//!
//! The texture is `Rgba8Unorm` holding sRGB bytes, as egui's own textures do: [`FaceRenderer`]
//! encodes sRGB itself on non-sRGB targets, so the window shows what the export writes.

use std::collections::HashMap;

use egui_wgpu::{CallbackResources, CallbackTrait, RenderState, ScreenDescriptor};

use crate::plan::SynthesisPlan;
use crate::render::{Blitter, FaceRenderer, RenderError};

/// Which face of the window a renderer draws: each has its own uniform buffer and texture, so
/// faces drawn in the same frame at different φ (or in different plans) never share one.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Slot {
    /// The main view.
    Main,
    /// The second method of the side-by-side comparison.
    Compare,
    /// One cell of the six-expression demo (0 … 5, in [`crate::expression::Expression::ALL`]
    /// order).
    Demo(usize),
}

/// The format of the face textures: sRGB bytes, as the window's non-sRGB formats take them.
const FACE_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;

/// One face: its renderer, the texture it renders into, and the blit's bind group for it.
struct FaceView {
    renderer: FaceRenderer,
    view: wgpu::TextureView,
    shown: wgpu::BindGroup,
    /// φ the texture holds (`None`: only B, nothing rendered yet).
    drawn_phi: Option<f32>,
}

/// The faces of the window, kept in egui-wgpu's callback resources.
///
/// The renderers must be reachable from the callback's `prepare` (which gets only the
/// resources) and outlive each frame's callbacks; egui-wgpu's `callback_resources` type map is
/// the place it offers for exactly this.
struct FaceSlots {
    faces: HashMap<Slot, FaceView>,
    /// The blit for the window's format, shared by every face.
    blitter: Blitter,
}

/// Uploads `plan` for `slot`, replacing what the slot drew. The only upload a face ever gets:
/// later frames change φ alone.
pub fn upload(
    render_state: &RenderState,
    slot: Slot,
    plan: &SynthesisPlan,
) -> Result<(), RenderError> {
    let (device, queue) = (&render_state.device, &render_state.queue);
    let renderer = FaceRenderer::new(device, queue, plan, FACE_FORMAT)?;
    let (width, height) = plan.size();
    let size = wgpu::Extent3d { width, height, depth_or_array_layers: 1 };
    let texture = device.create_texture(&wgpu::TextureDescriptor {
        label: Some("viewer face"),
        size,
        mip_level_count: 1,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        format: FACE_FORMAT,
        usage: wgpu::TextureUsages::RENDER_ATTACHMENT
            | wgpu::TextureUsages::TEXTURE_BINDING
            | wgpu::TextureUsages::COPY_DST,
        view_formats: &[wgpu::TextureFormat::Rgba8UnormSrgb],
    });
    // B, once: the pixels that no changing triangle covers. The formats differ only in
    // sRGB-ness, so the bytes are copied as they are.
    let mut encoder = device.create_command_encoder(&wgpu::CommandEncoderDescriptor {
        label: Some("viewer face background"),
    });
    encoder.copy_texture_to_texture(
        renderer.target_texture().as_image_copy(),
        texture.as_image_copy(),
        size,
    );
    queue.submit([encoder.finish()]);
    let view = texture.create_view(&wgpu::TextureViewDescriptor::default());

    let mut egui_renderer = render_state.renderer.write();
    let resources = &mut egui_renderer.callback_resources;
    if resources.get::<FaceSlots>().is_none() {
        let blitter = Blitter::new(device, render_state.target_format);
        resources.insert(FaceSlots { faces: HashMap::new(), blitter });
    }
    if let Some(slots) = resources.get_mut::<FaceSlots>() {
        let shown = slots.blitter.bind(device, &texture);
        slots.faces.insert(slot, FaceView { renderer, view, shown, drawn_phi: None });
    }
    Ok(())
}

/// Frees the renderer and texture of `slot` (a comparison or demo that is switched off).
pub fn release(render_state: &RenderState, slot: Slot) {
    let mut egui_renderer = render_state.renderer.write();
    if let Some(slots) = egui_renderer.callback_resources.get_mut::<FaceSlots>() {
        slots.faces.remove(&slot);
    }
}

/// The paint callback of one face at one φ.
pub struct FaceCallback {
    /// Which face.
    pub slot: Slot,
    /// Expression intensity φ in [0, 1].
    pub phi: f32,
}

impl CallbackTrait for FaceCallback {
    fn prepare(
        &self,
        _device: &wgpu::Device,
        queue: &wgpu::Queue,
        _screen: &ScreenDescriptor,
        encoder: &mut wgpu::CommandEncoder,
        resources: &mut CallbackResources,
    ) -> Vec<wgpu::CommandBuffer> {
        let Some(face) = resources.get_mut::<FaceSlots>().and_then(|s| s.faces.get_mut(&self.slot))
        else {
            return Vec::new();
        };
        if face.drawn_phi.map(f32::to_bits) == Some(self.phi.to_bits()) {
            return Vec::new();
        }
        // φ moved: one uniform write, and the changing triangles drawn over B.
        face.renderer.prepare(queue, self.phi);
        face.renderer.draw_over(encoder, &face.view);
        face.drawn_phi = Some(self.phi);
        Vec::new()
    }

    fn paint(
        &self,
        _info: egui::PaintCallbackInfo,
        pass: &mut wgpu::RenderPass<'static>,
        resources: &CallbackResources,
    ) {
        if let Some(slots) = resources.get::<FaceSlots>()
            && let Some(face) = slots.faces.get(&self.slot)
        {
            slots.blitter.draw(pass, &face.shown);
        }
    }
}

/// Adds the paint callback of `slot` at `phi` over `rect` (points) to `painter`.
pub fn paint_face(painter: &egui::Painter, rect: egui::Rect, slot: Slot, phi: f32) {
    painter.add(egui_wgpu::Callback::new_paint_callback(rect, FaceCallback { slot, phi }));
}
