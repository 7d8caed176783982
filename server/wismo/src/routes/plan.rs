//! `POST /api/plan`: plans a gross motion against a world's shared c-space scene (the server's,
//! or the one `"world"` names: its objects and the boxes users put into its cell), answers the
//! cell path, waypoints, trajectory, timings and the exact check, and shows the c-space in the
//! viewer (for the server's world).

use std::sync::atomic::Ordering;

use axum::Json;
use axum::extract::State;

use wismo_runtime::error::AppError;

use crate::api_error::ApiError;
use wismo_runtime::state::{AppState, MAX_WAITING_PLANS};
use wismo_runtime::wire::{PlanRequestDto, PlanResponseDto};

/// `POST /api/plan`: plans against the shared scene, answers the cell path, waypoints,
/// trajectory, timings, the exact check and the scene's state. 400 with the reason if there is
/// no motion (start or goal forbidden, unreachable) or the request is malformed; 429 when too
/// many requests wait; 503 when no plan is found within `time_limit_ms`.
#[utoipa::path(
    post,
    path = "/api/plan",
    operation_id = "plan_motion",
    tag = "plan",
    request_body(
        content = PlanRequestDto,
        examples(
            ("space-lab" = (
                summary = "space-lab: from the rack's probe_1 to above the freezer",
                value = json!({"from": "probe_1.pre", "to": "freezer.pre", "planner": "minpot"})
            )),
            ("coordinates" = (
                summary = "Tool points in metres, a time limit",
                value = json!({"from": "0.5,0.3,1.0", "to": "0.4,-0.4,1.0", "time_limit_ms": 10000})
            ))
        )
    ),
    responses(
        (status = 200, description = "The motion, its trajectory and the exact check", body = PlanResponseDto),
        (status = 400, description = "No motion (start or goal forbidden, unreachable) or a malformed request", body = wismo_runtime::wire::ErrorBodyDto),
        (status = 415, description = "The body is not `application/json`", body = wismo_runtime::wire::ErrorBodyDto),
        (status = 422, description = "A field is missing, unknown or of the wrong type", body = wismo_runtime::wire::ErrorBodyDto),
        (status = 429, description = "Too many motions are waiting to be planned", body = wismo_runtime::wire::ErrorBodyDto),
        (status = 503, description = "No plan within the time limit", body = wismo_runtime::wire::ErrorBodyDto)
    )
)]
pub async fn plan(
    State(state): State<AppState>,
    Json(req): Json<PlanRequestDto>,
) -> Result<Json<PlanResponseDto>, ApiError> {
    let limit_ms = req.time_limit_ms.unwrap_or(5_000);
    if !(1..=30_000).contains(&limit_ms) {
        return Err(ApiError(AppError::BadRequest(format!(
            "at `time_limit_ms`: {limit_ms} is outside 1..=30000"
        ))));
    }
    let limit = std::time::Duration::from_millis(limit_ms);
    let started = tokio::time::Instant::now();
    // Planning is CPU work: a few plan at once, a bounded number wait for their turn (a plan
    // takes about a millisecond), the rest are told to come back.
    let waiting = state.plans_waiting().fetch_add(1, Ordering::AcqRel);
    let permit = if waiting >= MAX_WAITING_PLANS {
        None
    } else {
        tokio::time::timeout(limit, state.planning().acquire())
            .await
            .ok()
            .and_then(Result::ok)
    };
    state.plans_waiting().fetch_sub(1, Ordering::AcqRel);
    let Some(_permit) = permit else {
        if waiting >= MAX_WAITING_PLANS {
            return Err(ApiError(AppError::TooManyRequests(format!(
                "{MAX_WAITING_PLANS} motions are waiting to be planned; try again shortly"
            ))));
        }
        return Err(ApiError(AppError::Unavailable(format!(
            "no plan within {limit_ms} ms (waiting for other plans)"
        ))));
    };
    // Synchronous work (the first request of a server may wait for the scene's build): keep it
    // off the reactor.
    let st = state.clone();
    let task = tokio::task::spawn_blocking(move || {
        let cell = st.live_cell(req.world.as_deref(), "world")?;
        let (dto, scene, plan) = cell.scene.plan(&req)?;
        // The viewer of the server's world shows the c-space, the fields and the path of its
        // latest plan.
        if cell.home {
            let label = format!("{} → {}", dto.from.spec, dto.to.spec);
            st.plan_view().show(scene, &plan, label);
        }
        Ok::<_, AppError>(dto)
    });
    let rest = limit.saturating_sub(started.elapsed());
    let result = tokio::time::timeout(rest, task)
        .await
        .map_err(|_| AppError::Unavailable(format!("no plan within {limit_ms} ms")))?
        .map_err(|e| AppError::Internal(anyhow::anyhow!("planning task failed: {e}")))?;
    Ok(Json(result?))
}
