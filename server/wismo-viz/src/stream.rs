//! The logger thread: owns the `RecordingStream` and turns [`VizCommand`]s into Rerun data.

use std::net::{IpAddr, SocketAddr, TcpListener, TcpStream};
use std::path::{Path, PathBuf};
use std::sync::{Arc, mpsc};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use rerun::RecordingStream;
use rerun::sink::LogSink;

use crate::VizError;
use crate::scene::SceneLogger;

/// Where the live stream and the recording go.
#[derive(Clone, Debug)]
pub struct VizConfig {
    /// Rerun application id (groups recordings in the viewer).
    pub application_id: String,
    /// A human-readable name for this recording (e.g. the session id).
    pub recording_name: String,
    /// The in-process gRPC server the web viewer connects to; `None` for no live stream.
    pub grpc: Option<GrpcConfig>,
    /// The `.rrd` file to write. The caller reserves a fresh path: the file is truncated.
    pub recording_path: Option<PathBuf>,
}

/// The in-process Rerun gRPC server.
#[derive(Clone, Copy, Debug)]
pub struct GrpcConfig {
    /// Address to listen on (loopback by default).
    pub bind_ip: IpAddr,
    /// Port; 0 picks a free one.
    pub port: u16,
    /// How much history the server keeps for late-joining viewers, bytes.
    pub memory_limit_bytes: u64,
}

impl GrpcConfig {
    /// Loopback, a free port, 512 MiB of history.
    pub fn loopback_auto() -> GrpcConfig {
        GrpcConfig {
            bind_ip: IpAddr::from([127, 0, 0, 1]),
            port: 0,
            memory_limit_bytes: 512 * 1024 * 1024,
        }
    }
}

/// A request to the logger thread. Later issues add variants (paths, c-space slices, text logs,
/// scalars); each is handled in one `match` arm of the logger thread.
#[derive(Debug)]
pub enum VizCommand {
    /// Log the static scene: the robot's links and collision shapes, the objects, the floor.
    /// Resets what the robot arm state is computed against.
    LogWorld(std::sync::Arc<crate::scene::WorldScene>),
    /// Log the arm at the given joint angles and gripper opening at simulated time
    /// `sim_time_secs` (forward kinematics of the last logged world's robot).
    LogArmState {
        /// Simulated time of this state, seconds since the session started.
        sim_time_secs: f64,
        /// The six arm joint angles, radians.
        joints: wismo_robot::Joints,
        /// Gripper opening, metres.
        gripper_width_m: f64,
    },
    /// Log a c-space snapshot: forbidden cells, sector images, distance field, a planned path.
    LogCSpace(std::sync::Arc<crate::cspace::CSpaceViz>),
    /// Log one step of a plan session: moved objects, planned path, sensor plots, text log.
    LogSessionStep(Box<crate::session::SessionStep>),
    /// Log the boxes users put on the table now: name, centre and edge lengths (world frame,
    /// metres); replaces the previous set.
    LogTableBoxes(Vec<(String, [f64; 3], [f64; 3])>),
    /// Flush all sinks, then answer on the channel (used by tests and on shutdown).
    Flush(mpsc::Sender<Result<(), String>>),
}

/// Starts the logger thread.
pub struct Viz;

impl Viz {
    /// Opens the sinks (gRPC server and/or `.rrd` file) and starts the logger thread.
    ///
    /// Fails if the gRPC port is taken or the recording cannot be created; never panics.
    pub fn spawn(config: VizConfig) -> Result<VizHandle, VizError> {
        let mut sinks: Vec<Box<dyn LogSink>> = Vec::new();

        let grpc_url = match config.grpc {
            Some(grpc) => {
                let port = free_or_given_port(grpc.bind_ip, grpc.port)?;
                let options = rerun::ServerOptions {
                    memory_limit: rerun::MemoryLimit::from_bytes(grpc.memory_limit_bytes),
                    ..Default::default()
                };
                let sink = rerun::grpc_server::GrpcServerSink::new(
                    &grpc.bind_ip.to_string(),
                    port,
                    options,
                )
                .map_err(|e| VizError::Grpc(e.to_string()))?;
                wait_until_listening(SocketAddr::new(grpc.bind_ip, port))?;
                sinks.push(Box::new(sink));
                let host = if grpc.bind_ip.is_unspecified() {
                    "127.0.0.1".to_owned()
                } else {
                    grpc.bind_ip.to_string()
                };
                Some(format!("rerun+http://{host}:{port}/proxy"))
            }
            None => None,
        };

        if let Some(path) = &config.recording_path {
            let sink =
                rerun::sink::FileSink::new(path.clone()).map_err(|e| VizError::Recording {
                    path: path.clone(),
                    reason: e.to_string(),
                })?;
            sinks.push(Box::new(sink));
        }

        let rec = rerun::RecordingStreamBuilder::new(rerun::ApplicationId::new_or_unknown(
            config.application_id.clone(),
        ))
        .recording_name(config.recording_name.clone())
        .default_enabled(true)
        .batcher_config(rerun::log::ChunkBatcherConfig::LOW_LATENCY)
        .set_sinks(sinks)
        .map_err(|e| VizError::Grpc(e.to_string()))?;

        let (tx, rx) = mpsc::channel();
        let thread = std::thread::Builder::new()
            .name("wismo-viz".to_owned())
            .spawn(move || run_logger(rec, rx))
            .map_err(|e| VizError::Thread(e.to_string()))?;

        Ok(VizHandle {
            inner: Arc::new(HandleInner {
                tx: Some(tx),
                thread: Some(thread),
                grpc_url,
                recording_path: config.recording_path,
            }),
        })
    }
}

/// The caller's end of the logger thread. Cheap to clone (all clones feed the same thread);
/// sending never blocks, so it may be used from async code. When the last clone is dropped,
/// the thread flushes and closes the sinks.
#[derive(Clone)]
pub struct VizHandle {
    inner: Arc<HandleInner>,
}

struct HandleInner {
    tx: Option<mpsc::Sender<VizCommand>>,
    thread: Option<JoinHandle<()>>,
    grpc_url: Option<String>,
    recording_path: Option<PathBuf>,
}

impl std::fmt::Debug for VizHandle {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("VizHandle")
            .field("enabled", &self.inner.tx.is_some())
            .field("grpc_url", &self.inner.grpc_url)
            .field("recording_path", &self.inner.recording_path)
            .finish()
    }
}

impl VizHandle {
    /// A handle that drops every command: no thread, no sinks (for tests of other parts).
    pub fn disabled() -> VizHandle {
        VizHandle {
            inner: Arc::new(HandleInner {
                tx: None,
                thread: None,
                grpc_url: None,
                recording_path: None,
            }),
        }
    }

    /// Queues a command for the logger thread. Never blocks.
    pub fn send(&self, command: VizCommand) {
        if let Some(tx) = &self.inner.tx
            && tx.send(command).is_err()
        {
            tracing::warn!("the visualisation thread has stopped; dropping a command");
        }
    }

    /// Waits until every command sent so far is logged and flushed to the sinks.
    ///
    /// Blocks the calling thread: from async code, call it inside `spawn_blocking`.
    pub fn flush_blocking(&self, timeout: Duration) -> Result<(), VizError> {
        let Some(tx) = &self.inner.tx else {
            return Ok(());
        };
        let (done_tx, done_rx) = mpsc::channel();
        tx.send(VizCommand::Flush(done_tx))
            .map_err(|_| VizError::Stopped)?;
        match done_rx.recv_timeout(timeout) {
            Ok(Ok(())) => Ok(()),
            Ok(Err(reason)) => Err(VizError::Flush(reason)),
            Err(_) => Err(VizError::Flush("timed out".to_owned())),
        }
    }

    /// The URL a viewer connects to for the live stream (`rerun+http://HOST:PORT/proxy`).
    pub fn grpc_url(&self) -> Option<&str> {
        self.inner.grpc_url.as_deref()
    }

    /// The `.rrd` file this session records to.
    pub fn recording_path(&self) -> Option<&Path> {
        self.inner.recording_path.as_deref()
    }
}

impl Drop for HandleInner {
    fn drop(&mut self) {
        // Closing the channel ends the logger loop; the thread then drops the stream, which
        // flushes the file and stops the gRPC server.
        drop(self.tx.take());
        if let Some(thread) = self.thread.take()
            && thread.join().is_err()
        {
            tracing::error!("the visualisation thread panicked");
        }
    }
}

/// The logger loop. All logging happens on this one OS thread, because Rerun keeps the current
/// time per thread: logging from async tasks that hop threads would mix up timelines.
fn run_logger(rec: RecordingStream, rx: mpsc::Receiver<VizCommand>) {
    let mut scene = SceneLogger::new(rec.clone());
    if let Err(e) = scene.log_setup() {
        tracing::error!("rerun: {e}");
    }
    while let Ok(command) = rx.recv() {
        let result = match command {
            VizCommand::LogWorld(world) => scene.log_world(&world),
            VizCommand::LogArmState {
                sim_time_secs,
                joints,
                gripper_width_m,
            } => scene.log_arm_state(sim_time_secs, &joints, gripper_width_m),
            VizCommand::LogCSpace(v) => crate::cspace::log_cspace(&rec, &v),
            VizCommand::LogSessionStep(s) => crate::session::log_session_step(&rec, &s),
            VizCommand::LogTableBoxes(b) => {
                crate::session::log_table_boxes(&rec, &b).map_err(Into::into)
            }
            VizCommand::Flush(done) => {
                let flushed = rec.flush_blocking().map_err(|e| e.to_string());
                // The asker may have given up waiting; that is fine.
                let _ = done.send(flushed);
                Ok(())
            }
        };
        if let Err(e) = result {
            tracing::error!("rerun: {e}");
        }
    }
    if let Err(e) = rec.flush_blocking() {
        tracing::error!("rerun: flushing on shutdown: {e}");
    }
}

/// Returns `port` if it is free on `ip`, or a free port if `port` is 0.
///
/// Rerun's gRPC sink binds on its own thread and only logs a failure, so the port is checked
/// here first to report "port in use" as an error. The short window between this check and
/// Rerun's bind is closed by [`wait_until_listening`].
fn free_or_given_port(ip: IpAddr, port: u16) -> Result<u16, VizError> {
    let listener =
        TcpListener::bind(SocketAddr::new(ip, port)).map_err(|e| VizError::GrpcBind {
            addr: SocketAddr::new(ip, port),
            reason: e.to_string(),
        })?;
    let port = listener
        .local_addr()
        .map_err(|e| VizError::GrpcBind {
            addr: SocketAddr::new(ip, port),
            reason: e.to_string(),
        })?
        .port();
    drop(listener);
    Ok(port)
}

/// Waits (at most 10 s) until the gRPC server accepts connections.
fn wait_until_listening(addr: SocketAddr) -> Result<(), VizError> {
    let connect_to = if addr.ip().is_unspecified() {
        SocketAddr::new(IpAddr::from([127, 0, 0, 1]), addr.port())
    } else {
        addr
    };
    let deadline = Instant::now() + Duration::from_secs(10);
    loop {
        if TcpStream::connect_timeout(&connect_to, Duration::from_millis(200)).is_ok() {
            return Ok(());
        }
        if Instant::now() > deadline {
            return Err(VizError::GrpcBind {
                addr,
                reason: "the Rerun gRPC server did not start listening".to_owned(),
            });
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}
