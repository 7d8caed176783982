//! Breakpoints and the agenda view of a session on the shipped rules: a rule breakpoint
//! pauses before the rule fires, and the waiting activations then fire in the order the
//! agenda view listed them; an action breakpoint pauses before the action, a deviation
//! breakpoint after the classification that found it; resuming goes on to the same end as a
//! session without breakpoints.

#![allow(clippy::unwrap_used, clippy::expect_used)] // Tests: a failure should stop loudly.

mod common;

use std::collections::BTreeSet;

use common::{session, world};
use wismo_cell::{Fault, SimulatedCell};
use wismo_planning::{Breakpoint, DeviationKind, Event, Phase, Session, Status};
use wismo_robot::Operation;

fn put(g: &str, t: &str) -> Operation {
    Operation {
        operator: "put".into(),
        gripped: g.into(),
        target: t.into(),
    }
}

/// The rules fired, in order, from event `from` on.
fn fired_since(s: &Session<SimulatedCell>, from: usize) -> Vec<String> {
    s.events()[from..]
        .iter()
        .filter_map(|e| match e {
            Event::RuleFired(x) => Some(x.rule.clone()),
            _ => None,
        })
        .collect()
}

/// The elementary actions executed, as their debug text.
fn actions(s: &Session<SimulatedCell>) -> Vec<String> {
    s.report()
        .iter()
        .map(|r| format!("{:?}", r.action))
        .collect()
}

fn breakpoints(list: &[Breakpoint]) -> BTreeSet<Breakpoint> {
    list.iter().cloned().collect()
}

#[test]
fn a_rule_breakpoint_pauses_before_the_firing_and_the_agenda_tells_the_order() {
    let w = world("space-lab");
    let mut plain = session(&w, vec![put("probe_1", "freezer")]);
    plain.run();
    assert_eq!(plain.status(), &Status::Completed);

    let mut s = session(&w, vec![put("probe_1", "freezer")]);
    // A parameter rule and a classification rule: the pause comes part-way through a step.
    let rules = ["pick_descend_target", "motion_done"];
    let set = breakpoints(&rules.map(|r| Breakpoint::Rule(r.into())));
    s.set_breakpoints(set.clone());
    let mut hits = std::collections::BTreeMap::<String, usize>::new();
    loop {
        s.run();
        let Some(hit) = s.breakpoint_hit().cloned() else {
            break;
        };
        let Breakpoint::Rule(rule) = &hit.breakpoint else {
            panic!("{hit:?}");
        };
        *hits.entry(rule.clone()).or_default() += 1;
        assert_eq!(s.status(), &Status::Paused);
        assert!(s.is_suspended());
        assert!(matches!(hit.phase, Phase::Parameters | Phase::Classify));
        assert!(matches!(
            s.events().last(),
            Some(Event::Status(Status::Paused))
        ));
        let view = s.agenda_view();
        assert_eq!(view.phase, hit.phase);
        // The rule at the breakpoint is the first activation listed.
        assert_eq!(&view.entries[0].activation.name, rule, "{view:?}");
        let listed: Vec<String> = view
            .entries
            .iter()
            .filter(|e| !e.held_back)
            .map(|e| e.activation.name.clone())
            .collect();
        // Continue to the end of this step without stopping again.
        let from = s.events().len();
        s.set_breakpoints(BTreeSet::new());
        s.step();
        let fired = fired_since(&s, from);
        assert_eq!(&fired[0], rule);
        // Every listed activation that fired, fired in the listed relative order.
        let mut at = 0;
        for f in &fired {
            match listed[at..].iter().position(|n| n == f) {
                Some(p) => at += p + 1,
                None => assert!(
                    !listed[..at].contains(f),
                    "`{f}` fired out of the listed order {listed:?}; fired {fired:?}"
                ),
            }
        }
        s.set_breakpoints(set.clone());
    }
    for r in rules {
        assert!(
            hits.get(r).is_some_and(|n| *n > 0),
            "{r} never stopped the session: {hits:?}"
        );
    }
    s.run();
    assert_eq!(s.status(), &Status::Completed);
    assert_eq!(actions(&s), actions(&plain), "breakpoints change no action");
}

#[test]
fn an_action_breakpoint_pauses_before_every_such_action_and_can_be_cleared() {
    let w = world("space-lab");
    let mut s = session(&w, vec![put("probe_1", "freezer")]);
    s.set_breakpoints(breakpoints(&[Breakpoint::Action("grip".into())]));
    s.run();
    let hit = s.breakpoint_hit().cloned().expect("paused before the grip");
    assert_eq!(hit.phase, Phase::Act);
    let executed = s.report().len();
    let Some(Event::ActionSelected { .. }) = s
        .events()
        .iter()
        .rev()
        .find(|e| matches!(e, Event::ActionSelected { .. }))
    else {
        panic!("an action was selected before");
    };
    // The grip has not been executed: the last report entry is the descent.
    assert!(
        !format!("{:?}", s.report().last().unwrap().action).starts_with("Grip"),
        "{:?}",
        s.report().last()
    );
    s.clear_hit(true);
    assert!(s.breakpoints().is_empty());
    s.run();
    assert_eq!(s.status(), &Status::Completed);
    assert!(s.report().len() > executed);
    assert!(
        format!("{:?}", s.report()[executed].action).starts_with("Grip"),
        "{:?}",
        s.report()[executed]
    );
}

#[test]
fn a_deviation_breakpoint_pauses_after_the_classification_that_found_it() {
    let w = world("space-lab");
    let mut s = session(&w, vec![put("probe_1", "freezer")]);
    s.cell_mut()
        .inject(Fault::MissingObject {
            object: "probe_1".into(),
        })
        .unwrap();
    s.set_breakpoints(breakpoints(&[Breakpoint::Deviation(
        DeviationKind::Missing,
    )]));
    s.run();
    let hit = s
        .breakpoint_hit()
        .cloned()
        .expect("paused at the deviation");
    assert_eq!(
        hit.breakpoint,
        Breakpoint::Deviation(DeviationKind::Missing)
    );
    assert!(!s.is_suspended(), "the step finished before the pause");
    assert!(hit.text.contains("probe_1"), "{}", hit.text);
    let actions_at_hit = s.report().len();
    // Kept on resume: the same deviation does not stop it again; the session goes on to ask.
    s.run();
    assert!(s.breakpoint_hit().is_none());
    assert!(
        matches!(s.status(), Status::NeedsInstruction(_)),
        "{:?}",
        s.status()
    );
    assert!(s.report().len() >= actions_at_hit);
}
