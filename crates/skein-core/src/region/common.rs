//! The common obstacle-free convex region, distributively (Sect. 4.1, Algorithm 1).
//!
//! Every agent starts an epoch with its own region C_i and holds H_i ← C_i. In each round it
//! sends its neighbours the faces of H_i, and intersects H_i with every face it receives
//! (exact duplicates of held faces are dropped); redundant faces are removed after each round.
//! After r rounds H_i = ∩ { C_j : j within r hops of i } — the paper's line 5 says "convhull",
//! but what the algorithm computes is this intersection. With r = the graph's diameter every
//! agent holds the same common region C = ∩_j C_j.
//!
//! Sending all of H_i every round (not only the faces new since the last round) costs a few
//! hundred bytes per round and makes every batch stand alone: a receiver of any one batch
//! holds a region inside the sender's H_i at that round, whatever batches were lost before.
//!
//! **Coverage.** With lost or late batches H_i is larger than C (never smaller: every face is a
//! face of some C_j). Each batch says which agents' regions its sender's H_i is inside; since
//! the batch carries all of that H_i, its receiver is then inside them too.
//! [`CommonRegion::coverage`] is the union of what is known this way, so an agent knows when
//! its region is the true common region of a set of agents.
//!
//! The exchange is a pure state machine: [`CommonRegion::outgoing`] gives the batch to send,
//! [`CommonRegion::receive`] takes a neighbour's batch, [`CommonRegion::end_round`] closes a
//! round. The agent carries the batches as ordinary [`crate::message::Message`]s.

use serde::{Deserialize, Serialize};

use crate::geometry::{HPolytope, Point};
use crate::graph::{AgentId, AgentSet};
use crate::message::{Halfspace, PlaneBatch};

/// Why a received batch was not used.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, thiserror::Error)]
#[serde(rename_all = "snake_case")]
pub enum BatchRejected {
    /// It belongs to another epoch (late or early).
    #[error("batch of epoch {got}, expected {expected}")]
    WrongEpoch {
        /// Epoch of the batch.
        got: u64,
        /// Current epoch.
        expected: u64,
    },
    /// A face has the wrong dimension or a non-finite entry.
    #[error("malformed face")]
    Malformed,
}

/// What one round cost and brought.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RoundStats {
    /// 1-based round.
    pub round: u32,
    /// Faces sent (all held faces).
    pub planes_sent: usize,
    /// Encoded size of the sent message, bytes (filled by the agent, which owns the envelope).
    pub bytes_sent: usize,
    /// Batches received in this round.
    pub batches_received: usize,
    /// Faces received in this round that were not held already.
    pub planes_received: usize,
    /// Faces held after the round's redundancy removal.
    pub faces_held: usize,
}

/// One agent's side of Algorithm 1 for one epoch.
///
/// ```
/// use skein_core::geometry::HPolytope;
/// use skein_core::region::common::CommonRegion;
/// use skein_core::{AgentId, Vec3};
///
/// // Two neighbours whose own regions overlap on x ∈ [1, 2]: one round gives both the
/// // intersection, and each knows it covers the other.
/// let a = HPolytope::<3>::from_box(&Vec3::zeros(), &Vec3::new(2.0, 1.0, 1.0));
/// let b = HPolytope::<3>::from_box(&Vec3::new(1.0, 0.0, 0.0), &Vec3::new(3.0, 1.0, 1.0));
/// let mut one = CommonRegion::new(0, AgentId(1), &a, 1);
/// let mut two = CommonRegion::new(0, AgentId(2), &b, 1);
/// let (to_two, to_one) = (one.outgoing().unwrap(), two.outgoing().unwrap());
/// two.receive(AgentId(1), &to_two).unwrap();
/// one.receive(AgentId(2), &to_one).unwrap();
/// one.end_round();
/// two.end_round();
/// assert!(one.is_complete() && two.is_complete());
/// for c in [&one, &two] {
///     assert!(c.held().contains(&Vec3::new(1.5, 0.5, 0.5), 0.0));
///     assert!(!c.held().contains(&Vec3::new(0.5, 0.5, 0.5), 1e-9));
///     assert!(c.coverage().contains(AgentId(1)) && c.coverage().contains(AgentId(2)));
/// }
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct CommonRegion<const D: usize> {
    epoch: u64,
    rounds: u32,
    sent_rounds: u32,
    closed_rounds: u32,
    held: HPolytope<D>,
    stats: Vec<RoundStats>,
    pending: RoundStats,
    covers: AgentSet,
}

impl<const D: usize> CommonRegion<D> {
    /// Starts epoch `epoch` for agent `me` with its own region `own`, for `rounds` rounds.
    pub fn new(epoch: u64, me: AgentId, own: &HPolytope<D>, rounds: u32) -> Self {
        let held = own.without_redundant();
        Self {
            epoch,
            rounds,
            sent_rounds: 0,
            closed_rounds: 0,
            held,
            stats: Vec::new(),
            pending: RoundStats {
                round: 1,
                planes_sent: 0,
                bytes_sent: 0,
                batches_received: 0,
                planes_received: 0,
                faces_held: 0,
            },
            covers: AgentSet::only(me),
        }
    }

    /// The agents whose own regions the held region is known to be inside.
    pub fn coverage(&self) -> &AgentSet {
        &self.covers
    }

    /// The epoch.
    pub fn epoch(&self) -> u64 {
        self.epoch
    }

    /// The region held now (the intersection over the hops completed so far).
    pub fn held(&self) -> &HPolytope<D> {
        &self.held
    }

    /// Rounds completed.
    pub fn rounds_done(&self) -> u32 {
        self.closed_rounds
    }

    /// Whether all rounds are done.
    pub fn is_complete(&self) -> bool {
        self.closed_rounds >= self.rounds
    }

    /// Per-round statistics of the rounds completed.
    pub fn stats(&self) -> &[RoundStats] {
        &self.stats
    }

    /// The batch to send for the next round: every held face. None once every round has been
    /// sent.
    pub fn outgoing(&mut self) -> Option<PlaneBatch> {
        if self.sent_rounds >= self.rounds || self.sent_rounds > self.closed_rounds {
            return None;
        }
        let planes: Vec<Halfspace> = self
            .held
            .a
            .iter()
            .zip(&self.held.b)
            .map(|(a, b)| Halfspace { a: a.iter().copied().collect(), b: *b })
            .collect();
        self.sent_rounds += 1;
        self.pending.round = self.sent_rounds;
        self.pending.planes_sent = planes.len();
        Some(PlaneBatch { epoch: self.epoch, round: self.sent_rounds, planes, covers: self.covers.clone() })
    }

    /// Records the encoded size of the batch just sent (bytes).
    pub fn record_bytes(&mut self, bytes: usize) {
        self.pending.bytes_sent = bytes;
    }

    /// Intersects the batch of neighbour `from` into the held region (any round of this epoch).
    pub fn receive(&mut self, from: AgentId, batch: &PlaneBatch) -> Result<(), BatchRejected> {
        if batch.epoch != self.epoch {
            return Err(BatchRejected::WrongEpoch { got: batch.epoch, expected: self.epoch });
        }
        if batch.planes.iter().any(|h| h.a.len() != D || !h.b.is_finite() || h.a.iter().any(|v| !v.is_finite())) {
            return Err(BatchRejected::Malformed);
        }
        let mut new = 0;
        for h in &batch.planes {
            let a = Point::<D>::from_iterator(h.a.iter().copied());
            if !self.held.a.iter().zip(&self.held.b).any(|(ha, hb)| *ha == a && *hb == h.b) {
                self.held.push(a, h.b);
                new += 1;
            }
        }
        self.pending.batches_received += 1;
        self.pending.planes_received += new;
        let _ = from;
        self.covers.union_with(&batch.covers);
        Ok(())
    }

    /// Closes the current round: removes redundant faces and records the round's statistics.
    pub fn end_round(&mut self) -> Option<RoundStats> {
        if self.closed_rounds >= self.sent_rounds {
            return None;
        }
        if self.pending.planes_received > 0 {
            self.held = self.held.without_redundant();
        }
        self.closed_rounds += 1;
        self.pending.faces_held = self.held.faces();
        let s = self.pending;
        self.stats.push(s);
        self.pending = RoundStats {
            round: self.closed_rounds + 1,
            planes_sent: 0,
            bytes_sent: 0,
            batches_received: 0,
            planes_received: 0,
            faces_held: 0,
        };
        Some(s)
    }
}

/// Runs Algorithm 1 synchronously over `neighbours` (adjacency lists, indices into `regions`)
/// for `rounds` rounds and returns every agent's final region and per-round statistics (bytes
/// as postcard-encoded [`crate::message::Message`]s). This is the reference the agents' message
/// exchange is tested against, and what the benchmark measures.
pub fn run_synchronous<const D: usize>(
    regions: &[HPolytope<D>],
    neighbours: &[Vec<usize>],
    rounds: u32,
) -> Vec<CommonRegion<D>> {
    use crate::graph::AgentId;
    use crate::message::{Message, Payload};
    let mut agents: Vec<CommonRegion<D>> =
        regions.iter().enumerate().map(|(i, r)| CommonRegion::new(0, AgentId::from_index(i), r, rounds)).collect();
    for _ in 0..rounds {
        let batches: Vec<Option<PlaneBatch>> = agents.iter_mut().map(|a| a.outgoing()).collect();
        for (i, b) in batches.iter().enumerate() {
            if let Some(b) = b {
                let msg = Message::new(AgentId::from_index(i), Payload::Planes(b.clone()));
                agents[i].record_bytes(msg.wire_len());
            }
        }
        for (i, nb) in neighbours.iter().enumerate() {
            for &j in nb {
                if let Some(b) = &batches[j] {
                    agents[i].receive(AgentId::from_index(j), b).expect("same epoch, well-formed");
                }
            }
        }
        for a in &mut agents {
            a.end_round();
        }
    }
    agents
}

/// Whether every face of `q` is implied by `p` within `tol` (so p ⊆ q up to tol), by LP.
pub fn is_subset<const D: usize>(p: &HPolytope<D>, q: &HPolytope<D>, tol: f64) -> bool {
    use crate::geometry::lp;
    let rows: Vec<Vec<f64>> = p.a.iter().map(|a| a.iter().copied().collect()).collect();
    q.a.iter().zip(&q.b).all(|(a, b)| {
        let c: Vec<f64> = a.iter().copied().collect();
        match lp::maximize(&c, &rows, &p.b) {
            lp::LpStatus::Optimal { value, .. } => value <= b + tol * (1.0 + a.norm()),
            lp::LpStatus::Infeasible => true,
            lp::LpStatus::Unbounded => false,
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::graph::CommGraph;
    use nalgebra::Vector3;

    fn rnd(s: &mut u64) -> f64 {
        *s ^= *s << 13;
        *s ^= *s >> 7;
        *s ^= *s << 17;
        (*s >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Random regions around a common seed (the origin), random connected graphs: after
    /// diameter rounds every agent holds exactly the centralised intersection, and after fewer
    /// rounds the intersection over its r-hop neighbourhood.
    #[test]
    fn algorithm_1_equals_the_centralised_intersection_after_diameter_rounds() {
        let mut s = 0x1234_5678_9abc_def1u64;
        for case in 0..60 {
            let n = 2 + case % 9;
            // A random spanning tree plus random extra edges: connected.
            let mut edges = Vec::new();
            for i in 1..n {
                let j = (rnd(&mut s) * i as f64) as usize;
                edges.push((i, j));
            }
            for _ in 0..n / 2 {
                let (i, j) = ((rnd(&mut s) * n as f64) as usize, (rnd(&mut s) * n as f64) as usize);
                if i != j && !edges.contains(&(i, j)) && !edges.contains(&(j, i)) {
                    edges.push((i, j));
                }
            }
            let mut nb = vec![Vec::new(); n];
            for &(i, j) in &edges {
                nb[i].push(j);
                nb[j].push(i);
            }
            let regions: Vec<HPolytope<3>> = (0..n)
                .map(|_| {
                    let mut p = HPolytope::<3>::from_box(&Vector3::from_element(-3.0), &Vector3::from_element(3.0));
                    for _ in 0..6 {
                        let a = Vector3::new(rnd(&mut s) - 0.5, rnd(&mut s) - 0.5, rnd(&mut s) - 0.5);
                        p.push(a, 0.2 + rnd(&mut s) * a.norm() * 2.0);
                    }
                    p
                })
                .collect();
            let central = regions.iter().skip(1).fold(regions[0].clone(), |acc, r| acc.intersect(r));
            let graph = CommGraph::from_edges(
                n,
                &edges.iter().map(|&(i, j)| (i as u32 + 1, j as u32 + 1)).collect::<Vec<_>>(),
                &[1],
            )
            .unwrap();
            let d = graph.diameter().unwrap() as u32;
            let out = run_synchronous(&regions, &nb, d);
            for (i, a) in out.iter().enumerate() {
                assert!(a.is_complete());
                assert!(
                    is_subset(a.held(), &central, 1e-9) && is_subset(&central, a.held(), 1e-9),
                    "case {case} agent {i}"
                );
                assert_eq!(a.stats().len(), d as usize);
                assert!(a.stats().iter().all(|st| st.bytes_sent > 0));
                assert_eq!(a.coverage().len(), n, "case {case} agent {i}: full coverage after diameter rounds");
            }
            // One round: own ∩ direct neighbours.
            let one = run_synchronous(&regions, &nb, 1);
            for i in 0..n {
                let local = nb[i].iter().fold(regions[i].clone(), |acc, &j| acc.intersect(&regions[j]));
                assert!(is_subset(one[i].held(), &local, 1e-9) && is_subset(&local, one[i].held(), 1e-9));
                let want: Vec<AgentId> = {
                    let mut v: Vec<usize> = nb[i].iter().copied().chain([i]).collect();
                    v.sort_unstable();
                    v.into_iter().map(AgentId::from_index).collect()
                };
                assert_eq!(one[i].coverage().members().collect::<Vec<_>>(), want);
            }
        }
    }

    #[test]
    fn batches_of_other_epochs_and_malformed_faces_are_rejected() {
        let own = HPolytope::<3>::from_box(&Vector3::from_element(-1.0), &Vector3::from_element(1.0));
        let mut c = CommonRegion::new(5, AgentId(1), &own, 2);
        let b = c.outgoing().unwrap();
        assert_eq!(b.planes.len(), 6);
        assert!(c.outgoing().is_none(), "round 2 is sent only after round 1 closes");
        let mut late = b.clone();
        late.epoch = 4;
        assert_eq!(c.receive(AgentId(2), &late), Err(BatchRejected::WrongEpoch { got: 4, expected: 5 }));
        let mut bad = b.clone();
        bad.planes[0].a.pop();
        assert_eq!(c.receive(AgentId(2), &bad), Err(BatchRejected::Malformed));
        let mut nan = b.clone();
        nan.planes[1].b = f64::NAN;
        assert_eq!(c.receive(AgentId(2), &nan), Err(BatchRejected::Malformed));
        c.end_round();
        // Round 2 sends the whole held region again (each batch stands alone).
        assert_eq!(c.outgoing().unwrap().planes.len(), 6);
    }

    /// A path 1 – 2 – 3, two rounds. Agent 1 loses agent 2's round-2 batch (the one that
    /// carried agent 3's faces): its region is then larger than C and its coverage says so. A
    /// lost round-1 batch costs nothing: round 2 carries all of agent 2's region.
    #[test]
    fn a_lost_batch_shows_in_the_coverage_and_later_batches_stand_alone() {
        let boxed = |lo: f64, hi: f64| HPolytope::<3>::from_box(&Vector3::from_element(lo), &Vector3::from_element(hi));
        let all: Vec<AgentId> = (1..=3).map(AgentId).collect();
        let central = boxed(-0.5, 0.5);
        for lost_round in [0, 1] {
            let mut a: Vec<CommonRegion<3>> = [boxed(-1.0, 1.0), boxed(-0.5, 1.0), boxed(-1.0, 0.5)]
                .iter()
                .enumerate()
                .map(|(i, r)| CommonRegion::new(0, AgentId::from_index(i), r, 2))
                .collect();
            let nb = [vec![1usize], vec![0, 2], vec![1]];
            for round in 0..2 {
                let out: Vec<PlaneBatch> = a.iter_mut().map(|c| c.outgoing().unwrap()).collect();
                for (i, list) in nb.iter().enumerate() {
                    for &j in list {
                        if !(round == lost_round && i == 0 && j == 1) {
                            a[i].receive(AgentId::from_index(j), &out[j]).unwrap();
                        }
                    }
                }
                a.iter_mut().for_each(|c| {
                    c.end_round();
                });
            }
            assert_eq!(a[1].coverage().members().collect::<Vec<_>>(), all);
            assert_eq!(a[2].coverage().members().collect::<Vec<_>>(), all);
            let exact = is_subset(a[0].held(), &central, 1e-9) && is_subset(&central, a[0].held(), 1e-9);
            if lost_round == 1 {
                assert_eq!(a[0].coverage().members().collect::<Vec<_>>(), vec![AgentId(1), AgentId(2)]);
                assert!(!exact, "agent 3's faces never reached agent 1");
            } else {
                assert_eq!(a[0].coverage().members().collect::<Vec<_>>(), all);
                assert!(exact);
            }
        }
    }

    #[test]
    fn an_empty_common_region_floods_two_faces_not_every_face_it_was_cut_by() {
        // A chain of 8 agents whose regions do not all overlap: the intersection is empty after
        // a few rounds, and the batches then carry the canonical empty set only (the bug:
        // redundant-face removal kept every face of an empty set, 1,451 at 64 agents).
        let n: usize = 8;
        let regions: Vec<HPolytope<3>> = (0..n)
            .map(|i| {
                let x = i as f64 * 0.6;
                HPolytope::<3>::from_box(&Vector3::new(x, 0.0, 0.0), &Vector3::new(x + 1.0, 1.0, 1.0))
            })
            .collect();
        let mut a: Vec<CommonRegion<3>> =
            regions.iter().enumerate().map(|(i, r)| CommonRegion::new(0, AgentId::from_index(i), r, 7)).collect();
        let mut sent = Vec::new();
        for _ in 0..7 {
            let out: Vec<PlaneBatch> = a.iter_mut().map(|c| c.outgoing().unwrap()).collect();
            sent.push(out.iter().map(|b| b.planes.len()).max().unwrap());
            for (i, c) in a.iter_mut().enumerate() {
                for j in [i.wrapping_sub(1), i + 1] {
                    if j < n {
                        c.receive(AgentId::from_index(j), &out[j]).unwrap();
                    }
                }
            }
            a.iter_mut().for_each(|c| {
                c.end_round();
            });
        }
        for c in &a {
            assert_eq!(c.held(), &HPolytope::empty());
        }
        assert!(*sent.last().unwrap() <= 2, "faces sent per round: {sent:?}");
    }
}
