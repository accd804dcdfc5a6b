//! `facefuse train`: the shape model (and the profiles for finding landmarks) as a model file.

use anyhow::{Result, bail};
use facefuse::landmarks;
use facefuse::shape::asm::ModeChoice;

use super::{load_dataset, progress_bar, train_model};
use crate::cli;

pub fn run(args: cli::TrainArgs) -> Result<()> {
    if args.out.exists() && !args.force {
        bail!("model file {} exists (pass --force to replace it)", args.out.display());
    }
    // Said on a signal; what a signal stops writes nothing (the model's temporary file is
    // removed, `io::write_atomic`).
    let said = format!("nothing written to {}", args.out.display());
    let said = facefuse::io::OnInterrupt::say(vec![], move || said.clone());
    let dataset = load_dataset(&args.data)?;
    let modes = match args.modes {
        Some(k) => ModeChoice::Count(k),
        None => ModeChoice::Variance(args.variance),
    };
    let start = std::time::Instant::now();
    let model = train_model(&dataset, modes)?;
    let elapsed = start.elapsed();
    // The profiles for finding landmarks in photos (68-point faces only): every face's image.
    let model = if dataset.num_points() == landmarks::ibug68::NUM_POINTS {
        let bar = progress_bar(0, "learning the profiles for finding landmarks");
        let learnt = facefuse::locate::learn(&dataset, model, &|done, total| {
            bar.set_length(total as u64);
            bar.set_position(done as u64);
        });
        bar.finish_and_clear();
        learnt?
    } else {
        eprintln!(
            "note: {} has {}-point faces; the model finds no landmarks in photos (68-point faces \
             only)",
            dataset.name,
            dataset.num_points()
        );
        model
    };
    // The error names the file ("cannot write model file …"). Once saved, the model stays.
    facefuse::io::uninterrupted(|| {
        drop(said);
        model.save(&args.out)
    })?;
    let summary = model.summary();
    println!(
        "trained on {} subjects ({} points, {} modes, {:.1} % of the variance) in {:.1} ms; wrote {}",
        summary.num_subjects,
        summary.num_points,
        summary.num_modes,
        summary.explained_variance_kept * 100.0,
        elapsed.as_secs_f64() * 1e3,
        args.out.display()
    );
    Ok(())
}
