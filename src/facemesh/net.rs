//! The two networks, run by `tract` on the CPU: MediaPipe's BlazeFace short-range detector and
//! its Face Mesh (both Apache-2.0, converted once from the `mediapipe` 0.10.14 wheel's TFLite
//! files to ONNX by `models/convert_mediapipe.py`; `models/PROVENANCE.md` says how and checks
//! it). Both are embedded in the binary and loaded once per process, on first use.

use std::sync::{Arc, OnceLock};

use tract_onnx::prelude::*;

/// BlazeFace's input side, pixels.
pub const DETECT_SIDE: usize = 128;
/// BlazeFace's anchors.
pub const ANCHORS: usize = 896;
/// Values per anchor: the box (centre x, y, width, height) and six keypoints (x, y).
pub const ANCHOR_VALUES: usize = 16;
/// The mesh's input side, pixels.
pub const MESH_SIDE: usize = 192;
/// The mesh's points.
pub const MESH_POINTS: usize = 468;

static DETECTOR: &[u8] = include_bytes!("models/face_detection_short_range.onnx");
static MESH: &[u8] = include_bytes!("models/face_landmark.onnx");

type Plan = Arc<TypedRunnableModel>;

/// The networks, ready to run (any thread).
pub struct Networks {
    detector: Plan,
    mesh: Plan,
}

/// A network could not be loaded or run: the embedded file is damaged, or tract failed.
#[derive(Debug, Clone, thiserror::Error)]
#[error("the face mesh's {what} network failed: {why}")]
pub struct NetError {
    what: &'static str,
    why: String,
}

fn load(what: &'static str, bytes: &[u8], side: usize) -> Result<Plan, NetError> {
    let fail = |e: TractError| NetError { what, why: format!("{e:#}") };
    tract_onnx::onnx()
        .model_for_read(&mut std::io::Cursor::new(bytes))
        .and_then(|m| m.with_input_fact(0, f32::fact([1, side, side, 3]).into()))
        .and_then(|m| m.into_optimized())
        .and_then(|m| m.into_runnable())
        .map_err(fail)
}

impl Networks {
    /// The networks, loaded on the first call (about a hundred milliseconds) and shared after.
    pub fn get() -> Result<&'static Networks, NetError> {
        static LOADED: OnceLock<Result<Networks, NetError>> = OnceLock::new();
        LOADED
            .get_or_init(|| {
                Ok(Networks {
                    detector: load("face detector", DETECTOR, DETECT_SIDE)?,
                    mesh: load("face mesh", MESH, MESH_SIDE)?,
                })
            })
            .as_ref()
            .map_err(Clone::clone)
    }

    /// BlazeFace on a 128×128 RGB image (row by row, interleaved, in [-1, 1]): per anchor its
    /// 16 box and keypoint values (input pixels, relative to the anchor) and its score's logit.
    pub fn detect(&self, rgb: &[f32]) -> Result<(Vec<f32>, Vec<f32>), NetError> {
        let out = run(&self.detector, "face detector", rgb, DETECT_SIDE)?;
        let values = values_of(&out, 0, ANCHORS * ANCHOR_VALUES, "face detector")?;
        let logits = values_of(&out, 1, ANCHORS, "face detector")?;
        Ok((values, logits))
    }

    /// The face mesh on a 192×192 RGB crop (row by row, interleaved, in [0, 1]): its 468
    /// points (x, y, z in the crop's pixels; z smaller towards the camera) and the logit of a
    /// face being there.
    pub fn mesh(&self, rgb: &[f32]) -> Result<(Vec<f32>, f32), NetError> {
        let out = run(&self.mesh, "face mesh", rgb, MESH_SIDE)?;
        let points = values_of(&out, 0, MESH_POINTS * 3, "face mesh")?;
        let flag = values_of(&out, 1, 1, "face mesh")?;
        Ok((points, flag[0]))
    }
}

fn run(
    plan: &Plan,
    what: &'static str,
    rgb: &[f32],
    side: usize,
) -> Result<TVec<TValue>, NetError> {
    let fail = |e: TractError| NetError { what, why: format!("{e:#}") };
    let input = Tensor::from_shape(&[1, side, side, 3], rgb).map_err(fail)?;
    plan.run(tvec!(input.into_tvalue())).map_err(fail)
}

fn values_of(
    out: &TVec<TValue>,
    i: usize,
    len: usize,
    what: &'static str,
) -> Result<Vec<f32>, NetError> {
    let fail = |why: String| NetError { what, why };
    let t = out.get(i).ok_or_else(|| fail(format!("output {i} is missing")))?;
    let v = t.to_plain_array_view::<f32>().map_err(|e| fail(format!("{e:#}")))?;
    let v = v.as_slice().ok_or_else(|| fail(format!("output {i} is not contiguous")))?;
    if v.len() != len {
        return Err(fail(format!("output {i} has {} values, not {len}", v.len())));
    }
    Ok(v.to_vec())
}
