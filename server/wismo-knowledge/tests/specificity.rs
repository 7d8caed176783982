//! The conflict strategy's specificity: within one tier and salience, the rule whose class
//! tests stand lower in the class hierarchy fires first, then the one with more conditions,
//! then the newest activation (CLIPS's depth). Salience and tier still come first. Every case
//! is run with the rules declared in both orders, so that recency cannot explain the result.
#![allow(clippy::expect_used, clippy::unwrap_used)]

mod common;

use wismo_knowledge::{Engine, Frames, RuleKind, Specificity, Tier, load_tiered};

/// probe_1 and a freezer in the shared class hierarchy.
fn frames() -> Frames {
    common::frames_with(&[("probe_1", "probe"), ("freezer", "container")])
}

/// The action rules fired, in order, for `put probe_1 freezer` with the gripper closed, the
/// files loaded in the order given (each with its tier).
fn fired(files: &[(&str, Tier)]) -> Vec<String> {
    let sources: Vec<(String, &str, Tier)> = files
        .iter()
        .enumerate()
        .map(|(i, (text, tier))| (format!("f{i}.rules"), *text, *tier))
        .collect();
    let sources: Vec<(&str, &str, Tier)> = sources
        .iter()
        .map(|(n, t, tier)| (n.as_str(), *t, *tier))
        .collect();
    let loaded = load_tiered(&sources);
    assert!(loaded.diagnostics.is_empty(), "{:?}", loaded.diagnostics);
    let mut e = Engine::new(&loaded.rules, &frames());
    let closed = e.sym("closed");
    e.set_operation("put", "probe_1", "freezer");
    e.set_state("gripper", "state", closed);
    let mut order = Vec::new();
    while let Some(f) = e.fire_next_of(&[RuleKind::Action]).unwrap() {
        order.push(e.rule_name(f.rule).to_owned());
    }
    order
}

/// Runs `check` with the rules in the order given and reversed.
fn both_orders(rules: &[(&str, Tier)], expect: &[&str]) {
    assert_eq!(fired(rules), expect, "as declared");
    let reversed: Vec<(&str, Tier)> = rules.iter().rev().copied().collect();
    assert_eq!(fired(&reversed), expect, "declared the other way round");
}

const W: Tier = Tier::WRITTEN;
const L: Tier = Tier::LEARNED;

const PROBE: &str = "rule for_probe kind action\n  when operation put ?g ?t, ?g isa probe\n  then action open_gripper\n";
const PART: &str = "rule for_part kind action\n  when operation put ?g ?t, ?g isa part\n  then action gross_motion\n";
const OBJECT: &str = "rule for_object kind action\n  when operation put ?g ?t, ?g isa object\n  then action fine_motion\n";
const ANY: &str = "rule for_any kind action\n  when operation put ?g ?t\n  then action grip\n";
/// A part rule with two more conditions than `for_probe`, but a higher class.
const PART_MORE: &str = "rule for_part_more kind action\n  when operation put ?g ?t, ?g isa part, state gripper.state == closed, test 1 < 2\n  then action release\n";
/// Two class tests, as deep together as `for_probe`'s one, and more conditions.
const PART_LONG: &str = "rule for_part_long kind action\n  when operation put ?g ?t, ?g isa part, state gripper.state == closed, ?t isa object\n  then action locate\n";
/// The same class as `for_probe`, one condition more.
const PROBE_LONG: &str = "rule for_probe_long kind action\n  when operation put ?g ?t, ?g isa probe, state gripper.state == closed\n  then action screw\n";

#[test]
fn a_lower_class_fires_first() {
    both_orders(
        &[(PART, W), (PROBE, W), (ANY, W), (OBJECT, W)],
        &["for_probe", "for_part", "for_object", "for_any"],
    );
}

#[test]
fn the_class_counts_before_the_number_of_conditions() {
    // for_probe: 3 deep, 2 conditions; for_part_more: 2 deep, 4 conditions.
    both_orders(
        &[(PART_MORE, W), (PROBE, W)],
        &["for_probe", "for_part_more"],
    );
}

#[test]
fn more_conditions_fire_first_among_rules_as_deep() {
    // for_part_long: part (2) + object (1) = 3 deep, 4 conditions; for_probe_long: 3 deep,
    // 3 conditions; for_probe: 3 deep, 2 conditions.
    both_orders(
        &[(PART_LONG, W), (PROBE, W), (PROBE_LONG, W), (PART, W)],
        &["for_part_long", "for_probe_long", "for_probe", "for_part"],
    );
}

#[test]
fn equally_specific_rules_keep_the_depth_strategy() {
    // Two rules of the same class and as many conditions: the newest activation first, as
    // CLIPS fires them; the order follows the network's (and so the declaration) order.
    let twin = PROBE.replace("for_probe", "for_probe_twin");
    let a = fired(&[(PROBE, W), (&twin, W)]);
    let b = fired(&[(&twin, W), (PROBE, W)]);
    assert_eq!(a.len(), 2);
    assert_eq!(
        a,
        b.iter().rev().cloned().collect::<Vec<_>>(),
        "{a:?} {b:?}"
    );
}

#[test]
fn salience_and_tier_come_before_specificity() {
    let part_high = PART.replace("kind action", "kind action salience 1");
    both_orders(&[(PROBE, W), (&part_high, W)], &["for_part", "for_probe"]);
    // A learned rule for a part beats a hand-written one for a probe.
    both_orders(&[(PROBE, W), (PART, L)], &["for_part", "for_probe"]);
    // Among learned rules, the probe's first.
    both_orders(
        &[(PROBE, L), (PART, L), (ANY, W)],
        &["for_probe", "for_part", "for_any"],
    );
}

#[test]
fn the_engine_says_how_specific_each_rule_is() {
    let loaded = load_tiered(&[("a.rules", PART_LONG, W), ("b.rules", ANY, W)]);
    let e = Engine::new(&loaded.rules, &frames());
    assert_eq!(
        e.rule_specificity(0),
        Some(Specificity {
            class_depth: 3,
            conditions: 4
        })
    );
    assert_eq!(
        e.rule_specificity(1),
        Some(Specificity {
            class_depth: 0,
            conditions: 1
        })
    );
    // A class the frames do not know counts as a root class.
    let unknown = load_tiered(&[("c.rules", &PROBE.replace("isa probe", "isa gizmo"), W)]);
    let e = Engine::new(&unknown.rules, &frames());
    assert_eq!(e.rule_specificity(0).unwrap().class_depth, 1);
}
