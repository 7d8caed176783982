//! A driver for the tests: the simulated controller served over the driver protocol on a
//! loopback WebSocket, faithful until told to misbehave in one way ([`Misbehave`]) — the
//! deliberately faulty peer of the protocol's fault tests, and the well-behaved one of its
//! latency bench.
#![allow(dead_code, clippy::unwrap_used, clippy::expect_used)]

use std::io::ErrorKind;
use std::net::{TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration as StdDuration, Instant};

use tungstenite::{Message, WebSocket};
use wismo_cell::SimController;
use wismo_cell::controller::{
    Clock, ControllerError, ErrorCode, ForceTorqueSensor, Gripper, JointTrajectoryClient, Wrench,
};
use wismo_cell::protocol::{
    ClientMessage, DetectedBoxMsg, DriverMessage, Header, JointTrajectoryPointMsg, PROTOCOL_NAME,
    PROTOCOL_VERSION, duration_from_secs, gripper_command, joint_state_message,
    parse_client_message, result_fields, trajectory_goal, wrench_msg,
};

/// The peer's heartbeat period.
pub const PERIOD: StdDuration = StdDuration::from_millis(50);

/// How the peer breaks the protocol, once it has sent `after` feedback messages in all.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Misbehave {
    /// Never.
    Nothing,
    /// Drops the TCP connection without a closing handshake.
    Disconnect { after: usize },
    /// Goes silent (no heartbeat, nothing else), the socket left open.
    Silent { after: usize },
    /// Holds the next feedback back for `delay`, heartbeats still going.
    LateFeedback { after: usize, delay: StdDuration },
    /// Reports the arm 0.2 rad off its path in the next feedback (and does not abort).
    OffPath { after: usize },
    /// Sends half a message.
    Malformed { after: usize },
    /// Sends feedback for a goal that was never sent.
    OutOfOrder { after: usize },
    /// Reports a perceived box with a negative half-extent.
    BadBox { after: usize },
    /// Answers `hello` with `version_mismatch` (version 2).
    WrongVersion,
    /// Follows guarded goals without their guard (our side must stop the arm).
    IgnoresGuard,
}

/// What the peer did.
#[derive(Clone, Debug, Default)]
pub struct PeerLog {
    /// Links accepted.
    pub connections: usize,
    /// Feedback messages sent, all links.
    pub feedback_sent: usize,
    /// `stop` messages received.
    pub stops: usize,
    /// `cancel_goal` messages received.
    pub cancels: usize,
    /// Heartbeats received.
    pub heartbeats: usize,
    /// Trajectory goals received.
    pub goals: usize,
}

/// The peer's thread and what it reports.
pub struct Peer {
    /// `ws://127.0.0.1:PORT/driver`.
    pub url: String,
    log: Arc<Mutex<PeerLog>>,
    quit: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl Peer {
    /// Serves `sim` on a free loopback port, one link after another.
    pub fn spawn(sim: SimController, misbehave: Misbehave) -> Peer {
        let listener = TcpListener::bind("127.0.0.1:0").unwrap();
        listener.set_nonblocking(true).unwrap();
        let url = format!("ws://{}/driver", listener.local_addr().unwrap());
        let log = Arc::new(Mutex::new(PeerLog::default()));
        let quit = Arc::new(AtomicBool::new(false));
        let (l, q) = (log.clone(), quit.clone());
        let thread = std::thread::spawn(move || {
            let mut sim = sim;
            let mut misbehave = Some(misbehave);
            while !q.load(Ordering::Relaxed) {
                match listener.accept() {
                    Ok((stream, _)) => {
                        l.lock().unwrap().connections += 1;
                        stream.set_nonblocking(false).unwrap();
                        // One fault per peer: a link after it is faithful.
                        let m = misbehave.unwrap_or(Misbehave::Nothing);
                        if serve(stream, &mut sim, m, &l, &q) {
                            misbehave = None;
                        }
                        // The link ended: the driver stops the arm where it is.
                        let _ = sim.cancel();
                    }
                    Err(e) if e.kind() == ErrorKind::WouldBlock => {
                        std::thread::sleep(StdDuration::from_millis(2));
                    }
                    Err(e) => panic!("accept: {e}"),
                }
            }
        });
        Peer {
            url,
            log,
            quit,
            thread: Some(thread),
        }
    }

    /// What the peer did so far.
    pub fn log(&self) -> PeerLog {
        self.log.lock().unwrap().clone()
    }

    /// The peer's log once `done` holds of it: the peer reads our messages on its own thread,
    /// so a message we sent may still be in flight when our call returns. Panics with the log
    /// if `done` does not hold within five seconds.
    pub fn log_once(&self, done: impl Fn(&PeerLog) -> bool) -> PeerLog {
        let deadline = Instant::now() + StdDuration::from_secs(5);
        loop {
            let l = self.log();
            if done(&l) {
                return l;
            }
            assert!(Instant::now() < deadline, "the peer never got there: {l:?}");
            std::thread::sleep(StdDuration::from_millis(5));
        }
    }
}

impl Drop for Peer {
    fn drop(&mut self) {
        self.quit.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn send(ws: &mut WebSocket<TcpStream>, m: &DriverMessage) -> bool {
    ws.send(Message::text(serde_json::to_string(m).unwrap()))
        .is_ok()
}

fn stream(ws: &mut WebSocket<TcpStream>, sim: &SimController) -> bool {
    let state = sim.joint_state().unwrap();
    let w: Wrench = sim.wrench().unwrap();
    send(ws, &joint_state_message(&state).unwrap())
        && send(
            ws,
            &DriverMessage::WrenchStamped {
                header: Header {
                    stamp: duration_from_secs(state.time_s).unwrap(),
                    frame_id: "base_link".into(),
                },
                wrench: wrench_msg(&w),
            },
        )
}

/// Serves one link; whether the fault happened on it.
fn serve(
    stream_: TcpStream,
    sim: &mut SimController,
    misbehave: Misbehave,
    log: &Mutex<PeerLog>,
    quit: &AtomicBool,
) -> bool {
    stream_.set_nodelay(true).unwrap();
    stream_
        .set_read_timeout(Some(StdDuration::from_secs(5)))
        .unwrap();
    let Ok(mut ws) = tungstenite::accept(stream_) else {
        return false;
    };
    let Ok(Message::Text(hello)) = ws.read() else {
        return false;
    };
    assert!(matches!(
        parse_client_message(hello.as_str()),
        Ok(ClientMessage::Hello { .. })
    ));
    if misbehave == Misbehave::WrongVersion {
        send(
            &mut ws,
            &DriverMessage::VersionMismatch {
                supported: vec![2],
                reason: "this driver speaks version 2".into(),
            },
        );
        let _ = ws.close(None);
        let _ = ws.flush();
        return true;
    }
    send(
        &mut ws,
        &DriverMessage::Welcome {
            protocol: PROTOCOL_NAME.into(),
            version: PROTOCOL_VERSION,
            joint_names: sim.joint_names(),
            heartbeat_period: duration_from_secs(PERIOD.as_secs_f64()).unwrap(),
            wismo_jaw_joints: Vec::new(),
        },
    );
    stream(&mut ws, sim);
    // Non-blocking, polled every 100 µs when idle (a socket read timeout is rounded to the
    // kernel's tick).
    ws.get_mut().set_nonblocking(true).unwrap();
    let mut seq = 0;
    let mut last_beat = Instant::now()
        .checked_sub(PERIOD)
        .unwrap_or_else(Instant::now);
    let mut active: Option<u64> = None;
    // When the goal under way starts on the simulator's clock (a replacement stamped ahead).
    let mut starts_at_s = f64::NEG_INFINITY;
    let mut silent = false;
    let mut hold_until: Option<Instant> = None;
    let mut faulted = false;
    let due = |log: &Mutex<PeerLog>, after: usize| log.lock().unwrap().feedback_sent >= after;
    while !quit.load(Ordering::Relaxed) {
        if !silent && last_beat.elapsed() >= PERIOD {
            seq += 1;
            last_beat = Instant::now();
            if !send(&mut ws, &DriverMessage::Heartbeat { seq }) {
                return faulted;
            }
        }
        match ws.read() {
            Ok(Message::Text(text)) => {
                let m = parse_client_message(text.as_str()).unwrap();
                let mut l = log.lock().unwrap();
                match m {
                    ClientMessage::Heartbeat { .. } => l.heartbeats += 1,
                    ClientMessage::Stop {} => {
                        l.stops += 1;
                        sim.cancel().unwrap();
                        active = None;
                    }
                    ClientMessage::CancelGoal { goal_id } => {
                        l.cancels += 1;
                        if active == Some(goal_id) {
                            sim.cancel().unwrap();
                            active = None;
                            drop(l);
                            stream(&mut ws, sim);
                            send(
                                &mut ws,
                                &DriverMessage::FollowJointTrajectoryResult {
                                    goal_id,
                                    error_code: 0,
                                    error_string: "cancelled".into(),
                                    wismo_guard_stop: None,
                                },
                            );
                        }
                    }
                    ClientMessage::FollowJointTrajectoryGoal { goal_id, goal } => {
                        l.goals += 1;
                        drop(l);
                        let mut g = trajectory_goal(&goal).unwrap();
                        if misbehave == Misbehave::IgnoresGuard {
                            g.guard = None;
                            faulted = true;
                        }
                        let start_s = g.start_s;
                        match sim.send_goal(g) {
                            Ok(()) => {
                                active = Some(goal_id);
                                starts_at_s = start_s;
                                send(&mut ws, &DriverMessage::GoalAccepted { goal_id });
                            }
                            Err(e) => {
                                let error_code = match e {
                                    ControllerError::StartPassed { .. } => {
                                        ErrorCode::OldHeaderTimestamp
                                    }
                                    ControllerError::InvalidJoints(_) => ErrorCode::InvalidJoints,
                                    _ => ErrorCode::InvalidGoal,
                                }
                                .code();
                                send(
                                    &mut ws,
                                    &DriverMessage::GoalRejected {
                                        goal_id,
                                        error_code,
                                        error_string: e.to_string(),
                                    },
                                );
                            }
                        }
                    }
                    ClientMessage::GripperCommandGoal { goal_id, command } => {
                        drop(l);
                        send(&mut ws, &DriverMessage::GoalAccepted { goal_id });
                        let g = sim.command_gripper(gripper_command(&command)).unwrap();
                        stream(&mut ws, sim);
                        send(
                            &mut ws,
                            &DriverMessage::GripperCommandResult {
                                goal_id,
                                position: g.width_m,
                                effort: g.force_n,
                                stalled: g.stalled,
                                reached_goal: g.reached_goal,
                            },
                        );
                    }
                    ClientMessage::Hello { .. } => panic!("hello twice"),
                }
            }
            Ok(Message::Close(_)) => return faulted,
            Ok(_) => {}
            Err(tungstenite::Error::Io(e))
                if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) =>
            {
                if active.is_none() || silent || hold_until.is_some() {
                    std::thread::sleep(StdDuration::from_micros(100));
                }
            }
            Err(_) => return faulted,
        }
        let Some(id) = active else {
            continue;
        };
        if silent || hold_until.is_some_and(|t| Instant::now() < t) {
            continue;
        }
        hold_until = None;
        // The fault, once its time has come.
        match misbehave {
            Misbehave::Disconnect { after } if !faulted && due(log, after) => {
                // Dropped without a closing handshake: the TCP connection just ends (FIN
                // after everything sent). Closing a socket with unread input would send a
                // reset instead, which may discard feedback the client has not read yet; so
                // the peer reads what the client still sends until the client hangs up.
                let stream = ws.get_mut();
                let _ = stream.shutdown(std::net::Shutdown::Write);
                let _ = stream.set_nonblocking(false);
                let _ = stream.set_read_timeout(Some(StdDuration::from_secs(5)));
                let mut sink = [0u8; 4096];
                while matches!(std::io::Read::read(stream, &mut sink), Ok(n) if n > 0) {}
                drop(ws);
                return true;
            }
            Misbehave::Silent { after } if !faulted && due(log, after) => {
                faulted = true;
                silent = true;
                continue;
            }
            Misbehave::LateFeedback { after, delay } if !faulted && due(log, after) => {
                faulted = true;
                hold_until = Some(Instant::now() + delay);
                continue;
            }
            Misbehave::Malformed { after } if !faulted && due(log, after) => {
                faulted = true;
                let _ = ws.send(Message::text(
                    r#"{"type": "follow_joint_trajectory_feedback", "goal_id": "#,
                ));
                continue;
            }
            Misbehave::BadBox { after } if !faulted && due(log, after) => {
                faulted = true;
                send(
                    &mut ws,
                    &DriverMessage::WismoDetectedBoxes {
                        header: Header::default(),
                        boxes: vec![DetectedBoxMsg {
                            id: "box_1".into(),
                            centre_m: [0.9, 0.0, 0.8],
                            half_extents_m: [0.05, -0.05, 0.05],
                        }],
                    },
                );
                continue;
            }
            Misbehave::OutOfOrder { after } if !faulted && due(log, after) => {
                faulted = true;
                let point = JointTrajectoryPointMsg::default();
                send(
                    &mut ws,
                    &DriverMessage::FollowJointTrajectoryFeedback {
                        goal_id: id + 7,
                        header: Header::default(),
                        joint_names: sim.joint_names(),
                        desired: point.clone(),
                        actual: point.clone(),
                        error: point,
                    },
                );
                continue;
            }
            _ => {}
        }
        let f = sim.next_feedback().unwrap();
        let mut actual = f.actual.positions_rad.clone();
        if let Misbehave::OffPath { after } = misbehave
            && !faulted
            && due(log, after)
        {
            faulted = true;
            actual[1] += 0.2;
        }
        if !stream(&mut ws, sim) {
            return faulted;
        }
        // Before a replacement's stamp, the motion is the old goal's, at the new one's time 0.
        let t_s = if sim.time_s() < starts_at_s - 1e-9 {
            0.0
        } else {
            f.time_from_start_s
        };
        let t = duration_from_secs(t_s).unwrap();
        let point = |q: Vec<f64>| JointTrajectoryPointMsg {
            positions: q,
            velocities: Vec::new(),
            accelerations: Vec::new(),
            time_from_start: t,
        };
        let error: Vec<f64> = actual
            .iter()
            .zip(&f.desired_positions_rad)
            .map(|(a, d)| a - d)
            .collect();
        send(
            &mut ws,
            &DriverMessage::FollowJointTrajectoryFeedback {
                goal_id: id,
                header: Header {
                    stamp: duration_from_secs(sim.time_s()).unwrap(),
                    frame_id: String::new(),
                },
                joint_names: sim.joint_names(),
                desired: point(f.desired_positions_rad.clone()),
                actual: point(actual),
                error: point(error),
            },
        );
        log.lock().unwrap().feedback_sent += 1;
        if f.status.is_final() {
            active = None;
            let (error_code, error_string, wismo_guard_stop) = result_fields(&f.status).unwrap();
            send(
                &mut ws,
                &DriverMessage::FollowJointTrajectoryResult {
                    goal_id: id,
                    error_code,
                    error_string,
                    wismo_guard_stop,
                },
            );
        }
    }
    faulted
}
