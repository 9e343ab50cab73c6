//! Progress of long commands (`batch`, `faults`): a bar on a terminal; one line per completed
//! unit when stderr is not a terminal (a log file, CI, `nohup`), so a study is never silent for
//! minutes; and, either way, one estimate of the total time once the first runs are done.

use std::io::IsTerminal as _;
use std::sync::Mutex;
use std::time::Instant;

use indicatif::{ProgressBar, ProgressStyle};

use crate::{failure, Failure};

struct State {
    done: u64,
    estimated: bool,
}

/// Progress over `total` runs.
pub struct Progress {
    bar: ProgressBar,
    total: u64,
    plain: bool,
    quiet: bool,
    label: String,
    start: Instant,
    state: Mutex<State>,
}

/// "42 s", "3.5 min", "1.2 h".
pub fn duration(s: f64) -> String {
    if s < 90.0 {
        format!("{s:.0} s")
    } else if s < 5400.0 {
        format!("{:.1} min", s / 60.0)
    } else {
        format!("{:.1} h", s / 3600.0)
    }
}

impl Progress {
    /// A progress display for `label` (e.g. "batch mixed") over `total` runs, of which
    /// `already` are done (taken from a journal).
    pub fn new(label: &str, total: u64, already: u64, quiet: bool) -> Result<Self, Failure> {
        let plain = !quiet && !std::io::stderr().is_terminal();
        let bar = if quiet || plain { ProgressBar::hidden() } else { ProgressBar::new(total) };
        bar.set_style(
            ProgressStyle::with_template("{spinner} {msg} [{bar:40}] {pos}/{len} runs, eta {eta}")
                .map_err(failure)?
                .progress_chars("=> "),
        );
        bar.set_message(label.to_string());
        bar.inc(already);
        Ok(Self {
            bar,
            total,
            plain,
            quiet,
            label: label.into(),
            start: Instant::now(),
            state: Mutex::new(State { done: already, estimated: already >= total }),
        })
    }

    /// Prints a line above the bar (or plainly).
    pub fn line(&self, text: &str) {
        if !self.quiet {
            self.bar.suspend(|| eprintln!("{text}"));
        }
    }

    /// One run done (`what` names it for the plain lines).
    pub fn run_done(&self, what: impl FnOnce() -> String) {
        self.bar.inc(1);
        let mut st = self.state.lock().unwrap_or_else(|e| e.into_inner());
        st.done += 1;
        let elapsed = self.start.elapsed().as_secs_f64();
        let first = self.state_first(st.done);
        if self.plain {
            eprintln!(
                "{}: {}/{} runs done ({}), {} elapsed",
                self.label,
                st.done,
                self.total,
                what(),
                duration(elapsed)
            );
        }
        if !st.estimated && first {
            st.estimated = true;
            let per_run = elapsed / st.done as f64;
            let left = per_run * (self.total - st.done.min(self.total)) as f64;
            self.line(&format!(
                "{}: {} take about {} in all (about {} left, from the first {})",
                self.label,
                crate::check::count(self.total as usize, "run"),
                duration(elapsed + left),
                duration(left),
                st.done
            ));
        }
    }

    /// Whether `done` runs are enough for an estimate: 5 % of the total, at least 2.
    fn state_first(&self, done: u64) -> bool {
        done >= (self.total / 20).max(2).min(self.total)
    }

    /// Removes the bar.
    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}
