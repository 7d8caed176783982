//! The kinematic arm following trajectory goals, the simulated clock and pacing.
//!
//! The arm goes to each point of the goal at its time, one point a control cycle: the action
//! level samples its trajectories at the control step, so the points are the cycles. At every
//! cycle the wrist wrench is taken at the new joints (the guard stops the arm there), the
//! cell's due changes are applied, and a paced cell waits for the wall clock.

use wismo_controller::{
    Clock, Controller, ControllerError, ErrorCode, Feedback, GoalStatus, GuardStop, JointState,
    JointTrajectoryClient, TrajectoryGoal, Wrench,
};

use super::{ActiveGoal, SimController};

impl SimController {
    /// A command starts: with no goal under way, the pacing reference is now (simulated time
    /// does not pass between commands, so a paced cell does not race to catch up with the
    /// wall-clock time spent between them).
    pub(super) fn begin_command(&mut self) {
        if self.goal.is_none() {
            self.paced_from = Some((std::time::Instant::now(), self.time_s));
        }
    }

    /// Lets `duration_s` of simulated time pass, paced.
    pub(super) fn advance(&mut self, duration_s: f64) {
        self.time_s += duration_s;
        self.wait_for_wall_clock();
    }

    /// A paced cell sleeps until the wall clock has caught up with the simulated time since
    /// the command began.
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

    fn state_now(&self) -> JointState {
        JointState {
            time_s: self.time_s,
            names: self.joint_names.clone(),
            positions_rad: self.q.to_vec(),
            velocities_rad_s: self.qdot.to_vec(),
        }
    }
}

impl JointTrajectoryClient for SimController {
    fn joint_names(&self) -> Vec<String> {
        self.joint_names.clone()
    }

    fn joint_state(&self) -> Result<JointState, ControllerError> {
        Ok(self.state_now())
    }

    fn send_goal(&mut self, goal: TrajectoryGoal) -> Result<(), ControllerError> {
        let order = goal.validate(&self.joint_names)?;
        if order.len() != self.joint_names.len() {
            return Err(ControllerError::InvalidJoints(format!(
                "a goal moves every arm joint ({}); this one names {}",
                self.joint_names.join(", "),
                goal.trajectory.joint_names.join(", ")
            )));
        }
        // A stamp that has passed is refused, the goal under way going on; one within a
        // microsecond of now is now.
        let later = goal.starts_later(self.time_s, 1e-6)?;
        self.begin_command();
        // A point at time 0 is where the arm stands: the first cycle goes to the next one.
        let next = goal
            .trajectory
            .points
            .iter()
            .position(|p| p.time_from_start_s > 0.0)
            .unwrap_or(goal.trajectory.points.len());
        let start_s = if later { goal.start_s } else { self.time_s };
        let active = ActiveGoal {
            goal,
            order,
            next,
            start_s,
        };
        // Stamped ahead, it waits for its start while the goal under way runs on; with none
        // under way the arm stands until then.
        if later && self.goal.is_some() {
            self.pending = Some(active);
        } else {
            self.pending = None;
            self.goal = Some(active);
        }
        Ok(())
    }

    fn next_feedback(&mut self) -> Result<Feedback, ControllerError> {
        // A goal stamped ahead takes over once the one under way has no point before its
        // start left.
        if let (Some(pending), Some(active)) = (&self.pending, &self.goal) {
            let next_s = active
                .goal
                .trajectory
                .points
                .get(active.next)
                .map(|p| active.start_s + p.time_from_start_s);
            if next_s.is_none_or(|s| s > pending.start_s + 1e-9) {
                self.goal = self.pending.take();
            }
        }
        let replacing = self.pending.is_some();
        let Some(active) = self.goal.as_mut() else {
            return Err(ControllerError::NoGoal);
        };
        let points = &active.goal.trajectory.points;
        let Some(point) = points.get(active.next) else {
            // Nothing left to move to: the goal was reached where it started.
            let desired = active.order.iter().map(|&j| self.q[j]).collect();
            let t = active.goal.duration_s();
            self.goal = None;
            return Ok(self.feedback(t, desired, Wrench::default(), GoalStatus::Succeeded));
        };
        let mut q = self.q;
        for (k, &j) in active.order.iter().enumerate() {
            q[j] = point.positions_rad[k];
        }
        let desired = point.positions_rad.clone();
        let t = point.time_from_start_s;
        let time_s = active.start_s + t;
        // The goal being replaced does not end: the pending one follows it.
        let last = active.next + 1 == points.len() && !replacing;
        let guard = active.goal.guard;
        active.next += 1;
        // The wrench at the new joints, before the cell's changes due now.
        let (force, torque, _) = self.wrench_at(&q, self.width_m);
        let h = (time_s - self.time_s).max(1e-9);
        self.qdot = std::array::from_fn(|j| (q[j] - self.q[j]) / h);
        self.q = q;
        self.time_s = time_s;
        self.apply_due();
        self.wait_for_wall_clock();
        let wrench = Wrench {
            force_n: [force.x, force.y, force.z],
            torque_nm: [torque.x, torque.y, torque.z],
        };
        let actual: Vec<f64> = self
            .goal
            .as_ref()
            .map(|a| a.order.iter().map(|&j| self.q[j]).collect())
            .unwrap_or_default();
        let status = if guard.is_some_and(|g| g.trips(force.norm(), torque.norm())) {
            GoalStatus::GuardStopped(GuardStop {
                time_s,
                positions_rad: actual.clone(),
                wrench,
            })
        } else if let Some((joint, error)) = self
            .goal
            .as_ref()
            .and_then(|a| a.goal.path_violation(&desired, &actual))
        {
            GoalStatus::Aborted {
                code: ErrorCode::PathToleranceViolated,
                reason: format!("{joint} is {error:.4} rad off its path"),
            }
        } else if last {
            match self
                .goal
                .as_ref()
                .and_then(|a| a.goal.goal_violation(&actual))
            {
                Some((joint, error)) => GoalStatus::Aborted {
                    code: ErrorCode::GoalToleranceViolated,
                    reason: format!("{joint} ended {error:.4} rad off its goal"),
                },
                None => GoalStatus::Succeeded,
            }
        } else {
            GoalStatus::Executing
        };
        if status.is_final() {
            self.goal = None;
            self.pending = None;
            self.qdot = [0.0; 6];
        }
        Ok(self.feedback(t, desired, wrench, status))
    }

    fn cancel(&mut self) -> Result<JointState, ControllerError> {
        self.goal = None;
        self.pending = None;
        self.qdot = [0.0; 6];
        Ok(self.state_now())
    }
}

impl SimController {
    fn feedback(
        &self,
        time_from_start_s: f64,
        desired_positions_rad: Vec<f64>,
        wrench: Wrench,
        status: GoalStatus,
    ) -> Feedback {
        Feedback {
            time_from_start_s,
            actual: self.state_now(),
            desired_positions_rad,
            wrench,
            status,
        }
    }
}

impl Clock for SimController {
    fn time_s(&self) -> f64 {
        self.time_s
    }

    fn wait(&mut self, duration_s: f64) -> Result<(), ControllerError> {
        if !(duration_s.is_finite() && duration_s >= 0.0) {
            return Err(ControllerError::InvalidGoal(
                "a wait must be a finite time ≥ 0".into(),
            ));
        }
        self.begin_command();
        self.advance(duration_s);
        Ok(())
    }
}

impl Controller for SimController {}
