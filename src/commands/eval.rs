//! `facefuse eval`: the paper's comparisons, measured on a dataset, into a report folder.

use anyhow::Result;
use facefuse::dataset::Dataset;
use facefuse::{generator, io};

use super::progress_bar;
use crate::cli;

/// `facefuse eval`: the report folder is staged, so that nothing appears unless all is written.
pub fn run(args: &cli::EvalArgs) -> Result<()> {
    let staged = io::StagedDir::new(&args.out, args.force)?;
    let mut dataset = match &args.dataset {
        Some(dir) => Dataset::open(dir)?,
        None => {
            Dataset::synthetic(generator::BUILTIN_SEED, generator::BUILTIN_SUBJECTS, args.size, &[])
        }
    };
    if let Some(n) = args.subjects {
        dataset.subjects.truncate(n);
    }
    let options = facefuse::eval::EvalOptions { folds: args.folds, ..Default::default() };
    let bar = progress_bar(0, "evaluating");
    let (summary, seconds) =
        facefuse::eval::write(&dataset, &options, staged.path(), &|done, total| {
            bar.set_length(total);
            bar.set_position(done);
        })?;
    bar.finish_and_clear();
    let out = staged.commit()?;
    println!("{summary}\nwrote {} in {seconds:.1} s", out.display());
    Ok(())
}
