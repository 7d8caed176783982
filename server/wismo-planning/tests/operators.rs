//! Operators as data: a verb the repository does not ship, declared in rule text, is checked
//! and run like the shipped ones — its classes, its goal and its checks are what the plan
//! check and the cycle use.

#![allow(clippy::unwrap_used, clippy::expect_used)] // Tests: a failure should stop loudly.

mod common;

use common::{operators, root, rules, world};
use wismo_cell::{CellConfig, SimulatedCell};
use wismo_knowledge::RuleBase;
use wismo_planning::{
    Caps, Event, Operators, PlanLineError, Session, Status, check_plan, parse_plan_text,
};

/// `stash` (put the part into a container, checking for room first) and `squeeze` (the same
/// without the check), beside `inspect` of `tests/fixtures/inspect.rules`.
const DECLARED: &str = r#"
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

/// The shipped operators, then `inspect`, `stash` and `squeeze`.
fn with_declared() -> Operators {
    let inspect = std::fs::read_to_string(root().join("tests/fixtures/inspect.rules")).unwrap();
    let extra =
        Operators::load(&[("inspect.rules", &inspect), ("declared.rules", DECLARED)]).unwrap();
    operators()
        .with(&extra.iter().cloned().collect::<Vec<_>>())
        .unwrap()
}

/// The plan check of `text` in space-lab.
fn checked(ops: &Operators, text: &str) -> Result<(), Vec<PlanLineError>> {
    check_plan(&world("space-lab"), ops, &parse_plan_text(text).unwrap())
}

/// Why the plan check refuses the one line of `text`.
fn refusal(ops: &Operators, text: &str) -> String {
    let errors = checked(ops, text).unwrap_err();
    assert_eq!(errors.len(), 1, "{errors:?}");
    errors[0].reason.clone()
}

#[test]
fn a_declared_verb_passes_the_plan_check_and_an_unknown_one_names_the_declared() {
    let ops = with_declared();
    checked(&ops, "inspect, probe_1, camera_mast\n").unwrap();
    // The shipped operators alone do not know it.
    assert_eq!(
        refusal(&operators(), "inspect, probe_1, camera_mast\n"),
        "unknown operator `inspect` (known: get, put, place, insert, mate, remove, pick_tool, \
         return_tool, screw, unscrew)"
    );
    assert_eq!(
        refusal(&ops, "juggle, probe_1, camera_mast\n"),
        "unknown operator `juggle` (known: get, put, place, insert, mate, remove, pick_tool, \
         return_tool, screw, unscrew, inspect, stash, squeeze)"
    );
    assert_eq!(
        refusal(&ops, "inspect, probe_1, freezer\n"),
        "`inspect` needs a target object of class `mast`, but `freezer` is a `freezer_unit`"
    );
    // A name declared twice is refused.
    let again = Operators::load(&[("again.rules", DECLARED)]).unwrap();
    let err = ops
        .with(&again.iter().take(1).cloned().collect::<Vec<_>>())
        .unwrap_err();
    assert_eq!(
        err,
        "operator `stash` is already declared at declared.rules:2"
    );
}

#[test]
fn a_declared_check_refuses_a_full_container_and_no_check_does_not() {
    let ops = with_declared();
    let fill = "put, probe_1, freezer\nput, probe_2, freezer\nput, probe_3, freezer\n";
    let errors = checked(&ops, &format!("{fill}stash, probe_4, freezer\n")).unwrap_err();
    assert_eq!(errors.len(), 1);
    assert_eq!(errors[0].line, 4);
    assert_eq!(
        errors[0].reason,
        "`freezer` is full (capacity 3; it holds probe_1, probe_2, probe_3): no place for \
         `probe_4` (lines 1, 2, 3 put them there)"
    );
    // `squeeze` declares no check: the plan check lets it through.
    checked(&ops, &format!("{fill}squeeze, probe_4, freezer\n")).unwrap();
}

/// A session of the one operation of `text` in space-lab on `rules`, run until it stops.
fn run(rules: &RuleBase, ops: &Operators, text: &str) -> Session<SimulatedCell> {
    let w = world("space-lab");
    let cell = SimulatedCell::new(&w, CellConfig::default()).unwrap();
    let plan = parse_plan_text(text)
        .unwrap()
        .into_iter()
        .map(|(_, o)| o)
        .collect();
    let mut s = Session::new(w, rules, ops, cell, plan, Caps::default()).unwrap();
    s.run();
    s
}

#[test]
fn a_declared_verb_runs_on_its_own_goal() {
    let ops = with_declared();
    // On the classification rules alone nothing selects an action: the session asks about
    // `inspect`, its goal not reached.
    let classify = common::load_rules(&[root().join("rules/handling/classify.rules")]);
    let s = run(&classify, &ops, "inspect, probe_1, camera_mast\n");
    let Status::NeedsInstruction(q) = s.status() else {
        panic!("asks: {:?}", s.status());
    };
    assert_eq!(q.op.operator, "inspect");
    let reached = |s: &Session<SimulatedCell>| {
        s.events()
            .iter()
            .any(|e| matches!(e, Event::GoalReached { index: 0 }))
    };
    assert!(!reached(&s), "{:?}", s.events());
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
    let s = run(&rules(), &ops, "rest, probe_1, camera_mast\n");
    assert_eq!(*s.status(), Status::Completed, "{:?}", s.events());
    assert!(s.report().is_empty(), "{:?}", s.report());
    assert!(reached(&s));
}
