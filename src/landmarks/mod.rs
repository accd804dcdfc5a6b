//! Landmark shapes: the [`Shape`] type, the iBUG-68 scheme ([`ibug68`]), and the file formats
//! ([`pts`] for iBUG/300-W `.pts`, [`json`] for facefuse's JSON form, [`ckplus`] for the
//! landmark and emotion files of the CK+ dataset).
//!
//! Coordinates follow docs/design.md: x = column, y = row, origin at the centre of the top-left pixel.

pub mod ckplus;
pub mod ibug68;
pub mod json;
pub mod pts;
pub mod turn;

use glam::Vec2;
use serde::{Deserialize, Serialize};

/// A set of landmark points in image pixels (docs/design.md pixel convention).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default)]
#[serde(transparent)]
pub struct Shape {
    /// The points, in the order of the landmark scheme.
    pub points: Vec<Vec2>,
}

impl Shape {
    /// Wraps a point list.
    pub fn new(points: Vec<Vec2>) -> Self {
        Self { points }
    }

    /// Number of points.
    pub fn num_points(&self) -> usize {
        self.points.len()
    }

    /// Mean of the points (the origin for an empty shape).
    pub fn centroid(&self) -> Vec2 {
        if self.points.is_empty() {
            return Vec2::ZERO;
        }
        self.points.iter().copied().sum::<Vec2>() / self.points.len() as f32
    }

    /// Axis-aligned bounding box as `(min, max)`; `None` for an empty shape.
    pub fn bounds(&self) -> Option<(Vec2, Vec2)> {
        let first = *self.points.first()?;
        Some(self.points.iter().fold((first, first), |(lo, hi), &p| (lo.min(p), hi.max(p))))
    }

    /// Index of the first point that is not finite, if any.
    pub fn first_non_finite(&self) -> Option<usize> {
        self.points.iter().position(|p| !p.is_finite())
    }

    /// The shape with `f` applied to every point.
    pub fn map(&self, f: impl Fn(Vec2) -> Vec2) -> Shape {
        Shape { points: self.points.iter().map(|&p| f(p)).collect() }
    }

    /// Root-mean-square distance between corresponding points; `None` if the counts differ.
    pub fn rmse(&self, other: &Shape) -> Option<f32> {
        if self.num_points() != other.num_points() || self.points.is_empty() {
            return None;
        }
        let sum: f32 =
            self.points.iter().zip(&other.points).map(|(a, b)| a.distance_squared(*b)).sum();
        Some((sum / self.num_points() as f32).sqrt())
    }
}

/// A landmark file that could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum LandmarkError {
    /// The file could not be opened or read.
    #[error("cannot read landmarks {path}: {source}")]
    Read {
        /// The file.
        path: std::path::PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The file is larger than any landmark file should be.
    #[error(
        "landmarks {path}: the file is {size} bytes, more than the {MAX_FILE_BYTES}-byte limit"
    )]
    TooLarge {
        /// The file.
        path: std::path::PathBuf,
        /// Its size.
        size: u64,
    },
    /// A `.pts` file is malformed.
    #[error("landmarks {path}: {source}")]
    Pts {
        /// The file.
        path: std::path::PathBuf,
        /// Line and problem.
        source: pts::PtsSyntaxError,
    },
    /// A JSON landmark file is malformed.
    #[error("landmarks {path}: {problem}")]
    Json {
        /// The file.
        path: std::path::PathBuf,
        /// The problem.
        problem: String,
    },
    /// The file name has no known landmark extension.
    #[error("landmarks {path}: unknown landmark format (expected a .pts or .json file)")]
    UnknownFormat {
        /// The file.
        path: std::path::PathBuf,
    },
    /// Writing failed.
    #[error("cannot write landmarks {path}: {source}")]
    Write {
        /// The file.
        path: std::path::PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
}

/// Largest landmark file read (1 MiB holds 10 000 points several times over).
pub const MAX_FILE_BYTES: u64 = 1 << 20;

/// The prefix a syntax error names its line with, "line N: " (lines count from 1); none for a
/// problem of the file as a whole (line 0), which no line would locate.
pub(crate) fn at_line(line: usize) -> String {
    if line == 0 { String::new() } else { format!("line {line}: ") }
}

/// Reads a landmark file by extension: `.pts` (with `origin`) or `.json` (always 0-based).
pub fn read(path: &std::path::Path, origin: pts::Origin) -> Result<Shape, LandmarkError> {
    use std::io::Read as _;
    let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    if !matches!(ext.as_deref(), Some("pts" | "json")) {
        return Err(LandmarkError::UnknownFormat { path: path.to_path_buf() });
    }
    let read_err = |source| LandmarkError::Read { path: path.to_path_buf(), source };
    let file = std::fs::File::open(path).map_err(read_err)?;
    let size = file.metadata().map_err(read_err)?.len();
    if file.metadata().map_err(read_err)?.is_dir() {
        return Err(read_err(std::io::Error::other("it is a folder, not a file")));
    }
    if size > MAX_FILE_BYTES {
        return Err(LandmarkError::TooLarge { path: path.to_path_buf(), size });
    }
    let mut bytes = Vec::with_capacity(size as usize);
    file.take(MAX_FILE_BYTES + 1).read_to_end(&mut bytes).map_err(read_err)?;
    if ext.as_deref() == Some("json") {
        json::parse(&bytes)
            .map_err(|problem| LandmarkError::Json { path: path.to_path_buf(), problem })
    } else {
        pts::parse(&bytes, origin)
            .map_err(|source| LandmarkError::Pts { path: path.to_path_buf(), source })
    }
}

/// Checks that every landmark is finite and inside a `width`×`height` image (pixel centres run
/// from 0 to size − 1, so the image covers [−0.5, size − 0.5]).
pub fn check_inside(shape: &Shape, width: u32, height: u32) -> Result<(), String> {
    for (i, p) in shape.points.iter().enumerate() {
        if !p.is_finite() {
            return Err(format!("point {i} is not finite"));
        }
        let inside =
            p.x >= -0.5 && p.y >= -0.5 && p.x <= width as f32 - 0.5 && p.y <= height as f32 - 0.5;
        if !inside {
            return Err(format!(
                "point {i} ({}, {}) lies outside the {width}×{height} image",
                p.x, p.y
            ));
        }
    }
    Ok(())
}

/// Writes a landmark file by extension (`.pts` with `origin`, or `.json`), atomically: a
/// temporary file in the same folder, renamed over the target.
pub fn write(
    path: &std::path::Path,
    shape: &Shape,
    origin: pts::Origin,
) -> Result<(), LandmarkError> {
    let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    let text = match ext.as_deref() {
        Some("pts") => pts::format(shape, origin),
        Some("json") => json::format(shape),
        _ => return Err(LandmarkError::UnknownFormat { path: path.to_path_buf() }),
    };
    crate::io::write_atomic(path, text.as_bytes())
        .map_err(|source| LandmarkError::Write { path: path.to_path_buf(), source })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn read_names_the_file_and_problem() {
        let dir = tempfile::tempdir().unwrap();
        let missing = dir.path().join("missing.pts");
        let e = read(&missing, pts::Origin::OneBased).unwrap_err().to_string();
        assert!(e.starts_with(&format!("cannot read landmarks {}: ", missing.display())), "{e}");

        let bad = dir.path().join("bad.pts");
        std::fs::write(&bad, "version: 1\nn_points: 68\n{\n1 2\n}\n").unwrap();
        assert_eq!(
            read(&bad, pts::Origin::OneBased).unwrap_err().to_string(),
            format!("landmarks {}: n_points is 68 but the file has 1 points", bad.display())
        );

        let txt = dir.path().join("face.txt");
        std::fs::write(&txt, "1 2\n").unwrap();
        assert!(
            read(&txt, pts::Origin::OneBased)
                .unwrap_err()
                .to_string()
                .contains("unknown landmark format")
        );

        let folder = dir.path().join("folder.pts");
        std::fs::create_dir(&folder).unwrap();
        assert!(
            read(&folder, pts::Origin::OneBased)
                .unwrap_err()
                .to_string()
                .contains("it is a folder")
        );

        let big = dir.path().join("big.json");
        std::fs::write(&big, vec![b' '; (MAX_FILE_BYTES + 1) as usize]).unwrap();
        assert!(matches!(read(&big, pts::Origin::OneBased), Err(LandmarkError::TooLarge { .. })));
    }

    #[test]
    fn write_then_read_both_formats() {
        let dir = tempfile::tempdir().unwrap();
        let shape = Shape::new(vec![glam::Vec2::new(3.5, 4.25), glam::Vec2::new(0.0, 7.0)]);
        for name in ["a.pts", "a.json"] {
            let path = dir.path().join(name);
            write(&path, &shape, pts::Origin::OneBased).unwrap();
            assert_eq!(read(&path, pts::Origin::OneBased).unwrap(), shape);
        }
        let on_disk = std::fs::read_to_string(dir.path().join("a.pts")).unwrap();
        assert_eq!(on_disk, "version: 1\nn_points: 2\n{\n4.5 5.25\n1 8\n}\n");
    }
}
