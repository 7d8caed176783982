//! Conflict resolution by tier: every activation of a rule of a higher tier fires before any
//! activation of a lower tier, whatever the salience; within a tier, salience and then the
//! depth strategy as before. With one tier nothing changes.
#![allow(clippy::expect_used, clippy::unwrap_used)]

use wismo_knowledge::{Engine, Frames, RuleKind, Tier, load, load_tiered};

const WRITTEN: &str = "
rule written_high kind action salience 50
  when state robot.at == home
  then action gross_motion

rule written_low kind action
  when state robot.at == home
  then action open_gripper
";

const LEARNED: &str = "
rule learned_low kind action salience -5
  when state robot.at == home
  then action fine_motion

rule learned_high kind action salience 5
  when state robot.at == home
  then action grip
";

fn firing_order(sources: &[(&str, &str, Tier)]) -> (Vec<String>, Vec<(String, i64)>) {
    let loaded = load_tiered(sources);
    assert!(loaded.diagnostics.is_empty(), "{:?}", loaded.diagnostics);
    let mut e = Engine::new(&loaded.rules, &Frames::new());
    let home = e.sym("home");
    e.set_state("robot", "at", home);
    let agenda = e.agenda();
    let mut order = Vec::new();
    while let Some(f) = e.fire_next_of(&[RuleKind::Action]).unwrap() {
        order.push(e.rule_name(f.rule).to_owned());
    }
    (order, agenda)
}

#[test]
fn learned_rules_fire_before_hand_written_ones_whatever_their_salience() {
    let (order, agenda) = firing_order(&[
        ("written.rules", WRITTEN, Tier::WRITTEN),
        ("learned.rules", LEARNED, Tier::LEARNED),
    ]);
    assert_eq!(
        order,
        ["learned_high", "learned_low", "written_high", "written_low"]
    );
    // The agenda lists the same order, with each rule's own salience.
    assert_eq!(
        agenda,
        vec![
            ("learned_high".to_owned(), 5),
            ("learned_low".to_owned(), -5),
            ("written_high".to_owned(), 50),
            ("written_low".to_owned(), 0),
        ]
    );
    let loaded = load_tiered(&[
        ("written.rules", WRITTEN, Tier::WRITTEN),
        ("learned.rules", LEARNED, Tier::LEARNED),
    ]);
    assert_eq!(loaded.rules.tier_of("learned_low"), Some(Tier::LEARNED));
    assert_eq!(loaded.rules.tier_of("written_low"), Some(Tier::WRITTEN));
    assert_eq!(loaded.rules.tier_of("nosuch"), None);
}

#[test]
fn one_tier_is_plain_salience_order_as_before() {
    let (tiered, _) = firing_order(&[
        ("written.rules", WRITTEN, Tier::WRITTEN),
        ("learned.rules", LEARNED, Tier::WRITTEN),
    ]);
    assert_eq!(
        tiered,
        ["written_high", "learned_high", "written_low", "learned_low"]
    );
    // `load` is the same as one tier.
    let loaded = load(&[("written.rules", WRITTEN), ("learned.rules", LEARNED)]);
    let mut e = Engine::new(&loaded.rules, &Frames::new());
    let home = e.sym("home");
    e.set_state("robot", "at", home);
    let mut order = Vec::new();
    while let Some(f) = e.fire_next_of(&[RuleKind::Action]).unwrap() {
        order.push(e.rule_name(f.rule).to_owned());
    }
    assert_eq!(order, tiered);
}
