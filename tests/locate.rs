//! Finding landmarks (detection, placement, ASM search) on faces the model never saw: built-in
//! faces posed at several scales, places and rolls, and the real fixture photo. Accuracy is NME,
//! the 300-W normalization (mean point error over the outer eye-corner distance).

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests unwrap: a failure is the report

#[path = "support/faces.rs"]
mod faces;

use std::path::Path;
use std::sync::OnceLock;

use facefuse::landmarks::ibug68::nme;
use facefuse::landmarks::{Shape, pts::Origin};
use facefuse::locate::{self, Finder, LocateError};
use facefuse::model::Model;
use image::RgbaImage;

/// The built-in model with its profiles (the ones kept in the repository).
fn model() -> &'static Model {
    static MODEL: OnceLock<Model> = OnceLock::new();
    MODEL.get_or_init(|| locate::builtin().unwrap())
}

/// The profiles kept in src/search/builtin_profiles.json are what learning them from the
/// built-in faces gives (to float precision); `UPDATE_SNAPSHOTS=1` rewrites the file after a
/// change to the faces, the search or the shape model.
#[test]
fn the_embedded_profiles_are_the_built_in_faces_own() {
    let started = std::time::Instant::now();
    let learnt = locate::learn_builtin(&|_, _| {}).unwrap();
    eprintln!("profiles learnt in {:.1} s", started.elapsed().as_secs_f64());
    let learnt = learnt.search_model().unwrap();
    if std::env::var("UPDATE_SNAPSHOTS").is_ok_and(|v| v == "1") {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("src/search/builtin_profiles.json");
        std::fs::write(&path, serde_json::to_string(learnt).unwrap()).unwrap();
        eprintln!("wrote {}; build again to embed it", path.display());
        return;
    }
    let kept = model().search_model().unwrap();
    assert_eq!(kept.profile_len, learnt.profile_len);
    let close = |a: f32, b: f32| (a - b).abs() <= 1e-5 * (1.0 + a.abs().max(b.abs()));
    let p = (kept.placement, learnt.placement);
    assert!(close(p.0.scale, p.1.scale), "{p:?}");
    assert!(close(p.0.offset[0], p.1.offset[0]) && close(p.0.offset[1], p.1.offset[1]), "{p:?}");
    assert_eq!(kept.levels.len(), learnt.levels.len());
    for (level, (k, l)) in kept.levels.iter().zip(&learnt.levels).enumerate() {
        assert_eq!(k.len(), l.len());
        for (point, (k, l)) in k.iter().zip(l).enumerate() {
            let same = |a: &[f32], b: &[f32]| {
                a.len() == b.len() && a.iter().zip(b).all(|(a, b)| close(*a, *b))
            };
            assert!(
                same(&k.mean, &l.mean) && same(&k.inverse, &l.inverse),
                "level {level}, point {point}: the kept profile is not the learnt one; run the \
                 test with UPDATE_SNAPSHOTS=1"
            );
        }
    }
}

fn fixture() -> (RgbaImage, Shape) {
    faces::fixture("astronaut.png")
}

/// Held-out built-in faces (subjects 80 on, never trained on) at three scales, four places and
/// three rolls on an 800×600 canvas.
#[test]
fn the_search_finds_held_out_built_in_faces() {
    let model = model();
    let mut errors = Vec::new();
    for k in 0..12 {
        let (image, truth) = faces::held_out(k, 0.0);
        let found =
            locate::locate(&image, Path::new("held-out.png"), model, None, Finder::Asm).unwrap();
        let e = nme(&found.found.shape, &truth).unwrap();
        let m = model.shape_model().mean_points();
        let mean =
            Shape::new(m.iter().map(|p| glam::Vec2::new(p[0] as f32, p[1] as f32)).collect());
        let placed = model.search_model().unwrap().placement.place(&mean, &found.faces[0]);
        eprintln!(
            "held-out s{:03} (placed {:.3}): NME {e:.3} after {} steps, score {:.2}, yaw {:.0}°",
            80 + k,
            nme(&placed, &truth).unwrap(),
            found.found.steps,
            found.found.score,
            found.found.yaw.to_degrees()
        );
        errors.push(e);
    }
    // Measured: mean 3.3 %, each face 1.0–3.3 % but s082 (the placement alone: mean 11 %).
    // s082 (dark skin, 2.3× and rolled 0.2 rad) ends 19.1 % off (19.7 % before the starts that
    // fit the turn): the detector's upright box cuts its chin, and from no start of the search
    // (scaled, shifted, rolled) does the best-scoring result come nearer than 15 %; docs/landmarks.md
    // "Limits".
    assert_nme("held-out built-in faces", &errors, 0.05, 0.25);
}

/// The search's errors on `what`: a mean below `mean_below`, and at most one face at 8 % or
/// more, that one below `worst_below`.
fn assert_nme(what: &str, errors: &[f32], mean_below: f32, worst_below: f32) {
    let mean = errors.iter().sum::<f32>() / errors.len() as f32;
    eprintln!("search NME on {what}: mean {mean:.3}");
    assert!(mean < mean_below, "{what}: mean NME {mean:.3}: {errors:?}");
    let far: Vec<_> = errors.iter().filter(|&&e| e >= 0.08).collect();
    assert!(far.len() <= 1 && far.iter().all(|&&e| e < worst_below), "{what}: {errors:?}");
}

/// The constrained fit of the 68-point model's mean, turned on its own head cylinder and posed:
/// the fit with a free turn finds it; the frontal fit cannot reach it.
#[test]
fn the_shape_model_fits_a_turned_face_with_its_turn() {
    use facefuse::landmarks::turn::Cylinder;
    use facefuse::search::fit::{Turn, fit, fit_turned, shape_of};
    let pdm = model().shape_model();
    let mean = facefuse::shape::vector_to_shape(pdm.mean());
    let cylinder = Cylinder::of_frontal(&mean).unwrap().unwrap();
    let pose =
        facefuse::shape::Similarity { scale: 300.0, rotation: 0.1, translation: [400.0, 300.0] };
    let ones = vec![1.0; pdm.num_points()];
    for degrees in [25.0f32, -35.0] {
        let yaw = degrees.to_radians();
        let turned = pose.apply_shape(&mean.map(|p| cylinder.turn(p, yaw)));
        let fitted = fit_turned(pdm, &turned, &ones, Turn::Free(0.0)).unwrap();
        let worst = |s: &Shape| {
            s.points.iter().zip(&turned.points).map(|(a, b)| a.distance(*b)).fold(0.0, f32::max)
        };
        assert!((fitted.yaw - yaw).abs() < 0.02, "{degrees}°: fitted {}°", fitted.yaw.to_degrees());
        // Measured 0.001 px at 25°, 0.8 px at −35° (the far jaw near the outline, where
        // turning back is ill-conditioned), on faces 53–59 px between the eye corners.
        assert!(worst(&fitted.shape) < 1.5, "{degrees}°: {} px off", worst(&fitted.shape));
        // Frontally the model cannot reach it: 8.7 and 11.9 px off (measured).
        let frontal = fit(pdm, &turned, &ones).unwrap();
        assert_eq!(frontal.yaw, 0.0);
        assert!(
            worst(&frontal.shape) > 5.0,
            "{degrees}°: frontal {} px off",
            worst(&frontal.shape)
        );
        assert_eq!(shape_of(pdm, &fitted.params, &fitted.pose, fitted.yaw).unwrap(), fitted.shape);
    }
}

/// Held-out built-in faces turned on the generator's head cylinder by 15–35° either way.
#[test]
fn the_search_finds_turned_built_in_faces() {
    let model = model();
    let mut errors = Vec::new();
    let turns = [-35.0f32, -25.0, -15.0, 15.0, 25.0, 35.0, 30.0, -30.0];
    for (k, degrees) in turns.into_iter().enumerate() {
        let person = facefuse::generator::subject(facefuse::generator::BUILTIN_SEED, 80 + k);
        let pose = facefuse::generator::Pose {
            scale: [1.6, 2.0][k % 2],
            rotation: [0.0, 0.1, -0.1][k % 3],
            offset: glam::Vec2::new([0.0, -60.0, 80.0][k % 3], [0.0, 40.0][k % 2]),
            canvas: (800, 600),
            yaw: degrees.to_radians(),
        };
        let (image, truth) = person.render_posed(None, &pose);
        let found =
            locate::locate(&image, Path::new("turned.png"), model, None, Finder::Asm).unwrap();
        let e = nme(&found.found.shape, &truth).unwrap();
        eprintln!(
            "turned s{:03} {degrees}°: NME {e:.3}, yaw found {:.0}°, score {:.2}",
            80 + k,
            found.found.yaw.to_degrees(),
            found.found.score
        );
        errors.push(e);
    }
    // Measured: mean 5.3 %, 1.5–7.7 % but s085 at 35° (11 %: its found yaw 20°); with the
    // search frontal only (every start's turn held at 0) mean 6.5 %, and 2.4–12.0 %.
    assert_nme("turned built-in faces", &errors, 0.06, 0.15);
}

#[test]
fn the_search_finds_the_fixture_photo() {
    let (photo, truth) = fixture();
    let found =
        locate::locate(&photo, Path::new("astronaut.png"), model(), None, Finder::Asm).unwrap();
    let e = nme(&found.found.shape, &truth).unwrap();
    // Where the error is, per feature (mean point error over the eye-corner distance, and the
    // mean vertical offset: positive is too low).
    let iod = truth.points[36].distance(truth.points[45]);
    let features = [("jaw", 0..17), ("brows", 17..27), ("nose", 27..36), ("eyes", 36..48)];
    for (name, r) in features.into_iter().chain([("mouth", 48..68)]) {
        let n = r.len() as f32 * iod;
        let points = r.map(|i| (found.found.shape.points[i], truth.points[i]));
        let (err, dy) =
            points.fold((0.0, 0.0), |(e, d), (f, t)| (e + f.distance(t), d + f.y - t.y));
        eprintln!("  {name}: {:.3} (vertical {:+.3})", err / n, dy / n);
    }
    eprintln!(
        "astronaut: NME {e:.3} after {} steps, score {:.2}, yaw {:.0}°",
        found.found.steps,
        found.found.score,
        found.found.yaw.to_degrees()
    );
    // Measured: 6.6 % (the placement alone: 8.4 %); the bar for frontal photos is 8 %.
    assert!(e < 0.08, "NME {e:.3}");
}

#[test]
fn a_photo_without_a_face_is_refused() {
    let blank = RgbaImage::from_pixel(300, 200, image::Rgba([120, 130, 140, 255]));
    let e = locate::locate(&blank, Path::new("wall.png"), model(), None, Finder::Asm).unwrap_err();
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
    let found = locate::locate(&small, Path::new("small.png"), model(), None, Finder::Asm).unwrap();
    let e = nme(&found.found.shape, &truth).unwrap();
    eprintln!("96 px photo: box {:.0} px, NME {e:.3}", found.faces[0].width);
    assert!(e < 0.08, "NME {e:.3}");

    let (tiny, _) = shrink(84);
    let e = locate::locate(&tiny, Path::new("tiny.png"), model(), None, Finder::Asm).unwrap_err();
    assert_eq!(
        e.to_string(),
        "the face in tiny.png is 30 pixels wide; landmarks need a face at least 32 pixels wide \
         (a larger or closer photo)"
    );
}

fn facefuse(args: &[&std::ffi::OsStr]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_facefuse")).args(args).output().unwrap()
}

/// `facefuse landmarks PHOTO --json`: the landmarks beside the photo (1-based .pts) are the
/// report's, near the manual annotation; a second run refuses to replace them.
#[test]
fn the_command_writes_the_landmarks_beside_the_photo_and_reports_them() {
    let dir = tempfile::tempdir().unwrap();
    let photo = dir.path().join("astronaut.png");
    let fixtures = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/astronaut");
    std::fs::copy(fixtures.join("astronaut.png"), &photo).unwrap();
    let o = facefuse(&["landmarks".as_ref(), photo.as_os_str(), "--json".as_ref()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let report: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(report["faces"].as_array().unwrap().len(), 1, "{report}");
    assert_eq!(report["face"], 1);
    // The default finder: the face mesh, sure of the face, looking nearly straight on.
    assert_eq!(report["finder"], "mesh", "{report}");
    assert!(report["presence"].as_f64().unwrap() > 0.9, "{report}");
    assert!(report["pose_degrees"]["yaw"].as_f64().unwrap().abs() < 15.0, "{report}");
    assert!(report.get("steps").is_none(), "{report}");
    let written = dir.path().join("astronaut.pts");
    let shape = facefuse::landmarks::read(&written, Origin::OneBased).unwrap();
    let reported = report["landmarks"].as_array().unwrap();
    assert_eq!(reported.len(), 68);
    for (p, r) in shape.points.iter().zip(reported) {
        let r = glam::Vec2::new(r[0].as_f64().unwrap() as f32, r[1].as_f64().unwrap() as f32);
        assert!(p.distance(r) < 0.01, "{p} in the file, {r} in the report");
    }
    let (_, truth) = fixture();
    let e = nme(&shape, &truth).unwrap();
    assert!(e < 0.08, "NME {e:.3}");

    let before = std::fs::read(&written).unwrap();
    let again = facefuse(&["landmarks".as_ref(), photo.as_os_str()]);
    assert_eq!(again.status.code(), Some(1));
    assert_eq!(
        String::from_utf8_lossy(&again.stderr).trim(),
        format!("error: landmark file {} exists (pass --force to replace it)", written.display())
    );
    assert_eq!(std::fs::read(&written).unwrap(), before);
}

/// `facefuse export FLAG TARGET --expression happy --frames 2 --backend cpu --out OUT`.
fn export_happy(flag: &str, target: &Path, out: &Path) -> std::process::Output {
    let args: [&std::ffi::OsStr; 11] = [
        "export".as_ref(),
        flag.as_ref(),
        target.as_os_str(),
        "--expression".as_ref(),
        "happy".as_ref(),
        "--frames".as_ref(),
        "2".as_ref(),
        "--backend".as_ref(),
        "cpu".as_ref(),
        "--out".as_ref(),
        out.as_os_str(),
    ];
    facefuse(&args)
}

/// `facefuse export --target PHOTO` with no landmark file: found, said on stderr, and written
/// beside the frames as landmarks.pts.
#[test]
fn export_finds_the_landmarks_of_a_target_given_without_them() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let photo =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/astronaut/astronaut.png");
    let o = export_happy("--target", &photo, &out);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    assert!(
        stderr.contains(&format!("found {}'s landmarks: face 1 of 1", photo.display())),
        "{stderr}"
    );
    let shape = facefuse::landmarks::read(&out.join("landmarks.pts"), Origin::OneBased).unwrap();
    let (_, truth) = fixture();
    let e = nme(&shape, &truth).unwrap();
    assert!(e < 0.08, "NME {e:.3}");
    // The sequence's last frame is there, at the photo's size.
    let last = image::open(out.join("astronaut_happy_fusion_phi1.000.png")).unwrap();
    assert_eq!((last.width(), last.height()), (288, 288));
}

/// `export --targets DIR` where one photo has no landmark file: its landmarks are found and
/// written beside the outputs as NAME-landmarks.pts; the one with a file uses it.
#[test]
fn a_batch_finds_the_landmarks_of_photos_without_them() {
    let dir = tempfile::tempdir().unwrap();
    let batch = dir.path().join("batch");
    std::fs::create_dir(&batch).unwrap();
    let fixture_dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/astronaut");
    std::fs::copy(fixture_dir.join("astronaut.png"), batch.join("astronaut.png")).unwrap();
    let person = facefuse::generator::subject(7, 3);
    person.render(None, 200).save(batch.join("visitor.png")).unwrap();
    let pts = batch.join("visitor.pts");
    facefuse::landmarks::write(&pts, &person.landmarks_at(None, 200), Origin::OneBased).unwrap();
    let out = dir.path().join("out");
    let o = export_happy("--targets", &batch, &out);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    let found = batch.join("astronaut.png");
    assert!(stderr.contains(&format!("found {}'s landmarks", found.display())), "{stderr}");
    assert!(!stderr.contains("visitor.png's landmarks"), "{stderr}");
    let shape =
        facefuse::landmarks::read(&out.join("astronaut-landmarks.pts"), Origin::OneBased).unwrap();
    let e = nme(&shape, &fixture().1).unwrap();
    assert!(e < 0.08, "NME {e:.3}");
    assert!(!out.join("visitor-landmarks.pts").exists());
    for name in ["astronaut", "visitor"] {
        let last = out.join(format!("{name}_happy_fusion_phi1.000.png"));
        assert!(last.is_file(), "{} missing", last.display());
    }
}
