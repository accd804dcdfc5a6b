//! Scan conversion of mesh triangles onto pixel centres: which pixels a triangle covers, and the
//! barycentric coordinates there. The one rasterizer of the crate: the CPU reference renderer
//! (`render::cpu`, which mirrors the GPU's interpolation) and the appearance model's warps use it,
//! so both decide coverage with the same tolerance.
//!
//! Pixel centres are at integer coordinates (the design document's pixel convention), so pixel
//! (i, j) is covered when the point (i, j) lies inside the triangle.

use glam::Vec2;

/// Barycentric coordinates down to this (negative) value still count as inside, so that a pixel
/// centre exactly on an edge shared by two triangles is claimed by one of them (the first in
/// order) despite rounding.
const INSIDE_TOLERANCE: f32 = -1e-5;
/// Twice the area below which a triangle is degenerate and covers nothing.
const MIN_AREA2: f32 = 1e-12;
/// How far, in pixels, a row's span reaches past the edges it is computed from, so that no
/// centre the barycentric test accepts falls outside it.
const SPAN_SLACK: f32 = 0.001;

/// A triangle prepared for scan conversion.
#[derive(Clone, Copy, Debug)]
pub struct RasterTriangle {
    /// Its vertices, pixels.
    pub v: [Vec2; 3],
    inv_area2: f32,
    /// First row whose centre can lie inside.
    pub y_min: i64,
    /// Last row whose centre can lie inside.
    pub y_max: i64,
}

impl RasterTriangle {
    /// The triangle of vertices `v`, or `None` when it is degenerate (or not finite) and covers
    /// no pixel.
    pub fn new(v: [Vec2; 3]) -> Option<RasterTriangle> {
        let area2 = (v[1] - v[0]).perp_dot(v[2] - v[0]);
        if area2.is_nan() || area2.abs() <= MIN_AREA2 {
            return None;
        }
        let ys = v.map(|p| p.y);
        Some(RasterTriangle {
            v,
            inv_area2: 1.0 / area2,
            y_min: ys.iter().copied().fold(f32::MAX, f32::min).ceil() as i64,
            y_max: ys.iter().copied().fold(f32::MIN, f32::max).floor() as i64,
        })
    }

    /// Whether row `y` can hold a covered pixel centre.
    #[inline]
    pub fn spans_row(&self, y: i64) -> bool {
        self.y_min <= y && y <= self.y_max
    }

    /// Barycentric coordinates of `p`, if it lies inside (within `INSIDE_TOLERANCE`).
    #[inline]
    pub fn barycentric(&self, p: Vec2) -> Option<[f32; 3]> {
        let [a, b, c] = self.v;
        let l1 = (p - a).perp_dot(c - a) * self.inv_area2;
        let l2 = (b - a).perp_dot(p - a) * self.inv_area2;
        let l0 = 1.0 - l1 - l2;
        let inside = l0 >= INSIDE_TOLERANCE && l1 >= INSIDE_TOLERANCE && l2 >= INSIDE_TOLERANCE;
        inside.then_some([l0, l1, l2])
    }

    /// The columns of row `y` (of an image `width` wide) that the triangle may cover: a
    /// conservative span from where its edges cross the row.
    pub fn span(&self, y: f32, width: u32) -> Option<(usize, usize)> {
        let (mut lo, mut hi) = (f32::MAX, f32::MIN);
        for k in 0..3 {
            let (p, q) = (self.v[k], self.v[(k + 1) % 3]);
            if (p.y <= y && y <= q.y) || (q.y <= y && y <= p.y) {
                if (q.y - p.y).abs() < 1e-12 {
                    lo = lo.min(p.x.min(q.x));
                    hi = hi.max(p.x.max(q.x));
                    continue;
                }
                let x = p.x + (y - p.y) * (q.x - p.x) / (q.y - p.y);
                lo = lo.min(x);
                hi = hi.max(x);
            }
        }
        if lo > hi {
            return None;
        }
        let x0 = (lo - SPAN_SLACK).ceil().max(0.0);
        let x1 = (hi + SPAN_SLACK).floor().min(width as f32 - 1.0);
        (x0 <= x1).then_some((x0 as usize, x1 as usize))
    }
}

/// Calls `f(pixel index, triangle index, barycentrics)` for every pixel centre of a `width`×
/// `height` image covered by a triangle of `positions` (row-major pixel index; where triangles
/// overlap, the first in order wins the pixel). Triangles naming a missing vertex are skipped.
pub fn rasterize(
    triangles: &[[u32; 3]],
    positions: &[Vec2],
    width: u32,
    height: u32,
    mut f: impl FnMut(usize, usize, [f32; 3]),
) {
    let prepared: Vec<(usize, RasterTriangle)> = triangles
        .iter()
        .enumerate()
        .filter_map(|(t, tri)| {
            let v = tri.map(|i| positions.get(i as usize).copied());
            let [Some(a), Some(b), Some(c)] = v else { return None };
            RasterTriangle::new([a, b, c]).map(|r| (t, r))
        })
        .collect();
    let mut covered = vec![false; width as usize];
    for y in 0..height as i64 {
        covered.fill(false);
        for (t, tri) in prepared.iter().filter(|(_, r)| r.spans_row(y)) {
            let Some((x0, x1)) = tri.span(y as f32, width) else { continue };
            for (x, covered) in covered.iter_mut().enumerate().take(x1 + 1).skip(x0) {
                if *covered {
                    continue;
                }
                if let Some(l) = tri.barycentric(Vec2::new(x as f32, y as f32)) {
                    *covered = true;
                    f(y as usize * width as usize + x, *t, l);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_square_of_two_triangles_covers_each_pixel_once() {
        // Corners at pixel-edge positions of a 6×4 image: every centre inside, none twice.
        let pos = [
            Vec2::new(-0.5, -0.5),
            Vec2::new(5.5, -0.5),
            Vec2::new(5.5, 3.5),
            Vec2::new(-0.5, 3.5),
        ];
        let mut hits = vec![0; 24];
        rasterize(&[[0, 1, 2], [0, 2, 3]], &pos, 6, 4, |i, _, l| {
            hits[i] += 1;
            assert!((l.iter().sum::<f32>() - 1.0).abs() < 1e-5);
        });
        assert!(hits.iter().all(|&h| h == 1), "{hits:?}");
    }

    #[test]
    fn barycentrics_reproduce_the_point_and_degenerate_triangles_cover_nothing() {
        let tri = RasterTriangle::new([Vec2::ZERO, Vec2::new(8.0, 0.0), Vec2::new(0.0, 4.0)])
            .expect("a proper triangle");
        let l = tri.barycentric(Vec2::new(2.0, 1.0)).expect("inside");
        let p = tri.v[0] * l[0] + tri.v[1] * l[1] + tri.v[2] * l[2];
        assert!(p.distance(Vec2::new(2.0, 1.0)) < 1e-5);
        assert!(tri.barycentric(Vec2::new(7.0, 3.0)).is_none());
        assert_eq!(tri.span(1.0, 100), Some((0, 6)));
        assert!(RasterTriangle::new([Vec2::ZERO, Vec2::ONE, Vec2::splat(2.0)]).is_none());
        assert!(RasterTriangle::new([Vec2::NAN, Vec2::ONE, Vec2::X]).is_none());
    }
}
