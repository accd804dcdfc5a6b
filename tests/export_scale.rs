//! Export at scale, end to end through the binary: the MP4 video decoded back and compared with
//! the frames, and sharded batches (separate processes, as on a cluster) against the unsharded
//! export, byte for byte, with a killed slice resumed.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests unwrap: a failure is the report

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn command(args: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_facefuse"));
    c.args(args);
    for var in ["SLURM_ARRAY_TASK_ID", "SLURM_ARRAY_TASK_COUNT", "JOB_COMPLETION_INDEX"] {
        c.env_remove(var);
    }
    c
}

fn facefuse(args: &[&str]) -> Output {
    command(args).output().expect("run facefuse")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The frames of the MP4 file `path`, decoded (RGB, row-major), with their size.
fn video_frames(path: &Path) -> (Vec<Vec<u8>>, (usize, usize)) {
    use openh264::formats::YUVSource as _;
    let file = std::fs::File::open(path).unwrap();
    let size = file.metadata().unwrap().len();
    let mut mp4 = mp4::Mp4Reader::read_header(std::io::BufReader::new(file), size).unwrap();
    let (&id, track) = mp4.tracks().iter().next().unwrap();
    assert_eq!(track.media_type().unwrap(), mp4::MediaType::H264);
    let annex_b = |nal: &[u8]| [&[0u8, 0, 0, 1][..], nal].concat();
    let mut headers = annex_b(track.sequence_parameter_set().unwrap());
    headers.extend(annex_b(track.picture_parameter_set().unwrap()));
    let mut decoder = openh264::decoder::Decoder::new().unwrap();
    decoder.decode(&headers).unwrap();
    let mut frames = Vec::new();
    let mut dims = (0, 0);
    for k in 1..=mp4.sample_count(id).unwrap() {
        let sample = mp4.read_sample(id, k).unwrap().unwrap();
        // Length-prefixed NAL units back to Annex B.
        let (mut bytes, mut at) = (Vec::new(), 0);
        while at + 4 <= sample.bytes.len() {
            let len = u32::from_be_bytes(sample.bytes[at..at + 4].try_into().unwrap()) as usize;
            bytes.extend(annex_b(&sample.bytes[at + 4..at + 4 + len]));
            at += 4 + len;
        }
        let yuv = decoder.decode(&bytes).unwrap().expect("a picture per sample");
        dims = yuv.dimensions();
        let mut rgb = vec![0; dims.0 * dims.1 * 3];
        yuv.write_rgb8(&mut rgb);
        frames.push(rgb);
    }
    (frames, dims)
}

/// Mean CIELab ΔE of the video picture `rgb` (`width` wide) against `png`, over the PNG's
/// pixels.
fn video_delta_e(png: &image::RgbaImage, rgb: &[u8], width: usize) -> f64 {
    let picture = image::RgbaImage::from_fn(png.width(), png.height(), |x, y| {
        let i = (y as usize * width + x as usize) * 3;
        image::Rgba([rgb[i], rgb[i + 1], rgb[i + 2], 255])
    });
    facefuse::texture::color::mean_delta_e(png, &picture, None).unwrap()
}

/// The bound on a video frame's mean CIELab ΔE from its PNG. Measured on the built-in face:
/// 1.75 to 1.78. The floor is 4:2:0 itself: converting a frame to limited-range Y′CbCr 4:2:0 and
/// back, with no encoding, is ΔE 1.55 on the built-in face (its drawn features have sharp
/// coloured edges, which a quarter-resolution chroma blurs). 2.5 is the GIF's bound too (tests/cli.rs),
/// about the smallest difference a viewer notices.
const VIDEO_DELTA_E: f64 = 2.5;

#[test]
fn the_video_is_close_to_its_frames() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o");
    let o = facefuse(&[
        "export",
        "--expression",
        "happy",
        "--frames",
        "8",
        "--video",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let (frames, dims) = video_frames(&out.join("s080_happy_fusion.mp4"));
    assert_eq!((frames.len(), dims), (8, (256, 256)));
    let phis = facefuse::export::phis(8);
    for (i, rgb) in frames.iter().enumerate() {
        let png = image::open(out.join(facefuse::export::frame_name("s080_happy_fusion", phis[i])));
        let png = png.unwrap().into_rgba8();
        let e = video_delta_e(&png, rgb, dims.0);
        eprintln!("video frame {i}: ΔE {e:.2}");
        assert!(e < VIDEO_DELTA_E, "video frame {i} is ΔE {e:.2} from its PNG");
        // In order: nearer its own frame than the far end of the sequence (adjacent frames
        // differ by less than 4:2:0's own error).
        let far = if i < 4 { 7 } else { 0 };
        let png =
            image::open(out.join(facefuse::export::frame_name("s080_happy_fusion", phis[far])));
        let other = video_delta_e(&png.unwrap().into_rgba8(), rgb, dims.0);
        assert!(e < other, "video frame {i} is nearer frame {far}: ΔE {other:.2} against {e:.2}");
    }
}

/// A face `side` pixels square with its landmarks, as files in `dir`.
fn face(dir: &Path, name: &str, subject: usize, side: u32) -> (PathBuf, PathBuf) {
    let person = facefuse::generator::subject(42, subject);
    let (img, pts) = (dir.join(format!("{name}.png")), dir.join(format!("{name}.pts")));
    person.render(None, side).save(&img).unwrap();
    let landmarks = person.landmarks_at(None, side);
    let text =
        facefuse::landmarks::pts::format(&landmarks, facefuse::landmarks::pts::Origin::OneBased);
    std::fs::write(&pts, text).unwrap();
    (img, pts)
}

#[test]
fn an_odd_frame_is_padded_and_one_sequence_takes_a_file_name() {
    let dir = tempfile::tempdir().unwrap();
    let (img, pts) = face(dir.path(), "odd", 3, 251);
    let (img, pts) = (img.to_str().unwrap(), pts.to_str().unwrap());
    let out = dir.path().join("o");
    let video = dir.path().join("me.mp4");
    let args = |video: &str, out: &Path| {
        vec![
            "export".to_string(),
            "--target".into(),
            img.into(),
            "--target-landmarks".into(),
            pts.into(),
            "--frames".into(),
            "3".into(),
            "--video".into(),
            video.into(),
            "--out".into(),
            out.to_str().unwrap().into(),
        ]
    };
    let run = |a: Vec<String>| facefuse(&a.iter().map(String::as_str).collect::<Vec<_>>());
    // Two sequences (figure 5's default) cannot share one file name: refused before anything.
    let o = run(args(video.to_str().unwrap(), &out));
    assert_eq!(o.status.code(), Some(1));
    assert_eq!(
        stderr(&o),
        format!(
            "error: --video {} names one video, but this export writes 2 sequences: give --video \
             alone for a video per sequence beside its frames (STEM.mp4), or export one \
             expression\n",
            video.display()
        )
    );
    assert!(!out.exists() && !video.exists());

    let mut one = args(video.to_str().unwrap(), &out);
    one.extend(["--expression".into(), "surprise".into()]);
    let o = run(one.clone());
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains("wrote the video"));
    assert!(!out.join("odd_surprise_fusion.mp4").exists(), "the video is at the name given");
    let (frames, dims) = video_frames(&video);
    assert_eq!((frames.len(), dims), (3, (252, 252)));
    let png = image::open(out.join("odd_surprise_fusion_phi1.000.png")).unwrap().into_rgba8();
    assert!(video_delta_e(&png, &frames[2], 252) < VIDEO_DELTA_E);
    // The padding repeats the last column: pixel 251 of a row is near pixel 250 (within the few
    // codes the quantizer moves neighbouring pixels by; another colour is tens of codes off).
    let row = 120 * 252 * 3;
    let (edge, pad) =
        (&frames[2][row + 250 * 3..row + 251 * 3], &frames[2][row + 251 * 3..row + 252 * 3]);
    assert!(edge.iter().zip(pad).all(|(a, b)| a.abs_diff(*b) <= 12), "{edge:?} {pad:?}");

    // An existing video is kept unless --force.
    let before = std::fs::read(&video).unwrap();
    let again = dir.path().join("o2");
    let mut rerun = args(video.to_str().unwrap(), &again);
    rerun.extend(["--expression".into(), "surprise".into()]);
    let o = run(rerun.clone());
    assert_eq!(o.status.code(), Some(1));
    assert_eq!(
        stderr(&o),
        format!("error: {} exists (pass --force to replace it)\n", video.display())
    );
    assert_eq!(std::fs::read(&video).unwrap(), before);
    assert!(!again.exists());
}

/// Every file under `dir` but the batch's bookkeeping, by relative path, with its bytes.
fn outputs(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    let mut out = BTreeMap::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let path = e.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        if name == ".facefuse-batch" || name == "results" {
            continue;
        }
        assert!(path.is_file(), "{name} is not a file");
        out.insert(name, std::fs::read(&path).unwrap());
    }
    out
}

/// Five faces in a folder, for a batch.
fn faces(dir: &Path) -> PathBuf {
    let faces = dir.join("faces");
    std::fs::create_dir(&faces).unwrap();
    for (i, name) in ["ada", "bo", "cy", "di", "ed"].iter().enumerate() {
        face(&faces, name, i, 128);
    }
    faces
}

/// The export options of every run of the batch tests.
const BATCH: [&str; 7] = ["--expression", "fear", "--frames", "3", "--gif-size", "64", "--video"];

fn batch_args<'a>(faces: &'a str, out: &'a str, extra: &[&'a str]) -> Vec<&'a str> {
    let mut a = vec!["export", "--targets", faces, "--out", out];
    a.extend(BATCH);
    a.extend(extra);
    a
}

#[test]
fn sharded_slices_add_up_to_the_unsharded_batch() {
    let dir = tempfile::tempdir().unwrap();
    let faces = faces(dir.path());
    let faces = faces.to_str().unwrap();
    let whole = dir.path().join("whole");
    let o = facefuse(&batch_args(faces, whole.to_str().unwrap(), &[]));
    assert!(o.status.success(), "{}", stderr(&o));
    let expected = outputs(&whole);
    // Per target: 3 frames, the sheet, the GIF, the video.
    assert_eq!(expected.len(), 5 * 6);

    // Three slices at once, as three array tasks: one from --shard, one from Slurm's variables
    // (an array numbered from 1), one from a Kubernetes Indexed Job's.
    let sharded = dir.path().join("sharded");
    let out = sharded.to_str().unwrap();
    let mut slices = [
        command(&batch_args(faces, out, &["--shard", "0/3"])),
        command(&batch_args(faces, out, &[])),
        command(&batch_args(faces, out, &["--shards", "3"])),
    ];
    slices[1]
        .env("SLURM_ARRAY_TASK_ID", "2")
        .env("SLURM_ARRAY_TASK_MIN", "1")
        .env("SLURM_ARRAY_TASK_COUNT", "3");
    slices[2].env("JOB_COMPLETION_INDEX", "2");
    let running: Vec<_> = slices
        .iter_mut()
        .map(|c| {
            c.stdout(std::process::Stdio::piped())
                .stderr(std::process::Stdio::piped())
                .spawn()
                .unwrap()
        })
        .collect();
    let results: Vec<Output> = running.into_iter().map(|c| c.wait_with_output().unwrap()).collect();
    for (k, o) in results.iter().enumerate() {
        assert!(o.status.success(), "slice {k}: {}", stderr(o));
        // Targets 0 and 3 are slice 0's, 1 and 4 slice 1's, 2 slice 2's.
        let mine = if k == 2 { 1 } else { 2 };
        let source = ["--shard", "SLURM_ARRAY_TASK_ID", "JOB_COMPLETION_INDEX"][k];
        assert!(
            stderr(o).contains(&format!(
                "slice {k}/3 (from {source}): {mine} of the batch's 5 targets; 0 already complete"
            )),
            "{}",
            stderr(o)
        );
    }
    let got = outputs(&sharded);
    assert_eq!(got.keys().collect::<Vec<_>>(), expected.keys().collect::<Vec<_>>());
    for (name, bytes) in &expected {
        assert!(&got[name] == bytes, "{name} differs between the slices and the whole batch");
    }
    let log = std::fs::read_to_string(sharded.join("results/shard-1-of-3.jsonl")).unwrap();
    let lines: Vec<serde_json::Value> =
        log.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    let targets: Vec<&str> = lines.iter().map(|l| l["target"].as_str().unwrap()).collect();
    assert_eq!(targets, ["bo", "ed"]);
    assert_eq!(lines[0]["status"], "done");
    assert_eq!(lines[0]["outputs"].as_array().unwrap().len(), 6);
    assert_eq!(lines[0]["samples"][0]["expression"], "fear");
    assert!(lines[0]["samples"][0]["sample"].is_string());

    // A rerun skips what is complete and writes nothing new.
    let o = facefuse(&batch_args(faces, out, &["--shard", "1/3"]));
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("2 of the batch's 5 targets; 2 already complete, skipped"),
        "{}",
        stderr(&o)
    );
    assert_eq!(outputs(&sharded), got);
    // Other options in the same folder are refused: a batch never mixes two exports.
    let o = facefuse(
        &[&batch_args(faces, out, &["--shard", "1/3"])[..], &["--method", "eri"]].concat(),
    );
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("holds a batch exported with other options than this run's"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn a_killed_slice_resumes_and_a_failed_target_does_not_stop_it() {
    let dir = tempfile::tempdir().unwrap();
    let faces = faces(dir.path());
    // A sixth target whose landmark file is not one: recorded as failed, the others go on.
    std::fs::write(faces.join("zz.png"), std::fs::read(faces.join("ada.png")).unwrap()).unwrap();
    std::fs::write(faces.join("zz.pts"), "not landmarks\n").unwrap();
    let faces = faces.to_str().unwrap();
    let batch = dir.path().join("batch");
    let out = batch.to_str().unwrap();
    let args = batch_args(faces, out, &["--shard", "0/1"]);

    let mut child = command(&args)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let done = batch.join(".facefuse-batch/done");
    // Completion records, not the temporary file a record is written through.
    let records = || {
        std::fs::read_dir(&done).map_or(0, |d| {
            d.filter(|e| {
                e.as_ref().is_ok_and(|e| e.path().extension().is_some_and(|x| x == "json"))
            })
            .count()
        })
    };
    let started = std::time::Instant::now();
    while records() == 0 && started.elapsed().as_secs() < 300 {
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let complete = records();
    assert!(complete >= 1, "no target completed in five minutes");

    let o = facefuse(&args);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(
        err.contains(&format!("6 of the batch's 6 targets; {complete} already complete, skipped")),
        "{err}"
    );
    assert!(err.contains("error: target zz: "), "{err}");
    assert!(err.contains("zz.pts"), "the failure names the file: {err}");
    assert!(err.ends_with(&format!("error: 1 of the slice's {} targets failed (their errors are in {}); a rerun retries them and skips the complete ones\n", 6 - complete, batch.join("results/shard-0-of-1.jsonl").display())), "{err}");
    assert!(
        String::from_utf8_lossy(&o.stdout)
            .contains(&format!("{} targets exported, {complete} skipped", 5 - complete))
    );

    // What the killed run left half done was redone: the outputs are the unsharded batch's.
    let whole = dir.path().join("whole");
    let good = dir.path().join("good");
    std::fs::create_dir(&good).unwrap();
    for name in ["ada", "bo", "cy", "di", "ed"] {
        for ext in ["png", "pts"] {
            let file = format!("{name}.{ext}");
            std::fs::copy(Path::new(faces).join(&file), good.join(&file)).unwrap();
        }
    }
    let o = facefuse(&batch_args(good.to_str().unwrap(), whole.to_str().unwrap(), &[]));
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(outputs(&batch), outputs(&whole));
    assert_eq!(std::fs::read_dir(batch.join(".facefuse-batch/partial")).unwrap().count(), 0);
    let log = std::fs::read_to_string(batch.join("results/shard-0-of-1.jsonl")).unwrap();
    let failed: serde_json::Value = log
        .lines()
        .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap())
        .find(|l| l["target"] == "zz")
        .unwrap();
    assert_eq!(failed["status"], "failed");
    assert!(failed["error"].as_str().unwrap().contains("zz.pts"));
}

/// A listing of 200 targets (the five faces under 40 names each: hard links) exported as two
/// slices at once: their results logs list every target once, done, with its one frame, and the
/// folder holds those 200 frames.
#[test]
fn every_target_of_a_200_target_listing_is_recorded() {
    let dir = tempfile::tempdir().unwrap();
    let faces = faces(dir.path());
    let many = dir.path().join("many");
    std::fs::create_dir(&many).unwrap();
    let mut listing = String::new();
    let names: Vec<String> = (0..200).map(|i| format!("t{i:03}")).collect();
    for (i, name) in names.iter().enumerate() {
        let face = ["ada", "bo", "cy", "di", "ed"][i % 5];
        for ext in ["png", "pts"] {
            let (from, to) =
                (faces.join(format!("{face}.{ext}")), many.join(format!("{name}.{ext}")));
            if std::fs::hard_link(&from, &to).is_err() {
                std::fs::copy(&from, &to).unwrap();
            }
        }
        listing += &format!("{name}.png {name}.pts\n");
    }
    let list = many.join("targets.txt");
    std::fs::write(&list, listing).unwrap();
    let (list, out) = (list.to_str().unwrap(), dir.path().join("out"));
    let one_frame = ["--expression", "happy", "--phi", "1", "--sheet", "false", "--gif", "false"];
    let slices: Vec<_> = ["0/2", "1/2"]
        .iter()
        .map(|k| {
            let mut a = vec!["export", "--targets", list, "--out", out.to_str().unwrap()];
            a.extend(one_frame);
            a.extend(["--backend", "cpu", "--shard", k]);
            command(&a)
                .stdout(std::process::Stdio::null())
                .stderr(std::process::Stdio::piped())
                .spawn()
                .unwrap()
        })
        .collect();
    for slice in slices {
        let o = slice.wait_with_output().unwrap();
        assert!(o.status.success(), "{}", stderr(&o));
    }
    let mut recorded = BTreeMap::new();
    for k in 0..2 {
        let log =
            std::fs::read_to_string(out.join(format!("results/shard-{k}-of-2.jsonl"))).unwrap();
        for line in log.lines() {
            let v: serde_json::Value = serde_json::from_str(line).unwrap();
            assert_eq!(v["status"], "done", "{line}");
            let name = v["target"].as_str().unwrap().to_string();
            let frame = format!("{name}_happy_fusion_phi1.000.png");
            assert_eq!(v["outputs"], serde_json::json!([frame]), "{line}");
            assert!(recorded.insert(name, k).is_none(), "{line}: recorded twice");
        }
    }
    assert_eq!(recorded.keys().cloned().collect::<Vec<_>>(), names);
    // Target i is in slice i mod 2.
    assert!(recorded.values().enumerate().all(|(i, &k)| i % 2 == k));
    let frames = outputs(&out);
    assert_eq!(frames.len(), 200);
    assert!(names.iter().all(|n| frames.contains_key(&format!("{n}_happy_fusion_phi1.000.png"))));
}
