//! The agenda view ([`Engine::activations`]) lists the waiting activations in the order the
//! engine then fires them, with the keys of that order: checked against the firings
//! themselves, on rules of several tiers, saliences and classes (the planning crate checks a
//! session's view on the shipped rules).
#![allow(clippy::expect_used, clippy::unwrap_used)]

mod common;

use wismo_knowledge::{Engine, Frames, RuleKind, Tier, load_tiered};

/// Two probes and a freezer in the shared class hierarchy.
fn frames() -> Frames {
    common::frames_with(&[
        ("probe_1", "probe"),
        ("probe_2", "probe"),
        ("freezer", "container"),
    ])
}

const RULES: &str = "\
rule any_put kind action\n  when operation put ?g ?t\n  then action grip\n\
rule probe_put kind action\n  when operation put ?g ?t, ?g isa probe\n  then action open_gripper\n\
rule urgent kind action salience 10\n  when operation put ?g ?t, ?g isa object\n  then action release\n\
rule each_probe kind classify\n  when state ?p.location == rack, ?p isa probe\n  then set ?p.seen = yes\n\
rule closed kind update\n  when state gripper.state == closed\n  then set gripper.known = yes\n";

const LEARNED: &str = "\
rule taught_part kind action\n  when operation put ?g ?t, ?g isa part\n  then action gross_motion\n";

/// An engine over the rules above (learned ones in their tier) for `put probe_1 freezer`.
fn engine() -> Engine {
    let loaded = load_tiered(&[
        ("written.rules", RULES, Tier::WRITTEN),
        ("learned.rules", LEARNED, Tier::LEARNED),
    ]);
    assert!(loaded.diagnostics.is_empty(), "{:?}", loaded.diagnostics);
    let mut e = Engine::new(&loaded.rules, &frames());
    let (closed, rack) = (e.sym("closed"), e.sym("rack"));
    e.set_operation("put", "probe_1", "freezer");
    e.set_state("gripper", "state", closed);
    e.set_state("probe_1", "location", rack.clone());
    e.set_state("probe_2", "location", rack);
    e
}

/// Fires every activation (performing no effect, so the agenda changes only by firing) and
/// returns `(rule, facts)` in firing order.
fn fire_all(e: &mut Engine) -> Vec<(usize, Vec<Option<wismo_knowledge::FactId>>)> {
    let mut out = Vec::new();
    while let Some(f) = e.fire_next().unwrap() {
        out.push((f.rule, f.facts));
    }
    out
}

#[test]
fn the_view_is_the_firing_order() {
    let mut e = engine();
    let view = e.activations();
    assert_eq!(view.len(), e.agenda_len());
    let listed: Vec<_> = view.iter().map(|a| (a.rule, a.facts.clone())).collect();
    assert_eq!(listed, fire_all(&mut e));
    assert!(e.activations().is_empty());
}

#[test]
fn the_keys_explain_the_order() {
    let e = engine();
    let view = e.activations();
    let names: Vec<&str> = view.iter().map(|a| a.name.as_str()).collect();
    // The learned tier first, then salience 10, then by specificity (a probe rule before
    // the operation-only one); the classify and update rules, salience 0, by specificity.
    assert_eq!(names[0], "taught_part", "{names:?}");
    assert_eq!(names[1], "urgent", "{names:?}");
    let probe = names.iter().position(|n| *n == "probe_put").unwrap();
    let any = names.iter().position(|n| *n == "any_put").unwrap();
    assert!(probe < any, "{names:?}");
    assert_eq!(view[0].tier, Tier::LEARNED);
    assert_eq!(view[1].salience, 10);
    assert!(view[probe].specificity > view[any].specificity);
    // Two activations of `each_probe` (one per probe), equally specific: ranked by age.
    let seen: Vec<usize> = view
        .iter()
        .filter(|a| a.name == "each_probe")
        .map(|a| a.recency)
        .collect();
    assert_eq!(seen, vec![0, 1], "{view:?}");
}

#[test]
fn the_next_rule_of_a_phase_is_the_one_that_fires() {
    let mut e = engine();
    for kinds in [
        &[RuleKind::Action][..],
        &[RuleKind::Classify, RuleKind::Update],
    ] {
        let held = |r: usize| r == 0;
        loop {
            let next = e.next_rule_of_except(kinds, &held);
            let fired = e.fire_next_of_except(kinds, &held).unwrap().map(|f| f.rule);
            assert_eq!(next, fired);
            if fired.is_none() {
                break;
            }
        }
    }
}
