//! Every way a file can enter badly, through the command line: the message names the file and
//! the problem, the exit code is 1, nothing is written, and the inputs are left as they were.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests unwrap: a failure is the report

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

/// A folder of bad inputs beside one good face (a built-in subject at 256²).
struct Inputs {
    dir: tempfile::TempDir,
}

impl Inputs {
    fn path(&self, name: &str) -> PathBuf {
        self.dir.path().join(name)
    }

    fn arg(&self, name: &str) -> String {
        self.path(name).to_str().unwrap().to_string()
    }

    /// Every file under the folder with its bytes, to show that a failed run changed nothing.
    fn snapshot(&self) -> BTreeMap<PathBuf, Vec<u8>> {
        fn walk(dir: &Path, out: &mut BTreeMap<PathBuf, Vec<u8>>) {
            for e in std::fs::read_dir(dir).unwrap() {
                let p = e.unwrap().path();
                if p.is_dir() {
                    out.insert(p.clone(), Vec::new());
                    walk(&p, out);
                } else {
                    out.insert(p.clone(), std::fs::read(&p).unwrap());
                }
            }
        }
        let mut out = BTreeMap::new();
        walk(self.dir.path(), &mut out);
        out
    }
}

fn pts(points: &[(f32, f32)]) -> String {
    let body: Vec<String> = points.iter().map(|(x, y)| format!("{x} {y}")).collect();
    format!("version: 1\nn_points: {}\n{{\n{}\n}}\n", points.len(), body.join("\n"))
}

/// A PNG header that claims `side`×`side` pixels, with no pixel data.
fn png_header(side: u32) -> Vec<u8> {
    let mut png = Vec::new();
    let mut enc = png::Encoder::new(&mut png, side, side);
    enc.set_color(png::ColorType::Grayscale);
    let mut w = enc.write_header().unwrap();
    let _ = w.write_image_data(&[]);
    drop(w);
    png
}

fn inputs() -> Inputs {
    let dir = tempfile::tempdir().unwrap();
    let at = |n: &str| dir.path().join(n);
    let person = facefuse::synth::subject(facefuse::synth::BUILTIN_SEED, 0);
    person.render(None, 256).save(at("face.png")).unwrap();
    let good: Vec<(f32, f32)> =
        person.landmarks(None).points.iter().map(|p| (p.x + 1.0, p.y + 1.0)).collect();
    std::fs::write(at("face.pts"), pts(&good)).unwrap();

    let png = std::fs::read(at("face.png")).unwrap();
    std::fs::write(at("truncated.png"), &png[..png.len() / 3]).unwrap();
    std::fs::write(at("bomb.png"), png_header(20_000)).unwrap();
    std::fs::write(at("notes.png"), "not an image\n").unwrap();
    std::fs::create_dir(at("folder.png")).unwrap();
    std::fs::create_dir(at("folder.pts")).unwrap();

    let mut nan = good.clone();
    nan[3].0 = f32::NAN;
    std::fs::write(at("nan.pts"), pts(&nan)).unwrap();
    std::fs::write(at("short.pts"), pts(&good[..67])).unwrap();
    let mut outside = good.clone();
    outside[2] = (900.0, 900.0);
    std::fs::write(at("outside.pts"), pts(&outside)).unwrap();
    let line: Vec<(f32, f32)> = (0..68).map(|k| (10.0 + 3.0 * k as f32, 100.0)).collect();
    std::fs::write(at("collinear.pts"), pts(&line)).unwrap();
    std::fs::write(at("zero.pts"), pts(&[(100.0, 100.0); 68])).unwrap();
    std::fs::write(at("empty.pts"), "").unwrap();
    std::fs::write(at("huge.pts"), "1 2\n".repeat(400_000)).unwrap();
    std::fs::write(at("face.txt"), pts(&good)).unwrap();
    std::fs::write(at("bad.json"), "[[1, 2], [3]]").unwrap();
    Inputs { dir }
}

#[test]
fn bad_inputs_are_refused_with_the_file_and_the_problem() {
    let inp = inputs();
    // A dataset with no surprise faces at all.
    let ds = inp.path("no-surprise");
    let o = Command::new(env!("CARGO_BIN_EXE_facefuse"))
        .args(["synth", "--subjects", "4", "--out", ds.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let manifest = ds.join("manifest.json");
    let text = std::fs::read_to_string(&manifest).unwrap();
    let mut m: serde_json::Value = serde_json::from_str(&text).unwrap();
    for s in m["subjects"].as_array_mut().unwrap() {
        s["expressions"].as_object_mut().unwrap().remove("surprise");
    }
    std::fs::write(&manifest, serde_json::to_string(&m).unwrap()).unwrap();

    let face = |img: &str, lm: &str| -> Vec<String> {
        vec!["--target".into(), inp.arg(img), "--target-landmarks".into(), inp.arg(lm)]
    };
    let p = |n: &str| inp.path(n).display().to_string();
    let timelines = [
        ("unsorted.json", r#"{ "keyframes": [ { "t": 0 }, { "t": 2 }, { "t": 1 } ] }"#),
        ("joy.json", r#"{ "keyframes": [ { "t": 0, "mix": { "joy": 1 } } ] }"#),
        ("strong.json", r#"{ "keyframes": [ { "t": 0 }, { "t": 1, "mix": { "happy": 2 } } ] }"#),
        ("none.json", r#"{ "fps": 30, "keyframes": [] }"#),
        ("still.json", r#"{ "keyframes": [ { "t": 0 }, { "t": 2, "mix": {} } ] }"#),
        ("typo.json", "{ \"keyframes\": [ { \"t\": 0 },\n  { \"time\": 1 } ] }"),
        (
            "surprised.json",
            r#"{ "keyframes": [ { "t": 0 }, { "t": 1, "mix": { "surprise": 1 } } ] }"#,
        ),
    ];
    for (name, text) in timelines {
        std::fs::write(inp.path(name), text).unwrap();
    }
    let timeline = |name: &str| vec!["--timeline".to_string(), p(name)];
    let cases: Vec<(&str, Vec<String>, String)> = vec![
        (
            "timeline out of order",
            timeline("unsorted.json"),
            format!(
                "the timeline {}: keyframe 3 is at t = 1 s, not after keyframe 2 at 2 s; times must increase",
                p("unsorted.json")
            ),
        ),
        (
            "timeline with an unknown expression",
            timeline("joy.json"),
            format!("the timeline {}: keyframe 1 names the expression 'joy'", p("joy.json")),
        ),
        (
            "timeline intensity over 1",
            timeline("strong.json"),
            format!(
                "the timeline {}: keyframe 2 gives happy the intensity 2; intensities are in [0, 1]",
                p("strong.json")
            ),
        ),
        (
            "empty timeline",
            timeline("none.json"),
            format!("the timeline {}: it has no keyframes", p("none.json")),
        ),
        (
            "timeline that names no expression",
            timeline("still.json"),
            format!("the timeline {}: no keyframe names an expression", p("still.json")),
        ),
        (
            "timeline with a misspelt field",
            timeline("typo.json"),
            format!(
                "the timeline {} is not a facefuse timeline: unknown field `time`, expected one of `t`, `mix`, `ease` at line 2",
                p("typo.json")
            ),
        ),
        (
            "timeline file missing",
            timeline("missing.json"),
            format!("reading the timeline {}: No such file or directory", p("missing.json")),
        ),
        (
            "timeline expression the dataset lacks",
            [vec!["--dataset".to_string(), ds.display().to_string()], timeline("surprised.json")]
                .concat(),
            format!("{} has no surprise faces", ds.display()),
        ),
        (
            "mix with an expression the dataset lacks",
            vec![
                "--dataset".into(),
                ds.display().to_string(),
                "--mix".into(),
                "happy=0.5,surprise=0.5".into(),
            ],
            format!("{} has no surprise faces", ds.display()),
        ),
        (
            "mix with a sample pair",
            [
                vec!["--mix".to_string(), "happy=0.5".to_string()],
                ["--sample-neutral", "--sample-expression"]
                    .iter()
                    .flat_map(|o| [o.to_string(), inp.arg("face.png")])
                    .collect(),
                ["--sample-neutral-landmarks", "--sample-expression-landmarks"]
                    .iter()
                    .flat_map(|o| [o.to_string(), inp.arg("face.pts")])
                    .collect(),
            ]
            .concat(),
            "--sample-neutral and --sample-expression give one expression's sample pair".into(),
        ),
        (
            "truncated image",
            face("truncated.png", "face.pts"),
            format!("image {}: cannot decode (truncated, or not an image)", p("truncated.png")),
        ),
        (
            "decompression bomb",
            face("bomb.png", "face.pts"),
            format!(
                "image {}: cannot decode (truncated, or not an image): Image size exceeds limit",
                p("bomb.png")
            ),
        ),
        (
            "not an image",
            face("notes.png", "face.pts"),
            format!("image {}: cannot decode (truncated, or not an image)", p("notes.png")),
        ),
        (
            "image is a folder",
            face("folder.png", "face.pts"),
            format!("image {}: it is a folder, not an image file", p("folder.png")),
        ),
        (
            "image missing",
            face("missing.png", "face.pts"),
            format!("image {}: cannot open: No such file or directory", p("missing.png")),
        ),
        (
            "landmarks missing",
            face("face.png", "missing.pts"),
            format!("cannot read landmarks {}: No such file or directory", p("missing.pts")),
        ),
        (
            "landmarks are a folder",
            face("face.png", "folder.pts"),
            format!("cannot read landmarks {}: it is a folder, not a file", p("folder.pts")),
        ),
        (
            "NaN",
            face("face.png", "nan.pts"),
            format!("landmarks {}: line 7: x coordinate 'NaN' is not finite", p("nan.pts")),
        ),
        (
            "wrong point count",
            face("face.png", "short.pts"),
            format!(
                "landmarks {}: synthesis needs the iBUG 68-point scheme, but the shape has 67 points",
                p("short.pts")
            ),
        ),
        (
            "points outside the image",
            face("face.png", "outside.pts"),
            format!(
                "landmarks {}: point 2 (899, 899) lies outside the 256×256 image {}",
                p("outside.pts"),
                p("face.png")
            ),
        ),
        (
            "collinear face",
            face("face.png", "collinear.pts"),
            format!(
                "landmarks {}: the face is degenerate: all its points are collinear",
                p("collinear.pts")
            ),
        ),
        (
            "zero-size face",
            face("face.png", "zero.pts"),
            format!("landmarks {}: the face is degenerate: all its points coincide", p("zero.pts")),
        ),
        (
            "empty landmark file",
            face("face.png", "empty.pts"),
            format!("landmarks {}: line 0: the file is empty", p("empty.pts")),
        ),
        (
            "huge landmark file",
            face("face.png", "huge.pts"),
            format!(
                "landmarks {}: the file is 1600000 bytes, more than the 1048576-byte limit",
                p("huge.pts")
            ),
        ),
        (
            "unknown landmark format",
            face("face.png", "face.txt"),
            format!(
                "landmarks {}: unknown landmark format (expected a .pts or .json file)",
                p("face.txt")
            ),
        ),
        (
            "malformed JSON landmarks",
            face("face.png", "bad.json"),
            format!("landmarks {}:", p("bad.json")),
        ),
        (
            "missing expression",
            vec![
                "--dataset".into(),
                ds.display().to_string(),
                "--expression".into(),
                "surprise".into(),
            ],
            format!(
                "{} has no surprise faces (its expressions: anger, disgust, fear, happy, sadness)",
                ds.display()
            ),
        ),
    ];

    let before = inp.snapshot();
    let out = inp.path("out");
    for (what, args, expected) in &cases {
        let o = Command::new(env!("CARGO_BIN_EXE_facefuse"))
            .arg("export")
            .args(args)
            .args(["--out", out.to_str().unwrap()])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{what}: {err}");
        assert!(err.contains(expected.as_str()), "{what}: expected «{expected}» in «{err}»");
        assert!(!err.contains("panicked"), "{what}: {err}");
        assert!(!out.exists(), "{what}: an output was written");
    }
    assert_eq!(inp.snapshot(), before, "an input was changed");
}
