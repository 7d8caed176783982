//! Replaying an instruction log on a fresh simulated cell: a session's recording re-created
//! from its log, and its demonstrations (for the substrategy graph).
//!
//! The log is the durable record; everything else is derived from it. The replay drives an
//! [`InstructionSession::resume`] through the logged operator inputs (the cycle and the
//! simulated cell are deterministic, so every step repeats and the resumed session checks each
//! step against the log) on a cell that records into the session's recording through the same path as a live
//! session ([`crate::session::RecordedCell`]: the arm at every control step, every gross
//! motion's c-space at its start, every sensor batch, the cycle's events as the text log).
//!
//! The rule base is the one the session started from: its rule set's hand-written files (the
//! log's `rule_set` record; the teaching rule set for older logs) and the learned rules some
//! earlier session's demonstration produced. Rules learned in this session or later are left
//! out, so that the replay asks where the session asked.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use wismo_cell::{CellConfig, SimulatedCell};
use wismo_planning::{Caps, Demonstration, InstructionSession, Library, Record};
use wismo_robot::World;
use wismo_viz::SessionViz;

use crate::error::AppError;
use crate::library::LibraryVersion;
use crate::session::RecordedCell;

/// Substrategy graphs of the logs replayed so far, by log file and its length (logs only
/// grow), as the rules page shows them.
/// Each graph comes with its demonstration (where a running session stands in it).
pub type GraphCache =
    BTreeMap<(PathBuf, u64), Vec<(crate::wire::GraphDto, Arc<wismo_planning::Demonstration>)>>;

/// A fresh cell for `world`, recording into `viz` (a disabled recording logs nothing).
fn recording_cell(world: &Arc<World>, viz: SessionViz) -> Result<RecordedCell, AppError> {
    let cell = SimulatedCell::new(world, CellConfig::default())
        .map_err(|e| AppError::Internal(anyhow::anyhow!("simulated cell: {e}")))?;
    Ok(RecordedCell::new(cell, world, viz, None))
}

/// The session part of a demonstration id or log name, split into its start time and the
/// session's number (`session-20261217-074240-s3` → `("20261217-074240", 3)`; older logs are
/// named `…-teach-3`), to order sessions.
fn session_order(name: &str) -> Option<(String, u64)> {
    let rest = name.strip_prefix("session-")?;
    let (time, n) = rest
        .split_once("-teach-")
        .or_else(|| rest.rsplit_once("-s"))?;
    Some((time.to_owned(), n.parse().ok()?))
}

/// The learned rules a session started from: those with a demonstration from an earlier
/// session.
fn library_before(library: &Library, session: &str) -> Library {
    let Some(this) = session_order(session) else {
        return Library::new();
    };
    library.filtered(|r| {
        r.provenance.iter().any(|p| {
            let s = p.demonstration.split('/').next().unwrap_or_default();
            session_order(s).is_some_and(|o| o < this)
        })
    })
}

/// Replays the instruction log `records` of session `session` on a fresh cell recording into
/// `viz`, with the server's library as it is now. The replayed session's events are in the
/// recording's text log (through [`crate::session::log_event`], as live).
pub fn replay(
    world: &Arc<World>,
    records: &[Record],
    library: &LibraryVersion,
    viz: SessionViz,
) -> Result<InstructionSession<RecordedCell>, AppError> {
    let Some(Record::Started {
        session,
        world: logged_world,
        ..
    }) = records.first()
    else {
        return Err(AppError::Unprocessable(
            "the log does not start with a `started` record".into(),
        ));
    };
    if logged_world != world.name() {
        return Err(AppError::Unprocessable(format!(
            "the log is of world `{logged_world}`; this server runs `{}`",
            world.name()
        )));
    }
    let names: Vec<String> = wismo_planning::rule_set_of(records).unwrap_or_else(|| {
        crate::library::TEACHING_RULES
            .iter()
            .map(|s| (*s).to_owned())
            .collect()
    });
    let base: Vec<(String, String)> = library
        .handwritten
        .iter()
        .filter(|(n, _)| {
            names.iter().any(|want| {
                let want = want.trim_end_matches('/');
                n == want || n.starts_with(&format!("{want}/"))
            })
        })
        .cloned()
        .collect();
    let learned = if names.iter().any(|n| n == crate::library::LEARNED) {
        library_before(&library.learned, session)
    } else {
        Library::new()
    };
    let cell = recording_cell(world, viz)?;
    let mut s = InstructionSession::resume(
        world.clone(),
        base,
        learned,
        &library.operators,
        cell,
        Caps::default(),
        records,
    )
    .map_err(|e| AppError::Unprocessable(format!("the log cannot be replayed: {e}")))?;
    // The inputs are replayed; what the session did after the last one (the rules running on
    // to the end, or the abort) is not an input. Do it the same way.
    if let Some(Record::Finished { status }) = records.last()
        && !s.state().is_final()
    {
        // Whoever drove it last; a session nobody controlled was driven by its REST client.
        let who = s
            .controller()
            .map(str::to_owned)
            .or_else(|| {
                records.iter().rev().find_map(|r| match r {
                    Record::Control {
                        operator,
                        taken: true,
                    } => Some(operator.clone()),
                    _ => None,
                })
            })
            .unwrap_or_else(|| "api".to_owned());
        if s.controller().is_none() && who != "api" {
            let _ = s.take_control(&who);
        }
        let done = if status == "aborted" {
            s.abort(&who)
        } else {
            s.run(&who).map(|_| ())
        };
        done.map_err(|e| {
            AppError::Unprocessable(format!("the log cannot be replayed to its end: {e}"))
        })?;
    }
    for e in s.session().events() {
        crate::session::log_event(s.session().cell(), e);
    }
    crate::session::log_lines(s.session().cell());
    // The replay's events are logged once it has run, so they carry its end time; the state
    // is logged once too, as it stands at the end (a live recording has every change).
    crate::session::log_state(s.session().cell(), &s.session().state());
    Ok(s)
}

/// The demonstrations of the instruction log at `path` (accepted or rejected ones), by replay.
pub fn demonstrations(
    world: &Arc<World>,
    path: &Path,
    library: &LibraryVersion,
) -> Result<Vec<Demonstration>, AppError> {
    let records = read_log(path)?;
    let s = replay(world, &records, library, SessionViz::disabled())?;
    Ok(s.demonstrations().to_vec())
}

/// Reads and decodes an instruction log (a torn last record is left out: it was never
/// acknowledged).
pub fn read_log(path: &Path) -> Result<Vec<Record>, AppError> {
    let bytes = std::fs::read(path).map_err(|e| {
        AppError::NotFound(format!(
            "cannot read {}: {e}",
            path.file_name().unwrap_or_default().to_string_lossy()
        ))
    })?;
    let (records, _) = wismo_planning::decode_log(&bytes)
        .map_err(|e| AppError::Unprocessable(format!("the log is damaged: {e}")))?;
    Ok(records)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sessions_order_by_time_then_number() {
        let a = session_order("session-20261212-074240-teach-2").unwrap();
        let b = session_order("session-20261212-074240-teach-10").unwrap();
        let c = session_order("session-20261212-080000-teach-1").unwrap();
        assert!(a < b && b < c);
        let d = session_order("session-20261217-031500-s2").unwrap();
        let e = session_order("session-20261217-031500-s12").unwrap();
        assert!(c < d && d < e);
        assert_eq!(session_order("session-20261212-074240"), None);
        assert_eq!(session_order("../etc"), None);
    }
}
