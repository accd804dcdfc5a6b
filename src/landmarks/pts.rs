//! `.pts` files.
