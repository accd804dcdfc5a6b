//! Paper eqs. (2)-(3): the two-step expression model.
