//! The REST and WebSocket routes under `/api`: one module per resource, thin — parse the
//! request, call a service, answer with a wire type.
//!
//! To add an endpoint: a handler in its resource's module returning `Result<Json<SomeDto>,
//! ApiError>` (`?` turns the runtime's `AppError` into one), and one `.route(...)` line in
//! [`routes`].

mod debug;
mod jog;
mod live;
mod obstacles;
mod openapi;
mod operators;
mod plan;
mod plan_check;
mod recordings;
mod rules;
mod sessions;
mod world;
mod worlds;
pub(crate) mod ws;

use axum::Router;
use axum::body::Bytes;
use axum::extract::OriginalUri;
use axum::http::Method;
use axum::routing::{delete, get, post, put};

use wismo_runtime::error::AppError;

use crate::api_error::ApiError;
use wismo_runtime::state::AppState;

pub(crate) use live::live_stream;

/// The `/api` routes (nested under `/api` by [`crate::router`]).
pub(crate) fn routes() -> Router<AppState> {
    Router::new()
        .route("/world", get(world::world))
        .route(
            "/world/obstacles",
            get(obstacles::list).post(obstacles::drop_obstacle),
        )
        .route(
            "/world/obstacles/{name}",
            put(obstacles::move_obstacle).delete(obstacles::remove_obstacle),
        )
        .route("/robot/state", get(world::robot_state))
        .route("/viz", get(world::viz))
        .route("/plans", post(sessions::create))
        .route("/plans/check", post(plan_check::check))
        .route("/sessions", get(sessions::list))
        .route("/sessions/{id}", get(sessions::get))
        .route("/sessions/{id}/events", get(sessions::events))
        .route("/sessions/{id}/agenda", get(debug::agenda))
        .route(
            "/sessions/{id}/breakpoints",
            get(debug::breakpoints).put(debug::set_breakpoints),
        )
        .route("/sessions/{id}/firings", get(debug::firings))
        .route("/sessions/{id}/situation", get(debug::situation))
        .route("/sessions/{id}/{command}", post(sessions::command))
        // `/api/teach` is the documented alias of the one session runtime for teaching:
        // paused, with the teaching rule set, an operator in control.
        .route("/teach", post(sessions::create_teaching))
        .route("/teach/{id}", get(sessions::get))
        .route("/teach/{id}/events", get(sessions::events))
        .route("/teach/{id}/{command}", post(sessions::command))
        .route("/plan", post(plan::plan))
        .route("/operators", get(operators::list).post(operators::declare))
        .route("/rules", get(rules::index))
        .route("/rules/graph", get(rules::graph))
        .route("/rules/undo-accept", post(rules::undo_accept))
        .route("/rules/reload", post(rules::reload))
        .route(
            "/rules/demonstrations/{demonstration}",
            delete(rules::delete_demonstration),
        )
        .route(
            "/rules/{name}",
            delete(rules::delete_rule).put(rules::edit_rule),
        )
        .route("/rules/{name}/{change}", post(rules::change_rule))
        .route("/recordings", get(recordings::index))
        .route("/recordings/{file}", get(recordings::download))
        .route("/recordings/{log}/rrd", post(recordings::recreate))
        .route("/openapi.json", get(openapi::document))
        .route("/worlds", get(worlds::list).post(worlds::create))
        .route(
            "/worlds/{name}",
            get(worlds::get).put(worlds::replace).delete(worlds::delete),
        )
        .route("/worlds/{name}/undo", post(worlds::undo))
        .route(
            "/worlds/{name}/parts/{file}",
            put(worlds::put_mesh)
                .layer(axum::extract::DefaultBodyLimit::max(
                    wismo_robot::MAX_MESH_BYTES,
                ))
                .get(worlds::part_upload),
        )
        .route("/worlds/{name}/control", post(worlds::control))
        .route("/worlds/{name}/release", post(worlds::release))
        .route("/worlds/{name}/history", get(worlds::history))
        .route("/worlds/{name}/arm", get(jog::arm))
        .route("/worlds/{name}/jog", post(jog::jog))
        .route("/worlds/{name}/capture", post(jog::capture))
        .route(
            "/worlds/{name}/initial_state",
            put(worlds::put_initial_state),
        )
        .route(
            "/worlds/{name}/initial_state/{subject}",
            put(worlds::put_initial_subject).delete(worlds::delete_initial_subject),
        )
        .route(
            "/worlds/{name}/{section}/{item}",
            put(worlds::put_part).delete(worlds::delete_part),
        )
        .route(
            "/worlds/{name}/{section}/{item}/positions/{position}",
            put(worlds::put_position).delete(worlds::delete_position),
        )
        .fallback(not_found)
        .method_not_allowed_fallback(method_not_allowed)
}

/// Every unknown `/api/...` path: a JSON 404, not the static file server's HTML.
async fn not_found(OriginalUri(uri): OriginalUri) -> ApiError {
    ApiError(AppError::NotFound(format!(
        "no API endpoint {}",
        uri.path()
    )))
}

/// A known path with the wrong method: a JSON 405.
async fn method_not_allowed(method: Method, OriginalUri(uri): OriginalUri) -> ApiError {
    ApiError(AppError::MethodNotAllowed(format!(
        "{method} is not allowed on {}",
        uri.path()
    )))
}

/// A JSON body, with the path of the first bad field in the error (`at `x.y`: …`).
pub(crate) fn parse_json<T: serde::de::DeserializeOwned>(body: &Bytes) -> Result<T, AppError> {
    if body.is_empty() {
        return parse_json(&Bytes::from_static(b"{}"));
    }
    let text = std::str::from_utf8(body)
        .map_err(|_| AppError::BadRequest("the body is not valid UTF-8".into()))?;
    let de = &mut serde_json::Deserializer::from_str(text);
    serde_path_to_error::deserialize(de).map_err(|e| {
        let field = e.path().to_string();
        AppError::BadField {
            message: format!("at `{field}`: {}", e.inner()),
            field,
        }
    })
}
