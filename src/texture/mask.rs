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
/// of a before the gate sees it; hair in either image is seen. Mirrors `skin_gate` in face.wgsl.
#[inline]
pub fn skin_gate(ya: f32, ya2: f32, skin: f32) -> f32 {
    if skin <= 0.0 {
        return 1.0;
    }
    let y = ya.min(2.0 * ya2);
    let x = ((y / skin - SKIN_GATE.0) / (SKIN_GATE.1 - SKIN_GATE.0)).clamp(0.0, 1.0);
    x * x * (3.0 - 2.0 * x)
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
}
