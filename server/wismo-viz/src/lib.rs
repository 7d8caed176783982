//! Everything Rerun: the live stream to the embedded viewer and .rrd recordings.
//!
//! The only crate of the workbench that depends on `rerun`. It offers these things:
//!
//! - [`Viz::spawn`] starts one dedicated *logger thread* that owns every recording, and an
//!   in-process Rerun gRPC server (the live stream the embedded web viewer connects to). The
//!   server has a recording of its own (optionally an `.rrd` file); callers send [`VizCommand`]s
//!   to it through the returned [`VizHandle`]; sending never blocks.
//! - [`VizHandle::begin_session`] opens one recording per session ([`SessionViz`]): its own
//!   recording id, name and `.rrd` file, on the same gRPC server, starting with the server's world
//!   and table boxes, its `sim_time` starting at 0. Every recording carries the review blueprint
//!   ([`review_blueprint_rbl`] gives it as a file). Files are compact: each entity's rows are
//!   batched into large chunks (the live stream still flushes within milliseconds).
//! - [`CSpaceViz::gross_motion`] takes a planned gross motion (the planner's own types, read
//!   only) and shows in the recording why it went where it went: forbidden cells, ends, path,
//!   sector fields, planner statistics.
//! - [`WorldScene`] describes what is shown: the robot (links, collision shapes, and the forward
//!   kinematics that places them for each arm state), the modelled objects, the floor. The
//!   server builds it from the robot crate's world model; this crate reads those types only.
//! - [`ViewerAssets`]: the prebuilt Rerun web viewer of exactly the SDK's version, to be served
//!   by the HTTP server (no npm step).
//!
//! *Architecture invariant:* all Rerun logging happens on the logger thread. Rerun keeps the
//! current time per OS thread, so logging from async tasks (which hop threads across `.await`)
//! would put data on the wrong time.
//!
//! *Architecture invariant:* a recording is never overwritten; the caller hands in a path it has
//! reserved (the file sink truncates).

mod assets;
mod blueprint;
mod cspace;
mod recording;
mod scene;
mod session;
mod stream;

pub use assets::{ViewerAsset, ViewerAssets};
pub use blueprint::review_blueprint_rbl;
pub use cspace::{CSpaceKind, CSpaceViz, GrossMotion, MotionViz, SectorImage, obstacle_entity};
pub use recording::FileBatching;
pub use scene::{ObjectScene, WorldScene};
pub use session::{RadarViz, ReplanViz, SessionStep};
pub use stream::SessionRecording;
pub use stream::{GrpcConfig, SessionViz, Viz, VizCommand, VizConfig, VizHandle};

/// What can go wrong in visualisation.
#[derive(Debug, thiserror::Error)]
pub enum VizError {
    /// The embedded web viewer files could not be loaded.
    #[error("cannot load the embedded Rerun web viewer: {0}")]
    ViewerAssets(String),
    /// The gRPC server could not listen.
    #[error("cannot start the Rerun gRPC server on {addr}: {reason}")]
    GrpcBind {
        /// The address asked for.
        addr: std::net::SocketAddr,
        /// Why.
        reason: String,
    },
    /// The gRPC sink could not be set up.
    #[error("cannot start the Rerun gRPC server: {0}")]
    Grpc(String),
    /// The `.rrd` file could not be created.
    #[error("cannot create the recording {path}: {reason}")]
    Recording {
        /// The file.
        path: std::path::PathBuf,
        /// Why.
        reason: String,
    },
    /// The logger thread could not be started.
    #[error("cannot start the visualisation thread: {0}")]
    Thread(String),
    /// The logger thread has stopped.
    #[error("the visualisation thread has stopped")]
    Stopped,
    /// Flushing the sinks failed.
    #[error("flushing the recording failed: {0}")]
    Flush(String),
    /// An arm state came before any world.
    #[error("an arm state was logged before the world")]
    NoWorld,
    /// Rerun refused data.
    #[error(transparent)]
    Rerun(#[from] rerun::RecordingStreamError),
}

/// The Rerun SDK version this crate logs with; the embedded viewer is the same version.
pub fn rerun_version() -> String {
    rerun::build_info().version.to_string()
}
