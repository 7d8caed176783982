//! The REST handlers under `/api`.
//!
//! To add an endpoint: write a handler here (or in its own module) returning
//! `Result<Json<SomeDto>, AppError>`, and add one `.route(...)` line to [`routes`].

use axum::extract::{OriginalUri, State};
use axum::http::Method;
use axum::routing::get;
use axum::{Json, Router};

use crate::dto::{RobotStateDto, VizDto, WorldDto};
use crate::error::AppError;
use crate::state::AppState;

/// The `/api` routes (nested under `/api` by [`crate::router`]).
pub(crate) fn routes() -> Router<AppState> {
    Router::new()
        .route("/world", get(world))
        .route(
            "/world/obstacles",
            get(crate::obstacles::list).post(crate::obstacles::drop_obstacle),
        )
        .route(
            "/world/obstacles/{name}",
            axum::routing::put(crate::obstacles::move_obstacle)
                .delete(crate::obstacles::remove_obstacle),
        )
        .route("/robot/state", get(robot_state))
        .route("/viz", get(viz))
        .route("/plans", axum::routing::post(crate::plans::create))
        .route("/sessions/{id}", get(crate::plans::get))
        .route("/sessions/{id}/events", get(crate::plans::events))
        .route(
            "/sessions/{id}/{command}",
            axum::routing::post(crate::plans::command),
        )
        .route("/plan", axum::routing::post(crate::api_plan::plan))
        .route("/teach", axum::routing::post(crate::teach_api::create))
        .route("/teach/{id}", get(crate::teach_api::get))
        .route("/teach/{id}/events", get(crate::teach_api::events))
        .route(
            "/teach/{id}/{command}",
            axum::routing::post(crate::teach_api::command),
        )
        .route("/rules", get(crate::rules_api::index))
        .route("/rules/graph", get(crate::rules_api::graph))
        .route("/recordings", get(crate::recordings::index))
        .route("/recordings/{file}", get(crate::recordings::download))
        .route(
            "/recordings/{log}/rrd",
            axum::routing::post(crate::recordings::recreate),
        )
        .fallback(not_found)
        .method_not_allowed_fallback(method_not_allowed)
}

/// `GET /api/world`: classes, objects with resolved positions, robot joints and limits, the
/// initial symbolic state, the radar and the boxes users have put into the cell.
async fn world(State(state): State<AppState>) -> Json<WorldDto> {
    let mut world = state.world_dto().clone();
    world.obstacles = crate::obstacles::obstacle_dtos(&state);
    Json(world)
}

/// `GET /api/robot/state`: joints, TCP and wrist pose, gripper width.
async fn robot_state(State(state): State<AppState>) -> Json<RobotStateDto> {
    Json(state.robot_state_dto())
}

/// `GET /api/viz`: the embedded viewer's URL, the live stream and the recording.
async fn viz(State(state): State<AppState>) -> Json<VizDto> {
    Json(state.viz_dto().clone())
}

/// Every unknown `/api/...` path: a JSON 404, not the static file server's HTML.
async fn not_found(OriginalUri(uri): OriginalUri) -> AppError {
    AppError::NotFound(format!("no API endpoint {}", uri.path()))
}

/// A known path with the wrong method: a JSON 405.
async fn method_not_allowed(method: Method, OriginalUri(uri): OriginalUri) -> AppError {
    AppError::MethodNotAllowed(format!("{method} is not allowed on {}", uri.path()))
}
