//! The space-lab handling with industrial arms with offsets (the KUKA KR 6 R900 with in-plane
//! shoulder and elbow offsets in `worlds/space-lab-kr6`, the PUMA 560 with its lateral shoulder
//! offset in `worlds/space-lab-puma`): `stow-all` runs end to end on the simulated cell with the
//! hand-written rules, every gross motion collision-free and reporting its kinematic branch.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::sync::Arc;

use common::{session, world};
use wismo_cell::ActionState;
use wismo_planning::{Event, Status};
use wismo_robot::{KinematicState, World};

#[test]
fn stow_all_and_fill_freezer_complete_with_the_kr6_r900() {
    let w = world("space-lab-kr6");
    let g = w.robot().arm_geometry().expect("closed form");
    assert!(
        g.shoulder_offset_m > 0.0 && g.elbow_offset_m > 0.0,
        "an arm with offsets"
    );
    run_plan(&w, "stow-all");
    run_plan(&w, "fill-freezer");
}

#[test]
fn stow_all_and_fill_freezer_complete_with_the_puma_560() {
    let w = world("space-lab-puma");
    let g = w.robot().arm_geometry().expect("closed form");
    assert!(
        g.lateral_offset_m.abs() > 0.1 && g.elbow_offset_m > 0.0,
        "an arm with a lateral shoulder offset"
    );
    run_plan(&w, "stow-all");
    run_plan(&w, "fill-freezer");
}

/// Runs one of the world's plans on the simulated cell: it completes, every gross motion
/// completed with clearance, on the world's branches.
fn run_plan(w: &Arc<World>, name: &str) {
    let plan = w
        .plans()
        .iter()
        .find(|p| p.name == name)
        .expect("the plan is in the world");
    let mut s = session(w, plan.operations.clone());
    s.run();
    if *s.status() != Status::Completed {
        for e in s.events() {
            eprintln!("{e:?}");
        }
        panic!("{}: {name} not completed: {:?}", w.name(), s.status());
    }
    let mut gross = 0;
    let mut changes = 0;
    for e in s.events() {
        if let Event::ActionExecuted { batch } = e
            && batch.action == "gross_motion"
        {
            assert_eq!(batch.state, ActionState::Completed);
            let planned = batch.planned.as_ref().expect("a planned path");
            assert!(planned.min_clearance_m > 0.0);
            // Each motion names its branches; a change of branch is its own motion between
            // two of them.
            assert!(!planned.branches.is_empty());
            assert!(planned.branches.iter().all(|b| w.branches().contains(b)));
            changes += planned.branches.len() - 1;
            gross += 1;
        }
    }
    assert!(gross >= 6, "{gross} gross motions");
    eprintln!(
        "{} {name}: {gross} gross motions, {changes} changes of branch",
        w.name()
    );
    if w.branches() == [KinematicState::default()] {
        assert_eq!(changes, 0);
    }
}
