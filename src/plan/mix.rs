//! Mixed expressions (docs/design.md "Mixed expressions"): one target, one plan per expression,
//! drawn together at an intensity φ_e each.
//!
//! - Shape: S = S(0) + Σ_e φ_e·(S_e(1) − S(0)). The two-step lines add in parameter space and S
//!   is affine in each φ_e, so a renderer needs S(0) and one displacement per part.
//! - Texture: out = b · Π_e [1 + φ_e·(R′_e − 1)], each R′_e from its own sample
//!   ([`crate::render`] bakes one per part).
//! - The mesh that is drawn is the first part's (the parts share the target's vertices; their
//!   triangles differ only where a sample's fold made a plan flip an edge). The mouth interior is
//!   the first part's triangles, filled by the *dominant* part (the largest φ_e) at each frame,
//!   with the rule of one expression at its φ.
//!
//! A mix of one part is exactly that plan's synthesis; all φ_e = 0 is the photo.

use glam::Vec2;

use super::SynthesisPlan;

/// The most parts of a mix: the six basic expressions and contempt.
pub const MAX_PARTS: usize = 7;
/// A mixed shape that would fold the mesh is scaled back to this share of where it first folds,
/// as one expression's S(1) is (`FOLD_BACKOFF` of the plan builder).
const MIX_BACKOFF: f32 = 0.95;

/// Why plans cannot be drawn as one mix.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MixError {
    /// No part.
    #[error("a mix needs at least one expression")]
    Empty,
    /// More parts than a renderer draws.
    #[error("a mix takes at most {MAX_PARTS} expressions, not {0}")]
    TooMany(usize),
    /// A part is of another target.
    #[error("part {0} of the mix is a plan of another image or face than the first")]
    NotOneTarget(usize),
    /// The weights do not match the parts, or one is not a number in [0, 1].
    #[error(
        "a mix of {parts} expressions got the intensities {weights:?}; each is a number in [0, 1]"
    )]
    Weights {
        /// Parts of the mix.
        parts: usize,
        /// What was given.
        weights: Vec<f32>,
    },
}

/// The plans of one target drawn together; see the module docs.
#[derive(Clone, Debug)]
pub struct Mix<'a> {
    parts: Vec<&'a SynthesisPlan>,
}

impl<'a> Mix<'a> {
    /// The mix of `parts`: 1 to [`MAX_PARTS`] plans of the same target image, with the same
    /// vertices at φ = 0 and in B.
    pub fn new(parts: impl IntoIterator<Item = &'a SynthesisPlan>) -> Result<Mix<'a>, MixError> {
        let parts: Vec<&SynthesisPlan> = parts.into_iter().collect();
        let first = *parts.first().ok_or(MixError::Empty)?;
        if parts.len() > MAX_PARTS {
            return Err(MixError::TooMany(parts.len()));
        }
        for (k, p) in parts.iter().enumerate().skip(1) {
            let same = p.size() == first.size()
                && p.pos0 == first.pos0
                && p.target_pos == first.target_pos
                && p.mesh.num_vertices() == first.mesh.num_vertices()
                && p.target.as_raw() == first.target.as_raw();
            if !same {
                return Err(MixError::NotOneTarget(k));
            }
        }
        Ok(Mix { parts })
    }

    /// One plan as a mix of one part.
    pub fn one(plan: &'a SynthesisPlan) -> Mix<'a> {
        Mix { parts: vec![plan] }
    }

    /// The parts, in order.
    pub fn parts(&self) -> &[&'a SynthesisPlan] {
        &self.parts
    }

    /// The first part: its mesh, S(0), B and mouth triangles are the mix's.
    pub fn first(&self) -> &'a SynthesisPlan {
        self.parts[0]
    }

    /// Checks intensities for this mix: one per part, each in [0, 1] ([`check_weights`]).
    pub fn check_weights(&self, weights: &[f32]) -> Result<(), MixError> {
        check_weights(self.parts.len(), weights)
    }

    /// Vertex positions at intensities `weights` (one per part; missing ones count 0):
    /// S(0) + Σ_e φ_e·(S_e(1) − S(0)), summed in part order as the vertex shader sums. For one
    /// part this is [`SynthesisPlan::positions`].
    pub fn positions(&self, weights: &[f32]) -> Vec<Vec2> {
        mixed_positions(&self.parts, weights)
    }

    /// The part whose intensity is largest ([`dominant_part`]): it fills the mouth interior.
    pub fn dominant(&self, weights: &[f32]) -> usize {
        dominant_part(&weights[..weights.len().min(self.parts.len())])
    }

    /// `weights` scaled back so that the mixed shape does not fold the first part's mesh: the
    /// share kept (1 when it does not fold, or for one part, whose S(1) is fold-free by
    /// construction). Two shapes that each keep the mesh unfolded can fold it together when
    /// their intensities sum past 1.
    pub fn unfolded(&self, weights: &mut [f32]) -> f32 {
        unfold(&self.parts, weights)
    }
}

impl<'a> From<&'a SynthesisPlan> for Mix<'a> {
    /// One plan as a mix of one part ([`Mix::one`]): every renderer takes either.
    fn from(plan: &'a SynthesisPlan) -> Mix<'a> {
        Mix::one(plan)
    }
}

impl<'a> From<&Mix<'a>> for Mix<'a> {
    fn from(mix: &Mix<'a>) -> Mix<'a> {
        mix.clone()
    }
}

/// The intensities of one frame, one per part of a mix: a single φ (`0.5`) for a plan, or a
/// slice, array or vector of them (`[0.6, 0.3]`). Every renderer's frame takes either.
pub trait Weights {
    /// The intensities, the first part's first.
    fn weights(&self) -> &[f32];
}

impl Weights for f32 {
    fn weights(&self) -> &[f32] {
        std::slice::from_ref(self)
    }
}

impl Weights for [f32] {
    fn weights(&self) -> &[f32] {
        self
    }
}

impl<const N: usize> Weights for [f32; N] {
    fn weights(&self) -> &[f32] {
        self
    }
}

impl Weights for Vec<f32> {
    fn weights(&self) -> &[f32] {
        self
    }
}

impl<T: Weights + ?Sized> Weights for &T {
    fn weights(&self) -> &[f32] {
        (**self).weights()
    }
}

/// Checks intensities for a mix of `parts` parts: one per part, each in [0, 1]; for a caller that
/// keeps the plans of a mix (as [`mixed_positions`]).
pub fn check_weights(parts: usize, weights: &[f32]) -> Result<(), MixError> {
    if weights.len() == parts && weights.iter().all(|w| (0.0..=1.0).contains(w)) {
        Ok(())
    } else {
        Err(MixError::Weights { parts, weights: weights.to_vec() })
    }
}

/// [`Mix::positions`] of `parts`, plans already checked to be one mix ([`Mix::new`]): for a
/// caller that keeps the plans of a mix and must not compare their images again every frame.
pub fn mixed_positions(parts: &[&SynthesisPlan], weights: &[f32]) -> Vec<Vec2> {
    let Some(first) = parts.first() else { return Vec::new() };
    (0..first.pos0.len())
        .map(|i| {
            let p0 = first.pos0[i];
            parts
                .iter()
                .zip(weights)
                .fold(p0, |p, (part, &w)| p + (part.pos1[i] - part.pos0[i]) * w)
        })
        .collect()
}

/// [`Mix::unfolded`] of `parts`, plans already checked to be one mix (as [`mixed_positions`]).
pub fn unfold(parts: &[&SynthesisPlan], weights: &mut [f32]) -> f32 {
    let [first, _, ..] = parts else { return 1.0 };
    let mixed = mixed_positions(parts, weights);
    let extent = first.mesh.fold_free_extent(&first.pos0, &mixed);
    if extent >= 1.0 {
        return 1.0;
    }
    let keep = extent * MIX_BACKOFF;
    weights.iter_mut().for_each(|w| *w *= keep);
    keep
}

/// The index of the largest of `weights` (the first of equals; 0 for none).
pub fn dominant_part(weights: &[f32]) -> usize {
    weights
        .iter()
        .enumerate()
        .fold((0, f32::MIN), |best, (k, &w)| if w > best.1 { (k, w) } else { best })
        .0
}
