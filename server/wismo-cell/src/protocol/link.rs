//! The WebSocket link to a driver: the handshake, then one thread that owns the socket — it
//! writes what the client sends, sends our heartbeat on the wall clock, watches the driver's
//! (three periods without any message from it end the link), reads and parses every message
//! and hands the client the parsed ones in order.
//!
//! Whatever ends the link (the driver closing it, a socket error, a missed heartbeat, a
//! message that is not the protocol's) is handed over as the link's last word, after a `stop`
//! was sent to the driver if the socket still takes one.

use std::io::ErrorKind;
use std::net::{TcpStream, ToSocketAddrs};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, Sender, TryRecvError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use tungstenite::{Message, WebSocket};
use wismo_controller::ControllerError;

use super::clock::DriverClock;
use super::convert::{parse_driver_message, secs_from_duration};
use super::messages::{ClientMessage, DriverMessage, PROTOCOL_NAME, PROTOCOL_VERSION};

/// How long the link thread, finding nothing to read, waits for something to send before it
/// looks at the socket again (a command to send wakes it at once). The socket itself does not
/// block: a socket read timeout is rounded to the kernel's tick (4 ms here), which delayed
/// every command by that much.
const POLL: Duration = Duration::from_micros(500);

/// The driver misses this many heartbeat periods, and the link is lost.
pub const MISSED_HEARTBEATS: u32 = 3;

/// What the link hands the client.
#[derive(Debug)]
pub(super) enum Inbound {
    /// A message of the driver's, in the order it came (boxed: most are feedback, large).
    Message(Box<DriverMessage>),
    /// The link ended, and why; nothing follows.
    Down(ControllerError),
}

/// What the driver said in the handshake.
#[derive(Clone, Debug)]
pub(super) struct Welcome {
    pub joint_names: Vec<String>,
    pub jaw_joints: Vec<String>,
    pub heartbeat_period_s: f64,
}

/// A live link: its thread, what goes to it and what comes from it.
pub(super) struct Link {
    out: Sender<String>,
    inbound: Receiver<Inbound>,
    thread: Option<JoinHandle<()>>,
    /// The driver's clock, as the stamps come in.
    clock: DriverClock,
}

impl Drop for Link {
    fn drop(&mut self) {
        // The thread sees the channel closed, closes the socket and ends.
        let (dead, _) = mpsc::channel();
        self.out = dead;
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn io_error(what: &str, e: impl std::fmt::Display) -> ControllerError {
    ControllerError::Disconnected(format!("{what}: {e}"))
}

impl Link {
    /// Connects to `url` (`ws://HOST:PORT/…`), speaks the handshake and starts the link's
    /// thread. Refused with the reason: an address that does not resolve or answer, a
    /// WebSocket handshake that fails, a driver speaking another version or answering
    /// something else than `welcome`, or none within `answer_timeout`.
    pub(super) fn open(
        url: &str,
        client: &str,
        answer_timeout: Duration,
    ) -> Result<(Link, Welcome), ControllerError> {
        let uri: tungstenite::http::Uri = url
            .parse()
            .map_err(|e| ControllerError::Disconnected(format!("`{url}` is not a URL: {e}")))?;
        if uri.scheme_str() != Some("ws") {
            return Err(ControllerError::Disconnected(format!(
                "`{url}`: the driver protocol runs over ws:// (plain WebSocket)"
            )));
        }
        let host = uri.host().unwrap_or_default();
        let port = uri.port_u16().unwrap_or(80);
        let addr = (host, port)
            .to_socket_addrs()
            .map_err(|e| io_error(&format!("cannot resolve {host}:{port}"), e))?
            .next()
            .ok_or_else(|| {
                ControllerError::Disconnected(format!("{host}:{port} has no address"))
            })?;
        let stream = TcpStream::connect_timeout(&addr, answer_timeout)
            .map_err(|e| io_error(&format!("cannot connect to {addr}"), e))?;
        stream
            .set_nodelay(true)
            .and_then(|()| stream.set_read_timeout(Some(answer_timeout)))
            .map_err(|e| io_error("socket", e))?;
        let (mut ws, _) = tungstenite::client(url, stream).map_err(|e| {
            ControllerError::Disconnected(format!("WebSocket handshake with {url} failed: {e}"))
        })?;
        let hello = ClientMessage::Hello {
            protocol: PROTOCOL_NAME.into(),
            version: PROTOCOL_VERSION,
            client: client.to_owned(),
        };
        send(&mut ws, &hello)?;
        let welcome = loop {
            let text = match ws.read() {
                Ok(Message::Text(t)) => t,
                Ok(Message::Close(_)) => {
                    return Err(ControllerError::Disconnected(
                        "the driver closed the link during the handshake".into(),
                    ));
                }
                Ok(_) => continue,
                Err(tungstenite::Error::Io(e))
                    if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) =>
                {
                    return Err(ControllerError::Timeout {
                        what: "the driver's answer to hello".into(),
                        timeout_s: answer_timeout.as_secs_f64(),
                    });
                }
                Err(e) => return Err(io_error("the handshake", e)),
            };
            match parse_driver_message(text.as_str()) {
                Ok(DriverMessage::Welcome {
                    protocol,
                    version,
                    joint_names,
                    heartbeat_period,
                    wismo_jaw_joints,
                }) => {
                    if protocol != PROTOCOL_NAME || version != PROTOCOL_VERSION {
                        return Err(ControllerError::Protocol(format!(
                            "the driver welcomed {protocol} version {version}; we speak \
                             {PROTOCOL_NAME} version {PROTOCOL_VERSION}"
                        )));
                    }
                    let period = secs_from_duration(heartbeat_period)
                        .map_err(|e| ControllerError::Protocol(format!("welcome: {e}")))?;
                    if !(period > 0.0 && period <= 10.0) {
                        return Err(ControllerError::Protocol(format!(
                            "welcome: a heartbeat period of {period} s (it must be in (0, 10] s)"
                        )));
                    }
                    break Welcome {
                        joint_names,
                        jaw_joints: wismo_jaw_joints,
                        heartbeat_period_s: period,
                    };
                }
                Ok(DriverMessage::VersionMismatch { supported, reason }) => {
                    return Err(ControllerError::Protocol(format!(
                        "version mismatch: we speak version {PROTOCOL_VERSION}, the driver \
                         speaks {supported:?} ({reason})"
                    )));
                }
                Ok(other) => {
                    return Err(ControllerError::Protocol(format!(
                        "the driver answered hello with {}, not welcome",
                        kind_of(&other)
                    )));
                }
                Err(e) => return Err(ControllerError::Protocol(format!("handshake: {e}"))),
            }
        };
        ws.get_mut()
            .set_nonblocking(true)
            .map_err(|e| io_error("socket", e))?;
        let (out, out_rx) = mpsc::channel();
        let (in_tx, inbound) = mpsc::channel();
        let period = Duration::from_secs_f64(welcome.heartbeat_period_s);
        let clock = DriverClock::default();
        let watch = clock.clone();
        let thread = std::thread::Builder::new()
            .name("wismo-driver-link".into())
            .spawn(move || run(ws, period, &out_rx, &in_tx, &watch))
            .map_err(|e| io_error("cannot start the link's thread", e))?;
        Ok((
            Link {
                out,
                inbound,
                thread: Some(thread),
                clock,
            },
            welcome,
        ))
    }

    /// Queues `message` for the driver. An error if the link is down (its cause is the
    /// link's last word, read by [`Link::recv`]).
    pub(super) fn send(&self, message: &ClientMessage) -> Result<(), ControllerError> {
        let text = serde_json::to_string(message)
            .map_err(|e| ControllerError::Protocol(format!("cannot write a message: {e}")))?;
        self.out
            .send(text)
            .map_err(|_| ControllerError::Disconnected("the link is down".into()))
    }

    /// The driver's clock as observed on the link.
    pub(super) fn clock(&self) -> &DriverClock {
        &self.clock
    }

    /// The next thing the link hands over, waiting at most `timeout`; `None` if nothing came.
    pub(super) fn recv(&self, timeout: Duration) -> Option<Inbound> {
        match self.inbound.recv_timeout(timeout) {
            Ok(m) => Some(m),
            Err(RecvTimeoutError::Timeout) => None,
            Err(RecvTimeoutError::Disconnected) => Some(Inbound::Down(
                ControllerError::Disconnected("the link's thread ended".into()),
            )),
        }
    }
}

fn send(ws: &mut WebSocket<TcpStream>, message: &ClientMessage) -> Result<(), ControllerError> {
    let text = serde_json::to_string(message)
        .map_err(|e| ControllerError::Protocol(format!("cannot write a message: {e}")))?;
    ws.send(Message::text(text))
        .map_err(|e| io_error("cannot send to the driver", e))
}

/// The message's `type`, for errors.
pub(super) fn kind_of(m: &DriverMessage) -> &'static str {
    match m {
        DriverMessage::Welcome { .. } => "welcome",
        DriverMessage::VersionMismatch { .. } => "version_mismatch",
        DriverMessage::GoalAccepted { .. } => "goal_accepted",
        DriverMessage::GoalRejected { .. } => "goal_rejected",
        DriverMessage::FollowJointTrajectoryFeedback { .. } => "follow_joint_trajectory_feedback",
        DriverMessage::FollowJointTrajectoryResult { .. } => "follow_joint_trajectory_result",
        DriverMessage::GripperCommandResult { .. } => "gripper_command_result",
        DriverMessage::JointState { .. } => "joint_state",
        DriverMessage::WrenchStamped { .. } => "wrench_stamped",
        DriverMessage::WismoDetectedBoxes { .. } => "wismo_detected_boxes",
        DriverMessage::Heartbeat { .. } => "heartbeat",
        DriverMessage::Error { .. } => "error",
    }
}

/// The link's thread: until the client goes or the link ends.
fn run(
    mut ws: WebSocket<TcpStream>,
    period: Duration,
    out: &Receiver<String>,
    inbound: &Sender<Inbound>,
    clock: &DriverClock,
) {
    let mut seq = 0u64;
    let mut last_beat = Instant::now()
        .checked_sub(period)
        .unwrap_or_else(Instant::now);
    let mut last_heard = Instant::now();
    let mut driver_seq = 0u64;
    let silence = period * MISSED_HEARTBEATS;
    let end = |ws: &mut WebSocket<TcpStream>, why: ControllerError| {
        // The arm stops first, if the socket still takes a message; then the link closes.
        if let Ok(stop) = serde_json::to_string(&ClientMessage::Stop {}) {
            let _ = ws.send(Message::text(stop));
        }
        let _ = ws.close(None);
        let _ = ws.flush();
        let _ = inbound.send(Inbound::Down(why));
    };
    // A message the thread woke up for, to be written first; whether written data waits in
    // tungstenite's buffer for the socket.
    let mut woken: Option<String> = None;
    let mut unflushed = false;
    loop {
        let mut wrote = unflushed;
        loop {
            let next = match woken.take() {
                Some(text) => Ok(text),
                None => out.try_recv(),
            };
            match next {
                Ok(text) => {
                    if let Err(e) = ws.write(Message::text(text))
                        && !would_block(&e)
                    {
                        let _ =
                            inbound.send(Inbound::Down(io_error("cannot send to the driver", e)));
                        return;
                    }
                    wrote = true;
                }
                Err(TryRecvError::Empty) => break,
                Err(TryRecvError::Disconnected) => {
                    // The client is gone: the arm stops, the link closes.
                    if let Ok(stop) = serde_json::to_string(&ClientMessage::Stop {}) {
                        let _ = ws.send(Message::text(stop));
                    }
                    let _ = ws.close(None);
                    let _ = ws.flush();
                    return;
                }
            }
        }
        if last_beat.elapsed() >= period {
            seq += 1;
            last_beat = Instant::now();
            if let Ok(text) = serde_json::to_string(&ClientMessage::Heartbeat { seq }) {
                if let Err(e) = ws.write(Message::text(text))
                    && !would_block(&e)
                {
                    let _ = inbound.send(Inbound::Down(io_error("cannot send to the driver", e)));
                    return;
                }
                wrote = true;
            }
        }
        unflushed = false;
        if wrote && let Err(e) = ws.flush() {
            if !would_block(&e) {
                let _ = inbound.send(Inbound::Down(io_error("cannot send to the driver", e)));
                return;
            }
            unflushed = true;
        }
        if last_heard.elapsed() > silence {
            let why = ControllerError::Timeout {
                what: format!(
                    "any message from the driver ({MISSED_HEARTBEATS} heartbeat periods of \
                     {:.3} s missed)",
                    period.as_secs_f64()
                ),
                timeout_s: silence.as_secs_f64(),
            };
            end(&mut ws, why);
            return;
        }
        match ws.read() {
            Ok(Message::Text(text)) => {
                last_heard = Instant::now();
                match parse_driver_message(text.as_str()) {
                    Ok(DriverMessage::Heartbeat { seq: s }) => {
                        if s <= driver_seq {
                            let why = ControllerError::Protocol(format!(
                                "out-of-order heartbeat: seq {s} after {driver_seq}"
                            ));
                            end(&mut ws, why);
                            return;
                        }
                        driver_seq = s;
                    }
                    Ok(m) => {
                        // The driver's clock when it sent the message, noted as it comes in.
                        if let DriverMessage::JointState { header, .. } = &m
                            && let Ok(stamp_s) = secs_from_duration(header.stamp)
                        {
                            clock.note(stamp_s);
                        }
                        if inbound.send(Inbound::Message(Box::new(m))).is_err() {
                            return;
                        }
                    }
                    Err(e) => {
                        let why = ControllerError::Protocol(format!("{e} (in `{}`)", clip(&text)));
                        end(&mut ws, why);
                        return;
                    }
                }
            }
            Ok(Message::Binary(_)) => {
                let why = ControllerError::Protocol(
                    "malformed message: a binary frame, not JSON text".into(),
                );
                end(&mut ws, why);
                return;
            }
            Ok(Message::Close(_)) => {
                let _ = ws.flush();
                let _ = inbound.send(Inbound::Down(ControllerError::Disconnected(
                    "the driver closed the link".into(),
                )));
                return;
            }
            Ok(_) => last_heard = Instant::now(),
            Err(e) if would_block(&e) => {
                // Nothing to read: wait for something to send, or the next look.
                match out.recv_timeout(POLL) {
                    Ok(text) => woken = Some(text),
                    Err(RecvTimeoutError::Timeout) => {}
                    Err(RecvTimeoutError::Disconnected) => {
                        if let Ok(stop) = serde_json::to_string(&ClientMessage::Stop {}) {
                            let _ = ws.send(Message::text(stop));
                        }
                        let _ = ws.close(None);
                        let _ = ws.flush();
                        return;
                    }
                }
            }
            Err(e) => {
                let _ = inbound.send(Inbound::Down(io_error("the link broke", e)));
                return;
            }
        }
    }
}

/// Whether a socket operation only found the socket not ready (a non-blocking socket).
fn would_block(e: &tungstenite::Error) -> bool {
    matches!(e, tungstenite::Error::Io(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut))
}

/// At most the first 120 characters of a message, for an error.
fn clip(text: &str) -> String {
    match text.char_indices().nth(120) {
        Some((i, _)) => format!("{}…", &text[..i]),
        None => text.to_owned(),
    }
}
