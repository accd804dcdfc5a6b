//! The viewer's frame times and plan uploads on this machine's adapter (lavapipe where no GPU
//! exists), in an offscreen window of egui_kittest: what moving φ costs a frame, and what showing
//! six new plans costs the window. A measurement, not a test: the figures depend on the machine.
//!
//! `cargo run --release --example viewer_timings`

#![allow(clippy::unwrap_used, clippy::expect_used)] // a measurement: a failure is the report

use egui_kittest::Harness;
use facefuse::expression::Expression;
use facefuse::plan::Method;
use facefuse::render::{WindowGpu, context_for_tests};
use facefuse::viewer::{Session, ViewState, Viewer};

fn main() {
    if context_for_tests().is_none() {
        eprintln!("no GPU adapter: install mesa-vulkan-drivers for lavapipe");
        std::process::exit(1);
    }
    frame_times();
    demo_uploads();
}

/// An offscreen window for egui-wgpu on the adapter facefuse would use.
fn render_state() -> Option<egui_wgpu::RenderState> {
    context_for_tests()?;
    Some(egui_kittest::wgpu::create_render_state(
        egui_kittest::wgpu::default_wgpu_setup(),
        egui_wgpu::RendererOptions::PREDICTABLE,
    ))
}

/// Runs the viewer until no plan is building, and once more.
fn frame(h: &mut Harness<'_, Viewer>) {
    while {
        let _ = h.try_run();
        h.state().is_building()
    } {
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    h.run();
    let _ = h.render().unwrap();
}

/// Frame times while φ moves. Per frame: `step` is the app's ui plus egui's layout and
/// tessellation (CPU); `render` is egui-wgpu drawing the whole window with the face callbacks on
/// the adapter, plus the readback of the window to the CPU that a test harness needs (a window
/// presents instead).
fn frame_times() {
    {
        // egui alone: a window of text, no face, for scale.
        let rs = render_state().unwrap();
        let mut h = Harness::builder()
            .with_size([1280.0, 800.0])
            .with_pixels_per_point(1.0)
            .renderer(egui_kittest::wgpu::WgpuTestRenderer::from_render_state(rs))
            .build_ui(|ui| {
                ui.label("egui alone");
            });
        h.run();
        let t0 = std::time::Instant::now();
        for _ in 0..20 {
            h.step();
            let _ = h.render().unwrap();
        }
        let ms = t0.elapsed().as_secs_f64() * 1e3 / 20.0;
        eprintln!("egui alone, window 1280×800, step+render+readback: {ms:.2} ms");
    }
    for (demo, size) in [(false, 512), (true, 256), (true, 512)] {
        let rs = render_state().unwrap();
        let mut session = Session::builtin().unwrap();
        session.new_face_size = size;
        let state = ViewState { demo, ..ViewState::default() };
        let mut viewer = Viewer::new(WindowGpu::new(rs.clone()), session, state);
        viewer.show_timings(false);
        let mut h = Harness::builder()
            .with_size([1280.0, 800.0])
            .with_pixels_per_point(1.0)
            .renderer(egui_kittest::wgpu::WgpuTestRenderer::from_render_state(rs))
            .build_ui_state(|ui, viewer: &mut Viewer| viewer.ui(ui), viewer);
        frame(&mut h);
        let (mut step, mut render) = (Vec::new(), Vec::new());
        for i in 0..40 {
            h.state_mut().state.phi = (i as f32 / 20.0 - 1.0).abs();
            let t0 = std::time::Instant::now();
            h.step();
            let t1 = std::time::Instant::now();
            let _ = h.render().unwrap();
            step.push((t1 - t0).as_secs_f64() * 1e3);
            render.push(t1.elapsed().as_secs_f64() * 1e3);
        }
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
        if !demo {
            // The face alone, offscreen at its own size, for scale.
            let ctx = context_for_tests().unwrap();
            let plan = h.state().main_plan().unwrap().0.clone();
            let mut off = facefuse::render::OffscreenRenderer::new(&ctx, &plan).unwrap();
            let t0 = std::time::Instant::now();
            for i in 0..20 {
                let _ = off.render(i as f32 / 19.0).unwrap();
            }
            let ms = t0.elapsed().as_secs_f64() * 1e3 / 20.0;
            eprintln!("offscreen {size}² face alone, render+readback: {ms:.2} ms");
        }
        let face = h.state().face_rects().first().copied().unwrap_or(egui::Rect::ZERO);
        eprintln!(
            "{} face {size}² (drawn {:.0}×{:.0} pt), window 1280×800: step {:.2} ms, render+readback {:.2} ms",
            if demo { "demo, 6 faces," } else { "view, 1" },
            face.width(),
            face.height(),
            mean(&step),
            mean(&render)
        );
    }
}

/// What showing six new plans costs the window (the demo switching plans): the six uploads,
/// timed until the device is idle, on one window.
fn demo_uploads() {
    use facefuse::plan::{PlanOptions, Target};
    use facefuse::viewer::gpu::{Slot, upload};
    let rs = render_state().unwrap();
    let session = Session::builtin().unwrap();
    let gpu = WindowGpu::new(rs.clone());
    for size in [256, 512] {
        let person = facefuse::generator::subject(
            facefuse::generator::BUILTIN_SEED,
            facefuse::generator::BUILTIN_SUBJECTS,
        );
        let target = Target {
            id: None,
            image: person.render(None, size),
            landmarks: person.landmarks_at(None, size),
        };
        let plans: Vec<_> = Expression::ALL
            .iter()
            .map(|&e| {
                let options = PlanOptions::new(Method::Fusion, e);
                facefuse::plan::planner::build(&session.model, &session.dataset, &target, &options)
                    .unwrap()
                    .0
            })
            .collect();
        let mut rounds = Vec::new();
        for _ in 0..7 {
            let t0 = std::time::Instant::now();
            for (i, plan) in plans.iter().enumerate() {
                upload(&gpu, Slot::Demo(i), plan).unwrap();
            }
            rs.device.poll(wgpu::PollType::Wait { submission_index: None, timeout: None }).unwrap();
            rounds.push(t0.elapsed().as_secs_f64() * 1e3);
        }
        let first = rounds.remove(0);
        rounds.sort_by(f64::total_cmp);
        eprintln!(
            "six {size}² demo uploads: first {first:.1} ms, then median {:.1} ms (min {:.1}, max {:.1})",
            rounds[rounds.len() / 2],
            rounds[0],
            rounds[rounds.len() - 1]
        );
    }
}
