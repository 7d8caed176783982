//! The trajectory goal a controller follows: timed joint points, tolerances and the force
//! guard, with the checks every implementation applies before it moves.

use crate::error::ControllerError;

/// One point of a joint trajectory (ROS 2 `trajectory_msgs/JointTrajectoryPoint`).
#[derive(Clone, Debug, PartialEq)]
pub struct TrajectoryPoint {
    /// Joint positions, radians (metres for a prismatic joint), in the trajectory's joint order.
    pub positions_rad: Vec<f64>,
    /// Joint velocities, rad/s; empty when not given.
    pub velocities_rad_s: Vec<f64>,
    /// Joint accelerations, rad/s²; empty when not given.
    pub accelerations_rad_s2: Vec<f64>,
    /// When the arm is to be here, seconds after the goal starts.
    pub time_from_start_s: f64,
}

/// A time-parameterised joint trajectory (ROS 2 `trajectory_msgs/JointTrajectory`).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct JointTrajectory {
    /// The joints the points' values are for, in that order.
    pub joint_names: Vec<String>,
    /// The points, `time_from_start_s` strictly increasing.
    pub points: Vec<TrajectoryPoint>,
}

/// A tolerance on one joint (ROS 2 `control_msgs/JointTolerance`): zero means the controller's
/// default, negative means none.
#[derive(Clone, Debug, PartialEq)]
pub struct JointTolerance {
    /// The joint.
    pub name: String,
    /// Largest position error, radians.
    pub position_rad: f64,
    /// Largest velocity error, rad/s.
    pub velocity_rad_s: f64,
    /// Largest acceleration error, rad/s².
    pub acceleration_rad_s2: f64,
}

/// The tolerances of a goal (the tolerance fields of ROS 2's `FollowJointTrajectory` goal).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Tolerances {
    /// Tolerances along the way: a larger error aborts the goal
    /// ([`ErrorCode::PathToleranceViolated`](crate::ErrorCode::PathToleranceViolated)).
    pub path: Vec<JointTolerance>,
    /// Tolerances at the end: a larger error when the time is up aborts the goal
    /// ([`ErrorCode::GoalToleranceViolated`](crate::ErrorCode::GoalToleranceViolated)).
    pub goal: Vec<JointTolerance>,
    /// How long after the last point's time the arm may take to come within the goal
    /// tolerance, seconds.
    pub goal_time_tolerance_s: f64,
}

/// Stop the motion as soon as the wrist force or torque reaches a limit. ROS 2's
/// `FollowJointTrajectory` has no such field; the driver protocol carries it as an extension.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WrenchGuard {
    /// Stop when the force's magnitude reaches this, newtons.
    pub max_force_n: f64,
    /// Stop when the torque's magnitude reaches this, newton-metres (none: force only).
    pub max_torque_nm: Option<f64>,
}

impl WrenchGuard {
    /// Whether a reading of `force_n` and `torque_nm` (magnitudes) trips the guard.
    pub fn trips(&self, force_n: f64, torque_nm: f64) -> bool {
        force_n >= self.max_force_n || self.max_torque_nm.is_some_and(|m| torque_nm >= m)
    }
}

/// What a controller is asked to follow.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TrajectoryGoal {
    /// The trajectory.
    pub trajectory: JointTrajectory,
    /// Path, goal and goal-time tolerances.
    pub tolerances: Tolerances,
    /// The force guard, if the motion is guarded.
    pub guard: Option<WrenchGuard>,
    /// When the trajectory starts, on the controller's clock (ROS 2's
    /// `trajectory.header.stamp`), seconds; 0 means now. A goal stamped ahead that replaces
    /// another leaves the one under way running until the stamp, then starts; one whose stamp
    /// has passed when it arrives is refused ([`ControllerError::StartPassed`]).
    pub start_s: f64,
}

impl TrajectoryGoal {
    /// Checks the goal against the joints a controller drives (`joints`, in its order) and
    /// returns, for each of the trajectory's joints, its index there. Refused: an unknown or
    /// repeated joint, no points, a point whose value count differs from the joint count, a
    /// value that is not finite, times that are negative or do not increase, a guard limit
    /// that is not a positive number.
    pub fn validate(&self, joints: &[String]) -> Result<Vec<usize>, ControllerError> {
        let names = &self.trajectory.joint_names;
        let mut order = Vec::with_capacity(names.len());
        for (i, n) in names.iter().enumerate() {
            if names[..i].contains(n) {
                return Err(ControllerError::InvalidJoints(format!(
                    "joint `{n}` is named twice"
                )));
            }
            match joints.iter().position(|j| j == n) {
                Some(k) => order.push(k),
                None => {
                    return Err(ControllerError::InvalidJoints(format!(
                        "the controller has no joint `{n}` (it drives {})",
                        joints.join(", ")
                    )));
                }
            }
        }
        if self.trajectory.points.is_empty() {
            return Err(ControllerError::InvalidGoal(
                "the trajectory has no points".into(),
            ));
        }
        let mut last_t = f64::NEG_INFINITY;
        for (k, p) in self.trajectory.points.iter().enumerate() {
            let bad = |what: &str| ControllerError::InvalidGoal(format!("point {k}: {what}"));
            if p.positions_rad.len() != names.len() {
                return Err(bad(&format!(
                    "{} positions for {} joints",
                    p.positions_rad.len(),
                    names.len()
                )));
            }
            for (field, values) in [
                ("velocities", &p.velocities_rad_s),
                ("accelerations", &p.accelerations_rad_s2),
            ] {
                if !values.is_empty() && values.len() != names.len() {
                    return Err(bad(&format!(
                        "{} {field} for {} joints",
                        values.len(),
                        names.len()
                    )));
                }
            }
            let all = p
                .positions_rad
                .iter()
                .chain(&p.velocities_rad_s)
                .chain(&p.accelerations_rad_s2);
            if !all.clone().all(|x| x.is_finite()) {
                return Err(bad("a value is not a finite number"));
            }
            if !p.time_from_start_s.is_finite() || p.time_from_start_s < 0.0 {
                return Err(bad("time_from_start must be a finite time ≥ 0"));
            }
            if p.time_from_start_s <= last_t {
                return Err(bad("time_from_start does not increase"));
            }
            last_t = p.time_from_start_s;
        }
        for tol in self.tolerances.path.iter().chain(&self.tolerances.goal) {
            if !names.contains(&tol.name) {
                return Err(ControllerError::InvalidJoints(format!(
                    "a tolerance names `{}`, which the trajectory does not move",
                    tol.name
                )));
            }
        }
        if !(self.tolerances.goal_time_tolerance_s.is_finite()
            && self.tolerances.goal_time_tolerance_s >= 0.0)
        {
            return Err(ControllerError::InvalidGoal(
                "the goal-time tolerance must be a finite time ≥ 0".into(),
            ));
        }
        if !(self.start_s.is_finite() && self.start_s >= 0.0) {
            return Err(ControllerError::InvalidGoal(
                "the start time must be a finite time ≥ 0 (0: now)".into(),
            ));
        }
        if let Some(g) = self.guard {
            let positive = |x: f64| x.is_finite() && x > 0.0;
            if !positive(g.max_force_n) || g.max_torque_nm.is_some_and(|t| !positive(t)) {
                return Err(ControllerError::InvalidGoal(
                    "a guard's limits must be positive numbers".into(),
                ));
            }
        }
        Ok(order)
    }

    /// The first path tolerance that `actual` positions violate against `desired` (both in the
    /// trajectory's joint order): the joint's name and its error, radians.
    pub fn path_violation(&self, desired: &[f64], actual: &[f64]) -> Option<(String, f64)> {
        violation(
            &self.trajectory.joint_names,
            &self.tolerances.path,
            desired,
            actual,
        )
    }

    /// The first goal tolerance that `actual` positions violate against the last point.
    pub fn goal_violation(&self, actual: &[f64]) -> Option<(String, f64)> {
        let last = self.trajectory.points.last()?;
        violation(
            &self.trajectory.joint_names,
            &self.tolerances.goal,
            &last.positions_rad,
            actual,
        )
    }

    /// Whether the goal starts later than `now_s` on the controller's clock (by more than
    /// `slack_s`), or has a start time that has already passed (`Err`, with the start), or
    /// starts now (`Ok(false)`: a zero stamp, or one within `slack_s` of now).
    pub fn starts_later(&self, now_s: f64, slack_s: f64) -> Result<bool, ControllerError> {
        if self.start_s == 0.0 || (self.start_s - now_s).abs() <= slack_s {
            return Ok(false);
        }
        if self.start_s < now_s {
            return Err(ControllerError::StartPassed {
                start_s: self.start_s,
                now_s,
            });
        }
        Ok(true)
    }

    /// The trajectory's duration: the last point's `time_from_start_s` (0 without points).
    pub fn duration_s(&self) -> f64 {
        self.trajectory
            .points
            .last()
            .map_or(0.0, |p| p.time_from_start_s)
    }
}

fn violation(
    names: &[String],
    tolerances: &[JointTolerance],
    desired: &[f64],
    actual: &[f64],
) -> Option<(String, f64)> {
    tolerances.iter().find_map(|tol| {
        let i = names.iter().position(|n| *n == tol.name)?;
        let error = (actual.get(i)? - desired.get(i)?).abs();
        (tol.position_rad > 0.0 && error > tol.position_rad).then(|| (tol.name.clone(), error))
    })
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)] // Tests: a failure should stop loudly.

    use super::*;

    fn goal(points: &[(f64, [f64; 2])]) -> TrajectoryGoal {
        TrajectoryGoal {
            trajectory: JointTrajectory {
                joint_names: vec!["j2".into(), "j1".into()],
                points: points
                    .iter()
                    .map(|(t, q)| TrajectoryPoint {
                        positions_rad: q.to_vec(),
                        velocities_rad_s: Vec::new(),
                        accelerations_rad_s2: Vec::new(),
                        time_from_start_s: *t,
                    })
                    .collect(),
            },
            ..TrajectoryGoal::default()
        }
    }

    #[test]
    fn a_goal_maps_its_joints_onto_the_controllers_order() {
        let joints = ["j1".to_owned(), "j2".to_owned()];
        let g = goal(&[(0.0, [0.0, 0.0]), (0.5, [0.1, 0.2])]);
        assert_eq!(g.validate(&joints).unwrap(), vec![1, 0]);
        assert!((g.duration_s() - 0.5).abs() < 1e-12);
    }

    #[test]
    fn malformed_goals_are_refused_with_the_reason() {
        let joints = ["j1".to_owned(), "j2".to_owned()];
        let check = |g: TrajectoryGoal, words: &str| {
            let e = g.validate(&joints).unwrap_err().to_string();
            assert!(e.contains(words), "{e}");
        };
        check(goal(&[]), "no points");
        check(
            goal(&[(0.5, [0.0, 0.0]), (0.5, [0.0, 0.0])]),
            "does not increase",
        );
        check(goal(&[(-1.0, [0.0, 0.0])]), "≥ 0");
        check(goal(&[(0.1, [f64::NAN, 0.0])]), "finite");
        let mut g = goal(&[(0.1, [0.0, 0.0])]);
        g.trajectory.joint_names[0] = "j7".into();
        check(g, "no joint `j7`");
        let mut g = goal(&[(0.1, [0.0, 0.0])]);
        g.trajectory.points[0].positions_rad.pop();
        check(g, "1 positions for 2 joints");
        let mut g = goal(&[(0.1, [0.0, 0.0])]);
        g.guard = Some(WrenchGuard {
            max_force_n: 0.0,
            max_torque_nm: None,
        });
        check(g, "positive");
        let mut g = goal(&[(0.1, [0.0, 0.0])]);
        g.start_s = -1.0;
        check(g, "start time");
    }

    #[test]
    fn a_stamp_starts_the_goal_now_later_or_too_late() {
        let mut g = goal(&[(0.1, [0.0, 0.0])]);
        assert!(!g.starts_later(5.0, 1e-6).unwrap());
        g.start_s = 5.0 + 1e-9;
        assert!(!g.starts_later(5.0, 1e-6).unwrap());
        g.start_s = 5.5;
        assert!(g.starts_later(5.0, 1e-6).unwrap());
        assert_eq!(
            g.starts_later(6.0, 1e-6).unwrap_err(),
            ControllerError::StartPassed {
                start_s: 5.5,
                now_s: 6.0
            }
        );
    }

    #[test]
    fn tolerances_name_the_joint_that_is_off() {
        let mut g = goal(&[(0.1, [0.0, 0.0]), (0.2, [1.0, 1.0])]);
        g.tolerances.path.push(JointTolerance {
            name: "j1".into(),
            position_rad: 0.01,
            velocity_rad_s: 0.0,
            acceleration_rad_s2: 0.0,
        });
        g.tolerances.goal = g.tolerances.path.clone();
        assert_eq!(g.path_violation(&[0.0, 0.0], &[0.0, 0.005]), None);
        let (joint, error) = g.path_violation(&[0.0, 0.0], &[0.5, 0.02]).unwrap();
        assert_eq!(joint, "j1");
        assert!((error - 0.02).abs() < 1e-12);
        assert!(g.goal_violation(&[0.0, 1.0]).is_none());
        assert!(g.goal_violation(&[1.0, 0.9]).is_some());
    }

    #[test]
    fn the_guard_trips_at_its_limits() {
        let g = WrenchGuard {
            max_force_n: 10.0,
            max_torque_nm: Some(2.0),
        };
        assert!(!g.trips(9.9, 1.9));
        assert!(g.trips(10.0, 0.0));
        assert!(g.trips(0.0, 2.5));
    }
}
