//! A robot, its c-space and the world's exact obstacles together: what the action level, the CLI
//! and the server call.

use std::sync::Arc;
use std::time::Instant;

use nalgebra::Vector3;
use wismo_robot::{
    Geometry, Iso3, Joints, KinematicState, Mesh, Object, Point3, Robot, World, kinematic_state,
};

use crate::arm::ArmModel;
use crate::attempt::{FineGrids, FineMaps, PlanAttempt, Refusal, grid_words, planner_name};
use crate::branch::{BranchChange, check_free_motion, joint_motion};
use crate::escape::{End, EndMotion};
use crate::exact::{ExactReport, exact_check};
use crate::grid::{CCell, GridSpec};
use crate::map::CSpaceMap;
use crate::motion::{JointTrajectory, MotionError, MotionOptions, Waypoint, yaw_offset};
use crate::obstacle::BoxObstacle;
use crate::obstacle::ExactObstacle;
use crate::plan::{CellPath, Forbidden, PlanError, Planner, PlannerKind};
use crate::robot_arm::{ArmModelError, Load};
use crate::table::{OcmemTable, TableError, TableStats};
use wismo_robot::Cyl;

mod queries;

use queries::*;

/// Resolution and safety settings of a c-space.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CSpaceConfig {
    /// Radial cell size, metres (paper: 0.05).
    pub dr_m: f64,
    /// Height cell size, metres (paper: 0.05).
    pub dz_m: f64,
    /// Azimuth cells per turn (paper: 180, i.e. 2°).
    pub n_phi: u16,
    /// Safety padding around every link, metres.
    pub padding_m: f64,
    /// A load in the gripper, if any.
    pub load: Option<Load>,
}

impl Default for CSpaceConfig {
    fn default() -> Self {
        Self {
            dr_m: 0.05,
            dz_m: 0.05,
            n_phi: 180,
            padding_m: 0.02,
            load: None,
        }
    }
}

/// Errors of the scene.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    /// The robot does not fit the c-space model.
    #[error(transparent)]
    Arm(#[from] ArmModelError),
    /// Loading or storing the OCMEM table failed.
    #[error(transparent)]
    Table(#[from] TableError),
    /// Planning failed.
    #[error(transparent)]
    Plan(#[from] PlanError),
    /// The path could not become a trajectory.
    #[error(transparent)]
    Motion(#[from] MotionError),
    /// The scene does not serve this kinematic branch.
    #[error("the c-space does not serve the kinematic branch {branch}")]
    BranchNotServed {
        /// The branch.
        branch: KinematicState,
    },
    /// The start or goal configuration is exactly in collision.
    #[error(
        "the {end} ({at}) is in collision: {link} touches {with} ({})",
        depth(*distance_m)
    )]
    InCollision {
        /// Which end.
        end: End,
        /// Where, in words.
        at: String,
        /// The arm's link.
        link: String,
        /// What it touches (an obstacle, the floor, the pedestal or another link).
        with: String,
        /// Signed distance, metres (≤ 0: minus the penetration depth).
        distance_m: f64,
    },
    /// No configuration on the branch holds the hand at the start or goal.
    #[error("the {end} ({at}) is out of the arm's reach on this branch: {why}")]
    OutOfReach {
        /// Which end.
        end: End,
        /// Where, in words.
        at: String,
        /// Why, in the kinematics' words.
        why: String,
    },
    /// The start or goal is exactly free, but no straight motion from it into a free cell
    /// nearby is, on any grid.
    #[error(
        "the {end} ({at}) is free ({clearance_m:.3} m between {link} and {with}) but too close \
         to obstacles to plan from: no collision-free straight motion to free space within \
         {radius_m:.2} m"
    )]
    NoEscape {
        /// Which end.
        end: End,
        /// Where, in words.
        at: String,
        /// The link nearest to contact.
        link: String,
        /// What it comes near.
        with: String,
        /// Their distance, metres.
        clearance_m: f64,
        /// How far free cells were looked for, metres.
        radius_m: f64,
    },
    /// Both ends are free but no planner, on any grid, found a way between them.
    #[error("{}", .0.message)]
    Refused(Box<Refusal>),
    /// A position lies outside the c-space grid.
    #[error("{what} at ({x:.3}, {y:.3}, {z:.3}) is outside the c-space grid")]
    OutsideGrid {
        /// "start" or "goal".
        what: &'static str,
        /// World x, metres.
        x: f64,
        /// World y.
        y: f64,
        /// World z.
        z: f64,
    },
}

/// How a table was obtained.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TableInfo {
    /// Loaded from the cache (else built and stored).
    pub loaded: bool,
    /// Load or build time, seconds.
    pub seconds: f64,
    /// Size figures (of the first branch's table).
    pub stats: TableStats,
    /// Tables (one per kinematic branch served).
    pub tables: usize,
}

/// Timings of one planned motion, seconds.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct PlanTimings {
    /// Grid search.
    pub search_s: f64,
    /// Waypoint smoothing.
    pub smooth_s: f64,
    /// IK and time parameterisation.
    pub trajectory_s: f64,
    /// Exact check.
    pub exact_s: f64,
    /// Finding and checking escapes from and approaches into forbidden end cells (0 when both
    /// ends' cells are free).
    pub ends_s: f64,
}

/// A planned gross motion.
#[derive(Clone, Debug)]
pub struct MotionPlan {
    /// The planner used.
    pub planner: PlannerKind,
    /// The cell path.
    pub path: CellPath,
    /// Smoothed wrist-centre waypoints (base = world frame).
    pub waypoints: Vec<Waypoint>,
    /// Length of the smoothed wrist path, metres.
    pub waypoint_length_m: f64,
    /// The joint trajectory.
    pub trajectory: JointTrajectory,
    /// The exact check of the trajectory.
    pub exact: ExactReport,
    /// Timings.
    pub timings: PlanTimings,
    /// The kinematic branch the motion keeps.
    pub branch: KinematicState,
    /// The grid the path was planned on (the branch's own, or its finer grid after a
    /// fallback); `path.cells` are its cells.
    pub grid: GridSpec,
    /// The exactly checked motion out of a start whose cell is forbidden, if any: the first
    /// waypoint is the exact start, the second lies in `path.cells[0]`.
    pub escape: Option<EndMotion>,
    /// The exactly checked motion into a goal whose cell is forbidden, if any: the last
    /// waypoint is the exact goal, the one before lies in the last cell of the path.
    pub approach: Option<EndMotion>,
    /// The planners tried before `planner` answered, each with why it found nothing (empty
    /// when the requested planner answered on the branch's own grid).
    pub attempts: Vec<PlanAttempt>,
}

impl MotionPlan {
    /// The planner that answered and its grid, in words: `MINPOT on the 5 cm × 5 cm × 2° grid`.
    pub fn answered_by(&self) -> String {
        if self.planner == PlannerKind::ExactLattice {
            return planner_name(self.planner).to_owned();
        }
        format!(
            "{} on the {} grid",
            planner_name(self.planner),
            grid_words(&self.grid)
        )
    }

    /// Whether a planner other than the requested one answered (see [`MotionPlan::attempts`]).
    pub fn fell_back(&self) -> bool {
        !self.attempts.is_empty()
    }
}

/// One part of a gross motion: a c-space path on one branch, or a change of branch.
#[derive(Clone, Debug)]
// A motion has a few segments, moved once into the plan: boxing the path would buy nothing.
#[allow(clippy::large_enum_variant)]
pub enum GrossSegment {
    /// A path planned in one branch's c-space.
    Path(MotionPlan),
    /// A joint-space change of branch through free space.
    BranchChange(BranchChange),
}

impl GrossSegment {
    /// The segment's trajectory.
    pub fn trajectory(&self) -> &JointTrajectory {
        match self {
            Self::Path(p) => &p.trajectory,
            Self::BranchChange(c) => &c.trajectory,
        }
    }

    /// The branch the arm is on at the segment's end.
    pub fn branch(&self) -> KinematicState {
        match self {
            Self::Path(p) => p.branch,
            Self::BranchChange(c) => c.to,
        }
    }
}

/// A gross motion: c-space paths, with a change of branch between them where the start's
/// branch cannot reach the goal.
#[derive(Clone, Debug)]
pub struct GrossPlan {
    /// The segments in order; consecutive segments meet at rest.
    pub segments: Vec<GrossSegment>,
}

impl GrossPlan {
    /// The branches the motion is on, in order (one entry without a change of branch).
    pub fn branches(&self) -> Vec<KinematicState> {
        let mut out: Vec<KinematicState> = Vec::new();
        for s in &self.segments {
            if let GrossSegment::BranchChange(c) = s
                && out.is_empty()
            {
                out.push(c.from);
            }
            if out.last() != Some(&s.branch()) {
                out.push(s.branch());
            }
        }
        out
    }

    /// The whole motion as one trajectory (the segments one after another).
    pub fn trajectory(&self) -> JointTrajectory {
        let mut out = JointTrajectory::default();
        for s in &self.segments {
            out.append(s.trajectory());
        }
        out
    }

    /// Whether every segment passed its exact check.
    pub fn is_exactly_free(&self) -> bool {
        self.segments.iter().all(|s| match s {
            GrossSegment::Path(p) => p.exact.is_free(),
            GrossSegment::BranchChange(c) => c.exact.is_free(),
        })
    }

    /// The c-space paths' waypoints, in order (wrist centre, world frame).
    pub fn wrist_waypoints_m(&self) -> Vec<[f64; 3]> {
        self.segments
            .iter()
            .filter_map(|s| match s {
                GrossSegment::Path(p) => Some(p.waypoints.iter().map(|w| w.wrist.to_xyz())),
                GrossSegment::BranchChange(_) => None,
            })
            .flatten()
            .collect()
    }
}

/// One kinematic branch's c-space: its planar arm model and map.
#[derive(Clone)]
pub(super) struct BranchSpace {
    arm: ArmModel,
    map: CSpaceMap,
}

/// A robot with its c-space maps (one per kinematic branch served) and the world's exact
/// obstacles, kept in step.
///
/// # Holding one scene per world (what a server does)
///
/// Build it once with [`Scene::from_world`] (the tables come from the world's cache; the static
/// mask and one layer per object are computed here), then keep it and change only what changes:
///
/// - a table box or a radar report appears: [`Scene::add_box`] (same name again = replace);
///   it moves: [`Scene::move_obstacle`]; it goes: [`Scene::remove_obstacle`];
/// - an object is picked up: [`Scene::remove_obstacle`] with its name (it travels with the hand;
///   plan with the loaded scene of that load); put down: [`Scene::add_object`] with its new pose;
/// - each update re-maps one obstacle's layer in every branch's map (tens of µs each) and never
///   touches the others.
///
/// Planning and the exact check only read the scene: [`Scene::plan_tool_with`],
/// [`Scene::plan_wrist_with`], [`Scene::plan_tool_on_with`] and [`Scene::plan_gross_with`] take
/// the caller's own [`Planner`] scratch, so many requests can plan against one scene at once
/// (e.g. behind a `RwLock`, updates taking the write lock). A session whose world diverges from
/// the shared one (objects it moved) can fork the scene with `clone()`: the OCMEM tables are
/// shared (`Arc`), the maps' layers and exact shapes are copied.
#[derive(Clone)]
pub struct Scene {
    robot: Robot,
    /// The branches' c-spaces, the preferred (primary) first.
    spaces: Vec<BranchSpace>,
    planner: Planner,
    exact: Vec<ExactObstacle>,
    /// The finer grids for the planner's last fallback (shared by clones).
    pub(crate) fine: Arc<FineGrids>,
    /// The finer grids' maps with this scene's obstacles, made on first need and dropped by
    /// every obstacle change (not shared by clones, whose obstacles may differ).
    pub(crate) fine_maps: FineMaps,
    /// Gripper opening used for the exact check, metres.
    pub gripper_width_m: f64,
}

/// The box obstacle and exact shape of a world object's geometry.
pub fn object_obstacle(
    world_from_object: &Iso3,
    geometry: &Geometry,
) -> (BoxObstacle, Iso3, parry3d_f64::shape::SharedShape) {
    let (half, h) = match *geometry {
        Geometry::Box { size_m } => (size_m * 0.5, size_m.z),
        Geometry::Cylinder { radius_m, height_m } => {
            (Vector3::new(radius_m, radius_m, height_m * 0.5), height_m)
        }
    };
    let world_from_box = world_from_object * Iso3::translation(0.0, 0.0, h * 0.5);
    let (object_from_parry, shape) = geometry.to_parry();
    (
        BoxObstacle {
            world_from_box,
            half_extents_m: half,
        },
        world_from_object * object_from_parry,
        shape,
    )
}

/// The bounding box of a mesh placed at `world_from_object` and its cover's boxes in that box's
/// frame, as the map takes them ([`CSpaceMap::add_obstacle_parts`]).
pub fn mesh_obstacle(
    world_from_object: &Iso3,
    mesh: &Mesh,
) -> (BoxObstacle, std::sync::Arc<[BoxObstacle]>) {
    let (lo, hi) = mesh.aabb_m();
    let centre = nalgebra::center(&lo, &hi);
    let bound = BoxObstacle {
        world_from_box: world_from_object * Iso3::translation(centre.x, centre.y, centre.z),
        half_extents_m: (hi - lo) * 0.5,
    };
    let parts = mesh
        .cover()
        .iter()
        .map(|b| {
            let d = b.centre_m - centre;
            BoxObstacle {
                world_from_box: Iso3::translation(d.x, d.y, d.z),
                half_extents_m: b.half_extents_m,
            }
        })
        .collect();
    (bound, parts)
}

impl Scene {
    /// A scene for `robot` with an already loaded table for `arm`'s branch (no obstacles yet).
    pub fn new(robot: Robot, arm: ArmModel, table: Arc<OcmemTable>) -> Self {
        Self::with_branches(robot, vec![(arm, table)])
    }

    /// A scene serving several branches, each with its arm model and table; the first is
    /// the primary branch (see [`Scene::map`]). Panics on an empty list (an invariant of the
    /// caller: a scene serves at least one branch).
    pub fn with_branches(robot: Robot, spaces: Vec<(ArmModel, Arc<OcmemTable>)>) -> Self {
        assert!(!spaces.is_empty(), "a scene serves at least one branch");
        Self {
            robot,
            spaces: spaces
                .into_iter()
                .map(|(arm, table)| BranchSpace {
                    arm,
                    map: CSpaceMap::new(table, Iso3::identity()),
                })
                .collect(),
            planner: Planner::new(),
            exact: Vec::new(),
            fine: Arc::new(FineGrids::default()),
            fine_maps: FineMaps::default(),
            gripper_width_m: 0.0,
        }
    }

    /// The arm models of the branches a world's scene serves ([`World::branches`]), with the
    /// reasons of those that do not fit (a branch the joint limits never allow with the hand down). An error if the
    /// first branch does not fit.
    #[allow(clippy::type_complexity)]
    pub fn branch_arms(
        world: &World,
        cfg: &CSpaceConfig,
    ) -> Result<(Vec<ArmModel>, Vec<(KinematicState, ArmModelError)>), SceneError> {
        let wanted = world.branches().to_vec();
        let mut arms = Vec::new();
        let mut refused = Vec::new();
        for (i, b) in wanted.into_iter().enumerate() {
            match ArmModel::from_robot_branch(world.robot(), cfg.load, b) {
                Ok(arm) => arms.push(arm),
                Err(e) if i > 0 => refused.push((b, e)),
                Err(e) => return Err(e.into()),
            }
        }
        Ok((arms, refused))
    }

    /// The tables for `world`'s robot (one per branch served, loaded from the world's
    /// [`World::tables_dir`] or built and stored there) and a scene with every object of the world that has geometry as
    /// an obstacle.
    pub fn from_world(
        world: &World,
        cfg: &CSpaceConfig,
        progress: bool,
    ) -> Result<(Self, TableInfo), SceneError> {
        let robot = world.robot().clone();
        let (arms, _) = Self::branch_arms(world, cfg)?;
        let t = Instant::now();
        let mut spaces = Vec::with_capacity(arms.len());
        let mut loaded_all = true;
        let mut stats = None;
        for arm in arms {
            let spec = arm.default_grid(cfg.dr_m, cfg.dz_m, cfg.n_phi);
            let (table, loaded) = OcmemTable::load_or_build(
                &world.tables_dir(),
                &arm,
                spec,
                cfg.padding_m,
                progress,
            )?;
            loaded_all &= loaded;
            stats.get_or_insert_with(|| table.stats());
            spaces.push((arm, Arc::new(table)));
        }
        let seconds = t.elapsed().as_secs_f64();
        let tables = spaces.len();
        let mut scene = Self::with_branches(robot, spaces);
        scene.fine = Arc::new(FineGrids::new(Some(world.tables_dir())));
        for o in world.objects() {
            scene.add_world_object(o);
        }
        let stats = stats.unwrap_or_else(|| scene.spaces[0].map.table().stats());
        Ok((
            scene,
            TableInfo {
                loaded: loaded_all,
                seconds,
                stats,
                tables,
            },
        ))
    }

    /// Builds (or loads) only the primary branch's table of a world, for `wismo table build`.
    pub fn table_for_world(
        world: &World,
        cfg: &CSpaceConfig,
        progress: bool,
        rebuild: bool,
    ) -> Result<(Arc<OcmemTable>, TableInfo), SceneError> {
        let (arms, _) = Self::branch_arms(world, cfg)?;
        let arm = &arms[0];
        let spec = arm.default_grid(cfg.dr_m, cfg.dz_m, cfg.n_phi);
        let t = Instant::now();
        let (table, loaded) = if rebuild {
            let table = OcmemTable::build(arm, spec, cfg.padding_m, progress);
            table.save(&OcmemTable::cache_path(&world.tables_dir(), table.key()))?;
            (table, false)
        } else {
            OcmemTable::load_or_build(&world.tables_dir(), arm, spec, cfg.padding_m, progress)?
        };
        let seconds = t.elapsed().as_secs_f64();
        let stats = table.stats();
        Ok((
            Arc::new(table),
            TableInfo {
                loaded,
                seconds,
                stats,
                tables: 1,
            },
        ))
    }

    /// Adds (or replaces) an object with geometry as an obstacle.
    pub fn add_object(&mut self, name: &str, world_from_object: &Iso3, geometry: &Geometry) {
        self.fine_maps.clear();
        let (b, world_from_shape, shape) = object_obstacle(world_from_object, geometry);
        for s in &mut self.spaces {
            s.map.add_obstacle(name, b);
        }
        self.exact.retain(|o| o.name != name);
        self.exact.push(ExactObstacle {
            name: name.to_owned(),
            world_from_shape,
            shape,
        });
    }

    /// Adds (or replaces) a world object with its modelled pose: its mesh
    /// ([`Scene::add_mesh`]) if it has one, else its geometry ([`Scene::add_object`]); false
    /// for an object without either (a hole, a thread).
    pub fn add_world_object(&mut self, object: &Object) -> bool {
        match (&object.mesh, &object.geometry) {
            (Some(mesh), _) => self.add_mesh(&object.name, &object.world_from_object, mesh),
            (None, Some(g)) => self.add_object(&object.name, &object.world_from_object, g),
            (None, None) => return false,
        }
        true
    }

    /// Adds (or replaces) a mesh object: every branch's map gets the workspace cells of the
    /// mesh's cover (boxes containing its solid, [`Mesh::cover`]), the exact check its exact
    /// shape ([`Mesh::exact_shape`], which contains the solid too). [`Scene::move_obstacle`]
    /// takes the pose of the mesh's bounding box ([`mesh_obstacle`]).
    pub fn add_mesh(&mut self, name: &str, world_from_object: &Iso3, mesh: &Mesh) {
        self.fine_maps.clear();
        let (bound, parts) = mesh_obstacle(world_from_object, mesh);
        for s in &mut self.spaces {
            s.map.add_obstacle_parts(name, bound, parts.clone());
        }
        self.exact.retain(|o| o.name != name);
        self.exact.push(ExactObstacle {
            name: name.to_owned(),
            world_from_shape: *world_from_object,
            shape: mesh.exact_shape().clone(),
        });
    }

    /// Adds (or replaces) a box obstacle given by its centre pose and half extents.
    pub fn add_box(&mut self, name: &str, obstacle: BoxObstacle) {
        self.fine_maps.clear();
        for s in &mut self.spaces {
            s.map.add_obstacle(name, obstacle);
        }
        self.exact.retain(|o| o.name != name);
        let h = obstacle.half_extents_m;
        self.exact.push(ExactObstacle {
            name: name.to_owned(),
            world_from_shape: obstacle.world_from_box,
            shape: parry3d_f64::shape::SharedShape::cuboid(h.x, h.y, h.z),
        });
    }

    /// Moves an obstacle; false if unknown.
    pub fn move_obstacle(&mut self, name: &str, world_from_box: Iso3) -> bool {
        self.fine_maps.clear();
        let Some(old) = self.spaces[0].map.obstacle(name).copied() else {
            return false;
        };
        let delta = world_from_box * old.world_from_box.inverse();
        for s in &mut self.spaces {
            s.map.move_obstacle(name, world_from_box);
        }
        for o in self.exact.iter_mut().filter(|o| o.name == name) {
            o.world_from_shape = delta * o.world_from_shape;
        }
        true
    }

    /// Removes an obstacle (e.g. the object about to be gripped); false if unknown.
    pub fn remove_obstacle(&mut self, name: &str) -> bool {
        self.fine_maps.clear();
        self.exact.retain(|o| o.name != name);
        let mut known = false;
        for s in &mut self.spaces {
            known |= s.map.remove_obstacle(name);
        }
        known
    }

    /// Whether an obstacle of that name is in the scene.
    pub fn contains_obstacle(&self, name: &str) -> bool {
        self.spaces[0].map.obstacle(name).is_some()
    }

    /// The obstacles' names, sorted.
    pub fn obstacle_names(&self) -> Vec<&str> {
        let mut names: Vec<&str> = self.exact.iter().map(|o| o.name.as_str()).collect();
        names.sort_unstable();
        names
    }

    /// The robot.
    pub fn robot(&self) -> &Robot {
        &self.robot
    }

    /// The planar arm model behind the primary branch's table.
    pub fn arm(&self) -> &ArmModel {
        &self.spaces[0].arm
    }

    /// The primary branch's c-space map.
    pub fn map(&self) -> &CSpaceMap {
        &self.spaces[0].map
    }

    /// The branches this scene serves, the primary first.
    pub fn branches(&self) -> Vec<KinematicState> {
        self.spaces.iter().map(|s| s.arm.branch).collect()
    }

    /// The arm model of a branch, if served.
    pub fn arm_of(&self, branch: KinematicState) -> Option<&ArmModel> {
        self.space(branch).map(|s| &s.arm)
    }

    /// The c-space map of a branch, if served.
    pub fn map_of(&self, branch: KinematicState) -> Option<&CSpaceMap> {
        self.space(branch).map(|s| &s.map)
    }

    pub(super) fn space(&self, branch: KinematicState) -> Option<&BranchSpace> {
        self.spaces.iter().find(|s| s.arm.branch == branch)
    }

    /// The planner (its scratch holds MINPOT's last distance field).
    pub fn planner(&self) -> &Planner {
        &self.planner
    }

    /// The exact obstacles.
    pub fn exact_obstacles(&self) -> &[ExactObstacle] {
        &self.exact
    }

    /// The grid.
    pub fn spec(&self) -> &GridSpec {
        self.map().table().spec()
    }

    /// The c-space cell of a wrist centre (world frame).
    pub fn cell_of(&self, wrist_in_world: &Point3) -> Option<CCell> {
        self.spec().ccell_at(Cyl::from_xyz([
            wrist_in_world.x,
            wrist_in_world.y,
            wrist_in_world.z,
        ]))
    }

    /// Why a wrist position's cell is forbidden on the primary branch, or `None` if it is free.
    pub fn why_forbidden(&self, wrist_in_world: &Point3) -> Option<Forbidden> {
        match self.cell_of(wrist_in_world) {
            None => Some(Forbidden::OutsideGrid),
            Some(c) => self.map().explain(c),
        }
    }

    /// Why a wrist position's cell is forbidden on `branch` (not served: outside), or `None`.
    pub fn why_forbidden_on(
        &self,
        wrist_in_world: &Point3,
        branch: KinematicState,
    ) -> Option<Forbidden> {
        let map = self.map_of(branch)?;
        match map.table().spec().ccell_at(Cyl::from_xyz([
            wrist_in_world.x,
            wrist_in_world.y,
            wrist_in_world.z,
        ])) {
            None => Some(Forbidden::OutsideGrid),
            Some(c) => map.explain(c),
        }
    }
}
