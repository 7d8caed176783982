//! The action level over any robot controller: the elementary actions are carried out here,
//! once, on top of [`Controller`] and [`Peripherals`]; a controller only follows trajectories,
//! moves its jaws and reports its sensors.
//!
//! This module owns the cell's *model*: the planner's c-spaces (without a load and one per
//! kind of load), the object the model believes held, the taps that watch motions, and the
//! sensor batch. Gross motions (MINPOT, replanning) are in `gross`, fine motions, grip and
//! release and the locate sensor in `fine`, jogs in `jog`, turning planned joint trajectories
//! into the controller's goals and following them in `follow`.

use wismo_action::{
    Action, ActionLevel, ActionState, ArmedFault, Failure, FailureCause, FaultError, FaultRecord,
    PlannedPath, SensorBatch, SensorFunction,
};
use wismo_controller::{Controller, ControllerError, GripperCommand};
use wismo_cspace::{Planner, Scene};
use wismo_robot::{Geometry, Iso3, Joints, KinematicState, SharedMesh, World};

use crate::config::{CellConfig, CellError};
use crate::scenes::CellScenes;

mod fine;
mod follow;
mod gross;
mod jog;
pub(crate) mod peripherals;
mod splice;

pub(crate) use fine::radius_m;
pub(crate) use follow::continuous;
pub use peripherals::{Perception, Peripherals};

/// A [`ControlledCell::set_tap`] callback.
type MotionTap = Box<dyn FnMut(&MotionSample) + Send>;

/// A [`ControlledCell::set_plan_tap`] callback.
type PlanTap = Box<dyn FnMut(&PlannedMotion<'_>) + Send>;

/// A gross motion as planned, or an online replan, as a [`ControlledCell::set_plan_tap`]
/// callback sees it: read-only views of the c-space and the planner right after planning (the
/// planner's distance field is this plan's), valid during the call only.
#[derive(Clone, Copy, Debug)]
pub struct PlannedMotion<'a> {
    /// Controller time of the motion's start (or of the replan), seconds.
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

/// One control step of a motion, as a [`ControlledCell::set_tap`] callback sees it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MotionSample {
    /// Controller time, seconds.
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
    /// Controller time the motion started executing (after planning), seconds.
    pub started_s: f64,
    /// Controller time the motion ends as it is planned now, seconds: an online replan or a
    /// safe stop moves it; a stop on contact ends the motion before it.
    pub end_s: f64,
    /// Online replans of the motion so far (a safe stop along the path counts as one).
    pub replans: usize,
}

/// A movable object of the modelled world, as the action level knows it.
#[derive(Clone, Debug)]
struct ModelObject {
    name: String,
    world_from_object: Iso3,
    geometry: Geometry,
    mesh: Option<SharedMesh>,
    /// Which loaded scene it uses when held: 0 parts, 1 tools.
    load_kind: usize,
}

/// The object the model believes held, and where it sits in the jaws.
#[derive(Clone, Debug)]
struct ModelHeld {
    object: usize,
    tool_from_object: Iso3,
}

/// The action level over controller `C`: every elementary action planned and checked here and
/// carried out by the controller. [`crate::SimulatedCell`] is this over the simulator.
pub struct ControlledCell<C> {
    cfg: CellConfig,
    robot: wismo_robot::Robot,
    /// The planner's c-space without a load and with the world's load envelopes.
    free_scene: Scene,
    loaded_scenes: Vec<Scene>,
    objects: Vec<ModelObject>,
    held: Option<ModelHeld>,
    /// The planner for online replanning.
    replanner: Planner,
    /// How long the latest replans took, wall-clock seconds (the lead of a splice into a
    /// free-running controller's motion allows for the longest).
    replan_walls_s: std::collections::VecDeque<f64>,
    tap: Option<MotionTap>,
    plan_tap: Option<PlanTap>,
    /// Where the motion under way stands (none between motions), for the tap.
    progress: Option<MotionProgress>,
    /// Why the current action failed, set where it fails (taken into its sensor batch).
    failure: Option<Failure>,
    /// The arm's joints as the controller names them, J1 first.
    joint_names: Vec<String>,
    /// Where each arm joint stands in the controller's joint state.
    state_index: [usize; 6],
    controller: C,
}

impl<C: Controller + Peripherals> ControlledCell<C> {
    /// The action level of `world` (its robot and its objects as modelled) over `controller`,
    /// planning in `scenes` (built for the world if they are another world's or configuration's).
    /// Refused if the controller does not drive every arm joint of the robot.
    pub fn over(
        controller: C,
        world: &World,
        cfg: CellConfig,
        scenes: CellScenes,
    ) -> Result<ControlledCell<C>, CellError> {
        let scenes = if scenes.fits(world, &cfg.cspace) {
            scenes
        } else {
            CellScenes::for_world(world, &cfg.cspace)?
        };
        let robot = world.robot().clone();
        let joint_names: Vec<String> = robot.joints().iter().map(|j| j.name.clone()).collect();
        let driven = controller.joint_names();
        let mut state_index = [0; 6];
        for (i, slot) in state_index.iter_mut().enumerate() {
            let Some(name) = joint_names.get(i) else {
                return Err(CellError::Controller(format!(
                    "the robot has {} arm joints; the action level needs six",
                    joint_names.len()
                )));
            };
            *slot = driven.iter().position(|d| d == name).ok_or_else(|| {
                CellError::Controller(format!(
                    "the controller does not drive `{name}` (it drives {})",
                    driven.join(", ")
                ))
            })?;
        }
        let objects = world
            .objects()
            .iter()
            .filter(|o| !o.fixed)
            .filter_map(|o| {
                Some(ModelObject {
                    name: o.name.clone(),
                    world_from_object: o.world_from_object,
                    geometry: o.geometry?,
                    mesh: o.mesh.clone(),
                    load_kind: usize::from(world.is_a(&o.name, "tool")),
                })
            })
            .collect();
        Ok(ControlledCell {
            cfg,
            robot,
            free_scene: scenes.free,
            loaded_scenes: scenes.loaded,
            objects,
            held: None,
            replanner: Planner::new(),
            replan_walls_s: std::collections::VecDeque::new(),
            tap: None,
            plan_tap: None,
            progress: None,
            failure: None,
            joint_names,
            state_index,
            controller,
        })
    }

    /// The controller.
    pub fn controller(&self) -> &C {
        &self.controller
    }

    /// The controller, mutably (for what only it offers; the model is not told).
    pub fn controller_mut(&mut self) -> &mut C {
        &mut self.controller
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

    /// Current joints (the controller's; the model's home pose if it cannot answer).
    pub fn joints(&self) -> Joints {
        self.controller
            .joint_state()
            .map_or_else(|_| self.robot.home(), |s| self.arm_joints(&s.positions_rad))
    }

    /// Current gripper opening, metres.
    pub fn gripper_width_m(&self) -> f64 {
        self.controller.gripper_state().map_or(0.0, |g| g.width_m)
    }

    /// The object the model believes held, if any.
    pub fn holding(&self) -> Option<&str> {
        self.held
            .as_ref()
            .map(|h| self.objects[h.object].name.as_str())
    }

    /// The movable objects where the model has them (a held one in the jaws), in the world's
    /// order: what a cell without its own view of its bodies shows.
    pub fn model_objects(&self) -> Vec<(&str, Iso3)> {
        let tool = self.tool();
        self.objects
            .iter()
            .enumerate()
            .map(|(i, o)| {
                let pose = match &self.held {
                    Some(h) if h.object == i => tool * h.tool_from_object,
                    _ => o.world_from_object,
                };
                (o.name.as_str(), pose)
            })
            .collect()
    }

    /// The robot.
    pub fn robot(&self) -> &wismo_robot::Robot {
        &self.robot
    }

    /// The planner's scene for the current load.
    pub fn scene(&self) -> &Scene {
        match &self.held {
            Some(h) => &self.loaded_scenes[self.objects[h.object].load_kind],
            None => &self.free_scene,
        }
    }

    /// The active scene, mutably.
    fn scene_mut(&mut self) -> &mut Scene {
        match &self.held {
            Some(h) => &mut self.loaded_scenes[self.objects[h.object].load_kind],
            None => &mut self.free_scene,
        }
    }

    /// Every scene (without a load first), mutably: what the cell itself changes in the world
    /// (picking, placing, the radar's tracks) is mapped into all of them.
    fn scenes_mut(&mut self) -> impl Iterator<Item = &mut Scene> {
        std::iter::once(&mut self.free_scene).chain(&mut self.loaded_scenes)
    }

    /// The arm's six joints out of values in the controller's order.
    fn arm_joints(&self, values: &[f64]) -> Joints {
        std::array::from_fn(|i| values.get(self.state_index[i]).copied().unwrap_or(0.0))
    }

    fn tool(&self) -> Iso3 {
        self.robot.tool_pose(&self.joints())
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
        let time_s = self.controller.time_s();
        let scene = self.scene();
        tap(&PlannedMotion {
            time_s,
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

    /// Shows the tap one control step.
    fn tell_step(&mut self, time_s: f64, joints: Joints) {
        let gripper_width_m = self.gripper_width_m();
        let progress = self.progress;
        if let Some(tap) = self.tap.as_mut() {
            tap(&MotionSample {
                time_s,
                joints,
                gripper_width_m,
                progress,
            });
        }
    }

    /// Records a controller's error as the action's failure and returns the state it ends in.
    fn controller_failed(&mut self, what: &str, e: &ControllerError) -> ActionState {
        let reason = format!("{what}: {e}");
        self.failure = Some(Failure {
            cause: FailureCause::Other,
            reason: reason.clone(),
        });
        ActionState::Failed { reason }
    }

    /// The sensor batch after an action, from the controller's readings and the cell's
    /// perception (or the model's belief where the cell cannot tell).
    fn batch(
        &self,
        action: &'static str,
        state: ActionState,
        slip: bool,
        motion: Vec<(f64, Joints)>,
        planned: Option<PlannedPath>,
        extra_torque_z_nm: f64,
    ) -> SensorBatch {
        let wrench = self.controller.wrench().unwrap_or_default();
        let joints = self.joints();
        let perceived = self.controller.perceive();
        let holding = self.holding().map(str::to_owned);
        let gripper = self.controller.gripper_state().unwrap_or_default();
        let mut torque_nm: wismo_robot::Vec3 = wrench.torque_nm.into();
        torque_nm.z += extra_torque_z_nm;
        SensorBatch {
            action,
            state,
            force_n: wrench.force_n.into(),
            touching: perceived.as_ref().and_then(|p| p.touching.clone()),
            torque_nm,
            joints,
            world_from_tool: self.robot.tool_pose(&joints),
            gripper_width_m: gripper.width_m,
            grip_force_n: gripper.force_n,
            object_present: perceived.as_ref().map_or_else(
                || holding.is_some() || self.model_between_jaws().is_some(),
                |p| p.object_present,
            ),
            holding,
            slip,
            time_s: self.controller.time_s(),
            motion,
            planned,
            radar: Vec::new(),
            replans: Vec::new(),
            failure: None,
            located: None,
        }
    }

    /// Executes one action, with the cell told of its start and end (armed faults take effect
    /// first) and the failure's cause in its batch.
    fn execute_now(&mut self, action: &Action) -> SensorBatch {
        self.failure = None;
        self.controller.action_starts(action);
        let mut batch = self.execute_action(action);
        if self.lost_hold() {
            batch.slip = true;
            batch.object_present = false;
            batch.holding = None;
        }
        self.progress = None;
        self.controller.action_ends();
        batch.failure = self.failure.take().or_else(|| match &batch.state {
            ActionState::Blocked { reason } | ActionState::Failed { reason } => Some(Failure {
                cause: FailureCause::Other,
                reason: reason.clone(),
            }),
            _ => None,
        });
        batch
    }

    fn execute_action(&mut self, action: &Action) -> SensorBatch {
        let kind = action.kind();
        let done = ActionState::Completed;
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
                let state = self.release();
                self.batch(kind, state, false, Vec::new(), None, 0.0)
            }
            Action::CloseGripper | Action::Grip { .. } => {
                if self.held.is_some() {
                    let state = match self.controller.wait(0.1) {
                        Ok(()) => done,
                        Err(e) => self.controller_failed("the controller", &e),
                    };
                    return self.batch(kind, state, false, Vec::new(), None, 0.0);
                }
                let force = if let Action::Grip { force_n } = action {
                    *force_n
                } else {
                    10.0
                };
                let (state, slip) = self.grip(force);
                self.batch(kind, state, slip, Vec::new(), None, 0.0)
            }
            Action::Screw {
                turns,
                max_torque_nm,
            } => {
                let (state, torque) = if self.held.is_none() {
                    (
                        ActionState::Failed {
                            reason: "no screwdriver in the gripper".into(),
                        },
                        0.0,
                    )
                } else {
                    self.controller
                        .screw(*turns, *max_torque_nm)
                        .unwrap_or_else(|| {
                            (
                                ActionState::Failed {
                                    reason: "this cell has no powered screwdriver".into(),
                                },
                                0.0,
                            )
                        })
                };
                self.batch(kind, state, false, Vec::new(), None, torque)
            }
            Action::Sense(SensorFunction::ForceTorque | SensorFunction::Presence) => {
                let state = match self.controller.wait(0.05) {
                    Ok(()) => done,
                    Err(e) => self.controller_failed("the controller", &e),
                };
                self.batch(kind, state, false, Vec::new(), None, 0.0)
            }
            Action::Jog(jog) => self.jog(jog),
            Action::Locate { around, radius_m } => {
                // A camera look: half a second, the arm still.
                let state = match self.controller.wait(0.5) {
                    Ok(()) => done,
                    Err(e) => self.controller_failed("the controller", &e),
                };
                let located = self.locate(around, *radius_m);
                let mut b = self.batch(kind, state, false, Vec::new(), None, 0.0);
                b.located = located;
                b
            }
        }
    }

    /// Opens the jaws fully.
    fn open_command(&self) -> GripperCommand {
        GripperCommand {
            position_m: self.robot.gripper().max_width_m,
            max_effort_n: 0.0,
        }
    }
}

impl<C: Controller + Peripherals> ActionLevel for ControlledCell<C> {
    fn execute(&mut self, action: &Action) -> SensorBatch {
        self.execute_now(action)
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
        self.controller.time_s()
    }

    fn arm_fault(&mut self, fault: ArmedFault) -> Result<u64, FaultError> {
        self.controller.arm_fault(fault)
    }

    fn faults(&self) -> Vec<FaultRecord> {
        self.controller.faults()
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
