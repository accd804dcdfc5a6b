//! The viewer's mix mode: one face in several expressions at once, a slider each
//! (docs/design.md "Mixed expressions").
//!
//! The mix takes the plans the demo builds (the face in each of the model's expressions, contempt
//! too where it has it, on the worker threads, as for the demo's cells) and draws them as one [`Mix`]: uploaded once when
//! the set of plans changes, so that moving a slider or φ writes the uniforms only. The frame's
//! intensities are slider × φ, so φ's slider and playback run the whole mix from the photo to
//! it; a mix whose shapes would fold the face together is scaled back ([`Mix::unfolded`]).

use std::sync::Arc;

use super::gpu;
use super::keys::PlanKey;
use super::slots::Built;
use crate::expression::Expression;
use crate::plan::mix::unfold;
use crate::plan::{Mix, SynthesisPlan};
use crate::render::WindowGpu;

/// Sliders of the mix mode, one per expression of [`Expression::EVERY`] (contempt's only where
/// the model has it).
pub const NUM_SLIDERS: usize = Expression::EVERY.len();

/// The mix face on the GPU: which demo cells it was uploaded from.
#[derive(Debug, Default)]
pub struct MixFace {
    /// The cells (index in [`Expression::EVERY`]) and plans of the uploaded mix, in part order.
    cells: Vec<usize>,
    keys: Vec<PlanKey>,
    plans: Vec<Arc<SynthesisPlan>>,
}

impl MixFace {
    /// Uploads the mix of `cells` (the demo cells that show a plan) where it differs from the
    /// one uploaded; the error says why it could not be.
    pub fn follow<'a>(
        &mut self,
        gpu: &WindowGpu,
        cells: impl Iterator<Item = (usize, &'a Built)>,
    ) -> Result<(), String> {
        let (cells, built): (Vec<usize>, Vec<&Built>) = cells.unzip();
        let keys: Vec<PlanKey> = built.iter().map(|b| b.key.clone()).collect();
        if keys == self.keys || keys.is_empty() {
            return Ok(());
        }
        let plans: Vec<Arc<SynthesisPlan>> = built.iter().map(|b| b.plan.clone()).collect();
        let mix = Mix::new(plans.iter().map(Arc::as_ref)).map_err(|e| e.to_string())?;
        gpu::upload_mix(gpu, &mix).map_err(|e| e.to_string())?;
        *self = MixFace { cells, keys, plans };
        Ok(())
    }

    /// Frees the face (the mix mode switched off).
    pub fn release(&mut self, gpu: &WindowGpu) {
        if !self.keys.is_empty() {
            gpu::release_mix(gpu);
        }
        *self = MixFace::default();
    }

    /// The uploaded parts: their cells (index in [`Expression::EVERY`]) and plans.
    pub fn parts(&self) -> (&[usize], &[Arc<SynthesisPlan>]) {
        (&self.cells, &self.plans)
    }

    /// The size of the face, once uploaded.
    pub fn size(&self) -> Option<(u32, u32)> {
        self.plans.first().map(|p| p.size())
    }

    /// The intensities of the uploaded parts for `sliders` at φ: slider × φ, scaled back where
    /// the mix would fold the face; and the share kept (1: all of it).
    pub fn weights(&self, sliders: &[f32; NUM_SLIDERS], phi: f32) -> (Vec<f32>, f32) {
        let mut weights: Vec<f32> =
            self.cells.iter().map(|&c| sliders.get(c).copied().unwrap_or(0.0) * phi).collect();
        // The plans were checked as one mix when uploaded; a frame does not compare their images
        // again.
        let parts: Vec<&SynthesisPlan> = self.plans.iter().map(Arc::as_ref).collect();
        let keep = unfold(&parts, &mut weights);
        (weights, keep)
    }
}
