//! The mouth interior (docs/design.md "Mouth interior"): inside the inner lips a ratio image has
//! nothing to work with. The neutral target shows a closed lip line, the expression shows teeth,
//! gums and shadow, so R = teeth / lips, per channel, turns the target's lips into glowing cyan or
//! white teeth. There the output takes a mouth instead of a ratio:
//!
//! - a target whose mouth is closed takes the **sample's** mouth: A′ (unfiltered) at the
//!   interior's position in A′, carried to the target's exposure and colour balance by a gain
//!   measured once per plan ([`skin_gain`]), out = g ⊙ a″ — opaque at every φ (the interior
//!   itself is a sliver at small φ and opens with the shape, so nothing fades in half-transparent);
//! - a target whose mouth is already open keeps **its own**: its interior warped, R = 1, so that
//!   φ = 0 is still the photo and its own teeth are never divided by the sample's lips;
//! - `warp` (R = 1 everywhere) keeps its own; `aam` has no interior rule (its ratio is an exact
//!   texture change).
//!
//! The lips themselves, between the outer and inner contours, keep the ratio.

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

/// What fills the mouth interior.
#[derive(Clone, Debug, PartialEq)]
pub enum MouthFill {
    /// The target's own pixels there, warped (R = 1).
    Own,
    /// The sample's mouth: `image` (A′ unfiltered, grey for a grey target) read at the vertices'
    /// positions in A′, times `gain` per channel in linear light.
    Sample {
        /// A′ as loaded, without the prefilter.
        image: RgbaImage,
        /// g: target skin over sample skin, linear light, per channel.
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

/// g = (robust mean of the target's skin) / (robust mean of the sample's skin), per channel in
/// linear light: the medians of B and of A at the same points of the cheeks, chin and nose, read
/// through the mesh's correspondence (`target_pos` in B, `sample_pos` in A). A grey target
/// takes the ratio of luminances in every channel.
pub fn skin_gain(
    mesh: &FaceMesh,
    target: &RgbaImage,
    target_pos: &[Vec2],
    sample: &RgbaImage,
    sample_pos: &[Vec2],
    grey: bool,
) -> [f32; 3] {
    let skin = |i: u32| SKIN_LANDMARKS.iter().any(|r| r.contains(&(i as usize)));
    // The centroid and the points halfway from it to each vertex.
    const POINTS: [[f32; 3]; 4] = [
        [1.0 / 3.0, 1.0 / 3.0, 1.0 / 3.0],
        [2.0 / 3.0, 1.0 / 6.0, 1.0 / 6.0],
        [1.0 / 6.0, 2.0 / 3.0, 1.0 / 6.0],
        [1.0 / 6.0, 1.0 / 6.0, 2.0 / 3.0],
    ];
    let (mut b, mut a) = (Vec::new(), Vec::new());
    for t in mesh.triangles.iter().filter(|t| t.iter().all(|&i| skin(i))) {
        let at = |pos: &[Vec2], l: [f32; 3]| {
            let p = t.map(|i| pos.get(i as usize).copied().unwrap_or(Vec2::ZERO));
            p[0] * l[0] + p[1] * l[1] + p[2] * l[2]
        };
        for l in POINTS {
            b.push(sample_rgb(target, at(target_pos, l)));
            a.push(sample_rgb(sample, at(sample_pos, l)));
        }
    }
    if b.is_empty() {
        return [1.0; 3];
    }
    let luminance = |c: Vec3| c.dot(Vec3::new(0.2126, 0.7152, 0.0722));
    let gain = |num: f32, den: f32| (num / den.max(1e-4)).clamp(1.0 / GAIN_LIMIT, GAIN_LIMIT);
    if grey {
        let (lb, la) = (median(b.iter().map(|&c| luminance(c))), median(a.iter().map(|&c| luminance(c))));
        return [gain(lb, la); 3];
    }
    std::array::from_fn(|k| gain(median(b.iter().map(|c| c[k])), median(a.iter().map(|c| c[k]))))
}

/// The median of some values (the upper one of an even count).
fn median(values: impl Iterator<Item = f32>) -> f32 {
    let mut v: Vec<f32> = values.filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return 0.0;
    }
    let mid = v.len() / 2;
    *v.select_nth_unstable_by(mid, f32::total_cmp).1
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
        assert_eq!(median([3.0, 1.0, 2.0, f32::NAN].into_iter()), 2.0);
    }
}
