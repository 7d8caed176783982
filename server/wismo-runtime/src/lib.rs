//! The WISMO session runtime below HTTP: sessions, rules, recordings, worlds, headless commands.
//!
//! Everything of the workbench that is not HTTP lives here, so that the server (`wismo`) and
//! the headless commands (`wismo run`, `wismo rules`, `wismo cspace`) share one runtime:
//!
//! - [`session`] is the one session runtime (plans, teaching, the CLI's runs), [`library`] the
//!   one rule library, [`store`] the recordings folder, [`persist`] the instruction log and
//!   the learned rule files. [`state`] holds what the server's handlers share ([`AppState`]);
//!   every failure is an [`AppError`], which the server turns into a response.
//! - [`wire`] holds every JSON document type the server sends and accepts, with its OpenAPI
//!   schema; [`convert`] loads worlds and converts domain types to and from them.
//! - [`run`], [`cli_rules`] and [`cli_cspace`] are the commands that need no server;
//!   [`paths`] finds the folders every command reads and writes, [`assets`] the files
//!   embedded in the binary.
//!
//! *Architecture invariant:* this crate knows nothing of HTTP: it depends on no axum, hyper or
//! tower (`tests/layers.rs` checks it); the server depends on it, never the other way round.
//!
//! *API boundary:* [`wire`] is the wire format. Domain types of the other crates are not
//! `Serialize`; they are converted here.

pub mod assets;
pub mod catalogue;
pub mod cells;
pub mod cli_cell;
pub mod cli_cspace;
pub mod cli_rules;
pub mod convert;
pub mod error;
pub mod jog;
pub mod library;
pub mod limits;
pub mod motion;
pub mod paths;
pub mod persist;
mod plain;
pub mod recordings;
pub mod replay;
pub mod rulebase;
pub mod run;
pub mod session;
pub mod session_id;
pub mod state;
pub mod store;
pub mod wire;
pub mod worlds;

pub use convert::load_world;
pub use error::AppError;
pub use library::RuleLibrary;
pub use limits::MAX_BODY_BYTES;
pub use session::ArmPose;
pub use session_id::reserve_recording;
pub use state::{AppParts, AppState};
pub use store::Store;
