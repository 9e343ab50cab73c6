//! What a batch or a fault study writes (the CLI only adds progress bars and printing): the
//! files of the output folder, and — for a fault study — which journalled runs belong to the
//! grid and when a cell of the grid is complete.

use crate::batch::{self, BatchRow, CaseOptions, Family, Method, MethodReport};
use crate::fault_study::{self, FaultCell, FaultRun};

/// A folder's files, (name, contents).
pub type Files = Vec<(String, String)>;

/// The files of a batch folder — runs.csv, report.json, report.md and every case as a scenario
/// file (so that any row can be re-run alone with `skein run`) — with the per-method reports and
/// the Markdown report. `wall`: the batch's wall time, s (None: a reproducible folder).
pub fn batch_folder(
    family: Family,
    runs: usize,
    seed: u64,
    methods: &[Method],
    options: &CaseOptions,
    rows: &[BatchRow],
    wall: Option<f64>,
) -> (Files, Vec<MethodReport>, String) {
    let reports = batch::report(rows, methods);
    let mut csv = String::from(batch::CSV_HEADER);
    csv.push('\n');
    for r in rows {
        csv.push_str(&r.csv());
        csv.push('\n');
    }
    let md = batch::report_markdown(family, runs, seed, &reports);
    let json = serde_json::to_string_pretty(&serde_json::json!({
        "family": family, "runs": runs, "seed": seed, "wall_time": wall, "methods": reports,
        "max_agents": options.max_agents, "agents": options.agents, "clearance": options.clearance,
    }))
    .unwrap_or_default();
    let mut files =
        vec![("runs.csv".into(), csv), ("report.json".into(), json + "\n"), ("report.md".into(), md.clone())];
    for i in 0..runs {
        for m in methods {
            let case = batch::generate_with(family, seed, i, *m, options);
            files.push((format!("case-{i:04}-{}.toml", m.as_str()), case.toml));
        }
    }
    (files, reports, md)
}

/// The grid of a fault study: loss rates × delays (s), `runs` runs per cell.
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    /// Loss probabilities.
    pub losses: Vec<f64>,
    /// Delays, s.
    pub delays: Vec<f64>,
    /// Runs per cell.
    pub runs: usize,
}

impl Grid {
    /// Whether a (journalled) run belongs to this grid (a journal may hold other cells or more
    /// runs; they stay in it).
    pub fn holds(&self, r: &FaultRun) -> bool {
        r.run < self.runs
            && self.losses.iter().any(|l| l.to_bits() == r.loss.to_bits())
            && self.delays.iter().any(|d| d.to_bits() == r.delay.to_bits())
    }

    fn cell_of(&self, loss: f64, delay: f64) -> usize {
        let i = self.losses.iter().position(|l| l.to_bits() == loss.to_bits()).unwrap_or(0);
        let j = self.delays.iter().position(|d| d.to_bits() == delay.to_bits()).unwrap_or(0);
        i * self.delays.len() + j
    }

    /// Runs in the whole grid.
    pub fn total(&self) -> usize {
        self.runs * self.losses.len() * self.delays.len()
    }
}

/// Runs finished so far per cell (journalled or flown), to report a cell when it completes.
#[derive(Debug, Clone)]
pub struct CellProgress {
    grid: Grid,
    per_cell: Vec<Vec<FaultRun>>,
}

impl CellProgress {
    /// Progress of `grid` with the runs `done` already.
    pub fn new(grid: &Grid, done: &[FaultRun]) -> Self {
        let mut p = Self { grid: grid.clone(), per_cell: vec![Vec::new(); grid.losses.len() * grid.delays.len()] };
        for r in done {
            let c = p.grid.cell_of(r.loss, r.delay);
            p.per_cell[c].push(r.clone());
        }
        p
    }

    /// Adds a finished run; returns its cell's statistics when that run completed the cell.
    pub fn add(&mut self, r: &FaultRun) -> Option<FaultCell> {
        let c = self.grid.cell_of(r.loss, r.delay);
        let cell = &mut self.per_cell[c];
        cell.push(r.clone());
        (cell.len() == self.grid.runs).then(|| fault_study::cells(cell, &[r.loss], &[r.delay]).remove(0))
    }
}

/// The files of a fault-study folder (runs.csv, report.json, report.md) and the Markdown report.
/// `wall`: the study's wall time, s.
pub fn fault_study_folder(name: &str, seed: u64, grid: &Grid, rows: &[FaultRun], wall: f64) -> (Files, String) {
    let cells = fault_study::cells(rows, &grid.losses, &grid.delays);
    let mut csv = String::from(fault_study::CSV_HEADER);
    csv.push('\n');
    for r in rows {
        csv.push_str(&r.csv());
        csv.push('\n');
    }
    let md = fault_study::report_markdown(name, grid.runs, seed, &cells);
    let json = serde_json::to_string_pretty(&serde_json::json!({
        "scenario": name, "runs": grid.runs, "seed": seed, "cells": cells, "wall_time": wall,
    }))
    .unwrap_or_default();
    (vec![("runs.csv".into(), csv), ("report.json".into(), json + "\n"), ("report.md".into(), md.clone())], md)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(loss: f64, delay: f64, k: usize) -> FaultRun {
        FaultRun { loss, delay, run: k, ..FaultRun::default() }
    }

    #[test]
    fn a_cell_is_reported_once_when_its_last_run_finishes() {
        let grid = Grid { losses: vec![0.1, 0.2], delays: vec![0.0], runs: 2 };
        let mut p = CellProgress::new(&grid, &[run(0.1, 0.0, 0)]);
        assert!(p.add(&run(0.2, 0.0, 0)).is_none());
        let done = p.add(&run(0.1, 0.0, 1)).expect("cell 0.1 complete");
        assert_eq!(done.loss, 0.1);
        assert!(p.add(&run(0.2, 0.0, 1)).is_some());
        assert!(grid.holds(&run(0.2, 0.0, 1)));
        assert!(!grid.holds(&run(0.3, 0.0, 0)) && !grid.holds(&run(0.1, 0.0, 2)));
        assert_eq!(grid.total(), 4);
    }
}
