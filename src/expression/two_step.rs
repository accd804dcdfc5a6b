//! Paper eqs. (2)–(3): the two-step expression shape model, docs/design.md "Expression shape".
//!
//! Step 1 (eq. 3), learnt per expression e and per ASM parameter component k independently:
//! c_ie\[k\] = β2\[k\]·c_in\[k\]² + β1\[k\]·c_in\[k\] + β0\[k\]. Step 2 (eq. 2), per
//! target: the line c(φ) = α0 + α1·φ through c_in (φ = 0) and the predicted ĉ_ie (φ = 1).
//!
//! This file also holds what both expression models share: [`ParamLine`], the
//! [`ExpressionModel`] trait and [`ExpressionError`].

use serde::{Deserialize, Serialize};

use super::Expression;

/// Ridge weight of the eq. (3) least squares, in standardized units: the regressors c_in\[k\] and
/// c_in\[k\]² are centred and scaled to unit variance before the penalty λ·n·‖γ‖² is applied (the
/// intercept β0 is not penalized), so its effect is the same whatever the scale of the ASM
/// parameters. With 3 subjects a quadratic interpolates exactly, and subjects sharing a value of
/// c_in\[k\] make the normal equations singular; 1e-6 keeps them invertible (condition ≤ ~1e6)
/// while shrinking well-determined coefficients by about one part per million.
pub const RIDGE: f64 = 1e-6;

/// Errors of the expression shape models.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ExpressionError {
    /// Too few training subjects have both a neutral and this expression's shape.
    #[error(
        "{expression}: {got} training subjects have both neutral and {expression} shapes; at least {need} are needed"
    )]
    TooFewSubjects {
        /// The expression.
        expression: Expression,
        /// Subjects available.
        got: usize,
        /// Subjects needed.
        need: usize,
    },
    /// A training parameter vector has the wrong length.
    #[error("{expression}: training subject {subject} has {got} parameters, expected {expected}")]
    ParamCount {
        /// The expression.
        expression: Expression,
        /// Index of the subject in the training pairs.
        subject: usize,
        /// Length given.
        got: usize,
        /// Length of the first subject's neutral parameters.
        expected: usize,
    },
    /// A training parameter is NaN or infinite.
    #[error("{expression}: training subject {subject} has a non-finite parameter")]
    NonFinite {
        /// The expression.
        expression: Expression,
        /// Index of the subject in the training pairs.
        subject: usize,
    },
    /// A target's parameter vector has the wrong length.
    #[error("{expression}: the target has {got} shape parameters, the model has {expected}")]
    TargetParamCount {
        /// The expression.
        expression: Expression,
        /// Length given.
        got: usize,
        /// Modes of the model.
        expected: usize,
    },
    /// Coefficient vectors of different lengths (a damaged model file).
    #[error("{expression}: {what} has {got} values, expected {expected}")]
    SizeMismatch {
        /// The expression.
        expression: Expression,
        /// The coefficient vector, e.g. `beta2`.
        what: &'static str,
        /// Its length.
        got: usize,
        /// The length it must have.
        expected: usize,
    },
}

/// Paper eq. (2): the straight line c(φ) = α0 + α1·φ in ASM parameter space, φ ∈ [0, 1]; α0 is
/// the target's neutral c_in, so φ = 0 is the target itself.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ParamLine {
    /// α0 = c_in.
    pub start: Vec<f64>,
    /// α1: the parameter change from φ = 0 to φ = 1.
    pub direction: Vec<f64>,
}

impl ParamLine {
    /// Paper eq. (2): c(φ) = α0 + φ·α1.
    pub fn at(&self, phi: f64) -> Vec<f64> {
        self.start.iter().zip(&self.direction).map(|(a, d)| a + phi * d).collect()
    }
}

/// An expression shape model: from a target's neutral ASM parameters to its parameter line.
pub trait ExpressionModel {
    /// The expression modelled.
    fn expression(&self) -> Expression;
    /// Training subjects it was learnt from.
    fn num_subjects(&self) -> usize;
    /// Parameter components (ASM modes) it works on.
    fn num_modes(&self) -> usize;
    /// The target's line c(φ) (paper eq. 2 for the two-step model, eq. 1 for the baseline).
    fn line(&self, c_in: &[f64]) -> Result<ParamLine, ExpressionError>;
}

/// Checks training pairs `(c_in, c_ie)`: at least `need`, all of the first one's length, finite.
pub(crate) fn check_pairs(
    expression: Expression,
    pairs: &[(&[f64], &[f64])],
    need: usize,
) -> Result<usize, ExpressionError> {
    if pairs.len() < need {
        return Err(ExpressionError::TooFewSubjects { expression, got: pairs.len(), need });
    }
    let expected = pairs[0].0.len();
    for (subject, (n, e)) in pairs.iter().enumerate() {
        for got in [n.len(), e.len()] {
            if got != expected {
                return Err(ExpressionError::ParamCount { expression, subject, got, expected });
            }
        }
        if n.iter().chain(e.iter()).any(|v| !v.is_finite()) {
            return Err(ExpressionError::NonFinite { expression, subject });
        }
    }
    Ok(expected)
}

/// The two-step model of one expression: per-component quadratic coefficients of eq. (3).
#[derive(Clone, Debug, PartialEq)]
pub struct TwoStepModel {
    expression: Expression,
    num_subjects: usize,
    beta2: Vec<f64>,
    beta1: Vec<f64>,
    beta0: Vec<f64>,
}

impl TwoStepModel {
    /// Subjects needed: a quadratic has three coefficients.
    pub const MIN_SUBJECTS: usize = 3;

    /// Learns paper eq. (3), c_ie\[k\] = β2\[k\]·c_in\[k\]² + β1\[k\]·c_in\[k\] + β0\[k\],
    /// for every component k by ridge least squares ([`RIDGE`]) over training pairs `(c_in, c_ie)`.
    pub fn fit(
        expression: Expression,
        pairs: &[(&[f64], &[f64])],
    ) -> Result<Self, ExpressionError> {
        let num_modes = check_pairs(expression, pairs, Self::MIN_SUBJECTS)?;
        let (mut beta2, mut beta1, mut beta0) = (vec![], vec![], vec![]);
        let mut x = vec![0.0; pairs.len()];
        let mut y = vec![0.0; pairs.len()];
        for k in 0..num_modes {
            for (i, (n, e)) in pairs.iter().enumerate() {
                x[i] = n[k];
                y[i] = e[k];
            }
            let [b2, b1, b0] = fit_quadratic(&x, &y);
            beta2.push(b2);
            beta1.push(b1);
            beta0.push(b0);
        }
        Ok(Self { expression, num_subjects: pairs.len(), beta2, beta1, beta0 })
    }

    /// Reassembles a model from stored coefficients (a model file), checking their lengths.
    pub fn from_coefficients(
        expression: Expression,
        num_subjects: usize,
        beta2: Vec<f64>,
        beta1: Vec<f64>,
        beta0: Vec<f64>,
    ) -> Result<Self, ExpressionError> {
        if num_subjects < Self::MIN_SUBJECTS {
            return Err(ExpressionError::TooFewSubjects {
                expression,
                got: num_subjects,
                need: Self::MIN_SUBJECTS,
            });
        }
        let expected = beta2.len();
        for (what, got) in [("beta1", beta1.len()), ("beta0", beta0.len())] {
            if got != expected {
                return Err(ExpressionError::SizeMismatch { expression, what, got, expected });
            }
        }
        Ok(Self { expression, num_subjects, beta2, beta1, beta0 })
    }

    /// β2, the quadratic coefficients (one per component).
    pub fn beta2(&self) -> &[f64] {
        &self.beta2
    }

    /// β1, the linear coefficients.
    pub fn beta1(&self) -> &[f64] {
        &self.beta1
    }

    /// β0, the intercepts.
    pub fn beta0(&self) -> &[f64] {
        &self.beta0
    }

    /// Paper eq. (3): ĉ_ie\[k\] = β2\[k\]·c_in\[k\]² + β1\[k\]·c_in\[k\] + β0\[k\].
    pub fn predict(&self, c_in: &[f64]) -> Result<Vec<f64>, ExpressionError> {
        if c_in.len() != self.beta2.len() {
            return Err(ExpressionError::TargetParamCount {
                expression: self.expression,
                got: c_in.len(),
                expected: self.beta2.len(),
            });
        }
        Ok(c_in
            .iter()
            .enumerate()
            .map(|(k, &c)| (self.beta2[k] * c + self.beta1[k]) * c + self.beta0[k])
            .collect())
    }
}

impl ExpressionModel for TwoStepModel {
    fn expression(&self) -> Expression {
        self.expression
    }

    fn num_subjects(&self) -> usize {
        self.num_subjects
    }

    fn num_modes(&self) -> usize {
        self.beta2.len()
    }

    /// Paper eq. (2) from eq. (3): α0 = c_in, α1 = ĉ_ie − c_in.
    fn line(&self, c_in: &[f64]) -> Result<ParamLine, ExpressionError> {
        let end = self.predict(c_in)?;
        Ok(ParamLine {
            start: c_in.to_vec(),
            direction: end.iter().zip(c_in).map(|(e, s)| e - s).collect(),
        })
    }
}

/// Ridge least squares of y = β2·x² + β1·x + β0, returned as `[β2, β1, β0]`. The regressors are
/// standardized (z = (x − μ)/σ, then z² centred and scaled), the ridge [`RIDGE`]·n applies to
/// their coefficients only, and the result is mapped back to powers of x.
fn fit_quadratic(x: &[f64], y: &[f64]) -> [f64; 3] {
    let n = x.len() as f64;
    let mean = |v: &[f64]| v.iter().sum::<f64>() / n;
    let std = |v: &[f64], m: f64| (v.iter().map(|a| (a - m).powi(2)).sum::<f64>() / n).sqrt();
    let (mu, y_mean) = (mean(x), mean(y));
    let sigma = std(x, mu);
    // A component that does not vary over the subjects carries no information: predict its mean.
    if sigma <= f64::EPSILON * mu.abs() {
        return [0.0, 0.0, y_mean];
    }
    let z: Vec<f64> = x.iter().map(|a| (a - mu) / sigma).collect();
    let q: Vec<f64> = z.iter().map(|a| a * a).collect();
    let q_mean = mean(&q);
    let q_std = std(&q, q_mean);
    // z² can be constant (z = ±1 only); then only the linear term is fitted.
    let q_scale = if q_std > f64::EPSILON * q_mean { 1.0 / q_std } else { 0.0 };
    let u2: Vec<f64> = q.iter().map(|a| (a - q_mean) * q_scale).collect();
    let (mut g11, mut g12, mut g22, mut r1, mut r2) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for i in 0..x.len() {
        let dy = y[i] - y_mean;
        g11 += z[i] * z[i];
        g12 += z[i] * u2[i];
        g22 += u2[i] * u2[i];
        r1 += z[i] * dy;
        r2 += u2[i] * dy;
    }
    g11 += RIDGE * n;
    g22 += RIDGE * n;
    let det = g11 * g22 - g12 * g12;
    let gamma1 = (g22 * r1 - g12 * r2) / det;
    let gamma2 = (g11 * r2 - g12 * r1) / det;
    // y = ȳ + γ1·(x − μ)/σ + γ2·s·((x − μ)²/σ² − m_q), with s = q_scale, expanded in powers of x.
    let c2 = gamma2 * q_scale / (sigma * sigma);
    let beta2 = c2;
    let beta1 = gamma1 / sigma - 2.0 * mu * c2;
    let beta0 = y_mean - gamma1 * mu / sigma + c2 * mu * mu - gamma2 * q_scale * q_mean;
    [beta2, beta1, beta0]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Effect of a coefficient error on c_ie (~1e-2 here): the ridge shrinks by ~RIDGE relative,
    /// more along the correlated direction of x and x²; 1e-6 is 1e-4 of the signal.
    const RECOVERY: f64 = 1e-6;

    #[test]
    fn recovers_known_coefficients() {
        let beta = [[0.5, -1.2, 0.03], [-2.0, 0.7, -0.01], [0.0, 1.0, 0.0]];
        // Subjects spread like ASM parameters (|c| ~ 0.05), non-symmetric.
        let c_in: Vec<Vec<f64>> = (0..9)
            .map(|i| {
                let t = i as f64;
                vec![0.01 * t - 0.03, 0.05 * (t * 0.7).sin(), 0.02 * (t * 1.3).cos()]
            })
            .collect();
        let c_ie: Vec<Vec<f64>> = c_in
            .iter()
            .map(|c| c.iter().zip(&beta).map(|(x, b)| b[0] * x * x + b[1] * x + b[2]).collect())
            .collect();
        let pairs: Vec<(&[f64], &[f64])> =
            c_in.iter().zip(&c_ie).map(|(a, b)| (a.as_slice(), b.as_slice())).collect();
        let m = TwoStepModel::fit(Expression::Happy, &pairs).unwrap();
        for (k, truth) in beta.iter().enumerate() {
            // Compare coefficients by their effect on c_ie over the data: a tiny x² makes the
            // raw β2 poorly determined yet irrelevant (|x| ≤ 0.05 here, c_ie ~ 1e-2).
            let x_max = c_in.iter().map(|c| c[k].abs()).fold(0.0, f64::max);
            let got = [m.beta2()[k], m.beta1()[k], m.beta0()[k]];
            let effect = [x_max * x_max, x_max, 1.0];
            for ((g, want), w) in got.iter().zip(truth).zip(effect) {
                assert!((g - want).abs() * w < RECOVERY, "k={k}: {got:?}");
            }
        }
        // Scale-aware: multiplying every parameter by 1000 gives the same predictions ×1000.
        let scaled_in: Vec<Vec<f64>> =
            c_in.iter().map(|c| c.iter().map(|v| v * 1000.0).collect()).collect();
        let scaled_ie: Vec<Vec<f64>> =
            c_ie.iter().map(|c| c.iter().map(|v| v * 1000.0).collect()).collect();
        let pairs: Vec<(&[f64], &[f64])> =
            scaled_in.iter().zip(&scaled_ie).map(|(a, b)| (a.as_slice(), b.as_slice())).collect();
        let big = TwoStepModel::fit(Expression::Happy, &pairs).unwrap();
        let probe = [0.02, -0.01, 0.015];
        let small = m.predict(&probe).unwrap();
        let large = big.predict(&probe.map(|v| v * 1000.0)).unwrap();
        for (s, l) in small.iter().zip(&large) {
            assert!((s * 1000.0 - l).abs() < 1e-9 * l.abs().max(1.0), "{s} vs {l}");
        }
    }

    #[test]
    fn line_passes_through_neutral_and_prediction() {
        let c_in: Vec<Vec<f64>> =
            vec![vec![0.1, 0.0], vec![0.2, 0.1], vec![0.4, -0.1], vec![0.3, 0.2]];
        let c_ie: Vec<Vec<f64>> = c_in.iter().map(|c| vec![c[0] * 2.0, c[1] + 0.5]).collect();
        let pairs: Vec<(&[f64], &[f64])> =
            c_in.iter().zip(&c_ie).map(|(a, b)| (a.as_slice(), b.as_slice())).collect();
        let m = TwoStepModel::fit(Expression::Surprise, &pairs).unwrap();
        let target = [0.25, 0.05];
        let line = m.line(&target).unwrap();
        assert_eq!(line.at(0.0), target.to_vec());
        let end = m.predict(&target).unwrap();
        for (a, b) in line.at(1.0).iter().zip(&end) {
            assert!((a - b).abs() < 1e-15);
        }
        assert!((end[0] - 0.5).abs() < 1e-5 && (end[1] - 0.55).abs() < 1e-5, "{end:?}");
        let mid = line.at(0.5);
        assert!((mid[0] - 0.375).abs() < 1e-5, "{mid:?}");
    }

    #[test]
    fn degenerate_components_and_errors() {
        // Two subjects share c_in: the plain normal equations would be singular.
        let c_in = [vec![1.0], vec![1.0], vec![2.0]];
        let c_ie = [vec![3.0], vec![5.0], vec![6.0]];
        let pairs: Vec<(&[f64], &[f64])> =
            c_in.iter().zip(&c_ie).map(|(a, b)| (a.as_slice(), b.as_slice())).collect();
        let m = TwoStepModel::fit(Expression::Fear, &pairs).unwrap();
        let p = m.predict(&[1.0]).unwrap()[0];
        assert!((p - 4.0).abs() < 1e-3 && m.beta2()[0].is_finite(), "{p}");
        // A component constant over the subjects predicts its mean.
        let c_in = [vec![0.5], vec![0.5], vec![0.5]];
        let pairs: Vec<(&[f64], &[f64])> =
            c_in.iter().zip(&c_ie).map(|(a, b)| (a.as_slice(), b.as_slice())).collect();
        let m = TwoStepModel::fit(Expression::Fear, &pairs).unwrap();
        assert!((m.predict(&[0.9]).unwrap()[0] - 14.0 / 3.0).abs() < 1e-12);

        let err = TwoStepModel::fit(Expression::Disgust, &pairs[..2]).unwrap_err();
        assert_eq!(
            err,
            ExpressionError::TooFewSubjects { expression: Expression::Disgust, got: 2, need: 3 }
        );
        assert_eq!(
            err.to_string(),
            "disgust: 2 training subjects have both neutral and disgust shapes; at least 3 are needed"
        );
        assert_eq!(
            m.predict(&[1.0, 2.0]).unwrap_err().to_string(),
            "fear: the target has 2 shape parameters, the model has 1"
        );
        let bad = [1.0, 2.0];
        let mut pairs = pairs;
        pairs[2].1 = &bad;
        assert_eq!(
            TwoStepModel::fit(Expression::Fear, &pairs).unwrap_err().to_string(),
            "fear: training subject 2 has 2 parameters, expected 1"
        );
    }
}
