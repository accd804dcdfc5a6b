//! Subject parameters (shape and appearance) and the neutral iBUG-68 landmarks built from them.
//!
//! Shape is a vector of standard-normal deviates `z` (clipped to ±[`Z_CLIP`]) mapped linearly to
//! pixel measurements in the canonical frame ([`Geometry`]). Everything that the ratio images of
//! an expression should inherit from the face (expression geometry, wrinkle depth and placement)
//! is computed from [`Geometry`] alone; appearance (skin tone, lighting, iris, hair, marks) is
//! drawn independently, because the paper's sample selection compares shapes, not colours.

use glam::{Vec2, Vec3};
use rand::{RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::canonical::{CANONICAL_LEFT_EYE, CANONICAL_RIGHT_EYE};

/// Number of shape deviates per subject.
pub(crate) const NUM_Z: usize = 17;
/// Deviates are clipped here so that every face stays inside the frame (tested).
pub(crate) const Z_CLIP: f32 = 2.2;
/// The vertical symmetry axis of every neutral face: midway between the canonical eye centres.
pub(crate) const MID_X: f32 = 128.0;
/// Row of the canonical eye centres.
pub(crate) const EYE_Y: f32 = 112.0;

/// A counter-based generator for one subject: ChaCha8 keyed by the seed and the subject index,
/// so that subject `i` never depends on how many others were drawn (or in what order).
pub(crate) fn subject_rng(seed: u64, index: usize, stream: u64) -> ChaCha8Rng {
    let mut key = [0u8; 32];
    key[..8].copy_from_slice(&seed.to_le_bytes());
    key[8..16].copy_from_slice(&(index as u64).to_le_bytes());
    key[16..24].copy_from_slice(b"ffsynth1");
    key[24..32].copy_from_slice(&stream.to_le_bytes());
    ChaCha8Rng::from_seed(key)
}

/// Uniform in [0, 1) from the top 24 bits: exact in f32 and independent of `rand`'s float
/// sampling, which keeps the byte stream stable across `rand` versions.
pub(crate) fn uniform(rng: &mut ChaCha8Rng) -> f32 {
    (rng.next_u32() >> 8) as f32 / (1u32 << 24) as f32
}

/// Uniform in [lo, hi).
pub(crate) fn range(rng: &mut ChaCha8Rng, lo: f32, hi: f32) -> f32 {
    lo + (hi - lo) * uniform(rng)
}

/// Standard normal by Box–Muller.
pub(crate) fn normal(rng: &mut ChaCha8Rng) -> f32 {
    let u1 = uniform(rng).max(1e-7);
    let u2 = uniform(rng);
    (-2.0 * u1.ln()).sqrt() * (std::f32::consts::TAU * u2).cos()
}

/// sRGB-encoded 8-bit colour to linear light (exact transfer function).
pub(crate) fn srgb_to_linear(c: [u8; 3]) -> Vec3 {
    let f = |v: u8| {
        let v = v as f32 / 255.0;
        if v <= 0.04045 { v / 12.92 } else { ((v + 0.055) / 1.055).powf(2.4) }
    };
    Vec3::new(f(c[0]), f(c[1]), f(c[2]))
}

/// The measurements of one face in canonical-frame pixels (interocular distance 64 px).
///
/// Vertical distances are below (or above, for the brows) the eye line `y = 112`.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Geometry {
    /// The raw deviates, kept for tests and for smooth derived quantities.
    pub z: [f32; NUM_Z],
    /// Face width between jaw points 0 and 16.
    pub fw: f32,
    /// Chin (point 8) below the eye line.
    pub chin_d: f32,
    /// Superellipse exponent of the jaw: 2 is round, larger is squarer.
    pub jaw_n: f32,
    /// How much the jaw narrows towards the chin.
    pub jaw_taper: f32,
    /// Eye width, corner to corner.
    pub ew: f32,
    /// Eye opening, upper to lower lid.
    pub eh: f32,
    /// Slope of the eye axis (positive: outer corner higher).
    pub tilt: f32,
    /// Brow height above the eye line.
    pub bh: f32,
    /// Brow arch.
    pub arch: f32,
    /// Gap between the inner brow ends.
    pub brow_gap: f32,
    /// Brow length, inner to outer end.
    pub brow_len: f32,
    /// Nose tip (point 30) below the eye line.
    pub nl: f32,
    /// Nose width between points 31 and 35.
    pub nw: f32,
    /// Mouth width between the corners 48 and 54.
    pub mw: f32,
    /// Mouth line below the eye line.
    pub my: f32,
    /// Upper lip thickness.
    pub ul: f32,
    /// Lower lip thickness.
    pub ll: f32,
    /// Apparent age in [0, 1], a smooth (logistic) function of the shape: long, square faces with
    /// thin lips and small eyes read older. Drives wrinkle depth and count.
    pub age: f32,
}

impl Geometry {
    /// Maps deviates to measurements. Pure and smooth in `z`.
    pub fn from_z(z: [f32; NUM_Z]) -> Self {
        let c = |k: usize| z[k].clamp(-Z_CLIP, Z_CLIP);
        let fw = 145.0 + 6.5 * c(0);
        let ew = 27.0 + 1.4 * c(4);
        let nl = 40.0 + 2.6 * c(10);
        let age_lin = 0.7 * c(1) + 0.45 * c(2) - 0.5 * c(14) - 0.45 * c(15) - 0.35 * c(5)
            + 0.3 * c(16)
            + 0.25 * c(10);
        Self {
            z,
            fw,
            chin_d: 103.0 + 3.3 * c(1),
            jaw_n: 2.25 + 0.3 * c(2),
            jaw_taper: 0.2 + 0.04 * c(3),
            ew,
            eh: 10.0 + 0.9 * c(5),
            tilt: 0.05 * c(6),
            bh: 20.0 + 2.0 * c(7),
            arch: 3.2 + 0.9 * c(8),
            brow_gap: 17.0 + 1.8 * c(9),
            brow_len: 1.5 * ew + 0.12 * (fw - 145.0),
            nl,
            nw: 31.0 + 2.2 * c(11) + 0.1 * (fw - 145.0),
            mw: 52.0 + 3.6 * c(12) + 0.25 * (fw - 145.0),
            my: (67.0 + 2.2 * c(13)).max(nl + 16.0),
            ul: 5.5 + 0.8 * c(14),
            ll: 8.0 + 1.1 * c(15),
            age: 1.0 / (1.0 + (-0.9 * age_lin).exp()),
        }
    }

    /// Half face width.
    pub fn hw(&self) -> f32 {
        0.5 * self.fw
    }

    /// Row of the jaw's top ends (points 0 and 16), about the ear–cheek junction.
    pub fn jaw_top_y(&self) -> f32 {
        EYE_Y + 4.0
    }

    /// Row of the chin.
    pub fn chin_y(&self) -> f32 {
        EYE_Y + self.chin_d
    }
}

/// Appearance of one subject, drawn independently of the shape. Colours are linear light.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Appearance {
    /// Skin albedo.
    pub skin: Vec3,
    /// Lip albedo.
    pub lip: Vec3,
    /// Iris colour.
    pub iris: Vec3,
    /// Hair colour.
    pub hair: Vec3,
    /// Brow colour.
    pub brow: Vec3,
    /// Background, top and bottom of the frame.
    pub bg_top: Vec3,
    /// Background at the bottom.
    pub bg_bottom: Vec3,
    /// Clothing.
    pub shirt: Vec3,
    /// Unit light direction, towards the light (x right, y down, z towards the viewer).
    pub light: Vec3,
    /// Ambient share of the shading.
    pub ambient: f32,
    /// Hairline row at the midline.
    pub hairline_y: f32,
    /// Extra hair volume above the skull.
    pub hair_volume: f32,
    /// How far hair falls down the sides below the jaw's top (0: short).
    pub hair_length: f32,
    /// Brow thickness.
    pub brow_thick: f32,
    /// Cheek blush strength.
    pub blush: f32,
    /// Gaze offset of the irises as a fraction of the iris radius.
    pub gaze: Vec2,
    /// Seed of the per-subject skin and hair noise.
    pub noise_seed: u32,
}

/// A person-specific mark in the neutral face, canonical pixels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct MarkSpec {
    /// Centre in the neutral face.
    pub centre: Vec2,
    /// Radius.
    pub radius: f32,
    /// Albedo multiplier at the centre (per channel).
    pub tint: Vec3,
    /// True for moles, false for freckles.
    pub mole: bool,
}

/// Small per-person deviations of one expression from the shape-driven motion.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct ExprNoise {
    /// Overall gain of the motion (about 1).
    pub gain: f32,
    /// Per-point jitter in pixels at full intensity.
    pub jitter: [Vec2; 68],
}

/// Draws the shape deviates.
pub(crate) fn draw_z(rng: &mut ChaCha8Rng) -> [f32; NUM_Z] {
    let mut z = [0.0; NUM_Z];
    for v in &mut z {
        *v = normal(rng).clamp(-Z_CLIP, Z_CLIP);
    }
    z
}

/// Draws the appearance.
pub(crate) fn draw_appearance(rng: &mut ChaCha8Rng, geo: &Geometry) -> Appearance {
    // Skin: a continuum from light to dark (sRGB anchors), with a small hue jitter.
    let tone = uniform(rng);
    let anchors: [[f32; 3]; 4] =
        [[241.0, 206.0, 182.0], [214.0, 167.0, 132.0], [165.0, 112.0, 80.0], [98.0, 64.0, 46.0]];
    let t = tone * 3.0;
    let k = (t.floor() as usize).min(2);
    let f = t - k as f32;
    let mix = |a: [f32; 3], b: [f32; 3]| {
        [0, 1, 2].map(|i| (a[i] + (b[i] - a[i]) * f).clamp(0.0, 255.0) as u8)
    };
    let mut skin = srgb_to_linear(mix(anchors[k], anchors[k + 1]));
    skin *= Vec3::new(range(rng, 0.95, 1.05), range(rng, 0.95, 1.03), range(rng, 0.92, 1.04));

    let lip =
        skin * Vec3::new(range(rng, 0.85, 1.0), range(rng, 0.45, 0.58), range(rng, 0.5, 0.62));

    let irises: [[u8; 3]; 6] =
        [[92, 56, 30], [60, 38, 22], [70, 110, 150], [86, 110, 70], [120, 90, 50], [110, 120, 125]];
    let iris = srgb_to_linear(irises[(uniform(rng) * 6.0) as usize % 6])
        * Vec3::splat(range(rng, 0.85, 1.15));

    let hairs: [[u8; 3]; 6] =
        [[22, 18, 16], [55, 38, 26], [96, 66, 40], [170, 130, 80], [120, 50, 25], [150, 148, 145]];
    // Dark skin goes with dark hair more often; grey is left to the older-looking shapes.
    let mut h = (uniform(rng) * 5.0) as usize % 5;
    if tone > 0.6 && h >= 3 {
        h = 0;
    }
    if geo.age > 0.8 && uniform(rng) < 0.5 {
        h = 5;
    }
    let hair = srgb_to_linear(hairs[h]) * Vec3::splat(range(rng, 0.85, 1.15));
    let brow = if h == 3 || h == 5 { hair * 0.55 } else { hair * 0.8 };

    let bg_hue = Vec3::new(range(rng, 0.6, 1.0), range(rng, 0.6, 1.0), range(rng, 0.6, 1.0));
    let bg_level = range(rng, 0.12, 0.45);
    let bg_top = bg_hue * bg_level;
    let bg_bottom = bg_top * range(rng, 0.45, 0.8);
    let shirt = Vec3::new(range(rng, 0.02, 0.5), range(rng, 0.02, 0.5), range(rng, 0.02, 0.5));

    let lx = range(rng, -0.55, 0.55);
    let ly = range(rng, -0.75, -0.25);
    let light = Vec3::new(lx, ly, 1.0).normalize_or_zero();

    let brow_y = EYE_Y - geo.bh;
    Appearance {
        skin,
        lip,
        iris,
        hair,
        brow,
        bg_top,
        bg_bottom,
        shirt,
        light,
        ambient: range(rng, 0.3, 0.45),
        hairline_y: brow_y - range(rng, 42.0, 54.0),
        hair_volume: range(rng, 2.0, 10.0),
        hair_length: if uniform(rng) < 0.35 {
            range(rng, 40.0, 110.0)
        } else {
            range(rng, 0.0, 12.0)
        },
        brow_thick: range(rng, 3.2, 4.6),
        blush: range(rng, 0.0, 0.25),
        gaze: Vec2::new(range(rng, -0.15, 0.15), range(rng, -0.1, 0.1)),
        noise_seed: rng.next_u32(),
    }
}

/// The 68 neutral landmarks, iBUG order, symmetric about `x = 128`, with the eye centres (means of
/// 36–41 and 42–47) on [`CANONICAL_LEFT_EYE`] and [`CANONICAL_RIGHT_EYE`].
pub(crate) fn neutral_landmarks(g: &Geometry) -> [Vec2; 68] {
    let mut p = [Vec2::ZERO; 68];
    let cx = MID_X;
    let mirror = |v: Vec2| Vec2::new(2.0 * cx - v.x, v.y);

    // Jaw 0–16: a tapered superellipse quadrant from the ear (0) to the chin (8), mirrored.
    let hw = g.hw();
    let y0 = g.jaw_top_y();
    let chin = g.chin_y();
    let e = 2.0 / g.jaw_n;
    for i in 0..=8 {
        let th = i as f32 / 8.0 * std::f32::consts::FRAC_PI_2;
        let (s, c) = th.sin_cos();
        let (s, c) = (s.clamp(0.0, 1.0), c.clamp(0.0, 1.0));
        let x = hw * c.powf(e) * (1.0 - g.jaw_taper * s * s);
        let y = y0 + (chin - y0) * s.powf(e);
        p[i] = Vec2::new(cx - x, y);
        p[16 - i] = Vec2::new(cx + x, y);
    }
    p[8].x = cx;

    // Brows 17–21, outer (17) to inner (21), arch peaking 40 % of the way from the outer end.
    let inner_x = cx - 0.5 * g.brow_gap;
    let outer_x = inner_x - g.brow_len;
    let base_y = EYE_Y - g.bh + 0.5 * g.arch;
    for k in 0..5 {
        let t = k as f32 / 4.0;
        let bump = (1.0 - ((t - 0.4) / 0.6).powi(2)).max(0.0);
        let droop = 1.5 * (1.0 - t) * (1.0 - t);
        let q = Vec2::new(outer_x + (inner_x - outer_x) * t, base_y - g.arch * bump + droop);
        p[17 + k] = q;
        p[26 - k] = mirror(q);
    }

    // Nose bridge 27–30 top to tip, lower nose 31–35.
    let top = Vec2::new(cx, EYE_Y - 5.0);
    let tip = Vec2::new(cx, EYE_Y + g.nl);
    for k in 0..4 {
        p[27 + k] = top.lerp(tip, k as f32 / 3.0);
    }
    let hn = 0.5 * g.nw;
    p[31] = Vec2::new(cx - hn, tip.y + 2.5);
    p[32] = Vec2::new(cx - 0.45 * hn, tip.y + 4.8);
    p[33] = Vec2::new(cx, tip.y + 5.5);
    p[34] = mirror(p[32]);
    p[35] = mirror(p[31]);

    // Eyes: 36 outer corner, 37–38 upper lid, 39 inner corner, 40–41 lower lid (clockwise in
    // image coordinates); the right eye is the mirror image (42 inner corner … 45 outer corner).
    let c = CANONICAL_LEFT_EYE;
    let he = 0.5 * g.ew;
    let mut eye = [
        c + Vec2::new(-he, -g.tilt * he),
        c + Vec2::new(-0.36 * he, -0.56 * g.eh),
        c + Vec2::new(0.3 * he, -0.56 * g.eh),
        c + Vec2::new(he, g.tilt * he),
        c + Vec2::new(0.32 * he, 0.44 * g.eh),
        c + Vec2::new(-0.36 * he, 0.44 * g.eh),
    ];
    let mean = eye.iter().copied().sum::<Vec2>() / 6.0;
    for q in &mut eye {
        *q += c - mean;
    }
    p[36..42].copy_from_slice(&eye);
    let right = CANONICAL_RIGHT_EYE;
    // Mirror about the midline keeps the right eye's centre on its canonical pixel.
    debug_assert!((mirror(c) - right).length() < 1e-4);
    for (k, &src) in [39usize, 38, 37, 36, 41, 40].iter().enumerate() {
        p[42 + k] = mirror(p[src]);
    }

    // Outer lips 48–59 (48 left corner, 49–53 upper, 54 right corner, 55–59 lower back to the
    // left), inner lips 60–67 (60 left inner corner, 61–63 upper, 64, 65–67 lower). The mouth is
    // closed at rest: 61–63 coincide with 67–65.
    let my = EYE_Y + g.my;
    let hm = 0.5 * g.mw;
    let v = |x: f32, y: f32| Vec2::new(cx + x, y);
    p[48] = v(-hm, my);
    p[49] = v(-0.62 * hm, my - 0.78 * g.ul);
    p[50] = v(-0.28 * hm, my - g.ul - 0.6);
    p[51] = v(0.0, my - g.ul + 0.8);
    p[52] = mirror(p[50]);
    p[53] = mirror(p[49]);
    p[54] = mirror(p[48]);
    p[55] = v(0.6 * hm, my + 0.72 * g.ll);
    p[56] = v(0.28 * hm, my + 0.97 * g.ll);
    p[57] = v(0.0, my + g.ll);
    p[58] = mirror(p[56]);
    p[59] = mirror(p[55]);
    let bow = 0.5;
    p[60] = v(-hm + 2.5, my);
    p[61] = v(-0.45 * hm, my + bow * 0.8);
    p[62] = v(0.0, my + bow);
    p[63] = mirror(p[61]);
    p[64] = mirror(p[60]);
    p[65] = p[63];
    p[66] = p[62];
    p[67] = p[61];
    p
}

/// Places the person-specific marks on face skin (cheeks, forehead, chin), never on eyes, brows,
/// nose or lips: 1–4 moles (the first one large enough to see at 256²) and, for about a third of
/// the subjects, 25–60 freckles over the nose and upper cheeks. Sorted by `y` for fast lookup.
pub(crate) fn draw_marks(rng: &mut ChaCha8Rng, p: &[Vec2; 68], look: &Appearance) -> Vec<MarkSpec> {
    let mut marks = Vec::new();
    // Skin regions as axis-aligned boxes in the neutral face.
    let left_cheek =
        (Vec2::new(p[36].x + 3.0, p[41].y + 10.0), Vec2::new(p[31].x - 6.0, p[48].y - 4.0));
    let right_cheek =
        (Vec2::new(p[35].x + 6.0, p[46].y + 10.0), Vec2::new(p[45].x - 3.0, p[54].y - 4.0));
    let forehead = (
        Vec2::new(p[19].x, look.hairline_y + 14.0),
        Vec2::new(p[24].x, p[19].y.min(p[24].y) - 8.0),
    );
    let chin = (Vec2::new(p[48].x + 5.0, p[57].y + 6.0), Vec2::new(p[54].x - 5.0, p[8].y - 7.0));
    let regions = [left_cheek, right_cheek, forehead, chin];
    let n_moles = 1 + (uniform(rng) * 4.0) as usize % 4;
    for k in 0..n_moles {
        let (lo, hi) = regions[(uniform(rng) * 4.0) as usize % 4];
        let centre = Vec2::new(range(rng, lo.x, hi.x.max(lo.x)), range(rng, lo.y, hi.y.max(lo.y)));
        let radius = if k == 0 { range(rng, 1.7, 2.5) } else { range(rng, 0.9, 1.8) };
        let dark = range(rng, 0.25, 0.45);
        marks.push(MarkSpec {
            centre,
            radius,
            tint: Vec3::new(dark * 1.1, dark * 0.85, dark * 0.8),
            mole: true,
        });
    }
    if uniform(rng) < 0.33 {
        let n = 25 + (uniform(rng) * 36.0) as usize;
        // Freckles cluster over the nose bridge and upper cheeks: around the line 40–47.
        let a = p[41] + Vec2::new(-4.0, 10.0);
        let b = p[46] + Vec2::new(4.0, 10.0);
        for _ in 0..n {
            let t = uniform(rng);
            let centre = a.lerp(b, t) + Vec2::new(normal(rng) * 3.0, normal(rng) * 5.0 + 2.0);
            // Keep them off the nose's lower half and the eyes.
            let near_eye = (centre - crate::canonical::CANONICAL_LEFT_EYE).length() < 0.6 * 27.0
                || (centre - crate::canonical::CANONICAL_RIGHT_EYE).length() < 0.6 * 27.0;
            if near_eye || centre.y > p[30].y - 6.0 {
                continue;
            }
            let dark = range(rng, 0.7, 0.85);
            marks.push(MarkSpec {
                centre,
                radius: range(rng, 0.6, 1.2),
                tint: Vec3::new(dark, dark * 0.88, dark * 0.8),
                mole: false,
            });
        }
    }
    marks.sort_by(|a, b| a.centre.y.total_cmp(&b.centre.y));
    marks
}

/// Draws the per-person expression noise: a gain near 1 and a small jitter (0.25 px s.d.) that
/// keeps a closed mouth closed (the inner lips share their jitter).
pub(crate) fn draw_expr_noise(rng: &mut ChaCha8Rng) -> ExprNoise {
    let gain = 1.0 + 0.06 * normal(rng);
    let mut jitter = [Vec2::ZERO; 68];
    for j in &mut jitter {
        *j = Vec2::new(normal(rng), normal(rng)) * 0.25;
    }
    jitter[65] = jitter[63];
    jitter[66] = jitter[62];
    jitter[67] = jitter[61];
    ExprNoise { gain, jitter }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rng_streams_depend_on_seed_index_and_stream() {
        let a = uniform(&mut subject_rng(1, 2, 0));
        assert_eq!(a, uniform(&mut subject_rng(1, 2, 0)));
        assert_ne!(a, uniform(&mut subject_rng(1, 3, 0)));
        assert_ne!(a, uniform(&mut subject_rng(2, 2, 0)));
        assert_ne!(a, uniform(&mut subject_rng(1, 2, 1)));
    }

    #[test]
    fn srgb_decoding_matches_known_values() {
        let v = srgb_to_linear([0, 128, 255]);
        assert_eq!(v.x, 0.0);
        assert!((v.y - 0.21586).abs() < 1e-4, "{}", v.y);
        assert!((v.z - 1.0).abs() < 1e-6);
    }

    #[test]
    fn extreme_geometry_stays_ordered() {
        for sign in [-1.0, 1.0] {
            let g = Geometry::from_z([sign * Z_CLIP; NUM_Z]);
            let p = neutral_landmarks(&g);
            // Nose bottom above the upper lip, upper lip above the mouth line.
            assert!(p[33].y < p[51].y - 2.0, "{:?} {:?}", p[33], p[51]);
            assert!(p[50].y < p[62].y);
            // Brows above the eyes, eyes above the nose tip.
            assert!(p[19].y < p[37].y - 5.0);
            assert!(p[41].y < p[30].y);
            assert!((0.0..=1.0).contains(&g.age));
        }
    }
}
