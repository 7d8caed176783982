//! The recordings folder's resources: the listing (`GET /api/recordings`), a re-created
//! recording, and the files beside the recordings that clients read too (a server run's
//! journal, a recording's summary).

use serde::{Deserialize, Serialize};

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

/// What a session's recording holds, for the recordings page (`<name>.summary.json` beside
/// `<name>.rrd`, rewritten whenever an operation starts, a question is asked or the session
/// ends).
#[derive(Clone, Debug, Default, Deserialize, Serialize, PartialEq, utoipa::ToSchema)]
pub struct RecordingSummary {
    /// The Rerun recording id.
    pub recording_id: String,
    /// Each operation with the simulated time it started at.
    pub operations: Vec<OperationMark>,
    /// Elementary actions executed.
    pub actions: usize,
    /// Gross motions planned (each with its c-space at its start).
    pub gross_motions: usize,
    /// Questions asked (operations that needed instruction).
    pub questions: usize,
    /// Faults that took effect.
    pub faults: usize,
    /// Online replans after radar reports.
    pub replans: usize,
    /// Simulated time recorded, seconds.
    pub duration_s: f64,
    /// The session's last state (`running`, `needs_instruction`, `completed`, …).
    pub state: String,
    /// Whether the recording was closed (the session ended): its file is complete.
    pub complete: bool,
}

/// One operation in a [`RecordingSummary`].
#[derive(Clone, Debug, Default, Deserialize, Serialize, PartialEq, utoipa::ToSchema)]
pub struct OperationMark {
    /// 0-based index in the plan.
    pub index: usize,
    /// `put, probe_1, freezer`.
    pub operation: String,
    /// Simulated time it started at, seconds (the viewer's `sim_time`).
    pub start_s: f64,
}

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
    /// `completed`, `aborted`, `failed`, `interrupted`, `live`, … (see `crate::recordings`).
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
#[derive(Deserialize, utoipa::IntoParams)]
#[into_params(parameter_in = Query)]
pub struct RecreateQuery {
    /// Seconds to wait for the recording before answering 202 (default and most
    /// `crate::recordings::MAX_RECREATE_WAIT_S`).
    pub wait: Option<u64>,
}
