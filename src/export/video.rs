//! A sequence's video: H.264 in an MP4 file, written as its frames come (docs/design.md
//! "Streamed export").
//!
//! - **Encoder**: Cisco's OpenH264 (`openh264`, BSD-2-Clause, built from its C++ source with the
//!   crate: nothing to install, no codec download at run time). Constrained baseline profile,
//!   which every player and browser decodes; an IDR frame every [`KEY_INTERVAL`] frames so that
//!   players can seek; the quantizer held within QP 10–18 (the same quality at any size, skin
//!   texture kept), no frame ever skipped, so the video has exactly the sequence's frames.
//! - **Container**: `mp4` (MIT), one video track, `avc1` with the encoder's SPS and PPS, one
//!   sample per frame at a 90 kHz time scale.
//! - **Colour**: RGB to 4:2:0 Y′CbCr with BT.601 limited-range coefficients (the encoder
//!   crate's conversion), signalled in the stream (VUI: BT.709 primaries, which sRGB shares,
//!   BT.601 matrix, limited range), so that players do not guess.
//! - **Size**: 4:2:0 needs even sides: an odd side is padded by repeating its last row or column
//!   (the video is then one pixel wider or taller than the frames). Frames larger than OpenH264
//!   encodes (level 5.2: 3840 × 2160, either way round) are scaled down to fit, never refused.
//! - **Encoded in order**: [`VideoFrames::prepare`] scales, pads and converts a frame wherever it
//!   runs (the rayon pool); [`VideoStream::push`] encodes and appends it, in frame order.

use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

use image::RgbaImage;
use openh264::encoder::{
    ColorPrimaries, Encoder, EncoderConfig, FrameRate, FrameType, IntraFramePeriod,
    MatrixCoefficients, QpRange, RateControlMode, TransferCharacteristics, VuiConfig,
};
use openh264::formats::{RgbaSliceU8, YUVBuffer};

/// The default frame rate of a φ sequence's video (`export --fps`).
pub const DEFAULT_FPS: f32 = 30.0;
/// The largest frame OpenH264 encodes, long side × short side (H.264 level 5.2).
pub const MAX_VIDEO: (u32, u32) = (3840, 2160);
/// Frames between key (IDR) frames: two seconds at 30 fps.
const KEY_INTERVAL: u32 = 60;
/// The quantizer's range. At OpenH264's default (26, with rate control off) a photo's skin
/// loses its fine texture, moles and freckles, which facefuse exists to keep; at 18 and below
/// it keeps them (a 512² crop of the fixture photo: mean CIELab ΔE 1.54 at QP ≤ 16, 1.83 at ≤ 20,
/// 2.02 at ≤ 24 from its PNG). 0 means "the encoder's default" to OpenH264.
const MIN_QP: u8 = 10;
/// See [`MIN_QP`].
const MAX_QP: u8 = 18;
/// The time scale of the track, ticks per second (the usual one for video: 30, 25, 24 and
/// 29.97 fps are whole numbers of ticks).
const TIMESCALE: u32 = 90_000;

/// A video that cannot be written.
#[derive(Debug, thiserror::Error)]
pub enum VideoError {
    /// The encoder or the container failed.
    #[error("{0}")]
    Encode(String),
    /// The file could not be written.
    #[error(transparent)]
    Io(#[from] std::io::Error),
}

impl From<openh264::Error> for VideoError {
    fn from(e: openh264::Error) -> Self {
        VideoError::Encode(format!("H.264 encoder: {e}"))
    }
}

impl From<mp4::Error> for VideoError {
    fn from(e: mp4::Error) -> Self {
        match e {
            mp4::Error::IoError(e) => VideoError::Io(e),
            e => VideoError::Encode(format!("MP4 container: {e}")),
        }
    }
}

/// The video's picture size for frames of `width` × `height`: scaled down to fit [`MAX_VIDEO`]
/// (either way round), then odd sides padded to even. The first pair is the scaled frame.
pub fn video_size(width: u32, height: u32) -> ((u32, u32), (u32, u32)) {
    let (long, short) = (width.max(height).max(1) as f64, width.min(height).max(1) as f64);
    let fit = (MAX_VIDEO.0 as f64 / long).min(MAX_VIDEO.1 as f64 / short).min(1.0);
    let scale = |v: u32| ((v as f64 * fit).floor() as u32).max(1);
    let scaled = (scale(width), scale(height));
    let even = |v: u32| v + v % 2;
    (scaled, (even(scaled.0), even(scaled.1)))
}

/// How the frames of one sequence become video pictures.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct VideoFrames {
    /// The frame scaled (the rendered size where it fits [`MAX_VIDEO`]).
    scaled: (u32, u32),
    /// The picture: `scaled` with odd sides padded.
    picture: (u32, u32),
}

impl VideoFrames {
    /// The pictures of frames of `width` × `height`.
    pub fn new(width: u32, height: u32) -> VideoFrames {
        let (scaled, picture) = video_size(width, height);
        VideoFrames { scaled, picture }
    }

    /// The video's picture size.
    pub fn picture(&self) -> (u32, u32) {
        self.picture
    }

    /// Frame `frame` as the encoder takes it: scaled, padded, in Y′CbCr 4:2:0.
    pub fn prepare(&self, frame: &RgbaImage) -> YUVBuffer {
        let scaled = super::shrink(frame, self.scaled.0, self.scaled.1);
        let (w, h) = self.picture;
        let padded = if scaled.dimensions() == self.picture {
            scaled
        } else {
            let (sw, sh) = scaled.dimensions();
            std::borrow::Cow::Owned(RgbaImage::from_fn(w, h, |x, y| {
                *scaled.get_pixel(x.min(sw - 1), y.min(sh - 1))
            }))
        };
        YUVBuffer::from_rgba8_source(RgbaSliceU8::new(padded.as_raw(), (w as usize, h as usize)))
    }
}

/// A video being written: frames go in one at a time, in order.
pub struct VideoStream {
    encoder: Encoder,
    mp4: mp4::Mp4Writer<BufWriter<File>>,
    /// The track is added with the first frame, whose stream carries the SPS and PPS.
    track: bool,
    picture: (u32, u32),
    ticks: u32,
    frames: u64,
    /// Annex-B bytes of the frame being encoded, reused.
    stream: Vec<u8>,
}

impl VideoStream {
    /// Creates the video file `path` for pictures of `spec` at `fps` frames a second.
    pub fn create(path: &Path, spec: &VideoFrames, fps: f32) -> Result<VideoStream, VideoError> {
        // Buffer-based rate control within QP 10–18: the quantizer, not a bit rate, sets the
        // quality, so it is the same at any size; one picture per frame (the modes that aim
        // at a bit rate may skip frames, and warn on stderr when told not to).
        let config = EncoderConfig::new()
            .max_frame_rate(FrameRate::from_hz(fps))
            .rate_control_mode(RateControlMode::Bufferbased)
            .qp(QpRange::new(MIN_QP, MAX_QP))
            .skip_frames(false)
            .intra_frame_period(IntraFramePeriod::from_num_frames(KEY_INTERVAL))
            .vui(
                VuiConfig::bt601()
                    .color_primaries(ColorPrimaries::Bt709)
                    .transfer_characteristics(TransferCharacteristics::Bt709)
                    .matrix_coefficients(MatrixCoefficients::Smpte170M),
            );
        let api = openh264::OpenH264API::from_source();
        let encoder = Encoder::with_api_config(api, config)?;
        let file = BufWriter::new(File::create(path)?);
        let brand = |s: &str| s.parse::<mp4::FourCC>().map_err(VideoError::from);
        let config = mp4::Mp4Config {
            major_brand: brand("isom")?,
            minor_version: 512,
            compatible_brands: vec![brand("isom")?, brand("iso2")?, brand("avc1")?, brand("mp41")?],
            timescale: 1000,
        };
        let mp4 = mp4::Mp4Writer::write_start(file, &config)?;
        let ticks = (TIMESCALE as f64 / fps.max(0.01) as f64).round().clamp(1.0, 1e9) as u32;
        Ok(VideoStream {
            encoder,
            mp4,
            track: false,
            picture: spec.picture,
            ticks,
            frames: 0,
            stream: Vec::new(),
        })
    }

    /// Encodes picture `yuv` ([`VideoFrames::prepare`]) and appends it.
    pub fn push(&mut self, yuv: &YUVBuffer) -> Result<(), VideoError> {
        let encoded = self.encoder.encode(yuv)?;
        let sync = matches!(encoded.frame_type(), FrameType::IDR | FrameType::I);
        self.stream.clear();
        encoded.write_vec(&mut self.stream);
        // Annex B (start codes) to MP4's length-prefixed NAL units; SPS and PPS go to the track.
        let (mut sps, mut pps, mut sample) = (None, None, Vec::with_capacity(self.stream.len()));
        for unit in openh264::nal_units(&self.stream) {
            let body = strip_start_code(unit);
            match body.first().map(|b| b & 0x1f) {
                Some(7) => sps = Some(body.to_vec()),
                Some(8) => pps = Some(body.to_vec()),
                Some(_) => {
                    sample.extend_from_slice(&(body.len() as u32).to_be_bytes());
                    sample.extend_from_slice(body);
                }
                None => {}
            }
        }
        if !self.track {
            let (Some(sps), Some(pps)) = (sps, pps) else {
                return Err(VideoError::Encode(
                    "H.264 encoder: the first frame carries no SPS and PPS".into(),
                ));
            };
            let avc = mp4::AvcConfig {
                width: self.picture.0 as u16,
                height: self.picture.1 as u16,
                seq_param_set: sps,
                pic_param_set: pps,
            };
            let mut track = mp4::TrackConfig::from(avc);
            track.timescale = TIMESCALE;
            self.mp4.add_track(&track)?;
            self.track = true;
        }
        if sample.is_empty() {
            return Err(VideoError::Encode(format!(
                "H.264 encoder: frame {} came out empty",
                self.frames
            )));
        }
        let frame = mp4::Mp4Sample {
            start_time: self.frames * self.ticks as u64,
            duration: self.ticks,
            rendering_offset: 0,
            is_sync: sync,
            bytes: sample.into(),
        };
        self.mp4.write_sample(1, &frame)?;
        self.frames += 1;
        Ok(())
    }

    /// Writes the index (the `moov` box) and flushes the file.
    pub fn finish(mut self) -> Result<(), VideoError> {
        self.mp4.write_end()?;
        let file = self.mp4.into_writer();
        file.into_inner().map_err(|e| VideoError::Io(e.into_error()))?.sync_all()?;
        Ok(())
    }
}

/// A NAL unit without its Annex-B start code (`00 00 01` or `00 00 00 01`).
fn strip_start_code(unit: &[u8]) -> &[u8] {
    let zeros = unit.iter().take_while(|&&b| b == 0).count();
    match unit.get(zeros) {
        Some(1) if zeros >= 2 => &unit[zeros + 1..],
        _ => unit,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_fit_h264() {
        assert_eq!(video_size(256, 256), ((256, 256), (256, 256)));
        assert_eq!(video_size(255, 101), ((255, 101), (256, 102)));
        assert_eq!(video_size(7680, 4320), ((3840, 2160), (3840, 2160)));
        assert_eq!(video_size(2000, 4000), ((1920, 3840), (1920, 3840)));
        assert_eq!(video_size(4400, 4400), ((2160, 2160), (2160, 2160)));
        assert_eq!(video_size(1, 1), ((1, 1), (2, 2)));
        assert_eq!(strip_start_code(&[0, 0, 0, 1, 0x67, 5]), &[0x67, 5]);
        assert_eq!(strip_start_code(&[0, 0, 1, 0x68]), &[0x68]);
    }

    #[test]
    fn odd_frames_are_padded_with_their_edge() {
        let spec = VideoFrames::new(3, 3);
        assert_eq!(spec.picture(), (4, 4));
        let frame = RgbaImage::from_fn(3, 3, |x, _| image::Rgba([80 * x as u8, 0, 0, 255]));
        let yuv = spec.prepare(&frame);
        use openh264::formats::YUVSource as _;
        assert_eq!(yuv.dimensions(), (4, 4));
        // Column 3 repeats column 2: the same luma.
        let y = yuv.y();
        assert_eq!(y[3], y[2]);
        assert_ne!(y[1], y[2]);
    }
}
