//! Piecewise-constant-jerk trajectories: the exact motion of the triple integrator (eqs. 1–2)
//! under a zero-order-hold jerk. Used for the virtual leader's plan (Sect. 4.4; here the
//! straight-line planner of [`crate::leader`]) and, later, for the MPC plans that agents broadcast.
//!
//! Units: s, m, m/s, m/s², m/s³.

use serde::{Deserialize, Serialize};

use crate::dynamics::{State, Vec3};

/// One constant-jerk piece: from `t0` (s) for `duration` (s) starting in `start`, jerk `jerk` (m/s³).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Segment {
    /// Start time, s.
    pub t0: f64,
    /// Duration, s (> 0).
    pub duration: f64,
    /// State at `t0`.
    pub start: State,
    /// Jerk held over the piece, m/s³.
    pub jerk: Vec3,
}

impl Segment {
    /// End time, s.
    pub fn t1(&self) -> f64 {
        self.t0 + self.duration
    }
    /// State at the end of the piece.
    pub fn end(&self) -> State {
        self.start.propagate(&self.jerk, self.duration)
    }
}

/// A piecewise-constant-jerk trajectory. Before its first piece it is the first start state;
/// after the last piece it continues with zero jerk from the final state (plans end at rest, so
/// that is "stay put").
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Trajectory {
    segments: Vec<Segment>,
    /// State before the first piece / when empty.
    origin: State,
    /// Time of `origin` when there are no pieces, s.
    origin_t: f64,
}

impl Trajectory {
    /// A trajectory that stays in `state` (which should be at rest) from time `t` (s).
    pub fn hold(t: f64, state: State) -> Self {
        Self { segments: Vec::new(), origin: state, origin_t: t }
    }

    /// Builds a trajectory from `start` at `t0` by holding each (duration, jerk) in turn.
    /// Pieces with non-positive duration are skipped.
    pub fn from_jerks(t0: f64, start: State, pieces: &[(f64, Vec3)]) -> Self {
        let mut tr = Self::hold(t0, start);
        tr.extend(pieces);
        tr
    }

    /// Appends pieces at the end of the trajectory (continuing from its final state).
    pub fn extend(&mut self, pieces: &[(f64, Vec3)]) {
        let mut t = self.end_time();
        let mut x = self.final_state();
        for &(d, j) in pieces {
            if d > 0.0 {
                self.segments.push(Segment { t0: t, duration: d, start: x, jerk: j });
                x = x.propagate(&j, d);
                t += d;
            }
        }
    }

    /// Cuts the trajectory at time `t` (s): pieces after `t` are dropped, the piece containing
    /// `t` is shortened to end there.
    pub fn truncate_after(&mut self, t: f64) {
        if t <= self.start_time() {
            self.origin = self.state_at(t);
            self.origin_t = t;
            self.segments.clear();
            return;
        }
        self.segments.retain(|s| s.t0 < t);
        if let Some(last) = self.segments.last_mut() {
            if last.t1() > t {
                last.duration = t - last.t0;
            }
        }
    }

    /// Appends `other`, which must start at or after this trajectory's end time. A gap is
    /// filled with a zero-jerk piece from this trajectory's final state (plans end at rest).
    pub fn append(&mut self, other: &Trajectory) {
        let gap = other.start_time() - self.end_time();
        if gap > 0.0 {
            self.extend(&[(gap, Vec3::zeros())]);
        }
        self.segments.extend_from_slice(&other.segments);
    }

    /// Appends one piece that starts at time `t` (s) from `start` — not necessarily where the
    /// trajectory ended (a virtual leader may be moved) — holding `jerk` for `duration` s.
    /// Pieces after `t` are dropped first.
    pub fn push_piece(&mut self, t: f64, start: State, duration: f64, jerk: Vec3) {
        self.truncate_after(t);
        if self.segments.is_empty() {
            self.origin_t = t;
            self.origin = start;
        } else if self.end_time() < t {
            // Coast to `t` so that the pieces stay contiguous in time.
            self.extend(&[(t - self.end_time(), Vec3::zeros())]);
        }
        if duration > 0.0 {
            self.segments.push(Segment { t0: t, duration, start, jerk });
        }
    }

    /// Replaces the pieces from index `idx` on with `tail` (a mirror of a trajectory that is
    /// sent as its changed suffix, e.g. over the network).
    pub fn replace_from(&mut self, idx: usize, tail: &[Segment]) {
        self.segments.truncate(idx);
        self.segments.extend_from_slice(tail);
    }

    /// Index of the first piece where this trajectory and `other` differ (their common prefix).
    pub fn common_prefix(&self, other: &Trajectory) -> usize {
        self.segments.iter().zip(&other.segments).take_while(|(a, b)| a == b).count()
    }

    /// The jerk sequence of this trajectory from time `t` (s) on, flown from `state` instead:
    /// what an agent does when it keeps to a path the others predicted for it.
    pub fn restarted(&self, t: f64, state: State) -> Trajectory {
        let pieces: Vec<(f64, Vec3)> =
            self.segments.iter().filter(|s| s.t1() > t).map(|s| (s.t1() - s.t0.max(t), s.jerk)).collect();
        Trajectory::from_jerks(t, state, &pieces)
    }

    /// The same motion moved by `d` (m): a formation slot's path from the leader's.
    pub fn shifted(&self, d: &Vec3) -> Trajectory {
        let mut out = self.clone();
        out.origin.p += d;
        for s in &mut out.segments {
            s.start.p += d;
        }
        out
    }

    /// The constant-jerk pieces.
    pub fn segments(&self) -> &[Segment] {
        &self.segments
    }

    /// Start time, s.
    pub fn start_time(&self) -> f64 {
        self.segments.first().map_or(self.origin_t, |s| s.t0)
    }

    /// End time of the last piece, s.
    pub fn end_time(&self) -> f64 {
        self.segments.last().map_or(self.origin_t, |s| s.t1())
    }

    /// State at the end of the last piece.
    pub fn final_state(&self) -> State {
        self.segments.last().map_or(self.origin, |s| s.end())
    }

    /// The piece active at time `t` (s), if `t` lies within the pieces.
    pub fn segment_at(&self, t: f64) -> Option<&Segment> {
        if self.segments.is_empty() || t < self.start_time() || t >= self.end_time() {
            return None;
        }
        let idx = self.segments.partition_point(|s| s.t1() <= t);
        self.segments.get(idx)
    }

    /// Exact state at time `t` (s) and the jerk held at that instant (m/s³).
    pub fn sample(&self, t: f64) -> (State, Vec3) {
        if let Some(seg) = self.segment_at(t) {
            return (seg.start.propagate(&seg.jerk, t - seg.t0), seg.jerk);
        }
        if t < self.start_time() {
            return (self.segments.first().map_or(self.origin, |s| s.start), Vec3::zeros());
        }
        let xf = self.final_state();
        (xf.propagate(&Vec3::zeros(), t - self.end_time()), Vec3::zeros())
    }

    /// Exact state at time `t` (s).
    pub fn state_at(&self, t: f64) -> State {
        self.sample(t).0
    }

    /// The smallest axis-aligned box (lo, hi, m) holding every position from time `t` (s) on,
    /// exact: per piece and axis, the cubic's values at the ends and at its turning points.
    /// `None` when the trajectory does not end at rest (after its last piece it drifts without
    /// bound); a residual speed and acceleration below 1e-6 (m/s, m/s²) counts as rest, padded
    /// by 1 mm.
    pub fn bounds_from(&self, t: f64) -> Option<(Vec3, Vec3)> {
        self.bounds_between(t, f64::INFINITY)
    }

    /// [`Self::bounds_from`] over the times [`ta`, `tb`] (s) only; `None` when `tb` lies after
    /// the last piece and the trajectory does not end at rest.
    pub fn bounds_between(&self, ta: f64, tb: f64) -> Option<(Vec3, Vec3)> {
        let end = self.final_state();
        let tail = tb > self.end_time();
        if tail && (end.v.norm() > 1e-6 || end.a.norm() > 1e-6) {
            return None;
        }
        let here = self.state_at(ta.min(self.end_time())).p;
        let (mut lo, mut hi) = (here, here);
        let mut grow = |p: &Vec3| {
            lo = lo.inf(p);
            hi = hi.sup(p);
        };
        for seg in self.segments.iter().filter(|s| s.t1() > ta && s.t0 < tb) {
            let from = (ta - seg.t0).max(0.0);
            let to = (tb - seg.t0).min(seg.duration);
            let x = &seg.start;
            grow(&x.propagate(&seg.jerk, from).p);
            grow(&x.propagate(&seg.jerk, to).p);
            for k in 0..3 {
                // v(τ) = v0 + a0 τ + j τ²/2 = 0.
                let (c0, c1, c2) = (x.v[k], x.a[k], 0.5 * seg.jerk[k]);
                let mut roots = [f64::NAN; 2];
                if c2.abs() > 1e-15 {
                    let disc = c1 * c1 - 4.0 * c2 * c0;
                    if disc >= 0.0 {
                        let r = disc.sqrt();
                        roots = [(-c1 - r) / (2.0 * c2), (-c1 + r) / (2.0 * c2)];
                    }
                } else if c1.abs() > 1e-15 {
                    roots[0] = -c0 / c1;
                }
                for tau in roots.into_iter().filter(|r| *r > from && *r < to) {
                    grow(&x.propagate(&seg.jerk, tau).p);
                }
            }
        }
        if tail {
            grow(&end.p);
        } else if tb < self.start_time() || self.segments.is_empty() {
            grow(&self.state_at(tb).p);
        }
        let pad = Vec3::repeat(1e-3);
        Some((lo - pad, hi + pad))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Regression: an agent flying a plan of 0.125 s pieces at 200 Hz read the jerk at the
    /// control instant; piece end times are sums that carry rounding, so at a boundary it could
    /// take the previous piece's jerk for one period and exceed a_max by 0.3 %. Reading at the
    /// middle of the period is always inside the right piece.
    #[test]
    fn regression_plan_jerk_read_at_a_piece_boundary_took_the_previous_piece() {
        let h = 0.125;
        let pieces: Vec<(f64, Vec3)> = (0..40).map(|k| (h, Vec3::new(k as f64, 0.0, 0.0))).collect();
        let mut wrong_at_instant = 0;
        let dt = 1.0 / 200.0;
        for epoch in 0..400u64 {
            // Start times as the cycle makes them: the commit step, 10 periods into the epoch.
            let start = epoch * 50 + 10;
            let t0 = start as f64 * dt;
            let tr = Trajectory::from_jerks(t0, State::at_rest(Vec3::zeros()), &pieces);
            for k in 0..(40 * 25) {
                let t = (start + k) as f64 * dt;
                let piece = (k / 25) as f64;
                assert_eq!(tr.sample(t + 0.5 * dt).1.x, piece, "epoch {epoch} step {k}");
                wrong_at_instant += usize::from(tr.sample(t).1.x != piece);
            }
        }
        // The failure mode exists (so the half-period read is what makes it right).
        assert!(wrong_at_instant > 0);
    }

    #[test]
    fn sampling_matches_propagation() {
        let x0 = State::at_rest(Vec3::new(1.0, 0.0, 0.0));
        let tr = Trajectory::from_jerks(
            2.0,
            x0,
            &[(0.5, Vec3::new(1.0, 0.0, 0.0)), (0.0, Vec3::zeros()), (0.5, Vec3::new(-1.0, 0.0, 0.0))],
        );
        assert_eq!(tr.segments().len(), 2);
        assert_eq!(tr.end_time(), 3.0);
        let (x, j) = tr.sample(2.25);
        assert_eq!(j, Vec3::new(1.0, 0.0, 0.0));
        assert_eq!(x, x0.propagate(&Vec3::new(1.0, 0.0, 0.0), 0.25));
        let mid = x0.propagate(&Vec3::new(1.0, 0.0, 0.0), 0.5);
        assert_eq!(tr.state_at(2.75), mid.propagate(&Vec3::new(-1.0, 0.0, 0.0), 0.25));
        assert_eq!(tr.state_at(1.0), x0);
        // After the end: zero jerk from the final state.
        let xf = tr.final_state();
        assert_eq!(tr.state_at(4.0), xf.propagate(&Vec3::zeros(), 1.0));
    }

    #[test]
    fn bounds_from_hold_every_sampled_position_and_are_tight() {
        // A plan that swings out and back and ends at rest.
        let x0 = State::at_rest(Vec3::new(1.0, -2.0, 0.5));
        let j = Vec3::new(4.0, -3.0, 1.0);
        let tr = Trajectory::from_jerks(0.0, x0, &[(0.5, j), (1.0, -j), (0.5, j)]);
        assert!(tr.final_state().v.norm() < 1e-12 && tr.final_state().a.norm() < 1e-12);
        for t0 in [0.0, 0.3, 0.9, 1.7, 2.5] {
            let (lo, hi) = tr.bounds_from(t0).unwrap();
            let (mut slo, mut shi) = (Vec3::repeat(f64::INFINITY), Vec3::repeat(f64::NEG_INFINITY));
            for k in 0..=4000 {
                let t = t0 + k as f64 * 1e-3;
                let p = tr.state_at(t).p;
                assert!(p.iter().zip(lo.iter().zip(hi.iter())).all(|(v, (l, h))| *v >= *l && *v <= *h), "{t}");
                slo = slo.inf(&p);
                shi = shi.sup(&p);
            }
            // Tight: within the padding and the sampling.
            assert!((slo - lo).amax() < 2e-3 && (hi - shi).amax() < 2e-3, "{t0}: {lo:?} {slo:?}");
        }
        // Windows: every sample inside, and within the padding of the sampled extremes.
        for (ta, tb) in [(0.0, 0.3), (0.2, 0.9), (0.45, 1.6), (1.9, 2.6), (-1.0, 0.1), (3.0, 4.0)] {
            let (lo, hi) = tr.bounds_between(ta, tb).unwrap();
            let (mut slo, mut shi) = (Vec3::repeat(f64::INFINITY), Vec3::repeat(f64::NEG_INFINITY));
            for k in 0..=1000 {
                let p = tr.state_at(ta + (tb - ta) * k as f64 / 1000.0).p;
                assert!(p.iter().zip(lo.iter().zip(hi.iter())).all(|(v, (l, h))| *v >= *l && *v <= *h), "{ta}..{tb}");
                slo = slo.inf(&p);
                shi = shi.sup(&p);
            }
            assert!((slo - lo).amax() < 2e-3 && (hi - shi).amax() < 2e-3, "{ta}..{tb}: {lo:?} {slo:?}");
        }
        // Not at rest at the end: no bound after the end, a bound within the pieces.
        let moving = Trajectory::from_jerks(0.0, x0, &[(0.5, j)]);
        assert!(moving.bounds_from(0.0).is_none());
        assert!(moving.bounds_between(0.0, 0.4).is_some());
        assert!(Trajectory::hold(0.0, x0).bounds_from(3.0).is_some());
    }
}
