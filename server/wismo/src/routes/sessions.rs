//! Sessions: `POST /api/plans` (and its teaching alias `POST /api/teach`), `GET /api/sessions`,
//! `GET /api/sessions/{id}`, `POST /api/sessions/{id}/{command}` and the event stream
//! `GET /api/sessions/{id}/events` (WebSocket).

use axum::Json;
use axum::body::Bytes;
use axum::extract::rejection::QueryRejection;
use axum::extract::ws::rejection::WebSocketUpgradeRejection;
use axum::extract::ws::{Message, WebSocket, WebSocketUpgrade};
use axum::extract::{Path, Query, State};
use axum::http::{HeaderMap, StatusCode, header};
use axum::response::{IntoResponse, Response};
use tokio::sync::broadcast;
use wismo_cell::{ArmedFault, FaultKind};
use wismo_planning::{
    Acceptance, Caps, Chosen, ConflictPolicy, RecorderKind, StateFact, StateValue, parse_plan_text,
};

use super::parse_json;
use wismo_runtime::error::AppError;

use crate::api_error::ApiError;
use wismo_runtime::session::{Command, Handle, Reply, StartRequest, StreamItem};
use wismo_runtime::state::AppState;
use wismo_runtime::wire::{
    CapsDto, CommandBody, CommandReply, CommandRequest, CreatedDto, FaultBody, NamedParam,
    PlanQuery, PlanRequest, SessionCommand, SessionListDto, numbered,
};

/// The cycle's bounds a plan request asks for, each checked.
fn caps_of(c: &CapsDto) -> Result<Caps, AppError> {
    let d = Caps::default();
    let bounded = |name: &str, v: Option<usize>, max: usize, default: usize| match v {
        None => Ok(default),
        Some(v) if (1..=max).contains(&v) => Ok(v),
        Some(v) => Err(AppError::BadField {
            field: format!("caps.{name}"),
            message: format!("at `caps.{name}`: {v} is outside 1..={max}"),
        }),
    };
    Ok(Caps {
        firings_per_phase: bounded(
            "firings_per_phase",
            c.firings_per_phase,
            10_000,
            d.firings_per_phase,
        )?,
        actions_per_operation: bounded(
            "actions_per_operation",
            c.actions_per_operation,
            1_000,
            d.actions_per_operation,
        )?,
    })
}

/// What a create request asks for, after parsing.
enum Create {
    /// A new session, in the named world if not the server's.
    New(Box<StartRequest>, Option<String>),
    Resume {
        name: String,
        operator: Option<String>,
    },
}

/// Defaults that differ between `/api/plans` and `/api/teach`.
#[derive(Clone, Copy)]
struct Defaults {
    run: bool,
    teaching: bool,
}

pub(super) fn check_operator(field: &str, name: &str) -> Result<(), AppError> {
    if name.is_empty()
        || name.len() > 64
        || !name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
    {
        return Err(AppError::BadField {
            field: field.into(),
            message: format!("at `{field}`: operator `{name}`: 1–64 letters, digits, `_` or `-`"),
        });
    }
    Ok(())
}

fn recorder_of(name: Option<&str>) -> Result<RecorderKind, AppError> {
    match name {
        None | Some("relevant") => Ok(RecorderKind::Relevant),
        Some("naive") => Ok(RecorderKind::Naive),
        Some(other) => Err(AppError::BadField {
            field: "recorder".into(),
            message: format!("at `recorder`: `{other}` is not a recorder (relevant, naive)"),
        }),
    }
}

fn parse_create(
    state: &AppState,
    headers: &HeaderMap,
    query: Result<Query<PlanQuery>, QueryRejection>,
    body: &Bytes,
    defaults: Defaults,
) -> Result<Create, AppError> {
    let content_type = headers
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .unwrap_or("");
    let teaching_rules = || {
        defaults.teaching.then(|| {
            wismo_runtime::library::TEACHING_RULES
                .iter()
                .map(|s| (*s).to_owned())
                .collect::<Vec<_>>()
        })
    };
    let world;
    let (ops, run, operator, rules, caps, recorder) = if content_type.starts_with("text/plain") {
        let text = std::str::from_utf8(body)
            .map_err(|_| AppError::BadRequest("the body is not valid UTF-8".into()))?;
        let ops = parse_plan_text(text).map_err(|errors| {
            AppError::BadRequest(
                errors
                    .iter()
                    .map(|e| e.to_string())
                    .collect::<Vec<_>>()
                    .join("; "),
            )
        })?;
        let Query(q) = query.map_err(|e| AppError::BadRequest(e.body_text()))?;
        world = q.world.clone();
        let rules = q
            .rules
            .map(|r| r.split(',').map(|s| s.trim().to_owned()).collect());
        (
            ops,
            q.run.unwrap_or(defaults.run),
            q.operator,
            rules.or_else(teaching_rules),
            Caps::default(),
            RecorderKind::Relevant,
        )
    } else if content_type.starts_with("application/json") {
        let req: PlanRequest = parse_json(body)?;
        world = req.world.clone();
        let operations = match (req.operations, req.resume) {
            (Some(ops), None) => ops,
            (None, Some(name)) => {
                if let Some(op) = &req.operator {
                    check_operator("operator", op)?;
                }
                return Ok(Create::Resume {
                    name,
                    operator: req.operator,
                });
            }
            _ => {
                return Err(AppError::BadRequest(
                    "give either `operations` (a new session) or `resume` (an interrupted one)"
                        .into(),
                ));
            }
        };
        let caps = req.caps.as_ref().map_or(Ok(Caps::default()), caps_of)?;
        (
            numbered(&operations),
            req.run.unwrap_or(defaults.run),
            req.operator,
            req.rules.or_else(teaching_rules),
            caps,
            recorder_of(req.recorder.as_deref())?,
        )
    } else {
        return Err(AppError::BadRequest(format!(
            "unsupported content type `{content_type}`: send application/json or text/plain"
        )));
    };
    if let Some(op) = &operator {
        check_operator("operator", op)?;
    } else if defaults.teaching {
        return Err(AppError::BadField {
            field: "operator".into(),
            message: "`?operator=` is required (JSON: `operator`): a teaching session needs the \
                      operator who takes control"
                .into(),
        });
    }
    let world = world.filter(|w| w != state.world().name());
    Ok(Create::New(
        Box::new(StartRequest {
            operations: ops,
            rules,
            operator,
            run,
            caps,
            recorder,
            world: None,
        }),
        world,
    ))
}

/// The refusals of a create request beyond a bad field (`POST /api/plans`, `POST /api/teach`).
#[derive(utoipa::IntoResponses)]
#[allow(dead_code)] // Described, never constructed: the handlers answer `AppError`s.
enum CreateRefusal {
    /// No interrupted session of that name
    #[response(status = 404)]
    NoLog(wismo_runtime::wire::ErrorBodyDto),
    /// The interrupted session is being resumed or its world differs
    #[response(status = 409)]
    Conflict(wismo_runtime::wire::ErrorBodyDto),
    /// The interrupted session's log cannot be resumed
    #[response(status = 422)]
    Unresumable(wismo_runtime::wire::ErrorBodyDto),
    /// The server runs as many sessions as it may
    #[response(status = 429)]
    TooMany(wismo_runtime::wire::ErrorBodyDto),
}

/// Parses a create request with `defaults` and starts (or resumes) its session.
async fn start(
    state: &AppState,
    headers: &HeaderMap,
    query: Result<Query<PlanQuery>, QueryRejection>,
    body: &Bytes,
    defaults: Defaults,
) -> Result<std::sync::Arc<Handle>, AppError> {
    let create = parse_create(state, headers, query, body, defaults)?;
    let sessions = state.sessions().clone();
    let worlds = state.worlds().clone();
    // Setting up the cell may load a world and the c-space tables from disk, and resuming
    // replays a log: not on the async runtime.
    tokio::task::spawn_blocking(move || match create {
        Create::New(mut req, world) => {
            if let Some(name) = world {
                req.world = Some(other_world(&worlds, &name)?);
            }
            sessions.start(*req)
        }
        Create::Resume { name, operator } => sessions.resume(&name, operator.as_deref(), &|w| {
            other_world(&worlds, w).ok()
        }),
    })
    .await
    .map_err(|e| AppError::internal(format!("session setup: {e}")))?
}

/// `POST /api/plans`: a session over the plan, on the whole library unless `rules` names a
/// subset, running at once unless `run: false`.
#[utoipa::path(
    post,
    path = "/api/plans",
    operation_id = "create_session",
    tag = "sessions",
    params(PlanQuery),
    request_body(
        description = "The plan as JSON, or as text (`operator, gripped, target` per line) with \
                       the options in the query",
        content(
            (PlanRequest = "application/json", examples(
                ("space-lab" = (
                    summary = "space-lab: stow probe_1, then probe_2",
                    value = json!({"world": "space-lab", "operations": [
                        {"operator": "put", "gripped": "probe_1", "target": "freezer"},
                        {"operator": "put", "gripped": "probe_2", "target": "freezer_b"}
                    ], "run": true})
                )),
                ("resume" = (
                    summary = "Resume an interrupted session (`GET /api/sessions` lists them)",
                    value = json!({"resume": "session-20261217-061500", "operator": "ada"})
                ))
            )),
            (String = "text/plain", example = json!("put, probe_1, freezer\nput, probe_2, freezer_b\n"))
        )
    ),
    responses(
        (status = 201, description = "The session runs (or waits for `run`)", body = wismo_runtime::wire::CreatedDto),
        (status = 400, description = "A bad plan or field: the message names it", body = wismo_runtime::wire::ErrorBodyDto),
        CreateRefusal
    )
)]
pub(super) async fn create(
    State(state): State<AppState>,
    query: Result<Query<PlanQuery>, QueryRejection>,
    headers: HeaderMap,
    body: Bytes,
) -> Result<(StatusCode, Json<CreatedDto>), ApiError> {
    let defaults = Defaults {
        run: true,
        teaching: false,
    };
    let h = start(&state, &headers, query, &body, defaults).await?;
    let snapshot = h.snapshot();
    Ok((
        StatusCode::CREATED,
        Json(CreatedDto {
            session: h.id,
            name: h.name.clone(),
            state: snapshot.state,
            operations: snapshot.plan.len(),
            url: format!("/api/sessions/{}", h.id),
            events_url: format!("/api/sessions/{}/events", h.id),
            snapshot: (*snapshot).clone(),
        }),
    ))
}

/// `POST /api/teach`: the teaching alias — paused, the teaching rule set (classification and
/// model updates plus the learned folder), the operator in control; answers the document.
#[utoipa::path(
    post,
    path = "/api/teach",
    operation_id = "create_teaching_session",
    tag = "teach",
    params(PlanQuery),
    request_body(
        description = "The plan as JSON (`operator` required) or as text with `?operator=`",
        content(
            (PlanRequest = "application/json", example = json!({
                "world": "space-lab",
                "operations": [{"operator": "put", "gripped": "probe_1", "target": "freezer"}],
                "operator": "ada"
            })),
            (String = "text/plain", example = json!("put, probe_1, freezer\n"))
        )
    ),
    responses(
        (status = 201, description = "The session document, paused, the operator in control", body = wismo_runtime::wire::SessionDto),
        (status = 400, description = "A bad plan or field, or no operator", body = wismo_runtime::wire::ErrorBodyDto),
        CreateRefusal
    )
)]
pub(super) async fn create_teaching(
    State(state): State<AppState>,
    query: Result<Query<PlanQuery>, QueryRejection>,
    headers: HeaderMap,
    body: Bytes,
) -> Result<Response, ApiError> {
    let defaults = Defaults {
        run: false,
        teaching: true,
    };
    let h = start(&state, &headers, query, &body, defaults).await?;
    Ok((StatusCode::CREATED, json_text(h.full_document())).into_response())
}

/// `GET /api/sessions`.
#[utoipa::path(
    get,
    path = "/api/sessions",
    operation_id = "list_sessions",
    tag = "sessions",
    responses((status = 200, description = "This server's sessions and the interrupted ones", body = SessionListDto))
)]
pub(super) async fn list(State(state): State<AppState>) -> Json<SessionListDto> {
    let sessions = state.sessions().clone();
    // Listing interrupted sessions reads the logs of the recordings folder.
    let list = tokio::task::spawn_blocking(move || sessions.list()).await;
    Json(list.unwrap_or(SessionListDto {
        sessions: Vec::new(),
        interrupted: Vec::new(),
    }))
}

/// A session number from the path: a JSON 400, not the extractor's plain-text one.
fn session_id(text: &str) -> Result<u64, AppError> {
    text.parse()
        .map_err(|_| AppError::BadRequest(format!("`{text}` is not a session number")))
}

/// A JSON text as the answer.
fn json_text(text: String) -> Response {
    ([(header::CONTENT_TYPE, "application/json")], text).into_response()
}

/// `GET /api/sessions/{id}`: the document with every event so far.
#[utoipa::path(
    get,
    path = "/api/sessions/{id}",
    operation_id = "get_session",
    tag = "sessions",
    params(("id" = u64, Path, description = "The session's number (`session` of its creation)")),
    responses(
        (status = 200, description = "The session document, `events` included", body = wismo_runtime::wire::SessionDto),
        (status = 400, description = "Not a session number", body = wismo_runtime::wire::ErrorBodyDto),
        (status = 404, description = "No such session", body = wismo_runtime::wire::ErrorBodyDto)
    )
)]
pub(super) async fn get(
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> Result<Response, ApiError> {
    let h = state.sessions().get(session_id(&id)?)?;
    Ok(json_text(h.full_document()))
}

/// A corrected value as the operator types it: a number, a position `kind(object)`, or a
/// symbol.
fn state_value(text: &str) -> StateValue {
    let t = text.trim();
    if let Ok(i) = t.parse::<i64>() {
        return StateValue::Int(i);
    }
    if let Ok(x) = t.parse::<f64>() {
        return StateValue::Float(x);
    }
    if let Some((kind, rest)) = t.split_once('(')
        && let Some(object) = rest.strip_suffix(')')
        && !kind.is_empty()
        && !object.contains(['(', ',', ')'])
    {
        return StateValue::pos(kind.trim(), object.trim());
    }
    StateValue::sym(t)
}

/// The choice a `choose` or `check` body names.
fn chosen_of(
    command: &str,
    action: Option<String>,
    params: Vec<NamedParam>,
) -> Result<Chosen, AppError> {
    Ok(Chosen {
        action: action.ok_or_else(|| AppError::BadField {
            field: "action".into(),
            message: format!("`{command}` needs `action`"),
        })?,
        params: params
            .into_iter()
            .map(|p| (p.name, p.value.into()))
            .collect(),
    })
}

fn fault_of(b: &FaultBody) -> Result<ArmedFault, AppError> {
    let need = |field: &str, v: Option<[f64; 3]>| {
        v.ok_or_else(|| AppError::BadField {
            field: field.into(),
            message: format!("at `{field}`: a `{}` fault needs it", b.kind),
        })
    };
    let kind = match b.kind.as_str() {
        "slip" => FaultKind::Slip,
        "missing" => FaultKind::Missing,
        "displaced" => FaultKind::Displaced {
            offset_m: need("offset_m", b.offset_m)?.into(),
        },
        "obstacle" => FaultKind::Obstacle {
            centre_m: need("position_m", b.position_m)?.into(),
            size_m: need("size_m", b.size_m)?.into(),
        },
        other => {
            return Err(AppError::BadField {
                field: "kind".into(),
                message: format!(
                    "at `kind`: `{other}` is not a fault (slip, missing, displaced, obstacle)"
                ),
            });
        }
    };
    Ok(ArmedFault {
        object: b.object.clone(),
        kind,
    })
}

/// `POST /api/sessions/{id}/{command}`.
#[utoipa::path(
    post,
    path = "/api/sessions/{id}/{command}",
    operation_id = "session_command",
    tag = "sessions",
    params(
        ("id" = u64, Path, description = "The session's number"),
        ("command" = SessionCommand, Path, description = "What to do")
    ),
    request_body(
        content = CommandRequest,
        description = "`operator` names who sends it (required while someone controls the \
                       session). `choose` takes `action` and `params` (as an offer of the \
                       question lists them; `go_on: true` confirms an outcome as meant at \
                       once), `check` the same fields as `choose` (the warnings, nothing \
                       runs), `confirm` `corrections`, `preview` and `accept` \
                       the classes, `faults` a fault; the other commands need no field.",
        examples(
            ("control" = (summary = "Take control", value = json!({"operator": "ada"}))),
            ("choose" = (
                summary = "space-lab, put probe_1 into the freezer: the first taught action",
                value = json!({"operator": "ada", "action": "gross_motion", "params": [
                    {"name": "target", "value": {"position": {"kind": "pre", "of": "gripped", "offset_m": [0.0, 0.0, 0.0]}}}
                ]})
            )),
            ("choose-number" = (
                summary = "space-lab: the descent to the grip, with a force limit (a number)",
                value = json!({"operator": "ada", "action": "fine_motion", "params": [
                    {"name": "target", "value": {"position": {"kind": "grip", "of": "gripped"}}},
                    {"name": "force_limit_n", "value": {"number": 10.0}}
                ]})
            )),
            ("choose-attribute" = (
                summary = "space-lab: the grip, its force an attribute of the probe",
                value = json!({"operator": "ada", "action": "grip", "params": [
                    {"name": "force_n", "value": {"attribute": {"of": "gripped", "attribute": "grip_force_n", "factor": 1.0}}}
                ]})
            )),
            ("check" = (
                summary = "space-lab: would a grip here grip anything? (nothing runs)",
                value = json!({"operator": "ada", "action": "grip", "params": [
                    {"name": "force_n", "value": {"number": 20.0}}
                ]})
            )),
            ("confirm" = (summary = "Confirm the outcome as classified", value = json!({"operator": "ada", "corrections": []}))),
            ("confirm-corrected" = (
                summary = "Correct a fact of the classification",
                value = json!({"operator": "ada", "corrections": [{"subject": "robot", "attribute": "at", "value": "pre(probe_1)"}]})
            )),
            ("accept" = (
                summary = "Accept the proposal, generalised to classes",
                value = json!({"operator": "ada", "gripped_class": "probe", "target_class": "freezer_unit", "merge": true})
            )),
            ("faults" = (
                summary = "Arm a slip for the next grip of probe_2",
                value = json!({"operator": "ada", "kind": "slip", "object": "probe_2"})
            ))
        )
    ),
    responses(
        (status = 200, description = "The session document (every command but `preview` and \
                                      `check`), the proposal (`preview`), or the warnings \
                                      (`check`)", body = CommandReply),
        (status = 201, description = "`faults`: the armed fault", body = wismo_runtime::wire::FaultDto),
        (status = 400, description = "A bad field (the message and `field` name it) or not a session number", body = wismo_runtime::wire::ErrorBodyDto),
        (status = 404, description = "No such session or command", body = wismo_runtime::wire::ErrorBodyDto),
        (status = 409, description = "Not now (the state, another controller: `controller`; conflicting rules: `conflicts`)", body = wismo_runtime::wire::ErrorBodyDto),
        (status = 422, description = "The cell cannot do it (a fault that does not fit, an action that cannot be executed)", body = wismo_runtime::wire::ErrorBodyDto),
        (status = 429, description = "Too many commands are queued", body = wismo_runtime::wire::ErrorBodyDto)
    )
)]
pub(super) async fn command(
    State(state): State<AppState>,
    Path((id, command)): Path<(String, String)>,
    body: Bytes,
) -> Result<Response, ApiError> {
    let id = session_id(&id)?;
    let h = state.sessions().get(id)?;
    if command == "faults" {
        let b: FaultBody = parse_json(&body)?;
        if let Some(op) = &b.operator {
            check_operator("operator", op)?;
        }
        let fault = fault_of(&b)?;
        return Ok(match h.command(b.operator, Command::Fault(fault)).await? {
            Reply::Fault(f) => (StatusCode::CREATED, Json(f)).into_response(),
            _ => json_text(h.full_document()),
        });
    }
    let b: CommandBody = parse_json(&body)?;
    if let Some(op) = &b.operator {
        check_operator("operator", op)?;
    }
    let cmd = match command.as_str() {
        "control" => Command::Control,
        "release" => Command::Release,
        "run" => Command::Run,
        "step" => Command::Step,
        "pause" => Command::Pause,
        "abort" => Command::Abort,
        "undo" => Command::Undo,
        "reject" => Command::Reject,
        "follow" => Command::Follow,
        "choose" => Command::Choose {
            chosen: chosen_of("choose", b.action, b.params)?,
            go_on: b.go_on,
        },
        "check" => Command::Check(chosen_of("check", b.action, b.params)?),
        "confirm" => Command::Confirm(
            b.corrections
                .iter()
                .map(|c| StateFact::new(&c.subject, &c.attribute, state_value(&c.value)))
                .collect(),
        ),
        "preview" => Command::Preview(b.gripped_class, b.target_class),
        "accept" => Command::Accept(Acceptance {
            gripped_class: b.gripped_class,
            target_class: b.target_class,
            on_conflict: if b.replace_learned {
                ConflictPolicy::ReplaceLearned
            } else {
                ConflictPolicy::Refuse
            },
            merge: b.merge,
            at: String::new(),
        }),
        other => {
            return Err(ApiError(AppError::NotFound(format!(
                "no session command `{other}` (control, release, run, step, pause, abort, \
                 choose, check, confirm, undo, preview, accept, reject, follow, faults)"
            ))));
        }
    };
    Ok(match h.command(b.operator, cmd).await? {
        Reply::Proposal(p) => Json(&*p).into_response(),
        Reply::Warnings(warnings) => {
            Json(wismo_runtime::wire::WarningsDto { warnings }).into_response()
        }
        Reply::Session(_)
        | Reply::Fault(_)
        | Reply::Agenda(_)
        | Reply::Firings(_)
        | Reply::Situation(..) => json_text(h.full_document()),
    })
}

/// `GET /api/sessions/{id}/events`: a WebSocket of every numbered event, the past ones first,
/// and the session's snapshots.
#[utoipa::path(
    get,
    path = "/api/sessions/{id}/events",
    operation_id = "session_events",
    tag = "sessions",
    params(("id" = u64, Path, description = "The session's number")),
    responses(
        (status = 101, description = "A WebSocket, read-only: every event so far and then as \
                                      they come (`Event`), and session documents \
                                      (`Session`, `kind: snapshot`) whenever the session changes"),
        (status = 400, description = "Not a WebSocket upgrade, or not a session number", body = wismo_runtime::wire::ErrorBodyDto),
        (status = 403, description = "The page's Origin is not this server", body = wismo_runtime::wire::ErrorBodyDto),
        (status = 404, description = "No such session", body = wismo_runtime::wire::ErrorBodyDto)
    )
)]
pub(super) async fn events(
    State(state): State<AppState>,
    Path(id): Path<String>,
    authorized: Option<axum::Extension<crate::access::Authorized>>,
    ws: Result<WebSocketUpgrade, WebSocketUpgradeRejection>,
) -> Result<Response, ApiError> {
    let ws = ws.map_err(|e| {
        AppError::BadRequest(format!(
            "the event stream is a WebSocket: {}",
            e.body_text()
        ))
    })?;
    let h = state.sessions().get(session_id(&id)?)?;
    let authorized = authorized.is_some_and(|a| a.0.0);
    Ok(ws
        .max_message_size(super::ws::MAX_MESSAGE_BYTES)
        .on_upgrade(move |socket| stream(socket, h, authorized)))
}

async fn send(socket: &mut WebSocket, text: &str) -> bool {
    socket
        .send(Message::Text(text.to_owned().into()))
        .await
        .is_ok()
}

async fn stream(mut socket: WebSocket, h: std::sync::Arc<Handle>, authorized: bool) {
    let mut commands = super::ws::Commands::new(h.clone(), authorized);
    // Subscribe before reading the past, then skip what the past already had: nothing is lost
    // or sent twice.
    let (mut rx, past, snapshot) = h.subscribe();
    let mut next_seq = past.len();
    for e in &past {
        if !send(&mut socket, e.get()).await {
            return;
        }
    }
    if !send(&mut socket, &snapshot).await {
        return;
    }
    loop {
        let Some(next) = super::ws::next_event(&mut socket, &mut rx, &mut commands).await else {
            return;
        };
        let next = match next {
            super::ws::Outgoing::Stream(next) => next,
            super::ws::Outgoing::Reply(text) => {
                if !send(&mut socket, &text).await {
                    return;
                }
                continue;
            }
        };
        match next {
            Ok(StreamItem::Event { seq, text }) => {
                if seq < next_seq {
                    continue;
                }
                next_seq = seq + 1;
                if !send(&mut socket, text.get()).await {
                    return;
                }
            }
            Ok(StreamItem::Snapshot(text)) => {
                if !send(&mut socket, &text).await {
                    return;
                }
            }
            Err(broadcast::error::RecvError::Lagged(_)) => {
                // Catch up from the past instead of dropping events; a snapshot is whole, so
                // the newest is all a lagging client needs.
                for e in h.events().iter().skip(next_seq) {
                    next_seq += 1;
                    if !send(&mut socket, e.get()).await {
                        return;
                    }
                }
                let now = h.snapshot_text();
                if !send(&mut socket, &now).await {
                    return;
                }
            }
            Err(broadcast::error::RecvError::Closed) => return,
        }
    }
}

/// The world `name` from the worlds store, for a session (a `world` field naming no world, or
/// one that does not load, is a 400 on `world`).
fn other_world(
    worlds: &wismo_runtime::worlds::WorldStore,
    name: &str,
) -> Result<wismo_runtime::session::OtherWorld, AppError> {
    let bad = |message: String| AppError::BadField {
        field: "world".into(),
        message,
    };
    let stored = worlds.read(name).map_err(|e| bad(e.to_string()))?;
    let world = worlds.load(name).map_err(|e| bad(e.to_string()))?;
    Ok(wismo_runtime::session::OtherWorld {
        world,
        changes: stored.changes,
    })
}
