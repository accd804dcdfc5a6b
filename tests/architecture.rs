//! The house rules of `src/`, checked from the sources (docs/design.md "Data flow and module map"):
//!
//! - the top-level modules of the library form no import cycle: the module map reads as the data
//!   flow, each module using only those before it;
//! - wgpu (and egui-wgpu) appear only under `src/render/`; clap only in the binary;
//! - no source file is over [`MAX_FILE_LINES`] lines before its tests, no function over
//!   [`MAX_FN_LINES`] lines outside tests.
//!
//! Dependencies are read from the code, comments and strings left out: every `crate::a` path and
//! every name inside `use crate::{…}`.

#![allow(clippy::unwrap_used, clippy::expect_used)]

#[path = "support/source.rs"]
mod source;

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use source::{before_tests, binary_files, code_only, rust_files, src};

/// Lines of a source file before its `#[cfg(test)]` module: a file longer than this holds more
/// than one room's work.
const MAX_FILE_LINES: usize = 800;
/// Lines of a function outside tests: longer ones mix steps that deserve names.
const MAX_FN_LINES: usize = 120;

/// The top-level module a file of the library belongs to (`render` for src/render/cpu.rs).
fn top_module(path: &Path) -> String {
    let rel = path.strip_prefix(src()).unwrap();
    let first = rel.components().next().unwrap().as_os_str().to_string_lossy().into_owned();
    first.trim_end_matches(".rs").to_string()
}

/// Names used after `crate::` in `code`: `crate::a::b` gives `a`, `crate::{a, b::c}` gives `a`
/// and `b`.
fn crate_paths(code: &str) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    let ident = |s: &str| s.chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect();
    for (i, _) in code.match_indices("crate::") {
        let rest = code[i + "crate::".len()..].trim_start();
        if let Some(inner) = rest.strip_prefix('{') {
            let (mut depth, mut start) = (0usize, 0usize);
            for (k, c) in inner.char_indices() {
                match c {
                    '{' => depth += 1,
                    '}' if depth == 0 => {
                        out.insert(ident(inner[start..k].trim()));
                        break;
                    }
                    '}' => depth -= 1,
                    ',' if depth == 0 => {
                        out.insert(ident(inner[start..k].trim()));
                        start = k + 1;
                    }
                    _ => {}
                }
            }
        } else {
            out.insert(ident(rest));
        }
    }
    out.remove("");
    out
}

/// Library module → the library modules it uses.
fn module_graph() -> BTreeMap<String, BTreeSet<String>> {
    let binary = binary_files();
    let library: Vec<PathBuf> = rust_files(&src())
        .into_iter()
        .filter(|p| !binary.contains(p) && p.file_name().is_some_and(|n| n != "lib.rs"))
        .collect();
    let modules: BTreeSet<String> = library.iter().map(|p| top_module(p)).collect();
    let mut graph: BTreeMap<String, BTreeSet<String>> =
        modules.iter().map(|m| (m.clone(), BTreeSet::new())).collect();
    for path in &library {
        let from = top_module(path);
        let code = code_only(&std::fs::read_to_string(path).unwrap());
        for to in crate_paths(&code) {
            if to != from && modules.contains(&to) {
                graph.get_mut(&from).unwrap().insert(to);
            }
        }
    }
    graph
}

/// A cycle through `start`, if there is one: the modules in order.
fn cycle_from(graph: &BTreeMap<String, BTreeSet<String>>, start: &str) -> Option<Vec<String>> {
    fn walk(
        graph: &BTreeMap<String, BTreeSet<String>>,
        start: &str,
        path: &mut Vec<String>,
        seen: &mut BTreeSet<String>,
    ) -> bool {
        let here = path.last().unwrap().clone();
        for next in &graph[&here] {
            if next == start {
                return true;
            }
            if seen.insert(next.clone()) {
                path.push(next.clone());
                if walk(graph, start, path, seen) {
                    return true;
                }
                path.pop();
            }
        }
        false
    }
    let mut path = vec![start.to_string()];
    walk(graph, start, &mut path, &mut BTreeSet::new()).then_some(path)
}

#[test]
fn the_parser_reads_paths_and_skips_comments_and_strings() {
    let code = code_only(
        "use crate::{io, mesh::{FaceMesh, x}, plan};\n// crate::eval\nlet s = \"crate::viewer\";\n\
         let c = '{'; fn f<'a>(x: &'a str) { crate::shape::check(x) } /* crate::aam */",
    );
    let got: Vec<String> = crate_paths(&code).into_iter().collect();
    assert_eq!(got, ["io", "mesh", "plan", "shape"]);
    assert_eq!(code.lines().count(), 4, "{code:?}");
}

#[test]
fn the_top_level_modules_form_no_cycle() {
    let graph = module_graph();
    assert!(graph.len() > 10, "found only {:?}", graph.keys());
    let cycles: Vec<String> =
        graph.keys().filter_map(|m| cycle_from(&graph, m)).map(|c| c.join(" → ")).collect();
    assert!(cycles.is_empty(), "import cycles (each back to its start): {cycles:#?}");
    // The foundations use nothing else of the crate.
    for leaf in ["io", "expression", "sheet"] {
        assert!(graph[leaf].is_empty(), "{leaf} uses {:?}", graph[leaf]);
    }
}

#[test]
fn wgpu_is_only_in_render_and_clap_only_in_the_binary() {
    let binary = binary_files();
    let mut wrong = Vec::new();
    for path in rust_files(&src()) {
        let code = code_only(&std::fs::read_to_string(&path).unwrap());
        let rel = path.strip_prefix(src()).unwrap().display().to_string();
        let uses = |name: &str| {
            code.match_indices(name).any(|(i, _)| {
                let before = code[..i].chars().next_back();
                let after = code[i + name.len()..].chars().next();
                !before.is_some_and(|c| c.is_alphanumeric() || c == '_' || c == '.')
                    && (after == Some(':') || after == Some(';'))
            })
        };
        if !rel.starts_with("render/") && (uses("wgpu") || uses("egui_wgpu")) {
            wrong.push(format!("{rel} uses wgpu"));
        }
        if !binary.contains(&path) && uses("clap") {
            wrong.push(format!("{rel} uses clap"));
        }
    }
    assert!(wrong.is_empty(), "{wrong:#?}");
}

/// Lines of the function whose signature starts `lines`: from there to the `}` that closes its
/// body; `None` for a declaration without a body (a `;` outside brackets before any `{`).
fn fn_length(lines: &[&str]) -> Option<usize> {
    let (mut braces, mut brackets) = (0i64, 0i64);
    let mut opened = false;
    for (k, line) in lines.iter().enumerate() {
        for c in line.chars() {
            match c {
                '{' => (braces, opened) = (braces + 1, true),
                '}' => braces -= 1,
                '(' | '[' => brackets += 1,
                ')' | ']' => brackets -= 1,
                ';' if !opened && brackets == 0 => return None,
                _ => {}
            }
            if opened && braces == 0 {
                return Some(k + 1);
            }
        }
    }
    None
}

#[test]
fn function_lengths_are_counted_from_signature_to_closing_brace() {
    let f = ["fn f(a: [u8; 2]) -> u8 {", "    if a[0] > 1 { a[1] } else { 0 }", "}", "fn g();"];
    assert_eq!(fn_length(&f), Some(3));
    assert_eq!(fn_length(&f[3..]), None);
}

#[test]
fn no_file_and_no_function_is_too_long() {
    let mut long = Vec::new();
    for path in rust_files(&src()) {
        let text = std::fs::read_to_string(&path).unwrap();
        let code = code_only(before_tests(&text));
        let rel = path.strip_prefix(src()).unwrap().display().to_string();
        let lines: Vec<&str> = code.lines().collect();
        if lines.len() > MAX_FILE_LINES {
            long.push(format!("{rel}: {} lines before its tests", lines.len()));
        }
        for (start, line) in lines.iter().enumerate() {
            let t = line.trim_start();
            let is_fn = ["fn ", "pub fn ", "pub(crate) fn ", "pub(super) fn ", "const fn "]
                .iter()
                .any(|p| t.starts_with(p));
            if !is_fn {
                continue;
            }
            if let Some(len) = fn_length(&lines[start..])
                && len > MAX_FN_LINES
            {
                long.push(format!("{rel}:{}: a function of {len} lines", start + 1));
            }
        }
    }
    assert!(long.is_empty(), "{long:#?}");
}

/// The library's layers, lowest first (docs/design.md "Data flow and module map"): a module uses
/// only modules of the layers below its own.
const LAYERS: &[&[&str]] = &[
    &["io", "canonical", "expression", "texture", "sheet"],
    &["landmarks"],
    &["shape", "generator", "detect", "facemesh", "timeline"],
    &["mesh", "face", "search"],
    &["model"],
    &["dataset"],
    &["aam", "locate"],
    &["plan"],
    &["render"],
    &["export"],
    &["eval", "viewer"],
];

#[test]
fn every_module_uses_only_the_layers_below_it() {
    let layer_of = |m: &str| LAYERS.iter().position(|layer| layer.contains(&m));
    let mut wrong = Vec::new();
    for (module, uses) in module_graph() {
        let Some(own) = layer_of(&module) else {
            wrong.push(format!("{module} is in no layer of LAYERS (place it)"));
            continue;
        };
        for used in uses {
            match layer_of(&used) {
                Some(l) if l < own => {}
                _ => wrong.push(format!("{module} (layer {own}) uses {used}")),
            }
        }
    }
    assert!(wrong.is_empty(), "{wrong:#?}");
}
