//! The `facefuse` binary end to end: files, counts, sizes, exit codes and messages.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests unwrap: a failure is the report

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The command that writes `assets_synthetic/` (docs/datasets.md "Synthetic data").
const ASSETS_ARGS: [&str; 7] =
    ["synth", "--subjects", "8", "--intensities", "0.5", "--intensity-subjects", "2"];

fn facefuse(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_facefuse")).args(args).output().expect("run facefuse")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn files(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> =
        walk(dir).into_iter().map(|p| p.strip_prefix(dir).unwrap().display().to_string()).collect();
    names.sort();
    names
}

/// Every frame of the GIF at `path`, decoded.
fn gif_frames(path: &Path) -> Vec<image::Frame> {
    use image::AnimationDecoder as _;
    let file = std::io::BufReader::new(std::fs::File::open(path).unwrap());
    image::codecs::gif::GifDecoder::new(file).unwrap().into_frames().collect_frames().unwrap()
}

fn walk(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() { out.extend(walk(&p)) } else { out.push(p) }
    }
    out
}

#[test]
fn assets_synthetic_regenerates_byte_for_byte() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("assets");
    let mut args = ASSETS_ARGS.to_vec();
    args.extend(["--out", out.to_str().unwrap()]);
    let o = facefuse(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    let committed = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets_synthetic");
    let names = files(&committed);
    assert_eq!(names, files(&out));
    assert_eq!(names.len(), 2 * 68 + 1); // 68 images with their .pts files, and the manifest
    for name in names {
        assert!(
            std::fs::read(committed.join(&name)).unwrap()
                == std::fs::read(out.join(&name)).unwrap(),
            "{name} differs"
        );
    }
}

#[test]
fn synth_refuses_a_non_empty_folder_and_replaces_it_with_force() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("ds");
    std::fs::create_dir(&out).unwrap();
    std::fs::write(out.join("mine.txt"), "keep").unwrap();
    let o =
        facefuse(&["synth", "--subjects", "3", "--size", "128", "--out", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("exists and is not empty (pass --force to replace it)"),
        "{}",
        stderr(&o)
    );
    assert_eq!(std::fs::read_to_string(out.join("mine.txt")).unwrap(), "keep");

    let sheet = dir.path().join("sheet.png");
    let o = facefuse(&[
        "synth",
        "--subjects",
        "3",
        "--size",
        "128",
        "--force",
        "--out",
        out.to_str().unwrap(),
        "--sheet",
        sheet.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!out.join("mine.txt").exists());
    assert_eq!(files(&out).len(), 1 + 3 * 7 * 2);
    // 7 columns and 3 rows of 128-pixel cells with 4-pixel gaps.
    assert_eq!(image::image_dimensions(&sheet).unwrap(), (7 * 128 + 8 * 4, 3 * 128 + 4 * 4));
    assert_eq!(image::image_dimensions(out.join("s002/fear.png")).unwrap(), (128, 128));
    // Only the dataset folder and the sheet: no staging folder left behind.
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 2);
}

#[test]
fn the_default_export_is_figure_5() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("fig5");
    let o = facefuse(&["export", "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        String::from_utf8_lossy(&o.stdout).trim(),
        format!("wrote 16 files to {}", out.display())
    );
    let mut expected = Vec::new();
    for e in ["happy", "surprise"] {
        expected.push(format!("s080_{e}_fusion.gif"));
        for phi in ["0.000", "0.200", "0.400", "0.600", "0.800", "1.000"] {
            expected.push(format!("s080_{e}_fusion_phi{phi}.png"));
        }
        expected.push(format!("s080_{e}_fusion_sheet.png"));
    }
    expected.sort();
    assert_eq!(files(&out), expected);
    assert_eq!(
        image::image_dimensions(out.join("s080_happy_fusion_phi0.400.png")).unwrap(),
        (256, 256)
    );
    assert_eq!(
        image::image_dimensions(out.join("s080_surprise_fusion_sheet.png")).unwrap(),
        (6 * 256 + 7 * 4, 256 + 2 * 4)
    );
    let frames = gif_frames(&out.join("s080_happy_fusion.gif"));
    assert_eq!(frames.len(), 10); // 6 forward, 4 back
    assert_eq!(frames[0].buffer().dimensions(), (256, 256));
    // φ = 0 is the input face (the built-in s080, outside the training set), within one code.
    let person = facefuse::generator::subject(
        facefuse::generator::BUILTIN_SEED,
        facefuse::generator::BUILTIN_SUBJECTS,
    );
    let input = person.render(None, 256);
    let first = image::open(out.join("s080_happy_fusion_phi0.000.png")).unwrap().into_rgba8();
    let worst =
        first.as_raw().iter().zip(input.as_raw()).map(|(a, b)| a.abs_diff(*b)).max().unwrap();
    assert!(worst <= 1, "φ = 0 differs from the input by {worst}");
}

/// The default target can be named: `--subject s080` (the id its files carry) is the default
/// export, byte for byte.
#[test]
fn the_default_target_is_named_by_its_id() {
    let dir = tempfile::tempdir().unwrap();
    let run = |name: &str, extra: &[&str]| {
        let out = dir.path().join(name);
        let mut args = vec!["export", "--expression", "happy", "--phi", "1", "--backend", "cpu"];
        args.extend_from_slice(extra);
        args.extend_from_slice(&["--out", out.to_str().unwrap()]);
        let o = facefuse(&args);
        assert!(o.status.success(), "{}", stderr(&o));
        std::fs::read(out.join("s080_happy_fusion_phi1.000.png")).unwrap()
    };
    assert!(run("default", &[]) == run("named", &["--subject", "s080"]));
}

#[test]
fn export_errors_are_clear_and_leave_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o");
    let o_str = out.to_str().unwrap();

    let o = facefuse(&["export", "--out", o_str, "--phi", "1.5"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("φ = 1.5 is outside [0, 1]"), "{}", stderr(&o));

    let o = facefuse(&["export", "--out", o_str, "--expression", "joy"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("unknown expression 'joy'"), "{}", stderr(&o));

    let o = facefuse(&["export", "--out", o_str, "--method", "magic"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("invalid value 'magic' for '--method <METHOD>'"), "{}", stderr(&o));

    let o = facefuse(&["export", "--out", o_str, "--subject", "nobody"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("subject 'nobody' is not in"), "{}", stderr(&o));

    // A target whose landmark file is malformed: the message names the file and line.
    let img = dir.path().join("face.png");
    let pts = dir.path().join("face.pts");
    let person = facefuse::generator::subject(1, 0);
    person.render(None, 256).save(&img).unwrap();
    std::fs::write(&pts, "version: 1\nn_points: 68\n{\n1 2\n}\n").unwrap();
    let o = facefuse(&[
        "export",
        "--out",
        o_str,
        "--target",
        img.to_str().unwrap(),
        "--target-landmarks",
        pts.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains(&format!(
            "landmarks {}: n_points is 68 but the file has 1 points",
            pts.display()
        )),
        "{}",
        stderr(&o)
    );

    // An output inside a file cannot be created.
    let blocker = dir.path().join("file");
    std::fs::write(&blocker, "x").unwrap();
    let o = facefuse(&["export", "--out", blocker.join("sub").to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("cannot write output"), "{}", stderr(&o));

    // Nothing was written by any of the failures above: no output, no staging folder.
    let mut left: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    left.sort();
    assert_eq!(left, ["face.png", "face.pts", "file"]);

    // A non-empty output folder is refused.
    std::fs::create_dir(&out).unwrap();
    std::fs::write(out.join("mine"), "keep").unwrap();
    let o = facefuse(&["export", "--out", o_str, "--phi", "1"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("exists and is not empty"));
    assert_eq!(files(&out), ["mine"]);
}

#[test]
fn a_batch_gives_the_frames_of_single_runs() {
    let dir = tempfile::tempdir().unwrap();
    let faces = dir.path().join("faces");
    std::fs::create_dir(&faces).unwrap();
    for (i, name) in ["anna", "ben"].iter().enumerate() {
        let person = facefuse::generator::subject(42, i);
        person.render(None, 256).save(faces.join(format!("{name}.png"))).unwrap();
        let pts = facefuse::landmarks::pts::format(
            &person.landmarks_at(None, 256),
            facefuse::landmarks::pts::Origin::OneBased,
        );
        std::fs::write(faces.join(format!("{name}.pts")), pts).unwrap();
    }
    let batch = dir.path().join("batch");
    let o = facefuse(&[
        "export",
        "--targets",
        faces.to_str().unwrap(),
        "--expression",
        "fear",
        "--frames",
        "3",
        "--out",
        batch.to_str().unwrap(),
        "--sheet",
        "false",
        "--gif",
        "false",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        files(&batch),
        [
            "anna_fear_fusion_phi0.000.png",
            "anna_fear_fusion_phi0.500.png",
            "anna_fear_fusion_phi1.000.png",
            "ben_fear_fusion_phi0.000.png",
            "ben_fear_fusion_phi0.500.png",
            "ben_fear_fusion_phi1.000.png",
        ]
    );
    let single = dir.path().join("single");
    let o = facefuse(&[
        "export",
        "--target",
        faces.join("ben.png").to_str().unwrap(),
        "--target-landmarks",
        faces.join("ben.pts").to_str().unwrap(),
        "--expression",
        "fear",
        "--frames",
        "3",
        "--out",
        single.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    for phi in ["0.000", "0.500", "1.000"] {
        let name = format!("ben_fear_fusion_phi{phi}.png");
        let a = image::open(batch.join(&name)).unwrap().into_rgba8();
        let b = image::open(single.join(&name)).unwrap().into_rgba8();
        assert!(a == b, "{name} differs between batch and single run");
    }
}

#[test]
fn train_inspect_and_dump_mesh() {
    let dir = tempfile::tempdir().unwrap();
    let model = dir.path().join("model.json");
    let o = facefuse(&["train", "--out", model.to_str().unwrap(), "--modes", "12"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = facefuse(&["train", "--out", model.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("exists (pass --force to replace it)"));

    let o = facefuse(&["inspect", model.to_str().unwrap(), "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["num_points"], 68);
    assert_eq!(v["num_modes"], 12);
    assert_eq!(v["explained_variance_ratio"].as_array().unwrap().len(), 20);
    assert_eq!(v["mean_shape"].as_array().unwrap().len(), 68);
    let norm: f64 = v["mean_shape"]
        .as_array()
        .unwrap()
        .iter()
        .flat_map(|p| p.as_array().unwrap().iter().map(|x| x.as_f64().unwrap().powi(2)))
        .sum();
    assert!((norm - 1.0).abs() < 1e-9, "mean shape norm² {norm}");
    assert_eq!(v["expressions"].as_array().unwrap().len(), 6);

    let out = dir.path().join("mesh");
    let o = facefuse(&[
        "export",
        "--model",
        model.to_str().unwrap(),
        "--expression",
        "anger",
        "--phi",
        "1",
        "--dump-mesh",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(files(&out), ["s080_anger_fusion_mesh.json", "s080_anger_fusion_phi1.000.png"]);
    let mesh: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("s080_anger_fusion_mesh.json")).unwrap())
            .unwrap();
    let n = mesh["shapes"]["s0"]["vertices"].as_array().unwrap().len();
    assert!(n > 68 + 6 + 8, "{n} vertices");
    for shape in ["s1", "target_neutral", "sample_neutral", "sample_expression"] {
        assert_eq!(mesh["shapes"][shape]["vertices"].as_array().unwrap().len(), n, "{shape}");
    }
    assert!(
        mesh["triangles"].as_array().unwrap().iter().all(|t| t
            .as_array()
            .unwrap()
            .iter()
            .all(|i| (i.as_u64().unwrap() as usize) < n))
    );
}

#[test]
fn inspect_reads_landmarks_and_datasets() {
    let o = facefuse(&[
        "inspect",
        concat!(env!("CARGO_MANIFEST_DIR"), "/assets_synthetic/s000/neutral.pts"),
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["num_points"], 68);
    let iod = v["inter_ocular"].as_f64().unwrap();
    assert!((iod - 64.0).abs() < 1e-3, "{iod}");
    let o =
        facefuse(&["inspect", concat!(env!("CARGO_MANIFEST_DIR"), "/assets_synthetic"), "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!((v["num_subjects"].as_u64(), v["num_images"].as_u64()), (Some(8), Some(68)));
    let o = facefuse(&["inspect", "/no/such/file.pts"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).starts_with("error: cannot read landmarks /no/such/file.pts: "));
}

#[test]
fn raw_synthetic_faces_are_normalized_on_load() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("raw");
    let o = facefuse(&["synth", "--raw", "--subjects", "3", "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(image::image_dimensions(out.join("s001/happy.png")).unwrap(), (480, 440));
    let manifest: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(manifest["frame"], "raw");
    let dataset = facefuse::dataset::Dataset::load(&out).unwrap();
    use facefuse::canonical::{CANONICAL_LEFT_EYE, CANONICAL_RIGHT_EYE, CANONICAL_SIZE};
    for s in &dataset.subjects {
        let (l, r) = facefuse::landmarks::ibug68::eye_centres(&s.neutral.landmarks).unwrap();
        assert!(
            l.distance(CANONICAL_LEFT_EYE) < 1e-2 && r.distance(CANONICAL_RIGHT_EYE) < 1e-2,
            "{}: {l} {r}",
            s.id
        );
        assert_eq!(s.neutral.load_image().unwrap().dimensions(), (CANONICAL_SIZE, CANONICAL_SIZE));
    }
    // The normalized faces are the canonical faces again: the neutral landmarks agree with the
    // generator's to well under a pixel (f32 round trips through the pose and the .pts file).
    let person = facefuse::generator::subject(facefuse::generator::BUILTIN_SEED, 2);
    let rmse = dataset.subjects[2].neutral.landmarks.rmse(&person.landmarks(None)).unwrap();
    assert!(rmse < 0.01, "{rmse}");
}

/// `--mix` writes one sequence from the photo to the mix; a mix of one expression is that
/// expression's export; `--timeline` writes a frame per 1/fps, named in order, the photo at a
/// keyframe with no expression and the mix at each keyframe.
#[test]
fn mixes_and_timelines_export() {
    let dir = tempfile::tempdir().unwrap();
    let run = |name: &str, args: &[&str]| {
        let out = dir.path().join(name);
        let mut all = vec!["export", "--out", out.to_str().unwrap()];
        all.extend_from_slice(args);
        let o = facefuse(&all);
        assert!(o.status.success(), "{name}: {}", stderr(&o));
        out
    };
    let read = |path: PathBuf| image::open(&path).unwrap().into_rgba8();

    let mix = run("mix", &["--mix", "happy=0.8,surprise=0.5", "--frames", "3"]);
    let stem = "s080_mix-happy0.80-surprise0.50_fusion";
    let mut want: Vec<String> =
        ["0.000", "0.500", "1.000"].iter().map(|phi| format!("{stem}_phi{phi}.png")).collect();
    want.extend([format!("{stem}.gif"), format!("{stem}_sheet.png")]);
    want.sort();
    assert_eq!(files(&mix), want);
    let fig5 = run("fig5", &["--phi", "0"]);
    let photo = read(fig5.join("s080_happy_fusion_phi0.000.png"));
    assert_eq!(read(mix.join(format!("{stem}_phi0.000.png"))), photo);

    let one = run("one", &["--mix", "happy=1", "--phi", "0.6"]);
    let single = run("single", &["--expression", "happy", "--phi", "0.6"]);
    assert_eq!(
        read(one.join("s080_mix-happy1.00_fusion_phi0.600.png")),
        read(single.join("s080_happy_fusion_phi0.600.png"))
    );

    let timeline = dir.path().join("t.json");
    std::fs::write(
        &timeline,
        r#"{ "fps": 10, "keyframes": [
            { "t": 0, "mix": {} },
            { "t": 1, "mix": { "happy": 0.6 }, "ease": "ease-in-out" },
            { "t": 2.5, "mix": { "happy": 0.2, "surprise": 0.9 } } ] }"#,
    )
    .unwrap();
    let t = run("timeline", &["--timeline", timeline.to_str().unwrap()]);
    let names = files(&t);
    assert_eq!(names.len(), 28);
    assert_eq!(names[0], "s080_timeline_fusion.gif");
    assert_eq!(names[1], "s080_timeline_fusion_f00000.png");
    assert_eq!(names[26], "s080_timeline_fusion_f00025.png");
    assert_eq!(names[27], "s080_timeline_fusion_sheet.png");
    // The timeline's GIF plays forward once per loop, at its frame rate; its sheet shows 24
    // of the 26 frames.
    let decoded = gif_frames(&t.join("s080_timeline_fusion.gif"));
    assert_eq!(decoded.len(), 26);
    assert_eq!(decoded[3].delay().numer_denom_ms(), (100, 1));
    let sheet = read(t.join("s080_timeline_fusion_sheet.png"));
    assert_eq!(sheet.dimensions(), (12 * 256 + 13 * 4, 2 * 256 + 3 * 4));
    assert_eq!(read(t.join("s080_timeline_fusion_f00000.png")), photo);
    let at_one = run("at-one", &["--mix", "happy=0.6", "--phi", "1"]);
    assert_eq!(
        read(t.join("s080_timeline_fusion_f00010.png")),
        read(at_one.join("s080_mix-happy0.60_fusion_phi1.000.png"))
    );
    // Between keyframes the frames move: no two neighbours are the same picture.
    let f = |i: usize| read(t.join(format!("s080_timeline_fusion_f{i:05}.png")));
    assert_ne!(f(5), f(6));
    assert_ne!(f(20), f(21));
}

/// A model file that does not parse (cut short, say) is reported as a model, naming the file and
/// where its JSON ends, by `inspect` and by every command that takes `--model`.
#[test]
fn a_truncated_model_file_is_reported_as_a_model() {
    let dir = tempfile::tempdir().unwrap();
    let model = dir.path().join("model.json");
    let o = facefuse(&["train", "--out", model.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read(&model).unwrap();
    let cut = dir.path().join("cut.json");
    std::fs::write(&cut, &text[..2000]).unwrap();
    let out = dir.path().join("out");
    for args in [
        vec!["inspect", cut.to_str().unwrap()],
        vec!["export", "--model", cut.to_str().unwrap(), "--out", out.to_str().unwrap()],
    ] {
        let o = facefuse(&args);
        assert_eq!(o.status.code(), Some(1), "{args:?}");
        let err = stderr(&o);
        let want = format!("{}: model file is truncated: the JSON ends early (line", cut.display());
        assert!(err.contains(&want), "{args:?}: {err}");
    }
    assert!(!out.exists());
}

/// `WGPU_ADAPTER_NAME` naming no adapter is an error that says so (wgpu itself panics there),
/// exit 1, nothing written.
#[test]
fn an_adapter_name_that_matches_nothing_is_an_error_not_a_panic() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let o = Command::new(env!("CARGO_BIN_EXE_facefuse"))
        .args(["export", "--backend", "gpu", "--phi", "1", "--out", out.to_str().unwrap()])
        .env("WGPU_ADAPTER_NAME", "no-such-adapter-anywhere")
        .output()
        .unwrap();
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("WGPU_ADAPTER_NAME=no-such-adapter-anywhere matches none of the adapters"),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
    assert!(!out.exists());
}

/// An explicit sample pair is one expression: without `--expression`, one sequence named after
/// the expression image, its shape from the expression the pair shows (recognized from its
/// landmarks); the frames are those of `--expression` naming that one. Naming two expressions
/// with one pair is refused, exit 1, nothing written.
#[test]
fn an_explicit_sample_pair_is_one_expression() {
    use facefuse::expression::Expression;
    use facefuse::landmarks::pts::{Origin, format};
    let dir = tempfile::tempdir().unwrap();
    let at = |n: &str| dir.path().join(n).to_str().unwrap().to_string();
    let person = facefuse::generator::subject(facefuse::generator::BUILTIN_SEED, 3);
    for (name, e) in [("calm", None), ("smile", Some((Expression::Happy, 1.0)))] {
        person.render(e, 256).save(at(&format!("{name}.png"))).unwrap();
        std::fs::write(at(&format!("{name}.pts")), format(&person.landmarks(e), Origin::OneBased))
            .unwrap();
    }
    let pair = [
        "--sample-neutral".to_string(),
        at("calm.png"),
        "--sample-neutral-landmarks".into(),
        at("calm.pts"),
        "--sample-expression".into(),
        at("smile.png"),
        "--sample-expression-landmarks".into(),
        at("smile.pts"),
        "--frames".into(),
        "3".into(),
    ];
    let run = |out: &str, extra: &[&str]| {
        let mut args = vec!["export".to_string(), "--out".into(), at(out)];
        args.extend(pair.iter().cloned());
        args.extend(extra.iter().map(|s| s.to_string()));
        Command::new(env!("CARGO_BIN_EXE_facefuse")).args(&args).output().unwrap()
    };
    let o = run("one", &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains(&format!("the sample pair {} shows happy", at("smile.png"))));
    let stem = "s080_smile_fusion";
    let mut want: Vec<String> =
        ["0.000", "0.500", "1.000"].iter().map(|phi| format!("{stem}_phi{phi}.png")).collect();
    want.extend([format!("{stem}.gif"), format!("{stem}_sheet.png")]);
    want.sort();
    assert_eq!(files(&dir.path().join("one")), want);

    let o = run("named", &["--expression", "happy"]);
    assert!(o.status.success(), "{}", stderr(&o));
    for phi in ["0.000", "0.500", "1.000"] {
        let a = std::fs::read(dir.path().join("one").join(format!("{stem}_phi{phi}.png")));
        let b =
            std::fs::read(dir.path().join("named").join(format!("s080_happy_fusion_phi{phi}.png")));
        assert_eq!(a.unwrap(), b.unwrap(), "φ = {phi}");
    }

    for many in ["happy,surprise", "all"] {
        let o = run("two", &["--expression", many]);
        assert_eq!(o.status.code(), Some(1), "{many}");
        assert!(
            stderr(&o).contains(&format!(
                "--expression {many} names several expressions, but --sample-neutral and \
                 --sample-expression are one face making one expression"
            )),
            "{}",
            stderr(&o)
        );
        assert!(!dir.path().join("two").exists());
    }
}

/// The GIF of the built-in face (256², the GIF at its size: under the default cap): every
/// frame within a mean CIELab ΔE of 2.5 of its PNG. Measured 0.63–0.68; 2.5 is about the
/// smallest difference a viewer notices (a "just noticeable difference" of ΔE ≈ 2.3), so the
/// bound fails on a palette that visibly misses the face's colours, not on a retrained one.
#[test]
fn the_gif_is_close_to_its_frames() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o");
    let o = facefuse(&[
        "export",
        "--expression",
        "happy",
        "--frames",
        "4",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let decoded = gif_frames(&out.join("s080_happy_fusion.gif"));
    assert_eq!(decoded.len(), 6); // 0 1 2 3 2 1
    for (k, i) in [0, 1, 2, 3, 2, 1].into_iter().enumerate() {
        let phi = facefuse::export::phis(4)[i];
        let png = image::open(out.join(facefuse::export::frame_name("s080_happy_fusion", phi)));
        let png = png.unwrap().into_rgba8();
        let e = facefuse::texture::color::mean_delta_e(&png, decoded[k].buffer(), None).unwrap();
        eprintln!("GIF frame {k}: ΔE {e:.2} from frame {i}");
        assert!(e < 2.5, "GIF frame {k} is ΔE {e:.2} from frame {i}");
    }
}
