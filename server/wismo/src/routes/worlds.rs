//! `/api/worlds`: the shipped worlds (read-only) and the user's, created, read, replaced,
//! edited by part (classes, objects, their positions, the initial state, plans), undone and
//! deleted ([`wismo_runtime::worlds::WorldStore`]). Every change goes through the world loader: a
//! refused one is a 400 naming the JSON path (`field`), the stored world unchanged.

use axum::Json;
use axum::body::Bytes;
use axum::extract::{Path, Query, State};
use axum::http::StatusCode;
use serde_json::Value;

use wismo_runtime::error::AppError;

use crate::api_error::ApiError;
use wismo_runtime::state::AppState;
use wismo_runtime::wire::{
    CreateWorldDto, EditorQuery, WorldChangeDto, WorldDocumentDto, WorldHistoryDto,
    WorldSummaryDto, WorldsDto,
};
use wismo_runtime::worlds::{NewWorld, StoredWorld, WorldsError};

/// `GET /api/worlds`: every world the server knows, and the robots an empty cell can use.
#[utoipa::path(
    get,
    path = "/api/worlds",
    operation_id = "list_worlds",
    tag = "worlds",
    responses((status = 200, description = "The shipped worlds and the user's", body = WorldsDto))
)]
pub(super) async fn list(State(state): State<AppState>) -> Json<WorldsDto> {
    let store = state.worlds();
    Json(WorldsDto {
        default: state.world().name().to_owned(),
        user_folder: store.user_dir().map(|d| d.display().to_string()),
        robots: store.shipped_robots(),
        worlds: store
            .list()
            .iter()
            .map(WorldSummaryDto::from_stored)
            .collect(),
    })
}

/// `POST /api/worlds`: a new world of the user's, from a document, a copy of another world or
/// an empty cell for a shipped robot.
#[utoipa::path(
    post,
    path = "/api/worlds",
    operation_id = "create_world",
    tag = "worlds",
    request_body(content = CreateWorldDto, examples(
        ("copy" = (summary = "A copy of a shipped world", value = json!({"name": "my-lab", "from": "space-lab"}))),
        ("empty" = (summary = "An empty cell for a shipped arm", value = json!({"name": "new-cell", "robot": "kuka_kr6_r900"}))),
    )),
    responses(
        (status = 201, description = "The new world", body = WorldDocumentDto),
        (status = 400, description = "A bad name or document (`field` names it; nothing stored)", body = wismo_runtime::wire::ErrorBodyDto),
        (status = 409, description = "The name is taken", body = wismo_runtime::wire::ErrorBodyDto),
    )
)]
pub(super) async fn create(
    State(state): State<AppState>,
    body: Bytes,
) -> Result<(StatusCode, Json<WorldDocumentDto>), ApiError> {
    let req: CreateWorldDto = super::parse_json(&body)?;
    let from = match (req.document, req.from, req.robot) {
        (Some(d), None, None) => NewWorld::Document(d),
        (None, Some(f), None) => NewWorld::CopyOf(f),
        (None, None, Some(r)) => NewWorld::EmptyFor(r),
        _ => {
            return Err(ApiError(AppError::BadField {
                field: "document".into(),
                message: "give exactly one of `document` (a world document), `from` (a world \
                          to copy) and `robot` (a shipped robot for an empty cell)"
                    .into(),
            }));
        }
    };
    let store = state.worlds().clone();
    let stored = blocking(move || store.create(&req.name, from)).await?;
    Ok((
        StatusCode::CREATED,
        Json(WorldDocumentDto::from_stored(stored, None)),
    ))
}

/// `GET /api/worlds/{name}`: the world's whole document.
#[utoipa::path(
    get,
    path = "/api/worlds/{name}",
    operation_id = "get_world_document",
    tag = "worlds",
    params(("name" = String, Path, description = "The world")),
    responses(
        (status = 200, description = "The world's document", body = WorldDocumentDto),
        (status = 404, description = "No such world", body = wismo_runtime::wire::ErrorBodyDto),
    )
)]
pub(super) async fn get(
    State(state): State<AppState>,
    Path(name): Path<String>,
) -> Result<Json<WorldDocumentDto>, ApiError> {
    let editor = state.worlds().editor(&name);
    Ok(Json(WorldDocumentDto::from_stored(
        state.worlds().read(&name)?,
        editor,
    )))
}

/// `PUT /api/worlds/{name}`: replaces the user's world with the body, a whole document.
#[utoipa::path(
    put,
    path = "/api/worlds/{name}",
    operation_id = "replace_world",
    tag = "worlds",
    params(("name" = String, Path, description = "The world (the user's)"), EditorQuery),
    request_body(content = Object, description = "A whole world document, as `world.json` holds it"),
    responses(
        (status = 200, description = "The world as stored", body = WorldDocumentDto),
        (status = 400, description = "The loader refused it (`field` = the JSON path; nothing stored)", body = wismo_runtime::wire::ErrorBodyDto),
        (status = 404, description = "No such world", body = wismo_runtime::wire::ErrorBodyDto),
        (status = 409, description = "A shipped world (read-only)", body = wismo_runtime::wire::ErrorBodyDto),
    )
)]
pub(super) async fn replace(
    State(state): State<AppState>,
    Path(name): Path<String>,
    Query(q): Query<EditorQuery>,
    body: Bytes,
) -> Result<Json<WorldDocumentDto>, ApiError> {
    let document = object_body(&body)?;
    Ok(
        edit(&state, name, q, "PUT the whole document".into(), move |d| {
            *d = document;
            Ok(())
        })
        .await?,
    )
}

/// `DELETE /api/worlds/{name}`: deletes the user's world.
#[utoipa::path(
    delete,
    path = "/api/worlds/{name}",
    operation_id = "delete_world",
    tag = "worlds",
    params(("name" = String, Path, description = "The world (the user's)"), EditorQuery),
    responses(
        (status = 204, description = "Deleted"),
        (status = 404, description = "No such world", body = wismo_runtime::wire::ErrorBodyDto),
        (status = 409, description = "A shipped world (read-only)", body = wismo_runtime::wire::ErrorBodyDto),
    )
)]
pub(super) async fn delete(
    State(state): State<AppState>,
    Path(name): Path<String>,
    Query(q): Query<EditorQuery>,
) -> Result<StatusCode, ApiError> {
    let by = operator(q)?;
    let store = state.worlds().clone();
    blocking(move || store.delete(&name, by.as_deref())).await?;
    Ok(StatusCode::NO_CONTENT)
}

/// `POST /api/worlds/{name}/undo`: puts back the document before the last change (the last
/// 20 changes can be undone).
#[utoipa::path(
    post,
    path = "/api/worlds/{name}/undo",
    operation_id = "undo_world_change",
    tag = "worlds",
    params(("name" = String, Path, description = "The world (the user's)"), EditorQuery),
    responses(
        (status = 200, description = "The world as it was before the change", body = WorldDocumentDto),
        (status = 409, description = "Nothing left to undo, or a shipped world", body = wismo_runtime::wire::ErrorBodyDto),
        (status = 404, description = "No such world or part", body = wismo_runtime::wire::ErrorBodyDto),
    )
)]
pub(super) async fn undo(
    State(state): State<AppState>,
    Path(name): Path<String>,
    Query(q): Query<EditorQuery>,
) -> Result<Json<WorldDocumentDto>, ApiError> {
    let by = operator(q)?;
    let stored = changed(&state, move |store| store.undo(&name, by.as_deref())).await?;
    let editor = state.worlds().editor(&stored.name);
    Ok(Json(WorldDocumentDto::from_stored(stored, editor)))
}

/// `GET /api/worlds/{name}/history`: every change of the world, and which can be undone.
#[utoipa::path(
    get,
    path = "/api/worlds/{name}/history",
    operation_id = "world_history",
    tag = "worlds",
    params(("name" = String, Path, description = "The world")),
    responses(
        (status = 200, description = "The changes, oldest first", body = WorldHistoryDto),
        (status = 404, description = "No such world or part", body = wismo_runtime::wire::ErrorBodyDto),
    )
)]
pub(super) async fn history(
    State(state): State<AppState>,
    Path(name): Path<String>,
) -> Result<Json<WorldHistoryDto>, ApiError> {
    let changes = state.worlds().history(&name)?;
    Ok(Json(WorldHistoryDto {
        name,
        changes: changes.into_iter().map(WorldChangeDto::from).collect(),
    }))
}

/// The named parts of a document that the part routes edit.
const SECTIONS: [&str; 3] = ["classes", "objects", "plans"];

fn check_section(section: &str) -> Result<(), AppError> {
    if SECTIONS.contains(&section) {
        Ok(())
    } else {
        Err(AppError::NotFound(format!(
            "no part `{section}` of a world; the parts are {}, `initial_state` and \
             `<classes|objects>/<name>/positions/<position>`",
            SECTIONS.join(", ")
        )))
    }
}

/// `PUT /api/worlds/{name}/{section}/{item}`: adds or replaces one class, object or plan
/// (`section` = `classes`, `objects`, `plans`; the body is the item, its `name` the path's).
#[utoipa::path(
    put,
    path = "/api/worlds/{name}/{section}/{item}",
    operation_id = "put_world_part",
    tag = "worlds",
    params(
        ("name" = String, Path, description = "The world (the user's)"),
        ("section" = String, Path, description = "`classes`, `objects` or `plans`"),
        ("item" = String, Path, description = "The class, object or plan"),
        EditorQuery,
    ),
    request_body(content = Object, description = "The class, object or plan as the document holds it"),
    responses(
        (status = 200, description = "The world as stored", body = WorldDocumentDto),
        (status = 400, description = "The loader refused the change (`field` = the JSON path; nothing stored)", body = wismo_runtime::wire::ErrorBodyDto),
        (status = 404, description = "No such world or part", body = wismo_runtime::wire::ErrorBodyDto),
        (status = 409, description = "A shipped world (read-only)", body = wismo_runtime::wire::ErrorBodyDto),
    )
)]
pub(super) async fn put_part(
    State(state): State<AppState>,
    Path((name, section, item)): Path<(String, String, String)>,
    Query(q): Query<EditorQuery>,
    body: Bytes,
) -> Result<Json<WorldDocumentDto>, ApiError> {
    check_section(&section)?;
    let value = object_body(&body)?;
    let change = format!("PUT {section}/{item}");
    Ok(edit(&state, name, q, change, move |d| {
        put_named(d, &section, &item, value)
    })
    .await?)
}

/// `DELETE /api/worlds/{name}/{section}/{item}`: removes one class, object or plan (refused,
/// nothing stored, if the world then does not load: a class still in use, an object others
/// stand on).
#[utoipa::path(
    delete,
    path = "/api/worlds/{name}/{section}/{item}",
    operation_id = "delete_world_part",
    tag = "worlds",
    params(
        ("name" = String, Path, description = "The world (the user's)"),
        ("section" = String, Path, description = "`classes`, `objects` or `plans`"),
        ("item" = String, Path, description = "The class, object or plan"),
        EditorQuery,
    ),
    responses(
        (status = 200, description = "The world as stored", body = WorldDocumentDto),
        (status = 400, description = "The world would not load without it", body = wismo_runtime::wire::ErrorBodyDto),
        (status = 404, description = "No such part", body = wismo_runtime::wire::ErrorBodyDto),
        (status = 409, description = "A shipped world (read-only)", body = wismo_runtime::wire::ErrorBodyDto),
    )
)]
pub(super) async fn delete_part(
    State(state): State<AppState>,
    Path((name, section, item)): Path<(String, String, String)>,
    Query(q): Query<EditorQuery>,
) -> Result<Json<WorldDocumentDto>, ApiError> {
    check_section(&section)?;
    let change = format!("DELETE {section}/{item}");
    Ok(edit(&state, name, q, change, move |d| {
        let list = section_mut(d, &section)?;
        let i = position_of(list, &item)
            .ok_or_else(|| WorldsError::NotFound(format!("no {section} entry `{item}`")))?;
        list.remove(i);
        Ok(())
    })
    .await?)
}

/// `PUT /api/worlds/{name}/{section}/{item}/positions/{position}`: adds or replaces a typed
/// position of a class or object (`section` = `classes` or `objects`).
#[utoipa::path(
    put,
    path = "/api/worlds/{name}/{section}/{item}/positions/{position}",
    operation_id = "put_world_position",
    tag = "worlds",
    params(
        ("name" = String, Path, description = "The world (the user's)"),
        ("section" = String, Path, description = "`classes` or `objects`"),
        ("item" = String, Path, description = "The class or object"),
        ("position" = String, Path, description = "The position (`pre`, `grip`, `place`, …)"),
        EditorQuery,
    ),
    request_body(content = Object, description = "The position as the document holds it"),
    responses(
        (status = 200, description = "The world as stored", body = WorldDocumentDto),
        (status = 400, description = "The loader refused it (`field`; nothing stored)", body = wismo_runtime::wire::ErrorBodyDto),
        (status = 404, description = "No such class or object", body = wismo_runtime::wire::ErrorBodyDto),
        (status = 409, description = "A shipped world (read-only)", body = wismo_runtime::wire::ErrorBodyDto),
    )
)]
pub(super) async fn put_position(
    State(state): State<AppState>,
    Path((name, section, item, position)): Path<(String, String, String, String)>,
    Query(q): Query<EditorQuery>,
    body: Bytes,
) -> Result<Json<WorldDocumentDto>, ApiError> {
    check_positions_section(&section)?;
    let value = object_body(&body)?;
    let change = format!("PUT {section}/{item}/positions/{position}");
    Ok(edit(&state, name, q, change, move |d| {
        let entry = entry_mut(d, &section, &item)?;
        let positions = entry
            .as_object_mut()
            .ok_or_else(|| not_an_object(&section, &item))?
            .entry("positions")
            .or_insert_with(|| Value::Object(serde_json::Map::new()));
        positions
            .as_object_mut()
            .ok_or_else(|| not_an_object(&section, &item))?
            .insert(position, value);
        Ok(())
    })
    .await?)
}

/// `DELETE /api/worlds/{name}/{section}/{item}/positions/{position}`.
#[utoipa::path(
    delete,
    path = "/api/worlds/{name}/{section}/{item}/positions/{position}",
    operation_id = "delete_world_position",
    tag = "worlds",
    params(
        ("name" = String, Path, description = "The world (the user's)"),
        ("section" = String, Path, description = "`classes` or `objects`"),
        ("item" = String, Path, description = "The class or object"),
        ("position" = String, Path, description = "The position"),
        EditorQuery,
    ),
    responses(
        (status = 200, description = "The world as stored", body = WorldDocumentDto),
        (status = 404, description = "No such position", body = wismo_runtime::wire::ErrorBodyDto),
        (status = 409, description = "A shipped world (read-only)", body = wismo_runtime::wire::ErrorBodyDto),
    )
)]
pub(super) async fn delete_position(
    State(state): State<AppState>,
    Path((name, section, item, position)): Path<(String, String, String, String)>,
    Query(q): Query<EditorQuery>,
) -> Result<Json<WorldDocumentDto>, ApiError> {
    check_positions_section(&section)?;
    let change = format!("DELETE {section}/{item}/positions/{position}");
    Ok(edit(&state, name, q, change, move |d| {
        let entry = entry_mut(d, &section, &item)?;
        entry
            .get_mut("positions")
            .and_then(Value::as_object_mut)
            .and_then(|p| p.remove(&position))
            .map(drop)
            .ok_or_else(|| {
                WorldsError::NotFound(format!("{section} `{item}` has no position `{position}`"))
            })
    })
    .await?)
}

/// `PUT /api/worlds/{name}/initial_state`: replaces the initial symbolic state (a map of
/// subjects to their attributes).
#[utoipa::path(
    put,
    path = "/api/worlds/{name}/initial_state",
    operation_id = "put_world_initial_state",
    tag = "worlds",
    params(("name" = String, Path, description = "The world (the user's)"), EditorQuery),
    request_body(content = Object, description = "`{\"probe_1\": {\"location\": \"rack_1\"}, …}`"),
    responses(
        (status = 200, description = "The world as stored", body = WorldDocumentDto),
        (status = 400, description = "The loader refused it (`field`; nothing stored)", body = wismo_runtime::wire::ErrorBodyDto),
        (status = 404, description = "No such world or part", body = wismo_runtime::wire::ErrorBodyDto),
        (status = 409, description = "A shipped world (read-only)", body = wismo_runtime::wire::ErrorBodyDto),
    )
)]
pub(super) async fn put_initial_state(
    State(state): State<AppState>,
    Path(name): Path<String>,
    Query(q): Query<EditorQuery>,
    body: Bytes,
) -> Result<Json<WorldDocumentDto>, ApiError> {
    let value = object_body(&body)?;
    Ok(edit(&state, name, q, "PUT initial_state".into(), move |d| {
        d["initial_state"] = value;
        Ok(())
    })
    .await?)
}

/// `PUT /api/worlds/{name}/initial_state/{subject}`: one subject's initial attributes.
#[utoipa::path(
    put,
    path = "/api/worlds/{name}/initial_state/{subject}",
    operation_id = "put_world_initial_subject",
    tag = "worlds",
    params(
        ("name" = String, Path, description = "The world (the user's)"),
        ("subject" = String, Path, description = "An object, `robot` or `gripper`"),
        EditorQuery,
    ),
    request_body(content = Object, description = "`{\"location\": \"rack_1\"}`"),
    responses(
        (status = 200, description = "The world as stored", body = WorldDocumentDto),
        (status = 400, description = "The loader refused it (`field`; nothing stored)", body = wismo_runtime::wire::ErrorBodyDto),
        (status = 404, description = "No such world or part", body = wismo_runtime::wire::ErrorBodyDto),
        (status = 409, description = "A shipped world (read-only)", body = wismo_runtime::wire::ErrorBodyDto),
    )
)]
pub(super) async fn put_initial_subject(
    State(state): State<AppState>,
    Path((name, subject)): Path<(String, String)>,
    Query(q): Query<EditorQuery>,
    body: Bytes,
) -> Result<Json<WorldDocumentDto>, ApiError> {
    let value = object_body(&body)?;
    let change = format!("PUT initial_state/{subject}");
    Ok(edit(&state, name, q, change, move |d| {
        if !d["initial_state"].is_object() {
            d["initial_state"] = Value::Object(serde_json::Map::new());
        }
        d["initial_state"][subject.as_str()] = value;
        Ok(())
    })
    .await?)
}

/// `DELETE /api/worlds/{name}/initial_state/{subject}`.
#[utoipa::path(
    delete,
    path = "/api/worlds/{name}/initial_state/{subject}",
    operation_id = "delete_world_initial_subject",
    tag = "worlds",
    params(
        ("name" = String, Path, description = "The world (the user's)"),
        ("subject" = String, Path, description = "An object, `robot` or `gripper`"),
        EditorQuery,
    ),
    responses(
        (status = 200, description = "The world as stored", body = WorldDocumentDto),
        (status = 404, description = "The subject has no initial state", body = wismo_runtime::wire::ErrorBodyDto),
        (status = 409, description = "A shipped world (read-only)", body = wismo_runtime::wire::ErrorBodyDto),
    )
)]
pub(super) async fn delete_initial_subject(
    State(state): State<AppState>,
    Path((name, subject)): Path<(String, String)>,
    Query(q): Query<EditorQuery>,
) -> Result<Json<WorldDocumentDto>, ApiError> {
    let change = format!("DELETE initial_state/{subject}");
    Ok(edit(&state, name, q, change, move |d| {
        d["initial_state"]
            .as_object_mut()
            .and_then(|m| m.remove(&subject))
            .map(drop)
            .ok_or_else(|| WorldsError::NotFound(format!("`{subject}` has no initial state")))
    })
    .await?)
}

/// Runs a change of the store off the async threads (it writes and syncs files).
async fn blocking<T: Send + 'static>(
    f: impl FnOnce() -> Result<T, WorldsError> + Send + 'static,
) -> Result<T, AppError> {
    tokio::task::spawn_blocking(f)
        .await
        .map_err(|e| AppError::internal(format!("worlds store: {e}")))?
        .map_err(AppError::from)
}

async fn edit(
    state: &AppState,
    name: String,
    q: EditorQuery,
    change: String,
    f: impl FnOnce(&mut Value) -> Result<(), WorldsError> + Send + 'static,
) -> Result<Json<WorldDocumentDto>, AppError> {
    let by = operator(q)?;
    let stored = changed(state, move |store| {
        store.edit(&name, by.as_deref(), &change, f)
    })
    .await?;
    let editor = state.worlds().editor(&stored.name);
    Ok(Json(WorldDocumentDto::from_stored(stored, editor)))
}

/// Runs a change of a stored world off the async threads, then brings the world's editing
/// cell (if the cell editor has one) up to date, so that its viewer shows the change at once.
async fn changed(
    state: &AppState,
    f: impl FnOnce(&wismo_runtime::worlds::WorldStore) -> Result<StoredWorld, WorldsError>
    + Send
    + 'static,
) -> Result<StoredWorld, AppError> {
    let state = state.clone();
    tokio::task::spawn_blocking(move || {
        let stored = f(state.worlds())?;
        state
            .editing()
            .refresh(&state.editing_cells(), &stored.name);
        Ok(stored)
    })
    .await
    .map_err(|e| AppError::internal(format!("worlds store: {e}")))?
}

/// The `?operator=` of a change, checked.
fn operator(q: EditorQuery) -> Result<Option<String>, AppError> {
    if let Some(op) = &q.operator {
        super::sessions::check_operator("operator", op)?;
    }
    Ok(q.operator)
}

/// `POST /api/worlds/{name}/control?operator=`: the operator takes control of editing the
/// world; while they hold it, changes by anyone else (or naming nobody) are refused with 409
/// and `controller`.
#[utoipa::path(
    post,
    path = "/api/worlds/{name}/control",
    operation_id = "control_world",
    tag = "worlds",
    params(("name" = String, Path, description = "The world (the user's)"), EditorQuery),
    responses(
        (status = 200, description = "The world, its editor now the operator", body = WorldDocumentDto),
        (status = 400, description = "No or a bad operator", body = wismo_runtime::wire::ErrorBodyDto),
        (status = 404, description = "No such world", body = wismo_runtime::wire::ErrorBodyDto),
        (status = 409, description = "Another operator controls it (`controller`), or a shipped world", body = wismo_runtime::wire::ErrorBodyDto),
    )
)]
pub(super) async fn control(
    State(state): State<AppState>,
    Path(name): Path<String>,
    Query(q): Query<EditorQuery>,
) -> Result<Json<WorldDocumentDto>, ApiError> {
    let op = operator(q)?.ok_or_else(|| AppError::BadField {
        field: "operator".into(),
        message: "`?operator=` names who takes control".into(),
    })?;
    let store = state.worlds();
    store.take_control(&name, &op)?;
    Ok(Json(WorldDocumentDto::from_stored(
        store.read(&name)?,
        Some(op),
    )))
}

/// `POST /api/worlds/{name}/release?operator=`: the operator gives the control back.
#[utoipa::path(
    post,
    path = "/api/worlds/{name}/release",
    operation_id = "release_world",
    tag = "worlds",
    params(("name" = String, Path, description = "The world (the user's)"), EditorQuery),
    responses(
        (status = 200, description = "The world, nobody its editor", body = WorldDocumentDto),
        (status = 400, description = "No or a bad operator", body = wismo_runtime::wire::ErrorBodyDto),
        (status = 404, description = "No such world", body = wismo_runtime::wire::ErrorBodyDto),
        (status = 409, description = "Another operator controls it (`controller`)", body = wismo_runtime::wire::ErrorBodyDto),
    )
)]
pub(super) async fn release(
    State(state): State<AppState>,
    Path(name): Path<String>,
    Query(q): Query<EditorQuery>,
) -> Result<Json<WorldDocumentDto>, ApiError> {
    let op = operator(q)?.ok_or_else(|| AppError::BadField {
        field: "operator".into(),
        message: "`?operator=` names who releases control".into(),
    })?;
    let store = state.worlds();
    let stored = store.read(&name)?;
    store.release_control(&name, &op)?;
    Ok(Json(WorldDocumentDto::from_stored(stored, None)))
}

/// The body as a JSON object.
fn object_body(body: &Bytes) -> Result<Value, AppError> {
    let value: Value = super::parse_json(body)?;
    if value.is_object() {
        Ok(value)
    } else {
        Err(AppError::BadRequest(
            "the body must be a JSON object".into(),
        ))
    }
}

fn check_positions_section(section: &str) -> Result<(), AppError> {
    if matches!(section, "classes" | "objects") {
        Ok(())
    } else {
        Err(AppError::NotFound(format!(
            "`{section}` have no positions; classes and objects do"
        )))
    }
}

fn not_an_object(section: &str, item: &str) -> WorldsError {
    WorldsError::Invalid {
        field: format!("{section}.{item}"),
        reason: format!("{section} entry `{item}` is not a JSON object"),
    }
}

fn section_mut<'a>(d: &'a mut Value, section: &str) -> Result<&'a mut Vec<Value>, WorldsError> {
    if d[section].is_null() {
        d[section] = Value::Array(Vec::new());
    }
    d[section]
        .as_array_mut()
        .ok_or_else(|| WorldsError::Invalid {
            field: section.to_owned(),
            reason: format!("the world's `{section}` is not a list"),
        })
}

fn position_of(list: &[Value], item: &str) -> Option<usize> {
    list.iter().position(|e| e["name"].as_str() == Some(item))
}

fn entry_mut<'a>(
    d: &'a mut Value,
    section: &str,
    item: &str,
) -> Result<&'a mut Value, WorldsError> {
    let list = section_mut(d, section)?;
    let i = position_of(list, item)
        .ok_or_else(|| WorldsError::NotFound(format!("no {section} entry `{item}`")))?;
    Ok(&mut list[i])
}

/// Puts `value` as the entry `item` of `section` (replacing one of that name, else appended);
/// its `name` must be `item` or absent.
fn put_named(
    d: &mut Value,
    section: &str,
    item: &str,
    mut value: Value,
) -> Result<(), WorldsError> {
    match value.get("name") {
        None => {
            value["name"] = Value::String(item.to_owned());
        }
        Some(Value::String(n)) if n == item => {}
        Some(other) => {
            return Err(WorldsError::Invalid {
                field: "name".into(),
                reason: format!("the body names `{other}`, the path `{item}`"),
            });
        }
    }
    let list = section_mut(d, section)?;
    match position_of(list, item) {
        Some(i) => list[i] = value,
        None => list.push(value),
    }
    Ok(())
}

/// `PUT /api/worlds/{name}/parts/{file}`: a CAD part (binary or ASCII STL, OBJ) for the world,
/// stored as `parts/<file>` once it reads as a mesh (at most 64 MiB and 200 000 triangles; this
/// route's body limit, not the API's 256 KiB); an object then uses it with
/// `"geometry": {"mesh": {"file": "parts/<file>", "scale": …}}`.
#[utoipa::path(
    put,
    path = "/api/worlds/{name}/parts/{file}",
    operation_id = "put_world_part_file",
    tag = "worlds",
    params(
        ("name" = String, Path, description = "The world (the user's)"),
        ("file" = String, Path, description = "The part's file name, ending in .stl or .obj"),
        EditorQuery,
    ),
    request_body(content = Vec<u8>, content_type = "application/octet-stream", description = "The file's bytes"),
    responses(
        (status = 201, description = "Stored: its path in the document's terms, its triangles and warnings", body = wismo_runtime::wire::StoredPartDto),
        (status = 400, description = "Not a usable mesh (`field` = `body` or `file`, the reason)", body = wismo_runtime::wire::ErrorBodyDto),
        (status = 404, description = "No such world", body = wismo_runtime::wire::ErrorBodyDto),
        (status = 409, description = "A shipped world, or another operator controls it", body = wismo_runtime::wire::ErrorBodyDto),
        (status = 413, description = "Over 64 MiB", body = wismo_runtime::wire::ErrorBodyDto),
    )
)]
pub(super) async fn put_mesh(
    State(state): State<AppState>,
    Path((name, file)): Path<(String, String)>,
    Query(q): Query<EditorQuery>,
    body: Bytes,
) -> Result<(StatusCode, Json<wismo_runtime::wire::StoredPartDto>), ApiError> {
    let by = operator(q)?;
    let store = state.worlds().clone();
    let (path, triangles, warnings) =
        blocking(move || store.put_part(&name, by.as_deref(), &file, &body)).await?;
    Ok((
        StatusCode::CREATED,
        Json(wismo_runtime::wire::StoredPartDto {
            file: path,
            triangles,
            warnings,
        }),
    ))
}

/// `GET /api/worlds/{name}/parts/{file}`: how the latest upload of the part goes — its import's
/// stage and fraction while the `PUT` runs, then `stored` (triangles, warnings) or `refused`
/// (the reason).
#[utoipa::path(
    get,
    path = "/api/worlds/{name}/parts/{file}",
    operation_id = "get_world_part_upload",
    tag = "worlds",
    params(
        ("name" = String, Path, description = "The world"),
        ("file" = String, Path, description = "The part's file name"),
    ),
    responses(
        (status = 200, description = "The upload's progress or outcome", body = wismo_runtime::wire::PartUploadDto),
        (status = 404, description = "No such world, part or upload", body = wismo_runtime::wire::ErrorBodyDto),
    )
)]
pub(super) async fn part_upload(
    State(state): State<AppState>,
    Path((name, file)): Path<(String, String)>,
) -> Result<Json<wismo_runtime::wire::PartUploadDto>, ApiError> {
    let store = state.worlds().clone();
    let f = file.clone();
    let upload = blocking(move || store.part_upload(&name, &f)).await?;
    Ok(Json(wismo_runtime::wire::PartUploadDto::from_upload(
        &file, upload,
    )))
}
