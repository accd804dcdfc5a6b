//! The documents hold together: every relative link of the README and of docs/ reaches a file
//! that exists (and a heading of it, for a `#anchor`), and every reference by name to a heading
//! of a document (`docs/NAME.md` and the heading in double quotes, from the code, the shaders, the tests or the
//! documents) names a heading that is there.

#![allow(clippy::unwrap_used, clippy::expect_used)]

#[path = "support/source.rs"]
mod source;

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use source::{rust_files, src};

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// README.md and every Markdown file of docs/.
fn documents() -> Vec<PathBuf> {
    let mut out = vec![root().join("README.md")];
    for entry in std::fs::read_dir(root().join("docs")).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "md") {
            out.push(path);
        }
    }
    out.sort();
    out
}

/// The text of a Markdown file without its fenced code blocks (a `#` there is no heading).
fn prose(text: &str) -> String {
    let mut fenced = false;
    let mut out = String::new();
    for line in text.lines() {
        if line.trim_start().starts_with("```") {
            fenced = !fenced;
            continue;
        }
        if !fenced {
            out.push_str(line);
            out.push('\n');
        }
    }
    out
}

/// The headings of a Markdown file, as written.
fn headings(path: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(path).unwrap();
    prose(&text)
        .lines()
        .filter(|l| l.starts_with('#'))
        .map(|l| l.trim_start_matches('#').trim().to_string())
        .collect()
}

/// GitHub's anchor for a heading: lower case, spaces to hyphens, other punctuation dropped.
fn slug(heading: &str) -> String {
    heading
        .to_lowercase()
        .chars()
        .filter_map(|c| match c {
            ' ' => Some('-'),
            c if c.is_alphanumeric() || c == '-' || c == '_' => Some(c),
            _ => None,
        })
        .collect()
}

/// The targets of the inline links `[text](target)` and images `![alt](target)` of `text`.
fn link_targets(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    for (at, _) in text.match_indices("](") {
        let rest = &text[at + 2..];
        if let Some(end) = rest.find(')') {
            out.push(rest[..end].trim().to_string());
        }
    }
    out
}

#[test]
fn every_link_of_the_documents_resolves() {
    let (mut seen, mut broken) = (0, Vec::new());
    for doc in documents() {
        let text = prose(&std::fs::read_to_string(&doc).unwrap());
        for target in link_targets(&text) {
            if target.contains("://") || target.starts_with("mailto:") {
                continue;
            }
            seen += 1;
            let (file, anchor) = match target.split_once('#') {
                Some((f, a)) => (f, Some(a)),
                None => (target.as_str(), None),
            };
            let path = if file.is_empty() { doc.clone() } else { doc.parent().unwrap().join(file) };
            let name = doc.strip_prefix(root()).unwrap().display().to_string();
            if !path.exists() {
                broken.push(format!("{name}: {target} (no such file)"));
                continue;
            }
            if let Some(anchor) = anchor {
                let slugs: BTreeSet<String> = headings(&path).iter().map(|h| slug(h)).collect();
                if !slugs.contains(anchor) {
                    broken.push(format!("{name}: {target} (no such heading)"));
                }
            }
        }
    }
    assert!(seen > 50, "only {seen} links found");
    assert!(broken.is_empty(), "links that lead nowhere: {broken:#?}");
}

/// Every reference to a heading of a document by name (the document's file name, or "design"
/// for docs/design.md, then the heading in double quotes) from the code, the shaders, the tests
/// and the documents names a heading that is there: compared without case, a leading "The", and
/// what follows the heading's " (", a heading broken over comment lines read as one line.
#[test]
fn references_to_a_document_name_its_headings() {
    let norm = |t: &str| {
        let t = t.split(" (").next().unwrap_or(t).trim().to_lowercase();
        let t = t.trim_matches('`').to_string();
        t.strip_prefix("the ").map(str::to_string).unwrap_or(t)
    };
    let mut files = rust_files(&src());
    files.extend(rust_files(&root().join("tests")));
    files.extend(rust_files(&root().join("examples")));
    for entry in std::fs::read_dir(root().join("shaders")).unwrap() {
        files.push(entry.unwrap().path());
    }
    files.extend(documents());
    let (mut seen, mut missing) = (0, Vec::new());
    for doc in documents() {
        let stem = doc.file_name().unwrap().to_string_lossy().into_owned();
        let headings: BTreeSet<String> = headings(&doc).iter().map(|h| norm(h)).collect();
        let mut markers = vec![format!("{stem} \""), format!("{stem}, \"")];
        if stem == "design.md" {
            markers.push("design \"".to_string());
        }
        for file in &files {
            let text = std::fs::read_to_string(file).unwrap();
            for marker in &markers {
                for (at, _) in text.match_indices(marker.as_str()) {
                    let rest = &text[at + marker.len()..];
                    let Some(end) = rest.find('"') else { continue };
                    let heading: Vec<&str> = rest[..end]
                        .lines()
                        .map(|l| l.trim().trim_start_matches(['/', '!', '*']).trim())
                        .collect();
                    let heading = heading.join(" ");
                    seen += 1;
                    if !headings.contains(&norm(&heading)) {
                        missing.push(format!("{}: {stem} \"{heading}\"", file.display()));
                    }
                }
            }
        }
    }
    assert!(seen > 30, "only {seen} references found");
    assert!(missing.is_empty(), "references to headings that are not there: {missing:#?}");
}

#[test]
fn the_readme_is_a_front_door() {
    let text = std::fs::read_to_string(root().join("README.md")).unwrap();
    let lines = text.lines().count();
    assert!(lines <= 350, "README.md has {lines} lines; the reference belongs in docs/");
    // The two commands CI and a newcomer run.
    assert!(text.contains("cargo run --release -- export --out figure5"));
    assert!(text.contains("cargo test --locked"));
    // Every document of docs/ is reachable from the README.
    for doc in documents().iter().skip(1) {
        let name = doc.file_name().unwrap().to_string_lossy();
        assert!(text.contains(&format!("(docs/{name}")), "README.md links no docs/{name}");
    }
}
