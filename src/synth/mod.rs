//! The synthetic face generator (stub until the generator lands).
#![allow(missing_docs, unused_variables)]
use crate::expression::Expression;
use crate::landmarks::Shape;
use glam::Vec2;
pub const CANONICAL_SIZE: u32 = 256;
pub const CANONICAL_LEFT_EYE: Vec2 = Vec2::new(96.0, 112.0);
pub const CANONICAL_RIGHT_EYE: Vec2 = Vec2::new(160.0, 112.0);
pub const BUILTIN_SEED: u64 = 2009;
pub const BUILTIN_SUBJECTS: usize = 80;
#[derive(Clone, Debug)]
pub struct Subject {
    id: String,
}
pub struct Mark {
    pub centre: Vec2,
    pub radius: f32,
}
pub struct Pose {
    pub rotation: f32,
    pub scale: f32,
    pub offset: Vec2,
    pub canvas: (u32, u32),
}
pub fn subject(seed: u64, index: usize) -> Subject {
    Subject { id: format!("s{index:03}") }
}
impl Subject {
    pub fn id(&self) -> &str {
        &self.id
    }
    pub fn landmarks(&self, expression: Option<(Expression, f32)>) -> Shape {
        Shape::new(vec![Vec2::splat(100.0); 68])
    }
    pub fn landmarks_at(&self, expression: Option<(Expression, f32)>, size: u32) -> Shape {
        self.landmarks(expression)
    }
    pub fn render(&self, expression: Option<(Expression, f32)>, size: u32) -> image::RgbaImage {
        image::RgbaImage::new(size, size)
    }
    pub fn marks(&self, expression: Option<(Expression, f32)>) -> Vec<Mark> {
        vec![]
    }
    pub fn render_posed(
        &self,
        expression: Option<(Expression, f32)>,
        pose: &Pose,
    ) -> (image::RgbaImage, Shape) {
        (image::RgbaImage::new(pose.canvas.0, pose.canvas.1), self.landmarks(expression))
    }
}
