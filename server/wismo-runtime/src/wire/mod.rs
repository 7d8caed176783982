//! Wire types: every JSON shape the browser and REST clients see, by resource.
//!
//! *API boundary:* domain types of the other crates are converted here (`from_*` functions),
//! never serialised directly. Units are in field names (`_m`, `_rad`, `_rad_s`, `_n`), angles
//! are radians, poses are a position in metres plus a unit quaternion `[x, y, z, w]` and, for
//! people, roll-pitch-yaw in degrees.
//!
//! *Architecture invariant:* depends on nothing of this crate; services and routes depend on
//! it.

mod commands;
mod debug;
mod error;
mod events;
mod jog;
mod motion;
mod operators;
mod plan_check;
mod proposal;
mod question;
mod recordings;
mod rules;
mod run;
mod session;
mod world;
mod worlds;

pub use commands::*;
pub use debug::*;
pub use error::*;
pub use events::*;
pub use jog::*;
pub use motion::*;
pub use operators::*;
pub use plan_check::*;
pub use proposal::*;
pub use question::*;
pub use recordings::*;
pub use rules::*;
pub use run::*;
pub use session::*;
pub use world::*;
pub use worlds::*;
