//! The recordings folder as a service: what each session in it holds (listed for
//! `GET /api/recordings`), and the re-creation of a session's recording from its instruction
//! log.
//!
//! The folder holds, per server run, `<run>.rrd` (the world and the table boxes) and its journal
//! `<run>.json`, and per session `<run>-sN.log` (the instruction log, the durable record) with
//! the session's own recording `<run>-sN.rrd` (written live, or re-created from the log) and
//! its summary `<run>-sN.summary.json` ([`crate::wire::RecordingSummary`]: operations with
//! their start times, actions, questions, faults, replans, duration), which the recordings page
//! shows and uses to open the viewer at an operation.
//! What a listing says comes from those files only: a server run's world, plans and outcome from
//! its journal (no end time: the server did not shut down cleanly, the run is *interrupted*), a
//! teaching session's from its log's `started` and `finished` records (none: *interrupted*,
//! unless this server is still running it).
//!
//! Names are checked before any file is touched: letters, digits, `-` and `_` only, so no name
//! reaches outside the folder.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::PoisonError;

use wismo_planning::Record;
use wismo_viz::{Viz, VizCommand, VizConfig};

use crate::error::AppError;
use crate::state::AppState;
use crate::store::check_name;
use crate::wire::{FileDto, Journal, RecordingDto, RecordingsDto, SessionFileDto};

/// What listing needs to know of the running server.
struct Live {
    /// The recording this server writes.
    name: Option<String>,
    /// Its journal as kept now.
    journal: Option<Journal>,
    /// The state of each session this server runs, by log name.
    states: BTreeMap<String, &'static str>,
    /// Re-creations: running (`None`) or failed (why).
    replays: BTreeMap<String, Option<String>>,
}

fn file_dto(dir: &Path, name: &str, ext: &str) -> Option<FileDto> {
    let file = format!("{name}.{ext}");
    let meta = std::fs::metadata(dir.join(&file)).ok()?;
    meta.is_file().then(|| FileDto {
        url: format!("/api/recordings/{file}"),
        file,
        bytes: meta.len(),
    })
}

/// `session-YYYYMMDD-HHMMSS…` → `YYYY-MM-DDTHH:MM:SSZ`.
fn started_of(name: &str) -> Option<String> {
    let rest = name.strip_prefix("session-")?;
    let (date, rest) = rest.split_at_checked(8)?;
    let time = rest.strip_prefix('-')?.get(..6)?;
    if !date.chars().chain(time.chars()).all(|c| c.is_ascii_digit()) {
        return None;
    }
    Some(format!(
        "{}-{}-{}T{}:{}:{}Z",
        &date[..4],
        &date[4..6],
        &date[6..],
        &time[..2],
        &time[2..4],
        &time[4..]
    ))
}

fn modified_of(dir: &Path, name: &str) -> Option<String> {
    ["rrd", "log", "json"]
        .iter()
        .filter_map(|ext| std::fs::metadata(dir.join(format!("{name}.{ext}"))).ok())
        .filter_map(|m| m.modified().ok())
        .max()
        .and_then(|t| t.duration_since(std::time::UNIX_EPOCH).ok())
        .map(|d| crate::session_id::utc_text(d.as_secs()))
}

fn plan_lines(plan: &[wismo_robot::Operation]) -> Vec<String> {
    plan.iter()
        .map(|o| format!("{}, {}, {}", o.operator, o.gripped, o.target))
        .collect()
}

/// What a session's log says.
fn describe_log(dir: &Path, live: &Live, r: &mut RecordingDto) {
    let records = match crate::replay::read_log(&dir.join(format!("{}.log", r.name))) {
        Ok(records) => records,
        Err(e) => {
            r.outcome = "damaged".into();
            r.note = Some(e.to_string());
            return;
        }
    };
    if !matches!(records.first(), Some(Record::Started { .. })) {
        r.outcome = "damaged".into();
        r.note = Some("the log has no readable `started` record".into());
        return;
    }
    let mut finished = None;
    for rec in &records {
        match rec {
            Record::Started { world, plan, .. } => {
                r.world = Some(world.clone());
                r.plan = plan_lines(plan);
            }
            Record::Taught { operator, .. } => {
                r.taught += 1;
                if !r.operators.contains(operator) {
                    r.operators.push(operator.clone());
                }
            }
            Record::Undone { .. } => r.taught = r.taught.saturating_sub(1),
            Record::Accepted {
                rules, operation, ..
            } => {
                r.accepted.extend(rules.iter().cloned());
                r.demonstrations
                    .push(format!("{}/op{}", r.name, operation + 1));
            }
            Record::Rejected { operation, .. } => {
                r.demonstrations
                    .push(format!("{}/op{}", r.name, operation + 1));
            }
            Record::Finished { status } => finished = Some(status.clone()),
            _ => {}
        }
    }
    r.outcome = match finished {
        Some(status) => status,
        None => match live.states.get(&r.name) {
            Some(state) if !matches!(*state, "completed" | "failed" | "aborted") => "live".into(),
            _ => "interrupted".into(),
        },
    };
}

/// A session's recordings and the one to review.
fn session_files(dir: &Path, r: &mut RecordingDto) {
    let mut files: Vec<SessionFileDto> = crate::store::live_files(dir, &r.name)
        .into_iter()
        .filter_map(|path| {
            let file = path.file_name()?.to_string_lossy().into_owned();
            let bytes = std::fs::metadata(&path).ok()?.len();
            Some(SessionFileDto {
                file: FileDto {
                    url: format!("/api/recordings/{file}"),
                    file,
                    bytes,
                },
                made: "live",
                summary: crate::store::read_summary(&path),
            })
        })
        .collect();
    if let Some(rrd) = &r.rrd {
        files.push(SessionFileDto {
            file: rrd.clone(),
            made: "recreated",
            summary: crate::store::read_summary(&dir.join(&rrd.file)),
        });
    }
    r.view = files
        .iter()
        .rev()
        .find(|f| f.summary.as_ref().is_some_and(|s| s.complete))
        .or(files.last())
        .cloned();
    r.recordings = files;
}

/// What a server run's journal says.
fn describe_run(dir: &Path, live: &Live, r: &mut RecordingDto) {
    let is_live = live.name.as_deref() == Some(r.name.as_str());
    let journal: Option<Journal> = if is_live { live.journal.clone() } else { None }
        .or_else(|| crate::store::read_journal(&dir.join(format!("{}.json", r.name))));
    let Some(j) = journal else {
        r.outcome = if is_live { "live" } else { "unknown" }.into();
        r.note = Some("no session journal beside this recording".into());
        return;
    };
    r.world = Some(j.world.clone());
    r.plan = j.sessions.iter().flat_map(|s| s.plan.clone()).collect();
    r.outcome = if is_live {
        "live".into()
    } else if j.ended.is_none() {
        "interrupted".into()
    } else if j.sessions.is_empty() {
        "no sessions".into()
    } else {
        let mut by_state: BTreeMap<&str, usize> = BTreeMap::new();
        for s in &j.sessions {
            *by_state.entry(s.state.as_str()).or_default() += 1;
        }
        by_state
            .iter()
            .map(|(s, n)| format!("{n} {s}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    r.sessions = j.sessions;
}

/// Every session in `dir`, newest first.
fn list(dir: &Path, live: &Live) -> Vec<RecordingDto> {
    let mut names: BTreeMap<String, ()> = BTreeMap::new();
    for e in std::fs::read_dir(dir).into_iter().flatten().flatten() {
        let file = e.file_name().to_string_lossy().into_owned();
        if let Some((stem, ext)) = file.rsplit_once('.')
            && matches!(ext, "rrd" | "log")
            && check_name(stem).is_ok()
        {
            names.insert(stem.to_owned(), ());
        }
    }
    let mut out: Vec<RecordingDto> = names
        .into_keys()
        .map(|name| {
            let rrd = file_dto(dir, &name, "rrd");
            let log = file_dto(dir, &name, "log");
            let mut r = RecordingDto {
                kind: if log.is_some() { "session" } else { "server" },
                started: started_of(&name),
                modified: modified_of(dir, &name),
                world: None,
                plan: Vec::new(),
                outcome: String::new(),
                sessions: Vec::new(),
                taught: 0,
                accepted: Vec::new(),
                demonstrations: Vec::new(),
                operators: Vec::new(),
                recreate_url: (log.is_some() && rrd.is_none())
                    .then(|| format!("/api/recordings/{name}/rrd")),
                recreating: matches!(live.replays.get(&name), Some(None)),
                recordings: Vec::new(),
                view: None,
                rrd,
                log,
                note: None,
                name,
            };
            if r.log.is_some() {
                describe_log(dir, live, &mut r);
                session_files(dir, &mut r);
            } else {
                describe_run(dir, live, &mut r);
            }
            if r.rrd.is_none()
                && let Some(Some(e)) = live.replays.get(&r.name)
            {
                r.note = Some(format!("re-creating the .rrd failed: {e}"));
            }
            r
        })
        .collect();
    // A session's own start is in the journal of the server run that lists it; its name
    // carries only that server's start, the same for every session of the run.
    let starts: BTreeMap<String, String> = out
        .iter()
        .flat_map(|r| r.sessions.iter())
        .filter_map(|s| Some((s.log.clone()?, s.started.clone())))
        .collect();
    for r in &mut out {
        if r.log.is_some()
            && let Some(t) = starts.get(&r.name)
        {
            r.started = Some(t.clone());
        }
    }
    out.sort_by(|a, b| b.name.cmp(&a.name));
    out
}

/// The recording this server writes now, by name.
fn live_name(state: &AppState) -> Option<String> {
    state
        .viz()
        .recording_path()
        .and_then(Path::file_stem)
        .map(|s| s.to_string_lossy().into_owned())
}

/// The listing of this server's recordings folder: every session, newest first (blocking: it
/// reads the folder).
pub fn listing(state: &AppState) -> RecordingsDto {
    let dir = state.store().dir().to_path_buf();
    let name = live_name(state);
    let states = state
        .sessions()
        .list()
        .sessions
        .into_iter()
        .map(|s| (s.name, s.state))
        .collect();
    let live = Live {
        name: name.clone(),
        journal: state.store().live_journal(),
        states,
        replays: state
            .replays()
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .clone(),
    };
    RecordingsDto {
        recordings: list(&dir, &live),
        // The folder's name, not the server's path to it.
        folder: dir
            .file_name()
            .map_or_else(|| "recordings".into(), |n| n.to_string_lossy().into_owned()),
        live: name,
    }
}

/// How long `POST /api/recordings/{log}/rrd` waits for the replay at most before it answers
/// 202 and lets it finish in the background (below the API's request timeout).
pub const MAX_RECREATE_WAIT_S: u64 = 20;

/// A re-creation of session `log`'s recording, checked and registered (the listing says
/// `recreating` from now on): [`Recreation::run`] does the replay.
pub struct Recreation {
    /// The session's name.
    pub name: String,
    state: AppState,
    log_path: PathBuf,
    rrd_path: PathBuf,
}

impl Recreation {
    /// Checks that session `log` (`.log` may follow) has an instruction log and no recording,
    /// made or being made, and registers the re-creation.
    pub fn begin(state: &AppState, log: &str) -> Result<Recreation, AppError> {
        let name = check_name(log.strip_suffix(".log").unwrap_or(log))?.to_owned();
        let dir = state.store().dir();
        let log_path = dir.join(format!("{name}.log"));
        if !log_path.is_file() {
            return Err(AppError::NotFound(format!("no instruction log {name}.log")));
        }
        let rrd_path = dir.join(format!("{name}.rrd"));
        if rrd_path.exists() {
            return Err(AppError::Conflict(format!(
                "{name}.rrd exists; a recording is never overwritten"
            )));
        }
        let mut r = state
            .replays()
            .lock()
            .unwrap_or_else(PoisonError::into_inner);
        if matches!(r.get(&name), Some(None)) {
            return Err(AppError::Conflict(format!(
                "{name}.rrd is being re-created"
            )));
        }
        r.insert(name.clone(), None);
        drop(r);
        Ok(Recreation {
            name,
            state: state.clone(),
            log_path,
            rrd_path,
        })
    }

    /// Replays the log on a fresh simulated cell into the recording (blocking): the new file,
    /// the actions replayed and the session's final state. The listing shows the result, or
    /// in its `note` why it failed.
    pub fn run(self) -> Result<(FileDto, usize, String), AppError> {
        let world = self.state.world_arc();
        let library = self.state.library().current();
        let name = &self.name;
        let result = replay_into(&world, name, &self.log_path, &self.rrd_path, &library);
        let mut r = self
            .state
            .replays()
            .lock()
            .unwrap_or_else(PoisonError::into_inner);
        match &result {
            Ok(_) => r.remove(name),
            Err(e) => r.insert(name.clone(), Some(e.to_string())),
        };
        drop(r);
        let (actions, final_state) = result?;
        let rrd = file_dto(self.state.store().dir(), name, "rrd")
            .ok_or_else(|| AppError::Internal(anyhow::anyhow!("{name}.rrd vanished")))?;
        Ok((rrd, actions, final_state))
    }
}

fn replay_into(
    world: &std::sync::Arc<wismo_robot::World>,
    name: &str,
    log_path: &Path,
    rrd_path: &Path,
    library: &crate::library::LibraryVersion,
) -> Result<(usize, String), AppError> {
    let records = crate::replay::read_log(log_path)?;
    // Written beside the final name and linked there only when complete, so a failed or
    // concurrent replay never leaves a partial recording under the real name.
    static REPLAYS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let n = REPLAYS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let tmp = rrd_path.with_file_name(format!(".{name}.rrd.replay-{}-{n}", std::process::id()));
    let result = (|| {
        // A visualisation thread of its own without a file: only the session's recording is
        // written, starting with the world like a live session's.
        let viz = Viz::spawn(VizConfig {
            application_id: "wismo".to_owned(),
            recording_name: format!("{name} (replay)"),
            grpc: None,
            recording_path: None,
        })
        .map_err(|e| AppError::Internal(anyhow::anyhow!("{e}")))?;
        viz.send(VizCommand::LogWorld(std::sync::Arc::new(
            crate::convert::scene_from_world(world),
        )));
        let recording = crate::session::begin_recording(&viz, name, Some(tmp.clone()));
        let session = crate::replay::replay(world, &records, library, recording)?;
        let cell = session.session().cell();
        let actions = cell.actions();
        let final_state = session.state().name().to_owned();
        let end_s = wismo_cell::ActionLevel::time_s(cell);
        cell.viz().send(VizCommand::LogSessionStep(Box::new(
            wismo_viz::SessionStep {
                sim_time_secs: end_s,
                log: vec![format!("replayed from {name}.log: {final_state}")],
                ..Default::default()
            },
        )));
        let mut summary = cell.summary();
        summary.state = final_state.clone();
        summary.duration_s = summary.duration_s.max(end_s);
        summary.complete = true;
        // Dropping the session drops the recording's last handles: its file is closed once
        // the thread has logged everything before (the flush below waits for it).
        drop(session);
        viz.flush_blocking(std::time::Duration::from_secs(30))
            .map_err(|e| AppError::Internal(anyhow::anyhow!("{e}")))?;
        drop(viz);
        match std::fs::hard_link(&tmp, rrd_path) {
            Ok(()) => {
                if let Err(e) = crate::store::write_summary(rrd_path, &summary) {
                    tracing::warn!("writing the summary of {name}.rrd: {e:#}");
                }
                Ok((actions, final_state))
            }
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => Err(AppError::Conflict(
                format!("{name}.rrd exists; a recording is never overwritten"),
            )),
            Err(e) => Err(AppError::Internal(anyhow::anyhow!(
                "cannot create {name}.rrd: {e}"
            ))),
        }
    })();
    let _ = std::fs::remove_file(&tmp);
    result
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_stay_inside_the_folder() {
        for bad in [
            "", "..", "../x", "a/b", "a\\b", ".hidden", "-x", "a b", "a%2fb",
        ] {
            assert!(check_name(bad).is_err(), "{bad:?}");
        }
        assert!(check_name("session-20261212-074240-teach-1").is_ok());
    }

    #[test]
    fn the_start_time_comes_from_the_name() {
        assert_eq!(
            started_of("session-20261212-074240-teach-3").as_deref(),
            Some("2026-12-12T07:42:40Z")
        );
        assert_eq!(started_of("session-2026"), None);
        assert_eq!(started_of("other"), None);
    }
}
