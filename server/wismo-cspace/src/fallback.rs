//! Planning that refuses only what is infeasible: escapes from and approaches into ends in
//! conservatively forbidden cells, the fallback from MINPOT to the optimal planner and then to
//! a finer grid, and a refusal that says what closed the way.
//!
//! The order for one motion on one branch:
//!
//! 1. the branch's own grid: the requested planner, then (if it found nothing) the optimal A*
//!    on the same grid; a start or goal whose cell is forbidden but which is exactly free is
//!    left or entered by an exactly checked straight motion ([`EndMotion`]);
//! 2. a grid of half the cell size in r, z and φ (its OCMEM table built once per arm and
//!    cached beside the others, [`OcmemTable::finer`]), with the optimal planner and the same end
//!    motions;
//! 3. a [`Refusal`]: the objects and limits that enclose the start's or the goal's free region,
//!    in words, with the cells in a structured field, and every planner's reason.
//!
//! Exact refusals come first and stop the chain: an end exactly in collision
//! ([`SceneError::InCollision`]) or out of reach ([`SceneError::OutOfReach`]).

use std::collections::VecDeque;
use std::sync::Arc;
use std::time::Instant;

use wismo_robot::Point3;

use crate::attempt::{PlanAttempt, Refusal};
use crate::direct::DirectSearch;
use crate::escape::{End, EndContext, EndMotion, EndRefusal};
use crate::exact::exact_check;
use crate::grid::CCell;
use crate::lattice::SearchWorld;
use crate::map::CSpaceMap;
use crate::motion::{MotionOptions, Waypoint, concat, smooth_path, trajectory};
use crate::plan::{Forbidden, GridView, PlanError, Planner, PlannerKind};
use crate::scene::{MotionPlan, PlanTimings, Scene, SceneError};
use wismo_robot::Cyl;

/// What planning on one grid came to.
enum Outcome {
    Planned(Box<MotionPlan>),
    /// An end is exactly free but no escape from it (or approach into it) is: the refusal if
    /// no later grid does better.
    NoEscape(SceneError),
    /// No planner found a path between the ends; the seeds of the two free regions.
    NoPath {
        start_seed: CCell,
        goal_seed: CCell,
    },
}

/// End motions tried per end (each one an exact check; the search pairs them).
const END_CANDIDATES: usize = 3;

impl Scene {
    /// What the exact searches on `map`'s grid check against.
    fn search_world(&self, map: &CSpaceMap) -> SearchWorld<'_> {
        SearchWorld {
            robot: self.robot(),
            obstacles: self.exact_obstacles(),
            gripper_width_m: self.gripper_width_m,
            floor_z_m: self.arm().floor_z_m,
            padding_m: map.table().key().padding_m,
        }
    }

    /// Plans a wrist motion on `opts.branch` through the whole chain of this module; without
    /// `thorough`, on the branch's own grid only (no finer grid, straight end motions only).
    /// An error if the scene does not serve the branch.
    pub(crate) fn plan_wrist_complete(
        &self,
        planner: &mut Planner,
        from: &Point3,
        to: &Point3,
        kind: PlannerKind,
        opts: &MotionOptions,
        thorough: bool,
    ) -> Result<MotionPlan, SceneError> {
        let index = self.branch_index(opts.branch)?;
        let (_, map) = self.space_at(index);
        let kinds: &[PlannerKind] = if kind == PlannerKind::Optimal {
            &[PlannerKind::Optimal]
        } else {
            &[kind, PlannerKind::Optimal]
        };
        let mut attempts = Vec::new();
        let mut held = None;
        let coarse = match self.plan_on_map(
            planner,
            map,
            from,
            to,
            kinds,
            opts,
            thorough,
            &mut attempts,
            &mut held,
        )? {
            Outcome::Planned(p) => return Ok(*p),
            o => o,
        };
        if !thorough {
            return match (held, coarse) {
                (Some(p), _) => Ok(p),
                (
                    None,
                    Outcome::NoPath {
                        start_seed,
                        goal_seed,
                    },
                ) => Err(SceneError::Refused(Box::new(refusal(
                    map, from, to, start_seed, goal_seed, attempts,
                )))),
                (None, Outcome::NoEscape(e)) => Err(e),
                (None, Outcome::Planned(p)) => Ok(*p),
            };
        }
        let fine_map = self.finer_map_at(index)?;
        // The fine grid has 8 times the cells: its own scratch, so the caller's stays sized
        // for the branch's grid.
        let mut fine_planner = Planner::new();
        let fine = self.plan_on_map(
            &mut fine_planner,
            &fine_map,
            from,
            to,
            &[PlannerKind::Optimal],
            opts,
            true,
            &mut attempts,
            &mut held,
        )?;
        let fine = match fine {
            Outcome::Planned(p) => return Ok(*p),
            o => o,
        };
        // Where the grids' cells are too conservative to connect the ends: the whole motion
        // searched in the exact geometry.
        if let Some(p) = self.plan_direct(index, from, to, opts, &mut attempts)
            && p.exact.is_free()
        {
            return Ok(p);
        }
        // Only plans the exact check found touching: the first, with its report (the caller
        // does not run it).
        if let Some(p) = held {
            return Ok(p);
        }
        match (fine, coarse) {
            (Outcome::Planned(p), _) => Ok(*p),
            (
                _,
                Outcome::NoPath {
                    start_seed,
                    goal_seed,
                },
            ) => Err(SceneError::Refused(Box::new(refusal(
                map, from, to, start_seed, goal_seed, attempts,
            )))),
            (
                Outcome::NoPath {
                    start_seed,
                    goal_seed,
                },
                _,
            ) => Err(SceneError::Refused(Box::new(refusal(
                &fine_map, from, to, start_seed, goal_seed, attempts,
            )))),
            (Outcome::NoEscape(e), _) => Err(e),
        }
    }

    /// The motion searched on a lattice in the exact geometry ([`DirectSearch`]), as a plan
    /// without cells; records the attempt if it finds nothing.
    fn plan_direct(
        &self,
        index: usize,
        from: &Point3,
        to: &Point3,
        opts: &MotionOptions,
        attempts: &mut Vec<PlanAttempt>,
    ) -> Option<MotionPlan> {
        let t0 = Instant::now();
        let (_, map) = self.space_at(index);
        let search = DirectSearch {
            world: self.search_world(map),
            branch: opts.branch,
            yaw_offset_rad: opts.yaw_offset_rad,
        };
        let cyl = |p: &Point3| Cyl::from_xyz([p.x, p.y, p.z]);
        let Some(found) = search.search(cyl(from), cyl(to)) else {
            attempts.push(PlanAttempt {
                planner: PlannerKind::ExactLattice,
                grid: *map.table().spec(),
                why: "found no exactly free way within its budget".into(),
            });
            return None;
        };
        let t1 = Instant::now();
        let exact = exact_check(
            self.robot(),
            self.gripper_width_m,
            self.exact_obstacles(),
            &found.trajectory,
            0.02,
        );
        let t2 = Instant::now();
        Some(MotionPlan {
            planner: PlannerKind::ExactLattice,
            path: crate::plan::CellPath {
                cells: Vec::new(),
                length_m: found.length_m,
                expanded: 0,
                sectors: Vec::new(),
            },
            waypoints: found
                .points
                .iter()
                .map(|&(wrist, _)| Waypoint { wrist })
                .collect(),
            waypoint_length_m: found.length_m,
            trajectory: found.trajectory,
            exact,
            timings: PlanTimings {
                ends_s: 0.0,
                search_s: (t1 - t0).as_secs_f64(),
                smooth_s: 0.0,
                trajectory_s: 0.0,
                exact_s: (t2 - t1).as_secs_f64(),
            },
            branch: opts.branch,
            grid: *map.table().spec(),
            escape: None,
            approach: None,
            attempts: attempts.clone(),
        })
    }

    /// The finer grid's map of branch `index`: its table (obtained on first use) with the
    /// branch's obstacles mapped afresh.
    pub(crate) fn finer_map_at(&self, index: usize) -> Result<Arc<CSpaceMap>, SceneError> {
        if let Some(m) = self.fine_maps.get(index) {
            return Ok(m);
        }
        let (arm, map) = self.space_at(index);
        let (table, _) = self.fine.table(arm, map.table(), false)?;
        let mut fine = CSpaceMap::new(table, *map.base_from_world());
        for name in map.obstacle_names() {
            if let Some(b) = map.obstacle(name) {
                fine.add_obstacle(name, *b);
            }
        }
        let fine = Arc::new(fine);
        self.fine_maps.put(index, Arc::clone(&fine));
        Ok(fine)
    }

    /// Plans on one grid with each of `kinds` in turn, leaving and entering ends in forbidden
    /// cells by exactly checked end motions. With `lattice` (the thorough search), an end
    /// motion that led into a pocket of free cells not connected to the other end is searched
    /// again with only the other end's free region as its target.
    #[allow(clippy::too_many_arguments)]
    fn plan_on_map(
        &self,
        planner: &mut Planner,
        map: &CSpaceMap,
        from: &Point3,
        to: &Point3,
        kinds: &[PlannerKind],
        opts: &MotionOptions,
        lattice: bool,
        attempts: &mut Vec<PlanAttempt>,
        held: &mut Option<MotionPlan>,
    ) -> Result<Outcome, SceneError> {
        let t0 = Instant::now();
        let spec = *map.table().spec();
        let cyl = |p: &Point3| Cyl::from_xyz([p.x, p.y, p.z]);
        let outside = |what, p: &Point3| SceneError::OutsideGrid {
            what,
            x: p.x,
            y: p.y,
            z: p.z,
        };
        let start = spec
            .ccell_at(cyl(from))
            .ok_or_else(|| outside("start", from))?;
        let goal = spec.ccell_at(cyl(to)).ok_or_else(|| outside("goal", to))?;
        let ends = |end: End,
                    region: Option<&[bool]>,
                    attempts: &mut Vec<PlanAttempt>|
         -> Result<Result<Vec<Option<EndMotion>>, SceneError>, SceneError> {
            let (p, cell, yaw, other) = match end {
                End::Start => (from, start, opts.yaw_offset_rad.0, to),
                End::Goal => (to, goal, opts.yaw_offset_rad.1, from),
            };
            let view = Within { map, region };
            if view.is_free(cell) {
                return Ok(Ok(vec![None]));
            }
            let ctx = EndContext {
                toward: Some(cyl(other)),
                lattice,
                world: self.search_world(map),
                yaw_offset_rad: yaw,
                branch: opts.branch,
            };
            match ctx.end_motions(&view, end, p, cell, END_CANDIDATES) {
                Ok(v) => Ok(Ok(v.into_iter().map(Some).collect())),
                Err(r) => match end_error(end, p, r) {
                    e @ SceneError::NoEscape { .. } => {
                        attempts.push(PlanAttempt {
                            planner: kinds[0],
                            grid: spec,
                            why: e.to_string(),
                        });
                        Ok(Err(e))
                    }
                    e => Err(e),
                },
            }
        };
        let mut escapes = match ends(End::Start, None, attempts)? {
            Ok(v) => v,
            Err(e) => return Ok(Outcome::NoEscape(e)),
        };
        let mut approaches = match ends(End::Goal, None, attempts)? {
            Ok(v) => v,
            Err(e) => return Ok(Outcome::NoEscape(e)),
        };
        let seed = |e: &Option<EndMotion>, c: CCell| e.as_ref().map_or(c, |e| e.cell);
        let search = |planner: &mut Planner,
                      escapes: &[Option<EndMotion>],
                      approaches: &[Option<EndMotion>],
                      attempts: &mut Vec<PlanAttempt>,
                      held: &mut Option<MotionPlan>|
         -> Result<Option<MotionPlan>, SceneError> {
            let ends_s = t0.elapsed().as_secs_f64();
            for &kind in kinds {
                let mut last: Option<PlanError> = None;
                let mut last_words: Option<String> = None;
                for e in escapes {
                    for a in approaches {
                        let t1 = Instant::now();
                        match planner.plan(kind, map, seed(e, start), seed(a, goal)) {
                            Ok(path) => {
                                let search_s = t1.elapsed().as_secs_f64();
                                let plan = match self.finish(
                                    map,
                                    path,
                                    (from, to),
                                    (e.clone(), a.clone()),
                                    kind,
                                    opts,
                                    attempts.clone(),
                                    (ends_s, search_s),
                                ) {
                                    Ok(plan) => plan,
                                    // The path cannot be timed as a continuous motion (an IK
                                    // branch jump on the way): another pair of end motions,
                                    // planner or grid may do better.
                                    Err(SceneError::Motion(e)) => {
                                        last_words = Some(format!("its trajectory: {e}"));
                                        continue;
                                    }
                                    Err(e) => return Err(e),
                                };
                                if plan.exact.is_free() {
                                    return Ok(Some(plan));
                                }
                                // Not expected of a conservative map, but the exact check has
                                // the last word: try on, and keep the plan (its report says
                                // where it touches) in case nothing else is found.
                                let why = plan.exact.hits.first().map_or_else(
                                    || "the exact check could not prove the motion free".to_owned(),
                                    |h| {
                                        format!(
                                            "the exact check found {} touching {}",
                                            h.link, h.obstacle
                                        )
                                    },
                                );
                                last_words = Some(why);
                                if held.is_none() {
                                    *held = Some(plan);
                                }
                            }
                            Err(err) => last = Some(err),
                        }
                    }
                }
                if let Some(why) = last_words.or_else(|| last.as_ref().map(words_of)) {
                    attempts.push(PlanAttempt {
                        planner: kind,
                        grid: spec,
                        why,
                    });
                }
            }
            Ok(None)
        };
        if let Some(plan) = search(planner, &escapes, &approaches, attempts, held)? {
            return Ok(Outcome::Planned(Box::new(plan)));
        }
        if lattice {
            // An end motion may have led into a pocket of free cells that the other end's
            // region does not reach: search it again toward that region, start then goal.
            let goal_region = region_mask(map, seed(&approaches[0], goal));
            if !goal_region[spec.index(seed(&escapes[0], start))]
                && let Ok(v) = ends(End::Start, Some(&goal_region), attempts)?
            {
                escapes = v;
                if let Some(plan) = search(planner, &escapes, &approaches, attempts, held)? {
                    return Ok(Outcome::Planned(Box::new(plan)));
                }
            }
            let start_region = region_mask(map, seed(&escapes[0], start));
            if !start_region[spec.index(seed(&approaches[0], goal))]
                && let Ok(v) = ends(End::Goal, Some(&start_region), attempts)?
            {
                approaches = v;
                if let Some(plan) = search(planner, &escapes, &approaches, attempts, held)? {
                    return Ok(Outcome::Planned(Box::new(plan)));
                }
            }
        }
        Ok(Outcome::NoPath {
            start_seed: seed(&escapes[0], start),
            goal_seed: seed(&approaches[0], goal),
        })
    }

    /// Smooths the cell path, adds the end motions, times it and checks it exactly.
    #[allow(clippy::too_many_arguments)]
    fn finish(
        &self,
        map: &CSpaceMap,
        path: crate::plan::CellPath,
        (from, to): (&Point3, &Point3),
        (escape, approach): (Option<EndMotion>, Option<EndMotion>),
        kind: PlannerKind,
        opts: &MotionOptions,
        attempts: Vec<PlanAttempt>,
        (ends_s, search_s): (f64, f64),
    ) -> Result<MotionPlan, SceneError> {
        let t1 = Instant::now();
        let cyl = |p: &Point3| Cyl::from_xyz([p.x, p.y, p.z]);
        let cyl_m = |p: [f64; 3]| Cyl::from_xyz(p);
        let a = escape.as_ref().map_or(cyl(from), |e| cyl_m(e.cell_wrist_m));
        let b = approach.as_ref().map_or(cyl(to), |e| cyl_m(e.cell_wrist_m));
        let mut waypoints = smooth_path(map, &path.cells, a, b);
        // φ of each added end unwrapped next to its neighbour, as smoothing does.
        let near = |mut p: Cyl, q: Cyl| {
            p.phi_rad = q.phi_rad + wismo_robot::math::wrap_angle(p.phi_rad - q.phi_rad);
            p
        };
        if let Some(e) = &escape {
            // From the exact start through the escape's via points (in the arm's order) to the
            // path's first waypoint, each unwrapped next to the one after it.
            let mut lead: Vec<Cyl> = std::iter::once(cyl(from))
                .chain(e.via_m.iter().map(|&p| cyl_m(p)))
                .collect();
            let mut next = waypoints[0].wrist;
            for p in lead.iter_mut().rev() {
                *p = near(*p, next);
                next = *p;
            }
            waypoints.splice(0..0, lead.into_iter().map(|wrist| Waypoint { wrist }));
        }
        if let Some(a) = &approach {
            for p in a
                .via_m
                .iter()
                .map(|&p| cyl_m(p))
                .chain(std::iter::once(cyl(to)))
            {
                let last = waypoints[waypoints.len() - 1].wrist;
                waypoints.push(Waypoint {
                    wrist: near(p, last),
                });
            }
        }
        let waypoint_length_m = waypoints
            .windows(2)
            .map(|w| {
                let (p, q) = (w[0].wrist.to_xyz(), w[1].wrist.to_xyz());
                ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt()
            })
            .sum();
        let t2 = Instant::now();
        // The end motions keep the hand's yaw of their end, as they were checked; the path
        // between turns it from the start's to the goal's. Each piece starts at rest where the
        // one before stops.
        let n_lead = escape.as_ref().map_or(0, |e| e.via_m.len() + 1);
        let n_tail = approach.as_ref().map_or(0, |a| a.via_m.len() + 1);
        let held_yaw = |yaw: f64| MotionOptions {
            yaw_offset_rad: (yaw, yaw),
            ..*opts
        };
        let mut pieces = Vec::new();
        if n_lead > 0 {
            pieces.push(trajectory(
                self.robot(),
                &waypoints[..=n_lead],
                &held_yaw(opts.yaw_offset_rad.0),
            )?);
        }
        pieces.push(trajectory(
            self.robot(),
            &waypoints[n_lead..waypoints.len() - n_tail],
            opts,
        )?);
        if n_tail > 0 {
            pieces.push(trajectory(
                self.robot(),
                &waypoints[waypoints.len() - 1 - n_tail..],
                &held_yaw(opts.yaw_offset_rad.1),
            )?);
        }
        let trajectory = concat(pieces).map_err(SceneError::Motion)?;
        let t3 = Instant::now();
        let exact = exact_check(
            self.robot(),
            self.gripper_width_m,
            self.exact_obstacles(),
            &trajectory,
            0.02,
        );
        let t4 = Instant::now();
        Ok(MotionPlan {
            planner: kind,
            path,
            waypoints,
            waypoint_length_m,
            trajectory,
            exact,
            timings: PlanTimings {
                ends_s,
                search_s,
                smooth_s: (t2 - t1).as_secs_f64(),
                trajectory_s: (t3 - t2).as_secs_f64(),
                exact_s: (t4 - t3).as_secs_f64(),
            },
            branch: opts.branch,
            grid: *map.table().spec(),
            escape,
            approach,
            attempts,
        })
    }
}

/// The position of an end in words.
fn at(p: &Point3) -> String {
    format!("wrist at ({:.3}, {:.3}, {:.3}) m", p.x, p.y, p.z)
}

/// The scene error for an end that cannot be left or entered.
fn end_error(end: End, p: &Point3, r: EndRefusal) -> SceneError {
    match r {
        EndRefusal::InCollision {
            link,
            with,
            distance_m,
        } => SceneError::InCollision {
            end,
            at: at(p),
            link,
            with,
            distance_m,
        },
        EndRefusal::OutOfReach { why } => SceneError::OutOfReach {
            end,
            at: at(p),
            why,
        },
        EndRefusal::NoEscape {
            clearance,
            radius_m,
        } => {
            let (link, with, clearance_m) = clearance
                .nearest
                .unwrap_or_else(|| (String::new(), String::new(), f64::INFINITY));
            SceneError::NoEscape {
                end,
                at: at(p),
                link,
                with,
                clearance_m,
                radius_m,
            }
        }
    }
}

/// A planner's failure in words, without cell indices.
fn words_of(e: &PlanError) -> String {
    match e {
        PlanError::StartForbidden { reason, .. } => format!("the start is forbidden: {reason}"),
        PlanError::GoalForbidden { reason, .. } => format!("the goal is forbidden: {reason}"),
        PlanError::Unreachable { why, .. } => why.clone(),
    }
}

/// The free cells connected to `seed` (by cell index; none if `seed` is forbidden).
fn region_mask(map: &CSpaceMap, seed: CCell) -> Vec<bool> {
    let spec = *map.table().spec();
    let mut inside = vec![false; spec.n_cells()];
    if !map.is_free(seed) {
        return inside;
    }
    let mut queue = VecDeque::from([seed]);
    inside[spec.index(seed)] = true;
    while let Some(c) = queue.pop_front() {
        for n in spec.neighbours(c) {
            let i = spec.index(n);
            if !inside[i] && map.is_free(n) {
                inside[i] = true;
                queue.push_back(n);
            }
        }
    }
    inside
}

/// A map seen with only the free cells of one region free (all of them without a region).
struct Within<'a> {
    map: &'a CSpaceMap,
    region: Option<&'a [bool]>,
}

impl GridView for Within<'_> {
    fn spec(&self) -> &crate::grid::GridSpec {
        self.map.table().spec()
    }
    fn is_free(&self, c: CCell) -> bool {
        self.map.is_free(c)
            && self
                .region
                .is_none_or(|r| r[self.map.table().spec().index(c)])
    }
    fn why_forbidden(&self, c: CCell) -> Forbidden {
        self.map.why_forbidden(c)
    }
}

/// The number of free cells connected to `seed`, and the forbidden cells bordering them.
fn region(map: &CSpaceMap, seed: CCell) -> (usize, Vec<CCell>) {
    let spec = *map.table().spec();
    let mut seen = vec![false; spec.n_cells()];
    let mut wall = Vec::new();
    let mut queue = VecDeque::from([seed]);
    seen[spec.index(seed)] = true;
    let mut count = 0;
    while let Some(c) = queue.pop_front() {
        count += 1;
        for n in spec.neighbours(c) {
            let i = spec.index(n);
            if seen[i] {
                continue;
            }
            seen[i] = true;
            if map.is_free(n) {
                queue.push_back(n);
            } else {
                wall.push(n);
            }
        }
    }
    (count, wall)
}

/// The refusal after every planner failed: the smaller free region of the two ends is the one
/// enclosed, and its wall says by what.
fn refusal(
    map: &CSpaceMap,
    from: &Point3,
    to: &Point3,
    start_seed: CCell,
    goal_seed: CCell,
    attempts: Vec<PlanAttempt>,
) -> Refusal {
    let spec = *map.table().spec();
    let (n_start, wall_start) = region(map, start_seed);
    let (n_goal, wall_goal) = region(map, goal_seed);
    let (enclosed, mut cells) = if n_goal <= n_start {
        (End::Goal, wall_goal)
    } else {
        (End::Start, wall_start)
    };
    cells.sort_by_key(|c| spec.index(*c));
    let mut tally: Vec<(String, usize, bool)> = Vec::new();
    let mut count = |word: String, is_object: bool| {
        if let Some(t) = tally.iter_mut().find(|t| t.0 == word) {
            t.1 += 1;
        } else {
            tally.push((word, 1, is_object));
        }
    };
    for c in &cells {
        match map.explain(*c) {
            Some(Forbidden::Obstacles(names)) => names.into_iter().for_each(|n| count(n, true)),
            Some(Forbidden::Static(r)) => count(r.to_string(), false),
            Some(Forbidden::OutsideGrid) => count("the edge of the arm's reach".into(), false),
            Some(Forbidden::Blocked) | None => {}
        }
    }
    // Objects first (what a person can move), then the arm's limits; most cells first.
    tally.sort_by(|a, b| b.2.cmp(&a.2).then(b.1.cmp(&a.1)).then(a.0.cmp(&b.0)));
    let closed_by: Vec<String> = tally.into_iter().map(|t| t.0).collect();
    let end_at = match enclosed {
        End::Start => at(from),
        End::Goal => at(to),
    };
    let tried: Vec<String> = attempts.iter().map(ToString::to_string).collect();
    let message = format!(
        "no collision-free way from the start ({}) to the goal ({}): the free space around the \
         {enclosed} ({end_at}) is closed by {}; tried {}",
        at(from),
        at(to),
        join_words(&closed_by),
        tried.join("; "),
    );
    Refusal {
        message,
        closed_by,
        enclosed,
        cells,
        grid: spec,
        attempts,
    }
}

/// "a", "a and b", "a, b and c".
fn join_words(words: &[String]) -> String {
    match words {
        [] => "nothing the map names".into(),
        [a] => a.clone(),
        [rest @ .., last] => format!("{} and {last}", rest.join(", ")),
    }
}
