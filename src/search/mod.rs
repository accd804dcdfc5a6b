//! The Active Shape Model's search of an image (Cootes & Taylor 1995, the paper's reference
//! [6]; docs/design.md "Finding landmarks"): grey-level profiles along each landmark's normal,
//! learned from faces with landmarks, and matched along the normal to move each point to where
//! the image looks as it did under that point in training. The shape model then keeps the moved
//! points a plausible face (the fit is the next part to be built).

pub mod profile;
