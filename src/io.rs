//! File output that never leaves a half-written file: write to a temporary file in the target's
//! folder, then rename it over the target (atomic on one file system).

mod interrupt;

use std::io::Write as _;
use std::path::{Path, PathBuf};

pub use interrupt::{OnInterrupt, abandon_staging, uninterrupted};

/// Writes `bytes` to `path` atomically. The folder must exist.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    // Registered as soon as it exists, so that a signal removes it.
    let (mut tmp, registered) = uninterrupted(|| {
        let tmp = tempfile::Builder::new()
            .prefix(".facefuse-")
            .suffix(".tmp")
            .tempfile_in(dir)
            .map_err(without_temp_path)?;
        let registered = OnInterrupt::remove(vec![tmp.path().to_path_buf()]);
        Ok::<_, std::io::Error>((tmp, registered))
    })?;
    tmp.write_all(bytes)?;
    set_mode(tmp.as_file(), 0o644)?;
    tmp.as_file().sync_all()?;
    uninterrupted(|| {
        tmp.persist(path).map_err(|e| e.error)?;
        drop(registered);
        Ok(())
    })
}

/// Creates the folder `path` and its parents, uninterrupted: a writer thread that goes on while
/// a signal removes the staging folder it writes into must not create that folder again.
pub fn create_dir_all(path: &Path) -> std::io::Result<()> {
    uninterrupted(|| std::fs::create_dir_all(path))
}

/// tempfile ends its errors in `at path "…/.facefuse-….tmp"`, a name the user never gave, of a
/// file that is not there: the error without it (the caller names the file it was writing).
pub(crate) fn without_temp_path(e: std::io::Error) -> std::io::Error {
    let text = e.to_string();
    match text.rsplit_once(" at path \"") {
        Some((cause, _)) => std::io::Error::new(e.kind(), cause.to_string()),
        None => e,
    }
}

/// Temporary files are created private (0600); outputs get the usual mode of a new file.
#[cfg(unix)]
fn set_mode(file: &std::fs::File, mode: u32) -> std::io::Result<()> {
    use std::os::unix::fs::PermissionsExt as _;
    file.set_permissions(std::fs::Permissions::from_mode(mode))
}

#[cfg(not(unix))]
fn set_mode(_file: &std::fs::File, _mode: u32) -> std::io::Result<()> {
    Ok(())
}

/// Largest image side accepted (16384 px: beyond any camera; the GPU texture limit is lower).
pub const MAX_IMAGE_SIDE: u32 = 16_384;
/// Largest decoded image accepted, in bytes (1 GiB), so that a decompression bomb is refused.
pub const MAX_IMAGE_BYTES: u64 = 1 << 30;

/// An image that could not be read.
#[derive(Clone, Debug, thiserror::Error)]
#[error("image {path}: {problem}")]
pub struct ImageError {
    /// The file.
    pub path: PathBuf,
    /// What went wrong.
    pub problem: String,
}

fn limits() -> image::Limits {
    let mut limits = image::Limits::default();
    limits.max_image_width = Some(MAX_IMAGE_SIDE);
    limits.max_image_height = Some(MAX_IMAGE_SIDE);
    limits.max_alloc = Some(MAX_IMAGE_BYTES);
    limits
}

fn reader(
    path: &Path,
) -> Result<image::ImageReader<std::io::BufReader<std::fs::File>>, ImageError> {
    let err = |problem: String| ImageError { path: path.to_path_buf(), problem };
    if path.is_dir() {
        return Err(err("it is a folder, not an image file".into()));
    }
    let mut reader = image::ImageReader::open(path)
        .map_err(|e| err(format!("cannot open: {e}")))?
        .with_guessed_format()
        .map_err(|e| err(format!("cannot read: {e}")))?;
    if reader.format().is_none() {
        return Err(err("not a PNG, JPEG or GIF image".into()));
    }
    reader.limits(limits());
    Ok(reader)
}

thread_local! {
    /// Set while this thread runs a decoder inside [`read_image`]'s `catch_unwind`.
    static DECODING: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// Installs a panic hook that stays silent for a decoder's panic that [`read_image`] catches
/// (and reports as a damaged file) and hands every other panic to the hook before it. The
/// command line calls it once at start; without it such a panic is still caught, only printed.
pub fn quiet_decoder_panics() {
    let previous = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        if !DECODING.with(std::cell::Cell::get) {
            previous(info);
        }
    }));
}

/// Reads an image (PNG, JPEG, GIF) as 8-bit sRGB RGBA, refusing images larger than
/// [`MAX_IMAGE_SIDE`] or [`MAX_IMAGE_BYTES`] before decoding them.
///
/// A decoder that panics on damaged data is a damaged file to the user, not a crash: zune-jpeg
/// 0.5.15's AVX2 inverse DCT unwraps a slice past the end of its output on some corrupt JPEGs
/// (tests/fuzz, `regression_image_jpeg_decoder_panic`).
pub fn read_image(path: &Path) -> Result<image::RgbaImage, ImageError> {
    let err = |problem: String| ImageError { path: path.to_path_buf(), problem };
    let reader = reader(path)?;
    let format = reader.format().map_or("image".into(), |f| format!("{f:?}").to_uppercase());
    DECODING.with(|d| d.set(true));
    let decoded = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| reader.decode()));
    DECODING.with(|d| d.set(false));
    match decoded {
        Ok(Ok(img)) => Ok(img.into_rgba8()),
        Ok(Err(e)) => Err(err(format!("cannot decode (truncated, or not an image): {e}"))),
        Err(_) => Err(err(format!(
            "cannot decode: the {format} data is damaged (its decoder failed on it)"
        ))),
    }
}

/// Reads an image's dimensions from its header, with the limits of [`read_image`].
pub fn image_dimensions(path: &Path) -> Result<(u32, u32), ImageError> {
    let (w, h) = reader(path)?
        .into_dimensions()
        .map_err(|e| ImageError { path: path.to_path_buf(), problem: e.to_string() })?;
    if w > MAX_IMAGE_SIDE || h > MAX_IMAGE_SIDE {
        return Err(ImageError {
            path: path.to_path_buf(),
            problem: format!("{w}×{h} is larger than the {MAX_IMAGE_SIDE}-pixel limit"),
        });
    }
    Ok((w, h))
}

/// `path` if no file is there, or else the first of `STEM-2.EXT`, `STEM-3.EXT`, … beside it
/// that does not exist: a name to write under that loses nothing a user had.
pub fn first_free(path: &Path) -> PathBuf {
    let stem = path.file_stem().map_or("file".into(), |s| s.to_string_lossy().into_owned());
    let ext = path.extension().map(|e| e.to_string_lossy().into_owned());
    (1..10_000)
        .map(|k| match (k, &ext) {
            (1, _) => path.to_path_buf(),
            (k, Some(ext)) => path.with_file_name(format!("{stem}-{k}.{ext}")),
            (k, None) => path.with_file_name(format!("{stem}-{k}")),
        })
        .find(|p| !p.exists())
        .unwrap_or_else(|| path.to_path_buf())
}

/// Encodes an RGBA image as PNG and writes it atomically.
pub fn write_png(path: &Path, image: &image::RgbaImage) -> std::io::Result<()> {
    write_atomic(path, &encode_png(image)?)
}

/// Encodes an RGBA image as PNG bytes (fast compression, adaptive filters: a good size for
/// photographs at a fraction of the default level's time).
pub fn encode_png(image: &image::RgbaImage) -> std::io::Result<Vec<u8>> {
    encode_png_of(image.as_raw(), image.width(), image.height(), image::ExtendedColorType::Rgba8)
}

/// [`encode_png`] of raw pixels of any colour type (8-bit grey for CK+'s frames, say).
pub fn encode_png_of(
    pixels: &[u8],
    width: u32,
    height: u32,
    colour: image::ExtendedColorType,
) -> std::io::Result<Vec<u8>> {
    use image::ImageEncoder as _;
    let mut bytes = Vec::new();
    image::codecs::png::PngEncoder::new_with_quality(
        &mut bytes,
        image::codecs::png::CompressionType::Fast,
        image::codecs::png::FilterType::Adaptive,
    )
    .write_image(pixels, width, height, colour)
    .map_err(std::io::Error::other)?;
    Ok(bytes)
}

/// An output folder built under a temporary name beside its target and moved into place only
/// when complete, so that a failed run leaves nothing behind and an existing folder is replaced
/// only by a finished one. A signal removes it ([`OnInterrupt`]).
#[derive(Debug)]
pub struct StagedDir {
    tmp: tempfile::TempDir,
    target: PathBuf,
    /// What a signal removes (this folder, the claim) and says while it is written.
    interrupt: OnInterrupt,
    /// The claim on the target (without `force`).
    claim: Option<Claim>,
}

/// A target's claim file, removed when dropped.
#[derive(Debug)]
struct Claim(PathBuf);

impl Drop for Claim {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

/// The prefix of every staging folder's name.
const STAGING: &str = ".facefuse-staging-";
/// The suffix of a target's claim file, `.NAME.facefuse-claim` beside it.
const CLAIM: &str = ".facefuse-claim";

/// This process's mark in its staging folders' names, `PID-START` (START: its start time in
/// clock ticks after boot, so that a later process given the same pid is told apart).
fn owner_mark() -> String {
    let pid = std::process::id();
    format!("{pid}-{}", start_time(pid).unwrap_or(0))
}

/// When process `pid` started, clock ticks after boot (Linux: field 22 of /proc/PID/stat);
/// `None` where that cannot be read (no such process, or another system).
fn start_time(pid: u32) -> Option<u64> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // The command name (field 2) is in parentheses and may hold spaces: count after its end.
    let after = &stat[stat.rfind(')')? + 1..];
    after.split_whitespace().nth(19)?.parse().ok()
}

/// Claims `target` (in `parent`) for this process: creates `.NAME.facefuse-claim` beside it,
/// exclusively, holding this process's mark. A claim whose owner is gone is taken over; one
/// whose owner runs refuses ([`OutputError::Busy`]).
fn claim(target: &Path, parent: &Path) -> Result<PathBuf, OutputError> {
    let name = target.file_name().map_or("output".into(), |n| n.to_string_lossy().into_owned());
    let path = parent.join(format!(".{name}{CLAIM}"));
    let io = |source| OutputError::Io { path: target.to_path_buf(), source };
    for _ in 0..2 {
        match std::fs::OpenOptions::new().write(true).create_new(true).open(&path) {
            Ok(mut file) => {
                file.write_all(owner_mark().as_bytes()).map_err(io)?;
                return Ok(path);
            }
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                let mark = std::fs::read_to_string(&path).unwrap_or_default();
                if gone_owner(&mark).is_none() {
                    let pid = mark.split('-').next().and_then(|p| p.parse().ok()).unwrap_or(0);
                    return Err(OutputError::Busy { path: target.to_path_buf(), pid });
                }
                let _ = std::fs::remove_file(&path); // its owner is gone
            }
            Err(e) => return Err(io(e)),
        }
    }
    Err(io(std::io::Error::other("the output folder's claim could not be taken")))
}

/// The pid in an owner's mark `PID-START` ([`owner_mark`]) when that owner is no longer
/// running; `None` while it runs, or where that cannot be told (a start of 0: another system).
fn gone_owner(mark: &str) -> Option<u32> {
    let mut parts = mark.splitn(3, '-');
    let pid: u32 = parts.next()?.parse().ok()?;
    let start: u64 = parts.next()?.parse().ok()?;
    if start == 0 || !Path::new("/proc/self/stat").exists() || start_time(pid) == Some(start) {
        return None;
    }
    Some(pid)
}

/// Removes the staging folders in `parent` whose owner is no longer running (a run killed by
/// SIGKILL or a power cut, which no handler sees), each said in a warning, and such owners'
/// claims on their targets. A folder whose owner runs, or whose owner cannot be told (an older
/// name, another system), is left alone.
fn remove_dead_staging(parent: &Path) {
    let Ok(entries) = std::fs::read_dir(parent) else { return };
    for entry in entries.flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        let path = entry.path();
        if name.ends_with(CLAIM) {
            let mark = std::fs::read_to_string(&path).unwrap_or_default();
            if gone_owner(&mark).is_some() {
                let _ = std::fs::remove_file(&path);
            }
            continue;
        }
        let Some(pid) = name.strip_prefix(STAGING).and_then(gone_owner) else { continue };
        if std::fs::remove_dir_all(&path).is_ok() {
            log::warn!(
                "removed {}, left by a facefuse run (pid {pid}) that was stopped before it finished",
                path.display()
            );
        }
    }
}

/// An output folder that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    /// The target exists and holds files, and replacing was not asked for.
    #[error("output folder {0} exists and is not empty (pass --force to replace it)")]
    NotEmpty(PathBuf),
    /// The target exists and is not a folder.
    #[error("output {0} exists and is not a folder")]
    NotAFolder(PathBuf),
    /// Another facefuse process is writing the target.
    #[error(
        "output folder {path} is being written by another facefuse (pid {pid}); wait for it, or give another --out"
    )]
    Busy {
        /// The target.
        path: PathBuf,
        /// The other process.
        pid: u32,
    },
    /// A file system operation failed.
    #[error("cannot write output {path}: {source}")]
    Io {
        /// The path.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
}

impl StagedDir {
    /// Checks `target` (absent, an empty folder, or any folder with `force`) and creates the
    /// staging folder beside it.
    pub fn new(target: &Path, force: bool) -> Result<StagedDir, OutputError> {
        let io = |source| OutputError::Io { path: target.to_path_buf(), source };
        if target.exists() {
            if !target.is_dir() {
                return Err(OutputError::NotAFolder(target.to_path_buf()));
            }
            let non_empty = std::fs::read_dir(target).map_err(io)?.next().is_some();
            if non_empty && !force {
                return Err(OutputError::NotEmpty(target.to_path_buf()));
            }
        }
        let parent = match target.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        // create_dir_all says only "File exists" where a file stands in the folder's way.
        if let Some(file) = parent.ancestors().find(|a| a.exists()).filter(|a| !a.is_dir()) {
            let problem = format!("{} is a file, not a folder", file.display());
            return Err(io(std::io::Error::new(std::io::ErrorKind::NotADirectory, problem)));
        }
        std::fs::create_dir_all(&parent).map_err(io)?;
        remove_dead_staging(&parent);
        // The claim and the staging folder are registered as soon as they exist.
        uninterrupted(|| {
            // Without `force` the target is claimed, so that of two runs checking it at once
            // only one writes it; with `force` each replaces it whole, the last one winning.
            let claim = if force { None } else { Some(Claim(claim(target, &parent)?)) };
            // Another run may have finished the target between the check above and the claim.
            if claim.is_some()
                && target.is_dir()
                && std::fs::read_dir(target).map_err(io)?.next().is_some()
            {
                return Err(OutputError::NotEmpty(target.to_path_buf()));
            }
            let tmp = tempfile::Builder::new()
                .prefix(&format!("{STAGING}{}-", owner_mark()))
                .tempdir_in(&parent)
                .map_err(|e| io(without_temp_path(e)))?;
            let mut remove = vec![tmp.path().to_path_buf()];
            remove.extend(claim.as_ref().map(|c| c.0.clone()));
            let said = format!("nothing written to {}", target.display());
            let interrupt = OnInterrupt::say(remove, move || said.clone());
            Ok(StagedDir { tmp, target: target.to_path_buf(), interrupt, claim })
        })
    }

    /// The folder to write into.
    pub fn path(&self) -> &Path {
        self.tmp.path()
    }

    /// Moves the finished folder onto the target, replacing what was there; a signal meanwhile
    /// waits for it.
    pub fn commit(self) -> Result<PathBuf, OutputError> {
        let StagedDir { tmp, target, interrupt, claim } = self;
        let io = |source| OutputError::Io { path: target.clone(), source };
        let (old, result) = uninterrupted(|| {
            let staged = tmp.keep();
            let result = move_into_place(&staged, &target);
            if result.is_err() {
                let _ = std::fs::remove_dir_all(&staged);
            }
            drop((interrupt, claim));
            // What the target held, removed after; a signal meanwhile removes the rest.
            let old = result.as_ref().ok().and_then(|old| old.clone());
            let old = old.map(|old| (OnInterrupt::remove(vec![old.clone()]), old));
            (old, result)
        });
        if let Some((_registered, old)) = old {
            std::fs::remove_dir_all(&old).map_err(io)?;
        }
        result.map_err(io)?;
        Ok(target)
    }
}

/// Renames the finished folder `staged` to `target`, the folder there before moved aside into a
/// temporary folder beside it, which is returned (to be removed).
fn move_into_place(staged: &Path, target: &Path) -> std::io::Result<Option<PathBuf>> {
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt as _;
        // The staging folder was created private (0700); a finished output is a normal folder.
        std::fs::set_permissions(staged, std::fs::Permissions::from_mode(0o755))?;
    }
    if !target.exists() {
        std::fs::rename(staged, target)?;
        return Ok(None);
    }
    let parent = staged.parent().unwrap_or(Path::new("."));
    let old = tempfile::Builder::new().prefix(".facefuse-old-").tempdir_in(parent)?.keep();
    std::fs::rename(target, old.join("previous"))?;
    if let Err(e) = std::fs::rename(staged, target) {
        let _ = std::fs::rename(old.join("previous"), target);
        let _ = std::fs::remove_dir(&old);
        return Err(e);
    }
    Ok(Some(old))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_first_free_name_is_the_path_then_numbered() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("face.pts");
        assert_eq!(first_free(&path), path);
        std::fs::write(&path, "x").unwrap();
        assert_eq!(first_free(&path), dir.path().join("face-2.pts"));
        std::fs::write(dir.path().join("face-2.pts"), "x").unwrap();
        assert_eq!(first_free(&path), dir.path().join("face-3.pts"));
    }

    #[test]
    fn staged_dir_refuses_non_empty_and_replaces_with_force() {
        let root = tempfile::tempdir().unwrap();
        let target = root.path().join("out");
        std::fs::create_dir(&target).unwrap();
        std::fs::write(target.join("keep.txt"), "mine").unwrap();
        let e = StagedDir::new(&target, false).unwrap_err();
        assert_eq!(
            e.to_string(),
            format!(
                "output folder {} exists and is not empty (pass --force to replace it)",
                target.display()
            )
        );

        // A staged folder that is dropped leaves nothing behind.
        let staged = StagedDir::new(&target, true).unwrap();
        std::fs::write(staged.path().join("new.txt"), "new").unwrap();
        drop(staged);
        let names: Vec<_> =
            std::fs::read_dir(root.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert_eq!(names, vec![std::ffi::OsString::from("out")]);
        assert_eq!(std::fs::read_to_string(target.join("keep.txt")).unwrap(), "mine");

        let staged = StagedDir::new(&target, true).unwrap();
        std::fs::write(staged.path().join("new.txt"), "new").unwrap();
        staged.commit().unwrap();
        assert!(!target.join("keep.txt").exists());
        assert_eq!(std::fs::read_to_string(target.join("new.txt")).unwrap(), "new");
        assert_eq!(std::fs::read_dir(root.path()).unwrap().count(), 1);

        std::fs::write(root.path().join("file"), "x").unwrap();
        assert!(matches!(
            StagedDir::new(&root.path().join("file"), true),
            Err(OutputError::NotAFolder(_))
        ));
    }

    #[test]
    fn images_over_the_limit_and_non_images_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let text = dir.path().join("notes.png");
        std::fs::write(&text, "hello").unwrap();
        assert_eq!(
            read_image(&text).unwrap_err().problem,
            "cannot decode (truncated, or not an image): Format error decoding Png: Invalid PNG signature."
        );
        // A valid PNG header that claims 20000×20000 pixels: refused from the header alone.
        let big = dir.path().join("bomb.png");
        let mut png = Vec::new();
        {
            let mut enc = png::Encoder::new(&mut png, 20_000, 20_000);
            enc.set_color(png::ColorType::Grayscale);
            let mut w = enc.write_header().unwrap();
            let _ = w.write_image_data(&[]);
        }
        std::fs::write(&big, &png).unwrap();
        assert!(read_image(&big).unwrap_err().problem.contains("limit"), "{:?}", read_image(&big));
        let small = dir.path().join("ok.png");
        write_png(&small, &image::RgbaImage::from_pixel(3, 2, image::Rgba([1, 2, 3, 255])))
            .unwrap();
        assert_eq!(image_dimensions(&small).unwrap(), (3, 2));
        assert_eq!(read_image(&small).unwrap().get_pixel(2, 1).0, [1, 2, 3, 255]);
    }
}
