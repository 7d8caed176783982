//! The action level over a controller that is not the simulator: a test controller that
//! follows every goal exactly, records what it receives, and stops the arm where the test
//! says, as a guard would. It knows nothing of the cell — no geometry, no objects, no cell
//! sensors (its `Peripherals` are the defaults) — so what the action level does here it does
//! through the controller interface alone.

#![allow(clippy::unwrap_used, clippy::expect_used)] // Tests: a failure should stop loudly.

mod common;

use common::space_lab::{reach_probe_1, to, world};
use wismo_cell::controller::{
    Clock, Controller, ControllerError, ErrorCode, Feedback, ForceTorqueSensor, GoalStatus,
    Gripper, GripperCommand, GripperState, GuardStop, JointState, JointTrajectoryClient,
    TrajectoryGoal, Wrench,
};
use wismo_cell::{
    Action, ActionLevel, ActionState, CellConfig, CellError, CellScenes, ControlledCell,
    FailureCause, FaultError, ForceGuard, Peripherals, Target, target,
};
use wismo_robot::{Joints, Vec3, World};

/// How the test controller ends the goal it receives as number `goal` (counting from 0).
#[derive(Clone, Debug)]
enum Script {
    /// Follow everything.
    Follow,
    /// Stop as a tripped guard at point `point` of goal `goal`, feeling `force_n` upwards.
    GuardAt {
        goal: usize,
        point: usize,
        force_n: f64,
    },
    /// Abort goal `goal` at point `point` with a path-tolerance violation.
    AbortAt { goal: usize, point: usize },
    /// Lose the link at point `point` of goal `goal`.
    DisconnectAt { goal: usize, point: usize },
}

/// A controller that follows goals exactly, point by point, and records them.
struct TestController {
    names: Vec<String>,
    q: Vec<f64>,
    time_s: f64,
    wrench: Wrench,
    jaws: GripperState,
    /// The jaw opening at which closing stalls (an object of that width between them).
    object_width_m: Option<f64>,
    script: Script,
    /// Every goal received, in order.
    goals: Vec<TrajectoryGoal>,
    /// Every gripper command received.
    gripper_commands: Vec<GripperCommand>,
    /// The goal under way: its index, its next point, its start time.
    active: Option<(usize, usize, f64)>,
    stops: usize,
}

impl TestController {
    fn new(world: &World, script: Script) -> TestController {
        let robot = world.robot();
        TestController {
            names: robot.joints().iter().map(|j| j.name.clone()).collect(),
            q: world.home_joints().to_vec(),
            time_s: 0.0,
            wrench: Wrench::default(),
            jaws: GripperState::default(),
            object_width_m: None,
            script,
            goals: Vec::new(),
            gripper_commands: Vec::new(),
            active: None,
            stops: 0,
        }
    }

    fn state(&self) -> JointState {
        JointState {
            time_s: self.time_s,
            names: self.names.clone(),
            positions_rad: self.q.clone(),
            velocities_rad_s: vec![0.0; self.names.len()],
        }
    }
}

impl JointTrajectoryClient for TestController {
    fn joint_names(&self) -> Vec<String> {
        self.names.clone()
    }

    fn joint_state(&self) -> Result<JointState, ControllerError> {
        Ok(self.state())
    }

    fn send_goal(&mut self, goal: TrajectoryGoal) -> Result<(), ControllerError> {
        goal.validate(&self.names)?;
        let next = goal
            .trajectory
            .points
            .iter()
            .position(|p| p.time_from_start_s > 0.0)
            .unwrap_or(goal.trajectory.points.len());
        self.active = Some((self.goals.len(), next, self.time_s));
        self.goals.push(goal);
        self.wrench = Wrench::default();
        Ok(())
    }

    fn next_feedback(&mut self) -> Result<Feedback, ControllerError> {
        let (g, k, start_s) = self.active.ok_or(ControllerError::NoGoal)?;
        let goal = &self.goals[g];
        let point = goal.trajectory.points[k].clone();
        let last = k + 1 == goal.trajectory.points.len();
        // The trajectory's joints are the controller's, in its order (checked by the tests).
        self.q = point.positions_rad.clone();
        self.time_s = start_s + point.time_from_start_s;
        self.active = Some((g, k + 1, start_s));
        let here = |script_goal: usize, script_point: usize| script_goal == g && script_point == k;
        let status = match self.script {
            Script::GuardAt {
                goal,
                point,
                force_n,
            } if here(goal, point) => {
                self.wrench = Wrench {
                    force_n: [0.0, 0.0, force_n],
                    torque_nm: [0.0; 3],
                };
                GoalStatus::GuardStopped(GuardStop {
                    time_s: self.time_s,
                    positions_rad: self.q.clone(),
                    wrench: self.wrench,
                })
            }
            Script::AbortAt { goal, point } if here(goal, point) => GoalStatus::Aborted {
                code: ErrorCode::PathToleranceViolated,
                reason: "joint_2 lags its path by 0.1 rad".into(),
            },
            Script::DisconnectAt { goal, point } if here(goal, point) => {
                self.active = None;
                return Err(ControllerError::Disconnected("the socket closed".into()));
            }
            _ if last => GoalStatus::Succeeded,
            _ => GoalStatus::Executing,
        };
        if status.is_final() {
            self.active = None;
        }
        Ok(Feedback {
            time_from_start_s: point.time_from_start_s,
            actual: self.state(),
            desired_positions_rad: point.positions_rad,
            wrench: self.wrench,
            status,
        })
    }

    fn cancel(&mut self) -> Result<JointState, ControllerError> {
        self.active = None;
        Ok(self.state())
    }
}

impl Gripper for TestController {
    fn gripper_state(&self) -> Result<GripperState, ControllerError> {
        Ok(self.jaws)
    }

    fn command_gripper(
        &mut self,
        command: GripperCommand,
    ) -> Result<GripperState, ControllerError> {
        self.gripper_commands.push(command);
        let stall = self
            .object_width_m
            .filter(|w| command.position_m < *w && self.jaws.width_m >= *w);
        self.jaws = match stall {
            Some(w) => GripperState {
                width_m: w,
                force_n: command.max_effort_n,
                stalled: true,
                reached_goal: false,
            },
            None => GripperState {
                width_m: command.position_m,
                force_n: 0.0,
                stalled: false,
                reached_goal: true,
            },
        };
        self.time_s += 0.5;
        Ok(self.jaws)
    }
}

impl ForceTorqueSensor for TestController {
    fn wrench(&self) -> Result<Wrench, ControllerError> {
        Ok(self.wrench)
    }
}

impl Clock for TestController {
    fn time_s(&self) -> f64 {
        self.time_s
    }

    fn wait(&mut self, duration_s: f64) -> Result<(), ControllerError> {
        self.time_s += duration_s;
        Ok(())
    }
}

impl Controller for TestController {
    fn stop(&mut self) -> Result<(), ControllerError> {
        self.stops += 1;
        self.cancel().map(|_| ())
    }
}

/// No cell sensors, no screwdriver, no faults: the defaults.
impl Peripherals for TestController {}

fn cell(w: &World, script: Script) -> ControlledCell<TestController> {
    let cfg = CellConfig::default();
    let scenes = CellScenes::for_world(w, &cfg.cspace).unwrap();
    ControlledCell::over(TestController::new(w, script), w, cfg, scenes).unwrap()
}

fn joints(values: &[f64]) -> Joints {
    std::array::from_fn(|i| values[i])
}

/// The tool's distance from a target pose, metres.
fn off_m(w: &World, q: &Joints, t: &Target) -> f64 {
    (w.robot().tool_pose(q).translation.vector - t.world_from_tool.translation.vector).norm()
}

#[test]
fn a_gross_motion_reaches_the_controller_as_one_timed_goal_planned_on_our_side() {
    let w = world();
    let mut c = cell(&w, Script::Follow);
    let pre = to(&w, "probe_1", "pre");
    let b = c.execute(&Action::GrossMotion {
        target: pre.clone(),
    });
    assert_eq!(b.state, ActionState::Completed, "{:?}", b.failure);
    let planned = b.planned.as_ref().expect("MINPOT planned the motion");
    assert!(
        planned.cells > 0 && planned.min_clearance_m > 0.0,
        "{planned:?}"
    );
    let goals = &c.controller().goals;
    assert_eq!(goals.len(), 1, "no radar, no replan: one goal");
    let goal = &goals[0];
    let arm: Vec<String> = w.robot().joints().iter().map(|j| j.name.clone()).collect();
    assert_eq!(goal.trajectory.joint_names, arm);
    // The controller is guarded against any contact on a gross motion.
    let guard = goal.guard.expect("a gross motion is guarded");
    assert!(guard.max_force_n <= 1.0 + 1e-12, "{guard:?}");
    assert_eq!(goal.tolerances.path.len(), 6);
    let points = &goal.trajectory.points;
    assert_eq!(points[0].time_from_start_s, 0.0);
    assert_eq!(joints(&points[0].positions_rad), w.home_joints());
    // Sampled at the controller's control step, within the arm's speed limits.
    let control_s = CellConfig::default().splice.control_step_s;
    for pair in points.windows(2) {
        let dt = pair[1].time_from_start_s - pair[0].time_from_start_s;
        assert!(dt > 0.0 && dt <= control_s + 1e-9, "{dt}");
        for (j, spec) in w.robot().joints().iter().enumerate() {
            let v = (pair[1].positions_rad[j] - pair[0].positions_rad[j]).abs() / dt;
            assert!(
                v <= spec.max_velocity_rad_s * 1.001,
                "J{} at {v} rad/s",
                j + 1
            );
        }
    }
    let end = joints(&points.last().unwrap().positions_rad);
    assert!(off_m(&w, &end, &pre) < 1e-3, "the goal ends at the target");
    // What the action level reports is what the controller did.
    assert_eq!(b.joints, end);
    assert_eq!(b.motion.len(), points.len());
    assert!((b.time_s - goal.duration_s()).abs() < 1e-9);
    assert!((c.time_s() - b.time_s).abs() < 1e-12);
}

#[test]
fn a_guard_stop_where_the_controller_says_ends_the_fine_motion_on_contact_there() {
    let w = world();
    let stop_at = 5;
    let mut c = cell(
        &w,
        Script::GuardAt {
            goal: 1,
            point: stop_at,
            force_n: 14.0,
        },
    );
    let b = c.execute(&Action::GrossMotion {
        target: to(&w, "probe_1", "pre"),
    });
    assert_eq!(b.state, ActionState::Completed);
    let grip = to(&w, "probe_1", "grip");
    let b = c.execute(&Action::FineMotion {
        target: grip.clone(),
        guard: Some(ForceGuard { max_force_n: 10.0 }),
    });
    // The controller reported the stop; the model names nothing it cannot tell.
    assert_eq!(
        b.state,
        ActionState::StoppedOnContact {
            force_n: 14.0,
            with: None
        }
    );
    let goal = &c.controller().goals[1];
    assert_eq!(goal.guard.unwrap().max_force_n, 10.0);
    let stopped = joints(&goal.trajectory.points[stop_at].positions_rad);
    assert_eq!(b.joints, stopped, "the batch reports where the arm stopped");
    assert_eq!(b.motion.len(), stop_at + 1);
    assert!((b.force_n.z - 14.0).abs() < 1e-12);
    // The fine motion's points lie on the tool's straight line, at the fine speed.
    let cfg = CellConfig::default();
    let start = w
        .robot()
        .tool_pose(&joints(&goal.trajectory.points[0].positions_rad));
    let line = grip.world_from_tool.translation.vector - start.translation.vector;
    for p in &goal.trajectory.points {
        let tool = w
            .robot()
            .tool_pose(&joints(&p.positions_rad))
            .translation
            .vector;
        let along = tool - start.translation.vector;
        let off_line = (along - line.normalize() * along.dot(&line.normalize())).norm();
        assert!(off_line < 1e-6, "{off_line}");
        let expected_s = along.norm() / cfg.fine_speed_m_s;
        assert!((p.time_from_start_s - expected_s).abs() < 1e-6);
    }
    let last = joints(&goal.trajectory.points.last().unwrap().positions_rad);
    assert!(off_m(&w, &last, &grip) < 1e-6);
}

#[test]
fn an_unguarded_fine_motion_carries_the_safety_force_and_a_stop_there_is_a_collision() {
    let w = world();
    let mut c = cell(
        &w,
        Script::GuardAt {
            goal: 0,
            point: 2,
            force_n: 160.0,
        },
    );
    let b = c.execute(&Action::FineMotion {
        target: target(&w, "probe_1", "pre", Vec3::new(0.0, 0.0, 0.0)).unwrap(),
        guard: None,
    });
    let goal = &c.controller().goals[0];
    assert_eq!(
        goal.guard.unwrap().max_force_n,
        CellConfig::default().safety_force_n
    );
    assert!(
        matches!(b.state, ActionState::Failed { .. }),
        "{:?}",
        b.state
    );
    let failure = b.failure.unwrap();
    assert_eq!(failure.cause, FailureCause::Contact);
    assert!(failure.reason.contains("160 N"), "{}", failure.reason);
}

#[test]
fn the_model_holds_what_the_jaws_close_on_and_plans_with_it_until_released() {
    let w = world();
    let mut c = cell(&w, Script::Follow);
    c.controller_mut().object_width_m = Some(0.04);
    for action in reach_probe_1(&w) {
        let b = c.execute(&action);
        assert_eq!(b.state, ActionState::Completed, "{action:?}");
    }
    assert!(c.scene().map().obstacle("probe_1").is_some());
    let b = c.execute(&Action::Grip { force_n: 30.0 });
    let sent = *c.controller().gripper_commands.last().unwrap();
    assert_eq!(sent.position_m, 0.0);
    assert_eq!(sent.max_effort_n, 30.0);
    // No cell sensor says what is held: the modelled object between the jaws is.
    assert_eq!(b.holding.as_deref(), Some("probe_1"));
    assert!(b.object_present && !b.slip);
    assert_eq!(b.gripper_width_m, 0.04);
    assert_eq!(b.grip_force_n, 30.0);
    assert!(
        c.scene().map().obstacle("probe_1").is_none(),
        "held: not an obstacle"
    );
    // Carried to the freezer: the loaded c-space plans the way.
    let b = c.execute(&Action::GrossMotion {
        target: to(&w, "freezer", "pre"),
    });
    assert_eq!(b.state, ActionState::Completed, "{:?}", b.failure);
    let b = c.execute(&Action::OpenGripper);
    assert_eq!(b.holding, None);
    assert_eq!(
        c.controller().gripper_commands.last().unwrap().position_m,
        w.robot().gripper().max_width_m
    );
    assert!(
        c.scene().map().obstacle("probe_1").is_some(),
        "released: an obstacle again, where the jaws let it go"
    );
}

#[test]
fn a_controller_that_aborts_or_loses_its_link_fails_the_motion_with_the_cause() {
    let w = world();
    let mut c = cell(&w, Script::AbortAt { goal: 0, point: 3 });
    let b = c.execute(&Action::GrossMotion {
        target: to(&w, "probe_1", "pre"),
    });
    let ActionState::Failed { reason } = &b.state else {
        panic!("{:?}", b.state)
    };
    assert!(
        reason.contains("code -4") && reason.contains("lags"),
        "{reason}"
    );
    assert_eq!(b.motion.len(), 4, "the start and three cycles");

    let mut c = cell(&w, Script::DisconnectAt { goal: 0, point: 2 });
    let b = c.execute(&Action::GrossMotion {
        target: to(&w, "probe_1", "pre"),
    });
    let failure = b.failure.expect("a lost link is a failure");
    assert!(
        failure.reason.contains("link is lost"),
        "{}",
        failure.reason
    );
    assert_eq!(c.controller().stops, 1, "the arm was told to stop");
}

#[test]
fn what_the_controller_does_not_offer_is_refused_or_answered_from_the_model() {
    let w = world();
    let mut c = cell(&w, Script::Follow);
    let fault = wismo_cell::ArmedFault {
        object: "probe_1".into(),
        kind: wismo_cell::FaultKind::Missing,
    };
    assert_eq!(c.arm_fault(fault), Err(FaultError::Unsupported));
    assert!(c.faults().is_empty());
    // The locate sensor answers from the model: the object where the model has it.
    let b = c.execute(&Action::Locate {
        around: to(&w, "probe_1", "grip"),
        radius_m: 0.05,
    });
    let located = b.located.expect("the modelled probe is near");
    assert_eq!(located.object.as_deref(), Some("probe_1"));
    assert!(located.distance_m < 1e-9);
    assert!((b.time_s - 0.5).abs() < 1e-12, "a look takes half a second");
    let b = c.execute(&Action::Screw {
        turns: 1.0,
        max_torque_nm: 1.0,
    });
    assert!(matches!(b.state, ActionState::Failed { .. }));
}

#[test]
fn a_controller_without_the_robots_joints_is_refused() {
    let w = world();
    let mut controller = TestController::new(&w, Script::Follow);
    controller.names[2] = "elbow".into();
    let cfg = CellConfig::default();
    let scenes = CellScenes::for_world(&w, &cfg.cspace).unwrap();
    let Err(e) = ControlledCell::over(controller, &w, cfg, scenes) else {
        panic!("accepted a controller without the robot's third joint");
    };
    assert!(matches!(e, CellError::Controller(_)));
    assert!(e.to_string().contains("does not drive"), "{e}");
}
