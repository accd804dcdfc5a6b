//! The window's plan slots: which plan each face shows, which plan it wants, which failed, and
//! the plans built lately ([`PlanSlots`]).
//!
//! Plain data, no GPU or egui objects: the UI thread asks [`PlanSlots::next`] what a slot needs
//! for the state, does it (starts a build on a worker, or uploads a plan built lately), and
//! feeds back what came of it: [`PlanSlots::show`] for a plan uploaded to its slot,
//! [`PlanSlots::fail`] for one that could not be built or uploaded, [`PlanSlots::clear`] for a
//! slot the state no longer uses. The uploads themselves (`gpu::upload`, `gpu::release`) stay
//! with the UI thread, which owns the device's use by egui.

use std::collections::HashMap;
use std::sync::Arc;

use super::gpu::Slot;
use super::keys::{PlanKey, SampleKey};
use super::state::ViewState;
use crate::expression::Expression;
use crate::plan::{PlanInfo, SynthesisPlan};

/// Cells of the demo grid: one per expression of [`Expression::ALL`].
pub const NUM_DEMO_CELLS: usize = Expression::ALL.len();
/// Cells of plans of the face in each expression: the demo's, and contempt's for the mix mode.
pub const NUM_CELLS: usize = Expression::EVERY.len();

/// How many bytes of images the recent plans may hold (a 256² plan holds 0.75 MiB, a 512² one
/// 3 MiB, one on a 1920×1080 photo about 24 MiB).
pub const RECENT_BYTES: usize = 256 << 20;

/// A plan built, with what the UI shows about it.
#[derive(Clone, Debug)]
pub struct Built {
    /// What it was built from.
    pub key: PlanKey,
    /// The plan (shared by every slot that shows it and by the recent ones).
    pub plan: Arc<SynthesisPlan>,
    /// Its sample, distance and warnings.
    pub info: PlanInfo,
    /// How long building it took, milliseconds.
    pub build_ms: f64,
}

impl Built {
    /// Bytes of the plan's images (B, A and A'): nearly all of a plan's memory, the mesh being
    /// a few thousand vertices.
    pub fn num_bytes(&self) -> usize {
        let p = &self.plan;
        [&p.target, &p.sample_neutral, &p.sample_expression].map(|i| i.as_raw().len()).iter().sum()
    }
}

/// Plans built lately, for going back to one without building it again: the most recent last,
/// the oldest forgotten beyond a byte limit (the newest is kept whatever its size).
#[derive(Debug)]
pub struct RecentPlans {
    /// Oldest first; one per key.
    plans: Vec<Built>,
    max_bytes: usize,
}

impl Default for RecentPlans {
    fn default() -> Self {
        RecentPlans::new(RECENT_BYTES)
    }
}

impl RecentPlans {
    /// No plans yet; those to come may hold `max_bytes` of images.
    pub fn new(max_bytes: usize) -> RecentPlans {
        RecentPlans { plans: Vec::new(), max_bytes }
    }

    /// The plan of `key`, if built lately.
    pub fn get(&self, key: &PlanKey) -> Option<&Built> {
        self.plans.iter().find(|b| &b.key == key)
    }

    /// Keeps `built` as the most recent plan (in place of an older one of its key), forgetting
    /// the oldest while the images held pass the limit.
    pub fn remember(&mut self, built: Built) {
        self.plans.retain(|b| b.key != built.key);
        self.plans.push(built);
        let mut bytes = self.num_bytes();
        while self.plans.len() > 1 && bytes > self.max_bytes {
            bytes -= self.plans.remove(0).num_bytes();
        }
    }

    /// Bytes of images held.
    pub fn num_bytes(&self) -> usize {
        self.plans.iter().map(Built::num_bytes).sum()
    }

    /// How many plans are held.
    pub fn num_plans(&self) -> usize {
        self.plans.len()
    }
}

/// What a slot needs to show the key it wants ([`PlanSlots::next`]).
#[derive(Debug)]
pub enum Next {
    /// Nothing: it shows the key, waits for it, or the key failed there.
    Nothing,
    /// It shows the key (or the key failed there) while it waits for another plan: stop waiting,
    /// that plan is stale.
    Cancel,
    /// The plan was built lately: upload it and [`PlanSlots::show`] it, no build needed (stop
    /// waiting for any other).
    Recent(Built),
    /// Build it (in place of whatever the slot waits for).
    Build(PlanKey),
}

/// The plans of the window's faces: the main view, the comparison and the demo cells.
#[derive(Debug, Default)]
pub struct PlanSlots {
    main: Option<Built>,
    compare: Option<Built>,
    demo: [Option<Built>; NUM_CELLS],
    /// The key each slot in use was last asked to show ([`PlanSlots::next`]): a plan for any
    /// other key is stale.
    wanted: HashMap<Slot, PlanKey>,
    /// The key that failed in each slot: not asked for again while the slot wants it.
    failed: HashMap<Slot, PlanKey>,
    recent: RecentPlans,
}

impl PlanSlots {
    /// The plan `slot` shows, if any.
    pub fn shown(&self, slot: Slot) -> Option<&Built> {
        match slot {
            Slot::Main => self.main.as_ref(),
            Slot::Compare => self.compare.as_ref(),
            Slot::Demo(i) => self.demo.get(i).and_then(Option::as_ref),
        }
    }

    /// The main view's plan, once one is built.
    pub fn main(&self) -> Option<&Built> {
        self.main.as_ref()
    }

    /// The comparison's plan, while comparing.
    pub fn compare(&self) -> Option<&Built> {
        self.compare.as_ref()
    }

    /// The cells that show a plan, with their index in [`Expression::EVERY`] (the demo's six,
    /// and contempt's in the mix mode).
    pub fn demo(&self) -> impl Iterator<Item = (usize, &Built)> {
        self.demo.iter().enumerate().filter_map(|(i, b)| b.as_ref().map(|b| (i, b)))
    }

    /// The key that failed in `slot`, while the slot still wants it.
    pub fn failed(&self, slot: Slot) -> Option<&PlanKey> {
        self.failed.get(&slot)
    }

    /// The plans built lately.
    pub fn recent(&self) -> &RecentPlans {
        &self.recent
    }

    /// What the comparison and each demo cell should show for `state` (`None`: the slot is not
    /// in use), once the main view is settled for this frame. The demo and the mix mode want the
    /// cells; neither compares.
    ///
    /// They follow the main face on screen, not the state's key, so that a face that cannot be
    /// built is reported once, by the main view, and they never run ahead of it. Their sample
    /// is the method's own: a picked sample is for the main view's method and expression.
    /// `trained` are the model's expressions: the mix mode wants a cell for each, the demo the
    /// six of [`Expression::ALL`].
    pub fn followers(
        &self,
        state: &ViewState,
        trained: &[Expression],
    ) -> Vec<(Slot, Option<PlanKey>)> {
        let main = self.main.as_ref().map(|b| &b.key);
        // The mix mode draws the demo's plans as one face.
        let cells_wanted = state.demo || state.mix.is_some();
        let compare = match (main, state.compare, cells_wanted) {
            (Some(key), Some(method), false) => {
                Some(PlanKey { method, sample: SampleKey::Auto, ..key.clone() })
            }
            _ => None,
        };
        let cells = Expression::EVERY.iter().enumerate().map(|(i, &expression)| {
            let wanted = (state.demo && i < NUM_DEMO_CELLS)
                || (state.mix.is_some() && trained.contains(&expression));
            let key = main.filter(|_| wanted);
            (
                Slot::Demo(i),
                key.map(|k| PlanKey { expression, sample: SampleKey::Auto, ..k.clone() }),
            )
        });
        std::iter::once((Slot::Compare, compare)).chain(cells).collect()
    }

    /// Whether `slot` wants the plan of `key`: a plan done for any other key is stale, and
    /// dropped.
    pub fn wants(&self, slot: Slot, key: &PlanKey) -> bool {
        self.wanted.get(&slot) == Some(key)
    }

    /// What `slot` needs to show `key`, given the plan it waits for (`pending`).
    ///
    /// A key that failed in the slot is not asked for again while the slot goes on wanting it;
    /// once it wants another, the failure is forgotten, and going back asks again.
    pub fn next(&mut self, slot: Slot, key: &PlanKey, pending: Option<&PlanKey>) -> Next {
        self.wanted.insert(slot, key.clone());
        if self.failed.get(&slot).is_some_and(|f| f != key) {
            self.failed.remove(&slot);
        }
        let shown = self.shown(slot).map(|b| &b.key) == Some(key);
        if shown || self.failed.get(&slot) == Some(key) {
            return if pending.is_some() { Next::Cancel } else { Next::Nothing };
        }
        if pending == Some(key) {
            return Next::Nothing;
        }
        match self.recent.get(key) {
            Some(built) => Next::Recent(built.clone()),
            None => Next::Build(key.clone()),
        }
    }

    /// Puts `built`, uploaded to `slot`, in the slot (replacing what it showed) and among the
    /// recent plans.
    pub fn show(&mut self, slot: Slot, built: Built) {
        self.failed.remove(&slot);
        self.recent.remember(built.clone());
        match slot {
            Slot::Main => self.main = Some(built),
            Slot::Compare => self.compare = Some(built),
            Slot::Demo(i) => {
                if let Some(cell) = self.demo.get_mut(i) {
                    *cell = Some(built);
                }
            }
        }
    }

    /// Notes that `key` could not be built (or uploaded) for `slot`, and puts `state` back where
    /// the window can follow it: a failed main face goes back to the face on screen, a failed
    /// comparison is switched off. A failed demo cell is emptied; returns whether it showed a
    /// face (whose GPU slot the caller then frees).
    pub fn fail(&mut self, slot: Slot, key: &PlanKey, state: &mut ViewState) -> bool {
        self.failed.insert(slot, key.clone());
        match slot {
            Slot::Main => {
                if let Some(b) = &self.main {
                    state.set_plan_key(&b.key);
                }
                false
            }
            Slot::Compare => {
                state.compare = None;
                false
            }
            Slot::Demo(i) => self.demo.get_mut(i).and_then(Option::take).is_some(),
        }
    }

    /// Empties a slot the state no longer uses (the comparison or the demo switched off), and
    /// forgets what it wanted and what failed there; returns whether it showed a face (whose GPU
    /// slot the caller then frees).
    pub fn clear(&mut self, slot: Slot) -> bool {
        self.wanted.remove(&slot);
        self.failed.remove(&slot);
        match slot {
            Slot::Main => self.main.take().is_some(),
            Slot::Compare => self.compare.take().is_some(),
            Slot::Demo(i) => self.demo.get_mut(i).and_then(Option::take).is_some(),
        }
    }
}

#[cfg(test)]
mod tests {
    use std::sync::OnceLock;

    use super::*;
    use crate::plan::{Method, PlanOptions, Target};
    use crate::viewer::Session;
    use crate::viewer::keys::TargetKey;

    /// One real plan (the built-in new face, happy, fusion), built once: what the slots do with
    /// a plan does not depend on what is in it.
    fn real_plan() -> &'static (Arc<SynthesisPlan>, PlanInfo) {
        static PLAN: OnceLock<(Arc<SynthesisPlan>, PlanInfo)> = OnceLock::new();
        PLAN.get_or_init(|| {
            let session = Session::builtin().unwrap();
            let person = crate::generator::subject(
                crate::generator::BUILTIN_SEED,
                crate::generator::BUILTIN_SUBJECTS,
            );
            let target = Target {
                id: None,
                image: person.render(None, 128),
                landmarks: person.landmarks_at(None, 128),
            };
            let options = PlanOptions::new(Method::Fusion, Expression::Happy);
            let (plan, info) =
                crate::plan::planner::build(&session.model, &session.dataset, &target, &options)
                    .unwrap();
            (Arc::new(plan), info)
        })
    }

    fn key(expression: Expression, method: Method) -> PlanKey {
        PlanKey { target: TargetKey::NewFace, expression, method, sample: SampleKey::Auto }
    }

    /// A plan for `key` (a plan of its own, so that which one a slot holds can be told apart).
    fn built(key: &PlanKey) -> Built {
        let (plan, info) = real_plan();
        Built {
            key: key.clone(),
            plan: Arc::new(plan.as_ref().clone()),
            info: info.clone(),
            build_ms: 50.0,
        }
    }

    /// A plan for `key` whose three images are `side`² pixels: 12·side² bytes.
    fn sized(key: &PlanKey, side: u32) -> Built {
        let mut plan = real_plan().0.as_ref().clone();
        for image in [&mut plan.target, &mut plan.sample_neutral, &mut plan.sample_expression] {
            *image = image::RgbaImage::new(side, side);
        }
        Built { plan: Arc::new(plan), ..built(key) }
    }

    fn is_build(next: &Next, want: &PlanKey) -> bool {
        matches!(next, Next::Build(k) if k == want)
    }

    const HAPPY: (Expression, Method) = (Expression::Happy, Method::Fusion);

    #[test]
    fn a_plan_for_a_key_the_slot_moved_away_from_is_stale() {
        let mut slots = PlanSlots::default();
        let (happy, sad) = (key(HAPPY.0, HAPPY.1), key(Expression::Sadness, Method::Fusion));
        assert!(is_build(&slots.next(Slot::Main, &happy, None), &happy));
        assert!(slots.wants(Slot::Main, &happy));
        // Asked for sadness before happy is done: happy, arriving, is stale.
        assert!(is_build(&slots.next(Slot::Main, &sad, Some(&happy)), &sad));
        assert!(!slots.wants(Slot::Main, &happy) && slots.wants(Slot::Main, &sad));
        // Waiting for sadness, nothing more to start.
        assert!(matches!(slots.next(Slot::Main, &sad, Some(&sad)), Next::Nothing));
        slots.show(Slot::Main, built(&sad));

        // Back on the face shown while a plan is under way: stop waiting for that plan.
        let fear = key(Expression::Fear, Method::Eri);
        assert!(is_build(&slots.next(Slot::Main, &fear, None), &fear));
        assert!(matches!(slots.next(Slot::Main, &sad, Some(&fear)), Next::Cancel));
        assert!(!slots.wants(Slot::Main, &fear));
        assert_eq!(slots.main().map(|b| &b.key), Some(&sad));
    }

    #[test]
    fn a_failed_key_is_not_asked_again_until_the_state_moves() {
        let mut slots = PlanSlots::default();
        let mut state = ViewState { demo: true, ..ViewState::default() };
        let main = state.plan_key();
        slots.next(Slot::Main, &main, None);
        slots.show(Slot::Main, built(&main));
        let fear_cell = Slot::Demo(2);
        let fear =
            slots.followers(&state, &Expression::ALL).into_iter().find(|(s, _)| *s == fear_cell);
        let fear = fear.and_then(|(_, key)| key).unwrap();
        assert_eq!(fear.expression, Expression::Fear);
        assert!(is_build(&slots.next(fear_cell, &fear, None), &fear));
        assert!(!slots.fail(fear_cell, &fear, &mut state), "the cell showed nothing");
        assert_eq!(slots.failed(fear_cell), Some(&fear));
        // Frame after frame, the same state: not asked again.
        for _ in 0..3 {
            assert!(matches!(slots.next(fear_cell, &fear, None), Next::Nothing));
        }
        // The state moves on (another method), then back: asked again.
        let eri = PlanKey { method: Method::Eri, ..fear.clone() };
        assert!(is_build(&slots.next(fear_cell, &eri, None), &eri));
        assert_eq!(slots.failed(fear_cell), None);
        assert!(is_build(&slots.next(fear_cell, &fear, None), &fear));

        // A cell that showed a face and then fails is emptied (its GPU face is to be freed).
        slots.show(fear_cell, built(&fear));
        assert!(slots.fail(fear_cell, &eri, &mut state));
        assert!(slots.shown(fear_cell).is_none());
    }

    #[test]
    fn a_failed_main_face_puts_the_state_back_and_a_failed_comparison_switches_off() {
        let mut slots = PlanSlots::default();
        let mut state = ViewState::default();
        let shown = state.plan_key();
        slots.next(Slot::Main, &shown, None);
        slots.show(Slot::Main, built(&shown));

        state.method = Method::Aam;
        let aam = state.plan_key();
        assert!(is_build(&slots.next(Slot::Main, &aam, None), &aam));
        assert!(!slots.fail(Slot::Main, &aam, &mut state));
        assert_eq!(state.plan_key(), shown, "the state did not go back to the face shown");
        assert!(matches!(slots.next(Slot::Main, &shown, None), Next::Nothing));
        // The user picks aam again: that is the state moving, so it is tried again.
        assert!(is_build(&slots.next(Slot::Main, &aam, None), &aam));

        state.method = Method::Fusion;
        state.compare = Some(Method::Aam);
        let (slot, compare) = slots.followers(&state, &Expression::ALL).swap_remove(0);
        let compare = compare.unwrap();
        assert_eq!((slot, compare.method), (Slot::Compare, Method::Aam));
        slots.next(Slot::Compare, &compare, None);
        slots.fail(Slot::Compare, &compare, &mut state);
        assert_eq!(state.compare, None);
        assert_eq!(slots.followers(&state, &Expression::ALL)[0], (Slot::Compare, None));
    }

    #[test]
    fn going_back_to_a_recent_plan_needs_no_build() {
        let mut slots = PlanSlots::default();
        let (happy, surprise) = (key(HAPPY.0, HAPPY.1), key(Expression::Surprise, Method::Eri));
        let first = built(&happy);
        slots.next(Slot::Main, &happy, None);
        slots.show(Slot::Main, first.clone());
        slots.next(Slot::Main, &surprise, None);
        slots.show(Slot::Main, built(&surprise));
        assert_eq!(slots.recent().num_plans(), 2);

        let Next::Recent(again) = slots.next(Slot::Main, &happy, None) else {
            panic!("happy is built again")
        };
        assert_eq!(again.key, happy);
        assert!(Arc::ptr_eq(&again.plan, &first.plan), "not the plan built first");
        slots.show(Slot::Main, again);
        assert_eq!(slots.main().map(|b| &b.key), Some(&happy));
        // Shown from the recent ones, it is the most recent again, not a second copy.
        assert_eq!(slots.recent().num_plans(), 2);
        assert!(matches!(slots.next(Slot::Main, &happy, None), Next::Nothing));
    }

    #[test]
    fn a_demo_cell_reuses_the_main_views_plan() {
        let mut slots = PlanSlots::default();
        let mut state = ViewState::default();
        let main = state.plan_key();
        slots.next(Slot::Main, &main, None);
        let shown = built(&main);
        slots.show(Slot::Main, shown.clone());

        state.demo = true;
        let mut builds = 0;
        for (slot, key) in slots.followers(&state, &Expression::ALL) {
            let Some(key) = key else {
                // No comparison in the demo, and no contempt cell (the demo shows the six).
                assert!(matches!(slot, Slot::Compare | Slot::Demo(6)), "{slot:?}");
                continue;
            };
            match slots.next(slot, &key, None) {
                Next::Build(k) => {
                    assert_ne!(k.expression, Expression::Happy);
                    builds += 1;
                }
                Next::Recent(b) => {
                    // The happy cell: the main face's plan, not a second build.
                    assert_eq!(slot, Slot::Demo(3));
                    assert!(Arc::ptr_eq(&b.plan, &shown.plan));
                    slots.show(slot, b);
                }
                other => panic!("{slot:?}: {other:?}"),
            }
        }
        assert_eq!(builds, NUM_DEMO_CELLS - 1);
        let cells: Vec<usize> = slots.demo().map(|(i, _)| i).collect();
        assert_eq!(cells, [3]);

        // The demo switched off: its cells are emptied, the one that showed a face says so.
        state.demo = false;
        let freed: Vec<Slot> = slots
            .followers(&state, &Expression::ALL)
            .into_iter()
            .filter(|(_, key)| key.is_none())
            .filter_map(|(slot, _)| slots.clear(slot).then_some(slot))
            .collect();
        assert_eq!(freed, [Slot::Demo(3)]);
        assert_eq!(slots.demo().count(), 0);
        assert!(!slots.wants(Slot::Demo(0), &key(Expression::Anger, Method::Fusion)));
    }

    #[test]
    fn the_followers_follow_the_face_on_screen() {
        let mut slots = PlanSlots::default();
        let mut state = ViewState { compare: Some(Method::Eri), ..ViewState::default() };
        // Nothing on screen yet: nothing follows.
        assert!(slots.followers(&state, &Expression::ALL).iter().all(|(_, key)| key.is_none()));
        let mut shown = state.plan_key();
        shown.sample = SampleKey::Subject("s002".into());
        slots.show(Slot::Main, built(&shown));
        // The state has moved on to another expression; the comparison stays with the face shown,
        // with eri's own sample.
        state.expression = Expression::Disgust;
        let followers = slots.followers(&state, &Expression::ALL);
        let expected = PlanKey { method: Method::Eri, sample: SampleKey::Auto, ..shown };
        assert_eq!(followers[0], (Slot::Compare, Some(expected)));
        assert_eq!(followers.len(), 1 + NUM_CELLS);
        assert!(followers[1..].iter().all(|(_, key)| key.is_none()));
    }

    #[test]
    fn the_recent_plans_keep_to_their_byte_limit() {
        // 64² images: 3 · 64 · 64 · 4 = 49 152 bytes a plan; room for two and a half.
        let one = 3 * 64 * 64 * 4;
        let mut recent = RecentPlans::new(one * 5 / 2);
        let keys: Vec<PlanKey> = Expression::ALL.iter().map(|&e| key(e, Method::Fusion)).collect();
        let held = |r: &RecentPlans| -> Vec<Expression> {
            r.plans.iter().map(|b| b.key.expression).collect()
        };
        recent.remember(sized(&keys[0], 64));
        recent.remember(sized(&keys[1], 64));
        assert_eq!(recent.num_bytes(), 2 * one);
        recent.remember(sized(&keys[2], 64));
        assert_eq!(held(&recent), [Expression::Disgust, Expression::Fear], "the oldest stays");
        assert_eq!(recent.num_bytes(), 2 * one);
        assert!(recent.get(&keys[0]).is_none());

        // Remembered again, a plan is the newest: the other one goes next.
        recent.remember(sized(&keys[1], 64));
        recent.remember(sized(&keys[3], 64));
        assert_eq!(held(&recent), [Expression::Disgust, Expression::Happy]);

        // A plan over the whole limit is kept alone: the newest is always there.
        recent.remember(sized(&keys[4], 128));
        assert_eq!(held(&recent), [Expression::Sadness]);
        assert_eq!(recent.num_bytes(), 4 * one);
        recent.remember(sized(&keys[5], 32));
        assert_eq!(held(&recent), [Expression::Surprise]);
    }
}
