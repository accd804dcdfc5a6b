//! Statistical shape: generalized Procrustes analysis and the ASM point distribution model.

pub mod asm;
pub mod procrustes;
