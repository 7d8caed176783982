//! One Rerun recording: its live stream (to the shared gRPC server) and its `.rrd` file, and
//! what the logger remembers about it (the robot to pose, the latest time, what c-space data it
//! already holds).
//!
//! Each recording is written by two `RecordingStream`s with the same store id: the live one
//! flushes within milliseconds (the viewer follows the arm), the file one batches each entity's
//! rows into large chunks (a chunk costs about a kilobyte of Arrow framing, so a chunk per control
//! step made files twenty times larger than their content).

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;
use std::sync::Arc;
use std::time::Duration;

use rerun::RecordingStream;
use rerun::grpc_server::GrpcServerSink;
use rerun::log::{ChunkBatcherConfig, LogMsg};
use rerun::sink::{LogSink, SinkFlushError};
use wismo_robot::Robot;

use crate::VizError;

/// Batching of the file stream: an entity's rows stay in the batcher until 4 MiB of them have
/// gathered, the recording is flushed, or it ends. The hour-long tick only bounds how stale the
/// file of a long, idle session can get.
const FILE_BATCHING: ChunkBatcherConfig = ChunkBatcherConfig {
    flush_tick: Duration::from_secs(3600),
    flush_num_bytes: 4 * 1024 * 1024,
    flush_num_rows: u64::MAX,
    chunk_max_rows_if_unsorted: 8192,
    max_bytes_in_flight: 100 * 1024 * 1024,
};

/// How a recording's file stream batches rows.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum FileBatching {
    /// Large chunks per entity (the default).
    #[default]
    Compact,
    /// The live stream's batching (a chunk every few milliseconds): how recordings were written
    /// before, kept to measure the difference.
    LowLatency,
}

/// The one gRPC server, shared by the live streams of all recordings (each `RecordingStream`
/// owns its sinks, so the server sits behind an `Arc`; it stops when the last stream is gone).
#[derive(Clone)]
pub(crate) struct SharedGrpc(pub(crate) Arc<GrpcServerSink>);

impl LogSink for SharedGrpc {
    fn send(&self, msg: LogMsg) {
        self.0.send(msg);
    }

    fn flush_blocking(&self, timeout: Duration) -> Result<(), SinkFlushError> {
        self.0.flush_blocking(timeout)
    }

    fn default_batcher_config(&self) -> ChunkBatcherConfig {
        ChunkBatcherConfig::LOW_LATENCY
    }
}

/// Where one recording goes.
pub(crate) struct RecordingTarget<'a> {
    pub(crate) application_id: &'a str,
    pub(crate) recording_id: &'a str,
    pub(crate) name: &'a str,
    pub(crate) grpc: Option<&'a SharedGrpc>,
    pub(crate) path: Option<&'a Path>,
    pub(crate) batching: FileBatching,
}

/// A path as logged: its points in c-space (r, φ, z) and in the workspace.
pub(crate) type PathPoints = (Vec<[f32; 3]>, Vec<[f32; 3]>);

/// A recording and the logger's memory of it. Lives on the logger thread.
pub(crate) struct Recording {
    live: Option<RecordingStream>,
    file: Option<RecordingStream>,
    /// The robot of the last world logged here (for forward kinematics of arm states).
    pub(crate) robot: Option<Arc<Robot>>,
    /// The latest simulated time logged here, seconds (data without a time of its own goes
    /// there, so it never lands before what came earlier).
    pub(crate) latest_time_s: f64,
    /// Fingerprints of the distinct static c-space layers logged here (each once, as static
    /// data), in the order of their entities.
    pub(crate) static_layers: Vec<u64>,
    /// The static layer shown now (index into `static_layers`).
    pub(crate) static_shown: Option<usize>,
    /// Fingerprints of the obstacle layers logged last, by obstacle.
    pub(crate) obstacle_layers: BTreeMap<String, u64>,
    /// The last gross motion's path: a replan shows it as replaced.
    pub(crate) last_path: Option<PathPoints>,
    /// Whether the table boxes go on the timeline (sessions) or as static data (the server's
    /// own recording, which has no session time).
    pub(crate) timed_table_boxes: bool,
    /// The table boxes shown now, by name (to clear the ones taken away).
    pub(crate) table_boxes: BTreeSet<String>,
}

impl Recording {
    /// Opens the live stream and/or the file. Fails if the file cannot be created.
    pub(crate) fn open(target: &RecordingTarget<'_>) -> Result<Recording, VizError> {
        let builder = |paused: bool| {
            rerun::RecordingStreamBuilder::new(rerun::ApplicationId::new_or_unknown(
                target.application_id.to_owned(),
            ))
            .recording_id(target.recording_id)
            // An explicit recording id turns the properties (name, start time) off.
            .send_properties(true)
            .recording_name(target.name)
            .default_enabled(true)
            .with_blueprint(crate::blueprint::review_blueprint(paused))
        };
        let live = match target.grpc {
            Some(grpc) => {
                let sinks: Vec<Box<dyn LogSink>> = vec![Box::new(grpc.clone())];
                Some(
                    builder(false)
                        .batcher_config(ChunkBatcherConfig::LOW_LATENCY)
                        .set_sinks(sinks)
                        .map_err(|e| VizError::Grpc(e.to_string()))?,
                )
            }
            None => None,
        };
        let file = match target.path {
            Some(path) => {
                let sink = rerun::sink::FileSink::new(path.to_path_buf()).map_err(|e| {
                    VizError::Recording {
                        path: path.to_path_buf(),
                        reason: e.to_string(),
                    }
                })?;
                let sinks: Vec<Box<dyn LogSink>> = vec![Box::new(sink)];
                let batching = match target.batching {
                    FileBatching::Compact => FILE_BATCHING,
                    FileBatching::LowLatency => ChunkBatcherConfig::LOW_LATENCY,
                };
                Some(
                    builder(true)
                        .batcher_config(batching)
                        .set_sinks(sinks)
                        .map_err(|e| VizError::Recording {
                            path: path.to_path_buf(),
                            reason: e.to_string(),
                        })?,
                )
            }
            None => None,
        };
        Ok(Recording {
            live,
            file,
            robot: None,
            latest_time_s: 0.0,
            static_layers: Vec::new(),
            static_shown: None,
            obstacle_layers: BTreeMap::new(),
            last_path: None,
            timed_table_boxes: false,
            table_boxes: BTreeSet::new(),
        })
    }

    /// Runs `f` on each stream of this recording (live, then file).
    pub(crate) fn each(
        &self,
        mut f: impl FnMut(&RecordingStream) -> Result<(), rerun::RecordingStreamError>,
    ) -> Result<(), rerun::RecordingStreamError> {
        for rec in self.live.iter().chain(self.file.iter()) {
            f(rec)?;
        }
        Ok(())
    }

    /// Sets the time of the next rows on both streams and remembers the latest time.
    pub(crate) fn at(&mut self, sim_time_s: f64) {
        self.latest_time_s = self.latest_time_s.max(sim_time_s);
        for rec in self.live.iter().chain(self.file.iter()) {
            rec.set_duration_secs("sim_time", sim_time_s);
        }
    }

    /// Flushes both streams to their sinks.
    pub(crate) fn flush(&self) -> Result<(), String> {
        for rec in self.live.iter().chain(self.file.iter()) {
            rec.flush_blocking().map_err(|e| e.to_string())?;
        }
        Ok(())
    }
}
