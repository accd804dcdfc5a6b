//! The viewer (`src/viewer/`): egui_kittest harness tests drawn by egui-wgpu on lavapipe, with
//! state set through the app (not timed input), and an end-to-end run of the real binary under
//! Xvfb.
//!
//! Without an adapter (or without Xvfb, for the end-to-end test) the tests skip loudly, unless
//! `FACEFUSE_REQUIRE_GPU=1`, where they fail. Snapshots: `UPDATE_SNAPSHOTS=1` refreshes
//! tests/snapshots/viewer_default.png.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Arc;

use egui_kittest::kittest::Queryable as _;
use egui_kittest::{Harness, SnapshotOptions};
use facefuse::expression::Expression;
use facefuse::plan::Method;
use facefuse::render::{REQUIRE_GPU_ENV, WindowGpu, context_for_tests};
use facefuse::viewer::{Session, TargetKey, ViewState, Viewer};
use image::{GenericImageView as _, RgbaImage};

/// Harness window size, points (= pixels: pixels_per_point 1). Big enough for the side panel
/// and a face of about 400 pixels.
const WINDOW: [f32; 2] = [760.0, 520.0];
/// The snapshot's window: small, so that the committed PNG stays small.
const SNAPSHOT_WINDOW: [f32; 2] = [640.0, 420.0];

fn required() -> bool {
    std::env::var(REQUIRE_GPU_ENV).is_ok_and(|v| v == "1")
}

/// A render state on the harness's preferred adapter (lavapipe where present), or `None` with a
/// loud message (a failure when the GPU is required).
fn render_state() -> Option<egui_wgpu::RenderState> {
    // `create_render_state` panics without an adapter: ask facefuse's own probe first, which
    // skips or fails as the environment asks.
    context_for_tests()?;
    Some(egui_kittest::wgpu::create_render_state(
        egui_kittest::wgpu::default_wgpu_setup(),
        egui_wgpu::RendererOptions::PREDICTABLE,
    ))
}

fn harness_with(state: ViewState, size: [f32; 2]) -> Option<Harness<'static, Viewer>> {
    harness_on(Session::builtin().unwrap(), state, size)
}

fn harness_on(
    session: Session,
    state: ViewState,
    size: [f32; 2],
) -> Option<Harness<'static, Viewer>> {
    Some(harness_in(render_state()?, session, state, size))
}

/// [`harness_on`] in the window of render state `rs`.
fn harness_in(
    rs: egui_wgpu::RenderState,
    session: Session,
    state: ViewState,
    size: [f32; 2],
) -> Harness<'static, Viewer> {
    let mut viewer = Viewer::new(WindowGpu::new(rs.clone()), session, state);
    viewer.show_timings(false);
    Harness::builder()
        .with_size(size)
        .with_pixels_per_point(1.0)
        .renderer(egui_kittest::wgpu::WgpuTestRenderer::from_render_state(rs))
        .build_ui_state(|ui, viewer: &mut Viewer| viewer.ui(ui), viewer)
}

/// The viewer's data on `dataset`, with a model trained on it and the new face at 256².
fn session_of(dataset: facefuse::dataset::Dataset) -> Session {
    let model = facefuse::model::Model::train(
        &dataset.training_subjects(),
        &facefuse::model::TrainOptions::default(),
    )
    .unwrap();
    Session::new(dataset, model, 256)
}

fn harness() -> Option<Harness<'static, Viewer>> {
    harness_with(ViewState::default(), WINDOW)
}

/// Steps until every plan asked for is built (on the viewer's worker threads) and egui has
/// settled.
fn settle(h: &mut Harness<'_, Viewer>) {
    let start = std::time::Instant::now();
    loop {
        // While plans arrive from the workers the viewer asks for repaints; under load that can
        // take more than `run`'s step limit, which is no failure here. The last `run` must settle.
        let _ = h.try_run();
        if !h.state().is_building() {
            break;
        }
        assert!(start.elapsed().as_secs() < 300, "plans still building after 5 minutes");
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    h.run();
}

/// Steps until the export in progress has finished (on its worker thread), however long that
/// takes a loaded machine: the state is waited for, with a limit only against a hang.
fn finish_export(h: &mut Harness<'_, Viewer>) {
    let start = std::time::Instant::now();
    while h.state().export_job().is_some() {
        h.step();
        assert!(start.elapsed().as_secs() < 300, "the export still runs after 5 minutes");
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
}

fn frame(h: &mut Harness<'_, Viewer>) -> RgbaImage {
    settle(h);
    h.render().expect("render")
}

/// The face rectangle in whole pixels, shrunk by a pixel against edge rounding.
fn face_box(h: &Harness<'_, Viewer>, i: usize) -> (u32, u32, u32, u32) {
    let r = h.state().face_rects()[i];
    (r.min.x as u32 + 1, r.min.y as u32 + 1, r.max.x as u32 - 1, r.max.y as u32 - 1)
}

fn differs(a: &RgbaImage, b: &RgbaImage, x: u32, y: u32, tol: u8) -> bool {
    let (p, q) = (a.get_pixel(x, y), b.get_pixel(x, y));
    (0..3).any(|k| p[k].abs_diff(q[k]) > tol)
}

/// Pixels of `a` and `b` that differ by more than `tol` in the box.
fn count_diff(
    a: &RgbaImage,
    b: &RgbaImage,
    (x0, y0, x1, y1): (u32, u32, u32, u32),
    tol: u8,
) -> usize {
    (y0..y1)
        .flat_map(|y| (x0..x1).map(move |x| (x, y)))
        .filter(|&(x, y)| differs(a, b, x, y, tol))
        .count()
}

/// Two renders of the same scene on lavapipe agree to the byte; 2 levels leave room for a
/// driver that dithers or rounds differently between frames.
const SAME: u8 = 2;

#[test]
fn moving_phi_changes_the_face_and_only_the_face() {
    let Some(mut h) = harness() else { return };
    h.state_mut().state.phi = 0.0;
    let at0 = frame(&mut h);
    h.state_mut().state.phi = 1.0;
    let at1 = frame(&mut h);
    let face = face_box(&h, 0);
    let (plan, info) = h.state().main_plan().unwrap();
    let (w, hgt) = plan.size();
    let scale = (face.2 - face.0 + 2) as f32 / w as f32;

    // The face moves: a smile changes thousands of pixels.
    let changed = count_diff(&at0, &at1, face, SAME);
    assert!(changed > 2_000, "only {changed} face pixels changed between φ = 0 and 1");

    // Outside the ring nothing changes. The ring encloses the landmarks with a margin of about a
    // fifth of the face and the forehead up to 0.6 of its height above the brows (docs/design.md
    // "Mesh"); this box is wider still, so any change outside it is a bug.
    let (lo0, hi0) = info.shapes.at(0.0).bounds().unwrap();
    let (lo1, hi1) = info.shapes.at(1.0).bounds().unwrap();
    let (lo, hi) = (lo0.min(lo1), hi0.max(hi1));
    let size = hi - lo;
    let (bx0, bx1) = (lo.x - 0.4 * size.x, hi.x + 0.4 * size.x);
    let (by0, by1) = (lo.y - 1.0 * size.y, hi.y + 0.4 * size.y);
    let mut outside = 0;
    let mut checked = 0;
    for y in face.1..face.3 {
        for x in face.0..face.2 {
            let ix = (x - face.0 + 1) as f32 / scale - 0.5;
            let iy = (y - face.1 + 1) as f32 / scale - 0.5;
            if ix < bx0 || ix > bx1 || iy < by0 || iy > by1 {
                checked += 1;
                outside += usize::from(differs(&at0, &at1, x, y, SAME));
            }
        }
    }
    assert!(checked > 1_000, "the test box left only {checked} pixels outside ({w}×{hgt})");
    assert_eq!(outside, 0, "{outside} of {checked} pixels far outside the face changed");

    // The controls do not move with φ (the side panel, left of the face area).
    let panel = (0, 0, 280, WINDOW[1] as u32 - 60);
    assert_eq!(count_diff(&at0, &at1, panel, SAME), 0, "the side panel changed with φ");
}

#[test]
fn changing_the_expression_changes_the_sample_images() {
    let Some(mut h) = harness() else { return };
    let before = frame(&mut h);
    let (plan, info) = h.state().main_plan().unwrap();
    let (happy_a2, happy_info) = (plan.sample_expression.clone(), info.clone());
    assert_eq!(happy_info.expression, Expression::Happy);
    assert!(happy_info.sample.is_some() && happy_info.distance.is_some());

    h.state_mut().state.expression = Expression::Surprise;
    let after = frame(&mut h);
    let (plan, info) = h.state().main_plan().unwrap();
    assert_eq!(info.expression, Expression::Surprise);
    // Paper eq. (5) picks the sample by *neutral* shape, so the subject may stay; its expression
    // image A' (and with it the ratio image) must be the surprise one.
    assert_ne!(plan.sample_expression, happy_a2, "A' did not change with the expression");
    assert_ne!(info.shapes.at(1.0).points, happy_info.shapes.at(1.0).points);
    let nearest = info.distance.unwrap();
    // Keys 1–6 pick the expression too.
    h.key_press(egui::Key::Num1);
    settle(&mut h);
    assert_eq!(h.state().state.expression, Expression::Anger);
    assert_eq!(h.state().main_plan().unwrap().1.expression, Expression::Anger);
    h.state_mut().state.expression = Expression::Surprise;
    assert!(count_diff(&before, &after, face_box(&h, 0), SAME) > 2_000);

    // Picking another subject as the sample rebuilds with its images and its own d_i.
    let other = h
        .state()
        .main_plan()
        .map(|(_, i)| i.sample.clone().unwrap())
        .map(|id| if id == "s000" { "s001" } else { "s000" })
        .unwrap();
    h.state_mut().state.sample = facefuse::viewer::SampleKey::Subject(other.to_string());
    let _ = frame(&mut h);
    let (_, picked) = h.state().main_plan().unwrap();
    assert_eq!(picked.sample.as_deref(), Some(other));
    assert!(picked.distance.unwrap() >= nearest, "the nearest sample is not nearest");
}

#[test]
fn the_method_switch_changes_the_output() {
    let Some(mut h) = harness() else { return };
    let fusion = frame(&mut h);
    let face = face_box(&h, 0);
    for method in [Method::Warp, Method::Eri, Method::Linear] {
        h.state_mut().state.method = method;
        let other = frame(&mut h);
        assert_eq!(h.state().main_plan().unwrap().1.method, method);
        let changed = count_diff(&fusion, &other, face, SAME);
        assert!(changed > 300, "{method} differs from fusion in only {changed} pixels");
    }
    // warp has no ratio image, so no sample.
    h.state_mut().state.method = Method::Warp;
    let _ = frame(&mut h);
    assert_eq!(h.state().main_plan().unwrap().1.sample, None);
}

#[test]
fn side_by_side_and_demo_draw_every_face() {
    let Some(mut h) = harness() else { return };
    h.state_mut().state.compare = Some(Method::Eri);
    let img = frame(&mut h);
    assert_eq!(h.state().face_rects().len(), 2);
    assert_eq!(h.state().compare_plan().unwrap().1.method, Method::Eri);
    let (a, b) = (face_box(&h, 0), face_box(&h, 1));
    assert!(a.2 <= b.0, "the two faces overlap");
    // Same φ, different method: the two faces differ, the backgrounds agree.
    let left =
        img.view(a.0, a.1, (a.2 - a.0).min(b.2 - b.0), (a.3 - a.1).min(b.3 - b.1)).to_image();
    let right = img.view(b.0, b.1, left.width(), left.height()).to_image();
    let all = (0, 0, left.width(), left.height());
    assert!(count_diff(&left, &right, all, 8) > 300, "fusion and eri look the same");

    h.state_mut().state.compare = None;
    h.state_mut().state.demo = true;
    h.state_mut().state.phi = 0.0;
    let neutral = frame(&mut h);
    assert_eq!(h.state().face_rects().len(), 6);
    h.state_mut().state.phi = 1.0;
    let full = frame(&mut h);
    // One slider drives all six.
    for i in 0..6 {
        let changed = count_diff(&neutral, &full, face_box(&h, i), SAME);
        assert!(changed > 100, "demo cell {i} did not move with φ ({changed} pixels)");
    }
}

/// The mix mode draws one face from the six sliders: one expression alone is that expression's
/// face at the same φ, a second one changes it, and φ = 0 is the photo.
#[test]
fn the_mix_mode_draws_one_face_from_the_sliders() {
    let Some(mut h) = harness() else { return };
    h.state_mut().state.phi = 0.8;
    let single = frame(&mut h);
    let face = face_box(&h, 0);
    let mut happy = [0.0; 7];
    happy[3] = 1.0;
    h.state_mut().state.mix = Some(happy);
    let alone = frame(&mut h);
    assert_eq!(h.state().face_rects().len(), 1);
    assert_eq!(face_box(&h, 0), face);
    assert_eq!(count_diff(&single, &alone, face, SAME), 0, "happy alone in the mix is not happy");
    let mut both = happy;
    both[5] = 0.7;
    h.state_mut().state.mix = Some(both);
    let mixed = frame(&mut h);
    let changed = count_diff(&alone, &mixed, face, SAME);
    assert!(changed > 500, "adding surprise changed only {changed} pixels");
    h.state_mut().state.phi = 0.0;
    let photo = frame(&mut h);
    h.state_mut().state.mix = None;
    let neutral = frame(&mut h);
    assert_eq!(count_diff(&photo, &neutral, face, SAME), 0, "the mix at φ = 0 is not the photo");
}

/// A dropped file, as eframe hands them to egui.
#[derive(Debug)]
struct Dropped(PathBuf);

impl egui::DroppedFile for Dropped {
    fn path(&self) -> &Path {
        &self.0
    }
    fn bytes(&self) -> Result<Vec<u8>, String> {
        std::fs::read(&self.0).map_err(|e| e.to_string())
    }
}

#[test]
fn a_bad_file_shows_an_error_and_keeps_the_face() {
    let Some(mut h) = harness() else { return };
    let before = frame(&mut h);
    let face = face_box(&h, 0);
    let dir = tempfile::tempdir().unwrap();
    let bad_image = dir.path().join("broken.png");
    std::fs::write(&bad_image, b"this is not a PNG").unwrap();
    let pts = dir.path().join("broken.pts");
    std::fs::write(&pts, "version: 1\nn_points: 2\n{\n1 1\n2 2\n}\n").unwrap();

    // Dropped together, as a user would drop them.
    h.input_mut().dropped_files =
        vec![Arc::new(Dropped(bad_image.clone())), Arc::new(Dropped(pts.clone()))];
    let after = frame(&mut h);
    let message = h.state().message().cloned().expect("a message");
    assert!(message.error, "not shown as an error: {}", message.text);
    assert!(message.text.contains("broken.png"), "{}", message.text);
    assert!(h.query_by_label_contains("broken.png").is_some(), "no error label in the window");
    assert_eq!(h.state().state.target, TargetKey::NewFace);
    assert_eq!(face_box(&h, 0), face, "the face moved");
    assert_eq!(count_diff(&before, &after, face, SAME), 0, "the face changed");

    // A readable image whose landmarks are too few: the landmark problem is named.
    let good_image = dir.path().join("face.png");
    RgbaImage::from_pixel(64, 64, image::Rgba([200, 150, 120, 255])).save(&good_image).unwrap();
    h.state_mut().open_target(&good_image, &pts);
    let _ = frame(&mut h);
    assert!(h.query_by_label_contains("68").is_some(), "{:?}", h.state().message());
    assert_eq!(h.state().state.target, TargetKey::NewFace);
}

/// A face opened from files is read on a worker thread, then becomes the target.
#[test]
fn an_opened_face_becomes_the_target() {
    let Some(mut h) = harness() else { return };
    let before = frame(&mut h);
    let dir = tempfile::tempdir().unwrap();
    let person = facefuse::generator::subject(7, 3);
    let image = dir.path().join("visitor.png");
    person.render(None, 200).save(&image).unwrap();
    let pts = dir.path().join("visitor.pts");
    let origin = facefuse::landmarks::pts::Origin::OneBased;
    facefuse::landmarks::write(&pts, &person.landmarks_at(None, 200), origin).unwrap();

    h.state_mut().open_target(&image, &pts);
    assert!(h.state().is_building(), "nothing under way");
    let after = frame(&mut h);
    assert_eq!(h.state().state.target, TargetKey::File(0));
    let message = h.state().message().cloned().expect("a message");
    assert_eq!((message.text.as_str(), message.error), ("opened visitor", false));
    let (plan, info) = h.state().main_plan().unwrap();
    assert_eq!(plan.size(), (200, 200));
    assert!(info.sample.is_some());
    let face = face_box(&h, 0);
    assert!(count_diff(&before, &after, face, SAME) > 2_000, "the new face is not shown");
}

#[test]
fn exporting_writes_the_sequence_in_the_background() {
    let Some(mut h) = harness() else { return };
    let _ = frame(&mut h);
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("seq");
    let ctx = h.ctx.clone();
    h.state_mut().export_to(&ctx, out.clone(), 4, false);
    assert!(h.state().export_job().is_some());
    finish_export(&mut h);
    let message = h.state().message().cloned().expect("an outcome");
    assert!(!message.error, "{}", message.text);
    let names: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names.len(), 6, "{names:?}"); // 4 frames, sheet, gif
    assert!(names.iter().any(|n| n.ends_with("_phi1.000.png")), "{names:?}");
    let first = image::open(out.join("s080_happy_fusion_phi0.000.png")).unwrap();
    assert_eq!(first.width(), 256);
}

/// The mix mode's keyframes export as a timeline: a frame per 1/fps, the first the photo, the
/// one at a keyframe the mix of that keyframe as the window shows it.
#[test]
fn keyframes_export_from_the_mix_mode() {
    use facefuse::expression::Expression;
    use facefuse::timeline::Ease;
    let Some(mut h) = harness() else { return };
    h.state_mut().state.mix = Some([0.0; 7]);
    let _ = frame(&mut h);
    let keys = h.state_mut().keyframes();
    keys.fps = 10.0;
    keys.insert(0.0, &[], Ease::Linear);
    keys.insert(1.0, &[(Expression::Happy, 0.8)], Ease::EaseInOut);
    keys.insert(2.0, &[(Expression::Surprise, 1.0), (Expression::Happy, 0.3)], Ease::Linear);
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("keys");
    let ctx = h.ctx.clone();
    h.state_mut().export_keyframes(&ctx, out.clone(), false);
    assert!(h.state().export_job().is_some());
    finish_export(&mut h);
    let message = h.state().message().cloned().expect("an outcome");
    assert!(!message.error, "{}", message.text);
    let mut names: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    // 21 frames, the GIF and the sheet, as `facefuse export --timeline` writes them.
    assert_eq!(names.len(), 23, "{names:?}");
    assert_eq!(names[0], "s080_timeline_fusion.gif");
    assert_eq!(names[22], "s080_timeline_fusion_sheet.png");
    names.retain(|n| n.contains("_f0"));
    assert_eq!(names[0], "s080_timeline_fusion_f00000.png");
    let read = |i: usize| image::open(out.join(&names[i])).unwrap().into_rgba8();
    // Frame 0 is the photo; frame 10, at the second keyframe, is happy at 0.8 (the main plan),
    // within the GPU/CPU tolerance of its CPU reference.
    let (plan, _) = h.state().main_plan().unwrap();
    assert_eq!(read(0), plan.target);
    let want = facefuse::render::cpu::render(plan, 0.8).unwrap();
    let got = read(10);
    let sum: u64 =
        got.as_raw().iter().zip(want.as_raw()).map(|(a, b)| u64::from(a.abs_diff(*b))).sum();
    let mean = sum as f64 / got.as_raw().len() as f64;
    assert!(mean <= 0.5, "frame 10 is {mean} codes from happy at 0.8");
    assert_ne!(read(5), read(10));
    assert_ne!(read(10), read(20));
}

/// Plans are built on worker threads: while one is under way the window goes on with the old
/// face and says what is coming; then the new one takes its place.
#[test]
fn a_new_plan_builds_while_the_old_face_stays() {
    let Some(mut h) = harness() else { return };
    let happy = frame(&mut h);
    h.state_mut().state.expression = Expression::Surprise;
    h.step();
    assert!(h.state().is_building());
    assert_eq!(h.state().main_plan().unwrap().1.expression, Expression::Happy);
    assert!(
        h.query_by_label_contains("· surprise · fusion…").is_some(),
        "the window does not say what is coming"
    );
    let during = h.render().unwrap();
    let face = face_box(&h, 0);
    assert_eq!(count_diff(&happy, &during, face, 0), 0, "the old face changed while building");
    let surprise = frame(&mut h);
    assert_eq!(h.state().main_plan().unwrap().1.expression, Expression::Surprise);
    assert!(count_diff(&happy, &surprise, face, SAME) > 2_000);
    assert!(h.query_by_label_contains("building").is_none());
}

/// Going back to a plan built lately shows it at once, without building it again.
#[test]
fn going_back_to_a_recent_plan_is_instant() {
    let Some(mut h) = harness() else { return };
    let happy = frame(&mut h);
    h.state_mut().state.expression = Expression::Surprise;
    let _ = frame(&mut h);
    h.state_mut().state.method = Method::Eri;
    let _ = frame(&mut h);
    h.state_mut().state.expression = Expression::Happy;
    h.state_mut().state.method = Method::Fusion;
    h.step();
    assert!(!h.state().is_building(), "the happy plan is built again");
    let (_, info) = h.state().main_plan().unwrap();
    assert_eq!((info.expression, info.method), (Expression::Happy, Method::Fusion));
    let again = frame(&mut h);
    assert_eq!(count_diff(&happy, &again, face_box(&h, 0), 0), 0, "not the same face");
}

/// A plan that cannot be built is asked for once, not every frame: a dataset without fear
/// leaves the demo's fear cell empty, says so, and the viewer comes to rest.
#[test]
fn a_failing_demo_cell_is_reported_once() {
    let mut dataset = facefuse::dataset::Dataset::builtin();
    for s in &mut dataset.subjects {
        s.expressions.remove(&Expression::Fear);
    }
    let state = ViewState { demo: true, ..ViewState::default() };
    let Some(mut h) = harness_on(session_of(dataset), state, WINDOW) else { return };
    settle(&mut h);
    h.run_steps(5);
    assert!(!h.state().is_building(), "the failed cell is asked for again");
    let message = h.state().message().cloned().expect("a message");
    assert!(message.error && message.text.starts_with("demo, fear: "), "{}", message.text);
    assert_eq!(h.state().face_rects().len(), 5, "five expressions drawn");
}

/// A face whose first plan fails is still shown: the photo itself (φ = 0) under the reason, not
/// an empty window.
#[test]
fn a_face_whose_plan_fails_shows_the_photo_and_the_reason() {
    let mut dataset = facefuse::dataset::Dataset::builtin();
    for s in &mut dataset.subjects {
        s.expressions.remove(&Expression::Fear);
    }
    let state = ViewState { expression: Expression::Fear, ..ViewState::default() };
    let Some(mut h) = harness_on(session_of(dataset), state, WINDOW) else { return };
    let shown = frame(&mut h);
    let message = h.state().message().cloned().expect("a message");
    assert!(message.error && message.text.contains("fear"), "{}", message.text);
    let faces = shown.pixels().filter(|p| skin(p)).count();
    let total = (shown.width() * shown.height()) as usize;
    assert!(faces > total / 20, "only {faces} of {total} pixels show the face");
}

/// The side panel shown from its cache is the side panel egui draws, pixel for pixel, and the
/// cache follows a change of the controls (the expression buttons' highlight).
#[test]
fn the_cached_side_panel_looks_as_drawn_and_follows_changes() {
    let (Some(mut cached), Some(mut drawn)) = (harness(), harness()) else { return };
    drawn.state_mut().cache_controls(false);
    let window = (0, 0, WINDOW[0] as u32, WINDOW[1] as u32);
    for expression in [Expression::Happy, Expression::Fear] {
        let before = cached.state().controls_cache_stats();
        for h in [&mut cached, &mut drawn] {
            h.state_mut().state.expression = expression;
            // The cache renders on the second frame that paints the panel the same.
            settle(h);
            h.run_steps(1);
        }
        // Steady frames are shown from the texture, and nothing is rendered again.
        let settled = cached.state().controls_cache_stats();
        cached.run_steps(3);
        drawn.run_steps(3);
        let stats = cached.state().controls_cache_stats();
        assert!(settled.rendered > before.rendered, "{expression}: the cache did not follow");
        assert_eq!(stats.rendered, settled.rendered, "{expression}: rendered while steady");
        assert_eq!(stats.shown, settled.shown + 3, "{expression}: steady frames not cached");
        let (a, b) = (cached.render().unwrap(), drawn.render().unwrap());
        // The harness leaves a border of the window transparent, where a real window shows its
        // clear colour (which the cache is drawn over): compared where the harness drew.
        let differing = (0..window.3)
            .flat_map(|y| (0..window.2).map(move |x| (x, y)))
            .filter(|&(x, y)| b.get_pixel(x, y)[3] == 255 && differs(&a, &b, x, y, 0))
            .count();
        assert_eq!(differing, 0, "{expression}: cached and drawn differ");
        // The panel is really there (not both blank): text and buttons over the background.
        let panel = (0, 0, 280, WINDOW[1] as u32);
        let blank = RgbaImage::from_pixel(WINDOW[0] as u32, WINDOW[1] as u32, *a.get_pixel(2, 2));
        assert!(count_diff(&a, &blank, panel, 10) > 5_000, "{expression}: no controls drawn");
    }
    assert_eq!(drawn.state().controls_cache_stats(), Default::default());
}

/// A photo larger than the window: *fit face* zooms the main face onto its landmarks, the
/// window shows the face's own pixels magnified (the CPU reference's, at the same place), and
/// *whole photo* fits it again.
#[test]
fn the_main_face_zooms_onto_its_landmarks() {
    let Some(mut h) = harness() else { return };
    let person = facefuse::generator::subject(facefuse::generator::BUILTIN_SEED, 81);
    let pose = facefuse::generator::Pose {
        scale: 0.8,
        offset: glam::Vec2::new(200.0, 60.0),
        canvas: (1280, 720),
        ..Default::default()
    };
    let (image, landmarks) = person.render_posed(None, &pose);
    let target = facefuse::plan::Target { id: None, image, landmarks: landmarks.clone() };
    h.state_mut().add_target("wide photo".into(), target, None);
    settle(&mut h);
    let cell = h.state().face_rects()[0];
    let fitted = cell.width() / 1280.0;
    assert_eq!(h.state().face_scale(), None);
    h.state_mut().zoom_to_face(1.0);
    let shot = frame(&mut h);
    let scale = h.state().face_scale().expect("not zoomed");
    assert!(scale > 3.0 * fitted, "zoom {scale} against the fitted {fitted}");
    assert_eq!(h.state().face_rects()[0], cell, "the face's cell moved");

    // The cell's centre shows the middle of the landmarks' box: compare a patch there with the
    // CPU reference's pixels under it.
    let (plan, _) = h.state().main_plan().unwrap();
    let reference = facefuse::render::cpu::render(plan, 1.0).unwrap();
    let (lo, hi) = landmarks.bounds().unwrap();
    let middle = (lo + hi + glam::Vec2::ONE) / 2.0;
    let c = cell.center();
    // Mean colour of a square of `side` around `at` in `img`.
    let mean = |img: &RgbaImage, at: glam::Vec2, side: f32| {
        let (x0, y0) = ((at.x - side / 2.0) as u32, (at.y - side / 2.0) as u32);
        let n = side.max(1.0) as u32;
        let mut sum = [0.0f64; 3];
        for (x, y) in (y0..y0 + n).flat_map(|y| (x0..x0 + n).map(move |x| (x, y))) {
            let p = img.get_pixel(x, y);
            (0..3).for_each(|k| sum[k] += f64::from(p[k]));
        }
        sum.map(|v| v / f64::from(n * n))
    };
    // Each quarter of the cell against the photo's pixels under it: a wrong zoom or centre
    // shifts the features between quarters by tens of levels.
    let quarter = glam::Vec2::new(cell.width(), cell.height()) / 4.0;
    let side = quarter.x.min(quarter.y) * 1.6;
    let mut worst = 0.0f64;
    for (sx, sy) in [(-1.0, -1.0), (1.0, -1.0), (-1.0, 1.0), (1.0, 1.0)] {
        let d = quarter * glam::Vec2::new(sx, sy);
        let window = mean(&shot, glam::Vec2::new(c.x, c.y) + d, side);
        let cpu = mean(&reference, middle - glam::Vec2::splat(0.5) + d / scale, side / scale);
        worst = (0..3).map(|k| (window[k] - cpu[k]).abs()).fold(worst, f64::max);
    }
    // The same patches, magnified by the blit's bilinear filter on one side and read as
    // whole texels on the other: a few levels.
    assert!(worst <= 4.0, "the zoomed window differs from the photo under it by {worst:.1}");
    let whole = {
        h.state_mut().zoom_whole();
        frame(&mut h)
    };
    assert_eq!(h.state().face_scale(), None);
    assert!(count_diff(&shot, &whole, face_box(&h, 0), SAME) > 10_000, "zoom changed nothing");

    // The wheel over the face zooms it in, about the pointer.
    h.hover_at(cell.center());
    h.event(egui::Event::MouseWheel {
        unit: egui::MouseWheelUnit::Point,
        delta: egui::vec2(0.0, 120.0),
        phase: egui::TouchPhase::Move,
        source: egui::MouseWheelSource::Unknown,
        modifiers: egui::Modifiers::NONE,
    });
    settle(&mut h);
    let wheel = h.state().face_scale().expect("the wheel did not zoom");
    assert!(wheel > 1.3 * fitted, "zoom {wheel} against the fitted {fitted}");

    // On a GPU whose textures are smaller than the photo, the editor shows it shrunk (egui
    // asserts a texture's size; wgpu refuses one past its limit).
    h.input_mut().max_texture_side = Some(1024);
    assert!(h.state_mut().edit_landmarks());
    let editor = frame(&mut h);
    let area = h.state().landmark_area().unwrap();
    let (cx, cy) = (area.center().x as u32, area.center().y as u32);
    let patch: Vec<_> =
        (cy - 30..cy + 30).flat_map(|y| (cx - 30..cx + 30).map(move |x| (x, y))).collect();
    let skinned = patch.iter().filter(|&&(x, y)| skin(editor.get_pixel(x, y))).count();
    assert!(skinned * 2 > patch.len(), "no face in the editor: {skinned} of {} skin", patch.len());
}

/// The landmark editor, driven by the pointer: a point dragged moves by the pointer's path and
/// is held as placed by hand, its neighbours follow, the preview is rebuilt on the edited face,
/// Ctrl+Z puts the points back, and the file saved reads back.
#[test]
fn the_landmark_editor_drags_pins_undoes_and_saves() {
    let Some(mut h) = harness() else { return };
    settle(&mut h);
    assert!(h.state_mut().edit_landmarks(), "no face to edit");
    settle(&mut h);
    let editor = h.state().landmark_editor().unwrap();
    let before = editor.points().clone();
    let view = editor.view;
    let area = h.state().landmark_area().unwrap();
    // "Fit face" zoom: the new face's 256 pixels are shown larger than in the plain view.
    assert!(view.scale > 1.0, "zoom {}", view.scale);
    let screen = |p: glam::Vec2| {
        let s = view.to_screen(p);
        area.center() + egui::vec2(s.x, s.y)
    };
    // The chin (point 8) down by 24 points, in steps, as a hand would.
    let from = screen(before.points[8]);
    h.hover_at(from);
    h.run();
    h.drag_at(from);
    h.run();
    for k in 1..=6 {
        h.hover_at(from + egui::vec2(0.0, 4.0 * k as f32));
        h.run();
    }
    h.drop_at(from + egui::vec2(0.0, 24.0));
    settle(&mut h);
    let editor = h.state().landmark_editor().unwrap();
    let after = editor.points().clone();
    let moved = after.points[8] - before.points[8];
    let expected = 24.0 / view.scale;
    assert!(moved.x.abs() < 0.01 && (moved.y - expected).abs() < 0.05, "{moved} vs {expected}");
    assert!(editor.pinned()[8] && editor.pinned().iter().filter(|&&p| p).count() == 1);
    let jaw = after.points[7].y - before.points[7].y;
    assert!(jaw > 0.5 && jaw < expected, "point 7 moved {jaw} with the chin's {expected}");
    assert_eq!(h.state().state.target, TargetKey::Edited(1));
    let (_, info) = h.state().main_plan().unwrap();
    let neutral = info.shapes.at(0.0);
    assert!((neutral.points[8] - after.points[8]).length() < 1e-3, "the preview is not rebuilt");

    // Ctrl+Z: the points as they were, and the preview on them.
    h.key_press_modifiers(egui::Modifiers::COMMAND, egui::Key::Z);
    settle(&mut h);
    assert_eq!(h.state().landmark_editor().unwrap().points(), &before);
    let (_, info) = h.state().main_plan().unwrap();
    assert!((info.shapes.at(0.0).points[8] - before.points[8]).length() < 1e-3);
    h.key_press_modifiers(egui::Modifiers::COMMAND | egui::Modifiers::SHIFT, egui::Key::Z);
    settle(&mut h);
    assert_eq!(h.state().landmark_editor().unwrap().points(), &after);

    // Saved, read back; saved again without Replace, refused and the file kept.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("edited.pts");
    h.state_mut().save_landmarks(&path, false);
    let message = h.state().message().cloned().unwrap();
    assert_eq!(message.text, format!("saved the landmarks to {}", path.display()));
    let origin = facefuse::landmarks::pts::Origin::OneBased;
    let back = facefuse::landmarks::read(&path, origin).unwrap();
    assert!(back.rmse(&after).unwrap() < 1e-3);
    let written = std::fs::read(&path).unwrap();
    h.state_mut().save_landmarks(&path, false);
    let message = h.state().message().cloned().unwrap();
    assert!(message.error && message.text.contains("exists; Replace overwrites it"), "{message:?}");
    assert_eq!(std::fs::read(&path).unwrap(), written);

    // Fit again: the face mesh in the crop these points set (the session's finder), the chin
    // kept where it was put, and the preview on the result.
    h.state_mut().fit_landmarks_again();
    settle(&mut h);
    let message = h.state().message().cloned().unwrap();
    assert!(!message.error, "{message:?}");
    assert_eq!(message.text, "fitted again: the face mesh about these points");
    let refitted = h.state().landmark_editor().unwrap().points().clone();
    assert!((refitted.points[8] - after.points[8]).length() < 1e-3);
    let (_, info) = h.state().main_plan().unwrap();
    assert!(info.shapes.at(0.0).rmse(&refitted).unwrap() < 1e-3);
}

#[test]
fn snapshot_of_the_default_view() {
    let Some(mut h) = harness_with(ViewState::default(), SNAPSHOT_WINDOW) else { return };
    settle(&mut h);
    // lavapipe against lavapipe is exact; other LLVM versions round text and filtering edges
    // slightly differently, hence a colour threshold and a few hundred pixels of slack (of
    // 269 000).
    let options = SnapshotOptions::new().threshold(2.0).max_failed_pixels(400);
    h.snapshot_options("viewer_default", &options);
}

/// A display for the end-to-end tests: an Xvfb server of their own, stopped on drop.
struct Xvfb {
    child: std::process::Child,
    display: String,
    /// The read end of the server's standard output, held open for the server's life.
    _stdout: std::io::BufReader<std::process::ChildStdout>,
}

impl Drop for Xvfb {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Starts an Xvfb server on a display nobody else holds, once it accepts connections.
///
/// The server picks the display itself (`-displayfd 1`: the first free number, claimed by its
/// lock file, so tests running in parallel threads or processes never share one) and writes the
/// number to its standard output only when it is ready: reading that line waits for the
/// server's state, not for a time. `None` (said loudly) without Xvfb; a failure where the GPU
/// is required, or where the server starts and dies.
fn start_xvfb() -> Option<Xvfb> {
    use std::io::BufRead as _;
    let found = Command::new("sh")
        .args(["-c", "command -v Xvfb"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !found {
        let why = "Xvfb is not installed (Debian: apt-get install xvfb)";
        assert!(!required(), "{REQUIRE_GPU_ENV}=1 but {why}");
        eprintln!("\n*** SKIPPING END-TO-END VIEWER TEST: {why}.\n");
        return None;
    }
    // Its messages go to a file (a pipe nobody reads could fill and stop the server).
    let mut log = tempfile::tempfile().unwrap();
    let mut child = Command::new("Xvfb")
        .args(["-displayfd", "1", "-screen", "0", "1400x900x24", "-nolisten", "tcp"])
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::piped())
        .stderr(log.try_clone().unwrap())
        .spawn()
        .expect("Xvfb is installed but does not start");
    let mut stdout = std::io::BufReader::new(child.stdout.take().expect("Xvfb's standard output"));
    let mut line = String::new();
    let _ = stdout.read_line(&mut line);
    let Ok(n) = line.trim().parse::<u32>() else {
        // The server exited before it was ready: say why.
        use std::io::{Read as _, Seek as _};
        let _ = child.kill();
        let status = child.wait();
        let mut said = String::new();
        let _ = log.rewind().and_then(|()| log.read_to_string(&mut said));
        panic!("Xvfb did not start ({status:?}):\n{said}");
    };
    Some(Xvfb { child, display: format!(":{n}"), _stdout: stdout })
}

/// Whether a pixel looks like the synthetic faces' skin: warm (r > g > b), neither dark nor
/// white.
fn skin(p: &image::Rgba<u8>) -> bool {
    let [r, g, b, _] = p.0.map(u16::from);
    r > 110 && r < 250 && r > g + 15 && g > b && g > 50
}

/// `facefuse view ARGS --screenshot FILE` run under Xvfb: the screenshot, or `None` (said) where
/// no display can be had.
fn screenshot_of_view<S: AsRef<std::ffi::OsStr>>(args: &[S]) -> Option<RgbaImage> {
    let x = start_xvfb()?;
    let dir = tempfile::tempdir().unwrap();
    let shot = dir.path().join("out.png");
    let out = Command::new(env!("CARGO_BIN_EXE_facefuse"))
        .arg("view")
        .args(args)
        .arg("--screenshot")
        .arg(&shot)
        .env("DISPLAY", &x.display)
        .env_remove("WAYLAND_DISPLAY")
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "facefuse view failed:\n{stderr}");
    Some(image::open(&shot).unwrap().to_rgba8())
}

#[test]
fn the_binary_opens_the_viewer_and_screenshots_the_face() {
    if context_for_tests().is_none() {
        return;
    }
    let Some(img) = screenshot_of_view(&["--exit-after-frames", "30"]) else { return };
    assert!(img.width() >= 720 && img.height() >= 480, "{:?}", img.dimensions());
    // The face sits in the middle of the area right of the 290-point side panel.
    let (cx, cy) = (290 + (img.width() - 290) / 2, img.height() / 2);
    let region: Vec<&image::Rgba<u8>> = (cy - 80..cy + 80)
        .flat_map(|y| (cx - 80..cx + 80).map(move |x| (x, y)))
        .map(|(x, y)| img.get_pixel(x, y))
        .collect();
    let skin_share = region.iter().filter(|p| skin(p)).count() as f64 / region.len() as f64;
    assert!(skin_share > 0.4, "only {:.0} % of the centre is skin-coloured", skin_share * 100.0);
    let lum: Vec<f64> = region
        .iter()
        .map(|p| p[0] as f64 * 0.3 + p[1] as f64 * 0.59 + p[2] as f64 * 0.11)
        .collect();
    let mean = lum.iter().sum::<f64>() / lum.len() as f64;
    let var = lum.iter().map(|l| (l - mean).powi(2)).sum::<f64>() / lum.len() as f64;
    // A flat fill has variance 0; eyes, nose and mouth give hundreds.
    assert!(var > 50.0, "the centre is nearly flat (variance {var:.1}): no face drawn");
}

/// `view --edit-landmarks` on the real fixture photo and its landmarks, under Xvfb: the editor
/// shows the photo with its 68 points (green dots on her face), the preview beside it.
#[test]
fn the_binary_opens_the_landmark_editor_on_a_photo() {
    if context_for_tests().is_none() {
        return;
    }
    let fixture = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/astronaut");
    let (image, pts) = (fixture.join("astronaut.png"), fixture.join("astronaut.pts"));
    let args: [&std::ffi::OsStr; 7] = [
        "--edit-landmarks".as_ref(),
        "--exit-after-frames".as_ref(),
        "20".as_ref(),
        "--target".as_ref(),
        image.as_os_str(),
        "--target-landmarks".as_ref(),
        pts.as_os_str(),
    ];
    let Some(img) = screenshot_of_view(&args) else { return };
    // The editor is the left 62 % of the area right of the side panel, the preview the rest.
    let split = 290 + (img.width() - 290) * 62 / 100;
    // The points' fill colour; within 8 levels for the window's sRGB store and the dots'
    // feathered edges (exact inside on lavapipe).
    let point = |p: &image::Rgba<u8>| {
        p[0].abs_diff(90) <= 8 && p[1].abs_diff(230) <= 8 && p[2].abs_diff(120) <= 8
    };
    let count = |x0: u32, x1: u32| {
        (0..img.height())
            .flat_map(|y| (x0..x1).map(move |x| (x, y)))
            .filter(|&(x, y)| point(img.get_pixel(x, y)))
            .count()
    };
    // 68 dots of radius 3 (about 20 pixels of fill each, some overlapping).
    let dots = count(290, split);
    assert!(dots > 68 * 8, "{dots} point-coloured pixels in the editor");
    assert_eq!(count(split, img.width()), 0, "points drawn over the preview");
    // The preview is drawn: her face, not the empty panel.
    let (cx, cy) = ((split + img.width()) / 2, img.height() / 2);
    let varied = (cy - 40..cy + 40).filter(|&y| {
        let (a, b) = (img.get_pixel(cx, y), img.get_pixel(cx, y + 1));
        (0..3).any(|k| a[k].abs_diff(b[k]) > 3)
    });
    assert!(varied.count() > 10, "the preview is flat: no face drawn");
}

/// `view --edit-landmarks` on a photo given without landmarks: they are found and shown in the
/// editor, and nothing is written into the photo's folder (its listing is unchanged).
#[test]
fn the_viewer_finds_a_photo_s_landmarks_without_writing_beside_it() {
    if context_for_tests().is_none() {
        return;
    }
    let folder = tempfile::tempdir().unwrap();
    let photo = folder.path().join("photo.png");
    let fixture = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/astronaut");
    std::fs::copy(fixture.join("astronaut.png"), &photo).unwrap();
    let listing = || {
        let mut names: Vec<_> = std::fs::read_dir(folder.path())
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        names
    };
    let before = listing();
    let args: [&std::ffi::OsStr; 5] = [
        "--edit-landmarks".as_ref(),
        "--exit-after-frames".as_ref(),
        "20".as_ref(),
        "--target".as_ref(),
        photo.as_os_str(),
    ];
    let Some(img) = screenshot_of_view(&args) else { return };
    assert_eq!(listing(), before, "the viewer wrote into the photo's folder");
    let split = 290 + (img.width() - 290) * 62 / 100;
    let point = |p: &image::Rgba<u8>| {
        p[0].abs_diff(90) <= 8 && p[1].abs_diff(230) <= 8 && p[2].abs_diff(120) <= 8
    };
    let dots = (0..img.height())
        .flat_map(|y| (290..split).map(move |x| (x, y)))
        .filter(|&(x, y)| point(img.get_pixel(x, y)))
        .count();
    assert!(dots > 68 * 8, "{dots} point-coloured pixels: the found landmarks are not shown");
}

#[test]
fn without_a_display_the_bare_command_says_how_to_export() {
    let out = Command::new(env!("CARGO_BIN_EXE_facefuse"))
        .env_remove("DISPLAY")
        .env_remove("WAYLAND_DISPLAY")
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("facefuse export --out"), "{stderr}");
    // And `view` itself fails with the same hint, non-zero.
    let out = Command::new(env!("CARGO_BIN_EXE_facefuse"))
        .arg("view")
        .env_remove("DISPLAY")
        .env_remove("WAYLAND_DISPLAY")
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("no display"));
}

/// The window builds one face pipeline, however many faces it shows and however often their
/// plans change: the demo's six faces, their plans switched to another method, then the
/// side-by-side view (a face pipeline compiles WGSL and two pipelines; it used to be built per
/// face and plan).
#[test]
fn the_window_builds_one_face_pipeline_for_all_its_faces() {
    let state = ViewState { demo: true, phi: 1.0, ..ViewState::default() };
    let Some(rs) = render_state() else { return };
    let gpu = WindowGpu::new(rs.clone());
    let mut h = harness_in(rs, Session::builtin().unwrap(), state, WINDOW);
    let fusion = frame(&mut h);
    assert_eq!(h.state().face_rects().len(), 6);
    h.state_mut().state.method = Method::Eri;
    let eri = frame(&mut h);
    assert_eq!(h.state().main_plan().unwrap().1.method, Method::Eri);
    // Six new plans, each drawn.
    for i in 0..6 {
        let changed = count_diff(&fusion, &eri, face_box(&h, i), SAME);
        assert!(changed > 100, "demo cell {i} still shows fusion ({changed} pixels differ)");
    }
    h.state_mut().state.demo = false;
    h.state_mut().state.compare = Some(Method::Warp);
    let _ = frame(&mut h);
    assert_eq!(h.state().compare_plan().unwrap().1.method, Method::Warp);
    assert_eq!(gpu.context().face_pipelines(), 1, "face pipelines built for the window");
}

/// A dataset with contempt (a CK+ import) gets a seventh expression button and key 7.
#[test]
fn contempt_shows_where_the_dataset_has_it() {
    let mut dataset = facefuse::dataset::Dataset::builtin();
    // Contempt faces for every subject: their happy ones stand in (what is drawn does not
    // matter here, only that the model learns an expression the built-in six do not have).
    for s in &mut dataset.subjects {
        let happy = s.expressions[&Expression::Happy].clone();
        s.expressions.insert(Expression::Contempt, happy);
    }
    let session = session_of(dataset);
    assert!(session.model.expressions().contains(&Expression::Contempt));
    let Some(mut h) = harness_on(session, ViewState::default(), WINDOW) else { return };
    settle(&mut h);
    assert!(h.query_by_label("7 contempt").is_some(), "no contempt button");
    h.key_press(egui::Key::Num7);
    settle(&mut h);
    assert_eq!(h.state().state.expression, Expression::Contempt);
    assert_eq!(h.state().main_plan().unwrap().1.expression, Expression::Contempt);
    // The mix mode gets a contempt slider, and contempt moves the mix.
    h.state_mut().state.mix = Some([0.0, 0.0, 0.0, 0.5, 0.0, 0.0, 0.0]);
    let without = frame(&mut h);
    assert!(h.query_by_label("contempt").is_some(), "no contempt slider");
    h.state_mut().state.mix = Some([0.0, 0.0, 0.0, 0.5, 0.0, 0.0, 1.0]);
    let with = frame(&mut h);
    let changed = count_diff(&without, &with, face_box(&h, 0), SAME);
    assert!(changed > 100, "contempt changed {changed} pixels of the mix");
    // The built-in faces have no contempt: no seventh button.
    let Some(mut plain) = harness() else { return };
    settle(&mut plain);
    assert!(plain.query_by_label("7 contempt").is_none());
}

/// The `aam` method in the viewer: its appearance model is trained once and reused, and the
/// plans equal those `plan::build` makes with a freshly trained one.
#[test]
fn aam_plans_match_the_export() {
    let state = ViewState { method: Method::Aam, ..ViewState::default() };
    let Some(mut h) = harness_with(state, WINDOW) else { return };
    let _ = frame(&mut h);
    h.state_mut().state.expression = Expression::Surprise;
    let _ = frame(&mut h);
    let (plan, info) = h.state().main_plan().unwrap();
    assert_eq!((info.method, info.expression), (Method::Aam, Expression::Surprise));
    let session = Session::builtin().unwrap();
    // The default target: the built-in new face at 256².
    let person = facefuse::generator::subject(
        facefuse::generator::BUILTIN_SEED,
        facefuse::generator::BUILTIN_SUBJECTS,
    );
    let target = facefuse::plan::Target {
        id: None,
        image: person.render(None, 256),
        landmarks: person.landmarks_at(None, 256),
    };
    let (fresh, _) = facefuse::plan::planner::build(
        &session.model,
        &session.dataset,
        &target,
        &facefuse::plan::PlanOptions::new(Method::Aam, Expression::Surprise),
    )
    .unwrap();
    assert_eq!(plan.target, fresh.target, "the reconstructed B differs");
    assert_eq!(plan.sample_expression, fresh.sample_expression, "the reconstructed B' differs");
    assert_eq!(plan.pos1, fresh.pos1);
}
