//! Teach-in: instruction sessions on the simulated cell, the recorder's rules, the checks,
//! the log and resume.
//!
//! The teaching rule base is `rules/handling/classify.rules` alone: the shipped classification
//! and model-update rules stay (the operator confirms what they classify), while every action
//! and parameter rule — `pick.rules`, `place.rules`, `tools.rules` — is what teaching must
//! replace. The "operator" in these tests answers each question the way the hand-written rule
//! base would (an oracle engine with all of `rules/handling/`), choosing from the offers.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::sync::Arc;

use common::{
    ADA, acceptance, choose_and_confirm, hand_written, op, resumed, sources, teaching_base,
};
use wismo_cell::{ActionLevel, CellConfig, SimulatedCell};
use wismo_planning::{
    Acceptance, Chosen, FindingKind, InstructionSession, Library, ParamValue, Question, Record,
    RecorderKind, RuleOracle, StateFact, StateValue, Status, TeachError, TeachState, decode_log,
    encode_record,
};
use wismo_robot::{Operation, World};

fn world(name: &str) -> Arc<World> {
    common::world(name)
}

/// A session teaching `plan` in `w` on `library`, controlled by Ada.
fn session(
    w: &Arc<World>,
    library: Library,
    plan: Vec<Operation>,
    recorder: RecorderKind,
) -> InstructionSession<SimulatedCell> {
    common::teaching_session(w, library, plan, recorder, "test-session")
}

/// A session teaching `put, probe_1, freezer` in `w` from nothing learned, with the
/// relevant-condition recorder, controlled by Ada.
fn put_session(w: &Arc<World>) -> InstructionSession<SimulatedCell> {
    let plan = vec![op("put", "probe_1", "freezer")];
    session(w, Library::new(), plan, RecorderKind::Relevant)
}

/// The oracle operator: what the hand-written rules would do in the question's state.
struct Teacher(RuleOracle);

impl Teacher {
    fn new(world: &Arc<World>) -> Teacher {
        Teacher(RuleOracle::new(world.clone(), &hand_written()).unwrap())
    }

    fn answer(&self, q: &Question, state: &[StateFact]) -> Chosen {
        self.0
            .answer(&q.op, state)
            .expect("the hand-written rules know an action")
    }
}

#[derive(Debug, Default, Clone, Copy)]
struct Figures {
    questions: usize,
    answers: usize,
    taught_operations: usize,
}

/// Runs a session to the end, the teacher answering every question and accepting every
/// proposal with `acceptance`.
fn teach_through(
    s: &mut InstructionSession<SimulatedCell>,
    teacher: &Teacher,
    acceptance: &dyn Fn(&wismo_planning::Proposal) -> Acceptance,
) -> Figures {
    let mut fig = Figures::default();
    loop {
        match s.state().clone() {
            TeachState::Cycle(Status::Running | Status::Paused) => {
                s.run(ADA).unwrap();
            }
            TeachState::Cycle(Status::NeedsInstruction(q)) => {
                fig.questions += 1;
                let chosen = teacher.answer(&q, &s.session().state_facts());
                choose_and_confirm(s, chosen);
            }
            TeachState::Reviewing(p) => {
                fig.taught_operations += 1;
                let a = acceptance(&p);
                if let Err(e) = s.accept(ADA, a) {
                    panic!("{e}");
                }
            }
            TeachState::Cycle(Status::Completed) => break,
            other => {
                let rules: Vec<String> = s
                    .session()
                    .events()
                    .iter()
                    .rev()
                    .filter_map(|e| match e {
                        wismo_planning::Event::ActionSelected { rule, .. } => Some(rule.clone()),
                        _ => None,
                    })
                    .take(8)
                    .collect();
                panic!(
                    "{other:?}\nlast rules: {rules:?}\n{}",
                    s.library().to_text()
                )
            }
        }
    }
    fig.answers = s.answers().total();
    fig
}

fn default_acceptance(_: &wismo_planning::Proposal) -> Acceptance {
    acceptance()
}

fn questions_in(s: &InstructionSession<SimulatedCell>) -> usize {
    s.records()
        .iter()
        .filter(|r| matches!(r, Record::Taught { .. }))
        .count()
}

/// Teaches `put, probe_1, freezer` and returns the library.
fn teach_put(w: &Arc<World>) -> (Library, InstructionSession<SimulatedCell>) {
    let mut s = put_session(w);
    let teacher = Teacher::new(w);
    let fig = teach_through(&mut s, &teacher, &default_acceptance);
    assert_eq!(fig.taught_operations, 1);
    assert!(fig.questions >= 8, "{fig:?}");
    (s.library().clone(), s)
}

#[test]
fn put_taught_once_runs_for_other_instances_of_the_same_classes() {
    let w = world("space-lab");
    let (library, s) = teach_put(&w);
    let state = s.session().state_facts();
    assert!(state.contains(&StateFact::new(
        "probe_1",
        "location",
        StateValue::sym("freezer")
    )));
    eprintln!(
        "learned put rules ({}):\n{}",
        library.len(),
        library.to_text()
    );
    // Class level: no instance names in the rules.
    let text = library.to_text();
    let rules_only: String = text
        .lines()
        .filter(|l| !l.starts_with('#'))
        .collect::<Vec<_>>()
        .join("\n");
    assert!(
        !rules_only.contains("probe_1") && !rules_only.contains("freezer "),
        "{rules_only}"
    );
    assert!(rules_only.contains("?g isa probe") && rules_only.contains("?t isa freezer_unit"));

    // Other instances of the same classes: no question.
    let mut s2 = session(
        &w,
        library.clone(),
        vec![op("put", "probe_2", "freezer_b")],
        RecorderKind::Relevant,
    );
    assert_eq!(s2.run(ADA).unwrap(), &TeachState::Cycle(Status::Completed));
    assert_eq!(questions_in(&s2), 0);
    assert!(s2.session().state_facts().contains(&StateFact::new(
        "probe_2",
        "location",
        StateValue::sym("freezer_b")
    )));
    // Each learned action rule that fired succeeded.
    let stats = s2.session().rule_stats();
    let fired: Vec<_> = stats
        .iter()
        .filter(|(n, st)| {
            (n.starts_with("put_") || n.starts_with("grasp_"))
                && st.fired > 0
                && !n.ends_with("_params")
        })
        .collect();
    assert!(fired.len() >= 8, "{fired:?}");
    assert!(
        fired.iter().all(|(_, st)| st.succeeded == st.fired),
        "{fired:?}"
    );

    // And after another put in the same session (the robot starts elsewhere): still none.
    let mut s3 = session(
        &w,
        library,
        vec![
            op("put", "probe_2", "freezer_b"),
            op("put", "probe_3", "freezer"),
        ],
        RecorderKind::Relevant,
    );
    assert_eq!(s3.run(ADA).unwrap(), &TeachState::Cycle(Status::Completed));
    assert_eq!(questions_in(&s3), 0);
}

#[test]
fn the_same_demonstration_gives_the_same_rules_byte_for_byte() {
    let w = world("space-lab");
    let (a, _) = teach_put(&w);
    let (b, _) = teach_put(&w);
    assert_eq!(a.to_text(), b.to_text());
    // The files parse back to the same library, provenance included.
    let files = a.files();
    assert_eq!(
        files.keys().collect::<Vec<_>>(),
        vec![
            "grasp_probe.rules",
            "history.rules",
            "put_probe_freezer_unit.rules"
        ]
    );
    let sources = sources(&files);
    let back = Library::parse(&sources).unwrap();
    assert_eq!(back, a);
    assert_eq!(back.to_text(), a.to_text());
    assert!(back.rules().iter().all(|r| r.provenance.len() == 1 && r.provenance[0].demonstration == "test-session/op1"));
    // And they load as rules without diagnostics.
    let loaded = wismo_knowledge::load(&sources);
    assert!(loaded.diagnostics.is_empty(), "{:?}", loaded.diagnostics);
}

fn teach_plan_then_run(
    world_name: &str,
    teach: Vec<Operation>,
    run: Vec<Operation>,
) -> (Library, Figures) {
    let w = world(world_name);
    let teacher = Teacher::new(&w);
    let mut s = session(&w, Library::new(), teach, RecorderKind::Relevant);
    let fig = teach_through(&mut s, &teacher, &default_acceptance);
    let library = s.library().clone();
    let mut s2 = session(&w, library.clone(), run, RecorderKind::Relevant);
    let end = s2.run(ADA).unwrap().clone();
    assert_eq!(
        end,
        TeachState::Cycle(Status::Completed),
        "{:?}",
        s2.session().events().last()
    );
    assert_eq!(questions_in(&s2), 0);
    (library, fig)
}

#[test]
fn peg_in_hole_taught_once_mates_another_pair() {
    let (library, fig) = teach_plan_then_run(
        "assembly",
        vec![op("mate", "peg_1", "hole_3")],
        vec![op("mate", "peg_2", "hole_1")],
    );
    eprintln!("mate: {} answers, {} rules", fig.answers, library.len());
    // The mate's own rules, and the grasp it begins with (shared by every operator).
    assert!(
        library
            .rules()
            .iter()
            .all(|r| r.operator() == Some("mate") || r.name().starts_with("grasp_peg_"))
    );
}

#[test]
fn screwing_taught_once_drives_another_screw() {
    // Place both screws and take the tool with the hand-written rules' help? No: teach the
    // whole chain once on screw_1 / thread_1, then the same chain runs on screw_2 / thread_2.
    let (library, fig) = teach_plan_then_run(
        "assembly",
        vec![
            op("place", "screw_1", "thread_1"),
            op("pick_tool", "screwdriver", "tool_holder"),
            op("screw", "screwdriver", "thread_1"),
            op("return_tool", "screwdriver", "tool_holder"),
        ],
        vec![
            op("place", "screw_2", "thread_2"),
            op("pick_tool", "screwdriver", "tool_holder"),
            op("screw", "screwdriver", "thread_2"),
            op("return_tool", "screwdriver", "tool_holder"),
        ],
    );
    eprintln!("screwing: {} answers, {} rules", fig.answers, library.len());
    assert!(library.for_operator("screw").len() >= 3);
}

fn paper_figures(recorder: RecorderKind) -> (Figures, usize, Vec<(String, usize)>, usize) {
    let w = world("paper-assembly");
    let plan = w.plans()[0].operations.clone();
    assert_eq!(plan.len(), 60);
    let teacher = Teacher::new(&w);
    let mut s = session(&w, Library::new(), plan, recorder);
    let fig = teach_through(&mut s, &teacher, &default_acceptance);
    let taught: Vec<String> = s
        .records()
        .iter()
        .filter_map(|r| match r {
            Record::Accepted { operation, .. } => {
                let o = &s.session().plan()[*operation];
                Some(format!(
                    "{}: {}, {}, {}",
                    operation + 1,
                    o.operator,
                    o.gripped,
                    o.target
                ))
            }
            _ => None,
        })
        .collect();
    if recorder == RecorderKind::Relevant {
        eprintln!("taught: {taught:?}");
    }
    let lib = s.library();
    let mut per: Vec<(String, usize)> = Vec::new();
    for r in lib.rules() {
        let k = r
            .name()
            .split("_")
            .take_while(|p| p.parse::<u32>().is_err())
            .collect::<Vec<_>>()
            .join("_");
        match per.iter_mut().find(|(n, _)| *n == k) {
            Some((_, c)) => *c += 1,
            None => per.push((k, 1)),
        }
    }
    (fig, lib.len(), per, questions_in(&s))
}

#[test]
fn paper_scale_assembly_after_teaching_each_substrategy_once() {
    let (fig, rules, per, questions) = paper_figures(RecorderKind::Relevant);
    let (naive, naive_rules, _, naive_questions) = paper_figures(RecorderKind::Naive);
    eprintln!("paper-assembly (60 operations, 12 objects), teaching from classify.rules only:");
    eprintln!(
        "  relevant-condition recorder: {} taught operations, {questions} actions taught, {} operator answers, {rules} rules",
        fig.taught_operations, fig.answers
    );
    for (k, n) in &per {
        eprintln!("    {k}: {n} rules");
    }
    eprintln!(
        "  naive recorder (whole state):  {} taught operations, {naive_questions} actions taught, {} operator answers, {naive_rules} rules",
        naive.taught_operations, naive.answers
    );
    // Eight operations are taught once each (mate, place, pick_tool, screw, return_tool,
    // unscrew, remove of a screw and of a peg); the second pick_tool, which starts at the
    // holder with the jaws open, runs on the first one's rules now that the grasp no longer
    // excludes the positions its demonstration visited later. Everything else runs by itself.
    assert_eq!(fig.taught_operations, 8, "{per:?}");
    assert!(naive.taught_operations > 3 * fig.taught_operations);
    assert!(naive.answers > 3 * fig.answers);
    assert!(naive_rules > 3 * rules);
}

#[test]
fn a_contradictory_demonstration_is_caught_with_both_rules_shown() {
    let w = world("space-lab");
    let (library, _) = teach_put(&w);
    // A second operator, in a session started before those rules were accepted, teaches the
    // same substrategy but grips with a fixed 12 N.
    let mut s = session(
        &w,
        Library::new(),
        vec![op("put", "probe_2", "freezer_b")],
        RecorderKind::Relevant,
    );
    let teacher = Teacher::new(&w);
    loop {
        match s.state().clone() {
            TeachState::Cycle(Status::Running | Status::Paused) => {
                s.run(ADA).unwrap();
            }
            TeachState::Cycle(Status::NeedsInstruction(q)) => {
                let mut chosen = teacher.answer(&q, &s.session().state_facts());
                if chosen.action == "grip" {
                    chosen.params = vec![("force_n".into(), ParamValue::Number(12.0))];
                }
                choose_and_confirm(&mut s, chosen);
            }
            TeachState::Reviewing(_) => break,
            other => panic!("{other:?}"),
        }
    }
    // The shared library now has the first operator's rules.
    s.set_library(library).unwrap();
    let p = s.proposal().unwrap().clone();
    let conflicts = p.conflicts();
    assert_eq!(conflicts.len(), 1, "{:#?}", p.findings);
    let c = conflicts[0];
    assert_eq!(c.kind, FindingKind::Conflict);
    assert!(
        c.new_text.contains("param force_n = 12.0"),
        "{}",
        c.new_text
    );
    assert!(
        c.existing_text.contains("param force_n = ?g.grip_force_n"),
        "{}",
        c.existing_text
    );
    eprintln!("{c}");
    // The rest is the same as what was learned: redundant, not added twice.
    assert!(
        p.findings
            .iter()
            .filter(|f| f.kind == FindingKind::Redundant)
            .count()
            >= 10
    );
    match s.accept(ADA, default_acceptance(&p)) {
        Err(TeachError::Conflicts(f)) => assert_eq!(f.len(), 1),
        other => panic!("{other:?}"),
    }
    // Replacing the learned rule resolves it.
    let report = s
        .accept(
            ADA,
            Acceptance {
                on_conflict: wismo_planning::ConflictPolicy::ReplaceLearned,
                ..default_acceptance(&p)
            },
        )
        .unwrap();
    assert_eq!(report.replaced.len(), 1, "{report:?}");
    assert_eq!(report.installed.len(), 1, "{report:?}");
}

#[test]
fn only_the_controller_moves_the_arm() {
    let w = world("space-lab");
    let mut s = put_session(&w);
    assert!(matches!(
        s.take_control("bob"),
        Err(TeachError::NotController { .. })
    ));
    assert!(matches!(
        s.run("bob"),
        Err(TeachError::NotController { .. })
    ));
    assert!(matches!(
        s.run(ADA).unwrap(),
        TeachState::Cycle(Status::NeedsInstruction(_))
    ));
    // Watchers can read.
    assert!(!s.offers().is_empty());
    let offers = s.offers();
    let gross = offers.iter().find(|o| o.action == "gross_motion").unwrap();
    let texts: Vec<&str> = gross.params[0]
        .options
        .iter()
        .map(|o| o.text.as_str())
        .collect();
    assert_eq!(texts, vec!["pre(?g)", "pre(?t)"]);
    s.release_control(ADA).unwrap();
    s.take_control("bob").unwrap();
    assert!(matches!(
        s.choose(
            ADA,
            Chosen {
                action: "open_gripper".into(),
                params: vec![]
            }
        ),
        Err(TeachError::NotController { .. })
    ));
    // A bare number is no position.
    let bad = Chosen {
        action: "gross_motion".into(),
        params: vec![("target".into(), ParamValue::Number(0.5))],
    };
    assert!(matches!(
        s.choose("bob", bad),
        Err(TeachError::Invalid { field, .. }) if field == "params[0].value.number"
    ));
}

#[test]
fn undo_moves_the_arm_back_and_rolls_the_state_back() {
    let w = world("space-lab");
    let mut s = put_session(&w);
    let teacher = Teacher::new(&w);
    let TeachState::Cycle(Status::NeedsInstruction(q)) = s.run(ADA).unwrap().clone() else {
        panic!()
    };
    let state0 = s.session().state_facts();
    let tool0 = s.session().cell().sense().world_from_tool;
    let chosen = teacher.answer(&q, &state0);
    assert_eq!(chosen.action, "gross_motion");
    s.choose(ADA, chosen.clone()).unwrap();
    assert_ne!(s.session().state_facts(), state0);
    // Undo while confirming.
    assert!(matches!(
        s.undo(ADA).unwrap(),
        TeachState::Cycle(Status::NeedsInstruction(_))
    ));
    assert_eq!(s.session().state_facts(), state0);
    let back = s.session().cell().sense().world_from_tool;
    assert!(
        (back.translation.vector - tool0.translation.vector).norm() < 0.01,
        "{back} vs {tool0}"
    );
    // Undo after confirming: the last taught step.
    choose_and_confirm(&mut s, chosen);
    assert!(matches!(
        s.run(ADA).unwrap(),
        TeachState::Cycle(Status::NeedsInstruction(_))
    ));
    assert!(matches!(
        s.undo(ADA).unwrap(),
        TeachState::Cycle(Status::NeedsInstruction(_))
    ));
    assert_eq!(s.session().state_facts(), state0);
    assert!(matches!(s.undo(ADA), Err(TeachError::NothingToUndo)));
    assert!(
        s.records()
            .iter()
            .filter(|r| matches!(r, Record::Undone { .. }))
            .count()
            == 2
    );
}

#[test]
fn a_corrected_classification_becomes_a_classification_rule() {
    let w = world("space-lab");
    let mut s = put_session(&w);
    let teacher = Teacher::new(&w);
    let mut corrected = false;
    loop {
        match s.state().clone() {
            TeachState::Cycle(Status::Running | Status::Paused) => {
                s.run(ADA).unwrap();
            }
            TeachState::Cycle(Status::NeedsInstruction(q)) => {
                let chosen = teacher.answer(&q, &s.session().state_facts());
                let sense = chosen.action == "open_gripper" && !corrected;
                s.choose(ADA, chosen).unwrap();
                // The operator marks the freezer as holding one probe more on the release.
                let c = if sense
                    && s.session().state_facts().iter().any(|f| {
                        f.subject == "gripper"
                            && f.attribute == "holding"
                            && f.value == StateValue::sym("none")
                    })
                    && s.session()
                        .state_facts()
                        .iter()
                        .any(|f| f.subject == "probe_1" && f.value == StateValue::sym("freezer"))
                {
                    corrected = true;
                    vec![StateFact::new("freezer", "contents", StateValue::Int(1))]
                } else {
                    vec![]
                };
                s.confirm(ADA, c).unwrap();
            }
            TeachState::Reviewing(p) => {
                let classify: Vec<_> = p
                    .rules
                    .iter()
                    .filter(|r| r.name().ends_with("_classify"))
                    .collect();
                assert_eq!(classify.len(), 1, "{}", p.text());
                assert!(
                    classify[0].text().contains("set ?t.contents = 1"),
                    "{}",
                    classify[0].text()
                );
                s.accept(ADA, default_acceptance(&p)).unwrap();
            }
            TeachState::Cycle(Status::Completed) => break,
            other => panic!("{other:?}"),
        }
    }
    assert!(corrected);
    let mut s2 = session(
        &w,
        s.library().clone(),
        vec![op("put", "probe_2", "freezer_b")],
        RecorderKind::Relevant,
    );
    assert_eq!(s2.run(ADA).unwrap(), &TeachState::Cycle(Status::Completed));
    assert!(s2.session().state_facts().contains(&StateFact::new(
        "freezer_b",
        "contents",
        StateValue::Int(1)
    )));
}

#[test]
fn the_log_survives_a_torn_last_record_and_resumes_the_session() {
    let w = world("space-lab");
    let teacher = Teacher::new(&w);
    let mut s = session(
        &w,
        Library::new(),
        vec![
            op("put", "probe_1", "freezer"),
            op("put", "probe_2", "freezer_b"),
        ],
        RecorderKind::Relevant,
    );
    let mut bytes = Vec::new();
    let mut acked = Vec::new();
    // Teach four steps, syncing after each acknowledged one.
    for _ in 0..4 {
        if !matches!(s.state(), TeachState::Cycle(Status::NeedsInstruction(_))) {
            s.run(ADA).unwrap();
        }
        let TeachState::Cycle(Status::NeedsInstruction(q)) = s.state().clone() else {
            panic!()
        };
        let chosen = teacher.answer(&q, &s.session().state_facts());
        choose_and_confirm(&mut s, chosen);
        for r in s.take_unsynced() {
            bytes.extend_from_slice(encode_record(&r).as_bytes());
        }
        acked = s.records().to_vec();
    }
    // A crash in the middle of the next append: every cut point of that record.
    let next = encode_record(&Record::Undone {
        operation: 0,
        operator: ADA.into(),
    });
    for cut in 0..next.len() {
        let mut torn = bytes.clone();
        torn.extend_from_slice(&next.as_bytes()[..cut]);
        let (records, tail) = decode_log(&torn).unwrap();
        assert_eq!(records, acked, "cut at {cut}");
        assert_eq!(tail.valid_len, bytes.len());
    }
    // A bad record with good ones after it is corruption, not a torn tail.
    let mut bad = bytes.clone();
    let first_nl = bad.iter().position(|b| *b == b'\n').unwrap();
    bad[first_nl - 5] ^= 1;
    assert!(decode_log(&bad).is_err());

    // Resume from the log: same state, the session continues and completes.
    let (records, _) = decode_log(&bytes).unwrap();
    let cell = SimulatedCell::new(&w, CellConfig::default()).unwrap();
    let mut r = resumed(&w, teaching_base(), Library::new(), cell, &records);
    assert_eq!(r.session().state_facts(), s.session().state_facts());
    assert_eq!(r.records(), s.records());
    let fig = teach_through(&mut r, &teacher, &default_acceptance);
    assert_eq!(
        fig.taught_operations, 1,
        "the second put runs on what the first taught"
    );
}
