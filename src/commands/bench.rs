//! `facefuse bench`: the speed figures of docs/performance.md "Figures", measured on this machine.

use std::time::Instant;

use anyhow::{Context as _, Result};
use facefuse::dataset::Dataset;
use facefuse::expression::Expression;
use facefuse::model::{Model, TrainOptions};
use facefuse::plan::{Method, Mix, PlanOptions, SynthesisPlan, Target};
use facefuse::render::{GpuContext, OffscreenRenderer};
use facefuse::{canonical, export, generator, io, plan::planner, render};
use serde_json::json;

use crate::cli::BenchArgs;

/// Median of `n` timed runs of `f`, milliseconds.
fn median_ms(n: usize, mut f: impl FnMut() -> Result<()>) -> Result<f64> {
    f()?; // warm-up: caches, lazy tables, pipeline compilation
    let mut times = Vec::with_capacity(n);
    for _ in 0..n {
        let t = Instant::now();
        f()?;
        times.push(t.elapsed().as_secs_f64() * 1e3);
    }
    times.sort_by(f64::total_cmp);
    Ok(times[times.len() / 2])
}

/// The default face (s080) at `size`² pixels.
fn target(size: u32, index: usize) -> Target {
    let person = generator::subject(generator::BUILTIN_SEED, generator::BUILTIN_SUBJECTS + index);
    Target {
        id: None,
        image: person.render(None, size),
        landmarks: person.landmarks_at(None, size),
    }
}

/// The default face (s080) in a `width`×`height` picture, as in a photograph: its 256-pixel
/// canonical frame scaled to 0.6 of the height (the head about a third of it), off-centre
/// and turned a little.
fn photo_target(width: u32, height: u32) -> Target {
    let person = generator::subject(generator::BUILTIN_SEED, generator::BUILTIN_SUBJECTS);
    let pose = generator::Pose {
        rotation: 0.05,
        scale: 0.6 * height as f32 / canonical::CANONICAL_SIZE as f32,
        offset: glam::Vec2::new(0.12 * width as f32, -0.05 * height as f32),
        canvas: (width, height),
        yaw: 0.0,
    };
    let (image, landmarks) = person.render_posed(None, &pose);
    Target { id: None, image, landmarks }
}

/// Median milliseconds of the CPU reference renderer over `n` frames at varying φ (the ratio
/// baked once, as for a sequence).
fn cpu_frame_ms(plan: &SynthesisPlan, n: usize) -> Result<f64> {
    let face = render::cpu::CpuFace::new(plan)?;
    let mut phi = 0.0f32;
    median_ms(n, || {
        phi = (phi + 0.37) % 1.0;
        std::hint::black_box(face.render(phi));
        Ok(())
    })
}

/// The expressions of the benchmark's mix.
const MIX: [Expression; 3] = [Expression::Happy, Expression::Surprise, Expression::Fear];

/// Median milliseconds of a GPU frame of a three-expression mix ([`MIX`]) of the default face at
/// `size`², render and readback, at varying intensities.
fn gpu_mix_ms(
    ctx: &GpuContext,
    model: &Model,
    dataset: &Dataset,
    size: u32,
    n: usize,
) -> Result<f64> {
    let t = target(size, 0);
    let parts = MIX
        .iter()
        .map(|&e| {
            let options = PlanOptions::new(Method::Fusion, e);
            Ok(planner::build(model, dataset, &t, &options)?.0)
        })
        .collect::<Result<Vec<_>>>()?;
    let mut r = OffscreenRenderer::new(ctx, &Mix::new(&parts)?)?;
    let mut phi = 0.0f32;
    median_ms(n, || {
        phi = (phi + 0.37) % 1.0;
        std::hint::black_box(r.render([phi, 0.5 * phi, 1.0 - phi])?);
        Ok(())
    })
}

/// Median milliseconds of a GPU frame (render and readback) over `n` frames at varying φ.
fn gpu_frame_ms(r: &mut OffscreenRenderer, n: usize) -> Result<f64> {
    let mut phi = 0.0f32;
    median_ms(n, || {
        phi = (phi + 0.37) % 1.0;
        std::hint::black_box(r.render(phi)?);
        Ok(())
    })
}

fn plan_for(model: &Model, dataset: &Dataset, target: &Target) -> Result<SynthesisPlan> {
    let options = PlanOptions::new(Method::Fusion, Expression::Happy);
    Ok(planner::build(model, dataset, target, &options)?.0)
}

fn plan_at(model: &Model, dataset: &Dataset, size: u32, index: usize) -> Result<SynthesisPlan> {
    plan_for(model, dataset, &target(size, index))
}

/// Frames per second of an export: `frames` frames rendered, PNG-encoded on the pool and written
/// to disk, as `facefuse export` does.
fn export_fps(r: &mut OffscreenRenderer, frames: usize) -> Result<f64> {
    let dir = tempfile::tempdir()?;
    let phis = export::phis(frames);
    let t = Instant::now();
    let mut failure = None;
    r.render_sequence(
        &phis,
        |_, image| io::encode_png(&image),
        |i, png| {
            let written = png
                .and_then(|bytes| io::write_atomic(&dir.path().join(format!("{i}.png")), &bytes));
            if let Err(e) = written {
                failure.get_or_insert(e);
            }
        },
    )?;
    if let Some(e) = failure {
        return Err(e).context("writing benchmark frames");
    }
    Ok(phis.len() as f64 / t.elapsed().as_secs_f64())
}

/// The photo-like case: render + readback, PNG encoding, one frame exported at a time (render,
/// readback, PNG, write) and a streamed export.
fn photo(
    args: &BenchArgs,
    model: &Model,
    dataset: &Dataset,
    gpu: Option<&GpuContext>,
) -> Result<serde_json::Value> {
    let n = args.repeats.max(1);
    let (width, height) = args.photo;
    let plan = plan_for(model, dataset, &photo_target(width, height))?;
    let cpu_ms = cpu_frame_ms(&plan, n)?;
    let mut row = json!({ "width": width, "height": height, "cpu_ms": cpu_ms });
    let Some(ctx) = gpu else { return Ok(row) };
    let mut r = OffscreenRenderer::new(ctx, &plan)?;
    let gpu_ms = gpu_frame_ms(&mut r, n)?;
    let frame = r.render(0.6)?;
    let png_ms = median_ms(n, || {
        std::hint::black_box(io::encode_png(&frame)?);
        Ok(())
    })?;
    let dir = tempfile::tempdir()?;
    let mut phi = 0.0f32;
    let export_ms = median_ms(n, || {
        phi = (phi + 0.37) % 1.0;
        let png = io::encode_png(&r.render(phi)?)?;
        io::write_atomic(&dir.path().join("frame.png"), &png).context("writing a benchmark frame")
    })?;
    let rect = r.dirty_rect();
    row["dirty_rect"] = json!([rect.x, rect.y, rect.width, rect.height]);
    row["gpu_ms"] = json!(gpu_ms);
    row["gpu_fps"] = json!(1e3 / gpu_ms);
    row["png_ms"] = json!(png_ms);
    row["export_ms_per_frame"] = json!(export_ms);
    row["export_fps_with_png"] = json!(export_fps(&mut r, args.frames)?);
    Ok(row)
}

/// Finding landmarks in the photo-like case with each finder: its detector alone, and the
/// whole of `facefuse landmarks` (detection, the mesh or the search, the shape model's fit),
/// with the NME of the points found against the face's own; for the mesh also its networks'
/// first load and one mesh alone.
fn landmarks(args: &BenchArgs) -> Result<serde_json::Value> {
    use facefuse::facemesh::{self, crop::Pyramid, net::Networks};
    use facefuse::locate::{self, Finder};
    let n = args.repeats.max(1);
    let (width, height) = args.photo;
    let photo = photo_target(width, height);
    let t = std::time::Instant::now();
    let nets = Networks::get()?;
    let load_ms = t.elapsed().as_secs_f64() * 1e3;
    let model = locate::builtin()?;
    let path = std::path::Path::new("the benchmark's photo");
    let mut rows = serde_json::Map::new();
    for finder in Finder::ALL {
        let detect_ms = median_ms(n, || {
            match finder {
                Finder::Mesh => {
                    let pyramid = Pyramid::new(&photo.image);
                    std::hint::black_box(facemesh::blazeface::find(nets, &pyramid)?);
                }
                Finder::Asm => {
                    std::hint::black_box(facefuse::detect::detect(&photo.image));
                }
            }
            Ok(())
        })?;
        let located = locate::locate(&photo.image, path, &model, None, finder)?;
        let located_ms = median_ms(n, || {
            std::hint::black_box(locate::locate(&photo.image, path, &model, None, finder)?);
            Ok(())
        })?;
        let nme = facefuse::landmarks::ibug68::nme(&located.found.shape, &photo.landmarks)?;
        let mut row =
            json!({ "detect_ms": detect_ms, "detect_and_fit_ms": located_ms, "nme": nme });
        if let Some(seen) = located.mesh {
            let pyramid = Pyramid::new(&photo.image);
            let region = seen.region;
            row["mesh_ms"] = json!(median_ms(n, || {
                std::hint::black_box(facemesh::mesh_in(nets, &pyramid, region)?);
                Ok(())
            })?);
            row["first_load_ms"] = json!(load_ms);
        } else {
            row["steps"] = json!(located.found.steps);
        }
        rows.insert(finder.name().into(), row);
    }
    Ok(json!({ "width": width, "height": height, "finders": rows }))
}

/// The square-size figures: CPU and GPU frames, the export's throughput, a mix of three.
fn size_row(
    args: &BenchArgs,
    model: &Model,
    dataset: &Dataset,
    gpu: Option<&GpuContext>,
    size: u32,
) -> Result<serde_json::Value> {
    let n = args.repeats.max(1);
    let plan = plan_at(model, dataset, size, 0)?;
    let cpu_ms = cpu_frame_ms(&plan, n)?;
    let mut row = json!({ "size": size, "cpu_ms": cpu_ms });
    if let Some(ctx) = gpu {
        let mut r = OffscreenRenderer::new(ctx, &plan)?;
        let gpu_ms = gpu_frame_ms(&mut r, n)?;
        let export_fps = export_fps(&mut r, args.frames)?;
        let mix_ms = gpu_mix_ms(ctx, model, dataset, size, n)?;
        row["gpu_mix3_ms"] = json!(mix_ms);
        row["mix3_over_one"] = json!(mix_ms / gpu_ms);
        row["gpu_ms"] = json!(gpu_ms);
        row["gpu_fps"] = json!(1e3 / gpu_ms);
        row["cpu_over_gpu"] = json!(cpu_ms / gpu_ms);
        row["export_fps_with_png"] = json!(export_fps);
    }
    Ok(row)
}

/// Runs the benchmarks and prints a table (or JSON).
pub fn run(args: BenchArgs) -> Result<()> {
    if let Some(frames) = args.soak {
        return super::soak::run(&args, frames as usize);
    }
    let n = args.repeats.max(1);
    let dataset = Dataset::builtin();
    let subjects = dataset.training_subjects();
    let train_ms = median_ms(n, || {
        Model::train(&subjects, &TrainOptions::default())?;
        Ok(())
    })?;
    let model = Model::train(&subjects, &TrainOptions::default())?;
    let gpu = GpuContext::for_backend(args.backend)?;
    let adapter = gpu.as_ref().map(|g| format!("{} ({:?})", g.info.name, g.info.backend));

    let mut sizes = Vec::new();
    for &size in &args.sizes {
        sizes.push(size_row(&args, &model, &dataset, gpu.as_ref(), size)?);
    }
    let (photo, landmarks) = match args.photo {
        (0, _) | (_, 0) => (None, None),
        _ => (Some(photo(&args, &model, &dataset, gpu.as_ref())?), Some(landmarks(&args)?)),
    };

    // Batches: plan building and six frames per target, one device for the whole batch.
    let mut batches = Vec::new();
    for &count in &[1usize, 4, 8] {
        let t = Instant::now();
        for i in 0..count {
            let plan = plan_at(&model, &dataset, 256, i)?;
            let mut r = facefuse::render::FrameRenderer::new(gpu.as_ref(), &plan)?;
            for phi in export::phis(6) {
                std::hint::black_box(r.render(phi)?);
            }
        }
        let ms = t.elapsed().as_secs_f64() * 1e3;
        batches
            .push(json!({ "targets": count, "total_ms": ms, "ms_per_target": ms / count as f64 }));
    }

    // The README's main job, timed from process start to exit.
    let exe = std::env::current_exe()?;
    let figure5_ms = median_ms(3, || {
        let dir = tempfile::tempdir()?;
        let status = std::process::Command::new(&exe)
            .args(["export", "--out"])
            .arg(dir.path().join("fig5"))
            .stdout(std::process::Stdio::null())
            .status()?;
        anyhow::ensure!(status.success(), "the figure-5 export failed");
        Ok(())
    })?;

    let report = json!({
        "adapter": adapter,
        "repeats": n,
        "train_ms": train_ms,
        "sizes": sizes,
        "photo": photo,
        "landmarks": landmarks,
        "batches": batches,
        "figure5_export_ms": figure5_ms,
    });
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
        return Ok(());
    }
    println!("adapter: {}", adapter.as_deref().unwrap_or("none (CPU reference only)"));
    println!("train (560 shapes × 68 points): {train_ms:.2} ms");
    println!("figure-5 export, process start to exit: {figure5_ms:.0} ms");
    println!(
        "{:>6} {:>10} {:>10} {:>9} {:>9} {:>14} {:>13} {:>9}",
        "size", "cpu ms", "gpu ms", "gpu fps", "cpu/gpu", "export fps", "mix of 3 ms", "mix/one"
    );
    for r in &sizes {
        let f = |k: &str| r[k].as_f64().map_or("-".to_string(), |v| format!("{v:.1}"));
        println!(
            "{:>6} {:>10} {:>10} {:>9} {:>9} {:>14} {:>13} {:>9}",
            r["size"],
            f("cpu_ms"),
            f("gpu_ms"),
            f("gpu_fps"),
            f("cpu_over_gpu"),
            f("export_fps_with_png"),
            f("gpu_mix3_ms"),
            r["mix3_over_one"].as_f64().map_or("-".to_string(), |v| format!("{v:.2}"))
        );
    }
    if let Some(p) = &photo {
        let f = |k: &str| p[k].as_f64().map_or("-".to_string(), |v| format!("{v:.1}"));
        println!(
            "photo {}×{} (dirty rect {}): cpu {} ms, gpu {} ms ({} fps), PNG {} ms, one frame \
             exported {} ms, export {} frames/s",
            p["width"],
            p["height"],
            p["dirty_rect"],
            f("cpu_ms"),
            f("gpu_ms"),
            f("gpu_fps"),
            f("png_ms"),
            f("export_ms_per_frame"),
            f("export_fps_with_png")
        );
    }
    if let Some(l) = &landmarks {
        print_landmarks(l);
    }
    for b in &batches {
        println!(
            "batch of {}: {:.0} ms ({:.0} ms per target, plan + 6 frames)",
            b["targets"],
            b["total_ms"].as_f64().unwrap_or(0.0),
            b["ms_per_target"].as_f64().unwrap_or(0.0)
        );
    }
    Ok(())
}

/// The landmark figures of [`landmarks`] as a line per finder.
fn print_landmarks(l: &serde_json::Value) {
    let Some(finders) = l["finders"].as_object() else { return };
    for (name, r) in finders {
        let f = |k: &str| r[k].as_f64().map_or("-".to_string(), |v| format!("{v:.1}"));
        let detail = match r["steps"].as_u64() {
            Some(steps) => format!("{steps} search steps"),
            None => format!("one mesh {} ms, first load {} ms", f("mesh_ms"), f("first_load_ms")),
        };
        println!(
            "landmarks ({name}) in the photo {}×{}: detection {} ms, all {} ms ({detail}), NME \
             {:.1} %",
            l["width"],
            l["height"],
            f("detect_ms"),
            f("detect_and_fit_ms"),
            100.0 * r["nme"].as_f64().unwrap_or(f64::NAN)
        );
    }
}
