//! Robot and world model: URDF loading, kinematics, collision shapes and world files.
//!
//! # Concepts
//!
//! - **Robot** ([`Robot`]): a serial 6R arm with a spherical wrist (the MANUTEC r3 of the
//!   paper; industrial arms with shoulder and elbow offsets), a two-jaw gripper and collision primitives per link, loaded from
//!   a URDF. Forward kinematics for every link ([`Robot::link_poses`]); inverse kinematics for the
//!   **wrist centre** (the intersection of the J4–J6 axes, the paper's TCP) with the hand fixed —
//!   gripper pointing down, yaw following the azimuth φ ([`Robot::ik_wrist`]) — on an explicit
//!   [`KinematicState`] (shoulder, elbow and wrist branch). The closed form applies to every arm
//!   with a vertical J1 and J2 ∥ J3 ⊥ J1, with or without in-plane shoulder, lateral shoulder
//!   and elbow offsets; its parameters, derived from the URDF, are [`ArmGeometry`]. Other 6R
//!   spherical-wrist arms fall back to a numeric solver, which also checks the closed form.
//! - **World** ([`World`]): a robot plus a work cell, read from `worlds/<name>/world.json`: the
//!   frame-based object model of WISMO — classes with inheritance of attributes and typed
//!   positions, instances with geometry, the initial symbolic state, and example operation plans.
//!   Containers ([`Container`]) fill up: a `capacity` and places laid out as `slots` or a stack
//!   ([`Layout`]), resolved per place with [`World::resolve_slot_with`]. Beyond references, the
//!   loader checks the cell's geometry: no object inside another (unless it is `part_of` it)
//!   or in the robot's base, every slot on its container and apart from the others; a typed
//!   position the arm cannot reach is accepted with a warning ([`World::warnings`]).
//! - **Meshes** ([`Mesh`]): CAD parts from STL (binary, ASCII) and OBJ files, as an object's
//!   geometry (`{"mesh": {"file": …, "scale": …}}` in a world file) or a URDF link's collision
//!   geometry, checked (closed surface, no degenerate triangles, at most
//!   [`MAX_MESH_TRIANGLES`]) and given collision shapes that contain the solid: boxes of its
//!   voxelisation (the c-space maps them) and the convex hull or those boxes for parry.
//! - **Math** ([`math`]): the one vocabulary module (nalgebra aliases, cylindrical coordinates and
//!   every conversion to parry or to plain arrays).
//!
//! # Invariants
//!
//! - Architecture invariant: the robot's base frame is the world frame. J1's axis is the world z
//!   axis, the floor is z = 0, and for a fixed hand orientation the arm turns rigidly about J1
//!   (in a vertical plane at, ahead of or beside J1's axis) — the rotational symmetry the c-space
//!   relies on.
//! - Architecture invariant: `urdf_rs` types are seen by the private `urdf` module only; world
//!   files are parsed into private serde structs (`deny_unknown_fields`) and converted to the
//!   domain types here. None of these types is `Serialize`: wire types belong to the server.
//! - Units and frames are in names: `_m`, `_rad`, `_deg`, `_kg`, `world_from_link`.

pub mod math;

mod chain;
mod mesh;
mod mesh_cover;
mod robot;
mod world;

pub use chain::{LinkChain, RigidMat};
pub use math::{Cyl, Iso3, Point3, Rot3, Shape, Vec3};
pub use mesh::{
    CoverBox, ExactKind, MAX_MESH_BYTES, MAX_MESH_TRIANGLES, Mesh, MeshError, MeshFormat,
    MeshOptions, OpenMesh, SharedMesh, binary_stl, sphere_triangles, torus_triangles,
};
pub use robot::ik::{
    ArmGeometry, Elbow, IkError, KinematicState, Shoulder, Wrist, kinematic_state,
};
pub use robot::{Collider, Gripper, Joint, Joints, Link, PlacedShape, Robot, RobotError};

pub use world::{
    Class, Container, Geometry, Layout, Object, Operation, PENETRATION_TOLERANCE_M, Plan,
    PositionKind, PositionSpec, Problem, RadarSpec, SLOT_TOLERANCE_M, SymbolicState, Value, World,
    WorldError,
};
