//! `GET /api/world` (`?world=` for any listed world's model), `GET /api/robot/state`, `GET /api/viz`.

use axum::Json;
use axum::extract::{Query, State};

use wismo_runtime::error::AppError;

use crate::api_error::ApiError;
use wismo_runtime::state::AppState;
use wismo_runtime::wire::{RobotStateDto, VizDto, WorldDto, WorldQuery};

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
        (status = 200, description = "The world, the robot and the boxes in the cell", body = wismo_runtime::wire::WorldDto),
        (status = 400, description = "`world` names no world, or one that does not load", body = wismo_runtime::wire::ErrorBodyDto),
    )
)]
pub(super) async fn world(
    State(state): State<AppState>,
    Query(q): Query<WorldQuery>,
) -> Result<Json<WorldDto>, ApiError> {
    if let Some(name) = q.world.filter(|w| w != state.world().name()) {
        let world = other_world(&state, name).await?;
        return Ok(Json(WorldDto::from_world(&world)));
    }
    let mut world = state.world_dto().clone();
    world.obstacles = super::obstacles::obstacle_dtos(&state);
    world.robot.branch_in_use = state.robot_state_dto().branch;
    Ok(Json(world))
}

/// `GET /api/robot/state`: joints, TCP and wrist pose, gripper width. Without `?world=`, the
/// server's world's arm as its latest session moves it; `?world=NAME`: the arm of that world's
/// editing cell (the cell editor's; at home until jogged).
#[utoipa::path(
    get,
    path = "/api/robot/state",
    operation_id = "get_robot_state",
    tag = "world",
    params(WorldQuery),
    responses(
        (status = 200, description = "Where the arm is", body = wismo_runtime::wire::RobotStateDto),
        (status = 400, description = "`world` names no world, or one that does not load", body = wismo_runtime::wire::ErrorBodyDto),
    )
)]
pub(super) async fn robot_state(
    State(state): State<AppState>,
    Query(q): Query<WorldQuery>,
) -> Result<Json<RobotStateDto>, ApiError> {
    let Some(name) = q.world.filter(|w| w != state.world().name()) else {
        return Ok(Json(state.robot_state_dto()));
    };
    let pose = state.editing().pose(&name);
    let world = other_world(&state, name).await?;
    let robot = world.robot();
    let (joints, width) = pose.map_or_else(
        || (world.home_joints(), robot.gripper().max_width_m),
        |(joints, width, _)| (joints, width),
    );
    Ok(Json(RobotStateDto::from_state(robot, &joints, width)))
}

/// `GET /api/viz`: the embedded viewer's URL, the live stream and the recording's name. The one
/// live stream carries every recording: the server's world's, each session's, each editing
/// cell's; `recording_id` names the one that shows the world `?world=` names now (its editing
/// cell's, once the cell editor has one; the server's own for the server's world).
#[utoipa::path(
    get,
    path = "/api/viz",
    operation_id = "get_viz",
    tag = "world",
    params(WorldQuery),
    responses((status = 200, description = "The viewer and the live stream", body = wismo_runtime::wire::VizDto))
)]
pub(super) async fn viz(
    State(state): State<AppState>,
    Query(q): Query<WorldQuery>,
) -> Json<VizDto> {
    let mut dto = state.viz_dto().clone();
    if let Some(name) = q.world.filter(|w| w != state.world().name()) {
        dto.recording_id = state.editing().pose(&name).map(|(_, _, id)| id);
    }
    Json(dto)
}

/// Another world's model from the store (a 400 on `world` if it does not load).
async fn other_world(state: &AppState, name: String) -> Result<wismo_robot::World, AppError> {
    let store = state.worlds().clone();
    tokio::task::spawn_blocking(move || store.load(&name))
        .await
        .map_err(|e| AppError::internal(format!("worlds store: {e}")))?
        .map_err(|e| AppError::BadField {
            field: "world".into(),
            message: e.to_string(),
        })
}
