//! Property tests for the safety claims that the missions exercise only indirectly:
//!
//! - the corridor plane between two agents is the same plane, bit for bit, whichever agent
//!   computes it (linear safe corridors are safe only then), and each agent's previous plan is
//!   on its own side;
//! - the agreement flood converges on any connected graph within its diameter, to the cheapest
//!   candidate (ties: lower id) with its verdict, the union of who was heard and the AND of the
//!   ready and complete flags — at every agent;
//! - Algorithm 1's common region does not depend on the order in which a round's batches arrive.

use proptest::prelude::*;
use skein_core::cycle::Agreement;
use skein_core::dynamics::{State, Vec3};
use skein_core::geometry::HPolytope;
use skein_core::graph::{AgentId, AgentSet};
use skein_core::message::{Candidate, Proposal, Verdict};
use skein_core::planner::switching::{corridor_plane, hull_points};
use skein_core::region::common::CommonRegion;
use skein_core::trajectory::Trajectory;

fn vec3() -> impl Strategy<Value = Vec3> {
    (-3.0..3.0f64, -3.0..3.0f64, -1.0..1.0f64).prop_map(|(x, y, z)| Vec3::new(x, y, z))
}

/// A plan of up to 6 pieces of 0.1–0.5 s from a random state.
fn plan() -> impl Strategy<Value = Trajectory> {
    (vec3(), vec3(), proptest::collection::vec((0.1..0.5f64, vec3()), 1..6)).prop_map(|(p, v, pieces)| {
        let start = State { p, v: v * 0.3, a: Vec3::zeros() };
        Trajectory::from_jerks(0.0, start, &pieces)
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]

    #[test]
    fn the_corridor_plane_is_the_same_on_both_sides(a in plan(), b in plan(), ids in (1u32..50, 1u32..50), ta in 0.0..0.5f64) {
        prop_assume!(ids.0 != ids.1);
        let (i, j) = (AgentId(ids.0), AgentId(ids.1));
        let tb = ta + 0.5;
        let (n1, c1, s1) = corridor_plane(i, &a, j, &b, ta, tb);
        let (n2, c2, s2) = corridor_plane(j, &b, i, &a, ta, tb);
        // Bit for bit: the negation is exact in floating point.
        prop_assert_eq!(n2, -n1);
        prop_assert_eq!(c2.to_bits(), (-c1).to_bits());
        prop_assert_eq!(s1.to_bits(), s2.to_bits());
        if s1 > 1e-9 {
            // Each previous plan (its hull over [ta, tb]) is on its own side of the plane.
            let tol = 1e-9 * (1.0 + c1.abs());
            prop_assert!(hull_points(&a, ta, tb).iter().all(|p| n1.dot(p) >= c1 - tol));
            prop_assert!(hull_points(&b, ta, tb).iter().all(|p| n1.dot(p) <= c1 + tol));
        }
    }
}

/// A connected graph on `n` agents: a random tree plus random extra edges.
fn graph() -> impl Strategy<Value = Vec<Vec<usize>>> {
    (2usize..10).prop_flat_map(|n| {
        let parents: Vec<_> = (1..n).map(|k| 0..k).collect();
        let extra = proptest::collection::vec((0..n, 0..n), 0..n);
        (Just(n), parents, extra).prop_map(|(n, parents, extra)| {
            let mut adj = vec![Vec::new(); n];
            let mut add = |a: usize, b: usize| {
                if a != b && !adj[a].contains(&b) {
                    adj[a].push(b);
                    adj[b].push(a);
                }
            };
            for (k, p) in parents.into_iter().enumerate() {
                add(k + 1, p);
            }
            for (a, b) in extra {
                add(a, b);
            }
            adj
        })
    })
}

fn proposal(id: usize, cost: u8, ready: bool, complete: bool, along: u32) -> Proposal {
    Proposal {
        candidate: Candidate {
            epoch: 9,
            next: 10,
            pace: 1,
            // Few distinct costs, so that ties (broken by the lower id) are common.
            cost: f64::from(cost % 4),
            origin: AgentId::from_index(id),
            t0: 1.0,
            start: State::at_rest(Vec3::zeros()),
            step: 0.1,
            jerks: vec![Vec3::new(f64::from(cost), 0.0, 0.0)],
        },
        verdict: Verdict { along, at: vec![None, None] },
        ready,
        heard: AgentSet::only(AgentId::from_index(id)),
        complete,
        members: AgentSet::only(AgentId::from_index(id)),
        route: Vec::new(),
        stage: None,
        passages: Vec::new(),
        jams: Vec::new(),
        switch: None,
        planned: AgentSet::default(),
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]

    #[test]
    fn the_agreement_converges_on_any_connected_graph(
        adj in graph(),
        seeds in proptest::collection::vec((any::<u8>(), any::<bool>(), any::<bool>(), 0u32..4), 10),
    ) {
        let n = adj.len();
        let mine: Vec<Proposal> =
            (0..n).map(|i| proposal(i, seeds[i].0, seeds[i].1, seeds[i].2, seeds[i].3)).collect();
        let mut agents: Vec<Agreement> = mine.iter().cloned().map(Agreement::new).collect();
        // Synchronous rounds; n − 1 is at least the diameter.
        for _ in 0..n {
            let sent: Vec<Option<Proposal>> = agents.iter_mut().map(|a| a.outgoing()).collect();
            for (i, p) in sent.iter().enumerate() {
                if let Some(p) = p {
                    for &j in &adj[i] {
                        prop_assert!(agents[j].receive(p, 2));
                    }
                }
            }
        }
        // A plan from a complete common region first, then the cheaper, then the lower id.
        let best = mine
            .iter()
            .min_by(|a, b| {
                (!a.complete)
                    .cmp(&!b.complete)
                    .then(a.candidate.cost.total_cmp(&b.candidate.cost))
                    .then(a.candidate.origin.cmp(&b.candidate.origin))
            })
            .unwrap();
        let everyone: Vec<u32> = (0..n).map(|i| AgentId::from_index(i).0).collect();
        for a in &mut agents {
            let p = a.proposal();
            prop_assert_eq!(&p.candidate, &best.candidate);
            prop_assert_eq!(&p.verdict, &best.verdict, "the verdict travels with its plan");
            prop_assert_eq!(p.ready, mine.iter().all(|m| m.ready));
            prop_assert_eq!(p.complete, best.complete, "complete: the agreed plan's author held the true region");
            prop_assert_eq!(p.complete, mine.iter().any(|m| m.complete));
            prop_assert_eq!(p.heard.members().map(|m| m.0).collect::<Vec<_>>(), everyone.clone());
            prop_assert!(a.outgoing().is_none(), "settled: nothing left to send");
        }
    }
}

/// Whether two polytopes are the same set: each one's vertices are inside the other.
fn same_set(p: &HPolytope<3>, q: &HPolytope<3>) -> bool {
    let inside = |x: &HPolytope<3>, y: &HPolytope<3>| x.vertices().iter().all(|v| y.contains(v, 1e-7));
    inside(p, q) && inside(q, p)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 120, ..ProptestConfig::default() })]

    #[test]
    fn the_common_region_does_not_depend_on_message_order(
        adj in graph(),
        boxes in proptest::collection::vec((vec3(), 0.5..3.0f64, 0.5..3.0f64, 0.5..2.0f64), 10),
        order_seed in any::<u64>(),
    ) {
        let n = adj.len();
        // Boxes that all hold the origin, so the intersection is a solid box.
        let own: Vec<HPolytope<3>> = boxes[..n]
            .iter()
            .map(|(c, dx, dy, dz)| {
                let c = c * 0.1;
                HPolytope::from_box(&(c - Vec3::new(*dx, *dy, *dz)), &(c + Vec3::new(*dx, *dy, *dz)))
            })
            .collect();
        let rounds = n as u32;
        let run = |shuffle: bool| {
            let mut agents: Vec<CommonRegion<3>> =
                (0..n).map(|i| CommonRegion::new(0, AgentId::from_index(i), &own[i], rounds)).collect();
            let mut state = order_seed | 1;
            for _ in 0..rounds {
                let sent: Vec<_> = agents.iter_mut().map(|a| a.outgoing()).collect();
                for j in 0..n {
                    let mut from: Vec<usize> = adj[j].clone();
                    if shuffle {
                        // A xorshift permutation of the arrival order.
                        for k in (1..from.len()).rev() {
                            state ^= state << 13;
                            state ^= state >> 7;
                            state ^= state << 17;
                            from.swap(k, (state % (k as u64 + 1)) as usize);
                        }
                    }
                    for i in from {
                        if let Some(b) = &sent[i] {
                            agents[j].receive(AgentId::from_index(i), b).unwrap();
                        }
                    }
                }
                for a in &mut agents {
                    a.end_round();
                }
            }
            agents
        };
        let (ordered, shuffled) = (run(false), run(true));
        let truth = own.iter().skip(1).fold(own[0].clone(), |acc, p| acc.intersect(p));
        for (a, b) in ordered.iter().zip(&shuffled) {
            prop_assert!(same_set(a.held(), b.held()), "order changed the region");
            prop_assert_eq!(a.coverage(), b.coverage());
            prop_assert!(same_set(a.held(), &truth), "n − 1 rounds give the whole team's intersection");
        }
    }
}
