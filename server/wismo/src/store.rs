//! The recordings folder of a server: every session's instruction log (the durable record,
//! `<session name>.log`), the server run's `.rrd`, and the run's journal `<recording>.json`
//! (world, the sessions it ran and how each ended, the end time of a clean shutdown).
//!
//! The journal is written when the server starts, whenever a session's state changes, and at a
//! clean shutdown, each time atomically. A journal without an end time belongs to a server that
//! did not shut down cleanly: its recording is listed as interrupted.

use std::path::{Path, PathBuf};
use std::sync::{Mutex, PoisonError};

use serde::{Deserialize, Serialize};
use wismo_planning::Record;

use crate::persist::InstructionLog;

/// The journal of one server run, stored as `<recording stem>.json`.
#[derive(Clone, Debug, Default, Deserialize, Serialize)]
pub struct Journal {
    /// The server session id (the recording's name).
    pub session: String,
    /// The world the server ran.
    pub world: String,
    /// When the server started, UTC.
    pub started: String,
    /// When it shut down cleanly, UTC; absent if it did not (crash, kill).
    #[serde(default)]
    pub ended: Option<String>,
    /// The sessions, in the order they started.
    #[serde(default)]
    pub sessions: Vec<JournalEntry>,
}

/// One session in a [`Journal`].
#[derive(Clone, Debug, Default, Deserialize, Serialize, utoipa::ToSchema)]
pub struct JournalEntry {
    /// `session` (older journals: `plan` or `teach`).
    pub kind: String,
    /// The instruction log's name.
    #[serde(default)]
    pub log: Option<String>,
    /// The operations, `put, probe_1, freezer` each.
    pub plan: Vec<String>,
    /// The last state the session reported (`completed`, `needs_instruction`, …).
    pub state: String,
    /// When it started, UTC.
    pub started: String,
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
