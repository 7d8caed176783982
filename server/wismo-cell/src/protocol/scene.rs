//! The cell as a simulating driver builds it ([`CellScene`]): the robot's URDF and joints, and
//! every body of the world resolved to the world frame — fixed ones, and movable ones with
//! their mass and friction coefficient. A physics simulator speaking the driver protocol reads
//! this (as JSON) instead of parsing world files itself; what it then simulates is its own.

use serde::{Deserialize, Serialize};
use wismo_robot::{Geometry, Value, World};

/// A body's shape, in its object frame: the frame's origin is the centre of the bottom face,
/// z up (a box's and an upright cylinder's).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum SceneShape {
    /// A box of edge lengths `size_m` (x, y, z).
    Box {
        /// Metres.
        size_m: [f64; 3],
    },
    /// An upright cylinder.
    Cylinder {
        /// Metres.
        radius_m: f64,
        /// Metres.
        height_m: f64,
    },
}

/// One body of the cell.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneBody {
    /// The world's name for it.
    pub name: String,
    /// Movable bodies are free bodies; the others are fixed to the world.
    pub movable: bool,
    /// Mass, kilograms (the world's `mass_kg`).
    pub mass_kg: f64,
    /// Coulomb friction coefficient against the jaws and other bodies: the object's
    /// `friction` attribute if the world gives one, else the cell's configuration.
    pub friction: f64,
    /// Its shape (for a CAD part, the box about its z axis that contains the mesh:
    /// `bounding` says so).
    pub shape: SceneShape,
    /// The shape stands for a mesh it bounds.
    pub bounding: bool,
    /// Where its object frame is in the world, metres.
    pub position_m: [f64; 3],
    /// Its orientation in the world, a unit quaternion (w, x, y, z).
    pub quaternion_wxyz: [f64; 4],
}

/// The robot: its URDF (arm joints, jaws, collision geometry), the joints the driver is to
/// drive, its tool link and its home.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneRobot {
    /// The URDF file, an absolute path.
    pub urdf: String,
    /// The six arm joints, J1 first.
    pub joint_names: Vec<String>,
    /// The link whose origin is the tool point (the wrench's torques are about it).
    pub tool_link: String,
    /// Where the arm stands at the start, radians.
    pub home_joints_rad: Vec<f64>,
    /// The jaws' full opening, metres.
    pub max_width_m: f64,
}

/// A hole cut into the top of a body (a world feature with `diameter_m` and `depth_m`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneHole {
    /// The world's name for it.
    pub name: String,
    /// The body it is cut into.
    pub parent: String,
    /// The centre of its opening, on the parent's top face, world frame, metres.
    pub position_m: [f64; 3],
    /// Metres.
    pub diameter_m: f64,
    /// Metres.
    pub depth_m: f64,
}

/// A box that is not in the world's model: it appears on the table at `appear_s` of the cell's
/// clock (a drop), then moves at `velocity_m_s` for `moves_for_s` and stays. A simulating
/// driver makes it a real body (the arm collides with it) and reports it in its perception.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneObstacle {
    /// Its name, the id of its perceived box.
    pub name: String,
    /// Edge lengths, metres.
    pub size_m: [f64; 3],
    /// When it appears, the cell's clock, seconds.
    pub appear_s: f64,
    /// Its centre when it appears, world frame, metres.
    pub centre_m: [f64; 3],
    /// Its velocity from then on, m/s.
    pub velocity_m_s: [f64; 3],
    /// How long it moves, seconds (0: it stays where it appeared).
    pub moves_for_s: f64,
}

/// Everything a simulating driver needs to build the cell of a world.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CellScene {
    /// The world's name.
    pub world: String,
    /// The robot.
    pub robot: SceneRobot,
    /// Every body with a shape, in the world's order (features such as holes have none).
    pub bodies: Vec<SceneBody>,
    /// The holes cut into the bodies.
    pub holes: Vec<SceneHole>,
    /// Boxes the model lacks, scheduled on the cell's clock (tests of moving obstacles).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub obstacles: Vec<SceneObstacle>,
    /// The driver scans the table every so many seconds of its clock and reports what it
    /// sees (`wismo_detected_boxes`); absent: it has no perception.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub perception_period_s: Option<f64>,
}

/// The cell of `world`, with `friction` for the bodies that do not set their own.
pub fn cell_scene(world: &World, friction: f64) -> CellScene {
    let robot = world.robot();
    let bodies = world
        .objects()
        .iter()
        .filter_map(|o| {
            let g = o.geometry?;
            let own = match world.attributes_of(&o.name).get("friction") {
                Some(Value::Number(mu)) if mu.is_finite() && *mu >= 0.0 => Some(*mu),
                _ => None,
            };
            let q = o.world_from_object.rotation;
            let p = o.world_from_object.translation.vector;
            Some(SceneBody {
                name: o.name.clone(),
                movable: !o.fixed,
                mass_kg: o.mass_kg,
                friction: own.unwrap_or(friction),
                shape: match g {
                    Geometry::Box { size_m } => SceneShape::Box {
                        size_m: [size_m.x, size_m.y, size_m.z],
                    },
                    Geometry::Cylinder { radius_m, height_m } => {
                        SceneShape::Cylinder { radius_m, height_m }
                    }
                },
                bounding: o.mesh.is_some(),
                position_m: [p.x, p.y, p.z],
                quaternion_wxyz: [q.w, q.i, q.j, q.k],
            })
        })
        .collect();
    let number = |name: &str, key: &str| match world.attributes_of(name).get(key) {
        Some(Value::Number(n)) if n.is_finite() && *n > 0.0 => Some(*n),
        _ => None,
    };
    let holes = world
        .objects()
        .iter()
        .filter(|o| o.geometry.is_none())
        .filter_map(|o| {
            let p = o.world_from_object.translation.vector;
            Some(SceneHole {
                name: o.name.clone(),
                parent: o.part_of.clone()?,
                position_m: [p.x, p.y, p.z],
                diameter_m: number(&o.name, "diameter_m")?,
                depth_m: number(&o.name, "depth_m")?,
            })
        })
        .collect();
    let urdf = robot.source();
    let urdf = std::fs::canonicalize(urdf).unwrap_or_else(|_| urdf.to_path_buf());
    CellScene {
        world: world.name().to_owned(),
        robot: SceneRobot {
            urdf: urdf.display().to_string(),
            joint_names: robot.joints().iter().map(|j| j.name.clone()).collect(),
            tool_link: robot
                .links()
                .get(robot.tool_link())
                .map(|l| l.name.clone())
                .unwrap_or_default(),
            home_joints_rad: world.home_joints().to_vec(),
            max_width_m: robot.gripper().max_width_m,
        },
        bodies,
        holes,
        obstacles: Vec::new(),
        perception_period_s: None,
    }
}
