//! What a plan is built from: [`PlanKey`], and the [`TargetKey`] and [`SampleKey`] it is made
//! of.
//!
//! A leaf module: the window's state ([`super::state`]), its plan slots ([`super::slots`]) and
//! the workers that build plans ([`super::plans`]) all speak in these keys, and none of them
//! needs the others to do so.

use crate::expression::Expression;
use crate::plan::Method;

/// The face a plan is built for.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub enum TargetKey {
    /// The built-in face outside the training set (`facefuse export`'s default).
    NewFace,
    /// A dataset subject (never its own sample).
    Subject(String),
    /// The n-th face opened from files.
    File(usize),
    /// The landmark editor's face after its n-th change (only the latest is kept).
    Edited(u64),
}

/// Where the ratio image comes from, as a plan's key holds it (hashable: a subject by id); the
/// planner's [`crate::plan::planner::SampleChoice`] is what it becomes.
#[derive(Clone, Debug, Default, PartialEq, Eq, Hash)]
pub enum SampleKey {
    /// The method's own choice: the shape-nearest subject (paper eq. 5), or eri's fixed one.
    #[default]
    Auto,
    /// This dataset subject's neutral and expression images.
    Subject(String),
}

/// What a plan is built from; a plan is rebuilt exactly when its key changes.
///
/// φ is not part of it: moving φ changes a face's uniform, never its plan.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct PlanKey {
    /// The face.
    pub target: TargetKey,
    /// The expression.
    pub expression: Expression,
    /// The method.
    pub method: Method,
    /// The sample.
    pub sample: SampleKey,
}
