//! The faces of the viewer's window, drawn by the export's own pipeline inside egui:
//! [`WindowGpu`], the window's GPU as the viewer sees it, without a wgpu type in sight.
//!
//! Each face is rendered into a [`FaceCanvas`] of its plan's size, and an egui-wgpu paint
//! callback shows that texture over the face's rectangle ([`paint_face`]).
//!
//! Why not draw the mesh straight into egui's pass: egui repaints the whole window every frame,
//! so the face shader would run over every displayed pixel of the face every frame, φ moved or
//! not. Rendered offscreen the way the export renders (B copied in once, then only the
//! triangles that change drawn over it, [`FacePipeline::draw_over`]), a φ change costs one
//! uniform write and the face region's triangles at the target's resolution, recorded in the
//! callback's `prepare`; a frame where φ did not move costs nothing but the blit.
//!
//! Why not show the texture as an egui image: on a software rasterizer every fragment pays for
//! both sides of every branch, and egui's fragment shader branches (texture filtering modes,
//! dithering) and blends; the face is most of the window's pixels. [`Blitter`] reads one
//! texel per fragment and writes it.
//!
//! The texture is `Rgba8Unorm` holding sRGB bytes, as egui's own textures do: the face
//! pipeline encodes sRGB itself on non-sRGB targets ([`super::shader_encodes_srgb`]), so the
//! window shows what the export writes.

use std::collections::HashMap;

use egui_wgpu::{CallbackResources, CallbackTrait, RenderState, ScreenDescriptor};

use super::{Blitter, CanvasUse, FaceCanvas, FaceDrawData, FacePipeline, GpuContext, RenderError};
use crate::plan::{MAX_PARTS, Mix, Weights};

/// The format of the face textures: sRGB bytes, as the window's non-sRGB formats take them.
const FACE_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;

/// Which face of the window: the caller's own numbering (the viewer's main view, its
/// comparison, the demo's cells). Each face has its own uniforms and texture, so faces drawn in
/// the same frame at different φ (or of different plans) never share one.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct FaceId(pub u32);

/// The window's GPU: egui-wgpu's render state, the device's [`GpuContext`] (whose face
/// pipelines the window's faces and the viewer's exports share) and the blit of the window's
/// format. Cheap to clone: every part is reference-counted.
#[derive(Clone)]
pub struct WindowGpu {
    render_state: RenderState,
    shared: Shared,
}

/// What every [`WindowGpu`] made from one render state shares, kept in its callback resources
/// so that a second one (a test's, say) builds no second pipeline.
#[derive(Clone)]
struct Shared {
    context: GpuContext,
    /// The blit for the window's format: the faces and the cached side panel.
    blitter: Blitter,
}

impl WindowGpu {
    /// The GPU of a window that egui-wgpu draws (eframe's, or a test harness's).
    pub fn new(render_state: RenderState) -> WindowGpu {
        let mut renderer = render_state.renderer.write();
        let resources = &mut renderer.callback_resources;
        let shared = match resources.get::<Shared>() {
            Some(shared) => shared.clone(),
            None => {
                let (device, queue) = (&render_state.device, &render_state.queue);
                let info = render_state.adapter.get_info();
                let shared = Shared {
                    context: GpuContext::from_device(device.clone(), queue.clone(), info),
                    blitter: Blitter::new(device, render_state.target_format),
                };
                resources.insert(shared.clone());
                shared
            }
        };
        drop(renderer);
        WindowGpu { render_state, shared }
    }

    /// The GPU of the window eframe opens, if eframe draws it with wgpu.
    pub fn from_creation_context(cc: &eframe::CreationContext<'_>) -> Option<WindowGpu> {
        cc.wgpu_render_state.clone().map(WindowGpu::new)
    }

    /// The window's device, for work off the window (the viewer's export).
    pub fn context(&self) -> &GpuContext {
        &self.shared.context
    }

    /// Uploads a plan or a mix (`face`) for face `id`, replacing what that face drew: its
    /// [`FaceDrawData`] and [`FaceCanvas`], drawn with the one face pipeline of the window. The
    /// only upload a face ever gets: later frames change the intensities alone ([`paint_face`]).
    pub fn upload_face<'a>(&self, id: FaceId, face: impl Into<Mix<'a>>) -> Result<(), RenderError> {
        let ctx = &self.shared.context;
        let (device, queue) = (&ctx.device, &ctx.queue);
        let pipeline = ctx.face_pipeline(FACE_FORMAT)?;
        let data = FaceDrawData::new(device, queue, &pipeline, face)?;
        let canvas = FaceCanvas::new(device, queue, &pipeline, &data, CanvasUse::Shown);
        let shown = self.shared.blitter.bind(device, canvas.texture());
        let face = WindowFace { data, canvas, shown, drawn: None };

        let mut renderer = self.render_state.renderer.write();
        let resources = &mut renderer.callback_resources;
        match resources.get_mut::<FaceSlots>() {
            Some(slots) => {
                slots.faces.insert(id, face);
            }
            None => {
                let faces = HashMap::from([(id, face)]);
                resources.insert(FaceSlots {
                    pipeline,
                    blitter: self.shared.blitter.clone(),
                    faces,
                });
            }
        }
        Ok(())
    }

    /// Frees the data and texture of face `id` (a comparison or demo that is switched off).
    pub fn release_face(&self, id: FaceId) {
        let mut renderer = self.render_state.renderer.write();
        if let Some(slots) = renderer.callback_resources.get_mut::<FaceSlots>() {
            slots.faces.remove(&id);
        }
    }

    /// egui-wgpu's render state, for the panel cache's rendering.
    pub(super) fn render_state(&self) -> &RenderState {
        &self.render_state
    }

    /// The blit of the window's format.
    pub(super) fn blitter(&self) -> &Blitter {
        &self.shared.blitter
    }
}

impl std::fmt::Debug for WindowGpu {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("WindowGpu")
            .field("adapter", &self.shared.context.info.name)
            .field("target_format", &self.render_state.target_format)
            .finish_non_exhaustive()
    }
}

impl From<RenderState> for WindowGpu {
    fn from(render_state: RenderState) -> WindowGpu {
        WindowGpu::new(render_state)
    }
}

/// Makes eframe present frames as fast as they come, not at vsync: for measurements, where the
/// frame intervals must be the cost of a frame.
pub fn present_without_vsync(options: &mut eframe::NativeOptions) {
    options.wgpu_options.surface.present_mode = wgpu::PresentMode::AutoNoVsync;
}

/// Adds to `painter` the paint callback that shows face `id` at `weights` (a φ, or one
/// intensity per part of a mix, missing ones 0) over `rect` (points): its texture, drawn at
/// those intensities first where they moved.
pub fn paint_face(painter: &egui::Painter, rect: egui::Rect, id: FaceId, weights: impl Weights) {
    let callback = FaceCallback { id, weights: all_parts(weights), zoomed: None };
    painter.add(egui_wgpu::Callback::new_paint_callback(rect, callback));
}

/// `weights` padded with zeros to [`MAX_PARTS`] (more than that are dropped).
fn all_parts(weights: impl Weights) -> [f32; MAX_PARTS] {
    let mut all = [0.0; MAX_PARTS];
    all.iter_mut().zip(weights.weights()).for_each(|(a, &w)| *a = w);
    all
}

/// The longest side, in pixels, of a face drawn zoomed ([`paint_face_zoomed`]): wgpu refuses a
/// viewport longer than the device's largest texture (8192 by default), and the face's texture
/// has no more detail to show past a few screen pixels per texel anyway.
pub const MAX_ZOOMED_SIDE: f32 = 4096.0;

/// [`paint_face`] zoomed: the face's texture stretched over `face` (points), which may reach
/// past `rect`, the part of the window it shows in; what lies outside `rect` is not drawn.
/// A `face` longer than [`MAX_ZOOMED_SIDE`] pixels is drawn over `rect` instead.
pub fn paint_face_zoomed(
    painter: &egui::Painter,
    rect: egui::Rect,
    face: egui::Rect,
    id: FaceId,
    weights: impl Weights,
) {
    let callback = FaceCallback { id, weights: all_parts(weights), zoomed: Some(face) };
    painter.with_clip_rect(rect).add(egui_wgpu::Callback::new_paint_callback(rect, callback));
}

/// One face: its plan on the GPU, the texture it is drawn into, and the blit's bind group for
/// that texture.
struct WindowFace {
    data: FaceDrawData,
    canvas: FaceCanvas,
    shown: wgpu::BindGroup,
    /// The intensities the texture holds, as bits (`None`: only B, nothing drawn yet).
    drawn: Option<[u32; MAX_PARTS]>,
}

/// The faces of the window, kept in egui-wgpu's callback resources.
///
/// They must be reachable from the callback's `prepare` (which gets only the resources) and
/// outlive each frame's callbacks; egui-wgpu's `callback_resources` type map is the place it
/// offers for exactly this. Inserted with the first face, so that the pipeline is built only
/// when a face is shown.
struct FaceSlots {
    /// The one face pipeline of the window, shared by every face.
    pipeline: FacePipeline,
    /// The blit for the window's format.
    blitter: Blitter,
    faces: HashMap<FaceId, WindowFace>,
}

/// The paint callback of one face at one φ per part.
struct FaceCallback {
    id: FaceId,
    weights: [f32; MAX_PARTS],
    /// Where the whole face is, points, when it reaches past the callback's rectangle.
    zoomed: Option<egui::Rect>,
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
        let Some(FaceSlots { pipeline, faces, .. }) = resources.get_mut::<FaceSlots>() else {
            return Vec::new();
        };
        let Some(face) = faces.get_mut(&self.id) else { return Vec::new() };
        let bits = self.weights.map(f32::to_bits);
        if face.drawn == Some(bits) {
            return Vec::new();
        }
        // φ moved: one uniform write, and the changing triangles drawn over B.
        face.data.set_weights(queue, &self.weights);
        pipeline.draw_over(encoder, &face.data, &face.canvas);
        face.drawn = Some(bits);
        Vec::new()
    }

    fn paint(
        &self,
        info: egui::PaintCallbackInfo,
        pass: &mut wgpu::RenderPass<'static>,
        resources: &CallbackResources,
    ) {
        if let Some(slots) = resources.get::<FaceSlots>()
            && let Some(face) = slots.faces.get(&self.id)
        {
            // egui-wgpu set the viewport to the callback's rectangle (clamped to the window)
            // and the scissor to its clip: a zoomed face takes a viewport of its own, the
            // scissor keeps it inside the rectangle.
            if let Some(z) = self.zoomed {
                let ppp = info.pixels_per_point;
                let (w, h) = (z.width() * ppp, z.height() * ppp);
                if w.max(h) <= MAX_ZOOMED_SIDE {
                    pass.set_viewport(z.min.x * ppp, z.min.y * ppp, w, h, 0.0, 1.0);
                }
            }
            slots.blitter.draw(pass, &face.shown);
        }
    }
}
