//! The picture of turned faces in docs/photos.md: an unseen built-in face turned 45° and −45°
//! (and rolled), then happy, surprise and anger with fusion and surprise with eri, at φ = 1.
//!
//! `cargo run --release --example turned_faces -- OUT.png`

#![allow(clippy::unwrap_used, clippy::expect_used)] // a script: a failure is the report

use std::path::PathBuf;

use facefuse::dataset::Dataset;
use facefuse::expression::Expression;
use facefuse::generator::{self, Pose};
use facefuse::model::{Model, TrainOptions};
use facefuse::plan::planner;
use facefuse::plan::{Method, PlanOptions, Target};
use facefuse::render::cpu;
use glam::Vec2;
use image::RgbaImage;

fn main() {
    let Some(out) = std::env::args().nth(1).map(PathBuf::from) else {
        eprintln!("usage: turned_faces OUT.png");
        std::process::exit(2);
    };
    let dataset = Dataset::builtin();
    let model = Model::train(&dataset.training_subjects(), &TrainOptions::default()).unwrap();
    let person = generator::subject(generator::BUILTIN_SEED, generator::BUILTIN_SUBJECTS + 3);
    // The face on a 400² canvas, turned by `yaw` degrees on the generator's head cylinder and
    // rolled by 0.25 rad.
    let turned = |yaw: f32| {
        let pose = Pose {
            rotation: 0.25,
            scale: 1.4,
            offset: Vec2::new(6.0, -4.0),
            canvas: (400, 400),
            yaw: yaw.to_radians(),
        };
        person.render_posed(None, &pose)
    };
    let build = |target: &Target, method: Method, e: Expression| {
        planner::build(&model, &dataset, target, &PlanOptions::new(method, e)).unwrap()
    };
    let (side, crop) = (400u32, (40u32, 20u32, 320u32, 330u32));
    let row = |yaw: f32| {
        let (photo, shape) = turned(yaw);
        let target = Target { id: None, image: photo.clone(), landmarks: shape };
        let mut frames = vec![photo];
        for (method, e) in [
            (Method::Fusion, Expression::Happy),
            (Method::Fusion, Expression::Surprise),
            (Method::Fusion, Expression::Anger),
            (Method::Eri, Expression::Surprise),
        ] {
            frames.push(cpu::render(&build(&target, method, e).0, 1.0).unwrap());
        }
        frames
    };
    let rows = [row(45.0), row(-45.0)];
    let (x0, y0, w, h) = crop;
    let mut sheet = RgbaImage::new(w * 5, h * 2);
    for (r, frames) in rows.iter().enumerate() {
        for (c, f) in frames.iter().enumerate() {
            assert_eq!(f.dimensions(), (side, side));
            let tile = image::imageops::crop_imm(f, x0, y0, w, h).to_image();
            image::imageops::replace(
                &mut sheet,
                &tile,
                (c as u32 * w) as i64,
                (r as u32 * h) as i64,
            );
        }
    }
    sheet.save(&out).unwrap();
    println!("wrote {}", out.display());
}
