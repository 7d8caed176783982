//! The simulated action level: a cell with sensors and fault injection behind the interface of
//! `wismo-action` (whose types it re-exports).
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
//!   line. [`SimulatedCell`] implements it; a real controller could too.
//! - **Simulation** ([`SimulatedCell`]): contact forces are penetration × stiffness against the
//!   exact geometry of the *actual* bodies; gripping attaches the object to the gripper (the
//!   planner switches to the c-space of the world's load envelope), releasing settles it on the
//!   surface below; weight against friction decides slip. [`Fault`]s make the actual cell differ
//!   from the model: missing or displaced objects, slippery objects, unmodelled obstacles.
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

mod radar;
mod sim;
mod table;

pub use radar::Radar;
pub use sim::{
    CellConfig, CellError, CellScenes, Fault, MotionProgress, MotionSample, ObstacleChange,
    PlannedMotion, SimulatedCell, changed_objects, remap_edited, same_robot, target,
};
pub use table::{SharedTable, TableBox, TableError};
pub use wismo_action::{
    Action, ActionLevel, ActionState, ArmedFault, Component, Failure, FailureCause, FaultError,
    FaultKind, FaultRecord, FaultState, ForceGuard, Jog, Located, PlannedEnd, PlannedPath, Replan,
    SensorBatch, SensorFunction, Target,
};
pub use wismo_action::{RadarBox, RadarEvent, RadarReport};
