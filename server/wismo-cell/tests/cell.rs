//! The simulated cell executing the elementary actions of `put, probe_1, freezer` by hand, and
//! the injected faults showing up in the sensor batch.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::space_lab::{cell, cell_without_radar, far_away, fine, go, world};
use wismo_cell::{Action, ActionLevel, ActionState, Fault, ForceGuard, SimulatedCell, target};
use wismo_robot::{Iso3, Vec3};

fn run(cell: &mut SimulatedCell, action: Action) -> wismo_cell::SensorBatch {
    let b = cell.execute(&action);
    println!(
        "{:<14} {:?} F={:.1} N width={:.3} holding={:?}",
        b.action,
        b.state,
        b.force_n.norm(),
        b.gripper_width_m,
        b.holding
    );
    b
}

#[test]
fn put_probe_into_freezer_step_by_step() {
    let w = world();
    let mut c = cell(&w);
    let b = run(&mut c, go(&w, "probe_1", "pre"));
    assert_eq!(b.state, ActionState::Completed);
    assert!(b.planned.is_some() && b.motion.len() > 2);
    assert_eq!(run(&mut c, Action::OpenGripper).gripper_width_m, 0.10);
    let b = run(&mut c, fine(&w, "probe_1", "grip", Some(10.0)));
    assert_eq!(
        b.state,
        ActionState::Completed,
        "the open jaws straddle the probe"
    );
    assert!(b.object_present);
    let b = run(&mut c, Action::Grip { force_n: 20.0 });
    assert_eq!(b.holding.as_deref(), Some("probe_1"));
    assert!((b.gripper_width_m - 0.04).abs() < 1e-9);
    assert!(!b.slip);
    assert_eq!(
        run(&mut c, fine(&w, "probe_1", "pre", None)).state,
        ActionState::Completed
    );
    let b = run(&mut c, go(&w, "freezer", "pre"));
    assert_eq!(b.state, ActionState::Completed, "{:?}", b.state);
    // Down past the place position until the probe touches the freezer's top.
    let below = target(&w, "freezer", "place", Vec3::new(0.0, 0.0, -0.03)).unwrap();
    let b = run(
        &mut c,
        Action::FineMotion {
            target: below,
            guard: Some(ForceGuard { max_force_n: 15.0 }),
        },
    );
    match &b.state {
        ActionState::StoppedOnContact { force_n, with } => {
            assert!(*force_n >= 15.0);
            assert_eq!(with.as_deref(), Some("freezer"));
        }
        other => panic!("expected a stop on contact, got {other:?}"),
    }
    let b = run(&mut c, Action::OpenGripper);
    assert_eq!(b.holding, None);
    let probe = c.bodies().find(|(n, _, _)| *n == "probe_1").unwrap().2;
    // The probe stands on the freezer's top face (0.55 m), over the freezer.
    assert!(
        (probe.translation.vector.z - 0.55).abs() < 1e-6,
        "{}",
        probe.translation.vector
    );
    let freezer = w
        .object("freezer")
        .unwrap()
        .world_from_object
        .translation
        .vector;
    assert!((probe.translation.vector.xy() - freezer.xy()).norm() < 0.01);
    assert_eq!(
        run(&mut c, fine(&w, "freezer", "pre", None)).state,
        ActionState::Completed
    );
}

#[test]
fn missing_object_is_seen_by_the_gripper() {
    let w = world();
    let mut c = cell(&w);
    c.inject(Fault::MissingObject {
        object: "probe_1".into(),
    })
    .unwrap();
    run(&mut c, go(&w, "probe_1", "pre"));
    run(&mut c, Action::OpenGripper);
    let b = run(&mut c, fine(&w, "probe_1", "grip", Some(10.0)));
    assert!(!b.object_present);
    let b = run(&mut c, Action::Grip { force_n: 20.0 });
    assert_eq!(b.holding, None);
    assert_eq!(b.gripper_width_m, 0.0, "closed on nothing");
}

#[test]
fn slippery_object_slips() {
    let w = world();
    let mut c = cell(&w);
    c.inject(Fault::Slip {
        object: "probe_2".into(),
    })
    .unwrap();
    run(&mut c, go(&w, "probe_2", "pre"));
    run(&mut c, Action::OpenGripper);
    run(&mut c, fine(&w, "probe_2", "grip", Some(10.0)));
    let b = run(&mut c, Action::Grip { force_n: 20.0 });
    assert!(b.slip);
    assert_eq!(b.holding, None);
    // Too little force slips too, even on a normal probe: 2·0.5·1 N < 0.35 kg · g.
    let mut c = cell(&w);
    run(&mut c, go(&w, "probe_3", "pre"));
    run(&mut c, Action::OpenGripper);
    run(&mut c, fine(&w, "probe_3", "grip", Some(10.0)));
    assert!(run(&mut c, Action::Grip { force_n: 1.0 }).slip);
}

#[test]
fn displaced_object_stops_a_guarded_approach() {
    let w = world();
    let mut c = cell(&w);
    c.inject(Fault::Displaced {
        object: "probe_1".into(),
        offset_m: Vec3::new(0.0, 0.045, 0.0),
    })
    .unwrap();
    run(&mut c, go(&w, "probe_1", "pre"));
    run(&mut c, Action::OpenGripper);
    let b = run(&mut c, fine(&w, "probe_1", "grip", Some(10.0)));
    assert!(
        matches!(b.state, ActionState::StoppedOnContact { .. }),
        "{:?}",
        b.state
    );
}

#[test]
fn unexpected_obstacle_stops_a_gross_motion() {
    let w = world();
    // With the radar off, nothing reports the box: the wrist force stops the arm.
    let mut c = cell_without_radar(&w);
    // An unmodelled box right over the rack, where the arm will arrive.
    let pre = w.resolve("probe_1", "pre").unwrap();
    let wrist = c.robot().wrist_for_tool(&pre);
    c.inject(Fault::UnexpectedObstacle {
        name: "crate".into(),
        world_from_box: Iso3::translation(wrist.x, wrist.y, wrist.z),
        half_extents_m: Vec3::new(0.05, 0.05, 0.05),
    })
    .unwrap();
    let b = run(&mut c, go(&w, "probe_1", "pre"));
    match b.state {
        ActionState::StoppedOnContact { with, .. } => assert_eq!(with.as_deref(), Some("crate")),
        other => panic!("expected a contact stop, got {other:?}"),
    }
}

#[test]
fn unreachable_gross_target_is_blocked() {
    let w = world();
    let mut c = cell(&w);
    let far = far_away();
    let b = c.execute(&Action::GrossMotion { target: far });
    assert!(
        matches!(b.state, ActionState::Blocked { .. }),
        "{:?}",
        b.state
    );
}
