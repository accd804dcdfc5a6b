//! `facefuse eval` and the AAM baseline: metrics on known cases, fold hygiene, report contents,
//! and a small end-to-end run.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::collections::BTreeSet;

use facefuse::dataset::Dataset;
use facefuse::eval::{self, EvalOptions, METHODS, PHIS, Report, metrics};
use facefuse::expression::Expression;
use facefuse::landmarks::Shape;
use facefuse::model::{Model, TrainOptions};
use facefuse::plan::{self, Method, PlanOptions, Target};
use glam::Vec2;

/// Fixed seed of the small datasets (not the built-in one, so that these tests see other faces).
const SEED: u64 = 7;

fn small_options() -> EvalOptions {
    EvalOptions {
        folds: 2,
        ks: vec![1, 2],
        sigmas: vec![plan::DEFAULT_SIGMA, 3.0],
        diversity_targets: 3,
        ..EvalOptions::default()
    }
}

#[test]
fn an_image_against_itself_has_infinite_psnr_and_ssim_one() {
    let img = Dataset::synthetic(SEED, 1, 96, &[]).subjects[0].neutral.load_image().unwrap();
    assert_eq!(metrics::psnr(&img, &img, None), f64::INFINITY);
    assert_eq!(metrics::ssim(&img, &img, None), 1.0);
    let mut other = img.clone();
    other.get_pixel_mut(40, 40)[0] ^= 0x40;
    let p = metrics::psnr(&img, &other, None);
    assert!(p.is_finite() && p > 40.0, "one changed pixel: {p}");
    assert!(metrics::ssim(&img, &other, None) < 1.0);
}

#[test]
fn a_known_shift_gives_the_known_landmark_rmse() {
    let s = Dataset::synthetic(SEED, 1, 256, &[]).subjects[0].neutral.landmarks.clone();
    let shifted = s.map(|p| p + Vec2::new(1.5, -2.0));
    let rmse = metrics::landmark_rmse(&s, &shifted).unwrap();
    // ‖(1.5, −2)‖ = 2.5; f32 landmarks.
    assert!((rmse - 2.5).abs() < 1e-4, "{rmse}");
    assert!(metrics::landmark_rmse(&s, &Shape::new(vec![Vec2::ZERO])).is_none());
}

#[test]
fn folds_partition_the_subjects() {
    let ids: Vec<String> = (0..7).map(|i| format!("s{i}")).collect();
    let folds = eval::make_folds(&ids, 3).unwrap();
    let mut seen = BTreeSet::new();
    for f in &folds {
        for h in &f.held_out {
            assert!(!f.training.contains(h));
            assert!(seen.insert(h.clone()), "{h} held out twice");
        }
        assert_eq!(f.held_out.len() + f.training.len(), ids.len());
    }
    assert_eq!(seen.len(), ids.len());
    assert!(eval::make_folds(&ids, 1).is_err());
    assert!(eval::make_folds(&ids, 8).is_err());
}

#[test]
fn a_two_fold_run_measures_everything_and_never_uses_the_held_out_subject() {
    let dataset = Dataset::synthetic(SEED, 6, 128, &[]);
    let options = small_options();
    let (m, figures, folds) = eval::evaluate(&dataset, &options, &|_, _| {}).unwrap();
    // Fold hygiene: every chosen sample is a training subject of the target's fold.
    assert!(!m.samples.is_empty());
    for s in &m.samples {
        let fold = &folds[s.fold];
        assert!(fold.held_out.contains(&s.subject));
        for id in std::iter::once(&s.fusion).chain([&s.eri]).chain(&s.nearest) {
            assert_ne!(id, &s.subject);
            assert!(fold.training.contains(id), "{id} is not in fold {}'s training set", s.fold);
        }
    }
    // Every expression × method × φ, for every subject.
    for e in Expression::ALL {
        for method in METHODS {
            for phi in PHIS {
                let n = m
                    .texture
                    .iter()
                    .filter(|r| r.expression == e && r.method == method.name() && r.phi == phi)
                    .count();
                assert_eq!(n, 6, "{e} {method} φ = {phi}");
            }
        }
    }
    // Identity: ratio methods keep marks far better than the AAM, which cannot represent them.
    let retention = |name: &str| {
        let (o, t) = m.texture.iter().filter(|r| r.method == name && r.num_marks > 0).fold(
            (0.0, 0.0),
            |(o, t), r| {
                (
                    o + r.mark_contrast.unwrap() * r.num_marks as f64,
                    t + r.mark_contrast_truth.unwrap() * r.num_marks as f64,
                )
            },
        );
        o / t
    };
    assert!(retention("fusion") > 0.5, "fusion keeps {:.2}", retention("fusion"));
    assert!(retention("aam") < 0.5 * retention("fusion"), "aam keeps {:.2}", retention("aam"));
    assert!(!figures.fig3.is_empty() && !figures.fig4.is_empty() && figures.fig5.len() == 2);

    // The report folder: report.json has every expression × method × φ in its tables.
    let report = Report::new(&dataset, &options, folds, m, 0.0);
    let dir = tempfile::tempdir().unwrap();
    eval::write_report(&report, &figures, dir.path()).unwrap();
    for f in [
        "report.md",
        "report.json",
        "fig3.png",
        "fig4.png",
        "fig5_happy.png",
        "psnr.svg",
        "shape.svg",
    ] {
        assert!(dir.path().join(f).is_file(), "{f} missing");
    }
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("report.json")).unwrap()).unwrap();
    let rows = json["texture"].as_array().unwrap();
    for e in Expression::ALL {
        for method in METHODS {
            for phi in PHIS {
                assert!(
                    rows.iter().any(|r| r["expression"] == e.name()
                        && r["method"] == method.name()
                        && (r["phi"].as_f64().unwrap() - phi as f64).abs() < 1e-6
                        && r["ssim"].as_f64().is_some()),
                    "report.json lacks {e} {method} {phi}"
                );
            }
        }
    }
    assert_eq!(json["format"], "facefuse-eval");
    assert!(json["diversity"].as_array().unwrap().iter().any(|d| d["method"] == "truth"));
}

#[test]
fn a_dataset_without_generator_truth_skips_what_it_cannot_measure() {
    let synthetic = Dataset::synthetic(SEED, 6, 96, &[]);
    let dir = tempfile::tempdir().unwrap();
    synthetic.write(dir.path(), &|| {}).unwrap();
    let dataset = Dataset::load(dir.path()).unwrap();
    assert!(dataset.subjects.iter().all(|s| s.synthetic.is_none()));
    let (m, _, _) = eval::evaluate(&dataset, &small_options(), &|_, _| {}).unwrap();
    // Only φ = 1 has ground truth on disk; marks are unknown.
    assert!(m.texture.iter().all(|r| r.phi == 1.0 && r.mark_contrast.is_none()));
    assert!(!m.texture.is_empty());
    assert!(m.notes.iter().any(|n| n.contains("identity")), "{:?}", m.notes);
    assert!(m.notes.iter().any(|n| n.contains("φ = 0.2")), "{:?}", m.notes);
}

#[test]
fn the_aam_plan_interpolates_its_texture_and_keeps_the_photo_outside_the_face() {
    let dataset = Dataset::synthetic(SEED, 5, 128, &[]);
    let training: Vec<_> = dataset.training_subjects().into_iter().skip(1).collect();
    let model = Model::train(&training, &TrainOptions::default()).unwrap();
    let s = &dataset.subjects[0];
    let photo = s.neutral.load_image().unwrap();
    let target = Target {
        id: Some(s.id.clone()),
        image: photo.clone(),
        landmarks: s.neutral.landmarks.clone(),
    };
    let (p, info) =
        plan::build(&model, &dataset, &target, &PlanOptions::new(Method::Aam, Expression::Happy))
            .unwrap();
    assert_eq!(info.method, Method::Aam);
    let f0 = facefuse::texture::cpu::render(&p, 0.0);
    let f5 = facefuse::texture::cpu::render(&p, 0.5);
    let f1 = facefuse::texture::cpu::render(&p, 1.0);
    // Outside the ring the output is the photo.
    assert_eq!(f1.get_pixel(0, 0), photo.get_pixel(0, 0));
    // The face is the model's, not the photo's, even at φ = 0.
    assert!(metrics::psnr(&f0, &photo, None) < 40.0);
    // φ = 0.5 lies between φ = 0 and φ = 1 (the texture and the shape interpolate).
    let d = |a: &image::RgbaImage, b: &image::RgbaImage| 1.0 / metrics::psnr(a, b, None);
    assert!(d(&f0, &f5) < d(&f0, &f1) && d(&f5, &f1) < d(&f0, &f1));
}

#[test]
fn the_command_refuses_a_non_empty_folder_and_too_few_subjects() {
    let exe = env!("CARGO_BIN_EXE_facefuse");
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("x"), b"x").unwrap();
    let out = std::process::Command::new(exe)
        .args(["eval", "--subjects", "4", "--out"])
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--force"));
    let target = dir.path().join("report");
    let out = std::process::Command::new(exe)
        .args(["eval", "--subjects", "4", "--folds", "5", "--size", "64", "--out"])
        .arg(&target)
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("cannot make 5 folds of 4 subjects"));
    assert!(!target.exists(), "a failed run leaves nothing behind");
}
