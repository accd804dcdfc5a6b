//! facefuse's JSON form of a landmark set, 0-based pixel coordinates (docs/design.md convention):
//!
//! ```json
//! { "format": "facefuse-landmarks", "version": 1, "points": [[123.5, 201.25], …] }
//! ```
//!
//! For convenience the reader also takes a bare array of `[x, y]` pairs, as written by
//! `json.dump(preds.tolist())` from face_alignment or dlib scripts (also 0-based).

use serde::{Deserialize, Serialize};

use super::Shape;
use super::pts::MAX_POINTS;

/// The `format` tag of a landmark JSON file.
pub const FORMAT: &str = "facefuse-landmarks";

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct LandmarkFile {
    format: String,
    version: u32,
    points: Vec<[f64; 2]>,
}

#[derive(Deserialize)]
#[serde(untagged)]
enum AnyLandmarks {
    File(LandmarkFile),
    Bare(Vec<[f64; 2]>),
}

/// Parses landmark JSON (the facefuse form or a bare `[[x, y], …]` array) into a shape.
pub fn parse(bytes: &[u8]) -> Result<Shape, String> {
    if bytes.iter().all(u8::is_ascii_whitespace) {
        return Err("the file is empty".into());
    }
    let value: serde_json::Value =
        serde_json::from_slice(bytes).map_err(|e| format!("not valid JSON: {e}"))?;
    let points = match serde_json::from_value::<AnyLandmarks>(value) {
        Ok(AnyLandmarks::File(f)) => {
            if f.format != FORMAT {
                return Err(format!("format is '{}', expected '{FORMAT}'", f.format));
            }
            if f.version != 1 {
                return Err(format!("unsupported version {} (expected 1)", f.version));
            }
            f.points
        }
        Ok(AnyLandmarks::Bare(points)) => points,
        Err(_) => {
            return Err(format!(
                "expected {{\"format\": \"{FORMAT}\", \"version\": 1, \"points\": [[x, y], …]}} \
                 or an array of [x, y] pairs"
            ));
        }
    };
    if points.is_empty() || points.len() > MAX_POINTS {
        return Err(format!("{} points is out of range (1 to {MAX_POINTS})", points.len()));
    }
    let mut out = Vec::with_capacity(points.len());
    for (i, [x, y]) in points.into_iter().enumerate() {
        let p = glam::Vec2::new(x as f32, y as f32);
        if !p.is_finite() {
            return Err(format!("point {i} ({x:?}, {y:?}) is not finite"));
        }
        out.push(p);
    }
    Ok(Shape::new(out))
}

/// Formats a shape as facefuse landmark JSON.
pub fn format(shape: &Shape) -> String {
    let file = LandmarkFile {
        format: FORMAT.into(),
        version: 1,
        points: shape.points.iter().map(|p| [p.x as f64, p.y as f64]).collect(),
    };
    // Serializing plain numbers and strings cannot fail.
    serde_json::to_string_pretty(&file).unwrap_or_default() + "\n"
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec2;

    #[test]
    fn round_trips_and_reads_bare_arrays() {
        let shape = Shape::new(vec![Vec2::new(0.1, 2.5), Vec2::new(300.75, -1.0)]);
        assert_eq!(parse(format(&shape).as_bytes()).unwrap(), shape);
        assert_eq!(
            parse(b"[[1, 2], [3.5, 4]]").unwrap().points,
            vec![Vec2::new(1.0, 2.0), Vec2::new(3.5, 4.0)]
        );
    }

    #[test]
    fn bad_json_is_explained() {
        assert_eq!(parse(b"").unwrap_err(), "the file is empty");
        assert!(parse(b"{").unwrap_err().starts_with("not valid JSON: EOF while parsing"));
        assert_eq!(parse(b"[]").unwrap_err(), "0 points is out of range (1 to 10000)");
        assert!(parse(b"[[1, 2, 3]]").unwrap_err().starts_with("expected {\"format\""));
        assert_eq!(
            parse(br#"{"format":"other","version":1,"points":[[1,2]]}"#).unwrap_err(),
            "format is 'other', expected 'facefuse-landmarks'"
        );
        assert_eq!(
            parse(br#"{"format":"facefuse-landmarks","version":7,"points":[[1,2]]}"#).unwrap_err(),
            "unsupported version 7 (expected 1)"
        );
        assert_eq!(parse(b"[[1e300, 2]]").unwrap_err(), "point 0 (1e300, 2.0) is not finite");
    }
}
