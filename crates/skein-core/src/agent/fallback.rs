//! Progress without a complete view (issue 18, item 2): the team does not only hold.
//!
//! Formation flight needs an agreement that heard everyone within Δt1 (docs/network.md rule 2):
//! the consensus law (12) does not avoid the neighbours, so a vehicle flies it only on the plan
//! every copy of the leader adopts. When the link is slower than the cycle is timed for, or
//! loss keeps the view short, every commit holds and the team waits, stopped. Goal seeking does
//! not need that agreement: each agent plans its own path in its own region, against the plans
//! it knows of the others, on linear safe corridors cut from both agents' previous plans
//! (docs/planners.md), and keeps its plan when it lacks the latest plan of one within reach —
//! the delay check of RMADER in corridor form: a plan is flown only if no plan it could
//! conflict with may be missing. So after [`FALLBACK_HOLDS`] held commits in a row an agent
//! goal-seeks on its own (a *decentralised fallback*):
//!
//! - **fall back**: it stops first (each hold raised the hold alarm), announces the phase in its
//!   proposals ([`SwitchNote`]: the template, the target, the start) and plans its own paths to
//!   its slot around the current target;
//! - **join**: an agent still flying the formation that hears of a switch or goal-seeking phase
//!   it did not fly (a held commit when the others decided one, or someone's fallback) joins
//!   that very phase at its next commit, with its slots assigned from the same instant, even on
//!   an incomplete view: the consensus law next to vehicles that fly their own plans is what
//!   must not happen (a hold at the commit where the others started a switch left agent 2 in
//!   formation flight beside them, 1 contact in 100 runs of paper-100ms at 30 % loss);
//! - **stops are plans**: a stopped formation agent sends its braking plan as its own path at
//!   every held commit, so the planners of those already goal seeking cut their corridors
//!   against where it really stops (not against where the formation would have gone);
//! - **complete late**: the agreements of the last [`PAST_AGREEMENTS`] epochs go on merging the
//!   proposals that arrive after their commit; a switch completes on the newest of them that
//!   heard everyone and in which everyone was in its set T_i (an agent at its goal stays there,
//!   so what was true then is true now). Formation flight then resumes; on a link too slow for
//!   it the next commits hold and the team falls back towards the next target.
//!
//! Why it is safe: every vehicle either flies the consensus law among vehicles that all do
//! (the agreement's rules), or its own plan on corridors against every plan it knows, or stands
//! where its braking plan ends; an agent that falls back flies its own plans from its stop, and
//! the formation agents are stopped by the hold alarms of the commits that held. At the one
//! commit where an agent falls back while another, on a complete view, adopts a new leader plan,
//! the falling-back agent's hold alarm of that commit stops the other within the alarm's
//! travel time, the window validation bounds (docs/cycle.md, "Timing").

use crate::cycle::{Agreement, Baseline, Commit};
use crate::dynamics::{State, Vec3};
use crate::graph::{AgentId, AgentSet};
use crate::leader::LeaderPlanner;
use crate::message::{Candidate, Message, Payload, SwitchNote};

use super::{Agent, AgentEvent, AgentOutput, CycleState, Flight};

/// Held commits in a row in formation flight after which an agent goal-seeks on its own
/// (framework only: the paper's cycle holds).
pub const FALLBACK_HOLDS: u32 = 2;

/// Past epochs whose agreements go on merging late proposals.
pub const PAST_AGREEMENTS: usize = 4;

/// Keeps `old` among the past agreements (at most [`PAST_AGREEMENTS`], the oldest dropped), as
/// sent: only late news is flooded on.
pub(super) fn retire(past: &mut Vec<Agreement>, mut old: Agreement) {
    old.settle();
    if past.len() >= PAST_AGREEMENTS {
        past.remove(0);
    }
    past.push(old);
}

impl<P: LeaderPlanner> Agent<P> {
    /// Joins the phase `n` that others fly, at the commit at `t` (s).
    pub(super) fn join(&mut self, epoch: u64, t: f64, n: SwitchNote, out: &mut AgentOutput) -> Commit {
        if let Some(cs) = &mut self.cycle {
            cs.held = 0;
            cs.settled = true;
        }
        if n.goal_seek {
            let from = self.leader.sample(n.started).0.p;
            self.seek_from(from, None);
        }
        self.flight = Flight::Formation;
        self.start_switch(epoch, (t, n.started), n.to, n.c, n.goal_seek, out);
        out.events.push(AgentEvent::SwitchJoined {
            started: n.started,
            c: [n.c.x, n.c.y, n.c.z],
            goal_seek: n.goal_seek,
        });
        Commit::Join
    }

    /// After a held commit in formation flight: the stop is sent as this agent's path, and after
    /// [`FALLBACK_HOLDS`] in a row (framework) it goal-seeks on its own. Returns whether it did.
    ///
    /// Only holds for agents that are heard of, late, count (`missing`: the agents the
    /// agreement lacked), and only while the others mention this agent: one that has gone
    /// silent is waited for until it is counted lost, and the team then flies on in formation
    /// without it (docs/network.md rule 3); a silent agent itself waits to hover.
    pub(super) fn after_hold(&mut self, epoch: u64, t: f64, missing: &[u32], out: &mut AgentOutput) -> bool {
        let me = self.params.id;
        let target = self.current_target();
        let period = self.params.planner_period;
        let late = missing.iter().all(|&m| self.liveness.unheard_for(AgentId(m), t) <= period);
        // Nor when it is itself the one not heard (its messages do not get through while the
        // others still hear each other): they wait for it to be counted lost, and predict it by
        // its stop.
        let unheard = self.liveness.unheard(me, t, period);
        let Some(cs) = &mut self.cycle else { return false };
        cs.held = if late && !unheard { cs.held + 1 } else { 0 };
        let x0 = self.leader.sample(t).0;
        // Nothing to seek when the leader copy rests on the last target (the team is there).
        let at_rest = x0.v == Vec3::zeros() && x0.a == Vec3::zeros();
        let done = self.leader.current_target() >= self.leader.targets().len();
        let arrived = target.is_none_or(|g| at_rest && done && (x0.p - g).norm() < 1e-9);
        if cs.p.baseline != Baseline::Framework || cs.held < FALLBACK_HOLDS || arrived {
            // The stop as this agent's path (once the others have it, its next plan, made from
            // it, is cut against the same previous plans as theirs). Not at a fallback: its first
            // plan is of this very epoch and would not replace a stop of the same epoch.
            if let Flight::Stopping { plan } = &self.flight {
                // It stands as long as the own paths do (agent/pacing.rs): the first plan of a
                // fallback comes no earlier than the others may expect it.
                let (next, pace) = (cs.pacing.next_after(epoch), cs.pacing.measured());
                if let Some(msg) = crate::cycle::path_message(epoch, me, plan) {
                    out.outbox.push(Message::new(me, Payload::Paths(vec![Candidate { next, pace, ..msg }])));
                    let path = plan.clone();
                    cs.paths.set(me.index(), super::KnownPath { epoch, next, real: true, stop: false, path });
                }
            }
            return false;
        }
        let held = cs.held;
        cs.held = 0;
        let (to, c) = self.goal_seek_to(None, x0.p);
        self.seek_from(x0.p, None);
        self.flight = Flight::Formation;
        self.start_switch(epoch, (t, t), to, c, true, out);
        out.events.push(AgentEvent::Fallback { held });
        true
    }
}

/// Whether a past agreement says the switch `flight` flies is complete: it heard every agent
/// counted on (`required`), everyone was in its set T_i, and it was made after the switch
/// started (an abstention at rest at its c, or a formation plan that starts there); and this
/// agent (at `measured`) is in its own T_i now.
pub(super) fn complete_late(cs: &CycleState, flight: &Flight, required: &AgentSet, measured: &State) -> bool {
    let Some(s) = flight.switch() else { return false };
    let at_c = |st: &State| st.p == s.c && st.v == Vec3::zeros();
    cs.p.target_set.contains(measured, &s.goal)
        && cs.past.iter().rev().map(Agreement::proposal).any(|p| {
            p.candidate.t0 > s.started + 1e-9 && p.ready && p.heard.contains_all(required) && at_c(&p.candidate.start)
        })
}
