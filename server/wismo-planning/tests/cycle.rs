//! The planning–acting–perception cycle executing the shipped worlds' plans with the
//! hand-written rule bases on the simulated cell.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::sync::Arc;

use wismo_cell::{ActionState, CellConfig, Fault, SimulatedCell};
use wismo_knowledge::{RuleBase, load};
use wismo_planning::{Caps, Event, Session, Status};
use wismo_robot::{Operation, World};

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
    for d in &loaded.diagnostics {
        eprintln!("{d}");
    }
    assert!(
        loaded.diagnostics.is_empty(),
        "the shipped rules load without diagnostics"
    );
    loaded.rules
}

fn world(name: &str) -> Arc<World> {
    Arc::new(World::load(&root().join("worlds").join(name)).unwrap())
}

fn session(world: &Arc<World>, plan: Vec<Operation>) -> Session<SimulatedCell> {
    let cell = SimulatedCell::new(world, CellConfig::default()).unwrap();
    Session::new(world.clone(), &rules(), cell, plan, Caps::default()).unwrap()
}

fn print_log(s: &Session<SimulatedCell>) {
    for e in s.events() {
        match e {
            Event::OperationStarted { index, op } => {
                eprintln!("== {index}: {}, {}, {}", op.operator, op.gripped, op.target)
            }
            Event::ActionSelected { action, rule } => {
                eprintln!("   {rule} -> {}", describe(action))
            }
            Event::ActionExecuted { batch } => {
                eprintln!("      {:?} F={:.1}", batch.state, batch.force_n.norm())
            }
            Event::StateChanged {
                subject,
                attribute,
                value,
            } => eprintln!("      set {subject}.{attribute} = {value}"),
            Event::Status(s) => eprintln!("   status {s:?}"),
            _ => {}
        }
    }
}

fn describe(a: &wismo_cell::Action) -> String {
    match a {
        wismo_cell::Action::GrossMotion { target } => format!("gross_motion {}", target.name),
        wismo_cell::Action::FineMotion { target, guard } => {
            format!("fine_motion {} {guard:?}", target.name)
        }
        other => format!("{other:?}"),
    }
}

fn assert_completed(s: &Session<SimulatedCell>) {
    if *s.status() != Status::Completed {
        print_log(s);
        panic!("not completed: {:?}", s.status());
    }
    // Every gross motion was collision-free: no executed motion stopped on contact unexpectedly.
    for e in s.events() {
        if let Event::ActionExecuted { batch } = e {
            if batch.action == "gross_motion" {
                assert_eq!(batch.state, ActionState::Completed);
                assert!(
                    batch
                        .planned
                        .as_ref()
                        .is_some_and(|p| p.min_clearance_m > 0.0)
                );
            }
        }
    }
}

#[test]
fn put_probe_into_freezer() {
    let w = world("space-lab");
    let mut s = session(&w, w.plans()[0].operations.clone());
    s.run();
    assert_completed(&s);
    let state = s.state();
    assert!(
        state.contains(&("probe_1.location".into(), "freezer".into())),
        "{state:?}"
    );
    let probe = s
        .cell()
        .bodies()
        .find(|(n, _, _)| *n == "probe_1")
        .unwrap()
        .2;
    assert!(
        (probe.translation.vector.z - 0.55).abs() < 1e-3,
        "on the freezer: {}",
        probe.translation.vector
    );
}

#[test]
fn space_lab_stow_all() {
    let w = world("space-lab");
    let mut s = session(&w, w.plans()[1].operations.clone());
    s.run();
    assert_completed(&s);
}

#[test]
fn assembly_peg_in_hole_and_screwing() {
    let w = world("assembly");
    for plan in w.plans() {
        let mut s = session(&w, plan.operations.clone());
        s.run();
        assert_completed(&s);
    }
}
