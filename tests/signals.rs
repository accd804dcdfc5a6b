//! A stopped run leaves nothing it did not finish: SIGTERM (a scheduler's or a container's stop)
//! and SIGINT (Ctrl-C) during an export remove its staging folder and say so, with 128 + the
//! signal as the exit code, and so for every command that writes (synth, import, train, eval);
//! a batch slice stopped mid-batch keeps its complete targets, recorded, and its rerun ends as an
//! uninterrupted one; a run killed outright (SIGKILL), which no handler sees, has its staging
//! folder removed by the next run into the same folder; two runs into one folder; the same
//! bytes from any number of threads. Real processes, real signals.

#![cfg(unix)]
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests unwrap: a failure is the report

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// The entries of `dir`, sorted.
fn entries(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

/// The staging folder in `dir`, once it holds a written frame (the export is under way).
fn staging_with_frames(dir: &Path, child: &mut Child) -> PathBuf {
    let start = Instant::now();
    loop {
        assert!(child.try_wait().unwrap().is_none(), "the export ended before it was stopped");
        let staging = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().path())
            .find(|p| p.file_name().unwrap().to_string_lossy().starts_with(".facefuse-staging-"));
        if let Some(s) = staging.filter(|s| std::fs::read_dir(s).map_or(0, Iterator::count) > 0) {
            return s;
        }
        assert!(start.elapsed() < Duration::from_secs(300), "no frames written in 5 minutes");
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// A long export (600 frames with GIF and video) into `dir/out`.
fn long_export(dir: &Path) -> Child {
    Command::new(env!("CARGO_BIN_EXE_facefuse"))
        .args(["export", "--expression", "happy", "--frames", "600", "--video", "--backend", "cpu"])
        .arg("--out")
        .arg(dir.join("out"))
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// A one-frame export into `out`, run to its end.
fn short_export(out: &Path) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_facefuse"))
        .args(["export", "--expression", "happy", "--phi", "1", "--backend", "cpu", "--out"])
        .arg(out)
        .output()
        .unwrap()
}

fn kill(child: &Child, signal: libc::c_int) {
    // SAFETY: kill(2) on our own child's pid, which has not been waited for (still ours).
    let sent = unsafe { libc::kill(child.id() as libc::pid_t, signal) };
    assert_eq!(sent, 0, "kill({}, {signal})", child.id());
}

#[test]
fn a_stopped_export_removes_its_staging_and_says_so() {
    for (signal, code) in [(libc::SIGTERM, 143), (libc::SIGINT, 130)] {
        let dir = tempfile::tempdir().unwrap();
        let mut child = long_export(dir.path());
        staging_with_frames(dir.path(), &mut child);
        kill(&child, signal);
        let out = child.wait_with_output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(code), "{signal}: {stderr}");
        let said = format!("interrupted: nothing written to {}", dir.path().join("out").display());
        assert!(stderr.contains(&said), "{signal}: {stderr}");
        assert!(entries(dir.path()).is_empty(), "{signal} left {:?}", entries(dir.path()));
    }
}

#[test]
fn a_killed_run_s_staging_is_removed_by_the_next_run() {
    let dir = tempfile::tempdir().unwrap();
    let mut child = long_export(dir.path());
    let staging = staging_with_frames(dir.path(), &mut child);
    kill(&child, libc::SIGKILL);
    child.wait().unwrap();
    assert!(staging.exists(), "SIGKILL runs no handler: the staging folder stays");
    let next = short_export(&dir.path().join("next"));
    let stderr = String::from_utf8_lossy(&next.stderr);
    assert!(next.status.success(), "{stderr}");
    assert!(!staging.exists(), "the killed run's staging is still there");
    let said =
        format!("removed {}, left by a facefuse run (pid {})", staging.display(), child.id());
    assert!(stderr.contains(&said), "{stderr}");
    assert_eq!(entries(dir.path()), ["next"]);
}

/// Of two exports into one folder at once without `--force`, one writes and the other refuses,
/// naming the first's pid; stopped, the first leaves nothing, its claim included.
#[test]
fn two_exports_into_one_folder_do_not_both_write_it() {
    let dir = tempfile::tempdir().unwrap();
    let mut first = long_export(dir.path());
    staging_with_frames(dir.path(), &mut first);
    let second = short_export(&dir.path().join("out"));
    let stderr = String::from_utf8_lossy(&second.stderr);
    assert_eq!(second.status.code(), Some(1), "{stderr}");
    let said = format!(
        "output folder {} is being written by another facefuse (pid {})",
        dir.path().join("out").display(),
        first.id()
    );
    assert!(stderr.contains(&said), "{stderr}");
    kill(&first, libc::SIGTERM);
    assert_eq!(first.wait().unwrap().code(), Some(143));
    assert!(entries(dir.path()).is_empty(), "left {:?}", entries(dir.path()));
}

/// The same inputs give the same bytes: an export on the CPU reference with one worker thread
/// and with four, and twice with four, writes identical files (frames, sheet, GIF).
#[test]
fn exports_are_byte_identical_on_any_number_of_threads() {
    let dir = tempfile::tempdir().unwrap();
    let export = |name: &str, threads: &str| {
        let out = dir.path().join(name);
        let o = Command::new(env!("CARGO_BIN_EXE_facefuse"))
            .args(["export", "--expression", "surprise", "--frames", "3", "--backend", "cpu"])
            .arg("--out")
            .arg(&out)
            .env("RAYON_NUM_THREADS", threads)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        entries(&out)
            .into_iter()
            .map(|f| (std::fs::read(out.join(&f)).unwrap(), f))
            .collect::<Vec<_>>()
    };
    let one = export("one", "1");
    let four = export("four", "4");
    assert!(one.len() >= 5, "{} files", one.len());
    assert!(one == four, "one thread and four differ");
    assert!(four == export("again", "4"), "two runs differ");
}

/// Every file under `dir`, by its path relative to `dir`, with its bytes.
fn tree(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    fn walk(root: &Path, dir: &Path, out: &mut BTreeMap<String, Vec<u8>>) {
        for e in std::fs::read_dir(dir).unwrap() {
            let path = e.unwrap().path();
            if path.is_dir() {
                walk(root, &path, out);
            } else {
                let rel = path.strip_prefix(root).unwrap().to_string_lossy().into_owned();
                out.insert(rel, std::fs::read(&path).unwrap());
            }
        }
    }
    let mut out = BTreeMap::new();
    walk(dir, dir, &mut out);
    out
}

/// A batch's files with their timing fields left out: the `seconds` a target took, in each line
/// of `results/*.jsonl` and in each completion record `.facefuse-batch/done/*.json`. Every other
/// byte of every file stays.
fn without_timings(files: BTreeMap<String, Vec<u8>>) -> BTreeMap<String, Vec<u8>> {
    let strip = |text: &str| {
        let mut v: serde_json::Value = serde_json::from_str(text).unwrap();
        assert!(v["seconds"].is_number(), "no seconds in {text}");
        v.as_object_mut().unwrap().remove("seconds");
        v.to_string()
    };
    files
        .into_iter()
        .map(|(name, bytes)| {
            let text = || String::from_utf8(bytes.clone()).unwrap();
            let kept = if name.starts_with("results/") {
                text().lines().map(|l| strip(l) + "\n").collect::<String>().into_bytes()
            } else if name.starts_with(".facefuse-batch/done/") {
                strip(&text()).into_bytes()
            } else {
                bytes
            };
            (name, kept)
        })
        .collect()
}

/// Four faces (128², with their landmark files) in `dir/faces`, for a batch.
fn batch_faces(dir: &Path) -> PathBuf {
    let faces = dir.join("faces");
    std::fs::create_dir(&faces).unwrap();
    for (i, name) in ["ada", "bo", "cy", "di"].iter().enumerate() {
        let person = facefuse::generator::subject(42, i);
        person.render(None, 128).save(faces.join(format!("{name}.png"))).unwrap();
        let pts = facefuse::landmarks::pts::format(
            &person.landmarks_at(None, 128),
            facefuse::landmarks::pts::Origin::OneBased,
        );
        std::fs::write(faces.join(format!("{name}.pts")), pts).unwrap();
    }
    faces
}

/// `facefuse export --targets faces --out out` with a batch's options (the frames, the sheet,
/// the GIF and the video of one expression on the CPU reference) and `extra`.
fn batch(faces: &Path, out: &Path, extra: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_facefuse"));
    c.args(["export", "--expression", "fear", "--frames", "4", "--gif-size", "64", "--video"])
        .args(["--backend", "cpu", "--targets"])
        .arg(faces)
        .arg("--out")
        .arg(out)
        .args(extra);
    for var in ["SLURM_ARRAY_TASK_ID", "SLURM_ARRAY_TASK_COUNT", "JOB_COMPLETION_INDEX"] {
        c.env_remove(var);
    }
    c
}

fn run_to_end(mut command: Command) -> std::process::Output {
    let out = command.output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    out
}

/// The lines of a slice's results log.
fn results(log: &Path) -> Vec<serde_json::Value> {
    let text = std::fs::read_to_string(log).unwrap_or_default();
    // A line is whole once its newline is there.
    let whole = &text[..text.rfind('\n').map_or(0, |i| i + 1)];
    whole.lines().map(|l| serde_json::from_str(l).unwrap()).collect()
}

/// A slice stopped once its first target is complete keeps what is complete, recorded, and
/// nothing of the target in progress, says so and exits 128 + the signal; the same command
/// again completes it, and the folder is then the uninterrupted slice's, byte for byte but the
/// seconds each target took.
#[test]
fn a_stopped_slice_keeps_its_complete_targets_and_resumes() {
    let cases =
        [(&["--shard", "0/1"], libc::SIGINT, 130, 4), (&["--shard", "1/2"], libc::SIGTERM, 143, 2)];
    for (shard, signal, code, total) in cases {
        let dir = tempfile::tempdir().unwrap();
        let faces = batch_faces(dir.path());
        let out = dir.path().join("out");
        let label = shard[1];
        let log = out.join(format!("results/shard-{}.jsonl", label.replace('/', "-of-")));
        // The uninterrupted slice, moved aside: the same --out, so the same recorded options.
        run_to_end(batch(&faces, &out, shard));
        let whole = dir.path().join("whole");
        std::fs::rename(&out, &whole).unwrap();

        let mut child = batch(&faces, &out, shard)
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        // Stopped once a target is complete (its line is in the log) and the next one has
        // written a file into its staging folder.
        let in_progress = |partial: &Path| {
            std::fs::read_dir(partial)
                .into_iter()
                .flatten()
                .any(|t| std::fs::read_dir(t.unwrap().path()).is_ok_and(|mut f| f.next().is_some()))
        };
        let start = Instant::now();
        while results(&log).is_empty() || !in_progress(&out.join(".facefuse-batch/partial")) {
            assert!(child.try_wait().unwrap().is_none(), "the slice ended before it was stopped");
            assert!(start.elapsed() < Duration::from_secs(120), "no target complete in 2 minutes");
            std::thread::sleep(Duration::from_millis(5));
        }
        kill(&child, signal);
        let stopped = child.wait_with_output().unwrap();
        let stderr = String::from_utf8_lossy(&stopped.stderr);
        assert_eq!(stopped.status.code(), Some(code), "{label}: {stderr}");
        let lines = results(&log);
        let complete: Vec<&str> = lines.iter().map(|l| l["target"].as_str().unwrap()).collect();
        let mine: Vec<&str> = match label {
            "0/1" => vec!["ada", "bo", "cy", "di"],
            _ => vec!["bo", "di"],
        };
        assert!(!complete.is_empty() && complete.len() < total, "{label}: {complete:?}");
        assert_eq!(complete, mine[..complete.len()], "{label}");
        let said = format!(
            "interrupted: target {} was in progress and left nothing; {} of slice {label}'s \
             {total} targets are complete in {}, each recorded in {}; the same command again \
             exports the other {}",
            mine[complete.len()],
            complete.len(),
            out.display(),
            log.display(),
            total - complete.len()
        );
        assert!(stderr.contains(&said), "{label}: {stderr}");
        // In the folder: the complete targets' outputs, their records and lines, and nothing
        // else (no staging, no part of the target in progress, no temporary file).
        let mut expected: Vec<String> = vec![".facefuse-batch/batch.json".into()];
        for line in &lines {
            assert_eq!(line["status"], "done");
            let target = line["target"].as_str().unwrap();
            expected.push(format!(".facefuse-batch/done/{target}.json"));
            let outputs = line["outputs"].as_array().unwrap();
            assert_eq!(outputs.len(), 7, "4 frames, the sheet, the GIF and the video");
            expected.extend(outputs.iter().map(|o| o.as_str().unwrap().to_string()));
        }
        expected.push(log.strip_prefix(&out).unwrap().to_string_lossy().into_owned());
        expected.sort();
        assert_eq!(tree(&out).into_keys().collect::<Vec<_>>(), expected, "{label}");
        assert_eq!(entries(&out.join(".facefuse-batch/partial")), Vec::<String>::new());
        assert_eq!(entries(dir.path()), ["faces", "out", "whole"]);

        let rerun = run_to_end(batch(&faces, &out, shard));
        let again = String::from_utf8_lossy(&rerun.stderr);
        let skipped = format!("{} already complete, skipped", complete.len());
        assert!(again.contains(&skipped), "{label}: {again}");
        let (got, want) = (without_timings(tree(&out)), without_timings(tree(&whole)));
        assert_eq!(got.keys().collect::<Vec<_>>(), want.keys().collect::<Vec<_>>(), "{label}");
        for (name, bytes) in &want {
            assert!(&got[name] == bytes, "{label}: {name} differs from the uninterrupted slice's");
        }
    }
}

/// A batch without --shard is one staged folder: stopped after its first target it leaves
/// nothing, says how to keep complete targets, and the same command again writes what an
/// uninterrupted batch writes.
#[test]
fn a_stopped_unsharded_batch_leaves_nothing_and_runs_again_whole() {
    let dir = tempfile::tempdir().unwrap();
    let faces = batch_faces(dir.path());
    let out = dir.path().join("out");
    let mut child =
        batch(&faces, &out, &[]).stdout(Stdio::null()).stderr(Stdio::piped()).spawn().unwrap();
    // The first target is complete once the second's first frame is in the staging folder.
    let staging = staging_with_frames(dir.path(), &mut child);
    let start = Instant::now();
    while !staging.join("bo_fear_fusion_phi0.000.png").exists() {
        assert!(child.try_wait().unwrap().is_none(), "the batch ended before it was stopped");
        assert!(start.elapsed() < Duration::from_secs(120), "no second target in 2 minutes");
        std::thread::sleep(Duration::from_millis(5));
    }
    kill(&child, libc::SIGINT);
    let stopped = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&stopped.stderr);
    assert_eq!(stopped.status.code(), Some(130), "{stderr}");
    let said = format!("interrupted: nothing written to {}\n", out.display());
    assert!(stderr.contains(&said), "{stderr}");
    let hint = "interrupted: a batch without --shard is written whole; with --shard 0/1 it keeps \
                each target as it completes, and the same command again exports the rest\n";
    assert!(stderr.contains(hint), "{stderr}");
    assert_eq!(entries(dir.path()), ["faces"]);

    run_to_end(batch(&faces, &out, &[]));
    let whole = dir.path().join("whole");
    run_to_end(batch(&faces, &whole, &[]));
    let (got, want) = (tree(&out), tree(&whole));
    assert_eq!(got.len(), 4 * 7, "{:?}", got.keys());
    assert!(got == want, "the rerun differs from an uninterrupted batch");
}

/// A CK+ tree (two subjects) and a CSV listing of four posed synthetic subjects, in `dir`, for
/// the importers.
fn import_inputs(dir: &Path) -> (PathBuf, PathBuf) {
    let tree = dir.join("ck");
    facefuse::generator::ckplus::write(&tree, 7, 2, &|| {}).unwrap();
    let dataset = facefuse::dataset::Dataset::synthetic_posed(7, 4, &[], 0.0);
    let mut csv = String::from("subject,expression,intensity,image,landmarks\n");
    for s in &dataset.subjects {
        let faces = std::iter::once(("neutral", &s.neutral))
            .chain(s.expressions.iter().map(|(e, f)| (e.name(), f)));
        for (k, (expression, face)) in faces.enumerate() {
            let (image, pts) = (format!("{}-{k}.png", s.id), format!("{}-{k}.pts", s.id));
            face.load_image().unwrap().save(dir.join(&image)).unwrap();
            let text = facefuse::landmarks::pts::format(
                &face.landmarks,
                facefuse::landmarks::pts::Origin::OneBased,
            );
            std::fs::write(dir.join(&pts), text).unwrap();
            csv += &format!("{},{expression},,{image},{pts}\n", s.id);
        }
    }
    let listing = dir.join("faces.csv");
    std::fs::write(&listing, csv).unwrap();
    (tree, listing)
}

/// Every command that writes, stopped mid-run by SIGINT: the output's folder holds what it held
/// before (here a file of the user's), the run says what it did not write and exits 130. A
/// command that stages a folder is stopped once its staging folder is there; `train`, which
/// writes one file at its end, half a second in.
#[test]
fn every_writing_command_stopped_leaves_nothing() {
    let inputs = tempfile::tempdir().unwrap();
    let (tree, listing) = import_inputs(inputs.path());
    let (tree, listing) = (tree.to_str().unwrap(), listing.to_str().unwrap());
    let commands: [(&str, &[&str], &str); 6] = [
        ("synth", &["synth"], "out"),
        ("import ckplus", &["import", "ckplus", tree], "out"),
        ("import list", &["import", "list", listing], "out"),
        ("train", &["train"], "model.json"),
        ("eval", &["eval", "--subjects", "12", "--folds", "2"], "out"),
        ("export", &["export", "--expression", "all", "--backend", "cpu"], "out"),
    ];
    for (what, args, output) in commands {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("mine.txt"), "the user's").unwrap();
        let out = dir.path().join(output);
        let mut child = Command::new(env!("CARGO_BIN_EXE_facefuse"))
            .args(args)
            .arg("--out")
            .arg(&out)
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let start = Instant::now();
        loop {
            assert!(child.try_wait().unwrap().is_none(), "{what} ended before it was stopped");
            let staging = entries(dir.path()).iter().any(|e| e.starts_with(".facefuse-staging-"));
            if staging || (what == "train" && start.elapsed() > Duration::from_millis(500)) {
                break;
            }
            assert!(start.elapsed() < Duration::from_secs(60), "{what}: no staging in a minute");
            std::thread::sleep(Duration::from_millis(5));
        }
        kill(&child, libc::SIGINT);
        let stopped = child.wait_with_output().unwrap();
        let stderr = String::from_utf8_lossy(&stopped.stderr);
        assert_eq!(stopped.status.code(), Some(130), "{what}: {stderr}");
        let said = format!("interrupted: nothing written to {}\n", out.display());
        assert!(stderr.ends_with(&said), "{what}: {stderr}");
        assert_eq!(entries(dir.path()), ["mine.txt"], "{what}");
        assert_eq!(std::fs::read_to_string(dir.path().join("mine.txt")).unwrap(), "the user's");
    }
}
