//! The run folder: trajectory.csv, events.jsonl, summary.json, scenario.toml and the pictures.
//!
//! A run streams trajectory.csv and events.jsonl into the folder as it goes ([`RunWriter`], a
//! [`Sink`]), so memory stays bounded for any duration; the pictures are drawn at the end from
//! what the writer kept for them ([`PlotData`]: every sample up to [`PLOT_SAMPLES`] rows, then
//! every 2nd, 4th, … record instant, and the events the pictures draw). The folder is written
//! and committed through [`crate::folder::OwnedFolder`]: atomic, and only ever replacing a
//! folder skein wrote.

use std::fmt::Write as _;
use std::fs;
use std::io::{BufWriter, Write as _};
use std::path::{Path, PathBuf};

use skein_core::agent::{AgentEvent, AgentInput, AgentOutput};
use skein_core::graph::AgentId;
use thiserror::Error;

pub use crate::folder::check_out_path;
use crate::folder::{finish_file, OwnedFolder};
use crate::plot::{self, PlotError};
use crate::scenario::Scenario;
use crate::sink::{EventKind, EventRecord, MemorySink, SampleRow, SimEvent, Sink};
use crate::world::RunSummary;

/// The header of trajectory.csv (columns may be appended later, never renamed).
pub const TRAJECTORY_HEADER: &str = "t,agent,mode,px,py,pz,vx,vy,vz,ax,ay,az,jx,jy,jz";

/// Writing the run folder failed.
#[derive(Debug, Error)]
pub enum OutputError {
    /// File-system error at `path`.
    #[error("{path}: {source}")]
    Io {
        /// Where.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// Drawing failed.
    #[error(transparent)]
    Plot(#[from] PlotError),
    /// The output path has no file name (e.g. `/` or `..`).
    #[error("{0}: not a usable output folder name")]
    BadPath(PathBuf),
    /// The output path exists and is not a folder skein wrote (or holds files skein did not
    /// write), so it is not replaced.
    #[error("{}: {why}; refusing to replace it (choose another --out or remove it)", path.display())]
    NotOurs {
        /// The path.
        path: PathBuf,
        /// What makes it not skein's.
        why: String,
    },
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> OutputError + '_ {
    move |source| OutputError::Io { path: path.to_path_buf(), source }
}

fn push_f64(s: &mut String, x: f64) {
    let mut b = ryu::Buffer::new();
    // `+ 0.0` turns −0 into 0 so that the file never shows "-0.0".
    s.push_str(if x.is_finite() {
        b.format_finite(x + 0.0)
    } else if x.is_nan() {
        "NaN"
    } else if x > 0.0 {
        "inf"
    } else {
        "-inf"
    });
}

/// One line of trajectory.csv (deterministic: shortest round-trip float formatting).
pub fn push_sample_line(s: &mut String, r: &SampleRow) {
    push_f64(s, r.t);
    let _ =
        write!(s, ",{},{}", r.agent, r.mode.map_or(if r.jumped { "leader_jump" } else { "leader" }, |m| m.as_str()));
    for v in [&r.state.p, &r.state.v, &r.state.a, &r.jerk] {
        for c in v.iter() {
            s.push(',');
            push_f64(s, *c);
        }
    }
    s.push('\n');
}

/// One line of events.jsonl: a JSON object with at least `t`, `agent` and `kind`.
pub fn push_event_line(s: &mut String, e: &EventRecord) {
    // Plain data with finite-or-null floats: serialising cannot fail; were it to, the line says so.
    match serde_json::to_string(e) {
        Ok(j) => s.push_str(&j),
        Err(err) => {
            let _ = write!(
                s,
                "{{\"t\":{},\"agent\":{},\"kind\":\"unserialisable\",\"error\":{:?}}}",
                e.t,
                e.agent,
                err.to_string()
            );
        }
    }
    s.push('\n');
}

/// trajectory.csv as text.
pub fn trajectory_csv(rec: &MemorySink) -> String {
    let mut s = String::with_capacity(rec.samples.len() * 160);
    s.push_str(TRAJECTORY_HEADER);
    s.push('\n');
    for r in &rec.samples {
        push_sample_line(&mut s, r);
    }
    s
}

/// events.jsonl as text.
pub fn events_jsonl(rec: &MemorySink) -> String {
    let mut s = String::new();
    for e in &rec.events {
        push_event_line(&mut s, e);
    }
    s
}

/// summary.json as text.
pub fn summary_json(summary: &RunSummary) -> String {
    let mut s = serde_json::to_string_pretty(summary).expect("summary serialises: plain data");
    s.push('\n');
    s
}

/// Most sample rows kept for the pictures (about 40 MB); beyond it every other record instant
/// is dropped, repeatedly, so a run of any length keeps between half and all of this.
pub const PLOT_SAMPLES: usize = 300_000;

/// Most events of one kind kept for the pictures.
pub const PLOT_EVENTS: usize = 20_000;

/// What the pictures need of a run, bounded (see the module docs).
#[derive(Debug, Default, Clone)]
pub struct PlotData {
    /// Kept samples, in order.
    pub samples: Vec<SampleRow>,
    /// Record instant of each kept sample.
    instants: Vec<u64>,
    /// Kept events (those the pictures draw), in order.
    pub events: Vec<EventRecord>,
    /// Every `stride`-th record instant is kept.
    pub stride: u64,
    instant: u64,
    last_t: Option<f64>,
    kept_per_kind: [usize; 4],
    /// Samples and events not kept (the files have them all).
    pub dropped: u64,
}

impl PlotData {
    fn new() -> Self {
        Self { stride: 1, ..Default::default() }
    }

    fn sample(&mut self, r: &SampleRow) {
        if self.last_t.is_some_and(|t| t != r.t) {
            self.instant += 1;
        }
        self.last_t = Some(r.t);
        if !self.instant.is_multiple_of(self.stride) {
            self.dropped += 1;
            return;
        }
        self.samples.push(*r);
        self.instants.push(self.instant);
        if self.samples.len() > PLOT_SAMPLES {
            self.stride *= 2;
            let stride = self.stride;
            let before = self.samples.len();
            let mut k = 0;
            let instants = &self.instants;
            self.samples.retain(|_| {
                k += 1;
                instants[k - 1].is_multiple_of(stride)
            });
            self.instants.retain(|i| i.is_multiple_of(stride));
            self.dropped += (before - self.samples.len()) as u64;
        }
    }

    fn event(&mut self, e: &EventRecord) {
        let kind = match &e.event {
            EventKind::Sim(SimEvent::RegionSnapshot { .. }) => 0,
            EventKind::Agent(AgentEvent::SwitchStarted { .. }) => 1,
            EventKind::Agent(AgentEvent::GoalSeekingStarted { .. }) => 2,
            // The replay page's timeline (replay.rs).
            k if crate::replay::listed(k) => 3,
            _ => return,
        };
        if self.kept_per_kind[kind] < PLOT_EVENTS {
            self.kept_per_kind[kind] += 1;
            self.events.push(e.clone());
        } else {
            self.dropped += 1;
        }
    }
}

/// A [`Sink`] that streams trajectory.csv and events.jsonl into a folder being written and keeps
/// the [`PlotData`]. Write errors are kept and returned by [`RunWriter::finish`] (a sink cannot
/// fail mid-run); after one, nothing more is written.
pub struct RunWriter {
    traj: Option<BufWriter<fs::File>>,
    events: Option<BufWriter<fs::File>>,
    line: String,
    error: Option<OutputError>,
    plot: PlotData,
    dir: PathBuf,
    #[cfg(feature = "mcap")]
    mcap: Option<crate::mcap::McapRecorder>,
}

impl RunWriter {
    /// Opens trajectory.csv (with its header) and events.jsonl in `folder`.
    pub fn new(folder: &OwnedFolder) -> Result<Self, OutputError> {
        let mut traj = folder.create_file("trajectory.csv")?;
        let path = folder.dir().join("trajectory.csv");
        writeln!(traj, "{TRAJECTORY_HEADER}").map_err(io(&path))?;
        let events = folder.create_file("events.jsonl")?;
        Ok(Self {
            traj: Some(traj),
            events: Some(events),
            line: String::with_capacity(256),
            error: None,
            plot: PlotData::new(),
            dir: folder.dir().to_path_buf(),
            #[cfg(feature = "mcap")]
            mcap: None,
        })
    }

    /// Also records the run into `run.mcap` in `folder` (Foxglove's schemas; [`crate::mcap`]).
    /// Call before the run starts.
    #[cfg(feature = "mcap")]
    pub fn record_mcap(&mut self, folder: &OwnedFolder, sc: &Scenario) -> Result<(), OutputError> {
        let file = folder.create_file("run.mcap")?;
        self.mcap = Some(crate::mcap::McapRecorder::new(file, folder.dir().join("run.mcap"), sc)?);
        Ok(())
    }

    fn put(&mut self, events: bool) {
        if self.error.is_some() {
            return;
        }
        let (w, name) = if events { (&mut self.events, "events.jsonl") } else { (&mut self.traj, "trajectory.csv") };
        if let Some(w) = w.as_mut() {
            if let Err(source) = w.write_all(self.line.as_bytes()) {
                self.error = Some(OutputError::Io { path: self.dir.join(name), source });
            }
        }
    }

    /// What was kept for the pictures so far.
    pub fn plot_data(&self) -> &PlotData {
        &self.plot
    }

    /// Flushes both files and writes summary.json, scenario.toml, the `extra` files (name,
    /// text) and the pictures; the folder is then ready to commit.
    pub fn finish(
        mut self,
        folder: &OwnedFolder,
        scenario_text: &str,
        sc: &Scenario,
        summary: &RunSummary,
        extra: &[(String, String)],
    ) -> Result<(), OutputError> {
        if let Some(e) = self.error.take() {
            return Err(e);
        }
        #[cfg(feature = "mcap")]
        if let Some(m) = self.mcap.take() {
            m.close()?;
        }
        for (w, name) in [(self.traj.take(), "trajectory.csv"), (self.events.take(), "events.jsonl")] {
            if let Some(w) = w {
                finish_file(w, &folder.dir().join(name))?;
            }
        }
        for (name, text) in extra {
            folder.write(name, text)?;
        }
        folder.write("summary.json", &summary_json(summary))?;
        folder.write("scenario.toml", scenario_text)?;
        plot::write_plots(folder.dir(), sc, &self.plot.samples, &self.plot.events)?;
        folder.write("replay.html", &crate::replay::page(sc, &self.plot.samples, &self.plot.events))?;
        Ok(())
    }
}

impl Sink for RunWriter {
    fn sample(&mut self, row: &SampleRow) {
        self.line.clear();
        push_sample_line(&mut self.line, row);
        self.put(false);
        self.plot.sample(row);
        #[cfg(feature = "mcap")]
        if let Some(m) = self.mcap.as_mut() {
            m.sample(row);
        }
    }
    fn event(&mut self, event: &EventRecord) {
        self.line.clear();
        push_event_line(&mut self.line, event);
        self.put(true);
        self.plot.event(event);
        #[cfg(feature = "mcap")]
        if let Some(m) = self.mcap.as_mut() {
            m.event(event);
        }
    }
    fn agent_step(&mut self, _id: AgentId, _input: &AgentInput<'_>, _output: &AgentOutput) {
        #[cfg(feature = "mcap")]
        if let Some(m) = self.mcap.as_mut() {
            m.agent_step(_id, _input, _output);
        }
    }
    #[cfg(feature = "mcap")]
    fn common_region(&mut self, t: f64, region: &skein_core::agent::CommonSnapshot) {
        if let Some(m) = self.mcap.as_mut() {
            m.common_region(t, region);
        }
    }
}

/// Writes the complete run folder at `out` from a run kept in memory (atomically replaced).
pub fn write_run_folder(
    out: &Path,
    scenario_text: &str,
    sc: &Scenario,
    rec: &MemorySink,
    summary: &RunSummary,
) -> Result<(), OutputError> {
    let folder = OwnedFolder::create(out, "run")?;
    let mut w = RunWriter::new(&folder)?;
    for r in &rec.samples {
        w.sample(r);
    }
    for e in &rec.events {
        w.event(e);
    }
    w.finish(&folder, scenario_text, sc, summary, &[])?;
    folder.commit()
}

/// Writes a folder of text files at `out` of `kind` ("batch", "faults"), atomically replaced.
pub fn write_files(out: &Path, kind: &str, files: &[(String, String)]) -> Result<(), OutputError> {
    let folder = OwnedFolder::create(out, kind)?;
    for (name, text) in files {
        folder.write(name, text)?;
    }
    folder.commit()
}
