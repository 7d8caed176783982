//! The cell a session runs on ([`SessionCell`]): the in-process simulator, or a robot controller
//! behind the driver protocol (`--controller ws://…`). Both are the one action level of
//! `wismo-cell` over a controller; the server composes whichever it was told to use.

use wismo_cell::protocol::{ClientOptions, DriverClient};
use wismo_cell::{
    Action, ActionLevel, ArmedFault, CellConfig, CellError, CellScenes, ControlledCell, Failure,
    FaultError, FaultRecord, MotionSample, PlannedMotion, SensorBatch, SharedTable, SimulatedCell,
};
use wismo_cspace::Scene;
use wismo_robot::{Iso3, Joints, Robot, World};

/// A session's cell: simulated in process, or driven over the driver protocol.
pub enum SessionCell {
    /// The kinematic simulator, with its cell sensors and faults (boxed, as the other: a
    /// cell is large and moves between threads whole).
    Simulated(Box<SimulatedCell>),
    /// An external controller (a real arm, the MuJoCo cell, …) behind the driver protocol.
    Driven(Box<ControlledCell<DriverClient>>),
}

impl From<SimulatedCell> for SessionCell {
    fn from(cell: SimulatedCell) -> SessionCell {
        SessionCell::Simulated(Box::new(cell))
    }
}

impl SessionCell {
    /// The action level of `world` over the driver at `url` (`ws://HOST:PORT/…`), planning in
    /// `scenes`, the driver's scans of the table tracked as the world's radar. Refused with the
    /// reason if the driver does not answer the handshake or does not drive the robot's joints.
    pub fn driven(
        url: &str,
        world: &World,
        cfg: CellConfig,
        scenes: CellScenes,
    ) -> Result<SessionCell, CellError> {
        let mut client = DriverClient::connect(url, ClientOptions::default())
            .map_err(|e| CellError::Controller(format!("{url}: {e}")))?;
        // The driver's perception of the table (`wismo_detected_boxes`) is tracked as the
        // world's radar; a world without one ignores it.
        if let Some(spec) = world.radar() {
            client.set_radar(spec.clone());
        }
        Ok(SessionCell::Driven(Box::new(ControlledCell::over(
            client, world, cfg, scenes,
        )?)))
    }

    /// Current joints.
    pub fn joints(&self) -> Joints {
        match self {
            SessionCell::Simulated(c) => c.joints(),
            SessionCell::Driven(c) => c.joints(),
        }
    }

    /// Current jaw opening, metres.
    pub fn gripper_width_m(&self) -> f64 {
        match self {
            SessionCell::Simulated(c) => c.gripper_width_m(),
            SessionCell::Driven(c) => c.gripper_width_m(),
        }
    }

    /// The robot.
    pub fn robot(&self) -> &Robot {
        match self {
            SessionCell::Simulated(c) => c.robot(),
            SessionCell::Driven(c) => c.robot(),
        }
    }

    /// The planner's scene for the current load.
    pub fn scene(&self) -> &Scene {
        match self {
            SessionCell::Simulated(c) => c.scene(),
            SessionCell::Driven(c) => c.scene(),
        }
    }

    /// Every control step of every motion goes to `tap`.
    pub fn set_tap(&mut self, tap: impl FnMut(&MotionSample) + Send + 'static) {
        match self {
            SessionCell::Simulated(c) => c.set_tap(tap),
            SessionCell::Driven(c) => c.set_tap(tap),
        }
    }

    /// Every gross motion's plan and online replan goes to `tap`.
    pub fn set_plan_tap(&mut self, tap: impl FnMut(&PlannedMotion<'_>) + Send + 'static) {
        match self {
            SessionCell::Simulated(c) => c.set_plan_tap(tap),
            SessionCell::Driven(c) => c.set_plan_tap(tap),
        }
    }

    /// The movable objects and where they are: the simulator's actual bodies, or (for a
    /// driven cell, which does not report its bodies) where the model has them.
    pub fn movable_poses(&self, world: &World) -> Vec<(String, Iso3)> {
        match self {
            SessionCell::Simulated(c) => c
                .bodies()
                .filter(|(name, _, _)| world.object(name).is_some_and(|o| !o.fixed))
                .map(|(name, _, pose)| (name.to_owned(), pose))
                .collect(),
            SessionCell::Driven(c) => c
                .model_objects()
                .into_iter()
                .map(|(name, pose)| (name.to_owned(), pose))
                .collect(),
        }
    }

    /// Puts the arm at `q` without a motion: the simulator only (a driven arm moves by its
    /// motions alone).
    pub fn place_arm(&mut self, q: Joints) -> Result<(), CellError> {
        match self {
            SessionCell::Simulated(c) => c.place_arm(q),
            SessionCell::Driven(_) => Err(CellError::Controller(
                "a driven arm moves only by its motions; it cannot be placed".into(),
            )),
        }
    }

    /// Attaches the world's shared table: the boxes users drop into the simulated cell (a
    /// driven cell's table is its own).
    pub fn attach_table(&mut self, table: SharedTable) {
        if let SessionCell::Simulated(c) = self {
            c.attach_table(table);
        }
    }
}

impl ActionLevel for SessionCell {
    fn execute(&mut self, action: &Action) -> SensorBatch {
        match self {
            SessionCell::Simulated(c) => c.execute(action),
            SessionCell::Driven(c) => c.execute(action),
        }
    }

    fn sense(&self) -> SensorBatch {
        match self {
            SessionCell::Simulated(c) => c.sense(),
            SessionCell::Driven(c) => c.sense(),
        }
    }

    fn time_s(&self) -> f64 {
        match self {
            SessionCell::Simulated(c) => c.time_s(),
            SessionCell::Driven(c) => c.time_s(),
        }
    }

    fn arm_fault(&mut self, fault: ArmedFault) -> Result<u64, FaultError> {
        match self {
            SessionCell::Simulated(c) => c.arm_fault(fault),
            SessionCell::Driven(c) => c.arm_fault(fault),
        }
    }

    fn faults(&self) -> Vec<FaultRecord> {
        match self {
            SessionCell::Simulated(c) => c.faults(),
            SessionCell::Driven(c) => c.faults(),
        }
    }

    fn foresee(&self, action: &Action) -> Option<Failure> {
        match self {
            SessionCell::Simulated(c) => c.foresee(action),
            SessionCell::Driven(c) => c.foresee(action),
        }
    }
}
