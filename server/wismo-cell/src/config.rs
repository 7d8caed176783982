//! The cell's settings and its set-up errors, shared by the action level and the simulated
//! controller.

use wismo_cspace::{CSpaceConfig, SceneError, SpliceOptions};

/// Settings of the cell: the action level's (c-space, fine motions, safety force, splicing)
/// and the simulated controller's (contact stiffness, friction, thread pitch, radar, pacing).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CellConfig {
    /// The c-space the path planner uses.
    pub cspace: CSpaceConfig,
    /// Contact stiffness: wrist force per metre of penetration, N/m.
    pub stiffness_n_per_m: f64,
    /// Friction coefficient between jaws and objects.
    pub friction: f64,
    /// Step of a fine motion, metres.
    pub fine_step_m: f64,
    /// Speed of a fine motion, m/s.
    pub fine_speed_m_s: f64,
    /// A gross or unguarded fine motion stops when the wrist force exceeds this, newtons.
    pub safety_force_n: f64,
    /// Thread pitch of the screws, metres per turn.
    pub screw_pitch_m: f64,
    /// Whether the world's radar (if it has one) runs during gross motions.
    pub radar: bool,
    /// How replanned motions are spliced in.
    pub splice: SpliceOptions,
    /// Simulated seconds per wall-clock second while an action runs (1.0 = real time, so that
    /// people can watch the arm and put boxes in its way); `None` runs as fast as it can.
    pub pace: Option<f64>,
}

impl Default for CellConfig {
    fn default() -> Self {
        CellConfig {
            cspace: CSpaceConfig::default(),
            stiffness_n_per_m: 20_000.0,
            friction: 0.5,
            fine_step_m: 0.002,
            fine_speed_m_s: 0.05,
            safety_force_n: 150.0,
            screw_pitch_m: 0.00125,
            radar: true,
            splice: SpliceOptions::default(),
            pace: None,
        }
    }
}

/// Errors setting up or changing the cell.
#[derive(Debug, thiserror::Error)]
pub enum CellError {
    /// The c-space could not be built or loaded.
    #[error(transparent)]
    Scene(#[from] SceneError),
    /// A fault names an object the cell does not have.
    #[error("no object named `{0}` in the cell")]
    UnknownObject(String),
    /// The home pose is unusable.
    #[error("home pose: {0}")]
    Home(String),
    /// A body of that name is already in the cell.
    #[error("there is already a body named `{0}` in the cell")]
    Duplicate(String),
    /// A box to drop is malformed or would land on the arm.
    #[error("cannot drop `{name}`: {reason}")]
    BadObstacle {
        /// The box's name.
        name: String,
        /// Why.
        reason: String,
    },
    /// The controller does not fit the robot (its joints), or failed answering.
    #[error("controller: {0}")]
    Controller(String),
}
