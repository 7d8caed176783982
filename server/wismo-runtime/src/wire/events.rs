//! A session's events on the wire: actions, failures, sensor batches (with the radar's reports
//! and replans), rule firings, progress, and the event body every stream and snapshot carries.

use serde::Serialize;
use wismo_cell::{Action, ActionState, Failure, RadarEvent, SensorBatch};
use wismo_planning::Event;

use super::world::PoseDto;
use super::*;

/// An elementary action: its kind and parameters, the target both as the S&P level named it
/// and as a resolved pose.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct ActionDto {
    /// `gross_motion`, `fine_motion`, `open_gripper`, `close_gripper`, `grip`, `screw`,
    /// `sense`, `locate`, `jog` (the cell editor's, never a session's).
    pub kind: &'static str,
    /// The target's symbolic name (motions).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub target: Option<String>,
    /// The target's tool pose (motions).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub target_pose: Option<PoseDto>,
    /// A guarded fine motion's force threshold, newtons.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub force_limit_n: Option<f64>,
    /// A grip's force, newtons.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub force_n: Option<f64>,
    /// A screw drive's turns.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub turns: Option<f64>,
    /// A screw drive's torque limit, newton-metres.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_torque_nm: Option<f64>,
    /// A sensor function's name.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub function: Option<String>,
    /// A locate's search radius, metres.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub radius_m: Option<f64>,
}

impl ActionDto {
    /// The wire form of an action.
    pub fn from_action(a: &Action) -> ActionDto {
        let mut dto = ActionDto {
            kind: a.kind(),
            target: None,
            target_pose: None,
            force_limit_n: None,
            force_n: None,
            turns: None,
            max_torque_nm: None,
            function: None,
            radius_m: None,
        };
        match a {
            Action::GrossMotion { target } => {
                dto.target = Some(target.name.clone());
                dto.target_pose = Some(PoseDto::from_iso(&target.world_from_tool));
            }
            Action::FineMotion { target, guard } => {
                dto.target = Some(target.name.clone());
                dto.target_pose = Some(PoseDto::from_iso(&target.world_from_tool));
                dto.force_limit_n = guard.map(|g| g.max_force_n);
            }
            Action::Grip { force_n } => dto.force_n = Some(*force_n),
            Action::Screw {
                turns,
                max_torque_nm,
            } => {
                dto.turns = Some(*turns);
                dto.max_torque_nm = Some(*max_torque_nm);
            }
            Action::Sense(f) => dto.function = Some(format!("{f:?}").to_lowercase()),
            Action::Locate { around, radius_m } => {
                dto.target = Some(around.name.clone());
                dto.target_pose = Some(PoseDto::from_iso(&around.world_from_tool));
                dto.radius_m = Some(*radius_m);
            }
            Action::Jog(wismo_cell::Jog::Tool { target }) => {
                dto.target = Some(target.name.clone());
                dto.target_pose = Some(PoseDto::from_iso(&target.world_from_tool));
            }
            Action::Jog(wismo_cell::Jog::Joints { name, .. }) => dto.target = Some(name.clone()),
            Action::Jog(wismo_cell::Jog::Joint { joint, step_rad }) => {
                dto.target = Some(format!("J{} {:+.1}°", joint + 1, step_rad.to_degrees()));
            }
            Action::OpenGripper | Action::CloseGripper => {}
        }
        dto
    }
}

/// Why an action did not do what it was sent for.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct FailureDto {
    /// The action's outcome state (`stopped_on_contact`, `blocked`, `failed`).
    pub state: &'static str,
    /// What caused it: `planner`, `ik`, `limits`, `contact`, `missing` or `other`.
    pub cause: &'static str,
    /// The cause in words, as the action level gave it.
    pub reason: String,
}

impl FailureDto {
    /// The wire form of an action level's failure, for an action that ended in `state`.
    pub fn from_failure(state: &'static str, f: &Failure) -> FailureDto {
        FailureDto {
            state,
            cause: f.cause.name(),
            reason: f.reason.clone(),
        }
    }
}

/// The failure of an action, if it failed: the action level's own cause and words.
pub fn failure_of(b: &SensorBatch) -> Option<FailureDto> {
    if let Some(f) = &b.failure {
        return Some(FailureDto::from_failure(b.state.name(), f));
    }
    match &b.state {
        ActionState::Completed => None,
        // An action level that gives no cause: the state says what is known.
        ActionState::StoppedOnContact { force_n, with } => Some(FailureDto {
            state: b.state.name(),
            cause: "contact",
            reason: format!(
                "stopped on contact: {force_n:.1} N against {}",
                with.as_deref().unwrap_or("something")
            ),
        }),
        ActionState::Blocked { reason } | ActionState::Failed { reason } => Some(FailureDto {
            state: b.state.name(),
            cause: "other",
            reason: reason.clone(),
        }),
    }
}

/// A radar report of one scan.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct RadarReportDto {
    /// When, simulated seconds.
    pub time_s: f64,
    /// What changed.
    pub events: Vec<RadarEventDto>,
}

/// One track's change in a radar report.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct RadarEventDto {
    /// `appeared`, `moved` or `vanished`.
    pub kind: &'static str,
    /// The track.
    pub track: String,
    /// The reported (inflated) box's lower corner, world frame, metres.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub min_m: Option<[f64; 3]>,
    /// Its upper corner.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_m: Option<[f64; 3]>,
}

/// An online replan of a gross motion.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct ReplanDto {
    /// When, simulated seconds.
    pub time_s: f64,
    /// The radar tracks that caused it.
    pub tracks: Vec<String>,
    /// What blocked the rest of the path.
    pub blocked_by: String,
    /// Why the arm stopped instead, if it did.
    pub stopped: Option<String>,
    /// The new wrist path, world frame, metres.
    pub wrist_waypoints_m: Vec<[f64; 3]>,
    /// The lowest joint-space speed of the executed motion from the replan until it starts
    /// its final braking into the goal, rad/s: above zero means the arm never stopped.
    pub min_joint_speed_after_rad_s: f64,
    /// When that lowest speed was, seconds.
    pub min_joint_speed_at_s: f64,
}

/// The path a gross motion was planned on.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct PlannedDto {
    /// Wrist-centre waypoints, world frame, metres.
    pub wrist_waypoints_m: Vec<[f64; 3]>,
    /// The kinematic branches the motion used, in order (`front-up-noflip`): one, or several
    /// when the motion changed branch on the way.
    pub branches: Vec<String>,
}

/// A sensor batch on the wire.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct BatchDto {
    /// The action it follows.
    pub action: String,
    /// How the action ended.
    pub state: &'static str,
    /// What went wrong, in words (none when completed).
    pub detail: Option<String>,
    /// The failure, if any.
    pub failure: Option<FailureDto>,
    /// Wrist force, newtons.
    pub force_n: [f64; 3],
    /// Wrist torque, newton-metres.
    pub torque_nm: [f64; 3],
    /// Arm joints, radians.
    pub joints_rad: [f64; 6],
    /// The tool pose.
    pub tool: PoseDto,
    /// Gripper opening, metres.
    pub gripper_width_m: f64,
    /// Grip force, newtons.
    pub grip_force_n: f64,
    /// Whether an object is between the jaws.
    pub object_present: bool,
    /// The object held, if any.
    pub holding: Option<String>,
    /// Whether the held object slipped.
    pub slip: bool,
    /// Simulated time at the end of the action, seconds.
    pub time_s: f64,
    /// The radar's reports during the action.
    pub radar: Vec<RadarReportDto>,
    /// Online replans of a gross motion.
    pub replans: Vec<ReplanDto>,
    /// The planned path of a gross motion.
    pub planned: Option<PlannedDto>,
}

/// The lowest joint-space speed over the motion's steps from `from_s` until the final braking
/// (the steps after the last speed maximum), and when it was.
pub(super) fn min_speed_after(motion: &[(f64, wismo_robot::Joints)], from_s: f64) -> (f64, f64) {
    let first = motion
        .partition_point(|(t, _)| *t < from_s)
        .saturating_sub(1);
    let speeds: Vec<(f64, f64)> = motion
        .get(first..)
        .unwrap_or_default()
        .windows(2)
        .filter(|w| w[1].0 > w[0].0)
        .map(|w| {
            let d: f64 = (0..6).map(|j| (w[1].1[j] - w[0].1[j]).powi(2)).sum();
            (w[1].0, d.sqrt() / (w[1].0 - w[0].0))
        })
        .collect();
    // The final braking: the monotone decrease at the end.
    let mut end = speeds.len();
    while end > 1 && speeds[end - 2].1 >= speeds[end - 1].1 {
        end -= 1;
    }
    speeds[..end]
        .iter()
        .copied()
        .fold((f64::INFINITY, from_s), |(v, t), (ts, s)| {
            if s < v { (s, ts) } else { (v, t) }
        })
}

impl BatchDto {
    /// The wire form of a sensor batch.
    pub fn from_batch(b: &SensorBatch) -> BatchDto {
        let failure = failure_of(b);
        BatchDto {
            action: b.action.to_owned(),
            state: b.state.name(),
            detail: failure.as_ref().map(|f| f.reason.clone()),
            failure,
            force_n: [b.force_n.x, b.force_n.y, b.force_n.z],
            torque_nm: [b.torque_nm.x, b.torque_nm.y, b.torque_nm.z],
            joints_rad: b.joints,
            tool: PoseDto::from_iso(&b.world_from_tool),
            gripper_width_m: b.gripper_width_m,
            grip_force_n: b.grip_force_n,
            object_present: b.object_present,
            holding: b.holding.clone(),
            slip: b.slip,
            time_s: b.time_s,
            radar: b
                .radar
                .iter()
                .map(|r| RadarReportDto {
                    time_s: r.time_s,
                    events: r
                        .events
                        .iter()
                        .map(|e| match e {
                            RadarEvent::Appeared { track, reported }
                            | RadarEvent::Moved { track, reported } => RadarEventDto {
                                kind: if matches!(e, RadarEvent::Appeared { .. }) {
                                    "appeared"
                                } else {
                                    "moved"
                                },
                                track: track.clone(),
                                min_m: Some(reported.min_m.coords.into()),
                                max_m: Some(reported.max_m.coords.into()),
                            },
                            RadarEvent::Vanished { track } => RadarEventDto {
                                kind: "vanished",
                                track: track.clone(),
                                min_m: None,
                                max_m: None,
                            },
                        })
                        .collect(),
                })
                .collect(),
            replans: b
                .replans
                .iter()
                .map(|r| {
                    let (min_speed, min_at) = min_speed_after(&b.motion, r.time_s);
                    ReplanDto {
                        time_s: r.time_s,
                        tracks: r.tracks.clone(),
                        blocked_by: r.blocked_by.clone(),
                        stopped: r.stopped.clone(),
                        wrist_waypoints_m: r.wrist_waypoints_m.clone(),
                        min_joint_speed_after_rad_s: min_speed,
                        min_joint_speed_at_s: min_at,
                    }
                })
                .collect(),
            planned: b.planned.as_ref().map(|p| PlannedDto {
                wrist_waypoints_m: p.wrist_waypoints_m.clone(),
                branches: p.branches.iter().map(|k| k.name()).collect(),
            }),
        }
    }
}

/// A matched condition of a fired rule.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct MatchedDto {
    /// The condition's text.
    pub condition: String,
    /// The fact that matched it (none for a negated condition or a test).
    pub fact: Option<String>,
}

/// Who chose an action: a rule, or an operator teaching it.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum ChosenByDto {
    /// The rule that selected it.
    Rule(String),
    /// The operator who taught it.
    Operator(String),
    /// The reverse motion of an operator's undo.
    Undo(String),
}

/// A numbered event of a session's stream.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct EventDto {
    /// Position in the stream: 0, 1, 2, … with no gaps.
    pub seq: usize,
    /// What happened.
    #[serde(flatten)]
    pub body: EventBody,
}

/// What an event says.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum EventBody {
    /// A breakpoint paused the session (a `status` event `paused` follows).
    BreakpointHit {
        /// Where it stopped.
        hit: crate::wire::BreakHitDto,
    },
    /// An operation began.
    OperationStarted {
        /// Its index.
        index: usize,
        /// The operation.
        operation: OperationDto,
    },
    /// A rule fired.
    RuleFired {
        /// The rule.
        rule: String,
        /// Its kind (`action`, `parameter`, `classify`, `update`).
        rule_kind: String,
        /// Variable bindings.
        bindings: Vec<(String, String)>,
        /// The conditions and the facts that matched them.
        matched: Vec<MatchedDto>,
        /// What it did.
        effects: Vec<String>,
    },
    /// The action chosen next, about to be executed.
    ActionSelected {
        /// The action.
        action: ActionDto,
        /// Who chose it.
        chosen_by: ChosenByDto,
        /// The rule that chose it (empty when taught).
        rule: String,
    },
    /// The action level executed the action: its sensor batch.
    ActionExecuted {
        /// The sensor batch.
        batch: Box<BatchDto>,
    },
    /// An action failed: why.
    ActionFailed {
        /// What failed.
        action: String,
        /// Why.
        #[serde(flatten)]
        failure: FailureDto,
    },
    /// A fault was armed in the cell.
    FaultArmed {
        /// The fault.
        fault: FaultDto,
    },
    /// An armed fault took effect.
    FaultTriggered {
        /// The fault.
        fault: FaultDto,
    },
    /// A rule changed the symbolic state.
    StateChanged {
        /// Subject.
        subject: String,
        /// Attribute.
        attribute: String,
        /// New value.
        value: String,
    },
    /// An operation's goal holds.
    GoalReached {
        /// Its index.
        index: usize,
    },
    /// A command sent on the event stream was started (a step: its action starts now); its
    /// progress and end follow as events, the end being the next `status`.
    CommandStarted {
        /// `step`, `run`, `pause` or `abort`.
        command: &'static str,
        /// The sender's tag for the command, as sent.
        request: Option<String>,
        /// Who drives it (the operator named, else `api`).
        by: String,
    },
    /// Where the action under way stands: sent while it executes (a gross or fine motion),
    /// at most one per [`PROGRESS_PERIOD_S`] of simulated time, never at its last control step
    /// (its end is its `action_executed`). Not in the instruction log: derived from the motion,
    /// which a resume re-creates.
    Progress {
        /// The progress.
        #[serde(flatten)]
        progress: ProgressDto,
    },
    /// The cycle's status changed.
    Status {
        /// The new status (`running`, `paused`, `needs_instruction`, `completed`, `failed`,
        /// `aborted`).
        state: &'static str,
        /// Why, if it stopped.
        reason: Option<String>,
    },
}

/// Where the motion under way stands, as the `progress` events and the session document of
/// `GET /api/sessions/{id}` during an action say it.
///
/// Progress events of an action come while it executes, before the step's own events (the
/// rules fired, `action_selected`, `action_executed`), which are published once it ends.
#[derive(Clone, Debug, PartialEq, Serialize, utoipa::ToSchema)]
pub struct ProgressDto {
    /// The action's number in the session (0-based): the document's `actions` before it ends.
    pub action_index: usize,
    /// The action type (`gross_motion`, `fine_motion`).
    pub action: &'static str,
    /// Where it goes (the target's symbolic name).
    pub target: String,
    /// Fraction of the motion done, by simulated time: in (0, 1).
    pub fraction: f64,
    /// Simulated time since the motion started executing, seconds.
    pub elapsed_s: f64,
    /// The motion's whole simulated duration as planned now, seconds (a replan or a safe stop
    /// changes it).
    pub total_s: f64,
    /// The session's simulated clock, seconds.
    pub time_s: f64,
    /// The tool point (between the jaws), world frame, metres.
    pub tool_m: [f64; 3],
    /// The wrist centre (what gross motions plan), world frame, metres.
    pub wrist_m: [f64; 3],
    /// The arm's kinematic branch (`front-up-noflip`): in the action's first progress event and
    /// whenever it changed since the previous one, else absent.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub branch: Option<String>,
    /// Online replans of the motion so far (a safe stop along the path counts as one).
    pub replans: usize,
}

/// The wire form of a cycle event; `controller` is who controls the session (the chooser of
/// a taught action or an undo's reverse motion).
pub fn event_body(e: &Event, controller: Option<&str>) -> EventBody {
    match e {
        Event::OperationStarted { index, op } => EventBody::OperationStarted {
            index: *index,
            operation: OperationDto::from_op(op),
        },
        Event::RuleFired(x) => EventBody::RuleFired {
            rule: x.rule.clone(),
            rule_kind: format!("{:?}", x.kind).to_lowercase(),
            bindings: x.bindings.clone(),
            matched: x
                .matched
                .iter()
                .map(|(c, f)| MatchedDto {
                    condition: c.clone(),
                    fact: f.clone(),
                })
                .collect(),
            effects: x.effects.clone(),
        },
        Event::ActionSelected { action, rule } => {
            // The cycle names a taught action's chooser `instruction`, an undo's `undo`.
            let chosen_by = match rule.as_str() {
                "instruction" | "undo" => {
                    ChosenByDto::Operator(controller.unwrap_or("operator").to_owned())
                }
                _ => ChosenByDto::Rule(rule.clone()),
            };
            EventBody::ActionSelected {
                action: ActionDto::from_action(action),
                rule: if matches!(chosen_by, ChosenByDto::Rule(_)) {
                    rule.clone()
                } else {
                    String::new()
                },
                chosen_by,
            }
        }
        Event::ActionExecuted { batch } => EventBody::ActionExecuted {
            batch: Box::new(BatchDto::from_batch(batch)),
        },
        Event::StateChanged {
            subject,
            attribute,
            value,
        } => EventBody::StateChanged {
            subject: subject.clone(),
            attribute: attribute.clone(),
            value: value.clone(),
        },
        Event::GoalReached { index } => EventBody::GoalReached { index: *index },
        Event::BreakpointHit(hit) => EventBody::BreakpointHit {
            hit: crate::wire::BreakHitDto::from_hit(hit),
        },
        Event::ActionFailed { action, failure } => EventBody::ActionFailed {
            action: action.kind().to_owned(),
            failure: FailureDto::from_failure("failed", failure),
        },
        Event::FaultArmed(f) => EventBody::FaultArmed {
            fault: FaultDto::from_record(f),
        },
        Event::FaultTriggered(f) => EventBody::FaultTriggered {
            fault: FaultDto::from_record(f),
        },
        Event::Status(s) => EventBody::Status {
            state: s.name(),
            reason: match s {
                wismo_planning::Status::Failed(wismo_planning::FailedAt { reason, .. }) => {
                    Some(reason.clone())
                }
                wismo_planning::Status::NeedsInstruction(q) => Some(format!(
                    "operation {} ({}, {}, {}) needs instruction: no action rule applies",
                    q.operation + 1,
                    q.op.operator,
                    q.op.gripped,
                    q.op.target
                )),
                wismo_planning::Status::Aborted { operation } => {
                    Some(format!("aborted in operation {}", operation + 1))
                }
                _ => None,
            },
        },
    }
}
