//! facefuse: facial expression sequence synthesis from one neutral face, after Xiong, Zheng, You
//! and Liu, "Facial expression sequence synthesis based on shape and texture fusion model".
//!
//! Shape comes from an Active Shape Model ([`shape`], [`expression`]); texture from Expression
//! Ratio Images ([`texture`]); the training sample nearest in shape ties the two together. The
//! conventions (pixels, colour, landmark files) are those of docs/design.md and are stated once, in the
//! module that owns them.

#![warn(missing_docs)]

// The test scaffolding in tests/support/ names the crate `facefuse`, as the integration tests do.
#[cfg(test)]
extern crate self as facefuse;
#[cfg(test)]
#[path = "../tests/support/plan.rs"]
mod test_plan;

pub mod aam;
pub mod canonical;
pub mod dataset;
pub mod detect;
pub mod eval;
pub mod export;
pub mod expression;
pub mod face;
pub mod facemesh;
pub mod generator;
pub mod io;
pub mod landmarks;
pub mod locate;
pub mod mesh;
pub mod model;
pub mod plan;
pub mod render;
pub mod search;
pub mod shape;
pub mod sheet;
pub mod texture;
pub mod timeline;
pub mod viewer;
