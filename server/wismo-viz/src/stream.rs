//! The logger thread: owns every recording's streams and turns [`VizCommand`]s into Rerun data.

use std::collections::BTreeMap;
use std::net::{IpAddr, SocketAddr, TcpListener, TcpStream};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, mpsc};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crate::VizError;
use crate::recording::{FileBatching, Recording, RecordingTarget, SharedGrpc};

/// Where a session's recording goes; see [`crate::VizHandle::begin_session`].
#[derive(Clone, Debug)]
pub struct SessionRecording {
    /// Rerun recording id: unique across server runs (e.g. the server session and the session
    /// number), so a session's file and its live stream are the same recording in the viewer.
    pub recording_id: String,
    /// A human-readable name (shown in the viewer's recording list).
    pub name: String,
    /// The session's own `.rrd` file. The caller reserves a fresh path: the file is truncated.
    pub recording_path: Option<PathBuf>,
    /// How the file batches rows ([`FileBatching::Compact`] unless measuring).
    pub batching: FileBatching,
    /// The world the session runs in, when it is not the one the server logged
    /// ([`crate::VizCommand::LogWorld`]): the recording starts with this one instead.
    pub world: Option<Arc<crate::scene::WorldScene>>,
}

/// Where the live stream and the server's own recording go. Sessions get recordings of their
/// own ([`VizHandle::begin_session`]), on the same gRPC server.
#[derive(Clone, Debug)]
pub struct VizConfig {
    /// Rerun application id (groups recordings in the viewer; shared by the sessions).
    pub application_id: String,
    /// A human-readable name for the server's own recording (e.g. the server session id); also
    /// its recording id.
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

/// A request to the logger thread, for the recording it is sent to: the server's own
/// ([`VizHandle::send`]) or a session's ([`SessionViz::send`]). Each is handled in one `match`
/// arm of the logger thread.
#[derive(Debug)]
pub enum VizCommand {
    /// Log the static scene: the robot's links and collision shapes, the objects, the floor.
    /// Resets what the robot arm state is computed against. Sent to the server's recording, it
    /// is also the world every later session's recording starts with.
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
    /// Log a c-space view: a gross motion at its start ([`crate::CSpaceViz::gross_motion`]), a
    /// replan, or a snapshot ([`crate::CSpaceViz::new`], at the recording's latest time).
    LogCSpace(std::sync::Arc<crate::cspace::CSpaceViz>),
    /// Log one step of a plan session: moved objects, planned path, sensor plots, text log.
    LogSessionStep(Box<crate::session::SessionStep>),
    /// Log the boxes users put on the table now: name, centre and edge lengths (world frame,
    /// metres); replaces the previous set. Sent to the server's recording, it goes into every
    /// open session's recording too (at its latest time) and into every later one.
    LogTableBoxes(Vec<(String, [f64; 3], [f64; 3])>),
    /// Log the symbolic state (the world model's facts, one per line) as a text document.
    LogSymbolicState {
        /// Simulated time of this state, seconds since the session started.
        sim_time_secs: f64,
        /// The facts, as text.
        text: String,
    },
    /// The agenda at a question, as text (`/agenda`).
    LogAgenda {
        /// Simulated time of the question, seconds since the session started.
        sim_time_secs: f64,
        /// The activations in firing order, one per line.
        text: String,
    },
    /// Flush the sinks (of every recording when sent to the server's recording), then answer
    /// on the channel (used by tests and on shutdown).
    Flush(mpsc::Sender<Result<(), String>>),
}

/// What goes to the logger thread: a command for one recording, or a session's start or end.
enum Command {
    /// For the server's own recording.
    Server(VizCommand),
    /// For a session's recording.
    Session(u64, VizCommand),
    /// A session's recording was opened.
    Begin(u64, Box<Recording>, Option<Arc<crate::scene::WorldScene>>),
    /// A session ended: flush and close its recording, then answer (if asked).
    End(u64, Option<mpsc::Sender<Result<(), String>>>),
}

/// Starts the logger thread.
pub struct Viz;

impl Viz {
    /// Opens the sinks (gRPC server and/or `.rrd` file) and starts the logger thread.
    ///
    /// Fails if the gRPC port is taken or the recording cannot be created; never panics.
    pub fn spawn(config: VizConfig) -> Result<VizHandle, VizError> {
        let (grpc, grpc_url) = match config.grpc {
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
                let host = if grpc.bind_ip.is_unspecified() {
                    "127.0.0.1".to_owned()
                } else {
                    grpc.bind_ip.to_string()
                };
                (
                    Some(SharedGrpc(Arc::new(sink))),
                    Some(format!("rerun+http://{host}:{port}/proxy")),
                )
            }
            None => (None, None),
        };

        let mut server = Recording::open(&RecordingTarget {
            application_id: &config.application_id,
            recording_id: &config.recording_name,
            name: &config.recording_name,
            grpc: grpc.as_ref(),
            path: config.recording_path.as_deref(),
            batching: FileBatching::Compact,
        })?;
        if let Err(e) = crate::scene::log_setup(&mut server) {
            tracing::error!("rerun: {e}");
        }

        let (tx, rx) = mpsc::channel();
        let thread = std::thread::Builder::new()
            .name("wismo-viz".to_owned())
            .spawn(move || run_logger(server, rx))
            .map_err(|e| VizError::Thread(e.to_string()))?;

        Ok(VizHandle {
            inner: Arc::new(HandleInner {
                tx: Some(tx),
                thread: Some(thread),
                grpc_url,
                grpc,
                application_id: config.application_id,
                recording_path: config.recording_path,
                next_session: AtomicU64::new(1),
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
    tx: Option<mpsc::Sender<Command>>,
    thread: Option<JoinHandle<()>>,
    grpc_url: Option<String>,
    /// The gRPC server, for the live streams of sessions' recordings.
    grpc: Option<SharedGrpc>,
    application_id: String,
    recording_path: Option<PathBuf>,
    next_session: AtomicU64,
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
                grpc: None,
                application_id: String::new(),
                recording_path: None,
                next_session: AtomicU64::new(1),
            }),
        }
    }

    /// Queues a command for the server's own recording. Never blocks.
    pub fn send(&self, command: VizCommand) {
        self.inner.queue(Command::Server(command));
    }

    /// Waits until every command sent so far (to any recording) is logged and flushed to the
    /// sinks.
    ///
    /// Blocks the calling thread: from async code, call it inside `spawn_blocking`.
    pub fn flush_blocking(&self, timeout: Duration) -> Result<(), VizError> {
        if self.inner.tx.is_none() {
            return Ok(());
        }
        let (done_tx, done_rx) = mpsc::channel();
        if !self
            .inner
            .queue(Command::Server(VizCommand::Flush(done_tx)))
        {
            return Err(VizError::Stopped);
        }
        wait_for(&done_rx, timeout)
    }

    /// Opens a session's own recording: its own recording id and name (the application id
    /// stays), its own file, and the same live gRPC server. It starts with the server's world
    /// and table boxes at time 0 and the review blueprint; its `sim_time` is the session's.
    ///
    /// Fails if the file cannot be created. On a [disabled](VizHandle::disabled) handle, returns
    /// a session that drops every command. Never blocks on the logger thread.
    pub fn begin_session(&self, session: &SessionRecording) -> Result<SessionViz, VizError> {
        let key = self.inner.next_session.fetch_add(1, Ordering::Relaxed);
        if self.inner.tx.is_some() {
            let mut rec = Recording::open(&RecordingTarget {
                application_id: &self.inner.application_id,
                recording_id: &session.recording_id,
                name: &session.name,
                grpc: self.inner.grpc.as_ref(),
                path: session.recording_path.as_deref(),
                batching: session.batching,
            })?;
            rec.timed_table_boxes = true;
            if !self
                .inner
                .queue(Command::Begin(key, Box::new(rec), session.world.clone()))
            {
                return Err(VizError::Stopped);
            }
        }
        Ok(SessionViz {
            inner: Arc::new(SessionInner {
                key,
                handle: self.clone(),
                recording_id: session.recording_id.clone(),
                recording_path: session.recording_path.clone(),
                ended: std::sync::atomic::AtomicBool::new(false),
            }),
        })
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

impl HandleInner {
    /// Queues a command; false if the logger thread is gone (or the handle is disabled).
    fn queue(&self, command: Command) -> bool {
        let Some(tx) = &self.tx else {
            return false;
        };
        if tx.send(command).is_err() {
            tracing::warn!("the visualisation thread has stopped; dropping a command");
            return false;
        }
        true
    }
}

fn wait_for(
    done_rx: &mpsc::Receiver<Result<(), String>>,
    timeout: Duration,
) -> Result<(), VizError> {
    match done_rx.recv_timeout(timeout) {
        Ok(Ok(())) => Ok(()),
        Ok(Err(reason)) => Err(VizError::Flush(reason)),
        Err(_) => Err(VizError::Flush("timed out".to_owned())),
    }
}

/// A session's recording. Cheap to clone (e.g. one clone in the cell's motion tap, one with
/// the session); sending never blocks. When the last clone is dropped, the recording is flushed
/// and closed (its `.rrd` file gets its footer).
#[derive(Clone)]
pub struct SessionViz {
    inner: Arc<SessionInner>,
}

struct SessionInner {
    key: u64,
    /// Keeps the logger thread alive while the session records.
    handle: VizHandle,
    recording_id: String,
    recording_path: Option<PathBuf>,
    ended: std::sync::atomic::AtomicBool,
}

impl std::fmt::Debug for SessionViz {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SessionViz")
            .field("recording_id", &self.inner.recording_id)
            .field("recording_path", &self.inner.recording_path)
            .finish()
    }
}

impl SessionViz {
    /// A session recording that drops every command (no thread, no file).
    pub fn disabled() -> SessionViz {
        SessionViz {
            inner: Arc::new(SessionInner {
                key: 0,
                handle: VizHandle::disabled(),
                recording_id: String::new(),
                recording_path: None,
                ended: std::sync::atomic::AtomicBool::new(true),
            }),
        }
    }

    /// Queues a command for this session's recording. Never blocks.
    pub fn send(&self, command: VizCommand) {
        self.inner
            .handle
            .inner
            .queue(Command::Session(self.inner.key, command));
    }

    /// Waits until every command sent so far to this session is logged and flushed.
    ///
    /// Blocks the calling thread: from async code, call it inside `spawn_blocking`.
    pub fn flush_blocking(&self, timeout: Duration) -> Result<(), VizError> {
        if self.inner.handle.inner.tx.is_none() {
            return Ok(());
        }
        let (done_tx, done_rx) = mpsc::channel();
        let command = Command::Session(self.inner.key, VizCommand::Flush(done_tx));
        if !self.inner.handle.inner.queue(command) {
            return Err(VizError::Stopped);
        }
        wait_for(&done_rx, timeout)
    }

    /// Ends the session's recording now and waits until its file is complete. Later commands
    /// to this session are dropped.
    ///
    /// Blocks the calling thread: from async code, call it inside `spawn_blocking`.
    pub fn finish_blocking(&self, timeout: Duration) -> Result<(), VizError> {
        if self.inner.handle.inner.tx.is_none() || self.inner.ended.swap(true, Ordering::AcqRel) {
            return Ok(());
        }
        let (done_tx, done_rx) = mpsc::channel();
        if !self
            .inner
            .handle
            .inner
            .queue(Command::End(self.inner.key, Some(done_tx)))
        {
            return Err(VizError::Stopped);
        }
        wait_for(&done_rx, timeout)
    }

    /// The Rerun recording id of this session.
    pub fn recording_id(&self) -> &str {
        &self.inner.recording_id
    }

    /// The session's `.rrd` file.
    pub fn recording_path(&self) -> Option<&Path> {
        self.inner.recording_path.as_deref()
    }
}

impl Drop for SessionInner {
    fn drop(&mut self) {
        if !self.ended.swap(true, Ordering::AcqRel) {
            self.handle.inner.queue(Command::End(self.key, None));
        }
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

/// How often the live stream sends each open recording's keyframe (what it shows now) while
/// data flow. The gRPC server's history must hold more than this much of the stream for the
/// newest keyframe to survive its garbage collection: 512 MiB holds minutes of arm motion.
const KEYFRAME_PERIOD: Duration = Duration::from_secs(2);

/// What the logger thread holds: the server's recording, the open sessions' recordings, and
/// the world and table boxes new sessions start with.
struct Logger {
    server: Recording,
    sessions: BTreeMap<u64, Recording>,
    world: Option<Arc<crate::scene::WorldScene>>,
    table_boxes: Vec<(String, [f64; 3], [f64; 3])>,
    /// When the keyframes were sent last.
    last_keyframe: Instant,
    /// Whether anything was logged since then (an idle stream drops nothing, so it needs no
    /// keyframe).
    logged_since_keyframe: bool,
}

/// The logger loop. All logging happens on this one OS thread, because Rerun keeps the current
/// time per thread: logging from async tasks that hop threads would mix up timelines.
fn run_logger(server: Recording, rx: mpsc::Receiver<Command>) {
    let mut logger = Logger {
        server,
        sessions: BTreeMap::new(),
        world: None,
        table_boxes: Vec::new(),
        last_keyframe: Instant::now(),
        logged_since_keyframe: false,
    };
    loop {
        let command = match rx.recv_timeout(KEYFRAME_PERIOD) {
            Ok(command) => command,
            Err(mpsc::RecvTimeoutError::Timeout) => {
                logger.keyframes_if_due();
                continue;
            }
            Err(mpsc::RecvTimeoutError::Disconnected) => break,
        };
        logger.logged_since_keyframe = true;
        let result = match command {
            Command::Server(c) => logger.server_command(c),
            Command::Session(key, c) => match logger.sessions.get_mut(&key) {
                Some(rec) => apply(rec, c),
                None => {
                    // An ended session, or one whose recording failed to open.
                    if let VizCommand::Flush(done) = c {
                        let _ = done.send(Ok(()));
                    }
                    Ok(())
                }
            },
            Command::Begin(key, rec, world) => logger.begin(key, *rec, world),
            Command::End(key, done) => {
                let flushed = match logger.sessions.remove(&key) {
                    Some(rec) => {
                        // The recording's last picture is the newest of its rows in the live
                        // history, so it is the last of them to be dropped.
                        if let Err(e) = rec.keyframe() {
                            tracing::error!("rerun: {e}");
                        }
                        let flushed = rec.flush();
                        // Dropping the streams writes the file's footer.
                        drop(rec);
                        flushed
                    }
                    None => Ok(()),
                };
                if let Some(done) = done {
                    let _ = done.send(flushed);
                }
                Ok(())
            }
        };
        if let Err(e) = result {
            tracing::error!("rerun: {e}");
        }
        logger.keyframes_if_due();
    }
    for rec in logger.sessions.values() {
        if let Err(e) = rec.flush() {
            tracing::error!("rerun: flushing on shutdown: {e}");
        }
    }
    if let Err(e) = logger.server.flush() {
        tracing::error!("rerun: flushing on shutdown: {e}");
    }
}

impl Logger {
    /// Sends every open recording's keyframe on the live stream when data flowed since the
    /// last ones and [`KEYFRAME_PERIOD`] has passed.
    fn keyframes_if_due(&mut self) {
        if !self.logged_since_keyframe || self.last_keyframe.elapsed() < KEYFRAME_PERIOD {
            return;
        }
        for rec in std::iter::once(&self.server).chain(self.sessions.values()) {
            if let Err(e) = rec.keyframe() {
                tracing::error!("rerun: keyframe: {e}");
            }
        }
        self.last_keyframe = Instant::now();
        self.logged_since_keyframe = false;
    }

    fn server_command(&mut self, command: VizCommand) -> Result<(), VizError> {
        match command {
            VizCommand::LogWorld(world) => {
                self.world = Some(Arc::clone(&world));
                apply(&mut self.server, VizCommand::LogWorld(world))
            }
            VizCommand::LogTableBoxes(boxes) => {
                for rec in self.sessions.values_mut() {
                    crate::session::log_table_boxes(rec, &boxes)?;
                }
                crate::session::log_table_boxes(&mut self.server, &boxes)?;
                self.table_boxes = boxes;
                Ok(())
            }
            VizCommand::Flush(done) => {
                let flushed = self
                    .sessions
                    .values()
                    .chain(std::iter::once(&self.server))
                    .try_for_each(Recording::flush);
                // The asker may have given up waiting; that is fine.
                let _ = done.send(flushed);
                Ok(())
            }
            other => apply(&mut self.server, other),
        }
    }

    /// A session's recording starts with the axes, the world (its own, else the server's; the
    /// arm at home) and the table boxes.
    fn begin(
        &mut self,
        key: u64,
        mut rec: Recording,
        world: Option<Arc<crate::scene::WorldScene>>,
    ) -> Result<(), VizError> {
        crate::scene::log_setup(&mut rec)?;
        if let Some(world) = world.as_ref().or(self.world.as_ref()) {
            crate::scene::log_world(&mut rec, world)?;
        }
        if !self.table_boxes.is_empty() {
            crate::session::log_table_boxes(&mut rec, &self.table_boxes)?;
        }
        self.sessions.insert(key, rec);
        Ok(())
    }
}

/// Applies one command to one recording.
fn apply(rec: &mut Recording, command: VizCommand) -> Result<(), VizError> {
    match command {
        VizCommand::LogWorld(world) => crate::scene::log_world(rec, &world),
        VizCommand::LogArmState {
            sim_time_secs,
            joints,
            gripper_width_m,
        } => crate::scene::log_arm_state(rec, sim_time_secs, &joints, gripper_width_m),
        VizCommand::LogCSpace(v) => crate::cspace::log_cspace(rec, &v),
        VizCommand::LogSessionStep(s) => crate::session::log_session_step(rec, &s),
        VizCommand::LogTableBoxes(b) => {
            crate::session::log_table_boxes(rec, &b).map_err(Into::into)
        }
        VizCommand::LogSymbolicState {
            sim_time_secs,
            text,
        } => crate::session::log_symbolic_state(rec, sim_time_secs, &text).map_err(Into::into),
        VizCommand::LogAgenda {
            sim_time_secs,
            text,
        } => crate::session::log_agenda(rec, sim_time_secs, &text).map_err(Into::into),
        VizCommand::Flush(done) => {
            // The asker may have given up waiting; that is fine.
            let _ = done.send(rec.flush());
            Ok(())
        }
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
