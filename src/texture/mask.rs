//! The face mask m: 1 over the face and forehead, feathered to 0 towards the mesh's fixed ring,
//! from the per-vertex weight w that the mesh gives (1 on the face, 0 on the ring), so that the
//! ratio image changes the face and leaves the sample's hair, ears and background out.

/// Mask feather: outside the face's outline (jaw, forehead) the mask m falls from 1 to 0 over
/// this fraction of the way to the ring ([`mask_weight`]). A short fall keeps the ratio off the
/// sample's hair, ears and background, whose edges do not line up with the target's (a long one
/// printed the sample's hairline and ears faintly onto the target).
pub const DEFAULT_FEATHER: f32 = 0.35;

/// The skin gate's ramp, in sample luminance over the sample's skin luminance: R is the
/// sample's below 0.25 of its skin's luminance not at all, above 0.45 fully. A ratio image holds
/// where both sample images show skin; on hair, brows, pupils, nostrils and a dark background
/// (linear luminance a tenth to a fifth of skin's) it holds nowhere, and a hairline that moved
/// between A and A′ printed a bright arc across the target's forehead. Lips stay above 0.45.
pub const SKIN_GATE: (f32, f32) = (0.25, 0.45);

/// The skin gate h in [0, 1]: smoothstep over [`SKIN_GATE`] of min(Y(a), 2·Y(a′)) / skin, the
/// sample's luminance against its skin's; 1 when `skin` ≤ 0 (no gate). R = mix(1, R, m·h).
/// The expression's own darkening (wrinkles, shadows, a sample at half light) may take a′ to half
/// of a before the gate sees it; hair in either image is seen. As the smoothstep rises, h is
/// also min(gate(Y(a)), gate(2·Y(a′))), one factor per image: [`bake_skin_gate`] stores them.
#[inline]
pub fn skin_gate(ya: f32, ya2: f32, skin: f32) -> f32 {
    if skin <= 0.0 {
        return 1.0;
    }
    let y = ya.min(2.0 * ya2);
    let x = ((y / skin - SKIN_GATE.0) / (SKIN_GATE.1 - SKIN_GATE.0)).clamp(0.0, 1.0);
    x * x * (3.0 - 2.0 * x)
}

/// Bakes one image's factor of the skin gate into its alpha channel: the gate of its linear
/// luminance times `weight` (1 for A, 2 for A′), after a minimum over a square of `radius` pixels
/// around each pixel, against `skin`. The minimum widens the gate over the soft edge of the
/// sample's hair: a prefiltered hairline's half-dark rim passed a per-pixel gate and printed a thin
/// line at a turned face's temple. The renderers read h = min(α(a), α(a′)) at the pixel, one
/// bilinear read each, the reads they make anyway.
pub fn bake_skin_gate(image: &mut image::RgbaImage, skin: f32, weight: f32, radius: u32) {
    let (w, h) = (image.width() as usize, image.height() as usize);
    if w == 0 || h == 0 {
        return;
    }
    let codec = super::color::Codec::get();
    let luminance: Vec<f32> = image
        .pixels()
        .map(|p| {
            let c = [0, 1, 2].map(|k| codec.decode(p[k]));
            weight * super::color::luminance(c)
        })
        .collect();
    let r = radius as usize;
    // A separable minimum: along rows, then along columns.
    let mut rows = vec![0.0f32; w * h];
    for y in 0..h {
        let line = &luminance[y * w..(y + 1) * w];
        for x in 0..w {
            let (lo, hi) = (x.saturating_sub(r), (x + r + 1).min(w));
            rows[y * w + x] = line[lo..hi].iter().copied().fold(f32::MAX, f32::min);
        }
    }
    for (i, p) in image.pixels_mut().enumerate() {
        let (x, y) = (i % w, i / w);
        let (lo, hi) = (y.saturating_sub(r), (y + r + 1).min(h));
        let darkest = (lo..hi).map(|yy| rows[yy * w + x]).fold(f32::MAX, f32::min);
        p[3] = (skin_gate(darkest, f32::MAX, skin) * 255.0).round() as u8;
    }
}

/// The face mask m from the interpolated vertex weight w (1 on the face, 0 on the ring):
/// m = clamp(1 − (1 − w) / feather, 0, 1). Mirrors `fs_main` in face.wgsl; the CPU reference
/// renderer and the appearance model's frame weigh the face with it too.
#[inline]
pub fn mask_weight(w: f32, feather: f32) -> f32 {
    (1.0 - (1.0 - w) / feather).clamp(0.0, 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_skin_gate_passes_skin_and_wrinkles_and_stops_hair() {
        let skin = 0.4;
        // Skin, a wrinkle darkening it to 0.6, a sample at half light: the whole ratio.
        assert_eq!(skin_gate(0.4, 0.4, skin), 1.0);
        assert_eq!(skin_gate(0.4, 0.24, skin), 1.0);
        assert_eq!(skin_gate(0.4, 0.2, skin), 1.0);
        // Hair in A (a hairline that moved away in A′) or in A′ (one that moved in): none.
        assert_eq!(skin_gate(0.04, 0.4, skin), 0.0);
        assert_eq!(skin_gate(0.4, 0.04, skin), 0.0);
        // Between, smoothly: half way up the ramp, half the ratio.
        assert!((skin_gate(0.14, 0.4, skin) - 0.5).abs() < 1e-6);
        // No skin measured: no gate.
        assert_eq!(skin_gate(0.0, 0.0, 0.0), 1.0);
    }

    #[test]
    fn the_baked_gate_closes_over_the_hair_and_its_rim() {
        // Hair (code 20) in columns 0–9, skin (code 200) from 10 on.
        let mut img = image::RgbaImage::from_fn(24, 4, |x, _| {
            let c = if x < 10 { 20 } else { 200 };
            image::Rgba([c, c, c, 255])
        });
        let skin = super::super::color::decode(200);
        bake_skin_gate(&mut img, skin, 1.0, 2);
        let alpha: Vec<u8> = (0..24).map(|x| img.get_pixel(x, 1)[3]).collect();
        // Hair and the two skin columns within reach of it: closed; skin beyond: open.
        assert!(alpha[..12].iter().all(|&a| a == 0), "{alpha:?}");
        assert!(alpha[12..].iter().all(|&a| a == 255), "{alpha:?}");
        // The colour is untouched.
        assert_eq!(img.get_pixel(15, 1).0[..3], [200, 200, 200]);
    }
}
