//! The `facefuse` command line tool.

mod bench_cmd;
mod cli;
mod export_cmd;
mod landmarks_cmd;
mod shard;
mod soak_cmd;

use std::path::Path;
use std::process::ExitCode;

use anyhow::{Context as _, Result, bail};
use clap::Parser as _;
use facefuse::dataset::Dataset;
use facefuse::expression::Expression;
use facefuse::model::{Model, TrainOptions};
use facefuse::shape::asm::ModeChoice;
use facefuse::{canonical, generator, io, landmarks, sheet, viewer};
use indicatif::{ProgressBar, ProgressStyle};

fn main() -> ExitCode {
    quiet_mesa_runtime_dir();
    io::quiet_decoder_panics();
    env_logger::Builder::from_env(env_logger::Env::default().default_filter_or("warn")).init();
    on_interrupt();
    let cli = cli::Cli::parse();
    let result = match cli.command {
        Some(cli::Command::Synth(args)) => synth(args),
        Some(cli::Command::Import(args)) => import(args),
        Some(cli::Command::Train(args)) => train(args),
        Some(cli::Command::Inspect(args)) => inspect(args),
        Some(cli::Command::Landmarks(args)) => landmarks_cmd::run(&args),
        Some(cli::Command::Export(args)) => export_cmd::run(*args),
        Some(cli::Command::Bench(args)) => bench_cmd::run(args),
        Some(cli::Command::Eval(args)) => eval(&args),
        Some(cli::Command::View(args)) => {
            landmarks_cmd::for_viewer(*args).and_then(|o| view(&o, viewer::Mode::View))
        }
        Some(cli::Command::Demo(args)) => {
            landmarks_cmd::for_viewer(args.view).and_then(|o| view(&o, viewer::Mode::Demo))
        }
        // `facefuse` alone: the viewer with its defaults.
        None if viewer::has_display() => view(&viewer::ViewOptions::default(), viewer::Mode::View),
        None => {
            eprintln!("{}", viewer::headless_hint());
            return ExitCode::from(2);
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", message(&e));
            ExitCode::FAILURE
        }
    }
}

/// Mesa's Vulkan drivers print "error: XDG_RUNTIME_DIR is invalid or not set" on every device
/// creation when the variable is missing (headless machines, CI), which reads like a failure of
/// ours. Point it at a private folder of our own in that case.
fn quiet_mesa_runtime_dir() {
    if std::env::var_os("XDG_RUNTIME_DIR").is_some() {
        return;
    }
    let user = std::env::var("USER").unwrap_or_else(|_| "user".into());
    let dir = std::env::temp_dir().join(format!("facefuse-runtime-{user}"));
    if std::fs::create_dir_all(&dir).is_ok() {
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt as _;
            let _ = std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o700));
        }
        // SAFETY: called first thing in main, before any thread exists.
        unsafe { std::env::set_var("XDG_RUNTIME_DIR", &dir) };
    }
}

/// `facefuse eval`: the report folder is staged, so that nothing appears unless all is written.
fn eval(args: &cli::EvalArgs) -> Result<()> {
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

/// On SIGINT or SIGTERM (Ctrl-C; a scheduler's or a container's stop), the staging folders
/// this run is writing are removed, "interrupted: nothing written to DIR" is said for each, and
/// the process exits 130 or 143 (128 + the signal, as a shell reports it); a second signal
/// exits at once. A run stopped by SIGKILL leaves its staging folder, which the next run into
/// the same folder removes (`io::StagedDir::new`).
fn on_interrupt() {
    use signal_hook::consts::{SIGINT, SIGTERM};
    let Ok(mut signals) = signal_hook::iterator::Signals::new([SIGINT, SIGTERM]) else {
        return; // the default handling stays
    };
    std::thread::spawn(move || {
        let mut stopping = false;
        for signal in signals.forever() {
            if stopping {
                std::process::exit(128 + signal);
            }
            stopping = true;
            std::thread::spawn(move || {
                let targets = io::abandon_staging();
                for target in &targets {
                    eprintln!("interrupted: nothing written to {}", target.display());
                }
                if targets.is_empty() {
                    eprintln!("interrupted");
                }
                std::process::exit(128 + signal);
            });
        }
    });
}

fn view(args: &viewer::ViewOptions, mode: viewer::Mode) -> Result<()> {
    let report = viewer::run(args, mode)?;
    if let Some((mean, p95, n)) = report.frame_time {
        println!("frame time: mean {mean:.2} ms, p95 {p95:.2} ms over {n} frames");
        let c = report.controls;
        println!(
            "side panel: shown from its cache {} times, rendered into it {} times",
            c.shown, c.rendered
        );
    }
    Ok(())
}

/// The error and its causes on one line, leaving out a cause that the message above already quotes.
fn message(e: &anyhow::Error) -> String {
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

fn synth(args: cli::SynthArgs) -> Result<()> {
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
    // The sheet before the dataset is moved into place: a sheet that cannot be written leaves
    // no dataset behind.
    if let Some(path) = &args.sheet {
        write_sheet(&dataset, path)?;
    }
    let out = staged.commit()?;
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

fn import(args: cli::ImportArgs) -> Result<()> {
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

/// One row per subject: neutral, then the six expressions at φ = 1.
fn write_sheet(dataset: &Dataset, path: &Path) -> Result<()> {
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
    io::write_png(path, &sheet::grid(&rows, cell, 4))
        .with_context(|| format!("writing sheet {}", path.display()))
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

fn train(args: cli::TrainArgs) -> Result<()> {
    if args.out.exists() && !args.force {
        bail!("model file {} exists (pass --force to replace it)", args.out.display());
    }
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
    // The error names the file ("cannot write model file …").
    model.save(&args.out)?;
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

fn inspect(args: cli::InspectArgs) -> Result<()> {
    let path = &args.path;
    let summary = match kind_of(path) {
        Kind::Dataset => {
            let dataset = Dataset::open(path)?;
            let counts: serde_json::Map<_, _> = dataset
                .expression_counts()
                .into_iter()
                .map(|(e, n)| (e.name().to_string(), n.into()))
                .collect();
            serde_json::json!({
                "kind": "dataset",
                "path": path.display().to_string(),
                "num_subjects": dataset.num_subjects(),
                "num_images": dataset.num_images(),
                "num_points": dataset.num_points(),
                "expressions": counts,
            })
        }
        Kind::Model => {
            let model = Model::load(path)?;
            serde_json::to_value(model.summary())?
        }
        Kind::Landmarks => {
            let shape = landmarks::read(path, args.landmarks_origin)?;
            let (lo, hi) = shape.bounds().unwrap_or_default();
            let mut s = serde_json::json!({
                "kind": "landmarks",
                "path": path.display().to_string(),
                "num_points": shape.num_points(),
                "bounds": { "min": [lo.x, lo.y], "max": [hi.x, hi.y] },
                "centroid": [shape.centroid().x, shape.centroid().y],
            });
            if let Ok((l, r)) = landmarks::ibug68::eye_centres(&shape) {
                s["eye_centres"] = serde_json::json!([[l.x, l.y], [r.x, r.y]]);
                s["inter_ocular"] = serde_json::json!(l.distance(r));
            }
            s
        }
    };
    if args.json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        print_text(&summary, "");
    }
    Ok(())
}

enum Kind {
    Dataset,
    Model,
    Landmarks,
}

/// What a path given to `inspect` holds: a folder, or a file tagged `facefuse-dataset`, is a
/// dataset; a file tagged `facefuse-model` a model, whatever its extension (a model saved as
/// `model.txt` is still one, and a damaged one is reported as one); anything else, and every
/// `.pts` file, is read as landmarks (whose reader names the problem if it is not).
fn kind_of(path: &Path) -> Kind {
    if path.is_dir() {
        return Kind::Dataset;
    }
    /// Only the tag: the rest of the document is skipped, not built.
    #[derive(serde::Deserialize)]
    struct Tag {
        format: Option<String>,
    }
    if path.extension().is_some_and(|e| e.eq_ignore_ascii_case("pts")) {
        return Kind::Landmarks;
    }
    let format = std::fs::File::open(path)
        .ok()
        .and_then(|f| serde_json::from_reader::<_, Tag>(std::io::BufReader::new(f)).ok())
        .and_then(|t| t.format)
        .or_else(|| leading_format_tag(path));
    match format.as_deref() {
        Some(facefuse::dataset::manifest::FORMAT) => Kind::Dataset,
        Some(facefuse::model::FORMAT) => Kind::Model,
        _ => Kind::Landmarks,
    }
}

/// The `"format": "…"` tag near the start of a JSON file that does not parse (truncated, say), so
/// that a broken model or dataset file is reported as one, with its reader's line and column, not
/// as landmarks. facefuse writes the tag first.
fn leading_format_tag(path: &Path) -> Option<String> {
    use std::io::Read as _;
    let mut head = Vec::with_capacity(4096);
    std::fs::File::open(path).ok()?.take(4096).read_to_end(&mut head).ok()?;
    let text = String::from_utf8_lossy(&head);
    let rest = &text[text.find("\"format\"")? + "\"format\"".len()..];
    let rest = rest.trim_start().strip_prefix(':')?.trim_start().strip_prefix('"')?;
    Some(rest[..rest.find('"')?].to_string())
}

/// Prints a JSON summary as indented `key: value` lines.
fn print_text(value: &serde_json::Value, indent: &str) {
    if let serde_json::Value::Object(map) = value {
        for (k, v) in map {
            match v {
                serde_json::Value::Object(_) => {
                    println!("{indent}{k}:");
                    print_text(v, &format!("{indent}  "));
                }
                serde_json::Value::String(s) => println!("{indent}{k}: {s}"),
                other => println!("{indent}{k}: {other}"),
            }
        }
    }
}
