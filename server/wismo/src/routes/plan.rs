//! `POST /api/plan`: plans a gross motion in the loaded world, answers the cell path,
//! waypoints, trajectory, timings and the exact check, and shows the c-space in the viewer.

use axum::Json;
use axum::extract::State;
use wismo_viz::{CSpaceViz, VizCommand};

use crate::error::AppError;
use crate::motion::{PlanFailure, PlanRequestDto, PlanResponseDto, plan_in_world};
use crate::state::AppState;

/// `POST /api/plan`: plans in the loaded world (its obstacles as modelled), answers the cell
/// path, waypoints, trajectory, timings and the exact check. 400 with the reason if there is no
/// motion (start or goal forbidden, unreachable) or the request is malformed.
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
        (status = 400, description = "No motion (start or goal forbidden, unreachable) or a malformed request", body = crate::wire::ErrorBodyDto),
        (status = 415, description = "The body is not `application/json`", body = crate::wire::ErrorBodyDto),
        (status = 422, description = "A field is missing, unknown or of the wrong type", body = crate::wire::ErrorBodyDto),
        (status = 429, description = "Too many motions are being planned", body = crate::wire::ErrorBodyDto),
        (status = 503, description = "No plan within the time limit", body = crate::wire::ErrorBodyDto)
    )
)]
pub async fn plan(
    State(state): State<AppState>,
    Json(req): Json<PlanRequestDto>,
) -> Result<Json<PlanResponseDto>, AppError> {
    let limit_ms = req.time_limit_ms.unwrap_or(5_000);
    if !(1..=30_000).contains(&limit_ms) {
        return Err(AppError::BadRequest(format!(
            "at `time_limit_ms`: {limit_ms} is outside 1..=30000"
        )));
    }
    // Planning is CPU work: a few at a time, the rest are told to come back.
    let Ok(_permit) = state.planning().try_acquire() else {
        return Err(AppError::TooManyRequests(format!(
            "{} motions are being planned; try again shortly",
            crate::state::MAX_CONCURRENT_PLANS
        )));
    };
    // Synchronous work (it may build the table once): keep it off the reactor.
    let st = state.clone();
    let task = tokio::task::spawn_blocking(move || {
        let (dto, scene, plan) = plan_in_world(st.world(), &req)?;
        // The viewer shows the c-space, the fields and the path of the latest plan.
        let label = format!("{} → {}", dto.from.spec, dto.to.spec);
        let snapshot = CSpaceViz::new(
            scene.map(),
            scene.planner(),
            Some(&plan.path),
            &plan.waypoints,
            &label,
        );
        st.viz()
            .send(VizCommand::LogCSpace(std::sync::Arc::new(snapshot)));
        Ok::<_, PlanFailure>(dto)
    });
    let result = tokio::time::timeout(std::time::Duration::from_millis(limit_ms), task)
        .await
        .map_err(|_| AppError::Unavailable(format!("no plan within {limit_ms} ms")))?
        .map_err(|e| AppError::Internal(anyhow::anyhow!("planning task failed: {e}")))?;
    Ok(Json(result?))
}
