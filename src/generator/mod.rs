//! The synthetic face generator: deterministic subjects with ground-truth landmarks and images of
//! the neutral face and the six basic expressions at any intensity (and contempt, which only the
//! CK+-layout writer [`ckplus`] uses: the built-in dataset keeps the six).
//!
//! No public expression database may be shipped (docs/datasets.md "Synthetic data"), so facefuse makes
//! its own. A [`Subject`] is drawn from `(seed, index)` and renders itself; the built-in dataset is
//! [`builtin_subjects`] ([`BUILTIN_SUBJECTS`] subjects of [`BUILTIN_SEED`], 7 images each).
//!
//! Subjects are drawn in the canonical frame ([`crate::canonical`]). Faces are 130–160 px wide
//! with the chin at `y ≈ 205–220`. The jaw, brows and a forehead of 0.6
//! face heights (brows to chin) above the brows fit in the frame for every subject (tested); a
//! fifth-of-a-face margin fits at the sides and below, but not above that forehead line, where
//! the frame ends about 3–15 px higher.
//! [`Subject::landmarks_at`] and [`Subject::render`] scale to any size; [`Subject::render_posed`]
//! adds an in-plane similarity ([`Pose`]) for "raw" images.
//!
//! # Shape and expressions
//!
//! A subject's shape is a vector of standard-normal deviates mapped to measurements (face width
//! and length, jaw squareness and taper, eye size and tilt, brow height, arch and gap, nose length
//! and width, mouth width and height, lip thickness). The landmarks follow iBUG-68 semantics
//! (`landmarks::ibug68`). Expression geometry is a smooth **non-linear** function of those
//! measurements: the smile's corner lift grows as `mouth width² / face width`, the surprised jaw
//! drop as `face length²`, brow raises with a power of the brow height, the disgusted upper-lip
//! raise with the philtrum length to the 1.5, and so on, plus a small per-person gain and jitter.
//! That is what makes the paper's per-component quadratic regression (eqs. 2–3) beat one mean
//! displacement (eq. 1). Intensity φ ∈ [0, 1] scales the displacement linearly, so φ = 0 is the
//! neutral face exactly.
//!
//! # Forward model (texture)
//!
//! The image is a pure function of the canonical point (module `raster`): background, hair,
//! ears and neck from the neutral geometry (they never change with expression); on the face,
//! the neutral skin texture with its moles and freckles is sampled through the inverse of a
//! smooth displacement field interpolated (normalized Gaussian RBF, zero at the frame border)
//! from the 68 landmark displacements plus fixed anchors on the hairline and at the ears (the scalp
//! holds still, so the forehead stretches when the brows rise), so marks move with the skin
//! ([`Subject::marks`] reports where). Shading (head ellipsoid plus relief, Lambert under the subject's light), tone patches
//! and wrinkles are evaluated in the expression geometry and multiply the albedo in linear
//! light, as the ratio images of the paper (eq. 4) assume. Wrinkle depth, count and placement
//! are smooth functions of the shape (through an "age" derived from it), never independent
//! random draws, so shape-nearest faces wrinkle alike (eq. 5 is meaningful on this data). Brows,
//! eyes, nostrils, lips and the open mouth (a dark interior, teeth with gaps and shading, the gums
//! above the upper teeth, a tongue once the jaw drops) are drawn from the expression landmarks
//! with anti-aliased signed distances (across the edge, never down it); the result is encoded to
//! sRGB.
//!
//! # Determinism
//!
//! Subject `i` of seed `s` comes from a ChaCha8 stream keyed by `(s, i)` only, so it does not
//! depend on other subjects. Rendering evaluates each pixel independently (rayon over rows), with
//! no hash-map iteration, so the bytes do not depend on thread count or order. Per-pixel maths
//! is plain arithmetic (including `exp`); the few libm calls made while drawing a subject
//! (`powf`, `sin`, `cos`, `ln`) may differ in the last bit between libm implementations, so
//! bit-identical output is promised per platform.

pub mod ckplus;
mod details;
mod expressions;
mod face;
mod pose;
mod prims;
mod raster;

pub use pose::{HEAD_RADIUS, Pose, raw_pose, raw_pose_turned};

use glam::Vec2;
use image::RgbaImage;
use rayon::prelude::*;

use crate::canonical::CANONICAL_SIZE;
use crate::expression::Expression;
use crate::landmarks::Shape;

/// Seed of the built-in dataset.
pub const BUILTIN_SEED: u64 = 0x000F_ACEF_0517;
/// Subjects in the built-in dataset: 80 × 7 images = 560, about the paper's 517.
pub const BUILTIN_SUBJECTS: usize = 80;

/// Centre of the canonical frame under the pixel-centre convention.
const FRAME_CENTRE: Vec2 = Vec2::new(127.5, 127.5);

/// Intensity clamped to [0, 1] (NaN reads as 0).
pub(crate) fn clamp_phi(phi: f32) -> f32 {
    if phi.is_nan() { 0.0 } else { phi.clamp(0.0, 1.0) }
}

/// A person-specific skin mark.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Mark {
    /// Centre, canonical pixels.
    pub centre: Vec2,
    /// Radius, canonical pixels.
    pub radius: f32,
    /// Mole or freckle.
    pub kind: MarkKind,
}

/// What a [`Mark`] is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MarkKind {
    /// A mole: dark brown, crisp edge, 0.9–2.5 px radius at 256².
    Mole,
    /// A freckle: light brown, soft edge, under about 1.2 px radius.
    Freckle,
}

/// One synthetic person: shape, appearance, marks and per-person expression noise.
#[derive(Clone, Debug)]
pub struct Subject {
    /// Identifier, `s000`, `s001`, … from the index.
    pub id: String,
    geo: face::Geometry,
    look: face::Appearance,
    neutral: [Vec2; 68],
    /// Full-intensity displacement per expression, in [`Expression::EVERY`] order.
    displacement: [[Vec2; 68]; 7],
    marks: Vec<face::MarkSpec>,
}

/// Subject `index` of `seed`. Deterministic, and independent of every other index.
pub fn subject(seed: u64, index: usize) -> Subject {
    let mut rng = face::subject_rng(seed, index, 0);
    let z = face::draw_z(&mut rng);
    let geo = face::Geometry::from_z(z);
    let look = face::draw_appearance(&mut rng, &geo);
    let neutral = face::neutral_landmarks(&geo);
    let marks = face::draw_marks(&mut face::subject_rng(seed, index, 1), &neutral, &look);
    let mut noise_rng = face::subject_rng(seed, index, 2);
    let mut displacement = [[Vec2::ZERO; 68]; 7];
    for (k, e) in Expression::ALL.into_iter().enumerate() {
        let noise = face::draw_expr_noise(&mut noise_rng);
        displacement[k] = expressions::displacement(&geo, &neutral, e, &noise);
    }
    // Contempt draws its noise from a stream of its own, so that adding it left the six basic
    // expressions (and every built-in image) exactly as they were.
    let contempt_noise = face::draw_expr_noise(&mut face::subject_rng(seed, index, 3));
    displacement[expressions::index(Expression::Contempt)] =
        expressions::displacement(&geo, &neutral, Expression::Contempt, &contempt_noise);
    Subject { id: format!("s{index:03}"), geo, look, neutral, displacement, marks }
}

/// The built-in dataset's subjects: `subject(BUILTIN_SEED, i)` for `i < BUILTIN_SUBJECTS`.
pub fn builtin_subjects() -> Vec<Subject> {
    (0..BUILTIN_SUBJECTS).map(|i| subject(BUILTIN_SEED, i)).collect()
}

impl Subject {
    /// The identifier (`s000`, …).
    pub fn id(&self) -> &str {
        &self.id
    }

    /// The subject's "age" in [0, 1]: a smooth function of its shape that sets wrinkle depth.
    pub fn age(&self) -> f32 {
        self.geo.age
    }

    pub(crate) fn landmark_array(&self, expression: Option<(Expression, f32)>) -> [Vec2; 68] {
        let mut p = self.neutral;
        if let Some((e, phi)) = expression {
            let phi = clamp_phi(phi);
            let d = &self.displacement[expressions::index(e)];
            for (q, di) in p.iter_mut().zip(d) {
                *q += *di * phi;
            }
        }
        p
    }

    /// The 68 iBUG landmarks in canonical-frame pixels for the neutral face (`None`) or
    /// expression `e` at intensity `φ` (clamped to [0, 1]). At φ = 0 this is the neutral shape
    /// exactly. Cheap: no rasterization.
    pub fn landmarks(&self, expression: Option<(Expression, f32)>) -> Shape {
        Shape::new(self.landmark_array(expression).to_vec())
    }

    /// [`Subject::landmarks`] mapped to a `size` × `size` image: p' = (p + 0.5) · size/256 − 0.5.
    pub fn landmarks_at(&self, expression: Option<(Expression, f32)>, size: u32) -> Shape {
        if size == CANONICAL_SIZE {
            return self.landmarks(expression);
        }
        let k = size as f32 / CANONICAL_SIZE as f32;
        self.landmarks(expression).map(|p| (p + 0.5) * k - 0.5)
    }

    /// The face image (RGBA8, sRGB, opaque), `size` × `size`, rendered by the generator's own
    /// forward model (see the module docs). `size == 0` gives an empty image.
    pub fn render(&self, expression: Option<(Expression, f32)>, size: u32) -> RgbaImage {
        self.render_within(expression, size, 0..size, 0..size)
    }

    /// [`Subject::render`] of the pixels in columns `cols` and rows `rows` only, the others
    /// transparent black: every pixel is a function of its coordinates alone, so inside the
    /// bytes are those of the whole image. For a measure that reads part of the frame.
    pub fn render_within(
        &self,
        expression: Option<(Expression, f32)>,
        size: u32,
        cols: std::ops::Range<u32>,
        rows: std::ops::Range<u32>,
    ) -> RgbaImage {
        let scene = raster::Scene::new(self, expression);
        let k = CANONICAL_SIZE as f32 / size.max(1) as f32;
        let within = Within { cols, rows };
        rasterize(&scene, size, size, k, &within, |x, y| (Vec2::new(x, y) + 0.5) * k - 0.5)
    }

    /// The person-specific marks (moles, then freckles, by row) at that expression, canonical
    /// pixels: where the rendered image shows them.
    pub fn marks(&self, expression: Option<(Expression, f32)>) -> Vec<Mark> {
        let scene = match expression {
            Some((_, phi)) if clamp_phi(phi) > 0.0 => Some(raster::Scene::new(self, expression)),
            _ => None,
        };
        let warp = scene.as_ref().and_then(|s| s.warp());
        let mut out: Vec<Mark> = self
            .marks
            .iter()
            .map(|m| Mark {
                centre: warp.map_or(m.centre, |w| w.forward(m.centre)),
                radius: m.radius,
                kind: if m.mole { MarkKind::Mole } else { MarkKind::Freckle },
            })
            .collect();
        // Moles first, largest first; then freckles by row.
        out.sort_by(|a, b| {
            (a.kind != MarkKind::Mole).cmp(&(b.kind != MarkKind::Mole)).then(
                if a.kind == MarkKind::Mole {
                    b.radius.total_cmp(&a.radius)
                } else {
                    a.centre.y.total_cmp(&b.centre.y)
                },
            )
        });
        out
    }

    /// A "raw" image: the face under an in-plane `pose` on a canvas of `pose.canvas` pixels
    /// (the background continues beyond the frame), with its landmarks in canvas pixels.
    pub fn render_posed(
        &self,
        expression: Option<(Expression, f32)>,
        pose: &Pose,
    ) -> (RgbaImage, Shape) {
        let scene = raster::Scene::new(self, expression);
        let aa = 1.0 / pose.scale.abs().max(1e-3);
        let (w, h) = pose.canvas;
        let all = Within { cols: 0..w, rows: 0..h };
        let img =
            rasterize(&scene, w, h, aa, &all, |x, y| pose.canonical_from_canvas(Vec2::new(x, y)));
        let shape = self.landmarks(expression).map(|p| pose.canvas_from_canonical(p));
        (img, shape)
    }
}

/// The pixels [`rasterize`] evaluates.
struct Within {
    cols: std::ops::Range<u32>,
    rows: std::ops::Range<u32>,
}

/// Evaluates `scene` at `at(x, y)` for every pixel `within` (the others stay transparent black),
/// in parallel over rows; each pixel is a pure function of its coordinates, so the bytes do not
/// depend on scheduling (nor on `within`).
fn rasterize(
    scene: &raster::Scene<'_>,
    w: u32,
    h: u32,
    aa: f32,
    within: &Within,
    at: impl Fn(f32, f32) -> Vec2 + Sync,
) -> RgbaImage {
    let (wu, hu) = (w as usize, h as usize);
    let mut buf = vec![0u8; wu * hu * 4];
    let (x0, x1) = (within.cols.start as usize, (within.cols.end as usize).min(wu));
    if wu > 0 && x0 < x1 {
        buf.par_chunks_mut(wu * 4).enumerate().for_each(|(y, row)| {
            if !within.rows.contains(&(y as u32)) {
                return;
            }
            for (x, px) in row.chunks_exact_mut(4).enumerate().take(x1).skip(x0) {
                let c = scene.pixel(at(x as f32, y as f32), aa);
                let [r, g, b] = prims::encode(c);
                px.copy_from_slice(&[r, g, b, 255]);
            }
        });
    }
    RgbaImage::from_raw(w, h, buf).unwrap_or_else(|| RgbaImage::new(w, h))
}

#[cfg(test)]
// Tests may panic on failure; STYLE.md: `allow-unwrap-in-tests`.
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::canonical::{CANONICAL_LEFT_EYE, CANONICAL_RIGHT_EYE};
    use crate::landmarks::ibug68;

    const SEED: u64 = 42;

    fn luma(img: &RgbaImage, p: Vec2) -> f32 {
        let x = (p.x.round() as u32).min(img.width() - 1);
        let y = (p.y.round() as u32).min(img.height() - 1);
        let c = img.get_pixel(x, y).0;
        0.299 * c[0] as f32 + 0.587 * c[1] as f32 + 0.114 * c[2] as f32
    }

    #[test]
    fn a_part_of_the_image_has_the_bytes_of_the_whole() {
        let s = subject(SEED, 1);
        let e = Some((Expression::Surprise, 0.6));
        let full = s.render(e, 96);
        let part = s.render_within(e, 96, 20..61, 30..90);
        for (x, y, p) in part.enumerate_pixels() {
            if (20..61).contains(&x) && (30..90).contains(&y) {
                assert_eq!(p, full.get_pixel(x, y), "({x}, {y})");
            } else {
                assert_eq!(p.0, [0; 4], "({x}, {y}) is outside");
            }
        }
    }

    #[test]
    fn same_seed_same_bytes_and_indices_are_independent() {
        let a = subject(SEED, 3);
        let b = subject(SEED, 3);
        assert_eq!(a.id(), "s003");
        assert_eq!(a.landmarks(None), b.landmarks(None));
        let e = Some((Expression::Happy, 0.7));
        assert_eq!(a.render(e, 96).as_raw(), b.render(e, 96).as_raw());
        // Index 3 does not depend on having drawn 0..3 first, nor on the seed of others.
        for i in 0..3 {
            let _ = subject(SEED, i);
        }
        assert_eq!(subject(SEED, 3).landmarks(e), a.landmarks(e));
        assert_ne!(subject(SEED, 4).landmarks(None), a.landmarks(None));
        assert_ne!(subject(SEED + 1, 3).landmarks(None), a.landmarks(None));
    }

    #[test]
    fn neutral_eye_centres_are_canonical() {
        for i in 0..20 {
            let s = subject(BUILTIN_SEED, i);
            let (l, r) = ibug68::eye_centres(&s.landmarks(None)).unwrap();
            // Sums of six f32 near 100: a few ulps.
            assert!(l.distance(CANONICAL_LEFT_EYE) < 1e-4, "{i}: {l}");
            assert!(r.distance(CANONICAL_RIGHT_EYE) < 1e-4, "{i}: {r}");
        }
    }

    #[test]
    fn all_landmarks_inside_the_frame_for_every_expression() {
        let margin = 4.0;
        for s in builtin_subjects() {
            let mut shapes = vec![s.landmarks(None)];
            shapes.extend(Expression::ALL.iter().map(|&e| s.landmarks(Some((e, 1.0)))));
            for sh in shapes {
                assert_eq!(sh.num_points(), 68);
                let (lo, hi) = sh.bounds().unwrap();
                assert!(
                    lo.min_element() > margin && hi.max_element() < 256.0 - margin,
                    "{} {lo} {hi}",
                    s.id
                );
            }
            // The forehead (0.6 face heights above the brows) fits too.
            let brow = (17..27).map(|k| s.neutral[k].y).fold(f32::MAX, f32::min);
            let top = brow - 0.6 * (s.neutral[8].y - brow);
            assert!(top >= 0.0, "{} forehead top {top}", s.id);
            let w = s.neutral[16].x - s.neutral[0].x;
            assert!((125.0..=165.0).contains(&w), "{} face width {w}", s.id);
            assert!((200.0..=230.0).contains(&s.neutral[8].y), "{} chin {}", s.id, s.neutral[8].y);
        }
    }

    #[test]
    fn phi_zero_is_neutral_and_phi_is_clamped() {
        let s = subject(SEED, 0);
        for e in Expression::ALL {
            assert_eq!(s.landmarks(Some((e, 0.0))), s.landmarks(None));
            assert_eq!(s.landmarks(Some((e, 1.5))), s.landmarks(Some((e, 1.0))));
            assert_eq!(s.landmarks(Some((e, f32::NAN))), s.landmarks(None));
        }
    }

    #[test]
    fn ibug_semantics() {
        for i in 0..BUILTIN_SUBJECTS {
            let s = subject(BUILTIN_SEED, i);
            let mut exprs = vec![None];
            exprs.extend(Expression::ALL.iter().map(|&e| Some((e, 1.0))));
            for expr in exprs {
                let p = s.landmarks(expr).points;
                // Jaw: left ear to right ear through the chin, 8 lowest.
                assert!(p[0].x < p[8].x && p[8].x < p[16].x);
                assert!((0..17).all(|k| p[k].y <= p[8].y));
                // Brows: 17 outer-left → 21 inner, 22 inner → 26 outer-right, above the eyes.
                assert!(p[17].x < p[21].x && p[21].x < p[22].x && p[22].x < p[26].x);
                assert!(p[19].y < p[37].y && p[24].y < p[44].y);
                // Nose bridge top to tip, lower nose left to right.
                assert!((27..30).all(|k| p[k].y < p[k + 1].y));
                assert!((31..35).all(|k| p[k].x < p[k + 1].x));
                // Eyes: 36 outer, 39 inner; 42 inner, 45 outer; lids above/below.
                assert!(p[36].x < p[39].x && p[39].x < p[42].x && p[42].x < p[45].x);
                assert!(p[37].y < p[41].y && p[38].y < p[40].y && p[43].y < p[47].y);
                // Clockwise in image coordinates (y down): positive shoelace area.
                for r in [ibug68::LEFT_EYE, ibug68::RIGHT_EYE, ibug68::OUTER_LIPS] {
                    let pts = &p[r];
                    let area: f32 =
                        (0..pts.len()).map(|k| pts[k].perp_dot(pts[(k + 1) % pts.len()])).sum();
                    assert!(area > 0.0, "{} contour not clockwise", s.id);
                }
                // Lips: corners 48 left of 54, upper above lower; inner corners inside.
                assert!(p[48].x < p[60].x && p[64].x < p[54].x);
                assert!(p[51].y < p[62].y && p[62].y <= p[66].y && p[66].y < p[57].y);
                assert!(p[33].y < p[51].y);
            }
        }
    }

    #[test]
    fn expression_geometry_reads_right() {
        for i in 0..BUILTIN_SUBJECTS {
            let s = subject(BUILTIN_SEED, i);
            let n = s.landmarks(None).points;
            let at = |e| s.landmarks(Some((e, 1.0))).points;
            let h = at(Expression::Happy);
            assert!(h[48].y < n[48].y - 2.0 && h[54].y < n[54].y - 2.0, "{} happy corners", s.id);
            assert!(h[54].x - h[48].x > n[54].x - n[48].x + 2.0, "{} happy widens", s.id);
            let su = at(Expression::Surprise);
            assert!(su[66].y - su[62].y > 8.0, "{} surprise opens the mouth", s.id);
            assert!(su[19].y < n[19].y - 6.0 && su[24].y < n[24].y - 6.0, "{} brows up", s.id);
            assert!(su[8].y > n[8].y + 8.0);
            let sa = at(Expression::Sadness);
            assert!(sa[48].y > n[48].y + 1.5 && sa[54].y > n[54].y + 1.5, "{} sad corners", s.id);
            assert!(sa[21].y < n[21].y - 2.0, "{} sad inner brows", s.id);
            let an = at(Expression::Anger);
            assert!(an[21].y > n[21].y + 2.0 && an[22].x - an[21].x < n[22].x - n[21].x - 3.0);
            let di = at(Expression::Disgust);
            assert!(di[51].y < n[51].y - 0.4 && di[21].y > n[21].y + 1.0);
            let fe = at(Expression::Fear);
            assert!(fe[66].y - fe[62].y > 3.0 && fe[54].x - fe[48].x > n[54].x - n[48].x + 3.0);
            assert!(fe[37].y < n[37].y - 1.0 && fe[19].y < n[19].y - 2.5);
        }
    }

    /// Expression displacement differs across subjects well beyond the per-person jitter (the
    /// non-linearity itself is checked on controlled shapes in `expressions::tests`).
    #[test]
    fn displacement_depends_on_the_face() {
        let subjects = builtin_subjects();
        let lift: Vec<f32> = subjects
            .iter()
            .map(|s| s.neutral[48].y - s.landmark_array(Some((Expression::Happy, 1.0)))[48].y)
            .collect();
        let (lo, hi) = lift.iter().fold((f32::MAX, f32::MIN), |(a, b), &v| (a.min(v), b.max(v)));
        // Jitter s.d. is 0.25 px and gain 6 %: a spread of several px is shape-driven.
        assert!(hi - lo > 3.0, "lift range {lo}..{hi}");
        // RMS difference of the whole displacement between consecutive subjects; jitter alone
        // would give about 0.25 · √2 ≈ 0.35 px.
        for e in Expression::ALL {
            let k = expressions::index(e);
            let mut big = 0;
            for pair in subjects.windows(2) {
                let (a, b) = (&pair[0].displacement[k], &pair[1].displacement[k]);
                let ms: f32 =
                    a.iter().zip(b).map(|(x, y)| x.distance_squared(*y)).sum::<f32>() / 68.0;
                if ms.sqrt() > 0.6 {
                    big += 1;
                }
            }
            assert!(big > 30, "{e}: only {big} of 79 pairs differ by > 0.6 px RMS");
        }
    }

    #[test]
    fn moles_are_dark_and_move_with_the_skin() {
        for i in 0..6 {
            let s = subject(BUILTIN_SEED, i);
            for expr in [None, Some((Expression::Happy, 1.0)), Some((Expression::Surprise, 1.0))] {
                let img = s.render(expr, 256);
                let marks = s.marks(expr);
                let m = marks[0];
                assert_eq!(m.kind, MarkKind::Mole);
                assert!(m.radius >= 1.7);
                let centre = luma(&img, m.centre);
                let ring: f32 = (0..8)
                    .map(|k| {
                        let a = k as f32 * std::f32::consts::FRAC_PI_4;
                        luma(&img, m.centre + Vec2::from_angle(a) * (m.radius + 4.0))
                    })
                    .sum::<f32>()
                    / 8.0;
                // Moles multiply albedo by ≤ 0.5: in sRGB that is ≥ ~25 % darker.
                assert!(
                    centre < 0.8 * ring,
                    "{} {expr:?}: mole {centre} ring {ring} at {}",
                    s.id,
                    m.centre
                );
            }
            let moved = s.marks(Some((Expression::Surprise, 1.0)));
            let still = s.marks(None);
            assert_eq!(moved.len(), still.len());
        }
    }

    #[test]
    fn background_does_not_change_with_expression() {
        let s = subject(BUILTIN_SEED, 1);
        let n = s.render(None, 128);
        for e in Expression::ALL {
            let x = s.render(Some((e, 1.0)), 128);
            for (cx, cy) in [(0, 0), (127, 0), (0, 60), (127, 60), (3, 3)] {
                assert_eq!(n.get_pixel(cx, cy), x.get_pixel(cx, cy), "{e} at ({cx}, {cy})");
            }
            assert_ne!(n.as_raw(), x.as_raw(), "{e} changes the face");
        }
    }

    #[test]
    fn render_posed_maps_landmarks_through_the_pose() {
        let s = subject(BUILTIN_SEED, 2);
        let pose = Pose {
            rotation: 0.3,
            scale: 1.5,
            offset: Vec2::new(20.0, -10.0),
            canvas: (420, 380),
            yaw: 0.0,
        };
        let (img, shape) = s.render_posed(None, &pose);
        assert_eq!((img.width(), img.height()), (420, 380));
        let (l, r) = ibug68::eye_centres(&shape).unwrap();
        assert!(l.distance(pose.canvas_from_canonical(CANONICAL_LEFT_EYE)) < 1e-3);
        assert!(r.distance(pose.canvas_from_canonical(CANONICAL_RIGHT_EYE)) < 1e-3);
        assert!((l.distance(r) - 64.0 * 1.5).abs() < 1e-3);
        assert!(((r - l).to_angle() - 0.3).abs() < 1e-4);
        // The posed pixel at a landmark matches the canonical render there (nose tip, chin).
        let canon = s.render(None, 256);
        for k in [30usize, 33, 8, 19] {
            let a = luma(&img, shape.points[k]);
            let b = luma(&canon, s.landmarks(None).points[k]);
            assert!((a - b).abs() < 30.0, "point {k}: posed {a} canonical {b}");
        }
        // Identity pose reproduces render().
        let (id, _) = s.render_posed(None, &Pose::default());
        assert_eq!(id.as_raw(), canon.as_raw());
        let back = pose.canonical_from_canvas(pose.canvas_from_canonical(Vec2::new(10.0, 200.0)));
        assert!(back.distance(Vec2::new(10.0, 200.0)) < 1e-3);
    }

    #[test]
    fn landmarks_at_uses_the_pixel_centre_convention() {
        let s = subject(SEED, 5);
        let a = s.landmarks_at(None, 512).points;
        let c = s.landmarks(None).points;
        assert!((a[30] - ((c[30] + 0.5) * 2.0 - 0.5)).length() < 1e-4);
        assert_eq!(s.landmarks_at(None, 256), s.landmarks(None));
    }

    #[test]
    fn degenerate_sizes_do_not_panic() {
        let s = subject(SEED, 0);
        assert_eq!(s.render(None, 0).width(), 0);
        assert_eq!(s.render(None, 1).width(), 1);
        let pose = Pose { canvas: (0, 5), ..Pose::default() };
        assert_eq!(s.render_posed(None, &pose).0.height(), 5);
        for (scale, rotation) in [(0.0, 0.0), (f32::NAN, f32::NAN), (1e6, 1.0)] {
            let pose = Pose { scale, rotation, canvas: (8, 8), ..Pose::default() };
            let (img, _) = s.render_posed(Some((Expression::Fear, 0.5)), &pose);
            assert_eq!(img.len(), 8 * 8 * 4);
        }
    }
}
