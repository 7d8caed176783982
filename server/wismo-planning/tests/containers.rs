//! Containers that fill up, run on the simulated cell with the shipped rules: each put goes to
//! the container's first free place, a put into a full container is refused before anything
//! moves (by the plan check, and at run time when the plan check is bypassed), and taking an
//! object out frees its place for the next.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::sync::Arc;

use common::{load_rules, root, rule_files, world};
use parry3d_f64::query;
use wismo_cell::{ActionState, SimulatedCell};
use wismo_knowledge::{RuleBase, load};
use wismo_planning::{Caps, Event, Session, Status, check_plan, parse_plan_text};
use wismo_robot::{Iso3, Operation, World};

/// Every rule file of `rules/handling/`, as the server loads them (the containers' among them).
fn rules() -> RuleBase {
    let files = rule_files();
    assert!(
        files.iter().any(|f| f.ends_with("containers.rules")),
        "{files:?}"
    );
    load_rules(&files)
}

fn space_lab() -> Arc<World> {
    world("space-lab")
}

/// `space-lab` changed by `edit` (the file's JSON), loaded from beside the shipped one.
fn space_lab_with(edit: impl FnOnce(&mut serde_json::Value)) -> Arc<World> {
    let file = root().join("worlds/space-lab/world.json");
    let mut doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&file).unwrap()).unwrap();
    edit(&mut doc);
    Arc::new(World::from_str(&doc.to_string(), &file).unwrap_or_else(|e| panic!("{e}")))
}

fn plan(text: &str) -> Vec<(usize, Operation)> {
    parse_plan_text(text).unwrap()
}

fn session(world: &Arc<World>, ops: &[(usize, Operation)]) -> Session<SimulatedCell> {
    let ops = ops.iter().map(|(_, o)| o.clone()).collect();
    common::try_session_on(world, &rules(), ops, Caps::default()).unwrap()
}

fn log(s: &Session<SimulatedCell>) -> String {
    let mut out = String::new();
    for e in s.events() {
        match e {
            Event::OperationStarted { index, op } => out.push_str(&format!(
                "== {index}: {}, {}, {}\n",
                op.operator, op.gripped, op.target
            )),
            Event::ActionSelected { action, rule } => {
                out.push_str(&format!("   {rule} -> {action:?}\n"))
            }
            Event::ActionExecuted { batch } => out.push_str(&format!("      {:?}\n", batch.state)),
            Event::StateChanged {
                subject,
                attribute,
                value,
            } => out.push_str(&format!("      set {subject}.{attribute} = {value}\n")),
            Event::Status(st) => out.push_str(&format!("   status {st:?}\n")),
            _ => {}
        }
    }
    out
}

/// Every gross motion completed with clearance, none stopped on contact.
fn assert_clean_motions(s: &Session<SimulatedCell>) {
    for e in s.events() {
        if let Event::ActionExecuted { batch } = e
            && batch.action == "gross_motion"
        {
            assert_eq!(batch.state, ActionState::Completed, "{}", log(s));
            assert!(
                batch
                    .planned
                    .as_ref()
                    .is_some_and(|p| p.min_clearance_m > 0.0)
            );
        }
    }
}

fn state(s: &Session<SimulatedCell>, key: &str) -> String {
    s.state()
        .into_iter()
        .find(|(k, _)| k == key)
        .map(|(_, v)| v)
        .unwrap_or_else(|| panic!("no {key} in {:?}", s.state()))
}

/// The actual pose of a body in the simulated cell.
fn body(s: &Session<SimulatedCell>, name: &str) -> Iso3 {
    s.cell()
        .bodies()
        .find(|(n, _, _)| *n == name)
        .unwrap_or_else(|| panic!("no body {name}"))
        .2
}

/// The exact distance between two bodies of the simulated cell (parry, their actual shapes).
fn clearance_m(s: &Session<SimulatedCell>, a: &str, b: &str) -> f64 {
    let placed = |name: &str| {
        let (_, g, pose) = s.cell().bodies().find(|(n, _, _)| *n == name).unwrap();
        let (object_from_shape, shape) = g.to_parry();
        (pose * object_from_shape, shape)
    };
    let ((pa, sa), (pb, sb)) = (placed(a), placed(b));
    query::distance(&pa, sa.as_ref(), &pb, sb.as_ref()).unwrap()
}

/// The horizontal distance between two places of a container, metres.
fn slot_gap_m(w: &World, container: &str, i: usize, j: usize) -> f64 {
    let at = |k| {
        w.resolve_slot(container, "place", k)
            .unwrap()
            .translation
            .vector
    };
    (at(i).xy() - at(j).xy()).norm()
}

/// Asserts that `object` stands upright on the freezer's top at the container's place `slot`.
fn assert_in_place(
    s: &Session<SimulatedCell>,
    w: &World,
    object: &str,
    container: &str,
    slot: usize,
) {
    let pose = body(s, object).translation.vector;
    let place = w
        .resolve_slot(container, "place", slot)
        .unwrap()
        .translation
        .vector;
    let top_m = w.object(container).unwrap().world_from_object.translation.z
        + w.object(container).unwrap().geometry.unwrap().height_m();
    let off_m = (pose.xy() - place.xy()).norm();
    assert!(
        off_m < 1e-3,
        "{object} stands {off_m} m from place {} of {container}: {pose}",
        slot + 1
    );
    assert!((pose.z - top_m).abs() < 1e-3, "{object} on the top: {pose}");
}

#[test]
fn three_probes_fill_the_freezer_each_at_its_own_place() {
    let w = space_lab();
    let fill = &w
        .plans()
        .iter()
        .find(|p| p.name == "fill-freezer")
        .unwrap()
        .operations;
    let ops: Vec<(usize, Operation)> = fill.iter().cloned().enumerate().collect();
    assert_eq!(ops.len(), 3);
    check_plan(&w, &common::operators(), &ops).unwrap();
    let mut s = session(&w, &ops);
    s.run();
    assert_eq!(*s.status(), Status::Completed, "{}", log(&s));
    assert_clean_motions(&s);
    for p in ["probe_1", "probe_2", "probe_3"] {
        assert_eq!(state(&s, &format!("{p}.location")), "freezer");
    }
    assert_eq!(
        state(&s, "freezer.contents"),
        "3",
        "counted in by the rules"
    );
    assert_eq!(state(&s, "freezer_b.contents"), "0");
    // In the simulated cell: each probe on the freezer's top at its own place, in order.
    for (slot, p) in ["probe_1", "probe_2", "probe_3"].into_iter().enumerate() {
        assert_in_place(&s, &w, p, "freezer", slot);
    }
    // The exact distance between neighbours is the slots' spacing less two radii (0.02 m).
    for (a, b, i, j) in [
        ("probe_1", "probe_2", 0, 1),
        ("probe_2", "probe_3", 1, 2),
        ("probe_1", "probe_3", 0, 2),
    ] {
        let expected = slot_gap_m(&w, "freezer", i, j) - 0.04;
        let d = clearance_m(&s, a, b);
        assert!(
            (d - expected).abs() < 2e-3,
            "{a}–{b}: {d} m, slots give {expected} m"
        );
        assert!(d > 0.05, "{a}–{b}: {d} m");
    }
}

#[test]
fn a_fourth_probe_into_the_full_freezer_is_refused_by_the_plan_check() {
    let w = space_lab();
    let text = "put, probe_1, freezer\nput, probe_2, freezer\nput, probe_3, freezer\nput, probe_4, freezer\n";
    let errors =
        check_plan(&w, &common::operators(), &plan(text)).expect_err("the fourth does not fit");
    assert_eq!(errors.len(), 1, "{errors:?}");
    assert_eq!(errors[0].line, 4);
    assert_eq!(errors[0].text, "put, probe_4, freezer");
    assert_eq!(
        errors[0].reason,
        "`freezer` is full (capacity 3; it holds probe_1, probe_2, probe_3): no place for \
         `probe_4` (lines 1, 2, 3 put them there)"
    );
    // The other freezer has room; taking a probe out first makes room in this one.
    check_plan(
        &w,
        &common::operators(),
        &plan(&text.replace("probe_4, freezer", "probe_4, freezer_b")),
    )
    .unwrap();
    let freed = "put, probe_1, freezer\nput, probe_2, freezer\nput, probe_3, freezer\n\
                 remove, probe_2, freezer_b\nput, probe_4, freezer\n";
    check_plan(&w, &common::operators(), &plan(freed)).unwrap();
    // `get` takes a probe out too (it stays in the gripper).
    let got = "put, probe_1, freezer\nput, probe_2, freezer\nput, probe_3, freezer\n\
               get, probe_1, table\nput, probe_4, freezer\n";
    check_plan(&w, &common::operators(), &plan(got)).unwrap();
    // A fifth is refused too, and both lines are reported.
    let five = format!("{text}put, probe_4, freezer_b\nremove, probe_4, freezer\n");
    let errors = check_plan(&w, &common::operators(), &plan(&five)).expect_err("two do not fit");
    assert_eq!(errors.iter().map(|e| e.line).collect::<Vec<_>>(), [4, 6]);
    assert!(
        errors[1].reason.contains("no place for `probe_4`"),
        "{errors:?}"
    );
}

/// `space-lab` with probe_1..3 standing in the freezer's three places from the start.
fn full_freezer() -> Arc<World> {
    space_lab_with(|doc| {
        for (k, dx) in [-0.12, 0.0, 0.12].into_iter().enumerate() {
            let name = format!("probe_{}", k + 1);
            let o = doc["objects"]
                .as_array_mut()
                .unwrap()
                .iter_mut()
                .find(|o| o["name"] == name.as_str())
                .unwrap();
            o["placement"] = serde_json::json!({
                "type": "part_of", "parent": "freezer", "offset_m": [dx, 0.0, 0.55]
            });
            doc["initial_state"][name.as_str()]["location"] = "freezer".into();
        }
        // Parts must come after their parent in the file: move the freezers up front.
        let objects = doc["objects"].as_array_mut().unwrap();
        objects.sort_by_key(|o| !o["name"].as_str().unwrap().starts_with("freezer"));
        doc["initial_state"]["freezer"]["contents"] = 3.into();
    })
}

#[test]
fn a_put_into_a_full_freezer_is_refused_at_run_time_before_anything_moves() {
    let w = full_freezer();
    let ops = plan("put, probe_4, freezer\n");
    let errors =
        check_plan(&w, &common::operators(), &ops).expect_err("known from the initial state");
    assert!(
        errors[0]
            .reason
            .starts_with("`freezer` is full (capacity 3; it holds probe_1, probe_2, probe_3)"),
        "{errors:?}"
    );
    // Bypassing the plan check, the session refuses the operation before its first action.
    let mut s = session(&w, &ops);
    let arm_before = s.cell().joints();
    s.run();
    match s.status() {
        Status::Failed(wismo_planning::FailedAt {
            operation, reason, ..
        }) => {
            assert_eq!(*operation, 0);
            assert_eq!(
                reason,
                "operation 1 (put, probe_4, freezer) refused before anything moved: `freezer` \
                 is full (capacity 3; it holds probe_1, probe_2, probe_3): no place for `probe_4`"
            );
        }
        other => panic!("expected a refusal, got {other:?}\n{}", log(&s)),
    }
    assert!(
        !s.events().iter().any(|e| matches!(
            e,
            Event::ActionSelected { .. } | Event::ActionExecuted { .. }
        )),
        "{}",
        log(&s)
    );
    assert_eq!(s.cell().joints(), arm_before);
    // The shipped world, its freezer empty, takes the probe.
    check_plan(&space_lab(), &common::operators(), &ops).unwrap();
}

#[test]
fn a_rule_that_counts_the_freezer_full_is_heeded_at_run_time() {
    // The count is the rules' business: a (test) rule that counts the freezer full when a
    // probe is gripped makes the put refused at run time, which no plan check could know.
    let w = space_lab();
    let extra = "rule freezer_reported_full kind update\n  \
                 when state action.type == grip\n       state freezer.contents == 0\n  \
                 then set freezer.contents = 3\n";
    let mut sources: Vec<(String, String)> = std::fs::read_dir(root().join("rules/handling"))
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|e| e == "rules"))
        .map(|p| {
            (
                p.display().to_string(),
                std::fs::read_to_string(&p).unwrap(),
            )
        })
        .collect();
    sources.sort();
    sources.push(("extra.rules".into(), extra.into()));
    let refs: Vec<(&str, &str)> = sources
        .iter()
        .map(|(a, b)| (a.as_str(), b.as_str()))
        .collect();
    let loaded = load(&refs);
    assert!(loaded.diagnostics.is_empty(), "{:?}", loaded.diagnostics);
    let ops = plan("put, probe_1, freezer\n");
    check_plan(&w, &common::operators(), &ops).unwrap();
    let put = vec![ops[0].1.clone()];
    let mut s = common::try_session_on(&w, &loaded.rules, put, Caps::default()).unwrap();
    s.run();
    match s.status() {
        Status::Failed(wismo_planning::FailedAt { reason, .. }) => assert!(
            reason.contains(
                "`freezer` is full (capacity 3; it holds nothing the model names (its contents \
                 count is 3: 3 more than named)): no place for `probe_1`"
            ),
            "{reason}"
        ),
        other => panic!("expected a refusal, got {other:?}\n{}", log(&s)),
    }
    // Refused after the grip, before the carry: the arm holds the probe still.
    let carried = s.events().iter().any(|e| {
        matches!(e, Event::ActionSelected { action: wismo_cell::Action::GrossMotion { target }, .. }
            if target.name.contains("freezer"))
    });
    assert!(!carried, "{}", log(&s));
}

#[test]
fn taking_a_probe_out_frees_its_place_and_the_next_put_reuses_it() {
    // The middle probe leaves a full freezer; the fourth probe takes its place, between the
    // two that stayed.
    let w = space_lab();
    let ops = plan(
        "put, probe_1, freezer\nput, probe_2, freezer\nput, probe_3, freezer\n\
         remove, probe_2, freezer_b\nput, probe_4, freezer\n",
    );
    check_plan(&w, &common::operators(), &ops).unwrap();
    let mut s = session(&w, &ops);
    s.run();
    assert_eq!(*s.status(), Status::Completed, "{}", log(&s));
    assert_clean_motions(&s);
    assert_eq!(state(&s, "freezer.contents"), "3");
    assert_eq!(state(&s, "freezer_b.contents"), "1");
    assert_eq!(state(&s, "probe_2.location"), "freezer_b");
    assert_eq!(state(&s, "probe_4.location"), "freezer");
    assert_in_place(&s, &w, "probe_1", "freezer", 0);
    assert_in_place(&s, &w, "probe_4", "freezer", 1);
    assert_in_place(&s, &w, "probe_3", "freezer", 2);
    assert_in_place(&s, &w, "probe_2", "freezer_b", 0);
    for (a, b) in [("probe_1", "probe_4"), ("probe_4", "probe_3")] {
        let expected = slot_gap_m(&w, "freezer", 0, 1) - 0.04;
        let d = clearance_m(&s, a, b);
        assert!(
            (d - expected).abs() < 2e-3,
            "{a}–{b}: {d} m, slots give {expected} m"
        );
    }
}

#[test]
fn probes_stack_in_a_container_with_a_stacking_offset() {
    // freezer_b declares a stack instead of its class's slots: each probe on the one before.
    let w = space_lab_with(|doc| {
        let b = doc["objects"]
            .as_array_mut()
            .unwrap()
            .iter_mut()
            .find(|o| o["name"] == "freezer_b")
            .unwrap();
        b["stack_offset_m"] = serde_json::json!([0.0, 0.0, 0.12]);
        b["attributes"] = serde_json::json!({"capacity": 2});
    });
    let ops = plan("put, probe_1, freezer_b\nput, probe_2, freezer_b\nput, probe_3, freezer_b\n");
    let errors = check_plan(&w, &common::operators(), &ops).expect_err("two fit");
    assert_eq!(errors[0].line, 3, "{errors:?}");
    let ops = &ops[..2];
    let mut s = session(&w, ops);
    s.run();
    assert_eq!(*s.status(), Status::Completed, "{}", log(&s));
    assert_clean_motions(&s);
    let (p1, p2) = (
        body(&s, "probe_1").translation.vector,
        body(&s, "probe_2").translation.vector,
    );
    assert!((p1.z - 0.55).abs() < 1e-3, "{p1}");
    assert!((p2.z - 0.67).abs() < 1e-3, "on probe_1's top: {p2}");
    assert!((p2.xy() - p1.xy()).norm() < 1e-3);
    assert_eq!(state(&s, "freezer_b.contents"), "2");
}

#[test]
fn the_other_freezer_inherits_the_three_places_and_fills_the_same_way() {
    let w = space_lab();
    let ops = plan(
        "put, probe_3, freezer_b\nput, probe_2, freezer_b\nput, probe_1, freezer_b\n\
         put, probe_4, freezer\n",
    );
    check_plan(&w, &common::operators(), &ops).unwrap();
    let mut s = session(&w, &ops);
    s.run();
    assert_eq!(*s.status(), Status::Completed, "{}", log(&s));
    assert_clean_motions(&s);
    // Filled in the order of the plan, not of the names.
    assert_in_place(&s, &w, "probe_3", "freezer_b", 0);
    assert_in_place(&s, &w, "probe_2", "freezer_b", 1);
    assert_in_place(&s, &w, "probe_1", "freezer_b", 2);
    assert_in_place(&s, &w, "probe_4", "freezer", 0);
    assert_eq!(state(&s, "freezer_b.contents"), "3");
    assert_eq!(state(&s, "freezer.contents"), "1");
}

#[test]
fn a_world_without_slots_keeps_its_one_place_and_refuses_a_second_object_with_the_reason() {
    let w = space_lab_with(|doc| {
        let classes = doc["classes"].as_array_mut().unwrap();
        let unit = classes
            .iter_mut()
            .find(|c| c["name"] == "freezer_unit")
            .unwrap();
        unit.as_object_mut().unwrap().remove("slots");
    });
    let errors = check_plan(
        &w,
        &common::operators(),
        &plan("put, probe_1, freezer\nput, probe_2, freezer\n"),
    )
    .expect_err("one place");
    assert_eq!(errors[0].line, 2);
    assert_eq!(
        errors[0].reason,
        "`freezer` is full (capacity 3, but only one place: it declares no `slots` or \
         `stack_offset_m`; it holds probe_1): no place for `probe_2` (line 1 put it there)"
    );
    // The one put runs as it always did: onto the freezer's `place`.
    let mut s = session(&w, &plan("put, probe_1, freezer\n"));
    s.run();
    assert_eq!(*s.status(), Status::Completed, "{}", log(&s));
    let place = w.resolve("freezer", "place").unwrap().translation.vector;
    assert!((body(&s, "probe_1").translation.vector.xy() - place.xy()).norm() < 1e-3);
}
