//! `facefuse synth`: the built-in generator's faces written as a dataset (or as a CK+ tree),
//! with a contact sheet.

use anyhow::{Context as _, Result, bail};
use facefuse::dataset::Dataset;
use facefuse::expression::Expression;
use facefuse::{canonical, generator, io, sheet};

use super::progress_bar;
use crate::cli;

pub fn run(args: cli::SynthArgs) -> Result<()> {
    if args.layout == cli::Layout::Ckplus {
        return synth_ckplus(&args);
    }
    let num_subjects = args.subjects.unwrap_or(generator::BUILTIN_SUBJECTS);
    if num_subjects == 0 {
        bail!("--subjects must be at least 1");
    }
    if let Some(sheet) = &args.sheet
        && sheet.exists()
        && !args.force
    {
        bail!("sheet {} exists (pass --force to replace it)", sheet.display());
    }
    let staged = io::StagedDir::new(&args.out, args.force)?;
    let mut dataset = if args.raw {
        Dataset::synthetic_posed(args.seed, num_subjects, &args.intensities, args.yaw)
    } else {
        Dataset::synthetic(args.seed, num_subjects, args.size, &args.intensities)
    };
    if let Some(k) = args.intensity_subjects {
        for s in dataset.subjects.iter_mut().skip(k) {
            s.intensities.clear();
        }
    }
    let bar = progress_bar(dataset.num_images() as u64, "rendering");
    dataset.write(staged.path(), &|| bar.inc(1))?;
    bar.finish_and_clear();
    // The sheet is drawn before the dataset is moved into place, and written with it as one
    // step: a sheet that cannot be written leaves no dataset behind, and a signal leaves
    // neither.
    let sheet = args.sheet.as_ref().map(|path| Ok::<_, anyhow::Error>((path, sheet(&dataset)?)));
    let sheet = sheet.transpose()?;
    let out = io::uninterrupted(|| {
        if let Some((path, image)) = &sheet {
            io::write_png(path, image)
                .with_context(|| format!("writing sheet {}", path.display()))?;
        }
        Ok::<_, anyhow::Error>(staged.commit()?)
    })?;
    println!(
        "wrote {} subjects, {} images to {}",
        dataset.num_subjects(),
        dataset.num_images(),
        out.display()
    );
    if let Some(path) = &args.sheet {
        println!("wrote contact sheet {}", path.display());
    }
    Ok(())
}

/// `synth --layout ckplus`: the CK+ distribution tree.
fn synth_ckplus(args: &cli::SynthArgs) -> Result<()> {
    let num_subjects = args.subjects.unwrap_or(7);
    if num_subjects == 0 {
        bail!("--subjects must be at least 1");
    }
    if args.raw
        || args.yaw != 0.0
        || args.sheet.is_some()
        || !args.intensities.is_empty()
        || args.intensity_subjects.is_some()
        || args.size != canonical::CANONICAL_SIZE
    {
        bail!(
            "--layout ckplus writes whole sequences of 640×490 posed frames: --raw, --yaw, \
             --size, --intensities, --intensity-subjects and --sheet do not apply"
        );
    }
    let staged = io::StagedDir::new(&args.out, args.force)?;
    let bar =
        progress_bar(generator::ckplus::num_frames(args.seed, num_subjects) as u64, "rendering");
    let summary = generator::ckplus::write(staged.path(), args.seed, num_subjects, &|| bar.inc(1))
        .context("writing the CK+ tree")?;
    bar.finish_and_clear();
    let out = staged.commit()?;
    println!(
        "wrote a CK+ tree of {} subjects, {} sequences, {} frames to {}",
        summary.num_subjects,
        summary.num_sequences,
        summary.num_frames,
        out.display()
    );
    let awkward: Vec<&str> =
        generator::ckplus::AWKWARD.iter().take(num_subjects.min(5)).copied().collect();
    println!("with {} awkward cases for the importer to leave out:", awkward.len());
    for line in awkward {
        println!("  {line}");
    }
    Ok(())
}

/// The contact sheet: one row per subject, neutral, then the six expressions at φ = 1.
fn sheet(dataset: &Dataset) -> Result<image::RgbaImage> {
    use rayon::prelude::*;
    let rows = dataset
        .subjects
        .par_iter()
        .map(|s| {
            let mut row = vec![s.neutral.load_image()?];
            for e in Expression::ALL {
                if let Some(face) = s.expressions.get(&e) {
                    row.push(face.load_image()?);
                }
            }
            Ok(row)
        })
        .collect::<Result<Vec<_>, io::ImageError>>()?;
    let cell = if rows.len() > 16 { 96 } else { 128 };
    Ok(sheet::grid(&rows, cell, 4))
}
