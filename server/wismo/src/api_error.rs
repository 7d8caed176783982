//! The HTTP form of the runtime's errors: an [`AppError`] answers with its status and its
//! `{"error": "..."}` body ([`AppError::body`]), and a server error is logged. The runtime
//! knows nothing of HTTP, so the conversion lives here.

use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};

use wismo_runtime::error::AppError;

/// An [`AppError`] as an HTTP answer: its status and `{"error": "..."}` body. Handlers return
/// it, and `?` turns every error of the runtime into one.
pub(crate) struct ApiError(pub(crate) AppError);

impl From<AppError> for ApiError {
    fn from(e: AppError) -> Self {
        Self(e)
    }
}

impl From<wismo_runtime::worlds::WorldsError> for ApiError {
    fn from(e: wismo_runtime::worlds::WorldsError) -> Self {
        Self(e.into())
    }
}

impl From<wismo_runtime::motion::PlanFailure> for ApiError {
    fn from(e: wismo_runtime::motion::PlanFailure) -> Self {
        Self(e.into())
    }
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        let status =
            StatusCode::from_u16(self.0.status()).unwrap_or(StatusCode::INTERNAL_SERVER_ERROR);
        if status.is_server_error() {
            tracing::error!("{}", self.0);
        }
        (status, axum::Json(self.0.body())).into_response()
    }
}
