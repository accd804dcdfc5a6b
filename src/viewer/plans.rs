//! Plans, and faces opened from files, prepared on worker threads, so that the window keeps
//! drawing, and φ keeps moving, meanwhile: a plan takes 40–100 ms, the first `aam` plan of a
//! target seconds (it trains the appearance model), and a large photo takes a while to decode.
//!
//! [`Builder::request`] starts a plan for a slot of the window; [`Builder::finished`] hands back
//! the ones done that the slot still waits for (a plan asked for again, or for something else
//! meanwhile, is dropped when it arrives). [`Builder::open`] and [`Builder::opened`] do the same
//! for faces read from files. Uploading to the GPU stays with the UI thread, which owns the
//! device's use by egui.

use std::collections::HashMap;
use std::panic::AssertUnwindSafe;
use std::path::PathBuf;
use std::sync::{Arc, mpsc};
use std::time::Instant;

use super::Session;
use super::gpu::Slot;
use super::keys::{PlanKey, SampleKey};
use super::targets::{make_target, read_face};
use crate::plan::planner;
use crate::plan::{PlanInfo, PlanOptions, SynthesisPlan, Target};

/// A plan done, for the slot that asked.
pub struct Finished {
    /// The slot it was asked for.
    pub slot: Slot,
    /// What it was built from.
    pub key: PlanKey,
    /// The target it was built for, with its display name (for the viewer to keep).
    pub target: Option<(String, Target)>,
    /// The plan and its information, or why there is none.
    pub result: Result<(SynthesisPlan, PlanInfo), String>,
    /// Milliseconds from the request to the plan.
    pub build_ms: f64,
}

/// A face read from files: its name (the image's file stem) and the face, or why not.
pub struct Opened {
    /// The image's file stem.
    pub name: String,
    /// The landmark file read.
    pub landmarks: PathBuf,
    /// The face, or the problem, naming the file.
    pub result: Result<Target, String>,
}

/// Starts plans on worker threads and collects them.
pub struct Builder {
    session: Arc<Session>,
    /// What each slot waits for.
    pending: HashMap<Slot, PlanKey>,
    send: mpsc::Sender<Finished>,
    receive: mpsc::Receiver<Finished>,
    /// Faces being read.
    opening: usize,
    send_opened: mpsc::Sender<Opened>,
    receive_opened: mpsc::Receiver<Opened>,
}

impl Builder {
    /// A builder for plans on `session`'s data.
    pub fn new(session: Arc<Session>) -> Builder {
        let (send, receive) = mpsc::channel();
        let (send_opened, receive_opened) = mpsc::channel();
        Builder {
            session,
            pending: HashMap::new(),
            send,
            receive,
            opening: 0,
            send_opened,
            receive_opened,
        }
    }

    /// What `slot` waits for, if anything.
    pub fn pending(&self, slot: Slot) -> Option<&PlanKey> {
        self.pending.get(&slot)
    }

    /// How many plans are being built.
    pub fn waiting(&self) -> usize {
        self.pending.len()
    }

    /// How many faces are being read.
    pub fn reading(&self) -> usize {
        self.opening
    }

    /// Whether no plan is being built and no face read.
    pub fn is_idle(&self) -> bool {
        self.pending.is_empty() && self.opening == 0
    }

    /// Starts reading a face from an image and its landmark file (as `facefuse export --target`
    /// reads one); `ctx` is asked to repaint when it is read.
    pub fn open(&mut self, ctx: &egui::Context, image: PathBuf, landmarks: PathBuf) {
        let (send, ctx) = (self.send_opened.clone(), ctx.clone());
        let file = landmarks.clone();
        let job = move || {
            let name =
                image.file_stem().map_or("face".into(), |s| s.to_string_lossy().into_owned());
            let read = || read_face(&image, &landmarks);
            let result = std::panic::catch_unwind(read).unwrap_or_else(|_| {
                Err(format!("{}: reading it failed unexpectedly", image.display()))
            });
            let _ = send.send(Opened { name, landmarks, result });
            ctx.request_repaint();
        };
        match std::thread::Builder::new().name("facefuse open".into()).spawn(job) {
            Ok(_) => self.opening += 1,
            Err(e) => {
                let _ = self.send_opened.send(Opened {
                    name: "face".into(),
                    landmarks: file,
                    result: Err(format!("cannot start a thread to read the face: {e}")),
                });
            }
        }
    }

    /// The faces read since the last call.
    pub fn opened(&mut self) -> Vec<Opened> {
        let done: Vec<Opened> = self.receive_opened.try_iter().collect();
        self.opening = self.opening.saturating_sub(done.len());
        done
    }

    /// Starts building `key` for `slot` (unless that is already under way), on `target` when the
    /// viewer has it and otherwise on the target the key names. `ctx` is asked to repaint when
    /// the plan is done.
    pub fn request(
        &mut self,
        ctx: &egui::Context,
        slot: Slot,
        key: PlanKey,
        target: Option<Target>,
    ) {
        if self.pending.get(&slot) == Some(&key) {
            return;
        }
        self.pending.insert(slot, key.clone());
        let (session, send, ctx) = (self.session.clone(), self.send.clone(), ctx.clone());
        let asked = key.clone();
        let job = move || {
            let start = Instant::now();
            let wanted = key.clone();
            // The face made here comes back even when its plan fails, so that the viewer can
            // show the photo with the reason.
            let work = move || -> (Option<(String, Target)>, Result<_, String>) {
                let (made, target) = match target {
                    Some(t) => (None, t),
                    None => match make_target(&session, &wanted.target) {
                        Ok((name, t)) => (Some(name), t),
                        Err(e) => return (None, Err(e)),
                    },
                };
                let plan = build(&session, &target, &wanted);
                (made.map(|name| (name, target)), plan)
            };
            let (target, result) =
                std::panic::catch_unwind(AssertUnwindSafe(work)).unwrap_or_else(|_| {
                    (None, Err("building the plan failed unexpectedly (see the log)".into()))
                });
            let build_ms = start.elapsed().as_secs_f64() * 1e3;
            // The viewer may be gone (its window closed); then nobody waits for this.
            let _ = send.send(Finished { slot, key, target, result, build_ms });
            ctx.request_repaint();
        };
        let spawned = std::thread::Builder::new().name("facefuse plan".into()).spawn(job);
        if let Err(e) = spawned {
            // The plan's failure, so that the slot reports it and does not ask every frame.
            let result = Err(format!("cannot start a thread for the plan: {e}"));
            let _ =
                self.send.send(Finished { slot, key: asked, target: None, result, build_ms: 0.0 });
        }
    }

    /// Stops waiting for `slot`'s plan (its result is dropped when it arrives).
    pub fn forget(&mut self, slot: Slot) {
        self.pending.remove(&slot);
    }

    /// The plans done since the last call that their slots still wait for.
    pub fn finished(&mut self) -> Vec<Finished> {
        let mut done = Vec::new();
        while let Ok(f) = self.receive.try_recv() {
            if self.pending.get(&f.slot) == Some(&f.key) {
                self.pending.remove(&f.slot);
                done.push(f);
            }
        }
        done
    }
}

/// The plan of `key` on `target`.
fn build(
    session: &Session,
    target: &Target,
    key: &PlanKey,
) -> Result<(SynthesisPlan, PlanInfo), String> {
    let sample = match &key.sample {
        SampleKey::Subject(id) => planner::SampleChoice::Subject(id.clone()),
        SampleKey::Auto => planner::SampleChoice::Auto,
    };
    let options = PlanOptions::new(key.method, key.expression);
    session.planner().plan(target, &options, &sample).map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::expression::Expression;
    use crate::plan::Method;
    use crate::viewer::keys::TargetKey;

    fn key(expression: Expression, method: Method) -> PlanKey {
        PlanKey { target: TargetKey::NewFace, expression, method, sample: SampleKey::Auto }
    }

    /// Waits for `n` plans, with a generous limit (debug builds on two cores).
    fn wait(builder: &mut Builder, n: usize) -> Vec<Finished> {
        let start = Instant::now();
        let mut done = Vec::new();
        while done.len() < n && !builder.is_idle() {
            assert!(start.elapsed().as_secs() < 300, "plans not done after 5 minutes");
            std::thread::sleep(std::time::Duration::from_millis(5));
            done.extend(builder.finished());
        }
        done
    }

    #[test]
    fn a_slot_gets_the_plan_it_waits_for_and_no_stale_one() {
        let session = Arc::new(Session::builtin().unwrap());
        let mut builder = Builder::new(session);
        let ctx = egui::Context::default();
        // Asked for happy, then surprise, before either is done: only surprise arrives.
        builder.request(&ctx, Slot::Main, key(Expression::Happy, Method::Fusion), None);
        builder.request(&ctx, Slot::Main, key(Expression::Surprise, Method::Fusion), None);
        builder.request(&ctx, Slot::Compare, key(Expression::Surprise, Method::Eri), None);
        assert_eq!(builder.waiting(), 2);
        assert_eq!(builder.pending(Slot::Main), Some(&key(Expression::Surprise, Method::Fusion)));
        let mut done = wait(&mut builder, 2);
        assert!(builder.is_idle());
        // The happy plan may finish last; it is dropped all the same.
        std::thread::sleep(std::time::Duration::from_millis(50));
        done.extend(builder.finished());
        done.sort_by_key(|f| f.slot != Slot::Main);
        let got: Vec<_> = done.iter().map(|f| (f.slot, f.key.clone())).collect();
        assert_eq!(
            got,
            [
                (Slot::Main, key(Expression::Surprise, Method::Fusion)),
                (Slot::Compare, key(Expression::Surprise, Method::Eri)),
            ]
        );
        for f in &done {
            let (plan, info) = f.result.as_ref().unwrap();
            assert_eq!((info.expression, info.method), (f.key.expression, f.key.method));
            assert_eq!(plan.size(), (256, 256));
            // The built-in new face was made by the worker, for the viewer to keep.
            let (name, target) = f.target.as_ref().unwrap();
            assert_eq!(name, "s080 (new face)");
            assert_eq!(target.image.dimensions(), (256, 256));
        }
    }

    #[test]
    fn a_failure_comes_back_as_a_message() {
        let session = Arc::new(Session::builtin().unwrap());
        let mut builder = Builder::new(session);
        let ctx = egui::Context::default();
        let missing = PlanKey {
            target: TargetKey::Subject("s999".into()),
            ..key(Expression::Fear, Method::Fusion)
        };
        builder.request(&ctx, Slot::Demo(2), missing.clone(), None);
        let done = wait(&mut builder, 1);
        assert_eq!(done.len(), 1);
        assert_eq!((done[0].slot, &done[0].key), (Slot::Demo(2), &missing));
        assert_eq!(
            done[0].result.as_ref().err().map(String::as_str),
            Some("subject 's999' is not in the dataset")
        );
    }

    #[test]
    fn an_appearance_model_is_trained_once_for_all_who_ask() {
        let session = Session::builtin().unwrap();
        let planner = session.planner();
        // Two plans asking at once get the one model.
        let (a, b) = std::thread::scope(|s| {
            let one = s.spawn(|| planner.appearance_model(None));
            let two = s.spawn(|| planner.appearance_model(None));
            (one.join().unwrap().unwrap(), two.join().unwrap().unwrap())
        });
        assert!(Arc::ptr_eq(&a, &b));
        assert!(Arc::ptr_eq(&a, &planner.appearance_model(None).unwrap()));
        // Leaving a subject out is another model.
        let without = planner.appearance_model(Some("s000")).unwrap();
        assert!(!Arc::ptr_eq(&a, &without));
        assert_eq!(session.caches.num_appearance_models(), 2);
    }
}
