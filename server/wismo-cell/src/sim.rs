//! The simulated cell: a kinematic arm, a parallel-jaw gripper, contact forces from penetration
//! against the exact geometry, grip and slip physics, and fault injection.
//!
//! The cell keeps two worlds apart on purpose: the **actual** bodies (what is really there,
//! faults included) drive the sensors, while the path planner's c-space is built from the
//! **modelled** world and updated only by what the cell itself does (gripping and placing).

use parry3d_f64::query;
use parry3d_f64::shape::SharedShape;
use wismo_cspace::{
    ArmState, BoxObstacle, CSpaceConfig, Cyl, JointTrajectory, Load, Planner, PlannerKind, Scene,
    SceneError, SpliceGoal, SpliceOptions, brake_along, segment_free, splice,
};
use wismo_robot::math::rot_z;
use wismo_robot::{
    Geometry, Iso3, Joints, KinematicState, Point3, SharedMesh, Value, Vec3, World, kinematic_state,
};

use crate::radar::Radar;
use crate::table::{SharedTable, overlaps_arm};
use wismo_action::{
    Action, ActionLevel, ActionState, ArmedFault, Failure, FailureCause, FaultError, FaultKind,
    FaultRecord, FaultState, Located, PlannedPath, Replan, SensorBatch, SensorFunction,
};
use wismo_action::{RadarBox, RadarEvent, RadarReport};

mod jog;
mod scenes;

pub use scenes::{changed_objects, remap_edited, same_robot};

/// Settings of the simulated cell.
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

/// A deviation injected into the simulated cell, for tests and demonstrations.
#[derive(Clone, Debug, PartialEq)]
pub enum Fault {
    /// The object is not there at all.
    MissingObject {
        /// The object.
        object: String,
    },
    /// The object slips out of any grip (its surface is slippery).
    Slip {
        /// The object.
        object: String,
    },
    /// An unmodelled box stands in the cell (the planner does not know it).
    UnexpectedObstacle {
        /// A name for it.
        name: String,
        /// Pose of the box centre.
        world_from_box: Iso3,
        /// Half extents, metres.
        half_extents_m: Vec3,
    },
    /// The object stands elsewhere than modelled.
    Displaced {
        /// The object.
        object: String,
        /// Offset from the modelled position, world frame, metres.
        offset_m: Vec3,
    },
}

/// Errors setting up or changing the simulated cell.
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
}

/// A change users make to the actual cell: boxes dropped, moved and removed (the radar, not the
/// planner, then sees them).
#[derive(Clone, Debug, PartialEq)]
pub enum ObstacleChange {
    /// A box appears, axis-aligned, centred at `centre_m`.
    Drop {
        /// Its name.
        name: String,
        /// Edge lengths, metres.
        size_m: Vec3,
        /// Centre, world frame, metres.
        centre_m: Point3,
    },
    /// A dropped box is put elsewhere.
    Move {
        /// Its name.
        name: String,
        /// New centre, world frame, metres.
        centre_m: Point3,
    },
    /// A dropped box is taken away.
    Remove {
        /// Its name.
        name: String,
    },
}

/// A body as it really is in the cell.
#[derive(Clone, Debug)]
struct Body {
    name: String,
    world_from_object: Iso3,
    /// For a mesh object, the box about its z axis that contains the mesh.
    geometry: Geometry,
    /// A CAD part's mesh: its exact shape is the body's (contacts, checks, the c-space).
    mesh: Option<SharedMesh>,
    mass_kg: f64,
    movable: bool,
    slippery: bool,
    /// Unmodelled bodies are not in the planner's c-space.
    modelled: bool,
}

impl Body {
    fn parry(&self) -> (Iso3, SharedShape) {
        let (object_from_parry, shape) = self.local_parry();
        (self.world_from_object * object_from_parry, shape)
    }

    /// The parry shape in the object frame: the mesh's exact shape, else the geometry's.
    fn local_parry(&self) -> (Iso3, SharedShape) {
        match &self.mesh {
            Some(mesh) => (Iso3::identity(), mesh.exact_shape().clone()),
            None => self.geometry.to_parry(),
        }
    }

    fn radius_m(&self) -> f64 {
        match self.geometry {
            Geometry::Box { size_m } => 0.5 * size_m.x.max(size_m.y),
            Geometry::Cylinder { radius_m, .. } => radius_m,
        }
    }
}

/// A hole (a feature with `diameter_m` and `depth_m`) cut into the top of its parent body.
#[derive(Clone, Debug)]
struct Cavity {
    parent: String,
    /// Centre of the opening, on the parent's top face.
    opening: Point3,
    radius_m: f64,
    depth_m: f64,
}

/// A threaded hole (a feature with `depth_m` and no diameter): screws standing on it can be
/// driven in by up to its depth.
#[derive(Clone, Debug)]
struct ThreadSite {
    opening: Point3,
    depth_m: f64,
}

#[derive(Clone, Debug)]
struct Held {
    body: usize,
    tool_from_object: Iso3,
}

/// The simulated work cell behind the [`ActionLevel`] interface.
pub struct SimulatedCell {
    cfg: CellConfig,
    robot: wismo_robot::Robot,
    /// The planner's c-space without a load and with the world's load envelope.
    free_scene: Scene,
    /// One loaded c-space per kind of load: parts, and tools (which reach much further below
    /// the tool point); `load_kind[body]` says which a body uses.
    loaded_scenes: Vec<Scene>,
    load_kind: Vec<usize>,
    bodies: Vec<Body>,
    cavities: Vec<Cavity>,
    threads: Vec<ThreadSite>,
    q: Joints,
    width_m: f64,
    grip_force_n: f64,
    held: Option<Held>,
    time_s: f64,
    /// Boxes users dropped into the actual cell (never modelled).
    user: Vec<Body>,
    /// Changes scheduled for a simulated time, in order.
    scheduled: Vec<(f64, ObstacleChange)>,
    radar: Option<Radar>,
    /// The planner for online replanning.
    replanner: Planner,
    /// The shared table this cell's unmodelled boxes come from, if attached.
    table: Option<Attached>,
    /// Called with every control step of a motion.
    tap: Option<MotionTap>,
    /// Called with every gross motion's plan and every online replan.
    plan_tap: Option<PlanTap>,
    /// Where the motion under way stands (none between motions), for the tap.
    progress: Option<MotionProgress>,
    /// Wall-clock and simulated time at the start of the current action (for pacing).
    paced_from: Option<(std::time::Instant, f64)>,
    /// Faults armed through [`ActionLevel::arm_fault`], in arming order.
    armed: Vec<FaultRecord>,
    /// The current grip slips whatever its force (an armed slip fault took effect).
    slip_now: bool,
    /// Why the current action failed, set where it fails (taken into its sensor batch).
    failure: Option<Failure>,
}

/// A [`SimulatedCell::set_tap`] callback.
type MotionTap = Box<dyn FnMut(&MotionSample) + Send>;

/// A [`SimulatedCell::set_plan_tap`] callback.
type PlanTap = Box<dyn FnMut(&PlannedMotion<'_>) + Send>;

/// A gross motion as planned, or an online replan, as a [`SimulatedCell::set_plan_tap`]
/// callback sees it: read-only views of the c-space and the planner right after planning (the
/// planner's distance field is this plan's), valid during the call only.
#[derive(Clone, Copy, Debug)]
pub struct PlannedMotion<'a> {
    /// Simulated time of the motion's start (or of the replan), seconds.
    pub time_s: f64,
    /// The target's symbolic name.
    pub target: &'a str,
    /// The c-space the path was planned in.
    pub map: &'a wismo_cspace::CSpaceMap,
    /// The planner that planned it.
    pub planner: &'a Planner,
    /// The cell path.
    pub path: &'a wismo_cspace::CellPath,
    /// The smoothed wrist-centre waypoints.
    pub waypoints: &'a [wismo_cspace::Waypoint],
    /// Time spent planning, seconds.
    pub planning_s: f64,
    /// Whether this replaces the rest of the motion under way.
    pub replan: bool,
}

/// One control step of a motion, as a [`SimulatedCell::set_tap`] callback sees it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MotionSample {
    /// Simulated time, seconds.
    pub time_s: f64,
    /// Joint angles, radians.
    pub joints: Joints,
    /// Gripper opening, metres.
    pub gripper_width_m: f64,
    /// Where the motion this step belongs to stands.
    pub progress: Option<MotionProgress>,
}

/// Where a gross or fine motion stands at one of its control steps: what a watcher needs for
/// the fraction done (`(time_s - started_s) / (end_s - started_s)`, 1 at the last step).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MotionProgress {
    /// Simulated time the motion started executing (after planning), seconds.
    pub started_s: f64,
    /// Simulated time the motion ends as it is planned now, seconds: an online replan or a
    /// safe stop moves it; a stop on contact ends the motion before it.
    pub end_s: f64,
    /// Online replans of the motion so far (a safe stop along the path counts as one).
    pub replans: usize,
}

/// A cell's link to a [`SharedTable`].
struct Attached {
    table: SharedTable,
    id: u64,
    /// The table version the cell's bodies reflect.
    seen: u64,
    /// The names of the boxes that came from the table.
    names: Vec<String>,
}

impl Drop for SimulatedCell {
    fn drop(&mut self) {
        if let Some(a) = &self.table {
            a.table.unregister_cell(a.id);
        }
    }
}

/// The envelope of the movable objects of one load kind when held at their grip position: a
/// box in the tool frame (tool z points down), so one loaded c-space serves every such load.
fn load_envelope(world: &World, tools: bool) -> Option<Load> {
    let mut lo = Vec3::repeat(f64::INFINITY);
    let mut hi = Vec3::repeat(f64::NEG_INFINITY);
    for o in world
        .objects()
        .iter()
        .filter(|o| !o.fixed && world.is_a(&o.name, "tool") == tools)
    {
        let Some(g) = o.geometry else { continue };
        let Some(grip) = world
            .positions_of(&o.name)
            .get("grip")
            .map(|p| p.offset_m.z)
        else {
            continue;
        };
        let radius = match g {
            Geometry::Box { size_m } => 0.5 * size_m.x.hypot(size_m.y),
            Geometry::Cylinder { radius_m, .. } => radius_m,
        };
        // In the tool frame z points down: the object's bottom is `grip` below the tool point.
        lo = lo.inf(&Vec3::new(-radius, -radius, grip - g.height_m()));
        hi = hi.sup(&Vec3::new(radius, radius, grip));
    }
    (lo.x.is_finite()).then(|| Load {
        centre_in_tool_m: (lo + hi) * 0.5,
        half_extents_m: (hi - lo) * 0.5,
    })
}

/// The planner's scenes of a cell in a world as modelled: without a load, and one per kind of
/// load (parts, tools). Built once, they can start many cells as clones
/// ([`SimulatedCell::with_scenes`]): the OCMEM tables are shared, the layers copied.
#[derive(Clone)]
pub struct CellScenes {
    world: String,
    cspace: CSpaceConfig,
    free: Scene,
    loaded: Vec<Scene>,
}

impl CellScenes {
    /// Builds the scenes of `world` with `cspace` (tables loaded from the world's cache, or
    /// built and stored there).
    pub fn for_world(world: &World, cspace: &CSpaceConfig) -> Result<CellScenes, CellError> {
        let (free, _) = Scene::from_world(world, cspace, false)?;
        let mut loaded = Vec::new();
        for tools in [false, true] {
            let loaded_cfg = CSpaceConfig {
                load: load_envelope(world, tools),
                ..*cspace
            };
            loaded.push(Scene::from_world(world, &loaded_cfg, false)?.0);
        }
        Ok(CellScenes {
            world: world.name().to_owned(),
            cspace: *cspace,
            free,
            loaded,
        })
    }
}

impl SimulatedCell {
    /// A cell with the world's objects where the model says, the arm at home, the gripper
    /// closed and empty. Builds (or loads from the world's cache) the planner's tables.
    pub fn new(world: &World, cfg: CellConfig) -> Result<SimulatedCell, CellError> {
        let scenes = CellScenes::for_world(world, &cfg.cspace)?;
        SimulatedCell::with_scenes(world, cfg, scenes)
    }

    /// [`SimulatedCell::new`] with the planner's scenes given (clones of ones built once for
    /// the world). Scenes of another world or c-space configuration are not taken: they are
    /// built for this one instead.
    pub fn with_scenes(
        world: &World,
        cfg: CellConfig,
        scenes: CellScenes,
    ) -> Result<SimulatedCell, CellError> {
        let scenes = if scenes.world == world.name() && scenes.cspace == cfg.cspace {
            scenes
        } else {
            CellScenes::for_world(world, &cfg.cspace)?
        };
        let CellScenes {
            free: free_scene,
            loaded: loaded_scenes,
            ..
        } = scenes;
        let mut bodies = Vec::new();
        let mut cavities = Vec::new();
        let mut threads = Vec::new();
        for o in world.objects() {
            let attrs = world.attributes_of(&o.name);
            let number = |k: &str| match attrs.get(k) {
                Some(Value::Number(n)) => Some(*n),
                _ => None,
            };
            match o.geometry {
                Some(geometry) => bodies.push(Body {
                    name: o.name.clone(),
                    world_from_object: o.world_from_object,
                    geometry,
                    mesh: o.mesh.clone(),
                    mass_kg: o.mass_kg,
                    movable: !o.fixed,
                    slippery: false,
                    modelled: true,
                }),
                None => {
                    if let (None, Some(depth)) = (number("diameter_m"), number("depth_m")) {
                        threads.push(ThreadSite {
                            opening: o.world_from_object * Point3::origin(),
                            depth_m: depth,
                        });
                    }
                    if let (Some(parent), Some(d), Some(depth)) =
                        (o.part_of.clone(), number("diameter_m"), number("depth_m"))
                    {
                        cavities.push(Cavity {
                            parent,
                            opening: o.world_from_object * Point3::origin(),
                            radius_m: d * 0.5,
                            depth_m: depth,
                        });
                    }
                }
            }
        }
        let load_kind = bodies
            .iter()
            .map(|b| usize::from(world.is_a(&b.name, "tool")))
            .collect();
        let robot = world.robot().clone();
        let q = world.home_joints();
        let cell = SimulatedCell {
            cfg,
            robot,
            free_scene,
            loaded_scenes,
            load_kind,
            bodies,
            cavities,
            threads,
            q,
            width_m: 0.0,
            grip_force_n: 0.0,
            held: None,
            time_s: 0.0,
            user: Vec::new(),
            scheduled: Vec::new(),
            radar: world
                .radar()
                .filter(|_| cfg.radar)
                .map(|r| Radar::new(r.clone())),
            replanner: Planner::new(),
            table: None,
            tap: None,
            plan_tap: None,
            progress: None,
            paced_from: None,
            armed: Vec::new(),
            slip_now: false,
            failure: None,
        };
        if let Some((name, depth)) = cell.deepest_contact(&cell.q.clone(), 0.0) {
            // The link that touches it, from the exact geometry the planner checks with.
            let scene = cell.scene();
            let link = wismo_cspace::configuration_clearance(
                scene.robot(),
                0.0,
                scene.exact_obstacles(),
                scene.arm().floor_z_m,
                &cell.q,
            )
            .nearest
            .filter(|n| n.1 == name)
            .map_or_else(String::new, |n| format!("{} ", n.0));
            return Err(CellError::Home(format!(
                "the arm at home touches `{name}`: {link}{:.1} mm deep",
                depth * 1000.0
            )));
        }
        Ok(cell)
    }

    /// Injects a fault into the actual cell (the planner's model is not told).
    pub fn inject(&mut self, fault: Fault) -> Result<(), CellError> {
        let find = |bodies: &[Body], name: &str| {
            bodies
                .iter()
                .position(|b| b.name == name)
                .ok_or_else(|| CellError::UnknownObject(name.into()))
        };
        match fault {
            Fault::MissingObject { object } => {
                let i = find(&self.bodies, &object)?;
                self.bodies.remove(i);
                self.load_kind.remove(i);
            }
            Fault::Slip { object } => {
                let i = find(&self.bodies, &object)?;
                self.bodies[i].slippery = true;
            }
            Fault::Displaced { object, offset_m } => {
                let i = find(&self.bodies, &object)?;
                let b = &mut self.bodies[i];
                b.world_from_object = Iso3::from_parts(
                    (b.world_from_object.translation.vector + offset_m).into(),
                    b.world_from_object.rotation,
                );
            }
            Fault::UnexpectedObstacle {
                name,
                world_from_box,
                half_extents_m,
            } => {
                let size_m = half_extents_m * 2.0;
                let world_from_object =
                    world_from_box * Iso3::translation(0.0, 0.0, -half_extents_m.z);
                self.bodies.push(Body {
                    name,
                    world_from_object,
                    geometry: Geometry::Box { size_m },
                    mesh: None,
                    mass_kg: 0.0,
                    movable: false,
                    slippery: false,
                    modelled: false,
                });
                self.load_kind.push(0);
            }
        }
        Ok(())
    }

    /// The actual bodies: name, geometry and pose (for snapshots and the viewer), dropped boxes
    /// last.
    pub fn bodies(&self) -> impl Iterator<Item = (&str, &Geometry, Iso3)> {
        self.bodies
            .iter()
            .chain(&self.user)
            .map(|b| (b.name.as_str(), &b.geometry, self.body_pose(b)))
    }

    /// Drops a box into the actual cell now (axis-aligned, centred at `centre_m`). Only the
    /// radar reports it to the planner. Refused if the name is taken, the size is not positive
    /// or the box would land on the arm.
    pub fn drop_obstacle(
        &mut self,
        name: &str,
        size_m: Vec3,
        centre_m: Point3,
    ) -> Result<(), CellError> {
        let bad = |reason: &str| CellError::BadObstacle {
            name: name.to_owned(),
            reason: reason.to_owned(),
        };
        if !size_m.iter().all(|x| x.is_finite() && *x > 0.0) {
            return Err(bad("sizes must be positive finite numbers"));
        }
        if !centre_m.iter().all(|x| x.is_finite()) {
            return Err(bad("the centre must be finite"));
        }
        let body = user_box(name, size_m, centre_m);
        if self.arm_overlaps(&body) {
            return Err(bad("it would land on the arm"));
        }
        self.apply(ObstacleChange::Drop {
            name: name.to_owned(),
            size_m,
            centre_m,
        })
    }

    /// Puts a dropped box elsewhere now; refused if unknown or if it would land on the arm.
    pub fn move_obstacle(&mut self, name: &str, centre_m: Point3) -> Result<(), CellError> {
        let Some(b) = self.user.iter().find(|b| b.name == name) else {
            return Err(CellError::UnknownObject(name.to_owned()));
        };
        let Geometry::Box { size_m } = b.geometry else {
            return Err(CellError::UnknownObject(name.to_owned()));
        };
        if !centre_m.iter().all(|x| x.is_finite()) {
            return Err(CellError::BadObstacle {
                name: name.to_owned(),
                reason: "the centre must be finite".into(),
            });
        }
        if self.arm_overlaps(&user_box(name, size_m, centre_m)) {
            return Err(CellError::BadObstacle {
                name: name.to_owned(),
                reason: "it would land on the arm".into(),
            });
        }
        self.apply(ObstacleChange::Move {
            name: name.to_owned(),
            centre_m,
        })
    }

    /// Takes a dropped box away now; refused if unknown.
    pub fn remove_obstacle(&mut self, name: &str) -> Result<(), CellError> {
        self.apply(ObstacleChange::Remove {
            name: name.to_owned(),
        })
    }

    /// The boxes users dropped: name, edge lengths and centre.
    pub fn dropped_obstacles(&self) -> impl Iterator<Item = (&str, Vec3, Point3)> {
        self.user.iter().filter_map(|b| match b.geometry {
            Geometry::Box { size_m } => Some((
                b.name.as_str(),
                size_m,
                b.world_from_object * Point3::new(0.0, 0.0, size_m.z * 0.5),
            )),
            Geometry::Cylinder { .. } => None,
        })
    }

    /// Schedules a change for simulated time `at_s` (applied at the first 10 ms step of a motion,
    /// or the start of an action, at or after it). For scripted scenarios and tests; the arm
    /// check of [`SimulatedCell::drop_obstacle`] is not made.
    pub fn schedule(&mut self, at_s: f64, change: ObstacleChange) {
        let i = self.scheduled.partition_point(|(t, _)| *t <= at_s);
        self.scheduled.insert(i, (at_s, change));
    }

    /// The radar, if the world has one and the configuration runs it.
    pub fn radar(&self) -> Option<&Radar> {
        self.radar.as_ref()
    }

    fn apply(&mut self, change: ObstacleChange) -> Result<(), CellError> {
        match change {
            ObstacleChange::Drop {
                name,
                size_m,
                centre_m,
            } => {
                if self.bodies.iter().chain(&self.user).any(|b| b.name == name) {
                    return Err(CellError::Duplicate(name));
                }
                self.user.push(user_box(&name, size_m, centre_m));
            }
            ObstacleChange::Move { name, centre_m } => {
                let b = self
                    .user
                    .iter_mut()
                    .find(|b| b.name == name)
                    .ok_or_else(|| CellError::UnknownObject(name.clone()))?;
                let h = b.geometry.height_m();
                b.world_from_object =
                    Iso3::translation(centre_m.x, centre_m.y, centre_m.z - 0.5 * h);
            }
            ObstacleChange::Remove { name } => {
                let i = self
                    .user
                    .iter()
                    .position(|b| b.name == name)
                    .ok_or_else(|| CellError::UnknownObject(name.clone()))?;
                self.user.remove(i);
            }
        }
        Ok(())
    }

    fn arm_overlaps(&self, body: &Body) -> bool {
        overlaps_arm(
            &self.robot,
            &self.q,
            self.width_m,
            &body.geometry,
            &body.world_from_object,
        )
    }

    /// Attaches the cell to a shared table: from now on its unmodelled boxes are the table's,
    /// brought up to date at the start of every action and every control step of a motion, and
    /// the cell publishes its arm there so that no box is put down on it.
    pub fn attach_table(&mut self, table: SharedTable) {
        if let Some(old) = self.table.take() {
            old.table.unregister_cell(old.id);
        }
        let id = table.register_cell();
        self.table = Some(Attached {
            table,
            id,
            seen: u64::MAX,
            names: Vec::new(),
        });
        self.sync_table();
    }

    /// Calls `tap` with every control step of every motion (e.g. to stream the arm to a
    /// viewer while it moves).
    pub fn set_tap(&mut self, tap: impl FnMut(&MotionSample) + Send + 'static) {
        self.tap = Some(Box::new(tap));
    }

    /// Calls `tap` with every gross motion's plan, at the motion's start, and every online
    /// replan (e.g. to show a viewer why the motion went where it went).
    pub fn set_plan_tap(&mut self, tap: impl FnMut(&PlannedMotion<'_>) + Send + 'static) {
        self.plan_tap = Some(Box::new(tap));
    }

    /// Tells the plan tap of a plan made in the active scene (`replan`: by the replanner).
    fn tell_plan(
        &mut self,
        target: &str,
        branch: KinematicState,
        path: &wismo_cspace::CellPath,
        waypoints: &[wismo_cspace::Waypoint],
        planning_s: f64,
        replan: bool,
    ) {
        let Some(mut tap) = self.plan_tap.take() else {
            return;
        };
        let scene = self.scene();
        tap(&PlannedMotion {
            time_s: self.time_s,
            target,
            map: scene.map_of(branch).unwrap_or_else(|| scene.map()),
            planner: if replan {
                &self.replanner
            } else {
                scene.planner()
            },
            path,
            waypoints,
            planning_s,
            replan,
        });
        self.plan_tap = Some(tap);
    }

    /// Brings the boxes that came from the table up to date with it, and publishes the arm.
    fn sync_table(&mut self) {
        let Some(a) = self.table.as_mut() else {
            return;
        };
        let Some((version, boxes)) = a.table.sync(a.id, self.q, self.width_m, a.seen) else {
            return;
        };
        a.seen = version;
        let gone: Vec<String> = a
            .names
            .iter()
            .filter(|n| !boxes.iter().any(|b| &b.name == *n))
            .cloned()
            .collect();
        self.user.retain(|b| !gone.contains(&b.name) || b.modelled);
        for b in &boxes {
            let body = user_box(&b.name, b.size_m, b.centre_m);
            match self.user.iter_mut().find(|u| u.name == b.name) {
                Some(u) => *u = body,
                // A name the cell already has (a modelled body) is not the table's to change.
                None if self.bodies.iter().any(|x| x.name == b.name) => {}
                None => self.user.push(body),
            }
        }
        a.names = boxes.into_iter().map(|b| b.name).collect();
    }

    /// After each control step: the tap sees it, and a paced cell waits for the wall clock.
    fn stepped(&mut self) {
        if let Some(tap) = self.tap.as_mut() {
            tap(&MotionSample {
                time_s: self.time_s,
                joints: self.q,
                gripper_width_m: self.width_m,
                progress: self.progress,
            });
        }
        self.wait_for_wall_clock();
    }

    /// A paced cell sleeps until the wall clock has caught up with the simulated time since
    /// the action began.
    fn wait_for_wall_clock(&mut self) {
        let (Some(factor), Some((wall0, sim0))) = (self.cfg.pace, self.paced_from) else {
            return;
        };
        if !(factor.is_finite() && factor > 0.0) {
            return;
        }
        let due = std::time::Duration::from_secs_f64(((self.time_s - sim0) / factor).max(0.0));
        if let Some(wait) = due.checked_sub(wall0.elapsed()) {
            std::thread::sleep(wait);
        }
    }

    /// Applies the scheduled changes that are due, and the table's.
    fn apply_due(&mut self) {
        self.sync_table();
        while self
            .scheduled
            .first()
            .is_some_and(|(t, _)| *t <= self.time_s + 1e-9)
        {
            let (_, change) = self.scheduled.remove(0);
            // A scripted change that does not apply (unknown name) changes nothing.
            let _ = self.apply(change);
        }
    }

    /// Scans with the radar if a scan is due and maps its report into every c-space: each
    /// track is one obstacle layer `radar:<track>`, added, moved or removed.
    fn radar_tick(&mut self) -> Option<RadarReport> {
        let radar = self.radar.as_mut()?;
        if !radar.due(self.time_s) {
            return None;
        }
        let seen: Vec<(String, RadarBox)> = self
            .bodies
            .iter()
            .chain(&self.user)
            .filter(|b| !b.modelled)
            .map(|b| {
                let (pose, shape) = b.parry();
                let aabb = shape.compute_aabb(&pose);
                (
                    b.name.clone(),
                    RadarBox {
                        min_m: aabb.mins,
                        max_m: aabb.maxs,
                    },
                )
            })
            .collect();
        let report = radar.scan(self.time_s, &seen);
        for e in &report.events {
            for scene in std::iter::once(&mut self.free_scene).chain(&mut self.loaded_scenes) {
                map_event(scene, e);
            }
        }
        Some(report)
    }

    /// Current joints.
    pub fn joints(&self) -> Joints {
        self.q
    }

    /// Current gripper opening, metres.
    pub fn gripper_width_m(&self) -> f64 {
        self.width_m
    }

    /// The held object, if any.
    pub fn holding(&self) -> Option<&str> {
        self.held
            .as_ref()
            .map(|h| self.bodies[h.body].name.as_str())
    }

    /// The robot.
    pub fn robot(&self) -> &wismo_robot::Robot {
        &self.robot
    }

    /// The planner's scene for the current load.
    pub fn scene(&self) -> &Scene {
        match &self.held {
            Some(h) => &self.loaded_scenes[self.load_kind.get(h.body).copied().unwrap_or(0)],
            None => &self.free_scene,
        }
    }

    fn body_pose(&self, b: &Body) -> Iso3 {
        match &self.held {
            Some(h) if self.bodies[h.body].name == b.name => {
                self.robot.tool_pose(&self.q) * h.tool_from_object
            }
            _ => b.world_from_object,
        }
    }

    /// The active scene, mutably.
    fn scene_mut(&mut self) -> &mut Scene {
        match &self.held {
            Some(h) => &mut self.loaded_scenes[self.load_kind.get(h.body).copied().unwrap_or(0)],
            None => &mut self.free_scene,
        }
    }

    fn tool(&self) -> Iso3 {
        self.robot.tool_pose(&self.q)
    }

    // -----------------------------------------------------------------------------------------
    // Contact.

    /// The wrist force and torque (about the tool point) at configuration `q`, the deepest
    /// contact and what it is with. Every robot primitive and the held object are tested against
    /// every other body; a held object inside a hole touches only the hole's bottom.
    fn wrench(&self, q: &Joints, width_m: f64) -> (Vec3, Vec3, Option<(String, f64)>) {
        let tool = self.robot.tool_pose(q);
        let tool_point = tool * Point3::origin();
        let mut force = Vec3::zeros();
        let mut torque = Vec3::zeros();
        let mut deepest: Option<(String, f64)> = None;
        let mut add = |name: &str, depth: f64, normal_on_robot: Vec3, at: Point3| {
            if depth <= 1e-6 {
                return;
            }
            let f = -normal_on_robot * (self.cfg.stiffness_n_per_m * depth);
            force += f;
            torque += (at - tool_point).cross(&f);
            if deepest.as_ref().is_none_or(|(_, d)| depth > *d) {
                deepest = Some((name.to_owned(), depth));
            }
        };
        let held_body = self.held.as_ref().map(|h| h.body);
        let placed = self.robot.placed_shapes(q, width_m);
        let robot_shapes: Vec<(Iso3, SharedShape)> = placed
            .iter()
            .map(|s| {
                let (shape_from_parry, p) = s.shape.to_parry();
                (s.world_from_shape * shape_from_parry, p)
            })
            .collect();
        for (bi, body) in self.bodies.iter().chain(&self.user).enumerate() {
            if Some(bi) == held_body {
                continue;
            }
            let (pose, shape) = body.parry();
            // The exact check's broad phase: a pair whose distance lower bound is positive is
            // apart, and a zero-prediction contact query reports nothing for it.
            let bound = wismo_cspace::ObstacleBound::from_parts(&pose, &shape);
            for ((rp, rs), s) in robot_shapes.iter().zip(&placed) {
                if bound.shape_lower_bound_m(&s.shape, &s.world_from_shape) > 0.0 {
                    continue;
                }
                if let Ok(Some(c)) = query::contact(rp, rs.as_ref(), &pose, shape.as_ref(), 0.0) {
                    add(&body.name, -c.dist, c.normal1.into_inner(), c.point1);
                }
            }
            if let Some(h) = &self.held {
                let held = &self.bodies[h.body];
                let held_pose = tool * h.tool_from_object;
                if let Some(cavity) = self.cavity_holding(held, &held_pose, &body.name) {
                    let bottom_z = held_pose.translation.vector.z;
                    let floor_z = cavity.opening.z - cavity.depth_m;
                    add(
                        &body.name,
                        floor_z - bottom_z,
                        -Vec3::z(),
                        held_pose * Point3::origin(),
                    );
                    continue;
                }
                let (object_from_parry, hs) = held.local_parry();
                let hp = held_pose * object_from_parry;
                if let Ok(Some(c)) = query::contact(&hp, hs.as_ref(), &pose, shape.as_ref(), 0.0) {
                    add(&body.name, -c.dist, c.normal1.into_inner(), c.point1);
                }
            }
        }
        (force, torque, deepest)
    }

    /// A hole of `parent` that the held object's axis is inside of, with room for it.
    fn cavity_holding(&self, held: &Body, held_pose: &Iso3, parent: &str) -> Option<&Cavity> {
        let axis = held_pose * Point3::origin();
        self.cavities.iter().find(|c| {
            c.parent == parent
                && (axis.xy() - c.opening.xy()).norm() + held.radius_m() <= c.radius_m + 1e-9
        })
    }

    fn deepest_contact(&self, q: &Joints, width_m: f64) -> Option<(String, f64)> {
        self.wrench(q, width_m).2
    }

    // -----------------------------------------------------------------------------------------
    // Actions.

    fn gross_motion(&mut self, target: &crate::Target) -> GrossOutcome {
        let width = self.width_m;
        // The radar's latest picture first, so the plan knows what already stands on the table.
        self.apply_due();
        let mut reports: Vec<RadarReport> = self
            .radar_tick()
            .into_iter()
            .filter(|r| !r.events.is_empty())
            .collect();
        let q_now = self.q;
        let scene = self.scene_mut();
        scene.gripper_width_m = width;
        // From the arm's own branch; a change of branch is planned where that branch cannot
        // get there.
        let plan = match scene.plan_gross(&q_now, &target.world_from_tool, PlannerKind::Minpot) {
            Ok(plan) => plan,
            Err(e) => {
                let reason = format!("no path to {}: {e}", target.name);
                self.failure = Some(Failure {
                    cause: scene_cause(&e),
                    reason: reason.clone(),
                });
                return GrossOutcome {
                    state: ActionState::Blocked { reason },
                    motion: Vec::new(),
                    planned: None,
                    reports,
                    replans: Vec::new(),
                };
            }
        };
        let paths: Vec<&wismo_cspace::MotionPlan> = plan
            .segments
            .iter()
            .filter_map(|s| match s {
                wismo_cspace::GrossSegment::Path(p) => Some(p),
                wismo_cspace::GrossSegment::BranchChange(_) => None,
            })
            .collect();
        let planned = PlannedPath {
            wrist_waypoints_m: plan.wrist_waypoints_m(),
            cells: paths.iter().map(|p| p.path.cells.len()).sum(),
            planning_s: paths
                .iter()
                .map(|p| p.timings.search_s + p.timings.smooth_s + p.timings.trajectory_s)
                .sum(),
            min_clearance_m: plan
                .segments
                .iter()
                .map(|s| match s {
                    wismo_cspace::GrossSegment::Path(p) => p.exact.min_clearance_m,
                    wismo_cspace::GrossSegment::BranchChange(c) => c.exact.min_clearance_m,
                })
                .fold(f64::INFINITY, f64::min),
            branches: plan.branches(),
            end_motions: paths
                .iter()
                .flat_map(|p| p.escape.iter().chain(p.approach.iter()))
                .map(|e| crate::PlannedEnd {
                    at_start: e.end == wismo_cspace::End::Start,
                    exact_wrist_m: e.exact_wrist_m,
                    cell_wrist_m: e.cell_wrist_m,
                    length_m: e.length_m,
                    min_clearance_m: e.min_clearance_m,
                    why_forbidden: e.forbidden.to_string(),
                })
                .collect(),
            planners: paths.iter().map(|p| p.answered_by()).collect(),
            fallbacks: paths
                .iter()
                .flat_map(|p| p.attempts.iter().map(|a| a.to_string()))
                .collect(),
        };
        // Each path segment's c-space for the recording, on its branch's map.
        for p in &paths {
            self.tell_plan(
                &target.name,
                p.branch,
                &p.path,
                &p.waypoints,
                p.timings.search_s + p.timings.smooth_s + p.timings.trajectory_s,
                false,
            );
        }
        let whole = plan.trajectory();
        let goal_wrist = self.robot.wrist_for_tool(&target.world_from_tool);
        let goal = SpliceGoal {
            wrist: goal_wrist,
            yaw_offset_rad: yaw_offset(&target.world_from_tool, &goal_wrist),
        };
        // Re-timed for the 100 Hz controller, so the limits hold on the steps it runs.
        let mut traj = self
            .cfg
            .splice
            .retime_for_control(&self.robot, &whole)
            .unwrap_or(whole);
        let mut replans = Vec::new();
        let mut stopping: Option<String> = None;
        // Tracks reported since the last replan, and whether a blocked path awaits a splice.
        let mut pending_tracks: Vec<String> = Vec::new();
        let mut deferred = false;
        // Execute at 100 Hz, watching the wrist force (an obstacle no sensor saw stops the arm)
        // and the radar: a report that blocks the rest of the path is answered by a new path
        // spliced in from the arm's current state, or by a safe stop along the current path.
        // While no splice can be made but one more step still leaves a stop that is exactly
        // free of the reported boxes, the arm goes on and the splice is tried again each step.
        // Steps of at most one control step, equal within each trajectory (no sliver at the
        // end); a splice is already sampled at the control step, so its samples are the steps.
        let control_s = self.cfg.splice.control_step_s;
        let step_of = |traj: &JointTrajectory| {
            let d = traj.duration_s();
            d / (d / control_s - 1e-9).ceil().max(1.0)
        };
        let mut dt = step_of(&traj);
        let mut t = 0.0;
        let mut motion = vec![(self.time_s, self.q)];
        let started_s = self.time_s;
        loop {
            let duration = traj.duration_s();
            if t >= duration - 1e-9 {
                break;
            }
            let t_next = (t + dt).min(duration);
            let q = traj.sample(t_next);
            let (f, _, with) = self.wrench(&q, width);
            self.q = q;
            self.time_s += t_next - t;
            t = t_next;
            motion.push((self.time_s, q));
            self.progress = Some(MotionProgress {
                started_s,
                end_s: self.time_s + (duration - t),
                replans: replans.len(),
            });
            self.stepped();
            if f.norm() > 1.0 {
                let with = with.map(|w| w.0);
                self.failure = Some(Failure {
                    cause: FailureCause::Contact,
                    reason: format!(
                        "the gross motion to {} stopped on contact with {} at {:.1} N",
                        target.name,
                        with.as_deref().unwrap_or("something"),
                        f.norm()
                    ),
                });
                let state = ActionState::StoppedOnContact {
                    force_n: f.norm(),
                    with,
                };
                return GrossOutcome {
                    state,
                    motion,
                    planned: Some(planned),
                    reports,
                    replans,
                };
            }
            self.apply_due();
            let mut fresh = false;
            if let Some(report) = self.radar_tick().filter(|r| !r.events.is_empty()) {
                for e in &report.events {
                    let track = event_track(e).to_owned();
                    if !pending_tracks.contains(&track) {
                        pending_tracks.push(track);
                    }
                }
                reports.push(report);
                fresh = true;
            }
            if stopping.is_some() || t >= traj.duration_s() - 1e-12 {
                continue;
            }
            // A fresh report, or a block whose splice was deferred, is looked at.
            if !fresh && !deferred {
                pending_tracks.clear();
                continue;
            }
            let Some(blocked_by) = self.remaining_blocked(&traj, t) else {
                deferred = false;
                pending_tracks.clear();
                continue;
            };
            // The arm's velocity is that of its last executed step: the splice's first step
            // must follow it within the acceleration limits.
            let (t_prev, q_prev) = motion[motion.len() - 2];
            let h = (self.time_s - t_prev).max(1e-9);
            let state = ArmState {
                q_rad: q,
                qdot_rad_s: std::array::from_fn(|j| (q[j] - q_prev[j]) / h),
            };
            // Without a load the cell can check a splice exactly, so it may leave and enter
            // the cells' conservative margins.
            let branch = kinematic_state(&self.robot, &q);
            let opts = SpliceOptions {
                exact_ends: self.held.is_none(),
                branch,
                ..self.cfg.splice
            };
            let robot = self.robot.clone();
            let replan_from = std::time::Instant::now();
            let mut replanner = std::mem::take(&mut self.replanner);
            let result = splice(
                &robot,
                self.scene().map_of(branch).unwrap_or(self.scene().map()),
                &mut replanner,
                PlannerKind::Minpot,
                &state,
                &goal,
                &opts,
            )
            .map_err(|e| e.to_string())
            .and_then(|sp| {
                if sp.exact_check_needed && !self.scene().exact_check(&sp.trajectory).is_free() {
                    Err("the new path leaves or enters an obstacle's margin and is not exactly free".to_owned())
                } else {
                    Ok(sp)
                }
            });
            self.replanner = replanner;
            match result {
                Ok(sp) => {
                    let replan_s = replan_from.elapsed().as_secs_f64();
                    self.tell_plan(
                        &target.name,
                        branch,
                        &sp.path,
                        &sp.waypoints,
                        replan_s,
                        true,
                    );
                    replans.push(Replan {
                        time_s: self.time_s,
                        tracks: std::mem::take(&mut pending_tracks),
                        blocked_by,
                        stopped: None,
                        wrist_waypoints_m: sp.waypoints.iter().map(|w| w.wrist.to_xyz()).collect(),
                    });
                    traj = sp.trajectory;
                    dt = step_of(&traj);
                    t = 0.0;
                    deferred = false;
                }
                Err(_) if self.stop_stays_free(&traj, t, t + dt, &opts) => {
                    // No splice from here, but one more step keeps a safe stop open (checked
                    // exactly against what the radar reported): go on and try again from there,
                    // where the arm may have left the obstacle's margin or have room to turn.
                    deferred = true;
                }
                Err(e) => {
                    let reason = format!(
                        "stopped safely at {:.2} s: {blocked_by} blocks the path to {} and no \
                         other path exists ({e})",
                        self.time_s, target.name
                    );
                    replans.push(Replan {
                        time_s: self.time_s,
                        tracks: std::mem::take(&mut pending_tracks),
                        blocked_by,
                        stopped: Some(reason.clone()),
                        wrist_waypoints_m: Vec::new(),
                    });
                    traj = brake_along(&robot, &traj, t, &opts);
                    dt = step_of(&traj);
                    t = 0.0;
                    stopping = Some(reason);
                }
            }
        }
        let state = match stopping {
            Some(reason) => {
                self.failure = Some(Failure {
                    cause: FailureCause::Planner,
                    reason: reason.clone(),
                });
                ActionState::Blocked { reason }
            }
            None => ActionState::Completed,
        };
        GrossOutcome {
            state,
            motion,
            planned: Some(planned),
            reports,
            replans,
        }
    }

    /// Whether going on along `traj` from `t_s` to `t_next_s` and then stopping along it
    /// ([`brake_along`]) stays free of every obstacle the active scene has, the radar's reported
    /// boxes included, by the exact check. Only without a load (the exact check does not model
    /// held objects).
    fn stop_stays_free(
        &self,
        traj: &JointTrajectory,
        t_s: f64,
        t_next_s: f64,
        opts: &SpliceOptions,
    ) -> bool {
        if self.held.is_some() || t_next_s >= traj.duration_s() {
            return false;
        }
        let stop = brake_along(&self.robot, traj, t_next_s, opts);
        let mut check = JointTrajectory::default();
        check.t_s.push(t_s);
        check.q_rad.push(traj.sample(t_s));
        for (ts, q) in traj.t_s.iter().zip(&traj.q_rad) {
            if *ts > t_s + 1e-9 && *ts < t_next_s - 1e-9 {
                check.t_s.push(*ts);
                check.q_rad.push(*q);
            }
        }
        for (ts, q) in stop.t_s.iter().zip(&stop.q_rad) {
            check.t_s.push(t_next_s + ts);
            check.q_rad.push(*q);
        }
        self.scene().exact_check(&check).is_free()
    }

    /// The first forbidden cell on the rest of `traj` after time `t` (in the active c-space),
    /// named by what forbids it.
    fn remaining_blocked(&self, traj: &JointTrajectory, t: f64) -> Option<String> {
        let k = traj.t_s.partition_point(|&s| s <= t);
        let q_now = traj.sample(t);
        let w = self.robot.wrist_centre(&q_now);
        let mut prev = Cyl::from_xyz([w.x, w.y, w.z]);
        let mut prev_q = q_now;
        // With one branch served every step is on it (the scene plans no change of branch).
        let single_branch = self.scene().branches().len() == 1;
        for (i, p) in traj.wrist_m.iter().enumerate().skip(k) {
            let mut c = Cyl::from_xyz(*p);
            c.phi_rad = prev.phi_rad + wismo_robot::math::wrap_angle(c.phi_rad - prev.phi_rad);
            let q = traj.q_rad.get(i).copied().unwrap_or(prev_q);
            // On one served branch the step is a c-space segment; a step of a change of
            // branch is a joint-space motion, checked against the exact obstacles instead.
            let branch = if single_branch {
                Some(self.scene().branches()[0])
            } else {
                let (ba, bb) = (
                    kinematic_state(&self.robot, &prev_q),
                    kinematic_state(&self.robot, &q),
                );
                (ba == bb && self.scene().map_of(ba).is_some()).then_some(ba)
            };
            let blocked = match branch.and_then(|b| self.scene().map_of(b)) {
                Some(map) => !segment_free(map, prev, c),
                None => {
                    let step = JointTrajectory {
                        t_s: vec![0.0, 1.0],
                        q_rad: vec![prev_q, q],
                        wrist_m: Vec::new(),
                    };
                    !self.scene().exact_check(&step).is_free()
                }
            };
            prev_q = q;
            if blocked {
                // Name what forbids the segment: the first forbidden point along it (the
                // waypoint itself may lie in a free cell beyond the blocked one), on the
                // branch the step is on (a change of branch: the primary branch's reason).
                let why = (1..=16)
                    .find_map(|i| {
                        let f = f64::from(i) / 16.0;
                        let [x, y, z] = Cyl {
                            r_m: prev.r_m + (c.r_m - prev.r_m) * f,
                            phi_rad: prev.phi_rad + (c.phi_rad - prev.phi_rad) * f,
                            z_m: prev.z_m + (c.z_m - prev.z_m) * f,
                        }
                        .to_xyz();
                        let point = Point3::new(x, y, z);
                        match branch {
                            Some(b) => self.scene().why_forbidden_on(&point, b),
                            None => self.scene().why_forbidden(&point),
                        }
                    })
                    .map_or_else(|| "an obstacle".to_owned(), |f| f.to_string());
                return Some(why);
            }
            prev = c;
        }
        None
    }

    fn fine_motion(
        &mut self,
        target: &crate::Target,
        guard: Option<crate::ForceGuard>,
    ) -> (ActionState, Vec<(f64, Joints)>) {
        let from = self.tool();
        let to = target.world_from_tool;
        let delta = to.translation.vector - from.translation.vector;
        let dist = delta.norm();
        let steps = ((dist / self.cfg.fine_step_m).ceil() as usize).max(1);
        let state = kinematic_state(&self.robot, &self.q);
        let t0 = self.time_s;
        let mut motion = vec![(t0, self.q)];
        for k in 1..=steps {
            let s = k as f64 / steps as f64;
            let pose = Iso3::from_parts(
                (from.translation.vector + delta * s).into(),
                from.rotation.slerp(&to.rotation, s),
            );
            let q = match self.robot.ik_tool(&pose, state) {
                Ok(q) => continuous(&self.q, q),
                Err(e) => {
                    let reason =
                        format!("fine motion to {} leaves the workspace: {e}", target.name);
                    self.failure = Some(Failure {
                        cause: match e {
                            wismo_robot::IkError::JointLimit { .. } => FailureCause::Limits,
                            _ => FailureCause::Ik,
                        },
                        reason: reason.clone(),
                    });
                    return if k == 1 {
                        (ActionState::Blocked { reason }, motion)
                    } else {
                        (ActionState::Failed { reason }, motion)
                    };
                }
            };
            let (f, _, with) = self.wrench(&q, self.width_m);
            self.q = q;
            self.time_s = t0 + dist * s / self.cfg.fine_speed_m_s;
            motion.push((self.time_s, q));
            self.apply_due();
            self.progress = Some(MotionProgress {
                started_s: t0,
                end_s: t0 + dist / self.cfg.fine_speed_m_s,
                replans: 0,
            });
            self.stepped();
            let limit = guard.map_or(self.cfg.safety_force_n, |g| g.max_force_n);
            if f.norm() >= limit {
                let with = with.map(|w| w.0);
                return if guard.is_some() {
                    (
                        ActionState::StoppedOnContact {
                            force_n: f.norm(),
                            with,
                        },
                        motion,
                    )
                } else {
                    let reason = format!(
                        "collision with {} at {:.0} N during an unguarded fine motion",
                        with.as_deref().unwrap_or("something"),
                        f.norm()
                    );
                    self.failure = Some(Failure {
                        cause: FailureCause::Contact,
                        reason: reason.clone(),
                    });
                    (ActionState::Failed { reason }, motion)
                };
            }
        }
        (ActionState::Completed, motion)
    }

    /// The movable body between the jaws, if any: its axis within the jaws' depth and its width
    /// within the opening, overlapping the jaws' height.
    fn body_between_jaws(&self) -> Option<usize> {
        let tool = self.tool();
        let tool_from_world = tool.inverse();
        self.bodies.iter().enumerate().position(|(i, b)| {
            if !b.movable || self.held.as_ref().is_some_and(|h| h.body == i) {
                return false;
            }
            let bottom = tool_from_world * (b.world_from_object * Point3::origin());
            let top = tool_from_world
                * (b.world_from_object * Point3::new(0.0, 0.0, b.geometry.height_m()));
            // Tool z points down; the jaws span z ∈ [-0.08, 0.02] in the tool frame.
            let (z_lo, z_hi) = (top.z.min(bottom.z), top.z.max(bottom.z));
            bottom.x.abs() < 0.015
                && bottom.y.abs() + b.radius_m() <= self.width_m * 0.5 + 1e-9
                && z_hi > -0.08
                && z_lo < 0.02
        })
    }

    fn grip(&mut self, force_n: f64) -> (ActionState, bool) {
        let gripper = self.robot.gripper().max_width_m;
        match self.body_between_jaws() {
            Some(i) => {
                let b = &self.bodies[i];
                let width = 2.0 * b.radius_m();
                let mu = if b.slippery || self.slip_now {
                    0.02
                } else {
                    self.cfg.friction
                };
                let holding_force = 2.0 * mu * force_n;
                let weight = b.mass_kg * 9.81;
                self.width_m = width.min(gripper);
                if holding_force < weight {
                    // The object slips out as soon as the arm lifts: it stays where it stands.
                    self.grip_force_n = force_n;
                    self.held = None;
                    return (ActionState::Completed, true);
                }
                self.grip_force_n = force_n;
                let tool_from_object = self.tool().inverse() * b.world_from_object;
                let name = b.name.clone();
                self.free_scene.remove_obstacle(&name);
                for scene in &mut self.loaded_scenes {
                    scene.remove_obstacle(&name);
                }
                self.held = Some(Held {
                    body: i,
                    tool_from_object,
                });
                (ActionState::Completed, false)
            }
            None => {
                self.width_m = 0.0;
                self.grip_force_n = 0.0;
                (ActionState::Completed, false)
            }
        }
    }

    fn open(&mut self) {
        self.width_m = self.robot.gripper().max_width_m;
        self.grip_force_n = 0.0;
        let Some(h) = self.held.take() else { return };
        let pose = self.robot.tool_pose(&self.q) * h.tool_from_object;
        let settled = self.settle(h.body, pose);
        let b = &mut self.bodies[h.body];
        b.world_from_object = settled;
        if b.modelled {
            let (name, geometry, mesh) = (b.name.clone(), b.geometry, b.mesh.clone());
            let scenes = std::iter::once(&mut self.free_scene).chain(&mut self.loaded_scenes);
            for scene in scenes {
                match &mesh {
                    Some(mesh) => scene.add_mesh(&name, &settled, mesh),
                    None => scene.add_object(&name, &settled, &geometry),
                }
            }
        }
    }

    /// Where a released body comes to rest: upright, on the highest surface below its footprint
    /// (or the bottom of a hole it is in), or the floor.
    fn settle(&self, body: usize, pose: Iso3) -> Iso3 {
        let b = &self.bodies[body];
        let centre = pose * Point3::origin();
        let r = b.radius_m();
        let mut rest_z: f64 = 0.0;
        for (i, other) in self.bodies.iter().chain(&self.user).enumerate() {
            if i == body {
                continue;
            }
            let (op, os) = other.parry();
            let aabb = os.compute_aabb(&op);
            let overlaps = centre.x + r > aabb.mins.x
                && centre.x - r < aabb.maxs.x
                && centre.y + r > aabb.mins.y
                && centre.y - r < aabb.maxs.y;
            if !overlaps {
                continue;
            }
            let mut top = aabb.maxs.z;
            if let Some(c) = self.cavity_holding(b, &pose, &other.name) {
                top = c.opening.z - c.depth_m;
            }
            // A support may be slightly above the released bottom: a guarded motion stops
            // after the object has pressed into it by a millimetre or so.
            if top <= centre.z + 0.005 {
                rest_z = rest_z.max(top);
            }
        }
        let yaw = pose.rotation.euler_angles().2;
        Iso3::from_parts(Vec3::new(centre.x, centre.y, rest_z).into(), rot_z(yaw))
    }

    fn screw(&mut self, turns: f64, max_torque_nm: f64) -> (ActionState, f64) {
        let Some(h) = &self.held else {
            return (
                ActionState::Failed {
                    reason: "no screwdriver in the gripper".into(),
                },
                0.0,
            );
        };
        // The tip is the held tool's bottom (its tool correction points there).
        let tool_pose = self.tool() * h.tool_from_object;
        let tip = tool_pose * Point3::origin();
        let screw = self.bodies.iter().position(|b| {
            let top = b.world_from_object * Point3::new(0.0, 0.0, b.geometry.height_m());
            b.movable && (top.xy() - tip.xy()).norm() < 0.003 && (top.z - tip.z).abs() < 0.006
        });
        let Some(si) = screw else {
            return (
                ActionState::Failed {
                    reason: "no screw head under the screwdriver tip".into(),
                },
                0.0,
            );
        };
        // A screw standing on a thread site moves between the site's surface (loose) and the
        // site's depth (seated); driving past the seat raises the torque to the limit.
        let here = self.bodies[si].world_from_object.translation.vector;
        let Some(site) = self
            .threads
            .iter()
            .find(|t| (t.opening.coords.xy() - here.xy()).norm() < 0.003)
        else {
            return (
                ActionState::Failed {
                    reason: "the screw is not on a thread".into(),
                },
                0.0,
            );
        };
        let (surface, seat) = (site.opening.z, site.opening.z - site.depth_m);
        let b = &mut self.bodies[si];
        let z = b.world_from_object.translation.vector.z;
        let new_z = (z - turns * self.cfg.screw_pitch_m).clamp(seat, surface);
        b.world_from_object.translation.vector.z = new_z;
        let turned = ((z - new_z) / self.cfg.screw_pitch_m).abs();
        self.time_s += turned * 0.25;
        let name = b.name.clone();
        // The arm follows the screw axially (the controller's compliance along the tool axis),
        // so the bit stays on the head without pressing into it.
        let tool = self.tool();
        let followed = Iso3::from_parts(
            (tool.translation.vector + Vec3::new(0.0, 0.0, new_z - z)).into(),
            tool.rotation,
        );
        if let Ok(q) = self
            .robot
            .ik_tool(&followed, kinematic_state(&self.robot, &self.q))
        {
            self.q = continuous(&self.q, q);
        }
        if turns > 0.0 && new_z <= seat + 1e-9 {
            (
                ActionState::StoppedOnContact {
                    force_n: 0.0,
                    with: Some(name),
                },
                max_torque_nm,
            )
        } else {
            (ActionState::Completed, 0.1 * max_torque_nm)
        }
    }

    fn batch(
        &self,
        action: &'static str,
        state: ActionState,
        slip: bool,
        motion: Vec<(f64, Joints)>,
        planned: Option<PlannedPath>,
        extra_torque_z_nm: f64,
    ) -> SensorBatch {
        let (force_n, mut torque_nm, touching) = self.wrench(&self.q, self.width_m);
        torque_nm.z += extra_torque_z_nm;
        let holding = self.holding().map(str::to_owned);
        SensorBatch {
            action,
            state,
            force_n,
            touching: touching.map(|t| t.0),
            torque_nm,
            joints: self.q,
            world_from_tool: self.tool(),
            gripper_width_m: self.width_m,
            grip_force_n: self.grip_force_n,
            object_present: holding.is_some() || self.body_between_jaws().is_some(),
            holding,
            slip,
            time_s: self.time_s,
            motion,
            planned,
            radar: Vec::new(),
            replans: Vec::new(),
            failure: None,
            located: None,
        }
    }
}

/// What a gross motion produced.
struct GrossOutcome {
    state: ActionState,
    motion: Vec<(f64, Joints)>,
    planned: Option<PlannedPath>,
    reports: Vec<RadarReport>,
    replans: Vec<Replan>,
}

/// A dropped box as a body: axis-aligned, its frame at the bottom face's centre.
fn user_box(name: &str, size_m: Vec3, centre_m: Point3) -> Body {
    Body {
        name: name.to_owned(),
        world_from_object: Iso3::translation(centre_m.x, centre_m.y, centre_m.z - 0.5 * size_m.z),
        geometry: Geometry::Box { size_m },
        mesh: None,
        mass_kg: 0.0,
        movable: false,
        slippery: false,
        modelled: false,
    }
}

fn event_track(e: &RadarEvent) -> &str {
    match e {
        RadarEvent::Appeared { track, .. }
        | RadarEvent::Moved { track, .. }
        | RadarEvent::Vanished { track } => track,
    }
}

/// Maps one radar event into a scene's c-space: layer `radar:<track>`.
fn map_event(scene: &mut Scene, e: &RadarEvent) {
    match e {
        RadarEvent::Appeared { track, reported } | RadarEvent::Moved { track, reported } => {
            let name = format!("radar:{track}");
            let c = reported.centre();
            let half = reported.half_extents_m();
            let same_size = scene
                .map()
                .obstacle(&name)
                .is_some_and(|o| (o.half_extents_m - half).norm() < 1e-12);
            if same_size {
                scene.move_obstacle(&name, Iso3::translation(c.x, c.y, c.z));
            } else {
                scene.add_box(
                    &name,
                    BoxObstacle {
                        world_from_box: Iso3::translation(c.x, c.y, c.z),
                        half_extents_m: half,
                    },
                );
            }
        }
        RadarEvent::Vanished { track } => {
            scene.remove_obstacle(&format!("radar:{track}"));
        }
    }
}

/// The hand's yaw offset from φ at a tool pose, taken modulo π (the two-jaw gripper is symmetric
/// under a half turn), as the scene plans it.
fn yaw_offset(t: &Iso3, w: &Point3) -> f64 {
    let off = wismo_robot::math::wrap_angle(t.rotation.euler_angles().2 - w.y.atan2(w.x));
    let half = std::f64::consts::FRAC_PI_2;
    if off > half {
        off - std::f64::consts::PI
    } else if off <= -half {
        off + std::f64::consts::PI
    } else {
        off
    }
}

/// Keeps joint values continuous with the previous configuration (no whole-turn jumps).
fn continuous(prev: &Joints, mut q: Joints) -> Joints {
    for i in 0..6 {
        let tau = std::f64::consts::TAU;
        while q[i] - prev[i] > std::f64::consts::PI {
            q[i] -= tau;
        }
        while q[i] - prev[i] < -std::f64::consts::PI {
            q[i] += tau;
        }
    }
    q
}

impl SimulatedCell {
    /// Executes one action, unpaced, with the armed faults it matches taking effect first and
    /// the failure's cause in its batch.
    fn execute_now(&mut self, action: &Action) -> SensorBatch {
        self.failure = None;
        self.trigger_armed(action);
        let mut batch = self.execute_unfaulted(action);
        self.progress = None;
        self.slip_now = false;
        batch.failure = self.failure.take().or_else(|| match &batch.state {
            ActionState::Blocked { reason } | ActionState::Failed { reason } => Some(Failure {
                cause: FailureCause::Other,
                reason: reason.clone(),
            }),
            _ => None,
        });
        batch
    }

    /// Executes one action, unpaced.
    fn execute_unfaulted(&mut self, action: &Action) -> SensorBatch {
        let kind = action.kind();
        self.apply_due();
        match action {
            Action::GrossMotion { target } => {
                let g = self.gross_motion(target);
                let mut b = self.batch(kind, g.state, false, g.motion, g.planned, 0.0);
                b.radar = g.reports;
                b.replans = g.replans;
                b
            }
            Action::FineMotion { target, guard } => {
                let (state, motion) = self.fine_motion(target, *guard);
                self.batch(kind, state, false, motion, None, 0.0)
            }
            Action::OpenGripper => {
                self.open();
                self.time_s += 0.5;
                self.batch(kind, ActionState::Completed, false, Vec::new(), None, 0.0)
            }
            Action::CloseGripper | Action::Grip { .. } => {
                if self.held.is_some() {
                    self.time_s += 0.1;
                    return self.batch(kind, ActionState::Completed, false, Vec::new(), None, 0.0);
                }
                let force = if let Action::Grip { force_n } = action {
                    *force_n
                } else {
                    10.0
                };
                let (state, slip) = self.grip(force);
                self.time_s += 0.5;
                self.batch(kind, state, slip, Vec::new(), None, 0.0)
            }
            Action::Screw {
                turns,
                max_torque_nm,
            } => {
                let (state, torque) = self.screw(*turns, *max_torque_nm);
                self.batch(kind, state, false, Vec::new(), None, torque)
            }
            Action::Sense(SensorFunction::ForceTorque | SensorFunction::Presence) => {
                self.time_s += 0.05;
                self.batch(kind, ActionState::Completed, false, Vec::new(), None, 0.0)
            }
            Action::Jog(jog) => self.jog(jog),
            Action::Locate { around, radius_m } => {
                // A camera look: half a second, the arm still.
                self.time_s += 0.5;
                let located = self.locate(around, *radius_m);
                let mut b = self.batch(kind, ActionState::Completed, false, Vec::new(), None, 0.0);
                b.located = located;
                b
            }
        }
    }

    // -----------------------------------------------------------------------------------------
    // Armed faults and the locate sensor.

    /// The movable, not held body whose axis is nearest the target's tool point horizontally,
    /// within `radius_m`.
    fn locate(&self, around: &crate::Target, radius_m: f64) -> Option<Located> {
        let at = around.world_from_tool.translation.vector.xy();
        let held = self.held.as_ref().map(|h| h.body);
        self.bodies
            .iter()
            .enumerate()
            .filter(|(i, b)| b.movable && Some(*i) != held)
            .map(|(_, b)| (b, (b.world_from_object.translation.vector.xy() - at).norm()))
            .filter(|(_, d)| d.is_finite() && *d <= radius_m)
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(b, d)| Located {
                object: Some(b.name.clone()),
                world_from_object: b.world_from_object,
                distance_m: d,
            })
    }

    /// Whether `action` approaches or grips body `i` (see [`FaultKind`]): a motion whose
    /// target lies above or at the body, or a grip with the body between the jaws.
    fn approaches(&self, action: &Action, i: usize) -> bool {
        let b = &self.bodies[i];
        if self.held.as_ref().is_some_and(|h| h.body == i) {
            return false;
        }
        match action {
            Action::GrossMotion { target } | Action::FineMotion { target, .. } => {
                let p = target.world_from_tool.translation.vector;
                let axis = b.world_from_object.translation.vector;
                (p.xy() - axis.xy()).norm() <= b.radius_m() + 0.05 && p.z >= axis.z
            }
            Action::Grip { .. } | Action::CloseGripper => self.body_between_jaws() == Some(i),
            _ => false,
        }
    }

    /// Lets the armed faults that `action` matches take effect, in arming order.
    fn trigger_armed(&mut self, action: &Action) {
        for k in 0..self.armed.len() {
            if self.armed[k].state != FaultState::Armed {
                continue;
            }
            let fault = self.armed[k].fault.clone();
            let body = self.bodies.iter().position(|b| b.name == fault.object);
            let matches = match (&fault.kind, body) {
                (FaultKind::Obstacle { .. }, _) => matches!(action, Action::GrossMotion { .. }),
                // A slip shows at a grip; one slip per grip.
                (FaultKind::Slip, Some(i)) => {
                    !self.slip_now
                        && matches!(action, Action::Grip { .. } | Action::CloseGripper)
                        && self.approaches(action, i)
                }
                (_, Some(i)) => self.approaches(action, i),
                (_, None) => false,
            };
            if !matches {
                continue;
            }
            let injected = match fault.kind {
                FaultKind::Missing => self.inject(Fault::MissingObject {
                    object: fault.object,
                }),
                FaultKind::Slip => {
                    self.slip_now = true;
                    Ok(())
                }
                FaultKind::Displaced { offset_m } => self.inject(Fault::Displaced {
                    object: fault.object,
                    offset_m,
                }),
                FaultKind::Obstacle { centre_m, size_m } => {
                    self.inject(Fault::UnexpectedObstacle {
                        name: fault.object,
                        world_from_box: Iso3::translation(centre_m.x, centre_m.y, centre_m.z),
                        half_extents_m: size_m * 0.5,
                    })
                }
            };
            // The object was checked when the fault was armed and only a fault removes
            // bodies, so injecting cannot fail; if it did, the fault stays armed.
            if injected.is_ok() {
                self.armed[k].state = FaultState::Triggered {
                    time_s: self.time_s,
                    action: action.kind(),
                };
            }
        }
    }

    /// Checks an armed fault against the cell as it is now.
    fn check_fault(&self, fault: &ArmedFault) -> Result<(), FaultError> {
        let invalid = |field: &'static str, reason: &str| FaultError::Invalid {
            field,
            reason: reason.to_owned(),
        };
        let exists = self
            .bodies
            .iter()
            .chain(&self.user)
            .any(|b| b.name == fault.object);
        match &fault.kind {
            FaultKind::Obstacle { centre_m, size_m } => {
                if fault.object.is_empty() {
                    return Err(invalid("object", "the obstacle needs a name"));
                }
                let pending = self.armed.iter().any(|r| {
                    r.state == FaultState::Armed
                        && matches!(r.fault.kind, FaultKind::Obstacle { .. })
                        && r.fault.object == fault.object
                });
                if exists || pending {
                    return Err(invalid(
                        "object",
                        &format!("there is already a body named `{}`", fault.object),
                    ));
                }
                if !size_m
                    .iter()
                    .all(|x| x.is_finite() && *x > 0.0 && *x <= 2.0)
                {
                    return Err(invalid(
                        "size_m",
                        &format!(
                            "the box's edges must be more than 0 mm and at most 2000 mm; you \
                             entered {}",
                            mm_text(size_m.as_slice())
                        ),
                    ));
                }
                if !centre_m.iter().all(|x| x.is_finite() && x.abs() <= 10.0) {
                    return Err(invalid(
                        "position_m",
                        &format!(
                            "the box's centre must lie within 10 000 mm of the robot's base \
                             along each axis; you entered {}",
                            mm_text(centre_m.coords.as_slice())
                        ),
                    ));
                }
                Ok(())
            }
            kind => {
                let Some(i) = self.bodies.iter().position(|b| b.name == fault.object) else {
                    return Err(FaultError::UnknownObject(fault.object.clone()));
                };
                if self.held.as_ref().is_some_and(|h| h.body == i) {
                    return Err(invalid("object", "the object is in the gripper"));
                }
                if let FaultKind::Displaced { offset_m } = kind {
                    if !offset_m.iter().all(|x| x.is_finite()) || offset_m.norm() > 0.5 {
                        return Err(invalid(
                            "offset_m",
                            &format!(
                                "the displacement must be at most 500 mm long; you entered \
                                 {}, {:.0} mm long",
                                mm_text(offset_m.as_slice()),
                                offset_m.norm() * 1000.0
                            ),
                        ));
                    }
                    if offset_m.norm() == 0.0 {
                        return Err(invalid("offset_m", "a zero offset displaces nothing"));
                    }
                }
                Ok(())
            }
        }
    }
}

/// Lengths in metres as a person reads them: `(0, 0, 5000) mm`.
fn mm_text(xs: &[f64]) -> String {
    let parts: Vec<String> = xs
        .iter()
        .map(|x| {
            if x.is_finite() {
                format!("{:.0}", x * 1000.0)
            } else {
                "not a number".to_owned()
            }
        })
        .collect();
    format!("({}) mm", parts.join(", "))
}

/// The kind of failure a planning error is.
fn scene_cause(e: &SceneError) -> FailureCause {
    use wismo_cspace::{Forbidden, MotionError, PlanError, StaticReason};
    match e {
        SceneError::Plan(
            PlanError::StartForbidden { reason, .. } | PlanError::GoalForbidden { reason, .. },
        ) => match reason {
            Forbidden::OutsideGrid => FailureCause::Limits,
            Forbidden::Static(StaticReason::Unreachable) => FailureCause::Ik,
            Forbidden::Static(StaticReason::JointLimit) => FailureCause::Limits,
            _ => FailureCause::Planner,
        },
        // An end in collision is refused before anything moves: the planner's refusal, not a
        // contact.
        SceneError::Plan(_)
        | SceneError::Refused(_)
        | SceneError::NoEscape { .. }
        | SceneError::InCollision { .. } => FailureCause::Planner,
        SceneError::OutOfReach { .. } => FailureCause::Ik,
        SceneError::Motion(MotionError::Ik { .. } | MotionError::Discontinuous { .. }) => {
            FailureCause::Ik
        }
        SceneError::OutsideGrid { .. } => FailureCause::Limits,
        SceneError::Arm(_) | SceneError::Table(_) | SceneError::BranchNotServed { .. } => {
            FailureCause::Other
        }
    }
}

impl ActionLevel for SimulatedCell {
    fn execute(&mut self, action: &Action) -> SensorBatch {
        self.paced_from = Some((std::time::Instant::now(), self.time_s));
        let batch = self.execute_now(action);
        // Gripper and sensor actions take their time too.
        self.wait_for_wall_clock();
        self.paced_from = None;
        batch
    }

    fn sense(&self) -> SensorBatch {
        self.batch(
            "sense",
            ActionState::Completed,
            false,
            Vec::new(),
            None,
            0.0,
        )
    }

    fn time_s(&self) -> f64 {
        self.time_s
    }

    fn arm_fault(&mut self, fault: ArmedFault) -> Result<u64, FaultError> {
        self.check_fault(&fault)?;
        let id = self.armed.len() as u64 + 1;
        self.armed.push(FaultRecord {
            id,
            fault,
            state: FaultState::Armed,
        });
        Ok(id)
    }

    fn faults(&self) -> Vec<FaultRecord> {
        self.armed.clone()
    }

    fn foresee(&self, action: &Action) -> Option<Failure> {
        match action {
            Action::FineMotion {
                target,
                guard: None,
            } => self.foresee_fine(target),
            _ => None,
        }
    }
}

/// Resolves a world position to an action target, with an optional offset in metres.
pub fn target(
    world: &World,
    object: &str,
    position: &str,
    offset_m: Vec3,
) -> Result<crate::Target, String> {
    let pose = world.resolve(object, position).map_err(|e| e.to_string())?;
    let moved = Iso3::from_parts((pose.translation.vector + offset_m).into(), pose.rotation);
    let name = if offset_m == Vec3::zeros() {
        format!("{object}.{position}")
    } else {
        format!(
            "{object}.{position} + ({:.3}, {:.3}, {:.3})",
            offset_m.x, offset_m.y, offset_m.z
        )
    };
    Ok(crate::Target {
        name,
        world_from_tool: moved,
    })
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)] // Tests: a failure should stop loudly.

    use std::sync::{Arc, Mutex};

    use super::*;
    use crate::ForceGuard;

    /// Every control step of a gross and of a fine motion says where the motion stands: the
    /// same start, the planned end that the motion then really ends at (no replan here), and
    /// steps of other actions say nothing.
    #[test]
    fn control_steps_carry_the_motions_progress() {
        let w = World::load(
            &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../worlds/space-lab"),
        )
        .unwrap();
        let mut c = SimulatedCell::new(&w, CellConfig::default()).unwrap();
        let seen: Arc<Mutex<Vec<MotionSample>>> = Arc::default();
        let tap = seen.clone();
        c.set_tap(move |s| tap.lock().unwrap().push(*s));
        let to =
            |object: &str, position: &str| target(&w, object, position, Vec3::zeros()).unwrap();
        let actions = [
            Action::GrossMotion {
                target: to("probe_1", "pre"),
            },
            Action::OpenGripper,
            Action::FineMotion {
                target: to("probe_1", "grip"),
                guard: Some(ForceGuard { max_force_n: 10.0 }),
            },
        ];
        for action in &actions {
            let before_s = c.time_s();
            seen.lock().unwrap().clear();
            let b = c.execute(action);
            let samples = seen.lock().unwrap().clone();
            if matches!(action, Action::OpenGripper) {
                assert!(samples.iter().all(|s| s.progress.is_none()));
                continue;
            }
            assert_eq!(b.state, ActionState::Completed, "{action:?}");
            assert!(samples.len() > 2, "{action:?}");
            for s in &samples {
                let p = s.progress.expect("a motion's step has its progress");
                assert!((p.started_s - before_s).abs() < 1e-12, "{p:?}");
                assert!((p.end_s - b.time_s).abs() < 1e-9, "{p:?} vs {}", b.time_s);
                assert_eq!(p.replans, 0);
                assert!(
                    s.time_s > p.started_s && s.time_s <= p.end_s + 1e-9,
                    "{s:?}"
                );
            }
            let last = samples.last().unwrap();
            assert!((last.time_s - b.time_s).abs() < 1e-9);
        }
    }
}
