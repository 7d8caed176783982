//! `/api/worlds/{name}/arm`, `/jog`, `/capture`: the cell editor's arm as at a teach pendant
//! ([`wismo_runtime::jog::EditingArms`]). Jogging and capturing name the operator (`?operator=`) and
//! follow the world's editor rule: anyone while nobody controls its editing, else only its
//! controller (409 with `controller`).

use axum::Json;
use axum::body::Bytes;
use axum::extract::{Path, Query, State};

use wismo_runtime::error::AppError;

use crate::api_error::ApiError;
use wismo_runtime::state::AppState;
use wismo_runtime::wire::{ArmDto, CaptureDto, EditorQuery, JogDto, WorldDocumentDto};

/// `GET /api/worlds/{name}/arm`: where the arm of the world's editing cell stands (at home
/// until someone jogs it).
#[utoipa::path(
    get,
    path = "/api/worlds/{name}/arm",
    operation_id = "get_editing_arm",
    tag = "worlds",
    params(("name" = String, Path, description = "The world")),
    responses(
        (status = 200, description = "The arm: joints, tool pose, jaws", body = ArmDto),
        (status = 404, description = "No such world", body = wismo_runtime::wire::ErrorBodyDto),
    )
)]
pub(super) async fn arm(
    State(state): State<AppState>,
    Path(name): Path<String>,
) -> Result<Json<ArmDto>, ApiError> {
    Ok(blocking(move || state.editing().arm(&state.editing_cells(), &name).map(Json)).await?)
}

/// `POST /api/worlds/{name}/jog?operator=`: one jog of the editing cell's arm — a joint by a
/// step, the tool by steps in the world's or an object's frame with the hand kept down, or
/// home — checked whole before it moves (joint limits, reach, the exact collision check).
#[utoipa::path(
    post,
    path = "/api/worlds/{name}/jog",
    operation_id = "jog_editing_arm",
    tag = "worlds",
    params(("name" = String, Path, description = "The world"), EditorQuery),
    request_body(content = JogDto, examples(
        ("joint" = (summary = "J2 by +5°", value = json!({"joint": 1, "step_deg": 5.0}))),
        ("tool" = (summary = "10 mm down in the world", value = json!({"tool": {"dz_mm": -10.0}}))),
        ("object frame" = (summary = "5 mm along the table's x axis", value = json!({"tool": {"dx_mm": 5.0}, "frame": "table"}))),
        ("home" = (summary = "Back home", value = json!({"home": true}))),
    )),
    responses(
        (status = 200, description = "The arm after the jog", body = ArmDto),
        (status = 400, description = "A malformed jog, no or a bad operator (`field`)", body = wismo_runtime::wire::ErrorBodyDto),
        (status = 404, description = "No such world", body = wismo_runtime::wire::ErrorBodyDto),
        (status = 409, description = "Another operator controls the world's editing (`controller`)", body = wismo_runtime::wire::ErrorBodyDto),
        (status = 422, description = "Refused, the arm where it was: a joint limit, out of reach or a collision (`field`, `cause`: `limits`, `ik`, `contact`)", body = wismo_runtime::wire::ErrorBodyDto),
    )
)]
pub(super) async fn jog(
    State(state): State<AppState>,
    Path(name): Path<String>,
    Query(q): Query<EditorQuery>,
    body: Bytes,
) -> Result<Json<ArmDto>, ApiError> {
    let req: JogDto = super::parse_json(&body)?;
    let operator = operator(q)?;
    Ok(blocking(move || {
        state
            .editing()
            .jog(&state.editing_cells(), &name, &operator, &req)
            .map(Json)
    })
    .await?)
}

/// `POST /api/worlds/{name}/capture?operator=`: the editing cell's tool pose stored as a typed
/// position of an object or a class — an offset in an object's frame, or world coordinates —
/// through the same loader as every edit (undoable).
#[utoipa::path(
    post,
    path = "/api/worlds/{name}/capture",
    operation_id = "capture_position",
    tag = "worlds",
    params(("name" = String, Path, description = "The world (the user's)"), EditorQuery),
    request_body(content = CaptureDto, examples(
        ("object" = (summary = "vial_1's grip position", value = json!({"position": "grip", "object": "vial_1"}))),
        ("class" = (summary = "Every vial's pre-position, taken at vial_1", value = json!({"position": "pre", "class": "vial", "relative_to": "vial_1"}))),
        ("world" = (summary = "A place in world coordinates", value = json!({"position": "drop", "object": "bin", "frame": "world"}))),
    )),
    responses(
        (status = 200, description = "The world as stored", body = WorldDocumentDto),
        (status = 400, description = "A bad request or the loader refused it (`field`; nothing stored)", body = wismo_runtime::wire::ErrorBodyDto),
        (status = 404, description = "No such world", body = wismo_runtime::wire::ErrorBodyDto),
        (status = 409, description = "A shipped world (read-only), or another operator controls it (`controller`)", body = wismo_runtime::wire::ErrorBodyDto),
    )
)]
pub(super) async fn capture(
    State(state): State<AppState>,
    Path(name): Path<String>,
    Query(q): Query<EditorQuery>,
    body: Bytes,
) -> Result<Json<WorldDocumentDto>, ApiError> {
    let req: CaptureDto = super::parse_json(&body)?;
    let operator = operator(q)?;
    let stored = blocking({
        let state = state.clone();
        let name = name.clone();
        move || {
            let cells = state.editing_cells();
            let stored = state.editing().capture(&cells, &name, &operator, &req)?;
            state.editing().refresh(&cells, &name);
            Ok(Json(stored))
        }
    })
    .await?
    .0;
    let editor = state.worlds().editor(&stored.name);
    Ok(Json(WorldDocumentDto::from_stored(stored, editor)))
}

/// The operator a jog or capture names: required.
fn operator(q: EditorQuery) -> Result<String, AppError> {
    let op = q.operator.ok_or_else(|| AppError::BadField {
        field: "operator".into(),
        message: "name the operator who jogs (`?operator=`)".into(),
    })?;
    super::sessions::check_operator("operator", &op)?;
    Ok(op)
}

async fn blocking<T: Send + 'static>(
    f: impl FnOnce() -> Result<Json<T>, AppError> + Send + 'static,
) -> Result<Json<T>, AppError>
where
    Json<T>: Send,
{
    tokio::task::spawn_blocking(f)
        .await
        .map_err(|e| AppError::internal(format!("editing cell: {e}")))?
}
