//! Safety measured, not assumed (principle 3): the minimum pairwise distance and the maximum
//! ‖v‖/v_max, ‖a‖/a_max, ‖u‖/j_max of every follower, checked over every plant step in
//! continuous time with the exact polynomial motion ([`skein_core::poly`]), and every violation
//! raised as an event. Obstacle clearance: the distance from each vehicle's centre to each
//! obstacle (exact, by the min-norm point of the obstacle's vertices at that instant) minus the
//! vehicle radius, at every plant step, with the bound between two steps
//! min_s d(s) ≥ (d(t) + d(t + h) − V h) / 2, V the largest relative speed over the step
//! (d is 1-Lipschitz in the relative position), so contacts between samples are not missed.
//!
//! **Broad phase** (pairs): a pair's exact closest approach over a step is computed only when it
//! could change a result. Over [t, t + h] follower i moves at most s_i = h · max‖v_i‖ from
//! p_i(t), so the pair's distance is at least ‖p_i − p_k‖ − s_i − s_k; a pair whose bound
//! exceeds both followers' closest approach so far and 2r changes neither their minima, nor
//! the run's minimum, nor any contact, and is skipped. Candidates come from one sort of the
//! followers along x and a window of R_i = max(m_i, 2r) + s_i + max_k s_k around each (m_i:
//! i's closest approach so far), and are processed in (i, k) order, so every number and every
//! event is the one the all-pairs check gives ([`Metrics::observe_exhaustive`], tested
//! against it). In formation flight m_i is about the spacing, so each follower meets a
//! bounded number of others and the check is O(N log N) instead of O(N²).

use serde::Serialize;
use skein_core::dynamics::{Limits, State, Vec3};
use skein_core::geometry::minnorm::min_norm_point;
use skein_core::poly;
use skein_core::region::sensing::MovingObstacle;

use crate::sink::{EventKind, EventRecord, SimEvent, Sink};

/// Relative slack above a limit before it counts as violated (floating-point rounding only).
pub const LIMIT_TOL: f64 = 1e-9;

/// A pair is skipped only when its lower bound beats what it could change by this much (m), so
/// that rounding in the bound never hides a closer approach.
const SKIP_MARGIN: f64 = 1e-9;

/// The broad phase's workspace: candidate pairs of one step (see the module docs).
#[derive(Debug, Clone, Default)]
struct PairScan {
    /// Each follower's largest speed over the step, m/s (filled by the limit check).
    speed: Vec<f64>,
    /// Each follower's largest displacement over the step (bounded above), m.
    reach: Vec<f64>,
    /// Followers sorted by x.
    order: Vec<u32>,
    /// Candidate pairs (i < k), sorted, unique.
    pairs: Vec<(u32, u32)>,
    /// The next step's list of pairs in contact (swapped with `Metrics::colliding`).
    next: Vec<(u32, u32)>,
}

impl PairScan {
    /// Every pair (i < k) that could change a minimum or a contact over a step of `h` s: all
    /// pairs within R_i of i along x, for every i (see the module docs).
    fn candidates(&mut self, states: &[State], h: f64, agents: &[AgentMetrics], contact: f64) {
        let n = states.len();
        self.reach.clear();
        // Relative slack on the root-found speed and an absolute one: the reach must bound
        // the true displacement.
        self.reach.extend(self.speed.iter().take(n).map(|v| v * h * (1.0 + 1e-6) + 1e-12));
        let reach_max = self.reach.iter().copied().fold(0.0, f64::max);
        self.order.clear();
        self.order.extend(0..n as u32);
        self.order.sort_unstable_by(|&a, &b| states[a as usize].p.x.total_cmp(&states[b as usize].p.x).then(a.cmp(&b)));
        self.pairs.clear();
        for (at, &i) in self.order.iter().enumerate() {
            let iu = i as usize;
            let x = states[iu].p.x;
            let r = agents[iu].min_pair_distance.max(contact) + self.reach[iu] + reach_max;
            let near = |k: &u32| (states[*k as usize].p.x - x).abs() <= r;
            for &k in self.order[at + 1..].iter().take_while(|k| near(k)) {
                self.pairs.push((i.min(k), i.max(k)));
            }
            for &k in self.order[..at].iter().rev().take_while(|k| near(k)) {
                self.pairs.push((i.min(k), i.max(k)));
            }
        }
        self.pairs.sort_unstable();
        self.pairs.dedup();
    }
}

/// Per-follower measurements.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct AgentMetrics {
    /// Agent id.
    pub id: u32,
    /// max ‖v‖ over the run, m/s.
    pub max_speed: f64,
    /// max ‖a‖, m/s².
    pub max_accel: f64,
    /// max ‖u‖, m/s³.
    pub max_jerk: f64,
    /// Closest approach to any other follower, m.
    pub min_pair_distance: f64,
    /// Limit-violation episodes.
    pub limit_violations: u64,
    /// Smallest clearance to any obstacle (centre distance − radius; lower bound between
    /// samples), m (∞ without obstacles).
    pub min_obstacle_clearance: f64,
}

/// Accumulates the measurements of a run.
#[derive(Debug, Clone)]
pub struct Metrics {
    limits: Limits,
    collision_distance: f64,
    agents: Vec<AgentMetrics>,
    /// (quantity index) → currently in a violation episode, per agent.
    violating: Vec<[bool; 3]>,
    /// Pairs (i < k, indices) currently closer than 2r, sorted.
    colliding: Vec<(u32, u32)>,
    /// The broad phase's workspace (not state: rebuilt every step).
    scan: PairScan,
    min_pair: f64,
    min_pair_at: (f64, u32, u32),
    collisions: u64,
    limit_violations: u64,
    radius: f64,
    obstacles: Vec<MovingObstacle>,
    /// Each obstacle's bounding box at t = 0 (min, max corners), m: the cheap lower bound.
    boxes: Vec<(Vec3, Vec3)>,
    points: Vec<Vec3>,
    /// Agent × obstacle currently in contact.
    touching: Vec<bool>,
    min_clearance: f64,
    min_clearance_at: (f64, u32, i64),
    obstacle_contacts: u64,
}

impl Metrics {
    /// Metrics for `n` followers with `limits` and vehicle radius `radius` (m).
    pub fn new(n: usize, limits: Limits, radius: f64) -> Self {
        Self {
            limits,
            collision_distance: 2.0 * radius,
            agents: (0..n)
                .map(|i| AgentMetrics {
                    id: i as u32 + 1,
                    max_speed: 0.0,
                    max_accel: 0.0,
                    max_jerk: 0.0,
                    min_pair_distance: f64::INFINITY,
                    limit_violations: 0,
                    min_obstacle_clearance: f64::INFINITY,
                })
                .collect(),
            violating: vec![[false; 3]; n],
            colliding: Vec::new(),
            scan: PairScan::default(),
            min_pair: f64::INFINITY,
            min_pair_at: (0.0, 0, 0),
            collisions: 0,
            limit_violations: 0,
            radius,
            obstacles: Vec::new(),
            boxes: Vec::new(),
            points: Vec::new(),
            touching: Vec::new(),
            min_clearance: f64::INFINITY,
            min_clearance_at: (0.0, 0, -1),
            obstacle_contacts: 0,
        }
    }

    /// Also measures clearance to these obstacles (polytopes moving with constant velocity,
    /// static points).
    pub fn with_obstacles(mut self, obstacles: Vec<MovingObstacle>, points: Vec<Vec3>) -> Self {
        let n = self.agents.len() * (obstacles.len() + points.len());
        self.boxes = obstacles
            .iter()
            .map(|o| {
                let vs = &o.shape.hull.vertices;
                let lo = vs.iter().fold(Vec3::repeat(f64::INFINITY), |m, v| m.inf(v));
                let hi = vs.iter().fold(Vec3::repeat(f64::NEG_INFINITY), |m, v| m.sup(v));
                (lo, hi)
            })
            .collect();
        self.obstacles = obstacles;
        self.points = points;
        self.touching = vec![false; n];
        self
    }

    /// The distance from `p` to obstacle (or point) `k` at time `t`, m: exact (the min-norm
    /// point of the obstacle's vertices there), or with `bound` only a lower bound (the
    /// distance to its bounding box, which contains it).
    fn distance(&self, k: usize, t: f64, p: &Vec3, bound: bool) -> f64 {
        let Some(o) = self.obstacles.get(k) else {
            return (self.points[k - self.obstacles.len()] - p).norm();
        };
        if bound {
            let (lo, hi) = self.boxes[k];
            let q = p - o.velocity * t;
            return (lo - q).sup(&(q - hi)).sup(&Vec3::zeros()).norm();
        }
        let shift = o.velocity * t - p;
        let rel: Vec<Vec3> = o.shape.hull.vertices.iter().map(|v| v + shift).collect();
        min_norm_point(&rel).distance
    }

    /// Measures obstacle clearance over [t, t + h], from `start[i]` (holding `jerks[i]`) to
    /// `end[i]`, and raises an event when a contact episode starts. An (agent, obstacle) pair
    /// whose bound from the bounding box already exceeds the agent's smallest clearance so far
    /// (and 0) changes nothing and skips the exact distance (the same numbers and events as
    /// [`Metrics::observe_obstacles_exhaustive`], tested).
    pub fn observe_obstacles(
        &mut self,
        t: f64,
        h: f64,
        start: &[State],
        jerks: &[Vec3],
        end: &[State],
        sink: &mut dyn Sink,
    ) {
        self.clearances(t, h, start, jerks, end, sink, true);
    }

    /// [`Metrics::observe_obstacles`] with the exact distance of every (agent, obstacle) pair:
    /// the reference its pruning is tested against.
    pub fn observe_obstacles_exhaustive(
        &mut self,
        t: f64,
        h: f64,
        start: &[State],
        jerks: &[Vec3],
        end: &[State],
        sink: &mut dyn Sink,
    ) {
        self.clearances(t, h, start, jerks, end, sink, false);
    }

    #[allow(clippy::too_many_arguments)]
    fn clearances(
        &mut self,
        t: f64,
        h: f64,
        start: &[State],
        jerks: &[Vec3],
        end: &[State],
        sink: &mut dyn Sink,
        prune: bool,
    ) {
        let m = self.obstacles.len() + self.points.len();
        if m == 0 {
            return;
        }
        for i in 0..start.len() {
            let vi = poly::max_speed(&start[i], &jerks[i], h);
            for k in 0..m {
                let vo = self.obstacles.get(k).map_or(0.0, |o| o.velocity.norm());
                // min_s d(s) ≥ (d(t) + d(t + h) − V h) / 2, and ≤ both ends: monotone in the two
                // distances, so box distances give a lower bound of the bound.
                let lower = |d0: f64, d1: f64| ((d0 + d1 - (vi + vo) * h) / 2.0).min(d0).min(d1);
                let idx = i * m + k;
                if prune && k < self.obstacles.len() {
                    let cheap = lower(self.distance(k, t, &start[i].p, true), self.distance(k, t + h, &end[i].p, true));
                    if cheap - self.radius > self.agents[i].min_obstacle_clearance.max(0.0) + SKIP_MARGIN {
                        self.touching[idx] = false;
                        continue;
                    }
                }
                let lb = lower(self.distance(k, t, &start[i].p, false), self.distance(k, t + h, &end[i].p, false));
                let clearance = lb - self.radius;
                let a = &mut self.agents[i];
                a.min_obstacle_clearance = a.min_obstacle_clearance.min(clearance);
                if clearance < self.min_clearance {
                    self.min_clearance = clearance;
                    self.min_clearance_at = (t, i as u32 + 1, k as i64);
                }
                let hit = clearance < 0.0;
                if hit && !self.touching[idx] {
                    self.obstacle_contacts += 1;
                    sink.event(&EventRecord {
                        t,
                        agent: i as u32 + 1,
                        event: EventKind::Sim(SimEvent::ObstacleContact { obstacle: k, clearance }),
                    });
                }
                self.touching[idx] = hit;
            }
        }
    }

    /// Smallest obstacle clearance (m, ∞ without obstacles) and (t, agent, obstacle index).
    pub fn min_clearance(&self) -> (f64, (f64, u32, i64)) {
        (self.min_clearance, self.min_clearance_at)
    }

    /// Obstacle contact episodes.
    pub fn obstacle_contacts(&self) -> u64 {
        self.obstacle_contacts
    }

    /// Measures the interval [t, t + h] over which follower i starts in `states[i]` and holds
    /// `jerks[i]`, and raises events for new violations and contacts.
    pub fn observe(&mut self, t: f64, h: f64, states: &[State], jerks: &[Vec3], sink: &mut dyn Sink) {
        self.observe_limits(t, h, states, jerks, sink);
        self.scan.candidates(states, h, &self.agents, self.collision_distance);
        let mut next = std::mem::take(&mut self.scan.next);
        next.clear();
        let pairs = std::mem::take(&mut self.scan.pairs);
        for &(i, k) in &pairs {
            let (iu, ku) = (i as usize, k as usize);
            let bound = (states[iu].p - states[ku].p).norm() - self.scan.reach[iu] - self.scan.reach[ku];
            let floor =
                self.agents[iu].min_pair_distance.max(self.agents[ku].min_pair_distance).max(self.collision_distance);
            if bound > floor + SKIP_MARGIN {
                continue;
            }
            let d = poly::min_distance(&states[iu], &jerks[iu], &states[ku], &jerks[ku], h);
            self.pair(t, iu, ku, d, &mut next, sink);
        }
        self.scan.pairs = pairs;
        self.scan.next = std::mem::replace(&mut self.colliding, next);
    }

    /// The limits of eq. (3) over the step (and each follower's largest speed, for the broad
    /// phase).
    fn observe_limits(&mut self, t: f64, h: f64, states: &[State], jerks: &[Vec3], sink: &mut dyn Sink) {
        self.scan.speed.resize(states.len(), 0.0);
        for i in 0..states.len() {
            let (x, j) = (&states[i], &jerks[i]);
            let vals = [poly::max_speed(x, j, h), poly::max_accel(x, j, h), j.norm()];
            let lims = [self.limits.v_max, self.limits.a_max, self.limits.j_max];
            const NAMES: [&str; 3] = ["speed", "acceleration", "jerk"];
            self.scan.speed[i] = vals[0];
            let m = &mut self.agents[i];
            m.max_speed = m.max_speed.max(vals[0]);
            m.max_accel = m.max_accel.max(vals[1]);
            m.max_jerk = m.max_jerk.max(vals[2]);
            for q in 0..3 {
                let over = vals[q] > lims[q] * (1.0 + LIMIT_TOL);
                if over && !self.violating[i][q] {
                    m.limit_violations += 1;
                    self.limit_violations += 1;
                    sink.event(&EventRecord {
                        t,
                        agent: i as u32 + 1,
                        event: EventKind::Sim(SimEvent::LimitViolation {
                            quantity: NAMES[q],
                            value: vals[q],
                            limit: lims[q],
                        }),
                    });
                }
                self.violating[i][q] = over;
            }
        }
    }

    /// [`Metrics::observe`] with the exact closest approach of every pair: the reference the
    /// broad phase is tested against (same numbers, same events), O(N²) per step.
    pub fn observe_exhaustive(&mut self, t: f64, h: f64, states: &[State], jerks: &[Vec3], sink: &mut dyn Sink) {
        self.observe_limits(t, h, states, jerks, sink);
        let n = states.len();
        let mut next = Vec::new();
        for i in 0..n {
            for k in (i + 1)..n {
                let d = poly::min_distance(&states[i], &jerks[i], &states[k], &jerks[k], h);
                self.pair(t, i, k, d, &mut next, sink);
            }
        }
        self.colliding = next;
    }

    /// Records the closest approach `d` of followers i < k over the step starting at `t`;
    /// pushes the pair to `next` (in order) while it is closer than 2r.
    fn pair(&mut self, t: f64, i: usize, k: usize, d: f64, next: &mut Vec<(u32, u32)>, sink: &mut dyn Sink) {
        for a in [i, k] {
            self.agents[a].min_pair_distance = self.agents[a].min_pair_distance.min(d);
        }
        if d < self.min_pair {
            self.min_pair = d;
            self.min_pair_at = (t, i as u32 + 1, k as u32 + 1);
        }
        if d < self.collision_distance {
            let key = (i as u32, k as u32);
            if self.colliding.binary_search(&key).is_err() {
                self.collisions += 1;
                sink.event(&EventRecord {
                    t,
                    agent: i as u32 + 1,
                    event: EventKind::Sim(SimEvent::Collision {
                        other: k as u32 + 1,
                        distance: d,
                        min_allowed: self.collision_distance,
                    }),
                });
            }
            next.push(key);
        }
    }

    /// Per-follower results.
    pub fn agents(&self) -> &[AgentMetrics] {
        &self.agents
    }

    /// Closest approach of any two followers, m (∞ for one follower), with (t, i, j).
    pub fn min_pair(&self) -> (f64, (f64, u32, u32)) {
        (self.min_pair, self.min_pair_at)
    }

    /// Collision episodes (pairs closer than 2r).
    pub fn collisions(&self) -> u64 {
        self.collisions
    }

    /// Limit-violation episodes.
    pub fn limit_violations(&self) -> u64 {
        self.limit_violations
    }

    /// max over followers of (‖v‖/v_max, ‖a‖/a_max, ‖u‖/j_max).
    pub fn max_ratios(&self) -> (f64, f64, f64) {
        let f = |g: fn(&AgentMetrics) -> f64, lim: f64| self.agents.iter().map(g).fold(0.0, f64::max) / lim;
        (
            f(|m| m.max_speed, self.limits.v_max),
            f(|m| m.max_accel, self.limits.a_max),
            f(|m| m.max_jerk, self.limits.j_max),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sink::MemorySink;

    #[test]
    fn violations_and_contacts_are_events_once_per_episode() {
        let lim = Limits { v_max: 1.0, a_max: 1.0, j_max: 1.0 };
        let mut m = Metrics::new(2, lim, 0.1);
        let mut sink = MemorySink::default();
        let fast = State { p: Vec3::zeros(), v: Vec3::new(1.5, 0.0, 0.0), a: Vec3::zeros() };
        let near = State::at_rest(Vec3::new(0.15, 0.0, 0.0));
        for k in 0..3 {
            m.observe(k as f64, 0.01, &[fast, near], &[Vec3::zeros(), Vec3::zeros()], &mut sink);
        }
        assert_eq!(m.limit_violations(), 1);
        assert_eq!(m.collisions(), 1);
        assert_eq!(sink.events.len(), 2);
        assert!(m.max_ratios().0 > 1.49);
        assert!(m.min_pair().0 < 0.15);
    }

    /// A swarm of `n` followers in a cube of side `side` (m), random motion.
    fn swarm(rng: &mut rand_chacha::ChaCha8Rng, n: usize, side: f64) -> (Vec<State>, Vec<Vec3>) {
        use rand::RngExt;
        let mut v3 = |s: f64| Vec3::new(rng.random_range(-s..s), rng.random_range(-s..s), rng.random_range(-s..s));
        let states = (0..n).map(|_| State { p: v3(side), v: v3(1.5), a: v3(3.0) }).collect();
        let jerks = (0..n).map(|_| v3(20.0)).collect();
        (states, jerks)
    }

    #[test]
    fn the_broad_phase_gives_the_all_pairs_numbers_and_events() {
        use rand::SeedableRng;
        let lim = Limits { v_max: 2.0, a_max: 3.0, j_max: 25.0 };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2026);
        let mut skipped_some = false;
        for case in 0..120 {
            let n = 2 + case % 60;
            // Dense swarms (contacts) and sparse ones (most pairs pruned).
            let side = if case % 3 == 0 { 0.5 } else { 0.3 * n as f64 };
            let (mut states, jerks) = swarm(&mut rng, n, side);
            let (mut fast, mut slow) = (Metrics::new(n, lim, 0.1), Metrics::new(n, lim, 0.1));
            let (mut a, mut b) = (MemorySink::default(), MemorySink::default());
            let h = 0.01;
            for step in 0..30 {
                let t = step as f64 * h;
                fast.observe(t, h, &states, &jerks, &mut a);
                slow.observe_exhaustive(t, h, &states, &jerks, &mut b);
                skipped_some |= fast.scan.pairs.len() < n * (n - 1) / 2;
                for (x, j) in states.iter_mut().zip(&jerks) {
                    *x = x.propagate(j, h);
                }
            }
            assert_eq!(fast.agents(), slow.agents(), "case {case}: per-follower results");
            assert_eq!(fast.min_pair(), slow.min_pair(), "case {case}");
            assert_eq!(fast.collisions(), slow.collisions(), "case {case}");
            assert_eq!(fast.colliding, slow.colliding, "case {case}");
            assert_eq!(a.events, b.events, "case {case}: the same events in the same order");
        }
        assert!(skipped_some, "the sparse swarms must let the broad phase skip pairs");
    }

    #[test]
    fn a_contact_episode_ends_when_the_pair_leaves_the_window() {
        let lim = Limits { v_max: 10.0, a_max: 10.0, j_max: 10.0 };
        let mut m = Metrics::new(3, lim, 0.1);
        let mut sink = MemorySink::default();
        let z = [Vec3::zeros(); 3];
        let at = |x: f64| State::at_rest(Vec3::new(x, 0.0, 0.0));
        m.observe(0.0, 0.01, &[at(0.0), at(0.15), at(5.0)], &z, &mut sink);
        assert_eq!(m.collisions(), 1);
        // Far apart: the pair is no longer a candidate, and its episode is over ...
        m.observe(0.01, 0.01, &[at(0.0), at(3.0), at(5.0)], &z, &mut sink);
        assert!(m.colliding.is_empty());
        // ... so meeting again is a new episode.
        m.observe(0.02, 0.01, &[at(0.0), at(0.15), at(5.0)], &z, &mut sink);
        assert_eq!(m.collisions(), 2);
    }

    #[test]
    fn pruned_clearances_give_the_exhaustive_numbers_and_events() {
        use rand::{RngExt, SeedableRng};
        use skein_core::region::Obstacle;
        let lim = Limits { v_max: 2.0, a_max: 3.0, j_max: 25.0 };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        for case in 0..40 {
            let n = 1 + case % 12;
            let (mut states, jerks) = swarm(&mut rng, n, 3.0);
            let obstacles: Vec<MovingObstacle> = (0..1 + case % 9)
                .map(|_| {
                    let lo = Vec3::new(
                        rng.random_range(-3.0..3.0),
                        rng.random_range(-3.0..3.0),
                        rng.random_range(-3.0..3.0),
                    );
                    let hi = lo
                        + Vec3::new(
                            rng.random_range(0.05..1.0),
                            rng.random_range(0.05..1.0),
                            rng.random_range(0.05..1.0),
                        );
                    let v =
                        if case % 2 == 0 { Vec3::zeros() } else { Vec3::new(rng.random_range(-1.0..1.0), 0.0, 0.0) };
                    MovingObstacle { shape: Obstacle::from_box(&lo, &hi), velocity: v }
                })
                .collect();
            let points = vec![Vec3::new(0.5, 0.5, 0.5)];
            let mut fast = Metrics::new(n, lim, 0.1).with_obstacles(obstacles.clone(), points.clone());
            let mut slow = Metrics::new(n, lim, 0.1).with_obstacles(obstacles, points);
            let (mut a, mut b) = (MemorySink::default(), MemorySink::default());
            let h = 0.01;
            for step in 0..40 {
                let t = step as f64 * h;
                let end: Vec<State> = states.iter().zip(&jerks).map(|(x, j)| x.propagate(j, h)).collect();
                fast.observe_obstacles(t, h, &states, &jerks, &end, &mut a);
                slow.observe_obstacles_exhaustive(t, h, &states, &jerks, &end, &mut b);
                states = end;
            }
            assert_eq!(fast.agents(), slow.agents(), "case {case}");
            assert_eq!(fast.min_clearance(), slow.min_clearance(), "case {case}");
            assert_eq!(fast.obstacle_contacts(), slow.obstacle_contacts(), "case {case}");
            assert_eq!(fast.touching, slow.touching, "case {case}");
            assert_eq!(a.events, b.events, "case {case}");
        }
    }
}
