//! Headless frames: an `Rgba8UnormSrgb` canvas of the plan's size, readback through buffers with
//! rows padded to [`wgpu::COPY_BYTES_PER_ROW_ALIGNMENT`], and a streaming sequence that overlaps
//! GPU work, readback and per-frame CPU work (PNG encoding) on the rayon pool.
//!
//! Only the triangles that change the picture are drawn, and they stay inside one rectangle
//! for every φ (the plan's dirty rectangle, [`PixelRect::covering`]), so only that rectangle is
//! copied back, and the frame is built from it and a CPU copy of B around it: in a photo the face
//! is a small part of the frame.

use std::collections::{BTreeMap, VecDeque};
use std::sync::mpsc;

use glam::Vec2;
use image::RgbaImage;

use super::{CanvasUse, FaceCanvas, FaceDrawData, FacePipeline, GpuContext, RenderError};
use crate::plan::{Mix, Weights};

/// Readback buffers in flight during a sequence: frame i + 2 renders while frame i is copied out
/// and earlier frames are encoded.
pub const READBACK_RING: usize = 3;

/// The colour format of offscreen frames: sRGB, so the hardware encodes on store (docs/design.md).
pub const OFFSCREEN_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8UnormSrgb;

/// Row layout of a readback: `padded` bytes per row in the buffer, `unpadded` in the image.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RowLayout {
    /// Image width × 4.
    pub unpadded: u32,
    /// `unpadded` rounded up to [`wgpu::COPY_BYTES_PER_ROW_ALIGNMENT`] (256).
    pub padded: u32,
    /// Rows.
    pub height: u32,
}

impl RowLayout {
    /// The layout of an RGBA8 image.
    pub fn new(width: u32, height: u32) -> RowLayout {
        let unpadded = width * 4;
        let align = wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;
        RowLayout { unpadded, padded: unpadded.div_ceil(align) * align, height }
    }

    /// Buffer size in bytes.
    pub fn buffer_size(&self) -> u64 {
        u64::from(self.padded) * u64::from(self.height)
    }

    /// Drops the row padding.
    pub fn unpad(&self, padded: &[u8]) -> Vec<u8> {
        let mut out = Vec::with_capacity(self.unpadded as usize * self.height as usize);
        for row in padded.chunks_exact(self.padded as usize).take(self.height as usize) {
            out.extend_from_slice(&row[..self.unpadded as usize]);
        }
        out
    }
}

/// A rectangle of whole pixels: columns `x .. x + width`, rows `y .. y + height`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PixelRect {
    /// First column.
    pub x: u32,
    /// First row.
    pub y: u32,
    /// Columns.
    pub width: u32,
    /// Rows.
    pub height: u32,
}

impl PixelRect {
    /// The whole of a `width`×`height` image.
    pub fn full(width: u32, height: u32) -> PixelRect {
        PixelRect { x: 0, y: 0, width, height }
    }

    /// The pixels of a `width`×`height` image (at least 1×1) whose centres can lie within
    /// `bounds` (min, max in output pixels; docs/design.md: pixel (i, j) has its centre at (i, j)),
    /// with one pixel of margin for a rasterizer that snaps vertices to its sub-pixel grid.
    /// `None` bounds (nothing is drawn) give the top-left pixel: every frame copies something,
    /// so that its readback has a buffer to wait for. Non-finite bounds give the whole image.
    pub fn covering(bounds: Option<(Vec2, Vec2)>, width: u32, height: u32) -> PixelRect {
        let Some((lo, hi)) = bounds else { return PixelRect { x: 0, y: 0, width: 1, height: 1 } };
        if !(lo.is_finite() && hi.is_finite()) {
            return PixelRect::full(width, height);
        }
        // Saturating casts: a face far off the image clamps to its edge.
        let span = |lo: f32, hi: f32, size: u32| {
            let last = i64::from(size) - 1;
            let first = (lo.floor() as i64).saturating_sub(1).clamp(0, last);
            let end = (hi.ceil() as i64).saturating_add(1).clamp(first, last);
            (first as u32, (end - first + 1) as u32)
        };
        let ((x, width), (y, height)) = (span(lo.x, hi.x, width), span(lo.y, hi.y, height));
        PixelRect { x, y, width, height }
    }

    /// Whether pixel (x, y) is inside.
    pub fn contains(&self, x: u32, y: u32) -> bool {
        (self.x..self.x + self.width).contains(&x) && (self.y..self.y + self.height).contains(&y)
    }

    fn origin(&self) -> wgpu::Origin3d {
        wgpu::Origin3d { x: self.x, y: self.y, z: 0 }
    }

    fn extent(&self) -> wgpu::Extent3d {
        wgpu::Extent3d { width: self.width, height: self.height, depth_or_array_layers: 1 }
    }
}

/// One frame submitted and not yet read back.
struct InFlight {
    frame: usize,
    slot: usize,
    submission: wgpu::SubmissionIndex,
    mapped: mpsc::Receiver<Result<(), wgpu::BufferAsyncError>>,
}

/// Renders a plan to images, headless.
#[derive(Debug)]
pub struct OffscreenRenderer {
    ctx: GpuContext,
    pipeline: FacePipeline,
    face: FaceDrawData,
    /// The frame, B where nothing is drawn.
    canvas: FaceCanvas,
    /// B, the pixels outside `dirty`.
    background: RgbaImage,
    /// The rectangle that frames change ([`PixelRect::covering`] the changing triangles).
    dirty: PixelRect,
    /// Rows of `dirty` in a readback buffer.
    rows: RowLayout,
    ring: Vec<wgpu::Buffer>,
}

impl OffscreenRenderer {
    /// Uploads a plan or a mix (`face`) and allocates the canvas ([`OFFSCREEN_FORMAT`]) and
    /// [`READBACK_RING`] readback buffers.
    pub fn new<'a>(
        ctx: &GpuContext,
        face: impl Into<Mix<'a>>,
    ) -> Result<OffscreenRenderer, RenderError> {
        OffscreenRenderer::with_format(ctx, face, OFFSCREEN_FORMAT)
    }

    /// [`OffscreenRenderer::new`] with a canvas of `Rgba8UnormSrgb` (the hardware encodes) or
    /// `Rgba8Unorm` (the shader encodes, as for a window's format; see
    /// [`super::shader_encodes_srgb`]). Both give the same sRGB bytes.
    pub fn with_format<'a>(
        ctx: &GpuContext,
        face: impl Into<Mix<'a>>,
        format: wgpu::TextureFormat,
    ) -> Result<OffscreenRenderer, RenderError> {
        let mix = face.into();
        if !matches!(format, wgpu::TextureFormat::Rgba8UnormSrgb | wgpu::TextureFormat::Rgba8Unorm)
        {
            return Err(RenderError::UnsupportedFormat(format));
        }
        let device = &ctx.device;
        let pipeline = ctx.face_pipeline(format)?;
        let face = FaceDrawData::new(device, &ctx.queue, &pipeline, &mix)?;
        let plan = mix.first();
        let (width, height) = plan.size();
        let dirty = PixelRect::covering(face.changing_bounds(), width, height);
        let rows = RowLayout::new(dirty.width, dirty.height);
        let ring = (0..READBACK_RING)
            .map(|_| {
                device.create_buffer(&wgpu::BufferDescriptor {
                    label: Some("face readback"),
                    size: rows.buffer_size(),
                    usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
                    mapped_at_creation: false,
                })
            })
            .collect();
        let canvas = FaceCanvas::new(device, &ctx.queue, &pipeline, &face, CanvasUse::ReadBack);
        Ok(OffscreenRenderer {
            ctx: ctx.clone(),
            pipeline,
            face,
            canvas,
            background: plan.target.clone(),
            dirty,
            rows,
            ring,
        })
    }

    /// Output size (the target image's).
    pub fn size(&self) -> (u32, u32) {
        self.background.dimensions()
    }

    /// The rectangle that frames can change and that each frame copies back; outside it a
    /// frame is B, byte for byte.
    pub fn dirty_rect(&self) -> PixelRect {
        self.dirty
    }

    /// The uploaded plan (for its φ).
    pub fn face(&self) -> &FaceDrawData {
        &self.face
    }

    /// The pipeline it draws with, shared with every offscreen renderer of its device and
    /// format.
    pub fn pipeline(&self) -> &FacePipeline {
        &self.pipeline
    }

    /// Renders one frame at `weights` (a φ for a plan, one intensity per part for a mix) and
    /// reads it back.
    pub fn render(&mut self, weights: impl Weights) -> Result<RgbaImage, RenderError> {
        let in_flight = self.submit(0, 0, weights.weights())?;
        self.read_back(in_flight)
    }

    /// Renders frame i at `frames[i]` (a φ each, or a mix's intensities each) and hands each, in
    /// order, to `deliver` after `work` has turned it into a `T` on the rayon pool (PNG encoding,
    /// say). Up to [`READBACK_RING`] frames are on the GPU while earlier ones are read back and
    /// worked on, and at most a few frames per rayon thread wait for `work`, so memory stays
    /// bounded.
    ///
    /// Call it from outside the rayon pool: the calling thread blocks on results from it.
    pub fn render_sequence<F, T, W, D>(
        &mut self,
        frames: &[F],
        work: W,
        mut deliver: D,
    ) -> Result<(), RenderError>
    where
        F: Weights,
        T: Send,
        W: Fn(usize, RgbaImage) -> T + Sync,
        D: FnMut(usize, T),
    {
        let max_waiting = 2 * rayon::current_num_threads().max(1);
        let work = &work;
        rayon::in_place_scope(|scope| {
            let (tx, rx) = mpsc::channel::<(usize, T)>();
            let mut in_flight: VecDeque<InFlight> = VecDeque::with_capacity(self.ring.len());
            let mut done: BTreeMap<usize, T> = BTreeMap::new();
            let mut next = 0usize;
            let mut waiting = 0usize;
            let mut accept = |(frame, t): (usize, T), waiting: &mut usize, next: &mut usize| {
                *waiting -= 1;
                done.insert(frame, t);
                while let Some(t) = done.remove(next) {
                    deliver(*next, t);
                    *next += 1;
                }
            };
            let read_oldest = |this: &mut Self, in_flight: &mut VecDeque<InFlight>| {
                let Some(oldest) = in_flight.pop_front() else { return Ok(()) };
                let frame = oldest.frame;
                let image = this.read_back(oldest)?;
                let tx = tx.clone();
                scope.spawn(move |_| {
                    // The receiver lives until every frame is delivered or an error ends the
                    // sequence; after an error the result is not wanted.
                    let _ = tx.send((frame, work(frame, image)));
                });
                Ok::<(), RenderError>(())
            };
            let mut run = |this: &mut Self, in_flight: &mut VecDeque<InFlight>| {
                for (frame, weights) in frames.iter().enumerate() {
                    if in_flight.len() == this.ring.len() {
                        read_oldest(this, in_flight)?;
                        waiting += 1;
                    }
                    while let Ok(result) = rx.try_recv() {
                        accept(result, &mut waiting, &mut next);
                    }
                    while waiting > max_waiting {
                        let Ok(result) = rx.recv() else { break };
                        accept(result, &mut waiting, &mut next);
                    }
                    let slot = frame % this.ring.len();
                    in_flight.push_back(this.submit(frame, slot, weights.weights())?);
                }
                while !in_flight.is_empty() {
                    read_oldest(this, in_flight)?;
                    waiting += 1;
                }
                while waiting > 0 {
                    let Ok(result) = rx.recv() else { break };
                    accept(result, &mut waiting, &mut next);
                }
                Ok(())
            };
            let result = run(self, &mut in_flight);
            if result.is_err() {
                // Leave every readback buffer unmapped, so the renderer stays usable.
                self.abandon(in_flight);
            }
            result
        })
    }

    /// Records and submits frame `frame` into readback slot `slot`: the changing triangles drawn
    /// over the canvas (which holds B elsewhere, as `render::cpu::render` starts from B), the
    /// dirty rectangle of the canvas copied into the slot's buffer; then asks for the mapping.
    fn submit(
        &mut self,
        frame: usize,
        slot: usize,
        weights: &[f32],
    ) -> Result<InFlight, RenderError> {
        let (device, queue) = (&self.ctx.device, &self.ctx.queue);
        // Validation and out-of-memory errors of the frame become a `RenderError` rather than
        // wgpu's uncaptured-error panic.
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let oom = device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
        // Ordered before the submission below, after every earlier one: each frame sees its φ.
        self.face.set_weights(queue, weights);
        let mut encoder = device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("face frame") });
        self.pipeline.draw_over(&mut encoder, &self.face, &self.canvas);
        let buffer = &self.ring[slot];
        encoder.copy_texture_to_buffer(
            wgpu::TexelCopyTextureInfo {
                texture: self.canvas.texture(),
                mip_level: 0,
                origin: self.dirty.origin(),
                aspect: wgpu::TextureAspect::All,
            },
            wgpu::TexelCopyBufferInfo {
                buffer,
                layout: wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(self.rows.padded),
                    rows_per_image: Some(self.rows.height),
                },
            },
            self.dirty.extent(),
        );
        let submission = queue.submit([encoder.finish()]);
        if let Some(error) = pollster::block_on(oom.pop()) {
            drop(scope);
            return Err(RenderError::Wgpu(error));
        }
        if let Some(error) = pollster::block_on(scope.pop()) {
            return Err(RenderError::Wgpu(error));
        }
        let (tx, mapped) = mpsc::channel();
        buffer.map_async(wgpu::MapMode::Read, .., move |result| {
            // The receiver waits in `read_back`; if it is gone the frame was abandoned.
            let _ = tx.send(result);
        });
        Ok(InFlight { frame, slot, submission, mapped })
    }

    /// Waits for frames whose results are no longer wanted and unmaps their buffers.
    fn abandon(&mut self, in_flight: VecDeque<InFlight>) {
        for f in in_flight {
            let _ = self
                .ctx
                .device
                .poll(wgpu::PollType::Wait { submission_index: Some(f.submission), timeout: None });
            if matches!(f.mapped.recv(), Ok(Ok(()))) {
                self.ring[f.slot].unmap();
            }
        }
    }

    /// Waits for a submitted frame and builds the image: B's bytes outside the dirty rectangle,
    /// the rectangle from the frame's buffer. Each byte of the image is written once (not B
    /// copied whole and the rectangle pasted over it), and the rows above the rectangle are
    /// written while the GPU still renders.
    fn read_back(&mut self, in_flight: InFlight) -> Result<RgbaImage, RenderError> {
        let InFlight { slot, submission, mapped, .. } = in_flight;
        let (width, height) = self.size();
        let stride = width as usize * 4;
        let b: &[u8] = &self.background;
        let (x, y) = (self.dirty.x as usize * 4, self.dirty.y as usize);
        let (len, rows) = (self.rows.unpadded as usize, self.rows.height as usize);
        let mut pixels = Vec::with_capacity(b.len());
        pixels.extend_from_slice(&b[..y * stride]);
        self.ctx
            .device
            .poll(wgpu::PollType::Wait { submission_index: Some(submission), timeout: None })?;
        mapped.recv().map_err(|_| RenderError::MapLost)??;
        let buffer = &self.ring[slot];
        {
            let view = buffer.get_mapped_range(..)?;
            for (k, row) in view.chunks_exact(self.rows.padded as usize).take(rows).enumerate() {
                let start = (y + k) * stride;
                pixels.extend_from_slice(&b[start..start + x]);
                pixels.extend_from_slice(&row[..len]);
                pixels.extend_from_slice(&b[start + x + len..start + stride]);
            }
        }
        buffer.unmap();
        pixels.extend_from_slice(&b[(y + rows) * stride..]);
        RgbaImage::from_raw(width, height, pixels).ok_or(RenderError::MapLost)
    }

    /// The whole canvas as the GPU holds it after the frames submitted so far, read back in
    /// full (not the dirty rectangle pasted into B, as frames are): for tests and debugging.
    pub fn read_canvas(&mut self) -> Result<RgbaImage, RenderError> {
        let (device, queue) = (&self.ctx.device, &self.ctx.queue);
        let (width, height) = self.size();
        let rows = RowLayout::new(width, height);
        let buffer = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("face canvas readback"),
            size: rows.buffer_size(),
            usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
            mapped_at_creation: false,
        });
        let mut encoder = device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("face canvas") });
        encoder.copy_texture_to_buffer(
            self.canvas.texture().as_image_copy(),
            wgpu::TexelCopyBufferInfo {
                buffer: &buffer,
                layout: wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(rows.padded),
                    rows_per_image: Some(height),
                },
            },
            PixelRect::full(width, height).extent(),
        );
        let submission = queue.submit([encoder.finish()]);
        let (tx, mapped) = mpsc::channel();
        buffer.map_async(wgpu::MapMode::Read, .., move |result| {
            let _ = tx.send(result);
        });
        device.poll(wgpu::PollType::Wait { submission_index: Some(submission), timeout: None })?;
        mapped.recv().map_err(|_| RenderError::MapLost)??;
        let pixels = rows.unpad(&buffer.get_mapped_range(..)?);
        RgbaImage::from_raw(width, height, pixels).ok_or(RenderError::MapLost)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_are_padded_to_256_bytes_and_unpadded_exactly() {
        let rows = RowLayout::new(301, 3);
        assert_eq!(rows.unpadded, 1204);
        assert_eq!(rows.padded, 1280);
        assert_eq!(RowLayout::new(64, 1).padded, 256);
        let padded: Vec<u8> = (0..rows.buffer_size()).map(|i| (i % 1280 / 5) as u8).collect();
        let out = rows.unpad(&padded);
        assert_eq!(out.len(), 1204 * 3);
        assert_eq!(&out[1204..1208], &padded[1280..1284]);
    }

    #[test]
    fn the_dirty_rect_covers_every_pixel_centre_of_the_bounds_with_a_margin() {
        let b = |x0, y0, x1, y1| Some((Vec2::new(x0, y0), Vec2::new(x1, y1)));
        // Floor and ceiling of the bounds (columns 10..=40, rows 5..=21), one more pixel around.
        let r = PixelRect::covering(b(10.2, 5.5, 40.0, 20.9), 301, 219);
        assert_eq!(r, PixelRect { x: 9, y: 4, width: 33, height: 19 });
        assert!(
            r.contains(9, 4) && r.contains(41, 22) && !r.contains(42, 22) && !r.contains(41, 23)
        );
        // Clipped to the image, a face at the border or off it.
        assert_eq!(
            PixelRect::covering(b(-30.0, 200.0, 5.0, 400.0), 301, 219),
            PixelRect { x: 0, y: 199, width: 7, height: 20 }
        );
        assert_eq!(
            PixelRect::covering(b(500.0, 500.0, 600.0, 600.0), 301, 219),
            PixelRect { x: 300, y: 218, width: 1, height: 1 }
        );
        assert_eq!(
            PixelRect::covering(None, 301, 219),
            PixelRect { x: 0, y: 0, width: 1, height: 1 }
        );
        assert_eq!(
            PixelRect::covering(b(f32::NEG_INFINITY, 0.0, 3.0, 3.0), 301, 219),
            PixelRect::full(301, 219)
        );
    }
}
