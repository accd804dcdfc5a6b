//! Every command but export: synth, train, inspect (landmarks, datasets, models), import, eval,
//! bench, and the viewer's view and demo.

use facefuse::expression::Expression;
use facefuse::viewer::headless_hint;

use crate::{Row, row};

/// A display no X server answers on: the viewer gets past its "no display" check and reads its
/// files, and only its window fails.
const NO_SERVER: &str = ":4711";

/// ModelError::NoExpression's reasons for `n` subjects of the six basic expressions each.
fn too_few(n: usize) -> String {
    let reason = |e: &Expression| {
        format!(
            "{e}: {n} training subjects have both neutral and {e} shapes; at least 3 are needed"
        )
    };
    Expression::ALL.iter().map(reason).collect::<Vec<_>>().join("; ")
}

/// The rows.
pub fn rows() -> Vec<Row> {
    let mut rows = synth_and_train();
    rows.extend(datasets());
    rows.extend(inspect());
    rows.extend(import());
    rows.extend(eval_bench_view());
    rows.extend(landmarks());
    rows
}

/// `facefuse landmarks`, and the targets given without landmarks that other commands fit.
fn landmarks() -> Vec<Row> {
    vec![
        row(
            &["bail: landmark file"],
            &["landmarks", "face.png", "--out", "face.txt"],
            "landmark file face.txt must end in .pts or .json",
        ),
        row(
            &["bail: landmark file"],
            &["landmarks", "face.png"],
            "landmark file face.pts exists (pass --force to replace it)",
        ),
        row(
            &["ImageError"],
            &["landmarks", "notes.png", "--out", "n.pts"],
            "image notes.png: cannot decode (truncated, or not an image): Format error decoding Png: Invalid PNG signature.",
        ),
        row(&["LocateError::NoFace"], &["landmarks", "wall.png"], "no face found in wall.png"),
        row(
            &["LocateError::NoSuchFace"],
            &["landmarks", "face.png", "--out", "f.pts", "--face", "2", "--model", "model.json"],
            "face.png has 1 face(s); there is no face 2",
        ),
        row(
            &["LocateError::TooSmall"],
            &["landmarks", "tiny.png", "--model", "model.json", "--finder", "asm"],
            "the face in tiny.png is 30 pixels wide; landmarks need a face at least 32 pixels wide (a larger or closer photo)",
        ),
        row(
            &["bail: model file"],
            &[
                "landmarks",
                "face.png",
                "--out",
                "f.pts",
                "--model",
                "model-v1.json",
                "--finder",
                "asm",
            ],
            "model file model-v1.json has no profiles for the landmark search (--finder asm); retrain it with `facefuse train --out model-v1.json` (add the --dataset it was trained on)",
        ),
        row(
            &["LocateError::NoFace"],
            &["export", "--target", "wall.png", "--out", "x", "--model", "model.json"],
            "no face found in wall.png",
        ),
        row(
            &["LocateError::NoFace"],
            &["view", "--target", "wall.png", "--model", "model.json"],
            "no face found in wall.png",
        )
        .env("DISPLAY", NO_SERVER),
        row(
            &["context: writing the landmarks of", "LandmarkError::Write"],
            &["landmarks", "face.png", "--out", "missing/f.pts", "--model", "model.json"],
            "writing the landmarks of face.png: cannot write landmarks missing/f.pts: No such file or directory (os error 2)",
        ),
        row(
            &["LearnError::Image", "ImageError"],
            &["train", "--dataset", "ds/cut-images.json", "--out", "m.json"],
            "learning profiles: image ds/cut.png: cannot decode (truncated, or not an image): unexpected end of file",
        ),
        row(
            &["LearnError::NoBoxes"],
            &["train", "--dataset", "ds/faceless.json", "--out", "m.json"],
            "the face detector found none of the neutral faces of ds; no placement can be learnt",
        ),
    ]
}

fn synth_and_train() -> Vec<Row> {
    vec![
        row(
            &["clap"],
            &["synth", "--out", "x", "--intensities", "1.5"],
            "is not strictly between 0 and 1",
        )
        .usage(),
        row(
            &["clap"],
            &["synth", "--out", "x", "--layout", "ckplus", "--raw"],
            "cannot be used with",
        )
        .usage(),
        row(
            &["bail: --subjects must be at least 1"],
            &["synth", "--out", "x", "--subjects", "0"],
            "--subjects must be at least 1",
        ),
        row(
            &["bail: --subjects must be at least 1"],
            &["synth", "--out", "x", "--layout", "ckplus", "--subjects", "0"],
            "--subjects must be at least 1",
        ),
        row(
            &["bail: sheet"],
            &["synth", "--out", "x", "--subjects", "1", "--sheet", "sheet.png"],
            "sheet sheet.png exists (pass --force to replace it)",
        ),
        row(
            &["bail: --layout ckplus writes whole sequences"],
            &["synth", "--out", "x", "--layout", "ckplus", "--sheet", "s.png"],
            "--layout ckplus writes whole sequences of 640×490 posed frames: --raw, --yaw, --size, \
             --intensities, --intensity-subjects and --sheet do not apply",
        ),
        row(
            &["OutputError::NotEmpty"],
            &["synth", "--out", "ds", "--subjects", "1"],
            "output folder ds exists and is not empty (pass --force to replace it)",
        ),
        row(
            &["context: writing sheet"],
            &["synth", "--out", "x", "--subjects", "1", "--sheet", "missing/sheet.png"],
            "writing sheet missing/sheet.png: No such file or directory (os error 2)",
        ),
        row(
            &["bail: model file"],
            &["train", "--out", "model.json"],
            "model file model.json exists (pass --force to replace it)",
        ),
        row(
            &["context: writing model", "ModelFileError::Write"],
            &["train", "--dataset", "ds", "--out", "missing/model.json"],
            "cannot write model file missing/model.json: No such file or directory (os error 2)",
        ),
        row(
            &["context: training on", "ModelError::Shape", "ShapeError::VarianceOutOfRange"],
            &["train", "--dataset", "ds", "--out", "m.json", "--variance", "1.5"],
            "training on ds: explained-variance fraction 1.5 is outside (0, 1]",
        ),
        row(
            &["context: training on", "ModelError::Shape", "ShapeError::TooManyModes"],
            &["train", "--dataset", "ds", "--out", "m.json", "--modes", "500"],
            "training on ds: 500 modes requested, but shapes of 68 points have only 136",
        ),
        row(
            &[
                "context: training on",
                "ModelError::NoExpression",
                "ExpressionError::TooFewSubjects",
            ],
            &["train", "--dataset", "ds/two.json", "--out", "m.json"],
            format!("training on ds: no expression can be trained: {}", too_few(2)),
        ),
    ]
}

/// A dataset's manifest and entries, as every command that takes `--dataset` reads them.
fn datasets() -> Vec<Row> {
    let train = |covers: &'static [&'static str], manifest: &str, message: &str| {
        row(covers, &["train", "--dataset", manifest, "--out", "m.json"], message)
    };
    vec![
        train(
            &["DatasetError::ReadManifest"],
            "emptydir",
            "cannot read dataset manifest emptydir/manifest.json: No such file or directory (os error 2)",
        ),
        train(
            &["DatasetError::Manifest"],
            "ds/cut.json",
            "dataset manifest ds/cut.json: not valid JSON: EOF while parsing a value at line 70 column 2",
        ),
        train(
            &["DatasetError::Manifest"],
            "ds/format.json",
            "dataset manifest ds/format.json: format is Some(\"facefuse-datasets\"), expected \"facefuse-dataset\"",
        ),
        train(
            &["DatasetError::Manifest"],
            "ds/version.json",
            "dataset manifest ds/version.json: unsupported version Some(9) (this build reads 1)",
        ),
        train(
            &["DatasetError::Manifest"],
            "ds/structure.json",
            "dataset manifest ds/structure.json: invalid type: string \"s000/neutral.png\", expected struct FaceEntry",
        ),
        train(
            &["DatasetError::Manifest"],
            "ds/no-subjects.json",
            "dataset manifest ds/no-subjects.json: the dataset has no subjects",
        ),
        train(
            &["DatasetError::DuplicateId"],
            "ds/dup-id.json",
            "dataset ds: subject id 's000' appears more than once",
        ),
        train(
            &["DatasetError::Entry"],
            "ds/empty-id.json",
            "dataset ds: subject ' ': the subject id is empty",
        ),
        train(
            &["DatasetError::Entry", "UnknownExpression"],
            "ds/joy.json",
            "dataset ds: subject 's000': unknown expression 'joy' (expected one of: anger, disgust, fear, happy, sadness, surprise, contempt)",
        ),
        train(
            &["DatasetError::Entry"],
            "ds/phi.json",
            "dataset ds: subject 's000': happy intensity 1.5 is outside (0, 1) for s000/happy.png",
        ),
        train(
            &["DatasetError::Entry"],
            "ds/escape.json",
            "dataset ds: subject 's000': path '../face.png' leaves the dataset folder (absolute or with '..')",
        ),
        train(
            &["DatasetError::Entry", "LandmarkError::Read"],
            "ds/no-landmarks.json",
            "dataset ds: subject 's000': cannot read landmarks ds/s000/missing.pts: No such file or directory (os error 2)",
        ),
        train(
            &["DatasetError::Entry"],
            "ds/count.json",
            "dataset ds: subject 's001': ds/short.pts has 67 points, but ds/s000/neutral.pts has 68; every face of a dataset needs the same count",
        ),
        train(
            &["DatasetError::Entry", "NotIbug68"],
            "ds/scheme.json",
            "dataset ds: subject 's000': ds/short.pts: the ibug68 landmark scheme needs the iBUG 68-point scheme, but the shape has 67 points",
        ),
        train(
            &["DatasetError::Entry"],
            "ds/outside.json",
            "dataset ds: subject 's000': ds/outside.pts: point 2 (899, 899) lies outside the 256×256 image",
        ),
        train(
            &["DatasetError::Entry", "ImageError"],
            "ds/not-an-image.json",
            "dataset ds: subject 's000': image ds/notes.png: Format error decoding Png: Invalid PNG signature.",
        ),
        train(
            &["DatasetError::Entry", "ShapeProblem::Degenerate", "Degeneracy::Collinear"],
            "ds/collinear.json",
            "dataset ds: subject 's001': ds/collinear.pts: the face is degenerate: all its points are collinear (thickness ratio 0.0e0 < 1e-4)",
        ),
        train(
            &["DatasetError::Entry", "ShapeProblem::Degenerate", "Degeneracy::TooFewPoints"],
            "ds/two-points.json",
            "dataset ds: subject 's000': ds/s000/neutral.2.pts: the face is degenerate: it has 2 points, at least 3 are needed",
        ),
        train(
            &["DatasetError::Entry"],
            "ds/raw.json",
            "dataset ds: subject 's000': ds/eyes.pts: the eye centres coincide, so the face cannot be normalized",
        ),
        train(
            &["DatasetError::Import", "ImportError::Source"],
            "ck-half",
            "ck-half: the CK+ tree has no Landmarks/ folder",
        ),
    ]
}

/// `facefuse inspect`: a file is read as what it says it is (a model or dataset by its format
/// tag, landmarks by the extension .pts or .json), and refused as that.
fn inspect() -> Vec<Row> {
    let inspect = |covers: &'static [&'static str], path: &str, message: &str| {
        row(covers, &["inspect", path], message)
    };
    vec![
        inspect(
            &["ModelFileError::InFile", "ModelFileError::Truncated"],
            "model-cut.json",
            "model-cut.json: model file is truncated: the JSON ends early (line 76, column 4)",
        ),
        inspect(
            &["ModelFileError::InFile", "ModelFileError::Truncated"],
            "model-cut.txt",
            "model-cut.txt: model file is truncated: the JSON ends early (line 76, column 4)",
        ),
        inspect(
            &["ModelFileError::InFile", "ModelFileError::Corrupt"],
            "model-corrupt.json",
            "model-corrupt.json: model file is not valid JSON at line 76, column 5: expected value",
        ),
        inspect(
            &["LandmarkError::Json"],
            "model-untagged.json",
            "landmarks model-untagged.json: not valid JSON: EOF while parsing a string at line 2 column 3",
        ),
        inspect(
            &["DatasetError::Manifest"],
            "ds/cut.json",
            "dataset manifest ds/cut.json: not valid JSON: EOF while parsing a value at line 70 column 2",
        ),
        inspect(
            &["DatasetError::ReadManifest"],
            "emptydir",
            "cannot read dataset manifest emptydir/manifest.json: No such file or directory (os error 2)",
        ),
        inspect(
            &["LandmarkError::Read"],
            "missing.pts",
            "cannot read landmarks missing.pts: No such file or directory (os error 2)",
        ),
        inspect(
            &["LandmarkError::Pts", "PtsSyntaxError"],
            "nan.pts",
            "landmarks nan.pts: line 7: x coordinate 'NaN' is not finite",
        ),
        inspect(
            &["LandmarkError::UnknownFormat"],
            "face.txt",
            "landmarks face.txt: unknown landmark format (expected a .pts or .json file)",
        ),
    ]
}

/// `facefuse import ckplus` and `facefuse import list`.
fn import() -> Vec<Row> {
    let list = |covers: &'static [&'static str], listing: &str, message: &str| {
        row(covers, &["import", "list", listing, "--out", "imported"], message)
    };
    vec![
        row(
            &["ImportError::Source"],
            &["import", "ckplus", "ck-none", "--out", "imported"],
            "ck-none: not a CK+ tree: it has no cohn-kanade-images/ folder (expected cohn-kanade-images/, Landmarks/ and Emotion/)",
        ),
        row(
            &["ImportError::Empty", "CkSyntaxError"],
            &["import", "ckplus", "ck-bad", "--out", "imported"],
            "ck-bad: nothing to import (4 left out; the first: ck-bad/Landmarks/S005/001/S005_001_00000001_landmarks.txt: line 1: expected two coordinates 'x y', found '1.0 2.0 3.0')",
        ),
        row(
            &["ImportError::Source"],
            &["import", "ckplus", "ck-half", "--out", "imported"],
            "ck-half: the CK+ tree has no Landmarks/ folder",
        ),
        row(
            &["ImportError::Empty"],
            &["import", "ckplus", "ck-empty", "--out", "imported"],
            "ck-empty: nothing to import (1 left out; the first: ck-empty/cohn-kanade-images/S005: no usable labelled sequence; the subject is left out)",
        ),
        row(
            &["OutputError::NotEmpty"],
            &["import", "list", "list-cut.csv", "--out", "ds"],
            "output folder ds exists and is not empty (pass --force to replace it)",
        ),
        list(
            &["ImportError::Source"],
            "list.txt",
            "list.txt: unknown listing format (expected a .csv or .json file)",
        ),
        list(
            &["ImportError::Source"],
            "missing.csv",
            "missing.csv: cannot read the listing (No such file or directory (os error 2))",
        ),
        list(
            &["ImportError::Source"],
            "list-bad.json",
            "list-bad.json: not valid JSON: EOF while parsing a value at line 1 column 15",
        ),
        list(
            &["ImportError::Source"],
            "list-object.json",
            "list-object.json: expected a JSON array of records",
        ),
        list(
            &["ImportError::Source"],
            "list-empty.json",
            "list-empty.json: the listing has no records",
        ),
        list(
            &["ImportError::Row"],
            "list-header.csv",
            "list-header.csv: header (line 1): missing column 'intensity' (the header must name subject,expression,intensity,image,landmarks)",
        ),
        list(
            &["ImportError::Row"],
            "list-fields.csv",
            "list-fields.csv: row 2 (line 3): 4 fields, but the header has 5",
        ),
        list(
            &["ImportError::Row"],
            "list-intensity.csv",
            "list-intensity.csv: row 2 (line 3): intensity 'high' is not a number",
        ),
        list(
            &["ImportError::Row"],
            "list-no-image.csv",
            "list-no-image.csv: row 2 (line 3): the image column is empty",
        ),
        list(
            &["ImportError::Row"],
            "list-field.json",
            "list-field.json: row 1: unknown field `mood`, expected one of `subject`, `expression`, `intensity`, `image`, `landmarks`",
        ),
        list(
            &["ImportError::Row"],
            "list-id.csv",
            "list-id.csv: row 1 (line 2): subject 'an/na' cannot be a folder name (no '/', '\\', control characters, '.' or '..')",
        ),
        list(
            &["ImportError::Row", "UnknownExpression"],
            "list-joy.csv",
            "list-joy.csv: row 2 (line 3): unknown expression 'joy' (expected one of: anger, disgust, fear, happy, sadness, surprise, contempt), or neutral",
        ),
        list(
            &["ImportError::Row"],
            "list-phi.csv",
            "list-phi.csv: row 2 (line 3): intensity 2 is outside [0, 1]",
        ),
        list(
            &["ImportError::Row"],
            "list-neutral-phi.csv",
            "list-neutral-phi.csv: row 1 (line 2): a neutral face has intensity 0, not 0.5",
        ),
        list(
            &["ImportError::Row", "LandmarkError::Read"],
            "list-landmarks.csv",
            "list-landmarks.csv: row 2 (line 3): cannot read landmarks missing.pts: No such file or directory (os error 2)",
        ),
        list(
            &["ImportError::Row", "ImageError"],
            "list-image.csv",
            "list-image.csv: row 2 (line 3): image missing.png: cannot open: No such file or directory (os error 2)",
        ),
        list(
            &["ImportError::Row"],
            "list-outside.csv",
            "list-outside.csv: row 2 (line 3): landmarks outside.pts: point 2 (899, 899) lies outside the 256×256 image face.png (the landmarks do not fit the image's size)",
        ),
        list(
            &["ImportError::Row"],
            "list-short.csv",
            "list-short.csv: row 2 (line 3): landmarks short.pts: 67 points, but a face needs the 68 of the iBUG scheme",
        ),
        list(
            &["ImportError::Row"],
            "list-twice.csv",
            "list-twice.csv: row 3 (line 4): subject 'anna' already has a neutral face (row 1 (line 2))",
        ),
        list(
            &["ImportError::Source"],
            "list-no-neutral.csv",
            "list-no-neutral.csv: subject 'anna' has no neutral face (a record with expression neutral or intensity 0)",
        ),
        list(
            &["ImportError::Empty"],
            "list-cut.csv",
            "list-cut.csv: nothing to import (1 left out; the first: truncated.png: cannot decode (truncated, or not an image): unexpected end of file; subject anna is left out: it is its neutral face)",
        ),
        list(
            &["ImportError::Row"],
            "list-long.csv",
            &format!(
                "list-long.csv: row 1 (line 2): subject '{}' is too long for a folder name (300 bytes, at most 255)",
                "a".repeat(300)
            ),
        ),
        list(
            &["ImportError::Row", "ShapeProblem::Degenerate", "Degeneracy::Collinear"],
            "list-collinear.csv",
            "list-collinear.csv: row 1 (line 2): landmarks collinear.pts: the face is degenerate: all its points are collinear (thickness ratio 0.0e0 < 1e-4)",
        ),
        list(
            &["ImportError::Row"],
            "list-eyes.csv",
            "list-eyes.csv: row 1 (line 2): landmarks eyes.pts: the eye centres coincide, so the face cannot be normalized",
        ),
    ]
}

fn eval_bench_view() -> Vec<Row> {
    let eval = |covers: &'static [&'static str], args: &[&str], message: &str| {
        row(covers, &[&["eval"], args, &["--out", "report"]].concat(), message)
    };
    let shown = |covers: &'static [&'static str], args: &[&str], message: &str| {
        row(covers, args, message).env("DISPLAY", NO_SERVER)
    };
    vec![
        eval(
            &["EvalError::Folds"],
            &["--folds", "1"],
            "cannot make 1 folds of 80 subjects (need 2 ≤ folds ≤ subjects)",
        ),
        eval(
            &["EvalError::Folds"],
            &["--dataset", "ds", "--folds", "5"],
            "cannot make 5 folds of 4 subjects (need 2 ≤ folds ≤ subjects)",
        ),
        eval(
            &["EvalError::NothingToMeasure"],
            &["--dataset", "ds/no-expressions.json", "--folds", "2"],
            "nothing can be measured on ds: no subject has an expression image or generator ground truth",
        ),
        eval(
            &["EvalError::Model"],
            &["--dataset", "ds", "--folds", "2"],
            &format!("fold 0: no expression can be trained: {}", too_few(2)),
        ),
        eval(
            &["EvalError::Image", "ImageError"],
            &["--dataset", "ds/cut-images.json", "--folds", "2"],
            "image ds/cut.png: cannot decode (truncated, or not an image): unexpected end of file",
        ),
        eval(
            &["EvalError::Plan", "PlanError::TurnedTooFar"],
            &["--dataset", "ds/turned.json", "--folds", "4"],
            "s000 anger fusion: the face is turned about 60° to the image's right (estimated from its landmarks): facefuse synthesizes faces turned up to about 50°; a more frontal photo of the face will work",
        ),
        eval(
            &["EvalError::Subject"],
            &["--dataset", "ds/custom.json", "--folds", "2"],
            "subject (mean shape): appearance model: locating the eye centres needs the iBUG 68-point scheme, but the shape has 20 points",
        ),
        eval(
            &["DatasetError::ReadManifest"],
            &["--dataset", "emptydir"],
            "cannot read dataset manifest emptydir/manifest.json: No such file or directory (os error 2)",
        ),
        row(
            &["OutputError::NotEmpty"],
            &["eval", "--out", "ds"],
            "output folder ds exists and is not empty (pass --force to replace it)",
        ),
        row(
            &["clap"],
            &["bench", "--photo", "wide"],
            "expected WIDTHxHEIGHT, like 1920x1080, not 'wide'",
        )
        .usage(),
        row(
            &["RenderError::NoAdapter"],
            &["bench", "--backend", "gpu"],
            "no GPU adapter found (Vulkan or GL): ",
        )
        .part()
        .env("WGPU_ADAPTER_NAME", "no-such-adapter-anywhere"),
        row(&["ViewerError::NoDisplay"], &["view"], headless_hint()),
        row(&["ViewerError::NoDisplay"], &["demo"], headless_hint()),
        row(&["bare facefuse"], &[], headless_hint()).usage(),
        shown(
            &["ViewerError::Dataset", "DatasetError::ReadManifest"],
            &["view", "--dataset", "emptydir"],
            "cannot read dataset manifest emptydir/manifest.json: No such file or directory (os error 2)",
        ),
        shown(
            &["ViewerError::ModelFile", "ModelFileError::InFile", "ModelFileError::Truncated"],
            &["view", "--model", "model-cut.json"],
            "model-cut.json: model file is truncated: the JSON ends early (line 76, column 4)",
        ),
        shown(
            &["ViewerError::Model", "ModelError::NoExpression"],
            &["view", "--dataset", "ds/two.json"],
            &format!("no expression can be trained: {}", too_few(2)),
        ),
        shown(
            &["ViewerError::Target", "FaceFileError::Image", "ImageError"],
            &["view", "--target", "face.txt", "--target-landmarks", "face.pts"],
            "image face.txt: not a PNG, JPEG or GIF image",
        ),
        shown(
            &["ViewerError::MixExpression"],
            &["view", "--mix", "contempt=0.5"],
            "--mix names contempt, which the model has no faces of (contempt needs a dataset with it, such as a CK+ import)",
        ),
        shown(&["ViewerError::Window"], &["view"], "the viewer window failed: ").part(),
    ]
}
