//! GPU output against the CPU reference renderer (`render::cpu::render`), on whatever adapter
//! exists (lavapipe here and in CI). Without an adapter these tests skip loudly, unless
//! `FACEFUSE_REQUIRE_GPU=1` (CI), where they fail.

#[path = "support/plan.rs"]
mod test_plan;

use facefuse::plan::planner;
use facefuse::render::cpu;
use facefuse::render::{
    Backend, FrameRenderer, GpuContext, OffscreenRenderer, context_for_tests, render_frames,
};
use image::RgbaImage;
use test_plan::test_plan;

/// Mean absolute difference per channel (RGBA bytes), GPU against CPU: 0.5/255. Measured on
/// lavapipe (Mesa llvmpipe): 0 at φ = 0, 0.11–0.13 codes at φ > 0, never more than 1 code in a
/// pixel — single codes where the filter weights (8 bits of sub-texel fraction in llvmpipe) and
/// the sRGB decode/encode round differently from the CPU's f32 maths. The bound leaves room for
/// other drivers (a GPU's filtering with fewer fraction bits).
const MAX_MEAN_DIFF: f64 = 0.5;
/// A pixel "differs" when one channel is off by more than this many codes.
const DIFF_CODES: u8 = 2;
/// At most this fraction of pixels may differ by more than [`DIFF_CODES`]: pixel centres on a
/// triangle edge may be claimed by different triangles (the CPU's tolerance against the GPU's
/// top-left rule), and at sharp features of the textures a sub-texel difference of the sample
/// position is a large colour difference. Measured on lavapipe: none (0 %), at both sizes.
const MAX_DIFF_FRACTION: f64 = 0.001;
/// φ = 0 with identity geometry returns B: each texel sampled at its own centre and the sRGB
/// decode/encode round trip. Exact in theory; one code of slack for the driver's sRGB tables.
const IDENTITY_CODES: u8 = 1;

const PHIS: [f32; 4] = [0.0, 0.3, 0.7, 1.0];

struct Diff {
    mean: f64,
    max: u8,
    fraction_over: f64,
    worst: (u32, u32),
}

fn diff(a: &RgbaImage, b: &RgbaImage) -> Diff {
    assert_eq!(a.dimensions(), b.dimensions());
    let (mut sum, mut max, mut over, mut worst) = (0u64, 0u8, 0usize, (0, 0));
    for (x, y, pa) in a.enumerate_pixels() {
        let pb = b.get_pixel(x, y);
        let d = (0..4).map(|k| pa[k].abs_diff(pb[k])).max().unwrap_or(0);
        sum += (0..4).map(|k| u64::from(pa[k].abs_diff(pb[k]))).sum::<u64>();
        if d > max {
            max = d;
            worst = (x, y);
        }
        if d > DIFF_CODES {
            over += 1;
        }
    }
    let n = (a.width() * a.height()) as f64;
    Diff { mean: sum as f64 / (4.0 * n), max, fraction_over: over as f64 / n, worst }
}

#[allow(clippy::expect_used, reason = "a test helper: a failure is the test's failure")]
fn assert_matches_cpu(ctx: &GpuContext, width: u32, height: u32) {
    let plan = test_plan(width, height);
    let mut gpu = OffscreenRenderer::new(ctx, &plan).expect("renderer");
    assert_eq!(gpu.size(), (width, height));
    for phi in PHIS {
        let got = gpu.render(phi).expect("frame");
        let want = cpu::render(&plan, phi).expect("CPU frame");
        let d = diff(&got, &want);
        eprintln!(
            "{width}×{height} φ = {phi}: mean {:.4} codes, max {} at {:?}, {:.4} % over {DIFF_CODES}",
            d.mean,
            d.max,
            d.worst,
            100.0 * d.fraction_over
        );
        assert!(d.mean <= MAX_MEAN_DIFF, "{width}×{height} φ = {phi}: mean diff {}", d.mean);
        assert!(
            d.fraction_over <= MAX_DIFF_FRACTION,
            "{width}×{height} φ = {phi}: {} % of pixels over {DIFF_CODES} codes (max {} at {:?})",
            100.0 * d.fraction_over,
            d.max,
            d.worst
        );
    }
    // The expression must show: a test that passes with φ ignored is no test.
    let (zero, one) =
        (cpu::render(&plan, 0.0).expect("CPU frame"), cpu::render(&plan, 1.0).expect("CPU frame"));
    assert!(diff(&zero, &one).mean > 2.0, "the test plan barely changes with φ");
}

#[test]
fn gpu_matches_cpu_at_256() {
    let Some(ctx) = context_for_tests() else { return };
    let info = &ctx.info;
    eprintln!(
        "adapter: {} ({:?}, {:?}, {})",
        info.name, info.backend, info.device_type, info.driver_info
    );
    assert_matches_cpu(&ctx, 256, 256);
}

#[test]
fn gpu_matches_cpu_at_an_odd_size() {
    let Some(ctx) = context_for_tests() else { return };
    assert_matches_cpu(&ctx, 301, 219);
}

#[test]
fn phi_zero_with_identity_geometry_returns_b_without_skew() {
    let Some(ctx) = context_for_tests() else { return };
    for (width, height) in [(256, 256), (301, 219), (67, 5)] {
        let plan = test_plan(width, height);
        let got =
            OffscreenRenderer::new(&ctx, &plan).expect("renderer").render(0.0).expect("frame");
        let d = diff(&got, &plan.target);
        assert!(d.max <= IDENTITY_CODES, "{width}×{height}: max {} codes at {:?}", d.max, d.worst);
        // Row padding: 301 × 4 = 1204 bytes per row, padded to 1280 for the copy. A skew would
        // shift row y by 76·y bytes; the blue channel is per-pixel noise, so it would show here.
        for (x, y) in
            [(width - 1, 0), (0, height - 1), (width - 1, height - 1), (width / 2, height / 2)]
        {
            let (g, b) = (got.get_pixel(x, y), plan.target.get_pixel(x, y));
            assert!(
                (0..4).all(|k| g[k].abs_diff(b[k]) <= IDENTITY_CODES),
                "{width}×{height} pixel ({x}, {y}): {g:?} vs B {b:?}"
            );
        }
    }
}

#[test]
fn moving_phi_on_one_renderer_equals_fresh_renderers() {
    let Some(ctx) = context_for_tests() else { return };
    let plan = test_plan(160, 120);
    let mut one = OffscreenRenderer::new(&ctx, &plan).expect("renderer");
    for phi in [1.0, 0.3, 0.7, 0.0, 0.7] {
        let moved = one.render(phi).expect("frame");
        assert_eq!(one.face().phi(), phi);
        let fresh =
            OffscreenRenderer::new(&ctx, &plan).expect("renderer").render(phi).expect("frame");
        assert!(moved == fresh, "φ = {phi}: {} codes off", diff(&moved, &fresh).max);
    }
}

#[test]
fn sequences_arrive_in_order_and_equal_single_frames() {
    let Some(ctx) = context_for_tests() else { return };
    let plan = test_plan(97, 61);
    let mut r = OffscreenRenderer::new(&ctx, &plan).expect("renderer");
    // More frames than readback buffers, so the ring wraps several times.
    let phis: Vec<f32> = (0..11).map(|i| i as f32 / 10.0).collect();
    let singles: Vec<RgbaImage> = phis.iter().map(|&p| r.render(p).expect("frame")).collect();

    let mut order = Vec::new();
    r.render_sequence(
        &phis,
        |_, image| facefuse::io::encode_png(&image).expect("PNG"),
        |i, png| {
            let decoded = image::load_from_memory(&png).expect("valid PNG").to_rgba8();
            assert!(decoded == singles[i], "frame {i} differs from its single render");
            order.push(i);
        },
    )
    .expect("sequence");
    assert_eq!(order, (0..phis.len()).collect::<Vec<_>>());

    // Slow work on early frames must not reorder delivery.
    let mut got = Vec::new();
    r.render_sequence(
        &phis,
        |i, image| {
            if i < 3 {
                std::thread::sleep(std::time::Duration::from_millis(30));
            }
            (i, image)
        },
        |i, (j, image)| {
            assert_eq!(i, j);
            got.push(image);
        },
    )
    .expect("sequence");
    assert!(got == singles);
}

#[test]
fn window_format_with_shader_encoding_matches_the_srgb_target() {
    let Some(ctx) = context_for_tests() else { return };
    let plan = test_plan(128, 96);
    let mut srgb = OffscreenRenderer::new(&ctx, &plan).expect("renderer");
    let mut unorm = OffscreenRenderer::with_format(&ctx, &plan, wgpu::TextureFormat::Rgba8Unorm)
        .expect("renderer");
    assert!(unorm.pipeline().encodes_srgb());
    assert!(!srgb.pipeline().encodes_srgb());
    for phi in [0.0, 0.6] {
        let (a, b) = (srgb.render(phi).expect("frame"), unorm.render(phi).expect("frame"));
        let d = diff(&a, &b);
        // The shader's pow-based encoding against the hardware's: one code at rounding boundaries.
        assert!(d.max <= 1, "φ = {phi}: max {} codes at {:?}", d.max, d.worst);
    }
}

#[test]
fn backend_choice_renders_with_the_gpu_or_the_reference() {
    let plan = test_plan(40, 30);
    let phis = [0.0, 0.5, 1.0];
    let cpu_frames = render_frames(Backend::Cpu, &plan, &phis).expect("CPU frames");
    for (frame, &phi) in cpu_frames.iter().zip(&phis) {
        assert!(*frame == cpu::render(&plan, phi).expect("CPU frame"));
    }
    let renderer = |backend| {
        let context = GpuContext::for_backend(backend).expect("device");
        FrameRenderer::new(context.as_ref(), &plan).expect("renderer").is_gpu()
    };
    assert!(!renderer(Backend::Cpu));

    let Some(ctx) = context_for_tests() else { return };
    let mut gpu = FrameRenderer::new(Some(&ctx), &plan).expect("GPU renderer");
    assert!(gpu.is_gpu());
    assert!(renderer(Backend::Gpu));
    assert!(renderer(Backend::Auto), "Auto must take the adapter that exists");
    let gpu_frames = render_frames(Backend::Gpu, &plan, &phis).expect("GPU frames");
    for ((g, c), &phi) in gpu_frames.iter().zip(&cpu_frames).zip(&phis) {
        assert!(diff(g, c).mean <= MAX_MEAN_DIFF, "φ = {phi}");
        assert!(*g == gpu.render(phi).expect("frame"));
    }
}

#[test]
fn bad_plans_are_errors_not_panics() {
    let Some(ctx) = context_for_tests() else { return };
    let mut plan = test_plan(32, 32);
    plan.pos1.pop();
    let err = OffscreenRenderer::new(&ctx, &plan).expect_err("short pos1");
    assert_eq!(err.to_string(), "the plan's pos1 has 24 vertices, its mesh has 25");

    let mut plan = test_plan(32, 32);
    plan.mesh.triangles.push([0, 1, 25]);
    let err = OffscreenRenderer::new(&ctx, &plan).expect_err("bad index");
    assert!(err.to_string().contains("triangle 32 [0, 1, 25]"), "{err}");

    let mut plan = test_plan(32, 32);
    plan.sample_expression = RgbaImage::new(0, 4);
    let err = OffscreenRenderer::new(&ctx, &plan).expect_err("empty image");
    assert!(err.to_string().contains("sample expression image is 0×4"), "{err}");
}

/// Every method on real synthetic faces: a 256² canonical face, and a face posed on a 301×219
/// canvas (rows padded to 256 bytes on readback, a target that is not square).
#[test]
#[allow(clippy::expect_used, clippy::unwrap_used, reason = "test")]
fn every_method_matches_the_cpu_on_real_faces() {
    use facefuse::expression::Expression;
    use facefuse::generator;
    use facefuse::plan::{Method, PlanOptions, Target};
    let Some(ctx) = context_for_tests() else { return };
    let dataset = facefuse::dataset::Dataset::builtin();
    let model =
        facefuse::model::Model::train(&dataset.training_subjects(), &Default::default()).unwrap();
    let person = generator::subject(generator::BUILTIN_SEED, generator::BUILTIN_SUBJECTS + 2);
    let square = Target {
        id: None,
        image: person.render(None, 256),
        landmarks: person.landmarks_at(None, 256),
    };
    let pose = generator::Pose {
        rotation: 0.1,
        scale: 0.8,
        offset: glam::Vec2::new(6.0, -4.0),
        canvas: (301, 219),
        yaw: 0.0,
    };
    let (image, landmarks) = person.render_posed(None, &pose);
    let odd = Target { id: None, image, landmarks };
    for target in [&square, &odd] {
        for method in Method::PHOTO_AT_ZERO {
            let (plan, _) = planner::build(
                &model,
                &dataset,
                target,
                &PlanOptions::new(method, Expression::Surprise),
            )
            .unwrap();
            let mut gpu = OffscreenRenderer::new(&ctx, &plan).expect("renderer");
            for phi in [0.0, 0.6, 1.0] {
                let g = gpu.render(phi).expect("gpu frame");
                let c = cpu::render(&plan, phi).expect("CPU frame");
                let d = diff(&g, &c);
                let size = target.image.dimensions();
                assert!(d.mean <= MAX_MEAN_DIFF, "{method} {size:?} φ={phi}: mean {}", d.mean);
                assert!(
                    d.fraction_over <= MAX_DIFF_FRACTION,
                    "{method} {size:?} φ={phi}: {} over, worst {:?}",
                    d.fraction_over,
                    d.worst
                );
            }
        }
    }
}

/// Frames copy back only the dirty rectangle (what any φ can change) and paste it into a CPU copy
/// of B. They must equal the whole target as the GPU holds it, pixel for pixel, and equal B
/// exactly outside the rectangle: on the test plan, on a small face in a larger photo, and on faces
/// cut by the image border (the rectangle clipped), at sizes whose rows need padding.
#[test]
#[allow(clippy::expect_used, clippy::unwrap_used, reason = "test")]
fn frames_from_the_dirty_rect_equal_the_whole_target() {
    use facefuse::expression::Expression;
    use facefuse::generator;
    use facefuse::plan::{Method, PlanOptions, Target};
    let Some(ctx) = context_for_tests() else { return };
    let dataset = facefuse::dataset::Dataset::builtin();
    let model =
        facefuse::model::Model::train(&dataset.training_subjects(), &Default::default()).unwrap();
    let person = generator::subject(generator::BUILTIN_SEED, generator::BUILTIN_SUBJECTS + 1);
    let posed = |scale: f32, offset: (f32, f32), canvas: (u32, u32)| {
        let pose = generator::Pose {
            rotation: -0.08,
            scale,
            offset: glam::Vec2::new(offset.0, offset.1),
            canvas,
            yaw: 0.0,
        };
        let (image, landmarks) = person.render_posed(None, &pose);
        let target = Target { id: None, image, landmarks };
        planner::build(
            &model,
            &dataset,
            &target,
            &PlanOptions::new(Method::Fusion, Expression::Happy),
        )
        .unwrap()
        .0
    };
    let cases = [
        ("test plan 301×219", test_plan(301, 219), None),
        ("small face in 643×367", posed(0.6, (100.0, -30.0), (643, 367)), Some(false)),
        ("face at the bottom border", posed(0.7, (70.0, 45.0), (301, 219)), Some(true)),
        ("face at the left and top border", posed(0.7, (-70.0, -45.0), (301, 219)), Some(true)),
    ];
    for (name, plan, at_border) in cases {
        let mut gpu = OffscreenRenderer::new(&ctx, &plan).expect("renderer");
        let (width, height) = gpu.size();
        let rect = gpu.dirty_rect();
        eprintln!("{name}: dirty rect {rect:?}");
        assert!(rect.x + rect.width <= width && rect.y + rect.height <= height, "{name}: {rect:?}");
        if let Some(at_border) = at_border {
            assert!(rect.width * rect.height < width * height, "{name}: the face fills the frame");
            let touches = rect.x == 0
                || rect.y == 0
                || rect.x + rect.width == width
                || rect.y + rect.height == height;
            assert_eq!(touches, at_border, "{name}: {rect:?} in {width}×{height}");
        }
        for phi in [1.0, 0.35, 0.0, 0.8] {
            let frame = gpu.render(phi).expect("frame");
            let whole = gpu.read_canvas().expect("target");
            assert!(frame == whole, "{name} φ = {phi}: {} codes off", diff(&frame, &whole).max);
            for (x, y, p) in frame.enumerate_pixels() {
                if !rect.contains(x, y) {
                    assert_eq!(p, plan.target.get_pixel(x, y), "{name} φ = {phi}: ({x}, {y})");
                }
            }
            if phi > 0.5 {
                // The face moved: the rectangle is where the frame differs from B.
                assert!(frame != plan.target, "{name} φ = {phi}: the frame is B");
            }
        }
    }
}
