//! The command line: clap subcommands.

use std::path::PathBuf;

use clap::builder::{PossibleValuesParser, TypedValueParser};
use clap::{Args, Parser, Subcommand};
use facefuse::expression::Expression;
use facefuse::landmarks::pts::Origin;
use facefuse::locate::Finder;
use facefuse::plan::Method;
use facefuse::plan::mouth::MouthChoice;
use facefuse::render::Backend;
use facefuse::viewer::{self, ViewOptions};
use facefuse::{canonical, generator};

/// Synthesize facial expression sequences from one neutral face: Active Shape Model shape,
/// Expression Ratio Image texture, and a shape-nearest training sample that ties them together.
#[derive(Debug, Parser)]
#[command(name = "facefuse", version, about, long_about = None)]
pub struct Cli {
    /// What to do. None: open the viewer where a display exists.
    #[command(subcommand)]
    pub command: Option<Command>,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Generate a synthetic dataset (faces with ground-truth expressions) in the dataset layout.
    Synth(SynthArgs),
    /// Import a dataset of photographs (the CK+ tree, or any dataset listed in a CSV or JSON
    /// file) into the dataset layout, every face normalized into the canonical frame.
    Import(ImportArgs),
    /// Train the shape model (ASM + expression models) and write it as JSON.
    Train(TrainArgs),
    /// Summarize a landmark file (.pts, .json), a dataset folder, or a model file.
    Inspect(InspectArgs),
    /// Find a photo's 68 landmarks: detect the faces and fit a face mesh learnt on real photos,
    /// then the shape model to it (or, with --finder asm, the shape model's own search); no
    /// other tool, nothing downloaded.
    Landmarks(LandmarksArgs),
    /// Synthesize expression sequences and write frames, contact sheets and GIFs.
    ///
    /// With no options but --out it writes the paper's figure 5: happy and surprise at
    /// φ = 0, 0.2, … 1 for a built-in face outside the training set, with sheets and GIFs.
    Export(Box<ExportArgs>),
    /// Measure training, rendering (GPU and CPU reference), export throughput and batches.
    Bench(BenchArgs),
    /// Cross-validate every method against the ground truth and write a report folder.
    Eval(Box<EvalArgs>),
    /// Open the viewer: the face under a φ slider, methods, samples, overlays, export.
    View(Box<ViewArgs>),
    /// The expression slider demo: one face in all six expressions, one slider.
    Demo(Box<DemoArgs>),
}

/// A parser for a library enum of named values (`--method fusion`), so that the library needs no
/// clap: `--help` lists the names, and any other word is refused with them.
fn one_of<T: Copy + Send + Sync + 'static>(
    all: &'static [T],
    name: fn(T) -> &'static str,
) -> impl TypedValueParser<Value = T> {
    PossibleValuesParser::new(all.iter().map(|&v| name(v))).try_map(move |word: String| {
        all.iter()
            .copied()
            .find(|&v| name(v) == word)
            .ok_or_else(|| format!("unknown value {word}"))
    })
}

/// `facefuse landmarks`.
#[derive(Clone, Debug, Args)]
pub struct LandmarksArgs {
    /// The photo (PNG or JPEG).
    pub image: PathBuf,
    /// Where to write the landmarks: .pts (iBUG, 1-based) or .json. Default: the photo's name
    /// with .pts, beside it.
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// Print a JSON report on stdout (every face found, the one fitted, its landmarks, the
    /// head's pose; the search's steps and fit score with asm) instead of the summary lines.
    #[arg(long)]
    pub json: bool,
    /// A model file from `facefuse train` to search with (default: the built-in faces' model).
    #[arg(long, value_name = "FILE")]
    pub model: Option<PathBuf>,
    /// Which face to fit, from 1, largest first (default: the largest).
    #[arg(long, value_name = "K", value_parser = clap::value_parser!(u32).range(1..))]
    pub face: Option<u32>,
    /// How landmarks are found: mesh, the face mesh learnt on real photos, fitted by the
    /// shape model; or asm, the shape model's own search on the profiles it learnt (the paper's
    /// method).
    #[arg(long, default_value = "mesh", value_parser = one_of(&Finder::ALL, Finder::name))]
    pub finder: Finder,
    /// Replace an existing landmark file.
    #[arg(long)]
    pub force: bool,
}

/// `facefuse view`: the viewer.
#[derive(Clone, Debug, Args)]
pub struct ViewArgs {
    /// Dataset folder (or its manifest.json). Default: the built-in synthetic faces.
    #[arg(long, value_name = "DIR")]
    pub dataset: Option<PathBuf>,
    /// A trained model file (default: train on the dataset at start, which takes milliseconds).
    #[arg(long, value_name = "FILE")]
    pub model: Option<PathBuf>,
    /// Open this face image (PNG or JPEG) as the target. Without --target-landmarks its
    /// landmarks are found in it (see `facefuse landmarks`) and kept in memory (the landmark
    /// editor's Save writes them).
    #[arg(long, value_name = "IMG")]
    pub target: Option<PathBuf>,
    /// The target's 68 landmarks (.pts, 1-based, or .json).
    #[arg(long, value_name = "PTS", requires = "target")]
    pub target_landmarks: Option<PathBuf>,
    /// How landmarks are found: mesh, the face mesh learnt on real photos, fitted by the
    /// shape model; or asm, the shape model's own search on the profiles it learnt (the paper's
    /// method).
    #[arg(long, default_value = "mesh", value_parser = one_of(&Finder::ALL, Finder::name))]
    pub finder: Finder,
    /// Side in pixels of the built-in new face (s080), the default target.
    #[arg(long, value_name = "PX", default_value_t = canonical::CANONICAL_SIZE, value_parser = clap::value_parser!(u32).range(*viewer::FACE_SIZES.start() as i64..=*viewer::FACE_SIZES.end() as i64))]
    pub face_size: u32,
    /// The expression shown first.
    #[arg(long, default_value = "happy")]
    pub expression: Expression,
    /// The method shown first.
    #[arg(long, default_value = "fusion", value_parser = one_of(&Method::EVERY, Method::name))]
    pub method: Method,
    /// Show a second method beside the first (paper figs. 3 and 4).
    #[arg(long, value_name = "METHOD", value_parser = one_of(&Method::EVERY, Method::name))]
    pub compare: Option<Method>,
    /// Start in the mix mode with these intensities: NAME=X,… of the six basic expressions
    /// (as export --mix).
    #[arg(long, value_name = "NAME=X,…", value_parser = parse_mix, conflicts_with = "compare")]
    pub mix: Option<MixSpec>,
    /// Start with φ playing (ping-pong).
    #[arg(long)]
    pub play: bool,
    /// Start at this φ in [0, 1].
    #[arg(long, default_value_t = 1.0, value_name = "X")]
    pub phi: f32,
    /// Show the landmarks, the mesh and the ratio image over the face.
    #[arg(long)]
    pub overlays: bool,
    /// Open in the landmark editor (drag the target's points; the preview follows).
    #[arg(long, conflicts_with_all = ["mix", "compare"])]
    pub edit_landmarks: bool,
    /// Close the window N frames after its plans are built (tests, measurements); prints the
    /// frame times.
    #[arg(long, value_name = "N")]
    pub exit_after_frames: Option<u64>,
    /// The window's size in points, WIDTHxHEIGHT.
    #[arg(long, value_name = "WxH", default_value = "1280x800", value_parser = parse_window_size)]
    pub window_size: (u32, u32),
    /// With --exit-after-frames: save the window as PNG at that frame, then close.
    #[arg(long, value_name = "FILE", requires = "exit_after_frames")]
    pub screenshot: Option<PathBuf>,
    /// Switch to the next expression every SECS seconds, and to the next method after the
    /// model's expressions (soak runs: tests/soak/viewer.sh).
    #[arg(long, value_name = "SECS", value_parser = parse_seconds)]
    pub cycle_plans: Option<f32>,
}

/// A period in seconds: a finite number from 0.05 to one day.
fn parse_seconds(s: &str) -> Result<f32, String> {
    match s.parse::<f32>() {
        Ok(v) if (0.05..=86_400.0).contains(&v) => Ok(v),
        _ => Err(format!("'{s}' is not a number of seconds from 0.05 to 86400")),
    }
}

impl From<ViewArgs> for ViewOptions {
    fn from(a: ViewArgs) -> ViewOptions {
        ViewOptions {
            target: a
                .target
                .zip(a.target_landmarks)
                .map(|(image, landmarks)| viewer::FaceSource::Files(image, landmarks)),
            dataset: a.dataset,
            model: a.model,
            face_size: a.face_size,
            expression: a.expression,
            method: a.method,
            compare: a.compare,
            mix: a.mix.map(|m| m.0),
            play: a.play,
            phi: a.phi,
            overlays: a.overlays,
            edit_landmarks: a.edit_landmarks,
            finder: a.finder,
            exit_after_frames: a.exit_after_frames,
            window_size: a.window_size,
            screenshot: a.screenshot,
            cycle_plans: a.cycle_plans,
        }
    }
}

/// Parses `--window-size` (`1280x800`).
fn parse_window_size(text: &str) -> Result<(u32, u32), String> {
    let bad = || format!("'{text}' is not a window size like 1280x800");
    let (w, h) = text.split_once(['x', 'X', '×']).ok_or_else(bad)?;
    let (w, h): (u32, u32) =
        (w.trim().parse().map_err(|_| bad())?, h.trim().parse().map_err(|_| bad())?);
    let (min_w, min_h) = viewer::MIN_WINDOW;
    if w < min_w || h < min_h || w > 16_384 || h > 16_384 {
        return Err(format!("window size {w}x{h} is outside {min_w}x{min_h} … 16384x16384"));
    }
    Ok((w, h))
}

/// `facefuse demo`: one face in all six expressions at once, one slider.
#[derive(Clone, Debug, Args)]
pub struct DemoArgs {
    /// The viewer's options.
    #[command(flatten)]
    pub view: ViewArgs,
}

/// `facefuse eval`.
#[derive(Debug, Clone, Args)]
pub struct EvalArgs {
    /// Dataset folder (or its manifest.json). Default: the built-in synthetic faces.
    #[arg(long, value_name = "DIR")]
    pub dataset: Option<PathBuf>,
    /// Number of cross-validation folds over subjects (at least 2).
    #[arg(long, value_name = "K", default_value_t = facefuse::eval::DEFAULT_FOLDS)]
    pub folds: usize,
    /// Evaluate the first N subjects only (default: all).
    #[arg(long, value_name = "N")]
    pub subjects: Option<usize>,
    /// Image side of the built-in dataset, pixels (ignored with --dataset).
    #[arg(long, value_name = "PX", default_value_t = canonical::CANONICAL_SIZE, value_parser = clap::value_parser!(u32).range(64..=1024))]
    pub size: u32,
    /// Report folder (must be absent or empty unless --force).
    #[arg(long, value_name = "REPORT_DIR")]
    pub out: PathBuf,
    /// Replace a non-empty report folder.
    #[arg(long)]
    pub force: bool,
}

/// `facefuse bench`.
#[derive(Debug, Args)]
pub struct BenchArgs {
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Image sizes (square) to measure, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "256,512,1024")]
    pub sizes: Vec<u32>,
    /// Timed runs per figure (the median is reported).
    #[arg(long, default_value_t = 15)]
    pub repeats: usize,
    /// Frames of the export-throughput sequence.
    #[arg(long, default_value_t = 48)]
    pub frames: usize,
    /// Canvas of the photo-like case, WIDTHxHEIGHT: the built-in face posed off-centre in a
    /// larger picture, as in a photograph (rendered, and its landmarks found). `0x0` skips it.
    #[arg(long, default_value = "1920x1080", value_parser = parse_size)]
    pub photo: (u32, u32),
    /// Renderer: auto, gpu or cpu (cpu measures the reference only).
    #[arg(long, default_value = "auto", value_parser = one_of(&Backend::ALL, Backend::name))]
    pub backend: Backend,
    /// Instead of the figures: render N frames of the default face at the first of --sizes,
    /// a new plan (the next method and expression) every --soak-switch frames, and print the
    /// resident memory at the start (after a warm-up that builds each plan once) and the end,
    /// and the frame-time percentiles.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..))]
    pub soak: Option<u64>,
    /// Frames per plan in --soak.
    #[arg(long, value_name = "K", default_value_t = 250, requires = "soak")]
    pub soak_switch: usize,
}

/// Where the training data comes from.
#[derive(Clone, Debug, Args)]
pub struct DatasetArgs {
    /// Dataset folder (or its manifest.json), or a CK+ tree (a folder holding
    /// cohn-kanade-images/, read in place as `facefuse import ckplus` reads it). Default: the
    /// built-in synthetic faces (80 subjects, generated in memory).
    #[arg(long, value_name = "DIR")]
    pub dataset: Option<PathBuf>,
}

/// `facefuse train`.
#[derive(Debug, Args)]
pub struct TrainArgs {
    #[command(flatten)]
    pub data: DatasetArgs,
    /// Model file to write (JSON).
    #[arg(long)]
    pub out: PathBuf,
    /// Keep the fewest ASM modes that explain this fraction of the shape variance, in (0, 1].
    #[arg(long, default_value_t = 0.98, conflicts_with = "modes")]
    pub variance: f64,
    /// Keep exactly K ASM modes instead.
    #[arg(long, value_name = "K")]
    pub modes: Option<usize>,
    /// Replace an existing model file.
    #[arg(long)]
    pub force: bool,
}

/// `facefuse export`.
#[derive(Clone, Debug, Args)]
pub struct ExportArgs {
    #[command(flatten)]
    pub data: DatasetArgs,
    /// A trained model file (default: train on the dataset at start, which takes milliseconds).
    #[arg(long, value_name = "FILE")]
    pub model: Option<PathBuf>,
    /// Target: a subject of the dataset, or s080, the default, by its id. Default: with the
    /// built-in dataset, s080, a built-in face outside the training set; with --dataset, its
    /// first subject (never its own sample).
    #[arg(long, value_name = "ID", conflicts_with = "target")]
    pub subject: Option<String>,
    /// Target: any neutral face image (PNG or JPEG). Without --target-landmarks its landmarks
    /// are found in it (see `facefuse landmarks`) and written beside the outputs as
    /// landmarks.pts.
    #[arg(long, value_name = "IMG")]
    pub target: Option<PathBuf>,
    /// The target's 68 landmarks (.pts or .json).
    #[arg(long, value_name = "PTS", requires = "target")]
    pub target_landmarks: Option<PathBuf>,
    /// How landmarks are found: mesh, the face mesh learnt on real photos, fitted by the
    /// shape model; or asm, the shape model's own search on the profiles it learnt (the paper's
    /// method).
    #[arg(long, default_value = "mesh", value_parser = one_of(&Finder::ALL, Finder::name))]
    pub finder: Finder,
    /// Targets in batch: a folder of neutral face images, each beside a landmark file of the same
    /// name (face.png + face.pts or face.json), or a text file listing "IMAGE [LANDMARKS]" per
    /// line (paths relative to the list's folder; # starts a comment). An image without a
    /// landmark file has its landmarks found, written beside the outputs as NAME-landmarks.pts.
    /// One device renders them all.
    #[arg(long, value_name = "DIR|LIST", conflicts_with_all = ["subject", "target"])]
    pub targets: Option<PathBuf>,
    /// Renderer: auto (the GPU, or the CPU reference with a warning when no adapter exists), gpu
    /// (fail without an adapter), cpu (the reference renderer).
    #[arg(long, default_value = "auto", value_parser = one_of(&Backend::ALL, Backend::name))]
    pub backend: Backend,
    /// Expressions, comma-separated (anger, disgust, fear, happy, sadness, surprise, contempt),
    /// or "all": every expression the model has. Default: happy,surprise, as the paper's
    /// figure 5; with an explicit sample pair (--sample-*), the one expression the pair shows,
    /// recognized from its landmarks, in one sequence named after its expression image.
    /// Contempt needs a dataset with contempt faces, such as a CK+ import.
    #[arg(long, value_delimiter = ',')]
    pub expression: Vec<String>,
    /// A mix of expressions, one sequence from the photo to the mix (frame i at φ_i times each
    /// intensity): NAME=X,NAME=X,… with each X in [0, 1] (the sum may exceed 1; a mix that would
    /// fold the face is scaled back, with a warning). One sample per expression, chosen as for
    /// one expression; --method applies to each.
    #[arg(long, value_name = "NAME=X,…", value_parser = parse_mix, conflicts_with_all = ["expression", "timeline"])]
    pub mix: Option<MixSpec>,
    /// A keyframed sequence of mixes (JSON: {"fps": 30, "keyframes": [{"t": 0, "mix": {}},
    /// {"t": 1.5, "mix": {"happy": 0.8}, "ease": "ease-in-out"}]}; docs/usage.md "Mixed expressions
    /// and timelines"): frames NAME_timeline_METHOD_f00000.png … at the frame rate, streamed to every
    /// output as they render (a long sequence is never held in memory).
    #[arg(long, value_name = "FILE.json", conflicts_with_all = ["expression", "phi", "frames"])]
    pub timeline: Option<PathBuf>,
    /// Frames per sequence: φ = i / (N − 1), i = 0 … N − 1.
    #[arg(long, value_name = "N", default_value_t = 6, conflicts_with = "phi", value_parser = clap::value_parser!(u32).range(1..=1000))]
    pub frames: u32,
    /// A single frame at this intensity, in [0, 1].
    #[arg(long, value_name = "X", value_parser = parse_unit)]
    pub phi: Option<f32>,
    /// Synthesis method: fusion (the paper), eri (one fixed sample, Liu 2001), linear (global
    /// linear shape, eq. 1), warp (shape only, no ratio image).
    #[arg(long, default_value = "fusion", value_parser = one_of(&Method::EVERY, Method::name))]
    pub method: Method,
    /// The mouth interior: auto (the sample's mouth for a closed mouth, the target's own for one
    /// already open, so that φ = 0 stays the photo), own, or sample.
    #[arg(long, default_value = "auto", value_parser = one_of(&MouthChoice::ALL, MouthChoice::name))]
    pub mouth: MouthChoice,
    /// The fixed sample of --method eri (a subject id; default: the most average face).
    #[arg(long, value_name = "ID")]
    pub eri_sample: Option<String>,
    /// Explicit sample: neutral image A (with the three options below it replaces the chosen
    /// sample's texture, for any method but warp).
    #[arg(long, value_name = "IMG", requires_all = ["sample_neutral_landmarks", "sample_expression", "sample_expression_landmarks"])]
    pub sample_neutral: Option<PathBuf>,
    /// Landmarks of the explicit sample's neutral image.
    #[arg(long, value_name = "PTS", requires = "sample_neutral")]
    pub sample_neutral_landmarks: Option<PathBuf>,
    /// Explicit sample: expression image A'.
    #[arg(long, value_name = "IMG", requires = "sample_neutral")]
    pub sample_expression: Option<PathBuf>,
    /// Landmarks of the explicit sample's expression image.
    #[arg(long, value_name = "PTS", requires = "sample_neutral")]
    pub sample_expression_landmarks: Option<PathBuf>,
    /// Origin of .pts coordinates: 1 (iBUG, Matlab) or 0 (dlib).
    #[arg(long, default_value = "1", value_parser = one_of(&Origin::ALL, Origin::name))]
    pub landmarks_origin: Origin,
    /// Gaussian prefilter σ of the sample images, in target pixels.
    #[arg(long, value_name = "PX", default_value_t = facefuse::plan::DEFAULT_SIGMA)]
    pub sigma: f32,
    /// ε of the ratio (A' + ε) / (A + ε), in linear light.
    #[arg(long, value_name = "E", default_value_t = facefuse::plan::DEFAULT_EPSILON)]
    pub epsilon: f32,
    /// Clamp of the ratio image R, as MIN,MAX.
    #[arg(long, value_name = "MIN,MAX", default_value = "0.2,5", value_parser = parse_clamp)]
    pub ratio_clamp: (f32, f32),
    /// Render S_model(φ) itself, as the paper does (drops the target's shape detail, so the
    /// first frame is no longer exactly the input photo).
    #[arg(long)]
    pub drop_residual: bool,
    /// Output folder (must be absent or empty unless --force).
    #[arg(long)]
    pub out: PathBuf,
    /// Write a contact sheet per sequence: its frames in rows of 12 (up to 24 of them, evenly
    /// spaced), each scaled to at most 256 pixels.
    #[arg(long, default_value_t = true, action = clap::ArgAction::Set, value_name = "BOOL")]
    pub sheet: bool,
    /// Write an animated GIF per sequence (forward and back; a timeline forward, at its frame
    /// rate), one palette for the whole sequence.
    #[arg(long, default_value_t = true, action = clap::ArgAction::Set, value_name = "BOOL")]
    pub gif: bool,
    /// The GIF's longest side, pixels (never enlarged): by default the frames' long side capped
    /// at 512.
    #[arg(long, value_name = "PX", default_value_t = facefuse::export::gif::DEFAULT_GIF_SIDE, value_parser = clap::value_parser!(u32).range(16..=4096))]
    pub gif_size: u32,
    /// Also write an MP4 video (H.264, constrained baseline: every player and browser plays it)
    /// of each sequence, φ forward, at --fps: STEM.mp4 beside its frames, or FILE.mp4 when the
    /// export writes one sequence. Frames larger than 3840×2160 are scaled to fit; an odd side
    /// is padded to even by repeating its last row or column.
    #[arg(long, value_name = "FILE.mp4", num_args = 0..=1, conflicts_with = "phi")]
    pub video: Option<Option<PathBuf>>,
    /// Frames a second of the video (a timeline's video plays at the timeline's own rate).
    #[arg(long, value_name = "FPS", default_value_t = facefuse::export::video::DEFAULT_FPS, value_parser = parse_fps, conflicts_with = "timeline")]
    pub fps: f32,
    /// With --targets: export only slice K of N (K from 0 to N − 1; target i of the sorted
    /// targets is in slice i mod N), into an --out shared with the other slices. Each target's
    /// files are moved in when complete, with a record; a rerun skips complete targets, and a
    /// failed target is recorded and does not stop the slice (docs/cluster.md "Resuming and failures").
    /// Without it, SLURM_ARRAY_TASK_ID and SLURM_ARRAY_TASK_COUNT, or JOB_COMPLETION_INDEX with
    /// --shards, choose the slice.
    #[arg(long, value_name = "K/N", value_parser = parse_shard, requires = "targets")]
    pub shard: Option<(usize, usize)>,
    /// With --targets on a Kubernetes Indexed Job: the number of slices (the Job's
    /// completions); JOB_COMPLETION_INDEX gives this pod's.
    #[arg(long, value_name = "N", requires = "targets", conflicts_with = "shard", value_parser = clap::value_parser!(u32).range(1..=1_000_000))]
    pub shards: Option<u32>,
    /// Also write the mesh as JSON (triangles and every shape's vertex positions), per sequence.
    #[arg(long)]
    pub dump_mesh: bool,
    /// Replace a non-empty output folder (and an existing --video FILE).
    #[arg(long)]
    pub force: bool,
}

/// The layout `facefuse synth` writes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Layout {
    /// facefuse's dataset layout (manifest.json beside images and .pts files).
    Facefuse,
    /// The CK+ distribution tree (cohn-kanade-images/, Landmarks/, Emotion/): posed 640×490 grey
    /// sequences from neutral to peak, contempt included, with the awkward cases that
    /// `facefuse import ckplus` must leave out.
    Ckplus,
}

/// `facefuse synth`.
#[derive(Debug, Args)]
pub struct SynthArgs {
    /// Output folder (created; must be absent or empty unless --force).
    #[arg(long)]
    pub out: PathBuf,
    /// Layout of the output.
    #[arg(long, value_enum, default_value = "facefuse")]
    pub layout: Layout,
    /// Number of subjects (each gets a neutral face and the six expressions at φ = 1). Default
    /// 80; with --layout ckplus 7, the fewest that hold every expression three times.
    #[arg(long)]
    pub subjects: Option<usize>,
    /// Generator seed; the same seed writes the same bytes. The default is the built-in dataset's.
    #[arg(long, default_value_t = generator::BUILTIN_SEED)]
    pub seed: u64,
    /// Image side in pixels (the canonical 256 frame, scaled). Not with --layout ckplus.
    #[arg(long, default_value_t = canonical::CANONICAL_SIZE, value_parser = clap::value_parser!(u32).range(64..=4096))]
    pub size: u32,
    /// Intermediate intensities to write as ground truth, comma-separated, each in (0, 1),
    /// e.g. 0.25,0.5,0.75.
    #[arg(long, value_delimiter = ',', value_parser = parse_open_unit)]
    pub intensities: Vec<f32>,
    /// Write the intermediate intensities for the first K subjects only (default: all).
    #[arg(long, value_name = "K")]
    pub intensity_subjects: Option<usize>,
    /// Write raw variants instead: each subject in its own pose (rotation, scale, offset) on a
    /// larger canvas, with "frame": "raw", so that loading normalizes them by the eye centres.
    #[arg(long, conflicts_with_all = ["size", "layout"])]
    pub raw: bool,
    /// With --raw, turn each subject's head by a yaw drawn in ±DEG degrees (on a cylinder, a
    /// 2-D approximation): turned targets to try. 0 (the default) keeps the faces frontal.
    #[arg(long, value_name = "DEG", default_value_t = 0.0, requires = "raw", value_parser = parse_yaw)]
    pub yaw: f32,
    /// Also write a contact sheet PNG: one row per subject, neutral then the six expressions.
    #[arg(long, value_name = "FILE")]
    pub sheet: Option<PathBuf>,
    /// Replace a non-empty output folder (and an existing sheet file).
    #[arg(long)]
    pub force: bool,
}

/// `facefuse import`.
#[derive(Debug, Args)]
pub struct ImportArgs {
    /// What to import.
    #[command(subcommand)]
    pub source: ImportSource,
}

/// The importers.
#[derive(Debug, Subcommand)]
pub enum ImportSource {
    /// The Extended Cohn-Kanade dataset (CK+) from its distribution tree.
    ///
    /// ROOT holds cohn-kanade-images/Sxxx/yyy/*.png, Landmarks/Sxxx/yyy/*_landmarks.txt and
    /// Emotion/Sxxx/yyy/*_emotion.txt. Each labelled sequence runs from the neutral face (its
    /// first frame) to the peak (its last, φ = 1); the frames between become intensities
    /// i / (n − 1). A subject's neutral face is the first frame of its first labelled sequence.
    /// Contempt (label 2) is kept as a seventh expression. What cannot be used is left out and
    /// listed with the reason. A CK+ tree can also be used in place: --dataset ROOT.
    Ckplus(CkplusImportArgs),
    /// Any dataset listed in a CSV file (header subject,expression,intensity,image,landmarks)
    /// or a JSON array of such records; paths relative to the listing file.
    ///
    /// Intensity 0, or the expression "neutral", is the subject's neutral face; 1 (or empty) the
    /// peak; between, an intermediate intensity. Landmarks are .pts or .json files with 68
    /// iBUG points. A bad record stops the import with the file and row named.
    List(ListImportArgs),
}

/// The output of `facefuse import`.
#[derive(Debug, Args)]
pub struct ImportOutput {
    /// Output dataset folder (created; must be absent or empty unless --force).
    #[arg(long)]
    pub out: PathBuf,
    /// Replace a non-empty output folder.
    #[arg(long)]
    pub force: bool,
    /// Print the report (counts and every skipped item) as JSON on stdout.
    #[arg(long)]
    pub json: bool,
}

/// `facefuse import ckplus`.
#[derive(Debug, Args)]
pub struct CkplusImportArgs {
    /// The CK+ root folder (the one holding cohn-kanade-images/).
    pub root: PathBuf,
    #[command(flatten)]
    pub output: ImportOutput,
    /// Origin of the landmark files' pixel coordinates: 0 (the default; CK+ documents none) or 1.
    #[arg(long, default_value = "0", value_parser = one_of(&Origin::ALL, Origin::name))]
    pub landmarks_origin: Origin,
}

/// `facefuse import list`.
#[derive(Debug, Args)]
pub struct ListImportArgs {
    /// The listing: a .csv or .json file.
    pub listing: PathBuf,
    #[command(flatten)]
    pub output: ImportOutput,
    /// Origin of .pts coordinates: 1 (iBUG, Matlab) or 0 (dlib). JSON landmarks are 0-based.
    #[arg(long, default_value = "1", value_parser = one_of(&Origin::ALL, Origin::name))]
    pub landmarks_origin: Origin,
}

/// `facefuse inspect`.
#[derive(Debug, Args)]
pub struct InspectArgs {
    /// A landmark file (.pts or .json), a dataset folder (or its manifest.json), or a model file.
    pub path: PathBuf,
    /// Print machine-readable JSON instead of text.
    #[arg(long)]
    pub json: bool,
    /// Origin of .pts coordinates: 1 (iBUG, Matlab) or 0 (dlib).
    #[arg(long, default_value = "1", value_parser = one_of(&Origin::ALL, Origin::name))]
    pub landmarks_origin: Origin,
}

fn parse_unit(s: &str) -> Result<f32, String> {
    let v: f32 = s.trim().parse().map_err(|_| format!("'{s}' is not a number"))?;
    if (0.0..=1.0).contains(&v) { Ok(v) } else { Err(format!("φ = {v} is outside [0, 1]")) }
}

/// The expressions of `--mix` with their intensities, in the order given.
#[derive(Clone, Debug, PartialEq)]
pub struct MixSpec(pub Vec<(Expression, f32)>);

/// `happy=0.6,surprise=0.3`: expressions with intensities in [0, 1], each named once.
fn parse_mix(s: &str) -> Result<MixSpec, String> {
    let mut mix: Vec<(Expression, f32)> = Vec::new();
    for item in s.split(',').map(str::trim).filter(|i| !i.is_empty()) {
        let (name, value) =
            item.split_once('=').ok_or_else(|| format!("'{item}' is not NAME=INTENSITY"))?;
        let e: Expression = name.parse().map_err(|e| format!("{e}"))?;
        let v: f32 =
            value.trim().parse().map_err(|_| format!("'{}' is not a number", value.trim()))?;
        if !(0.0..=1.0).contains(&v) {
            return Err(format!("the intensity of {e} is {v}; intensities are in [0, 1]"));
        }
        if mix.iter().any(|(x, _)| *x == e) {
            return Err(format!("{e} is named twice"));
        }
        mix.push((e, v));
    }
    if mix.is_empty() {
        return Err("name at least one expression, as happy=0.6,surprise=0.3".into());
    }
    if mix.len() > facefuse::plan::MAX_PARTS {
        return Err(format!("a mix takes at most {} expressions", facefuse::plan::MAX_PARTS));
    }
    Ok(MixSpec(mix))
}

fn parse_clamp(s: &str) -> Result<(f32, f32), String> {
    let (lo, hi) = s.split_once(',').ok_or_else(|| format!("'{s}' is not MIN,MAX"))?;
    let lo: f32 = lo.trim().parse().map_err(|_| format!("'{lo}' is not a number"))?;
    let hi: f32 = hi.trim().parse().map_err(|_| format!("'{hi}' is not a number"))?;
    if lo > 0.0 && lo <= 1.0 && hi >= 1.0 && hi.is_finite() {
        Ok((lo, hi))
    } else {
        Err(format!("the ratio clamp must satisfy 0 < MIN ≤ 1 ≤ MAX, got {lo},{hi}"))
    }
}

fn parse_open_unit(s: &str) -> Result<f32, String> {
    let v: f32 = s.trim().parse().map_err(|_| format!("'{s}' is not a number"))?;
    if v > 0.0 && v < 1.0 {
        Ok(v)
    } else {
        Err(format!(
            "{v} is not strictly between 0 and 1 (φ = 0 is the neutral face, φ = 1 the peak)"
        ))
    }
}

/// A video frame rate: 1 to 240 frames a second.
fn parse_fps(s: &str) -> Result<f32, String> {
    let v: f32 = s.trim().parse().map_err(|_| format!("'{s}' is not a number"))?;
    if (1.0..=240.0).contains(&v) {
        Ok(v)
    } else {
        Err(format!("{v} frames a second is outside 1 to 240"))
    }
}

/// `K/N`: slice K (0-based) of N.
pub fn parse_shard(s: &str) -> Result<(usize, usize), String> {
    let (k, n) = s.split_once('/').ok_or_else(|| format!("expected K/N, like 0/10, not '{s}'"))?;
    let number = |v: &str| {
        v.trim().parse::<usize>().map_err(|_| format!("'{v}' in '{s}' is not a whole number"))
    };
    let (k, n) = (number(k)?, number(n)?);
    if n == 0 {
        return Err(format!("'{s}': the number of slices N must be at least 1"));
    }
    if k >= n {
        return Err(format!("'{s}': slices are numbered from 0 to {}", n - 1));
    }
    Ok((k, n))
}

/// A yaw bound in degrees, 0 to 80.
fn parse_yaw(s: &str) -> Result<f32, String> {
    let v: f32 = s.trim().parse().map_err(|_| format!("'{s}' is not a number"))?;
    if (0.0..=80.0).contains(&v) {
        Ok(v)
    } else {
        Err(format!("{v} is not between 0 and 80 degrees"))
    }
}

/// `WIDTHxHEIGHT` (or `×`), e.g. `1920x1080`.
fn parse_size(text: &str) -> Result<(u32, u32), String> {
    let (w, h) = text
        .split_once(['x', 'X', '×'])
        .ok_or_else(|| format!("expected WIDTHxHEIGHT, like 1920x1080, not '{text}'"))?;
    let number = |v: &str| v.trim().parse::<u32>().map_err(|e| format!("'{v}' in '{text}': {e}"));
    Ok((number(w)?, number(h)?))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bare_view_is_the_viewer_s_defaults() {
        let Cli { command: Some(Command::View(args)) } = Cli::parse_from(["facefuse", "view"])
        else {
            panic!("not the view command")
        };
        assert_eq!(ViewOptions::from(*args), ViewOptions::default());
    }

    #[test]
    fn named_values_parse_and_others_are_refused_with_the_names() {
        let cli = Cli::parse_from(["facefuse", "view", "--method", "eri", "--compare", "aam"]);
        let Some(Command::View(args)) = cli.command else { panic!("not the view command") };
        assert_eq!((args.method, args.compare), (Method::Eri, Some(Method::Aam)));
        let err = Cli::try_parse_from(["facefuse", "view", "--method", "paper"]).unwrap_err();
        let text = err.to_string();
        assert!(
            text.contains("'paper'") && text.contains("fusion, eri, linear, warp, aam"),
            "{text}"
        );
    }

    #[test]
    fn window_sizes_parse_and_bad_ones_say_why() {
        assert_eq!(parse_window_size("960x640"), Ok((960, 640)));
        assert_eq!(parse_window_size("1920×1080"), Ok((1920, 1080)));
        assert_eq!(
            parse_window_size("big"),
            Err("'big' is not a window size like 1280x800".into())
        );
        assert_eq!(
            parse_window_size("300x200"),
            Err("window size 300x200 is outside 720x480 … 16384x16384".into())
        );
    }
}
