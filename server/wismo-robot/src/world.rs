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
mod convert;
mod file;

pub use checks::{PENETRATION_TOLERANCE_M, SLOT_TOLERANCE_M};
pub use containers::{Container, Layout};
use convert::*;
use file::*;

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
    /// Where tables derived from the world (the c-space's OCMEM tables) are cached: `None`
    /// for `<dir>/cache/`.
    tables_dir: Option<PathBuf>,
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

    /// The folder the world lives in.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The folder tables derived from the world are cached in (the c-space's OCMEM tables):
    /// the one the application chose ([`World::set_tables_dir`]), else `cache/` in the
    /// world's folder.
    pub fn tables_dir(&self) -> PathBuf {
        self.tables_dir
            .clone()
            .unwrap_or_else(|| self.dir.join("cache"))
    }

    /// Sends the world's derived tables to `dir` instead of `<world>/cache/`, so that the
    /// world's folder is only read (the `wismo` binary: the user's cache folder). Tables of
    /// any world may share a folder: a table's file name is all it depends on (arm, grid,
    /// padding).
    pub fn set_tables_dir(&mut self, dir: PathBuf) {
        self.tables_dir = Some(dir);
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
    pub(super) fn resolve_spec(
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
}
