//! `facefuse landmarks`, and the landmarks of a target photo given without a landmark file
//! (`export --target`, `view --target`): found by [`facefuse::locate`] and written where the
//! user can correct and reuse them.

use std::path::{Path, PathBuf};

use anyhow::{Context as _, Result, bail};
use facefuse::landmarks::{self, Shape, pts::Origin};
use facefuse::locate::{self, Finder, Located};
use facefuse::model::Model;

use crate::cli::LandmarksArgs;

/// The model that finds landmarks with `finder` (its shape model fits the mesh's points; its
/// profiles search): the model file's, or the built-in faces'.
pub(crate) fn landmark_model(path: Option<&Path>, finder: Finder) -> Result<Model> {
    let Some(path) = path else {
        return Ok(locate::builtin()?);
    };
    let model = Model::load(path)?;
    check_finder(path, &model, finder)?;
    Ok(model)
}

/// Refuses the model file `path` (read as `model`) for finding landmarks with `finder` where it
/// cannot: other than 68 points, or, for the search, without profiles.
pub(crate) fn check_finder(path: &Path, model: &Model, finder: Finder) -> Result<()> {
    let points = model.shape_model().num_points();
    if points != landmarks::ibug68::NUM_POINTS {
        bail!(
            "model file {} has {points}-point faces; landmarks are found with 68-point models only",
            path.display()
        );
    }
    if finder == Finder::Asm && model.search_model().is_none() {
        bail!(
            "model file {0} has no profiles for the landmark search (--finder asm); retrain it \
             with `facefuse train --out {0}` (add the --dataset it was trained on)",
            path.display()
        );
    }
    Ok(())
}

/// The search's turn in words: "frontal" within 2.5°, else the degrees and the side the nose
/// points to in the image.
fn turn_words(degrees: f32) -> String {
    match degrees {
        d if d.abs() < 2.5 => "frontal".into(),
        d if d > 0.0 => format!("turned {d:.0}° (nose to the image's right)"),
        d => format!("turned {:.0}° (nose to the image's left)", -d),
    }
}

/// One line on how the fit went, for stderr where a command fits a target on the way.
pub(crate) fn summary(path: &Path, located: &Located) -> String {
    let b = &located.faces[located.chosen];
    let how = match &located.mesh {
        Some(seen) => format!(
            "{}, pitch {:.0}°, roll {:.0}°; face mesh sure {:.0} %, the shape model moved its \
             points {:.1} % of the face's width",
            turn_words(seen.pose.yaw.to_degrees()),
            seen.pose.pitch.to_degrees(),
            seen.pose.roll.to_degrees(),
            seen.presence * 100.0,
            seen.fit_moved * 100.0
        ),
        None => format!(
            "{}; {} search steps, fit score {:.1} (lower: the photo looks more like the \
             training faces there)",
            turn_words(located.found.yaw.to_degrees()),
            located.found.steps,
            located.found.score
        ),
    };
    format!(
        "found {}'s landmarks: face {} of {} at ({:.0}, {:.0}), {:.0}×{:.0} pixels, {how}",
        path.display(),
        located.chosen + 1,
        located.faces.len(),
        b.x,
        b.y,
        b.width,
        b.height,
    )
}

/// `file` in `dir`: the landmarks a command found for a target, 1-based.
pub(crate) fn write_beside(dir: &Path, file: &str, shape: &Shape) -> Result<PathBuf> {
    let path = dir.join(file);
    landmarks::write(&path, shape, Origin::OneBased)?;
    Ok(path)
}

/// Refuses, before anything is synthesized or written, a face `located` in the photo `path`
/// that the face mesh sees turned further than synthesis goes. The planner reads the turn from
/// the landmarks on a head cylinder; the mesh's 3-D pose is the better reading of a photo.
pub(crate) fn refuse_turned(path: &Path, located: &Located) -> Result<()> {
    let Some(seen) = &located.mesh else { return Ok(()) };
    facefuse::plan::planner::refuse_turn(seen.pose.yaw.to_degrees(), "the face mesh's pose")
        .with_context(|| format!("cannot synthesize the face found in {}", path.display()))
}

/// The viewer's options from `view` (and the demo's) arguments. With `--target IMG` and no
/// `--target-landmarks`, the landmarks are found in the photo and kept in memory: nothing is
/// written beside the photo (its folder may be read-only, a shared drive, a camera card) until
/// the landmark editor saves them.
pub(crate) fn for_viewer(args: crate::cli::ViewArgs) -> Result<facefuse::viewer::ViewOptions> {
    let (Some(image), None) = (args.target.clone(), &args.target_landmarks) else {
        return Ok(args.into());
    };
    let photo = facefuse::io::read_image(&image)?;
    let model = landmark_model(args.model.as_deref(), args.finder)?;
    let located = locate::locate(&photo, &image, &model, None, args.finder)?;
    eprintln!("{}", summary(&image, &located));
    refuse_turned(&image, &located)?;
    eprintln!(
        "kept them in memory; to correct and keep them, open the landmark editor and Save \
         (or run facefuse landmarks {})",
        image.display()
    );
    let mut options: facefuse::viewer::ViewOptions = args.into();
    options.target = Some(facefuse::viewer::FaceSource::Found(image, located.found.shape));
    Ok(options)
}

/// `facefuse landmarks --json`'s report.
fn report(
    args: &LandmarksArgs,
    photo: &image::RgbaImage,
    located: &Located,
    out: &Path,
    milliseconds: f64,
) -> serde_json::Value {
    let mut report = serde_json::json!({
        "image": args.image.display().to_string(),
        "width": photo.width(),
        "height": photo.height(),
        "finder": args.finder.name(),
        "faces": located.faces,
        "face": located.chosen + 1,
        "landmarks": located.found.shape.points.iter().map(|p| [p.x, p.y]).collect::<Vec<_>>(),
        "yaw_degrees": located.found.yaw.to_degrees(),
        "milliseconds": milliseconds,
        "out": out.display().to_string(),
    });
    let extra = match &located.mesh {
        Some(seen) => serde_json::json!({
            "presence": seen.presence,
            "pose_degrees": {
                "yaw": seen.pose.yaw.to_degrees(),
                "pitch": seen.pose.pitch.to_degrees(),
                "roll": seen.pose.roll.to_degrees(),
            },
            "fit_moved": seen.fit_moved,
        }),
        None => serde_json::json!({ "steps": located.found.steps, "score": located.found.score }),
    };
    if let (Some(r), serde_json::Value::Object(e)) = (report.as_object_mut(), extra) {
        r.extend(e);
    }
    report
}

/// `facefuse landmarks`.
pub(crate) fn run(args: &LandmarksArgs) -> Result<()> {
    let out = args.out.clone().unwrap_or_else(|| args.image.with_extension("pts"));
    let ext = out.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    if !matches!(ext.as_deref(), Some("pts" | "json")) {
        bail!("landmark file {} must end in .pts or .json", out.display());
    }
    if out.exists() && !args.force {
        bail!("landmark file {} exists (pass --force to replace it)", out.display());
    }
    let photo = facefuse::io::read_image(&args.image)?;
    let model = landmark_model(args.model.as_deref(), args.finder)?;
    let started = std::time::Instant::now();
    let face = args.face.map(|k| k as usize - 1);
    let located = locate::locate(&photo, &args.image, &model, face, args.finder)?;
    let elapsed = started.elapsed().as_secs_f64() * 1e3;
    landmarks::write(&out, &located.found.shape, Origin::OneBased)
        .with_context(|| format!("writing the landmarks of {}", args.image.display()))?;
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&report(args, &photo, &located, &out, elapsed))?
        );
    } else {
        println!("{} in {elapsed:.0} ms", summary(&args.image, &located));
        println!("wrote {}", out.display());
    }
    Ok(())
}
