//! The faces of the window by [`Slot`]: the viewer's names for them, mapped onto the faces of
//! [`WindowGpu`], which draws them with the export's own pipeline (see `render::window` for how
//! and why).

use crate::plan::{Mix, SynthesisPlan};
use crate::render::{self, FaceId, RenderError, WindowGpu};

/// Which face of the window: each has its own uniforms and texture, so faces drawn in the same
/// frame at different φ (or in different plans) never share one.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Slot {
    /// The main view.
    Main,
    /// The second method of the side-by-side comparison.
    Compare,
    /// One cell of the six-expression demo (0 … 5, in [`crate::expression::Expression::ALL`]
    /// order).
    Demo(usize),
}

impl Slot {
    /// The window's face for this slot.
    fn face(self) -> FaceId {
        match self {
            Slot::Main => FaceId(0),
            Slot::Compare => FaceId(1),
            Slot::Demo(i) => FaceId(2 + i as u32),
        }
    }
}

/// Uploads `plan` for `slot`, replacing what the slot drew. The only upload a face ever gets:
/// later frames change φ alone.
pub fn upload(gpu: &WindowGpu, slot: Slot, plan: &SynthesisPlan) -> Result<(), RenderError> {
    gpu.upload_face(slot.face(), plan)
}

/// The mix mode's face (not a plan slot: it draws the demo cells' plans together).
const MIX_FACE: FaceId = FaceId(100);

/// Uploads `mix` as the mix mode's face, replacing the one it drew.
pub fn upload_mix(gpu: &WindowGpu, mix: &Mix<'_>) -> Result<(), RenderError> {
    gpu.upload_face(MIX_FACE, mix)
}

/// Frees the mix mode's face.
pub fn release_mix(gpu: &WindowGpu) {
    gpu.release_face(MIX_FACE);
}

/// Shows the mix mode's face at `weights` (one per part) over `rect`.
pub fn paint_mix(painter: &egui::Painter, rect: egui::Rect, weights: &[f32]) {
    render::paint_face(painter, rect, MIX_FACE, weights);
}

/// Frees what `slot` drew (a comparison or demo that is switched off).
pub fn release(gpu: &WindowGpu, slot: Slot) {
    gpu.release_face(slot.face());
}

/// Shows `slot` at `phi` stretched over `face` (points), only the part inside `rect`: a face
/// zoomed in.
pub fn paint_face_zoomed(
    painter: &egui::Painter,
    rect: egui::Rect,
    face: egui::Rect,
    slot: Slot,
    phi: f32,
) {
    render::paint_face_zoomed(painter, rect, face, slot.face(), phi);
}

/// Shows `slot` at `phi` over `rect` (points) in `painter`.
pub fn paint_face(painter: &egui::Painter, rect: egui::Rect, slot: Slot, phi: f32) {
    render::paint_face(painter, rect, slot.face(), phi);
}
