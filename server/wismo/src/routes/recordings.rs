//! The recordings folder over REST (the listing and the re-creation are
//! [`wismo_runtime::recordings`]'s): `GET /api/recordings` lists every session in it,
//! `GET /api/recordings/{name}.rrd|.log` downloads a file, and `POST /api/recordings/{log}/rrd`
//! re-creates the `.rrd` of a teaching session from its instruction log.

use axum::Json;
use axum::body::Body;
use axum::extract::{Path as UrlPath, Query, State};
use axum::http::{HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};

use wismo_runtime::error::AppError;

use crate::api_error::ApiError;
use wismo_runtime::recordings::{MAX_RECREATE_WAIT_S, Recreation};
use wismo_runtime::state::AppState;
use wismo_runtime::store::check_name;
use wismo_runtime::wire::{RecordingsDto, RecreateQuery, RecreatedDto};

/// `GET /api/recordings`.
#[utoipa::path(
    get,
    path = "/api/recordings",
    operation_id = "list_recordings",
    tag = "recordings",
    responses((status = 200, description = "Every session of the recordings folder, newest first", body = RecordingsDto))
)]
pub async fn index(State(state): State<AppState>) -> Result<Json<RecordingsDto>, ApiError> {
    let listing = tokio::task::spawn_blocking(move || wismo_runtime::recordings::listing(&state))
        .await
        .map_err(|e| AppError::Internal(anyhow::anyhow!("listing recordings: {e}")))?;
    Ok(Json(listing))
}

/// `GET /api/recordings/{name}.rrd` or `{name}.log`.
#[utoipa::path(
    get,
    path = "/api/recordings/{file}",
    operation_id = "download_recording",
    tag = "recordings",
    params(("file" = String, Path, description = "`<name>.rrd` or `<name>.log`")),
    responses(
        (status = 200, description = "The file: a Rerun recording (`.rrd`) or an instruction \
                                      log (`.log`, JSON lines)", content(
            ("application/octet-stream"),
            ("text/plain")
        )),
        (status = 400, description = "Not `<name>.rrd` or `<name>.log`", body = wismo_runtime::wire::ErrorBodyDto),
        (status = 404, description = "No such file", body = wismo_runtime::wire::ErrorBodyDto)
    )
)]
pub async fn download(
    State(state): State<AppState>,
    UrlPath(file): UrlPath<String>,
) -> Result<Response, ApiError> {
    let Some((stem, ext)) = file.rsplit_once('.') else {
        return Err(ApiError(AppError::BadRequest(format!(
            "bad recording file {file:?}: ask for `<name>.rrd` or `<name>.log`"
        ))));
    };
    // A session's live recordings (`<session>.live.rrd`, `<session>.live-2.rrd`) are named
    // by their session's name.
    if !(ext == "rrd" && wismo_runtime::store::live_file_session(&file).is_some()) {
        check_name(stem)?;
    }
    let mime = match ext {
        "rrd" => "application/octet-stream",
        "log" => "text/plain; charset=utf-8",
        _ => {
            return Err(ApiError(AppError::BadRequest(format!(
                "bad recording file {file:?}: ask for `<name>.rrd` or `<name>.log`"
            ))));
        }
    };
    let path = state.store().dir().join(&file);
    let bytes = match tokio::fs::read(&path).await {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            return Err(ApiError(AppError::NotFound(format!(
                "no recording file {file}"
            ))));
        }
        Err(e) => {
            return Err(ApiError(AppError::Internal(anyhow::anyhow!(
                "cannot read {file}: {e}"
            ))));
        }
    };
    let mut response = (StatusCode::OK, Body::from(bytes)).into_response();
    let headers = response.headers_mut();
    headers.insert(header::CONTENT_TYPE, HeaderValue::from_static(mime));
    headers.insert(header::CACHE_CONTROL, HeaderValue::from_static("no-cache"));
    if let Ok(v) = HeaderValue::from_str(&format!("attachment; filename=\"{file}\"")) {
        headers.insert(header::CONTENT_DISPOSITION, v);
    }
    Ok(response)
}

/// `POST /api/recordings/{log}/rrd[?wait=S]`: replays the instruction log `<log>.log` on a
/// fresh simulated cell and records it as `<log>.rrd`; 201 with the recording when it is done
/// within the wait, else 202 while it goes on in the background (the listing says
/// `recreating`, then shows the `.rrd` or, in `note`, why it failed). An existing `.rrd`, or one
/// being made, is never overwritten (409).
#[utoipa::path(
    post,
    path = "/api/recordings/{log}/rrd",
    operation_id = "recreate_recording",
    tag = "recordings",
    params(("log" = String, Path, description = "The session's name (`.log` may follow)"), RecreateQuery),
    responses(
        (status = 201, description = "The recording is made", body = RecreatedDto),
        (status = 202, description = "Still replaying; `GET /api/recordings` shows the result",
            body = serde_json::Value, example = json!({"name": "session-20261217-061500", "state": "recreating", "poll": "/api/recordings"})),
        (status = 400, description = "Not a session name", body = wismo_runtime::wire::ErrorBodyDto),
        (status = 404, description = "No such instruction log", body = wismo_runtime::wire::ErrorBodyDto),
        (status = 409, description = "The recording exists or is being made", body = wismo_runtime::wire::ErrorBodyDto),
        (status = 422, description = "The log cannot be replayed", body = wismo_runtime::wire::ErrorBodyDto)
    )
)]
pub async fn recreate(
    State(state): State<AppState>,
    UrlPath(log): UrlPath<String>,
    Query(q): Query<RecreateQuery>,
) -> Result<Response, ApiError> {
    let recreation = Recreation::begin(&state, &log)?;
    let name = recreation.name.clone();
    let wait = std::time::Duration::from_secs(
        q.wait
            .unwrap_or(MAX_RECREATE_WAIT_S)
            .min(MAX_RECREATE_WAIT_S),
    );
    let handle = tokio::task::spawn_blocking(move || recreation.run());
    let Ok(joined) = tokio::time::timeout(wait, handle).await else {
        return Ok((
            StatusCode::ACCEPTED,
            Json(serde_json::json!({
                "name": name,
                "state": "recreating",
                "poll": "/api/recordings",
            })),
        )
            .into_response());
    };
    let (rrd, actions, state) =
        joined.map_err(|e| AppError::Internal(anyhow::anyhow!("replay: {e}")))??;
    Ok((
        StatusCode::CREATED,
        Json(RecreatedDto {
            name,
            rrd,
            actions,
            state,
        }),
    )
        .into_response())
}
