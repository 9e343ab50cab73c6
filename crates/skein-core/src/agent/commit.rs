//! The agent's side of steps 3–5 (Sect. 3.2): its own proposal, and carrying out the commit
//! rule ([`crate::cycle::commit_rule`]) — adopt the leader plan, start or finish a switch, hold,
//! or rejoin after a restart.

use crate::cycle::{self, baseline_decision, commit_rule, propose, Commit, CommitView, Decision, ProposeInput, Step5};
use crate::dynamics::{State, Vec3};
use crate::formation::{FormationId, FormationSelector, FormationTemplate};
use crate::graph::{AgentId, AgentSet};
use crate::leader::LeaderPlanner;
use crate::message::{PassageClaim, Proposal, Stage, StageKind, SwitchNote};
use crate::planner::leader::braking;
use crate::region::sensing::SensorView;

use super::{Agent, AgentEvent, AgentOutput, Flight, Mode, Switch};

impl<P: LeaderPlanner> Agent<P> {
    /// The own proposal of `epoch` for the plan from `t_commit` (s): a leader plan in the
    /// common region (formation flight) or an abstention (switching, or rejoining: the leader
    /// copy is not the team's).
    pub(super) fn own_proposal(
        &mut self,
        epoch: u64,
        t_commit: f64,
        measured: &State,
        out: &mut AgentOutput,
    ) -> Proposal {
        let me = self.params.id;
        let templates = self.params.formations.len();
        // The leader's aim on its route (before the borrows below: routing updates grids).
        let leads = matches!(self.flight, Flight::Formation | Flight::Stopping { .. });
        let x0 = self.leader.sample(t_commit).0;
        let target = self.current_target().unwrap_or(x0.p);
        let (aim, route, ahead, stage) = if leads && self.cycle.is_some() && self.regions.of_epoch(epoch).is_some() {
            let (aim, route, ahead) = self.leader_aim(x0.p, target);
            (aim, route, ahead, self.stage_after_passage(x0.p, target))
        } else {
            (target, Vec::new(), u32::MAX, self.seek_stage())
        };
        let (Some(cs), Some(snap)) = (&self.cycle, self.regions.of_epoch(epoch)) else {
            return cycle::abstain(epoch, t_commit, me, Vec3::zeros(), false, templates, false);
        };
        // Switching and goal seeking plan in own regions: there is no common region to cover.
        let members = self.liveness.required(me);
        let complete = self.flight.switch().is_some() || snap.coverage.contains_all(&members);
        let proposal = match &self.flight {
            Flight::Switching(s) | Flight::GoalSeeking(s) => {
                let ready = cs.p.target_set.contains(measured, &s.goal);
                let jammed = s.hold.is_some() || s.monitor.stalled(t_commit);
                let passages = s.passage.map(|c| PassageClaim { jammed, ..c }).into_iter().collect();
                let jams = self.jam_note(t_commit, measured).into_iter().collect();
                let goal_seek = matches!(self.flight, Flight::GoalSeeking(_));
                let switch = Some(SwitchNote { to: s.to, c: s.c, started: s.started, goal_seek });
                let planned = if cs.sent_plan { AgentSet::only(me) } else { AgentSet::default() };
                Proposal {
                    stage,
                    passages,
                    jams,
                    switch,
                    planned,
                    ..cycle::abstain(epoch, t_commit, me, s.c, ready, templates, complete)
                }
            }
            // A rejoining agent takes no part in a switch: it does not hold the others back.
            // (One that started off its slot does, until the team forms up.)
            Flight::Hover { .. } => {
                let ready = !cs.off_start || cs.settled;
                cycle::abstain(epoch, t_commit, me, Vec3::zeros(), ready, templates, complete)
            }
            Flight::Formation | Flight::Stopping { .. } => {
                // With members down, the current template is fitted by the slots of the members
                // counted on: the down vehicles stand in boxes the regions keep out (Failsafe),
                // not in their slots. Other templates keep every slot (a switch may give the
                // empty slot to anyone).
                let reduced;
                let formations = if self.liveness.whole_team_in(&members) {
                    &self.params.formations
                } else {
                    reduced = present_slots(&self.params.formations, cs.formation, &cs.slots, &members);
                    &reduced
                };
                let input = ProposeInput {
                    epoch,
                    t_commit,
                    me,
                    region: snap,
                    x0,
                    target: aim,
                    limits: self.params.leader_limits,
                    formations,
                    current: cs.formation,
                    params: &cs.p,
                    complete,
                    ahead,
                };
                let proposed = propose(&input, &mut self.workspace.leader);
                if let Some(reason) = proposed.braking {
                    out.events.push(AgentEvent::LeaderBraking { epoch, reason });
                }
                // Until the first decided commit: every agent started at its slot (module docs).
                // After it: whether this agent is in its set T_i around its slot now. Agents
                // that counted a member lost at different commits can disagree on whether a
                // switch completed: an agent flying the formation again must not hold the
                // others' switch back (a crash at 6.0 s of the paper: agent 1 completed at
                // 6.55 s, agents 2 and 4 at the next commit would have, but its `false` kept
                // them switching and it holding, to the end of the run).
                let at_slot = cs.p.target_set.contains(measured, &(x0.p + self.offset));
                Proposal { route, stage, ready: !cs.settled || at_slot, ..proposed.proposal }
            }
        };
        Proposal { members, ..proposal }
    }

    /// Applies the agreement at t_k + Δt1 (step 5).
    pub(super) fn commit(
        &mut self,
        epoch: u64,
        t: f64,
        measured: &State,
        view: Option<&SensorView>,
        out: &mut AgentOutput,
    ) {
        let me = self.params.id;
        let c_now = self.leader.sample(t).0.p;
        let Some(cs) = &mut self.cycle else { return };
        cs.committed = Some(epoch);
        // The passage that made the team move down is behind it once the leader is that far
        // from where the switch started: moving up is allowed again.
        if cs.hold.is_some_and(|(from, d)| (c_now - from).norm() >= d) {
            cs.hold = None;
        }
        cs.selector.ceiling = cs.hold.map(|_| self.params.formations[cs.formation.0 as usize].priority);
        let prediction = epoch.is_multiple_of(cs.p.prediction_every.max(1));
        let agreed = cs.agreement.as_ref().filter(|a| a.epoch() == epoch).map(|a| a.proposal().clone());
        let mode_before = self.flight.mode();
        let required = self.liveness.required(me);
        // A switch (or goal seeking) plans in the own regions: whether it is complete rests on
        // who was heard and who is ready, not on the common region. An agent that completed
        // this switch a commit before the others flies the formation again, and its plan starts
        // where its leader copy waits, at rest at this switch's c: such a plan is this switch's
        // view even from a common region the switching agents did not help build (taken as
        // incomplete, it kept them switching, and it holding, to the end of the run). A plan
        // from anywhere else comes from an agent that never joined the switch (it held the
        // decision), whose `ready` is about another slot: no view (completing on it ran the
        // team into that agent, 1 contact in 100 runs of paper-100ms at 30 % loss).
        let switch_c = self.flight.switch().map(|s| s.c);
        let switching = switch_c.is_some();
        // An agent the others have not mentioned for a cycle while they hear each other has no
        // view: its own merge of their proposals may look complete, but theirs lack it, they
        // hold, and they will predict it by its stop (going silent at 10 s of the paper, agent 4
        // decided to goal-seek on such a merge and later grazed agent 3, 0.18 m).
        let mentioned = !self.liveness.unheard(me, t, self.params.planner_period);
        let view_ok = mentioned
            && agreed.as_ref().is_some_and(|p| {
                let s = &p.candidate.start;
                let seen = match (switch_c, p.candidate.jerks.is_empty()) {
                    (Some(c), false) => s.p == c && s.v == Vec3::zeros() && s.a == Vec3::zeros(),
                    _ => p.complete,
                };
                seen && p.heard.contains_all(&required)
            });
        // Someone flies its own plans in a phase this agent, flying the formation, did not
        // start (agent/fallback.rs): it joins, whatever else the agreement says — also on a
        // note that arrived late, in a past epoch's agreement. So does a hovering agent that the
        // team mentions again: it may wait for a complete agreement to rejoin (below), and on a
        // link too slow for any there is none — the paper at 300 ms: an agent that took itself
        // for unheard at the start (0.87 s: the first floods had not come round) hovered to the
        // end while the others, without its plans, kept theirs (no target in 7 of 100 runs at
        // 20 % loss). Only once the others have mentioned it since it began to hover (so they
        // know it is there, hovering, and plan around where it hovers), and within the last
        // cycle; its first plan is cut from its hover.
        let rejoins = match &self.flight {
            Flight::Hover { plan } => {
                let quiet = self.liveness.unheard_for(me, t);
                quiet <= self.params.planner_period && t - quiet > plan.start_time() + 1e-9
            }
            _ => false,
        };
        let join = agreed
            .iter()
            .chain(cs.past.iter().map(cycle::Agreement::proposal))
            .filter_map(|p| p.switch)
            .filter(|n| cs.last_switch.is_none_or(|l| n.started > l.started + 1e-9 && !n.same_phase(&l)))
            .reduce(|a, b| SwitchNote::earlier(Some(a), Some(b)).unwrap_or(a))
            .filter(|_| self.flight.in_formation() || rejoins);
        if let Some(n) = join {
            let decision = self.join(epoch, t, n, out);
            self.push_decision(epoch, mode_before, decision, me, f64::INFINITY, 0, out);
            self.see_and_route(view, measured, out);
            self.own_region_now(epoch, t, measured, view, out);
            self.plan_own(epoch, t, measured, out);
            return;
        }
        if self.flight.is_hovering() {
            // Not before the team hears it again (it counts it lost and flies around its stop).
            if self.liveness.unheard(me, t, self.lost_after()) {
                self.push_decision(epoch, self.flight.mode(), Commit::Wait, me, f64::INFINITY, 0, out);
                return;
            }
            if self.try_rejoin(epoch, t, agreed.as_ref().filter(|_| view_ok), prediction, out) {
                self.own_region_now(epoch, t, measured, view, out);
                self.plan_own(epoch, t, measured, out);
            }
            return;
        }
        let (origin, cost, along) =
            agreed.as_ref().map_or((me, f64::INFINITY, 0), |p| (p.candidate.origin, p.candidate.cost, p.verdict.along));
        let cv = CommitView {
            agreed: agreed.as_ref(),
            view_ok,
            // The agreed plan must start where this agent's copy of the leader is: an alarm brakes
            // every copy from its time, and a proposal made before its author handled it starts
            // from the unbraked copy. (Holding for any alarm of the last cycle, or handled in this
            // epoch, made each hold alarm hold the next commit, for ever, when the alarm arrives
            // after the next epoch began: a 100 ms link at 2 Hz.)
            alarmed: agreed.as_ref().is_some_and(|p| {
                let x = self.leader.sample(t).0;
                let s = &p.candidate.start;
                !p.candidate.jerks.is_empty()
                    && ((s.p - x.p).norm() > 1e-9 || (s.v - x.v).norm() > 1e-9 || (s.a - x.a).norm() > 1e-9)
            }),
            slots_covered: agreed.as_ref().is_some_and(Proposal::slots_cover_heard),
        };
        // With members down every agent takes the leader link a_i0 = 1 (agent/mod.rs,
        // `consensus_jerk`); all switch at the same commit, on the agreement's members.
        if let Some(p) = agreed.as_ref().filter(|_| view_ok) {
            cs.reduced = !self.liveness.whole_team_in(&p.members);
        }
        let (formations, baseline) = (&self.params.formations, cs.p.baseline);
        let rule = commit_rule(switching, cv, baseline, formations, cs.formation, prediction, &mut cs.selector);
        // Or late: an agreement of a past epoch heard everyone in T_i (agent/fallback.rs).
        let rule = match rule {
            Step5::Continue if super::fallback::complete_late(cs, &self.flight, &required, measured) => Step5::Complete,
            r => r,
        };
        let decision = match rule {
            Step5::NoAgreement => {
                // No agreement this epoch (no region): brake the leader, keep the formation —
                // and in formation flight stop the team, as for a hold (the others may have
                // agreed on a plan).
                if self.flight.in_formation() {
                    self.alarm(Some(t), t, measured, "no agreement", out);
                    if self.after_hold(epoch, t, &[], out) {
                        Commit::Fallback
                    } else {
                        Commit::Keep
                    }
                } else {
                    self.brake_leader(t, epoch, "no agreement this epoch".into(), out);
                    Commit::Keep
                }
            }
            Step5::Hold => {
                // Lost or late messages: the agreement may rest on a region larger than the true
                // common region, or miss someone's plan. Make no new decision: keep the plan
                // committed last while it lasts, else brake the leader.
                let (missing, regions_complete): (Vec<u32>, bool) = match &agreed {
                    Some(p) => {
                        (required.members().filter(|m| !p.heard.contains(*m)).map(|m| m.0).collect(), p.complete)
                    }
                    None => (required.members().map(|m| m.0).collect(), false),
                };
                out.events.push(AgentEvent::ViewIncomplete { epoch, missing: missing.clone(), regions_complete });
                if self.flight.in_formation() {
                    // A one-sided hold: the others may adopt a new plan at this very instant and
                    // fly on with it, while this copy keeps the old one or brakes (or, stopped by
                    // an alarm, stays where it stopped) — and the consensus law does not avoid the
                    // vehicles whose slots then close in. So the whole team stops: this commit
                    // instant is where every copy still agrees (each new plan starts there), the
                    // alarm brakes every copy from it, and each vehicle brakes at its own limits
                    // from nearly the same state up to its offset, as for a silence. (Scheduling
                    // the stop ahead by the time the alarm takes to reach everyone, so that all
                    // stop at one instant, was measured worse: 1 contact in 300 runs at 100 ms;
                    // raising it only when the held plan ran out let the others resume into an
                    // agent that stayed stopped: 4 contacts at 50 % loss.) After holds in a row
                    // for agents heard late, it goal-seeks on its own (agent/fallback.rs).
                    self.alarm(Some(t), t, measured, "hold alarm", out);
                    if self.after_hold(epoch, t, &missing, out) {
                        Commit::Fallback
                    } else {
                        Commit::Hold
                    }
                } else {
                    if self.leader.plan().end_time() < t + 2.0 * self.params.planner_period {
                        self.brake_leader(t, epoch, "incomplete view".into(), out);
                    }
                    Commit::Hold
                }
            }
            Step5::Decided(d) => {
                // At the first decided commit, when someone did not start at its slot, the team
                // forms up: it goal-seeks to its target (on routes, goals clear of obstacles),
                // where the formation is formed, whatever the verdict said.
                let form_up = !cs.settled && agreed.as_ref().is_some_and(|p| !p.ready);
                (cs.settled, cs.held) = (true, 0);
                let d = if form_up { Decision::GoalSeek } else { d };
                // A decided commit ends an emergency stop: the formation resumes (with the leader
                // at rest where its copies braked to) or a planner takes over.
                self.flight = Flight::Formation;
                self.carry_out(epoch, t, d, agreed.as_ref(), form_up, out)
            }
            Step5::Complete => {
                self.finish_switch(t, measured, out);
                Commit::Complete
            }
            // A stage agreed: the plans are made below, towards it, as at any start.
            Step5::Continue if view_ok && self.restage(t, agreed.as_ref().and_then(|p| p.stage.as_ref()), out) => {
                Commit::Stage
            }
            Step5::Continue => {
                if let Some(p) = agreed.as_ref().filter(|_| view_ok) {
                    self.right_of_way(&p.passages, measured, out);
                    self.give_way(&p.jams, t, measured, out);
                }
                self.plan_own(epoch, t, measured, out);
                Commit::Continue
            }
        };
        self.push_decision(epoch, mode_before, decision, origin, cost, along, out);
        if self.flight.switch().is_some() && decision != Commit::Continue {
            // What is seen now is on the map the first route is planned on.
            self.see_and_route(view, measured, out);
            self.own_region_now(epoch, t, measured, view, out);
            self.plan_own(epoch, t, measured, out);
        }
    }

    /// A decision of the team: keep (adopt the agreed leader plan), switch, or goal seek.
    fn carry_out(
        &mut self,
        epoch: u64,
        t: f64,
        d: Decision,
        agreed: Option<&Proposal>,
        form_up: bool,
        out: &mut AgentOutput,
    ) -> Commit {
        match d {
            Decision::Keep => {
                let tr = agreed.map(|p| cycle::candidate_trajectory(&p.candidate));
                match tr.filter(|tr| !tr.segments().is_empty()) {
                    Some(tr) => self.leader.adopt(&tr),
                    None => self.leader.park(t, self.leader.sample(t).0.p),
                }
                Commit::Keep
            }
            Decision::Switch { to, c } => {
                self.start_switch(epoch, (t, t), to, c, false, out);
                Commit::Switch
            }
            Decision::GoalSeek => {
                let x0 = self.leader.sample(t).0;
                let (to, c) = self.goal_seek_to(agreed, x0.p);
                // The team at rest in that very template around that very point (the last
                // target, after goal seeking brought it there in a formation its region cannot
                // hold) has nothing to seek: it would goal-seek to where it is, every epoch.
                // (Not when someone heard is outside the fitted slots: then goal seeking is the
                // rule, never the consensus law.)
                let current = self.cycle.as_ref().map(|cs| cs.formation);
                let whole = agreed.is_some_and(Proposal::slots_cover_heard);
                let at_rest = x0.v == Vec3::zeros() && x0.a == Vec3::zeros();
                if whole && !form_up && current == Some(to) && (x0.p - c).norm() < 1e-9 && at_rest {
                    self.leader.park(t, c);
                    return Commit::Keep;
                }
                self.seek_from(agreed.map_or(x0.p, |p| p.candidate.start.p), agreed);
                self.start_switch(epoch, (t, t), to, c, true, out);
                Commit::GoalSeek
            }
        }
    }

    /// Where goal seeking leads and in which template: the agreed stage past the bottleneck
    /// ahead (framework only), else the best template at the current target (`here`, m, when
    /// there is none).
    pub(super) fn goal_seek_to(&self, agreed: Option<&Proposal>, here: Vec3) -> (FormationId, Vec3) {
        let framework = self.cycle.as_ref().is_some_and(|cs| cs.p.baseline == cycle::Baseline::Framework);
        match agreed.and_then(|p| p.stage.as_ref()).filter(|_| framework) {
            Some(st) => (st.formation, st.c),
            None => (cycle::best_template(&self.params.formations), self.current_target().unwrap_or(here)),
        }
    }

    /// A goal-seeking phase starts from `from` (m, where the leader was), with the `agreed`
    /// proposal's stage, if one: its stage is looked for from there (agent/guide.rs).
    pub(super) fn seek_from(&mut self, from: Vec3, agreed: Option<&Proposal>) {
        if let Some(cs) = &mut self.cycle {
            (cs.seek_from, cs.seek_plan, cs.staged) = (Some(from), None, agreed.is_some_and(|p| p.stage.is_some()));
        }
    }

    /// Goal seeking with a stage agreed: past the bottleneck (it now ends there, not at the
    /// target), or the placement at the target moved clear of a known obstacle; in the stage's
    /// template (slots re-assigned from the current goals when the scenario assigns slots). The
    /// others' plans stay as they are: nobody's motion changes at this instant, only where the
    /// next plans lead. Returns whether it did.
    fn restage(&mut self, t: f64, stage: Option<&Stage>, out: &mut AgentOutput) -> bool {
        let me = self.params.id.index();
        let (Some(st), Some(cs)) = (stage, &mut self.cycle) else { return false };
        let Flight::GoalSeeking(sw) = &mut self.flight else { return false };
        let arrival = st.kind == StageKind::Arrival;
        let same = st.c == sw.c && st.formation == sw.to && st.moved == sw.moved;
        let (Some(old), Some(new)) =
            (self.params.formations.get(sw.to.0 as usize), self.params.formations.get(st.formation.0 as usize))
        else {
            return false;
        };
        if same || (!arrival && cs.staged) || !st.moved_valid(new.offsets.len()) {
            return false;
        }
        cs.staged |= !arrival;
        let here = Stage { formation: sw.to, c: sw.c, kind: st.kind, moved: std::mem::take(&mut sw.moved) };
        let goals = st.goals(new);
        let slots = if cs.p.assign_slots {
            let at: Vec<Vec3> = sw.slots.iter().filter_map(|&k| here.goal(old, k)).collect();
            crate::formation::assign_slots(&at, &goals)
        } else {
            (0..sw.slots.len()).collect()
        };
        let Some(goal) = slots.get(me).and_then(|&k| goals.get(k)) else { return false };
        sw.goal = *goal;
        let from = sw.c;
        (sw.to, sw.c, sw.slots, sw.moved) = (st.formation, st.c, slots, st.moved.clone());
        sw.guide = None;
        sw.monitor = cs.p.deadlock.for_agent(me);
        // The offset is the goal's from c, so that the team is measured at the goals it heads for.
        self.offset = sw.goal - st.c;
        let (formation, c, goal) = (new.name.clone(), [st.c.x, st.c.y, st.c.z], [sw.goal.x, sw.goal.y, sw.goal.z]);
        if arrival {
            // Still this phase's target, now at the moved placement: the leader, counted at
            // it, goes on to the next one (after the last, it holds at the moved one).
            if let Some(k) = self.leader.targets().iter().position(|q| *q == from) {
                self.leader.move_target(k, st.c);
            }
            let shift = st.shift(new);
            out.events.push(AgentEvent::GoalMoved { formation, from: [from.x, from.y, from.z], c, goal, shift });
            return true;
        }
        out.events.push(AgentEvent::GoalSeekingStaged { formation, c, goal });
        // The leader was placed on the target and counted it reached: it pursues it again,
        // from the stage.
        if let Some(k) = self.leader.targets().iter().position(|q| *q == from) {
            self.leader.pursue_again(k);
        }
        self.leader.park(t, st.c);
        true
    }

    /// A restarted agent at a commit. It cannot fly back into its slot with the consensus law
    /// (that law does not avoid the others), so it hovers, kept out of the others' way, until
    /// the team next switches formation or goes goal seeking on a complete agreement: then it
    /// takes the formation its neighbours report and joins the switch, whose planner brings
    /// every agent, itself included, to its slot without collisions.
    fn try_rejoin(
        &mut self,
        epoch: u64,
        t: f64,
        agreed: Option<&Proposal>,
        prediction: bool,
        out: &mut AgentOutput,
    ) -> bool {
        let me = self.params.id;
        // Started off its slot: at the first complete agreement that says someone did, the team
        // forms up, this agent with it (as the commit rule has the others do).
        if let Some(cs) = self.cycle.as_mut().filter(|cs| cs.off_start && !cs.settled) {
            if let Some(p) = agreed.filter(|p| !p.ready) {
                cs.settled = true;
                self.seek_from(p.candidate.start.p, Some(p));
                let (to, c) = self.goal_seek_to(Some(p), p.candidate.start.p);
                self.flight = Flight::Formation;
                self.start_switch(epoch, (t, t), to, c, true, out);
                let (origin, cost, along) = (p.candidate.origin, p.candidate.cost, p.verdict.along);
                self.push_decision(epoch, Mode::Consensus, Commit::GoalSeek, origin, cost, along, out);
                return true;
            }
        }
        let plan = agreed.filter(|p| !p.candidate.jerks.is_empty());
        let formation = self.links.reported_formation();
        let (Some(p), Some(f)) = (plan, formation) else {
            self.push_decision(epoch, self.flight.mode(), Commit::Wait, me, f64::INFINITY, 0, out);
            return false;
        };
        let Some(cs) = &mut self.cycle else { return false };
        cs.formation = f;
        cs.slots = (0..cs.slots.len()).collect();
        let d = baseline_decision(cs.p.baseline, &self.params.formations, f, &p.verdict, prediction, &mut cs.selector);
        let (to, c, goal_seek) = match d {
            Decision::Keep => {
                self.push_decision(epoch, self.flight.mode(), Commit::Wait, me, f64::INFINITY, 0, out);
                return false;
            }
            Decision::Switch { to, c } => (to, c, false),
            Decision::GoalSeek => {
                let (to, c) = self.goal_seek_to(Some(p), p.candidate.start.p);
                self.seek_from(p.candidate.start.p, Some(p));
                (to, c, true)
            }
        };
        // The team's leader, then the switch as every other agent starts it.
        self.leader.adopt(&cycle::candidate_trajectory(&p.candidate));
        self.offset = self.params.formations[f.0 as usize].offset(me.index());
        self.flight = Flight::Formation;
        out.events.push(AgentEvent::Rejoined { formation: self.params.formations[to.0 as usize].name.clone() });
        self.start_switch(epoch, (t, t), to, c, goal_seek, out);
        let (origin, cost, along) = (p.candidate.origin, p.candidate.cost, p.verdict.along);
        self.push_decision(epoch, Mode::Consensus, Commit::Rejoin, origin, cost, along, out);
        true
    }

    #[allow(clippy::too_many_arguments)]
    fn push_decision(
        &self,
        epoch: u64,
        mode: Mode,
        decision: Commit,
        origin: AgentId,
        cost: f64,
        along: u32,
        out: &mut AgentOutput,
    ) {
        let f = self.formation();
        out.events.push(AgentEvent::CycleDecision {
            epoch,
            mode,
            decision,
            formation: self.params.formations[f.0 as usize].name.clone(),
            origin,
            cost,
            along,
        });
    }

    /// Starts a switch to `to` around `c` (or goal seeking: the best template at the target).
    ///
    /// The slots are assigned from where the formation was at `assigned` (s): the commit
    /// itself, or for an agent that joins a switch it missed, that switch's start.
    pub(super) fn start_switch(
        &mut self,
        epoch: u64,
        (t, assigned): (f64, f64),
        to: FormationId,
        c: Vec3,
        goal_seek: bool,
        out: &mut AgentOutput,
    ) {
        let me = self.params.id.index();
        let leader_plan = self.leader.plan().clone();
        let x0 = self.leader.sample(assigned).0;
        let down = self.fixed_paths();
        let Some(cs) = &mut self.cycle else { return };
        let (old, new) = (&self.params.formations[cs.formation.0 as usize], &self.params.formations[to.0 as usize]);
        cs.last_switch = Some(SwitchNote { to, c, started: assigned, goal_seek });
        let live = &self.liveness;
        let slots_now = &cs.slots;
        cs.paths.predict(
            epoch,
            &down,
            |j| live.is_lost(AgentId::from_index(j)),
            |j| leader_plan.shifted(&old.offset(slots_now[j])),
        );
        let slots = if cs.p.assign_slots {
            let at: Vec<Vec3> = cs.slots.iter().map(|&k| x0.p + old.offset(k)).collect();
            crate::formation::assign_slots(&at, &new.slots(&c))
        } else {
            (0..cs.slots.len()).collect()
        };
        let goal = c + new.offset(slots[me]);
        out.events.push(if goal_seek {
            AgentEvent::GoalSeekingStarted { goal: [goal.x, goal.y, goal.z] }
        } else {
            AgentEvent::SwitchStarted {
                from: old.name.clone(),
                to: new.name.clone(),
                c: [c.x, c.y, c.z],
                slot: slots[me],
            }
        });
        // Item 4 of issue 16: a template given up for a lower one before a passage is not taken
        // back until the passage is behind the team: the leader must first get one plan's reach
        // plus the larger template's radius from here. (Without it, a 4-agent forest case flipped
        // grid → column → grid for 46 s: the grid fit again in the region the column's agents
        // saw at rest, and not in the one it saw itself; c moved 7 cm.)
        cs.hold = match (goal_seek, cs.p.route) {
            (false, Some(_)) if new.priority < old.priority => {
                let extent = old.offsets.iter().map(|o| o.xy().norm()).fold(0.0, f64::max);
                Some((c, self.params.leader_limits.v_max * cs.p.leader_mpc.horizon + extent))
            }
            (false, _) => cs.hold,
            (true, _) => None,
        };
        self.offset = new.offset(slots[me]);
        let monitor = cs.p.deadlock.for_agent(me);
        let switch = Switch {
            to,
            slots,
            goal,
            c,
            moved: Vec::new(),
            started: assigned,
            plan: None,
            monitor,
            guide: None,
            passage: None,
            hold: None,
            way: Default::default(),
        };
        self.flight = if goal_seek { Flight::GoalSeeking(switch) } else { Flight::Switching(switch) };
        // The reference point: the leader waits at rest at c for the consensus law to resume.
        self.leader.park(t, c);
    }

    /// Every agent is in its set T_i: formation flight in the new formation, the leader at
    /// rest at c.
    fn finish_switch(&mut self, t: f64, measured: &State, out: &mut AgentOutput) {
        let Some(cs) = &mut self.cycle else { return };
        let s = match std::mem::replace(&mut self.flight, Flight::Formation) {
            Flight::Switching(s) | Flight::GoalSeeking(s) => s,
            other => {
                self.flight = other;
                return;
            }
        };
        (cs.formation, cs.held) = (s.to, 0);
        cs.slots = s.slots;
        cs.selector = FormationSelector::new(cs.p.hysteresis);
        out.events.push(AgentEvent::SwitchCompleted {
            formation: self.params.formations[s.to.0 as usize].name.clone(),
            started: s.started,
            distance: (measured.p - s.goal).norm(),
            speed: measured.v.norm(),
            accel: measured.a.norm(),
        });
        self.leader.park(t, s.c);
    }

    /// The leader copy brakes from time `from` (s) within the leader's limits (a braking
    /// trajectory from its state then), reported as a `leader_braking` event.
    pub(super) fn brake_leader(&mut self, from: f64, epoch: u64, reason: String, out: &mut AgentOutput) {
        let Some(cs) = &self.cycle else { return };
        let x0 = self.leader.sample(from).0;
        let (tr, _) = braking(from, &x0, &self.params.leader_limits, &cs.p.leader_mpc);
        self.leader.adopt(&tr);
        out.events.push(AgentEvent::LeaderBraking { epoch, reason });
    }
}

/// The templates with the current one (`current`) reduced to the slots (`slots`, by follower
/// index) of the `members` counted on; the others whole.
fn present_slots(
    formations: &[FormationTemplate],
    current: FormationId,
    slots: &[usize],
    members: &AgentSet,
) -> Vec<FormationTemplate> {
    let mut out = formations.to_vec();
    if let Some(f) = out.get_mut(current.0 as usize) {
        let kept = slots.iter().enumerate().filter(|(k, _)| members.contains(AgentId::from_index(*k))).map(|(_, &s)| s);
        *f = f.only_slots(kept);
    }
    out
}
