//! The splice of a gross motion: a blocked rest of path answered by a new path from where the
//! arm will be when the controller gets it (where it stands for a stepped controller, a lead
//! ahead on the path for a free-running one, the goal stamped with that time) or by a safe stop
//! along it; and the replacement of the goal under way.

use wismo_action::Target;
use wismo_controller::{ClockKind, Controller, ControllerError, WrenchGuard};
use wismo_cspace::{
    ArmState, JointTrajectory, PlannerKind, SpliceGoal, SpliceOptions, brake_along, splice,
};
use wismo_robot::{Joints, kinematic_state};

use super::follow::control_points;
use super::{ControlledCell, Peripherals};

/// A gross motion stops at the first contact the wrist feels beyond this, newtons: it should
/// touch nothing.
pub(super) const GROSS_CONTACT_N: f64 = 1.0;

/// How many replans' times the lead of a splice allows for (the longest of them).
pub(super) const RECENT_REPLANS: usize = 8;

/// The least wall-clock time a replan is assumed to take before one is measured, seconds.
const REPLAN_FLOOR_S: f64 = 0.002;

/// The lead's margin over the replan and round-trip time it is estimated from.
const LEAD_MARGIN: f64 = 1.5;

/// How many times a splice the controller found late is sent again from further ahead.
const SPLICE_TRIES: u32 = 3;

/// What answering a blocked path came to.
pub(super) enum Respliced {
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
pub(super) enum Replaced {
    /// Its start had passed on the controller's clock; the goal under way goes on.
    StartPassed,
    /// The controller refused it or failed (the arm was stopped), saying why.
    Failed(String),
}

impl<C: Controller + Peripherals> ControlledCell<C> {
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
    pub(super) fn splice_or_stop(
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
        // A free-running controller's arm is already further on than the feedback just read
        // (by how far its clock is past it): the stop is checked from where the arm will be.
        let ahead_s = self.behind_s(time_s);
        if self.stop_stays_free(traj, t, t + ahead_s + dt, &opts) {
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
                rate, round_trip_s, ..
            } => {
                let replan_s = self
                    .replan_walls_s
                    .iter()
                    .copied()
                    .fold(REPLAN_FLOOR_S, f64::max);
                let wall_s = replan_s * LEAD_MARGIN * margin + 0.5 * round_trip_s.max(0.0);
                let rate = if rate.is_finite() { rate.max(0.0) } else { 1.0 };
                (self.behind_s(time_s) + rate * wall_s).max(2.0 * dt)
            }
        }
    }

    /// How far the controller's clock already is past the feedback at `time_s`: 0 for a
    /// stepped controller (it waits for us); for a free-running one, the time it has moved on
    /// while the client read behind it.
    fn behind_s(&self, time_s: f64) -> f64 {
        match self.controller.clock_kind() {
            ClockKind::FreeRunning { now_s, .. } if now_s.is_finite() => (now_s - time_s).max(0.0),
            _ => 0.0,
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
}
