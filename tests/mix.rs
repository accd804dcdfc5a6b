//! The baked ratio and mixed expressions (docs/design.md "Rendering", "Mixed expressions"):
//! frames read R′ baked into B's frame and stay within the GPU/CPU tolerance of the direct
//! synthesis (A and A′ read per pixel); a mix adds its parts' shapes and multiplies their
//! ratios; a mix of one part is that part's synthesis, and a mix at 0 is the photo.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests unwrap: a failure is the report

use std::path::Path;
use std::sync::LazyLock;

use facefuse::dataset::Dataset;
use facefuse::expression::Expression;
use facefuse::landmarks::pts::Origin;
use facefuse::model::{Model, TrainOptions};
#[path = "support/plan.rs"]
mod test_plan;

use facefuse::plan::planner;
use facefuse::plan::{Method, Mix, PlanOptions, SynthesisPlan, Target};
use facefuse::render::cpu::{self, CpuFace};
use facefuse::render::{OffscreenRenderer, context_for_tests};
use facefuse::{canonical, generator};
use glam::Vec2;
use image::RgbaImage;
use test_plan::test_plan;

static DATASET: LazyLock<Dataset> = LazyLock::new(Dataset::builtin);
static MODEL: LazyLock<Model> =
    LazyLock::new(|| Model::train(&DATASET.training_subjects(), &TrainOptions::default()).unwrap());

/// The GPU/CPU tolerance of tests/gpu.rs: a mean of 0.5 codes per channel, and at most 0.1 % of
/// the pixels more than 2 codes off in a channel.
const MAX_MEAN_DIFF: f64 = 0.5;
const DIFF_CODES: u8 = 2;
const MAX_DIFF_FRACTION: f64 = 0.001;

/// Mean absolute difference per channel, and the share of pixels over [`DIFF_CODES`].
fn diff(a: &RgbaImage, b: &RgbaImage) -> (f64, f64, u8) {
    assert_eq!(a.dimensions(), b.dimensions());
    let (mut sum, mut over, mut max) = (0u64, 0usize, 0u8);
    for (pa, pb) in a.pixels().zip(b.pixels()) {
        let d = (0..4).map(|k| pa[k].abs_diff(pb[k])).max().unwrap_or(0);
        sum += (0..4).map(|k| u64::from(pa[k].abs_diff(pb[k]))).sum::<u64>();
        over += usize::from(d > DIFF_CODES);
        max = max.max(d);
    }
    let n = f64::from(a.width() * a.height());
    (sum as f64 / (4.0 * n), over as f64 / n, max)
}

fn within_tolerance(what: &str, got: &RgbaImage, want: &RgbaImage) {
    let (mean, over, max) = diff(got, want);
    eprintln!("{what}: mean {mean:.4} codes, {:.4} % over {DIFF_CODES}, max {max}", 100.0 * over);
    assert!(mean <= MAX_MEAN_DIFF, "{what}: mean {mean}");
    assert!(over <= MAX_DIFF_FRACTION, "{what}: {} % over {DIFF_CODES} codes", 100.0 * over);
}

fn builtin_face() -> Target {
    let person = generator::subject(generator::BUILTIN_SEED, generator::BUILTIN_SUBJECTS + 1);
    let size = canonical::CANONICAL_SIZE;
    Target {
        id: None,
        image: person.render(None, size),
        landmarks: person.landmarks_at(None, size),
    }
}

fn astronaut(file: &str) -> Target {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/astronaut");
    let (image, landmarks) =
        facefuse::face::read(&dir.join(file), &dir.join("astronaut.pts"), Origin::OneBased)
            .unwrap();
    Target { id: None, image, landmarks }
}

fn plan(target: &Target, method: Method, e: Expression) -> SynthesisPlan {
    planner::build(&MODEL, &DATASET, target, &PlanOptions::new(method, e)).unwrap().0
}

/// The bake moves no frame by more than the GPU/CPU tolerance from the synthesis that reads A and
/// A′ per pixel: on the synthetic test plan, a built-in face and the real photo in colour and
/// grey, for every method that has a ratio, at φ = 0.5 and 1.
#[test]
fn the_baked_ratio_stays_within_the_gpu_tolerance_of_the_direct_synthesis() {
    let test = test_plan(200, 150);
    for phi in [0.0, 0.5, 1.0] {
        within_tolerance(
            &format!("test plan φ = {phi}"),
            &cpu::render(&test, phi).unwrap(),
            &cpu::render_direct(&test, phi).unwrap(),
        );
    }
    let targets = [
        ("built-in", builtin_face()),
        ("astronaut", astronaut("astronaut.png")),
        ("astronaut grey", astronaut("astronaut_grey.png")),
    ];
    for (name, target) in &targets {
        for method in [Method::Fusion, Method::Eri, Method::Linear, Method::Aam] {
            for e in [Expression::Happy, Expression::Anger] {
                let plan = plan(target, method, e);
                for phi in [0.5, 1.0] {
                    let what = format!("{name} {method} {e} φ = {phi}");
                    within_tolerance(
                        &what,
                        &cpu::render(&plan, phi).unwrap(),
                        &cpu::render_direct(&plan, phi).unwrap(),
                    );
                }
            }
        }
    }
}

/// All intensities 0 is the photo, byte for byte; a mix of one part is that part's frame; a mix
/// of two differs from each part alone, and is each part where the other is 0.
#[test]
fn a_mix_is_the_photo_at_zero_and_each_part_alone() {
    let target = builtin_face();
    let parts = [
        plan(&target, Method::Fusion, Expression::Happy),
        plan(&target, Method::Fusion, Expression::Surprise),
    ];
    let mix = Mix::new(&parts).unwrap();
    let face = CpuFace::new(mix).unwrap();
    assert_eq!(face.render([0.0, 0.0]), target.image);
    let happy = cpu::render(&parts[0], 0.8).unwrap();
    let surprise = cpu::render(&parts[1], 0.6).unwrap();
    assert_eq!(face.render([0.8, 0.0]), happy);
    assert_eq!(face.render([0.0, 0.6]), surprise);
    let both = face.render([0.8, 0.6]);
    for (what, part) in [("happy", &happy), ("surprise", &surprise)] {
        let (mean, _, _) = diff(&both, part);
        eprintln!("mix against {what} alone: mean {mean:.3} codes");
        // Measured 1.1 (surprise) and 1.7 (happy) codes: the other part's brows or mouth
        // change several thousand pixels. 0.3 is under a fifth of either, over rounding noise.
        assert!(mean > 0.3, "the mix is {what} alone: mean {mean}");
    }
}

/// The GPU draws mixes as the CPU reference does, within the tolerance, and its one-part mix is
/// its frame of the plan.
#[test]
fn the_gpu_draws_mixes_as_the_cpu_does() {
    let Some(ctx) = context_for_tests() else { return };
    for target in [builtin_face(), astronaut("astronaut.png")] {
        let parts = [
            plan(&target, Method::Eri, Expression::Fear),
            plan(&target, Method::Eri, Expression::Surprise),
            plan(&target, Method::Eri, Expression::Sadness),
        ];
        let mix = Mix::new(&parts).unwrap();
        let mut gpu = OffscreenRenderer::new(&ctx, &mix).unwrap();
        let face = CpuFace::new(mix).unwrap();
        for weights in [[0.0, 0.0, 0.0], [0.5, 0.4, 0.0], [0.0, 0.3, 0.9], [1.0, 1.0, 0.2]] {
            let got = gpu.render(weights).unwrap();
            let want = face.render(weights);
            within_tolerance(&format!("mix {weights:?}"), &got, &want);
            if weights == [0.0; 3] {
                assert_eq!(got, target.image);
            }
        }
        let mut single = OffscreenRenderer::new(&ctx, &parts[1]).unwrap();
        assert_eq!(gpu.render([0.0, 0.7, 0.0]).unwrap(), single.render(0.7).unwrap());
    }
}

/// Two shapes that each keep the mesh unfolded can fold it together: the mix is scaled back, and
/// says by how much.
#[test]
fn a_mix_that_would_fold_is_scaled_back() {
    let target = builtin_face();
    let one = plan(&target, Method::Fusion, Expression::Surprise);
    // The same displacement three times over: at full intensities the jaw drops three times as
    // far, which folds the chin's triangles.
    let parts = [one.clone(), one.clone(), one.clone(), one];
    let mix = Mix::new(&parts).unwrap();
    let mut weights = [1.0; 4];
    let keep = mix.unfolded(&mut weights);
    assert!(keep < 1.0, "{keep}");
    assert!(weights.iter().all(|&w| (w - keep).abs() < 1e-6));
    let first = mix.first();
    first.mesh.check(&mix.positions(&weights), "mix").unwrap();
    let mut small = [0.2, 0.2, 0.0, 0.0];
    assert_eq!(mix.unfolded(&mut small), 1.0);
    assert_eq!(small, [0.2, 0.2, 0.0, 0.0]);
}

#[test]
fn a_mix_adds_the_parts_displacements() {
    let one = test_plan(40, 30);
    let mut two = one.clone();
    two.pos1.iter_mut().zip(&one.pos0).for_each(|(p, q)| *p = *q + Vec2::new(1.0, 0.0));
    let parts = [one.clone(), two];
    let mix = Mix::new(&parts).unwrap();
    let got = mix.positions(&[0.5, 0.25]);
    for (i, p) in got.iter().enumerate() {
        let want = one.pos0[i] + (one.pos1[i] - one.pos0[i]) * 0.5 + Vec2::new(0.25, 0.0);
        assert!(p.distance(want) < 1e-5, "{i}");
    }
    assert_eq!(Mix::one(&one).positions(&[0.3]), one.positions(0.3));
    assert_eq!(mix.dominant(&[0.2, 0.7]), 1);
    assert_eq!(mix.dominant(&[0.5, 0.5]), 0);
}

#[test]
fn plans_of_different_targets_or_bad_weights_are_refused() {
    let one = test_plan(40, 30);
    let mut other = one.clone();
    other.target.put_pixel(3, 3, image::Rgba([1, 2, 3, 4]));
    assert_eq!(
        Mix::new(&[one.clone(), other]).unwrap_err(),
        facefuse::plan::MixError::NotOneTarget(1)
    );
    assert_eq!(Mix::new(&[]).unwrap_err(), facefuse::plan::MixError::Empty);
    let many = vec![one.clone(); 8];
    assert_eq!(
        Mix::new(&many).unwrap_err().to_string(),
        "a mix takes at most 7 expressions, not 8"
    );
    let parts = [one.clone(), one];
    let mix = Mix::new(&parts).unwrap();
    assert!(mix.check_weights(&[0.0, 1.0]).is_ok());
    let err = mix.check_weights(&[0.5, 1.5]).unwrap_err().to_string();
    assert_eq!(
        err,
        "a mix of 2 expressions got the intensities [0.5, 1.5]; each is a number in [0, 1]"
    );
    assert!(mix.check_weights(&[0.5]).is_err());
}
