//! What the user can change ([`ViewState`]), the message line ([`Message`]) and φ's playback
//! ([`Playback`]): plain data, no egui.

use super::keys::{PlanKey, SampleKey, TargetKey};
use super::overlay::Overlays;
use crate::expression::Expression;
use crate::plan::Method;

/// Everything the user can change.
#[derive(Clone, Debug, PartialEq)]
pub struct ViewState {
    /// The face.
    pub target: TargetKey,
    /// The expression.
    pub expression: Expression,
    /// The synthesis method.
    pub method: Method,
    /// The sample.
    pub sample: SampleKey,
    /// Expression intensity φ in [0, 1].
    pub phi: f32,
    /// Whether φ plays (ping-pong).
    pub playing: bool,
    /// Overlays over the main face.
    pub overlays: Overlays,
    /// A second method drawn beside the first at the same φ (paper figs. 3 and 4).
    pub compare: Option<Method>,
    /// The expression slider demo: the face in all six expressions, one slider.
    pub demo: bool,
    /// The mix mode: the face in several expressions at once, an intensity per expression of
    /// [`Expression::EVERY`] (the frame shows each times φ; contempt counts where the model has
    /// it). `None`: one expression.
    pub mix: Option<[f32; Expression::EVERY.len()]>,
}

impl Default for ViewState {
    fn default() -> Self {
        ViewState {
            target: TargetKey::NewFace,
            expression: Expression::Happy,
            method: Method::Fusion,
            sample: SampleKey::Auto,
            phi: 1.0,
            playing: false,
            overlays: Overlays::default(),
            compare: None,
            demo: false,
            mix: None,
        }
    }
}

impl ViewState {
    /// The key of the main face's plan: what it is built from (φ, the overlays, the comparison
    /// and the demo are not).
    pub fn plan_key(&self) -> PlanKey {
        PlanKey {
            target: self.target.clone(),
            expression: self.expression,
            method: self.method,
            sample: self.sample.clone(),
        }
    }

    /// Makes the state ask for the plan of `key` (the face on screen, when another could not be
    /// built).
    pub fn set_plan_key(&mut self, key: &PlanKey) {
        self.target = key.target.clone();
        self.expression = key.expression;
        self.method = key.method;
        self.sample = key.sample.clone();
    }

    /// Picks an expression. A picked sample may lack the new one, the nearest never does: the
    /// sample goes back to [`SampleKey::Auto`] when the expression changes.
    pub fn set_expression(&mut self, expression: Expression) {
        if self.expression != expression {
            self.expression = expression;
            self.sample = SampleKey::Auto;
        }
    }

    /// Picks a face. A dataset target is never its own sample, and a picked sample was picked
    /// for another face: the sample goes back to [`SampleKey::Auto`] when the face changes.
    pub fn set_target(&mut self, target: TargetKey) {
        if self.target != target {
            self.target = target;
            self.sample = SampleKey::Auto;
        }
    }
}

/// A line shown at the top of the window.
#[derive(Clone, Debug, PartialEq)]
pub struct Message {
    /// The text.
    pub text: String,
    /// An error (red) or a notice.
    pub error: bool,
}

/// Seconds for φ to travel 0 → 1 while playing.
const PLAY_SECONDS: f32 = 1.2;

/// The longest frame playback follows, seconds: after a stall (a window dragged, a plan
/// uploaded) φ moves on by a tenth of a second, not by the whole stall.
const MAX_STEP_SECONDS: f32 = 0.1;

/// φ playing back and forth between 0 and 1 ([`ViewState::playing`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Playback {
    /// +1 while φ rises, −1 while it falls.
    direction: f32,
}

impl Default for Playback {
    fn default() -> Self {
        Playback { direction: 1.0 }
    }
}

impl Playback {
    /// φ after `dt` seconds more of play from `phi`, turning round at 0 and at 1.
    pub fn advance(&mut self, phi: f32, dt: f32) -> f32 {
        let phi = phi + self.direction * dt.min(MAX_STEP_SECONDS) / PLAY_SECONDS;
        if phi >= 1.0 {
            self.direction = -1.0;
            1.0
        } else if phi <= 0.0 {
            self.direction = 1.0;
            0.0
        } else {
            phi
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_plan_key_leaves_out_what_does_not_change_the_plan() {
        let state = ViewState::default();
        let moved = ViewState {
            phi: 0.3,
            playing: true,
            overlays: Overlays { landmarks: true, mesh: true, ratio: true },
            compare: Some(Method::Eri),
            demo: true,
            mix: Some([0.5; 7]),
            ..state.clone()
        };
        assert_eq!(moved.plan_key(), state.plan_key());
        let sad = ViewState { expression: Expression::Sadness, ..state.clone() };
        assert_ne!(sad.plan_key(), state.plan_key());
        let mut back = sad.clone();
        back.set_plan_key(&state.plan_key());
        assert_eq!(back, state);
    }

    #[test]
    fn a_picked_sample_is_dropped_when_the_expression_or_face_changes() {
        let picked = SampleKey::Subject("s003".into());
        let mut state = ViewState { sample: picked.clone(), ..ViewState::default() };
        // The same expression again keeps the pick.
        state.set_expression(Expression::Happy);
        assert_eq!(state.sample, picked);
        state.set_expression(Expression::Fear);
        assert_eq!((state.expression, &state.sample), (Expression::Fear, &SampleKey::Auto));

        state.sample = picked.clone();
        state.set_target(TargetKey::NewFace);
        assert_eq!(state.sample, picked);
        state.set_target(TargetKey::Subject("s001".into()));
        assert_eq!(state.target, TargetKey::Subject("s001".into()));
        assert_eq!(state.sample, SampleKey::Auto);
    }

    #[test]
    fn playback_turns_round_at_both_ends() {
        let mut play = Playback::default();
        // 60 frames a second: 0 → 1 takes PLAY_SECONDS, to a frame (the sum of the steps
        // rounds either way of 1).
        let dt = 1.0 / 60.0;
        let mut phi = 0.0;
        let mut frames: usize = 0;
        while phi < 1.0 {
            phi = play.advance(phi, dt);
            frames += 1;
        }
        let expected = (PLAY_SECONDS / dt).round() as usize;
        assert!(frames.abs_diff(expected) <= 1, "{frames} frames, not {expected}");
        // Then down again, and up from 0.
        let down = play.advance(1.0, dt);
        assert!(down < 1.0, "{down}");
        assert_eq!(play.advance(0.001, dt), 0.0);
        assert!(play.advance(0.0, dt) > 0.0);
    }

    #[test]
    fn a_stall_moves_phi_by_a_tenth_of_a_second_only() {
        let mut play = Playback::default();
        let phi = play.advance(0.5, 3.0);
        let expected = 0.5 + MAX_STEP_SECONDS / PLAY_SECONDS;
        assert!((phi - expected).abs() < 1e-6, "{phi} vs {expected}");
    }
}
