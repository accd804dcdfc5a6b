//! Batch diversity (paper fig. 4): how differently a method changes different faces. A target's
//! change is the log-luminance ln(out) − ln(neutral) at φ = 1 in a common shape-free frame (the
//! mean neutral shape of the dataset, a coordinate system for this measure only); the diversity
//! is the mean pairwise RMS difference of the changes between targets, per method and for the
//! ground truth.

use std::collections::BTreeMap;

use glam::Vec2;
use image::RgbaImage;

use super::{EvalError, FULL_WEIGHT};
use crate::aam::ShapeFreeFrame;
use crate::dataset::Dataset;
use crate::expression::Expression;
use crate::landmarks::Shape;

/// Offset of the log luminance, linear light (keeps dark pupils from dominating).
const LOG_OFFSET: f32 = 0.01;
/// Side of the shape-free frame.
const DIVERSITY_FRAME: u32 = 64;

/// ln-luminance changes per (expression, method or `truth`): (subject index, texels).
pub(super) type Deltas = BTreeMap<(Expression, String), Vec<(usize, Vec<f32>)>>;

/// The common shape-free frame of the measure.
pub(super) struct DiversityFrame {
    frame: ShapeFreeFrame,
}

impl DiversityFrame {
    /// The frame of the mean neutral landmarks of `dataset`.
    pub(super) fn new(dataset: &Dataset) -> Result<DiversityFrame, EvalError> {
        let n = dataset.num_points();
        let mut mean = vec![Vec2::ZERO; n];
        for s in &dataset.subjects {
            for (m, p) in mean.iter_mut().zip(&s.neutral.landmarks.points) {
                *m += *p / dataset.num_subjects() as f32;
            }
        }
        let frame = ShapeFreeFrame::new(&Shape::new(mean), DIVERSITY_FRAME).map_err(|e| {
            EvalError::Subject { subject: "(mean shape)".into(), problem: e.to_string() }
        })?;
        Ok(DiversityFrame { frame })
    }

    /// ln(L + offset) of an image warped into the frame.
    pub(super) fn log_luminance(&self, image: &RgbaImage, landmarks: &Shape) -> Option<Vec<f32>> {
        let t = self.frame.warp_from(image, landmarks).ok()?;
        Some(
            t.chunks_exact(3)
                .map(|c| (crate::texture::color::luminance([c[0], c[1], c[2]]) + LOG_OFFSET).ln())
                .collect(),
        )
    }

    /// The change from `neutral` (a [`DiversityFrame::log_luminance`]) to `image`.
    pub(super) fn change(
        &self,
        neutral: &[f32],
        image: &RgbaImage,
        landmarks: &Shape,
    ) -> Option<Vec<f32>> {
        let d = self.log_luminance(image, landmarks)?;
        Some(neutral.iter().zip(&d).map(|(a, b)| b - a).collect())
    }

    /// The diversity of each (expression, method) of `deltas`: (expression, method, mean
    /// pairwise RMS difference, targets), over the texels of full face weight. An entry with no
    /// pair to compare has none.
    pub(super) fn mean_pairwise(&self, deltas: &Deltas) -> Vec<(Expression, String, f64, usize)> {
        let weights = self.frame.weights();
        let mut out = Vec::new();
        for ((e, m), list) in deltas {
            let mut sum = 0.0;
            let mut pairs = 0usize;
            for a in 0..list.len() {
                for b in a + 1..list.len() {
                    if let Some(rms) = rms_difference(&list[a].1, &list[b].1, weights) {
                        sum += rms;
                        pairs += 1;
                    }
                }
            }
            if pairs > 0 {
                out.push((*e, m.clone(), sum / pairs as f64, list.len()));
            }
        }
        out
    }
}

/// RMS difference of two changes over the texels of full face weight (`None`: there are none).
fn rms_difference(a: &[f32], b: &[f32], weights: &[f32]) -> Option<f64> {
    let (mut s, mut n) = (0.0f64, 0usize);
    for ((x, y), w) in a.iter().zip(b).zip(weights) {
        if *w >= FULL_WEIGHT {
            s += ((x - y) as f64).powi(2);
            n += 1;
        }
    }
    (n > 0).then(|| (s / n as f64).sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_rms_difference_reads_the_texels_of_full_face_weight_only() {
        let (a, b) = ([0.0, 1.0, 5.0], [3.0, 1.0, -5.0]);
        // The third texel (weight 0.5) is not face: the RMS of (3, 0) is √4.5.
        let rms = rms_difference(&a, &b, &[1.0, FULL_WEIGHT, 0.5]);
        assert_eq!(rms, Some(4.5f64.sqrt()));
        assert_eq!(rms_difference(&a, &b, &[0.0; 3]), None);
    }
}
