//! What the action level asks of a cell besides its robot controller: the cell's own sensors
//! (the radar surveying the table, the locate camera, what a simulator can tell of contacts
//! and grasps), a powered tool (the screwdriver's motor), and fault injection for tests.
//!
//! A real cell has few of these; every method has a default for a cell without it, so that
//! any [`Controller`](wismo_controller::Controller) with an empty `impl Peripherals` drives
//! the action level: the action level then infers what it can from its own model.

use wismo_action::{
    Action, ActionState, ArmedFault, FaultError, FaultRecord, Located, RadarReport, Target,
};
use wismo_robot::Iso3;

/// What a cell can tell of its bodies at the wrist and between the jaws (a simulator knows; a
/// real cell infers it from its model).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Perception {
    /// The body the wrist's (or the held object's) deepest contact is with.
    pub touching: Option<String>,
    /// The object the jaws hold.
    pub holding: Option<String>,
    /// Whether an object is held or stands between the jaws.
    pub object_present: bool,
}

/// The cell around the robot controller, as the action level sees it.
pub trait Peripherals {
    /// What the cell can tell of its bodies now; `None` if it cannot (then the action level
    /// answers from its model: what it believes it holds, nothing named as touched).
    fn perceive(&self) -> Option<Perception> {
        None
    }

    /// Where the cell sees body `name` now (after a release: where it came to rest); `None`
    /// if it cannot tell (then the action level keeps the pose its model gives).
    fn body_pose(&self, name: &str) -> Option<Iso3> {
        let _ = name;
        None
    }

    /// The locate sensor: the movable object nearest the target's tool point within
    /// `radius_m`, or none found (`Some(None)`); `None` for a cell without one (then the
    /// action level answers from its model).
    fn locate(&self, around: &Target, radius_m: f64) -> Option<Option<Located>> {
        let _ = (around, radius_m);
        None
    }

    /// The radar's report, if it has one and a scan is due at the controller's time.
    fn radar_scan(&mut self) -> Option<RadarReport> {
        None
    }

    /// Drives the screwdriver's motor by `turns` with at most `max_torque_nm`: the outcome and
    /// the torque about the tool axis it ended at; `None` for a cell without one.
    fn screw(&mut self, turns: f64, max_torque_nm: f64) -> Option<(ActionState, f64)> {
        let _ = (turns, max_torque_nm);
        None
    }

    /// An action is about to start: armed faults it matches take effect, and changes due in
    /// the cell are applied.
    fn action_starts(&mut self, action: &Action) {
        let _ = action;
    }

    /// The action has ended.
    fn action_ends(&mut self) {}

    /// Arms a fault for the next action it matches ([`wismo_action::ActionLevel::arm_fault`]).
    fn arm_fault(&mut self, fault: ArmedFault) -> Result<u64, FaultError> {
        let _ = fault;
        Err(FaultError::Unsupported)
    }

    /// The faults armed so far, armed or triggered.
    fn faults(&self) -> Vec<FaultRecord> {
        Vec::new()
    }
}
