//! Keyframed sequences of mixed expressions (`export --timeline FILE.json`, the viewer's
//! timeline strip): keyframes at times in seconds, each a mix of intensities, eased between, and
//! sampled at a frame rate.
//!
//! ```json
//! { "fps": 30,
//!   "keyframes": [
//!     { "t": 0,   "mix": {} },
//!     { "t": 1.5, "mix": { "happy": 0.8 } },
//!     { "t": 3,   "mix": { "happy": 0.4, "surprise": 0.6 }, "ease": "ease-in-out" } ] }
//! ```
//!
//! - `fps` (default 30) in (0, 240]; frame i is at t = i / fps, from 0 to the last keyframe's
//!   time: ⌊t_last·fps⌋ + 1 frames. Before the first keyframe the first one holds.
//! - `ease` of a keyframe shapes the segment that *ends* at it: `linear` (the default) or
//!   `ease-in-out` (smoothstep, 3u² − 2u³: the motion starts and ends at rest).
//! - An expression a keyframe does not name is at 0 there, so a mix fades in and out.
//!
//! Refused, naming the keyframe: times that do not increase, an unknown expression, an intensity
//! outside [0, 1]; and no keyframes, no expression in any keyframe, fields that do not exist.

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::expression::Expression;

/// The default frame rate.
pub const DEFAULT_FPS: f32 = 30.0;
/// The highest frame rate taken.
pub const MAX_FPS: f32 = 240.0;
/// The longest timeline taken, seconds (an hour: 108 000 frames at 30 fps).
pub const MAX_SECONDS: f32 = 3600.0;

/// How a segment moves from one keyframe to the next.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Ease {
    /// At constant speed.
    #[default]
    Linear,
    /// Smoothstep: at rest at both ends.
    EaseInOut,
}

impl Ease {
    /// The eased fraction of a segment at `u` in [0, 1].
    pub fn apply(self, u: f32) -> f32 {
        let u = u.clamp(0.0, 1.0);
        match self {
            Ease::Linear => u,
            Ease::EaseInOut => u * u * (3.0 - 2.0 * u),
        }
    }
}

/// One keyframe as the file holds it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Keyframe {
    /// Time, seconds from the start.
    pub t: f32,
    /// Intensity per expression name.
    #[serde(default)]
    pub mix: BTreeMap<String, f32>,
    /// How the segment that ends here moves.
    #[serde(default, skip_serializing_if = "is_linear")]
    pub ease: Ease,
}

fn is_linear(e: &Ease) -> bool {
    *e == Ease::Linear
}

fn default_fps() -> f32 {
    DEFAULT_FPS
}

/// A timeline as the file holds it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimelineFile {
    /// Frames per second.
    #[serde(default = "default_fps")]
    pub fps: f32,
    /// Keyframes, in time order.
    pub keyframes: Vec<Keyframe>,
}

/// What is wrong with a timeline.
#[derive(Debug, thiserror::Error)]
pub enum TimelineError {
    /// The file could not be read.
    #[error("reading the timeline {path}: {source}")]
    Read {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// Not a timeline's JSON.
    #[error("the timeline {path} is not a facefuse timeline: {source}")]
    Json {
        /// The file.
        path: String,
        /// serde's message, with line and column.
        source: serde_json::Error,
    },
    /// A rule of the module docs is broken.
    #[error("the timeline {path}: {problem}")]
    Invalid {
        /// The file (or "in the viewer").
        path: String,
        /// What is wrong, naming the keyframe.
        problem: String,
    },
}

/// A checked timeline: its expressions (in the order they first appear) and its keyframes as
/// intensities per expression.
#[derive(Clone, Debug, PartialEq)]
pub struct Timeline {
    /// Frames per second.
    pub fps: f32,
    /// The expressions any keyframe names: the parts of the mix.
    pub expressions: Vec<Expression>,
    /// (time, ease of the segment that ends there, an intensity per expression of
    /// `expressions`).
    keys: Vec<(f32, Ease, Vec<f32>)>,
}

impl TimelineFile {
    /// No keyframes yet, at [`DEFAULT_FPS`].
    pub fn empty() -> TimelineFile {
        TimelineFile { fps: DEFAULT_FPS, keyframes: Vec::new() }
    }

    /// Reads a timeline file and checks it.
    pub fn load(path: &Path) -> Result<(TimelineFile, Timeline), TimelineError> {
        let name = path.display().to_string();
        let text = std::fs::read_to_string(path)
            .map_err(|source| TimelineError::Read { path: name.clone(), source })?;
        let file: TimelineFile = serde_json::from_str(&text)
            .map_err(|source| TimelineError::Json { path: name.clone(), source })?;
        let timeline = Timeline::new(&file)
            .map_err(|problem| TimelineError::Invalid { path: name, problem })?;
        Ok((file, timeline))
    }

    /// Adds a keyframe at `t` seconds with the intensities `mix` (those at 0 left out), in time
    /// order; one already at `t` is replaced.
    pub fn insert(&mut self, t: f32, mix: &[(Expression, f32)], ease: Ease) {
        let mix = mix.iter().filter(|(_, w)| *w > 0.0).map(|(e, w)| (e.name().to_string(), *w));
        let key = Keyframe { t, mix: mix.collect(), ease };
        self.keyframes.retain(|k| k.t != t);
        let at = self.keyframes.iter().position(|k| k.t > t).unwrap_or(self.keyframes.len());
        self.keyframes.insert(at, key);
    }

    /// The file's JSON, pretty-printed.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_default() + "\n"
    }
}

impl Timeline {
    /// Reads and checks a timeline file.
    pub fn load(path: &Path) -> Result<Timeline, TimelineError> {
        TimelineFile::load(path).map(|(_, timeline)| timeline)
    }

    /// Checks a timeline; the error names the keyframe (1-based, as a person counts them).
    pub fn new(file: &TimelineFile) -> Result<Timeline, String> {
        if !(file.fps > 0.0 && file.fps <= MAX_FPS) {
            return Err(format!("fps is {}; a frame rate is in (0, {MAX_FPS}]", file.fps));
        }
        if file.keyframes.is_empty() {
            return Err("it has no keyframes".into());
        }
        let mut expressions: Vec<Expression> = Vec::new();
        let mut previous: Option<f32> = None;
        for (k, key) in file.keyframes.iter().enumerate() {
            let no = k + 1;
            if !(key.t >= 0.0 && key.t <= MAX_SECONDS) {
                return Err(format!(
                    "keyframe {no} is at t = {} s; times are in [0, {MAX_SECONDS}] seconds",
                    key.t
                ));
            }
            if let Some(before) = previous.filter(|&p| key.t <= p) {
                return Err(format!(
                    "keyframe {no} is at t = {} s, not after keyframe {k} at {before} s; times must increase",
                    key.t
                ));
            }
            previous = Some(key.t);
            for (name, &value) in &key.mix {
                let e: Expression = name.parse().map_err(|_| {
                    let names: Vec<&str> = Expression::EVERY.iter().map(|e| e.name()).collect();
                    format!(
                        "keyframe {no} names the expression '{name}'; expressions are {}",
                        names.join(", ")
                    )
                })?;
                if !(0.0..=1.0).contains(&value) {
                    return Err(format!(
                        "keyframe {no} gives {e} the intensity {value}; intensities are in [0, 1]"
                    ));
                }
                if !expressions.contains(&e) {
                    expressions.push(e);
                }
            }
        }
        if expressions.is_empty() {
            return Err(
                "no keyframe names an expression (give one a mix, as \"mix\": { \"happy\": 0.8 })"
                    .into(),
            );
        }
        let keys = file
            .keyframes
            .iter()
            .map(|key| {
                let mut w = vec![0.0; expressions.len()];
                for (name, &value) in &key.mix {
                    if let Some(i) = name
                        .parse()
                        .ok()
                        .and_then(|e: Expression| expressions.iter().position(|x| *x == e))
                    {
                        w[i] = value;
                    }
                }
                (key.t, key.ease, w)
            })
            .collect();
        Ok(Timeline { fps: file.fps, expressions, keys })
    }

    /// Length in seconds: the last keyframe's time.
    pub fn duration(&self) -> f32 {
        self.keys.last().map_or(0.0, |k| k.0)
    }

    /// Frames at `fps`: ⌊duration·fps⌋ + 1 (the first at t = 0).
    pub fn num_frames(&self) -> usize {
        (self.duration() * self.fps + 1e-4).floor() as usize + 1
    }

    /// The time of frame `i`, seconds.
    pub fn time(&self, i: usize) -> f32 {
        i as f32 / self.fps
    }

    /// Intensities of every expression at time `t` (seconds): the keyframes either side, eased
    /// by the later one's ease; the first before it, the last after it.
    pub fn weights_at(&self, t: f32) -> Vec<f32> {
        let Some(after) = self.keys.iter().position(|k| k.0 >= t) else {
            return self.keys.last().map(|k| k.2.clone()).unwrap_or_default();
        };
        if after == 0 {
            return self.keys[0].2.clone();
        }
        let (t0, _, w0) = &self.keys[after - 1];
        let (t1, ease, w1) = &self.keys[after];
        let s = ease.apply((t - t0) / (t1 - t0));
        w0.iter().zip(w1).map(|(a, b)| a + (b - a) * s).collect()
    }

    /// Intensities of frame `i`.
    pub fn frame(&self, i: usize) -> Vec<f32> {
        self.weights_at(self.time(i))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn file(text: &str) -> TimelineFile {
        serde_json::from_str(text).unwrap()
    }

    #[test]
    fn frames_ease_between_keyframes() {
        let t = Timeline::new(&file(
            r#"{ "fps": 10, "keyframes": [
                { "t": 0, "mix": {} },
                { "t": 1, "mix": { "happy": 0.8 } },
                { "t": 2, "mix": { "surprise": 1 }, "ease": "ease-in-out" } ] }"#,
        ))
        .unwrap();
        assert_eq!(t.expressions, [Expression::Happy, Expression::Surprise]);
        assert_eq!(t.num_frames(), 21);
        assert_eq!(t.frame(0), [0.0, 0.0]);
        let w = t.frame(5);
        assert!((w[0] - 0.4).abs() < 1e-6 && w[1] == 0.0, "{w:?}");
        assert_eq!(t.frame(10), [0.8, 0.0]);
        // Smoothstep at a quarter of the second segment: 0.15625 of the way.
        let w = t.weights_at(1.25);
        assert!((w[1] - 0.15625).abs() < 1e-6, "{w:?}");
        assert!((w[0] - 0.8 * (1.0 - 0.15625)).abs() < 1e-6, "{w:?}");
        assert_eq!(t.frame(20), [0.0, 1.0]);
        assert_eq!(t.weights_at(5.0), [0.0, 1.0]);
    }

    #[test]
    fn keyframes_go_in_time_order_and_round_trip() {
        let mut file = TimelineFile::empty();
        file.insert(2.0, &[(Expression::Fear, 0.5), (Expression::Happy, 0.0)], Ease::EaseInOut);
        file.insert(0.0, &[], Ease::Linear);
        file.insert(1.0, &[(Expression::Happy, 1.0)], Ease::Linear);
        file.insert(2.0, &[(Expression::Fear, 0.7)], Ease::Linear);
        let times: Vec<f32> = file.keyframes.iter().map(|k| k.t).collect();
        assert_eq!(times, [0.0, 1.0, 2.0]);
        assert_eq!(file.keyframes[2].mix, BTreeMap::from([("fear".to_string(), 0.7)]));
        let back: TimelineFile = serde_json::from_str(&file.to_json()).unwrap();
        assert_eq!(back, file);
        let t = Timeline::new(&back).unwrap();
        assert_eq!(t.expressions, [Expression::Happy, Expression::Fear]);
        assert_eq!(t.weights_at(2.0), [0.0, 0.7]);
    }

    #[test]
    fn bad_timelines_are_refused_naming_the_keyframe() {
        let err = |text: &str| Timeline::new(&file(text)).unwrap_err();
        assert_eq!(err(r#"{ "keyframes": [] }"#), "it has no keyframes");
        assert!(
            err(r#"{ "keyframes": [ { "t": 0 }, { "t": 1, "mix": {} } ] }"#)
                .starts_with("no keyframe names an expression")
        );
        assert_eq!(
            err(r#"{ "keyframes": [ { "t": 1 }, { "t": 0.5 } ] }"#),
            "keyframe 2 is at t = 0.5 s, not after keyframe 1 at 1 s; times must increase"
        );
        assert!(
            err(r#"{ "keyframes": [ { "t": 0, "mix": { "hapy": 1 } } ] }"#)
                .starts_with("keyframe 1 names the expression 'hapy'; expressions are anger,")
        );
        assert_eq!(
            err(r#"{ "keyframes": [ { "t": 0 }, { "t": 1, "mix": { "fear": 1.5 } } ] }"#),
            "keyframe 2 gives fear the intensity 1.5; intensities are in [0, 1]"
        );
        assert_eq!(
            err(r#"{ "fps": 0, "keyframes": [ { "t": 0 } ] }"#),
            "fps is 0; a frame rate is in (0, 240]"
        );
        let unknown = serde_json::from_str::<TimelineFile>(r#"{ "keyframes": [ { "time": 0 } ] }"#);
        assert!(unknown.unwrap_err().to_string().contains("unknown field `time`"));
    }
}
