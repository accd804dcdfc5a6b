//! `facefuse export`: its options, the target's files, the dataset and model it takes, and what
//! planning a face can refuse.

use crate::{Row, row};

/// `facefuse export ARGS --out out`.
fn export(covers: &'static [&'static str], args: &[&str], message: impl Into<String>) -> Row {
    row(covers, &[&["export"], args, &["--out", "out"]].concat(), message)
}

/// `--target IMG --target-landmarks PTS`, then `rest`.
fn face<'a>(img: &'a str, pts: &'a str, rest: &[&'a str]) -> Vec<&'a str> {
    [&["--target", img, "--target-landmarks", pts][..], rest].concat()
}

/// An explicit sample pair: the good face, its expression's landmarks `pts`, then `rest`.
fn pair<'a>(expression_img: &'a str, pts: &'a str, rest: &[&'a str]) -> Vec<&'a str> {
    let pair = [
        "--sample-neutral",
        "face.png",
        "--sample-neutral-landmarks",
        "face.pts",
        "--sample-expression",
        expression_img,
        "--sample-expression-landmarks",
        pts,
    ];
    [&pair[..], rest].concat()
}

const DECODE: &str = "cannot decode (truncated, or not an image)";

/// The rows.
pub fn rows() -> Vec<Row> {
    let mut rows = options();
    rows.extend(target_files());
    rows.extend(models());
    rows.extend(planning());
    rows.extend(scale());
    rows
}

/// Videos and slices of a batch: their options and the environment that chooses a slice.
fn scale() -> Vec<Row> {
    let happy = ["--expression", "happy"];
    let slice = |extra: &[&'static str]| [&["--targets", "batch"][..], &happy, extra].concat();
    vec![
        export(&["clap"], &["--fps", "0"], "0 frames a second is outside 1 to 240").usage(),
        export(&["clap"], &["--video", "--phi", "0.5"], "cannot be used with").usage(),
        export(&["clap"], &["--shard", "2/2", "--targets", "batch"], "'2/2': slices are numbered from 0 to 1")
            .usage(),
        export(&["clap"], &["--shard", "1/0", "--targets", "batch"], "'1/0': the number of slices N must be at least 1")
            .usage(),
        export(&["clap"], &["--shard", "a/2", "--targets", "batch"], "'a' in 'a/2' is not a whole number")
            .usage(),
        export(&["clap"], &["--shard", "1", "--targets", "batch"], "expected K/N, like 0/10, not '1'").usage(),
        export(&["clap"], &["--shard", "0/2"], "--targets <DIR|LIST>").usage(),
        export(
            &["bail: --video {} names one video, but this export"],
            &["--video", "one.mp4"],
            "--video one.mp4 names one video, but this export writes 2 sequences: give --video alone for a video per sequence beside its frames (STEM.mp4), or export one expression",
        ),
        export(
            &["bail: {} exists (pass --force"],
            &[&["--video", "taken.mp4"][..], &happy].concat(),
            "taken.mp4 exists (pass --force to replace it)",
        ),
        export(
            &["bail: --video {} is a folder"],
            &[&["--video", "emptydir"][..], &happy].concat(),
            "--video emptydir is a folder; name the video file",
        ),
        export(
            &["bail: --video {}: the folder"],
            &[&["--video", "nowhere/me.mp4"][..], &happy].concat(),
            "--video nowhere/me.mp4: the folder nowhere does not exist",
        ),
        export(
            &["bail: --video {} names one video, but a slice"],
            &slice(&["--shard", "0/2", "--video", "me.mp4"]),
            "--video me.mp4 names one video, but a slice of a batch writes a video per sequence: give --video alone",
        ),
        row(
            &["bail: output folder {} holds files"],
            &[&["export"][..], &slice(&["--shard", "0/2", "--out", "mine"])].concat(),
            "output folder mine holds files and is not a batch that --shard started: give a new or empty --out (every slice of the batch the same)",
        ),
        row(
            &["bail: output {} exists and is not a folder"],
            &[&["export"][..], &slice(&["--shard", "0/2", "--out", "taken.mp4"])].concat(),
            "output taken.mp4 exists and is not a folder",
        ),
        export(
            &["bail: --shards {} takes this pod's slice"],
            &slice(&["--shards", "4"]),
            "--shards 4 takes this pod's slice from JOB_COMPLETION_INDEX, which is not set (a Kubernetes Indexed Job sets it; elsewhere give --shard K/4)",
        ),
        export(
            &["bail: JOB_COMPLETION_INDEX is {}"],
            &slice(&["--shards", "4"]),
            "JOB_COMPLETION_INDEX is 6, but --shards 4 numbers the slices from 0 to 3 (set --shards to the Job's completions)",
        )
        .env("JOB_COMPLETION_INDEX", "6"),
        export(
            &["bail: the environment variable"],
            &slice(&["--shards", "4"]),
            "the environment variable JOB_COMPLETION_INDEX is 'seven', not a whole number",
        )
        .env("JOB_COMPLETION_INDEX", "seven"),
        export(
            &["bail: SLURM_ARRAY_TASK_ID is set but"],
            &slice(&[]),
            "SLURM_ARRAY_TASK_ID is set but SLURM_ARRAY_TASK_COUNT is not: give --shard K/N",
        )
        .env("SLURM_ARRAY_TASK_ID", "3"),
        export(
            &["bail: SLURM_ARRAY_TASK_ID {} is not one of"],
            &slice(&[]),
            "SLURM_ARRAY_TASK_ID 9 is not one of 4 array tasks from 1 in steps of 1: give --shard K/N",
        )
        .env("SLURM_ARRAY_TASK_ID", "9")
        .env("SLURM_ARRAY_TASK_MIN", "1")
        .env("SLURM_ARRAY_TASK_COUNT", "4"),
    ]
}

/// The options themselves, checked before any file is read, and the output folder.
fn options() -> Vec<Row> {
    vec![
        export(&["clap"], &["--phi", "1.5"], "φ = 1.5 is outside [0, 1]").usage(),
        export(&["clap"], &["--mix", "happy=0.5,happy=0.2"], "happy is named twice").usage(),
        export(&["clap"], &["--method", "magic"], "invalid value 'magic' for '--method <METHOD>'")
            .usage(),
        export(
            &["bail: --sigma must be"],
            &["--sigma=-1"],
            "--sigma must be a finite number ≥ 0, got -1",
        ),
        export(
            &["bail: --epsilon must be"],
            &["--epsilon", "0"],
            "--epsilon must be a finite number > 0, got 0",
        ),
        export(
            &["bail: --sample-neutral and --sample-expression give"],
            &pair("face.png", "face.pts", &["--mix", "happy=0.5"]),
            "--sample-neutral and --sample-expression give one expression's sample pair; a mix or \
             a timeline takes a sample per expression from the dataset (drop the --sample-* \
             options, or export that one expression with --expression)",
        ),
        export(
            &["bail: --expression"],
            &pair("face.png", "face.pts", &["--expression", "happy,surprise"]),
            "--expression happy,surprise names several expressions, but --sample-neutral and \
             --sample-expression are one face making one expression: its ratio image would be \
             pasted onto every one of them. Name the one it shows (--expression happy), or leave \
             --expression out and facefuse recognizes it from the pair's landmarks",
        ),
        export(
            &["bail: the sample pair's landmarks"],
            &pair("face.png", "face.pts", &[]),
            "the sample pair's landmarks face.pts and face.pts are the same shape: it shows no \
             expression; name the one it shows with --expression",
        ),
        export(
            &["LandmarkError::Read"],
            &pair("face.png", "missing.pts", &[]),
            "cannot read landmarks missing.pts: No such file or directory (os error 2)",
        ),
        export(
            &["UnknownExpression"],
            &["--expression", "happy,joy"],
            "unknown expression 'joy' (expected one of: anger, disgust, fear, happy, sadness, surprise, contempt)",
        ),
        export(
            &["UnknownExpression"],
            &["--expression", ""],
            "unknown expression '' (expected one of: anger, disgust, fear, happy, sadness, surprise, contempt)",
        ),
        export(
            &["bail: has no"],
            &["--dataset", "ds/no-surprise.json", "--expression", "surprise"],
            "ds has no surprise faces (its expressions: anger, disgust, fear, happy, sadness)",
        ),
        export(
            &["bail: has no"],
            &["--dataset", "ds/no-surprise.json", "--mix", "happy=0.5,surprise=0.5"],
            "ds has no surprise faces (its expressions: anger, disgust, fear, happy, sadness)",
        ),
        export(
            &["context: subject"],
            &["--subject", "nobody"],
            "subject 'nobody' is not in synthetic (seed 67325854999, 80 subjects) (its subjects are s000, s001, s002, s003, s004, …)",
        ),
        row(
            &["OutputError::NotEmpty"],
            &["export", "--out", "ds"],
            "output folder ds exists and is not empty (pass --force to replace it)",
        ),
        row(
            &["OutputError::NotAFolder"],
            &["export", "--out", "face.png"],
            "output face.png exists and is not a folder",
        ),
        row(
            &["OutputError::Io"],
            &["export", "--out", "face.png/frames"],
            "cannot write output face.png/frames: face.png is a file, not a folder",
        ),
        export(
            &["RenderError::NoAdapter"],
            &["--backend", "gpu"],
            "no GPU adapter found (Vulkan or GL): ",
        )
        .part()
        .env("WGPU_ADAPTER_NAME", "no-such-adapter-anywhere"),
        // Timelines.
        export(
            &["TimelineError::Invalid"],
            &["--timeline", "unsorted.json"],
            "the timeline unsorted.json: keyframe 3 is at t = 1 s, not after keyframe 2 at 2 s; times must increase",
        ),
        export(
            &["TimelineError::Invalid"],
            &["--timeline", "joy.json"],
            "the timeline joy.json: keyframe 1 names the expression 'joy'; expressions are anger, disgust, fear, happy, sadness, surprise, contempt",
        ),
        export(
            &["TimelineError::Invalid"],
            &["--timeline", "strong.json"],
            "the timeline strong.json: keyframe 2 gives happy the intensity 2; intensities are in [0, 1]",
        ),
        export(
            &["TimelineError::Invalid"],
            &["--timeline", "none.json"],
            "the timeline none.json: it has no keyframes",
        ),
        export(
            &["TimelineError::Invalid"],
            &["--timeline", "still.json"],
            "the timeline still.json: no keyframe names an expression (give one a mix, as \"mix\": { \"happy\": 0.8 })",
        ),
        export(
            &["TimelineError::Json"],
            &["--timeline", "typo.json"],
            "the timeline typo.json is not a facefuse timeline: unknown field `time`, expected one of `t`, `mix`, `ease` at line 2 column 10",
        ),
        export(
            &["TimelineError::Read"],
            &["--timeline", "missing.json"],
            "reading the timeline missing.json: No such file or directory (os error 2)",
        ),
        export(
            &["bail: has no"],
            &["--dataset", "ds/no-surprise.json", "--timeline", "surprised.json"],
            "ds has no surprise faces (its expressions: anger, disgust, fear, happy, sadness)",
        ),
    ]
}

/// The target's image and landmark files, one or a batch.
fn target_files() -> Vec<Row> {
    vec![
        export(
            &["FaceFileError::Image", "ImageError"],
            &face("truncated.png", "face.pts", &[]),
            format!("image truncated.png: {DECODE}: unexpected end of file"),
        ),
        export(
            &["FaceFileError::Image", "ImageError"],
            &face("bomb.png", "face.pts", &[]),
            format!("image bomb.png: {DECODE}: Image size exceeds limit"),
        ),
        export(
            &["FaceFileError::Image", "ImageError"],
            &face("notes.png", "face.pts", &[]),
            format!("image notes.png: {DECODE}: Format error decoding Png: Invalid PNG signature."),
        ),
        export(
            &["FaceFileError::Image", "ImageError"],
            &face("face.txt", "face.pts", &[]),
            "image face.txt: not a PNG, JPEG or GIF image",
        ),
        export(
            &["FaceFileError::Image", "ImageError"],
            &face("folder.png", "face.pts", &[]),
            "image folder.png: it is a folder, not an image file",
        ),
        export(
            &["FaceFileError::Image", "ImageError"],
            &face("missing.png", "face.pts", &[]),
            "image missing.png: cannot open: No such file or directory (os error 2)",
        ),
        export(
            &["FaceFileError::Landmarks", "LandmarkError::Read"],
            &face("face.png", "missing.pts", &[]),
            "cannot read landmarks missing.pts: No such file or directory (os error 2)",
        ),
        export(
            &["FaceFileError::Landmarks", "LandmarkError::Read"],
            &face("face.png", "folder.pts", &[]),
            "cannot read landmarks folder.pts: it is a folder, not a file",
        ),
        export(
            &["FaceFileError::Landmarks", "LandmarkError::Pts", "PtsSyntaxError"],
            &face("face.png", "nan.pts", &[]),
            "landmarks nan.pts: line 7: x coordinate 'NaN' is not finite",
        ),
        export(
            &["FaceFileError::Landmarks", "LandmarkError::Pts", "PtsSyntaxError"],
            &face("face.png", "empty.pts", &[]),
            "landmarks empty.pts: the file is empty",
        ),
        export(
            &["FaceFileError::Landmarks", "LandmarkError::TooLarge"],
            &face("face.png", "huge.pts", &[]),
            "landmarks huge.pts: the file is 1600000 bytes, more than the 1048576-byte limit",
        ),
        export(
            &["FaceFileError::Landmarks", "LandmarkError::UnknownFormat"],
            &face("face.png", "face.txt", &[]),
            "landmarks face.txt: unknown landmark format (expected a .pts or .json file)",
        ),
        export(
            &["FaceFileError::Landmarks", "LandmarkError::Json"],
            &face("face.png", "bad.json", &[]),
            "landmarks bad.json: expected {\"format\": \"facefuse-landmarks\", \"version\": 1, \"points\": [[x, y], …]} or an array of [x, y] pairs",
        ),
        export(
            &["FaceFileError::Invalid", "NotIbug68"],
            &face("face.png", "short.pts", &[]),
            "landmarks short.pts: synthesis needs the iBUG 68-point scheme, but the shape has 67 points",
        ),
        export(
            &["FaceFileError::Invalid"],
            &face("face.png", "outside.pts", &[]),
            "landmarks outside.pts: point 2 (899, 899) lies outside the 256×256 image face.png",
        ),
        export(
            &["FaceFileError::Invalid", "ShapeProblem::Degenerate", "Degeneracy::Collinear"],
            &face("face.png", "collinear.pts", &[]),
            "landmarks collinear.pts: the face is degenerate: all its points are collinear (thickness ratio 0.0e0 < 1e-4)",
        ),
        export(
            &["FaceFileError::Invalid", "ShapeProblem::Degenerate", "Degeneracy::Coincident"],
            &face("face.png", "zero.pts", &[]),
            "landmarks zero.pts: the face is degenerate: all its points coincide",
        ),
        export(
            &["FaceFileError::Image", "ImageError"],
            &pair("face.txt", "face.pts", &["--expression", "happy"]),
            "image face.txt: not a PNG, JPEG or GIF image",
        ),
        // Batches.
        export(
            &["bail: targets folder"],
            &["--targets", "no-images"],
            "targets folder no-images holds no PNG or JPEG images",
        ),
        export(
            &["LocateError::NoFace"],
            &["--targets", "lonely"],
            "no face found in lonely/face.png",
        ),
        export(
            &["bail: targets list"],
            &["--targets", "targets-three-fields.txt"],
            "targets list targets-three-fields.txt:2: expected 'IMAGE [LANDMARKS]', found 'face.png face.pts x'",
        ),
        export(
            &["bail: targets list"],
            &["--targets", "targets-none.txt"],
            "targets list targets-none.txt names no targets",
        ),
        export(
            &["context: reading targets list"],
            &["--targets", "missing.txt"],
            "reading targets list missing.txt: No such file or directory (os error 2)",
        ),
    ]
}

/// `--model FILE`: every way a model file is refused, named as a model with the line and column
/// where its JSON breaks.
fn models() -> Vec<Row> {
    vec![
        export(
            &["ModelFileError::Read"],
            &["--model", "missing.json"],
            "cannot read model file missing.json: No such file or directory (os error 2)",
        ),
        export(
            &["ModelFileError::Read"],
            &["--model", "model-dir.json"],
            "cannot read model file model-dir.json: Is a directory (os error 21)",
        ),
        export(
            &["ModelFileError::InFile", "ModelFileError::Truncated"],
            &["--model", "model-cut.json"],
            "model-cut.json: model file is truncated: the JSON ends early (line 76, column 4)",
        ),
        export(
            &["ModelFileError::InFile", "ModelFileError::Corrupt"],
            &["--model", "model-corrupt.json"],
            "model-corrupt.json: model file is not valid JSON at line 76, column 5: expected value",
        ),
        export(
            &["ModelFileError::InFile", "ModelFileError::NotAModel"],
            &["--model", "ds/manifest.json"],
            "ds/manifest.json: not a facefuse model file: format is \"facefuse-dataset\", expected \"facefuse-model\"",
        ),
        export(
            &["ModelFileError::InFile", "ModelFileError::UnsupportedVersion"],
            &["--model", "model-version.json"],
            "model-version.json: model file version 3 is not supported; this build reads versions 1 to 2",
        ),
        export(
            &["ModelFileError::InFile", "ModelFileError::Structure"],
            &["--model", "model-structure.json"],
            "model-structure.json: model file has an unexpected structure: missing field `subjects`",
        ),
        export(
            &["ModelFileError::InFile", "ModelFileError::SizeMismatch"],
            &["--model", "model-size.json"],
            "model-size.json: model file is inconsistent: shape_model.mean has 135 values, expected 136",
        ),
        export(
            &["ModelFileError::InFile", "ModelFileError::Inconsistent"],
            &["--model", "model-dup.json"],
            "model-dup.json: model file is inconsistent: subject id 's000' appears more than once",
        ),
        export(
            &["ModelFileError::InFile", "ModelFileError::SizeMismatch"],
            &["--model", "model-params.json"],
            "model-params.json: model file is inconsistent: subjects[1].neutral ('s001') has 1 values, expected 8",
        ),
        export(
            &["ModelFileError::InFile", "ModelFileError::Shape", "ShapeError::InvalidModel"],
            &["--model", "model-eigen.json"],
            "model-eigen.json: model file: invalid shape model: eigenvalues must be non-negative and in descending order",
        ),
        export(
            &[
                "ModelFileError::InFile",
                "ModelFileError::Expression",
                "ExpressionError::TooFewSubjects",
            ],
            &["--model", "model-few.json"],
            "model-few.json: model file has an invalid expression model: happy: 1 training subjects have both neutral and happy shapes; at least 3 are needed",
        ),
    ]
}

/// What planning a face refuses: samples the dataset lacks, images it cannot load, faces the
/// mesh cannot take.
fn planning() -> Vec<Row> {
    vec![
        export(
            &["PlanError::Sample"],
            &["--method", "eri", "--eri-sample", "nobody"],
            "sample 'nobody': no such subject in synthetic (seed 67325854999, 80 subjects)",
        ),
        export(
            &["PlanError::Sample"],
            &[
                "--model",
                "model.json",
                "--dataset",
                "ds/no-surprise.json",
                "--expression",
                "surprise",
            ],
            "sample 's001': has no surprise image",
        ),
        export(
            &["PlanError::Sample"],
            &["--model", "model-other.json", "--dataset", "ds", "--expression", "happy"],
            "sample 'x000': no such subject in ds",
        ),
        export(
            &["PlanError::Image", "ImageError"],
            &face(
                "face.png",
                "face.pts",
                &["--dataset", "ds/cut-images.json", "--expression", "happy"],
            ),
            format!("image ds/cut.png: {DECODE}: unexpected end of file"),
        ),
        export(
            &["PlanError::Aam", "AamError::Image", "ImageError"],
            &face(
                "face.png",
                "face.pts",
                &["--dataset", "ds/cut-images.json", "--method", "aam", "--expression", "happy"],
            ),
            format!("image ds/cut.png: {DECODE}: unexpected end of file"),
        ),
        export(
            &["PlanError::Aam", "AamError::TooFewFaces"],
            &[
                "--model",
                "model-other.json",
                "--dataset",
                "ds",
                "--method",
                "aam",
                "--expression",
                "happy",
            ],
            "the appearance model needs at least 2 training faces, got 0",
        ),
        export(
            &["PlanError::Aam", "AamError::NotTrained"],
            &[
                "--model",
                "model.json",
                "--dataset",
                "ds/no-surprise.json",
                "--method",
                "aam",
                "--expression",
                "surprise",
            ],
            "no appearance-model training subject has surprise",
        ),
        export(
            &["PlanError::Aam", "AamError::NotIbug68", "NotIbug68"],
            &["--dataset", "ds/custom.json", "--method", "aam", "--expression", "happy"],
            "appearance model: locating the eye centres needs the iBUG 68-point scheme, but the shape has 20 points",
        ),
        export(
            &["PlanError::Mesh", "MeshError::NotIbug68", "NotIbug68"],
            &["--dataset", "ds/custom.json", "--expression", "happy"],
            "target face: the face mesh needs the iBUG 68-point scheme, but the shape has 20 points",
        ),
        export(
            &["PlanError::Mesh", "MeshError::Duplicate"],
            &face("face.png", "dup.pts", &["--expression", "happy"]),
            "target face: landmarks 40 and 41 coincide at (100.29528, 116.616066); the mesh needs distinct points",
        ),
        export(
            &["PlanError::Aam", "AamError::Mesh", "MeshError::Duplicate"],
            &["--dataset", "ds/dup-points.json", "--method", "aam", "--expression", "happy"],
            "appearance model mesh: landmarks 40 and 41 coincide at (30.589659, 36.120426); the mesh needs distinct points",
        ),
        export(
            &["ExportError::Write"],
            &["--targets", "long", "--expression", "happy", "--phi", "1", "--backend", "cpu"],
            "_happy_fusion_phi1.000.png: File name too long (os error 36)",
        )
        .part(),
        export(
            &["context: writing"],
            &["--targets", "long", "--expression", "happy", "--phi", "1", "--dump-mesh"],
            "_happy_fusion_mesh.json: File name too long (os error 36)",
        )
        .part(),
        export(
            &["PlanError::Mesh", "MeshError::CrossingContour"],
            &face("face.png", "crossed.pts", &["--expression", "happy"]),
            "target face: the inner lips contour crosses another feature contour between points 65 and 66",
        ),
        export(
            &["PlanError::Mesh", "MeshError::Fold"],
            &pair("face.png", "mirrored.pts", &["--expression", "happy"]),
            "sample 'face.png (happy)': triangle 2 (vertices 56, 8, 57) folds over in the sample 'face.png (happy)' happy face",
        ),
        export(
            &["PlanError::TurnedTooFar"],
            &face("turned60.png", "turned60.pts", &["--expression", "happy"]),
            "the face is turned about 60° to the image's right (estimated from its landmarks): facefuse synthesizes faces turned up to about 50°; a more frontal photo of the face will work",
        ),
        export(
            &["PlanError::Turned"],
            &face("turned30.png", "turned30.pts", &["--expression", "happy"]),
            "the face is turned about 30° to the image's right (estimated from its landmarks), and at that turn its own shape folds the face's mesh: facefuse synthesizes faces turned up to about 50°; a more frontal photo of the face will work",
        ),
    ]
}
