//! The driver protocol's client ([`DriverClient`]) under the action level, against a peer
//! that serves the simulated controller over a loopback WebSocket: faithful, the actions do
//! what they do on the simulator in process; faulty, each fault — the link dropped mid-motion,
//! the heartbeat lost, late feedback, a path tolerance violated, a malformed or out-of-order
//! message, another version, a peer that ignores the force guard — stops the arm and fails
//! the action with its cause, every feedback the peer sent before it is in the action's
//! motion, and the next action connects again and goes on from where the arm stands.

#![allow(clippy::unwrap_used, clippy::expect_used)] // Tests: a failure should stop loudly.

mod common;

use std::time::Duration;

use common::peer::{Misbehave, Peer};
use common::space_lab::{reach_probe_1, to, world};
use wismo_cell::controller::ControllerError;
use wismo_cell::protocol::{ClientOptions, DriverClient};
use wismo_cell::{
    Action, ActionLevel, ActionState, CellConfig, CellScenes, ControlledCell, Fault, ForceGuard,
    SimController, SimulatedCell,
};
use wismo_robot::{Vec3, World};

fn options() -> ClientOptions {
    ClientOptions {
        answer_timeout: Duration::from_secs(5),
        feedback_timeout: Duration::from_millis(300),
    }
}

/// The action level over a client of a peer serving a fresh simulated cell of `w`.
fn over_peer(
    w: &World,
    misbehave: Misbehave,
    sim: impl FnOnce(&mut SimController),
) -> (Peer, ControlledCell<DriverClient>) {
    let mut controller = SimController::new(w, CellConfig::default());
    sim(&mut controller);
    let peer = Peer::spawn(controller, misbehave);
    let client = DriverClient::connect(&peer.url, options()).unwrap();
    let cfg = CellConfig::default();
    let scenes = CellScenes::for_world(w, &cfg.cspace).unwrap();
    let cell = ControlledCell::over(client, w, cfg, scenes).unwrap();
    (peer, cell)
}

fn reason(state: &ActionState) -> String {
    match state {
        ActionState::Failed { reason } | ActionState::Blocked { reason } => reason.clone(),
        other => panic!("the action did not fail: {other:?}"),
    }
}

#[test]
fn over_a_faithful_peer_the_actions_are_the_simulators() {
    let w = world();
    let (peer, mut remote) = over_peer(&w, Misbehave::Nothing, |_| {});
    let mut local = SimulatedCell::new(&w, CellConfig::default()).unwrap();
    let [reach, open, descend] = reach_probe_1(&w);
    let actions = [
        reach,
        open,
        descend,
        Action::Grip { force_n: 20.0 },
        Action::FineMotion {
            target: to(&w, "probe_1", "pre"),
            guard: None,
        },
    ];
    for a in &actions {
        let r = remote.execute(a);
        let l = local.execute(a);
        assert_eq!(r.state, l.state, "{}: {:?}", a.kind(), r.failure);
        // The same goals, followed the same way: the same joints at the same times.
        assert_eq!(r.motion.len(), l.motion.len(), "{}", a.kind());
        for ((tr, qr), (tl, ql)) in r.motion.iter().zip(&l.motion) {
            assert!((tr - tl).abs() < 1e-6, "{}: {tr} vs {tl}", a.kind());
            for j in 0..6 {
                assert!((qr[j] - ql[j]).abs() < 1e-9, "{}", a.kind());
            }
        }
        assert!((r.gripper_width_m - l.gripper_width_m).abs() < 1e-9);
    }
    assert_eq!(remote.holding(), Some("probe_1"));
    let log = peer.log();
    assert_eq!(log.connections, 1);
    assert!(log.heartbeats >= 1, "{log:?}");
}

/// Runs a gross motion to the rack against a peer that misbehaves after `after` feedback
/// messages, and returns the failed action's reason, with the peer's log and the cell.
fn fault_mid_motion(misbehave: Misbehave) -> (String, Peer, ControlledCell<DriverClient>, usize) {
    let w = world();
    let (peer, mut cell) = over_peer(&w, misbehave, |_| {});
    let b = cell.execute(&Action::GrossMotion {
        target: to(&w, "probe_1", "pre"),
    });
    let why = reason(&b.state);
    assert_eq!(
        b.failure.as_ref().map(|f| f.reason.as_str()),
        Some(why.as_str())
    );
    // Nothing acknowledged is lost: every feedback the peer sent before the fault is a
    // control step of the action's motion (after the start).
    let sent = peer.log().feedback_sent;
    assert!(sent >= 5, "the fault came mid-motion ({sent} feedback)");
    (why, peer, cell, b.motion.len())
}

#[test]
fn a_link_dropped_mid_motion_fails_the_motion_and_the_next_action_connects_again() {
    let (why, peer, mut cell, steps) = fault_mid_motion(Misbehave::Disconnect { after: 20 });
    assert!(
        why.contains("the link broke") || why.contains("closed"),
        "{why}"
    );
    assert_eq!(steps, 21, "the start and the 20 feedback steps");
    let stood = cell.joints();
    // The next action reconnects; the peer (the same arm) reports where it stands.
    let w = world();
    let b = cell.execute(&Action::Sense(wismo_cell::SensorFunction::ForceTorque));
    assert_eq!(b.state, ActionState::Completed, "{:?}", b.failure);
    assert_eq!(cell.controller().connections(), 2);
    assert_eq!(peer.log().connections, 2);
    assert_eq!(cell.joints(), stood);
    let b = cell.execute(&Action::GrossMotion {
        target: to(&w, "probe_1", "pre"),
    });
    assert_eq!(b.state, ActionState::Completed, "{:?}", b.failure);
}

#[test]
fn a_lost_heartbeat_fails_the_motion_within_three_periods() {
    let started = std::time::Instant::now();
    let (why, _peer, cell, steps) = fault_mid_motion(Misbehave::Silent { after: 15 });
    assert!(why.contains("heartbeat periods"), "{why}");
    assert_eq!(steps, 16);
    assert!(cell.controller().lost().is_some());
    assert!(started.elapsed() < Duration::from_secs(20));
}

#[test]
fn late_feedback_stops_the_arm_and_fails_the_motion() {
    let (why, peer, _cell, steps) = fault_mid_motion(Misbehave::LateFeedback {
        after: 10,
        delay: Duration::from_millis(900),
    });
    assert!(why.contains("feedback of goal"), "{why}");
    assert_eq!(steps, 11);
    // The arm was told to stop.
    peer.log_once(|l| l.stops >= 1);
}

#[test]
fn a_violated_path_tolerance_is_caught_on_our_side() {
    let (why, peer, _cell, steps) = fault_mid_motion(Misbehave::OffPath { after: 12 });
    assert!(
        why.contains("code -4") && why.contains("off its path"),
        "{why}"
    );
    assert!(why.contains("cancelled by the client"), "{why}");
    assert!(steps >= 13);
    peer.log_once(|l| l.cancels >= 1);
}

#[test]
fn a_malformed_message_ends_the_link_with_the_readers_words() {
    let (why, _peer, _cell, steps) = fault_mid_motion(Misbehave::Malformed { after: 8 });
    assert!(
        why.contains("broke the protocol") && why.contains("malformed"),
        "{why}"
    );
    assert!(why.contains("line 1 column"), "{why}");
    assert_eq!(steps, 9);
}

#[test]
fn a_perceived_box_that_is_not_one_ends_the_link_naming_it() {
    let (why, _peer, _cell, steps) = fault_mid_motion(Misbehave::BadBox { after: 8 });
    assert!(
        why.contains("broke the protocol") && why.contains("wismo_detected_boxes"),
        "{why}"
    );
    assert!(why.contains("bad detected box: `box_1`"), "{why}");
    assert_eq!(steps, 9);
}

#[test]
fn feedback_for_a_goal_never_sent_is_out_of_order() {
    let (why, _peer, _cell, steps) = fault_mid_motion(Misbehave::OutOfOrder { after: 8 });
    assert!(
        why.contains("out-of-order") && why.contains("of goal"),
        "{why}"
    );
    assert_eq!(steps, 9);
}

#[test]
fn a_driver_of_another_version_is_refused_at_the_handshake() {
    let w = world();
    let peer = Peer::spawn(
        SimController::new(&w, CellConfig::default()),
        Misbehave::WrongVersion,
    );
    let e = DriverClient::connect(&peer.url, options()).err().unwrap();
    assert!(
        matches!(&e, ControllerError::Protocol(m) if m.contains("version mismatch") && m.contains("[2]")),
        "{e}"
    );
}

#[test]
fn our_side_enforces_the_force_guard_when_the_driver_does_not() {
    let w = world();
    // probe_1 stands 4.5 cm off: the descent meets its top, the peer does not guard.
    let (peer, mut cell) = over_peer(&w, Misbehave::IgnoresGuard, |sim| {
        sim.inject(Fault::Displaced {
            object: "probe_1".into(),
            offset_m: Vec3::new(0.0, 0.045, 0.0),
        })
        .unwrap();
    });
    for a in [
        Action::GrossMotion {
            target: to(&w, "probe_1", "pre"),
        },
        Action::OpenGripper,
    ] {
        assert_eq!(cell.execute(&a).state, ActionState::Completed);
    }
    let b = cell.execute(&Action::FineMotion {
        target: to(&w, "probe_1", "grip"),
        guard: Some(ForceGuard { max_force_n: 10.0 }),
    });
    let ActionState::StoppedOnContact { force_n, .. } = b.state else {
        panic!("{:?}", b.state)
    };
    // Our side cancelled at the first streamed wrench past the limit: one control step of
    // the fine motion (2 mm at 20 000 N/m is 40 N) is the most it can overshoot.
    assert!((10.0..=50.0).contains(&force_n), "{force_n}");
    peer.log_once(|l| l.cancels >= 1);
}
