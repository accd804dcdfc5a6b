//! The mouth interior (docs/design.md "Mouth interior"): inside the inner lips a ratio image has
//! nothing to work with. The neutral target shows a closed lip line, the expression shows teeth,
//! gums and shadow, so R = teeth / lips, per channel, turns the target's lips into glowing cyan or
//! white teeth. There the output takes a mouth instead of a ratio:
//!
//! - a target whose mouth is closed takes the **sample's** mouth: A′ (unfiltered) at the
//!   interior's position in A′, carried to the target's exposure and colour balance by a gain
//!   measured once per plan ([`skin_gain`]), out = g ⊙ a″ — opaque at every φ (the interior
//!   itself is a sliver at small φ and opens with the shape, so nothing fades in half-transparent);
//! - a target whose mouth is already open keeps **its own**: its interior warped, so that φ = 0
//!   is still the photo and its own teeth are never divided by the sample's lips;
//! - either way the interior is no brighter at φ = 1 than the target's brightest skin
//!   ([`skin_ceiling`], [`interior_scale`]): the sample's mouth is scaled down to it, the
//!   target's own by a ratio that reaches that scale at φ = 1, which leaves φ = 0 the photo;
//! - `warp` (R = 1 everywhere) keeps its own; `aam` has no interior rule (its ratio is an exact
//!   texture change).
//!
//! The lips themselves, between the outer and inner contours, keep the ratio, except at the
//! inner edge of lips already apart ([`fade_open_lips`]).

use glam::{Vec2, Vec3};
use image::RgbaImage;

use crate::landmarks::ibug68;
use crate::mesh::FaceMesh;
use crate::texture::sample::sample_rgb;

/// A neutral mouth whose inner-lip polygon covers at least this many squared inter-ocular
/// distances counts as open (teeth showing): for a mouth about 0.8 inter-ocular distances wide
/// that is lips about 0.04 of it apart, 2–3 px on a 256-pixel canonical face. A closed mouth is
/// annotated with the inner lips on one line (area 0, or what the mesh's 0.5 px separation gives).
pub const OPEN_MOUTH_AREA: f32 = 0.02;
/// The skin gain is kept within [1/4, 4]: beyond, the two faces' exposures are not comparable
/// (a sample lit for another scene), and a wild gain would print a black or white mouth.
const GAIN_LIMIT: f32 = 4.0;
/// Landmarks whose triangles measure skin for the gain: the jaw line and the nose (cheeks, chin,
/// nose); eyes, brows and lips are not skin, and the forehead anchors may fall on hair.
const SKIN_LANDMARKS: [std::ops::Range<usize>; 2] = [ibug68::JAW, 27..36];

/// Which mouth a plan's interior takes (`--mouth`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum MouthChoice {
    /// The sample's for a closed mouth, the target's own for one already open ([`is_open`]).
    #[default]
    Auto,
    /// The target's own, warped, whatever its mouth (the interior of a closed mouth is then its
    /// lip line, stretched).
    Own,
    /// The sample's, even where the target's mouth is open (φ = 0 then shows the sample's mouth
    /// in the target's opening, not the photo).
    Sample,
}

impl MouthChoice {
    /// Every choice, in the order of the docs.
    pub const ALL: [MouthChoice; 3] = [MouthChoice::Auto, MouthChoice::Own, MouthChoice::Sample];

    /// The name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            MouthChoice::Auto => "auto",
            MouthChoice::Own => "own",
            MouthChoice::Sample => "sample",
        }
    }
}

/// What fills the mouth interior.
#[derive(Clone, Debug, PartialEq)]
pub enum MouthFill {
    /// The target's own pixels there, warped, times a ratio R that reaches `ratio` at φ = 1:
    /// out = b·((R − 1)·φ + 1), so φ = 0 is the photo.
    Own {
        /// R at φ = 1: 1, or less where the target's own teeth are brighter than its skin.
        ratio: f32,
    },
    /// The sample's mouth: `image` (A′ unfiltered, grey for a grey target) read at the vertices'
    /// positions in A′, times `gain`, in linear light: out = gain ⊙ a″.
    Sample {
        /// A′ as loaded, without the prefilter.
        image: RgbaImage,
        /// The exposure gain ([`skin_gain`]) and the ceiling's scale, per channel.
        gain: [f32; 3],
    },
}

/// The triangles inside the inner lips and what they show.
#[derive(Clone, Debug, PartialEq)]
pub struct MouthInterior {
    /// Indices into the mesh's triangles.
    pub triangles: Vec<usize>,
    /// What they show.
    pub fill: MouthFill,
    /// Below this φ (> 0) a [`MouthFill::Sample`] interior shows the target, out = b: the lips
    /// have not yet parted by [`MOUTH_OPENS`] beyond the mesh's own separation of a closed mouth
    /// (half a pixel), whose sliver would otherwise print a line of the sample's teeth at φ = 0.
    pub opens_at: f32,
}

/// The opening, pixels between the middle inner-lip points (62, 66), at which the sample's mouth
/// shows: one pixel more than the target's own at φ = 0.
pub const MOUTH_OPENS: f32 = 1.0;

/// The φ at which the middle of the inner lips of S(φ) = lerp(`pos0`, `pos1`, φ) has opened by
/// [`MOUTH_OPENS`] pixels: in (0, 1], or above 1 (never, at this expression) when it opens less.
pub fn opens_at(pos0: &[Vec2], pos1: &[Vec2]) -> f32 {
    let gap = |p: &[Vec2]| p.get(66).zip(p.get(62)).map_or(0.0, |(&l, &u)| l.distance(u));
    let (g0, g1) = (gap(pos0), gap(pos1));
    if g1 - g0 <= 0.0 { f32::INFINITY } else { (MOUTH_OPENS / (g1 - g0)).max(1e-6) }
}

pub use crate::texture::color::LUMINANCE;

/// The quantile of the skin's luminance that is its brightest: the 99.5th percentile keeps a
/// few specular pixels of the nose or a stray hair from setting it.
const CEILING_QUANTILE: f32 = 0.995;
/// The quantile of the interior's luminance that the ceiling is put on: at most 1 % of the
/// mouth, its brightest glints, stays above the skin.
const INTERIOR_QUANTILE: f32 = 0.99;

/// The target's brightest skin, linear luminance: the `CEILING_QUANTILE` of the pixels of B
/// in the triangles of the cheeks, chin and nose (as [`skin_gain`] measures skin). `None` where
/// the mesh has no such triangle.
pub fn skin_ceiling(mesh: &FaceMesh, target: &RgbaImage, target_pos: &[Vec2]) -> Option<f32> {
    let tris: Vec<[u32; 3]> =
        mesh.triangles.iter().copied().filter(|t| t.iter().all(|&i| is_skin(i))).collect();
    quantile(luminances(&tris, target, target_pos), CEILING_QUANTILE)
}

/// The scale that brings the mouth interior down to the skin's brightness: the interior is
/// `triangles` of the mesh at `positions` in `image`, times `gain`; its `INTERIOR_QUANTILE`
/// luminance is put on `ceiling` where it is brighter. Teeth lie in the mouth's shade; a scale of
/// the whole interior keeps the gaps and shading between them, where a clamp per pixel flattened
/// bright teeth into a patch. 1 when nothing is brighter (or the interior has no pixel).
pub fn interior_scale(
    mesh: &FaceMesh,
    triangles: &[usize],
    image: &RgbaImage,
    positions: &[Vec2],
    gain: f32,
    ceiling: f32,
) -> f32 {
    let tris: Vec<[u32; 3]> = triangles.iter().map(|&t| mesh.triangles[t]).collect();
    match quantile(luminances(&tris, image, positions), INTERIOR_QUANTILE) {
        Some(y) if y * gain > ceiling => ceiling / (y * gain),
        _ => 1.0,
    }
}

/// Linear luminances of `image`'s pixels covered by `triangles` at `positions`.
fn luminances(triangles: &[[u32; 3]], image: &RgbaImage, positions: &[Vec2]) -> Vec<f32> {
    let luminance = Vec3::from_array(LUMINANCE);
    linear_pixels(triangles, image, positions).into_iter().map(|c| c.dot(luminance)).collect()
}

/// Linear RGB of `image`'s pixels covered by `triangles` at `positions`.
fn linear_pixels(triangles: &[[u32; 3]], image: &RgbaImage, positions: &[Vec2]) -> Vec<Vec3> {
    let (w, h) = image.dimensions();
    let raw = image.as_raw();
    let codec = crate::texture::color::Codec::get();
    let mut pixels = Vec::new();
    crate::mesh::raster::rasterize(triangles, positions, w, h, |i, _, _| {
        pixels.push(Vec3::from_array([0, 1, 2].map(|k| codec.decode(raw[4 * i + k]))));
    });
    pixels
}

/// The `q` quantile of some values (`None` for none).
fn quantile(mut values: Vec<f32>, q: f32) -> Option<f32> {
    if values.is_empty() {
        return None;
    }
    let k = ((values.len() - 1) as f32 * q).round() as usize;
    Some(*values.select_nth_unstable_by(k, f32::total_cmp).1)
}

/// Whether vertex `i` is a landmark of skin for the measures: jaw or nose.
fn is_skin(i: u32) -> bool {
    SKIN_LANDMARKS.iter().any(|r| r.contains(&(i as usize)))
}

/// The mesh's triangles inside the inner lips of `positions` (a shape of the mesh, such as
/// S(1)): all three vertices inner-lip landmarks, the centroid inside their polygon. Empty for a
/// mesh without the 68-point scheme.
pub fn interior_triangles(mesh: &FaceMesh, positions: &[Vec2]) -> Vec<usize> {
    if mesh.num_landmarks != ibug68::NUM_POINTS || positions.len() < ibug68::NUM_POINTS {
        return Vec::new();
    }
    let polygon = &positions[ibug68::INNER_LIPS];
    mesh.triangles
        .iter()
        .enumerate()
        .filter(|(_, t)| t.iter().all(|&i| ibug68::INNER_LIPS.contains(&(i as usize))))
        .filter(|(_, t)| {
            let centroid = t.iter().map(|&i| positions[i as usize]).sum::<Vec2>() / 3.0;
            inside(polygon, centroid)
        })
        .map(|(k, _)| k)
        .collect()
}

/// Whether the inner lips of `landmarks` (68 points) are apart: the mouth shows its interior.
pub fn is_open(landmarks: &[Vec2]) -> bool {
    let Some(lips) = landmarks.get(ibug68::INNER_LIPS) else { return false };
    let shape = crate::landmarks::Shape::new(landmarks.to_vec());
    let Ok(iod) = ibug68::inter_ocular(&shape) else { return false };
    polygon_area(lips) >= OPEN_MOUTH_AREA * iod * iod
}

/// Fades the ratio out towards the inner lips when the target's mouth is already open
/// ([`is_open`]): its mask weight at the inner-lip vertices becomes 0, so the face mask m is 0
/// over about two thirds of the way from the inner to the outer lip contour (m is 0 below weight
/// 1 − feather) and rises to the outer one. A
/// closed sample neutral shows the dark line where its lips meet, its expression a lit lip edge
/// beside teeth, so the sample's ratio along its inner lips brightens by half again; that is
/// right on a closed target (its own lip line opens into lit lip) and wrong on an open one, whose
/// lips' inner edge and teeth are lit already: they glowed as a white rim, wider where the
/// landmarks put the inner lips a pixel or two onto the teeth. Returns whether it faded.
pub fn fade_open_lips(mesh: &mut FaceMesh, target_landmarks: &[Vec2]) -> bool {
    if !is_open(target_landmarks) {
        return false;
    }
    if let Some(inner) = mesh.mask.get_mut(ibug68::INNER_LIPS) {
        inner.fill(0.0);
    }
    true
}

/// g = (robust mean of the target's skin) / (robust mean of the sample's skin), in linear
/// luminance: the medians of B and of A at the same points of the cheeks, chin and nose, read
/// through the mesh's correspondence (`target_pos` in B, `sample_pos` in A). One gain for every
/// channel: it matches the two photos' exposure. Between two people a ratio per channel measures
/// their skin tones, not the photos' colour balance, and tinted the sample's teeth.
pub fn skin_gain(
    mesh: &FaceMesh,
    target: &RgbaImage,
    target_pos: &[Vec2],
    sample: &RgbaImage,
    sample_pos: &[Vec2],
) -> f32 {
    let skin = |image, pos| skin_luminance(mesh, image, pos, 0.5);
    match (skin(target, target_pos), skin(sample, sample_pos)) {
        (Some(b), Some(a)) => (b / a.max(1e-4)).clamp(1.0 / GAIN_LIMIT, GAIN_LIMIT),
        _ => 1.0,
    }
}

/// The whites of the eyes that set the white balance: the brightest this share of the pixels
/// inside the two eye contours (the iris, the pupil and the lashes are darker).
const SCLERA_SHARE: f32 = 0.3;
/// Fewer sclera pixels than this (a small or closed eye) set no white balance.
const MIN_SCLERA: usize = 6;
/// Each channel's white balance is kept within [1/1.25, 1.25]: beyond, the "white" is not
/// (a reddened eye, a reflection of a coloured light).
const BALANCE_LIMIT: f32 = 1.25;

/// A face's white in `image` at its 68 `positions`: the median colour of the brightest
/// [`SCLERA_SHARE`] of the pixels inside its eye contours, linear RGB over its luminance (its
/// colour cast: 1, 1, 1 for a neutral white). `None` where too few pixels are seen.
pub fn sclera_cast(image: &RgbaImage, positions: &[Vec2]) -> Option<Vec3> {
    if positions.len() < ibug68::NUM_POINTS {
        return None;
    }
    let fan = |eye: std::ops::Range<usize>| {
        let first = eye.start as u32;
        (eye.start as u32 + 1..eye.end as u32 - 1).map(move |i| [first, i, i + 1])
    };
    let tris: Vec<[u32; 3]> = fan(ibug68::LEFT_EYE).chain(fan(ibug68::RIGHT_EYE)).collect();
    let mut pixels = linear_pixels(&tris, image, positions);
    let luminance = Vec3::from_array(LUMINANCE);
    pixels.sort_by(|a, b| b.dot(luminance).total_cmp(&a.dot(luminance)));
    let bright = &pixels[..(pixels.len() as f32 * SCLERA_SHARE) as usize];
    if bright.len() < MIN_SCLERA {
        return None;
    }
    let median = |k: usize| {
        let mut v: Vec<f32> = bright.iter().map(|p| p[k]).collect();
        v.sort_by(f32::total_cmp);
        v[v.len() / 2]
    };
    let white = Vec3::new(median(0), median(1), median(2));
    let y = white.dot(luminance);
    (y > 1e-4).then(|| white / y)
}

/// The sample's mouth brought to the target's white balance: per channel, the target's white
/// cast over the sample's ([`sclera_cast`]), clamped to [1/1.25, 1.25], then scaled to keep the
/// luminance (the exposure is [`skin_gain`]'s). 1, 1, 1 where either face's whites are not
/// seen, and for a grey target (a grey sample then has no cast either).
pub fn white_balance(
    target: &RgbaImage,
    target_pos: &[Vec2],
    sample: &RgbaImage,
    sample_pos: &[Vec2],
) -> [f32; 3] {
    let (Some(t), Some(s)) = (sclera_cast(target, target_pos), sclera_cast(sample, sample_pos))
    else {
        return [1.0; 3];
    };
    let ratio = (t / s.max(Vec3::splat(1e-4)))
        .clamp(Vec3::splat(1.0 / BALANCE_LIMIT), Vec3::splat(BALANCE_LIMIT));
    (ratio / ratio.dot(Vec3::from_array(LUMINANCE))).to_array()
}

/// A face's skin in `image` at the mesh's `positions`, linear luminance: the `q` quantile over
/// the cheeks, chin and nose (the triangles of the jaw and nose landmarks, read at each one's
/// centroid and halfway from it to each vertex); 0.5 for a robust mean. `None` where the mesh has
/// no such triangle.
pub fn skin_luminance(
    mesh: &FaceMesh,
    image: &RgbaImage,
    positions: &[Vec2],
    q: f32,
) -> Option<f32> {
    const POINTS: [[f32; 3]; 4] = [
        [1.0 / 3.0, 1.0 / 3.0, 1.0 / 3.0],
        [2.0 / 3.0, 1.0 / 6.0, 1.0 / 6.0],
        [1.0 / 6.0, 2.0 / 3.0, 1.0 / 6.0],
        [1.0 / 6.0, 1.0 / 6.0, 2.0 / 3.0],
    ];
    let luminance = Vec3::from_array(LUMINANCE);
    let mut y = Vec::new();
    for t in mesh.triangles.iter().filter(|t| t.iter().all(|&i| is_skin(i))) {
        let p = t.map(|i| positions.get(i as usize).copied().unwrap_or(Vec2::ZERO));
        for l in POINTS {
            y.push(sample_rgb(image, p[0] * l[0] + p[1] * l[1] + p[2] * l[2]).dot(luminance));
        }
    }
    quantile(y.into_iter().filter(|v| v.is_finite()).collect(), q)
}

/// The area of a simple polygon (shoelace), whatever its winding.
fn polygon_area(points: &[Vec2]) -> f32 {
    let n = points.len();
    (0..n).map(|i| points[i].perp_dot(points[(i + 1) % n])).sum::<f32>().abs() * 0.5
}

/// Whether `p` lies inside the polygon (even-odd rule).
fn inside(polygon: &[Vec2], p: Vec2) -> bool {
    let n = polygon.len();
    let mut inside = false;
    for i in 0..n {
        let (a, b) = (polygon[i], polygon[(i + 1) % n]);
        if (a.y > p.y) != (b.y > p.y) && p.x < a.x + (p.y - a.y) / (b.y - a.y) * (b.x - a.x) {
            inside = !inside;
        }
    }
    inside
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn polygons_measure_and_contain() {
        let square = [Vec2::ZERO, Vec2::new(4.0, 0.0), Vec2::new(4.0, 2.0), Vec2::new(0.0, 2.0)];
        assert_eq!(polygon_area(&square), 8.0);
        assert!(inside(&square, Vec2::new(1.0, 1.0)));
        assert!(!inside(&square, Vec2::new(5.0, 1.0)));
        assert_eq!(quantile(vec![3.0, 1.0, 2.0], 0.5), Some(2.0));
        assert_eq!(quantile(vec![], 0.5), None);
    }
}
