//! Teach-in: instruction sessions on the simulated cell, the recorder's rules, the checks,
//! the log and resume.
//!
//! The teaching rule base is `rules/handling/classify.rules` alone: the shipped classification
//! and model-update rules stay (the operator confirms what they classify), while every action
//! and parameter rule — `pick.rules`, `place.rules`, `tools.rules` — is what teaching must
//! replace. The "operator" in these tests answers each question the way the hand-written rule
//! base would (an oracle engine with all of `rules/handling/`), choosing from the offers.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::sync::Arc;

use wismo_cell::{CellConfig, SimulatedCell};
use wismo_knowledge::{Effect, Engine, Position, RuleKind, Value, load};
use wismo_planning::{
    Acceptance, Caps, Chosen, ConflictPolicy, FindingKind, InstructionSession, Involved, Library,
    ParamValue, Question, RecorderKind, Record, StateFact, StateValue, TeachError, TeachState,
    decode_log, encode_record, frames_from_world,
};
use wismo_robot::{Operation, World};

const ADA: &str = "ada";
const AT: &str = "2026-01-01T00:00:00Z";

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn world(name: &str) -> Arc<World> {
    Arc::new(World::load(&root().join("worlds").join(name)).unwrap())
}

fn handling(files: &[&str]) -> Vec<(String, String)> {
    files
        .iter()
        .map(|f| {
            let p = root().join("rules/handling").join(f);
            (format!("rules/handling/{f}"), std::fs::read_to_string(p).unwrap())
        })
        .collect()
}

fn teaching_base() -> Vec<(String, String)> {
    handling(&["classify.rules"])
}

fn op(a: &str, b: &str, c: &str) -> Operation {
    Operation {
        operator: a.into(),
        gripped: b.into(),
        target: c.into(),
    }
}

fn session(
    w: &Arc<World>,
    library: Library,
    plan: Vec<Operation>,
    recorder: RecorderKind,
) -> InstructionSession<SimulatedCell> {
    let cell = SimulatedCell::new(w, CellConfig::default()).unwrap();
    let mut s = InstructionSession::new(
        w.clone(),
        teaching_base(),
        library,
        cell,
        plan,
        Caps::default(),
        recorder,
        "test-session",
    )
    .unwrap();
    s.take_control(ADA).unwrap();
    s
}

/// The oracle operator: what the hand-written rules would do in the question's state.
struct Teacher {
    world: Arc<World>,
    rules: wismo_knowledge::RuleBase,
}

impl Teacher {
    fn new(world: &Arc<World>) -> Teacher {
        let texts = handling(&["classify.rules", "pick.rules", "place.rules", "tools.rules"]);
        let sources: Vec<(&str, &str)> = texts.iter().map(|(a, b)| (a.as_str(), b.as_str())).collect();
        let loaded = load(&sources);
        assert!(loaded.diagnostics.is_empty());
        Teacher {
            world: world.clone(),
            rules: loaded.rules,
        }
    }

    fn answer(&self, q: &Question, state: &[StateFact]) -> Chosen {
        let frames = frames_from_world(&self.world).unwrap();
        let mut e = Engine::new(&self.rules, &frames);
        let value = |e: &mut Engine, v: &StateValue| match v {
            StateValue::Sym(s) => e.sym(s),
            StateValue::Int(i) => Value::Int(*i),
            StateValue::Float(f) => Value::Float(*f),
            StateValue::Pos {
                kind,
                object,
                offset_m,
            } => {
                let (Value::Sym(kind), Value::Sym(object)) = (e.sym(kind), e.sym(object)) else {
                    unreachable!()
                };
                Value::Pos(Arc::new(Position {
                    kind,
                    object,
                    offset_m: *offset_m,
                }))
            }
        };
        for f in state {
            let v = value(&mut e, &f.value);
            e.set_state(&f.subject, &f.attribute, v);
        }
        let none = e.sym("none");
        e.set_state("action", "type", none);
        e.set_operation(&q.op.operator, &q.op.gripped, &q.op.target);
        let mut action = None;
        while let Some(f) = e.fire_next_of(&[RuleKind::Action]).unwrap() {
            if let Some(Effect::Action { action: a }) = f.effects.first() {
                action = Some(e.symbols().name(*a).to_owned());
                break;
            }
        }
        let action = action.expect("the hand-written rules know an action");
        let t = e.sym(&action);
        e.set_state("action", "type", t);
        let mut params: Vec<(String, ParamValue)> = Vec::new();
        while let Some(f) = e.fire_next_of(&[RuleKind::Parameter]).unwrap() {
            for eff in &f.effects {
                if let Effect::Param { name, value } = eff {
                    let n = e.symbols().name(*name).to_owned();
                    if params.iter().any(|(m, _)| *m == n) {
                        continue;
                    }
                    let p = match value {
                        Value::Pos(p) => {
                            let object = e.symbols().name(p.object);
                            ParamValue::Position {
                                kind: e.symbols().name(p.kind).to_owned(),
                                of: if object == q.op.gripped {
                                    Involved::Gripped
                                } else {
                                    Involved::Target
                                },
                                offset_m: p.offset_m,
                            }
                        }
                        v => {
                            let x = v.as_f64().unwrap();
                            // Prefer the object's attribute when it gives the same number.
                            let attr = ["grip_force_n"].iter().find_map(|a| {
                                let g = self.world.attributes_of(&q.op.gripped);
                                match g.get(*a) {
                                    Some(wismo_robot::Value::Number(n)) if *n == x => {
                                        Some(ParamValue::Attribute {
                                            of: Involved::Gripped,
                                            attribute: (*a).to_owned(),
                                            factor: 1.0,
                                        })
                                    }
                                    _ => None,
                                }
                            });
                            attr.unwrap_or(ParamValue::Number(x))
                        }
                    };
                    params.push((n, p));
                }
            }
        }
        Chosen { action, params }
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
            TeachState::Running | TeachState::Paused => {
                s.run(ADA).unwrap();
            }
            TeachState::Asking(q) => {
                fig.questions += 1;
                let chosen = teacher.answer(&q, &s.session().state_facts());
                s.choose(ADA, chosen).unwrap();
                s.confirm(ADA, vec![]).unwrap();
            }
            TeachState::Reviewing(p) => {
                fig.taught_operations += 1;
                let a = acceptance(&p);
                if let Err(e) = s.accept(ADA, a) {
                    panic!("{e}");
                }
            }
            TeachState::Completed => break,
            other => panic!("{other:?}\n{:?}", s.session().events().last()),
        }
    }
    fig.answers = s.answers().total();
    fig
}

fn default_acceptance(_: &wismo_planning::Proposal) -> Acceptance {
    Acceptance {
        merge: true,
        at: AT.into(),
        ..Acceptance::default()
    }
}

fn questions_in(s: &InstructionSession<SimulatedCell>) -> usize {
    s.records()
        .iter()
        .filter(|r| matches!(r, Record::Taught { .. }))
        .count()
}

/// Teaches `put, probe_1, freezer` and returns the library.
fn teach_put(w: &Arc<World>) -> (Library, InstructionSession<SimulatedCell>) {
    let mut s = session(w, Library::new(), vec![op("put", "probe_1", "freezer")], RecorderKind::Relevant);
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
    assert!(state.contains(&StateFact::new("probe_1", "location", StateValue::sym("freezer"))));
    eprintln!("learned put rules ({}):\n{}", library.len(), library.to_text());
    // Class level: no instance names in the rules.
    let text = library.to_text();
    let rules_only: String = text.lines().filter(|l| !l.starts_with('#')).collect::<Vec<_>>().join("\n");
    assert!(!rules_only.contains("probe_1") && !rules_only.contains("freezer "), "{rules_only}");
    assert!(rules_only.contains("?g isa probe") && rules_only.contains("?t isa freezer_unit"));

    // Other instances of the same classes: no question.
    let mut s2 = session(&w, library.clone(), vec![op("put", "probe_2", "freezer_b")], RecorderKind::Relevant);
    assert_eq!(s2.run(ADA).unwrap(), &TeachState::Completed);
    assert_eq!(questions_in(&s2), 0);
    assert!(s2.session().state_facts().contains(&StateFact::new("probe_2", "location", StateValue::sym("freezer_b"))));
    // Each learned action rule that fired succeeded.
    let stats = s2.session().rule_stats();
    let fired: Vec<_> = stats.iter().filter(|(n, st)| n.starts_with("put_") && st.fired > 0 && !n.ends_with("_params")).collect();
    assert!(fired.len() >= 8, "{fired:?}");
    assert!(fired.iter().all(|(_, st)| st.succeeded == st.fired), "{fired:?}");

    // And after another put in the same session (the robot starts elsewhere): still none.
    let mut s3 = session(
        &w,
        library,
        vec![op("put", "probe_2", "freezer_b"), op("put", "probe_3", "freezer")],
        RecorderKind::Relevant,
    );
    assert_eq!(s3.run(ADA).unwrap(), &TeachState::Completed);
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
    assert_eq!(files.keys().collect::<Vec<_>>(), vec!["put.rules"]);
    let sources: Vec<(&str, &str)> = files.iter().map(|(n, t)| (n.as_str(), t.as_str())).collect();
    let back = Library::parse(&sources).unwrap();
    assert_eq!(back, a);
    assert_eq!(back.to_text(), a.to_text());
    assert!(back.rules().iter().all(|r| r.provenance.len() == 1 && r.provenance[0].demonstration == "test-session/op1"));
    // And they load as rules without diagnostics.
    let loaded = load(&sources);
    assert!(loaded.diagnostics.is_empty(), "{:?}", loaded.diagnostics);
}

fn teach_plan_then_run(world_name: &str, teach: Vec<Operation>, run: Vec<Operation>) -> (Library, Figures) {
    let w = world(world_name);
    let teacher = Teacher::new(&w);
    let mut s = session(&w, Library::new(), teach, RecorderKind::Relevant);
    let fig = teach_through(&mut s, &teacher, &default_acceptance);
    let library = s.library().clone();
    let mut s2 = session(&w, library.clone(), run, RecorderKind::Relevant);
    let end = s2.run(ADA).unwrap().clone();
    assert_eq!(end, TeachState::Completed, "{:?}", s2.session().events().last());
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
    assert!(library.rules().iter().all(|r| r.operator() == Some("mate")));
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
