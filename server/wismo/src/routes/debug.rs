//! Debugging a session over REST, as CLIPS's `agenda`, `set-break` and `watch` do:
//! `GET /api/sessions/{id}/agenda`, `GET`/`PUT /api/sessions/{id}/breakpoints` and
//! `GET /api/sessions/{id}/firings` (the firing log through a filter). The event stream
//! carries `breakpoint_hit`, and the session document its `breakpoints` and `breakpoint`.

use axum::Json;
use axum::body::Bytes;
use axum::extract::rejection::QueryRejection;
use axum::extract::{Path, Query, State};
use wismo_planning::{ACTION_TYPES, Breakpoint, DeviationKind};

use super::parse_json;
use super::sessions::check_operator;
use wismo_runtime::error::AppError;

use crate::api_error::ApiError;
use wismo_runtime::session::{Command, FiringFilter, Reply};
use wismo_runtime::state::AppState;
use wismo_runtime::wire::{
    AgendaDto, BreakpointDto, BreakpointsBody, BreakpointsDto, FiringsDto, FiringsQuery,
    SituationDto, SituationQuery,
};

/// A session number from the path: a JSON 400.
fn session_id(text: &str) -> Result<u64, AppError> {
    text.parse()
        .map_err(|_| AppError::BadRequest(format!("`{text}` is not a session number")))
}

/// `GET /api/sessions/{id}/agenda`.
#[utoipa::path(
    get,
    path = "/api/sessions/{id}/agenda",
    operation_id = "session_agenda",
    tag = "debugging",
    params(("id" = u64, Path, description = "The session's number")),
    responses(
        (status = 200, description = "The waiting activations in the order the session's \
                                      cycle will fire them, with the keys of that order", body = AgendaDto),
        (status = 400, description = "Not a session number", body = wismo_runtime::wire::ErrorBodyDto),
        (status = 404, description = "No such session", body = wismo_runtime::wire::ErrorBodyDto)
    )
)]
pub(super) async fn agenda(
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> Result<Json<AgendaDto>, ApiError> {
    let h = state.sessions().get(session_id(&id)?)?;
    match h.command(None, Command::Agenda).await? {
        Reply::Agenda(a) => Ok(Json(*a)),
        _ => Err(ApiError(AppError::internal(
            "the session did not answer with its agenda",
        ))),
    }
}

/// `GET /api/sessions/{id}/breakpoints`.
#[utoipa::path(
    get,
    path = "/api/sessions/{id}/breakpoints",
    operation_id = "session_breakpoints",
    tag = "debugging",
    params(("id" = u64, Path, description = "The session's number")),
    responses(
        (status = 200, description = "The breakpoints set and the one the session is paused at", body = BreakpointsDto),
        (status = 400, description = "Not a session number", body = wismo_runtime::wire::ErrorBodyDto),
        (status = 404, description = "No such session", body = wismo_runtime::wire::ErrorBodyDto)
    )
)]
pub(super) async fn breakpoints(
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> Result<Json<BreakpointsDto>, ApiError> {
    let h = state.sessions().get(session_id(&id)?)?;
    Ok(Json(of_document(&h.snapshot())))
}

fn of_document(doc: &wismo_runtime::wire::SessionDto) -> BreakpointsDto {
    BreakpointsDto {
        breakpoints: doc.breakpoints.clone(),
        hit: doc.breakpoint.clone(),
    }
}

/// `PUT /api/sessions/{id}/breakpoints`.
#[utoipa::path(
    put,
    path = "/api/sessions/{id}/breakpoints",
    operation_id = "set_session_breakpoints",
    tag = "debugging",
    params(("id" = u64, Path, description = "The session's number")),
    request_body(
        content = BreakpointsBody,
        description = "The breakpoints, replacing those set. A session paused at one stays \
                       paused; `step` or `run` continues past it (leave it out of the list to \
                       clear it first).",
        example = json!({"breakpoints": [
            {"kind": "rule", "name": "pick_grip"},
            {"kind": "action", "name": "gross_motion"},
            {"kind": "deviation", "name": "missing"}
        ]})
    ),
    responses(
        (status = 200, description = "The breakpoints now set", body = BreakpointsDto),
        (status = 400, description = "A bad breakpoint (`field` names it: an unknown kind, \
                                      rule, action type or deviation)", body = wismo_runtime::wire::ErrorBodyDto),
        (status = 404, description = "No such session", body = wismo_runtime::wire::ErrorBodyDto),
        (status = 409, description = "Someone else controls the session (`controller`)", body = wismo_runtime::wire::ErrorBodyDto),
        (status = 429, description = "Too many commands are queued", body = wismo_runtime::wire::ErrorBodyDto)
    )
)]
pub(super) async fn set_breakpoints(
    State(state): State<AppState>,
    Path(id): Path<String>,
    body: Bytes,
) -> Result<Json<BreakpointsDto>, ApiError> {
    let h = state.sessions().get(session_id(&id)?)?;
    let b: BreakpointsBody = parse_json(&body)?;
    if let Some(op) = &b.operator {
        check_operator("operator", op)?;
    }
    let mut list = Vec::with_capacity(b.breakpoints.len());
    for (i, bp) in b.breakpoints.iter().enumerate() {
        list.push(breakpoint(i, bp)?);
    }
    h.command(b.operator, Command::Breakpoints(list)).await?;
    Ok(Json(of_document(&h.snapshot())))
}

/// A breakpoint from the wire, its kind and name checked (a rule's name against the
/// session's rules by the session itself).
fn breakpoint(i: usize, bp: &BreakpointDto) -> Result<Breakpoint, AppError> {
    let bad = |field: &str, message: String| AppError::BadField {
        field: format!("breakpoints[{i}].{field}"),
        message,
    };
    if bp.name.is_empty() {
        return Err(bad("name", "a breakpoint needs a `name`".into()));
    }
    match bp.kind.as_str() {
        "action" if !ACTION_TYPES.contains(&bp.name.as_str()) => Err(bad(
            "name",
            format!(
                "no action type `{}` (action types: {})",
                bp.name,
                ACTION_TYPES.join(", ")
            ),
        )),
        "deviation" if DeviationKind::parse(&bp.name).is_none() => Err(bad(
            "name",
            format!(
                "no deviation `{}` (deviations: {})",
                bp.name,
                DeviationKind::ALL.map(DeviationKind::name).join(", ")
            ),
        )),
        kind => Breakpoint::parse(kind, &bp.name).ok_or_else(|| {
            bad(
                "kind",
                format!("no breakpoint kind `{kind}` (kinds: rule, action, deviation)"),
            )
        }),
    }
}

/// `GET /api/sessions/{id}/firings`: the watch log.
#[utoipa::path(
    get,
    path = "/api/sessions/{id}/firings",
    operation_id = "session_firings",
    tag = "debugging",
    params(("id" = u64, Path, description = "The session's number"), FiringsQuery),
    responses(
        (status = 200, description = "The firings that pass the filter, oldest first", body = FiringsDto),
        (status = 400, description = "A bad filter (`field` names it) or not a session number", body = wismo_runtime::wire::ErrorBodyDto),
        (status = 404, description = "No such session", body = wismo_runtime::wire::ErrorBodyDto)
    )
)]
pub(super) async fn firings(
    State(state): State<AppState>,
    Path(id): Path<String>,
    query: Result<Query<FiringsQuery>, QueryRejection>,
) -> Result<Json<FiringsDto>, ApiError> {
    let h = state.sessions().get(session_id(&id)?)?;
    let Query(q) = query.map_err(|e| AppError::BadRequest(e.body_text()))?;
    let list = |s: &Option<String>| -> Vec<String> {
        s.iter()
            .flat_map(|s| s.split(','))
            .map(str::trim)
            .filter(|s| !s.is_empty())
            .map(str::to_owned)
            .collect()
    };
    let kinds = list(&q.kind);
    if let Some(k) = kinds
        .iter()
        .find(|k| !["action", "parameter", "classify", "update", "general"].contains(&k.as_str()))
    {
        return Err(ApiError(AppError::BadField {
            field: "kind".into(),
            message: format!(
                "no rule kind `{k}` (kinds: action, parameter, classify, update, general)"
            ),
        }));
    }
    let limit = q.limit.unwrap_or(200);
    if !(1..=10_000).contains(&limit) {
        return Err(ApiError(AppError::BadField {
            field: "limit".into(),
            message: format!("`limit` must be between 1 and 10 000; it is {limit}"),
        }));
    }
    let filter = FiringFilter {
        rules: list(&q.rule),
        kinds,
        object: q.object.filter(|o| !o.is_empty()),
        operation: q.operation,
        limit,
    };
    match h.command(None, Command::Firings(filter)).await? {
        Reply::Firings(f) => Ok(Json(f)),
        _ => Err(ApiError(AppError::internal(
            "the session did not answer with its firings",
        ))),
    }
}

/// `GET /api/sessions/{id}/situation`: the live highlight of the rules page's graph.
#[utoipa::path(
    get,
    path = "/api/sessions/{id}/situation",
    operation_id = "session_situation",
    tag = "debugging",
    params(("id" = u64, Path, description = "The session's number"), SituationQuery),
    responses(
        (status = 200, description = "The situation (node) of the demonstration's substrategy \
                                      graph the session's state is in, and the actions from \
                                      there", body = SituationDto),
        (status = 400, description = "No or a malformed `demonstration`, or not a session number", body = wismo_runtime::wire::ErrorBodyDto),
        (status = 404, description = "No such session, log or demonstration", body = wismo_runtime::wire::ErrorBodyDto),
        (status = 422, description = "The demonstration's log cannot be replayed", body = wismo_runtime::wire::ErrorBodyDto)
    )
)]
pub(super) async fn situation(
    State(state): State<AppState>,
    Path(id): Path<String>,
    query: Result<Query<SituationQuery>, QueryRejection>,
) -> Result<Json<SituationDto>, ApiError> {
    let id = session_id(&id)?;
    let h = state.sessions().get(id)?;
    let Query(q) = query.map_err(|e| AppError::BadRequest(e.body_text()))?;
    let (graph, demo) = super::rules::demonstration(&state, &q.demonstration).await?;
    match h.command(None, Command::Situation(demo)).await? {
        Reply::Situation(node, operation) => Ok(Json(SituationDto {
            session: id,
            demonstration: graph.demonstration.clone(),
            operation,
            next: graph
                .edges
                .iter()
                .filter(|e| node.as_deref() == Some(e.from.as_str()))
                .cloned()
                .collect(),
            node,
        })),
        _ => Err(ApiError(AppError::internal(
            "the session did not answer with its situation",
        ))),
    }
}
