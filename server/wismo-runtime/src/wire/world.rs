//! The world, the robot, the viewer and the boxes on the table on the wire.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};
use wismo_robot::math::{f64x3, quat_xyzw};
use wismo_robot::{
    ArmGeometry, Geometry, Iso3, Joints, KinematicState, PositionKind, Robot, Value, World,
    kinematic_state,
};

/// `{"error": "..."}`, the body of every failed request.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct ErrorDto {
    /// What went wrong, one line.
    pub error: String,
}

/// A pose in the world frame.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct PoseDto {
    /// Position, metres.
    pub position_m: [f64; 3],
    /// Orientation, unit quaternion `[x, y, z, w]`.
    pub orientation_xyzw: [f64; 4],
    /// The same orientation as roll, pitch, yaw about the fixed x, y, z axes, degrees (for
    /// people; rounded to 1e-6°).
    pub rpy_deg: [f64; 3],
}

impl PoseDto {
    /// The wire form of `world_from_x`.
    pub fn from_iso(pose: &Iso3) -> PoseDto {
        let (r, p, y) = pose.rotation.euler_angles();
        let deg = |a: f64| {
            let d = (a.to_degrees() * 1e6).round() / 1e6;
            // No negative zero, and -180 reads as 180.
            if d == 0.0 {
                0.0
            } else if d == -180.0 {
                180.0
            } else {
                d
            }
        };
        PoseDto {
            position_m: f64x3(&pose.translation.vector),
            orientation_xyzw: quat_xyzw(&pose.rotation),
            rpy_deg: [deg(r), deg(p), deg(y)],
        }
    }
}

/// One arm axis and its limits.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct JointDto {
    /// URDF joint name.
    pub name: String,
    /// Lower position limit, radians.
    pub lower_rad: f64,
    /// Upper position limit, radians.
    pub upper_rad: f64,
    /// Speed limit, rad/s.
    pub max_velocity_rad_s: f64,
    /// Acceleration limit, rad/s².
    pub max_acceleration_rad_s2: f64,
}

/// The robot model as `GET /api/world` reports it.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct RobotDto {
    /// Robot name from the URDF.
    pub name: String,
    /// The six arm axes.
    pub joints: Vec<JointDto>,
    /// Link names, root first.
    pub links: Vec<String>,
    /// The home configuration, radians.
    pub home_rad: Vec<f64>,
    /// Fully open gripper, metres.
    pub gripper_max_width_m: f64,
    /// The arm's kinematic parameters as derived from the URDF's joint origins and axes (what
    /// the closed-form IK and the c-space use), or why the arm does not fit that model.
    pub kinematics: KinematicsDto,
    /// The kinematic branches the world's c-space serves (`robot.branches`; the default only
    /// if absent), the preferred first, each with the reason if its arm model is refused.
    pub branches: Vec<BranchDto>,
    /// The branch the arm is on now (`shoulder-elbow-wrist`, e.g. `front-up-noflip`); at load:
    /// the home configuration's.
    pub branch_in_use: String,
}

/// The arm's derived kinematic parameters (see `wismo_robot::ArmGeometry`), metres.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct KinematicsDto {
    /// Whether the closed-form IK applies (a 6R arm with a spherical wrist, J1 vertical, …).
    pub closed_form: bool,
    /// Why it does not, if it does not (the numeric IK is used then).
    pub refusal: Option<String>,
    /// Height of J2's axis above the base frame.
    pub shoulder_height_m: Option<f64>,
    /// In-plane shoulder offset: J2's axis ahead of J1's axis.
    pub shoulder_offset_m: Option<f64>,
    /// Lateral offset: the arm's plane beside J1's axis (signed).
    pub lateral_offset_m: Option<f64>,
    /// J2 axis → J3 axis.
    pub upper_arm_m: Option<f64>,
    /// Elbow offset: the wrist centre's distance from J3 across J4's axis.
    pub elbow_offset_m: Option<f64>,
    /// J3 → wrist centre along J4's axis.
    pub forearm_along_j4_m: Option<f64>,
    /// J3 axis → wrist centre in the arm's plane (the planar chain's forearm).
    pub forearm_m: Option<f64>,
    /// Wrist centre → tool point.
    pub wrist_to_tool_m: Option<f64>,
}

impl KinematicsDto {
    /// The wire form of a robot's derived geometry (or its refusal).
    pub fn from_robot(robot: &Robot) -> KinematicsDto {
        let g: Option<&ArmGeometry> = robot.arm_geometry();
        let f = |pick: fn(&ArmGeometry) -> f64| g.map(pick);
        KinematicsDto {
            closed_form: g.is_some(),
            refusal: robot.closed_form_refusal().map(str::to_owned),
            shoulder_height_m: f(|g| g.shoulder_height_m),
            shoulder_offset_m: f(|g| g.shoulder_offset_m),
            lateral_offset_m: f(|g| g.lateral_offset_m),
            upper_arm_m: f(|g| g.upper_arm_m),
            elbow_offset_m: f(|g| g.elbow_offset_m),
            forearm_along_j4_m: f(|g| g.forearm_along_j4_m),
            forearm_m: f(|g| g.forearm_m),
            wrist_to_tool_m: f(|g| g.wrist_to_tool_m),
        }
    }
}

/// A kinematic branch the world's c-space serves.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct BranchDto {
    /// `shoulder-elbow-wrist`, e.g. `front-up-noflip`.
    pub name: String,
    /// Why the c-space cannot serve it (e.g. a joint limit no hand-down position keeps), if it
    /// cannot; such a branch is not planned on.
    pub refused: Option<String>,
}

impl RobotDto {
    /// The wire form of a world's robot model: its kinematics and the branches the world
    /// serves.
    pub fn from_world(world: &World) -> RobotDto {
        let robot = world.robot();
        let mut dto = Self::from_robot(robot);
        dto.branches = world
            .branches()
            .iter()
            .map(|b| BranchDto {
                name: b.name(),
                refused: wismo_cspace::ArmModel::from_robot_branch(robot, None, *b)
                    .err()
                    .map(|e| e.to_string()),
            })
            .collect();
        dto
    }

    /// The wire form of a robot model (serving its default branch only).
    pub fn from_robot(robot: &Robot) -> RobotDto {
        RobotDto {
            name: robot.name().to_owned(),
            joints: robot
                .joints()
                .iter()
                .map(|j| JointDto {
                    name: j.name.clone(),
                    lower_rad: j.lower_rad,
                    upper_rad: j.upper_rad,
                    max_velocity_rad_s: j.max_velocity_rad_s,
                    max_acceleration_rad_s2: j.max_acceleration_rad_s2,
                })
                .collect(),
            links: robot.links().iter().map(|l| l.name.clone()).collect(),
            home_rad: robot.home().to_vec(),
            gripper_max_width_m: robot.gripper().max_width_m,
            kinematics: KinematicsDto::from_robot(robot),
            branches: vec![BranchDto {
                name: KinematicState::default().name(),
                refused: None,
            }],
            branch_in_use: kinematic_state(robot, &robot.home()).name(),
        }
    }
}

/// One joint's current value.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct JointStateDto {
    /// URDF joint name.
    pub name: String,
    /// Position, radians.
    pub position_rad: f64,
}

/// `GET /api/robot/state`: where the arm is.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct RobotStateDto {
    /// The six arm axes.
    pub joints: Vec<JointStateDto>,
    /// `world_from_tool`: the tool point between the jaws.
    pub tcp: PoseDto,
    /// The wrist centre (intersection of the J4–J6 axes; the paper's TCP), metres.
    pub wrist_centre_m: [f64; 3],
    /// Gripper opening, metres.
    pub gripper_width_m: f64,
    /// The kinematic branch of the configuration (`shoulder-elbow-wrist`).
    pub branch: String,
}

impl RobotStateDto {
    /// The wire form of the arm at `q` with the gripper `gripper_width_m` open.
    pub fn from_state(robot: &Robot, q: &Joints, gripper_width_m: f64) -> RobotStateDto {
        let wrist = robot.wrist_centre(q);
        RobotStateDto {
            joints: robot
                .joints()
                .iter()
                .zip(q)
                .map(|(j, q)| JointStateDto {
                    name: j.name.clone(),
                    position_rad: *q,
                })
                .collect(),
            tcp: PoseDto::from_iso(&robot.tool_pose(q)),
            wrist_centre_m: [wrist.x, wrist.y, wrist.z],
            gripper_width_m,
            branch: kinematic_state(robot, q).name(),
        }
    }
}

/// `GET /api/viz`: how the page embeds the viewer.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct VizDto {
    /// The session id (also the recording's file stem).
    pub session: String,
    /// The embedded viewer page showing the live stream, relative to the server root;
    /// `null` when the server runs without a live stream.
    pub viewer_url: Option<String>,
    /// The live stream's gRPC URL (`rerun+http://HOST:PORT/proxy`).
    pub grpc_url: Option<String>,
    /// The `.rrd` file of this session, if recording.
    pub recording: Option<String>,
    /// The Rerun SDK (and viewer) version.
    pub rerun_version: String,
    /// The recording that shows the world asked for (`?world=`) now: the server's own (its id
    /// is `session`) for the server's world, another world's editing cell's once the cell
    /// editor has one, else `null`.
    pub recording_id: Option<String>,
}

/// `GET /api/world`: the robot and the work cell, with inheritance already applied.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct WorldDto {
    /// World name (`space-lab`).
    pub name: String,
    /// What the cell is.
    pub description: String,
    /// The world file.
    pub file: String,
    /// The robot model.
    pub robot: RobotDto,
    /// The class hierarchy, each class after its parent.
    pub classes: Vec<ClassDto>,
    /// The modelled objects.
    pub objects: Vec<ObjectDto>,
    /// The initial symbolic state, sorted by subject and attribute.
    pub initial_state: Vec<FactDto>,
    /// Example operation plans shipped with the world.
    pub plans: Vec<PlanDto>,
    /// The radar that surveys part of the cell, if the world has one.
    pub radar: Option<RadarDto>,
    /// The boxes users have put into the cell (not modelled; only the radar sees them).
    pub obstacles: Vec<ObstacleDto>,
}

/// The world's radar: the surveyed region (where boxes may be dropped) and its scan.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct RadarDto {
    /// The object whose top it surveys.
    pub surveys: String,
    /// Lower corner of the surveyed region, world frame, metres.
    pub region_min_m: [f64; 3],
    /// Upper corner, metres.
    pub region_max_m: [f64; 3],
    /// Time between two scans, seconds.
    pub scan_period_s: f64,
    /// Bound of the measurement error of each box face, metres.
    pub noise_m: f64,
}

/// One class of the hierarchy (its own attributes and positions; objects show inherited ones).
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct ClassDto {
    /// Class name.
    pub name: String,
    /// The superclass; `null` for a root.
    pub parent: Option<String>,
    /// Attributes the class sets.
    pub attributes: BTreeMap<String, serde_json::Value>,
    /// Names of the positions the class defines.
    pub positions: Vec<String>,
}

/// An object's shape (the object frame is the centre of the bottom face, z up).
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum GeometryDto {
    /// A box.
    Box {
        /// Edge lengths x, y, z, metres.
        size_m: [f64; 3],
    },
    /// An upright cylinder.
    Cylinder {
        /// Radius, metres.
        radius_m: f64,
        /// Height, metres.
        height_m: f64,
    },
}

/// A typed position of an object, resolved.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct PositionDto {
    /// Position name (`pre`, `grip`, …).
    pub name: String,
    /// Position type: `object`, `world`, `relative` or `tool_correction`.
    pub kind: &'static str,
    /// For `relative`: the reference object.
    pub relative_to: Option<String>,
    /// Offset from the anchor in the anchor's frame, metres.
    pub offset_m: [f64; 3],
    /// Yaw relative to the anchor, radians.
    pub yaw_rad: f64,
    /// The class or object that defines it.
    pub defined_by: String,
    /// Set when the position is inherited: the class it comes from.
    pub inherited_from: Option<String>,
    /// The tool pose it stands for (`world_from_tool`, gripper pointing down); `null` for a
    /// tool correction, which is not a place.
    pub world: Option<PoseDto>,
}

/// One modelled object, with inherited attributes and positions applied.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct ObjectDto {
    /// Instance name.
    pub name: String,
    /// Its class.
    pub class: String,
    /// The class's superclasses, nearest first.
    pub ancestors: Vec<String>,
    /// The object it is part of.
    pub part_of: Option<String>,
    /// Never handled (tables, the freezer body).
    pub fixed: bool,
    /// Mass, kilograms.
    pub mass_kg: f64,
    /// Its shape; `null` for an object without one of its own (e.g. a hole, part of a body).
    pub geometry: Option<GeometryDto>,
    /// `world_from_object`.
    pub pose: PoseDto,
    /// Attributes, inherited ones included (the object's own win).
    pub attributes: BTreeMap<String, serde_json::Value>,
    /// Typed positions, inherited ones included, sorted by name.
    pub positions: Vec<PositionDto>,
}

/// One attribute of the symbolic state: `subject.attribute = value`.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct FactDto {
    /// An object, `robot` or `gripper`.
    pub subject: String,
    /// The attribute.
    pub attribute: String,
    /// Its value (a string for symbols).
    pub value: serde_json::Value,
}

/// An example operation plan.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct PlanDto {
    /// Name.
    pub name: String,
    /// What it is for.
    pub description: String,
    /// The operations as `operator, gripped, target` triples.
    pub operations: Vec<[String; 3]>,
}

fn value_json(value: &Value) -> serde_json::Value {
    match value {
        Value::Symbol(s) => serde_json::Value::String(s.clone()),
        Value::Number(n) => serde_json::json!(n),
        Value::Bool(b) => serde_json::Value::Bool(*b),
    }
}

fn values_json(values: &BTreeMap<String, Value>) -> BTreeMap<String, serde_json::Value> {
    values
        .iter()
        .map(|(k, v)| (k.clone(), value_json(v)))
        .collect()
}

impl WorldDto {
    /// The wire form of a world.
    pub fn from_world(world: &World) -> WorldDto {
        let classes = world
            .classes()
            .iter()
            .map(|c| ClassDto {
                name: c.name.clone(),
                parent: c.parent.clone(),
                attributes: values_json(&c.attributes),
                positions: c.positions.keys().cloned().collect(),
            })
            .collect();
        let objects = world
            .objects()
            .iter()
            .map(|o| object_dto(world, o))
            .collect();
        let initial_state = world
            .initial_state()
            .iter()
            .flat_map(|(subject, attrs)| {
                attrs.iter().map(move |(attribute, value)| FactDto {
                    subject: subject.clone(),
                    attribute: attribute.clone(),
                    value: value_json(value),
                })
            })
            .collect();
        let plans = world
            .plans()
            .iter()
            .map(|p| PlanDto {
                name: p.name.clone(),
                description: p.description.clone(),
                operations: p
                    .operations
                    .iter()
                    .map(|op| [op.operator.clone(), op.gripped.clone(), op.target.clone()])
                    .collect(),
            })
            .collect();
        WorldDto {
            name: world.name().to_owned(),
            description: world.description().to_owned(),
            file: world.file().display().to_string(),
            robot: RobotDto::from_world(world),
            classes,
            objects,
            initial_state,
            plans,
            radar: world.radar().map(|r| RadarDto {
                surveys: r.surveys.clone(),
                region_min_m: r.region_min_m.coords.into(),
                region_max_m: r.region_max_m.coords.into(),
                scan_period_s: r.scan_period_s,
                noise_m: r.noise_m,
            }),
            obstacles: Vec::new(),
        }
    }
}

fn object_dto(world: &World, o: &wismo_robot::Object) -> ObjectDto {
    let positions = world
        .positions_of(&o.name)
        .into_iter()
        .map(|(name, spec)| {
            let (kind, relative_to) = match &spec.kind {
                PositionKind::Object => ("object", None),
                PositionKind::World => ("world", None),
                PositionKind::Relative { object } => ("relative", Some(object.clone())),
                PositionKind::ToolCorrection => ("tool_correction", None),
            };
            let world_pose = match spec.kind {
                PositionKind::ToolCorrection => None,
                _ => world
                    .resolve(&o.name, &name)
                    .ok()
                    .map(|p| PoseDto::from_iso(&p)),
            };
            PositionDto {
                inherited_from: (spec.defined_by != o.name).then(|| spec.defined_by.clone()),
                name,
                kind,
                relative_to,
                offset_m: f64x3(&spec.offset_m),
                yaw_rad: spec.yaw_rad,
                defined_by: spec.defined_by,
                world: world_pose,
            }
        })
        .collect();
    let geometry = o.geometry.map(|g| match g {
        Geometry::Box { size_m } => GeometryDto::Box {
            size_m: f64x3(&size_m),
        },
        Geometry::Cylinder { radius_m, height_m } => GeometryDto::Cylinder { radius_m, height_m },
    });
    ObjectDto {
        name: o.name.clone(),
        class: o.class.clone(),
        ancestors: world
            .ancestors(&o.class)
            .iter()
            .skip(1)
            .map(|s| (*s).to_owned())
            .collect(),
        part_of: o.part_of.clone(),
        fixed: o.fixed,
        mass_kg: o.mass_kg,
        geometry,
        pose: PoseDto::from_iso(&o.world_from_object),
        attributes: values_json(&world.attributes_of(&o.name)),
        positions,
    }
}

/// `POST /api/world/obstacles` body: a box, axis-aligned, centre in the world frame.
#[derive(Clone, Debug, PartialEq, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct DropObstacleRequest {
    /// Name, 1–64 characters of `[A-Za-z0-9_-]`.
    pub name: String,
    /// Edge lengths, metres, each in (0, 2].
    pub size_m: [f64; 3],
    /// Centre, world frame, metres.
    pub position_m: [f64; 3],
}

/// `PUT /api/world/obstacles/{name}` body: the box's new centre.
#[derive(Clone, Debug, PartialEq, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct MoveObstacleRequest {
    /// New centre, world frame, metres.
    pub position_m: [f64; 3],
}

/// A box in the cell as the API reports it.
#[derive(Clone, Debug, PartialEq, Serialize, utoipa::ToSchema)]
pub struct ObstacleDto {
    /// Name.
    pub name: String,
    /// Edge lengths, metres.
    pub size_m: [f64; 3],
    /// Centre, world frame, metres.
    pub position_m: [f64; 3],
    /// Whether the box is (partly) inside the radar's surveyed region, so that the planner
    /// learns of it; a box outside is only found by the force sensor.
    pub surveyed: bool,
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]

    use super::RobotDto;

    fn robot_of(world: &str) -> RobotDto {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../worlds");
        let w = wismo_robot::World::load(&dir.join(world)).expect("shipped world loads");
        RobotDto::from_world(&w)
    }

    /// The derived offsets of the arms with offsets reach the wire as derived (the published
    /// dimensions), with the branches their worlds serve.
    #[test]
    fn the_robot_on_the_wire_lists_its_derived_offsets_and_branches() {
        let close = |a: Option<f64>, b: f64| (a.expect("closed form") - b).abs() < 1e-9;
        let kr6 = robot_of("space-lab-kr6");
        let k = &kr6.kinematics;
        assert!(k.closed_form && k.refusal.is_none());
        assert!(close(k.shoulder_offset_m, 0.025) && close(k.elbow_offset_m, 0.035));
        assert!(close(k.upper_arm_m, 0.455) && close(k.forearm_along_j4_m, 0.420));
        assert!(close(k.lateral_offset_m, 0.0));
        let puma = robot_of("space-lab-puma");
        let k = &puma.kinematics;
        assert!(close(k.lateral_offset_m.map(f64::abs), 0.15005));
        assert!(close(k.elbow_offset_m, 0.0203) && close(k.upper_arm_m, 0.4318));
        for dto in [&kr6, &puma] {
            assert!(!dto.branches.is_empty());
            assert!(dto.branches.iter().all(|b| b.refused.is_none()));
            assert_eq!(dto.branch_in_use, dto.branches[0].name);
        }
    }
}
