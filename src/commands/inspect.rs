//! `facefuse inspect`: what a model, landmark file or dataset holds.

use std::path::Path;

use anyhow::Result;
use facefuse::dataset::Dataset;
use facefuse::landmarks;
use facefuse::model::Model;

use crate::cli;

pub fn run(args: cli::InspectArgs) -> Result<()> {
    let path = &args.path;
    let summary = match kind_of(path) {
        Kind::Dataset => {
            let dataset = Dataset::open(path)?;
            let counts: serde_json::Map<_, _> = dataset
                .expression_counts()
                .into_iter()
                .map(|(e, n)| (e.name().to_string(), n.into()))
                .collect();
            serde_json::json!({
                "kind": "dataset",
                "path": path.display().to_string(),
                "num_subjects": dataset.num_subjects(),
                "num_images": dataset.num_images(),
                "num_points": dataset.num_points(),
                "expressions": counts,
            })
        }
        Kind::Model => {
            let model = Model::load(path)?;
            serde_json::to_value(model.summary())?
        }
        Kind::Landmarks => {
            let shape = landmarks::read(path, args.landmarks_origin)?;
            let (lo, hi) = shape.bounds().unwrap_or_default();
            let mut s = serde_json::json!({
                "kind": "landmarks",
                "path": path.display().to_string(),
                "num_points": shape.num_points(),
                "bounds": { "min": [lo.x, lo.y], "max": [hi.x, hi.y] },
                "centroid": [shape.centroid().x, shape.centroid().y],
            });
            if let Ok((l, r)) = landmarks::ibug68::eye_centres(&shape) {
                s["eye_centres"] = serde_json::json!([[l.x, l.y], [r.x, r.y]]);
                s["inter_ocular"] = serde_json::json!(l.distance(r));
            }
            s
        }
    };
    if args.json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        print_text(&summary, "");
    }
    Ok(())
}

enum Kind {
    Dataset,
    Model,
    Landmarks,
}

/// What a path given to `inspect` holds: a folder, or a file tagged `facefuse-dataset`, is a
/// dataset; a file tagged `facefuse-model` a model, whatever its extension (a model saved as
/// `model.txt` is still one, and a damaged one is reported as one); anything else, and every
/// `.pts` file, is read as landmarks (whose reader names the problem if it is not).
fn kind_of(path: &Path) -> Kind {
    if path.is_dir() {
        return Kind::Dataset;
    }
    /// Only the tag: the rest of the document is skipped, not built.
    #[derive(serde::Deserialize)]
    struct Tag {
        format: Option<String>,
    }
    if path.extension().is_some_and(|e| e.eq_ignore_ascii_case("pts")) {
        return Kind::Landmarks;
    }
    let format = std::fs::File::open(path)
        .ok()
        .and_then(|f| serde_json::from_reader::<_, Tag>(std::io::BufReader::new(f)).ok())
        .and_then(|t| t.format)
        .or_else(|| leading_format_tag(path));
    match format.as_deref() {
        Some(facefuse::dataset::manifest::FORMAT) => Kind::Dataset,
        Some(facefuse::model::FORMAT) => Kind::Model,
        _ => Kind::Landmarks,
    }
}

/// The `"format": "…"` tag near the start of a JSON file that does not parse (truncated, say), so
/// that a broken model or dataset file is reported as one, with its reader's line and column, not
/// as landmarks. facefuse writes the tag first.
fn leading_format_tag(path: &Path) -> Option<String> {
    use std::io::Read as _;
    let mut head = Vec::with_capacity(4096);
    std::fs::File::open(path).ok()?.take(4096).read_to_end(&mut head).ok()?;
    let text = String::from_utf8_lossy(&head);
    let rest = &text[text.find("\"format\"")? + "\"format\"".len()..];
    let rest = rest.trim_start().strip_prefix(':')?.trim_start().strip_prefix('"')?;
    Some(rest[..rest.find('"')?].to_string())
}

/// Prints a JSON summary as indented `key: value` lines.
fn print_text(value: &serde_json::Value, indent: &str) {
    if let serde_json::Value::Object(map) = value {
        for (k, v) in map {
            match v {
                serde_json::Value::Object(_) => {
                    println!("{indent}{k}:");
                    print_text(v, &format!("{indent}  "));
                }
                serde_json::Value::String(s) => println!("{indent}{k}: {s}"),
                other => println!("{indent}{k}: {other}"),
            }
        }
    }
}
