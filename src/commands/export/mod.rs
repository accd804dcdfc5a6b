//! `facefuse export`: targets × expressions → sequences on disk.

mod shard;
mod targets;

use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::{Context as _, Result, bail};
use facefuse::expression::Expression;
use facefuse::model::{Model, ResidualRule};
use facefuse::plan::planner::{PlanCaches, Planner, SampleChoice};
use facefuse::plan::{Mix, PlanOptions, Sample, SynthesisPlan, TextureOptions};
use facefuse::render::{FrameRenderer, GpuContext};
use facefuse::shape::asm::ModeChoice;
use facefuse::timeline::Timeline;
use facefuse::{export, io};

use crate::cli::ExportArgs;
use targets::{BatchTarget, Finder, NamedTarget, batch_targets, targets};

/// The expressions the paper's figure 5 shows: the default of `--expression`.
const FIGURE5: [Expression; 2] = [Expression::Happy, Expression::Surprise];

/// What `--expression` names.
#[derive(Debug, PartialEq)]
enum Named {
    /// Nothing: figure 5's two, or the one an explicit sample pair shows.
    Default,
    /// "all": every expression the model was trained on (the six basic ones, and contempt where
    /// the dataset has it).
    All,
    /// These, in order, once each.
    These(Vec<Expression>),
}

/// What `--expression` names, each name checked.
fn named(args: &ExportArgs) -> Result<Named> {
    let mut out = Vec::new();
    for name in &args.expression {
        if name.trim().eq_ignore_ascii_case("all") {
            return Ok(Named::All);
        }
        let e: Expression = name.parse()?;
        if !out.contains(&e) {
            out.push(e);
        }
    }
    Ok(if out.is_empty() { Named::Default } else { Named::These(out) })
}

/// An explicit sample pair is one expression: refuses `--expression` naming more than one
/// with it.
fn check_pair(args: &ExportArgs) -> Result<()> {
    if args.sample_neutral.is_none() {
        return Ok(());
    }
    let many = match named(args)? {
        Named::All => "all".to_string(),
        Named::These(list) if list.len() > 1 => {
            list.iter().map(|e| e.name()).collect::<Vec<_>>().join(",")
        }
        _ => return Ok(()),
    };
    bail!(
        "--expression {many} names several expressions, but --sample-neutral and \
         --sample-expression are one face making one expression: its ratio image would be \
         pasted onto every one of them. Name the one it shows (--expression happy), or leave \
         --expression out and facefuse recognizes it from the pair's landmarks"
    )
}

/// The expression an explicit sample pair shows, recognized from its landmarks, and the name of
/// its sequence (the expression image's file stem).
fn pair_expression(args: &ExportArgs, model: &Model) -> Result<Option<(Expression, String)>> {
    let (Some(al), Some(b), Some(bl)) = (
        &args.sample_neutral_landmarks,
        &args.sample_expression,
        &args.sample_expression_landmarks,
    ) else {
        return Ok(None);
    };
    let read = |p: &Path| facefuse::landmarks::read(p, args.landmarks_origin);
    let (neutral, expression) = (read(al)?, read(bl)?);
    let Some((e, cosine)) = model.recognize(&neutral, &expression)? else {
        bail!(
            "the sample pair's landmarks {} and {} are the same shape: it shows no expression; \
             name the one it shows with --expression",
            al.display(),
            bl.display()
        );
    };
    let name = b.file_stem().map_or("sample".into(), |s| s.to_string_lossy().into_owned());
    eprintln!(
        "the sample pair {} shows {e} (its landmarks move as the model's {e} does, cosine \
         {cosine:.2}); one sequence named {name}, its shape from the {e} model (--expression \
         names another)",
        b.display()
    );
    Ok(Some((e, name)))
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

/// What each target's export renders.
enum Job {
    /// A sequence per expression, φ from 0 to 1.
    Expressions(Vec<Expression>),
    /// One sequence from an explicit sample pair with no `--expression`: the expression it
    /// shows, and the sequence's name.
    Pair(Expression, String),
    /// One sequence from the photo to a mix.
    Mix(Vec<(Expression, f32)>),
    /// One keyframed sequence.
    Timeline(Timeline),
}

impl Job {
    /// The job `args` asks for (expressions checked against the model's by the caller).
    fn of(args: &ExportArgs, model: &Model) -> Result<Job> {
        if let Some(path) = &args.timeline {
            return Ok(Job::Timeline(Timeline::load(path)?));
        }
        if let Some(mix) = &args.mix {
            return Ok(Job::Mix(mix.0.clone()));
        }
        Ok(match named(args)? {
            Named::Default => match pair_expression(args, model)? {
                Some((e, name)) => Job::Pair(e, name),
                None => Job::Expressions(FIGURE5.to_vec()),
            },
            Named::All => Job::Expressions(model.expressions()),
            Named::These(list) => Job::Expressions(list),
        })
    }

    /// Every expression it needs.
    fn expressions(&self) -> Vec<Expression> {
        match self {
            Job::Expressions(list) => list.clone(),
            Job::Pair(e, _) => vec![*e],
            Job::Mix(mix) => mix.iter().map(|(e, _)| *e).collect(),
            Job::Timeline(t) => t.expressions.clone(),
        }
    }

    /// Sequences written per target.
    fn sequences(&self) -> usize {
        match self {
            Job::Expressions(list) => list.len(),
            Job::Pair(..) | Job::Mix(_) | Job::Timeline(_) => 1,
        }
    }

    /// Frames written per target, for the progress bar.
    fn frames_per_target(&self, phis: usize) -> usize {
        match self {
            Job::Expressions(list) => list.len() * phis,
            Job::Pair(..) | Job::Mix(_) => phis,
            Job::Timeline(t) => t.num_frames(),
        }
    }
}

/// The plan options of `args` for expression `e`.
fn plan_options(args: &ExportArgs, e: Expression) -> PlanOptions {
    let mut options = PlanOptions::new(args.method, e);
    options.sigma = args.sigma;
    options.texture = TextureOptions {
        epsilon: args.epsilon,
        ratio_min: args.ratio_clamp.0,
        ratio_max: args.ratio_clamp.1,
        ..TextureOptions::default()
    };
    options.residual = if args.drop_residual { ResidualRule::Drop } else { ResidualRule::Keep };
    options.eri_sample = args.eri_sample.clone();
    options.mouth = args.mouth;
    options
}

/// Runs the export.
pub fn run(args: ExportArgs) -> Result<()> {
    if !(args.sigma >= 0.0 && args.sigma.is_finite()) {
        bail!("--sigma must be a finite number ≥ 0, got {}", args.sigma);
    }
    if !(args.epsilon > 0.0 && args.epsilon.is_finite()) {
        bail!("--epsilon must be a finite number > 0, got {}", args.epsilon);
    }
    if (args.mix.is_some() || args.timeline.is_some()) && args.sample_neutral.is_some() {
        bail!(
            "--sample-neutral and --sample-expression give one expression's sample pair; a mix or \
             a timeline takes a sample per expression from the dataset (drop the --sample-* options, \
             or export that one expression with --expression)"
        );
    }
    // Named expressions are checked before any file is read: a typo fails at once.
    if args.mix.is_none() && args.timeline.is_none() {
        named(&args)?;
        check_pair(&args)?;
    }
    let shard = match &args.targets {
        Some(_) => shard::Shard::choose(args.shard, args.shards, &|v| std::env::var(v).ok())?,
        None => None,
    };
    let dataset = crate::commands::load_dataset(&args.data)?;
    let model = match &args.model {
        Some(path) => Model::load(path)?,
        None => crate::commands::train_model(&dataset, ModeChoice::default())?,
    };
    let trained = model.expressions();
    let job = Job::of(&args, &model)?;
    if let Some(missing) = job.expressions().iter().find(|e| !trained.contains(e)) {
        let names: Vec<&str> = trained.iter().map(|e| e.name()).collect();
        let source = match &args.model {
            Some(path) => format!("the model {}", path.display()),
            None => dataset.name.clone(),
        };
        bail!("{source} has no {missing} faces (its expressions: {})", names.join(", "));
    }
    let caches = PlanCaches::default();
    let planner = Planner::new(&model, &dataset, &caches);
    let phis = match args.phi {
        Some(phi) => vec![phi],
        None => export::phis(args.frames as usize),
    };
    let finder = Finder::new(&args, &model);
    if let (Some(shard), Some(list)) = (&shard, &args.targets) {
        if let Some(file) = args.video.as_ref().and_then(Option::as_ref) {
            bail!(
                "--video {} names one video, but a slice of a batch writes a video per \
                 sequence: give --video alone",
                file.display()
            );
        }
        let batch = batch_targets(list)?;
        let gpu = open_gpu(&args)?;
        let export = Export::new(&args, &planner, gpu.as_ref(), &args.out);
        return shard::run(&export, &job, &phis, shard, &batch, &finder);
    }
    let gpu = || open_gpu(&args);
    match &args.targets {
        Some(list) => {
            let batch = batch_targets(list)?;
            let source = Source::Batch(&batch, &finder);
            write_export(&args, &planner, &job, &phis, &source, &gpu)
        }
        None => {
            let (targets, found) = targets(&args, &dataset, &finder)?;
            write_export(&args, &planner, &job, &phis, &Source::Read(&targets, &found), &gpu)
        }
    }
}

/// The targets of an export that is not a batch slice.
enum Source<'a> {
    /// Read already, with the landmarks found for them.
    Read(&'a [NamedTarget], &'a [targets::Found]),
    /// A batch's, read (and their landmarks found) one at a time as the export reaches them,
    /// so that a batch of any size holds one target at a time.
    Batch(&'a [BatchTarget], &'a Finder<'a>),
}

impl Source<'_> {
    fn len(&self) -> usize {
        match self {
            Source::Read(targets, _) => targets.len(),
            Source::Batch(batch, _) => batch.len(),
        }
    }
}

/// Exports every target of `source` into the staged output folder `args.out`, committed when
/// all is written; `gpu` opens the renderer's device.
fn write_export(
    args: &ExportArgs,
    planner: &Planner<'_>,
    job: &Job,
    phis: &[f32],
    source: &Source<'_>,
    gpu: &dyn Fn() -> Result<Option<GpuContext>>,
) -> Result<()> {
    let video_file = args.video.as_ref().and_then(Option::as_ref);
    if let Some(file) = video_file {
        check_video_file(file, source.len() * job.sequences(), args.force)?;
    }
    let staged = io::StagedDir::new(&args.out, args.force)?;
    // A batch without --shard is written whole: an interrupted one says how to keep its
    // complete targets.
    let _hint = matches!(source, Source::Batch(..)).then(|| {
        io::OnInterrupt::say(vec![], || {
            "a batch without --shard is written whole; with --shard 0/1 it keeps each target \
             as it completes, and the same command again exports the rest"
                .to_string()
        })
    });
    let mut found = Vec::new();
    let write_found = |f: &targets::Found| {
        crate::commands::landmarks::write_beside(staged.path(), &f.file, &f.shape).map(|_| ())
    };
    if let Source::Read(_, read) = source {
        read.iter().try_for_each(write_found)?;
        found.extend(read.iter().map(|f| f.file.clone()));
    }
    let gpu = gpu()?;
    let total = (source.len() * job.frames_per_target(phis.len())) as u64;
    let mut export = Export::new(args, planner, gpu.as_ref(), staged.path());
    export.bar = crate::commands::progress_bar(total, "rendering");
    // What was written: the count, and the video (for --video FILE, of one sequence).
    let (mut count, mut video) = (0, None);
    let mut written = |files: Vec<PathBuf>| {
        count += files.len();
        if let Some(mp4) = files.into_iter().find(|p| p.extension().is_some_and(|e| e == "mp4")) {
            video = Some(mp4);
        }
    };
    match source {
        Source::Read(targets, _) => {
            for t in *targets {
                written(export.target(t, job, phis)?);
            }
        }
        Source::Batch(batch, finder) => {
            for t in *batch {
                let (named, f) = t.read(finder)?;
                if let Some(f) = f {
                    write_found(&f)?;
                    found.push(f.file);
                }
                written(export.target(&named, job, phis)?);
                // What the target's plans noted is a slice's results line; a batch written
                // whole keeps none (kept, it grew by a sample record a target).
                export.log.take();
            }
        }
    }
    export.bar.finish_and_clear();
    drop(_hint);
    let out = staged.commit()?;
    if let Some(file) = video_file {
        let video =
            video.as_ref().and_then(|p| p.file_name()).context("the export wrote no video")?;
        move_file(&out.join(video), file, args.force)
            .with_context(|| format!("writing the video {}", file.display()))?;
        println!("wrote the video {}", file.display());
        count -= 1;
    }
    match &found[..] {
        [] => {}
        [one] => println!("wrote the landmarks it found to {}", out.join(one).display()),
        many => println!(
            "wrote the landmarks it found for {} targets to {} (NAME-landmarks.pts)",
            many.len(),
            out.display()
        ),
    }
    println!("wrote {count} files to {}", out.display());
    Ok(())
}

/// The GPU context `args.backend` asks for (none: the CPU reference renderer).
fn open_gpu(args: &ExportArgs) -> Result<Option<GpuContext>> {
    let gpu = GpuContext::for_backend(args.backend)?;
    match &gpu {
        Some(ctx) => log::info!("rendering on {} ({:?})", ctx.info.name, ctx.info.backend),
        None => log::info!("rendering on the CPU reference renderer"),
    }
    Ok(gpu)
}

/// `--video FILE` names one video: refuses it for an export of several sequences, and an
/// existing file without `force`, before anything renders.
fn check_video_file(file: &Path, sequences: usize, force: bool) -> Result<()> {
    if sequences != 1 {
        bail!(
            "--video {} names one video, but this export writes {sequences} sequences: give \
             --video alone for a video per sequence beside its frames (STEM.mp4), or export one \
             expression",
            file.display()
        );
    }
    if file.is_dir() {
        bail!("--video {} is a folder; name the video file", file.display());
    }
    if file.exists() && !force {
        bail!("{} exists (pass --force to replace it)", file.display());
    }
    let parent = file.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    if !parent.is_dir() {
        bail!("--video {}: the folder {} does not exist", file.display(), parent.display());
    }
    Ok(())
}

/// Moves `from` to `to` (copying where they are on different file systems), replacing `to`
/// only with `force`.
fn move_file(from: &Path, to: &Path, force: bool) -> std::io::Result<()> {
    if std::fs::rename(from, to).is_ok() {
        return Ok(());
    }
    let dir = to.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    // The copy is registered as soon as it exists, so that a signal removes it.
    let (mut tmp, registered) = io::uninterrupted(|| {
        let tmp = tempfile::Builder::new().prefix(".facefuse-").tempfile_in(dir)?;
        let registered = io::OnInterrupt::remove(vec![tmp.path().to_path_buf()]);
        Ok::<_, std::io::Error>((tmp, registered))
    })?;
    std::io::copy(&mut std::fs::File::open(from)?, tmp.as_file_mut())?;
    io::uninterrupted(|| {
        if force {
            tmp.persist(to).map_err(|e| e.error)?;
        } else {
            tmp.persist_noclobber(to).map_err(|e| e.error)?;
        }
        drop(registered);
        std::fs::remove_file(from)
    })
}

/// What a target's export noted: the samples chosen and the warnings shown.
#[derive(Default)]
struct TargetLog {
    samples: Vec<serde_json::Value>,
    warnings: Vec<String>,
}

/// What every sequence of one export shares.
struct Export<'a> {
    args: &'a ExportArgs,
    planner: &'a Planner<'a>,
    gpu: Option<&'a GpuContext>,
    dir: &'a Path,
    bar: indicatif::ProgressBar,
    log: std::cell::RefCell<TargetLog>,
}

impl<'a> Export<'a> {
    fn new(
        args: &'a ExportArgs,
        planner: &'a Planner<'a>,
        gpu: Option<&'a GpuContext>,
        dir: &'a Path,
    ) -> Export<'a> {
        let bar = indicatif::ProgressBar::hidden();
        Export { args, planner, gpu, dir, bar, log: Default::default() }
    }

    /// Every sequence of `job` for target `t`; the files written.
    fn target(&self, t: &NamedTarget, job: &Job, phis: &[f32]) -> Result<Vec<PathBuf>> {
        let outputs = self.outputs();
        match job {
            Job::Expressions(list) => {
                let mut files = Vec::new();
                for &e in list {
                    files.extend(self.expression(t, e, e.name(), phis, outputs)?);
                }
                Ok(files)
            }
            Job::Pair(e, name) => self.expression(t, *e, name, phis, outputs),
            Job::Mix(mix) => self.mix(t, mix, phis, outputs),
            Job::Timeline(timeline) => {
                let outputs = export::SequenceOutputs {
                    video: outputs.video.map(|_| timeline.fps),
                    ..outputs
                };
                self.timeline(t, timeline, outputs)
            }
        }
    }

    /// The outputs the options ask for besides the frames.
    fn outputs(&self) -> export::SequenceOutputs {
        let args = self.args;
        export::SequenceOutputs {
            sheet: args.sheet,
            gif: args.gif.then_some(args.gif_size),
            video: args.video.as_ref().map(|_| args.fps),
        }
    }

    /// The plan of target `t` in expression `e` (the explicit sample pair where given), its
    /// warnings shown.
    fn plan(&self, t: &NamedTarget, e: Expression) -> Result<SynthesisPlan> {
        let sample = match explicit_sample(self.args, e)? {
            Some(sample) => SampleChoice::Given(Arc::new(sample)),
            None => SampleChoice::Auto,
        };
        let method = self.args.method;
        let (plan, info) = self.planner.plan(&t.target, &plan_options(self.args, e), &sample)?;
        log::info!("{} {e} {method}: sample {:?} (d = {:?})", t.name, info.sample, info.distance);
        let mut log = self.log.borrow_mut();
        log.samples.push(serde_json::json!({
            "expression": e.name(),
            "sample": info.sample,
            "distance": info.distance,
        }));
        for w in &info.warnings {
            self.bar.suspend(|| eprintln!("warning: {} {e}: {w}", t.name));
            log.warnings.push(format!("{e}: {w}"));
        }
        Ok(plan)
    }

    /// The mesh of `plan` as JSON beside the sequence `stem`, with --dump-mesh.
    fn dump_mesh(&self, plan: &SynthesisPlan, stem: &str) -> Result<Option<PathBuf>> {
        if !self.args.dump_mesh {
            return Ok(None);
        }
        let path = self.dir.join(format!("{stem}_mesh.json"));
        let text = serde_json::to_string(&plan.mesh_json())? + "\n";
        io::write_atomic(&path, text.as_bytes())
            .with_context(|| format!("writing {}", path.display()))?;
        Ok(Some(path))
    }

    /// One expression's sequence, named `TARGET_LABEL_METHOD`; the files written.
    fn expression(
        &self,
        t: &NamedTarget,
        e: Expression,
        label: &str,
        phis: &[f32],
        outputs: export::SequenceOutputs,
    ) -> Result<Vec<PathBuf>> {
        let plan = self.plan(t, e)?;
        let stem = format!("{}_{label}_{}", t.name, self.args.method);
        let meshes = self.dump_mesh(&plan, &stem)?;
        let mut renderer =
            FrameRenderer::with_fallback(self.gpu, &plan, self.args.backend, &t.name)?;
        let bar = &self.bar;
        let files =
            export::write_sequence(&mut renderer, self.dir, &stem, phis, outputs, &mut || {
                bar.inc(1)
            })?;
        Ok(meshes.into_iter().chain(files).collect())
    }

    /// The plans of a mix's expressions, in order.
    fn parts(&self, t: &NamedTarget, expressions: &[Expression]) -> Result<Vec<SynthesisPlan>> {
        expressions.iter().map(|&e| self.plan(t, e)).collect()
    }

    /// The sequence from the photo to `mix`: frame i at φ_i times each intensity.
    fn mix(
        &self,
        t: &NamedTarget,
        mix: &[(Expression, f32)],
        phis: &[f32],
        outputs: export::SequenceOutputs,
    ) -> Result<Vec<PathBuf>> {
        let expressions: Vec<Expression> = mix.iter().map(|(e, _)| *e).collect();
        let parts = self.parts(t, &expressions)?;
        let mixed = Mix::new(&parts)?;
        let mut full: Vec<f32> = mix.iter().map(|(_, w)| *w).collect();
        let keep = mixed.unfolded(&mut full);
        let spec: Vec<String> = mix.iter().map(|(e, w)| format!("{e}{w:.2}")).collect();
        if keep < 1.0 {
            let given: Vec<String> = mix.iter().map(|(e, w)| format!("{e}={w}")).collect();
            self.bar.suspend(|| {
                eprintln!(
                    "warning: {}: the mix {} would fold the face's mesh at full intensity; kept {:.0} % of it",
                    t.name,
                    given.join(","),
                    100.0 * keep
                )
            });
        }
        let stem = format!("{}_mix-{}_{}", t.name, spec.join("-"), self.args.method);
        let frames: Vec<Vec<f32>> =
            phis.iter().map(|&phi| full.iter().map(|w| w * phi).collect()).collect();
        let name = |i: usize| export::frame_name(&stem, phis[i]);
        let frames = export::Frames { weights: &frames, name: &name, pace: export::Pace::PHI };
        self.write_mix(t, mixed, &stem, &frames, outputs)
    }

    /// Renders `frames` of `mixed` and writes them with `outputs`; the files written.
    fn write_mix(
        &self,
        t: &NamedTarget,
        mixed: Mix<'_>,
        stem: &str,
        frames: &export::Frames<'_, Vec<f32>>,
        outputs: export::SequenceOutputs,
    ) -> Result<Vec<PathBuf>> {
        let mut renderer =
            FrameRenderer::with_fallback(self.gpu, mixed, self.args.backend, &t.name)?;
        let bar = &self.bar;
        let files =
            export::write_frames(&mut renderer, self.dir, stem, frames, outputs, &mut || {
                bar.inc(1)
            })?;
        Ok(files)
    }

    /// The keyframed sequence of `timeline`, streamed: frames, and the sheet and GIF (forward,
    /// at the timeline's frame rate) that `outputs` asks for.
    fn timeline(
        &self,
        t: &NamedTarget,
        timeline: &Timeline,
        outputs: export::SequenceOutputs,
    ) -> Result<Vec<PathBuf>> {
        let parts = self.parts(t, &timeline.expressions)?;
        let mixed = Mix::new(&parts)?;
        let mut least = 1.0f32;
        let frames: Vec<Vec<f32>> = (0..timeline.num_frames())
            .map(|i| {
                let mut w = timeline.frame(i);
                least = least.min(mixed.unfolded(&mut w));
                w
            })
            .collect();
        if least < 1.0 {
            self.bar.suspend(|| {
                eprintln!(
                    "warning: {}: some frames of the timeline would fold the face's mesh; they \
                     keep {:.0} % of their mix or more",
                    t.name,
                    100.0 * least
                )
            });
        }
        let stem = format!("{}_timeline_{}", t.name, self.args.method);
        let name = |i: usize| export::timeline_frame_name(&stem, i);
        let pace = export::Pace::at_fps(timeline.fps);
        let frames = export::Frames { weights: &frames, name: &name, pace };
        self.write_mix(t, mixed, &stem, &frames, outputs)
    }
}
