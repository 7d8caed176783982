//! Moving obstacles (issue #7): boxes dropped on the table mid-motion are seen by the radar,
//! mapped into the c-space and avoided without stopping the arm; a box that blocks every route
//! stops the arm safely before contact; random drops never end in a collision.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::space_lab::{exact_box, go, modelled, replanned_round, trajectory, world};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use wismo_cell::{
    ActionLevel, ActionState, CellConfig, ObstacleChange, RadarBox, RadarEvent, SensorBatch,
    SimulatedCell, target,
};
use wismo_cspace::{ExactObstacle, exact_check};
use wismo_robot::{Joints, Point3, Vec3, World};

/// A cell with the arm at the freezer's pre-position, ready for the motion across the table to
/// probe_1's pre-position.
fn cell_at_freezer(w: &World) -> SimulatedCell {
    let mut c = SimulatedCell::new(w, CellConfig::default()).unwrap();
    assert_eq!(
        c.execute(&go(w, "freezer", "pre")).state,
        ActionState::Completed
    );
    c
}

/// The motion across the table without any drop: (time since start, joints).
fn nominal(w: &World) -> Vec<(f64, Joints)> {
    let mut c = cell_at_freezer(w);
    let t0 = c.time_s();
    let b = c.execute(&go(w, "probe_1", "pre"));
    assert_eq!(b.state, ActionState::Completed);
    b.motion.iter().map(|(t, q)| (t - t0, *q)).collect()
}

/// The executed motion from `from_s` on is free of the box (and of the modelled objects) by the
/// exact check, which also proves the motion between the 100 Hz samples free.
fn free_after(c: &SimulatedCell, b: &SensorBatch, from_s: f64, obstacle: &ExactObstacle) -> bool {
    let after: Vec<(f64, Joints)> = b
        .motion
        .iter()
        .filter(|(t, _)| *t >= from_s - 0.011)
        .copied()
        .collect();
    let mut obstacles = modelled(c);
    obstacles.push(obstacle.clone());
    exact_check(c.robot(), 0.0, &obstacles, &trajectory(&after), 0.02).is_free()
}

fn limits(c: &SimulatedCell) -> ([f64; 6], [f64; 6]) {
    let j = c.robot().joints();
    (
        std::array::from_fn(|i| j[i].max_velocity_rad_s),
        std::array::from_fn(|i| j[i].max_acceleration_rad_s2),
    )
}

fn speed(a: &(f64, Joints), b: &(f64, Joints)) -> f64 {
    (0..6)
        .map(|j| (b.1[j] - a.1[j]).powi(2))
        .sum::<f64>()
        .sqrt()
        / (b.0 - a.0)
}

#[test]
fn the_radar_surveys_the_table() {
    let w = world();
    let r = w.radar().expect("space-lab has a radar");
    assert_eq!(r.surveys, "table");
    assert!((r.region_min_m - Point3::new(0.55, -0.6, 0.72)).norm() < 1e-9);
    assert!((r.region_max_m - Point3::new(1.15, 0.6, 1.52)).norm() < 1e-9);
}

#[test]
fn a_box_dropped_on_the_path_is_avoided_without_stopping() {
    let w = world();
    let nom = nominal(&w);
    let duration = nom.last().unwrap().0;
    let mut c = cell_at_freezer(&w);
    let t0 = c.time_s();
    // Where the tool will be at 60 % of the motion: the box goes there at 25 %.
    let q_hit = nom[(nom.len() as f64 * 0.5) as usize].1;
    let hit = c.robot().tool_pose(&q_hit) * Point3::origin();
    let size = Vec3::new(0.1, 0.1, 0.1);
    assert!(
        hit.z > 0.72 && hit.x > 0.55,
        "the path crosses the table: {hit}"
    );
    let t_drop = t0 + 0.05 * duration;
    c.schedule(
        t_drop,
        ObstacleChange::Drop {
            name: "box_1".into(),
            size_m: size,
            centre_m: hit,
        },
    );
    let b = c.execute(&go(&w, "probe_1", "pre"));
    assert_eq!(b.state, ActionState::Completed, "{:?}", b.state);
    assert!(!b.radar.is_empty(), "the radar reported the box");
    let replan = replanned_round(&b, "box_1");
    assert!(replan.time_s >= t_drop && replan.time_s <= t_drop + 0.05);
    // The arm never stops between the replan and the goal.
    let from = b
        .motion
        .iter()
        .position(|(t, _)| *t >= replan.time_s)
        .unwrap();
    let min_speed = b.motion[from.saturating_sub(1)..]
        .windows(2)
        .take(b.motion.len() - from - 1)
        .map(|w| speed(&w[0], &w[1]))
        .fold(f64::INFINITY, f64::min);
    assert!(min_speed > 1e-3, "joint speed fell to {min_speed} rad/s");
    // Within the joint limits from the splice on (the junction included).
    let (vmax, amax) = limits(&c);
    let (vr, ar) = trajectory(&b.motion[from.saturating_sub(2)..]).limit_ratios(&vmax, &amax);
    assert!(
        vr <= 1.0 && ar <= 1.0,
        "speed ×{vr:.3}, acceleration ×{ar:.3}"
    );
    // Exactly free of the box from the moment it was there.
    assert!(free_after(&c, &b, t_drop, &exact_box("box_1", size, hit)));
    // The goal was reached.
    let goal = target(&w, "probe_1", "pre", Vec3::zeros()).unwrap();
    let end = b.world_from_tool.translation.vector - goal.world_from_tool.translation.vector;
    assert!(end.norm() < 1e-3, "ended {:.4} m from the goal", end.norm());
}

#[test]
fn a_box_over_the_goal_stops_the_arm_before_contact() {
    let w = world();
    let nom = nominal(&w);
    let duration = nom.last().unwrap().0;
    let mut c = cell_at_freezer(&w);
    let t0 = c.time_s();
    // A box over the whole goal: every route ends in it.
    let goal = target(&w, "probe_1", "pre", Vec3::zeros()).unwrap();
    let g = goal.world_from_tool * Point3::origin();
    let size = Vec3::new(0.3, 0.3, 0.5);
    let centre = Point3::new(g.x, g.y, g.z + 0.1);
    let t_drop = t0 + 0.2 * duration;
    c.schedule(
        t_drop,
        ObstacleChange::Drop {
            name: "box_1".into(),
            size_m: size,
            centre_m: centre,
        },
    );
    let b = c.execute(&go(&w, "probe_1", "pre"));
    let ActionState::Blocked { reason } = &b.state else {
        panic!("expected a safe stop, got {:?}", b.state);
    };
    assert!(reason.contains("stopped safely"), "{reason}");
    assert!(b.replans.iter().any(|r| r.stopped.is_some()));
    // Within the joint limits from the stop's start on (the junction included).
    let (vmax, amax) = limits(&c);
    let stop_s = b
        .replans
        .iter()
        .find(|r| r.stopped.is_some())
        .unwrap()
        .time_s;
    let from = b.motion.iter().position(|(t, _)| *t >= stop_s).unwrap();
    let (vr, ar) = trajectory(&b.motion[from.saturating_sub(2)..]).limit_ratios(&vmax, &amax);
    assert!(
        vr <= 1.0 && ar <= 1.0,
        "speed ×{vr:.3}, acceleration ×{ar:.3}"
    );
    let n = b.motion.len();
    assert!(
        speed(&b.motion[n - 2], &b.motion[n - 1]) < 0.2,
        "at rest at the end"
    );
    assert!(free_after(
        &c,
        &b,
        t_drop,
        &exact_box("box_1", size, centre)
    ));
    assert!(b.touching.is_none());
}

/// A box pushed across the far side of the table while the arm moves: every scan that sees it
/// leave its last report sends a new one, so at every 10 ms step the latest report still
/// contains the box, the c-space follows the track, and the arm never touches the box.
#[test]
fn a_moving_box_keeps_being_tracked() {
    let w = world();
    let mut c = cell_at_freezer(&w);
    let t0 = c.time_s();
    let size = Vec3::new(0.1, 0.1, 0.1);
    let speed_m_s = 0.3;
    let centre_at = |t: f64| Point3::new(1.05, -0.4 + speed_m_s * (t - t0).max(0.0), 0.8);
    c.schedule(
        t0,
        ObstacleChange::Drop {
            name: "box_1".into(),
            size_m: size,
            centre_m: centre_at(t0),
        },
    );
    // Pushed every 10 ms for 2 s (the motion takes about 1.8 s).
    let steps: Vec<f64> = (1..=200).map(|k| t0 + 0.01 * f64::from(k)).collect();
    for &t in &steps {
        c.schedule(
            t,
            ObstacleChange::Move {
                name: "box_1".into(),
                centre_m: centre_at(t),
            },
        );
    }
    let b = c.execute(&go(&w, "probe_1", "pre"));
    assert!(
        !matches!(b.state, ActionState::StoppedOnContact { .. }),
        "{:?}",
        b.state
    );
    assert!(b.touching.is_none());
    // The reports for the box: one appearance, then moves.
    let mut reports: Vec<(f64, RadarBox)> = Vec::new();
    for r in &b.radar {
        for e in &r.events {
            match e {
                RadarEvent::Appeared { track, reported }
                | RadarEvent::Moved { track, reported }
                    if track == "box_1" =>
                {
                    reports.push((r.time_s, *reported));
                }
                RadarEvent::Vanished { track } => panic!("{track} vanished at {}", r.time_s),
                _ => {}
            }
        }
    }
    let moved = b
        .radar
        .iter()
        .flat_map(|r| &r.events)
        .filter(|e| matches!(e, RadarEvent::Moved { track, .. } if track == "box_1"))
        .count();
    assert!(
        matches!(b.radar.first().and_then(|r| r.events.first()), Some(RadarEvent::Appeared { track, .. }) if track == "box_1"),
        "{:?}",
        b.radar.first()
    );
    // 0.3 m/s for ~1.8 s is ~0.5 m: far beyond one report's hysteresis.
    assert!(moved >= 5, "only {moved} moves reported");
    // At every executed step, the box as it was then (the last move applied at or before the
    // step) lies inside the latest report.
    let half = size * 0.5;
    for (t, _) in &b.motion {
        let Some((_, rep)) = reports.iter().rev().find(|(rt, _)| *rt <= t + 1e-9) else {
            continue;
        };
        let applied = steps
            .iter()
            .rev()
            .find(|s| **s <= t + 1e-9)
            .copied()
            .unwrap_or(t0);
        let p = centre_at(applied);
        let inside = (0..3).all(|k| {
            rep.min_m[k] <= p[k] - half[k] + 1e-9 && p[k] + half[k] <= rep.max_m[k] + 1e-9
        });
        assert!(inside, "at {t:.3} s the box at {p} left its report {rep:?}");
    }
    // The c-space follows the track: its radar layer is the latest report.
    let (_, last) = reports.last().unwrap();
    let layer = c
        .scene()
        .exact_obstacles()
        .iter()
        .find(|o| o.name == "radar:box_1")
        .expect("the box is mapped");
    let centre = layer.world_from_shape.translation.vector;
    assert!((Point3::from(centre) - last.centre()).norm() < 1e-9);
    let (_, tracked) = c.radar().unwrap().tracks().next().unwrap();
    assert_eq!(tracked, last);
}

/// 250 seeded runs: a box dropped at a random time, half of them on the arm's coming path and
/// half anywhere over the table; from the first replan on the arm keeps its joint limits. Drops that land where the arm will be before the radar's next
/// scan plus a stop could react are physically unavoidable; they are counted, not judged. (Which
/// drops are admissible depends only on the seed and the nominal motion: 200 runs give 106, so
/// 250 runs are drawn to reach the 120 admissible drops asserted.)
#[test]
fn random_drops_never_collide() {
    let w = world();
    let nom = nominal(&w);
    let duration = nom.last().unwrap().0;
    let probe = SimulatedCell::new(&w, CellConfig::default()).unwrap();
    let robot = probe.robot().clone();
    let period = w.radar().unwrap().scan_period_s;
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let (mut admissible, mut replanned, mut stopped, mut collisions) = (0, 0, 0, Vec::new());
    let (vmax, amax) = limits(&probe);
    let (mut over_limits, mut worst_ratio) = (Vec::new(), 0.0f64);
    for run in 0..250 {
        let frac: f64 = rng.random_range(0.05..0.8);
        let size = Vec3::new(
            rng.random_range(0.08..0.25),
            rng.random_range(0.08..0.25),
            rng.random_range(0.08..0.25),
        );
        let centre = if run % 2 == 0 {
            let k =
                ((frac + rng.random_range(0.05..0.4_f64)).min(0.98) * nom.len() as f64) as usize;
            let p = robot.tool_pose(&nom[k].1) * Point3::origin();
            p + Vec3::new(
                rng.random_range(-0.08..0.08),
                rng.random_range(-0.08..0.08),
                rng.random_range(-0.08..0.08),
            )
        } else {
            Point3::new(
                rng.random_range(0.6..1.1),
                rng.random_range(-0.55..0.55),
                rng.random_range(0.8..1.4),
            )
        };
        let obstacle = exact_box("box", size, centre);
        // Unavoidable: the nominal arm meets the box within two scans and a 0.3 s stop.
        let t_rel = frac * duration;
        let window: Vec<(f64, Joints)> = nom
            .iter()
            .filter(|(t, _)| *t >= t_rel - 0.011 && *t <= t_rel + 2.0 * period + 0.3)
            .copied()
            .collect();
        if !exact_check(
            &robot,
            0.0,
            std::slice::from_ref(&obstacle),
            &trajectory(&window),
            0.02,
        )
        .is_free()
        {
            continue;
        }
        admissible += 1;
        let mut c = cell_at_freezer(&w);
        let t_drop = c.time_s() + t_rel;
        c.schedule(
            t_drop,
            ObstacleChange::Drop {
                name: "box".into(),
                size_m: size,
                centre_m: centre,
            },
        );
        let b = c.execute(&go(&w, "probe_1", "pre"));
        replanned += usize::from(b.replans.iter().any(|r| r.stopped.is_none()));
        stopped += usize::from(matches!(b.state, ActionState::Blocked { .. }));
        // From the first replan on (its junction included), within the joint limits.
        if let Some(first) = b.replans.first() {
            let from = b
                .motion
                .iter()
                .position(|(t, _)| *t >= first.time_s)
                .unwrap();
            let (vr, ar) =
                trajectory(&b.motion[from.saturating_sub(2)..]).limit_ratios(&vmax, &amax);
            worst_ratio = worst_ratio.max(vr).max(ar);
            if vr > 1.0 || ar > 1.0 {
                over_limits.push((run, vr, ar));
            }
        }
        let contact = matches!(b.state, ActionState::StoppedOnContact { .. });
        if contact || !free_after(&c, &b, t_drop, &obstacle) {
            collisions.push((run, frac, size, centre, b.state.clone()));
        }
    }
    println!(
        "admissible {admissible}, replanned {replanned}, stopped {stopped}, collisions {}, \
         worst limit ratio after a replan {worst_ratio:.3}",
        collisions.len()
    );
    assert!(admissible >= 120, "only {admissible} admissible drops");
    assert!(replanned >= 30, "only {replanned} replans");
    assert!(over_limits.is_empty(), "over the limits: {over_limits:?}");
    assert!(
        collisions.is_empty(),
        "{} collisions: {collisions:#?}",
        collisions.len()
    );
}
