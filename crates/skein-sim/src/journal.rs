//! Journals of long studies (`skein faults`, `skein batch`): every finished run is appended to a
//! JSON-lines file next to the output folder, so an interrupted study resumes where it stopped.
//! A run is a pure function of the study's definition and its own key, so a resumed study writes
//! the same bytes as an uninterrupted one.
//!
//! Line 1 is a header: the journal's format, the study kind, the skein version, the base seed and
//! the study's definition (for a fault study the scenario file's text; for a batch the family and
//! case options). Every further line is one run as JSON. A torn last line (the process killed
//! while writing) is dropped on resume. Only a file whose first line is such a header is read or
//! replaced: anything else at the journal's path is never overwritten.

use std::fs;
use std::io::{Read as _, Write as _};
use std::marker::PhantomData;
use std::path::{Path, PathBuf};

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// The journal could not be used.
#[derive(Debug, Error)]
pub enum JournalError {
    /// File-system error at `path`.
    #[error("{path}: {source}")]
    Io {
        /// Where.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The journal belongs to another study (its first line names what differs).
    #[error("{path}: journal of another study ({what} differs); remove it or run without --resume")]
    Mismatch {
        /// Where.
        path: PathBuf,
        /// `study`, `definition`, `seed`, `skein version` or `header`.
        what: &'static str,
    },
    /// A file at the journal's path that is not a skein journal: never overwritten.
    #[error("{path}: exists and is not a skein study journal; refusing to overwrite it (choose another --out)")]
    Foreign {
        /// Where.
        path: PathBuf,
    },
}

/// Format version of the journal. 2: the study kind and a free definition (1 was fault studies
/// only, with the scenario's text).
const FORMAT: u32 = 2;

/// The first line of a journal: what the runs in it are runs of.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct JournalHeader {
    /// Format version of the journal.
    skein_journal: u32,
    /// `faults` or `batch`.
    study: String,
    /// The skein version that flew the runs.
    version: String,
    /// The base seed.
    seed: u64,
    /// What the study is, exactly (a scenario file's text, or a batch's family and options).
    definition: String,
}

/// The first line of a version-1 journal (fault studies before batches had journals): still
/// recognised as skein's own, so that it may be replaced.
#[derive(Deserialize)]
struct HeaderV1 {
    #[allow(dead_code)]
    skein_fault_journal: u32,
}

fn is_ours(first: &str) -> bool {
    serde_json::from_str::<JournalHeader>(first).is_ok() || serde_json::from_str::<HeaderV1>(first).is_ok()
}

/// An append-only record of a study's finished runs of type `R`: `<out>.journal.jsonl` next to
/// the output folder `<out>`. Removed once the report is written.
#[derive(Debug)]
pub struct Journal<R> {
    path: PathBuf,
    file: fs::File,
    rows: PhantomData<fn(&R)>,
}

impl<R: Serialize + DeserializeOwned> Journal<R> {
    /// The journal's path for the output folder `out`.
    pub fn path_for(out: &Path) -> PathBuf {
        let mut name = out.file_name().map(|n| n.to_os_string()).unwrap_or_default();
        name.push(".journal.jsonl");
        out.with_file_name(name)
    }

    /// Opens the journal of the `study` (`"faults"`, `"batch"`) defined by `definition` with
    /// base `seed`, writing to `out`. With `resume`, the runs of an existing journal are returned
    /// (an absent journal is an empty one; a journal of another study, definition, seed or skein
    /// version is an error); without, any existing journal is replaced. Returns the journal, the
    /// runs recovered and the number of unreadable lines dropped.
    pub fn open(
        out: &Path,
        study: &str,
        definition: &str,
        seed: u64,
        resume: bool,
    ) -> Result<(Journal<R>, Vec<R>, usize), JournalError> {
        let path = Self::path_for(out);
        let io = |source| JournalError::Io { path: path.clone(), source };
        let header = JournalHeader {
            skein_journal: FORMAT,
            study: study.to_string(),
            version: env!("CARGO_PKG_VERSION").to_string(),
            seed,
            definition: definition.to_string(),
        };
        let mut rows = Vec::new();
        let mut dropped = 0;
        if path.exists() {
            // Only a journal skein wrote is read or replaced: its first line is a header.
            let ours = fs::File::open(&path)
                .ok()
                .and_then(|f| {
                    let mut first = String::new();
                    std::io::BufRead::read_line(&mut std::io::BufReader::new(f).take(1 << 20), &mut first).ok()?;
                    Some(is_ours(&first))
                })
                .unwrap_or(false);
            if !ours {
                return Err(JournalError::Foreign { path });
            }
        }
        if resume && path.exists() {
            let text = fs::read_to_string(&path).map_err(io)?;
            let mut lines = text.lines();
            let first: JournalHeader = lines
                .next()
                .and_then(|l| serde_json::from_str(l).ok())
                .ok_or(JournalError::Mismatch { path: path.clone(), what: "header" })?;
            let what = if first.skein_journal != header.skein_journal {
                Some("header")
            } else if first.study != header.study {
                Some("study")
            } else if first.version != header.version {
                Some("skein version")
            } else if first.seed != header.seed {
                Some("seed")
            } else if first.definition != header.definition {
                Some("definition")
            } else {
                None
            };
            if let Some(what) = what {
                return Err(JournalError::Mismatch { path: path.clone(), what });
            }
            for l in lines {
                match serde_json::from_str::<R>(l) {
                    Ok(r) => rows.push(r),
                    Err(_) => dropped += 1,
                }
            }
        }
        if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
            fs::create_dir_all(parent).map_err(io)?;
        }
        // Rewrite header and the readable rows through a temporary file, so that a torn line is
        // gone and the journal is never half-replaced.
        let mut text = serde_json::to_string(&header).expect("header serialises") + "\n";
        for r in &rows {
            text.push_str(&serde_json::to_string(r).expect("run serialises"));
            text.push('\n');
        }
        let tmp = path.with_extension(format!("tmp-{}", std::process::id()));
        fs::write(&tmp, text).map_err(|source| JournalError::Io { path: tmp.clone(), source })?;
        fs::rename(&tmp, &path).map_err(io)?;
        let file = fs::OpenOptions::new().append(true).open(&path).map_err(io)?;
        Ok((Journal { path, file, rows: PhantomData }, rows, dropped))
    }

    /// Appends one finished run (one `write` of one whole line).
    pub fn append(&mut self, r: &R) -> Result<(), JournalError> {
        let line = serde_json::to_string(r).expect("run serialises") + "\n";
        self.file.write_all(line.as_bytes()).map_err(|source| JournalError::Io { path: self.path.clone(), source })
    }

    /// Where the journal is.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Removes the journal (after the report was written).
    pub fn remove(self) -> Result<(), JournalError> {
        drop(self.file);
        fs::remove_file(&self.path).map_err(|source| JournalError::Io { path: self.path.clone(), source })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
    struct Row {
        k: u32,
    }

    fn dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("skein-journal-{name}-{}", std::process::id()));
        let _ = fs::remove_dir_all(&d);
        fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn resumes_rows_and_drops_a_torn_line() {
        let d = dir("resume");
        let out = d.join("study");
        let (mut j, rows, _) = Journal::<Row>::open(&out, "batch", "def", 7, false).unwrap();
        assert!(rows.is_empty());
        j.append(&Row { k: 1 }).unwrap();
        j.append(&Row { k: 2 }).unwrap();
        drop(j);
        let p = Journal::<Row>::path_for(&out);
        let mut f = fs::OpenOptions::new().append(true).open(&p).unwrap();
        f.write_all(b"{\"k\": 3").unwrap();
        drop(f);
        let (j, rows, dropped) = Journal::<Row>::open(&out, "batch", "def", 7, true).unwrap();
        assert_eq!(rows, vec![Row { k: 1 }, Row { k: 2 }]);
        assert_eq!(dropped, 1);
        j.remove().unwrap();
        assert!(!p.exists());
        fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn refuses_another_study_and_foreign_files() {
        let d = dir("refuse");
        let out = d.join("study");
        let (j, _, _) = Journal::<Row>::open(&out, "batch", "def", 7, false).unwrap();
        drop(j);
        for (study, def, seed, what) in
            [("faults", "def", 7, "study"), ("batch", "other", 7, "definition"), ("batch", "def", 8, "seed")]
        {
            match Journal::<Row>::open(&out, study, def, seed, true) {
                Err(JournalError::Mismatch { what: w, .. }) => assert_eq!(w, what),
                other => panic!("{study} {def} {seed}: {other:?}"),
            }
        }
        let p = Journal::<Row>::path_for(&out);
        fs::write(&p, "my own notes\n").unwrap();
        assert!(matches!(Journal::<Row>::open(&out, "batch", "def", 7, false), Err(JournalError::Foreign { .. })));
        assert_eq!(fs::read_to_string(&p).unwrap(), "my own notes\n");
        // A version-1 fault journal is skein's own: replaced without --resume.
        fs::write(&p, "{\"skein_fault_journal\":1,\"version\":\"0\",\"seed\":1,\"scenario\":\"x\"}\n").unwrap();
        assert!(Journal::<Row>::open(&out, "faults", "def", 7, false).is_ok());
        fs::remove_dir_all(&d).unwrap();
    }
}
