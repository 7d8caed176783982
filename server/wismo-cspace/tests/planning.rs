//! Planning properties over random worlds of boxes: paths stay in free cells, executed
//! trajectories pass the exact check, thin plates are never tunnelled, MINPOT finds a path whenever
//! the optimal planner does (or says why not), and results repeat exactly.
#![allow(clippy::expect_used, clippy::unwrap_used)]

mod common;

use common::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use wismo_cspace::{
    CCell, GridView, MotionOptions, PlanError, Planner, PlannerKind, Scene, segment_free,
};
use wismo_robot::Point3;

fn assert_valid_path(scene: &Scene, cells: &[CCell], start: CCell, goal: CCell) {
    assert_valid_path_on(scene.map(), cells, start, goal);
}

/// Every cell of the path is free on `map` (the grid it was planned on), consecutive cells are
/// face neighbours, and it runs from `start` to `goal`. (End motions out of or into forbidden
/// cells are the only exception, and are not part of `cells`.)
fn assert_valid_path_on(map: &wismo_cspace::CSpaceMap, cells: &[CCell], start: CCell, goal: CCell) {
    let spec = map.table().spec();
    assert_eq!(cells.first(), Some(&start));
    assert_eq!(cells.last(), Some(&goal));
    for c in cells {
        assert!(
            map.is_free(*c),
            "path enters forbidden cell {c:?}: {:?}",
            map.explain(*c)
        );
    }
    for w in cells.windows(2) {
        assert!(
            spec.neighbours(w[0]).any(|n| n == w[1]),
            "{:?} → {:?} are not face neighbours",
            w[0],
            w[1]
        );
    }
}

#[derive(Default, Debug)]
struct Tally {
    both: usize,
    neither: usize,
    minpot_failed: usize,
    worst_ratio: f64,
    refined_worse: usize,
}

/// Plans on random worlds with both planners and checks every claim on the cell level.
fn run_cell_level(n_worlds: usize, seed0: u64) -> Tally {
    let mut tally = Tally::default();
    let mut planner = Planner::new();
    let mut refined_worse = 0;
    for seed in seed0..seed0 + n_worlds as u64 {
        let scene = random_scene(seed, 2 + (seed % 8) as usize, (seed % 4) as usize);
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5eed);
        let (Some(start), Some(goal)) = (
            random_free(&scene, &mut rng, 2000),
            random_free(&scene, &mut rng, 2000),
        ) else {
            continue;
        };
        let optimal = planner.optimal(scene.map(), start, goal);
        let minpot = planner.minpot(scene.map(), start, goal);
        let refined = planner.minpot_refined(scene.map(), start, goal);
        match (&refined, &minpot) {
            (Ok(r), Ok(m)) => {
                assert_valid_path(&scene, &r.cells, start, goal);
                refined_worse += usize::from(r.length_m > m.length_m + 1e-6);
            }
            (Err(_), Err(_)) | (Ok(_), Err(_)) => {}
            (Err(e), Ok(_)) => {
                panic!("world {seed}: refined MINPOT failed where MINPOT did not: {e}")
            }
        }
        match (&optimal, &minpot) {
            (Ok(o), Ok(m)) => {
                assert_valid_path(&scene, &o.cells, start, goal);
                assert_valid_path(&scene, &m.cells, start, goal);
                assert!(
                    o.length_m <= m.length_m + 1e-9,
                    "world {seed}: the optimum {} is longer than MINPOT's {}",
                    o.length_m,
                    m.length_m
                );
                if o.length_m > 0.0 {
                    tally.worst_ratio = tally.worst_ratio.max(m.length_m / o.length_m);
                }
                tally.both += 1;
            }
            (Err(PlanError::Unreachable { .. }), Err(PlanError::Unreachable { .. })) => {
                tally.neither += 1
            }
            (Ok(o), Err(PlanError::Unreachable { why, .. })) => {
                assert_valid_path(&scene, &o.cells, start, goal);
                assert!(!why.is_empty());
                tally.minpot_failed += 1;
            }
            (Err(e), Ok(_)) => {
                panic!("world {seed}: MINPOT found a path the optimal planner did not: {e}")
            }
            (a, b) => panic!("world {seed}: unexpected results {a:?} / {b:?}"),
        }
    }
    tally.refined_worse = refined_worse;
    tally
}

#[test]
fn paths_stay_in_free_cells_and_minpot_matches_the_optimum_on_reachability() {
    let n = cases(2000);
    let t = run_cell_level(n, 0);
    eprintln!("cell-level planning over {n} worlds: {t:?}");
    assert!(t.both > n / 2, "too few solvable queries: {t:?}");
    // MINPOT only explores φ-monotone sweeps, so it may fail where A* detours backwards in φ;
    // each such case must be rare and reported as Unreachable with a reason.
    assert!(
        t.minpot_failed * 20 <= t.both,
        "MINPOT failed too often: {t:?}"
    );
}

#[test]
fn executed_trajectories_pass_the_exact_check() {
    let n = cases(600);
    let mut executed = 0;
    for seed in 50_000..50_000 + n as u64 {
        let mut scene = random_scene(seed, 2 + (seed % 6) as usize, (seed % 3) as usize);
        let spec = *scene.spec();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let (Some(a), Some(b)) = (
            random_free(&scene, &mut rng, 2000),
            random_free(&scene, &mut rng, 2000),
        ) else {
            continue;
        };
        let at = |c: CCell, rng: &mut ChaCha8Rng| {
            let (r0, r1) = spec.r_bounds(c.r);
            let (p0, p1) = spec.phi_bounds(c.phi);
            let (z0, z1) = spec.z_bounds(c.z);
            let p = wismo_cspace::Cyl {
                r_m: rng.random_range(r0..r1),
                phi_rad: rng.random_range(p0..p1),
                z_m: rng.random_range(z0..z1),
            }
            .to_xyz();
            Point3::new(p[0], p[1], p[2])
        };
        let (pa, pb) = (at(a, &mut rng), at(b, &mut rng));
        let kind = if seed % 2 == 0 {
            PlannerKind::Minpot
        } else {
            PlannerKind::Optimal
        };
        let opts = MotionOptions {
            yaw_offset_rad: (rng.random_range(-1.5..1.5), rng.random_range(-1.5..1.5)),
            ..MotionOptions::default()
        };
        scene.gripper_width_m = rng.random_range(0.0..=scene.robot().gripper().max_width_m);
        match scene.plan_wrist(&pa, &pb, kind, &opts) {
            Ok(plan) => {
                // On the grid the path was planned on: the branch's own, or after a fallback
                // (the exact check refused the first path) the finer one.
                let planned = planned_map(&scene, opts.branch, &plan);
                let map = &*planned;
                if plan.grid != spec {
                    assert!(!plan.attempts.is_empty(), "a fallback says why");
                }
                let cell = |p: &Point3| {
                    plan.grid
                        .ccell_at(wismo_cspace::Cyl::from_xyz([p.x, p.y, p.z]))
                        .expect("inside")
                };
                // The last fallback plans without cells where no grid connects the ends (and
                // the map's free regions here are not always connected): the exact check below
                // has the word.
                let on_grid = plan.planner != PlannerKind::ExactLattice;
                // Ends in free cells need no end motion, unless a cell's free region does
                // not reach the other end's (then an exactly checked one leads into it).
                let start = plan.escape.as_ref().map_or(cell(&pa), |e| e.cell);
                let goal = plan.approach.as_ref().map_or(cell(&pb), |e| e.cell);
                let lead = plan.escape.as_ref().map_or(0, |e| e.via_m.len() + 1);
                let tail = plan.approach.as_ref().map_or(0, |a| a.via_m.len() + 1);
                let on_cells = on_grid && lead == 0 && tail == 0;
                if on_grid {
                    assert_valid_path_on(map, &plan.path.cells, start, goal);
                    let n = plan.waypoints.len();
                    for w in plan.waypoints[lead..n - tail].windows(2) {
                        assert!(
                            segment_free(map, w[0].wrist, w[1].wrist),
                            "world {seed}: smoothed segment leaves the free cells"
                        );
                    }
                } else {
                    assert!(
                        plan.path.cells.is_empty(),
                        "the exact lattice search has no cells"
                    );
                }
                assert!(
                    plan.exact.hits.is_empty(),
                    "world {seed}: exact check found contacts {:?}",
                    plan.exact.hits
                );
                assert!(
                    plan.exact.continuous,
                    "world {seed}: exact check could not prove the motion between samples"
                );
                assert!(
                    !on_cells || plan.exact.min_clearance_m >= PAD_M - 1e-9,
                    "world {seed}: clearance {}",
                    plan.exact.min_clearance_m
                );
                let (v, acc) = plan
                    .trajectory
                    .limit_ratios(&scene.arm().max_speed_rad_s, &scene.arm().max_accel_rad_s2);
                assert!(
                    v <= 1.0 + 1e-9 && acc <= 1.0 + 1e-9,
                    "world {seed}: limits exceeded: speed ×{v:.3}, accel ×{acc:.3}"
                );
                executed += 1;
            }
            // Every planner on both grids found nothing: a refusal that names what closed it.
            Err(wismo_cspace::SceneError::Refused(r)) => {
                assert!(
                    !r.closed_by.is_empty() && !r.cells.is_empty(),
                    "{}",
                    r.message
                );
            }
            Err(e) => panic!("world {seed}: {e}"),
        }
    }
    assert!(
        executed > n / 3,
        "too few trajectories executed: {executed}"
    );
}

#[test]
fn thin_plates_are_never_tunnelled() {
    // A 1 cm plate standing between start and goal: any returned trajectory must pass the exact
    // check, so it goes around (or over) the plate, never through it.
    let n = cases(300);
    let mut detours = 0;
    for seed in 0..n as u64 {
        let mut rng = ChaCha8Rng::seed_from_u64(7_000 + seed);
        let mut scene = Scene::new(robot().clone(), arm().clone(), paper_table());
        let phi = rng.random_range(-2.0..2.0f64);
        let r = rng.random_range(0.6..1.1);
        let plate = wismo_cspace::BoxObstacle {
            world_from_box: nalgebra::Isometry3::from_parts(
                nalgebra::Translation3::new(
                    r * phi.cos(),
                    r * phi.sin(),
                    rng.random_range(0.8..1.3),
                ),
                nalgebra::UnitQuaternion::from_euler_angles(0.0, 0.0, phi),
            ),
            half_extents_m: nalgebra::Vector3::new(
                rng.random_range(0.15..0.4),
                0.005,
                rng.random_range(0.2..0.5),
            ),
        };
        scene.add_box("plate", plate);
        let z = rng.random_range(0.9..1.4);
        let d = rng.random_range(0.3..0.6);
        let pa = Point3::new(r * (phi - d).cos(), r * (phi - d).sin(), z);
        let pb = Point3::new(r * (phi + d).cos(), r * (phi + d).sin(), z);
        match scene.plan_wrist(&pa, &pb, PlannerKind::Minpot, &MotionOptions::default()) {
            Ok(plan) => {
                assert!(
                    plan.exact.is_free(),
                    "plate {seed}: tunnelled: {:?}",
                    plan.exact.hits
                );
                detours += 1;
            }
            // A refusal: no way around, an end in the plate, or too deep in its margin to leave
            // within the end motions' reach.
            Err(
                wismo_cspace::SceneError::Refused(_)
                | wismo_cspace::SceneError::NoEscape { .. }
                | wismo_cspace::SceneError::InCollision { .. },
            ) => {}
            Err(e) => panic!("plate {seed}: {e}"),
        }
    }
    assert!(detours > n / 3, "too few plate worlds solved: {detours}");
}

#[test]
fn forbidden_start_and_goal_are_typed_errors() {
    let mut scene = empty_scene();
    let free = Point3::new(0.7, 0.0, 1.2);
    let below_floor = Point3::new(0.7, 0.0, 0.05);
    let mut planner = Planner::new();
    let spec = *scene.spec();
    let cell = |p: &Point3| {
        spec.ccell_at(wismo_cspace::Cyl::from_xyz([p.x, p.y, p.z]))
            .expect("inside the grid")
    };
    match planner.minpot(scene.map(), cell(&below_floor), cell(&free)) {
        Err(PlanError::StartForbidden {
            reason: wismo_cspace::Forbidden::Static(_),
            ..
        }) => {}
        other => panic!("expected StartForbidden, got {other:?}"),
    }
    match planner.optimal(scene.map(), cell(&free), cell(&below_floor)) {
        Err(PlanError::GoalForbidden {
            reason: wismo_cspace::Forbidden::Static(_),
            ..
        }) => {}
        other => panic!("expected GoalForbidden, got {other:?}"),
    }
    let block = wismo_cspace::BoxObstacle {
        world_from_box: nalgebra::Isometry3::translation(0.7, 0.0, 0.9),
        half_extents_m: nalgebra::Vector3::new(0.1, 0.1, 0.1),
    };
    scene.add_box("block", block);
    match planner.minpot(scene.map(), cell(&free), CCell { r: 1, phi: 0, z: 1 }) {
        Err(PlanError::StartForbidden {
            reason: wismo_cspace::Forbidden::Obstacles(names),
            ..
        }) => assert_eq!(names, vec!["block".to_owned()]),
        other => panic!("expected StartForbidden by the block, got {other:?}"),
    }
    assert!(scene.remove_obstacle("block"));
    assert!(
        scene.map().is_free(cell(&free)),
        "removing the obstacle frees its cells again"
    );
}

#[test]
fn plans_are_identical_across_runs() {
    let run = || {
        let mut scene = random_scene(42, 6, 2);
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let mut out = Vec::new();
        for _ in 0..20 {
            let (Some(a), Some(b)) = (
                random_free(&scene, &mut rng, 2000),
                random_free(&scene, &mut rng, 2000),
            ) else {
                continue;
            };
            let s = *scene.spec();
            let pa = s.centre(a).to_xyz();
            let pb = s.centre(b).to_xyz();
            for kind in [PlannerKind::Minpot, PlannerKind::Optimal] {
                let r = scene.plan_wrist(
                    &Point3::new(pa[0], pa[1], pa[2]),
                    &Point3::new(pb[0], pb[1], pb[2]),
                    kind,
                    &MotionOptions::default(),
                );
                out.push(
                    r.map(|p| (p.path.cells, p.trajectory.q_rad, p.trajectory.t_s))
                        .map_err(|e| e.to_string()),
                );
            }
        }
        out
    };
    assert_eq!(run(), run());
}
