//! World files: the frame-based object model of a work cell, read from `worlds/<name>/world.json`.
//!
//! Parsing happens once, here: private serde structs mirror the file (`deny_unknown_fields`,
//! units in field names), then [`World::load`] checks every reference and converts them into the
//! domain types. Every problem names the file, the JSON path and the reason.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use parry3d_f64::shape::SharedShape;
use serde::Deserialize;

use crate::math::{Iso3, MAX_LENGTH_M, Point3, Vec3, hand_down, is_length, iso_from_xyz_yaw};
use crate::mesh::{Mesh, MeshError, MeshOptions, SharedMesh};
use crate::{Joints, KinematicState, Robot};

mod checks;
mod containers;

pub use checks::{PENETRATION_TOLERANCE_M, SLOT_TOLERANCE_M};
pub use containers::{Container, Layout};

/// A symbolic attribute value.
#[derive(Clone, Debug, PartialEq)]
pub enum Value {
    /// A symbol such as `closed`, `home` or an object name.
    Symbol(String),
    /// A number.
    Number(f64),
    /// A truth value.
    Bool(bool),
}

impl std::fmt::Display for Value {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Value::Symbol(s) => f.write_str(s),
            Value::Number(n) => write!(f, "{n}"),
            Value::Bool(b) => write!(f, "{b}"),
        }
    }
}

/// The symbolic state: for each subject (an object, `robot`, `gripper`) its attribute values.
pub type SymbolicState = BTreeMap<String, BTreeMap<String, Value>>;

/// The geometry of an object. The object frame is at the centre of the bottom face, z up.
///
/// An object whose file gives a mesh has [`Object::mesh`] too; its `Geometry` is then the
/// upright box about the object's z axis that contains the mesh (from z = 0 to its top), so
/// code that knows only primitives stays conservative.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Geometry {
    /// A box with edge lengths `size_m` (x, y, z).
    Box {
        /// Edge lengths, metres.
        size_m: Vec3,
    },
    /// An upright cylinder.
    Cylinder {
        /// Radius, metres.
        radius_m: f64,
        /// Height, metres.
        height_m: f64,
    },
}

impl Geometry {
    /// The parry shape with its pose in the object frame.
    pub fn to_parry(&self) -> (Iso3, SharedShape) {
        match *self {
            Geometry::Box { size_m } => (
                iso_from_xyz_yaw([0.0, 0.0, size_m.z * 0.5], 0.0),
                SharedShape::cuboid(size_m.x * 0.5, size_m.y * 0.5, size_m.z * 0.5),
            ),
            Geometry::Cylinder { radius_m, height_m } => {
                let shape = crate::Shape::Cylinder {
                    radius_m,
                    half_length_m: height_m * 0.5,
                };
                let (shape_from_parry, parry) = shape.to_parry();
                (
                    iso_from_xyz_yaw([0.0, 0.0, height_m * 0.5], 0.0) * shape_from_parry,
                    parry,
                )
            }
        }
    }

    /// Height of the object, metres.
    pub fn height_m(&self) -> f64 {
        match *self {
            Geometry::Box { size_m } => size_m.z,
            Geometry::Cylinder { height_m, .. } => height_m,
        }
    }
}

/// How a typed position is anchored (WISMO's predefined position types).
#[derive(Clone, Debug, PartialEq)]
pub enum PositionKind {
    /// Relative to the object that owns (or inherits) the position.
    Object,
    /// Absolute, in the world frame.
    World,
    /// Relative to another named object.
    Relative {
        /// The reference object.
        object: String,
    },
    /// A correction of the tool point while the object is held (e.g. a screwdriver's tip).
    ToolCorrection,
}

/// A typed position: an offset and a yaw, anchored as its kind says. Positions describe where
/// the tool point goes with the gripper pointing down; pre-position (`pre`) and grip position
/// (`grip`) are the two every handled object has.
#[derive(Clone, Debug, PartialEq)]
pub struct PositionSpec {
    /// The anchor.
    pub kind: PositionKind,
    /// Offset from the anchor, metres, in the anchor's frame.
    pub offset_m: Vec3,
    /// Yaw about z relative to the anchor, radians.
    pub yaw_rad: f64,
    /// The class or object that defined it (for explanations of inheritance).
    pub defined_by: String,
}

/// A class of the object hierarchy.
#[derive(Clone, Debug, PartialEq)]
pub struct Class {
    /// Name, unique among classes.
    pub name: String,
    /// The superclass, `None` for a root class.
    pub parent: Option<String>,
    /// Attributes the class sets (its own, not inherited).
    pub attributes: BTreeMap<String, Value>,
    /// Positions the class defines (its own, not inherited).
    pub positions: BTreeMap<String, PositionSpec>,
    /// The places of a container, if the class declares them (`slots` or `stack_offset_m`).
    pub layout: Option<Layout>,
}

/// A modelled object (an instance of a class).
#[derive(Clone, Debug, PartialEq)]
pub struct Object {
    /// Name, unique among objects.
    pub name: String,
    /// Its class.
    pub class: String,
    /// Its shape; `None` for features such as holes and threads, which are places, not bodies.
    /// For a mesh object, the box about its z axis that contains the mesh.
    pub geometry: Option<Geometry>,
    /// The CAD mesh, for an object whose geometry is a mesh (in the object frame, metres).
    pub mesh: Option<SharedMesh>,
    /// Where it stands, resolved to the world frame.
    pub world_from_object: Iso3,
    /// The object it is a part of (its placement is relative to that object in the file).
    pub part_of: Option<String>,
    /// Mass, kilograms.
    pub mass_kg: f64,
    /// Fixed objects are never handled (tables, the freezer body); others may be.
    pub fixed: bool,
    /// Attributes the object sets itself (overriding its classes').
    pub attributes: BTreeMap<String, Value>,
    /// Positions the object defines itself (overriding its classes').
    pub positions: BTreeMap<String, PositionSpec>,
    /// The places of a container, if the object declares them itself (overriding its classes').
    pub layout: Option<Layout>,
}

impl Object {
    /// The parry shape that stands for the object's solid, with its pose in the object frame:
    /// the mesh's exact shape ([`Mesh::exact_shape`]) for a mesh object, else the geometry's.
    pub fn collision_shape(&self) -> Option<(Iso3, SharedShape)> {
        match (&self.mesh, &self.geometry) {
            (Some(m), _) => Some((Iso3::identity(), m.exact_shape().clone())),
            (None, Some(g)) => Some(g.to_parry()),
            (None, None) => None,
        }
    }
}

/// One operation: the task-level triple.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Operation {
    /// What is to be done (`put`, `mate`, …).
    pub operator: String,
    /// The gripped object (or tool).
    pub gripped: String,
    /// The focus of attention.
    pub target: String,
}

/// An operation plan shipped with the world.
#[derive(Clone, Debug, PartialEq)]
pub struct Plan {
    /// Name.
    pub name: String,
    /// What it is for.
    pub description: String,
    /// The operations, in order.
    pub operations: Vec<Operation>,
}

/// The radar sensor of a work cell (the paper's infrared radar over a table): which region it
/// surveys, how often, and how precisely. Fixed objects are modelled in advance; the radar only
/// reports what changes inside the region.
#[derive(Clone, Debug, PartialEq)]
pub struct RadarSpec {
    /// The object whose top the radar surveys (e.g. `table`).
    pub surveys: String,
    /// Lower corner of the surveyed region (axis-aligned, world frame), metres: the surveyed
    /// object's footprint from its top surface upwards.
    pub region_min_m: Point3,
    /// Upper corner of the surveyed region, metres.
    pub region_max_m: Point3,
    /// Time between two scans, seconds.
    pub scan_period_s: f64,
    /// Bound of the measurement error of each box face, metres (the noise is uniform within it).
    pub noise_m: f64,
    /// Seed of the simulated noise (the same seed gives the same reports).
    pub seed: u64,
}

/// One thing wrong with a world file.
#[derive(Clone, Debug, PartialEq)]
pub struct Problem {
    /// Where, as a JSON path such as `objects[3].geometry`.
    pub json_path: String,
    /// What is wrong.
    pub reason: String,
}

/// A world file that cannot be used, with every problem found.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{}", self.render())]
pub struct WorldError {
    /// The file.
    pub file: PathBuf,
    /// The problems, at least one.
    pub problems: Vec<Problem>,
}

impl WorldError {
    fn one(file: &Path, json_path: impl Into<String>, reason: impl Into<String>) -> WorldError {
        WorldError {
            file: file.to_path_buf(),
            problems: vec![Problem {
                json_path: json_path.into(),
                reason: reason.into(),
            }],
        }
    }

    fn render(&self) -> String {
        let mut out = String::new();
        for (i, p) in self.problems.iter().enumerate() {
            if i > 0 {
                out.push('\n');
            }
            if p.json_path.is_empty() {
                out.push_str(&format!("{}: {}", self.file.display(), p.reason));
            } else {
                out.push_str(&format!(
                    "{}: at `{}`: {}",
                    self.file.display(),
                    p.json_path,
                    p.reason
                ));
            }
        }
        out
    }
}

/// A robot and its work cell.
#[derive(Clone, Debug)]
pub struct World {
    name: String,
    description: String,
    dir: PathBuf,
    file: PathBuf,
    robot: Robot,
    classes: Vec<Class>,
    objects: Vec<Object>,
    initial_state: SymbolicState,
    plans: Vec<Plan>,
    radar: Option<RadarSpec>,
    branches: Vec<KinematicState>,
    warnings: Vec<Problem>,
}

// ---------------------------------------------------------------------------------------------
// The file format.

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct WorldFile {
    name: String,
    #[serde(default)]
    description: String,
    robot: RobotFile,
    classes: Vec<ClassFile>,
    objects: Vec<ObjectFile>,
    #[serde(default)]
    initial_state: BTreeMap<String, BTreeMap<String, ValueFile>>,
    #[serde(default)]
    plans: Vec<PlanFile>,
    #[serde(default)]
    radar: Option<RadarFile>,
}

/// The optional radar section: `{"surveys": "table", "survey_height_m": 0.6, "scan_period_s":
/// 0.04, "noise_m": 0.005, "seed": 1}`.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RadarFile {
    surveys: String,
    survey_height_m: f64,
    scan_period_s: f64,
    noise_m: f64,
    #[serde(default)]
    seed: u64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RobotFile {
    urdf: String,
    home_joints_rad: [f64; 6],
    /// Kinematic branches the c-space serves (`"front-up-noflip"`, …, or `"all"`); absent:
    /// the default branch only.
    #[serde(default)]
    branches: Option<Vec<String>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ClassFile {
    name: String,
    #[serde(default)]
    parent: Option<String>,
    #[serde(default)]
    attributes: BTreeMap<String, ValueFile>,
    #[serde(default)]
    positions: BTreeMap<String, PositionFile>,
    #[serde(default)]
    slots: Option<Vec<PositionFile>>,
    #[serde(default)]
    stack_offset_m: Option<[f64; 3]>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ObjectFile {
    name: String,
    class: String,
    #[serde(default)]
    geometry: Option<GeometryFile>,
    placement: PlacementFile,
    #[serde(default)]
    mass_kg: Option<f64>,
    #[serde(default)]
    fixed: bool,
    #[serde(default)]
    attributes: BTreeMap<String, ValueFile>,
    #[serde(default)]
    positions: BTreeMap<String, PositionFile>,
    #[serde(default)]
    slots: Option<Vec<PositionFile>>,
    #[serde(default)]
    stack_offset_m: Option<[f64; 3]>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields, rename_all = "snake_case")]
enum GeometryFile {
    Box {
        size_m: [f64; 3],
    },
    Cylinder {
        radius_m: f64,
        height_m: f64,
    },
    /// `{"mesh": {"file": "parts/bracket.stl", "scale": 0.001, "offset_m": [0, 0, 0]}}`: an STL
    /// or OBJ file relative to the world file, its coordinates times `scale` plus `offset_m`
    /// in the object frame.
    Mesh(MeshFile),
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct MeshFile {
    file: String,
    #[serde(default = "unit_scale")]
    scale: f64,
    #[serde(default)]
    offset_m: [f64; 3],
}

fn unit_scale() -> f64 {
    1.0
}

/// Where an object stands: in the world, or as a part of another object.
#[derive(Deserialize)]
#[serde(deny_unknown_fields, tag = "type", rename_all = "snake_case")]
enum PlacementFile {
    World {
        position_m: [f64; 3],
        #[serde(default)]
        yaw_deg: f64,
    },
    PartOf {
        parent: String,
        offset_m: [f64; 3],
        #[serde(default)]
        yaw_deg: f64,
    },
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields, tag = "type", rename_all = "snake_case")]
enum PositionFile {
    Object {
        offset_m: [f64; 3],
        #[serde(default)]
        yaw_deg: f64,
    },
    World {
        position_m: [f64; 3],
        #[serde(default)]
        yaw_deg: f64,
    },
    Relative {
        object: String,
        offset_m: [f64; 3],
        #[serde(default)]
        yaw_deg: f64,
    },
    ToolCorrection {
        offset_m: [f64; 3],
        #[serde(default)]
        yaw_deg: f64,
    },
}

#[derive(Deserialize)]
#[serde(untagged)]
enum ValueFile {
    Bool(bool),
    Number(f64),
    Symbol(String),
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PlanFile {
    name: String,
    #[serde(default)]
    description: String,
    operations: Vec<OperationFile>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct OperationFile {
    operator: String,
    gripped: String,
    target: String,
}

/// What is wrong with a placement or position whose numbers are not usable.
fn coordinates_problem() -> String {
    format!("coordinates must be finite numbers within ±{MAX_LENGTH_M} m and the yaw finite")
}

/// Subjects of the symbolic state that are not objects.
const SYSTEM_SUBJECTS: [&str; 2] = ["robot", "gripper"];

// ---------------------------------------------------------------------------------------------

impl World {
    /// Finds a world by name under `worlds_root` (`space-lab` → `worlds/space-lab/world.json`),
    /// or takes `name_or_path` as a path to a world folder or file.
    pub fn locate(name_or_path: &str, worlds_root: &Path) -> Result<PathBuf, WorldError> {
        let as_path = Path::new(name_or_path);
        let candidates = [as_path.to_path_buf(), worlds_root.join(name_or_path)];
        for c in &candidates {
            if c.is_file() {
                return Ok(c.clone());
            }
            if c.join("world.json").is_file() {
                return Ok(c.join("world.json"));
            }
        }
        let known = World::list(worlds_root);
        let reason = if known.is_empty() {
            format!(
                "no world named `{name_or_path}` (no worlds found under {})",
                worlds_root.display()
            )
        } else {
            format!(
                "no world named `{name_or_path}`; known worlds: {}",
                known.join(", ")
            )
        };
        Err(WorldError {
            file: as_path.to_path_buf(),
            problems: vec![Problem {
                json_path: String::new(),
                reason,
            }],
        })
    }

    /// The names of the worlds under `worlds_root` (folders with a `world.json`), sorted.
    pub fn list(worlds_root: &Path) -> Vec<String> {
        let mut names: Vec<String> = std::fs::read_dir(worlds_root)
            .into_iter()
            .flatten()
            .flatten()
            .filter(|e| e.path().join("world.json").is_file())
            .filter_map(|e| e.file_name().to_str().map(str::to_owned))
            .collect();
        names.sort();
        names
    }

    /// Loads a world from a world folder (containing `world.json`) or the JSON file itself.
    pub fn load(path: &Path) -> Result<World, WorldError> {
        let file = if path.is_dir() {
            path.join("world.json")
        } else {
            path.to_path_buf()
        };
        let text = std::fs::read_to_string(&file)
            .map_err(|e| WorldError::one(&file, "", format!("cannot read: {e}")))?;
        World::from_str(&text, &file)
    }

    /// Parses world text; `file` names the source in errors and anchors the relative URDF path.
    pub fn from_str(text: &str, file: &Path) -> Result<World, WorldError> {
        let de = &mut serde_json::Deserializer::from_str(text);
        let parsed: WorldFile = serde_path_to_error::deserialize(de).map_err(|e| {
            let path = e.path().to_string();
            let inner = e.into_inner();
            let reason = format!("{inner}");
            WorldError::one(file, if path == "." { String::new() } else { path }, reason)
        })?;
        let dir = file.parent().map(Path::to_path_buf).unwrap_or_default();
        let urdf_path = dir.join(&parsed.robot.urdf);
        let mut robot = Robot::from_urdf_file(&urdf_path)
            .map_err(|e| WorldError::one(file, "robot.urdf", e.to_string()))?;
        let mut problems = Vec::new();
        let home = parsed.robot.home_joints_rad;
        if let Err(e) = robot.check_limits(&home) {
            problems.push(Problem {
                json_path: "robot.home_joints_rad".into(),
                reason: e.to_string(),
            });
        }
        robot.set_home(home);
        let mut branches = Vec::new();
        for (i, name) in parsed.robot.branches.iter().flatten().enumerate() {
            if name == "all" {
                branches.extend(KinematicState::all());
            } else if let Some(b) = KinematicState::from_name(name) {
                branches.push(b);
            } else {
                problems.push(Problem {
                    json_path: format!("robot.branches[{i}]"),
                    reason: format!(
                        "unknown kinematic branch `{name}` (expected `all` or shoulder-elbow-wrist such as `front-up-noflip`, `back-down-flip`)"
                    ),
                });
            }
        }
        let mut seen = Vec::new();
        branches.retain(|b| {
            let new = !seen.contains(b);
            seen.push(*b);
            new
        });
        if branches.is_empty() {
            branches.push(KinematicState::default());
        }
        let mut world = convert(parsed, robot, dir, file.to_path_buf(), &mut problems);
        if problems.is_empty() {
            for o in &world.objects {
                for w in o.mesh.iter().flat_map(|m| m.warnings()) {
                    world.warnings.push(Problem {
                        json_path: format!(
                            "objects[{}].geometry.mesh",
                            world
                                .objects
                                .iter()
                                .position(|x| x.name == o.name)
                                .unwrap_or(0)
                        ),
                        reason: w.clone(),
                    });
                }
            }
        }
        world.branches = branches;
        if problems.is_empty() {
            // Containers are checked on the assembled model: capacity, slots and positions
            // come through inheritance, and the initial contents from the symbolic state.
            containers::check(&mut world, &mut problems);
        }
        if problems.is_empty() {
            // The geometry of the cell: no object inside another or in the robot's base, slots
            // on their containers; then what the arm cannot reach, as warnings.
            problems.extend(checks::overlaps(&world));
            problems.extend(checks::base(&world));
            problems.extend(checks::slots(&world));
        }
        if problems.is_empty() {
            let unreachable = checks::reach(&world);
            world.warnings.extend(unreachable);
        }
        if problems.is_empty() {
            Ok(world)
        } else {
            Err(WorldError {
                file: file.to_path_buf(),
                problems,
            })
        }
    }

    /// What loading accepted but the author should know, with the JSON path: a mesh's dropped
    /// triangles, an open mesh hulled, a typed position or slot out of the arm's reach (named
    /// with the object and why); empty for most worlds.
    pub fn warnings(&self) -> &[Problem] {
        &self.warnings
    }

    /// The world's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// A sentence or two on what the cell is.
    pub fn description(&self) -> &str {
        &self.description
    }

    /// The folder the world lives in (its cache goes in `cache/` below it).
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The world file.
    pub fn file(&self) -> &Path {
        &self.file
    }

    /// The robot.
    pub fn robot(&self) -> &Robot {
        &self.robot
    }

    /// The robot's home pose.
    pub fn home_joints(&self) -> Joints {
        self.robot.home()
    }

    /// The kinematic branches the world's c-space serves, in order of preference (the first is
    /// the one gross motions try first); `robot.branches` in the file, the default branch if
    /// absent.
    pub fn branches(&self) -> &[KinematicState] {
        &self.branches
    }

    /// The classes, in file order (each after its parent).
    pub fn classes(&self) -> &[Class] {
        &self.classes
    }

    /// A class by name.
    pub fn class(&self, name: &str) -> Option<&Class> {
        self.classes.iter().find(|c| c.name == name)
    }

    /// The objects, in file order (each after the object it is part of).
    pub fn objects(&self) -> &[Object] {
        &self.objects
    }

    /// An object by name.
    pub fn object(&self, name: &str) -> Option<&Object> {
        self.objects.iter().find(|o| o.name == name)
    }

    /// The class and its superclasses, the class itself first and the root last.
    pub fn ancestors(&self, class: &str) -> Vec<&str> {
        let mut out = Vec::new();
        let mut at = self.class(class);
        while let Some(c) = at {
            out.push(c.name.as_str());
            at = c.parent.as_deref().and_then(|p| self.class(p));
        }
        out
    }

    /// Whether `object` is an instance of `class` or of one of its subclasses.
    pub fn is_a(&self, object: &str, class: &str) -> bool {
        self.object(object)
            .is_some_and(|o| self.ancestors(&o.class).contains(&class))
    }

    /// The object's attributes with inheritance: root class first, the object's own last, each
    /// overriding what came before.
    pub fn attributes_of(&self, object: &str) -> BTreeMap<String, Value> {
        let mut out = BTreeMap::new();
        if let Some(o) = self.object(object) {
            for class in self.ancestors(&o.class).iter().rev() {
                if let Some(c) = self.class(class) {
                    out.extend(c.attributes.iter().map(|(k, v)| (k.clone(), v.clone())));
                }
            }
            out.extend(o.attributes.iter().map(|(k, v)| (k.clone(), v.clone())));
        }
        out
    }

    /// The object's typed positions with inheritance, the object's own overriding its classes'.
    pub fn positions_of(&self, object: &str) -> BTreeMap<String, PositionSpec> {
        let mut out = BTreeMap::new();
        if let Some(o) = self.object(object) {
            for class in self.ancestors(&o.class).iter().rev() {
                if let Some(c) = self.class(class) {
                    out.extend(c.positions.iter().map(|(k, v)| (k.clone(), v.clone())));
                }
            }
            out.extend(o.positions.iter().map(|(k, v)| (k.clone(), v.clone())));
        }
        out
    }

    /// Resolves a typed position of an object to the tool pose it stands for, `world_from_tool`
    /// (the gripper pointing down, yawed as the position says).
    pub fn resolve(&self, object: &str, position: &str) -> Result<Iso3, WorldError> {
        self.resolve_with(object, position, |_| None)
    }

    /// Like [`World::resolve`], with object poses that may differ from the file's: `pose_of`
    /// returns an object's current `world_from_object` where the S&P level has tracked it
    /// (objects that handling has moved), `None` for the modelled one.
    pub fn resolve_with(
        &self,
        object: &str,
        position: &str,
        pose_of: impl Fn(&str) -> Option<Iso3>,
    ) -> Result<Iso3, WorldError> {
        let not_found = |reason: String| WorldError::one(&self.file, "", reason);
        if self.object(object).is_none() {
            return Err(not_found(format!("no object named `{object}`")));
        }
        let positions = self.positions_of(object);
        let spec = positions.get(position).ok_or_else(|| {
            let known: Vec<&str> = positions.keys().map(String::as_str).collect();
            not_found(format!(
                "object `{object}` has no position `{position}` (it has: {})",
                known.join(", ")
            ))
        })?;
        self.resolve_spec(object, position, spec, pose_of)
    }

    /// Resolves one position spec of `object` (named `position` in errors) to a tool pose.
    fn resolve_spec(
        &self,
        object: &str,
        position: &str,
        spec: &PositionSpec,
        pose_of: impl Fn(&str) -> Option<Iso3>,
    ) -> Result<Iso3, WorldError> {
        let not_found = |reason: String| WorldError::one(&self.file, "", reason);
        let o = self
            .object(object)
            .ok_or_else(|| not_found(format!("no object named `{object}`")))?;
        let pose = |name: &str, modelled: Iso3| pose_of(name).unwrap_or(modelled);
        let anchor = match &spec.kind {
            PositionKind::Object => pose(object, o.world_from_object),
            PositionKind::World => Iso3::identity(),
            PositionKind::Relative { object } => self
                .object(object)
                .map(|r| r.world_from_object)
                .ok_or_else(|| {
                not_found(format!(
                    "position `{position}` refers to unknown object `{object}`"
                ))
            })?,
            PositionKind::ToolCorrection => {
                return Err(not_found(format!(
                    "`{object}.{position}` is a tool correction, not a place to move to"
                )));
            }
        };
        let point: Point3 = anchor * Point3::from(spec.offset_m);
        // Objects stand upright, so an anchor's rotation is a pure yaw.
        let yaw = anchor.rotation.euler_angles().2 + spec.yaw_rad;
        Ok(Iso3::from_parts(point.coords.into(), hand_down(yaw)))
    }

    /// The initial symbolic state.
    pub fn initial_state(&self) -> &SymbolicState {
        &self.initial_state
    }

    /// The example operation plans.
    pub fn plans(&self) -> &[Plan] {
        &self.plans
    }

    /// The radar sensor, if the world has one.
    pub fn radar(&self) -> Option<&RadarSpec> {
        self.radar.as_ref()
    }
}

/// Whether every coordinate is a usable length ([`is_length`]): finite, and small enough that
/// placements chained through parts stay finite.
fn lengths3(v: &[f64; 3]) -> bool {
    v.iter().all(|x| is_length(*x))
}

/// Whether `x` is a positive usable length.
fn positive_length(x: f64) -> bool {
    is_length(x) && x > 0.0
}

fn value(v: ValueFile) -> Value {
    match v {
        ValueFile::Bool(b) => Value::Bool(b),
        ValueFile::Number(n) => Value::Number(n),
        ValueFile::Symbol(s) => Value::Symbol(s),
    }
}

fn position(
    p: PositionFile,
    defined_by: &str,
    path: &str,
    problems: &mut Vec<Problem>,
) -> PositionSpec {
    let (kind, xyz, yaw_deg) = match p {
        PositionFile::Object { offset_m, yaw_deg } => (PositionKind::Object, offset_m, yaw_deg),
        PositionFile::World {
            position_m,
            yaw_deg,
        } => (PositionKind::World, position_m, yaw_deg),
        PositionFile::Relative {
            object,
            offset_m,
            yaw_deg,
        } => (PositionKind::Relative { object }, offset_m, yaw_deg),
        PositionFile::ToolCorrection { offset_m, yaw_deg } => {
            (PositionKind::ToolCorrection, offset_m, yaw_deg)
        }
    };
    if !lengths3(&xyz) || !yaw_deg.is_finite() {
        problems.push(Problem {
            json_path: path.into(),
            reason: coordinates_problem(),
        });
    }
    PositionSpec {
        kind,
        offset_m: Vec3::new(xyz[0], xyz[1], xyz[2]),
        yaw_rad: yaw_deg.to_radians(),
        defined_by: defined_by.to_owned(),
    }
}

fn convert(
    f: WorldFile,
    robot: Robot,
    dir: PathBuf,
    file: PathBuf,
    problems: &mut Vec<Problem>,
) -> World {
    let mut push = |json_path: String, reason: String| problems.push(Problem { json_path, reason });

    // Classes: unique names, known parents, no cycles.
    let class_names: BTreeSet<String> = f.classes.iter().map(|c| c.name.clone()).collect();
    let mut seen = BTreeSet::new();
    for (i, c) in f.classes.iter().enumerate() {
        if !seen.insert(c.name.as_str()) {
            push(
                format!("classes[{i}].name"),
                format!("duplicate class `{}`", c.name),
            );
        }
        if let Some(p) = &c.parent
            && !class_names.contains(p.as_str())
        {
            push(
                format!("classes[{i}].parent"),
                format!("unknown class `{p}`"),
            );
        }
    }
    let parent_of: BTreeMap<String, String> = f
        .classes
        .iter()
        .filter_map(|c| c.parent.clone().map(|p| (c.name.clone(), p)))
        .collect();
    for (i, c) in f.classes.iter().enumerate() {
        let mut at = c.name.as_str();
        let mut steps = 0;
        while let Some(p) = parent_of.get(at) {
            at = p.as_str();
            steps += 1;
            if at == c.name || steps > f.classes.len() {
                push(
                    format!("classes[{i}].parent"),
                    format!("class `{}` inherits from itself", c.name),
                );
                break;
            }
        }
    }

    let object_names: BTreeSet<String> = f.objects.iter().map(|o| o.name.clone()).collect();
    let mut problems_local = Vec::new();

    let mut classes = Vec::with_capacity(f.classes.len());
    for (i, c) in f.classes.into_iter().enumerate() {
        let mut positions = BTreeMap::new();
        for (k, p) in c.positions {
            let path = format!("classes[{i}].positions.{k}");
            if let PositionFile::Relative { object, .. } = &p
                && !object_names.contains(object.as_str())
            {
                problems_local.push(Problem {
                    json_path: format!("{path}.object"),
                    reason: format!("unknown object `{object}`"),
                });
            }
            positions.insert(k, position(p, &c.name, &path, &mut problems_local));
        }
        let layout = containers::layout(
            c.slots,
            c.stack_offset_m,
            &c.name,
            &format!("classes[{i}]"),
            &object_names,
            &mut problems_local,
        );
        classes.push(Class {
            name: c.name,
            parent: c.parent,
            attributes: c
                .attributes
                .into_iter()
                .map(|(k, v)| (k, value(v)))
                .collect(),
            positions,
            layout,
        });
    }

    // Meshes named by several objects are read once.
    let mut mesh_cache: BTreeMap<(String, u64, [u64; 3]), SharedMesh> = BTreeMap::new();
    // Objects: unique names, known classes, placements resolved in order (parts after parents).
    let mut objects: Vec<Object> = Vec::with_capacity(f.objects.len());
    let mut seen = BTreeSet::new();
    for (i, o) in f.objects.into_iter().enumerate() {
        let at = |field: &str| format!("objects[{i}].{field}");
        if !seen.insert(o.name.clone()) {
            push(at("name"), format!("duplicate object `{}`", o.name));
        }
        if SYSTEM_SUBJECTS.contains(&o.name.as_str()) {
            push(
                at("name"),
                format!("`{}` is reserved for the symbolic state", o.name),
            );
        }
        if !class_names.contains(o.class.as_str()) {
            push(at("class"), format!("unknown class `{}`", o.class));
        }
        let mut mesh = None;
        let geometry = o.geometry.map(|g| match g {
            GeometryFile::Mesh(m) => {
                let (loaded, bound) = object_mesh(&m, &dir, &mut mesh_cache)
                    .map_err(|(field, reason)| push(at(&format!("geometry.mesh{field}")), reason))
                    .unwrap_or((
                        None,
                        Geometry::Box {
                            size_m: Vec3::repeat(0.1),
                        },
                    ));
                mesh = loaded;
                bound
            }
            GeometryFile::Box { size_m } => {
                if !size_m.iter().all(|s| positive_length(*s)) {
                    push(
                        at("geometry.box.size_m"),
                        format!(
                            "sizes must be positive finite numbers of at most {MAX_LENGTH_M} m"
                        ),
                    );
                }
                Geometry::Box {
                    size_m: Vec3::new(size_m[0], size_m[1], size_m[2]),
                }
            }
            GeometryFile::Cylinder { radius_m, height_m } => {
                if !(positive_length(radius_m) && positive_length(height_m)) {
                    push(
                        at("geometry.cylinder"),
                        format!(
                            "radius and height must be positive finite numbers of at most \
                             {MAX_LENGTH_M} m"
                        ),
                    );
                }
                Geometry::Cylinder { radius_m, height_m }
            }
        });
        let (world_from_object, part_of) = match o.placement {
            PlacementFile::World {
                position_m,
                yaw_deg,
            } => {
                if !lengths3(&position_m) || !yaw_deg.is_finite() {
                    push(at("placement"), coordinates_problem());
                }
                (iso_from_xyz_yaw(position_m, yaw_deg.to_radians()), None)
            }
            PlacementFile::PartOf {
                parent,
                offset_m,
                yaw_deg,
            } => {
                if !lengths3(&offset_m) || !yaw_deg.is_finite() {
                    push(at("placement"), coordinates_problem());
                }
                let base = match objects.iter().find(|p| p.name == parent) {
                    Some(p) => p.world_from_object,
                    None => {
                        let reason = if object_names.contains(parent.as_str()) {
                            format!("part of `{parent}`, which must come earlier in the file")
                        } else {
                            format!("unknown object `{parent}`")
                        };
                        push(at("placement.parent"), reason);
                        Iso3::identity()
                    }
                };
                (
                    base * iso_from_xyz_yaw(offset_m, yaw_deg.to_radians()),
                    Some(parent),
                )
            }
        };
        let mass_kg = o.mass_kg.unwrap_or(if o.fixed { 0.0 } else { 0.5 });
        if !(mass_kg.is_finite() && mass_kg >= 0.0) {
            push(
                at("mass_kg"),
                "mass must be a non-negative finite number".into(),
            );
        }
        let mut positions = BTreeMap::new();
        for (k, p) in o.positions {
            let path = at(&format!("positions.{k}"));
            if let PositionFile::Relative { object, .. } = &p
                && !object_names.contains(object.as_str())
            {
                push(
                    format!("{path}.object"),
                    format!("unknown object `{object}`"),
                );
            }
            positions.insert(k, position(p, &o.name, &path, &mut problems_local));
        }
        let layout = containers::layout(
            o.slots,
            o.stack_offset_m,
            &o.name,
            &format!("objects[{i}]"),
            &object_names,
            &mut problems_local,
        );
        objects.push(Object {
            name: o.name,
            class: o.class,
            geometry,
            mesh,
            world_from_object,
            part_of,
            mass_kg,
            fixed: o.fixed,
            attributes: o
                .attributes
                .into_iter()
                .map(|(k, v)| (k, value(v)))
                .collect(),
            positions,
            layout,
        });
    }

    // Initial state: subjects are objects or the system subjects.
    let mut initial_state = SymbolicState::new();
    for (subject, attrs) in f.initial_state {
        if !object_names.contains(subject.as_str()) && !SYSTEM_SUBJECTS.contains(&subject.as_str())
        {
            push(
                format!("initial_state.{subject}"),
                format!("unknown object `{subject}`"),
            );
        }
        initial_state.insert(
            subject,
            attrs.into_iter().map(|(k, v)| (k, value(v))).collect(),
        );
    }

    // Plans: every object named exists.
    let mut plans = Vec::new();
    for (i, p) in f.plans.into_iter().enumerate() {
        let mut operations = Vec::new();
        for (k, op) in p.operations.into_iter().enumerate() {
            for (field, name) in [("gripped", &op.gripped), ("target", &op.target)] {
                if !object_names.contains(name.as_str()) {
                    push(
                        format!("plans[{i}].operations[{k}].{field}"),
                        format!("unknown object `{name}`"),
                    );
                }
            }
            operations.push(Operation {
                operator: op.operator,
                gripped: op.gripped,
                target: op.target,
            });
        }
        plans.push(Plan {
            name: p.name,
            description: p.description,
            operations,
        });
    }
    let radar = f.radar.and_then(|r| {
        radar(r, &objects, &mut |p, m| {
            problems_local.push(Problem {
                json_path: p,
                reason: m,
            })
        })
    });
    problems.extend(problems_local);

    World {
        name: f.name,
        description: f.description,
        dir,
        file,
        robot,
        classes,
        objects,
        initial_state,
        plans,
        radar,
        branches: vec![KinematicState::default()],
        warnings: Vec::new(),
    }
}

/// Reads an object's mesh (relative to the world's folder) and the box about the object's z
/// axis that contains it; the error is a field below `geometry.mesh` and a reason.
fn object_mesh(
    m: &MeshFile,
    dir: &Path,
    cache: &mut BTreeMap<(String, u64, [u64; 3]), SharedMesh>,
) -> Result<(Option<SharedMesh>, Geometry), (String, String)> {
    if !(m.scale.is_finite() && m.scale > 0.0 && m.scale <= 1e6) {
        return Err((
            ".scale".into(),
            "the scale must be a positive finite number (at most 1e6)".into(),
        ));
    }
    if !lengths3(&m.offset_m) {
        return Err((
            ".offset_m".into(),
            format!("the offset must be finite within ±{MAX_LENGTH_M} m"),
        ));
    }
    let rel = Path::new(&m.file);
    let inside = rel
        .components()
        .all(|c| matches!(c, std::path::Component::Normal(_)));
    if m.file.is_empty() || !inside || m.file.contains("://") {
        return Err((
            ".file".into(),
            format!(
                "`{}`: a mesh file is named relative to the world file's folder, inside it \
                 (no absolute path, no `..`)",
                m.file
            ),
        ));
    }
    let key = (
        m.file.clone(),
        m.scale.to_bits(),
        m.offset_m.map(f64::to_bits),
    );
    let mesh = match cache.get(&key) {
        Some(mesh) => mesh.clone(),
        None => {
            let options = MeshOptions {
                offset_m: Vec3::new(m.offset_m[0], m.offset_m[1], m.offset_m[2]),
                ..MeshOptions::scaled(m.scale)
            };
            let mesh = std::sync::Arc::new(
                Mesh::import_file_as(&dir.join(rel), &m.file, &options).map_err(|e| {
                    let field = match e {
                        MeshError::BadOptions { .. } => ".scale",
                        _ => ".file",
                    };
                    (field.to_owned(), e.to_string())
                })?,
            );
            cache.insert(key, mesh.clone());
            mesh
        }
    };
    let (lo, hi) = mesh.aabb_m();
    if lo.z < -1e-6 {
        return Err((
            String::new(),
            format!(
                "the mesh reaches {:.4} m below its object's frame, which is the object's bottom                  (z = 0): raise it with `offset_m`",
                -lo.z
            ),
        ));
    }
    let size_m = Vec3::new(
        2.0 * lo.x.abs().max(hi.x.abs()),
        2.0 * lo.y.abs().max(hi.y.abs()),
        hi.z,
    );
    if !size_m.iter().all(|s| positive_length(*s)) {
        return Err((
            String::new(),
            "the mesh has no height above its object's bottom (z = 0)".into(),
        ));
    }
    Ok((Some(mesh), Geometry::Box { size_m }))
}

/// Checks the radar section and derives its surveyed region from the surveyed object.
fn radar(
    r: RadarFile,
    objects: &[Object],
    push: &mut impl FnMut(String, String),
) -> Option<RadarSpec> {
    let mut ok = true;
    let mut check = |field: &str, good: bool, reason: &str| {
        if !good {
            push(format!("radar.{field}"), reason.into());
            ok = false;
        }
    };
    let positive = |x: f64| x.is_finite() && x > 0.0;
    check(
        "scan_period_s",
        positive(r.scan_period_s),
        "the scan period must be a positive finite number",
    );
    check(
        "survey_height_m",
        positive_length(r.survey_height_m),
        &format!("the survey height must be a positive finite number of at most {MAX_LENGTH_M} m"),
    );
    check(
        "noise_m",
        is_length(r.noise_m) && r.noise_m >= 0.0,
        &format!(
            "the noise bound must be a non-negative finite number of at most {MAX_LENGTH_M} m"
        ),
    );
    let surveyed = objects.iter().find(|o| o.name == r.surveys);
    let Some((o, g)) = surveyed.and_then(|o| o.geometry.map(|g| (o, g))) else {
        let reason = if surveyed.is_some() {
            format!("`{}` has no geometry to survey", r.surveys)
        } else {
            format!("unknown object `{}`", r.surveys)
        };
        push("radar.surveys".into(), reason);
        return None;
    };
    if !ok {
        return None;
    }
    let (object_from_shape, shape) = g.to_parry();
    let aabb = shape.compute_aabb(&(o.world_from_object * object_from_shape));
    Some(RadarSpec {
        surveys: r.surveys,
        region_min_m: Point3::new(aabb.mins.x, aabb.mins.y, aabb.maxs.z),
        region_max_m: Point3::new(aabb.maxs.x, aabb.maxs.y, aabb.maxs.z + r.survey_height_m),
        scan_period_s: r.scan_period_s,
        noise_m: r.noise_m,
        seed: r.seed,
    })
}
