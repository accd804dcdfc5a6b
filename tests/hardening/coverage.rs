//! Keeps the tables complete. It reads the sources: every variant of every error type (each
//! `#[derive(thiserror::Error)]` enum, and each such struct as one), and every message the binary
//! makes itself (`bail!`, `.context`, `.with_context` in `main.rs` and the modules it declares, `commands/` among them).
//! Each variant must be named by a row's `covers` or listed in [`UNREACHABLE`] with the reason;
//! each of the binary's messages must be matched by a row's message or listed in
//! [`UNREACHED_MESSAGES`]. A new variant or message fails this test until it gets a row or a
//! reason.

use std::collections::BTreeSet;

use crate::source::{before_tests, binary_files, code_only, rust_files, src};

/// Variants no command can return from what a user gives it, with the reason. Each is an
/// internal invariant, a failure of the machine (disk, GPU), or a check that an earlier one
/// always makes first.
const UNREACHABLE: &[(&str, &str)] = &[
    (
        "OutputError::Busy",
        "needs a second facefuse writing the same folder at that moment: tests/signals.rs two_exports_into_one_folder_do_not_both_write_it checks it with two real processes",
    ),
    // The machine: a disk that fills or fails while a command writes into the staging folder it
    // has just made, a GPU that is lost or refuses.
    (
        "DatasetError::Write",
        "writes into the staging folder just made; subject ids are checked first (import list: a folder name of at most 255 bytes; CK+: its folders' names), so only the disk can fail it",
    ),
    ("ImportError::Dataset", "wraps DatasetError::Write, above"),
    ("ImportError::Output", "the staging folder's final rename: only the file system can fail it"),
    ("EvalError::Write", "report files written into the staging folder just made"),
    ("EvalError::Json", "report.json is plain numbers and text (serde_json writes NaN as null)"),
    ("ModelFileError::Encode", "a model is plain numbers and text"),
    (
        "ExportError::Render",
        "a renderer that fails mid-sequence: a lost device; a plan's checks and the texture size are refused before the first frame",
    ),
    (
        "ExportError::Video",
        "the H.264 encoder or the MP4 writer refusing a picture: sizes are fitted to H.264's limits first (video::video_size: scaled into 3840×2160, odd sides padded), and a 15×15 photo's face encodes (16×16)",
    ),
    ("VideoError::Encode", "becomes ExportError::Video, above"),
    (
        "VideoError::Io",
        "writing the video into the staging folder just made: only the disk can fail it (it becomes ExportError::Write, which has rows)",
    ),
    ("RenderError::RequestDevice", "an adapter that refuses a device with the downlevel limits"),
    ("RenderError::Wgpu", "a wgpu validation or out-of-memory error: a bug or a full GPU"),
    ("RenderError::Poll", "device lost while waiting"),
    ("RenderError::Map", "device lost while mapping a readback"),
    ("RenderError::MapRange", "a mapped readback of the wrong size: a bug"),
    ("RenderError::MapLost", "a readback whose callback never ran: device lost"),
    (
        "RenderError::TextureSize",
        "needs a GPU adapter (--backend gpu with a photo past its limit; tests/photos.rs checks it on lavapipe); without one, --backend gpu stops at RenderError::NoAdapter, which has rows",
    ),
    // Invariants of what facefuse builds itself.
    ("RenderError::UnsupportedFormat", "the offscreen formats are facefuse's own"),
    ("RenderError::PlanMismatch", "render::check of a plan facefuse built: a bug"),
    (
        "RenderError::NotFinite",
        "render::check of a plan facefuse built from finite, checked landmarks: a bug",
    ),
    (
        "RenderError::EmptyImage",
        "every image comes with landmarks that must lie inside it (FaceFileError::Invalid, DatasetError::Entry), so it has pixels",
    ),
    (
        "EvalError::Render",
        "the CPU reference's check of a plan facefuse built (render::check): a bug",
    ),
    ("RenderError::BadTriangle", "render::check of a mesh facefuse built: a bug"),
    (
        "MeshError::NonFinite",
        "landmarks are refused when not finite on reading (PtsSyntaxError), and shapes built from them stay finite",
    ),
    ("MeshError::VertexCount", "the shapes of a plan are made for its mesh"),
    (
        "MixError::Empty",
        "--mix names one expression at least (clap) and a timeline one keyframe's (TimelineError::Invalid)",
    ),
    ("MixError::TooMany", "MAX_PARTS is every expression, and --mix and timelines name each once"),
    ("MixError::NotOneTarget", "export builds every part of a mix for one target"),
    (
        "MixError::Weights",
        "--mix and timelines check each intensity in [0, 1] (clap, TimelineError::Invalid); frames scale them by φ ≤ 1",
    ),
    ("ExpressionError::ParamCount", "training parameters come from one shape model"),
    ("ExpressionError::NonFinite", "training parameters of finite, checked shapes"),
    ("ExpressionError::TargetParamCount", "a target's parameters come from the model's own fit"),
    (
        "ExpressionError::SizeMismatch",
        "a model file's coefficient lengths are checked first (ModelFileError::SizeMismatch)",
    ),
    (
        "ModelError::Expression",
        "wraps the ExpressionError variants above; TooFewSubjects only leaves an expression out (ModelError::NoExpression when none is left)",
    ),
    ("ShapeError::NoShapes", "training has a subject at least (Dataset::load, the importers)"),
    (
        "ShapeError::InvalidShape",
        "training shapes are checked first (ModelError's checks, and the dataset loader before them)",
    ),
    (
        "ShapeError::Invalid",
        "a target is checked when read (face::read, the dataset loader) before the model fits it",
    ),
    ("ShapeError::DegenerateMean", "GPA of checked, non-degenerate faces"),
    (
        "ShapeError::NoConvergence",
        "an SVD or eigen-decomposition of finite data that does not converge",
    ),
    (
        "ShapeError::ParamCount",
        "parameters come from the model itself; a model file's lengths are checked first",
    ),
    (
        "ShapeError::NonFiniteParam",
        "JSON holds no NaN or infinity, and a model file's parameters are checked on load",
    ),
    (
        "ShapeError::SizeMismatch",
        "a model file's lengths are checked first (ModelFileError::SizeMismatch)",
    ),
    (
        "ShapeProblem::NonFinite",
        "the readers refuse a coordinate that is not finite first (PtsSyntaxError)",
    ),
    (
        "ShapeProblem::PointCount",
        "the dataset loader checks the point count of every face first (DatasetError::Entry)",
    ),
    (
        "SelectError::NoCandidates",
        "an expression is in a model only with 3 subjects or more (checked on loading a file too), so one besides the target always remains",
    ),
    ("SelectError::ParamCount", "a model file's parameter lengths are checked on load"),
    ("SelectError::NonFiniteTarget", "the fit of finite landmarks inside an image"),
    ("SelectError::ZeroK", "k is facefuse's own constant"),
    ("ModelError::Select", "wraps the SelectError variants above"),
    (
        "ModelError::NoSubjects",
        "Dataset::load and the importers refuse a dataset without subjects; eval's folds leave each a training subject",
    ),
    (
        "ModelError::EmptyId",
        "Dataset::load refuses an empty id (DatasetError::Entry); CK+ ids are folder names",
    ),
    (
        "ModelError::DuplicateSubject",
        "Dataset::load refuses a repeated id (DatasetError::DuplicateId)",
    ),
    (
        "ModelError::MixedPointCounts",
        "Dataset::load checks every face's point count (DatasetError::Entry); CK+ faces have 68",
    ),
    ("ModelError::NonFinite", "the readers refuse a coordinate that is not finite"),
    (
        "ModelError::DegenerateShape",
        "Dataset::load and the importers refuse a degenerate face first, naming its file (DatasetError::Entry, ImportError::Row)",
    ),
    (
        "ModelError::NotTrained",
        "export refuses an expression the model lacks before planning (its 'has no … faces' message), and the viewer offers only the model's",
    ),
    (
        "PlanError::Model",
        "wraps the ModelError variants a plan meets (NotTrained, Select, Shape::Invalid), all above",
    ),
    (
        "AamError::Options",
        "the appearance model's options are facefuse's defaults; no option sets them",
    ),
    (
        "EvalError::Aam",
        "what fails a fold's appearance model fails earlier for the whole dataset: its images (EvalError::Image), its mean shape (EvalError::Subject); a fold's shape model needs 3 subjects, more than the 2 faces the appearance model needs",
    ),
    (
        "EvalError::Dataset",
        "a conversion for library callers: facefuse eval opens the dataset itself (commands/eval.rs), so its errors reach the user as DatasetError, which has rows",
    ),
    (
        "EvalError::Output",
        "as EvalError::Dataset: the report folder is staged by commands/eval.rs (OutputError rows)",
    ),
    (
        "LocateError::NoProfiles",
        "the binary checks a model file for profiles first and names the file (its 'has no profiles' message, which has a row); the built-in model always has them",
    ),
    (
        "LocateError::NotIbug68",
        "as LocateError::NoProfiles: the binary checks the model's point count first, naming the file",
    ),
    (
        "LocateError::Net",
        "wraps NetError, below: the face mesh's networks are compiled in and tests/facemesh.rs runs them",
    ),
    (
        "NetError",
        "the networks are embedded ONNX files that tests/facemesh.rs loads and runs against LiteRT's outputs; only a damaged build fails them",
    ),
    (
        "LocateError::Fit",
        "the search starts from the mean shape placed in a detector box at least 32 pixels wide, which has extent, and every step's shape is the model's",
    ),
    (
        "LearnError::NotIbug68",
        "facefuse train learns profiles only for 68-point datasets and says so (commands/train.rs); the built-in faces have 68",
    ),
    ("LearnError::Train", "training on the built-in faces, which always trains"),
    (
        "LearnError::Embedded",
        "the built-in profiles are compiled in, and tests/locate.rs reads them on every run",
    ),
    (
        "ViewerError::Run",
        "a screenshot that cannot be written, in an open window (tests/viewer.rs runs the window)",
    ),
];

/// The binary's own messages (their text up to the first placeholder) that no input reaches.
const UNREACHED_MESSAGES: &[(&str, &str)] = &[
    (
        "writing the video {}",
        "moving the finished video to --video FILE, whose folder is checked before anything renders: a rename, or a copy onto another file system; only the disk can fail it",
    ),
    (
        "cannot synthesize the face found in {}",
        "needs a photo the face mesh sees turned past 50°; the generator draws no face past 45° (tests/facemesh.rs a_turn_past_the_limit_is_refused_by_the_mesh_pose checks the message it wraps)",
    ),
    (
        "model file {} has {points}-point faces; landmarks are found with 68-point models only",
        "needs a model trained on a dataset of another landmark scheme; every dataset facefuse writes or imports has 68 points",
    ),
    (
        "{failed} of the slice's {} targets failed (their errors are in {}); a rerun retries them and skips the complete ones",
        "a slice that ran has written its batch folder and results log, which the rows' nothing-written check forbids: tests/export_scale.rs a_killed_slice_resumes_and_a_failed_target_does_not_stop_it checks the message",
    ),
    (
        "output folder {} holds a batch exported with other options than this run's (its record: {}); run every slice with the same options, or give a new --out",
        "needs a batch a slice has started (written): tests/export_scale.rs sharded_slices_add_up_to_the_unsharded_batch checks it",
    ),
    (
        "reading output folder {}",
        "an --out that exists but cannot be listed: root lists every folder",
    ),
    (
        "reading the batch record {}",
        "batch.json is written whole (a temporary file persisted without clobbering) by facefuse itself",
    ),
    (
        "cannot clear {}",
        "a target's partial folder inside the batch folder facefuse made: only the disk can fail it",
    ),
    (
        "moving {} into place",
        "a rename inside the batch folder facefuse made: only the disk can fail it",
    ),
    ("removing {}", "as above"),
    (
        "the export wrote no video",
        "an export of one sequence with --video writes its video, or fails before (an invariant)",
    ),
    (
        "reading targets folder {}",
        "a folder that exists but cannot be listed (no read permission): these tests may run as root, who lists every folder",
    ),
    (
        "the dataset has no subjects",
        "Dataset::load and the CK+ reader refuse a dataset without subjects first",
    ),
    ("writing a benchmark frame", "bench writes into a temporary folder of its own"),
    ("writing benchmark frames", "as above"),
    (
        "writing the CK+ tree",
        "synth --layout ckplus writes into the staging folder it has just made",
    ),
];

/// Row tags that name no variant: clap's usage errors, and the bare `facefuse` without a display.
const TAGS: [&str; 4] = ["clap", "bail", "context", "bare facefuse"];

/// The index just past the bracket group that opens at `open` (`(`, `[` or `{`).
fn group_end(code: &[u8], open: usize) -> usize {
    let mut depth = 0i64;
    for (k, &c) in code.iter().enumerate().skip(open) {
        match c {
            b'(' | b'[' | b'{' => depth += 1,
            b')' | b']' | b'}' => {
                depth -= 1;
                if depth == 0 {
                    return k + 1;
                }
            }
            _ => {}
        }
    }
    code.len()
}

fn skip_space(code: &[u8], mut i: usize) -> usize {
    while i < code.len() && code[i].is_ascii_whitespace() {
        i += 1;
    }
    i
}

fn ident(code: &[u8], i: usize) -> &str {
    let end = (i..code.len()).find(|&k| !(code[k].is_ascii_alphanumeric() || code[k] == b'_'));
    std::str::from_utf8(&code[i..end.unwrap_or(code.len())]).unwrap()
}

/// The variants of the enum body `body` (between its braces): the identifier that starts each
/// comma-separated item at depth 0, attributes skipped.
fn variants(body: &[u8]) -> Vec<String> {
    let mut out = Vec::new();
    let mut i = 0;
    let mut expect = true;
    while i < body.len() {
        let c = body[i];
        if c == b'#' {
            i = group_end(body, i + 1);
        } else if c == b'(' || c == b'[' || c == b'{' {
            i = group_end(body, i);
        } else if c == b',' {
            expect = true;
            i += 1;
        } else if expect && c.is_ascii_alphabetic() {
            let name = ident(body, i);
            out.push(name.to_string());
            i += name.len();
            expect = false;
        } else {
            i += 1;
        }
    }
    out
}

/// Every error variant in the sources: `Type::Variant` for each enum deriving `thiserror::Error`,
/// `Type` for each such struct.
pub fn error_variants() -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    for path in rust_files(&src()) {
        let text = std::fs::read_to_string(&path).unwrap();
        let as_text = code_only(before_tests(&text));
        let code = as_text.as_bytes();
        let mut from = 0;
        while let Some(k) = as_text[from..].find("#[derive(") {
            let at = from + k;
            let end = group_end(code, at + 1);
            from = end;
            if !as_text[at..end].contains("thiserror::Error") {
                continue;
            }
            // Past further attributes and the visibility to `enum Name` or `struct Name`.
            let mut i = skip_space(code, end);
            while code[i] == b'#' {
                i = skip_space(code, group_end(code, i + 1));
            }
            if as_text[i..].starts_with("pub") {
                i += 3;
                if code[i] == b'(' {
                    i = group_end(code, i);
                }
                i = skip_space(code, i);
            }
            let kind = ident(code, i);
            let name = ident(code, skip_space(code, i + kind.len()));
            match kind {
                "struct" => {
                    out.insert(name.to_string());
                }
                "enum" => {
                    let open = i + as_text[i..].find('{').unwrap();
                    let body = &code[open + 1..group_end(code, open) - 1];
                    for v in variants(body) {
                        out.insert(format!("{name}::{v}"));
                    }
                }
                other => panic!("{}: derive(thiserror::Error) on '{other}'", path.display()),
            }
        }
    }
    out
}

/// The binary's own messages: the text of the first string literal after each `bail!(`,
/// `.context(` and `.with_context(` in [`binary_files`], escapes resolved.
pub fn binary_messages() -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    for path in binary_files() {
        let text = std::fs::read_to_string(&path).unwrap();
        let text = before_tests(&text);
        let code = code_only(text);
        for call in ["bail!(", ".context(", ".with_context("] {
            for (at, _) in code.match_indices(call) {
                let quote = at + code[at..].find('"').unwrap();
                let end = quote + 1 + code[quote + 1..].find('"').unwrap();
                out.insert(unescape(&text[quote + 1..end]));
            }
        }
    }
    out
}

/// A literal's text as Rust reads it: `\` and a line break drop the break and the next line's
/// indent; `\"`, `\\` and `{{ }}` stand for themselves.
fn unescape(literal: &str) -> String {
    let mut out = String::new();
    let mut chars = literal.chars().peekable();
    while let Some(c) = chars.next() {
        match c {
            '\\' => match chars.next() {
                Some('\n') => {
                    while chars.peek().is_some_and(|c| c.is_whitespace()) {
                        chars.next();
                    }
                }
                Some('n') => out.push('\n'),
                Some(other) => out.push(other),
                None => {}
            },
            _ => out.push(c),
        }
    }
    out.replace("{{", "{").replace("}}", "}")
}

/// Whether `message` reads as `template` with its `{…}` placeholders filled in.
pub fn matches(template: &str, message: &str) -> bool {
    let mut parts = Vec::new();
    let mut rest = template;
    while let Some(open) = rest.find('{') {
        parts.push(&rest[..open]);
        rest = rest[open..].find('}').map_or("", |close| &rest[open + close + 1..]);
    }
    parts.push(rest);
    let mut at = 0;
    for (k, part) in parts.iter().enumerate() {
        match message[at..].find(part) {
            Some(i) if k > 0 || i == 0 => at += i + part.len(),
            _ => return false,
        }
    }
    true
}

#[test]
fn the_source_reader_finds_variants_structs_and_messages() {
    let source = r#"#[derive(Debug, thiserror::Error)]
pub enum E {
    /// x, y (a bracket in a comment
    #[error("a (b, {c}")]
    A { c: u8 },
    #[error(transparent)]
    B(#[from] X),
    C,
}
let s = '}'; fn f<'a>() {}"#;
    let text = code_only(source);
    assert_eq!(text.len(), source.len());
    let open = text.find('{').unwrap();
    let body = &text.as_bytes()[open + 1..group_end(text.as_bytes(), open) - 1];
    assert_eq!(variants(body), ["A", "B", "C"]);
    assert_eq!(unescape("a \\\n     b {{x}} \\\"c\\\""), "a b {x} \"c\"");
    assert!(matches("targets list {}:{}: expected '{line}'", "targets list a.txt:2: expected 'x'"));
    assert!(!matches("targets list {} names no targets", "targets list a.txt:2: expected 'x'"));
    let found = error_variants();
    for v in ["ImageError", "PlanError::Mesh", "ModelFileError::InFile", "ShapeProblem::Degenerate"]
    {
        assert!(found.contains(v), "{v} in {found:#?}");
    }
    assert!(binary_messages().contains("--subjects must be at least 1"));
}

/// Every error variant has a row or a reason, and every name in the rows and the list is one.
#[test]
fn every_error_variant_has_a_row_or_a_reason() {
    let rows: Vec<crate::Row> = [crate::export::rows(), crate::commands::rows()].concat();
    let variants = error_variants();
    let named: BTreeSet<&str> = rows.iter().flat_map(|r| r.covers.iter().copied()).collect();
    let unreachable: BTreeSet<&str> = UNREACHABLE.iter().map(|(v, _)| *v).collect();
    let missing: Vec<&String> = variants
        .iter()
        .filter(|v| !named.contains(v.as_str()) && !unreachable.contains(v.as_str()))
        .collect();
    assert!(
        missing.is_empty(),
        "error variants with no row in tests/hardening/ and no reason in UNREACHABLE: {missing:#?}"
    );
    let unknown: Vec<&&str> = named
        .iter()
        .chain(&unreachable)
        .filter(|n| !variants.contains(**n) && !TAGS.iter().any(|t| n.starts_with(t)))
        .collect();
    assert!(unknown.is_empty(), "names that are no error variant in src/: {unknown:#?}");
    let both: Vec<&&str> = unreachable.intersection(&named).collect();
    assert!(both.is_empty(), "listed as unreachable, yet a row reaches them: {both:#?}");
    println!(
        "{} rows reach {} of the {} error variants; {} are listed as unreachable",
        rows.len(),
        variants.iter().filter(|v| named.contains(v.as_str())).count(),
        variants.len(),
        unreachable.len()
    );

    let messages = binary_messages();
    let unreached: BTreeSet<&str> = UNREACHED_MESSAGES.iter().map(|(m, _)| *m).collect();
    let missing: Vec<&String> = messages
        .iter()
        .filter(|m| !rows.iter().any(|r| matches(m, &r.message)) && !unreached.contains(m.as_str()))
        .collect();
    assert!(
        missing.is_empty(),
        "the binary's messages that no row's message matches and UNREACHED_MESSAGES does not list: {missing:#?}"
    );
    println!(
        "{} of the binary's {} own messages are matched by a row; {} are listed as unreached",
        messages.len() - unreached.len(),
        messages.len(),
        unreached.len()
    );
    let stale: Vec<&&str> = unreached.iter().filter(|m| !messages.contains(**m)).collect();
    assert!(stale.is_empty(), "UNREACHED_MESSAGES that the binary no longer makes: {stale:#?}");
}
