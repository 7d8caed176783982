//! The recordings folder over REST: `GET /api/recordings` lists every session in it,
//! `GET /api/recordings/{name}.rrd|.log` downloads a file, and `POST /api/recordings/{log}/rrd`
//! re-creates the `.rrd` of a teaching session from its instruction log.
//!
//! The folder holds, per server run, `<run>.rrd` (the world and the table boxes) and its journal
//! `<run>.json`, and per session `<run>-sN.log` (the instruction log, the durable record) with
//! the session's own recording `<run>-sN.rrd` (written live, or re-created from the log) and
//! its summary `<run>-sN.summary.json` ([`crate::store::RecordingSummary`]: operations with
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

use axum::Json;
use axum::body::Body;
use axum::extract::{Path as UrlPath, Query, State};
use axum::http::{HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use serde::Serialize;
use wismo_planning::Record;
use wismo_viz::{Viz, VizCommand, VizConfig};

use crate::error::AppError;
use crate::state::AppState;
use crate::store::{Journal, JournalEntry, RecordingSummary, check_name};

/// A file of a recording.
#[derive(Clone, Serialize, utoipa::ToSchema)]
pub struct FileDto {
    /// File name.
    pub file: String,
    /// Where to download it.
    pub url: String,
    /// Size, bytes.
    pub bytes: u64,
}

/// One recording of a session, with what it holds.
#[derive(Clone, Serialize, utoipa::ToSchema)]
pub struct SessionFileDto {
    /// The file.
    #[serde(flatten)]
    pub file: FileDto,
    /// `live` (written while the session ran) or `recreated` (replayed from the log).
    pub made: &'static str,
    /// Operations with their start times on `sim_time`, actions, gross motions, questions,
    /// faults, replans, duration; absent for files written without one.
    pub summary: Option<RecordingSummary>,
}

/// One session of the recordings folder.
#[derive(Serialize, utoipa::ToSchema)]
pub struct RecordingDto {
    /// The name all its files share.
    pub name: String,
    /// `server` (a server run's recording) or `teach` (a teaching session's log).
    pub kind: &'static str,
    /// When it started, UTC: a session's from the server journal that lists it, else from
    /// its name (which carries the start of the server that ran it).
    pub started: Option<String>,
    /// When its newest file was last written, UTC.
    pub modified: Option<String>,
    /// The world.
    pub world: Option<String>,
    /// The operations, `put, probe_1, freezer` each.
    pub plan: Vec<String>,
    /// `completed`, `aborted`, `failed`, `interrupted`, `live`, … (see the module docs).
    pub outcome: String,
    /// A server run's plan and teaching sessions with their last states.
    pub sessions: Vec<JournalEntry>,
    /// A teaching session's taught actions.
    pub taught: usize,
    /// Rules accepted in a teaching session.
    pub accepted: Vec<String>,
    /// A teaching session's finished demonstrations (`<name>/op<N>`, accepted or rejected),
    /// each with its substrategy graph (`GET /api/rules/graph?demonstration=…`).
    pub demonstrations: Vec<String>,
    /// Who taught.
    pub operators: Vec<String>,
    /// The recording, if there is one.
    pub rrd: Option<FileDto>,
    /// A session's recordings, in the order they were made: each run's live recording
    /// (`<name>.live.rrd`, then `<name>.live-2.rrd`, … for resumed runs, which record the whole
    /// session again) and the one re-created from the log (`<name>.rrd`), each with its summary.
    pub recordings: Vec<SessionFileDto>,
    /// The recording to review: the newest complete one (else the newest).
    pub view: Option<SessionFileDto>,
    /// The instruction log, if there is one.
    pub log: Option<FileDto>,
    /// Where to `POST` to re-create the `.rrd` from the log (a log without an `.rrd` only).
    pub recreate_url: Option<String>,
    /// Whether its `.rrd` is being re-created now.
    pub recreating: bool,
    /// What could not be read, if anything.
    pub note: Option<String>,
}

/// `GET /api/recordings`.
#[derive(Serialize, utoipa::ToSchema)]
pub struct RecordingsDto {
    /// The recordings folder.
    pub folder: String,
    /// The recording this server is writing now, if any.
    pub live: Option<String>,
    /// Every session, newest first.
    pub recordings: Vec<RecordingDto>,
}

/// The recordings folder of this server.
fn folder(state: &AppState) -> PathBuf {
    state.store().dir().to_path_buf()
}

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

fn live_name(state: &AppState) -> Option<String> {
    state
        .viz()
        .recording_path()
        .and_then(Path::file_stem)
        .map(|s| s.to_string_lossy().into_owned())
}

/// `GET /api/recordings`.
#[utoipa::path(
    get,
    path = "/api/recordings",
    operation_id = "list_recordings",
    tag = "recordings",
    responses((status = 200, description = "Every session of the recordings folder, newest first", body = RecordingsDto))
)]
pub async fn index(State(state): State<AppState>) -> Result<Json<RecordingsDto>, AppError> {
    let dir = folder(&state);
    let name = live_name(&state);
    let st = state.clone();
    let recordings = {
        let (dir, name) = (dir.clone(), name.clone());
        tokio::task::spawn_blocking(move || {
            let states = st
                .sessions()
                .list()
                .sessions
                .into_iter()
                .map(|s| (s.name, s.state))
                .collect();
            let live = Live {
                name,
                journal: st.store().live_journal(),
                states,
                replays: st
                    .replays()
                    .lock()
                    .unwrap_or_else(std::sync::PoisonError::into_inner)
                    .clone(),
            };
            list(&dir, &live)
        })
        .await
        .map_err(|e| AppError::Internal(anyhow::anyhow!("listing recordings: {e}")))?
    };
    Ok(Json(RecordingsDto {
        // The folder's name, not the server's path to it.
        folder: dir
            .file_name()
            .map_or_else(|| "recordings".into(), |n| n.to_string_lossy().into_owned()),
        live: name,
        recordings,
    }))
}

/// `GET /api/recordings/{name}.rrd` or `{name}.log`.
#[utoipa::path(
    get,
    path = "/api/recordings/{file}",
    operation_id = "download_recording",
    tag = "recordings",
    params(("file" = String, Path, description = "`<name>.rrd` or `<name>.log`")),
    responses(
        (status = 200, description = "The file: a Rerun recording (`.rrd`) or an instruction \
                                      log (`.log`, JSON lines)", content(
            ("application/octet-stream"),
            ("text/plain")
        )),
        (status = 400, description = "Not `<name>.rrd` or `<name>.log`", body = crate::wire::ErrorBodyDto),
        (status = 404, description = "No such file", body = crate::wire::ErrorBodyDto)
    )
)]
pub async fn download(
    State(state): State<AppState>,
    UrlPath(file): UrlPath<String>,
) -> Result<Response, AppError> {
    let Some((stem, ext)) = file.rsplit_once('.') else {
        return Err(AppError::BadRequest(format!(
            "bad recording file {file:?}: ask for `<name>.rrd` or `<name>.log`"
        )));
    };
    // A session's live recordings (`<session>.live.rrd`, `<session>.live-2.rrd`) are named
    // by their session's name.
    if !(ext == "rrd" && crate::store::live_file_session(&file).is_some()) {
        check_name(stem)?;
    }
    let mime = match ext {
        "rrd" => "application/octet-stream",
        "log" => "text/plain; charset=utf-8",
        _ => {
            return Err(AppError::BadRequest(format!(
                "bad recording file {file:?}: ask for `<name>.rrd` or `<name>.log`"
            )));
        }
    };
    let path = folder(&state).join(&file);
    let bytes = match tokio::fs::read(&path).await {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            return Err(AppError::NotFound(format!("no recording file {file}")));
        }
        Err(e) => {
            return Err(AppError::Internal(anyhow::anyhow!(
                "cannot read {file}: {e}"
            )));
        }
    };
    let mut response = (StatusCode::OK, Body::from(bytes)).into_response();
    let headers = response.headers_mut();
    headers.insert(header::CONTENT_TYPE, HeaderValue::from_static(mime));
    headers.insert(header::CACHE_CONTROL, HeaderValue::from_static("no-cache"));
    if let Ok(v) = HeaderValue::from_str(&format!("attachment; filename=\"{file}\"")) {
        headers.insert(header::CONTENT_DISPOSITION, v);
    }
    Ok(response)
}

/// What `POST /api/recordings/{log}/rrd` answers when the recording is made.
#[derive(Serialize, utoipa::ToSchema)]
pub struct RecreatedDto {
    /// The session's name.
    pub name: String,
    /// The new recording.
    pub rrd: FileDto,
    /// Elementary actions replayed (undone ones and their reverse motions included).
    pub actions: usize,
    /// The replayed session's final state.
    pub state: String,
}

/// `?wait=` of `POST /api/recordings/{log}/rrd`.
#[derive(serde::Deserialize, utoipa::IntoParams)]
#[into_params(parameter_in = Query)]
pub struct RecreateQuery {
    /// Seconds to wait for the recording before answering 202 (default and most
    /// [`MAX_RECREATE_WAIT_S`]).
    pub wait: Option<u64>,
}

/// How long `POST /api/recordings/{log}/rrd` waits for the replay at most before it answers
/// 202 and lets it finish in the background (below the API's request timeout).
pub const MAX_RECREATE_WAIT_S: u64 = 20;

/// `POST /api/recordings/{log}/rrd[?wait=S]`: replays the instruction log `<log>.log` on a
/// fresh simulated cell and records it as `<log>.rrd`; 201 with the recording when it is done
/// within the wait, else 202 while it goes on in the background (the listing says
/// `recreating`, then shows the `.rrd` or, in `note`, why it failed). An existing `.rrd`, or one
/// being made, is never overwritten (409).
#[utoipa::path(
    post,
    path = "/api/recordings/{log}/rrd",
    operation_id = "recreate_recording",
    tag = "recordings",
    params(("log" = String, Path, description = "The session's name (`.log` may follow)"), RecreateQuery),
    responses(
        (status = 201, description = "The recording is made", body = RecreatedDto),
        (status = 202, description = "Still replaying; `GET /api/recordings` shows the result",
            body = serde_json::Value, example = json!({"name": "session-20261217-061500", "state": "recreating", "poll": "/api/recordings"})),
        (status = 400, description = "Not a session name", body = crate::wire::ErrorBodyDto),
        (status = 404, description = "No such instruction log", body = crate::wire::ErrorBodyDto),
        (status = 409, description = "The recording exists or is being made", body = crate::wire::ErrorBodyDto),
        (status = 422, description = "The log cannot be replayed", body = crate::wire::ErrorBodyDto)
    )
)]
pub async fn recreate(
    State(state): State<AppState>,
    UrlPath(log): UrlPath<String>,
    Query(q): Query<RecreateQuery>,
) -> Result<Response, AppError> {
    let name = check_name(log.strip_suffix(".log").unwrap_or(&log))?.to_owned();
    let dir = folder(&state);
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
    {
        let mut r = state
            .replays()
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        if matches!(r.get(&name), Some(None)) {
            return Err(AppError::Conflict(format!(
                "{name}.rrd is being re-created"
            )));
        }
        r.insert(name.clone(), None);
    }
    let world = state.world_arc();
    let library = state.library().current();
    let job = {
        let name = name.clone();
        let st = state.clone();
        move || {
            let result = recreate_blocking(&world, &name, &log_path, &rrd_path, &library);
            let mut r = st
                .replays()
                .lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner);
            match &result {
                Ok(_) => r.remove(&name),
                Err(e) => r.insert(name.clone(), Some(e.to_string())),
            };
            result
        }
    };
    let wait = std::time::Duration::from_secs(
        q.wait
            .unwrap_or(MAX_RECREATE_WAIT_S)
            .min(MAX_RECREATE_WAIT_S),
    );
    let handle = tokio::task::spawn_blocking(job);
    let Ok(joined) = tokio::time::timeout(wait, handle).await else {
        return Ok((
            StatusCode::ACCEPTED,
            Json(serde_json::json!({
                "name": name,
                "state": "recreating",
                "poll": "/api/recordings",
            })),
        )
            .into_response());
    };
    let (actions, final_state) =
        joined.map_err(|e| AppError::Internal(anyhow::anyhow!("replay: {e}")))??;
    let rrd = file_dto(&dir, &name, "rrd")
        .ok_or_else(|| AppError::Internal(anyhow::anyhow!("{name}.rrd vanished")))?;
    Ok((
        StatusCode::CREATED,
        Json(RecreatedDto {
            name,
            rrd,
            actions,
            state: final_state,
        }),
    )
        .into_response())
}

fn recreate_blocking(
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
