//! The ASM point distribution model.
