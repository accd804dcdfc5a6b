//! A sequence's animated GIF, written as its frames come (docs/design.md "Streamed export").
//!
//! - **One palette per sequence**, so that frames do not flicker: NeuQuant (`color_quant`, the
//!   quantizer of image-rs's GIF encoder) trained once on the sequence's key frames (its first,
//!   its strongest and its last, [`palette_frames`]), 256 colours, no dithering (dither noise
//!   would crawl from frame to frame). Each pixel's index is looked up through a table of
//!   64 × 64 × 64 cells, filled on first use, so a frame costs a table read per pixel.
//! - **Scaled** to [`GifOptions::max_side`] (default [`DEFAULT_GIF_SIDE`]): large GIFs are
//!   rarely wanted, and a GIF frame costs per pixel.
//! - **Encoded on the pool**: [`GifFrames::prepare`] scales, maps and LZW-compresses a frame
//!   wherever it runs; [`GifStream::push`] only appends the compressed bytes, in order.
//! - **Forward and back** for a φ sequence: the compressed frames of the way back are kept in an
//!   unnamed temporary file beside the output, not in memory, and copied back in reverse at
//!   the end.

use std::borrow::Cow;
use std::fs::File;
use std::io::{BufWriter, Read as _, Seek as _, SeekFrom, Write as _};
use std::path::Path;
use std::sync::atomic::{AtomicU16, Ordering};

use image::RgbaImage;

use crate::plan::Weights;

/// The longest side of a GIF by default, pixels (`export --gif-size`).
pub const DEFAULT_GIF_SIDE: u32 = 512;
/// NeuQuant's sampling factor at most: 1 learns from every pixel of the key frames, 30 (its
/// largest) from a thirtieth.
const SAMPLE_FACTOR: i32 = 30;
/// Pixels NeuQuant learns from at least (when the key frames have that many): fewer leave
/// some of its 256 colours untrained. Learning runs before the first GIF frame, alone, so it
/// is kept short: 40 000 samples, about 0.1 s (the colour error of tests/cli.rs
/// `the_gif_is_close_to_its_frames` is the check).
const MIN_SAMPLES: usize = 40_000;
/// Bits per channel of the index table's cells.
const CELL_BITS: u32 = 6;
/// A table cell not looked up yet.
const UNSET: u16 = u16::MAX;

/// How a sequence's GIF is made.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GifOptions {
    /// The longest side, pixels (never enlarged).
    pub max_side: u32,
    /// Frame time, hundredths of a second (GIF's unit).
    pub delay_cs: u16,
}

/// The frames whose colours the palette is trained on: the first, the one with the largest
/// summed intensity, and the last (each once).
pub fn palette_frames<F: Weights>(frames: &[F]) -> Vec<usize> {
    let strongest = frames
        .iter()
        .map(|w| w.weights().iter().sum::<f32>())
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .map_or(0, |(i, _)| i);
    let mut keys = vec![0, strongest, frames.len().saturating_sub(1)];
    keys.sort_unstable();
    keys.dedup();
    keys
}

/// The GIF's size for frames of `width`×`height`: the longest side at most `max_side`, the
/// aspect kept, at least 1 pixel a side, and within GIF's 65535.
pub fn gif_size(width: u32, height: u32, max_side: u32) -> (u16, u16) {
    let long = width.max(height).max(1);
    let side = max_side.clamp(1, u32::from(u16::MAX));
    let scale = (side as f64 / long as f64).min(1.0);
    let fit = |v: u32| ((v as f64 * scale).round() as u32).clamp(1, u32::from(u16::MAX)) as u16;
    (fit(width), fit(height))
}

/// What every frame of one GIF shares: its size and palette. `Sync`: frames are prepared on
/// the pool.
pub struct GifFrames {
    size: (u16, u16),
    delay_cs: u16,
    quantizer: color_quant::NeuQuant,
    table: Vec<AtomicU16>,
}

impl GifFrames {
    /// The size and palette of a GIF of frames like `keys` (at full size) under `options`.
    pub fn new(keys: &[RgbaImage], options: &GifOptions) -> GifFrames {
        let (w, h) = keys.first().map_or((1, 1), |k| k.dimensions());
        let size = gif_size(w, h, options.max_side);
        let mut pixels = Vec::new();
        for k in keys {
            pixels.extend_from_slice(scaled(k, size).as_raw());
        }
        if pixels.is_empty() {
            pixels.extend_from_slice(&[0, 0, 0, 255]);
        }
        let factor = (pixels.len() / 4 / MIN_SAMPLES).clamp(1, SAMPLE_FACTOR as usize) as i32;
        let quantizer = color_quant::NeuQuant::new(factor, 256, &pixels);
        let table = (0..1usize << (3 * CELL_BITS)).map(|_| AtomicU16::new(UNSET)).collect();
        GifFrames { size, delay_cs: options.delay_cs, quantizer, table }
    }

    /// The GIF's size.
    pub fn size(&self) -> (u16, u16) {
        self.size
    }

    /// The palette index of an sRGB colour: the NeuQuant colour nearest the centre of its
    /// table cell.
    fn index(&self, p: [u8; 3]) -> u8 {
        let shift = 8 - CELL_BITS;
        let key = ((p[0] as usize >> shift) << (2 * CELL_BITS))
            | ((p[1] as usize >> shift) << CELL_BITS)
            | (p[2] as usize >> shift);
        let Some(cell) = self.table.get(key) else { return 0 };
        match cell.load(Ordering::Relaxed) {
            UNSET => {
                let centre = |v: u8| (v >> shift << shift) | (1 << (shift - 1));
                let rgba = [centre(p[0]), centre(p[1]), centre(p[2]), 255];
                let i = self.quantizer.index_of(&rgba) as u8;
                cell.store(u16::from(i), Ordering::Relaxed);
                i
            }
            i => i as u8,
        }
    }

    /// `frame` (at full size) scaled, mapped to the palette and LZW-compressed: ready for
    /// [`GifStream::push`].
    pub fn prepare(&self, frame: &RgbaImage) -> GifFrame {
        let small = scaled(frame, self.size);
        let indices: Vec<u8> = small.pixels().map(|p| self.index([p[0], p[1], p[2]])).collect();
        let mut f = ::gif::Frame {
            width: self.size.0,
            height: self.size.1,
            delay: self.delay_cs,
            buffer: Cow::Owned(indices),
            ..::gif::Frame::default()
        };
        f.make_lzw_pre_encoded();
        GifFrame(f.buffer.into_owned())
    }
}

/// `image` at `size` (itself when it has that size already), each pixel the average of the
/// frame's pixels it covers ([`super::shrink`]: area sampling, what a palette of 256 colours can
/// show anyway).
fn scaled(image: &RgbaImage, size: (u16, u16)) -> Cow<'_, RgbaImage> {
    super::shrink(image, u32::from(size.0), u32::from(size.1))
}

/// One frame's LZW-compressed indices.
pub struct GifFrame(Vec<u8>);

/// A GIF being written: the frames so far, in order.
pub struct GifStream {
    encoder: ::gif::Encoder<BufWriter<File>>,
    size: (u16, u16),
    delay_cs: u16,
    /// For the way back: every compressed frame so far, and where each lies in the file.
    back: Option<(File, Vec<(u64, usize)>)>,
}

impl GifStream {
    /// Starts the GIF at `path` with the palette of `frames`; the temporary file of the way back
    /// is created in `path`'s folder.
    pub fn create(path: &Path, frames: &GifFrames, ping_pong: bool) -> std::io::Result<GifStream> {
        let file = File::create(path)?;
        let palette = frames.quantizer.color_map_rgb();
        let (w, h) = frames.size;
        let mut encoder = ::gif::Encoder::new(BufWriter::new(file), w, h, &palette)
            .map_err(std::io::Error::other)?;
        encoder.set_repeat(::gif::Repeat::Infinite).map_err(std::io::Error::other)?;
        let back = match ping_pong {
            true => {
                let dir = path.parent().filter(|p| !p.as_os_str().is_empty());
                Some((tempfile::tempfile_in(dir.unwrap_or(Path::new(".")))?, Vec::new()))
            }
            false => None,
        };
        Ok(GifStream { encoder, size: frames.size, delay_cs: frames.delay_cs, back })
    }

    fn write(&mut self, frame: &GifFrame) -> std::io::Result<()> {
        let f = ::gif::Frame {
            width: self.size.0,
            height: self.size.1,
            delay: self.delay_cs,
            buffer: Cow::Borrowed(&frame.0),
            ..::gif::Frame::default()
        };
        self.encoder.write_lzw_pre_encoded_frame(&f).map_err(std::io::Error::other)
    }

    /// Appends the next frame (and keeps it for the way back).
    pub fn push(&mut self, frame: GifFrame) -> std::io::Result<()> {
        self.write(&frame)?;
        if let Some((file, spans)) = &mut self.back {
            let at = file.seek(SeekFrom::End(0))?;
            file.write_all(&frame.0)?;
            spans.push((at, frame.0.len()));
        }
        Ok(())
    }

    /// Writes the way back (for a ping-pong GIF) and the trailer, and flushes the file.
    pub fn finish(mut self) -> std::io::Result<()> {
        if let Some((mut file, spans)) = self.back.take() {
            // Back from the last but one to the second: 0 1 2 3 2 1, then the loop's 0.
            let inner = spans.len().saturating_sub(1);
            for &(at, len) in spans.get(1..inner).unwrap_or(&[]).iter().rev() {
                let mut bytes = vec![0; len];
                file.seek(SeekFrom::Start(at))?;
                file.read_exact(&mut bytes)?;
                self.write(&GifFrame(bytes))?;
            }
        }
        let mut writer = self.encoder.into_inner().map_err(std::io::Error::other)?;
        writer.flush()?;
        writer.get_ref().sync_all()
    }
}
