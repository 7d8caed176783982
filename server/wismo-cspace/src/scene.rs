//! A robot, its c-space and the world's exact obstacles together: what the action level, the CLI
//! and the server call.

use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

use nalgebra::Vector3;
use wismo_robot::{Geometry, Iso3, Point3, Robot, World};

use crate::arm::ArmModel;
use crate::exact::{ExactObstacle, ExactReport, exact_check};
use crate::grid::{CCell, Cyl, GridSpec};
use crate::map::CSpaceMap;
use crate::motion::{
    JointTrajectory, MotionError, MotionOptions, Waypoint, smooth_path, trajectory,
};
use crate::obstacle::BoxObstacle;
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
    /// Size figures.
    pub stats: TableStats,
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
}

/// A robot with its c-space map and the world's exact obstacles, kept in step.
///
/// # Holding one scene per world (what a server does)
///
/// Build it once with [`Scene::from_world`] (the table comes from the world's cache; the static
/// mask and one layer per object are computed here), then keep it and change only what changes:
///
/// - a table box or a radar report appears: [`Scene::add_box`] (same name again = replace);
///   it moves: [`Scene::move_obstacle`]; it goes: [`Scene::remove_obstacle`];
/// - an object is picked up: [`Scene::remove_obstacle`] with its name (it travels with the hand;
///   plan with the loaded scene of that load); put down: [`Scene::add_object`] with its new pose;
/// - each update re-maps one obstacle's layer (tens of µs) and never touches the others.
///
/// Planning and the exact check only read the scene: [`Scene::plan_tool_with`] and
/// [`Scene::plan_wrist_with`] take the caller's own [`Planner`] scratch, so many requests can
/// plan against one scene at once (e.g. behind a `RwLock`, updates taking the write lock).
/// A session whose world diverges from the shared one (objects it moved) can fork the scene with
/// `clone()`: the OCMEM table is shared (`Arc`), the map's layers and exact shapes are copied.
#[derive(Clone)]
pub struct Scene {
    robot: Robot,
    arm: ArmModel,
    map: CSpaceMap,
    planner: Planner,
    exact: Vec<ExactObstacle>,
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

impl Scene {
    /// A scene for `robot` with an already loaded table (no obstacles yet).
    pub fn new(robot: Robot, arm: ArmModel, table: Arc<OcmemTable>) -> Self {
        let map = CSpaceMap::new(table, Iso3::identity());
        Self {
            robot,
            arm,
            map,
            planner: Planner::new(),
            exact: Vec::new(),
            gripper_width_m: 0.0,
        }
    }

    /// The table for `world`'s robot (loaded from `<world>/cache/` or built and stored there) and a
    /// scene with every object of the world that has geometry as an obstacle.
    pub fn from_world(
        world: &World,
        cfg: &CSpaceConfig,
        progress: bool,
    ) -> Result<(Self, TableInfo), SceneError> {
        let robot = world.robot().clone();
        let arm = ArmModel::from_robot(&robot, cfg.load)?;
        let spec = arm.default_grid(cfg.dr_m, cfg.dz_m, cfg.n_phi);
        let t = Instant::now();
        let (table, loaded) =
            OcmemTable::load_or_build(world.dir(), &arm, spec, cfg.padding_m, progress)?;
        let seconds = t.elapsed().as_secs_f64();
        let stats = table.stats();
        let mut scene = Self::new(robot, arm, Arc::new(table));
        for o in world.objects() {
            if let Some(g) = &o.geometry {
                scene.add_object(&o.name, &o.world_from_object, g);
            }
        }
        Ok((
            scene,
            TableInfo {
                loaded,
                seconds,
                stats,
            },
        ))
    }

    /// Builds (or loads) only the table of a world, for `wismo table build`.
    pub fn table_for_world(
        world: &World,
        cfg: &CSpaceConfig,
        progress: bool,
        rebuild: bool,
    ) -> Result<(Arc<OcmemTable>, TableInfo), SceneError> {
        let arm = ArmModel::from_robot(world.robot(), cfg.load)?;
        let spec = arm.default_grid(cfg.dr_m, cfg.dz_m, cfg.n_phi);
        let t = Instant::now();
        let (table, loaded) = if rebuild {
            let table = OcmemTable::build(&arm, spec, cfg.padding_m, progress);
            table.save(&OcmemTable::cache_path(world.dir(), table.key()))?;
            (table, false)
        } else {
            OcmemTable::load_or_build(world.dir(), &arm, spec, cfg.padding_m, progress)?
        };
        let seconds = t.elapsed().as_secs_f64();
        let stats = table.stats();
        Ok((
            Arc::new(table),
            TableInfo {
                loaded,
                seconds,
                stats,
            },
        ))
    }

    /// Cache directory of a world's tables ([`OcmemTable::cache_dir`]).
    pub fn cache_dir(world_dir: &Path) -> std::path::PathBuf {
        OcmemTable::cache_dir(world_dir)
    }

    /// Adds (or replaces) an object with geometry as an obstacle.
    pub fn add_object(&mut self, name: &str, world_from_object: &Iso3, geometry: &Geometry) {
        let (b, world_from_shape, shape) = object_obstacle(world_from_object, geometry);
        self.map.add_obstacle(name, b);
        self.exact.retain(|o| o.name != name);
        self.exact.push(ExactObstacle {
            name: name.to_owned(),
            world_from_shape,
            shape,
        });
    }

    /// Adds (or replaces) a box obstacle given by its centre pose and half extents.
    pub fn add_box(&mut self, name: &str, obstacle: BoxObstacle) {
        self.map.add_obstacle(name, obstacle);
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
        let Some(old) = self.map.obstacle(name).copied() else {
            return false;
        };
        let delta = world_from_box * old.world_from_box.inverse();
        self.map.move_obstacle(name, world_from_box);
        for o in self.exact.iter_mut().filter(|o| o.name == name) {
            o.world_from_shape = delta * o.world_from_shape;
        }
        true
    }

    /// Removes an obstacle (e.g. the object about to be gripped); false if unknown.
    pub fn remove_obstacle(&mut self, name: &str) -> bool {
        self.exact.retain(|o| o.name != name);
        self.map.remove_obstacle(name)
    }

    /// Whether an obstacle of that name is in the scene.
    pub fn contains_obstacle(&self, name: &str) -> bool {
        self.map.obstacle(name).is_some()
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

    /// The planar arm model behind the table.
    pub fn arm(&self) -> &ArmModel {
        &self.arm
    }

    /// The c-space map.
    pub fn map(&self) -> &CSpaceMap {
        &self.map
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
        self.map.table().spec()
    }

    /// The c-space cell of a wrist centre (world frame).
    pub fn cell_of(&self, wrist_in_world: &Point3) -> Option<CCell> {
        self.spec().ccell_at(Cyl::from_xyz([
            wrist_in_world.x,
            wrist_in_world.y,
            wrist_in_world.z,
        ]))
    }

    /// Why a wrist position's cell is forbidden, or `None` if it is free.
    pub fn why_forbidden(&self, wrist_in_world: &Point3) -> Option<Forbidden> {
        match self.cell_of(wrist_in_world) {
            None => Some(Forbidden::OutsideGrid),
            Some(c) => self.map.explain(c),
        }
    }

    /// Plans a gross motion between two tool poses (hand pointing down, any yaw), with the
    /// scene's own planner scratch.
    pub fn plan_tool(
        &mut self,
        from: &Iso3,
        to: &Iso3,
        kind: PlannerKind,
    ) -> Result<MotionPlan, SceneError> {
        let mut planner = std::mem::take(&mut self.planner);
        let plan = self.plan_tool_with(&mut planner, from, to, kind);
        self.planner = planner;
        plan
    }

    /// Plans a gross motion between two wrist-centre positions (world frame), with the scene's
    /// own planner scratch.
    pub fn plan_wrist(
        &mut self,
        from: &Point3,
        to: &Point3,
        kind: PlannerKind,
        opts: &MotionOptions,
    ) -> Result<MotionPlan, SceneError> {
        let mut planner = std::mem::take(&mut self.planner);
        let plan = self.plan_wrist_with(&mut planner, from, to, kind, opts);
        self.planner = planner;
        plan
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
        let wa = self.robot.wrist_for_tool(from);
        let wb = self.robot.wrist_for_tool(to);
        // A two-jaw gripper is symmetric under a half turn about its axis, so a position's yaw is
        // taken modulo π: the offset from φ then stays within ±π/2 and J6 far from its limits.
        let yaw = |t: &Iso3, w: &Point3| {
            let off = wismo_robot::math::wrap_angle(t.rotation.euler_angles().2 - w.y.atan2(w.x));
            let half = std::f64::consts::FRAC_PI_2;
            if off > half {
                off - std::f64::consts::PI
            } else if off <= -half {
                off + std::f64::consts::PI
            } else {
                off
            }
        };
        let opts = MotionOptions {
            yaw_offset_rad: (yaw(from, &wa), yaw(to, &wb)),
            ..MotionOptions::default()
        };
        self.plan_wrist_with(planner, &wa, &wb, kind, &opts)
    }

    /// [`Scene::plan_wrist`] reading the scene only, with the caller's planner scratch.
    pub fn plan_wrist_with(
        &self,
        planner: &mut Planner,
        from: &Point3,
        to: &Point3,
        kind: PlannerKind,
        opts: &MotionOptions,
    ) -> Result<MotionPlan, SceneError> {
        let outside = |what, p: &Point3| SceneError::OutsideGrid {
            what,
            x: p.x,
            y: p.y,
            z: p.z,
        };
        let start = self.cell_of(from).ok_or_else(|| outside("start", from))?;
        let goal = self.cell_of(to).ok_or_else(|| outside("goal", to))?;
        let t0 = Instant::now();
        let path = planner.plan(kind, &self.map, start, goal)?;
        let t1 = Instant::now();
        let cyl = |p: &Point3| Cyl::from_xyz([p.x, p.y, p.z]);
        let waypoints = smooth_path(&self.map, &path.cells, cyl(from), cyl(to));
        let waypoint_length_m = waypoints
            .windows(2)
            .map(|w| dist(w[0].wrist, w[1].wrist))
            .sum();
        let t2 = Instant::now();
        let trajectory = trajectory(&self.robot, &waypoints, opts)?;
        let t3 = Instant::now();
        let exact = exact_check(
            &self.robot,
            self.gripper_width_m,
            &self.exact,
            &trajectory,
            0.02,
        );
        let t4 = Instant::now();
        let timings = PlanTimings {
            search_s: (t1 - t0).as_secs_f64(),
            smooth_s: (t2 - t1).as_secs_f64(),
            trajectory_s: (t3 - t2).as_secs_f64(),
            exact_s: (t4 - t3).as_secs_f64(),
        };
        Ok(MotionPlan {
            planner: kind,
            path,
            waypoints,
            waypoint_length_m,
            trajectory,
            exact,
            timings,
        })
    }

    /// Exact check of any trajectory against the scene's obstacles.
    pub fn exact_check(&self, traj: &JointTrajectory) -> ExactReport {
        exact_check(&self.robot, self.gripper_width_m, &self.exact, traj, 0.02)
    }
}

fn dist(a: Cyl, b: Cyl) -> f64 {
    let (p, q) = (a.to_xyz(), b.to_xyz());
    ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt()
}
