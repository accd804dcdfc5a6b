//! Drawing primitives: signed distances, splines, coverage, value noise, sRGB encoding.
//!
//! Every function here is pure, so the rasterizer can evaluate pixels in any order (and on any
//! number of threads) and still produce the same bytes.

use std::sync::OnceLock;

use glam::{Vec2, Vec3};

/// Anti-aliased coverage of a signed distance `sd` (negative inside) for a pixel footprint `aa`:
/// a smoothstep over one footprint centred on the edge.
#[inline]
pub(crate) fn coverage(sd: f32, aa: f32) -> f32 {
    let t = (0.5 - sd / aa.max(1e-3)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// Coverage of the region where `sd` is negative over a pixel footprint `aa` centred on `q`, as
/// the mean of 4 × 4 subsamples, each smoothed over its own share of the footprint plus `soft`
/// beyond it. For an edge whose "distance" changes faster than one unit per pixel (a contour made
/// jagged by noise, as at the hair's tips), where [`coverage`] of one sample per pixel steps.
pub(crate) fn coverage_sampled(q: Vec2, aa: f32, soft: f32, sd: impl Fn(Vec2) -> f32) -> f32 {
    const N: usize = 4;
    let step = aa / N as f32;
    let ramp = step + soft;
    let mut sum = 0.0;
    for j in 0..N {
        for i in 0..N {
            let o = Vec2::new(i as f32 + 0.5, j as f32 + 0.5) * step - Vec2::splat(0.5 * aa);
            sum += coverage(sd(q + o), ramp);
        }
    }
    sum / (N * N) as f32
}

/// Coverage of a signed distance `sd_at` (`here` at `q`) over a pixel footprint `aa`, as a pixel
/// box sees a straight edge: the ramp is `aa·(|nx| + |ny|)` wide across the edge's normal `n`
/// (found by differences), so a slanted edge ramps over more than one pixel and does not step; a
/// plain [`coverage`] ramps over one pixel at every angle, sharper than the pixel at 45°.
pub(crate) fn edge_coverage(q: Vec2, aa: f32, here: f32, sd_at: impl Fn(Vec2) -> f32) -> f32 {
    if here.abs() > aa + 1.0 {
        return coverage(here, aa);
    }
    let h = 0.25 * aa;
    let n = Vec2::new(sd_at(q + Vec2::new(h, 0.0)) - here, sd_at(q + Vec2::new(0.0, h)) - here) / h;
    let len = n.length();
    if len < 1e-4 {
        return coverage(here, aa);
    }
    coverage(here / len, aa * (n.x.abs() + n.y.abs()) / len)
}

/// `floor(x)` as an integer without a libm call (values within ±2³¹).
#[inline]
pub(crate) fn floor_i(x: f32) -> i32 {
    let i = x as i32;
    if (i as f32) > x { i - 1 } else { i }
}

/// `e^x` for `x ≤ 0` (clamped to [−80, 0]) in plain arithmetic: `2^(x·log₂e)` split into an
/// exponent and a fraction, the fraction by its degree-6 Taylor polynomial (relative error below
/// 2·10⁻⁵). About five times faster than `expf` here, and the same bits on every platform.
#[inline]
pub(crate) fn exp_neg(x: f32) -> f32 {
    let t = x.clamp(-80.0, 0.0) * std::f32::consts::LOG2_E;
    let fi = floor_i(t);
    let f = t - fi as f32;
    let p = 1.0
        + f * (std::f32::consts::LN_2
            + f * (0.240_226_5
                + f * (0.055_504_11
                    + f * (0.009_618_129 + f * (0.001_333_355 + f * 0.000_154_035)))));
    f32::from_bits(((fi + 127).max(1) as u32) << 23) * p
}

/// Hermite smoothstep between `a` and `b` (either order).
#[inline]
pub(crate) fn smoothstep(a: f32, b: f32, x: f32) -> f32 {
    let d = b - a;
    if d.abs() < 1e-9 {
        return if x < a { 0.0 } else { 1.0 };
    }
    let t = ((x - a) / d).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// Axis-aligned bounds of a point list.
fn bounds(pts: &[Vec2]) -> (Vec2, Vec2) {
    let mut lo = Vec2::splat(f32::MAX);
    let mut hi = Vec2::splat(f32::MIN);
    for &p in pts {
        lo = lo.min(p);
        hi = hi.max(p);
    }
    (lo, hi)
}

/// Closest point on segment `a`–`b` to `q`, as the parameter in [0, 1].
#[inline]
fn seg_t(q: Vec2, a: Vec2, b: Vec2) -> f32 {
    let e = b - a;
    let l2 = e.length_squared();
    if l2 < 1e-12 { 0.0 } else { ((q - a).dot(e) / l2).clamp(0.0, 1.0) }
}

/// Whether `q` is within `margin` of the box `lo`–`hi`.
#[inline]
fn near_box(lo: Vec2, hi: Vec2, q: Vec2, margin: f32) -> bool {
    q.x >= lo.x - margin && q.y >= lo.y - margin && q.x <= hi.x + margin && q.y <= hi.y + margin
}

/// A closed polygon with its bounds.
#[derive(Clone, Debug)]
pub(crate) struct Poly {
    pts: Vec<Vec2>,
    lo: Vec2,
    hi: Vec2,
}

impl Poly {
    /// Wraps the vertices (implicitly closed).
    pub fn new(pts: Vec<Vec2>) -> Self {
        let (lo, hi) = bounds(&pts);
        Self { pts, lo, hi }
    }

    /// Whether `q` is within `margin` of the bounds.
    #[inline]
    pub fn near(&self, q: Vec2, margin: f32) -> bool {
        near_box(self.lo, self.hi, q, margin)
    }

    /// Signed distance, negative inside (even–odd rule), after Inigo Quilez's `sdPolygon`.
    pub fn sd(&self, q: Vec2) -> f32 {
        let v = &self.pts;
        let n = v.len();
        if n == 0 {
            return f32::MAX;
        }
        let mut d = (q - v[0]).length_squared();
        let mut s = 1.0;
        let mut j = n - 1;
        for i in 0..n {
            let e = v[j] - v[i];
            let w = q - v[i];
            let b = w - e * seg_t(q, v[i], v[j]);
            d = d.min(b.length_squared());
            let c0 = q.y >= v[i].y;
            let c1 = q.y < v[j].y;
            let c2 = e.x * w.y > e.y * w.x;
            if (c0 && c1 && c2) || (!c0 && !c1 && !c2) {
                s = -s;
            }
            j = i;
        }
        s * d.sqrt()
    }
}

/// A polygon's signed distance sampled on a grid, for cheap queries away from its edge.
///
/// The signed distance is 1-Lipschitz, so the bilinear interpolant is close to the
/// truth within [`SdGrid::SLACK`] steps; callers fall back to the exact distance inside that band.
#[derive(Clone, Debug)]
pub(crate) struct SdGrid {
    origin: Vec2,
    step: f32,
    nx: usize,
    ny: usize,
    vals: Vec<f32>,
}

impl SdGrid {
    /// Interpolation error bound, in steps: the interpolant is a convex combination of node
    /// values, each within its distance to `q` of the truth, and that weighted distance peaks at
    /// the cell centre (√2/2 ≈ 0.707 steps); 0.75 leaves room for rounding.
    pub const SLACK: f32 = 0.75;

    /// Samples `poly` over its bounds grown by `margin`.
    pub fn new(poly: &Poly, margin: f32, step: f32) -> Self {
        let origin = poly.lo - Vec2::splat(margin);
        let size = poly.hi - poly.lo + Vec2::splat(2.0 * margin);
        let nx = (size.x / step).ceil().max(1.0) as usize + 1;
        let ny = (size.y / step).ceil().max(1.0) as usize + 1;
        let mut vals = Vec::with_capacity(nx * ny);
        for j in 0..ny {
            for i in 0..nx {
                vals.push(poly.sd(origin + Vec2::new(i as f32, j as f32) * step));
            }
        }
        Self { origin, step, nx, ny, vals }
    }

    /// The interpolated distance, `None` outside the grid.
    pub fn at(&self, q: Vec2) -> Option<f32> {
        let g = (q - self.origin) / self.step;
        if !(g.x >= 0.0 && g.y >= 0.0) {
            return None;
        }
        let (ix, iy) = (g.x as usize, g.y as usize);
        if ix + 1 >= self.nx || iy + 1 >= self.ny {
            return None;
        }
        let (fx, fy) = (g.x - ix as f32, g.y - iy as f32);
        let v = |x: usize, y: usize| self.vals.get(y * self.nx + x).copied().unwrap_or(f32::MAX);
        let a = v(ix, iy) + (v(ix + 1, iy) - v(ix, iy)) * fx;
        let b = v(ix, iy + 1) + (v(ix + 1, iy + 1) - v(ix, iy + 1)) * fx;
        Some(a + (b - a) * fy)
    }

    /// The grid step.
    pub fn step(&self) -> f32 {
        self.step
    }
}

/// An open polyline with its bounds and normalized arc length.
#[derive(Clone, Debug)]
pub(crate) struct Line {
    pts: Vec<Vec2>,
    /// Arc length at each vertex divided by the total.
    cum: Vec<f32>,
    lo: Vec2,
    hi: Vec2,
}

impl Line {
    /// Wraps the vertices.
    pub fn new(pts: Vec<Vec2>) -> Self {
        let (lo, hi) = bounds(&pts);
        let mut cum = Vec::with_capacity(pts.len());
        let mut acc = 0.0;
        for (k, p) in pts.iter().enumerate() {
            if k > 0 {
                acc += p.distance(pts[k - 1]);
            }
            cum.push(acc);
        }
        let total = acc.max(1e-6);
        for c in &mut cum {
            *c /= total;
        }
        Self { pts, cum, lo, hi }
    }

    /// Whether `q` is within `margin` of the bounds.
    #[inline]
    pub fn near(&self, q: Vec2, margin: f32) -> bool {
        near_box(self.lo, self.hi, q, margin)
    }

    /// Axis-aligned bounds `(min, max)`.
    pub fn bounds(&self) -> (Vec2, Vec2) {
        (self.lo, self.hi)
    }

    /// Distance to the polyline and the normalized arc position of the closest point.
    pub fn dist(&self, q: Vec2) -> (f32, f32) {
        let mut best = f32::MAX;
        let mut best_t = 0.0;
        if self.pts.len() == 1 {
            return (q.distance(self.pts[0]), 0.0);
        }
        for k in 1..self.pts.len() {
            let (a, b) = (self.pts[k - 1], self.pts[k]);
            let t = seg_t(q, a, b);
            let d2 = (a + (b - a) * t).distance_squared(q);
            if d2 < best {
                best = d2;
                best_t = self.cum[k - 1] + (self.cum[k] - self.cum[k - 1]) * t;
            }
        }
        (best.sqrt(), best_t)
    }

    /// The polyline's `y` at column `x`, for polylines monotone in `x` (lip lines); clamped to
    /// the end points outside their span.
    pub fn y_at(&self, x: f32) -> f32 {
        let p = &self.pts;
        let Some(first) = p.first() else { return 0.0 };
        let Some(last) = p.last() else { return 0.0 };
        let (l, r) = if first.x <= last.x { (*first, *last) } else { (*last, *first) };
        if x <= l.x {
            return l.y;
        }
        if x >= r.x {
            return r.y;
        }
        for k in 1..p.len() {
            let (a, b) = (p[k - 1], p[k]);
            let (lo, hi) = if a.x <= b.x { (a, b) } else { (b, a) };
            if x >= lo.x && x <= hi.x {
                let t = if hi.x - lo.x > 1e-6 { (x - lo.x) / (hi.x - lo.x) } else { 0.5 };
                return lo.y + (hi.y - lo.y) * t;
            }
        }
        0.5 * (l.y + r.y)
    }
}

/// Catmull–Rom spline through `ctrl` (open: end tangents by reflection), `k` samples per span,
/// both end points included.
pub(crate) fn spline(ctrl: &[Vec2], k: usize) -> Vec<Vec2> {
    let n = ctrl.len();
    if n < 3 || k == 0 {
        return ctrl.to_vec();
    }
    let at = |i: isize| -> Vec2 {
        if i < 0 {
            2.0 * ctrl[0] - ctrl[1]
        } else if i as usize >= n {
            2.0 * ctrl[n - 1] - ctrl[n - 2]
        } else {
            ctrl[i as usize]
        }
    };
    let mut out = Vec::with_capacity((n - 1) * k + 1);
    for i in 0..n - 1 {
        let (p0, p1, p2, p3) =
            (at(i as isize - 1), at(i as isize), at(i as isize + 1), at(i as isize + 2));
        for j in 0..k {
            let t = j as f32 / k as f32;
            let (t2, t3) = (t * t, t * t * t);
            out.push(
                0.5 * ((2.0 * p1)
                    + (p2 - p0) * t
                    + (2.0 * p0 - 5.0 * p1 + 4.0 * p2 - p3) * t2
                    + (3.0 * p1 - p0 - 3.0 * p2 + p3) * t3),
            );
        }
    }
    out.push(ctrl[n - 1]);
    out
}

/// Quadratic Bézier from `a` to `c` with control `b`, `n + 1` samples.
pub(crate) fn bezier(a: Vec2, b: Vec2, c: Vec2, n: usize) -> Vec<Vec2> {
    (0..=n)
        .map(|i| {
            let t = i as f32 / n.max(1) as f32;
            let u = 1.0 - t;
            a * (u * u) + b * (2.0 * u * t) + c * (t * t)
        })
        .collect()
}

/// Approximate signed distance to an axis-aligned ellipse (first order: f / |∇f|), good near
/// the edge, which is all anti-aliasing needs.
#[inline]
pub(crate) fn sd_ellipse(q: Vec2, centre: Vec2, axes: Vec2) -> f32 {
    let u = (q - centre) / axes;
    let r = u.length();
    if r < 1e-6 {
        return -axes.min_element();
    }
    let grad = (u / (r * axes)).length();
    (r - 1.0) / grad.max(1e-6)
}

/// Integer hash (a variant of the lowbias32 finalizer).
#[inline]
fn hash(x: i32, y: i32, seed: u32) -> u32 {
    let mut h = (x as u32).wrapping_mul(0x8da6_b343) ^ (y as u32).wrapping_mul(0xd816_3841) ^ seed;
    h ^= h >> 16;
    h = h.wrapping_mul(0x7feb_352d);
    h ^= h >> 15;
    h = h.wrapping_mul(0x846c_a68b);
    h ^= h >> 16;
    h
}

/// Smooth value noise in [0, 1] with unit lattice spacing.
pub(crate) fn value_noise(q: Vec2, seed: u32) -> f32 {
    let (ix, iy) = (floor_i(q.x), floor_i(q.y));
    let t = q - Vec2::new(ix as f32, iy as f32);
    let s = t * t * (Vec2::splat(3.0) - 2.0 * t);
    let v = |dx: i32, dy: i32| (hash(ix + dx, iy + dy, seed) >> 8) as f32 / (1u32 << 24) as f32;
    let a = v(0, 0) + (v(1, 0) - v(0, 0)) * s.x;
    let b = v(0, 1) + (v(1, 1) - v(0, 1)) * s.x;
    a + (b - a) * s.y
}

const LUT_SIZE: usize = 8192;

fn srgb_lut() -> &'static [u8] {
    static LUT: OnceLock<Vec<u8>> = OnceLock::new();
    LUT.get_or_init(|| {
        (0..LUT_SIZE)
            .map(|i| {
                let v = i as f32 / (LUT_SIZE - 1) as f32;
                let e =
                    if v <= 0.003_130_8 { 12.92 * v } else { 1.055 * v.powf(1.0 / 2.4) - 0.055 };
                (e * 255.0 + 0.5).clamp(0.0, 255.0) as u8
            })
            .collect()
    })
}

/// Linear light to 8-bit sRGB (table of the exact transfer function; within one level).
pub(crate) fn encode(c: Vec3) -> [u8; 3] {
    let lut = srgb_lut();
    let f = |v: f32| {
        // Via i32: the saturating f32 → usize cast is several times dearer on x86-64.
        let i = (v.clamp(0.0, 1.0) * (LUT_SIZE - 1) as f32 + 0.5) as i32;
        lut.get(i.max(0) as usize).copied().unwrap_or(255)
    };
    [f(c.x), f(c.y), f(c.z)]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The area of the pixel box of side `aa` centred on `q` where `sd` < 0, by 200 × 200 points.
    fn box_area(q: Vec2, aa: f32, sd: impl Fn(Vec2) -> f32) -> f32 {
        let n = 200;
        let inside = (0..n * n)
            .filter(|k| {
                let o = Vec2::new((k % n) as f32 + 0.5, (k / n) as f32 + 0.5) / n as f32 - 0.5;
                sd(q + o * aa) < 0.0
            })
            .count();
        inside as f32 / (n * n) as f32
    }

    #[test]
    fn edge_coverage_is_a_pixel_box_over_a_slanted_edge() {
        for degrees in [0.0f32, 20.0, 45.0, 70.0] {
            let n = Vec2::from_angle(degrees.to_radians());
            let sd = |p: Vec2| p.dot(n) - 0.3;
            let (mut worst, mut worst_plain) = (0.0f32, 0.0f32);
            for k in -12..=12 {
                let q = Vec2::new(5.0, -3.0) + n * (0.3 + k as f32 * 0.1);
                let exact = box_area(q, 1.0, sd);
                worst = worst.max((edge_coverage(q, 1.0, sd(q), sd) - exact).abs());
                worst_plain = worst_plain.max((coverage(sd(q), 1.0) - exact).abs());
                // 4 × 4 samples, each smoothed over its own quarter pixel: measured within 0.006
                // of a straight edge's area; 0.03 is five times that.
                let sampled = coverage_sampled(q, 1.0, 0.0, sd);
                assert!((sampled - exact).abs() < 0.03, "{degrees}°: {sampled} vs {exact}");
            }
            // A smoothstep over the box's ramp, not the box's own piecewise quadratic: within
            // 0.037 of the area at 45°.
            assert!(worst < 0.04, "{degrees}°: off by {worst}");
            // One sample smoothed over one pixel is too sharp across a slanted edge: 0.065 off
            // at 45°.
            if degrees == 45.0 {
                assert!(worst_plain > 1.5 * worst, "45°: {worst_plain} against {worst}");
            }
        }
    }

    #[test]
    fn sampled_coverage_follows_a_jagged_edge() {
        // An edge pushed in and out by a sine of two pixels' period: one sample per pixel sees
        // it at the pixel centre only; the sampled coverage sees the area.
        let sd = |p: Vec2| p.y - 0.8 * (p.x * std::f32::consts::PI).sin();
        for x in 0..8 {
            let q = Vec2::new(x as f32 * 0.37, 0.0);
            let exact = box_area(q, 1.0, sd);
            let sampled = coverage_sampled(q, 1.0, 0.0, sd);
            // A curve between the samples costs more than a straight edge: measured within
            // 0.02 here; 0.05 is under one sample's share (1/16) of the pixel.
            assert!((sampled - exact).abs() < 0.05, "x {}: {sampled} vs {exact}", q.x);
        }
    }

    #[test]
    fn square_polygon_distances() {
        let sq = Poly::new(vec![
            Vec2::new(0.0, 0.0),
            Vec2::new(10.0, 0.0),
            Vec2::new(10.0, 10.0),
            Vec2::new(0.0, 10.0),
        ]);
        assert!((sq.sd(Vec2::new(5.0, 5.0)) + 5.0).abs() < 1e-5);
        assert!((sq.sd(Vec2::new(13.0, 5.0)) - 3.0).abs() < 1e-5);
        assert!((sq.sd(Vec2::new(5.0, -2.0)) - 2.0).abs() < 1e-5);
    }

    #[test]
    fn line_distance_and_parameter() {
        let l = Line::new(vec![Vec2::ZERO, Vec2::new(10.0, 0.0), Vec2::new(10.0, 10.0)]);
        let (d, t) = l.dist(Vec2::new(5.0, 2.0));
        assert!((d - 2.0).abs() < 1e-5 && (t - 0.25).abs() < 1e-5);
        assert_eq!(l.y_at(-3.0), 0.0);
    }

    #[test]
    fn spline_interpolates_control_points() {
        let c = [Vec2::ZERO, Vec2::new(5.0, 3.0), Vec2::new(10.0, 0.0)];
        let s = spline(&c, 4);
        assert_eq!(s.len(), 9);
        assert!((s[4] - c[1]).length() < 1e-5);
        assert_eq!(s[8], c[2]);
    }

    #[test]
    fn encode_matches_transfer_function() {
        assert_eq!(encode(Vec3::new(0.0, 1.0, 0.215_86)), [0, 255, 128]);
        assert_eq!(encode(Vec3::splat(-1.0)), [0, 0, 0]);
    }

    #[test]
    fn exp_neg_matches_exp() {
        for i in 0..=2000 {
            let x = -(i as f32) * 0.01;
            let (a, b) = (exp_neg(x), x.exp());
            assert!(((a - b) / b).abs() < 2e-5, "{x}: {a} vs {b}");
        }
        assert_eq!(exp_neg(0.0), 1.0);
        assert!(exp_neg(-1000.0) < 1e-30 && exp_neg(f32::NEG_INFINITY) >= 0.0);
        assert_eq!(floor_i(-0.5), -1);
        assert_eq!(floor_i(2.0), 2);
    }

    #[test]
    fn noise_is_bounded_and_seeded() {
        for i in 0..100 {
            let q = Vec2::new(i as f32 * 0.37, i as f32 * 0.71);
            let v = value_noise(q, 7);
            assert!((0.0..=1.0).contains(&v));
        }
        assert_ne!(value_noise(Vec2::new(0.5, 0.5), 1), value_noise(Vec2::new(0.5, 0.5), 2));
    }
}
