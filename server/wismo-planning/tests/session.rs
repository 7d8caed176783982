//! The one session runtime's library side: unattended driving, faults armed through the
//! session (and re-armed on resume), deviations asked about precisely and their recovery
//! learned, failures with their cause, validation of answers, learned rules winning over
//! hand-written ones, and managing the learned library.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::sync::Arc;

use common::{
    ADA, acceptance, choose_and_confirm, chosen, hand_written, instruction_session, of_gripped,
    of_gripped_by, op, resumed, sources, teaching_base,
};
use wismo_cell::{
    Action, ArmedFault, CellConfig, FailureCause, FaultKind, FaultState, SimulatedCell,
};
use wismo_planning::{
    Chosen, ChosenBy, DeviationKind, Event, InstructionSession, Involved, Library, LibraryChange,
    ParamValue, Question, Record, RecorderKind, RuleOracle, StateFact, StateValue, Status,
    TeachError, TeachState, WarningKind, overridden_rules,
};
use wismo_robot::{Operation, Point3, Vec3, World};

/// The recorder of every session here.
const RELEVANT: RecorderKind = RecorderKind::Relevant;

fn world() -> Arc<World> {
    common::world("space-lab")
}

/// The plan `put, probe_1, freezer`.
fn put_probe_1() -> Vec<Operation> {
    vec![op("put", "probe_1", "freezer")]
}

fn cell_with(w: &World, radar: bool) -> SimulatedCell {
    SimulatedCell::new(
        w,
        CellConfig {
            radar,
            ..CellConfig::default()
        },
    )
    .unwrap()
}

/// A session nobody controls.
fn unattended(
    w: &Arc<World>,
    base: Vec<(String, String)>,
    library: Library,
    plan: Vec<Operation>,
) -> InstructionSession<SimulatedCell> {
    instruction_session(w, base, library, cell_with(w, true), plan, RELEVANT, "s1")
}

/// The log of a session on the hand-written rules with no learned ones, resumed on a cell with
/// radar and run on, nobody controlling it.
fn resume_unattended(
    w: &Arc<World>,
    s: &InstructionSession<SimulatedCell>,
) -> InstructionSession<SimulatedCell> {
    let cell = cell_with(w, true);
    let mut r = resumed(w, hand_written(), Library::new(), cell, s.records());
    r.run(None).unwrap();
    r
}

fn asking(s: &InstructionSession<SimulatedCell>) -> Question {
    match s.state() {
        TeachState::Cycle(Status::NeedsInstruction(q)) => q.clone(),
        other => panic!("expected a question, found {other:?}"),
    }
}

fn displaced(object: &str, offset: Vec3) -> ArmedFault {
    ArmedFault {
        object: object.into(),
        kind: FaultKind::Displaced { offset_m: offset },
    }
}

#[test]
fn nobody_controlling_a_session_may_drive_it_but_teaching_needs_control() {
    let w = world();
    // On the whole library, an unattended session completes.
    let mut s = unattended(&w, hand_written(), Library::new(), put_probe_1());
    assert_eq!(s.run(None).unwrap(), &TeachState::Cycle(Status::Completed));
    // Every action in the report was chosen by a rule.
    assert!(!s.session().report().is_empty());
    assert!(
        s.session()
            .report()
            .iter()
            .all(|e| matches!(e.chosen_by, ChosenBy::Rule(_)) && e.failure.is_none())
    );

    // On the classification rules alone it asks, and waits asking.
    let mut s = unattended(&w, teaching_base(), Library::new(), put_probe_1());
    s.step(None).unwrap();
    let q = asking(&s);
    let chosen = chosen("gross_motion", vec![("target", of_gripped("pre"))]);
    assert!(matches!(
        s.choose(ADA, chosen.clone()),
        Err(TeachError::NotController { controller: None })
    ));
    // Running on while asking is no answer.
    assert!(matches!(s.run(None), Err(TeachError::WrongState { .. })));
    assert_eq!(s.state(), &TeachState::Cycle(Status::NeedsInstruction(q)));
    s.take_control(ADA).unwrap();
    // Now driving is the controller's too.
    assert!(matches!(
        s.pause("bob"),
        Err(TeachError::NotController { .. })
    ));
    assert!(matches!(s.run(None), Err(TeachError::NotController { .. })));
    s.choose(ADA, chosen).unwrap();
    s.confirm(ADA, vec![]).unwrap();
    let last = s.session().report().last().unwrap();
    assert_eq!(last.chosen_by, ChosenBy::Operator(ADA.into()));
    s.release_control(ADA).unwrap();
    s.abort(None).unwrap();
    assert!(s.state().is_final());
}

#[test]
fn a_displaced_object_is_asked_about_its_recovery_learned_and_then_handled_alone() {
    let w = world();
    let mut s = unattended(&w, hand_written(), Library::new(), put_probe_1());
    let f = s
        .arm_fault(None, displaced("probe_1", Vec3::new(0.0, -0.045, 0.0)))
        .unwrap();
    assert_eq!(f.state, FaultState::Armed);
    assert!(matches!(
        s.session().events().last(),
        Some(Event::FaultArmed(_))
    ));
    s.run(None).unwrap();
    let q = asking(&s);
    assert!(matches!(s.faults()[0].state, FaultState::Triggered { .. }));
    assert!(
        s.session()
            .events()
            .iter()
            .any(|e| matches!(e, Event::FaultTriggered(_)))
    );
    assert_eq!(q.deviations.len(), 1, "{q:?}");
    assert_eq!(q.deviations[0].kind, DeviationKind::Contact);
    assert_eq!(q.deviations[0].object, "probe_1");
    let failure = q.failure.clone().expect("the contact is the failure");
    assert_eq!(failure.cause, FailureCause::Contact);
    assert!(
        failure.reason.contains("grip(probe_1)"),
        "{}",
        failure.reason
    );

    // The log re-arms the fault at the same point: the resumed session asks the same.
    let resumed = resume_unattended(&w, &s);
    assert_eq!(asking(&resumed), q);
    assert!(matches!(
        resumed.faults()[0].state,
        FaultState::Triggered { .. }
    ));

    // The operator shows the recovery: locate the probe about its grip position; the rules
    // take it from there.
    s.take_control(ADA).unwrap();
    choose_and_confirm(
        &mut s,
        chosen(
            "locate",
            vec![
                ("target", of_gripped("grip")),
                ("radius_m", ParamValue::Number(0.1)),
            ],
        ),
    );
    s.run(ADA).unwrap();
    // Back up to the pre-position of the probe where it really is, then down to its grip.
    let q = asking(&s);
    assert!(
        q.state
            .contains(&("probe_1.deviation".to_owned(), "located".to_owned())),
        "{q:?}"
    );
    choose_and_confirm(
        &mut s,
        chosen("fine_motion", vec![("target", of_gripped("pre"))]),
    );
    s.run(ADA).unwrap();
    asking(&s);
    choose_and_confirm(
        &mut s,
        chosen(
            "fine_motion",
            vec![
                ("target", of_gripped("grip")),
                ("force_limit_n", ParamValue::Number(10.0)),
            ],
        ),
    );
    s.run(ADA).unwrap();
    let TeachState::Reviewing(p) = s.state().clone() else {
        panic!("{:?}", s.state());
    };
    let text = p.text();
    assert!(text.contains("action locate"), "{text}");
    // The review says which hand-written rules the recovery overrides: the locate rule is
    // conditioned on the deviation alone, so the pick rules it could meet there.
    let locate = p
        .rules
        .iter()
        .find(|r| r.text().contains("action locate"))
        .unwrap();
    let over = &p
        .overrides
        .iter()
        .find(|(r, _)| r == locate.name())
        .expect("the locate rule overrides some hand-written rule")
        .1;
    assert!(over.contains(&"pick_descend".to_owned()), "{over:?}");
    assert!(!over.contains(&"set_down_contact".to_owned()), "{over:?}");
    assert!(text.contains("?g.deviation == contact"), "{text}");
    s.accept(ADA, acceptance()).unwrap();
    assert_eq!(s.run(ADA).unwrap(), &TeachState::Cycle(Status::Completed));
    assert!(s.session().state_facts().contains(&StateFact::new(
        "probe_1",
        "location",
        StateValue::sym("freezer")
    )));

    // Another probe, displaced otherwise (away from its neighbours, as the first), another
    // freezer: no question.
    let mut s2 = unattended(
        &w,
        hand_written(),
        s.library().clone(),
        vec![op("put", "probe_3", "freezer_b")],
    );
    s2.arm_fault(None, displaced("probe_3", Vec3::new(0.0, 0.04, 0.0)))
        .unwrap();
    assert_eq!(s2.run(None).unwrap(), &TeachState::Cycle(Status::Completed));
    let locate = s2
        .session()
        .report()
        .iter()
        .find(|e| matches!(e.action, Action::Locate { .. }))
        .expect("the learned recovery located the probe");
    // A learned rule chose it: the put's own, or the grasp substrategy it shares.
    assert!(
        matches!(&locate.chosen_by, ChosenBy::Rule(r) if r.starts_with("put_probe") || r.starts_with("grasp_probe")),
        "{:?}",
        locate.chosen_by
    );
    assert!(matches!(s2.faults()[0].state, FaultState::Triggered { .. }));
}

#[test]
fn a_missing_object_gets_a_precise_question() {
    let w = world();
    let mut s = unattended(
        &w,
        hand_written(),
        Library::new(),
        vec![op("put", "probe_2", "freezer")],
    );
    // Armed after the first two actions (the approach, the opening).
    s.step(None).unwrap();
    s.step(None).unwrap();
    assert_eq!(s.session().actions_executed(), 2);
    s.arm_fault(
        None,
        ArmedFault {
            object: "probe_2".into(),
            kind: FaultKind::Missing,
        },
    )
    .unwrap();
    assert!(matches!(
        s.records().last(),
        Some(Record::FaultArmed { at_action: 2, .. })
    ));
    s.run(None).unwrap();
    let q = asking(&s);
    // The log re-arms it after the same two actions: the resumed session asks the same.
    let resumed = resume_unattended(&w, &s);
    assert_eq!(asking(&resumed), q);
    assert_eq!(resumed.session().report(), s.session().report());
    assert_eq!(q.deviations.len(), 1, "{q:?}");
    let d = &q.deviations[0];
    assert_eq!(d.kind, DeviationKind::Missing);
    assert_eq!(d.object, "probe_2");
    assert_eq!(d.expected_location.as_deref(), Some("rack_1"));
    let at = w
        .object("probe_2")
        .unwrap()
        .world_from_object
        .translation
        .vector;
    let got = d.expected_position_m.unwrap();
    assert!((Vec3::from(got) - at).norm() < 1e-9);
    assert!(
        d.text.contains("probe_2 is missing") && d.text.contains("rack_1"),
        "{}",
        d.text
    );
}

#[test]
fn one_slip_is_regripped_alone_and_two_in_a_row_end_in_a_question() {
    let w = world();
    let slip = || ArmedFault {
        object: "probe_1".into(),
        kind: FaultKind::Slip,
    };
    let mut s = unattended(&w, hand_written(), Library::new(), put_probe_1());
    s.arm_fault(None, slip()).unwrap();
    assert_eq!(s.run(None).unwrap(), &TeachState::Cycle(Status::Completed));
    let grips = s
        .session()
        .report()
        .iter()
        .filter(|e| matches!(e.action, Action::Grip { .. }))
        .count();
    assert_eq!(grips, 2, "the slip was regripped");

    let mut s = unattended(&w, hand_written(), Library::new(), put_probe_1());
    s.arm_fault(None, slip()).unwrap();
    s.arm_fault(None, slip()).unwrap();
    s.run(None).unwrap();
    let q = asking(&s);
    assert_eq!(q.deviations.len(), 1, "{q:?}");
    assert_eq!(q.deviations[0].kind, DeviationKind::Slip);
    assert!(
        q.deviations[0].text.contains("twice"),
        "{}",
        q.deviations[0].text
    );
}

#[test]
fn a_failed_action_carries_its_cause_to_the_question_the_events_and_the_report() {
    let w = world();
    let no_radar = cell_with(&w, false);
    let (base, plan) = (hand_written(), put_probe_1());
    let mut s = instruction_session(&w, base, Library::new(), no_radar, plan, RELEVANT, "s1");
    // A box where the arm arrives over the rack; no radar sees it.
    let pre = w.resolve("probe_1", "pre").unwrap();
    let wrist = s.session().cell().robot().wrist_for_tool(&pre);
    s.arm_fault(
        None,
        ArmedFault {
            object: "crate".into(),
            kind: FaultKind::Obstacle {
                centre_m: Point3::new(wrist.x, wrist.y, wrist.z),
                size_m: Vec3::new(0.1, 0.1, 0.1),
            },
        },
    )
    .unwrap();
    s.run(None).unwrap();
    let q = asking(&s);
    let f = q.failure.expect("the contact stop failed the gross motion");
    assert_eq!(f.cause, FailureCause::Contact);
    assert!(f.reason.contains("crate"), "{}", f.reason);
    assert!(s.session().events().iter().any(|e| matches!(
        e,
        Event::ActionFailed { failure, .. } if failure.cause == FailureCause::Contact
    )));
    let last = s.session().report().last().unwrap();
    assert_eq!(last.chosen_by, ChosenBy::Rule("pick_approach".into()));
    assert_eq!(last.state, "stopped_on_contact");
    assert_eq!(last.failure.as_ref().unwrap().cause, FailureCause::Contact);
    // And the instruction log.
    assert!(s.records().iter().any(|r| matches!(
        r,
        Record::Auto { failure: Some(f), .. } if f.cause == FailureCause::Contact
    )));
}

/// Everything a refusal must leave as it was.
/// A session on the classification rules alone, controlled by Ada, asking for the first action
/// of `put, probe_1, freezer`.
fn asking_for_put(w: &Arc<World>) -> InstructionSession<SimulatedCell> {
    let mut s = unattended(w, teaching_base(), Library::new(), put_probe_1());
    s.take_control(ADA).unwrap();
    s.run(ADA).unwrap();
    asking(&s);
    s
}

/// The gripped object's grip force times `factor`.
fn grip_force(factor: f64) -> ParamValue {
    ParamValue::Attribute {
        of: Involved::Gripped,
        attribute: "grip_force_n".into(),
        factor,
    }
}

fn fingerprint(s: &InstructionSession<SimulatedCell>) -> (Vec<StateFact>, usize, [f64; 6], String) {
    (
        s.session().state_facts(),
        s.records().len(),
        s.session().cell().joints(),
        s.state().name().to_owned(),
    )
}

fn refused(r: Result<impl std::fmt::Debug, TeachError>, field: &str) {
    match r {
        Err(TeachError::Invalid { field: f, reason }) => {
            assert_eq!(f, field, "{reason}");
            assert!(!reason.is_empty());
        }
        other => panic!("expected a refusal of `{field}`, got {other:?}"),
    }
}

/// A choice whose fields are all valid must still name values the offers name: an attribute at
/// a factor the offers do not list, or a position offset more than half a metre along one axis
/// (even where the bounds allow a longer offset), is refused and changes nothing.
#[test]
fn choices_of_values_the_offers_do_not_name_are_refused_and_change_nothing() {
    let w = world();
    let mut s = asking_for_put(&w);
    let mut bounds = s.bounds();
    bounds.max_offset_m = 1.0;
    s.set_bounds(bounds);
    let before = fingerprint(&s);
    let cases = [
        ("grip", "force_n", grip_force(1.5)),
        (
            "gross_motion",
            "target",
            of_gripped_by("pre", [0.6, 0.0, 0.0]),
        ),
    ];
    for (action, name, value) in cases {
        let expected = format!("`{action}`: {} is not a valid `{name}`", value.text());
        match s.choose(ADA, chosen(action, vec![(name, value)])) {
            Err(TeachError::BadChoice(m)) => assert_eq!(m, expected),
            other => panic!("expected `{expected}`, got {other:?}"),
        }
        assert_eq!(fingerprint(&s), before, "after refusing `{expected}`");
    }
}

#[test]
fn bad_choices_and_corrections_are_refused_with_the_field_and_change_nothing() {
    let w = world();
    let mut s = asking_for_put(&w);
    let before = fingerprint(&s);
    let cases: Vec<(Chosen, &str)> = vec![
        (
            chosen("grip", vec![("force_n", ParamValue::Number(-5.0))]),
            "params[0].value.number",
        ),
        (
            chosen("grip", vec![("force_n", ParamValue::Number(5000.0))]),
            "params[0].value.number",
        ),
        (
            chosen("grip", vec![("force_n", grip_force(-1.0))]),
            "params[0].value.attribute.factor",
        ),
        (
            chosen("grip", vec![("force_n", grip_force(50.0))]),
            "params[0].value.attribute.factor",
        ),
        (
            chosen(
                "fine_motion",
                vec![("target", of_gripped_by("nosuch", [0.0; 3]))],
            ),
            "params[0].value.position.kind",
        ),
        (
            chosen(
                "fine_motion",
                vec![("target", of_gripped_by("grip", [f64::NAN, 0.0, 0.0]))],
            ),
            "params[0].value.position.offset_m[0]",
        ),
        (
            chosen(
                "fine_motion",
                vec![("target", of_gripped_by("grip", [0.0, 0.0, 2.0]))],
            ),
            "params[0].value.position.offset_m",
        ),
        (
            chosen(
                "fine_motion",
                vec![
                    ("target", of_gripped_by("grip", [0.0; 3])),
                    ("force_limit_n", ParamValue::Number(0.0)),
                ],
            ),
            "params[1].value.number",
        ),
        (
            chosen(
                "screw",
                vec![
                    ("turns", ParamValue::Number(0.0)),
                    ("max_torque_nm", ParamValue::Number(4.0)),
                ],
            ),
            "params[0].value.number",
        ),
        (
            chosen(
                "screw",
                vec![
                    ("turns", ParamValue::Number(20.0)),
                    ("max_torque_nm", ParamValue::Number(-1.0)),
                ],
            ),
            "params[1].value.number",
        ),
        (chosen("fly", vec![]), "action"),
        (
            chosen("grip", vec![("speed", ParamValue::Number(1.0))]),
            "params",
        ),
        (
            chosen(
                "grip",
                vec![
                    ("force_n", ParamValue::Number(10.0)),
                    ("speed", ParamValue::Number(1.0)),
                ],
            ),
            "params[1].name",
        ),
    ];
    for (c, field) in cases {
        refused(s.choose(ADA, c), field);
        assert_eq!(fingerprint(&s), before, "after refusing `{field}`");
    }

    // A valid choice, then bad corrections.
    s.choose(
        ADA,
        chosen(
            "gross_motion",
            vec![("target", of_gripped_by("pre", [0.0; 3]))],
        ),
    )
    .unwrap();
    let before = fingerprint(&s);
    let cases: Vec<(StateFact, &str)> = vec![
        (
            StateFact::new("nosuch", "at", StateValue::sym("x")),
            "corrections[0].subject",
        ),
        (
            StateFact::new("probe_1", "colour", StateValue::sym("red")),
            "corrections[0].attribute",
        ),
        (
            StateFact::new("robot", "at", StateValue::Int(5)),
            "corrections[0].value",
        ),
        (
            StateFact::new("robot", "at", StateValue::pos("grip", "nosuch")),
            "corrections[0].value",
        ),
        (
            StateFact::new("robot", "at", StateValue::pos("nosuch", "probe_1")),
            "corrections[0].value",
        ),
        (
            StateFact::new("freezer", "contents", StateValue::Float(f64::INFINITY)),
            "corrections[0].value",
        ),
    ];
    for (c, field) in cases {
        refused(s.confirm(ADA, vec![c]), field);
        assert_eq!(fingerprint(&s), before, "after refusing `{field}`");
    }
    // A good correction of an existing attribute is taken.
    s.confirm(
        ADA,
        vec![StateFact::new("freezer", "contents", StateValue::Int(0))],
    )
    .unwrap();
}

/// Teaches `put, probe_1, freezer` on the classification rules alone (the oracle answering as
/// the hand-written rules would) and accepts; returns the session.
fn teach_put(w: &Arc<World>, id: &str, library: Library) -> InstructionSession<SimulatedCell> {
    let oracle = RuleOracle::new(w.clone(), &hand_written()).unwrap();
    let (base, plan) = (teaching_base(), put_probe_1());
    let mut s = instruction_session(w, base, library, cell_with(w, true), plan, RELEVANT, id);
    s.take_control(ADA).unwrap();
    loop {
        match s.state().clone() {
            TeachState::Cycle(Status::Paused) => {
                s.run(ADA).unwrap();
            }
            TeachState::Cycle(Status::NeedsInstruction(q)) => {
                let c = oracle.answer(&q.op, &s.session().state_facts()).unwrap();
                s.choose(ADA, c).unwrap();
                s.confirm(ADA, vec![]).unwrap();
            }
            TeachState::Reviewing(_) => {
                s.accept(ADA, acceptance()).unwrap();
            }
            TeachState::Cycle(Status::Completed) => return s,
            other => panic!("{other:?}"),
        }
    }
}

fn loaded_names(files: &std::collections::BTreeMap<String, String>) -> Vec<String> {
    let loaded = wismo_knowledge::load(&sources(files));
    assert!(loaded.diagnostics.is_empty(), "{:?}", loaded.diagnostics);
    loaded.rules.rule_names().map(str::to_owned).collect()
}

#[test]
fn learned_rules_win_over_hand_written_ones_and_say_which_they_override() {
    let w = world();
    let s = teach_put(&w, "s1", Library::new());
    let library = s.library().clone();
    // On the whole library, the learned rules choose every action of another put.
    let mut s2 = unattended(
        &w,
        hand_written(),
        library.clone(),
        vec![op("put", "probe_2", "freezer_b")],
    );
    assert_eq!(s2.run(None).unwrap(), &TeachState::Cycle(Status::Completed));
    let chosen: Vec<&ChosenBy> = s2.session().report().iter().map(|e| &e.chosen_by).collect();
    assert!(
        chosen
            .iter()
            .all(|c| matches!(c, ChosenBy::Rule(r) if library.get(r).is_some())),
        "{chosen:?}"
    );
    // Each learned action rule overrides hand-written action rules only, and none of
    // another operator's.
    let written: Vec<wismo_knowledge::RuleDecl> = hand_written()
        .iter()
        .flat_map(|(n, t)| wismo_knowledge::parse(n, t).0.items)
        .filter_map(|i| match i {
            wismo_knowledge::Item::Rule(r) => Some(r),
            _ => None,
        })
        .collect();
    let is_subclass = |c: &str, a: &str| w.ancestors(c).contains(&a);
    let mut any = false;
    for r in library
        .rules()
        .iter()
        .filter(|r| r.decl.kind == wismo_knowledge::RuleKind::Action)
    {
        let over = overridden_rules(r, &written, &common::operators(), &is_subclass);
        any |= !over.is_empty();
        for name in &over {
            let w = written.iter().find(|d| &d.name.text == name).unwrap();
            assert_eq!(w.kind, wismo_knowledge::RuleKind::Action);
            // Not even the substrategy shared by every operator (the grasp of a probe)
            // overrides the screwdriver's rules: `screw` and `unscrew` want a tool.
            assert!(
                !name.starts_with("drive") && !name.starts_with("undrive"),
                "{} overrides {name}",
                r.name()
            );
        }
    }
    assert!(
        any,
        "the learned put overrides the hand-written pick and place"
    );
}

#[test]
fn the_library_is_managed_and_its_files_say_so_deterministically() {
    let w = world();
    let s = teach_put(&w, "s1", Library::new());
    let mut lib = s.library().clone();
    let n = lib.len();
    assert!(n > 4);
    assert_eq!(lib.accepts().len(), 1);
    assert_eq!(lib.demonstrations(), vec!["s1/op1".to_owned()]);
    // Files parse back to the same library, history included.
    let files = lib.files();
    assert_eq!(Library::parse(&sources(&files)).unwrap(), lib);

    // Disable: stays in the files, not loaded.
    let name = lib.rules()[0].name().to_owned();
    let change = lib.disable(&name).unwrap();
    assert_eq!(change.changed(), vec![name.clone()]);
    let files = lib.files();
    assert!(
        files
            .values()
            .any(|t| t.contains(&format!("#| rule {name} ")))
    );
    assert!(!loaded_names(&files).contains(&name));
    assert_eq!(loaded_names(&files).len(), n - 1);
    assert!(!lib.to_text().contains(&format!("rule {name} ")));
    let back = Library::parse(&sources(&files)).unwrap();
    assert_eq!(back, lib);
    assert_eq!(back.files(), files, "the same library gives the same files");
    // Enable again.
    lib.enable(&name).unwrap();
    assert_eq!(loaded_names(&lib.files()).len(), n);
    // Unknown names are refused.
    assert!(lib.disable("nosuch").is_err());
    assert!(lib.delete_demonstration("nosuch/op1").is_err());

    // Delete one rule: the change keeps it with its provenance.
    let LibraryChange::Deleted { rule } = lib.delete(&name).unwrap() else {
        panic!()
    };
    assert_eq!(rule.provenance[0].demonstration, "s1/op1");
    assert_eq!(lib.len(), n - 1);

    // A second accept of another demonstration, then undo it: back to before.
    let before_second = lib.clone();
    let s2 = teach_put(&w, "s2", lib.clone());
    let mut lib2 = s2.library().clone();
    assert_eq!(lib2.accepts().len(), 2);
    let undo = lib2.undo_last_accept().unwrap();
    assert!(matches!(undo, LibraryChange::AcceptUndone { .. }));
    assert_eq!(lib2.rules(), before_second.rules());

    // Delete the whole demonstration: nothing of it is left.
    let change = lib.delete_demonstration("s1/op1").unwrap();
    let LibraryChange::DemonstrationDeleted { deleted, .. } = &change else {
        panic!()
    };
    assert_eq!(deleted.len(), n - 1);
    assert!(lib.is_empty());
    assert!(lib.demonstrations().is_empty());
}

#[test]
fn a_learned_classification_is_not_undone_by_a_hand_written_one() {
    let w = world();
    // A learned rule that says where a completed gross motion of a put ends differently from
    // the shipped `motion_done` (which sets robot.at to the motion's target).
    let text = "# provenance: demonstration=t/op1 step=1 operator=ada at=x operation=\"put, probe_1, freezer\"\n\
                rule learned_at kind classify\n  when operation put ?g ?t\n       \
                state action.type == gross_motion\n       sensor action_state == completed\n  \
                then set robot.at = grip(?g)\n";
    let library = Library::parse(&[("put.rules", text)]).unwrap();
    assert_eq!(library.len(), 1);
    let mut s = unattended(&w, hand_written(), library, put_probe_1());
    s.step(None).unwrap();
    assert_eq!(
        s.session().report()[0].chosen_by,
        ChosenBy::Rule("pick_approach".into())
    );
    // Both fired; the learned one (fired first, in the higher tier) wins.
    let fired: Vec<&str> = s
        .session()
        .events()
        .iter()
        .filter_map(|e| match e {
            Event::RuleFired(x) => Some(x.rule.as_str()),
            _ => None,
        })
        .collect();
    let learned = fired.iter().position(|r| *r == "learned_at").unwrap();
    let written = fired.iter().position(|r| *r == "motion_done").unwrap();
    assert!(learned < written, "{fired:?}");
    assert!(s.session().state_facts().contains(&StateFact::new(
        "robot",
        "at",
        StateValue::pos("grip", "probe_1")
    )));
}

/// Learned rules of two class levels that both apply, in the same tier and salience: the one
/// for the lower class (`probe` under `part`) chooses the action, in whichever file order and
/// over the shipped rules, and the rule for the higher class still waits on the agenda.
#[test]
fn the_learned_rule_for_the_lower_class_fires_first() {
    let w = world();
    let rule = |name: &str, class: &str, action: &str| {
        format!(
            "# provenance: demonstration=t/op1 step=1 operator=ada at=x operation=\"put, probe_1, freezer\"\n\
             rule {name} kind action\n  when operation put ?g ?t\n       ?g isa {class}\n       \
             state robot.at == home\n  then action {action}\n"
        )
    };
    let probe = rule("put_probe_open", "probe", "open_gripper");
    let part = rule("put_part_locate", "part", "locate");
    for files in [
        [("a.rules", probe.as_str()), ("b.rules", part.as_str())],
        [("a.rules", part.as_str()), ("b.rules", probe.as_str())],
    ] {
        let library = Library::parse(&files).unwrap();
        let mut s = unattended(&w, hand_written(), library, put_probe_1());
        s.step(None).unwrap();
        assert_eq!(
            s.session().report()[0].chosen_by,
            ChosenBy::Rule("put_probe_open".into()),
            "{files:?}"
        );
        // The part's rule still waits, before the shipped `pick_approach` (the learned tier).
        let agenda: Vec<String> = s
            .session()
            .engine()
            .agenda()
            .into_iter()
            .map(|(name, _)| name)
            .collect();
        let at = |r: &str| agenda.iter().position(|a| a == r);
        assert!(at("put_probe_open").is_none(), "{agenda:?}");
        assert!(
            at("put_part_locate").unwrap() < at("pick_approach").unwrap(),
            "{agenda:?}"
        );
    }
}

/// The dialog's default when nothing is predicted: at every question of a put taught from the
/// classification rules alone, the suggestion is the step the hand-written rules would take
/// (`rules/handling/`, the oracle), and the model finds nothing against it; answered with it,
/// the put reaches its review in nine steps.
#[test]
fn the_suggested_next_step_is_the_handling_rules_step_and_is_not_warned_about() {
    let w = world();
    let oracle = RuleOracle::new(w.clone(), &hand_written()).unwrap();
    let mut s = unattended(&w, teaching_base(), Library::new(), put_probe_1());
    s.take_control(ADA).unwrap();
    s.run(ADA).unwrap();
    let sorted = |c: &Chosen| {
        let mut p: Vec<String> = c
            .params
            .iter()
            .map(|(n, v)| format!("{n} = {}", v.text()))
            .collect();
        p.sort();
        (c.action.clone(), p)
    };
    let mut steps = 0;
    loop {
        match s.state().clone() {
            TeachState::Cycle(Status::Paused) => {
                s.run(ADA).unwrap();
            }
            TeachState::Cycle(Status::NeedsInstruction(q)) => {
                steps += 1;
                let suggested = s.suggestion().expect("a suggestion at every step of a put");
                let reference = oracle.answer(&q.op, &s.session().state_facts()).unwrap();
                assert_eq!(
                    sorted(&suggested.chosen),
                    sorted(&reference),
                    "step {steps}: {}",
                    suggested.reason
                );
                assert_eq!(
                    s.warnings(&suggested.chosen).unwrap(),
                    vec![],
                    "step {steps}"
                );
                s.choose(ADA, suggested.chosen).unwrap();
                s.confirm(ADA, vec![]).unwrap();
            }
            TeachState::Reviewing(_) => break,
            other => panic!("{other:?}"),
        }
    }
    assert_eq!(steps, 9);
}

/// Pointless and unsafe answers are warned about before they run, and a check changes
/// nothing: a grip at home grips nothing; straight down from home to a probe in the rack,
/// unguarded, hits the rack's probes (the exact check); at the probe's pre-position with the
/// jaws open, opening them again and a motion to where the arm is change nothing.
#[test]
fn pointless_and_unsafe_answers_are_warned_about_before_they_run() {
    let w = world();
    let mut s = unattended(
        &w,
        teaching_base(),
        Library::new(),
        vec![op("put", "probe_3", "freezer")],
    );
    s.take_control(ADA).unwrap();
    s.run(ADA).unwrap();
    let kinds = |s: &mut InstructionSession<SimulatedCell>, c: Chosen| -> Vec<WarningKind> {
        s.warnings(&c).unwrap().iter().map(|x| x.kind).collect()
    };
    let before = s.session().events().len();
    assert_eq!(
        kinds(
            &mut s,
            chosen("grip", vec![("force_n", ParamValue::Number(20.0))])
        ),
        [WarningKind::NothingToGrip]
    );
    let down = s
        .warnings(&chosen("fine_motion", vec![("target", of_gripped("grip"))]))
        .unwrap();
    assert!(
        down.iter()
            .any(|x| x.kind == WarningKind::Collision && x.message.contains("probe")),
        "{down:?}"
    );
    assert_eq!(
        kinds(
            &mut s,
            chosen(
                "fine_motion",
                vec![
                    ("target", of_gripped("grip")),
                    ("force_limit_n", ParamValue::Number(10.0))
                ]
            )
        ),
        Vec::<WarningKind>::new(),
        "a guarded descent is what the guard is for"
    );
    assert_eq!(s.session().events().len(), before, "checks change nothing");
    asking(&s);
    // To the pre-position, then open.
    s.choose(
        ADA,
        chosen("gross_motion", vec![("target", of_gripped("pre"))]),
    )
    .unwrap();
    s.confirm(ADA, vec![]).unwrap();
    s.run(ADA).unwrap();
    s.choose(ADA, chosen("open_gripper", vec![])).unwrap();
    s.confirm(ADA, vec![]).unwrap();
    s.run(ADA).unwrap();
    asking(&s);
    assert_eq!(
        kinds(&mut s, chosen("open_gripper", vec![])),
        [WarningKind::AlreadyOpen]
    );
    assert_eq!(
        kinds(
            &mut s,
            chosen("gross_motion", vec![("target", of_gripped("pre"))])
        ),
        [WarningKind::AlreadyThere]
    );
    assert_eq!(
        kinds(
            &mut s,
            chosen("fine_motion", vec![("target", of_gripped("pre"))])
        ),
        [WarningKind::AlreadyThere]
    );
}
