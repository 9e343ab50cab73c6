//! Author signatures on relayed plans (issue 17; docs/network.md, "Security").
//!
//! A bundle's seal proves who sent it, not who made what it relays. The plans in `Paths`
//! messages are flooded through the team, and a team member that forged another agent's plan
//! (a newer epoch) would replace that agent's real plan in everyone's book: the others'
//! corridors would then avoid a trajectory nobody flies. So every plan carries its **author's**
//! Ed25519 signature (over its encoding, the run id and the author's id: never a valid seal of
//! anything else), made once when the author sends it and relayed with it; a receiver drops,
//! and counts (`unauthenticated`), every plan whose author's signature does not check out.
//! Stops of agents found down are plans *about* an agent, made by whoever found it down; they
//! carry no author's signature and rank below the agent's own plan of their epoch
//! (skein-core agent/paths.rs), so a forged stop lasts until the agent's next plan.
//!
//! Checked signatures are kept with the plan's SHA-256, at most [`SEALS_PER_ORIGIN`] epochs per
//! author (so at most 4·N): relaying attaches the kept seal, and the same plan heard again from
//! another neighbour is not checked again (one check per plan and receiver, not per copy).
//! Insecure runs carry no seals and check nothing.

use std::collections::BTreeMap;

use sha2::{Digest, Sha256};
use skein_core::graph::AgentId;
use skein_core::message::{Candidate, Message, Payload};

use crate::security::Security;

/// Epochs of checked seals kept per author.
pub const SEALS_PER_ORIGIN: usize = 4;
/// Length of a seal (an Ed25519 signature), bytes.
pub const SEAL_LEN: usize = 64;

/// The kept seals (module docs).
#[derive(Debug, Default, Clone)]
pub struct PlanSeals {
    kept: BTreeMap<(u32, u64), ([u8; 32], Vec<u8>)>,
    checks: u64,
}

fn encode(c: &Candidate) -> Vec<u8> {
    postcard::to_allocvec(c).expect("a plan always serialises")
}

fn digest(bytes: &[u8]) -> [u8; 32] {
    Sha256::digest(bytes).into()
}

impl PlanSeals {
    /// The seals of the plans in `messages` (every `Paths` entry, in order): a plan of `me`
    /// signed now, a relayed one with its author's kept seal, or an empty seal when none is kept
    /// (its receivers then drop it). Empty when insecure.
    pub fn outgoing(&mut self, sec: &Security, me: AgentId, messages: &[Message]) -> Vec<Vec<u8>> {
        if !sec.is_secure() {
            return Vec::new();
        }
        let mut out = Vec::new();
        for m in messages {
            let Payload::Paths(list) = &m.payload else { continue };
            for c in list {
                let bytes = encode(c);
                let d = digest(&bytes);
                let key = (c.origin.0, c.epoch);
                let seal = match self.kept.get(&key) {
                    Some((kd, s)) if *kd == d => Some(s.clone()),
                    _ if c.origin == me => sec.sign_plan(&bytes).map(|s| {
                        self.keep(key, d, s.to_vec());
                        s.to_vec()
                    }),
                    _ => None,
                };
                out.push(seal.unwrap_or_default());
            }
        }
        out
    }

    /// Checks the plans in an incoming bundle's `messages` against its `seals` (one per `Paths`
    /// entry, in order) and removes every plan without its author's valid seal; returns how many
    /// it removed. Nothing is checked when insecure.
    pub fn incoming(&mut self, sec: &Security, messages: &mut [Message], seals: &[Vec<u8>]) -> u64 {
        if !sec.is_secure() {
            return 0;
        }
        let (mut k, mut removed) = (0usize, 0u64);
        for m in messages.iter_mut() {
            let Payload::Paths(list) = &mut m.payload else { continue };
            list.retain(|c| {
                let ok = seals.get(k).is_some_and(|s| self.check(sec, c, s));
                k += 1;
                removed += u64::from(!ok);
                ok
            });
        }
        removed
    }

    /// Signatures checked so far (a plan heard again with its kept seal is not checked again).
    pub fn checks(&self) -> u64 {
        self.checks
    }

    /// Seals kept.
    pub fn len(&self) -> usize {
        self.kept.len()
    }

    /// Whether none is kept.
    pub fn is_empty(&self) -> bool {
        self.kept.is_empty()
    }

    fn check(&mut self, sec: &Security, c: &Candidate, sig: &[u8]) -> bool {
        if sig.len() != SEAL_LEN {
            return false;
        }
        let bytes = encode(c);
        let d = digest(&bytes);
        let key = (c.origin.0, c.epoch);
        if self.kept.get(&key).is_some_and(|(kd, ks)| *kd == d && ks == sig) {
            return true;
        }
        self.checks += 1;
        if !sec.verify_plan(c.origin.0, &bytes, sig) {
            return false;
        }
        self.keep(key, d, sig.to_vec());
        true
    }

    fn keep(&mut self, key: (u32, u64), d: [u8; 32], sig: Vec<u8>) {
        self.kept.insert(key, (d, sig));
        let origin = key.0;
        while self.kept.range((origin, 0)..=(origin, u64::MAX)).count() > SEALS_PER_ORIGIN {
            let Some(oldest) = self.kept.range((origin, 0)..=(origin, u64::MAX)).next().map(|(k, _)| *k) else { break };
            self.kept.remove(&oldest);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::security::generate;
    use skein_core::dynamics::{State, Vec3};

    fn team() -> Vec<Security> {
        let (roster, ids) = generate(3).unwrap();
        ids.into_iter().map(|me| Security::Keys { roster: roster.clone(), me: Box::new(me) }).collect()
    }

    fn plan(origin: u32, epoch: u64, x: f64) -> Candidate {
        Candidate {
            epoch,
            next: epoch + 1,
            pace: 1,
            cost: 1.0,
            origin: AgentId(origin),
            t0: 0.0,
            start: State::at_rest(Vec3::new(x, 0.0, 1.0)),
            step: 0.1,
            jerks: vec![Vec3::x()],
        }
    }

    fn paths(from: u32, list: Vec<Candidate>) -> Vec<Message> {
        vec![Message::new(AgentId(from), Payload::Paths(list))]
    }

    fn left(m: &[Message]) -> Vec<(u32, u64)> {
        m.iter()
            .flat_map(|m| match &m.payload {
                Payload::Paths(l) => l.iter().map(|c| (c.origin.0, c.epoch)).collect(),
                _ => Vec::new(),
            })
            .collect()
    }

    /// Agent 1 plans, agent 2 relays it to agent 3: accepted with the author's seal, checked once
    /// per receiver even when heard twice.
    #[test]
    fn a_relayed_plan_keeps_its_authors_seal() {
        let t = team();
        let (mut s1, mut s2, mut s3) = (PlanSeals::default(), PlanSeals::default(), PlanSeals::default());
        let m1 = paths(1, vec![plan(1, 5, 0.0)]);
        let seals = s1.outgoing(&t[1], AgentId(1), &m1);
        let mut at2 = m1.clone();
        assert_eq!(s2.incoming(&t[2], &mut at2, &seals), 0);
        let relay = paths(2, vec![plan(1, 5, 0.0)]);
        let seals2 = s2.outgoing(&t[2], AgentId(2), &relay);
        assert_eq!(seals2, seals, "relayed with the author's seal");
        for _ in 0..2 {
            let mut at3 = relay.clone();
            assert_eq!(s3.incoming(&t[3], &mut at3, &seals2), 0);
            assert_eq!(left(&at3), vec![(1, 5)]);
        }
        assert_eq!(s3.checks(), 1, "the second copy is not checked again");
    }

    /// Issue 17: a team member (agent 2, a valid key) forges agent 1's plan: dropped and counted;
    /// so is a real plan relayed without a seal, or with the seal of another plan.
    #[test]
    fn a_plan_forged_by_a_team_member_is_dropped() {
        let t = team();
        let (mut s1, mut s3) = (PlanSeals::default(), PlanSeals::default());
        let real = paths(1, vec![plan(1, 5, 0.0)]);
        let seal = s1.outgoing(&t[1], AgentId(1), &real);
        // Agent 2 signs "agent 1's" plan with its own key, or re-uses 1's seal on other bytes.
        let forged = plan(1, 6, 3.0);
        let own_sig = t[2].sign_plan(&encode(&forged)).unwrap().to_vec();
        let mut m = paths(2, vec![forged.clone(), forged.clone(), plan(1, 5, 0.0), plan(1, 5, 9.0)]);
        let seals = vec![own_sig, seal[0].clone(), Vec::new(), seal[0].clone()];
        assert_eq!(s3.incoming(&t[3], &mut m, &seals), 4, "own key, another plan's seal, none, other bytes");
        assert_eq!(left(&m), vec![]);
        let mut ok = paths(2, vec![forged, plan(1, 5, 0.0)]);
        assert_eq!(s3.incoming(&t[3], &mut ok, &[Vec::new(), seal[0].clone()]), 1);
        assert_eq!(left(&ok), vec![(1, 5)], "the real plan with its seal is kept");
    }

    #[test]
    fn seals_kept_are_bounded_per_author_and_insecure_runs_carry_none() {
        let t = team();
        let mut s = PlanSeals::default();
        for e in 0..20 {
            s.outgoing(&t[1], AgentId(1), &paths(1, vec![plan(1, e, 0.0)]));
        }
        assert_eq!(s.len(), SEALS_PER_ORIGIN);
        let insecure = Security::Insecure { id: 1 };
        assert!(s.outgoing(&insecure, AgentId(1), &paths(1, vec![plan(1, 30, 0.0)])).is_empty());
        let mut m = paths(2, vec![plan(1, 31, 0.0)]);
        assert_eq!(s.incoming(&insecure, &mut m, &[]), 0);
        assert_eq!(left(&m), vec![(1, 31)]);
    }
}
