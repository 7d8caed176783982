//! The one error type of the workbench's services and its HTTP API: every failure becomes a
//! status and `{"error": "..."}` (plus what the failure names: the field, the controller, the
//! conflicting rules). This module knows nothing of axum; the routes turn an [`AppError`] into a
//! response.

/// An API failure. Handlers return `Result<_, AppError>`; the body is always JSON.
#[derive(Debug, thiserror::Error)]
pub enum AppError {
    /// No such resource (also every unknown `/api/...` path).
    #[error("{0}")]
    NotFound(String),
    /// The request is malformed or asks for something impossible.
    #[error("{0}")]
    BadRequest(String),
    /// The request asks for something impossible; `detail` carries what the client needs to
    /// see (a planning refusal: what closed the way, and the cells).
    #[error("{message}")]
    BadRequestWith {
        /// What is wrong.
        message: String,
        /// Extra fields of the JSON body.
        detail: serde_json::Map<String, serde_json::Value>,
    },
    /// A field of the request is wrong: the message names the field and the reason.
    #[error("{message}")]
    BadField {
        /// The field, as a JSON path (`params[1].value.number`).
        field: String,
        /// What is wrong with it.
        message: String,
    },
    /// The request conflicts with the resource's state; `detail` carries what the client needs
    /// to see (who has control, the conflicting rules).
    #[error("{message}")]
    ConflictWith {
        /// What is wrong.
        message: String,
        /// Extra fields of the JSON body.
        detail: serde_json::Map<String, serde_json::Value>,
    },
    /// The request conflicts with what exists (e.g. a file that is never overwritten).
    #[error("{0}")]
    Conflict(String),
    /// The request is well-formed but its data cannot be processed (e.g. an unreadable log).
    #[error("{0}")]
    Unprocessable(String),
    /// The request is well-formed but refused as asked (a jog at a joint limit, out of reach
    /// or into an obstacle); `detail` names the field and the cause.
    #[error("{message}")]
    UnprocessableWith {
        /// Why, in words.
        message: String,
        /// Extra fields of the JSON body.
        detail: serde_json::Map<String, serde_json::Value>,
    },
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
    /// The HTTP status code.
    pub fn status(&self) -> u16 {
        match self {
            AppError::NotFound(_) => 404,
            AppError::BadRequest(_)
            | AppError::BadRequestWith { .. }
            | AppError::BadField { .. } => 400,
            AppError::Conflict(_) | AppError::ConflictWith { .. } => 409,
            AppError::Unprocessable(_) | AppError::UnprocessableWith { .. } => 422,
            AppError::MethodNotAllowed(_) => 405,
            AppError::Unauthorized(_) => 401,
            AppError::Forbidden(_) => 403,
            AppError::TooManyRequests(_) => 429,
            AppError::Unavailable(_) => 503,
            AppError::Internal(_) => 500,
        }
    }

    /// The JSON body: `{"error": ...}` and what the failure names.
    pub fn body(&self) -> serde_json::Value {
        let mut body = serde_json::Map::new();
        body.insert("error".into(), self.to_string().into());
        match self {
            AppError::BadField { field, message } => {
                body.insert("field".into(), field.clone().into());
                // The refusal for the person at the field: in words, with units, no path.
                let reason = message
                    .strip_prefix(&format!("at `{field}`: "))
                    .unwrap_or(message);
                body.insert(
                    "message".into(),
                    crate::plain::refusal(field, reason).into(),
                );
            }
            AppError::ConflictWith { detail, .. }
            | AppError::BadRequestWith { detail, .. }
            | AppError::UnprocessableWith { detail, .. } => {
                for (k, v) in detail {
                    body.insert(k.clone(), v.clone());
                }
            }
            _ => {}
        }
        serde_json::Value::Object(body)
    }

    /// An internal error from a message.
    pub fn internal(message: impl std::fmt::Display) -> AppError {
        AppError::Internal(anyhow::anyhow!("{message}"))
    }
}
