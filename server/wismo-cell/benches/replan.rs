//! Sensor report → new path spliced, at the instant the simulated cell really splices: a 10 cm
//! box dropped on the path of freezer.pre → probe_1.pre at 5 % of the motion (the scenario of
//! `a_box_dropped_on_the_path_is_avoided_without_stopping`). The cell is run once to find the
//! radar's report and the arm's joints and velocity when the report came; the benchmark then
//! maps the reported box into the c-space, plans and times the splice from that state (with the
//! exact check the cell adds when the splice leaves or enters a cell margin), and takes the box
//! out again. `cargo bench -p wismo-cell --bench replan`.
#![allow(clippy::expect_used, clippy::unwrap_used, missing_docs)]

use std::path::Path;

use criterion::{Criterion, criterion_group, criterion_main};
use wismo_cell::{
    Action, ActionLevel, ActionState, CellConfig, ObstacleChange, RadarEvent, SimulatedCell, target,
};
use wismo_cspace::{
    ArmState, BoxObstacle, CSpaceConfig, Planner, PlannerKind, Scene, SpliceGoal, SpliceOptions,
    splice,
};
use wismo_robot::math::wrap_angle;
use wismo_robot::{Iso3, Point3, Vec3, World};

fn go(w: &World, object: &str, position: &str) -> Action {
    Action::GrossMotion {
        target: target(w, object, position, Vec3::zeros()).unwrap(),
    }
}

fn replan(c: &mut Criterion) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../worlds/space-lab");
    let world = World::load(&root).unwrap();
    // The nominal motion, then the same motion with the box dropped at 5 %.
    let mut cell = SimulatedCell::new(&world, CellConfig::default()).unwrap();
    assert_eq!(
        cell.execute(&go(&world, "freezer", "pre")).state,
        ActionState::Completed
    );
    let mut nominal_cell = SimulatedCell::new(&world, CellConfig::default()).unwrap();
    nominal_cell.execute(&go(&world, "freezer", "pre"));
    let t_start = nominal_cell.time_s();
    let nominal = nominal_cell.execute(&go(&world, "probe_1", "pre")).motion;
    let duration = nominal.last().unwrap().0 - t_start;
    let q_hit = nominal[(nominal.len() as f64 * 0.5) as usize].1;
    let hit = cell.robot().tool_pose(&q_hit) * Point3::origin();
    let t0 = cell.time_s();
    cell.schedule(
        t0 + 0.05 * duration,
        ObstacleChange::Drop {
            name: "box_1".into(),
            size_m: Vec3::new(0.1, 0.1, 0.1),
            centre_m: hit,
        },
    );
    let b = cell.execute(&go(&world, "probe_1", "pre"));
    let replan = b.replans.first().expect("the cell replans");
    assert!(replan.stopped.is_none(), "{replan:?}");
    let reported = b
        .radar
        .iter()
        .flat_map(|r| &r.events)
        .find_map(|e| match e {
            RadarEvent::Appeared { track, reported } if track == "box_1" => Some(*reported),
            _ => None,
        })
        .unwrap();
    // The arm's state at the report: the sample at the replan and the step before it.
    let k = b
        .motion
        .iter()
        .position(|(t, _)| (*t - replan.time_s).abs() < 1e-9)
        .unwrap();
    let ((tp, qp), (tk, q)) = (b.motion[k - 1], b.motion[k]);
    let state = ArmState {
        q_rad: q,
        qdot_rad_s: std::array::from_fn(|j| (q[j] - qp[j]) / (tk - tp)),
    };

    let (mut scene, _) = Scene::from_world(&world, &CSpaceConfig::default(), false).unwrap();
    let to = world.resolve("probe_1", "pre").unwrap();
    let goal_wrist = scene.robot().wrist_for_tool(&to);
    // The hand's yaw offset from φ, modulo a half turn (as the cell plans it).
    let mut yaw = wrap_angle(to.rotation.euler_angles().2 - goal_wrist.y.atan2(goal_wrist.x));
    if yaw > std::f64::consts::FRAC_PI_2 {
        yaw -= std::f64::consts::PI;
    } else if yaw <= -std::f64::consts::FRAC_PI_2 {
        yaw += std::f64::consts::PI;
    }
    let goal = SpliceGoal {
        wrist: goal_wrist,
        yaw_offset_rad: yaw,
    };
    let centre = reported.centre();
    let obstacle = BoxObstacle {
        world_from_box: Iso3::translation(centre.x, centre.y, centre.z),
        half_extents_m: reported.half_extents_m(),
    };
    let opts = SpliceOptions {
        exact_ends: true,
        ..SpliceOptions::default()
    };
    let mut planner = Planner::new();
    let robot = scene.robot().clone();
    let once = |scene: &mut Scene, planner: &mut Planner| {
        scene.add_box("radar:box_1", obstacle);
        let s = splice(
            &robot,
            scene.map(),
            planner,
            PlannerKind::Minpot,
            &state,
            &goal,
            &opts,
        )
        .ok()
        .filter(|s| !s.exact_check_needed || scene.exact_check(&s.trajectory).is_free());
        scene.remove_obstacle("radar:box_1");
        s
    };
    let first = once(&mut scene, &mut planner).expect("the benchmarked splice succeeds");
    eprintln!(
        "splice at {:.3} s into the motion: {} waypoints, lead-in {:.3} m, {:.3} s to the goal, \
         exact check needed: {}",
        replan.time_s - t0,
        first.waypoints.len(),
        first.lead_in_m,
        first.trajectory.duration_s(),
        first.exact_check_needed
    );
    c.bench_function(
        "radar report -> box mapped -> splice planned and timed",
        |bch| bch.iter(|| once(&mut scene, &mut planner).is_some()),
    );
}

criterion_group!(benches, replan);
criterion_main!(benches);
