//! Paper eq. (1): the global linear expression model.
