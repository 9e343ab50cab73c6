//! Faults of the network and of the agents' computers, injectable from the scenario's
//! `[faults]` table or the command line, in both transports (the in-process network here, Zenoh
//! in `skein-net`).
//!
//! - **Loss**: every delivery of a message on a directed link is lost with probability `loss`
//!   (i.i.d.), and, with `[faults.burst]`, by a two-state Gilbert–Elliott chain per directed link:
//!   after each message the link enters a burst with probability `enter` and leaves it with
//!   probability `exit`; in a burst every message is lost.
//! - **Delay and jitter**: a delivered message arrives `delay + U(0, jitter)` seconds later than
//!   it would on a perfect link (rounded up to whole control periods in simulated time).
//! - **Agents**: at time `at` an agent `crash`es (its computer stops: no steps, no messages, the
//!   vehicle's flight controller brakes to hover within its limits) or goes `silent` (it keeps
//!   flying but nothing it sends arrives); with `restart_after` it comes back that much later
//!   (a crashed agent restarts from scratch and rejoins; a silent one is heard again).
//!
//! Every random draw comes from one ChaCha stream per receiving agent, seeded from the fault
//! seed and the receiver's id, so a run is reproducible and the draws of one receiver do not
//! depend on the others.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use skein_core::graph::AgentId;

/// The Gilbert–Elliott burst model of a link.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Burst {
    /// Probability per message that a good link enters a burst, 0–1.
    pub enter: f64,
    /// Probability per message that a link in a burst leaves it, (0, 1].
    pub exit: f64,
}

/// What happens to an agent's computer.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AgentFaultKind {
    /// The computer stops: no steps, no messages; the vehicle brakes to hover.
    Crash,
    /// The agent keeps flying but nothing it sends arrives.
    Silent,
}

/// One agent fault.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AgentFault {
    /// The agent (1-based id).
    pub id: u32,
    /// When it happens, s.
    pub at: f64,
    /// What happens.
    pub kind: AgentFaultKind,
    /// If set, the agent comes back this long after `at`, s.
    #[serde(default)]
    pub restart_after: Option<f64>,
}

impl AgentFault {
    /// Whether the fault is active at time `t` (s).
    pub fn active(&self, t: f64) -> bool {
        t >= self.at && self.restart_after.is_none_or(|d| t < self.at + d)
    }
}

/// The faults of one run (all off by default).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Faults {
    /// I.i.d. loss probability per message and link, 0–1.
    #[serde(default)]
    pub loss: f64,
    /// Bursts of loss.
    #[serde(default)]
    pub burst: Option<Burst>,
    /// Extra delay of every delivered message, s.
    #[serde(default)]
    pub delay: f64,
    /// Uniform extra delay in [0, jitter], s.
    #[serde(default)]
    pub jitter: f64,
    /// Seed of the fault draws (default: the scenario's seed).
    #[serde(default)]
    pub seed: Option<u64>,
    /// Agent faults.
    #[serde(default)]
    pub agents: Vec<AgentFault>,
}

/// Why a `[faults]` value is rejected: (field, message).
pub type FaultsInvalid = (String, String);

impl Faults {
    /// Whether any network fault is set (loss, bursts, delay or jitter).
    pub fn network(&self) -> bool {
        self.loss > 0.0 || self.burst.is_some() || self.delay > 0.0 || self.jitter > 0.0
    }

    /// Checks ranges; `n` is the number of agents.
    pub fn validate(&self, n: usize) -> Result<(), FaultsInvalid> {
        let prob = |f: &str, v: f64, open0: bool| {
            let ok = v.is_finite() && (0.0..=1.0).contains(&v) && !(open0 && v == 0.0);
            if ok {
                Ok(())
            } else {
                Err((
                    f.to_string(),
                    format!("must be a probability in {}0, 1], got {v}", if open0 { "(" } else { "[" }),
                ))
            }
        };
        prob("faults.loss", self.loss, false)?;
        if let Some(b) = &self.burst {
            prob("faults.burst.enter", b.enter, false)?;
            prob("faults.burst.exit", b.exit, true)?;
        }
        for (f, v) in [("faults.delay", self.delay), ("faults.jitter", self.jitter)] {
            if !(v.is_finite() && v >= 0.0) {
                return Err((f.into(), format!("must be a finite time >= 0 s, got {v}")));
            }
        }
        for (k, a) in self.agents.iter().enumerate() {
            if a.id == 0 || a.id as usize > n {
                return Err((format!("faults.agents[{k}].id"), format!("no agent {} (agents are 1..={n})", a.id)));
            }
            if !(a.at.is_finite() && a.at >= 0.0) {
                return Err((format!("faults.agents[{k}].at"), format!("must be a time >= 0 s, got {}", a.at)));
            }
            if let Some(d) = a.restart_after {
                if !(d.is_finite() && d > 0.0) {
                    return Err((format!("faults.agents[{k}].restart_after"), format!("must be > 0 s, got {d}")));
                }
            }
        }
        Ok(())
    }

    /// The agent fault of `id` active at `t`, if any.
    pub fn agent_at(&self, id: AgentId, t: f64) -> Option<&AgentFault> {
        self.agents.iter().find(|a| a.id == id.0 && a.active(t))
    }
}

/// The network faults as seen by one receiving agent: decides, per incoming message, whether
/// it is lost and how late it arrives.
#[derive(Debug, Clone)]
pub struct LinkFaults {
    loss: f64,
    burst: Option<Burst>,
    delay: f64,
    jitter: f64,
    rng: ChaCha8Rng,
    /// Per sender: in a burst now.
    in_burst: Vec<bool>,
    lost: u64,
}

impl LinkFaults {
    /// The model for receiver `to` among `n` agents, with run seed `seed`.
    pub fn new(faults: &Faults, seed: u64, to: AgentId, n: usize) -> Self {
        let s = faults.seed.unwrap_or(seed) ^ (0x9E37_79B9_7F4A_7C15u64.wrapping_mul(u64::from(to.0) + 1));
        Self {
            loss: faults.loss,
            burst: faults.burst,
            delay: faults.delay,
            jitter: faults.jitter,
            rng: ChaCha8Rng::seed_from_u64(s),
            in_burst: vec![false; n + 1],
            lost: 0,
        }
    }

    /// For one message from `from`: `None` if it is lost, else its extra delay (s).
    pub fn draw(&mut self, from: AgentId) -> Option<f64> {
        let mut lost = self.loss > 0.0 && self.rng.random::<f64>() < self.loss;
        if let Some(b) = self.burst {
            let k = (from.0 as usize).min(self.in_burst.len() - 1);
            let s = &mut self.in_burst[k];
            *s = if *s { self.rng.random::<f64>() >= b.exit } else { self.rng.random::<f64>() < b.enter };
            lost |= *s;
        }
        if lost {
            self.lost += 1;
            return None;
        }
        let j = if self.jitter > 0.0 { self.jitter * self.rng.random::<f64>() } else { 0.0 };
        Some(self.delay + j)
    }

    /// Messages lost so far.
    pub fn lost(&self) -> u64 {
        self.lost
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn iid_loss_rate_is_close_to_the_probability() {
        let f = Faults { loss: 0.2, ..Faults::default() };
        let mut m = LinkFaults::new(&f, 7, AgentId(1), 4);
        let lost = (0..20_000).filter(|_| m.draw(AgentId(2)).is_none()).count();
        assert!((lost as f64 / 20_000.0 - 0.2).abs() < 0.01, "{lost}");
        assert_eq!(m.lost(), lost as u64);
    }

    #[test]
    fn bursts_lose_runs_of_messages() {
        let f = Faults { burst: Some(Burst { enter: 0.02, exit: 0.25 }), ..Faults::default() };
        let mut m = LinkFaults::new(&f, 7, AgentId(1), 4);
        let seq: Vec<bool> = (0..20_000).map(|_| m.draw(AgentId(2)).is_none()).collect();
        let lost = seq.iter().filter(|&&l| l).count() as f64 / seq.len() as f64;
        // Stationary loss enter / (enter + exit) ≈ 7.4 %, in runs of mean length 1/exit = 4.
        assert!((lost - 0.02 / 0.27).abs() < 0.02, "{lost}");
        let runs = seq.windows(2).filter(|w| !w[0] && w[1]).count() as f64;
        let mean_run = seq.iter().filter(|&&l| l).count() as f64 / runs;
        assert!((mean_run - 4.0).abs() < 0.6, "{mean_run}");
    }

    #[test]
    fn delay_and_jitter_stay_in_range_and_draws_are_reproducible() {
        let f = Faults { delay: 0.1, jitter: 0.05, ..Faults::default() };
        let mut a = LinkFaults::new(&f, 3, AgentId(2), 4);
        let mut b = LinkFaults::new(&f, 3, AgentId(2), 4);
        for _ in 0..1000 {
            let d = a.draw(AgentId(1)).expect("no loss");
            assert!((0.1..=0.15).contains(&d));
            assert_eq!(Some(d), b.draw(AgentId(1)));
        }
    }

    #[test]
    fn bad_values_name_their_field() {
        let f = Faults { loss: 1.5, ..Faults::default() };
        assert_eq!(f.validate(4).unwrap_err().0, "faults.loss");
        let f = Faults {
            agents: vec![AgentFault { id: 9, at: 1.0, kind: AgentFaultKind::Crash, restart_after: None }],
            ..Faults::default()
        };
        assert_eq!(f.validate(4).unwrap_err().0, "faults.agents[0].id");
        let f = Faults { burst: Some(Burst { enter: 0.1, exit: 0.0 }), ..Faults::default() };
        assert_eq!(f.validate(4).unwrap_err().0, "faults.burst.exit");
    }
}
