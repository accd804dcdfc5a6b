//! Landmarks from a learned face mesh: MediaPipe's BlazeFace finds the faces ([`blazeface`]),
//! its Face Mesh places 468 points in 3-D on a crop of each ([`net`], [`crop`]), again on the
//! crop each mesh sets until it holds (as MediaPipe tracks a face), and the 68 iBUG points are
//! read off the mesh ([`ibug`]) with the head's pose ([`pose`]). Both networks were trained by
//! Google on real photos (Apache-2.0); they run here in pure Rust with `tract`, embedded in the
//! binary: nothing is downloaded, nothing installed.
//!
//! [`crate::locate`] fits the shape model to the points, so that a found face is one the
//! model can express.

pub mod blazeface;
pub mod crop;
pub mod ibug;
pub mod net;
pub mod pose;

use glam::{Vec2, Vec3};
use image::RgbaImage;

use crate::landmarks::Shape;
use blazeface::Detection;
use crop::{Pyramid, Region};
pub use net::NetError;
use net::{MESH_POINTS, MESH_SIDE, Networks};
use pose::HeadPose;

/// The crop around a face, in the face's sizes: MediaPipe's 1.5 times the detector's box, or
/// the mesh's own extent.
const CROP_SCALE: f32 = 1.5;
/// A crop holds when the next one moves and grows by less than this share of its side.
const SETTLED: f32 = 0.05;
/// Meshes of one face at most.
const MAX_PASSES: usize = 5;
/// The mesh's vertices whose line sets a crop's roll: the outer eye corners.
const EYE_CORNERS: [usize; 2] = [33, 263];

/// The outer eye corners of the 68 iBUG points.
const IBUG_EYE_CORNERS: [usize; 2] = [36, 45];
/// The forehead above the brows, in heights of the 68 iBUG points' extent (brows to chin); the
/// mesh's own extent reaches up to the hairline.
const FOREHEAD: f32 = 0.2;

/// A face's mesh in a photo.
#[derive(Clone, Debug, PartialEq)]
pub struct Mesh {
    /// The 468 points: x and y in the photo's pixels, z in the same pixels (smaller towards
    /// the camera).
    pub points: Vec<Vec3>,
    /// How sure the network is that a face is in its crop, 0–1.
    pub presence: f32,
    /// The crop it was found in.
    pub region: Region,
}

impl Mesh {
    /// Its 68 iBUG points ([`ibug::ibug68`]).
    pub fn ibug68(&self) -> Shape {
        ibug::ibug68(&self.points)
    }

    /// The head's pose.
    pub fn pose(&self) -> HeadPose {
        HeadPose::of(&self.points)
    }
}

/// The crop the mesh is run on for a detector's face: 1.5 times the box's longer side, rolled
/// as the eyes are.
pub fn region_of_detection(d: &Detection) -> Region {
    Region { centre: d.centre, side: CROP_SCALE * d.size.max_element(), angle: d.roll() }
}

/// The crop for a face whose mesh is known: rolled as its eye corners, around its points'
/// extent in that roll, 1.5 times their longer side.
pub fn region_of_mesh(points: &[Vec3]) -> Region {
    let [a, b] = EYE_CORNERS.map(|i| points[i].truncate());
    let angle = (b - a).y.atan2((b - a).x);
    let back = Vec2::from_angle(-angle);
    let (mut lo, mut hi) = (Vec2::splat(f32::MAX), Vec2::splat(f32::MIN));
    for p in points {
        let q = back.rotate(p.truncate());
        lo = lo.min(q);
        hi = hi.max(q);
    }
    let centre = Vec2::from_angle(angle).rotate((lo + hi) / 2.0);
    Region { centre, side: CROP_SCALE * (hi - lo).max_element(), angle }
}

/// The crop for a face known by its 68 iBUG points (a user's, in the landmark editor): rolled
/// as its outer eye corners, about their extent in that roll raised by a fifth of its height
/// for the forehead the 68 points leave out, 1.5 times the longer side of that.
pub fn region_of_ibug68(shape: &Shape) -> Region {
    let [a, b] = IBUG_EYE_CORNERS.map(|i| shape.points[i]);
    let angle = (b - a).y.atan2((b - a).x);
    let back = Vec2::from_angle(-angle);
    let (mut lo, mut hi) = (Vec2::splat(f32::MAX), Vec2::splat(f32::MIN));
    for p in &shape.points {
        let q = back.rotate(*p);
        lo = lo.min(q);
        hi = hi.max(q);
    }
    lo.y -= FOREHEAD * (hi.y - lo.y);
    let centre = Vec2::from_angle(angle).rotate((lo + hi) / 2.0);
    Region { centre, side: CROP_SCALE * (hi - lo).max_element(), angle }
}

/// The mesh the network places in `region` of the photo.
pub fn mesh_in(nets: &Networks, photo: &Pyramid, region: Region) -> Result<Mesh, NetError> {
    let rgb = photo.sample(&region, MESH_SIDE, None);
    let (raw, flag) = nets.mesh(&rgb)?;
    let scale = region.scale(MESH_SIDE);
    let points = (0..MESH_POINTS)
        .map(|i| {
            let [x, y, z] = [raw[3 * i], raw[3 * i + 1], raw[3 * i + 2]];
            region.to_photo(x, y, MESH_SIDE).extend(z * scale)
        })
        .collect();
    Ok(Mesh { points, presence: 1.0 / (1.0 + (-flag).exp()), region })
}

/// The faces of a photo and a way to mesh each.
pub struct Faces {
    /// The faces found, largest first.
    pub detections: Vec<Detection>,
    pyramid: Pyramid,
    nets: &'static Networks,
}

impl Faces {
    /// Finds the faces of `photo` (none: an empty list).
    pub fn find(photo: &RgbaImage) -> Result<Faces, NetError> {
        let mut faces = Faces::unsought(photo)?;
        faces.detections = blazeface::find(faces.nets, &faces.pyramid)?;
        Ok(faces)
    }

    /// `photo` ready to mesh about regions known otherwise ([`Faces::mesh_from`]), its faces
    /// not sought.
    pub fn unsought(photo: &RgbaImage) -> Result<Faces, NetError> {
        Ok(Faces { detections: Vec::new(), pyramid: Pyramid::new(photo), nets: Networks::get()? })
    }

    /// The mesh of face `i` (of [`Faces::detections`]): from the detector's crop, then again
    /// from the crop that mesh sets. `None` past the faces found.
    pub fn mesh(&self, i: usize) -> Result<Option<Mesh>, NetError> {
        let Some(d) = self.detections.get(i) else { return Ok(None) };
        self.mesh_from(region_of_detection(d)).map(Some)
    }

    /// The mesh of the face about `region` (another detector's box, or points a user gave):
    /// meshed there, then again from the crop each mesh sets, until a mesh's own crop is the
    /// one it was found in (moved and grown by less than [`SETTLED`] of its side: twice for a
    /// detector's box on the face, more where the box was loose), [`MAX_PASSES`] at most. The
    /// mesh returned was always found in a crop a mesh set, as MediaPipe tracks a face.
    pub fn mesh_from(&self, region: Region) -> Result<Mesh, NetError> {
        let mut mesh = mesh_in(self.nets, &self.pyramid, region)?;
        let mut next = region_of_mesh(&mesh.points);
        for _ in 1..MAX_PASSES {
            mesh = mesh_in(self.nets, &self.pyramid, next)?;
            let was = next;
            next = region_of_mesh(&mesh.points);
            let moved = was.centre.distance(next.centre).max((was.side - next.side).abs());
            if moved < SETTLED * next.side.max(1.0) {
                break;
            }
        }
        Ok(mesh)
    }
}
