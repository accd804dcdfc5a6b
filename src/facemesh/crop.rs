//! The networks' inputs cut from a photo: a square, possibly rotated, region resampled to the
//! network's side. A photo is kept as a pyramid of halvings, and each output pixel is read
//! bilinearly from the level whose pixels are nearest its own size, so that a large photo
//! shrunk to 128 or 192 pixels is averaged, not aliased.
//!
//! Coordinates are the project's: the centre of pixel (x, y) is at (x, y). A region is its
//! centre, its side and its roll `angle` (radians, clockwise on screen since y points down):
//! the region's own x axis runs along (cos a, sin a). A network's output, in the region's
//! pixels (0 at the region's left edge, `n` at its right), maps back by [`Region::to_photo`].

use glam::Vec2;
use image::RgbaImage;
use rayon::prelude::*;

/// A square region of a photo.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Region {
    /// Its centre, photo pixels.
    pub centre: Vec2,
    /// Its side, photo pixels.
    pub side: f32,
    /// Its roll, radians: its x axis is (cos, sin) in the photo.
    pub angle: f32,
}

impl Region {
    /// The photo point of the region's point `(x, y)` in an `n`-pixel grid laid over it.
    pub fn to_photo(&self, x: f32, y: f32, n: usize) -> Vec2 {
        let offset = (Vec2::new(x, y) / n as f32 - Vec2::splat(0.5)) * self.side;
        self.centre + Vec2::from_angle(self.angle).rotate(offset)
    }

    /// Photo pixels per pixel of an `n`-pixel grid.
    pub fn scale(&self, n: usize) -> f32 {
        self.side / n as f32
    }
}

/// A photo's RGB halvings: level 0 is the photo, each next one half its width and height
/// (2×2 averages). The photo itself is kept as its bytes; only the halvings are floats.
pub struct Pyramid {
    photo: RgbaImage,
    halvings: Vec<Level>,
}

/// What a level's pixels are read through: RGB in [0, 1], the edge repeated outside.
trait Texels: Sync {
    fn size(&self) -> (usize, usize);
    fn texel(&self, x: isize, y: isize) -> [f32; 3];
}

/// A halving's pixels.
struct Level {
    width: usize,
    height: usize,
    rgb: Vec<[f32; 3]>,
}

impl Texels for Level {
    fn size(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    fn texel(&self, x: isize, y: isize) -> [f32; 3] {
        let x = x.clamp(0, self.width as isize - 1) as usize;
        let y = y.clamp(0, self.height as isize - 1) as usize;
        self.rgb[y * self.width + x]
    }
}

impl Texels for RgbaImage {
    fn size(&self) -> (usize, usize) {
        (self.width() as usize, self.height() as usize)
    }

    fn texel(&self, x: isize, y: isize) -> [f32; 3] {
        let x = x.clamp(0, self.width() as isize - 1) as u32;
        let y = y.clamp(0, self.height() as isize - 1) as u32;
        let p = self.get_pixel(x, y);
        [0, 1, 2].map(|k| f32::from(p[k]) / 255.0)
    }
}

/// Bilinear at `p` (the level's pixel-centre coordinates), the edge repeated outside.
fn bilinear(level: &dyn Texels, p: Vec2) -> [f32; 3] {
    let (x0, y0) = (p.x.floor(), p.y.floor());
    let (fx, fy) = (p.x - x0, p.y - y0);
    let (x0, y0) = (x0 as isize, y0 as isize);
    let (a, b) = (level.texel(x0, y0), level.texel(x0 + 1, y0));
    let (c, d) = (level.texel(x0, y0 + 1), level.texel(x0 + 1, y0 + 1));
    std::array::from_fn(|k| {
        let top = a[k] + (b[k] - a[k]) * fx;
        let bottom = c[k] + (d[k] - c[k]) * fx;
        top + (bottom - top) * fy
    })
}

/// `level` halved: each pixel the mean of a 2×2 block, rows in parallel.
fn halved(level: &impl Texels) -> Level {
    let (w, h) = level.size();
    let (width, height) = ((w / 2).max(1), (h / 2).max(1));
    let mut rgb = vec![[0.0; 3]; width * height];
    rgb.par_chunks_mut(width).enumerate().for_each(|(row, out)| {
        let y = (row * 2) as isize;
        for (col, px) in out.iter_mut().enumerate() {
            let x = (col * 2) as isize;
            let q = [level.texel(x, y), level.texel(x + 1, y), level.texel(x, y + 1)];
            let r = level.texel(x + 1, y + 1);
            *px = std::array::from_fn(|k| (q[0][k] + q[1][k] + q[2][k] + r[k]) * 0.25);
        }
    });
    Level { width, height, rgb }
}

/// Levels no smaller than this side are built.
const SMALLEST: usize = 16;

impl Pyramid {
    /// The pyramid of `photo` (its alpha ignored), values in [0, 1].
    pub fn new(photo: &RgbaImage) -> Pyramid {
        let photo = photo.clone();
        let big = |l: &dyn Texels| l.size().0.min(l.size().1) >= 2 * SMALLEST;
        let mut halvings: Vec<Level> = Vec::new();
        if big(&photo) {
            halvings.push(halved(&photo));
        }
        while let Some(last) = halvings.last().filter(|l| big(*l)) {
            let next = halved(last);
            halvings.push(next);
        }
        Pyramid { photo, halvings }
    }

    /// The photo's width and height.
    pub fn size(&self) -> (usize, usize) {
        Texels::size(&self.photo)
    }

    /// Level `k`: the photo, then its halvings.
    fn level(&self, k: usize) -> &dyn Texels {
        match k.checked_sub(1) {
            Some(i) => &self.halvings[i],
            None => &self.photo,
        }
    }

    /// `region` resampled to `n`×`n` pixels, row by row, RGB interleaved in [0, 1]; where it
    /// reaches past the photo, `outside` (`None`: the photo's edge repeated).
    pub fn sample(&self, region: &Region, n: usize, outside: Option<[f32; 3]>) -> Vec<f32> {
        // The level whose pixel is at most the output's and more than half of it.
        let scale = region.scale(n).max(1e-6);
        let level = (scale.log2().floor().max(0.0) as usize).min(self.halvings.len());
        let l = self.level(level);
        let shrink = (1usize << level) as f32;
        let (w, h) = self.size();
        let mut out = Vec::with_capacity(n * n * 3);
        for y in 0..n {
            for x in 0..n {
                let p = region.to_photo(x as f32 + 0.5, y as f32 + 0.5, n);
                let past = p.x < -0.5 || p.y < -0.5 || p.x > w as f32 - 0.5 || p.y > h as f32 - 0.5;
                let rgb = match outside {
                    Some(fill) if past => fill,
                    _ => bilinear(l, (p + Vec2::splat(0.5)) / shrink - Vec2::splat(0.5)),
                };
                out.extend_from_slice(&rgb);
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_region_maps_its_corners_and_centre_to_the_photo() {
        let r = Region { centre: Vec2::new(50.0, 40.0), side: 20.0, angle: 0.0 };
        assert_eq!(r.to_photo(96.0, 96.0, 192), Vec2::new(50.0, 40.0));
        assert_eq!(r.to_photo(0.0, 0.0, 192), Vec2::new(40.0, 30.0));
        // Rolled a quarter turn: its x axis points down the photo.
        let q = Region { angle: std::f32::consts::FRAC_PI_2, ..r };
        let p = q.to_photo(192.0, 96.0, 192);
        assert!((p - Vec2::new(50.0, 50.0)).length() < 1e-4, "{p}");
    }

    #[test]
    fn sampling_the_whole_photo_at_its_size_returns_it() {
        let photo =
            RgbaImage::from_fn(8, 8, |x, y| image::Rgba([x as u8 * 30, y as u8 * 30, 7, 255]));
        let whole = Region { centre: Vec2::splat(3.5), side: 8.0, angle: 0.0 };
        let s = Pyramid::new(&photo).sample(&whole, 8, None);
        for (i, p) in photo.pixels().enumerate() {
            for k in 0..3 {
                assert!((s[i * 3 + k] * 255.0 - f32::from(p[k])).abs() < 1e-3, "pixel {i}");
            }
        }
    }

    #[test]
    fn a_shrunk_photo_is_averaged_not_aliased() {
        // A one-pixel checkerboard shrunk 8× reads mid-grey, not black or white.
        let photo = RgbaImage::from_fn(256, 256, |x, y| {
            let v = if (x + y) % 2 == 0 { 255 } else { 0 };
            image::Rgba([v, v, v, 255])
        });
        let whole = Region { centre: Vec2::splat(127.5), side: 256.0, angle: 0.0 };
        let s = Pyramid::new(&photo).sample(&whole, 32, None);
        assert!(s.iter().all(|v| (v - 0.5).abs() < 0.01), "{:?}", &s[..6]);
        // Past the photo: the fill.
        let past = Region { centre: Vec2::new(-300.0, 0.0), ..whole };
        let s = Pyramid::new(&photo).sample(&past, 4, Some([0.0, 0.0, 0.0]));
        assert!(s.iter().all(|&v| v == 0.0));
    }
}
