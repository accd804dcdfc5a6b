//! Expression labels and the expression shape models: [`two_step`] (paper eqs. 2–3, the default)
//! and [`global_linear`] (eq. 1, Abboud 2004, the paper's foil).

pub mod global_linear;
pub mod two_step;

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

/// One of the six basic expressions, or contempt.
///
/// The six basic expressions ([`Expression::ALL`]) are what the built-in synthetic dataset, the
/// viewer and the evaluation use. Contempt, the seventh category of CK+, is kept where a dataset
/// has it ([`Expression::EVERY`]): training models every expression its dataset holds, so a
/// dataset with contempt faces gives a model that synthesizes contempt. It is declared last, so
/// that the ordering (and every ordered map keyed by expression) of the six stays as it was.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Expression {
    /// Brows down and together, lips pressed.
    Anger,
    /// Nose wrinkled, upper lip raised.
    Disgust,
    /// Brows raised and drawn together, eyes wide, mouth stretched.
    Fear,
    /// Smile: lip corners up, cheeks raised.
    Happy,
    /// Inner brows up, lip corners down.
    Sadness,
    /// Brows up, eyes wide, jaw dropped.
    Surprise,
    /// One lip corner raised and tightened: the unilateral expression of CK+'s label 2.
    Contempt,
}

impl Expression {
    /// All six, in the canonical order (anger, disgust, fear, happy, sadness, surprise).
    pub const ALL: [Expression; 6] = [
        Expression::Anger,
        Expression::Disgust,
        Expression::Fear,
        Expression::Happy,
        Expression::Sadness,
        Expression::Surprise,
    ];

    /// The six basic expressions and contempt, in the order of the type (contempt last).
    pub const EVERY: [Expression; 7] = [
        Expression::Anger,
        Expression::Disgust,
        Expression::Fear,
        Expression::Happy,
        Expression::Sadness,
        Expression::Surprise,
        Expression::Contempt,
    ];

    /// The lowercase name used in files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Expression::Anger => "anger",
            Expression::Disgust => "disgust",
            Expression::Fear => "fear",
            Expression::Happy => "happy",
            Expression::Sadness => "sadness",
            Expression::Surprise => "surprise",
            Expression::Contempt => "contempt",
        }
    }
}

impl fmt::Display for Expression {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// An expression name that is not one of the seven.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
#[error(
    "unknown expression '{0}' (expected one of: anger, disgust, fear, happy, sadness, surprise, contempt)"
)]
pub struct UnknownExpression(pub String);

impl FromStr for Expression {
    type Err = UnknownExpression;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Expression::EVERY
            .into_iter()
            .find(|e| e.name().eq_ignore_ascii_case(s.trim()))
            .ok_or_else(|| UnknownExpression(s.to_string()))
    }
}

pub use global_linear::GlobalLinearModel;
pub use two_step::{ExpressionError, ExpressionModel, ParamLine, TwoStepModel};

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip() {
        for e in Expression::EVERY {
            assert_eq!(e.name().parse::<Expression>(), Ok(e));
            assert_eq!(serde_json::to_string(&e).unwrap(), format!("\"{}\"", e.name()));
        }
        assert_eq!("Happy".parse::<Expression>(), Ok(Expression::Happy));
        assert!("joy".parse::<Expression>().unwrap_err().to_string().contains("'joy'"));
        assert_eq!(" Contempt ".parse::<Expression>(), Ok(Expression::Contempt));
        assert_eq!(
            serde_json::from_str::<Expression>("\"contempt\"").unwrap(),
            Expression::Contempt
        );
        // The six keep their order; contempt sorts after them.
        assert_eq!(Expression::EVERY[..6], Expression::ALL);
        assert!(Expression::EVERY.windows(2).all(|w| w[0] < w[1]));
    }
}
