//! Reading facefuse's own sources, for the tests that check them (tests/architecture.rs, the
//! coverage test of tests/hardening/): the files, the code without comments and literals, the
//! binary's files.

#![allow(dead_code)] // each test crate that includes this uses part of it

use std::path::{Path, PathBuf};

/// `src/`.
pub fn src() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("src")
}

/// Every `.rs` file under `dir`, sorted.
pub fn rust_files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            out.extend(rust_files(&path));
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
    out.sort();
    out
}

/// The part of a file before its `#[cfg(test)]` module.
pub fn before_tests(text: &str) -> &str {
    text.find("\n#[cfg(test)]").map_or(text, |i| &text[..i])
}

/// The binary's files: `main.rs` and each `mod NAME;` it declares (`NAME.rs` beside it, or the
/// folder `NAME/` with its `mod.rs` and every file under it), sorted.
pub fn binary_files() -> Vec<PathBuf> {
    let main = src().join("main.rs");
    let code = code_only(&std::fs::read_to_string(&main).unwrap());
    let mods = code.lines().filter_map(|l| l.strip_prefix("mod ")?.strip_suffix(';'));
    let mods = mods.filter(|m| m.chars().all(|c| c.is_ascii_alphanumeric() || c == '_'));
    let mut files = Vec::new();
    for m in mods {
        let (file, folder) = (src().join(format!("{m}.rs")), src().join(m));
        if file.is_file() {
            files.push(file);
        } else {
            assert!(folder.join("mod.rs").is_file(), "module {m} of main.rs has no file");
            files.extend(rust_files(&folder));
        }
    }
    files.push(main);
    files.sort();
    files
}

/// The code of a Rust file with comments and the contents of string and char literals blanked
/// (byte for byte, so that positions match the text's; newlines kept).
pub fn code_only(text: &str) -> String {
    let b = text.as_bytes();
    let mut out = b.to_vec();
    let mut i = 0;
    let blank = |out: &mut Vec<u8>, from: usize, to: usize| {
        for c in &mut out[from..to] {
            if *c != b'\n' {
                *c = b' ';
            }
        }
    };
    while i < b.len() {
        if b[i..].starts_with(b"//") {
            let end = b[i..].iter().position(|&c| c == b'\n').map_or(b.len(), |k| i + k);
            blank(&mut out, i, end);
            i = end;
        } else if b[i..].starts_with(b"/*") {
            let end = text[i + 2..].find("*/").map_or(b.len(), |k| i + 2 + k + 2);
            blank(&mut out, i, end);
            i = end;
        } else if b[i] == b'r' && (b.get(i + 1) == Some(&b'"') || b.get(i + 1) == Some(&b'#')) {
            let hashes = b[i + 1..].iter().take_while(|&&c| c == b'#').count();
            if b.get(i + 1 + hashes) != Some(&b'"') {
                i += 1;
                continue;
            }
            let close = format!("\"{}", "#".repeat(hashes));
            let start = i + 2 + hashes;
            let end = text[start..].find(&close).map_or(b.len(), |k| start + k);
            blank(&mut out, start, end);
            i = end + close.len();
        } else if b[i] == b'"' {
            let mut j = i + 1;
            while j < b.len() && b[j] != b'"' {
                j += if b[j] == b'\\' { 2 } else { 1 };
            }
            blank(&mut out, i + 1, j);
            i = j + 1;
        } else if b[i] == b'\'' {
            // A char literal ('x', '\n', '\u{..}'), not a lifetime ('a).
            let end = if b.get(i + 1) == Some(&b'\\') {
                b[i + 2..].iter().position(|&c| c == b'\'').map(|k| i + 2 + k)
            } else {
                let len = text[i + 1..].chars().next().map_or(1, char::len_utf8);
                (b.get(i + 1 + len) == Some(&b'\'')).then_some(i + 1 + len)
            };
            match end {
                Some(end) => {
                    blank(&mut out, i + 1, end);
                    i = end + 1;
                }
                None => i += 1,
            }
        } else {
            i += 1;
        }
    }
    // Only whole comments and literal contents became spaces: still UTF-8.
    String::from_utf8(out).unwrap()
}
