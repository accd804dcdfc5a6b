//! Model files: the trained [`Model`] as versioned JSON ([`Model::save`], [`Model::load`]),
//! checked on load so that a damaged or foreign file is refused with the field that is wrong.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::*;

/// Errors of reading and writing model files.
#[derive(Debug, thiserror::Error)]
pub enum ModelFileError {
    /// The file cannot be read.
    #[error("cannot read model file {}: {source}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The file cannot be written.
    #[error("cannot write model file {}: {source}", path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// Any of the others, in the file at `path`.
    #[error("{}: {source}", path.display())]
    InFile {
        /// The model file.
        path: PathBuf,
        /// What is wrong with it.
        source: Box<ModelFileError>,
    },
    /// The JSON ends early.
    #[error("model file is truncated: the JSON ends early (line {line}, column {column})")]
    Truncated {
        /// Line where it ends.
        line: usize,
        /// Column where it ends.
        column: usize,
    },
    /// The text is not JSON.
    #[error("model file is not valid JSON at line {line}, column {column}: {message}")]
    Corrupt {
        /// Line of the error.
        line: usize,
        /// Column of the error.
        column: usize,
        /// serde_json's description.
        message: String,
    },
    /// The JSON is not a facefuse model.
    #[error("not a facefuse model file: format is {found}, expected \"{FORMAT}\"")]
    NotAModel {
        /// The `format` value found, as JSON, or `missing`.
        found: String,
    },
    /// A model of another version.
    #[error(
        "model file version {found} is not supported; this build reads versions {OLDEST_VERSION} to {VERSION}"
    )]
    UnsupportedVersion {
        /// The `version` value found, as JSON, or `missing`.
        found: String,
    },
    /// Valid JSON of the right version, but fields are missing or of the wrong type.
    #[error("model file has an unexpected structure: {message}")]
    Structure {
        /// serde_json's description.
        message: String,
    },
    /// Sizes that do not agree.
    #[error("model file is inconsistent: {what} has {got} values, expected {expected}")]
    SizeMismatch {
        /// The field, e.g. `subjects[2].neutral`.
        what: String,
        /// Its length.
        got: usize,
        /// The length it must have.
        expected: usize,
    },
    /// Other disagreements (subject counts, duplicate ids).
    #[error("model file is inconsistent: {0}")]
    Inconsistent(String),
    /// The shape model violates an invariant.
    #[error("model file: {0}")]
    Shape(ShapeError),
    /// An expression model is invalid.
    #[error("model file has an invalid expression model: {0}")]
    Expression(ExpressionError),
    /// Serialization failed (not expected for a valid model).
    #[error("cannot encode the model as JSON: {0}")]
    Encode(serde_json::Error),
}

impl Model {
    /// The model as JSON text (see [`Model::save`]).
    pub fn to_json_string(&self) -> Result<String, ModelFileError> {
        let modes = self.pdm.modes();
        let file = ModelFile {
            format: FORMAT.to_string(),
            version: VERSION,
            num_points: self.pdm.num_points(),
            num_modes: self.pdm.num_modes(),
            shape_model: ShapeModelFile {
                mean: self.pdm.mean().iter().copied().collect(),
                eigenvalues: self.pdm.eigenvalues().to_vec(),
                modes: (0..modes.ncols())
                    .map(|k| modes.column(k).iter().copied().collect())
                    .collect(),
            },
            expressions: self
                .expressions
                .iter()
                .map(|(e, m)| {
                    let file = ExpressionFile {
                        num_subjects: m.two_step.num_subjects(),
                        two_step: TwoStepFile {
                            beta2: m.two_step.beta2().to_vec(),
                            beta1: m.two_step.beta1().to_vec(),
                            beta0: m.two_step.beta0().to_vec(),
                        },
                        global_linear: GlobalLinearFile {
                            displacement: m.global_linear.displacement().to_vec(),
                        },
                    };
                    (*e, file)
                })
                .collect(),
            subjects: self.subjects.clone(),
            search: self.search.clone(),
        };
        let mut text = serde_json::to_string_pretty(&file).map_err(ModelFileError::Encode)?;
        text.push('\n');
        Ok(text)
    }

    /// Parses and checks a model from JSON text: refuses text that is not JSON or is truncated,
    /// another `format` or `version`, missing fields, and sizes that disagree (mean, eigenvalues
    /// and modes against `num_points`; modes, coefficients and subject parameters against
    /// `num_modes`; subject counts per expression).
    pub fn from_json_str(text: &str) -> Result<Model, ModelFileError> {
        let value: serde_json::Value = serde_json::from_str(text).map_err(|e| {
            if e.is_eof() {
                ModelFileError::Truncated { line: e.line(), column: e.column() }
            } else {
                // serde_json's text ends in " at line L column C", which the message gives first.
                let text = e.to_string();
                let at = format!(" at line {} column {}", e.line(), e.column());
                let message = text.strip_suffix(&at).unwrap_or(&text).to_string();
                ModelFileError::Corrupt { line: e.line(), column: e.column(), message }
            }
        })?;
        let field = |name: &str| value.get(name).map_or("missing".to_string(), |v| v.to_string());
        if value.get("format").and_then(|v| v.as_str()) != Some(FORMAT) {
            return Err(ModelFileError::NotAModel { found: field("format") });
        }
        let readable = u64::from(OLDEST_VERSION)..=u64::from(VERSION);
        if !value.get("version").and_then(|v| v.as_u64()).is_some_and(|v| readable.contains(&v)) {
            return Err(ModelFileError::UnsupportedVersion { found: field("version") });
        }
        let file: ModelFile = serde_json::from_value(value)
            .map_err(|e| ModelFileError::Structure { message: e.to_string() })?;
        file.into_model()
    }

    /// Writes the model as versioned JSON (`format`, `version` first), atomically: to a temporary
    /// file in the same folder, flushed to disk, then renamed over `path`. Whether an existing file
    /// may be replaced is the caller's decision. f64 values round-trip bit for bit (serde_json's
    /// shortest-representation output, parsed back with its `float_roundtrip` feature).
    pub fn save(&self, path: &Path) -> Result<(), ModelFileError> {
        let text = self.to_json_string()?;
        // Through a temporary file beside it, which a signal removes; written with the usual
        // mode of a new file, as a model file is an ordinary document.
        crate::io::write_atomic(path, text.as_bytes())
            .map_err(|source| ModelFileError::Write { path: path.to_path_buf(), source })
    }

    /// Reads a model written by [`Model::save`]; see [`Model::from_json_str`] for what is refused.
    pub fn load(path: &Path) -> Result<Model, ModelFileError> {
        let text = std::fs::read_to_string(path)
            .map_err(|source| ModelFileError::Read { path: path.to_path_buf(), source })?;
        Self::from_json_str(&text)
            .map_err(|e| ModelFileError::InFile { path: path.to_path_buf(), source: Box::new(e) })
    }
}

/// The on-disk layout, version 2 (version 1: the same without `search`).
#[derive(Serialize, Deserialize)]
struct ModelFile {
    format: String,
    version: u32,
    num_points: usize,
    num_modes: usize,
    shape_model: ShapeModelFile,
    expressions: BTreeMap<Expression, ExpressionFile>,
    subjects: Vec<SubjectParams>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    search: Option<crate::search::SearchModel>,
}

#[derive(Serialize, Deserialize)]
struct ShapeModelFile {
    /// 2N, interleaved x, y.
    mean: Vec<f64>,
    /// All 2N, descending.
    eigenvalues: Vec<f64>,
    /// t modes of 2N values each.
    modes: Vec<Vec<f64>>,
}

#[derive(Serialize, Deserialize)]
struct ExpressionFile {
    num_subjects: usize,
    two_step: TwoStepFile,
    global_linear: GlobalLinearFile,
}

#[derive(Serialize, Deserialize)]
struct TwoStepFile {
    beta2: Vec<f64>,
    beta1: Vec<f64>,
    beta0: Vec<f64>,
}

#[derive(Serialize, Deserialize)]
struct GlobalLinearFile {
    displacement: Vec<f64>,
}

fn check_len(
    what: impl FnOnce() -> String,
    got: usize,
    expected: usize,
) -> Result<(), ModelFileError> {
    if got == expected {
        Ok(())
    } else {
        Err(ModelFileError::SizeMismatch { what: what(), got, expected })
    }
}

/// The search's profile models agree with the shape model and hold finite numbers.
fn check_search(
    search: &crate::search::SearchModel,
    num_points: usize,
) -> Result<(), ModelFileError> {
    let n = search.profile_len;
    if n == 0 || n.is_multiple_of(2) || n > 63 {
        return Err(ModelFileError::Inconsistent(format!(
            "search.profile_len is {n}; a profile has an odd number of samples, at most 63"
        )));
    }
    if search.levels.is_empty() || search.levels.len() > crate::search::LEVELS {
        return Err(ModelFileError::Inconsistent(format!(
            "search.levels has {} levels; this build searches 1 to {}",
            search.levels.len(),
            crate::search::LEVELS
        )));
    }
    let p = &search.placement;
    if !(p.scale.is_finite() && p.scale > 0.0 && p.offset.iter().all(|v| v.is_finite())) {
        return Err(ModelFileError::Inconsistent("search.placement is not finite".into()));
    }
    for (l, level) in search.levels.iter().enumerate() {
        check_len(|| format!("search.levels[{l}] (num_points)"), level.len(), num_points)?;
        for (i, profile) in level.iter().enumerate() {
            check_len(|| format!("search.levels[{l}][{i}].mean"), profile.mean.len(), n)?;
            check_len(|| format!("search.levels[{l}][{i}].inverse"), profile.inverse.len(), n * n)?;
            if profile.mean.iter().chain(&profile.inverse).any(|v| !v.is_finite()) {
                return Err(ModelFileError::Inconsistent(format!(
                    "search.levels[{l}][{i}] has a non-finite value"
                )));
            }
        }
    }
    Ok(())
}

impl ModelFile {
    fn into_model(self) -> Result<Model, ModelFileError> {
        let t = self.num_modes;
        let dim = self.num_points.checked_mul(2).ok_or_else(|| {
            ModelFileError::Inconsistent(format!("num_points {} is absurd", self.num_points))
        })?;
        let sm = &self.shape_model;
        check_len(|| "shape_model.mean".into(), sm.mean.len(), dim)?;
        check_len(|| "shape_model.eigenvalues".into(), sm.eigenvalues.len(), dim)?;
        check_len(|| "shape_model.modes (num_modes)".into(), sm.modes.len(), t)?;
        for (k, m) in sm.modes.iter().enumerate() {
            check_len(|| format!("shape_model.modes[{k}]"), m.len(), dim)?;
        }
        let modes = DMatrix::from_iterator(dim, t, sm.modes.iter().flatten().copied());
        let pdm = PointDistributionModel::from_parts(
            DVector::from_column_slice(&sm.mean),
            modes,
            sm.eigenvalues.clone(),
        )
        .map_err(ModelFileError::Shape)?;

        let mut ids = std::collections::BTreeSet::new();
        for (i, s) in self.subjects.iter().enumerate() {
            if !ids.insert(s.id.as_str()) {
                return Err(ModelFileError::Inconsistent(format!(
                    "subject id '{}' appears more than once",
                    s.id
                )));
            }
            check_len(|| format!("subjects[{i}].neutral ('{}')", s.id), s.neutral.len(), t)?;
            for (e, c) in &s.expressions {
                check_len(|| format!("subjects[{i}].expressions.{e} ('{}')", s.id), c.len(), t)?;
            }
            if s.neutral.iter().chain(s.expressions.values().flatten()).any(|v| !v.is_finite()) {
                return Err(ModelFileError::Inconsistent(format!(
                    "subject '{}' has a non-finite parameter",
                    s.id
                )));
            }
        }

        let mut expressions = BTreeMap::new();
        for (e, f) in self.expressions {
            let with_e = self.subjects.iter().filter(|s| s.expressions.contains_key(&e)).count();
            if with_e != f.num_subjects {
                return Err(ModelFileError::Inconsistent(format!(
                    "expressions.{e}.num_subjects is {}, but {with_e} subjects have {e} parameters",
                    f.num_subjects
                )));
            }
            let ts = &f.two_step;
            check_len(|| format!("expressions.{e}.two_step.beta2"), ts.beta2.len(), t)?;
            check_len(|| format!("expressions.{e}.two_step.beta1"), ts.beta1.len(), t)?;
            check_len(|| format!("expressions.{e}.two_step.beta0"), ts.beta0.len(), t)?;
            let gl = &f.global_linear.displacement;
            check_len(|| format!("expressions.{e}.global_linear.displacement"), gl.len(), t)?;
            let models = ExpressionModels {
                two_step: TwoStepModel::from_coefficients(
                    e,
                    f.num_subjects,
                    f.two_step.beta2,
                    f.two_step.beta1,
                    f.two_step.beta0,
                )
                .map_err(ModelFileError::Expression)?,
                global_linear: GlobalLinearModel::from_displacement(
                    e,
                    f.num_subjects,
                    f.global_linear.displacement,
                )
                .map_err(ModelFileError::Expression)?,
            };
            expressions.insert(e, models);
        }
        if let Some(search) = &self.search {
            check_search(search, self.num_points)?;
        }
        Ok(Model { pdm, expressions, subjects: self.subjects, search: self.search })
    }
}
