//! A synthetic [`SynthesisPlan`] of any size for tests and benchmarks, built by hand (no dataset,
//! no landmarks): a 5×5 vertex grid over the whole image, so every pixel is covered, with varied
//! mask weights, S(1) ≠ S(0), samples of a different size with their own vertex positions, and
//! textures with gradients and sharp features.
//!
//! Test scaffolding, not the library's API: the library's unit tests include this file as
//! `crate::test_plan` (where `facefuse` names the crate itself), the integration tests and the
//! benchmark by path.

use glam::Vec2;
use image::{Rgba, RgbaImage};

use facefuse::mesh::FaceMesh;
use facefuse::plan::{SynthesisPlan, TextureOptions};

/// Vertices per side of the grid.
const GRID: usize = 5;

/// Mask weights of the 3×3 inner vertices: some above 1 − the default feather (0.65), some below
/// it, so m takes values inside (0, 1) as well as 0 and 1.
const INNER_MASK: [f32; 9] = [1.0, 0.4, 0.9, 0.6, 1.0, 0.2, 0.75, 0.3, 1.0];

/// Grid vertices over a `width`×`height` image, edge vertices on the image border (pixel-centre
/// convention: the image covers [−0.5, size − 0.5]), inner vertices moved by `offset(i, j)` times
/// the cell size.
fn grid(width: u32, height: u32, offset: impl Fn(usize, usize) -> Vec2) -> Vec<Vec2> {
    let cell = Vec2::new(width as f32, height as f32) / (GRID - 1) as f32;
    let mut v = Vec::with_capacity(GRID * GRID);
    for j in 0..GRID {
        for i in 0..GRID {
            let inner = i > 0 && j > 0 && i < GRID - 1 && j < GRID - 1;
            let d = if inner { offset(i, j) } else { Vec2::ZERO };
            v.push(Vec2::new(i as f32, j as f32) * cell - Vec2::splat(0.5) + d * cell);
        }
    }
    v
}

/// A small deterministic hash in [0, 1).
fn hash(x: u32, y: u32, seed: u32) -> f32 {
    let mut h =
        x.wrapping_mul(0x9E37_79B1) ^ y.wrapping_mul(0x85EB_CA77) ^ seed.wrapping_mul(0xC2B2_AE3D);
    h ^= h >> 15;
    h = h.wrapping_mul(0x2C1B_3C6D);
    h ^= h >> 12;
    (h & 0xFFFF) as f32 / 65536.0
}

/// The target B: colour gradients, a checkerboard of 16-pixel blocks, a one-pixel cross, per-pixel
/// noise in blue (so that any shift or skew of rows shows), alpha with a gradient band.
fn target_image(width: u32, height: u32) -> RgbaImage {
    RgbaImage::from_fn(width, height, |x, y| {
        let checker = ((x / 16 + y / 16) % 2) as f32;
        let r = 20.0 + 215.0 * x as f32 / width as f32;
        let g = if x == width / 3 || y == height / 2 {
            250.0
        } else {
            30.0 + 150.0 * y as f32 / height as f32 + 40.0 * checker
        };
        let b = 60.0 + 120.0 * hash(x, y, 1);
        let a = if y < height / 8 { 255.0 * x as f32 / width as f32 } else { 255.0 };
        Rgba([r as u8, g as u8, b as u8, a as u8])
    })
}

/// A sample image: smooth shading; the expression adds dark wrinkle stripes (ratios below the
/// lower clamp at their core), a bright highlight (above the upper clamp) and near-black pupils
/// where ε matters.
fn sample_image(width: u32, height: u32, expression: bool) -> RgbaImage {
    RgbaImage::from_fn(width, height, |x, y| {
        let (u, v) = (x as f32 / width as f32, y as f32 / height as f32);
        let mut c = [0.55 + 0.3 * u, 0.45 + 0.2 * v, 0.35 + 0.25 * (u * v)];
        if (0.45..0.55).contains(&v) && (0.2..0.3).contains(&u) {
            c = [0.02, 0.02, 0.03]; // pupil in both
        }
        if expression {
            let stripe = ((u * 40.0).sin() * 0.5 + 0.5).powi(8);
            if (0.6..0.85).contains(&v) {
                c = c.map(|k| k * (1.0 - 0.97 * stripe));
            }
            let d = Vec2::new(u - 0.7, v - 0.3).length();
            if d < 0.08 {
                c = c.map(|k| (k + (1.0 - d / 0.08) * 0.9).min(1.0));
            }
            if (0.45..0.55).contains(&v) && (0.2..0.3).contains(&u) && x % 3 == 0 {
                c = [0.0, 0.01, 0.0];
            }
        }
        let [r, g, b] = c.map(|k| (k * 255.0).round().clamp(0.0, 255.0) as u8);
        Rgba([r, g, b, 255])
    })
}

/// A plan at `width`×`height` (the samples are about 0.8 of that, so uv conversion and scaling are
/// exercised). `pos0` equals `target_pos`: at φ = 0 the output is B.
pub fn test_plan(width: u32, height: u32) -> SynthesisPlan {
    let (sw, sh) = ((width * 4 / 5).max(2) + 3, (height * 5 / 6).max(2) + 1);
    let target_pos = grid(width, height, |_, _| Vec2::ZERO);
    // Inner vertices move by up to a quarter cell: no triangle folds.
    let pos1 = grid(width, height, |i, j| {
        Vec2::new(0.22 * ((i + 2 * j) as f32).sin(), 0.2 * ((3 * i + j) as f32).cos())
    });
    let sample_neutral_pos =
        grid(sw, sh, |i, j| Vec2::new(0.1 * (i as f32 - 2.0), 0.08 * (j as f32 - 2.0)));
    let sample_expression_pos = grid(sw, sh, |i, j| {
        Vec2::new(0.1 * (i as f32 - 2.0) + 0.12 * (j as f32).sin(), 0.08 * (j as f32 - 2.0) - 0.1)
    });
    let mut mask = vec![0.0; GRID * GRID];
    for j in 1..GRID - 1 {
        for i in 1..GRID - 1 {
            mask[j * GRID + i] = INNER_MASK[(j - 1) * 3 + (i - 1)];
        }
    }
    let mut triangles = Vec::new();
    for j in 0..GRID - 1 {
        for i in 0..GRID - 1 {
            let k = (j * GRID + i) as u32;
            let (right, down) = (k + 1, k + GRID as u32);
            // Alternate the diagonal so both windings of the split appear.
            if (i + j) % 2 == 0 {
                triangles.push([k, down, right]);
                triangles.push([right, down, down + 1]);
            } else {
                triangles.push([k, down + 1, right]);
                triangles.push([k, down, down + 1]);
            }
        }
    }
    SynthesisPlan {
        mesh: FaceMesh {
            constraints: Vec::new(),
            num_landmarks: 0,
            vertices: target_pos.clone(),
            mask,
            triangles,
        },
        pos0: target_pos.clone(),
        pos1,
        target_pos,
        sample_neutral_pos,
        sample_expression_pos,
        target: target_image(width, height),
        sample_neutral: sample_image(sw, sh, false),
        sample_expression: sample_image(sw, sh, true),
        texture: TextureOptions::default(),
        mouth: None,
    }
}
