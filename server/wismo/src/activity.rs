//! What the sessions of this server process did: firing and success counts per rule, and the
//! session journal written beside the server's recording (`<recording>.json`).
//!
//! Plan and instruction sessions each run on an OS thread of their own for their whole life
//! ([`crate::plans`], [`crate::teach_api`]). After every step that thread reports its session
//! here ([`plan_published`], [`teach_published`]); the report holds the session's cumulative
//! counts and replaces the one before it, so the thread is the session's key and nothing is
//! counted twice.
//!
//! The journal says which world a recording shows, which plans ran in it and how each ended.
//! It is written when the server starts ([`begin`]), whenever a session's state changes, and at
//! a clean shutdown ([`end`]), each time atomically. A journal without an end time belongs to a
//! server that did not shut down cleanly: its recording is listed as interrupted.
//!
//! Counts and journals are per process: routers built in the same process (tests) share them.

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};
use std::sync::{LazyLock, Mutex, MutexGuard, PoisonError};
use std::thread::ThreadId;

use serde::{Deserialize, Serialize};
use wismo_cell::ActionLevel;
use wismo_planning::{InstructionSession, RuleStats, Session};
use wismo_robot::Operation;
use wismo_viz::VizHandle;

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
    /// The plan and instruction sessions, in the order they started.
    #[serde(default)]
    pub sessions: Vec<JournalEntry>,
}

/// One session in a [`Journal`].
#[derive(Clone, Debug, Default, Deserialize, Serialize)]
pub struct JournalEntry {
    /// `plan` or `teach`.
    pub kind: String,
    /// The instruction log's name (`teach` only).
    #[serde(default)]
    pub log: Option<String>,
    /// The operations, `put, probe_1, freezer` each.
    pub plan: Vec<String>,
    /// The last state the session reported (`completed`, `needs_instruction`, `asking`, …).
    pub state: String,
    /// When it started, UTC.
    pub started: String,
}

#[derive(Default)]
struct Registry {
    counts: HashMap<ThreadId, BTreeMap<String, RuleStats>>,
    journals: BTreeMap<PathBuf, Open>,
    /// Instruction sessions of this process by log name: their latest state.
    teach_states: BTreeMap<String, String>,
}

/// A journal being kept, with the session thread of each entry.
struct Open {
    journal: Journal,
    threads: Vec<ThreadId>,
}

fn registry() -> MutexGuard<'static, Registry> {
    static REGISTRY: LazyLock<Mutex<Registry>> = LazyLock::new(Mutex::default);
    // Every change is a whole-entry replacement; a panic elsewhere cannot leave it half-done.
    REGISTRY.lock().unwrap_or_else(PoisonError::into_inner)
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

/// Starts the journal of a server run recording to `recording`.
pub fn begin(recording: &Path, session: &str, world: &str) -> anyhow::Result<()> {
    let mut r = registry();
    let open = Open {
        journal: Journal {
            session: session.to_owned(),
            world: world.to_owned(),
            started: crate::session::utc_now_text(),
            ..Journal::default()
        },
        threads: Vec::new(),
    };
    write(recording, &open.journal)?;
    r.journals.insert(recording.to_path_buf(), open);
    Ok(())
}

/// Marks the server run recording to `recording` as ended cleanly.
pub fn end(recording: &Path) -> anyhow::Result<()> {
    let mut r = registry();
    let Some(open) = r.journals.get_mut(recording) else {
        return Ok(());
    };
    open.journal.ended = Some(crate::session::utc_now_text());
    write(recording, &open.journal)
}

fn write(recording: &Path, journal: &Journal) -> anyhow::Result<()> {
    let mut text = serde_json::to_string_pretty(journal)?;
    text.push('\n');
    crate::persist::write_atomically(&journal_path(recording), text.as_bytes())
}

fn plan_lines(plan: &[Operation]) -> Vec<String> {
    plan.iter()
        .map(|o| format!("{}, {}, {}", o.operator, o.gripped, o.target))
        .collect()
}

/// Called by a plan session's thread after every step.
pub fn plan_published<A: ActionLevel>(viz: &VizHandle, session: &Session<A>) {
    report(
        viz,
        session.rule_stats(),
        "plan",
        None,
        session.plan(),
        session.status().name(),
    );
}

/// Called by an instruction session's thread after every command; `log` is its log's name.
pub fn teach_published<A: ActionLevel>(viz: &VizHandle, log: &str, s: &InstructionSession<A>) {
    registry()
        .teach_states
        .insert(log.to_owned(), s.state().name().to_owned());
    report(
        viz,
        s.session().rule_stats(),
        "teach",
        Some(log),
        s.session().plan(),
        s.state().name(),
    );
}

fn report(
    viz: &VizHandle,
    stats: &BTreeMap<String, RuleStats>,
    kind: &str,
    log: Option<&str>,
    plan: &[Operation],
    state: &str,
) {
    let thread = std::thread::current().id();
    let mut r = registry();
    // A session that has fired nothing adds nothing (it may still be on a setup thread).
    if !stats.is_empty() {
        r.counts.insert(thread, stats.clone());
    }
    let Some(recording) = viz.recording_path() else {
        return;
    };
    let Some(open) = r.journals.get_mut(recording) else {
        return;
    };
    let i = match log {
        // An instruction session publishes its first snapshot from the thread that set it up.
        Some(log) => open
            .journal
            .sessions
            .iter()
            .position(|e| e.log.as_deref() == Some(log)),
        None => open.threads.iter().position(|t| *t == thread),
    };
    let changed = match i {
        Some(i) => {
            let entry = &mut open.journal.sessions[i];
            open.threads[i] = thread;
            let changed = entry.state != state;
            entry.state = state.to_owned();
            changed
        }
        None => {
            open.journal.sessions.push(JournalEntry {
                kind: kind.to_owned(),
                log: log.map(str::to_owned),
                plan: plan_lines(plan),
                state: state.to_owned(),
                started: crate::session::utc_now_text(),
            });
            open.threads.push(thread);
            true
        }
    };
    if changed && let Err(e) = write(recording, &open.journal) {
        tracing::warn!("cannot write the session journal: {e:#}");
    }
}

/// Firings and successes per rule, summed over every session of this process.
pub fn rule_totals() -> BTreeMap<String, RuleStats> {
    let r = registry();
    let mut out: BTreeMap<String, RuleStats> = BTreeMap::new();
    for stats in r.counts.values() {
        for (rule, s) in stats {
            let t = out.entry(rule.clone()).or_default();
            t.fired += s.fired;
            t.succeeded += s.succeeded;
        }
    }
    out
}

/// The latest state of the instruction session writing the log `name`, if this process runs it.
pub fn teach_state(name: &str) -> Option<String> {
    registry().teach_states.get(name).cloned()
}

/// The journal kept for `recording` by this process, if any (it is also on disk).
pub fn live_journal(recording: &Path) -> Option<Journal> {
    registry()
        .journals
        .get(recording)
        .map(|o| o.journal.clone())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stats(fired: u64, succeeded: u64) -> BTreeMap<String, RuleStats> {
        BTreeMap::from([("counted_rule".to_owned(), RuleStats { fired, succeeded })])
    }

    #[test]
    fn each_session_counts_once_and_sessions_add_up() {
        let viz = VizHandle::disabled();
        let session = |reports: Vec<(u64, u64)>| {
            let viz = viz.clone();
            std::thread::spawn(move || {
                for (f, s) in reports {
                    report(&viz, &stats(f, s), "plan", None, &[], "paused");
                }
            })
            .join()
            .unwrap();
        };
        // Cumulative reports of one session replace each other; two sessions add up.
        session(vec![(1, 0), (3, 1), (4, 1)]);
        session(vec![(2, 2)]);
        let t = rule_totals()["counted_rule"];
        assert_eq!((t.fired, t.succeeded), (6, 3));
    }
}
