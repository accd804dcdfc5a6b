//! Real photos: a face anywhere in a large photo, at any scale and in-plane rotation, grey or
//! colour, with or without alpha, PNG or JPEG. The result is the whole photo, same size, with
//! only the face changed; the shape goes through the model's pose.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests unwrap: a failure is the report

use std::path::Path;
use std::process::{Command, Output};
use std::sync::LazyLock;

use facefuse::canonical;
use facefuse::dataset::{Dataset, normalize};
use facefuse::expression::Expression;
use facefuse::generator::{self, Pose};
use facefuse::landmarks::{self, Shape, ibug68, pts::Origin, turn};
use facefuse::model::{Model, TrainOptions};
use facefuse::plan::planner;
use facefuse::plan::{Method, PlanInfo, PlanOptions, SynthesisPlan, Target};
use facefuse::render::cpu;
use glam::Vec2;
use image::RgbaImage;

static DATASET: LazyLock<Dataset> = LazyLock::new(Dataset::builtin);
static MODEL: LazyLock<Model> =
    LazyLock::new(|| Model::train(&DATASET.training_subjects(), &TrainOptions::default()).unwrap());

/// A person the model never saw.
fn person() -> generator::Subject {
    generator::subject(generator::BUILTIN_SEED, generator::BUILTIN_SUBJECTS + 3)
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
        yaw: 0.0,
    };
    let (mut img, shape) = person().render_posed(None, &pose);
    let (x0, y0, side) = BYSTANDER;
    let other = generator::subject(generator::BUILTIN_SEED, generator::BUILTIN_SUBJECTS + 4);
    let (face, _) = other.render_posed(
        None,
        &Pose { rotation: -0.1, scale: 1.5, offset: Vec2::ZERO, canvas: (side, side), yaw: 0.0 },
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
    let out = cpu::render(&plan, 1.0).unwrap();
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
        image: p.render(None, canonical::CANONICAL_SIZE),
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
    let upright_out = cpu::render(&upright_plan, 1.0).unwrap();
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
        let out = cpu::render(&plan, 1.0).unwrap();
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
    let out = cpu::render(&plan, 1.0).unwrap();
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
            "the target image is 1920×1080; the GPU takes at most 1024 pixels a side: photo renders on the CPU"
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
            .contains("the target image is 1920×1080; the GPU takes at most 1024 pixels a side"),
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
        let pose = Pose { rotation: 0.1, scale, offset, canvas, yaw: 0.0 };
        let (img, shape) = person.render_posed(None, &pose);
        let target = Target { id: None, image: img.clone(), landmarks: shape };
        for e in [Expression::Happy, Expression::Surprise] {
            let built =
                planner::build(&MODEL, &DATASET, &target, &PlanOptions::new(Method::Fusion, e));
            let (plan, _) =
                built.unwrap_or_else(|err| panic!("{canvas:?} ×{scale} {offset}: {e}: {err}"));
            let out = cpu::render(&plan, 1.0).unwrap();
            assert!(changed(&img, &out).len() > 200, "{canvas:?} ×{scale} {offset} {e}: no change");
        }
    }
}

/// The unseen person turned by `yaw` degrees on the generator's head cylinder, rolled by 0.25 rad,
/// on a 400² canvas: the photo, and its ground truth at `expression`.
fn turned(yaw: f32, expression: Option<(Expression, f32)>) -> (RgbaImage, Shape) {
    let pose = Pose {
        rotation: 0.25,
        scale: 1.4,
        offset: Vec2::new(6.0, -4.0),
        canvas: (400, 400),
        yaw: yaw.to_radians(),
    };
    person().render_posed(expression, &pose)
}

/// Mean absolute difference (8-bit codes, RGB) inside the landmarks' face (jaw and brows).
fn face_error(a: &RgbaImage, b: &RgbaImage, shape: &Shape) -> f64 {
    let mut hull: Vec<Vec2> = shape.points[0..17].to_vec();
    hull.extend(shape.points[17..27].iter().rev());
    mean_diff(a, b, |x, y| inside(&hull, Vec2::new(x as f32, y as f32)))
}

/// Even-odd point-in-polygon.
fn inside(polygon: &[Vec2], p: Vec2) -> bool {
    let mut inside = false;
    for i in 0..polygon.len() {
        let (a, b) = (polygon[i], polygon[(i + 1) % polygon.len()]);
        if (a.y > p.y) != (b.y > p.y) && p.x < a.x + (p.y - a.y) * (b.x - a.x) / (b.y - a.y) {
            inside = !inside;
        }
    }
    inside
}

/// The lines the ratio draws on the forehead (the arc of a misregistered hairline, bright or
/// dark): pixels of the forehead whose luminance ratio out / flat (`flat` the same plan with
/// R = 1, so the shape's own change is taken out) is outside [0.75, 1.3] — beyond what the
/// samples' wrinkles make. The forehead: above the brows by 4 to 40 % of the brow-to-chin
/// height, between the outer brow ends, where the photo shows skin.
fn forehead_lines(out: &RgbaImage, flat: &RgbaImage, photo: &RgbaImage, shape: &Shape) -> usize {
    let p = &shape.points;
    let luma = |img: &RgbaImage, x: u32, y: u32| {
        let c = img.get_pixel(x, y);
        0.2126 * c[0] as f32 + 0.7152 * c[1] as f32 + 0.0722 * c[2] as f32 + 1.0
    };
    let up = (p[27] - p[8]).normalize();
    let height = p[8].distance((p[19] + p[24]) * 0.5);
    let (l, r) = (p[17], p[26]);
    let skin = luma(photo, p[29].x as u32, p[29].y as u32);
    let mut count = 0;
    for y in 4..photo.height() - 4 {
        for x in 4..photo.width() - 4 {
            let q = Vec2::new(x as f32, y as f32);
            let across = (r - l).normalize();
            let t = (q - l).dot(across) / (r - l).length();
            let brow = l.lerp(r, t.clamp(0.0, 1.0));
            let above = (q - brow).dot(up) / height;
            if !(0.0..=1.0).contains(&t) || !(0.04..=0.4).contains(&above) {
                continue;
            }
            if luma(photo, x, y) < 0.6 * skin {
                continue; // hair
            }
            let ratio = luma(out, x, y) / luma(flat, x, y);
            if !(0.75..=1.3).contains(&ratio) {
                count += 1;
            }
        }
    }
    count
}

/// Faces turned up to 45° (and rolled) synthesize with the built-in samples: the whole expression
/// (no shape cut short), no lines on the forehead, and an error against the generator's own
/// turned expression close to the frontal face's.
#[test]
fn a_face_turned_up_to_45_degrees_synthesizes() {
    let (front, front_shape) = turned(0.0, None);
    for yaw in [-45.0f32, -30.0, 30.0, 45.0] {
        let (photo, shape) = turned(yaw, None);
        let read = turn::yaw_degrees(&shape).unwrap();
        assert!((read - yaw).abs() < 3.0, "{yaw}° read as {read:.1}°");
        let target = Target { id: None, image: photo.clone(), landmarks: shape.clone() };
        let front_target =
            Target { id: None, image: front.clone(), landmarks: front_shape.clone() };
        for e in Expression::ALL {
            let (truth, truth_shape) = turned(yaw, Some((e, 1.0)));
            let (front_truth, front_truth_shape) = turned(0.0, Some((e, 1.0)));
            for method in [Method::Fusion, Method::Eri] {
                let (plan, info) = build(&target, method, e);
                assert_eq!(info.extent, 1.0, "{yaw}° {method} {e}: {:?}", info.warnings);
                let out = cpu::render(&plan, 1.0).unwrap();
                // The same plan with R = 1: its shape alone.
                let mut flat = plan.clone();
                (flat.texture.ratio_min, flat.texture.ratio_max) = (1.0, 1.0);
                let lines = forehead_lines(&out, &cpu::render(&flat, 1.0).unwrap(), &photo, &shape);
                let error = face_error(&out, &truth, &truth_shape);
                let (front_plan, _) = build(&front_target, method, e);
                let front_error = face_error(
                    &cpu::render(&front_plan, 1.0).unwrap(),
                    &front_truth,
                    &front_truth_shape,
                );
                // Before the skin gate and the face frames: up to 390 such pixels (a hairline's
                // arc); after, none (64 at most with the gate per pixel only).
                assert!(
                    lines <= 100,
                    "{yaw}° {method} {e}: {lines} pixels of lines on the forehead"
                );
                // At most 1.53× the frontal face's error, 45° fusion fear.
                assert!(
                    error <= 1.7 * front_error,
                    "{yaw}° {method} {e}: error {error:.2} against {front_error:.2} frontal"
                );
            }
        }
    }
}

/// A user's own sample pair (frontal, another size) works on a face turned 45°.
#[test]
fn a_turned_face_takes_a_users_sample_pair() {
    let (photo, shape) = turned(45.0, None);
    let target = Target { id: None, image: photo, landmarks: shape };
    let other = generator::subject(generator::BUILTIN_SEED, generator::BUILTIN_SUBJECTS + 7);
    let e = Expression::Happy;
    let sample = facefuse::plan::Sample {
        id: "mine".into(),
        neutral: other.render(None, 320),
        neutral_landmarks: other.landmarks_at(None, 320),
        expression: other.render(Some((e, 1.0)), 320),
        expression_landmarks: other.landmarks_at(Some((e, 1.0)), 320),
    };
    let caches = planner::PlanCaches::default();
    let planner = planner::Planner::new(&MODEL, &DATASET, &caches);
    let choice = planner::SampleChoice::Given(std::sync::Arc::new(sample));
    for method in [Method::Fusion, Method::Eri] {
        let (plan, info) = planner.plan(&target, &PlanOptions::new(method, e), &choice).unwrap();
        assert_eq!(info.extent, 1.0, "{method}: {:?}", info.warnings);
        assert!(changed(&target.image, &cpu::render(&plan, 1.0).unwrap()).len() > 2000, "{method}");
    }
}

/// Beyond 50° the face is refused in degrees, from its landmarks, before any plan work: even a
/// sample that does not exist is not looked up.
#[test]
fn a_face_turned_too_far_is_refused_by_its_turn() {
    for yaw in [62.0f32, -62.0] {
        let (photo, shape) = turned(yaw, None);
        let target = Target { id: None, image: photo, landmarks: shape };
        let caches = planner::PlanCaches::default();
        let planner = planner::Planner::new(&MODEL, &DATASET, &caches);
        let nobody = planner::SampleChoice::Subject("nobody".into());
        for method in Method::PHOTO_AT_ZERO {
            let options = PlanOptions::new(method, Expression::Happy);
            let err = planner.plan(&target, &options, &nobody).unwrap_err().to_string();
            let side = if yaw > 0.0 { "right" } else { "left" };
            assert!(
                err.starts_with("the face is turned about 6")
                    && err.contains(&format!("to the image's {side}"))
                    && err.contains("faces turned up to about 50°")
                    && !err.contains("triangle")
                    && !err.contains("nobody"),
                "{yaw}° {method}: {err}"
            );
        }
    }
}
