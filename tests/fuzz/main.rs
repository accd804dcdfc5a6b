//! Fuzz targets, one per reader of user files (docs/design.md, "Fuzzing"): `.pts`, landmark
//! JSON, CK+ landmark and emotion files, dataset manifests, CSV and JSON listings, model files,
//! timelines, and image headers through the size limits. The bodies are in targets.rs.
//!
//! - `cargo test --test fuzz` (stable, CI): each target replays its corpus
//!   (`tests/fuzz/__fuzz__/TARGET/corpus/`, and `crashes/` where libFuzzer left any), checks that
//!   every seed named `valid*` is accepted, then runs bolero's test engine on edits of the seeds
//!   (mutate.rs) for [`SECONDS_PER_TARGET`] seconds. `BOLERO_RANDOM_TEST_TIME_MS` sets another
//!   time; a failure prints `BOLERO_RANDOM_SEED=…` to replay it and writes the input under
//!   `target/tmp/fuzz-crashes/TARGET/`.
//! - `tests/fuzz/libfuzzer TARGET [SECONDS]`: the same body under libFuzzer, coverage-guided, on
//!   the raw bytes, starting from the same corpus.
//!
//! A crash found becomes a test below (`regression_*`) that feeds its exact bytes.

#![allow(clippy::unwrap_used, clippy::expect_used)]
// tests unwrap: a failure is the report
// The libFuzzer build runs the bodies alone, without the stable engine's harness.
#![cfg_attr(fuzzing, allow(dead_code, unused_imports))]

mod mutate;
mod targets;

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use facefuse::dataset::Dataset;
use facefuse::dataset::import::list::{self, ListOptions};
use facefuse::model::Model;
use targets::Scratch;

/// How long each target's stable run takes in `cargo test` (ten targets on CI's two cores:
/// about 100 s of wall time).
const SECONDS_PER_TARGET: u64 = 20;

/// Declares a fuzz target: a test that runs `targets::NAME` on its corpus and on inputs of the
/// engine the build has (stable: edits of the corpus; `cfg(fuzzing)`: libFuzzer's). `tokens` are
/// the format's own words for the stable engine's edits.
macro_rules! fuzz_target {
    ($(#[$doc:meta])* $name:ident, tokens = [$($token:literal),* $(,)?]) => {
        $(#[$doc])*
        #[test]
        fn $name() {
            let scratch = Scratch::new();
            let body = |bytes: &[u8]| targets::$name(&scratch, bytes);
            #[cfg(fuzzing)]
            bolero::check!().for_each(|bytes: &[u8]| {
                body(bytes);
            });
            #[cfg(not(fuzzing))]
            {
                let name = stringify!($name);
                let seeds = replay(name, &body);
                let tokens: &[&[u8]] = &[$($token),*];
                let counts = Counts::default();
                // A name of its own, so that bolero does not also read the corpus as edits.
                bolero::check!(name = format!("{name}/edits"))
                    .with_generator(mutate::edits())
                    .with_test_time(std::time::Duration::from_secs(SECONDS_PER_TARGET))
                    .for_each(|edits: &mutate::Edits| {
                        counts.add(run(name, &mutate::apply(&seeds, tokens, edits), &body));
                    });
                counts.report(name, seeds.len());
            }
        }
    };
}

fuzz_target!(
    pts,
    tokens =
        [b"version", b"n_points", b"version: 1\n", b"n_points: 68\n", b"{\n", b"}\n", b"1 2\n"]
);
fuzz_target!(
    landmark_json,
    tokens = [
        b"\"format\"",
        b"\"version\"",
        b"\"points\"",
        b"\"facefuse-landmarks\"",
        b"[1, 2]",
        b"[1, 2, 3]"
    ]
);
fuzz_target!(ckplus_landmarks, tokens = [b"e+02", b"e-01", b"   2.1449861e+02   2.2480247e+02\n"]);
fuzz_target!(ckplus_emotion, tokens = [b"e+00", b"e-01", b"0000000", b"   3.0000000e+00\n"]);
fuzz_target!(
    manifest,
    tokens = [
        b"\"format\"",
        b"\"version\"",
        b"\"landmark_scheme\"",
        b"\"pts_origin\"",
        b"\"frame\"",
        b"\"subjects\"",
        b"\"id\"",
        b"\"neutral\"",
        b"\"expressions\"",
        b"\"intensities\"",
        b"\"image\"",
        b"\"landmarks\"",
        b"\"phi\"",
        b"\"ibug68\"",
        b"\"custom\"",
        b"\"raw\"",
        b"\"canonical\"",
        b"\"0\"",
        b"\"1\"",
        b"\"happy\"",
        b"\"contempt\"",
        b"\"joy\"",
        b"\"s000/neutral.pts\"",
        b"\"s000/neutral.json\"",
        b"\"s000/neutral.png\"",
        b"\"s001/neutral.pts\"",
        b"\"s000/happy_0.50.pts\"",
        b"\"manifest.json\"",
    ]
);
fuzz_target!(
    listing_csv,
    tokens = [
        b"subject",
        b"expression",
        b"intensity",
        b"image",
        b"landmarks",
        b"neutral",
        b"happy",
        b"Contempt",
        b"joy",
        b"s000/neutral.png",
        b"s000/neutral.pts",
        b"s000/neutral.json",
        b"s001/happy.png",
        b"s001/happy.pts",
        b"faces.csv",
        b",,",
        b"\"a,b\"",
    ]
);
fuzz_target!(
    listing_json,
    tokens = [
        b"\"subject\"",
        b"\"expression\"",
        b"\"intensity\"",
        b"\"image\"",
        b"\"landmarks\"",
        b"\"neutral\"",
        b"\"happy\"",
        b"\"s000/neutral.png\"",
        b"\"s000/neutral.pts\"",
        b"\"s000/neutral.json\"",
        b"\"s001/happy.png\"",
        b"\"s001/happy.pts\"",
    ]
);
fuzz_target!(
    model,
    tokens = [
        b"\"format\"",
        b"\"version\"",
        b"\"facefuse-model\"",
        b"\"num_points\"",
        b"\"num_modes\"",
        b"\"shape_model\"",
        b"\"mean\"",
        b"\"eigenvalues\"",
        b"\"modes\"",
        b"\"expressions\"",
        b"\"subjects\"",
        b"\"num_subjects\"",
        b"\"two_step\"",
        b"\"global_linear\"",
        b"\"beta2\"",
        b"\"displacement\"",
        b"\"neutral\"",
        b"\"happy\"",
        b"\"id\"",
        b"[0.0]",
    ]
);
fuzz_target!(
    timeline,
    tokens = [
        b"\"fps\"",
        b"\"keyframes\"",
        b"\"t\"",
        b"\"mix\"",
        b"\"ease\"",
        b"\"linear\"",
        b"\"ease-in-out\"",
        b"\"happy\"",
        b"\"surprise\"",
        b"\"contempt\"",
        b"\"joy\"",
        b"240",
        b"241",
        b"3600",
        b"3601",
        b"{ \"t\": 1, \"mix\": { \"happy\": 1 } }",
    ]
);
fuzz_target!(
    image,
    tokens = [
        b"\x89PNG\r\n\x1a\n",
        b"IHDR",
        b"IDAT",
        b"IEND",
        b"PLTE",
        b"tRNS",
        b"acTL",
        b"fcTL",
        b"\xff\xd8\xff",
        b"\xff\xc0",
        b"\xff\xc2",
        b"\xff\xc4",
        b"\xff\xda",
        b"\xff\xd9",
        b"\xff\xdb",
        b"GIF89a",
        b"GIF87a",
        b"\x21\xf9\x04",
        b",",
        b";",
        b"\x00\x00\x40\x00",
        b"\x00\x00\x40\x01",
        b"\x40\x00",
        b"\x40\x01",
        b"\xff\xff",
        b"\x00\x00",
    ]
);

/// The folder bolero keeps a target's inputs in (`corpus/`, `crashes/`).
fn work_dir(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fuzz/__fuzz__").join(name)
}

/// Runs `body` on every file of the target's `corpus/` and `crashes/`, as they are, and returns
/// the corpus for the edits. A seed named `valid*` must be accepted: the corpus reaches the
/// reader's success path, and stays a corpus as the format evolves.
fn replay(name: &str, body: &dyn Fn(&[u8]) -> bool) -> Vec<Vec<u8>> {
    let mut seeds = Vec::new();
    for folder in ["corpus", "crashes"] {
        let Ok(entries) = std::fs::read_dir(work_dir(name).join(folder)) else {
            continue;
        };
        let mut files: Vec<PathBuf> = entries.map(|e| e.unwrap().path()).collect();
        files.sort();
        for file in files {
            let bytes = std::fs::read(&file).unwrap();
            let accepted = run(name, &bytes, body);
            let file_name = file.file_name().unwrap().to_string_lossy();
            if file_name.starts_with("valid") {
                assert!(accepted, "{name}: the seed {} is refused", file.display());
            }
            if folder == "corpus" {
                seeds.push(bytes);
            }
        }
    }
    assert!(!seeds.is_empty(), "{name} has no corpus in {}", work_dir(name).display());
    seeds
}

/// Runs `body` on one input; if it panics, writes the input where it can be picked up (and
/// made a regression test) before the panic goes on to the engine.
fn run(name: &str, bytes: &[u8], body: &dyn Fn(&[u8]) -> bool) -> bool {
    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| body(bytes)));
    result.unwrap_or_else(|panic| {
        use std::hash::{BuildHasher as _, BuildHasherDefault, DefaultHasher};
        let hash = BuildHasherDefault::<DefaultHasher>::default().hash_one(bytes);
        let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("fuzz-crashes").join(name);
        let file = dir.join(format!("crash-{hash:016x}"));
        let saved = std::fs::create_dir_all(&dir).and_then(|()| std::fs::write(&file, bytes));
        eprintln!(
            "{name}: the input that failed ({} bytes, {}): b\"{}\"",
            bytes.len(),
            saved.map_or_else(
                |e| format!("not saved: {e}"),
                |()| format!("saved as {}", file.display())
            ),
            bytes.escape_ascii()
        );
        std::panic::resume_unwind(panic)
    })
}

// Regressions: what the targets found, as they found it.

/// Found by `listing_csv` and `listing_json` (stable engine, in 2 s): an intensity above 0 that
/// is 0 in f32 became an intermediate intensity of 0, which a dataset's loader refuses (an import
/// that could not be loaded back). Now the row is refused.
#[test]
fn regression_listing_intensity_zero_in_f32() {
    let scratch = Scratch::new();
    let csv = b"landmarks,Image,notes,subject,expression,intensity\r\ns000/neutral.json,s000/neutral.png,\"a, b\",anna,neutral,0\r\ns000/fear.pts,s000/fear.png,,anna,fear,1e-320\r\n";
    let json = br#"[{"subject": "s0", "expression": "neutral", "image": "s000/neutral.png", "landmarks": "s000/neutral.pts"},
{"subject": "s0", "expression": "happy", "intensity": 1e-320, "image": "s000/happy.png", "landmarks": "s000/happy.pts"}]"#;
    let problem = "intensity 1e-320 is above 0 but too small to keep (the smallest is 1e-45); 0 \
                   is the neutral face";
    // (The CSV's row is on line 3; the csv crate counts this CRLF file's lines one short.)
    for (name, bytes) in [("faces.csv", &csv[..]), ("faces.json", json)] {
        let path = scratch.dir().join(name);
        std::fs::write(&path, bytes).unwrap();
        let e = list::read(&path, &ListOptions::default()).unwrap_err().to_string();
        assert!(e.starts_with(&format!("{}: row 2", path.display())), "{e}");
        assert!(e.ends_with(&format!(": {problem}")), "{e}");
    }
    assert!(!targets::listing_csv(&scratch, csv));
    assert!(!targets::listing_json(&scratch, json));
}

/// Found by `image` (a random run of the suite, 2026-12): a corrupt baseline JPEG (16×12, its
/// scan cut short) panicked inside zune-jpeg 0.5.15's AVX2 inverse DCT (`Option::unwrap` on a
/// slice past its output). `io::read_image` now refuses it as damaged, naming the file. Only a
/// CPU with AVX2 runs that code; on another the decoder's scalar IDCT runs instead, and the file
/// may decode.
#[test]
fn regression_image_jpeg_decoder_panic() {
    let scratch = Scratch::new();
    let bytes = std::fs::read(work_dir("image").join("crashes/jpeg-idct-avx2-panic")).unwrap();
    let path = scratch.write("face.jpg", &bytes);
    let refused = match facefuse::io::read_image(&path) {
        Ok(image) => {
            assert_eq!(image.dimensions(), (16, 12));
            false
        }
        Err(e) => {
            let e = e.to_string();
            assert!(e.starts_with(&format!("image {}: cannot decode", path.display())), "{e}");
            true
        }
    };
    targets::image(&scratch, &bytes);
    // The command line fails in the user's terms (a damaged file, or no face in 16×12 pixels),
    // with no panic message.
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_facefuse"))
        .arg("landmarks")
        .arg(&path)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    let said = if refused { "cannot decode" } else { "no face found" };
    assert!(stderr.contains(&format!("{}: {said}", path.display())), "{stderr}");
}

/// Inputs run and accepted, told on the terminal past libtest's capture (CI's log shows them).
struct Counts {
    start: std::time::Instant,
    inputs: AtomicU64,
    accepted: AtomicU64,
}

impl Default for Counts {
    fn default() -> Counts {
        Counts { start: std::time::Instant::now(), inputs: 0.into(), accepted: 0.into() }
    }
}

impl Counts {
    fn add(&self, accepted: bool) {
        self.inputs.fetch_add(1, Ordering::Relaxed);
        self.accepted.fetch_add(u64::from(accepted), Ordering::Relaxed);
    }

    fn report(&self, name: &str, num_seeds: usize) {
        use std::io::Write as _;
        let seconds = self.start.elapsed().as_secs_f64();
        let inputs = self.inputs.load(Ordering::Relaxed);
        let accepted = self.accepted.load(Ordering::Relaxed);
        let _ = writeln!(
            std::io::stderr().lock(),
            "fuzz {name}: {inputs} inputs in {seconds:.1} s ({:.0}/s) from {num_seeds} seeds, \
             {:.1} % accepted, nothing found",
            inputs as f64 / seconds,
            100.0 * accepted as f64 / inputs.max(1) as f64
        );
    }
}

/// A model file cut short anywhere is refused, not half-read; whole, it reads back the same.
#[test]
fn truncated_model_files_are_refused() {
    let dataset = Dataset::builtin();
    let model =
        Model::train(&dataset.training_subjects(), &facefuse::model::TrainOptions::default())
            .unwrap();
    let text = model.to_json_string().unwrap();
    for cut in (0..text.len()).step_by(text.len() / 97 + 1) {
        let cut_text = String::from_utf8_lossy(&text.as_bytes()[..cut]);
        assert!(Model::from_json_str(&cut_text).is_err(), "a model cut at {cut} was accepted");
    }
    assert_eq!(Model::from_json_str(&text).unwrap().to_json_string().unwrap(), text);
}

/// Writes the seeds that facefuse's own writers make: the model target's `valid-small.json` (a
/// real trained model, small enough to fuzz: three built-in subjects, two expressions, two
/// modes), the 68-point JSON and CK+ files, and the images. Run it after a change of one of
/// these formats: `cargo test --test fuzz -- --ignored write_generated_seeds`.
#[test]
#[ignore = "writes seed files; run by hand after a change of a file format"]
fn write_generated_seeds() {
    use facefuse::landmarks::{ckplus, json, pts::Origin};
    let corpus = |target: &str, file: &str| work_dir(target).join("corpus").join(file);
    let dataset = Dataset::builtin();
    let mut subjects = dataset.training_subjects();
    subjects.truncate(3);
    for s in &mut subjects {
        s.expressions.retain(|e, _| e.name() == "happy" || e.name() == "surprise");
    }
    let modes = facefuse::shape::asm::ModeChoice::Count(2);
    let model = Model::train(&subjects, &facefuse::model::TrainOptions { modes }).unwrap();
    std::fs::write(corpus("model", "valid-small.json"), model.to_json_string().unwrap()).unwrap();

    let shape = &subjects[0].neutral;
    std::fs::write(corpus("landmark_json", "valid-68.json"), json::format(shape)).unwrap();
    let ck = ckplus::format_landmarks(shape, Origin::ZeroBased);
    std::fs::write(corpus("ckplus_landmarks", "valid-68.txt"), ck).unwrap();

    let rgba = image::RgbaImage::from_fn(16, 12, |x, y| {
        image::Rgba([(x * 16) as u8, (y * 20) as u8, 128, if x == 0 { 0 } else { 255 }])
    });
    let grey = image::DynamicImage::ImageRgba8(rgba.clone()).into_luma8();
    let rgb = image::DynamicImage::ImageRgba8(rgba.clone()).into_rgb8();
    rgba.save(corpus("image", "valid-rgba.png")).unwrap();
    grey.save(corpus("image", "valid-grey.png")).unwrap();
    rgb.save(corpus("image", "valid-rgb.jpg")).unwrap();
    grey.save(corpus("image", "valid-grey.jpg")).unwrap();
    rgba.save(corpus("image", "valid-rgba.gif")).unwrap();
    // Headers at the size limit and one past it, with no pixel data.
    for (side, file) in [(16_384, "near-limit.png"), (16_385, "near-over-limit.png")] {
        let mut png = Vec::new();
        let mut encoder = png::Encoder::new(&mut png, side, 1);
        encoder.set_color(png::ColorType::Grayscale);
        drop(encoder.write_header().unwrap());
        std::fs::write(corpus("image", file), png).unwrap();
    }
}
