//! `facefuse bench --soak N`: N frames of the default face on the chosen backend, a new plan
//! (the next expression and method) every few hundred frames, as a long viewer or batch session
//! would draw them; the resident memory at the start and the end, and the frame times. The start
//! is after a warm-up that builds every plan of the cycle once, so that what fills caches by
//! design (the planner's blurred samples, aam's appearance model) is not counted as growth.

use std::time::Instant;

use anyhow::Result;
use facefuse::dataset::Dataset;
use facefuse::expression::Expression;
use facefuse::model::{Model, TrainOptions};
use facefuse::plan::planner::{PlanCaches, Planner, SampleChoice};
use facefuse::plan::{Method, PlanOptions, Target};
use facefuse::render::{FrameRenderer, GpuContext};
use facefuse::{canonical, generator};
use serde_json::json;

use crate::cli::BenchArgs;

/// The process's resident set size in bytes (Linux: `VmRSS` of /proc/self/status; `None`
/// elsewhere).
fn rss_bytes() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmRSS:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

fn mib(bytes: Option<u64>) -> Option<f64> {
    bytes.map(|b| b as f64 / (1024.0 * 1024.0))
}

/// The `q`-quantile of sorted `times` (nearest rank).
fn quantile(sorted: &[f64], q: f64) -> f64 {
    let k = ((sorted.len() as f64 * q).ceil() as usize).clamp(1, sorted.len().max(1));
    sorted.get(k - 1).copied().unwrap_or(f64::NAN)
}

/// The plan of the `k`-th switch: methods and the six expressions in turn (5 and 6 share no
/// factor, so 30 switches visit every pair).
fn choice(k: usize) -> (Method, Expression) {
    (Method::EVERY[k % Method::EVERY.len()], Expression::ALL[k % Expression::ALL.len()])
}

/// Runs the soak and prints its figures (a line each, or JSON).
pub fn run(args: &BenchArgs, frames: usize) -> Result<()> {
    let size = args.sizes.first().copied().unwrap_or(canonical::CANONICAL_SIZE);
    let switch = args.soak_switch.max(1);
    let dataset = Dataset::builtin();
    let model = Model::train(&dataset.training_subjects(), &TrainOptions::default())?;
    let gpu = GpuContext::for_backend(args.backend)?;
    let person = generator::subject(generator::BUILTIN_SEED, generator::BUILTIN_SUBJECTS);
    let target = Target {
        id: None,
        image: person.render(None, size),
        landmarks: person.landmarks_at(None, size),
    };
    // One planner for the session, as the viewer keeps one: its caches are part of what soaks.
    let caches = PlanCaches::default();
    let planner = Planner::new(&model, &dataset, &caches);
    let progress = indicatif::ProgressBar::new(frames as u64).with_style(
        indicatif::ProgressStyle::with_template("soak {bar:40} {pos}/{len} frames, {msg}")?,
    );

    // Warm-up: every plan of the cycle once (the planner's caches, the appearance model of aam,
    // the pipelines fill here); the soak's memory is measured from after it.
    let cycle = Method::EVERY.len() * Expression::ALL.len();
    let rss_cold = rss_bytes();
    for k in 0..cycle {
        let (method, expression) = choice(k);
        progress.set_message(format!("warm-up: {} {}", method.name(), expression.name()));
        let options = PlanOptions::new(method, expression);
        let (plan, _) = planner.plan(&target, &options, &SampleChoice::Auto)?;
        let mut renderer = FrameRenderer::with_fallback(gpu.as_ref(), &plan, args.backend, "s080")?;
        std::hint::black_box(renderer.render(0.5)?);
    }
    let rss_start = rss_bytes();
    let (mut times, mut switch_ms) = (Vec::with_capacity(frames), Vec::new());
    let mut rss_peak = 0;
    let mut done = 0;
    for k in 0.. {
        if done >= frames {
            break;
        }
        let (method, expression) = choice(k);
        progress.set_message(format!("{} {}", method.name(), expression.name()));
        let t = Instant::now();
        let options = PlanOptions::new(method, expression);
        let (plan, _) = planner.plan(&target, &options, &SampleChoice::Auto)?;
        let mut renderer = FrameRenderer::with_fallback(gpu.as_ref(), &plan, args.backend, "s080")?;
        switch_ms.push(t.elapsed().as_secs_f64() * 1e3);
        for i in 0..switch.min(frames - done) {
            // φ plays back and forth, as the viewer's --play does.
            let step = (done + i) % 60;
            let phi = if step < 30 { step as f32 / 30.0 } else { (60 - step) as f32 / 30.0 };
            let t = Instant::now();
            std::hint::black_box(renderer.render(phi)?);
            times.push(t.elapsed().as_secs_f64() * 1e3);
            rss_peak = rss_peak.max(rss_bytes().unwrap_or(0));
            progress.inc(1);
        }
        done += switch.min(frames - done);
    }
    progress.finish_and_clear();
    let rss_end = rss_bytes();

    times.sort_by(f64::total_cmp);
    switch_ms.sort_by(f64::total_cmp);
    let growth = match (rss_start, rss_end) {
        (Some(a), Some(b)) => Some((b as f64 - a as f64) / (1024.0 * 1024.0)),
        _ => None,
    };
    let report = json!({
        "adapter": gpu.as_ref().map(|g| format!("{} ({:?})", g.info.name, g.info.backend)),
        "size": size,
        "frames": times.len(),
        "plans": switch_ms.len(),
        "frames_per_plan": switch,
        "rss_before_warm_up_mib": mib(rss_cold),
        "rss_start_mib": mib(rss_start),
        "rss_end_mib": mib(rss_end),
        "rss_peak_mib": mib(Some(rss_peak)),
        "rss_growth_mib": growth,
        "frame_ms": {
            "p50": quantile(&times, 0.5),
            "p90": quantile(&times, 0.9),
            "p99": quantile(&times, 0.99),
            "max": times.last().copied(),
        },
        "plan_switch_ms_median": quantile(&switch_ms, 0.5),
    });
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
        return Ok(());
    }
    let m = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.1} MiB"));
    println!(
        "soak: {} frames of a {size}² face, {} plans ({switch} frames each), on {}",
        times.len(),
        switch_ms.len(),
        report["adapter"].as_str().unwrap_or("the CPU reference")
    );
    println!(
        "RSS: {} before a warm-up of the {cycle} plans, {} at the start, {} at the end, peak {}; \
         growth {}",
        m(mib(rss_cold)),
        m(mib(rss_start)),
        m(mib(rss_end)),
        m(mib(Some(rss_peak))),
        m(growth)
    );
    println!(
        "frame (render + readback): p50 {:.2} ms, p90 {:.2} ms, p99 {:.2} ms, max {:.2} ms; \
         plan switch median {:.0} ms",
        quantile(&times, 0.5),
        quantile(&times, 0.9),
        quantile(&times, 0.99),
        times.last().copied().unwrap_or(f64::NAN),
        quantile(&switch_ms, 0.5)
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_are_nearest_rank() {
        let t: Vec<f64> = (1..=100).map(f64::from).collect();
        assert_eq!(quantile(&t, 0.5), 50.0);
        assert_eq!(quantile(&t, 0.99), 99.0);
        assert_eq!(quantile(&t, 1.0), 100.0);
        assert_eq!(quantile(&[7.0], 0.9), 7.0);
        assert!(quantile(&[], 0.5).is_nan());
    }

    #[test]
    fn thirty_switches_visit_every_method_and_expression() {
        let pairs: std::collections::BTreeSet<_> =
            (0..30).map(|k| (choice(k).0.name(), choice(k).1.name())).collect();
        assert_eq!(pairs.len(), 30);
    }
}
