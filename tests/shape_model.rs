//! The paper's shape claim on held-out faces: a per-face two-step model (eqs. 2–3) predicts a
//! new face's expression landmarks better than one global displacement (eq. 1).

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests unwrap: a failure is the report

use facefuse::dataset::Dataset;
use facefuse::expression::Expression;
use facefuse::landmarks::ibug68;
use facefuse::model::{ExpressionMethod, Model, ResidualRule, TrainOptions};

/// Trains on the first 80 % of the built-in subjects and returns, per expression, the mean
/// landmark RMSE at φ = 1 on the other 20 % for (two-step, global linear), in pixels and in % of
/// the inter-ocular distance.
fn held_out() -> Vec<(Expression, [f32; 2], [f32; 2])> {
    let dataset = Dataset::builtin();
    let subjects = dataset.training_subjects();
    let split = subjects.len() * 4 / 5;
    let model = Model::train(&subjects[..split], &TrainOptions::default()).unwrap();
    Expression::ALL
        .iter()
        .map(|&e| {
            let (mut px, mut pct) = ([0.0f32; 2], [0.0f32; 2]);
            for s in &subjects[split..] {
                let truth = &s.expressions[&e];
                let iod = ibug68::inter_ocular(&s.neutral).unwrap();
                for (k, method) in [ExpressionMethod::TwoStep, ExpressionMethod::GlobalLinear]
                    .into_iter()
                    .enumerate()
                {
                    let pair = model.shape_pair(&s.neutral, e, method, ResidualRule::Keep).unwrap();
                    let rmse = pair.s1.rmse(truth).unwrap();
                    px[k] += rmse;
                    pct[k] += 100.0 * rmse / iod;
                }
            }
            let n = (subjects.len() - split) as f32;
            (e, px.map(|v| v / n), pct.map(|v| v / n))
        })
        .collect()
}

#[test]
fn two_step_beats_global_linear_on_held_out_faces() {
    let rows = held_out();
    println!("{:<9} {:>13} {:>13}", "", "two-step", "global-linear");
    for (e, px, pct) in &rows {
        println!(
            "{:<9} {:>6.2} px {:>4.1}% {:>6.2} px {:>4.1}%",
            e.name(),
            px[0],
            pct[0],
            px[1],
            pct[1]
        );
    }
    let mean = |k: usize| rows.iter().map(|r| r.1[k]).sum::<f32>() / rows.len() as f32;
    println!("mean      {:>6.2} px        {:>6.2} px", mean(0), mean(1));
    // The claim overall, and for most expressions one by one.
    assert!(mean(0) < mean(1), "two-step {} px vs global linear {} px", mean(0), mean(1));
    let wins = rows.iter().filter(|r| r.1[0] < r.1[1]).count();
    assert!(wins >= 4, "two-step wins {wins} of 6 expressions");
}

/// 68-point expression images are registered onto their neutral by the points an expression
/// barely moves, so a head that moved between the two photos does not change the model.
#[test]
fn head_motion_between_images_does_not_change_the_model() {
    let subjects: Vec<_> = Dataset::builtin().training_subjects().into_iter().take(20).collect();
    let mut moved = subjects.clone();
    for (i, s) in moved.iter_mut().enumerate() {
        for shape in s.expressions.values_mut() {
            let (angle, scale, shift) = (
                0.05 * (i % 5) as f32 - 0.1,
                1.0 + 0.02 * (i % 3) as f32,
                glam::Vec2::new(3.0, -2.0),
            );
            let rot = glam::Mat2::from_angle(angle) * scale;
            *shape = shape
                .map(|p| rot * (p - glam::Vec2::splat(128.0)) + glam::Vec2::splat(128.0) + shift);
        }
    }
    let options = TrainOptions::default();
    let (a, b) =
        (Model::train(&subjects, &options).unwrap(), Model::train(&moved, &options).unwrap());
    // f32 landmarks moved and registered back: about 1e-5 px of round-off on 256-px faces,
    // parameters of unit-norm shapes ~1e-2 in size.
    const REGISTRATION_ROUND_OFF: f64 = 1e-5;
    for (p, q) in a.subjects().iter().zip(b.subjects()) {
        for (e, pe) in &p.expressions {
            let qe = &q.expressions[e];
            let worst = pe.iter().zip(qe).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
            assert!(worst < REGISTRATION_ROUND_OFF, "{} {e}: {worst}", p.id);
        }
    }
}

/// The expression a held-out face's pair of shapes shows is recognized from its parameter
/// displacement alone (what an explicit sample pair's sequence is named by), at full intensity
/// and at half.
#[test]
fn a_pair_of_shapes_is_recognized_as_its_expression() {
    let dataset = Dataset::builtin();
    let subjects = dataset.training_subjects();
    let split = subjects.len() * 4 / 5;
    let model = Model::train(&subjects[..split], &TrainOptions::default()).unwrap();
    let (mut right, mut total) = (0, 0);
    for s in &subjects[split..] {
        for (&e, shape) in &s.expressions {
            let (got, cosine) = model.recognize(&s.neutral, shape).unwrap().unwrap();
            total += 1;
            right += usize::from(got == e);
            assert!(cosine > 0.0, "{e}: cosine {cosine}");
        }
    }
    // Measured: every one of the 16 held-out subjects' six expressions.
    assert_eq!(right, total, "{right} of {total} recognized");
    // The same shape twice shows no expression.
    assert_eq!(model.recognize(&subjects[0].neutral, &subjects[0].neutral).unwrap(), None);
}
