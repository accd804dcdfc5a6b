//! The side panel's two forms as plain data: opening a face from files, typed in or dropped on
//! the window ([`OpenForm`]), and exporting the sequence ([`ExportForm`]).

use std::path::{Path, PathBuf};

use super::keys::PlanKey;

/// The face to open: an image and its landmark file.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct OpenForm {
    /// The image's path as typed (or dropped).
    pub image: String,
    /// The landmark file's path as typed (or dropped).
    pub landmarks: String,
    /// A file dropped alone, waiting for its other half.
    pending_drop: Option<PathBuf>,
}

/// What files dropped on the window come to ([`OpenForm::dropped`]).
#[derive(Clone, Debug, PartialEq)]
pub enum Dropped {
    /// An image and its landmarks: open them.
    Open {
        /// The image.
        image: PathBuf,
        /// Its landmark file.
        landmarks: PathBuf,
    },
    /// An image alone: its landmarks are to come.
    NeedLandmarks(PathBuf),
    /// Landmarks alone: the image is to come.
    NeedImage(PathBuf),
    /// Nothing was dropped.
    Nothing,
}

impl OpenForm {
    /// The paths typed, trimmed.
    pub fn paths(&self) -> (PathBuf, PathBuf) {
        (PathBuf::from(self.image.trim()), PathBuf::from(self.landmarks.trim()))
    }

    /// Files dropped on the window: an image and a landmark file, together or one after the
    /// other (a file dropped alone waits for the other; of several of a kind the first counts).
    /// The form shows what was dropped.
    pub fn dropped(&mut self, paths: Vec<PathBuf>) -> Dropped {
        let mut image = None;
        let mut marks = None;
        for p in paths.into_iter().chain(self.pending_drop.take()) {
            if is_landmark_file(&p) {
                marks.get_or_insert(p);
            } else {
                image.get_or_insert(p);
            }
        }
        if let Some(i) = &image {
            self.image = i.display().to_string();
        }
        if let Some(l) = &marks {
            self.landmarks = l.display().to_string();
        }
        match (image, marks) {
            (Some(image), Some(landmarks)) => Dropped::Open { image, landmarks },
            (Some(i), None) => {
                self.pending_drop = Some(i.clone());
                Dropped::NeedLandmarks(i)
            }
            (None, Some(l)) => {
                self.pending_drop = Some(l.clone());
                Dropped::NeedImage(l)
            }
            (None, None) => Dropped::Nothing,
        }
    }
}

/// Whether `p` names a landmark file (.pts or .json, any case); anything else dropped is taken
/// for the image.
fn is_landmark_file(p: &Path) -> bool {
    p.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("pts") || e.eq_ignore_ascii_case("json"))
}

/// Where to export, and how many frames.
#[derive(Clone, Debug, PartialEq)]
pub struct ExportForm {
    /// The output folder as typed.
    pub dir: String,
    /// Frames in the sequence, as set (φ = i / (n − 1)).
    pub num_frames: usize,
}

impl Default for ExportForm {
    /// A folder of its own under the system's temporary one, and six frames: enough to see the
    /// expression grow, few enough to export in a moment.
    fn default() -> Self {
        ExportForm {
            dir: std::env::temp_dir().join("facefuse-export").display().to_string(),
            num_frames: 6,
        }
    }
}

impl ExportForm {
    /// The output folder, trimmed.
    pub fn out(&self) -> PathBuf {
        PathBuf::from(self.dir.trim())
    }
}

/// The file-name stem of an export of `key` on the face named `target_name`:
/// `s080_happy_fusion`, as `facefuse export` names its files.
pub fn export_stem(target_name: &str, key: &PlanKey) -> String {
    format!("{}_{}_{}", file_safe(target_name), key.expression, key.method)
}

/// The file-name stem of a timeline export of the face named `target_name` with `method`:
/// `s080_timeline_fusion`, as `facefuse export --timeline` names its frames.
pub fn timeline_stem(target_name: &str, method: crate::plan::Method) -> String {
    format!("{}_timeline_{method}", file_safe(target_name))
}

/// The first word of `name`, with anything but ASCII letters, digits, `-` and `_` replaced by
/// `_`: safe in a file name on every system.
pub(crate) fn file_safe(name: &str) -> String {
    let stem = name.split_whitespace().next().unwrap_or("face");
    stem.chars()
        .map(|c| if c.is_ascii_alphanumeric() || c == '-' || c == '_' { c } else { '_' })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::expression::Expression;
    use crate::plan::Method;
    use crate::viewer::keys::{SampleKey, TargetKey};

    #[test]
    fn an_image_and_its_landmarks_dropped_together_open() {
        let mut form = OpenForm::default();
        let (image, pts) = (PathBuf::from("/faces/me.PNG"), PathBuf::from("/faces/me.PTS"));
        let got = form.dropped(vec![pts.clone(), image.clone()]);
        assert_eq!(got, Dropped::Open { image: image.clone(), landmarks: pts.clone() });
        assert_eq!(form.paths(), (image, pts));
        assert_eq!(form.dropped(Vec::new()), Dropped::Nothing);
    }

    #[test]
    fn files_dropped_one_after_the_other_pair_up() {
        let mut form = OpenForm::default();
        let json = PathBuf::from("me.json");
        assert_eq!(form.dropped(vec![json.clone()]), Dropped::NeedImage(json.clone()));
        assert_eq!((form.image.as_str(), form.landmarks.as_str()), ("", "me.json"));
        let image = PathBuf::from("me.jpg");
        let got = form.dropped(vec![image.clone()]);
        assert_eq!(got, Dropped::Open { image: image.clone(), landmarks: json });
        // Paired, the drop is used up: an image alone now waits again.
        assert_eq!(form.dropped(vec![image.clone()]), Dropped::NeedLandmarks(image));
    }

    #[test]
    fn typed_paths_are_trimmed() {
        let form = OpenForm {
            image: "  a.png ".into(),
            landmarks: "\tb.pts\n".into(),
            ..OpenForm::default()
        };
        assert_eq!(form.paths(), (PathBuf::from("a.png"), PathBuf::from("b.pts")));
        let export = ExportForm { dir: " out/seq ".into(), num_frames: 6 };
        assert_eq!(export.out(), PathBuf::from("out/seq"));
    }

    #[test]
    fn export_stems_are_safe_file_names() {
        let key = PlanKey {
            target: TargetKey::NewFace,
            expression: Expression::Happy,
            method: Method::Fusion,
            sample: SampleKey::Auto,
        };
        assert_eq!(export_stem("s080 (new face)", &key), "s080_happy_fusion");
        assert_eq!(export_stem("my face.v2", &key), "my_happy_fusion");
        assert_eq!(export_stem("a/b:c", &key), "a_b_c_happy_fusion");
        assert_eq!(export_stem("", &key), "face_happy_fusion");
    }
}
