//! The Active Shape Model's search of an image (Cootes & Taylor 1995, the paper's reference
//! [6]; docs/design.md "Finding landmarks"): grey-level profiles along each landmark's normal,
//! learned per level of an image pyramid from faces with landmarks, and matched along the normal
//! to move each point to where the image looks as it did under that point in training; after
//! each step the shape model is fitted to the moved points with its parameters held within
//! 3√λ_k, so that the points stay a plausible face. Coarse to fine, until the points stop
//! moving.

pub mod fit;
pub mod profile;
pub mod pyramid;

use glam::Vec2;
use image::RgbaImage;

use crate::detect::place::Placement;
use crate::landmarks::Shape;
use crate::shape::{PointDistributionModel, ShapeError, Similarity};
use profile::PointProfile;
use pyramid::Frame;

/// Pyramid levels: the face's radius is 80, 40 and 20 pixels on them.
pub const LEVELS: usize = 3;
/// Samples in a profile (2k + 1, k = 4).
pub const PROFILE_LEN: usize = 9;
/// How far along its normal a point looks at each level, finest first, in that level's pixels.
const REACH: [i32; LEVELS] = [2, 3, 4];
/// Steps at one level at most.
const MAX_STEPS: usize = 10;
/// A level is done when this share of the points moved a pixel or less in its last step.
const SETTLED: f32 = 0.98;
/// The frame reaches this share of the face's larger side past its points on each side.
const MARGIN: f32 = 0.4;

/// What the search of one model needs besides the shape model: where a detector's box puts the
/// mean shape, and each point's profile model at each level.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SearchModel {
    /// The mean shape in a detector's box.
    pub placement: Placement,
    /// Samples per profile.
    pub profile_len: usize,
    /// One profile model per point for each level, finest first.
    pub levels: Vec<Vec<PointProfile>>,
}

/// Landmarks found in an image.
#[derive(Clone, Debug, PartialEq)]
pub struct Found {
    /// The points, in the photo's pixels.
    pub shape: Shape,
    /// The shape model's parameters of `shape`, each within ±3√λ_k.
    pub params: Vec<f64>,
    /// Its pose: `photo_from_model`.
    pub pose: Similarity,
    /// The head's turn on the model's cylinder, radians ([`fit::fit_turned`]).
    pub yaw: f32,
    /// Search steps taken, all levels together.
    pub steps: usize,
    /// The mean over points of the profile's Mahalanobis distance (squared) at the found
    /// position, per profile sample: below 1 for training faces at their own landmarks, larger
    /// the less the photo looks like them under the points (measured: held-out built-in faces
    /// 3–41, the fixture photo 15). A hint of where to look, not an error in pixels.
    pub score: f32,
}

/// The profiles of the points of `shape` in each level of `frame`.
fn profiles_at(frame: &Frame, shape: &Shape) -> Vec<Vec<Vec<f32>>> {
    (0..frame.levels.len())
        .map(|level| {
            let points = frame.shape_to_level(shape, level);
            let normals = profile::normals(&points);
            points
                .points
                .iter()
                .zip(&normals)
                .map(|(p, n)| profile::sample(&frame.levels[level], *p, *n, PROFILE_LEN))
                .collect()
        })
        .collect()
}

/// Collects training profiles, one face at a time (see [`Learner::add`]).
#[derive(Debug)]
pub struct Learner {
    /// [level][point] → the profiles seen.
    seen: Vec<Vec<Vec<Vec<f32>>>>,
}

impl Learner {
    /// A learner for shapes of `num_points` points.
    pub fn new(num_points: usize) -> Learner {
        Learner { seen: vec![vec![Vec::new(); num_points]; LEVELS] }
    }

    /// Adds the profiles under the landmarks `shape` of `image`; a shape of another point count
    /// is skipped (false).
    pub fn add(&mut self, image: &RgbaImage, shape: &Shape) -> bool {
        if shape.points.len() != self.seen[0].len() {
            return false;
        }
        let frame = Frame::around(image, shape, MARGIN, LEVELS);
        for (level, points) in profiles_at(&frame, shape).into_iter().enumerate() {
            for (i, p) in points.into_iter().enumerate() {
                self.seen[level][i].push(p);
            }
        }
        true
    }

    /// The model, with `placement` for detector boxes; `None` before any face was added.
    pub fn finish(self, placement: Placement) -> Option<SearchModel> {
        let levels = self
            .seen
            .iter()
            .map(|points| points.iter().map(|p| PointProfile::learn(p)).collect::<Option<Vec<_>>>())
            .collect::<Option<Vec<_>>>()?;
        Some(SearchModel { placement, profile_len: PROFILE_LEN, levels })
    }
}

impl SearchModel {
    /// Searches `photo` for the face whose points are roughly `start` (the placement of a
    /// detector's box, or points a user gave), coarse to fine, with the head's turn held or
    /// fitted at every step as `turn` says ([`fit::Turn`]).
    pub fn search(
        &self,
        pdm: &PointDistributionModel,
        photo: &RgbaImage,
        start: &Shape,
        turn: fit::Turn,
    ) -> Result<Found, ShapeError> {
        let levels = self.levels.len().min(LEVELS);
        let frame = Frame::around(photo, start, MARGIN, levels);
        let ones = vec![1.0; pdm.num_points()];
        // Level 0's pixels throughout; a level's steps are in its own.
        let start = frame.shape_to_level(start, 0);
        let mut fitted = fit::fit_turned(pdm, &start, &ones, turn)?;
        let turn_from = |yaw| match turn {
            fit::Turn::Held(_) => turn,
            fit::Turn::Free(_) => fit::Turn::Free(yaw),
        };
        let mut current = fitted.shape.clone();
        let mut steps = 0;
        for level in (0..levels).rev() {
            let grey = &frame.levels[level];
            let to_level = 1.0 / (1u32 << level) as f32;
            for _ in 0..MAX_STEPS {
                let points: Vec<Vec2> = current.points.iter().map(|p| *p * to_level).collect();
                let normals = profile::normals(&Shape::new(points.clone()));
                let moved: Vec<Vec2> = points
                    .iter()
                    .zip(&normals)
                    .zip(&self.levels[level])
                    .map(|((p, n), model)| {
                        let (offset, _) = model.best_offset(grey, *p, *n, REACH[level]);
                        (*p + *n * offset as f32) / to_level
                    })
                    .collect();
                fitted = fit::fit_turned(pdm, &Shape::new(moved), &ones, turn_from(fitted.yaw))?;
                let next = fitted.shape.clone();
                steps += 1;
                let still = next
                    .points
                    .iter()
                    .zip(&current.points)
                    .filter(|(a, b)| a.distance(**b) * to_level <= 1.0)
                    .count();
                current = next;
                if still as f32 >= SETTLED * current.points.len() as f32 {
                    break;
                }
            }
        }
        let score = self.score(&frame, &current);
        Ok(Found {
            shape: frame.shape_to_photo(&current, 0),
            params: fitted.params,
            pose: frame.photo_pose(&fitted.pose),
            yaw: fitted.yaw,
            steps,
            score,
        })
    }

    /// The mean profile distance per sample at the finest level (`shape` in its pixels).
    fn score(&self, frame: &Frame, shape: &Shape) -> f32 {
        let normals = profile::normals(shape);
        let total: f32 = shape
            .points
            .iter()
            .zip(&normals)
            .zip(&self.levels[0])
            .map(|((p, n), model)| {
                model.distance(&profile::sample(&frame.levels[0], *p, *n, self.profile_len))
            })
            .sum();
        total / (shape.points.len().max(1) * self.profile_len) as f32
    }
}
