//! A batch export at scale on this machine: a listing of N targets (the first 16 built-in faces,
//! rendered once, under N names: hard links, so the listing costs no disk) exported as one batch
//! (`--targets LIST`, staged whole), as one resumable slice (`--shard 0/1`) and as 8 slices run
//! at once (`--shard K/8`), each process under `/usr/bin/time -v`. Printed per run: the wall
//! time, targets per second, the largest maximum RSS of its processes, the most open files seen
//! in `/proc/PID/fd` (sampled every 20 ms), and whether the output lists every target (a slice's
//! `results/*.jsonl`: one `done` line per target; the batch: each target's frame). A
//! measurement, not a test: the figures depend on the machine (docs/performance.md "Export at
//! scale").
//!
//! ```sh
//! cargo build --release && cargo run --release --example batch_scale -- 1000 10000
//! ```
//!
//! Arguments: the listing sizes (default 1000 10000); `FACEFUSE_SCALE_DIR` names the working
//! folder (default: a temporary one, removed at the end), `FACEFUSE_SCALE_MODES` which runs
//! (default `batch,slice,shards`). Each target is one frame (`--expression happy --phi 1
//! --sheet false --gif false`), so the figures are the batch's own costs per target: reading the
//! target, its plan, one render, one PNG, and the bookkeeping.

#![allow(clippy::unwrap_used, clippy::expect_used)] // a measurement: a failure is the report

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// The export options of every run.
const OPTIONS: [&str; 8] =
    ["--expression", "happy", "--phi", "1", "--sheet", "false", "--gif", "false"];
/// Distinct faces behind the names.
const FACES: usize = 16;
/// Slices of the sharded run.
const SHARDS: usize = 8;

fn main() {
    let sizes: Vec<usize> = std::env::args().skip(1).map(|a| a.parse().expect("a size")).collect();
    let sizes = if sizes.is_empty() { vec![1000, 10_000] } else { sizes };
    let modes = std::env::var("FACEFUSE_SCALE_MODES").unwrap_or("batch,slice,shards".into());
    let bin = binary();
    assert!(Path::new("/usr/bin/time").is_file(), "needs /usr/bin/time (apt-get install time)");
    let temp = tempfile::tempdir().unwrap();
    let work =
        std::env::var_os("FACEFUSE_SCALE_DIR").map_or(temp.path().to_path_buf(), PathBuf::from);
    std::fs::create_dir_all(&work).unwrap();
    let faces = faces(&work.join("faces"));
    println!("| targets | run | wall | targets/s | max RSS | open files | every target |");
    println!("|---|---|---|---|---|---|---|");
    for &n in &sizes {
        let listing = listing(&work, &faces, n);
        for mode in modes.split(',') {
            let out = work.join(format!("out-{mode}-{n}"));
            let _ = std::fs::remove_dir_all(&out);
            let slices: Vec<Vec<String>> = match mode {
                "batch" => vec![vec![]],
                "slice" => vec![vec!["--shard".into(), "0/1".into()]],
                "shards" => {
                    (0..SHARDS).map(|k| vec!["--shard".into(), format!("{k}/{SHARDS}")]).collect()
                }
                other => panic!("unknown mode {other}: batch, slice or shards"),
            };
            let start = Instant::now();
            let runs: Vec<Measured> =
                slices.iter().map(|extra| Measured::start(&bin, &listing, &out, extra)).collect();
            let runs: Vec<Figures> = runs.into_iter().map(Measured::finish).collect();
            let wall = start.elapsed().as_secs_f64();
            let rss = runs.iter().map(|r| r.max_rss_kb).max().unwrap_or(0);
            let fds = runs.iter().map(|r| r.max_fds).max().unwrap_or(0);
            let complete =
                if mode == "batch" { frames_complete(&out, n) } else { results_complete(&out, n) };
            println!(
                "| {n} | {mode} ({} process{}) | {wall:.1} s | {:.1} | {:.1} MB | {fds} | {complete} |",
                runs.len(),
                if runs.len() == 1 { "" } else { "es" },
                n as f64 / wall,
                rss as f64 / 1024.0,
            );
            let _ = std::fs::remove_dir_all(&out);
        }
    }
}

/// The release binary beside this example (target/release/examples/ → target/release/).
fn binary() -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    let bin = exe.parent().and_then(Path::parent).unwrap().join("facefuse");
    assert!(bin.is_file(), "{} is not built: cargo build --release", bin.display());
    bin
}

/// The first [`FACES`] built-in faces in `dir`, each an image and its landmark file.
fn faces(dir: &Path) -> Vec<(PathBuf, PathBuf)> {
    std::fs::create_dir_all(dir).unwrap();
    (0..FACES)
        .map(|i| {
            let person = facefuse::generator::subject(facefuse::generator::BUILTIN_SEED, i);
            let size = facefuse::canonical::CANONICAL_SIZE;
            let (img, pts) =
                (dir.join(format!("face{i:02}.png")), dir.join(format!("face{i:02}.pts")));
            person.render(None, size).save(&img).unwrap();
            let text = facefuse::landmarks::pts::format(
                &person.landmarks_at(None, size),
                facefuse::landmarks::pts::Origin::OneBased,
            );
            std::fs::write(&pts, text).unwrap();
            (img, pts)
        })
        .collect()
}

/// A listing of `n` targets, `tNNNNN.png` each a hard link to one of `faces`.
fn listing(work: &Path, faces: &[(PathBuf, PathBuf)], n: usize) -> PathBuf {
    let dir = work.join(format!("targets-{n}"));
    std::fs::create_dir_all(&dir).unwrap();
    let mut text = String::new();
    for i in 0..n {
        let (img, pts) = &faces[i % faces.len()];
        let name = format!("t{i:05}");
        for (from, ext) in [(img, "png"), (pts, "pts")] {
            let to = dir.join(format!("{name}.{ext}"));
            if !to.exists() && std::fs::hard_link(from, &to).is_err() {
                std::fs::copy(from, &to).unwrap();
            }
        }
        text += &format!("{name}.png {name}.pts\n");
    }
    let listing = dir.join("targets.txt");
    std::fs::write(&listing, text).unwrap();
    listing
}

/// A facefuse process under `/usr/bin/time -v`, its open files sampled while it runs.
struct Measured {
    child: std::process::Child,
    sampler: std::thread::JoinHandle<usize>,
}

/// What one process measured.
struct Figures {
    max_rss_kb: u64,
    max_fds: usize,
}

impl Measured {
    fn start(bin: &Path, listing: &Path, out: &Path, extra: &[String]) -> Measured {
        let child = Command::new("/usr/bin/time")
            .arg("-v")
            .arg(bin)
            .args(["export", "--targets"])
            .arg(listing)
            .arg("--out")
            .arg(out)
            .args(OPTIONS)
            .args(extra)
            .env_remove("SLURM_ARRAY_TASK_ID")
            .env_remove("JOB_COMPLETION_INDEX")
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let time_pid = child.id();
        let sampler = std::thread::spawn(move || {
            let mut most = 0;
            // The facefuse process is /usr/bin/time's child.
            let children = format!("/proc/{time_pid}/task/{time_pid}/children");
            while Path::new(&format!("/proc/{time_pid}")).exists() {
                let pid = std::fs::read_to_string(&children).unwrap_or_default();
                if let Some(pid) = pid.split_whitespace().next() {
                    let fds =
                        std::fs::read_dir(format!("/proc/{pid}/fd")).map_or(0, Iterator::count);
                    most = most.max(fds);
                }
                std::thread::sleep(Duration::from_millis(20));
            }
            most
        });
        Measured { child, sampler }
    }

    fn finish(self) -> Figures {
        let out = self.child.wait_with_output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "{stderr}");
        let max_rss_kb = stderr
            .lines()
            .find_map(|l| l.trim().strip_prefix("Maximum resident set size (kbytes): "))
            .and_then(|v| v.parse().ok())
            .expect("/usr/bin/time -v reports the maximum RSS");
        Figures { max_rss_kb, max_fds: self.sampler.join().unwrap() }
    }
}

/// Whether the slices' `results/*.jsonl` hold one `done` line for each of the `n` targets.
fn results_complete(out: &Path, n: usize) -> String {
    let mut done = BTreeSet::new();
    let mut lines = 0;
    for e in std::fs::read_dir(out.join("results")).unwrap() {
        for line in std::fs::read_to_string(e.unwrap().path()).unwrap().lines() {
            let v: serde_json::Value = serde_json::from_str(line).unwrap();
            lines += 1;
            if v["status"] == "done" {
                done.insert(v["target"].as_str().unwrap().to_string());
            }
        }
    }
    let all = (0..n).all(|i| done.contains(&format!("t{i:05}")));
    format!(
        "{} ({lines} lines, {} targets done)",
        if all && lines == n { "yes" } else { "NO" },
        done.len()
    )
}

/// Whether the batch folder holds each of the `n` targets' frame.
fn frames_complete(out: &Path, n: usize) -> String {
    let files = std::fs::read_dir(out).unwrap().count();
    let all = (0..n).all(|i| out.join(format!("t{i:05}_happy_fusion_phi1.000.png")).is_file());
    format!("{} ({files} files)", if all && files == n { "yes" } else { "NO" })
}
