//! The kinematic simulator: one [`Controller`](wismo_controller::Controller) of the action
//! level — a kinematic arm following trajectories (`arm`), contact forces from penetration
//! against the exact geometry (`contact`), a parallel-jaw gripper with grasp and slip
//! (`gripper`), the actual cell's bodies and the boxes users drop into it (`world`), fault
//! injection, the locate sensor and the radar (`faults`, `sensors`), and pacing to the wall
//! clock (`arm`).
//!
//! The simulator holds the **actual** bodies (what is really there, faults included), which
//! drive its sensors; the action level above it holds the **modelled** world and the
//! planner's c-space, updated only by what the cell itself does (gripping and placing).

use parry3d_f64::shape::SharedShape;
use wismo_action::FaultRecord;
use wismo_controller::TrajectoryGoal;
use wismo_robot::{Geometry, Iso3, Joints, Point3, SharedMesh, Value, Vec3, World};

use crate::config::{CellConfig, CellError};
use crate::level::ControlledCell;
use crate::radar::Radar;
use crate::scenes::CellScenes;

mod arm;
mod contact;
mod faults;
mod gripper;
mod sensors;
mod world;

pub use faults::Fault;
pub use world::ObstacleChange;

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
    /// A fixed box no model knows of (an injected obstacle, a box dropped on the table), its
    /// frame at the bottom face's centre.
    fn unmodelled_box(name: String, world_from_object: Iso3, size_m: Vec3) -> Self {
        Body {
            name,
            world_from_object,
            geometry: Geometry::Box { size_m },
            mesh: None,
            mass_kg: 0.0,
            movable: false,
            slippery: false,
            modelled: false,
        }
    }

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
        crate::level::radius_m(&self.geometry)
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

/// The goal the arm follows.
#[derive(Clone, Debug)]
struct ActiveGoal {
    goal: TrajectoryGoal,
    /// For each of the goal's joints, its index among the arm's.
    order: Vec<usize>,
    /// The next point to go to.
    next: usize,
    /// The simulated time the goal started, seconds.
    start_s: f64,
}

/// The simulated work cell as a robot controller: arm, gripper, wrist sensor and clock, and
/// the cell's own sensors and faults ([`crate::Peripherals`]).
pub struct SimController {
    cfg: CellConfig,
    robot: wismo_robot::Robot,
    joint_names: Vec<String>,
    bodies: Vec<Body>,
    cavities: Vec<Cavity>,
    threads: Vec<ThreadSite>,
    q: Joints,
    /// Joint velocities of the last control step, rad/s.
    qdot: Joints,
    width_m: f64,
    grip_force_n: f64,
    /// The last gripper command stopped on an object.
    stalled: bool,
    held: Option<Held>,
    time_s: f64,
    /// Boxes users dropped into the actual cell (never modelled).
    user: Vec<Body>,
    /// Changes scheduled for a simulated time, in order.
    scheduled: Vec<(f64, ObstacleChange)>,
    radar: Option<Radar>,
    /// The shared table this cell's unmodelled boxes come from, if attached.
    table: Option<world::Attached>,
    goal: Option<ActiveGoal>,
    /// A goal stamped ahead that replaces `goal` at its start time.
    pending: Option<ActiveGoal>,
    /// Wall-clock and simulated time at the start of the current command (for pacing).
    paced_from: Option<(std::time::Instant, f64)>,
    /// Faults armed through [`crate::Peripherals::arm_fault`], in arming order.
    armed: Vec<FaultRecord>,
    /// The current grip slips whatever its force (an armed slip fault took effect).
    slip_now: bool,
}

impl Drop for SimController {
    fn drop(&mut self) {
        if let Some(a) = &self.table {
            a.table.unregister_cell(a.id);
        }
    }
}

impl SimController {
    /// A simulated cell with the world's objects where the model says, the arm at home, the
    /// gripper closed and empty.
    pub fn new(world: &World, cfg: CellConfig) -> SimController {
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
        let robot = world.robot().clone();
        SimController {
            cfg,
            joint_names: robot.joints().iter().map(|j| j.name.clone()).collect(),
            robot,
            bodies,
            cavities,
            threads,
            q: world.home_joints(),
            qdot: [0.0; 6],
            width_m: 0.0,
            grip_force_n: 0.0,
            stalled: false,
            held: None,
            time_s: 0.0,
            user: Vec::new(),
            scheduled: Vec::new(),
            radar: world
                .radar()
                .filter(|_| cfg.radar)
                .map(|r| Radar::new(r.clone())),
            table: None,
            goal: None,
            pending: None,
            paced_from: None,
            armed: Vec::new(),
            slip_now: false,
        }
    }

    /// The actual bodies: name, geometry and pose (for snapshots and the viewer), dropped boxes
    /// last.
    pub fn bodies(&self) -> impl Iterator<Item = (&str, &Geometry, Iso3)> {
        self.bodies
            .iter()
            .chain(&self.user)
            .map(|b| (b.name.as_str(), &b.geometry, self.body_pose_of(b)))
    }

    /// The object the jaws actually hold, if any.
    pub fn holding(&self) -> Option<&str> {
        self.held
            .as_ref()
            .map(|h| self.bodies[h.body].name.as_str())
    }

    /// The radar, if the world has one and the configuration runs it.
    pub fn radar(&self) -> Option<&Radar> {
        self.radar.as_ref()
    }

    /// Puts the arm at `q` without a motion (the caller has checked the pose).
    pub fn place_arm(&mut self, q: Joints) {
        self.q = q;
        self.qdot = [0.0; 6];
    }

    fn body_pose_of(&self, b: &Body) -> Iso3 {
        match &self.held {
            Some(h) if self.bodies[h.body].name == b.name => {
                self.robot.tool_pose(&self.q) * h.tool_from_object
            }
            _ => b.world_from_object,
        }
    }

    fn tool(&self) -> Iso3 {
        self.robot.tool_pose(&self.q)
    }
}

/// The simulated work cell behind the [`ActionLevel`](wismo_action::ActionLevel) interface:
/// the action level over the kinematic simulator.
pub type SimulatedCell = ControlledCell<SimController>;

impl ControlledCell<SimController> {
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
        let cell = ControlledCell::over(SimController::new(world, cfg), world, cfg, scenes)?;
        let sim = cell.controller();
        if let Some((name, depth)) = sim.deepest_contact(&sim.q, 0.0) {
            // The link that touches it, from the exact geometry the planner checks with.
            let scene = cell.scene();
            let link = wismo_cspace::configuration_clearance(
                scene.robot(),
                0.0,
                scene.exact_obstacles(),
                scene.arm().floor_z_m,
                &sim.q,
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
        self.controller_mut().inject(fault)
    }

    /// The actual bodies: name, geometry and pose (for snapshots and the viewer), dropped boxes
    /// last.
    pub fn bodies(&self) -> impl Iterator<Item = (&str, &Geometry, Iso3)> {
        self.controller().bodies()
    }

    /// Drops a box into the actual cell now (axis-aligned, centred at `centre_m`). Only the
    /// radar reports it to the planner. Refused if the name is taken, the size is not positive
    /// or the box would land on the arm.
    pub fn drop_obstacle(
        &mut self,
        name: &str,
        size_m: wismo_robot::Vec3,
        centre_m: Point3,
    ) -> Result<(), CellError> {
        self.controller_mut().drop_obstacle(name, size_m, centre_m)
    }

    /// Puts a dropped box elsewhere now; refused if unknown or if it would land on the arm.
    pub fn move_obstacle(&mut self, name: &str, centre_m: Point3) -> Result<(), CellError> {
        self.controller_mut().move_obstacle(name, centre_m)
    }

    /// Takes a dropped box away now; refused if unknown.
    pub fn remove_obstacle(&mut self, name: &str) -> Result<(), CellError> {
        self.controller_mut().remove_obstacle(name)
    }

    /// The boxes users dropped: name, edge lengths and centre.
    pub fn dropped_obstacles(&self) -> impl Iterator<Item = (&str, wismo_robot::Vec3, Point3)> {
        self.controller().dropped_obstacles()
    }

    /// Schedules a change for simulated time `at_s` (applied at the first 10 ms step of a motion,
    /// or the start of an action, at or after it). For scripted scenarios and tests; the arm
    /// check of [`SimulatedCell::drop_obstacle`] is not made.
    pub fn schedule(&mut self, at_s: f64, change: ObstacleChange) {
        self.controller_mut().schedule(at_s, change);
    }

    /// The radar, if the world has one and the configuration runs it.
    pub fn radar(&self) -> Option<&Radar> {
        self.controller().radar()
    }

    /// Attaches the cell to a shared table: from now on its unmodelled boxes are the table's,
    /// brought up to date at the start of every action and every control step of a motion, and
    /// the cell publishes its arm there so that no box is put down on it.
    pub fn attach_table(&mut self, table: crate::SharedTable) {
        self.controller_mut().attach_table(table);
    }

    /// Puts the arm at `q` without a motion (a cell rebuilt after its world changed keeps the
    /// pose its operator jogged to). Refused outside the joint limits, with an object in the
    /// gripper, or where the arm touches anything (the exact check).
    pub fn place_arm(&mut self, q: Joints) -> Result<(), CellError> {
        self.check_placement(&q)?;
        self.controller_mut().place_arm(q);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)] // Tests: a failure should stop loudly.

    use std::sync::{Arc, Mutex};

    use super::*;
    use crate::{Action, ActionLevel, ActionState, ForceGuard, MotionSample, target};
    use wismo_robot::Vec3;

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
