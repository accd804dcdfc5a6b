//! Datasets: subjects with a neutral face and expression faces (image + landmarks each).
//!
//! A dataset comes from a folder in the layout of [`manifest`] ([`Dataset::load`]), from another
//! layout through an importer ([`import`]: the CK+ tree, CSV or JSON listings; [`Dataset::open`]
//! takes a folder of either kind), or from the synthetic generator ([`Dataset::synthetic`],
//! [`Dataset::builtin`]), whose images are rendered on demand so that a command needing two
//! faces does not draw 560. [`normalize`] brings faces into the canonical frame.

pub mod import;
pub mod manifest;
pub mod normalize;

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Component, Path, PathBuf};
use std::sync::Arc;

use glam::Affine2;
use image::RgbaImage;

use crate::expression::Expression;
use crate::landmarks::{self, Shape, ibug68};
use crate::{canonical, generator};
use manifest::{FaceEntry, Frame, Manifest, Scheme};

/// Where a face's pixels come from.
#[derive(Clone, Debug)]
pub enum ImageSource {
    /// An image file, optionally resampled into the canonical frame on load.
    File {
        /// The file.
        path: PathBuf,
        /// The normalization of a `raw` dataset; `None` when the file is used as it is.
        canonical_from_image: Option<Affine2>,
    },
    /// A face of the synthetic generator, rendered when asked for.
    Synthetic {
        /// The person.
        subject: Arc<generator::Subject>,
        /// `None` for neutral, or an expression and its intensity.
        expression: Option<(Expression, f32)>,
        /// Image side in pixels (of the canonical frame, before any pose).
        size: u32,
        /// A raw variant's in-plane pose and canvas (`None`: the canonical frame).
        pose: Option<generator::Pose>,
    },
}

/// One image of a subject with its landmarks (0-based pixels of that image).
#[derive(Clone, Debug)]
pub struct Face {
    /// Landmarks in the pixels of [`Face::load_image`]'s result.
    pub landmarks: Shape,
    /// The pixels.
    pub image: ImageSource,
}

impl Face {
    /// Loads (or renders) the image, in the frame of [`Face::landmarks`].
    pub fn load_image(&self) -> Result<RgbaImage, crate::io::ImageError> {
        match &self.image {
            ImageSource::File { path, canonical_from_image } => {
                let img = crate::io::read_image(path)?;
                Ok(match canonical_from_image {
                    Some(t) => normalize::warp_to_canonical(&img, *t),
                    None => img,
                })
            }
            ImageSource::Synthetic { subject, expression, pose: Some(pose), .. } => {
                Ok(subject.render_posed(*expression, pose).0)
            }
            ImageSource::Synthetic { subject, expression, size, pose: None } => {
                Ok(subject.render(*expression, *size))
            }
        }
    }
}

/// A person: the neutral face, the peak expressions, and optional intermediate intensities.
#[derive(Clone, Debug)]
pub struct Subject {
    /// Unique id within the dataset.
    pub id: String,
    /// The neutral face.
    pub neutral: Face,
    /// Peak (φ = 1) faces.
    pub expressions: BTreeMap<Expression, Face>,
    /// Intermediate intensities, ascending in φ (ground truth for evaluation).
    pub intensities: BTreeMap<Expression, Vec<(f32, Face)>>,
    /// The generator's person, for synthetic subjects (ground-truth marks and any intensity).
    pub synthetic: Option<Arc<generator::Subject>>,
}

/// A set of subjects with a consistent landmark count.
#[derive(Clone, Debug)]
pub struct Dataset {
    /// Where it came from, for messages ("built-in synthetic" or a folder).
    pub name: String,
    /// Landmark scheme.
    pub scheme: Scheme,
    /// Whether the faces are in the canonical frame or posed (raw, before normalization).
    pub frame: Frame,
    /// The subjects, in manifest order.
    pub subjects: Vec<Subject>,
}

/// A dataset that cannot be loaded or written.
#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    /// The manifest cannot be read.
    #[error("cannot read dataset manifest {path}: {source}")]
    ReadManifest {
        /// The manifest path.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The manifest is not a valid facefuse manifest.
    #[error("dataset manifest {path}: {problem}")]
    Manifest {
        /// The manifest path.
        path: PathBuf,
        /// What is wrong.
        problem: String,
    },
    /// Two subjects share an id.
    #[error("dataset {root}: subject id '{id}' appears more than once")]
    DuplicateId {
        /// The dataset folder.
        root: PathBuf,
        /// The id.
        id: String,
    },
    /// One entry of a subject is bad.
    #[error("dataset {root}: subject '{subject}': {problem}")]
    Entry {
        /// The dataset folder.
        root: PathBuf,
        /// The subject id.
        subject: String,
        /// What is wrong, naming the file where there is one.
        problem: String,
    },
    /// A dataset in another layout (CK+) cannot be read.
    #[error(transparent)]
    Import(Box<import::ImportError>),
    /// Writing the dataset failed.
    #[error("cannot write dataset file {path}: {source}")]
    Write {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
}

impl Dataset {
    /// The built-in dataset: [`generator::BUILTIN_SUBJECTS`] subjects from [`generator::BUILTIN_SEED`] in
    /// the 256×256 canonical frame, no files needed.
    pub fn builtin() -> Dataset {
        Dataset::synthetic(
            generator::BUILTIN_SEED,
            generator::BUILTIN_SUBJECTS,
            canonical::CANONICAL_SIZE,
            &[],
        )
    }

    /// A synthetic dataset of `num_subjects` subjects from `seed`, images `size`² pixels, with the
    /// intermediate intensities `intensities` (each in (0, 1)) for every expression. Only landmarks
    /// are computed here; images are rendered by [`Face::load_image`].
    pub fn synthetic(seed: u64, num_subjects: usize, size: u32, intensities: &[f32]) -> Dataset {
        let subjects = (0..num_subjects)
            .map(|i| {
                let person = Arc::new(generator::subject(seed, i));
                let face = |expression: Option<(Expression, f32)>| Face {
                    landmarks: person.landmarks_at(expression, size),
                    image: ImageSource::Synthetic {
                        subject: person.clone(),
                        expression,
                        size,
                        pose: None,
                    },
                };
                Subject {
                    id: person.id().to_string(),
                    neutral: face(None),
                    expressions: Expression::ALL
                        .iter()
                        .map(|&e| (e, face(Some((e, 1.0)))))
                        .collect(),
                    intensities: if intensities.is_empty() {
                        BTreeMap::new()
                    } else {
                        Expression::ALL
                            .iter()
                            .map(|&e| {
                                (
                                    e,
                                    intensities
                                        .iter()
                                        .map(|&phi| (phi, face(Some((e, phi)))))
                                        .collect(),
                                )
                            })
                            .collect()
                    },
                    synthetic: Some(person.clone()),
                }
            })
            .collect();
        Dataset {
            name: format!("synthetic (seed {seed}, {num_subjects} subjects)"),
            scheme: Scheme::Ibug68,
            frame: Frame::Canonical,
            subjects,
        }
    }

    /// The raw variant of [`Dataset::synthetic`]: every subject photographed in its own
    /// in-plane pose (rotation up to ±0.2 rad, scale 1.1–1.5, offset up to 20 px) on a 480×440
    /// canvas, as a camera would, to exercise canonical-frame normalization; turned in yaw by up to
    /// ±`max_yaw_degrees` ([`generator::raw_pose_turned`]; 0 for frontal faces). The pose is a pure
    /// function of the seed and the subject's index; all images of a subject share it.
    pub fn synthetic_posed(
        seed: u64,
        num_subjects: usize,
        intensities: &[f32],
        max_yaw_degrees: f32,
    ) -> Dataset {
        let mut dataset =
            Dataset::synthetic(seed, num_subjects, canonical::CANONICAL_SIZE, intensities);
        for (i, s) in dataset.subjects.iter_mut().enumerate() {
            let pose = generator::raw_pose_turned(seed, i, max_yaw_degrees.to_radians());
            let faces = std::iter::once(&mut s.neutral)
                .chain(s.expressions.values_mut())
                .chain(s.intensities.values_mut().flat_map(|l| l.iter_mut().map(|(_, f)| f)));
            for face in faces {
                face.landmarks = face.landmarks.map(|p| pose.canvas_from_canonical(p));
                if let ImageSource::Synthetic { pose: p, .. } = &mut face.image {
                    *p = Some(pose);
                }
            }
        }
        dataset.frame = Frame::Raw;
        dataset
    }

    /// Loads a dataset folder (or its `manifest.json`), validating every entry: the files exist
    /// and are readable images and landmark files, point counts agree, ids are unique,
    /// expressions are known, paths stay inside the folder, landmarks lie inside their images.
    pub fn load(path: &Path) -> Result<Dataset, DatasetError> {
        let (root, manifest_path) = if path.is_dir() {
            (path.to_path_buf(), path.join("manifest.json"))
        } else {
            (path.parent().unwrap_or(Path::new(".")).to_path_buf(), path.to_path_buf())
        };
        let bytes = std::fs::read(&manifest_path)
            .map_err(|source| DatasetError::ReadManifest { path: manifest_path.clone(), source })?;
        let bad = |problem: String| DatasetError::Manifest { path: manifest_path.clone(), problem };
        let value: serde_json::Value =
            serde_json::from_slice(&bytes).map_err(|e| bad(format!("not valid JSON: {e}")))?;
        match value.get("format").and_then(|f| f.as_str()) {
            Some(manifest::FORMAT) => {}
            other => {
                return Err(bad(format!("format is {other:?}, expected \"{}\"", manifest::FORMAT)));
            }
        }
        match value.get("version").and_then(|v| v.as_u64()) {
            Some(v) if v == manifest::VERSION as u64 => {}
            other => {
                return Err(bad(format!(
                    "unsupported version {other:?} (this build reads {})",
                    manifest::VERSION
                )));
            }
        }
        let manifest: Manifest = serde_json::from_value(value).map_err(|e| bad(e.to_string()))?;
        if manifest.subjects.is_empty() {
            return Err(bad("the dataset has no subjects".into()));
        }
        let loader = Loader { root: &root, manifest: &manifest, num_points: None };
        loader.load()
    }

    /// Opens what `--dataset PATH` names: a CK+ tree (a folder holding `cohn-kanade-images/`,
    /// read in place by [`import::ckplus::read`] with 0-based landmarks, its skipped files
    /// logged as warnings), or else a dataset folder or manifest ([`Dataset::load`]).
    pub fn open(path: &Path) -> Result<Dataset, DatasetError> {
        if !import::ckplus::is_ckplus_tree(path) {
            return Dataset::load(path);
        }
        let imported = import::ckplus::read(path, &import::ckplus::CkplusOptions::default())
            .map_err(|e| DatasetError::Import(Box::new(e)))?;
        if !imported.skipped.is_empty() {
            log::warn!(
                "CK+ tree {}: {} files or sequences left out (`facefuse import ckplus` lists them)",
                path.display(),
                imported.skipped.len()
            );
            for s in imported.skipped.iter().take(5) {
                log::warn!("  {s}");
            }
        }
        Ok(imported.dataset)
    }

    /// The subject with id `id`.
    pub fn subject(&self, id: &str) -> Option<&Subject> {
        self.subjects.iter().find(|s| s.id == id)
    }

    /// Number of subjects.
    pub fn num_subjects(&self) -> usize {
        self.subjects.len()
    }

    /// Number of images (neutral, peaks and intermediate intensities).
    pub fn num_images(&self) -> usize {
        self.subjects
            .iter()
            .map(|s| 1 + s.expressions.len() + s.intensities.values().map(Vec::len).sum::<usize>())
            .sum()
    }

    /// Landmark count (the same for every face).
    pub fn num_points(&self) -> usize {
        self.subjects.first().map_or(0, |s| s.neutral.landmarks.num_points())
    }

    /// How many subjects have each expression.
    pub fn expression_counts(&self) -> BTreeMap<Expression, usize> {
        let mut counts = BTreeMap::new();
        for s in &self.subjects {
            for &e in s.expressions.keys() {
                *counts.entry(e).or_insert(0) += 1;
            }
        }
        counts
    }
}

struct Loader<'a> {
    root: &'a Path,
    manifest: &'a Manifest,
    num_points: Option<(usize, PathBuf)>,
}

impl Loader<'_> {
    fn load(mut self) -> Result<Dataset, DatasetError> {
        let mut seen = BTreeSet::new();
        let mut subjects = Vec::with_capacity(self.manifest.subjects.len());
        for entry in &self.manifest.subjects {
            if !seen.insert(entry.id.as_str()) {
                return Err(DatasetError::DuplicateId {
                    root: self.root.to_path_buf(),
                    id: entry.id.clone(),
                });
            }
            subjects.push(self.subject(entry)?);
        }
        // Raw faces are normalized on load: in memory the dataset is canonical.
        Ok(Dataset {
            name: self.root.display().to_string(),
            scheme: self.manifest.landmark_scheme,
            frame: Frame::Canonical,
            subjects,
        })
    }

    fn subject(&mut self, entry: &manifest::SubjectEntry) -> Result<Subject, DatasetError> {
        let err = |problem: String| DatasetError::Entry {
            root: self.root.to_path_buf(),
            subject: entry.id.clone(),
            problem,
        };
        if entry.id.trim().is_empty() {
            return Err(err("the subject id is empty".into()));
        }
        let expression = |name: &str| name.parse::<Expression>().map_err(|e| err(format!("{e}")));
        let neutral = self.face(&entry.id, &entry.neutral.image, &entry.neutral.landmarks)?;
        let mut expressions = BTreeMap::new();
        for (name, face) in &entry.expressions {
            expressions
                .insert(expression(name)?, self.face(&entry.id, &face.image, &face.landmarks)?);
        }
        let mut intensities = BTreeMap::new();
        for (name, list) in &entry.intensities {
            let e = expression(name)?;
            let mut faces = Vec::with_capacity(list.len());
            for item in list {
                if !(item.phi > 0.0 && item.phi < 1.0) {
                    return Err(err(format!(
                        "{name} intensity {} is outside (0, 1) for {}",
                        item.phi, item.image
                    )));
                }
                faces.push((item.phi, self.face(&entry.id, &item.image, &item.landmarks)?));
            }
            faces.sort_by(|a, b| a.0.total_cmp(&b.0));
            intensities.insert(e, faces);
        }
        Ok(Subject { id: entry.id.clone(), neutral, expressions, intensities, synthetic: None })
    }

    fn face(&mut self, subject: &str, image: &str, landmarks: &str) -> Result<Face, DatasetError> {
        let err = |problem: String| DatasetError::Entry {
            root: self.root.to_path_buf(),
            subject: subject.to_string(),
            problem,
        };
        let image_path = self.resolve(image).map_err(&err)?;
        let landmark_path = self.resolve(landmarks).map_err(&err)?;
        let shape = landmarks::read(&landmark_path, self.manifest.pts_origin)
            .map_err(|e| err(e.to_string()))?;
        match &self.num_points {
            None => self.num_points = Some((shape.num_points(), landmark_path.clone())),
            Some((n, first)) if *n != shape.num_points() => {
                return Err(err(format!(
                    "{} has {} points, but {} has {n}; every face of a dataset needs the same count",
                    landmark_path.display(),
                    shape.num_points(),
                    first.display()
                )));
            }
            Some(_) => {}
        }
        if self.manifest.landmark_scheme == Scheme::Ibug68 {
            ibug68::require(&shape, "the ibug68 landmark scheme")
                .map_err(|e| err(format!("{}: {e}", landmark_path.display())))?;
        }
        // A degenerate face is refused here, naming its file, not later by a model or a plan
        // that no longer knows where it came from.
        crate::shape::check_shape(&shape, None)
            .map_err(|p| err(format!("{}: the face {p}", landmark_path.display())))?;
        let (w, h) = crate::io::image_dimensions(&image_path).map_err(|e| err(e.to_string()))?;
        crate::landmarks::check_inside(&shape, w, h)
            .map_err(|p| err(format!("{}: {p}", landmark_path.display())))?;
        let (landmarks, canonical_from_image) = match self.manifest.frame {
            Frame::Canonical => (shape, None),
            Frame::Raw => {
                let t = normalize::canonical_from_image(&shape)
                    .map_err(|p| err(format!("{}: {p}", landmark_path.display())))?;
                (shape.map(|p| t.transform_point2(p)), Some(t))
            }
        };
        Ok(Face { landmarks, image: ImageSource::File { path: image_path, canonical_from_image } })
    }

    /// Joins a manifest path to the root, refusing absolute paths and `..`.
    fn resolve(&self, rel: &str) -> Result<PathBuf, String> {
        let p = Path::new(rel);
        if rel.is_empty() {
            return Err("an empty path".into());
        }
        if p.components().any(|c| !matches!(c, Component::Normal(_) | Component::CurDir)) {
            return Err(format!("path '{rel}' leaves the dataset folder (absolute or with '..')"));
        }
        Ok(self.root.join(p))
    }
}

/// Writes `face` as `DIR/<stem>.png` and `DIR/<stem>.pts` (1-based), returning the manifest entry.
fn write_face(
    dir: &Path,
    stem: &str,
    landmarks: &Shape,
    image: &RgbaImage,
) -> Result<FaceEntry, DatasetError> {
    let image_rel = format!("{stem}.png");
    let pts_rel = format!("{stem}.pts");
    let image_path = dir.join(&image_rel);
    crate::io::write_png(&image_path, image)
        .map_err(|source| DatasetError::Write { path: image_path, source })?;
    let pts_path = dir.join(&pts_rel);
    crate::io::write_atomic(
        &pts_path,
        landmarks::pts::format(landmarks, landmarks::pts::Origin::OneBased).as_bytes(),
    )
    .map_err(|source| DatasetError::Write { path: pts_path, source })?;
    Ok(FaceEntry { image: image_rel, landmarks: pts_rel })
}

/// What [`Dataset::write`] does with a face whose image cannot be read or decoded.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum OnUnreadable {
    /// Stop with the error.
    Fail,
    /// Leave the face out and report it (with what else it takes along: a subject's neutral face
    /// takes the subject, a peak its expression's intensities).
    Skip,
}

/// A face that could not be written, and whether the error may be skipped.
enum PutError {
    Unreadable(crate::io::ImageError),
    Write(DatasetError),
}

/// File stems of an expression's intermediate intensities: `happy_0.50`, with as many decimals
/// (two at least, six at most) as keep the names of the list apart.
fn intensity_stems(e: Expression, phis: &[f32]) -> Vec<String> {
    let stems = |digits: usize| -> Vec<String> {
        phis.iter().map(|phi| format!("{}_{phi:.digits$}", e.name())).collect()
    };
    for digits in 2..6 {
        let names = stems(digits);
        if names.iter().collect::<BTreeSet<_>>().len() == names.len() {
            return names;
        }
    }
    stems(6)
}

impl Dataset {
    /// Writes every face of a dataset into the empty folder `dir` in the [`manifest`] layout,
    /// rendering in parallel; `progress` is called once per image written.
    pub fn write(
        &self,
        dir: &Path,
        progress: &(dyn Fn() + Sync),
    ) -> Result<Manifest, DatasetError> {
        self.write_impl(dir, progress, OnUnreadable::Fail).map(|(m, _)| m)
    }

    /// [`Dataset::write`], leaving out the faces whose image file cannot be read or decoded
    /// instead of failing: a subject whose neutral image is unreadable is left out whole, an
    /// expression whose peak image is unreadable is left out with its intermediate intensities.
    /// Returns the manifest of what was written and what was left out. `progress` is called
    /// once per face, written or not.
    pub fn write_readable(
        &self,
        dir: &Path,
        progress: &(dyn Fn() + Sync),
    ) -> Result<(Manifest, Vec<import::Skipped>), DatasetError> {
        self.write_impl(dir, progress, OnUnreadable::Skip)
    }

    fn write_impl(
        &self,
        dir: &Path,
        progress: &(dyn Fn() + Sync),
        on_unreadable: OnUnreadable,
    ) -> Result<(Manifest, Vec<import::Skipped>), DatasetError> {
        use rayon::prelude::*;
        let per_subject = self
            .subjects
            .par_iter()
            .map(|s| write_subject(dir, s, progress, on_unreadable))
            .collect::<Result<Vec<_>, DatasetError>>()?;
        let mut subjects = Vec::with_capacity(per_subject.len());
        let mut skipped = Vec::new();
        for (entry, left_out) in per_subject {
            subjects.extend(entry);
            skipped.extend(left_out);
        }
        let manifest = Manifest {
            format: manifest::FORMAT.into(),
            version: manifest::VERSION,
            landmark_scheme: self.scheme,
            pts_origin: landmarks::pts::Origin::OneBased,
            frame: self.frame,
            subjects,
        };
        let path = dir.join("manifest.json");
        let text = serde_json::to_string_pretty(&manifest).map_err(|e| DatasetError::Write {
            path: path.clone(),
            source: std::io::Error::other(e),
        })? + "\n";
        crate::io::write_atomic(&path, text.as_bytes())
            .map_err(|source| DatasetError::Write { path, source })?;
        Ok((manifest, skipped))
    }
}

/// Writes one subject's faces into `dir/ID/`: its manifest entry, `None` when its neutral face
/// is unreadable and skipped (then nothing of it is written), and what was left out.
fn write_subject(
    dir: &Path,
    s: &Subject,
    progress: &(dyn Fn() + Sync),
    on_unreadable: OnUnreadable,
) -> Result<(Option<manifest::SubjectEntry>, Vec<import::Skipped>), DatasetError> {
    let sub = dir.join(&s.id);
    crate::io::create_dir_all(&sub)
        .map_err(|source| DatasetError::Write { path: sub.clone(), source })?;
    let put = |stem: &str, face: &Face| -> Result<FaceEntry, PutError> {
        progress();
        let img = face.load_image().map_err(PutError::Unreadable)?;
        let mut entry = write_face(&sub, stem, &face.landmarks, &img).map_err(PutError::Write)?;
        entry.image = format!("{}/{}", s.id, entry.image);
        entry.landmarks = format!("{}/{}", s.id, entry.landmarks);
        Ok(entry)
    };
    let mut skipped = Vec::new();
    // Ok(None): the face was left out (and recorded, with `consequence`).
    let mut attempt =
        |stem: &str, face: &Face, consequence: &str| -> Result<Option<FaceEntry>, DatasetError> {
            match put(stem, face) {
                Ok(entry) => Ok(Some(entry)),
                Err(PutError::Write(e)) => Err(e),
                Err(PutError::Unreadable(e)) => match on_unreadable {
                    OnUnreadable::Fail => Err(DatasetError::Entry {
                        root: dir.to_path_buf(),
                        subject: s.id.clone(),
                        problem: e.to_string(),
                    }),
                    OnUnreadable::Skip => {
                        skipped.push(import::Skipped {
                            path: e.path.clone(),
                            reason: format!("{}{consequence}", e.problem),
                        });
                        Ok(None)
                    }
                },
            }
        };
    let rest = s.expressions.len() + s.intensities.values().map(Vec::len).sum::<usize>();
    let Some(neutral) = attempt(
        "neutral",
        &s.neutral,
        &format!("; subject {} is left out: it is its neutral face", s.id),
    )?
    else {
        (0..rest).for_each(|_| progress());
        // Nothing was written into it.
        let _ = std::fs::remove_dir(&sub);
        return Ok((None, skipped));
    };
    let mut expressions = BTreeMap::new();
    for (e, face) in &s.expressions {
        let consequence = match s.intensities.get(e) {
            Some(list) if !list.is_empty() => {
                format!("; {e} is left out for {}: it is its peak", s.id)
            }
            _ => String::new(),
        };
        if let Some(entry) = attempt(e.name(), face, &consequence)? {
            expressions.insert(e.name().to_string(), entry);
        }
    }
    let mut intensities = BTreeMap::new();
    for (e, list) in &s.intensities {
        if s.expressions.contains_key(e) && !expressions.contains_key(e.name()) {
            (0..list.len()).for_each(|_| progress());
            continue;
        }
        let phis: Vec<f32> = list.iter().map(|(phi, _)| *phi).collect();
        let mut items = Vec::new();
        for ((phi, face), stem) in list.iter().zip(intensity_stems(*e, &phis)) {
            if let Some(entry) = attempt(&stem, face, "")? {
                items.push(manifest::IntensityEntry {
                    phi: *phi,
                    image: entry.image,
                    landmarks: entry.landmarks,
                });
            }
        }
        if !items.is_empty() {
            intensities.insert(e.name().to_string(), items);
        }
    }
    let entry = manifest::SubjectEntry { id: s.id.clone(), neutral, expressions, intensities };
    Ok((Some(entry), skipped))
}

impl Dataset {
    /// The landmarks of every subject, as the shape model trains on them.
    pub fn training_subjects(&self) -> Vec<crate::model::TrainingSubject> {
        self.subjects
            .iter()
            .map(|s| crate::model::TrainingSubject {
                id: s.id.clone(),
                neutral: s.neutral.landmarks.clone(),
                expressions: s.expressions.iter().map(|(&e, f)| (e, f.landmarks.clone())).collect(),
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn intensity_stems_get_decimals_only_where_two_collide() {
        let e = Expression::Happy;
        assert_eq!(intensity_stems(e, &[0.25, 0.5]), ["happy_0.25", "happy_0.50"]);
        // 0.011 and 0.012 (frames of a long sequence) round alike at two decimals.
        assert_eq!(
            intensity_stems(e, &[0.011, 0.012, 0.5]),
            ["happy_0.011", "happy_0.012", "happy_0.500"]
        );
    }
}
