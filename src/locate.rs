//! A photo's 68 landmarks without another tool, by one of two finders ([`Finder`]):
//!
//! - the face mesh (the default): MediaPipe's detector and face mesh, learnt on real photos
//!   ([`facemesh`]), their 68 points then fitted by the shape model (|b_k| ≤ 3√λ_k, the turn
//!   the mesh shows), so that every found face is one the model can express;
//! - the ASM search, the paper's method: the frontal detector's box ([`detect`]), the mean shape
//!   placed in it ([`detect::place`]), then the search ([`search`]) on profiles learnt from a
//!   dataset's faces, stored with the shape model (and trained here).

use std::path::{Path, PathBuf};

use glam::Vec2;
use image::RgbaImage;
use rayon::prelude::*;

use crate::dataset::Dataset;
use crate::detect::{self, FaceBox, place::Placement};
use crate::facemesh::{self, Faces, Mesh, NetError, pose::HeadPose};
use crate::landmarks::turn::HeadTurn;
use crate::landmarks::{Shape, ibug68};
use crate::mesh::FaceMesh;
use crate::model::Model;
use crate::search::fit::Turn;
use crate::search::{self, Found, Learner};
use crate::shape::ShapeError;

/// The narrowest face box landmarks are fitted in, in the photo's pixels. Measured on the
/// fixture photo shrunk (tests/locate.rs): boxes of 29–30 pixels gave NME up to 9 %, boxes of
/// 31–35 pixels at most 6.9 %; the detector finds nothing much smaller.
pub const MIN_FACE_WIDTH: f32 = 32.0;

/// How a photo's landmarks are found.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Finder {
    /// The learned face mesh ([`facemesh`]), fitted by the shape model.
    #[default]
    Mesh,
    /// The ASM search on the model's profiles (the paper's method).
    Asm,
}

impl Finder {
    /// Every finder, the default first.
    pub const ALL: [Finder; 2] = [Finder::Mesh, Finder::Asm];

    /// Its name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Finder::Mesh => "mesh",
            Finder::Asm => "asm",
        }
    }
}

/// Why landmarks could not be found.
#[derive(Debug, thiserror::Error)]
pub enum LocateError {
    /// The face mesh's networks failed (a damaged build).
    #[error(transparent)]
    Net(#[from] NetError),
    /// The model was trained without images, or read from a version 1 file.
    #[error("the model has no profiles for finding landmarks")]
    NoProfiles,
    /// The model is not of the 68-point scheme.
    #[error("landmarks can only be found with a 68-point model; this one has {0} points")]
    NotIbug68(usize),
    /// The detector found no face.
    #[error("no face found in {}", image.display())]
    NoFace {
        /// The photo.
        image: PathBuf,
    },
    /// `--face K` beyond the faces found.
    #[error("{} has {found} face(s); there is no face {chosen}", image.display())]
    NoSuchFace {
        /// The photo.
        image: PathBuf,
        /// Faces found.
        found: usize,
        /// The face asked for, from 1.
        chosen: usize,
    },
    /// The face is too small to fit.
    #[error(
        "the face in {} is {width:.0} pixels wide; landmarks need a face at least {MIN_FACE_WIDTH:.0} pixels wide (a larger or closer photo)",
        image.display()
    )]
    TooSmall {
        /// The photo.
        image: PathBuf,
        /// The face box's width.
        width: f32,
    },
    /// The shape model could not be fitted (degenerate points).
    #[error("cannot fit the shape model to {}: {source}", image.display())]
    Fit {
        /// The photo.
        image: PathBuf,
        /// The cause.
        source: ShapeError,
    },
}

/// The landmarks found in a photo and the faces seen there.
#[derive(Clone, Debug)]
pub struct Located {
    /// Every face the detector found, largest first.
    pub faces: Vec<FaceBox>,
    /// The one fitted (index into `faces`).
    pub chosen: usize,
    /// The points, fitted by the shape model (for the mesh: `steps` 0, `score` NaN).
    pub found: Found,
    /// The finder that found them.
    pub finder: Finder,
    /// The face mesh's view of the face (the mesh finder only).
    pub mesh: Option<MeshSeen>,
}

/// What the face mesh saw of a face besides its points.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MeshSeen {
    /// How sure the mesh is of a face in its crop, 0–1.
    pub presence: f32,
    /// The head's pose from the mesh's 3-D points.
    pub pose: HeadPose,
    /// The mean distance of the mesh's 68 points from the shape model's fit of them, in face
    /// widths (the jaw's ends apart): how far the model bent them.
    pub fit_moved: f32,
    /// The crop the mesh was found in.
    pub region: facemesh::crop::Region,
}

/// The model's mean shape as points (the placement's reference).
fn mean_shape(model: &Model) -> Shape {
    let points = model.shape_model().mean_points();
    Shape::new(points.iter().map(|p| Vec2::new(p[0] as f32, p[1] as f32)).collect())
}

fn check(model: &Model) -> Result<&search::SearchModel, LocateError> {
    let points = model.shape_model().num_points();
    if points != ibug68::NUM_POINTS {
        return Err(LocateError::NotIbug68(points));
    }
    model.search_model().ok_or(LocateError::NoProfiles)
}

/// Finds the landmarks of face `face` (from 0, largest first; `None`: the largest) of `photo`,
/// whose file `path` the messages name, by `finder`. The mesh needs only the model's shape
/// model (68 points); the search also its profiles.
pub fn locate(
    photo: &RgbaImage,
    path: &Path,
    model: &Model,
    face: Option<usize>,
    finder: Finder,
) -> Result<Located, LocateError> {
    match finder {
        Finder::Mesh => by_mesh(photo, path, model, face),
        Finder::Asm => by_search(photo, path, model, face),
    }
}

/// Face `chosen` of `faces`, or why not.
fn chosen_face(faces: &[FaceBox], chosen: usize, path: &Path) -> Result<FaceBox, LocateError> {
    if faces.is_empty() {
        return Err(LocateError::NoFace { image: path.to_path_buf() });
    }
    let Some(b) = faces.get(chosen) else {
        return Err(LocateError::NoSuchFace {
            image: path.to_path_buf(),
            found: faces.len(),
            chosen: chosen + 1,
        });
    };
    if b.width < MIN_FACE_WIDTH {
        return Err(LocateError::TooSmall { image: path.to_path_buf(), width: b.width });
    }
    Ok(*b)
}

/// The mesh finder: the faces BlazeFace sees, or where it sees none the frontal detector's
/// (which finds some small faces it misses); the chosen one meshed; the shape model fitted to
/// the mesh's 68 points with the turn the mesh shows.
fn by_mesh(
    photo: &RgbaImage,
    path: &Path,
    model: &Model,
    face: Option<usize>,
) -> Result<Located, LocateError> {
    let points = model.shape_model().num_points();
    if points != ibug68::NUM_POINTS {
        return Err(LocateError::NotIbug68(points));
    }
    let found = Faces::find(photo)?;
    let chosen = face.unwrap_or(0);
    let (faces, mesh) = if found.detections.is_empty() {
        let boxes = detect::detect(photo);
        let b = chosen_face(&boxes, chosen, path)?;
        let region = facemesh::crop::Region {
            centre: Vec2::from(b.centre()),
            side: 1.5 * b.width.max(b.height),
            angle: 0.0,
        };
        (boxes, found.mesh_from(region)?)
    } else {
        let boxes: Vec<FaceBox> = found.detections.iter().map(face_box).collect();
        chosen_face(&boxes, chosen, path)?;
        let mesh = found.mesh(chosen)?.ok_or_else(|| LocateError::NoSuchFace {
            image: path.to_path_buf(),
            found: boxes.len(),
            chosen: chosen + 1,
        })?;
        (boxes, mesh)
    };
    let (found, fit_moved) = fitted(model, &mesh, path)?;
    let seen =
        MeshSeen { presence: mesh.presence, pose: mesh.pose(), fit_moved, region: mesh.region };
    Ok(Located {
        faces,
        chosen,
        found: usable(model, found, photo),
        finder: Finder::Mesh,
        mesh: Some(seen),
    })
}

/// A BlazeFace detection as a face box (the box around its roll).
fn face_box(d: &facemesh::blazeface::Detection) -> FaceBox {
    let [x, y, width, height] = d.bounds();
    FaceBox { x, y, width, height, score: f64::from(d.score) }
}

/// The shape model fitted to a mesh's 68 points, the turn free from the mesh's yaw; with the
/// mean distance the fit moved them, in face widths.
fn fitted(model: &Model, mesh: &Mesh, path: &Path) -> Result<(Found, f32), LocateError> {
    let points = mesh.ibug68();
    let weights = vec![1.0; points.num_points()];
    let fit = search::fit::fit_turned(
        model.shape_model(),
        &points,
        &weights,
        Turn::Free(mesh.pose().yaw),
    )
    .map_err(|source| LocateError::Fit { image: path.to_path_buf(), source })?;
    let width = (points.points[16] - points.points[0]).length().max(1.0);
    let moved =
        points.points.iter().zip(&fit.shape.points).map(|(a, b)| a.distance(*b)).sum::<f32>()
            / points.num_points() as f32
            / width;
    let found = Found {
        shape: fit.shape,
        params: fit.params,
        pose: fit.pose,
        yaw: fit.yaw,
        steps: 0,
        score: f32::NAN,
    };
    Ok((found, moved))
}

/// The ASM search from the frontal detector's box.
fn by_search(
    photo: &RgbaImage,
    path: &Path,
    model: &Model,
    face: Option<usize>,
) -> Result<Located, LocateError> {
    let search = check(model)?;
    let faces = detect::detect(photo);
    let chosen = face.unwrap_or(0);
    let b = chosen_face(&faces, chosen, path)?;
    let placed = search.placement.place(&mean_shape(model), &b);
    let found = starts(&placed, b.width)
        .par_iter()
        .map(|(start, turn)| search.search(model.shape_model(), photo, start, *turn))
        .try_reduce_with(|best, f| Ok(if f.score < best.score { f } else { best }))
        // `starts` is never empty; were it, the placed mean alone.
        .unwrap_or_else(|| search.search(model.shape_model(), photo, &placed, Turn::Held(0.0)))
        .map_err(|source| LocateError::Fit { image: path.to_path_buf(), source })?;
    Ok(Located {
        faces,
        chosen,
        found: usable(model, found, photo),
        finder: Finder::Asm,
        mesh: None,
    })
}

/// Where the search starts from a detector's box: the placed mean shape, and the same a tenth
/// larger and smaller, a twentieth of the box higher and lower, and rolled by ±0.15 rad, each
/// searched frontally (the turn held at 0); and the first three again with the turn fitted
/// ([`Turn::Free`]). The detector's box moves by that much between two nearly equal pictures of
/// a face, and it is upright while faces roll; from a start that far off the search can settle
/// on the wrong edges (the jaw on the neck's shadow). The search that fits the profiles best
/// ([`Found::score`]) wins: on a frontal face that is nearly always a frontal one, as before the
/// turn was fitted (every start fitting the turn moved the fixture photo's brows onto its lids,
/// 7.9 → 15.7 %), and on a face turned 15–35° a turned one.
fn starts(placed: &Shape, box_width: f32) -> Vec<(Shape, Turn)> {
    let centre = placed.points.iter().copied().sum::<Vec2>() / placed.points.len().max(1) as f32;
    let moved = |scale: f32, roll: f32, shift: f32| {
        let turn = Vec2::from_angle(roll);
        let offset = Vec2::new(0.0, shift * box_width);
        Shape::new(
            placed
                .points
                .iter()
                .map(|p| centre + turn.rotate(*p - centre) * scale + offset)
                .collect(),
        )
    };
    let frontal = [
        placed.clone(),
        moved(1.1, 0.0, 0.0),
        moved(0.9, 0.0, 0.0),
        moved(1.0, 0.0, -0.05),
        moved(1.0, 0.0, 0.05),
        moved(1.0, 0.15, 0.0),
        moved(1.0, -0.15, 0.0),
    ];
    let turning = frontal[..3].iter().map(|s| (s.clone(), Turn::Free(0.0)));
    let held = frontal.iter().map(|s| (s.clone(), Turn::Held(0.0)));
    held.chain(turning).collect()
}

/// `found`, inside the photo and with a face mesh: the box |b_k| ≤ 3√λ_k admits combinations
/// of extreme parameters that no face makes (an eye closed past shut, its lids crossing), which
/// synthesis refuses, so the parameters are drawn toward the mean, a tenth at a time, until
/// the mesh builds; points the shape model puts past the photo's edge (a jaw cut off by the
/// frame) are moved onto it.
fn usable(model: &Model, found: Found, photo: &RgbaImage) -> Found {
    let (w, h) = photo.dimensions();
    let inside = |shape: Shape| {
        let far = Vec2::new(w as f32 - 1.0, h as f32 - 1.0);
        shape.map(|p| p.clamp(Vec2::ZERO, far))
    };
    for tenth in (0..=10).rev() {
        let f = f64::from(tenth) / 10.0;
        let params: Vec<f64> = found.params.iter().map(|b| b * f).collect();
        let Ok(shape) = search::fit::shape_of(model.shape_model(), &params, &found.pose, found.yaw)
        else {
            break;
        };
        let shape = inside(shape);
        if FaceMesh::build(&shape, w, h).is_ok() {
            return Found { shape, params, ..found };
        }
    }
    Found { shape: inside(found.shape.clone()), ..found }
}

/// Finds the landmarks again from points a user gave (the landmark editor's "fit again"), by
/// `finder`: the face mesh in the crop those points set, or the search from them and the turn
/// they show. The model needs the search's profiles for the search only.
pub fn refit(
    photo: &RgbaImage,
    path: &Path,
    model: &Model,
    from: &Shape,
    finder: Finder,
) -> Result<Found, LocateError> {
    let found = match finder {
        Finder::Mesh => {
            // The model's points and the user's are the same scheme (the editor's are the
            // model's); either short of 68 has no eye corners to crop by.
            for points in [model.shape_model().num_points(), from.num_points()] {
                if points != ibug68::NUM_POINTS {
                    return Err(LocateError::NotIbug68(points));
                }
            }
            let mesh = Faces::unsought(photo)?.mesh_from(facemesh::region_of_ibug68(from))?;
            fitted(model, &mesh, path)?.0
        }
        Finder::Asm => {
            let yaw = HeadTurn::of(from).map_or(0.0, |t| t.yaw);
            check(model)?
                .search(model.shape_model(), photo, from, Turn::Free(yaw))
                .map_err(|source| LocateError::Fit { image: path.to_path_buf(), source })?
        }
    };
    Ok(usable(model, found, photo))
}

/// A dataset's faces that could not be used to learn the profiles.
#[derive(Debug, thiserror::Error)]
pub enum LearnError {
    /// The dataset is not of the 68-point scheme.
    #[error("profiles for finding landmarks need 68-point faces; {name} has {points} points")]
    NotIbug68 {
        /// The dataset's name.
        name: String,
        /// Its point count.
        points: usize,
    },
    /// An image could not be read.
    #[error("learning profiles: {0}")]
    Image(#[from] crate::io::ImageError),
    /// The shape model could not be trained.
    #[error(transparent)]
    Train(#[from] crate::model::ModelError),
    /// The detector found none of the training faces.
    #[error("the face detector found none of the neutral faces of {0}; no placement can be learnt")]
    NoBoxes(String),
    /// The profiles kept in the repository do not read (a build from a damaged checkout).
    #[error("the built-in profiles do not read: {0}")]
    Embedded(String),
}

/// `model` with the search's placement and profiles learnt from `dataset`'s faces (every
/// neutral and peak face; the placement from the detector's boxes on the neutral ones).
/// `progress(done, total)` is called after each face.
pub fn learn(
    dataset: &Dataset,
    model: Model,
    progress: &dyn Fn(usize, usize),
) -> Result<Model, LearnError> {
    let points = dataset.num_points();
    if points != ibug68::NUM_POINTS || model.shape_model().num_points() != points {
        return Err(LearnError::NotIbug68 { name: dataset.name.clone(), points });
    }
    let total = dataset.subjects.iter().map(|s| 1 + s.expressions.len()).sum();
    let mut learner = Learner::new(points);
    let mut boxes = Vec::new();
    let mut done = 0;
    for subject in &dataset.subjects {
        let neutral = subject.neutral.load_image()?;
        learner.add(&neutral, &subject.neutral.landmarks);
        let centre = subject.neutral.landmarks.centroid();
        let around = detect::detect(&neutral).into_iter().find(|b| {
            (b.x..b.x + b.width).contains(&centre.x) && (b.y..b.y + b.height).contains(&centre.y)
        });
        if let Some(b) = around {
            boxes.push((b, subject.neutral.landmarks.clone()));
        }
        done += 1;
        progress(done, total);
        for face in subject.expressions.values() {
            learner.add(&face.load_image()?, &face.landmarks);
            done += 1;
            progress(done, total);
        }
    }
    let placement = Placement::learn(&mean_shape(&model), &boxes)
        .ok_or_else(|| LearnError::NoBoxes(dataset.name.clone()))?;
    let search =
        learner.finish(placement).ok_or_else(|| LearnError::NoBoxes(dataset.name.clone()))?;
    Ok(model.with_search(search))
}

/// The built-in faces' profiles, learnt by [`learn_builtin`] and kept in the repository (the
/// test `the_embedded_profiles_are_the_built_in_faces_own` relearns them and compares;
/// `UPDATE_SNAPSHOTS=1` rewrites the file): learning them takes seconds on every run otherwise.
const BUILTIN_PROFILES: &str = include_str!("search/builtin_profiles.json");

/// The built-in faces' shape model.
fn builtin_shape_model() -> Result<Model, LearnError> {
    let dataset = Dataset::builtin();
    Ok(Model::train(&dataset.training_subjects(), &crate::model::TrainOptions::default())?)
}

/// The built-in faces' model with its profiles: what finds landmarks when no model file is
/// given. The profiles are the ones kept in the repository ([`learn_builtin`] made them).
pub fn builtin() -> Result<Model, LearnError> {
    Ok(builtin_shape_model()?.with_search(builtin_search()?))
}

/// The built-in faces' placement and profiles alone: they search with any 68-point shape
/// model (the profiles are per point; the placement puts that model's mean shape in a box).
pub fn builtin_search() -> Result<search::SearchModel, LearnError> {
    serde_json::from_str(BUILTIN_PROFILES).map_err(|e| LearnError::Embedded(e.to_string()))
}

/// The built-in faces' model with its profiles learnt from the rendered built-in faces (560
/// images: seconds); [`builtin`] has the same without the wait.
pub fn learn_builtin(progress: &dyn Fn(usize, usize)) -> Result<Model, LearnError> {
    learn(&Dataset::builtin(), builtin_shape_model()?, progress)
}
