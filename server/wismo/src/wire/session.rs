//! The wire form of sessions: events, actions, sensor batches, questions, outcomes, proposals
//! and the session document. One codec, used by the live event stream, the snapshots, the
//! command replies and the replay of an instruction log.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};
use wismo_cell::{
    Action, ActionState, ArmedFault, Failure, FaultKind, FaultRecord, FaultState, RadarEvent,
    SensorBatch,
};
use wismo_planning::{
    Answers, Chosen, ChosenBy, Deviation, Event, Finding, Involved, Offer, Outcome, ParamValue,
    Proposal, ReportEntry, StateFact,
};
use wismo_robot::{Operation, World};

use super::world::PoseDto;

/// One operation on the wire.
#[derive(Clone, Debug, PartialEq, Eq, Deserialize, Serialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct OperationDto {
    /// What is to be done.
    pub operator: String,
    /// The gripped object.
    pub gripped: String,
    /// The target object.
    pub target: String,
}

impl OperationDto {
    /// The wire form of an operation.
    pub fn from_op(o: &Operation) -> OperationDto {
        OperationDto {
            operator: o.operator.clone(),
            gripped: o.gripped.clone(),
            target: o.target.clone(),
        }
    }

    /// The operation it names.
    pub fn to_op(&self) -> Operation {
        Operation {
            operator: self.operator.clone(),
            gripped: self.gripped.clone(),
            target: self.target.clone(),
        }
    }
}

/// Operations as the plan checker takes them: each with its 1-based line.
pub fn numbered(ops: &[OperationDto]) -> Vec<(usize, Operation)> {
    ops.iter()
        .enumerate()
        .map(|(i, o)| (i + 1, o.to_op()))
        .collect()
}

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
fn min_speed_after(motion: &[(f64, wismo_robot::Joints)], from_s: f64) -> (f64, f64) {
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

/// Simulated time between two `progress` events of one action at least, seconds: ten per
/// simulated second at most, whatever the control rate (100 Hz) or the pace.
pub const PROGRESS_PERIOD_S: f64 = 0.1;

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
                wismo_planning::Status::Failed { reason, .. } => Some(reason.clone()),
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

/// A state fact on the wire.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct StateFactDto {
    /// Subject (`probe_1`, `robot`).
    pub subject: String,
    /// Attribute (`location`).
    pub attribute: String,
    /// Value as rules write it.
    pub value: String,
}

impl StateFactDto {
    /// The wire form of a state fact.
    pub fn from_fact(f: &StateFact) -> StateFactDto {
        StateFactDto {
            subject: f.subject.clone(),
            attribute: f.attribute.clone(),
            value: f.value.to_string(),
        }
    }
}

/// A parameter value relative to the operation's objects.
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum ParamValueDto {
    /// A typed position of one of the operation's objects, with an offset in its frame.
    Position {
        /// Position kind (`pre`, `grip`, `place`, …).
        kind: String,
        /// `gripped` or `target`.
        of: RoleDto,
        /// Offset in the object's frame, metres.
        #[serde(default)]
        offset_m: [f64; 3],
    },
    /// A plain number.
    Number(f64),
    /// An attribute of one of the operation's objects, times a factor.
    Attribute {
        /// `gripped` or `target`.
        of: RoleDto,
        /// The attribute.
        attribute: String,
        /// The factor.
        #[serde(default = "one")]
        factor: f64,
    },
}

fn one() -> f64 {
    1.0
}

/// Which object of the operation.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum RoleDto {
    /// The gripped object (`?g`).
    Gripped,
    /// The target object (`?t`).
    Target,
}

impl From<RoleDto> for Involved {
    fn from(r: RoleDto) -> Involved {
        match r {
            RoleDto::Gripped => Involved::Gripped,
            RoleDto::Target => Involved::Target,
        }
    }
}

impl From<Involved> for RoleDto {
    fn from(i: Involved) -> RoleDto {
        match i {
            Involved::Gripped => RoleDto::Gripped,
            Involved::Target => RoleDto::Target,
        }
    }
}

impl From<ParamValueDto> for ParamValue {
    fn from(p: ParamValueDto) -> ParamValue {
        match p {
            ParamValueDto::Position { kind, of, offset_m } => ParamValue::Position {
                kind,
                of: of.into(),
                offset_m,
            },
            ParamValueDto::Number(x) => ParamValue::Number(x),
            ParamValueDto::Attribute {
                of,
                attribute,
                factor,
            } => ParamValue::Attribute {
                of: of.into(),
                attribute,
                factor,
            },
        }
    }
}

impl ParamValueDto {
    /// The wire form of a parameter value.
    pub fn from_value(p: &ParamValue) -> ParamValueDto {
        match p {
            ParamValue::Position { kind, of, offset_m } => ParamValueDto::Position {
                kind: kind.clone(),
                of: (*of).into(),
                offset_m: *offset_m,
            },
            ParamValue::Number(x) => ParamValueDto::Number(*x),
            ParamValue::Attribute {
                of,
                attribute,
                factor,
            } => ParamValueDto::Attribute {
                of: (*of).into(),
                attribute: attribute.clone(),
                factor: *factor,
            },
        }
    }
}

/// One choice of a parameter.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct ParamOptionDto {
    /// The value to send back with `choose`.
    pub value: ParamValueDto,
    /// As rules write it (`pre(?g)`).
    pub text: String,
    /// What it is in this operation (`pre(probe_1)`).
    pub resolved: String,
}

/// A parameter of an offered action.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct ParamOfferDto {
    /// Name.
    pub name: String,
    /// Whether the action needs it.
    pub required: bool,
    /// Whether a position may be offset.
    pub offset_allowed: bool,
    /// Whether a plain number may be given.
    pub number_allowed: bool,
    /// The unit of a number (`N`, `N·m`, `turns`), if the parameter is one.
    pub unit: Option<&'static str>,
    /// The choices, the usual one first.
    pub options: Vec<ParamOptionDto>,
}

/// The unit of a parameter, from its name's suffix.
fn unit_of(name: &str) -> Option<&'static str> {
    if name.ends_with("_nm") {
        Some("N·m")
    } else if name.ends_with("_n") {
        Some("N")
    } else if name.ends_with("_m") {
        Some("m")
    } else if name == "turns" {
        Some("turns")
    } else {
        None
    }
}

/// An action the operator may choose.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct OfferDto {
    /// Action type.
    pub action: String,
    /// What it does.
    pub summary: String,
    /// Its parameters.
    pub params: Vec<ParamOfferDto>,
    /// Not what the operation's goal and objects call for: offered under "more".
    pub more: bool,
}

impl OfferDto {
    /// The wire form of an offer.
    pub fn from_offer(o: &Offer) -> OfferDto {
        OfferDto {
            action: o.action.clone(),
            summary: o.summary.clone(),
            more: o.more,
            params: o
                .params
                .iter()
                .map(|p| ParamOfferDto {
                    name: p.name.clone(),
                    required: p.required,
                    offset_allowed: p.offset_allowed,
                    number_allowed: p.number_allowed,
                    unit: unit_of(&p.name),
                    options: p
                        .options
                        .iter()
                        .map(|x| ParamOptionDto {
                            value: ParamValueDto::from_value(&x.value),
                            text: x.text.clone(),
                            resolved: x.resolved.clone(),
                        })
                        .collect(),
                })
                .collect(),
        }
    }
}

/// The question of a session that needs instruction.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct QuestionDto {
    /// Operation index.
    pub operation: usize,
    /// The operation.
    pub op: OperationDto,
    /// The symbolic state, `[key, value]`.
    pub state: Vec<(String, String)>,
    /// Why no action rule applied.
    pub why: Vec<String>,
    /// The failure of the last action, if it failed: what the operator must recover from.
    pub failure: Option<FailureDto>,
    /// What the classification found deviating from the intended course.
    pub deviations: Vec<DeviationDto>,
    /// The action the most similar learned substrategy would take, parameters filled in: the
    /// dialog leads with it, and `follow` takes it.
    pub prediction: Option<PredictionDto>,
    /// The plausible next step of a delivery (approach, open, descend, grip, lift, carry, set
    /// down, release, retreat), read off the symbolic state: the dialog's default when there
    /// is no `prediction`. Absent for other goals or when the state fits no step.
    pub suggestion: Option<SuggestionDto>,
    /// The actions the operator may choose (those that fit the operation first; `more` marks
    /// the rest).
    pub offers: Vec<OfferDto>,
}

/// The plausible next step: an offered action with its parameters, and why.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct SuggestionDto {
    /// The action with its parameters relative to the operation's objects.
    pub chosen: ChosenDto,
    /// Why it is the next step, in words.
    pub reason: String,
}

/// What speaks against a choice before it runs (`POST /api/sessions/{id}/check`).
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct WarningDto {
    /// `nothing_to_grip`, `already_holding`, `already_open`, `already_there` or `collision`.
    pub kind: &'static str,
    /// In words, naming the objects, distances in mm.
    pub message: String,
}

impl WarningDto {
    /// The wire form of a warning.
    pub fn from_warning(w: &wismo_planning::Warning) -> WarningDto {
        WarningDto {
            kind: w.kind.name(),
            message: w.message.clone(),
        }
    }
}

/// The answer of `POST /api/sessions/{id}/check`.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct WarningsDto {
    /// Empty: nothing speaks against the choice.
    pub warnings: Vec<WarningDto>,
}

/// A predicted action: what a learned substrategy would do here.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct PredictionDto {
    /// The action with its parameters relative to the operation's objects.
    pub chosen: ChosenDto,
    /// The substrategy it comes from (`grasp_peg`).
    pub substrategy: String,
    /// The learned rule that would select it.
    pub rule: String,
    /// The substrategy's steps from this one on: what following it agrees to.
    pub sequence: Vec<ChosenDto>,
}

impl PredictionDto {
    /// The wire form of a prediction.
    pub fn from_prediction(p: &wismo_planning::Prediction) -> PredictionDto {
        PredictionDto {
            chosen: ChosenDto::from_chosen(&p.chosen),
            substrategy: p.substrategy.clone(),
            rule: p.rule.clone(),
            sequence: p.sequence.iter().map(ChosenDto::from_chosen).collect(),
        }
    }
}

/// A deviation the classification found: an object missing (with where it was expected), an
/// approach stopped on contact, two slips in a row.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct DeviationDto {
    /// The object.
    pub object: String,
    /// `missing`, `contact` or `slip`.
    pub kind: String,
    /// Where the model expected it (its location before).
    pub expected_location: Option<String>,
    /// Its expected base position, world frame, metres.
    pub expected_position_m: Option<[f64; 3]>,
    /// In words.
    pub text: String,
}

impl DeviationDto {
    /// The wire form of a deviation.
    pub fn from_deviation(d: &Deviation) -> DeviationDto {
        DeviationDto {
            object: d.object.clone(),
            kind: format!("{:?}", d.kind).to_lowercase(),
            expected_location: d.expected_location.clone(),
            expected_position_m: d.expected_position_m,
            text: d.text.clone(),
        }
    }
}

/// A choice on the wire.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct ChosenDto {
    /// Action type.
    pub action: String,
    /// Parameters.
    pub params: Vec<NamedParamDto>,
}

/// A named parameter of a choice.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct NamedParamDto {
    /// Name.
    pub name: String,
    /// Value.
    pub value: ParamValueDto,
    /// As rules write it.
    pub text: String,
}

impl ChosenDto {
    /// The wire form of a choice.
    pub fn from_chosen(c: &Chosen) -> ChosenDto {
        ChosenDto {
            action: c.action.clone(),
            params: c
                .params
                .iter()
                .map(|(n, v)| NamedParamDto {
                    name: n.clone(),
                    value: ParamValueDto::from_value(v),
                    text: v.text(),
                })
                .collect(),
        }
    }
}

/// An executed choice waiting for its classification to be confirmed or corrected.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct OutcomeDto {
    /// Operation index.
    pub operation: usize,
    /// The choice.
    pub chosen: ChosenDto,
    /// The action sent to the action level.
    pub executed: ActionDto,
    /// The sensor batch.
    pub batch: BatchDto,
    /// The classification the rules made.
    pub classification: Vec<StateFactDto>,
    /// The symbolic state now.
    pub state: Vec<StateFactDto>,
    /// What the action was meant to achieve.
    pub meant: Vec<StateFactDto>,
    /// Whether the classification gives what it was meant to: confirmed by going on.
    pub as_meant: bool,
}

impl OutcomeDto {
    /// The wire form of an outcome.
    pub fn from_outcome(o: &Outcome) -> OutcomeDto {
        OutcomeDto {
            operation: o.operation,
            chosen: ChosenDto::from_chosen(&o.chosen),
            executed: ActionDto::from_action(&o.executed),
            batch: BatchDto::from_batch(&o.batch),
            classification: o
                .classification
                .iter()
                .map(StateFactDto::from_fact)
                .collect(),
            state: o.state.iter().map(StateFactDto::from_fact).collect(),
            meant: o.meant.iter().map(StateFactDto::from_fact).collect(),
            as_meant: o.as_meant,
        }
    }
}

/// A finding of the checks against the rule base.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct FindingDto {
    /// `conflict`, `redundant`, `subsumes`, `subsumed`, `mergeable`, …
    pub kind: &'static str,
    /// The new rule.
    pub new_rule: String,
    /// The other rule.
    pub existing_rule: String,
    /// The new rule's text.
    pub new_text: String,
    /// The other rule's text.
    pub existing_text: String,
    /// Whether the other rule is learned.
    pub existing_learned: bool,
    /// For a merge: the classes both become.
    pub merged_class: Option<(String, String)>,
}

impl FindingDto {
    /// The wire form of a finding.
    pub fn from_finding(f: &Finding) -> FindingDto {
        FindingDto {
            kind: f.kind.name(),
            new_rule: f.new_rule.clone(),
            existing_rule: f.existing_rule.clone(),
            new_text: f.new_text.clone(),
            existing_text: f.existing_text.clone(),
            existing_learned: f.existing_learned,
            merged_class: f.merged_class.clone(),
        }
    }
}

/// A rule on the wire: its name and text.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct RuleTextDto {
    /// Name.
    pub name: String,
    /// Text.
    pub text: String,
}

/// A node of a substrategy graph.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct GraphNodeDto {
    /// Id.
    pub id: String,
    /// Label.
    pub label: String,
}

/// An edge of a substrategy graph.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct GraphEdgeDto {
    /// From node.
    pub from: String,
    /// To node.
    pub to: String,
    /// Label.
    pub label: String,
}

/// A substrategy graph with its DOT text.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct ProposalGraphDto {
    /// Nodes.
    pub nodes: Vec<GraphNodeDto>,
    /// Edges.
    pub edges: Vec<GraphEdgeDto>,
    /// DOT.
    pub dot: String,
}

/// The class level rules are generalised to.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct LevelDto {
    /// The gripped object's class.
    pub gripped: String,
    /// The target object's class.
    pub target: String,
}

/// The classes each object could be generalised to.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct ClassOptionsDto {
    /// The gripped object's classes, most specific first.
    pub gripped: Vec<String>,
    /// The target object's classes.
    pub target: Vec<String>,
}

/// The rules proposed from a demonstration.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct ProposalDto {
    /// The demonstration.
    pub demonstration: String,
    /// Its operation.
    pub operation: OperationDto,
    /// The class level.
    pub level: LevelDto,
    /// The classes it could be generalised to instead.
    pub class_options: ClassOptionsDto,
    /// All rules as one text.
    pub text: String,
    /// The rules.
    pub rules: Vec<RuleTextDto>,
    /// What the checks found.
    pub findings: Vec<FindingDto>,
    /// Number of conflicts.
    pub conflicts: usize,
    /// The substrategy.
    pub graph: ProposalGraphDto,
    /// Situations the demonstration never showed in which a new rule would fire.
    pub unseen: Vec<UnseenDto>,
    /// Learned rules followed in the operation (they replace their originals on acceptance).
    pub followed: Vec<String>,
    /// Per new rule, the hand-written rules it overrides where both apply.
    pub overrides: Vec<(String, Vec<String>)>,
}

/// A situation the demonstration never showed in which a rule would fire.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct UnseenDto {
    /// The rule.
    pub rule: String,
    /// The situation.
    pub situation: String,
}

impl ProposalDto {
    /// The wire form of a proposal.
    pub fn from_proposal(p: &Proposal, world: &World) -> ProposalDto {
        let classes = |object: &str| -> Vec<String> {
            world
                .object(object)
                .map(|o| {
                    world
                        .ancestors(&o.class)
                        .into_iter()
                        .map(str::to_owned)
                        .collect()
                })
                .unwrap_or_default()
        };
        let op = &p.demonstration.op;
        ProposalDto {
            demonstration: p.demonstration.id.clone(),
            operation: OperationDto::from_op(op),
            level: LevelDto {
                gripped: p.level.gripped.clone(),
                target: p.level.target.clone(),
            },
            class_options: ClassOptionsDto {
                gripped: classes(&op.gripped),
                target: classes(&op.target),
            },
            text: p.text(),
            rules: p
                .rules
                .iter()
                .map(|r| RuleTextDto {
                    name: r.name().to_owned(),
                    text: r.text(),
                })
                .collect(),
            findings: p.findings.iter().map(FindingDto::from_finding).collect(),
            conflicts: p.conflicts().len(),
            graph: ProposalGraphDto {
                nodes: p
                    .graph
                    .nodes
                    .iter()
                    .map(|n| GraphNodeDto {
                        id: n.id.clone(),
                        label: n.label.clone(),
                    })
                    .collect(),
                edges: p
                    .graph
                    .edges
                    .iter()
                    .map(|e| GraphEdgeDto {
                        from: e.from.clone(),
                        to: e.to.clone(),
                        label: e.label.clone(),
                    })
                    .collect(),
                dot: p.graph.dot(&p.demonstration.id),
            },
            unseen: p
                .unseen
                .iter()
                .map(|u| UnseenDto {
                    rule: u.rule.clone(),
                    situation: u.situation.clone(),
                })
                .collect(),
            followed: p.followed.clone(),
            overrides: p.overrides.clone(),
        }
    }
}

/// Operator answers so far.
#[derive(Clone, Copy, Debug, Serialize, utoipa::ToSchema)]
pub struct AnswersDto {
    /// Actions chosen.
    pub choices: usize,
    /// Classifications confirmed.
    pub confirmations: usize,
    /// Classifications corrected.
    pub corrections: usize,
    /// Proposals reviewed.
    pub reviews: usize,
    /// Steps undone.
    pub undos: usize,
    /// Predictions followed.
    pub predicted: usize,
    /// Outcomes as meant, confirmed by going on (not answers).
    pub continued: usize,
    /// All answers.
    pub total: usize,
}

impl AnswersDto {
    /// The wire form of the answer counts.
    pub fn from_answers(a: Answers) -> AnswersDto {
        AnswersDto {
            choices: a.choices,
            confirmations: a.confirmations,
            corrections: a.corrections,
            reviews: a.reviews,
            undos: a.undos,
            predicted: a.predicted,
            continued: a.continued,
            total: a.total(),
        }
    }
}

/// What the last accept did.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct AcceptReportDto {
    /// Rules added.
    pub installed: Vec<String>,
    /// New rules not added (new, existing).
    pub redundant: Vec<(String, String)>,
    /// Learned rules replaced (existing, new).
    pub replaced: Vec<(String, String)>,
    /// Learned rules merged (existing, new, class).
    pub merged: Vec<(String, String, String)>,
    /// The learned rule files the added rules were saved in (one per substrategy), as paths
    /// on the server; `POST /api/rules/undo-accept` takes the accept back.
    pub files: Vec<String>,
}

/// One executed action of the run report.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct ReportedActionDto {
    /// Operation index.
    pub operation: usize,
    /// The action.
    pub action: ActionDto,
    /// Who chose it.
    pub chosen_by: ChosenByDto,
    /// How it ended.
    pub state: &'static str,
    /// Why it failed, if it did.
    pub failure: Option<FailureDto>,
}

impl ReportedActionDto {
    /// The wire form of a run report's entry.
    pub fn from_entry(e: &ReportEntry) -> ReportedActionDto {
        ReportedActionDto {
            operation: e.operation,
            action: ActionDto::from_action(&e.action),
            chosen_by: match &e.chosen_by {
                ChosenBy::Rule(r) => ChosenByDto::Rule(r.clone()),
                ChosenBy::Operator(o) => ChosenByDto::Operator(o.clone()),
                ChosenBy::Undo(o) => ChosenByDto::Undo(o.clone()),
            },
            state: e.state,
            failure: e
                .failure
                .as_ref()
                .map(|f| FailureDto::from_failure(e.state, f)),
        }
    }
}

/// A fault armed in a session's cell.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct FaultDto {
    /// Its number in the session.
    pub id: u64,
    /// `slip`, `missing`, `displaced` or `obstacle`.
    pub kind: &'static str,
    /// The object it concerns (for an obstacle, the box's name).
    pub object: String,
    /// A displacement, world frame, metres.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub offset_m: Option<[f64; 3]>,
    /// An obstacle's centre, world frame, metres.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub centre_m: Option<[f64; 3]>,
    /// An obstacle's edge lengths, metres.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub size_m: Option<[f64; 3]>,
    /// `armed` or `triggered`.
    pub state: &'static str,
    /// When it took effect, simulated seconds.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub triggered_at_s: Option<f64>,
    /// The action it took effect in.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub triggered_by: Option<&'static str>,
}

impl FaultDto {
    /// The wire form of an armed fault.
    pub fn from_record(r: &FaultRecord) -> FaultDto {
        let ArmedFault { object, kind } = &r.fault;
        let (offset_m, centre_m, size_m) = match kind {
            FaultKind::Displaced { offset_m } => (Some((*offset_m).into()), None, None),
            FaultKind::Obstacle { centre_m, size_m } => {
                (None, Some(centre_m.coords.into()), Some((*size_m).into()))
            }
            _ => (None, None, None),
        };
        let (state, triggered_at_s, triggered_by) = match &r.state {
            FaultState::Armed => ("armed", None, None),
            FaultState::Triggered { time_s, action } => ("triggered", Some(*time_s), Some(*action)),
        };
        FaultDto {
            id: r.id,
            kind: kind.name(),
            object: object.clone(),
            offset_m,
            centre_m,
            size_m,
            state,
            triggered_at_s,
            triggered_by,
        }
    }
}

/// The session document: `GET /api/sessions/{id}`, the `snapshot` messages of the event
/// stream, and the reply to every command.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct SessionDto {
    /// Always `snapshot`.
    pub kind: &'static str,
    /// Snapshot number: clients keep the highest they have seen.
    pub version: u64,
    /// The session's number in this server.
    pub session: u64,
    /// Its name (its instruction log's and recording's stem).
    pub name: String,
    /// The world it runs in (`GET /api/worlds`).
    pub world: String,
    /// `running`, `paused`, `needs_instruction`, `confirming`, `reviewing`, `completed`,
    /// `failed` or `aborted` — what the session is really doing.
    pub state: &'static str,
    /// Who controls the arm (none: anyone may drive it, nobody answers questions).
    pub controller: Option<String>,
    /// How the session was last driven: `run` goes on after an answer, `step` pauses.
    pub driving: &'static str,
    /// The rule set it runs on.
    pub rules: Vec<String>,
    /// The plan.
    pub plan: Vec<OperationDto>,
    /// The current operation's index (the plan's length when done).
    pub operation_index: usize,
    /// The current operation.
    pub current_operation: Option<OperationDto>,
    /// Operations whose goal was reached.
    pub operations_completed: usize,
    /// Why it stopped or waits.
    pub reason: Option<String>,
    /// The operation a failed or aborted session stopped in.
    pub failed_operation: Option<usize>,
    /// The last failed action's cause.
    pub failure: Option<FailureDto>,
    /// Questions asked so far.
    pub questions: usize,
    /// Operator answers so far.
    pub answers: AnswersDto,
    /// The open question.
    pub question: Option<QuestionDto>,
    /// The outcome awaiting confirmation.
    pub outcome: Option<OutcomeDto>,
    /// The proposal awaiting review.
    pub proposal: Option<ProposalDto>,
    /// What the last accept did.
    pub last_accept: Option<AcceptReportDto>,
    /// Faults armed in the cell.
    pub faults: Vec<FaultDto>,
    /// The symbolic state.
    pub symbolic_state: BTreeMap<String, String>,
    /// The last sensor batch.
    pub batch: Option<BatchDto>,
    /// Actions executed.
    pub actions: usize,
    /// Simulated time, seconds.
    pub simulated_s: f64,
    /// Every executed action in order, with who chose it.
    pub report: Vec<ReportedActionDto>,
    /// The learned rules this session knows (as rule text).
    pub library: String,
    /// Every event so far (only in `GET /api/sessions/{id}`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub events: Option<Vec<EventDto>>,
    /// The action under way, while one executes (in `GET /api/sessions/{id}` and the first
    /// snapshot of the event stream; the stream's own snapshots come between actions).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub progress: Option<ProgressDto>,
    /// The breakpoints set (`PUT /api/sessions/{id}/breakpoints`), sorted.
    pub breakpoints: Vec<crate::wire::BreakpointDto>,
    /// The breakpoint the session is paused at, if one paused it.
    pub breakpoint: Option<crate::wire::BreakHitDto>,
}

/// The answer to `POST /api/plans`.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct CreatedDto {
    /// The session's number.
    pub session: u64,
    /// Its name.
    pub name: String,
    /// Its state.
    pub state: &'static str,
    /// Number of operations.
    pub operations: usize,
    /// Where to read it.
    pub url: String,
    /// Where its events stream (WebSocket).
    pub events_url: String,
    /// The session document.
    pub snapshot: SessionDto,
}

/// A session in the list.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct SessionSummaryDto {
    /// Number.
    pub session: u64,
    /// Name.
    pub name: String,
    /// State.
    pub state: &'static str,
    /// Controller.
    pub controller: Option<String>,
    /// Current operation index.
    pub operation_index: usize,
    /// Number of operations.
    pub operations: usize,
    /// The current operation.
    pub current_operation: Option<OperationDto>,
    /// The plan, one line per operation (`put, probe_1, freezer`), finished or not.
    pub plan: Vec<String>,
    /// Rule set.
    pub rules: Vec<String>,
}

/// An interrupted session that can be resumed from its log.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct InterruptedDto {
    /// Its name.
    pub name: String,
    /// Its world.
    pub world: String,
    /// Its plan, one line per operation.
    pub plan: Vec<String>,
}

/// `GET /api/sessions`.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct SessionListDto {
    /// The sessions of this server.
    pub sessions: Vec<SessionSummaryDto>,
    /// Interrupted sessions of the recordings folder.
    pub interrupted: Vec<InterruptedDto>,
}
