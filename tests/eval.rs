//! `facefuse eval` and the AAM baseline: metrics on known cases, fold hygiene, report contents,
//! and a small end-to-end run.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::collections::BTreeSet;

use facefuse::dataset::Dataset;
use facefuse::eval::{self, EvalOptions, METHODS, PHIS, Report, metrics};
use facefuse::expression::Expression;
use facefuse::landmarks::Shape;
use facefuse::model::{Model, TrainOptions};
use facefuse::plan::planner;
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
    // Every figure says what its rows and columns are, one label each.
    let fig5: Vec<_> = figures.fig5.iter().map(|(_, rows)| rows).collect();
    for (rows, labels) in
        [(&figures.fig3, &figures.fig3_labels), (&figures.fig4, &figures.fig4_labels)]
            .into_iter()
            .chain(fig5.into_iter().zip(&figures.fig5_labels))
    {
        assert_eq!(labels.rows.len(), rows.len(), "{labels:?}");
        assert!(rows.iter().all(|r| r.len() == labels.columns.len()), "{labels:?}");
        assert!(!labels.corner.is_empty());
    }
    assert_eq!(figures.fig3_labels.rows[0], "ground truth");
    assert_eq!(figures.fig3_labels.columns[0], "neutral");
    assert_eq!(figures.fig4_labels.rows, ["s000", "s001", "s002", "s003"]);
    assert_eq!(figures.fig5_labels[0].columns[1], "φ = 0.2");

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
    let (p, info) = planner::build(
        &model,
        &dataset,
        &target,
        &PlanOptions::new(Method::Aam, Expression::Happy),
    )
    .unwrap();
    assert_eq!(info.method, Method::Aam);
    let f0 = facefuse::render::cpu::render(&p, 0.0).unwrap();
    let f5 = facefuse::render::cpu::render(&p, 0.5).unwrap();
    let f1 = facefuse::render::cpu::render(&p, 1.0).unwrap();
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

/// A w×h region: the rectangle of columns `xs` and rows `ys`.
fn rect_region(w: u32, h: u32, xs: std::ops::Range<u32>, ys: std::ops::Range<u32>) -> Vec<bool> {
    (0..w * h).map(|i| xs.contains(&(i % w)) && ys.contains(&(i / w))).collect()
}

#[test]
fn the_face_region_measures_read_the_region_and_the_ssim_window_only() {
    let d = Dataset::synthetic(SEED, 2, 96, &[]);
    let (a, b) =
        (d.subjects[0].neutral.load_image().unwrap(), d.subjects[1].neutral.load_image().unwrap());
    let region = rect_region(96, 96, 20..50, 30..60);
    // The box SSIM reads: the region's bounding box grown by the 11×11 window's radius (5).
    assert_eq!(metrics::ssim_box(&region, 96, 96), Some((15, 25, 40, 40)));
    assert_eq!(metrics::ssim_box(&rect_region(96, 96, 0..3, 90..96), 96, 96), Some((0, 85, 8, 11)));
    assert_eq!(metrics::ssim_box(&vec![false; 96 * 96], 96, 96), None);
    // One reference scores many images with the bits of `ssim` itself.
    let s = metrics::ssim(&a, &b, Some(&region));
    let reference = metrics::SsimReference::new(&b, Some(&region));
    assert_eq!(reference.score(&a).to_bits(), s.to_bits());
    assert_eq!(reference.bounds(), (15, 25, 40, 40));
    assert!(s > 0.0 && s < 0.99, "two different faces: {s}");
    // A pixel outside the box changes neither measure; one in the window's margin changes SSIM
    // but not PSNR (it is outside the region); one in the region changes both.
    let p = metrics::psnr(&a, &b, Some(&region));
    let poke = |x: u32, y: u32| {
        let mut c = a.clone();
        c.get_pixel_mut(x, y).0 = [255 - c.get_pixel(x, y)[0], 0, 255, 255];
        (metrics::psnr(&c, &b, Some(&region)), reference.score(&c))
    };
    assert_eq!(poke(14, 40), (p, s));
    assert_eq!(poke(60, 80), (p, s));
    let (p_margin, s_margin) = poke(17, 40);
    assert_eq!(p_margin, p);
    assert_ne!(s_margin, s);
    let (p_inside, s_inside) = poke(30, 40);
    assert!(p_inside != p && s_inside != s);
    // A known error in the region, whatever lies outside it: R off by 10 codes gives
    // MSE = 100 / 3 over the three channels.
    let flat = image::RgbaImage::from_pixel(96, 96, image::Rgba([100, 100, 100, 255]));
    let mut off = image::RgbaImage::from_pixel(96, 96, image::Rgba([0, 255, 0, 255]));
    for (i, inside) in region.iter().enumerate() {
        if *inside {
            off.get_pixel_mut(i as u32 % 96, i as u32 / 96).0 = [110, 100, 100, 255];
        }
    }
    let expected = 10.0 * (255.0f64 * 255.0 * 3.0 / 100.0).log10();
    assert!((metrics::psnr(&off, &flat, Some(&region)) - expected).abs() < 1e-9);
}

#[test]
fn the_measures_do_not_depend_on_clipping_or_threads() {
    let dataset = Dataset::synthetic(SEED, 6, 128, &[]);
    let options = EvalOptions { diversity_targets: 1, ..small_options() };
    let clipped = eval::evaluate(&dataset, &options, &|_, _| {}).unwrap().0;
    let whole_options = EvalOptions { whole_frames: true, ..options.clone() };
    let whole = eval::evaluate(&dataset, &whole_options, &|_, _| {}).unwrap().0;
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    let one_thread = pool.install(|| eval::evaluate(&dataset, &options, &|_, _| {}).unwrap().0);
    assert!(!clipped.texture.is_empty());
    // Bit for bit: rendering only the pixels the measures read changes no measure, and the
    // blurred samples shared between targets do not depend on which target came first.
    for other in [&whole, &one_thread] {
        assert_eq!(clipped.texture, other.texture);
        assert_eq!(clipped.shape, other.shape);
        assert_eq!(clipped.diversity, other.diversity);
    }
}

#[test]
fn an_appearance_model_trained_once_gives_the_plans_of_the_per_call_path() {
    let dataset = Dataset::synthetic(SEED, 5, 128, &[]);
    let training: Vec<_> = dataset.training_subjects().into_iter().skip(1).collect();
    let model = Model::train(&training, &TrainOptions::default()).unwrap();
    // Trained once on the model's subjects, as `facefuse eval` does per fold.
    let images: Vec<_> = dataset.subjects[1..]
        .iter()
        .map(|s| {
            let expressions: Vec<_> =
                s.expressions.iter().map(|(e, f)| (*e, f.load_image().unwrap())).collect();
            (s, s.neutral.load_image().unwrap(), expressions)
        })
        .collect();
    let subjects: Vec<facefuse::aam::TrainingSubject<'_>> = images
        .iter()
        .map(|(s, neutral, expressions)| facefuse::aam::TrainingSubject {
            id: &s.id,
            neutral: facefuse::aam::TrainingFace {
                image: neutral,
                landmarks: &s.neutral.landmarks,
            },
            expressions: expressions
                .iter()
                .map(|(e, img)| {
                    (
                        *e,
                        facefuse::aam::TrainingFace {
                            image: img,
                            landmarks: &s.expressions[e].landmarks,
                        },
                    )
                })
                .collect(),
        })
        .collect();
    let aam = facefuse::aam::AppearanceModel::train(
        &model,
        &subjects,
        &facefuse::aam::AamOptions::default(),
    )
    .unwrap();
    let s = &dataset.subjects[0];
    let target = Target {
        id: Some(s.id.clone()),
        image: s.neutral.load_image().unwrap(),
        landmarks: s.neutral.landmarks.clone(),
    };
    for e in [Expression::Happy, Expression::Surprise] {
        let options = PlanOptions::new(Method::Aam, e);
        let caches = planner::PlanCaches::default();
        let given = planner::Planner::new(&model, &dataset, &caches).with_appearance_model(&aam);
        let auto = planner::SampleChoice::Auto;
        let (once, _) = given.plan(&target, &options, &auto).unwrap();
        let (per_call, _) = planner::build(&model, &dataset, &target, &options).unwrap();
        assert!(once.target == per_call.target, "{e}: B differs");
        assert!(once.sample_neutral == per_call.sample_neutral, "{e}: A differs");
        assert!(once.sample_expression == per_call.sample_expression, "{e}: A' differs");
        assert_eq!(once.pos0, per_call.pos0);
        assert_eq!(once.pos1, per_call.pos1);
        assert_eq!(once.mesh.triangles, per_call.mesh.triangles);
        assert!(
            facefuse::render::cpu::render(&once, 0.7).unwrap()
                == facefuse::render::cpu::render(&per_call, 0.7).unwrap()
        );
    }
}

/// `facefuse eval` renders with the CPU reference, the product on the GPU: their frames' PSNR
/// against the truth in the face's box may differ by this much, dB. Measured on lavapipe (Mesa
/// llvmpipe), fusion and aam, six expressions, φ = 0.4 and 1: at most 0.048 dB; three times that
/// leaves room for a GPU whose filtering keeps fewer sub-texel bits.
const GPU_PSNR_DB: f64 = 0.15;
/// The same for SSIM: at most 0.0009 on lavapipe.
const GPU_SSIM: f64 = 0.003;

#[test]
fn gpu_frames_give_the_measures_of_the_cpu_reference() {
    let Some(ctx) = facefuse::render::context_for_tests() else { return };
    let dataset = Dataset::synthetic(SEED, 6, 128, &[]);
    let training: Vec<_> = dataset.training_subjects().into_iter().skip(1).collect();
    let model = Model::train(&training, &TrainOptions::default()).unwrap();
    let s = &dataset.subjects[0];
    let target = Target {
        id: Some(s.id.clone()),
        image: s.neutral.load_image().unwrap(),
        landmarks: s.neutral.landmarks.clone(),
    };
    let (mut worst_psnr, mut worst_ssim) = (0.0f64, 0.0f64);
    for e in Expression::ALL {
        for method in [Method::Fusion, Method::Aam] {
            let (plan, _) =
                planner::build(&model, &dataset, &target, &PlanOptions::new(method, e)).unwrap();
            let face = &s.expressions[&e];
            let truth = face.load_image().unwrap();
            // The face's bounding box as the region.
            let (lo, hi) = face
                .landmarks
                .points
                .iter()
                .fold((Vec2::splat(f32::MAX), Vec2::splat(f32::MIN)), |(lo, hi), p| {
                    (lo.min(*p), hi.max(*p))
                });
            let region = rect_region(
                128,
                128,
                lo.x.ceil() as u32..hi.x.floor() as u32,
                lo.y.ceil() as u32..hi.y.floor() as u32,
            );
            let mut gpu = facefuse::render::OffscreenRenderer::new(&ctx, &plan).unwrap();
            for phi in [0.4, 1.0] {
                let g = gpu.render(phi).unwrap();
                let c = facefuse::render::cpu::render(&plan, phi).unwrap();
                let dp = (metrics::psnr(&g, &truth, Some(&region))
                    - metrics::psnr(&c, &truth, Some(&region)))
                .abs();
                let ds = (metrics::ssim(&g, &truth, Some(&region))
                    - metrics::ssim(&c, &truth, Some(&region)))
                .abs();
                (worst_psnr, worst_ssim) = (worst_psnr.max(dp), worst_ssim.max(ds));
            }
        }
    }
    eprintln!("GPU against CPU: PSNR within {worst_psnr:.4} dB, SSIM within {worst_ssim:.6}");
    assert!(worst_psnr <= GPU_PSNR_DB, "PSNR differs by {worst_psnr} dB");
    assert!(worst_ssim <= GPU_SSIM, "SSIM differs by {worst_ssim}");
}
