//! Criterion benchmarks: one recognise-act cycle with 10 000 recorder-shaped rules (plain,
//! with the agenda view read every cycle, with a breakpoint checked before every firing),
//! loading such a library and the shipped one (what a reload does per rule set), and
//! Manners-64 end to end.
//!
//! `cargo bench -p wismo-knowledge --bench engine`

// `criterion_group!` generates public functions without doc comments.
#![allow(missing_docs)]

use criterion::{Criterion, criterion_group, criterion_main};
use wismo_knowledge::{Engine, Frames, RuleKind, Value, load};

const OPERATORS: &[&str] = &[
    "put", "mate", "screw", "pick", "place", "insert", "remove", "turn", "open", "close",
];
const POSITIONS: &[&str] = &["pre", "grip", "place", "approach", "retreat"];
const GRIPPER: &[&str] = &["open", "closed", "holding"];
const ACTIONS: &[&str] = &[
    "gross_motion",
    "fine_motion",
    "open_gripper",
    "close_gripper",
    "grip",
    "sense_force",
];

/// Rules of the shape the teach-in recorder produces: the operation, class tests on the
/// gripped and target objects, and state tests on robot and gripper.
pub fn recorder_rules(n: usize) -> String {
    let mut s = String::new();
    for i in 0..n {
        let op = OPERATORS[i % OPERATORS.len()];
        let gclass = format!("part_{}", (i / 10) % 20);
        let tclass = format!("fixture_{}", (i / 200) % 5);
        let pos = POSITIONS[(i / 7) % POSITIONS.len()];
        let gs = GRIPPER[(i / 3) % GRIPPER.len()];
        let act = ACTIONS[i % ACTIONS.len()];
        s.push_str(&format!(
            "rule r{i} kind action salience {}\n  when operation {op} ?g ?t\n       ?g isa {gclass}\n       ?t isa {tclass}\n       state robot.at == {pos}(?g)\n       state gripper.state == {gs}\n  then action {act}\n",
            i % 3
        ));
    }
    s
}

/// A cell with a class hierarchy and a few objects.
pub fn recorder_frames() -> Frames {
    let mut f = Frames::new();
    let ok = |r: Result<&mut Frames, wismo_knowledge::FrameError>| assert!(r.is_ok());
    ok(f.add_class("object", None, &[], &[]));
    ok(f.add_class("part", Some("object"), &[], &["pre", "grip"]));
    ok(f.add_class("fixture", Some("object"), &[], &["pre", "place"]));
    for i in 0..20 {
        ok(f.add_class(&format!("part_{i}"), Some("part"), &[], &[]));
    }
    for i in 0..5 {
        ok(f.add_class(&format!("fixture_{i}"), Some("fixture"), &[], &[]));
    }
    for i in 0..4 {
        ok(f.add_instance(&format!("p{i}"), &format!("part_{}", i * 3), &[], None));
    }
    ok(f.add_instance("f0", "fixture_0", &[], None));
    ok(f.add_instance("f1", "fixture_2", &[], None));
    f
}

fn pos(e: &mut Engine, kind: &str, object: &str) -> Value {
    let (Value::Sym(kind), Value::Sym(object)) = (e.sym(kind), e.sym(object)) else {
        unreachable!()
    };
    Value::Pos(std::sync::Arc::new(wismo_knowledge::Position {
        kind,
        object,
        offset_m: [0.0; 3],
    }))
}

/// The engine of the 10 000-rule cycle benches: the recorder-shaped rules loaded, a put
/// operation set, and the two states the cycle alternates between (each set once).
fn cycle_engine() -> (Engine, [(Value, &'static str); 2]) {
    let text = recorder_rules(10_000);
    let loaded = load(&[("recorder.rules", &text)]);
    assert!(loaded.diagnostics.is_empty());
    let mut e = Engine::new(&loaded.rules, &recorder_frames());
    e.set_operation("put", "p0", "f0");
    let states = [
        (pos(&mut e, "pre", "p0"), "open"),
        (pos(&mut e, "grip", "p0"), "closed"),
    ];
    for k in 0..states.len() {
        update_model(&mut e, &states, k);
    }
    (e, states)
}

/// The model update after an action of cycle `k`: the robot's position and the gripper's
/// state of one of the two states the cycle alternates between.
fn update_model(e: &mut Engine, states: &[(Value, &'static str); 2], k: usize) {
    let (p, g) = &states[k % 2];
    e.set_state("robot", "at", p.clone());
    let g = e.sym(g);
    e.set_state("gripper", "state", g);
}

fn bench_cycle(c: &mut Criterion) {
    let (mut e, states) = cycle_engine();
    let mut k = 0usize;
    c.bench_function("cycle_10000_rules", |b| {
        b.iter(|| {
            // One recognise-act cycle: the model update after an action (two state changes),
            // then selection of the next action by the rules.
            k += 1;
            update_model(&mut e, &states, k);
            let f = e.fire_next_of(&[RuleKind::Action]).ok().flatten();
            assert!(f.is_some());
            f
        })
    });
}

/// The cycle of `cycle_10000_rules` with the debugger's work added: `view` reads the whole
/// agenda in firing order every cycle (the agenda view), `breakpoint` asks before each firing
/// which rule is next and compares it with a set breakpoint (one that never matches: the cost
/// every cycle pays while a breakpoint is set).
fn bench_debugging(c: &mut Criterion) {
    let (mut e, states) = cycle_engine();
    let mut k = 0usize;
    let mut listed = 0usize;
    c.bench_function("cycle_10000_rules_agenda_view", |b| {
        b.iter(|| {
            k += 1;
            update_model(&mut e, &states, k);
            let view = e.activations();
            listed = listed.max(view.len());
            let f = e.fire_next_of(&[RuleKind::Action]).ok().flatten();
            assert_eq!(f.map(|f| f.rule), f_rule(&view));
            view.len()
        })
    });
    eprintln!("agenda view: up to {listed} activations listed per cycle");
    let breakpoint = "r9999";
    c.bench_function("cycle_10000_rules_breakpoint", |b| {
        b.iter(|| {
            k += 1;
            update_model(&mut e, &states, k);
            let next = e.next_rule_of_except(&[RuleKind::Action], &|_| false);
            let stop = next.is_some_and(|r| e.rule_name(r) == breakpoint);
            assert!(!stop);
            e.fire_next_of(&[RuleKind::Action]).ok().flatten()
        })
    });
}

/// The first action activation of a view: what `fire_next_of(&[Action])` fires.
fn f_rule(view: &[wismo_knowledge::Activation]) -> Option<usize> {
    view.iter()
        .find(|a| a.kind == RuleKind::Action)
        .map(|a| a.rule)
}

/// What a reload does per rule set: parse, resolve and compile the rules against the frames.
fn bench_reload(c: &mut Criterion) {
    let text = recorder_rules(10_000);
    let mut group = c.benchmark_group("reload");
    group.sample_size(10);
    group.bench_function("10000_rules", |b| {
        b.iter(|| {
            let loaded = load(&[("recorder.rules", &text)]);
            assert!(loaded.diagnostics.is_empty());
            Engine::new(&loaded.rules, &recorder_frames()).rule_count()
        })
    });
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../rules");
    let mut files: Vec<(String, String)> = ["handling", "operators"]
        .iter()
        .flat_map(|d| std::fs::read_dir(root.join(d)).into_iter().flatten())
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "rules"))
        .filter_map(|p| Some((p.display().to_string(), std::fs::read_to_string(&p).ok()?)))
        .collect();
    files.sort();
    let sources: Vec<(&str, &str)> = files
        .iter()
        .map(|(n, t)| (n.as_str(), t.as_str()))
        .collect();
    group.bench_function("shipped", |b| {
        b.iter(|| {
            let loaded = load(&sources);
            assert!(loaded.diagnostics.is_empty(), "{:?}", loaded.diagnostics);
            Engine::new(&loaded.rules, &recorder_frames()).rule_count()
        })
    });
    group.finish();
}

fn bench_manners(c: &mut Criterion) {
    let dir = std::env::var("WISMO_CLIPS_FACTS")
        .unwrap_or_else(|_| "/work/shared/benchmarks/clips-facts".into());
    let Ok(facts) = std::fs::read_to_string(format!("{dir}/manners64.fct")) else {
        eprintln!("manners64.fct not found in {dir}; set WISMO_CLIPS_FACTS");
        return;
    };
    let program = include_str!("programs/manners.rules");
    let loaded = load(&[("manners.rules", program)]);
    let mut group = c.benchmark_group("classic");
    group.sample_size(10);
    group.bench_function("manners64", |b| {
        b.iter(|| {
            let mut e = Engine::from_rule_base(&loaded.rules);
            let _ = wismo_knowledge::assert_clips_facts(&mut e, &facts);
            let r = wismo_knowledge::run(&mut e, wismo_knowledge::RunOptions::default());
            assert!(matches!(r, Ok(ref r) if r.fired == 2271));
        })
    });
    group.finish();
}

criterion_group!(
    benches,
    bench_cycle,
    bench_debugging,
    bench_reload,
    bench_manners
);
criterion_main!(benches);
