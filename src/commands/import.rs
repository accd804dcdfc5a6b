//! `facefuse import`: a dataset on disk (CK+, or any listed in a CSV or JSON file), normalized
//! into facefuse's own layout.

use anyhow::Result;
use facefuse::io;

use super::progress_bar;
use crate::cli;

pub fn run(args: cli::ImportArgs) -> Result<()> {
    use facefuse::dataset::import;
    let output = match &args.source {
        cli::ImportSource::Ckplus(a) => &a.output,
        cli::ImportSource::List(a) => &a.output,
    };
    // Refuse a non-empty output before reading a large tree.
    let staged = io::StagedDir::new(&output.out, output.force)?;
    let imported = match &args.source {
        cli::ImportSource::Ckplus(a) => {
            let options = import::ckplus::CkplusOptions { origin: a.landmarks_origin };
            import::ckplus::read(&a.root, &options)?
        }
        cli::ImportSource::List(a) => {
            let options = import::list::ListOptions { origin: a.landmarks_origin };
            import::list::read(&a.listing, &options)?
        }
    };
    let bar = progress_bar(imported.dataset.num_images() as u64, "importing");
    let report = import::write(imported, staged, &|| bar.inc(1))?;
    bar.finish_and_clear();
    eprint!("{}", report.summary());
    if output.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        println!(
            "wrote {} subjects, {} images to {}",
            report.num_subjects,
            report.num_images,
            report.out.display()
        );
    }
    Ok(())
}
