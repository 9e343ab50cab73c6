//! What travels over Zenoh: key expressions and the three message kinds (docs/network.md).
//!
//! | key expression | publisher → subscriber | payload |
//! |---|---|---|
//! | `skein/<run>/agent/<i>/tick` | world → agent i | [`Tick`]: step k, time, measured state, sensor view |
//! | `skein/<run>/agent/<i>/cmd` | agent i → world | [`Command`]: jerk, events, telemetry |
//! | `skein/<run>/agent/<i>/out` | agent i → its neighbours | [`Bundle`]: the agent's messages of step k |
//! | `skein/<run>/alive/<i>` | liveliness token of agent i | (none) |
//! | `skein/<run>/ready/<i>` | liveliness token: agent i has heard its neighbours | (none) |
//!
//! Payloads are postcard (compact binary, serde), each starting with [`NET_VERSION`]; the
//! agents' own messages inside a bundle carry the core's [`skein_core::message::WIRE_VERSION`].
//! Only the bundles are agent-to-agent traffic (what a real swarm sends over its radio); ticks
//! and commands are the software-in-the-loop plant, which on real vehicles is the autopilot.

use serde::{Deserialize, Serialize};
use skein_core::agent::CommonSnapshot;
use skein_core::dynamics::{State, Vec3};
use skein_core::graph::AgentId;
use skein_core::message::Message;
use skein_core::region::sensing::SensorView;
use skein_core::trajectory::Segment;
use skein_core::Mode;

pub use crate::wire_event::WireEvent;

/// Version of the world/agent schema; a receiver drops payloads of another version.
pub const NET_VERSION: u16 = 8;

/// The key expressions of one run.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Keys {
    run: String,
}

impl Keys {
    /// Keys under `skein/<run>/`. `run` must be a single key chunk (no `/`, `*`, `$`, `?`, `#`).
    pub fn new(run: &str) -> Result<Self, String> {
        if run.is_empty() || run.contains(['/', '*', '$', '?', '#']) {
            return Err(format!("run name {run:?} must be a non-empty key chunk without / * $ ? #"));
        }
        Ok(Self { run: run.to_string() })
    }
    /// World → agent `id`: ticks.
    pub fn tick(&self, id: AgentId) -> String {
        format!("skein/{}/agent/{}/tick", self.run, id.0)
    }
    /// Agent `id` → world: commands.
    pub fn cmd(&self, id: AgentId) -> String {
        format!("skein/{}/agent/{}/cmd", self.run, id.0)
    }
    /// Every agent's commands.
    pub fn all_cmds(&self) -> String {
        format!("skein/{}/agent/*/cmd", self.run)
    }
    /// Agent `id` → neighbours: message bundles.
    pub fn out(&self, id: AgentId) -> String {
        format!("skein/{}/agent/{}/out", self.run, id.0)
    }
    /// Liveliness token of agent `id`.
    pub fn alive(&self, id: AgentId) -> String {
        format!("skein/{}/alive/{}", self.run, id.0)
    }
    /// Every agent's liveliness token.
    pub fn all_alive(&self) -> String {
        format!("skein/{}/alive/*", self.run)
    }
    /// Readiness token of agent `id` (it has heard all its neighbours' tokens).
    pub fn ready(&self, id: AgentId) -> String {
        format!("skein/{}/ready/{}", self.run, id.0)
    }
    /// Every agent's readiness token.
    pub fn all_ready(&self) -> String {
        format!("skein/{}/ready/*", self.run)
    }
    /// The agent id at the end of a `.../alive/<i>` or `.../ready/<i>` key, or in
    /// `.../agent/<i>/...`.
    pub fn id_in(key: &str) -> Option<AgentId> {
        let parts: Vec<&str> = key.split('/').collect();
        let chunk = match parts.as_slice() {
            [.., "agent", i, _] => i,
            [.., "alive" | "ready", i] => i,
            _ => return None,
        };
        chunk.parse::<u32>().ok().filter(|&i| i > 0).map(AgentId)
    }
}

/// World → agent: one control step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Tick {
    /// [`NET_VERSION`].
    pub version: u16,
    /// Control step k.
    pub k: u64,
    /// Simulated time t = k·h, s.
    pub t: f64,
    /// The vehicle's measured state.
    pub measured: State,
    /// The sensor's view, when the agent asked for it.
    pub view: Option<SensorView>,
    /// The run is over: the agent exits.
    pub end: bool,
}

/// Agent → neighbours: everything the agent sent in one step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Bundle {
    /// [`NET_VERSION`].
    pub version: u16,
    /// Sender.
    pub from: AgentId,
    /// The step it was sent in (−1: the start-up announcement).
    pub k: i64,
    /// Wall-clock send time, s since the Unix epoch (for latency statistics only; never used
    /// by the agents, whose time is the world's).
    pub sent_at: f64,
    /// The messages, in order.
    pub messages: Vec<Message>,
    /// The author's seal of every plan in the `Paths` messages, in order (empty when insecure;
    /// crate::plan_seals).
    pub seals: Vec<Vec<u8>>,
}

/// A change of the sender's copy of the virtual leader: pieces from `from` on are `tail`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LeaderChange {
    /// First changed piece.
    pub from: usize,
    /// The pieces from there on.
    pub tail: Vec<Segment>,
}

/// Agent → world: the command of one step and what the world records of the agent.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Command {
    /// [`NET_VERSION`].
    pub version: u16,
    /// Sender.
    pub from: AgentId,
    /// The step answered.
    pub k: u64,
    /// Jerk to hold until the next step, m/s³.
    pub jerk: Vec3,
    /// The step's agent events (postcard through [`WireEvent`]).
    pub events: Vec<WireEvent>,
    /// Mode after the step.
    pub mode: Mode,
    /// Slot offset after the step, m.
    pub offset: Vec3,
    /// Whether the agent wants its sensor view at the next step.
    pub needs_view_next: bool,
    /// Wall-clock seconds of the agent's step.
    pub compute: f64,
    /// Bytes of the agent's messages in this step (postcard).
    pub bytes_sent: u64,
    /// Of those, bytes of known-map news (`Map` messages).
    pub map_bytes: u64,
    /// Messages that arrived after the step's deadline so far (they are used one step late).
    pub late: u64,
    /// Payloads this agent's node dropped so far, by kind (`undecodable`, `unauthenticated`,
    /// `replayed`, `out_of_window`, `too_large`, `queue_full`, …), as it measured them.
    pub dropped: std::collections::BTreeMap<String, u64>,
    /// Messages the injected faults dropped at this receiver so far.
    pub lost: u64,
    /// Changes of the leader copy (agent 1 only).
    pub leader: Option<LeaderChange>,
    /// A new common region (agent 1 only), for the run's pictures.
    pub common: Option<CommonSnapshot>,
    /// Send-to-receive latencies (s, wall clock) of the neighbours' bundles used in this step
    /// that carried only state reports and proposals.
    pub latency_state: Vec<f64>,
    /// The same for bundles that carried hyperplanes (a round of Algorithm 1).
    pub latency_planes: Vec<f64>,
}

/// Encodes a payload.
pub fn encode<T: Serialize>(v: &T) -> Vec<u8> {
    postcard::to_allocvec(v).expect("protocol values always serialise")
}

/// Decodes a payload of the current version.
pub fn decode<'a, T: Deserialize<'a>>(bytes: &'a [u8]) -> Option<T> {
    // Every payload starts with its u16 version (postcard varint).
    let (v, _) = postcard::take_from_bytes::<u16>(bytes).ok()?;
    if v != NET_VERSION {
        return None;
    }
    postcard::from_bytes(bytes).ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_and_ids_round_trip() {
        let k = Keys::new("paper").unwrap();
        assert_eq!(k.tick(AgentId(3)), "skein/paper/agent/3/tick");
        assert_eq!(Keys::id_in(&k.out(AgentId(12))), Some(AgentId(12)));
        assert_eq!(Keys::id_in(&k.alive(AgentId(2))), Some(AgentId(2)));
        assert_eq!(Keys::id_in("skein/paper/agent/x/out"), None);
        assert_eq!(Keys::id_in("skein/paper/agent/0/out"), None);
        assert!(Keys::new("a/b").is_err() && Keys::new("").is_err() && Keys::new("*").is_err());
    }

    #[test]
    fn payloads_round_trip_and_garbage_is_refused() {
        let b = Bundle {
            version: NET_VERSION,
            from: AgentId(2),
            k: 7,
            sent_at: 1.5,
            seals: vec![vec![7; 64]],
            messages: vec![Message::new(
                AgentId(2),
                skein_core::message::Payload::State(skein_core::message::StateReport {
                    stamp: 0.1,
                    state: State::at_rest(Vec3::new(1.0, 2.0, 3.0)),
                    jerk: Vec3::zeros(),
                    formation: skein_core::FormationId(0),
                    offset: Vec3::zeros(),
                    hovering: false,
                    alarm: None,
                }),
            )],
        };
        assert_eq!(decode::<Bundle>(&encode(&b)), Some(b.clone()));
        let mut old = b.clone();
        old.version = NET_VERSION + 1;
        assert_eq!(decode::<Bundle>(&encode(&old)), None);
        assert_eq!(decode::<Bundle>(b"\x01garbage"), None);
        assert_eq!(decode::<Bundle>(&[]), None);
        let bytes = encode(&b);
        assert_eq!(decode::<Bundle>(&bytes[..bytes.len() - 3]), None, "truncated");
    }
}
