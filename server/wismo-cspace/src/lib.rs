//! C-space engine: conservative OCMEM obstacle mapping, the MINPOT planner and path-to-trajectory.
//!
//! # Concepts
//!
//! - **C-space** (the paper's): the wrist-centre position in cylindrical coordinates (r, φ, z) of
//!   the robot base, the hand pointing down with its yaw following φ, on one kinematic branch
//!   (shoulder front/back, elbow up/down, wrist flip), so each cell is one family of arm shapes.
//!   Arms with shoulder and elbow offsets fit too: the arm turns rigidly about J1 ([`ArmModel`]). Cells are [`CCell`]s on a [`GridSpec`]
//!   (default 5 cm × 5 cm × 2°).
//! - **Workspace elementary cells** ([`WCell`]) use the same cylindrical grid, so the rotational
//!   symmetry about J1 is an index shift in φ.
//! - **OCMEM table** ([`OcmemTable`]): for each workspace cell *e* at φ = 0, the set *V_a(e)* of
//!   c-space cells whose arm collides with *e*, stored as runs along φ ([`Entry`]); a workspace cell
//!   at azimuth index p forbids the same runs shifted by p. A run of obstacle cells along φ maps to
//!   one widened run per entry, and a ring directly above an already mapped ring with the same
//!   run needs only its *difference entries* (those the ring below does not cover: the paper's
//!   difference coding). Built off-line in parallel ([`OcmemTable::build`]), cached
//!   in the world's tables folder (`worlds/<world>/cache/`, or the application's cache folder:
//!   [`wismo_robot::World::set_tables_dir`]),
//!   keyed by arm, grid and padding ([`TableKey`]).
//! - **Static mask**: cells forbidden whatever the obstacles ([`StaticReason`]: out of reach,
//!   joint limits, floor, pedestal, self-collision).
//! - **C-space map** ([`CSpaceMap`]): the static mask plus one layer per named obstacle,
//!   `C(O) = ∪ V_a(e_i)`; obstacles are added, moved and removed at run time.
//!   A CAD mesh is one obstacle made of the boxes that cover its solid
//!   ([`CSpaceMap::add_obstacle_parts`], [`Scene::add_mesh`]); its exact shape contains the
//!   solid too, so both the map and the exact check stay conservative for meshes.
//! - **Planners** ([`Planner`]): MINPOT as in the paper (field values are metres of wrist travel,
//!   so the descent prefers short sweeps), a refined MINPOT that keeps growing the field until no
//!   later φ-expansion can arrive cheaper, and an optimal A* reference, all over a [`GridView`]
//!   only; they know nothing of geometry. Start and goal are checked first ([`PlanError`]).
//! - **Motion**: cell path → smoothed waypoints that stay in free cells ([`smooth_path`]) →
//!   joint trajectory within speed and acceleration limits ([`trajectory`]).
//! - **Exact check** ([`exact_check`]): the trajectory against the world's exact geometry (parry),
//!   with a broad phase of ball covers and axis-aligned bounds placed by a matrix forward
//!   kinematics, conservative advancement, and the least clearance decided after the walk, so
//!   only pairs near contact or at the least clearance are queried; [`exact_check_reference`]
//!   is the plain sampler whose report it reproduces.
//! - **Branches**: a [`Scene`] serves every branch its world allows (one table and map each);
//!   [`Scene::plan_gross`] plans on the arm's own branch and, where that branch cannot get
//!   there, changes branch as its own joint-space motion through free space, checked against
//!   the exact geometry ([`check_free_motion`]), between c-space paths ([`GrossPlan`]).
//! - **Scene** ([`Scene`]): robot + maps + exact obstacles, the entry point for the action level.
//!
//! # Invariants
//!
//! - *Conservative by construction*: a c-space cell is free only if the arm, inflated by the
//!   padding, is collision-free for **every** wrist position in the closed cell (hence also for
//!   the move into each face neighbour, which stays inside the two closed cells). The link sweep
//!   over a cell is bounded by rigorous interval bounds of the planar IK
//!   ([`ArmModel`]), covered by sampled balls whose radii include the sampling gap, and mapped to
//!   every workspace cell each ball touches over the cell's φ width. Obstacles mark every
//!   workspace cell they touch.
//! - *Paths cross free cells only* (of the grid they were planned on, [`MotionPlan::grid`]),
//!   except an escape from a start ([`MotionPlan::escape`]) or an approach into a goal
//!   ([`MotionPlan::approach`]) that is exactly free but lies in a conservatively forbidden
//!   cell (or in a pocket of free cells the other end's region does not reach), and a plan of
//!   the exact lattice search ([`PlannerKind::ExactLattice`], no cells): those are proven free
//!   by the exact check and marked in the answer. Away from the ends ([`END_ZONE_M`]) they keep
//!   the map's padding too.
//! - *Refuse only the infeasible*: an end exactly in collision or out of reach is refused naming
//!   the pair ([`SceneError::InCollision`], [`SceneError::OutOfReach`]); when MINPOT finds
//!   nothing, A* tries the same grid, then the finer grid ([`OcmemTable::finer`]), then the
//!   exact lattice search; a refusal names what closes the way ([`Refusal`]).
//! - *Waypoints stay in free cells*: smoothing accepts a shortcut only if a voxel traversal of the
//!   straight (r, φ, z) segment meets free cells only.
//! - *Deterministic*: no hash-ordered output, no randomness; the same world gives the same path.
//! - Architecture invariant: depends on `wismo-robot` only (plus math/parallel crates). Knows
//!   nothing of rules, the web, rerun or async.
//! - API boundary: planners see a [`GridView`]; only the map and the exact check see geometry.

mod arm;
mod attempt;
mod bounds;
mod branch;
mod cover;
mod direct;
mod escape;
mod exact;
mod fallback;
mod grid;
mod lattice;
mod map;
mod motion;
mod obstacle;
mod plan;
mod robot_arm;
mod scene;
mod splice;
mod table;

pub use arm::{ArmModel, AxialCapsule, HandBody, JointMap, StaticReason, YAW_BAND_RAD};
pub use attempt::{PlanAttempt, Refusal};
pub use bounds::{ObstacleBound, ball_cover, shape_distance, shape_distance_lower_bound};
pub use branch::{
    BranchChange, ConfigurationClearance, check_free_motion, configuration_clearance, joint_motion,
};
pub use escape::{END_ZONE_M, End, EndMotion, MAX_END_MOTION_M};
pub use exact::{
    ExactHit, ExactReport, ExactStats, exact_check, exact_check_reference,
    exact_check_reference_samples, exact_check_with_stats,
};
pub use grid::{CCell, CellSet, GridSpec, WCell};
pub use map::CSpaceMap;
pub use motion::{
    JointTrajectory, MotionError, MotionOptions, Waypoint, segment_free, smooth_path, trajectory,
};
pub use obstacle::{BoxObstacle, ExactObstacle, ObstacleCells, box_cells};
pub use plan::{CellPath, FnGrid, Forbidden, GridView, PlanError, Planner, PlannerKind};
pub use robot_arm::{ArmModelError, Load};
pub use scene::{
    CSpaceConfig, GrossPlan, GrossSegment, MotionPlan, PlanTimings, Scene, SceneError, TableInfo,
    mesh_obstacle, object_obstacle,
};
pub use splice::{ArmState, Splice, SpliceError, SpliceGoal, SpliceOptions, brake_along, splice};
pub use table::{
    Entry, FORMAT_VERSION, Obtained, OcmemTable, TableError, TableKey, TableStats, timed_build,
};
pub use wismo_robot::Cyl;
