//! Face detection on the real fixture photo and on the built-in faces: where the box falls
//! against the 68 landmarks, grey or colour, at any place in a large photo.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests unwrap: a failure is the report

use std::path::Path;

use facefuse::detect::{FaceBox, detect};
use facefuse::landmarks::pts::Origin;
use image::RgbaImage;

fn fixture() -> (RgbaImage, Vec<[f32; 2]>) {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/astronaut");
    let image = image::open(dir.join("astronaut.png")).unwrap().into_rgba8();
    let shape = facefuse::landmarks::read(&dir.join("astronaut.pts"), Origin::OneBased).unwrap();
    (image, shape.points.iter().map(|p| [p.x, p.y]).collect())
}

/// The box against the landmarks: (centre offset, box width), in units of the outer eye-corner
/// distance (points 36 and 45, 0-based), the 300-W normalization.
fn placement(b: &FaceBox, points: &[[f32; 2]]) -> ([f32; 2], f32) {
    let d =
        ((points[36][0] - points[45][0]).powi(2) + (points[36][1] - points[45][1]).powi(2)).sqrt();
    let n = points.len() as f32;
    let c = [
        points.iter().map(|p| p[0]).sum::<f32>() / n,
        points.iter().map(|p| p[1]).sum::<f32>() / n,
    ];
    let bc = b.centre();
    ([(bc[0] - c[0]) / d, (bc[1] - c[1]) / d], b.width / d)
}

/// Where every box measured fell (the fixture photo and the ten built-in faces below): the box
/// centre 0.00–0.04 eye distances across from the landmarks' centroid and 0.14–0.27 above it,
/// the box 1.51–1.83 eye distances wide. The bounds leave a margin around that.
fn assert_placed(what: &str, b: &FaceBox, points: &[[f32; 2]]) {
    let (offset, width) = placement(b, points);
    eprintln!(
        "{what}: centre offset ({:.3}, {:.3}), width {width:.3}, score {:.1}",
        offset[0], offset[1], b.score
    );
    assert!(offset[0].abs() < 0.1, "{what}: the box is {:.2} eye distances across", offset[0]);
    assert!(
        (-0.35..-0.05).contains(&offset[1]),
        "{what}: the box is {:.2} eye distances down",
        offset[1]
    );
    assert!((1.35..2.0).contains(&width), "{what}: the box is {width:.2} eye distances wide");
}

#[test]
fn the_fixture_photo_has_one_face_where_its_landmarks_are() {
    let (image, points) = fixture();
    let faces = detect(&image);
    assert_eq!(faces.len(), 1, "{faces:?}");
    assert_placed("astronaut", &faces[0], &points);

    // Grey: the same box (the detector sees luma either way).
    let grey = image::DynamicImage::ImageLuma8(image::imageops::grayscale(&image)).into_rgba8();
    assert_eq!(detect(&grey), faces);

    // The photo at 2.5 times its size, pasted at (700, 150) of a 1920×1080 canvas: found there,
    // in the canvas's pixels (the detector saw it scaled to 1024 wide).
    let big = image::imageops::resize(&image, 720, 720, image::imageops::FilterType::Triangle);
    let mut canvas = RgbaImage::from_pixel(1920, 1080, image::Rgba([90, 100, 110, 255]));
    image::imageops::overlay(&mut canvas, &big, 700, 150);
    let started = std::time::Instant::now();
    let found = detect(&canvas);
    // A figure to read (`cargo test --release --test detect -- --nocapture`), not a bound.
    eprintln!("1920×1080 detected in {:.0} ms", started.elapsed().as_secs_f64() * 1000.0);
    assert_eq!(found.len(), 1, "{found:?}");
    let moved: Vec<[f32; 2]> =
        points.iter().map(|p| [p[0] * 2.5 + 700.0, p[1] * 2.5 + 150.0]).collect();
    assert_placed("astronaut on a 1920×1080 canvas", &found[0], &moved);
}

#[test]
fn the_built_in_faces_are_found_as_photos_are() {
    for k in 0..10 {
        let person = facefuse::generator::subject(facefuse::generator::BUILTIN_SEED, k);
        let image = person.render(None, 256);
        let points: Vec<[f32; 2]> =
            person.landmarks_at(None, 256).points.iter().map(|p| [p.x, p.y]).collect();
        let faces = detect(&image);
        assert_eq!(faces.len(), 1, "s{k:03}: {faces:?}");
        assert_placed(&format!("s{k:03}"), &faces[0], &points);
    }
}

/// The model's mean shape as a `Shape`.
fn mean_shape(model: &facefuse::model::Model) -> facefuse::landmarks::Shape {
    let points = model.shape_model().mean_points();
    facefuse::landmarks::Shape::new(
        points.iter().map(|p| glam::Vec2::new(p[0] as f32, p[1] as f32)).collect(),
    )
}

/// The first guess before any search: the mean shape placed in the detection box, learned on
/// the built-in training faces and measured (NME, the 300-W normalization) on faces it never
/// saw: built-in faces at several scales and offsets on a larger canvas, and the fixture photo.
/// Measured: held-out built-in faces 3.0–15.4 %, mean 8.7 %; the fixture photo 8.4 %. This is
/// where the ASM search starts; the bounds (mean 12 %, each face 20 %) guard the placement.
#[test]
fn the_box_places_the_mean_shape_near_the_landmarks() {
    use facefuse::detect::place::Placement;
    use facefuse::landmarks::ibug68::nme;
    let dataset = facefuse::dataset::Dataset::builtin();
    let model = facefuse::model::Model::train(
        &dataset.training_subjects(),
        &facefuse::model::TrainOptions::default(),
    )
    .unwrap();
    let mean = mean_shape(&model);
    let faces: Vec<_> = dataset
        .subjects
        .iter()
        .filter_map(|s| {
            let image = s.neutral.load_image().unwrap();
            detect(&image).first().map(|b| (*b, s.neutral.landmarks.clone()))
        })
        .collect();
    assert_eq!(faces.len(), dataset.subjects.len(), "every training face is found");
    let placement = Placement::learn(&mean, &faces).unwrap();
    eprintln!("{placement:?}");

    let mut errors = Vec::new();
    for k in 0..12 {
        let person = facefuse::generator::subject(facefuse::generator::BUILTIN_SEED, 80 + k);
        let pose = facefuse::generator::Pose {
            scale: [1.0, 1.6, 2.3][k % 3],
            offset: glam::Vec2::new([0.0, -90.0, 120.0, 40.0][k % 4], [0.0, 60.0, -40.0][k % 3]),
            canvas: (800, 600),
            ..Default::default()
        };
        let (image, truth) = person.render_posed(None, &pose);
        let found = detect(&image);
        assert!(!found.is_empty(), "held-out face {k} not found");
        let e = nme(&placement.place(&mean, &found[0]), &truth).unwrap();
        eprintln!("held-out s{:03} (scale {}): NME {:.3}", 80 + k, pose.scale, e);
        errors.push(e);
    }
    let (photo, points) = fixture();
    let truth = facefuse::landmarks::Shape::new(
        points.iter().map(|p| glam::Vec2::new(p[0], p[1])).collect(),
    );
    let astronaut = nme(&placement.place(&mean, &detect(&photo)[0]), &truth).unwrap();
    let built_in = errors.iter().sum::<f32>() / errors.len() as f32;
    eprintln!("placement NME: built-in held-out mean {built_in:.3}, astronaut {astronaut:.3}");
    assert!(built_in < 0.12, "mean NME {built_in:.3} on held-out built-in faces");
    assert!(errors.iter().all(|&e| e < 0.2), "{errors:?}");
    assert!(astronaut < 0.12, "NME {astronaut:.3} on the fixture photo");
}
