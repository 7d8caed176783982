//! The recordings folder of a server: every session's instruction log (the durable record,
//! `<session name>.log`), every session's own Rerun recordings (below) each with its summary
//! (`<file stem>.summary.json`) (operations and their start times, actions,
//! questions, faults, replans, duration), the server run's `.rrd` (the world and the table
//! boxes), and the run's journal `<recording>.json` (world, the sessions it ran and how each
//! ended, the end time of a clean shutdown).
//!
//! A session's recordings are derived: written live while the session runs
//! (`<session name>.live.rrd`; a resumed session records its whole history again, since the
//! resume replays the log on its cell, into `<session name>.live-2.rrd` and so on), or
//! re-created from its log by replay (`<session name>.rrd`). No file is ever overwritten.
//!
//! The journal is written when the server starts, whenever a session's state changes, and at a
//! clean shutdown, each time atomically. A journal without an end time belongs to a server that
//! did not shut down cleanly: its recording is listed as interrupted.

use std::path::{Path, PathBuf};
use std::sync::{Mutex, PoisonError};

use wismo_planning::Record;

use crate::persist::InstructionLog;
use crate::wire::{Journal, JournalEntry, RecordingSummary};

/// Where the summary of the recording `<name>.rrd` is kept.
pub fn summary_path(rrd: &Path) -> PathBuf {
    rrd.with_extension("summary.json")
}

/// Writes a recording's summary beside it (atomically).
pub fn write_summary(rrd: &Path, summary: &RecordingSummary) -> anyhow::Result<()> {
    let mut text = serde_json::to_string_pretty(summary)?;
    text.push('\n');
    crate::persist::write_atomically(&summary_path(rrd), text.as_bytes())
}

/// Reads the summary of the recording `rrd`, if there is one.
pub fn read_summary(rrd: &Path) -> Option<RecordingSummary> {
    let text = std::fs::read_to_string(summary_path(rrd)).ok()?;
    serde_json::from_str(&text).ok()
}

/// The `k`-th (from 1) live recording file of session `name`.
pub fn live_file(name: &str, k: usize) -> String {
    if k <= 1 {
        format!("{name}.live.rrd")
    } else {
        format!("{name}.live-{k}.rrd")
    }
}

/// The session a live recording file belongs to, and its number: `X.live.rrd` → `(X, 1)`,
/// `X.live-3.rrd` → `(X, 3)`.
pub fn live_file_session(file: &str) -> Option<(&str, usize)> {
    let stem = file.strip_suffix(".rrd")?;
    let (name, live) = stem.rsplit_once('.')?;
    let k = match live.strip_prefix("live") {
        Some("") => 1,
        Some(rest) => rest.strip_prefix('-')?.parse().ok().filter(|k| *k >= 2)?,
        None => return None,
    };
    check_name(name).ok().map(|n| (n, k))
}

/// The live recording files of session `name` in `dir`, in the order they were written.
pub fn live_files(dir: &Path, name: &str) -> Vec<PathBuf> {
    let mut found: Vec<(usize, PathBuf)> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| {
            let file = e.file_name().to_string_lossy().into_owned();
            let (n, k) = live_file_session(&file)?;
            (n == name).then(|| (k, e.path()))
        })
        .collect();
    found.sort();
    found.into_iter().map(|(_, p)| p).collect()
}

/// A name of a recording or session: 1–128 letters, digits, `-` and `_`, not starting with
/// `-` (so it stays inside the folder).
pub fn check_name(name: &str) -> Result<&str, crate::error::AppError> {
    let ok = !name.is_empty()
        && name.len() <= 128
        && !name.starts_with('-')
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_');
    if ok {
        Ok(name)
    } else {
        Err(crate::error::AppError::BadRequest(format!(
            "bad recording name {name:?}: letters, digits, `-` and `_` only"
        )))
    }
}

/// Where the journal of `recording` (`<name>.rrd`) is kept.
pub fn journal_path(recording: &Path) -> PathBuf {
    recording.with_extension("json")
}

/// Reads a journal file.
pub fn read_journal(path: &Path) -> Option<Journal> {
    let text = std::fs::read_to_string(path).ok()?;
    serde_json::from_str(&text).ok()
}

/// The recordings folder of a server.
pub struct Store {
    dir: PathBuf,
    recording: Option<PathBuf>,
    journal: Mutex<Option<Journal>>,
}

impl Store {
    /// The store of a server writing its logs to `dir` and its recording to `recording` (none:
    /// no journal either). Starts the journal.
    pub fn open(
        dir: PathBuf,
        recording: Option<PathBuf>,
        server_session: &str,
        world: &str,
    ) -> anyhow::Result<Store> {
        let journal = recording.as_ref().map(|_| Journal {
            session: server_session.to_owned(),
            world: world.to_owned(),
            started: crate::session_id::utc_now_text(),
            ..Journal::default()
        });
        let store = Store {
            dir,
            recording,
            journal: Mutex::new(journal),
        };
        store.write_journal()?;
        Ok(store)
    }

    /// The recordings folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The server run's recording, if it writes one.
    pub fn recording(&self) -> Option<&Path> {
        self.recording.as_deref()
    }

    /// A new instruction log `<name>.log`; never an existing file.
    pub fn create_log(&self, name: &str) -> anyhow::Result<InstructionLog> {
        InstructionLog::create(&self.dir, name)
    }

    /// The log of session `name`, if it exists.
    pub fn log_path(&self, name: &str) -> PathBuf {
        self.dir.join(format!("{name}.log"))
    }

    /// The file session `name` records into live, if this server writes recordings: the first
    /// free of `<name>.live.rrd`, `<name>.live-2.rrd`, … (a resumed session's run records its
    /// whole history again into a file of its own), reserved (created empty). Earlier files are
    /// never touched; `<name>.rrd` stays for the recording re-created from the log.
    pub fn session_recording(&self, name: &str) -> anyhow::Result<Option<PathBuf>> {
        if self.recording.is_none() {
            return Ok(None);
        }
        check_name(name).map_err(|e| anyhow::anyhow!("{e}"))?;
        for k in 1..1000 {
            let path = self.dir.join(live_file(name, k));
            match std::fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(&path)
            {
                Ok(_) => return Ok(Some(path)),
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
                Err(e) => anyhow::bail!("cannot create {}: {e}", path.display()),
            }
        }
        anyhow::bail!("no free recording name for session {name}")
    }

    /// Reopens an interrupted session's log for appending, with its records.
    pub fn reopen_log(&self, name: &str) -> anyhow::Result<(InstructionLog, Vec<Record>)> {
        InstructionLog::reopen(&self.log_path(name))
    }

    /// The logs whose session never finished, sorted by name.
    pub fn interrupted(&self) -> Vec<PathBuf> {
        crate::persist::interrupted_sessions(&self.dir)
    }

    /// Records a session's state in the journal (the entry is created at its first report).
    pub fn session_state(&self, log: &str, plan: &[String], state: &str) {
        let mut guard = self.journal.lock().unwrap_or_else(PoisonError::into_inner);
        let Some(journal) = guard.as_mut() else {
            return;
        };
        let changed = match journal
            .sessions
            .iter_mut()
            .find(|e| e.log.as_deref() == Some(log))
        {
            Some(e) if e.state == state => false,
            Some(e) => {
                e.state = state.to_owned();
                true
            }
            None => {
                journal.sessions.push(JournalEntry {
                    kind: "session".into(),
                    log: Some(log.to_owned()),
                    plan: plan.to_vec(),
                    state: state.to_owned(),
                    started: crate::session_id::utc_now_text(),
                });
                true
            }
        };
        drop(guard);
        if changed && let Err(e) = self.write_journal() {
            tracing::warn!("cannot write the session journal: {e:#}");
        }
    }

    /// Marks the server run as ended cleanly.
    pub fn end(&self) -> anyhow::Result<()> {
        if let Some(j) = self
            .journal
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .as_mut()
        {
            j.ended = Some(crate::session_id::utc_now_text());
        }
        self.write_journal()
    }

    /// The journal as kept now.
    pub fn live_journal(&self) -> Option<Journal> {
        self.journal
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .clone()
    }

    fn write_journal(&self) -> anyhow::Result<()> {
        let (Some(recording), Some(journal)) = (&self.recording, self.live_journal()) else {
            return Ok(());
        };
        let mut text = serde_json::to_string_pretty(&journal)?;
        text.push('\n');
        crate::persist::write_atomically(&journal_path(recording), text.as_bytes())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn live_files_name_their_session_and_number() {
        assert_eq!(live_file("s-1", 1), "s-1.live.rrd");
        assert_eq!(live_file("s-1", 3), "s-1.live-3.rrd");
        assert_eq!(live_file_session("s-1.live.rrd"), Some(("s-1", 1)));
        assert_eq!(live_file_session("s-1.live-3.rrd"), Some(("s-1", 3)));
        for bad in [
            "s-1.rrd",
            "s-1.live-1.rrd",
            "s-1.live-x.rrd",
            "../a.live.rrd",
            ".live.rrd",
        ] {
            assert_eq!(live_file_session(bad), None, "{bad}");
        }
        assert_eq!(
            summary_path(Path::new("d/s-1.live.rrd")),
            Path::new("d/s-1.live.summary.json")
        );
    }
}
