//! The per-frame time of the export's render and readback for a photo and its landmarks: the
//! plan of one expression built once (as `facefuse export` builds it), then 41 frames at φ from 0
//! to 1 rendered and read back, as the export renders them before PNG encoding. Prints the median
//! in milliseconds. `examples/python_speed.py` compares the Python package's frames with it.
//!
//! `cargo run --release --example frame_time -- IMAGE LANDMARKS.pts [EXPRESSION]`

#![allow(clippy::unwrap_used, clippy::expect_used)] // a measurement: a failure is the report

use std::path::PathBuf;

use facefuse::dataset::Dataset;
use facefuse::expression::Expression;
use facefuse::landmarks::{self, pts::Origin};
use facefuse::model::{Model, TrainOptions};
use facefuse::plan::planner::{PlanCaches, Planner, SampleChoice};
use facefuse::plan::{Method, PlanOptions, Target};
use facefuse::render::{GpuContext, OffscreenRenderer};

const FRAMES: usize = 41;

fn main() {
    let mut args = std::env::args().skip(1);
    let (Some(image), Some(points)) = (args.next(), args.next()) else {
        eprintln!("usage: frame_time IMAGE LANDMARKS.pts [EXPRESSION]");
        std::process::exit(2);
    };
    let expression: Expression = args.next().as_deref().unwrap_or("happy").parse().unwrap();
    let image = facefuse::io::read_image(&PathBuf::from(image)).unwrap();
    let landmarks = landmarks::read(&PathBuf::from(points), Origin::OneBased).unwrap();
    let dataset = Dataset::builtin();
    let model = Model::train(&dataset.training_subjects(), &TrainOptions::default()).unwrap();
    let caches = PlanCaches::default();
    let planner = Planner::new(&model, &dataset, &caches);
    let target = Target { id: None, image, landmarks };
    let options = PlanOptions::new(Method::Fusion, expression);
    let (plan, _) = planner.plan(&target, &options, &SampleChoice::Auto).unwrap();
    let ctx = GpuContext::new().unwrap();
    let mut renderer = OffscreenRenderer::new(&ctx, &plan).unwrap();
    renderer.render(0.5).unwrap(); // the first frame warms the pipeline
    let mut times: Vec<f64> = (0..FRAMES)
        .map(|i| {
            let t = std::time::Instant::now();
            std::hint::black_box(renderer.render(i as f32 / (FRAMES - 1) as f32).unwrap());
            t.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    times.sort_by(f64::total_cmp);
    println!("{:.4}", times[FRAMES / 2]);
}
