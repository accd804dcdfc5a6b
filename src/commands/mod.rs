//! The commands of the `facefuse` tool, one file each (their arguments are in `cli`): each reads
//! its arguments, calls the library and reports. Helpers more than one command uses are here.

pub mod bench;
pub mod eval;
pub mod export;
pub mod import;
pub mod inspect;
pub mod landmarks;
pub mod soak;
pub mod synth;
pub mod train;
pub mod view;

use anyhow::{Context as _, Result};
use facefuse::dataset::Dataset;
use facefuse::model::{Model, TrainOptions};
use facefuse::shape::asm::ModeChoice;
use indicatif::{ProgressBar, ProgressStyle};

use crate::cli;

/// The error and its causes on one line, leaving out a cause that the message above already quotes.
pub(crate) fn message(e: &anyhow::Error) -> String {
    let mut text = e.to_string();
    for cause in e.chain().skip(1) {
        let cause = cause.to_string();
        if !text.contains(&cause) {
            text = format!("{text}: {cause}");
        }
    }
    text
}

pub(crate) fn progress_bar(len: u64, what: &str) -> ProgressBar {
    let bar = ProgressBar::new(len);
    bar.set_style(
        ProgressStyle::with_template("{msg} [{bar:30}] {pos}/{len} {elapsed_precise} (eta {eta})")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    bar.set_message(what.to_string());
    bar
}

/// The dataset of `--dataset`, or the built-in one.
pub(crate) fn load_dataset(args: &cli::DatasetArgs) -> Result<Dataset> {
    match &args.dataset {
        Some(dir) => Ok(Dataset::open(dir)?),
        None => Ok(Dataset::builtin()),
    }
}

/// Trains the shape model on a dataset's landmarks.
pub(crate) fn train_model(dataset: &Dataset, modes: ModeChoice) -> Result<Model> {
    Model::train(&dataset.training_subjects(), &TrainOptions { modes })
        .with_context(|| format!("training on {}", dataset.name))
}
