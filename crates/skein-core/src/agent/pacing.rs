//! Planning at the link's pace (issue 18, item 1): own paths stand for as many epochs as the
//! link needs to carry them to everyone within reach.
//!
//! The linear safe corridors (Park & Kim; docs/planners.md) are safe when both agents of a pair
//! cut their planes from the same two previous plans — the two plans they fly. An agent that
//! plans in epoch k must therefore hold the plan each one within reach flies at k; at one plan
//! per epoch that plan was made one epoch earlier, so its messages must cross the graph within
//! one epoch, and on a slower link every agent lacks someone's latest plan, keeps its own (the
//! delay check, `own_path.rs`) and the team stops. So every own path says when its author plans
//! again at the earliest ([`crate::message::Candidate::next`]): an agent plans only in the
//! epochs that are multiples of its *period* D and, in between, flies the path it made, which
//! the others may cut their corridors against up to its `next`. It picks D from the ages at
//! which the plans of those within reach arrive (how long after the commit that made them):
//! the smallest D with D·Δt beyond a high quantile of the ages of the last [`PACE_MEMORY`] s
//! plus one control step, at most the planner's horizon over two epochs and
//! [`crate::message::MAX_PLAN_PERIOD`].
//!
//! Rounds fall on the epochs that are multiples of D, so agents that see about the same ages
//! (the delay of a link is much the same both ways) pick the same D and plan in the same
//! epochs: each then finds every plan of those within reach made D epochs before, and the
//! planes of both sides are cut from the same pair. A neighbour with another period costs kept
//! plans, not safety: a plan missing at a planning instant is the delay check's case, and the
//! agent keeps its own. (Powers of two, which nest, were tried: on the paper at 300 ms they make
//! D = 4 where 3 does, and the team is slower for it.) On a link fast enough for the cycle D = 1
//! and nothing changes (`next` = epoch + 1).

use std::collections::VecDeque;

use crate::graph::AgentId;
use crate::message::MAX_PLAN_PERIOD;

/// How long an arrival age counts for the period, s.
pub const PACE_MEMORY: f64 = 2.0;

/// The quantile of the recent arrival ages the period covers, %.
pub const PACE_QUANTILE_PERCENT: usize = 90;

/// Most arrival ages remembered (the oldest go first).
pub const PACE_SAMPLES: usize = 64;

/// The longest period, epochs: an own path must not run out while it stands (every plan ends
/// at rest at the end of its horizon, `horizon` s), so half the horizon over the epoch length
/// (`epoch_len` s), and at most [`MAX_PLAN_PERIOD`]; at least 1.
pub fn max_period(horizon: f64, epoch_len: f64) -> u64 {
    let d = (horizon / (2.0 * epoch_len)).floor();
    if d.is_finite() && d >= 1.0 {
        (d as u64).min(MAX_PLAN_PERIOD)
    } else {
        1
    }
}

/// The own planning period and the ages it is chosen from.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PlanPacing {
    /// (arrival time s, age s, author) of the plans received last, oldest first.
    ages: VecDeque<(f64, f64, AgentId)>,
    /// (arrival time s, pace, author) of the paces heard last ([`crate::message::Candidate::pace`]),
    /// oldest first.
    paces: VecDeque<(f64, u64, AgentId)>,
    /// The period this agent's own ages call for, epochs (1 before any; sent as its pace).
    measured: u64,
    /// The period of the own path flown, epochs (0 before the first).
    period: u64,
    /// The earliest epoch this agent plans again (its paths' `next`; 0: any).
    next: u64,
}

impl PlanPacing {
    /// Records that a plan of `author`, made at the commit at `made` (s), arrived at `t` (s).
    pub fn arrived(&mut self, t: f64, made: f64, author: AgentId) {
        let age = t - made;
        if !age.is_finite() || age < 0.0 {
            return;
        }
        if self.ages.len() >= PACE_SAMPLES {
            self.ages.pop_front();
        }
        self.ages.push_back((t, age, author));
    }

    /// Records the pace a plan of `author` arrived with at `t` (s); out-of-range paces are
    /// refused by admission before they come here, and clamped here all the same.
    pub fn heard_pace(&mut self, t: f64, pace: u64, author: AgentId) {
        if !t.is_finite() {
            return;
        }
        if self.paces.len() >= PACE_SAMPLES {
            self.paces.pop_front();
        }
        self.paces.push_back((t, pace.clamp(1, MAX_PLAN_PERIOD), author));
    }

    /// The period this agent's own ages call for (its pace, sent in its own paths), epochs.
    pub fn measured(&self) -> u64 {
        self.measured.max(1)
    }

    /// The period for a path made at `t` (s) with epochs of `epoch_len` s and control steps of
    /// `h` s: the smallest D with D·Δt > (the [`PACE_QUANTILE_PERCENT`] % quantile
    /// of the recent ages of the plans of those within reach, `near`) + h, at most `cap` (and
    /// [`MAX_PLAN_PERIOD`]).
    /// That is this agent's own measure (its pace, [`Self::measured`]); the period flown is the
    /// largest of it and the paces heard in the last [`PACE_MEMORY`] s from those within
    /// reach: ages differ across a team (an agent at the edge of the graph is more hops from
    /// the far side than one in the middle), and agents that plan at different periods find each
    /// other's newest plans missing at their planning epochs and keep their own (the 16-agent
    /// forest at 300 ms: periods 3 in the middle and 4 at the edges, two of every three plans
    /// kept). Paces are measured, never adopted values, so the largest falls when the link
    /// recovers. Also returns that oldest age (s).
    pub fn period(&mut self, t: f64, epoch_len: f64, h: f64, cap: u64, near: impl Fn(AgentId) -> bool) -> (u64, f64) {
        let mut ages: Vec<f64> = self
            .ages
            .iter()
            .filter(|(at, _, who)| t - at <= PACE_MEMORY && near(*who))
            .map(|(_, age, _)| *age)
            .collect();
        ages.sort_by(f64::total_cmp);
        // A high quantile, not the maximum: a copy that went round a lost link (three hops
        // instead of one) would double the period, and a plan missing at a planning instant
        // costs one kept plan, not safety.
        let oldest = match ages.len() {
            0 => 0.0,
            n => ages[(n * PACE_QUANTILE_PERCENT).div_ceil(100).clamp(1, n) - 1],
        };
        let cap = cap.clamp(1, MAX_PLAN_PERIOD);
        let mut d = 1;
        while d < cap && d as f64 * epoch_len <= oldest + h {
            d += 1;
        }
        self.measured = d.min(cap);
        let heard = self
            .paces
            .iter()
            .filter(|(at, _, who)| t - at <= PACE_MEMORY && near(*who))
            .map(|(_, pace, _)| *pace)
            .max()
            .unwrap_or(1);
        (self.measured.max(heard).min(cap), oldest)
    }

    /// Whether this agent may plan in `epoch` (it promised not to before `next`).
    pub fn due(&self, epoch: u64) -> bool {
        epoch >= self.next
    }

    /// The own path flown from `epoch` stands for `period` epochs: it is the latest until the
    /// next multiple of `period`, which is returned (the path's `next`).
    pub fn stand(&mut self, epoch: u64, period: u64) -> u64 {
        let d = period.clamp(1, MAX_PLAN_PERIOD);
        self.period = d;
        self.next = (epoch / d + 1) * d;
        self.next
    }

    /// The earliest epoch this agent plans again (its paths' `next`), at least `epoch + 1`.
    pub fn next_after(&self, epoch: u64) -> u64 {
        self.next.max(epoch + 1)
    }

    /// The period of the own path flown, epochs (0 before the first).
    pub fn current(&self) -> u64 {
        self.period
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const ALL: fn(AgentId) -> bool = |_| true;

    #[test]
    fn the_longest_period_is_half_the_horizon() {
        assert_eq!(max_period(2.0, 0.25), 4);
        assert_eq!(max_period(0.4, 0.25), 1);
        assert_eq!(max_period(100.0, 0.25), MAX_PLAN_PERIOD);
        assert_eq!(max_period(f64::NAN, 0.25), 1);
        assert_eq!(max_period(2.0, 0.0), 1);
    }

    #[test]
    fn a_fast_link_plans_every_epoch() {
        let mut p = PlanPacing::default();
        p.arrived(1.0, 0.995, AgentId(2));
        assert_eq!(p.period(1.0, 0.25, 0.005, 8, ALL).0, 1);
        assert_eq!(p.stand(7, 1), 8);
        assert!(!p.due(7) && p.due(8));
    }

    #[test]
    fn the_period_covers_the_oldest_recent_age() {
        let mut p = PlanPacing::default();
        p.arrived(1.0, 0.7, AgentId(2)); // 0.3 s: 2 epochs of 0.25 s
        assert_eq!(p.period(1.0, 0.25, 0.005, 8, ALL).0, 2);
        p.arrived(1.1, 0.5, AgentId(3)); // 0.6 s: 3 epochs
        assert_eq!(p.period(1.1, 0.25, 0.005, 8, ALL).0, 3);
        // Far agents do not count, nor ages older than the memory.
        assert_eq!(p.period(1.1, 0.25, 0.005, 8, |a| a != AgentId(3)).0, 2);
        assert_eq!(p.period(1.1 + PACE_MEMORY + 0.2, 0.25, 0.005, 8, ALL).0, 1);
        // The cap holds.
        p.arrived(1.2, -5.0, AgentId(2));
        assert_eq!(p.period(1.2, 0.25, 0.005, 2, ALL).0, 2);
    }

    #[test]
    fn one_copy_that_went_round_a_lost_link_does_not_double_the_period() {
        let mut p = PlanPacing::default();
        for k in 0..19 {
            p.arrived(1.0 + 0.01 * f64::from(k), 0.9 + 0.01 * f64::from(k), AgentId(2));
            // 0.1 s
        }
        p.arrived(1.2, 0.9, AgentId(3)); // 0.3 s: around a lost link
        assert_eq!(p.period(1.2, 0.25, 0.005, 8, ALL).0, 1);
        p.arrived(1.21, 0.9, AgentId(3));
        p.arrived(1.22, 0.9, AgentId(3)); // three of 22 (> 10 %): the link is slow
        assert_eq!(p.period(1.22, 0.25, 0.005, 8, ALL).0, 2);
    }

    /// Regression (issue 18: the 16-agent forest at 300 ms): agents in the middle of the graph
    /// measured period 3, those at its edges 4; at every planning epoch of one the other's newest
    /// plan was missing, and two of every three plans were kept (0 of 2 targets in 46 s). The
    /// period flown is the largest pace heard; the pace sent is the own measure, so it falls
    /// when the link recovers.
    #[test]
    fn regression_agents_with_different_periods_kept_each_others_plans_missing() {
        let mut p = PlanPacing::default();
        p.arrived(1.0, 0.7, AgentId(2)); // 0.3 s: 2 epochs of 0.25 s
        p.heard_pace(1.0, 4, AgentId(3));
        assert_eq!(p.period(1.0, 0.25, 0.005, 8, ALL).0, 4, "the largest pace heard");
        assert_eq!(p.measured(), 2, "sent: the own measure, not the adopted period");
        assert_eq!(p.period(1.0, 0.25, 0.005, 3, ALL).0, 3, "capped");
        assert_eq!(p.period(1.0, 0.25, 0.005, 8, |a| a != AgentId(3)).0, 2, "only those within reach");
        // Forgotten after the memory: the team's period falls with the link's ages.
        assert_eq!(p.period(1.0 + PACE_MEMORY + 0.1, 0.25, 0.005, 8, ALL).0, 1);
        assert_eq!(p.measured(), 1);
        // Bounded, and clamped whatever arrives.
        for k in 0..1000 {
            p.heard_pace(2.0 + 1e-3 * f64::from(k), u64::MAX, AgentId(2));
            p.heard_pace(f64::NAN, 8, AgentId(2));
        }
        assert!(p.paces.len() <= PACE_SAMPLES);
        assert_eq!(p.period(3.0, 0.25, 0.005, 8, ALL).0, MAX_PLAN_PERIOD);
    }

    #[test]
    fn rounds_are_multiples_of_the_period() {
        let mut p = PlanPacing::default();
        assert!(p.due(0));
        assert_eq!(p.stand(5, 4), 8);
        assert!(!p.due(7) && p.due(8));
        assert_eq!(p.next_after(5), 8);
        assert_eq!(p.stand(8, 4), 12);
        assert_eq!(p.current(), 4);
    }

    #[test]
    fn regression_a_forged_age_is_ignored_and_the_memory_is_bounded() {
        let mut p = PlanPacing::default();
        for k in 0..1000 {
            p.arrived(f64::from(k), f64::NAN, AgentId(2));
            p.arrived(f64::from(k), f64::from(k) + 1.0, AgentId(2)); // from the future
            p.arrived(f64::from(k), f64::from(k), AgentId(2));
        }
        assert!(p.ages.len() <= PACE_SAMPLES);
        assert_eq!(p.period(999.0, 0.25, 0.005, 8, ALL).0, 1);
    }
}
