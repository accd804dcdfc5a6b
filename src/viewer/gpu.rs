//! The face drawn by the export's own wgpu pipeline inside egui: an egui-wgpu paint callback
//! around [`FaceRenderer`] (egui_demo_app's custom3d_wgpu pattern).
//!
//! Why a paint callback and not an offscreen texture registered with egui: the callback draws
//! straight into egui's render pass, so a φ change costs one 4-byte uniform write and one draw —
//! no extra render target, no copy, no second pass — and egui-wgpu sets the viewport to the
//! callback's rectangle, so scaling to fit is free (the vertex shader maps the target's pixels
//! onto whatever viewport it is given). [`FaceRenderer`] encodes sRGB itself on the window's
//! non-sRGB formats, so the window shows what the export writes.

use std::collections::HashMap;

use egui_wgpu::{CallbackResources, CallbackTrait, RenderState, ScreenDescriptor};

use crate::plan::SynthesisPlan;
use crate::render::{FaceRenderer, RenderError};

/// Which face of the window a renderer draws: each has its own uniform buffer, so faces drawn
/// in the same frame at different φ (or in different plans) never share one.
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

/// The renderers of the window's faces, kept in egui-wgpu's callback resources.
///
/// Because the pipeline must outlive the egui render pass that draws it, it cannot live in the
/// callback (dropped each frame) nor in the app (not reachable from `paint`); egui-wgpu's
/// `callback_resources` type map is the place it offers for exactly this.
#[derive(Default)]
struct FaceSlots(HashMap<Slot, FaceRenderer>);

/// Uploads `plan` for `slot`, replacing what the slot drew. The only upload a face ever gets:
/// later frames change φ alone.
pub fn upload(
    render_state: &RenderState,
    slot: Slot,
    plan: &SynthesisPlan,
) -> Result<(), RenderError> {
    let renderer = FaceRenderer::new(
        &render_state.device,
        &render_state.queue,
        plan,
        render_state.target_format,
    )?;
    let mut egui_renderer = render_state.renderer.write();
    let resources = &mut egui_renderer.callback_resources;
    if resources.get::<FaceSlots>().is_none() {
        resources.insert(FaceSlots::default());
    }
    if let Some(slots) = resources.get_mut::<FaceSlots>() {
        slots.0.insert(slot, renderer);
    }
    Ok(())
}

/// Frees the renderer of `slot` (a comparison or demo that is switched off).
pub fn release(render_state: &RenderState, slot: Slot) {
    let mut egui_renderer = render_state.renderer.write();
    if let Some(slots) = egui_renderer.callback_resources.get_mut::<FaceSlots>() {
        slots.0.remove(&slot);
    }
}

/// The paint callback of one face at one φ.
pub struct FaceCallback {
    /// Which renderer.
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
        _encoder: &mut wgpu::CommandEncoder,
        resources: &mut CallbackResources,
    ) -> Vec<wgpu::CommandBuffer> {
        if let Some(renderer) =
            resources.get_mut::<FaceSlots>().and_then(|s| s.0.get_mut(&self.slot))
        {
            // One uniform write, and only when φ moved.
            renderer.prepare(queue, self.phi);
        }
        Vec::new()
    }

    fn paint(
        &self,
        _info: egui::PaintCallbackInfo,
        pass: &mut wgpu::RenderPass<'static>,
        resources: &CallbackResources,
    ) {
        if let Some(renderer) = resources.get::<FaceSlots>().and_then(|s| s.0.get(&self.slot)) {
            renderer.paint(pass);
        }
    }
}

/// Adds the paint callback of `slot` at `phi` over `rect` (points) to `painter`.
pub fn paint_face(painter: &egui::Painter, rect: egui::Rect, slot: Slot, phi: f32) {
    painter.add(egui_wgpu::Callback::new_paint_callback(rect, FaceCallback { slot, phi }));
}
