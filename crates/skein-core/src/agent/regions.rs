//! The region exchange of one agent (Sect. 4.1, Algorithm 1): each epoch it grows its own
//! obstacle-free region C_i from its sensor view (IRIS, 3-D or 4-D position-time), then runs
//! Algorithm 1 with its neighbours, one round per control step, and keeps the finished common
//! region C = ∩ C_j of its d-hop neighbourhood for the vehicle's centre. While switching or
//! goal seeking it runs no exchange: it plans in its own region (0 rounds).
//!
//! ```text
//! Idle ──epoch starts (view)──▶ Running(round 1..d) ──rounds done──▶ Idle + CommonSnapshot
//!                  a new epoch before the end: the running one is abandoned (`region_incomplete`)
//! ```

use serde::{Deserialize, Serialize};

use crate::cycle;
use crate::dynamics::Vec3;
use crate::geometry::{Ellipsoid, HPolytope};
use crate::graph::{AgentId, AgentSet};
use crate::message::{Message, Payload, PlaneBatch};
use crate::planner::leader::RegionRef;
use crate::region::common::{BatchRejected, CommonRegion, RoundStats};
use crate::region::iris::Region;
use crate::region::local::{grow, LocalRegion, RegionSpace};
use crate::region::sensing::{SeenObstacle, SensorView};

use super::events::{AgentEvent, DropReason};
use super::params::AgentRegionParams;
use super::AgentOutput;

/// A common region for the vehicle's centre, in the space of the scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum HeldRegion {
    /// 3-D.
    D3(HPolytope<3>),
    /// 4-D position-time (time from the epoch start).
    D4(HPolytope<4>),
}

/// The latest finished common region of an agent.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CommonSnapshot {
    /// Its epoch.
    pub epoch: u64,
    /// The epoch's start time, s.
    pub t0: f64,
    /// The seed (the leader's position at t0), m.
    pub seed: Vec3,
    /// The region for the vehicle's centre.
    pub region: HeldRegion,
    /// Rounds run.
    pub rounds: u32,
    /// The agents whose own regions this region is known to be inside.
    pub coverage: AgentSet,
}

/// The set of reference points c at which every slot of a formation (offsets, m) with a
/// further `margin` (m) lies in `region` (a region for the vehicle's centre): each face
/// aᵀp ≤ b becomes aᵀc ≤ b − maxᵢ aᵀΔpᵢ − margin‖a‖.
pub fn footprint(region: &HeldRegion, offsets: &[Vec3], margin: f64) -> HeldRegion {
    let shift = |s: &Vec3| offsets.iter().map(|o| s.dot(o)).fold(f64::NEG_INFINITY, f64::max) + margin * s.norm();
    match region {
        HeldRegion::D3(p) => {
            HeldRegion::D3(HPolytope::new(p.a.clone(), p.a.iter().zip(&p.b).map(|(a, b)| b - shift(a)).collect()))
        }
        HeldRegion::D4(p) => HeldRegion::D4(HPolytope::new(
            p.a.clone(),
            p.a.iter().zip(&p.b).map(|(a, b)| b - shift(&Vec3::new(a.x, a.y, a.z))).collect(),
        )),
    }
}

impl HeldRegion {
    /// The region as a planner takes it, for a plan starting `t_offset` s after the region's
    /// time 0.
    pub fn for_plan(&self, t_offset: f64) -> RegionRef<'_> {
        match self {
            HeldRegion::D3(p) => RegionRef::Space(p),
            HeldRegion::D4(p) => RegionRef::PositionTime { region: p, t_offset },
        }
    }

    /// The region as the verdict takes it, its time 0 at `t0` (s, absolute).
    pub fn view(&self, t0: f64) -> cycle::RegionView<'_> {
        match self {
            HeldRegion::D3(p) => cycle::RegionView::Space(p),
            HeldRegion::D4(p) => cycle::RegionView::PositionTime { region: p, t0 },
        }
    }

    /// The smallest axis-aligned box (lo, hi, m) holding the region's positions (at any time
    /// of a 4-D region), by six LPs; `None` if it is empty or unbounded.
    pub fn spatial_bounds(&self) -> Option<(Vec3, Vec3)> {
        fn extent<const D: usize>(p: &HPolytope<D>) -> Option<(Vec3, Vec3)> {
            let rows: Vec<Vec<f64>> = p.a.iter().map(|a| a.iter().copied().collect()).collect();
            let mut ws = crate::geometry::lp::LpWorkspace::default();
            let (mut lo, mut hi) = (Vec3::zeros(), Vec3::zeros());
            for k in 0..3 {
                for sign in [1.0, -1.0] {
                    let mut c = vec![0.0; D];
                    c[k] = sign;
                    let crate::geometry::lp::LpStatus::Optimal { value, .. } =
                        crate::geometry::lp::maximize_with(&c, rows.iter().map(|r| r.as_slice()), &p.b, &mut ws)
                    else {
                        return None;
                    };
                    if sign > 0.0 {
                        hi[k] = value;
                    } else {
                        lo[k] = -value;
                    }
                }
            }
            Some((lo, hi))
        }
        match self {
            HeldRegion::D3(p) => extent(p),
            HeldRegion::D4(p) => extent(p),
        }
    }

    /// Whether the point p (m) at the region's time 0 is inside.
    pub fn contains(&self, p: &Vec3, tol: f64) -> bool {
        match self {
            HeldRegion::D3(r) => r.contains(p, tol),
            HeldRegion::D4(r) => r.contains(&nalgebra::Vector4::new(p.x, p.y, p.z, 0.0), tol),
        }
    }
}

impl HeldRegion {
    /// A region for the vehicle's centre from a grown (or exchanged) one, faces pulled in by
    /// `r` (m).
    fn shrunk(region: &LocalRegion, r: f64) -> Self {
        match region {
            LocalRegion::D3(x) => HeldRegion::D3(x.polytope.shrunk_by(r)),
            LocalRegion::D4(x) => HeldRegion::D4(x.polytope.shrunk_by(r)),
        }
    }
}

/// Algorithm 1 in the space of the scenario.
#[derive(Debug, Clone, PartialEq)]
enum Exchange {
    D3(CommonRegion<3>),
    D4(CommonRegion<4>),
}

/// Dispatches one call to the 3-D or 4-D exchange.
macro_rules! each {
    ($x:expr, $c:ident => $e:expr) => {
        match $x {
            Exchange::D3($c) => $e,
            Exchange::D4($c) => $e,
        }
    };
}

impl Exchange {
    fn epoch(&self) -> u64 {
        each!(self, c => c.epoch())
    }
    fn rounds_done(&self) -> u32 {
        each!(self, c => c.rounds_done())
    }
}

/// A running exchange with the epoch's start time (s) and seed (m).
#[derive(Debug, Clone, PartialEq)]
struct Running {
    exchange: Exchange,
    t0: f64,
    seed: Vec3,
    /// Control steps since the running round was sent.
    waited: u32,
}

/// Where an epoch's own region is seeded (all m).
#[derive(Debug, Clone, PartialEq)]
pub struct Seeds {
    /// The first seed: the leader (consensus flight) or the agent itself (switching).
    pub seed: Vec3,
    /// A second seed ahead, if kept.
    pub ahead: Option<Vec3>,
    /// The formation's slots, further seeds (a line half out of a corridor, say).
    pub slots: Vec<Vec3>,
    /// Rounds of Algorithm 1 (0: no exchange, the own region is the one planned in).
    pub rounds: u32,
}

/// The agent's region exchange: idle or running, and the latest finished common region.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RegionExchange {
    running: Option<Running>,
    common: Option<CommonSnapshot>,
}

impl RegionExchange {
    /// The latest finished common region.
    pub fn common(&self) -> Option<&CommonSnapshot> {
        self.common.as_ref()
    }

    /// The finished common region of `epoch`, if that is the latest.
    pub fn of_epoch(&self, epoch: u64) -> Option<&CommonSnapshot> {
        self.common.as_ref().filter(|c| c.epoch == epoch)
    }

    /// Takes a neighbour's batch of faces for the running round.
    pub fn receive(&mut self, from: AgentId, b: &PlaneBatch) -> Result<(), DropReason> {
        let res = match &mut self.running {
            Some(r) => each!(&mut r.exchange, c => c.receive(from, b)),
            None => Err(BatchRejected::WrongEpoch { got: b.epoch, expected: u64::MAX }),
        };
        res.map_err(|e| match e {
            BatchRejected::WrongEpoch { got, .. } => DropReason::WrongEpoch { epoch: got },
            BatchRejected::Malformed => DropReason::MalformedPlanes,
        })
    }

    /// One control step of a running exchange: the round sent `rp.round_steps` steps ago
    /// closes (the neighbours' batches of that round are in the inboxes up to this step's: one
    /// step, plus the link delay bound); then the exchange finishes or sends the next round.
    pub fn round_tick(&mut self, id: AgentId, rp: &AgentRegionParams, deliveries: usize, out: &mut AgentOutput) {
        let Some(r) = &mut self.running else { return };
        r.waited += 1;
        if r.waited < rp.round_steps.max(1) {
            return;
        }
        r.waited = 0;
        let stats: Option<RoundStats> = each!(&mut r.exchange, c => c.end_round());
        if let Some(stats) = stats {
            out.events.push(AgentEvent::round(r.exchange.epoch(), &stats, deliveries));
        }
        self.advance(id, rp, out);
    }

    /// After a round closed or an exchange started: finish once every round is done (at once
    /// for 0 rounds), else send the next round.
    fn advance(&mut self, id: AgentId, rp: &AgentRegionParams, out: &mut AgentOutput) {
        match &self.running {
            Some(r) if each!(&r.exchange, c => c.is_complete()) => self.finish(rp, out),
            Some(_) => self.send(id, out),
            None => {}
        }
    }

    /// Starts epoch `epoch` at `t` (s): grows the own region from `view` (with `extra`
    /// obstacles: the down neighbours' stop boxes) at `seeds`, and starts Algorithm 1 with it
    /// (an exchange still running is abandoned).
    #[allow(clippy::too_many_arguments)]
    pub fn start(
        &mut self,
        epoch: u64,
        t: f64,
        id: AgentId,
        rp: &AgentRegionParams,
        view: &SensorView,
        seeds: &Seeds,
        extra: Vec<SeenObstacle>,
        out: &mut AgentOutput,
    ) {
        if let Some(r) = self.running.take() {
            let x = &r.exchange;
            out.events.push(AgentEvent::RegionIncomplete { epoch: x.epoch(), rounds_done: x.rounds_done() });
        }
        let seen = view.obstacles.len() + view.points.len();
        let with_extra;
        let view = if extra.is_empty() {
            view
        } else {
            with_extra = {
                let mut v = view.clone();
                v.obstacles.extend(extra);
                v
            };
            &with_extra
        };
        let own = match grow(&rp.spec, view, &seeds.seed, seeds.ahead.as_ref(), &seeds.slots) {
            Ok((region, seed_ahead)) => {
                let (faces, volume, iterations) = match &region {
                    LocalRegion::D3(r) => (r.polytope.faces(), r.ellipsoid.volume(), r.iterations),
                    LocalRegion::D4(r) => (r.polytope.faces(), r.ellipsoid.volume(), r.iterations),
                };
                out.events.push(AgentEvent::RegionGrown { epoch, faces, volume, iterations, seed_ahead, seen });
                region
            }
            Err(e) => {
                // Nothing is known to be free: the agent takes part with an empty region, so
                // the obstacles only it sees cannot be missing from the team's region (the
                // common region of this epoch is then empty, which the planners see).
                out.events.push(AgentEvent::RegionFailed { epoch, reason: e.to_string() });
                empty_region(rp, view, &seeds.seed)
            }
        };
        let exchange = match own {
            LocalRegion::D3(r) => Exchange::D3(CommonRegion::new(epoch, id, &r.polytope, seeds.rounds)),
            LocalRegion::D4(r) => Exchange::D4(CommonRegion::new(epoch, id, &r.polytope, seeds.rounds)),
        };
        self.running = Some(Running { exchange, t0: t, seed: seeds.seed, waited: 0 });
        self.advance(id, rp, out);
    }

    /// Grows the agent's own region around `p` (m, towards `goal`) from the view at `t` (s) and
    /// holds it as the region of `epoch` at once (a switch that starts at a commit plans in
    /// it without waiting for the next epoch).
    #[allow(clippy::too_many_arguments)]
    pub fn hold_own(
        &mut self,
        epoch: u64,
        t: f64,
        id: AgentId,
        rp: &AgentRegionParams,
        view: &SensorView,
        p: &Vec3,
        goal: &Vec3,
        out: &mut AgentOutput,
    ) {
        let rr = (rp.vehicle_radius - rp.spec.inflate).max(0.0);
        match grow(&rp.spec, view, p, Some(goal), &[]) {
            Ok((region, _)) => {
                let region = HeldRegion::shrunk(&region, rr);
                self.common =
                    Some(CommonSnapshot { epoch, t0: t, seed: *p, region, rounds: 0, coverage: AgentSet::only(id) });
            }
            Err(e) => out.events.push(AgentEvent::RegionFailed { epoch, reason: e.to_string() }),
        }
    }

    fn send(&mut self, id: AgentId, out: &mut AgentOutput) {
        let Some(r) = &mut self.running else { return };
        if let Some(batch) = each!(&mut r.exchange, c => c.outgoing()) {
            let msg = Message::new(id, Payload::Planes(batch));
            let n = msg.wire_len();
            each!(&mut r.exchange, c => c.record_bytes(n));
            out.outbox.push(msg);
        }
    }

    fn finish(&mut self, rp: &AgentRegionParams, out: &mut AgentOutput) {
        let Some(Running { exchange: x, t0, seed, .. }) = self.running.take() else { return };
        let epoch = x.epoch();
        // Regions grown with inflated obstacles are already for the centre.
        let r = (rp.vehicle_radius - rp.spec.inflate).max(0.0);
        let (region, faces, seed_inside) = match &x {
            Exchange::D3(c) => {
                let p = c.held().shrunk_by(r);
                let inside = p.contains(&seed, 0.0);
                (HeldRegion::D3(p), c.held().faces(), inside)
            }
            Exchange::D4(c) => {
                let p = c.held().shrunk_by(r);
                let inside = p.contains(&nalgebra::Vector4::new(seed.x, seed.y, seed.z, 0.0), 0.0);
                (HeldRegion::D4(p), c.held().faces(), inside)
            }
        };
        let rounds = x.rounds_done();
        out.events.push(AgentEvent::RegionCommon { epoch, faces, rounds, seed_inside });
        let coverage = each!(&x, c => c.coverage().clone());
        self.common = Some(CommonSnapshot { epoch, t0, seed, region, rounds, coverage });
    }
}

/// A region with no point (beyond the domain's upper x face), seeded at `seed` (m): what an
/// agent takes part with when it could not grow its own.
fn empty_region(rp: &AgentRegionParams, view: &SensorView, seed: &Vec3) -> LocalRegion {
    let mut empty = rp.spec.domain_3d(&view.origin);
    empty.push(-Vec3::x(), -(rp.spec.bounds_max.x + 1.0));
    match rp.spec.space {
        RegionSpace::Space => {
            LocalRegion::D3(Region { polytope: empty, ellipsoid: Ellipsoid::ball(*seed, 0.0), iterations: 0 })
        }
        RegionSpace::PositionTime { .. } => {
            let p4 = HPolytope::<4>::new(
                empty.a.iter().map(|a| nalgebra::Vector4::new(a.x, a.y, a.z, 0.0)).collect(),
                empty.b.clone(),
            );
            let d = nalgebra::Vector4::new(seed.x, seed.y, seed.z, 0.0);
            LocalRegion::D4(Region { polytope: p4, ellipsoid: Ellipsoid::ball(d, 0.0), iterations: 0 })
        }
    }
}
