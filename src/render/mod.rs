//! The GPU renderer (docs/design.md "Rendering"): the only module that uses wgpu.
//!
//! A [`SynthesisPlan`] (or a [`Mix`] of several of one target) is uploaded once — B, each part's
//! ratio R′ baked into B's frame (`shaders/bake.wgsl`, [`ratio`]), the mouth's A′, the mesh's
//! vertices and indices — and drawn by `shaders/face.wgsl`, whose vertex shader moves S(0) by each
//! part's displacement times its φ, so a change of the intensities writes the uniforms only. The
//! fragment maths is that of [`crate::render::cpu`], the golden reference and the fallback where
//! no adapter exists.
//!
//! The code that draws is kept apart from the data it draws, as re_renderer keeps a renderer
//! apart from its draw data:
//!
//! - [`GpuContext`]: adapter and device, chosen by [`Backend`]; it keeps the device's face
//!   pipelines.
//! - [`FacePipeline`]: face.wgsl's pipelines (`fs_main` per part count, `fs_background`,
//!   `fs_mouth`, `fs_own_mouth`), bind group layout and sampler for one colour
//!   format, built once per device and format and shared by every face.
//! - [`FaceGeometry`]: what is drawn of a plan (checked vertices, the changing triangles cut
//!   along the mask's edge, their bounds), pure CPU.
//! - [`FaceDrawData`]: one plan or mix uploaded (B, the baked ratio, uniforms, buffers, bind
//!   groups).
//! - [`FaceCanvas`]: a texture of the plan's size holding B, which the face is drawn over; the
//!   offscreen frame and the viewer's face texture alike.
//! - [`OffscreenRenderer`]: frames as images, and streamed sequences for export.
//! - [`WindowGpu`], [`paint_face`], [`PanelTexture`]: the viewer's window (egui-wgpu), behind
//!   an API without wgpu types: faces uploaded by [`FaceId`] and shown by paint callbacks, the
//!   cached side panel.
//! - [`Blitter`]: a texture shown over a pass's viewport (the viewer's faces and panel).
//! - [`FrameRenderer`] / [`render_frames`]: GPU or CPU reference by [`Backend`].

mod blit;
mod canvas;
mod check;
pub mod cpu;
mod device;
mod draw_data;
mod geometry;
mod offscreen;
mod panel;
mod pipeline;
pub mod ratio;
mod split;
mod window;

use image::RgbaImage;
use rayon::prelude::*;

pub use blit::{BLIT_WGSL, Blitter};
pub use canvas::{CanvasUse, FaceCanvas};
pub use device::{Backend, GpuContext, MAX_TEXTURE_ENV, REQUIRE_GPU_ENV, context_for_tests};
pub use draw_data::FaceDrawData;
pub use geometry::FaceGeometry;
pub use offscreen::{OFFSCREEN_FORMAT, OffscreenRenderer, PixelRect, READBACK_RING, RowLayout};
pub use panel::PanelTexture;
pub use pipeline::{FACE_WGSL, FacePipeline, FaceUniforms, FaceVertex, shader_encodes_srgb};
pub use window::{
    FaceId, MAX_ZOOMED_SIDE, WindowGpu, paint_face, paint_face_zoomed, present_without_vsync,
};

use crate::plan::{Mix, SynthesisPlan, Weights};

/// A rendering problem.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// No adapter (no Vulkan/GL driver, or none that wgpu can use).
    #[error(
        "no GPU adapter found (Vulkan or GL): {reason}; on Debian install mesa-vulkan-drivers for \
         the lavapipe CPU driver, or pass --backend cpu"
    )]
    NoAdapter {
        /// What wgpu said.
        reason: String,
    },
    /// The adapter refused the device.
    #[error("the GPU adapter refused a device: {0}")]
    RequestDevice(#[from] wgpu::RequestDeviceError),
    /// A validation or out-of-memory error from wgpu.
    #[error("wgpu: {0}")]
    Wgpu(wgpu::Error),
    /// An image has no pixels.
    #[error("the {what} image is {width}×{height}: it has no pixels")]
    EmptyImage {
        /// Which image.
        what: &'static str,
        /// Its width.
        width: u32,
        /// Its height.
        height: u32,
    },
    /// An image is larger than the device allows.
    #[error("the {what} image is {width}×{height}; the GPU takes at most {max} pixels a side")]
    TextureSize {
        /// Which image.
        what: &'static str,
        /// Its width.
        width: u32,
        /// Its height.
        height: u32,
        /// The device's `max_texture_dimension_2d`.
        max: u32,
    },
    /// A per-vertex array of the plan has the wrong length.
    #[error("the plan's {what} has {got} vertices, its mesh has {expected}")]
    PlanMismatch {
        /// Which array.
        what: &'static str,
        /// Its length.
        got: usize,
        /// The mesh's vertex count (mask weights).
        expected: usize,
    },
    /// A number of the plan that decides what is drawn is infinite or NaN.
    #[error("the plan's {what} is {value}, not a finite number")]
    NotFinite {
        /// Which number.
        what: String,
        /// Its value.
        value: f32,
    },
    /// A triangle names a vertex that does not exist.
    #[error("triangle {triangle} {indices:?} names a vertex past the mesh's {num_vertices}")]
    BadTriangle {
        /// Triangle index.
        triangle: usize,
        /// Its vertices.
        indices: [u32; 3],
        /// The vertex count.
        num_vertices: usize,
    },
    /// Waiting for the device failed (device lost, timeout).
    #[error(transparent)]
    Poll(#[from] wgpu::PollError),
    /// Mapping a readback buffer failed.
    #[error(transparent)]
    Map(#[from] wgpu::BufferAsyncError),
    /// Reading a mapped readback buffer failed.
    #[error(transparent)]
    MapRange(#[from] wgpu::MapRangeError),
    /// The mapping callback of a readback never ran.
    #[error("a readback buffer mapping was lost (device lost?)")]
    MapLost,
    /// The offscreen canvas takes `Rgba8UnormSrgb` or `Rgba8Unorm` only.
    #[error("offscreen frames are Rgba8UnormSrgb or Rgba8Unorm, not {0:?}")]
    UnsupportedFormat(wgpu::TextureFormat),
}

/// Frames of one plan, or of a mix, from the GPU or from the CPU reference renderer, as a
/// [`Backend`] chose.
#[derive(Debug)]
pub enum FrameRenderer<'a> {
    /// wgpu, offscreen.
    Gpu(Box<OffscreenRenderer>),
    /// [`crate::render::cpu::CpuFace`].
    Cpu(Box<cpu::CpuFace<'a>>),
}

impl<'a> FrameRenderer<'a> {
    /// The renderer for a plan or a mix (`face`) on `context`, or the CPU reference where
    /// `context` is `None`; many faces of one run share one device
    /// ([`GpuContext::for_backend`] makes it).
    pub fn new(
        context: Option<&GpuContext>,
        face: impl Into<Mix<'a>>,
    ) -> Result<FrameRenderer<'a>, RenderError> {
        let mix = face.into();
        Ok(match context {
            Some(ctx) => FrameRenderer::Gpu(Box::new(OffscreenRenderer::new(ctx, &mix)?)),
            None => FrameRenderer::Cpu(Box::new(cpu::CpuFace::new(mix)?)),
        })
    }

    /// [`FrameRenderer::new`], falling back to the CPU reference, with a warning, for a face
    /// whose images are larger than the GPU's textures when `backend` is [`Backend::Auto`]
    /// ([`Backend::Gpu`] fails then); the warning names the target `name`. Every sequence
    /// written (`facefuse export`, the viewer's export) gets its renderer here, by the same rule.
    pub fn with_fallback(
        context: Option<&GpuContext>,
        face: impl Into<Mix<'a>>,
        backend: Backend,
        name: &str,
    ) -> Result<FrameRenderer<'a>, RenderError> {
        let mix = face.into();
        match FrameRenderer::new(context, &mix) {
            Err(e @ RenderError::TextureSize { .. }) if backend == Backend::Auto => {
                log::warn!("{e}: {name} renders on the CPU");
                Ok(FrameRenderer::Cpu(Box::new(cpu::CpuFace::new(mix)?)))
            }
            result => result,
        }
    }

    /// Whether frames come from the GPU.
    pub fn is_gpu(&self) -> bool {
        matches!(self, FrameRenderer::Gpu(_))
    }

    /// One frame at `weights`: a φ for a plan, one intensity per part for a mix.
    pub fn render(&mut self, weights: impl Weights) -> Result<RgbaImage, RenderError> {
        match self {
            FrameRenderer::Gpu(r) => r.render(weights),
            FrameRenderer::Cpu(face) => Ok(face.render(weights)),
        }
    }

    /// Frame i at `frames[i]` (a φ each, or a mix's intensities each), each turned into a `T` by
    /// `work` on the rayon pool and handed to `deliver` in order (see
    /// [`OffscreenRenderer::render_sequence`]). On the CPU, as many frames as the pool has
    /// threads are rendered and worked on at a time.
    pub fn render_sequence<F, T, W, D>(
        &mut self,
        frames: &[F],
        work: W,
        mut deliver: D,
    ) -> Result<(), RenderError>
    where
        F: Weights + Sync,
        T: Send,
        W: Fn(usize, RgbaImage) -> T + Sync,
        D: FnMut(usize, T),
    {
        match self {
            FrameRenderer::Gpu(r) => r.render_sequence(frames, work, deliver),
            FrameRenderer::Cpu(face) => {
                let batch = rayon::current_num_threads().max(1);
                for (b, chunk) in frames.chunks(batch).enumerate() {
                    let results: Vec<T> = chunk
                        .par_iter()
                        .enumerate()
                        .map(|(k, w)| work(b * batch + k, face.render(w)))
                        .collect();
                    for (k, t) in results.into_iter().enumerate() {
                        deliver(b * batch + k, t);
                    }
                }
                Ok(())
            }
        }
    }
}

/// Renders every φ with the renderer `backend` asks for (GPU, or the CPU reference as a fallback
/// or by choice); frames in order.
pub fn render_frames(
    backend: Backend,
    plan: &SynthesisPlan,
    phis: &[f32],
) -> Result<Vec<RgbaImage>, RenderError> {
    let context = GpuContext::for_backend(backend)?;
    let mut renderer = FrameRenderer::new(context.as_ref(), plan)?;
    let mut frames = Vec::with_capacity(phis.len());
    renderer.render_sequence(phis, |_, image| image, |_, image| frames.push(image))?;
    Ok(frames)
}
