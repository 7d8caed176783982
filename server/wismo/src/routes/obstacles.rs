//! `GET|POST /api/world/obstacles`, `PUT|DELETE /api/world/obstacles/{name}`: users drop boxes on
//! the table, move them and take them away while the arm works.
//!
//! The boxes go onto the [`SharedTable`] of a world's cell — the server's, or another's named by
//! `?world=` — the actual cell's ground truth: every simulated cell attached to it (each plan
//! session's in that world) picks a change up at its next 10 ms control step, and its radar
//! reports it to the path planner at the next scan. The world's c-space scene for
//! `POST /api/plan` takes the change at once, re-mapping that box's layer only. Bodies are parsed
//! here once (`deny_unknown_fields`, units in names); every failure answers `{"error": "..."}`
//! with a 4xx status.

use axum::Json;
use axum::body::Bytes;
use axum::extract::{Path, Query, State};
use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};
use wismo_cell::{SharedTable, TableBox, TableError};
use wismo_robot::{Point3, Vec3};

use wismo_runtime::cells::LiveCell;
use wismo_runtime::state::AppState;
use wismo_runtime::wire::{DropObstacleRequest, MoveObstacleRequest, ObstacleDto, WorldQuery};

/// An obstacle API failure: a 4xx status and `{"error": "..."}`.
#[derive(Debug, PartialEq)]
pub struct ObstacleError {
    status: StatusCode,
    message: String,
}

impl ObstacleError {
    fn new(status: StatusCode, message: impl Into<String>) -> Self {
        Self {
            status,
            message: message.into(),
        }
    }
}

impl From<TableError> for ObstacleError {
    fn from(e: TableError) -> Self {
        let status = match e {
            TableError::Duplicate(_) => StatusCode::CONFLICT,
            TableError::Unknown(_) => StatusCode::NOT_FOUND,
            TableError::Rejected { .. } => StatusCode::UNPROCESSABLE_ENTITY,
        };
        Self::new(status, e.to_string())
    }
}

impl From<wismo_runtime::AppError> for ObstacleError {
    fn from(e: wismo_runtime::AppError) -> Self {
        let status = StatusCode::from_u16(e.status()).unwrap_or(StatusCode::INTERNAL_SERVER_ERROR);
        Self::new(status, e.to_string())
    }
}

impl IntoResponse for ObstacleError {
    fn into_response(self) -> Response {
        (
            self.status,
            Json(serde_json::json!({ "error": self.message })),
        )
            .into_response()
    }
}

/// The boxes on the table of the server's world as the API reports them.
pub fn obstacle_dtos(state: &AppState) -> Vec<ObstacleDto> {
    let world = state.world_arc();
    state
        .table()
        .boxes()
        .iter()
        .map(|b| obstacle_dto(&world, b))
        .collect()
}

fn obstacle_dto(world: &wismo_robot::World, b: &TableBox) -> ObstacleDto {
    let half = b.size_m * 0.5;
    let surveyed = world.radar().is_some_and(|r| {
        (0..3).all(|k| {
            b.centre_m[k] + half[k] >= r.region_min_m[k]
                && b.centre_m[k] - half[k] <= r.region_max_m[k]
        })
    });
    ObstacleDto {
        name: b.name.clone(),
        size_m: b.size_m.into(),
        position_m: b.centre_m.coords.into(),
        surveyed,
    }
}

/// Shows the table's boxes in the viewer as they are now.
/// After a change of `cell`'s table: its plan scene re-maps the box, and the server's
/// recording (the live view of the server's world) shows the boxes.
fn changed(state: &AppState, cell: &LiveCell) {
    cell.scene.sync_table();
    if cell.home {
        show(state, &cell.table);
    }
}

fn show(state: &AppState, table: &SharedTable) {
    let boxes = table
        .boxes()
        .into_iter()
        .map(|b| (b.name, b.centre_m.coords.into(), b.size_m.into()))
        .collect();
    state
        .viz()
        .send(wismo_viz::VizCommand::LogTableBoxes(boxes));
}

fn valid_name(name: &str) -> Result<(), ObstacleError> {
    let ok = !name.is_empty()
        && name.len() <= 64
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
    if ok {
        Ok(())
    } else {
        Err(ObstacleError::new(
            StatusCode::BAD_REQUEST,
            format!("`name`: {name:?} must be 1-64 characters of A-Z, a-z, 0-9, `_` and `-`"),
        ))
    }
}

/// Parses and checks a drop request.
pub fn parse_drop(body: &[u8]) -> Result<DropObstacleRequest, ObstacleError> {
    let bad = |m: String| ObstacleError::new(StatusCode::BAD_REQUEST, m);
    let r: DropObstacleRequest =
        serde_json::from_slice(body).map_err(|e| bad(format!("invalid body: {e}")))?;
    valid_name(&r.name)?;
    if !r
        .size_m
        .iter()
        .all(|s| s.is_finite() && *s > 0.0 && *s <= 2.0)
    {
        return Err(bad(
            "`size_m`: each edge must be a finite number in (0, 2] metres".into(),
        ));
    }
    valid_position(&r.position_m)?;
    Ok(r)
}

fn valid_position(p: &[f64; 3]) -> Result<(), ObstacleError> {
    if p.iter().all(|x| x.is_finite() && x.abs() <= 10.0) {
        Ok(())
    } else {
        Err(ObstacleError::new(
            StatusCode::BAD_REQUEST,
            "`position_m`: coordinates must be finite and within 10 m of the origin",
        ))
    }
}

/// `GET /api/world/obstacles`: the boxes in the cell.
#[utoipa::path(
    get,
    path = "/api/world/obstacles",
    operation_id = "list_obstacles",
    tag = "obstacles",
    params(WorldQuery),
    responses(
        (status = 200, description = "The boxes in the cell", body = Vec<ObstacleDto>),
        (status = 400, description = "`world` names no world, or one that does not load", body = wismo_runtime::wire::ErrorBodyDto),
    )
)]
pub async fn list(
    State(state): State<AppState>,
    Query(q): Query<WorldQuery>,
) -> Result<Json<Vec<ObstacleDto>>, ObstacleError> {
    let cell = cell(&state, &q).await?;
    Ok(Json(
        cell.table
            .boxes()
            .iter()
            .map(|b| obstacle_dto(&cell.world, b))
            .collect(),
    ))
}

/// The live cell `?world=` names (the server's by default), off the async threads (another
/// world is read from the store).
async fn cell(state: &AppState, q: &WorldQuery) -> Result<LiveCell, ObstacleError> {
    let state = state.clone();
    let world = q.world.clone();
    tokio::task::spawn_blocking(move || state.live_cell(world.as_deref(), "world"))
        .await
        .map_err(|e| ObstacleError::new(StatusCode::INTERNAL_SERVER_ERROR, e.to_string()))?
        .map_err(ObstacleError::from)
}

/// `POST /api/world/obstacles`: 201 with the box, or 400 (malformed), 409 (name taken), 422
/// (it would land on the arm).
#[utoipa::path(
    post,
    path = "/api/world/obstacles",
    operation_id = "drop_obstacle",
    tag = "obstacles",
    request_body(
        content = DropObstacleRequest,
        example = json!({"name": "crate_1", "size_m": [0.1, 0.1, 0.1], "position_m": [0.5, 0.3, 0.85]})
    ),
    params(WorldQuery),
    responses(
        (status = 201, description = "The box is in the cell", body = ObstacleDto),
        (status = 400, description = "Malformed: the message names the field", body = wismo_runtime::wire::ErrorBodyDto),
        (status = 409, description = "A box of that name is in the cell", body = wismo_runtime::wire::ErrorBodyDto),
        (status = 422, description = "It would land on the arm", body = wismo_runtime::wire::ErrorBodyDto)
    )
)]
pub async fn drop_obstacle(
    State(state): State<AppState>,
    Query(q): Query<WorldQuery>,
    body: Bytes,
) -> Result<(StatusCode, Json<ObstacleDto>), ObstacleError> {
    let r = parse_drop(&body)?;
    let cell = cell(&state, &q).await?;
    let b = TableBox {
        name: r.name,
        size_m: Vec3::from(r.size_m),
        centre_m: Point3::from(r.position_m),
    };
    cell.table.drop_box(cell.world.robot(), b.clone())?;
    changed(&state, &cell);
    tracing::info!(
        "box `{}` dropped at {:?} in `{}`",
        b.name,
        r.position_m,
        cell.world.name()
    );
    Ok((StatusCode::CREATED, Json(obstacle_dto(&cell.world, &b))))
}

/// `PUT /api/world/obstacles/{name}`: moves a box; 200 with it, or 400/404/422.
#[utoipa::path(
    put,
    path = "/api/world/obstacles/{name}",
    operation_id = "move_obstacle",
    tag = "obstacles",
    params(("name" = String, Path, description = "The box's name"), WorldQuery),
    request_body(content = MoveObstacleRequest, example = json!({"position_m": [0.5, -0.3, 0.85]})),
    responses(
        (status = 200, description = "The box at its new place", body = ObstacleDto),
        (status = 400, description = "Malformed: the message names the field", body = wismo_runtime::wire::ErrorBodyDto),
        (status = 404, description = "No box of that name", body = wismo_runtime::wire::ErrorBodyDto),
        (status = 422, description = "It would land on the arm", body = wismo_runtime::wire::ErrorBodyDto)
    )
)]
pub async fn move_obstacle(
    State(state): State<AppState>,
    Path(name): Path<String>,
    Query(q): Query<WorldQuery>,
    body: Bytes,
) -> Result<Json<ObstacleDto>, ObstacleError> {
    valid_name(&name)?;
    let r: MoveObstacleRequest = serde_json::from_slice(&body)
        .map_err(|e| ObstacleError::new(StatusCode::BAD_REQUEST, format!("invalid body: {e}")))?;
    valid_position(&r.position_m)?;
    let cell = cell(&state, &q).await?;
    cell.table
        .move_box(cell.world.robot(), &name, Point3::from(r.position_m))?;
    changed(&state, &cell);
    let moved = cell
        .table
        .boxes()
        .into_iter()
        .find(|b| b.name == name)
        .ok_or_else(|| ObstacleError::from(TableError::Unknown(name.clone())))?;
    Ok(Json(obstacle_dto(&cell.world, &moved)))
}

/// `DELETE /api/world/obstacles/{name}`: 204, or 400/404.
#[utoipa::path(
    delete,
    path = "/api/world/obstacles/{name}",
    operation_id = "remove_obstacle",
    tag = "obstacles",
    params(("name" = String, Path, description = "The box's name"), WorldQuery),
    responses(
        (status = 204, description = "The box is gone"),
        (status = 400, description = "Not a box name, or a bad `world`", body = wismo_runtime::wire::ErrorBodyDto),
        (status = 404, description = "No box of that name", body = wismo_runtime::wire::ErrorBodyDto)
    )
)]
pub async fn remove_obstacle(
    State(state): State<AppState>,
    Path(name): Path<String>,
    Query(q): Query<WorldQuery>,
) -> Result<StatusCode, ObstacleError> {
    valid_name(&name)?;
    let cell = cell(&state, &q).await?;
    cell.table.remove_box(&name)?;
    changed(&state, &cell);
    Ok(StatusCode::NO_CONTENT)
}
