//! The shape model fitted to points found in an image (Cootes & Taylor 1995, section 4.2 and
//! its appendix): the pose and parameters b whose shape T(x̄ + P·b) is nearest the points, each
//! |b_k| held within 3√λ_k so that the result stays a plausible face however far the points
//! wander. Points may carry weights: a large one pins a point (the landmark editor's dragged
//! points), a zero one lets the model place it alone.
//!
//! A 68-point model can also be fitted to a turned face ([`fit_turned`]): the model's shapes are
//! frontal, so the shape is T(turn_θ(x̄ + P·b)), turned on the head cylinder of the mean
//! ([`Cylinder`]) by a yaw θ that the fit finds with the pose; b is solved on the points turned
//! back. Without it a frontal model fitted to a turned face bends its parameters to the limits
//! and still lands the far half of the face on the background.

use glam::Vec2;
use nalgebra::{DMatrix, DVector};

use crate::landmarks::turn::Cylinder;
use crate::landmarks::{Shape, ibug68};
use crate::shape::{
    PointDistributionModel, ShapeError, Similarity, shape_to_vector, vector_to_shape,
};

/// How far a parameter may go: |b_k| ≤ `LIMIT`·√λ_k (3 standard deviations, Cootes & Taylor).
pub const LIMIT: f64 = 3.0;
/// Alternations of pose and parameters; a shape settles in a handful.
const ROUNDS: usize = 12;
/// The weight of a pinned point against 1 for the others.
pub const PINNED: f64 = 1000.0;
/// Rounds when the yaw is free: it walks by [`YAW_STEP`] a round until it settles.
const TURNED_ROUNDS: usize = 30;
/// The yaw's first step per round, radians (4°); halved each round it stays.
const YAW_STEP: f32 = 0.07;
/// The yaw's smallest step (0.3°), at which it counts as settled.
const YAW_SETTLED: f32 = 0.005;
/// The largest yaw a fit takes (70°): beyond, a face shows one eye and the model's half face
/// does not describe it.
pub const MAX_YAW: f32 = 1.22;

/// How a fit treats the head's turn about the vertical.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Turn {
    /// Held at this yaw (radians).
    Held(f32),
    /// Found by the fit, starting here.
    Free(f32),
}

/// A fit of the model to points.
#[derive(Clone, Debug, PartialEq)]
pub struct Constrained {
    /// The model's shape in the image: T(x̄ + P·b).
    pub shape: Shape,
    /// b, each within ±3√λ_k.
    pub params: Vec<f64>,
    /// T: `image_from_model`.
    pub pose: Similarity,
    /// The head's turn θ on the mean's cylinder, radians, with [`crate::landmarks::turn::HeadTurn`]'s
    /// sign; 0 for a frontal fit.
    pub yaw: f32,
}

/// The similarity T minimizing Σ w_i ‖T(x_i) − y_i‖² (interleaved shapes, weights per point);
/// the closed form of the 2-D case (no reflection can arise). `None` when the weighted `from`
/// has no extent.
fn weighted_similarity(from: &[f64], to: &[f64], weights: &[f64]) -> Option<Similarity> {
    let total: f64 = weights.iter().sum();
    if total <= 0.0 {
        return None;
    }
    let mean = |v: &[f64]| {
        let (mut x, mut y) = (0.0, 0.0);
        for (p, w) in v.chunks_exact(2).zip(weights) {
            x += w * p[0];
            y += w * p[1];
        }
        [x / total, y / total]
    };
    let (cf, ct) = (mean(from), mean(to));
    let (mut dot, mut cross, mut norm) = (0.0, 0.0, 0.0);
    for ((f, t), w) in from.chunks_exact(2).zip(to.chunks_exact(2)).zip(weights) {
        let (fx, fy) = (f[0] - cf[0], f[1] - cf[1]);
        let (tx, ty) = (t[0] - ct[0], t[1] - ct[1]);
        dot += w * (fx * tx + fy * ty);
        cross += w * (fx * ty - fy * tx);
        norm += w * (fx * fx + fy * fy);
    }
    if norm.is_nan() || norm <= f64::EPSILON {
        return None;
    }
    let scale = dot.hypot(cross) / norm;
    let linear = Similarity { scale, rotation: cross.atan2(dot), translation: [0.0; 2] };
    let [x, y] = linear.apply_point(cf);
    Some(Similarity { translation: [ct[0] - x, ct[1] - y], ..linear })
}

/// Fits `pdm` to `points` (in image pixels) with a weight per point (1 for an ordinary point;
/// [`PINNED`] pins one), frontally: [`fit_turned`] with the turn held at 0.
pub fn fit(
    pdm: &PointDistributionModel,
    points: &Shape,
    weights: &[f64],
) -> Result<Constrained, ShapeError> {
    fit_turned(pdm, points, weights, Turn::Held(0.0))
}

/// Fits `pdm` to `points` (in image pixels) with a weight per point and the head turned as
/// `turn` says. Pinned points (weight ≥ [`PINNED`]) keep exactly their given place in
/// the result; the others are the model's. The pose (the face's place, size and roll) is taken
/// from the points that are not pinned, where they have extent, and the parameters bend the
/// shape to reach the pinned ones: a point dragged alone moves its neighbours, not the face
/// (weighting the pose too would let one heavy point drag the whole face, and the alternation
/// of pose and parameters would take thousands of rounds to undo it). A free yaw moves by a
/// step each round to whichever of θ − step, θ, θ + step leaves the smaller weighted residual;
/// a model other than 68 points is fitted frontally. Fails when the points carry no extent or
/// a weight is negative or not finite.
pub fn fit_turned(
    pdm: &PointDistributionModel,
    points: &Shape,
    weights: &[f64],
    turn: Turn,
) -> Result<Constrained, ShapeError> {
    let n = pdm.num_points();
    let target = shape_to_vector(points);
    crate::shape::check_vector(&target, Some(n)).map_err(ShapeError::Invalid)?;
    if weights.len() != n {
        return Err(ShapeError::SizeMismatch {
            what: "the point weights".into(),
            got: weights.len(),
            expected: n,
        });
    }
    if weights.iter().any(|w| !(w.is_finite() && *w >= 0.0)) {
        return Err(ShapeError::InvalidModel("a point weight is negative or not finite".into()));
    }
    let modes = pdm.modes();
    let limits: Vec<f64> =
        pdm.eigenvalues().iter().take(pdm.num_modes()).map(|l| LIMIT * l.sqrt()).collect();
    // Normal equations of the weighted parameter fit: (Pᵀ W P) b = Pᵀ W (y − x̄), W per
    // coordinate. With equal weights Pᵀ W P is a multiple of I (the modes are orthonormal).
    let w2 = DVector::from_iterator(2 * n, weights.iter().flat_map(|&w| [w, w]));
    let weighted_modes = DMatrix::from_fn(2 * n, modes.ncols(), |r, c| w2[r] * modes[(r, c)]);
    let normal = modes.tr_mul(&weighted_modes);
    let ridge = 1e-9 * normal.trace().max(f64::EPSILON);
    let solver = (normal + DMatrix::identity(modes.ncols(), modes.ncols()) * ridge)
        .cholesky()
        .ok_or(ShapeError::NoConvergence("the weighted shape fit"))?;
    let free: Vec<f64> = weights.iter().map(|&w| if w >= PINNED { 0.0 } else { w }).collect();
    let cylinder = mean_cylinder(pdm);
    let (mut yaw, turning) = match (turn, cylinder) {
        (_, None) => (0.0, false),
        (Turn::Held(y), Some(_)) => (y.clamp(-MAX_YAW, MAX_YAW), false),
        (Turn::Free(y), Some(_)) => (y.clamp(-MAX_YAW, MAX_YAW), true),
    };
    let degenerate = || {
        ShapeError::Invalid(crate::shape::ShapeProblem::Degenerate(
            crate::shape::Degeneracy::Coincident,
        ))
    };
    let pose_of = |model: &DVector<f64>| {
        weighted_similarity(model.as_slice(), target.as_slice(), &free)
            .or_else(|| weighted_similarity(model.as_slice(), target.as_slice(), weights))
            .ok_or_else(degenerate)
    };
    let mut params = vec![0.0; pdm.num_modes()];
    let mut pose = Similarity::IDENTITY;
    let mut step = YAW_STEP;
    for _ in 0..if turning { TURNED_ROUNDS } else { ROUNDS } {
        let model = pdm.reconstruct(&params)?;
        // The pose of the model's shape turned by `yaw`, and its weighted residual.
        let posed = |yaw: f32| -> Result<(Similarity, f64), ShapeError> {
            let m = on_cylinder(cylinder, &model, yaw, false);
            let pose = pose_of(&m)?;
            let r = pose.apply_vector(&m) - &target;
            let e = r.as_slice().chunks_exact(2).zip(&free);
            Ok((pose, e.map(|(d, w)| w * (d[0] * d[0] + d[1] * d[1])).sum()))
        };
        let mut settled_yaw = true;
        if turning {
            let (mut best, mut best_yaw) = (posed(yaw)?, yaw);
            for candidate in [yaw - step, yaw + step] {
                if candidate.abs() <= MAX_YAW {
                    let fitted = posed(candidate)?;
                    if fitted.1 < best.1 {
                        (best, best_yaw) = (fitted, candidate);
                    }
                }
            }
            if best_yaw == yaw {
                step *= 0.5;
            }
            settled_yaw = step < YAW_SETTLED;
            (pose, yaw) = (best.0, best_yaw);
        } else {
            pose = pose_of(&on_cylinder(cylinder, &model, yaw, false))?;
        }
        let in_model = on_cylinder(cylinder, &pose.inverse().apply_vector(&target), yaw, true);
        let rhs = weighted_modes.tr_mul(&(in_model - pdm.mean()));
        let solved = solver.solve(&rhs);
        let next: Vec<f64> =
            solved.iter().zip(&limits).map(|(b, limit)| b.clamp(-limit, *limit)).collect();
        let moved = next.iter().zip(&params).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        params = next;
        if moved < 1e-7 && settled_yaw {
            break;
        }
    }
    let mut shape = shape_of(pdm, &params, &pose, yaw)?;
    for (i, w) in weights.iter().enumerate() {
        if *w >= PINNED {
            shape.points[i] = points.points[i];
        }
    }
    Ok(Constrained { shape, params, pose, yaw })
}

/// The model's shape T(turn_θ(x̄ + P·b)) in the image (frontal for θ = 0 or a model other than
/// 68 points).
pub fn shape_of(
    pdm: &PointDistributionModel,
    params: &[f64],
    pose: &Similarity,
    yaw: f32,
) -> Result<Shape, ShapeError> {
    let model = on_cylinder(mean_cylinder(pdm), &pdm.reconstruct(params)?, yaw, false);
    Ok(vector_to_shape(&pose.apply_vector(&model)))
}

/// The head cylinder of the model's mean shape, in the model's frame; `None` unless 68 points.
fn mean_cylinder(pdm: &PointDistributionModel) -> Option<Cylinder> {
    if pdm.num_points() != ibug68::NUM_POINTS {
        return None;
    }
    Cylinder::of_frontal(&vector_to_shape(pdm.mean())).ok().flatten()
}

/// The interleaved shape vector `v` turned by `yaw` on `cylinder` (`back`: turned back), or `v`
/// itself without a cylinder or a turn.
fn on_cylinder(cylinder: Option<Cylinder>, v: &DVector<f64>, yaw: f32, back: bool) -> DVector<f64> {
    let Some(c) = cylinder.filter(|_| yaw != 0.0) else { return v.clone() };
    DVector::from_iterator(
        v.len(),
        v.as_slice().chunks_exact(2).flat_map(|p| {
            let p = Vec2::new(p[0] as f32, p[1] as f32);
            let q = if back { c.unturn(p, yaw) } else { c.turn(p, yaw) };
            [f64::from(q.x), f64::from(q.y)]
        }),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::shape::ModeChoice;
    use glam::Vec2;

    /// Twelve 5-point shapes: a unit pentagon whose top point rises and falls (one mode of
    /// variation), each scaled, turned and moved.
    fn model() -> PointDistributionModel {
        let shapes: Vec<Shape> = (0..12)
            .map(|i| {
                let lift = (i as f32 - 5.5) * 0.04;
                let pose = Similarity {
                    scale: 40.0 + i as f64,
                    rotation: 0.1 * i as f64,
                    translation: [100.0, 80.0],
                };
                pose.apply_shape(&pentagon(lift))
            })
            .collect();
        PointDistributionModel::build(&shapes, ModeChoice::Count(1)).unwrap()
    }

    fn pentagon(lift: f32) -> Shape {
        let mut points: Vec<Vec2> = (0..5)
            .map(|k| {
                let a = std::f32::consts::TAU * k as f32 / 5.0;
                Vec2::new(a.sin(), -a.cos())
            })
            .collect();
        points[0].y -= lift;
        Shape::new(points)
    }

    #[test]
    fn a_plausible_shape_is_fitted_exactly_and_a_wild_one_is_held_in() {
        let pdm = model();
        let pose = Similarity { scale: 50.0, rotation: -0.3, translation: [20.0, 30.0] };
        let ones = [1.0; 5];
        let shape = pose.apply_shape(&pentagon(0.1));
        let fitted = fit(&pdm, &shape, &ones).unwrap();
        for (a, b) in fitted.shape.points.iter().zip(&shape.points) {
            assert!(a.distance(*b) < 1e-3, "{a} against {b}");
        }
        assert!((fitted.pose.rotation + 0.3).abs() < 1e-3, "{:?}", fitted.pose);

        // The top point pulled far up (lift 2, beyond anything in training): held at 3√λ.
        let wild = pose.apply_shape(&pentagon(2.0));
        let held = fit(&pdm, &wild, &ones).unwrap();
        let limit = LIMIT * pdm.eigenvalues()[0].sqrt();
        assert!((held.params[0].abs() - limit).abs() < 1e-9, "{:?} limit {limit}", held.params);
    }

    #[test]
    fn a_pinned_point_stays_and_the_others_follow() {
        let pdm = model();
        let pose = Similarity { scale: 50.0, rotation: 0.0, translation: [0.0, 0.0] };
        let mut points = pose.apply_shape(&pentagon(0.0));
        // The top point dragged up by 5 px (lift 0.1, inside the training range), pinned.
        points.points[0].y -= 5.0;
        let mut weights = [1.0; 5];
        weights[0] = PINNED;
        let fitted = fit(&pdm, &points, &weights).unwrap();
        assert_eq!(fitted.shape.points[0], points.points[0]);
        // The model reaches it by its mode: the point it gives there is within a pixel.
        let model_top = pdm.to_image(&fitted.params, &fitted.pose).unwrap().points[0];
        assert!(model_top.distance(points.points[0]) < 1.0, "{model_top}");
        // The others barely move (their places change with the mode only through the pose).
        for i in 1..5 {
            let d = fitted.shape.points[i].distance(points.points[i]);
            assert!(d < 3.0, "point {i} moved {d}");
        }
        assert!(fit(&pdm, &points, &[1.0; 4]).is_err());
        assert!(fit(&pdm, &points, &[1.0, 1.0, -1.0, 1.0, 1.0]).is_err());
        assert!(fit(&pdm, &points, &[0.0; 5]).is_err());
    }
}
