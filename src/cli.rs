//! The command line: clap subcommands.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};
use facefuse::landmarks::pts::Origin;
use facefuse::synth;

/// Synthesize facial expression sequences from one neutral face: Active Shape Model shape,
/// Expression Ratio Image texture, and a shape-nearest training sample that ties them together.
#[derive(Debug, Parser)]
#[command(name = "facefuse", version, about, long_about = None)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Generate a synthetic dataset (faces with ground-truth expressions) in the dataset layout.
    Synth(SynthArgs),
    /// Summarize a landmark file (.pts, .json) or a dataset folder.
    Inspect(InspectArgs),
}

/// `facefuse synth`.
#[derive(Debug, Args)]
pub struct SynthArgs {
    /// Output folder (created; must be absent or empty unless --force).
    #[arg(long)]
    pub out: PathBuf,
    /// Number of subjects (each gets a neutral face and the six expressions at φ = 1).
    #[arg(long, default_value_t = synth::BUILTIN_SUBJECTS)]
    pub subjects: usize,
    /// Generator seed; the same seed writes the same bytes. The default is the built-in dataset's.
    #[arg(long, default_value_t = synth::BUILTIN_SEED)]
    pub seed: u64,
    /// Image side in pixels (the canonical 256 frame, scaled).
    #[arg(long, default_value_t = synth::CANONICAL_SIZE, value_parser = clap::value_parser!(u32).range(64..=4096))]
    pub size: u32,
    /// Intermediate intensities to write as ground truth, comma-separated, each in (0, 1),
    /// e.g. 0.25,0.5,0.75.
    #[arg(long, value_delimiter = ',', value_parser = parse_open_unit)]
    pub intensities: Vec<f32>,
    /// Write the intermediate intensities for the first K subjects only (default: all).
    #[arg(long, value_name = "K")]
    pub intensity_subjects: Option<usize>,
    /// Also write a contact sheet PNG: one row per subject, neutral then the six expressions.
    #[arg(long, value_name = "FILE")]
    pub sheet: Option<PathBuf>,
    /// Replace a non-empty output folder (and an existing sheet file).
    #[arg(long)]
    pub force: bool,
}

/// `facefuse inspect`.
#[derive(Debug, Args)]
pub struct InspectArgs {
    /// A landmark file (.pts or .json) or a dataset folder (or its manifest.json).
    pub path: PathBuf,
    /// Print machine-readable JSON instead of text.
    #[arg(long)]
    pub json: bool,
    /// Origin of .pts coordinates: 1 (iBUG, Matlab) or 0 (dlib).
    #[arg(long, value_enum, default_value = "1")]
    pub landmarks_origin: Origin,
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
