//! The cell's scenarios on the MuJoCo cell (`tests/mujoco/cell.py`), end to end over the
//! driver protocol: the same plans, rules and action level as on the in-process simulator,
//! the arm, jaws, objects and wrist sensor simulated by MuJoCo. Each scenario runs on both
//! cells; where the physics makes them differ, the difference is asserted and explained.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;
#[path = "common/mujoco.rs"]
mod mujoco;

use std::sync::Arc;

use wismo_cell::{Action, ActionLevel, ActionState, Fault};
use wismo_planning::{Event, Session, Status};
use wismo_robot::{Operation, World};

/// The elementary actions a session executed: kind, target and parameters, and how each ended.
fn actions<A: ActionLevel>(s: &Session<A>) -> Vec<String> {
    let mut out = Vec::new();
    let mut selected = None;
    for e in s.events() {
        match e {
            Event::ActionSelected { action, rule } => {
                selected = Some((rule.clone(), describe(action)))
            }
            Event::ActionExecuted { batch } => {
                if let Some((rule, action)) = selected.take() {
                    out.push(format!("{rule}: {action} -> {}", batch.state.name()));
                }
            }
            _ => {}
        }
    }
    out
}

fn describe(a: &Action) -> String {
    match a {
        Action::GrossMotion { target } => format!("gross_motion {}", target.name),
        Action::FineMotion { target, guard } => format!(
            "fine_motion {}{}",
            target.name,
            guard
                .map(|g| format!(" guard {} N", g.max_force_n))
                .unwrap_or_default()
        ),
        Action::Grip { force_n } => format!("grip {force_n} N"),
        other => other.kind().to_owned(),
    }
}

fn completed<A: ActionLevel>(s: &Session<A>, cell: &str) {
    if *s.status() != Status::Completed {
        for a in actions(s) {
            eprintln!("  {a}");
        }
        panic!("{cell}: not completed: {:?}", s.status());
    }
}

fn operation(operator: &str, gripped: &str, target: &str) -> Operation {
    Operation {
        operator: operator.into(),
        gripped: gripped.into(),
        target: target.into(),
    }
}

/// The world's plan named `name`.
fn plan(w: &World, name: &str) -> Vec<Operation> {
    w.plans()
        .iter()
        .find(|p| p.name == name)
        .unwrap_or_else(|| panic!("no plan `{name}`"))
        .operations
        .clone()
}

#[test]
fn stow_all_gives_the_same_elementary_actions_on_mujoco_as_on_the_simulator() {
    let w = common::world("space-lab");
    let ops = plan(&w, "stow-all");
    let started = std::time::Instant::now();
    let mut sim = common::session(&w, ops.clone());
    sim.run();
    completed(&sim, "simulator");
    eprintln!(
        "stow-all on the simulator: {:.1} s wall, {:.1} s simulated",
        started.elapsed().as_secs_f64(),
        sim.cell().time_s()
    );
    let started = std::time::Instant::now();
    let cell = mujoco::start(&mujoco::scene(&w));
    let mut mj = mujoco::session(&w, &cell, ops);
    mj.run();
    completed(&mj, "MuJoCo");
    eprintln!(
        "stow-all on MuJoCo: {:.1} s wall, {:.1} s simulated",
        started.elapsed().as_secs_f64(),
        mj.cell().time_s()
    );
    assert_eq!(actions(&mj), actions(&sim));
    // Every probe is where the plan put it, in MuJoCo's physics: a place the model names.
    let state = mj.state();
    for (probe, place) in [
        ("probe_1", "freezer"),
        ("probe_2", "freezer_b"),
        ("probe_3", "satellite"),
    ] {
        assert!(
            state
                .iter()
                .any(|(k, v)| k == &format!("{probe}.location") && v.starts_with(place)),
            "{probe}: {state:?}"
        );
    }
}

/// Runs the world's plan `name` on the simulator and on the MuJoCo cell: both complete, with
/// the same elementary actions.
fn same_on_both(world: &str, name: &str) {
    let w = common::world(world);
    let ops = plan(&w, name);
    let mut sim = common::session(&w, ops.clone());
    sim.run();
    completed(&sim, "simulator");
    let cell = mujoco::start(&mujoco::scene(&w));
    let mut mj = mujoco::session(&w, &cell, ops);
    mj.run();
    completed(&mj, "MuJoCo");
    assert_eq!(actions(&mj), actions(&sim), "{world} {name}");
}

#[test]
fn fill_freezer_on_mujoco() {
    same_on_both("space-lab", "fill-freezer");
}

#[test]
fn peg_in_hole_on_mujoco() {
    // The plate's holes are cut into it (square, the hole's diameter across): the pegs go in
    // under MuJoCo's contacts.
    same_on_both("assembly", "peg-in-hole");
}

#[test]
fn screwing_needs_a_powered_screwdriver_the_mujoco_cell_does_not_have() {
    // The screws are placed and the screwdriver picked up; driving it needs a motor the
    // driver protocol does not carry (a cell's own tool, `Peripherals::screw`), so the first
    // `screw` fails with that reason, on MuJoCo only.
    let w = common::world("assembly");
    let ops = plan(&w, "screwing");
    let cell = mujoco::start(&mujoco::scene(&w));
    let mut mj = mujoco::session(&w, &cell, ops);
    mj.run();
    for a in actions(&mj) {
        eprintln!("  {a}");
    }
    let failed = mj.events().iter().find_map(|e| match e {
        Event::ActionExecuted { batch } if batch.action == "screw" => Some(batch.state.clone()),
        _ => None,
    });
    assert!(
        matches!(&failed, Some(ActionState::Failed { reason }) if reason.contains("no powered screwdriver")),
        "{failed:?}: {:#?}",
        actions(&mj)
    );
}

#[test]
fn a_displaced_probe_is_found_by_the_contact_of_the_guarded_descent() {
    let w = common::world("space-lab");
    let ops = plan(&w, "stow-probe");
    let offset = [0.0, 0.045, 0.0];
    // The actual cell differs from the model: probe_1 stands 4.5 cm off.
    let mut scene = mujoco::scene(&w);
    let probe = scene
        .bodies
        .iter_mut()
        .find(|b| b.name == "probe_1")
        .unwrap();
    for (p, d) in probe.position_m.iter_mut().zip(offset) {
        *p += d;
    }
    let cell = mujoco::start(&scene);
    let mut mj = mujoco::session(&w, &cell, ops.clone());
    mj.run();
    let mut sim = common::session(&w, ops);
    sim.cell_mut()
        .inject(Fault::Displaced {
            object: "probe_1".into(),
            offset_m: wismo_robot::Vec3::from(offset),
        })
        .unwrap();
    sim.run();
    for (name, status, events) in [
        ("MuJoCo", mj.status().clone(), mj.events().to_vec()),
        ("simulator", sim.status().clone(), sim.events().to_vec()),
    ] {
        assert!(
            matches!(status, Status::NeedsInstruction(_)),
            "{name}: {status:?}"
        );
        let stop = events.iter().find_map(|e| match e {
            Event::ActionExecuted { batch } if batch.action == "fine_motion" => match batch.state {
                ActionState::StoppedOnContact { force_n, .. } => Some(force_n),
                _ => None,
            },
            _ => None,
        });
        let force_n = stop.unwrap_or_else(|| panic!("{name}: no descent stopped on contact"));
        assert!((10.0..60.0).contains(&force_n), "{name}: {force_n} N");
    }
    assert_eq!(actions(&mj), actions(&sim));
}

#[test]
fn a_missing_probe_is_asked_about() {
    let w = common::world("space-lab");
    let ops = plan(&w, "stow-probe");
    let mut scene = mujoco::scene(&w);
    scene.bodies.retain(|b| b.name != "probe_1");
    let cell = mujoco::start(&scene);
    let mut mj = mujoco::session(&w, &cell, ops);
    mj.run();
    let Status::NeedsInstruction(q) = mj.status() else {
        panic!("{:?}: {:?}", mj.status(), actions(&mj))
    };
    assert!(
        q.state
            .contains(&("probe_1.location".into(), "missing".into())),
        "{:?}",
        q.state
    );
}

/// Whether an executed `action` of the session reported a slip.
fn slipped_on<A: ActionLevel>(s: &Session<A>, action: &str) -> bool {
    s.events().iter().any(
        |e| matches!(e, Event::ActionExecuted { batch } if batch.action == action && batch.slip),
    )
}

/// space-lab with probe_3 heavier (1 kg) and gripped with 8 N: two jaws' friction,
/// 2 · 0.5 · 8 N, cannot carry its 9.81 N weight.
fn heavy_probe_world() -> (Arc<World>, tempfile::TempDir) {
    let dir = tempfile::tempdir().unwrap();
    let src = common::root().join("worlds/space-lab/world.json");
    let mut doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(src).unwrap()).unwrap();
    let urdf = common::root().join("worlds/robots/manutec_r3.urdf");
    doc["robot"]["urdf"] =
        serde_json::Value::String(urdf.canonicalize().unwrap().display().to_string());
    for o in doc["objects"].as_array_mut().unwrap() {
        if o["name"] == "probe_3" {
            o["mass_kg"] = 1.0.into();
            o["attributes"] = serde_json::json!({"grip_force_n": 8.0});
        }
    }
    std::fs::write(dir.path().join("world.json"), doc.to_string()).unwrap();
    (Arc::new(World::load(dir.path()).unwrap()), dir)
}

#[test]
fn a_grip_too_weak_for_the_load_slips_in_mujoco_and_the_regrip_rules_correct_it() {
    let (w, _dir) = heavy_probe_world();
    let ops = vec![operation("put", "probe_3", "freezer")];
    let cell = mujoco::start(&mujoco::scene(&w));
    let mut mj = mujoco::session(&w, &cell, ops.clone());
    mj.run();
    completed(&mj, "MuJoCo");
    let acts = actions(&mj);
    // No fault armed: in MuJoCo the jaws close on the probe standing on the rack (its weight
    // carried by the rack), and the lift slides them off it — the jaws close on nothing, a
    // slip on the lift. The rules open, descend and grip again with twice the force, which
    // carries the probe.
    assert!(slipped_on(&mj, "fine_motion"), "{acts:#?}");
    assert!(!slipped_on(&mj, "grip"), "{acts:#?}");
    assert!(acts.iter().any(|a| a.contains("grip 16 N")), "{acts:#?}");
    // The simulator decides a grip by a static friction test at the grip (2·μ·F against the
    // weight): there the grip itself slips, and the same rules regrip from the grip position.
    // The plan is the same; where the slip shows differs, as the physics does.
    let mut sim = common::session(&w, ops);
    sim.run();
    completed(&sim, "simulator");
    assert!(slipped_on(&sim, "grip"));
    assert!(!slipped_on(&sim, "fine_motion"));
    assert!(actions(&sim).iter().any(|a| a.contains("grip 16 N")));
}

mod taught {
    //! A put taught on the simulator (the operator answering as the hand-written rules would),
    //! then run on the MuJoCo cell with the learned rules alone: no question asked there.

    use std::sync::Arc;

    use wismo_cell::{CellConfig, SimulatedCell};
    use wismo_planning::{
        Acceptance, Caps, InstructionSession, Library, Record, RecorderKind, RuleOracle, Status,
        TeachState,
    };
    use wismo_robot::World;

    use super::{common, mujoco, operation};

    const ADA: &str = "ada";

    fn handling(files: &[&str]) -> Vec<(String, String)> {
        files
            .iter()
            .map(|f| {
                let p = common::root().join("rules/handling").join(f);
                (
                    format!("rules/handling/{f}"),
                    std::fs::read_to_string(p).unwrap(),
                )
            })
            .collect()
    }

    /// Teaches `put, probe_1, freezer` on the simulator; the library learned.
    fn teach_put(w: &Arc<World>) -> Library {
        let cell = SimulatedCell::new(w, CellConfig::default()).unwrap();
        let mut s = InstructionSession::new(
            w.clone(),
            handling(&["classify.rules"]),
            Library::new(),
            &common::operators(),
            cell,
            vec![operation("put", "probe_1", "freezer")],
            Caps::default(),
            RecorderKind::Relevant,
            "teach-on-sim",
        )
        .unwrap();
        s.take_control(ADA).unwrap();
        let texts = handling(&["classify.rules", "pick.rules", "place.rules", "tools.rules"]);
        let oracle = RuleOracle::new(w.clone(), &texts).unwrap();
        loop {
            match s.state().clone() {
                TeachState::Cycle(Status::Running | Status::Paused) => {
                    s.run(ADA).unwrap();
                }
                TeachState::Cycle(Status::NeedsInstruction(q)) => {
                    let chosen = oracle.answer(&q.op, &s.session().state_facts()).unwrap();
                    s.choose(ADA, chosen).unwrap();
                    s.confirm(ADA, vec![]).unwrap();
                }
                TeachState::Reviewing(_) => {
                    s.accept(
                        ADA,
                        Acceptance {
                            merge: true,
                            at: "2026-01-01T00:00:00Z".into(),
                            ..Acceptance::default()
                        },
                    )
                    .unwrap();
                }
                TeachState::Cycle(Status::Completed) => break,
                other => panic!("teaching on the simulator: {other:?}"),
            }
        }
        s.library().clone()
    }

    #[test]
    fn a_put_taught_on_the_simulator_runs_on_mujoco_without_a_question() {
        let w = common::world("space-lab");
        let library = teach_put(&w);
        assert!(library.len() >= 8, "{}", library.to_text());
        let cell = mujoco::start(&mujoco::scene(&w));
        let mut s = InstructionSession::new(
            w.clone(),
            handling(&["classify.rules"]),
            library,
            &common::operators(),
            mujoco::action_level(&w, &cell),
            vec![operation("put", "probe_2", "freezer_b")],
            Caps::default(),
            RecorderKind::Relevant,
            "run-on-mujoco",
        )
        .unwrap();
        s.take_control(ADA).unwrap();
        assert_eq!(s.run(ADA).unwrap(), &TeachState::Cycle(Status::Completed));
        let questions = s
            .records()
            .iter()
            .filter(|r| matches!(r, Record::Taught { .. }))
            .count();
        assert_eq!(questions, 0);
    }
}

mod moving_box {
    //! The moving box of the simulator's suite (`wismo-cell/tests/moving_obstacles.rs`) on
    //! both cells, in a session of `stow-all`: while the arm crosses the table from the
    //! freezer's pre-position to probe_2's (the suite crosses it from there to probe_1's), a
    //! box appears, at 5 % of the motion, where the tool would be at 35 % of it, and drifts
    //! along the path. On the simulator the box is scheduled changes and its radar
    //! scans it; on MuJoCo it is a mocap body the cell reports in `wismo_detected_boxes`,
    //! tracked by the client as the radar. Both replan around it without stopping, reach the
    //! goal and never touch the box.

    use parry3d_f64::shape::SharedShape;
    use wismo_cell::protocol::SceneObstacle;
    use wismo_cell::{Action, ActionLevel, ObstacleChange, SensorBatch};
    use wismo_cspace::{ExactObstacle, JointTrajectory, exact_check};
    use wismo_planning::{Event, Session};
    use wismo_robot::{Iso3, Joints, Point3, Robot, Vec3};

    use super::{actions, common, completed, mujoco, plan};

    const PLAN: &str = "stow-all";
    /// The gross motion the box falls on: from the freezer's pre-position to probe_2's.
    const ACROSS_TO: &str = "pre(probe_2)";
    /// The box goes where the tool would be at this fraction of the motion. Placed further
    /// on, the box drifts (with the arm's travel, in +y) onto the goal's c-space cell, or its
    /// swept report onto the arm's own cell as the arm nears it, and the arm stops safely
    /// instead: a box over the goal is the suite's other scenario.
    const AT_FRACTION: f64 = 0.35;
    const SIZE_M: [f64; 3] = [0.1, 0.1, 0.1];
    const VELOCITY_M_S: [f64; 3] = [0.0, 0.05, 0.0];
    const MOVES_FOR_S: f64 = 0.6;
    /// The MuJoCo cell with the box runs at twice the wall clock. A robot's controller runs in
    /// real time and the splice leads it by the planner's reaction time at the controller's
    /// rate; unpaced, the cell runs 16–22× the wall clock on a quiet machine, so the planner
    /// would react twenty times slower, relative to the arm and the box, than on a real arm
    /// (the splice then starts up to 0.3 s of motion later and may no longer turn away).
    const PACE: f64 = 2.0;

    /// Where the box appears and when.
    struct Drop {
        appear_s: f64,
        centre_m: Point3,
    }

    /// The session's first executed gross motion to `target`.
    fn gross_to<A: ActionLevel>(s: &Session<A>, target: &str) -> SensorBatch {
        let mut selected = false;
        for e in s.events() {
            match e {
                Event::ActionSelected { action, .. } => {
                    selected =
                        matches!(action, Action::GrossMotion { target: t } if t.name == target);
                }
                Event::ActionExecuted { batch } if selected => return (**batch).clone(),
                _ => {}
            }
        }
        panic!("no gross motion to {target}")
    }

    /// When the motion starts and ends.
    fn span(b: &SensorBatch) -> (f64, f64) {
        (b.motion[0].0, b.motion.last().unwrap().0)
    }

    /// The box at 5 % of `motion` (the motion as it runs without the box), at `centre_m`.
    fn drop_on(motion: &SensorBatch, centre_m: Point3) -> Drop {
        let (t_start, t_end) = span(motion);
        Drop {
            appear_s: t_start + 0.05 * (t_end - t_start),
            centre_m,
        }
    }

    fn centre_at(d: &Drop, t: f64) -> Point3 {
        d.centre_m + Vec3::from(VELOCITY_M_S) * (t - d.appear_s).clamp(0.0, MOVES_FOR_S)
    }

    fn trajectory(samples: &[(f64, Joints)]) -> JointTrajectory {
        JointTrajectory::from_samples(samples)
    }

    /// The motion from the box's appearance on is free of the box where it was, piece by
    /// piece (each 50 ms of motion against the box at the start and at the end of the piece),
    /// by the exact check, which proves the motion between samples free.
    fn never_touches(robot: &Robot, b: &SensorBatch, d: &Drop) -> bool {
        let after: Vec<(f64, Joints)> = b
            .motion
            .iter()
            .filter(|(t, _)| *t >= d.appear_s - 0.011)
            .copied()
            .collect();
        after.chunks(5).all(|piece| {
            let (t0, t1) = (piece[0].0, piece[piece.len() - 1].0);
            let boxes: Vec<ExactObstacle> = [t0, t1]
                .iter()
                .map(|t| {
                    let c = centre_at(d, *t);
                    ExactObstacle {
                        name: "box_1".into(),
                        world_from_shape: Iso3::translation(c.x, c.y, c.z),
                        shape: SharedShape::cuboid(
                            SIZE_M[0] / 2.0,
                            SIZE_M[1] / 2.0,
                            SIZE_M[2] / 2.0,
                        ),
                    }
                })
                .collect();
            exact_check(robot, 0.0, &boxes, &trajectory(piece), 0.02).is_free()
        })
    }

    /// The replan the motion across the table reports: around the box, without stopping,
    /// soon after the box appeared; the goal reached and the box never touched.
    fn replanned_around_the_box(name: &str, robot: &Robot, b: &SensorBatch, d: &Drop) {
        assert_eq!(b.state.name(), "completed", "{name}: {:?}", b.state);
        let replan = b
            .replans
            .first()
            .unwrap_or_else(|| panic!("{name}: the motion was not replanned"));
        assert!(replan.stopped.is_none(), "{name}: {replan:?}");
        assert!(
            replan.blocked_by.contains("radar:box_1"),
            "{name}: {}",
            replan.blocked_by
        );
        assert!(
            replan.time_s >= d.appear_s && replan.time_s <= d.appear_s + 0.1,
            "{name}: replanned at {:.3} s, the box appeared at {:.3} s",
            replan.time_s,
            d.appear_s
        );
        assert!(never_touches(robot, b, d), "{name}: the arm met the box");
    }

    #[test]
    fn a_box_drifting_onto_the_path_is_avoided_on_both_cells_with_the_same_actions() {
        let w = common::world("space-lab");
        let ops = plan(&w, PLAN);
        // The plan without the box, on both cells: where the motion across the table runs.
        let mut nominal = common::session(&w, ops.clone());
        nominal.run();
        completed(&nominal, "simulator without the box");
        let robot = nominal.cell().robot().clone();
        let across = gross_to(&nominal, ACROSS_TO);
        let k = (across.motion.len() as f64 * AT_FRACTION) as usize;
        let centre_m = robot.tool_pose(&across.motion[k].1) * Point3::origin();
        let sim_drop = drop_on(&across, centre_m);
        let plain = mujoco::start(&mujoco::scene(&w));
        let mut mj_nominal = mujoco::session(&w, &plain, ops.clone());
        mj_nominal.run();
        completed(&mj_nominal, "MuJoCo without the box");
        let mj_across = gross_to(&mj_nominal, ACROSS_TO);
        // The link ends before the process (the cell then reports its real-time factor).
        drop(mj_nominal);
        drop(plain);
        // MuJoCo's clock runs behind the simulator's by the time its physics takes to settle
        // the earlier fine motions and grips (the same actions, each a little longer): at the
        // simulator's time the box would appear before MuJoCo's arm leaves the freezer, and
        // the motion would be planned around it from the start, with no replan. So on each
        // cell the box appears at 5 % of that cell's own motion, at the same place.
        let (sim_start, _) = span(&across);
        let (mj_start, _) = span(&mj_across);
        assert!(
            mj_start > sim_drop.appear_s && mj_start - sim_start < 0.5,
            "the motion across starts at {sim_start:.3} s on the simulator, \
             {mj_start:.3} s on MuJoCo"
        );
        let mj_drop = drop_on(&mj_across, centre_m);
        // The simulator: the box dropped, then pushed every 10 ms as it drifts.
        let d = &sim_drop;
        let mut sim = common::session(&w, ops.clone());
        let size = Vec3::from(SIZE_M);
        sim.cell_mut().schedule(
            d.appear_s,
            ObstacleChange::Drop {
                name: "box_1".into(),
                size_m: size,
                centre_m: d.centre_m,
            },
        );
        let steps = (MOVES_FOR_S / 0.01).round() as u32;
        for k in 1..=steps {
            let t = d.appear_s + 0.01 * f64::from(k);
            sim.cell_mut().schedule(
                t,
                ObstacleChange::Move {
                    name: "box_1".into(),
                    centre_m: centre_at(d, t),
                },
            );
        }
        sim.run();
        completed(&sim, "simulator");
        replanned_around_the_box("simulator", &robot, &gross_to(&sim, ACROSS_TO), d);
        // MuJoCo: the same box as a mocap body, scanned by the cell at the radar's period.
        let d = &mj_drop;
        let mut scene = mujoco::scene(&w);
        scene.obstacles.push(SceneObstacle {
            name: "box_1".into(),
            size_m: SIZE_M,
            appear_s: d.appear_s,
            centre_m: d.centre_m.into(),
            velocity_m_s: VELOCITY_M_S,
            moves_for_s: MOVES_FOR_S,
        });
        scene.perception_period_s = w.radar().map(|r| r.scan_period_s);
        let cell = mujoco::start_paced(&scene, Some(PACE));
        let started = std::time::Instant::now();
        let mut mj = mujoco::session(&w, &cell, ops);
        mj.run();
        completed(&mj, "MuJoCo");
        eprintln!(
            "the moving box on MuJoCo ({PLAN}): {:.1} s wall, {:.1} s simulated",
            started.elapsed().as_secs_f64(),
            mj.cell().time_s()
        );
        replanned_around_the_box("MuJoCo", &robot, &gross_to(&mj, ACROSS_TO), d);
        // The cell's latest scan is the box where MuJoCo has it: at rest where its drift
        // ended (a mocap body, which the arm cannot push).
        let scan = mj
            .cell()
            .controller()
            .latest_detection()
            .expect("scans came");
        let (id, seen) = scan.boxes.first().expect("the box is seen");
        assert_eq!(id, "box_1");
        let end = centre_at(d, f64::INFINITY);
        assert!(
            (seen.centre() - end).norm() < 1e-6,
            "{:?} vs {end}",
            seen.centre()
        );
        assert!((seen.half_extents_m() - size / 2.0).norm() < 1e-9);
        // The same elementary actions: the replan is inside the gross motion, which ends
        // where it would have.
        assert_eq!(actions(&mj), actions(&sim));
    }
}
