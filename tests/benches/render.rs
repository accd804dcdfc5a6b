//! Render + readback per frame at 512² and 1024², GPU (whatever adapter exists; lavapipe here)
//! against the CPU reference, and a streamed PNG sequence. Numbers go in reports, never in tests.
//!
//! `cargo bench --bench render`

#[path = "../support/plan.rs"]
mod test_plan;

use std::hint::black_box;
use std::time::Duration;

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use facefuse::render::cpu;
use facefuse::render::{GpuContext, OffscreenRenderer};
use test_plan::test_plan;

const SIZES: [u32; 2] = [512, 1024];
/// Frames of the streamed sequence (the paper's figure 5 has 6; exports are longer).
const SEQUENCE: usize = 12;

fn render(c: &mut Criterion) {
    let ctx = match GpuContext::new() {
        Ok(ctx) => Some(ctx),
        Err(e) => {
            eprintln!("*** no GPU adapter, GPU benchmarks skipped: {e}");
            None
        }
    };
    let mut group = c.benchmark_group("frame");
    group
        .sample_size(20)
        .measurement_time(Duration::from_secs(4))
        .warm_up_time(Duration::from_secs(1));
    for size in SIZES {
        let plan = test_plan(size, size);
        group.throughput(Throughput::Elements(u64::from(size) * u64::from(size)));
        if let Some(ctx) = &ctx {
            let Ok(mut gpu) = OffscreenRenderer::new(ctx, &plan) else {
                eprintln!("*** renderer creation failed at {size}²");
                continue;
            };
            let mut phi = 0.0f32;
            group.bench_with_input(BenchmarkId::new("gpu render+readback", size), &size, |b, _| {
                b.iter(|| {
                    phi = (phi + 0.37) % 1.0;
                    black_box(gpu.render(black_box(phi)).ok())
                })
            });
            let phis: Vec<f32> = (0..SEQUENCE).map(|i| i as f32 / (SEQUENCE - 1) as f32).collect();
            group.throughput(Throughput::Elements(
                u64::from(size) * u64::from(size) * SEQUENCE as u64,
            ));
            group.bench_with_input(
                BenchmarkId::new(format!("gpu png sequence of {SEQUENCE}"), size),
                &size,
                |b, _| {
                    b.iter(|| {
                        let mut bytes = 0usize;
                        let _ = gpu.render_sequence(
                            &phis,
                            |_, image| facefuse::io::encode_png(&image).map_or(0, |png| png.len()),
                            |_, len| bytes += len,
                        );
                        black_box(bytes)
                    })
                },
            );
            group.throughput(Throughput::Elements(u64::from(size) * u64::from(size)));
        }
        group.bench_with_input(BenchmarkId::new("cpu reference", size), &size, |b, _| {
            b.iter(|| black_box(cpu::render(&plan, black_box(0.6)).ok()))
        });
    }
    group.finish();
}

criterion_group!(benches, render);
criterion_main!(benches);
