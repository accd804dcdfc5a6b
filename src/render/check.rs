//! What a plan must be for either renderer to draw it: the GPU's ([`super::FaceDrawData`]) and
//! the CPU reference ([`super::cpu::CpuFace`]) run the same checks, so that a plan one of them
//! refuses the other refuses too, with the same message, and neither panics on what the public
//! API lets anybody build.

use image::RgbaImage;

use super::RenderError;
use crate::plan::mouth::MouthFill;
use crate::plan::{Mix, SynthesisPlan};

/// Checks a plan's per-vertex arrays for consistent lengths, its triangles' indices, and the
/// numbers that decide what is drawn for being finite.
pub(super) fn plan(plan: &SynthesisPlan) -> Result<(), RenderError> {
    let n = plan.mesh.mask.len();
    let lengths = [
        ("pos0", plan.pos0.len()),
        ("pos1", plan.pos1.len()),
        ("target_pos", plan.target_pos.len()),
        ("sample_neutral_pos", plan.sample_neutral_pos.len()),
        ("sample_expression_pos", plan.sample_expression_pos.len()),
    ];
    if let Some(&(what, got)) = lengths.iter().find(|(_, len)| *len != n) {
        return Err(RenderError::PlanMismatch { what, got, expected: n });
    }
    if let Some((t, tri)) =
        plan.mesh.triangles.iter().enumerate().find(|(_, tri)| tri.iter().any(|&i| i as usize >= n))
    {
        return Err(RenderError::BadTriangle { triangle: t, indices: *tri, num_vertices: n });
    }
    // The mask decides which fragment shader draws a pixel (`split.rs`).
    if let Some((vertex, &value)) = plan.mesh.mask.iter().enumerate().find(|(_, w)| !w.is_finite())
    {
        return Err(RenderError::NotFinite {
            what: format!("mask weight of vertex {vertex}"),
            value,
        });
    }
    if !plan.texture.feather.is_finite() {
        let value = plan.texture.feather;
        return Err(RenderError::NotFinite { what: "mask feather".into(), value });
    }
    Ok(())
}

/// Checks every image a mix is drawn from: B, and each part's G_σ*A, G_σ*A′ and mouth image,
/// non-empty and at most `max_side` pixels a side (the device's texture limit; `u32::MAX` for
/// the CPU, which has none).
pub(super) fn images(mix: &Mix<'_>, max_side: u32) -> Result<(), RenderError> {
    let mut images: Vec<(&'static str, &RgbaImage)> = vec![("target", &mix.first().target)];
    for p in mix.parts() {
        images.push(("sample neutral", &p.sample_neutral));
        images.push(("sample expression", &p.sample_expression));
        if let Some(MouthFill::Sample { image, .. }) = p.mouth.as_ref().map(|m| &m.fill) {
            images.push(("sample mouth", image));
        }
    }
    for (what, image) in images {
        let (width, height) = image.dimensions();
        if width == 0 || height == 0 {
            return Err(RenderError::EmptyImage { what, width, height });
        }
        if width > max_side || height > max_side {
            return Err(RenderError::TextureSize { what, width, height, max: max_side });
        }
    }
    Ok(())
}

/// Both checks for every part of `mix`.
pub(super) fn mix(mix: &Mix<'_>, max_side: u32) -> Result<(), RenderError> {
    for p in mix.parts() {
        plan(p)?;
    }
    images(mix, max_side)
}
