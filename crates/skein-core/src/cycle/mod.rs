//! The receding-horizon cycle of Sect. 3.2 (steps 3–5, Fig. 2–3): the pieces of an agent's
//! cycle that are pure functions of agreed data — the formation verdict of a leader plan, the
//! decision rule, and the agreement state machine.
//!
//! One cycle (an *epoch*, every 1/planner-rate s, the same instants for every agent):
//!
//! ```text
//! step 0        own region C_i from the sensor view                      (step 1)
//! steps 1..d    Algorithm 1 over the graph, one round per control step    (step 2)
//! step d        candidate leader plan from x₀(t_k + Δt1), inside C; its verdict
//! steps d..n1   flood: keep the cheapest candidate (ties: lower id) with its verdict,
//!               AND the "inside T_i" flags                                (steps 3–4)
//! step n1       (t_k + Δt1) commit: keep f1 / switch / goal seeking       (step 5)
//! ```
//!
//! Because the winning plan travels with the verdict its author computed, every agent applies
//! the same decision to the same data, bit for bit, even when their fields of view differ: no
//! agent re-derives the decision from its own (possibly different) region.
//!
//! **Verdict** (step 5, stronger than the paper): template f *fits along* a plan when every slot
//! c(t) + Δp_f with the vehicle's ball (radius r + a margin) is inside the common region at
//! every instant of the plan. The region is convex and the slot's path on each piece is a cubic
//! Bézier curve, so checking its four control points is exact for the whole piece. The paper
//! checks only c(t0 + Δt3); we use that as the fallback switching point.
//!
//! **Decision**: keep f1 while it fits along the plan; at prediction epochs (2 Hz by default)
//! a higher-priority template that fits along replaces it after `hysteresis` consecutive
//! checks ([`FormationSelector`]). When f1 does not fit, the highest-priority template that
//! fits along the plan is formed at the plan's start (a switch in place), or else a *lower*
//! priority template that fits at the start or the end of the plan; none: goal seeking.
//! Switching back up only through the selector keeps the team from flipping between two
//! templates in front of a corridor.

mod commit;
mod propose;

pub use commit::{baseline_decision, commit_rule, Commit, CommitView, Step5};
pub use propose::{abstain, propose, ProposeInput, Proposed};

use serde::{Deserialize, Serialize};

use crate::dynamics::Vec3;
use crate::formation::{FormationId, FormationSelector, FormationTemplate};
use crate::geometry::HPolytope;
use crate::graph::AgentSet;
use crate::message::{Candidate, JamNote, PassageClaim, Proposal, Stage, Verdict, PASSAGE_CLAIMS};
use crate::planner::leader::{control_points, MpcSettings};
use crate::planner::switching::{DeadlockMonitor, SwitchSettings, TargetSet};
use crate::trajectory::Trajectory;

/// Settings of the receding-horizon cycle (scenario `[planner]`, docs/cycle.md).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CycleParams {
    /// The leader MPC (horizon Δt3).
    pub leader_mpc: MpcSettings,
    /// The switching / goal-seeking planner.
    pub switch: SwitchSettings,
    /// The sets T_i of eq. (14).
    pub target_set: TargetSet,
    /// Vehicle radius r, m.
    pub radius: f64,
    /// Extra distance kept between vehicles beyond 2r while planning, m.
    pub margin: f64,
    /// Extra distance kept between a formation slot's ball and the region's faces, m (covers
    /// the consensus law's tracking error).
    pub fit_margin: f64,
    /// Control steps from the epoch start to the commit instant t_k + Δt1.
    pub commit_steps: u32,
    /// The control period, s.
    pub control_period: f64,
    /// Formations are predicted every this many epochs (4 Hz / 2 Hz = 2).
    pub prediction_every: u64,
    /// Consecutive fits before the team moves up to a higher-priority template.
    pub hysteresis: u32,
    /// Re-assign slots at a switch to minimise the travelled distances (Hungarian); off: the
    /// paper's fixed slot indices.
    pub assign_slots: bool,
    /// Deadlock detection and the detour used to resolve it.
    pub deadlock: DeadlockMonitor,
    /// The framework, or one of the baselines it is compared with.
    pub baseline: Baseline,
    /// Route guidance while goal seeking (`agent/guide.rs`): None flies straight at the goal,
    /// as the paper's cycle does.
    pub route: Option<crate::planner::route::RouteSettings>,
    /// Goal seeking through a bottleneck ends in a formation at a stage past it, found on the
    /// route (`agent/guide.rs`), not at the target. Off by default: measured on the `rooms`
    /// family it costs time (the team stops to re-form at every door) for little more time in
    /// formation (docs/cycle.md).
    pub reform_after_bottleneck: bool,
    /// Goal-seeking agents pass single-file passages one at a time in an agreed order, the
    /// others waiting outside (agent/passage.rs). Framework only, with routes.
    pub passage_order: bool,
    /// Agents that fly their own plans give way to a jammed one, in an agreed order
    /// (agent/give_way.rs); off: deadlocks are left to the detours alone.
    pub give_way: bool,
}

impl CycleParams {
    /// Whether the give-way rule runs (agent/give_way.rs): set, in the framework's cycle, with
    /// routes (the paper's cycle has none).
    pub fn gives_way(&self) -> bool {
        self.give_way && self.baseline == Baseline::Framework && self.route.is_some()
    }
}

/// What the cycle runs: the paper's framework or a baseline for comparison.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Baseline {
    /// The framework of Sect. 3.2.
    #[default]
    Framework,
    /// Consensus only: the formation is never changed and no formation check steers the leader
    /// (the leader plans with its own body only) — shows why the framework is needed.
    ConsensusOnly,
    /// Motion planning only (the paper's Remark 2): every agent always plans its own path to its
    /// slot at the leader's next target with the switching planner; no consensus flight.
    MpcOnly,
}

/// Where a position-time or spatial region is, for the verdict.
#[derive(Debug, Clone, Copy)]
pub enum RegionView<'a> {
    /// A 3-D region (m).
    Space(&'a HPolytope<3>),
    /// A position-time region whose time axis starts at `t0` (s, absolute).
    PositionTime {
        /// The region.
        region: &'a HPolytope<4>,
        /// Absolute time of its t = 0, s.
        t0: f64,
    },
}

impl RegionView<'_> {
    /// Whether the ball of radius `m` (m, spatial) around `p` (m) at absolute time `t` (s) is
    /// inside.
    pub fn holds(&self, p: &Vec3, t: f64, m: f64) -> bool {
        match self {
            RegionView::Space(r) => r.contains_ball(p, m, 0.0),
            RegionView::PositionTime { region, t0 } => region.a.iter().zip(&region.b).all(|(a, b)| {
                let s = Vec3::new(a.x, a.y, a.z);
                s.dot(p) + a.w * (t - t0) + m * s.norm() <= *b
            }),
        }
    }
}

/// The formation verdict of a leader plan (see the module docs). `region` is the common region
/// for the vehicle's centre (already pulled in by r); `margin` (m) is kept in addition.
pub fn verdict(plan: &Trajectory, region: &RegionView<'_>, templates: &[FormationTemplate], margin: f64) -> Verdict {
    let t_start = plan.start_time();
    let t_end = plan.end_time();
    let start = plan.state_at(t_start).p;
    let end = plan.final_state().p;
    let mut along = 0u32;
    let mut at = Vec::with_capacity(templates.len());
    for (f, tpl) in templates.iter().enumerate() {
        let fits_at = |c: &Vec3, t: f64| tpl.offsets.iter().all(|o| region.holds(&(c + o), t, margin));
        let at_start = fits_at(&start, t_start);
        let mut ok = at_start;
        'pieces: for s in plan.segments() {
            if !ok {
                break;
            }
            let (pc, _) = control_points(&s.start, &s.jerk, s.duration);
            for (k, p) in pc.iter().enumerate() {
                if !fits_at(p, s.t0 + s.duration * k as f64 / 3.0) {
                    ok = false;
                    break 'pieces;
                }
            }
        }
        if ok && f < 32 {
            along |= 1 << f;
        }
        at.push(if at_start {
            Some(start)
        } else if fits_at(&end, t_end) {
            Some(end)
        } else {
            None
        });
    }
    Verdict { along, at }
}

/// What the team does after a cycle's agreement.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "decision", rename_all = "snake_case")]
pub enum Decision {
    /// Keep the formation and fly the agreed leader plan with the consensus law.
    Keep,
    /// Switch to formation `to` around the reference point `c` (m).
    Switch {
        /// The new formation.
        to: FormationId,
        /// Its reference point, m.
        c: Vec3,
    },
    /// No formation fits: every agent plans to its own goal.
    GoalSeek,
}

/// Template ids, highest priority first (ties: lower id).
pub(crate) fn by_priority(templates: &[FormationTemplate]) -> Vec<FormationId> {
    let mut order: Vec<FormationId> = (0..templates.len() as u32).map(FormationId).collect();
    order.sort_by(|a, b| templates[b.0 as usize].priority.cmp(&templates[a.0 as usize].priority).then(a.cmp(b)));
    order
}

/// The decision rule of step 5 (module docs). `prediction`: whether this epoch predicts
/// formations (may move up in priority). `selector` is updated only at prediction epochs.
pub fn decide(
    templates: &[FormationTemplate],
    current: FormationId,
    v: &Verdict,
    prediction: bool,
    selector: &mut FormationSelector,
) -> Decision {
    let along = |f: FormationId| f.0 < 32 && (v.along >> f.0) & 1 == 1;
    let at = |f: FormationId| v.at.get(f.0 as usize).copied().flatten();
    if prediction {
        match selector.choose(templates, current, along) {
            Some(f) if f == current => return Decision::Keep,
            Some(f) => {
                if let Some(c) = at(f) {
                    return Decision::Switch { to: f, c };
                }
            }
            None => {}
        }
    } else if along(current) {
        return Decision::Keep;
    }
    let order = by_priority(templates);
    if let Some(&f) = order.iter().find(|&&f| f != current && along(f)) {
        if let Some(c) = at(f) {
            return Decision::Switch { to: f, c };
        }
    }
    Decision::GoalSeek
}

/// The highest-priority template (goal seeking heads for its slots at the leader's target).
pub fn best_template(templates: &[FormationTemplate]) -> FormationId {
    by_priority(templates)[0]
}

/// Passage claims as a proposal may carry them: at most [`PASSAGE_CLAIMS`], finite, strictly
/// by agent id, each from an agent whose proposal was merged.
fn claims_valid(claims: &[PassageClaim], heard: &AgentSet) -> bool {
    claims.len() <= PASSAGE_CLAIMS
        && claims.windows(2).all(|w| w[0].agent < w[1].agent)
        && claims.iter().all(|c| {
            c.entry.iter().chain(&c.exit).all(|v| v.is_finite()) && c.to_entry.is_finite() && heard.contains(c.agent)
        })
}

fn notes_valid(notes: &[JamNote], heard: &AgentSet) -> bool {
    notes.len() <= PASSAGE_CLAIMS
        && notes.windows(2).all(|w| w[0].agent < w[1].agent)
        && notes
            .iter()
            .all(|n| n.from.iter().chain(&n.to).chain([&n.key]).all(|v| v.is_finite()) && heard.contains(n.agent))
}

/// The better of two stages for the agreement (see [`Agreement::receive`]).
fn better_stage<'a>(a: Option<&'a Stage>, b: Option<&'a Stage>) -> Option<&'a Stage> {
    match (a, b) {
        (Some(x), Some(y)) => {
            let point = |p: &Vec3, q: &Vec3| p.x.total_cmp(&q.x).then(p.y.total_cmp(&q.y)).then(p.z.total_cmp(&q.z));
            // Fewer moved goals first, then slot by slot.
            let moved = || {
                x.moved.len().cmp(&y.moved.len()).then_with(|| {
                    x.moved.iter().zip(&y.moved).fold(std::cmp::Ordering::Equal, |o, (p, q)| {
                        o.then(p.slot.cmp(&q.slot)).then_with(|| point(&p.at, &q.at))
                    })
                })
            };
            let order =
                (x.kind, x.formation).cmp(&(y.kind, y.formation)).then_with(|| point(&x.c, &y.c)).then_with(moved);
            Some(if order.is_le() { x } else { y })
        }
        (x, None) => x,
        (None, y) => y,
    }
}

/// The agreement of one cycle as a state machine: the cheapest candidate with its verdict,
/// and the AND of the ready flags. Sends only when its view changed, so that a flood over a
/// graph of diameter d settles after d rounds.
#[derive(Debug, Clone, PartialEq)]
pub struct Agreement {
    proposal: Proposal,
    dirty: bool,
}

impl Agreement {
    /// Starts with the agent's own proposal (to be sent).
    pub fn new(own: Proposal) -> Self {
        Self { proposal: own, dirty: true }
    }

    /// The epoch agreed on.
    pub fn epoch(&self) -> u64 {
        self.proposal.candidate.epoch
    }

    /// Takes a neighbour's proposal. Another epoch, non-finite data or a verdict of the wrong
    /// size: ignored, `false`.
    pub fn receive(&mut self, p: &Proposal, templates: usize) -> bool {
        let c = &p.candidate;
        let finite = c.start.is_finite()
            && c.t0.is_finite()
            && c.step > 0.0
            && !c.cost.is_nan()
            && c.jerks.iter().all(|j| j.iter().all(|v| v.is_finite()))
            && p.verdict.at.iter().flatten().all(|q| q.iter().all(|v| v.is_finite()))
            && p.route.iter().all(|q| q.iter().all(|v| v.is_finite()))
            && p.stage.as_ref().is_none_or(|st| {
                st.c.iter().all(|v| v.is_finite())
                    && (st.formation.0 as usize) < templates
                    && st.moved_valid(usize::MAX)
            })
            && claims_valid(&p.passages, &p.heard)
            && notes_valid(&p.jams, &p.heard)
            && p.switch.is_none_or(|n| {
                n.c.iter().all(|v| v.is_finite()) && n.started.is_finite() && (n.to.0 as usize) < templates
            });
        if c.epoch != self.epoch()
            || !finite
            || p.verdict.at.len() != templates
            || p.route.len() > crate::message::ROUTE_POINTS
        {
            return false;
        }
        if self.proposal.heard.union_with(&p.heard) {
            self.dirty = true;
        }
        if self.proposal.planned.union_with(&p.planned) {
            self.dirty = true;
        }
        let mine = &self.proposal.candidate;
        // An empty candidate (a switching or rejoining agent's) never beats a real plan; a plan
        // made in the complete common region beats one made in a region that may be larger
        // (a lost batch left its author's coverage short): any complete region is the true
        // intersection, so its plan and verdict hold for everyone, whatever their own regions
        // lack. Then the cheaper, then the lower id: a total order, so the flood settles on one.
        let real = |x: &Candidate| !x.jerks.is_empty();
        let key = |x: &Candidate, complete: bool| (!real(x), !complete);
        let (kc, km) = (key(c, p.complete), key(mine, self.proposal.complete));
        let better = kc < km || (kc == km && (c.cost < mine.cost || (c.cost == mine.cost && c.origin < mine.origin)));
        if better {
            self.proposal.candidate = c.clone();
            self.proposal.verdict = p.verdict.clone();
            self.proposal.route.clone_from(&p.route);
            self.proposal.complete = p.complete;
            self.proposal.members.clone_from(&p.members);
            self.dirty = true;
        }
        // The stage: any found beats none; of two, the lower (kind, template id, point) — a total
        // order, so the flood settles on the same one whatever the order messages came in.
        let stage = better_stage(self.proposal.stage.as_ref(), p.stage.as_ref());
        if stage != self.proposal.stage.as_ref() {
            self.proposal.stage = stage.cloned();
            self.dirty = true;
        }
        // The passage claims: a union by agent (each agent's claim of an epoch is one value).
        for cl in &p.passages {
            if let Err(k) = self.proposal.passages.binary_search_by_key(&cl.agent, |c| c.agent) {
                self.proposal.passages.insert(k, *cl);
                self.dirty = true;
            }
        }
        // The jam notes: a union by agent, as the claims.
        for n in &p.jams {
            if let Err(k) = self.proposal.jams.binary_search_by_key(&n.agent, |c| c.agent) {
                self.proposal.jams.insert(k, *n);
                self.dirty = true;
            }
        }
        // The switch someone flies: the earliest (a total order).
        let note = crate::message::SwitchNote::earlier(self.proposal.switch, p.switch);
        if note != self.proposal.switch {
            self.proposal.switch = note;
            self.dirty = true;
        }
        if self.proposal.ready && !p.ready {
            self.proposal.ready = false;
            self.dirty = true;
        }
        true
    }

    /// Marks the proposal to be sent again (a refresh: a lost copy is not the last word).
    pub fn refresh(&mut self) {
        self.dirty = true;
    }

    /// Marks what was sent as the last word: only a later change is sent again (an agreement
    /// retired to the past epochs, whose flood goes on only with late news).
    pub fn settle(&mut self) {
        self.dirty = false;
    }

    /// The proposal to broadcast, if it changed since the last one.
    pub fn outgoing(&mut self) -> Option<Proposal> {
        std::mem::take(&mut self.dirty).then(|| self.proposal.clone())
    }

    /// The agreement so far.
    pub fn proposal(&self) -> &Proposal {
        &self.proposal
    }
}

/// A candidate's plan as a trajectory.
pub fn candidate_trajectory(c: &Candidate) -> Trajectory {
    Trajectory::from_jerks(c.t0, c.start, &c.jerks.iter().map(|j| (c.step, *j)).collect::<Vec<_>>())
}

/// A trajectory on a uniform grid as a path message (`None` if its pieces are not uniform).
pub fn path_message(epoch: u64, origin: crate::graph::AgentId, tr: &Trajectory) -> Option<Candidate> {
    let segs = tr.segments();
    let step = segs.first()?.duration;
    segs.iter().all(|s| (s.duration - step).abs() <= 1e-9 * step.max(1.0)).then(|| Candidate {
        epoch,
        next: epoch + 1,
        pace: 1,
        cost: 0.0,
        origin,
        t0: tr.start_time(),
        start: segs[0].start,
        step,
        jerks: segs.iter().map(|s| s.jerk).collect(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dynamics::State;
    use crate::message::{MovedGoal, StageKind};

    fn templates() -> Vec<FormationTemplate> {
        vec![FormationTemplate::grid("square", 2, 4, 0.8), FormationTemplate::line("line", 1, 4, 0.4)]
    }

    /// A straight plan from x = 0 to x = 2 at y = 0 inside a corridor |y| ≤ w.
    fn setup(w: f64) -> (Trajectory, HPolytope<3>) {
        let tr = Trajectory::from_jerks(
            0.0,
            State::at_rest(Vec3::new(0.0, 0.0, 1.0)),
            &[(1.0, Vec3::new(1.0, 0.0, 0.0)), (1.0, Vec3::new(-1.0, 0.0, 0.0))],
        );
        let region = HPolytope::<3>::from_box(&Vec3::new(-1.0, -w, 0.0), &Vec3::new(3.0, w, 2.0));
        (tr, region)
    }

    #[test]
    fn verdict_tests_every_slot_along_the_plan() {
        let t = templates();
        // Wide: both fit along.
        let (tr, wide) = setup(2.0);
        let v = verdict(&tr, &RegionView::Space(&wide), &t, 0.0);
        assert_eq!(v.along, 0b11);
        // Narrow (0.5 m half-width): the square's ±0.4 slots with a 0.15 ball do not fit.
        let (_, narrow) = setup(0.5);
        let v = verdict(&tr, &RegionView::Space(&narrow), &t, 0.15);
        let line_along = t[1].offsets.iter().all(|o| o.y.abs() + 0.15 <= 0.5);
        assert_eq!(v.along & 1, 0);
        assert_eq!(v.along >> 1 & 1, u32::from(line_along));
        assert!(v.at[0].is_none());
    }

    /// A region that ends before the plan does: the square fits at the start only.
    #[test]
    fn verdict_reports_where_a_template_can_be_formed() {
        let t = templates();
        let (tr, _) = setup(2.0);
        let short = HPolytope::<3>::from_box(&Vec3::new(-1.0, -2.0, 0.0), &Vec3::new(1.0, 2.0, 2.0));
        let v = verdict(&tr, &RegionView::Space(&short), &t, 0.0);
        assert_eq!(v.along & 1, 0);
        assert_eq!(v.at[0], Some(Vec3::new(0.0, 0.0, 1.0)));
    }

    #[test]
    fn decisions_follow_priority_with_hysteresis() {
        let t = templates();
        let sq = FormationId(0);
        let line = FormationId(1);
        let mut sel = FormationSelector::new(2);
        let c = Vec3::new(1.0, 2.0, 1.0);
        let both = Verdict { along: 0b11, at: vec![Some(c), Some(c)] };
        let only_line = Verdict { along: 0b10, at: vec![None, Some(c)] };
        let line_at_end = Verdict { along: 0, at: vec![None, Some(c)] };
        let none = Verdict { along: 0, at: vec![None, None] };
        assert_eq!(decide(&t, sq, &both, true, &mut sel), Decision::Keep);
        assert_eq!(decide(&t, sq, &only_line, false, &mut sel), Decision::Switch { to: line, c });
        // Back up to the square only after two consecutive prediction epochs.
        assert_eq!(decide(&t, line, &both, true, &mut sel), Decision::Keep);
        assert_eq!(decide(&t, line, &both, false, &mut sel), Decision::Keep);
        assert_eq!(decide(&t, line, &both, true, &mut sel), Decision::Switch { to: sq, c });
        // The square fails and the line fits only somewhere, not along: nothing keeps up.
        assert_eq!(decide(&t, sq, &line_at_end, false, &mut sel), Decision::GoalSeek);
        // The line fails and only the square fits somewhere but not along: no flip up.
        let sq_at = Verdict { along: 0, at: vec![Some(c), None] };
        assert_eq!(decide(&t, line, &sq_at, false, &mut sel), Decision::GoalSeek);
        assert_eq!(decide(&t, sq, &none, true, &mut sel), Decision::GoalSeek);
    }

    fn proposal(epoch: u64, origin: u32, cost: f64, ready: bool, along: u32) -> Proposal {
        Proposal {
            candidate: Candidate {
                epoch,
                next: epoch + 1,
                pace: 1,
                cost,
                origin: crate::graph::AgentId(origin),
                t0: 0.0,
                start: State::at_rest(Vec3::zeros()),
                step: 0.1,
                jerks: vec![Vec3::zeros()],
            },
            verdict: Verdict { along, at: vec![None, None] },
            ready,
            heard: crate::graph::AgentSet::only(crate::graph::AgentId(origin.max(1))),
            complete: true,
            members: crate::graph::AgentSet::only(crate::graph::AgentId(origin.max(1))),
            route: Vec::new(),
            stage: None,
            passages: Vec::new(),
            jams: Vec::new(),
            switch: None,
            planned: AgentSet::default(),
        }
    }

    #[test]
    fn stages_settle_on_the_same_one_whatever_the_order_and_bad_ones_are_refused() {
        let at = |kind, f: u32, x: f64| {
            Some(Stage { formation: FormationId(f), c: Vec3::new(x, 0.0, 1.0), kind, moved: vec![] })
        };
        let st = |f: u32, x: f64| at(StageKind::Passage, f, x);
        let with = |origin: u32, stage: Option<Stage>| Proposal { stage, ..proposal(3, origin, 1.0, true, 0) };
        let stages = [None, st(1, 2.0), at(StageKind::Arrival, 0, 0.0), st(0, 5.0), st(0, 4.0)];
        // Every order of arrival gives the same agreed stage: the passage stage in template 0
        // at x = 4 (a passage stage before an arrival placement).
        for first in 0..stages.len() {
            let mut a = Agreement::new(with(1, stages[first].clone()));
            for k in (0..stages.len()).rev().filter(|&k| k != first) {
                assert!(a.receive(&with(2, stages[k].clone()), 2));
            }
            assert_eq!(a.proposal().stage, st(0, 4.0), "first {first}");
        }
        // A stage in a template that does not exist, or not finite: the proposal is refused.
        let mut a = Agreement::new(with(1, None));
        assert!(!a.receive(&with(2, st(2, 1.0)), 2));
        assert!(!a.receive(&with(2, st(0, f64::NAN)), 2));
        assert_eq!(a.proposal().stage, None);
        // Arrival placements at the same point that move different goals: fewer moved goals
        // first, then by slot and point, in any order; moved goals out of order are refused.
        let mv = |moved: &[(u32, f64)]| {
            let moved = moved.iter().map(|&(slot, x)| MovedGoal { slot, at: Vec3::new(x, 1.0, 1.0) }).collect();
            Some(Stage { formation: FormationId(0), c: Vec3::new(0.0, 0.0, 1.0), kind: StageKind::Arrival, moved })
        };
        let moved = [mv(&[(1, 2.0), (3, 0.5)]), mv(&[(2, 0.0)]), mv(&[(1, 0.3)]), mv(&[(1, 0.2), (2, 0.0)])];
        for first in 0..moved.len() {
            let mut a = Agreement::new(with(1, moved[first].clone()));
            for k in (0..moved.len()).filter(|&k| k != first) {
                a.receive(&with(2, moved[k].clone()), 2);
            }
            assert_eq!(a.proposal().stage, mv(&[(1, 0.3)]), "first {first}");
        }
        let mut a = Agreement::new(with(1, None));
        assert!(!a.receive(&with(2, mv(&[(2, 0.0), (1, 0.0)])), 2));
        assert!(!a.receive(&with(2, mv(&[(1, 0.0), (1, 0.5)])), 2));
        assert!(!a.receive(&with(2, mv(&[(1, f64::INFINITY)])), 2));
    }

    #[test]
    fn agreement_keeps_the_cheapest_with_its_verdict_and_ands_ready() {
        let mut a = Agreement::new(proposal(3, 2, 1.0, true, 0b01));
        assert!(a.outgoing().is_some());
        assert!(a.outgoing().is_none(), "unchanged: nothing to send");
        assert!(a.receive(&proposal(3, 1, 1.0, true, 0b10), 2));
        assert_eq!(a.proposal().candidate.origin.0, 1, "tie goes to the lower id");
        assert_eq!(a.proposal().verdict.along, 0b10, "the verdict travels with its plan");
        assert!(a.receive(&proposal(3, 4, 5.0, false, 0b11), 2));
        assert_eq!(a.proposal().candidate.origin.0, 1);
        assert!(!a.proposal().ready);
        assert!(a.outgoing().is_some());
        assert!(!a.receive(&proposal(4, 0, 0.0, true, 0), 2), "other epoch");
        assert!(!a.receive(&proposal(3, 0, f64::NAN, true, 0), 2), "NaN cost");
        assert!(!a.receive(&Proposal { verdict: Verdict { along: 0, at: vec![] }, ..proposal(3, 0, 0.0, true, 0) }, 2));
        let heard: Vec<u32> = a.proposal().heard.members().map(|m| m.0).collect();
        assert_eq!(heard, vec![1, 2, 4], "who was heard is the union");
        assert!(a.proposal().complete);
        a.outgoing();
        // A cheaper plan from a region that may be larger than the true common one loses to a
        // plan from the complete region; an incomplete winner makes the agreement incomplete.
        assert!(a.receive(&Proposal { complete: false, ..proposal(3, 3, 0.5, true, 0) }, 2));
        assert_eq!(a.proposal().candidate.origin.0, 1, "the complete region's plan stays");
        assert!(a.proposal().complete);
        let mut b = Agreement::new(Proposal { complete: false, ..proposal(3, 2, 1.0, true, 0) });
        assert!(!b.proposal().complete);
        assert!(b.receive(&Proposal { complete: false, ..proposal(3, 1, 2.0, true, 0) }, 2));
        assert!(!b.proposal().complete && b.proposal().candidate.origin.0 == 2, "incomplete and incomplete: cheaper");
        assert!(b.receive(&proposal(3, 4, 9.0, true, 0), 2));
        assert!(
            b.proposal().complete && b.proposal().candidate.origin.0 == 4,
            "a complete plan wins whatever it costs"
        );
        assert!(b.outgoing().is_some());
    }

    #[test]
    fn an_empty_candidate_never_beats_a_real_plan() {
        let mut a = Agreement::new(proposal(3, 2, 5.0, true, 0));
        let mut empty = proposal(3, 1, 0.0, true, 0);
        empty.candidate.jerks.clear();
        assert!(a.receive(&empty, 2));
        assert_eq!(a.proposal().candidate.origin.0, 2);
        let mut b = Agreement::new(empty);
        assert!(b.receive(&proposal(3, 4, 7.0, true, 0), 2));
        assert_eq!(b.proposal().candidate.origin.0, 4);
    }

    #[test]
    fn path_messages_round_trip() {
        let (tr, _) = setup(1.0);
        let m = path_message(7, crate::graph::AgentId(3), &tr).unwrap();
        let back = candidate_trajectory(&m);
        assert_eq!(back, tr);
        let uneven = Trajectory::from_jerks(0.0, State::at_rest(Vec3::zeros()), &[(0.1, Vec3::x()), (0.2, Vec3::y())]);
        assert!(path_message(0, crate::graph::AgentId(0), &uneven).is_none());
    }
}
