//! Who is alive (Sect. 3.2 under faults, docs/network.md): when each team member was last heard
//! of, directly or through others; who is counted lost; the team's silence alarm; and where a
//! down neighbour's vehicle goes while its flight controller brakes it (for the planners) and
//! the box that keeps it out of the regions.

use crate::dynamics::{Limits, Vec3};
use crate::graph::{AgentId, AgentSet};
use crate::planner::leader::{braking, MpcSettings};
use crate::region::sensing::SeenObstacle;
use crate::region::Obstacle;
use crate::trajectory::Trajectory;

use super::events::AgentEvent;
use super::links::NeighbourLinks;

/// Silence from a neighbour in formation flight after which the agent raises an alarm, s:
/// 100 ms, twenty reports at 200 Hz (loss alone does not get there; a dead computer does).
pub const SILENCE_ALARM: f64 = 0.1;

/// Margin of the box that stands for a down neighbour's stop in the regions, beyond its
/// radius, m: its braking is predicted from a report up to a control period old.
const STOP_BOX_MARGIN: f64 = 0.03;

/// Liveness of the team as this agent knows it.
#[derive(Debug, Clone, PartialEq)]
pub struct Liveness {
    /// Per team member (by index): when it was last heard of, directly or through others, s.
    heard_at: Vec<f64>,
    /// Per team member: whether this agent can know it is alive, so that silence means it is
    /// lost (everyone in the cycle, whose floods carry who was heard; only the neighbours
    /// without it: nothing else reaches the agent).
    judged: Vec<bool>,
    /// Team members counted lost.
    lost: Vec<bool>,
    /// The latest silence alarm handled, s.
    alarm: Option<f64>,
    /// The newest alarm heard in this step's inbox, to handle.
    pending: Option<f64>,
    /// When a proposal last arrived that had merged another's (the flood works among the
    /// others), s.
    flood_seen: f64,
}

impl Liveness {
    /// A team of `team` members, all heard of at `t0` (s).
    pub fn new(team: usize, t0: f64) -> Self {
        Self {
            heard_at: vec![t0; team],
            judged: vec![true; team],
            lost: vec![false; team],
            alarm: None,
            pending: None,
            flood_seen: f64::NEG_INFINITY,
        }
    }

    /// Judges only `me` and its `neighbours` (an agent without the cycle hears of nobody else:
    /// the others' silence says nothing about them). Ids outside the team are ignored.
    pub fn only_neighbours(mut self, me: AgentId, neighbours: &[AgentId]) -> Self {
        self.judged.iter_mut().for_each(|j| *j = false);
        for m in neighbours.iter().chain([&me]) {
            if let Some(j) = m.0.checked_sub(1).and_then(|i| self.judged.get_mut(i as usize)) {
                *j = true;
            }
        }
        self
    }

    /// Records evidence that member `m` is alive at `t` (s). Ids outside the team are ignored.
    pub fn hear(&mut self, m: AgentId, t: f64) {
        if let Some(h) = m.0.checked_sub(1).and_then(|i| self.heard_at.get_mut(i as usize)) {
            *h = h.max(t);
        }
    }

    /// Counts members lost (silent for over `limit` s) or back at `t`, with an event for each
    /// change. Returns whether one was newly lost.
    pub fn tick(&mut self, t: f64, me: AgentId, limit: f64, events: &mut Vec<AgentEvent>) -> bool {
        let mut newly_lost = false;
        for k in 0..self.heard_at.len() {
            if k == me.index() || !self.judged[k] {
                continue;
            }
            let silent_for = t - self.heard_at[k];
            let lost = silent_for > limit;
            if lost != self.lost[k] {
                self.lost[k] = lost;
                let agent = AgentId::from_index(k).0;
                events.push(if lost {
                    AgentEvent::AgentLost { member: agent, silent_for }
                } else {
                    AgentEvent::AgentBack { member: agent }
                });
                newly_lost |= lost;
            }
        }
        newly_lost
    }

    /// How long since another member last mentioned `me` (named it in a proposal's heard set or
    /// a region batch's cover), at `t` (s).
    pub fn unheard_for(&self, me: AgentId, t: f64) -> f64 {
        self.heard_at.get(me.index()).map_or(0.0, |h| t - h)
    }

    /// Notes, at `t` (s), a proposal that merged `heard`: with two members or more in it, the
    /// flood works among the others.
    pub fn saw_flood(&mut self, heard: &AgentSet, t: f64) {
        if heard.len() >= 2 {
            self.flood_seen = self.flood_seen.max(t);
        }
    }

    /// Whether the others count `me` lost while they still hear each other, at `t` (s): nobody
    /// mentioned it for `limit` s, and a proposal that merged others' arrived within `limit`.
    /// (A link too slow for every flood, or no link at all, leaves everyone unmentioned: that is
    /// not this agent's own silence.)
    pub fn unheard(&self, me: AgentId, t: f64, limit: f64) -> bool {
        self.unheard_for(me, t) > limit && t - self.flood_seen <= limit
    }

    /// Whether member `m` is counted lost (ids outside the team: no).
    pub fn is_lost(&self, m: AgentId) -> bool {
        m.0.checked_sub(1).and_then(|i| self.lost.get(i as usize)).copied().unwrap_or(false)
    }

    /// The agents this one counts on: itself and every member not lost.
    pub fn required(&self, me: AgentId) -> AgentSet {
        let mut s = AgentSet::only(me);
        for (k, &l) in self.lost.iter().enumerate() {
            if !l {
                s.insert(AgentId::from_index(k));
            }
        }
        s
    }

    /// Whether `heard` holds every member of the team.
    pub fn whole_team_in(&self, heard: &AgentSet) -> bool {
        (0..self.heard_at.len()).all(|k| heard.contains(AgentId::from_index(k)))
    }

    /// Notes an alarm time (s) from a neighbour's report received at `t` (s); a future or
    /// non-finite time is ignored.
    pub fn hear_alarm(&mut self, alarm: Option<f64>, t: f64) {
        if let Some(a) = alarm.filter(|a| a.is_finite() && *a <= t) {
            self.pending = Some(self.pending.map_or(a, |p| p.max(a)));
        }
    }

    /// The newest of an alarm `raised` here and the ones heard this step, if newer than the
    /// last handled; it becomes the last handled.
    pub fn take_new_alarm(&mut self, raised: Option<f64>) -> Option<f64> {
        let heard = self.pending.take();
        let newest = [raised, heard].into_iter().flatten().reduce(f64::max);
        let a = newest.filter(|a| self.alarm.is_none_or(|old| *a > old))?;
        self.alarm = Some(a);
        Some(a)
    }

    /// The latest alarm handled, s.
    pub fn alarm(&self) -> Option<f64> {
        self.alarm
    }
}

/// How a down vehicle moves: its failsafe brakes at the vehicle's limits (the same function the
/// agents use), from the state one control period after its last report.
#[derive(Debug, Clone, Copy)]
pub struct Failsafe {
    /// The vehicle's limits.
    pub limits: Limits,
    /// The braking grid.
    pub mpc: MpcSettings,
    /// The control period, s (0 without the cycle).
    pub control_period: f64,
}

/// The neighbours that fly no plan of their own: a restarted agent hovering, or one counted
/// lost (its computer is down and its flight controller brakes it). Per such neighbour: its
/// index, where its predicted way starts (m) and its motion from there on ([`Failsafe`]): from
/// where this agent's sensor last saw its vehicle, when that is newer than the state one control
/// period after its last report; else from that state (a crash right after its last message).
/// Seen, a vehicle whose messages do not arrive is predicted from where it is, not from where a
/// crash after its last report would have put it (an agent that is only unheard flies on until
/// it knows, and then stops). With `silent_too` (at `t`, s) a neighbour silent for over
/// [`SILENCE_ALARM`] counts too: for the regions, which must keep out of where a crashed vehicle
/// stops from the first epoch on (one whose messages are only lost is boxed for as long, a
/// conservative error); the planners keep flying around its last plan until it is counted lost.
pub fn down_neighbours(
    links: &NeighbourLinks,
    live: &Liveness,
    t: f64,
    silent_too: bool,
    f: Failsafe,
) -> Vec<(usize, Vec3, Trajectory)> {
    links
        .iter()
        .filter_map(|n| {
            let r = n.report.as_ref()?;
            let silent = silent_too && t - n.arrived > SILENCE_ALARM;
            if !(r.hovering || live.is_lost(n.id) || silent) {
                return None;
            }
            predicted_stop(n, f).map(|(from, stop)| (n.id.index(), from, stop))
        })
        .collect()
}

/// Where neighbour `n`'s vehicle goes if its computer is down: its failsafe's braking
/// ([`Failsafe`]) from where this agent's sensor last saw it, when that is newer than one control
/// period after its last report, else from its report's state then. The start of that way (m)
/// and the way; None before any report.
pub fn predicted_stop(n: &super::links::Neighbour, f: Failsafe) -> Option<(Vec3, Trajectory)> {
    let r = n.report.as_ref()?;
    let after_report = r.stamp + f.control_period;
    let (t0, from, x0) = match n.seen {
        Some(s) if s.t > after_report => (s.t, s.state.p, s.state),
        _ => (after_report, r.state.p, r.state_at(after_report)),
    };
    Some((from, braking(t0, &x0, &f.limits, &f.mpc).0))
}

/// Obstacles standing for the down neighbours ([`down_neighbours`], silent ones included): the
/// box around the way each flies from its last report (or from where it was last seen) while its
/// flight controller brakes it,
/// grown by its radius and a margin. A box that holds this agent's own position `own` (m) is
/// left out: a region cannot exclude where the agent already is (the separation of the two is
/// the planners' and the metrics' concern).
pub fn stop_boxes(
    links: &NeighbourLinks,
    live: &Liveness,
    t: f64,
    radius: f64,
    own: &Vec3,
    f: Failsafe,
) -> Vec<SeenObstacle> {
    down_neighbours(links, live, t, true, f)
        .into_iter()
        .filter_map(|(k, from, stop)| {
            let (lo, hi) = stop_box(&stop, &from, radius, f.limits.v_max);
            let inside = (0..3).all(|c| own[c] >= lo[c] - radius && own[c] <= hi[c] + radius);
            (!inside).then(|| SeenObstacle {
                source: usize::MAX - k,
                shape: Obstacle::from_box(&lo, &hi),
                velocity: Vec3::zeros(),
            })
        })
        .collect()
}

/// The box that stands for a down vehicle flying `stop` (its braking from where it was last
/// reported, `from`, m): the box around the way (sampled every 20 ms; between samples it moves
/// less than `v_max`·10 ms, inside the pad), grown by its `radius` and a margin, m. The regions
/// keep out of it, and the routes around it ([`super::guide`]), so that no route runs through a
/// gap no region can hold.
pub fn stop_box(stop: &Trajectory, from: &Vec3, radius: f64, v_max: f64) -> (Vec3, Vec3) {
    let (t0, t1) = (stop.start_time(), stop.end_time().max(stop.start_time()));
    let n = ((t1 - t0) / 0.02).ceil().max(1.0) as usize;
    let (mut lo, mut hi) = (*from, *from);
    for i in 0..=n {
        let p = stop.state_at(t0 + (t1 - t0) * i as f64 / n as f64).p;
        lo = lo.inf(&p);
        hi = hi.sup(&p);
    }
    let pad = Vec3::from_element(radius + STOP_BOX_MARGIN + 0.01 * v_max);
    (lo - pad, hi + pad)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dynamics::State;
    use crate::formation::FormationId;
    use crate::message::StateReport;
    use crate::region::sensing::{SeenVehicle, SensorView};

    fn report(stamp: f64, x: f64, vx: f64) -> StateReport {
        let mut state = State::at_rest(Vec3::new(x, 0.0, 1.0));
        state.v.x = vx;
        StateReport {
            stamp,
            state,
            jerk: Vec3::zeros(),
            formation: FormationId(0),
            offset: Vec3::zeros(),
            hovering: false,
            alarm: None,
        }
    }

    fn view(t: f64, seen: &[(u32, State)]) -> SensorView {
        SensorView {
            t,
            origin: Vec3::zeros(),
            radius: 3.0,
            obstacles: Vec::new(),
            points: Vec::new(),
            vehicles: seen.iter().map(|&(id, state)| SeenVehicle { id: AgentId(id), state }).collect(),
        }
    }

    /// A down neighbour's way starts where the sensor last saw it when that is newer than its
    /// last report, else from the report; sightings of non-neighbours, non-finite or older ones
    /// are not kept.
    #[test]
    fn a_down_neighbour_is_predicted_from_where_it_was_seen_when_that_is_newer() {
        let f = Failsafe {
            limits: Limits { v_max: 2.0, a_max: 3.0, j_max: 5.0 },
            mpc: MpcSettings::default(),
            control_period: 0.005,
        };
        let mut links = NeighbourLinks::new(&[AgentId(2)], 0.0);
        let k = links.arrive(AgentId(2), 1.0).unwrap();
        // Reported at 1 s flying at 1 m/s along x from x = 0.
        links.accept(k, &report(1.0, 0.0, 1.0)).unwrap();
        let (from, stop) = predicted_stop(links.get(k).unwrap(), f).unwrap();
        assert_eq!(from, Vec3::new(0.0, 0.0, 1.0));
        assert!(stop.final_state().p.x > 0.1, "it brakes from 1 m/s: {:?}", stop.final_state().p);
        // Seen at rest at x = 0.6 at 2 s: the way is that point.
        let rest = State::at_rest(Vec3::new(0.6, 0.0, 1.0));
        let mut nan = rest;
        nan.p.y = f64::NAN;
        links.see(&view(2.0, &[(3, State::at_rest(Vec3::repeat(9.0))), (2, rest)]));
        links.see(&view(2.5, &[(2, nan)]));
        links.see(&view(1.5, &[(2, State::at_rest(Vec3::zeros()))]));
        let (from, stop) = predicted_stop(links.get(k).unwrap(), f).unwrap();
        assert_eq!(from, rest.p);
        assert!((stop.final_state().p - rest.p).norm() < 1e-9, "{:?}", stop.final_state().p);
        assert_eq!(links.get(k).unwrap().seen.map(|s| s.t), Some(2.0), "only the newest finite sighting");
        // A report newer than the sighting wins again.
        links.accept(k, &report(3.0, 1.0, 0.0)).unwrap();
        let (from, _) = predicted_stop(links.get(k).unwrap(), f).unwrap();
        assert_eq!(from, Vec3::new(1.0, 0.0, 1.0));
    }
}
