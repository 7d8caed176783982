//! `GET /api/world`, `GET /api/robot/state`, `GET /api/viz`.

use axum::Json;
use axum::extract::State;

use crate::state::AppState;
use crate::wire::{RobotStateDto, VizDto, WorldDto};

/// `GET /api/world`: classes, objects with resolved positions, robot joints and limits, the
/// initial symbolic state, the radar and the boxes users have put into the cell; the robot's
/// derived kinematics and the branch the arm is on now.
pub(super) async fn world(State(state): State<AppState>) -> Json<WorldDto> {
    let mut world = state.world_dto().clone();
    world.obstacles = super::obstacles::obstacle_dtos(&state);
    world.robot.branch_in_use = state.robot_state_dto().branch;
    Json(world)
}

/// `GET /api/robot/state`: joints, TCP and wrist pose, gripper width.
pub(super) async fn robot_state(State(state): State<AppState>) -> Json<RobotStateDto> {
    Json(state.robot_state_dto())
}

/// `GET /api/viz`: the embedded viewer's URL, the live stream and the recording's name.
pub(super) async fn viz(State(state): State<AppState>) -> Json<VizDto> {
    Json(state.viz_dto().clone())
}
