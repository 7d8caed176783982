//! The shared table: boxes put down by another thread (the server's REST handlers) while a
//! paced motion runs reach the cell at its next control step, the radar reports them, and the
//! arm avoids them; drops onto an arm, duplicates and unknown names are refused.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::sync::mpsc;
use std::time::Instant;

use common::space_lab::{exact_box, go, modelled, replanned_round, trajectory, world};
use wismo_cell::{
    ActionLevel, ActionState, CellConfig, SharedTable, SimulatedCell, TableBox, TableError,
};
use wismo_cspace::exact_check;
use wismo_robot::{Joints, Point3, Vec3, World};

fn table(w: &World) -> SharedTable {
    SharedTable::new(w.objects().iter().map(|o| o.name.clone()))
}

fn cube(name: &str, edge_m: f64, centre_m: Point3) -> TableBox {
    TableBox {
        name: name.into(),
        size_m: Vec3::repeat(edge_m),
        centre_m,
    }
}

#[test]
fn the_table_refuses_duplicates_unknown_names_and_drops_onto_the_arm() {
    let w = world();
    let t = table(&w);
    let robot = w.robot();
    let on_table = Point3::new(0.85, 0.0, 0.9);
    assert!(matches!(
        t.drop_box(robot, cube("freezer", 0.1, on_table)),
        Err(TableError::Duplicate(_))
    ));
    let v0 = t.version();
    t.drop_box(robot, cube("box_1", 0.1, on_table)).unwrap();
    assert!(t.version() > v0);
    assert!(matches!(
        t.drop_box(robot, cube("box_1", 0.1, on_table)),
        Err(TableError::Duplicate(_))
    ));
    assert!(matches!(
        t.drop_box(robot, cube("box_2", -0.1, on_table)),
        Err(TableError::Rejected { .. })
    ));
    assert!(matches!(t.remove_box("box_9"), Err(TableError::Unknown(_))));

    // With a cell attached, its arm is where boxes cannot go.
    let mut c = SimulatedCell::new(&w, CellConfig::default()).unwrap();
    c.attach_table(t.clone());
    let tool = c.robot().tool_pose(&c.joints()) * Point3::origin();
    let err = t.drop_box(robot, cube("box_3", 0.1, tool)).unwrap_err();
    assert!(err.to_string().contains("land on the arm"), "{err}");
    assert!(matches!(
        t.move_box(robot, "box_1", tool),
        Err(TableError::Rejected { .. })
    ));
    // The cell took the box that was already down; gone with the cell, the arm blocks nothing.
    assert!(c.dropped_obstacles().any(|(n, _, _)| n == "box_1"));
    drop(c);
    t.drop_box(robot, cube("box_3", 0.1, tool)).unwrap();
    assert_eq!(t.remove_box("box_3").unwrap().name, "box_3");
    assert_eq!(
        t.boxes()
            .iter()
            .map(|b| b.name.as_str())
            .collect::<Vec<_>>(),
        ["box_1"]
    );
}

#[test]
fn a_box_put_down_by_another_thread_during_a_paced_motion_is_avoided() {
    let w = world();
    // The motion across the table, without a box, to know where and when to drop one.
    let mut probe = SimulatedCell::new(&w, CellConfig::default()).unwrap();
    assert_eq!(
        probe.execute(&go(&w, "freezer", "pre")).state,
        ActionState::Completed
    );
    let start = probe.time_s();
    let nominal = probe.execute(&go(&w, "probe_1", "pre"));
    let duration = nominal.time_s - start;
    let q_mid = nominal.motion[nominal.motion.len() / 2].1;
    let hit = probe.robot().tool_pose(&q_mid) * Point3::origin();

    // The same motion at four times real time, with the table shared with a dropper thread
    // that sees the arm through the tap.
    let cfg = CellConfig {
        pace: Some(4.0),
        ..CellConfig::default()
    };
    let mut c = SimulatedCell::new(&w, cfg).unwrap();
    let t = table(&w);
    c.attach_table(t.clone());
    assert_eq!(
        c.execute(&go(&w, "freezer", "pre")).state,
        ActionState::Completed
    );
    let t0 = c.time_s();
    let (tx, rx) = mpsc::channel::<f64>();
    c.set_tap(move |s| {
        let _ = tx.send(s.time_s);
    });
    let robot = w.robot().clone();
    let size = 0.1;
    let dropper = std::thread::spawn(move || {
        // Drop at 5 % of the motion: the sample time it was seen at is when the box was there.
        for time_s in rx.iter() {
            if time_s >= t0 + 0.05 * duration {
                t.drop_box(&robot, cube("box_1", size, hit)).unwrap();
                return time_s;
            }
        }
        panic!("the motion ended before the drop");
    });
    let wall = Instant::now();
    let b = c.execute(&go(&w, "probe_1", "pre"));
    let wall_s = wall.elapsed().as_secs_f64();
    let dropped_at = dropper.join().unwrap();

    assert_eq!(b.state, ActionState::Completed, "{:?}", b.state);
    let replan = replanned_round(&b, "box_1");
    assert!(replan.time_s >= dropped_at, "replanned before the drop");
    // Paced: the motion took at least its simulated time over the factor on the wall clock.
    let simulated = b.time_s - t0;
    assert!(
        wall_s >= simulated / 4.0 * 0.95,
        "{wall_s:.3} s wall for {simulated:.3} s simulated at 4×"
    );
    // Exactly free of the box from the first sample the box could have been seen at.
    let after: Vec<(f64, Joints)> = b
        .motion
        .iter()
        .filter(|(ts, _)| *ts >= dropped_at - 1e-9)
        .copied()
        .collect();
    let mut obstacles = modelled(&c);
    obstacles.push(exact_box("box_1", Vec3::repeat(size), hit));
    assert!(exact_check(c.robot(), 0.0, &obstacles, &trajectory(&after), 0.02).is_free());
}
