//! The forward model: one pure function from a canonical-frame point to a linear-light colour.
//!
//! Layers, back to front: background, hair (back), neck and clothes, ears, face skin, hair
//! (front). Background, hair, ears and neck come from the *neutral* geometry, so they never change
//! with expression (only the under-chin shadow on the neck follows the jaw). The face skin is the
//! neutral skin texture (albedo, noise, blush, moles, freckles) sampled through the inverse of a
//! smooth displacement field ([`WarpGrid`]) interpolated from the 68 landmark displacements, so
//! marks move with the skin; shading (a head ellipsoid plus relief bumps, lit by the subject's
//! light), tone patches and wrinkles ([`super::details`]) are evaluated in the expression's
//! geometry, and brows, eyes, nostrils, lips, mouth interior and teeth are drawn from the
//! expression landmarks with anti-aliased signed distances.
//!
//! Anti-aliasing: a pixel's coverage of a shape is that of its box, not of its centre. Most small
//! features use [`coverage`] (a smoothstep over one pixel). The long edges a viewer's eye follows
//! — the face's outline, the neck and shoulders, the neckline — use [`edge_coverage`], whose ramp
//! widens with the edge's slant as a pixel box's does (one pixel across a 45° edge was too sharp
//! and showed stair steps); the hair's outline, pushed in and out by noise at a 2-px scale, is
//! box-filtered by 4 × 4 samples ([`coverage_sampled`]), where one sample per pixel gave jagged
//! tips.

use glam::{Vec2, Vec3};

use super::Subject;
use super::details::{Details, TileIndex, details};
use super::face::{Appearance, EYE_Y, Geometry, MID_X};
use super::prims::{
    Line, Poly, SdGrid, coverage, coverage_sampled, edge_coverage, exp_neg, sd_ellipse, smoothstep,
    spline, value_noise,
};
use crate::expression::Expression;

/// Spacing of the displacement grid in canonical pixels.
const GRID_STEP: f32 = 8.0;
/// Nodes per side: covers [0, 256].
const GRID_N: usize = 33;
/// Width of the Gaussian kernel that spreads landmark displacements over the skin: about a
/// quarter of the interocular distance, so the cheeks move with the mouth but the ears do not.
const WARP_SIGMA: f32 = 15.0;
/// Weight of the implicit zero displacement: where no landmark is within ~2σ the skin stays put.
const WARP_ZERO_WEIGHT: f32 = 0.04;

/// The displacement field `d(q)` (expression position minus neutral position of the skin at
/// `q`), sampled on a grid at the expression landmarks and bilinearly interpolated. The texture
/// at `q` is the neutral texture at `q − d(q)`; it is zero on the frame border.
#[derive(Clone, Debug)]
pub(crate) struct WarpGrid {
    vals: Vec<Vec2>,
}

impl WarpGrid {
    /// Normalized Gaussian-RBF interpolation of `disp[i]` located at `at[i]`, with a zero-weight
    /// term that pulls the field to zero away from the face.
    pub fn new(at: &[Vec2], disp: &[Vec2]) -> Self {
        let mut vals = vec![Vec2::ZERO; GRID_N * GRID_N];
        let inv = 1.0 / (2.0 * WARP_SIGMA * WARP_SIGMA);
        for gy in 1..GRID_N - 1 {
            for gx in 1..GRID_N - 1 {
                let q = Vec2::new(gx as f32, gy as f32) * GRID_STEP;
                let mut num = Vec2::ZERO;
                let mut den = WARP_ZERO_WEIGHT;
                for (p, d) in at.iter().zip(disp) {
                    let d2 = p.distance_squared(q);
                    // Beyond 3σ a kernel weighs < 1.1 %, a quarter of the zero term.
                    if d2 < 9.0 * WARP_SIGMA * WARP_SIGMA {
                        let k = exp_neg(-d2 * inv);
                        num += *d * k;
                        den += k;
                    }
                }
                vals[gy * GRID_N + gx] = num / den;
            }
        }
        Self { vals }
    }

    /// The displacement at `q` (zero outside the frame).
    pub fn at(&self, q: Vec2) -> Vec2 {
        let g = q / GRID_STEP;
        let max = (GRID_N - 1) as f32;
        if !(g.x >= 0.0 && g.y >= 0.0 && g.x < max && g.y < max) {
            return Vec2::ZERO;
        }
        let (ix, iy) = (g.x as usize, g.y as usize);
        let (fx, fy) = (g.x - ix as f32, g.y - iy as f32);
        let v = |x: usize, y: usize| self.vals.get(y * GRID_N + x).copied().unwrap_or(Vec2::ZERO);
        let a = v(ix, iy).lerp(v(ix + 1, iy), fx);
        let b = v(ix, iy + 1).lerp(v(ix + 1, iy + 1), fx);
        a.lerp(b, fy)
    }

    /// Where the neutral skin point `m` is in the expression: solves `q − d(q) = m` by fixed-point
    /// iteration (the field is smooth, |∇d| < 1 on skin).
    pub fn forward(&self, m: Vec2) -> Vec2 {
        let mut q = m;
        for _ in 0..12 {
            q = m + self.at(q);
        }
        q
    }
}

/// A contour without its end points (shared with the neighbouring contour); empty if short.
fn interior(pts: &[Vec2]) -> &[Vec2] {
    pts.get(1..pts.len().saturating_sub(1)).unwrap_or(&[])
}

/// The hairline's row at column `x` and its slope magnitude: high at the midline, curving down
/// to the temples.
fn hairline_curve(look: &Appearance, g: &Geometry, x: f32) -> (f32, f32) {
    let hw = g.hw();
    let span = (g.jaw_top_y() - 18.0) - look.hairline_y;
    let u = ((x - MID_X) / (1.02 * hw)).abs().min(1.2);
    // u^2.5 and its derivative, without powf (this runs for every pixel above the jaw).
    let su = u.sqrt();
    let y = look.hairline_y + span * u * u * su;
    let slope = span * 2.5 * u * su / (1.02 * hw);
    (y, slope)
}

/// How far below the jaw its shadow on the neck reaches (8 px decay: 1 % left at 40 px).
const JAW_SHADOW_REACH: f32 = 40.0;

/// One eye, drawn from its six landmarks.
struct Eye {
    poly: Poly,
    upper: Line,
    lower: Line,
    /// Whether the upper lid runs outer → inner (image-left eye) or inner → outer.
    outer_first: bool,
    inner_corner: Vec2,
    iris_c: Vec2,
    iris_r: f32,
}

/// One brow: a centre line with a radius that grows from the tail to the head.
struct Brow {
    line: Line,
    r_tail: f32,
    r_head: f32,
    /// Whether the line runs tail → head.
    tail_first: bool,
}

/// Everything the pixel function needs for one subject at one expression.
pub(crate) struct Scene<'a> {
    s: &'a Subject,
    warp: Option<WarpGrid>,
    jaw: Poly,
    /// The jaw's distance on a coarse grid (reach of the under-chin shadow).
    jaw_grid: SdGrid,
    /// Forehead: upper half-ellipse closing the face above the jaw's top.
    fore_c: Vec2,
    fore_axes: Vec2,
    jaw_top: f32,
    /// Head ellipsoid for normals.
    head_c: Vec2,
    head_axes: Vec2,
    skull_c: Vec2,
    skull_axes: Vec2,
    eyes: [Eye; 2],
    brows: [Brow; 2],
    lips_outer: Poly,
    lips_inner: Poly,
    inner_up: Line,
    inner_lo: Line,
    lip_ll: f32,
    mouth_w: f32,
    nostrils: [(Vec2, Vec2); 2],
    /// Upper teeth bottom edge (fixed to the skull) and lower teeth top edge (moves with the jaw).
    teeth_up_y: f32,
    teeth_lo_y: f32,
    teeth_hw: f32,
    det: Details,
    tiles: TileIndex,
    light: Vec3,
}

impl<'a> Scene<'a> {
    /// Builds the scene for `expr` (`None`: neutral).
    pub fn new(s: &'a Subject, expr: Option<(Expression, f32)>) -> Self {
        let expr = expr.map(|(e, phi)| (e, super::clamp_phi(phi)));
        let p = s.landmark_array(expr);
        let n = &s.neutral;
        let g = &s.geo;
        let warp = match expr {
            Some((_, phi)) if phi > 0.0 => {
                let mut at = p.to_vec();
                let mut d: Vec<Vec2> = p.iter().zip(n).map(|(a, b)| *a - *b).collect();
                // Skin that does not move: the hairline and the ears (the scalp holds still
                // while the brows rise, so the forehead stretches).
                for k in 0..9 {
                    let x = MID_X + (k as f32 / 4.0 - 1.0) * 0.95 * g.hw();
                    at.push(Vec2::new(x, hairline_curve(&s.look, g, x).0));
                    d.push(Vec2::ZERO);
                }
                for sx in [-1.0, 1.0] {
                    at.push(Vec2::new(MID_X + sx * (g.hw() + 4.0), g.jaw_top_y()));
                    d.push(Vec2::ZERO);
                }
                Some(WarpGrid::new(&at, &d))
            }
            _ => None,
        };
        let jaw_top = g.jaw_top_y();
        let mut jaw_pts = spline(&p[0..17], 2);
        jaw_pts.push(Vec2::new(p[16].x, jaw_top - 8.0));
        jaw_pts.push(Vec2::new(p[0].x, jaw_top - 8.0));
        let look = &s.look;
        let top = look.hairline_y - 12.0;
        let fore_c = Vec2::new(MID_X, jaw_top);
        let fore_axes = Vec2::new(g.hw(), jaw_top - top);
        let head_top = look.hairline_y - 8.0;
        let head_c = Vec2::new(MID_X, 0.5 * (head_top + g.chin_y()));
        let head_axes = Vec2::new(1.08 * g.hw(), 0.55 * (g.chin_y() - head_top));
        let skull_c = Vec2::new(MID_X, jaw_top - 8.0);
        let skull_axes =
            Vec2::new(g.hw() + 8.0, (jaw_top - 8.0) - (look.hairline_y - 12.0 - look.hair_volume));

        let eye = |idx: [usize; 6], outer_first: bool, centre: Vec2| {
            let upper = spline(&[p[idx[0]], p[idx[1]], p[idx[2]], p[idx[3]]], 5);
            let lower = spline(&[p[idx[3]], p[idx[4]], p[idx[5]], p[idx[0]]], 5);
            let mut poly = upper.clone();
            poly.extend_from_slice(interior(&lower));
            let iris_r = 0.205 * g.ew;
            Eye {
                poly: Poly::new(poly),
                upper: Line::new(upper),
                lower: Line::new(lower),
                outer_first,
                inner_corner: if outer_first { p[idx[3]] } else { p[idx[0]] },
                iris_c: centre + Vec2::new(0.0, 0.06 * g.eh) + look.gaze * iris_r,
                iris_r,
            }
        };
        let eyes = [
            eye([36, 37, 38, 39, 40, 41], true, crate::canonical::CANONICAL_LEFT_EYE),
            eye([42, 43, 44, 45, 46, 47], false, crate::canonical::CANONICAL_RIGHT_EYE),
        ];
        let brow = |r: std::ops::Range<usize>, tail_first: bool| Brow {
            line: Line::new(spline(&p[r], 3)),
            r_tail: 0.3 * look.brow_thick,
            r_head: 0.62 * look.brow_thick,
            tail_first,
        };
        let brows = [brow(17..22, true), brow(22..27, false)];

        let outer_up = spline(&p[48..55], 3);
        let mut lower_ctrl = vec![p[54]];
        lower_ctrl.extend_from_slice(&p[55..60]);
        lower_ctrl.push(p[48]);
        let outer_lo = spline(&lower_ctrl, 3);
        let mut outer = outer_up;
        outer.extend_from_slice(interior(&outer_lo));
        let inner_up = spline(&p[60..65], 3);
        let inner_lo = spline(&[p[64], p[65], p[66], p[67], p[60]], 3);
        let mut inner = inner_up.clone();
        inner.extend_from_slice(interior(&inner_lo));

        let nw_now = p[35].x - p[31].x;
        let nostril = |a: usize, b: usize| {
            (p[b].lerp(p[a], 0.38) + Vec2::new(0.0, -1.4), Vec2::new(0.12 * nw_now, 0.06 * g.nw))
        };
        let mouth_n = EYE_Y + g.my;
        let chin_drop = p[8].y - n[8].y;
        let det = details(g, n, &p, expr);
        Scene {
            s,
            warp,
            jaw_grid: SdGrid::new(&Poly::new(jaw_pts.clone()), JAW_SHADOW_REACH, 4.0),
            jaw: Poly::new(jaw_pts),
            fore_c,
            fore_axes,
            jaw_top,
            head_c,
            head_axes,
            skull_c,
            skull_axes,
            eyes,
            brows,
            lips_outer: Poly::new(outer),
            lips_inner: Poly::new(inner),
            inner_up: Line::new(inner_up),
            inner_lo: Line::new(inner_lo),
            lip_ll: (p[57].y - p[66].y).max(1.0),
            mouth_w: (p[54].x - p[48].x).max(1.0),
            nostrils: [nostril(31, 32), nostril(35, 34)],
            teeth_up_y: mouth_n + 3.6,
            teeth_lo_y: mouth_n + 3.0 + chin_drop.max(0.0),
            teeth_hw: 0.36 * g.mw,
            tiles: TileIndex::new(&det),
            det,
            light: look.light,
        }
    }

    /// The warp field, if the expression moves the skin.
    pub fn warp(&self) -> Option<&WarpGrid> {
        self.warp.as_ref()
    }

    /// Linear-light colour at canonical point `q` for a pixel footprint of `aa` canonical px.
    pub fn pixel(&self, q: Vec2, aa: f32) -> Vec3 {
        let sd = self.face_sd(q, aa);
        let sk = sd_ellipse(q, self.skull_c, self.skull_axes);
        // Fully inside the face, the layers behind it are hidden: skip them.
        let mut col = if sd > -aa {
            let mut col = self.background(q);
            col = self.hair_back(q, aa, sk, col);
            col = self.neck(q, aa, col);
            self.ears(q, aa, col)
        } else {
            Vec3::ZERO
        };
        if sd < aa {
            let cov = edge_coverage(q, aa, sd, |p| self.face_sd(p, aa));
            col = col.lerp(self.skin(q, aa), cov);
        }
        self.hair_front(q, aa, sk, col)
    }

    fn background(&self, q: Vec2) -> Vec3 {
        let look = &self.s.look;
        let t = (q.y / 256.0).clamp(0.0, 1.0);
        let v = (q - Vec2::splat(128.0)).length() / 181.0;
        look.bg_top.lerp(look.bg_bottom, t) * (1.0 - 0.3 * v * v)
    }

    fn hair_colour(&self, q: Vec2) -> Vec3 {
        let look = &self.s.look;
        // Streaks along the fall of the hair: noise stretched vertically.
        let st = value_noise(Vec2::new(q.x * 0.45, q.y * 0.06), look.noise_seed ^ 0x51);
        let fine = value_noise(Vec2::new(q.x * 1.3, q.y * 0.15), look.noise_seed ^ 0x52);
        let u = (q - self.skull_c) / (self.skull_axes * 1.1);
        let x = -(u.x * self.light.x + u.y * self.light.y) * 1.2;
        let lit = (0.55 + 0.45 * x / (1.0 + x.abs())).max(0.2);
        look.hair * (0.65 + 0.35 * st + 0.25 * fine) * lit
    }

    fn hair_back(&self, q: Vec2, aa: f32, sk: f32, col: Vec3) -> Vec3 {
        let look = &self.s.look;
        let side_w = self.skull_axes.x - 1.0;
        let bottom = self.skull_c.y + look.hair_length;
        let sd = |q: Vec2, sk: f32| {
            let sides = ((q.x - MID_X).abs() - side_w).max(q.y - bottom).max(self.skull_c.y - q.y);
            sk.min(sides)
        };
        let here = sd(q, sk);
        if here > 2.0 * aa + 2.0 {
            return col;
        }
        // The tips: the outline pushed in and out by noise at a 2-px scale, box-filtered over
        // the pixel (one sample per pixel gave stair steps).
        let jagged = |p: Vec2| {
            let jag = 1.5 * (value_noise(p * 0.5, look.noise_seed ^ 0x53) - 0.5);
            sd(p, sd_ellipse(p, self.skull_c, self.skull_axes)) + jag
        };
        let cov = if here < -(2.0 * aa + 2.0) {
            1.0
        } else {
            coverage_sampled(q, aa, (1.0 - aa).max(0.0), jagged)
        };
        col.lerp(self.hair_colour(q) * 0.8, cov)
    }

    fn neck(&self, q: Vec2, aa: f32, col: Vec3) -> Vec3 {
        let g = &self.s.geo;
        let look = &self.s.look;
        if q.y < self.jaw_top + 10.0 {
            return col;
        }
        let y_sh = g.chin_y() + 14.0;
        // A distance across the side, which flares into the shoulder (there the horizontal
        // distance changes several times faster than one per pixel, and stepped).
        let to_side = |p: Vec2| {
            let below = (p.y - y_sh).max(0.0);
            let half = 0.27 * g.fw + 0.12 * below * below;
            let flare_slope = 0.24 * below;
            ((p.x - MID_X).abs() - half) / (1.0 + flare_slope * flare_slope).sqrt()
        };
        let sd = to_side(q);
        if sd > aa {
            return col;
        }
        let mut c = look.skin * (0.62 + 0.1 * smoothstep(g.chin_y(), 256.0, q.y));
        // Shadow under the jaw, following the (expression) chin.
        if q.y > self.jaw_top + 30.0 {
            let dj = self.jaw_grid.at(q).unwrap_or(JAW_SHADOW_REACH).max(0.0);
            c *= 1.0 - 0.6 * exp_neg(-dj / 8.0);
        }
        // Clothes below a rounded neckline, covered as a pixel box covers it (`edge_coverage`;
        // one pixel's ramp at every slant was sharper than a pixel and stepped along it).
        let to_neckline = |p: Vec2| {
            let u = (p.x - MID_X) / (0.3 * g.fw);
            let neckline = y_sh + 14.0 + 10.0 * (1.0 - u * u).max(0.0);
            // Across the edge, not down it: the neckline is steep at its ends.
            let slope = if u.abs() < 1.0 { 20.0 * u / (0.3 * g.fw) } else { 0.0 };
            (neckline - p.y) / (1.0 + slope * slope).sqrt()
        };
        let shirt = edge_coverage(q, aa, to_neckline(q), to_neckline);
        let fold = 0.85 + 0.15 * value_noise(Vec2::new(q.x * 0.08, q.y * 0.2), look.noise_seed ^ 7);
        c = c.lerp(look.shirt * fold, shirt);
        col.lerp(c, edge_coverage(q, aa, sd, to_side))
    }

    fn ears(&self, q: Vec2, aa: f32, col: Vec3) -> Vec3 {
        let g = &self.s.geo;
        let dx = (q.x - MID_X).abs();
        let c = Vec2::new(g.hw() + 1.5, self.jaw_top + 6.0);
        let u = Vec2::new(dx, q.y);
        if (u - c).abs().max_element() > 14.0 + aa {
            return col;
        }
        let sd = sd_ellipse(u, c, Vec2::new(6.5, 13.0));
        if sd > aa {
            return col;
        }
        let inner = sd_ellipse(u, c + Vec2::new(1.0, 0.0), Vec2::new(3.5, 9.0));
        let skin = self.s.look.skin * 0.75 * (1.0 - 0.3 * coverage(inner, 1.5));
        col.lerp(skin, coverage(sd, aa))
    }

    fn hair_front(&self, q: Vec2, aa: f32, sk: f32, col: Vec3) -> Vec3 {
        if q.y > self.jaw_top {
            return col;
        }
        if sk > 2.0 * aa + 2.0 {
            return col;
        }
        let sd = |q: Vec2, sk: f32| {
            let (yh, slope) = hairline_curve(&self.s.look, &self.s.geo, q.x);
            sk.max((q.y - yh) / (1.0 + slope * slope).sqrt())
        };
        let here = sd(q, sk);
        if here > 2.0 * aa + 2.0 {
            return col;
        }
        let seed = self.s.look.noise_seed ^ 0x54;
        let jagged = |p: Vec2| {
            let jag = 1.2 * (value_noise(p * Vec2::new(0.6, 0.3), seed) - 0.5);
            sd(p, sd_ellipse(p, self.skull_c, self.skull_axes)) + jag
        };
        let cov = if here < -(2.0 * aa + 2.0) {
            1.0
        } else {
            coverage_sampled(q, aa, (1.2 - aa).max(0.0), jagged)
        };
        col.lerp(self.hair_colour(q), cov)
    }

    /// Signed distance to the face outline; exact within a few pixels of the edge (where
    /// coverage needs it), interpolated further away (where only the sign matters).
    fn face_sd(&self, q: Vec2, aa: f32) -> f32 {
        // Below the jaw's top the forehead's half-ellipse only matters within `aa` of its base.
        let below = q.y - self.jaw_top;
        let mut sd =
            if below > aa { below } else { sd_ellipse(q, self.fore_c, self.fore_axes).max(below) };
        if let Some(approx) = self.jaw_grid.at(q) {
            let band = SdGrid::SLACK * self.jaw_grid.step() + aa;
            let jaw = if approx.abs() > band { approx } else { self.jaw.sd(q) };
            sd = sd.min(jaw);
        }
        sd
    }

    /// Neutral skin albedo at the neutral point `src`.
    fn albedo(&self, src: Vec2, aa: f32) -> Vec3 {
        let s = self.s;
        let look = &s.look;
        let n1 = value_noise(src / 7.0, look.noise_seed) - 0.5;
        let n2 = value_noise(src / 2.3, look.noise_seed ^ 0x9e37) - 0.5;
        let mut a = look.skin * (1.0 + 0.07 * n1 + 0.035 * n2);
        // Blush on the cheeks (neutral positions: it moves with the skin).
        for c in [s.neutral[41].lerp(s.neutral[31], 0.5), s.neutral[46].lerp(s.neutral[35], 0.5)] {
            let d2 = (src - c).length_squared();
            let gk = exp_neg(-d2 / (2.0 * 13.0 * 13.0));
            a *= Vec3::ONE - Vec3::new(0.0, 0.3, 0.25) * (look.blush * gk);
        }
        // Marks, sorted by y: only those within reach.
        let marks = &s.marks;
        let lo = marks.partition_point(|m| m.centre.y < src.y - 4.0);
        for m in marks[lo..].iter().take_while(|m| m.centre.y <= src.y + 4.0) {
            let d = src.distance(m.centre);
            if d > m.radius + 2.0 * aa + 1.0 {
                continue;
            }
            let soft = if m.mole { aa.max(0.6) } else { aa.max(0.5 * m.radius + 0.4) };
            let cov = coverage(d - m.radius, soft);
            a *= Vec3::ONE.lerp(m.tint, cov);
        }
        a
    }

    /// Shading factor (tinted) at `q` in the expression geometry: Lambert on the head ellipsoid
    /// perturbed by the relief bumps, times the tone patches.
    fn shade(&self, q: Vec2) -> Vec3 {
        let look = &self.s.look;
        let u = (q - self.head_c) / self.head_axes;
        let r2 = u.length_squared().min(0.9);
        let nz = (1.0 - r2).sqrt();
        // Slopes of the ellipsoid height field z = c·sqrt(1 − |u|²), c = 0.8·a_x.
        let mut gx = -0.8 * u.x / nz;
        let mut gy = -0.8 * (self.head_axes.x / self.head_axes.y) * u.y / nz;
        let lists = self.tiles.at(q);
        let bumps = lists.map_or(&[][..], |l| &l[0][..]);
        for b in bumps.iter().filter_map(|&k| self.det.bumps.get(k as usize)) {
            let g = b.grad(q);
            gx += g.x;
            gy += g.y;
        }
        let n = Vec3::new(-gx, -gy, 1.0).normalize_or_zero();
        let l = self.light;
        let diffuse = n.dot(l).max(0.0) / l.z.max(0.2);
        // 1.1: exposure, so that a face turned slightly from the light is not darker than its albedo.
        let mut s = (1.1 * (look.ambient + (1.0 - look.ambient) * diffuse)).clamp(0.0, 1.4);
        let tones = lists.map_or(&[][..], |l| &l[1][..]);
        for t in tones.iter().filter_map(|&k| self.det.tones.get(k as usize)) {
            s *= t.factor(q);
        }
        let warm = (1.0 - s).max(0.0);
        Vec3::new(s * (1.0 + 0.12 * warm), s, s * (1.0 - 0.08 * warm))
    }

    fn wrinkles(&self, q: Vec2, aa: f32) -> f32 {
        let Some(lists) = self.tiles.at(q) else { return 1.0 };
        lists[2]
            .iter()
            .filter_map(|&k| self.det.wrinkles.get(k as usize))
            .map(|w| w.factor(q, aa))
            .product()
    }

    fn skin(&self, q: Vec2, aa: f32) -> Vec3 {
        let src = match &self.warp {
            Some(w) => q - w.at(q),
            None => q,
        };
        let shade = self.shade(q);
        let mut c = self.albedo(src, aa) * shade * self.wrinkles(q, aa);
        c = self.draw_brows(q, aa, c, shade);
        c = self.draw_eyes(q, aa, c, shade);
        c = self.draw_nostrils(q, aa, c);
        self.draw_mouth(q, aa, c, shade)
    }

    fn draw_brows(&self, q: Vec2, aa: f32, mut c: Vec3, shade: Vec3) -> Vec3 {
        let look = &self.s.look;
        for b in &self.brows {
            if !b.line.near(q, b.r_head + 2.0) {
                continue;
            }
            let (d, t) = b.line.dist(q);
            let t = if b.tail_first { t } else { 1.0 - t };
            let r = b.r_tail + (b.r_head - b.r_tail) * smoothstep(0.0, 0.7, t);
            // Hairs run along the brow: noise stretched along x, fading at the tail.
            let hairs = value_noise(Vec2::new(q.x * 0.35, q.y * 1.2), look.noise_seed ^ 0xb);
            let density = (0.8 + 0.2 * hairs) * (0.35 + 0.65 * smoothstep(0.0, 0.25, t));
            let cov = coverage(d - r, aa.max(1.1)) * density;
            c = c.lerp(look.brow * shade, cov);
        }
        c
    }

    fn draw_eyes(&self, q: Vec2, aa: f32, mut c: Vec3, shade: Vec3) -> Vec3 {
        let look = &self.s.look;
        for e in &self.eyes {
            if !e.poly.near(q, 3.0) {
                continue;
            }
            let sd = e.poly.sd(q);
            let (d_up, t_up) = e.upper.dist(q);
            if sd < aa {
                let lid = 0.5 + 0.5 * smoothstep(0.0, 3.5, d_up);
                let car = exp_neg(-(q - e.inner_corner).length_squared() / 6.0);
                let sclera =
                    Vec3::new(0.78, 0.74, 0.70).lerp(Vec3::new(0.7, 0.35, 0.32), car) * lid;
                let di = q.distance(e.iris_c);
                let rr = di / e.iris_r;
                let mut iris = look.iris
                    * (0.55 + 0.55 * rr.min(1.0))
                    * (1.0 - 0.5 * smoothstep(0.8, 1.0, rr))
                    * lid;
                iris = iris.lerp(Vec3::splat(0.006), coverage(di - 0.42 * e.iris_r, aa));
                let hl = e.iris_c + Vec2::new(self.light.x, self.light.y) * (0.45 * e.iris_r);
                iris = iris.lerp(Vec3::splat(0.85), coverage(q.distance(hl) - 0.16 * e.iris_r, aa));
                let eye = sclera.lerp(iris, coverage(di - e.iris_r, aa));
                let bright = Vec3::splat(0.55) + 0.45 * shade;
                c = c.lerp(eye * bright, coverage(sd, aa));
            }
            // Lash line along the upper lid, thicker at the outer corner.
            let t_outer = if e.outer_first { t_up } else { 1.0 - t_up };
            let th = 0.55 + 0.55 * (1.0 - t_outer);
            c = c.lerp(Vec3::splat(0.012), 0.92 * coverage(d_up - th, aa.max(0.7)));
            let (d_lo, _) = e.lower.dist(q);
            c *= 1.0 - 0.35 * coverage(d_lo - 0.35, aa.max(0.8));
        }
        c
    }

    fn draw_nostrils(&self, q: Vec2, aa: f32, mut c: Vec3) -> Vec3 {
        for (centre, axes) in &self.nostrils {
            if (q - *centre).abs().max_element() > axes.max_element() + 3.0 {
                continue;
            }
            let sd = sd_ellipse(q, *centre, *axes);
            c *= 1.0 - 0.75 * coverage(sd, aa.max(1.2));
        }
        c
    }

    fn draw_mouth(&self, q: Vec2, aa: f32, mut c: Vec3, shade: Vec3) -> Vec3 {
        if !self.lips_outer.near(q, 3.0) {
            return c;
        }
        let look = &self.s.look;
        let sdo = self.lips_outer.sd(q);
        let y_up = self.inner_up.y_at(q.x);
        let y_lo = self.inner_lo.y_at(q.x);
        if sdo < aa.max(1.0) {
            let upper = q.y < 0.5 * (y_up + y_lo);
            let grain =
                0.94 + 0.06 * value_noise(Vec2::new(q.x * 0.9, q.y * 0.25), look.noise_seed ^ 0x11);
            let lip = if upper {
                look.lip * 0.72
            } else {
                let cx = (q.x - MID_X) / (0.35 * self.mouth_w);
                let cy = (q.y - (y_lo + 0.45 * self.lip_ll)) / (0.3 * self.lip_ll);
                look.lip * (1.0 + 0.28 * exp_neg(-(cx * cx) - cy * cy))
            };
            c = c.lerp(lip * shade * grain, coverage(sdo, aa.max(0.9)));
        }
        if self.lips_inner.near(q, 2.0) {
            let sdi = self.lips_inner.sd(q);
            if sdi < aa {
                let mut inside = Vec3::new(0.05, 0.012, 0.012)
                    .lerp(Vec3::new(0.2, 0.045, 0.045), smoothstep(y_lo - 6.0, y_lo, q.y));
                let x = q.x - MID_X;
                // The tongue, where the jaw has dropped: a low dome behind the lower teeth,
                // darker towards the throat.
                let drop = self.teeth_lo_y - self.teeth_up_y;
                if drop > 2.0 {
                    let (tw, top) = (0.8 * self.teeth_hw, self.teeth_lo_y - 0.45 * drop);
                    let u = (x / tw).clamp(-1.0, 1.0);
                    let dome = top + 0.35 * drop * u * u;
                    let tongue =
                        Vec3::new(0.42, 0.12, 0.12) * (0.55 + 0.45 * smoothstep(top, y_lo, q.y));
                    let cover = coverage(dome - q.y, aa) * coverage(x.abs() - tw, aa);
                    inside = inside.lerp(tongue, cover);
                }
                let edge = coverage(x.abs() - self.teeth_hw, aa);
                let rel = (x / self.teeth_hw).clamp(-1.0, 1.0);
                let tw = 0.085 * self.s.geo.mw;
                let gap_d = ((x / tw).round() - x / tw).abs() * tw;
                let gaps = 1.0 - 0.45 * exp_neg(-(gap_d * gap_d) / 0.3);
                let tooth = Vec3::new(0.62, 0.58, 0.5) * (1.0 - 0.7 * rel * rel) * gaps;
                let up = coverage(q.y - self.teeth_up_y, aa) * edge;
                // The gums above the upper teeth, shown where the lip lifts off them.
                let gum = Vec3::new(0.5, 0.2, 0.2) * (0.8 + 0.2 * rel * rel);
                let tooth = tooth.lerp(gum, 0.7 * coverage(q.y - (y_up + 0.6), aa));
                inside = inside.lerp(tooth, up);
                let lo = coverage(self.teeth_lo_y - q.y, aa) * edge * 0.85;
                inside = inside.lerp(tooth * 0.8, lo * (1.0 - up));
                c = c.lerp(inside, coverage(sdi, aa));
            }
        }
        // The dark line where the lips meet (or the rim of an open mouth).
        if self.inner_up.near(q, 3.0) || self.inner_lo.near(q, 3.0) {
            let d = self.inner_up.dist(q).0.min(self.inner_lo.dist(q).0);
            c *= 1.0 - 0.6 * exp_neg(-(d * d) / 0.8);
        }
        c
    }
}
