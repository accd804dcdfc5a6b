//! The AAM baseline (Abboud, Davoine, Dang 2004): an appearance model — the ASM plus a PCA of
//! shape-free textures — and a linear expression model in parameter space (paper eq. 1).
//!
//! - **Shape-free frame.** The ASM mean shape is placed, by the similarity that puts its eye
//!   centres on the canonical eyes (docs/design.md), in a [`DEFAULT_FRAME_SIZE`]² frame (the 256
//!   canonical frame scaled down, so that training stays fast) and triangulated with
//!   [`FaceMesh`]. Every face is warped into it piecewise-affinely (with an n×n box supersample,
//!   n the downscale rounded up, so that the reduction does not alias), in linear light.
//! - **Texture PCA.** Through the Gram matrix XᵀX of the centred textures (n faces ≪ 3·F² texels),
//!   eigen-decomposed by nalgebra; the fewest modes that explain [`DEFAULT_VARIANCE`] are kept.
//! - **Expression model** (eq. 1): t(φ) = t̄ + P·(c_in + φ·ᾱ_e), ᾱ_e the mean of (c_ie − c_in)
//!   over the training subjects. Shape follows the ASM's global linear model (eq. 1 on the shape
//!   parameters). Abboud runs one more PCA over the concatenated shape and texture parameters; a
//!   mean displacement commutes with that linear map, so up to the truncation of the second PCA
//!   the two are the same model, and this one reuses the ASM the other methods use.
//! - **Reconstructions** ([`reconstructions`]). t(0) and t(1), warped into the target's neutral
//!   geometry, replace the face region of the photo (feathered by the frame's face mask). The
//!   planner draws the method's plan between them (`crate::plan::planner`): B is the photo with t(0)
//!   in place, A = B, and A' the photo with t(1) in place; with a tiny ε and a wide clamp the
//!   ratio step of the renderers gives B·(1 + φ(A'/A − 1)) = t(0) + φ·(t(1) − t(0)): the texture
//!   interpolates linearly in φ, exactly as the parameters do, from one plan. Geometry S(φ) is
//!   the global linear shape. Personal detail outside the model (moles) is lost by design: that
//!   is the point of the comparison.

use std::collections::BTreeMap;

use glam::Vec2;
use image::RgbaImage;
use nalgebra::{DMatrix, DVector};

use crate::dataset::Dataset;
use crate::expression::Expression;
use crate::landmarks::{Shape, ibug68};
use crate::mesh::raster::rasterize;
use crate::mesh::{FaceMesh, MeshError};
use crate::model::Model;
use crate::texture::color::{self, decode, encode};
use crate::texture::sample::sample_rgb;

/// Side of the shape-free frame: the 256 canonical frame at 80/256 (inter-ocular 20 px), enough
/// for the smooth appearance an AAM keeps, and ten times fewer texels to decompose.
pub const DEFAULT_FRAME_SIZE: u32 = 80;
/// Fraction of the texture variance kept, as for the ASM (docs/design.md).
pub const DEFAULT_VARIANCE: f64 = 0.98;
/// ε of the AAM plan's ratio: small enough that B·A'/A reproduces A' within an 8-bit step on
/// skin (linear ≥ 0.05), and still above 0 so that black reads as no change.
pub const AAM_EPSILON: f32 = 1e-3;
/// Clamp of the AAM plan's ratio: wide, since here the ratio is an exact texture change (a dark
/// pupil opening to white sclera is a ratio of about 20).
pub const AAM_RATIO_CLAMP: (f32, f32) = (0.02, 50.0);

/// AAM training options.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AamOptions {
    /// Side of the shape-free frame, pixels.
    pub frame_size: u32,
    /// Fraction of the texture variance to keep, in (0, 1].
    pub variance: f64,
}

impl Default for AamOptions {
    fn default() -> Self {
        AamOptions { frame_size: DEFAULT_FRAME_SIZE, variance: DEFAULT_VARIANCE }
    }
}

/// An appearance model that cannot be trained or used.
#[derive(Clone, Debug, thiserror::Error)]
pub enum AamError {
    /// The mean shape or a face cannot be meshed.
    #[error("appearance model mesh: {0}")]
    Mesh(#[from] MeshError),
    /// The faces do not have the 68-point scheme the frame needs.
    #[error("appearance model: {0}")]
    NotIbug68(#[from] ibug68::NotIbug68),
    /// Too few training faces for a texture PCA.
    #[error("the appearance model needs at least {need} training faces, got {got}")]
    TooFewFaces {
        /// Faces given.
        got: usize,
        /// Faces needed.
        need: usize,
    },
    /// No training subject has the expression.
    #[error("no appearance-model training subject has {expression}")]
    NotTrained {
        /// The expression.
        expression: Expression,
    },
    /// The options are out of range.
    #[error("appearance model option {what}")]
    Options {
        /// What is wrong.
        what: String,
    },
    /// A training image could not be loaded.
    #[error(transparent)]
    Image(#[from] crate::io::ImageError),
}

/// One face given to [`AppearanceModel::train`]: an image and its landmarks (its own pixels).
#[derive(Clone, Copy, Debug)]
pub struct TrainingFace<'a> {
    /// The image.
    pub image: &'a RgbaImage,
    /// Its 68 landmarks.
    pub landmarks: &'a Shape,
}

/// One subject given to [`AppearanceModel::train`].
#[derive(Clone, Debug)]
pub struct TrainingSubject<'a> {
    /// Its id.
    pub id: &'a str,
    /// Its neutral face.
    pub neutral: TrainingFace<'a>,
    /// Its expression faces (φ = 1).
    pub expressions: BTreeMap<Expression, TrainingFace<'a>>,
}

/// The shape-free frame: the mean shape's mesh in a square of `size` pixels, with, per texel,
/// the triangle that covers it and the feathered face weight there.
#[derive(Clone, Debug)]
pub struct ShapeFreeFrame {
    size: u32,
    mesh: FaceMesh,
    /// Triangle index per texel (`u32::MAX`: none).
    triangle: Vec<u32>,
    /// Face weight per texel ([`crate::texture::mask::mask_weight`]).
    weight: Vec<f32>,
}

impl ShapeFreeFrame {
    /// The frame of a mean shape (any similarity of it; it is placed by its eye centres).
    pub fn new(mean: &Shape, size: u32) -> Result<ShapeFreeFrame, AamError> {
        if size < 16 {
            return Err(AamError::Options { what: format!("frame size {size} is below 16") });
        }
        let (l, r) = ibug68::eye_centres(mean)?;
        let k = size as f32 / crate::canonical::CANONICAL_SIZE as f32;
        let to = |p: Vec2| (p + 0.5) * k - 0.5;
        let (tl, tr) =
            (to(crate::canonical::CANONICAL_LEFT_EYE), to(crate::canonical::CANONICAL_RIGHT_EYE));
        // Two-point similarity as complex numbers: q = s·(p − l) + tl, s = (tr − tl) / (r − l).
        let (d, e) = (r - l, tr - tl);
        let den = d.length_squared().max(1e-12);
        let s = Vec2::new(e.x * d.x + e.y * d.y, e.y * d.x - e.x * d.y) / den;
        let placed = mean.map(|p| {
            let v = p - l;
            Vec2::new(s.x * v.x - s.y * v.y, s.x * v.y + s.y * v.x) + tl
        });
        let mesh = FaceMesh::build(&placed, size, size)?;
        let n = (size * size) as usize;
        let mut triangle = vec![u32::MAX; n];
        let mut weight = vec![0.0; n];
        rasterize(&mesh.triangles, &mesh.vertices, size, size, |i, t, l| {
            triangle[i] = t as u32;
            let [a, b, c] = mesh.triangles[t].map(|v| mesh.mask[v as usize]);
            weight[i] = crate::texture::mask::mask_weight(
                a * l[0] + b * l[1] + c * l[2],
                crate::texture::mask::DEFAULT_FEATHER,
            );
        });
        Ok(ShapeFreeFrame { size, mesh, triangle, weight })
    }

    /// Side in pixels.
    pub fn size(&self) -> u32 {
        self.size
    }

    /// Number of values of a texture: 3 (linear RGB) per texel.
    pub fn texture_len(&self) -> usize {
        3 * (self.size * self.size) as usize
    }

    /// The feathered face weight per texel, in [0, 1].
    pub fn weights(&self) -> &[f32] {
        &self.weight
    }

    /// Warps a face (image + landmarks) into the frame: linear RGB per texel, row-major.
    pub fn warp_from(&self, image: &RgbaImage, landmarks: &Shape) -> Result<Vec<f32>, AamError> {
        let mut pos = self.mesh.vertices_for(landmarks)?;
        self.mesh.unfold(&mut pos);
        // Frame → image affine per triangle: q ↦ M q + t.
        let affines: Vec<Option<[Vec2; 3]>> = self
            .mesh
            .triangles
            .iter()
            .map(|&[a, b, c]| {
                let (a, b, c) = (a as usize, b as usize, c as usize);
                affine(
                    [self.mesh.vertices[a], self.mesh.vertices[b], self.mesh.vertices[c]],
                    [pos[a], pos[b], pos[c]],
                )
            })
            .collect();
        let scale = ibug68::inter_ocular(landmarks)? / self.eye_distance();
        let n = (scale.ceil() as usize).clamp(1, 8);
        let mut out = vec![0.0; self.texture_len()];
        let size = self.size as usize;
        for (i, &t) in self.triangle.iter().enumerate() {
            let Some(Some([m0, m1, tr])) = affines.get(t as usize) else { continue };
            let q = Vec2::new((i % size) as f32, (i / size) as f32);
            let mut acc = [0.0f32; 3];
            for sy in 0..n {
                for sx in 0..n {
                    let o = Vec2::new(
                        (sx as f32 + 0.5) / n as f32 - 0.5,
                        (sy as f32 + 0.5) / n as f32 - 0.5,
                    );
                    let p = q + o;
                    let src = *m0 * p.x + *m1 * p.y + *tr;
                    let s = sample_rgb(image, src);
                    for k in 0..3 {
                        acc[k] += s[k];
                    }
                }
            }
            let w = 1.0 / (n * n) as f32;
            for k in 0..3 {
                out[3 * i + k] = acc[k] * w;
            }
        }
        Ok(out)
    }

    /// Places a frame texture in a face's geometry in a `width`×`height` image: linear RGB per
    /// pixel and the face weight there (0 where the texture does not reach).
    pub fn warp_to(
        &self,
        texture: &[f32],
        landmarks: &Shape,
        width: u32,
        height: u32,
    ) -> Result<(Vec<[f32; 3]>, Vec<f32>), AamError> {
        let mut pos = self.mesh.vertices_for(landmarks)?;
        self.mesh.unfold(&mut pos);
        let n = (width * height) as usize;
        let mut rgb = vec![[0.0; 3]; n];
        let mut weight = vec![0.0; n];
        let size = self.size as usize;
        let texel = |x: i64, y: i64, k: usize| -> f32 {
            let (x, y) =
                (x.clamp(0, size as i64 - 1) as usize, y.clamp(0, size as i64 - 1) as usize);
            texture[3 * (y * size + x) + k]
        };
        let weight_at = |x: i64, y: i64| -> f32 {
            let (x, y) =
                (x.clamp(0, size as i64 - 1) as usize, y.clamp(0, size as i64 - 1) as usize);
            self.weight[y * size + x]
        };
        rasterize(&self.mesh.triangles, &pos, width, height, |i, t, l| {
            let [a, b, c] = self.mesh.triangles[t].map(|v| self.mesh.vertices[v as usize]);
            let q = a * l[0] + b * l[1] + c * l[2];
            let (x0, y0) = (q.x.floor(), q.y.floor());
            let (fx, fy) = (q.x - x0, q.y - y0);
            let (xi, yi) = (x0 as i64, y0 as i64);
            let bilinear = |f: &dyn Fn(i64, i64) -> f32| {
                let top = f(xi, yi) * (1.0 - fx) + f(xi + 1, yi) * fx;
                let bottom = f(xi, yi + 1) * (1.0 - fx) + f(xi + 1, yi + 1) * fx;
                top * (1.0 - fy) + bottom * fy
            };
            rgb[i] = std::array::from_fn(|k| bilinear(&|x, y| texel(x, y, k)));
            weight[i] = bilinear(&weight_at);
        });
        Ok((rgb, weight))
    }

    fn eye_distance(&self) -> f32 {
        let n = self.mesh.num_landmarks.min(68);
        let shape = Shape::new(self.mesh.vertices[..n].to_vec());
        ibug68::inter_ocular(&shape).unwrap_or(1.0).max(1e-3)
    }
}

/// The affine map taking triangle `from` onto triangle `to`, as columns [M·x̂, M·ŷ, t]; `None`
/// for a degenerate `from`.
fn affine(from: [Vec2; 3], to: [Vec2; 3]) -> Option<[Vec2; 3]> {
    let (e1, e2) = (from[1] - from[0], from[2] - from[0]);
    let det = e1.perp_dot(e2);
    if det.abs() < 1e-9 {
        return None;
    }
    let (f1, f2) = (to[1] - to[0], to[2] - to[0]);
    // M = F · E⁻¹ with E = [e1 e2], F = [f1 f2].
    let inv = [Vec2::new(e2.y, -e1.y) / det, Vec2::new(-e2.x, e1.x) / det]; // columns of E⁻¹
    let m0 = f1 * inv[0].x + f2 * inv[0].y;
    let m1 = f1 * inv[1].x + f2 * inv[1].y;
    let t = to[0] - (m0 * from[0].x + m1 * from[0].y);
    Some([m0, m1, t])
}

/// The appearance model: shape-free frame, texture PCA, and the expression displacements ᾱ_e.
#[derive(Clone, Debug)]
pub struct AppearanceModel {
    frame: ShapeFreeFrame,
    mean: DVector<f32>,
    /// Texture modes, one unit column each.
    modes: DMatrix<f32>,
    eigenvalues: Vec<f64>,
    displacement: BTreeMap<Expression, DVector<f32>>,
    subjects: Vec<String>,
}

impl AppearanceModel {
    /// Trains on the subjects' neutral and expression faces, in the shape-free frame of `model`'s
    /// mean shape.
    pub fn train(
        model: &Model,
        subjects: &[TrainingSubject<'_>],
        options: &AamOptions,
    ) -> Result<AppearanceModel, AamError> {
        if !(options.variance > 0.0 && options.variance <= 1.0) {
            return Err(AamError::Options {
                what: format!("variance {} is outside (0, 1]", options.variance),
            });
        }
        let mean_shape = Shape::new(
            model
                .shape_model()
                .mean_points()
                .iter()
                .map(|p| Vec2::new(p[0] as f32, p[1] as f32))
                .collect(),
        );
        let frame = ShapeFreeFrame::new(&mean_shape, options.frame_size)?;
        // Column j of X: face j; which subject and expression it is.
        let mut jobs = Vec::new();
        for (s, subject) in subjects.iter().enumerate() {
            let faces = std::iter::once((None, subject.neutral))
                .chain(subject.expressions.iter().map(|(e, f)| (Some(*e), *f)));
            for (e, face) in faces {
                jobs.push((s, e, face));
            }
        }
        let columns: Vec<Vec<f32>> = {
            use rayon::prelude::*;
            jobs.par_iter()
                .map(|(_, _, face)| frame.warp_from(face.image, face.landmarks))
                .collect::<Result<_, _>>()?
        };
        let index: Vec<(usize, Option<Expression>)> = jobs.iter().map(|j| (j.0, j.1)).collect();
        const MIN_FACES: usize = 2;
        if columns.len() < MIN_FACES {
            return Err(AamError::TooFewFaces { got: columns.len(), need: MIN_FACES });
        }
        let (d, n) = (frame.texture_len(), columns.len());
        let mut x = DMatrix::<f32>::zeros(d, n);
        for (j, c) in columns.iter().enumerate() {
            x.column_mut(j).copy_from_slice(c);
        }
        let mean = x.column_mean();
        for mut c in x.column_iter_mut() {
            c -= &mean;
        }
        // Gram trick: the eigenvectors v of XᵀX give the modes X·v / ‖X·v‖ with the same
        // eigenvalues (over n − 1).
        let gram = (x.transpose() * &x).map(f64::from);
        let eig = nalgebra::SymmetricEigen::new(gram);
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
        let total: f64 = eig.eigenvalues.iter().map(|v| v.max(0.0)).sum();
        let mut kept = Vec::new();
        let mut acc = 0.0;
        for &i in &order {
            let v = eig.eigenvalues[i];
            if v <= total * 1e-12 || (total > 0.0 && acc / total >= options.variance) {
                break;
            }
            acc += v;
            kept.push(i);
        }
        // Modes U = X·V (one product for all), each column then scaled to unit length.
        let mut v = DMatrix::<f32>::zeros(n, kept.len());
        for (k, &i) in kept.iter().enumerate() {
            v.set_column(k, &eig.eigenvectors.column(i).map(|a| a as f32));
        }
        let mut modes = &x * v;
        for mut u in modes.column_iter_mut() {
            let norm = u.norm();
            if norm > 0.0 {
                u /= norm;
            }
        }
        let eigenvalues: Vec<f64> =
            kept.iter().map(|&i| eig.eigenvalues[i] / (n.max(2) - 1) as f64).collect();
        let all_params = modes.tr_mul(&x);
        let params: Vec<DVector<f32>> = all_params.column_iter().map(|c| c.into_owned()).collect();
        let mut displacement = BTreeMap::new();
        for e in Expression::EVERY {
            let mut sum = DVector::<f32>::zeros(kept.len());
            let mut count = 0usize;
            for (s, _) in subjects.iter().enumerate() {
                let find =
                    |want: Option<Expression>| index.iter().position(|&(i, f)| i == s && f == want);
                if let (Some(jn), Some(je)) = (find(None), find(Some(e))) {
                    sum += &params[je] - &params[jn];
                    count += 1;
                }
            }
            if count > 0 {
                displacement.insert(e, sum / count as f32);
            }
        }
        log::info!(
            "appearance model: {n} faces, {} texture modes ({:.1} % of the variance) in a {}² frame",
            kept.len(),
            if total > 0.0 { 100.0 * acc / total } else { 100.0 },
            frame.size
        );
        Ok(AppearanceModel {
            frame,
            mean,
            modes,
            eigenvalues,
            displacement,
            subjects: subjects.iter().map(|s| s.id.to_string()).collect(),
        })
    }

    /// The shape-free frame.
    pub fn frame(&self) -> &ShapeFreeFrame {
        &self.frame
    }

    /// Number of texture modes kept.
    pub fn num_modes(&self) -> usize {
        self.modes.ncols()
    }

    /// Variance of each kept mode, largest first.
    pub fn eigenvalues(&self) -> &[f64] {
        &self.eigenvalues
    }

    /// Ids of the training subjects.
    pub fn subjects(&self) -> &[String] {
        &self.subjects
    }

    /// Texture parameters of a shape-free texture: c = Pᵀ(t − t̄).
    pub fn project(&self, texture: &[f32]) -> Vec<f32> {
        let t = DVector::from_column_slice(texture) - &self.mean;
        self.modes.tr_mul(&t).iter().copied().collect()
    }

    /// The texture t̄ + P·c, clamped to [0, 1].
    pub fn reconstruct(&self, params: &[f32]) -> Vec<f32> {
        let c = DVector::from_column_slice(params);
        (&self.mean + &self.modes * c).iter().map(|v| v.clamp(0.0, 1.0)).collect()
    }

    /// Paper eq. (1) in texture parameters: the textures t(0) and t(1) of a target face
    /// (neutral image and landmarks), c(φ) = c_in + φ·ᾱ_e.
    pub fn expression_textures(
        &self,
        image: &RgbaImage,
        landmarks: &Shape,
        expression: Expression,
    ) -> Result<(Vec<f32>, Vec<f32>), AamError> {
        let alpha =
            self.displacement.get(&expression).ok_or(AamError::NotTrained { expression })?;
        let c = self.project(&self.frame.warp_from(image, landmarks)?);
        let c1: Vec<f32> = c.iter().zip(alpha.iter()).map(|(a, b)| a + b).collect();
        Ok((self.reconstruct(&c), self.reconstruct(&c1)))
    }
}

/// Replaces the face region of `photo` by `texture` (a frame texture placed in the geometry of
/// `landmarks`), feathered by the frame's face weight, in linear light.
fn paste(
    frame: &ShapeFreeFrame,
    photo: &RgbaImage,
    texture: &[f32],
    landmarks: &Shape,
) -> Result<RgbaImage, AamError> {
    let (rgb, weight) = frame.warp_to(texture, landmarks, photo.width(), photo.height())?;
    let mut out = photo.clone();
    for (i, px) in out.pixels_mut().enumerate() {
        let w = weight[i];
        if w <= 0.0 {
            continue;
        }
        for k in 0..3 {
            let v = decode(px[k]) * (1.0 - w) + rgb[i][k] * w;
            px[k] = encode(v);
        }
    }
    Ok(out)
}

/// The faces an AAM plan is drawn between (see the module docs): the photo with the model's
/// reconstructions t(0) and t(1) pasted into its face region, in the target's neutral
/// geometry. A grey photo gets grey reconstructions (the appearance model is trained in colour).
pub fn reconstructions(
    aam: &AppearanceModel,
    photo: &RgbaImage,
    landmarks: &Shape,
    e: Expression,
) -> Result<(RgbaImage, RgbaImage), AamError> {
    let (t0, t1) = aam.expression_textures(photo, landmarks, e)?;
    let b0 = paste(&aam.frame, photo, &t0, landmarks)?;
    let b1 = paste(&aam.frame, photo, &t1, landmarks)?;
    Ok(if color::is_grayscale(photo) {
        (color::to_grayscale(&b0), color::to_grayscale(&b1))
    } else {
        (b0, b1)
    })
}

/// The appearance model of the subjects the shape `model` was trained on, less `leave_out` (a
/// target that is itself a training subject), with their images loaded (or rendered) from
/// `dataset`.
pub fn train_from_dataset(
    model: &Model,
    dataset: &Dataset,
    leave_out: Option<&str>,
) -> Result<AppearanceModel, AamError> {
    let mut loaded = Vec::new();
    for p in model.subjects() {
        if Some(p.id.as_str()) == leave_out {
            continue;
        }
        let Some(s) = dataset.subject(&p.id) else { continue };
        let mut faces = vec![(None, s.neutral.load_image()?, &s.neutral.landmarks)];
        for (e, f) in &s.expressions {
            faces.push((Some(*e), f.load_image()?, &f.landmarks));
        }
        loaded.push((s.id.as_str(), faces));
    }
    let subjects: Vec<TrainingSubject<'_>> = loaded
        .iter()
        .filter_map(|(id, faces)| {
            let neutral = faces.iter().find(|f| f.0.is_none())?;
            Some(TrainingSubject {
                id,
                neutral: TrainingFace { image: &neutral.1, landmarks: neutral.2 },
                expressions: faces
                    .iter()
                    .filter_map(|f| f.0.map(|e| (e, TrainingFace { image: &f.1, landmarks: f.2 })))
                    .collect(),
            })
        })
        .collect();
    AppearanceModel::train(model, &subjects, &AamOptions::default())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn affine_maps_the_triangle_onto_the_other() {
        let from = [Vec2::new(0.0, 0.0), Vec2::new(2.0, 0.0), Vec2::new(0.0, 1.0)];
        let to = [Vec2::new(1.0, 1.0), Vec2::new(1.0, 3.0), Vec2::new(-2.0, 1.0)];
        let [m0, m1, t] = affine(from, to).unwrap();
        for (p, q) in from.iter().zip(&to) {
            assert!((m0 * p.x + m1 * p.y + t - *q).length() < 1e-5);
        }
    }
}
