//! The evaluation report: aggregation, report.md, report.json, figures and bar charts (SVG,
//! written by hand: text is drawn by whatever displays the file, so no font is needed here).

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use serde::Serialize;

use super::{
    EvalError, EvalOptions, Figures, Fold, METHODS, Measurements, PHIS, SampleRecord, ShapeRecord,
    TextureRecord,
};
use crate::dataset::Dataset;
use crate::expression::Expression;
use crate::model::ExpressionMethod;

/// Serializes a non-finite number as `null` (infinite PSNR: identical images).
pub(crate) fn finite_or_null<S: serde::Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
    if v.is_finite() { s.serialize_f64(*v) } else { s.serialize_none() }
}

/// Means of one method over a set of records.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Aggregate {
    /// Method (or ablation) name.
    pub method: String,
    /// Expression, or `None` for all.
    pub expression: Option<Expression>,
    /// Intensity, or `None` for all.
    pub phi: Option<f32>,
    /// Mean PSNR over the finite values, dB (`null`: all infinite).
    pub psnr: Option<f64>,
    /// Mean SSIM.
    pub ssim: f64,
    /// Identity: Σ output mark contrast / Σ true mark contrast, % (`null`: no marks measured).
    pub identity_percent: Option<f64>,
    /// Number of records.
    pub n: usize,
}

/// Means of one shape model.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct ShapeAggregate {
    /// Expression, or `None` for all.
    pub expression: Option<Expression>,
    /// Intensity, or `None` for all.
    pub phi: Option<f32>,
    /// Two-step RMSE, pixels.
    pub two_step_px: f64,
    /// Global linear RMSE, pixels.
    pub global_linear_px: f64,
    /// Two-step RMSE, % inter-ocular.
    pub two_step_iod_percent: f64,
    /// Global linear RMSE, % inter-ocular.
    pub global_linear_iod_percent: f64,
    /// Subjects × intensities.
    pub n: usize,
}

/// One method's mouth interior at φ = 1, over the expressions whose true mouth is open.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct MouthAggregate {
    /// Method name.
    pub method: String,
    /// Mean PSNR inside the true inner lips, dB (`null`: none measured or all identical).
    pub psnr: Option<f64>,
    /// Mean colour difference ΔE*ab there.
    pub delta_e: Option<f64>,
    /// Records measured.
    pub n: usize,
}

/// Batch diversity of one method in one expression.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Diversity {
    /// Expression.
    pub expression: Expression,
    /// Method or `truth`.
    pub method: String,
    /// Mean pairwise RMS difference of ln-luminance changes.
    pub mean_pairwise_rms: f64,
    /// The same relative to the ground truth's.
    pub relative_to_truth: Option<f64>,
    /// Targets compared.
    pub targets: usize,
}

/// The whole report, as report.json holds it.
#[derive(Clone, Debug, Serialize)]
pub struct Report {
    /// `facefuse-eval`.
    pub format: &'static str,
    /// Report format version.
    pub version: u32,
    /// The dataset's name.
    pub dataset: String,
    /// Subjects evaluated.
    pub num_subjects: usize,
    /// Intensities.
    pub phis: Vec<f32>,
    /// Methods.
    pub methods: Vec<String>,
    /// k of the blending ablation.
    pub ablation_k: Vec<usize>,
    /// σ of the prefilter ablation.
    pub ablation_sigma: Vec<f32>,
    /// The folds.
    pub folds: Vec<Fold>,
    /// Per method over everything.
    pub headline: Vec<Aggregate>,
    /// Per method, expression and φ.
    pub texture: Vec<Aggregate>,
    /// Ablations at φ = 1, over every expression.
    pub ablations: Vec<Aggregate>,
    /// Shape per expression (all φ) and per expression and φ.
    pub shape: Vec<ShapeAggregate>,
    /// Batch diversity.
    pub diversity: Vec<Diversity>,
    /// The mouth interior per method at φ = 1.
    pub mouth: Vec<MouthAggregate>,
    /// Notes on what was skipped.
    pub notes: Vec<String>,
    /// Wall time of the evaluation, seconds.
    pub seconds: f64,
    /// Every measurement.
    pub records: RawRecords,
}

/// Every measurement of a report.
#[derive(Clone, Debug, Serialize)]
pub struct RawRecords {
    /// Texture and identity.
    pub texture: Vec<TextureRecord>,
    /// Shape.
    pub shape: Vec<ShapeRecord>,
    /// Samples chosen.
    pub samples: Vec<SampleRecord>,
}

fn aggregate(
    records: &[&TextureRecord],
    method: &str,
    expression: Option<Expression>,
    phi: Option<f32>,
) -> Aggregate {
    let finite: Vec<f64> = records.iter().map(|r| r.psnr).filter(|p| p.is_finite()).collect();
    let (mo, mt): (f64, f64) = records
        .iter()
        .filter_map(|r| {
            Some((
                r.mark_contrast? * r.num_marks as f64,
                r.mark_contrast_truth? * r.num_marks as f64,
            ))
        })
        .fold((0.0, 0.0), |(a, b), (c, d)| (a + c, b + d));
    Aggregate {
        method: method.to_string(),
        expression,
        phi,
        psnr: (!finite.is_empty()).then(|| finite.iter().sum::<f64>() / finite.len() as f64),
        ssim: if records.is_empty() {
            f64::NAN
        } else {
            records.iter().map(|r| r.ssim).sum::<f64>() / records.len() as f64
        },
        identity_percent: (mt > 0.0).then(|| 100.0 * mo / mt),
        n: records.len(),
    }
}

impl Report {
    /// Aggregates measurements.
    pub fn new(
        dataset: &Dataset,
        options: &EvalOptions,
        folds: Vec<Fold>,
        m: Measurements,
        seconds: f64,
    ) -> Report {
        let methods: Vec<String> = METHODS.iter().map(|m| m.name().to_string()).collect();
        let headline = methods
            .iter()
            .map(|name| aggregate(&pick(&m.texture, name, None, None), name, None, None))
            .collect();
        let texture = texture_aggregates(&m.texture, &methods);
        let ablations = ablation_aggregates(&m.texture, options);
        let shape = shape_aggregates(&m.shape);
        let diversity = diversities(&m.diversity);
        let mouth = methods.iter().map(|name| mouth_aggregate(&m.texture, name)).collect();
        Report {
            format: "facefuse-eval",
            version: 1,
            dataset: dataset.name.clone(),
            num_subjects: dataset.num_subjects(),
            phis: PHIS.to_vec(),
            methods,
            ablation_k: options.ks.clone(),
            ablation_sigma: options.sigmas.clone(),
            folds,
            headline,
            texture,
            ablations,
            shape,
            diversity,
            mouth,
            notes: m.notes,
            seconds,
            records: RawRecords { texture: m.texture, shape: m.shape, samples: m.samples },
        }
    }

    /// The headline table as text.
    pub fn summary(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(s, "{:<8} {:>8} {:>7} {:>10}", "method", "PSNR dB", "SSIM", "identity %");
        for a in &self.headline {
            let _ = writeln!(
                s,
                "{:<8} {:>8} {:>7.4} {:>10}",
                a.method,
                opt(a.psnr, 2),
                a.ssim,
                opt(a.identity_percent, 1)
            );
        }
        if let Some(sh) = self.shape.first() {
            let _ = write!(
                s,
                "shape RMSE: two-step {:.2} px ({:.2} % IOD), global linear {:.2} px ({:.2} % IOD)",
                sh.two_step_px,
                sh.two_step_iod_percent,
                sh.global_linear_px,
                sh.global_linear_iod_percent
            );
        }
        s
    }

    /// report.md: one section after the other.
    fn markdown(&self) -> String {
        let mut s = String::new();
        self.md_headline(&mut s);
        self.md_shape(&mut s);
        self.md_texture_per_expression(&mut s);
        self.md_texture_per_phi(&mut s);
        self.md_diversity(&mut s);
        self.md_mouth(&mut s);
        self.md_ablations_and_notes(&mut s);
        self.md_figures(&mut s);
        s
    }

    /// The title, what was evaluated and how it is measured, and the headline table.
    fn md_headline(&self, s: &mut String) {
        let _ = writeln!(s, "# facefuse evaluation\n");
        let _ = writeln!(
            s,
            "Dataset: {}; {} subjects in {} folds (a held-out subject is never in training nor a sample); φ ∈ {:?}; {:.1} s.\n",
            self.dataset,
            self.num_subjects,
            self.folds.len(),
            self.phis,
            self.seconds
        );
        let _ = writeln!(
            s,
            "PSNR and SSIM (luma, 11×11 Gaussian window) in the face region against the ground truth; identity = Σ contrast of the subject's own marks in the output / Σ in the ground truth (100 % keeps them as they are). Infinite PSNR is written as null in report.json.\n"
        );
        let _ = writeln!(
            s,
            "## Headline (all expressions, all φ)\n\n| method | PSNR dB | SSIM | identity % | n |\n|---|---|---|---|---|"
        );
        aggregate_rows(s, &self.headline);
    }

    /// The shape table per expression.
    fn md_shape(&self, s: &mut String) {
        let _ = writeln!(
            s,
            "\n## Shape: landmark RMSE, two-step (eq. 3) vs global linear (eq. 1)\n\n| expression | two-step px | global-linear px | two-step % IOD | global-linear % IOD |\n|---|---|---|---|---|"
        );
        for a in self.shape.iter().filter(|a| a.phi.is_none()) {
            let e = a.expression.map_or("all".to_string(), |e| e.name().to_string());
            let _ = writeln!(
                s,
                "| {e} | {:.2} | {:.2} | {:.2} | {:.2} |",
                a.two_step_px,
                a.global_linear_px,
                a.two_step_iod_percent,
                a.global_linear_iod_percent
            );
        }
    }

    /// A table's header row of one column per method, and its rule.
    fn md_method_columns(&self, s: &mut String, first: &str) {
        let _ = write!(s, "| {first} |");
        for m in &self.methods {
            let _ = write!(s, " {m} |");
        }
        let _ = writeln!(s, "\n|---|{}", "---|".repeat(self.methods.len()));
    }

    /// Texture per expression (rows) and method (columns) at φ = 1.
    fn md_texture_per_expression(&self, s: &mut String) {
        let _ = writeln!(s, "\n## Texture per expression at φ = 1 (PSNR dB / SSIM / identity %)\n");
        self.md_method_columns(s, "expression");
        for e in Expression::ALL {
            let _ = write!(s, "| {} |", e.name());
            for m in &self.methods {
                match self
                    .texture
                    .iter()
                    .find(|a| &a.method == m && a.expression == Some(e) && a.phi == Some(1.0))
                {
                    Some(a) => {
                        let _ = write!(
                            s,
                            " {} / {:.3} / {} |",
                            opt(a.psnr, 2),
                            a.ssim,
                            opt(a.identity_percent, 0)
                        );
                    }
                    None => {
                        let _ = write!(s, " – |");
                    }
                }
            }
            let _ = writeln!(s);
        }
    }

    /// Texture per φ (rows) and method (columns), over every expression.
    fn md_texture_per_phi(&self, s: &mut String) {
        let _ = writeln!(s, "\n## Texture per φ (all expressions; PSNR dB / SSIM)\n");
        self.md_method_columns(s, "φ");
        for phi in &self.phis {
            let _ = write!(s, "| {phi} |");
            for m in &self.methods {
                let recs: Vec<&Aggregate> =
                    self.texture.iter().filter(|a| &a.method == m && a.phi == Some(*phi)).collect();
                let n: usize = recs.iter().map(|a| a.n).sum();
                if n == 0 {
                    let _ = write!(s, " – |");
                    continue;
                }
                let ps: Vec<f64> = recs.iter().filter_map(|a| a.psnr).collect();
                let psnr = (!ps.is_empty()).then(|| ps.iter().sum::<f64>() / ps.len() as f64);
                let ssim = recs.iter().map(|a| a.ssim * a.n as f64).sum::<f64>() / n as f64;
                let _ = write!(s, " {} / {:.3} |", opt(psnr, 2), ssim);
            }
            let _ = writeln!(s);
        }
    }

    /// The batch-diversity table.
    fn md_diversity(&self, s: &mut String) {
        let _ = writeln!(
            s,
            "\n## Batch diversity (paper fig. 4)\n\nMean pairwise RMS difference between targets of the expression change ln L(out) − ln L(neutral) at φ = 1, in a common shape-free frame; 'relative' is the ratio to the ground truth's diversity (1 = as varied as real faces).\n\n| expression | method | diversity | relative | targets |\n|---|---|---|---|---|"
        );
        for d in &self.diversity {
            let _ = writeln!(
                s,
                "| {} | {} | {:.4} | {} | {} |",
                d.expression.name(),
                d.method,
                d.mean_pairwise_rms,
                opt(d.relative_to_truth, 3),
                d.targets
            );
        }
    }

    /// The mouth interior's table.
    fn md_mouth(&self, s: &mut String) {
        let _ = writeln!(
            s,
            "\n## Mouth interior\n\nInside the ground truth's inner lips (points 60–67) at φ = 1, where its mouth is open (at least {} pixels): PSNR and the mean colour difference ΔE*ab (CIE76; about 2.3 is just noticeable).\n\n| method | PSNR dB | ΔE*ab | n |\n|---|---|---|---|",
            super::metrics::MIN_MOUTH_PIXELS
        );
        for m in &self.mouth {
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} |",
                m.method,
                opt(m.psnr, 2),
                opt(m.delta_e, 2),
                m.n
            );
        }
    }

    /// The ablation table, and the notes on what was not measured.
    fn md_ablations_and_notes(&self, s: &mut String) {
        let _ = writeln!(
            s,
            "\n## Ablations (fusion, φ = 1, all expressions)\n\nk: the k eq.-(5)-nearest samples, each rendered with its own plan and the outputs averaged in the log domain with the `select_samples` weights (the plan holds one sample). σ: the prefilter of A and A'.\n\n| setting | PSNR dB | SSIM | identity % | n |\n|---|---|---|---|---|"
        );
        aggregate_rows(s, &self.ablations);
        if !self.notes.is_empty() {
            let _ = writeln!(s, "\n## Notes\n");
            for n in &self.notes {
                let _ = writeln!(s, "- {n}");
            }
        }
    }

    /// What each figure file shows.
    fn md_figures(&self, s: &mut String) {
        let rows: Vec<String> = std::iter::once("ground truth".to_string())
            .chain(self.methods.iter().cloned())
            .collect();
        let _ = writeln!(
            s,
            "\n## Figures\n\nEach picture is labelled with what its rows and columns are.\n\n- `fig3.png`: the first subject; rows: {}; columns: neutral, then {} at φ = 1.\n- `fig4.png`: the first four subjects (rows); columns: neutral, {} — happy at φ = 1.\n- `fig5_happy.png`, `fig5_surprise.png`: rows as fig. 3, columns φ = 0, 0.2, … 1.\n- `psnr.svg`, `ssim.svg`, `identity.svg`, `shape.svg`, `mouth.svg`, `mouth_delta_e.svg`: bar charts.",
            rows.join(", "),
            Expression::ALL.iter().map(|e| e.name()).collect::<Vec<_>>().join(", "),
            rows.join(", ")
        );
    }
}

/// The texture records of `method`, in expression `e` and at φ where given.
fn pick<'a>(
    records: &'a [TextureRecord],
    method: &str,
    e: Option<Expression>,
    phi: Option<f32>,
) -> Vec<&'a TextureRecord> {
    records
        .iter()
        .filter(|r| {
            r.method == method
                && e.is_none_or(|e| r.expression == e)
                && phi.is_none_or(|p| r.phi == p)
        })
        .collect()
}

/// The mouth measures of `method`'s records, averaged where finite.
fn mouth_aggregate(records: &[TextureRecord], method: &str) -> MouthAggregate {
    let mean = |v: Vec<f64>| (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64);
    let mine: Vec<&TextureRecord> =
        records.iter().filter(|r| r.method == method && r.mouth_delta_e.is_some()).collect();
    MouthAggregate {
        method: method.to_string(),
        psnr: mean(mine.iter().filter_map(|r| r.mouth_psnr).filter(|p| p.is_finite()).collect()),
        delta_e: mean(mine.iter().filter_map(|r| r.mouth_delta_e).collect()),
        n: mine.len(),
    }
}

/// Per method, expression and φ, where there are records.
fn texture_aggregates(records: &[TextureRecord], methods: &[String]) -> Vec<Aggregate> {
    let mut texture = Vec::new();
    for name in methods {
        for e in Expression::ALL {
            for phi in PHIS {
                let recs = pick(records, name, Some(e), Some(phi));
                if !recs.is_empty() {
                    texture.push(aggregate(&recs, name, Some(e), Some(phi)));
                }
            }
        }
    }
    texture
}

/// Per ablation setting at φ = 1, over every expression: each k, then each σ.
fn ablation_aggregates(records: &[TextureRecord], options: &EvalOptions) -> Vec<Aggregate> {
    let names = options
        .ks
        .iter()
        .map(|k| format!("fusion-k{k}"))
        .chain(options.sigmas.iter().map(|s| format!("fusion-sigma{s}")));
    names
        .map(|name| aggregate(&pick(records, &name, None, Some(1.0)), &name, None, Some(1.0)))
        .collect()
}

/// Shape over everything, per expression, and per expression and φ, where both models have
/// records.
fn shape_aggregates(records: &[ShapeRecord]) -> Vec<ShapeAggregate> {
    let mut shape = Vec::new();
    shape.extend(shape_aggregate(records, None, None));
    for e in Expression::ALL {
        shape.extend(shape_aggregate(records, Some(e), None));
    }
    for e in Expression::ALL {
        for phi in PHIS {
            shape.extend(shape_aggregate(records, Some(e), Some(phi)));
        }
    }
    shape
}

/// Means of both shape models in expression `e` and at φ where given (`None`: a model has no
/// record there).
fn shape_aggregate(
    records: &[ShapeRecord],
    e: Option<Expression>,
    phi: Option<f32>,
) -> Option<ShapeAggregate> {
    let sel = |model: ExpressionMethod| -> Vec<&ShapeRecord> {
        records
            .iter()
            .filter(|r| {
                r.model == model
                    && e.is_none_or(|e| r.expression == e)
                    && phi.is_none_or(|p| r.phi == p)
            })
            .collect()
    };
    let (a, b) = (sel(ExpressionMethod::TwoStep), sel(ExpressionMethod::GlobalLinear));
    if a.is_empty() || b.is_empty() {
        return None;
    }
    let mean = |v: &[&ShapeRecord], f: &dyn Fn(&ShapeRecord) -> f64| {
        v.iter().map(|r| f(r)).sum::<f64>() / v.len() as f64
    };
    Some(ShapeAggregate {
        expression: e,
        phi,
        two_step_px: mean(&a, &|r| r.rmse_px),
        global_linear_px: mean(&b, &|r| r.rmse_px),
        two_step_iod_percent: mean(&a, &|r| r.rmse_iod_percent),
        global_linear_iod_percent: mean(&b, &|r| r.rmse_iod_percent),
        n: a.len(),
    })
}

/// The diversity measures, each with its ratio to the ground truth's in the same expression.
fn diversities(measured: &[(Expression, String, f64, usize)]) -> Vec<Diversity> {
    let truth: BTreeMap<Expression, f64> =
        measured.iter().filter(|d| d.1 == "truth").map(|d| (d.0, d.2)).collect();
    measured
        .iter()
        .map(|(e, method, v, n)| Diversity {
            expression: *e,
            method: method.clone(),
            mean_pairwise_rms: *v,
            relative_to_truth: truth.get(e).filter(|t| **t > 0.0).map(|t| v / t),
            targets: *n,
        })
        .collect()
}

/// One table row per aggregate: method, PSNR, SSIM, identity, count.
fn aggregate_rows(s: &mut String, rows: &[Aggregate]) {
    for a in rows {
        let _ = writeln!(
            s,
            "| {} | {} | {:.4} | {} | {} |",
            a.method,
            opt(a.psnr, 2),
            a.ssim,
            opt(a.identity_percent, 1),
            a.n
        );
    }
}

fn opt(v: Option<f64>, digits: usize) -> String {
    match v {
        Some(v) if v.is_finite() => format!("{v:.digits$}"),
        _ => "–".into(),
    }
}

/// A grouped bar chart as SVG.
fn bar_chart(title: &str, unit: &str, groups: &[String], series: &[(String, Vec<f64>)]) -> String {
    const COLOURS: [&str; 6] = ["#4e79a7", "#f28e2b", "#e15759", "#76b7b2", "#59a14f", "#edc948"];
    let (w, h, left, bottom, top) = (720.0, 360.0, 60.0, 60.0, 40.0);
    let max = series
        .iter()
        .flat_map(|s| s.1.iter())
        .copied()
        .filter(|v| v.is_finite())
        .fold(0.0f64, f64::max)
        .max(1e-9);
    let plot_h = h - bottom - top;
    let group_w = (w - left - 20.0) / groups.len().max(1) as f64;
    let bar_w = group_w * 0.8 / series.len().max(1) as f64;
    let mut s = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" font-family=\"sans-serif\" font-size=\"12\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n<text x=\"{}\" y=\"20\" text-anchor=\"middle\" font-size=\"15\">{title}</text>\n",
        w / 2.0
    );
    for t in 0..=4 {
        let v = max * t as f64 / 4.0;
        let y = h - bottom - plot_h * t as f64 / 4.0;
        let _ = writeln!(
            s,
            "<line x1=\"{left}\" x2=\"{}\" y1=\"{y:.1}\" y2=\"{y:.1}\" stroke=\"#ddd\"/><text x=\"{}\" y=\"{:.1}\" text-anchor=\"end\">{v:.3}</text>",
            w - 20.0,
            left - 4.0,
            y + 4.0
        );
    }
    let _ = writeln!(
        s,
        "<text x=\"14\" y=\"{}\" transform=\"rotate(-90 14 {})\" text-anchor=\"middle\">{unit}</text>",
        h / 2.0,
        h / 2.0
    );
    for (g, name) in groups.iter().enumerate() {
        let x0 = left + g as f64 * group_w + group_w * 0.1;
        for (k, (_, values)) in series.iter().enumerate() {
            let v = values.get(g).copied().unwrap_or(f64::NAN);
            if !v.is_finite() {
                continue;
            }
            let bh = plot_h * v / max;
            let _ = writeln!(
                s,
                "<rect x=\"{:.1}\" y=\"{:.1}\" width=\"{:.1}\" height=\"{bh:.1}\" fill=\"{}\"><title>{v:.4}</title></rect>",
                x0 + k as f64 * bar_w,
                h - bottom - bh,
                bar_w * 0.95,
                COLOURS[k % COLOURS.len()]
            );
        }
        let _ = writeln!(
            s,
            "<text x=\"{:.1}\" y=\"{}\" text-anchor=\"middle\">{name}</text>",
            x0 + group_w * 0.4,
            h - bottom + 16.0
        );
    }
    for (k, (name, _)) in series.iter().enumerate() {
        let x = left + k as f64 * 120.0;
        let _ = writeln!(
            s,
            "<rect x=\"{x}\" y=\"{}\" width=\"12\" height=\"12\" fill=\"{}\"/><text x=\"{}\" y=\"{}\">{name}</text>",
            h - 24.0,
            COLOURS[k % COLOURS.len()],
            x + 16.0,
            h - 14.0
        );
    }
    s.push_str("</svg>\n");
    s
}

fn write(dir: &Path, name: &str, bytes: &[u8]) -> Result<(), EvalError> {
    let path = dir.join(name);
    crate::io::write_atomic(&path, bytes).map_err(|source| EvalError::Write { path, source })
}

fn write_grid(
    dir: &Path,
    name: &str,
    rows: &[Vec<image::RgbaImage>],
    labels: &crate::sheet::GridLabels,
) -> Result<(), EvalError> {
    if rows.is_empty() || rows.iter().all(|r| r.is_empty()) {
        return Ok(());
    }
    let grid = crate::sheet::labelled_grid(rows, 128, 4, labels);
    let path = dir.join(name);
    crate::io::write_png(&path, &grid).map_err(|source| EvalError::Write { path, source })
}

/// Writes report.md, report.json, the figures and the charts into `dir`.
pub fn write_report(report: &Report, figures: &Figures, dir: &Path) -> Result<(), EvalError> {
    write(dir, "report.md", report.markdown().as_bytes())?;
    write(dir, "report.json", serde_json::to_string_pretty(report)?.as_bytes())?;
    write_grid(dir, "fig3.png", &figures.fig3, &figures.fig3_labels)?;
    write_grid(dir, "fig4.png", &figures.fig4, &figures.fig4_labels)?;
    let none = crate::sheet::GridLabels::default();
    for (i, (e, rows)) in figures.fig5.iter().enumerate() {
        let labels = figures.fig5_labels.get(i).unwrap_or(&none);
        write_grid(dir, &format!("fig5_{}.png", e.name()), rows, labels)?;
    }
    write_charts(report, dir)
}

/// Writes the bar charts of the headline and of the shape error per expression into `dir`.
fn write_charts(report: &Report, dir: &Path) -> Result<(), EvalError> {
    let methods: Vec<String> = report.headline.iter().map(|a| a.method.clone()).collect();
    let one = |f: &dyn Fn(&Aggregate) -> Option<f64>| {
        vec![(
            "all expressions, all φ".to_string(),
            report.headline.iter().map(|a| f(a).unwrap_or(f64::NAN)).collect(),
        )]
    };
    write(
        dir,
        "psnr.svg",
        bar_chart("PSNR in the face region (higher is better)", "dB", &methods, &one(&|a| a.psnr))
            .as_bytes(),
    )?;
    write(
        dir,
        "ssim.svg",
        bar_chart(
            "SSIM in the face region (higher is better)",
            "SSIM",
            &methods,
            &one(&|a| Some(a.ssim)),
        )
        .as_bytes(),
    )?;
    write(
        dir,
        "identity.svg",
        bar_chart(
            "Identity: mark contrast kept (100 % = as in the ground truth)",
            "%",
            &methods,
            &one(&|a| a.identity_percent),
        )
        .as_bytes(),
    )?;
    let mouth_methods: Vec<String> = report.mouth.iter().map(|m| m.method.clone()).collect();
    let mouth_series = |f: &dyn Fn(&MouthAggregate) -> Option<f64>| {
        vec![(
            "φ = 1, open mouths".to_string(),
            report.mouth.iter().map(|m| f(m).unwrap_or(f64::NAN)).collect(),
        )]
    };
    write(
        dir,
        "mouth.svg",
        bar_chart(
            "PSNR inside the true inner lips (higher is better)",
            "dB",
            &mouth_methods,
            &mouth_series(&|m| m.psnr),
        )
        .as_bytes(),
    )?;
    write(
        dir,
        "mouth_delta_e.svg",
        bar_chart(
            "Colour difference inside the true inner lips (lower is better)",
            "ΔE*ab",
            &mouth_methods,
            &mouth_series(&|m| m.delta_e),
        )
        .as_bytes(),
    )?;
    let per_e: Vec<&ShapeAggregate> =
        report.shape.iter().filter(|a| a.phi.is_none() && a.expression.is_some()).collect();
    let groups: Vec<String> =
        per_e.iter().filter_map(|a| a.expression.map(|e| e.name().to_string())).collect();
    let series = vec![
        ("two-step".to_string(), per_e.iter().map(|a| a.two_step_px).collect()),
        ("global linear".to_string(), per_e.iter().map(|a| a.global_linear_px).collect()),
    ];
    write(
        dir,
        "shape.svg",
        bar_chart("Landmark RMSE (lower is better)", "px", &groups, &series).as_bytes(),
    )?;
    Ok(())
}
