//! The router: `/api` (REST), `/viewer/` (the embedded Rerun web viewer) and `/` (`web/`).

use axum::Router;
use axum::body::Body;
use axum::extract::{DefaultBodyLimit, Path, Request, State};
use axum::http::{HeaderValue, StatusCode, header};
use axum::middleware::{self, Next};
use axum::response::{IntoResponse, Redirect, Response};
use axum::routing::get;
use tower_http::services::ServeDir;
use tower_http::timeout::TimeoutLayer;

use crate::access::Access;
use wismo_runtime::error::AppError;

use crate::api_error::ApiError;
use wismo_runtime::limits::{MAX_BODY_BYTES, REQUEST_TIMEOUT};
use wismo_runtime::state::AppState;

/// The whole HTTP application.
///
/// *Architecture invariant:* static files come only from `web/` (`ServeDir` rejects `..` and
/// absolute paths), viewer files only from the embedded viewer, and every `/api` response,
/// errors included, is JSON. Every route is behind [`crate::access::host_guard`] (the `Host`
/// must name this server); `/api` is behind [`crate::access::guard`] (token, Origin), a body
/// limit and a request timeout.
pub fn router(state: AppState, access: Access) -> Router {
    let hosts = access.clone();
    let web = ServeDir::new(state.web_dir()).append_index_html_on_directories(true);
    let api = crate::routes::routes()
        .layer(DefaultBodyLimit::max(MAX_BODY_BYTES))
        .layer(TimeoutLayer::with_status_code(
            StatusCode::REQUEST_TIMEOUT,
            REQUEST_TIMEOUT,
        ))
        .layer(middleware::from_fn_with_state(access, crate::access::guard))
        .layer(middleware::from_fn(json_errors));
    Router::new()
        .nest("/api", api)
        .route("/viewer", get(|| async { Redirect::permanent("/viewer/") }))
        .route("/viewer/", get(viewer_index))
        .route("/viewer/{file}", get(viewer_file))
        .merge(crate::routes::live_stream())
        .fallback_service(web)
        .layer(middleware::from_fn_with_state(
            hosts,
            crate::access::host_guard,
        ))
        .with_state(state)
}

async fn viewer_index(state: State<AppState>) -> Result<Response, ApiError> {
    viewer_file(state, Path(String::from("index.html"))).await
}

/// One file of the embedded viewer. The Wasm goes out as `application/wasm` (browsers refuse
/// streaming compilation otherwise), with the `rerun-final-length` header the viewer's loader
/// uses for its progress bar.
async fn viewer_file(
    State(state): State<AppState>,
    Path(file): Path<String>,
) -> Result<Response, ApiError> {
    let not_found = || AppError::NotFound(format!("no viewer file {file:?}"));
    let assets = state.viewer().ok_or_else(not_found)?;
    let asset = assets.get(&file).ok_or_else(not_found)?;
    let mut response = (StatusCode::OK, Body::from(asset.bytes)).into_response();
    let headers = response.headers_mut();
    headers.insert(header::CONTENT_TYPE, HeaderValue::from_static(asset.mime));
    headers.insert(header::CACHE_CONTROL, HeaderValue::from_static("no-cache"));
    if let Ok(len) = HeaderValue::from_str(&asset.bytes.len().to_string()) {
        headers.insert("rerun-final-length", len);
    }
    Ok(response)
}

/// Every `/api` error answer is JSON: a rejection the framework wrote as text (a body over the
/// limit, a timeout, a malformed path) becomes `{"error": "<that text>"}` with the same status.
async fn json_errors(request: Request, next: Next) -> Response {
    let response = next.run(request).await;
    let status = response.status();
    let is_json = response
        .headers()
        .get(header::CONTENT_TYPE)
        .is_some_and(|v| v.as_bytes().starts_with(b"application/json"));
    if !(status.is_client_error() || status.is_server_error()) || is_json {
        return response;
    }
    let (parts, body) = response.into_parts();
    let text = axum::body::to_bytes(body, 4096)
        .await
        .map(|b| String::from_utf8_lossy(&b).trim().to_owned())
        .unwrap_or_default();
    let message = if text.is_empty() {
        status
            .canonical_reason()
            .unwrap_or("request failed")
            .to_owned()
    } else {
        text
    };
    let mut out = (
        status,
        axum::Json(wismo_runtime::wire::ErrorDto { error: message }),
    )
        .into_response();
    for (name, value) in &parts.headers {
        if name != header::CONTENT_TYPE && name != header::CONTENT_LENGTH {
            out.headers_mut().insert(name.clone(), value.clone());
        }
    }
    out
}
