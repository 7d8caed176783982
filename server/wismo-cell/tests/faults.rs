//! Faults armed through the action-level interface take effect at the next matching action,
//! once; failed actions carry their cause; the locate sensor measures where an object stands.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::space_lab::{cell, cell_without_radar, far_away, fine, go, world};
use wismo_cell::{
    Action, ActionLevel, ActionState, ArmedFault, FailureCause, FaultError, FaultKind, FaultState,
    target,
};
use wismo_robot::{Iso3, Point3, Vec3};

fn fault(object: &str, kind: FaultKind) -> ArmedFault {
    ArmedFault {
        object: object.into(),
        kind,
    }
}

#[test]
fn a_displaced_fault_waits_for_the_approach_of_its_object_and_locate_finds_it() {
    let w = world();
    let mut c = cell(&w);
    let offset = Vec3::new(0.0, 0.045, 0.0);
    let id = c
        .arm_fault(fault("probe_1", FaultKind::Displaced { offset_m: offset }))
        .unwrap();
    assert_eq!(id, 1);
    // An approach to another object does not match.
    let b = c.execute(&go(&w, "probe_2", "pre"));
    assert_eq!(b.state, ActionState::Completed);
    assert_eq!(c.faults()[0].state, FaultState::Armed);
    // The approach to probe_1 does; the guarded descent then stops on the displaced probe.
    c.execute(&go(&w, "probe_1", "pre"));
    assert!(matches!(
        c.faults()[0].state,
        FaultState::Triggered {
            action: "gross_motion",
            ..
        }
    ));
    c.execute(&Action::OpenGripper);
    let b = c.execute(&fine(&w, "probe_1", "grip", Some(10.0)));
    assert!(
        matches!(b.state, ActionState::StoppedOnContact { .. }),
        "{:?}",
        b.state
    );
    // A guarded stop is an outcome, not a failure of the action level.
    assert_eq!(b.failure, None);
    // Locate about the modelled grip position finds the probe where it really is.
    let around = target(&w, "probe_1", "grip", Vec3::zeros()).unwrap();
    let b = c.execute(&Action::Locate {
        around: around.clone(),
        radius_m: 0.08,
    });
    let found = b.located.expect("the probe is within the search radius");
    assert_eq!(found.object.as_deref(), Some("probe_1"));
    let modelled = w
        .object("probe_1")
        .unwrap()
        .world_from_object
        .translation
        .vector;
    let measured = found.world_from_object.translation.vector;
    assert!(
        (measured - modelled - offset).norm() < 1e-9,
        "{measured:?} vs {modelled:?}"
    );
    assert!((found.distance_m - 0.045).abs() < 1e-9);
    // Too small a radius finds nothing.
    let b = c.execute(&Action::Locate {
        around,
        radius_m: 0.01,
    });
    assert_eq!(b.located, None);
    // A fault triggers once: the next approach leaves the probe where it is.
    c.execute(&go(&w, "probe_1", "pre"));
    let b = c.execute(&Action::Locate {
        around: target(&w, "probe_1", "grip", Vec3::zeros()).unwrap(),
        radius_m: 0.08,
    });
    assert!(
        (b.located.unwrap().world_from_object.translation.vector - modelled - offset).norm() < 1e-9
    );
}

#[test]
fn an_armed_slip_makes_one_grip_slip_and_the_next_holds() {
    let w = world();
    let mut c = cell(&w);
    c.arm_fault(fault("probe_1", FaultKind::Slip)).unwrap();
    c.execute(&go(&w, "probe_1", "pre"));
    c.execute(&Action::OpenGripper);
    // Approaching does not trigger a slip: only a grip does.
    c.execute(&fine(&w, "probe_1", "grip", Some(10.0)));
    assert_eq!(c.faults()[0].state, FaultState::Armed);
    let b = c.execute(&Action::Grip { force_n: 20.0 });
    assert!(b.slip && b.holding.is_none(), "{b:?}");
    assert!(matches!(
        c.faults()[0].state,
        FaultState::Triggered { action: "grip", .. }
    ));
    c.execute(&Action::OpenGripper);
    let b = c.execute(&Action::Grip { force_n: 20.0 });
    assert!(!b.slip);
    assert_eq!(b.holding.as_deref(), Some("probe_1"));
}

#[test]
fn an_armed_missing_object_is_gone_at_its_approach() {
    let w = world();
    let mut c = cell(&w);
    c.arm_fault(fault("probe_1", FaultKind::Missing)).unwrap();
    assert!(c.bodies().any(|(n, _, _)| n == "probe_1"));
    c.execute(&go(&w, "probe_1", "pre"));
    assert!(!c.bodies().any(|(n, _, _)| n == "probe_1"));
    c.execute(&Action::OpenGripper);
    c.execute(&fine(&w, "probe_1", "grip", Some(10.0)));
    let b = c.execute(&Action::Grip { force_n: 20.0 });
    assert!(!b.object_present);
}

#[test]
fn an_armed_obstacle_appears_before_the_next_gross_motion_and_the_stop_says_contact() {
    let w = world();
    let mut c = cell_without_radar(&w);
    let pre = w.resolve("probe_1", "pre").unwrap();
    let wrist = c.robot().wrist_for_tool(&pre);
    c.arm_fault(fault(
        "crate",
        FaultKind::Obstacle {
            centre_m: Point3::new(wrist.x, wrist.y, wrist.z),
            size_m: Vec3::new(0.1, 0.1, 0.1),
        },
    ))
    .unwrap();
    // Not before a fine motion or a gripper action.
    c.execute(&Action::OpenGripper);
    assert!(!c.bodies().any(|(n, _, _)| n == "crate"));
    let b = c.execute(&go(&w, "probe_1", "pre"));
    assert!(c.bodies().any(|(n, _, _)| n == "crate"));
    assert!(matches!(b.state, ActionState::StoppedOnContact { .. }));
    let f = b
        .failure
        .expect("a gross motion that stops on contact failed");
    assert_eq!(f.cause, FailureCause::Contact);
    assert!(f.reason.contains("crate"), "{}", f.reason);
}

#[test]
fn blocked_and_failed_actions_carry_their_cause() {
    let w = world();
    let mut c = cell(&w);
    // Out of the arm's reach: the planner's goal cell is forbidden by a static reason.
    let far = far_away();
    let b = c.execute(&Action::GrossMotion {
        target: far.clone(),
    });
    let f = b.failure.expect("blocked");
    assert!(
        matches!(f.cause, FailureCause::Limits | FailureCause::Ik),
        "{f:?}"
    );
    assert!(f.reason.starts_with("no path to far away"), "{}", f.reason);
    // A fine motion straight up out of reach: IK.
    let up = c.sense().world_from_tool;
    let b = c.execute(&Action::FineMotion {
        target: wismo_cell::Target {
            name: "straight up".into(),
            world_from_tool: Iso3::from_parts(
                (up.translation.vector + Vec3::new(0.0, 0.0, 3.0)).into(),
                up.rotation,
            ),
        },
        guard: None,
    });
    assert!(
        matches!(
            b.state,
            ActionState::Blocked { .. } | ActionState::Failed { .. }
        ),
        "{:?}",
        b.state
    );
    // The arm runs into a joint limit on the way, or out of reach.
    assert!(matches!(
        b.failure.unwrap().cause,
        FailureCause::Ik | FailureCause::Limits
    ));
    // The goal inside the camera mast: the planner.
    let mast = w.object("camera_mast").unwrap().world_from_object;
    let inside = wismo_cell::Target {
        name: "inside the mast".into(),
        world_from_tool: Iso3::from_parts(
            (mast.translation.vector + Vec3::new(0.0, 0.0, 0.3)).into(),
            wismo_robot::math::hand_down(0.0),
        ),
    };
    let mut c = cell(&w);
    let b = c.execute(&Action::GrossMotion { target: inside });
    let f = b.failure.expect("blocked by the mast");
    assert_eq!(f.cause, FailureCause::Planner, "{f:?}");
    assert!(f.reason.contains("camera_mast"), "{}", f.reason);
    // No screwdriver: other.
    let b = c.execute(&Action::Screw {
        turns: 1.0,
        max_torque_nm: 1.0,
    });
    assert_eq!(b.failure.unwrap().cause, FailureCause::Other);
    // A completed action has none.
    assert_eq!(c.execute(&Action::OpenGripper).failure, None);
}

#[test]
fn bad_faults_are_refused_with_the_field() {
    let w = world();
    let mut c = cell(&w);
    assert_eq!(
        c.arm_fault(fault("nosuch", FaultKind::Missing)),
        Err(FaultError::UnknownObject("nosuch".into()))
    );
    let bad_offset = c.arm_fault(fault(
        "probe_1",
        FaultKind::Displaced {
            offset_m: Vec3::new(f64::NAN, 0.0, 0.0),
        },
    ));
    assert!(matches!(
        bad_offset,
        Err(FaultError::Invalid {
            field: "offset_m",
            ..
        })
    ));
    let clash = c.arm_fault(fault(
        "table",
        FaultKind::Obstacle {
            centre_m: Point3::new(0.5, 0.0, 1.0),
            size_m: Vec3::new(0.1, 0.1, 0.1),
        },
    ));
    assert!(matches!(
        clash,
        Err(FaultError::Invalid {
            field: "object",
            ..
        })
    ));
    let flat = c.arm_fault(fault(
        "crate",
        FaultKind::Obstacle {
            centre_m: Point3::new(0.5, 0.0, 1.0),
            size_m: Vec3::new(0.1, 0.0, 0.1),
        },
    ));
    assert!(matches!(
        flat,
        Err(FaultError::Invalid {
            field: "size_m",
            ..
        })
    ));
    assert!(c.faults().is_empty(), "a refused fault is not armed");
}
