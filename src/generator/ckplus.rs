//! Synthetic faces written in the layout of the CK+ distribution (`facefuse synth --layout
//! ckplus`), so that the CK+ importer ([`crate::dataset::import::ckplus`]) can be run and tested
//! without the real dataset, which may not be shipped:
//!
//! ```text
//! DIR/cohn-kanade-images/S001/002/S001_002_00000001.png …   (640 × 490, 8-bit grey, as CK+)
//! DIR/Landmarks/S001/002/S001_002_00000001_landmarks.txt …  (68 points, 0-based, CK+ style)
//! DIR/Emotion/S001/002/S001_002_00000005_emotion.txt        (the label, after the last frame)
//! ```
//!
//! Subject `i` (`S001` is index 0) of the seed has three labelled sequences, of the expressions
//! [`Expression::EVERY`]`[(3i + k) mod 7]`, k = 0, 1, 2, so seven subjects give every expression,
//! contempt included, three times. Sequence k has `4 + (i + k) mod 3` frames at
//! φ = 0, 1/(n − 1), … 1: neutral first, the peak last, as CK+ sequences run. Each sequence is
//! photographed in its own pose (rotation up to ±0.08 rad, scale 1.7–2.0, an offset) on the
//! canvas, so importing exercises the normalization by the eye centres.
//!
//! Awkward cases that the importer must leave out with a reason ([`AWKWARD`]), where the subject
//! exists:
//!
//! - `S001` has an extra first sequence, `001`, without an emotion file (so its neutral face
//!   comes from sequence `002`, its first labelled one);
//! - `S002_001_00000004.png` has no landmark file;
//! - `S003_001_00000003_landmarks.txt` has 67 lines;
//! - `S004_002_00000004_landmarks.txt` holds the landmarks of a 1.6× larger image (outside this
//!   one);
//! - `S005_001_00000003.png` is cut short (its header reads, its pixels do not).
//!
//! Frame files are numbered from 1, as CK+'s are: frame index `f` is `…_{f + 1:08}.png`.

use std::path::{Path, PathBuf};

use glam::Vec2;
use rayon::prelude::*;

use super::{Pose, subject};
use crate::expression::Expression;
use crate::landmarks::ckplus::{format_emotion, format_landmarks};
use crate::landmarks::pts::Origin;

/// Canvas of every frame, CK+'s most common frame size.
pub const CANVAS: (u32, u32) = (640, 490);

/// The awkward cases, one line each, as the module docs list them.
pub const AWKWARD: [&str; 5] = [
    "S001/001: a sequence without an emotion file",
    "S002_001_00000004.png: no landmark file",
    "S003_001_00000003_landmarks.txt: 67 lines",
    "S004_002_00000004_landmarks.txt: the landmarks of a 1.6x larger image",
    "S005_001_00000003.png: a truncated PNG",
];

/// What is wrong with one frame, on purpose.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Fault {
    None,
    NoLandmarks,
    ShortLandmarks,
    LargerImage,
    TruncatedImage,
}

/// One sequence to write.
#[derive(Clone, Debug)]
struct SequencePlan {
    subject: usize,
    name: String,
    expression: Expression,
    labelled: bool,
    num_frames: usize,
    pose: Pose,
}

/// What [`write()`] wrote.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TreeSummary {
    /// Subjects.
    pub num_subjects: usize,
    /// Sequences, labelled or not.
    pub num_sequences: usize,
    /// PNG frames.
    pub num_frames: usize,
}

/// CK+'s subject id of index `i`: `S001` for 0.
pub fn subject_id(i: usize) -> String {
    format!("S{:03}", i + 1)
}

/// The pose of one sequence, from the seed, the subject and the sequence alone.
fn sequence_pose(seed: u64, subject: usize, sequence: usize) -> Pose {
    use rand::{Rng as _, SeedableRng as _};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(
        seed ^ (0x0C4B_5EC0_u64 + 64 * subject as u64 + sequence as u64).rotate_left(23),
    );
    Pose {
        rotation: rng.random_range(-0.08..=0.08),
        scale: rng.random_range(1.7..=2.0),
        offset: Vec2::new(rng.random_range(-40.0..=40.0), rng.random_range(-10.0..=20.0)),
        canvas: CANVAS,
        yaw: 0.0,
    }
}

fn plan(seed: u64, num_subjects: usize) -> Vec<SequencePlan> {
    let mut out = Vec::new();
    for i in 0..num_subjects {
        // S001 starts with an unlabelled sequence: its labelled ones are numbered from 002.
        let first = if i == 0 { 2 } else { 1 };
        if i == 0 {
            out.push(SequencePlan {
                subject: 0,
                name: "001".into(),
                expression: Expression::Happy,
                labelled: false,
                num_frames: 4,
                pose: sequence_pose(seed, 0, 0),
            });
        }
        for k in 0..3 {
            let number = first + k;
            out.push(SequencePlan {
                subject: i,
                name: format!("{number:03}"),
                expression: Expression::EVERY[(3 * i + k) % Expression::EVERY.len()],
                labelled: true,
                num_frames: 4 + (i + k) % 3,
                pose: sequence_pose(seed, i, number),
            });
        }
    }
    out
}

fn fault(seq: &SequencePlan, frame: usize) -> Fault {
    match (seq.subject, seq.name.as_str(), frame) {
        (1, "001", 3) => Fault::NoLandmarks,
        (2, "001", 2) => Fault::ShortLandmarks,
        (3, "002", 3) => Fault::LargerImage,
        (4, "001", 2) => Fault::TruncatedImage,
        _ => Fault::None,
    }
}

/// Number of frames [`write()`] writes for `num_subjects` subjects (for a progress bar).
pub fn num_frames(seed: u64, num_subjects: usize) -> usize {
    plan(seed, num_subjects).iter().map(|s| s.num_frames).sum()
}

/// An I/O error naming its file.
fn at(path: &Path) -> impl Fn(std::io::Error) -> std::io::Error + '_ {
    move |e| std::io::Error::new(e.kind(), format!("{}: {e}", path.display()))
}

/// Writes the CK+-layout tree of `num_subjects` subjects of `seed` into the existing folder
/// `dir`, rendering frames in parallel; `progress` is called once per frame. Deterministic:
/// the same seed writes the same bytes.
pub fn write(
    dir: &Path,
    seed: u64,
    num_subjects: usize,
    progress: &(dyn Fn() + Sync),
) -> std::io::Result<TreeSummary> {
    let sequences = plan(seed, num_subjects);
    let people: Vec<super::Subject> = (0..num_subjects).map(|i| subject(seed, i)).collect();
    let folder = |top: &str, seq: &SequencePlan| -> PathBuf {
        dir.join(top).join(subject_id(seq.subject)).join(&seq.name)
    };
    for seq in &sequences {
        for top in ["cohn-kanade-images", "Landmarks", "Emotion"] {
            if top == "Emotion" && !seq.labelled {
                continue;
            }
            let path = folder(top, seq);
            crate::io::create_dir_all(&path).map_err(at(&path))?;
        }
    }
    let frames: Vec<(&SequencePlan, usize)> =
        sequences.iter().flat_map(|s| (0..s.num_frames).map(move |f| (s, f))).collect();
    frames.par_iter().try_for_each(|&(seq, index)| -> std::io::Result<()> {
        let person = &people[seq.subject];
        let phi = index as f32 / (seq.num_frames - 1) as f32;
        let expression = (index > 0).then_some((seq.expression, phi));
        let (rgba, mut shape) = person.render_posed(expression, &seq.pose);
        let stem = format!("{}_{}_{:08}", subject_id(seq.subject), seq.name, index + 1);
        let image_path = folder("cohn-kanade-images", seq).join(format!("{stem}.png"));
        // CK+'s frames are 8-bit grey.
        let grey = image::imageops::grayscale(&rgba);
        let colour = image::ExtendedColorType::L8;
        let mut png = crate::io::encode_png_of(grey.as_raw(), grey.width(), grey.height(), colour)?;
        let fault = fault(seq, index);
        if fault == Fault::TruncatedImage {
            png.truncate(png.len() / 2);
        }
        crate::io::write_atomic(&image_path, &png).map_err(at(&image_path))?;
        let landmarks_path = folder("Landmarks", seq).join(format!("{stem}_landmarks.txt"));
        match fault {
            Fault::NoLandmarks => {}
            Fault::ShortLandmarks => shape.points.truncate(67),
            Fault::LargerImage => shape = shape.map(|p| p * 1.6),
            Fault::None | Fault::TruncatedImage => {}
        }
        if fault != Fault::NoLandmarks {
            let text = format_landmarks(&shape, Origin::ZeroBased);
            crate::io::write_atomic(&landmarks_path, text.as_bytes())
                .map_err(at(&landmarks_path))?;
        }
        if seq.labelled && index + 1 == seq.num_frames {
            let path = folder("Emotion", seq).join(format!("{stem}_emotion.txt"));
            crate::io::write_atomic(&path, format_emotion(seq.expression).as_bytes())
                .map_err(at(&path))?;
        }
        progress();
        Ok(())
    })?;
    Ok(TreeSummary { num_subjects, num_sequences: sequences.len(), num_frames: frames.len() })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seven_subjects_hold_every_expression_three_times() {
        let plan = plan(1, 7);
        assert_eq!(plan.len(), 22);
        for e in Expression::EVERY {
            let n = plan.iter().filter(|s| s.labelled && s.expression == e).count();
            assert_eq!(n, 3, "{e}");
        }
        assert_eq!(num_frames(1, 7), 4 + 7 * 3 * 5);
    }

    #[test]
    fn posed_faces_fit_the_canvas() {
        for i in 0..7 {
            let person = subject(3, i);
            for k in 0..4 {
                let pose = sequence_pose(3, i, k);
                for e in Expression::EVERY {
                    let shape =
                        person.landmarks(Some((e, 1.0))).map(|p| pose.canvas_from_canonical(p));
                    assert!(crate::landmarks::check_inside(&shape, CANVAS.0, CANVAS.1).is_ok());
                    // The larger-image fault really leaves the image.
                    let big = shape.map(|p| p * 1.6);
                    assert!(crate::landmarks::check_inside(&big, CANVAS.0, CANVAS.1).is_err());
                }
            }
        }
    }
}
