//! Export of the current sequence from the viewer, on a background thread so the window stays
//! live: frames (PNG), a contact sheet and a GIF, streamed, into a folder staged with [`io::StagedDir`]
//! (nothing appears until all is written). The files are those of `facefuse export`.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

use crate::export::{self, SequenceOutputs};
use crate::io;
use crate::plan::{Mix, SynthesisPlan};
use crate::render::{Backend, FrameRenderer, GpuContext};

/// The frames of a timeline to export: the mix of `plans`, frame i at intensities
/// `frames[i]`, at `fps`.
#[derive(Debug)]
pub struct TimelineFrames {
    /// The mix's parts.
    pub plans: Vec<Arc<SynthesisPlan>>,
    /// Each frame's intensities, one per part.
    pub frames: Vec<Vec<f32>>,
    /// Frames per second (the GIF's pace).
    pub fps: f32,
}

/// A running or finished export.
#[derive(Debug)]
pub struct ExportJob {
    /// Frames rendered so far.
    done: Arc<AtomicUsize>,
    /// Frames in the sequence.
    total: usize,
    /// The outcome once the thread is done: the folder written, or what went wrong.
    result: Arc<Mutex<Option<Result<PathBuf, String>>>>,
}

impl ExportJob {
    /// Starts exporting `num_frames` frames of `plan` (φ = i / (n − 1)) named `stem` into `out`
    /// (absent or empty, or any folder with `force`). With a `gpu` context the frames come from
    /// the same wgpu pipeline as the window; without one, from the CPU reference renderer.
    pub fn start(
        plan: Arc<SynthesisPlan>,
        gpu: Option<GpuContext>,
        stem: String,
        num_frames: usize,
        out: PathBuf,
        force: bool,
        repaint: egui::Context,
    ) -> ExportJob {
        ExportJob::spawn(num_frames, repaint, move |tick| {
            write_sequence(&plan, gpu, &stem, num_frames, &out, force, tick)
        })
    }

    /// Starts exporting a timeline, named `STEM_f00000.png` …, with its sheet and its GIF
    /// (as `facefuse export --timeline`).
    pub fn start_timeline(
        timeline: TimelineFrames,
        gpu: Option<GpuContext>,
        stem: String,
        out: PathBuf,
        force: bool,
        repaint: egui::Context,
    ) -> ExportJob {
        ExportJob::spawn(timeline.frames.len(), repaint, move |tick| {
            write_timeline(&timeline, gpu, &stem, &out, force, tick)
        })
    }

    /// Runs `work` on a thread of its own, counting its ticks against `total`.
    fn spawn(
        total: usize,
        repaint: egui::Context,
        work: impl FnOnce(&(dyn Fn() + Sync)) -> Result<PathBuf, String> + Send + 'static,
    ) -> ExportJob {
        let done = Arc::new(AtomicUsize::new(0));
        let result = Arc::new(Mutex::new(None));
        let job = ExportJob { done: done.clone(), total, result: result.clone() };
        std::thread::spawn(move || {
            let outcome = work(&|| {
                done.fetch_add(1, Ordering::Relaxed);
                repaint.request_repaint();
            });
            if let Ok(mut slot) = result.lock() {
                *slot = Some(outcome);
            }
            repaint.request_repaint();
        });
        job
    }

    /// Progress in [0, 1].
    pub fn progress(&self) -> f32 {
        self.done.load(Ordering::Relaxed) as f32 / self.total.max(1) as f32
    }

    /// The outcome, once finished.
    pub fn result(&self) -> Option<Result<PathBuf, String>> {
        self.result.lock().ok().and_then(|r| r.clone())
    }
}

fn write_sequence(
    plan: &SynthesisPlan,
    gpu: Option<GpuContext>,
    stem: &str,
    num_frames: usize,
    out: &Path,
    force: bool,
    tick: &(dyn Fn() + Sync),
) -> Result<PathBuf, String> {
    let staged = io::StagedDir::new(out, force).map_err(|e| e.to_string())?;
    let mut renderer = FrameRenderer::with_fallback(gpu.as_ref(), plan, Backend::Auto, stem)
        .map_err(|e| e.to_string())?;
    let phis = export::phis(num_frames);
    export::write_sequence(
        &mut renderer,
        staged.path(),
        stem,
        &phis,
        SequenceOutputs::ALL,
        &mut || tick(),
    )
    .map_err(|e| e.to_string())?;
    staged.commit().map_err(|e| e.to_string())
}

fn write_timeline(
    timeline: &TimelineFrames,
    gpu: Option<GpuContext>,
    stem: &str,
    out: &Path,
    force: bool,
    tick: &(dyn Fn() + Sync),
) -> Result<PathBuf, String> {
    let staged = io::StagedDir::new(out, force).map_err(|e| e.to_string())?;
    let mix = Mix::new(timeline.plans.iter().map(Arc::as_ref)).map_err(|e| e.to_string())?;
    let mut renderer = FrameRenderer::with_fallback(gpu.as_ref(), mix, Backend::Auto, stem)
        .map_err(|e| e.to_string())?;
    let name = |i: usize| export::timeline_frame_name(stem, i);
    let frames = export::Frames {
        weights: &timeline.frames,
        name: &name,
        pace: export::Pace::at_fps(timeline.fps),
    };
    export::write_frames(
        &mut renderer,
        staged.path(),
        stem,
        &frames,
        SequenceOutputs::ALL,
        &mut || tick(),
    )
    .map_err(|e| e.to_string())?;
    staged.commit().map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_frames_sheet_and_gif_on_the_cpu() {
        let plan = crate::test_plan::test_plan(32, 24);
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("seq");
        let count = AtomicUsize::new(0);
        let written = write_sequence(&plan, None, "t", 3, &out, false, &|| {
            count.fetch_add(1, Ordering::Relaxed);
        })
        .unwrap();
        assert_eq!(written, out);
        assert_eq!(count.load(Ordering::Relaxed), 3);
        for name in ["t_phi0.000.png", "t_phi0.500.png", "t_phi1.000.png", "t_sheet.png", "t.gif"] {
            assert!(out.join(name).is_file(), "{name} missing");
        }
        // A second export into the now non-empty folder is refused, not overwritten.
        let again = write_sequence(&plan, None, "t", 3, &out, false, &|| {});
        assert!(again.unwrap_err().contains("not empty"));
    }
}
