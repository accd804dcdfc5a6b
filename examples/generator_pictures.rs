//! Pictures of the built-in synthetic faces, and the time the built-in dataset takes to draw:
//! the contact sheet (6 subjects × neutral and the six expressions), one face at 512² in each
//! expression, the paper's figure 5 on the generator's own faces, and a posed raw image with its
//! landmarks in red.
//!
//! `cargo run --release --example generator_pictures -- OUT [FIRST]` writes the pictures into
//! the folder OUT (the subjects from FIRST, default 0) and prints the timing.

#![allow(clippy::unwrap_used, clippy::expect_used)] // a script: a failure is the report

use std::path::PathBuf;

use facefuse::expression::Expression;
use facefuse::generator::{BUILTIN_SEED, Pose, builtin_subjects, subject};
use glam::Vec2;
use image::RgbaImage;

fn main() {
    let Some(out) = std::env::args().nth(1).map(PathBuf::from) else {
        eprintln!("usage: generator_pictures OUT [FIRST]");
        std::process::exit(2);
    };
    std::fs::create_dir_all(&out).unwrap();
    pictures(&out);
    time_builtin();
    println!("wrote the pictures into {}", out.display());
}

fn pictures(out: &std::path::Path) {
    let first: usize = std::env::args().nth(2).and_then(|v| v.parse().ok()).unwrap_or(0);
    let n = 6u32;
    let sz = 192u32;
    let mut sheet = RgbaImage::new(sz * 7, sz * n);
    for i in 0..n {
        let s = subject(BUILTIN_SEED, first + i as usize);
        let mut exprs = vec![None];
        exprs.extend(Expression::ALL.iter().map(|&e| Some((e, 1.0))));
        for (c, e) in exprs.into_iter().enumerate() {
            let img = s.render(e, sz);
            image::imageops::overlay(&mut sheet, &img, (c as u32 * sz) as i64, (i * sz) as i64);
        }
    }
    sheet.save(out.join("synth_sheet.png")).unwrap();
    let s = subject(BUILTIN_SEED, first);
    s.render(None, 512).save(out.join("synth_512.png")).unwrap();
    for e in Expression::ALL {
        s.render(Some((e, 1.0)), 512).save(out.join(format!("synth_512_{e}.png"))).unwrap();
    }
    // The paper's figure 5: φ = 0, 0.2, …, 1 for happy and surprise.
    let mut seq = RgbaImage::new(sz * 6, sz * 2);
    for (r, e) in [Expression::Happy, Expression::Surprise].into_iter().enumerate() {
        for k in 0..6 {
            let img = s.render(Some((e, k as f32 / 5.0)), sz);
            image::imageops::overlay(&mut seq, &img, (k * sz) as i64, (r as u32 * sz) as i64);
        }
    }
    seq.save(out.join("synth_seq.png")).unwrap();
    // A posed raw image with its landmarks dotted in red.
    let pose = Pose {
        rotation: 0.25,
        scale: 1.3,
        offset: Vec2::new(15.0, 5.0),
        canvas: (400, 360),
        yaw: 0.0,
    };
    let (mut img, shape) = s.render_posed(Some((Expression::Surprise, 0.8)), &pose);
    for p in &shape.points {
        let (x, y) = (p.x.round() as u32, p.y.round() as u32);
        if x < img.width() && y < img.height() {
            img.put_pixel(x, y, image::Rgba([255, 0, 0, 255]));
        }
    }
    img.save(out.join("synth_posed.png")).unwrap();
}

/// The built-in dataset: 80 subjects × 7 images at 256².
fn time_builtin() {
    let t = std::time::Instant::now();
    let subjects = builtin_subjects();
    let t_sub = t.elapsed();
    let mut bytes = 0usize;
    for s in &subjects {
        bytes += s.render(None, 256).len();
        for e in Expression::ALL {
            bytes += s.render(Some((e, 1.0)), 256).len();
        }
    }
    let total = t.elapsed();
    println!(
        "80 subjects in {t_sub:?}; 560 renders at 256² in {total:?} ({:?} each), {bytes} bytes",
        total / 560
    );
}
