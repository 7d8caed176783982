//! `POST /api/plans/check`: a plan's text checked against a world as a session would check it
//! before anything moves (the operator declared, the objects known, their classes fitting the
//! operator's roles, room in the containers by then), answered line by line so that an editor
//! can show each verdict beside its line while the plan is typed or composed.

use axum::Json;
use axum::body::Bytes;
use axum::extract::State;
use wismo_planning::{check_plan, parse_plan_text};

use wismo_runtime::error::AppError;

use crate::api_error::ApiError;
use wismo_runtime::state::AppState;
use wismo_runtime::wire::{PlanCheckDto, PlanCheckLineDto, PlanCheckRequestDto};

/// `POST /api/plans/check`: every line's verdict; 200 whether or not the plan is fine (`ok`).
#[utoipa::path(
    post,
    path = "/api/plans/check",
    operation_id = "check_plan",
    tag = "sessions",
    request_body(
        content = PlanCheckRequestDto,
        example = json!({"world": "space-lab", "text": "put, probe_1, freezer\nput, probe_2, nowhere\n"})
    ),
    responses(
        (status = 200, description = "The verdict, line by line (`ok` says whether a session would accept it)", body = PlanCheckDto),
        (status = 400, description = "A malformed body, or `world` names no world or one that does not load (`field`)", body = wismo_runtime::wire::ErrorBodyDto),
    )
)]
pub(super) async fn check(
    State(state): State<AppState>,
    body: Bytes,
) -> Result<Json<PlanCheckDto>, ApiError> {
    let req: PlanCheckRequestDto = super::parse_json(&body)?;
    let operators = state.library().current().operators.clone();
    let other = req.world.clone().filter(|w| w != state.world().name());
    let dto = match other {
        None => verdict(state.world(), &operators, &req.text),
        Some(name) => {
            let store = state.worlds().clone();
            tokio::task::spawn_blocking(move || {
                let world = store.load(&name).map_err(|e| AppError::BadField {
                    field: "world".into(),
                    message: e.to_string(),
                })?;
                Ok::<_, AppError>(verdict(&world, &operators, &req.text))
            })
            .await
            .map_err(|e| AppError::internal(format!("checking the plan: {e}")))??
        }
    };
    Ok(Json(dto))
}

/// Checks `text` line by line: each line's syntax on its own, then the well-formed lines
/// together against the world (a container's room depends on the lines before).
fn verdict(
    world: &wismo_robot::World,
    operators: &wismo_planning::Operators,
    text: &str,
) -> PlanCheckDto {
    let mut lines: Vec<PlanCheckLineDto> = Vec::new();
    let mut ops = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let mut line = PlanCheckLineDto {
            line: i + 1,
            text: raw.to_owned(),
            kind: "operation".into(),
            problems: Vec::new(),
        };
        match parse_plan_text(raw) {
            Ok(parsed) if parsed.is_empty() => line.kind = "blank".into(),
            Ok(parsed) => ops.extend(parsed.into_iter().map(|(_, op)| (i + 1, op))),
            Err(errors) => {
                line.kind = "error".into();
                line.problems = errors.into_iter().map(|e| e.reason).collect();
            }
        }
        lines.push(line);
    }
    let mut problems = Vec::new();
    if let Err(errors) = check_plan(world, operators, &ops) {
        for e in errors {
            match lines.get_mut(e.line.wrapping_sub(1)) {
                Some(line) if e.line > 0 => {
                    line.kind = "error".into();
                    line.problems.push(e.reason);
                }
                _ => problems.push(e.reason),
            }
        }
    }
    let ok = problems.is_empty() && lines.iter().all(|l| l.kind != "error");
    PlanCheckDto {
        world: world.name().to_owned(),
        ok,
        operations: lines.iter().filter(|l| l.kind != "blank").count(),
        lines,
        problems,
    }
}
