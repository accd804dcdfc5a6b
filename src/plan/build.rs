//! Building a [`SynthesisPlan`] for each method: where S(0) and S(1) come from and which sample
//! provides the ratio image.

use std::fmt;

use glam::{Vec2, Vec3};
use image::RgbaImage;

use super::mouth::{self, MouthChoice, MouthFill, MouthInterior};
use super::{SynthesisPlan, TextureOptions};
use crate::expression::Expression;
use crate::landmarks::turn::HeadTurn;
use crate::landmarks::{Shape, ibug68};
use crate::mesh::{FaceMesh, MeshError};
use crate::model::{ExpressionMethod, Model, ModelError, ResidualRule, ShapePair};
use crate::shape::procrustes::align_similarity;
use crate::texture::prefilter::gaussian_blur;
use crate::texture::sample::sample_rgb;
use crate::texture::{color, mask};

/// A synthesis method: a name users can pass.
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// The paper: two-step shape (eqs. 2–3), ratio image of the shape-nearest sample (eq. 5).
    Fusion,
    /// Liu et al. 2001: one fixed sample for every target; geometry by transferring the sample's
    /// landmark displacement A → A' into the target's frame; ratio image of that sample.
    Eri,
    /// The global linear shape (eq. 1) with the fusion texture: isolates the shape model.
    Linear,
    /// The two-step shape with no ratio (R = 1): isolates the texture.
    Warp,
    /// Abboud et al. 2004: appearance model (ASM + texture PCA), linear expression model in
    /// parameter space (eq. 1); see [`crate::aam`].
    Aam,
}

impl Method {
    /// The methods whose φ = 0 frame is the input photo, in the order of the docs. [`Method::Aam`]
    /// is left out: its every frame is the appearance model's reconstruction (see [`crate::aam`]).
    pub const PHOTO_AT_ZERO: [Method; 4] =
        [Method::Fusion, Method::Eri, Method::Linear, Method::Warp];
    /// Every method, the AAM baseline included (what the viewer offers).
    pub const EVERY: [Method; 5] =
        [Method::Fusion, Method::Eri, Method::Linear, Method::Warp, Method::Aam];

    /// The name used on the command line and in files.
    pub fn name(self) -> &'static str {
        match self {
            Method::Fusion => "fusion",
            Method::Eri => "eri",
            Method::Linear => "linear",
            Method::Warp => "warp",
            Method::Aam => "aam",
        }
    }
}

impl fmt::Display for Method {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// How to build a plan.
#[derive(Clone, Debug, PartialEq)]
pub struct PlanOptions {
    /// The method.
    pub method: Method,
    /// The expression.
    pub expression: Expression,
    /// Prefilter σ in target pixels (scaled by the sample-to-target face size for A and A').
    pub sigma: f32,
    /// Ratio constants.
    pub texture: TextureOptions,
    /// Whether the target keeps its own shape detail.
    pub residual: ResidualRule,
    /// The fixed sample of `eri` (a training subject id); `None`: the default, the training
    /// subject nearest the mean shape (the most average face), the same for every target.
    pub eri_sample: Option<String>,
    /// Which mouth the interior takes.
    pub mouth: MouthChoice,
    /// Whether the ratio is gated to the sample's skin (docs/design.md "The skin gate"): on for
    /// a sample pair; the `aam` method's reconstructions, which are the target's own face, go
    /// without.
    pub skin_gate: bool,
}

impl PlanOptions {
    /// Defaults for a method and expression.
    pub fn new(method: Method, expression: Expression) -> PlanOptions {
        PlanOptions {
            method,
            expression,
            sigma: super::DEFAULT_SIGMA,
            texture: TextureOptions::default(),
            residual: ResidualRule::Keep,
            eri_sample: None,
            mouth: MouthChoice::Auto,
            skin_gate: true,
        }
    }
}

/// The face to synthesize: its neutral image B and landmarks (its own pixels).
#[derive(Clone, Debug)]
pub struct Target {
    /// Training subject id when the target is one (it is then never its own sample).
    pub id: Option<String>,
    /// B.
    pub image: RgbaImage,
    /// Its 68 landmarks.
    pub landmarks: Shape,
}

/// A sample pair: A (neutral) and A' (the expression) with landmarks.
#[derive(Clone, Debug)]
pub struct Sample {
    /// Name for messages (a subject id or a file).
    pub id: String,
    /// A.
    pub neutral: RgbaImage,
    /// A's landmarks.
    pub neutral_landmarks: Shape,
    /// A'.
    pub expression: RgbaImage,
    /// A''s landmarks.
    pub expression_landmarks: Shape,
}

/// What a plan was built from, for logs, file names and the viewer.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct PlanInfo {
    /// The method.
    pub method: Method,
    /// The expression.
    pub expression: Expression,
    /// The sample that gave the ratio image (`None` for `warp`).
    pub sample: Option<String>,
    /// Paper eq. (5) distance of the sample, when chosen by shape.
    pub distance: Option<f64>,
    /// The part of the expression kept: 1, or less when S(1) would fold a triangle and was
    /// pulled back (see [`PlanInfo::warnings`]).
    pub extent: f32,
    /// What was repaired.
    pub warnings: Vec<String>,
    /// S(0) and S(1) of the landmarks, target pixels.
    pub shapes: ShapePair,
}

/// A plan that cannot be built.
#[derive(Debug, thiserror::Error)]
pub enum PlanError {
    /// The shape model refused.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// The mesh of the target or a sample is unusable.
    #[error("{what}: {source}")]
    Mesh {
        /// Which face.
        what: String,
        /// The problem.
        source: MeshError,
    },
    /// A face turned further than facefuse goes, refused before any plan work.
    #[error(
        "the face is turned about {degrees:.0}° to the {side} (estimated from {by}): \
         facefuse synthesizes faces turned up to about {limit:.0}°; a more frontal photo of the \
         face will work"
    )]
    TurnedTooFar {
        /// The estimated yaw, degrees (unsigned).
        degrees: f32,
        /// Which way, in the image: "image's left" or "image's right".
        side: &'static str,
        /// The turn facefuse goes to, degrees.
        limit: f32,
        /// What the turn was read from: "its landmarks" or "the face mesh's pose".
        by: &'static str,
    },
    /// A turned face whose mesh still folds (against a frontal sample, or its own landmarks
    /// crossing): said in degrees, not by triangle.
    #[error(
        "the face is turned about {degrees:.0}° to the {side} (estimated from its landmarks), and \
         at that turn {what} folds the face's mesh: facefuse synthesizes faces turned up to \
         about {limit:.0}°; a more frontal photo of the face will work"
    )]
    Turned {
        /// The estimated yaw, degrees (unsigned).
        degrees: f32,
        /// Which way, in the image: "image's left" or "image's right".
        side: &'static str,
        /// Which face folded: "its own shape" or "the frontal sample 'ID'".
        what: String,
        /// The turn below which faces are expected to work, degrees.
        limit: f32,
    },
    /// A sample is not in the dataset, lacks the expression, or does not fit the target.
    #[error("sample '{id}': {problem}")]
    Sample {
        /// The id.
        id: String,
        /// What is missing.
        problem: String,
    },
    /// A sample image could not be loaded.
    #[error(transparent)]
    Image(#[from] crate::io::ImageError),
    /// The appearance model of `aam` cannot be trained or used.
    #[error(transparent)]
    Aam(#[from] crate::aam::AamError),
}

/// Of the shape fraction extent kept when S(1) folds a triangle, back off this much further so
/// that the last triangle does not end exactly degenerate.
const FOLD_BACKOFF: f32 = 0.95;

impl Sample {
    /// No sample: what `warp` is built with (its ratio is 1 everywhere).
    pub fn none() -> Sample {
        let none = RgbaImage::new(1, 1);
        Sample {
            id: String::new(),
            neutral: none.clone(),
            neutral_landmarks: Shape::default(),
            expression: none,
            expression_landmarks: Shape::default(),
        }
    }
}

/// Builds a plan with a given sample. The shape comes from `model` (fusion, linear, warp) or from
/// the sample's displacement (eri; also every method when `model` is `None`).
pub fn build_with_sample(
    model: Option<&Model>,
    target: &Target,
    sample: &Sample,
    options: &PlanOptions,
) -> Result<(SynthesisPlan, PlanInfo), PlanError> {
    let e = options.expression;
    let shapes = shapes(model, target, sample, options)?;
    let (w, h) = target.image.dimensions();
    let mut mesh = FaceMesh::build(&target.landmarks, w, h).map_err(mesh_err("target face"))?;
    let mut warnings = Vec::new();
    let pos0 = moved(&mesh, target, &shapes.s0);
    let mut pos1 = moved(&mesh, target, &shapes.s1);
    let what = format!("sample '{}'", sample.id);
    let sample_positions = if options.method == Method::Warp {
        None
    } else {
        let a_pos = mesh
            .vertices_for(&sample.neutral_landmarks)
            .map_err(mesh_err(&format!("{what} neutral")))?;
        let e_pos = mesh
            .vertices_following(&a_pos, &sample.neutral_landmarks, &sample.expression_landmarks)
            .map_err(mesh_err(&format!("{what} {e}")))?;
        Some((a_pos, e_pos))
    };
    // The triangulation is Delaunay on the target's neutral face; another shape (the target's
    // expression, the sample's faces) may fold a thin triangle. Flip such edges where that makes
    // every shape positive, and report it.
    let mut shapes_to_keep: Vec<&[Vec2]> = vec![&pos0, &pos1];
    if let Some((a, e2)) = &sample_positions {
        shapes_to_keep.extend([a.as_slice(), e2.as_slice()]);
    }
    let flips = mesh.repair_folds(&shapes_to_keep);
    if flips > 0 {
        log::info!(
            "flipped {flips} mesh edges so that no triangle folds in the target's or sample's shapes"
        );
    }
    mesh.check(&pos0, "synthesized shape at φ = 0").map_err(mesh_err("target face"))?;
    let extent = keep_unfolded(&mesh, &pos0, &mut pos1, e, &mut warnings)?;
    let textures = match sample_positions {
        None => SampleTextures::none(&mesh, options),
        Some(positions) => {
            SampleTextures::of(&mesh, target, sample, positions, options, &mut warnings)?
        }
    };
    gate_forehead(&mut mesh, &textures);
    if options.method != Method::Warp && mouth::fade_open_lips(&mut mesh, &target.landmarks.points)
    {
        log::info!("the target's mouth is open: the ratio fades out towards its inner lips");
    }
    let mouth = mouth_interior(&mesh, target, sample, (&pos0, &pos1), &textures, options);
    let plan = SynthesisPlan {
        target_pos: mesh.vertices.clone(),
        mesh,
        pos0,
        pos1,
        sample_neutral_pos: textures.neutral_pos,
        sample_expression_pos: textures.expression_pos,
        target: target.image.clone(),
        sample_neutral: textures.neutral,
        sample_expression: textures.expression,
        texture: textures.options,
        mouth,
    };
    let info = PlanInfo {
        method: options.method,
        expression: e,
        sample: Some(sample.id.clone()),
        distance: None,
        extent,
        warnings,
        shapes,
    };
    Ok((plan, info))
}

/// The mouth interior of the plan ([`super::mouth`]): the triangles inside the inner lips of
/// S(1) and whether they take the target's own mouth (`warp`, a mouth already open) or the
/// sample's, gain-matched to the target's skin.
fn mouth_interior(
    mesh: &FaceMesh,
    target: &Target,
    sample: &Sample,
    (pos0, pos1): (&[Vec2], &[Vec2]),
    textures: &SampleTextures,
    options: &PlanOptions,
) -> Option<MouthInterior> {
    let triangles = mouth::interior_triangles(mesh, pos1);
    if triangles.is_empty() {
        return None;
    }
    let own = match options.mouth {
        MouthChoice::Auto => mouth::is_open(&target.landmarks.points),
        MouthChoice::Own => true,
        MouthChoice::Sample => false,
    };
    let ceiling = mouth::skin_ceiling(mesh, &target.image, &mesh.vertices).unwrap_or(1.0);
    let fill = if options.method == Method::Warp || own {
        let ratio =
            mouth::interior_scale(mesh, &triangles, &target.image, &mesh.vertices, 1.0, ceiling);
        MouthFill::Own { ratio }
    } else {
        let grey = color::is_grayscale(&target.image);
        let (neutral, expression) = if grey {
            (color::to_grayscale(&sample.neutral), color::to_grayscale(&sample.expression))
        } else {
            (sample.neutral.clone(), sample.expression.clone())
        };
        let gain =
            mouth::skin_gain(mesh, &target.image, &mesh.vertices, &neutral, &textures.neutral_pos);
        let scale = mouth::interior_scale(
            mesh,
            &triangles,
            &expression,
            &textures.expression_pos,
            gain,
            ceiling,
        );
        let balance =
            mouth::white_balance(&target.image, &mesh.vertices, &neutral, &textures.neutral_pos);
        MouthFill::Sample { image: expression, gain: balance.map(|b| gain * scale * b) }
    };
    Some(MouthInterior { triangles, fill, opens_at: mouth::opens_at(pos0, pos1) })
}

/// A mesh problem of the face `what`, as a plan error.
fn mesh_err(what: &str) -> impl Fn(MeshError) -> PlanError + '_ {
    move |source| PlanError::Mesh { what: what.to_string(), source }
}

/// S(0) and S(1) of the landmarks: the model's line for the method, or the sample's own
/// displacement.
fn shapes(
    model: Option<&Model>,
    target: &Target,
    sample: &Sample,
    options: &PlanOptions,
) -> Result<ShapePair, PlanError> {
    let (e, residual) = (options.expression, options.residual);
    let pair = match (options.method, model) {
        (Method::Fusion | Method::Warp, Some(m)) => {
            m.shape_pair(&target.landmarks, e, ExpressionMethod::TwoStep, residual)?
        }
        (Method::Linear, Some(m)) => {
            m.shape_pair(&target.landmarks, e, ExpressionMethod::GlobalLinear, residual)?
        }
        _ => transfer_displacement(target, sample)?,
    };
    Ok(lips_apart(foreshortened(target, pair)))
}

/// The inner lips' facing points, upper (61–63) with the lower point below it (67–65).
const INNER_LIP_PAIRS: [(usize, usize); 3] = [(61, 67), (62, 66), (63, 65)];

/// S(1) with the lips kept from passing through each other: a model's or a sample's motion that
/// presses a closed mouth (anger, sadness) can carry an upper inner-lip point a pixel below the
/// lower one, which folds the mouth's thin triangles and would cut the whole expression short.
/// Such a pair meets halfway instead, across the mouth (perpendicular to the corners' line 60–64).
fn lips_apart(mut pair: ShapePair) -> ShapePair {
    let p = &mut pair.s1.points;
    if p.len() != ibug68::NUM_POINTS {
        return pair;
    }
    let down = (p[64] - p[60]).perp().normalize_or_zero();
    for (upper, lower) in INNER_LIP_PAIRS {
        let gap = (p[lower] - p[upper]).dot(down);
        if gap < 0.0 {
            p[upper] += down * (0.5 * gap);
            p[lower] -= down * (0.5 * gap);
        }
    }
    pair
}

/// The expression's motion as the turned face shows it: the models' and the samples' motions are
/// frontal, and across a face turned by θ a motion at azimuth β is seen cos(β + θ)/cos β as large
/// ([`HeadTurn::foreshortening`]): nothing moves across the far outline, whose thin triangles
/// would otherwise fold. A frontal face keeps its motion exactly.
fn foreshortened(target: &Target, pair: ShapePair) -> ShapePair {
    let Ok(turn) = HeadTurn::of(&target.landmarks) else { return pair };
    if turn.yaw == 0.0 {
        return pair;
    }
    let s1 = pair
        .s0
        .points
        .iter()
        .zip(&pair.s1.points)
        .map(|(&p0, &p1)| p0 + turn.foreshorten(p0, p1 - p0))
        .collect();
    ShapePair { s1: Shape::new(s1), ..pair }
}

/// Every vertex of the mesh in shape `s`: the mesh's own target vertices (inner lips
/// separated) moved by the landmark displacement s − S_target, anchors fixed.
fn moved(mesh: &FaceMesh, target: &Target, s: &Shape) -> Vec<Vec2> {
    let lm: Vec<Vec2> = mesh.vertices[..mesh.num_landmarks]
        .iter()
        .zip(s.points.iter().zip(&target.landmarks.points))
        .map(|(&v, (&p, &t))| v + (p - t))
        .collect();
    mesh.with_landmarks(&lm)
}

/// Lip landmarks (outer and inner contours).
const LIPS: std::ops::Range<usize> = 48..68;

/// Repairs folds of the lips alone: where a triangle of lip landmarks folds in S(1) (a pressed
/// mouth's inner corner carried across the outer lip line, 48–59), its lip vertices' motion is
/// shortened, a fifth at a time, until no triangle folds anywhere between S(0) and S(1); the rest of
/// the face keeps its whole expression, where cutting the whole shape for a pixel at the mouth's
/// corner kept 75–91 % of anger and sadness on frontal faces. Returns whether that worked (`pos1`
/// is left as it was when it did not).
fn relax_lips(mesh: &FaceMesh, pos0: &[Vec2], pos1: &mut [Vec2]) -> bool {
    if mesh.num_landmarks < LIPS.end || pos0.len() != pos1.len() {
        return false;
    }
    let mut relaxed = pos1.to_vec();
    for _ in 0..20 {
        let folded: Vec<[u32; 3]> = mesh
            .triangles
            .iter()
            .copied()
            .filter(|&t| crate::mesh::signed_area(&relaxed, t) < crate::mesh::MIN_AREA)
            .collect();
        if folded.is_empty() {
            if mesh.fold_free_extent(pos0, &relaxed) < 1.0 {
                return false;
            }
            log::info!("shortened the lips' motion where the mouth's corners folded");
            pos1.copy_from_slice(&relaxed);
            return true;
        }
        if folded.iter().flatten().any(|&v| !LIPS.contains(&(v as usize))) {
            return false;
        }
        for v in folded.iter().flatten().map(|&v| v as usize) {
            relaxed[v] = pos0[v] + (relaxed[v] - pos0[v]) * 0.8;
        }
    }
    false
}

/// Pulls S(1) back towards S(0) where it would fold a triangle, keeping the most of the
/// expression that folds none, and says so. Returns the part kept.
fn keep_unfolded(
    mesh: &FaceMesh,
    pos0: &[Vec2],
    pos1: &mut Vec<Vec2>,
    e: Expression,
    warnings: &mut Vec<String>,
) -> Result<f32, PlanError> {
    if mesh.check(pos1, "synthesized shape at φ = 1").is_ok() || relax_lips(mesh, pos0, pos1) {
        return Ok(1.0);
    }
    let extent = mesh.fold_free_extent(pos0, pos1) * FOLD_BACKOFF;
    *pos1 = pos0.iter().zip(pos1.iter()).map(|(&a, &b)| a + (b - a) * extent).collect();
    mesh.check(pos1, "synthesized shape at φ = 1").map_err(mesh_err("target face"))?;
    let msg = format!(
        "the {e} shape would fold the mesh at full intensity; kept {:.0} % of it",
        extent * 100.0
    );
    log::warn!("{msg}");
    warnings.push(msg);
    Ok(extent)
}

/// The sample side of a plan: G_σ*A and G_σ*A' with the mesh's vertices in them, and the ratio
/// constants.
struct SampleTextures {
    neutral: RgbaImage,
    neutral_pos: Vec<Vec2>,
    expression: RgbaImage,
    expression_pos: Vec<Vec2>,
    options: TextureOptions,
}

impl SampleTextures {
    /// R = 1 everywhere (`warp`): a clamp of [1, 1] makes the ratio exactly 1 in both renderers.
    fn none(mesh: &FaceMesh, options: &PlanOptions) -> SampleTextures {
        let one = RgbaImage::from_pixel(1, 1, image::Rgba([255, 255, 255, 255]));
        let zeros = vec![Vec2::ZERO; mesh.num_vertices()];
        SampleTextures {
            neutral: one.clone(),
            neutral_pos: zeros.clone(),
            expression: one,
            expression_pos: zeros,
            options: TextureOptions { ratio_min: 1.0, ratio_max: 1.0, ..options.texture },
        }
    }

    /// The sample's images prefiltered by σ (scaled by the sample-to-target face size), grey
    /// for a grey target, with the vertices unfolded where a landmark folded the mesh.
    fn of(
        mesh: &FaceMesh,
        target: &Target,
        sample: &Sample,
        (mut a_pos, mut e_pos): (Vec<Vec2>, Vec<Vec2>),
        options: &PlanOptions,
        warnings: &mut Vec<String>,
    ) -> Result<SampleTextures, PlanError> {
        let (e, what) = (options.expression, format!("sample '{}'", sample.id));
        for (pos, name) in [(&mut a_pos, "neutral"), (&mut e_pos, e.name())] {
            let moves = mesh.unfold(pos);
            if moves > 0 {
                let msg = format!(
                    "{what} {name}: moved {moves} landmark(s) that folded the mesh back inside their contour"
                );
                log::warn!("{msg}");
                warnings.push(msg);
            }
        }
        // A turned target's thin triangles at its far outline may still fold in the frontal
        // sample: those read the sample's texture mirrored, harmless over a sliver (a and a′ are
        // read alike, so the ratio stays the sample's). Tolerated up to a small share of the face.
        for (pos, name) in [(&a_pos, "neutral"), (&e_pos, e.name())] {
            let shape = format!("{what} {name} face");
            mesh.check_finite(pos, &shape).map_err(mesh_err(&what))?;
            let share = mesh.folded_share(pos, &mesh.vertices);
            if share > MAX_TEXTURE_FOLD {
                mesh.check(pos, &shape).map_err(mesh_err(&what))?;
            } else if share > 0.0 {
                log::info!(
                    "{what} {name}: {:.2} % of the face reads the sample folded",
                    share * 100.0
                );
            }
        }
        let scale = face_scale(&sample.neutral_landmarks) / face_scale(&target.landmarks).max(1e-3);
        let sigma = options.sigma * scale;
        let (mut a_img, mut e_img) =
            (gaussian_blur(&sample.neutral, sigma), gaussian_blur(&sample.expression, sigma));
        if color::is_grayscale(&target.image) {
            // A grey photo: the ratio of the samples' luminance, the same in every channel,
            // so that the face stays grey (a colour ratio would tint it).
            (a_img, e_img) = (color::to_grayscale(&a_img), color::to_grayscale(&e_img));
            log::info!("the target is grey: the ratio image is taken in grey");
        }
        // The skin gate's reference: the sample's own skin, in the texture the ratio reads; the
        // upper quartile, as skin is the brighter part of those regions (a beard, the nostrils,
        // a shadow or a dark patch darker).
        let skin_luminance = if options.skin_gate {
            mouth::skin_luminance(mesh, &a_img, &a_pos, SKIN_QUANTILE).unwrap_or(0.0)
        } else {
            0.0
        };
        if skin_luminance > 0.0 {
            // The gate's minimum reaches over the prefilter's soft rim of the hair.
            let radius = (GATE_REACH * face_scale(&sample.neutral_landmarks)).round() as u32;
            mask::bake_skin_gate(&mut a_img, skin_luminance, 1.0, radius);
            mask::bake_skin_gate(&mut e_img, skin_luminance, 2.0, radius);
        }
        Ok(SampleTextures {
            neutral: a_img,
            neutral_pos: a_pos,
            expression: e_img,
            expression_pos: e_pos,
            options: TextureOptions { skin_luminance, ..options.texture },
        })
    }
}

/// The largest share of the face's area whose triangles may fold in a sample's texture
/// coordinates (a turned target's far outline against a frontal sample); beyond, the plan fails.
/// Faces turned 45° fold under 1 %.
const MAX_TEXTURE_FOLD: f32 = 0.03;

/// The skin gate at the forehead anchors, on the mask: an anchor where the sample shows hair
/// (in A or A′, anywhere within a twentieth of the face's size) weighs the mask down there, so that
/// the ratio fades smoothly over the forehead's triangles towards the sample's hairline instead
/// of stopping at its edge (the per-pixel gate alone left a faint step at the temples).
fn gate_forehead(mesh: &mut FaceMesh, textures: &SampleTextures) {
    let skin = textures.options.skin_luminance;
    if skin <= 0.0 || textures.neutral_pos.len() != mesh.vertices.len() {
        return;
    }
    let n = mesh.num_landmarks;
    let reach = 0.05 * mesh_extent(&textures.neutral_pos[..n]);
    let luminance = Vec3::from_array(mouth::LUMINANCE);
    let darkest = |image: &RgbaImage, p: Vec2| {
        [Vec2::ZERO, Vec2::X, -Vec2::X, Vec2::Y, -Vec2::Y]
            .iter()
            .map(|&d| sample_rgb(image, p + d * reach).dot(luminance))
            .fold(f32::MAX, f32::min)
    };
    for k in n..(n + crate::mesh::NUM_FOREHEAD).min(mesh.mask.len()) {
        let ya = darkest(&textures.neutral, textures.neutral_pos[k]);
        let ya2 = darkest(&textures.expression, textures.expression_pos[k]);
        mesh.mask[k] *= crate::texture::mask::skin_gate(ya, ya2, skin);
    }
}

/// The larger side of the points' bounding box.
fn mesh_extent(points: &[Vec2]) -> f32 {
    let (lo, hi) =
        points.iter().fold((Vec2::MAX, Vec2::MIN), |(lo, hi), &p| (lo.min(p), hi.max(p)));
    (hi - lo).max_element().max(0.0)
}

/// How far around a pixel the skin gate looks for hair, in the sample's inter-ocular distances
/// (2–3 px on a 256-pixel face): over the soft rim the prefilter gives a hair edge.
const GATE_REACH: f32 = 0.04;

/// The quantile of the sample's cheeks, chin and nose that is its skin for the skin gate.
const SKIN_QUANTILE: f32 = 0.75;

/// Inter-ocular distance, the face size that scales σ.
fn face_scale(shape: &Shape) -> f32 {
    ibug68::inter_ocular(shape).unwrap_or(1.0)
}

/// Liu et al.'s geometry: the sample's displacement A' − A, rotated and scaled into the target's
/// frame by the similarity that aligns A onto the target, added to the target's landmarks.
fn transfer_displacement(target: &Target, sample: &Sample) -> Result<ShapePair, PlanError> {
    let (a, a2, t) = (&sample.neutral_landmarks, &sample.expression_landmarks, &target.landmarks);
    if a.num_points() != t.num_points() || a2.num_points() != t.num_points() {
        return Err(PlanError::Sample {
            id: sample.id.clone(),
            problem: format!(
                "has {}/{} points, the target has {}",
                a.num_points(),
                a2.num_points(),
                t.num_points()
            ),
        });
    }
    let target_from_sample =
        align_similarity(&crate::shape::shape_to_vector(a), &crate::shape::shape_to_vector(t))
            .map_err(|e| PlanError::Sample { id: sample.id.clone(), problem: e.to_string() })?;
    let linear = target_from_sample.linear();
    let s1 = t
        .points
        .iter()
        .zip(a.points.iter().zip(&a2.points))
        .map(|(&p, (&q0, &q1))| {
            let d = q1 - q0;
            let m = linear * nalgebra::Vector2::new(d.x as f64, d.y as f64);
            p + Vec2::new(m.x as f32, m.y as f32)
        })
        .collect();
    Ok(ShapePair { s0: t.clone(), s1: Shape::new(s1) })
}
