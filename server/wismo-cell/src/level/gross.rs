//! Gross motions: MINPOT plans in the c-space of the current load, the exact check, the
//! timed trajectory the controller follows, and, while it moves, the radar's reports mapped
//! into the c-space; a blocked rest of path is answered in `splice`.

use wismo_action::{
    ActionState, Failure, FailureCause, PlannedPath, RadarEvent, RadarReport, Replan, Target,
};
use wismo_controller::{Controller, GoalStatus, WrenchGuard};
use wismo_cspace::{
    BoxObstacle, Cyl, JointTrajectory, PlannerKind, Scene, SceneError, SpliceGoal, segment_free,
};
use wismo_robot::{Iso3, Joints, Point3, kinematic_state};

use super::follow::{control_points, record_step};
use super::splice::{GROSS_CONTACT_N, Respliced};
use super::{ControlledCell, MotionProgress, Peripherals};

/// What a gross motion produced.
pub(super) struct GrossOutcome {
    pub(super) state: ActionState,
    pub(super) motion: Vec<(f64, Joints)>,
    pub(super) planned: Option<PlannedPath>,
    pub(super) reports: Vec<RadarReport>,
    pub(super) replans: Vec<Replan>,
}

impl GrossOutcome {
    /// A motion that ended in `state` along `planned`, with the radar's reports and the replans
    /// made on the way.
    fn ended(
        state: ActionState,
        motion: Vec<(f64, Joints)>,
        planned: PlannedPath,
        reports: Vec<RadarReport>,
        replans: Vec<Replan>,
    ) -> Self {
        GrossOutcome {
            state,
            motion,
            planned: Some(planned),
            reports,
            replans,
        }
    }
}

impl<C: Controller + Peripherals> ControlledCell<C> {
    pub(super) fn gross_motion(&mut self, target: &Target) -> GrossOutcome {
        let width = self.gripper_width_m();
        // The radar's latest picture first, so the plan knows what already stands on the table.
        let mut reports: Vec<RadarReport> = self
            .radar_tick()
            .into_iter()
            .filter(|r| !r.events.is_empty())
            .collect();
        let q_now = self.joints();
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
                .map(|e| wismo_action::PlannedEnd {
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
        let goal = SpliceGoal::for_tool(&self.robot, &target.world_from_tool);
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
        let mut t;
        let started_s = self.controller.time_s();
        let mut motion = vec![(started_s, q_now)];
        // The controller stops the arm at the first contact the wrist feels.
        let guard = Some(WrenchGuard {
            max_force_n: GROSS_CONTACT_N,
            max_torque_nm: None,
        });
        let points = control_points(&traj, control_s);
        if points.len() > 1
            && let Err(e) = self.controller.send_goal(self.goal(&points, guard))
        {
            let state = self.motion_failed(format!("the controller refused the motion: {e}"));
            return GrossOutcome::ended(state, motion, planned, reports, replans);
        }
        let mut moving = points.len() > 1;
        // The controller time a splice sent ahead starts at (none yet).
        let mut starts_at_s = f64::NEG_INFINITY;
        while moving {
            let feedback = match self.controller.next_feedback() {
                Ok(f) => f,
                Err(e) => {
                    let reason = self.stop_after(&e);
                    let state = self.motion_failed(reason);
                    return GrossOutcome::ended(state, motion, planned, reports, replans);
                }
            };
            let duration = traj.duration_s();
            let q = self.arm_joints(&feedback.actual.positions_rad);
            let time_s = feedback.actual.time_s;
            t = feedback.time_from_start_s;
            if record_step(&mut motion, time_s, q) {
                self.progress = Some(MotionProgress {
                    started_s,
                    end_s: time_s + (duration - t),
                    replans: replans.len(),
                });
                self.tell_step(time_s, q);
            }
            match feedback.status {
                GoalStatus::Executing => {}
                GoalStatus::Succeeded => moving = false,
                GoalStatus::Aborted { code, reason } => {
                    let state = self.motion_failed(format!(
                        "the controller aborted the gross motion to {} (code {}): {reason}",
                        target.name,
                        code.code()
                    ));
                    return GrossOutcome::ended(state, motion, planned, reports, replans);
                }
                GoalStatus::GuardStopped(stop) => {
                    let f = stop.wrench.force_norm_n();
                    let with = self.controller.perceive().and_then(|p| p.touching);
                    self.failure = Some(Failure {
                        cause: FailureCause::Contact,
                        reason: format!(
                            "the gross motion to {} stopped on contact with {} at {:.1} N",
                            target.name,
                            with.as_deref().unwrap_or("something"),
                            f
                        ),
                    });
                    let state = ActionState::StoppedOnContact { force_n: f, with };
                    return GrossOutcome::ended(state, motion, planned, reports, replans);
                }
            }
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
            if !moving || stopping.is_some() || t >= traj.duration_s() - 1e-12 {
                continue;
            }
            // Until a path spliced in ahead starts, the arm is on the path it replaces, whose
            // stretch up to the splice was checked: reports are looked at once the new one runs.
            if time_s < starts_at_s - 1e-9 {
                deferred |= fresh;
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
            let (next, stopped, wrist_waypoints_m, start_s) = match self.splice_or_stop(
                &traj,
                (t, time_s, dt),
                &motion,
                &goal,
                &blocked_by,
                target,
            ) {
                Respliced::Deferred => {
                    deferred = true;
                    continue;
                }
                Respliced::Failed { reason, stopped } => {
                    // A safe stop the controller failed is still the replan made.
                    if let Some(stopped) = stopped {
                        replans.push(Replan {
                            time_s,
                            tracks: std::mem::take(&mut pending_tracks),
                            blocked_by,
                            stopped: Some(stopped),
                            wrist_waypoints_m: Vec::new(),
                        });
                    }
                    let state = self.motion_failed(reason);
                    return GrossOutcome::ended(state, motion, planned, reports, replans);
                }
                Respliced::Sent {
                    next,
                    stopped,
                    wrist_waypoints_m,
                    start_s,
                    moving: m,
                } => {
                    moving = m;
                    (next, stopped, wrist_waypoints_m, start_s)
                }
            };
            deferred = false;
            replans.push(Replan {
                time_s,
                tracks: std::mem::take(&mut pending_tracks),
                blocked_by,
                stopped: stopped.clone(),
                wrist_waypoints_m,
            });
            traj = next;
            dt = step_of(&traj);
            starts_at_s = start_s;
            // Not stopping before (the loop goes on above while it is): a stop starts here.
            stopping = stopped;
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
        GrossOutcome::ended(state, motion, planned, reports, replans)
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

    /// Scans with the radar if a scan is due and maps its report into every c-space: each
    /// track is one obstacle layer `radar:<track>`, added, moved or removed.
    fn radar_tick(&mut self) -> Option<RadarReport> {
        let report = self.controller.radar_scan()?;
        for e in &report.events {
            for scene in self.scenes_mut() {
                map_event(scene, e);
            }
        }
        Some(report)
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
