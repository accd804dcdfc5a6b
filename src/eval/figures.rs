//! The report's pictures: which frames of which subjects the figures show ([`Shown`]), and the
//! labelled grids made of the frames kept (paper figs. 3, 4 and 5).

use std::collections::BTreeMap;

use image::RgbaImage;

use super::{Figures, METHODS, PHIS};
use crate::dataset::Dataset;
use crate::expression::Expression;
use crate::sheet::GridLabels;

/// A kept frame: (subject index, method, `truth` or `neutral`, expression, φ in hundredths).
pub(super) type FrameKey = (usize, String, Expression, u32);
/// The frames kept for the figures.
pub(super) type Kept = BTreeMap<FrameKey, RgbaImage>;

/// Rows of fig. 4: the first subjects.
const FIG4_SUBJECTS: usize = 4;
/// The expressions of the fig. 5 sequences, one figure each.
const FIG5_EXPRESSIONS: [Expression; 2] = [Expression::Happy, Expression::Surprise];

/// The key of the frame of `subject` by `name` (a method, `truth`) in `e` at φ.
pub(super) fn key(subject: usize, name: &str, e: Expression, phi: f32) -> FrameKey {
    (subject, name.to_string(), e, (phi * 100.0).round() as u32)
}

/// The key of the neutral photo of `subject`.
pub(super) fn neutral_key(subject: usize) -> FrameKey {
    key(subject, "neutral", Expression::Happy, 0.0)
}

/// Which frames of a subject the figures show: every frame of the first subject (figs. 3 and
/// 5), and happy at φ = 1 of the first [`FIG4_SUBJECTS`] (fig. 4), with their neutral photos.
#[derive(Clone, Copy, Debug)]
pub(super) struct Shown {
    every: bool,
    happy_peak: bool,
}

impl Shown {
    /// What the figures show of the subject of index `subject`.
    pub(super) fn of(subject: usize) -> Shown {
        Shown { every: subject == 0, happy_peak: subject < FIG4_SUBJECTS }
    }

    /// Whether the neutral photo is shown.
    pub(super) fn neutral(self) -> bool {
        self.every || self.happy_peak
    }

    /// Whether the frames (outputs and truth) of expression `e` at φ are shown.
    pub(super) fn frame(self, e: Expression, phi: f32) -> bool {
        self.every || (self.happy_peak && e == Expression::Happy && phi >= 1.0)
    }

    /// Whether the outputs of `e` at φ = 0 are shown (the first column of a fig. 5 sequence;
    /// there is no truth at φ = 0 to measure them against).
    pub(super) fn sequence_start(self, e: Expression) -> bool {
        self.every && FIG5_EXPRESSIONS.contains(&e)
    }
}

/// The figures made of the frames kept.
pub(super) fn assemble(kept: &Kept, dataset: &Dataset) -> Figures {
    let frames = Frames::new(kept, dataset);
    let mut figures = Figures::default();
    if let Some(n0) = frames.neutral(0) {
        (figures.fig3, figures.fig3_labels) = frames.fig3(&n0);
        for e in FIG5_EXPRESSIONS {
            let (seq, labels) = frames.fig5(&n0, e);
            figures.fig5.push((e, seq));
            figures.fig5_labels.push(labels);
        }
    }
    (figures.fig4, figures.fig4_labels) = frames.fig4();
    figures
}

/// A grid of frames and what its rows and columns are.
type Grid = (Vec<Vec<RgbaImage>>, GridLabels);

/// The frames kept, looked up for the figures.
struct Frames<'a> {
    kept: &'a Kept,
    dataset: &'a Dataset,
    /// The rows of figs. 3 and 5: `truth`, then each method.
    rows: Vec<String>,
}

impl<'a> Frames<'a> {
    fn new(kept: &'a Kept, dataset: &'a Dataset) -> Frames<'a> {
        let rows = std::iter::once("truth".to_string())
            .chain(METHODS.iter().map(|m| m.name().to_string()))
            .collect();
        Frames { kept, dataset, rows }
    }

    fn get(&self, s: usize, m: &str, e: Expression, phi: f32) -> Option<RgbaImage> {
        self.kept.get(&key(s, m, e, phi)).cloned()
    }

    fn neutral(&self, s: usize) -> Option<RgbaImage> {
        self.kept.get(&neutral_key(s)).cloned()
    }

    fn id(&self, s: usize) -> String {
        self.dataset.subjects.get(s).map_or(String::new(), |s| s.id.clone())
    }

    fn row_labels(&self) -> Vec<String> {
        self.rows.iter().map(|m| row_label(m)).collect()
    }

    /// Figure 3: rows = ground truth then each method, columns = neutral then every expression
    /// at φ = 1, for the first subject (neutral photo `n0`).
    fn fig3(&self, n0: &RgbaImage) -> Grid {
        let rows = self
            .rows
            .iter()
            .map(|m| {
                std::iter::once(n0.clone())
                    .chain(Expression::ALL.iter().filter_map(|&e| self.get(0, m, e, 1.0)))
                    .collect()
            })
            .collect();
        let labels = GridLabels {
            corner: format!("{}, {}", self.id(0), phi_label(1.0)),
            rows: self.row_labels(),
            columns: std::iter::once("neutral".to_string())
                .chain(
                    Expression::ALL
                        .iter()
                        .filter(|&&e| self.get(0, "truth", e, 1.0).is_some())
                        .map(|e| e.name().to_string()),
                )
                .collect(),
        };
        (rows, labels)
    }

    /// Figure 5: the sequence of `e` for the first subject; rows as fig. 3, columns φ = 0, 0.2,
    /// … 1 (the truth at φ = 0 is the neutral photo `n0`).
    fn fig5(&self, n0: &RgbaImage, e: Expression) -> Grid {
        let rows = self
            .rows
            .iter()
            .map(|m| {
                std::iter::once(if m == "truth" {
                    Some(n0.clone())
                } else {
                    self.get(0, m, e, 0.0)
                })
                .chain(PHIS.iter().map(|&p| self.get(0, m, e, p)))
                .flatten()
                .collect()
            })
            .collect();
        let labels = GridLabels {
            corner: format!("{}, {}", self.id(0), e.name()),
            rows: self.row_labels(),
            columns: std::iter::once(phi_label(0.0))
                .chain(
                    PHIS.iter()
                        .filter(|&&p| self.get(0, "truth", e, p).is_some())
                        .map(|&p| phi_label(p)),
                )
                .collect(),
        };
        (rows, labels)
    }

    /// Figure 4: rows = the first [`FIG4_SUBJECTS`] subjects, columns = neutral, ground truth,
    /// then each method, happy at φ = 1.
    fn fig4(&self) -> Grid {
        let subjects: Vec<usize> = (0..self.dataset.num_subjects().min(FIG4_SUBJECTS))
            .filter(|&s| self.neutral(s).is_some())
            .collect();
        let rows = subjects
            .iter()
            .filter_map(|&s| {
                let mut row = vec![self.neutral(s)?];
                row.extend(self.rows.iter().filter_map(|m| self.get(s, m, Expression::Happy, 1.0)));
                Some(row)
            })
            .collect();
        let labels = GridLabels {
            corner: format!("{}, {}", Expression::Happy.name(), phi_label(1.0)),
            rows: subjects.iter().map(|&s| self.id(s)).collect(),
            columns: std::iter::once("neutral".to_string())
                .chain(
                    self.rows
                        .iter()
                        .filter(|m| self.get(0, m, Expression::Happy, 1.0).is_some())
                        .map(|m| row_label(m)),
                )
                .collect(),
        };
        (rows, labels)
    }
}

/// What a row of frames by `m` is called in a figure.
fn row_label(m: &str) -> String {
    if m == "truth" { "ground truth".to_string() } else { m.to_string() }
}

fn phi_label(p: f32) -> String {
    format!("φ = {p}")
}
