//! Protocol faults against the MuJoCo cell: the cell killed mid-motion, the cell frozen (its
//! heartbeat lost), a motion the physical arm cannot follow (the cell aborts it on its path
//! tolerance), and the cell's own answers to a malformed message and to another version. Each
//! stops the arm and fails the action with a precise cause; the session's log keeps every
//! action up to it.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;
#[path = "common/mujoco.rs"]
mod mujoco;

use std::sync::{Arc, Mutex};
use std::time::Duration;

use wismo_cell::ActionState;
use wismo_cell::controller::{
    ErrorCode, GoalStatus, JointTrajectory, JointTrajectoryClient, Tolerances, TrajectoryGoal,
    TrajectoryPoint,
};
use wismo_cell::protocol::{ClientOptions, DriverClient};
use wismo_planning::{Event, Status};

/// Runs stow-probe on the MuJoCo cell and does `fault` to the cell's process at the 30th control
/// step of the first gross motion; returns the session's failure reason and its log.
fn fault_mid_motion(fault: &'static str) -> (String, Vec<Event>) {
    let w = common::world("space-lab");
    let plan = w.plans()[0].operations.clone();
    let cell = Arc::new(mujoco::start(&mujoco::scene(&w)));
    let mut level = mujoco::action_level(&w, &cell);
    let steps = Arc::new(Mutex::new(0usize));
    let (c, n) = (cell.clone(), steps.clone());
    level.set_tap(move |_| {
        let mut n = n.lock().unwrap();
        *n += 1;
        if *n == 30 {
            c.signal(fault);
        }
    });
    let mut s = wismo_planning::Session::new(
        w.clone(),
        &common::rules(),
        &common::operators(),
        level,
        plan,
        wismo_planning::Caps::default(),
    )
    .unwrap();
    s.run();
    let events = s.events().to_vec();
    // The session stops (and asks what to do) with the failed action's cause.
    let reason = match s.status() {
        Status::Failed(wismo_planning::FailedAt { reason, .. }) => reason.clone(),
        Status::NeedsInstruction(q) => q.failure.as_ref().expect("the cause").reason.clone(),
        other => panic!("{other:?}"),
    };
    // The log has the failed motion, with the cause, and every control step the cell
    // reported before the fault.
    let failed = events
        .iter()
        .find_map(|e| match e {
            Event::ActionExecuted { batch }
                if matches!(batch.state, ActionState::Failed { .. }) =>
            {
                Some(batch.clone())
            }
            _ => None,
        })
        .expect("the failed action is in the log");
    assert_eq!(failed.action, "gross_motion");
    assert!(failed.motion.len() >= 30, "{}", failed.motion.len());
    assert!(failed.failure.is_some());
    (reason, events)
}

#[test]
fn the_cell_killed_mid_motion_fails_the_motion_with_the_lost_link() {
    let (reason, _) = fault_mid_motion("KILL");
    assert!(reason.contains("link"), "{reason}");
}

#[test]
fn a_frozen_cell_misses_its_heartbeats_and_fails_the_motion() {
    let (reason, _) = fault_mid_motion("STOP");
    assert!(reason.contains("heartbeat periods"), "{reason}");
}

#[test]
fn a_motion_the_physical_arm_cannot_follow_is_aborted_on_its_path_tolerance() {
    let w = common::world("space-lab");
    let cell = mujoco::start(&mujoco::scene(&w));
    let mut client = DriverClient::connect(&cell.url, ClientOptions::default()).unwrap();
    let q = client.joint_state().unwrap().positions_rad;
    let mut jump = q.clone();
    jump[1] += 0.5;
    let point = |positions_rad: Vec<f64>, t: f64| TrajectoryPoint {
        positions_rad,
        velocities_rad_s: Vec::new(),
        accelerations_rad_s2: Vec::new(),
        time_from_start_s: t,
    };
    let names = client.joint_names();
    client
        .send_goal(TrajectoryGoal {
            trajectory: JointTrajectory {
                joint_names: names.clone(),
                // Half a radian in 5 ms: 100 rad/s, far past what the drives can do.
                points: vec![point(q, 0.0), point(jump, 0.005)],
            },
            tolerances: Tolerances {
                path: names
                    .iter()
                    .map(|n| wismo_cell::controller::JointTolerance {
                        name: n.clone(),
                        position_rad: 0.05,
                        velocity_rad_s: 0.0,
                        acceleration_rad_s2: 0.0,
                    })
                    .collect(),
                ..Tolerances::default()
            },
            guard: None,
            start_s: 0.0,
        })
        .unwrap();
    let status = loop {
        let f = client.next_feedback().unwrap();
        if f.status.is_final() {
            break f.status;
        }
    };
    let GoalStatus::Aborted { code, reason } = status else {
        panic!("{status:?}")
    };
    assert_eq!(code, ErrorCode::PathToleranceViolated);
    assert!(reason.contains("off its path"), "{reason}");
}

#[test]
fn the_cell_answers_bad_input_and_another_version_as_the_protocol_says() {
    let w = common::world("space-lab");
    let cell = mujoco::start(&mujoco::scene(&w));
    let read = |ws: &mut tungstenite::WebSocket<_>| -> serde_json::Value {
        loop {
            if let tungstenite::Message::Text(t) = ws.read().unwrap() {
                let v: serde_json::Value = serde_json::from_str(t.as_str()).unwrap();
                if v["type"] != "heartbeat"
                    && v["type"] != "joint_state"
                    && v["type"] != "wrench_stamped"
                {
                    return v;
                }
            }
        }
    };
    let (mut ws, _) = tungstenite::connect(cell.url.as_str()).unwrap();
    let hello = |version: u32| {
        tungstenite::Message::text(
            serde_json::json!({"type": "hello", "protocol": "wismo-driver", "version": version,
                               "client": "test"})
            .to_string(),
        )
    };
    ws.send(hello(2)).unwrap();
    let answer = read(&mut ws);
    assert_eq!(answer["type"], "version_mismatch", "{answer}");
    assert_eq!(answer["supported"], serde_json::json!([1]));
    drop(ws);
    std::thread::sleep(Duration::from_millis(100));
    let (mut ws, _) = tungstenite::connect(cell.url.as_str()).unwrap();
    ws.send(hello(1)).unwrap();
    assert_eq!(read(&mut ws)["type"], "welcome");
    ws.send(tungstenite::Message::text("{\"type\": \"follow_joint_traj"))
        .unwrap();
    let answer = read(&mut ws);
    assert_eq!(answer["type"], "error", "{answer}");
    assert!(
        answer["message"].as_str().unwrap().contains("malformed"),
        "{answer}"
    );
}
