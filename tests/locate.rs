//! Finding landmarks (detection, placement, ASM search) on faces the model never saw: built-in
//! faces posed at several scales, places and rolls, and the real fixture photo. Accuracy is NME,
//! the 300-W normalization (mean point error over the outer eye-corner distance).

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests unwrap: a failure is the report

use std::path::Path;
use std::sync::OnceLock;

use facefuse::dataset::Dataset;
use facefuse::landmarks::ibug68::nme;
use facefuse::landmarks::{Shape, pts::Origin};
use facefuse::locate::{self, LocateError};
use facefuse::model::{Model, TrainOptions};
use image::RgbaImage;

/// The built-in model with its profiles (learnt once for all tests here).
fn model() -> &'static Model {
    static MODEL: OnceLock<Model> = OnceLock::new();
    MODEL.get_or_init(|| {
        let dataset = Dataset::builtin();
        let model = Model::train(&dataset.training_subjects(), &TrainOptions::default()).unwrap();
        let started = std::time::Instant::now();
        let model = locate::learn(&dataset, model, &|_, _| {}).unwrap();
        eprintln!("profiles learnt in {:.1} s", started.elapsed().as_secs_f64());
        model
    })
}

fn fixture() -> (RgbaImage, Shape) {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/astronaut");
    let image = image::open(dir.join("astronaut.png")).unwrap().into_rgba8();
    (image, facefuse::landmarks::read(&dir.join("astronaut.pts"), Origin::OneBased).unwrap())
}

/// Held-out built-in faces (subjects 80 on, never trained on) at three scales, four places and
/// three rolls on an 800×600 canvas.
#[test]
fn the_search_finds_held_out_built_in_faces() {
    let model = model();
    let mut errors = Vec::new();
    for k in 0..12 {
        let person = facefuse::synth::subject(facefuse::synth::BUILTIN_SEED, 80 + k);
        let pose = facefuse::synth::Pose {
            scale: [1.0, 1.6, 2.3][k % 3],
            rotation: [0.0, 0.12, -0.2][k % 3],
            offset: glam::Vec2::new([0.0, -90.0, 120.0, 40.0][k % 4], [0.0, 60.0, -40.0][k % 3]),
            canvas: (800, 600),
            ..Default::default()
        };
        let (image, truth) = person.render_posed(None, &pose);
        let found = locate::locate(&image, Path::new("held-out.png"), model, None).unwrap();
        let e = nme(&found.found.shape, &truth).unwrap();
        let m = model.shape_model().mean_points();
        let mean =
            Shape::new(m.iter().map(|p| glam::Vec2::new(p[0] as f32, p[1] as f32)).collect());
        let placed = model.search_model().unwrap().placement.place(&mean, &found.faces[0]);
        eprintln!(
            "held-out s{:03} (placed {:.3}, scale {}, roll {}): NME {e:.3} after {} steps, score {:.2}",
            80 + k,
            nme(&placed, &truth).unwrap(),
            pose.scale,
            pose.rotation,
            found.found.steps,
            found.found.score
        );
        errors.push(e);
    }
    let mean = errors.iter().sum::<f32>() / errors.len() as f32;
    eprintln!("search NME on held-out built-in faces: mean {mean:.3}");
    // Measured: mean 4.3 %, each face 1.5–8.0 % (the placement alone: mean 8.7 %).
    assert!(mean < 0.06, "mean NME {mean:.3}");
    assert!(errors.iter().all(|&e| e < 0.12), "{errors:?}");
}

#[test]
fn the_search_finds_the_fixture_photo() {
    let (photo, truth) = fixture();
    let found = locate::locate(&photo, Path::new("astronaut.png"), model(), None).unwrap();
    let e = nme(&found.found.shape, &truth).unwrap();
    eprintln!(
        "astronaut: NME {e:.3} after {} steps, score {:.2}",
        found.found.steps, found.found.score
    );
    // Measured: 6.6 % (the placement alone: 8.4 %); the bar for frontal photos is 8 %.
    assert!(e < 0.08, "NME {e:.3}");
}

#[test]
fn a_photo_without_a_face_is_refused() {
    let blank = RgbaImage::from_pixel(300, 200, image::Rgba([120, 130, 140, 255]));
    let e = locate::locate(&blank, Path::new("wall.png"), model(), None).unwrap_err();
    assert!(matches!(e, LocateError::NoFace { .. }));
    assert_eq!(e.to_string(), "no face found in wall.png");
}

/// The fixture photo shrunk: at 96 pixels wide its face box is 35 pixels and the fit holds; at
/// 84 its box is 30 pixels, below [`locate::MIN_FACE_WIDTH`] (measured on the fixture shrunk to
/// 84–98 pixels: boxes of 29–30 pixels gave NME 5.5–9.0 %, boxes of 31–35 pixels 5.6–6.9 %), and
/// it is refused with its size.
#[test]
fn a_face_too_small_to_fit_is_refused_with_its_size() {
    let (photo, truth) = fixture();
    let shrink = |side: u32| {
        let f = side as f32 / photo.width() as f32;
        let h = (photo.height() as f32 * f).round() as u32;
        let small = image::imageops::resize(&photo, side, h, image::imageops::FilterType::Triangle);
        (small, truth.map(|p| (p + 0.5) * f - 0.5))
    };
    let (small, truth) = shrink(96);
    let found = locate::locate(&small, Path::new("small.png"), model(), None).unwrap();
    let e = nme(&found.found.shape, &truth).unwrap();
    eprintln!("96 px photo: box {:.0} px, NME {e:.3}", found.faces[0].width);
    assert!(e < 0.08, "NME {e:.3}");

    let (tiny, _) = shrink(84);
    let e = locate::locate(&tiny, Path::new("tiny.png"), model(), None).unwrap_err();
    assert_eq!(
        e.to_string(),
        "the face in tiny.png is 30 pixels wide; landmarks need a face at least 32 pixels wide \
         (a larger or closer photo)"
    );
}
