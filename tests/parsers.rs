//! Every file format facefuse reads, fed arbitrary bytes: each parser answers with a value or
//! an error that names the file, and never panics. (The landmark parsers — `.pts`, JSON, CK+ —
//! have their own property tests beside them.)

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests unwrap: a failure is the report

use facefuse::dataset::Dataset;
use facefuse::dataset::import::list::{self, ListOptions};
use facefuse::model::Model;
use proptest::prelude::*;

/// Bytes that are often almost valid: a valid prefix of the format followed by arbitrary bytes,
/// or arbitrary bytes alone.
fn near(valid: &'static str) -> impl Strategy<Value = Vec<u8>> {
    (0..=valid.len(), proptest::collection::vec(any::<u8>(), 0..128)).prop_map(
        move |(cut, tail)| {
            let mut bytes = valid.as_bytes()[..cut].to_vec();
            bytes.extend(tail);
            bytes
        },
    )
}

const MANIFEST: &str = r#"{"format": "facefuse-dataset", "version": 1, "landmark_scheme": "ibug68",
"frame": "canonical", "subjects": [{"id": "s0", "neutral": {"image": "n.png", "landmarks": "n.pts"},
"expressions": {"happy": {"image": "h.png", "landmarks": "h.pts"}}}]}"#;

const CSV: &str = "subject,expression,intensity,image,landmarks\ns0,neutral,0,n.png,n.pts\n\
s0,happy,1,h.png,h.pts\n";

const JSON: &str = r#"[{"subject": "s0", "expression": "neutral", "intensity": 0, "image": "n.png",
"landmarks": "n.pts"}]"#;

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn dataset_manifests(bytes in near(MANIFEST)) {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("manifest.json");
        std::fs::write(&path, &bytes).unwrap();
        if let Err(e) = Dataset::load(dir.path()) {
            prop_assert!(e.to_string().contains(&dir.path().display().to_string()), "{e}");
        }
    }

    #[test]
    fn listings(bytes in near(CSV), json in near(JSON)) {
        let dir = tempfile::tempdir().unwrap();
        for (name, bytes) in [("faces.csv", &bytes), ("faces.json", &json)] {
            let path = dir.path().join(name);
            std::fs::write(&path, bytes).unwrap();
            // The files the listing names do not exist: a valid listing fails on the first.
            let e = list::read(&path, &ListOptions::default()).err();
            prop_assert!(e.is_some());
            let e = e.unwrap().to_string();
            prop_assert!(e.contains(name) || e.contains(".png") || e.contains(".pts"), "{e}");
        }
    }

    #[test]
    fn model_files(bytes in proptest::collection::vec(any::<u8>(), 0..256)) {
        let text = String::from_utf8_lossy(&bytes);
        prop_assert!(Model::from_json_str(&text).is_err());
    }
}

/// A model file cut short anywhere is refused, not half-read.
#[test]
fn truncated_model_files_are_refused() {
    let dataset = Dataset::builtin();
    let model =
        Model::train(&dataset.training_subjects(), &facefuse::model::TrainOptions::default())
            .unwrap();
    let text = model.to_json_string().unwrap();
    for cut in (0..text.len()).step_by(text.len() / 97 + 1) {
        let cut_text = String::from_utf8_lossy(&text.as_bytes()[..cut]);
        assert!(Model::from_json_str(&cut_text).is_err(), "a model cut at {cut} was accepted");
    }
    assert_eq!(Model::from_json_str(&text).unwrap().to_json_string().unwrap(), text);
}
