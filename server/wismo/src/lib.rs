//! The WISMO teach-in workbench: HTTP/WebSocket server and command-line interface.
//!
//! The server is the only part of the workbench that talks to the outside; the session
//! runtime it serves ([`wismo_runtime`]: sessions, rule library, recordings, wire types)
//! knows nothing of HTTP:
//!
//! - [`router`] builds the axum application: REST under `/api` (`wismo_runtime::wire` holds
//!   every wire type), the embedded Rerun web viewer under `/viewer/`, and the browser
//!   workbench (`web/`) at `/`. Handlers share one `wismo_runtime::AppState`; every failure is
//!   a `wismo_runtime::AppError`, which `api_error` answers as `{"error": "..."}` with a fitting
//!   status.
//! - [`access`] is the middleware in front of `/api`: the access token, the Origin check and
//!   the request limits.
//! - [`serve::run`] is `wismo serve`: it loads the world, binds the port, starts the
//!   visualisation thread ([`wismo_viz`]) with a fresh recording, and serves until Ctrl-C.
//!
//! *Architecture invariant:* the server binds to loopback unless told otherwise.

pub mod access;
mod api_error;
mod app;
mod routes;
pub mod serve;

pub use access::Access;
pub use app::router;
