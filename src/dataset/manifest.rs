//! The on-disk dataset layout: a `manifest.json` beside image and landmark files.
//!
//! ```text
//! DIR/
//!   manifest.json
//!   s000/neutral.png  s000/neutral.pts
//!   s000/happy.png    s000/happy.pts          (φ = 1, the peak)
//!   s000/happy_0.50.png s000/happy_0.50.pts   (optional intermediate intensities)
//!   …
//! ```
//!
//! ```json
//! {
//!   "format": "facefuse-dataset",
//!   "version": 1,
//!   "landmark_scheme": "ibug68",
//!   "pts_origin": "1",
//!   "frame": "canonical",
//!   "subjects": [
//!     {
//!       "id": "s000",
//!       "neutral": { "image": "s000/neutral.png", "landmarks": "s000/neutral.pts" },
//!       "expressions": { "happy": { "image": "s000/happy.png", "landmarks": "s000/happy.pts" } },
//!       "intensities": { "happy": [ { "phi": 0.5, "image": "s000/happy_0.50.png", "landmarks": "s000/happy_0.50.pts" } ] }
//!     }
//!   ]
//! }
//! ```
//!
//! - `landmark_scheme`: `"ibug68"` (68 points, the regions of docs/design.md) or `"custom"` (any
//!   count, the same for every face; features that need named regions then refuse).
//! - `pts_origin`: `"1"` (iBUG, the default) or `"0"` (dlib); JSON landmark files are always 0-based.
//! - `frame`: `"canonical"` (faces already 256×256 with the eye centres on the canonical pixels) or
//!   `"raw"` (any size and pose; the loader normalizes each face by its eye centres, which needs
//!   the ibug68 scheme).
//! - Paths are relative to the manifest's folder and may not leave it.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::landmarks::pts::Origin;

/// The `format` tag of a manifest.
pub const FORMAT: &str = "facefuse-dataset";
/// The manifest version this build reads and writes.
pub const VERSION: u32 = 1;

/// The manifest as stored.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// Always [`FORMAT`].
    pub format: String,
    /// Always [`VERSION`].
    pub version: u32,
    /// `"ibug68"` or `"custom"`.
    pub landmark_scheme: Scheme,
    /// Origin of the `.pts` files.
    #[serde(default)]
    pub pts_origin: Origin,
    /// Whether faces are already in the canonical frame.
    #[serde(default)]
    pub frame: Frame,
    /// The subjects, each with a unique id.
    pub subjects: Vec<SubjectEntry>,
}

/// Landmark scheme of a dataset.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Scheme {
    /// iBUG 68 points.
    Ibug68,
    /// Any point count, consistent across the dataset.
    Custom,
}

/// Where a dataset's faces sit in their images.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Frame {
    /// 256×256, eye centres on the canonical pixels.
    #[default]
    Canonical,
    /// Any size and pose: normalized on load.
    Raw,
}

/// One subject of the manifest.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SubjectEntry {
    /// Unique id.
    pub id: String,
    /// The neutral face.
    pub neutral: FaceEntry,
    /// Peak (φ = 1) faces by expression name.
    #[serde(default)]
    pub expressions: BTreeMap<String, FaceEntry>,
    /// Optional intermediate intensities by expression name (ground truth for evaluation).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub intensities: BTreeMap<String, Vec<IntensityEntry>>,
}

/// An image and its landmark file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FaceEntry {
    /// Image path, relative to the manifest's folder.
    pub image: String,
    /// Landmark path (`.pts` or `.json`), relative to the manifest's folder.
    pub landmarks: String,
}

/// A face at an intermediate intensity.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IntensityEntry {
    /// Intensity in (0, 1).
    pub phi: f32,
    /// Image path.
    pub image: String,
    /// Landmark path.
    pub landmarks: String,
}
