//! The faces the viewer knows ([`Targets`]) and where a face comes from: made from its key
//! ([`make_target`], on a plan's worker thread) or read from files ([`read_face`]).

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use super::Session;
use super::keys::TargetKey;
use crate::generator;
use crate::landmarks::pts::Origin;
use crate::plan::Target;

/// The faces made or opened so far, with their display names.
///
/// A face opened from files exists only here (its [`TargetKey::File`] is its place among the
/// opened ones); the new face and the subjects are made by the first plan that needs them and
/// kept here, so that later plans start from them.
#[derive(Debug, Default)]
pub struct Targets {
    known: HashMap<TargetKey, (String, Target)>,
    /// The opened faces' names, in the order they were opened.
    files: Vec<String>,
    /// The landmark files the opened faces were read from.
    landmark_files: HashMap<TargetKey, PathBuf>,
    /// Changes the landmark editor made.
    edits: u64,
}

impl Targets {
    /// Adds a face opened from files (its landmarks read from `landmarks`, where known);
    /// returns its key.
    pub fn add_file(
        &mut self,
        name: String,
        target: Target,
        landmarks: Option<PathBuf>,
    ) -> TargetKey {
        let key = TargetKey::File(self.files.len());
        self.files.push(name.clone());
        self.known.insert(key.clone(), (name, target));
        if let Some(path) = landmarks {
            self.landmark_files.insert(key.clone(), path);
        }
        key
    }

    /// The landmark file the face of `key` was read from, for a face opened from files.
    pub fn landmark_file(&self, key: &TargetKey) -> Option<&Path> {
        self.landmark_files.get(key).map(PathBuf::as_path)
    }

    /// Adds the landmark editor's face as it is now, in place of its last one (whose plans
    /// are no longer wanted); returns its key.
    pub fn add_edited(&mut self, name: String, target: Target) -> TargetKey {
        self.known.retain(|k, _| !matches!(k, TargetKey::Edited(_)));
        self.edits += 1;
        let key = TargetKey::Edited(self.edits);
        self.known.insert(key.clone(), (name, target));
        key
    }

    /// Keeps a face a plan made for `key`, unless one is kept already (the first made stays, so
    /// that every plan of a key is on the same face).
    pub fn keep(&mut self, key: TargetKey, name: String, target: Target) {
        self.known.entry(key).or_insert((name, target));
    }

    /// The face of `key`, when made or opened.
    pub fn get(&self, key: &TargetKey) -> Option<&Target> {
        self.known.get(key).map(|(_, t)| t)
    }

    /// What the window calls the face of `key`: its display name once it is made, otherwise
    /// what the key says.
    pub fn name(&self, key: &TargetKey) -> String {
        match (self.known.get(key), key) {
            (Some((name, _)), _) => name.clone(),
            (None, TargetKey::NewFace) => "new face".into(),
            (None, TargetKey::Subject(id)) => id.clone(),
            (None, TargetKey::File(n)) => format!("file {n}"),
            (None, TargetKey::Edited(_)) => "edited face".into(),
        }
    }

    /// The opened faces' keys and names, in the order they were opened.
    pub fn files(&self) -> impl Iterator<Item = (TargetKey, &str)> {
        self.files.iter().enumerate().map(|(n, name)| (TargetKey::File(n), name.as_str()))
    }
}

/// The target a key names, rendered (the built-in new face) or loaded (a subject), with its
/// display name. A face opened from files is always at hand in the viewer.
pub fn make_target(session: &Session, key: &TargetKey) -> Result<(String, Target), String> {
    match key {
        TargetKey::NewFace => {
            let person = generator::subject(generator::BUILTIN_SEED, generator::BUILTIN_SUBJECTS);
            let size = session.new_face_size;
            let target = Target {
                id: None,
                image: person.render(None, size),
                landmarks: person.landmarks_at(None, size),
            };
            Ok((format!("{} (new face)", person.id()), target))
        }
        TargetKey::Subject(id) => {
            let s = session
                .dataset
                .subject(id)
                .ok_or_else(|| format!("subject '{id}' is not in the dataset"))?;
            let image = s.neutral.load_image().map_err(|e| e.to_string())?;
            Ok((
                id.clone(),
                Target { id: Some(id.clone()), image, landmarks: s.neutral.landmarks.clone() },
            ))
        }
        TargetKey::File(n) => Err(format!("opened face {n} is gone")),
        TargetKey::Edited(_) => Err("the edited face is gone (a later edit took its place)".into()),
    }
}

/// Reads a face the way `facefuse export --target` does: the image, its 68 landmarks (1-based
/// .pts or JSON), all inside the image.
pub fn read_face(image: &Path, landmarks_path: &Path) -> Result<Target, String> {
    if image.as_os_str().is_empty() || landmarks_path.as_os_str().is_empty() {
        return Err("give both an image and its landmark file".into());
    }
    let (img, shape) =
        crate::face::read(image, landmarks_path, Origin::OneBased).map_err(|e| e.to_string())?;
    Ok(Target { id: None, image: img, landmarks: shape })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn face(size: u32) -> Target {
        let person = generator::subject(7, 3);
        Target {
            id: None,
            image: person.render(None, size),
            landmarks: person.landmarks_at(None, size),
        }
    }

    #[test]
    fn opened_faces_are_numbered_and_named() {
        let mut targets = Targets::default();
        assert_eq!(targets.name(&TargetKey::File(0)), "file 0");
        assert_eq!(targets.name(&TargetKey::NewFace), "new face");
        assert_eq!(targets.name(&TargetKey::Subject("s004".into())), "s004");
        assert_eq!(targets.add_file("visitor".into(), face(64), None), TargetKey::File(0));
        assert_eq!(
            targets.add_file("guest".into(), face(80), Some("guest.pts".into())),
            TargetKey::File(1)
        );
        assert_eq!(targets.name(&TargetKey::File(1)), "guest");
        assert_eq!(targets.get(&TargetKey::File(1)).map(|t| t.image.width()), Some(80));
        let files: Vec<_> = targets.files().collect();
        assert_eq!(files, [(TargetKey::File(0), "visitor"), (TargetKey::File(1), "guest")]);
        assert_eq!(targets.landmark_file(&TargetKey::File(1)), Some(Path::new("guest.pts")));
        assert_eq!(targets.landmark_file(&TargetKey::File(0)), None);
    }

    #[test]
    fn only_the_latest_edit_is_kept() {
        let mut targets = Targets::default();
        let first = targets.add_edited("s080 (edited)".into(), face(64));
        let second = targets.add_edited("s080 (edited)".into(), face(72));
        assert_eq!((first.clone(), second.clone()), (TargetKey::Edited(1), TargetKey::Edited(2)));
        assert!(targets.get(&first).is_none());
        assert_eq!(targets.get(&second).map(|t| t.image.width()), Some(72));
        assert_eq!(targets.name(&first), "edited face");
        assert_eq!(targets.name(&second), "s080 (edited)");
    }

    #[test]
    fn the_first_face_made_for_a_key_stays() {
        let mut targets = Targets::default();
        assert!(targets.get(&TargetKey::NewFace).is_none());
        targets.keep(TargetKey::NewFace, "s080 (new face)".into(), face(64));
        targets.keep(TargetKey::NewFace, "another".into(), face(96));
        assert_eq!(targets.name(&TargetKey::NewFace), "s080 (new face)");
        assert_eq!(targets.get(&TargetKey::NewFace).map(|t| t.image.width()), Some(64));
    }

    #[test]
    fn a_face_is_read_from_its_image_and_landmarks() {
        let dir = tempfile::tempdir().unwrap();
        let person = generator::subject(7, 3);
        let (image, pts) = (dir.path().join("visitor.png"), dir.path().join("visitor.pts"));
        person.render(None, 120).save(&image).unwrap();
        crate::landmarks::write(&pts, &person.landmarks_at(None, 120), Origin::OneBased).unwrap();
        let target = read_face(&image, &pts).unwrap();
        assert_eq!(target.image.dimensions(), (120, 120));
        assert_eq!(target.landmarks.points.len(), 68);
        // Written 1-based and read back 1-based: the same points, to the file's precision.
        let first = person.landmarks_at(None, 120).points[0];
        assert!((target.landmarks.points[0] - first).length() < 1e-3);

        assert_eq!(
            read_face(&image, Path::new("")).unwrap_err(),
            "give both an image and its landmark file"
        );
        let missing = read_face(&dir.path().join("gone.png"), &pts).unwrap_err();
        assert!(missing.contains("gone.png"), "{missing}");
    }

    #[test]
    fn a_key_makes_its_face() {
        let session = Session::builtin().unwrap();
        let (name, target) = make_target(&session, &TargetKey::NewFace).unwrap();
        assert_eq!(name, "s080 (new face)");
        assert_eq!(target.image.dimensions(), (session.new_face_size, session.new_face_size));
        let (name, target) = make_target(&session, &TargetKey::Subject("s001".into())).unwrap();
        assert_eq!((name.as_str(), target.id.as_deref()), ("s001", Some("s001")));
        assert_eq!(
            make_target(&session, &TargetKey::Subject("s999".into())).unwrap_err(),
            "subject 's999' is not in the dataset"
        );
        assert_eq!(
            make_target(&session, &TargetKey::File(3)).unwrap_err(),
            "opened face 3 is gone"
        );
    }
}
