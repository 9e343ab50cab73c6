//! The agent's links to its graph neighbours (a_ij = 1, Sect. 2.2): per neighbour its newest
//! state report, whether that report is fresh enough for eq. (12), when it last arrived and
//! whether its current silence was alarmed. Builds ζ_i = Σ_j a_ij (x̃_i − x̃_j) of eq. (12)
//! from the fresh reports.

use crate::consensus::Zeta;
use crate::dynamics::State;
use crate::graph::AgentId;
use crate::message::StateReport;
use crate::region::sensing::SensorView;

use super::events::{AgentEvent, DropReason};

/// Whether a neighbour's term is in ζ_i.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Link {
    /// Nothing received yet (`reported`: the `neighbour_missing` event was written).
    Missing {
        /// Whether the agent reported it missing.
        reported: bool,
    },
    /// Its newest report is within the staleness limit.
    Fresh,
    /// Its newest report is older than the limit: left out of ζ_i.
    Stale,
}

/// One neighbour.
#[derive(Debug, Clone, PartialEq)]
pub struct Neighbour {
    /// Its id.
    pub id: AgentId,
    /// Its newest state report.
    pub report: Option<StateReport>,
    /// Its link state for eq. (12).
    pub link: Link,
    /// When its latest message of any kind arrived (this agent's clock), s.
    pub arrived: f64,
    /// Whether an alarm was raised for its current silence.
    pub silenced: bool,
    /// Whether its current silence was checked against the own plan (agent/stop_ahead.rs).
    pub checked: bool,
    /// The ages of its latest state reports on arrival.
    pub ages: LatencyWindow,
    /// Whether its link is reported slow (a `link_slow` event without a `link_recovered`).
    pub slow: bool,
    /// Where this agent's sensor saw its vehicle last.
    pub seen: Option<Sighting>,
}

/// A neighbour's vehicle as this agent's sensor saw it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sighting {
    /// The sensing time, s.
    pub t: f64,
    /// Its state then: m, m/s, m/s².
    pub state: State,
}

/// Reports per neighbour whose age on arrival is kept: at 200 Hz, the last 0.32 s.
pub const LATENCY_WINDOW: usize = 64;

/// The ages (s) of a neighbour's latest [`LATENCY_WINDOW`] state reports on arrival: the
/// arrival time less the report's own stamp, so the measure needs no clock but the messages'.
#[derive(Debug, Clone, PartialEq)]
pub struct LatencyWindow {
    ages: [f64; LATENCY_WINDOW],
    len: usize,
    next: usize,
}

impl Default for LatencyWindow {
    fn default() -> Self {
        Self { ages: [0.0; LATENCY_WINDOW], len: 0, next: 0 }
    }
}

impl LatencyWindow {
    /// Records one age (s); a non-finite or negative one (a stamp from the future) is ignored.
    pub fn record(&mut self, age: f64) {
        if age.is_finite() && age >= 0.0 {
            self.ages[self.next] = age;
            self.next = (self.next + 1) % LATENCY_WINDOW;
            self.len = (self.len + 1).min(LATENCY_WINDOW);
        }
    }

    /// How many ages are held.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether none is held.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The `q` quantile (0–1, nearest rank) of the ages held, s; None when empty.
    pub fn quantile(&self, q: f64) -> Option<f64> {
        if self.len == 0 {
            return None;
        }
        let mut a = self.ages;
        let held = &mut a[..self.len];
        held.sort_unstable_by(f64::total_cmp);
        let rank = ((q.clamp(0.0, 1.0) * self.len as f64).ceil() as usize).clamp(1, self.len);
        Some(held[rank - 1])
    }
}

/// All of an agent's neighbours, in the order of [`super::AgentParams::neighbours`].
#[derive(Debug, Clone, PartialEq)]
pub struct NeighbourLinks {
    list: Vec<Neighbour>,
}

impl NeighbourLinks {
    /// The links to `neighbours` at time `t0` (s): nothing received, arrival counted from `t0`.
    pub fn new(neighbours: &[AgentId], t0: f64) -> Self {
        let list = neighbours
            .iter()
            .map(|&id| Neighbour {
                id,
                report: None,
                link: Link::Missing { reported: false },
                arrived: t0,
                silenced: false,
                checked: false,
                ages: LatencyWindow::default(),
                slow: false,
                seen: None,
            })
            .collect();
        Self { list }
    }

    /// The neighbours, in order.
    pub fn iter(&self) -> std::slice::Iter<'_, Neighbour> {
        self.list.iter()
    }

    /// How many neighbours.
    pub fn len(&self) -> usize {
        self.list.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.list.is_empty()
    }

    /// Records that a message of neighbour `from` arrived at `t` (s): its silence ends. Returns
    /// its index among the neighbours, `None` when `from` is not one.
    pub fn arrive(&mut self, from: AgentId, t: f64) -> Option<usize> {
        let k = self.list.iter().position(|n| n.id == from)?;
        let n = &mut self.list[k];
        n.arrived = t;
        n.silenced = false;
        n.checked = false;
        Some(k)
    }

    /// Takes the state report of neighbour `k` (the index [`Self::arrive`] returned): finite, and
    /// not older than the one held.
    pub fn accept(&mut self, k: usize, r: &StateReport) -> Result<(), DropReason> {
        let finite =
            r.stamp.is_finite() && r.state.is_finite() && r.jerk.iter().chain(r.offset.iter()).all(|c| c.is_finite());
        if !finite {
            return Err(DropReason::NonFinite);
        }
        let Some(n) = self.list.get_mut(k) else { return Err(DropReason::NotNeighbour) };
        if n.report.as_ref().is_some_and(|old| r.stamp < old.stamp) {
            return Err(DropReason::OutOfOrder);
        }
        n.report = Some(*r);
        Ok(())
    }

    /// Keeps the neighbours' vehicles the sensor saw in `view` (the others' are not needed: a
    /// vehicle is predicted only by its neighbours, who relay the prediction). A sighting that
    /// is not finite, or not newer than the one held, is ignored.
    pub fn see(&mut self, view: &SensorView) {
        if !view.t.is_finite() {
            return;
        }
        for v in &view.vehicles {
            let Some(n) = self.list.iter_mut().find(|n| n.id == v.id) else { continue };
            if v.state.is_finite() && n.seen.is_none_or(|s| s.t < view.t) {
                n.seen = Some(Sighting { t: view.t, state: v.state });
            }
        }
    }

    /// Records that the report of neighbour `k` stamped `stamp` (s) arrived at `t` (s).
    pub fn record_age(&mut self, k: usize, stamp: f64, t: f64) {
        if let Some(n) = self.list.get_mut(k) {
            n.ages.record(t - stamp);
        }
    }

    /// The links whose report ages exceed `budget` (s) or are back within it
    /// ([`AgentEvent::LinkSlow`], [`AgentEvent::LinkRecovered`]), judged once half a window
    /// of ages is held; each change once.
    pub fn check_latency(&mut self, budget: f64, events: &mut Vec<AgentEvent>) {
        for n in &mut self.list {
            let Some(p95) = n.ages.quantile(0.95).filter(|_| n.ages.len() >= LATENCY_WINDOW / 2) else { continue };
            if !n.slow && p95 > budget + 1e-9 {
                n.slow = true;
                events.push(AgentEvent::LinkSlow { neighbour: n.id, p95, budget });
            } else if n.slow && p95 <= 0.8 * budget {
                n.slow = false;
                events.push(AgentEvent::LinkRecovered { neighbour: n.id, p95 });
            }
        }
    }

    /// The neighbours that went silent at `t` (s): heard before, silent for over `limit` s,
    /// not yet alarmed and not `known_lost`. Each is marked alarmed (once per silence).
    pub fn newly_silent(&mut self, t: f64, limit: f64, known_lost: impl Fn(AgentId) -> bool) -> bool {
        let mut any = false;
        for n in &mut self.list {
            // Only a neighbour heard before: one not heard yet (a slow link at the start) has
            // not gone silent.
            if n.report.is_some() && !known_lost(n.id) && t - n.arrived > limit && !n.silenced {
                n.silenced = true;
                any = true;
            }
        }
        any
    }

    /// As [`Self::newly_silent`], for the own-path modes' check (agent/stop_ahead.rs), with a
    /// mark of its own: the indices of the neighbours whose current silence it has not looked
    /// at yet.
    pub fn newly_silent_unchecked(&mut self, t: f64, limit: f64, known_lost: impl Fn(AgentId) -> bool) -> Vec<usize> {
        let mut silent = Vec::new();
        for (k, n) in self.list.iter_mut().enumerate() {
            if n.report.is_some() && !known_lost(n.id) && t - n.arrived > limit && !n.checked {
                n.checked = true;
                silent.push(k);
            }
        }
        silent
    }

    /// Neighbour `k` (an index of [`Self::iter`]'s order).
    pub fn get(&self, k: usize) -> Option<&Neighbour> {
        self.list.get(k)
    }

    /// ζ_i of eq. (12) at `t` (s) over the fresh, flying neighbours, for `own` (the agent's
    /// state less its slot offset), and the link transitions as events. A report older than
    /// `stale_after` s is left out rather than extrapolated for long (its held jerk would make
    /// the prediction grow cubically): the law then runs on the graph minus that edge.
    pub fn zeta(&mut self, t: f64, own: &State, stale_after: f64, events: &mut Vec<AgentEvent>) -> Zeta {
        let mut zeta = Zeta::zero();
        for n in &mut self.list {
            let neighbour = n.id;
            let Some(r) = &n.report else {
                if n.link == (Link::Missing { reported: false }) {
                    events.push(AgentEvent::NeighbourMissing { neighbour });
                    n.link = Link::Missing { reported: true };
                }
                continue;
            };
            let age = t - r.stamp;
            let stale = age > stale_after;
            match (n.link, stale) {
                (Link::Fresh, true) | (Link::Missing { .. }, true) => {
                    events.push(AgentEvent::NeighbourStale { neighbour, age });
                    n.link = Link::Stale;
                }
                (Link::Stale, false) | (Link::Missing { reported: true }, false) => {
                    events.push(AgentEvent::NeighbourRecovered { neighbour });
                    n.link = Link::Fresh;
                }
                (Link::Missing { reported: false }, false) => n.link = Link::Fresh,
                _ => {}
            }
            if !stale && !r.hovering {
                zeta.add_difference(own, &r.relative_state_at(t));
            }
        }
        zeta
    }

    /// The formation most neighbours report (ties: the one reported last among the most), if
    /// any reported.
    pub fn reported_formation(&self) -> Option<crate::formation::FormationId> {
        let reports = || self.list.iter().filter_map(|n| n.report.as_ref());
        reports().map(|r| r.formation).max_by_key(|f| reports().filter(|r| r.formation == *f).count())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_latency_window_keeps_the_latest_ages_and_gives_nearest_rank_quantiles() {
        let mut w = LatencyWindow::default();
        assert_eq!(w.quantile(0.95), None);
        for k in 1..=20 {
            w.record(f64::from(k) * 0.001);
        }
        w.record(f64::NAN);
        w.record(-1.0);
        assert_eq!(w.len(), 20, "non-finite and negative ages are not kept");
        assert_eq!(w.quantile(0.95), Some(0.019));
        assert_eq!(w.quantile(1.0), Some(0.020));
        assert_eq!(w.quantile(0.0), Some(0.001));
        // A full window forgets the oldest.
        for _ in 0..LATENCY_WINDOW {
            w.record(0.5);
        }
        assert_eq!((w.len(), w.quantile(0.0)), (LATENCY_WINDOW, Some(0.5)));
    }

    #[test]
    fn a_slow_link_is_reported_once_and_its_recovery_once() {
        let mut links = NeighbourLinks::new(&[AgentId(2), AgentId(3)], 0.0);
        let mut events = Vec::new();
        let fill = |links: &mut NeighbourLinks, k: usize, age: f64| {
            for _ in 0..LATENCY_WINDOW {
                links.record_age(k, 0.0, age);
            }
        };
        links.check_latency(0.01, &mut events);
        assert!(events.is_empty(), "no ages yet: nothing judged");
        fill(&mut links, 0, 0.03);
        fill(&mut links, 1, 0.005);
        links.check_latency(0.01, &mut events);
        links.check_latency(0.01, &mut events);
        assert_eq!(events, vec![AgentEvent::LinkSlow { neighbour: AgentId(2), p95: 0.03, budget: 0.01 }]);
        fill(&mut links, 0, 0.009);
        links.check_latency(0.01, &mut events);
        assert_eq!(events.len(), 1, "within the budget but above 80 % of it: still slow");
        fill(&mut links, 0, 0.004);
        links.check_latency(0.01, &mut events);
        assert_eq!(events[1], AgentEvent::LinkRecovered { neighbour: AgentId(2), p95: 0.004 });
    }
}
