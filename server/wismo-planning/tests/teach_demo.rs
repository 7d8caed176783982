//! Teach-in by an independent teacher: the scripted operator acts from
//! `tests/demonstrations/handling.demo`, written as a person demonstrates each substrategy,
//! not from `rules/handling`. The teaching rule base is `rules/handling/classify.rules` alone.
//!
//! The operator follows the workbench's prediction when it is what they would do (and the
//! substrategy offered does only steps they demonstrate for the operator), chooses their own
//! action otherwise, goes on when an outcome is what the action was meant to achieve, and
//! accepts each review. Afterwards every step of every taught operation — taught or run by
//! followed rules — is checked against what the person would have done there.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

mod demonstrator;

use std::path::Path;
use std::sync::Arc;

use common::{ADA, acceptance, op, resumed, root, teaching_base};
use demonstrator::Demonstrator;
use wismo_cell::{CellConfig, SimulatedCell};
use wismo_planning::{
    Answers, InstructionSession, Library, Record, RecorderKind, StateFact, StateValue, Status,
    TeachState, substrategy_of,
};
use wismo_robot::{Operation, World};

fn world(name: &str) -> Arc<World> {
    common::world(name)
}

fn test_world(name: &str) -> Arc<World> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/worlds")
        .join(name);
    Arc::new(World::load(&dir).unwrap())
}

fn person() -> Demonstrator {
    let p = root().join("tests/demonstrations/handling.demo");
    Demonstrator::parse(
        "tests/demonstrations/handling.demo",
        &std::fs::read_to_string(p).unwrap(),
    )
    .unwrap()
}

/// A session teaching `plan` in `w` on `library` with the relevant-condition recorder,
/// controlled by Ada.
fn session(
    w: &Arc<World>,
    library: Library,
    plan: Vec<Operation>,
) -> InstructionSession<SimulatedCell> {
    common::teaching_session(w, library, plan, RecorderKind::Relevant, "demo-session")
}

/// Per operation taught: questions and the answers given.
#[derive(Debug, Default, Clone)]
struct Taught {
    operation: usize,
    questions: usize,
    answers: Answers,
    rules: Vec<String>,
}

/// Teaches a whole session from the demonstration file.
fn teach_through(s: &mut InstructionSession<SimulatedCell>, person: &Demonstrator) -> Vec<Taught> {
    let mut out: Vec<Taught> = Vec::new();
    let mut questions = 0;
    let mut before = Answers::default();
    loop {
        match s.state().clone() {
            TeachState::Cycle(Status::Running | Status::Paused) => {
                s.run(ADA).unwrap();
            }
            TeachState::Cycle(Status::NeedsInstruction(q)) => {
                questions += 1;
                let state = s.session().state_facts();
                let mine = person.answer(&q.op, &state);
                let follow = s
                    .prediction()
                    .is_some_and(|p| person.agrees(&q.op, &state, &p.chosen, &p.sequence));
                if follow {
                    s.follow(ADA).unwrap();
                } else {
                    let outcome = s.choose(ADA, mine).unwrap().clone();
                    assert!(
                        outcome.as_meant,
                        "the person would have to look: {outcome:?}"
                    );
                    s.confirm(ADA, vec![]).unwrap();
                }
            }
            TeachState::Reviewing(p) => {
                let operation = p.demonstration.operation_index;
                for u in &p.unseen {
                    eprintln!(
                        "  review: `{}` would also fire where never shown: {}",
                        u.rule, u.situation
                    );
                }
                let report = s
                    .accept(ADA, acceptance())
                    .unwrap_or_else(|e| panic!("{e}"));
                let now = s.answers();
                out.push(Taught {
                    operation,
                    questions,
                    answers: Answers {
                        choices: now.choices - before.choices,
                        predicted: now.predicted - before.predicted,
                        confirmations: now.confirmations - before.confirmations,
                        continued: now.continued - before.continued,
                        corrections: now.corrections - before.corrections,
                        reviews: now.reviews - before.reviews,
                        undos: now.undos - before.undos,
                    },
                    rules: report.installed,
                });
                questions = 0;
                before = now;
            }
            TeachState::Cycle(Status::Completed) => break,
            other => panic!("{other:?}\n{:?}", s.session().events().last()),
        }
    }
    out
}

/// Every step of every demonstration is what the person does in its situation.
fn check_steps_against_the_person(s: &InstructionSession<SimulatedCell>, person: &Demonstrator) {
    for d in s.demonstrations() {
        for (i, step) in d.steps.iter().enumerate() {
            assert!(
                person.would_do(
                    s.session().world(),
                    &d.op,
                    &step.before,
                    &step.action,
                    &step.params
                ),
                "{} step {}: {} {:?} (by {:?}) is not what the person does there",
                d.id,
                i + 1,
                step.action,
                step.params,
                step.rule
            );
        }
    }
}

fn questions_in(s: &InstructionSession<SimulatedCell>) -> usize {
    s.records()
        .iter()
        .filter(|r| matches!(r, Record::Taught { .. } | Record::Followed { .. }))
        .count()
}

#[test]
fn the_paper_assembly_is_taught_in_at_most_40_answers_by_a_person_s_demonstration() {
    let w = world("paper-assembly");
    let plan = w.plans()[0].operations.clone();
    assert_eq!(plan.len(), 60);
    let person = person();
    let mut s = session(&w, Library::new(), plan.clone());
    let taught = teach_through(&mut s, &person);
    check_steps_against_the_person(&s, &person);
    let a = s.answers();
    let lib = s.library();
    eprintln!("paper-assembly taught from tests/demonstrations/handling.demo:");
    eprintln!(
        "| operation | questions | choices (followed) | confirmations | corrections | reviews | rules installed |"
    );
    for t in &taught {
        let o = &plan[t.operation];
        eprintln!(
            "| {}: {}, {}, {} | {} | {} ({}) | {} | {} | {} | {} |",
            t.operation + 1,
            o.operator,
            o.gripped,
            o.target,
            t.questions,
            t.answers.choices,
            t.answers.predicted,
            t.answers.confirmations,
            t.answers.corrections,
            t.answers.reviews,
            t.rules.len()
        );
    }
    let mut per: Vec<(String, usize)> = Vec::new();
    for r in lib.rules() {
        let k = substrategy_of(r.name());
        match per.iter_mut().find(|(n, _)| *n == k) {
            Some((_, c)) => *c += 1,
            None => per.push((k, 1)),
        }
    }
    eprintln!("rules per substrategy: {per:?}");
    eprintln!(
        "total: {} questions, {} answers ({} choices of which {} followed, {} confirmations, {} corrections, {} reviews, {} undos; {} outcomes confirmed by going on), {} rules",
        questions_in(&s),
        a.total(),
        a.choices,
        a.predicted,
        a.confirmations,
        a.corrections,
        a.reviews,
        a.undos,
        a.continued,
        lib.len()
    );
    eprintln!("{}", lib.to_text());
    assert!(a.total() <= 40, "{a:?}");
    assert!(lib.len() <= 60, "{}", lib.len());
    // Every operation not taught ran with no question.
    let taught_ops: Vec<usize> = taught.iter().map(|t| t.operation).collect();
    for r in s.records() {
        if let Record::Taught { operation, .. } | Record::Followed { operation, .. } = r {
            assert!(taught_ops.contains(operation));
        }
    }
    // The grasp learned on a peg is shared: followed by the screws' place and by the tool's
    // pick_tool, its rules now test the root class and carry those demonstrations.
    let grasp: Vec<_> = lib
        .rules()
        .iter()
        .filter(|r| r.name().starts_with("grasp_peg_"))
        .collect();
    assert!(!grasp.is_empty(), "{per:?}");
    for r in &grasp {
        let ops: Vec<&str> = r.provenance.iter().map(|p| p.operation.as_str()).collect();
        assert!(
            ops.iter().any(|o| o.starts_with("place,"))
                && ops.iter().any(|o| o.starts_with("pick_tool,")),
            "{}: {ops:?}",
            r.name()
        );
    }

    // Taught once, the library runs the whole plan again with no question.
    let mut again = session(&w, lib.clone(), plan);
    assert_eq!(
        again.run(ADA).unwrap(),
        &TeachState::Cycle(Status::Completed)
    );
    assert_eq!(questions_in(&again), 0);
}

fn teach_put() -> Library {
    let w = world("space-lab");
    let person = person();
    let mut s = session(&w, Library::new(), vec![op("put", "probe_1", "freezer")]);
    let taught = teach_through(&mut s, &person);
    assert_eq!(taught.len(), 1);
    check_steps_against_the_person(&s, &person);
    s.library().clone()
}

fn runs_without_question(w: &Arc<World>, library: &Library, plan: Vec<Operation>) {
    let mut s = session(w, library.clone(), plan.clone());
    let end = s.run(ADA).unwrap().clone();
    assert_eq!(
        end,
        TeachState::Cycle(Status::Completed),
        "{plan:?}: {:?}",
        s.session().events().last()
    );
    assert_eq!(questions_in(&s), 0, "{plan:?}");
    for o in &plan {
        assert!(s.session().state_facts().contains(&StateFact::new(
            &o.gripped,
            "location",
            StateValue::sym(&o.target)
        )));
    }
}

#[test]
fn a_put_taught_once_runs_from_other_start_positions() {
    let w = world("space-lab");
    let library = teach_put();
    // At home.
    runs_without_question(&w, &library, vec![op("put", "probe_2", "freezer_b")]);
    // The second put starts at another object's position (the other freezer's pre-position).
    runs_without_question(
        &w,
        &library,
        vec![
            op("put", "probe_2", "freezer_b"),
            op("put", "probe_3", "freezer"),
        ],
    );
}

#[test]
fn a_put_taught_once_runs_twice_into_the_same_container() {
    let w = world("space-lab");
    let library = teach_put();
    // The second put starts at the target's own pre-position, with the jaws open.
    runs_without_question(
        &w,
        &library,
        vec![
            op("put", "probe_2", "freezer"),
            op("put", "probe_3", "freezer"),
        ],
    );
}

#[test]
fn the_same_demonstration_gives_the_same_rules_byte_for_byte() {
    let a = teach_put();
    let b = teach_put();
    assert_eq!(a.files(), b.files());
    assert!(!a.is_empty());
}

#[test]
fn the_taught_assembly_runs_in_a_rearranged_cell_with_other_instances() {
    let w = world("paper-assembly");
    let plan = w.plans()[0].operations.clone();
    let person = person();
    let mut s = session(&w, Library::new(), plan.clone());
    teach_through(&mut s, &person);
    let library = s.library().clone();
    // The same demonstration gives the same rules, byte for byte, also at the paper's scale.
    let mut again = session(&w, Library::new(), plan);
    teach_through(&mut again, &person);
    assert_eq!(again.library().files(), library.files());
    let moved = test_world("paper-assembly-moved");
    for p in moved.plans() {
        let mut r = session(&moved, library.clone(), p.operations.clone());
        let end = r.run(ADA).unwrap().clone();
        assert_eq!(
            end,
            TeachState::Cycle(Status::Completed),
            "plan {}: {:?}",
            p.name,
            r.session().events().last()
        );
        assert_eq!(questions_in(&r), 0, "plan {}", p.name);
    }
}

#[test]
fn offers_fit_the_operation_and_why_lists_every_failed_rule() {
    let w = world("space-lab");
    let mut s = session(&w, Library::new(), vec![op("put", "probe_1", "freezer")]);
    assert!(matches!(
        s.run(ADA).unwrap(),
        TeachState::Cycle(Status::NeedsInstruction(_))
    ));
    let offers = s.offers();
    let fit: Vec<&str> = offers
        .iter()
        .filter(|o| !o.more)
        .map(|o| o.action.as_str())
        .collect();
    let more: Vec<&str> = offers
        .iter()
        .filter(|o| o.more)
        .map(|o| o.action.as_str())
        .collect();
    assert_eq!(
        fit,
        vec!["gross_motion", "fine_motion", "open_gripper", "grip"],
        "{more:?}"
    );
    assert!(more.contains(&"screw") && more.contains(&"sense_force"));
    // No tool parameter for a probe.
    assert!(
        offers
            .iter()
            .all(|o| o.params.iter().all(|p| p.name != "tool"))
    );

    let a = world("assembly");
    let mut t = session(
        &a,
        Library::new(),
        vec![op("screw", "screwdriver", "thread_1")],
    );
    assert!(matches!(
        t.run(ADA).unwrap(),
        TeachState::Cycle(Status::NeedsInstruction(_))
    ));
    let offers = t.offers();
    let screw = offers.iter().find(|o| o.action == "screw").unwrap();
    assert!(!screw.more);
    assert!(
        offers
            .iter()
            .find(|o| o.action == "fine_motion")
            .unwrap()
            .params
            .iter()
            .any(|p| p.name == "tool")
    );

    // A put's rules in an assembly cell: every learned action rule fails, and each is listed.
    let library = teach_put();
    let actions = library
        .rules()
        .iter()
        .filter(|r| r.decl.kind == wismo_knowledge::RuleKind::Action)
        .count();
    let mut m = session(&a, library, vec![op("mate", "peg_1", "hole_3")]);
    let TeachState::Cycle(Status::NeedsInstruction(q)) = m.run(ADA).unwrap().clone() else {
        panic!()
    };
    assert_eq!(q.why.len(), actions, "{:#?}", q.why);
    assert!(
        q.why.iter().all(|w| w.contains("held, condition")),
        "{:#?}",
        q.why
    );
}

/// Teaches `mate, peg_1, hole_3` in the assembly cell from the person's demonstration.
fn teach_mate() -> Library {
    let a = world("assembly");
    // Another session than the one that follows it, so that a resume keeps these rules.
    let plan = vec![op("mate", "peg_1", "hole_3")];
    let mut s = common::teaching_session(
        &a,
        Library::new(),
        plan,
        RecorderKind::Relevant,
        "mate-session",
    );
    teach_through(&mut s, &person());
    s.library().clone()
}

#[test]
fn a_followed_prediction_runs_the_substrategy_and_can_be_undone_and_resumed() {
    let a = world("assembly");
    let library = teach_mate();
    let person = person();
    let mut s = session(
        &a,
        library.clone(),
        vec![op("place", "screw_1", "thread_1")],
    );
    assert!(matches!(
        s.run(ADA).unwrap(),
        TeachState::Cycle(Status::NeedsInstruction(_))
    ));
    let start = s.session().state_facts();
    let p = s.prediction().unwrap().clone();
    // The grasp learned on a peg, for a screw: its first action, parameters filled in.
    assert_eq!(p.substrategy, "grasp_peg");
    assert_eq!(
        p.chosen,
        person.answer(&op("place", "screw_1", "thread_1"), &start)
    );
    assert_eq!(
        p.lift.gripped_class,
        Some(("peg".to_owned(), "part".to_owned()))
    );
    assert!(p.sequence.len() >= 5, "{:?}", p.sequence);
    // Following it runs the whole grasp by the lifted rules, then asks about the rest.
    s.follow(ADA).unwrap();
    assert!(matches!(
        s.run(ADA).unwrap(),
        TeachState::Cycle(Status::NeedsInstruction(_))
    ));
    assert!(s.session().state_facts().contains(&StateFact::new(
        "gripper",
        "holding",
        StateValue::sym("screw_1")
    )));
    let p2 = s.prediction().unwrap().clone();
    assert_eq!(p2.substrategy, "mate_peg_hole");
    assert_eq!(p2.lift.operator.as_deref(), Some("place"));
    // Undo takes the followed substrategy back: the arm returns and the question is the first.
    assert!(matches!(
        s.undo(ADA).unwrap(),
        TeachState::Cycle(Status::NeedsInstruction(_))
    ));
    assert_eq!(s.session().state_facts(), start);
    assert_eq!(
        s.prediction().map(|p| p.substrategy.as_str()),
        Some("grasp_peg")
    );
    // Follow both, review, accept: the lifted rules replace the peg-level ones.
    s.follow(ADA).unwrap();
    s.run(ADA).unwrap();
    s.follow(ADA).unwrap();
    let TeachState::Reviewing(proposal) = s.run(ADA).unwrap().clone() else {
        panic!("{:?}", s.state())
    };
    assert!(proposal.followed.iter().any(|n| n == "grasp_peg_01"));
    assert!(
        proposal
            .rules
            .iter()
            .find(|r| r.name() == "grasp_peg_01")
            .unwrap()
            .text()
            .contains("?g isa part")
    );
    let answers = s.answers();
    assert_eq!(
        (answers.choices, answers.predicted, answers.undos),
        (3, 3, 1)
    );

    // The log resumes to the same state and proposal.
    let cell = SimulatedCell::new(&a, CellConfig::default()).unwrap();
    let mut r = resumed(&a, teaching_base(), library, cell, s.records());
    // The log ends with the last follow; going on from there reaches the same review.
    assert!(matches!(r.run(ADA).unwrap(), TeachState::Reviewing(_)));
    assert_eq!(r.session().state_facts(), s.session().state_facts());
    assert_eq!(
        r.proposal().map(|p| p.text()),
        s.proposal().map(|p| p.text())
    );
}
