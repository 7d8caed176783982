//! The router: `/api` (REST), `/viewer/` (the embedded Rerun web viewer) and `/` (`web/`).

use axum::Router;
use axum::body::Body;
use axum::extract::{Path, State};
use axum::http::{HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Redirect, Response};
use axum::routing::get;
use tower_http::services::ServeDir;

use crate::error::AppError;
use crate::state::AppState;

/// The whole HTTP application.
///
/// *Architecture invariant:* static files come only from `web/` (`ServeDir` rejects `..` and
/// absolute paths), viewer files only from the embedded viewer, and every `/api` response,
/// errors included, is JSON.
pub fn router(state: AppState) -> Router {
    let web = ServeDir::new(state.web_dir()).append_index_html_on_directories(true);
    Router::new()
        .nest("/api", crate::api::routes())
        .route("/viewer", get(|| async { Redirect::permanent("/viewer/") }))
        .route("/viewer/", get(viewer_index))
        .route("/viewer/{file}", get(viewer_file))
        .fallback_service(web)
        .with_state(state)
}

async fn viewer_index(state: State<AppState>) -> Result<Response, AppError> {
    viewer_file(state, Path(String::from("index.html"))).await
}

/// One file of the embedded viewer. The Wasm goes out as `application/wasm` (browsers refuse
/// streaming compilation otherwise), with the `rerun-final-length` header the viewer's loader
/// uses for its progress bar.
async fn viewer_file(
    State(state): State<AppState>,
    Path(file): Path<String>,
) -> Result<Response, AppError> {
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
