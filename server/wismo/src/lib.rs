//! The WISMO teach-in workbench: HTTP/WebSocket server and command-line interface.
//!
//! The server is the only part of the workbench that talks to the outside:
//!
//! - [`router`] builds the axum application: REST under `/api` ([`dto`] holds every wire
//!   type), the embedded Rerun web viewer under `/viewer/`, and the browser workbench (`web/`)
//!   at `/`. Handlers share one [`AppState`]; every failure is an [`AppError`], which answers
//!   `{"error": "..."}` with a fitting status.
//! - [`serve::run`] is `wismo serve`: it loads the world, binds the port, starts the
//!   visualisation thread ([`wismo_viz`]) with a fresh recording, and serves until Ctrl-C.
//!
//! *Architecture invariant:* the server binds to loopback unless told otherwise.
//!
//! *API boundary:* [`dto`] is the wire format. Domain types of the other crates are not
//! `Serialize`; they are converted here.

pub mod access;
pub mod activity;
mod api;
pub mod api_plan;
mod app;
pub mod assets;
pub mod cli_cspace;
pub mod cli_rules;
mod convert;
pub mod dto;
mod error;
pub mod obstacles;
pub mod paths;
pub mod persist;
pub mod plans;
pub mod recordings;
mod replay;
pub mod rulebase;
pub mod rules_api;
pub mod run;
pub mod serve;
mod session;
mod state;
pub mod teach_api;
mod ws;

pub use access::Access;
pub use app::{MAX_BODY_BYTES, router};
pub use convert::load_world;
pub use error::AppError;
pub use paths::project_root;
pub use session::reserve_recording;
pub use state::{AppParts, AppState, ArmState};
