//! Paper eq. (5): shape-based sample selection.
