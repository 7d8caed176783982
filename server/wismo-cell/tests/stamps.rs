//! A goal's start time (`trajectory.header.stamp`, ROS 2's joint trajectory controller
//! semantics) over the driver protocol, against the test peer serving the simulated
//! controller at the wall clock's pace: a replacement stamped ahead is followed only from its
//! stamp (until then the arm goes on along the goal it replaces), and one whose stamp has
//! passed is refused with `OLD_HEADER_TIMESTAMP` while the goal under way goes on.

#![allow(clippy::unwrap_used, clippy::expect_used)] // Tests: a failure should stop loudly.

mod common;

use std::time::Duration;

use common::peer::{Misbehave, Peer};
use common::space_lab::world;
use wismo_cell::controller::{
    ControllerError, Feedback, GoalStatus, JointTrajectory, JointTrajectoryClient, Tolerances,
    TrajectoryGoal, TrajectoryPoint,
};
use wismo_cell::protocol::{ClientOptions, DriverClient};
use wismo_cell::{CellConfig, SimController};

/// The control step of the goals, seconds.
const STEP_S: f64 = 0.01;

/// A motion of the first joint from `q0` by `rise_rad` in `duration_s`, the other joints
/// standing, in points one control step apart, starting at `start_s` (0: now).
struct Ramp {
    q0: Vec<f64>,
    rise_rad: f64,
    duration_s: f64,
}

impl Ramp {
    /// The joints `t_s` into the motion.
    fn at(&self, t_s: f64) -> Vec<f64> {
        let mut q = self.q0.clone();
        q[0] += self.rise_rad * (t_s / self.duration_s).clamp(0.0, 1.0);
        q
    }

    fn goal(&self, names: &[String], start_s: f64) -> TrajectoryGoal {
        let steps = (self.duration_s / STEP_S).round() as u32;
        TrajectoryGoal {
            trajectory: JointTrajectory {
                joint_names: names.to_vec(),
                points: (0..=steps)
                    .map(|k| {
                        let t = STEP_S * f64::from(k);
                        TrajectoryPoint {
                            positions_rad: self.at(t),
                            velocities_rad_s: Vec::new(),
                            accelerations_rad_s2: Vec::new(),
                            time_from_start_s: t,
                        }
                    })
                    .collect(),
            },
            tolerances: Tolerances::default(),
            guard: None,
            start_s,
        }
    }
}

fn next(client: &mut DriverClient) -> Feedback {
    let f = client.next_feedback().unwrap();
    assert!(
        !matches!(f.status, GoalStatus::Aborted { .. }),
        "{:?}",
        f.status
    );
    f
}

#[test]
fn a_replacement_stamped_ahead_starts_at_its_stamp_and_one_stamped_in_the_past_is_refused() {
    let w = world();
    // At the wall clock's pace, so that a stamp 0.3 s ahead is still ahead when it arrives.
    let cfg = CellConfig {
        pace: Some(1.0),
        ..CellConfig::default()
    };
    let peer = Peer::spawn(SimController::new(&w, cfg), Misbehave::Nothing);
    let options = ClientOptions {
        answer_timeout: Duration::from_secs(5),
        feedback_timeout: Duration::from_secs(1),
    };
    let mut client = DriverClient::connect(&peer.url, options).unwrap();
    let names = client.joint_names();
    let old = Ramp {
        q0: client.joint_state().unwrap().positions_rad,
        rise_rad: 0.5,
        duration_s: 2.0,
    };
    client.send_goal(old.goal(&names, 0.0)).unwrap();
    let mut f = next(&mut client);
    // The old goal's start on the controller's clock.
    let old_start_s = f.actual.time_s - f.time_from_start_s;
    while f.time_from_start_s < 0.3 {
        f = next(&mut client);
    }

    // Stamped 0.1 s ago: refused, and the old goal goes on.
    let late = Ramp {
        q0: old.at(f.time_from_start_s - 0.1),
        rise_rad: -0.3,
        duration_s: 1.0,
    };
    let err = client
        .send_goal(late.goal(&names, f.actual.time_s - 0.1))
        .unwrap_err();
    assert!(
        matches!(err, ControllerError::StartPassed { .. }),
        "{err:?}"
    );
    let before = f.time_from_start_s;
    let f = next(&mut client);
    assert!(f.time_from_start_s > before, "the old goal stopped");
    let t_old = f.actual.time_s - old_start_s;
    assert!((f.actual.positions_rad[0] - old.at(t_old)[0]).abs() < 1e-9);

    // Stamped 0.3 s ahead, on the old goal's control steps: taken, and followed from there.
    let stamp_s = old_start_s + ((f.actual.time_s + 0.3 - old_start_s) / STEP_S).round() * STEP_S;
    let new = Ramp {
        q0: old.at(stamp_s - old_start_s),
        rise_rad: -0.2,
        duration_s: 0.5,
    };
    client.send_goal(new.goal(&names, stamp_s)).unwrap();
    let (mut on_old, mut on_new) = (0, 0);
    loop {
        let f = next(&mut client);
        let time_s = f.actual.time_s;
        let q1 = f.actual.positions_rad[0];
        if time_s < stamp_s - 1e-9 {
            // Before the stamp: the old goal's motion, reported at the new goal's time 0.
            assert!(
                (q1 - old.at(time_s - old_start_s)[0]).abs() < 1e-9,
                "{time_s}"
            );
            assert!((q1 - new.at(0.0)[0]).abs() > 1e-6 || time_s > stamp_s - 0.05);
            assert_eq!(f.time_from_start_s, 0.0);
            on_old += 1;
        } else {
            // From the stamp on: the new goal, turning back.
            assert!((q1 - new.at(time_s - stamp_s)[0]).abs() < 1e-9, "{time_s}");
            on_new += 1;
        }
        if f.status == GoalStatus::Succeeded {
            break;
        }
    }
    assert!(
        on_old > 3 && on_new > 3,
        "{on_old} before the stamp, {on_new} after"
    );
    let end = client.joint_state().unwrap().positions_rad[0];
    assert!((end - new.at(new.duration_s)[0]).abs() < 1e-9);
    assert!((end - old.at(old.duration_s)[0]).abs() > 0.1);
}
