//! The faces the landmark tests find points in (tests/locate.rs, tests/facemesh.rs): the
//! fixture photo with its manual points, held-out built-in faces posed as in photographs, and
//! the error per feature.

#![allow(dead_code)] // each test crate that includes this uses part of it

use std::path::Path;

use facefuse::landmarks::{Shape, pts::Origin};
use image::RgbaImage;

/// `file` of the astronaut fixture (tests/fixtures/astronaut) and its manual 68 points.
pub fn fixture(file: &str) -> (RgbaImage, Shape) {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/astronaut");
    let image = image::open(dir.join(file)).unwrap().into_rgba8();
    (image, facefuse::landmarks::read(&dir.join("astronaut.pts"), Origin::OneBased).unwrap())
}

/// Held-out built-in face `80 + k` (subjects 80 on are never trained on) on an 800×600 canvas,
/// at the k-th of three scales, four places and three rolls, turned `yaw_degrees`; with its
/// true points.
pub fn held_out(k: usize, yaw_degrees: f32) -> (RgbaImage, Shape) {
    let person = facefuse::generator::subject(facefuse::generator::BUILTIN_SEED, 80 + k);
    let pose = facefuse::generator::Pose {
        scale: [1.0, 1.6, 2.3][k % 3],
        rotation: [0.0, 0.12, -0.2][k % 3],
        offset: glam::Vec2::new([0.0, -90.0, 120.0, 40.0][k % 4], [0.0, 60.0, -40.0][k % 3]),
        canvas: (800, 600),
        yaw: yaw_degrees.to_radians(),
    };
    person.render_posed(None, &pose)
}

/// Mean point error over the eye-corner distance, per feature.
pub fn per_feature(found: &Shape, truth: &Shape) -> Vec<(&'static str, f32)> {
    let iod = truth.points[36].distance(truth.points[45]);
    let features =
        [("jaw", 0..17), ("brows", 17..27), ("nose", 27..36), ("eyes", 36..48), ("mouth", 48..68)];
    features
        .into_iter()
        .map(|(name, r)| {
            let n = r.len() as f32;
            let e: f32 = r.map(|i| found.points[i].distance(truth.points[i])).sum();
            (name, e / n / iod)
        })
        .collect()
}
