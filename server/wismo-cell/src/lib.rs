//! The action level over any robot controller, and the simulated cell: a controller with sensors and fault injection behind the interface of wismo-action.
//!
//! It re-exports `wismo-action`'s types.
//!
//! # Concepts
//!
//! - **Elementary actions** ([`Action`]): gross motions between pre-positions (planned
//!   collision-free through the c-space path planner), fine motions (straight, no avoidance,
//!   optionally stopped by a [`ForceGuard`]), gripper and manipulation commands, sensor functions.
//! - **Sensor batch** ([`SensorBatch`]): gathered after every action — wrist force/torque, joints
//!   and tool pose, gripper width, grip force, object presence and slip — with the
//!   [`ActionState`] (completed, stopped on contact, blocked, failed with a reason).
//! - **[`ActionLevel`]**: the trait between the S&P level and the cell, the paper's client/server
//!   line. [`ControlledCell`] implements it once, over any robot controller
//!   ([`wismo_controller::Controller`]: follow a timed joint trajectory with a force guard,
//!   command the gripper, read joints, wrench, jaws and time) and the cell's
//!   [`Peripherals`] (radar, locate camera, screwdriver motor, faults — each with a default
//!   for a cell without it): gross motions are planned here (MINPOT in the c-space of the
//!   current load, exact check, radar replanning and splicing), fine and guarded motions, grip
//!   and release, locate and the sensor batch too; the controller only follows.
//! - **Simulation** ([`SimController`], and [`SimulatedCell`], the action level over it): a
//!   kinematic arm following the trajectories point by point; contact forces are penetration ×
//!   stiffness against the exact geometry of the *actual* bodies; gripping attaches the object to the gripper (the
//!   planner switches to the c-space of the world's load envelope), releasing settles it on the
//!   surface below; weight against friction decides slip. [`Fault`]s make the actual cell differ
//!   from the model: missing or displaced objects, slippery objects, unmodelled obstacles.
//!
//! - **Driver protocol** ([`protocol`]): the JSON messages an external controller (a ROS 2
//!   node, a vendor bridge, another simulator) speaks over a WebSocket, mirroring ROS 2's
//!   `FollowJointTrajectory`, `JointState`, `WrenchStamped` and `GripperCommand`, with a
//!   version handshake, a heartbeat and the force guard as an extension (`PROTOCOL.md`).
//!   Beside the server's `wire/`, the one place that defines JSON types.
//!
//! - **Shared table** ([`SharedTable`]): the boxes users put into the actual cell while it
//!   runs (from the workbench page or REST); attached cells pick changes up at every control
//!   step, and only the radar reports them to the planner.
//!
//! # Invariants
//!
//! - API boundary: the planning crate uses [`ActionLevel`] and the value types only, from
//!   `wismo-action`; it does not depend on this crate.
//! - The planner's c-space is built from the *modelled* world and changed only by what the cell
//!   does itself (picking, placing); faults reach the S&P level only through the sensors.
//! - The action level reaches the arm only through [`wismo_controller::Controller`] and the
//!   cell only through [`Peripherals`]; it never names the simulator.

mod config;
mod level;
pub mod protocol;
mod radar;
mod scenes;
mod sim;
mod table;
mod target;

pub use config::{CellConfig, CellError};
pub use level::{
    ControlledCell, MotionProgress, MotionSample, Perception, Peripherals, PlannedMotion,
};
pub use radar::Radar;
pub use scenes::{CellScenes, changed_objects, remap_edited, same_robot};
pub use sim::{Fault, ObstacleChange, SimController, SimulatedCell};
pub use table::{SharedTable, TableBox, TableError};
pub use target::target;
pub use wismo_action::{
    Action, ActionLevel, ActionState, ArmedFault, Component, Failure, FailureCause, FaultError,
    FaultKind, FaultRecord, FaultState, ForceGuard, Jog, Located, PlannedEnd, PlannedPath, Replan,
    SensorBatch, SensorFunction, Target,
};
pub use wismo_action::{RadarBox, RadarEvent, RadarReport};
/// The robot controller interface the action level drives (re-exported).
pub use wismo_controller as controller;
