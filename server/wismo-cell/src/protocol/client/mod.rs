//! [`DriverClient`]: a [`Controller`] whose arm is behind the driver protocol.
//!
//! Every call is answered from the driver's messages, in the order they came: the sensor
//! streams (`joint_state`, `wrench_stamped`) keep the client's view of the arm current, a
//! goal's feedback and result end [`JointTrajectoryClient::next_feedback`]. On top of what the
//! driver enforces, the client checks the goal's path tolerance and force guard itself at
//! every message and cancels the goal when either is violated, so a driver that cannot guard
//! (or does not) still stops.
//!
//! Whatever breaks the protocol — a lost link, a missed heartbeat, feedback later than
//! [`ClientOptions::feedback_timeout`], a malformed or out-of-order message, another version
//! — stops the arm (a `stop` is sent if the link still takes it) and is answered as the
//! error of the call under way, naming the cause; the action level fails the action with it.
//! The next call connects again: the driver reports where the arm is, and the session goes on
//! from there.

use std::collections::VecDeque;
use std::time::{Duration, Instant};

use wismo_controller::{
    ControllerError, ErrorCode, Feedback, GoalStatus, GripperState, GuardStop, JointState,
    TrajectoryGoal, Wrench,
};

mod calls;
mod sensors;

use super::convert::{DetectedScan, goal_message, result_status};
use super::link::{Inbound, Link, kind_of};
use super::messages::{ClientMessage, DriverMessage};
use crate::radar::Radar;

/// How a [`DriverClient`] waits.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClientOptions {
    /// The most a goal's acceptance, a cancel's result, a gripper command's result or the
    /// handshake may take, wall-clock seconds.
    pub answer_timeout: Duration,
    /// The most time between two messages of a goal under way (feedback, or the sensor
    /// streams), wall-clock seconds: later feedback stops the arm and fails the motion.
    pub feedback_timeout: Duration,
}

impl Default for ClientOptions {
    fn default() -> Self {
        ClientOptions {
            answer_timeout: Duration::from_secs(10),
            feedback_timeout: Duration::from_secs(2),
        }
    }
}

/// The goal under way.
#[derive(Clone, Debug)]
struct InFlight {
    id: u64,
    goal: TrajectoryGoal,
    /// The stamp of its latest feedback (feedback must not go back in time).
    last_stamp_s: f64,
    /// The goal's own time at its latest feedback, seconds.
    last_t_s: f64,
    /// Our side cancelled it: the guard tripped here (where and on what), or a path
    /// tolerance was violated (the joint and its error).
    guard_stop: Option<GuardStop>,
    violated: Option<String>,
}

/// A robot controller behind the driver protocol (`PROTOCOL.md`), over a WebSocket.
pub struct DriverClient {
    url: String,
    options: ClientOptions,
    link: Option<Link>,
    /// Why the link went down, until the next connection.
    lost: Option<ControllerError>,
    joint_names: Vec<String>,
    /// The jaw joints the driver streams in `joint_state`, if any.
    jaw_joints: Vec<String>,
    state: JointState,
    wrench: Wrench,
    gripper: GripperState,
    next_id: u64,
    goal: Option<InFlight>,
    /// Goals replaced or cancelled by us whose late messages are dropped.
    finished: Vec<u64>,
    /// Connections made, the first included.
    connections: usize,
    /// The tracker of the driver's perception (`wismo_detected_boxes`), once configured.
    radar: Option<Radar>,
    /// The driver's latest scan, and whether the tracker has yet to see it.
    detection: Option<DetectedScan>,
    detection_fresh: bool,
    /// Messages read while waiting for another answer, to be read again first (those of a
    /// goal that a refused replacement leaves running).
    replay: VecDeque<DriverMessage>,
    /// The latest round trips of a goal and its acceptance, wall-clock seconds: of goals
    /// that replaced one under way (what a splice takes), and of goals from rest (which a
    /// driver may take in later, between its other work).
    round_trips_s: VecDeque<f64>,
    round_trips_from_rest_s: VecDeque<f64>,
}

/// How many round trips [`ClockKind::FreeRunning`](wismo_controller::ClockKind) takes the
/// longest of.
const ROUND_TRIPS_KEPT: usize = 8;

impl DriverClient {
    /// Connects to the driver at `url` (`ws://HOST:PORT/…`): the handshake, then the first
    /// joint state the driver streams. Refused with the reason.
    pub fn connect(url: &str, options: ClientOptions) -> Result<DriverClient, ControllerError> {
        let mut client = DriverClient {
            url: url.to_owned(),
            options,
            link: None,
            lost: None,
            joint_names: Vec::new(),
            jaw_joints: Vec::new(),
            state: JointState::default(),
            wrench: Wrench::default(),
            gripper: GripperState::default(),
            next_id: 1,
            goal: None,
            finished: Vec::new(),
            connections: 0,
            radar: None,
            detection: None,
            detection_fresh: false,
            replay: VecDeque::new(),
            round_trips_s: VecDeque::new(),
            round_trips_from_rest_s: VecDeque::new(),
        };
        client.reconnect()?;
        Ok(client)
    }

    /// The driver's URL.
    pub fn url(&self) -> &str {
        &self.url
    }

    /// How many times the client connected (1, plus one per reconnection after a loss).
    pub fn connections(&self) -> usize {
        self.connections
    }

    /// Tracks the driver's perception of the table as the simulated radar tracks its scans:
    /// `spec`'s region, period and noise bound (the uncertainty of the driver's boxes). Until
    /// this is called, or with a driver that sends no `wismo_detected_boxes`, the cell has no
    /// radar ([`Peripherals::radar_scan`](crate::level::Peripherals::radar_scan) answers
    /// `None`).
    pub fn set_radar(&mut self, spec: wismo_robot::RadarSpec) {
        self.radar = Some(Radar::new(spec));
    }

    /// The driver's latest scan of the table, if it sent one.
    pub fn latest_detection(&self) -> Option<&DetectedScan> {
        self.detection.as_ref()
    }

    /// The tracker's report of the latest scan, if one came since the last report and a scan
    /// is due at its stamp (a driver scanning faster than the radar's period is read at that
    /// period).
    pub(super) fn take_radar_report(&mut self) -> Option<wismo_action::RadarReport> {
        let radar = self.radar.as_mut()?;
        let scan = self.detection.as_ref()?;
        if !self.detection_fresh || !radar.due(scan.time_s) {
            return None;
        }
        self.detection_fresh = false;
        Some(radar.track(scan.time_s, &scan.boxes))
    }

    /// Why the link is down, if it is (the next call connects again).
    pub fn lost(&self) -> Option<&ControllerError> {
        self.lost.as_ref()
    }

    fn reconnect(&mut self) -> Result<(), ControllerError> {
        let client = concat!("wismo ", env!("CARGO_PKG_VERSION"));
        let (link, welcome) =
            Link::open(&self.url, client, self.options.answer_timeout).map_err(|e| {
                match self.lost.take() {
                    Some(before) => ControllerError::Disconnected(format!(
                        "{before}; connecting again failed: {e}"
                    )),
                    None => e,
                }
            })?;
        if !self.joint_names.is_empty() && welcome.joint_names != self.joint_names {
            return Err(ControllerError::Protocol(format!(
                "the driver came back with other joints ({}; before: {})",
                welcome.joint_names.join(", "),
                self.joint_names.join(", ")
            )));
        }
        self.joint_names = welcome.joint_names;
        self.jaw_joints = welcome.jaw_joints;
        self.link = Some(link);
        self.lost = None;
        self.goal = None;
        self.replay.clear();
        self.connections += 1;
        // The driver streams its joints right after the handshake.
        let deadline = Instant::now() + self.options.answer_timeout;
        let mut have = false;
        while !have {
            let m = self.recv(deadline, "the driver's first joint_state")?;
            have = matches!(m, DriverMessage::JointState { .. });
            self.absorb_between_goals(m)?;
        }
        Ok(())
    }

    /// A link to send on: the current one, or a new connection after a loss.
    fn ensure_link(&mut self) -> Result<(), ControllerError> {
        if self.link.is_none() {
            self.reconnect()?;
        }
        Ok(())
    }

    fn send(&mut self, m: &ClientMessage) -> Result<(), ControllerError> {
        let sent = match &self.link {
            Some(link) => link.send(m),
            None => Err(self.down_error()),
        };
        sent.map_err(|e| {
            let e = self.take_loss().unwrap_or(e);
            self.lose(e)
        })
    }

    /// The link's last word, if it has one waiting.
    fn take_loss(&mut self) -> Option<ControllerError> {
        match self.link.as_ref()?.recv(Duration::ZERO)? {
            Inbound::Down(e) => Some(e),
            Inbound::Message(_) => None,
        }
    }

    fn down_error(&self) -> ControllerError {
        self.lost
            .clone()
            .unwrap_or_else(|| ControllerError::Disconnected("no link to the driver".into()))
    }

    /// The link is lost for `e`: the arm is told to stop (if the link still takes it), the
    /// goal is over, and `e` is the answer.
    fn lose(&mut self, e: ControllerError) -> ControllerError {
        if let Some(link) = self.link.take() {
            let _ = link.send(&ClientMessage::Stop {});
        }
        if let Some(g) = self.goal.take() {
            self.finished.push(g.id);
        }
        self.lost = Some(e.clone());
        e
    }

    /// The next message of the driver's before `deadline`; a timeout names `what` was waited
    /// for. Losing the link answers its cause.
    fn recv(&mut self, deadline: Instant, what: &str) -> Result<DriverMessage, ControllerError> {
        if let Some(m) = self.replay.pop_front() {
            return Ok(m);
        }
        let Some(link) = &self.link else {
            return Err(self.down_error());
        };
        let wait = deadline.saturating_duration_since(Instant::now());
        match link.recv(wait) {
            Some(Inbound::Message(m)) => Ok(*m),
            Some(Inbound::Down(e)) => Err(self.lose(e)),
            None => Err(ControllerError::Timeout {
                what: what.to_owned(),
                timeout_s: wait.as_secs_f64(),
            }),
        }
    }

    /// A protocol fault: the arm stops, the link is dropped, the fault is the answer.
    fn fault(&mut self, why: String) -> ControllerError {
        self.lose(ControllerError::Protocol(why))
    }

    /// A message with no goal of ours waiting for it: sensors are taken in, late messages of
    /// finished goals dropped, anything else breaks the protocol.
    fn absorb_between_goals(&mut self, m: DriverMessage) -> Result<(), ControllerError> {
        let Some(m) = self.absorb_sensor(m)? else {
            return Ok(());
        };
        if let Some(id) = goal_of(&m)
            && self.finished.contains(&id)
        {
            return Ok(());
        }
        Err(self.fault(format!(
            "out-of-order message: {} with no goal waiting for it",
            kind_of(&m)
        )))
    }

    /// Sends `goal` under a new id and waits for the driver's acceptance. A goal under way is
    /// replaced once the new one is accepted; refused, the one under way goes on.
    fn start_goal(&mut self, goal: TrajectoryGoal) -> Result<(), ControllerError> {
        goal.validate(&self.joint_names)?;
        self.ensure_link()?;
        let id = self.next_id;
        self.next_id += 1;
        let msg =
            goal_message(id, &goal).map_err(|e| ControllerError::InvalidGoal(e.to_string()))?;
        let old = self.goal.take();
        self.send(&msg)?;
        let sent = Instant::now();
        let deadline = sent + self.options.answer_timeout;
        // The old goal's result, if it ended meanwhile: dropped once the new goal is accepted,
        // read again if it is refused (the old goal then goes on). Its feedback meanwhile is
        // dropped either way: the joint states streamed with it are already taken in, and
        // the next feedback is newer.
        let mut of_old = Vec::new();
        loop {
            let m = self.recv(deadline, &format!("the driver's acceptance of goal {id}"))?;
            let Some(m) = self.absorb_sensor(m)? else {
                continue;
            };
            match m {
                DriverMessage::GoalAccepted { goal_id } if goal_id == id => break,
                DriverMessage::GoalRejected {
                    goal_id,
                    error_code,
                    error_string,
                } if goal_id == id => {
                    self.finished.push(id);
                    self.goal = old;
                    self.replay.extend(of_old);
                    return Err(match ErrorCode::from_code(error_code) {
                        Some(ErrorCode::InvalidJoints) => {
                            ControllerError::InvalidJoints(error_string)
                        }
                        Some(ErrorCode::OldHeaderTimestamp) => ControllerError::StartPassed {
                            start_s: goal.start_s,
                            now_s: self.state.time_s,
                        },
                        _ => ControllerError::InvalidGoal(format!(
                            "the driver rejected the goal (code {error_code}): {error_string}"
                        )),
                    });
                }
                other if old.as_ref().is_some_and(|g| goal_of(&other) == Some(g.id)) => {
                    if matches!(other, DriverMessage::FollowJointTrajectoryResult { .. }) {
                        of_old.push(other);
                    }
                }
                other => self.absorb_between_goals(other)?,
            }
        }
        let trips = if old.is_some() {
            &mut self.round_trips_s
        } else {
            &mut self.round_trips_from_rest_s
        };
        if trips.len() == ROUND_TRIPS_KEPT {
            trips.pop_front();
        }
        trips.push_back(sent.elapsed().as_secs_f64());
        if let Some(old) = old {
            self.finished.push(old.id);
        }
        self.goal = Some(InFlight {
            id,
            goal,
            last_stamp_s: f64::NEG_INFINITY,
            last_t_s: 0.0,
            guard_stop: None,
            violated: None,
        });
        Ok(())
    }

    /// How the driver's clock moves as observed on the link: free-running at the measured
    /// rate (1 until one is measured), standing where the stamps that have come put it now,
    /// with the median of the recent round trips of replacing goals (of goals from rest until
    /// one was measured).
    pub(super) fn observed_clock(&self) -> wismo_controller::ClockKind {
        let (rate, now_s) = self
            .link
            .as_ref()
            .map_or((1.0, None), |l| l.clock().estimate());
        wismo_controller::ClockKind::FreeRunning {
            rate,
            now_s: now_s.unwrap_or(self.state.time_s).max(self.state.time_s),
            round_trip_s: median(if self.round_trips_s.is_empty() {
                &self.round_trips_from_rest_s
            } else {
                &self.round_trips_s
            }),
        }
    }

    /// Our side's checks of the goal under way against the latest readings: the force guard
    /// and the path tolerance. The first violation cancels the goal (its result follows).
    fn check_goal(
        &mut self,
        desired: Option<&[f64]>,
        actual: Option<&[f64]>,
    ) -> Result<(), ControllerError> {
        let Some(g) = &self.goal else {
            return Ok(());
        };
        if g.guard_stop.is_some() || g.violated.is_some() {
            return Ok(());
        }
        let tripped = g.goal.guard.is_some_and(|guard| {
            guard.trips(self.wrench.force_norm_n(), self.wrench.torque_norm_nm())
        });
        let violated = match (desired, actual) {
            (Some(d), Some(a)) => g.goal.path_violation(d, a),
            _ => None,
        };
        if !tripped && violated.is_none() {
            return Ok(());
        }
        let id = g.id;
        let positions = self.goal_positions();
        let stop = GuardStop {
            time_s: self.state.time_s,
            positions_rad: positions,
            wrench: self.wrench,
        };
        if let Some(g) = self.goal.as_mut() {
            if let Some((joint, error)) = violated {
                g.violated = Some(format!("{joint} is {error:.4} rad off its path"));
            } else {
                g.guard_stop = Some(stop);
            }
        }
        self.send(&ClientMessage::CancelGoal { goal_id: id })
    }

    /// The current joints in the goal's joint order.
    fn goal_positions(&self) -> Vec<f64> {
        let Some(g) = &self.goal else {
            return Vec::new();
        };
        self.positions_in(&g.goal.trajectory.joint_names)
    }

    /// A feedback message of the goal under way, checked and taken in.
    fn take_feedback(
        &mut self,
        stamp_s: f64,
        joint_names: &[String],
        desired: &[f64],
        actual: &[f64],
        time_from_start_s: f64,
    ) -> Result<Feedback, ControllerError> {
        let Some(g) = &self.goal else {
            return Err(ControllerError::NoGoal);
        };
        if joint_names != g.goal.trajectory.joint_names.as_slice() {
            return Err(self.fault(format!(
                "feedback of goal {} names joints {} (the goal's are {})",
                g.id,
                joint_names.join(", "),
                g.goal.trajectory.joint_names.join(", ")
            )));
        }
        if desired.len() != joint_names.len() || actual.len() != joint_names.len() {
            return Err(self.fault(format!(
                "feedback of goal {} with {} desired and {} actual positions for {} joints",
                g.id,
                desired.len(),
                actual.len(),
                joint_names.len()
            )));
        }
        if stamp_s < g.last_stamp_s {
            return Err(self.fault(format!(
                "out-of-order feedback of goal {}: stamped {stamp_s:.6} s after {:.6} s",
                g.id, g.last_stamp_s
            )));
        }
        let s = JointState {
            time_s: stamp_s.max(self.state.time_s),
            names: joint_names.to_vec(),
            positions_rad: actual.to_vec(),
            velocities_rad_s: Vec::new(),
        };
        let velocities = self.state.velocities_rad_s.clone();
        self.state = self.in_our_order(&s)?;
        if velocities.len() == self.state.velocities_rad_s.len() {
            self.state.velocities_rad_s = velocities;
        }
        if let Some(g) = self.goal.as_mut() {
            g.last_stamp_s = stamp_s;
            g.last_t_s = time_from_start_s;
        }
        self.check_goal(Some(desired), Some(actual))?;
        Ok(Feedback {
            time_from_start_s,
            actual: self.state.clone(),
            desired_positions_rad: desired.to_vec(),
            wrench: self.wrench,
            status: GoalStatus::Executing,
        })
    }

    /// The goal's result, with our own stop or violation in place of the driver's words for a
    /// goal we cancelled.
    fn take_result(
        &mut self,
        error_code: i32,
        error_string: &str,
        guard_stop: Option<&super::messages::GuardStopExtension>,
    ) -> Result<Feedback, ControllerError> {
        let status = match result_status(error_code, error_string, guard_stop) {
            Ok(s) => s,
            Err(e) => return Err(self.fault(format!("follow_joint_trajectory_result: {e}"))),
        };
        let Some(g) = self.goal.take() else {
            return Err(ControllerError::NoGoal);
        };
        self.finished.push(g.id);
        // The driver's own guard stop or abort says it best; a goal we cancelled ends as we
        // cancelled it.
        let driver_decided = matches!(
            status,
            GoalStatus::GuardStopped(_) | GoalStatus::Aborted { .. }
        );
        let status = match (driver_decided, g.violated, g.guard_stop) {
            (true, _, _) => status,
            (false, Some(violated), _) => GoalStatus::Aborted {
                code: ErrorCode::PathToleranceViolated,
                reason: format!("{violated} (cancelled by the client)"),
            },
            (false, None, Some(mut stop)) => {
                // Where the arm came to rest after the cancel.
                stop.positions_rad = self.positions_in(&g.goal.trajectory.joint_names);
                GoalStatus::GuardStopped(stop)
            }
            (false, None, None) => status,
        };
        let desired = g
            .goal
            .trajectory
            .points
            .last()
            .map(|p| p.positions_rad.clone())
            .unwrap_or_default();
        let time_from_start_s = match &status {
            GoalStatus::Succeeded => g.goal.duration_s(),
            _ => g.last_t_s,
        };
        Ok(Feedback {
            time_from_start_s,
            actual: self.state.clone(),
            desired_positions_rad: desired,
            wrench: self.wrench,
            status,
        })
    }

    fn positions_in(&self, names: &[String]) -> Vec<f64> {
        names
            .iter()
            .map(|n| {
                self.joint_names
                    .iter()
                    .position(|j| j == n)
                    .and_then(|i| self.state.positions_rad.get(i).copied())
                    .unwrap_or(0.0)
            })
            .collect()
    }
}

/// The median of `values` (0 without any).
fn median(values: &VecDeque<f64>) -> f64 {
    let mut v: Vec<f64> = values.iter().copied().collect();
    v.sort_by(f64::total_cmp);
    match v.len() {
        0 => 0.0,
        n if n % 2 == 1 => v[n / 2],
        n => 0.5 * (v[n / 2 - 1] + v[n / 2]),
    }
}

/// The goal a message is about, if it is about one.
pub(super) fn goal_of(m: &DriverMessage) -> Option<u64> {
    match m {
        DriverMessage::GoalAccepted { goal_id }
        | DriverMessage::GoalRejected { goal_id, .. }
        | DriverMessage::FollowJointTrajectoryFeedback { goal_id, .. }
        | DriverMessage::FollowJointTrajectoryResult { goal_id, .. }
        | DriverMessage::GripperCommandResult { goal_id, .. } => Some(*goal_id),
        _ => None,
    }
}
