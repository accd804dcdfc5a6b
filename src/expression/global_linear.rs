//! Paper eq. (1) (Abboud 2004): the global linear expression model, the paper's foil. One
//! displacement ᾱ_e1 per expression, the same for every face: c(φ) = c_in + φ·ᾱ_e1.

use super::Expression;
use super::two_step::{ExpressionError, ExpressionModel, ParamLine, check_pairs};

/// The global linear model of one expression.
#[derive(Clone, Debug, PartialEq)]
pub struct GlobalLinearModel {
    expression: Expression,
    num_subjects: usize,
    displacement: Vec<f64>,
}

impl GlobalLinearModel {
    /// Subjects needed: a mean needs one.
    pub const MIN_SUBJECTS: usize = 1;

    /// Paper eq. (1): ᾱ_e1 = mean over the training pairs `(c_in, c_ie)` of (c_ie − c_in).
    pub fn fit(
        expression: Expression,
        pairs: &[(&[f64], &[f64])],
    ) -> Result<Self, ExpressionError> {
        let num_modes = check_pairs(expression, pairs, Self::MIN_SUBJECTS)?;
        let mut displacement = vec![0.0; num_modes];
        for (n, e) in pairs {
            for (d, (a, b)) in displacement.iter_mut().zip(n.iter().zip(e.iter())) {
                *d += b - a;
            }
        }
        let count = pairs.len() as f64;
        displacement.iter_mut().for_each(|d| *d /= count);
        Ok(Self { expression, num_subjects: pairs.len(), displacement })
    }

    /// Reassembles a model from a stored displacement (a model file).
    pub fn from_displacement(
        expression: Expression,
        num_subjects: usize,
        displacement: Vec<f64>,
    ) -> Result<Self, ExpressionError> {
        if num_subjects < Self::MIN_SUBJECTS {
            return Err(ExpressionError::TooFewSubjects {
                expression,
                got: num_subjects,
                need: Self::MIN_SUBJECTS,
            });
        }
        Ok(Self { expression, num_subjects, displacement })
    }

    /// ᾱ_e1, the mean parameter displacement from neutral to this expression.
    pub fn displacement(&self) -> &[f64] {
        &self.displacement
    }
}

impl ExpressionModel for GlobalLinearModel {
    fn expression(&self) -> Expression {
        self.expression
    }

    fn num_subjects(&self) -> usize {
        self.num_subjects
    }

    fn num_modes(&self) -> usize {
        self.displacement.len()
    }

    /// Paper eq. (1) as a line: α0 = c_in, α1 = ᾱ_e1 (the same for every target).
    fn line(&self, c_in: &[f64]) -> Result<ParamLine, ExpressionError> {
        if c_in.len() != self.displacement.len() {
            return Err(ExpressionError::TargetParamCount {
                expression: self.expression,
                got: c_in.len(),
                expected: self.displacement.len(),
            });
        }
        Ok(ParamLine { start: c_in.to_vec(), direction: self.displacement.clone() })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn displacement_is_the_mean_difference_for_everybody() {
        let c_in = [vec![0.0, 1.0], vec![2.0, 1.0]];
        let c_ie = [vec![1.0, 1.5], vec![5.0, 0.5]];
        let pairs: Vec<(&[f64], &[f64])> =
            c_in.iter().zip(&c_ie).map(|(a, b)| (a.as_slice(), b.as_slice())).collect();
        let m = GlobalLinearModel::fit(Expression::Sadness, &pairs).unwrap();
        assert_eq!(m.displacement(), &[2.0, 0.0]);
        let line = m.line(&[10.0, -1.0]).unwrap();
        assert_eq!(line.at(0.0), vec![10.0, -1.0]);
        assert_eq!(line.at(1.0), vec![12.0, -1.0]);
        assert_eq!(m.line(&[7.0, 7.0]).unwrap().direction, vec![2.0, 0.0]);
        assert_eq!(
            m.line(&[1.0]).unwrap_err().to_string(),
            "sadness: the target has 1 shape parameters, the model has 2"
        );
        assert_eq!(
            GlobalLinearModel::fit(Expression::Anger, &[]).unwrap_err().to_string(),
            "anger: 0 training subjects have both neutral and anger shapes; at least 1 are needed"
        );
    }
}
