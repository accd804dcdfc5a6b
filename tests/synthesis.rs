//! The CPU synthesis path end to end on synthetic faces: the properties docs/design.md promises.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests unwrap: a failure is the report

use facefuse::dataset::Dataset;
use facefuse::expression::Expression;
use facefuse::landmarks::ibug68;
use facefuse::mesh::FaceMesh;
use facefuse::model::{Model, TrainOptions};
use facefuse::plan::mouth::MouthChoice;
use facefuse::plan::planner;
use facefuse::plan::{self, Method, PlanOptions, Sample, SynthesisPlan, Target};
use facefuse::render::cpu;
use facefuse::texture::color::decode;
use facefuse::{canonical, generator};
use glam::Vec2;
use image::RgbaImage;
use std::sync::LazyLock;

/// One 8-bit step: the CPU reference rounds once, so φ = 0 may differ from the input only by
/// the rounding of a bilinear sample that lands a hair off a texel centre.
const ONE_STEP: i32 = 1;
/// A mole "shows" when its centre is under 80 % of the surrounding skin's luminance (the
/// generator's moles are 0.3–0.6 of it, so this is far from both).
const MOLE_VISIBLE: f32 = 0.8;
/// How much the mole-to-skin ratio may drift through synthesis: the ratio image darkens skin and
/// mole alike, but the 1.5 px prefilter and the warp blur a 1–2 px mole by up to ~0.1.
const MOLE_CONTRAST_DRIFT: f32 = 0.15;
/// See `a_sample_at_half_light_halves_the_face`.
const TWO_STEPS: i32 = 2;

static DATASET: LazyLock<Dataset> = LazyLock::new(Dataset::builtin);
static MODEL: LazyLock<Model> =
    LazyLock::new(|| Model::train(&DATASET.training_subjects(), &TrainOptions::default()).unwrap());

/// A face outside the training set.
fn new_face(index: usize) -> (generator::Subject, Target) {
    let person = generator::subject(generator::BUILTIN_SEED, generator::BUILTIN_SUBJECTS + index);
    let target = Target {
        id: None,
        image: person.render(None, canonical::CANONICAL_SIZE),
        landmarks: person.landmarks_at(None, canonical::CANONICAL_SIZE),
    };
    (person, target)
}

fn plan_for(target: &Target, method: Method, e: Expression) -> SynthesisPlan {
    planner::build(&MODEL, &DATASET, target, &PlanOptions::new(method, e)).unwrap().0
}

fn max_diff(a: &RgbaImage, b: &RgbaImage) -> i32 {
    a.as_raw().iter().zip(b.as_raw()).map(|(&x, &y)| (x as i32 - y as i32).abs()).max().unwrap()
}

/// Whether pixel `p` lies inside the polygon `poly` (even-odd rule).
fn inside(poly: &[Vec2], p: Vec2) -> bool {
    let mut c = false;
    for i in 0..poly.len() {
        let (a, b) = (poly[i], poly[(i + 1) % poly.len()]);
        if (a.y > p.y) != (b.y > p.y) && p.x < a.x + (p.y - a.y) * (b.x - a.x) / (b.y - a.y) {
            c = !c;
        }
    }
    c
}

fn ring(plan: &SynthesisPlan) -> Vec<Vec2> {
    let start = plan.mesh.num_landmarks + facefuse::mesh::NUM_FOREHEAD;
    let end = plan.mesh.num_vertices() - facefuse::mesh::NUM_BORDER;
    plan.target_pos[start..end].to_vec()
}

#[test]
fn phi_zero_is_the_input_for_every_method() {
    let (_, target) = new_face(0);
    for method in Method::PHOTO_AT_ZERO {
        for e in [Expression::Happy, Expression::Surprise, Expression::Anger] {
            let out = cpu::render(&plan_for(&target, method, e), 0.0).unwrap();
            assert!(
                max_diff(&out, &target.image) <= ONE_STEP,
                "{method} {e}: {}",
                max_diff(&out, &target.image)
            );
        }
    }
}

#[test]
fn outside_the_ring_the_photo_is_untouched() {
    let (_, target) = new_face(1);
    let plan = plan_for(&target, Method::Fusion, Expression::Surprise);
    let out = cpu::render(&plan, 1.0).unwrap();
    let ring = ring(&plan);
    let mut outside = 0;
    for (x, y, px) in out.enumerate_pixels() {
        if !inside(&ring, Vec2::new(x as f32, y as f32)) {
            assert_eq!(px, target.image.get_pixel(x, y), "pixel ({x}, {y})");
            outside += 1;
        }
    }
    assert!(outside > 5000, "the ring should leave a margin: {outside} pixels outside");
    // And the face did change.
    assert!(max_diff(&out, &target.image) > 40);
}

fn sample_of(id: &str, e: Expression) -> Sample {
    let subject = DATASET.subject(id).unwrap();
    let face = &subject.expressions[&e];
    Sample {
        id: id.to_string(),
        neutral: subject.neutral.load_image().unwrap(),
        neutral_landmarks: subject.neutral.landmarks.clone(),
        expression: face.load_image().unwrap(),
        expression_landmarks: face.landmarks.clone(),
    }
}

#[test]
fn an_unchanged_sample_gives_the_pure_warp() {
    let (_, target) = new_face(2);
    let e = Expression::Happy;
    let mut sample = sample_of("s003", e);
    sample.expression = sample.neutral.clone();
    sample.expression_landmarks = sample.neutral_landmarks.clone();
    // The mouth as warp keeps it: the target's own (an unchanged sample's mouth is its closed lips).
    let options = PlanOptions { mouth: MouthChoice::Own, ..PlanOptions::new(Method::Fusion, e) };
    let (fusion, _) = plan::build_with_sample(Some(&MODEL), &target, &sample, &options).unwrap();
    let (warp, _) =
        plan::build_with_sample(Some(&MODEL), &target, &sample, &PlanOptions::new(Method::Warp, e))
            .unwrap();
    for phi in [0.5, 1.0] {
        let d = max_diff(&cpu::render(&fusion, phi).unwrap(), &cpu::render(&warp, phi).unwrap());
        assert!(d <= ONE_STEP, "φ = {phi}: {d}");
    }
}

#[test]
fn a_sample_at_half_light_halves_the_face() {
    let (_, target) = new_face(3);
    let e = Expression::Sadness;
    let mut sample = sample_of("s005", e);
    // A' = A at half the linear intensity, same geometry.
    let mut half = sample.neutral.clone();
    for p in half.pixels_mut() {
        for c in 0..3 {
            p[c] = facefuse::texture::color::encode(decode(p[c]) * 0.5);
        }
    }
    sample.expression = half;
    sample.expression_landmarks = sample.neutral_landmarks.clone();
    let mut options = PlanOptions::new(Method::Fusion, e);
    options.texture.epsilon = 1e-6; // so that R = a'/a
    options.sigma = 0.0; // no second rounding of A' through the prefilter
    let (mut fusion, _) =
        plan::build_with_sample(Some(&MODEL), &target, &sample, &options).unwrap();
    // The ratio's arithmetic alone: no skin gate (which leaves the nostrils' ratio at 1).
    fusion.texture.skin_luminance = 0.0;
    let (warp, _) =
        plan::build_with_sample(Some(&MODEL), &target, &sample, &PlanOptions::new(Method::Warp, e))
            .unwrap();
    // Inside the landmark hull the mask is 1 (all three vertices are landmarks).
    let jaw: Vec<Vec2> = fusion.pos1[ibug68::JAW].to_vec();
    for phi in [0.25f32, 0.5, 1.0] {
        let lips: Vec<Vec2> = fusion.positions(phi)[ibug68::OUTER_LIPS].to_vec();
        let got = cpu::render(&fusion, phi).unwrap();
        let warped = cpu::render(&warp, phi).unwrap();
        let (mut n, mut worst) = (0, 0i32);
        for (x, y, px) in got.enumerate_pixels() {
            let p = Vec2::new(x as f32, y as f32);
            // Interior of the face: below the brows, above the jaw line, outside the lips (the
            // mouth interior takes a mouth, not the ratio).
            if y < 120 || !inside(&jaw, p) || p.y > 190.0 || inside(&lips, p) {
                continue;
            }
            let w = warped.get_pixel(x, y);
            for c in 0..3 {
                let expected = facefuse::texture::color::encode(decode(w[c]) * (1.0 - 0.5 * phi));
                worst = worst.max((px[c] as i32 - expected as i32).abs());
            }
            n += 1;
        }
        assert!(n > 2000, "{n} pixels checked");
        // Two codes: A' is A halved and rounded to 8 bits (up to half a code of error in R,
        // several percent for the darkest skin), and the warped reference is rounded once more.
        assert!(worst <= TWO_STEPS, "φ = {phi}: worst difference {worst} codes");
    }
}

/// Mean linear luminance of the pixels within `r0..r1` of `c`.
fn ring_mean(img: &RgbaImage, c: Vec2, r0: f32, r1: f32) -> f32 {
    let (mut sum, mut n) = (0.0, 0);
    for y in (c.y - r1).floor() as i32..=(c.y + r1).ceil() as i32 {
        for x in (c.x - r1).floor() as i32..=(c.x + r1).ceil() as i32 {
            let d = Vec2::new(x as f32, y as f32).distance(c);
            if d >= r0
                && d <= r1
                && x >= 0
                && y >= 0
                && (x as u32) < img.width()
                && (y as u32) < img.height()
            {
                let p = img.get_pixel(x as u32, y as u32);
                sum += (decode(p[0]) + decode(p[1]) + decode(p[2])) / 3.0;
                n += 1;
            }
        }
    }
    sum / n.max(1) as f32
}

/// Where a point of the target's neutral face lands in S(1), through the mesh.
fn moved(plan: &SynthesisPlan, p: Vec2) -> Vec2 {
    for &t in &plan.mesh.triangles {
        let [a, b, c] = t.map(|i| plan.target_pos[i as usize]);
        let d = (b - a).perp_dot(c - a);
        let l1 = (p - a).perp_dot(c - a) / d;
        let l2 = (b - a).perp_dot(p - a) / d;
        if l1 >= 0.0 && l2 >= 0.0 && l1 + l2 <= 1.0 {
            let [a, b, c] = t.map(|i| plan.pos1[i as usize]);
            return a * (1.0 - l1 - l2) + b * l1 + c * l2;
        }
    }
    p
}

#[test]
fn the_targets_moles_survive_fusion_and_eri() {
    // Look for a new face that has a mole on the skin.
    let (person, target) = (0..10)
        .map(new_face)
        .find(|(p, _)| p.marks(None).iter().any(|m| m.kind == generator::MarkKind::Mole))
        .expect("a face with a mole");
    let mole =
        person.marks(None).into_iter().find(|m| m.kind == generator::MarkKind::Mole).unwrap();
    let before = ring_mean(&target.image, mole.centre, 0.0, mole.radius * 0.5)
        / ring_mean(&target.image, mole.centre, mole.radius * 2.0, mole.radius * 3.0);
    assert!(before < MOLE_VISIBLE, "the mole is visible in the input: contrast {before}");
    for method in [Method::Fusion, Method::Eri] {
        let plan = plan_for(&target, method, Expression::Happy);
        let out = cpu::render(&plan, 1.0).unwrap();
        let c = moved(&plan, mole.centre);
        let after = ring_mean(&out, c, 0.0, mole.radius * 0.5)
            / ring_mean(&out, c, mole.radius * 2.0, mole.radius * 3.0);
        assert!(
            after < MOLE_VISIBLE && (after - before).abs() < MOLE_CONTRAST_DRIFT,
            "{method}: contrast {before} → {after}"
        );
    }
}

#[test]
fn dark_sample_regions_do_not_blotch() {
    let (_, target) = new_face(4);
    let e = Expression::Anger;
    let mut sample = sample_of("s007", e);
    // A nearly black patch in A, blacker in A': (a' + ε)/(a + ε) must stay near 1.
    let (w, h) = sample.neutral.dimensions();
    for y in 140..170 {
        for x in 100..156 {
            sample.neutral.put_pixel(x.min(w - 1), y.min(h - 1), image::Rgba([6, 6, 6, 255]));
            sample.expression.put_pixel(x.min(w - 1), y.min(h - 1), image::Rgba([1, 1, 1, 255]));
        }
    }
    let mut options = PlanOptions::new(Method::Fusion, e);
    options.sigma = 0.0;
    let (with_eps, _) = plan::build_with_sample(Some(&MODEL), &target, &sample, &options).unwrap();
    options.texture.epsilon = 1e-6;
    let (mut no_eps, _) =
        plan::build_with_sample(Some(&MODEL), &target, &sample, &options).unwrap();
    // Without the skin gate either (which would see the patch as not skin, had it not covered
    // most of the cheeks and nose that the gate measures skin on).
    no_eps.texture.skin_luminance = 0.0;
    let (good, bad) = (cpu::render(&with_eps, 1.0).unwrap(), cpu::render(&no_eps, 1.0).unwrap());
    let (_, warp_plan) = (
        0,
        plan::build_with_sample(Some(&MODEL), &target, &sample, &PlanOptions::new(Method::Warp, e))
            .unwrap()
            .0,
    );
    let warped = cpu::render(&warp_plan, 1.0).unwrap();
    // Sample the patch's centre as it maps into the output: the centre of the face, a little low.
    let centre = Vec2::new(128.0, 155.0);
    let lum = |img: &RgbaImage| ring_mean(img, centre, 0.0, 4.0);
    assert!(lum(&good) / lum(&warped) > 0.85, "with ε: {} vs {}", lum(&good), lum(&warped));
    assert!(
        lum(&bad) / lum(&warped) < 0.5,
        "without ε the patch should blotch: {} vs {}",
        lum(&bad),
        lum(&warped)
    );
}

#[test]
fn mesh_vertices_are_the_landmarks_and_respect_the_contours() {
    let (_, target) = new_face(5);
    let mesh = FaceMesh::build(&target.landmarks, 256, 256).unwrap();
    for (i, p) in target.landmarks.points.iter().enumerate() {
        // Inner-lip points may have been pulled apart by at most half the minimum gap.
        let tol = if (60..68).contains(&i) { facefuse::mesh::MIN_INNER_LIP_GAP } else { 0.0 };
        assert!(mesh.vertices[i].distance(*p) <= tol, "vertex {i}");
    }
    let edges: std::collections::HashSet<(u32, u32)> = mesh
        .triangles
        .iter()
        .flat_map(|t| [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])])
        .map(|(a, b)| (a.min(b), a.max(b)))
        .collect();
    for contour in ibug68::feature_contours() {
        let idx: Vec<u32> = contour.range.clone().map(|i| i as u32).collect();
        let mut pairs: Vec<(u32, u32)> = idx.windows(2).map(|w| (w[0], w[1])).collect();
        if contour.closed {
            pairs.push((idx[idx.len() - 1], idx[0]));
        }
        for (a, b) in pairs {
            assert!(
                edges.contains(&(a.min(b), a.max(b))),
                "{} edge {a}-{b} is not a mesh edge",
                contour.name
            );
        }
    }
    // Every triangle is positive on the target, and a swapped pair of landmarks folds the mesh.
    assert!(mesh.check(&mesh.vertices, "target").is_ok());
    let mut folded = mesh.vertices.clone();
    folded.swap(8, 57);
    let err = mesh.check(&folded, "test shape").unwrap_err().to_string();
    assert!(err.contains("folds over in the test shape"), "{err}");
}

#[test]
fn fusion_picks_samples_by_shape_eri_does_not() {
    let e = Expression::Happy;
    let mut fusion = std::collections::BTreeSet::new();
    let mut eri = std::collections::BTreeSet::new();
    for i in 0..6 {
        let (_, target) = new_face(i);
        let (_, info) =
            planner::build(&MODEL, &DATASET, &target, &PlanOptions::new(Method::Fusion, e))
                .unwrap();
        fusion.insert(info.sample.unwrap());
        let (_, info) =
            planner::build(&MODEL, &DATASET, &target, &PlanOptions::new(Method::Eri, e)).unwrap();
        eri.insert(info.sample.unwrap());
    }
    assert!(fusion.len() >= 4, "fusion samples: {fusion:?}");
    assert_eq!(eri.len(), 1, "eri samples: {eri:?}");
}

#[test]
fn a_training_subject_is_never_its_own_sample() {
    for id in ["s000", "s001", "s002"] {
        let s = DATASET.subject(id).unwrap();
        let target = Target {
            id: Some(id.into()),
            image: s.neutral.load_image().unwrap(),
            landmarks: s.neutral.landmarks.clone(),
        };
        for method in [Method::Fusion, Method::Eri] {
            let (_, info) = planner::build(
                &MODEL,
                &DATASET,
                &target,
                &PlanOptions::new(method, Expression::Fear),
            )
            .unwrap();
            assert_ne!(info.sample.as_deref(), Some(id));
        }
    }
}

/// A pressed mouth (anger, sadness) keeps its whole expression on frontal faces: where a lip
/// folds (the inner corner across the outer lip line), only the lips' motion is shortened.
#[test]
fn pressed_lips_do_not_cut_the_expression_short() {
    for index in 0..12 {
        let (_, target) = new_face(index);
        for e in [Expression::Anger, Expression::Sadness] {
            for method in [Method::Fusion, Method::Eri] {
                let (_, info) =
                    planner::build(&MODEL, &DATASET, &target, &PlanOptions::new(method, e))
                        .unwrap();
                assert_eq!(info.extent, 1.0, "face {index} {method} {e}: {:?}", info.warnings);
            }
        }
    }
}
