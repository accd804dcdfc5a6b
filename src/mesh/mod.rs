//! The face mesh (docs/design.md "Texture"): a constrained Delaunay triangulation (spade) of the target's
//! landmarks, forehead anchors, a ring of fixed anchors around the face, and 8 border anchors (the
//! image corners and edge midpoints), with the feature contours (jaw, brows, eyes, lips) and the
//! ring as constraint edges, so that no triangle crosses a lip and no triangle reaches from the
//! face past the ring.
//!
//! One triangle list serves every shape of a plan. Vertex order: the `N` landmarks, then
//! [`NUM_FOREHEAD`] forehead anchors, then the ring, then [`NUM_BORDER`] border anchors. A
//! sample's anchors are the target's carried onto the sample's face by the similarity of their
//! eye frames ([`FaceMesh::vertices_for`]), so A and A' get anchors that follow their faces
//! whatever the two images' sizes and poses.
//!
//! The ring and the forehead anchors do not move with the expression, and the border anchors sit on
//! the image edges (or outside them, where a face at the edge puts its ring beyond the image), so
//! outside the ring every output pixel is the input pixel.

use glam::Vec2;
use spade::{ConstrainedDelaunayTriangulation, Point2, Triangulation as _};

use crate::landmarks::{Shape, ibug68};

pub mod raster;

/// Head motion between a sample's neutral and expression images below this fraction of the
/// inter-ocular distance (about 3 px on a 256-pixel canonical face) is taken as none
/// ([`FaceMesh::vertices_following`]).
pub const HEAD_MOTION_FLOOR: f32 = 0.05;
/// Head motion is followed only when the similarity moves the stable points this many times
/// further (root mean square) than they are left from where they went: a head that moved
/// carries them all alike, an expression moves some (the eye corners) against the others.
pub const HEAD_MOTION_EXPLAINED: f32 = 2.0;
/// Number of forehead anchors: two rows above points 17, 19, 21, 22, 24, 26.
pub const NUM_FOREHEAD: usize = FOREHEAD_ABOVE.len() * FOREHEAD_ROWS.len();
/// Brow points the forehead anchors stand above.
const FOREHEAD_ABOVE: [usize; 6] = [17, 19, 21, 22, 24, 26];
/// Heights of the two rows of forehead anchors above the brows, as fractions of the brow-to-chin
/// height. The lower row takes the stretch of raised brows in skin, so that the forehead above
/// it, and the hairline, do not move between A and A': a single row at the top would smear the
/// hairline of the sample and print a halo on the target's hair.
const FOREHEAD_ROWS: [f32; 2] = [0.3, FOREHEAD_HEIGHT];
/// How far the forehead reaches above the brows, as a fraction of the brow-to-chin height
/// (docs/design.md: "up to about 0.6 of the face's height above the brows").
pub const FOREHEAD_HEIGHT: f32 = 0.6;
/// Number of ring anchors before any are dropped at the image border (every 15°).
pub const RING_SIZE: usize = 24;
/// Ring margin as a fraction of the face's size (docs/design.md: "about a fifth of its size").
pub const RING_MARGIN: f32 = 0.2;
/// Number of border anchors.
pub const NUM_BORDER: usize = 8;
/// Inner-lip points closer than this (pixels) are pulled apart to it before meshing: a closed
/// mouth is often annotated with coincident upper and lower inner-lip points, which a
/// triangulation cannot keep apart, yet the mouth must be able to open.
pub const MIN_INNER_LIP_GAP: f32 = 0.5;
/// How far inside the opposite edge [`FaceMesh::unfold`] puts a vertex, pixels.
pub const UNFOLD_MARGIN: f32 = 0.25;
/// Smallest signed triangle area (pixels²) that counts as not degenerate.
pub const MIN_AREA: f32 = 1e-4;
/// How far (pixels) the border anchors stand outside the outermost ring or forehead anchor that
/// lies beyond the image.
const BORDER_MARGIN: f32 = 4.0;

/// A mesh problem.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MeshError {
    /// The mesh needs the named regions of the 68-point scheme.
    #[error(transparent)]
    NotIbug68(#[from] ibug68::NotIbug68),
    /// Two landmarks coincide (spade would merge them).
    #[error(
        "landmarks {first} and {second} coincide at ({x}, {y}); the mesh needs distinct points"
    )]
    Duplicate {
        /// The earlier index.
        first: usize,
        /// The later index.
        second: usize,
        /// Position x.
        x: f32,
        /// Position y.
        y: f32,
    },
    /// A coordinate is NaN or infinite.
    #[error("vertex {index} of the {shape} is not finite")]
    NonFinite {
        /// Which shape.
        shape: String,
        /// The vertex.
        index: usize,
    },
    /// A feature contour crosses another (for example the inner lips cross the outer lips).
    #[error("the {contour} contour crosses another feature contour between points {from} and {to}")]
    CrossingContour {
        /// Contour name.
        contour: &'static str,
        /// First point.
        from: usize,
        /// Second point.
        to: usize,
    },
    /// A triangle is degenerate or folded over in one of the shapes it is used with.
    #[error("triangle {triangle} (vertices {a}, {b}, {c}) {what} in the {shape}")]
    Fold {
        /// Which shape.
        shape: String,
        /// Triangle index.
        triangle: usize,
        /// Its vertices.
        a: u32,
        /// Its vertices.
        b: u32,
        /// Its vertices.
        c: u32,
        /// "folds over" or "is degenerate".
        what: &'static str,
    },
    /// The vertex count of a shape does not match the mesh.
    #[error("the {shape} has {got} vertices, the mesh has {expected}")]
    VertexCount {
        /// Which shape.
        shape: String,
        /// Its count.
        got: usize,
        /// The mesh's count.
        expected: usize,
    },
}

/// The triangulated face, built once per target and shared by every shape of a plan.
#[derive(Clone, Debug, PartialEq)]
pub struct FaceMesh {
    /// Number of landmarks (68).
    pub num_landmarks: usize,
    /// Vertex positions on the target's neutral face (its image pixels): landmarks (inner lips
    /// separated where needed), forehead, ring, border.
    pub vertices: Vec<Vec2>,
    /// Face-mask weight per vertex: 1 on landmarks and forehead, 0 on ring and border.
    pub mask: Vec<f32>,
    /// Triangles as vertex indices, each with positive signed area (x right, y down) on
    /// [`FaceMesh::vertices`].
    pub triangles: Vec<[u32; 3]>,
    /// The constraint edges (feature contours and the ring), each as `[low, high]` indices.
    pub constraints: Vec<[u32; 2]>,
}

/// A face's eye frame: origin at the midpoint of the eye centres, x along the eye line, unit
/// length the inter-ocular distance, y pointing down the face.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EyeFrame {
    origin: Vec2,
    x_axis: Vec2,
    scale: f32,
}

impl EyeFrame {
    /// The frame of a 68-point face.
    pub fn of(shape: &Shape) -> Result<EyeFrame, MeshError> {
        let (l, r) = ibug68::eye_centres(shape)?;
        let d = r - l;
        let scale = d.length();
        if !(scale.is_finite() && scale > 1e-3) {
            return Err(MeshError::Duplicate { first: 36, second: 42, x: l.x, y: l.y });
        }
        Ok(EyeFrame { origin: (l + r) * 0.5, x_axis: d / scale, scale })
    }

    fn y_axis(&self) -> Vec2 {
        Vec2::new(-self.x_axis.y, self.x_axis.x)
    }

    /// Frame coordinates of an image point.
    pub fn frame_from_image(&self, p: Vec2) -> Vec2 {
        let q = p - self.origin;
        Vec2::new(q.dot(self.x_axis), q.dot(self.y_axis())) / self.scale
    }

    /// Image point of frame coordinates.
    pub fn image_from_frame(&self, q: Vec2) -> Vec2 {
        self.origin + (self.x_axis * q.x + self.y_axis() * q.y) * self.scale
    }

    /// The inter-ocular distance in pixels.
    pub fn scale(&self) -> f32 {
        self.scale
    }
}

/// A face's eye frame stretched per axis to the face's own extent: across, the jaw's top points
/// (0 to 16) span 1; down, the eye line to the chin (8) spans 1. Two faces' anchors correspond in
/// these coordinates even when one is turned: a face turned 45° is about 0.7 as wide as frontal,
/// and so are its eyes, so a similarity by the inter-ocular distance would scale its height by
/// 1/0.7 too and set the sample's forehead anchors far up into the hair.
#[derive(Clone, Copy, Debug, PartialEq)]
struct FaceFrame {
    eyes: EyeFrame,
    /// The face's width and height in eye-frame units.
    extent: Vec2,
}

impl FaceFrame {
    fn of(shape: &Shape) -> Result<FaceFrame, MeshError> {
        let eyes = EyeFrame::of(shape)?;
        let at = |i: usize| eyes.frame_from_image(shape.points[i]);
        let extent = Vec2::new(at(16).x - at(0).x, at(8).y);
        // A face whose jaw or chin is annotated beyond sense keeps the eye frame's unit.
        let extent = Vec2::new(
            if extent.x.is_finite() && extent.x > 0.2 { extent.x } else { 1.0 },
            if extent.y.is_finite() && extent.y > 0.2 { extent.y } else { 1.0 },
        );
        Ok(FaceFrame { eyes, extent })
    }

    fn face_from_image(&self, p: Vec2) -> Vec2 {
        self.eyes.frame_from_image(p) / self.extent
    }

    fn image_from_face(&self, q: Vec2) -> Vec2 {
        self.eyes.image_from_frame(q * self.extent)
    }
}

/// Pulls coincident inner-lip pairs (61–67, 62–66, 63–65) apart to [`MIN_INNER_LIP_GAP`] along
/// the face's vertical; returns whether anything moved.
pub fn separate_inner_lips(points: &mut [Vec2], down: Vec2) -> bool {
    let mut moved = false;
    for (upper, lower) in [(61, 67), (62, 66), (63, 65)] {
        if points.len() <= upper.max(lower) {
            continue;
        }
        let gap = (points[lower] - points[upper]).dot(down);
        if gap < MIN_INNER_LIP_GAP {
            let mid = (points[upper] + points[lower]) * 0.5;
            let along = points[upper] - points[upper].dot(down) * down;
            let along_l = points[lower] - points[lower].dot(down) * down;
            let m = mid.dot(down);
            points[upper] = along + down * (m - MIN_INNER_LIP_GAP * 0.5);
            points[lower] = along_l + down * (m + MIN_INNER_LIP_GAP * 0.5);
            moved = true;
        }
    }
    moved
}

/// The 8 border anchors (corners and edge midpoints) of the box that holds a `width`×`height`
/// image (pixel-centre convention: it covers [−0.5, size − 0.5]) and every point of `beyond`
/// with `BORDER_MARGIN` to spare: the image's own edges when the face's anchors are all inside
/// it.
pub fn border_anchors(width: u32, height: u32, beyond: &[Vec2]) -> [Vec2; NUM_BORDER] {
    let (mut x0, mut y0, mut x1, mut y1) =
        (-0.5f32, -0.5f32, width as f32 - 0.5, height as f32 - 0.5);
    for p in beyond {
        x0 = x0.min(p.x - BORDER_MARGIN);
        y0 = y0.min(p.y - BORDER_MARGIN);
        x1 = x1.max(p.x + BORDER_MARGIN);
        y1 = y1.max(p.y + BORDER_MARGIN);
    }
    let (xm, ym) = ((x0 + x1) * 0.5, (y0 + y1) * 0.5);
    [
        Vec2::new(x0, y0),
        Vec2::new(xm, y0),
        Vec2::new(x1, y0),
        Vec2::new(x1, ym),
        Vec2::new(x1, y1),
        Vec2::new(xm, y1),
        Vec2::new(x0, y1),
        Vec2::new(x0, ym),
    ]
}

/// The landmarks of a face with inner lips separated, and its eye frame.
fn prepared(landmarks: &Shape) -> Result<(Vec<Vec2>, EyeFrame), MeshError> {
    ibug68::require(landmarks, "the face mesh")?;
    if let Some(i) = landmarks.first_non_finite() {
        return Err(MeshError::NonFinite { shape: "landmarks".into(), index: i });
    }
    let frame = EyeFrame::of(landmarks)?;
    let mut points = landmarks.points.clone();
    if separate_inner_lips(&mut points, frame.y_axis()) {
        log::info!(
            "inner-lip points closer than {MIN_INNER_LIP_GAP} px were pulled apart for the mesh"
        );
    }
    Ok((points, frame))
}

/// Forehead anchors and the full ring, in eye-frame coordinates, for a face.
fn anchor_template(points: &[Vec2], frame: &EyeFrame) -> Vec<Vec2> {
    let local: Vec<Vec2> = points.iter().map(|&p| frame.frame_from_image(p)).collect();
    let brow_y =
        ibug68::LEFT_BROW.chain(ibug68::RIGHT_BROW).map(|i| local[i].y).sum::<f32>() / 10.0;
    let height = (local[8].y - brow_y).max(0.5);
    let forehead: Vec<Vec2> = FOREHEAD_ROWS
        .iter()
        .flat_map(|&row| FOREHEAD_ABOVE.iter().map(move |&i| (row, i)))
        .map(|(row, i)| Vec2::new(local[i].x, local[i].y - row * height))
        .collect();
    let all = || local.iter().chain(&forehead);
    let (lo, hi) = all().fold((Vec2::splat(f32::MAX), Vec2::splat(f32::MIN)), |(lo, hi), &p| {
        (lo.min(p), hi.max(p))
    });
    let centre = (lo + hi) * 0.5;
    let face_size = {
        let (llo, lhi) =
            local.iter().fold((Vec2::splat(f32::MAX), Vec2::splat(f32::MIN)), |(a, b), &p| {
                (a.min(p), b.max(p))
            });
        (lhi - llo).max_element()
    };
    let margin = RING_MARGIN * face_size;
    let mut anchors = forehead.clone();
    for k in 0..RING_SIZE {
        let theta = std::f32::consts::TAU * k as f32 / RING_SIZE as f32;
        let u = Vec2::new(theta.cos(), theta.sin());
        let reach = all().map(|&p| (p - centre).dot(u)).fold(f32::MIN, f32::max);
        anchors.push(centre + u * (reach + margin));
    }
    anchors
}

impl FaceMesh {
    /// Builds the mesh of a target face: its 68 landmarks in a `width`×`height` image.
    pub fn build(landmarks: &Shape, width: u32, height: u32) -> Result<FaceMesh, MeshError> {
        let (points, frame) = prepared(landmarks)?;
        let n = points.len();
        // The anchors stand where the face puts them, inside the image or not: a ring pushed
        // into the image would cross the jaw of a face at its edge (a tight crop, a chin at the
        // bottom). Parts of triangles outside the image are not drawn, and the border anchors
        // move out to hold them all.
        let mut positions = points.clone();
        positions
            .extend(anchor_template(&points, &frame).iter().map(|&q| frame.image_from_frame(q)));
        let num_ring = positions.len() - n - NUM_FOREHEAD;
        let border = border_anchors(width, height, &positions[n..]);
        positions.extend(border);
        let mut mask = vec![1.0; n + NUM_FOREHEAD];
        mask.resize(positions.len(), 0.0);

        let mut cdt = ConstrainedDelaunayTriangulation::<Point2<f64>>::new();
        let mut handles = Vec::with_capacity(positions.len());
        for (i, p) in positions.iter().enumerate() {
            let h = cdt
                .insert(Point2::new(p.x as f64, p.y as f64))
                .map_err(|_| MeshError::NonFinite { shape: "target".into(), index: i })?;
            if h.index() != i {
                return Err(MeshError::Duplicate { first: h.index(), second: i, x: p.x, y: p.y });
            }
            handles.push(h);
        }
        let mut constraints = Vec::new();
        let mut constrain = |contour: &'static str, from: usize, to: usize| {
            let (a, b) = (handles[from], handles[to]);
            if cdt.can_add_constraint(a, b) {
                cdt.add_constraint(a, b);
                constraints.push([from.min(to) as u32, from.max(to) as u32]);
                Ok(())
            } else {
                Err(MeshError::CrossingContour { contour, from, to })
            }
        };
        for contour in ibug68::feature_contours() {
            let idx: Vec<usize> = contour.range.clone().collect();
            for w in idx.windows(2) {
                constrain(contour.name, w[0], w[1])?;
            }
            if contour.closed {
                constrain(contour.name, idx[idx.len() - 1], idx[0])?;
            }
        }
        let ring_start = n + NUM_FOREHEAD;
        if num_ring >= 3 {
            for k in 0..num_ring {
                constrain("ring", ring_start + k, ring_start + (k + 1) % num_ring)?;
            }
        }
        let triangles = cdt
            .inner_faces()
            .map(|f| {
                let [a, b, c] = f.vertices().map(|v| v.fix().index() as u32);
                if signed_area(&positions, [a, b, c]) < 0.0 { [a, c, b] } else { [a, b, c] }
            })
            .collect();
        let mesh = FaceMesh { num_landmarks: n, vertices: positions, mask, triangles, constraints };
        mesh.check(&mesh.vertices, "target face")?;
        Ok(mesh)
    }

    /// Number of vertices.
    pub fn num_vertices(&self) -> usize {
        self.vertices.len()
    }

    /// Vertex positions for another face of this mesh (a sample): its own landmarks (inner lips
    /// separated as for the target), and every anchor — forehead, ring and border — where the
    /// two faces' `FaceFrame`s put the target's anchor (the eye frames, stretched across to the
    /// jaw's width and down to the chin).
    ///
    /// So outside its landmarks the sample's mesh is the target's, turned, scaled and moved onto
    /// the sample's face: whatever the two images' sizes and the faces' poses (a small upright
    /// sample and a large tilted photo), the triangles between the face, the ring and the
    /// borders keep their orientation and cannot fold. Anchors may land outside the sample's
    /// image; its samplers clamp to the edge, and beyond the ring the ratio is not read (mask 0).
    pub fn vertices_for(&self, landmarks: &Shape) -> Result<Vec<Vec2>, MeshError> {
        let (mut points, _) = prepared(landmarks)?;
        if points.len() != self.num_landmarks {
            return Err(MeshError::VertexCount {
                shape: "face".into(),
                got: points.len(),
                expected: self.num_landmarks,
            });
        }
        let target = FaceFrame::of(&Shape::new(self.vertices[..self.num_landmarks].to_vec()))?;
        let sample = FaceFrame::of(landmarks)?;
        points.extend(
            self.vertices[self.num_landmarks..]
                .iter()
                .map(|&p| sample.image_from_face(target.face_from_image(p))),
        );
        Ok(points)
    }

    /// Vertex positions for an expression image of a face whose neutral vertices are `base`
    /// (from [`FaceMesh::vertices_for`] on `base_landmarks`): its own landmarks, and the neutral's
    /// anchors carried along by the similarity that aligns the points an expression barely moves
    /// ([`ibug68::STABLE`]: nose bridge and eye corners). So the anchors follow a head that moved
    /// between the two images, but not the expression itself — placing them from the
    /// expression's own eye centres (which move as eyes widen or narrow) would misregister hair
    /// and background between A and A' and show as a halo in the ratio.
    pub fn vertices_following(
        &self,
        base: &[Vec2],
        base_landmarks: &Shape,
        landmarks: &Shape,
    ) -> Result<Vec<Vec2>, MeshError> {
        let (mut points, _) = prepared(landmarks)?;
        ibug68::require(base_landmarks, "the face mesh")?;
        let stable = |s: &Shape| {
            let v: Vec<f64> = ibug68::STABLE
                .iter()
                .flat_map(|&i| [s.points[i].x as f64, s.points[i].y as f64])
                .collect();
            nalgebra::DVector::from_vec(v)
        };
        let t =
            crate::shape::procrustes::align_similarity(&stable(base_landmarks), &stable(landmarks))
                .map_err(|_| MeshError::NonFinite {
                    shape: "expression landmarks".into(),
                    index: 27,
                })?;
        let n = self.num_landmarks;
        if base.len() != self.vertices.len() {
            return Err(MeshError::VertexCount {
                shape: "neutral sample".into(),
                got: base.len(),
                expected: self.vertices.len(),
            });
        }
        let anchors = &base[n..];
        let moved: Vec<Vec2> = anchors
            .iter()
            .map(|p| {
                let [x, y] = t.apply_point([p.x as f64, p.y as f64]);
                Vec2::new(x as f32, y as f32)
            })
            .collect();
        // A motion this small is the expression nudging the "stable" points (a cheek push lifts
        // the eye corners), not the head: following it would misregister the sample's hairline
        // between A and A' and print a halo on the target. So is one the similarity explains no
        // better than it leaves unexplained (narrowed eyes read as a head that shrank).
        let floor = HEAD_MOTION_FLOOR * ibug68::inter_ocular(base_landmarks).unwrap_or(0.0);
        let largest = moved.iter().zip(anchors).map(|(m, a)| m.distance(*a)).fold(0.0, f32::max);
        let (motion, residual) = ibug68::STABLE.iter().fold((0.0f32, 0.0f32), |(m, r), &i| {
            let (p, q) = (base_landmarks.points[i], landmarks.points[i]);
            let [x, y] = t.apply_point([p.x as f64, p.y as f64]);
            let fitted = Vec2::new(x as f32, y as f32);
            (m + fitted.distance_squared(p), r + fitted.distance_squared(q))
        });
        let rigid = motion > HEAD_MOTION_EXPLAINED * HEAD_MOTION_EXPLAINED * residual;
        points.extend(if largest < floor || !rigid { anchors.to_vec() } else { moved });
        Ok(points)
    }

    /// Target positions with the landmarks replaced by `landmarks` and every anchor kept where it
    /// is on the target: the shape S(φ) of docs/design.md, whose ring does not move.
    pub fn with_landmarks(&self, landmarks: &[Vec2]) -> Vec<Vec2> {
        let mut v = self.vertices.clone();
        let n = self.num_landmarks.min(landmarks.len());
        v[..n].copy_from_slice(&landmarks[..n]);
        v
    }

    /// Checks that `positions` has one finite point per vertex.
    pub fn check_finite(&self, positions: &[Vec2], shape: &str) -> Result<(), MeshError> {
        if positions.len() != self.vertices.len() {
            return Err(MeshError::VertexCount {
                shape: shape.into(),
                got: positions.len(),
                expected: self.vertices.len(),
            });
        }
        if let Some(index) = positions.iter().position(|p| !p.is_finite()) {
            return Err(MeshError::NonFinite { shape: shape.into(), index });
        }
        Ok(())
    }

    /// Checks that no triangle is degenerate or folded over in `positions` (and
    /// [`FaceMesh::check_finite`]).
    pub fn check(&self, positions: &[Vec2], shape: &str) -> Result<(), MeshError> {
        self.check_finite(positions, shape)?;
        for (t, &tri) in self.triangles.iter().enumerate() {
            let area = signed_area(positions, tri);
            if area < MIN_AREA {
                let what = if area < 0.0 { "folds over" } else { "is degenerate" };
                return Err(MeshError::Fold {
                    shape: shape.into(),
                    triangle: t,
                    a: tri[0],
                    b: tri[1],
                    c: tri[2],
                    what,
                });
            }
        }
        Ok(())
    }

    /// The share of the face's area (its landmark triangles in `over`) covered by triangles that
    /// fold over or degenerate in `positions`, measured in `over`: 0 when `positions` keeps
    /// every triangle's orientation.
    pub fn folded_share(&self, positions: &[Vec2], over: &[Vec2]) -> f32 {
        let n = self.num_landmarks as u32;
        let (mut folded, mut face) = (0.0f32, 0.0f32);
        for &tri in &self.triangles {
            let area = signed_area(over, tri).abs();
            if tri.iter().all(|&i| i < n) {
                face += area;
            }
            if signed_area(positions, tri) < MIN_AREA {
                folded += area;
            }
        }
        if face > 0.0 { folded / face } else { 0.0 }
    }

    /// Repairs triangles that fold or degenerate in any of `shapes` by flipping their
    /// non-constraint edges, where the flipped pair is positive in the target and in every shape.
    /// Returns the number of flips; folds it could not repair remain (see [`FaceMesh::check`]).
    pub fn repair_folds(&mut self, shapes: &[&[Vec2]]) -> usize {
        let constraints: std::collections::HashSet<[u32; 2]> =
            self.constraints.iter().copied().collect();
        let good = |tri: [u32; 3], mesh: &FaceMesh| {
            signed_area(&mesh.vertices, tri) >= MIN_AREA
                && shapes.iter().all(|s| signed_area(s, tri) >= MIN_AREA)
        };
        let mut flips = 0;
        // Each pass flips what it can; the bound only guards against flips that undo each other.
        for _ in 0..8 {
            let mut flipped_any = false;
            for t in 0..self.triangles.len() {
                let tri = self.triangles[t];
                if good(tri, self) {
                    continue;
                }
                for k in 0..3 {
                    let (a, b, c) = (tri[k], tri[(k + 1) % 3], tri[(k + 2) % 3]);
                    if constraints.contains(&[a.min(b), a.max(b)]) {
                        continue;
                    }
                    // The neighbour across edge a-b holds it as b → a.
                    let Some((t2, d)) = self.triangles.iter().enumerate().find_map(|(i, o)| {
                        (0..3)
                            .find(|&j| o[j] == b && o[(j + 1) % 3] == a)
                            .map(|j| (i, o[(j + 2) % 3]))
                    }) else {
                        continue;
                    };
                    let (n1, n2) = ([a, d, c], [d, b, c]);
                    if good(n1, self) && good(n2, self) {
                        self.triangles[t] = n1;
                        self.triangles[t2] = n2;
                        flips += 1;
                        flipped_any = true;
                        break;
                    }
                }
            }
            if !flipped_any {
                break;
            }
        }
        flips
    }

    /// Repairs the folds of a sample's vertex positions that edge flips could not (typically a
    /// landmark annotated across a contour, such as an inner-lip corner outside the outer lip):
    /// the vertex of a folded triangle nearest its opposite edge is moved back across that edge
    /// to [`UNFOLD_MARGIN`] pixels inside it. Returns the number of moves; any fold left after a
    /// few passes stays for [`FaceMesh::check`] to report. Only the correspondence of that
    /// sample changes (where a texture is read), never an output position.
    pub fn unfold(&self, positions: &mut [Vec2]) -> usize {
        let mut moves = 0;
        for _ in 0..8 {
            let mut moved = false;
            for &tri in &self.triangles {
                if signed_area(positions, tri) >= MIN_AREA {
                    continue;
                }
                // The vertex with the smallest signed height over its opposite edge.
                let (k, height) = (0..3)
                    .map(|k| {
                        let (p, a, b) = (
                            positions[tri[k] as usize],
                            positions[tri[(k + 1) % 3] as usize],
                            positions[tri[(k + 2) % 3] as usize],
                        );
                        let len = a.distance(b).max(1e-6);
                        (k, (b - a).perp_dot(p - a) / len)
                    })
                    .fold((0, f32::MAX), |best, c| if c.1.abs() < best.1.abs() { c } else { best });
                let (i, a, b) = (
                    tri[k] as usize,
                    positions[tri[(k + 1) % 3] as usize],
                    positions[tri[(k + 2) % 3] as usize],
                );
                let edge = b - a;
                if edge.length() < 1e-6 {
                    continue;
                }
                // Inward normal of edge a→b for a positive triangle (a, b, p): perp_dot(b − a, p − a) > 0.
                let normal = Vec2::new(-edge.y, edge.x) / edge.length();
                positions[i] += normal * (UNFOLD_MARGIN - height);
                moves += 1;
                moved = true;
            }
            if !moved {
                break;
            }
        }
        moves
    }

    /// The largest t in [0, 1] such that the lerp `p0 + t·(p1 − p0)` keeps every triangle
    /// unfolded (area ≥ [`MIN_AREA`]). Signed area is quadratic in t, so this is exact up to the
    /// root finding. 1 when the whole segment is fold-free.
    pub fn fold_free_extent(&self, p0: &[Vec2], p1: &[Vec2]) -> f32 {
        let mut extent = 1.0f32;
        for &tri in &self.triangles {
            let [a, b, c] = tri.map(|i| i as usize);
            let (e1, e2) = (p0[b] - p0[a], p0[c] - p0[a]);
            let (d1, d2) = ((p1[b] - p1[a]) - e1, (p1[c] - p1[a]) - e2);
            // area(t) = alpha + beta t + gamma t², times 2.
            let alpha = e1.perp_dot(e2) as f64;
            let beta = (e1.perp_dot(d2) + d1.perp_dot(e2)) as f64;
            let gamma = d1.perp_dot(d2) as f64;
            let floor = 2.0 * MIN_AREA as f64;
            // Smallest t in (0, 1] where the doubled area reaches the floor.
            let (qa, qb, qc) = (gamma, beta, alpha - floor);
            let mut roots = Vec::with_capacity(2);
            if qa.abs() < 1e-12 {
                if qb.abs() > 1e-12 {
                    roots.push(-qc / qb);
                }
            } else {
                let disc = qb * qb - 4.0 * qa * qc;
                if disc >= 0.0 {
                    let s = disc.sqrt();
                    roots.push((-qb - s) / (2.0 * qa));
                    roots.push((-qb + s) / (2.0 * qa));
                }
            }
            for t in roots {
                if t > 0.0 && t < extent as f64 {
                    extent = t as f32;
                }
            }
        }
        extent
    }
}

/// Signed area of a triangle (positive when a→b→c turns clockwise on screen, i.e.
/// counter-clockwise in x-right, y-down coordinates read as a right-handed plane).
pub fn signed_area(positions: &[Vec2], [a, b, c]: [u32; 3]) -> f32 {
    let (a, b, c) = (positions[a as usize], positions[b as usize], positions[c as usize]);
    0.5 * (b - a).perp_dot(c - a)
}
