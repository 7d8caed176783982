//! The WISMO teach-in workbench: HTTP/WebSocket server and command-line interface.
//!
//! The server is the only part of the workbench that talks to the outside:
//!
//! - [`router`] builds the axum application: REST under `/api` ([`wire`] holds every wire
//!   type), the embedded Rerun web viewer under `/viewer/`, and the browser workbench (`web/`)
//!   at `/`. Handlers share one [`AppState`]; every failure is an [`AppError`], which answers
//!   `{"error": "..."}` with a fitting status.
//! - [`session`] is the one session runtime (plans, teaching, the CLI's runs), [`library`] the
//!   one rule library, [`store`] the recordings folder. They know nothing of HTTP; the routes
//!   sit on top of them and the wire types below.
//! - [`serve::run`] is `wismo serve`: it loads the world, binds the port, starts the
//!   visualisation thread ([`wismo_viz`]) with a fresh recording, and serves until Ctrl-C.
//!
//! *Architecture invariant:* the server binds to loopback unless told otherwise.
//!
//! *API boundary:* [`wire`] is the wire format. Domain types of the other crates are not
//! `Serialize`; they are converted here.

pub mod access;
mod app;
pub mod assets;
mod catalogue;
pub mod cells;
pub mod cli_cspace;
pub mod cli_rules;
mod convert;
mod error;
pub mod jog;
pub mod library;
mod limits;
pub mod motion;
pub mod paths;
pub mod persist;
mod plain;
mod recordings;
mod replay;
mod routes;
pub mod rulebase;
pub mod run;
pub mod serve;
pub mod session;
mod session_id;
mod state;
pub mod store;
pub mod wire;
pub mod worlds;

pub use access::Access;
pub use app::router;
pub use convert::load_world;
pub use error::AppError;
pub use library::RuleLibrary;
pub use limits::MAX_BODY_BYTES;
pub use session::ArmPose;
pub use session_id::reserve_recording;
pub use state::{AppParts, AppState};
pub use store::Store;
