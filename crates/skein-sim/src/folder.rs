//! Output folders that skein owns, and only those.
//!
//! Every folder skein writes (a run, a batch, a fault study) is built in a hidden temporary
//! sibling `.NAME.tmp-PID` and renamed into place when complete, so a failed or killed run never
//! leaves a half-written folder at `NAME`. The first file written into the temporary folder is
//! the marker [`MARKER`]: a JSON object naming skein, its version, the folder's kind, the writing
//! process and (once complete) every file skein put there. It decides what skein may remove:
//!
//! - an existing `NAME` is replaced only if it is an empty folder or carries a valid marker and
//!   holds nothing but the files the marker lists (a `thesis.tex` put beside them keeps the
//!   whole folder safe: skein refuses and says which file is foreign);
//! - a leftover `.X.tmp-PID` or `.X.old-PID` in the same parent (a run killed between steps) is
//!   removed on the next write there, but only if it carries the marker and its process is gone.
//!
//! A scenario name becomes a folder name through [`folder_name`]: a name, never a path.

use std::fs;
use std::io::{BufWriter, Write as _};
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::output::OutputError;

/// The marker file's name inside every folder skein writes.
pub const MARKER: &str = ".skein-folder";

/// The marker's content.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Marker {
    /// Marker format version (1).
    pub skein_folder: u32,
    /// skein's version that wrote the folder.
    pub version: String,
    /// "run", "batch" or "faults".
    pub kind: String,
    /// The writing process.
    pub pid: u32,
    /// Every file skein wrote into the folder (empty while it is being written).
    pub files: Vec<String>,
}

impl Marker {
    /// The marker of `dir`, if it holds a readable one of this format.
    pub fn read(dir: &Path) -> Option<Marker> {
        let text = fs::read_to_string(dir.join(MARKER)).ok()?;
        // A marker is small; anything large is not ours.
        if text.len() > 1 << 20 {
            return None;
        }
        serde_json::from_str::<Marker>(&text).ok().filter(|m| m.skein_folder == 1)
    }
}

/// A folder name from a scenario name: letters, digits, `-`, `_` and `.` are kept, anything
/// else (a `/`, `\`, `:`, space or control character) becomes `_`; leading dots are dropped (no
/// hidden folders, no `..`); at most 100 characters; an empty result is `run`.
pub fn folder_name(name: &str) -> String {
    let mapped: String =
        name.chars().map(|c| if c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.') { c } else { '_' }).collect();
    let trimmed: String = mapped.trim_start_matches('.').chars().take(100).collect();
    if trimmed.is_empty() {
        "run".into()
    } else {
        trimmed
    }
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> OutputError + '_ {
    move |source| OutputError::Io { path: path.to_path_buf(), source }
}

/// Why an existing path may not be replaced, or `None` if it may.
fn not_replaceable(out: &Path) -> Option<String> {
    if !out.exists() {
        return None;
    }
    if !out.is_dir() {
        return Some("exists and is not a folder".into());
    }
    let Ok(entries) = fs::read_dir(out) else {
        return Some("cannot be listed".into());
    };
    let names: Vec<String> =
        entries.filter_map(|e| e.ok()).map(|e| e.file_name().to_string_lossy().into_owned()).collect();
    if names.is_empty() {
        return None;
    }
    let Some(marker) = Marker::read(out) else {
        return Some(format!("is not a folder skein wrote (no valid {MARKER} marker)"));
    };
    let foreign: Vec<&String> = names.iter().filter(|n| n.as_str() != MARKER && !marker.files.contains(n)).collect();
    match foreign.as_slice() {
        [] => None,
        [one] => Some(format!("holds {one:?}, which skein did not write")),
        [one, rest @ ..] => Some(format!("holds {one:?} and {} more files skein did not write", rest.len())),
    }
}

/// Checks, before a run, that `out` can receive a folder: it has a name and is either absent,
/// an empty folder, or a folder skein wrote that holds only skein's files.
pub fn check_out_path(out: &Path) -> Result<(), OutputError> {
    if out.file_name().is_none() {
        return Err(OutputError::BadPath(out.to_path_buf()));
    }
    match not_replaceable(out) {
        None => Ok(()),
        Some(why) => Err(OutputError::NotOurs { path: out.to_path_buf(), why }),
    }
}

/// Whether process `pid` is gone. On Linux by /proc; elsewhere a folder counts as dead when it
/// was last modified more than a day ago.
fn process_gone(pid: u32, dir: &Path) -> bool {
    if pid == std::process::id() {
        return false;
    }
    if Path::new("/proc/self").exists() {
        return !Path::new("/proc").join(pid.to_string()).exists();
    }
    fs::metadata(dir)
        .and_then(|m| m.modified())
        .ok()
        .and_then(|t| t.elapsed().ok())
        .is_some_and(|age| age.as_secs() > 86_400)
}

/// Removes the leftover temporary folders of dead skein processes in `parent`; returns them.
pub fn clean_leftovers(parent: &Path) -> Vec<PathBuf> {
    let Ok(entries) = fs::read_dir(parent) else {
        return Vec::new();
    };
    let mut removed = Vec::new();
    for e in entries.filter_map(|e| e.ok()) {
        let name = e.file_name().to_string_lossy().into_owned();
        let Some(pid) = leftover_pid(&name) else { continue };
        let path = e.path();
        if !path.is_dir() {
            continue;
        }
        let Some(marker) = Marker::read(&path) else { continue };
        if marker.pid == pid && process_gone(pid, &path) && fs::remove_dir_all(&path).is_ok() {
            removed.push(path);
        }
    }
    removed.sort();
    removed
}

/// The PID in a temporary folder's name `.X.tmp-PID` or `.X.old-PID`.
fn leftover_pid(name: &str) -> Option<u32> {
    let rest = name.strip_prefix('.')?;
    let (_, tail) = rest.rsplit_once(".tmp-").or_else(|| rest.rsplit_once(".old-"))?;
    tail.parse().ok()
}

/// A folder being written: files go into its temporary sibling until [`OwnedFolder::commit`].
/// Dropped without a commit, the temporary folder is removed.
#[derive(Debug)]
pub struct OwnedFolder {
    out: PathBuf,
    parent: PathBuf,
    name: String,
    tmp: PathBuf,
    kind: String,
    committed: bool,
    cleaned: Vec<PathBuf>,
}

impl OwnedFolder {
    /// Starts writing the folder `out` of `kind` ("run", "batch", "faults"): checks that `out`
    /// may be replaced, removes dead runs' leftovers in its parent, and creates the temporary
    /// folder with its marker.
    pub fn create(out: &Path, kind: &str) -> Result<Self, OutputError> {
        check_out_path(out)?;
        let name =
            out.file_name().ok_or_else(|| OutputError::BadPath(out.to_path_buf()))?.to_string_lossy().into_owned();
        let parent = match out.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        fs::create_dir_all(&parent).map_err(io(&parent))?;
        let cleaned = clean_leftovers(&parent);
        let tmp = parent.join(format!(".{name}.tmp-{}", std::process::id()));
        if tmp.exists() {
            // Our own PID's folder: an earlier folder of this process that failed.
            if Marker::read(&tmp).is_none() {
                return Err(OutputError::NotOurs { path: tmp, why: format!("exists without a {MARKER} marker") });
            }
            fs::remove_dir_all(&tmp).map_err(io(&tmp))?;
        }
        fs::create_dir(&tmp).map_err(io(&tmp))?;
        let folder = Self { out: out.to_path_buf(), parent, name, tmp, kind: kind.into(), committed: false, cleaned };
        folder.write_marker(Vec::new())?;
        Ok(folder)
    }

    fn write_marker(&self, files: Vec<String>) -> Result<(), OutputError> {
        let m = Marker {
            skein_folder: 1,
            version: env!("CARGO_PKG_VERSION").into(),
            kind: self.kind.clone(),
            pid: std::process::id(),
            files,
        };
        let p = self.tmp.join(MARKER);
        let text = serde_json::to_string(&m).map_err(|e| OutputError::Io { path: p.clone(), source: e.into() })?;
        fs::write(&p, text + "\n").map_err(io(&p))
    }

    /// The temporary folder files are written into.
    pub fn dir(&self) -> &Path {
        &self.tmp
    }

    /// The final path.
    pub fn out(&self) -> &Path {
        &self.out
    }

    /// Leftovers of dead runs removed when this folder was created.
    pub fn cleaned(&self) -> &[PathBuf] {
        &self.cleaned
    }

    /// Writes one text file.
    pub fn write(&self, file: &str, text: &str) -> Result<(), OutputError> {
        let p = self.tmp.join(file);
        fs::write(&p, text).map_err(io(&p))
    }

    /// Opens one file for streaming.
    pub fn create_file(&self, file: &str) -> Result<BufWriter<fs::File>, OutputError> {
        let p = self.tmp.join(file);
        fs::File::create(&p).map(|f| BufWriter::with_capacity(1 << 16, f)).map_err(io(&p))
    }

    /// Completes the folder: the marker lists every file, and the folder is renamed into place
    /// (an existing folder at the path, checked again now, is replaced).
    pub fn commit(mut self) -> Result<(), OutputError> {
        let mut files: Vec<String> = fs::read_dir(&self.tmp)
            .map_err(io(&self.tmp))?
            .filter_map(|e| e.ok())
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|n| n != MARKER)
            .collect();
        files.sort();
        self.write_marker(files)?;
        // Someone may have put a file into the old folder during the run.
        check_out_path(&self.out)?;
        if self.out.exists() {
            let old = self.parent.join(format!(".{}.old-{}", self.name, std::process::id()));
            fs::rename(&self.out, &old).map_err(io(&self.out))?;
            fs::rename(&self.tmp, &self.out).map_err(io(&self.out))?;
            let _ = fs::remove_dir_all(&old);
        } else {
            fs::rename(&self.tmp, &self.out).map_err(io(&self.out))?;
        }
        self.committed = true;
        Ok(())
    }
}

impl Drop for OwnedFolder {
    fn drop(&mut self) {
        if !self.committed {
            let _ = fs::remove_dir_all(&self.tmp);
        }
    }
}

/// Flushes a streamed file, naming it on error.
pub(crate) fn finish_file(mut w: BufWriter<fs::File>, path: &Path) -> Result<(), OutputError> {
    w.flush().map_err(io(path))?;
    w.into_inner()
        .map_err(|e| OutputError::Io { path: path.to_path_buf(), source: e.into_error() })?
        .sync_all()
        .map_err(io(path))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("skein-folder-{name}-{}", std::process::id()));
        let _ = fs::remove_dir_all(&d);
        fs::create_dir_all(&d).unwrap();
        d
    }

    fn write_run(out: &Path, files: &[&str]) {
        let f = OwnedFolder::create(out, "run").unwrap();
        for n in files {
            f.write(n, "x").unwrap();
        }
        f.commit().unwrap();
    }

    #[test]
    fn names_are_names_not_paths() {
        assert_eq!(folder_name("paper"), "paper");
        assert_eq!(folder_name("/abs/path"), "_abs_path");
        assert_eq!(folder_name("../../x"), "_.._x");
        assert_eq!(folder_name(".."), "run");
        assert_eq!(folder_name(""), "run");
        assert_eq!(folder_name("a b:c\\d\n"), "a_b_c_d_");
        assert_eq!(folder_name(&"n".repeat(10_000)).len(), 100);
        assert_eq!(folder_name("forêt"), "for_t");
    }

    #[test]
    fn a_foreign_file_beside_run_files_is_never_deleted() {
        let d = scratch("foreign");
        let out = d.join("paper");
        // A folder that merely looks like a run folder.
        fs::create_dir_all(&out).unwrap();
        for n in ["summary.json", "trajectory.csv", "thesis.tex"] {
            fs::write(out.join(n), "mine").unwrap();
        }
        let e = OwnedFolder::create(&out, "run").unwrap_err();
        assert!(e.to_string().contains("no valid .skein-folder marker"), "{e}");
        assert_eq!(fs::read_to_string(out.join("thesis.tex")).unwrap(), "mine");
        // A real run folder with a foreign file added afterwards.
        let out2 = d.join("run2");
        write_run(&out2, &["summary.json", "trajectory.csv"]);
        fs::write(out2.join("thesis.tex"), "mine").unwrap();
        let e = OwnedFolder::create(&out2, "run").unwrap_err();
        assert!(e.to_string().contains("\"thesis.tex\", which skein did not write"), "{e}");
        assert_eq!(fs::read_to_string(out2.join("thesis.tex")).unwrap(), "mine");
        let _ = fs::remove_dir_all(&d);
    }

    #[test]
    fn a_folder_skein_wrote_is_replaced_whole_and_a_failed_write_leaves_the_old_one() {
        let d = scratch("replace");
        let out = d.join("run");
        write_run(&out, &["a.csv", "b.json"]);
        write_run(&out, &["c.csv"]);
        let mut names: Vec<String> =
            fs::read_dir(&out).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into()).collect();
        names.sort();
        assert_eq!(names, [MARKER, "c.csv"]);
        // Dropped without a commit: nothing changes, nothing is left behind.
        {
            let f = OwnedFolder::create(&out, "run").unwrap();
            f.write("half.csv", "x").unwrap();
        }
        assert!(out.join("c.csv").exists() && !out.join("half.csv").exists());
        let left: Vec<String> =
            fs::read_dir(&d).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into()).collect();
        assert_eq!(left, ["run"]);
        // An empty folder may be used; a file may not.
        let empty = d.join("empty");
        fs::create_dir(&empty).unwrap();
        write_run(&empty, &["x"]);
        fs::write(d.join("file"), "mine").unwrap();
        assert!(OwnedFolder::create(&d.join("file"), "run").is_err());
        let _ = fs::remove_dir_all(&d);
    }

    #[test]
    fn leftovers_of_dead_runs_are_removed_and_nothing_else() {
        let d = scratch("leftovers");
        // A dead run's temporary folder (PID 4 000 000 000 is never alive) with our marker.
        let dead = d.join(".paper.tmp-4000000000");
        fs::create_dir(&dead).unwrap();
        let m = Marker { skein_folder: 1, version: "0".into(), kind: "run".into(), pid: 4_000_000_000, files: vec![] };
        fs::write(dead.join(MARKER), serde_json::to_string(&m).unwrap()).unwrap();
        fs::write(dead.join("trajectory.csv"), "t\n").unwrap();
        // Look-alikes that are not skein's: no marker, or a marker of another PID, or alive.
        let foreign = d.join(".notes.tmp-4000000001");
        fs::create_dir(&foreign).unwrap();
        fs::write(foreign.join("x"), "mine").unwrap();
        let other = d.join(".x.old-4000000002");
        fs::create_dir(&other).unwrap();
        fs::write(other.join(MARKER), serde_json::to_string(&m).unwrap()).unwrap();
        let alive = d.join(format!(".y.tmp-{}", std::process::id()));
        fs::create_dir(&alive).unwrap();
        let mine = Marker { pid: std::process::id(), ..m.clone() };
        fs::write(alive.join(MARKER), serde_json::to_string(&mine).unwrap()).unwrap();
        let f = OwnedFolder::create(&d.join("paper"), "run").unwrap();
        assert_eq!(f.cleaned(), std::slice::from_ref(&dead));
        drop(f);
        assert!(!dead.exists() && foreign.join("x").exists() && other.exists() && alive.exists());
        let _ = fs::remove_dir_all(&d);
    }
}
