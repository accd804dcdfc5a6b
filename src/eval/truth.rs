//! Ground truth of a held-out subject, and the pixels the measures read in it.
//!
//! A truth at (e, φ) comes from the dataset's images where it has them (φ = 1, and the
//! intermediate intensities a dataset stores) and from the generator for synthetic subjects. Its
//! face region is the subject's neutral face mesh moved onto the true geometry. The texture and
//! identity measures read only the SSIM box of that region and the surroundings of the marks
//! ([`measured_pixels`]), so a frame that no figure shows, and that the diversity measure does
//! not warp, is generated or rendered only there.

use glam::Vec2;
use image::RgbaImage;

use super::{EvalError, FULL_WEIGHT, Faces, PHIS, marks, metrics};
use crate::dataset::{Face, ImageSource, Subject};
use crate::expression::Expression;
use crate::generator::Mark;
use crate::landmarks::Shape;
use crate::mesh::FaceMesh;
use crate::plan::{self, SynthesisPlan};

/// Ground truth at one φ.
pub(super) struct Truth {
    /// The intensity.
    pub(super) phi: f32,
    /// The image (where it was generated clipped, transparent black outside what the measures
    /// read).
    pub(super) image: RgbaImage,
    /// The true landmarks.
    pub(super) landmarks: Shape,
    /// The face region of the true geometry ([`face_region`]).
    pub(super) region: Vec<bool>,
    /// The subject's marks: neutral, and at (e, φ).
    pub(super) marks: Option<(Vec<Mark>, Vec<Mark>)>,
    /// The image's side of SSIM in the region, shared by every method's output.
    pub(super) ssim: metrics::SsimReference,
    /// The box that SSIM reads ([`metrics::ssim_box`]).
    ssim_box: Clip,
}

impl Truth {
    /// `plan` at φ rendered where the measures of this truth read it, with the marks carried by
    /// `measured_by` (the plan whose warp [`marks::identity`] follows); the rest of the frame is
    /// B.
    pub(super) fn render_measured(
        &self,
        plan: &SynthesisPlan,
        phi: f32,
        measured_by: &SynthesisPlan,
        size: u32,
    ) -> Result<RgbaImage, crate::render::RenderError> {
        let c = measured_pixels(
            self.ssim_box,
            self.marks.as_ref(),
            Some(measured_by),
            phi,
            size,
            plan.size(),
        );
        crate::render::cpu::render_direct_within(plan, phi, c.x0..c.x1, c.y0..c.y1)
    }
}

/// The ground truth of one subject, made as the measures ask for it.
pub(super) struct SubjectTruth<'a> {
    subject: &'a Subject,
    faces: &'a Faces,
    /// The mesh of the neutral face region, built at the first truth (the region of every truth
    /// moves it); a subject with no truth at all never needs it.
    neutral_mesh: Option<FaceMesh>,
}

impl<'a> SubjectTruth<'a> {
    /// The truth of `subject`, whose images are `faces`.
    pub(super) fn new(subject: &'a Subject, faces: &'a Faces) -> SubjectTruth<'a> {
        SubjectTruth { subject, faces, neutral_mesh: None }
    }

    /// The true landmarks at (e, φ) for the shape measure: the generator's at `size` pixels for
    /// a synthetic subject, else those of the dataset's image.
    pub(super) fn landmarks(&self, e: Expression, phi: f32, size: u32) -> Option<Shape> {
        match &self.subject.synthetic {
            Some(p) => Some(p.landmarks_at(Some((e, phi)), size)),
            None => ground_truth(self.subject, self.faces, e, phi).map(|t| t.1),
        }
    }

    /// The truths of expression `e` at every φ of [`PHIS`] that has one, in that order. Those at
    /// a φ where `whole(φ)` are made whole; a generated truth elsewhere only where the measures
    /// read it. A φ without ground truth adds a note to `notes`.
    pub(super) fn at_phis(
        &mut self,
        e: Expression,
        whole: &dyn Fn(f32) -> bool,
        notes: &mut Vec<String>,
    ) -> Result<Vec<Truth>, EvalError> {
        let (w, h) = self.faces.neutral.dimensions();
        let mut truths = Vec::new();
        for &phi in &PHIS {
            let Some((source, landmarks)) = ground_truth(self.subject, self.faces, e, phi) else {
                notes.push(format!(
                    "no ground-truth image at φ = {phi} for some subjects (not synthetic, not in the dataset): texture not measured there"
                ));
                continue;
            };
            if self.neutral_mesh.is_none() {
                let mesh = FaceMesh::build(&self.subject.neutral.landmarks, w, h).map_err(|e| {
                    EvalError::Subject { subject: self.subject.id.clone(), problem: e.to_string() }
                })?;
                self.neutral_mesh = Some(mesh);
            }
            let Some(mesh) = &self.neutral_mesh else { continue };
            let region = face_region(mesh, &self.subject.neutral.landmarks, &landmarks, w, h);
            let marks =
                self.subject.synthetic.as_ref().map(|p| (p.marks(None), p.marks(Some((e, phi)))));
            let ssim_box = match metrics::ssim_box(&region, w, h) {
                Some((x0, y0, cw, ch)) => Clip { x0, y0, x1: x0 + cw, y1: y0 + ch },
                None => Clip { x0: 0, y0: 0, x1: 0, y1: 0 },
            };
            let within = (!whole(phi))
                .then(|| measured_pixels(ssim_box, marks.as_ref(), None, phi, w, (w, h)));
            let image = source.image(within)?;
            let ssim = metrics::SsimReference::new(&image, Some(&region));
            truths.push(Truth { phi, image, landmarks, region, marks, ssim, ssim_box });
        }
        Ok(truths)
    }
}

/// Where a ground-truth image comes from.
enum TruthImage<'a> {
    /// Loaded already (a peak expression of the dataset).
    Loaded(&'a RgbaImage),
    /// A file of the dataset (an intermediate intensity).
    File(&'a Face),
    /// The generator, at (e, φ), `size` pixels.
    Generator { person: &'a crate::generator::Subject, at: (Expression, f32), size: u32 },
}

impl TruthImage<'_> {
    /// The image; the generator renders only `within` where it is given (the rest of the image
    /// transparent black).
    fn image(&self, within: Option<Clip>) -> Result<RgbaImage, EvalError> {
        Ok(match self {
            TruthImage::Loaded(img) => (*img).clone(),
            TruthImage::File(face) => face.load_image()?,
            TruthImage::Generator { person, at, size } => match within {
                Some(c) => person.render_within(Some(*at), *size, c.x0..c.x1, c.y0..c.y1),
                None => person.render(Some(*at), *size),
            },
        })
    }
}

/// Ground truth of a subject at (e, φ): its landmarks, and where its image comes from.
fn ground_truth<'a>(
    subject: &'a Subject,
    faces: &'a Faces,
    e: Expression,
    phi: f32,
) -> Option<(TruthImage<'a>, Shape)> {
    if phi >= 1.0
        && let (Some(img), Some(face)) = (faces.peaks.get(&e), subject.expressions.get(&e))
    {
        return Some((TruthImage::Loaded(img), face.landmarks.clone()));
    }
    if let Some(list) = subject.intensities.get(&e)
        && let Some((_, face)) = list.iter().find(|(p, _)| (p - phi).abs() < 1e-3)
    {
        return Some((TruthImage::File(face), face.landmarks.clone()));
    }
    if let Some(person) = &subject.synthetic {
        let size = match &subject.neutral.image {
            ImageSource::Synthetic { size, .. } => *size,
            ImageSource::File { .. } => faces.neutral.width(),
        };
        let landmarks = person.landmarks_at(Some((e, phi)), size);
        return Some((TruthImage::Generator { person, at: (e, phi), size }, landmarks));
    }
    None
}

/// A box of pixels: columns `x0..x1`, rows `y0..y1`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Clip {
    x0: u32,
    y0: u32,
    x1: u32,
    y1: u32,
}

impl Clip {
    /// The pixels within `reach` of `centre`'s nearest pixel, in a w×h image.
    fn around(centre: Vec2, reach: f32, w: u32, h: u32) -> Clip {
        let r = reach.ceil() as i64;
        let (cx, cy) = (centre.x.round() as i64, centre.y.round() as i64);
        let clamp = |v: i64, max: u32| v.clamp(0, max as i64) as u32;
        Clip {
            x0: clamp(cx - r, w),
            y0: clamp(cy - r, h),
            x1: clamp(cx + r + 1, w),
            y1: clamp(cy + r + 1, h),
        }
    }

    /// The smallest box holding both.
    fn union(self, o: Clip) -> Clip {
        if self.x0 >= self.x1 || self.y0 >= self.y1 {
            return o;
        }
        if o.x0 >= o.x1 || o.y0 >= o.y1 {
            return self;
        }
        Clip {
            x0: self.x0.min(o.x0),
            y0: self.y0.min(o.y0),
            x1: self.x1.max(o.x1),
            y1: self.y1.max(o.y1),
        }
    }
}

/// The pixels the texture measures read in an output or its truth: the SSIM box of the face
/// region (which holds the region, all that PSNR reads) and the surroundings of every mark — at
/// its true position in the truth (`plan` `None`), carried by `plan` to φ in an output.
fn measured_pixels(
    ssim_box: Clip,
    marks: Option<&(Vec<Mark>, Vec<Mark>)>,
    plan: Option<&SynthesisPlan>,
    phi: f32,
    size: u32,
    (w, h): (u32, u32),
) -> Clip {
    let mut clip = ssim_box;
    if let Some((neutral, moved)) = marks {
        for (m0, m1) in neutral.iter().zip(moved) {
            let (centre, radius) = match plan {
                None => metrics::mark_in_image(m1, size),
                Some(plan) => {
                    let (c0, r0) = metrics::mark_in_image(m0, size);
                    let Some(at) = marks::carry(plan, c0, phi) else { continue };
                    (at, r0)
                }
            };
            clip = clip.union(Clip::around(centre, marks::reach(radius), w, h));
        }
    }
    clip
}

/// The face region of a subject's true geometry `truth`: its neutral `mesh` (of `neutral`, in a
/// w×h image) moved.
fn face_region(mesh: &FaceMesh, neutral: &Shape, truth: &Shape, w: u32, h: u32) -> Vec<bool> {
    let moved: Vec<Vec2> = mesh.vertices[..mesh.num_landmarks]
        .iter()
        .zip(truth.points.iter().zip(&neutral.points))
        .map(|(&v, (&p, &t))| v + (p - t))
        .collect();
    let pos = mesh.with_landmarks(&moved);
    let mut region = vec![false; (w * h) as usize];
    crate::mesh::raster::rasterize(&mesh.triangles, &pos, w, h, |i, t, l| {
        let [a, b, c] = mesh.triangles[t].map(|v| mesh.mask[v as usize]);
        region[i] =
            plan::mask_weight(a * l[0] + b * l[1] + c * l[2], plan::DEFAULT_FEATHER) >= FULL_WEIGHT;
    });
    region
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_empty_box_gives_way_in_a_union_and_a_mark_box_stays_in_the_image() {
        let empty = Clip { x0: 0, y0: 0, x1: 0, y1: 0 };
        let a = Clip { x0: 10, y0: 20, x1: 30, y1: 40 };
        assert_eq!(empty.union(a), a);
        assert_eq!(a.union(empty), a);
        // Centre pixel (2, 51), reach ⌈3.5⌉ = 4: columns −2..7 clamped to 0..7, rows 47..56.
        let b = Clip::around(Vec2::new(2.4, 50.6), 3.5, 64, 64);
        assert_eq!(b, Clip { x0: 0, y0: 47, x1: 7, y1: 56 });
        assert_eq!(a.union(b), Clip { x0: 0, y0: 20, x1: 30, y1: 56 });
    }
}
