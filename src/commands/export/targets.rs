//! The faces an export renders: a `--target` photo (with its landmark file, or with landmarks
//! found in it), the photos of a `--targets` batch, a dataset subject, or the built-in new face.

use std::path::{Path, PathBuf};

use anyhow::{Context as _, Result, bail};
use facefuse::dataset::Dataset;
use facefuse::landmarks::Shape;
use facefuse::model::Model;
use facefuse::plan::Target;
use facefuse::{canonical, generator, io};
use image::RgbaImage;

use crate::cli::ExportArgs;

/// A target with the name its files carry.
pub(super) struct NamedTarget {
    pub(super) name: String,
    pub(super) target: Target,
}

/// Image extensions a batch folder is searched for.
const IMAGE_EXTENSIONS: [&str; 3] = ["png", "jpg", "jpeg"];

/// The (image, landmarks) pairs of `--targets`: a folder or a list file; an image without a
/// landmark file has its landmarks found.
fn batch(path: &Path) -> Result<Vec<(PathBuf, Option<PathBuf>)>> {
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
        return Ok(images
            .into_iter()
            .map(|img| {
                let pts =
                    ["pts", "json"].iter().map(|e| img.with_extension(e)).find(|p| p.is_file());
                (img, pts)
            })
            .collect());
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
        let pair = match fields[..] {
            [img] => (base.join(img), None),
            [img, pts] => (base.join(img), Some(base.join(pts))),
            _ => bail!(
                "targets list {}:{}: expected 'IMAGE [LANDMARKS]', found '{line}'",
                path.display(),
                no + 1
            ),
        };
        pairs.push(pair);
    }
    if pairs.is_empty() {
        bail!("targets list {} names no targets", path.display());
    }
    Ok(pairs)
}

/// The names given so far in a batch, and per stem the next number to try after it.
#[derive(Default)]
struct Names {
    taken: std::collections::HashSet<String>,
    next: std::collections::HashMap<String, usize>,
}

impl Names {
    /// A file stem that names a target in output files, made unique within the batch: the stem,
    /// or else the first of `STEM-2`, `STEM-3`, … not taken. Each stem's count goes on from
    /// where it stopped (the names before it stay taken), so a listing naming one file 10 000
    /// times is not 10 000² tries.
    fn unique(&mut self, stem: &str) -> String {
        let k = self.next.entry(stem.to_string()).or_insert(1);
        loop {
            let name = if *k == 1 { stem.to_string() } else { format!("{stem}-{k}") };
            *k += 1;
            if self.taken.insert(name.clone()) {
                return name;
            }
        }
    }
}

/// A target of `--targets`, before its files are read.
pub(super) struct BatchTarget {
    /// Its name in output files, unique within the batch.
    pub(super) name: String,
    pub(super) image: PathBuf,
    /// Its landmark file; `None`: found in the image.
    pub(super) landmarks: Option<PathBuf>,
}

/// Landmarks a command found, and the file in its output folder they are written to.
pub(super) struct Found {
    pub(super) file: String,
    pub(super) shape: Shape,
}

impl BatchTarget {
    /// Reads its image and landmarks, finding them with `finder` where it has no landmark file
    /// (then also returned, to be written as `NAME-landmarks.pts`).
    pub(super) fn read(&self, finder: &Finder<'_>) -> Result<(NamedTarget, Option<Found>)> {
        let (image, landmarks, found) = match &self.landmarks {
            Some(pts) => {
                let (image, landmarks) =
                    facefuse::face::read(&self.image, pts, finder.args.landmarks_origin)?;
                (image, landmarks, None)
            }
            None => {
                let (image, shape) = finder.locate(&self.image)?;
                let found = Found { file: format!("{}-landmarks.pts", self.name), shape };
                (image, found.shape.clone(), Some(found))
            }
        };
        let target = Target { id: None, image, landmarks };
        Ok((NamedTarget { name: self.name.clone(), target }, found))
    }
}

/// Finds the landmarks of targets given without them: with the model file's profiles, or the
/// built-in faces' (read when first needed).
pub(super) struct Finder<'a> {
    args: &'a ExportArgs,
    model: &'a Model,
    built_in: std::cell::OnceCell<Model>,
}

impl<'a> Finder<'a> {
    /// The finder of an export with `args`, whose shape model is `model`.
    pub(super) fn new(args: &'a ExportArgs, model: &'a Model) -> Finder<'a> {
        Finder { args, model, built_in: std::cell::OnceCell::new() }
    }

    fn model(&self) -> Result<&Model> {
        if let Some(path) = &self.args.model {
            crate::commands::landmarks::check_finder(path, self.model, self.args.finder)?;
            return Ok(self.model);
        }
        if let Some(m) = self.built_in.get() {
            return Ok(m);
        }
        let m = crate::commands::landmarks::landmark_model(None, self.args.finder)?;
        Ok(self.built_in.get_or_init(|| m))
    }

    /// The photo `img` and the landmarks found in it, reported on stderr.
    fn locate(&self, img: &Path) -> Result<(RgbaImage, Shape)> {
        let image = io::read_image(img)?;
        let located = facefuse::locate::locate(&image, img, self.model()?, None, self.args.finder)?;
        eprintln!("{}", crate::commands::landmarks::summary(img, &located));
        crate::commands::landmarks::refuse_turned(img, &located)?;
        Ok((image, located.found.shape))
    }
}

/// The targets of `--targets`, sorted by image path (the order slices are cut from), each named
/// after its image's file stem.
pub(super) fn batch_targets(list: &Path) -> Result<Vec<BatchTarget>> {
    let mut pairs = batch(list)?;
    pairs.sort();
    let mut names = Names::default();
    Ok(pairs
        .into_iter()
        .map(|(image, landmarks)| {
            let stem =
                image.file_stem().map_or("target".into(), |s| s.to_string_lossy().into_owned());
            BatchTarget { name: names.unique(&stem), image, landmarks }
        })
        .collect())
}

/// The target of an export that is not a batch (`--targets` is read one target at a time), and
/// the landmarks found for it where it was given without them (to be written beside the outputs
/// as `landmarks.pts`).
pub(super) fn targets(
    args: &ExportArgs,
    dataset: &Dataset,
    finder: &Finder<'_>,
) -> Result<(Vec<NamedTarget>, Vec<Found>)> {
    if let Some(img) = &args.target {
        let name = img.file_stem().map_or("target".into(), |s| s.to_string_lossy().into_owned());
        let t = BatchTarget { name, image: img.clone(), landmarks: args.target_landmarks.clone() };
        let (target, found) = t.read(finder)?;
        let found = found.map(|f| Found { file: "landmarks.pts".into(), shape: f.shape });
        return Ok((vec![target], found.into_iter().collect()));
    }
    Ok((vec![default_target(args, dataset)?], Vec::new()))
}

/// The target when none is named: the subject `--subject`, the built-in new face, or the
/// dataset's first subject.
fn default_target(args: &ExportArgs, dataset: &Dataset) -> Result<NamedTarget> {
    // A face the model never saw, as the paper's figure 5 ("we input a new target face"); it is
    // also what `--subject` names by its id.
    let new_face = args
        .data
        .dataset
        .is_none()
        .then(|| generator::subject(generator::BUILTIN_SEED, generator::BUILTIN_SUBJECTS));
    let named = |id: &String| new_face.as_ref().is_some_and(|p| p.id() == id.as_str());
    if let Some(id) = args.subject.as_ref().filter(|id| !named(id)) {
        let s = dataset.subject(id).with_context(|| {
            let ids: Vec<_> = dataset.subjects.iter().take(5).map(|s| s.id.as_str()).collect();
            format!(
                "subject '{id}' is not in {} (its subjects are {}, …)",
                dataset.name,
                ids.join(", ")
            )
        })?;
        let image = s.neutral.load_image()?;
        return Ok(NamedTarget {
            name: id.clone(),
            target: Target { id: Some(id.clone()), image, landmarks: s.neutral.landmarks.clone() },
        });
    }
    if let Some(person) = new_face {
        let image = person.render(None, canonical::CANONICAL_SIZE);
        let landmarks = person.landmarks_at(None, canonical::CANONICAL_SIZE);
        return Ok(NamedTarget {
            name: person.id().to_string(),
            target: Target { id: None, image, landmarks },
        });
    }
    let first = dataset.subjects.first().context("the dataset has no subjects")?;
    Ok(NamedTarget {
        name: first.id.clone(),
        target: Target {
            id: Some(first.id.clone()),
            image: first.neutral.load_image()?,
            landmarks: first.neutral.landmarks.clone(),
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_made_unique_in_order() {
        let mut names = Names::default();
        let given: Vec<String> =
            ["a", "a", "a-2", "a", "b", "a-3"].iter().map(|s| names.unique(s)).collect();
        // "a-2" the file is taken by the second "a"; the fourth "a" goes on from 3, so the file
        // "a-3" after it is "a-3-2".
        assert_eq!(given, ["a", "a-2", "a-2-2", "a-3", "b", "a-3-2"]);
        let mut many = Names::default();
        let last = (0..10_000).map(|_| many.unique("face")).last().unwrap();
        assert_eq!(last, "face-10000");
    }
}
