//! Counting frames: their times ([`FrameStats`]) and, for tests and measurements, the countdown
//! to closing the window ([`AutoExit`], [`Countdown`]) with what the run ended with
//! ([`Outcome`]).

use std::path::PathBuf;
use std::time::Instant;

use super::panel_cache::CacheStats;

/// Frame-time statistics (the time between two `ui` calls, and the time spent in one).
///
/// An interval is a frame's cost only when the frame before asked for the next at once (φ
/// playing, a drag, a measurement); after an idle frame it is the wait for the next event, and
/// is left out of the readout (an idle window read "644.9 ms/frame").
#[derive(Clone, Debug, Default)]
pub struct FrameStats {
    last: Option<Instant>,
    /// Whether the last frame came straight after one that asked for it: the window is busy,
    /// and `interval_ms` is its frame time.
    pub busy: bool,
    /// Smoothed frame interval of busy frames, milliseconds.
    pub interval_ms: f64,
    /// Smoothed time in `Viewer::ui`, milliseconds.
    pub ui_ms: f64,
    /// Every frame interval since start, milliseconds (for `--exit-after-frames` reports).
    pub intervals: Vec<f64>,
}

impl FrameStats {
    /// A frame starts at `now`, `asked` whether the frame before asked for it at once: smooths
    /// the interval since the last one into the readout when it was asked for, and records it
    /// when `record`.
    pub fn frame(&mut self, now: Instant, record: bool, asked: bool) {
        self.busy = asked;
        if let Some(last) = self.last {
            let ms = (now - last).as_secs_f64() * 1e3;
            if asked {
                self.interval_ms = smooth(self.interval_ms, ms);
            }
            if record {
                self.intervals.push(ms);
            }
        }
        self.last = Some(now);
    }

    /// A frame's `ui` took `ms` milliseconds.
    pub fn ui_took(&mut self, ms: f64) {
        self.ui_ms = smooth(self.ui_ms, ms);
    }

    /// Mean and 95th percentile of the recorded intervals, and their number, skipping the first
    /// `skip` (start-up).
    pub fn summary(&self, skip: usize) -> Option<(f64, f64, usize)> {
        let mut v: Vec<f64> = self.intervals.iter().skip(skip).copied().collect();
        if v.is_empty() {
            return None;
        }
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        v.sort_by(f64::total_cmp);
        let p95 = v[((v.len() as f64 * 0.95) as usize).min(v.len() - 1)];
        Some((mean, p95, v.len()))
    }
}

/// An exponential moving average over about ten frames, starting at the first value (not at 0,
/// which would show a readout climbing for a second after start).
fn smooth(old: f64, new: f64) -> f64 {
    if old == 0.0 { new } else { old * 0.9 + new * 0.1 }
}

/// Run-to-exit options for tests: exit after a number of frames, optionally saving a
/// screenshot of the window first.
#[derive(Clone, Debug, Default)]
pub struct AutoExit {
    /// Close the window this many frames after the plans are built.
    pub after_frames: Option<u64>,
    /// Save the window here (PNG) at that frame, then close.
    pub screenshot: Option<PathBuf>,
}

/// What an auto-exiting run ended with, read by [`super::run`] after the window closes.
#[derive(Debug, Default)]
pub struct Outcome {
    /// Errors that make the run fail (a screenshot that could not be written).
    pub errors: Vec<String>,
    /// Set once the screenshot is written.
    pub screenshot_done: bool,
    /// Frame statistics at exit.
    pub stats: FrameStats,
    /// How the side panel was drawn.
    pub controls: CacheStats,
}

/// Frames to wait for a requested screenshot before giving up.
pub const SCREENSHOT_PATIENCE: u64 = 600;

/// The countdown of an [`AutoExit`] run: frames counted once the plans are built (on worker
/// threads, while frames go on), a screenshot asked for at the last one, the window closed once
/// it is written (or given up on).
#[derive(Clone, Debug, Default)]
pub struct Countdown {
    auto_exit: AutoExit,
    /// Frames counted so far.
    frames: u64,
}

/// What to do at the end of a frame ([`Countdown::tick`]).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Tick {
    /// Ask for a screenshot of this frame, to be saved here.
    pub screenshot: Option<PathBuf>,
    /// Close the window.
    pub close: bool,
    /// Closing without the screenshot, which did not arrive within [`SCREENSHOT_PATIENCE`]
    /// frames.
    pub screenshot_missing: bool,
}

impl Countdown {
    /// The countdown `auto_exit` asks for (none where it asks for no exit).
    pub fn new(auto_exit: AutoExit) -> Countdown {
        Countdown { auto_exit, frames: 0 }
    }

    /// Whether the run closes itself: then frames come as fast as they can and their times are
    /// recorded.
    pub fn is_running(&self) -> bool {
        self.auto_exit.after_frames.is_some()
    }

    /// The end of a frame: `plans_done` when no plan is under way, `screenshot_done` once the
    /// screenshot asked for is written.
    pub fn tick(&mut self, plans_done: bool, screenshot_done: bool) -> Tick {
        let Some(n) = self.auto_exit.after_frames else { return Tick::default() };
        if !plans_done {
            return Tick::default();
        }
        self.frames += 1;
        let last = n.max(1);
        let shot = &self.auto_exit.screenshot;
        let mut tick = Tick::default();
        if self.frames == last {
            tick.screenshot = shot.clone();
        }
        let waited = self.frames >= last + SCREENSHOT_PATIENCE;
        if self.frames >= last && (shot.is_none() || screenshot_done || waited) {
            tick.close = true;
            tick.screenshot_missing = shot.is_some() && !screenshot_done;
        }
        tick
    }
}

#[cfg(test)]
mod tests {
    use std::time::Duration;

    use super::*;

    #[test]
    fn intervals_are_smoothed_and_recorded_when_asked() {
        let mut stats = FrameStats::default();
        let t0 = Instant::now();
        stats.frame(t0, true, true);
        assert!(stats.intervals.is_empty(), "no interval before the second frame");
        stats.frame(t0 + Duration::from_millis(20), true, true);
        assert_eq!(stats.interval_ms, 20.0);
        stats.frame(t0 + Duration::from_millis(30), false, true);
        assert!((stats.interval_ms - (20.0 * 0.9 + 10.0 * 0.1)).abs() < 1e-9);
        assert_eq!(stats.intervals, [20.0]);
    }

    #[test]
    fn an_idle_wait_is_not_a_frame_time() {
        let mut stats = FrameStats::default();
        let t0 = Instant::now();
        stats.frame(t0, false, true);
        stats.frame(t0 + Duration::from_millis(10), false, true);
        assert!((stats.interval_ms - 10.0).abs() < 0.01, "{}", stats.interval_ms);
        // Half a second of waiting for an event, then a frame: not a frame time.
        stats.frame(t0 + Duration::from_millis(510), true, false);
        assert!(!stats.busy);
        assert!((stats.interval_ms - 10.0).abs() < 0.01, "{}", stats.interval_ms);
        assert_eq!(stats.intervals, [500.0], "a measurement records every interval");
    }

    #[test]
    fn the_summary_skips_start_up() {
        let mut stats = FrameStats { intervals: vec![500.0, 500.0], ..FrameStats::default() };
        stats.intervals.extend((1..=20).map(f64::from));
        let (mean, p95, n) = stats.summary(2).unwrap();
        assert_eq!((mean, p95, n), (10.5, 20.0, 20));
        assert_eq!(stats.summary(22), None);
    }

    #[test]
    fn frames_count_once_the_plans_are_built() {
        let mut countdown = Countdown::new(AutoExit { after_frames: Some(3), screenshot: None });
        assert!(countdown.is_running());
        for _ in 0..10 {
            assert_eq!(countdown.tick(false, false), Tick::default());
        }
        assert!(!countdown.tick(true, false).close);
        assert!(!countdown.tick(true, false).close);
        assert_eq!(countdown.tick(true, false), Tick { close: true, ..Tick::default() });

        let mut never = Countdown::default();
        assert!(!never.is_running());
        assert_eq!(never.tick(true, true), Tick::default());
    }

    #[test]
    fn the_window_closes_once_the_screenshot_is_written_or_given_up() {
        let path = PathBuf::from("shot.png");
        let auto_exit = AutoExit { after_frames: Some(2), screenshot: Some(path.clone()) };
        let mut countdown = Countdown::new(auto_exit.clone());
        assert_eq!(countdown.tick(true, false), Tick::default());
        let at_last = countdown.tick(true, false);
        assert_eq!(at_last, Tick { screenshot: Some(path.clone()), ..Tick::default() });
        // Asked once; waiting for it.
        assert_eq!(countdown.tick(true, false), Tick::default());
        let written = countdown.tick(true, true);
        assert_eq!(written, Tick { close: true, ..Tick::default() });

        let mut countdown = Countdown::new(auto_exit);
        let ticks: Vec<Tick> =
            (0..2 + SCREENSHOT_PATIENCE).map(|_| countdown.tick(true, false)).collect();
        let closed = ticks.iter().position(|t| t.close).map(|i| i as u64 + 1);
        assert_eq!(closed, Some(2 + SCREENSHOT_PATIENCE));
        assert!(ticks.last().unwrap().screenshot_missing);
    }
}
