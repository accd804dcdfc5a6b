//! Sequences on disk (docs/design.md "Sequences"): frames as PNG named by φ, a contact
//! sheet (one row of frames, as the paper's figure 5), an animated GIF and an MP4 video, every
//! output fed frame by frame as the frames render.

pub mod gif;
pub mod video;

use std::path::{Path, PathBuf};

use image::RgbaImage;

use crate::plan::Weights;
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

/// File name of a sequence's video.
pub fn video_name(stem: &str) -> String {
    format!("{stem}.mp4")
}

/// Gap between the frames of a sheet, pixels.
const SHEET_GAP: u32 = 4;
/// The longest side of a sheet's cell, pixels: frames larger than this are scaled down (the
/// built-in faces, 256², keep their size).
pub const SHEET_CELL: u32 = 256;
/// Frames a sheet shows at most: a longer sequence shows this many, evenly spaced, the first
/// and the last among them.
pub const SHEET_FRAMES: usize = 24;
/// Cells in a row of a sheet.
const SHEET_COLUMNS: usize = 12;

/// The frames of an `n`-frame sequence that its sheet shows (see [`SHEET_FRAMES`]).
pub fn sheet_frames(n: usize) -> Vec<usize> {
    if n <= SHEET_FRAMES {
        return (0..n).collect();
    }
    let last = (n - 1) as f64;
    (0..SHEET_FRAMES)
        .map(|k| (k as f64 * last / (SHEET_FRAMES - 1) as f64).round() as usize)
        .collect()
}

/// A frame as a sheet shows it: scaled down to [`SHEET_CELL`] on its longest side.
pub fn sheet_cell(frame: &RgbaImage) -> RgbaImage {
    let (w, h) = frame.dimensions();
    let long = w.max(h).max(1);
    if long <= SHEET_CELL {
        return frame.clone();
    }
    let fit = |v: u32| ((v as u64 * SHEET_CELL as u64 / long as u64) as u32).max(1);
    shrink(frame, fit(w), fit(h)).into_owned()
}

/// `image` scaled down to `width` × `height` (itself when it has that size), each pixel about
/// the average of the pixels it covers. Fast: first a box reduction by the whole factor k the
/// sizes allow (each pixel the integer mean of k × k pixels; a remainder of fewer than k rows
/// or columns at the far edges is left out), then `imageops::thumbnail`'s area sampling for
/// what is left of the ratio, on k² times fewer pixels. A 1024² frame to 512² is the box
/// reduction alone, about ten times faster than `thumbnail` of the whole frame.
pub fn shrink(image: &RgbaImage, width: u32, height: u32) -> std::borrow::Cow<'_, RgbaImage> {
    use std::borrow::Cow;
    let (w, h) = (width.max(1), height.max(1));
    if image.dimensions() == (w, h) {
        return Cow::Borrowed(image);
    }
    let k = (image.width() / w).min(image.height() / h).max(1);
    let reduced = if k > 1 { Cow::Owned(box_reduce(image, k)) } else { Cow::Borrowed(image) };
    if reduced.dimensions() == (w, h) {
        reduced
    } else {
        Cow::Owned(image::imageops::thumbnail(reduced.as_ref(), w, h))
    }
}

/// `image` reduced by `k` a side: each pixel the rounded mean of a k × k block.
fn box_reduce(image: &RgbaImage, k: u32) -> RgbaImage {
    let (w, h) = (image.width() / k, image.height() / k);
    let stride = image.width() as usize * 4;
    let (k, area) = (k as usize, k * k);
    let mut out = vec![0u8; w as usize * h as usize * 4];
    let mut sums = vec![[0u32; 4]; w as usize];
    // n / area without a division per channel: n · ⌈2³²/area⌉ / 2³² is exact for n < 2³²/area,
    // which holds for every sum of k × k bytes while k² < 4096.
    let reciprocal = (1u64 << 32) / u64::from(area) + 1;
    let divide = |n: u32| match area < 4096 {
        true => ((u64::from(n) * reciprocal) >> 32) as u8,
        false => (n / area) as u8,
    };
    for (row, band) in out.chunks_exact_mut(w as usize * 4).zip(image.as_raw().chunks(stride * k)) {
        sums.fill([0; 4]);
        for line in band.chunks_exact(stride) {
            for (sum, block) in sums.iter_mut().zip(line.chunks_exact(4 * k)) {
                for px in block.chunks_exact(4) {
                    sum[0] += u32::from(px[0]);
                    sum[1] += u32::from(px[1]);
                    sum[2] += u32::from(px[2]);
                    sum[3] += u32::from(px[3]);
                }
            }
        }
        for (o, s) in row.chunks_exact_mut(4).zip(&sums) {
            for c in 0..4 {
                o[c] = divide(s[c] + area / 2);
            }
        }
    }
    RgbaImage::from_raw(w, h, out).unwrap_or_else(|| RgbaImage::new(w, h))
}

/// The sheet of `cells` ([`sheet_cell`]s): rows of up to 12, the figure-5 strip for 6 frames.
pub fn sheet(cells: &[RgbaImage]) -> RgbaImage {
    let cell = cells.iter().map(|f| f.width().max(f.height())).max().unwrap_or(1);
    let rows: Vec<Vec<RgbaImage>> = cells.chunks(SHEET_COLUMNS).map(<[_]>::to_vec).collect();
    crate::sheet::grid(&rows, cell, SHEET_GAP)
}

/// How a sequence plays in its GIF.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Pace {
    /// Frame time, hundredths of a second.
    pub delay_cs: u16,
    /// Forward then back (φ from 0 to 1 and down again), or forward only.
    pub ping_pong: bool,
}

impl Pace {
    /// A φ sequence: 160 ms a frame (6 frames up and back in about 2 s), forward and back.
    pub const PHI: Pace = Pace { delay_cs: 16, ping_pong: true };

    /// A timeline at `fps`: forward only, each frame 100/fps hundredths of a second, rounded,
    /// and at least 2 (players show shorter GIF frames at 10).
    pub fn at_fps(fps: f32) -> Pace {
        let cs = (100.0 / fps.max(0.01)).round().clamp(2.0, f32::from(u16::MAX));
        Pace { delay_cs: cs as u16, ping_pong: false }
    }
}

/// What to write for a sequence besides its frames.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SequenceOutputs {
    /// Write the contact sheet.
    pub sheet: bool,
    /// Write the GIF, its longest side at most this many pixels.
    pub gif: Option<u32>,
    /// Write the video (forward, each frame once) at this many frames a second.
    pub video: Option<f32>,
}

impl SequenceOutputs {
    /// Frames only.
    pub const FRAMES: SequenceOutputs = SequenceOutputs { sheet: false, gif: None, video: None };
    /// The sheet and the GIF at its default size, as `facefuse export` writes them by default.
    pub const ALL: SequenceOutputs =
        SequenceOutputs { sheet: true, gif: Some(gif::DEFAULT_GIF_SIDE), video: None };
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
    /// The video could not be encoded.
    #[error("writing the video {}: {message}", path.display())]
    Video {
        /// The file.
        path: PathBuf,
        /// What the encoder or the container said.
        message: String,
    },
}

impl ExportError {
    /// The error of writing the video `path`.
    fn video(path: &Path, e: video::VideoError) -> ExportError {
        match e {
            video::VideoError::Io(source) => {
                ExportError::Write { path: path.to_path_buf(), source }
            }
            video::VideoError::Encode(message) => {
                ExportError::Video { path: path.to_path_buf(), message }
            }
        }
    }
}

/// Renders the frames of `phis` with `renderer` and writes the sequence `stem` into `dir` (see
/// [`write_frames`]): frames named by their φ, the GIF forward and back. `facefuse export`
/// and the viewer's export write sequences through here.
pub fn write_sequence(
    renderer: &mut FrameRenderer<'_>,
    dir: &Path,
    stem: &str,
    phis: &[f32],
    outputs: SequenceOutputs,
    tick: &mut dyn FnMut(),
) -> Result<Vec<PathBuf>, ExportError> {
    let name = |i: usize| frame_name(stem, phis[i]);
    let frames = Frames { weights: phis, name: &name, pace: Pace::PHI };
    write_frames(renderer, dir, stem, &frames, outputs, tick)
}

/// The frames of a sequence: intensities (one per part of the renderer's mix), names, pace.
pub struct Frames<'a, F> {
    /// Frame i at intensities `weights[i]`.
    pub weights: &'a [F],
    /// The file name of frame i.
    pub name: &'a dyn Fn(usize) -> String,
    /// How the GIF plays them.
    pub pace: Pace,
}

/// Renders `frames` with `renderer` and writes the sequence `stem` into `dir`, streamed: each
/// frame is encoded on the rayon pool while later frames render (its PNG, its sheet cell if
/// the sheet shows it, its GIF frame, its video picture) and written in order as soon as it is
/// ready; the sheet keeps only its cells, the GIF only a file of its way back and the video
/// only its encoder's reference frames, so memory does not grow with the number of frames.
/// `tick` is called once per frame written. Returns the files written, frames first.
pub fn write_frames<F: Weights + Sync>(
    renderer: &mut FrameRenderer<'_>,
    dir: &Path,
    stem: &str,
    frames: &Frames<'_, F>,
    outputs: SequenceOutputs,
    tick: &mut dyn FnMut(),
) -> Result<Vec<PathBuf>, ExportError> {
    let n = frames.weights.len();
    let failed = |path: &Path| {
        let path = path.to_path_buf();
        move |source| ExportError::Write { path, source }
    };
    let shown = if outputs.sheet && n > 1 { sheet_frames(n) } else { Vec::new() };
    let gif_path = dir.join(gif_name(stem));
    let gif = match outputs.gif {
        Some(max_side) if n > 1 => {
            let keys = gif::palette_frames(frames.weights)
                .into_iter()
                .map(|k| renderer.render(&frames.weights[k]))
                .collect::<Result<Vec<_>, _>>()?;
            let options = gif::GifOptions { max_side, delay_cs: frames.pace.delay_cs };
            let spec = gif::GifFrames::new(&keys, &options);
            let stream = gif::GifStream::create(&gif_path, &spec, frames.pace.ping_pong)
                .map_err(failed(&gif_path))?;
            Some((spec, stream))
        }
        _ => None,
    };
    let (spec, mut stream) = gif.unzip();
    let video_path = dir.join(video_name(stem));
    let video_fps = outputs.video.filter(|_| n > 1);
    // Created with the first frame, whose size it takes.
    let mut video: Option<video::VideoStream> = None;
    let mut cells = Vec::with_capacity(shown.len());
    let mut written = Vec::with_capacity(n + 3);
    let mut failure = None;
    renderer.render_sequence(
        frames.weights,
        |i, frame| {
            let cell = shown.binary_search(&i).is_ok().then(|| sheet_cell(&frame));
            let gif = spec.as_ref().map(|s| s.prepare(&frame));
            let picture = video_fps.map(|_| {
                let spec = video::VideoFrames::new(frame.width(), frame.height());
                (spec, spec.prepare(&frame))
            });
            (crate::io::encode_png(&frame), cell, gif, picture)
        },
        |i, (png, cell, gif, picture)| {
            if failure.is_some() {
                return;
            }
            let path = dir.join((frames.name)(i));
            match png.and_then(|bytes| crate::io::write_atomic(&path, &bytes)) {
                Ok(()) => written.push(path),
                Err(source) => return failure = Some(ExportError::Write { path, source }),
            }
            cells.extend(cell);
            if let (Some(s), Some(g)) = (&mut stream, gif)
                && let Err(e) = s.push(g)
            {
                return failure = Some(ExportError::Write { path: gif_path.clone(), source: e });
            }
            if let (Some(fps), Some((spec, yuv))) = (video_fps, picture) {
                let pushed = match &mut video {
                    Some(v) => v.push(&yuv),
                    None => video::VideoStream::create(&video_path, &spec, fps)
                        .and_then(|v| video.insert(v).push(&yuv)),
                };
                if let Err(e) = pushed {
                    return failure = Some(ExportError::video(&video_path, e));
                }
            }
            tick();
        },
    )?;
    if let Some(e) = failure {
        return Err(e);
    }
    if !cells.is_empty() {
        let path = dir.join(sheet_name(stem));
        crate::io::write_png(&path, &sheet(&cells)).map_err(failed(&path))?;
        written.push(path);
    }
    if let Some(s) = stream {
        s.finish().map_err(failed(&gif_path))?;
        written.push(gif_path);
    }
    if let Some(v) = video {
        v.finish().map_err(|e| ExportError::video(&video_path, e))?;
        written.push(video_path);
    }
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
    fn long_sequences_show_24_frames_on_their_sheet() {
        assert_eq!(sheet_frames(3), vec![0, 1, 2]);
        let picks = sheet_frames(301);
        assert_eq!(picks.len(), SHEET_FRAMES);
        assert_eq!((picks[0], picks[23]), (0, 300));
        assert!(picks.windows(2).all(|w| w[0] < w[1]));
        let big = RgbaImage::new(1024, 512);
        assert_eq!(sheet_cell(&big).dimensions(), (256, 128));
        assert_eq!(Pace::at_fps(30.0).delay_cs, 3);
        assert_eq!(Pace::at_fps(100.0).delay_cs, 2);
    }

    #[test]
    fn shrinking_averages_what_each_pixel_covers() {
        // A 2 × 2 checker of 0 and 255 per pixel: every 2 × 2 block averages to 128.
        let checker = RgbaImage::from_fn(8, 6, |x, y| {
            let v = if (x + y) % 2 == 0 { 255 } else { 0 };
            image::Rgba([v, v, 255 - v, 255])
        });
        let half = shrink(&checker, 4, 3);
        assert_eq!(half.dimensions(), (4, 3));
        assert!(half.pixels().all(|p| p.0 == [128, 128, 128, 255]), "{:?}", half.get_pixel(0, 0));
        // A ratio that is not whole: the box reduction, then area sampling of the rest.
        let ramp = RgbaImage::from_fn(30, 20, |x, _| image::Rgba([(x * 8) as u8, 0, 0, 255]));
        let small = shrink(&ramp, 8, 5);
        assert_eq!(small.dimensions(), (8, 5));
        let reds: Vec<u8> = (0..8).map(|x| small.get_pixel(x, 2)[0]).collect();
        assert!(reds.windows(2).all(|w| w[0] < w[1]), "{reds:?}");
        let thumb = image::imageops::thumbnail(&ramp, 8, 5);
        for x in 0..8 {
            let d = i32::from(small.get_pixel(x, 2)[0]) - i32::from(thumb.get_pixel(x, 2)[0]);
            assert!(
                d.abs() <= 12,
                "column {x}: {} against thumbnail's {}",
                small.get_pixel(x, 2)[0],
                thumb.get_pixel(x, 2)[0]
            );
        }
        assert!(matches!(shrink(&ramp, 30, 20), std::borrow::Cow::Borrowed(_)));
    }

    /// The sequence's files, streamed: frames, a row sheet, a GIF that ping-pongs (φ) or plays
    /// forward (a timeline) and is close to the frames.
    #[test]
    fn sequences_stream_frames_sheet_and_gif() {
        use image::AnimationDecoder as _;
        let plan = crate::test_plan::test_plan(40, 30);
        let mut renderer = FrameRenderer::new(None, &plan).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let phis = phis(4);
        let files =
            write_sequence(&mut renderer, dir.path(), "t", &phis, SequenceOutputs::ALL, &mut || {})
                .unwrap();
        let names: Vec<String> =
            files.iter().map(|p| p.file_name().unwrap().to_string_lossy().into_owned()).collect();
        assert_eq!(names[4..], ["t_sheet.png".to_string(), "t.gif".to_string()]);
        let sheet = image::open(dir.path().join("t_sheet.png")).unwrap();
        assert_eq!((sheet.width(), sheet.height()), (4 * 40 + 5 * SHEET_GAP, 40 + 2 * SHEET_GAP));
        let read = |name: &str| {
            let file = std::fs::File::open(dir.path().join(name)).unwrap();
            image::codecs::gif::GifDecoder::new(std::io::BufReader::new(file))
                .unwrap()
                .into_frames()
                .collect_frames()
                .unwrap()
        };
        let decoded = read("t.gif");
        assert_eq!(decoded.len(), 6); // 0 1 2 3 2 1
        let pngs: Vec<RgbaImage> =
            files[..4].iter().map(|f| image::open(f).unwrap().to_rgba8()).collect();
        // Mean RGB difference, codes (GIF has no partial alpha; the test image's is not 255).
        let rgb_diff = |a: &RgbaImage, b: &RgbaImage| {
            let d = a.pixels().zip(b.pixels());
            d.map(|(p, q)| (0..3).map(|c| p[c].abs_diff(q[c]) as f64).sum::<f64>()).sum::<f64>()
                / (3 * a.width() * a.height()) as f64
        };
        for (k, i) in [0, 1, 2, 3, 2, 1].into_iter().enumerate() {
            let gif = decoded[k].buffer();
            assert_eq!(gif.dimensions(), (40, 30));
            // Near its frame, and nearer it than any other frame. The test image's blue is
            // uniform noise over 120 codes, which 256 colours round coarsely (measured: 9.7
            // codes on average); faces are measured in tests/cli.rs.
            let own = rgb_diff(&pngs[i], gif);
            assert!(own < 12.0, "GIF frame {k} is {own} codes from frame {i}");
            for (j, other) in pngs.iter().enumerate().filter(|(j, _)| *j != i) {
                assert!(own < rgb_diff(other, gif), "GIF frame {k} is nearer frame {j} than {i}");
            }
        }

        let weights = [[0.0f32], [0.5], [1.0]];
        let name = |i: usize| format!("f{i}.png");
        let frames = Frames { weights: &weights, name: &name, pace: Pace::at_fps(25.0) };
        let outputs = SequenceOutputs { sheet: false, gif: Some(20), video: None };
        write_frames(&mut renderer, dir.path(), "u", &frames, outputs, &mut || {}).unwrap();
        let forward = read("u.gif");
        assert_eq!(forward.len(), 3);
        assert_eq!(forward[0].buffer().dimensions(), (20, 15));
        assert_eq!(forward[0].delay().numer_denom_ms(), (40, 1));
        assert!(!dir.path().join("u_sheet.png").exists());
    }
}
