//! A robot, its c-space and the world's exact obstacles together: what the action level, the CLI
//! and the server call.

use std::path::Path;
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
use crate::grid::{CCell, Cyl, GridSpec};
use crate::map::CSpaceMap;
use crate::motion::{JointTrajectory, MotionError, MotionOptions, Waypoint};
use crate::obstacle::BoxObstacle;
use crate::obstacle::ExactObstacle;
use crate::plan::{CellPath, Forbidden, PlanError, Planner, PlannerKind};
use crate::robot_arm::{ArmModelError, Load};
use crate::table::{OcmemTable, TableError, TableStats};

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
struct BranchSpace {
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

    /// The tables for `world`'s robot (one per branch served, loaded from `<world>/cache/` or
    /// built and stored there) and a scene with every object of the world that has geometry as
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
            let (table, loaded) =
                OcmemTable::load_or_build(world.dir(), &arm, spec, cfg.padding_m, progress)?;
            loaded_all &= loaded;
            stats.get_or_insert_with(|| table.stats());
            spaces.push((arm, Arc::new(table)));
        }
        let seconds = t.elapsed().as_secs_f64();
        let tables = spaces.len();
        let mut scene = Self::with_branches(robot, spaces);
        scene.fine = Arc::new(FineGrids::new(Some(world.dir().to_path_buf())));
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
            table.save(&OcmemTable::cache_path(world.dir(), table.key()))?;
            (table, false)
        } else {
            OcmemTable::load_or_build(world.dir(), arm, spec, cfg.padding_m, progress)?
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

    /// Cache directory of a world's tables ([`OcmemTable::cache_dir`]).
    pub fn cache_dir(world_dir: &Path) -> std::path::PathBuf {
        OcmemTable::cache_dir(world_dir)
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

    fn space(&self, branch: KinematicState) -> Option<&BranchSpace> {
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

    /// Plans a gross motion between two tool poses (hand pointing down, any yaw) on the
    /// primary branch, with the scene's own planner scratch.
    pub fn plan_tool(
        &mut self,
        from: &Iso3,
        to: &Iso3,
        kind: PlannerKind,
    ) -> Result<MotionPlan, SceneError> {
        self.with_own_planner(|scene, planner| scene.plan_tool_with(planner, from, to, kind))
    }

    /// Plans a gross motion between two tool poses on one branch, with the scene's own planner
    /// scratch.
    pub fn plan_tool_on(
        &mut self,
        from: &Iso3,
        to: &Iso3,
        kind: PlannerKind,
        branch: KinematicState,
    ) -> Result<MotionPlan, SceneError> {
        self.with_own_planner(|scene, planner| {
            scene.plan_tool_on_with(planner, from, to, kind, branch)
        })
    }

    /// Plans a gross motion between two wrist-centre positions (world frame) on `opts.branch`,
    /// with the scene's own planner scratch.
    pub fn plan_wrist(
        &mut self,
        from: &Point3,
        to: &Point3,
        kind: PlannerKind,
        opts: &MotionOptions,
    ) -> Result<MotionPlan, SceneError> {
        self.with_own_planner(|scene, planner| scene.plan_wrist_with(planner, from, to, kind, opts))
    }

    /// Plans a gross motion from `q_from` to the tool pose `to`, changing branch where needed
    /// ([`Scene::plan_gross_with`]), with the scene's own planner scratch.
    pub fn plan_gross(
        &mut self,
        q_from: &Joints,
        to: &Iso3,
        kind: PlannerKind,
    ) -> Result<GrossPlan, SceneError> {
        self.with_own_planner(|scene, planner| scene.plan_gross_with(planner, q_from, to, kind))
    }

    /// Runs `f` with the scene's own planner scratch lent out (so `f` reads the scene only).
    fn with_own_planner<T>(&mut self, f: impl FnOnce(&Self, &mut Planner) -> T) -> T {
        let mut planner = std::mem::take(&mut self.planner);
        let out = f(self, &mut planner);
        self.planner = planner;
        out
    }

    /// [`Scene::plan_tool`] reading the scene only, with the caller's planner scratch (one per
    /// thread or request), so one shared scene serves concurrent planners.
    pub fn plan_tool_with(
        &self,
        planner: &mut Planner,
        from: &Iso3,
        to: &Iso3,
        kind: PlannerKind,
    ) -> Result<MotionPlan, SceneError> {
        let branch = self.spaces[0].arm.branch;
        self.plan_tool_on_with(planner, from, to, kind, branch)
    }

    /// [`Scene::plan_tool_on`] reading the scene only, with the caller's planner scratch.
    pub fn plan_tool_on_with(
        &self,
        planner: &mut Planner,
        from: &Iso3,
        to: &Iso3,
        kind: PlannerKind,
        branch: KinematicState,
    ) -> Result<MotionPlan, SceneError> {
        let wa = self.robot.wrist_for_tool(from);
        let wb = self.robot.wrist_for_tool(to);
        let opts = MotionOptions {
            yaw_offset_rad: (yaw_offset(from, &wa), yaw_offset(to, &wb)),
            branch,
            ..MotionOptions::default()
        };
        self.plan_wrist_with(planner, &wa, &wb, kind, &opts)
    }

    /// [`Scene::plan_wrist`] reading the scene only, with the caller's planner scratch.
    ///
    /// Refuses only what is infeasible: an end whose cell is forbidden but which is exactly free
    /// is left (or entered) by an exactly checked motion of at most [`crate::MAX_END_MOTION_M`]
    /// ([`MotionPlan::escape`],
    /// [`MotionPlan::approach`]); when the requested planner finds nothing, the optimal planner
    /// tries the same grid, then a grid of half the cell size ([`MotionPlan::attempts`] says
    /// why each failed); the error says what closed the way ([`SceneError::Refused`]) or which
    /// end is exactly in collision or out of reach.
    pub fn plan_wrist_with(
        &self,
        planner: &mut Planner,
        from: &Point3,
        to: &Point3,
        kind: PlannerKind,
        opts: &MotionOptions,
    ) -> Result<MotionPlan, SceneError> {
        let index = self.branch_index(opts.branch)?;
        self.plan_wrist_complete(planner, index, from, to, kind, opts, true)
    }

    /// The index of `branch`'s space, or the error that the scene does not serve it.
    fn branch_index(&self, branch: KinematicState) -> Result<usize, SceneError> {
        self.spaces
            .iter()
            .position(|s| s.arm.branch == branch)
            .ok_or(SceneError::BranchNotServed { branch })
    }

    /// [`Scene::plan_wrist_with`] on the branch's own grid only (no finer grid, straight end
    /// motions only): for the many candidate motions of a change of branch, where the finer
    /// grid's and the lattice search's cost would multiply.
    fn plan_wrist_coarse(
        &self,
        planner: &mut Planner,
        from: &Point3,
        to: &Point3,
        kind: PlannerKind,
        opts: &MotionOptions,
    ) -> Result<MotionPlan, SceneError> {
        let index = self.branch_index(opts.branch)?;
        self.plan_wrist_complete(planner, index, from, to, kind, opts, false)
    }

    /// The arm model and map of the branch at `index`.
    pub(crate) fn space_at(&self, index: usize) -> (&ArmModel, &CSpaceMap) {
        let s = &self.spaces[index];
        (&s.arm, &s.map)
    }

    /// The finer grid of `branch`, on which the planner falls back when the branch's own grid
    /// is closed, if the branch is served.
    pub fn fine_grid_of(&self, branch: KinematicState) -> Option<GridSpec> {
        self.map_of(branch).map(|m| m.table().finer_spec())
    }

    /// The map of `branch`'s finer grid with the scene's obstacles (what a fallback plans on),
    /// for checking a plan whose [`MotionPlan::grid`] is the finer one; `None` if the branch
    /// is not served.
    pub fn finer_map_of(&self, branch: KinematicState) -> Option<Result<CSpaceMap, SceneError>> {
        let index = self.spaces.iter().position(|s| s.arm.branch == branch)?;
        Some(self.finer_map_at(index).map(|m| (*m).clone()))
    }

    /// Loads (or builds and caches) the finer grids' tables of every branch now, rather than
    /// at the first fallback; returns whether all were loaded from the cache and the seconds
    /// it took.
    pub fn prepare_fine_grids(&self, progress: bool) -> Result<(bool, f64), SceneError> {
        let t = Instant::now();
        let mut loaded = true;
        for s in &self.spaces {
            let (_, how) = self.fine.table(&s.arm, s.map.table(), progress)?;
            loaded &= how.is_none_or(|(l, _)| l);
        }
        Ok((loaded, t.elapsed().as_secs_f64()))
    }

    /// Plans a gross motion from the arm's configuration `q_from` to the tool pose `to`,
    /// changing branch where the start's branch cannot get there.
    ///
    /// The start's branch is tried first. Otherwise each other served branch (in order of
    /// preference) that reaches the goal is tried, changing branch at the start, else at a
    /// wrist position free on both branches (nearest the start first): a joint-space motion
    /// checked against the exact geometry ([`check_free_motion`]), with c-space paths before
    /// and after it. The error is the start branch's own if nothing works. Reads the scene
    /// only, with the caller's planner scratch.
    pub fn plan_gross_with(
        &self,
        planner: &mut Planner,
        q_from: &Joints,
        to: &Iso3,
        kind: PlannerKind,
    ) -> Result<GrossPlan, SceneError> {
        let from = self.robot.tool_pose(q_from);
        let start_branch = kinematic_state(&self.robot, q_from);
        // The start's branch first; its plan is returned as planned (the exact report rides
        // along for the caller), and only a failure to plan tries another branch.
        let first_error = if self.space(start_branch).is_some() {
            match self.plan_from_configuration(planner, q_from, &from, to, kind, start_branch) {
                Ok(p) => {
                    return Ok(GrossPlan {
                        segments: vec![GrossSegment::Path(p)],
                    });
                }
                Err(e) => e,
            }
        } else {
            SceneError::BranchNotServed {
                branch: start_branch,
            }
        };
        // An arm in collision where it stands cannot move at all.
        if matches!(
            first_error,
            SceneError::InCollision {
                end: End::Start,
                ..
            }
        ) {
            return Err(first_error);
        }
        let start_stuck = matches!(
            first_error,
            SceneError::NoEscape {
                end: End::Start,
                ..
            }
        );
        let wb = self.robot.wrist_for_tool(to);
        let yaw_to = yaw_offset(to, &wb);
        for target in self.branches() {
            if target == start_branch || self.why_forbidden_on(&wb, target).is_some() {
                continue;
            }
            for (i, w_switch) in self
                .switch_candidates(&from, start_branch, target)
                .into_iter()
                .enumerate()
            {
                // A start that cannot be left on its own branch can still change branch where
                // it is (the first candidate), but not move elsewhere first.
                if i > 0 && start_stuck {
                    break;
                }
                if let Some(plan) = self.try_switch(
                    planner,
                    q_from,
                    &from,
                    start_branch,
                    target,
                    &w_switch,
                    to,
                    yaw_to,
                    kind,
                ) {
                    return Ok(plan);
                }
            }
        }
        Err(first_error)
    }

    /// Plans from the arm's configuration `q_from` (tool pose `from`) on its own branch so that
    /// the trajectory starts exactly there: the hand's yaw offset is taken modulo a half turn
    /// (the jaws are symmetric, and J6 stays away from its limits), unless that puts J6 half a
    /// turn from where it is; then the actual offset is used.
    fn plan_from_configuration(
        &self,
        planner: &mut Planner,
        q_from: &Joints,
        from: &Iso3,
        to: &Iso3,
        kind: PlannerKind,
        branch: KinematicState,
    ) -> Result<MotionPlan, SceneError> {
        let wa = self.robot.wrist_for_tool(from);
        let wb = self.robot.wrist_for_tool(to);
        let reduced = yaw_offset(from, &wa);
        let actual =
            wismo_robot::math::wrap_angle(wismo_robot::math::hand_yaw(from) - wa.y.atan2(wa.x));
        let starts_at_q = |p: &MotionPlan| {
            p.trajectory
                .q_rad
                .first()
                .is_some_and(|q| (0..6).all(|j| (q[j] - q_from[j]).abs() < 1e-6))
        };
        let mut first: Option<Result<MotionPlan, SceneError>> = None;
        let offsets = if (reduced - actual).abs() < 1e-9 {
            vec![reduced]
        } else {
            vec![reduced, actual]
        };
        for start_yaw in offsets {
            let opts = MotionOptions {
                yaw_offset_rad: (start_yaw, yaw_offset(to, &wb)),
                branch,
                ..MotionOptions::default()
            };
            match self.plan_wrist_with(planner, &wa, &wb, kind, &opts) {
                Ok(p) if starts_at_q(&p) => return Ok(p),
                // A plan that starts elsewhere: the other offset may start where the arm is;
                // if it cannot, this plan is the answer (as before the offsets were tried).
                Ok(p) => {
                    if first.is_none() {
                        first = Some(Ok(p));
                    }
                }
                // A refusal is the same for both offsets (the ends and the grid do not depend
                // on the hand's yaw); after a plan that starts elsewhere, that plan stands.
                Err(e) => {
                    return match first {
                        Some(Ok(p)) => Ok(self.turned_to_start(q_from, p)),
                        _ => Err(e),
                    };
                }
            }
        }
        match first {
            Some(Ok(p)) => Ok(self.turned_to_start(q_from, p)),
            _ => Err(SceneError::BranchNotServed { branch }),
        }
    }

    /// A plan whose first configuration has the hand a half turn from the arm's (the gripper
    /// is symmetric, so the plan took the other yaw) begins with the hand turned in place: a
    /// joint motion from `q_from`, exactly checked; if that turn is not free, the plan is
    /// returned as it is (its first configuration says where it starts).
    fn turned_to_start(&self, q_from: &Joints, mut plan: MotionPlan) -> MotionPlan {
        let Some(q0) = plan.trajectory.q_rad.first().copied() else {
            return plan;
        };
        let turn = joint_motion(&self.robot, q_from, &q0, 0.02);
        let report = check_free_motion(
            &self.robot,
            self.gripper_width_m,
            self.exact_obstacles(),
            self.arm().floor_z_m,
            &turn,
            0.01,
        );
        if !report.is_free() {
            return plan;
        }
        let Ok(trajectory) = crate::motion::concat(vec![turn, plan.trajectory.clone()]) else {
            return plan;
        };
        plan.exact = exact_check(
            &self.robot,
            self.gripper_width_m,
            self.exact_obstacles(),
            &trajectory,
            0.02,
        );
        plan.trajectory = trajectory;
        plan
    }

    /// Wrist positions at which to change from `a` to `b`: the start, then cells free on both
    /// branches by increasing distance from the start (at most a few dozen).
    fn switch_candidates(&self, from: &Iso3, a: KinematicState, b: KinematicState) -> Vec<Point3> {
        let start = self.robot.wrist_for_tool(from);
        let mut out = vec![start];
        let (Some(ma), Some(mb)) = (self.map_of(a), self.map_of(b)) else {
            return out;
        };
        let spec = *ma.table().spec();
        if spec != *mb.table().spec() {
            return out;
        }
        let mut free: Vec<(f64, Point3)> = Vec::new();
        // A coarse lattice of cells (every other index) keeps the search short.
        for z in (0..spec.n_z).step_by(2) {
            for r in (0..spec.n_r).step_by(2) {
                for phi in (0..spec.n_phi).step_by(usize::from((spec.n_phi / 36).max(1))) {
                    let c = CCell { r, phi, z };
                    if ma.explain(c).is_none() && mb.explain(c).is_none() {
                        let p = spec.centre(c).to_xyz();
                        let p = Point3::new(p[0], p[1], p[2]);
                        free.push(((p - start).norm(), p));
                    }
                }
            }
        }
        free.sort_by(|x, y| x.0.total_cmp(&y.0));
        out.extend(free.into_iter().take(24).map(|(_, p)| p));
        out
    }

    #[allow(clippy::too_many_arguments)]
    fn try_switch(
        &self,
        planner: &mut Planner,
        q_from: &Joints,
        from: &Iso3,
        a: KinematicState,
        b: KinematicState,
        w_switch: &Point3,
        to: &Iso3,
        yaw_to: f64,
        kind: PlannerKind,
    ) -> Option<GrossPlan> {
        let mut segments = Vec::new();
        let start_wrist = self.robot.wrist_for_tool(from);
        let at_start = (w_switch - start_wrist).norm() < 1e-9;
        // The hand keeps the start's yaw offset through the change.
        let yaw_from = yaw_offset(from, &start_wrist);
        let q_a = if at_start {
            *q_from
        } else {
            let opts = MotionOptions {
                yaw_offset_rad: (yaw_from, yaw_from),
                branch: a,
                ..MotionOptions::default()
            };
            let p = self
                .plan_wrist_coarse(planner, &start_wrist, w_switch, kind, &opts)
                .ok()?;
            if !p.exact.is_free() {
                return None;
            }
            let q = *p.trajectory.q_rad.last()?;
            segments.push(GrossSegment::Path(p));
            q
        };
        let phi = w_switch.y.atan2(w_switch.x);
        let rot = wismo_robot::math::hand_down(phi + yaw_from);
        let tool = Iso3::from_parts(
            (w_switch.coords - rot * self.robot.wrist_in_tool().coords).into(),
            rot,
        );
        let q_b = self.robot.ik_tool(&tool, b).ok()?;
        let change = joint_motion(&self.robot, &q_a, &q_b, 0.01);
        let exact = check_free_motion(
            &self.robot,
            self.gripper_width_m,
            &self.exact,
            self.spaces[0].arm.floor_z_m,
            &change,
            0.01,
        );
        if !exact.is_free() {
            return None;
        }
        let q_b = *change.q_rad.last()?;
        segments.push(GrossSegment::BranchChange(BranchChange {
            from: a,
            to: b,
            trajectory: change,
            exact,
        }));
        let wb = self.robot.wrist_for_tool(to);
        let opts = MotionOptions {
            yaw_offset_rad: (yaw_from, yaw_to),
            branch: b,
            ..MotionOptions::default()
        };
        let mut p = self
            .plan_wrist_coarse(planner, w_switch, &wb, kind, &opts)
            .ok()?;
        if !p.exact.is_free() {
            return None;
        }
        // The path starts where the change ended (the same wrist and hand; J6 may differ by
        // a whole turn, which the path keeps).
        let first = *p.trajectory.q_rad.first()?;
        if (0..6).any(|j| (first[j] - q_b[j]).abs() > 1e-6) {
            return None;
        }
        p.trajectory.q_rad[0] = q_b;
        segments.push(GrossSegment::Path(p));
        Some(GrossPlan { segments })
    }

    /// Exact check of any trajectory against the scene's obstacles.
    pub fn exact_check(&self, traj: &JointTrajectory) -> ExactReport {
        exact_check(&self.robot, self.gripper_width_m, &self.exact, traj, 0.02)
    }
}

/// A two-jaw gripper is symmetric under a half turn about its axis, so a position's yaw is taken
/// modulo π: the offset from φ then stays within ±π/2 and J6 far from its limits.
fn yaw_offset(t: &Iso3, w: &Point3) -> f64 {
    let off = wismo_robot::math::wrap_angle(wismo_robot::math::hand_yaw(t) - w.y.atan2(w.x));
    let half = std::f64::consts::FRAC_PI_2;
    if off > half {
        off - std::f64::consts::PI
    } else if off <= -half {
        off + std::f64::consts::PI
    } else {
        off
    }
}

/// A signed distance in words.
fn depth(distance_m: f64) -> String {
    if distance_m < 0.0 {
        format!("{:.1} mm deep", -distance_m * 1000.0)
    } else {
        "touching".into()
    }
}
