//! Shape-driven texture detail: relief bumps (for shading), tone patches and wrinkles.
//!
//! Everything here is placed from the *expression* landmarks and sized from the neutral
//! [`Geometry`] (face width and length, mouth width, brow height, and the shape-derived `age`), so
//! two faces of similar shape get similar wrinkles: the paper's shape-nearest sample selection is
//! meaningful on this data. Nothing here is random per subject. Expression detail scales with the
//! intensity φ; the permanent detail (nose relief, lid creases, alar creases) does not.

use glam::Vec2;

use super::face::{EYE_Y, Geometry, MID_X};
use super::prims::{Line, bezier, exp_neg, smoothstep, spline};
use crate::expression::Expression;

/// A relief bump of height `amp` px: a Gaussian around a point or around a segment (a ridge).
#[derive(Clone, Debug)]
pub(crate) struct Bump {
    /// Start (or centre) of the ridge.
    pub a: Vec2,
    /// End of the ridge (equal to `a` for a point bump).
    pub b: Vec2,
    /// Gaussian width.
    pub sigma: f32,
    /// Height in pixels (negative: a hollow).
    pub amp: f32,
}

impl Bump {
    fn point(c: Vec2, sigma: f32, amp: f32) -> Self {
        Self { a: c, b: c, sigma, amp }
    }

    /// Bounds of the support (3σ).
    pub fn bounds(&self) -> (Vec2, Vec2) {
        let reach = 3.0 * self.sigma;
        (self.a.min(self.b) - reach, self.a.max(self.b) + reach)
    }

    /// Gradient of the height at `q` (zero beyond 3σ).
    #[inline]
    pub fn grad(&self, q: Vec2) -> Vec2 {
        let reach = 3.0 * self.sigma;
        let (lo, hi) = (self.a.min(self.b) - reach, self.a.max(self.b) + reach);
        if q.x < lo.x || q.y < lo.y || q.x > hi.x || q.y > hi.y {
            return Vec2::ZERO;
        }
        let e = self.b - self.a;
        let l2 = e.length_squared();
        let t = if l2 < 1e-9 { 0.0 } else { ((q - self.a).dot(e) / l2).clamp(0.0, 1.0) };
        let r = q - (self.a + e * t);
        let s2 = self.sigma * self.sigma;
        let d2 = r.length_squared();
        if d2 > 9.0 * s2 {
            return Vec2::ZERO;
        }
        let h = self.amp * exp_neg(-0.5 * d2 / s2);
        -h * r / s2
    }
}

/// A multiplicative tone patch: albedo-independent brightening (`gain > 0`) or darkening.
#[derive(Clone, Debug)]
pub(crate) struct Tone {
    /// Centre.
    pub c: Vec2,
    /// Gaussian width.
    pub sigma: f32,
    /// Relative change at the centre.
    pub gain: f32,
}

impl Tone {
    /// Bounds of the support (3σ).
    pub fn bounds(&self) -> (Vec2, Vec2) {
        (self.c - 3.0 * self.sigma, self.c + 3.0 * self.sigma)
    }

    /// The factor at `q`.
    #[inline]
    pub fn factor(&self, q: Vec2) -> f32 {
        let d2 = (q - self.c).length_squared();
        let s2 = self.sigma * self.sigma;
        if d2 > 9.0 * s2 { 1.0 } else { 1.0 + self.gain * exp_neg(-0.5 * d2 / s2) }
    }
}

/// A crease: skin darkened by `depth` at the centre of a Gaussian profile of half-width `width`
/// across the polyline, fading at its ends. Multiplicative in linear light.
#[derive(Clone, Debug)]
pub(crate) struct Wrinkle {
    /// The crease's path.
    pub line: Line,
    /// Gaussian width across.
    pub width: f32,
    /// Darkening at the centre, in [0, 1).
    pub depth: f32,
}

impl Wrinkle {
    fn new(pts: Vec<Vec2>, width: f32, depth: f32) -> Self {
        Self { line: Line::new(pts), width, depth: depth.clamp(0.0, 0.9) }
    }

    /// Bounds of the support (3 widths, plus room for the prefilter of renders down to 64²).
    pub fn bounds(&self) -> (Vec2, Vec2) {
        let (lo, hi) = self.line.bounds();
        let reach = 3.0 * self.width + 2.0;
        (lo - reach, hi + reach)
    }

    /// The factor at `q` for a pixel footprint `aa`. The crease is prefiltered for the pixel:
    /// its Gaussian widens to `√(w² + (0.4·aa)²)` and its depth falls by the same ratio, so a
    /// small render shows a fainter, wider line instead of aliasing it away.
    #[inline]
    pub fn factor(&self, q: Vec2, aa: f32) -> f32 {
        let blur = 0.4 * aa;
        let w = (self.width * self.width + blur * blur).sqrt();
        if self.depth <= 0.0 || !self.line.near(q, 3.0 * w) {
            return 1.0;
        }
        let (d, t) = self.line.dist(q);
        let x = d / w;
        if x > 3.0 {
            return 1.0;
        }
        let ends = smoothstep(0.0, 0.22, t) * smoothstep(1.0, 0.78, t);
        1.0 - self.depth * (self.width / w) * ends * exp_neg(-x * x)
    }
}

/// Side of the tiles that index the detail, canonical pixels.
const TILE: f32 = 16.0;
/// Tiles per side of the canonical frame.
const TILES: usize = 16;

/// For each 16 × 16 tile of the canonical frame, the detail whose support meets it, so a pixel
/// visits a handful of items instead of all of them.
#[derive(Clone, Debug, Default)]
pub(crate) struct TileIndex {
    /// Per tile: `(bumps, tones, wrinkles)` index lists.
    lists: Vec<[Vec<u16>; 3]>,
}

impl TileIndex {
    /// Indexes `det`.
    pub fn new(det: &Details) -> Self {
        let mut lists = vec![[Vec::new(), Vec::new(), Vec::new()]; TILES * TILES];
        let mut add = |kind: usize, k: usize, (lo, hi): (Vec2, Vec2)| {
            let t0 = (lo / TILE).floor().max(Vec2::ZERO);
            let t1 = (hi / TILE).floor().min(Vec2::splat((TILES - 1) as f32));
            if t1.x < t0.x || t1.y < t0.y {
                return;
            }
            for ty in t0.y as usize..=t1.y as usize {
                for tx in t0.x as usize..=t1.x as usize {
                    if let Some(l) = lists.get_mut(ty * TILES + tx) {
                        l[kind].push(k as u16);
                    }
                }
            }
        };
        for (k, b) in det.bumps.iter().enumerate() {
            add(0, k, b.bounds());
        }
        for (k, t) in det.tones.iter().enumerate() {
            add(1, k, t.bounds());
        }
        for (k, w) in det.wrinkles.iter().enumerate() {
            add(2, k, w.bounds());
        }
        Self { lists }
    }

    /// The lists of the tile holding `q` (empty outside the frame).
    #[inline]
    pub fn at(&self, q: Vec2) -> Option<&[Vec<u16>; 3]> {
        let t = q / TILE;
        if !(t.x >= 0.0 && t.y >= 0.0 && t.x < TILES as f32 && t.y < TILES as f32) {
            return None;
        }
        self.lists.get(t.y as usize * TILES + t.x as usize)
    }
}

/// All detail of one face at one expression.
#[derive(Clone, Debug, Default)]
pub(crate) struct Details {
    /// Relief.
    pub bumps: Vec<Bump>,
    /// Tone patches.
    pub tones: Vec<Tone>,
    /// Creases.
    pub wrinkles: Vec<Wrinkle>,
}

/// The intensity of each expression in a face's detail: φ for the face's own expression, 0 for
/// the others.
struct Levels {
    happy: f32,
    disgust: f32,
    surprise: f32,
    fear: f32,
    anger: f32,
    sad: f32,
}

impl Levels {
    fn of(expr: Option<(Expression, f32)>) -> Levels {
        let is = |x: Expression| match expr {
            Some((e, phi)) if e == x => phi,
            _ => 0.0,
        };
        Levels {
            happy: is(Expression::Happy),
            disgust: is(Expression::Disgust),
            surprise: is(Expression::Surprise),
            fear: is(Expression::Fear),
            anger: is(Expression::Anger),
            sad: is(Expression::Sadness),
        }
    }
}

/// Builds the detail for landmarks `p` (the expression's) of the face `g` with neutral
/// landmarks `n`, at expression `expr` (intensity already clamped to [0, 1]).
pub(crate) fn details(
    g: &Geometry,
    n: &[Vec2; 68],
    p: &[Vec2; 68],
    expr: Option<(Expression, f32)>,
) -> Details {
    let mut out = Details::default();
    let levels = Levels::of(expr);
    relief(&mut out, g, n, p, &levels);
    tones(&mut out, g, p, &levels);
    fixed_wrinkles(&mut out.wrinkles, g, p, &levels);
    feature_wrinkles(&mut out.wrinkles, g, p, &levels);
    brow_wrinkles(&mut out.wrinkles, g, p, &levels);
    out
}

/// Relief: the nose, cheeks (raised by a smile, with their shadow), brows, chin and lips.
fn relief(out: &mut Details, g: &Geometry, n: &[Vec2; 68], p: &[Vec2; 68], l: &Levels) {
    let Levels { happy, disgust, sad, .. } = *l;
    let w = g.fw / 145.0;
    let a = g.age;
    let eye_c = [n[36..42].iter().sum::<Vec2>() / 6.0, n[42..48].iter().sum::<Vec2>() / 6.0];
    // --- Relief -----------------------------------------------------------------------------
    let b = &mut out.bumps;
    b.push(Bump { a: p[27], b: p[30] + Vec2::new(0.0, -3.0), sigma: 0.17 * g.nw, amp: 0.2 * g.nl });
    b.push(Bump::point(p[30] + Vec2::new(0.0, -1.5), 0.16 * g.nw, 5.0));
    for (i, s) in [(31usize, 1.0f32), (35, -1.0)] {
        b.push(Bump::point(p[i] + Vec2::new(1.5 * s, -2.0), 3.5, 3.0));
    }
    for (k, &(outer, ala)) in [(41usize, 31usize), (46, 35)].iter().enumerate() {
        let s = if k == 0 { -1.0 } else { 1.0 };
        let apex = p[outer].lerp(p[ala], 0.45) + Vec2::new(s * 0.07 * g.fw, 0.0);
        b.push(Bump::point(apex, 13.0, 5.0 + (6.0 * w + 2.0 * a) * happy + 3.0 * disgust));
        // Cheek raise: a brighter apex with a shadow under it.
        if happy + disgust > 0.0 {
            let lift = happy + 0.5 * disgust;
            out.tones.push(Tone { c: apex, sigma: 8.0, gain: 0.09 * lift });
            out.tones.push(Tone {
                c: apex + Vec2::new(0.0, 12.0),
                sigma: 6.0,
                gain: -0.10 * lift * (0.7 + 0.6 * a),
            });
        }
        b.push(Bump::point(eye_c[k] + Vec2::new(0.0, -2.0), 9.0, -5.0));
        let (o, i) = if k == 0 { (17, 21) } else { (26, 22) };
        b.push(Bump {
            a: p[o] + Vec2::new(0.0, 3.0),
            b: p[i] + Vec2::new(0.0, 3.0),
            sigma: 5.0,
            amp: 2.5,
        });
    }
    b.push(Bump::point(p[8] + Vec2::new(0.0, -0.13 * g.chin_d), 10.0, 4.0));
    b.push(Bump { a: p[49], b: p[53], sigma: 2.5, amp: 1.5 });
    b.push(Bump { a: p[58], b: p[56], sigma: 0.35 * g.ll, amp: 2.0 });
    b.push(Bump::point(p[57] + Vec2::new(0.0, 0.6 * g.ll + 2.0), 3.5, -2.0 - 2.0 * sad));
}

/// Tones: shadows under the eyes, at the mouth corners and on the dimpled chin.
fn tones(out: &mut Details, g: &Geometry, p: &[Vec2; 68], l: &Levels) {
    let Levels { sad, .. } = *l;
    let a = g.age;
    // --- Tones --------------------------------------------------------------------------------
    for (lo, s) in [(&p[40..42], 0.0f32), (&p[46..48], 0.0)] {
        let c = (lo[0] + lo[1]) * 0.5 + Vec2::new(s, 4.0);
        out.tones.push(Tone { c, sigma: 4.0, gain: -0.06 - 0.05 * a });
    }
    for i in [48usize, 54] {
        out.tones.push(Tone { c: p[i], sigma: 2.0, gain: -0.25 });
    }
    if sad > 0.0 {
        // Chin dimpling from the raised chin boss.
        out.tones.push(Tone { c: p[8] + Vec2::new(0.0, -10.0), sigma: 5.0, gain: -0.08 * sad });
    }
}

/// Wrinkles every face has, deepened by some expressions: lid and alar creases, the nasolabial
/// folds.
fn fixed_wrinkles(wr: &mut Vec<Wrinkle>, g: &Geometry, p: &[Vec2; 68], l: &Levels) {
    let Levels { happy, disgust, anger, .. } = *l;
    let w = g.fw / 145.0;
    let m = g.mw / 52.0;
    let a = g.age;
    // --- Wrinkles -------------------------------------------------------------------------------
    // Permanent: lid creases and alar creases.
    for idx in [[36usize, 37, 38, 39], [42, 43, 44, 45]] {
        let off = Vec2::new(0.0, -(0.42 * g.eh + 1.4));
        let ctrl: Vec<Vec2> = idx.iter().map(|&i| p[i] + off).collect();
        wr.push(Wrinkle::new(spline(&ctrl, 3), 1.2, 0.2 + 0.1 * a));
    }
    for (i, s) in [(31usize, -1.0f32), (35, 1.0)] {
        let q = p[i];
        wr.push(Wrinkle::new(
            bezier(
                q + Vec2::new(-0.5 * s, 1.5),
                q + Vec2::new(3.5 * s, -1.5),
                q + Vec2::new(0.5 * s, -7.0),
                6,
            ),
            1.0,
            0.22,
        ));
    }

    // Nasolabial folds (happy, disgust, faintly anger and at rest with age).
    let naso = 0.04
        + 0.08 * a
        + happy * (0.25 + 0.25 * a) * m / w
        + disgust * (0.25 + 0.2 * a)
        + anger * 0.1;
    for (ala, corner, s) in [(31usize, 48usize, -1.0f32), (35, 54, 1.0)] {
        let top = p[ala] + Vec2::new(3.0 * s, -4.0);
        let bottom = p[corner] + Vec2::new(4.0 * s, 3.0 + 3.0 * happy);
        let bulge = 0.18 * top.distance(bottom);
        let mid = top.lerp(bottom, 0.5) + Vec2::new(bulge * s, 0.0);
        wr.push(Wrinkle::new(bezier(top, mid, bottom, 8), 1.3 + 0.6 * a, naso));
    }
}

/// Wrinkles around the eyes and nose: crow's feet and lower-lid folds (happy), nose creases
/// (disgust).
fn feature_wrinkles(wr: &mut Vec<Wrinkle>, g: &Geometry, p: &[Vec2; 68], l: &Levels) {
    let Levels { happy, disgust, .. } = *l;
    let a = g.age;
    if happy > 0.0 {
        // Crow's feet: four rays at each outer corner, the outer two fading in with age.
        let len = 6.0 + 4.0 * a;
        let strengths = [smoothstep(0.25, 0.7, a), 1.0, 1.0, smoothstep(0.45, 0.9, a)];
        let angles = [-0.55f32, -0.18, 0.18, 0.5];
        for (corner, s) in [(36usize, -1.0f32), (45, 1.0)] {
            for (ang, st) in angles.iter().zip(strengths) {
                let dir = Vec2::new(s * ang.cos(), ang.sin());
                let start = p[corner] + dir * 2.5;
                let pts = vec![start, start + dir * (0.5 * len), start + dir * len];
                wr.push(Wrinkle::new(pts, 0.8, happy * (0.12 + 0.3 * a) * st));
            }
        }
        // Lower-lid fold pushed up by the cheek.
        for idx in [[39usize, 40, 41, 36], [45, 46, 47, 42]] {
            let ctrl: Vec<Vec2> =
                idx.iter().map(|&i| p[i] + Vec2::new(0.0, 0.35 * g.eh + 2.5)).collect();
            wr.push(Wrinkle::new(spline(&ctrl, 3), 1.1, happy * (0.1 + 0.1 * a)));
        }
    }

    if disgust > 0.0 {
        // Horizontal creases across the upper nose and oblique "bunny lines" at its sides.
        let half = 0.25 * g.nw;
        for (k, t) in [0.12f32, 0.3, 0.48].iter().enumerate() {
            let c = p[27].lerp(p[29], *t);
            let st = if k == 2 { smoothstep(0.3, 0.8, a) } else { 1.0 };
            let pts = bezier(
                c + Vec2::new(-half, 1.0),
                c + Vec2::new(0.0, -1.2),
                c + Vec2::new(half, 1.0),
                6,
            );
            wr.push(Wrinkle::new(pts, 0.8, disgust * (0.2 + 0.15 * a) * st));
        }
        for s in [-1.0f32, 1.0] {
            let c = p[28] + Vec2::new(s * 0.18 * g.nw, 0.0);
            let pts = vec![c, c + Vec2::new(s * 3.0, 3.0), c + Vec2::new(s * 6.0, 7.0)];
            wr.push(Wrinkle::new(pts, 0.9, disgust * (0.15 + 0.1 * a)));
        }
    }
}

/// Wrinkles of the brows and forehead: forehead lines (surprise, fear), glabellar lines (anger,
/// fear, sadness), marionette lines (sadness).
fn brow_wrinkles(wr: &mut Vec<Wrinkle>, g: &Geometry, p: &[Vec2; 68], l: &Levels) {
    let Levels { surprise, fear, anger, sad, .. } = *l;
    let a = g.age;
    // Forehead lines (surprise: wide; fear: central, shorter).
    let forehead = surprise + fear;
    if forehead > 0.0 {
        let spread = (surprise * 0.34 + fear * 0.2) / forehead * g.fw;
        let depth = surprise * (0.13 + 0.22 * a) + fear * (0.12 + 0.2 * a);
        let spacing = 0.24 * g.bh + 0.03 * g.chin_d;
        let brow_mid = [p[19], p[24]];
        let centre_y = 0.5 * (p[21].y + p[22].y);
        for k in 0..4 {
            let st = if k == 3 { smoothstep(0.35, 0.8, a) } else { 1.0 };
            let lift = 7.0 + k as f32 * spacing;
            let ctrl: Vec<Vec2> = [-1.0f32, -0.5, 0.0, 0.5, 1.0]
                .iter()
                .map(|&u| {
                    let x = MID_X + u * spread;
                    let base = if u < 0.0 {
                        brow_mid[0].y + (centre_y - brow_mid[0].y) * (1.0 + u)
                    } else {
                        brow_mid[1].y + (centre_y - brow_mid[1].y) * (1.0 - u)
                    };
                    // The lines bow with the brows, less so further up the forehead.
                    Vec2::new(x, base.min(EYE_Y - g.bh) - lift + 1.5 * u * u)
                })
                .collect();
            wr.push(Wrinkle::new(spline(&ctrl, 4), 0.9 + 0.4 * a, depth * st));
        }
    }

    // Glabellar lines: vertical between the brows (anger, fear), oblique above the raised inner
    // brow ends (sadness).
    let glab = anger * (0.22 + 0.2 * a) + fear * (0.1 + 0.1 * a);
    if glab > 0.0 {
        let gap = (p[22].x - p[21].x).max(4.0);
        for s in [-1.0f32, 1.0] {
            let x = MID_X + s * 0.22 * gap;
            let y = p[21].y.max(p[22].y) + 2.0;
            let len = 8.0 + 4.0 * a;
            let pts = vec![
                Vec2::new(x, y),
                Vec2::new(x + s * 0.6, y - 0.5 * len),
                Vec2::new(x + s * 1.5, y - len),
            ];
            wr.push(Wrinkle::new(pts, 0.85, glab));
        }
        let y = p[27].y - 1.0;
        let pts =
            vec![Vec2::new(MID_X - 5.0, y), Vec2::new(MID_X, y - 0.5), Vec2::new(MID_X + 5.0, y)];
        wr.push(Wrinkle::new(pts, 0.9, 0.6 * glab));
    }
    if sad > 0.0 {
        let d = sad * (0.15 + 0.15 * a);
        for (i, s) in [(21usize, -1.0f32), (22, 1.0)] {
            let q = p[i];
            let pts = bezier(
                q + Vec2::new(s * 1.0, -3.0),
                q + Vec2::new(s * 1.5, -7.0),
                q + Vec2::new(s * 6.0, -10.0),
                6,
            );
            wr.push(Wrinkle::new(pts, 0.9, d));
        }
        let y = p[21].y.min(p[22].y) - 8.0;
        let half = 0.12 * g.fw;
        let pts = bezier(
            Vec2::new(MID_X - half, y + 1.0),
            Vec2::new(MID_X, y - 1.5),
            Vec2::new(MID_X + half, y + 1.0),
            8,
        );
        wr.push(Wrinkle::new(pts, 1.5, 0.6 * d));
        // Marionette lines below the lowered corners.
        for (i, s) in [(48usize, -1.0f32), (54, 1.0)] {
            let q = p[i];
            let pts = vec![
                q + Vec2::new(s * 1.0, 2.0),
                q + Vec2::new(s * 2.5, 6.0),
                q + Vec2::new(s * 3.5, 11.0),
            ];
            wr.push(Wrinkle::new(pts, 1.0, sad * 0.12 * (1.0 + a)));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::expressions::displacement;
    use super::super::face::{ExprNoise, NUM_Z, neutral_landmarks};
    use super::*;

    fn detail_for(z: [f32; NUM_Z], e: Expression) -> Details {
        let g = Geometry::from_z(z);
        let n = neutral_landmarks(&g);
        let quiet = ExprNoise { gain: 1.0, jitter: [Vec2::ZERO; 68] };
        let d = displacement(&g, &n, e, &quiet);
        let mut p = n;
        for (q, di) in p.iter_mut().zip(d) {
            *q += di;
        }
        details(&g, &n, &p, Some((e, 1.0)))
    }

    /// Wrinkles are a smooth function of the shape: a tiny change of shape changes no count and
    /// barely any depth or position, so shape-nearest faces wrinkle alike.
    #[test]
    fn wrinkles_are_smooth_in_shape() {
        let z = [
            0.4, -0.3, 0.8, 0.1, -0.5, 0.2, 0.0, 0.6, -0.2, 0.3, 0.1, -0.4, 0.5, 0.0, -0.1, 0.2,
            0.3,
        ];
        let mut z2 = z;
        z2[1] += 0.01;
        for e in Expression::ALL {
            let (a, b) = (detail_for(z, e), detail_for(z2, e));
            assert_eq!(a.wrinkles.len(), b.wrinkles.len(), "{e}");
            for (wa, wb) in a.wrinkles.iter().zip(&b.wrinkles) {
                // 0.01 s.d. of face length moves depth by well under 1 % and paths by < 0.1 px.
                assert!((wa.depth - wb.depth).abs() < 0.005, "{e}: {} vs {}", wa.depth, wb.depth);
                let pa = wa.line.dist(Vec2::new(128.0, 100.0)).0;
                let pb = wb.line.dist(Vec2::new(128.0, 100.0)).0;
                assert!((pa - pb).abs() < 0.1, "{e}: {pa} vs {pb}");
            }
        }
    }

    /// Every expression adds creases deeper than the permanent ones, scaled by φ.
    #[test]
    fn expressions_add_creases() {
        let z = [0.0; NUM_Z];
        let g = Geometry::from_z(z);
        let n = neutral_landmarks(&g);
        let rest = details(&g, &n, &n, None);
        let deepest = |d: &Details| d.wrinkles.iter().map(|w| w.depth).fold(0.0, f32::max);
        for e in Expression::ALL {
            let full = detail_for(z, e);
            assert!(full.wrinkles.len() > rest.wrinkles.len(), "{e}");
            // Total crease depth: each expression adds at least a couple of clear lines.
            let total = |d: &Details| d.wrinkles.iter().map(|w| w.depth).sum::<f32>();
            assert!(total(&full) > total(&rest) + 0.3, "{e}: {} vs {}", total(&full), total(&rest));
        }
        // At φ = 0 an expression's detail is the neutral one.
        let zero = details(&g, &n, &n, Some((Expression::Happy, 0.0)));
        assert_eq!(deepest(&zero), deepest(&rest));
    }

    /// Older-looking shapes (longer, squarer faces, thinner lips) fold deeper when smiling.
    #[test]
    fn smile_folds_deepen_with_age() {
        let young = detail_for(
            [
                0.0, -2.0, -2.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 2.0, 2.0,
                -2.0,
            ],
            Expression::Happy,
        );
        let old = detail_for(
            [
                0.0, 2.0, 2.0, 0.0, 0.0, -2.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -2.0, -2.0,
                2.0,
            ],
            Expression::Happy,
        );
        let deepest = |d: &Details| d.wrinkles.iter().map(|w| w.depth).fold(0.0, f32::max);
        assert!(deepest(&old) > deepest(&young) + 0.1, "{} vs {}", deepest(&old), deepest(&young));
        assert!(old.wrinkles.len() == young.wrinkles.len());
    }
}
