//! Safety under network faults: one scenario, a grid of message loss × delay, many seeded
//! runs per cell (`skein faults`). Each run draws its own fault pattern (the fault seed is the
//! run's); the scenario is the same. A run stops two seconds after the mission is complete.
//!
//! Long studies are journalled ([`Journal`], [`crate::journal`]): every finished run is appended
//! to a JSON-lines file next to the output folder, so an interrupted study resumes where it
//! stopped. A run is a pure
//! function of (scenario, base seed, loss, delay, run index), so a resumed study writes the same
//! bytes as an uninterrupted one.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

pub use crate::journal::JournalError;
use crate::scenario::Scenario;
use crate::sink::{EventKind, EventRecord, Sink};
use crate::world::Simulation;

/// The journal of a fault study: one [`FaultRun`] per line.
pub type Journal = crate::journal::Journal<FaultRun>;

/// One run of the study.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct FaultRun {
    /// Loss probability.
    pub loss: f64,
    /// Delay, s.
    pub delay: f64,
    /// Run index within the cell.
    pub run: usize,
    /// The fault seed.
    pub seed: u64,
    /// Every target reached, no contact, no violation.
    pub success: bool,
    /// Targets reached.
    pub targets_reached: usize,
    /// Agent–agent contact episodes.
    pub agent_collisions: u64,
    /// Agent–obstacle contact episodes.
    pub obstacle_contacts: u64,
    /// Limit violation episodes.
    pub limit_violations: u64,
    /// Closest pair, m.
    pub min_pair_distance: f64,
    /// Smallest obstacle clearance, m.
    pub min_obstacle_clearance: Option<f64>,
    /// Messages the network lost.
    pub messages_lost: u64,
    /// Commits held for an incomplete view (all agents).
    pub held: u64,
    /// Cycles the leader braked.
    pub leader_braking: u64,
    /// Time the last target was reached, s.
    pub time_to_goal: Option<f64>,
}

/// One cell's totals.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FaultCell {
    /// Loss probability.
    pub loss: f64,
    /// Delay, s.
    pub delay: f64,
    /// Runs.
    pub runs: usize,
    /// Runs that succeeded, %.
    pub success_percent: f64,
    /// Runs with an agent–agent or agent–obstacle contact.
    pub runs_with_contact: usize,
    /// Runs with a limit violation.
    pub runs_with_violation: usize,
    /// Closest pair over all runs, m.
    pub min_pair_distance: f64,
    /// Smallest obstacle clearance over all runs, m.
    pub min_obstacle_clearance: Option<f64>,
    /// Median time to the last target over the runs that reached it, s.
    pub median_time_to_goal: Option<f64>,
    /// Mean commits held per run.
    pub mean_held: f64,
}

/// Counts held commits.
#[derive(Default)]
struct HeldCounter(u64);

impl Sink for HeldCounter {
    fn event(&mut self, e: &EventRecord) {
        if let EventKind::Agent(skein_core::AgentEvent::ViewIncomplete { .. }) = &e.event {
            self.0 += 1;
        }
    }
}

/// The fault seed of one run: a function of the base seed, the cell and the run index only, so
/// that any subset of a study can be run (or re-run) on its own.
pub fn run_seed(seed: u64, loss: f64, delay: f64, run: usize) -> u64 {
    seed.wrapping_add(run as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ (loss.to_bits() >> 7) ^ delay.to_bits()
}

/// Runs `runs` seeded runs of `base` for every (loss, delay) pair, in parallel, and returns them
/// in grid order (loss, then delay, then run). A run already in `done` (same cell, index and
/// seed) is taken from there instead of being flown again; `on_run` is called for every run
/// flown here, as it finishes (from the worker threads).
pub fn run_fault_study(
    base: &Scenario,
    losses: &[f64],
    delays: &[f64],
    runs: usize,
    seed: u64,
    done: &[FaultRun],
    on_run: impl Fn(&FaultRun) + Sync,
) -> Vec<FaultRun> {
    let mut jobs = Vec::new();
    for &loss in losses {
        for &delay in delays {
            for run in 0..runs {
                jobs.push((loss, delay, run));
            }
        }
    }
    jobs.par_iter()
        .map(|&(loss, delay, run)| {
            let s = run_seed(seed, loss, delay, run);
            let same = |r: &&FaultRun| {
                r.loss.to_bits() == loss.to_bits()
                    && r.delay.to_bits() == delay.to_bits()
                    && r.run == run
                    && r.seed == s
            };
            if let Some(r) = done.iter().find(same) {
                return r.clone();
            }
            let mut sc = base.clone();
            sc.faults.loss = loss;
            sc.faults.delay = delay;
            sc.faults.seed = Some(s);
            let mut sink = HeldCounter::default();
            let mut sim = Simulation::new(&sc, &mut sink);
            while !sim.is_done() && sim.complete_for() < 2.0 {
                sim.step(&mut sink);
            }
            let r = sim.finish(&mut sink);
            let row = FaultRun {
                loss,
                delay,
                run,
                seed: s,
                success: r.success,
                targets_reached: r.targets_reached,
                agent_collisions: r.agent_collisions,
                obstacle_contacts: r.obstacle_contacts,
                limit_violations: r.limit_violations,
                min_pair_distance: r.min_pair_distance,
                min_obstacle_clearance: r.min_obstacle_clearance,
                messages_lost: r.messages_lost,
                held: sink.0,
                leader_braking: r.leader_braking,
                time_to_goal: r.time_to_goal,
            };
            on_run(&row);
            row
        })
        .collect()
}

/// Totals per cell, in the order of the grid.
pub fn cells(rows: &[FaultRun], losses: &[f64], delays: &[f64]) -> Vec<FaultCell> {
    let mut out = Vec::new();
    for &loss in losses {
        for &delay in delays {
            let rs: Vec<&FaultRun> = rows.iter().filter(|r| r.loss == loss && r.delay == delay).collect();
            let n = rs.len().max(1);
            let mut ttg: Vec<f64> = rs.iter().filter_map(|r| r.time_to_goal).collect();
            ttg.sort_by(f64::total_cmp);
            out.push(FaultCell {
                loss,
                delay,
                runs: rs.len(),
                success_percent: 100.0 * rs.iter().filter(|r| r.success).count() as f64 / n as f64,
                runs_with_contact: rs.iter().filter(|r| r.agent_collisions + r.obstacle_contacts > 0).count(),
                runs_with_violation: rs.iter().filter(|r| r.limit_violations > 0).count(),
                min_pair_distance: rs.iter().map(|r| r.min_pair_distance).fold(f64::INFINITY, f64::min),
                min_obstacle_clearance: rs.iter().filter_map(|r| r.min_obstacle_clearance).reduce(f64::min),
                median_time_to_goal: (!ttg.is_empty()).then(|| ttg[ttg.len() / 2]),
                mean_held: rs.iter().map(|r| r.held as f64).sum::<f64>() / n as f64,
            });
        }
    }
    out
}

/// The CSV header of [`FaultRun::csv`].
pub const CSV_HEADER: &str = "loss,delay,run,seed,success,targets_reached,agent_collisions,obstacle_contacts,\
limit_violations,min_pair_distance,min_obstacle_clearance,messages_lost,held,leader_braking,time_to_goal";

impl FaultRun {
    /// One CSV row.
    pub fn csv(&self) -> String {
        format!(
            "{},{},{},{},{},{},{},{},{},{:.6},{},{},{},{},{}",
            self.loss,
            self.delay,
            self.run,
            self.seed,
            self.success,
            self.targets_reached,
            self.agent_collisions,
            self.obstacle_contacts,
            self.limit_violations,
            self.min_pair_distance,
            self.min_obstacle_clearance.map_or(String::new(), |c| format!("{c:.6}")),
            self.messages_lost,
            self.held,
            self.leader_braking,
            self.time_to_goal.map_or(String::new(), |t| format!("{t:.3}")),
        )
    }
}

/// A Markdown table of the cells.
pub fn report_markdown(name: &str, runs: usize, seed: u64, cells: &[FaultCell]) -> String {
    let mut s = format!(
        "# Faults: {name}, {runs} runs per cell, seed {seed}\n\n\
         | loss | delay (s) | success | runs with contact | runs with violation | closest pair (m) | \
         min clearance (m) | median time to goal (s) | commits held / run |\n|---|---|---|---|---|---|---|---|---|\n"
    );
    for c in cells {
        s.push_str(&format!(
            "| {:.0} % | {} | {:.0} % | {} | {} | {:.3} | {} | {} | {:.1} |\n",
            100.0 * c.loss,
            c.delay,
            c.success_percent,
            c.runs_with_contact,
            c.runs_with_violation,
            c.min_pair_distance,
            c.min_obstacle_clearance.map_or("–".into(), |v| format!("{v:.3}")),
            c.median_time_to_goal.map_or("–".into(), |v| format!("{v:.2}")),
            c.mean_held
        ));
    }
    s
}
