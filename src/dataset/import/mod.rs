//! Importers: datasets in other layouts, read into a [`Dataset`] and written as a facefuse dataset
//! folder ([`super::manifest`]) in the canonical frame.
//!
//! - [`ckplus`]: the Extended Cohn-Kanade tree (`cohn-kanade-images/`, `Landmarks/`, `Emotion/`).
//!   It is lenient, as a real tree needs: what cannot be used (an unlabelled sequence, a frame
//!   without landmarks, …) is left out and listed with the reason ([`Skipped`]).
//! - [`list`]: any dataset described by a CSV or JSON listing of subject, expression, intensity,
//!   image and landmark file. A listing is written by hand or by a script, so it is strict: a bad
//!   row is an error naming the file and the row.
//!
//! Both first read their source into memory: landmarks parsed and checked against their image's
//! size (read from its header), and each face's similarity into the canonical frame computed by
//! its eye centres ([`super::normalize::canonical_from_image`], the paper's §3 normalization).
//! [`write()`] then resamples every image into the 256 × 256 canonical frame and writes the
//! manifest layout into a staging folder that replaces the output only when complete; an image
//! that turns out not to decode is left out there and added to the skipped list.

pub mod ckplus;
pub mod list;

use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};

use glam::Affine2;
use serde::Serialize;

use super::normalize;
use super::{Dataset, DatasetError, Face, ImageSource};
use crate::canonical::CANONICAL_SIZE;
use crate::expression::Expression;
use crate::io::StagedDir;
use crate::landmarks::{Shape, ibug68};

/// A file, sequence or subject an importer left out, and why.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct Skipped {
    /// The file or folder at fault (a missing file is named by the path it should have).
    pub path: PathBuf,
    /// Why it was left out, and what it took along.
    pub reason: String,
}

impl fmt::Display for Skipped {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.path.display(), self.reason)
    }
}

/// A dataset read from another layout, in memory (images are read when written or used), and
/// what was left out.
#[derive(Clone, Debug)]
pub struct Imported {
    /// The usable faces, landmarks already in the canonical frame.
    pub dataset: Dataset,
    /// What was left out, in the order found.
    pub skipped: Vec<Skipped>,
}

/// What [`write()`] wrote.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ImportReport {
    /// The dataset folder.
    pub out: PathBuf,
    /// Subjects written (each with its neutral face).
    pub num_subjects: usize,
    /// Images written: neutral faces, peaks and intermediate intensities.
    pub num_images: usize,
    /// Subjects with a peak (φ = 1) face, per expression.
    pub expressions: BTreeMap<Expression, usize>,
    /// Intermediate-intensity faces (0 < φ < 1), per expression.
    pub intensities: BTreeMap<Expression, usize>,
    /// What was left out, reading and writing.
    pub skipped: Vec<Skipped>,
}

impl ImportReport {
    /// The report as lines of text: counts, then every skipped item with its reason.
    pub fn summary(&self) -> String {
        let list = |m: &BTreeMap<Expression, usize>| {
            m.iter().map(|(e, n)| format!("{e} {n}")).collect::<Vec<_>>().join(", ")
        };
        let peaks: usize = self.expressions.values().sum();
        let between: usize = self.intensities.values().sum();
        let mut text = format!(
            "imported {} subjects, {} images into {}\n  {} neutral faces\n  {peaks} peaks: {}\n  \
             {between} intermediate intensities: {}\n",
            self.num_subjects,
            self.num_images,
            self.out.display(),
            self.num_subjects,
            list(&self.expressions),
            list(&self.intensities),
        );
        if self.skipped.is_empty() {
            text.push_str("skipped nothing\n");
        } else {
            text.push_str(&format!("skipped {}:\n", self.skipped.len()));
            for s in &self.skipped {
                text.push_str(&format!("  {s}\n"));
            }
        }
        text
    }
}

/// An import that cannot be done.
#[derive(Debug, thiserror::Error)]
pub enum ImportError {
    /// The source is missing or not in the expected layout.
    #[error("{path}: {problem}")]
    Source {
        /// The root folder or listing file.
        path: PathBuf,
        /// What is wrong.
        problem: String,
    },
    /// A record of a listing is bad.
    #[error("{path}: {row}: {problem}")]
    Row {
        /// The listing file.
        path: PathBuf,
        /// Which record: `row 3 (line 4)` in a CSV file, `row 3` in JSON, `header (line 1)`.
        row: String,
        /// What is wrong, naming the file where there is one.
        problem: String,
    },
    /// Nothing usable was found.
    #[error("{path}: nothing to import ({} left out{})", skipped.len(), first_reason(skipped))]
    Empty {
        /// The root folder or listing file.
        path: PathBuf,
        /// Everything that was left out.
        skipped: Vec<Skipped>,
    },
    /// The output folder cannot be used.
    #[error(transparent)]
    Output(#[from] crate::io::OutputError),
    /// Writing the dataset failed.
    #[error(transparent)]
    Dataset(#[from] DatasetError),
}

fn first_reason(skipped: &[Skipped]) -> String {
    skipped.first().map_or(String::new(), |s| format!("; the first: {s}"))
}

/// A face in its own image, put into the canonical frame by its eye centres: checks that it has
/// the 68 iBUG points (eye centres need them), that every point lies inside its `width`×`height`
/// image, and that the normalized face lies inside the 256 × 256 frame. The image is resampled
/// when loaded ([`Face::load_image`]). The error is the reason, without the file's name.
pub(crate) fn normalized_face(
    image: &Path,
    shape: Shape,
    (width, height): (u32, u32),
) -> Result<Face, String> {
    if shape.num_points() != ibug68::NUM_POINTS {
        return Err(format!(
            "{} points, but a face needs the {} of the iBUG scheme",
            shape.num_points(),
            ibug68::NUM_POINTS
        ));
    }
    crate::landmarks::check_inside(&shape, width, height).map_err(|p| {
        let name = image
            .file_name()
            .map_or(image.display().to_string(), |n| n.to_string_lossy().into_owned());
        format!("{p} {name} (the landmarks do not fit the image's size)")
    })?;
    // As a dataset's loader refuses it: a face the import wrote must load.
    crate::shape::check_shape(&shape, None).map_err(|p| format!("the face {p}"))?;
    let canonical_from_image: Affine2 = normalize::canonical_from_image(&shape)?;
    let landmarks = shape.map(|p| canonical_from_image.transform_point2(p));
    crate::landmarks::check_inside(&landmarks, CANONICAL_SIZE, CANONICAL_SIZE)
        .map_err(|p| format!("normalized by its eye centres, {p} of the canonical frame"))?;
    Ok(Face {
        landmarks,
        image: ImageSource::File {
            path: image.to_path_buf(),
            canonical_from_image: Some(canonical_from_image),
        },
    })
}

/// Writes an imported dataset into `staged` (created by the caller, so that a non-empty output
/// folder is refused before a long read) in the canonical frame, moves it into place, and
/// reports what it holds. Faces whose image does not decode are left out
/// ([`Dataset::write_readable`]) and added to the skipped list. `progress` is called once per
/// face.
pub fn write(
    imported: Imported,
    staged: StagedDir,
    progress: &(dyn Fn() + Sync),
) -> Result<ImportReport, ImportError> {
    let Imported { dataset, mut skipped } = imported;
    let (manifest, unreadable) = dataset.write_readable(staged.path(), progress)?;
    skipped.extend(unreadable);
    if manifest.subjects.is_empty() {
        return Err(ImportError::Empty { path: PathBuf::from(&dataset.name), skipped });
    }
    let out = staged.commit()?;
    let mut expressions = BTreeMap::new();
    let mut intensities = BTreeMap::new();
    let mut num_images = 0;
    for s in &manifest.subjects {
        num_images += 1 + s.expressions.len();
        for name in s.expressions.keys() {
            if let Ok(e) = name.parse::<Expression>() {
                *expressions.entry(e).or_insert(0) += 1;
            }
        }
        for (name, list) in &s.intensities {
            num_images += list.len();
            if let Ok(e) = name.parse::<Expression>() {
                *intensities.entry(e).or_insert(0) += list.len();
            }
        }
    }
    Ok(ImportReport {
        out,
        num_subjects: manifest.subjects.len(),
        num_images,
        expressions,
        intensities,
        skipped,
    })
}
