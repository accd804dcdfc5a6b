//! `view --cycle-plans SECS`: the window moves on to the next expression every SECS seconds, and
//! to the next method after the model's expressions, as a user clicking through would, for as
//! long as it runs. Soak runs (`tests/soak/viewer.sh`) use it to switch plans for minutes.

use std::time::{Duration, Instant};

use crate::expression::Expression;
use crate::plan::Method;

/// When the next switch is due, and which it is.
#[derive(Debug)]
pub struct PlanCycle {
    every: Duration,
    next: Option<Instant>,
    step: usize,
}

impl PlanCycle {
    /// A switch every `every`, the first `every` after the first frame.
    pub fn new(every: Duration) -> PlanCycle {
        PlanCycle { every, next: None, step: 0 }
    }

    /// The method and expression to show from `now`, if a switch is due: the expressions of
    /// `expressions` in turn, then the next of [`Method::EVERY`].
    pub fn due(
        &mut self,
        now: Instant,
        expressions: &[Expression],
    ) -> Option<(Method, Expression)> {
        let next = *self.next.get_or_insert(now + self.every);
        if now < next || expressions.is_empty() {
            return None;
        }
        self.next = Some(now + self.every);
        self.step += 1;
        let n = expressions.len();
        let method = Method::EVERY[(self.step / n) % Method::EVERY.len()];
        Some((method, expressions[self.step % n]))
    }

    /// How long until the next switch from `now` (for a repaint then).
    pub fn wait(&self, now: Instant) -> Duration {
        self.next.map_or(self.every, |t| t.saturating_duration_since(now))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn switches_come_every_period_through_expressions_then_methods() {
        let t0 = Instant::now();
        let s = Duration::from_secs(2);
        let mut c = PlanCycle::new(s);
        let two = [Expression::Happy, Expression::Surprise];
        assert_eq!(c.due(t0, &two), None);
        assert_eq!(c.wait(t0), s);
        assert_eq!(c.due(t0 + Duration::from_secs(1), &two), None);
        assert_eq!(c.due(t0 + s, &two), Some((Method::Fusion, Expression::Surprise)));
        assert_eq!(c.due(t0 + s, &two), None);
        assert_eq!(c.due(t0 + 2 * s, &two), Some((Method::Eri, Expression::Happy)));
        assert_eq!(c.due(t0 + 3 * s, &two), Some((Method::Eri, Expression::Surprise)));
        assert_eq!(c.due(t0 + 4 * s, &two), Some((Method::Linear, Expression::Happy)));
        assert_eq!(c.due(t0 + 9 * s, &[]), None);
    }
}
