//! `GET /api/world` (`?world=` for any listed world's model), `GET /api/robot/state`, `GET /api/viz`.

use axum::Json;
use axum::extract::{Query, State};

use crate::error::AppError;
use crate::state::AppState;
use crate::wire::{RobotStateDto, VizDto, WorldDto, WorldQuery};

/// `GET /api/world`: classes, objects with resolved positions, robot joints and limits, the
/// initial symbolic state, the radar and the boxes users have put into the cell; the robot's
/// derived kinematics and the branch the arm is on now. `?world=NAME` reads the model of any
/// world of `GET /api/worlds` instead (as it is stored: no boxes, the arm at home).
#[utoipa::path(
    get,
    path = "/api/world",
    operation_id = "get_world",
    tag = "world",
    params(WorldQuery),
    responses(
        (status = 200, description = "The world, the robot and the boxes in the cell", body = crate::wire::WorldDto),
        (status = 400, description = "`world` names no world, or one that does not load", body = crate::wire::ErrorBodyDto),
    )
)]
pub(super) async fn world(
    State(state): State<AppState>,
    Query(q): Query<WorldQuery>,
) -> Result<Json<WorldDto>, AppError> {
    if let Some(name) = q.world.filter(|w| w != state.world().name()) {
        let store = state.worlds().clone();
        let world = tokio::task::spawn_blocking(move || store.load(&name))
            .await
            .map_err(|e| AppError::internal(format!("worlds store: {e}")))?
            .map_err(|e| AppError::BadField {
                field: "world".into(),
                message: e.to_string(),
            })?;
        return Ok(Json(WorldDto::from_world(&world)));
    }
    let mut world = state.world_dto().clone();
    world.obstacles = super::obstacles::obstacle_dtos(&state);
    world.robot.branch_in_use = state.robot_state_dto().branch;
    Ok(Json(world))
}

/// `GET /api/robot/state`: joints, TCP and wrist pose, gripper width.
#[utoipa::path(
    get,
    path = "/api/robot/state",
    operation_id = "get_robot_state",
    tag = "world",
    responses((status = 200, description = "Where the arm is", body = crate::wire::RobotStateDto))
)]
pub(super) async fn robot_state(State(state): State<AppState>) -> Json<RobotStateDto> {
    Json(state.robot_state_dto())
}

/// `GET /api/viz`: the embedded viewer's URL, the live stream and the recording's name.
#[utoipa::path(
    get,
    path = "/api/viz",
    operation_id = "get_viz",
    tag = "world",
    responses((status = 200, description = "The viewer and the live stream", body = crate::wire::VizDto))
)]
pub(super) async fn viz(State(state): State<AppState>) -> Json<VizDto> {
    Json(state.viz_dto().clone())
}
