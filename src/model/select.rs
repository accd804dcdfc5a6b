//! Paper eq. (5): shape-based sample selection, docs/design.md "Sample selection".
//!
//! d_i = ‖c_target − c_i‖ (Euclidean) over the ASM parameters of the *neutral* faces. Candidates
//! are training subjects that have both a neutral and an `e` shape, never the target itself
//! (excluded by id). Ties go to the earlier subject, so the choice is deterministic.

use crate::expression::Expression;
use crate::model::SubjectParams;

/// Distances below this count as this much when weighting ([`k_nearest`]): an exact duplicate of
/// the target then takes practically all the weight instead of dividing by zero. ASM parameters
/// of unit-norm shapes are of order 1e-2, so 1e-12 is far below any real distance.
pub const DISTANCE_FLOOR: f64 = 1e-12;

/// The target of a selection.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SelectTarget<'a> {
    /// The target's subject id when it is (or may be) a training subject; that subject is never
    /// chosen. `None` for a face from outside the training set.
    pub id: Option<&'a str>,
    /// The target's neutral ASM parameters c_target.
    pub params: &'a [f64],
}

/// A chosen training sample.
#[derive(Clone, Debug, PartialEq)]
pub struct Selection {
    /// The subject's id.
    pub id: String,
    /// Its index in the subject list given.
    pub index: usize,
    /// Paper eq. (5): d_i = ‖c_target − c_i‖.
    pub distance: f64,
}

/// A chosen sample with its blending weight.
#[derive(Clone, Debug, PartialEq)]
pub struct WeightedSelection {
    /// The sample.
    pub selection: Selection,
    /// Its weight; the weights of one selection sum to 1.
    pub weight: f64,
}

/// Errors of sample selection.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SelectError {
    /// No training subject other than the target has both shapes.
    #[error(
        "no training subject{} has both neutral and {expression} shapes",
        .excluded.as_ref().map(|id| format!(" other than the target '{id}'")).unwrap_or_default()
    )]
    NoCandidates {
        /// The expression.
        expression: Expression,
        /// The target's id, when it was excluded.
        excluded: Option<String>,
    },
    /// A parameter vector of the wrong length.
    #[error("subject '{id}' has {got} neutral parameters, the target has {expected}")]
    ParamCount {
        /// The subject.
        id: String,
        /// Its parameter count.
        got: usize,
        /// The target's.
        expected: usize,
    },
    /// The target's parameters contain NaN or infinity.
    #[error("the target's shape parameters are not finite")]
    NonFiniteTarget,
    /// `k = 0` nearest samples asked for.
    #[error("at least one sample must be selected (k = 0)")]
    ZeroK,
}

/// Paper eq. (5): d = ‖a − b‖, the Euclidean distance of two parameter vectors (of equal
/// length; a longer one is cut to the shorter).
pub fn distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f64>().sqrt()
}

/// All candidates with their distances, nearest first (stable: ties keep subject order).
fn ranked(
    subjects: &[SubjectParams],
    expression: Expression,
    target: &SelectTarget<'_>,
) -> Result<Vec<Selection>, SelectError> {
    if target.params.iter().any(|v| !v.is_finite()) {
        return Err(SelectError::NonFiniteTarget);
    }
    let mut out = Vec::new();
    for (index, s) in subjects.iter().enumerate() {
        if Some(s.id.as_str()) == target.id || !s.expressions.contains_key(&expression) {
            continue;
        }
        if s.neutral.len() != target.params.len() {
            return Err(SelectError::ParamCount {
                id: s.id.clone(),
                got: s.neutral.len(),
                expected: target.params.len(),
            });
        }
        let distance = distance(&s.neutral, target.params);
        out.push(Selection { id: s.id.clone(), index, distance });
    }
    if out.is_empty() {
        return Err(SelectError::NoCandidates {
            expression,
            excluded: target.id.map(str::to_string),
        });
    }
    out.sort_by(|a, b| a.distance.total_cmp(&b.distance));
    Ok(out)
}

/// Paper eq. (5): the candidate with the smallest d_i = ‖c_target − c_i‖.
pub fn nearest(
    subjects: &[SubjectParams],
    expression: Expression,
    target: &SelectTarget<'_>,
) -> Result<Selection, SelectError> {
    let mut all = ranked(subjects, expression, target)?;
    Ok(all.swap_remove(0))
}

/// The `k` nearest candidates by eq. (5), nearest first (fewer if fewer exist), weighted by
/// normalized inverse distance: w_i = (1/max(d_i, [`DISTANCE_FLOOR`])) / Σ_j (1/max(d_j, …)).
/// Nearer samples weigh more, the weights sum to 1, and k = 1 gives weight 1. Meant for blending
/// expression ratios in the log domain (docs/design.md "Sample selection").
pub fn k_nearest(
    subjects: &[SubjectParams],
    expression: Expression,
    target: &SelectTarget<'_>,
    k: usize,
) -> Result<Vec<WeightedSelection>, SelectError> {
    if k == 0 {
        return Err(SelectError::ZeroK);
    }
    let mut all = ranked(subjects, expression, target)?;
    all.truncate(k);
    let inverse: Vec<f64> = all.iter().map(|s| 1.0 / s.distance.max(DISTANCE_FLOOR)).collect();
    let total: f64 = inverse.iter().sum();
    Ok(all
        .into_iter()
        .zip(inverse)
        .map(|(selection, w)| WeightedSelection { selection, weight: w / total })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeMap;

    fn subject(id: &str, neutral: Vec<f64>, has: &[Expression]) -> SubjectParams {
        SubjectParams {
            id: id.into(),
            neutral: neutral.clone(),
            expressions: has.iter().map(|&e| (e, neutral.clone())).collect::<BTreeMap<_, _>>(),
        }
    }

    fn subjects() -> Vec<SubjectParams> {
        use Expression::*;
        vec![
            subject("far", vec![3.0, 4.0], &[Happy]),
            subject("me", vec![0.0, 0.0], &[Happy]),
            subject("close-no-happy", vec![0.1, 0.0], &[Anger]),
            subject("near", vec![0.0, 0.5], &[Happy, Anger]),
            subject("mid", vec![1.0, 0.0], &[Happy]),
        ]
    }

    #[test]
    fn nearest_is_the_true_nearest_and_never_the_target() {
        let s = subjects();
        let target = SelectTarget { id: Some("me"), params: &[0.0, 0.0] };
        let got = nearest(&s, Expression::Happy, &target).unwrap();
        assert_eq!(got, Selection { id: "near".into(), index: 3, distance: 0.5 });
        // Without the id the target's own entry (distance 0) wins: exclusion is by id.
        let outsider = SelectTarget { id: None, params: &[0.0, 0.0] };
        assert_eq!(nearest(&s, Expression::Happy, &outsider).unwrap().id, "me");
        // Anger: "close-no-happy" is nearest for anger.
        assert_eq!(nearest(&s, Expression::Anger, &target).unwrap().id, "close-no-happy");
        let err = nearest(&s, Expression::Fear, &target).unwrap_err();
        assert_eq!(
            err.to_string(),
            "no training subject other than the target 'me' has both neutral and fear shapes"
        );
    }

    #[test]
    fn k_nearest_weights_sum_to_one_and_follow_distance() {
        let s = subjects();
        let target = SelectTarget { id: Some("me"), params: &[0.0, 0.0] };
        let got = k_nearest(&s, Expression::Happy, &target, 3).unwrap();
        let ids: Vec<_> = got.iter().map(|w| w.selection.id.as_str()).collect();
        assert_eq!(ids, ["near", "mid", "far"]);
        let sum: f64 = got.iter().map(|w| w.weight).sum();
        assert!((sum - 1.0).abs() < 1e-15);
        // 1/0.5 : 1/1 : 1/5 = 2 : 1 : 0.2.
        assert!((got[0].weight - 2.0 / 3.2).abs() < 1e-15);
        assert!((got[2].weight - 0.2 / 3.2).abs() < 1e-15);
        assert!(got.windows(2).all(|w| w[0].weight >= w[1].weight));
        assert_eq!(k_nearest(&s, Expression::Happy, &target, 10).unwrap().len(), 3);
        let one = k_nearest(&s, Expression::Happy, &target, 1).unwrap();
        assert_eq!(one[0].weight, 1.0);
        assert_eq!(k_nearest(&s, Expression::Happy, &target, 0), Err(SelectError::ZeroK));
        let bad = SelectTarget { id: None, params: &[f64::NAN, 0.0] };
        assert_eq!(nearest(&s, Expression::Happy, &bad), Err(SelectError::NonFiniteTarget));
        let short = SelectTarget { id: None, params: &[0.0] };
        assert_eq!(
            nearest(&s, Expression::Happy, &short).unwrap_err().to_string(),
            "subject 'far' has 2 neutral parameters, the target has 1"
        );
    }
}
