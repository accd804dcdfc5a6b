//! How far a face is turned about the vertical (yaw), read from its 68 points on a head model,
//! and what the turn does to a motion of the face: the part across the face shrinks towards the
//! far outline (foreshortening). A 2-D model for faces turned up to about 60°: the head is a
//! vertical cylinder seen in the eye line's frame (roll removed).

use std::f32::consts::FRAC_PI_2;

use glam::Vec2;

use super::Shape;
use super::ibug68::{self, NotIbug68};

/// The head cylinder's radius in half face widths (between the contour's top points, 0 and 16):
/// those lie at azimuth ±asin(1/1.25) ≈ ±53°, at the cheeks in front of the ears, where the jaw
/// line is drawn. The synthetic generator turns its faces on the same cylinder
/// (`generator::Pose::yaw`).
pub const HEAD_RADIUS: f32 = 1.25;

/// A face's turn on the head cylinder: a point at azimuth β (0 at the nose bridge) is seen at
/// R sin(β + θ) across the face from the cylinder's axis.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HeadTurn {
    /// θ, radians: positive when the face's own left side (image right) turns away, so the nose
    /// moves towards the image-right contour.
    pub yaw: f32,
    /// Where the cylinder's axis crosses the eye line's row of the bridge, image pixels.
    axis: Vec2,
    /// Unit vector across the face (left eye centre to right).
    across: Vec2,
    /// R, image pixels.
    radius: f32,
}

impl HeadTurn {
    /// Reads the turn of a 68-point face. Turned by θ > 0, the bridge (27) is at R sin θ, the
    /// near contour (0) at R sin(θ − β₀), and the far one (16) on the visible outline at
    /// R min(1, sin(θ + β₀)), where a detector puts it once the cheek turns out of sight. The
    /// ratio of the far width to the near one falls from 1 (frontal) to 0 (90°); θ is solved
    /// from it, R from the near width.
    pub fn of(shape: &Shape) -> Result<HeadTurn, NotIbug68> {
        ibug68::require(shape, "the face's turn")?;
        let (l, r) = ibug68::eye_centres(shape)?;
        let across = (r - l).normalize_or(Vec2::X);
        let bridge = shape.points[27];
        let left = (bridge - shape.points[0]).dot(across).max(0.0);
        let right = (shape.points[16] - bridge).dot(across).max(0.0);
        let (near, far, sign) =
            if right <= left { (left, right, 1.0) } else { (right, left, -1.0) };
        let beta0 = (1.0 / HEAD_RADIUS).asin();
        let theta = if near > 0.0 { solve_turn(far / near, beta0) } else { 0.0 };
        let radius = near / (theta.sin() - (theta - beta0).sin());
        Ok(HeadTurn {
            yaw: sign * theta,
            axis: bridge - across * (sign * radius * theta.sin()),
            across,
            radius,
        })
    }

    /// θ in degrees.
    pub fn degrees(&self) -> f32 {
        self.yaw.to_degrees()
    }

    /// How much of a small motion across the face at image point `p` is seen, against the same
    /// motion on the frontal face: d(R sin(β + θ)) / d(R sin β) = cos(β + θ) / cos β, 1 for a
    /// frontal face, falling to 0 at the far outline; capped at 1 (the near side is not
    /// stretched, so no motion grows).
    pub fn foreshortening(&self, p: Vec2) -> f32 {
        if self.yaw == 0.0 || self.radius.is_nan() || self.radius <= 0.0 {
            return 1.0;
        }
        let seen = ((p - self.axis).dot(self.across) / self.radius).clamp(-1.0, 1.0).asin();
        let frontal = seen - self.yaw;
        (seen.cos() / frontal.cos().max(1e-3)).clamp(0.0, 1.0)
    }

    /// `motion` at `p` with its part across the face foreshortened ([`HeadTurn::foreshortening`]).
    pub fn foreshorten(&self, p: Vec2, motion: Vec2) -> Vec2 {
        let along = motion.dot(self.across);
        motion + self.across * (along * (self.foreshortening(p) - 1.0))
    }
}

/// The head cylinder of a face taken as frontal (an ASM's mean shape, a start placed in a
/// detector's box), to turn it: the axis through the bridge (27), across the eye line, of
/// radius [`HEAD_RADIUS`] half face widths (between 0 and 16). What [`HeadTurn::of`] reads back
/// from a face turned on it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cylinder {
    axis: Vec2,
    across: Vec2,
    radius: f32,
}

impl Cylinder {
    /// The cylinder of `shape` (68 points) seen frontally; `None` for a face with no width.
    pub fn of_frontal(shape: &Shape) -> Result<Option<Cylinder>, NotIbug68> {
        ibug68::require(shape, "the head cylinder")?;
        let (l, r) = ibug68::eye_centres(shape)?;
        let across = (r - l).normalize_or(Vec2::X);
        let width = (shape.points[16] - shape.points[0]).dot(across);
        let radius = HEAD_RADIUS * 0.5 * width;
        Ok((radius.is_finite() && radius > 1e-6).then_some(Cylinder {
            axis: shape.points[27],
            across,
            radius,
        }))
    }

    /// Where point `p` of the frontal face is seen with the head turned by `yaw` radians (the
    /// sign of [`HeadTurn::yaw`]): azimuth β goes to β + yaw, a point turned out of sight lies on
    /// the outline. Points off the cylinder (|u| > 1) move as its edge does.
    pub fn turn(&self, p: Vec2, yaw: f32) -> Vec2 {
        self.map(p, |beta| beta + yaw)
    }

    /// The inverse of [`Cylinder::turn`] on what is seen: the frontal point shown at `p` (a
    /// point on the far outline goes back to where the outline is, β = ±90° − yaw).
    pub fn unturn(&self, p: Vec2, yaw: f32) -> Vec2 {
        self.map(p, |beta| beta - yaw)
    }

    fn map(&self, p: Vec2, azimuth: impl Fn(f32) -> f32) -> Vec2 {
        let u = (p - self.axis).dot(self.across) / self.radius;
        let on = u.clamp(-1.0, 1.0);
        let beta = azimuth(on.asin()).clamp(-FRAC_PI_2, FRAC_PI_2);
        p + self.across * ((beta.sin() - on) * self.radius)
    }
}

/// The face's yaw in degrees ([`HeadTurn::of`]).
pub fn yaw_degrees(shape: &Shape) -> Result<f32, NotIbug68> {
    Ok(HeadTurn::of(shape)?.degrees())
}

/// θ in [0, 90°) whose far-to-near contour width ratio is `ratio`, by bisection (the ratio falls
/// monotonically in θ).
fn solve_turn(ratio: f32, beta0: f32) -> f32 {
    let far_over_near = |theta: f32| {
        // Past 90° the far contour is out of sight and read on the outline.
        let outline =
            if theta + beta0 >= std::f32::consts::FRAC_PI_2 { 1.0 } else { (theta + beta0).sin() };
        let far = outline - theta.sin();
        let near = theta.sin() - (theta - beta0).sin();
        far / near
    };
    let (mut lo, mut hi) = (0.0f32, std::f32::consts::FRAC_PI_2);
    for _ in 0..40 {
        let mid = 0.5 * (lo + hi);
        if far_over_near(mid) > ratio {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

#[cfg(test)]
// Tests may panic on failure; STYLE.md: `allow-unwrap-in-tests`.
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::landmarks::ibug68::{LEFT_EYE, NUM_POINTS, RIGHT_EYE};

    /// A face's points at azimuth β on a head cylinder of radius 100 about x = 20 (x = R sin β,
    /// the contour's top at ±53°), turned by θ: x = R sin(β + θ), out of sight on the outline.
    fn turned(theta: f32) -> Shape {
        let beta0 = (1.0 / HEAD_RADIUS).asin().to_degrees();
        let mut points = vec![Vec2::ZERO; NUM_POINTS];
        let at = |beta: f32, y: f32| {
            Vec2::new(20.0 + 100.0 * (beta + theta).clamp(-90.0, 90.0).to_radians().sin(), y)
        };
        points[0] = at(-beta0, 0.0);
        points[16] = at(beta0, 0.0);
        points[27] = at(0.0, 0.0);
        for i in LEFT_EYE {
            points[i] = at(-25.0, -5.0);
        }
        for i in RIGHT_EYE {
            points[i] = at(25.0, -5.0);
        }
        Shape::new(points)
    }

    #[test]
    fn a_face_turned_on_the_cylinder_reads_its_turn_back() {
        for theta in [0.0f32, 10.0, 25.0, 40.0, 45.0, 60.0, -30.0, -50.0] {
            let turn = HeadTurn::of(&turned(theta)).unwrap();
            assert!((turn.degrees() - theta).abs() < 0.5, "{theta}° read as {}°", turn.degrees());
            assert!((turn.radius - 100.0).abs() < 1.0, "{theta}°: R = {}", turn.radius);
            assert!((turn.axis.x - 20.0).abs() < 1.0, "{theta}°: axis {}", turn.axis);
        }
    }

    #[test]
    fn a_face_turned_on_its_cylinder_reads_the_turn_and_turns_back() {
        let frontal = turned(0.0);
        let cylinder = Cylinder::of_frontal(&frontal).unwrap().unwrap();
        for theta in [10.0f32, 30.0, 45.0, -40.0] {
            let yaw = theta.to_radians();
            let shape = Shape::new(frontal.points.iter().map(|&p| cylinder.turn(p, yaw)).collect());
            // Every point the test's face places (contour tops, bridge, eyes) where its own
            // turned face has it, and the turn read back.
            let placed = [0, 16, 27].into_iter().chain(LEFT_EYE).chain(RIGHT_EYE);
            for i in placed {
                let (a, b) = (shape.points[i], turned(theta).points[i]);
                assert!(a.distance(b) < 1e-3, "{theta}°, point {i}: {a} against {b}");
            }
            let read = HeadTurn::of(&shape).unwrap().degrees();
            assert!((read - theta).abs() < 0.5, "{theta}° read as {read}°");
            // What is in sight turns back onto the frontal face.
            for (p, q) in shape.points.iter().zip(&frontal.points) {
                let back = cylinder.unturn(*p, yaw);
                let beta = ((q.x - 20.0) / 100.0).clamp(-1.0, 1.0).asin() + yaw;
                let in_sight = beta.abs() < FRAC_PI_2 - 1e-3;
                assert!(
                    !in_sight || back.distance(*q) < 1e-2,
                    "{theta}°: {p} back to {back}, not {q}"
                );
            }
        }
        assert!(Cylinder::of_frontal(&Shape::new(vec![Vec2::ZERO; NUM_POINTS])).unwrap().is_none());
    }

    #[test]
    fn motion_across_the_face_shrinks_towards_the_far_outline() {
        let turn = HeadTurn::of(&turned(45.0)).unwrap();
        // The bridge (β = 0): cos 45°; the far cheek at β = 40°: cos 85° / cos 40°; the near
        // side is not stretched.
        let at = |beta: f32| Vec2::new(20.0 + 100.0 * (beta + 45.0f32).to_radians().sin(), 0.0);
        let cases = [(0.0, 45f32.to_radians().cos()), (40.0, 0.0872 / 0.766), (-40.0, 1.0)];
        for (beta, want) in cases {
            let got = turn.foreshortening(at(beta));
            assert!((got - want).abs() < 0.01, "β = {beta}°: {got}, want {want}");
        }
        let m = turn.foreshorten(at(0.0), Vec2::new(2.0, 3.0));
        assert!((m - Vec2::new(2.0 * 45f32.to_radians().cos(), 3.0)).length() < 0.02, "{m}");
        let frontal = HeadTurn::of(&turned(0.0)).unwrap();
        assert_eq!(
            frontal.foreshorten(Vec2::new(50.0, 1.0), Vec2::new(2.0, 3.0)),
            Vec2::new(2.0, 3.0)
        );
    }
}
