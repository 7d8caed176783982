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

use rerun::grpc_server::GrpcServerSink;
use rerun::log::{ChunkBatcherConfig, LogMsg};
use rerun::sink::{LogSink, SinkFlushError};
use rerun::{AsComponents, RecordingStream, SerializedComponentBatch};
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
    /// What the recording shows now: per entity, the latest value of each component that
    /// defines the current picture (link and object poses, table boxes, paths, c-space layers,
    /// the symbolic state), not the history (plots, text log). The live stream sends it again
    /// from time to time ([`Recording::keyframe`]), so a viewer that joins after the gRPC
    /// server dropped the oldest rows of its bounded history still gets the cell as it is.
    current: BTreeMap<String, BTreeMap<String, SerializedComponentBatch>>,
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
            current: BTreeMap::new(),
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

    /// Logs `value` at `path` on both streams (at the time last set) and remembers it as part
    /// of what the recording shows now, for the live stream's keyframes.
    pub(crate) fn log_state(
        &mut self,
        path: &str,
        value: &dyn AsComponents,
    ) -> Result<(), rerun::RecordingStreamError> {
        self.each(|r| r.log(path, value))?;
        let row = self.current.entry(path.to_owned()).or_default();
        for batch in value.as_serialized_batches() {
            row.insert(batch.descriptor.component.to_string(), batch);
        }
        Ok(())
    }

    /// Logs bulky data that never changes (a c-space mask's points, hundreds of thousands of
    /// cells): static in the file, but on the timeline at the time last set in the live
    /// stream. The gRPC server's bounded history drops static rows last, so bulky static rows
    /// of many sessions would crowd every later row out of it (the poses and keyframes first:
    /// a viewer joining then saw the objects' shapes at the origin and no arm).
    pub(crate) fn log_bulky_static(
        &self,
        path: &str,
        value: &dyn AsComponents,
    ) -> Result<(), rerun::RecordingStreamError> {
        if let Some(live) = &self.live {
            live.log(path, value)?;
        }
        if let Some(file) = &self.file {
            file.log_static(path, value)?;
        }
        Ok(())
    }

    /// Clears `path` (and, when `recursive`, everything below it) on both streams and forgets
    /// it in what the recording shows now.
    pub(crate) fn clear_state(
        &mut self,
        path: &str,
        recursive: bool,
    ) -> Result<(), rerun::RecordingStreamError> {
        let clear = if recursive {
            rerun::Clear::recursive()
        } else {
            rerun::Clear::flat()
        };
        self.each(|r| r.log(path, &clear))?;
        let below = format!("{path}/");
        self.current
            .retain(|p, _| p != path && !(recursive && p.starts_with(&below)));
        Ok(())
    }

    /// Sends what the recording shows now once more on the live stream, at the latest time: the
    /// gRPC server keeps a bounded history and drops its oldest rows first, so without this a
    /// viewer joining late would get the poses logged at the start of a long run no more (the
    /// arm and the objects would stand at the origin). The file is left alone: it keeps its
    /// whole history.
    pub(crate) fn keyframe(&self) -> Result<(), rerun::RecordingStreamError> {
        let Some(live) = &self.live else {
            return Ok(());
        };
        live.set_duration_secs("sim_time", self.latest_time_s);
        for (path, row) in &self.current {
            let batches: Vec<SerializedComponentBatch> = row.values().cloned().collect();
            live.log(path.as_str(), &batches)?;
        }
        Ok(())
    }

    /// How many entities the keyframes carry (for tests).
    #[cfg(test)]
    pub(crate) fn current_entities(&self) -> Vec<&str> {
        self.current.keys().map(String::as_str).collect()
    }

    /// Flushes both streams to their sinks.
    pub(crate) fn flush(&self) -> Result<(), String> {
        for rec in self.live.iter().chain(self.file.iter()) {
            rec.flush_blocking().map_err(|e| e.to_string())?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn no_sinks() -> Recording {
        Recording::open(&RecordingTarget {
            application_id: "wismo-test",
            recording_id: "keyframes",
            name: "keyframes",
            grpc: None,
            path: None,
            batching: FileBatching::Compact,
        })
        .unwrap()
    }

    #[test]
    fn what_a_recording_shows_now_follows_logs_and_clears() {
        let mut rec = no_sinks();
        let pose = rerun::Transform3D::from_translation([0.1, 0.2, 0.3]);
        rec.log_state("world/robot/link_1", &pose).unwrap();
        rec.log_state("world/table_boxes/a", &pose).unwrap();
        rec.log_state("world/table_boxes/a/label", &pose).unwrap();
        rec.log_state("world/table_boxes/ab", &pose).unwrap();
        // A partial update adds to the entity's components rather than replacing them.
        rec.log_state(
            "world/robot/link_1",
            &rerun::Points3D::update_fields().with_radii([0.0]),
        )
        .unwrap();
        assert!(rec.current["world/robot/link_1"].len() > 1);
        rec.clear_state("world/table_boxes/a", true).unwrap();
        // Only `a` and what lies below it went, not its namesake `ab`.
        assert_eq!(
            rec.current_entities(),
            ["world/robot/link_1", "world/table_boxes/ab"]
        );
        rec.clear_state("world/robot/link_1", false).unwrap();
        assert_eq!(rec.current_entities(), ["world/table_boxes/ab"]);
        // Without a live stream a keyframe sends nothing and fails nothing.
        rec.keyframe().unwrap();
    }
}
