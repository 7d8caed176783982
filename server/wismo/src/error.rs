//! The one error type of the HTTP API: every failure becomes a status and `{"error": "..."}`.

use axum::Json;
use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};

use crate::dto::ErrorDto;

/// An API failure. Handlers return `Result<_, AppError>`; the body is always JSON.
#[derive(Debug, thiserror::Error)]
pub enum AppError {
    /// No such resource (also every unknown `/api/...` path).
    #[error("{0}")]
    NotFound(String),
    /// The request is malformed or asks for something impossible.
    #[error("{0}")]
    BadRequest(String),
    /// The request conflicts with what exists (e.g. a file that is never overwritten).
    #[error("{0}")]
    Conflict(String),
    /// The request is well-formed but its data cannot be processed (e.g. an unreadable log).
    #[error("{0}")]
    Unprocessable(String),
    /// The request needs the access token.
    #[error("{0}")]
    Unauthorized(String),
    /// The request is refused whoever sends it (e.g. a WebSocket from another origin).
    #[error("{0}")]
    Forbidden(String),
    /// A bound is reached (sessions, queued commands): try again later.
    #[error("{0}")]
    TooManyRequests(String),
    /// The server could not answer in time (a planning time limit).
    #[error("{0}")]
    Unavailable(String),
    /// The path exists but not with this method.
    #[error("{0}")]
    MethodNotAllowed(String),
    /// A bug or an environment failure; logged, and reported without internals.
    #[error("internal error: {0:#}")]
    Internal(#[from] anyhow::Error),
}

impl AppError {
    fn status(&self) -> StatusCode {
        match self {
            AppError::NotFound(_) => StatusCode::NOT_FOUND,
            AppError::BadRequest(_) => StatusCode::BAD_REQUEST,
            AppError::Conflict(_) => StatusCode::CONFLICT,
            AppError::Unprocessable(_) => StatusCode::UNPROCESSABLE_ENTITY,
            AppError::MethodNotAllowed(_) => StatusCode::METHOD_NOT_ALLOWED,
            AppError::Unauthorized(_) => StatusCode::UNAUTHORIZED,
            AppError::Forbidden(_) => StatusCode::FORBIDDEN,
            AppError::TooManyRequests(_) => StatusCode::TOO_MANY_REQUESTS,
            AppError::Unavailable(_) => StatusCode::SERVICE_UNAVAILABLE,
            AppError::Internal(_) => StatusCode::INTERNAL_SERVER_ERROR,
        }
    }
}

impl IntoResponse for AppError {
    fn into_response(self) -> Response {
        let status = self.status();
        if status.is_server_error() {
            tracing::error!("{self}");
        }
        (
            status,
            Json(ErrorDto {
                error: self.to_string(),
            }),
        )
            .into_response()
    }
}
