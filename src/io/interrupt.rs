//! What a run stopped by SIGINT or SIGTERM undoes, and what it says: a signal ends the process
//! without running its drops, so whatever a drop would remove (a staging folder, a temporary
//! file) is registered here while it lives, and the binary's signal thread calls
//! [`abandon_staging`] before it exits (docs/design.md "Interrupted runs").
//!
//! Steps that must not be cut in two (moving a finished folder into place, a batch target's
//! files and its record) run [`uninterrupted`]: the signal thread waits for them to end, and
//! none begins after it.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, PoisonError, RwLock};

/// A message for an interrupted run to say.
type Say = Arc<dyn Fn() -> String + Send + Sync>;

/// One registration: paths to remove, and a message.
#[derive(Clone)]
struct Entry {
    id: u64,
    remove: Vec<PathBuf>,
    say: Option<Say>,
}

/// What an interrupted run removes and says, in the order registered.
static ENTRIES: Mutex<Vec<Entry>> = Mutex::new(Vec::new());
/// The id of the next registration.
static NEXT: AtomicU64 = AtomicU64::new(0);
/// Held shared by [`uninterrupted`] steps, and for good by [`abandon_staging`].
static STOP: RwLock<()> = RwLock::new(());

thread_local! {
    /// Whether this thread is inside [`uninterrupted`] (a nested call takes no second lock,
    /// which could wait forever behind a stopping signal thread).
    static HOLDING: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// A registration for an interrupted run, undone when dropped: a path this process is writing
/// (removed on a signal), or a message (said on a signal, after `interrupted: `).
#[derive(Debug)]
#[must_use = "the registration ends when it is dropped"]
pub struct OnInterrupt {
    id: u64,
}

impl OnInterrupt {
    /// On a signal, `paths` (folders or files this process is writing) are removed.
    pub fn remove(paths: Vec<PathBuf>) -> OnInterrupt {
        Self::register(paths, None)
    }

    /// On a signal, `say()` is said (`interrupted: …`); `paths` are removed.
    pub fn say(paths: Vec<PathBuf>, say: impl Fn() -> String + Send + Sync + 'static) -> Self {
        Self::register(paths, Some(Arc::new(say)))
    }

    fn register(remove: Vec<PathBuf>, say: Option<Say>) -> OnInterrupt {
        let id = NEXT.fetch_add(1, Ordering::Relaxed);
        ENTRIES.lock().unwrap_or_else(PoisonError::into_inner).push(Entry { id, remove, say });
        OnInterrupt { id }
    }
}

impl Drop for OnInterrupt {
    fn drop(&mut self) {
        let mut entries = ENTRIES.lock().unwrap_or_else(PoisonError::into_inner);
        entries.retain(|e| e.id != self.id);
    }
}

/// Runs `step` whole: a signal that comes meanwhile is handled when it ends. For short steps
/// only (renames, a small file), and never around work that waits for other threads' writes.
pub fn uninterrupted<T>(step: impl FnOnce() -> T) -> T {
    if HOLDING.with(std::cell::Cell::get) {
        return step();
    }
    let _shared = STOP.read().unwrap_or_else(PoisonError::into_inner);
    /// Clears [`HOLDING`] when the step ends, even by a panic.
    struct Release;
    impl Drop for Release {
        fn drop(&mut self) {
            HOLDING.with(|h| h.set(false));
        }
    }
    HOLDING.with(|h| h.set(true));
    let _release = Release;
    step()
}

/// For the signal handler, whose process then exits: waits for the [`uninterrupted`] steps
/// under way, lets no other begin, removes every registered path and returns the messages
/// registered, in order. A folder that another thread is still writing into is tried again for
/// a while.
pub fn abandon_staging() -> Vec<String> {
    std::mem::forget(STOP.write().unwrap_or_else(PoisonError::into_inner));
    undo_registered(|_| true)
}

/// Removes the registered paths and returns the registered messages of the registrations that
/// `which` picks.
fn undo_registered(which: impl Fn(u64) -> bool) -> Vec<String> {
    let mut entries = ENTRIES.lock().unwrap_or_else(PoisonError::into_inner).clone();
    entries.retain(|e| which(e.id));
    for path in entries.iter().flat_map(|e| &e.remove) {
        remove(path);
    }
    entries.iter().filter_map(|e| e.say.as_ref().map(|say| say())).collect()
}

/// Removes the folder or file `path`, retrying while another thread still adds files to it.
fn remove(path: &Path) {
    for _ in 0..100 {
        let removed = match std::fs::symlink_metadata(path) {
            Ok(m) if m.is_dir() => std::fs::remove_dir_all(path),
            Ok(_) => std::fs::remove_file(path),
            Err(e) => Err(e),
        };
        match removed {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                std::thread::sleep(std::time::Duration::from_millis(10));
            }
            _ => break,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// What a signal would undo of `mine`, without the lock that stops the process's writes for
    /// good (the other tests of this process go on writing) and without their registrations.
    fn undo(mine: &[&OnInterrupt]) -> Vec<String> {
        let ids: Vec<u64> = mine.iter().map(|m| m.id).collect();
        undo_registered(|id| ids.contains(&id))
    }

    #[test]
    fn a_signal_removes_what_is_registered_and_says_what_it_was_told() {
        let dir = tempfile::tempdir().unwrap();
        let (folder, file, kept) =
            (dir.path().join("staging"), dir.path().join("x.tmp"), dir.path().join("kept"));
        std::fs::create_dir(&folder).unwrap();
        std::fs::write(folder.join("frame.png"), "png").unwrap();
        for f in [&file, &kept] {
            std::fs::write(f, "x").unwrap();
        }
        let a = OnInterrupt::remove(vec![folder.clone(), file.clone()]);
        let b = OnInterrupt::say(vec![], || "nothing written to out".into());
        let c = OnInterrupt::remove(vec![kept.clone()]);
        drop(c); // a registration ends when dropped
        let said = undo(&[&a, &b]);
        assert_eq!(said, ["nothing written to out"]);
        assert!(!folder.exists() && !file.exists() && kept.exists());
    }

    #[test]
    fn uninterrupted_steps_nest() {
        assert_eq!(uninterrupted(|| uninterrupted(|| 3)), 3);
        assert!(!HOLDING.with(std::cell::Cell::get));
    }
}
