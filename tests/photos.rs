//! Real photos: a face anywhere in a large photo, at any scale and in-plane rotation, grey or
//! colour, with or without alpha, PNG or JPEG. The result is the whole photo, same size, with
//! only the face changed; the shape goes through the model's pose.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests unwrap: a failure is the report

use std::path::Path;
use std::process::{Command, Output};
use std::sync::LazyLock;

use facefuse::dataset::{Dataset, normalize};
use facefuse::expression::Expression;
use facefuse::landmarks::{self, Shape, ibug68, pts::Origin};
use facefuse::model::{Model, TrainOptions};
use facefuse::plan::{Method, PlanInfo, PlanOptions, SynthesisPlan, Target};
use facefuse::planner;
use facefuse::render::cpu;
use facefuse::synth::{self, Pose};
use glam::Vec2;
use image::RgbaImage;

static DATASET: LazyLock<Dataset> = LazyLock::new(Dataset::builtin);
static MODEL: LazyLock<Model> =
    LazyLock::new(|| Model::train(&DATASET.training_subjects(), &TrainOptions::default()).unwrap());

/// A person the model never saw.
fn person() -> synth::Subject {
    synth::subject(synth::BUILTIN_SEED, synth::BUILTIN_SUBJECTS + 3)
}

/// Where the second face of the photo sits: its top-left corner and side.
const BYSTANDER: (u32, u32, u32) = (60, 300, 420);

/// A 1920×1080 photo: the person turned by 20° and scaled 2.1× right of centre, and a second
/// person (a bystander) on the left, who must come out untouched.
fn photo() -> (RgbaImage, Shape) {
    let pose = Pose {
        rotation: 20f32.to_radians(),
        scale: 2.1,
        offset: Vec2::new(420.0, 40.0),
        canvas: (1920, 1080),
    };
    let (mut img, shape) = person().render_posed(None, &pose);
    let (x0, y0, side) = BYSTANDER;
    let other = synth::subject(synth::BUILTIN_SEED, synth::BUILTIN_SUBJECTS + 4);
    let (face, _) = other.render_posed(
        None,
        &Pose { rotation: -0.1, scale: 1.5, offset: Vec2::ZERO, canvas: (side, side) },
    );
    image::imageops::replace(&mut img, &face, x0 as i64, y0 as i64);
    (img, shape)
}

fn build(target: &Target, method: Method, e: Expression) -> (SynthesisPlan, PlanInfo) {
    planner::build(&MODEL, &DATASET, target, &PlanOptions::new(method, e)).unwrap()
}

/// The pixels (x, y) where two images of one size differ in any channel.
fn changed(a: &RgbaImage, b: &RgbaImage) -> Vec<(u32, u32)> {
    assert_eq!(a.dimensions(), b.dimensions());
    a.enumerate_pixels()
        .filter(|&(x, y, p)| p != b.get_pixel(x, y))
        .map(|(x, y, _)| (x, y))
        .collect()
}

/// Mean absolute difference over the pixels where `mask` holds, in 8-bit codes (RGB).
fn mean_diff(a: &RgbaImage, b: &RgbaImage, mask: impl Fn(u32, u32) -> bool) -> f64 {
    let (mut sum, mut n) = (0.0, 0usize);
    for (x, y, p) in a.enumerate_pixels() {
        if mask(x, y) {
            let q = b.get_pixel(x, y);
            sum += (0..3).map(|k| (p[k] as f64 - q[k] as f64).abs()).sum::<f64>();
            n += 3;
        }
    }
    sum / n as f64
}

/// The inner face of a canonical 256² frame: inside the jaw line and below the brows.
fn inner_face(canonical: &Shape) -> impl Fn(u32, u32) -> bool + use<> {
    let jaw: Vec<Vec2> = canonical.points[0..17].to_vec();
    let top = canonical.points[17..27].iter().map(|p| p.y).fold(f32::MAX, f32::min);
    move |x, y| {
        let p = Vec2::new(x as f32, y as f32);
        // The jaw is a U: a point is inside when it is below the brows and between the jaw's
        // sides at its height (even-odd over the closed jaw polygon).
        let mut inside = false;
        for i in 0..jaw.len() {
            let (a, b) = (jaw[i], jaw[(i + 1) % jaw.len()]);
            if (a.y > p.y) != (b.y > p.y) && p.x < a.x + (p.y - a.y) * (b.x - a.x) / (b.y - a.y) {
                inside = !inside;
            }
        }
        inside && p.y > top
    }
}

#[test]
fn a_face_in_a_large_rotated_photo_changes_only_the_face() {
    let (img, shape) = photo();
    let target = Target { id: None, image: img.clone(), landmarks: shape.clone() };
    let (plan, info) = build(&target, Method::Fusion, Expression::Surprise);
    let out = cpu::render(&plan, 1.0);
    assert_eq!(out.dimensions(), (1920, 1080));

    // Only pixels near the face change: none farther from the face's centre than 2.5 inter-ocular
    // distances (the mesh's ring), and none of the bystander's.
    let centre = shape.points.iter().copied().sum::<Vec2>() / shape.num_points() as f32;
    let iod = ibug68::inter_ocular(&shape).unwrap();
    let moved = changed(&img, &out);
    assert!(moved.len() > 20_000, "only {} pixels changed", moved.len());
    let farthest = moved
        .iter()
        .map(|&(x, y)| Vec2::new(x as f32, y as f32).distance(centre))
        .fold(0.0, f32::max);
    assert!(farthest < 2.5 * iod, "a pixel {farthest:.0} px from the face changed (IOD {iod:.0})");
    let (x0, y0, side) = BYSTANDER;
    assert!(
        moved.iter().all(|&(x, y)| !(x0..x0 + side).contains(&x) || !(y0..y0 + side).contains(&y)),
        "the bystander's face changed"
    );

    // The shape goes through the pose: brought back to the canonical frame, the synthesized
    // landmarks are those of the same face synthesized upright at 256² (the model is
    // similarity-invariant; what is left is float rounding).
    let p = person();
    let upright = Target {
        id: None,
        image: p.render(None, synth::CANONICAL_SIZE),
        landmarks: p.landmarks(None),
    };
    let (upright_plan, upright_info) = build(&upright, Method::Fusion, Expression::Surprise);
    assert_eq!(info.sample, upright_info.sample, "the pose changed the chosen sample");
    let canonical_from_photo = normalize::canonical_from_image(&shape).unwrap();
    let back = info.shapes.s1.map(|q| canonical_from_photo.transform_point2(q));
    let rmse = (back
        .points
        .iter()
        .zip(&upright_info.shapes.s1.points)
        .map(|(a, b)| a.distance_squared(*b))
        .sum::<f32>()
        / 68.0)
        .sqrt();
    assert!(rmse < 0.02, "posed and upright shapes differ by {rmse} canonical px");

    // And the texture: the photo's result, resampled into the canonical frame, is close to the
    // upright result inside the face. Not equal: the photo's face is drawn 2.1× larger, so the
    // samples are magnified rather than copied, and its ring is not pushed against the image
    // edges as the upright face's is, so the triangles (and the mask feather across them)
    // differ near the jaw. Measured: the upright synthesis changes the inner face by 7.3 codes
    // on average; the two results differ by 1.4 codes, of which 0.24 is already between the
    // two inputs (the generator's anti-aliasing at 2.1×, a bilinear warp back). Bound: a
    // quarter of the change.
    let mask = inner_face(&p.landmarks(None));
    let upright_out = cpu::render(&upright_plan, 1.0);
    let change = mean_diff(&upright.image, &upright_out, &mask);
    let floor =
        mean_diff(&normalize::warp_to_canonical(&img, canonical_from_photo), &upright.image, &mask);
    let apart =
        mean_diff(&normalize::warp_to_canonical(&out, canonical_from_photo), &upright_out, &mask);
    eprintln!(
        "inner face, mean |Δ| in codes: change {change:.2}, inputs apart {floor:.2}, results apart {apart:.2}"
    );
    assert!(change > 3.0, "the surprise barely changed the upright face ({change:.2})");
    assert!(apart < floor + 0.25 * change, "results {apart:.2} apart, change {change:.2}");
}

#[test]
fn a_grey_photo_stays_grey() {
    let dir = tempfile::tempdir().unwrap();
    let (img, shape) = photo();
    // Saved as an 8-bit grey PNG and read back the way every photo is read.
    let path = dir.path().join("grey.png");
    image::DynamicImage::ImageRgba8(img).into_luma8().save(&path).unwrap();
    let lm = dir.path().join("grey.pts");
    landmarks::write(&lm, &shape, Origin::OneBased).unwrap();
    let (image, landmarks) = facefuse::face::read(&path, &lm, Origin::OneBased).unwrap();
    let target = Target { id: None, image: image.clone(), landmarks };
    for method in [Method::Fusion, Method::Eri] {
        let (plan, _) = build(&target, method, Expression::Happy);
        let out = cpu::render(&plan, 1.0);
        assert!(changed(&image, &out).len() > 10_000, "{method}: the face did not change");
        let coloured = out.pixels().filter(|p| p[0] != p[1] || p[1] != p[2]).count();
        assert_eq!(coloured, 0, "{method}: {coloured} pixels of the grey photo came out coloured");
    }
}

#[test]
fn alpha_is_kept() {
    let (mut img, shape) = photo();
    // A photo with an alpha channel: 200 everywhere, a transparent corner.
    for (x, y, p) in img.enumerate_pixels_mut() {
        p[3] = if x < 40 && y < 40 { 0 } else { 200 };
    }
    let target = Target { id: None, image: img.clone(), landmarks: shape };
    let (plan, _) = build(&target, Method::Fusion, Expression::Happy);
    let out = cpu::render(&plan, 1.0);
    for (x, y, p) in out.enumerate_pixels() {
        assert_eq!(p[3], img.get_pixel(x, y)[3], "alpha at ({x}, {y})");
    }
}

fn facefuse(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_facefuse")).args(args).output().unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The photo as a JPEG with 0-based JSON landmarks, through the command line: one PNG of the
/// photo's size.
#[test]
fn a_jpeg_photo_exports_whole() {
    let dir = tempfile::tempdir().unwrap();
    let (img, shape) = photo();
    let jpg = dir.path().join("photo.jpg");
    image::DynamicImage::ImageRgba8(img).into_rgb8().save(&jpg).unwrap();
    let json = dir.path().join("photo.json");
    landmarks::write(&json, &shape, Origin::ZeroBased).unwrap();
    let out = dir.path().join("out");
    let o = facefuse(&[
        "export",
        "--target",
        jpg.to_str().unwrap(),
        "--target-landmarks",
        json.to_str().unwrap(),
        "--expression",
        "happy",
        "--phi",
        "1",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let names: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names, ["photo_happy_fusion_phi1.000.png"]);
    let frame = image::open(out.join(&names[0])).unwrap();
    assert_eq!((frame.width(), frame.height()), (1920, 1080));
    // The input was only read.
    assert!(Path::new(&jpg).is_file() && Path::new(&json).is_file());
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 3);
}

/// A photo larger than the GPU's textures (a GPU opened with 1024-pixel textures): `--backend
/// auto` renders it on the CPU, exactly as `--backend cpu` does, and says so; `--backend gpu`
/// refuses with the sizes, writing nothing.
#[test]
fn a_photo_larger_than_the_gpu_takes_falls_back_to_the_cpu() {
    if facefuse::render::context_for_tests().is_none() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let (img, shape) = photo();
    let png = dir.path().join("photo.png");
    img.save(&png).unwrap();
    let pts = dir.path().join("photo.pts");
    landmarks::write(&pts, &shape, Origin::OneBased).unwrap();
    let export = |backend: &str, out: &Path| {
        Command::new(env!("CARGO_BIN_EXE_facefuse"))
            .env(facefuse::render::MAX_TEXTURE_ENV, "1024")
            .args(["export", "--target", png.to_str().unwrap()])
            .args(["--target-landmarks", pts.to_str().unwrap()])
            .args(["--expression", "surprise", "--phi", "1", "--backend", backend])
            .arg("--out")
            .arg(out)
            .output()
            .unwrap()
    };
    let name = "photo_surprise_fusion_phi1.000.png";

    let auto = export("auto", &dir.path().join("auto"));
    assert!(auto.status.success(), "{}", stderr(&auto));
    assert!(
        stderr(&auto).contains(
            "the target image is 1920×1080; the GPU takes 1 to 1024 pixels a side: photo renders on the CPU"
        ),
        "{}",
        stderr(&auto)
    );
    let cpu = export("cpu", &dir.path().join("cpu"));
    assert!(cpu.status.success(), "{}", stderr(&cpu));
    let bytes = |d: &str| std::fs::read(dir.path().join(d).join(name)).unwrap();
    assert!(bytes("auto") == bytes("cpu"), "auto's fallback differs from the CPU renderer");

    let gpu = export("gpu", &dir.path().join("gpu"));
    assert_eq!(gpu.status.code(), Some(1));
    assert!(
        stderr(&gpu)
            .contains("the target image is 1920×1080; the GPU takes 1 to 1024 pixels a side"),
        "{}",
        stderr(&gpu)
    );
    assert!(!dir.path().join("gpu").exists(), "a failed export left output");
}

/// Faces small in the frame, cut by its edges, or in a corner: a plan is built for each and its
/// φ = 1 frame differs from the photo only near the face.
#[test]
fn faces_small_or_at_the_border() {
    let person = person();
    for (canvas, scale, offset) in [
        ((643, 367), 0.6, Vec2::new(150.0, -40.0)),
        ((640, 480), 1.0, Vec2::new(0.0, 180.0)),
        ((640, 480), 1.2, Vec2::new(-260.0, -190.0)),
        ((300, 300), 1.4, Vec2::new(0.0, 0.0)),
    ] {
        let pose = Pose { rotation: 0.1, scale, offset, canvas };
        let (img, shape) = person.render_posed(None, &pose);
        let target = Target { id: None, image: img.clone(), landmarks: shape };
        for e in [Expression::Happy, Expression::Surprise] {
            let built =
                planner::build(&MODEL, &DATASET, &target, &PlanOptions::new(Method::Fusion, e));
            let (plan, _) =
                built.unwrap_or_else(|err| panic!("{canvas:?} ×{scale} {offset}: {e}: {err}"));
            let out = cpu::render(&plan, 1.0);
            assert!(changed(&img, &out).len() > 200, "{canvas:?} ×{scale} {offset} {e}: no change");
        }
    }
}

/// The built-in face's landmarks turned by `theta` degrees on a cylinder through the face's
/// contour (a 2-D approximation of yaw: x = R sin(β + θ) for a point at azimuth β).
fn turned(target: &Target, theta: f32) -> Target {
    let p = &target.landmarks.points;
    let mid = p[27].x;
    let r = 0.5 * (p[16].x - p[0].x) * 1.02;
    let points = p
        .iter()
        .map(|q| {
            let beta = ((q.x - mid) / r).clamp(-1.0, 1.0).asin();
            glam::Vec2::new(mid + r * (beta + theta.to_radians()).sin(), q.y)
        })
        .collect();
    Target { landmarks: facefuse::landmarks::Shape::new(points), ..target.clone() }
}

#[test]
fn a_turned_face_works_or_is_refused_by_its_turn() {
    let person = synth::subject(synth::BUILTIN_SEED, synth::BUILTIN_SUBJECTS);
    let size = synth::CANONICAL_SIZE;
    let target = Target {
        id: None,
        image: person.render(None, size),
        landmarks: person.landmarks_at(None, size),
    };
    for e in [Expression::Happy, Expression::Surprise, Expression::Anger] {
        for method in [Method::Fusion, Method::Eri] {
            let options = PlanOptions::new(method, e);
            // 20° (read as about 17°) builds.
            planner::build(&MODEL, &DATASET, &turned(&target, 20.0), &options).unwrap();
            // 50° folds the mesh; the message says how far the face is turned, and how far
            // facefuse goes, never a triangle.
            let err = planner::build(&MODEL, &DATASET, &turned(&target, 50.0), &options)
                .unwrap_err()
                .to_string();
            assert!(
                err.starts_with("the face is turned about 44° to the image's right")
                    && err.contains("faces turned up to about 25°")
                    && !err.contains("triangle"),
                "{method} {e}: {err}"
            );
        }
    }
}
