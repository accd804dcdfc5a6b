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

use std::io::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context as _, Result, bail};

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

    /// An empty staging folder for target `name` (what a killed run left there removed).
    pub fn stage(&self, name: &str) -> Result<PathBuf> {
        let dir = self.root.join(BOOKS).join("partial").join(name);
        if dir.exists() {
            std::fs::remove_dir_all(&dir)
                .with_context(|| format!("cannot clear {}", dir.display()))?;
        }
        std::fs::create_dir_all(&dir).with_context(|| format!("cannot write {}", dir.display()))?;
        Ok(dir)
    }

    /// Moves the files of target `name`'s staging folder into the batch folder, then writes its
    /// completion record `record`; the staging folder is removed.
    pub fn complete(&self, name: &str, staged: &Path, record: &serde_json::Value) -> Result<()> {
        let files = std::fs::read_dir(staged)
            .with_context(|| format!("reading {}", staged.display()))?
            .map(|e| e.map(|e| e.path()))
            .collect::<std::io::Result<Vec<_>>>()
            .with_context(|| format!("reading {}", staged.display()))?;
        for file in files {
            let Some(file_name) = file.file_name() else { continue };
            let to = self.root.join(file_name);
            std::fs::rename(&file, &to)
                .with_context(|| format!("moving {} into place", to.display()))?;
        }
        let path = self.done_record(name);
        let text = serde_json::to_string_pretty(record)? + "\n";
        facefuse::io::write_atomic(&path, text.as_bytes())
            .with_context(|| format!("writing {}", path.display()))?;
        std::fs::remove_dir(staged).with_context(|| format!("removing {}", staged.display()))?;
        Ok(())
    }

    /// Removes target `name`'s staging folder (after a failure).
    pub fn discard(&self, staged: &Path) {
        let _ = std::fs::remove_dir_all(staged);
    }

    /// Appends `line` to this slice's results log, flushed.
    pub fn log(&mut self, line: &serde_json::Value) -> Result<()> {
        let text = serde_json::to_string(line)? + "\n";
        self.results
            .write_all(text.as_bytes())
            .and_then(|()| self.results.flush())
            .with_context(|| format!("writing {}", self.results_path.display()))
    }
}

/// Records `settings` in `path` if the batch is new; otherwise refuses other settings.
fn check_settings(path: &Path, settings: &str) -> Result<()> {
    let record = serde_json::json!({ "version": 1, "settings": settings });
    let text = serde_json::to_string_pretty(&record)? + "\n";
    let dir = path.parent().unwrap_or(Path::new("."));
    let mut tmp = tempfile::Builder::new()
        .prefix(".facefuse-")
        .tempfile_in(dir)
        .with_context(|| format!("cannot write {}", path.display()))?;
    tmp.write_all(text.as_bytes()).with_context(|| format!("cannot write {}", path.display()))?;
    // The first slice to get here records the batch; the others read what it recorded.
    if tmp.persist_noclobber(path).is_ok() {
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
        std::fs::write(staged.join("t.png"), "png").unwrap();
        assert!(!batch.is_done("t"));
        batch.complete("t", &staged, &serde_json::json!({"target": "t"})).unwrap();
        assert!(batch.is_done("t") && !staged.exists());
        assert_eq!(std::fs::read_to_string(out.join("t.png")).unwrap(), "png");
        batch.log(&serde_json::json!({"target": "t"})).unwrap();
        batch.log(&serde_json::json!({"target": "u"})).unwrap();
        let log = std::fs::read_to_string(batch.results_path()).unwrap();
        assert_eq!(log, "{\"target\":\"t\"}\n{\"target\":\"u\"}\n");

        let stranger = root.path().join("mine");
        std::fs::create_dir(&stranger).unwrap();
        std::fs::write(stranger.join("keep.txt"), "mine").unwrap();
        let e = BatchDir::open(&stranger, &shard, "a").err().unwrap().to_string();
        assert!(e.contains("holds files and is not a batch"), "{e}");
        assert_eq!(std::fs::read_dir(&stranger).unwrap().count(), 1);
    }
}
