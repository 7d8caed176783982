//! Golden, must-fail, round-trip and behaviour tests over the rule files.
#![allow(clippy::expect_used, clippy::unwrap_used)]

use std::path::{Path, PathBuf};

use wismo_knowledge::{
    Effect, Engine, RuleKind, RunError, RunOptions, Value, WhyNot, assert_clips_facts, load, parse,
    print, run,
};

fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn rule_files() -> Vec<PathBuf> {
    let mut files = Vec::new();
    for dir in [
        repo_root().join("rules/examples"),
        Path::new(env!("CARGO_MANIFEST_DIR")).join("benches/programs"),
    ] {
        for e in std::fs::read_dir(&dir).expect("rule directory exists") {
            let p = e.expect("dir entry").path();
            if p.extension().is_some_and(|x| x == "rules") {
                files.push(p);
            }
        }
    }
    files.sort();
    assert!(
        files.len() >= 5,
        "expected the shipped rule files, found {files:?}"
    );
    files
}

fn name_of(p: &Path) -> String {
    p.file_stem()
        .expect("file name")
        .to_string_lossy()
        .to_string()
}

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).expect("readable file")
}

#[test]
fn shipped_rule_files_load_without_diagnostics() {
    for f in rule_files() {
        let text = read(&f);
        let loaded = load(&[(&name_of(&f), &text)]);
        assert!(
            loaded.diagnostics.is_empty(),
            "{}: {:?}",
            f.display(),
            loaded.diagnostics
        );
        assert!(!loaded.rules.is_empty(), "{} has rules", f.display());
    }
}

#[test]
fn golden_parse_snapshots() {
    for f in rule_files() {
        let (ast, diags) = parse(&name_of(&f), &read(&f));
        assert!(diags.is_empty());
        insta::assert_snapshot!(format!("print_{}", name_of(&f)), print(&ast));
    }
}

#[test]
fn golden_resolve_and_network_snapshots() {
    for f in rule_files() {
        let loaded = load(&[(&name_of(&f), &read(&f))]);
        insta::assert_snapshot!(format!("resolved_{}", name_of(&f)), loaded.rules.dump());
        let engine = Engine::from_rule_base(&loaded.rules);
        insta::assert_snapshot!(format!("network_{}", name_of(&f)), engine.network_dump());
    }
}

#[test]
fn parse_print_parse_is_identity() {
    for f in rule_files() {
        let (ast, _) = parse("a", &read(&f));
        let printed = print(&ast);
        let (again, diags) = parse("b", &printed);
        assert!(
            diags.is_empty(),
            "{}: printed text reparses: {diags:?}\n{printed}",
            f.display()
        );
        assert_eq!(ast, again, "{}", f.display());
        assert_eq!(printed, print(&again), "printing is a fixpoint");
    }
}

#[test]
fn must_fail_files_give_their_expected_diagnostics() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/must-fail");
    let mut seen = 0;
    let mut entries: Vec<PathBuf> = std::fs::read_dir(&dir)
        .expect("must-fail dir")
        .map(|e| e.expect("entry").path())
        .collect();
    entries.sort();
    for p in entries
        .iter()
        .filter(|p| p.extension().is_some_and(|x| x == "rules"))
    {
        let file = p.file_name().expect("name").to_string_lossy().to_string();
        let loaded = load(&[(&file, &read(p))]);
        let got: Vec<String> = loaded.diagnostics.iter().map(|d| d.to_string()).collect();
        let expected = read(&p.with_extension("expected"));
        let expected: Vec<&str> = expected.lines().filter(|l| !l.trim().is_empty()).collect();
        assert_eq!(got, expected, "{file}");
        seen += 1;
    }
    assert!(seen >= 4);
}

#[test]
fn one_bad_rule_does_not_hide_the_others() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/must-fail/several-errors.rules");
    let loaded = load(&[("several-errors.rules", &read(&dir))]);
    assert_eq!(loaded.diagnostics.len(), 3);
    let names: Vec<&str> = loaded.rules.rule_names().collect();
    assert_eq!(names, ["good"]);
}

fn engine_for(file: &str) -> Engine {
    let path = repo_root().join("rules/examples").join(file);
    let loaded = load(&[(file, &read(&path))]);
    assert!(loaded.diagnostics.is_empty(), "{:?}", loaded.diagnostics);
    Engine::from_rule_base(&loaded.rules)
}

fn trace(engine: &mut Engine, cap: usize) -> String {
    let report = run(
        engine,
        RunOptions {
            max_firings: cap,
            record: true,
        },
    )
    .expect("run ends");
    let mut out = String::new();
    for f in &report.firings {
        let e = engine.explain(f);
        out.push_str(&format!("{} [{}]\n", e.rule, e.kind.keyword()));
        for (v, x) in &e.bindings {
            out.push_str(&format!("  {v} = {x}\n"));
        }
        for (c, m) in &e.matched {
            out.push_str(&format!("  {c}  <=  {}\n", m.as_deref().unwrap_or("-")));
        }
        for x in &e.effects {
            out.push_str(&format!("  => {x}\n"));
        }
    }
    out
}

#[test]
fn golden_firing_traces() {
    let mut e = engine_for("refraction.rules");
    insta::assert_snapshot!("trace_refraction", trace(&mut e, 100));
    let mut e = engine_for("put-probe.rules");
    insta::assert_snapshot!("trace_put_probe", trace(&mut e, 100));
}

#[test]
fn refraction_fires_each_match_once() {
    let mut e = engine_for("refraction.rules");
    let report = run(
        &mut e,
        RunOptions {
            max_firings: 100,
            record: true,
        },
    )
    .expect("quiescence");
    let greets = report
        .firings
        .iter()
        .filter(|f| e.rule_name(f.rule) == "greet")
        .count();
    let counts = report
        .firings
        .iter()
        .filter(|f| e.rule_name(f.rule) == "count_up")
        .count();
    // ada plus the three persons 0, 1, 2 created by count_up: each greeted exactly once.
    assert_eq!((greets, counts), (4, 3));
    assert_eq!(
        e.why_not("greet").expect("rule exists"),
        WhyNot::AlreadyFired { matches: 4 }
    );
}

#[test]
fn runaway_cycle_ends_at_the_cap_naming_the_rules() {
    let mut e = engine_for("runaway.rules");
    let err = run(
        &mut e,
        RunOptions {
            max_firings: 50,
            record: false,
        },
    )
    .expect_err("runaway");
    match err {
        RunError::FiringCap { cap, rules } => {
            assert_eq!(cap, 50);
            let names: Vec<&str> = rules.iter().map(|(r, _)| r.as_str()).collect();
            assert_eq!(names, ["switch_off", "switch_on"]);
            assert_eq!(rules.iter().map(|(_, n)| n).sum::<usize>(), 50);
        }
        other => panic!("unexpected {other:?}"),
    }
}

#[test]
fn class_tests_honour_inheritance() {
    let src = "
        class object
        class part < object
        class probe < part
        class container < object
        instance probe_1 : probe
        instance box_1 : container
        template seen(name, as)
        rule parts when ?x isa part then assert seen(name: ?x, as: part)
        rule objects when ?x isa object then assert seen(name: ?x, as: object)
        rule probes when ?x isa probe then assert seen(name: ?x, as: probe)
    ";
    let loaded = load(&[("inherit.rules", src)]);
    assert!(loaded.diagnostics.is_empty(), "{:?}", loaded.diagnostics);
    let mut e = Engine::from_rule_base(&loaded.rules);
    let report = run(
        &mut e,
        RunOptions {
            max_firings: 100,
            record: true,
        },
    )
    .expect("run");
    let mut seen: Vec<String> = report
        .firings
        .iter()
        .flat_map(|f| f.effects.iter().map(|x| e.effect_text(x)))
        .collect();
    seen.sort();
    assert_eq!(
        seen,
        [
            "assert seen(name: box_1, as: object)",
            "assert seen(name: probe_1, as: object)",
            "assert seen(name: probe_1, as: part)",
            "assert seen(name: probe_1, as: probe)",
        ]
    );
}

#[test]
fn attribute_tests_use_inherited_values() {
    let src = "
        class part attributes(mass_kg = 2.0, material = steel)
        class probe < part attributes(mass_kg = 0.3)
        instance p : probe
        instance q : part
        template light(name)
        rule light when ?x isa part  ?x.mass_kg < 1  ?x.material == steel then assert light(name: ?x)
    ";
    let loaded = load(&[("attrs.rules", src)]);
    assert!(loaded.diagnostics.is_empty(), "{:?}", loaded.diagnostics);
    let mut e = Engine::from_rule_base(&loaded.rules);
    let report = run(
        &mut e,
        RunOptions {
            max_firings: 10,
            record: true,
        },
    )
    .expect("run");
    assert_eq!(report.fired, 1);
    assert_eq!(
        e.effect_text(&report.firings[0].effects[0]),
        "assert light(name: p)"
    );
}

#[test]
fn wismo_cycle_selects_actions_and_parameters_by_kind() {
    let mut e = engine_for("put-probe.rules");
    let f = e
        .fire_next_of(&[RuleKind::Action])
        .expect("fires")
        .expect("an action rule applies");
    assert_eq!(e.rule_name(f.rule), "approach_probe");
    assert_eq!(e.effect_text(&f.effects[0]), "action gross_motion");
    let p = e
        .fire_next_of(&[RuleKind::Parameter])
        .expect("fires")
        .expect("a parameter rule applies");
    assert_eq!(e.effect_text(&p.effects[0]), "param target = pre(probe_1)");
    // The action level reaches the pre-position; the update is the caller's to perform.
    let at = e.sym("probe_1");
    let pre = e.sym("pre");
    let (Value::Sym(obj), Value::Sym(kind)) = (at, pre) else {
        panic!("symbols")
    };
    let pos = Value::Pos(std::sync::Arc::new(wismo_knowledge::Position {
        kind,
        object: obj,
        offset_m: [0.0; 3],
    }));
    e.set_state("robot", "at", pos);
    let f = e
        .fire_next_of(&[RuleKind::Action])
        .expect("fires")
        .expect("next action");
    assert_eq!(e.rule_name(f.rule), "open_before_grip");
    // Classification from the sensor batch.
    let contact = e.sym("stopped_on_contact");
    e.set_sensors(&[
        ("action_state", contact),
        ("grip_force_n", Value::Float(7.5)),
    ]);
    let c = e
        .fire_next_of(&[RuleKind::Classify])
        .expect("fires")
        .expect("classify rule applies");
    let texts: Vec<String> = c.effects.iter().map(|x| e.effect_text(x)).collect();
    assert_eq!(
        texts,
        [
            "set robot.at = grip(probe_1)",
            "set gripper.holding = probe_1"
        ]
    );
    for x in &c.effects {
        e.apply(x).expect("apply");
    }
    assert_eq!(
        e.state("gripper", "holding")
            .map(|v| v.display(e.symbols()).to_string())
            .as_deref(),
        Some("probe_1")
    );
    let u = e
        .fire_next_of(&[RuleKind::Update])
        .expect("fires")
        .expect("update applies");
    assert!(matches!(&u.effects[0], Effect::Set { .. }));
    assert_eq!(
        e.effect_text(&u.effects[0]),
        "set probe_1.location = gripper"
    );
}

#[test]
fn why_not_names_the_first_failed_condition_and_closest_match() {
    let e = engine_for("put-probe.rules");
    match e.why_not("open_before_grip").expect("rule exists") {
        WhyNot::Failed {
            condition,
            condition_text,
            closest,
            ..
        } => {
            assert_eq!(condition, 2);
            assert_eq!(condition_text, "state robot.at == pre(?g)");
            assert!(
                closest.iter().any(|(v, x)| v == "?g" && x == "probe_1"),
                "{closest:?}"
            );
        }
        other => panic!("unexpected {other:?}"),
    }
    assert!(matches!(
        e.why_not("approach_probe"),
        Ok(WhyNot::OnAgenda { activations: 1 })
    ));
    assert!(e.why_not("no_such_rule").is_err());
}

#[test]
fn why_not_reports_a_blocking_fact_for_negation() {
    let src = "
        template a(x)
        template b(x)
        rule r when a(x: ?x)  not b(x: ?x) then halt
        facts a(x: 1) b(x: 1)
    ";
    let loaded = load(&[("neg.rules", src)]);
    let e = Engine::from_rule_base(&loaded.rules);
    match e.why_not("r").expect("rule") {
        WhyNot::Failed {
            condition,
            blocking,
            ..
        } => {
            assert_eq!(condition, 1);
            assert_eq!(blocking.as_deref(), Some("f-1 b(x: 1)"));
        }
        other => panic!("unexpected {other:?}"),
    }
}

#[test]
fn negation_retracting_the_blocker_activates() {
    let src = "
        template a(x)
        template b(x)
        rule r when a(x: ?x)  not b(x: ?x) then halt
        facts a(x: 1) b(x: 1) b(x: 2)
    ";
    let loaded = load(&[("neg.rules", src)]);
    let mut e = Engine::from_rule_base(&loaded.rules);
    assert_eq!(e.agenda_len(), 0);
    e.retract(2).expect("b(x: 2) exists");
    assert_eq!(e.agenda_len(), 0, "an unrelated fact does not unblock");
    e.retract(1).expect("b(x: 1) exists");
    assert_eq!(e.agenda_len(), 1);
}

#[test]
fn negated_comparisons_count_their_blockers_through_assert_and_retract() {
    // `not b(v: > ?x)` and the like are answered from an ordered index when a new `a` arrives,
    // and by the join tests when a `b` comes or goes; check both against a brute-force count
    // over a deterministic stream of assertions and retractions of `a` and `b` facts mixing
    // integers, floats, symbols and nil (only numbers compare; anything else never blocks).
    let src = "
        template a(x)
        template b(v)
        rule gt when a(x: ?x)  not b(v: > ?x) then halt
        rule ge when a(x: ?x)  not b(v: >= ?x) then halt
        rule lt when a(x: ?x)  not b(v: < ?x) then halt
        rule le when a(x: ?x)  not b(v: <= ?x) then halt
    ";
    let loaded = load(&[("cmp.rules", src)]);
    assert!(loaded.diagnostics.is_empty(), "{:?}", loaded.diagnostics);
    let mut e = Engine::from_rule_base(&loaded.rules);
    let mut xs: Vec<(u32, Option<f64>)> = Vec::new();
    let mut live: Vec<(u32, Option<f64>)> = Vec::new();
    let mut seed: u64 = 7;
    let mut next = || {
        seed = seed.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1);
        (seed >> 33) as i64
    };
    for step in 0..600 {
        let a_side = next() % 3 == 0;
        let (facts, template, slot) = if a_side {
            (&mut xs, "a", "x")
        } else {
            (&mut live, "b", "v")
        };
        if facts.is_empty() || next() % 3 != 0 {
            let k = next() % 14;
            let (v, num) = match k {
                0..=6 => (Value::Int(k - 3), Some((k - 3) as f64)),
                7..=10 => {
                    let x = (k - 9) as f64 + 0.5;
                    (Value::Float(x), Some(x))
                }
                11 => (Value::Float(1.0), Some(1.0)),
                12 => (e.sym("zed"), None),
                _ => (Value::Nil, None),
            };
            if let Some(id) = e.assert_fact(template, &[(slot, v)]).expect("template") {
                facts.push((id, num));
            }
        } else {
            let i = (next() as usize) % facts.len();
            let (id, _) = facts.remove(i);
            e.retract(id).expect("live fact");
        }
        let agenda = e.agenda();
        for (rule, blocks) in [
            ("gt", (|v: f64, x: f64| v > x) as fn(f64, f64) -> bool),
            ("ge", |v, x| v >= x),
            ("lt", |v, x| v < x),
            ("le", |v, x| v <= x),
        ] {
            let expected = xs
                .iter()
                .filter(|(_, x)| match x {
                    Some(x) => !live.iter().any(|(_, v)| v.is_some_and(|v| blocks(v, *x))),
                    None => true,
                })
                .count();
            let got = agenda.iter().filter(|(r, _)| r == rule).count();
            assert_eq!(got, expected, "step {step}, rule {rule}, live {live:?}");
        }
    }
}

/// A Manners-shaped input generated here, so the determinism check needs no outside files.
fn generated_manners(n: usize) -> String {
    let mut s = String::new();
    for i in 0..n {
        let sex = if i % 2 == 0 { "m" } else { "f" };
        for h in 0..(1 + i % 3) {
            s.push_str(&format!(
                "(guest (name g{i}) (sex {sex}) (hobby h{}))\n",
                (i + h) % 3
            ));
        }
    }
    s.push_str(&format!(
        "(last_seat (seat {n}))\n(count (c 1))\n(context (state start))\n"
    ));
    s
}

fn run_manners(facts: &str) -> Vec<String> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("benches/programs/manners.rules");
    let loaded = load(&[("manners.rules", &read(&path))]);
    let mut e = Engine::from_rule_base(&loaded.rules);
    assert_clips_facts(&mut e, facts).expect("facts load");
    let report = run(
        &mut e,
        RunOptions {
            max_firings: 1_000_000,
            record: true,
        },
    )
    .expect("run");
    report
        .firings
        .iter()
        .map(|f| format!("{} {:?}", e.rule_name(f.rule), f.facts))
        .collect()
}

#[test]
fn same_input_same_firings() {
    let facts = generated_manners(12);
    let a = run_manners(&facts);
    let b = run_manners(&facts);
    assert!(a.len() > 20);
    assert_eq!(a, b);
}

/// The standard CLIPS fact files live outside the repository; their directory is
/// `$WISMO_CLIPS_FACTS` or the shared folder of this machine.
fn clips_facts_dir() -> PathBuf {
    std::env::var_os("WISMO_CLIPS_FACTS")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("/work/shared/benchmarks/clips-facts"))
}

fn fired(program: &str, facts: &str) -> usize {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("benches/programs")
        .join(program);
    let loaded = load(&[(program, &read(&path))]);
    let mut e = Engine::from_rule_base(&loaded.rules);
    let fct = clips_facts_dir().join(facts);
    let text = std::fs::read_to_string(&fct).unwrap_or_else(|err| {
        panic!(
            "{}: {err}; set WISMO_CLIPS_FACTS to the CLIPS fact files",
            fct.display()
        )
    });
    assert_clips_facts(&mut e, &text).expect("facts load");
    run(
        &mut e,
        RunOptions {
            max_firings: 10_000_000,
            record: false,
        },
    )
    .expect("run")
    .fired
}

#[test]
fn manners_and_waltz_fire_what_clips_fires() {
    // Counts measured with CLIPS 6.4.2 (see the README next to the fact files).
    assert_eq!(fired("manners.rules", "manners16.fct"), 183);
    assert_eq!(fired("manners.rules", "manners32.fct"), 623);
    assert_eq!(fired("waltz.rules", "waltz12.fct"), 3576);
    // Every size, since the agenda ranks rules by specificity before recency: the ports
    // have no class tests, and ranking by their number of conditions keeps CLIPS's counts.
    assert_eq!(fired("manners.rules", "manners64.fct"), 2271);
    assert_eq!(fired("manners.rules", "manners128.fct"), 8639);
    assert_eq!(fired("waltz.rules", "waltz25.fct"), 7164);
    assert_eq!(fired("waltz.rules", "waltz37.fct"), 10476);
    assert_eq!(fired("waltz.rules", "waltz50.fct"), 14064);
}

/// The shipped operator declarations (`rules/operators/`): they load without diagnostics, in
/// file and declaration order, print back to the same tree, and resolve to what they say.
#[test]
fn shipped_operator_declarations_resolve() {
    let dir = repo_root().join("rules/operators");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .expect("rules/operators")
        .map(|e| e.expect("entry").path())
        .filter(|p| p.extension().is_some_and(|x| x == "rules"))
        .collect();
    files.sort();
    let texts: Vec<(String, String)> = files.iter().map(|p| (name_of(p), read(p))).collect();
    let sources: Vec<(&str, &str)> = texts
        .iter()
        .map(|(a, b)| (a.as_str(), b.as_str()))
        .collect();
    let loaded = load(&sources);
    assert!(loaded.diagnostics.is_empty(), "{:?}", loaded.diagnostics);
    let names: Vec<&str> = loaded
        .rules
        .operators()
        .iter()
        .map(|o| o.name.as_str())
        .collect();
    assert_eq!(
        names.join(" "),
        "get put place insert mate remove pick_tool return_tool screw unscrew"
    );
    let put = &loaded.rules.operators()[1];
    assert_eq!(
        (put.gripped_class(), put.target_class()),
        ("part", "container")
    );
    let goal: Vec<String> = put.goal.iter().map(|g| put.goal_text(g)).collect();
    assert_eq!(
        goal,
        [
            "?g.location == ?t",
            "gripper.holding == none",
            "robot.at == pre(?t)"
        ]
    );
    assert_eq!(
        put.checks,
        [wismo_knowledge::Check::Room {
            container: wismo_knowledge::Role::Target,
            object: wismo_knowledge::Role::Gripped
        }]
    );
    assert_eq!(put.origin, "handling:13");
    for (name, text) in &texts {
        let (ast, diags) = parse(name, text);
        assert!(diags.is_empty());
        let printed = print(&ast);
        let (again, diags) = parse(name, &printed);
        assert!(diags.is_empty(), "{printed}");
        assert_eq!(ast, again, "{name}");
        assert_eq!(printed, print(&again));
    }
    // The canonical text of a declaration reads back as the same declaration.
    let again = load(&[("again", &put.text)]);
    assert!(again.diagnostics.is_empty(), "{}", put.text);
    assert_eq!(again.rules.operators()[0].goal, put.goal);
}
