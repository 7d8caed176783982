//! The recorder's checks of new rules against the rule base: the `Subsumes` and `Mergeable`
//! findings (a new rule more general than a learned one that does the same; two learned
//! rules equal but for one class), each against the near misses that must not give them.

#![allow(clippy::unwrap_used, clippy::expect_used)] // Tests: a failure should stop loudly.

use wismo_knowledge::{Item, RuleDecl, parse};
use wismo_planning::{Existing, FindingKind, check_rules};

/// object > part > {probe, peg}, object > container > {freezer_unit, rack_unit}.
fn parent(class: &str) -> Option<&'static str> {
    match class {
        "part" | "container" => Some("object"),
        "probe" | "peg" => Some("part"),
        "freezer_unit" | "rack_unit" => Some("container"),
        _ => None,
    }
}

fn is_subclass(c: &str, a: &str) -> bool {
    let mut cur = Some(c);
    while let Some(x) = cur {
        if x == a {
            return true;
        }
        cur = parent(x);
    }
    false
}

/// The most specific common superclass, but never the root (as the workbench merges).
fn common(a: &str, b: &str) -> Option<String> {
    let mut cur = Some(a);
    while let Some(x) = cur {
        if is_subclass(b, x) {
            return (x != "object").then(|| x.to_owned());
        }
        cur = parent(x);
    }
    None
}

/// A learned-style action rule of `put` for a gripped class and a target class, with the
/// extra conditions given.
fn rule(name: &str, gripped: &str, target: &str, extra: &str, action: &str) -> RuleDecl {
    rule_of("put", name, gripped, target, extra, action)
}

/// [`rule`] for another operator.
fn rule_of(
    operator: &str,
    name: &str,
    gripped: &str,
    target: &str,
    extra: &str,
    action: &str,
) -> RuleDecl {
    let text = format!(
        "rule {name} kind action\n  when operation {operator} ?g ?t\n       ?g isa {gripped}\n       \
         ?t isa {target}\n       state gripper.state == closed\n{extra}  then action {action}\n"
    );
    let (ast, diags) = parse("test.rules", &text);
    assert!(diags.is_empty(), "{diags:?}\n{text}");
    match ast.items.into_iter().next() {
        Some(Item::Rule(r)) => r,
        other => panic!("{other:?}"),
    }
}

/// A finding as the tests compare it: its kind, the other rule, the merged role and class.
type Found = (FindingKind, String, Option<(String, String)>);

/// The findings of `new` against `existing` (rule, learned).
fn check(new: &RuleDecl, existing: &[(&RuleDecl, bool)]) -> Vec<Found> {
    let existing: Vec<Existing<'_>> = existing
        .iter()
        .map(|(decl, learned)| Existing {
            decl,
            learned: *learned,
        })
        .collect();
    check_rules(&[new], &existing, &is_subclass, &common)
        .into_iter()
        .map(|f| {
            assert_eq!(f.new_rule, new.name.text);
            (f.kind, f.existing_rule, f.merged_class)
        })
        .collect()
}

/// The learned rule the new ones are checked against: open the gripper over a freezer with
/// a probe in it.
fn probe_open() -> RuleDecl {
    rule(
        "put_probe_open",
        "probe",
        "freezer_unit",
        "",
        "open_gripper",
    )
}

const NEAR_FIX: &str = "       state robot.at == pre(?g)\n";

#[test]
fn a_more_general_new_rule_subsumes_the_learned_one_it_replaces() {
    let probe = probe_open();
    // A higher class for the gripped object, same effect: it covers every probe situation.
    let part = rule("put_part_open", "part", "freezer_unit", "", "open_gripper");
    assert_eq!(
        check(&part, &[(&probe, true)]),
        [(FindingKind::Subsumes, "put_probe_open".to_owned(), None)]
    );
    // Fewer conditions are more general too.
    let with_position = rule(
        "put_probe_open_at",
        "probe",
        "freezer_unit",
        NEAR_FIX,
        "open_gripper",
    );
    assert_eq!(
        check(&probe, &[(&with_position, true)]),
        [(FindingKind::Subsumes, "put_probe_open_at".to_owned(), None)]
    );
    // The other way round the new rule is the one not needed.
    assert_eq!(
        check(&probe, &[(&part, true)]),
        [(FindingKind::Subsumed, "put_part_open".to_owned(), None)]
    );
    // More general but choosing another action: a conflict, not a replacement.
    let part_other = rule("put_part_locate", "part", "freezer_unit", "", "locate");
    assert_eq!(
        check(&part_other, &[(&probe, true)]),
        [(FindingKind::Conflict, "put_probe_open".to_owned(), None)]
    );
    // Another operator is another situation.
    let get = rule_of(
        "get",
        "get_part_open",
        "part",
        "freezer_unit",
        "",
        "open_gripper",
    );
    assert!(check(&get, &[(&probe, true)]).is_empty());
}

#[test]
fn two_learned_rules_equal_but_for_one_class_are_mergeable_at_the_common_class() {
    let probe = probe_open();
    let peg = rule("put_peg_open", "peg", "freezer_unit", "", "open_gripper");
    assert_eq!(
        check(&peg, &[(&probe, true)]),
        [(
            FindingKind::Mergeable,
            "put_probe_open".to_owned(),
            Some(("g".to_owned(), "part".to_owned()))
        )]
    );
    // Not with a hand-written rule: those are not the recorder's to change.
    assert!(check(&peg, &[(&probe, false)]).is_empty());
    // Not when the classes meet only at the root.
    let freezer_as_part = rule(
        "put_freezer_open",
        "freezer_unit",
        "freezer_unit",
        "",
        "open_gripper",
    );
    assert!(check(&peg, &[(&freezer_as_part, true)]).is_empty());
    // Not when two classes differ, nor when the conditions do, nor the effects.
    let peg_to_part = rule("put_peg_to_part", "peg", "part", "", "open_gripper");
    assert!(check(&peg_to_part, &[(&probe, true)]).is_empty());
    let peg_at = rule(
        "put_peg_open_at",
        "peg",
        "freezer_unit",
        NEAR_FIX,
        "open_gripper",
    );
    assert!(check(&peg_at, &[(&probe, true)]).is_empty());
    let peg_other = rule("put_peg_locate", "peg", "freezer_unit", "", "locate");
    assert!(check(&peg_other, &[(&probe, true)]).is_empty());
    // The target's class merges the same way, as `t`.
    let into_freezer = rule(
        "put_probe_into_freezer",
        "probe",
        "freezer_unit",
        "",
        "open_gripper",
    );
    let into_rack = rule(
        "put_probe_into_rack",
        "probe",
        "rack_unit",
        "",
        "open_gripper",
    );
    assert_eq!(
        check(&into_rack, &[(&into_freezer, true)]),
        [(
            FindingKind::Mergeable,
            "put_probe_into_freezer".to_owned(),
            Some(("t".to_owned(), "container".to_owned()))
        )]
    );
}
