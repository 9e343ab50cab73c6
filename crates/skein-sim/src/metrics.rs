//! Safety measured, not assumed (principle 3): the minimum pairwise distance and the maximum
//! ‖v‖/v_max, ‖a‖/a_max, ‖u‖/j_max of every follower, checked over every plant step in
//! continuous time with the exact polynomial motion ([`skein_core::poly`]), and every violation
//! raised as an event. Obstacle clearance: the distance from each vehicle's centre to each
//! obstacle (exact, by the min-norm point of the obstacle's vertices at that instant) minus the
//! vehicle radius, at every plant step, with the bound between two steps
//! min_s d(s) ≥ (d(t) + d(t + h) − V h) / 2, V the largest relative speed over the step
//! (d is 1-Lipschitz in the relative position), so contacts between samples are not missed.

use serde::Serialize;
use skein_core::dynamics::{Limits, State, Vec3};
use skein_core::geometry::minnorm::min_norm_point;
use skein_core::poly;
use skein_core::region::sensing::MovingObstacle;

use crate::sink::{EventKind, EventRecord, SimEvent, Sink};

/// Relative slack above a limit before it counts as violated (floating-point rounding only).
pub const LIMIT_TOL: f64 = 1e-9;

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
    /// Pair (i<j) currently closer than 2r.
    colliding: Vec<bool>,
    min_pair: f64,
    min_pair_at: (f64, u32, u32),
    collisions: u64,
    limit_violations: u64,
    radius: f64,
    obstacles: Vec<MovingObstacle>,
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
            colliding: vec![false; n * n],
            min_pair: f64::INFINITY,
            min_pair_at: (0.0, 0, 0),
            collisions: 0,
            limit_violations: 0,
            radius,
            obstacles: Vec::new(),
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
        self.obstacles = obstacles;
        self.points = points;
        self.touching = vec![false; n];
        self
    }

    fn distances(&self, t: f64, p: &Vec3, out: &mut Vec<f64>) {
        out.clear();
        for o in &self.obstacles {
            let shift = o.velocity * t - p;
            let rel: Vec<Vec3> = o.shape.hull.vertices.iter().map(|v| v + shift).collect();
            out.push(min_norm_point(&rel).distance);
        }
        for q in &self.points {
            out.push((q - p).norm());
        }
    }

    /// Measures obstacle clearance over [t, t + h], from `start[i]` (holding `jerks[i]`) to
    /// `end[i]`, and raises an event when a contact episode starts.
    pub fn observe_obstacles(
        &mut self,
        t: f64,
        h: f64,
        start: &[State],
        jerks: &[Vec3],
        end: &[State],
        sink: &mut dyn Sink,
    ) {
        let m = self.obstacles.len() + self.points.len();
        if m == 0 {
            return;
        }
        let mut d0 = Vec::with_capacity(m);
        let mut d1 = Vec::with_capacity(m);
        for i in 0..start.len() {
            self.distances(t, &start[i].p, &mut d0);
            self.distances(t + h, &end[i].p, &mut d1);
            let vi = poly::max_speed(&start[i], &jerks[i], h);
            for k in 0..m {
                let vo = self.obstacles.get(k).map_or(0.0, |o| o.velocity.norm());
                let lb = ((d0[k] + d1[k] - (vi + vo) * h) / 2.0).min(d0[k]).min(d1[k]);
                let clearance = lb - self.radius;
                let a = &mut self.agents[i];
                a.min_obstacle_clearance = a.min_obstacle_clearance.min(clearance);
                if clearance < self.min_clearance {
                    self.min_clearance = clearance;
                    self.min_clearance_at = (t, i as u32 + 1, k as i64);
                }
                let idx = i * m + k;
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
        let n = states.len();
        for i in 0..n {
            let (x, j) = (&states[i], &jerks[i]);
            let vals = [poly::max_speed(x, j, h), poly::max_accel(x, j, h), j.norm()];
            let lims = [self.limits.v_max, self.limits.a_max, self.limits.j_max];
            const NAMES: [&str; 3] = ["speed", "acceleration", "jerk"];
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
        for i in 0..n {
            for k in (i + 1)..n {
                let d = poly::min_distance(&states[i], &jerks[i], &states[k], &jerks[k], h);
                for a in [i, k] {
                    self.agents[a].min_pair_distance = self.agents[a].min_pair_distance.min(d);
                }
                if d < self.min_pair {
                    self.min_pair = d;
                    self.min_pair_at = (t, i as u32 + 1, k as u32 + 1);
                }
                let hit = d < self.collision_distance;
                let idx = i * n + k;
                if hit && !self.colliding[idx] {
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
                self.colliding[idx] = hit;
            }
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
}
