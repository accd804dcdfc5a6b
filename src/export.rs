//! Sequences on disk (docs/design.md "Sequences and export"): frames as PNG named by φ, a contact
//! sheet (one row of frames, as the paper's figure 5), and an animated GIF.

use std::path::{Path, PathBuf};

use image::RgbaImage;

use crate::render::{FrameRenderer, RenderError};

/// φ_i = i / (n − 1), i = 0 … n − 1 (the paper's figure 5: n = 6). One frame is φ = 1.
pub fn phis(num_frames: usize) -> Vec<f32> {
    match num_frames {
        0 => Vec::new(),
        1 => vec![1.0],
        n => (0..n).map(|i| i as f32 / (n - 1) as f32).collect(),
    }
}

/// File name of a frame: `STEM_phi0.200.png`, so that φ can be read from the name.
pub fn frame_name(stem: &str, phi: f32) -> String {
    format!("{stem}_phi{phi:.3}.png")
}

/// File name of a sequence's contact sheet.
pub fn sheet_name(stem: &str) -> String {
    format!("{stem}_sheet.png")
}

/// File name of a sequence's GIF.
pub fn gif_name(stem: &str) -> String {
    format!("{stem}.gif")
}

/// Gap between the frames of a sheet, pixels.
const SHEET_GAP: u32 = 4;
/// GIF frame time: 6 frames then back again in about 2 s.
const GIF_FRAME_MS: u32 = 160;

/// A row of frames at full size: the figure-5 strip.
pub fn sheet(frames: &[RgbaImage]) -> RgbaImage {
    let cell = frames.iter().map(|f| f.width().max(f.height())).max().unwrap_or(1);
    crate::sheet::grid(&[frames.to_vec()], cell, SHEET_GAP)
}

/// An animated GIF that plays the frames forward and back (ping-pong), looping forever.
pub fn gif(frames: &[RgbaImage]) -> std::io::Result<Vec<u8>> {
    use image::codecs::gif::{GifEncoder, Repeat};
    let mut bytes = Vec::new();
    {
        // Speed 10 of 1–30: NeuQuant quality that is indistinguishable on faces at a third of
        // the time of the best setting.
        let mut enc = GifEncoder::new_with_speed(&mut bytes, 10);
        enc.set_repeat(Repeat::Infinite).map_err(std::io::Error::other)?;
        let back = frames.iter().rev().skip(1).take(frames.len().saturating_sub(2));
        for f in frames.iter().chain(back) {
            let delay = image::Delay::from_numer_denom_ms(GIF_FRAME_MS, 1);
            enc.encode_frame(image::Frame::from_parts(f.clone(), 0, 0, delay))
                .map_err(std::io::Error::other)?;
        }
    }
    Ok(bytes)
}

/// What to write for a sequence besides its frames.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SequenceOutputs {
    /// Write the sheet.
    pub sheet: bool,
    /// Write the GIF.
    pub gif: bool,
}

/// Writes the sheet and GIF of a finished sequence into `dir` (frames are written as they come,
/// by [`write_sequence`]). Returns the paths written.
fn write_extras(
    dir: &Path,
    stem: &str,
    frames: &[RgbaImage],
    outputs: SequenceOutputs,
) -> Result<Vec<PathBuf>, ExportError> {
    let mut written = Vec::new();
    let failed = |path: &Path| {
        let path = path.to_path_buf();
        move |source| ExportError::Write { path, source }
    };
    if outputs.sheet && frames.len() > 1 {
        let path = dir.join(sheet_name(stem));
        crate::io::write_png(&path, &sheet(frames)).map_err(failed(&path))?;
        written.push(path);
    }
    if outputs.gif && frames.len() > 1 {
        let path = dir.join(gif_name(stem));
        let bytes = gif(frames).map_err(failed(&path))?;
        crate::io::write_atomic(&path, &bytes).map_err(failed(&path))?;
        written.push(path);
    }
    Ok(written)
}

/// A sequence that could not be written.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    /// Rendering failed.
    #[error(transparent)]
    Render(#[from] RenderError),
    /// A file could not be written.
    #[error("writing {}: {source}", path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
}

/// Renders the frames of `phis` with `renderer` and writes the sequence `stem` into `dir`: each
/// frame as a PNG named by its φ, in order, as soon as it is rendered (PNG encoding runs on the
/// rayon pool while later frames render), then the sheet and GIF `outputs` asks for. `tick` is
/// called once per frame written. Returns the files written, frames first. `facefuse export` and
/// the viewer's export write sequences through here.
pub fn write_sequence(
    renderer: &mut FrameRenderer<'_>,
    dir: &Path,
    stem: &str,
    phis: &[f32],
    outputs: SequenceOutputs,
    tick: &mut dyn FnMut(),
) -> Result<Vec<PathBuf>, ExportError> {
    let frames: Vec<[f32; 1]> = phis.iter().map(|&phi| [phi]).collect();
    let name = |i: usize| frame_name(stem, phis[i]);
    write_frames(renderer, dir, stem, &frames, &name, outputs, tick)
}

/// [`write_sequence`] of a mix: frame i at intensities `frames[i]` (one per part of the
/// renderer's mix), written as `name(i)`.
pub fn write_frames<F: AsRef<[f32]> + Sync>(
    renderer: &mut FrameRenderer<'_>,
    dir: &Path,
    stem: &str,
    frames: &[F],
    name: &dyn Fn(usize) -> String,
    outputs: SequenceOutputs,
    tick: &mut dyn FnMut(),
) -> Result<Vec<PathBuf>, ExportError> {
    let keep = (outputs.sheet || outputs.gif) && frames.len() > 1;
    let mut kept = Vec::with_capacity(if keep { frames.len() } else { 0 });
    let mut written = Vec::with_capacity(frames.len() + 2);
    let mut failure = None;
    renderer.render_mix_sequence(
        frames,
        |_, frame| (crate::io::encode_png(&frame), keep.then_some(frame)),
        |i, (png, frame)| {
            if failure.is_some() {
                return;
            }
            let path = dir.join(name(i));
            match png.and_then(|bytes| crate::io::write_atomic(&path, &bytes)) {
                Ok(()) => {
                    written.push(path);
                    kept.extend(frame);
                    tick();
                }
                Err(source) => failure = Some(ExportError::Write { path, source }),
            }
        },
    )?;
    if let Some(e) = failure {
        return Err(e);
    }
    written.extend(write_extras(dir, stem, &kept, outputs)?);
    Ok(written)
}

/// File name of frame `i` of a timeline: `STEM_f00012.png`, in frame order.
pub fn timeline_frame_name(stem: &str, i: usize) -> String {
    format!("{stem}_f{i:05}.png")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn phis_and_names() {
        assert_eq!(phis(6), vec![0.0, 0.2, 0.4, 0.6, 0.8, 1.0]);
        assert_eq!(phis(1), vec![1.0]);
        assert_eq!(frame_name("s080_happy_fusion", 0.2), "s080_happy_fusion_phi0.200.png");
    }

    #[test]
    fn gif_ping_pongs_and_sheet_is_a_row() {
        let frames: Vec<RgbaImage> = (0..4)
            .map(|i| RgbaImage::from_pixel(10, 6, image::Rgba([i * 60, 0, 0, 255])))
            .collect();
        let bytes = gif(&frames).unwrap();
        use image::AnimationDecoder as _;
        let decoded = image::codecs::gif::GifDecoder::new(std::io::Cursor::new(bytes))
            .unwrap()
            .into_frames()
            .collect_frames()
            .unwrap();
        assert_eq!(decoded.len(), 6); // 0 1 2 3 2 1
        assert_eq!(decoded[4].buffer().dimensions(), (10, 6));
        let s = sheet(&frames);
        assert_eq!(s.dimensions(), (4 * 10 + 5 * SHEET_GAP, 10 + 2 * SHEET_GAP));
    }
}
