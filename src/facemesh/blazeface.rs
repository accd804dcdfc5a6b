//! Faces in a photo by BlazeFace (Bazarevsky et al. 2019), MediaPipe's short-range detector:
//! 896 anchors on 16×16 and 8×8 grids of a 128-pixel image, each with a score and a box with
//! six keypoints (the eyes, the nose tip, the mouth, the ears) relative to it; the boxes that
//! pass [`MIN_SCORE`] are merged by weighted non-maximum suppression as MediaPipe does.
//!
//! The photo is seen whole (letterboxed into the square), then, where that finds nothing, turned
//! by ±45° (rolled faces), and in overlapping tiles where faces are missing or seen small (one
//! that is 60 pixels wide in a 1920-pixel photo is 4 pixels of the whole). See [`find`].

use glam::Vec2;

use super::crop::{Pyramid, Region};
use super::net::{ANCHOR_VALUES, ANCHORS, DETECT_SIDE, NetError, Networks};

/// The lowest score (after the sigmoid) of a face.
pub const MIN_SCORE: f32 = 0.5;
/// Boxes overlapping more than this (intersection over union) are one face.
const SAME_FACE: f32 = 0.3;

/// A face found: its box and keypoints in the photo's pixels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Detection {
    /// The detector's score, 0–1.
    pub score: f32,
    /// The box's centre.
    pub centre: Vec2,
    /// The box's width and height (about the brows to the chin, ear to ear), along its roll.
    pub size: Vec2,
    /// The box's roll, radians (0 for the upright pass).
    pub angle: f32,
    /// The subject's right eye (on the image's left), left eye, nose tip, mouth, right ear,
    /// left ear.
    pub keypoints: [Vec2; 6],
}

impl Detection {
    /// The face's roll from its eyes, radians (0 upright; positive clockwise on screen).
    pub fn roll(&self) -> f32 {
        let d = self.keypoints[1] - self.keypoints[0];
        d.y.atan2(d.x)
    }

    /// The axis-aligned box around the rolled one: left, top, width, height.
    pub fn bounds(&self) -> [f32; 4] {
        let (c, s) = (self.angle.cos().abs(), self.angle.sin().abs());
        let w = self.size.x * c + self.size.y * s;
        let h = self.size.x * s + self.size.y * c;
        [self.centre.x - w / 2.0, self.centre.y - h / 2.0, w, h]
    }

    /// Whether `p` lies in the box around its roll.
    fn contains(&self, p: Vec2) -> bool {
        let [x, y, w, h] = self.bounds();
        (x..x + w).contains(&p.x) && (y..y + h).contains(&p.y)
    }

    fn iou(&self, other: &Detection) -> f32 {
        let [ax, ay, aw, ah] = self.bounds();
        let [bx, by, bw, bh] = other.bounds();
        let w = ((ax + aw).min(bx + bw) - ax.max(bx)).max(0.0);
        let h = ((ay + ah).min(by + bh) - ay.max(by)).max(0.0);
        let inter = w * h;
        inter / (aw * ah + bw * bh - inter).max(1e-6)
    }
}

/// The anchors' centres in the 128-pixel image's unit square, in the network's order: two per
/// cell of the 16×16 grid (stride 8), then six per cell of the 8×8 grid (stride 16).
fn anchors() -> &'static [Vec2] {
    static ANCHOR_CENTRES: std::sync::OnceLock<Vec<Vec2>> = std::sync::OnceLock::new();
    ANCHOR_CENTRES.get_or_init(|| {
        let mut all = Vec::with_capacity(ANCHORS);
        for (grid, per_cell) in [(16, 2), (8, 6)] {
            for y in 0..grid {
                for x in 0..grid {
                    let centre = Vec2::new(x as f32 + 0.5, y as f32 + 0.5) / grid as f32;
                    all.extend(std::iter::repeat_n(centre, per_cell));
                }
            }
        }
        all
    })
}

fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + (-x.clamp(-100.0, 100.0)).exp())
}

/// The faces BlazeFace sees in `region` of the photo (before suppression).
fn in_region(
    nets: &Networks,
    photo: &Pyramid,
    region: &Region,
) -> Result<Vec<Detection>, NetError> {
    let rgb: Vec<f32> =
        photo.sample(region, DETECT_SIDE, Some([0.0; 3])).iter().map(|v| v * 2.0 - 1.0).collect();
    let (values, logits) = nets.detect(&rgb)?;
    let side = DETECT_SIDE as f32;
    let scale = region.scale(DETECT_SIDE);
    let mut found = Vec::new();
    for (i, (&logit, anchor)) in logits.iter().zip(anchors()).enumerate() {
        let score = sigmoid(logit);
        if score < MIN_SCORE {
            continue;
        }
        let v = &values[i * ANCHOR_VALUES..(i + 1) * ANCHOR_VALUES];
        // Offsets in input pixels from the anchor's centre; the region's grid in input pixels.
        let at = |dx: f32, dy: f32| {
            region.to_photo(anchor.x * side + dx, anchor.y * side + dy, DETECT_SIDE)
        };
        found.push(Detection {
            score,
            centre: at(v[0], v[1]),
            size: Vec2::new(v[2], v[3]) * scale,
            angle: region.angle,
            keypoints: std::array::from_fn(|k| at(v[4 + 2 * k], v[5 + 2 * k])),
        });
    }
    Ok(found)
}

/// Weighted non-maximum suppression: the best box and every box overlapping it become one
/// face, their boxes and keypoints averaged by score; the best score is kept.
fn suppress(mut found: Vec<Detection>) -> Vec<Detection> {
    found.sort_by(|a, b| b.score.total_cmp(&a.score));
    let mut faces = Vec::new();
    while let Some(best) = found.first().copied() {
        let (same, rest): (Vec<Detection>, Vec<Detection>) =
            found.into_iter().partition(|d| d.iou(&best) > SAME_FACE);
        let total: f32 = same.iter().map(|d| d.score).sum();
        let mean = |f: &dyn Fn(&Detection) -> Vec2| {
            same.iter().map(|d| f(d) * d.score).sum::<Vec2>() / total
        };
        faces.push(Detection {
            centre: mean(&|d| d.centre),
            size: mean(&|d| d.size),
            keypoints: std::array::from_fn(|k| mean(&|d| d.keypoints[k])),
            ..best
        });
        found = rest;
    }
    faces
}

/// Rolls tried where the upright photo shows no face, radians (±45°).
const ROLLS: [f32; 2] = [std::f32::consts::FRAC_PI_4, -std::f32::consts::FRAC_PI_4];
/// The tiles' side as a share of the photo's shorter side, and their step as a share of their
/// side.
const TILE: f32 = 0.4;
const TILE_STEP: f32 = 0.5;

/// A face whose box is narrower than this many pixels of the detector's 128 is not trusted
/// alone: seen that small, BlazeFace's box is loose (measured: a 200-pixel face in a 1920-pixel
/// photo boxed at 540 pixels), so unless the closer look finds it again the tiles are searched.
const SMALL_IN_WHOLE: f32 = 24.0;

/// The faces in the photo, largest first: BlazeFace on the whole photo; where that finds none,
/// on the photo turned by ±45°; each face seen small there looked at again closer. Where no
/// face is found, or only faces seen small that the closer look does not confirm, the photo is
/// searched in tiles of 40 % of its shorter side overlapping by half (about 30 of them for a
/// 16:9 photo); a face the tiles find replaces the boxes around its centre.
pub fn find(nets: &Networks, photo: &Pyramid) -> Result<Vec<Detection>, NetError> {
    let (w, h) = photo.size();
    let whole = Region {
        centre: Vec2::new(w as f32 - 1.0, h as f32 - 1.0) / 2.0,
        side: w.max(h) as f32,
        angle: 0.0,
    };
    let mut found = suppress(in_region(nets, photo, &whole)?);
    for angle in ROLLS {
        if !found.is_empty() {
            break;
        }
        // The square turned: its side reaches the corners of the photo.
        let side = (w as f32).hypot(h as f32);
        found = suppress(in_region(nets, photo, &Region { side, angle, ..whole })?);
    }
    let [small, loose] = [SMALL_IN_WHOLE, LOOSE_IN_WHOLE].map(|px| px * whole.scale(DETECT_SIDE));
    // Whether some face is sure: seen large enough whole, or found again closer.
    let mut sure = false;
    for d in &mut found {
        let size = d.size.max_element();
        sure |= size >= small;
        if size < loose
            && let Some(again) = closer(nets, photo, d)?
        {
            *d = again;
            sure = true;
        }
    }
    if !sure {
        let tiled = suppress(in_tiles(nets, photo)?);
        found.retain(|d| !tiled.iter().any(|t| d.contains(t.centre)));
        found.extend(tiled);
    }
    let mut faces = suppress(found);
    faces.sort_by(|a, b| (b.size.x * b.size.y).total_cmp(&(a.size.x * a.size.y)));
    Ok(faces)
}

/// A face whose box is narrower than this many pixels of the detector's 128 is looked at once
/// more, closer ([`closer`]).
const LOOSE_IN_WHOLE: f32 = 48.0;

/// `d` seen again in a square of 1.5 times its box: the best face found there whose centre is
/// in `d`'s box, if any.
fn closer(nets: &Networks, photo: &Pyramid, d: &Detection) -> Result<Option<Detection>, NetError> {
    let region = Region { centre: d.centre, side: 1.5 * d.size.max_element(), angle: 0.0 };
    let again = suppress(in_region(nets, photo, &region)?);
    Ok(again.into_iter().find(|a| d.contains(a.centre)))
}

/// BlazeFace on tiles of 40 % of the photo's shorter side, overlapping by half.
fn in_tiles(nets: &Networks, photo: &Pyramid) -> Result<Vec<Detection>, NetError> {
    let (w, h) = photo.size();
    let side = TILE * w.min(h) as f32;
    let step = side * TILE_STEP;
    let count = |extent: usize| ((extent as f32 - side) / step).ceil().max(0.0) as usize + 1;
    let mut found = Vec::new();
    for j in 0..count(h) {
        for i in 0..count(w) {
            let x = (side / 2.0 + i as f32 * step).min(w as f32 - side / 2.0);
            let y = (side / 2.0 + j as f32 * step).min(h as f32 - side / 2.0);
            let tile = Region { centre: Vec2::new(x, y) - Vec2::splat(0.5), side, angle: 0.0 };
            found.extend(in_region(nets, photo, &tile)?);
        }
    }
    Ok(found)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_anchors_are_the_networks_896() {
        let a = anchors();
        assert_eq!(a.len(), ANCHORS);
        assert_eq!(a[0], Vec2::splat(1.0 / 32.0));
        assert_eq!(a[1], a[0]);
        assert_eq!(a[512], Vec2::splat(1.0 / 16.0));
        assert_eq!(a[895], Vec2::splat(15.0 / 16.0));
    }

    #[test]
    fn overlapping_boxes_merge_by_score() {
        let d = |x: f32, score: f32| Detection {
            score,
            centre: Vec2::new(x, 50.0),
            size: Vec2::splat(20.0),
            angle: 0.0,
            keypoints: [Vec2::new(x, 50.0); 6],
        };
        let faces = suppress(vec![d(50.0, 0.6), d(52.0, 0.9), d(200.0, 0.7)]);
        assert_eq!(faces.len(), 2);
        assert_eq!(faces[0].score, 0.9);
        assert!((faces[0].centre.x - (50.0 * 0.6 + 52.0 * 0.9) / 1.5).abs() < 1e-4);
        assert_eq!(faces[1].centre.x, 200.0);
    }
}
