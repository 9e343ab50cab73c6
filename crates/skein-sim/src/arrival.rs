//! Arrival measured honestly (principle 4): a target counts as reached when the *team* is
//! there, not when the virtual leader is. The leader is virtual: when the team starts goal
//! seeking it is placed on the target at once, and in formation flight it is handed the next
//! target as soon as it is within its reaching radius, while the followers still trail it.
//!
//! Target k is reached by the team at the first control instant t at which
//! - the team has reached targets 0..k−1 (in order) and the leader has been given target k
//!   (it pursues k or has passed it), and
//! - at least one follower is live, and every live follower i is within `tolerance` of its slot
//!   around the target: ‖p_i(t) − (g_k + Δp_i(t))‖ ≤ tolerance, with Δp_i the slot offset the
//!   agent flies or heads for (in formation flight its slot in the formation; while goal
//!   seeking, its goal is g_k + Δp_i by construction). When a goal around g_k lay in a known
//!   obstacle and the team agreed on a placement moved clear of it, g_k is that placement's
//!   reference point from then on, each follower is measured at the goal it heads for (its
//!   offset is its goal's from g_k, also when single goals were moved), and `team[k].goal_moved`
//!   bounds how far any goal moved.
//!
//! A follower whose computer is down (flown by its failsafe) is not live and is not waited
//! for; the summary says how many followers were live when each target was reached.
//!
//! The same instant also measures, per target, the smallest "worst follower error" seen while
//! the target was being pursued, so a run that did not arrive says how close the team came.

use serde::Serialize;
use skein_core::dynamics::Vec3;

/// The default team tolerance, m: a follower within this distance of its slot around the
/// target counts as there. It covers the leader's reaching radius (the leader moves on within
/// it) plus the consensus law's tracking lag at the leader's speeds; it is well below any
/// slot spacing the scenario validation admits for a formation of vehicles 0.1 m in radius
/// (slots are at least 2r apart), so a follower at someone else's slot does not count.
pub const DEFAULT_TEAM_TOLERANCE: f64 = 0.3;

/// Per-target result of the team measurement.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TeamTarget {
    /// Time the team reached it, s (null if it did not).
    pub reached_at: Option<f64>,
    /// Live followers when it was reached (null if it was not).
    pub live_followers: Option<usize>,
    /// Smallest, over the instants it was pursued, of the largest live follower's distance
    /// from its slot around the target, m (null if it was never pursued).
    pub closest_worst_error: Option<f64>,
    /// How far the team's placement around the target was moved because one of its goals lay
    /// in a known obstacle, m (null when it was not; agent/arrival.rs in skein-core).
    pub goal_moved: Option<f64>,
}

/// Follower `i`'s situation at one instant, for [`TeamArrival::observe`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FollowerAt {
    /// Measured position, m.
    pub position: Vec3,
    /// The slot offset Δp_i it flies or heads for, m.
    pub offset: Vec3,
    /// Whether its computer is up (a crashed vehicle flown by its failsafe is not live).
    pub live: bool,
}

/// The team's progress over the targets.
#[derive(Debug, Clone, PartialEq)]
pub struct TeamArrival {
    targets: Vec<Vec3>,
    /// Where the team's placement for each target is centred (the target unless moved).
    centres: Vec<Vec3>,
    tolerance: f64,
    results: Vec<TeamTarget>,
    next: usize,
}

impl TeamArrival {
    /// Measures arrival at `targets` (m, in order) with `tolerance` (m).
    pub fn new(targets: Vec<Vec3>, tolerance: f64) -> Self {
        let n = targets.len();
        let none = TeamTarget { reached_at: None, live_followers: None, closest_worst_error: None, goal_moved: None };
        Self { centres: targets.clone(), targets, tolerance, results: vec![none; n], next: 0 }
    }

    /// The tolerance, m.
    pub fn tolerance(&self) -> f64 {
        self.tolerance
    }

    /// Observes the followers at time `t` (s), when the leader has been given target
    /// `leader_target` (0-based; the number of targets it has reached so far). Returns the
    /// index of the target the team reached at this instant, if one, with the worst error.
    pub fn observe(&mut self, t: f64, leader_target: usize, followers: &[FollowerAt]) -> Option<(usize, f64)> {
        let k = self.next;
        let goal = *self.centres.get(k)?;
        if k > leader_target {
            return None;
        }
        let mut live = 0usize;
        let mut worst = 0.0f64;
        for f in followers.iter().filter(|f| f.live) {
            live += 1;
            worst = worst.max((f.position - goal - f.offset).norm());
        }
        if live == 0 {
            return None;
        }
        let r = &mut self.results[k];
        r.closest_worst_error = Some(r.closest_worst_error.map_or(worst, |w| w.min(worst)));
        if worst <= self.tolerance {
            r.reached_at = Some(t);
            r.live_followers = Some(live);
            self.next += 1;
            return Some((k, worst));
        }
        None
    }

    /// The team's placement for the target being pursued moved from `from` to `to` (m), with
    /// single goals moved up to `shift` (m) off their slots around `to`: its followers are
    /// measured against the goals they head for around `to` from now on, and `goal_moved` is
    /// the bound |to − target| + shift on how far any goal moved (never an understatement). A
    /// move from anywhere else (a stage past a bottleneck, not a target) changes nothing.
    pub fn moved(&mut self, from: Vec3, to: Vec3, shift: f64) {
        let k = self.next;
        let (Some(centre), Some(target)) = (self.centres.get_mut(k), self.targets.get(k)) else { return };
        if (*centre - from).norm() <= 1e-9 {
            *centre = to;
            self.results[k].goal_moved = Some((to - target).norm() + shift.max(0.0));
        }
    }

    /// Per-target results, in the targets' order.
    pub fn results(&self) -> &[TeamTarget] {
        &self.results
    }

    /// Targets the team reached.
    pub fn reached(&self) -> usize {
        self.next
    }

    /// Whether the team reached every target (false without targets: nothing was reached).
    pub fn all_reached(&self) -> bool {
        !self.targets.is_empty() && self.next == self.targets.len()
    }

    /// When the team reached the last target, s, if it reached them all.
    pub fn time_to_goal(&self) -> Option<f64> {
        if self.all_reached() {
            self.results.last().and_then(|r| r.reached_at)
        } else {
            None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(x: f64, y: f64, off: (f64, f64), live: bool) -> FollowerAt {
        FollowerAt { position: Vec3::new(x, y, 1.0), offset: Vec3::new(off.0, off.1, 0.0), live }
    }

    fn two_targets() -> TeamArrival {
        TeamArrival::new(vec![Vec3::new(0.0, 0.0, 1.0), Vec3::new(5.0, 0.0, 1.0)], 0.3)
    }

    #[test]
    fn the_leader_at_the_target_is_not_the_team_there() {
        // Regression: targets_reached followed the virtual leader, which jumps onto the target
        // when goal seeking starts; one follower behind a wall must keep the target unreached.
        let mut a = two_targets();
        let f = [at(0.5, 0.0, (0.5, 0.0), true), at(-3.0, 0.0, (-0.5, 0.0), true)];
        assert_eq!(a.observe(1.0, 1, &f), None);
        assert_eq!(a.reached(), 0);
        assert!((a.results()[0].closest_worst_error.unwrap() - 2.5).abs() < 1e-12);
        let f = [at(0.5, 0.0, (0.5, 0.0), true), at(-0.4, 0.1, (-0.5, 0.0), true)];
        let (k, worst) = a.observe(2.0, 1, &f).unwrap();
        assert_eq!(k, 0);
        assert!((worst - 0.02f64.sqrt()).abs() < 1e-12);
        assert_eq!(a.results()[0].reached_at, Some(2.0));
        assert_eq!(a.results()[0].live_followers, Some(2));
        assert_eq!(a.time_to_goal(), None, "one of two");
    }

    #[test]
    fn targets_count_in_order_and_only_once_given() {
        let mut a = two_targets();
        // At the second target's slots before the leader was given it: not counted, and the
        // first is not skipped.
        let f = [at(5.5, 0.0, (0.5, 0.0), true)];
        assert_eq!(a.observe(1.0, 0, &f), None);
        assert_eq!(a.results()[1].closest_worst_error, None);
        let f0 = [at(0.5, 0.0, (0.5, 0.0), true)];
        assert_eq!(a.observe(2.0, 0, &f0).map(|r| r.0), Some(0));
        // Reached once: the same position again changes nothing.
        assert_eq!(a.observe(2.5, 0, &f0), None);
        assert_eq!(a.observe(3.0, 0, &f), None, "target 1 not given to the leader yet");
        assert_eq!(a.observe(4.0, 1, &f).map(|r| r.0), Some(1));
        assert!(a.all_reached());
        assert_eq!(a.time_to_goal(), Some(4.0));
    }

    #[test]
    fn a_down_follower_is_not_waited_for_but_a_team_of_none_arrives_nowhere() {
        let mut a = two_targets();
        let f = [at(0.5, 0.0, (0.5, 0.0), true), at(-9.0, 0.0, (-0.5, 0.0), false)];
        assert_eq!(a.observe(1.0, 0, &f).map(|r| r.0), Some(0));
        assert_eq!(a.results()[0].live_followers, Some(1));
        let none = [at(5.5, 0.0, (0.5, 0.0), false)];
        assert_eq!(a.observe(2.0, 1, &none), None);
        assert!(!a.all_reached());
        assert!(!TeamArrival::new(Vec::new(), 0.3).all_reached());
    }
}
