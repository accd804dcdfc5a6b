//! Expression geometry: the full-intensity displacement of every landmark, as a smooth non-linear
//! function of the neutral face's measurements.
//!
//! Each expression is described by a handful of region motions ([`Motion`]: brow ends, lids, lip
//! corners and centres, jaw drop, cheeks, nose) whose amplitudes are products and powers of the
//! face's ratios to the average face, for example a smile lifts the lip corners by
//! `7 · m² / w` px (`m` mouth width, `w` face width, both relative to the mean) and surprise drops
//! the jaw by `13 · l²` px (`l` face length). The motions are then spread over the points of each
//! region with fixed profiles (a lip point at horizontal position `t ∈ [−1, 1]` follows the corners
//! with weight `|t|^2.2` vertically and `|t|` horizontally). A per-person gain and jitter
//! ([`super::face::ExprNoise`]) keeps the relation from being exactly deterministic, as in real
//! data. Intensity `φ` scales the displacement linearly, so `φ = 0` is the neutral face exactly.

use glam::Vec2;

use super::face::{ExprNoise, Geometry, MID_X};
use crate::expression::Expression;

/// Position of `e` in [`Expression::EVERY`] (the six of [`Expression::ALL`], then contempt).
pub(crate) fn index(e: Expression) -> usize {
    match e {
        Expression::Anger => 0,
        Expression::Disgust => 1,
        Expression::Fear => 2,
        Expression::Happy => 3,
        Expression::Sadness => 4,
        Expression::Surprise => 5,
        Expression::Contempt => 6,
    }
}

/// Region motions of one expression at full intensity. `(out, up)` pairs are in pixels, `out`
/// away from the midline and `up` towards the top of the image.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Motion {
    /// Outer brow end (17, 26).
    pub brow_outer: (f32, f32),
    /// Inner brow end (21, 22).
    pub brow_inner: (f32, f32),
    /// Extra lift of the brow's middle (negative flattens the arch).
    pub brow_mid_up: f32,
    /// Upper lid (37, 38, 43, 44) lift.
    pub lid_upper_up: f32,
    /// Lower lid (40, 41, 46, 47) lift.
    pub lid_lower_up: f32,
    /// Lip corners (48, 54, and the inner corners 60, 64).
    pub corner: (f32, f32),
    /// Lift of the upper lip's outer contour at the centre.
    pub upper_outer_up: f32,
    /// Lift of the lower lip's outer contour at the centre.
    pub lower_outer_up: f32,
    /// Lift of the upper lip's inner contour at the centre.
    pub upper_inner_up: f32,
    /// Lift of the lower lip's inner contour at the centre.
    pub lower_inner_up: f32,
    /// Chin drop (point 8); spread along the jaw as `sin²θ`.
    pub jaw_drop: f32,
    /// Outward motion of the mid jaw (cheeks), peaking at points 4 and 12.
    pub cheek_out: f32,
    /// Alae (31, 35).
    pub ala: (f32, f32),
    /// Nose tip (30) lift.
    pub tip_up: f32,
}

/// The face's ratios to the mean face, the inputs of every amplitude.
struct Ratios {
    w: f32,
    l: f32,
    m: f32,
    b: f32,
    e: f32,
    a: f32,
    arch: f32,
    /// Philtrum: gap between the nose bottom and the upper lip, px.
    ph: f32,
    mw: f32,
    ul: f32,
    ll: f32,
}

fn ratios(g: &Geometry) -> Ratios {
    Ratios {
        w: g.fw / 145.0,
        l: g.chin_d / 103.0,
        m: g.mw / 52.0,
        b: g.bh / 20.0,
        e: g.eh / 10.0,
        a: g.age,
        arch: g.arch,
        ph: ((g.my - g.ul) - (g.nl + 5.5)).max(1.0),
        mw: g.mw,
        ul: g.ul,
        ll: g.ll,
    }
}

/// The region motions of `e` for the face `g` (paper's "shape": the ground truth the ASM
/// expression model has to learn).
pub(crate) fn motion(g: &Geometry, e: Expression) -> Motion {
    let r = ratios(g);
    match e {
        Expression::Happy => {
            let drop = 0.6 + 3.6 * r.m * r.m / r.l;
            Motion {
                corner: (3.0 * r.m.powf(1.5) + 1.0, 7.0 * r.m * r.m / r.w * (0.85 + 0.3 * r.a)),
                upper_outer_up: 0.8 + 0.4 * r.ul / 5.5,
                upper_inner_up: 1.2,
                lower_outer_up: -drop,
                lower_inner_up: -(drop + 1.0 + 0.5 * r.m),
                lid_upper_up: -0.6 * r.e,
                lid_lower_up: 2.0 * r.e * r.e / r.w,
                cheek_out: 1.5 * r.w * r.w,
                ala: (0.8, 1.2),
                tip_up: 0.3,
                brow_outer: (0.0, -0.8),
                brow_inner: (0.0, -0.3),
                jaw_drop: 1.5 * r.l,
                ..Motion::default()
            }
        }
        Expression::Surprise => {
            let jaw = 13.0 * r.l * r.l;
            Motion {
                brow_outer: (0.0, 5.5 + 3.5 * r.b * r.b),
                brow_inner: (0.0, 6.0 + 3.5 * r.b * r.b),
                brow_mid_up: 1.5 + 0.4 * r.arch,
                lid_upper_up: 2.2 * r.e.powf(1.5),
                lid_lower_up: -0.8,
                jaw_drop: jaw,
                corner: (-3.0 * r.m, -0.4 * jaw),
                upper_outer_up: 1.5,
                upper_inner_up: 1.8,
                lower_outer_up: -0.9 * jaw,
                lower_inner_up: -0.95 * jaw,
                cheek_out: -1.0,
                ala: (0.0, 0.3),
                ..Motion::default()
            }
        }
        Expression::Sadness => Motion {
            brow_outer: (0.0, -1.5 * r.b * r.b),
            brow_inner: (-1.5 * r.w * r.w, 5.0 * r.b * r.b),
            brow_mid_up: 0.5,
            lid_upper_up: -1.3 * r.e * r.e,
            lid_lower_up: 0.5,
            corner: (-(r.m * r.m), -(3.5 * r.m.powi(3) / r.w.sqrt() + 1.2 * r.a)),
            upper_outer_up: 0.4,
            lower_outer_up: 0.6,
            upper_inner_up: 0.6,
            lower_inner_up: 0.6,
            jaw_drop: -1.2 * r.l * r.l,
            ..Motion::default()
        },
        Expression::Anger => Motion {
            brow_outer: (0.0, 0.5 - 1.0 * r.b.powf(1.5)),
            brow_inner: (-3.0 * r.w * r.w, -6.0 * r.b * r.b),
            brow_mid_up: -0.5,
            lid_upper_up: -0.8,
            lid_lower_up: 1.6 * r.e * r.e,
            corner: (-0.07 * r.mw * r.m, -0.6 - 0.8 * r.a),
            upper_outer_up: -0.4 * r.ul,
            lower_outer_up: 0.35 * r.ll,
            ala: (1.8 * r.w, 0.5),
            jaw_drop: -0.5,
            ..Motion::default()
        },
        Expression::Disgust => {
            let raise = (4.0 * (r.ph / 16.5).powf(1.5)).min(0.45 * r.ph);
            Motion {
                brow_outer: (0.0, -2.0 * r.b),
                brow_inner: (-2.0, -3.0 * r.b.powf(1.2)),
                brow_mid_up: -0.5,
                lid_upper_up: -0.5,
                lid_lower_up: 2.2 * r.e,
                corner: (0.5, 0.25 * raise),
                upper_outer_up: 0.85 * raise,
                upper_inner_up: 1.1 * raise,
                lower_outer_up: -1.2,
                lower_inner_up: -0.6,
                ala: (1.2, 0.45 * raise + 1.0),
                tip_up: 1.0,
                jaw_drop: 1.0,
                cheek_out: 0.5,
            }
        }
        // Only the symmetric part: the one-sided corner raise is [`contempt_corner`].
        Expression::Contempt => {
            Motion { lid_lower_up: 0.6 * r.e, brow_inner: (0.0, -0.4), ..Motion::default() }
        }
        Expression::Fear => {
            let jaw = 3.5 * r.l * r.l;
            Motion {
                brow_outer: (0.0, 3.5 * r.b.powf(1.5) + 1.0),
                brow_inner: (-2.5, 5.5 * r.b.powf(1.5) + 1.5),
                brow_mid_up: -0.5,
                lid_upper_up: 3.2 * r.e.powf(1.5),
                lid_lower_up: -0.7,
                corner: (3.5 * r.m / r.w.sqrt() + 1.5, -2.0),
                upper_outer_up: 0.3,
                upper_inner_up: 0.5,
                jaw_drop: jaw,
                lower_outer_up: -(0.8 * jaw + 1.5),
                lower_inner_up: -(0.9 * jaw + 1.8),
                cheek_out: -0.3,
                ..Motion::default()
            }
        }
    }
}

/// Contempt's one-sided motion of the image-right lip corner (54, 64), `(out, up)` pixels: it
/// tightens sideways with the mouth width and rises as `3.5 · m² / w` plus an age term, so it is
/// person-specific as the smile is, at about half a smile's lift. (CK+'s contempt is a
/// unilateral lip-corner raise and dimpler, AU 12 + 14 on one side.)
fn contempt_corner(g: &Geometry) -> (f32, f32) {
    let r = ratios(g);
    (1.2 * r.m + 0.6, 3.5 * r.m * r.m / r.w + 0.8 * r.a)
}

/// Full-intensity (φ = 1) displacement of the 68 landmarks of the neutral face `p` (built from
/// `g`) for expression `e`, including the person's noise.
pub(crate) fn displacement(
    g: &Geometry,
    p: &[Vec2; 68],
    e: Expression,
    noise: &ExprNoise,
) -> [Vec2; 68] {
    let mo = motion(g, e);
    let mut d = [Vec2::ZERO; 68];
    // (out, up) on the side of point `q` → image displacement.
    let side =
        |q: Vec2| (q.x - MID_X).signum() * if (q.x - MID_X).abs() < 1e-3 { 0.0 } else { 1.0 };
    let img = |q: Vec2, (out, up): (f32, f32)| Vec2::new(out * side(q), -up);

    // Jaw: drop grows towards the chin, cheeks bulge at the mid jaw.
    for (i, di) in d.iter_mut().enumerate().take(17) {
        let k = if i <= 8 { i } else { 16 - i };
        let th = k as f32 / 8.0 * std::f32::consts::FRAC_PI_2;
        let s = th.sin();
        let drop = mo.jaw_drop * s * s;
        let inward = 0.1 * mo.jaw_drop.max(0.0) * (2.0 * th).sin();
        let cheek = mo.cheek_out * (2.0 * th).sin().powi(2);
        *di = img(p[i], (cheek - inward, -drop));
    }
    // Brows: outer → inner interpolation plus a mid-arch term.
    for k in 0..5 {
        let t = k as f32 / 4.0;
        let lerp2 = |a: (f32, f32), b: (f32, f32)| (a.0 + (b.0 - a.0) * t, a.1 + (b.1 - a.1) * t);
        let (o, u) = lerp2(mo.brow_outer, mo.brow_inner);
        let mid = mo.brow_mid_up * (std::f32::consts::PI * t).sin();
        for i in [17 + k, 26 - k] {
            d[i] = img(p[i], (o, u + mid));
        }
    }
    // Nose: bridge shortens with the tip, alae follow their motion.
    d[28] = Vec2::new(0.0, -0.3 * mo.tip_up);
    d[29] = Vec2::new(0.0, -0.7 * mo.tip_up);
    d[30] = Vec2::new(0.0, -mo.tip_up);
    for i in [31, 35] {
        d[i] = img(p[i], mo.ala);
    }
    for i in [32, 34] {
        d[i] = img(p[i], (0.5 * mo.ala.0, 0.6 * mo.ala.1 + 0.4 * mo.tip_up));
    }
    d[33] = Vec2::new(0.0, -(0.8 * mo.tip_up + 0.3 * mo.ala.1));
    // Eyes: lids move, corners follow the lower lid a little (cheek push).
    for i in [37, 38, 43, 44] {
        d[i] = Vec2::new(0.0, -mo.lid_upper_up);
    }
    for i in [40, 41, 46, 47] {
        d[i] = Vec2::new(0.0, -mo.lid_lower_up);
    }
    for i in [36, 39, 42, 45] {
        d[i] = Vec2::new(0.0, -0.25 * mo.lid_lower_up);
    }
    // Lips: position t along the mouth, corners pull with |t| horizontally and |t|^2.2
    // vertically, the rest follows the contour's centre motion.
    let hm = 0.5 * g.mw;
    let lip = |i: usize, centre_up: f32| {
        let q = p[i];
        let t = ((q.x - MID_X) / hm).clamp(-1.0, 1.0).abs();
        let wy = t.powf(2.2);
        let out = mo.corner.0 * t;
        let up = mo.corner.1 * wy + centre_up * (1.0 - wy);
        img(q, (out, up))
    };
    for (di, i) in d[48..55].iter_mut().zip(48..) {
        *di = lip(i, mo.upper_outer_up);
    }
    for (di, i) in d[55..60].iter_mut().zip(55..) {
        *di = lip(i, mo.lower_outer_up);
    }
    for i in [60, 64] {
        d[i] = img(p[i], mo.corner);
    }
    for (di, i) in d[61..64].iter_mut().zip(61..) {
        *di = lip(i, mo.upper_inner_up);
    }
    for (di, i) in d[65..68].iter_mut().zip(65..) {
        *di = lip(i, mo.lower_inner_up);
    }
    // Corners are exact: the profile above gives t slightly below 1 for the inner corners.
    d[48] = img(p[48], mo.corner);
    d[54] = img(p[54], mo.corner);
    if e == Expression::Contempt {
        // One side only: lip points right of the midline follow the raised corner with the
        // profile of the symmetric corners, the nose's right ala a little.
        let (out, up) = contempt_corner(g);
        for (i, di) in d.iter_mut().enumerate().skip(48) {
            let q = p[i];
            let t = ((q.x - MID_X) / hm).clamp(0.0, 1.0);
            let t = if matches!(i, 54 | 64) { 1.0 } else { t };
            *di += img(q, (out * t, up * t.powf(2.2)));
        }
        d[35] += img(p[35], (0.3, 0.6));
    }

    for (di, j) in d.iter_mut().zip(noise.jitter.iter()) {
        *di = *di * noise.gain + *j;
    }
    keep_inner_corners_inside(p, &mut d);
    d
}

/// An inner-lip corner stays inside the outer lip: a strong smile lifts the outer corner more
/// than its neighbours, which could carry the inner corner across the outer contour. Moves the
/// inner corners of displacement `d` (of neutral landmarks `p`) back inside.
fn keep_inner_corners_inside(p: &[Vec2; 68], d: &mut [Vec2; 68]) {
    for (inner, corner, upper, lower) in [(60, 48, 49, 59), (64, 54, 53, 55)] {
        for other in [upper, lower] {
            let (a, b) = (p[corner] + d[corner], p[other] + d[other]);
            let q = p[inner] + d[inner];
            let edge = b - a;
            let len = edge.length().max(1e-3);
            // Unit normal towards the mouth's middle (where the neutral inner corner lies).
            let mut n = Vec2::new(-edge.y, edge.x) / len;
            let mid = (p[51] + p[57]) * 0.5 + (d[51] + d[57]) * 0.5;
            if n.dot(mid - a) < 0.0 {
                n = -n;
            }
            let depth = n.dot(q - a);
            if depth < INNER_CORNER_DEPTH {
                d[inner] += n * (INNER_CORNER_DEPTH - depth);
            }
        }
    }
}

/// How far (pixels) an inner-lip corner stays inside the outer lip's corner segments.
const INNER_CORNER_DEPTH: f32 = 0.5;

#[cfg(test)]
mod tests {
    use super::super::face::{NUM_Z, neutral_landmarks};
    use super::*;

    fn quiet() -> ExprNoise {
        ExprNoise { gain: 1.0, jitter: [Vec2::ZERO; 68] }
    }

    fn disp_with_z(k: usize, v: f32, e: Expression, i: usize) -> Vec2 {
        let mut z = [0.0; NUM_Z];
        z[k] = v;
        let g = Geometry::from_z(z);
        displacement(&g, &neutral_landmarks(&g), e, &quiet())[i]
    }

    /// The smile's corner lift is not affine in mouth width: its second difference over three
    /// equally spaced widths is the one of `7 m²` (an affine law would give 0 up to rounding).
    #[test]
    fn smile_lift_is_quadratic_in_mouth_width() {
        let lift = |v| -disp_with_z(12, v, Expression::Happy, 48).y;
        let (a, b, c) = (lift(-2.0), lift(0.0), lift(2.0));
        assert!(a < b && b < c, "{a} {b} {c}");
        // m = 1 + 3.6 z / 52: second difference 7 · 2 · (2 · 3.6 / 52)² = 0.268 px.
        let second = a - 2.0 * b + c;
        assert!((second - 0.268).abs() < 0.01, "second difference {second}");
        // Wider faces lift less for the same mouth: m² / w.
        let wide = -disp_with_z(0, 2.0, Expression::Happy, 48).y;
        let narrow = -disp_with_z(0, -2.0, Expression::Happy, 48).y;
        assert!((wide - narrow).abs() > 0.05, "{wide} {narrow}");
    }

    #[test]
    fn surprise_jaw_drop_grows_quadratically_with_face_length() {
        let y = |v| disp_with_z(1, v, Expression::Surprise, 8).y;
        let (a, b, c) = (y(-2.0), y(0.0), y(2.0));
        assert!(a < b && b < c, "{a} {b} {c}");
        let second = a - 2.0 * b + c;
        // 13 l² with l = 1 ± 0.064: second difference 2·13·0.064² ≈ 0.107 px.
        assert!((second - 0.107).abs() < 0.02, "{second}");
    }

    #[test]
    fn contempt_raises_one_corner_only() {
        let g = Geometry::from_z([0.3; NUM_Z]);
        let p = neutral_landmarks(&g);
        let d = displacement(&g, &p, Expression::Contempt, &quiet());
        let (out, up) = contempt_corner(&g);
        // Image-right corner: out (+x) and up (−y) by the corner motion; the left one stays.
        assert!((d[54] - Vec2::new(out, -up)).length() < 1e-4, "{:?}", d[54]);
        assert!(up > 2.5 && out > 1.0, "{out} {up}");
        assert!(d[48].length() < 1e-4, "{:?}", d[48]);
        // The symmetric lid motion is the same on both sides.
        assert!((d[41].y - d[46].y).abs() < 1e-4);
    }

    #[test]
    fn happy_corners_symmetric_without_noise() {
        let g = Geometry::from_z([0.3; NUM_Z]);
        let p = neutral_landmarks(&g);
        let d = displacement(&g, &p, Expression::Happy, &quiet());
        assert!((d[48].x + d[54].x).abs() < 1e-4);
        assert!((d[48].y - d[54].y).abs() < 1e-4);
        assert!(d[48].x < -1.0 && d[48].y < -3.0, "{:?}", d[48]);
    }
}
