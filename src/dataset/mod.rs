//! Datasets: the on-disk layout, its loader, and canonical-frame normalization.
