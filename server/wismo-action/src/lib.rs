//! The action level's interface: the elementary actions the strategy & planning level sends
//! ([`Action`], [`Target`], [`Jog`]), the sensor batch it gets back after every action
//! ([`SensorBatch`], [`ActionState`], [`Failure`]), the deviations a test or demonstration arms
//! ([`ArmedFault`]), and the trait any action level implements ([`ActionLevel`]) — the paper's
//! client/server line between the S&P level and the robot.
//!
//! # Invariants
//!
//! - Nothing here knows how an action is carried out: no planner, no simulator, no controller.
//!   The planning crate depends on this crate only; the server composes a concrete action level
//!   (the simulated cell of `wismo-cell`).
//! - Poses are `wismo-robot`'s (`Iso3`, joints in radians), lengths in metres, forces in newtons.

use wismo_robot::{Iso3, Joints, KinematicState, Point3, Vec3};

/// A place for the tool to go: its symbolic name (for logs and rules) and the resolved pose.
#[derive(Clone, Debug, PartialEq)]
pub struct Target {
    /// What the S&P level called it, e.g. `probe_1.pre` or `freezer.place + (0, 0, 0.02)`.
    pub name: String,
    /// The tool pose, gripper pointing down.
    pub world_from_tool: Iso3,
}

/// Stop a fine motion when the wrist force exceeds a threshold.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ForceGuard {
    /// Threshold on the magnitude of the wrist force, newtons.
    pub max_force_n: f64,
}

/// A sensor function of the action level.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SensorFunction {
    /// Read the wrist force/torque sensor.
    ForceTorque,
    /// Check whether an object is between the jaws.
    Presence,
}

/// An elementary action: one robot motion, gripper motion or sensor function.
#[derive(Clone, Debug, PartialEq)]
pub enum Action {
    /// A motion between pre-positions with collision avoidance, through the path planner.
    GrossMotion {
        /// Where to go.
        target: Target,
    },
    /// A straight Cartesian motion without avoidance (pre-position ↔ grip position), optionally
    /// stopped by a force threshold.
    FineMotion {
        /// Where to go.
        target: Target,
        /// Stop on contact above this force.
        guard: Option<ForceGuard>,
    },
    /// Open the jaws fully (releasing whatever is held).
    OpenGripper,
    /// Close the jaws fully with no force control (an empty gripper closes to zero width).
    CloseGripper,
    /// Close the jaws on an object with the given grip force.
    Grip {
        /// Grip force, newtons.
        force_n: f64,
    },
    /// Drive a screw with the held powered screwdriver.
    Screw {
        /// Turns to drive at most.
        turns: f64,
        /// Stop when the torque reaches this, newton-metres.
        max_torque_nm: f64,
    },
    /// A sensor function without motion.
    Sense(SensorFunction),
    /// Measure where an object actually stands: look for a movable object whose axis lies
    /// within `radius_m` (horizontally) of the target's tool point, and report its pose
    /// ([`SensorBatch::located`]). The arm does not move.
    Locate {
        /// Where to look: the model's position of the object (e.g. its grip position).
        around: Target,
        /// Search radius about the target, metres.
        radius_m: f64,
    },
    /// A jog, as at a teach pendant: a small motion the operator commands directly. It is
    /// checked before it starts — joint limits, reach, and the exact collision check of the
    /// whole motion — and refused ([`ActionState::Blocked`] with the cause) rather than
    /// stopped on contact; the arm then does not move.
    Jog(Jog),
}

/// What a jog moves.
#[derive(Clone, Debug, PartialEq)]
pub enum Jog {
    /// Turn one joint by a step (joint space).
    Joint {
        /// The joint, from 0 (J1).
        joint: usize,
        /// The step, radians (signed).
        step_rad: f64,
    },
    /// Move the tool on a straight line to a pose (tool space); the hand stays as the target
    /// says (pointing down for a pendant's tool jog).
    Tool {
        /// Where the tool goes.
        target: Target,
    },
    /// Go to joint values, interpolated in joint space (back home, for one).
    Joints {
        /// What the joint values stand for (`home`).
        name: String,
        /// The joint values, radians.
        joints: Joints,
    },
}

impl Action {
    /// The action type's name as rules and logs use it.
    pub fn kind(&self) -> &'static str {
        match self {
            Action::GrossMotion { .. } => "gross_motion",
            Action::FineMotion { .. } => "fine_motion",
            Action::OpenGripper => "open_gripper",
            Action::CloseGripper => "close_gripper",
            Action::Grip { .. } => "grip",
            Action::Screw { .. } => "screw",
            Action::Sense(_) => "sense",
            Action::Locate { .. } => "locate",
            Action::Jog(_) => "jog",
        }
    }

    /// Which component carries the action out (the paper's question a).
    pub fn component(&self) -> Component {
        match self {
            Action::GrossMotion { .. } => Component::PathPlanner,
            Action::FineMotion { .. } | Action::Jog(_) => Component::Arm,
            Action::OpenGripper
            | Action::CloseGripper
            | Action::Grip { .. }
            | Action::Screw { .. } => Component::Gripper,
            Action::Sense(_) | Action::Locate { .. } => Component::Sensors,
        }
    }
}

/// The component that executes an action (the paper's three command classes plus sensing).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Component {
    /// Gross motions: planned collision-free first.
    PathPlanner,
    /// Fine motions: straight to the robot controller.
    Arm,
    /// Gripper and manipulation commands.
    Gripper,
    /// Sensor functions.
    Sensors,
}

/// How an action ended.
#[derive(Clone, Debug, PartialEq)]
pub enum ActionState {
    /// Done as commanded.
    Completed,
    /// A guarded or gross motion stopped because the wrist force exceeded the threshold.
    StoppedOnContact {
        /// Magnitude of the wrist force at the stop, newtons.
        force_n: f64,
        /// What was touched, if the simulation knows.
        with: Option<String>,
    },
    /// The motion could not start: no collision-free path, target unreachable.
    Blocked {
        /// Why.
        reason: String,
    },
    /// The action started and failed.
    Failed {
        /// Why.
        reason: String,
    },
}

impl ActionState {
    /// The state's name as rules use it.
    pub fn name(&self) -> &'static str {
        match self {
            ActionState::Completed => "completed",
            ActionState::StoppedOnContact { .. } => "stopped_on_contact",
            ActionState::Blocked { .. } => "blocked",
            ActionState::Failed { .. } => "failed",
        }
    }
}

/// What kind of thing made an action fail or stop: the first question an operator (or a
/// corrective rule) asks about a failure.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum FailureCause {
    /// The path planner found no collision-free path (or stopped safely when the rest of the
    /// path became blocked).
    Planner,
    /// Inverse kinematics has no solution (out of reach, singular).
    Ik,
    /// A joint or workspace limit would be exceeded.
    Limits,
    /// The arm or the held object touched something it should not have.
    Contact,
    /// An object the action needs is not where it should be.
    Missing,
    /// Anything else (e.g. no screwdriver in the gripper).
    Other,
}

impl FailureCause {
    /// The cause's name on the wire and in logs.
    pub fn name(self) -> &'static str {
        match self {
            FailureCause::Planner => "planner",
            FailureCause::Ik => "ik",
            FailureCause::Limits => "limits",
            FailureCause::Contact => "contact",
            FailureCause::Missing => "missing",
            FailureCause::Other => "other",
        }
    }

    /// The cause of that name.
    pub fn from_name(s: &str) -> Option<FailureCause> {
        [
            FailureCause::Planner,
            FailureCause::Ik,
            FailureCause::Limits,
            FailureCause::Contact,
            FailureCause::Missing,
            FailureCause::Other,
        ]
        .into_iter()
        .find(|c| c.name() == s)
    }
}

/// Why an action failed, was blocked or stopped where it should not have: a cause and the
/// controller's own words (e.g. "no path to pre(probe_1): goal cell … is forbidden: the arm
/// would collide with camera_mast").
#[derive(Clone, Debug, PartialEq)]
pub struct Failure {
    /// The kind of failure.
    pub cause: FailureCause,
    /// What happened, in full.
    pub reason: String,
}

impl std::fmt::Display for Failure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}", self.cause.name(), self.reason)
    }
}

/// An object found by [`Action::Locate`].
#[derive(Clone, Debug, PartialEq)]
pub struct Located {
    /// The body found, if the cell can tell (the simulation can; a camera reports poses only).
    pub object: Option<String>,
    /// Its measured pose (the object frame: base centre, upright).
    pub world_from_object: Iso3,
    /// Horizontal distance of its axis from where the search looked, metres.
    pub distance_m: f64,
}

/// A deviation to arm in the cell: it takes effect at the next action it matches (see
/// [`FaultKind`]), once.
#[derive(Clone, Debug, PartialEq)]
pub struct ArmedFault {
    /// The object it concerns; for an obstacle, the name the new box gets.
    pub object: String,
    /// What happens.
    pub kind: FaultKind,
}

/// What an armed fault does, and when it matches.
///
/// `Missing`, `Slip` and `Displaced` match the next action that approaches or grips the
/// object: a gross or fine motion whose target's tool point lies above or at the object
/// (horizontally within the object's radius plus 5 cm of its axis), or a grip with the object
/// between the jaws. A slip takes effect at the next *grip* of the object only (that grip
/// slips). `Obstacle` matches the next gross motion, whatever its target: the box is there
/// before the arm starts.
#[derive(Clone, Debug, PartialEq)]
pub enum FaultKind {
    /// The object disappears from the cell.
    Missing,
    /// The next grip of the object slips (its surface is slippery for that grip).
    Slip,
    /// The object is moved by an offset from where it stands.
    Displaced {
        /// Offset, world frame, metres.
        offset_m: Vec3,
    },
    /// An unmodelled box appears (axis-aligned).
    Obstacle {
        /// Centre, world frame, metres.
        centre_m: Point3,
        /// Edge lengths, metres.
        size_m: Vec3,
    },
}

impl FaultKind {
    /// The kind's name on the wire and in logs.
    pub fn name(&self) -> &'static str {
        match self {
            FaultKind::Missing => "missing",
            FaultKind::Slip => "slip",
            FaultKind::Displaced { .. } => "displaced",
            FaultKind::Obstacle { .. } => "obstacle",
        }
    }
}

/// Whether an armed fault has taken effect.
#[derive(Clone, Debug, PartialEq)]
pub enum FaultState {
    /// Waiting for a matching action.
    Armed,
    /// Took effect at the start of an action.
    Triggered {
        /// Simulated time, seconds.
        time_s: f64,
        /// The action type it matched.
        action: &'static str,
    },
}

impl FaultState {
    /// `armed` or `triggered`.
    pub fn name(&self) -> &'static str {
        match self {
            FaultState::Armed => "armed",
            FaultState::Triggered { .. } => "triggered",
        }
    }
}

/// An armed fault as the cell reports it.
#[derive(Clone, Debug, PartialEq)]
pub struct FaultRecord {
    /// Its number in this cell, from 1, in arming order.
    pub id: u64,
    /// The fault.
    pub fault: ArmedFault,
    /// Armed or triggered.
    pub state: FaultState,
}

/// Why a fault could not be armed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum FaultError {
    /// The action level cannot inject faults (a real controller).
    #[error("this action level does not support fault injection")]
    Unsupported,
    /// No such object in the cell.
    #[error("no object named `{0}` in the cell")]
    UnknownObject(String),
    /// The fault does not make sense as given.
    #[error("{field}: {reason}")]
    Invalid {
        /// The field at fault (`offset_m`, `size_m`, `centre_m`, `object`).
        field: &'static str,
        /// Why.
        reason: String,
    },
}

/// A gross motion's plan, for logs and the viewer.
#[derive(Clone, Debug, PartialEq)]
pub struct PlannedPath {
    /// Wrist-centre waypoints in the world, metres.
    pub wrist_waypoints_m: Vec<[f64; 3]>,
    /// Number of c-space cells on the path.
    pub cells: usize,
    /// Time spent planning, seconds.
    pub planning_s: f64,
    /// Minimum clearance to the modelled obstacles found by the exact check, metres.
    pub min_clearance_m: f64,
    /// The kinematic branches the motion used, in order: one entry, or several when the motion
    /// changed branch (each change its own joint-space motion through free space).
    pub branches: Vec<KinematicState>,
    /// The exactly checked straight motions out of a start (or into a goal) that is free but
    /// lies in a conservatively forbidden c-space cell, in the order the arm makes them.
    pub end_motions: Vec<PlannedEnd>,
    /// The planners that answered, in words, one per c-space path (`MINPOT`; `the optimal
    /// planner (A*) on the 2.5 cm grid` after a fallback).
    pub planners: Vec<String>,
    /// Why a planner found nothing before another answered, in words (empty when MINPOT
    /// answered every path).
    pub fallbacks: Vec<String>,
}

/// An exactly checked straight wrist motion at one end of a planned gross motion.
#[derive(Clone, Debug, PartialEq)]
pub struct PlannedEnd {
    /// `true`: an escape from the start; `false`: an approach into the goal.
    pub at_start: bool,
    /// The exact end, wrist centre in the world, metres.
    pub exact_wrist_m: [f64; 3],
    /// The free-cell end of the straight motion, wrist centre in the world, metres.
    pub cell_wrist_m: [f64; 3],
    /// Its length, metres.
    pub length_m: f64,
    /// Its least clearance from the exact check, metres.
    pub min_clearance_m: f64,
    /// Why the exact end's cell is forbidden, in words.
    pub why_forbidden: String,
}

/// The batch of sensor data gathered after every action, with the action state.
#[derive(Clone, Debug, PartialEq)]
pub struct SensorBatch {
    /// The action type that produced it.
    pub action: &'static str,
    /// How it ended.
    pub state: ActionState,
    /// Wrist force in the world frame, newtons.
    pub force_n: Vec3,
    /// The body in deepest contact with the arm or the held object, if any (the simulation
    /// knows; a real cell would report forces only).
    pub touching: Option<String>,
    /// Wrist torque about the tool point in the world frame, newton-metres.
    pub torque_nm: Vec3,
    /// Joint positions, radians.
    pub joints: Joints,
    /// Tool pose.
    pub world_from_tool: Iso3,
    /// Distance between the jaws, metres.
    pub gripper_width_m: f64,
    /// Grip force, newtons.
    pub grip_force_n: f64,
    /// Whether an object is between the jaws.
    pub object_present: bool,
    /// The held object, if any (the simulation knows; a real gripper reports presence only).
    pub holding: Option<String>,
    /// Whether the held object slipped during the action.
    pub slip: bool,
    /// Simulated time at the end of the action, seconds.
    pub time_s: f64,
    /// The executed motion, sampled: time and joints (empty for non-motions).
    pub motion: Vec<(f64, Joints)>,
    /// For gross motions, the planned path.
    pub planned: Option<PlannedPath>,
    /// For gross motions, the radar reports with changes received while the arm moved.
    pub radar: Vec<RadarReport>,
    /// For gross motions, every online replan: a new path spliced in, or a safe stop.
    pub replans: Vec<Replan>,
    /// Why the action failed, was blocked, or (for a gross motion) stopped on contact; `None`
    /// when it did what was commanded or stopped on contact as a guarded motion should.
    pub failure: Option<Failure>,
    /// For [`Action::Locate`], the object found (`None`: nothing within the radius).
    pub located: Option<Located>,
}

/// One online replan during a gross motion.
#[derive(Clone, Debug, PartialEq)]
pub struct Replan {
    /// Simulated time of the radar report that caused it, seconds.
    pub time_s: f64,
    /// The radar tracks the report changed.
    pub tracks: Vec<String>,
    /// Why the rest of the path was blocked (e.g. "the arm would collide with radar:box_1").
    pub blocked_by: String,
    /// `None` if a new path was spliced in; else why the arm stopped instead.
    pub stopped: Option<String>,
    /// The new path's corner points (wrist centre, world frame), empty for a stop.
    pub wrist_waypoints_m: Vec<[f64; 3]>,
}

/// What a robot controller (or the simulated cell) offers the S&P level.
///
/// API boundary: the planning crate sees this trait and its value types only.
pub trait ActionLevel {
    /// Executes one elementary action and returns the sensor batch.
    fn execute(&mut self, action: &Action) -> SensorBatch;

    /// The current sensor readings without acting.
    fn sense(&self) -> SensorBatch;

    /// Simulated or controller time, seconds.
    fn time_s(&self) -> f64;

    /// Arms a fault for the next matching action (simulated cells, for rehearsing deviations);
    /// returns its id. A real controller does not support it.
    fn arm_fault(&mut self, fault: ArmedFault) -> Result<u64, FaultError> {
        let _ = fault;
        Err(FaultError::Unsupported)
    }

    /// Every fault armed so far, in arming order, with its state.
    fn faults(&self) -> Vec<FaultRecord> {
        Vec::new()
    }

    /// The contact `action` would make if it ran now, foreseen on the model before it runs
    /// (nothing moves): for an unguarded fine motion, its straight line through the exact
    /// collision check against the modelled cell. `None`: no contact foreseen, or the action
    /// level cannot tell (the default; a controller without a model).
    fn foresee(&self, action: &Action) -> Option<Failure> {
        let _ = action;
        None
    }
}

// ---------------------------------------------------------------------------------------------
// The radar's reports, part of a gross motion's sensor batch.

/// An axis-aligned box in the world frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RadarBox {
    /// Lower corner, metres.
    pub min_m: Point3,
    /// Upper corner, metres.
    pub max_m: Point3,
}

impl RadarBox {
    /// Centre, metres.
    pub fn centre(&self) -> Point3 {
        Point3::from((self.min_m.coords + self.max_m.coords) * 0.5)
    }

    /// Half extents, metres.
    pub fn half_extents_m(&self) -> Vec3 {
        (self.max_m - self.min_m) * 0.5
    }

    /// Grown by `by_m` on every side.
    pub fn grown(&self, by_m: f64) -> RadarBox {
        let d = Vec3::repeat(by_m);
        RadarBox {
            min_m: self.min_m - d,
            max_m: self.max_m + d,
        }
    }

    /// Whether `other` lies inside.
    pub fn contains(&self, other: &RadarBox) -> bool {
        (0..3).all(|k| self.min_m[k] <= other.min_m[k] && other.max_m[k] <= self.max_m[k])
    }

    /// Whether the boxes overlap (touching counts).
    pub fn intersects(&self, other: &RadarBox) -> bool {
        (0..3).all(|k| self.min_m[k] <= other.max_m[k] && other.min_m[k] <= self.max_m[k])
    }

    /// The smallest box holding both.
    pub fn union(&self, other: &RadarBox) -> RadarBox {
        RadarBox {
            min_m: self.min_m.inf(&other.min_m),
            max_m: self.max_m.sup(&other.max_m),
        }
    }
}

/// One change the radar reports.
#[derive(Clone, Debug, PartialEq)]
pub enum RadarEvent {
    /// A new obstacle in the surveyed region.
    Appeared {
        /// The track's name.
        track: String,
        /// The reported (inflated) box.
        reported: RadarBox,
    },
    /// A tracked obstacle left its last reported box (or moves): here is the new one.
    Moved {
        /// The track's name.
        track: String,
        /// The reported (inflated) box.
        reported: RadarBox,
    },
    /// A tracked obstacle is gone from the region.
    Vanished {
        /// The track's name.
        track: String,
    },
}

/// The result of one scan: the changes since the previous scan (often none).
#[derive(Clone, Debug, PartialEq)]
pub struct RadarReport {
    /// Simulated time of the scan, seconds.
    pub time_s: f64,
    /// The changes, sorted by track name.
    pub events: Vec<RadarEvent>,
}
