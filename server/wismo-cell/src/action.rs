//! The action-level interface: elementary actions, the sensor batch, and the trait a robot
//! controller implements.

use wismo_robot::{Iso3, Joints, KinematicState, Vec3};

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
        }
    }

    /// Which component carries the action out (the paper's question a).
    pub fn component(&self) -> Component {
        match self {
            Action::GrossMotion { .. } => Component::PathPlanner,
            Action::FineMotion { .. } => Component::Arm,
            Action::OpenGripper
            | Action::CloseGripper
            | Action::Grip { .. }
            | Action::Screw { .. } => Component::Gripper,
            Action::Sense(_) => Component::Sensors,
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
    pub radar: Vec<crate::RadarReport>,
    /// For gross motions, every online replan: a new path spliced in, or a safe stop.
    pub replans: Vec<Replan>,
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
}
