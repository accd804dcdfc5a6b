//! The body of each fuzz target: one input, any bytes, through one reader of user files. Each
//! returns whether the reader accepted the input, and panics (the finding) where the reader
//! panicked or broke a rule below:
//!
//! - an error of a reader that takes a path names that path;
//! - an error that names a line names one the text has;
//! - what a reader accepts is what its docs promise (finite points, counts in range, sizes within
//!   the limits), and what facefuse writes of it reads back the same.
//!
//! The bodies are shared by both engines (main.rs): the stable one in `cargo test` and libFuzzer.

use std::path::{Path, PathBuf};

use facefuse::dataset::Dataset;
use facefuse::dataset::import::list::{self, ListOptions};
use facefuse::landmarks::ckplus::{self, Emotion};
use facefuse::landmarks::pts::{self, MAX_POINTS, Origin};
use facefuse::landmarks::{self, Shape, json};
use facefuse::model::Model;
use facefuse::timeline::{Timeline, TimelineFile};

/// A folder per target: the input is written here as a file (readers that take a path), beside
/// two subjects of `assets_synthetic/` (images and `.pts` files, and `s000/neutral.json`) for the
/// manifests and listings to name.
pub struct Scratch {
    dir: tempfile::TempDir,
}

impl Scratch {
    pub fn new() -> Scratch {
        // In memory where there is a tmpfs: rewriting a file on ext4 flushes it on close
        // (`auto_da_alloc`), 3 ms an input on these machines against 0.1 ms.
        let builder = tempfile::Builder::new().prefix("facefuse-fuzz-").clone();
        let dir = builder.tempdir_in("/dev/shm").or_else(|_| builder.tempdir()).unwrap();
        let assets = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets_synthetic");
        for subject in ["s000", "s001"] {
            std::fs::create_dir(dir.path().join(subject)).unwrap();
            for entry in std::fs::read_dir(assets.join(subject)).unwrap() {
                let from = entry.unwrap().path();
                std::fs::copy(&from, dir.path().join(subject).join(from.file_name().unwrap()))
                    .unwrap();
            }
        }
        let neutral = landmarks::read(&dir.path().join("s000/neutral.pts"), Origin::OneBased);
        let json = json::format(&neutral.unwrap());
        std::fs::write(dir.path().join("s000/neutral.json"), json).unwrap();
        Scratch { dir }
    }

    pub fn dir(&self) -> &Path {
        self.dir.path()
    }

    /// Writes `bytes` as the file `name` of the folder.
    pub fn write(&self, name: &str, bytes: &[u8]) -> PathBuf {
        let path = self.dir.path().join(name);
        std::fs::write(&path, bytes).unwrap();
        path
    }
}

/// The highest line number an error of `bytes` may name (lines count from 1).
fn num_lines(bytes: &[u8]) -> usize {
    bytes.iter().filter(|&&b| b == b'\n').count() + 1
}

fn check_shape(shape: &Shape) {
    let n = shape.num_points();
    assert!((1..=MAX_POINTS).contains(&n), "{n} points accepted");
    assert_eq!(shape.first_non_finite(), None, "a non-finite point accepted");
}

/// An error of a reader given `path` must say which file it is about.
fn names(error: &dyn std::fmt::Display, path: &Path) {
    let message = error.to_string();
    let path = path.display().to_string();
    assert!(message.contains(&path), "the error does not name {path}: {message}");
}

/// `.pts` (`landmarks::pts::parse`, both origins, and `landmarks::read` of a `.pts` file).
pub fn pts(scratch: &Scratch, bytes: &[u8]) -> bool {
    let mut accepted = false;
    for origin in Origin::ALL {
        match pts::parse(bytes, origin) {
            Ok(shape) => {
                check_shape(&shape);
                let written = pts::format(&shape, origin);
                assert_eq!(pts::parse(written.as_bytes(), origin), Ok(shape), "{written}");
                accepted = true;
            }
            Err(e) => assert!(e.line <= num_lines(bytes), "{e}: past the last line"),
        }
    }
    let path = scratch.write("face.pts", bytes);
    same_as_file(
        landmarks::read(&path, Origin::OneBased),
        pts::parse(bytes, Origin::OneBased),
        &path,
    );
    accepted
}

/// Landmark JSON (`landmarks::json::parse`, and `landmarks::read` of a `.json` file).
pub fn landmark_json(scratch: &Scratch, bytes: &[u8]) -> bool {
    let parsed = json::parse(bytes);
    if let Ok(shape) = &parsed {
        check_shape(shape);
        let written = json::format(shape);
        assert_eq!(json::parse(written.as_bytes()).as_ref(), Ok(shape), "{written}");
    }
    let path = scratch.write("face.json", bytes);
    let accepted = parsed.is_ok();
    same_as_file(landmarks::read(&path, Origin::OneBased), parsed, &path);
    accepted
}

/// The file reader gives what the parser gives, and names the file in its errors.
fn same_as_file<E: std::fmt::Debug>(
    file: Result<Shape, landmarks::LandmarkError>,
    parsed: Result<Shape, E>,
    path: &Path,
) {
    match (file, parsed) {
        (Ok(a), Ok(b)) => assert_eq!(a, b, "the file reader and the parser disagree"),
        (Err(e), Err(_)) => names(&e, path),
        (a, b) => panic!("the file reader and the parser disagree: {a:?} against {b:?}"),
    }
}

/// CK+ landmark files (`landmarks::ckplus::parse_landmarks`, both origins).
pub fn ckplus_landmarks(_: &Scratch, bytes: &[u8]) -> bool {
    let mut accepted = false;
    for origin in Origin::ALL {
        match ckplus::parse_landmarks(bytes, origin) {
            Ok(shape) => {
                check_shape(&shape);
                // CK+ writes Matlab's `%16.7e`, 8 significant digits: the points read back to
                // that precision (and f32 rounding of the origin's offset), not bit for bit.
                const WRITTEN_PRECISION: f32 = 1e-6;
                let written = ckplus::format_landmarks(&shape, origin);
                let back = ckplus::parse_landmarks(written.as_bytes(), origin).unwrap();
                assert_eq!(back.num_points(), shape.num_points());
                for (a, b) in shape.points.iter().zip(&back.points) {
                    let tolerance = WRITTEN_PRECISION * (1.0 + a.abs().max_element());
                    assert!((*a - *b).abs().max_element() <= tolerance, "{a} read back as {b}");
                }
                accepted = true;
            }
            Err(e) => assert!(e.line <= num_lines(bytes), "{e}: past the last line"),
        }
    }
    accepted
}

/// CK+ emotion files (`landmarks::ckplus::parse_emotion`).
pub fn ckplus_emotion(_: &Scratch, bytes: &[u8]) -> bool {
    match ckplus::parse_emotion(bytes) {
        Ok(Emotion::Expression(e)) => {
            let written = ckplus::format_emotion(e);
            assert_eq!(ckplus::parse_emotion(written.as_bytes()), Ok(Emotion::Expression(e)));
            true
        }
        Ok(Emotion::Neutral) => true,
        Err(e) => {
            assert!(e.line <= num_lines(bytes), "{e}: past the last line");
            false
        }
    }
}

/// Dataset manifests (`Dataset::load` of a folder whose `manifest.json` is the input).
pub fn manifest(scratch: &Scratch, bytes: &[u8]) -> bool {
    scratch.write("manifest.json", bytes);
    match Dataset::load(scratch.dir()) {
        Ok(dataset) => {
            assert!(dataset.num_subjects() > 0);
            let points = dataset.num_points();
            for s in &dataset.subjects {
                let faces = std::iter::once(&s.neutral).chain(s.expressions.values());
                for face in faces.chain(s.intensities.values().flatten().map(|(_, f)| f)) {
                    assert_eq!(face.landmarks.num_points(), points);
                    assert_eq!(face.landmarks.first_non_finite(), None);
                }
            }
            true
        }
        Err(e) => {
            names(&e, scratch.dir());
            false
        }
    }
}

/// CSV listings (`dataset::import::list::read` of a `.csv` file).
pub fn listing_csv(scratch: &Scratch, bytes: &[u8]) -> bool {
    listing(scratch, "faces.csv", bytes)
}

/// JSON listings (`dataset::import::list::read` of a `.json` file).
pub fn listing_json(scratch: &Scratch, bytes: &[u8]) -> bool {
    listing(scratch, "faces.json", bytes)
}

fn listing(scratch: &Scratch, name: &str, bytes: &[u8]) -> bool {
    let path = scratch.write(name, bytes);
    match list::read(&path, &ListOptions::default()) {
        Ok(imported) => {
            // What the import accepts, a dataset's loader accepts (`facefuse import list`
            // writes it as one): 68 finite points a face, intensities strictly between 0 and 1.
            assert!(imported.dataset.num_subjects() > 0);
            for s in &imported.dataset.subjects {
                let faces = std::iter::once(&s.neutral).chain(s.expressions.values());
                for face in faces.chain(s.intensities.values().flatten().map(|(_, f)| f)) {
                    assert_eq!(face.landmarks.num_points(), 68);
                    assert_eq!(face.landmarks.first_non_finite(), None);
                }
                for (e, list) in &s.intensities {
                    for (phi, _) in list {
                        assert!(*phi > 0.0 && *phi < 1.0, "{} has {e} at intensity {phi}", s.id);
                    }
                }
            }
            true
        }
        Err(e) => {
            names(&e, &path);
            false
        }
    }
}

/// Model files (`Model::load`). A model that loads is written back the same.
pub fn model(scratch: &Scratch, bytes: &[u8]) -> bool {
    let path = scratch.write("model.json", bytes);
    match Model::load(&path) {
        Ok(model) => {
            let written = model.to_json_string().unwrap();
            let back = Model::from_json_str(&written).unwrap();
            assert_eq!(back.to_json_string().unwrap(), written, "a model read back differs");
            true
        }
        Err(e) => {
            names(&e, &path);
            false
        }
    }
}

/// Timelines (`TimelineFile::load`). A timeline that loads gives every frame intensities in
/// [0, 1], one per expression, and is written back the same.
pub fn timeline(scratch: &Scratch, bytes: &[u8]) -> bool {
    /// f32 interpolation between two values in [0, 1] may round past either by an ulp or two.
    const ROUNDING: f32 = 1e-6;
    let path = scratch.write("timeline.json", bytes);
    match TimelineFile::load(&path) {
        Ok((file, timeline)) => {
            assert_eq!(Timeline::new(&file).as_ref(), Ok(&timeline));
            let n = timeline.num_frames();
            assert!(n >= 1);
            // The first and last frames and a few between (a timeline may have millions).
            let step = (n / 16).max(1);
            for i in (0..n).step_by(step).chain([n - 1]) {
                let w = timeline.frame(i);
                assert_eq!(w.len(), timeline.expressions.len());
                let ok = w.iter().all(|v| (-ROUNDING..=1.0 + ROUNDING).contains(v));
                assert!(ok, "frame {i} of {n} has the intensities {w:?}");
            }
            let again = scratch.write("timeline-written.json", file.to_json().as_bytes());
            let (_, back) = TimelineFile::load(&again).unwrap();
            assert_eq!(back, timeline, "a timeline written back differs");
            true
        }
        Err(e) => {
            names(&e, &path);
            false
        }
    }
}

/// Decoding a header of more pixels than this is left out: the limits let a 60-byte file claim
/// 16384×16384 and make the decoder allocate 1 GiB before it finds the data missing (by design:
/// MAX_IMAGE_BYTES; tests/hardening.rs has the refusal beyond it), which would cut the target's
/// speed a thousandfold. The header itself is read for every input.
const MAX_DECODED_PIXELS: u64 = 1 << 22;

/// Image files (`io::image_dimensions`, the header within the size limits, and `io::read_image`
/// where the header is small): the decoded image has the header's size.
pub fn image(scratch: &Scratch, bytes: &[u8]) -> bool {
    use facefuse::io::{MAX_IMAGE_SIDE, image_dimensions, read_image};
    let path = scratch.write("face.png", bytes);
    let (w, h) = match image_dimensions(&path) {
        Ok(size) => size,
        Err(e) => {
            names(&e, &path);
            return false;
        }
    };
    assert!(w <= MAX_IMAGE_SIDE && h <= MAX_IMAGE_SIDE, "{w}×{h} accepted");
    if u64::from(w) * u64::from(h) > MAX_DECODED_PIXELS {
        return true;
    }
    match read_image(&path) {
        Ok(image) => {
            assert_eq!(image.dimensions(), (w, h), "the header said {w}×{h}");
            true
        }
        Err(e) => {
            names(&e, &path);
            false
        }
    }
}
