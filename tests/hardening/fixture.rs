//! The inputs the rows read, in one temporary folder: a good face and bad variants of its files,
//! one small dataset (`facefuse synth --subjects 4`) with manifests beside its own that break it
//! one way each, one model trained on it (`facefuse train`) with damaged copies, listings and
//! CK+ trees for the importers. Rows name these files relative to the folder, so that the
//! messages they expect read as a user's would.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use facefuse::landmarks::{self, Shape, pts::Origin};
use glam::Vec2;
use serde_json::{Value, json};

/// The folder of inputs.
pub struct Fixture {
    dir: tempfile::TempDir,
}

/// `facefuse ARGS` in `dir`, which must succeed.
fn facefuse(dir: &Path, args: &[&str]) {
    let o =
        Command::new(env!("CARGO_BIN_EXE_facefuse")).args(args).current_dir(dir).output().unwrap();
    assert!(o.status.success(), "facefuse {args:?}: {}", String::from_utf8_lossy(&o.stderr));
}

/// A `.pts` file of 0-based `points` (written 1-based, as iBUG files are).
fn pts(points: &[Vec2]) -> String {
    landmarks::pts::format(&Shape::new(points.to_vec()), Origin::OneBased)
}

/// A PNG header that claims `side`×`side` pixels, with no pixel data.
fn png_header(side: u32) -> Vec<u8> {
    let mut png = Vec::new();
    let mut enc = png::Encoder::new(&mut png, side, side);
    enc.set_color(png::ColorType::Grayscale);
    let mut w = enc.write_header().unwrap();
    let _ = w.write_image_data(&[]);
    drop(w);
    png
}

/// The mouth (points 48–67) mirrored left to right about its centre: every triangle inside it
/// turns over.
fn mirrored_mouth(points: &[Vec2]) -> Vec<Vec2> {
    let mut out = points.to_vec();
    let cx = points[48..68].iter().map(|p| p.x).sum::<f32>() / 20.0;
    for p in &mut out[48..68] {
        p.x = 2.0 * cx - p.x;
    }
    out
}

/// The inner lips' lowest point (66) pulled below the outer lips' (57): the contours cross.
fn crossed_lips(points: &[Vec2]) -> Vec<Vec2> {
    let mut out = points.to_vec();
    out[66].y = points[57].y + 12.0;
    out
}

impl Fixture {
    /// An empty folder: enough to build the rows (their paths), not to run them.
    pub fn new() -> Fixture {
        Fixture { dir: tempfile::tempdir().unwrap() }
    }

    /// The folder.
    pub fn root(&self) -> &Path {
        self.dir.path()
    }

    fn at(&self, name: &str) -> PathBuf {
        self.dir.path().join(name)
    }

    fn write(&self, name: &str, bytes: impl AsRef<[u8]>) {
        let path = self.at(name);
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(path, bytes).unwrap();
    }

    /// Every file under the folder with its bytes, to show that the rows changed nothing.
    pub fn snapshot(&self) -> BTreeMap<PathBuf, Vec<u8>> {
        fn walk(dir: &Path, out: &mut BTreeMap<PathBuf, Vec<u8>>) {
            for e in std::fs::read_dir(dir).unwrap() {
                let p = e.unwrap().path();
                if p.is_dir() {
                    out.insert(p.clone(), Vec::new());
                    walk(&p, out);
                } else {
                    out.insert(p.clone(), std::fs::read(&p).unwrap());
                }
            }
        }
        let mut out = BTreeMap::new();
        walk(self.root(), &mut out);
        out
    }

    /// Writes every input.
    pub fn build(&self) {
        self.faces();
        self.files();
        self.dataset();
        self.model();
        self.listings();
    }

    /// The good face (a built-in subject at 256²) and its bad variants.
    fn faces(&self) {
        let person = facefuse::generator::subject(facefuse::generator::BUILTIN_SEED, 0);
        person.render(None, 256).save(self.at("face.png")).unwrap();
        let good = person.landmarks(None).points;
        self.write("face.pts", pts(&good));

        let png = std::fs::read(self.at("face.png")).unwrap();
        self.write("truncated.png", &png[..png.len() / 3]);
        self.write("bomb.png", png_header(20_000));
        self.write("notes.png", "not an image\n");
        std::fs::create_dir(self.at("folder.png")).unwrap();
        std::fs::create_dir(self.at("folder.pts")).unwrap();

        let text = pts(&good);
        // Line 7 is point 3 (after the header's three lines).
        let nan: Vec<String> = text
            .lines()
            .enumerate()
            .map(|(i, l)| if i == 6 { "NaN 10".to_string() } else { l.to_string() })
            .collect();
        self.write("nan.pts", nan.join("\n") + "\n");
        self.write("short.pts", pts(&good[..67]));
        let mut outside = good.clone();
        outside[2] = Vec2::new(899.0, 899.0);
        self.write("outside.pts", pts(&outside));
        let line: Vec<Vec2> = (0..68).map(|k| Vec2::new(9.0 + 3.0 * k as f32, 99.0)).collect();
        self.write("collinear.pts", pts(&line));
        self.write("zero.pts", pts(&[Vec2::new(99.0, 99.0); 68]));
        self.write("empty.pts", "");
        self.write("huge.pts", "1 2\n".repeat(400_000));
        self.write("face.txt", pts(&good));
        // For finding landmarks: a photo with no face, and the fixture photo shrunk until its
        // face box is 30 pixels wide (tests/locate.rs).
        image::RgbaImage::from_pixel(300, 200, image::Rgba([120, 130, 140, 255]))
            .save(self.at("wall.png"))
            .unwrap();
        let astronaut = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/astronaut");
        let photo = image::open(astronaut.join("astronaut.png")).unwrap().into_rgba8();
        let h = (photo.height() as f32 * 84.0 / photo.width() as f32).round() as u32;
        image::imageops::resize(&photo, 84, h, image::imageops::FilterType::Triangle)
            .save(self.at("tiny.png"))
            .unwrap();
        self.write("bad.json", "[[1, 2], [3]]");
        let mut dup = good.clone();
        dup[41] = dup[40];
        self.write("dup.pts", pts(&dup));
        self.write("crossed.pts", pts(&crossed_lips(&good)));
        self.write("mirrored.pts", pts(&mirrored_mouth(&good)));
        // Both eyes on one point, the rest of the face as it was.
        let mut eyes = good.clone();
        eyes[36..48].fill(good[27]);
        self.write("eyes.pts", pts(&eyes));

        // Turned faces: 60° (past the limit) and 30° with its own lips crossed.
        for (name, degrees) in [("turned60", 60.0f32), ("turned30", 30.0)] {
            let pose =
                facefuse::generator::Pose { yaw: degrees.to_radians(), ..Default::default() };
            let (img, shape) = person.render_posed(None, &pose);
            img.save(self.at(&format!("{name}.png"))).unwrap();
            let points = if degrees < 45.0 { crossed_lips(&shape.points) } else { shape.points };
            self.write(&format!("{name}.pts"), pts(&points));
        }
    }

    /// Timelines, target lists and folders.
    fn files(&self) {
        let timelines = [
            ("unsorted.json", r#"{ "keyframes": [ { "t": 0 }, { "t": 2 }, { "t": 1 } ] }"#),
            ("joy.json", r#"{ "keyframes": [ { "t": 0, "mix": { "joy": 1 } } ] }"#),
            (
                "strong.json",
                r#"{ "keyframes": [ { "t": 0 }, { "t": 1, "mix": { "happy": 2 } } ] }"#,
            ),
            ("none.json", r#"{ "fps": 30, "keyframes": [] }"#),
            ("still.json", r#"{ "keyframes": [ { "t": 0 }, { "t": 2, "mix": {} } ] }"#),
            ("typo.json", "{ \"keyframes\": [ { \"t\": 0 },\n  { \"time\": 1 } ] }"),
            (
                "surprised.json",
                r#"{ "keyframes": [ { "t": 0 }, { "t": 1, "mix": { "surprise": 1 } } ] }"#,
            ),
        ];
        for (name, text) in timelines {
            self.write(name, text);
        }
        std::fs::create_dir(self.at("emptydir")).unwrap();
        std::fs::create_dir(self.at("no-images")).unwrap();
        self.write("no-images/notes.txt", "nothing here\n");
        // A target whose name leaves no room for a frame's suffix in a file name.
        let long = format!("long/{}", "a".repeat(240));
        std::fs::create_dir(self.at("long")).unwrap();
        std::fs::copy(self.at("face.png"), self.at(&format!("{long}.png"))).unwrap();
        std::fs::copy(self.at("face.pts"), self.at(&format!("{long}.pts"))).unwrap();
        std::fs::create_dir(self.at("batch")).unwrap();
        std::fs::copy(self.at("face.png"), self.at("batch/face.png")).unwrap();
        std::fs::copy(self.at("face.pts"), self.at("batch/face.pts")).unwrap();
        std::fs::create_dir(self.at("mine")).unwrap();
        self.write("mine/keep.txt", "mine\n");
        self.write("taken.mp4", "a video the user has\n");
        std::fs::create_dir(self.at("lonely")).unwrap();
        // A batch image without landmarks, whose landmarks cannot be found: no face in it.
        std::fs::copy(self.at("wall.png"), self.at("lonely/face.png")).unwrap();
        self.write("targets-three-fields.txt", "# image, then landmarks\nface.png face.pts x\n");
        self.write("targets-none.txt", "# nothing yet\n\n");
        self.write("sheet.png", std::fs::read(self.at("face.png")).unwrap());
    }

    /// `ds/`: four subjects, and manifests beside `ds/manifest.json` that break it one way each.
    fn dataset(&self) {
        facefuse(self.root(), &["synth", "--subjects", "4", "--out", "ds"]);
        let manifest: Value =
            serde_json::from_str(&std::fs::read_to_string(self.at("ds/manifest.json")).unwrap())
                .unwrap();
        let variant = |name: &str, edit: &dyn Fn(&mut Value)| {
            let mut m = manifest.clone();
            edit(&mut m);
            self.write(&format!("ds/{name}"), serde_json::to_string_pretty(&m).unwrap());
        };
        let each = |m: &mut Value, f: &dyn Fn(&mut Value)| {
            m["subjects"].as_array_mut().unwrap().iter_mut().for_each(f)
        };
        let png = std::fs::read(self.at("face.png")).unwrap();
        self.write("ds/cut.png", &png[..png.len() / 3]);
        self.write("ds/notes.png", "not an image\n");
        for name in ["collinear.pts", "short.pts", "outside.pts", "eyes.pts"] {
            std::fs::copy(self.at(name), self.at(&format!("ds/{name}"))).unwrap();
        }

        variant("no-surprise.json", &|m| {
            each(m, &|s| {
                s["expressions"].as_object_mut().unwrap().remove("surprise");
            })
        });
        variant("no-expressions.json", &|m| {
            each(m, &|s| {
                s["expressions"] = json!({});
                s["intensities"] = json!({});
            })
        });
        variant("two.json", &|m| m["subjects"].as_array_mut().unwrap().truncate(2));
        variant("cut-images.json", &|m| {
            each(m, &|s| {
                for (_, face) in s["expressions"].as_object_mut().unwrap() {
                    face["image"] = json!("cut.png");
                }
            })
        });
        variant("collinear.json", &|m| {
            m["subjects"][1]["neutral"]["landmarks"] = json!("collinear.pts")
        });
        variant("dup-id.json", &|m| m["subjects"][1]["id"] = json!("s000"));
        variant("empty-id.json", &|m| m["subjects"][0]["id"] = json!(" "));
        variant("joy.json", &|m| {
            let happy = m["subjects"][0]["expressions"]["happy"].clone();
            m["subjects"][0]["expressions"]["joy"] = happy;
        });
        variant("phi.json", &|m| {
            let happy = m["subjects"][0]["expressions"]["happy"].clone();
            m["subjects"][0]["intensities"] = json!({ "happy": [ {
                "phi": 1.5, "image": happy["image"], "landmarks": happy["landmarks"] } ] });
        });
        variant("escape.json", &|m| m["subjects"][0]["neutral"]["image"] = json!("../face.png"));
        variant("no-landmarks.json", &|m| {
            m["subjects"][0]["neutral"]["landmarks"] = json!("s000/missing.pts")
        });
        variant("count.json", &|m| m["subjects"][1]["neutral"]["landmarks"] = json!("short.pts"));
        variant("scheme.json", &|m| m["subjects"][0]["neutral"]["landmarks"] = json!("short.pts"));
        variant("outside.json", &|m| {
            m["subjects"][0]["neutral"]["landmarks"] = json!("outside.pts")
        });
        variant("not-an-image.json", &|m| {
            m["subjects"][0]["neutral"]["image"] = json!("notes.png")
        });
        variant("raw.json", &|m| {
            m["frame"] = json!("raw");
            m["subjects"][0]["neutral"]["landmarks"] = json!("eyes.pts");
        });
        // Every neutral face a blank wall: the detector finds no face to learn the placement on.
        image::RgbaImage::from_pixel(256, 256, image::Rgba([120, 130, 140, 255]))
            .save(self.at("ds/wall.png"))
            .unwrap();
        variant("faceless.json", &|m| each(m, &|s| s["neutral"]["image"] = json!("wall.png")));
        variant("format.json", &|m| m["format"] = json!("facefuse-datasets"));
        variant("version.json", &|m| m["version"] = json!(9));
        variant("structure.json", &|m| m["subjects"][0]["neutral"] = json!("s000/neutral.png"));
        variant("no-subjects.json", &|m| m["subjects"] = json!([]));
        let text = serde_json::to_string_pretty(&manifest).unwrap();
        self.write("ds/cut.json", &text[..text.len() / 2]);

        // The same faces with every landmark file changed by `change`, written beside its own
        // as NAME.SUFFIX.pts, in the scheme `scheme`.
        type Change<'a> = &'a dyn Fn(&[Vec2]) -> Vec<Vec2>;
        let relandmarked = |name: &str, suffix: &str, scheme: &str, change: Change| {
            variant(name, &|m| {
                m["landmark_scheme"] = json!(scheme);
                let one = |face: &mut Value| {
                    let name = face["landmarks"].as_str().unwrap().to_string();
                    let changed = name.replace(".pts", &format!(".{suffix}.pts"));
                    let ds = self.at("ds");
                    let shape = landmarks::read(&ds.join(&name), Origin::OneBased).unwrap();
                    std::fs::write(ds.join(&changed), pts(&change(&shape.points))).unwrap();
                    face["landmarks"] = json!(changed);
                };
                each(m, &|s| {
                    one(&mut s["neutral"]);
                    s["expressions"].as_object_mut().unwrap().values_mut().for_each(one);
                    s["intensities"] = json!({});
                })
            });
        };
        relandmarked("custom.json", "20", "custom", &|p| p[..20].to_vec());
        relandmarked("two-points.json", "2", "custom", &|p| p[..2].to_vec());
        // Two landmarks on one point in every face: the model's mean shape has them so too.
        relandmarked("dup-points.json", "dup", "ibug68", &|p| {
            let mut q = p.to_vec();
            q[41] = q[40];
            q
        });
        // A subject turned further than facefuse goes, among frontal ones.
        for ext in ["png", "pts"] {
            std::fs::copy(
                self.at(&format!("turned60.{ext}")),
                self.at(&format!("ds/turned60.{ext}")),
            )
            .unwrap();
        }
        variant("turned.json", &|m| {
            m["subjects"][0]["neutral"] =
                json!({ "image": "turned60.png", "landmarks": "turned60.pts" })
        });
    }

    /// `model.json`, trained on `ds`, and damaged copies.
    fn model(&self) {
        facefuse(self.root(), &["train", "--dataset", "ds", "--out", "model.json"]);
        let text = std::fs::read_to_string(self.at("model.json")).unwrap();
        let model: Value = serde_json::from_str(&text).unwrap();
        let variant = |name: &str, edit: &dyn Fn(&mut Value)| {
            let mut m = model.clone();
            edit(&mut m);
            self.write(name, serde_json::to_string_pretty(&m).unwrap());
        };
        self.write("model-cut.json", &text[..2000]);
        self.write("model-cut.txt", &text[..2000]);
        self.write("model.txt", &text);
        self.write("model-corrupt.json", format!("{}@{}", &text[..2000], &text[2000..]));
        self.write("model-untagged.json", &text[..5]);
        std::fs::create_dir(self.at("model-dir.json")).unwrap();
        variant("model-v1.json", &|m| {
            m["version"] = json!(1);
            m.as_object_mut().unwrap().remove("search");
        });
        variant("model-format.json", &|m| m["format"] = json!("facefuse-modl"));
        variant("model-version.json", &|m| m["version"] = json!(3));
        variant("model-structure.json", &|m| {
            m.as_object_mut().unwrap().remove("subjects");
        });
        variant("model-size.json", &|m| {
            m["shape_model"]["mean"].as_array_mut().unwrap().pop();
        });
        variant("model-dup.json", &|m| m["subjects"][1]["id"] = json!("s000"));
        variant("model-params.json", &|m| m["subjects"][1]["neutral"] = json!([0.0]));
        variant("model-eigen.json", &|m| m["shape_model"]["eigenvalues"][0] = json!(-1.0));
        variant("model-few.json", &|m| {
            m["expressions"]["happy"]["num_subjects"] = json!(1);
            for s in m["subjects"].as_array_mut().unwrap().iter_mut().skip(1) {
                s["expressions"].as_object_mut().unwrap().remove("happy");
            }
        });
        // Subjects the dataset does not have.
        variant("model-other.json", &|m| {
            for s in m["subjects"].as_array_mut().unwrap() {
                let id = s["id"].as_str().unwrap().replace('s', "x");
                s["id"] = json!(id);
            }
        });
    }

    /// Listings for `import list` and CK+ trees for `import ckplus`.
    fn listings(&self) {
        let header = "subject,expression,intensity,image,landmarks\n";
        let neutral = "anna,neutral,0,face.png,face.pts\n";
        let happy = "anna,happy,1,face.png,face.pts\n";
        let csv = |name: &str, body: &str| self.write(name, format!("{header}{body}"));
        self.write("list.txt", format!("{header}{neutral}"));
        self.write("list-bad.json", "[ { \"subject\": ");
        self.write("list-object.json", "{ \"subject\": \"anna\" }");
        self.write("list-empty.json", "[]");
        self.write("list-header.csv", format!("subject,expression,image,landmarks\n{neutral}"));
        csv("list-fields.csv", &format!("{neutral}anna,happy,1,face.png\n"));
        csv("list-intensity.csv", &format!("{neutral}anna,happy,high,face.png,face.pts\n"));
        csv("list-no-image.csv", &format!("{neutral}anna,happy,1,,face.pts\n"));
        self.write(
            "list-field.json",
            r#"[ { "subject": "anna", "expression": "neutral", "image": "face.png",
                   "landmarks": "face.pts", "mood": "fine" } ]"#,
        );
        csv("list-id.csv", "an/na,neutral,0,face.png,face.pts\n");
        csv("list-joy.csv", &format!("{neutral}anna,joy,1,face.png,face.pts\n"));
        csv("list-phi.csv", &format!("{neutral}anna,happy,2,face.png,face.pts\n"));
        csv("list-neutral-phi.csv", "anna,neutral,0.5,face.png,face.pts\n");
        csv("list-landmarks.csv", &format!("{neutral}anna,happy,1,face.png,missing.pts\n"));
        csv("list-image.csv", &format!("{neutral}anna,happy,1,missing.png,face.pts\n"));
        csv("list-outside.csv", &format!("{neutral}anna,happy,1,face.png,outside.pts\n"));
        csv("list-short.csv", &format!("{neutral}anna,happy,1,face.png,short.pts\n"));
        csv("list-twice.csv", &format!("{neutral}{happy}{neutral}"));
        csv("list-no-neutral.csv", happy);
        csv("list-cut.csv", "anna,neutral,0,truncated.png,face.pts\n");
        csv("list-eyes.csv", "anna,neutral,0,face.png,eyes.pts\n");
        csv("list-collinear.csv", "anna,neutral,0,face.png,collinear.pts\n");
        let long = "a".repeat(300);
        csv("list-long.csv", &format!("{long},neutral,0,face.png,face.pts\n"));

        // A CK+ tree whose only sequence has landmark files that do not parse.
        let seq = "S005/001/S005_001_0000000";
        for i in 1..=2 {
            std::fs::create_dir_all(self.at("ck-bad/cohn-kanade-images/S005/001")).unwrap();
            std::fs::copy(
                self.at("face.png"),
                self.at(&format!("ck-bad/cohn-kanade-images/{seq}{i}.png")),
            )
            .unwrap();
            self.write(&format!("ck-bad/Landmarks/{seq}{i}_landmarks.txt"), "1.0 2.0 3.0\n");
        }
        self.write(&format!("ck-bad/Emotion/{seq}2_emotion.txt"), "   1.0000000e+00\n");
        std::fs::create_dir(self.at("ck-none")).unwrap();
        std::fs::create_dir_all(self.at("ck-half/cohn-kanade-images")).unwrap();
        for dir in ["cohn-kanade-images/S005", "Landmarks", "Emotion"] {
            std::fs::create_dir_all(self.at("ck-empty").join(dir)).unwrap();
        }
    }
}
