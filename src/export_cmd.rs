//! `facefuse export`: targets × expressions → sequences on disk.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::{Context as _, Result, bail};
use facefuse::dataset::Dataset;
use facefuse::expression::Expression;
use facefuse::model::{Model, ResidualRule};
use facefuse::plan::{PlanOptions, Sample, Target, TextureOptions};
use facefuse::planner::{PlanCaches, Planner, SampleChoice};
use facefuse::render::{FrameRenderer, GpuContext};
use facefuse::shape::asm::ModeChoice;
use facefuse::{export, io, synth};

use crate::cli::ExportArgs;

/// A target with the name its files carry.
struct NamedTarget {
    name: String,
    target: Target,
}

/// Image extensions a batch folder is searched for.
const IMAGE_EXTENSIONS: [&str; 3] = ["png", "jpg", "jpeg"];

/// The (image, landmarks) pairs of `--targets`: a folder or a list file.
fn batch(path: &Path) -> Result<Vec<(PathBuf, PathBuf)>> {
    if path.is_dir() {
        let mut images: Vec<PathBuf> = std::fs::read_dir(path)
            .with_context(|| format!("reading targets folder {}", path.display()))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| {
                p.extension()
                    .and_then(|e| e.to_str())
                    .is_some_and(|e| IMAGE_EXTENSIONS.contains(&e.to_ascii_lowercase().as_str()))
            })
            .collect();
        images.sort();
        if images.is_empty() {
            bail!("targets folder {} holds no PNG or JPEG images", path.display());
        }
        return images
            .into_iter()
            .map(|img| {
                let pts = ["pts", "json"]
                    .iter()
                    .map(|e| img.with_extension(e))
                    .find(|p| p.is_file())
                    .with_context(|| {
                        format!(
                            "target {} has no landmark file beside it ({} or .json)",
                            img.display(),
                            img.with_extension("pts").display()
                        )
                    })?;
                Ok((img, pts))
            })
            .collect();
    }
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("reading targets list {}", path.display()))?;
    let base = path.parent().unwrap_or(Path::new("."));
    let mut pairs = Vec::new();
    for (no, line) in text.lines().enumerate() {
        let line = line.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let fields: Vec<&str> =
            line.split(|c: char| c.is_whitespace() || c == ',').filter(|f| !f.is_empty()).collect();
        let [img, pts] = fields[..] else {
            bail!(
                "targets list {}:{}: expected 'IMAGE LANDMARKS', found '{line}'",
                path.display(),
                no + 1
            );
        };
        pairs.push((base.join(img), base.join(pts)));
    }
    if pairs.is_empty() {
        bail!("targets list {} names no targets", path.display());
    }
    Ok(pairs)
}

/// A file stem that names a target in output files, made unique within a batch.
fn unique_name(stem: &str, taken: &mut std::collections::BTreeSet<String>) -> String {
    let mut name = stem.to_string();
    let mut k = 2;
    while !taken.insert(name.clone()) {
        name = format!("{stem}-{k}");
        k += 1;
    }
    name
}

fn targets(args: &ExportArgs, dataset: &Dataset) -> Result<Vec<NamedTarget>> {
    if let Some(list) = &args.targets {
        let mut taken = std::collections::BTreeSet::new();
        return batch(list)?
            .into_iter()
            .map(|(img, pts)| {
                let (image, landmarks) = facefuse::face::read(&img, &pts, args.landmarks_origin)?;
                let stem =
                    img.file_stem().map_or("target".into(), |s| s.to_string_lossy().into_owned());
                Ok(NamedTarget {
                    name: unique_name(&stem, &mut taken),
                    target: Target { id: None, image, landmarks },
                })
            })
            .collect();
    }
    if let (Some(img), Some(pts)) = (&args.target, &args.target_landmarks) {
        let (image, landmarks) = facefuse::face::read(img, pts, args.landmarks_origin)?;
        let name = img.file_stem().map_or("target".into(), |s| s.to_string_lossy().into_owned());
        return Ok(vec![NamedTarget { name, target: Target { id: None, image, landmarks } }]);
    }
    if let Some(id) = &args.subject {
        let s = dataset.subject(id).with_context(|| {
            let ids: Vec<_> = dataset.subjects.iter().take(5).map(|s| s.id.as_str()).collect();
            format!(
                "subject '{id}' is not in {} (its subjects are {}, …)",
                dataset.name,
                ids.join(", ")
            )
        })?;
        let image = s.neutral.load_image()?;
        return Ok(vec![NamedTarget {
            name: id.clone(),
            target: Target { id: Some(id.clone()), image, landmarks: s.neutral.landmarks.clone() },
        }]);
    }
    if args.data.dataset.is_none() {
        // A face the model never saw, as the paper's figure 5 ("we input a new target face").
        let person = synth::subject(synth::BUILTIN_SEED, synth::BUILTIN_SUBJECTS);
        let image = person.render(None, synth::CANONICAL_SIZE);
        let landmarks = person.landmarks_at(None, synth::CANONICAL_SIZE);
        return Ok(vec![NamedTarget {
            name: person.id().to_string(),
            target: Target { id: None, image, landmarks },
        }]);
    }
    let first = dataset.subjects.first().context("the dataset has no subjects")?;
    Ok(vec![NamedTarget {
        name: first.id.clone(),
        target: Target {
            id: Some(first.id.clone()),
            image: first.neutral.load_image()?,
            landmarks: first.neutral.landmarks.clone(),
        },
    }])
}

/// The expressions of `--expression`; `None` for "all", which means every expression the model
/// was trained on (the six basic ones, and contempt where the dataset has it).
fn expressions(args: &ExportArgs) -> Result<Option<Vec<Expression>>> {
    let mut out = Vec::new();
    for name in &args.expression {
        if name.trim().eq_ignore_ascii_case("all") {
            return Ok(None);
        }
        let e: Expression = name.parse()?;
        if !out.contains(&e) {
            out.push(e);
        }
    }
    if out.is_empty() {
        bail!("no expression given");
    }
    Ok(Some(out))
}

fn explicit_sample(args: &ExportArgs, e: Expression) -> Result<Option<Sample>> {
    let (Some(a), Some(al), Some(b), Some(bl)) = (
        &args.sample_neutral,
        &args.sample_neutral_landmarks,
        &args.sample_expression,
        &args.sample_expression_landmarks,
    ) else {
        return Ok(None);
    };
    let (neutral, neutral_landmarks) = facefuse::face::read(a, al, args.landmarks_origin)?;
    let (expression, expression_landmarks) = facefuse::face::read(b, bl, args.landmarks_origin)?;
    let id = format!("{} ({e})", a.display());
    Ok(Some(Sample { id, neutral, neutral_landmarks, expression, expression_landmarks }))
}

/// Runs the export.
pub fn run(args: ExportArgs) -> Result<()> {
    if !(args.sigma >= 0.0 && args.sigma.is_finite()) {
        bail!("--sigma must be a finite number ≥ 0, got {}", args.sigma);
    }
    if !(args.epsilon > 0.0 && args.epsilon.is_finite()) {
        bail!("--epsilon must be a finite number > 0, got {}", args.epsilon);
    }
    let expressions = expressions(&args)?;
    let dataset = crate::load_dataset(&args.data)?;
    let model = match &args.model {
        Some(path) => Model::load(path)?,
        None => crate::train_model(&dataset, ModeChoice::default())?,
    };
    let trained = model.expressions();
    if let Some(missing) = expressions.iter().flatten().find(|e| !trained.contains(e)) {
        let names: Vec<&str> = trained.iter().map(|e| e.name()).collect();
        let source = match &args.model {
            Some(path) => format!("the model {}", path.display()),
            None => dataset.name.clone(),
        };
        bail!("{source} has no {missing} faces (its expressions: {})", names.join(", "));
    }
    let expressions = expressions.unwrap_or(trained);
    let caches = PlanCaches::default();
    let planner = Planner::new(&model, &dataset, &caches);
    let targets = targets(&args, &dataset)?;
    let phis = match args.phi {
        Some(phi) => vec![phi],
        None => export::phis(args.frames as usize),
    };
    let staged = io::StagedDir::new(&args.out, args.force)?;
    let gpu = GpuContext::for_backend(args.backend)?;
    match &gpu {
        Some(ctx) => log::info!("rendering on {} ({:?})", ctx.info.name, ctx.info.backend),
        None => log::info!("rendering on the CPU reference renderer"),
    }
    let outputs = export::SequenceOutputs { sheet: args.sheet, gif: args.gif };
    let total = (targets.len() * expressions.len() * phis.len()) as u64;
    let bar = crate::progress_bar(total, "rendering");
    let mut written = 0usize;
    for t in &targets {
        for &e in &expressions {
            let mut options = PlanOptions::new(args.method, e);
            options.sigma = args.sigma;
            options.texture = TextureOptions {
                epsilon: args.epsilon,
                ratio_min: args.ratio_clamp.0,
                ratio_max: args.ratio_clamp.1,
                ..TextureOptions::default()
            };
            options.residual =
                if args.drop_residual { ResidualRule::Drop } else { ResidualRule::Keep };
            options.eri_sample = args.eri_sample.clone();
            options.mouth = args.mouth;
            let sample = match explicit_sample(&args, e)? {
                Some(sample) => SampleChoice::Given(Arc::new(sample)),
                None => SampleChoice::Auto,
            };
            let (plan, info) = planner.plan(&t.target, &options, &sample)?;
            log::info!(
                "{} {e} {}: sample {:?} (d = {:?})",
                t.name,
                args.method,
                info.sample,
                info.distance
            );
            for w in &info.warnings {
                bar.suspend(|| eprintln!("warning: {} {e}: {w}", t.name));
            }
            let stem = format!("{}_{}_{}", t.name, e, args.method);
            if args.dump_mesh {
                let path = staged.path().join(format!("{stem}_mesh.json"));
                let text = serde_json::to_string(&plan.mesh_json())? + "\n";
                io::write_atomic(&path, text.as_bytes())
                    .with_context(|| format!("writing {}", path.display()))?;
            }
            let mut renderer = FrameRenderer::for_plan(gpu.as_ref(), &plan, args.backend, &t.name)?;
            let files = export::write_sequence(
                &mut renderer,
                staged.path(),
                &stem,
                &phis,
                outputs,
                &mut || bar.inc(1),
            )?;
            written += files.len();
        }
    }
    bar.finish_and_clear();
    let out = staged.commit()?;
    println!("wrote {written} files to {}", out.display());
    Ok(())
}
