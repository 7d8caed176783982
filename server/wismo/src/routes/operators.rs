//! The declared operators over REST: `GET /api/operators` lists them (the plan editor's list),
//! `POST /api/operators` declares a new one from its rule text (writes need the token).
//!
//! The operators are the library's ([`wismo_runtime::library`]): the shipped declarations in
//! `rules/operators/` and those declared here, saved in the learned folder's `operators/`. A
//! declared operator is in the library at once: the next plan may use it.

use axum::Json;
use axum::body::Bytes;
use axum::extract::{Query, State};
use axum::http::StatusCode;

use super::parse_json;
use wismo_runtime::error::AppError;

use crate::api_error::ApiError;
use wismo_runtime::state::AppState;
use wismo_runtime::wire::{ByQuery, DeclareOperatorRequest, OperatorDto, operator_dto};

/// `GET /api/operators`: every declared operator, in declaration order.
#[utoipa::path(
    get,
    path = "/api/operators",
    operation_id = "list_operators",
    tag = "operators",
    responses((status = 200, description = "The declared operators, shipped ones first", body = Vec<OperatorDto>))
)]
pub(super) async fn list(State(state): State<AppState>) -> Json<Vec<OperatorDto>> {
    let v = state.library().current();
    Json(v.operators.iter().map(operator_dto).collect())
}

/// `POST /api/operators`: 201 with the new operator; 400 for a malformed declaration (its
/// `file:line:col` diagnostics, the file being `text`), 409 for a name already declared.
#[utoipa::path(
    post,
    path = "/api/operators",
    operation_id = "declare_operator",
    tag = "operators",
    params(ByQuery),
    request_body(
        content = DeclareOperatorRequest,
        example = json!({"text": "operator inspect\n  summary \"hold the part up to the camera, then put it back\"\n  roles gripped ?g isa part, target ?t isa object\n  goal state ?g.inspected == ?t\n       state gripper.holding == none\n       state robot.at == pre(?g)\n"})
    ),
    responses(
        (status = 201, description = "Declared, saved and usable in a plan", body = OperatorDto),
        (status = 400, description = "Malformed: the diagnostics name `text:line:col`", body = wismo_runtime::wire::ErrorBodyDto),
        (status = 409, description = "An operator of that name is declared", body = wismo_runtime::wire::ErrorBodyDto)
    )
)]
pub(super) async fn declare(
    State(state): State<AppState>,
    Query(q): Query<ByQuery>,
    body: Bytes,
) -> Result<(StatusCode, Json<OperatorDto>), ApiError> {
    let req: DeclareOperatorRequest = parse_json(&body)?;
    let who = q.who();
    let library = state.library().clone();
    let (_, op) = tokio::task::spawn_blocking(move || library.declare_operator(&req.text, &who))
        .await
        .map_err(|e| AppError::internal(format!("declaring the operator: {e}")))??;
    tracing::info!("operator `{}` declared", op.name);
    Ok((StatusCode::CREATED, Json(operator_dto(&op))))
}
