//! [`SynthesisPlan`]: everything a renderer needs to draw one target in one expression at any φ,
//! as plain data (no GPU types). Both renderers draw from it: the wgpu pipeline (the product) and
//! [`crate::render::cpu`] (its golden reference).
//!
//! Per vertex: the position at φ = 0 and φ = 1 in output pixels (S(0), S(1); the output is the
//! target image's own frame), and where that vertex sits in the target neutral B and in the sample
//! images A and A'. The barycentric correspondence between those is the warp of Liu et al.

use glam::Vec2;
use image::RgbaImage;

use crate::mesh::FaceMesh;
pub use crate::texture::mask::{DEFAULT_FEATHER, mask_weight};
use mouth::MouthInterior;

/// ε of the ratio (docs/design.md: in both numerator and denominator), in linear light. Hair, brows
/// and pupils are around 0.01–0.05 linear; ε = 0.02 keeps their ratio near 1 instead of letting a
/// small absolute change become a black blotch.
pub const DEFAULT_EPSILON: f32 = 0.02;
/// Ratio clamp: wrinkles and folds darken skin to about half, highlights and teeth brighten it
/// about threefold; beyond [0.2, 5] a ratio is misregistration, not expression.
pub const DEFAULT_RATIO_CLAMP: (f32, f32) = (0.2, 5.0);
/// Prefilter σ in target pixels: about 1/40 of the inter-ocular distance of a 256-pixel
/// canonical face (64 px), enough to hide landmark jitter of a pixel or two while keeping
/// wrinkles (2–4 px wide there).
pub const DEFAULT_SIGMA: f32 = 1.5;
/// The texture options of a plan: the constants of the ratio maths.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct TextureOptions {
    /// ε of the ratio, linear light.
    pub epsilon: f32,
    /// Lower clamp of R.
    pub ratio_min: f32,
    /// Upper clamp of R.
    pub ratio_max: f32,
    /// Mask feather in (0, 1].
    pub feather: f32,
    /// The sample's skin luminance (linear, a robust mean over its cheeks, chin and nose) for the
    /// skin gate ([`crate::texture::mask::skin_gate`]): R fades to 1 where the sample is much
    /// darker than its skin. Measured by the planner; 0 turns the gate off.
    pub skin_luminance: f32,
}

impl Default for TextureOptions {
    fn default() -> Self {
        TextureOptions {
            epsilon: DEFAULT_EPSILON,
            ratio_min: DEFAULT_RATIO_CLAMP.0,
            ratio_max: DEFAULT_RATIO_CLAMP.1,
            feather: DEFAULT_FEATHER,
            skin_luminance: 0.0,
        }
    }
}

/// Everything needed to render one target in one expression at any φ.
#[derive(Clone, Debug)]
pub struct SynthesisPlan {
    /// Triangles and per-vertex mask weights.
    pub mesh: FaceMesh,
    /// S(0): vertex positions at φ = 0, output pixels.
    pub pos0: Vec<Vec2>,
    /// S(1): vertex positions at φ = 1, output pixels.
    pub pos1: Vec<Vec2>,
    /// Vertex positions in the target neutral image B, pixels.
    pub target_pos: Vec<Vec2>,
    /// Vertex positions in the sample neutral image A, pixels.
    pub sample_neutral_pos: Vec<Vec2>,
    /// Vertex positions in the sample expression image A', pixels.
    pub sample_expression_pos: Vec<Vec2>,
    /// B: the target neutral image; also the output's size.
    pub target: RgbaImage,
    /// G_σ * A, sRGB.
    pub sample_neutral: RgbaImage,
    /// G_σ * A', sRGB.
    pub sample_expression: RgbaImage,
    /// Ratio constants.
    pub texture: TextureOptions,
    /// The mouth interior's own rule (`None`: the ratio everywhere, as for `aam`).
    pub mouth: Option<MouthInterior>,
}

impl SynthesisPlan {
    /// Output size: the target image's.
    pub fn size(&self) -> (u32, u32) {
        self.target.dimensions()
    }

    /// Vertex positions at intensity φ: S(φ) = S(0) + φ·(S(1) − S(0)), as the vertex shader lerps.
    pub fn positions(&self, phi: f32) -> Vec<Vec2> {
        self.pos0.iter().zip(&self.pos1).map(|(&a, &b)| a + (b - a) * phi).collect()
    }
}

mod build;
pub mod mix;
pub mod mouth;
pub mod planner;

pub use build::{Method, PlanError, PlanInfo, PlanOptions, Sample, Target, build_with_sample};
pub use mix::{MAX_PARTS, Mix, MixError, Weights};

impl SynthesisPlan {
    /// The mesh as JSON, so that any other tool can reproduce the warp: the triangles as index
    /// triples, the mask weight per vertex, and every shape's vertex positions (0-based pixels of
    /// its own image: S(0) and S(1) in the output, then B, A and A' with their image sizes).
    pub fn mesh_json(&self) -> serde_json::Value {
        let pts = |v: &[Vec2]| v.iter().map(|p| [p.x, p.y]).collect::<Vec<_>>();
        let size = |i: &RgbaImage| [i.width(), i.height()];
        serde_json::json!({
            "format": "facefuse-mesh",
            "version": 1,
            "num_landmarks": self.mesh.num_landmarks,
            "triangles": self.mesh.triangles,
            "mask": self.mesh.mask,
            "shapes": {
                "s0": { "size": size(&self.target), "vertices": pts(&self.pos0) },
                "s1": { "size": size(&self.target), "vertices": pts(&self.pos1) },
                "target_neutral": { "size": size(&self.target), "vertices": pts(&self.target_pos) },
                "sample_neutral": { "size": size(&self.sample_neutral), "vertices": pts(&self.sample_neutral_pos) },
                "sample_expression": { "size": size(&self.sample_expression), "vertices": pts(&self.sample_expression_pos) },
            }
        })
    }
}
