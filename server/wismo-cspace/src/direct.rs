//! The last fallback before a refusal: a search for the whole wrist motion in the exact
//! geometry, on a lattice of wrist positions, where the grids' cells are too conservative to
//! connect the ends (ends crowded by obstacles, narrow passages next to the arm's limits).
//!
//! The same rules as an end motion ([`crate::escape`]): within [`END_ZONE_M`] of either end the
//! arm may pass as close as is exactly free, elsewhere it keeps the map's padding (and nodes a
//! millimetre more, [`NODE_MARGIN_M`]). The hand points down; its yaw offset follows a schedule,
//! turning from the start's to the goal's with the distance still to go, and may deviate from
//! it in steps where an obstacle is in the way of the hand (a node is a lattice point and a
//! deviation). A* on the lattice (26 neighbours at the same deviation and a turn of the hand in
//! place, wrist travel and turning as cost, as heuristic the straight distance to the goal or
//! the arc round the base that J1's travel makes longer, plus the deviation to turn back),
//! nodes measured once (one IK and one exact clearance each), an edge taken when its ends are
//! continuous in the joints and their clearances together exceed what it sweeps (its length; for
//! a turn, the hand's reach times the angle), or, next to an end, when the continuous exact
//! check proves it; the path is then checked edge by edge with the continuous exact check,
//! repaired where an edge fails, and shortened where a straight piece is exactly free.
//! Deterministic (ties by lattice index).

use std::cmp::Reverse;
use std::collections::{BinaryHeap, HashMap, HashSet};

use wismo_robot::math::wrap_angle;
use wismo_robot::{Joints, KinematicState};

use crate::escape::END_ZONE_M;
use crate::lattice::{
    ExactWorld, Key, MAX_REPAIRS, NODE_MARGIN_M, SearchWorld, back_chain, continuous,
    lattice_point, neighbours, xyz_dist,
};
use crate::motion::JointTrajectory;
use wismo_robot::Cyl;

/// The lattice's spacing, metres.
const STEP_M: f64 = 0.025;

/// Lattice nodes measured before the search gives up.
const MAX_NODES: usize = 20_000;

/// The heuristic's weight (weighted A*): the search looks for a way, not the shortest one
/// (the path found is shortened afterwards), and a detour round an obstacle or the arm's own
/// limits would otherwise have it measure every node of the ellipsoid the detour spans.
const HEURISTIC_WEIGHT: f64 = 2.0;

/// A step of the hand's yaw away from the schedule, radians.
const YAW_STEP_RAD: f64 = 0.2;

/// The largest deviation from the schedule, in yaw steps (about 90°).
const MAX_YAW_DEVIATION: i32 = 8;

/// What turning the hand costs in the search, metres of wrist travel per radian (the
/// reference's metric weighs yaw the same way).
const YAW_COST_M_PER_RAD: f64 = 0.1;

/// A node of the search: a lattice point (steps along x, y and z) and the hand's yaw deviation
/// from the schedule (in [`YAW_STEP_RAD`]s).
type Node = [i32; 4];

/// Edges out of a near contact the continuous exact check may prove, per end zone and pass
/// (each a short trajectory and its check, some 0.1 ms): a crowded end has many.
const MAX_END_PROOFS: usize = 150;

/// Continuous exact checks the shortening of a path found may spend.
const MAX_SHORTEN_CHECKS: usize = 24;

/// What the search reads: the robot, the exact world, the padding, the branch and the hand's
/// yaw offsets at the two ends.
pub(crate) struct DirectSearch<'a> {
    pub world: SearchWorld<'a>,
    pub branch: KinematicState,
    /// Yaw offsets (hand yaw minus φ) at the start and at the goal, radians.
    pub yaw_offset_rad: (f64, f64),
}

/// A wrist motion found in the exact geometry.
pub(crate) struct DirectMotion {
    /// The wrist positions, start and goal included, and the hand's yaw offset at each.
    pub points: Vec<(Cyl, f64)>,
    /// The joint trajectory (rest at every point, as the gross path's waypoints).
    pub trajectory: JointTrajectory,
    /// Length of the wrist path, metres.
    pub length_m: f64,
}

impl DirectSearch<'_> {
    /// The motion from wrist `from` to wrist `to`, or `None` if the lattice search finds none
    /// within its budget.
    pub(crate) fn search(&self, from: Cyl, to: Cyl) -> Option<DirectMotion> {
        // On the lattice with the hand on its schedule, then free to deviate from it; then on
        // a lattice of half the spacing, for gaps whose free middle the coarse one steps over.
        self.search_at(from, to, STEP_M, &[0, MAX_YAW_DEVIATION])
            .or_else(|| self.search_at(from, to, 0.5 * STEP_M, &[MAX_YAW_DEVIATION]))
    }

    /// The search on a lattice of spacing `h` (metres), a pass for each largest yaw deviation
    /// in `deviations` (the nodes measured so far kept, a node budget each).
    fn search_at(&self, from: Cyl, to: Cyl, h: f64, deviations: &[i32]) -> Option<DirectMotion> {
        let origin = from.to_xyz();
        let goal = to.to_xyz();
        let total = xyz_dist(origin, goal).max(1e-9);
        let point = |k: Key| lattice_point(from, h, k);
        let (y0, y1) = self.yaw_offset_rad;
        let yaw_at = |p: &Cyl| -> f64 {
            let f = (xyz_dist(p.to_xyz(), goal) / total).clamp(0.0, 1.0);
            y1 + f * wrap_angle(y0 - y1)
        };
        let near_end = |p: &Cyl| {
            let x = p.to_xyz();
            xyz_dist(x, origin) <= END_ZONE_M || xyz_dist(x, goal) <= END_ZONE_M
        };
        // Which end's zone `p` lies in (the start's first).
        let end_of = |p: &Cyl| {
            let x = p.to_xyz();
            if xyz_dist(x, origin) <= END_ZONE_M {
                Some(0)
            } else if xyz_dist(x, goal) <= END_ZONE_M {
                Some(1)
            } else {
                None
            }
        };
        let need = |p: &Cyl| {
            if near_end(p) {
                0.0
            } else {
                self.world.padding_m
            }
        };
        let world = self.world.on(self.branch);
        let measure = |p: &Cyl, yaw: f64| {
            let margin = if near_end(p) { 0.0 } else { NODE_MARGIN_M };
            world.node(p, yaw, need(p) + margin)
        };
        let (q_from, d_from) = measure(&from, y0)?;
        let mut goal_to = to;
        goal_to.phi_rad = from.phi_rad + wrap_angle(to.phi_rad - from.phi_rad);
        let (q_to, d_to) = measure(&goal_to, y1)?;
        // Nodes: a lattice point and a deviation of the hand's yaw from the schedule, in
        // [`YAW_STEP_RAD`]s (`None` = not usable); the goal is the key `GOAL`, off the lattice.
        const GOAL: Node = [i32::MAX; 4];
        const START: Node = [0; 4];
        let at = |k: Node| {
            if k == GOAL {
                goal_to
            } else {
                point([k[0], k[1], k[2]])
            }
        };
        let yaw_of = |k: Node| match k {
            START => y0,
            GOAL => y1,
            _ => yaw_at(&at(k)) + f64::from(k[3]) * YAW_STEP_RAD,
        };
        let mut nodes: HashMap<Node, Option<(Joints, f64)>> = HashMap::new();
        nodes.insert(START, Some((q_from, d_from)));
        nodes.insert(GOAL, Some((q_to, d_to)));
        // The heuristic: the straight distance, or the arc the wrist must sweep round the base
        // where that is longer. J1 cannot turn past its limits, so the azimuth still to go is
        // the one J1's own travel gives (the offset between J1 and φ, which a shoulder offset
        // makes depend on the node, taken on the short turn): behind the base, a goal a few
        // centimetres across J1's limit is most of a turn away, and the search goes round
        // instead of filling the space in front of the limit first. A yaw deviation must be
        // turned back before the goal.
        let heuristic = |k: Node, q: &Joints| {
            let p = at(k);
            let straight = xyz_dist(p.to_xyz(), goal);
            let sweep =
                (q_to[0] - q[0]) - wrap_angle((q_to[0] - goal_to.phi_rad) - (q[0] - p.phi_rad));
            let deviation = if k == GOAL { 0 } else { k[3].unsigned_abs() };
            straight.max(p.r_m.min(goal_to.r_m) * sweep.abs())
                + f64::from(deviation) * YAW_STEP_RAD * YAW_COST_M_PER_RAD
        };
        let mut blocked: HashSet<(Node, Node)> = HashSet::new();
        let mut proven: HashSet<(Node, Node)> = HashSet::new();
        // First with the hand on its schedule; where that finds nothing, again with the hand
        // free to deviate from it (the nodes measured so far kept, a budget of its own).
        'passes: for &max_deviation in deviations {
            let budget = nodes.len() + MAX_NODES;
            let mut exact_edges = [0usize; 2];
            for _ in 0..=MAX_REPAIRS {
                let mut best: HashMap<Node, (f64, Option<Node>)> = HashMap::new();
                let mut heap = BinaryHeap::new();
                best.insert(START, (0.0, None));
                heap.push(Reverse((heuristic(START, &q_from).to_bits(), START)));
                let mut reached = false;
                while let Some(Reverse((_, k))) = heap.pop() {
                    if k == GOAL {
                        reached = true;
                        break;
                    }
                    let cost = best.get(&k).map_or(f64::INFINITY, |b| b.0);
                    let Some(Some((q_here, d_here))) = nodes.get(&k).cloned() else {
                        continue;
                    };
                    let here = at(k);
                    // The 26 lattice neighbours at the same deviation, then the hand turned one
                    // step either way where it stands.
                    let mut next: Vec<Node> = neighbours([k[0], k[1], k[2]])
                        .map(|n| [n[0], n[1], n[2], k[3]])
                        .collect();
                    for dw in [-1, 1] {
                        if (k[3] + dw).abs() <= max_deviation {
                            next.push([k[0], k[1], k[2], k[3] + dw]);
                        }
                    }
                    if k[3].abs() <= 1 && xyz_dist(here.to_xyz(), goal) <= 1.5 * h * 3f64.sqrt() {
                        next.push(GOAL);
                    }
                    for nk in next {
                        if blocked.contains(&(k, nk)) {
                            continue;
                        }
                        let there = at(nk);
                        let turn = nk != GOAL && nk[..3] == k[..3];
                        let step = if turn {
                            YAW_STEP_RAD * YAW_COST_M_PER_RAD
                        } else {
                            xyz_dist(here.to_xyz(), there.to_xyz())
                        };
                        let nc = cost + step;
                        if best.get(&nk).is_some_and(|b| b.0 <= nc) {
                            continue;
                        }
                        if !nodes.contains_key(&nk) {
                            if nodes.len() >= budget {
                                continue;
                            }
                            nodes.insert(nk, measure(&there, yaw_of(nk)));
                        }
                        let Some(Some((q_next, d_next))) = nodes.get(&nk) else {
                            continue;
                        };
                        if !continuous(&q_here, q_next) {
                            continue;
                        }
                        // What the edge sweeps: the wrist's travel, or on a turn in place (of
                        // J6, mostly) the joints' levers.
                        let sweep = if turn {
                            world.sweep_bound_m(&q_here, q_next)
                        } else {
                            step
                        };
                        if d_here + d_next <= sweep && !proven.contains(&(k, nk)) {
                            // Out of a near contact next to an end the sum of clearances says
                            // nothing: prove the edge itself, a few times.
                            let Some(end) =
                                end_of(&here).filter(|&e| exact_edges[e] < MAX_END_PROOFS)
                            else {
                                continue;
                            };
                            exact_edges[end] += 1;
                            let need_m = need(&here).min(need(&there));
                            if world
                                .piece_clearance(&[(here, yaw_of(k)), (there, yaw_of(nk))], need_m)
                                .is_none()
                            {
                                blocked.insert((k, nk));
                                continue;
                            }
                            proven.insert((k, nk));
                        }
                        best.insert(nk, (nc, Some(k)));
                        let f = nc + HEURISTIC_WEIGHT * heuristic(nk, q_next);
                        heap.push(Reverse((f.to_bits(), nk)));
                    }
                }
                if !reached {
                    continue 'passes;
                }
                let chain = back_chain(&best, GOAL);
                // φ along the chain, each node on the turn nearest its predecessor's (the lattice's
                // φ is unwrapped around the origin; a path round the base crosses the seam).
                let mut pts: Vec<(Cyl, f64)> = Vec::with_capacity(chain.len());
                for &k in &chain {
                    let mut p = at(k);
                    if let Some((prev, _)) = pts.last() {
                        p.phi_rad = prev.phi_rad + wrap_angle(p.phi_rad - prev.phi_rad);
                    }
                    pts.push((p, yaw_of(k)));
                }
                let mut failed = None;
                for (i, w) in pts.windows(2).enumerate() {
                    if proven.contains(&(chain[i], chain[i + 1])) {
                        continue;
                    }
                    let need_m = need(&w[0].0).min(need(&w[1].0));
                    if world.piece_clearance(w, need_m).is_none() {
                        failed = Some((chain[i], chain[i + 1]));
                        break;
                    }
                }
                if let Some(edge) = failed {
                    blocked.insert(edge);
                    continue;
                }
                let pts = self.shorten(pts, &|p: &Cyl| near_end(p), &world);
                let mut pieces = Vec::new();
                for w in pts.windows(2) {
                    pieces.push(world.piece(w)?);
                }
                let mut traj = JointTrajectory::default();
                for p in &pieces {
                    let mut p = p.clone();
                    if let (Some(last), Some(first)) = (traj.q_rad.last(), p.q_rad.first().copied())
                    {
                        for j in 0..6 {
                            let turns = ((last[j] - first[j]) / std::f64::consts::TAU).round();
                            for q in &mut p.q_rad {
                                q[j] += turns * std::f64::consts::TAU;
                            }
                        }
                    }
                    traj.append(&p);
                }
                let length_m = pts
                    .windows(2)
                    .map(|w| xyz_dist(w[0].0.to_xyz(), w[1].0.to_xyz()))
                    .sum();
                let mut points = pts;
                if let Some(last) = points.last_mut() {
                    last.0 = to;
                }
                return Some(DirectMotion {
                    points,
                    trajectory: traj,
                    length_m,
                });
            }
        }
        None
    }

    /// Drops points where the straight piece past them is exactly free (keeping the padding
    /// unless both its ends lie next to an end of the motion): from each point the farthest of
    /// a halving series of later points whose piece passes, a piece first sampled at the
    /// lattice's spacing (one IK and one clearance each) before its continuous check, at most
    /// [`MAX_SHORTEN_CHECKS`] continuous checks in all (the plan's exact check reports the
    /// clearance).
    fn shorten(
        &self,
        pts: Vec<(Cyl, f64)>,
        near_end: &impl Fn(&Cyl) -> bool,
        world: &ExactWorld<'_>,
    ) -> Vec<(Cyl, f64)> {
        let mut out = vec![pts[0]];
        let mut checks = 0;
        let mut i = 0;
        while i + 1 < pts.len() {
            let last = pts.len() - 1;
            let mut taken = i + 1;
            let mut span = last - i;
            while span >= 2 && checks < MAX_SHORTEN_CHECKS {
                let j = i + span;
                let need_m = if near_end(&pts[i].0) && near_end(&pts[j].0) {
                    0.0
                } else {
                    self.world.padding_m
                };
                if samples_pass(&pts[i], &pts[j], need_m, world) {
                    checks += 1;
                    if world.piece_clearance(&[pts[i], pts[j]], need_m).is_some() {
                        taken = j;
                        break;
                    }
                }
                span /= 2;
            }
            out.push(pts[taken]);
            i = taken;
        }
        out
    }
}

/// Whether the straight piece from `a` to `b`, sampled at the lattice's spacing (the yaw offset
/// interpolated), keeps more than `need_m` at every sample.
fn samples_pass(a: &(Cyl, f64), b: &(Cyl, f64), need_m: f64, world: &ExactWorld<'_>) -> bool {
    let n = (xyz_dist(a.0.to_xyz(), b.0.to_xyz()) / STEP_M)
        .ceil()
        .max(1.0) as usize;
    (1..n).all(|i| {
        let f = i as f64 / n as f64;
        let p = Cyl {
            r_m: a.0.r_m + f * (b.0.r_m - a.0.r_m),
            phi_rad: a.0.phi_rad + f * (b.0.phi_rad - a.0.phi_rad),
            z_m: a.0.z_m + f * (b.0.z_m - a.0.z_m),
        };
        world
            .node(&p, a.1 + f * wrap_angle(b.1 - a.1), need_m)
            .is_some()
    })
}
