//! Every way a command can fail on what it is given, through the command line: each row of the
//! tables names the error variants it reaches, runs `facefuse`, and checks the exact message (the
//! file and the problem), exit code 1 (2 for clap's usage errors, clap's convention), no panic,
//! nothing written and the inputs left as they were. `coverage.rs` reads the sources and keeps
//! the tables complete: every variant of every error type is named by a row or listed, with the
//! reason, as unreachable from the command line.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests unwrap: a failure is the report

mod commands;
mod coverage;
mod export;
mod fixture;
#[path = "../support/source.rs"]
mod source;

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::Command;

use fixture::Fixture;

/// One way to fail: what it covers, the command, and what the user is told.
#[derive(Clone)]
pub struct Row {
    /// The error variants it reaches, outermost first (`PlanError::Mesh`, `MeshError::Duplicate`;
    /// a struct is named alone, `ImageError`), or a tag: `clap` for a usage error, `bail: …` or
    /// `context: …` for the binary's own messages (which the coverage test matches by the row's
    /// message, not by the tag).
    pub covers: &'static [&'static str],
    /// The arguments after `facefuse`, run in the fixture's folder.
    pub args: Vec<String>,
    /// The message after `error: `, to the end of stderr (or only contained in it, see `exact`).
    pub message: String,
    /// Whether the message is the whole of the last error (`false`: the rest names what varies,
    /// a driver's adapters or a staging folder's random name, and only this part is checked).
    pub exact: bool,
    /// The exit code: 1, or clap's 2 for a usage error.
    pub code: i32,
    /// Environment variables for the run.
    pub env: Vec<(&'static str, String)>,
}

/// A row of exit code 1 whose message is checked whole.
pub fn row(covers: &'static [&'static str], args: &[&str], message: impl Into<String>) -> Row {
    Row {
        covers,
        args: args.iter().map(|a| a.to_string()).collect(),
        message: message.into(),
        exact: true,
        code: 1,
        env: Vec::new(),
    }
}

impl Row {
    /// Only `message` is checked, as a part of stderr.
    pub fn part(self) -> Row {
        Row { exact: false, ..self }
    }

    /// A clap usage error: exit code 2, the message a part of clap's text.
    pub fn usage(self) -> Row {
        Row { exact: false, code: 2, ..self }
    }

    /// With `key=value` in the environment.
    pub fn env(mut self, key: &'static str, value: impl Into<String>) -> Row {
        self.env.push((key, value.into()));
        self
    }
}

/// Every path under the fixture with its size and modification time: a failed run must leave
/// this as it found it (no output, no staging folder, no input touched).
fn listing(f: &Fixture) -> BTreeMap<PathBuf, (u64, std::time::SystemTime)> {
    fn walk(dir: &std::path::Path, out: &mut BTreeMap<PathBuf, (u64, std::time::SystemTime)>) {
        for e in std::fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path();
            let meta = std::fs::symlink_metadata(&p).unwrap();
            if meta.is_dir() {
                // A folder by its presence: a staging folder made and removed inside it moves its
                // time, and that leaves nothing behind.
                out.insert(p.clone(), (0, std::time::UNIX_EPOCH));
                walk(&p, out);
            } else {
                out.insert(p.clone(), (meta.len(), meta.modified().unwrap()));
            }
        }
    }
    let mut out = BTreeMap::new();
    walk(f.root(), &mut out);
    out
}

/// Runs every row in the fixture's folder and checks it; panics with every row that failed.
pub fn check(f: &Fixture, rows: &[Row]) {
    let before = f.snapshot();
    let mut failed = Vec::new();
    for r in rows {
        let listed = listing(f);
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_facefuse"));
        cmd.args(&r.args).current_dir(f.root());
        // No window: the viewer's rows set a display of their own where they need one.
        for key in ["DISPLAY", "WAYLAND_DISPLAY", "WGPU_ADAPTER_NAME", "RUST_LOG"] {
            cmd.env_remove(key);
        }
        for (k, v) in &r.env {
            cmd.env(k, v);
        }
        let o = cmd.output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        let cmdline = format!("facefuse {}", r.args.join(" "));
        let mut problems = Vec::new();
        if o.status.code() != Some(r.code) {
            problems.push(format!("exit code {:?}, expected {}", o.status.code(), r.code));
        }
        let told = if r.exact {
            err.ends_with(&format!("error: {}\n", r.message))
        } else {
            err.contains(r.message.as_str())
        };
        if !told {
            problems.push(format!("expected «{}»", r.message));
        }
        if err.contains("panicked") {
            problems.push("it panicked".into());
        }
        if listing(f) != listed {
            problems.push("it wrote or changed a file".into());
        }
        if !problems.is_empty() {
            failed.push(format!(
                "{:?}: {cmdline}\n  {}\n  stderr: «{}»",
                r.covers,
                problems.join("; "),
                err.trim_end()
            ));
        }
    }
    assert!(
        failed.is_empty(),
        "{} of {} rows failed:\n{}",
        failed.len(),
        rows.len(),
        failed.join("\n")
    );
    assert!(f.snapshot() == before, "an input was changed");
}

#[test]
fn export_refuses_bad_input_naming_the_file_and_the_problem() {
    let f = Fixture::new();
    f.build();
    check(&f, &export::rows());
}

#[test]
fn every_other_command_refuses_bad_input_naming_the_file_and_the_problem() {
    let f = Fixture::new();
    f.build();
    check(&f, &commands::rows());
}

/// Lines and columns in messages count from 1: no row's message (each checked against the real
/// stderr above) names a line or column 0; a problem of a whole file names no line.
#[test]
fn no_message_counts_lines_from_zero() {
    let rows: Vec<Row> = export::rows().into_iter().chain(commands::rows()).collect();
    let lined = rows.iter().filter(|r| r.message.contains("line ")).count();
    assert!(lined >= 3, "only {lined} rows name a line");
    for r in &rows {
        for zero in ["line 0:", "line 0 ", "column 0"] {
            assert!(!r.message.contains(zero), "{:?}: {}", r.args, r.message);
        }
    }
}
