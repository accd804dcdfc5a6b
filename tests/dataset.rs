//! The dataset loader: every kind of bad entry gives an error that names the subject and the file.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests unwrap: a failure is the report

use std::path::Path;

use facefuse::dataset::Dataset;
use facefuse::landmarks::{Shape, pts};
use glam::Vec2;
use serde_json::json;

/// A 68-point face with eye centres at (20, 20) and (40, 20) in a 64×64 image.
fn face_shape(shift: f32) -> Shape {
    let mut points: Vec<Vec2> = (0..68)
        .map(|i| Vec2::new(8.0 + (i % 17) as f32 * 3.0, 30.0 + (i / 17) as f32 * 5.0))
        .collect();
    points[36..42].fill(Vec2::new(20.0 + shift, 20.0));
    points[42..48].fill(Vec2::new(40.0 + shift, 20.0));
    Shape::new(points)
}

fn write_face(dir: &Path, stem: &str, shape: &Shape) {
    let img = image::RgbaImage::from_pixel(64, 64, image::Rgba([120, 90, 70, 255]));
    img.save(dir.join(format!("{stem}.png"))).unwrap();
    std::fs::write(dir.join(format!("{stem}.pts")), pts::format(shape, pts::Origin::OneBased))
        .unwrap();
}

fn face(stem: &str) -> serde_json::Value {
    json!({ "image": format!("{stem}.png"), "landmarks": format!("{stem}.pts") })
}

/// A valid two-subject dataset; `edit` changes the manifest before it is written.
fn dataset(edit: impl FnOnce(&mut serde_json::Value)) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    for stem in ["a_neutral", "a_happy", "b_neutral", "b_happy"] {
        write_face(dir.path(), stem, &face_shape(0.0));
    }
    let mut manifest = json!({
        "format": "facefuse-dataset",
        "version": 1,
        "landmark_scheme": "ibug68",
        "pts_origin": "1",
        "frame": "canonical",
        "subjects": [
            { "id": "a", "neutral": face("a_neutral"), "expressions": { "happy": face("a_happy") } },
            { "id": "b", "neutral": face("b_neutral"), "expressions": { "happy": face("b_happy") } },
        ]
    });
    edit(&mut manifest);
    std::fs::write(
        dir.path().join("manifest.json"),
        serde_json::to_string_pretty(&manifest).unwrap(),
    )
    .unwrap();
    dir
}

fn load_error(dir: &tempfile::TempDir) -> String {
    Dataset::load(dir.path()).unwrap_err().to_string()
}

#[test]
fn a_valid_dataset_loads() {
    let dir = dataset(|_| {});
    let d = Dataset::load(dir.path()).unwrap();
    assert_eq!(d.num_subjects(), 2);
    assert_eq!(d.num_images(), 4);
    assert_eq!(d.num_points(), 68);
    let happy = &d.subject("b").unwrap().expressions[&facefuse::expression::Expression::Happy];
    assert_eq!(happy.landmarks, face_shape(0.0));
    assert_eq!(happy.load_image().unwrap().get_pixel(5, 5).0, [120, 90, 70, 255]);
    // Loading through the manifest path works the same.
    assert_eq!(Dataset::load(&dir.path().join("manifest.json")).unwrap().num_subjects(), 2);
}

#[test]
fn bad_entries_name_the_subject_and_problem() {
    let root = |d: &tempfile::TempDir| d.path().display().to_string();

    let d = dataset(|m| m["subjects"][1]["id"] = json!("a"));
    assert_eq!(
        load_error(&d),
        format!("dataset {}: subject id 'a' appears more than once", root(&d))
    );

    let d = dataset(|m| m["subjects"][0]["expressions"]["joy"] = face("a_happy"));
    assert_eq!(
        load_error(&d),
        format!(
            "dataset {}: subject 'a': unknown expression 'joy' (expected one of: anger, disgust, fear, happy, sadness, surprise, contempt)",
            root(&d)
        )
    );

    let d = dataset(|m| m["subjects"][1]["neutral"]["image"] = json!("../outside.png"));
    assert_eq!(
        load_error(&d),
        format!(
            "dataset {}: subject 'b': path '../outside.png' leaves the dataset folder (absolute or with '..')",
            root(&d)
        )
    );

    let d = dataset(|m| m["subjects"][1]["neutral"]["image"] = json!("/etc/passwd"));
    assert!(load_error(&d).contains("path '/etc/passwd' leaves the dataset folder"));

    let d = dataset(|m| m["subjects"][0]["neutral"]["landmarks"] = json!("missing.pts"));
    let e = load_error(&d);
    assert!(
        e.starts_with(&format!(
            "dataset {}: subject 'a': cannot read landmarks {}",
            root(&d),
            d.path().join("missing.pts").display()
        )),
        "{e}"
    );

    let d = dataset(|m| m["subjects"][0]["neutral"]["image"] = json!("missing.png"));
    assert!(load_error(&d).contains("missing.png: cannot open"), "{}", load_error(&d));

    let d = dataset(|_| {});
    std::fs::write(d.path().join("b_happy.png"), b"not an image at all").unwrap();
    assert!(load_error(&d).contains("subject 'b': image"), "{}", load_error(&d));
}

#[test]
fn point_counts_and_bounds_are_checked() {
    let d = dataset(|m| m["landmark_scheme"] = json!("custom"));
    let short = Shape::new(face_shape(0.0).points[..10].to_vec());
    std::fs::write(d.path().join("b_happy.pts"), pts::format(&short, pts::Origin::OneBased))
        .unwrap();
    let e = load_error(&d);
    assert!(
        e.contains(&format!(
            "{} has 10 points, but {} has 68",
            d.path().join("b_happy.pts").display(),
            d.path().join("a_neutral.pts").display()
        )),
        "{e}"
    );

    let d = dataset(|_| {});
    for stem in ["a_neutral", "a_happy", "b_neutral", "b_happy"] {
        std::fs::write(
            d.path().join(format!("{stem}.pts")),
            pts::format(&short, pts::Origin::OneBased),
        )
        .unwrap();
    }
    assert!(load_error(&d).contains("needs the iBUG 68-point scheme, but the shape has 10 points"));

    let d = dataset(|_| {});
    let mut outside = face_shape(0.0);
    outside.points[8] = Vec2::new(70.0, 10.0);
    std::fs::write(d.path().join("a_happy.pts"), pts::format(&outside, pts::Origin::OneBased))
        .unwrap();
    assert!(
        load_error(&d).contains("a_happy.pts: point 8 (70, 10) lies outside the 64×64 image"),
        "{}",
        load_error(&d)
    );
}

#[test]
fn manifest_level_errors() {
    let d = dataset(|m| m["version"] = json!(9));
    assert!(
        load_error(&d).ends_with("unsupported version Some(9) (this build reads 1)"),
        "{}",
        load_error(&d)
    );
    let d = dataset(|m| m["format"] = json!("something"));
    assert!(
        load_error(&d).contains("format is Some(\"something\"), expected \"facefuse-dataset\"")
    );
    let d = dataset(|m| m["subjects"] = json!([]));
    assert!(load_error(&d).ends_with("the dataset has no subjects"));
    let d = dataset(|_| {});
    std::fs::write(d.path().join("manifest.json"), "{ truncated").unwrap();
    assert!(load_error(&d).contains("not valid JSON"));
    let empty = tempfile::tempdir().unwrap();
    assert!(
        Dataset::load(empty.path())
            .unwrap_err()
            .to_string()
            .starts_with("cannot read dataset manifest")
    );
}

#[test]
fn raw_datasets_are_normalized_by_the_eyes() {
    let d = dataset(|m| m["frame"] = json!("raw"));
    let loaded = Dataset::load(d.path()).unwrap();
    let neutral = &loaded.subjects[0].neutral;
    let (l, r) = facefuse::landmarks::ibug68::eye_centres(&neutral.landmarks).unwrap();
    use facefuse::canonical::{CANONICAL_LEFT_EYE, CANONICAL_RIGHT_EYE, CANONICAL_SIZE};
    assert!(l.distance(CANONICAL_LEFT_EYE) < 1e-3 && r.distance(CANONICAL_RIGHT_EYE) < 1e-3);
    let img = neutral.load_image().unwrap();
    assert_eq!(img.dimensions(), (CANONICAL_SIZE, CANONICAL_SIZE));
}
