//! Loading the shipped worlds, inheritance, typed positions, and the must-fail world files.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};

use wismo_robot::{KinematicState, Point3, PositionKind, Value, Vec3, World};

fn worlds_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../worlds")
}

fn load(name: &str) -> World {
    let path = World::locate(name, &worlds_root()).expect("located");
    World::load(&path).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn the_shipped_worlds_are_listed() {
    assert_eq!(
        World::list(&worlds_root()),
        [
            "assembly",
            "paper-assembly",
            "space-lab",
            "space-lab-kr6",
            "space-lab-puma"
        ]
    );
}

#[test]
fn unknown_world_names_the_known_ones() {
    let err = World::locate("moon-base", &worlds_root()).expect_err("unknown");
    let text = err.to_string();
    assert!(text.contains("no world named `moon-base`"), "{text}");
    assert!(
        text.contains("assembly, paper-assembly, space-lab, space-lab-kr6, space-lab-puma"),
        "{text}"
    );
}

#[test]
fn space_lab_classes_inherit_attributes_and_positions() {
    let w = load("space-lab");
    assert_eq!(w.ancestors("probe"), ["probe", "part", "object"]);
    assert!(w.is_a("probe_1", "part"));
    assert!(w.is_a("probe_1", "object"));
    assert!(!w.is_a("probe_1", "container"));
    assert!(w.is_a("freezer_b", "container"));
    let attrs = w.attributes_of("probe_1");
    assert_eq!(
        attrs.get("movable"),
        Some(&Value::Bool(true)),
        "inherited from part"
    );
    assert_eq!(
        attrs.get("grip_width_m"),
        Some(&Value::Number(0.04)),
        "own class"
    );
    let positions = w.positions_of("probe_2");
    assert_eq!(positions["pre"].defined_by, "part");
    assert_eq!(positions["pre"].kind, PositionKind::Object);
}

#[test]
fn part_of_placements_chain_to_the_world() {
    let w = load("space-lab");
    let probe = w.object("probe_1").expect("probe_1");
    assert_eq!(probe.part_of.as_deref(), Some("rack_1"));
    // table (0.85, 0, 0) + rack (-0.05, 0.35, 0.72) + probe (0, -0.11, 0.04).
    let p = probe.world_from_object.translation.vector;
    assert!(
        (p - wismo_robot::Vec3::new(0.80, 0.24, 0.76)).norm() < 1e-12,
        "{p}"
    );
}

#[test]
fn typed_positions_resolve_to_hand_down_tool_poses() {
    let w = load("space-lab");
    let grip = w.resolve("probe_1", "grip").expect("grip");
    assert!((grip.translation.vector - wismo_robot::Vec3::new(0.80, 0.24, 0.84)).norm() < 1e-12);
    let down = grip.rotation * wismo_robot::Vec3::z();
    assert!((down + wismo_robot::Vec3::z()).norm() < 1e-12);
    // The satellite is yawed by 30°: its port offset turns with it.
    let port = w.resolve("satellite", "pre").expect("pre");
    let expected = wismo_robot::Vec3::new(
        -0.55 + 0.18 * 30f64.to_radians().cos(),
        0.65 + 0.18 * 30f64.to_radians().sin(),
        0.80,
    );
    assert!((port.translation.vector - expected).norm() < 1e-12);
    let err = w.resolve("probe_1", "dock").expect_err("no such position");
    assert!(
        err.to_string()
            .contains("has no position `dock` (it has: grip, pre)"),
        "{err}"
    );
}

#[test]
fn tool_corrections_are_not_targets() {
    let w = load("assembly");
    let err = w
        .resolve("screwdriver", "tip")
        .expect_err("tool correction");
    assert!(err.to_string().contains("is a tool correction"), "{err}");
}

#[test]
fn every_handling_position_in_the_shipped_worlds_is_reachable() {
    for name in [
        "space-lab",
        "assembly",
        "paper-assembly",
        "space-lab-kr6",
        "space-lab-puma",
    ] {
        let w = load(name);
        let robot = w.robot();
        let reach = |what: &str, tool: &wismo_robot::Iso3| {
            let wrist = robot.wrist_for_tool(tool);
            let q = robot
                .ik_wrist(&wrist, KinematicState::default())
                .unwrap_or_else(|e| panic!("{what}: {e}"));
            let reached = robot.tool_pose(&q).translation.vector;
            assert!((reached - tool.translation.vector).norm() < 1e-9, "{what}");
            assert_eq!(robot.self_collision(&q, 0.0), None, "{what}");
        };
        for o in w.objects() {
            for (pos, spec) in w.positions_of(&o.name) {
                if spec.kind == PositionKind::ToolCorrection {
                    continue;
                }
                let tool = w.resolve(&o.name, &pos).expect("resolves");
                reach(&format!("{name}: {}.{pos}", o.name), &tool);
            }
            // A container's every place, and the pre-position above each, is reachable too.
            if let Some(c) = w.container(&o.name) {
                for slot in 0..c.places() {
                    for pos in ["place", "pre"] {
                        let tool = w.resolve_slot(&o.name, pos, slot).expect("resolves");
                        reach(
                            &format!("{name}: {}.{pos} of place {}", o.name, slot + 1),
                            &tool,
                        );
                    }
                }
            }
        }
        // Home is within limits and free of self-collision.
        assert!(robot.check_limits(&w.home_joints()).is_ok());
        assert_eq!(robot.self_collision(&w.home_joints(), 0.0), None);
        let home_wrist = robot.wrist_centre(&w.home_joints());
        // The r3 worlds share one home; the KR 6's is above its freezer, the PUMA's between
        // its table and the satellite.
        let expected = match name {
            "space-lab-kr6" => Point3::new(0.0, -0.5, 1.3),
            "space-lab-puma" => Point3::new(0.0, 0.5, 1.1),
            _ => Point3::new(0.55, 0.0, 1.45),
        };
        assert!(
            (home_wrist - expected).norm() < 1e-3,
            "{name}: {home_wrist}"
        );
        // Home holds the hand down, as the c-space's gross motions start from it.
        let z = robot.tool_pose(&w.home_joints()).rotation * wismo_robot::Vec3::z();
        assert!(
            (z + wismo_robot::Vec3::z()).norm() < 1e-3,
            "{name}: home hand down"
        );
    }
}

#[test]
fn plans_and_initial_state_are_loaded() {
    let w = load("space-lab");
    let stow = &w.plans()[0];
    assert_eq!(stow.operations[0].operator, "put");
    assert_eq!(stow.operations[0].gripped, "probe_1");
    assert_eq!(stow.operations[0].target, "freezer");
    assert_eq!(
        w.initial_state()["gripper"]["state"],
        Value::Symbol("closed".into())
    );
    let a = load("assembly");
    assert!(
        a.plans()
            .iter()
            .any(|p| p.operations.iter().any(|o| o.operator == "mate"))
    );
    assert!(
        a.plans()
            .iter()
            .any(|p| p.operations.iter().any(|o| o.operator == "screw"))
    );
    assert!(
        a.object("hole_3").expect("hole_3").geometry.is_none(),
        "holes are features"
    );
}

#[test]
fn containers_declare_their_places_by_class_and_inherit_them() {
    let w = load("space-lab");
    for name in ["freezer", "freezer_b"] {
        let c = w.container(name).expect("a container");
        assert_eq!(c.capacity, 3);
        assert_eq!(c.places(), 3);
        assert_eq!(c.capacity_from.as_deref(), Some("container"));
        assert_eq!(c.layout_from.as_deref(), Some("freezer_unit"));
        assert_eq!(c.fewer_places_reason(), None);
        let base = w
            .object(name)
            .expect("object")
            .world_from_object
            .translation
            .vector;
        for (slot, dx) in [-0.12, 0.0, 0.12].into_iter().enumerate() {
            let place = w.resolve_slot(name, "place", slot).expect("place");
            let expected = base + Vec3::new(dx, 0.0, 0.635);
            assert!(
                (place.translation.vector - expected).norm() < 1e-12,
                "{name} {slot}"
            );
            // The pre-position keeps its relation to `place`: 0.215 m straight above.
            let pre = w.resolve_slot(name, "pre", slot).expect("pre");
            let above = expected + Vec3::new(0.0, 0.0, 0.215);
            assert!(
                (pre.translation.vector - above).norm() < 1e-12,
                "{name} {slot}"
            );
            assert!((pre.rotation.angle_to(&place.rotation)).abs() < 1e-12);
        }
        let err = w.resolve_slot(name, "place", 3).expect_err("three places");
        assert!(
            err.to_string()
                .contains("has 3 places; there is no place 4"),
            "{err}"
        );
        // The initial contents are counted in where the file leaves them out (here it gives 0).
        assert_eq!(w.initial_state()[name]["contents"], Value::Number(0.0));
    }
    assert!(w.container("probe_1").is_none());
    assert!(
        w.container("satellite").is_none(),
        "a port is not a container"
    );
    assert!(
        load("assembly")
            .objects()
            .iter()
            .all(|o| load("assembly").container(&o.name).is_none())
    );
}

/// A world text like the shipped `space-lab`, changed by `edit`, loaded from beside it.
fn space_lab_with(
    edit: impl FnOnce(&mut serde_json::Value),
) -> Result<World, wismo_robot::WorldError> {
    let file = worlds_root().join("space-lab/world.json");
    let mut doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&file).expect("read")).expect("json");
    edit(&mut doc);
    World::from_str(&doc.to_string(), &file)
}

fn object_mut<'a>(doc: &'a mut serde_json::Value, name: &str) -> &'a mut serde_json::Value {
    doc["objects"]
        .as_array_mut()
        .expect("objects")
        .iter_mut()
        .find(|o| o["name"] == name)
        .expect("object")
}

#[test]
fn a_stack_grows_in_the_containers_frame_and_an_instance_overrides_its_class() {
    let w = space_lab_with(|doc| {
        let b = object_mut(doc, "freezer_b");
        b["stack_offset_m"] = serde_json::json!([0.0, 0.05, 0.12]);
        b["placement"]["yaw_deg"] = serde_json::json!(90.0);
    })
    .unwrap_or_else(|e| panic!("{e}"));
    let c = w.container("freezer_b").expect("container");
    assert_eq!(c.layout_from.as_deref(), Some("freezer_b"));
    assert!(matches!(c.layout, Some(wismo_robot::Layout::Stack { .. })));
    assert_eq!(c.places(), 3, "the capacity of its class");
    let base = w
        .object("freezer_b")
        .expect("b")
        .world_from_object
        .translation
        .vector;
    for slot in 0..3 {
        let k = slot as f64;
        // Yawed by 90°: the container's y is the world's -x.
        let expected = base + Vec3::new(-0.05 * k, 0.0, 0.635 + 0.12 * k);
        let place = w.resolve_slot("freezer_b", "place", slot).expect("place");
        assert!(
            (place.translation.vector - expected).norm() < 1e-12,
            "{slot}: {place}"
        );
        let pre = w.resolve_slot("freezer_b", "pre", slot).expect("pre");
        let above = expected + Vec3::new(0.0, 0.0, 0.215);
        assert!((pre.translation.vector - above).norm() < 1e-12, "{slot}");
    }
    // The other freezer keeps its class's slots.
    assert!(matches!(
        w.container("freezer").expect("container").layout,
        Some(wismo_robot::Layout::Slots(_))
    ));
}

#[test]
fn a_container_without_slots_has_one_place_and_says_so() {
    let w = space_lab_with(|doc| {
        let classes = doc["classes"].as_array_mut().expect("classes");
        let unit = classes
            .iter_mut()
            .find(|c| c["name"] == "freezer_unit")
            .expect("class");
        unit.as_object_mut().expect("object").remove("slots");
    })
    .unwrap_or_else(|e| panic!("{e}"));
    let c = w.container("freezer").expect("container");
    assert_eq!((c.capacity, c.places()), (3, 1));
    assert!(
        c.fewer_places_reason()
            .expect("why")
            .contains("no `slots` or `stack_offset_m`")
    );
    assert_eq!(
        w.resolve_slot("freezer", "place", 0).expect("place"),
        w.resolve("freezer", "place").expect("place")
    );
}

/// Every `tests/must-fail/*.json` fails to load with the message in its `.expected` sibling.
#[test]
fn must_fail_world_files() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/must-fail");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .expect("must-fail folder")
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|e| e == "json"))
        .collect();
    files.sort();
    assert!(files.len() >= 15, "only {} must-fail files", files.len());
    for file in files {
        let expected = std::fs::read_to_string(file.with_extension("expected")).expect("expected");
        let err = World::load(&file)
            .map(|_| ())
            .expect_err(&format!("{} must fail", file.display()));
        let text = err.to_string();
        assert!(
            text.contains(expected.trim()),
            "{}:\n  expected to contain: {}\n  got: {text}",
            file.display(),
            expected.trim()
        );
        assert!(
            text.starts_with(&file.display().to_string()),
            "names the file: {text}"
        );
    }
}

#[test]
fn kinematic_branches_are_read_from_the_world_file() {
    let file = worlds_root().join("space-lab/world.json");
    let text = std::fs::read_to_string(&file).expect("read");
    let with = |branches: &str| {
        text.replacen(
            "\"urdf\": \"../robots/manutec_r3.urdf\",",
            &format!("\"urdf\": \"../robots/manutec_r3.urdf\",\n    \"branches\": {branches},"),
            1,
        )
    };
    assert_eq!(load("space-lab").branches(), [KinematicState::default()]);
    let w =
        World::from_str(&with("[\"back-up-noflip\", \"front-up-noflip\"]"), &file).expect("loads");
    assert_eq!(w.branches().len(), 2);
    assert_eq!(w.branches()[0].name(), "back-up-noflip");
    let all = World::from_str(&with("[\"all\"]"), &file).expect("loads");
    assert_eq!(all.branches().len(), 8);
    let err = World::from_str(&with("[\"sideways\"]"), &file).expect_err("unknown branch");
    let msg = err.to_string();
    assert!(
        msg.contains("robot.branches[0]") && msg.contains("unknown kinematic branch"),
        "{msg}"
    );
}
