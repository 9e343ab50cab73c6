//! Library use: load a scenario, step the simulation yourself, and watch it through your own
//! `Sink` — here one that tracks the worst formation error while the leader moves and prints
//! every event as it happens.
//!
//! `cargo run --release -p skein-sim --example custom_sink -- scenarios/free-space.toml`

use std::path::PathBuf;

use skein_sim::sink::{EventRecord, SampleRow, Sink};
use skein_sim::{Scenario, Simulation};

/// Keeps the latest leader sample and the worst ‖p_i − p₀ − Δp_i‖ seen at any recorded instant.
struct FormationWatch {
    offsets: Vec<skein_core::Vec3>,
    leader: Option<SampleRow>,
    worst: (f64, f64, u32),
}

impl Sink for FormationWatch {
    fn sample(&mut self, row: &SampleRow) {
        if row.agent == 0 {
            self.leader = Some(*row);
        } else if let Some(l) = &self.leader {
            let e = (row.state.p - l.state.p - self.offsets[row.agent as usize - 1]).norm();
            if e > self.worst.0 {
                self.worst = (e, row.t, row.agent);
            }
        }
    }
    fn event(&mut self, e: &EventRecord) {
        println!("{:>7.2} s  agent {}  {}", e.t, e.agent, serde_json::to_string(&e.event).unwrap_or_default());
    }
}

fn main() {
    let path = std::env::args().nth(1).map(PathBuf::from).unwrap_or_else(|| "scenarios/free-space.toml".into());
    let sc = match Scenario::from_file(&path) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: {e}");
            std::process::exit(2);
        }
    };
    let offsets = sc.formations[sc.formation.0 as usize].offsets.clone();
    let mut watch = FormationWatch { offsets, leader: None, worst: (0.0, 0.0, 0) };
    let mut sim = Simulation::new(&sc, &mut watch);
    while !sim.is_done() {
        sim.step(&mut watch);
    }
    let summary = sim.finish(&mut watch);
    println!(
        "worst formation error {:.4} m (agent {} at {:.2} s); final {:.2e} m; min pair distance {:.3} m",
        watch.worst.0, watch.worst.2, watch.worst.1, summary.final_formation_error, summary.min_pair_distance
    );
}
