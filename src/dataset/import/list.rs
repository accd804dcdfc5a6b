//! Any dataset described by a listing: a CSV file with the header
//! `subject,expression,intensity,image,landmarks`, or a JSON array of records with those fields.
//!
//! ```text
//! subject,expression,intensity,image,landmarks
//! anna,neutral,0,anna/neutral.jpg,anna/neutral.pts
//! anna,happy,1,anna/happy.jpg,anna/happy.pts
//! anna,happy,0.5,anna/happy_half.jpg,anna/happy_half.pts
//! ```
//!
//! ```json
//! [ { "subject": "anna", "expression": "neutral", "intensity": 0,
//!     "image": "anna/neutral.jpg", "landmarks": "anna/neutral.pts" } ]
//! ```
//!
//! - `subject`: an id, used as a folder name (no `/`, `\`, `.` or `..`).
//! - `expression`: `neutral` or one of anger, disgust, fear, happy, sadness, surprise, contempt
//!   (any case).
//! - `intensity`: φ in [0, 1]. 0, or the expression `neutral`, is the subject's neutral face
//!   (exactly one per subject); 1 is the peak; between is an intermediate intensity. Empty (or
//!   absent in JSON) means 1 for an expression and 0 for `neutral`.
//! - `image`, `landmarks`: paths relative to the listing file's folder (absolute paths are
//!   taken as they are). Landmarks are `.pts` (1-based unless told `--landmarks-origin 0`) or
//!   JSON (0-based), read by [`crate::landmarks::read`]; 68 iBUG points inside the image.
//!
//! Other CSV columns are ignored. A listing is strict: the first bad record stops the import
//! with the file and the row (`row 3 (line 4)`: the third record, on the file's fourth line).
//! Faces are normalized into the canonical frame by their eye centres, as CK+ frames are.

use std::collections::BTreeMap;
use std::path::Path;

use serde::Deserialize;

use super::{ImportError, Imported, normalized_face};
use crate::dataset::manifest::{Frame, Scheme};
use crate::dataset::{Dataset, Face, Subject};
use crate::expression::Expression;
use crate::landmarks::pts::Origin;

/// The columns a CSV listing needs, in the documented order.
pub const COLUMNS: [&str; 5] = ["subject", "expression", "intensity", "image", "landmarks"];

/// Options of [`read`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ListOptions {
    /// Origin of `.pts` landmark files (JSON landmark files are always 0-based).
    pub origin: Origin,
}

/// One record as written.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Record {
    subject: String,
    expression: String,
    #[serde(default)]
    intensity: Option<f64>,
    image: String,
    landmarks: String,
}

/// What a record is for its subject.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
enum Role {
    Neutral,
    /// An expression at φ in (0, 1] (bits of the f32, so that it orders and compares).
    Expression(Expression, u32),
}

/// Reads a listing (`.csv`, or `.json`) and every file it names (see the module docs).
pub fn read(listing: &Path, options: &ListOptions) -> Result<Imported, ImportError> {
    let source = |problem: String| ImportError::Source { path: listing.to_path_buf(), problem };
    let ext = listing.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    let records = match ext.as_deref() {
        Some("csv") => read_csv(listing)?,
        Some("json") => read_json(listing)?,
        _ => return Err(source("unknown listing format (expected a .csv or .json file)".into())),
    };
    if records.is_empty() {
        return Err(source("the listing has no records".into()));
    }
    let base = listing.parent().unwrap_or(Path::new("."));
    // Subjects in order of first appearance, each with its faces by role.
    let mut order: Vec<String> = Vec::new();
    let mut faces: BTreeMap<String, BTreeMap<Role, (String, Face)>> = BTreeMap::new();
    for (row, record) in &records {
        let bad = |problem: String| ImportError::Row {
            path: listing.to_path_buf(),
            row: row.clone(),
            problem,
        };
        let id = record.subject.trim();
        check_id(id).map_err(bad)?;
        let role = role(record).map_err(bad)?;
        let image = base.join(record.image.trim());
        let landmarks = base.join(record.landmarks.trim());
        let shape =
            crate::landmarks::read(&landmarks, options.origin).map_err(|e| bad(e.to_string()))?;
        let size = crate::io::image_dimensions(&image).map_err(|e| bad(e.to_string()))?;
        let face = normalized_face(&image, shape, size)
            .map_err(|p| bad(format!("landmarks {}: {p}", landmarks.display())))?;
        let subject = faces.entry(id.to_string()).or_insert_with(|| {
            order.push(id.to_string());
            BTreeMap::new()
        });
        if let Some((first, _)) = subject.get(&role) {
            let what = match role {
                Role::Neutral => "a neutral face".to_string(),
                Role::Expression(e, phi) => format!("{e} at intensity {}", f32::from_bits(phi)),
            };
            return Err(bad(format!("subject '{id}' already has {what} ({first})")));
        }
        subject.insert(role, (row.clone(), face));
    }
    let mut subjects = Vec::with_capacity(order.len());
    for id in order {
        let mut roles = faces.remove(&id).unwrap_or_default();
        let Some((_, neutral)) = roles.remove(&Role::Neutral) else {
            return Err(source(format!(
                "subject '{id}' has no neutral face (a record with expression neutral or \
                 intensity 0)"
            )));
        };
        let mut expressions = BTreeMap::new();
        let mut intensities: BTreeMap<Expression, Vec<(f32, Face)>> = BTreeMap::new();
        // Roles iterate by expression, then φ ascending (positive f32 bits order as the values).
        for (role, (_, face)) in roles {
            if let Role::Expression(e, bits) = role {
                let phi = f32::from_bits(bits);
                if phi == 1.0 {
                    expressions.insert(e, face);
                } else {
                    intensities.entry(e).or_default().push((phi, face));
                }
            }
        }
        subjects.push(Subject { id, neutral, expressions, intensities, synthetic: None });
    }
    let dataset = Dataset {
        name: listing.display().to_string(),
        scheme: Scheme::Ibug68,
        frame: Frame::Canonical,
        subjects,
    };
    Ok(Imported { dataset, skipped: Vec::new() })
}

/// The longest subject id, in bytes: a folder name's limit on common file systems.
const MAX_ID_BYTES: usize = 255;

/// A subject id that is safe as a folder name.
fn check_id(id: &str) -> Result<(), String> {
    if id.is_empty() {
        return Err("the subject is empty".into());
    }
    if id.len() > MAX_ID_BYTES {
        return Err(format!(
            "subject '{id}' is too long for a folder name ({} bytes, at most {MAX_ID_BYTES})",
            id.len()
        ));
    }
    if id == "." || id == ".." || id.contains(['/', '\\']) || id.chars().any(char::is_control) {
        return Err(format!(
            "subject '{id}' cannot be a folder name (no '/', '\\', control characters, '.' or '..')"
        ));
    }
    Ok(())
}

/// The role of a record: neutral, or an expression at φ ∈ (0, 1].
fn role(record: &Record) -> Result<Role, String> {
    let name = record.expression.trim();
    let neutral = name.eq_ignore_ascii_case("neutral");
    let expression = if neutral {
        None
    } else {
        Some(name.parse::<Expression>().map_err(|e| format!("{e}, or neutral"))?)
    };
    let phi = record.intensity.unwrap_or(if neutral { 0.0 } else { 1.0 });
    if !(0.0..=1.0).contains(&phi) {
        return Err(format!("intensity {phi} is outside [0, 1]"));
    }
    match expression {
        None if phi != 0.0 => Err(format!("a neutral face has intensity 0, not {phi}")),
        None => Ok(Role::Neutral),
        Some(_) if phi == 0.0 => Ok(Role::Neutral),
        // φ is kept in f32: a positive intensity below its smallest would become an
        // intermediate intensity of 0, which no dataset can hold.
        Some(_) if phi as f32 == 0.0 => Err(format!(
            "intensity {phi:e} is above 0 but too small to keep (the smallest is {:e}); 0 is the \
             neutral face",
            f32::from_bits(1)
        )),
        Some(e) => Ok(Role::Expression(e, (phi as f32).to_bits())),
    }
}

/// The records of a CSV listing with their row names.
fn read_csv(listing: &Path) -> Result<Vec<(String, Record)>, ImportError> {
    let source = |problem: String| ImportError::Source { path: listing.to_path_buf(), problem };
    let mut reader = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .flexible(false)
        .from_path(listing)
        .map_err(|e| source(format!("cannot read the listing ({e})")))?;
    let header_err = |problem: String| ImportError::Row {
        path: listing.to_path_buf(),
        row: "header (line 1)".into(),
        problem,
    };
    let header = reader.headers().map_err(|e| header_err(csv_problem(&e)))?.clone();
    let mut at = [0usize; 5];
    for (slot, column) in at.iter_mut().zip(COLUMNS) {
        *slot = header.iter().position(|h| h.eq_ignore_ascii_case(column)).ok_or_else(|| {
            header_err(format!(
                "missing column '{column}' (the header must name {})",
                COLUMNS.join(",")
            ))
        })?;
    }
    let mut records = Vec::new();
    for (i, result) in reader.records().enumerate() {
        let row = |line: Option<u64>| match line {
            Some(line) => format!("row {} (line {line})", i + 1),
            None => format!("row {}", i + 1),
        };
        let record = result.map_err(|e| {
            let line = e.position().map(|p| p.line());
            ImportError::Row {
                path: listing.to_path_buf(),
                row: row(line),
                problem: csv_problem(&e),
            }
        })?;
        let row = row(record.position().map(|p| p.line()));
        let field = |k: usize| record.get(at[k]).unwrap_or("").to_string();
        let intensity = match field(2).as_str() {
            "" => None,
            text => Some(text.parse::<f64>().map_err(|_| ImportError::Row {
                path: listing.to_path_buf(),
                row: row.clone(),
                problem: format!("intensity '{text}' is not a number"),
            })?),
        };
        let record = Record {
            subject: field(0),
            expression: field(1),
            intensity,
            image: field(3),
            landmarks: field(4),
        };
        for (k, value) in [(3, &record.image), (4, &record.landmarks)] {
            if value.is_empty() {
                return Err(ImportError::Row {
                    path: listing.to_path_buf(),
                    row,
                    problem: format!("the {} column is empty", COLUMNS[k]),
                });
            }
        }
        records.push((row, record));
    }
    Ok(records)
}

/// csv's error without its own position (the row is named separately).
fn csv_problem(e: &csv::Error) -> String {
    match e.kind() {
        csv::ErrorKind::UnequalLengths { expected_len, len, .. } => {
            format!("{len} fields, but the header has {expected_len}")
        }
        csv::ErrorKind::Utf8 { .. } => "not text (invalid UTF-8 bytes)".into(),
        _ => e.to_string(),
    }
}

/// The records of a JSON listing (an array of objects) with their row names.
fn read_json(listing: &Path) -> Result<Vec<(String, Record)>, ImportError> {
    let source = |problem: String| ImportError::Source { path: listing.to_path_buf(), problem };
    let bytes =
        std::fs::read(listing).map_err(|e| source(format!("cannot read the listing ({e})")))?;
    let value: serde_json::Value =
        serde_json::from_slice(&bytes).map_err(|e| source(format!("not valid JSON: {e}")))?;
    let serde_json::Value::Array(items) = value else {
        return Err(source("expected a JSON array of records".into()));
    };
    items
        .into_iter()
        .enumerate()
        .map(|(i, item)| {
            let row = format!("row {}", i + 1);
            serde_json::from_value::<Record>(item).map(|r| (row.clone(), r)).map_err(|e| {
                ImportError::Row { path: listing.to_path_buf(), row, problem: e.to_string() }
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rec(expression: &str, intensity: Option<f64>) -> Record {
        Record {
            subject: "a".into(),
            expression: expression.into(),
            intensity,
            image: "i.png".into(),
            landmarks: "l.pts".into(),
        }
    }

    #[test]
    fn roles_follow_expression_and_intensity() {
        assert_eq!(role(&rec("neutral", None)), Ok(Role::Neutral));
        assert_eq!(role(&rec("Happy", Some(0.0))), Ok(Role::Neutral));
        assert_eq!(
            role(&rec("happy", None)),
            Ok(Role::Expression(Expression::Happy, 1f32.to_bits()))
        );
        assert_eq!(
            role(&rec("contempt", Some(0.25))),
            Ok(Role::Expression(Expression::Contempt, 0.25f32.to_bits()))
        );
        assert_eq!(
            role(&rec("neutral", Some(0.5))),
            Err("a neutral face has intensity 0, not 0.5".into())
        );
        assert_eq!(role(&rec("happy", Some(1.5))), Err("intensity 1.5 is outside [0, 1]".into()));
        assert!(role(&rec("joy", None)).unwrap_err().ends_with("contempt), or neutral"));
        assert!(check_id("..").is_err() && check_id("a/b").is_err() && check_id("").is_err());
        assert!(check_id("S005").is_ok());
    }
}
