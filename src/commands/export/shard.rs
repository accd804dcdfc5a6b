//! One slice of a batch export on a cluster (`export --targets … --shard K/N`, or a Slurm job
//! array, or a Kubernetes Indexed Job): which targets are this process's, and the folder that
//! every slice writes into, where each target's files appear only when complete and a rerun
//! skips what is done (docs/design.md "Batches on a cluster").
//!
//! The folder, beside the frames (laid out exactly as an unsharded export lays them out):
//!
//! - `.facefuse-batch/batch.json`: the options the batch was started with; a slice run with
//!   other options is refused, so that a resumed batch never mixes two exports;
//! - `.facefuse-batch/partial/TARGET/`: a target being exported, moved into the folder file by
//!   file when it is complete (a leftover of a killed run is cleared when the target restarts:
//!   only its own slice ever exports it);
//! - `.facefuse-batch/done/TARGET.json`: the completion record, written last; a target with one
//!   is skipped on a rerun;
//! - `results/shard-K-of-N.jsonl`: a line per target this slice ran (done or failed), appended.
//!
//! A signal (SIGINT, SIGTERM) removes the target in progress's staging folder and leaves the
//! complete targets as they are: a target's files, its line and its record are written as one
//! uninterrupted step (`io::uninterrupted`).

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

use anyhow::{Context as _, Result, bail};
use facefuse::io;

use super::targets::{BatchTarget, Finder};
use super::{Export, Job};
use crate::cli::ExportArgs;

/// The slice this process exports: K of N, and what chose it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Shard {
    /// K, from 0.
    pub index: usize,
    /// N.
    pub count: usize,
    /// Where K and N came from, for messages.
    pub source: String,
}

/// A variable of the environment, read through `env` (the process's, or a test's).
fn var(env: &dyn Fn(&str) -> Option<String>, name: &str) -> Option<String> {
    env(name).filter(|v| !v.trim().is_empty())
}

/// The whole number in variable `name`.
fn number(env: &dyn Fn(&str) -> Option<String>, name: &str) -> Result<Option<usize>> {
    match var(env, name) {
        None => Ok(None),
        Some(v) => v.trim().parse().map(Some).map_err(|_| {
            anyhow::anyhow!("the environment variable {name} is '{v}', not a whole number")
        }),
    }
}

impl Shard {
    /// The slice of `--shard K/N`; without it, of a Slurm job array (SLURM_ARRAY_TASK_ID,
    /// counted from SLURM_ARRAY_TASK_MIN in steps of SLURM_ARRAY_TASK_STEP, of
    /// SLURM_ARRAY_TASK_COUNT) or of a Kubernetes Indexed Job (JOB_COMPLETION_INDEX, of
    /// `--shards N`); `None` when nothing names one.
    pub fn choose(
        shard: Option<(usize, usize)>,
        shards: Option<u32>,
        env: &dyn Fn(&str) -> Option<String>,
    ) -> Result<Option<Shard>> {
        if let Some((index, count)) = shard {
            return Ok(Some(Shard { index, count, source: "--shard".into() }));
        }
        if let Some(count) = shards {
            let count = count as usize;
            let Some(index) = number(env, "JOB_COMPLETION_INDEX")? else {
                bail!(
                    "--shards {count} takes this pod's slice from JOB_COMPLETION_INDEX, which is \
                     not set (a Kubernetes Indexed Job sets it; elsewhere give --shard K/{count})"
                );
            };
            if index >= count {
                bail!(
                    "JOB_COMPLETION_INDEX is {index}, but --shards {count} numbers the slices \
                     from 0 to {} (set --shards to the Job's completions)",
                    count - 1
                );
            }
            return Ok(Some(Shard { index, count, source: "JOB_COMPLETION_INDEX".into() }));
        }
        if let Some(id) = number(env, "SLURM_ARRAY_TASK_ID")? {
            let Some(count) = number(env, "SLURM_ARRAY_TASK_COUNT")? else {
                bail!(
                    "SLURM_ARRAY_TASK_ID is set but SLURM_ARRAY_TASK_COUNT is not: give --shard \
                     K/N"
                );
            };
            let min = number(env, "SLURM_ARRAY_TASK_MIN")?.unwrap_or(0);
            let step = number(env, "SLURM_ARRAY_TASK_STEP")?.unwrap_or(1).max(1);
            let offset = id.checked_sub(min).filter(|o| o % step == 0);
            let index = offset.map(|o| o / step).filter(|&k| k < count);
            let Some(index) = index else {
                bail!(
                    "SLURM_ARRAY_TASK_ID {id} is not one of {count} array tasks from {min} in \
                     steps of {step}: give --shard K/N"
                );
            };
            return Ok(Some(Shard { index, count, source: "SLURM_ARRAY_TASK_ID".into() }));
        }
        if var(env, "JOB_COMPLETION_INDEX").is_some() {
            log::info!("JOB_COMPLETION_INDEX is set but --shards is not: exporting every target");
        }
        Ok(None)
    }

    /// Whether target `i` of the sorted targets is in this slice.
    pub fn takes(&self, i: usize) -> bool {
        i % self.count == self.index
    }

    /// `K/N`.
    pub fn label(&self) -> String {
        format!("{}/{}", self.index, self.count)
    }
}

/// The hidden folder of a batch's bookkeeping.
const BOOKS: &str = ".facefuse-batch";
/// The folder of the slices' result logs.
pub const RESULTS: &str = "results";

/// The shared output folder of a sharded batch.
pub struct BatchDir {
    root: PathBuf,
    results: std::fs::File,
    results_path: PathBuf,
}

impl BatchDir {
    /// Opens (or starts) the batch folder `root` for `shard`, whose options are `settings`:
    /// refuses a folder that holds other files, or a batch started with other settings.
    pub fn open(root: &Path, shard: &Shard, settings: &str) -> Result<BatchDir> {
        let books = root.join(BOOKS);
        if root.exists() {
            if !root.is_dir() {
                bail!("output {} exists and is not a folder", root.display());
            }
            let mut entries = std::fs::read_dir(root)
                .with_context(|| format!("reading output folder {}", root.display()))?;
            if !books.is_dir() && entries.next().is_some() {
                bail!(
                    "output folder {} holds files and is not a batch that --shard started: \
                     give a new or empty --out (every slice of the batch the same)",
                    root.display()
                );
            }
        }
        for dir in [books.join("done"), books.join("partial"), root.join(RESULTS)] {
            std::fs::create_dir_all(&dir)
                .with_context(|| format!("cannot write output {}", dir.display()))?;
        }
        check_settings(&books.join("batch.json"), settings)?;
        let name = format!("shard-{}-of-{}.jsonl", shard.index, shard.count);
        let results_path = root.join(RESULTS).join(name);
        let results = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&results_path)
            .with_context(|| format!("cannot write {}", results_path.display()))?;
        Ok(BatchDir { root: root.to_path_buf(), results, results_path })
    }

    /// The log this slice appends to.
    pub fn results_path(&self) -> &Path {
        &self.results_path
    }

    /// Whether target `name` is complete.
    pub fn is_done(&self, name: &str) -> bool {
        self.done_record(name).is_file()
    }

    fn done_record(&self, name: &str) -> PathBuf {
        self.root.join(BOOKS).join("done").join(format!("{name}.json"))
    }

    /// An empty staging folder for target `name` (what a killed run left there removed), which
    /// a signal removes.
    pub fn stage(&self, name: &str) -> Result<StagedTarget> {
        let dir = self.root.join(BOOKS).join("partial").join(name);
        if dir.exists() {
            std::fs::remove_dir_all(&dir)
                .with_context(|| format!("cannot clear {}", dir.display()))?;
        }
        io::uninterrupted(|| {
            std::fs::create_dir_all(&dir)
                .with_context(|| format!("cannot write {}", dir.display()))?;
            Ok(StagedTarget { _interrupt: io::OnInterrupt::remove(vec![dir.clone()]), path: dir })
        })
    }

    /// Moves the files of target `name`'s staging folder into the batch folder, appends `line`
    /// to the results log and writes its completion record (the line), uninterrupted; the
    /// staging folder is removed.
    pub fn complete(
        &mut self,
        name: &str,
        staged: StagedTarget,
        line: &serde_json::Value,
    ) -> Result<()> {
        io::uninterrupted(|| {
            let dir = &staged.path;
            let files = std::fs::read_dir(dir)
                .with_context(|| format!("reading {}", dir.display()))?
                .map(|e| e.map(|e| e.path()))
                .collect::<std::io::Result<Vec<_>>>()
                .with_context(|| format!("reading {}", dir.display()))?;
            for file in files {
                let Some(file_name) = file.file_name() else { continue };
                let to = self.root.join(file_name);
                std::fs::rename(&file, &to)
                    .with_context(|| format!("moving {} into place", to.display()))?;
            }
            // The line before the record: a complete target always has its line.
            self.log(line)?;
            let path = self.done_record(name);
            let text = serde_json::to_string_pretty(line)? + "\n";
            io::write_atomic(&path, text.as_bytes())
                .with_context(|| format!("writing {}", path.display()))?;
            std::fs::remove_dir(dir).with_context(|| format!("removing {}", dir.display()))?;
            drop(staged);
            Ok(())
        })
    }

    /// Removes target `name`'s staging folder after a failure and appends `line` to the log.
    pub fn discard(&mut self, staged: StagedTarget, line: &serde_json::Value) -> Result<()> {
        io::uninterrupted(|| {
            let _ = std::fs::remove_dir_all(&staged.path);
            drop(staged);
            self.log(line)
        })
    }

    /// Appends `line` to this slice's results log, flushed.
    fn log(&mut self, line: &serde_json::Value) -> Result<()> {
        let text = serde_json::to_string(line)? + "\n";
        self.results
            .write_all(text.as_bytes())
            .and_then(|()| self.results.flush())
            .with_context(|| format!("writing {}", self.results_path.display()))
    }
}

/// A target's staging folder in the batch's bookkeeping, which a signal removes.
#[derive(Debug)]
pub struct StagedTarget {
    path: PathBuf,
    /// Its registration with the signal handler.
    _interrupt: io::OnInterrupt,
}

impl StagedTarget {
    /// The folder to write the target into.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

/// Exports the targets of `shard` into its batch folder, each target's files moved in when
/// complete with a record; skips complete targets, and records a failed one and goes on.
/// Fails at the end if any target failed. A signal leaves the complete targets and says so.
pub(super) fn run(
    export: &Export<'_>,
    job: &Job,
    phis: &[f32],
    shard: &Shard,
    batch: &[BatchTarget],
    finder: &Finder<'_>,
) -> Result<()> {
    let args = export.args;
    let mine: Vec<&BatchTarget> =
        batch.iter().enumerate().filter(|(i, _)| shard.takes(*i)).map(|(_, t)| t).collect();
    let settings =
        format!("{:?}", ExportArgs { shard: None, shards: None, force: false, ..args.clone() });
    let mut dir = BatchDir::open(&args.out, shard, &settings)?;
    let todo: Vec<&BatchTarget> = mine.iter().copied().filter(|t| !dir.is_done(&t.name)).collect();
    let skipped = mine.len() - todo.len();
    eprintln!(
        "slice {} (from {}): {} of the batch's {} targets; {skipped} already complete, skipped",
        shard.label(),
        shard.source,
        mine.len(),
        batch.len()
    );
    let bar = crate::commands::progress_bar(
        (todo.len() * job.frames_per_target(phis.len())) as u64,
        "rendering",
    );
    let progress = Arc::new(Progress {
        complete: AtomicUsize::new(skipped),
        current: std::sync::Mutex::new(None),
    });
    let said = {
        let (progress, label, total) = (progress.clone(), shard.label(), mine.len());
        let (out, results) = (args.out.clone(), dir.results_path().to_path_buf());
        io::OnInterrupt::say(vec![], move || progress.said(&label, total, &out, &results))
    };
    let slice = Export { bar: bar.clone(), log: Default::default(), ..*export };
    let mut failed = 0;
    for t in &todo {
        progress.start(&t.name);
        let staged = dir.stage(&t.name)?;
        let line = export_target(&slice, shard, t, &staged, job, phis, finder);
        let complete = line["status"] == "done";
        io::uninterrupted(|| {
            if complete {
                dir.complete(&t.name, staged, &line)?;
            } else {
                failed += 1;
                let message = line["error"].as_str().unwrap_or_default();
                bar.suspend(|| eprintln!("error: target {}: {message}", t.name));
                dir.discard(staged, &line)?;
            }
            progress.end(complete);
            Ok::<_, anyhow::Error>(())
        })?;
    }
    drop(said);
    bar.finish_and_clear();
    let done = todo.len() - failed;
    println!(
        "slice {}: {done} targets exported, {skipped} skipped (already complete), {failed} \
         failed, into {} (results in {})",
        shard.label(),
        args.out.display(),
        dir.results_path().display()
    );
    if failed > 0 {
        bail!(
            "{failed} of the slice's {} targets failed (their errors are in {}); a rerun \
             retries them and skips the complete ones",
            todo.len(),
            dir.results_path().display()
        );
    }
    Ok(())
}

/// Exports target `t` into `staged` with the options of `slice`: its results line, status
/// `done` with its outputs, or `failed` with the error.
fn export_target(
    slice: &Export<'_>,
    shard: &Shard,
    t: &BatchTarget,
    staged: &StagedTarget,
    job: &Job,
    phis: &[f32],
    finder: &Finder<'_>,
) -> serde_json::Value {
    let started = std::time::Instant::now();
    let dir = staged.path();
    let target = Export { dir, bar: slice.bar.clone(), log: Default::default(), ..*slice };
    let outcome = t.read(finder).and_then(|(named, found)| {
        let mut files = Vec::new();
        if let Some(f) = found {
            files.push(crate::commands::landmarks::write_beside(dir, &f.file, &f.shape)?);
        }
        files.extend(target.target(&named, job, phis)?);
        Ok(files)
    });
    let log = target.log.into_inner();
    let mut line = serde_json::json!({
        "target": t.name,
        "image": t.image,
        "landmarks": t.landmarks,
        "shard": shard.label(),
        "samples": log.samples,
        "warnings": log.warnings,
        "seconds": (started.elapsed().as_secs_f64() * 1000.0).round() / 1000.0,
    });
    match outcome {
        Ok(files) => {
            let names: Vec<String> = files
                .iter()
                .filter_map(|f| f.file_name().map(|n| n.to_string_lossy().into_owned()))
                .collect();
            line["status"] = "done".into();
            line["outputs"] = names.into();
        }
        Err(e) => {
            line["status"] = "failed".into();
            line["error"] = crate::commands::message(&e).into();
        }
    }
    line
}

/// Where a slice is, for what a signal says.
struct Progress {
    /// The slice's targets complete in the folder.
    complete: AtomicUsize,
    /// The target being exported.
    current: std::sync::Mutex<Option<String>>,
}

impl Progress {
    fn start(&self, name: &str) {
        *self.current.lock().unwrap_or_else(std::sync::PoisonError::into_inner) =
            Some(name.to_string());
    }

    /// The current target has ended, `complete` or failed.
    fn end(&self, complete: bool) {
        if complete {
            self.complete.fetch_add(1, Ordering::Relaxed);
        }
        *self.current.lock().unwrap_or_else(std::sync::PoisonError::into_inner) = None;
    }

    /// What an interrupted slice `label` of `total` targets says, writing into `out` with its
    /// log `results`.
    fn said(&self, label: &str, total: usize, out: &Path, results: &Path) -> String {
        let complete = self.complete.load(Ordering::Relaxed);
        let current = self.current.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        let what = match current.as_deref() {
            Some(name) => format!("target {name} was in progress and left nothing"),
            None => "between two targets".to_string(),
        };
        format!(
            "{what}; {complete} of slice {label}'s {total} targets are complete in {}, each \
             recorded in {}; the same command again exports the other {}",
            out.display(),
            results.display(),
            total - complete
        )
    }
}

/// Records `settings` in `path` if the batch is new; otherwise refuses other settings.
fn check_settings(path: &Path, settings: &str) -> Result<()> {
    let record = serde_json::json!({ "version": 1, "settings": settings });
    let text = serde_json::to_string_pretty(&record)? + "\n";
    let dir = path.parent().unwrap_or(Path::new("."));
    // The first slice to get here records the batch; the others read what it recorded. A
    // small file: written uninterrupted, so that a signal leaves no temporary file.
    let recorded = io::uninterrupted(|| {
        let mut tmp = tempfile::Builder::new()
            .prefix(".facefuse-")
            .tempfile_in(dir)
            .with_context(|| format!("cannot write {}", path.display()))?;
        tmp.write_all(text.as_bytes())
            .with_context(|| format!("cannot write {}", path.display()))?;
        Ok::<_, anyhow::Error>(tmp.persist_noclobber(path).is_ok())
    })?;
    if recorded {
        return Ok(());
    }
    let found = std::fs::read_to_string(path)
        .with_context(|| format!("reading the batch record {}", path.display()))?;
    let found: serde_json::Value = serde_json::from_str(&found)
        .with_context(|| format!("reading the batch record {}", path.display()))?;
    if found["settings"].as_str() != Some(settings) {
        let root = dir.parent().unwrap_or(dir);
        bail!(
            "output folder {} holds a batch exported with other options than this run's (its \
             record: {}); run every slice with the same options, or give a new --out",
            root.display(),
            path.display()
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn env<'a>(vars: &'a [(&'a str, &'a str)]) -> impl Fn(&str) -> Option<String> + 'a {
        move |name| vars.iter().find(|(k, _)| *k == name).map(|(_, v)| v.to_string())
    }

    #[test]
    fn the_slice_comes_from_the_flag_slurm_or_kubernetes() {
        let none = env(&[]);
        assert_eq!(Shard::choose(None, None, &none).unwrap(), None);
        let flag = Shard::choose(Some((2, 5)), None, &none).unwrap().unwrap();
        assert_eq!((flag.index, flag.count, flag.label()), (2, 5, "2/5".to_string()));
        assert!(flag.takes(7) && !flag.takes(8));

        // An array 1-10 (Slurm numbers from 1 when asked): task 4 is slice 3.
        let slurm = env(&[
            ("SLURM_ARRAY_TASK_ID", "4"),
            ("SLURM_ARRAY_TASK_COUNT", "10"),
            ("SLURM_ARRAY_TASK_MIN", "1"),
        ]);
        let s = Shard::choose(None, None, &slurm).unwrap().unwrap();
        assert_eq!((s.index, s.count, s.source.as_str()), (3, 10, "SLURM_ARRAY_TASK_ID"));
        // --shard wins over the environment.
        assert_eq!(Shard::choose(Some((0, 2)), None, &slurm).unwrap().unwrap().count, 2);
        let stepped = env(&[
            ("SLURM_ARRAY_TASK_ID", "5"),
            ("SLURM_ARRAY_TASK_COUNT", "3"),
            ("SLURM_ARRAY_TASK_STEP", "2"),
        ]);
        let e = Shard::choose(None, None, &stepped).unwrap_err().to_string();
        assert_eq!(
            e,
            "SLURM_ARRAY_TASK_ID 5 is not one of 3 array tasks from 0 in steps of 2: give \
             --shard K/N"
        );
        let no_count = env(&[("SLURM_ARRAY_TASK_ID", "1")]);
        let e = Shard::choose(None, None, &no_count).unwrap_err().to_string();
        assert!(e.contains("SLURM_ARRAY_TASK_COUNT is not"), "{e}");

        let k8s = env(&[("JOB_COMPLETION_INDEX", "6")]);
        let s = Shard::choose(None, Some(8), &k8s).unwrap().unwrap();
        assert_eq!((s.index, s.count), (6, 8));
        let e = Shard::choose(None, Some(4), &k8s).unwrap_err().to_string();
        assert!(e.contains("JOB_COMPLETION_INDEX is 6, but --shards 4"), "{e}");
        let e = Shard::choose(None, Some(4), &none).unwrap_err().to_string();
        assert!(e.contains("which is not set"), "{e}");
        let bad = env(&[("JOB_COMPLETION_INDEX", "x")]);
        let e = Shard::choose(None, Some(4), &bad).unwrap_err().to_string();
        assert_eq!(e, "the environment variable JOB_COMPLETION_INDEX is 'x', not a whole number");
        // Without --shards a pod's index alone does not shard.
        assert_eq!(Shard::choose(None, None, &k8s).unwrap(), None);
    }

    #[test]
    fn a_batch_folder_refuses_strangers_and_other_settings() {
        let root = tempfile::tempdir().unwrap();
        let out = root.path().join("out");
        let shard = Shard { index: 0, count: 2, source: "--shard".into() };
        let mut batch = BatchDir::open(&out, &shard, "a").unwrap();
        // Another slice with the same settings joins; other settings are refused.
        let other = Shard { index: 1, ..shard.clone() };
        BatchDir::open(&out, &other, "a").unwrap();
        let e = BatchDir::open(&out, &other, "b").err().unwrap().to_string();
        assert!(e.contains("other options than this run's"), "{e}");

        let staged = batch.stage("t").unwrap();
        let partial = staged.path().to_path_buf();
        std::fs::write(partial.join("t.png"), "png").unwrap();
        assert!(!batch.is_done("t"));
        batch.complete("t", staged, &serde_json::json!({"target": "t"})).unwrap();
        assert!(batch.is_done("t") && !partial.exists());
        assert_eq!(std::fs::read_to_string(out.join("t.png")).unwrap(), "png");
        let staged = batch.stage("u").unwrap();
        std::fs::write(staged.path().join("u.png"), "half").unwrap();
        batch.discard(staged, &serde_json::json!({"target": "u"})).unwrap();
        assert!(!batch.is_done("u") && !out.join("u.png").exists());
        assert_eq!(std::fs::read_dir(out.join(".facefuse-batch/partial")).unwrap().count(), 0);
        // A line per target, the complete one's before its record.
        let log = std::fs::read_to_string(batch.results_path()).unwrap();
        assert_eq!(log, "{\"target\":\"t\"}\n{\"target\":\"u\"}\n");
        let record = std::fs::read_to_string(out.join(".facefuse-batch/done/t.json")).unwrap();
        assert_eq!(record, "{\n  \"target\": \"t\"\n}\n");

        let stranger = root.path().join("mine");
        std::fs::create_dir(&stranger).unwrap();
        std::fs::write(stranger.join("keep.txt"), "mine").unwrap();
        let e = BatchDir::open(&stranger, &shard, "a").err().unwrap().to_string();
        assert!(e.contains("holds files and is not a batch"), "{e}");
        assert_eq!(std::fs::read_dir(&stranger).unwrap().count(), 1);
    }
}
