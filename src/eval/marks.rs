//! Identity: the contrast of each of the subject's marks (moles, freckles) against the skin around
//! it, in an output and in the ground truth. In the output a mark is looked for at its neutral
//! position carried by the plan's own warp ([`carry`]), so that a shape error does not count as
//! a lost mark; in the truth at its true position.

use glam::Vec2;
use image::RgbaImage;

use super::{MIN_MARK_CONTRAST, metrics};
use crate::generator::Mark;
use crate::plan::SynthesisPlan;

/// How far around a mark [`metrics::mark_contrast`] reads, pixels (its ring's outer radius
/// r + 4, one more for the rounding of the centre, and a pixel of margin).
pub(super) fn reach(radius: f32) -> f32 {
    radius + 4.0 + 2.0
}

/// Where the plan's warp takes a point of the target's neutral image at intensity φ.
pub(super) fn carry(plan: &SynthesisPlan, p: Vec2, phi: f32) -> Option<Vec2> {
    let pos = plan.positions(phi);
    for tri in &plan.mesh.triangles {
        let [a, b, c] = tri.map(|i| plan.target_pos[i as usize]);
        let area2 = (b - a).perp_dot(c - a);
        if area2.abs() < 1e-9 {
            continue;
        }
        let l1 = (p - a).perp_dot(c - a) / area2;
        let l2 = (b - a).perp_dot(p - a) / area2;
        let l0 = 1.0 - l1 - l2;
        if l0 >= -1e-5 && l1 >= -1e-5 && l2 >= -1e-5 {
            let [a, b, c] = tri.map(|i| pos[i as usize]);
            return Some(a * l0 + b * l1 + c * l2);
        }
    }
    None
}

/// Mean mark contrast in `out` (marks carried by `plan`) and in `truth` (true positions), over
/// the marks visible in the truth, and their number.
pub(super) fn identity(
    marks: Option<&(Vec<Mark>, Vec<Mark>)>,
    size: u32,
    phi: f32,
    out: &RgbaImage,
    truth: &RgbaImage,
    plan: &SynthesisPlan,
) -> (Option<f64>, Option<f64>, usize) {
    let Some((neutral, moved)) = marks else { return (None, None, 0) };
    let (mut so, mut st, mut n) = (0.0, 0.0, 0usize);
    for (m0, m1) in neutral.iter().zip(moved) {
        let (c1, r1) = metrics::mark_in_image(m1, size);
        let Some(ct) = metrics::mark_contrast(truth, c1, r1) else { continue };
        if ct < MIN_MARK_CONTRAST {
            continue;
        }
        let (c0, r0) = metrics::mark_in_image(m0, size);
        let Some(at) = carry(plan, c0, phi) else { continue };
        let Some(co) = metrics::mark_contrast(out, at, r0) else { continue };
        so += co;
        st += ct;
        n += 1;
    }
    if n == 0 { (None, None, 0) } else { (Some(so / n as f64), Some(st / n as f64), n) }
}
