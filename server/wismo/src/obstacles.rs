//! `POST /api/world/obstacles` and `DELETE /api/world/obstacles/{name}`: users drop boxes on the
//! table and take them away; the simulated cell's radar then reports them to the path planner.
//!
//! The handlers are written against [`ObstacleControl`], so they mount on any state: the server
//! implements it by forwarding to its `SimulatedCell` (`drop_obstacle`, `remove_obstacle`).
//! Bodies are parsed here once (`deny_unknown_fields`, units in names) and every failure answers
//! `{"error": "..."}` with a 4xx status.

use std::sync::Arc;

use axum::Json;
use axum::Router;
use axum::body::Bytes;
use axum::extract::{Path, State};
use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};
use axum::routing::{delete, post};
use serde::{Deserialize, Serialize};

/// `POST /api/world/obstacles` body: a box, axis-aligned, centre in the world frame.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DropObstacleRequest {
    /// Name, 1–64 characters of `[A-Za-z0-9_-]`.
    pub name: String,
    /// Edge lengths, metres, each in (0, 2].
    pub size_m: [f64; 3],
    /// Centre, world frame, metres.
    pub position_m: [f64; 3],
}

/// A dropped box as the API reports it.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ObstacleDto {
    /// Name.
    pub name: String,
    /// Edge lengths, metres.
    pub size_m: [f64; 3],
    /// Centre, world frame, metres.
    pub position_m: [f64; 3],
}

/// Why the cell refused a change.
#[derive(Clone, Debug, PartialEq)]
pub enum ObstacleRefusal {
    /// A body of that name exists (409).
    Duplicate(String),
    /// No dropped box of that name (404).
    Unknown(String),
    /// The cell cannot take it, e.g. it would land on the arm (422).
    Rejected(String),
}

/// What the handlers need from the server: the cell behind a lock, or a channel to it.
pub trait ObstacleControl: Send + Sync + 'static {
    /// Drops the box into the actual cell (e.g. `SimulatedCell::drop_obstacle`).
    fn drop_obstacle(&self, request: &DropObstacleRequest) -> Result<(), ObstacleRefusal>;
    /// Removes a dropped box (e.g. `SimulatedCell::remove_obstacle`).
    fn remove_obstacle(&self, name: &str) -> Result<(), ObstacleRefusal>;
}

/// An obstacle API failure: a 4xx status and `{"error": "..."}`.
#[derive(Debug, PartialEq)]
pub struct ObstacleError {
    status: StatusCode,
    message: String,
}

impl ObstacleError {
    fn new(status: StatusCode, message: impl Into<String>) -> Self {
        Self {
            status,
            message: message.into(),
        }
    }
}

impl From<ObstacleRefusal> for ObstacleError {
    fn from(r: ObstacleRefusal) -> Self {
        match r {
            ObstacleRefusal::Duplicate(m) => Self::new(StatusCode::CONFLICT, m),
            ObstacleRefusal::Unknown(m) => Self::new(StatusCode::NOT_FOUND, m),
            ObstacleRefusal::Rejected(m) => Self::new(StatusCode::UNPROCESSABLE_ENTITY, m),
        }
    }
}

impl IntoResponse for ObstacleError {
    fn into_response(self) -> Response {
        (
            self.status,
            Json(serde_json::json!({ "error": self.message })),
        )
            .into_response()
    }
}

/// The obstacle routes, relative to `/api` (merge them into the `/api` router).
pub fn routes<S, C: ObstacleControl>(control: Arc<C>) -> Router<S>
where
    S: Clone + Send + Sync + 'static,
{
    Router::new()
        .route("/world/obstacles", post(drop_obstacle::<C>))
        .route("/world/obstacles/{name}", delete(remove_obstacle::<C>))
        .with_state(control)
}

fn valid_name(name: &str) -> Result<(), ObstacleError> {
    let ok = !name.is_empty()
        && name.len() <= 64
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
    if ok {
        Ok(())
    } else {
        Err(ObstacleError::new(
            StatusCode::BAD_REQUEST,
            format!("`name`: {name:?} must be 1-64 characters of A-Z, a-z, 0-9, `_` and `-`"),
        ))
    }
}

/// Parses and checks a drop request.
pub fn parse_drop(body: &[u8]) -> Result<DropObstacleRequest, ObstacleError> {
    let bad = |m: String| ObstacleError::new(StatusCode::BAD_REQUEST, m);
    let r: DropObstacleRequest =
        serde_json::from_slice(body).map_err(|e| bad(format!("invalid body: {e}")))?;
    valid_name(&r.name)?;
    if !r
        .size_m
        .iter()
        .all(|s| s.is_finite() && *s > 0.0 && *s <= 2.0)
    {
        return Err(bad(
            "`size_m`: each edge must be a finite number in (0, 2] metres".into(),
        ));
    }
    if !r
        .position_m
        .iter()
        .all(|p| p.is_finite() && p.abs() <= 10.0)
    {
        return Err(bad(
            "`position_m`: coordinates must be finite and within 10 m of the origin".into(),
        ));
    }
    Ok(r)
}

/// `POST /api/world/obstacles`: 201 with the box, or 400/409/422.
pub async fn drop_obstacle<C: ObstacleControl>(
    State(control): State<Arc<C>>,
    body: Bytes,
) -> Result<(StatusCode, Json<ObstacleDto>), ObstacleError> {
    let r = parse_drop(&body)?;
    control.drop_obstacle(&r)?;
    Ok((
        StatusCode::CREATED,
        Json(ObstacleDto {
            name: r.name,
            size_m: r.size_m,
            position_m: r.position_m,
        }),
    ))
}

/// `DELETE /api/world/obstacles/{name}`: 204, or 400/404.
pub async fn remove_obstacle<C: ObstacleControl>(
    State(control): State<Arc<C>>,
    Path(name): Path<String>,
) -> Result<StatusCode, ObstacleError> {
    valid_name(&name)?;
    control.remove_obstacle(&name)?;
    Ok(StatusCode::NO_CONTENT)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]

    use std::sync::Mutex;

    use super::*;

    #[derive(Default)]
    struct Fake(Mutex<Vec<String>>);

    impl ObstacleControl for Fake {
        fn drop_obstacle(&self, r: &DropObstacleRequest) -> Result<(), ObstacleRefusal> {
            let mut names = self.0.lock().unwrap();
            if names.contains(&r.name) {
                return Err(ObstacleRefusal::Duplicate(format!("`{}` exists", r.name)));
            }
            names.push(r.name.clone());
            Ok(())
        }
        fn remove_obstacle(&self, name: &str) -> Result<(), ObstacleRefusal> {
            let mut names = self.0.lock().unwrap();
            let i = names
                .iter()
                .position(|n| n == name)
                .ok_or_else(|| ObstacleRefusal::Unknown(format!("no `{name}`")))?;
            names.remove(i);
            Ok(())
        }
    }

    async fn post(c: &Arc<Fake>, body: &str) -> (StatusCode, serde_json::Value) {
        let resp = match drop_obstacle(State(c.clone()), Bytes::from(body.to_owned())).await {
            Ok(ok) => ok.into_response(),
            Err(e) => e.into_response(),
        };
        let status = resp.status();
        let bytes = axum::body::to_bytes(resp.into_body(), 1 << 16)
            .await
            .unwrap();
        (status, serde_json::from_slice(&bytes).unwrap())
    }

    #[tokio::test]
    async fn drop_then_remove() {
        let c = Arc::new(Fake::default());
        let body = r#"{"name": "box_1", "size_m": [0.2, 0.2, 0.2], "position_m": [0.6, 0.3, 0.9]}"#;
        let (s, v) = post(&c, body).await;
        assert_eq!(s, StatusCode::CREATED);
        assert_eq!(v["name"], "box_1");
        assert_eq!(post(&c, body).await.0, StatusCode::CONFLICT);
        let r = remove_obstacle(State(c.clone()), Path("box_1".into())).await;
        assert_eq!(r, Ok(StatusCode::NO_CONTENT));
        let r = remove_obstacle(State(c.clone()), Path("box_1".into())).await;
        assert_eq!(r.unwrap_err().status, StatusCode::NOT_FOUND);
    }

    #[tokio::test]
    async fn malformed_bodies_are_400_with_a_json_error() {
        let c = Arc::new(Fake::default());
        for body in [
            "",
            "{",
            r#"{"name": "b", "size_m": [0.2, 0.2], "position_m": [0, 0, 1]}"#,
            r#"{"name": "b", "size_m": [0.2, 0.2, -1], "position_m": [0, 0, 1]}"#,
            r#"{"name": "b", "size_m": [0.2, 0.2, 0.2], "position_m": [0, 0, 1e9]}"#,
            r#"{"name": "a b", "size_m": [0.2, 0.2, 0.2], "position_m": [0, 0, 1]}"#,
            r#"{"name": "b", "size": [0.2, 0.2, 0.2], "position_m": [0, 0, 1]}"#,
        ] {
            let (s, v) = post(&c, body).await;
            assert_eq!(s, StatusCode::BAD_REQUEST, "{body}");
            assert!(v["error"].is_string(), "{body}: {v}");
        }
    }
}
