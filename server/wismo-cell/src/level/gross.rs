//! Gross motions: MINPOT plans in the c-space of the current load, the exact check, the
//! timed trajectory the controller follows, and, while it moves, the radar's reports mapped
//! into the c-space and a blocked rest of path answered by a splice or by a safe stop along
//! it. The splice starts where the arm will be when the controller gets it: where it stands
//! for a stepped controller, a lead ahead on the path for a free-running one, the goal stamped
//! (`start_s`) with that time so the controller switches there.

use wismo_action::{
    ActionState, Failure, FailureCause, PlannedPath, RadarEvent, RadarReport, Replan, Target,
};
use wismo_controller::{ClockKind, Controller, ControllerError, GoalStatus, WrenchGuard};
use wismo_cspace::{
    ArmState, BoxObstacle, Cyl, JointTrajectory, PlannerKind, Scene, SceneError, SpliceGoal,
    SpliceOptions, brake_along, segment_free, splice,
};
use wismo_robot::{Iso3, Joints, Point3, kinematic_state};

use super::follow::{control_points, record_step};
use super::{ControlledCell, MotionProgress, Peripherals};

/// A gross motion stops at the first contact the wrist feels beyond this, newtons: it should
/// touch nothing.
const GROSS_CONTACT_N: f64 = 1.0;

/// How many replans' times the lead of a splice allows for (the longest of them).
const RECENT_REPLANS: usize = 8;

/// The least wall-clock time a replan is assumed to take before one is measured, seconds.
const REPLAN_FLOOR_S: f64 = 0.002;

/// The lead's margin over the replan and round-trip time it is estimated from.
const LEAD_MARGIN: f64 = 1.5;

/// How many times a splice the controller found late is sent again from further ahead.
const SPLICE_TRIES: u32 = 3;

/// What answering a blocked path came to.
enum Respliced {
    /// A splice (or a safe stop, `stopped` saying why) replaced the goal under way; it starts
    /// at `start_s` on the controller's clock; whether the arm still moves.
    Sent {
        next: JointTrajectory,
        stopped: Option<String>,
        wrist_waypoints_m: Vec<[f64; 3]>,
        start_s: f64,
        moving: bool,
    },
    /// No splice yet, but the arm may go on a step: tried again then.
    Deferred,
    /// The controller failed the motion (`reason`), after a safe stop was decided
    /// (`stopped`: why) or a splice sent.
    Failed {
        reason: String,
        stopped: Option<String>,
    },
}

/// Why a replacement goal was not taken.
enum Replaced {
    /// Its start had passed on the controller's clock; the goal under way goes on.
    StartPassed,
    /// The controller refused it or failed (the arm was stopped), saying why.
    Failed(String),
}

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

    /// The answer to a blocked rest of `traj` at `now` (the trajectory's time, the
    /// controller's time and the trajectory's step): a new path spliced in, or else a safe
    /// stop along `traj`, sent to the controller; or, when no splice can be made but one more
    /// step still leaves a free stop, nothing yet.
    ///
    /// The splice starts where `traj` will have the arm when the new goal reaches the
    /// controller: for a stepped controller, the arm's state now (the last step's velocity);
    /// for a free-running one, `traj`'s state a lead ahead ([`Self::splice_lead_s`]), sent
    /// stamped with that time so that the controller switches there. The stretch of `traj`
    /// up to the splice must stay free of what the radar reported, with a stop open from its
    /// end; a stamp the controller finds passed is tried again with a larger lead, a few
    /// times.
    fn splice_or_stop(
        &mut self,
        traj: &JointTrajectory,
        (t, time_s, dt): (f64, f64, f64),
        motion: &[(f64, Joints)],
        goal: &SpliceGoal,
        blocked_by: &str,
        target: &Target,
    ) -> Respliced {
        let control_s = self.cfg.splice.control_step_s;
        let guard = Some(WrenchGuard {
            max_force_n: GROSS_CONTACT_N,
            max_torque_nm: None,
        });
        let q = motion[motion.len() - 1].1;
        // Without a load the cell can check a splice exactly, so it may leave and enter
        // the cells' conservative margins.
        let branch = kinematic_state(&self.robot, &q);
        let opts = SpliceOptions {
            exact_ends: self.held.is_none(),
            branch,
            ..self.cfg.splice
        };
        let robot = self.robot.clone();
        let mut lead_s = self.splice_lead_s(dt, time_s, 1.0);
        let mut tries = 0;
        let failure = loop {
            // The splice's time on `traj`: whole steps ahead, short of its end.
            let t_splice = if lead_s > 0.0 {
                ((t + lead_s) / dt - 1e-9).ceil() * dt
            } else {
                t
            };
            let state = if lead_s > 0.0 {
                let (q0, q1) = (traj.sample(t_splice - dt), traj.sample(t_splice));
                ArmState {
                    q_rad: q1,
                    qdot_rad_s: std::array::from_fn(|j| (q1[j] - q0[j]) / dt),
                }
            } else {
                // The arm's velocity is that of its last executed step: the splice's first
                // step must follow it within the acceleration limits.
                let (t_prev, q_prev) = motion[motion.len() - 2];
                let h = (time_s - t_prev).max(1e-9);
                ArmState {
                    q_rad: q,
                    qdot_rad_s: std::array::from_fn(|j| (q[j] - q_prev[j]) / h),
                }
            };
            let replan_from = std::time::Instant::now();
            let ends_first = lead_s > 0.0 && t_splice >= traj.duration_s() - dt;
            let ahead_free =
                lead_s == 0.0 || (!ends_first && self.stop_stays_free(traj, t, t_splice, &opts));
            let result = if ahead_free {
                self.splice_from(&robot, &state, goal, &opts)
            } else if ends_first {
                Err("the motion ends before a new path could start".to_owned())
            } else {
                Err("the path up to where a new path could start is not free".to_owned())
            };
            let replan_s = replan_from.elapsed().as_secs_f64();
            if ahead_free {
                if self.replan_walls_s.len() == RECENT_REPLANS {
                    self.replan_walls_s.pop_front();
                }
                self.replan_walls_s.push_back(replan_s);
            }
            let sp = match result {
                Ok(sp) => sp,
                Err(e) => break e,
            };
            let start_s = time_s + (t_splice - t);
            if lead_s > 0.0 && tries < SPLICE_TRIES && !self.reaches_before(start_s) {
                // The replan took longer than the lead allowed for: the goal would come too
                // late. Again from further ahead, with what the replan took counted.
                tries += 1;
                lead_s = self
                    .splice_lead_s(dt, time_s, 1.0 + 0.5 * f64::from(tries))
                    .max(lead_s + 2.0 * dt);
                continue;
            }
            self.tell_plan(
                &target.name,
                branch,
                &sp.path,
                &sp.waypoints,
                replan_s,
                true,
            );
            let stamp_s = if lead_s > 0.0 { start_s } else { 0.0 };
            match self.replace_goal(&sp.trajectory, control_s, guard, stamp_s) {
                Ok(moving) => {
                    return Respliced::Sent {
                        next: sp.trajectory,
                        stopped: None,
                        wrist_waypoints_m: sp.waypoints.iter().map(|w| w.wrist.to_xyz()).collect(),
                        start_s,
                        moving,
                    };
                }
                Err(Replaced::StartPassed) if tries < SPLICE_TRIES => {
                    // The controller was further on than the lead allowed for: again, from
                    // further ahead (what it has run since included).
                    tries += 1;
                    lead_s = self
                        .splice_lead_s(dt, time_s, 1.0 + 0.5 * f64::from(tries))
                        .max(lead_s + 2.0 * dt);
                }
                Err(Replaced::StartPassed) => {
                    break "the controller passed every start the new path was sent for".to_owned();
                }
                Err(Replaced::Failed(reason)) => {
                    return Respliced::Failed {
                        reason,
                        stopped: None,
                    };
                }
            }
        };
        if self.stop_stays_free(traj, t, t + dt, &opts) {
            // No splice from here, but one more step keeps a safe stop open (checked
            // exactly against what the radar reported): go on and try again from there,
            // where the arm may have left the obstacle's margin or have room to turn.
            return Respliced::Deferred;
        }
        let reason = format!(
            "stopped safely at {time_s:.2} s: {blocked_by} blocks the path to {} and no other \
             path exists ({failure})",
            target.name
        );
        let stop = brake_along(&robot, traj, t, &opts);
        match self.replace_goal(&stop, control_s, guard, 0.0) {
            Ok(moving) => Respliced::Sent {
                next: stop,
                stopped: Some(reason),
                wrist_waypoints_m: Vec::new(),
                start_s: time_s,
                moving,
            },
            Err(Replaced::StartPassed) => Respliced::Failed {
                reason: "the controller refused the safe stop as late, though it was sent for now"
                    .into(),
                stopped: Some(reason),
            },
            Err(Replaced::Failed(failed)) => Respliced::Failed {
                reason: failed,
                stopped: Some(reason),
            },
        }
    }

    /// A new path from `state` to `goal` in the c-space of the arm's branch, checked exactly
    /// where it leaves or enters an obstacle's margin.
    fn splice_from(
        &mut self,
        robot: &wismo_robot::Robot,
        state: &ArmState,
        goal: &SpliceGoal,
        opts: &SpliceOptions,
    ) -> Result<wismo_cspace::Splice, String> {
        let mut replanner = std::mem::take(&mut self.replanner);
        let result =
            splice(
                robot,
                self.scene()
                    .map_of(opts.branch)
                    .unwrap_or(self.scene().map()),
                &mut replanner,
                PlannerKind::Minpot,
                state,
                goal,
                opts,
            )
            .map_err(|e| e.to_string())
            .and_then(|sp| {
                if sp.exact_check_needed && !self.scene().exact_check(&sp.trajectory).is_free() {
                    Err("the new path leaves or enters an obstacle's margin and is not exactly free"
                    .to_owned())
                } else {
                    Ok(sp)
                }
            });
        self.replanner = replanner;
        result
    }

    /// Whether a goal sent now is likely to reach the controller before `start_s` on its
    /// clock: always for a stepped controller; for a free-running one, if its clock now plus
    /// its rate times the link's latency (half a typical round trip) is short of it
    /// (the margin is the lead's; a goal that is late after all the controller refuses).
    fn reaches_before(&self, start_s: f64) -> bool {
        match self.controller.clock_kind() {
            ClockKind::Stepped => true,
            ClockKind::FreeRunning {
                rate,
                now_s,
                round_trip_s,
            } => now_s + rate * 0.5 * round_trip_s < start_s,
        }
    }

    /// How far ahead of the feedback at `time_s` on the controller's clock a splice starts:
    /// 0 for a stepped controller (nothing moves while the cell plans); for a free-running
    /// one, how far its clock already is past `time_s`, plus its rate times the wall-clock
    /// time a replan and the goal's way to it take (the longest recent replan, at least
    /// [`REPLAN_FLOOR_S`], with a margin of `margin` times [`LEAD_MARGIN`], plus the link's
    /// latency, half a typical round trip), and at least two steps of `dt`.
    fn splice_lead_s(&self, dt: f64, time_s: f64, margin: f64) -> f64 {
        match self.controller.clock_kind() {
            ClockKind::Stepped => 0.0,
            ClockKind::FreeRunning {
                rate,
                now_s,
                round_trip_s,
            } => {
                let replan_s = self
                    .replan_walls_s
                    .iter()
                    .copied()
                    .fold(REPLAN_FLOOR_S, f64::max);
                let wall_s = replan_s * LEAD_MARGIN * margin + 0.5 * round_trip_s.max(0.0);
                let rate = if rate.is_finite() { rate.max(0.0) } else { 1.0 };
                let behind_s = if now_s.is_finite() {
                    (now_s - time_s).max(0.0)
                } else {
                    0.0
                };
                (behind_s + rate * wall_s).max(2.0 * dt)
            }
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

    /// Replaces the goal under way by `traj`, from where the arm stands (`start_s` 0) or from
    /// `start_s` on the controller's clock (the arm does not stop). Whether the arm still
    /// moves: a trajectory with nowhere to go cancels the goal.
    fn replace_goal(
        &mut self,
        traj: &JointTrajectory,
        control_s: f64,
        guard: Option<WrenchGuard>,
        start_s: f64,
    ) -> Result<bool, Replaced> {
        let points = control_points(traj, control_s);
        if points.len() < 2 {
            return self.controller.cancel().map(|_| false).map_err(|e| {
                Replaced::Failed(format!("the controller did not stop the arm: {e}"))
            });
        }
        let mut goal = self.goal(&points, guard);
        goal.start_s = start_s;
        match self.controller.send_goal(goal) {
            Ok(()) => Ok(true),
            Err(ControllerError::StartPassed { .. }) => Err(Replaced::StartPassed),
            Err(e) => Err(Replaced::Failed(self.stop_after(&e))),
        }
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
