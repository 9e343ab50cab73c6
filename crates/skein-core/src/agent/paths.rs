//! The other agents' plans as this agent knows them, for the linear safe corridors of the
//! switching planner (Sect. 4.3, docs/planners.md): per team member its latest plan — broadcast
//! by its author, relayed by others, predicted from shared data at a switch's start, or its stop
//! when someone found it down — and the queues of plans and stops to relay to the neighbours in
//! this step.
//!
//! Of two plans of one epoch, the author's own beats a stop, which beats a prediction: only the
//! author's plans carry its signature over the network (docs/network.md, "Security"), so a stop
//! forged by a team member about a live agent is replaced by that agent's next plan.

use crate::cycle;
use crate::dynamics::State;
use crate::graph::AgentId;
use crate::message::Candidate;
use crate::trajectory::Trajectory;

use super::admission::MAX_PIECES;

/// A plan of another agent.
#[derive(Debug, Clone, PartialEq)]
pub struct KnownPath {
    /// The epoch it was made (or predicted) in.
    pub epoch: u64,
    /// The earliest epoch its author plans again: it is the author's latest plan until then
    /// (agent/pacing.rs).
    pub next: u64,
    /// Whether it is that agent's real plan or stop rather than the formation's prediction.
    pub real: bool,
    /// Whether it is a stop made by someone who found the agent down, not the agent's own plan.
    pub stop: bool,
    /// The plan.
    pub path: Trajectory,
}

/// Plans per team member (by index) and the relay queue.
#[derive(Debug, Clone, PartialEq)]
pub struct PathBook {
    paths: Vec<Option<KnownPath>>,
    relay: Vec<Candidate>,
    relay_stops: Vec<Candidate>,
    /// Members whose real plan of an epoch was replaced by a later one of the same epoch since
    /// the last [`PathBook::take_replaced`]: an author does that only to brake off its plan
    /// (agent/stop_ahead.rs).
    replaced: Vec<usize>,
}

impl PathBook {
    /// No plans known for a team of `team`.
    pub fn new(team: usize) -> Self {
        Self { paths: vec![None; team], relay: Vec::new(), relay_stops: Vec::new(), replaced: Vec::new() }
    }

    /// The plan known for member `j` (by index).
    pub fn get(&self, j: usize) -> Option<&KnownPath> {
        self.paths.get(j).and_then(|p| p.as_ref())
    }

    /// Every member's plan, by index.
    pub fn iter(&self) -> impl Iterator<Item = (usize, Option<&KnownPath>)> {
        self.paths.iter().enumerate().map(|(j, p)| (j, p.as_ref()))
    }

    /// Sets member `j`'s plan (an index outside the team is ignored).
    pub fn set(&mut self, j: usize, p: KnownPath) {
        if let Some(slot) = self.paths.get_mut(j) {
            *slot = Some(p);
        }
    }

    /// Takes the plans of a `Paths` message: each finite one of another member that is newer
    /// than the one known (a later epoch, or the real plan of the epoch of a prediction or a
    /// stop) is kept and queued to be relayed. Plans of `me`, of ids outside the team (the
    /// leader's 0 among them) and malformed ones are skipped.
    ///
    /// A plan this agent knows already is relayed again when it came straight from its author
    /// (`from`): an author sends its plan again while plans are being lost, and a copy relayed
    /// once may have been lost on the next link. (Copies from relayers are not relayed again, so
    /// the flood ends.) `taken` sees each plan that is new.
    pub fn receive(&mut self, list: &[Candidate], me: AgentId, from: AgentId, mut taken: impl FnMut(&Candidate)) {
        for c in list {
            if self.take(c, me, false) {
                taken(c);
            } else if c.origin == from && self.knows(c) {
                self.relay.push(c.clone());
            }
        }
    }

    /// Whether `c` is the real plan known for its author, of its epoch.
    fn knows(&self, c: &Candidate) -> bool {
        let Some(i) = c.origin.0.checked_sub(1) else { return false };
        self.paths.get(i as usize).and_then(|p| p.as_ref()).is_some_and(|k| k.real && !k.stop && k.epoch == c.epoch)
    }

    /// Takes the stops of a `Stops` message as [`PathBook::receive`] takes plans, except that a
    /// stop replaces a plan of its own epoch only when that is a prediction.
    pub fn receive_stops(&mut self, list: &[Candidate], me: AgentId) {
        for c in list {
            self.take(c, me, true);
        }
    }

    /// Returns whether it was taken (new).
    fn take(&mut self, c: &Candidate, me: AgentId, stop: bool) -> bool {
        let finite = c.start.is_finite()
            && c.t0.is_finite()
            && c.step > 0.0
            && c.jerks.len() <= MAX_PIECES
            && c.jerks.iter().all(|j| j.iter().all(|v| v.is_finite()));
        let Some(i) = c.origin.0.checked_sub(1).map(|i| i as usize) else { return false };
        if c.origin == me || i >= self.paths.len() || !finite {
            return false;
        }
        // A later real plan of the same epoch replaces the author's own: it braked off it.
        let replaces = |k: &KnownPath| !stop && k.real && !k.stop && c.t0 > k.path.start_time() + 1e-9;
        let (newer, replaced) = match &self.paths[i] {
            None => (true, false),
            Some(k) if c.epoch == k.epoch && replaces(k) => (true, true),
            Some(k) => (c.epoch > k.epoch || (c.epoch == k.epoch && (!k.real || (k.stop && !stop))), false),
        };
        if replaced && self.replaced.len() < self.paths.len() && !self.replaced.contains(&i) {
            self.replaced.push(i);
        }
        if newer {
            self.paths[i] = Some(KnownPath {
                epoch: c.epoch,
                next: c.next,
                real: true,
                stop,
                path: cycle::candidate_trajectory(c),
            });
            if stop {
                self.relay_stops.push(c.clone());
            } else {
                self.relay.push(c.clone());
            }
        }
        newer
    }

    /// Takes the down neighbours' stops (`fixed`: index and braking path) as their plans and
    /// queues each to be relayed as at rest where it stops, for `horizon` s from `t` (s).
    pub fn relay_down(&mut self, epoch: u64, t: f64, horizon: f64, fixed: Vec<(usize, Trajectory)>) {
        for (j, tr) in fixed {
            self.relay_stops.push(Candidate {
                epoch,
                next: epoch + 1,
                pace: 1,
                cost: 0.0,
                origin: AgentId::from_index(j),
                t0: t,
                start: State::at_rest(tr.final_state().p),
                step: horizon,
                jerks: vec![crate::dynamics::Vec3::zeros()],
            });
            self.set(j, KnownPath { epoch, next: epoch + 1, real: true, stop: true, path: tr });
        }
    }

    /// At a switch's start: everyone's path so far as every agent predicts it from shared data,
    /// `predicted(j)` (the leader's plan moved by j's slot offset: identical at every agent, so
    /// the first corridors are the same planes on both sides) — except a hovering or lost
    /// neighbour in `down`, which is where it stops, a member counted lost (`lost(j)`) whose
    /// stop was relayed, which keeps that, and a member whose own plan of this epoch or the last
    /// is known (it flies its own plans, or sent its stop), which keeps that.
    pub fn predict(
        &mut self,
        epoch: u64,
        down: &[(usize, Trajectory)],
        lost: impl Fn(usize) -> bool,
        predicted: impl Fn(usize) -> Trajectory,
    ) {
        for (j, path) in self.paths.iter_mut().enumerate() {
            let hold = down.iter().find(|(k, _)| *k == j).map(|(_, tr)| tr.clone());
            let relayed = path.as_ref().filter(|k| k.real && lost(j));
            // An agent that flies its own plans already (it fell back or joined earlier,
            // agent/fallback.rs) or sent its stop: its own plan that still stands is where it is.
            let own = path.as_ref().filter(|k| k.real && !k.stop && k.next >= epoch);
            *path = match (hold, relayed.or(own)) {
                (Some(tr), _) => Some(KnownPath { epoch, next: epoch + 1, real: true, stop: true, path: tr }),
                (None, Some(p)) => Some(p.clone()),
                (None, None) => {
                    Some(KnownPath { epoch, next: epoch + 1, real: false, stop: false, path: predicted(j) })
                }
            };
        }
    }

    /// The plans to relay in this step, if any (the queue is emptied).
    pub fn take_relay(&mut self) -> Option<Vec<Candidate>> {
        (!self.relay.is_empty()).then(|| std::mem::take(&mut self.relay))
    }

    /// The members whose plans were replaced within their epoch since the last call (the list is
    /// emptied).
    pub fn take_replaced(&mut self) -> Vec<usize> {
        std::mem::take(&mut self.replaced)
    }

    /// The stops to relay in this step, if any (the queue is emptied).
    pub fn take_stops(&mut self) -> Option<Vec<Candidate>> {
        (!self.relay_stops.is_empty()).then(|| std::mem::take(&mut self.relay_stops))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dynamics::Vec3;

    fn cand(origin: u32, epoch: u64) -> Candidate {
        Candidate {
            epoch,
            next: epoch + 1,
            pace: 1,
            cost: 0.0,
            origin: AgentId(origin),
            t0: 0.0,
            start: State::at_rest(Vec3::zeros()),
            step: 0.1,
            jerks: vec![Vec3::x()],
        }
    }

    #[test]
    fn newer_plans_replace_and_are_relayed_once() {
        let mut b = PathBook::new(3);
        b.receive(&[cand(2, 5)], AgentId(1), AgentId(3), |_| ());
        assert_eq!(b.get(1).map(|k| k.epoch), Some(5));
        assert_eq!(b.take_relay().map(|r| r.len()), Some(1));
        b.receive(&[cand(2, 5), cand(2, 4)], AgentId(1), AgentId(3), |_| ());
        assert!(b.take_relay().is_none(), "not newer: not relayed again");
        b.receive(&[cand(2, 6)], AgentId(1), AgentId(3), |_| ());
        assert_eq!(b.get(1).map(|k| k.epoch), Some(6));
    }

    /// A later real plan of the same epoch (an author braking off its plan, agent/stop_ahead.rs)
    /// replaces the one known and is listed once; a copy of the same plan, an earlier one, or a
    /// stop of that epoch does not replace it.
    #[test]
    fn a_later_plan_of_the_same_epoch_replaces_the_authors_and_is_listed() {
        let mut b = PathBook::new(3);
        b.receive(&[cand(2, 5)], AgentId(1), AgentId(2), |_| ());
        b.receive(&[cand(2, 5)], AgentId(1), AgentId(2), |_| ());
        b.receive_stops(&[Candidate { t0: 0.5, ..cand(2, 5) }], AgentId(1));
        assert!(b.take_replaced().is_empty(), "a copy or a stop is not a replacement");
        let braking = Candidate { t0: 0.3, jerks: vec![-Vec3::x()], ..cand(2, 5) };
        b.receive(&[braking.clone(), braking.clone()], AgentId(1), AgentId(2), |_| ());
        assert_eq!(b.get(1).map(|k| k.path.start_time()), Some(0.3));
        assert_eq!(b.take_replaced(), vec![1]);
        assert!(b.take_replaced().is_empty(), "emptied");
        b.receive(&[cand(2, 5)], AgentId(1), AgentId(2), |_| ());
        assert_eq!(b.get(1).map(|k| k.path.start_time()), Some(0.3), "an earlier one does not come back");
        assert!(b.take_replaced().is_empty());
    }

    /// A plan known already is relayed again when its author sends it again (copies relayed
    /// once may have been lost on the next link), not when a relayer does (the flood ends).
    #[test]
    fn a_plan_sent_again_by_its_author_is_relayed_again_by_a_relayer_not() {
        let mut b = PathBook::new(3);
        b.receive(&[cand(2, 5)], AgentId(1), AgentId(2), |_| ());
        assert_eq!(b.take_relay().map(|r| r.len()), Some(1));
        b.receive(&[cand(2, 5)], AgentId(1), AgentId(2), |_| ());
        assert_eq!(b.take_relay().map(|r| r.len()), Some(1), "from its author: again");
        b.receive(&[cand(2, 5)], AgentId(1), AgentId(3), |_| ());
        assert!(b.take_relay().is_none(), "from a relayer: not again");
        b.receive(&[cand(2, 4), cand(0, 5)], AgentId(1), AgentId(2), |_| ());
        assert!(b.take_relay().is_none(), "an older plan, or the leader's id: not relayed");
    }

    /// Issue 17: a plan with origin 0 (the leader) made agents panic in `AgentId::index`.
    #[test]
    fn regression_a_plan_from_the_leader_id_is_skipped_not_a_panic() {
        let mut b = PathBook::new(3);
        b.receive(&[cand(0, 1), cand(9, 1), cand(1, 1)], AgentId(1), AgentId(3), |_| ());
        assert!(b.iter().all(|(_, p)| p.is_none()), "leader, outside the team and own: all skipped");
        assert!(b.take_relay().is_none());
    }

    /// Issue 17: a stop made about a live agent (by a team member that forged it, or that
    /// wrongly thought it down) is replaced by the agent's own plan of the same epoch; a stop
    /// replaces a prediction and an older plan, but not the agent's own plan of its epoch.
    #[test]
    fn the_authors_plan_beats_a_stop_of_its_epoch_which_beats_a_prediction() {
        let mut b = PathBook::new(3);
        b.receive_stops(&[cand(2, 5)], AgentId(1));
        assert!(b.get(1).is_some_and(|k| k.stop && k.real));
        assert_eq!(b.take_stops().map(|r| r.len()), Some(1), "stops are relayed as stops");
        assert!(b.take_relay().is_none());
        b.receive(&[cand(2, 5)], AgentId(1), AgentId(3), |_| ());
        assert!(b.get(1).is_some_and(|k| !k.stop), "the author's own plan of the epoch");
        b.receive_stops(&[cand(2, 5)], AgentId(1));
        assert!(b.get(1).is_some_and(|k| !k.stop), "a stop of the same epoch does not replace it");
        b.receive_stops(&[cand(2, 6)], AgentId(1));
        assert!(b.get(1).is_some_and(|k| k.stop && k.epoch == 6), "a later stop does");
        b.predict(
            7,
            &[],
            |_| false,
            |_| Trajectory::from_jerks(0.0, State::at_rest(Vec3::zeros()), &[(0.1, Vec3::zeros())]),
        );
        b.receive_stops(&[cand(2, 7)], AgentId(1));
        assert!(b.get(1).is_some_and(|k| k.stop && k.epoch == 7), "a stop replaces a prediction");
    }

    #[test]
    fn malformed_plans_are_skipped() {
        let mut b = PathBook::new(3);
        let mut nan = cand(2, 1);
        nan.jerks[0].x = f64::NAN;
        let mut zero_step = cand(3, 1);
        zero_step.step = 0.0;
        b.receive(&[nan, zero_step], AgentId(1), AgentId(3), |_| ());
        assert!(b.get(1).is_none() && b.get(2).is_none());
    }
}
