//! The Extended Cohn-Kanade dataset (CK+, Lucey et al. 2010), read from its distribution tree:
//!
//! ```text
//! ROOT/
//!   cohn-kanade-images/S005/001/S005_001_00000001.png … S005_001_00000011.png
//!   Landmarks/S005/001/S005_001_00000001_landmarks.txt …     (68 points per frame)
//!   Emotion/S005/001/S005_001_00000011_emotion.txt           (labelled sequences only)
//! ```
//!
//! File formats: [`crate::landmarks::ckplus`] (landmarks are 0-based pixels unless
//! [`CkplusOptions::origin`] says otherwise).
//!
//! # From sequences to a facefuse dataset
//!
//! A CK+ sequence runs from a neutral face (its first frame) to the peak of one expression (its
//! last frame, the one the emotion label names). Of `n` frames, frame `i` has intensity
//! φ = i / (n − 1): the first is φ = 0, the last the peak (φ = 1), the frames between become
//! intermediate intensities. Skipped frames keep their place in the count, so the φ of the
//! others does not depend on what was skipped.
//!
//! - A subject's **neutral face** is the first frame of its first labelled sequence (in folder
//!   order) whose first frame is usable: CK+ has no separate neutral image, every sequence
//!   starts from one, and the first session is the one least affected by what came after. The
//!   first frames of its other sequences are not used.
//! - Each labelled sequence gives its expression's **peak** and **intermediate intensities**. A
//!   subject with two sequences of one label keeps the first, the other is left out.
//! - Label 2, **contempt**, is kept as a seventh expression ([`Expression::Contempt`]); label 0
//!   (neutral) sequences have no expression to learn from and are left out.
//! - Subject ids are the folder names (`S005`).
//!
//! # What is left out
//!
//! Every item left out is listed with its reason ([`Skipped`]): a sequence without an emotion
//! file (most of CK+'s 593 sequences: 327 are labelled) or with a bad one; a frame without a
//! landmark file, with an unreadable one, with another count than 68, with points outside its
//! image (landmarks of another frame size), or whose image cannot be read; a sequence whose peak
//! frame was left out; a subject without a usable neutral face. Frames, sequences and subjects
//! are read in sorted order, so the list is the same on every run.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use rayon::prelude::*;

use super::{ImportError, Imported, Skipped, normalized_face};
use crate::dataset::manifest::{Frame, Scheme};
use crate::dataset::{Dataset, Face, Subject};
use crate::expression::Expression;
use crate::landmarks::ckplus::{self, Emotion};
use crate::landmarks::pts::Origin;

/// The folder of frames.
pub const IMAGES_DIR: &str = "cohn-kanade-images";
/// The folder of landmark files.
pub const LANDMARKS_DIR: &str = "Landmarks";
/// The folder of emotion labels.
pub const EMOTION_DIR: &str = "Emotion";

/// Options of [`read`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CkplusOptions {
    /// Where pixel coordinates start in the landmark files.
    pub origin: Origin,
}

impl Default for CkplusOptions {
    /// 0-based landmarks (CK+ documents no origin; see [`crate::landmarks::ckplus`]).
    fn default() -> Self {
        CkplusOptions { origin: Origin::ZeroBased }
    }
}

/// Whether `path` is the root of a CK+ tree: a folder holding [`IMAGES_DIR`].
pub fn is_ckplus_tree(path: &Path) -> bool {
    path.join(IMAGES_DIR).is_dir()
}

/// The sorted entries of a folder that satisfy `keep` (unreadable entries are ignored).
fn sorted_entries(dir: &Path, keep: impl Fn(&Path) -> bool) -> std::io::Result<Vec<PathBuf>> {
    let mut out: Vec<PathBuf> = std::fs::read_dir(dir)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| keep(p))
        .collect();
    out.sort();
    Ok(out)
}

fn file_name(p: &Path) -> String {
    p.file_name().map_or(String::new(), |n| n.to_string_lossy().into_owned())
}

/// One frame that passed every check.
struct GoodFrame {
    index: usize,
    face: Face,
}

/// A labelled sequence after its frames were checked.
struct Sequence {
    name: String,
    expression: Expression,
    num_frames: usize,
    /// Frame 0, when usable (a neutral candidate).
    first: Option<Face>,
    /// Frames 1 … n − 1 that passed.
    rest: Vec<GoodFrame>,
}

/// Reads a CK+ tree (see the module docs), checking every frame it uses, in parallel over
/// subjects. Fails only when the tree's folders are missing or no subject is usable.
pub fn read(root: &Path, options: &CkplusOptions) -> Result<Imported, ImportError> {
    let source = |problem: String| ImportError::Source { path: root.to_path_buf(), problem };
    let images = root.join(IMAGES_DIR);
    if !images.is_dir() {
        return Err(source(format!(
            "not a CK+ tree: it has no {IMAGES_DIR}/ folder (expected {IMAGES_DIR}/, \
             {LANDMARKS_DIR}/ and {EMOTION_DIR}/)"
        )));
    }
    for dir in [LANDMARKS_DIR, EMOTION_DIR] {
        if !root.join(dir).is_dir() {
            return Err(source(format!("the CK+ tree has no {dir}/ folder")));
        }
    }
    let subjects = sorted_entries(&images, Path::is_dir)
        .map_err(|e| source(format!("cannot list {}: {e}", images.display())))?;
    let reader = Reader { root, origin: options.origin };
    let per_subject: Vec<(Option<Subject>, Vec<Skipped>)> =
        subjects.par_iter().map(|dir| reader.subject(dir)).collect();
    let mut out = Vec::new();
    let mut skipped = Vec::new();
    for (subject, left_out) in per_subject {
        out.extend(subject);
        skipped.extend(left_out);
    }
    if out.is_empty() {
        return Err(ImportError::Empty { path: root.to_path_buf(), skipped });
    }
    let dataset = Dataset {
        name: root.display().to_string(),
        scheme: Scheme::Ibug68,
        frame: Frame::Canonical,
        subjects: out,
    };
    Ok(Imported { dataset, skipped })
}

struct Reader<'a> {
    root: &'a Path,
    origin: Origin,
}

impl Reader<'_> {
    /// A subject folder of `cohn-kanade-images/`: its labelled sequences, neutral and faces.
    fn subject(&self, dir: &Path) -> (Option<Subject>, Vec<Skipped>) {
        let id = file_name(dir);
        let mut skipped = Vec::new();
        let sequence_dirs = match sorted_entries(dir, Path::is_dir) {
            Ok(d) => d,
            Err(e) => {
                skipped.push(Skipped {
                    path: dir.to_path_buf(),
                    reason: format!("cannot list the subject's sequences ({e})"),
                });
                return (None, skipped);
            }
        };
        let mut sequences: Vec<Sequence> = Vec::new();
        for seq_dir in &sequence_dirs {
            if let Some(seq) = self.sequence(&id, seq_dir, &mut skipped) {
                if let Some(first) = sequences.iter().find(|s| s.expression == seq.expression) {
                    skipped.push(Skipped {
                        path: seq_dir.clone(),
                        reason: format!(
                            "subject {id} already has {} from sequence {}; this one is left out",
                            seq.expression, first.name
                        ),
                    });
                } else {
                    sequences.push(seq);
                }
            }
        }
        let Some(neutral) = sequences.iter_mut().find_map(|s| s.first.take()) else {
            skipped.push(Skipped {
                path: dir.to_path_buf(),
                reason: if sequences.is_empty() {
                    "no usable labelled sequence; the subject is left out".into()
                } else {
                    "no labelled sequence has a usable first frame (the neutral face); the \
                     subject is left out"
                        .into()
                },
            });
            return (None, skipped);
        };
        let mut expressions = BTreeMap::new();
        let mut intensities = BTreeMap::new();
        for seq in sequences {
            let last = seq.num_frames - 1;
            let mut between = Vec::new();
            for frame in seq.rest {
                if frame.index == last {
                    expressions.insert(seq.expression, frame.face);
                } else {
                    between.push((frame.index as f32 / last as f32, frame.face));
                }
            }
            if !between.is_empty() {
                intensities.insert(seq.expression, between);
            }
        }
        let subject = Subject { id, neutral, expressions, intensities, synthetic: None };
        (Some(subject), skipped)
    }

    /// A sequence folder: its label and checked frames, or `None` (recorded in `skipped`) when
    /// it is unlabelled, badly labelled, too short, or its peak frame is unusable.
    fn sequence(&self, id: &str, dir: &Path, skipped: &mut Vec<Skipped>) -> Option<Sequence> {
        let name = file_name(dir);
        let mut skip = |path: PathBuf, reason: String| skipped.push(Skipped { path, reason });
        let emotion_dir = self.root.join(EMOTION_DIR).join(id).join(&name);
        let emotion_files =
            sorted_entries(&emotion_dir, |p| p.is_file() && file_name(p).ends_with("_emotion.txt"))
                .unwrap_or_default();
        let emotion_file = match emotion_files.as_slice() {
            [] => {
                skip(
                    dir.to_path_buf(),
                    format!(
                        "no emotion file in {}: the sequence is unlabelled",
                        emotion_dir.display()
                    ),
                );
                return None;
            }
            [one] => one,
            [first, ..] => {
                skip(
                    first.clone(),
                    format!(
                        "{} emotion files for one sequence; the sequence is left out",
                        emotion_files.len()
                    ),
                );
                return None;
            }
        };
        let label = ckplus::read_bytes(emotion_file)
            .map_err(|e| format!("cannot read the emotion file ({e})"))
            .and_then(|b| ckplus::parse_emotion(&b).map_err(|e| e.to_string()));
        let expression = match label {
            Ok(Emotion::Expression(e)) => e,
            Ok(Emotion::Neutral) => {
                skip(
                    emotion_file.clone(),
                    "labelled 0 (neutral): no expression to learn; the sequence is left out".into(),
                );
                return None;
            }
            Err(problem) => {
                skip(emotion_file.clone(), format!("{problem}; the sequence is left out"));
                return None;
            }
        };
        let frames = sorted_entries(dir, |p| {
            p.is_file() && p.extension().is_some_and(|e| e.eq_ignore_ascii_case("png"))
        })
        .unwrap_or_default();
        if frames.len() < 2 {
            skip(
                dir.to_path_buf(),
                format!(
                    "{} PNG frames: a sequence needs a neutral first and a peak last frame",
                    frames.len()
                ),
            );
            return None;
        }
        let landmark_dir = self.root.join(LANDMARKS_DIR).join(id).join(&name);
        let mut check = |index: usize| -> Option<Face> {
            let image = &frames[index];
            let stem =
                image.file_stem().map_or(String::new(), |s| s.to_string_lossy().into_owned());
            let landmarks = landmark_dir.join(format!("{stem}_landmarks.txt"));
            match self.frame(image, &landmarks) {
                Ok(face) => Some(face),
                Err((path, reason)) => {
                    skip(path, reason);
                    None
                }
            }
        };
        let first = check(0);
        let last = frames.len() - 1;
        let rest: Vec<GoodFrame> = (1..frames.len())
            .filter_map(|index| check(index).map(|face| GoodFrame { index, face }))
            .collect();
        if rest.last().is_none_or(|f| f.index != last) {
            skip(
                dir.to_path_buf(),
                format!(
                    "its last frame {} (the {expression} peak) was left out, and the sequence \
                     with it",
                    file_name(&frames[last])
                ),
            );
            return None;
        }
        Some(Sequence { name, expression, num_frames: frames.len(), first, rest })
    }

    /// One frame: its landmark file parsed, 68 points inside the image, normalizable. The error
    /// names the file at fault.
    fn frame(&self, image: &Path, landmarks: &Path) -> Result<Face, (PathBuf, String)> {
        let at_landmarks = |reason: String| (landmarks.to_path_buf(), reason);
        if !landmarks.exists() {
            return Err(at_landmarks(format!(
                "missing: frame {} has no landmark file",
                file_name(image)
            )));
        }
        let bytes = ckplus::read_bytes(landmarks)
            .map_err(|e| at_landmarks(format!("cannot read the landmark file ({e})")))?;
        let shape = ckplus::parse_landmarks(&bytes, self.origin)
            .map_err(|e| at_landmarks(e.to_string()))?;
        let size = crate::io::image_dimensions(image)
            .map_err(|e| (image.to_path_buf(), e.problem.clone()))?;
        normalized_face(image, shape, size).map_err(at_landmarks)
    }
}
