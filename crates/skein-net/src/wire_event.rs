//! Agent events on the wire: [`AgentEvent`] is internally tagged (`"kind"`) so that
//! events.jsonl reads flat, and postcard, which is not self-describing, cannot decode an
//! internally tagged enum. This module is serde's *remote* mirror of it with the default
//! (externally tagged) representation, which postcard encodes as a variant index followed by the
//! fields. The mirror is checked by the compiler against the real type: a variant or field added
//! to [`AgentEvent`] and not here does not compile.

use serde::{Deserialize, Serialize};
use skein_core::agent::{AgentEvent, DropReason};
use skein_core::cycle::Commit;
use skein_core::graph::AgentId;
use skein_core::Mode;

/// One agent event, encoded through the remote mirror (see the module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WireEvent(#[serde(with = "AgentEventDef")] pub AgentEvent);

#[derive(Serialize, Deserialize)]
#[serde(remote = "AgentEvent")]
#[allow(missing_docs)]
enum AgentEventDef {
    TargetReached {
        index: usize,
        distance: f64,
    },
    LeaderPlanFailed {
        index: usize,
        reason: String,
    },
    JerkGuard {
        requested: f64,
        applied: f64,
        linear_part: f64,
    },
    NeighbourMissing {
        neighbour: AgentId,
    },
    NeighbourStale {
        neighbour: AgentId,
        age: f64,
    },
    NeighbourRecovered {
        neighbour: AgentId,
    },
    LinkSlow {
        neighbour: AgentId,
        p95: f64,
        budget: f64,
    },
    LinkRecovered {
        neighbour: AgentId,
        p95: f64,
    },
    MessageDropped {
        from: AgentId,
        reason: DropReason,
    },
    RegionGrown {
        epoch: u64,
        faces: usize,
        volume: f64,
        iterations: usize,
        seed_ahead: bool,
        seen: usize,
    },
    RegionFailed {
        epoch: u64,
        reason: String,
    },
    RegionRound {
        epoch: u64,
        round: u32,
        planes_sent: usize,
        bytes_sent: usize,
        messages_sent: usize,
        batches_received: usize,
        planes_received: usize,
        faces_held: usize,
    },
    RegionCommon {
        epoch: u64,
        faces: usize,
        rounds: u32,
        seed_inside: bool,
    },
    RegionIncomplete {
        epoch: u64,
        rounds_done: u32,
    },
    CycleDecision {
        epoch: u64,
        mode: Mode,
        decision: Commit,
        formation: String,
        origin: AgentId,
        cost: f64,
        along: u32,
    },
    ViewIncomplete {
        epoch: u64,
        missing: Vec<u32>,
        regions_complete: bool,
    },
    AgentLost {
        member: u32,
        silent_for: f64,
    },
    AgentBack {
        member: u32,
    },
    Unheard {
        silent_for: f64,
    },
    SwitchJoined {
        started: f64,
        c: [f64; 3],
        goal_seek: bool,
    },
    Fallback {
        held: u32,
    },
    Rejoined {
        formation: String,
    },
    LeaderBraking {
        epoch: u64,
        reason: String,
    },
    EmergencyStop {
        alarm: f64,
        speed: f64,
    },
    BrakedForStop {
        other: AgentId,
        distance: f64,
        speed: f64,
    },
    SwitchStarted {
        from: String,
        to: String,
        c: [f64; 3],
        slot: usize,
    },
    GoalSeekingStarted {
        goal: [f64; 3],
    },
    GoalSeekingStaged {
        formation: String,
        c: [f64; 3],
        goal: [f64; 3],
    },
    GoalMoved {
        formation: String,
        from: [f64; 3],
        c: [f64; 3],
        goal: [f64; 3],
        shift: f64,
    },
    PassageWait {
        entry: [f64; 2],
        behind: u32,
    },
    RightOfWay {
        to: [f64; 3],
    },
    GiveWay {
        to: u32,
        point: [f64; 3],
    },
    OffSlotAtStart {
        distance: f64,
        slot: [f64; 3],
    },
    SwitchCompleted {
        formation: String,
        started: f64,
        distance: f64,
        speed: f64,
        accel: f64,
    },
    PathPlanFailed {
        epoch: u64,
        reason: String,
    },
    DeadlockDetour {
        distance: f64,
    },
    PathStale {
        other: AgentId,
    },
    PlanKept {
        epoch: u64,
        other: AgentId,
    },
    RouteNotFound {
        goal: [f64; 3],
        reason: String,
    },
    MapTrimmed {
        dropped: usize,
    },
    PlanPeriod {
        period: u64,
        age: f64,
    },
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every kind of event survives the wire bit for bit, and its JSON text (events.jsonl) is
    /// the same before and after.
    #[test]
    fn every_event_kind_round_trips_through_postcard() {
        let id = AgentId(3);
        let all = vec![
            AgentEvent::TargetReached { index: 2, distance: 0.1 + 0.2 },
            AgentEvent::LeaderPlanFailed { index: 0, reason: "infeasible".into() },
            AgentEvent::JerkGuard { requested: 3.5, applied: 2.0, linear_part: f64::MIN_POSITIVE },
            AgentEvent::NeighbourMissing { neighbour: id },
            AgentEvent::NeighbourStale { neighbour: id, age: 0.35 },
            AgentEvent::NeighbourRecovered { neighbour: id },
            AgentEvent::Unheard { silent_for: 1.5 },
            AgentEvent::SwitchJoined { started: 2.55, c: [1.0, 2.0, 1.0], goal_seek: true },
            AgentEvent::Fallback { held: 2 },
            AgentEvent::LinkSlow { neighbour: id, p95: 0.125, budget: 0.01 },
            AgentEvent::LinkRecovered { neighbour: id, p95: 0.005 },
            AgentEvent::MessageDropped { from: id, reason: DropReason::WrongVersion { version: 9 } },
            AgentEvent::MessageDropped { from: id, reason: DropReason::Undecodable },
            AgentEvent::RegionGrown { epoch: 4, faces: 30, volume: 1e-3, iterations: 3, seed_ahead: true, seen: 7 },
            AgentEvent::RegionFailed { epoch: 4, reason: "seed outside".into() },
            AgentEvent::RegionRound {
                epoch: 4,
                round: 1,
                planes_sent: 5,
                bytes_sent: 400,
                messages_sent: 2,
                batches_received: 2,
                planes_received: 9,
                faces_held: 12,
            },
            AgentEvent::RegionCommon { epoch: 4, faces: 12, rounds: 2, seed_inside: false },
            AgentEvent::RegionIncomplete { epoch: 4, rounds_done: 1 },
            AgentEvent::CycleDecision {
                epoch: 5,
                mode: Mode::Switching,
                decision: Commit::GoalSeek,
                formation: "line".into(),
                origin: AgentId(0),
                cost: f64::INFINITY,
                along: 0b101,
            },
            AgentEvent::ViewIncomplete { epoch: 5, missing: vec![2, 4], regions_complete: false },
            AgentEvent::AgentLost { member: 2, silent_for: 1.25 },
            AgentEvent::AgentBack { member: 2 },
            AgentEvent::Rejoined { formation: "square".into() },
            AgentEvent::LeaderBraking { epoch: 6, reason: "no plan".into() },
            AgentEvent::EmergencyStop { alarm: 7.05, speed: 0.4 },
            AgentEvent::BrakedForStop { other: AgentId(3), distance: 0.15, speed: 1.2 },
            AgentEvent::SwitchStarted { from: "a".into(), to: "b".into(), c: [1.0, -2.0, 0.5], slot: 3 },
            AgentEvent::GoalSeekingStarted { goal: [1.0, 2.0, 3.0] },
            AgentEvent::GoalSeekingStaged { formation: "a".into(), c: [1.0, 2.0, 3.0], goal: [1.5, 2.0, 3.0] },
            AgentEvent::GoalMoved {
                formation: "a".into(),
                from: [0.0, 2.0, 3.0],
                c: [1.0, 2.0, 3.0],
                goal: [1.5, 2.0, 3.0],
                shift: 0.4,
            },
            AgentEvent::PassageWait { entry: [4.0, 3.0], behind: 2 },
            AgentEvent::RightOfWay { to: [4.0, 3.0, 1.0] },
            AgentEvent::GiveWay { to: 2, point: [4.0, 3.5, 1.0] },
            AgentEvent::OffSlotAtStart { distance: 3.0, slot: [3.5, 2.5, 1.0] },
            AgentEvent::SwitchCompleted {
                formation: "b".into(),
                started: 2.55,
                distance: 0.01,
                speed: 0.0,
                accel: 0.0,
            },
            AgentEvent::PathPlanFailed { epoch: 7, reason: "x".into() },
            AgentEvent::DeadlockDetour { distance: 0.9 },
            AgentEvent::PathStale { other: id },
            AgentEvent::PlanKept { epoch: 8, other: id },
            AgentEvent::RouteNotFound { goal: [1.0, 2.0, 1.0], reason: "no way".into() },
            AgentEvent::MapTrimmed { dropped: 3 },
            AgentEvent::PlanPeriod { period: 4, age: 0.61 },
        ];
        for e in all {
            let bytes = postcard::to_allocvec(&WireEvent(e.clone())).unwrap();
            let back: WireEvent = postcard::from_bytes(&bytes).unwrap();
            assert_eq!(back.0, e);
            assert_eq!(serde_json::to_string(&back.0).unwrap(), serde_json::to_string(&e).unwrap());
        }
    }

    #[test]
    fn a_truncated_event_is_an_error_not_a_panic() {
        let e = AgentEvent::Rejoined { formation: "square".into() };
        let bytes = postcard::to_allocvec(&WireEvent(e)).unwrap();
        for cut in 0..bytes.len() {
            assert!(postcard::from_bytes::<WireEvent>(&bytes[..cut]).is_err());
        }
        assert!(postcard::from_bytes::<WireEvent>(&[200, 1, 2]).is_err(), "an unknown variant index");
    }
}
