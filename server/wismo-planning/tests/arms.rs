//! The space-lab handling with an industrial arm with shoulder and elbow offsets (KUKA KR 6
//! R900 in `worlds/space-lab-kr6`): `stow-all` runs end to end on the simulated cell with the
//! hand-written rules, every gross motion collision-free and reporting its kinematic branch.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::sync::Arc;

use wismo_cell::{ActionState, CellConfig, SimulatedCell};
use wismo_knowledge::{RuleBase, load};
use wismo_planning::{Caps, Event, Session, Status};
use wismo_robot::{KinematicState, World};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn rules() -> RuleBase {
    let dir = root().join("rules/handling");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|e| e == "rules"))
        .collect();
    files.sort();
    let texts: Vec<(String, String)> = files
        .iter()
        .map(|p| (p.display().to_string(), std::fs::read_to_string(p).unwrap()))
        .collect();
    let sources: Vec<(&str, &str)> = texts
        .iter()
        .map(|(a, b)| (a.as_str(), b.as_str()))
        .collect();
    let loaded = load(&sources);
    assert!(loaded.diagnostics.is_empty(), "the shipped rules load");
    loaded.rules
}

#[test]
fn stow_all_completes_with_the_kr6_r900() {
    let w = Arc::new(World::load(&root().join("worlds/space-lab-kr6")).unwrap());
    let g = w.robot().arm_geometry().expect("closed form");
    assert!(
        g.shoulder_offset_m > 0.0 && g.elbow_offset_m > 0.0,
        "an arm with offsets"
    );
    stow_all(&w);
}

fn stow_all(w: &Arc<World>) {
    let plan = w
        .plans()
        .iter()
        .find(|p| p.name == "stow-all")
        .expect("stow-all");
    let cell = SimulatedCell::new(w, CellConfig::default()).unwrap();
    let mut s = Session::new(
        w.clone(),
        &rules(),
        cell,
        plan.operations.clone(),
        Caps::default(),
    )
    .unwrap();
    s.run();
    if *s.status() != Status::Completed {
        for e in s.events() {
            eprintln!("{e:?}");
        }
        panic!("not completed: {:?}", s.status());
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
        "{}: {gross} gross motions, {changes} changes of branch",
        w.name()
    );
    if w.branches() == [KinematicState::default()] {
        assert_eq!(changes, 0);
    }
}
