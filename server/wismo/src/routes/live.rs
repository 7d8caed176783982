//! The live stream through the workbench: `POST /rerun.sdk_comms.v1alpha1.MessageProxyService/
//! {ReadMessages|ReadTables}` forwarded to the in-process Rerun gRPC server.
//!
//! The embedded viewer reads the live stream with gRPC-web. Pointed at the workbench itself
//! (`rerun+http://<the page's host>/proxy`), it calls these paths on the page's own origin, so
//! nothing the page or the viewer fetches leaves the workbench, the viewer works wherever the
//! page does (through a tunnel, behind another name) and the gRPC port need not be reachable.
//! Only the reading methods are forwarded: writing into the stream stays the server's.

use std::sync::OnceLock;

use axum::Router;
use axum::body::Body;
use axum::extract::{Path, Request, State};
use axum::http::{HeaderName, StatusCode, Uri, header};
use axum::response::{IntoResponse, Response};
use axum::routing::post;
use hyper_util::client::legacy::Client;
use hyper_util::client::legacy::connect::HttpConnector;
use hyper_util::rt::TokioExecutor;

use wismo_runtime::error::AppError;

use crate::api_error::ApiError;
use wismo_runtime::state::AppState;

/// The gRPC service the viewer reads the stream from.
const SERVICE: &str = "rerun.sdk_comms.v1alpha1.MessageProxyService";

/// The methods a viewer calls to read; the others (writing) are refused.
const READ_METHODS: [&str; 2] = ["ReadMessages", "ReadTables"];

/// The routes of the live stream, at the root (where gRPC-web puts them).
pub(crate) fn live_stream() -> Router<AppState> {
    Router::new().route(&format!("/{SERVICE}/{{method}}"), post(forward))
}

/// One HTTP/1.1 client for every forwarded call (gRPC-web needs no HTTP/2).
fn client() -> &'static Client<HttpConnector, Body> {
    static CLIENT: OnceLock<Client<HttpConnector, Body>> = OnceLock::new();
    CLIENT.get_or_init(|| Client::builder(TokioExecutor::new()).build_http())
}

/// Where the gRPC server listens, from its URL (`rerun+http://HOST:PORT/proxy`).
fn grpc_authority(grpc_url: &str) -> Option<&str> {
    let rest = grpc_url.strip_prefix("rerun+http://")?;
    rest.split('/').next().filter(|a| !a.is_empty())
}

async fn forward(
    State(state): State<AppState>,
    Path(method): Path<String>,
    request: Request,
) -> Response {
    if !READ_METHODS.contains(&method.as_str()) {
        return ApiError(AppError::Forbidden(format!(
            "the live stream can only be read here ({}), not {method}",
            READ_METHODS.join(", ")
        )))
        .into_response();
    }
    let Some(authority) = state.viz().grpc_url().and_then(grpc_authority) else {
        return ApiError(AppError::Unavailable(
            "this server runs without a live stream".to_owned(),
        ))
        .into_response();
    };
    let Ok(uri) = format!("http://{authority}/{SERVICE}/{method}").parse::<Uri>() else {
        return ApiError(AppError::Unavailable(
            "the live stream's address is not usable".to_owned(),
        ))
        .into_response();
    };
    let (mut parts, body) = request.into_parts();
    parts.uri = uri;
    // The gRPC server is asked as itself, not under the workbench's name.
    parts.headers.remove(header::HOST);
    parts.headers.remove(HeaderName::from_static("origin"));
    parts.headers.remove(header::COOKIE);
    parts.headers.remove(header::AUTHORIZATION);
    match client()
        .request(axum::http::Request::from_parts(parts, body))
        .await
    {
        Ok(answer) => {
            let (parts, body) = answer.into_parts();
            Response::from_parts(parts, Body::new(body))
        }
        Err(e) => {
            tracing::warn!("live stream: {e}");
            (
                StatusCode::BAD_GATEWAY,
                axum::Json(serde_json::json!({
                    "error": "the live stream cannot be reached right now; reload the page to try again"
                })),
            )
                .into_response()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::grpc_authority;

    #[test]
    fn the_grpc_servers_address_comes_from_its_url() {
        assert_eq!(
            grpc_authority("rerun+http://127.0.0.1:9876/proxy"),
            Some("127.0.0.1:9876")
        );
        assert_eq!(grpc_authority("http://127.0.0.1:9876/proxy"), None);
        assert_eq!(grpc_authority("rerun+http:///proxy"), None);
    }
}
