//! A gross motion that only a non-default kinematic branch can make, on the simulated cell:
//! the MANUTEC r3 in space-lab serving its front and back branches is sent to a place straight
//! behind itself, which J1's ±170° keep from the front branch. The cell plans the change of
//! branch, executes the whole motion at its control rate, reports both branches, and every
//! executed configuration passes the exact check against the world's geometry.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};

use wismo_cell::{Action, ActionLevel, ActionState, CellConfig, SimulatedCell, Target};
use wismo_cspace::{
    CCell, CSpaceConfig, Forbidden, GridView, JointTrajectory, Scene, StaticReason,
};
use wismo_robot::math::hand_down;
use wismo_robot::{Iso3, KinematicState, Point3, Shoulder, World, kinematic_state};

/// space-lab with `robot.branches` = front and back (a copy in a fresh folder: its table cache
/// stays out of the repository's world).
fn two_branch_world() -> (World, PathBuf) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../worlds");
    let text = std::fs::read_to_string(root.join("space-lab/world.json")).unwrap();
    let mut json: serde_json::Value = serde_json::from_str(&text).unwrap();
    let urdf = root.join("robots/manutec_r3.urdf").canonicalize().unwrap();
    json["robot"]["urdf"] = urdf.display().to_string().into();
    json["robot"]["branches"] = serde_json::json!(["front-up-noflip", "back-up-noflip"]);
    let dir = std::env::temp_dir().join(format!("wismo-cell-branches-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("world.json"), json.to_string()).unwrap();
    (World::load(&dir).unwrap(), dir)
}

#[test]
fn a_place_behind_the_r3_is_reached_by_changing_branch_and_executed_exactly_free() {
    let (w, dir) = two_branch_world();
    let (scene, _) = Scene::from_world(&w, &CSpaceConfig::default(), false).unwrap();
    let front = KinematicState::default();
    let back = KinematicState {
        shoulder: Shoulder::Back,
        ..front
    };
    assert_eq!(scene.branches(), [front, back]);
    // A wrist position straight behind the robot (azimuth π): free on the back branch,
    // forbidden by a joint limit on the front one.
    let spec = *scene.spec();
    let goal = (0..spec.n_z)
        .rev()
        .flat_map(|z| {
            (0..spec.n_r).map(move |r| CCell {
                r,
                phi: spec.n_phi / 2,
                z,
            })
        })
        .find(|&c| {
            scene.map_of(back).unwrap().is_free(c)
                && matches!(
                    scene.map_of(front).unwrap().explain(c),
                    Some(Forbidden::Static(StaticReason::JointLimit))
                )
        })
        .map(|c| {
            let p = spec.centre(c).to_xyz();
            Point3::new(p[0], p[1], p[2])
        })
        .expect("a place behind the r3 only the back branch reaches");
    let robot = w.robot();
    let rot = hand_down(goal.y.atan2(goal.x));
    let to = Iso3::from_parts(
        (goal.coords - rot * robot.wrist_in_tool().coords).into(),
        rot,
    );

    let mut cell = SimulatedCell::new(&w, CellConfig::default()).unwrap();
    let q_home = cell.joints();
    assert_eq!(kinematic_state(robot, &q_home), front);
    let b = cell.execute(&Action::GrossMotion {
        target: Target {
            name: "behind".into(),
            world_from_tool: to,
        },
    });
    assert_eq!(b.state, ActionState::Completed, "{:?}", b.state);
    let planned = b.planned.as_ref().expect("a planned path");
    assert_eq!(
        planned.branches,
        [front, back],
        "the change of branch is reported"
    );
    assert!(planned.min_clearance_m > 0.0);
    // Executed: continuous samples from home to the goal, ending on the back branch.
    let (first, last) = (b.motion.first().unwrap().1, b.motion.last().unwrap().1);
    assert!((0..6).all(|j| (first[j] - q_home[j]).abs() < 1e-9));
    for s in b.motion.windows(2) {
        for j in 0..6 {
            assert!((s[1].1[j] - s[0].1[j]).abs() < 0.1, "J{} jumps", j + 1);
        }
    }
    assert!((robot.wrist_centre(&last) - goal).norm() < 1e-6);
    assert_eq!(kinematic_state(robot, &last), back);
    assert!(robot.check_limits(&last).is_ok());
    // Every executed sample against the exact geometry (obstacles), independent of the plan.
    let executed = JointTrajectory {
        t_s: b.motion.iter().map(|(t, _)| *t).collect(),
        q_rad: b.motion.iter().map(|(_, q)| *q).collect(),
        wrist_m: Vec::new(),
    };
    let report = scene.exact_check(&executed);
    assert!(report.is_free(), "{:?}", report.hits);
    for (_, q) in &b.motion {
        assert_eq!(robot.self_collision(q, 0.0), None);
    }
    let _ = std::fs::remove_dir_all(&dir);
}
