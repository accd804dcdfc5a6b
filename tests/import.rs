//! Importers end to end: a synthetic CK+ tree (`synth --layout ckplus`) imported with the exact
//! counts and skip reasons, faces in the canonical frame, a model with contempt; the generic CSV
//! and JSON listings and their errors. (The CK+ file parsers on arbitrary bytes: tests/fuzz/.)

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests unwrap: a failure is the report

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

use facefuse::canonical::{CANONICAL_LEFT_EYE, CANONICAL_RIGHT_EYE, CANONICAL_SIZE};
use facefuse::dataset::Dataset;
use facefuse::dataset::import::{self, ckplus, list};
use facefuse::expression::Expression;
use facefuse::generator;
use facefuse::io::StagedDir;
use facefuse::landmarks::{ckplus as ckfiles, ibug68, pts};
use facefuse::model::{ExpressionMethod, Model, ResidualRule, TrainOptions};

/// Seed of the generated CK+ tree.
const SEED: u64 = 0xC0FFEE;
/// Subjects of the generated tree: the fewest with every expression three times.
const SUBJECTS: usize = 7;

/// Eye centres of imported faces sit on the canonical pixels up to the `.pts` text (shortest
/// round-trip decimals, so exact) and f32 arithmetic of the similarity: far under 0.5 px.
const EYE_TOLERANCE: f32 = 0.5;
/// The imported neutral landmarks against the generator's canonical ones: undoing the pose is
/// f32 arithmetic on coordinates of a few hundred pixels, and CK+'s 8 significant digits.
const LANDMARK_TOLERANCE: f32 = 0.01;

fn facefuse(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_facefuse")).args(args).output().expect("run facefuse")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The CK+ tree, generated once per test process (rendering 109 frames takes seconds).
fn tree() -> &'static Path {
    static TREE: OnceLock<PathBuf> = OnceLock::new();
    TREE.get_or_init(|| {
        let root = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("ckplus-{SEED:x}"));
        let _ = std::fs::remove_dir_all(&root);
        std::fs::create_dir_all(&root).unwrap();
        let summary = generator::ckplus::write(&root, SEED, SUBJECTS, &|| {}).unwrap();
        assert_eq!(
            summary,
            generator::ckplus::TreeSummary { num_subjects: 7, num_sequences: 22, num_frames: 109 }
        );
        root
    })
}

/// Imports the tree into a fresh folder.
fn import_tree() -> (tempfile::TempDir, import::ImportReport) {
    let out = tempfile::tempdir().unwrap();
    let dir = out.path().join("ck");
    let imported = ckplus::read(tree(), &ckplus::CkplusOptions::default()).unwrap();
    let report = import::write(imported, StagedDir::new(&dir, false).unwrap(), &|| {}).unwrap();
    (out, report)
}

fn counts(pairs: &[(Expression, usize)]) -> BTreeMap<Expression, usize> {
    pairs.iter().copied().collect()
}

#[test]
fn ckplus_import_counts_and_skip_reasons() {
    let root = tree();
    let (out, report) = import_tree();
    assert_eq!(report.out, out.path().join("ck"));
    assert_eq!(report.num_subjects, 7);
    // 7 neutral faces, 21 peaks, 59 intermediate frames: 105 labelled frames minus the 21 first
    // frames (14 of them unused), minus the 4 bad intermediate frames.
    assert_eq!(report.num_images, 87);
    use Expression::*;
    let three = [Anger, Disgust, Fear, Happy, Sadness, Surprise, Contempt].map(|e| (e, 3));
    assert_eq!(report.expressions, counts(&three));
    assert_eq!(
        report.intensities,
        counts(&[
            (Anger, 6),
            (Disgust, 10),
            (Fear, 8),
            (Happy, 7),
            (Sadness, 10),
            (Surprise, 7),
            (Contempt, 11)
        ])
    );
    let r = |p: &str| root.join(p);
    let skipped: Vec<(PathBuf, &str)> =
        report.skipped.iter().map(|s| (s.path.clone(), s.reason.as_str())).collect();
    let no_emotion = format!(
        "no emotion file in {}: the sequence is unlabelled",
        r("Emotion/S001/001").display()
    );
    assert_eq!(
        skipped,
        vec![
            (r("cohn-kanade-images/S001/001"), no_emotion.as_str()),
            (
                r("Landmarks/S002/001/S002_001_00000004_landmarks.txt"),
                "missing: frame S002_001_00000004.png has no landmark file"
            ),
            (
                r("Landmarks/S003/001/S003_001_00000003_landmarks.txt"),
                "67 points, but a face needs the 68 of the iBUG scheme"
            ),
            (
                r("Landmarks/S004/002/S004_002_00000004_landmarks.txt"),
                "point 3 (337.9702, 533.1152) lies outside the 640×490 image \
                 S004_002_00000004.png (the landmarks do not fit the image's size)"
            ),
            (
                r("cohn-kanade-images/S005/001/S005_001_00000003.png"),
                "cannot decode (truncated, or not an image): unexpected end of file"
            ),
        ]
    );
    // The summary names every skipped item.
    let summary = report.summary();
    assert!(summary.contains("skipped 5:\n"), "{summary}");
    assert!(summary.contains(
        "21 peaks: anger 3, disgust 3, fear 3, happy 3, sadness 3, surprise 3, contempt 3"
    ));
}

#[test]
fn imported_faces_are_in_the_canonical_frame_and_match_the_generator() {
    let (out, _) = import_tree();
    let dataset = Dataset::load(&out.path().join("ck")).unwrap();
    assert_eq!(dataset.num_subjects(), 7);
    assert_eq!(dataset.num_images(), 87);
    let mut faces = 0;
    for s in &dataset.subjects {
        let all = std::iter::once(&s.neutral)
            .chain(s.expressions.values())
            .chain(s.intensities.values().flatten().map(|(_, f)| f));
        for face in all {
            let (l, r) = ibug68::eye_centres(&face.landmarks).unwrap();
            assert!(l.distance(CANONICAL_LEFT_EYE) < EYE_TOLERANCE, "{} {l}", s.id);
            assert!(r.distance(CANONICAL_RIGHT_EYE) < EYE_TOLERANCE, "{} {r}", s.id);
            faces += 1;
        }
    }
    assert_eq!(faces, 87);
    // S003 is the generator's subject 2: its imported neutral face is the canonical face.
    let person = generator::subject(SEED, 2);
    let s003 = dataset.subject("S003").unwrap();
    let truth = person.landmarks(None);
    for (a, b) in s003.neutral.landmarks.points.iter().zip(&truth.points) {
        assert!(a.distance(*b) < LANDMARK_TOLERANCE, "{a} {b}");
    }
    // Its neutral comes from sequence 001, its first labelled one; S001's from 002, because
    // S001/001 is unlabelled.
    let img = s003.neutral.load_image().unwrap();
    assert_eq!(img.dimensions(), (CANONICAL_SIZE, CANONICAL_SIZE));
    let want = image::imageops::grayscale(&person.render(None, CANONICAL_SIZE));
    let (lo, hi) = truth.bounds().unwrap();
    let mut sum = 0.0;
    let mut n = 0.0;
    for y in lo.y as u32..hi.y as u32 {
        for x in lo.x as u32..hi.x as u32 {
            sum += (img.get_pixel(x, y).0[0] as f32 - want.get_pixel(x, y).0[0] as f32).abs();
            n += 1.0;
        }
    }
    let mean = sum / n;
    // Rendered at 1.7–2× on the canvas, then resampled back bilinearly.
    assert!(mean < MEAN_GREY_TOLERANCE, "mean |Δ| {mean}");
}

/// Mean grey-level difference, in the face's box, between an imported neutral face and the
/// generator's own canonical rendering of it: 0.34 measured (seed 0xC0FFEE, S003); a face off by
/// a pixel would differ by several levels.
const MEAN_GREY_TOLERANCE: f32 = 1.0;

/// Eq. (1) predicts the mean contempt displacement of the three contempt subjects; the
/// generator's lift of one subject differs from it by its mouth and face width (`3.5 · m² / w`):
/// S001 lifts 3.2 px where the model says 4.4.
const CONTEMPT_TOLERANCE: f32 = 1.5;

#[test]
fn the_imported_dataset_trains_a_contempt_model() {
    let (out, _) = import_tree();
    let dataset = Dataset::load(&out.path().join("ck")).unwrap();
    let model = Model::train(&dataset.training_subjects(), &TrainOptions::default()).unwrap();
    assert_eq!(model.expressions(), Expression::EVERY);
    let summary = model.summary();
    assert_eq!(summary.expressions[6].expression, Expression::Contempt);
    assert_eq!(summary.expressions[6].num_subjects, 3);
    // Contempt raises the image-right lip corner (54) and hardly moves the left one (48), as
    // the generator's ground truth for S001 does. Seven subjects are few: the default 98 % of the
    // shape variance keeps 9 modes, which hold contempt's one-sided motion only in part (the
    // corner lifts 2.6 px and the other 1.6 px), so this keeps 15; and the two-step model
    // (eq. 3) through three contempt subjects extrapolates far for a face outside them, so this
    // uses the global linear one (eq. 1).
    let model = Model::train(
        &dataset.training_subjects(),
        &TrainOptions { modes: facefuse::shape::asm::ModeChoice::Count(15) },
    )
    .unwrap();
    let target = &dataset.subject("S001").unwrap().neutral.landmarks;
    let pair = model
        .shape_pair(
            target,
            Expression::Contempt,
            ExpressionMethod::GlobalLinear,
            ResidualRule::Keep,
        )
        .unwrap();
    let lift = |i: usize| pair.s0.points[i].y - pair.s1.points[i].y;
    let person = generator::subject(SEED, 0);
    let truth = |i: usize| {
        person.landmarks(None).points[i].y
            - person.landmarks(Some((Expression::Contempt, 1.0))).points[i].y
    };
    assert!(truth(54) > 3.0 && truth(48).abs() < 0.5, "{} {}", truth(54), truth(48));
    assert!((lift(54) - truth(54)).abs() < CONTEMPT_TOLERANCE, "{} {}", lift(54), truth(54));
    assert!(lift(48).abs() < 0.5, "left corner {}", lift(48));

    // The command line exports contempt from this dataset, for a subject whose contempt
    // sequence is in the data (S003: subject 2, sequence 001).
    let dir = out.path().join("export");
    let data = out.path().join("ck");
    let o = facefuse(&[
        "export",
        "--dataset",
        data.to_str().unwrap(),
        "--subject",
        "S003",
        "--expression",
        "contempt",
        "--frames",
        "2",
        "--backend",
        "cpu",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!stderr(&o).contains("fold"), "{}", stderr(&o));
    let a = image::open(dir.join("S003_contempt_fusion_phi0.000.png")).unwrap().to_luma8();
    let b = image::open(dir.join("S003_contempt_fusion_phi1.000.png")).unwrap().to_luma8();
    let changed = a.pixels().zip(b.pixels()).filter(|(p, q)| p.0[0].abs_diff(q.0[0]) > 8).count();
    assert!(changed > 50, "only {changed} pixels changed");
}

#[test]
fn a_ckplus_tree_is_a_dataset_in_place() {
    let dataset = Dataset::open(tree()).unwrap();
    assert_eq!(dataset.num_subjects(), 7);
    // In place, only image headers are read, so the truncated frame is still listed.
    assert_eq!(dataset.num_images(), 88);
    assert_eq!(dataset.expression_counts()[&Expression::Contempt], 3);
    let s001 = dataset.subject("S001").unwrap();
    match &s001.neutral.image {
        facefuse::dataset::ImageSource::File { path, canonical_from_image } => {
            assert_eq!(path, &tree().join("cohn-kanade-images/S001/002/S001_002_00000001.png"));
            assert!(canonical_from_image.is_some());
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn the_command_line_refuses_a_non_empty_folder_and_reports() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("ds");
    std::fs::create_dir(&out).unwrap();
    std::fs::write(out.join("mine.txt"), "keep").unwrap();
    let root = tree().to_str().unwrap();
    let o = facefuse(&["import", "ckplus", root, "--out", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    assert_eq!(
        stderr(&o),
        format!(
            "error: output folder {} exists and is not empty (pass --force to replace it)\n",
            out.display()
        )
    );
    let names: Vec<_> = std::fs::read_dir(&out).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(names, vec![std::ffi::OsString::from("mine.txt")]);
    assert_eq!(std::fs::read_to_string(out.join("mine.txt")).unwrap(), "keep");
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1, "no staging folder left");

    let o =
        facefuse(&["import", "ckplus", root, "--out", out.to_str().unwrap(), "--force", "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let report: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(report["num_subjects"], 7);
    assert_eq!(report["expressions"]["contempt"], 3);
    assert_eq!(report["skipped"].as_array().unwrap().len(), 5);
    let err = stderr(&o);
    assert!(
        err.contains(&format!("imported 7 subjects, 87 images into {}", out.display())),
        "{err}"
    );
    assert!(err.contains("skipped 5:\n"), "{err}");
    assert!(!out.join("mine.txt").exists());
}

#[test]
fn synth_writes_the_ckplus_layout() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("tree");
    let o = facefuse(&[
        "synth",
        "--layout",
        "ckplus",
        "--subjects",
        "2",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.starts_with(&format!(
            "wrote a CK+ tree of 2 subjects, 7 sequences, 34 frames to {}\n\
             with 2 awkward cases for the importer to leave out:\n",
            out.display()
        )),
        "{stdout}"
    );
    let count = |top: &str, suffix: &str| {
        walk(&out.join(top)).iter().filter(|p| p.to_string_lossy().ends_with(suffix)).count()
    };
    // S001: an unlabelled 4-frame sequence, then 4 + 5 + 6 frames; S002: 5 + 6 + 4.
    assert_eq!(count("cohn-kanade-images", ".png"), 34);
    assert_eq!(count("Landmarks", "_landmarks.txt"), 33); // S002_001_00000004 has none
    assert_eq!(count("Emotion", "_emotion.txt"), 6);
    let first = out.join("cohn-kanade-images/S001/002/S001_002_00000001.png");
    let img = image::open(&first).unwrap();
    assert_eq!(img.color(), image::ColorType::L8);
    assert_eq!((img.width(), img.height()), generator::ckplus::CANVAS);
    // S001's sequences 002–004 are EVERY[0..3]: anger (1), disgust (3), fear (4).
    let label = std::fs::read_to_string(out.join("Emotion/S001/003/S001_003_00000005_emotion.txt"));
    assert_eq!(label.unwrap(), "   3.0000000e+00\n");
    let lm = ckfiles::read_bytes(&out.join("Landmarks/S001/002/S001_002_00000004_landmarks.txt"));
    let shape = ckfiles::parse_landmarks(&lm.unwrap(), pts::Origin::ZeroBased).unwrap();
    assert_eq!(shape.num_points(), 68);
}

fn walk(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() { out.extend(walk(&p)) } else { out.push(p) }
    }
    out
}

/// A small listing's files: three posed synthetic subjects (neutral, happy at φ = 1 and 0.5),
/// images and `.pts` (1-based) files in `dir`; subject b's landmarks as JSON (0-based).
fn listing_files(dir: &Path) -> Vec<[String; 5]> {
    let dataset = Dataset::synthetic_posed(SEED, 3, &[0.5], 0.0);
    let mut rows = Vec::new();
    for (s, name) in dataset.subjects.iter().zip(["a", "b", "c"]) {
        std::fs::create_dir_all(dir.join(name)).unwrap();
        let happy = Expression::Happy;
        let faces = [
            ("neutral", "0", &s.neutral),
            ("happy", "1", &s.expressions[&happy]),
            ("happy", "0.5", &s.intensities[&happy][0].1),
        ];
        for (k, (expression, phi, face)) in faces.into_iter().enumerate() {
            let image = format!("{name}/{k}.png");
            face.load_image().unwrap().save(dir.join(&image)).unwrap();
            let ext = if name == "b" { "json" } else { "pts" };
            let landmarks = format!("{name}/{k}.{ext}");
            facefuse::landmarks::write(
                &dir.join(&landmarks),
                &face.landmarks,
                pts::Origin::OneBased,
            )
            .unwrap();
            rows.push([name.into(), expression.into(), phi.into(), image, landmarks]);
        }
    }
    rows
}

fn write_csv(path: &Path, header: &str, rows: &[[String; 5]]) {
    let mut text = format!("{header}\n");
    for r in rows {
        text += &format!("{},{},{},{},{},note\n", r[0], r[1], r[2], r[3], r[4]);
    }
    std::fs::write(path, text).unwrap();
}

fn write_json(path: &Path, rows: &[[String; 5]]) {
    let records: Vec<serde_json::Value> = rows
        .iter()
        .map(|r| {
            serde_json::json!({ "subject": r[0], "expression": r[1],
                "intensity": r[2].parse::<f64>().unwrap(), "image": r[3], "landmarks": r[4] })
        })
        .collect();
    std::fs::write(path, serde_json::to_string_pretty(&records).unwrap()).unwrap();
}

const HEADER: &str = "subject,expression,intensity,image,landmarks,notes";

fn check_listing_import(listing: &Path) {
    let imported = list::read(listing, &list::ListOptions::default()).unwrap();
    let out = listing
        .parent()
        .unwrap()
        .join(format!("out-{}", listing.extension().unwrap().to_string_lossy()));
    let report = import::write(imported, StagedDir::new(&out, false).unwrap(), &|| {}).unwrap();
    assert_eq!(report.num_subjects, 3);
    assert_eq!(report.num_images, 9);
    assert_eq!(report.expressions, counts(&[(Expression::Happy, 3)]));
    assert_eq!(report.intensities, counts(&[(Expression::Happy, 3)]));
    assert!(report.skipped.is_empty());
    let dataset = Dataset::load(&out).unwrap();
    let ids: Vec<&str> = dataset.subjects.iter().map(|s| s.id.as_str()).collect();
    assert_eq!(ids, ["a", "b", "c"]);
    // Normalized by the eye centres, the posed faces are the generator's canonical faces again.
    for (i, s) in dataset.subjects.iter().enumerate() {
        let person = generator::subject(SEED, i);
        let truth = person.landmarks(None);
        for (a, b) in s.neutral.landmarks.points.iter().zip(&truth.points) {
            assert!(a.distance(*b) < LANDMARK_TOLERANCE, "{} {a} {b}", s.id);
        }
        assert_eq!(s.intensities[&Expression::Happy][0].0, 0.5);
        let img = s.expressions[&Expression::Happy].load_image().unwrap();
        assert_eq!(img.dimensions(), (CANONICAL_SIZE, CANONICAL_SIZE));
    }
}

#[test]
fn csv_and_json_listings_import() {
    let dir = tempfile::tempdir().unwrap();
    let rows = listing_files(dir.path());
    let csv = dir.path().join("faces.csv");
    write_csv(&csv, HEADER, &rows);
    check_listing_import(&csv);
    let json = dir.path().join("faces.json");
    write_json(&json, &rows);
    check_listing_import(&json);
}

#[test]
fn an_image_that_does_not_decode_is_left_out_with_what_it_takes() {
    let dir = tempfile::tempdir().unwrap();
    let rows = listing_files(dir.path());
    // Cut two PNGs short after their headers: c's neutral face and a's happy peak.
    for image in ["c/0.png", "a/1.png"] {
        let path = dir.path().join(image);
        let bytes = std::fs::read(&path).unwrap();
        std::fs::write(&path, &bytes[..bytes.len() / 2]).unwrap();
    }
    let csv = dir.path().join("faces.csv");
    write_csv(&csv, HEADER, &rows);
    let imported = list::read(&csv, &list::ListOptions::default()).unwrap();
    let out = dir.path().join("out");
    let report = import::write(imported, StagedDir::new(&out, false).unwrap(), &|| {}).unwrap();
    assert_eq!(report.num_subjects, 2);
    // a: neutral only (its happy peak went, and its φ = 0.5 face with it); b: all three.
    assert_eq!(report.num_images, 4);
    assert_eq!(report.expressions, counts(&[(Expression::Happy, 1)]));
    let reasons: Vec<String> = report.skipped.iter().map(ToString::to_string).collect();
    assert_eq!(
        reasons,
        [
            format!(
                "{}: cannot decode (truncated, or not an image): unexpected end of file; happy is left out for a: it is \
                 its peak",
                dir.path().join("a/1.png").display()
            ),
            format!(
                "{}: cannot decode (truncated, or not an image): unexpected end of file; subject c is left out: it is its \
                 neutral face",
                dir.path().join("c/0.png").display()
            ),
        ]
    );
    let dataset = Dataset::load(&out).unwrap();
    assert_eq!(dataset.subject("a").unwrap().intensities.len(), 0);
    assert!(!out.join("c").exists());
}

#[test]
fn listing_errors_name_the_file_and_row() {
    let dir = tempfile::tempdir().unwrap();
    let rows = listing_files(dir.path());
    let csv = dir.path().join("faces.csv");
    let err =
        |path: &Path| list::read(path, &list::ListOptions::default()).unwrap_err().to_string();

    write_csv(&csv, "subject,expression,intensity,image,notes", &rows);
    assert_eq!(
        err(&csv),
        format!(
            "{}: header (line 1): missing column 'landmarks' (the header must name \
             subject,expression,intensity,image,landmarks)",
            csv.display()
        )
    );

    let mut bad = rows.clone();
    bad[1][1] = "joy".into();
    write_csv(&csv, HEADER, &bad);
    assert_eq!(
        err(&csv),
        format!(
            "{}: row 2 (line 3): unknown expression 'joy' (expected one of: anger, disgust, fear, \
             happy, sadness, surprise, contempt), or neutral",
            csv.display()
        )
    );

    let mut bad = rows.clone();
    bad[2][3] = "a/missing.png".into();
    write_csv(&csv, HEADER, &bad);
    let e = err(&csv);
    assert!(
        e.starts_with(&format!(
            "{}: row 3 (line 4): image {}: cannot open",
            csv.display(),
            dir.path().join("a/missing.png").display()
        )),
        "{e}"
    );

    let mut bad = rows.clone();
    bad[4][4] = "b/missing.json".into();
    write_csv(&csv, HEADER, &bad);
    let e = err(&csv);
    assert!(
        e.starts_with(&format!(
            "{}: row 5 (line 6): cannot read landmarks {}",
            csv.display(),
            dir.path().join("b/missing.json").display()
        )),
        "{e}"
    );

    let mut bad = rows.clone();
    bad[4][2] = "0".into(); // intensity 0: a second neutral face for b
    write_csv(&csv, HEADER, &bad);
    assert_eq!(
        err(&csv),
        format!(
            "{}: row 5 (line 6): subject 'b' already has a neutral face (row 4 (line 5))",
            csv.display()
        )
    );

    let json = dir.path().join("faces.json");
    let mut bad = rows.clone();
    bad[1][1] = "joy".into();
    write_json(&json, &bad);
    assert!(
        err(&json).starts_with(&format!("{}: row 2: unknown expression 'joy'", json.display()))
    );
    std::fs::write(&json, r#"[{"subject": "a", "expression": "happy", "image": "a/0.png"}]"#)
        .unwrap();
    assert_eq!(err(&json), format!("{}: row 1: missing field `landmarks`", json.display()));

    // The command line: exit code 1 and the message.
    write_csv(&csv, HEADER, &{
        let mut bad = rows.clone();
        bad[1][1] = "joy".into();
        bad
    });
    let out = dir.path().join("out");
    let o = facefuse(&["import", "list", csv.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).starts_with(&format!(
            "error: {}: row 2 (line 3): unknown expression 'joy'",
            csv.display()
        )),
        "{}",
        stderr(&o)
    );
    assert!(!out.exists());
}
