//! The CPU reference renderer takes whatever plan the public API lets anybody build: random small
//! plans — empty images, vertex arrays of the wrong length, triangles naming missing vertices,
//! NaN and huge positions, masks outside [0, 1], odd ratio constants, mouths of every kind —
//! either render or are refused with a `RenderError`, never a panic. Where a GPU adapter exists,
//! the GPU path refuses exactly the same plans with the same message.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests unwrap: a failure is the report

#[path = "support/plan.rs"]
mod test_plan;

use facefuse::mesh::FaceMesh;
use facefuse::plan::mouth::{MouthFill, MouthInterior};
use facefuse::plan::{SynthesisPlan, TextureOptions};
use facefuse::render::cpu::{self, CpuFace};
use facefuse::render::{GpuContext, OffscreenRenderer, context_for_tests};
use glam::Vec2;
use image::{Rgba, RgbaImage};
use proptest::prelude::*;

/// A number as a hostile caller might pass it: mostly ordinary, sometimes not finite or huge.
fn number(lo: f32, hi: f32) -> impl Strategy<Value = f32> {
    prop_oneof![
        40 => lo..hi,
        1 => Just(f32::NAN),
        1 => Just(f32::INFINITY),
        1 => Just(-1e30f32),
        1 => Just(0.0f32),
    ]
}

fn point() -> impl Strategy<Value = Vec2> {
    (number(-2.0, 9.0), number(-2.0, 9.0)).prop_map(|(x, y)| Vec2::new(x, y))
}

/// An image of 0 to 6 pixels a side (mostly not empty), with varied pixels.
fn image() -> impl Strategy<Value = RgbaImage> {
    let side = prop_oneof![1 => Just(0u32), 24 => 1u32..7];
    (side.clone(), side, any::<u64>()).prop_map(|(w, h, seed)| {
        RgbaImage::from_fn(w, h, |x, y| {
            let v = seed.rotate_left(x * 7 + y * 13);
            Rgba([v as u8, (v >> 8) as u8, (v >> 16) as u8, (v >> 24) as u8 | 0x80])
        })
    })
}

/// `n` points, or occasionally one more or one fewer.
fn points(n: usize) -> impl Strategy<Value = Vec<Vec2>> {
    prop_oneof![24 => Just(n), 1 => Just(n + 1), 1 => Just(n.saturating_sub(1))]
        .prop_flat_map(|len| proptest::collection::vec(point(), len))
}

fn mouth(n: usize) -> impl Strategy<Value = Option<MouthInterior>> {
    let fill = prop_oneof![
        number(0.0, 3.0).prop_map(|ratio| MouthFill::Own { ratio }),
        (image(), number(0.0, 2.0))
            .prop_map(|(image, g)| MouthFill::Sample { image, gain: [g, g * 0.9, g * 1.1] }),
    ];
    let tris = proptest::collection::vec(0..n + 3, 0..4);
    proptest::option::of(
        (tris, fill, number(0.0, 1.5)).prop_map(|(triangles, fill, opens_at)| MouthInterior {
            triangles,
            fill,
            opens_at,
        }),
    )
}

fn texture() -> impl Strategy<Value = TextureOptions> {
    (number(0.0, 0.1), number(0.0, 1.0), number(1.0, 4.0), number(0.0, 1.0), number(0.0, 1.0))
        .prop_map(|(epsilon, ratio_min, ratio_max, feather, skin_luminance)| TextureOptions {
            epsilon,
            ratio_min,
            ratio_max,
            feather,
            skin_luminance,
        })
}

fn plan() -> impl Strategy<Value = SynthesisPlan> {
    (0usize..8).prop_flat_map(|n| {
        // Mostly vertices that exist, sometimes one past the end.
        let index = || prop_oneof![40 => 0..(n as u32).max(1), 1 => n as u32..n as u32 + 2];
        let triangles = proptest::collection::vec([index(), index(), index()], 0..10);
        let mask = proptest::collection::vec(
            prop_oneof![24 => 0.0f32..1.0, 2 => Just(1.0f32), 1 => Just(f32::NAN), 1 => Just(2.0f32), 1 => Just(-1.0f32)],
            n,
        );
        (
            (triangles, mask, points(n), points(n), points(n)),
            (points(n), points(n), image(), image(), image()),
            (texture(), mouth(n)),
        )
            .prop_map(|((triangles, mask, pos0, pos1, target_pos), rest, (texture, mouth))| {
                let (sample_neutral_pos, sample_expression_pos, target, neutral, expression) = rest;
                SynthesisPlan {
                    mesh: FaceMesh {
                        num_landmarks: 0,
                        vertices: target_pos.clone(),
                        mask,
                        triangles,
                        constraints: Vec::new(),
                    },
                    pos0,
                    pos1,
                    target_pos,
                    sample_neutral_pos,
                    sample_expression_pos,
                    target,
                    sample_neutral: neutral,
                    sample_expression: expression,
                    texture,
                    mouth,
                }
            })
    })
}

/// The GPU's answer for `plan`: `Ok` with the frame, or the refusal's message.
fn gpu_frame(ctx: &GpuContext, plan: &SynthesisPlan, phi: f32) -> Result<RgbaImage, String> {
    let mut r = OffscreenRenderer::new(ctx, plan).map_err(|e| e.to_string())?;
    r.render(phi).map_err(|e| e.to_string())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn any_plan_renders_or_is_refused(plan in plan(), phi in number(0.0, 1.0)) {
        let (w, h) = plan.size();
        match CpuFace::new(&plan) {
            Ok(face) => {
                let out = face.render(phi);
                prop_assert_eq!(out.dimensions(), (w, h));
                let direct = cpu::render_direct(&plan, phi).unwrap();
                prop_assert_eq!(direct.dimensions(), (w, h));
            }
            Err(e) => {
                // The unbaked reference refuses it as well, in the same words.
                let direct = cpu::render_direct(&plan, phi).err().map(|e| e.to_string());
                prop_assert_eq!(direct, Some(e.to_string()));
            }
        }
    }
}

/// The GPU checks a plan exactly as the CPU does: the same plans are refused with the same
/// messages (on 64 random plans, one device).
#[test]
fn the_gpu_refuses_what_the_cpu_refuses() {
    let Some(ctx) = context_for_tests() else { return };
    let mut runner = proptest::test_runner::TestRunner::new(ProptestConfig::with_cases(64));
    let (refused, drawn) = (std::cell::Cell::new(0), std::cell::Cell::new(0));
    runner
        .run(&(plan(), 0.0f32..1.0), |(plan, phi)| {
            let cpu = CpuFace::new(&plan).map(|f| f.render(phi));
            let gpu = gpu_frame(&ctx, &plan, phi);
            match (&cpu, &gpu) {
                (Err(c), Err(g)) => {
                    prop_assert_eq!(&c.to_string(), g);
                    refused.set(refused.get() + 1);
                }
                (Ok(c), Ok(g)) => {
                    prop_assert_eq!(c.dimensions(), g.dimensions());
                    drawn.set(drawn.get() + 1);
                }
                _ => prop_assert!(false, "CPU {:?} but GPU {:?}", cpu.err(), gpu.err()),
            }
            Ok(())
        })
        .unwrap();
    // Both kinds occur, or the comparison would show nothing.
    let (refused, drawn) = (refused.get(), drawn.get());
    assert!(refused > 5 && drawn > 5, "{refused} refused, {drawn} drawn");
}

/// The checks name the problem: an empty target, a short array, a triangle past the vertices.
#[test]
fn refusals_name_the_problem() {
    let good = test_plan::test_plan(16, 12);
    assert!(cpu::render(&good, 0.5).is_ok());
    let mut empty = good.clone();
    empty.target = RgbaImage::new(0, 12);
    let e = cpu::render(&empty, 0.5).unwrap_err().to_string();
    assert_eq!(e, "the target image is 0×12: it has no pixels");
    let mut short = good.clone();
    short.pos1.pop();
    let e = cpu::render(&short, 0.5).unwrap_err().to_string();
    assert_eq!(
        e,
        format!(
            "the plan's pos1 has {} vertices, its mesh has {}",
            short.pos1.len(),
            short.pos0.len()
        )
    );
    let mut past = good.clone();
    let n = past.mesh.mask.len() as u32;
    past.mesh.triangles[0] = [0, 1, n];
    let e = cpu::render_direct(&past, 0.5).unwrap_err().to_string();
    assert_eq!(e, format!("triangle 0 [0, 1, {n}] names a vertex past the mesh's {n}"));
    let mut no_mouth = good;
    no_mouth.mouth = Some(MouthInterior {
        triangles: vec![0],
        fill: MouthFill::Sample { image: RgbaImage::new(3, 0), gain: [1.0; 3] },
        opens_at: 0.5,
    });
    let e = CpuFace::new(&no_mouth).unwrap_err().to_string();
    assert_eq!(e, "the sample mouth image is 3×0: it has no pixels");
}
