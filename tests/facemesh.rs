//! The face mesh finder (src/facemesh/, `--finder mesh`, the default): the networks as tract
//! runs them against LiteRT's run of the original TFLite files, and the found landmarks on the
//! real fixture photo (colour, grey, rolled, small, twice in one photo) and on held-out built-in
//! faces posed and turned, side by side with the ASM search. Accuracy is NME, the 300-W
//! normalization (mean point error over the outer eye-corner distance).
//!
//! The fixture is a test, not training data: nothing in the finder is tuned to it.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests unwrap: a failure is the report

#[path = "support/faces.rs"]
mod faces;

use std::path::Path;
use std::sync::OnceLock;

use facefuse::facemesh::crop::{Pyramid, Region};
use facefuse::facemesh::net::Networks;
use facefuse::landmarks::Shape;
use facefuse::landmarks::ibug68::nme;
use facefuse::locate::{self, Finder, LocateError, Located};
use facefuse::model::Model;
use glam::Vec2;
use image::RgbaImage;

fn model() -> &'static Model {
    static MODEL: OnceLock<Model> = OnceLock::new();
    MODEL.get_or_init(|| locate::builtin().unwrap())
}

fn fixtures() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures")
}

fn floats(v: &serde_json::Value) -> Vec<f32> {
    v.as_array().unwrap().iter().map(|x| x.as_f64().unwrap() as f32).collect()
}

fn rgb_of(file: &str, f: impl Fn(u8) -> f32) -> Vec<f32> {
    let img = image::open(fixtures().join("facemesh").join(file)).unwrap().into_rgb8();
    img.into_raw().into_iter().map(f).collect()
}

fn worst(a: &[f32], b: &[f32]) -> f32 {
    assert_eq!(a.len(), b.len());
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f32::max)
}

/// tract's run of the converted networks gives LiteRT's outputs of the original TFLite files
/// on the same inputs (tests/fixtures/facemesh, written by the conversion script). Measured:
/// within 6e-4 of the JSON, whose six significant digits round points of up to 160 pixels by
/// up to 1e-4 of them; unrounded, 1.2e-4 pixels (src/facemesh/models/PROVENANCE.md).
#[test]
fn the_networks_give_what_litert_gives() {
    let nets = Networks::get().unwrap();
    let read = |f: &str| -> serde_json::Value {
        serde_json::from_slice(&std::fs::read(fixtures().join("facemesh").join(f)).unwrap())
            .unwrap()
    };
    let want = read("mesh_expected.json");
    let (points, flag) = nets.mesh(&rgb_of("mesh_input.png", |p| f32::from(p) / 255.0)).unwrap();
    let off = worst(&points, &floats(&want["landmarks"]));
    assert!(off < 2e-3, "the mesh's points are {off} pixels off LiteRT's");
    assert!((flag - want["face_flag"].as_f64().unwrap() as f32).abs() < 1e-3);

    let want = read("detect_expected.json");
    let (values, logits) =
        nets.detect(&rgb_of("detect_input.png", |p| f32::from(p) / 127.5 - 1.0)).unwrap();
    assert!(worst(&logits, &floats(&want["classificators"])) < 1e-3);
    let anchors = want["anchors"].as_array().unwrap();
    for (a, expected) in anchors.iter().zip(want["regressors"].as_array().unwrap()) {
        let a = a.as_u64().unwrap() as usize;
        let off = worst(&values[a * 16..(a + 1) * 16], &floats(expected));
        assert!(off < 1e-3, "anchor {a}: {off}");
    }
}

fn find(image: &RgbaImage, finder: Finder) -> Located {
    locate::locate(image, Path::new("photo.png"), model(), None, finder).unwrap()
}

fn report(what: &str, located: &Located, truth: &Shape) -> (f32, Vec<(&'static str, f32)>) {
    let e = nme(&located.found.shape, truth).unwrap();
    let features = faces::per_feature(&located.found.shape, truth);
    let words: Vec<String> =
        features.iter().map(|(n, v)| format!("{n} {:.1}", v * 100.0)).collect();
    eprintln!("{what} ({}): NME {:.1} % ({})", located.finder.name(), e * 100.0, words.join(", "));
    (e, features)
}

/// The fixture photo, colour and grey, by the mesh and by the search. Measured: the mesh 4.8 %
/// colour and 4.9 % grey (mouth 3.1 and 3.1 %, jaw 6.8 and 7.0 %), the search 6.5 % and 6.1 %
/// (mouth 5.2 and 5.1 %); the bars are the for frontal photos (5.5 %, mouth 3.5 %).
#[test]
fn the_mesh_finds_the_fixture_photo_feature_by_feature() {
    for file in ["astronaut.png", "astronaut_grey.png"] {
        let (photo, truth) = faces::fixture(file);
        let asm = find(&photo, Finder::Asm);
        report(file, &asm, &truth);
        let mesh = find(&photo, Finder::Mesh);
        let (e, features) = report(file, &mesh, &truth);
        let seen = mesh.mesh.unwrap();
        eprintln!(
            "  pose {:?}, presence {:.3}, fit moved {:.3}",
            seen.pose, seen.presence, seen.fit_moved
        );
        assert!(e < 0.055, "{file}: NME {e:.3}");
        let mouth = features.iter().find(|(n, _)| *n == "mouth").unwrap().1;
        assert!(mouth < 0.035, "{file}: mouth {mouth:.3}");
        assert!(seen.presence > 0.9, "{file}: presence {}", seen.presence);
        assert!(seen.pose.yaw.to_degrees().abs() < 15.0, "{:?}", seen.pose);
    }
}

/// `photo` turned by `angle` (clockwise on screen) about its centre onto a `side`-pixel square
/// of its edge colour, and `truth` with it.
fn rolled(photo: &RgbaImage, truth: &Shape, angle: f32, side: u32) -> (RgbaImage, Shape) {
    let centre = Vec2::new(photo.width() as f32 - 1.0, photo.height() as f32 - 1.0) / 2.0;
    // The square's x axis runs at -angle in the photo, so the photo's runs at +angle in it.
    let region = Region { centre, side: side as f32, angle: -angle };
    let rgb = Pyramid::new(photo).sample(&region, side as usize, None);
    let out = RgbaImage::from_fn(side, side, |x, y| {
        let i = (y * side + x) as usize * 3;
        let c = |k: usize| (rgb[i + k] * 255.0).round() as u8;
        image::Rgba([c(0), c(1), c(2), 255])
    });
    let turn = Vec2::from_angle(angle);
    let mid = Vec2::splat(side as f32 - 1.0) / 2.0;
    (out, truth.map(|p| mid + turn.rotate(p - centre)))
}

/// Grey and rolled by up to 45°: found, the points as near as upright (measured 4.8–5.0 %
/// at every roll). The roll the mesh reads must be within 8° of the turn (not printed; the
/// bar is a guess at the eye line's own tilt on the fixture, 3° upright, plus margin).
#[test]
fn a_grey_rolled_face_is_found() {
    let (grey, truth) = faces::fixture("astronaut_grey.png");
    for degrees in [-45.0f32, -20.0, 10.0, 30.0, 45.0] {
        let (photo, truth) = rolled(&grey, &truth, degrees.to_radians(), 420);
        let mesh = find(&photo, Finder::Mesh);
        let (e, _) = report(&format!("grey rolled {degrees}°"), &mesh, &truth);
        let roll = mesh.mesh.unwrap().pose.roll.to_degrees();
        assert!(e < 0.07, "rolled {degrees}°: NME {e:.3}");
        assert!((roll - degrees).abs() < 8.0, "rolled {degrees}°: roll read {roll:.1}°");
    }
}

/// `photo` shrunk to `face`'s width as a share of it, on a 1920×1080 grey canvas at `at`.
fn placed(
    canvas: &mut RgbaImage,
    photo: &RgbaImage,
    truth: &Shape,
    side: u32,
    at: (u32, u32),
) -> Shape {
    let f = side as f32 / photo.width() as f32;
    let small = image::imageops::resize(photo, side, side, image::imageops::FilterType::Triangle);
    image::imageops::replace(canvas, &small, i64::from(at.0), i64::from(at.1));
    truth.map(|p| (p + 0.5) * f - 0.5 + Vec2::new(at.0 as f32, at.1 as f32))
}

fn canvas() -> RgbaImage {
    RgbaImage::from_pixel(1920, 1080, image::Rgba([96, 104, 112, 255]))
}

/// A small face in a large photo: the fixture at 160 pixels (its face about 70 pixels wide) in
/// a 1920×1080 frame, which the whole-photo pass sees at 128 pixels as a 5-pixel face; found by
/// the tiles (measured: NME 4.9 %, its eye-corner face width 51 pixels).
#[test]
fn a_small_face_in_a_large_photo_is_found() {
    let (photo, truth) = faces::fixture("astronaut.png");
    let mut big = canvas();
    let truth = placed(&mut big, &photo, &truth, 160, (1400, 700));
    let mesh = find(&big, Finder::Mesh);
    let width = truth.points[16].distance(truth.points[0]);
    let (e, _) = report(&format!("a {width:.0}-pixel face in 1920×1080"), &mesh, &truth);
    assert!(e < 0.08, "NME {e:.3}");
}

/// Two faces in one photo: both listed, largest first, and each can be chosen (measured 4.9 %
/// each; seen whole, BlazeFace boxed them at 540 and 480 pixels, and they are looked at again
/// closer).
#[test]
fn every_face_of_a_photo_is_listed_and_each_can_be_chosen() {
    let (photo, truth) = faces::fixture("astronaut.png");
    let mut two = canvas();
    let big = placed(&mut two, &photo, &truth, 560, (100, 300));
    let small = placed(&mut two, &photo, &truth, 400, (1300, 200));
    for (k, truth) in [big, small].iter().enumerate() {
        let found =
            locate::locate(&two, Path::new("two.png"), model(), Some(k), Finder::Mesh).unwrap();
        eprintln!("faces {:?}", found.faces);
        assert_eq!(found.faces.len(), 2, "{:?}", found.faces);
        let (e, _) = report(&format!("face {} of two", k + 1), &found, truth);
        assert!(e < 0.06, "face {}: NME {e:.3}", k + 1);
    }
    let e = locate::locate(&two, Path::new("two.png"), model(), Some(2), Finder::Mesh).unwrap_err();
    assert_eq!(e.to_string(), "two.png has 2 face(s); there is no face 3");
}

#[test]
fn a_photo_without_a_face_is_refused() {
    let blank = RgbaImage::from_pixel(300, 200, image::Rgba([120, 130, 140, 255]));
    let e = locate::locate(&blank, Path::new("wall.png"), model(), None, Finder::Mesh).unwrap_err();
    assert!(matches!(e, LocateError::NoFace { .. }), "{e}");
    assert_eq!(e.to_string(), "no face found in wall.png");
}

/// Held-out built-in faces (drawn by the generator, never trained on by either finder's
/// networks or the model's profiles) at several scales, places, rolls and turns to 45°, by
/// both finders.
#[test]
fn held_out_built_in_faces_by_both_finders() {
    let turns = [0.0f32, 0.0, -45.0, -30.0, -15.0, 15.0, 30.0, 45.0];
    let mut errors = [Vec::new(), Vec::new()];
    for (k, degrees) in turns.into_iter().enumerate() {
        let (image, truth) = faces::held_out(k, degrees);
        for (i, finder) in Finder::ALL.into_iter().enumerate() {
            let found = find(&image, finder);
            let (e, _) = report(&format!("s{:03} turned {degrees}°", 80 + k), &found, &truth);
            errors[i].push(e);
        }
    }
    let mean = |v: &[f32]| v.iter().sum::<f32>() / v.len() as f32;
    eprintln!("held-out: mesh mean {:.3}, asm mean {:.3}", mean(&errors[0]), mean(&errors[1]));
    // Measured: the mesh 6.4 % (4.9–5.9 % to 30°, 8.7 and 10.9 % at 45°, the jaw's far side
    // 18–20 %); the search 10.8 % (1.5–4.9 % to 30° on the drawn faces it learnt its profiles
    // on, 33–34 % at 45°). Every face by the mesh within 12 %.
    assert!(mean(&errors[0]) < 0.075, "{:?}", errors[0]);
    assert!(errors[0].iter().all(|&e| e < 0.12), "{:?}", errors[0]);
}

/// The area where two polygons overlap over the area either covers, sampled on a fine grid.
fn polygon_iou(a: &[Vec2], b: &[Vec2]) -> f32 {
    let inside = |poly: &[Vec2], p: Vec2| {
        let mut odd = false;
        for (i, q) in poly.iter().enumerate() {
            let r = poly[(i + 1) % poly.len()];
            if (q.y > p.y) != (r.y > p.y) && p.x < q.x + (p.y - q.y) / (r.y - q.y) * (r.x - q.x) {
                odd = !odd;
            }
        }
        odd
    };
    let all: Vec<Vec2> = a.iter().chain(b).copied().collect();
    let lo = all.iter().copied().fold(Vec2::splat(f32::MAX), Vec2::min);
    let hi = all.iter().copied().fold(Vec2::splat(f32::MIN), Vec2::max);
    let (mut both, mut either) = (0u32, 0u32);
    let step = 0.25;
    let mut y = lo.y;
    while y <= hi.y {
        let mut x = lo.x;
        while x <= hi.x {
            let p = Vec2::new(x, y);
            let (i, j) = (inside(a, p), inside(b, p));
            both += u32::from(i && j);
            either += u32::from(i || j);
            x += step;
        }
        y += step;
    }
    both as f32 / either.max(1) as f32
}

/// The opened mouth goes where the photo's lips are: the found inner-lip polygon (60–67) covers
/// the manual one (measured: IoU 0.84).
#[test]
fn the_found_inner_lips_overlap_the_manual_ones() {
    let (photo, truth) = faces::fixture("astronaut.png");
    let found = find(&photo, Finder::Mesh).found.shape;
    let iou = polygon_iou(&found.points[60..68], &truth.points[60..68]);
    eprintln!("inner lips: IoU {iou:.3}");
    assert!(iou >= 0.7, "IoU {iou:.3}");
}

/// The landmark editor's "fit again" with the mesh: from rough points (the fixture's own made a
/// tenth larger, moved by a twentieth of the face and rolled by 0.1 rad, as a hasty drag leaves
/// them) the mesh in the crop they set finds what it finds from the detector's box (measured:
/// 5.0 %, 0.6 % from the points found from the box).
#[test]
fn fit_again_with_the_mesh_starts_from_rough_points() {
    let (photo, truth) = faces::fixture("astronaut.png");
    let centre = truth.centroid();
    let width = (truth.points[16] - truth.points[0]).length();
    let turn = Vec2::from_angle(0.1);
    let rough = truth.map(|p| centre + turn.rotate(p - centre) * 1.1 + Vec2::splat(0.05 * width));
    let path = Path::new("photo.png");
    let again = locate::refit(&photo, path, model(), &rough, Finder::Mesh).unwrap();
    let found = find(&photo, Finder::Mesh);
    let e = nme(&again.shape, &truth).unwrap();
    let apart = nme(&again.shape, &found.found.shape).unwrap();
    eprintln!(
        "fit again from rough points: NME {:.1} %, {:.2} % from the found",
        e * 100.0,
        apart * 100.0
    );
    assert!(e < 0.055, "NME {e:.3}");
    assert!(apart < 0.01, "{apart:.3} from the points found from the detector's box");
    // The search still takes the model's profiles; the mesh needs 68 points.
    let five = Shape::new(rough.points[..5].to_vec());
    let refused = locate::refit(&photo, path, model(), &five, Finder::Mesh).unwrap_err();
    assert!(matches!(refused, LocateError::NotIbug68(5)), "{refused}");
}

/// A face the mesh sees turned past the synthesis's limit is refused by its pose, in words
/// (`export` and `view` of a photo without landmarks; the drawn faces read too little turn to
/// reach it, so the message is checked here).
#[test]
fn a_turn_past_the_limit_is_refused_by_the_mesh_pose() {
    let refused = facefuse::plan::planner::refuse_turn(-62.4, "the face mesh's pose").unwrap_err();
    assert_eq!(
        refused.to_string(),
        "the face is turned about 62° to the image's left (estimated from the face mesh's pose): \
         facefuse synthesizes faces turned up to about 50°; a more frontal photo of the face will work"
    );
    assert!(facefuse::plan::planner::refuse_turn(49.0, "the face mesh's pose").is_ok());
}
