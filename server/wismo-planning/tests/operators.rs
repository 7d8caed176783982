//! Operators as data: a verb the repository does not ship, declared in rule text, is checked
//! and run like the shipped ones — its classes, its goal and its checks are what the plan
//! check and the cycle use.

#![allow(clippy::unwrap_used, clippy::expect_used)] // Tests: a failure should stop loudly.

mod common;

use common::{operators, rules, world};
use wismo_cell::{CellConfig, SimulatedCell};
use wismo_planning::{Caps, Event, Operators, Session, Status, check_plan, parse_plan_text};

/// `inspect` (hold the part up to the camera mast, then put it back) and `stash` (put the
/// part into a container, checking for room first), beside the shipped operators.
const DECLARED: &str = r#"
operator inspect
  summary "hold the gripped part in front of the target camera, then put it back"
  roles gripped ?g isa part, target ?t isa mast
  goal state ?g.inspected_at == ?t
       state gripper.holding == none
       state robot.at == pre(?g)

operator stash
  summary "stash the gripped part in the target container"
  roles gripped ?g isa part, target ?t isa container
  goal state ?g.location == ?t, state gripper.holding == none
  check room(?t, ?g)

# A put that does not check for room: only a declared check refuses.
operator squeeze
  summary "put the gripped part into the container whether or not it has room"
  roles gripped ?g isa part, target ?t isa container
  goal state ?g.location == ?t, state gripper.holding == none
"#;

fn with_declared() -> Operators {
    let extra = Operators::load(&[("declared.rules", DECLARED)]).unwrap();
    operators()
        .with(&extra.iter().cloned().collect::<Vec<_>>())
        .unwrap()
}

#[test]
fn a_declared_verb_passes_the_plan_check_and_an_unknown_one_names_the_declared() {
    let w = world("space-lab");
    let ops = with_declared();
    let plan = parse_plan_text("inspect, probe_1, camera_mast\n").unwrap();
    check_plan(&w, &ops, &plan).unwrap();
    // The shipped operators alone do not know it.
    let errors = check_plan(&w, &operators(), &plan).unwrap_err();
    assert_eq!(
        errors[0].reason,
        "unknown operator `inspect` (known: get, put, place, insert, mate, remove, pick_tool, \
         return_tool, screw, unscrew)"
    );
    let errors = check_plan(
        &w,
        &ops,
        &parse_plan_text("juggle, probe_1, camera_mast\n").unwrap(),
    )
    .unwrap_err();
    assert_eq!(
        errors[0].reason,
        "unknown operator `juggle` (known: get, put, place, insert, mate, remove, pick_tool, \
         return_tool, screw, unscrew, inspect, stash, squeeze)"
    );
    let errors = check_plan(
        &w,
        &ops,
        &parse_plan_text("inspect, probe_1, freezer\n").unwrap(),
    )
    .unwrap_err();
    assert_eq!(
        errors[0].reason,
        "`inspect` needs a target object of class `mast`, but `freezer` is a `freezer_unit`"
    );
    // A name declared twice is refused.
    let again = Operators::load(&[("again.rules", DECLARED)]).unwrap();
    let err = ops
        .with(&again.iter().take(1).cloned().collect::<Vec<_>>())
        .unwrap_err();
    assert_eq!(
        err,
        "operator `inspect` is already declared at declared.rules:2"
    );
}

#[test]
fn a_declared_check_refuses_a_full_container_and_no_check_does_not() {
    let w = world("space-lab");
    let ops = with_declared();
    let fill = "put, probe_1, freezer\nput, probe_2, freezer\nput, probe_3, freezer\n";
    let errors = check_plan(
        &w,
        &ops,
        &parse_plan_text(&format!("{fill}stash, probe_4, freezer\n")).unwrap(),
    )
    .unwrap_err();
    assert_eq!(errors.len(), 1);
    assert_eq!(errors[0].line, 4);
    assert_eq!(
        errors[0].reason,
        "`freezer` is full (capacity 3; it holds probe_1, probe_2, probe_3): no place for \
         `probe_4` (lines 1, 2, 3 put them there)"
    );
    // `squeeze` declares no check: the plan check lets it through.
    check_plan(
        &w,
        &ops,
        &parse_plan_text(&format!("{fill}squeeze, probe_4, freezer\n")).unwrap(),
    )
    .unwrap();
}

#[test]
fn a_declared_verb_runs_on_its_own_goal() {
    let w = world("space-lab");
    let ops = with_declared();
    let run = |rules: &wismo_knowledge::RuleBase, text: &str| {
        let cell = SimulatedCell::new(&w, CellConfig::default()).unwrap();
        let plan = parse_plan_text(text)
            .unwrap()
            .into_iter()
            .map(|(_, o)| o)
            .collect();
        let mut s = Session::new(w.clone(), rules, &ops, cell, plan, Caps::default()).unwrap();
        s.run();
        s
    };
    // On the classification rules alone nothing selects an action: the session asks about
    // `inspect`, its goal not reached.
    let classify = common::load_rules(&[common::root().join("rules/handling/classify.rules")]);
    let s = run(&classify, "inspect, probe_1, camera_mast\n");
    let Status::NeedsInstruction(q) = s.status() else {
        panic!("asks: {:?}", s.status());
    };
    assert_eq!(q.op.operator, "inspect");
    assert!(
        !s.events()
            .iter()
            .any(|e| matches!(e, Event::GoalReached { .. })),
        "{:?}",
        s.events()
    );
    assert_eq!(s.operators().get("inspect").unwrap().target_class(), "mast");
    // A declared goal that holds from the start needs no action at all.
    let rest = Operators::load(&[(
        "rest.rules",
        "operator rest\n  summary \"leave the arm at home, the gripper empty\"\n  \
         roles gripped ?g isa part, target ?t isa object\n  \
         goal state robot.at == home, state gripper.holding == none\n",
    )])
    .unwrap();
    let ops = ops.with(&rest.iter().cloned().collect::<Vec<_>>()).unwrap();
    let cell = SimulatedCell::new(&w, CellConfig::default()).unwrap();
    let plan = vec![
        parse_plan_text("rest, probe_1, camera_mast\n").unwrap()[0]
            .1
            .clone(),
    ];
    let mut s = Session::new(w.clone(), &rules(), &ops, cell, plan, Caps::default()).unwrap();
    s.run();
    assert_eq!(*s.status(), Status::Completed, "{:?}", s.events());
    assert!(s.report().is_empty(), "{:?}", s.report());
    assert!(
        s.events()
            .iter()
            .any(|e| matches!(e, Event::GoalReached { index: 0 }))
    );
}
